"""``gear_modal_monitor``: a managed (lifecycle) rclpy node, a thin adapter over the session.

Lifecycle (ros2/demos ``lifecycle_py``): **configure** loads the model and builds the zone map
(progress on /diagnostics while it runs), opens the bag and the recording; **activate**
subscribes to the speed (and torque) topics and starts monitoring; **deactivate** pauses (no
input, no output); **cleanup** and **shutdown** finish the bag and the recording. With
``autostart`` (the default) the node configures and activates itself at start-up, as a plain
node; ``autostart: false`` leaves it unconfigured for a lifecycle manager.

While active it subscribes to one or more shaft-speed topics, hands each sample to a worker
thread (the subscription callback only decodes, records and queues), and publishes:

- ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): a status per elastic mode named
  ``<node>: mode <j> (<f> Hz)`` with the label's time-invariant frequency, plus
  ``<node>: overall`` and ``<node>: speed input``, key-values holding the warning record;
- ``~/resonance_warnings``: the statuses that are not OK (reliable QoS);
- ``~/basis_eigenvalues``, ``~/normalization_factors`` (std_msgs/Float64MultiArray with a filled
  layout) and ``~/mesh_frequency`` (std_msgs/Float64) after each basis update.

The worker feeds :class:`~gear_modal_ros.monitor.session.MonitorSession`, the same session the
replay runs. Zone maps and models for new parameters or a new load are built on a background
thread and swapped in when ready; meanwhile monitoring, publishing and logging go on.
"""
from __future__ import annotations

import faulthandler
import queue
import signal
import sys
import threading
from datetime import datetime
from pathlib import Path

import rclpy
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from threadpoolctl import threadpool_limits

from ..errors import GearModalError, SettingsError
from ..io.builds import build_monitor
from ..io.resources import resolve_model_path
from ..model.loader import load_model
from ..monitor.levels import Level
from ..monitor.session import TICK_S, BackgroundBuilds, MonitorBuild, MonitorSession
from ..monitor.settings import BY_NAME, PARAMETERS, MonitorSettings, Setting
from . import messages as rm
from .outputs import input_statuses, open_outputs

__all__ = ['GearModalMonitor', 'main', 'MAX_BACKLOG', 'INPUT_QOS']

MAX_BACKLOG = 2000          # queued samples (2 s at 1 kHz) before the input is shed
# sensor-data QoS (best effort, matches any publisher) with a deep reader history: while the
# executor is busy (a parameter request loading a model file) the input waits in DDS
INPUT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=qos_profile_sensor_data.durability,
                       history=qos_profile_sensor_data.history)


def descriptor(s: Setting) -> ParameterDescriptor:
    """The ROS parameter descriptor of a setting (description and range)."""
    d = ParameterDescriptor(description=s.description, read_only=s.fixed)
    if s.lo is not None and s.kind is float:
        d.floating_point_range = [FloatingPointRange(from_value=float(s.lo),
                                                     to_value=float(s.hi), step=0.0)]
    elif s.lo is not None and s.kind is int:
        d.integer_range = [IntegerRange(from_value=int(s.lo), to_value=int(s.hi), step=1)]
    return d


class _Progress:
    """Counts the zone-map sweep as it runs (the configure progress report)."""

    def __init__(self):
        self.done = self.total = 0
        self.desc = 'loading the model'

    def __call__(self, iterable, desc=''):
        items = list(iterable)
        self.total, self.desc = len(items), desc or 'sweep'
        for i, x in enumerate(items):
            self.done = i
            yield x
        self.done = self.total

    def text(self) -> str:
        if not self.total:
            return self.desc
        return (f'building the {self.desc}: {100 * self.done / self.total:.0f} % '
                f'({self.done}/{self.total} mesh frequencies)')


class GearModalMonitor(LifecycleNode):
    """The monitor node; see the module doc. Raises GearModalError for bad parameters."""

    def __init__(self, **kwargs):
        # undeclared names reach our callback, which names them (rclpy's own message is
        # "Invalid access to undeclared parameter(s): []")
        kwargs.setdefault('allow_undeclared_parameters', True)
        super().__init__('gear_modal_monitor', **kwargs)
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
        self.unfinished: list[str] = []         # what close() could not finish
        self.subs, self.timer, self.worker = [], None, None
        self._gaps: dict[str, rm.SequenceGaps] = {}     # per input topic, made at activate
        self._queue: queue.Queue = queue.Queue()
        self._stop = threading.Event()
        self._last_sample_ns: int | None = None
        self._unrecorded: list = []            # (t_ns, state message) before the bag opened
        self._reverting = False                # set_parameters back to the running values
        self._pending_revert = None            # (running settings, why) from the worker
        self.add_on_set_parameters_callback(self._on_set_parameters)

    def _declare_parameters(self):
        """Declare every setting; a params file (``--ros-args --params-file``) with an unknown
        key or a value of the wrong type is a configuration error naming it."""
        from rclpy.exceptions import ParameterException
        known = {s.name for s in PARAMETERS} | {'use_sim_time'}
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
        topics = {'diagnostics': (rm.DiagnosticArray, '/diagnostics'),
                  'warnings': (rm.DiagnosticArray, '~/resonance_warnings'),
                  'eigenvalues': (rm.Float64MultiArray, '~/basis_eigenvalues'),
                  'nf': (rm.Float64MultiArray, '~/normalization_factors'),
                  'mesh': (rm.Float64, '~/mesh_frequency'),
                  'cross_nf': (rm.Float64MultiArray, '~/cross_stage_nf')}
        # no QoS event handlers: rclpy's defaults (an "incompatible QoS" log line) are two
        # waitables per publisher that the executor walks in Python for every input sample;
        # at 1 kHz they took a quarter of the GIL from the worker (measured with py-spy)
        quiet = PublisherEventCallbacks(use_default_callbacks=False)
        self.pubs = {k: self.create_publisher(cls, name, reliable, event_callbacks=quiet)
                     for k, (cls, name) in topics.items()}

    # ---- lifecycle transitions
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Load the model, build (or load) the zone map, open the bag and the recording."""
        try:
            first = self._build_reporting_progress()
            self._check_torque_input(first)
        except GearModalError as exc:
            self.configure_error = str(exc)
            self.get_logger().error(f'configure failed: {exc}')
            self._publish_state(Level.ERROR, f'configure failed: {exc}')
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info(f'zone map: {len(first.zone_map.zones)} zones over '
                               f'{first.zone_map.omega_range[0]:g}..'
                               f'{first.zone_map.omega_range[1]:g} rad/s, model hash '
                               f'{first.model.hash}')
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
        self.session = MonitorSession(first, build_monitor, self.out, BackgroundBuilds())
        self.out.extra_statuses = input_statuses(self.out, self.session)
        self.out.rejected = self._revert_parameters
        self._publish_state(Level.OK, 'configured (inactive): not monitoring until activated')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Subscribe to the inputs and start the worker."""
        self._stop = threading.Event()
        self._queue = queue.Queue()
        self._last_sample_ns = None
        self._create_subscriptions()
        self.timer = self.create_timer(TICK_S, self._on_tick)
        self.worker = threading.Thread(target=self._work, name='gear_modal_worker',
                                       daemon=True)
        self.worker.start()
        self.get_logger().info('active: monitoring '
                               + ', '.join(s.topic for s in self.session.sources))
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Pause: no input, no monitoring (the bag and the recording stay open)."""
        self._stop_input()
        self._publish_state(Level.STALE, 'inactive: not monitoring (deactivated)')
        self.get_logger().info('inactive: monitoring paused')
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Finish the bag and the recording; back to unconfigured."""
        self._finish_logs()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop whatever runs and finish the logs."""
        self.close()
        return TransitionCallbackReturn.SUCCESS

    def _build_reporting_progress(self) -> MonitorBuild:
        """:func:`build_monitor` on this thread while another reports its progress."""
        progress, done = _Progress(), threading.Event()

        def report():
            while not done.wait(1.0):
                self._publish_state(Level.OK, f'configuring: {progress.text()}')
        self.get_logger().info('configuring: building the zone map (cached after the first '
                               'run)...')
        reporter = threading.Thread(target=report, name='gear_modal_progress', daemon=True)
        reporter.start()
        try:
            return build_monitor(self.settings, progress=progress)
        finally:
            done.set()
            reporter.join()

    def _check_torque_input(self, first: MonitorBuild):
        # before any output is opened: a refused start leaves no unfinished files
        topic = self.settings.inputs.torque_topic
        if topic and not first.model.load_dependent:
            raise GearModalError(f'torque_topic {topic!r} is set but the model '
                                 f'{first.model.source} has no load-dependent stiffness (a '
                                 'mesh with kind: gear_data and torques_N_m, or kind: '
                                 'load_tables)')

    def _publish_state(self, level: Level, message: str):
        """A ``<node>: state`` status (configuring, configured, inactive, failed)."""
        now = self.get_clock().now().nanoseconds
        msg = rm.DiagnosticArray(header=rm.Header(stamp=rm.stamp(now)))
        msg.status.append(rm.extra_status(f'{self.get_name()}: state', level, message,
                                          self.settings.outputs.hardware_id, {}))
        if self.out is not None:
            self.out.record('diagnostics', msg, now)
        elif len(self._unrecorded) < 1000:
            self._unrecorded.append((now, msg))
        self.pubs['diagnostics'].publish(msg)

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

    def _count_gaps(self, topic: str, info, t_ns: int):
        lost = self._gaps[topic].gap(info)
        if lost:
            self.session.count('lost_in_transport', lost, t_ns * 1e-9)

    def _input_events(self, topic: str) -> SubscriptionEventCallbacks:
        # the middleware counts best-effort samples that never reached this reader; with one
        # publisher the sequence gaps count them already (and the overwritten ones too)
        def lost(info):
            if not self._gaps[topic].single:
                self.session.count('lost_in_transport', int(info.total_count_change),
                                   self._now_ns() * 1e-9)
        # only this one: the type check is _check_publishers', and a best-effort reader
        # is compatible with every publisher's QoS (no incompatible-QoS handler needed)
        return SubscriptionEventCallbacks(message_lost=lost, use_default_callbacks=False)

    def _check_publishers(self):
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
                self.session.external_problems[topic] = (
                    f'{topic}: ' + ', '.join(foreign) + f' (expected {want}; not received)')
            else:
                self.session.external_problems.pop(topic, None)
        self.session.loss_unobservable = several

    def _stop_input(self):
        for sub in self.subs:
            self.destroy_subscription(sub)
        self.subs = []
        if self.timer is not None:
            self.destroy_timer(self.timer)
            self.timer = None
        self._stop.set()
        if self.worker is not None and self.worker.is_alive():
            self.worker.join(timeout=5.0)
        self.worker = None

    def _finish_logs(self):
        if self.session is not None:
            self.session.close()
            self.session = None
        if self.out is not None:
            # 3.5 s for the sinks: with a stalled Rerun writer on a full disk the SDK's own
            # teardown took another ~1.1 s (SIGTERM -> exit 5.06 s with 4.0), and shutdown
            # promises 5 s
            if self.out.close(timeout_s=3.5):
                self.get_logger().info(f'logs finished in {self.run_dir}')
            else:
                self.unfinished = list(self.out.unfinished)
                for why in self.unfinished:
                    self.get_logger().error(f'logs not finished: {why}')
            self.out = None

    # ---- input (subscription thread: decode, record, queue; nothing heavy)
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_speed(self, i: int, cls, data: bytes, info=None):
        t_ns = self._now_ns()
        src = self.session.sources[i]
        self.out.log_input(src.topic, src.msg_type, data, t_ns)
        self._count_gaps(src.topic, info, t_ns)
        try:
            value = rm.extract_speed(src, deserialize_message(data, cls))
        except Exception:  # noqa: BLE001 - a malformed message is counted, never fatal
            value = None
        if value is None:
            self.session.count('undecodable')
            return
        if i == 0:
            self._last_sample_ns = t_ns
        if self._queue.qsize() >= MAX_BACKLOG:
            # overload: bound the memory; the sample is in the MCAP log, not in the trend
            self.session.count('dropped_overload')
            return
        self._queue.put(('sample', t_ns, (i, value)))

    def _on_torque(self, cls, data: bytes, info=None):
        t_ns = self._now_ns()
        inputs = self.settings.inputs
        self.out.log_input(inputs.torque_topic, inputs.torque_type, data, t_ns)
        self._count_gaps(inputs.torque_topic, info, t_ns)
        try:
            value = float(deserialize_message(data, cls).data)
        except Exception:  # noqa: BLE001 - a malformed message is counted, never fatal
            value = float('nan')
        self._queue.put(('torque', t_ns, value))

    def _on_tick(self):
        if self._pending_revert is not None:
            self._apply_revert()
        self._ticks += 1
        if self._ticks % 8 == 1:                # every 2 s: who publishes on the inputs
            self._check_publishers()
        t_ns = self._now_ns()
        last = self._last_sample_ns
        if last is None or (t_ns - last) * 1e-9 > self.settings.prediction.stale_s:
            self._queue.put(('tick', t_ns, None))

    # ---- parameters (validated here, applied by the worker)
    def _on_set_parameters(self, params):
        try:
            mine = {p.name: p.value for p in params if p.name != 'use_sim_time'}  # rclpy's own
            cand = MonitorSettings.from_flat(mine, self.settings)
            if self._reverting:
                self.settings = cand                 # back to the values in service
                return SetParametersResult(successful=True)
            model = self.session.model if self.session is not None else None
            if cand.model_file != self.settings.model_file:
                self._check_model_dir(cand.model_file)
                model = load_model(resolve_model_path(cand.model_file))  # a bad file: now
            if model is not None:
                cand.zones.resolved(model.operating_range_rad_s)  # the zone range fits it
        except GearModalError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.settings = cand
        if self.session is not None:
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
        allowed = [Path(d).resolve() for d in self.settings.session.model_dirs if d]
        if not allowed:
            return
        target = resolve_model_path(path).resolve()
        if not any(target.is_relative_to(d) for d in allowed):
            raise SettingsError(f'model_file {path!r} is outside model_dirs '
                                f'({", ".join(str(d) for d in allowed)})')

    # ---- worker
    def _publish(self, key, msg):
        self.pubs[key].publish(msg)

    def _log(self, severity: str, text: str):
        log = self.get_logger()
        {'error': log.error, 'warn': log.warning}.get(severity, log.info)(text)

    def _work(self):
        stop, q = self._stop, self._queue
        while not stop.is_set():
            try:
                item = q.get(timeout=0.05)
            except queue.Empty:
                item = None
            try:
                if item is None:
                    self.session.poll()             # swap in a finished build
                else:
                    self._handle(*item)
            except Exception as exc:  # noqa: BLE001 - keep monitoring, say what happened
                self.get_logger().error(f'worker: {type(exc).__name__}: {exc}')

    def _handle(self, kind: str, t_ns: int, payload):
        if kind == 'sample':
            i, value = payload
            self.session.feed_sample(t_ns, value, i, backlog=not self._queue.empty())
        elif kind == 'tick':
            self.session.tick(t_ns)
        elif kind == 'torque':
            self.session.feed_torque(t_ns, payload)
        elif kind == 'settings':
            if self.session.apply_settings(payload) == 'building':
                self.get_logger().info('new settings: building the zone map in the '
                                       'background; monitoring goes on with the old one')

    def close(self):
        """Stop the input, the worker and the builds; finish the bag and the recording."""
        self._stop_input()
        self._finish_logs()


def _autostart(node: GearModalMonitor) -> bool:
    """configure + activate (a plain node); False if configure failed."""
    node.trigger_configure()
    if node.session is None:
        return False
    node.trigger_activate()
    return True


def main(args=None):
    """Entry point of ``gear_modal_monitor`` (and ``gear-modal monitor``)."""
    # `kill -USR1 <pid>` prints every thread's stack: a hung node can be diagnosed in place
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = GearModalMonitor()
        if node.settings.session.autostart and not _autostart(node):
            raise GearModalError(node.configure_error)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except GearModalError as exc:
        print(f'gear_modal_monitor: configuration error: {exc}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            run_dir = node.run_dir
            node.close()
            if node.unfinished:
                print(f'gear_modal_monitor: logs in {run_dir} NOT finished: '
                      + '; '.join(node.unfinished), file=sys.stderr)
                code = code or 1
            elif run_dir is not None:
                print(f'gear_modal_monitor: logs finished in {run_dir}', file=sys.stderr)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
