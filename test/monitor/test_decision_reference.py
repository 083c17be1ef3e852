"""The compiled state machine (monitor.decision) against a plain-Python reference of its
rules, written out here as they were before the kernel (prediction.py of 2026-12-18):
levels, raw levels, the deciding zone, the zones inside and the alarm bands, evaluation by
evaluation, through every zone of the paper case's map with glitches, a STALE gap and a
change of thresholds midway."""
import math

import numpy as np
import pytest

from gear_modal_ros.monitor.levels import Level
from gear_modal_ros.monitor.prediction import ResonancePredictor
from gear_modal_ros.monitor.settings import PredictionSettings
from synthetic import synthetic_map


class Reference:
    """The old per-zone loop (ResonancePredictor._decide_mode and its helpers)."""

    def __init__(self, pred: ResonancePredictor):
        self.pred = pred
        self.near, self.level, self.since = set(), {}, {}

    def reset_bands(self):
        self.near.clear()

    def zone_level(self, z, inside, near, tte, nf_now, was_error):
        s = self.pred.settings
        if near and not inside:
            return Level.WARN
        if inside:
            if z.kind == 'instability' or z.kind == 'principal' and z.margin <= 0:
                return Level.ERROR
            limit = s.nf_error * (s.nf_hysteresis if was_error else 1.0)
            if z.kind == 'parametric' and nf_now < limit:
                return Level.ERROR
            return Level.WARN
        return Level.WARN if tte <= s.horizon_s else Level.OK

    def filtered(self, mode, raw, t):
        cur = self.level.get(mode)
        if cur is None or cur == Level.STALE or raw >= cur:
            self.level[mode], self.since[mode] = raw, None
            return raw
        if self.since.get(mode) is None:
            self.since[mode] = t
        if t - self.since[mode] >= self.pred.settings.clear_s:
            self.level[mode], self.since[mode] = raw, None
            return raw
        return cur

    def decide(self, tr, t):
        p, s, zm = self.pred, self.pred.settings, self.pred.zone_map
        out = []
        for mode in zm.modes:
            if tr is None:
                self.level[mode], self.since[mode] = Level.STALE, None
                out.append((mode, Level.STALE, Level.STALE, None, ()))
                continue
            om, rate, steady = tr.omega_rad_s, tr.rate_rad_s2, tr.steady
            in_range = p._monitored(om, om)
            deadband = max(s.alarm_deadband_rad_s, s.alarm_deadband_frac * om)
            was_error = self.level.get(mode) == Level.ERROR
            best, inside_now = None, set()
            for zi, z in enumerate(zm.zones):
                if z.mode != mode or (z.kind == 'principal' and z.margin >= s.margin_warn):
                    continue
                lo, hi = z.omega_lo_rad_s, z.omega_hi_rad_s
                if lo <= om <= hi:
                    margin, tte, inside = -min(om - lo, hi - om), 0.0, True
                elif om < lo:
                    margin, inside = lo - om, False
                    tte = margin / rate if (rate > 0 and not steady) else math.inf
                else:
                    margin, inside = om - hi, False
                    tte = margin / -rate if (rate < 0 and not steady) else math.inf
                if inside:
                    inside_now.add(zi)
                near = margin <= (2.0 if zi in self.near else 1.0) * deadband
                (self.near.add if near else self.near.discard)(zi)
                nf_now = zm.zone_nf(z, om) if inside and z.kind == 'parametric' else math.nan
                lev = self.zone_level(z, inside, near, tte, nf_now, was_error)
                if not (in_range and p.monitored_zone(z)) and lev > Level.OK:
                    lev = Level.OK
                key = (int(lev), -tte, -margin)
                if best is None or key > best[0]:
                    best = (key, zi, lev)
            raw = Level.OK if best is None else best[2]
            if tr.samples < p.trend.min_samples:
                raw = min(raw, Level.WARN)
            out.append((mode, self.filtered(mode, raw, t), raw,
                        None if best is None else best[1], tuple(sorted(inside_now))))
        return out


def _index(zm, zone) -> int:
    return next(i for i, z in enumerate(zm.zones) if z is zone)


def _paper_map():
    from gear_modal_ros.io.params import load_params_file
    from gear_modal_ros.io.builds import build_monitor
    from conftest import ROOT
    b = build_monitor(load_params_file(ROOT / 'config' / 'monitor.yaml'))
    return b.zone_map


@pytest.mark.parametrize('which', ['synthetic', 'paper'])
def test_kernel_decisions_equal_the_reference_rules(which):
    zm = synthetic_map() if which == 'synthetic' else _paper_map()
    lo, hi = zm.omega_range
    settings = [PredictionSettings(horizon_s=20.0, clear_s=1.0, stale_s=1.0),
                PredictionSettings(horizon_s=5.0, clear_s=0.3, stale_s=1.0, nf_error=0.5,
                                   monitored_min_rad_s=lo + 0.3 * (hi - lo))]
    pred = ResonancePredictor(zm, settings[0])
    ref = Reference(pred)
    rng = np.random.default_rng(5)
    t = np.arange(0.0, 400.0, 0.05)
    w = lo + (hi - lo) * (0.5 - 0.5 * np.cos(2 * np.pi * t / 400.0)) + rng.normal(0, 0.2, t.size)
    w[::337] += 400.0                                  # glitches
    gap = (t > 150.0) & (t < 152.0)                    # STALE
    compared, levels = 0, set()
    for k, (ti, wi) in enumerate(zip(t, w)):
        if k == t.size // 2:                           # new thresholds: bands reset
            pred.use(zm, settings[1], pred.mesh_per_shaft)
            ref.reset_bands()
        if not gap[k]:
            pred.add_speed(ti, wi)
        states = pred.decide(ti)
        expect = ref.decide(pred.last_trend, ti)
        got = [(st.mode, st.level, st.raw,
                None if st.best is None else _index(zm, st.best[1]), st.inside)
               for st in states]
        assert got == expect, (k, ti)
        compared += 1
        levels.update(int(st.level) for st in states)
    assert compared == t.size and {0, 1, 3} <= levels
