"""Normalization factors of the periodic eigenvectors (paper Eq. 23, Section 3.7).

NF_(j,k) = ||r_(j,0)|| / ||r_(j,k)||: NF_(j,0) = 1, and NF_(j,k) < 1 means the k-th harmonic
(parametric) part of mode j outweighs its stationary part at that mesh frequency. Norms are the
Hermitian 2-norms of the full state-space harmonic blocks (displacement and velocity).
"""
from __future__ import annotations

import numpy as np


def normalization_factors(layers: np.ndarray) -> np.ndarray:
    """NF from harmonic layers.

    layers : (2n+1, 2N, M) complex -- the layers R_k, one column per mode (Section 2.2).
    Returns (M, 2n+1) array; +inf where a harmonic block is exactly zero (rigid-body modes).
    """
    norms = np.linalg.norm(layers, axis=1).T       # (M, 2n+1)
    n = (layers.shape[0] - 1) // 2
    r0 = norms[:, n:n + 1]
    with np.errstate(divide='ignore', invalid='ignore'):
        nf = np.where(norms > 0, r0 / np.where(norms > 0, norms, 1.0), np.inf)
    nf[:, n] = 1.0
    return nf
