"""What the zone extractors share: the sweep, direct and exact solvers, edges, causes.

A :class:`ZoneSweep` holds the continuation sweep over the grid, a :class:`DirectSolver`
(path-independent dense solves at any Omega, for refinement), the noise floors of
:mod:`..core.stability` and the exact Floquet growth rate (cached). Causes are named from the
eigenvalue families (paper Section 2.3), independent of which conjugate label carries an
exponent: the harmonic k of mode j oscillates at w_j + k Omega; the family it meets names the
mechanism (principal parametric 2 w_j = |k| Omega, combination of difference type
w_j + k Omega = w_l, or of sum type w_j + w_l = |k| Omega).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..core.basis import ModeReferences, solve_basis
from ..core.continuation import SweepResult
from ..core.hill import solve_near
from ..core.stability import exact_noise_floor, floquet_growth_rate, hill_noise_floor
from ..core.system import ElasticReduction
from .settings import ZoneSettings

__all__ = ['ZoneSweep', 'DirectSolver', 'intervals', 'grid_edges', 'edge', 'harmonic_cause',
           'pair_cause', 'positive_label', 'lock_split', 'mesh_shares', 'driving_meshes']

SHARE_SHOWN = 0.1           # meshes (or planet groups) with less of the coupling go unnamed
PARTNER_SHARE = 0.05        # a locked partner holds at least this of mode j + 1 (its block -k)


def intervals(mask: np.ndarray):
    """(start, stop) index pairs of True runs."""
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0] - 1))


def grid_edges(grid: np.ndarray, y: np.ndarray, i0: int, i1: int, thr: float
               ) -> tuple[float, float]:
    """(lo, hi) of the run i0..i1 of ``y < thr`` on ``grid``: where y crosses ``thr``,
    linear between grid points (y: ln NF), the grid's end where the run reaches it."""
    last = len(grid) - 1

    def cross(a, b):
        t = (y[a] - thr) / (y[a] - y[b]) if y[a] != y[b] else 0.5
        return float(grid[a] + t * (grid[b] - grid[a]))
    lo = float(grid[0]) if i0 == 0 else cross(i0 - 1, i0)
    hi = float(grid[-1]) if i1 == last else cross(i1, i1 + 1)
    return lo, hi


class DirectSolver:
    """Direct basis evaluation at any Omega (path-independent selection), for refinement.

    Parameters
    ----------
    reduction : ElasticReduction
    n : int
        Number of harmonics.
    """

    def __init__(self, reduction: ElasticReduction, n: int):
        self.reduction, self.n = reduction, n
        self.refs = ModeReferences.of(reduction)
        self.ah = reduction.state_harmonics(2 * n)
        self.cache = {}

    def basis(self, om):
        """The :class:`BasisSolution` at Omega = ``om`` [rad/s] (cached)."""
        om = float(om)
        if om not in self.cache:
            self.cache[om] = solve_basis(self.reduction, self.n, om, self.refs,
                                         state_harmonics=self.ah)
        return self.cache[om]

    def log_nf(self, j, k, om):
        """ln NF_(j,k) at ``om`` (Eq. 23)."""
        return float(np.log(self.basis(om).nf[j, self.n + k]))

    def pair_near(self, om, j: int, sigma: complex, k: int) -> tuple[complex, complex]:
        """(lambda_j, lambda_l): mode j's basis eigenvalue at ``om`` and, if its pair is
        locked there by the tongue 2 w_j = k Omega, the locked partner, else conj(lambda_j),
        without a dense solve. Of the eigenpairs nearest ``sigma`` (a guess of lambda_j;
        :func:`..core.hill.solve_near`), lambda_j has most of mode j in block 0 (the
        :func:`content_scores` rule); the partner, the family member lambda_(j+1) + i k Omega,
        holds mode j + 1 in block -k and shares lambda_j's imaginary part (to 1e-4: the
        lock of a mode coupled to others is not exact). The real parts are those of the
        labels j, j + 1."""
        spec = solve_near(self.ah, self.n, float(om), complex(sigma))
        rigid = 2 * self.reduction.n_rigid            # the labels start with the rigid ones
        r = spec.right / np.linalg.norm(spec.right, axis=(1, 2))[:, None, None]
        lam, phi = spec.eigenvalues, self.refs.left
        a = int(np.argmax(np.abs(r[:, self.n] @ phi[:, j - rigid].conj())))
        share = np.abs(r[:, self.n - k] @ phi[:, j + 1 - rigid].conj()) ** 2
        gap = np.abs(lam.imag - lam[a].imag)
        ok = (gap <= 1e-4 * abs(lam[a])) & (share >= PARTNER_SHARE)
        ok[a] = False
        if not ok.any():
            return complex(lam[a]), complex(np.conj(lam[a]))
        b = int(np.argmin(np.where(ok, gap, np.inf)))
        return complex(lam[a]), complex(lam[b])

    def growth(self, om, labels) -> float:
        """Largest Re(lambda) [1/s] of the basis eigenvalues ``labels`` at ``om``."""
        return float(self.basis(om).eigenvalues.real[labels].max())


def edge(f, a, b, fa, fb, rtol: float = 1e-6):
    """Root of f between grid points a, b (signs differ) to ``rtol`` of Omega; linear guess
    if brentq fails."""
    try:
        return brentq(f, a, b, xtol=rtol * max(abs(a), 1.0))
    except (ValueError, RuntimeError):
        # no sign change in the direct solves (the sweep's path saw one): stay inside [a, b]
        t = fa / (fa - fb) if fa * fb < 0 else 0.5
        return a + (b - a) * min(max(t, 0.0), 1.0)


@dataclass
class ZoneSweep:
    """What the zone extractors share: the sweep, the solvers, the grid, the settings.

    Parameters
    ----------
    res : SweepResult
        The continuation sweep on ``grid``.
    solver : DirectSolver
    grid : (S,) array, rad/s
    settings : ZoneSettings
    reduction : ElasticReduction
    """

    res: SweepResult
    solver: DirectSolver
    grid: np.ndarray
    settings: ZoneSettings
    reduction: ElasticReduction
    notes: list = field(default_factory=list)
    #: (label, k) of the faint principal tongues (locked at n, too weak to be zones)
    faint: set = field(default_factory=set)
    _exact: dict = field(default_factory=dict, repr=False)

    def eigenvalue_at(self, j: int, om: float) -> complex:
        """Label j's basis eigenvalue at ``om`` interpolated on the sweep (a guess for the
        solves near it)."""
        lam = self.res.eigenvalues[:, j]
        return complex(np.interp(om, self.grid, lam.real) + 1j * np.interp(om, self.grid,
                                                                             lam.imag))

    @property
    def ref(self) -> np.ndarray:
        """Time-invariant signed frequency of each label [Hz] (0: rigid)."""
        return self.res.reference_hz

    @property
    def elastic(self) -> np.ndarray:
        """Indices of the elastic labels."""
        return np.nonzero(self.ref != 0)[0]

    @property
    def positive(self) -> list:
        """Indices of the positive-frequency elastic labels (one per mode)."""
        return [j for j in self.elastic if self.ref[j] > 0]

    @property
    def exact_is_cheap(self) -> bool:
        """A piecewise-constant stiffness: the exact monodromy is a few matrix exponentials,
        cheap enough to scan the whole grid."""
        return bool(self.reduction.system.piecewise_constant)

    def hill_floor(self, om) -> np.ndarray:
        """Noise floor of Re(lambda) of the Hill basis at ``om`` [1/s]."""
        return hill_noise_floor(self.reduction, self.settings.harmonics, om)

    def exact_floor(self, om) -> np.ndarray:
        """Noise floor of the exact Floquet growth rate at ``om`` [1/s]."""
        return exact_noise_floor(self.reduction, om)

    def exact_growth(self, om) -> float:
        """Exact Floquet growth rate max ln|mu| / T at ``om`` [1/s] (cached)."""
        om = float(om)
        if om not in self._exact:
            self._exact[om] = floquet_growth_rate(self.reduction, om)
        return self._exact[om]


def lock_split(eigenvalues: np.ndarray, j: int) -> float:
    """|Re lambda_j - Re lambda_(j+1)| [1/s] of the conjugate labels j, j + 1: zero to
    rounding unless the pair is locked (principal parametric region)."""
    return abs(eigenvalues[j].real - eigenvalues[j + 1].real)


def positive_label(i: int, ref_hz: np.ndarray) -> int:
    """The positive-frequency label of label i's conjugate pair (pairs are adjacent)."""
    return int(i) if ref_hz[i] > 0 else int(i) - 1


def harmonic_cause(mode_idx: int, harmonic: int, omega: float, lam: np.ndarray, ref_hz: np.ndarray,
           elastic: np.ndarray) -> tuple[str, int | None]:
    """(cause, partner): the mechanism from the families, which family w_j + k Omega meets.

    ``mode_idx`` is the positive-frequency label j, ``lam`` the basis eigenvalues (2N,) at
    ``omega``, ``ref_hz`` the labels' time-invariant frequencies, ``elastic`` their indices."""
    j = mode_idx
    target = lam[j].imag + harmonic * omega
    cands = [l for l in elastic if l != j or harmonic != 0]
    dist = np.array([abs(lam[l].imag - target) for l in cands])
    l = cands[int(np.argmin(dist))]
    tol = 0.25 * omega
    a = j + 1
    if dist.min() > tol:
        return (f'harmonic {harmonic:+d} of w{a}: parametric modulation, no family coincidence',
                None)
    k = abs(harmonic)
    kk = '' if k == 1 else f'{k} '
    pos_l = ref_hz[l] > 0
    if not pos_l and abs(ref_hz[l] + ref_hz[j]) < 1e-9 * max(abs(ref_hz[j]), 1):
        return (f'2 w{a} = {kk}Omega (principal parametric)', l + 1)
    if pos_l:
        sign = '+' if harmonic > 0 else '-'
        return (f'w{a} {sign} {kk}Omega = w{l + 1} (combination, difference type)', l + 1)
    # l is the negative-frequency partner of some mode m: w_j + w_m = |k| Omega
    m = l          # partner index of negative frequency; its positive mode is the one before
    mpos = m - 1 if m >= 1 and ref_hz[m - 1] > 0 else m
    return (f'w{a} + w{mpos + 1} = {kk}Omega (combination, sum type)', mpos + 1)


def pair_cause(j: int, l: int, omega: float, lam: np.ndarray, ref_hz: np.ndarray):
    """(cause, mode index, partner mode index, k) of two coalescing families j and l.

    Named from the modes the labels belong to, so it does not depend on which conjugate label
    carries the exponent: one mode, 2 w_a = k Omega (principal parametric); two modes with
    labels of opposite sign, w_a + w_b = k Omega (sum type); of equal sign,
    w_a + k Omega = w_b (difference type); a < b."""
    a, b = positive_label(j, ref_hz), positive_label(l, ref_hz)
    k = abs(int(np.rint((lam[j].imag - lam[l].imag) / omega)))
    kk = '' if k == 1 else f'{k} '
    lo, hi = sorted((a, b))
    if a == b:
        return f'2 w{a + 1} = {kk}Omega (principal parametric)', a, a, k
    if np.sign(ref_hz[j]) != np.sign(ref_hz[l]):
        return f'w{lo + 1} + w{hi + 1} = {kk}Omega (combination, sum type)', lo, hi, k
    return f'w{lo + 1} + {kk}Omega = w{hi + 1} (combination, difference type)', lo, hi, k


def mesh_shares(reduction: ElasticReduction, refs: ModeReferences, labels, k: int) -> list:
    """Each mesh's share of the modal coupling behind a zone, [(name, share)], shares sum to 1.

    Mesh m adds c_(m,k) g_m g_m^T to K_k, so its part of the coupling of the time-invariant
    modes a, b (displacement parts x of the right modes, elastic coordinates) at harmonic k is
    |c_(m,k)| |g_m^T x_a| |g_m^T x_b| (one label: |c_(m,k)| |g_m^T x_a|, a forced response).
    Empty without mesh factors or when there is only one mesh.
    """
    sysm = reduction.system
    if sysm.mesh_factors is None:
        return []
    factors = sysm.mesh_factors(abs(k))
    if len(factors) < 2:
        return []
    names = sysm.mesh_names or tuple(f'mesh {i + 1}' for i in range(len(factors)))
    ne = reduction.basis.shape[1]
    x = refs.right[:ne, list(labels)]
    w = np.array([abs(c[2 * abs(k)]) * np.prod(np.abs((reduction.basis.T @ g) @ x))
                  for g, c in factors])
    total = w.sum()
    return [] if not total > 0 else list(zip(names, w / total))


def driving_meshes(shares: list) -> str:
    """The meshes that drive a zone in words: 'ps.sun-planets 62 %, ps.ring-planets 38 %'.

    Meshes that differ only in the planet number are one group when they share alike (an
    equally spaced stage); otherwise each planet's mesh is named."""
    groups: dict[str, list] = {}
    for name, share in shares:
        groups.setdefault(re.sub(r'planet\d+$', 'planets', name), []).append((name, share))
    items = []
    for key, members in groups.items():
        vals = np.array([v for _, v in members])
        if len(members) > 1 and vals.max() - vals.min() <= 0.01 * vals.max():
            items.append((key, float(vals.sum())))
        else:
            items.extend(members)
    items.sort(key=lambda it: -it[1])
    shown = [f'{n} {100 * v:.0f} %' for n, v in items[:3] if v >= SHARE_SHOWN]
    return ', '.join(shown)
