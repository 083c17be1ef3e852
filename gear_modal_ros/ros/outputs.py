"""Output messages of the monitor, shared by the live node and the replay (adapter layer).

:class:`MonitorOutputs` is the monitoring session's sink. Given its steps it decides what to
publish (diagnostics on every state change and every ``diagnostics_period_s`` of sample time;
resonance warnings only when something is not OK; basis eigenvalues, NF and Omega after each
basis update), logs each message to the MCAP bag and the same information to Rerun. Logging
failures (disk full, unwritable directory) are kept in ``log_errors`` and reported in
diagnostics; monitoring goes on.
"""
from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Callable

from rclpy.serialization import serialize_message

from ..io.bag import BagWriter
from ..io.sink_thread import SinkThread
from ..monitor.levels import START, Level, level_name
from ..monitor.session import MonitorBuild, PipelineStep, went_back
from ..monitor.settings import MonitorSettings
from ..units import rpm_per_mesh_rad_s
from . import messages as rm

__all__ = ['OUTPUT_TOPICS', 'MonitorOutputs', 'open_outputs', 'input_statuses', 'log_build']

DIAG_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
ARRAY_TYPE = 'std_msgs/msg/Float64MultiArray'
FLOAT_TYPE = 'std_msgs/msg/Float64'
#: the monitor's output topics, one definition for the node's publishers and the bag's
#: channels: key -> (name, ROS type); ``~`` is the node's own namespace and name
OUTPUT_TOPICS = {
    'diagnostics': ('/diagnostics', DIAG_TYPE),
    'warnings': ('~/resonance_warnings', DIAG_TYPE),
    'eigenvalues': ('~/basis_eigenvalues', ARRAY_TYPE),
    'nf': ('~/normalization_factors', ARRAY_TYPE),
    'mesh': ('~/mesh_frequency', FLOAT_TYPE),
    'cross_nf': ('~/cross_stage_nf', ARRAY_TYPE),
}


#: messages per hand-over to the bag writer offline (the live node writes each at once)
BAG_BATCH = 1000
#: recording calls per hand-over to the Rerun writer offline
RERUN_BATCH = 200


class MonitorOutputs:
    """Publishes, records and logs what a session produces (see module doc).

    Parameters
    ----------
    node_name, hardware_id : str
        Status names are ``<node_name>: ...``.
    bag : BagWriter or None
    rerun : RerunLogger or None
    diagnostics_period_s : float
    namespace : str
        The node's namespace (for the recorded topic names).
    publish : callable or None
        ``publish(key, msg)`` for a live node; None offline.
    log : callable or None
        ``log(severity, text)`` with severity ``info``/``warn``/``error``; None: silent.
    live : bool
        A live node: storage writes never wait (a full queue drops and says so). Offline
        (replay) they wait for the writer, so the replay's bag holds every message.

    Notes
    -----
    The bag and the recording are written by their own threads (:class:`SinkThread`): a full
    or stalled disk stops that sink, reported in the ``<node>: logging`` status, while
    monitoring and publishing go on.
    """

    def __init__(self, node_name: str, hardware_id: str, bag=None, rerun=None,
                 diagnostics_period_s: float = 1.0, namespace: str = '',
                 publish: Callable | None = None, log: Callable | None = None,
                 live: bool = True):
        self.node_name = node_name
        self.hardware_id = hardware_id
        self.bag, self.rerun = bag, rerun
        # offline the writer may wait on the recording's own 5 s flush: stuck only well after
        stuck_s = 3.0 if live else 30.0
        self.sinks = {'bag': SinkThread('MCAP bag', block=not live, stuck_after_s=stuck_s)
                      if bag else None,
                      'rerun': SinkThread('Rerun recording', block=not live,
                                          stuck_after_s=stuck_s) if rerun else None}
        self.unfinished: list[str] = []
        # offline, messages go to the bag writer in batches (one hand-over per batch)
        self._offline = not live
        self._bag_pending: list[tuple] = []
        self._rr_calls: list = []        # offline: Rerun calls waiting for their hand-over
        self.period_ns = int(diagnostics_period_s * 1e9)
        self.publish, self.log = publish, log
        base = f'{namespace.rstrip("/")}/{node_name}'
        self.topics = {k: (name.replace('~', base, 1), ty, True)      # reliable, all
                       for k, (name, ty) in OUTPUT_TOPICS.items()}
        self._last_diag_ns: int | None = None
        self._t_ns = 0                  # newest sample time seen: dates session events
        self.log_errors: list[str] = []
        self.sink_cpu_s: dict[str, float] = {}  # CPU time of each writer thread, at close [s]
        # callable t_ns -> extra statuses (input health), built only when diagnostics go out
        self.extra_statuses: Callable[[int], list] | None = None
        # callable (running settings, reason) when settings could not be put in service
        self.rejected: Callable | None = None

    # ---- recording
    def log_input(self, topic: str, type_name: str, data: bytes, t_ns: int):
        """Record an input message as received (best-effort QoS in the bag's metadata)."""
        self._bag_write(topic, type_name, data, t_ns, reliable=False)

    def _flush_bag(self):
        """Hand the batched writes to the bag writer, in order: one hand-over per batch and
        one :meth:`BagWriter.write_many` per run of one topic."""
        batch, self._bag_pending = self._bag_pending, []
        bag, sink = self.bag, self.sinks['bag']
        if batch and bag is not None and sink is not None:
            def write():
                i = 0
                while i < len(batch):
                    topic, type_name, _, _, reliable = batch[i]
                    j = i
                    while j < len(batch) and batch[j][0] == topic:
                        j += 1
                    bag.write_many(topic, type_name, [(d, t, None) for _, _, d, t, _ in
                                                      batch[i:j]], reliable=reliable)
                    i = j
            sink.submit(write)

    def _bag_write(self, topic, type_name, data, t_ns, reliable=True):
        bag, sink = self.bag, self.sinks['bag']       # locals: close() may run meanwhile
        if bag is None or sink is None:
            return
        if self._offline:                          # offline: batched, in order
            self._bag_pending.append((topic, type_name, data, t_ns, reliable))
            if len(self._bag_pending) >= BAG_BATCH:
                self._flush_bag()
        else:
            sink.submit(lambda: bag.write(topic, type_name, data, t_ns, reliable=reliable))

    def record(self, key: str, msg, t_ns: int):
        """Record an output message in the bag only (e.g. one published before it opened)."""
        topic, typ, _ = self.topics[key]
        self._bag_write(topic, typ, serialize_message(msg), t_ns)

    def _emit(self, key, msg, t_ns):
        self.record(key, msg, t_ns)
        if self.publish is not None:
            self.publish(key, msg)

    # ---- the session's sink
    def on_step(self, t_ns: int, step: PipelineStep) -> None:
        """Diagnostics (when due), warnings (when not OK), level changes and zone events to
        the logs."""
        back = went_back(t_ns, self._t_ns or None)
        self._t_ns = t_ns if back else max(self._t_ns, t_ns)
        # a level change or a zone entered/left goes out at once, the rest every period (and
        # at once after a time reversal: the period restarts on the new time line)
        due = (self._last_diag_ns is None or step.changes or step.events or back
               or t_ns - self._last_diag_ns >= self.period_ns)
        if due and (self.bag is not None or self.publish is not None):   # anyone to get it
            self._last_diag_ns = t_ns
            self._emit('diagnostics', self._diagnostics(t_ns, step), t_ns)
            if step.level > 0:
                self._emit('warnings', rm.diagnostic_array(
                    step.records, step.overall, self.node_name, self.hardware_id, t_ns,
                    only_not_ok=True), t_ns)
        if step.changes:
            self._log_changes(t_ns, step.changes)
        for e in step.events:
            text = (f'{e.label}: {e.event} {e.cause} at {e.omega_rad_s:.1f} rad/s '
                    f'({e.shaft_rpm:.2f} rpm)' + (' (outside the monitored range)'
                                                  if e.informational else ''))
            if self.log is not None and not e.informational:
                self.log('info', text)
            if self.rerun is not None:
                self._rerun(lambda text=text, rr=self.rerun, info=e.informational:
                            rr.log_text(t_ns, text, 'INFO', informational=info))

    def _diagnostics(self, t_ns: int, step: PipelineStep):
        diag = rm.diagnostic_array(step.records, step.overall, self.node_name,
                                   self.hardware_id, t_ns)
        if self.extra_statuses is not None:
            diag.status.extend(self.extra_statuses(t_ns))
        # a live node always says how its logging goes; a replay only when it has a problem
        status = self.logging_report() if not self._offline else self.logging_status()
        if status is not None:
            diag.status.append(self.logging_diagnostic(*status))
        return diag

    def logging_diagnostic(self, level: Level, message: str):
        """The ``<node>: logging`` status with the sinks' counts."""
        return rm.extra_status(f'{self.node_name}: logging', level, message, self.hardware_id,
                               self._sink_values())

    def logging_report(self) -> tuple[Level, str]:
        """(level, message) of the storage, OK included: :meth:`logging_status`, else OK with
        what is written (or that logging is off)."""
        status = self.logging_status()
        if status is not None:
            return status
        names = [s.name for s in self.sinks.values() if s is not None]
        if not names:
            return Level.OK, 'not logging (mcap_enabled and rerun_enabled are false)'
        return Level.OK, 'writing ' + ' and '.join(names)

    def logging_status(self) -> tuple[Level, str] | None:
        """(level, message) of the storage: ERROR when a sink failed or is stuck, WARN when
        logging was disabled at start or writes were dropped, None when all is well."""
        problems = [(s.failed, s.check()) for s in self.sinks.values() if s is not None]
        problems = [(bad, msg) for bad, msg in problems if msg]
        if any(bad for bad, _ in problems):
            return Level.ERROR, '; '.join(msg for _, msg in problems)
        msgs = self.log_errors[-1:] + [msg for _, msg in problems]
        return (Level.WARN, '; '.join(msgs)) if msgs else None

    def _sink_values(self) -> dict:
        out = {'errors': len(self.log_errors)}
        for key, s in self.sinks.items():
            if s is not None:
                out[f'{key}_dropped_writes'] = s.dropped
                out[f'{key}_stuck'] = s.stuck
        return out

    def _log_changes(self, t_ns: int, changes):
        if self.rerun is not None:
            self._rerun(lambda rr=self.rerun: rr.log_changes(t_ns, changes))
        if self.log is not None:
            for c in changes:
                if c.old != START or c.new != Level.OK:
                    self.log('info', f'{c.label}: {level_name(c.old)} -> '
                             f'{level_name(c.new)}: {c.message}')

    @property
    def wants_basis(self) -> bool:
        """A bag, a recording or a publisher takes the basis updates (a fleet replay with
        its outputs off has none: no basis is computed for it)."""
        return self.bag is not None or self.rerun is not None or self.publish is not None

    def on_basis(self, t_ns: int, basis) -> None:
        """Basis eigenvalues, NF and Omega of a basis update."""
        self._emit('eigenvalues', rm.eigenvalue_array(basis), t_ns)
        self._emit('nf', rm.nf_array(basis), t_ns)
        self._emit('mesh', rm.mesh_frequency(basis.omega_rad_s), t_ns)
        if getattr(basis, 'cross', None):
            self._emit('cross_nf', rm.cross_nf_array(basis), t_ns)
        if self.rerun is not None:
            self._rerun(lambda rr=self.rerun: rr.log_basis(t_ns, basis))

    def on_omega(self, t_ns: int, omega_rad_s: float) -> None:
        """Omega to the viewer log (rate-limited there; only what it keeps is handed over)."""
        rr = self.rerun
        if rr is not None and rr.omega_due(t_ns):
            self._rerun(lambda: rr.log_omega(t_ns, omega_rad_s, due=True))

    def on_build(self, build: MonitorBuild) -> None:
        """A rebuilt model or zone map is in service: its zone map, Campbell diagram and mode
        shapes to the recording (:func:`log_build`)."""
        if self.rerun is not None:
            self._rerun(lambda rr=self.rerun: log_build(rr, build))
        what = ('zone map rebuilt' if build.torque_N_m is None
                else f'stiffness at {build.torque_N_m:.1f} N m in service')
        self.on_event('info', f'{what}: {len(build.zone_map.zones)} zones, model hash '
                      f'{build.model.hash}')

    def on_rejected(self, running, why: str) -> None:
        """Settings that could not be built: hand the running ones to ``rejected`` (the node
        sets its parameters back to them)."""
        if self.rejected is not None:
            self.rejected(running, why)

    def on_event(self, severity: str, text: str) -> None:
        """A session event (a rebuild started, done or failed) to the node's log and to the
        recording's text log, dated by the newest sample."""
        if self.log is not None:
            self.log(severity, text)
        if self.rerun is not None and self._t_ns:
            level = {'error': 'ERROR', 'warn': 'WARN'}.get(severity, 'INFO')
            self._rerun(lambda rr=self.rerun, t=self._t_ns: rr.log_text(t, text, level))

    def _rerun(self, fn):
        sink = self.sinks['rerun']
        if self.rerun is None or sink is None:
            return
        if not self._offline:
            sink.submit(fn)
            return
        # offline: one hand-over per RERUN_BATCH calls (a call each made the replay's thread
        # and the sink's fight over the GIL)
        self._rr_calls.append(fn)
        if len(self._rr_calls) >= RERUN_BATCH:
            self._flush_rerun()

    def _flush_rerun(self):
        calls, self._rr_calls = self._rr_calls, []
        sink = self.sinks['rerun']
        if calls and sink is not None:
            def run():
                first = None
                for fn in calls:                # one failing call does not lose the others
                    try:
                        fn()
                    except Exception as exc:  # noqa: BLE001 - reported by the sink
                        first = first or exc
                if first is not None:
                    raise first
            sink.submit(run)

    def close(self, timeout_s: float = 5.0) -> bool:
        """Finish the bag and the recording within ``timeout_s`` whatever the disk does.

        Returns
        -------
        bool
            True if both finished; else ``unfinished`` says what could not be finished.
        """
        deadline = time.monotonic() + timeout_s
        self._flush_bag()
        self._flush_rerun()
        owners = {'bag': self.bag, 'rerun': self.rerun}
        for key, sink in self.sinks.items():
            if sink is not None:
                sink.begin_close(owners[key].close)
        for key, sink in self.sinks.items():
            if sink is None:
                continue
            joined = sink.join(deadline - time.monotonic())
            self.sink_cpu_s[key] = sink.cpu_s
            if not joined:
                why = sink.check() or 'not finished'
                hint = (' (run gear-modal recover on the bag: every completed chunk is '
                        'readable)') if key == 'bag' else ''
                self.unfinished.append(why + hint)
                if key == 'rerun':
                    owners['rerun'].abandon()
        if self.rerun is not None and self.rerun.finish_error:
            self.log_errors.append(self.rerun.finish_error)      # a loadable part all the same
        self.sinks = {k: None for k in self.sinks}
        self.bag = self.rerun = None             # closed: later writes go nowhere
        return not self.unfinished


def log_build(rr, build: MonitorBuild) -> None:
    """A build's static content to the recording: the zone map (Campbell diagram, zone
    tables, monitored range), the NF thresholds and the mode shapes at the model's nominal
    mesh frequency (else the middle of the zone map's range), so every view has data before
    the first sample."""
    from ..core.basis import solve_basis
    zmap, model = build.zone_map, build.model
    pred = build.settings.prediction
    # Omega per unit speed of the measured shaft (a drivetrain: the first stage's Omega)
    rr.log_zones(zmap, rpm_per_mesh_rad_s(model.omega_per_speed),
                 pred.monitored_range(zmap.omega_range), nf_error=pred.nf_error)
    lo, hi = zmap.omega_range
    omega = model.nominal_mesh_frequency_rad_s or 0.5 * (lo + hi)
    # a drivetrain's shapes from its first stage's analysis (the stages share the mean modes)
    first = model.stage_model(model.stages[0]) if model.is_drivetrain else model
    rr.log_mode_shapes(solve_basis(first.system().elastic(), zmap.settings.harmonics, omega),
                       model.dof_names)


def input_statuses(outputs: MonitorOutputs, session) -> Callable[[int], list]:
    """``t_ns -> [status]``: the session's speed-input health as ``<node>: speed input``."""
    def statuses(t_ns: int) -> list:
        level, msg, values = session.input_status(t_ns)
        return [rm.extra_status(f'{outputs.node_name}: speed input', level, msg,
                                outputs.hardware_id, values)]
    return statuses


def open_outputs(settings: MonitorSettings, node_name: str, run_name: str, first: MonitorBuild,
                 namespace: str = '', live: bool = True, publish=None, log=None,
                 cls=None) -> tuple[MonitorOutputs, Path]:
    """MCAP bag and Rerun recording under ``output_dir/run_name`` (either may be disabled).

    ``live``: the Rerun log never blocks (the node); otherwise (replay, faster than real time)
    it waits for the file sink on its periodic flushes; ``cls``: a MonitorOutputs subclass.
    Returns (outputs, run directory).
    """
    o = settings.outputs
    run_dir = Path(o.output_dir) / run_name
    bag = rr = None
    errors = []
    try:
        # a new folder per run: nothing planted in it beforehand can be followed or overwritten
        run_dir.mkdir(parents=True, exist_ok=False)
    except FileExistsError:
        errors.append(f'{run_dir} exists already: logging disabled (a run never writes into '
                      'an existing folder)')
        o = replace(o, mcap_enabled=False, rerun_enabled=False)
    except OSError as exc:
        errors.append(f'logging disabled: cannot create {run_dir}: {exc}')
        o = replace(o, mcap_enabled=False, rerun_enabled=False)
    try:
        if o.mcap_enabled:
            bag = BagWriter(run_dir / 'bag', max_bytes=o.mcap_max_bytes,
                            chunk_size=o.mcap_chunk_bytes)
    except OSError as exc:
        errors.append(f'MCAP logging disabled: {exc}')
    try:
        if o.rerun_enabled:
            from ..io.rerun import RerunLogger
            rr = RerunLogger(run_dir / f'{run_name}.rrd', first.zone_map.modes,
                             connect_url=o.rerun_connect or None, rotate_s=o.rerun_rotate_s,
                             flush_timeout_s=0.0 if live else 5.0,
                             stages=first.model.stages,
                             pairs=first.settings.zones.pairs())
            log_build(rr, first)
    except Exception as exc:  # noqa: BLE001 - no viewer log is not a reason to stop
        errors.append(f'Rerun logging disabled: {exc}')
    except BaseException:
        # interrupted (SIGINT/SIGTERM) while the recording opens: the bag is already open
        # and must still be a finished MCAP file
        for sink in (rr, bag):
            if sink is not None:
                sink.close()
        raise
    out = (cls or MonitorOutputs)(node_name, o.hardware_id, bag, rr, o.diagnostics_period_s,
                                  namespace, publish, log, live)
    out.log_errors.extend(errors)
    return out, run_dir
