"""Zone-map physics against independent references: Mathieu tongues (scipy's characteristic
values), damped transition curves (an independent monodromy of the 1-DOF equation), the paper
case's 2 w3 = 5 Omega region (exact-monodromy bisection), and no instability where it is stable.

The 1-DOF oscillators are model files (config/mathieu.yaml, config/meissner.yaml): the checks
run through the same path as the product.
"""
import copy

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar
from scipy.special import mathieu_a, mathieu_b

from conftest import ROOT
from gear_modal_ros.core.floquet import multipliers
from gear_modal_ros.model.loader import load_model, model_from_dict
from gear_modal_ros.monitor.settings import ZoneSettings
from gear_modal_ros.monitor.zones import build_zone_map

K0, K1, M = 1.0e4, 4000.0, 1.0          # config/mathieu.yaml: k = k0 + k1 cos(Omega t)


def _a(omega):
    """Mathieu parameter a = 4 k0 / (m Omega^2) of config/mathieu.yaml (tau = Omega t / 2)."""
    return 4 * K0 / (M * omega ** 2)


def _mathieu_edges(r):
    """Omega of the edges of tongue r (a = a_r(q), b_r(q), q = a k1 / (2 k0)), from scipy."""
    w0 = 2 * np.sqrt(K0 / M) / r
    out = [brentq(lambda w: _a(w) - f(r, _a(w) * K1 / (2 * K0)), 0.6 * w0, 1.5 * w0)
           for f in (mathieu_a, mathieu_b)]
    return sorted(out)


def _model(name, **damping):
    data = yaml.safe_load((ROOT / 'config' / name).read_text())
    if damping:
        data['damping'] = dict(kind='rayleigh', beta_s=0.0, alpha_per_s=0.0) | damping
    return model_from_dict(data, name, ROOT / 'config')


def _zones(zm, kind):
    return [z for z in zm.zones if z.kind == kind]


@pytest.fixture(scope='module')
def undamped_mathieu():
    red = load_model(ROOT / 'config' / 'mathieu.yaml').system().elastic()
    return build_zone_map(red, ZoneSettings(harmonics=10, zone_min_rad_s=60.0,
                                            zone_max_rad_s=260.0, zone_step_rad_s=1.0,
                                            zone_k_max=1, zone_k_forced=0), 'mathieu')


def test_undamped_mathieu_one_zone_per_tongue_at_scipy_edges(undamped_mathieu):
    inst = _zones(undamped_mathieu, 'instability')
    # tongues r = 1, 2, 3 at Omega ~ 200, 100, 67 rad/s; r = 4 (50 rad/s) is out of range
    assert sorted(z.harmonic for z in inst) == [1, 2, 3]
    for z in inst:
        lo, hi = _mathieu_edges(z.harmonic)
        assert abs(_a(z.omega_lo_rad_s) - _a(lo)) < 1e-4
        assert abs(_a(z.omega_hi_rad_s) - _a(hi)) < 1e-4
        kk = '' if z.harmonic == 1 else f'{z.harmonic} '
        assert z.cause == f'2 w1 = {kk}Omega (principal parametric, unstable)'
        assert z.growth_rate_per_s > 0.1 and z.converged
    assert not _zones(undamped_mathieu, 'principal')       # undamped: nothing to consume


def _exact_growth_1dof(omega, c):
    """max ln|mu| / T of m x'' + c x' + (k0 + k1 cos Omega t) x = 0, integrated here."""
    def rhs(t, y):
        x = y.reshape(2, 2)
        a = np.array([[0.0, 1.0], [-(K0 + K1 * np.cos(omega * t)) / M, -c / M]])
        return (a @ x).ravel()
    T = 2 * np.pi / omega
    sol = solve_ivp(rhs, (0.0, T), np.eye(2).ravel(), method='DOP853', rtol=1e-12,
                    atol=1e-14)
    mu = np.linalg.eigvals(sol.y[:, -1].reshape(2, 2))
    return np.log(np.abs(mu).max()) / T


def test_damped_mathieu_edges_on_the_exact_transition_curve():
    alpha = 4.0                                      # c = alpha m: zeta = 0.02
    red = _model('mathieu.yaml', alpha_per_s=alpha).system().elastic()
    zm = build_zone_map(red, ZoneSettings(harmonics=10, zone_min_rad_s=150.0,
                                          zone_max_rad_s=250.0, zone_step_rad_s=1.0,
                                          zone_k_max=1, zone_k_forced=0), 'damped')
    inst = _zones(zm, 'instability')
    assert len(inst) == 1
    z = inst[0]
    for e in (z.omega_lo_rad_s, z.omega_hi_rad_s):
        exact = brentq(lambda w: _exact_growth_1dof(w, alpha * M), e - 0.5, e + 0.5,
                       xtol=1e-10)
        assert abs(_a(e) - _a(exact)) < 1e-4
    # damping narrows the tongue inside the undamped one
    lo, hi = _mathieu_edges(1)
    assert lo < z.omega_lo_rad_s < z.omega_hi_rad_s < hi
    # around it the pair is locked but stable: a principal region with a margin <= 0 inside
    prin = _zones(zm, 'principal')
    assert len(prin) == 1 and prin[0].omega_lo_rad_s < z.omega_lo_rad_s
    assert prin[0].margin < 0


@pytest.mark.parametrize('n', [5, 10, 20])
def test_no_instability_where_stable(n):
    """Between the Mathieu tongues (undamped, smooth) and beside the Meissner tongue
    (piecewise constant, exact scan): no instability zone, and no noise zone either."""
    s = dict(harmonics=n, zone_step_rad_s=2.0, zone_k_max=1, zone_k_forced=0)
    for name, lo, hi in (('mathieu.yaml', 110.0, 170.0), ('meissner.yaml', 110.0, 150.0)):
        red = load_model(ROOT / 'config' / name).system().elastic()
        zm = build_zone_map(red, ZoneSettings(zone_min_rad_s=lo, zone_max_rad_s=hi, **s), name)
        assert not _zones(zm, 'instability'), (name, n, zm.zones)
        assert zm.eigenvalues.real.max() < 1e-6        # rounding, not growth


@pytest.mark.parametrize('n', [5, 10])
def test_damped_paper_case_stable_with_principal_regions(paper_reduction, n):
    """2 w3 = 5 Omega (1001.5 rad/s) and 2 w3 = 4 Omega (1253 rad/s): locked, stable, with a
    margin in (0, 1); no instability zone at any n. n = 5 does not resolve the order-5 tongue,
    and the map says so."""
    for lo, hi, k in ((990.0, 1012.0, 5), (1244.0, 1262.0, 4)):
        zm = build_zone_map(paper_reduction, ZoneSettings(
            harmonics=n, zone_min_rad_s=lo, zone_max_rad_s=hi, zone_step_rad_s=1.0,
            zone_k_max=1, zone_k_forced=0), 'paper')
        assert not _zones(zm, 'instability')
        prin = [z for z in _zones(zm, 'principal') if z.mode == 3]
        if k >= n:
            assert not prin
            assert len(zm.notes) == 1 and zm.notes[0].startswith(
                f'principal tongues resolved up to order {k - 1} at n = {n}; seen at '
                f'n = {n + 5} only: 2 w3 = {k} Omega near '), zm.notes
            assert abs(float(zm.notes[0].split(' near ')[1].split()[0]) - 1001.5) < 3.0
            continue
        assert zm.notes[-1].startswith(f'every principal tongue of order <= {n + 5} in range')
        assert len(prin) == 1 and prin[0].harmonic == k, zm.zones
        kk = f'{k} '
        assert prin[0].cause == f'2 w3 = {kk}Omega (principal parametric)'
        assert 0.0 < prin[0].margin < 1.0


def _paper_with_beta(beta_s):
    data = yaml.safe_load((ROOT / 'config' / 'paper_case.yaml').read_text())
    data['damping']['beta_s'] = beta_s
    return model_from_dict(copy.deepcopy(data), 'paper', ROOT / 'config').system().elastic()


def _exact_growth(red, w):
    return float(np.log(np.abs(multipliers(red, w)).max()) * w / (2 * np.pi))


def test_paper_case_region_unstable_with_a_tenth_of_the_damping():
    settings = ZoneSettings(harmonics=10, zone_min_rad_s=990.0, zone_max_rad_s=1012.0,
                            zone_step_rad_s=1.0, zone_k_max=1, zone_k_forced=0)
    red = _paper_with_beta(2.0e-7)
    zm = build_zone_map(red, settings, 'tenth')
    inst = _zones(zm, 'instability')
    assert len(inst) == 1
    z = inst[0]
    assert z.cause == '2 w3 = 5 Omega (principal parametric, unstable)' and z.mode == 3
    # the reference: bisection of the exact multipliers on a 0.5 rad/s scan
    g = lambda w: _exact_growth(red, w)                  # noqa: E731
    ws = np.arange(990.0, 1012.0, 0.5)
    inside = np.nonzero([g(w) > 0 for w in ws])[0]
    lo = brentq(g, ws[inside[0] - 1], ws[inside[0]], xtol=1e-9)
    hi = brentq(g, ws[inside[-1]], ws[inside[-1] + 1], xtol=1e-9)
    peak = -minimize_scalar(lambda w: -g(w), bounds=(lo, hi), method='bounded',
                            options={'xatol': 1e-6}).fun
    assert abs(z.omega_lo_rad_s - lo) / lo < 1e-3 and abs(z.omega_hi_rad_s - hi) / hi < 1e-3
    assert z.growth_rate_per_s == pytest.approx(peak, rel=0.02)


def test_paper_case_margin_is_the_damping_at_onset(paper_reduction):
    """At the nominal damping the region is principal with margin m: the damping scaled by
    1 - m puts it at the onset (the exact growth changes sign there)."""
    zm = build_zone_map(paper_reduction, ZoneSettings(
        harmonics=10, zone_min_rad_s=990.0, zone_max_rad_s=1012.0, zone_step_rad_s=1.0,
        zone_k_max=1, zone_k_forced=0), 'paper')
    z = [z for z in _zones(zm, 'principal') if z.mode == 3][0]
    s_star = 1.0 - z.margin
    w = z.omega_worst_rad_s
    assert _exact_growth(paper_reduction.with_damping_scale(0.98 * s_star), w) > 0
    assert _exact_growth(paper_reduction.with_damping_scale(1.02 * s_star), w) < 0


def _meissner_trace(omega):
    """tr of the closed-form monodromy of config/meissner.yaml: x'' + k x = 0 with k = 1.2e4
    for the first half of each mesh period (contact ratio 1.5), 0.8e4 for the second."""
    t = 2 * np.pi / omega
    phi = np.eye(2)
    for k, dt in ((1.2e4, 0.5 * t), (0.8e4, 0.5 * t)):
        w = np.sqrt(k)
        phi = np.array([[np.cos(w * dt), np.sin(w * dt) / w],
                        [-w * np.sin(w * dt), np.cos(w * dt)]]) @ phi
    return np.trace(phi), phi


def test_meissner_file_gives_the_exact_multipliers_and_tongue():
    """config/meissner.yaml: the engine's multipliers are the closed-form ones (a product of
    two cos/sin transfer matrices), and the zone map's instability zone ends where
    |tr Phi(T)| = 2 in closed form."""
    from scipy.optimize import brentq

    from gear_modal_ros.core.floquet import multipliers
    red = load_model(ROOT / 'config' / 'meissner.yaml').system().elastic()
    for om in (150.0, 195.0, 205.0):
        _, phi = _meissner_trace(om)
        mu = np.sort_complex(multipliers(red, om))
        assert np.allclose(mu, np.sort_complex(np.linalg.eigvals(phi)), rtol=0, atol=1e-9)

    def f(w):
        return abs(_meissner_trace(w)[0]) - 2.0
    lo, hi = brentq(f, 180.0, 199.0, xtol=1e-10), brentq(f, 201.0, 230.0, xtol=1e-10)
    zm = build_zone_map(red, ZoneSettings(harmonics=10, zone_min_rad_s=170.0,
                                          zone_max_rad_s=240.0, zone_step_rad_s=1.0,
                                          zone_k_max=1, zone_k_forced=0), 'meissner')
    inst = _zones(zm, 'instability')
    assert len(inst) == 1
    assert abs(inst[0].omega_lo_rad_s - lo) < 1e-4 * lo
    assert abs(inst[0].omega_hi_rad_s - hi) < 1e-4 * hi


def test_onset_scale_keeps_the_ends_it_judged():
    """A growth rate with rounding noise near the floor (each call a little different) gives
    a root, never brentq's "no sign change": the ends are evaluated once."""
    from gear_modal_ros.core.stability import onset_damping_scale
    calls = {0.0: 0, 1.0: 0}

    def growth(s):                      # decreasing; the ends drift across the floor
        if s in calls:
            calls[s] += 1
            return (1e-9 if calls[s] == 1 else -1e-9) if s == 0.0 else -1.0
        return 1e-9 - 2e-9 * s
    s = onset_damping_scale(growth, 0.0)
    assert 0.0 < s < 1.0 and calls == {0.0: 1, 1.0: 1}
