"""The paper's results recomputed by the engine (used by ``gear-modal validate`` and the tests).

Each function returns plain numbers; the paper's published values are kept in :data:`PAPER`.
"""
from __future__ import annotations

import numpy as np

from ..core.basis import ModeReferences, solve_basis
from ..core.continuation import ContinuationTracker
from ..core.floquet import match_multipliers, multipliers
from ..core.hill import solve_dense
from ..core.response import integrate, modal_response
from ..io.progress import bar
from ..units import TWO_PI

PAPER = {
    'table2_hz': [0.0, 0.0, 399.0, 399.0, 585.0, 585.0, 3216.0, 3216.0],
    'fig10_max_change_pct': 0.16,
    'nominal_rad_s': 1357.59,
    'fig9_window_s': (0.1, 0.11),
}

#: what the reproduction must meet, one definition for ``gear-modal validate`` and the tests
TOLERANCES = {
    'table2_hz': 0.5,                # each Table 2 frequency within this [Hz]
    'naive_pick_rel': 0.01,          # a naive basis pick off by more than this is wrong
    'fig9a_converged_rad': 5e-5,     # modal solution vs integration at n >= 15 [rad]
    'floquet_low_rel': 5e-4,         # Hill vs exact multipliers, 399 and 585 Hz pairs
    'floquet_high_rel': 3e-3,        # ... the 3216 Hz pair
}


def table2(reduction) -> np.ndarray:
    """Natural frequencies |lambda| / 2 pi (Hz) at n = 0, Table 2 order."""
    return solve_basis(reduction, 0, PAPER['nominal_rad_s']).natural_frequencies_hz


def fundamental_change(reduction, ns, omega_rad_s=PAPER['nominal_rad_s']):
    """Fig. 10: per cent change of the elastic natural frequencies vs n = 0, (len(ns), 2Ne).

    Also returns the frequencies a naive pick (the 2Ne eigenpairs whose harmonic energy
    centroid is nearest k = 0) would give, to show the trap the basis selection avoids.
    """
    refs = ModeReferences.of(reduction)
    f0 = np.abs(refs.eigenvalues) / TWO_PI
    change, naive = [], []
    for n in ns:
        b = solve_basis(reduction, n, omega_rad_s, refs)
        f = b.natural_frequencies_hz[b.elastic_modes]
        change.append(100 * (f - f0) / f0)
        spec = solve_dense(reduction.state_harmonics(2 * n), n, omega_rad_s, left=False)
        e = (np.abs(spec.right) ** 2).sum(axis=2)
        centroid = (e * np.arange(-n, n + 1)).sum(axis=1) / e.sum(axis=1)
        pick = np.argsort(np.abs(centroid))[:len(f0)]
        naive.append(np.sort(np.abs(spec.eigenvalues[pick].imag)) / TWO_PI)
    return np.array(change), np.array(naive)


def floquet_errors(reduction, ns, omega_rad_s=PAPER['nominal_rad_s']) -> np.ndarray:
    """Relative error of exp(lambda T) against the exact monodromy multipliers, (len(ns), 2Ne)."""
    mu = multipliers(reduction, omega_rad_s)
    refs = ModeReferences.of(reduction)
    out = []
    for n in ns:
        b = solve_basis(reduction, n, omega_rad_s, refs)
        out.append(match_multipliers(b.multipliers[b.elastic_modes], mu))
    return np.array(out)


def error_estimates(reduction, ns, omega_rad_s=PAPER['nominal_rad_s']) -> list:
    """(estimate, Floquet) per n: the basis' truncation error estimates of the positive
    elastic eigenvalues (:attr:`BasisSolution.errors`) and the error the exact multipliers
    show, |dmu| / |mu| / T [1/s]."""
    err = floquet_errors(reduction, ns, omega_rad_s) * omega_rad_s / (2 * np.pi)
    out = []
    for n, e in zip(ns, err):
        b = solve_basis(reduction, n, omega_rad_s)
        pos = b.elastic_modes[::2]
        out.append((b.errors[pos], e[::2]))
    return out


def fig9a(system, ns, omega_rad_s=PAPER['nominal_rad_s'], dof: int = 2, samples: int = 801):
    """Max |q_dof modal - q_dof integrated| over the Fig. 9 window, from rest with the load.

    Returns (differences (len(ns),) in rad, span of q_dof in the window in rad).
    """
    t0, t1 = PAPER['fig9_window_s']
    t = np.linspace(t0, t1, samples)
    ref = integrate(system, omega_rad_s, np.concatenate([[0.0], t]))[1:, dof]
    red = system.elastic()
    refs = ModeReferences.of(red)
    diffs = []
    for n in ns:
        b = solve_basis(red, n, omega_rad_s, refs)
        q = modal_response(b, system, t)[:, dof]
        diffs.append(np.abs(q - ref).max())
    return np.array(diffs), float(ref.max() - ref.min())


def nf_sweep(reduction, n, omegas, progress=False):
    """Continuation sweep used for the NF observations."""
    return ContinuationTracker(reduction, n).sweep(omegas, progress=bar if progress else None,
                                                   desc=f'NF n={n}')


def nf_observations(result):
    """Observations 1-3 and 5 of Section 3.7 from one sweep (paper case mode numbering).

    Returns a dict:
    - ``rigid_min_nf``: smallest NF_(1..2, k != 0) (k = 0 dominant when > 1; inf when exact);
    - ``symmetry``: max |NF_(j,k) - NF_(j+1,-k)| / NF_(j,k) over the elastic pairs, outside
      principal-parametric lock-in; ``lockin``: [(mode, Omega)] where the pair's damping splits
      (2 w_j = k Omega: the two families become real-multiplier families, no longer conjugate,
      and one of them is less damped: the symmetry of observation 2 cannot hold there);
    - ``mode3_p2_min_omega``: Omega of the local minimum of NF_(3,+2) in 400..800 rad/s, and
      ``mode3_p2_min``: its value; ``mode3_p2_expected``: (w5 - w3) / 2 from the n = 0 modes;
    - ``modes78_min_at_400``, ``modes78_min_600_1500``: smallest NF_(7..8, k != 0).
    """
    om, nf, n = result.omega_rad_s, result.nf, result.n
    k = result.harmonics
    nz = k != 0
    out = {'rigid_min_nf': float(nf[:, 0:2][:, :, nz].min())}
    sym, lockin = [], []
    lam = result.eigenvalues
    for j in (2, 4, 6):
        split = np.abs(lam[:, j].real - lam[:, j + 1].real) > 1e-6 * np.abs(lam[:, j])
        lockin += [(j + 1, float(w)) for w in om[split]]
        a, b = nf[~split, j, :], nf[~split, j + 1, ::-1]
        sym.append(np.max(np.abs(a - b) / a) if len(a) else 0.0)
    out['symmetry'] = float(max(sym))
    out['lockin'] = lockin
    if n >= 2:
        win = (om >= 400) & (om <= 800)
        i = np.argmin(nf[win, 2, n + 2])
        out['mode3_p2_min_omega'] = float(om[win][i])
        out['mode3_p2_min'] = float(nf[win, 2, n + 2][i])
    w = np.abs(result.reference_hz) * TWO_PI
    out['mode3_p2_expected'] = float((w[4] - w[2]) / 2)
    i400 = np.argmin(np.abs(om - 400))
    if abs(om[i400] - 400) < 1e-6:
        out['modes78_min_at_400'] = float(nf[i400, 6:8][:, nz].min())
    hi = (om >= 600) & (om <= 1500)
    if hi.any():
        out['modes78_min_600_1500'] = float(nf[hi][:, 6:8][:, :, nz].min())
    return out
