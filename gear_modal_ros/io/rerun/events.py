"""The events: level lanes ``levels/...`` and the text logs ``warnings`` and
``events/informational``.

``levels/mode_<j>`` (or ``levels/<label>``, e.g. ``levels/overall``) holds a state change per
level change, a lane each in the state timeline; ``warnings`` the level changes (levels by
name: OK, WARN, ERROR, STALE; the first OK is not a change), the zone events in the monitored
range and the session events; ``events/informational`` the zone events outside it. Every line
starts with the run time ``+h:mm:ss.ss`` since the recording's first log time.
"""
from __future__ import annotations

from ...monitor.levels import START, Level, level_name
from .style import LEVEL_COLORS, TEXT_LEVEL

__all__ = ['EventLog', 'level_states', 'run_time']


def level_states(rr):
    """Names and colours of the levels in the state timeline.

    Parameters
    ----------
    rr : module
        The ``rerun`` SDK.

    Returns
    -------
    rerun.StateConfiguration
    """
    return rr.StateConfiguration(values=[lv.name for lv in Level],
                                 colors=[LEVEL_COLORS[lv] for lv in Level])


def run_time(t_ns: int, t0_ns: int | None) -> str:
    """``+h:mm:ss.ss`` of ``t_ns`` since ``t0_ns`` (None: ``t_ns`` itself, +0).

    Parameters
    ----------
    t_ns : int
        Log time [ns].
    t0_ns : int or None
        The recording's first log time [ns].

    Returns
    -------
    str
    """
    s = max(t_ns - (t0_ns or t_ns), 0) * 1e-9
    return f'+{int(s // 3600)}:{int(s % 3600 // 60):02d}:{s % 60:05.2f}'


class EventLog:
    """The level of each label now, its lane and the text-log lines.

    Parameters
    ----------
    rr : module
        The ``rerun`` SDK.
    parts : PartWriter
        The recording (its stream ``rec``, static content, log time).
    modes : list of int
        The monitored modes (1-based): ``levels/mode_<j>``.

    Attributes
    ----------
    levels : dict
        Label -> Level now.
    """

    def __init__(self, rr, parts, modes):
        self.rr, self.parts, self.modes = rr, parts, list(modes)
        self.levels: dict[str, Level] = {}

    def level_entity(self, label: str, names) -> str:
        """``levels/mode_<j>`` for a monitored mode's label, else ``levels/<label>``.

        Parameters
        ----------
        label : str
            A level's label (a mode's, ``overall``, ...).
        names : list of str
            The monitored modes' labels (empty while unknown).

        Returns
        -------
        str
        """
        if label in names:
            return f'levels/mode_{self.modes[names.index(label)]}'
        return 'levels/' + ''.join(ch if ch.isalnum() else '_' for ch in label)

    def changes(self, t_ns: int, changes, names) -> None:
        """Level changes to their lanes and to ``warnings`` (the first OK is not a change).

        Parameters
        ----------
        t_ns, changes
            As in :meth:`.logger.RerunLogger.log_changes`.
        names : list of str
            The monitored modes' labels (empty while unknown).
        """
        rr, parts = self.rr, self.parts
        parts.time(t_ns)
        for c in changes:
            self.levels[c.label] = Level(c.new)
            entity = self.level_entity(c.label, names)
            if entity not in parts.static:
                parts.log_static(entity, level_states(rr))
            parts.rec.log(entity, rr.StateChange(state=level_name(c.new)))
            if c.old == START and c.new == Level.OK:
                continue
            parts.rec.log('warnings', rr.TextLog(
                f'{run_time(t_ns, parts.t0_ns)}  {c.label}: {level_name(c.old)} -> '
                f'{level_name(c.new)}: {c.message}',
                level=TEXT_LEVEL.get(Level(c.new), level_name(c.new))))

    def text(self, t_ns: int, text: str, level: str = 'INFO',
             informational: bool = False) -> None:
        """A line in ``warnings``, or in ``events/informational``.

        Parameters
        ----------
        t_ns, text, level, informational
            As in :meth:`.logger.RerunLogger.log_text`.
        """
        self.parts.time(t_ns)
        self.parts.rec.log('events/informational' if informational else 'warnings',
                           self.rr.TextLog(f'{run_time(t_ns, self.parts.t0_ns)}  {text}',
                                           level=level))
