"""Stability of the periodic system: noise floors, exact Floquet growth, damping margins.

A Hill eigenvalue's real part is only known to rounding: in a stable undamped system it is
+-1e-15 .. 1e-11 instead of 0, and a test ``Re(lambda) > 0`` flags most of the range. Growth is
therefore judged against a floor derived from the problem,

    floor_Hill  = NOISE_FACTOR eps (rho + n Omega)      (eps: double precision, rho = max |lambda^0|,
                                                         n Omega: the spread of the Hill matrix),
    floor_exact = NOISE_FACTOR (eps rho + tol Omega / 2 pi)   (tol: 0 for the exact product of
                                                         matrix exponentials, the integration's
                                                         relative tolerance otherwise),

and an instability is confirmed by the exact Floquet multipliers (:mod:`.floquet`): the growth
rate is max ln|mu| / T, T = 2 pi / Omega (Floquet theory: mu = exp(lambda T)).

The stability margin of a region where the parametric excitation feeds a mode (principal
parametric 2 w_j = k Omega, the conjugate pair locked) is ``1 - s*``, s* the factor on the
damping matrix at which the region turns unstable: 1 means the excitation consumes none of the
damping, 0 that the mode is about to grow. s* is found by root finding on the growth rate.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from ..units import TWO_PI
from .floquet import monodromy
from .system import ElasticReduction

__all__ = ['NOISE_FACTOR', 'INTEGRATION_RTOL', 'hill_noise_floor', 'exact_noise_floor',
           'floquet_growth_rate', 'onset_damping_scale']

#: Rounding allowance over machine precision of the noise floors (measured noise: 0.7 eps
#: rho for the Mathieu oscillator, 1.2 eps (rho + n Omega) for the undamped paper case).
NOISE_FACTOR = 1e3

#: Relative tolerance of the monodromy integration for a smooth stiffness.
INTEGRATION_RTOL = 1e-11

_EPS = np.finfo(float).eps


def _rho(reduction: ElasticReduction) -> float:
    """max |lambda^0|: the largest time-invariant eigenvalue magnitude [1/s] (cached on the
    reduction: the floors are asked for at every root-finding step)."""
    cache = reduction.__dict__
    if '_rho' not in cache:
        cache['_rho'] = float(np.abs(np.linalg.eigvals(reduction.state_harmonics(0)[0])).max())
    return cache['_rho']


def hill_noise_floor(reduction: ElasticReduction, n: int, omega_rad_s) -> np.ndarray:
    """Growth [1/s] below which a Hill eigenvalue's Re(lambda) is rounding noise.

    Parameters
    ----------
    reduction : ElasticReduction
        The elastic system.
    n : int
        Number of harmonics of the Hill problem.
    omega_rad_s : float or (S,) array, rad/s
        Mesh frequency Omega.

    Returns
    -------
    float or (S,) array, 1/s
        ``NOISE_FACTOR eps (rho + n Omega)``.
    """
    return NOISE_FACTOR * _EPS * (_rho(reduction) + n * np.asarray(omega_rad_s, dtype=float))


def exact_noise_floor(reduction: ElasticReduction, omega_rad_s) -> np.ndarray:
    """Growth [1/s] below which the exact Floquet growth rate is rounding or integration error.

    Parameters
    ----------
    reduction : ElasticReduction
    omega_rad_s : float or (S,) array, rad/s

    Returns
    -------
    float or (S,) array, 1/s
        ``NOISE_FACTOR (eps rho + tol Omega / 2 pi)``, tol = 0 for a piecewise-constant
        stiffness (exact product of exponentials), :data:`INTEGRATION_RTOL` otherwise.
    """
    tol = 0.0 if reduction.system.piecewise_constant else INTEGRATION_RTOL
    om = np.asarray(omega_rad_s, dtype=float)
    return NOISE_FACTOR * (_EPS * _rho(reduction) + tol * om / TWO_PI)


def floquet_growth_rate(reduction: ElasticReduction, omega_rad_s: float) -> float:
    """Largest Floquet exponent real part max ln|mu| / T [1/s] (exact monodromy).

    Parameters
    ----------
    reduction : ElasticReduction
    omega_rad_s : float, rad/s
        Mesh frequency Omega (T = 2 pi / Omega).

    Returns
    -------
    float, 1/s
        Positive: the system grows (unstable); its magnitude is the growth rate.
    """
    mu = np.linalg.eigvals(monodromy(reduction, omega_rad_s, rtol=INTEGRATION_RTOL))
    return float(np.log(np.abs(mu).max()) * omega_rad_s / TWO_PI)


def onset_damping_scale(growth, floor: float, hi: float = 1.0) -> float:
    """Damping scale s* in [0, hi] at which ``growth(s)`` crosses ``floor`` (root finding).

    Parameters
    ----------
    growth : callable
        ``s -> growth rate [1/s]`` of the system with its damping times s; decreasing in s
        near the root.
    floor : float, 1/s
        Growth below which the system counts as stable (a noise floor).
    hi : float, optional
        Upper end of the search (1: the nominal damping).

    Returns
    -------
    float
        s* (0 when even the undamped system does not grow there, ``hi`` when it grows at
        ``hi`` too).
    """
    g0, g1 = growth(0.0) - floor, growth(hi) - floor
    if g0 <= 0:
        return 0.0
    if g1 >= 0:
        return hi
    # the ends as judged above: near the noise floor a growth evaluated again can land on
    # the other side (the monodromy's eigenvalues carry rounding noise), and brentq would
    # then find no sign change (seen: 5-7 in 40 builds of the damped Mathieu map)
    ends = {0.0: g0, float(hi): g1}
    return float(brentq(lambda s: ends[s] if s in ends else growth(s) - floor, 0.0, hi,
                        xtol=1e-6, rtol=1e-8))
