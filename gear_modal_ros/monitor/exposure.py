"""Exposure of one run to the zones: what a fleet asks of every bag (no files, no ROS).

:class:`ExposureCollector` watches the monitoring session's steps (every evaluation) and sums,
per elastic mode and zone, the time the smoothed mesh frequency Omega spent inside it, the
entries, the time the mode was warned (WARN or ERROR) with this zone as the deciding one, the
closest approach (minimum margin, negative: depth inside) and the minimum NF seen inside a
parametric zone; per mode the time at each level; and time-weighted histograms of Omega and of
the load (pinion torque). An interval between two evaluations is given to the earlier one's
state; intervals longer than ``max_gap_s`` (the input stopped) count nothing.

Zones are keyed by their mechanism (mode, kind, harmonic, cause), not their edges, so a run
whose zone map was rebuilt for a new load sums its time per zone across the maps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .levels import Level

__all__ = ['OMEGA_BIN_RAD_S', 'TORQUE_BINS', 'ZoneExposure', 'zone_key', 'ExposureCollector']

#: width of the Omega histogram's bins [rad/s] (from 0: bins line up across bags and turbines)
OMEGA_BIN_RAD_S = 20.0
#: bins of the load histogram: this many per model design torque, up to twice it
TORQUE_BINS = 20


@dataclass
class ZoneExposure:
    """One zone's exposure in one run (see the module docstring; times in s)."""

    mode: int
    zone: str
    kind: str
    harmonic: int
    cause: str
    omega_lo_rad_s: float
    omega_hi_rad_s: float
    monitored: bool
    time_inside_s: float = 0.0
    entries: int = 0
    time_warned_s: float = 0.0
    min_margin_rad_s: float = math.inf
    min_nf_inside: float = math.nan


@dataclass
class _Segment:
    """The evaluations made on one zone map: their Omega (for margins and NF at the end)."""

    zone_map: object
    omega: list = field(default_factory=list)


def zone_key(z) -> tuple:
    """A zone's identity across zone maps: its mechanism, not its edges."""
    return (z.mode, z.kind, z.harmonic, z.cause)


class ExposureCollector:
    """Sums a run's exposure from the session's steps.

    Parameters
    ----------
    predictor : ResonancePredictor
        The session's (its zone map and monitored range; followed across rebuilds).
    max_gap_s : float
        Longer intervals between evaluations count nothing [s].
    torque_ref_N_m : float or None
        The model's design torque: scales the load histogram's bins.
    """

    def __init__(self, predictor, max_gap_s: float, torque_ref_N_m: float | None = None):
        self.pred = predictor
        self.max_gap_s = float(max_gap_s)
        self.zones: dict[tuple, ZoneExposure] = {}
        self.level_s: dict[tuple[int, str], float] = {}
        self.omega_hist: dict[int, float] = {}          # bin index -> s
        self.torque_hist: dict[int, float] = {}
        self.torque_bin_N_m = (2.0 * torque_ref_N_m / TORQUE_BINS if torque_ref_N_m
                               else math.nan)
        self._segments: list[_Segment] = []
        self._prev = None                               # the last step (its states hold)
        self._inside: set[tuple] = set()
        self._torque: tuple[float, float] | None = None
        self.t_first_s = self.t_last_s = math.nan        # the first and last evaluation
        self._spans_s = 0.0             # the time lines before the last time reversal [s]

    # ---- input
    def on_step(self, step) -> None:
        """An evaluation of the session (a :class:`PipelineStep`)."""
        zm = step.states[0].zone_map if step.states else self.pred.zone_map
        if not self._segments or self._segments[-1].zone_map is not zm:
            self._new_segment(zm)
        prev, self._prev = self._prev, step
        if prev is None:
            self.t_first_s = step.t_s
        self.t_last_s = step.t_s
        if prev is not None:
            dt = step.t_s - prev.t_s
            if 0.0 < dt <= self.max_gap_s:
                self._add_interval(prev, dt)
            elif dt < 0.0:                  # the time went back: a new time line
                self._spans_s += prev.t_s - self.t_first_s
                self.t_first_s = step.t_s
        # inside: from the states themselves (a swapped map or a STALE step has no 'left'
        # events); an entry is a zone inside now and not at the step before, whatever the map
        inside = set()
        for st in step.states:
            for i in st.inside:
                z = st.zone_map.zones[i]
                self._zone(z)
                inside.add(zone_key(z))
        for key in inside - self._inside:
            self.zones[key].entries += 1
        self._inside = inside
        tr = next((st.trend for st in step.states if st.trend is not None), None)
        if tr is not None:
            self._segments[-1].omega.append(tr.omega_rad_s)

    @property
    def duration_s(self) -> float:
        """The time the evaluations span [s], each time line after a time reversal added
        (gaps included; 0 before two evaluations)."""
        if math.isnan(self.t_first_s):
            return 0.0
        return self._spans_s + self.t_last_s - self.t_first_s

    def on_torque(self, t_s: float, torque_N_m: float) -> None:
        """A load sample (pinion torque); held until the next one."""
        if self._torque is not None and math.isfinite(self.torque_bin_N_m):
            t0, q0 = self._torque
            if 0.0 < t_s - t0 <= self.max_gap_s:
                b = int(abs(q0) // self.torque_bin_N_m)
                self.torque_hist[b] = self.torque_hist.get(b, 0.0) + (t_s - t0)
        self._torque = (t_s, float(torque_N_m))

    def _new_segment(self, zm):
        self._segments.append(_Segment(zm))
        for z in zm.zones:
            self._zone(z)

    def _zone(self, z) -> ZoneExposure:
        key = zone_key(z)
        e = self.zones.get(key)
        if e is None:
            e = self.zones[key] = ZoneExposure(
                z.mode, f'm{z.mode} {z.kind} k{z.harmonic:+d}', z.kind, z.harmonic, z.cause,
                z.omega_lo_rad_s, z.omega_hi_rad_s, bool(self.pred.monitored_zone(z)))
        return e

    def _add_interval(self, prev, dt: float):
        """``dt`` seconds in the state of the step ``prev``."""
        for st in prev.states:
            key = (st.mode, Level(st.level).name)
            self.level_s[key] = self.level_s.get(key, 0.0) + dt
            if Level.WARN <= st.level < Level.STALE and st.best is not None:
                self.zones[zone_key(st.best[1])].time_warned_s += dt
        tr = prev.states[0].trend if prev.states else None      # one Omega for all modes
        if tr is not None:
            b = int(max(tr.omega_rad_s, 0.0) // OMEGA_BIN_RAD_S)
            self.omega_hist[b] = self.omega_hist.get(b, 0.0) + dt
        for key in self._inside:                # the previous step's, still
            self.zones[key].time_inside_s += dt

    # ---- output
    def finish(self) -> list[ZoneExposure]:
        """The zones' exposure, closest approach and NF included (computed here, vectorised
        over each zone map's evaluations)."""
        for seg in self._segments:
            om = np.asarray(seg.omega, float)
            if om.size == 0:
                continue
            for z in seg.zone_map.zones:
                e = self.zones[zone_key(z)]
                lo, hi = z.omega_lo_rad_s, z.omega_hi_rad_s
                inside = (om >= lo) & (om <= hi)
                margin = np.where(inside, -np.minimum(om - lo, hi - om),
                                  np.where(om < lo, lo - om, om - hi))
                e.min_margin_rad_s = min(e.min_margin_rad_s, float(margin.min()))
                if z.kind in ('parametric', 'modulation') and inside.any():
                    nf = seg.zone_map.zone_nf(z, om[inside])
                    e.min_nf_inside = float(np.nanmin([e.min_nf_inside, nf.min()]))
        return sorted(self.zones.values(), key=lambda e: (e.mode, e.omega_lo_rad_s, e.zone))

    def histograms(self) -> list[tuple[str, float, float, float]]:
        """(quantity, bin low, bin high, seconds) of Omega [rad/s] and the torque [N m]."""
        out = [('omega_rad_s', b * OMEGA_BIN_RAD_S, (b + 1) * OMEGA_BIN_RAD_S, s)
               for b, s in sorted(self.omega_hist.items())]
        w = self.torque_bin_N_m
        out += [('torque_N_m', b * w, (b + 1) * w, s) for b, s in sorted(self.torque_hist.items())]
        return out
