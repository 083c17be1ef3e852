"""Hill's method with two base frequencies (core.quasiperiodic): one stage switched off gives
the single-frequency spectrum; a combination resonance Omega1 + Omega2 = 2 w that neither
frequency alone excites is found, its growth rate that of a time integration."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gear_modal_ros.core.hill import hyper_matrix
from gear_modal_ros.core.quasiperiodic import (lattice, solve_dense_2f, split_state_harmonics)


def _match(a, b):
    """Largest relative distance from each of ``a`` to its nearest in ``b``."""
    d = np.abs(a[:, None] - b[None, :]).min(axis=1)
    return float(np.max(d / np.maximum(np.abs(a), 1.0)))


def test_one_stage_off_equals_the_single_frequency_hill(paper_reduction):
    n1, n2, om1, om2 = 4, 2, 900.0, 900.0 * 0.3173
    a = paper_reduction.state_harmonics(2 * n1)
    a0, b1 = split_state_harmonics(a)
    s = a0.shape[0]
    sp = solve_dense_2f(a0, b1, np.zeros((4 * n2 + 1, s, s), complex), n1, n2, om1, om2)
    single = np.linalg.eigvals(hyper_matrix(a, n1, om1))
    expected = np.concatenate([single - 1j * k2 * om2 for k2 in range(-n2, n2 + 1)])
    assert len(sp.eigenvalues) == len(expected)
    assert _match(sp.eigenvalues, expected) < 1e-10 and _match(expected, sp.eigenvalues) < 1e-10
    # the members at (k1, 0) are the single-frequency basis itself, exactly
    c = sp.content()
    ks = lattice(n1, n2)
    basis = sp.eigenvalues[c[:, np.flatnonzero(ks[:, 1] == 0)].sum(axis=1) > 0.999]
    assert _match(single, basis) < 1e-10


def test_stages_swapped_give_the_same_spectrum(paper_reduction):
    a0, b = split_state_harmonics(paper_reduction.state_harmonics(6))
    b2 = 0.5 * b[2:-2]                               # a second stage: harmonics up to 2 n2
    one = solve_dense_2f(a0, b, b2, 3, 2, 800.0, 271.0).eigenvalues
    two = solve_dense_2f(a0, b2, b, 2, 3, 271.0, 800.0).eigenvalues
    assert _match(one, two) < 1e-9 and _match(two, one) < 1e-9


def _oscillator(w, zeta):
    a0 = np.array([[0.0, 1.0], [-w * w, -2 * zeta * w]], complex)
    def var(e, n):
        b = np.zeros((4 * n + 1, 2, 2), complex)
        b[2 * n + 1, 1, 0] = b[2 * n - 1, 1, 0] = -w * w * e / 2
        return b
    return a0, var


def _integrated_growth(w, zeta, e1, e2, om1, om2, t_end):
    def f(t, z):
        k = w * w * (1 + e1 * np.cos(om1 * t) + e2 * np.cos(om2 * t))
        return [z[1], -k * z[0] - 2 * zeta * w * z[1]]
    t = np.linspace(0.0, t_end, 4001)
    z = solve_ivp(f, (0, t_end), [1.0, 0.3], t_eval=t, rtol=1e-11, atol=1e-14,
                  method='DOP853').y
    amp = np.log(np.hypot(z[0], z[1] / w))
    half = t > t_end / 2
    return np.polyfit(t[half], amp[half], 1)[0]


@pytest.mark.parametrize('om1', [1.45, 1.25])
def test_combination_resonance_against_time_integration(om1):
    """x'' + 2 zeta w x' + w^2 (1 + e1 cos Omega1 t + e2 cos Omega2 t) x = 0, w = 1: at
    Omega1 + Omega2 = 2 w (neither near 2 w / k alone) the lattice's largest real part is
    the growth rate of the integrated response (measured: within 2e-4 relative); each stage
    alone (the per-stage analysis: one frequency, the other stage at its mean) is stable, by
    its single-frequency Hill spectrum and by integration."""
    w, zeta, e = 1.0, 0.002, 0.45
    om2 = 2 * w - om1
    a0, var = _oscillator(w, zeta)
    n = 8
    sp = solve_dense_2f(a0, var(e, n), var(e, n), n, n, om1, om2)
    interior = np.flatnonzero(np.abs(lattice(n, n)).max(axis=1) <= n - 3)
    ok = sp.content()[:, interior].sum(axis=1) > 0.99       # not a truncation artefact
    rate = sp.eigenvalues[ok].real.max()
    measured = _integrated_growth(w, zeta, e, e, om1, om2, 1200.0)
    assert rate > 5 * zeta * w                              # unstable, well above damping
    assert measured == pytest.approx(rate, rel=0.01)
    for om, alone in ((om1, (e, 0.0)), (om2, (0.0, e))):
        a = var(e, n).copy()
        a[2 * n] = a0                                       # one stage: A_k, k = -2n..2n
        single = np.linalg.eigvals(hyper_matrix(a, n, om))
        assert single.real.max() == pytest.approx(-zeta * w, abs=2e-4)
        assert _integrated_growth(w, zeta, *alone, om1, om2, 800.0) < 0
