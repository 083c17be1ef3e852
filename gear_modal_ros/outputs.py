"""Output messages of the monitor, shared by the live node and the replay (adapter layer).

Given the pipeline's steps it decides what to publish (diagnostics on every state change and
every ``diagnostics_period_s`` of sample time; resonance warnings only when something is not
OK; basis eigenvalues, NF and Omega after each basis update), logs each message to the MCAP bag
and logs the same information to Rerun. Logging failures (disk full, unwritable directory) are
kept in ``log_errors`` and reported in diagnostics; monitoring goes on.
"""
from __future__ import annotations

from rclpy.serialization import serialize_message

from . import ros_messages as rm

DIAG_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'
ARRAY_TYPE = 'std_msgs/msg/Float64MultiArray'
FLOAT_TYPE = 'std_msgs/msg/Float64'


class MonitorOutputs:
    def __init__(self, node_name: str, hardware_id: str, bag=None, rerun=None,
                 diagnostics_period_s: float = 1.0, namespace: str = ''):
        self.node_name = node_name
        self.hardware_id = hardware_id
        self.bag, self.rerun = bag, rerun
        self.period_ns = int(diagnostics_period_s * 1e9)
        base = f'{namespace.rstrip("/")}/{node_name}'
        self.topics = {
            'diagnostics': ('/diagnostics', DIAG_TYPE, True),
            'warnings': (f'{base}/resonance_warnings', DIAG_TYPE, True),
            'eigenvalues': (f'{base}/basis_eigenvalues', ARRAY_TYPE, True),
            'nf': (f'{base}/normalization_factors', ARRAY_TYPE, True),
            'mesh': (f'{base}/mesh_frequency', FLOAT_TYPE, True),
        }
        self._last_diag_ns: int | None = None
        self.log_errors: list[str] = []
        # callable returning extra statuses (input health), built only when diagnostics go out
        self.extra_statuses = None

    def log_input(self, topic: str, type_name: str, data: bytes, t_ns: int):
        self._bag_write(topic, type_name, data, t_ns, reliable=False)

    def _bag_write(self, topic, type_name, data, t_ns, reliable=True):
        if self.bag is None:
            return
        try:
            self.bag.write(topic, type_name, data, t_ns, reliable=reliable)
        except Exception as exc:  # noqa: BLE001 - disk full, closed file...: report, go on
            msg = f'MCAP logging failed: {type(exc).__name__}: {exc}'
            if not self.log_errors or self.log_errors[-1] != msg:
                self.log_errors.append(msg)

    def _emit(self, key, msg, t_ns, out):
        topic, typ, _ = self.topics[key]
        self._bag_write(topic, typ, serialize_message(msg), t_ns)
        out.append((key, msg))

    def on_step(self, t_ns: int, step) -> list:
        """Messages to publish for a pipeline step: [(key, msg)], already logged."""
        out = []
        due = (self._last_diag_ns is None or step.changes
               or t_ns - self._last_diag_ns >= self.period_ns)
        if due:
            self._last_diag_ns = t_ns
            diag = rm.diagnostic_array(step.records, step.overall, self.node_name,
                                       self.hardware_id, t_ns)
            if self.extra_statuses is not None:
                diag.status.extend(self.extra_statuses())
            if self.log_errors:
                diag.status.append(rm.extra_status(f'{self.node_name}: logging', 1,
                                                   self.log_errors[-1], self.hardware_id,
                                                   {'errors': len(self.log_errors)}))
            self._emit('diagnostics', diag, t_ns, out)
            if step.overall.level > 0:
                self._emit('warnings', rm.diagnostic_array(
                    step.records, step.overall, self.node_name, self.hardware_id, t_ns,
                    only_not_ok=True), t_ns, out)
        if self.rerun is not None and step.changes:
            self._rerun(lambda: self.rerun.log_changes(t_ns, step.changes))
        return out

    def on_basis(self, t_ns: int, basis) -> list:
        out = []
        self._emit('eigenvalues', rm.eigenvalue_array(basis), t_ns, out)
        self._emit('nf', rm.nf_array(basis), t_ns, out)
        self._emit('mesh', rm.mesh_frequency(basis.omega_rad_s), t_ns, out)
        if self.rerun is not None:
            self._rerun(lambda: self.rerun.log_basis(t_ns, basis))
        return out

    def on_omega(self, t_ns: int, omega: float):
        if self.rerun is not None:
            self._rerun(lambda: self.rerun.log_omega(t_ns, omega))

    def _rerun(self, fn):
        try:
            fn()
        except Exception as exc:  # noqa: BLE001 - the viewer log must not stop monitoring
            msg = f'Rerun logging failed: {type(exc).__name__}: {exc}'
            if not self.log_errors or self.log_errors[-1] != msg:
                self.log_errors.append(msg)

    def close(self):
        for obj in (self.bag, self.rerun):
            if obj is not None:
                try:
                    obj.close()
                except Exception as exc:  # noqa: BLE001
                    self.log_errors.append(f'closing {type(obj).__name__}: {exc}')
