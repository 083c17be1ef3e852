"""``gear_modal_monitor``: a managed (lifecycle) rclpy node, a thin adapter over the session.

Lifecycle (ros2/demos ``lifecycle_py``): **configure** loads the model and builds the zone map
(progress on /diagnostics while it runs), opens the bag and the recording; **activate**
subscribes to the speed (and torque) topics and starts monitoring; **deactivate** pauses (no
input, no monitoring); **cleanup** and **shutdown** finish the bag and the recording. With
``autostart`` (the default) the node configures and activates itself at start-up, as a plain
node; ``autostart: false`` leaves it unconfigured for a lifecycle manager. Transitions run on a
thread of their own (:mod:`.transitions`): ``change_state`` is answered when one is done, a
request that is not valid now (or comes while one runs) is refused, and every other request is
answered meanwhile. Parameters set while the node is not active take effect at configure
(unconfigured) or at activate (inactive).

While active it subscribes to one or more shaft-speed topics, hands each sample to a worker
thread (the subscription callback only decodes, records and queues), and publishes:

- ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): a status per elastic mode named
  ``<node>: mode <j> (<f> Hz)`` with the label's time-invariant frequency, plus
  ``<node>: overall``, ``<node>: speed input``, ``<node>: logging`` and ``<node>: state``,
  key-values holding the warning record;
- ``~/resonance_warnings``: the statuses that are not OK (reliable QoS);
- ``~/basis_eigenvalues``, ``~/normalization_factors`` (std_msgs/Float64MultiArray with a filled
  layout) and ``~/mesh_frequency`` (std_msgs/Float64) after each basis update.

In every other state /diagnostics goes on at ``diagnostics_period_s`` (a steady timer): the
state with its reason, and ``overall`` and the modes STALE ("not monitoring: ...").

The worker feeds :class:`~gear_modal_ros.monitor.session.MonitorSession`, the same session the
replay runs. Zone maps and models for new parameters or a new load are built on a background
thread and swapped in when ready; meanwhile monitoring, publishing and logging go on.

Stops: SIGTERM or SIGINT at any moment finishes the logs that exist and ends the process within
:data:`STOP_S` (exit 0; 1 if a log could not be finished; a second signal is ignored); a stop
during configure abandons the build (no output is opened before the compiled kernels are
loaded). Command-line mistakes (a params file that is missing, not YAML, with aliases, or
without a section for this node; arguments rcl refuses) are one line on stderr, exit 2.
"""
from __future__ import annotations

import ctypes
import faulthandler
import os
import queue
import re
import signal
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

import rclpy
from lifecycle_msgs.msg import Transition
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import InvalidNamespaceException, InvalidNodeNameException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from threadpoolctl import threadpool_limits

from ..errors import GearModalError, SettingsError
from ..io.builds import allowed_model_dirs, build_monitor, confined_build
from ..io.params import node_sections, params_files_in, section_applies
from ..io.resources import resolve_model_path
from ..model.loader import load_model
from ..monitor.decision import load_kernels
from ..monitor.levels import Level
from ..monitor.session import TICK_S, BackgroundBuilds, MonitorBuild, MonitorSession
from ..monitor.settings import (BY_NAME, PARAMETERS, ROS_OWN_PARAMETERS, MonitorSettings,
                                Setting)
from . import messages as rm
from .outputs import OUTPUT_TOPICS, input_statuses, open_outputs
from .transitions import LifecycleServices

__all__ = ['GearModalMonitor', 'main', 'run', 'MAX_BACKLOG', 'INPUT_QOS', 'STOP_S']

MAX_BACKLOG = 2000          # queued samples (2 s at 1 kHz) before the input is shed
# sensor-data QoS (best effort, matches any publisher) with a deep reader history: while the
# executor is busy (a parameter request loading a model file) the input waits in DDS
INPUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=qos_profile_sensor_data.durability,
                       history=qos_profile_sensor_data.history)
#: a stop (SIGTERM, SIGINT) finishes the logs and ends the process within this [s]
STOP_S = 5.0
#: what the stop keeps for destroying the node, rclpy's shutdown and the exit [s]
_EXIT_RESERVE_S = 0.5
#: errors of rclpy.init and of the node's creation that come from the command line
_ARG_ERRORS = (_rclpy.RCLError, _rclpy.UnknownROSArgsError, _rclpy.RCLInvalidROSArgsError,
               InvalidNodeNameException, InvalidNamespaceException)


def descriptor(s: Setting) -> ParameterDescriptor:
    """The ROS parameter descriptor of a setting (description and range)."""
    d = ParameterDescriptor(description=s.description, read_only=s.fixed)
    if s.lo is not None and s.kind is float:
        d.floating_point_range = [FloatingPointRange(from_value=float(s.lo),
                                                     to_value=float(s.hi), step=0.0)]
    elif s.lo is not None and s.kind is int:
        d.integer_range = [IntegerRange(from_value=int(s.lo), to_value=int(s.hi), step=1)]
    return d


class _Stopping(BaseException):
    """The process is stopping: a running transition gives up (a BaseException, so that no
    ``except Exception`` on the way, rclpy's or the build's, turns it into something else)."""


class _Progress:
    """Counts the zone-map sweep as it runs (the configure progress report); gives up at the
    next mesh frequency once ``stopping`` is set."""

    def __init__(self, stopping: threading.Event):
        self.stopping = stopping
        self.done = self.total = 0
        self.desc = 'loading the model'

    def __call__(self, iterable, desc=''):
        items = list(iterable)
        self.total, self.desc = len(items), desc or 'sweep'
        for i, x in enumerate(items):
            if self.stopping.is_set():
                raise _Stopping()
            self.done = i
            yield x
        self.done = self.total

    def phase(self, desc: str):
        """A step without a count."""
        self.total, self.desc = 0, desc

    def text(self) -> str:
        if not self.total:
            return self.desc
        return (f'building the {self.desc}: {100 * self.done / self.total:.0f} % '
                f'({self.done}/{self.total} mesh frequencies)')


class GearModalMonitor(LifecycleNode):
    """The monitor node; see the module doc. Raises GearModalError for bad parameters.

    Parameters
    ----------
    params_files : sequence of str
        The ``--params-file`` paths of the command line: each must have a section that applies
        to this node's full name (rcl would leave the node on defaults without a word).
    **kwargs
        Passed to :class:`rclpy.lifecycle.LifecycleNode`.
    """

    def __init__(self, params_files=(), **kwargs):
        # undeclared names reach our callback, which names them (rclpy's own message is
        # "Invalid access to undeclared parameter(s): []")
        kwargs.setdefault('allow_undeclared_parameters', True)
        # the lifecycle services are LifecycleServices' (rclpy's kill the node and drop
        # requests, see .transitions)
        super().__init__('gear_modal_monitor', enable_communication_interface=False, **kwargs)
        self._check_params_files(params_files)
        self._declare_parameters()
        self.settings = MonitorSettings.from_flat(
            {s.name: self.get_parameter(s.name).value for s in PARAMETERS})
        # one BLAS thread: the monitor's matrices are small (a few hundred), and BLAS threads
        # spinning on both cores during a background build starved the executor and the
        # worker for seconds (measured: 2.8 s without input, 7 s without /diagnostics)
        self._blas = threadpool_limits(limits=1, user_api='blas')
        self._create_publishers()
        self.session: MonitorSession | None = None
        self.out = self.run_dir = None
        self.configure_error = ''
        self.unfinished: list[str] = []         # what the last close could not finish
        self.log_summary = ''                  # what the last close says about the logs
        self.subs, self.timer, self.worker = [], None, None
        self._gaps: dict[str, rm.SequenceGaps] = {}     # per input topic, made at activate
        self._queue: queue.Queue = queue.Queue()
        self._stop = threading.Event()         # the worker's
        self.stopping = threading.Event()      # the process stops: transitions give up
        # outputs, session and inputs: changed by transitions (their thread) and the stop
        self._lock = threading.RLock()
        # settings vs activation: a parameter set while activating is applied either way
        self._settings_lock = threading.Lock()
        self._active = False                   # the worker takes settings from the queue
        self._last_sample_ns: int | None = None
        self._unrecorded: list = []            # (t_ns, state message) before the bag opened
        self._reverting = False                # set_parameters back to the running values
        self._pending_revert = None            # (running settings, why) from the worker
        self._progress: _Progress | None = None     # while configure builds
        self._mode_names: list[str] = []       # the modes' status names, once published
        self._state = (Level.STALE, 'unconfigured: not monitoring (waiting for configure)')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.transitions = LifecycleServices(self, self.get_logger().warning, self.stopping)
        # /diagnostics in every state; a steady clock: with use_sim_time and no /clock yet
        # a ROS-time timer would never fire
        self._state_timer = self.create_timer(
            self.settings.outputs.diagnostics_period_s, self._on_state_tick,
            clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _check_params_files(self, files):
        """Each params file must have a section for this node (rcl says nothing otherwise)."""
        fqn = self.get_fully_qualified_name()
        key = f'"{self.get_name()}:"' if self.get_namespace() == '/' else f'"{fqn}:"'
        for path in files:
            if not any(section_applies(k, fqn) for k, _ in node_sections(path)):
                raise SettingsError(f'{path}: no section applies to this node ({fqn}); the '
                                    f'node would run on defaults (use "/**:" for every '
                                    f'namespace, or {key})')

    def _declare_parameters(self):
        """Declare every setting; a params file (``--ros-args --params-file``) with an unknown
        key or a value of the wrong type is a configuration error naming it."""
        from rclpy.exceptions import ParameterException
        known = {s.name for s in PARAMETERS} | set(ROS_OWN_PARAMETERS)
        unknown = sorted(set(self._parameter_overrides) - known)
        if unknown:
            raise SettingsError(f'unknown parameter(s) {", ".join(unknown)} (see '
                                'gear_modal_ros/monitor/settings.py for the names)')
        for s in PARAMETERS:
            try:
                self.declare_parameter(s.name, s.default, descriptor(s))
            except ParameterException as exc:
                value = self._parameter_overrides[s.name].value \
                    if s.name in self._parameter_overrides else s.default
                raise SettingsError(f'{s.name} = {value!r}: must be a {s.kind.__name__}'
                                    + (f' in [{s.lo:g}, {s.hi:g}]' if s.lo is not None else '')
                                    + f' ({type(exc).__name__})') from None

    def _create_publishers(self):
        # plain publishers: the node says "configuring" and "inactive" on /diagnostics too
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        topics = {k: (rm.message_class(ty), name) for k, (name, ty) in OUTPUT_TOPICS.items()}
        # no QoS event handlers: rclpy's defaults (an "incompatible QoS" log line) are two
        # waitables per publisher that the executor walks in Python for every input sample;
        # at 1 kHz they took a quarter of the GIL from the worker (measured with py-spy)
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.pubs = {k: self.create_publisher(cls, name, reliable, event_callbacks=quiet)
                     for k, (cls, name) in topics.items()}

    # ---- lifecycle transitions (the transition thread, see .transitions)
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Load the model, build (or load) the zone map, open the bag and the recording."""
        self._set_state(Level.STALE, 'configuring: loading the model', publish=True)
        try:
            first = self._build_first(self.settings)
            with self._lock:
                if self.stopping.is_set():
                    raise _Stopping()
                self._open(first)
        except _Stopping:
            self._set_state(Level.STALE, 'configure interrupted: the node is stopping')
            return TransitionCallbackReturn.FAILURE
        except GearModalError as exc:
            self.configure_error = str(exc)
            self.get_logger().error(f'configure failed: {exc}')
            self._set_state(Level.ERROR, f'configure failed: {exc}', publish=True)
            return TransitionCallbackReturn.FAILURE
        self._set_state(Level.STALE, 'inactive: configured, not monitoring until activated',
                        publish=True)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Subscribe to the inputs and start the worker; settings set since configure (or
        since deactivate) take effect now."""
        with self._lock:
            if self.stopping.is_set() or self.session is None:
                return TransitionCallbackReturn.FAILURE
            self._stop = threading.Event()
            self._queue = queue.Queue()
            self._last_sample_ns = None
            self._create_subscriptions()
            self.timer = self.create_timer(TICK_S, self._on_tick)
            self.worker = threading.Thread(target=self._work, name='gear_modal_worker',
                                           daemon=True)
            self.worker.start()
            topics = ', '.join(s.topic for s in self.session.sources)
            with self._settings_lock:               # the state timer sees both or neither
                self._active = True
                self._state = (Level.OK, f'active: monitoring {topics}')
                if self.settings != self.session.settings:
                    self._queue.put(('settings', 0, self.settings))
        self.get_logger().info(f'active: monitoring {topics}')
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Pause: no input, no monitoring (the bag and the recording stay open)."""
        with self._lock:
            self._stop_input('inactive: not monitoring (deactivated)')
            self._publish_not_active()
        self.get_logger().info('inactive: monitoring paused')
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Finish the bag and the recording; back to unconfigured."""
        with self._lock:
            self._finish_logs(announce=True)
            self._set_state(Level.STALE, 'unconfigured: not monitoring (cleaned up)',
                            publish=True)
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop whatever runs and finish the logs."""
        with self._lock:
            self._stop_input('finalized: not monitoring (shut down)')
            self._finish_logs(announce=True)
            self._publish_not_active()
        return TransitionCallbackReturn.SUCCESS

    def _build_first(self, settings: MonitorSettings) -> MonitorBuild:
        """:func:`build_monitor` and the compiled kernels, before any output is opened: a stop
        meanwhile leaves nothing to finish (the compile took 10-40 s here on a first run)."""
        self._progress = _Progress(self.stopping)
        self.get_logger().info('configuring: building the zone map (cached after the first '
                               'run)...')
        try:
            first = build_monitor(settings, progress=self._progress)
            self._check_torque_input(first)
            self._progress.phase('loading the compiled kernels')
            load_kernels()
        finally:
            self._progress = None
        if self.stopping.is_set():
            raise _Stopping()
        self.get_logger().info(f'zone map: {len(first.zone_map.zones)} zones over '
                               f'{first.zone_map.omega_range[0]:g}..'
                               f'{first.zone_map.omega_range[1]:g} rad/s, model hash '
                               f'{first.model.hash}')
        return first

    def _open(self, first: MonitorBuild):
        """Open the bag and the recording and start the session (under ``_lock``)."""
        run_name = 'gear_modal_' + datetime.now().strftime('%Y%m%d_%H%M%S_%f')
        self.out, self.run_dir = open_outputs(self.settings, self.get_name(), run_name, first,
                                              self.get_namespace(), publish=self._publish,
                                              log=self._log)
        for t_ns, msg in self._unrecorded:        # published while there was no bag yet
            self.out.record('diagnostics', msg, t_ns)
        self._unrecorded = []
        for e in self.out.log_errors:
            self.get_logger().error(e)
        self.get_logger().info(f'logging to {self.run_dir}')
        # a model file reloaded at run time is confined to model_dirs with every file it names
        self.session = MonitorSession(first, confined_build, self.out, BackgroundBuilds())
        inputs = input_statuses(self.out, self.session)
        self.out.extra_statuses = lambda t_ns: [self._state_status()] + inputs(t_ns)
        self.out.rejected = self._revert_parameters

    def _check_torque_input(self, first: MonitorBuild):
        # before any output is opened: a refused start leaves no unfinished files
        topic = self.settings.inputs.torque_topic
        if topic and not first.model.load_dependent:
            raise GearModalError(f'torque_topic {topic!r} is set but the model '
                                 f'{first.model.source} has no load-dependent stiffness (a '
                                 'mesh with kind: gear_data and torques_N_m, or kind: '
                                 'load_tables)')

    # ---- the state on /diagnostics
    def _set_state(self, level: Level, message: str, publish: bool = False):
        self._state = (level, message)
        if publish:
            self._publish_not_active()

    def _state_status(self):
        """``<node>: state``: OK when active, STALE while not monitoring, ERROR when configure
        failed."""
        level, message = self._state
        label = self._state_machine.current_state[1]
        return rm.extra_status(f'{self.get_name()}: state', level, message,
                               self.settings.outputs.hardware_id, {'lifecycle_state': label})

    def _on_state_tick(self):
        """Every ``diagnostics_period_s`` while not active (active: the session publishes)."""
        with self._settings_lock:
            if self._active:
                return
            progress = self._progress
            if progress is not None:
                self._state = (Level.STALE, f'configuring: {progress.text()}')
        self._publish_not_active()

    def _publish_not_active(self):
        """The state, and overall and every mode STALE: nobody takes an old OK for news."""
        now = self._now_ns()
        hw, name = self.settings.outputs.hardware_id, self.get_name()
        msg = rm.DiagnosticArray(header=rm.Header(stamp=rm.stamp(now)))
        state = self._state_status()
        why = f'not monitoring: {state.message}'
        msg.status.extend(rm.extra_status(n, Level.STALE, why, hw, {})
                          for n in self._mode_names + [f'{name}: overall'])
        msg.status.append(state)
        out = self.out
        if out is not None:
            msg.status.append(out.logging_diagnostic(*out.logging_report()))
            out.record('diagnostics', msg, now)
        elif len(self._unrecorded) < 1000:
            self._unrecorded.append((now, msg))
        self.pubs['diagnostics'].publish(msg)

    # ---- inputs
    def _create_subscriptions(self):
        self.subs = []
        self._gaps = {t: rm.SequenceGaps() for t in self._input_topics()}
        inputs = self.settings.inputs
        if inputs.torque_topic:
            tcls = rm.message_class(inputs.torque_type)
            self.subs.append(self.create_subscription(
                tcls, inputs.torque_topic,
                lambda data, info, c=tcls: self._on_torque(c, data, info),
                INPUT_QOS, raw=True, event_callbacks=self._input_events(inputs.torque_topic)))
        for i, src in enumerate(self.session.sources):
            cls = rm.message_class(src.msg_type)
            self.subs.append(self.create_subscription(
                cls, src.topic,
                lambda data, info, i=i, cls=cls: self._on_speed(i, cls, data, info),
                INPUT_QOS, raw=True, event_callbacks=self._input_events(src.topic)))
        self._ticks = 0

    def _input_topics(self) -> dict[str, str]:
        """{topic: expected message type} of every input."""
        inputs = self.settings.inputs
        expected = {s.topic: s.msg_type for s in self.session.sources}
        if inputs.torque_topic:
            expected[inputs.torque_topic] = inputs.torque_type
        return expected

    def _count_gaps(self, session, topic: str, info, t_ns: int):
        lost = self._gaps[topic].gap(info)
        if lost:
            session.count('lost_in_transport', lost, t_ns * 1e-9)

    def _input_events(self, topic: str) -> SubscriptionEventCallbacks:
        # the middleware counts best-effort samples that never reached this reader; with one
        # publisher the sequence gaps count them already (and the overwritten ones too)
        def lost(info):
            session = self.session
            if session is not None and not self._gaps[topic].single:
                session.count('lost_in_transport', int(info.total_count_change),
                              self._now_ns() * 1e-9)
        # only this one: the type check is _check_publishers', and a best-effort reader
        # is compatible with every publisher's QoS (no incompatible-QoS handler needed)
        return SubscriptionEventCallbacks(message_lost=lost, use_default_callbacks=False)

    def _check_publishers(self, session):
        """Publishers of another type on an input topic never reach the node: say so."""
        several = []
        for topic, want in self._input_topics().items():
            infos = self.get_publishers_info_by_topic(topic)
            self._gaps[topic].set_single(len(infos) == 1)
            if len(infos) > 1:
                several.append(topic)
            foreign = [f'{i.node_namespace.rstrip("/")}/{i.node_name} publishes {i.topic_type}'
                       for i in infos if i.topic_type != want]
            if foreign:
                session.external_problems[topic] = (
                    f'{topic}: ' + ', '.join(foreign) + f' (expected {want}; not received)')
            else:
                session.external_problems.pop(topic, None)
        session.loss_unobservable = several

    def _stop_input(self, state: str, worker_timeout_s: float = 5.0):
        """No more input, ticks or worker (under ``_lock``); ``state`` says why (STALE)."""
        with self._settings_lock:
            self._active = False
            self._state = (Level.STALE, state)
        for sub in self.subs:
            self.destroy_subscription(sub)
        self.subs = []
        if self.timer is not None:
            self.destroy_timer(self.timer)
            self.timer = None
        self._stop.set()
        if self.worker is not None and self.worker.is_alive():
            self.worker.join(timeout=max(worker_timeout_s, 0.0))
        self.worker = None

    def _finish_logs(self, timeout_s: float = 3.5, announce: bool = False):
        """Finish the bag and the recording (under ``_lock``); ``log_summary`` says how it went
        (``announce``: in the log too)."""
        session, self.session = self.session, None
        if session is not None:
            session.close()
        out, self.out = self.out, None
        if out is None:
            return
        wrote = out.bag is not None or out.rerun is not None
        if out.close(timeout_s=timeout_s):
            notes = '; '.join(out.log_errors)
            self.unfinished = []
            if not wrote:            # nothing opened (an unwritable output_dir, both off)
                self.log_summary = 'no logs were written: ' + (
                    notes or 'mcap_enabled and rerun_enabled are false')
            else:
                self.log_summary = f'logs finished in {self.run_dir}' + (
                    f' ({notes})' if notes else '')
            if announce:
                self.get_logger().info(self.log_summary)
        else:
            self.unfinished = list(out.unfinished)
            self.log_summary = (f'logs in {self.run_dir} NOT finished: '
                                + '; '.join(self.unfinished))
            for why in self.unfinished:
                self.get_logger().error(f'logs not finished: {why}')

    def stop(self, deadline: float):
        """End for a stop (main thread, not spinning): a running transition gives up, then the
        inputs, the worker and the logs, all by ``deadline`` (``time.monotonic()``)."""
        self.stopping.set()
        self.log_summary = ''                   # (a cleanup or shutdown said it already)

        def left() -> float:
            return deadline - time.monotonic()
        # a transition gives up at its next check (a sweep's next mesh frequency); one in a
        # compile is left behind (nothing is opened after it: the process ends first), one
        # opening the outputs holds _lock until they are open
        self.transitions.wait(min(0.5, left() - 2.5))
        if not self._lock.acquire(timeout=max(left() - 1.0, 0.1)):
            self.unfinished = ['the start-up did not stop in time']
            self.log_summary = 'logs not finished: the start-up did not stop in time'
            return
        try:
            self._stop_input('stopping: not monitoring',
                             worker_timeout_s=min(0.5, left() - 1.0))
            self._finish_logs(timeout_s=min(3.5, max(left(), 0.2)))
        finally:
            self._lock.release()

    # ---- input (subscription thread: decode, record, queue; nothing heavy)
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_speed(self, i: int, cls, data: bytes, info=None):
        session, out = self.session, self.out      # a shutdown transition may end them
        if session is None or out is None:
            return
        t_ns = self._now_ns()
        src = session.sources[i]
        out.log_input(src.topic, src.msg_type, data, t_ns)
        self._count_gaps(session, src.topic, info, t_ns)
        value = rm.decode_speed(src, data, cls)        # the replay's decoding: one definition
        if value is None:
            session.count('undecodable')
            return
        if i == 0:
            self._last_sample_ns = t_ns
        if self._queue.qsize() >= MAX_BACKLOG:
            # overload: bound the memory; the sample is in the MCAP log, not in the trend
            session.count('dropped_overload')
            return
        self._queue.put(('sample', t_ns, (i, value)))

    def _on_torque(self, cls, data: bytes, info=None):
        session, out = self.session, self.out
        if session is None or out is None:
            return
        t_ns = self._now_ns()
        inputs = self.settings.inputs
        out.log_input(inputs.torque_topic, inputs.torque_type, data, t_ns)
        self._count_gaps(session, inputs.torque_topic, info, t_ns)
        try:
            value = float(deserialize_message(data, cls).data)
        except Exception:  # noqa: BLE001 - a malformed message is counted, never fatal
            value = float('nan')
        self._queue.put(('torque', t_ns, value))

    def _on_tick(self):
        session = self.session
        if session is None:
            return
        if self._pending_revert is not None:
            self._apply_revert()
        self._ticks += 1
        if self._ticks % 8 == 1:                # every 2 s: who publishes on the inputs
            self._check_publishers(session)
        t_ns = self._now_ns()
        last = self._last_sample_ns
        # a clock that went back (a bag played with --loop --clock) is a tick too: the session
        # must see the reversal, whatever the stale check says
        if (last is None or t_ns < last
                or (t_ns - last) * 1e-9 > self.settings.prediction.stale_s):
            self._queue.put(('tick', t_ns, None))

    # ---- parameters (validated here, applied by the worker)
    def _on_set_parameters(self, params):
        session = self.session
        try:
            mine = {p.name: p.value for p in params if p.name not in ROS_OWN_PARAMETERS}
            cand = MonitorSettings.from_flat(mine, self.settings)
            if self._reverting:
                self.settings = cand                 # back to the values in service
                return SetParametersResult(successful=True)
            if mine and self._state_machine.current_state[1] == 'finalized':
                raise SettingsError('the node is finalized (shut down): no setting takes '
                                    'effect any more')
            model = session.model if session is not None else None
            dirs = None
            if cand.model_file != self.settings.model_file:
                self._check_model_dir(cand.model_file)
                dirs = allowed_model_dirs(self.settings)    # the tables it names too
            if cand.model_file != self.settings.model_file or model is None:
                # a bad file is refused now, an outside table before it is opened
                model = load_model(resolve_model_path(cand.model_file), allowed_dirs=dirs)
            cand.zones.resolved(model.operating_range_rad_s)   # the zone range fits it
        except GearModalError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        with self._settings_lock:
            self.settings = cand
            if self._active:                         # else on_activate applies them
                self._queue.put(('settings', 0, cand))
        return SetParametersResult(successful=True)

    def _revert_parameters(self, running: MonitorSettings, why: str):
        """A background rebuild failed (worker thread): the parameters go back to the values in
        service, on the executor thread, where parameter requests are handled too."""
        self._pending_revert = (running, why)

    def _apply_revert(self):
        from rclpy.parameter import Parameter
        running, why = self._pending_revert
        self._pending_revert = None
        old, back = self.settings.to_flat(), running.to_flat()
        names = sorted(k for k in back if back[k] != old[k] and BY_NAME[k].rebuild)
        if not names:
            return
        self._reverting = True
        try:
            results = self.set_parameters([Parameter(k, value=back[k]) for k in names])
        finally:
            self._reverting = False
        failed = [k for k, r in zip(names, results) if not r.successful]
        note = f' (could not set back: {", ".join(failed)})' if failed else ''
        self.get_logger().error(f'parameters {", ".join(names)} set back to the values in '
                                f'service{note}: {why}')

    def _check_model_dir(self, path: str):
        """A run-time ``model_file`` must lie in one of ``model_dirs`` (when they are set)."""
        dirs = allowed_model_dirs(self.settings)
        if dirs is None:
            return
        allowed = [Path(d).resolve() for d in dirs]
        target = resolve_model_path(path).resolve()
        if not any(target.is_relative_to(d) for d in allowed):
            raise SettingsError(f'model_file {path!r} is outside model_dirs '
                                f'({", ".join(str(d) for d in allowed)})')

    # ---- worker
    def _publish(self, key, msg):
        if key == 'diagnostics':                # their names, for the STALE ones when inactive
            self._mode_names = [s.name for s in msg.status if ': mode ' in s.name]
        self.pubs[key].publish(msg)

    def _log(self, severity: str, text: str):
        log = self.get_logger()
        {'error': log.error, 'warn': log.warning}.get(severity, log.info)(text)

    def _work(self):
        stop, q, session = self._stop, self._queue, self.session
        while not stop.is_set():
            try:
                item = q.get(timeout=0.05)
            except queue.Empty:
                item = None
            try:
                if item is None:
                    session.poll()                  # swap in a finished build
                else:
                    self._handle(session, *item)
            except Exception as exc:  # noqa: BLE001 - keep monitoring, say what happened
                if not stop.is_set():             # (stopping: the node may be gone)
                    self.get_logger().error(f'worker: {type(exc).__name__}: {exc}')

    def _handle(self, session: MonitorSession, kind: str, t_ns: int, payload):
        if kind == 'sample':
            i, value = payload
            session.feed_sample(t_ns, value, i, backlog=not self._queue.empty())
        elif kind == 'tick':
            session.tick(t_ns)
        elif kind == 'torque':
            session.feed_torque(t_ns, payload)
        elif kind == 'settings':
            if session.apply_settings(payload) == 'building':
                self.get_logger().info('new settings: building the zone map in the '
                                       'background; monitoring goes on with the old one')

    def close(self):
        """Stop the input, the worker and the builds; finish the bag and the recording."""
        with self._lock:
            self._stop_input('closed: not monitoring')
            self._finish_logs()


# ---- the process
class _StopSignal:
    """SIGTERM and SIGINT (Python handlers: rclpy's own shut the context down under whatever
    ran, an RCLError traceback at start-up). The first starts the stop and notes its time;
    later ones are ignored: the stop is bounded by :data:`STOP_S`, and ros2 launch's SIGTERM
    after its SIGINT (or a second Ctrl-C) must not cut the logs short."""

    def __init__(self):
        self.event = threading.Event()
        self.t: float | None = None

    def __call__(self, signum, frame):
        if self.t is None:
            self.t = time.monotonic()
        self.event.set()

    def install(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self)


def _say(text: str, code: int) -> int:
    print(f'gear_modal_monitor: {text}', file=sys.stderr)
    return code


def _rcl_reason(exc: Exception) -> str:
    """rcl's complaint about an argument in one line, without its source locations."""
    if isinstance(exc, _rclpy.UnknownROSArgsError):
        return 'unknown ROS argument(s): ' + re.sub(r"[\[\]']", '', str(exc))
    text = re.sub(r', at /\S+:\d+', '', str(exc))
    text = re.sub(r'^failed to (initialize|parse) (rcl|logging|arguments): ', '', text)
    return (text.splitlines() or [type(exc).__name__])[0][:300]


class _HeldStderr:
    """Hold back what rcl writes to stderr (fd 2) meanwhile: ``text`` once done. A refused
    argument gets rcl's "Failed to parse global arguments" on top of the reason rclpy raises;
    the user gets one line."""

    def __enter__(self):
        import tempfile
        sys.stderr.flush()
        self._file = tempfile.TemporaryFile()
        self._saved = os.dup(2)
        os.dup2(self._file.fileno(), 2)
        self.text = ''
        return self

    def __exit__(self, *exc):
        try:
            ctypes.CDLL(None).fflush(None)
        except (OSError, AttributeError):
            pass
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._file.seek(0)
        self.text = self._file.read().decode('utf-8', 'replace')
        self._file.close()
        return False


def _spin(node: GearModalMonitor, stop: _StopSignal) -> int:
    """Spin until a stop (autostart: configure and activate meanwhile); 0, or raise the
    configuration error of an autostart that failed."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    started: list = []
    if node.settings.session.autostart:
        node.transitions.start([Transition.TRANSITION_CONFIGURE,
                                Transition.TRANSITION_ACTIVATE], done=started.append)
    try:
        while not stop.event.is_set():
            executor.spin_once(timeout_sec=0.1)     # a signal is seen within 0.1 s
            if started and not all(started[0]) and not stop.event.is_set():
                raise GearModalError(node.configure_error or 'the start-up failed (see the '
                                     'log)')
    except ExternalShutdownException:
        pass
    finally:
        executor.remove_node(node)
    return 0


def _finish(node: GearModalMonitor, stop: _StopSignal, code: int) -> int:
    """Stop the node within :data:`STOP_S` of the signal (or of now), say what became of the
    logs, destroy it; the exit code."""
    t0 = stop.t if stop.t is not None else time.monotonic()
    node.stop(t0 + STOP_S - _EXIT_RESERVE_S)
    if node.log_summary:
        print(f'gear_modal_monitor: {node.log_summary}', file=sys.stderr)
    node.destroy_node()
    return code or (1 if node.unfinished else 0)


def run(argv) -> int:
    """The node's process from the command line ``argv`` (``argv[0]`` the program); the exit
    code: 0, 1 (a log could not be finished) or 2 (a command-line or configuration error).

    Parameters
    ----------
    argv : list of str

    Returns
    -------
    int
    """
    stop = _StopSignal()
    stop.install()
    try:
        files = params_files_in(argv)
        for path in files:                      # before rcl reads them (a traceback there)
            node_sections(path)
    except GearModalError as exc:
        return _say(f'configuration error: {exc}', 2)
    try:
        with _HeldStderr() as said:
            rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except _ARG_ERRORS as exc:              # rcl's own lines ("Failed to parse ...") dropped
        return _say(f'bad argument: {_rcl_reason(exc)}', 2)
    sys.stderr.write(said.text)
    node, code = None, 0
    try:
        try:
            node = GearModalMonitor(params_files=files)
        except _ARG_ERRORS as exc:             # a node name or namespace rcl refuses
            return _say(f'bad argument: {_rcl_reason(exc)}', 2)
        code = _spin(node, stop)
    except GearModalError as exc:
        code = _say(f'configuration error: {exc}', 2)
    finally:
        if node is not None:
            code = _finish(node, stop, code)
        rclpy.try_shutdown()
    return code


def main(args=None):
    """Entry point of ``gear_modal_monitor`` (and ``gear-modal monitor``): :func:`run`, then
    the process ends at once with its code (see :func:`_end_process`); it does not return.

    Parameters
    ----------
    args : list of str or None
        The command line (``argv[0]`` the program); None: ``sys.argv``.
    """
    # `kill -USR1 <pid>` prints every thread's stack: a hung node can be diagnosed in place
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    _end_process(run(list(sys.argv if args is None else args)))


def _end_process(code: int):
    """Exit without Python's finalization: the logs are finished and rclpy is shut down by
    now, and finalization took 1.3 s more here (numba 0.8 s, Rerun's at-exit flush, which
    waits on an abandoned recording) with daemon threads (an abandoned build or compile)
    still running."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    try:
        ctypes.CDLL(None).fflush(None)          # C stdio (rcutils' console output)
    except (OSError, AttributeError):
        pass
    os._exit(code)


if __name__ == '__main__':
    main()
