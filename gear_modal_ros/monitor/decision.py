"""The predictor's state machine as a compiled kernel over evaluation rows (no files, no ROS).

:class:`ZoneTable` lays out, per elastic mode, the zones that can warn (their edges, kind,
stability margin, whether they are monitored) as arrays; :func:`decide_rows` runs the graded
states with their hysteresis (:mod:`.prediction`'s rules: alarm band set within one deadband,
cleared two out; NF hysteresis; escalate at once, de-escalate after ``clear_s``) for a run of
evaluations at once, in order, and leaves per row and mode the levels and the deciding zone,
per row and zone the margin, time to entry, level and inside flag. The predictor builds its
:class:`~.prediction.ModeState` objects from these only where they are needed, so one
evaluation costs a few microseconds instead of a Python loop over the zones.
"""
from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ['ZoneTable', 'decide_rows', 'load_kernels', 'margin_entry', 'ZONE_COLS',
           'ROW_FIELDS', 'MODE_FIELDS', 'ZONE_FIELDS']

#: kind codes of the kernel
_KINDS = {'instability': 0, 'principal': 1, 'parametric': 2}
_OTHER = 3
#: columns of the zone table, of a row, of a mode's and a zone's result
ZONE_COLS = ('mode_row', 'lo', 'hi', 'kind', 'margin', 'monitored')
ROW_FIELDS = ('t_s', 'omega_rad_s', 'rate_rad_s2', 'steady', 'few', 'stale')
MODE_FIELDS = ('raw', 'level', 'best', 'best_level')
ZONE_FIELDS = ('margin', 'tte', 'level', 'inside', 'informational')


class ZoneTable:
    """The zones that can warn, per mode, as kernel arrays.

    Parameters
    ----------
    zone_map : ZoneMap
    modes : list of int
        The elastic modes decided on (their rows, in this order).
    relevant : dict
        mode -> [(index in the map, Zone, monitored)] in the map's order (the predictor's
        :meth:`~.prediction.ResonancePredictor._relevant_zones`).

    Attributes
    ----------
    zones : list of Zone
        Row z of the table.
    index : ndarray, shape (nz,)
        Each row's index in the map.
    table : ndarray, shape (nz, 6)
        :data:`ZONE_COLS`.
    parametric : list of int
        The rows of parametric zones (NF decides their level inside).
    """

    def __init__(self, zone_map, modes: list, relevant: dict):
        rows = [(r, zi, z, mon) for r, m in enumerate(modes) for zi, z, mon in relevant[m]]
        self.modes = list(modes)
        self.zones = [z for _, _, z, _ in rows]
        self.index = np.array([zi for _, zi, _, _ in rows], np.int64)
        self.table = np.array([(r, z.omega_lo_rad_s, z.omega_hi_rad_s,
                                _KINDS.get(z.kind, _OTHER), z.margin, float(mon))
                               for r, _, z, mon in rows], float).reshape(-1, len(ZONE_COLS))
        self.parametric = [i for i, z in enumerate(self.zones) if z.kind == 'parametric']
        self.zone_map = zone_map
        # each mode's rows: [start, stop) (the rows are grouped by mode)
        starts = np.searchsorted(self.table[:, 0], np.arange(len(self.modes) + 1))
        self.mode_rows = [(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:])]

    def __len__(self):
        return len(self.zones)

    def nf_inside(self, omega_rad_s: float) -> np.ndarray:
        """NF of each parametric zone Omega is inside (the map's :meth:`zone_nf`), else NaN:
        one row of :func:`decide_rows`' ``nf``, shape (1, nz)."""
        nf = np.full((1, len(self.zones)), np.nan)
        for i in self.parametric:
            z = self.zones[i]
            if z.omega_lo_rad_s <= omega_rad_s <= z.omega_hi_rad_s:
                nf[0, i] = self.zone_map.zone_nf(z, omega_rad_s)
        return nf


@njit(cache=True)
def _zone_level(kind, zmargin, inside, near, tte, nf_now, was_error, nf_error, nf_hyst,
                horizon_s):  # pragma: no cover - compiled
    """One zone's level: WARN at its edge (within the alarm band) or when entry is due within
    the horizon; inside, ERROR for an instability, an unstable principal region or NF below
    nf_error (nf_error * nf_hysteresis once in ERROR), else WARN (kind codes: _KINDS)."""
    if near and not inside:
        return 1                                       # at the edge: within the deadband
    if inside:
        if kind == 0 or (kind == 1 and zmargin <= 0):
            return 2
        limit = nf_error * (nf_hyst if was_error else 1.0)
        if kind == 2 and nf_now < limit:
            return 2
        return 1
    return 1 if tte <= horizon_s else 0


@njit(cache=True)
def margin_entry(lo, hi, om, rate, steady):  # pragma: no cover - compiled
    """(signed margin, time to entry, inside) of Omega ``om`` to the zone [lo, hi]
    (:func:`~.prediction.margin_and_entry`)."""
    if lo <= om <= hi:
        return -min(om - lo, hi - om), 0.0, True
    if om < lo:
        margin = lo - om
        tte = margin / rate if (rate > 0 and not steady) else np.inf
    else:
        margin = om - hi
        tte = margin / -rate if (rate < 0 and not steady) else np.inf
    return margin, tte, False


@njit(cache=True)
def decide_rows(table, params, rows, nf, near, mstate, out_m, out_z):  # pragma: no cover
    """The state machine over ``rows`` (R, 6: :data:`ROW_FIELDS`), in order.

    ``params`` = [deadband rad/s, deadband fraction, nf_error, nf_hysteresis, horizon_s,
    clear_s, monitored min, monitored max]; ``nf`` (R, nz): NF inside parametric zones (NaN
    elsewhere); state carried from row to row and call to call: ``near`` (nz,) the alarm
    bands, ``mstate`` (modes, 2) each mode's level (-1: none yet) and the time its lower
    level began (NaN: none). Results: ``out_m`` (R, modes, 4: :data:`MODE_FIELDS`; best -1:
    no zone), ``out_z`` (R, nz, 5: :data:`ZONE_FIELDS`)."""
    nz, nm = table.shape[0], mstate.shape[0]
    dead_abs, dead_frac, nf_error, nf_hyst, horizon, clear_s, mlo, mhi = (
        params[0], params[1], params[2], params[3], params[4], params[5], params[6], params[7])
    for r in range(rows.shape[0]):
        t, om, rate = rows[r, 0], rows[r, 1], rows[r, 2]
        steady, few, stale = rows[r, 3] != 0, rows[r, 4] != 0, rows[r, 5] != 0
        if stale:
            for m in range(nm):
                mstate[m, 0], mstate[m, 1] = 3, np.nan
                out_m[r, m, 0], out_m[r, m, 1], out_m[r, m, 2], out_m[r, m, 3] = 3, 3, -1, 3
            continue
        in_range = om <= mhi and om >= mlo
        deadband = max(dead_abs, dead_frac * om)
        for m in range(nm):
            out_m[r, m, 2], out_m[r, m, 3] = -1, 0
        best_key = np.full((nm, 3), -np.inf)
        for z in range(nz):
            m = int(table[z, 0])
            margin, tte, inside = margin_entry(table[z, 1], table[z, 2], om, rate, steady)
            is_near = margin <= (2.0 if near[z] else 1.0) * deadband
            near[z] = 1 if is_near else 0
            lev = _zone_level(int(table[z, 3]), table[z, 4], inside, is_near, tte, nf[r, z],
                              mstate[m, 0] == 2, nf_error, nf_hyst, horizon)
            informational = not (in_range and table[z, 5] != 0)
            out_z[r, z, 0], out_z[r, z, 1], out_z[r, z, 2] = margin, tte, lev
            out_z[r, z, 3], out_z[r, z, 4] = inside, informational
            if informational:
                lev = 0
            # (level, -tte, -margin), the first zone winning a tie
            k0, k1, k2 = best_key[m, 0], best_key[m, 1], best_key[m, 2]
            if out_m[r, m, 2] < 0 or (lev > k0 or (lev == k0 and (
                    -tte > k1 or (-tte == k1 and -margin > k2)))):
                best_key[m, 0], best_key[m, 1], best_key[m, 2] = lev, -tte, -margin
                out_m[r, m, 2], out_m[r, m, 3] = z, lev
        for m in range(nm):
            raw = out_m[r, m, 3] if out_m[r, m, 2] >= 0 else 0
            if few:                                    # too few samples to reject a glitch
                raw = min(raw, 1)
            out_m[r, m, 0] = raw
            out_m[r, m, 1] = _filtered(mstate, m, raw, t, clear_s)


@njit(cache=True)
def _filtered(mstate, m, raw, t, clear_s):  # pragma: no cover - compiled
    """Escalate at once; de-escalate only after the lower level held for ``clear_s``."""
    cur = mstate[m, 0]
    if cur < 0 or cur == 3 or raw >= cur:
        mstate[m, 0], mstate[m, 1] = raw, np.nan
        return raw
    if np.isnan(mstate[m, 1]):
        mstate[m, 1] = t
    if t - mstate[m, 1] >= clear_s:
        mstate[m, 0], mstate[m, 1] = raw, np.nan
        return raw
    return cur


_LOADED = []


def load_kernels() -> None:
    """Compile (first run: ~2.5 s) or load from numba's cache (~0.3 s) the kernel, the speed
    trend's and the zone map's, once per process: the predictor calls this when it is made, so
    no evaluation on the sample path waits for a compile (a test checks that a run compiles
    nothing more)."""
    if _LOADED:
        return
    from .trend import SpeedTrend, _band_build, _band_shift
    tr = SpeedTrend(1.0, min_samples=3)            # the trend's kernels (sync, ties, level)
    for k in range(8):
        tr.add(0.1 * k, float(k % 3))
        tr.estimate()
    t = np.arange(8.0)                             # a band moved: the shift and its gather,
    band, below, a, b = _band_build(t, t * t, 0, 8, 10, 12)   # needed only once in a while
    _band_shift(band, below, a, b, t, t * t, 0, 8, 2, 20)
    from .zone_data import _interp                   # the maps' interpolation, both layouts
    xp = np.array([0.0, 1.0])
    _interp(0.5, xp, xp)
    _interp(0.5, xp, np.zeros((2, 2), complex)[:, 0].real)
    z = np.zeros((1, len(ZONE_COLS)))
    decide_rows(z, np.zeros(8), np.zeros((1, len(ROW_FIELDS))), np.full((1, 1), np.nan),
                np.zeros(1, np.int8), np.full((1, 2), -1.0),
                np.zeros((1, 1, len(MODE_FIELDS))), np.zeros((1, 1, len(ZONE_FIELDS))))
    _LOADED.append(True)
