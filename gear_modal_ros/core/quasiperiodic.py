"""Hill's method with two base frequencies: a pair of gear stages meshing at Omega1 and Omega2.

When two stages vary, A(t) = A_0 + sum_k1 B1_k1 e^{i k1 Omega1 t} + sum_k2 B2_k2 e^{i k2 Omega2 t}
(the state matrix is linear in the mesh stiffnesses, so there are no mixed terms), and with
Omega1 / Omega2 irrational no common period exists. The Floquet-type ansatz of Eq. 7 becomes
z = e^{lambda t} sum_{k1, k2} r_{k1 k2} e^{i (k1 Omega1 + k2 Omega2) t} on the harmonic lattice
|k1| <= n1, |k2| <= n2, and the harmonic balance gives ``lambda r = A_hat r`` with blocks

    A_hat[(r1, r2), (s1, s2)] = [r2 = s2] B1_(r1-s1) + [r1 = s1] B2_(r2-s2)
                                + [r = s] (A_0 - i (r1 Omega1 + r2 Omega2) I),

B1_0 = B2_0 = 0 (the means are in A_0). Size s (2 n1 + 1)(2 n2 + 1). With B2 = 0 the lattice
falls apart into 2 n2 + 1 copies of the single-frequency hyper-matrix (Eq. 9) shifted by
-i r2 Omega2, so its eigenvalues are the single-frequency ones and their k2 Omega2 shifts. The
members lambda + i (k1 Omega1 + k2 Omega2) of one family describe the same solution; the
combination resonances w_j + k1 Omega1 + k2 Omega2 = w_l are where members of two families meet.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ['lattice', 'split_state_harmonics', 'hyper_matrix_2f', 'LatticeSpectrum',
           'solve_dense_2f']


def lattice(n1: int, n2: int) -> np.ndarray:
    """The harmonic lattice (k1, k2), |k1| <= n1, |k2| <= n2, k1 major: the block order.

    Returns
    -------
    ((2 n1 + 1)(2 n2 + 1), 2) int array
    """
    k1, k2 = np.meshgrid(np.arange(-n1, n1 + 1), np.arange(-n2, n2 + 1), indexing='ij')
    return np.column_stack([k1.ravel(), k2.ravel()])


def split_state_harmonics(state_harmonics: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A_0, B) of one stage's state-matrix harmonics: the mean and the variation (B_0 = 0).

    Parameters
    ----------
    state_harmonics : (4n+1, s, s) complex array
        A_k for k = -2n..2n at index k + 2n (:meth:`ElasticReduction.state_harmonics`).
    """
    a = np.asarray(state_harmonics)
    mid = (a.shape[0] - 1) // 2
    b = a.copy()
    b[mid] = 0.0
    return a[mid].copy(), b


def hyper_matrix_2f(state0: np.ndarray, var1: np.ndarray, var2: np.ndarray, n1: int, n2: int,
                    omega1_rad_s: float, omega2_rad_s: float) -> np.ndarray:
    """The two-frequency hyper-matrix (module docstring).

    Parameters
    ----------
    state0 : (s, s) complex array, 1/s
        A_0: the state matrix at every mesh's mean stiffness.
    var1, var2 : (4 n1 + 1, s, s), (4 n2 + 1, s, s) complex arrays, 1/s
        The stages' variations B_k at index k + 2 n (their k = 0 entries are ignored).
    n1, n2 : int
        The lattice's extent in each base frequency.
    omega1_rad_s, omega2_rad_s : float, rad/s
        The stages' mesh frequencies.

    Returns
    -------
    (s L, s L) complex array, L = (2 n1 + 1)(2 n2 + 1)
    """
    a0 = np.asarray(state0)
    s = a0.shape[0]
    if var1.shape != (4 * n1 + 1, s, s) or var2.shape != (4 * n2 + 1, s, s):
        raise ValueError(f'var1, var2: need shapes {(4 * n1 + 1, s, s)}, {(4 * n2 + 1, s, s)}; '
                         f'got {var1.shape}, {var2.shape}')
    ks = lattice(n1, n2)
    L = len(ks)
    d1 = ks[:, None, 0] - ks[None, :, 0]
    d2 = ks[:, None, 1] - ks[None, :, 1]
    blocks = np.zeros((L, L, s, s), complex)
    m1 = (d2 == 0) & (d1 != 0)
    blocks[m1] = var1[d1[m1] + 2 * n1]
    m2 = (d1 == 0) & (d2 != 0)
    blocks[m2] = var2[d2[m2] + 2 * n2]
    shift = ks[:, 0] * omega1_rad_s + ks[:, 1] * omega2_rad_s
    i = np.arange(L)
    blocks[i, i] = a0[None] - 1j * shift[:, None, None] * np.eye(s)[None]
    return blocks.transpose(0, 2, 1, 3).reshape(L * s, L * s)


@dataclass
class LatticeSpectrum:
    """Eigenpairs of the two-frequency hyper-matrix at (Omega1, Omega2).

    Parameters
    ----------
    omega_rad_s : (2,) float array, rad/s
    n : (2,) int array
        The lattice extents n1, n2.
    eigenvalues : (P,) complex array, 1/s
    right : (P, L, s) complex array
        Right eigenvectors as lattice blocks r_(k1 k2), in :func:`lattice` order (unit norm).
    """

    omega_rad_s: np.ndarray
    n: np.ndarray
    eigenvalues: np.ndarray
    right: np.ndarray

    def content(self) -> np.ndarray:
        """(P, L) share of each lattice point in each eigenvector's norm: a member of a family
        has its weight near its own lattice point (the basis member at (0, 0))."""
        w = np.sum(np.abs(self.right) ** 2, axis=2)
        return w / np.sum(w, axis=1, keepdims=True)


def solve_dense_2f(state0, var1, var2, n1: int, n2: int, omega1_rad_s: float,
                   omega2_rad_s: float) -> LatticeSpectrum:
    """All eigenpairs of :func:`hyper_matrix_2f` (LAPACK geev; size s L)."""
    a = hyper_matrix_2f(state0, var1, var2, n1, n2, omega1_rad_s, omega2_rad_s)
    lam, vr = sla.eig(a, check_finite=False)
    L, s = len(lattice(n1, n2)), np.asarray(state0).shape[0]
    right = vr.T.reshape(len(lam), L, s)
    return LatticeSpectrum(np.array([omega1_rad_s, omega2_rad_s]), np.array([n1, n2]), lam,
                           right)
