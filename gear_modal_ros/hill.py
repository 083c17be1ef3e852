"""Hill's hyper-matrix (paper Eq. 8-9) and its dense eigen-decomposition.

With z = r(t) e^{lambda t} and r(t) = sum_k r_k e^{i k Omega t} (Eq. 7), the harmonic balance of
z' = A(t) z gives ``lambda r = A_hat r`` with blocks

    A_hat[r, s] = A_{r-s} - i r Omega I,      r, s = -n..n,

so the top-left block is A_0 + i n Omega I (A_0 + 2 i Omega I for n = 2, as printed in Eq. 9).
Every block |r - s| <= 2n is filled with the stiffness harmonic it needs. Size 2N(2n+1).

A_hat = A_hat0 - i Omega D with D = diag(k) (x) I, so dA_hat/dOmega = -i D and the exact
eigenvalue derivative is d lambda/d Omega = l^H (-i D) r / (l^H r) (used by the continuation).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla


def harmonic_indices(n: int) -> np.ndarray:
    """k = -n..n, the block order of the hyper-vector (Eq. 8)."""
    return np.arange(-n, n + 1)


def hyper_matrix_static(state_harmonics: np.ndarray, n: int) -> np.ndarray:
    """Omega-independent part A_hat0 of Eq. 9, from A_k for k = -2n..2n.

    state_harmonics : (4n+1, s, s) complex, A_k at index k + 2n.
    Returns (s(2n+1), s(2n+1)) complex.
    """
    a = np.asarray(state_harmonics)
    if a.shape[0] != 4 * n + 1:
        raise ValueError(f'need A_k for k = -2n..2n ({4 * n + 1} blocks), got {a.shape[0]}')
    s = a.shape[1]
    k = harmonic_indices(n)
    blocks = a[(k[:, None] - k[None, :]) + 2 * n]           # (2n+1, 2n+1, s, s)
    return blocks.transpose(0, 2, 1, 3).reshape((2 * n + 1) * s, (2 * n + 1) * s)


def omega_diagonal(n: int, s: int) -> np.ndarray:
    """diag(k) (x) I_s as a vector: the k of each row of the hyper-vector."""
    return np.repeat(harmonic_indices(n), s).astype(float)


def hyper_matrix(state_harmonics: np.ndarray, n: int, omega_rad_s: float) -> np.ndarray:
    """A_hat of Eq. 9 at mesh frequency ``omega_rad_s``."""
    a = hyper_matrix_static(state_harmonics, n)
    d = omega_diagonal(n, state_harmonics.shape[1])
    a[np.diag_indices_from(a)] -= 1j * omega_rad_s * d
    return a


@dataclass
class HillSpectrum:
    """All eigenpairs of A_hat at one Omega.

    eigenvalues : (P,) complex, 1/s.
    right : (P, 2n+1, s) right eigenvectors as harmonic blocks r_k (unit 2-norm).
    left : (P, 2n+1, s) left eigenvectors (l^H A_hat = lambda l^H), or None.
    """

    omega_rad_s: float
    n: int
    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray | None

    def derivative(self, idx) -> np.ndarray:
        """Exact d lambda / d Omega of the eigenpairs ``idx`` (needs left vectors)."""
        if self.left is None:
            raise ValueError('derivative needs the left eigenvectors (solve with left=True)')
        k = harmonic_indices(self.n)[:, None]
        r, l = self.right[idx], self.left[idx]
        num = np.einsum('pks,pks->p', l.conj(), -1j * k * r)
        den = np.einsum('pks,pks->p', l.conj(), r)
        return num / den


def solve_dense(state_harmonics: np.ndarray, n: int, omega_rad_s: float,
                left: bool = True, static: np.ndarray | None = None) -> HillSpectrum:
    """Dense eigen-decomposition of A_hat (the paper's method; cost grows as (2N(2n+1))^3).

    ``static`` may pass a precomputed :func:`hyper_matrix_static` to skip rebuilding it.
    """
    s = state_harmonics.shape[1]
    a = (hyper_matrix_static(state_harmonics, n) if static is None else static.copy())
    a[np.diag_indices_from(a)] -= 1j * omega_rad_s * omega_diagonal(n, s)
    if left:
        w, vl, vr = sla.eig(a, left=True, right=True, check_finite=False, overwrite_a=True)
        lv = vl.T.reshape(-1, 2 * n + 1, s)
    else:
        w, vr = sla.eig(a, right=True, check_finite=False, overwrite_a=True)
        lv = None
    return HillSpectrum(omega_rad_s, n, w, vr.T.reshape(-1, 2 * n + 1, s), lv)
