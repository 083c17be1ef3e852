"""Replay a recorded bag through the monitoring session (``gear-modal replay BAG``).

The speed topic is found by name (the configured sources, or ``--topic``) or by type
(std_msgs/Float64, Float32, sensor_msgs/JointState); several candidates are an error listing
them. Messages are processed in log-time order, segment by segment (:func:`_in_segments`), as
fast as possible, with the live node's evaluation rules (every sample, plus a STALE check when
the input pauses), so the same bag gives the same warnings as the live node. Where the log time
goes backwards (a recorder's clock stepped back, a looping ``/clock``) the session starts a new
segment, as the live node does. Each message is decoded by its own channel's type: a speed
topic that also carries another type never has those messages read as speeds (each is counted
as ``wrong type <type>``). Outputs go to an MCAP bag and an .rrd like the node's.
"""
from __future__ import annotations

import threading
import time

from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from rclpy.serialization import deserialize_message

from ..errors import GearModalError, ReplayError
from ..io.bag import read_bag
from ..io.builds import build_monitor
from ..io.progress import bar
from ..monitor.session import TICK_S, InlineBuilds, MonitorBuild, MonitorSession, went_back
from ..monitor.settings import MonitorSettings
from ..monitor.sources import SPEED_TYPES, TORQUE_TYPES, SpeedSource
from .messages import decode_speed, message_class
from .outputs import MonitorOutputs, input_statuses, open_outputs

__all__ = ['ReplayResult', 'choose_source', 'replay']


@dataclass
class ReplayResult:
    """What a replay did: the source used, the level and load changes, the counts."""

    source: SpeedSource
    changes: list = field(default_factory=list)
    samples: int = 0
    skipped: int = 0
    problems: list = field(default_factory=list)
    run_dir: Path | None = None
    start_ns: int = 0
    load_changes: list = field(default_factory=list)     # (log time ns, pinion torque N m)
    events: list = field(default_factory=list)           # ZoneEvent: zones entered and left
    unfinished: list = field(default_factory=list)       # outputs that could not be finished
    # CPU time [s]: the replay loop's thread ('loop', the basis updates' share in 'basis'),
    # and the bag and recording writer threads ('bag', 'rerun')
    cpu_s: dict = field(default_factory=dict)
    # every speed or torque message not used, by reason (e.g. 'jump', 'wrong type
    # std_msgs/msg/String', 'undecodable'): reason -> count
    rejections: dict = field(default_factory=dict)
    # times the log time went backwards: (log time ns after the reversal, seconds back); each
    # starts a new segment (trend and levels re-anchored)
    time_reversals: list = field(default_factory=list)

    @property
    def rejected(self) -> int:
        """How many input messages were not used (the sum of :attr:`rejections`)."""
        return sum(self.rejections.values())


def choose_source(topics: dict, cfg: MonitorSettings, topic: str | None = None) -> SpeedSource:
    """Pick the speed topic of a bag: by name, else by type. ``topics``: topic -> (type, n)."""
    listing = ', '.join(f'{t} [{ty}] ({n})' for t, (ty, n) in sorted(topics.items())) or 'none'
    configured = {s.topic: s for s in cfg.sources()}
    if topic is not None:
        if topic not in topics:
            raise ReplayError(f'topic {topic} is not in the bag; it holds: {listing}')
        ty = topics[topic][0]
        if ty not in SPEED_TYPES:
            raise ReplayError(f'topic {topic} has type {ty}, not a speed type '
                              f'({", ".join(SPEED_TYPES)})')
        src = configured.get(topic) or SpeedSource(topic, ty, cfg.sources()[0].unit)
        return SpeedSource(src.topic, ty, src.unit, src.ratio, src.joint_name)
    for s in cfg.sources():                      # configured names, primary first
        if s.topic in topics and topics[s.topic][1] > 0:
            if topics[s.topic][0] != s.msg_type:
                raise ReplayError(f'topic {s.topic} has type {topics[s.topic][0]} in the bag, '
                                  f'configured as {s.msg_type}')
            return s
    cands = [t for t, (ty, n) in topics.items() if ty in SPEED_TYPES and n > 0]
    if not cands:
        raise ReplayError(f'no speed topic (none of {", ".join(configured)} and no topic of '
                          f'type {", ".join(SPEED_TYPES)}); the bag holds: {listing}')
    if len(cands) > 1:
        raise ReplayError('several candidate speed topics: '
                          + ', '.join(f'{t} [{topics[t][0]}]' for t in sorted(cands))
                          + '; choose one with --topic')
    t = cands[0]
    base = cfg.sources()[0]
    return SpeedSource(t, topics[t][0], base.unit, base.ratio, base.joint_name)


class _ReplayOutputs(MonitorOutputs):
    """The outputs of a replay, also keeping the level changes and the load changes."""

    def bind(self, res: ReplayResult, observer=None):
        self.res, self.clock_ns, self.observer = res, 0, observer
        return self

    def on_step(self, t_ns, step):
        super().on_step(t_ns, step)
        self.res.changes.extend(step.changes)
        self.res.events.extend(step.events)
        if self.observer is not None:
            self.observer.on_step(step)

    def on_build(self, build: MonitorBuild):
        super().on_build(build)
        if build.torque_N_m is not None:
            self.res.load_changes.append((self.clock_ns, build.torque_N_m))


def _torque_topic(contents, settings: MonitorSettings, model) -> str | None:
    """The bag's torque topic to replay, or None (not set, or the model has no load tables)."""
    topic = settings.inputs.torque_topic
    if not topic or not model.load_dependent:
        return None
    if topic in contents.topics and contents.topics[topic][0] != settings.inputs.torque_type:
        raise ReplayError(f'torque topic {topic} has type {contents.topics[topic][0]} in the '
                          f'bag, configured as {settings.inputs.torque_type}')
    return topic


def replay(bag_path, cfg: MonitorSettings, out_dir, topic: str | None = None,
           node_name: str = 'gear_modal_monitor', progress: bool = False,
           first: MonitorBuild | None = None, observer=None) -> ReplayResult:
    """Replay a bag through the monitoring session, as the live node would have run it.

    Parameters
    ----------
    bag_path : path-like
        A rosbag2 directory or .mcap file.
    cfg : MonitorSettings
    out_dir : path-like
        Replaces ``output_dir``: the replay's bag and .rrd go to ``out_dir/replay_<bag>``.
    topic : str or None
        The speed topic (default: the configured one, else the only speed-typed topic).
    first : MonitorBuild or None
        The model and zone map built for ``cfg`` already (a fleet builds them once per
        model); default: built here.
    observer : callable or None
        ``observer(session)``, called once the session exists, returns an object given
        every evaluation (``on_step(step)``) and every load sample (``on_torque(t_s,
        pinion torque N m)``), e.g. an :class:`~gear_modal_ros.monitor.exposure.
        ExposureCollector`.

    Returns
    -------
    ReplayResult

    Raises
    ------
    ReplayError
        No usable speed topic, or a topic type that does not match the configuration.
    """
    contents = read_bag(bag_path, order='recorded')
    types = _types(contents)
    src = choose_source(_topic_types(contents, types, cfg), cfg, topic)
    res = ReplayResult(src, problems=list(contents.problems))
    settings = cfg.replace(output_dir=str(out_dir))
    if first is None:
        first = build_monitor(settings, progress=progress)
    torque_topic = _torque_topic(contents, settings, first.model)
    msgs = _in_segments([m for m in contents.messages if m.topic in (src.topic, torque_topic)])
    res.problems += _mixed_types(types, (src.topic, torque_topic))
    # a new folder per replay: the bag's name and the time (a replay never overwrites another)
    name = ('replay_' + Path(bag_path).name.replace('.mcap', '') + '_'
            + datetime.now().strftime('%Y%m%d_%H%M%S_%f'))
    out, res.run_dir = open_outputs(settings, node_name, name, first, live=False,
                                    cls=_ReplayOutputs)
    session = None
    try:                          # from here on an interrupt still finishes both logs
        session = MonitorSession(first, build_monitor, out, InlineBuilds(), sources=[src])
        out.bind(res, observer(session) if observer is not None else None)
        out.extra_statuses = input_statuses(out, session)
        cpu0 = time.thread_time()
        _run(session, out, msgs, src, torque_topic, res, progress)
        res.cpu_s['loop'] = time.thread_time() - cpu0
    finally:
        status = out.logging_status()
        out.close(timeout_s=10.0)
        res.cpu_s.update(out.sink_cpu_s)
        if session is not None:
            res.cpu_s['basis'] = session.pipe.basis_cpu_s
            session.close()
        _account(session, res)
    res.problems += out.log_errors + ([status[1]] if status else [])
    res.unfinished = list(out.unfinished)
    return res


def _account(session: MonitorSession, res: ReplayResult):
    """The session's unused messages and time reversals into the result and its notes."""
    res.rejections = session.not_used()
    res.time_reversals = [(round(t * 1e9), back) for t, back in session.time_reversals]
    if res.time_reversals:
        res.problems.append(
            f'the log time went back {len(res.time_reversals)} time(s) ('
            + ', '.join(f'{back:.3f} s at t = {(t - res.start_ns) * 1e-9:.2f} s'
                        for t, back in res.time_reversals[:5])
            + (', ...' if len(res.time_reversals) > 5 else '')
            + '): each starts a new segment (trend, holds and basis start again)')
    if res.rejections:
        res.problems.append(f'{res.rejected} input messages not used: ' + ', '.join(
            f'{why} {n}' for why, n in sorted(res.rejections.items(),
                                              key=lambda kv: (-kv[1], kv[0]))))


def _in_segments(msgs: list) -> list:
    """The messages in log-time order within each segment, the segments in recorded order.

    A topic's segment grows by one wherever its recorded messages go back in log time
    (:func:`~..monitor.session.went_back`: a clock stepped back). A bag whose clock
    never went back is in plain log-time order (whatever order a writer put the topics in);
    one whose clock did is replayed as it was received, each segment after the other."""
    seg, newest = {}, {}
    keys = []
    for i, m in enumerate(msgs):
        top = newest.get(m.topic)
        if went_back(m.log_time_ns, top):
            seg[m.topic] = seg.get(m.topic, 0) + 1
            top = None
        newest[m.topic] = m.log_time_ns if top is None else max(top, m.log_time_ns)
        keys.append((seg.get(m.topic, 0), m.log_time_ns, i))
    return [msgs[k[2]] for k in sorted(keys)]


def _types(contents) -> dict[str, dict[str, int]]:
    """topic -> {message type: count} over the messages read (a topic may hold several)."""
    out: dict[str, dict[str, int]] = {}
    for m in contents.messages:
        per = out.setdefault(m.topic, {})
        per[m.type] = per.get(m.type, 0) + 1
    return out


def _topic_types(contents, types: dict, cfg: MonitorSettings) -> dict:
    """``contents.topics`` (topic -> (type, count)) with, for a topic holding several types,
    the configured type if it is one of them."""
    want = {s.topic: s.msg_type for s in cfg.sources()}
    want.setdefault(cfg.inputs.torque_topic, cfg.inputs.torque_type)
    out = dict(contents.topics)
    for t, per in types.items():
        if len(per) > 1 and want.get(t) in per:
            out[t] = (want[t], out[t][1])
    return out


def _mixed_types(types: dict, topics) -> list[str]:
    """A note per replayed topic that holds messages of several types."""
    return [f'{t} holds messages of several types: '
            + ', '.join(f'{ty or "(no schema)"} ({n})' for ty, n in sorted(types[t].items()))
            + '; each is decoded by its own type (a type that is not a speed is not used)'
            for t in topics if t in types and len(types[t]) > 1]


#: a stop asked for (SIGTERM, Ctrl-C) while a replay loop runs: the loop ends at the next
#: message, never inside a compiled kernel or a writer (an exception raised there by a
#: signal handler can surface as a SystemError instead of the interrupt)
_STOP = threading.Event()
_LOOPS = []                       # replay loops running in this process


def request_stop() -> bool:
    """Ask the running replay loop to stop at its next message (it raises
    KeyboardInterrupt there). Returns False if no loop runs: the caller interrupts itself."""
    if not _LOOPS or _STOP.is_set():
        return False                      # a second request: interrupt at once
    _STOP.set()
    return True


def _run(session: MonitorSession, out: _ReplayOutputs, msgs, src: SpeedSource,
         torque_topic, res: ReplayResult, progress: bool):
    """The replay loop (see :func:`_loop`), stoppable by :func:`request_stop`."""
    _STOP.clear()
    _LOOPS.append(True)
    try:
        _loop(session, out, msgs, src, torque_topic, res, progress)
    finally:
        _LOOPS.pop()
        _STOP.clear()


def _loop(session: MonitorSession, out: _ReplayOutputs, msgs, src: SpeedSource,
          torque_topic, res: ReplayResult, progress: bool):
    """Every message in the order :func:`_in_segments` gave, with the live node's timer."""
    speed_as = _Decoders(src)
    speed = [m for m in msgs if m.topic == src.topic]
    res.start_ns = min((m.log_time_ns for m in speed), default=0)
    # a node started before its input reports STALE until the first sample
    if speed:
        session.tick(speed[0].log_time_ns - 1)
    stale_after_ns = int((session.settings.prediction.stale_s + TICK_S) * 1e9)
    last_ns = None
    for m in _progress(msgs, progress):
        if _STOP.is_set():
            raise KeyboardInterrupt
        out.clock_ns = m.log_time_ns
        out.log_input(m.topic, m.type, m.data, m.log_time_ns)
        if m.topic == torque_topic:
            _feed_torque(session, out, m)
            continue
        if last_ns is not None and last_ns + stale_after_ns < m.log_time_ns:
            session.tick(last_ns + stale_after_ns)      # the live node's timer in a pause
        value, why = speed_as.value(m)
        if why:
            res.skipped += 1
            session.count(why, t_s=m.log_time_ns * 1e-9)
            continue
        session.feed_sample(m.log_time_ns, value)
        res.samples += 1
        last_ns = m.log_time_ns
    if last_ns is not None:
        session.tick(last_ns + stale_after_ns)


class _Decoders:
    """A speed topic's messages, each decoded by its own type (a channel of another speed
    type reads as that type; one of a type that is no speed is never a speed)."""

    def __init__(self, src: SpeedSource):
        self.src, self._by_type = src, {}

    def value(self, m) -> tuple[float | None, str]:
        """(speed, '') or (None, why it is not used)."""
        got = self._by_type.get(m.type)
        if got is None:
            got = self._by_type[m.type] = self._decoder(m.type)
        if isinstance(got, str):
            return None, got
        value = decode_speed(got[0], m.data, got[1])
        return (None, 'undecodable') if value is None else (value, '')

    def _decoder(self, type_name: str):
        if type_name not in SPEED_TYPES:
            return f'wrong type {type_name or "(no schema)"}'
        try:
            s = self.src
            return SpeedSource(s.topic, type_name, s.unit, s.ratio, s.joint_name), \
                message_class(type_name)
        except GearModalError:          # a JointState channel without a joint name to read
            return f'wrong type {type_name} (no joint name)'


def _feed_torque(session: MonitorSession, out: _ReplayOutputs, m):
    """A recorded torque, decoded by its own type (Float64 or Float32), to the session."""
    t_s = m.log_time_ns * 1e-9
    if m.type not in TORQUE_TYPES:
        session.count(f'torque wrong type {m.type or "(no schema)"}', t_s=t_s)
        return
    value = _decode(m, message_class(m.type), lambda msg: float(msg.data))
    if value is None:
        session.count('torque undecodable', t_s=t_s)
        return
    torque = session.feed_torque(m.log_time_ns, value)      # the pinion torque, or None
    if out.observer is not None and torque is not None:
        out.observer.on_torque(t_s, torque)


def _decode(m, cls, value_of):
    """The value in a recorded message, or None if it does not decode."""
    try:
        return value_of(deserialize_message(m.data, cls))
    except Exception:  # noqa: BLE001 - a damaged message is skipped and counted
        return None


def _progress(msgs, progress: bool):
    return bar(msgs, 'replay') if progress else msgs
