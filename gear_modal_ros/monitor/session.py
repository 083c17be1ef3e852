"""The monitoring session shared by the live node and the bag replay (no files, no ROS).

samples (time, measured speed) -> mesh frequency Omega -> predictor (trend, zones, graded
states) and, when Omega has moved by more than the deadband, an incremental basis update by the
continuation tracker (Taylor-sorted continuation, paper Eq. 20). The warnings depend only on
the sequence of (time, Omega) samples and evaluation times, so the same bag gives the same
warnings live and in replay.

Heavy work (a zone map for new settings, a model rebuilt for a new load) never runs on the
sample path: :class:`MonitorSession` hands it to an executor and keeps monitoring with the
running model until the result is ready, then swaps it in between two samples. The live node
uses a background thread (:class:`BackgroundBuilds`), the replay runs builds at once
(:class:`InlineBuilds`), so a replay is deterministic and the new load applies at the sample
that asked for it.

What the session produces goes to a :class:`SessionSink` (publish, log, record).
"""
from __future__ import annotations

import math
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass, replace
from typing import Callable, Protocol

import numpy as np

from ..core.continuation import ContinuationTracker
from ..core.lattice import LatticeTracker
from ..core.stages import StageTrackers
from ..errors import GearModalError
from .cross_zones import stage_pair
from .levels import START, Level
from .prediction import ResonancePredictor
from .settings import BY_NAME, MonitorSettings
from .sources import SpeedSource

__all__ = ['TICK_S', 'REVERSAL_S', 'went_back', 'RECENT_S', 'BACKLOG_EVALUATE_S', 'StateChange',
           'ZoneEvent', 'PipelineStep', 'MonitorPipeline', 'MonitorBuild', 'SessionSink',
           'InlineBuilds', 'BackgroundBuilds', 'MonitorSession']

#: the live node's timer period: a STALE check while no sample arrives [s]
TICK_S = 0.25
#: a sample or timer tick earlier than the newest time seen by more than this is a time
#: reversal and starts a new segment (a looping ``/clock``, a bag whose log time jumps back);
#: less is reordering, which the trend window absorbs [s]
REVERSAL_S = TICK_S


def went_back(t_ns: int, newest_ns: int | None) -> bool:
    """``t_ns`` lies more than :data:`REVERSAL_S` before ``newest_ns``: a time reversal (the
    one rule of the session, the replay's segments and the outputs' rate limits)."""
    return newest_ns is not None and t_ns < newest_ns - REVERSAL_S * 1e9


#: an input problem (a rejected sample, a loss, a time reversal) keeps the speed input at
#: WARN for this long after it was last seen [s]
RECENT_S = 10.0
#: while live samples queue up (after a stall, a dense re-anchor), the states are evaluated at
#: most this often in sample time [s]: the backlog drains at the trend's cost (~25 us a sample)
#: instead of an evaluation's, and a level change still shows within this time
BACKLOG_EVALUATE_S = 0.1


@dataclass
class StateChange:
    """A mode's level changed.

    Parameters
    ----------
    t_s : float
        Sample time [s].
    mode : int
        1-based mode number; 0 is the overall state.
    label : str
    old, new : int
        Levels; ``old`` is START (-1) at the first evaluation.
    message : str
        The record's message at the change.
    """

    t_s: float
    mode: int
    label: str
    old: int
    new: int
    message: str


@dataclass
class ZoneEvent:
    """Omega entered or left a zone of a mode.

    Parameters
    ----------
    t_s : float
        Sample time [s].
    mode : int
        1-based mode number.
    label : str
    event : str
        ``entered`` or ``left``.
    cause : str
        The zone's mechanism.
    omega_rad_s, shaft_rpm : float
        The smoothed mesh frequency and shaft speed at the event.
    informational : bool
        The zone lies outside the monitored range.
    """

    t_s: float
    mode: int
    label: str
    event: str
    cause: str
    omega_rad_s: float
    shaft_rpm: float
    informational: bool = False


class PipelineStep:
    """One evaluation: the state of every elastic mode, its level changes and zone events;
    the records (what is published) are built from the states only when asked for.

    Parameters
    ----------
    t_s : float
        Sample time [s].
    decision : Decision
        The predictor's evaluation (:meth:`ResonancePredictor.decide_lazy`): its levels at
        once, its per-mode states when first asked for.
    predictor : ResonancePredictor
        Builds the records from the states.
    changes : list of StateChange
    events : list of ZoneEvent
        Zones entered or left at this evaluation.

    Attributes
    ----------
    states : list of ModeState
        One per elastic mode (built at the first access).
    records : list of WarningRecord
        One per elastic mode (built at the first access).
    overall : WarningRecord
        The worst of them (mode 0).
    level : int
        The overall level (without building the records).
    """

    def __init__(self, t_s: float, decision, predictor, changes=None, events=None):
        self.t_s, self._decision, self._predictor = t_s, decision, predictor
        self.changes = [] if changes is None else changes
        self.events = [] if events is None else events
        self._built = None

    @property
    def states(self) -> list:
        return self._decision.states

    def _records(self):
        if self._built is None:
            self._built = self._predictor.records(self.states)
        return self._built

    @property
    def records(self) -> list:
        return self._records()[0]

    @property
    def overall(self):
        return self._records()[1]

    @property
    def level(self) -> int:
        return int(self._decision.levels.max(initial=0))


def basis_tracker(model, n: int, zones=None):
    """The basis continuation of ``model``: one tracker, or for a drivetrain one per stage
    at its own multiple of Omega (:class:`~..core.stages.StageTrackers`) and a lattice tracker
    per pair of ``zones.cross_stage_pairs`` (:class:`~..core.lattice.LatticeTracker`)."""
    if not model.is_drivetrain:
        return ContinuationTracker(model.system().elastic(), n)
    reds = {st: model.stage_model(st).system().elastic() for st in model.stages}
    pairs = {p: LatticeTracker(stage_pair(model, p, zones.lattice_harmonics, reds)[0])
             for p in (zones.pairs() if zones is not None else [])}
    return StageTrackers(reds, model.stage_scales(), n, pairs)


def _lattice(settings: MonitorSettings) -> tuple:
    s = settings.zones
    return tuple(s.pairs()), s.lattice_harmonics


class MonitorPipeline:
    """Predictor plus continuation tracker for one model and zone map.

    Parameters
    ----------
    model : GearModel
    zone_map : ZoneMap
    settings : MonitorSettings
    """

    def __init__(self, model, zone_map, settings: MonitorSettings):
        self.model = model
        self.zone_map = zone_map
        self.settings = settings
        self._teeth = (None, 0.0)               # (model, its omega_per_speed)
        self.predictor = ResonancePredictor(zone_map, settings.prediction, self.wheel_teeth)
        self.tracker = basis_tracker(model, settings.zones.harmonics, settings.zones)
        self._levels: dict[int, int] = {}
        self.reanchors = 0
        self.basis_cpu_s = 0.0                  # CPU time of the basis updates [s]
        self._last_basis_t: float | None = None
        self._last_eval_t: float | None = None

    @property
    def wheel_teeth(self) -> float:
        """Omega per unit speed of the shaft the sources measure: the wheel's teeth, or for a
        drivetrain the first stage's mesh frequency per unit input speed
        (:attr:`GearModel.omega_per_speed`; kept per model: every sample asks)."""
        model, teeth = self._teeth
        if model is not self.model:
            self._teeth = model, teeth = self.model, self.model.omega_per_speed
        return teeth

    def swap(self, model, zone_map, settings: MonitorSettings):
        """Continue with a rebuilt model, zone map or settings; the speed trend, the levels
        and their hysteresis carry over; a new model re-anchors the tracker densely."""
        if (model is not self.model or settings.harmonics != self.tracker.n
                or _lattice(settings) != _lattice(self.settings)):
            self.tracker = basis_tracker(model, settings.harmonics, settings.zones)
        self.model, self.zone_map, self.settings = model, zone_map, settings
        self.predictor.use(zone_map, settings.prediction, self.wheel_teeth)

    def add_omega(self, t_s: float, omega_rad_s: float) -> bool:
        """Feed a sample to the trend; False if it was rejected (counted by the predictor)."""
        ok = self.predictor.add_speed(t_s, omega_rad_s)
        if ok and self.predictor.recovered_after_gap:
            # back after an input gap: re-anchor densely, never continue from a far Omega,
            # and do not mix the old samples into the new trend
            self.predictor.recovered_after_gap = False
            self.tracker.reset()
            self.predictor.trend.clear()
            self.predictor.trend.add(t_s, float(omega_rad_s))
            self.reanchors += 1
        return ok

    def new_segment(self, t_s: float):
        """Time went back to ``t_s``: the trend, the holds and the basis continuation start
        again (:meth:`ResonancePredictor.new_segment`); the levels carry over."""
        self.predictor.new_segment(t_s)
        self.tracker.reset()
        self._last_eval_t = self._last_basis_t = None

    def evaluate_due(self, t_s: float, backlog: bool = False) -> bool:
        """Evaluate this sample? At most once per ``evaluate_period_s`` of sample time; with
        a ``backlog`` (more samples wait) only once per :data:`BACKLOG_EVALUATE_S`."""
        last = self._last_eval_t
        period = self.settings.session.evaluate_period_s
        if backlog:
            period = max(period, BACKLOG_EVALUATE_S)
        return last is None or t_s - last >= period or t_s < last

    def evaluate(self, t_s: float) -> PipelineStep:
        """Graded states at ``t_s`` and the level changes since the last evaluation (records
        are built only for a change)."""
        self._last_eval_t = t_s
        pred = self.predictor
        d = pred.decide_lazy(t_s)
        step = PipelineStep(t_s, d, pred)
        levels = list(zip(d.modes, d.levels.tolist())) + [(0, step.level)]
        if any(self._levels.get(m) != lv for m, lv in levels):
            for r in step.records + [step.overall]:
                old = self._levels.get(r.mode)
                if old != r.level:
                    step.changes.append(StateChange(t_s, r.mode, r.label,
                                                    START if old is None else old, r.level,
                                                    r.message))
                    self._levels[r.mode] = r.level
        for st in (step.states if d.zones_changed else ()):
            for what, z in st.zone_events:
                om = st.trend.omega_rad_s
                step.events.append(ZoneEvent(t_s, st.mode, pred.label(st.mode), what, z.cause,
                                             om, pred.rpm(om), not pred.monitored_zone(z)))
        return step

    def basis_due(self, t_s: float | None = None) -> float | None:
        """Omega to recompute the basis at, or None while within ``omega_deadband_rad_s`` (or,
        given the sample time ``t_s``, sooner than ``basis_period_s`` after the last update),
        and below the zone map's range: there the harmonics k Omega crowd together, every
        step is a large relative one (a dense solve: 118 of the 125 of a start-up and
        shutdown at 100 Hz, a third of its replay time) and no zone is monitored."""
        s = self.settings.session
        if (t_s is not None and self._last_basis_t is not None
                and 0 <= t_s - self._last_basis_t < s.basis_period_s):
            return None
        est = self.predictor.last_trend           # from the last evaluate()
        om = None if est is None else est.omega_rad_s
        if om is None or om <= 0 or om < self.zone_map.omega_range[0]:
            return None
        last = self.tracker.omega_rad_s
        if last is None or abs(om - last) > s.omega_deadband_rad_s:
            return om
        return None

    def update_basis(self, omega_rad_s: float, t_s: float | None = None):
        """Continuation update of the basis (re-anchors itself on big jumps); its CPU time
        adds to ``basis_cpu_s``."""
        self._last_basis_t = t_s
        cpu0 = time.thread_time()
        try:
            return self.tracker.update(omega_rad_s)
        finally:
            self.basis_cpu_s += time.thread_time() - cpu0

    def torque_change(self, torque_N_m: float) -> float | None:
        """The torque to rebuild the stiffness at, or None while within
        ``torque_rebuild_fraction`` of the model's torque (or the stiffness does not depend on
        the load). |torque| is used: the stiffness depends on its magnitude, not its sign."""
        ref = self.model.pinion_torque_N_m
        t = abs(float(torque_N_m))
        if ref is None or not np.isfinite(t):
            return None
        if abs(t - ref) > self.settings.session.torque_rebuild_fraction * max(ref, 1e-9):
            return t
        return None


@dataclass
class MonitorBuild:
    """What a (re)build produces: a model, its zone map, and the settings it was built for.

    Parameters
    ----------
    model : GearModel
    zone_map : ZoneMap
    settings : MonitorSettings
    torque_N_m : float or None
        The pinion torque the stiffness was evaluated at, if rebuilt for a load.
    reason : str
        ``start``, ``settings``, ``load`` (set when swapped in).
    """

    model: object
    zone_map: object
    settings: MonitorSettings
    torque_N_m: float | None = None
    reason: str = 'start'


#: builds a MonitorBuild: (settings, model to start from or None, pinion torque or None)
BuildFn = Callable[[MonitorSettings, object, 'float | None'], MonitorBuild]


class SessionSink(Protocol):
    """Where a session's results go (the node publishes and logs, the replay records)."""

    def on_omega(self, t_ns: int, omega_rad_s: float) -> None: ...

    def on_step(self, t_ns: int, step: PipelineStep) -> None: ...

    def on_basis(self, t_ns: int, basis) -> None: ...

    @property
    def wants_basis(self) -> bool:
        """Anything takes the basis updates (else the session computes none)."""
        return True

    def on_build(self, build: MonitorBuild) -> None: ...

    def on_event(self, severity: str, text: str) -> None: ...

    def on_rejected(self, running: MonitorSettings, why: str) -> None:
        """Settings could not be built; ``running`` are the ones still in effect."""


class InlineBuilds:
    """Run a build at once, on the calling thread (replay: deterministic)."""

    def submit(self, fn, *args) -> Future:
        fut: Future = Future()
        try:
            fut.set_result(fn(*args))
        except BaseException as exc:  # noqa: BLE001 - handed to the session like a thread's
            fut.set_exception(exc)
        return fut

    def shutdown(self):
        pass


class BackgroundBuilds:
    """Run each build on a background daemon thread (the live node): the sample path never
    waits, and a build still running at shutdown never keeps the process alive (a pool's
    worker threads would be joined at exit). The session runs one build at a time."""

    def submit(self, fn, *args) -> Future:
        fut: Future = Future()

        def run():
            if not fut.set_running_or_notify_cancel():
                return
            try:
                fut.set_result(fn(*args))
            except BaseException as exc:  # noqa: BLE001 - handed to the session
                fut.set_exception(exc)
        threading.Thread(target=run, name='gear_modal_build', daemon=True).start()
        return fut

    def shutdown(self):
        pass


@dataclass
class _Request:
    """A build asked for: settings, whether to reload the model file, a new load."""

    settings: MonitorSettings
    reload_model: bool = False
    torque_N_m: float | None = None
    reason: str = 'settings'

    def merged(self, newer: '_Request') -> '_Request':
        """One request for both: the newer settings and load, reloading if either does."""
        torque = newer.torque_N_m if newer.torque_N_m is not None else self.torque_N_m
        reason = self.reason if self.reason == newer.reason else 'settings and load'
        return _Request(newer.settings, self.reload_model or newer.reload_model, torque, reason)


class MonitorSession:
    """One monitoring session: samples and torques in, states, basis updates and builds out.

    Parameters
    ----------
    first : MonitorBuild
        The model, zone map and settings to start with (built before the session starts).
    build : callable
        ``build(settings, model or None, torque_N_m or None) -> MonitorBuild``; None as the
        model means "load the settings' model file". It runs on ``builds``.
    sink : SessionSink
        Receives every result; called on the thread that feeds the session.
    builds : InlineBuilds or BackgroundBuilds
        Where heavy builds run (default: at once).
    sources : list of SpeedSource, optional
        The speed sources (default: the settings'; a replay passes the bag's topic).

    Notes
    -----
    Not thread-safe: one thread feeds it (the node's worker, or the replay loop). Builds run on
    ``builds`` and are swapped in by :meth:`poll`, which every feed calls.
    """

    def __init__(self, first: MonitorBuild, build: BuildFn, sink: SessionSink,
                 builds: InlineBuilds | BackgroundBuilds | None = None,
                 sources: list[SpeedSource] | None = None):
        self.settings = first.settings
        self.sources: list[SpeedSource] = sources or first.settings.sources()
        self.pipe = MonitorPipeline(first.model, first.zone_map, first.settings)
        self._build, self.sink = build, sink
        self.builds = builds or InlineBuilds()
        self._running: tuple[Future, _Request] | None = None
        self._queued: _Request | None = None
        self._latest: dict[int, tuple[float, float]] = {}     # source -> (t_s, Omega)
        self.last_sample_s: float | None = None
        self._t0_s: float | None = None          # first feed or tick: dates "no sample yet"
        self._newest_s: float | None = None      # the newest sample or tick time [s]
        # (time after the reversal [s], seconds back): each one started a new segment
        self.time_reversals: list[tuple[float, float]] = []
        self.counts = {'undecodable': 0, 'dropped_overload': 0}
        self.torque = {'last_N_m': None, 'rejected': 0, 'rebuilds': 0, 'last_error': ''}
        self.builds_done = 0
        self.last_build_error = ''
        self._lock = threading.Lock()          # counts are bumped from other threads too
        self._count_t: dict[str, float] = {}   # when each count last grew [s]
        # problems the adapter sees on the inputs (a publisher of another type): topic -> text
        self.external_problems: dict[str, str] = {}
        # input topics with several publishers: sequence gaps cannot be told apart there
        self.loss_unobservable: list[str] = []

    # ---- properties
    @property
    def model(self):
        return self.pipe.model

    @property
    def zone_map(self):
        return self.pipe.zone_map

    @property
    def building(self) -> bool:
        """A build is running or queued."""
        return self._running is not None or self._queued is not None

    # ---- input
    def count(self, what: str, n: int = 1, t_s: float | None = None):
        """Count an input problem seen outside the session (undecodable, dropped_overload,
        lost_in_transport, wrong type ...); ``t_s`` dates it (default: the newest sample or
        tick time), a WARN for :data:`RECENT_S` after the last one."""
        with self._lock:
            self.counts[what] = self.counts.get(what, 0) + n
            t_s = self._newest_s if t_s is None else t_s
            if t_s is not None:
                self._count_t[what] = t_s

    def feed_sample(self, t_ns: int, value: float, source: int = 0,
                    backlog: bool = False) -> None:
        """A measured speed of source ``source`` (in its unit) at ``t_ns``.

        The primary source (0) drives the monitor; the others are only compared with it.
        ``backlog``: more samples wait (live input after a stall): this one feeds the trend,
        is evaluated only if :data:`BACKLOG_EVALUATE_S` has passed, and updates no basis.
        """
        self.poll()
        t_s = t_ns * 1e-9
        self._started(t_s)
        self._check_time(t_s)
        omega = self.sources[source].mesh_frequency_rad_s(value, self.pipe.wheel_teeth)
        self._latest[source] = (t_s, omega)
        if source != 0:
            return
        self.last_sample_s = t_s
        self.pipe.add_omega(t_s, omega)
        if not self.pipe.evaluate_due(t_s, backlog):
            return
        self.sink.on_omega(t_ns, omega)            # viewer log at the evaluation rate
        self._evaluate(t_ns)
        # the basis feeds only the outputs (the warnings come from the zone map)
        om = (None if backlog or not getattr(self.sink, 'wants_basis', True)
              else self.pipe.basis_due(t_s))
        if om is not None:
            self.sink.on_basis(t_ns, self.pipe.update_basis(om, t_s))

    def _started(self, t_s: float):
        if self._t0_s is None:
            self._t0_s = t_s

    def _check_time(self, t_s: float):
        """A time more than :data:`REVERSAL_S` before the newest one seen is a time reversal:
        counted, reported, and a new segment (trend, holds and basis start again, the old
        problems' times move back with the time line so their ages carry on)."""
        newest = self._newest_s
        if newest is None or not went_back(t_s * 1e9, newest * 1e9):
            self._newest_s = t_s if newest is None else max(newest, t_s)
            return
        back = newest - t_s
        self._newest_s = t_s
        self.time_reversals.append((t_s, back))
        self.pipe.new_segment(t_s)
        self._rebase_times(back)
        self.last_sample_s = None
        self._latest.clear()
        self._t0_s = t_s
        with self._lock:
            self._count_t['time_reversal'] = t_s
        self.sink.on_event('warn', f'time went back {back:.3f} s (time reversal '
                           f'{len(self.time_reversals)}): a new segment, the speed trend and '
                           'the levels\' holds start again')

    def _rebase_times(self, back_s: float):
        """Move the dates of past problems back with the time line."""
        with self._lock:
            self._count_t = {k: v - back_s for k, v in self._count_t.items()}
        pred = self.pipe.predictor
        if pred.last_rejected is not None:
            t, v, why = pred.last_rejected
            pred.last_rejected = (t - back_s, v, why)

    def stale_due(self, t_ns: int) -> bool:
        """No primary sample for longer than ``stale_s`` (or none yet): a tick evaluates."""
        last = self.last_sample_s
        return last is None or t_ns * 1e-9 - last > self.settings.prediction.stale_s

    def tick(self, t_ns: int) -> None:
        """Timer: swap in finished builds; while the input is silent, evaluate (STALE)."""
        self.poll()
        self._started(t_ns * 1e-9)
        self._check_time(t_ns * 1e-9)
        if self.stale_due(t_ns):
            self._evaluate(t_ns)

    def feed_torque(self, t_ns: int, value: float) -> float | None:
        """A measured torque; times ``torque_ratio`` it is the pinion torque [N m], returned
        (None if it is not finite: counted). A load that moved by more than
        ``torque_rebuild_fraction`` starts a stiffness rebuild."""
        self.poll()
        torque = float(value) * self.settings.inputs.torque_ratio
        if not math.isfinite(torque):
            self.torque['rejected'] += 1
            return None
        self.torque['last_N_m'] = torque
        if self.building:
            return torque                           # judged again after the swap
        target = self.pipe.torque_change(torque)
        if target is not None:
            ref = self.model.pinion_torque_N_m
            self.sink.on_event('info', f'load moved to {target:.1f} N m (model at {ref:.1f} '
                               'N m): rebuilding the stiffness and the zone map')
            self._request(_Request(self.settings, torque_N_m=target, reason='load'))
        return torque

    def _evaluate(self, t_ns: int):
        step = self.pipe.evaluate(t_ns * 1e-9)
        self.sink.on_step(t_ns, step)
        return step

    # ---- settings and builds
    def apply_settings(self, new: MonitorSettings) -> str:
        """Take new settings. Those that need a new zone map or model start a build (the
        running one stays in service until it is ready); the others apply at once.

        Returns
        -------
        str
            ``'applied'``, or ``'building'`` when a background build was started or queued.
        """
        changed = new.changed(self.settings)
        self.settings = new
        self.sources = new.sources()
        rebuild = {n for n in changed if _needs_rebuild(n)}
        if not rebuild:
            # while a build runs, the map in service keeps its own zone settings
            interim = self._interim(new) if self.building else new
            self.pipe.swap(self.pipe.model, self.pipe.zone_map, interim or new)
            return 'applied'
        interim = self._interim(new)
        if interim is not None:                 # thresholds apply now, the map when built
            self.pipe.swap(self.pipe.model, self.pipe.zone_map, interim)
        self._request(_Request(new, reload_model='model_file' in rebuild, reason='settings'))
        return 'building'

    def _interim(self, new: MonitorSettings) -> MonitorSettings | None:
        """``new`` with the running zone settings and model file (None if they do not fit)."""
        running = self.pipe.settings
        try:
            return replace(new, zones=running.zones, session=replace(
                new.session, model_file=running.session.model_file))
        except GearModalError:
            return None

    def _request(self, req: _Request):
        self._queued = req if self._queued is None else self._queued.merged(req)
        self._start_queued()
        self.poll()                                 # inline builds are done already

    def _start_queued(self):
        if self._running is not None or self._queued is None:
            return
        req, self._queued = self._queued, None
        base = None if req.reload_model else self.model
        fut = self.builds.submit(self._build, req.settings, base, req.torque_N_m)
        self._running = (fut, req)

    def poll(self) -> None:
        """Swap in a finished build (or report its failure) and start a queued one."""
        if self._running is None or not self._running[0].done():
            return
        fut, req = self._running
        self._running = None
        try:
            built = fut.result()
        except Exception as exc:  # noqa: BLE001 - keep the running model, say why
            self._failed(req, f'{type(exc).__name__}: {exc}')
        else:
            self._swap(built, req)
        self._start_queued()

    def _swap(self, built: MonitorBuild, req: _Request):
        # settings changed since the build started apply too, unless a newer build is queued
        settings = built.settings if self._queued is not None else self.settings
        if settings is not built.settings and settings.zones != built.settings.zones:
            settings = built.settings
        self.pipe.swap(built.model, built.zone_map, settings)
        built.reason = req.reason
        self.builds_done += 1
        self.last_build_error = ''
        if req.torque_N_m is not None:
            self.torque['rebuilds'] += 1
            self.torque['last_error'] = ''
        self.sink.on_build(built)

    def _failed(self, req: _Request, why: str):
        what = 'stiffness rebuild' if req.reason == 'load' else 'rebuild'
        self.last_build_error = why
        if req.torque_N_m is not None:
            self.torque['last_error'] = why
        self.sink.on_event('error', f'{what} failed, keeping the running model: {why}')
        if req.reason != 'load' and self._queued is None:
            # the settings that needed this build are not in effect: say so, go back
            self.settings = self.pipe.settings
            self.sources = self.settings.sources()
            self.sink.on_rejected(self.settings, why)

    def wait_for_builds(self, timeout_s: float = 600.0) -> bool:
        """Block until no build is running or queued (tests, shutdown); True if none is left."""
        deadline = time.monotonic() + timeout_s
        while self.building and time.monotonic() < deadline:
            if self._running is not None:
                try:
                    self._running[0].exception(timeout=max(deadline - time.monotonic(), 0))
                except Exception:  # noqa: BLE001 - a timeout or a failed build: poll decides
                    pass
            self.poll()
        return not self.building

    def close(self):
        """Stop the build executor (a running build is abandoned)."""
        self.builds.shutdown()

    # ---- health of the input
    def not_used(self) -> dict[str, int]:
        """Every input message not used, by reason: the speed samples the predictor rejected
        (``jump``, ``too old``, ...), those that never reached it (``undecodable``, ``wrong
        type <type>``, ``dropped_overload``) and the torques rejected (``torque not finite``).
        Losses in transport are not here: those messages never arrived."""
        with self._lock:
            out = {k: n for k, n in self.counts.items() if n and k != 'lost_in_transport'}
        for why, n in self.pipe.predictor.rejections.items():
            out[why] = out.get(why, 0) + n
        if self.torque['rejected']:
            out['torque not finite'] = self.torque['rejected']
        return out

    def input_status(self, now_ns: int) -> tuple[int, str, dict]:
        """(level, message, values) of the speed input: samples not used, time reversals,
        source agreement and silence, foreign publishers, losses, overload, the load and the
        model builds. Every problem is in the message (the worst first) and in the values:
        none hides another. ``now_ns`` dates the recent ones (WARN for :data:`RECENT_S`)."""
        now_s, unused = now_ns * 1e-9, self.not_used()
        values = self._input_values(now_s, unused)
        problems = [self._agreement(values)]
        problems += [(Level.WARN, t) for t in self._silent_sources(now_s, values)]
        problems += self._input_problems(now_s, values, unused)
        problems = [(int(lv), t) for lv, t in problems if t]
        shown = [p for p in problems if p[0] > 0] or problems
        if not shown:
            return int(Level.OK), 'speed sources agree', values
        shown.sort(key=lambda p: -p[0])                     # stable: the order above in a tie
        return shown[0][0], '; '.join(t for _, t in shown), values

    def _input_values(self, now_s: float, unused: dict) -> dict:
        pred = self.pipe.predictor
        with self._lock:
            values = {_key(k): n for k, n in self.counts.items()}
        values['rejected'] = pred.rejected
        values.update({f'rejected_{_key(k)}': v for k, v in pred.rejections.items()})
        values['not_used'] = sum(unused.values())
        values['reanchors_after_gap'] = self.pipe.reanchors
        values['time_reversals'] = len(self.time_reversals)
        if self.time_reversals:
            t, back = self.time_reversals[-1]
            values.update(last_time_reversal_back_s=back,
                          last_time_reversal_age_s=now_s - t)
        values['model_rebuilding'] = self.building
        if self.loss_unobservable:
            values['losses_not_observable_on'] = ', '.join(self.loss_unobservable)
        values['model_builds'] = self.builds_done
        if self.last_build_error:
            values['model_rebuild_error'] = self.last_build_error
        if self.model.load_dependent:
            values.update(self._load_values())
        if pred.last_rejected is not None:
            t, v, why = pred.last_rejected
            values.update(last_rejected_value=v, last_rejected_reason=why,
                          last_rejected_age_s=now_s - t)
        return values

    def _recent(self, what: str, now_s: float) -> bool:
        with self._lock:
            t = self._count_t.get(what)
        return t is not None and now_s - t < RECENT_S

    def _input_problems(self, now_s: float, values: dict, unused: dict
                        ) -> list[tuple[int, str]]:
        """Time reversals, samples not used, foreign publishers, losses in transport and
        overload: (level, text) each; WARN while recent (:data:`RECENT_S`), else OK with the
        count (a foreign publisher and overload while they last)."""
        out = []
        if self.time_reversals:
            n, (_, back) = len(self.time_reversals), self.time_reversals[-1]
            out.append((Level.WARN if self._recent('time_reversal', now_s) else Level.OK,
                        f'time went back {back:.1f} s ({n} time reversal'
                        f'{"s" if n > 1 else ""}; each a new segment)'))
        out += [(Level.WARN, t) for t in self.external_problems.values()]
        if self._recent('lost_in_transport', now_s):
            out.append((Level.WARN, f'{self.counts["lost_in_transport"]} input messages lost '
                        'in transport (gaps in the publisher\'s sequence numbers and the '
                        'middleware\'s count; not observable on a topic with several '
                        'publishers)'))
        if self.counts['dropped_overload']:
            out.append((Level.WARN, f'overloaded: {self.counts["dropped_overload"]} samples '
                        'not processed (logged only)'))
        out.append(self._not_used_problem(now_s, values, unused))
        return out

    def _not_used_problem(self, now_s: float, values: dict, unused: dict) -> tuple[int, str]:
        """The messages not used (:meth:`not_used`, overload aside: its own problem), by
        reason: WARN while the last one is recent."""
        reasons = {k: n for k, n in unused.items() if k != 'dropped_overload'}
        if not reasons:
            return Level.OK, ''
        text = (f'{sum(reasons.values())} input messages not used ('
                + ', '.join(f'{k} {n}' for k, n in sorted(reasons.items(),
                                                           key=lambda kv: (-kv[1], kv[0]))))
        recent = any(self._recent(k, now_s) for k in reasons)
        if 'last_rejected_reason' in values:
            text += (f'; last rejected: {values["last_rejected_value"]}, '
                     f'{values["last_rejected_reason"]}')
            recent = recent or values['last_rejected_age_s'] < RECENT_S
        return (Level.WARN if recent else Level.OK), text + ')'

    def _load_values(self) -> dict:
        out = {'model_torque_N_m': self.model.pinion_torque_N_m,
               'stiffness_rebuilds': self.torque['rebuilds'],
               'stiffness_rebuilding': self.building}
        if self.torque['last_N_m'] is not None:
            out['torque_N_m'] = self.torque['last_N_m']
        if self.torque['rejected']:
            out['torque_rejected'] = self.torque['rejected']
        if self.torque['last_error']:
            out['stiffness_rebuild_error'] = self.torque['last_error']
        return out

    def _silent_sources(self, now_s: float, values: dict) -> list[str]:
        """Secondary sources without a sample for longer than ``stale_s`` (the primary's
        silence is STALE on every mode)."""
        if self._t0_s is None:
            return []
        out = []
        for i in range(1, len(self.sources)):
            s = self._latest.get(i)
            age = now_s - (self._t0_s if s is None else s[0])
            if age > self.settings.prediction.stale_s:
                topic = self.sources[i].topic
                out.append(f'{topic}: no samples for {age:.1f} s' if s is not None
                           else f'{topic}: no sample yet ({age:.1f} s)')
                values[f'silent_s_{topic}'] = age
        return out

    def _agreement(self, values: dict) -> tuple[Level, str]:
        """Compare the secondary sources with the primary (samples within 1 s of it)."""
        p = self._latest.get(0)
        if len(self.sources) < 2 or p is None:
            return Level.OK, ''
        worst = 0.0
        for i in range(1, len(self.sources)):
            s = self._latest.get(i)
            if s is None or abs(s[0] - p[0]) > 1.0 or p[1] <= 0:
                continue
            worst = max(worst, abs(s[1] - p[1]) / p[1])
            values[f'omega_{self.sources[i].topic}'] = s[1]
        values['omega_primary'] = p[1]
        values['max_relative_difference'] = worst
        tol = self.settings.inputs.disagreement_tolerance
        if worst > tol:
            return Level.WARN, (f'speed sources disagree by {100 * worst:.1f} % (> '
                                f'{100 * tol:.1f} %); using the primary {self.sources[0].topic}')
        return Level.OK, ''


def _key(reason: str) -> str:
    """A reason as a diagnostics key: ``wrong type std_msgs/msg/String`` ->
    ``wrong_type_std_msgs_msg_String``."""
    return ''.join(c if c.isalnum() else '_' for c in reason).strip('_')


def _needs_rebuild(name: str) -> bool:
    """A change of this setting needs a new zone map or model (see settings' ``rebuild``)."""
    return BY_NAME[name].rebuild
