"""Speed trend over a sliding window of timestamped mesh-frequency samples.

A robust straight-line fit gives d(Omega)/dt, its uncertainty and the smoothed Omega at the
newest time. Two estimators (``pairs``), both kept up to date sample by sample:

- ``all`` (the default): the Theil-Sen estimate, the median of all m (m - 1) / 2 pairwise
  slopes, with the Sen (1968) interval: the numbers of ``scipy.stats.theilslopes``
  (:func:`theil_sen`). An estimate reads four order statistics (the two middle slopes and the
  interval bounds, ~1 900 ranks apart at m = 200), so only a band of the slopes around them
  is kept sorted, with a count of those below it: a new sample's m - 1 slopes and the oldest
  point's are counted or merged in one compiled pass (:func:`_band_sync`), and when the
  statistics drift out of the band it is moved after them by a pass over the pairs that
  sorts only the slopes it gains (:func:`_band_shift`). At m = 200 that is ~4 300 of the
  19 900 slopes; partially sorting all of them would take 0.6 ms. Tolerates ~29 % outliers.
- ``disjoint``: Theil's (1950) abbreviated method, the median of the slopes of the pairs
  (i, i + L), L = m // 2. The pairs share no point (one at most for odd m), so their slopes
  are independent for independent errors and the sign-test interval of a median is the
  rate's 95 % interval (:func:`median_interval`); a sample adds one slope and removes one
  (O(log m)). Each point is in at most two of the ~m/2 slopes: up to ~25 % outliers leave the
  median among good ones. Its interval is ~1.7x wider than Theil-Sen's on the same data.

Either way the level is the median of the residuals at the newest time, so one glitch in a
window changes nothing. The estimate tolerates irregular sample times. Duplicate timestamps
keep the newest value; samples older than the window or older than the newest sample by more
than the window are dropped.
"""
from __future__ import annotations

import math
from bisect import bisect_left, insort
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.special import ndtri

from ..errors import SettingsError

__all__ = ['TREND_PAIRS', 'Trend', 'SpeedTrend', 'theil_sen', 'sen_interval', 'median_interval']

#: the trend estimators (see the module docstring): Theil's disjoint pairs, all pairs
TREND_PAIRS = ('disjoint', 'all')

_Z95 = float(-ndtri(0.025))                  # two-sided 95 %: 1.95996...
#: the slope band reaches 1/BAND_MARGIN_DIV of the pairs beyond the interval's order
#: statistics on either side: at m = 200, ~4 300 of the 19 900 slopes, moved about once per
#: 20 estimates on the demo bag (8 and 32 were measured slower in all)
BAND_MARGIN_DIV = 16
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
    """Sliding-window robust trend estimator (Theil-Sen, or Theil's disjoint pairs).

    Parameters
    ----------
    window_s : float
        Time span of the window [s].
    max_samples : int
        Bound on the points kept (the oldest go first).
    min_samples : int
        Below this many points no rate is given.
    pairs : {'all', 'disjoint'}
        The estimator (module docstring).
    """

    def __init__(self, window_s: float = 5.0, max_samples: int = 200, min_samples: int = 5,
                 pairs: str = 'all'):
        if not window_s > 0:
            raise SettingsError(f'window_s = {window_s}: must be positive')
        if max_samples < 3 or min_samples < 3 or min_samples > max_samples:
            raise SettingsError('need 3 <= min_samples <= max_samples')
        self.window_s = float(window_s)
        self.max_samples = int(max_samples)
        self.min_samples = int(min_samples)
        # the window is _tb[_s:_e] (times, increasing) and _wb[_s:_e]: views, no copies
        cap = 4 * self.max_samples + 8
        self._tb, self._wb = np.empty(cap), np.empty(cap)
        self._s = self._e = 0
        self._lag = 0                 # L of the pairs in _slopes (0: to be rebuilt)
        self._slopes: list = []       # sorted slopes of the pairs (i, i + L)
        # all pairs: the sorted slopes v with a <= v < b (None: rebuild), how many are < a,
        # (a, b), and the buffer range [s, e) whose pairs they count
        self._band: np.ndarray | None = None
        self._below, self._ab, self._band_at = 0, (-math.inf, math.inf), (0, 0)
        self.band_builds = 0          # how often the slope band was built from scratch
        self.band_shifts = 0          # and moved (or trimmed) after the statistics
        self._band_floor = 0          # a band that ties keep too wide after a move: only
        #                               twice its size is too wide then (0: none)
        self._pairs = 'all'
        self.pairs = pairs            # checked there
        self.refused = ''             # why the last refused sample was not used

    def __len__(self):
        return self._e - self._s

    @property
    def pairs(self) -> str:
        """The estimator; a change drops the other's slopes (rebuilt at the next estimate)."""
        return self._pairs

    @pairs.setter
    def pairs(self, value: str):
        if value not in TREND_PAIRS:
            raise SettingsError(f'trend pairs = {value!r}: expected one of '
                                f'{", ".join(TREND_PAIRS)}')
        if value != self._pairs:
            self._pairs, self._lag, self._band = value, 0, None

    def clear(self):
        self._s = self._e = 0
        self._lag = 0
        self._band = None

    def add(self, t_s: float, omega_rad_s: float) -> bool:
        """Insert a sample (any time order). Returns False if it was not used; ``refused``
        then says why (``not finite``, ``too old``, ``duplicate time, other value``).

        A second sample at a time already in the window is not used: with the same value it
        adds nothing, with another value one of the two is false and the first one stays
        (a copy published later at a recorded time cannot overwrite what was measured)."""
        t, w = float(t_s), float(omega_rad_s)
        if not (math.isfinite(t) and math.isfinite(w)):
            return self._refuse('not finite')
        s, e = self._s, self._e
        last = self._tb[e - 1] if e > s else -math.inf
        if t < last - self.window_s:
            return self._refuse('too old')                # too old to matter
        if t <= last:
            i = s + int(np.searchsorted(self._tb[s:e], t))
            if i < e and self._tb[i] == t:
                return self._refuse('duplicate time' if self._wb[i] == w
                                    else 'duplicate time, other value')
            self._lag, self._band = 0, None               # rare: rebuild the pairs
            self._put(np.insert(self._tb[s:e], i - s, t), np.insert(self._wb[s:e], i - s, w))
        else:
            if e == len(self._tb):
                self._sync_band()                         # its range refers to the buffer
                self._put(self._tb[s:e].copy(), self._wb[s:e].copy())
                if self._band is not None:
                    self._band_at = (0, e - s)
            self._tb[self._e], self._wb[self._e] = t, w
            self._e += 1
        self._drop_old()
        return True

    def _refuse(self, why: str) -> bool:
        self.refused = why
        return False

    def _put(self, t: np.ndarray, w: np.ndarray):
        """The window's points, at the front of the buffers."""
        n = len(t)
        self._tb[:n], self._wb[:n] = t, w
        self._s, self._e = 0, n

    def _drop_old(self):
        """Drop the points out of the window, keeping the disjoint-pair slopes up to date
        when their lag does not change (else they are rebuilt at the next estimate)."""
        tb, wb, s = self._tb, self._wb, self._s
        n = self._e - s
        newest = tb[self._e - 1]
        p = 0
        while p < n and (tb[s + p] < newest - self.window_s or n - p > self.max_samples):
            p += 1
        if self.pairs == 'all':                    # merged into the slopes when estimated
            self._s += p
            return
        lag, a = self._lag, n - 1            # a: the newest point, appended after the pairs
        # the slopes held the pairs (k, k + L) of points 0..a-1: a - L of them
        if lag and (n - p) // 2 == lag and len(self._slopes) == max(a - lag, 0):
            if a - lag >= 0:
                insort(self._slopes, _slope(tb, wb, s + a - lag, s + a))
            for i in range(p):
                if i + lag <= a and not _remove(self._slopes,
                                                _slope(tb, wb, s + i, s + i + lag)):
                    self._lag = 0
                    break
        else:
            self._lag = 0
        self._s += p

    def _sync_band(self):
        """Bring the slope band to the window: the pairs of the points dropped since out, those
        of the points appended since in, counted below the band or merged into it (one
        compiled pass). The slopes are recomputed exactly as stored, so removal finds them;
        anything unexpected leaves the band to be rebuilt."""
        B, (s0, e0), s, e = self._band, self._band_at, self._s, self._e
        if B is None or (s0, e0) == (s, e):
            return
        if s < s0 or e < e0 or s > e0:
            self._band = None
            return
        a, b = self._ab
        out, below, ok = _band_sync(B, self._below, a, b, self._tb, self._wb, s0, e0, s, e)
        self._band, self._below, self._band_at = (out if ok else None), below, (s, e)

    def _sen_slopes(self, m: int, ties: float) -> tuple[float, float, float]:
        """The Theil-Sen slope and interval of the window from the slope band, moved after
        the statistics' ranks when it no longer holds them (built afresh if that fails)."""
        self._sync_band()
        nt = m * (m - 1) // 2
        lo_i, hi_i, mid = _sen_ranks(nt, m, ties)
        B, below = self._band, self._below
        margin = max(nt // BAND_MARGIN_DIV, 16)
        r_lo, r_hi = max(lo_i - margin, 0), min(hi_i + margin, nt - 1)
        width = r_hi - r_lo + 1
        missed = B is None or below > lo_i or hi_i >= below + len(B)      # a statistic left
        moved = missed or len(B) > 2 * max(width, self._band_floor)
        if B is not None and moved:
            # a statistic left the band, or it grew twice too wide (the window filling)
            a, b = self._ab
            B, below, a, b, ok = _band_shift(B, below, a, b, self._tb, self._wb, self._s,
                                             self._e, r_lo, r_hi)
            self._band, self._below, self._ab = (B if ok else None), below, (a, b)
            self.band_shifts += ok
        if self._band is None:
            B, below, a, b = _band_build(self._tb, self._wb, self._s, self._e, r_lo, r_hi)
            self._band, self._below, self._ab = B, below, (a, b)
            self._band_at = (self._s, self._e)
            self.band_builds += 1
        if moved:                   # a trim that ties kept too wide: not again till it doubles
            self._band_floor = len(B) if not missed and len(B) > 2 * width else 0
        return (float(0.5 * (B[mid[0] - below] + B[mid[1] - below])), float(B[lo_i - below]),
                float(B[hi_i - below]))

    def _rebuild(self, m: int):
        lag, s = m // 2, self._s
        t, w = self._tb[s:s + m], self._wb[s:s + m]
        self._slopes = sorted(((w[lag:] - w[:m - lag]) / (t[lag:] - t[:m - lag])).tolist())
        self._lag = lag

    def estimate(self) -> Trend | None:
        """Robust fit over the window, or None with fewer than ``min_samples`` points."""
        m = len(self)
        if m == 0:
            return None
        t, w = self._tb[self._s:self._e], self._wb[self._s:self._e]
        t0, span = float(t[-1]), float(t[-1] - t[0])
        if m < self.min_samples or span <= 0:
            return Trend(t0, _median(w), 0.0, math.inf, m, span)
        if self.pairs == 'all':
            slope, lo, hi = self._sen_slopes(m, _tie_term(w))
        else:
            if self._lag != m // 2 or len(self._slopes) != m - m // 2:
                self._rebuild(m)
            slope, lo, hi = median_interval(self._slopes)
        icpt = _level(t, w, t0, slope)             # robust level at the newest time
        sigma = max((hi - lo) / (2 * 1.96), 0.0)
        if not math.isfinite(sigma):
            sigma = math.inf
        return Trend(t0, icpt, slope, sigma, m, span)


def _slope(tb, wb, i: int, j: int) -> float:
    return float((wb[j] - wb[i]) / (tb[j] - tb[i]))


def _remove(sorted_list: list, value: float) -> bool:
    """Remove one ``value`` from a sorted list; False if it is not there."""
    i = bisect_left(sorted_list, value)
    if i < len(sorted_list) and sorted_list[i] == value:
        del sorted_list[i]
        return True
    return False


def _median(a: np.ndarray) -> float:
    """Median by partial sorting (np.median's wrappers cost more than the work here)."""
    m = len(a)
    h = m // 2
    if m % 2:
        return float(np.partition(a, h)[h])
    part = np.partition(a, (h - 1, h))
    return float(0.5 * (part[h - 1] + part[h]))


def median_interval(sorted_values) -> tuple[float, float, float]:
    """Median of ``N`` sorted independent values and its distribution-free 95 % interval.

    The interval is [v_(k), v_(N + 1 - k)] (order statistics, 1-based) with
    k = floor((N + 1) / 2 - z sqrt(N) / 2), z = 1.96: the sign-test interval of a median
    (the normal approximation of its binomial count), clamped to the extremes.

    Parameters
    ----------
    sorted_values : sequence of float, length N >= 1

    Returns
    -------
    median, low, high : float
    """
    v = sorted_values
    n = len(v)
    med = 0.5 * (v[(n - 1) // 2] + v[n // 2])
    k = max(math.floor((n + 1) / 2.0 - _Z95 * math.sqrt(n) / 2.0), 1)
    return float(med), float(v[k - 1]), float(v[n - k])


def _pairs(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs i < j of ``m`` points (cached: the window size repeats)."""
    if m not in _PAIRS:
        if len(_PAIRS) > 64:
            _PAIRS.clear()
        _PAIRS[m] = np.triu_indices(m, 1)
    return _PAIRS[m]


def _tie_term(v: np.ndarray) -> float:
    """sum k (k - 1) (2k + 5) over the groups of k equal values (Sen 1968, eq. 2.6)."""
    return float(_tie_sum(v))


@njit(cache=True)
def _tie_sum(v):  # pragma: no cover - compiled
    v = np.sort(v)                # compiled with the sum: one call per estimate
    total, k = 0.0, 1.0
    for i in range(1, v.size + 1):
        if i < v.size and v[i] == v[i - 1]:
            k += 1.0
            continue
        if k > 1.0:
            total += k * (k - 1.0) * (2.0 * k + 5.0)
        k = 1.0
    return total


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
    return sen_interval(slopes, m, _tie_term(y), partial=True)


def sen_interval(slopes: np.ndarray, m: int, ties: float, partial: bool = False
                 ) -> tuple[float, float, float]:
    """The median of the ``m (m - 1) / 2`` pairwise slopes of ``m`` points and the Sen
    (1968, eq. 2.6) 95 % interval, from the order statistics.

    Parameters
    ----------
    slopes : ndarray, shape (m (m - 1) / 2,)
        Sorted, or in any order with ``partial`` (then found by partial sorting).
    m : int
    ties : float
        The tie term of the values (:func:`_tie_term`; no ties in the times).
    """
    nt = len(slopes)
    lo_i, hi_i, mid = _sen_ranks(nt, m, ties)
    part = np.partition(slopes, sorted({lo_i, hi_i, *mid})) if partial else slopes
    return (float(0.5 * (part[mid[0]] + part[mid[1]])), float(part[lo_i]), float(part[hi_i]))


def _sen_ranks(nt: int, m: int, ties: float) -> tuple[int, int, tuple[int, int]]:
    """0-based ranks among the ``nt`` sorted slopes of ``m`` points of the Sen (1968, eq. 2.6)
    interval bounds and of the two middle slopes (the median is their mean)."""
    sigsq = (m * (m - 1) * (2 * m + 5) - ties) / 18.0
    sigma = math.sqrt(max(sigsq, 0.0))
    hi_i = min(int(round((nt + _Z95 * sigma) / 2.0)), nt - 1)
    lo_i = max(int(round((nt - _Z95 * sigma) / 2.0)) - 1, 0)
    return lo_i, hi_i, ((nt - 1) // 2, nt // 2)


@njit(cache=True)
def _level(t, w, t0, slope):  # pragma: no cover - compiled
    """Median of the residuals ``w - slope (t - t0)``: the robust level at ``t0``."""
    r = np.empty(w.size)
    for i in range(w.size):
        r[i] = w[i] - slope * (t[i] - t0)         # relative times: epoch times are ~1e9 s
    return np.median(r)


@njit(cache=True, inline='always')
def _pair_slope(tb, wb, i, k):  # pragma: no cover - compiled
    """The slope of the points i < k: the one expression every kernel uses, so that a slope
    computed again to be removed equals, bit for bit, the one stored."""
    return (wb[k] - wb[i]) / (tb[k] - tb[i])


@njit(cache=True)
def _band_build(tb, wb, s, e, r_lo, r_hi):  # pragma: no cover - compiled
    """All pairwise slopes of the points [s, e), sorted, and the band of them that holds the
    ranks [r_lo, r_hi]: (band, count below it, a, b), the band being every slope v with
    a <= v < b (-inf and inf at the ends), so that equal slopes are never split."""
    m = e - s
    S = np.empty(m * (m - 1) // 2)
    o = 0
    for i in range(s, e):                       # the pair order of _band_sync
        for k in range(i + 1, e):
            S[o] = _pair_slope(tb, wb, i, k)
            o += 1
    S.sort()
    a = S[r_lo] if r_lo > 0 else -np.inf
    below = np.searchsorted(S, a) if r_lo > 0 else 0
    top = np.searchsorted(S, S[r_hi], side='right')
    b = S[top] if top < S.size else np.inf
    return S[below:top].copy(), below, a, b


@njit(cache=True)
def _band_shift(B, below, a, b, tb, wb, s, e, r_lo, r_hi):  # pragma: no cover - compiled
    """The band ``B`` (slopes in [a, b), ``below`` of them under a) of the points [s, e)
    moved to hold the ranks [r_lo, r_hi]: on a side that lacks ranks, a pass over the pairs
    gathers the slopes of a range beyond the band guessed from its density at that edge (a
    second pass takes the whole side if the guess falls short); only those are sorted. A side
    with ranks to spare is trimmed, equal slopes kept together. Returns (band, below, a, b,
    ok); not ok (fewer than 2 slopes in the band, a jump past the whole band, or counts that
    do not add up): build it afresh. b = inf is a band open at the top (it holds inf slopes)."""
    nb = B.size
    n_up = (e - s) * (e - s - 1) // 2 - below - nb
    if n_up < 0 or nb < 2 or r_lo >= below + nb or r_hi < below:
        return B, below, a, b, False
    need_lo, need_hi = below - r_lo, r_hi - below - nb + 1      # ranks missing per side
    for wide in range(2):                       # a guessed range, then the whole side
        ga, gb = a, b
        if need_lo > 0:
            q = min(need_lo, nb - 1)
            ga = a - 1.5 * (B[q] - B[0]) * need_lo / q if wide == 0 and r_lo > 0 else -np.inf
            if not ga < a:                      # no spread at the edge to go by
                ga = -np.inf
        if need_hi > 0:
            q = min(need_hi, nb - 1)
            gb = b + 1.5 * (B[nb - 1] - B[nb - 1 - q]) * need_hi / q if wide == 0 else np.inf
            if not gb > b:
                gb = np.inf
        if need_lo <= 0 and need_hi <= 0:       # nothing to gather: trimming only
            ext_lo, ext_hi = B[:0], B[:0]
            break
        ext_lo, ext_hi, n_lo, n_hi = _gather(tb, wb, s, e, ga, a, b, gb, below, n_up)
        if n_lo != below or n_hi != n_up:
            return B, below, a, b, False
        if ext_lo.size >= need_lo and ext_hi.size >= need_hi:
            break
    k0, top = 0, nb
    if need_lo > 0:
        a2, below2 = ga, below - ext_lo.size
    else:                                       # trim the bottom, keeping ties together
        k0 = r_lo - below
        while k0 > 0 and B[k0 - 1] == B[k0]:
            k0 -= 1
        a2, below2 = (B[k0] if k0 > 0 else a), below + k0
    if need_hi > 0:
        b2 = gb
    else:                                       # trim the top, keeping ties together
        top = np.searchsorted(B, B[r_hi - below], side='right')
        b2 = B[top] if top < nb else b
    return np.concatenate((ext_lo, B[k0:top], ext_hi)), below2, a2, b2, True


@njit(cache=True)
def _gather(tb, wb, s, e, ga, a, b, gb, n_lo_max, n_hi_max):  # pragma: no cover - compiled
    """The slopes of the points [s, e) in [ga, a) and in [b, gb), sorted, and the counts of
    all slopes below a and from b up (a check on the band's bookkeeping)."""
    lo, hi = np.empty(n_lo_max), np.empty(n_hi_max)
    nl = nh = c_lo = c_hi = 0
    for i in range(s, e):
        for k in range(i + 1, e):
            v = _pair_slope(tb, wb, i, k)
            if v < a:
                c_lo += 1
                if v >= ga and nl < n_lo_max:
                    lo[nl] = v
                    nl += 1
            elif v >= b and b < np.inf:
                c_hi += 1
                if v < gb and nh < n_hi_max:
                    hi[nh] = v
                    nh += 1
    return np.sort(lo[:nl]), np.sort(hi[:nh]), c_lo, c_hi


@njit(cache=True)
def _band_sync(B, below, a, b, tb, wb, s0, e0, s, e):  # pragma: no cover - compiled
    """The band ``B`` of the slopes in [a, b) of the points [s0, e0) and the count below it,
    brought to the points [s, e): the pairs of the points dropped since out, those of the
    points appended since in. Returns (band, below, ok); ok is False if a slope to remove is
    not in the band (then it is rebuilt)."""
    nr = 0
    for i in range(s0, s):
        nr += e0 - i - 1
    nn = 0
    for j in range(e0, e):
        nn += j - s
    rem, new = np.empty(nr), np.empty(nn)
    r = q = 0
    for i in range(s0, s):                      # computed exactly as stored: found again
        for k in range(i + 1, e0):
            v = _pair_slope(tb, wb, i, k)
            if v < a:
                below -= 1
            elif v < b or b == np.inf:
                rem[r] = v
                r += 1
    for j in range(e0, e):
        for i in range(s, j):
            v = _pair_slope(tb, wb, i, j)
            if v < a:
                below += 1
            elif v < b or b == np.inf:
                new[q] = v
                q += 1
    out, ok = _merge(B, np.sort(rem[:r]), np.sort(new[:q]))
    return out, below, ok and below >= 0


@njit(cache=True)
def _merge(S, rem, new):  # pragma: no cover - compiled
    """The sorted slopes ``S`` without the sorted values ``rem`` and with the sorted values
    ``new``: (merged, ok); ok is False (and merged empty) if a value of ``rem`` is not there.
    The changes are found by binary search from the last one and the runs between them copied
    whole, instead of a compare per element."""
    out = np.empty(S.size + new.size)          # room even if a value to remove is missing
    i = o = j = k = 0
    while j < rem.size or k < new.size:
        take_new = k < new.size and (j >= rem.size or new[k] < rem[j])
        v = new[k] if take_new else rem[j]
        p = i + np.searchsorted(S[i:], v)           # the first slope >= v from here
        n = p - i
        out[o:o + n] = S[i:p]
        o += n
        if take_new:
            out[o] = v
            o += 1
            k += 1
            i = p
        else:
            if p >= S.size or S[p] != v:
                return out[:0], False           # a value to remove is not there
            i = p + 1
            j += 1
    n = S.size - i
    out[o:o + n] = S[i:]
    return out[:o + n], True
