"""RerunLogger: the monitor's run as a Rerun recording (adapter layer; rerun-sdk 0.41 API).

Timeline ``time`` = message log time. Static entities are logged when the recording opens and
again when a rebuild is in service (so the live node's views have data before the first
sample): the Campbell diagram ``campbell/...`` (:mod:`.campbell`), the zone tables
``zones/...`` (:mod:`.tables`), the mode shapes ``mode_shapes/...`` (:mod:`.shapes`) and the
series' styles. Temporal entities: the operating point ``campbell/now`` (at most every
``NOW_PERIOD_S`` of log time; it moves with the time cursor), the NF series ``nf/...``
(:mod:`.series`), ``speed`` (at most every ``OMEGA_PERIOD_S``), the level lanes and text logs
(:mod:`.events`). The recording's parts, flushes and finishing are :mod:`.parts`'; the layout
is :mod:`.blueprint`'s.
"""
from __future__ import annotations

from functools import partial

import numpy as np

from ...monitor.levels import Level
from .blueprint import blueprint
from .campbell import CampbellAxes, CampbellScene, mesh_order_lines, split_zones
from .events import EventLog
from .parts import LogTimeRate, PartWriter, quiet_footer_warning
from .series import NfSeries
from .shapes import mode_shape_entities
from .tables import zone_table_entities

__all__ = ['RerunLogger']


def _of_parts(name: str, doc: str) -> property:
    """A read-only attribute of the logger that is its :class:`.parts.PartWriter`'s."""
    return property(lambda self: getattr(self.parts, name), doc=doc)


class RerunLogger:
    """Writes an .rrd file (and optionally streams to a viewer at ``connect_url``).

    Parameters
    ----------
    path : path-like
        The first part's file; later parts are ``<stem>.<i>.rrd`` beside it.
    modes : list of int
        The monitored elastic modes (1-based, positive-frequency members).
    k_max : int
        Harmonics 0 < |k| <= k_max of the NF views.
    connect_url : str or None
        Also stream to a viewer at this gRPC url.
    application_id : str
        The recording's application id.
    rotate_s : float
        New part every ``rotate_s`` seconds of log time (0: never).
    flush_timeout_s : float
        > 0 (replay): wait that long for the sink at each flush tick; 0 (live): never wait.
    nf_error : float
        The ERROR threshold of NF (drawn with nf_warn of the zone map in the NF views).
    write_footer : bool or None
        Write the RRD footer (a manifest of every chunk, for random access) when a part is
        closed. The SDK keeps that manifest in memory while the part is open, ~0.4-2 KiB per
        chunk, i.e. ~0.4 MiB/min for the live node's ~10 entities flushed every 2 s; so the
        live node (``flush_timeout_s`` = 0, the default None) writes none and its memory stays
        flat however long it runs. Each of its parts gets the footer when it is closed
        (:func:`.parts.finish_part`: ``rerun rrd optimize``, which also compacts the chunks,
        ~3x smaller); a part the process could not finish (killed) loads all the same,
        without random access. A replay (a bounded run) writes the footer itself.
    stages : list of str
        A drivetrain's stages (per-stage NF views); one stage or none: a single stage.
    pairs : list of str
        Cross-stage pairs ``a:b`` (their two-frequency NF views).

    Attributes
    ----------
    parts : PartWriter
        The recording's parts, static content and log time.
    series : NfSeries
        The NF and speed series.
    events : EventLog
        The levels now, their lanes and the text logs.
    rates : LogTimeRate
        The rate limits in log time of speed, thresholds and the operating point.
    """

    OMEGA_PERIOD_S = 0.1        # speed at 10 Hz of log time (the bag has every sample)
    NOW_PERIOD_S = 1.0          # operating point on the Campbell diagram at 1 Hz
    THRESHOLD_PERIOD_S = 2.0    # the NF threshold lines: a point per batching tick

    # the recording's state, as before the split (the parts hold it)
    rec = _of_parts('rec', "The open part's ``RecordingStream``.")
    paths = _of_parts('paths', "The parts' files so far, in order.")
    recording_id = _of_parts('recording_id', 'The recording id every part shares.')
    write_footer = _of_parts('write_footer', "Whether the SDK writes each part's footer "
                             '(else :meth:`close` finishes the part).')
    finish_error = _of_parts('finish_error', "Why the last part has no footer ('' if it has).")

    def __init__(self, path, modes, k_max: int = 3, connect_url: str | None = None,
                 application_id: str = 'gear_modal_ros', rotate_s: float = 3600.0,
                 flush_timeout_s: float = 0.0, nf_error: float = 0.3,
                 write_footer: bool | None = None, stages=(), pairs=()):
        quiet_footer_warning()
        import rerun as rr
        self.rr = rr
        self.modes = list(modes)
        self.stages = list(stages) if len(stages) > 1 else []   # a drivetrain's stages
        self.pairs = list(pairs)                                  # its cross-stage pairs
        self.k_max = k_max
        self.axes: CampbellAxes | None = None
        self.rpm_per_rad_s = float('nan')
        self.rates = LogTimeRate()
        self.series = NfSeries(self.modes, k_max, self.stages, self.pairs, nf_error)
        self.parts = PartWriter(rr, path, partial(blueprint, self.modes, k_max, self.stages,
                                                  self.pairs),
                                application_id=application_id, connect_url=connect_url,
                                rotate_s=rotate_s, flush_timeout_s=flush_timeout_s,
                                write_footer=write_footer)
        self.events = EventLog(rr, self.parts, self.modes)
        self._scene: CampbellScene | None = None
        self._now = None                        # (Omega, frequencies) of the operating point

    def _log_static(self, entities):
        for entity, archetypes in entities:
            self.parts.log_static(entity, *archetypes)

    # ---- static content: zone map, Campbell diagram, mode shapes
    def log_zones(self, zone_map, rpm_per_rad_s: float, monitored_range_rad_s=None,
                  nf_error: float | None = None):
        """The zone map: Campbell diagram (modes, mesh orders, zone bands) and zone tables.

        Parameters
        ----------
        zone_map : ZoneMap
        rpm_per_rad_s : float
            Wheel-shaft rpm per rad/s of mesh frequency.
        monitored_range_rad_s : (float, float) or None
            Zones outside it are informational (grey, in their own table); None: the map's
            range.
        nf_error : float or None
            The ERROR threshold drawn in the NF views (None: keep the one given before).
        """
        lo, hi = monitored_range_rad_s or zone_map.omega_range
        self.rpm_per_rad_s = float(rpm_per_rad_s)
        self.series.nf_warn = float(zone_map.settings.nf_warn)
        if nf_error is not None:
            self.series.nf_error = float(nf_error)
        lines = mesh_order_lines(zone_map)
        self.axes = CampbellAxes.for_zone_map(zone_map, self.modes, rpm_per_rad_s,
                                              [m for m, _, _ in lines])
        self._style_nf(zone_map.reference_hz, zone_map.settings.harmonics)
        self._scene = CampbellScene(self.rr, self.axes, self.series.names())
        zones = split_zones(zone_map.zones, (lo, hi))
        self._log_static(self._scene.static(zone_map, self.modes, lines, zones, (lo, hi))
                         + self._scene.now_style()
                         + zone_table_entities(self.rr, zones, rpm_per_rad_s, (lo, hi)))

    def log_mode_shapes(self, basis, dof_names=None):
        """One shape per monitored mode over the DOFs (static): the mean over one mesh period
        of the displacement part of r_j(theta), phase-aligned and normalised to 1, with its
        range over the period as a band.

        Parameters
        ----------
        basis : Basis
            The basis whose mode shapes are drawn.
        dof_names : list of str or None
            Names of the DOFs (None: ``q1``, ``q2``, ...).
        """
        self._log_static(mode_shape_entities(self.rr, basis, self.modes, dof_names))

    def _style_nf(self, reference_hz, n: int):
        self._log_static(self.series.styles(self.rr, reference_hz, n))

    # ---- temporal content
    def omega_due(self, t_ns: int) -> bool:
        """A speed row at ``t_ns`` would be kept (:meth:`log_omega`'s rate limit; the caller
        may ask on another thread first: the check is then done once, here).

        Parameters
        ----------
        t_ns : int
            Log time [ns].

        Returns
        -------
        bool
        """
        return self.rates.due('omega', t_ns, self.OMEGA_PERIOD_S)

    def log_omega(self, t_ns: int, omega: float, due: bool = False):
        """Omega [rad/s] and the wheel shaft [rpm] (rate-limited in log time).

        Parameters
        ----------
        t_ns : int
            Log time [ns].
        omega : float
            Mesh frequency [rad/s].
        due : bool
            The caller already asked :meth:`omega_due` (and it was due).
        """
        if not (due or self.omega_due(t_ns)):
            return
        self.parts.scalars('speed', t_ns, (omega, omega * self.rpm_per_rad_s))

    def log_basis(self, t_ns: int, basis):
        """NF now (log10, per mode and harmonic, the worst, the thresholds) and the operating
        point on the Campbell diagram.

        Parameters
        ----------
        t_ns : int
            Log time [ns].
        basis : Basis
            The basis now.
        """
        if self.series.reference_hz is None:
            self._style_nf(basis.reference_hz, basis.n)
        for entity, values in self.series.rows(basis):
            self.parts.scalars(entity, t_ns, values)
        thresholds = self.rates.due('thresholds', t_ns, self.THRESHOLD_PERIOD_S)
        now = self._scene is not None and self.rates.due('now', t_ns, self.NOW_PERIOD_S)
        if thresholds or now:                   # logged directly: at this log time
            self.parts.time(t_ns)
        if thresholds:
            self.rec.log('nf/thresholds', self.rr.Scalars(self.series.thresholds()))
        if now:
            self._log_now(basis.omega_rad_s,
                          basis.frequencies_hz[np.asarray(self.modes) - 1])

    def _log_now(self, omega: float, f_hz):
        self._now = (omega, f_hz)
        levels = [self.events.levels.get(n, Level.OK) for n in self.series.names()]
        for entity, archetypes in self._scene.now(omega, f_hz, levels):
            self.rec.log(entity, *archetypes)

    def log_changes(self, t_ns: int, changes):
        """Level changes to ``levels/...`` (a lane each in the state timeline) and to
        ``warnings`` (levels by name; the first OK is not a change).

        Parameters
        ----------
        t_ns : int
            Log time [ns].
        changes : list
            Level changes (``label``, ``old``, ``new``, ``message``).
        """
        self.events.changes(t_ns, changes, self.series.names())
        if changes and self._now is not None:
            self._log_now(*self._now)              # the operating point's colours follow

    def log_text(self, t_ns: int, text: str, level: str = 'INFO', informational: bool = False):
        """A line in the ``warnings`` text log (zone events, rebuilds, failures), or in
        ``events/informational`` for zone events outside the monitored range.

        Parameters
        ----------
        t_ns : int
            Log time [ns].
        text : str
            The line.
        level : str
            Its text-log level.
        informational : bool
            A zone event outside the monitored range.
        """
        self.events.text(t_ns, text, level, informational)

    def close(self):
        """Flush and close the recording (blocks until the file sink has it)."""
        self.parts.close()

    def abandon(self):
        """The recording cannot be finished (storage stuck or full): do not let the SDK's
        exit handler wait for it, so the process ends in bounded time."""
        self.rr.unregister_shutdown()
