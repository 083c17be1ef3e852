"""Speed trend over a sliding window of timestamped mesh-frequency samples.

A Theil-Sen fit (median of pairwise slopes; :func:`theil_sen`, the estimate and the Sen (1968)
interval of ``scipy.stats.theilslopes``, 0.6 ms instead of 1.4-2 ms for 200 points here) gives
d(Omega)/dt and the smoothed Omega at the newest time. It tolerates irregular sample times and
up to ~29 % outliers (so one glitch in a window changes nothing), and its slope confidence
interval gives the uncertainty. Duplicate timestamps keep the newest value; samples older than
the window or older than the newest sample by more than the window are dropped.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtri

from ..errors import SettingsError

__all__ = ['Trend', 'SpeedTrend', 'theil_sen']

_Z95 = float(-ndtri(0.025))                  # two-sided 95 %: 1.95996...
_PAIRS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


@dataclass(frozen=True)
class Trend:
    """The speed trend at one time.

    Parameters
    ----------
    t_s : float
        Time of the estimate (the newest sample) [s].
    omega_rad_s : float
        Fitted Omega at ``t_s`` [rad/s].
    rate_rad_s2 : float
        d Omega / dt [rad/s^2].
    rate_sigma_rad_s2 : float
        Standard uncertainty of the rate (from the 95 % interval) [rad/s^2].
    samples : int
        Points in the window.
    span_s : float
        Time covered by the window [s].
    """

    t_s: float
    omega_rad_s: float
    rate_rad_s2: float
    rate_sigma_rad_s2: float
    samples: int
    span_s: float

    @property
    def steady(self) -> bool:
        """No significant trend: |rate| below twice its uncertainty."""
        return abs(self.rate_rad_s2) <= 2.0 * self.rate_sigma_rad_s2


class SpeedTrend:
    """Sliding-window robust trend estimator (Theil-Sen).

    Parameters
    ----------
    window_s : float
        Time span of the window [s].
    max_samples : int
        Bound on the points kept (the oldest go first); bounds the O(m^2) Theil-Sen cost.
    min_samples : int
        Below this many points no rate is given.
    """

    def __init__(self, window_s: float = 5.0, max_samples: int = 200, min_samples: int = 5):
        if not window_s > 0:
            raise SettingsError(f'window_s = {window_s}: must be positive')
        if max_samples < 3 or min_samples < 3 or min_samples > max_samples:
            raise SettingsError('need 3 <= min_samples <= max_samples')
        self.window_s = float(window_s)
        self.max_samples = int(max_samples)
        self.min_samples = int(min_samples)
        self._t: deque = deque()
        self._w: deque = deque()

    def __len__(self):
        return len(self._t)

    def clear(self):
        self._t.clear()
        self._w.clear()

    def add(self, t_s: float, omega_rad_s: float) -> bool:
        """Insert a sample (any time order). Returns False if it was not used."""
        t, w = float(t_s), float(omega_rad_s)
        if not (np.isfinite(t) and np.isfinite(w)):
            return False
        if self._t and t < self._t[-1] - self.window_s:
            return False                                  # too old to matter
        if self._t and t <= self._t[-1]:
            ts = list(self._t)
            i = int(np.searchsorted(ts, t))
            if i < len(ts) and ts[i] == t:                # duplicate time: newest value wins
                self._w[i] = w
                return True
            self._t.insert(i, t)
            self._w.insert(i, w)
        else:
            self._t.append(t)
            self._w.append(w)
        newest = self._t[-1]
        while self._t and (self._t[0] < newest - self.window_s
                           or len(self._t) > self.max_samples):
            self._t.popleft()
            self._w.popleft()
        return True

    def estimate(self) -> Trend | None:
        """Robust fit over the window, or None with fewer than ``min_samples`` points."""
        m = len(self._t)
        if m == 0:
            return None
        t = np.fromiter(self._t, float, m)
        w = np.fromiter(self._w, float, m)
        if m < self.min_samples or t[-1] - t[0] <= 0:
            return Trend(t[-1], float(np.median(w)), 0.0, float('inf'), m, float(t[-1] - t[0]))
        t0 = t[-1]
        x = t - t0
        slope, lo, hi = theil_sen(x, w)
        icpt = float(np.median(w - slope * x))      # robust level at the newest time
        sigma = max((hi - lo) / (2 * 1.96), 0.0)
        if not np.isfinite(sigma):
            sigma = float('inf')
        return Trend(float(t0), float(icpt), float(slope), float(sigma), m, float(t[-1] - t[0]))


def _pairs(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs i < j of ``m`` points (cached: the window size repeats)."""
    if m not in _PAIRS:
        if len(_PAIRS) > 64:
            _PAIRS.clear()
        _PAIRS[m] = np.triu_indices(m, 1)
    return _PAIRS[m]


def _tie_term(v: np.ndarray) -> float:
    """sum k (k - 1) (2k + 5) over the groups of k equal values (Sen 1968, eq. 2.6)."""
    _, k = np.unique(v, return_counts=True)
    k = k[k > 1].astype(float)
    return float(np.sum(k * (k - 1) * (2 * k + 5)))


def theil_sen(x_s: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Theil-Sen slope of ``y`` over strictly increasing ``x_s`` and its 95 % interval.

    The same numbers as ``scipy.stats.theilslopes(y, x_s, alpha=0.95)`` (slope, low, high):
    the median of the pairwise slopes and the order statistics of Sen (1968), eq. 2.6, with the
    tie corrections; found by partial sorting instead of a full sort.

    Parameters
    ----------
    x_s : ndarray, shape (m,)
        Strictly increasing sample times [s] (the trend keeps them unique and sorted).
    y : ndarray, shape (m,)

    Returns
    -------
    slope, low, high : float
        Median slope and the interval bounds [y units per s].
    """
    m = len(x_s)
    if m < 2 or not np.all(np.diff(x_s) > 0):
        raise ValueError('theil_sen: x_s must be strictly increasing with at least 2 points')
    i, j = _pairs(m)
    slopes = (y[j] - y[i]) / (x_s[j] - x_s[i])
    nt = len(slopes)
    sigsq = (m * (m - 1) * (2 * m + 5) - _tie_term(y)) / 18.0   # no ties in x_s
    sigma = np.sqrt(max(sigsq, 0.0))
    hi_i = min(int(np.round((nt + _Z95 * sigma) / 2.0)), nt - 1)
    lo_i = max(int(np.round((nt - _Z95 * sigma) / 2.0)) - 1, 0)
    mid = [(nt - 1) // 2, nt // 2]
    part = np.partition(slopes, sorted({lo_i, hi_i, *mid}))
    return (float(0.5 * (part[mid[0]] + part[mid[1]])), float(part[lo_i]), float(part[hi_i]))
