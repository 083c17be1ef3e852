"""Speed trend, time to entry and the graded states with hysteresis."""
import math

import numpy as np
import pytest

from gear_modal_ros.errors import SettingsError
from gear_modal_ros.monitor.levels import Level
from gear_modal_ros.monitor.prediction import ResonancePredictor
from gear_modal_ros.monitor.settings import (MonitorSettings, PredictionSettings, ZoneSettings)
from gear_modal_ros.monitor.trend import SpeedTrend, theil_sen
from synthetic import synthetic_map


def test_trend_exact_on_irregular_ramp_with_outlier():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.02, 0.2, 60))
    w = 500.0 + 3.0 * t
    w[30] = 5000.0                                    # one glitch
    tr = SpeedTrend(window_s=20.0)
    for ti, wi in zip(t, w):
        tr.add(ti, wi)
    est = tr.estimate()
    assert est.rate_rad_s2 == pytest.approx(3.0, rel=1e-9)
    assert est.omega_rad_s == pytest.approx(500 + 3 * t[-1], rel=1e-9)
    assert math.isfinite(est.rate_sigma_rad_s2)


def test_trend_out_of_order_and_duplicates():
    tr = SpeedTrend(window_s=10.0)
    ts = [0, 1, 2, 3, 4, 5]
    for t in [3, 0, 5, 1, 4, 2]:
        tr.add(t, 100 + 2 * t)
    tr.add(5, 100 + 2 * 5)                            # duplicate time
    est = tr.estimate()
    assert est.samples == len(ts)
    assert est.rate_rad_s2 == pytest.approx(2.0)
    assert not tr.add(float('nan'), 1.0) and not tr.add(1.0, float('inf'))


@pytest.mark.parametrize('m', [3, 4, 7, 60, 200])
def test_theil_sen_is_scipys_estimate_and_interval(m):
    # the sample path's own Theil-Sen: scipy's slope and Sen (1968) interval exactly, ties
    # in the values (a quantised speed sensor) included
    from scipy.stats import theilslopes
    rng = np.random.default_rng(m)
    for decimals in (0, 1, 6):
        x = np.sort(rng.choice(100000, m, replace=False)) * 1e-3
        y = np.round(500.0 + 2.0 * x + rng.normal(0.0, 3.0, m), decimals)
        slope, _, lo, hi = theilslopes(y, x, alpha=0.95)
        assert theil_sen(x, y) == (slope, lo, hi)
    with pytest.raises(ValueError, match='strictly increasing'):
        theil_sen(np.array([0.0, 1.0, 1.0]), np.array([1.0, 2.0, 3.0]))


def run(pred, t, w):
    levels = []
    for ti, wi in zip(t, w):
        pred.add_speed(ti, wi)
        recs, overall = pred.evaluate(ti)
        levels.append(recs[0].level)
    return np.array(levels), recs[0]


def transitions(levels):
    return [(int(a), int(b)) for a, b in zip(levels[:-1], levels[1:]) if a != b]


def test_time_to_entry_on_ramp_and_away():
    zm = synthetic_map()
    pred = ResonancePredictor(zm, PredictionSettings(horizon_s=30.0, window_s=5.0))
    t = np.arange(0, 10, 0.1)
    w = 300.0 + 2.0 * t                               # toward the 500 rad/s edge at 2 rad/s^2
    for ti, wi in zip(t, w):
        pred.add_speed(ti, wi)
        recs, _ = pred.evaluate(ti)
        if ti >= 5.0:                                 # window full
            exact = (zm.zones[0].omega_lo_rad_s - wi) / 2.0
            assert recs[0].time_to_entry_s == pytest.approx(exact, rel=0.05)
    r = recs[0]
    assert r.zone_kind == 'parametric' and r.rate_rad_s2 == pytest.approx(2.0, rel=1e-6)
    assert r.margin_rad_s == pytest.approx(zm.zones[0].omega_lo_rad_s - w[-1], rel=1e-6)
    assert r.zone_lo_rpm == pytest.approx(zm.zones[0].omega_lo_rad_s * 60 / (2 * np.pi))
    away = ResonancePredictor(zm)
    for ti in t:
        away.add_speed(ti, 450.0 - 2.0 * ti)
    recs, _ = away.evaluate(t[-1])
    assert recs[0].time_to_entry_s == math.inf and recs[0].level == Level.OK


def test_every_transition_and_stale():
    zm = synthetic_map()
    s = PredictionSettings(horizon_s=30.0, clear_s=2.0, stale_s=2.0)
    pred = ResonancePredictor(zm, s)
    # up from 400 at 2 rad/s^2 into the dip, dwell at its bottom, back down to 400
    t1 = np.arange(0, 55, 0.1)
    w1 = 400 + 2.0 * t1
    w1 = np.minimum(w1, 510.0)
    t2 = np.arange(55, 140, 0.1)
    w2 = np.maximum(510.0 - 2.0 * (t2 - 55), 400.0)
    levels, _ = run(pred, np.concatenate([t1, t2]), np.concatenate([w1, w2]))
    tr = transitions(levels)
    assert tr == [(0, 1), (1, 2), (2, 1), (1, 0)], tr
    # WARN by prediction comes before entry (the edge is 500.4 rad/s)
    t_warn = np.concatenate([t1, t2])[np.argmax(levels == 1)]
    assert 400 + 2 * t_warn < zm.zones[0].omega_lo_rad_s
    # input stops: STALE after stale_s
    recs, overall = pred.evaluate(140.0 + 2.5)
    assert recs[0].level == Level.STALE and overall.level == Level.STALE
    assert 'no valid speed' in recs[0].message
    # recovery
    pred.add_speed(143.0, 420.0)
    recs, _ = pred.evaluate(143.0)
    assert recs[0].level != Level.STALE


def test_noise_at_edge_flips_at_most_once():
    zm = synthetic_map()
    pred = ResonancePredictor(zm, PredictionSettings())
    rng = np.random.default_rng(3)
    t = np.arange(0, 300, 0.1)
    edge = zm.zones[0].omega_lo_rad_s
    w = edge * (1 + 0.01 * rng.standard_normal(t.size))
    levels, _ = run(pred, t, w)
    assert len(transitions(levels)) <= 1
    assert set(levels.tolist()) <= {0, 1}


def test_outside_monitored_range_is_informational():
    zm = synthetic_map()
    s = PredictionSettings(monitored_min_rad_s=600.0, monitored_max_rad_s=1000.0)
    pred = ResonancePredictor(zm, s)
    t = np.arange(0, 10, 0.1)
    levels, rec = run(pred, t, np.full(t.size, 510.0))
    assert levels.max() == Level.OK
    assert rec.informational and any('outside monitored range' in i for i in rec.info)


def test_warning_record_fields():
    zm = synthetic_map()
    pred = ResonancePredictor(zm, PredictionSettings(), mesh_per_shaft=95.0)
    t = np.arange(0, 6, 0.1)
    _, rec = run(pred, t, np.full(t.size, 512.0))
    assert rec.level == Level.ERROR and rec.zone_kind == 'parametric'
    assert rec.nf_now < 0.3 and rec.nf_min_in_zone == pytest.approx(0.1)
    assert rec.margin_rad_s < 0 and rec.time_to_entry_s == 0
    assert rec.shaft_rpm == pytest.approx(512.0 / 95 * 60 / (2 * np.pi))
    assert rec.model_hash == 'synthetic' and rec.cause.startswith('w1 + Omega')
    assert rec.mode_frequency_hz == pytest.approx(2500 / (2 * np.pi))
    d = rec.as_dict()
    for key in ('label', 'damping_ratio', 'harmonic', 'zone_lo_rad_s', 'zone_hi_rpm',
                'margin_pct', 'rate_rad_s2', 'growth_rate_per_s'):
        assert key in d


def test_bad_prediction_settings():
    with pytest.raises(SettingsError, match='nf_error'):
        MonitorSettings(zones=ZoneSettings(nf_warn=0.5),
                        prediction=PredictionSettings(nf_error=0.6))
    with pytest.raises(SettingsError, match='horizon_s'):
        PredictionSettings(horizon_s=-1)


def test_trend_estimator_switch_rebuilds_its_slopes():
    """disjoint -> all -> disjoint on a steady window (quantised speeds): every estimate equals
    one made from scratch on the same window."""
    import copy
    rng = np.random.default_rng(7)
    tr = SpeedTrend(5.0, pairs='disjoint')
    for k in range(600):
        tr.add(0.05 * k, round(500.0 + 0.5 * k * 0.05 + rng.normal(0.0, 0.4)))
        if k in (200, 400):
            tr.pairs = 'all' if tr.pairs == 'disjoint' else 'disjoint'
        fresh = copy.deepcopy(tr)
        fresh._lag, fresh._band = 0, None
        assert tr.estimate() == fresh.estimate(), k
    with pytest.raises(SettingsError, match='trend pairs'):
        tr.pairs = 'some'


def _view(st):
    best = None if st.best is None else (st.best[1].cause, st.best[2], st.best[3], st.best[5],
                                         st.best[6])
    return (st.mode, int(st.level), int(st.raw), best, st.event, st.event_zone, st.inside,
            [(w, z.cause) for w, z in st.zone_events], st.info, st.stale_text)


def test_lazy_decisions_equal_eager_states_built_any_time_later():
    """decide_lazy's states, built after later evaluations have moved the state machine on,
    equal decide's at that time (through both zones, a glitch and a STALE gap), and
    zones_changed says exactly when there are zone events."""
    zm = synthetic_map()
    s = PredictionSettings(horizon_s=20.0, clear_s=1.0, stale_s=1.0, monitored_max_rad_s=805.0)
    eager, lazy = ResonancePredictor(zm, s), ResonancePredictor(zm, s)
    t = np.arange(0.0, 300.0, 0.1)
    w = 400.0 + 450.0 * np.sin(np.pi * t / 300.0)
    w[500] = 900.0                                    # a glitch
    keep = (t < 120.0) | (t > 123.0)                  # a gap: STALE
    views, decisions = [], []
    for ti, wi, k in zip(t, w, keep):
        for p in (eager, lazy):
            if k:
                p.add_speed(ti, wi)
        views.append([_view(st) for st in eager.decide(ti)])
        decisions.append(lazy.decide_lazy(ti))
    events = 0
    for v, d in zip(views, decisions):
        assert [_view(st) for st in d.states] == v
        assert d.levels.tolist() == [row[1] for row in v]
        assert d.zones_changed == any(row[7] for row in v)
        events += d.zones_changed
    assert events >= 4                                # into and out of both zones
    assert any(row[1] == Level.STALE for v in views for row in v)


def _profile(kind: str, k: int, rng) -> float:
    if kind == 'steps':                     # constant, then a ramp, then constant: the
        return 500.0 + 2.0 * min(max(k - 250, 0), 200)   # statistics jump far
    w = 500.0 + 20.0 * math.sin(k * 0.003) + rng.normal(0.0, 0.5) + (300 if k % 97 == 0
                                                                      else 0)
    return w if kind == 'noisy' else round(w)       # 'quantised': runs of equal slopes


@pytest.mark.parametrize('kind', ['noisy', 'quantised', 'steps'])
def test_sliding_theil_sen_equals_a_fresh_fit_sample_by_sample(kind):
    """The slope band kept up to date (compiled sync, merge and shift) gives, sample by sample
    in a 100 Hz run with glitches and an out-of-order sample, with a quantised sensor's runs of
    equal slopes, and with all slopes equal then jumping, exactly the Theil-Sen fit of the
    window from scratch; the band was moved after the statistics many times on the way."""
    rng = np.random.default_rng(11)
    tr = SpeedTrend(5.0, pairs='all')
    for k in range(700):
        tr.add(0.01 * k, _profile(kind, k, rng))
        if k % 101 == 50:                           # one out of order: slopes renumbered
            tr.add(0.01 * k - 0.005, _profile(kind, k, rng))
        if k < 10 or k % 3:
            continue
        t, y = tr._tb[tr._s:tr._e], tr._wb[tr._s:tr._e]
        slope, lo, hi = theil_sen(t, y)
        est = tr.estimate()
        assert est.rate_rad_s2 == slope, k
        assert est.omega_rad_s == float(np.median(y - slope * (t - t[-1]))), k
        assert est.rate_sigma_rad_s2 == max((hi - lo) / (2 * 1.96), 0.0), k
    assert tr.band_shifts >= 8 and tr.band_builds <= 10


def test_slope_merge_refuses_a_missing_value_instead_of_failing():
    """_merge of the sorted slopes returns the merged array, or an empty one (rebuild) when a
    value to remove is not there, duplicates included."""
    from gear_modal_ros.monitor.trend import _merge
    S = np.array([1.0, 2.0, 2.0, 3.0])
    out, ok = _merge(S, np.array([2.0]), np.array([0.5, 2.0, 9.0]))
    np.testing.assert_array_equal(out, [0.5, 1.0, 2.0, 2.0, 3.0, 9.0])
    assert ok
    out, ok = _merge(S, np.array([2.0, 2.0]), np.empty(0))
    np.testing.assert_array_equal(out, [1.0, 3.0])
    assert ok
    for rem in ([3.0, 4.0], [1.0, 2.0, 3.0, 4.0], [2.0, 2.0, 2.0], [1.5], [1.0, 2.0, 2.0, 3.0,
                                                                          5.0]):
        out, ok = _merge(S, np.array(rem), np.empty(0))
        assert not ok and out.size == 0


@pytest.mark.parametrize('kind', ['noisy', 'quantised', 'glitchy'])
def test_slope_band_shift_holds_exactly_the_slopes_of_its_range(kind):
    """_band_shift, moved down, up or trimmed from bands built anywhere (a guessed range that
    falls short on a glitch's far slopes, runs of equal slopes), returns a band that holds
    every slope of the window in [a, b), sorted, the count below a, and the ranks asked."""
    from gear_modal_ros.monitor.trend import _band_build, _band_shift
    rng = np.random.default_rng(3)
    m = 120
    t = np.cumsum(rng.uniform(0.005, 0.015, m))
    w = 500.0 + 3.0 * t + rng.normal(0.0, 0.3, m)
    if kind == 'quantised':
        w = np.round(w)
    if kind == 'glitchy':
        w[rng.choice(m, 12, replace=False)] += rng.choice([-400.0, 400.0], 12)
    i, j = np.triu_indices(m, 1)
    S = np.sort((w[j] - w[i]) / (t[j] - t[i]))
    nt, shifted = S.size, 0
    for _ in range(60):
        r0 = int(rng.integers(0, nt - 400))
        B, below, a, b = _band_build(t, w, 0, m, r0, r0 + 300)
        r_lo = int(np.clip(r0 + rng.integers(-450, 450), 0, nt - 301))
        B2, below2, a2, b2, ok = _band_shift(B, below, a, b, t, w, 0, m, r_lo, r_lo + 300)
        if not ok:                                       # only for a jump past the band
            assert r_lo >= below + B.size or r_lo + 300 < below
            continue
        shifted += 1
        inside = S[(S >= a2) & (S < b2)]
        np.testing.assert_array_equal(B2, inside)
        assert below2 == np.count_nonzero(S < a2)
        assert below2 <= r_lo and r_lo + 300 < below2 + B2.size
    assert shifted >= 30


def test_theil_sen_band_keeps_infinite_slopes_and_settles_on_ties():
    """Slopes of +-inf (values near the float limit) stay in the band open at the top: every
    estimate equals a fresh fit; on a constant quantised speed the band, held wide by its ties,
    is not moved again at every estimate."""
    tr = SpeedTrend(10.0, 5, 3, 'all')
    for k, y in enumerate([0.0, 1.0, 2.0, 1.7e308, -1.7e308, 3.0, 4.0, 5.0, 6.0, 7.0]):
        tr.add(0.01 * k, y)
        est = tr.estimate()
        if len(tr) >= 3:
            t, w = tr._tb[tr._s:tr._e], tr._wb[tr._s:tr._e]
            with np.errstate(over='ignore'):            # the reference's inf slopes
                slope, lo, hi = theil_sen(t, w)
            np.testing.assert_equal((est.rate_rad_s2, est.rate_sigma_rad_s2),
                                    (slope, max((hi - lo) / (2 * 1.96), 0.0)))
    flat = SpeedTrend(5.0)
    for k in range(600):
        flat.add(0.01 * k, 500.0 + (k % 50 == 0))
        if k > 250:
            assert flat.estimate().rate_rad_s2 == 0.0
    assert flat.band_shifts < 20


def _compiled_kernels():
    from numba.core.registry import CPUDispatcher
    import gear_modal_ros.monitor.decision as dec
    import gear_modal_ros.monitor.trend as trd
    import gear_modal_ros.monitor.zone_data as zd
    return {f'{mod.__name__}.{name}': tuple(obj.signatures) for mod in (dec, trd, zd)
            for name, obj in vars(mod).items() if isinstance(obj, CPUDispatcher)}


@pytest.mark.parametrize('pairs', ['all', 'disjoint'])
def test_the_sample_path_compiles_nothing_after_the_predictor_is_made(pairs):
    """Every kernel the sample path calls is compiled (or loaded) when the predictor is made:
    a run through both zones, with glitches, ramps that move the slope band and a STALE gap,
    adds no compiled signature (a compile mid-run stalls the samples for seconds)."""
    zm = synthetic_map()
    p = ResonancePredictor(zm, PredictionSettings(horizon_s=20.0, trend_pairs=pairs))
    before = _compiled_kernels()
    rng = np.random.default_rng(2)
    t = np.arange(0.0, 60.0, 0.01)
    w = 400.0 + 450.0 * np.sin(np.pi * t / 60.0) ** 2 + rng.normal(0.0, 0.3, t.size)
    w[::997] += 300.0
    for ti, wi in zip(t, w):
        if not 30.0 < ti < 33.0:
            p.add_speed(ti, wi)
        for st in p.decide_lazy(ti).states if int(ti * 100) % 50 == 0 else ():
            p.record(st)
    assert p.trend.pairs != 'all' or p.trend.band_shifts > 5
    assert _compiled_kernels() == before
