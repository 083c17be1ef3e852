"""Hill's hyper-matrix (paper Eq. 8-9) and its dense eigen-decomposition.

With z = r(t) e^{lambda t} and r(t) = sum_k r_k e^{i k Omega t} (Eq. 7), the harmonic balance of
z' = A(t) z gives ``lambda r = A_hat r`` with blocks

    A_hat[r, s] = A_{r-s} - i r Omega I,      r, s = -n..n,

so the top-left block is A_0 + i n Omega I (A_0 + 2 i Omega I for n = 2, as printed in Eq. 9).
Every block |r - s| <= 2n is filled with the stiffness harmonic it needs. Size 2N(2n+1).

A_hat = A_hat0 - i Omega D with D = diag(k) (x) I, so dA_hat/dOmega = -i D and the exact
eigenvalue derivative is d lambda/d Omega = l^H (-i D) r / (l^H r) (:meth:`HillSpectrum.derivative`;
the basis assembly computes the same for the selected eigenpairs).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, eigs

__all__ = ['harmonic_indices', 'hyper_matrix_static', 'omega_diagonal', 'hyper_matrix',
           'HillSpectrum', 'solve_dense', 'solve_near']


def harmonic_indices(n: int) -> np.ndarray:
    """Harmonic numbers k = -n..n, the block order of the hyper-vector (Eq. 8).

    Parameters
    ----------
    n : int
        Number of harmonics on each side of k = 0.

    Returns
    -------
    (2n+1,) int array
        ``[-n, ..., n]``.
    """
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
    """diag(k) (x) I_s as a vector: the k of each row of the hyper-vector, (s(2n+1),) float."""
    return np.repeat(harmonic_indices(n), s).astype(float)


def hyper_matrix(state_harmonics: np.ndarray, n: int, omega_rad_s: float) -> np.ndarray:
    """Hill's hyper-matrix A_hat (Eq. 9) at one mesh frequency.

    Parameters
    ----------
    state_harmonics : (4n+1, s, s) complex array, 1/s
        State-matrix harmonics A_k for k = -2n..2n at index k + 2n, s = 2 Ne
        (:meth:`ElasticReduction.state_harmonics` with ``kmax = 2n``).
    n : int
        Number of harmonics kept in the periodic eigenvectors (Eq. 7).
    omega_rad_s : float, rad/s
        Mesh frequency Omega.

    Returns
    -------
    (s(2n+1), s(2n+1)) complex array, 1/s
        Blocks A_hat[r, s] = A_(r-s) - i r Omega I, r, s = -n..n.
    """
    a = hyper_matrix_static(state_harmonics, n)
    d = omega_diagonal(n, state_harmonics.shape[1])
    a[np.diag_indices_from(a)] -= 1j * omega_rad_s * d
    return a


@dataclass
class HillSpectrum:
    """Eigenpairs of A_hat (Eq. 9) at one Omega: all of them (dense) or a tracked subset.

    Parameters
    ----------
    omega_rad_s : float, rad/s
        Mesh frequency Omega.
    n : int
        Number of harmonics.
    eigenvalues : (P,) complex array, 1/s
        Eigenvalues lambda.
    right : (P, 2n+1, s) complex array
        Right eigenvectors as harmonic blocks r_k, k = -n..n (unit 2-norm).
    left : (P, 2n+1, s) complex array or None
        Left eigenvectors (l^H A_hat = lambda l^H), or None when not computed.
    """

    omega_rad_s: float
    n: int
    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray | None

    def derivative(self, idx) -> np.ndarray:
        """Exact d lambda / d Omega (dimensionless) of the eigenpairs ``idx`` (needs ``left``)."""
        if self.left is None:
            raise ValueError('derivative needs the left eigenvectors (solve with left=True)')
        k = harmonic_indices(self.n)[:, None]
        r, l = self.right[idx], self.left[idx]
        num = np.einsum('pks,pks->p', l.conj(), -1j * k * r)
        den = np.einsum('pks,pks->p', l.conj(), r)
        return num / den


def solve_dense(state_harmonics: np.ndarray, n: int, omega_rad_s: float,
                left: bool = True, static: np.ndarray | None = None) -> HillSpectrum:
    """Dense eigen-decomposition of A_hat (Eq. 9), the paper's method; cost ~ (2N(2n+1))^3.

    Parameters
    ----------
    state_harmonics : (4n+1, s, s) complex array, 1/s
        State-matrix harmonics A_k, k = -2n..2n at index k + 2n (see :func:`hyper_matrix`).
    n : int
        Number of harmonics.
    omega_rad_s : float, rad/s
        Mesh frequency Omega.
    left : bool, optional
        Also compute the left eigenvectors (needed for d lambda / d Omega, Eq. 20).
    static : (s(2n+1), s(2n+1)) complex array, optional
        A precomputed :func:`hyper_matrix_static` of ``state_harmonics``, to skip rebuilding it
        (not modified).

    Returns
    -------
    HillSpectrum
        All s(2n+1) eigenpairs, unsorted.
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


def solve_near(state_harmonics: np.ndarray, n: int, omega_rad_s: float, sigma: complex,
               count: int = 6) -> HillSpectrum:
    """The ``count`` eigenpairs of A_hat (Eq. 9) nearest ``sigma``, by shift-invert Arnoldi.

    A mesh stiffness with a few harmonics makes A_hat block-banded, so one sparse LU of
    A_hat - sigma I replaces the dense decomposition of :func:`solve_dense` (for a spot check
    at a larger n, where the dense one costs ~ (2N(2n+1))^3).

    Parameters
    ----------
    state_harmonics : (4n+1, s, s) complex array, 1/s
        As in :func:`hyper_matrix`.
    n : int
        Number of harmonics.
    omega_rad_s : float, rad/s
        Mesh frequency Omega.
    sigma : complex, 1/s
        The shift: the eigenvalues nearest it are returned.
    count : int, optional
        How many.

    Returns
    -------
    HillSpectrum
        ``count`` eigenpairs, nearest ``sigma`` first; no left eigenvectors.
    """
    s = state_harmonics.shape[1]
    a = sp.csc_matrix(hyper_matrix(state_harmonics, n, omega_rad_s))
    size = a.shape[0]
    count = min(count, size - 2)
    try:
        w, v = eigs(a, k=count, sigma=sigma, which='LM', tol=1e-13)
    except (ArpackError, ArpackNoConvergence):      # rare: fall back to the dense solve
        spec = solve_dense(state_harmonics, n, omega_rad_s, left=False)
        w, v = spec.eigenvalues, spec.right.reshape(len(spec.eigenvalues), -1).T
    order = np.argsort(np.abs(w - sigma))[:count]
    v = v[:, order] / np.linalg.norm(v[:, order], axis=0)
    return HillSpectrum(float(omega_rad_s), n, w[order], v.T.reshape(len(order), 2 * n + 1, s),
                        None)
