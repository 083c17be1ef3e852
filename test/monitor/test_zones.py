"""Zone map: the paper case's combination zone and forced coincidences, a damped Mathieu tongue."""
import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import mathieu_a, mathieu_b

from gear_modal_ros.core.system import PeriodicSystem
from gear_modal_ros.io.zone_cache import zone_map_for
from gear_modal_ros.errors import SettingsError
from gear_modal_ros.monitor.settings import ZoneSettings
from gear_modal_ros.monitor.zones import build_zone_map


@pytest.fixture(scope='module')
def paper_zones(paper_model, tmp_path_factory):
    s = ZoneSettings(harmonics=5, zone_step_rad_s=2.0)
    zm, cached = zone_map_for(paper_model, s, tmp_path_factory.mktemp('cache'))
    assert not cached
    return zm


def test_mode3_combination_zone(paper_zones, paper_reduction):
    from gear_modal_ros.core.basis import ModeReferences
    w = np.abs(ModeReferences.of(paper_reduction).eigenvalues.imag)
    expected = (w[2] - w[0]) / 2                      # (w5 - w3) / 2
    z = [z for z in paper_zones.zones if z.kind == 'parametric' and z.mode == 3
         and z.harmonic == 2]
    assert len(z) == 1
    z = z[0]
    assert abs(z.omega_worst_rad_s - expected) < 25
    assert z.omega_lo_rad_s < z.omega_worst_rad_s < z.omega_hi_rad_s
    assert z.nf_min < 1.0
    assert z.cause == 'w3 + 2 Omega = w5 (combination, difference type)' and z.partner == 5
    # the edges are where NF crosses nf_warn
    assert paper_zones.nf_at(3, 2, z.omega_worst_rad_s) < 1.0


def test_forced_coincidences(paper_zones, paper_reduction):
    from gear_modal_ros.core.basis import ModeReferences
    w3 = abs(ModeReferences.of(paper_reduction).eigenvalues[0].imag)
    for k in (3, 2):
        z = [z for z in paper_zones.zones if z.kind == 'forced' and z.mode == 3
             and z.harmonic == k]
        assert len(z) == 1
        assert abs(z[0].omega_worst_rad_s - w3 / k) / (w3 / k) < 0.005
        assert z[0].cause == f'{k} x mesh = 399 Hz mode (forced)'
        assert z[0].omega_lo_rad_s < w3 / k < z[0].omega_hi_rad_s
    # 1 x mesh = 399 Hz needs Omega = 2507 rad/s: outside the 100..1500 range, absent
    assert not [z for z in paper_zones.zones if z.kind == 'forced' and z.harmonic == 1]


def test_no_instability_in_paper_case(paper_zones):
    assert not [z for z in paper_zones.zones if z.kind == 'instability']
    assert paper_zones.eigenvalues[:, 2:].real.max() < 0


def mathieu_oscillator(wn, eps, zeta):
    """m x'' + c x' + k0 (1 + eps cos theta) x = 0 with theta = Omega t (1 DOF, m = 1)."""
    k0 = wn ** 2

    def harmonics(kmax):
        h = np.zeros((2 * kmax + 1, 1, 1), dtype=complex)
        h[kmax] = k0
        if kmax >= 1:
            h[kmax - 1] = h[kmax + 1] = k0 * eps / 2
        return h
    return PeriodicSystem([[1.0]], [[2 * zeta * wn]], harmonics,
                          lambda th: (k0 * (1 + eps * np.cos(np.atleast_1d(th))))[:, None, None])


def test_damped_mathieu_instability_zone_matches_scipy():
    """tau = Omega t / 2 maps it onto x'' + (a - 2q cos 2 tau) x = 0 with a = 4 wn^2/Omega^2,
    q = 2 wn^2 eps / Omega^2: the first tongue lies between a = a_1(q) and a = b_1(q)."""
    wn, eps, zeta = 100.0, 0.2, 1e-4
    red = mathieu_oscillator(wn, eps, zeta).elastic()
    zm = build_zone_map(red, ZoneSettings(harmonics=8, zone_min_rad_s=150, zone_max_rad_s=250,
                                          zone_step_rad_s=0.5, zone_k_max=2), 'mathieu')
    inst = [z for z in zm.zones if z.kind == 'instability']
    assert len(inst) == 1
    a = lambda W: 4 * wn ** 2 / W ** 2           # noqa: E731
    q = lambda W: 2 * wn ** 2 * eps / W ** 2     # noqa: E731
    lo = brentq(lambda W: a(W) - mathieu_a(1, q(W)), 150, 200)
    hi = brentq(lambda W: a(W) - mathieu_b(1, q(W)), 200, 250)
    z = inst[0]
    assert abs(z.omega_lo_rad_s - lo) / lo < 0.01
    assert abs(z.omega_hi_rad_s - hi) / hi < 0.01
    assert z.growth_rate_per_s > 0
    assert z.cause == '2 w1 = Omega (principal parametric, unstable)'
    # a stable point outside has no growth
    assert zm.eigenvalues[0].real.max() < 0


def test_bad_settings():
    with pytest.raises(SettingsError, match='zone_k_max'):
        ZoneSettings(harmonics=2, zone_k_max=3)
    with pytest.raises(SettingsError, match='zone_step_rad_s'):
        ZoneSettings(zone_step_rad_s=0)


def test_time_to_entry_on_paper_map(paper_zones):
    """A ramp at 1 rad/s^2 toward the mode-3 combination zone: time to entry within 5 %."""
    from gear_modal_ros.monitor.prediction import Level, PredictionSettings, ResonancePredictor
    z = [z for z in paper_zones.zones if z.kind == 'parametric' and z.mode == 3
         and z.harmonic == 2][0]
    pred = ResonancePredictor(paper_zones, PredictionSettings(monitored_min_rad_s=400.0))
    t = np.arange(0.0, 40.0, 0.05)
    w = 530.0 + 1.0 * t
    for ti, wi in zip(t, w):
        pred.add_speed(ti, wi)
        recs, _ = pred.evaluate(ti)
        r3 = [r for r in recs if r.mode == 3][0]
        if ti >= 5.0:
            exact = z.omega_lo_rad_s - wi
            assert r3.zone_kind == 'parametric' and r3.harmonic == 2
            assert r3.time_to_entry_s == pytest.approx(exact, rel=0.05)
            if abs(exact - 30.0) > 2.0:                 # WARN within the 30 s horizon
                assert r3.level == (Level.WARN if exact < 30.0 else Level.OK)


def test_map_lookups_are_numpys_interpolation(paper_zones):
    """The compiled one-point lookups of a map (eigenvalue, error, NF: every record asks them)
    give numpy's np.interp numbers exactly, on grid points, between them and beyond the grid."""
    zm = paper_zones
    om = zm.omega_rad_s
    rng = np.random.default_rng(5)
    points = np.concatenate([om[::37], rng.uniform(om[0] - 50.0, om[-1] + 50.0, 300)])
    n = (zm.nf.shape[2] - 1) // 2
    for mode in zm.modes:
        lam = zm.eigenvalues[:, mode - 1]
        for x in points:
            assert zm.eigenvalue_at(mode, x) == complex(np.interp(x, om, lam.real),
                                                        np.interp(x, om, lam.imag))
            if zm.errors is not None:
                assert zm.error_at(mode, x) == float(np.interp(x, om, zm.errors[:, mode - 1]))
            for k in (-1, 2):
                y = zm._log_nf[:, mode - 1, n + k]
                assert zm.nf_at(mode, k, x) == float(np.exp(np.interp(x, om, y)))
    np.testing.assert_array_equal(zm.nf_at(zm.modes[0], 1, points[:5]),
                                  np.exp(np.interp(points[:5], om,
                                                   zm._log_nf[:, zm.modes[0] - 1, n + 1])))
