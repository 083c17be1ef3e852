"""ROS message building for the monitor's outputs (adapter layer; needs the message packages).

Levels go in as ``bytes([level])``: DiagnosticStatus.level is a byte field in these bindings
and a plain int serialises garbage.
"""
from __future__ import annotations

import math
import struct

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import deserialize_message
from std_msgs.msg import (Float64, Float64MultiArray, Header,
                          MultiArrayDimension)

from ..monitor.levels import Level
from ..monitor.prediction import WarningRecord
from ..monitor.sources import SpeedSource

LEVEL_BYTES = {Level.OK: DiagnosticStatus.OK, Level.WARN: DiagnosticStatus.WARN,
               Level.ERROR: DiagnosticStatus.ERROR, Level.STALE: DiagnosticStatus.STALE}
RECORD_KEYS = ('level_name', 'mode_frequency_hz', 'damping_ratio', 'zone_kind', 'harmonic',
               'cause', 'stage', 'nf_now', 'nf_min_in_zone', 'zone_lo_rad_s', 'zone_hi_rad_s',
               'zone_lo_rpm', 'zone_hi_rpm', 'omega_rad_s', 'shaft_rpm', 'margin_rad_s',
               'margin_pct', 'rate_rad_s2', 'rate_sigma_rad_s2', 'time_to_entry_s',
               'growth_rate_per_s', 'stability_margin', 'eigenvalue_error_per_s',
               'informational', 'model_hash', 'event', 'event_zone')


def message_class(type_name: str):
    """The Python class of a ROS message type name such as ``std_msgs/msg/Float64``."""
    pkg, _, name = type_name.split('/')
    mod = __import__(f'{pkg}.msg', fromlist=[name])
    return getattr(mod, name)


def extract_speed(source: SpeedSource, msg) -> float | None:
    """The measured speed in a deserialised message, or None (e.g. the joint is missing)."""
    if source.is_joint_state:
        try:
            i = list(msg.name).index(source.joint_name)
        except ValueError:
            return None
        return float(msg.velocity[i]) if i < len(msg.velocity) else None
    return float(msg.data)


#: CDR scalars read without rclpy: type -> (little-endian format, big-endian format)
_CDR_SCALARS = {'std_msgs/msg/Float64': ('<d', '>d'), 'std_msgs/msg/Float32': ('<f', '>f')}
_CDR_HEADERS = {b'\x00\x01': 0, b'\x00\x00': 1}        # CDR_LE, CDR_BE: format index


def decode_speed(source: SpeedSource, data: bytes, cls) -> float | None:
    """The measured speed in a serialized message, or None if it does not decode.

    Float64 and Float32 are read from the CDR bytes (the 4-byte encapsulation header, then the
    value: exactly what rclpy returns for them, without its per-message cost); any other type
    or size goes through ``rclpy.serialization.deserialize_message`` and
    :func:`extract_speed`."""
    fmts = _CDR_SCALARS.get(source.msg_type)
    if fmts is not None:
        k = _CDR_HEADERS.get(bytes(data[:2]))
        if k is not None and len(data) == 4 + struct.calcsize(fmts[k]):
            return struct.unpack_from(fmts[k], data, 4)[0]
    try:
        return extract_speed(source, deserialize_message(data, cls))
    except Exception:  # noqa: BLE001 - a damaged message is skipped and counted
        return None


def stamp(t_ns: int) -> Time:
    return Time(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


def _fmt(v) -> str:
    if isinstance(v, float):
        if math.isinf(v):
            return 'inf' if v > 0 else '-inf'
        if math.isnan(v):
            return 'nan'
        return f'{v:.6g}'
    return str(v)


def status_name(node_name: str, rec: WarningRecord) -> str:
    """``<node>: mode <j> (<f> Hz)`` with the label's time-invariant frequency (stable over a
    run, whatever the live frequency does), or ``<node>: overall``."""
    if rec.mode == 0:
        return f'{node_name}: overall'
    return f'{node_name}: {rec.label}'


def status(rec: WarningRecord, node_name: str, hardware_id: str) -> DiagnosticStatus:
    values = [KeyValue(key=k, value=_fmt(getattr(rec, k))) for k in RECORD_KEYS]
    values += [KeyValue(key=f'info_{i}', value=s) for i, s in enumerate(rec.info)]
    return DiagnosticStatus(level=LEVEL_BYTES[Level(rec.level)], name=status_name(node_name, rec),
                            message=rec.message, hardware_id=hardware_id, values=values)


def diagnostic_array(records, overall, node_name: str, hardware_id: str, t_ns: int,
                     only_not_ok: bool = False) -> DiagnosticArray:
    msg = DiagnosticArray(header=Header(stamp=stamp(t_ns)))
    for r in list(records) + [overall]:
        if only_not_ok and r.level == 0:
            continue
        msg.status.append(status(r, node_name, hardware_id))
    return msg


def extra_status(name: str, level: int, message: str, hardware_id: str, values: dict
                 ) -> DiagnosticStatus:
    return DiagnosticStatus(level=LEVEL_BYTES[Level(level)], name=name, message=message,
                            hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=_fmt(v)) for k, v in values.items()])


def _array(data: np.ndarray, labels) -> Float64MultiArray:
    data = np.ascontiguousarray(data, dtype=float)
    dims = []
    for i, lab in enumerate(labels):
        dims.append(MultiArrayDimension(label=lab, size=int(data.shape[i]),
                                        stride=int(np.prod(data.shape[i:]))))
    msg = Float64MultiArray()
    msg.layout.dim = dims
    msg.layout.data_offset = 0
    msg.data = data.ravel().tolist()
    return msg


def eigenvalue_array(basis) -> Float64MultiArray:
    """Basis eigenvalues as [mode][re_per_s, im_rad_s]; a drivetrain's as
    [stage][mode][re_per_s, im_rad_s], the stage dimension labelled with the stage names."""
    lam = basis.eigenvalues
    data = np.stack([lam.real, lam.imag], axis=-1)
    return _array(data, _stage_labels(basis) + ('mode', 're_per_s,im_rad_s'))


def nf_array(basis) -> Float64MultiArray:
    """NF_(j,k) as [mode][harmonic k = -n..n] (inf for the rigid pair's k != 0); a
    drivetrain's as [stage][mode][harmonic], k of each stage's own mesh frequency."""
    return _array(basis.nf, _stage_labels(basis)
                  + ('mode', f'harmonic_k{-basis.n:+d}..{basis.n:+d}'))


def cross_nf_array(basis) -> Float64MultiArray:
    """A drivetrain's two-frequency NF_(j,k1,k2) as [pair][mode][lattice point], the pair
    dimension labelled ``pair:a:b,...`` and the points ``k1k2:<k1>/<k2>,...`` (elastic modes
    only, in label order after the rigid pair)."""
    cross = basis.cross
    first = next(iter(cross.values()))
    pts = ','.join(f'{k1}/{k2}' for k1, k2 in first.points)
    return _array(np.stack([b.nf for b in cross.values()]),
                  ('pair:' + ','.join(cross), 'elastic_mode', f'k1k2:{pts}'))


def _stage_labels(basis) -> tuple:
    stages = getattr(basis, 'stages', None)
    return () if stages is None else ('stage:' + ','.join(stages),)


def mesh_frequency(omega_rad_s: float) -> Float64:
    return Float64(data=float(omega_rad_s))


class SequenceGaps:
    """Input messages that never reached a callback, from gaps in the writer's sequence numbers.

    A best-effort reader with KEEP_LAST history replaces its oldest unread samples when a burst
    outruns it, and the middleware's message-lost event does not count those. The writer's
    ``publication_sequence_number`` (rmw message info) shows them as gaps. rclpy's message
    info carries no publisher id, so gaps are judged only while the topic has one publisher
    (``single``, set from the graph); with several, losses before the reader are not observable.
    """

    def __init__(self):
        self.single = False
        self._last: int | None = None

    def set_single(self, single: bool) -> None:
        if single != self.single:
            self._last = None                   # the last number may be another writer's
        self.single = single

    def gap(self, info) -> int:
        """Messages missing before this one (0 when unknown). ``info``: rclpy's message-info
        dict."""
        seq = info.get('publication_sequence_number') if info else None
        if seq is None or seq <= 0 or seq >= 2 ** 63:      # unsupported by the rmw
            return 0
        last, self._last = self._last, seq
        if last is None or not self.single or seq <= last:   # a restarted writer starts anew
            return 0
        return seq - last - 1
