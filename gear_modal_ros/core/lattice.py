"""Basis, NF and incremental continuation of the two-frequency Hill problem (a stage pair).

The lattice hyper-matrix of :mod:`.quasiperiodic` couples the lattice points (k1, k2) by either
stage's mesh stiffness harmonics. Driven by one input speed, Omega2 = c Omega1 (c the stages'
ratio), so every lattice point oscillates at kappa Omega1 with kappa = k1 + c k2, and

    A_hat(Omega1) = A_hat_static - i Omega1 diag(kappa) (x) I,

as in Eq. 9 with the harmonic number k replaced by kappa: dA_hat/dOmega1 = -i diag(kappa),
and the Taylor prediction of Eq. 20 carries over. In the modal frame of A_0 (the drivetrain at
its mean stiffness) A~ = D + (I (x) U~) C (I (x) W~^T) with D = diag(lambda_j - i kappa_r
Omega1): still rank one per mesh, C holding stage 1's harmonics c_(m, r1-s1) between points
with r2 = s2 and stage 2's c_(m, r2-s2) between points with r1 = s1. The compiled corrector
(:mod:`.corrector`) is written for any set of harmonic numbers, so it corrects lattice
eigenpairs unchanged (:class:`LatticeOperator`).

The basis member of label j is the eigenpair with most of reference mode j at the lattice
origin (0, 0) (the :func:`.basis.content_scores` rule), and the normalization factor of
lattice point (k1, k2) generalises Eq. 23: NF_(j,k1,k2) = ||r_(j,00)|| / ||r_(j,k1k2)||. A
member w_j + k1 Omega1 + k2 Omega2 with k1 k2 != 0 meeting another family is a cross-stage
combination resonance, which neither per-stage analysis contains.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import corrector
from .basis import ModeReferences, content_scores, select_basis
from .hill import solve_dense
from .quasiperiodic import lattice, solve_dense_2f

__all__ = ['StagePair', 'LatticeBasis', 'LatticeOperator', 'LatticeTracker']


@dataclass
class StagePair:
    """Two stages of one drivetrain for the two-frequency analysis.

    Parameters
    ----------
    reduction1, reduction2 : ElasticReduction
        The drivetrain with only stage 1 (resp. 2) varying (``GearModel.stage_model``): the
        same DOFs and mean stiffness, so the same A_0.
    n1, n2 : int
        Lattice extents.
    scale : float
        Omega2 / Omega1 (the stages' mesh frequency ratio).
    """

    reduction1: object
    reduction2: object
    n1: int
    n2: int
    scale: float

    def __post_init__(self):
        a1 = self.reduction1.state_harmonics(2 * self.n1)
        a2 = self.reduction2.state_harmonics(2 * self.n2)
        self.state0 = a1[2 * self.n1].copy()
        if not np.allclose(self.state0, a2[2 * self.n2], rtol=1e-10, atol=0.0):
            raise ValueError('the two stage models differ at their mean stiffness: not two '
                             'stages of one drivetrain')
        self.var1, self.var2 = a1.copy(), a2.copy()
        self.var1[2 * self.n1] = 0.0
        self.var2[2 * self.n2] = 0.0
        self.points = lattice(self.n1, self.n2)
        self.kappa = self.points[:, 0] + self.scale * self.points[:, 1]
        gap = np.abs(self.kappa[:, None] - self.kappa[None, :]) + np.eye(len(self.kappa))
        if gap.min() < 1e-9:
            # k1 + c k2 = 0 inside the lattice: two points are one harmonic, the problem is
            # periodic with a common period and belongs to the single-frequency method
            raise ValueError(f'Omega2 / Omega1 = {self.scale:.12g} is commensurate within '
                             f'|k1| <= {self.n1}, |k2| <= {self.n2}: use one periodic problem '
                             'at the common frequency, or a smaller lattice')
        self.origin = int(np.flatnonzero((self.points == 0).all(axis=1))[0])

    def omegas(self, omega1_rad_s: float) -> tuple[float, float]:
        """(Omega1, Omega2) for the first stage's ``omega1_rad_s``."""
        return float(omega1_rad_s), float(omega1_rad_s) * self.scale

    def dense(self, omega1_rad_s: float):
        """Every eigenpair of the lattice hyper-matrix (:func:`.quasiperiodic.solve_dense_2f`)."""
        return solve_dense_2f(self.state0, self.var1, self.var2, self.n1, self.n2,
                              *self.omegas(omega1_rad_s))


@dataclass
class LatticeBasis:
    """The basis of the two-frequency problem at one Omega1.

    Parameters
    ----------
    omega_rad_s : float, rad/s
        Omega1 (Omega2 = scale Omega1).
    eigenvalues : (s,) complex array, 1/s
        Basis eigenvalue of each elastic label (:class:`.basis.ModeReferences` order).
    right : (s, L, s) complex array
        Their eigenvectors as lattice blocks r_(k1 k2) (state coordinates, unit norm).
    derivative : (s,) complex array
        d lambda / d Omega1 (the Taylor prediction of Eq. 20 on the lattice).
    points : (L, 2) int array
        The lattice points (:func:`.quasiperiodic.lattice` order).
    """

    omega_rad_s: float
    eigenvalues: np.ndarray
    right: np.ndarray
    derivative: np.ndarray
    points: np.ndarray

    @property
    def nf(self) -> np.ndarray:
        """(s, L) NF_(j,k1,k2) = ||r_(j,00)|| / ||r_(j,k1k2)|| (Eq. 23 on the lattice)."""
        norms = np.linalg.norm(self.right, axis=2)
        o = int(np.flatnonzero((self.points == 0).all(axis=1))[0])
        with np.errstate(divide='ignore'):
            return norms[:, o:o + 1] / norms


class LatticeOperator:
    """A~ = D + (I (x) U~) C (I (x) W~^T) of a :class:`StagePair` in the modal frame of A_0
    (module docstring), for :func:`.corrector.correct`.

    Parameters
    ----------
    pair : StagePair
    refs : ModeReferences
        The time-invariant modes of A_0 (the frame and the diagonal).
    """

    def __init__(self, pair: StagePair, refs: ModeReferences):
        self.pair, self.refs = pair, refs
        self.psi_inv = np.linalg.inv(refs.right)
        cols, coeffs = [], []
        for stage, (red, n) in enumerate(((pair.reduction1, pair.n1),
                                          (pair.reduction2, pair.n2))):
            for g, c in _varying_meshes(red, n):
                cols.append(g)
                coeffs.append((stage, c, n))
        ne = pair.reduction1.n_elastic
        minv = np.linalg.inv(pair.reduction1.mass)
        u = np.array([np.concatenate([np.zeros(ne), -minv @ g]) for g in cols]).T
        w = np.array([np.concatenate([g, np.zeros(ne)]) for g in cols]).T
        self.Ut = np.ascontiguousarray(self.psi_inv @ u)
        self.Wt = np.ascontiguousarray((w.T @ refs.right).T)
        self.C = np.ascontiguousarray(_lattice_coupling(pair.points, coeffs))
        self.kappa = np.ascontiguousarray(pair.kappa.astype(float))
        self.lam0 = np.ascontiguousarray(refs.eigenvalues)

    def correct(self, omega1_rad_s: float, sigma, x0, tol: float = 1e-12):
        """(lam, x, l, residual) of eigenpairs near ``sigma`` (B,) from start vectors x0
        (B, L, s), modal frame (:func:`.corrector.correct`)."""
        lam, x, l, res, _ = corrector.correct(
            self.lam0, self.kappa, float(omega1_rad_s), self.Wt, self.Ut, self.C,
            np.ascontiguousarray(sigma, dtype=complex), np.ascontiguousarray(x0, dtype=complex),
            tol, 3, 30)
        return lam, x, l, res

    def dense_modal(self, omega1_rad_s: float) -> np.ndarray:
        """A~ as a dense matrix (for checks): D + U C W^T over the lattice."""
        L = len(self.kappa)
        d = (self.lam0[None, :] - 1j * omega1_rad_s * self.kappa[:, None]).ravel()
        U = np.kron(np.eye(L), self.Ut)
        W = np.kron(np.eye(L), self.Wt)
        return np.diag(d) + U @ self.C @ W.T


def _varying_meshes(reduction, n: int) -> list:
    """(g, c_k) of the meshes whose stiffness varies (elastic direction, harmonics
    k = -2n..2n); the other stages' meshes are at their mean in this stage's model."""
    sysm = reduction.system
    out = []
    for g, c in sysm.mesh_factors(2 * n):
        c = np.asarray(c, dtype=complex).copy()
        c[2 * n] = 0.0
        if np.any(np.abs(c) > 0):
            out.append((reduction.basis.T @ g, c))
    return out


def _lattice_coupling(points: np.ndarray, coeffs: list) -> np.ndarray:
    """C ((L M), (L M)): mesh m of stage 1 couples points with r2 = s2 by c_(m, r1-s1), of
    stage 2 points with r1 = s1 by c_(m, r2-s2)."""
    L, M = len(points), len(coeffs)
    C = np.zeros((L, M, L, M), dtype=complex)
    for m, (stage, c, n) in enumerate(coeffs):
        own, other = points[:, stage], points[:, 1 - stage]
        d = own[:, None] - own[None, :]
        same = other[:, None] == other[None, :]
        C[:, m, :, m] = np.where(same & (d != 0), c[np.clip(d + 2 * n, 0, 4 * n)], 0.0)
    return C.reshape(L * M, L * M)


class LatticeTracker:
    """Continuation of the lattice basis over Omega1: an anchor, then the compiled corrector
    from the Taylor prediction (Eq. 20 with kappa) at every step; a label whose correction
    does not converge, or lands farther than ``TRACK_FRAC`` of Omega1 from its prediction,
    re-anchors the whole basis.

    The anchor is seeded by default: stage 1's single-frequency basis (a dense solve of size
    s (2 n1 + 1)) placed on the lattice row k2 = 0 and corrected on the lattice, i.e. the
    basis continued from stage 2 at its mean stiffness (exact when stage 2 does not vary). The
    dense anchor (all s L eigenpairs, the :func:`.basis.content_scores` rule at the origin)
    is the check, and the fallback where a seed does not converge.

    Parameters
    ----------
    pair : StagePair
    anchor : {'seeded', 'dense'}
    """

    TRACK_FRAC = 0.05
    #: a corrected label must keep this share of its reference mode at the origin (0, 0): the
    #: lattice spectrum is dense, and a converged eigenpair near the prediction may be another
    #: family's member (then the basis re-anchors)
    MIN_ORIGIN_SHARE = 0.25

    def __init__(self, pair: StagePair, anchor: str = 'seeded'):
        if anchor not in ('seeded', 'dense'):
            raise ValueError(f"anchor {anchor!r}: 'seeded' or 'dense'")
        self.pair, self.anchor = pair, anchor
        self.refs = ModeReferences.of(pair.reduction1)
        self.op = LatticeOperator(pair, self.refs)
        self.basis: LatticeBasis | None = None
        self._x = self._l = None                 # modal-frame vectors of the basis
        self.stats = {'dense': 0, 'seeded': 0, 'incremental': 0}

    @property
    def omega_rad_s(self) -> float | None:
        return None if self.basis is None else self.basis.omega_rad_s

    def reset(self):
        self.basis = None

    def update(self, omega1_rad_s: float) -> LatticeBasis:
        """The basis at ``omega1_rad_s`` (Omega2 = scale Omega1)."""
        om = float(omega1_rad_s)
        if not np.isfinite(om) or om <= 0:
            raise ValueError(f'mesh frequency {omega1_rad_s!r} rad/s: must be positive and finite')
        b = self.basis
        if b is not None and abs(om - b.omega_rad_s) <= 0.02 * om + 2.0:
            sigma = b.eigenvalues + b.derivative * (om - b.omega_rad_s)
            lam, x, l, res = self.op.correct(om, sigma, self._x)
            if (np.all(res < 1e-9) and np.all(np.abs(lam - sigma) <= self.TRACK_FRAC * om)
                    and np.all(self._origin_share(x) >= self.MIN_ORIGIN_SHARE)):
                self.stats['incremental'] += 1
                return self._store(om, lam, x, l)
        if self.anchor == 'seeded':
            got = self._seeded(om)
            if got is not None:
                self.stats['seeded'] += 1
                return got
        self.stats['dense'] += 1
        return self._anchor(om)

    def _seeded(self, om: float) -> LatticeBasis | None:
        """The anchor from stage 1's single-frequency basis on the row k2 = 0, or None if a
        label's correction does not converge."""
        pair = self.pair
        spec = solve_dense(pair.reduction1.state_harmonics(2 * pair.n1), pair.n1, om,
                           left=False)
        sel = select_basis(spec, self.refs, scores=content_scores(spec, self.refs))
        r = np.zeros((len(sel), len(pair.points), spec.right.shape[2]), dtype=complex)
        r[:, np.flatnonzero(pair.points[:, 1] == 0)] = spec.right[sel]   # k1 = -n1..n1
        x = r @ self.op.psi_inv.T
        lam, x, l, res = self.op.correct(om, spec.eigenvalues[sel], x)
        if not np.all(res < 1e-9):
            return None
        return self._store(om, lam, x, l)

    def _anchor(self, om: float) -> LatticeBasis:
        spec = self.pair.dense(om)
        r = spec.right / np.linalg.norm(spec.right, axis=(1, 2))[:, None, None]
        score = np.abs(r[:, self.pair.origin] @ self.refs.left.conj()) ** 2    # (P, labels)
        sel = np.argmax(score, axis=0)
        x = r[sel] @ self.op.psi_inv.T                                      # modal frame
        lam, x, l, _ = self.op.correct(om, spec.eigenvalues[sel], x)        # left vectors too
        return self._store(om, lam, x, l)

    def _origin_share(self, x) -> np.ndarray:
        """(labels,) share of each label's own mode in the origin block of its modal-frame
        vector (unit norm): the modal frame makes it |x_(j, 00, j)|^2."""
        j = np.arange(x.shape[0])
        return np.abs(x[j, self.pair.origin, j]) ** 2 / np.sum(np.abs(x) ** 2, axis=(1, 2))

    def _store(self, om, lam, x, l) -> LatticeBasis:
        k = self.op.kappa[None, :, None]
        num = np.einsum('brs,brs->b', l.conj(), -1j * k * x)
        den = np.einsum('brs,brs->b', l.conj(), x)
        right = x @ self.refs.right.T
        right /= np.linalg.norm(right, axis=(1, 2))[:, None, None]
        self._x, self._l = x, l
        self.basis = LatticeBasis(om, lam, right, num / den, self.pair.points)
        return self.basis
