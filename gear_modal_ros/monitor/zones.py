"""Resonance zone map over the operating range of mesh frequency Omega.

Built once per model and settings from a continuation sweep (and cached on disk, keyed by a hash
of both):

- **parametric** zones: for each elastic mode j (one per conjugate pair) and harmonic
  1 <= |k| <= k_max, the Omega-intervals where NF_(j,k) < nf_warn (Eq. 23) and w_j + k Omega
  meets a family (a coincidence), with the minimum NF and where it occurs (refined between
  grid points by direct solves);
- **modulation** zones: NF_(j,k) < nf_warn with no family coincidence: a mode far above the
  mesh frequency whose frequency the stiffness variation modulates (sidebands w_j + k Omega of
  comparable weight, a large modulation index), not a resonance. Taken from the sweep grid
  without refinement, never monitored (informational), not truncation-checked: they move and
  vanish with n (the paper stage's 3215 Hz mode below 500 rad/s; a planetary stage's sun-planet
  modes over its whole range);
- **instability** zones: where the exact Floquet multipliers show growth, |mu| > 1
  (:mod:`.regions`; candidates from the Hill basis above its noise floor);
- **principal** parametric regions 2 w_j = k Omega of a damped system, stable, with the margin
  of damping the excitation leaves (:mod:`.regions`);
- **forced** coincidences: k Omega within a band of a basis eigenfrequency, k <= k_forced (the
  Campbell-diagram crossings operators know).

Every zone carries its cause in words, derived from the eigenvalue families at the zone's worst
point (:mod:`.zone_sweep`), and a truncation check: parametric and principal zones are
recomputed at ``harmonics + TRUNCATION_DN``, instability zones compared with the exact
monodromy; zones that move or vanish are marked unconverged and listed in the map's notes.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from ..core.continuation import ContinuationTracker, SweepResult
from ..errors import SettingsError
from ..units import TWO_PI
from .regions import (EDGE_RTOL, instability_zones, narrow_principal_zones, order_check,
                      principal_zones)
from .settings import ZoneSettings
from .zone_data import ZONE_KINDS, Zone, ZoneMap, zone_key
from .zone_sweep import (DirectSolver, ZoneSweep, driving_meshes, edge, grid_edges,
                         harmonic_cause, intervals, mesh_shares)

__all__ = ['Zone', 'ZoneMap', 'ZONE_KINDS', 'build_zone_map', 'zone_key', 'TRUNCATION_DN']

#: Extra harmonics of the truncation check.
TRUNCATION_DN = 5


def build_zone_map(reduction, settings: ZoneSettings, model_hash: str = '',
                   progress=None) -> ZoneMap:
    """Sweep the range and extract instability, principal, parametric and forced zones.

    Parameters
    ----------
    reduction : ElasticReduction
        The elastic part of the model's periodic system.
    settings : ZoneSettings
        With a resolved range (``zone_min_rad_s < zone_max_rad_s``, both > 0).
    model_hash : str
        Stored in the map and its key.
    progress : callable, optional
        ``progress(iterable, desc) -> iterable`` around the sweep (a progress bar).

    Returns
    -------
    ZoneMap
        Zones sorted by their worst Omega; the sweep's grid (S,), NF (S, 2N, 2n+1) and
        eigenvalues (S, 2N).
    """
    lo, hi = settings.zone_min_rad_s, settings.zone_max_rad_s
    if not 0 < lo < hi:
        raise SettingsError(f'zone range [{lo}, {hi}] rad/s: need 0 < min < max')
    n = settings.harmonics
    step = settings.zone_step_rad_s
    grid = np.arange(lo, hi + 0.5 * step, step)
    grid = grid[grid <= hi + 1e-9]
    res: SweepResult = ContinuationTracker(reduction, n).sweep(grid, progress=progress,
                                                                desc='zone map')
    sweep = ZoneSweep(res, DirectSolver(reduction, n), grid, settings, reduction)
    zones = instability_zones(sweep) + principal_zones(sweep)
    zones += (narrow_principal_zones(sweep, zones) + _parametric_zones(sweep)
              + _forced_zones(sweep))
    _truncation_check(sweep, zones)
    _name_meshes(sweep, zones)
    zones.sort(key=lambda z: (z.omega_worst_rad_s, z.mode, ZONE_KINDS.index(z.kind)))
    return ZoneMap(zones, settings, model_hash, zone_key(model_hash, settings), res.omega_rad_s,
                   res.nf, res.eigenvalues, res.reference_hz, sweep.notes, res.errors)


def _parametric_zones(sw: ZoneSweep) -> list:
    """Zones where NF_(j,k) < nf_warn, refined between grid points by direct solves."""
    s, n = sw.settings, sw.settings.harmonics
    # NF = 1 to rounding where two families lock (equal mixes inside a tongue): not below it
    thr = np.log(s.nf_warn) - 1e-6
    zones = []
    for j in sw.positive:
        for k in [kk for kk in range(-s.zone_k_max, s.zone_k_max + 1) if kk != 0]:
            y = np.log(sw.res.nf[:, j, n + k])
            for i0, i1 in _candidates(y, thr):
                z = (_modulation_zone(sw, j, k, y, i0, i1, thr)
                     or _parametric_zone(sw, j, k, y, i0, i1, thr))
                if z is None or any(o.kind == z.kind and o.mode == j + 1
                                    and o.harmonic == k and o.contains(z.omega_worst_rad_s)
                                    for o in zones):
                    continue
                zones.append(z)
    return zones


def _candidates(y: np.ndarray, thr: float) -> list:
    """Index runs below the threshold, and local minima just above it (refined too)."""
    cand = list(intervals(y < thr))
    for i in range(1, len(y) - 1):
        if y[i] <= y[i - 1] and y[i] <= y[i + 1] and thr <= y[i] < thr + np.log(1.3):
            cand.append((i, i))
    return cand


def _modulation_zone(sw: ZoneSweep, j: int, k: int, y, i0: int, i1: int, thr: float):
    """The grid run i0..i1 as a modulation zone when w_j + k Omega meets no family at the
    run's grid minimum (the sweep's eigenvalues there), else None (a parametric candidate)."""
    i_best = i0 + int(np.argmin(y[i0:i1 + 1]))
    om = float(sw.grid[i_best])
    cause, partner = harmonic_cause(j, k, om, sw.res.eigenvalues[i_best], sw.ref, sw.elastic)
    if partner is not None or y[i_best] >= thr:
        return None
    lo, hi = grid_edges(sw.grid, y, i0, i1, thr)
    return Zone('modulation', j + 1, k, lo, hi, om, cause.replace(
        'parametric modulation, no family coincidence',
        'frequency modulation, no family coincidence'), nf_min=float(np.exp(y[i_best])),
        mode_hz=float(sw.ref[j]), converged=False,
        check='from the sweep grid (modulation: not refined, never monitored)')


def _parametric_zone(sw: ZoneSweep, j: int, k: int, y, i0: int, i1: int, thr: float):
    """The zone of NF_(j,k) around grid run i0..i1, or None if the refined minimum is above."""
    grid, solver, last = sw.grid, sw.solver, len(sw.grid) - 1
    a, b = grid[max(i0 - 1, 0)], grid[min(i1 + 1, last)]
    r = minimize_scalar(lambda w: solver.log_nf(j, k, w), bounds=(a, b), method='bounded',
                        options={'xatol': 1e-3})
    w_min, y_min = float(r.x), float(r.fun)
    i_best = i0 + int(np.argmin(y[i0:i1 + 1]))
    if y[i_best] < y_min:
        w_min, y_min = float(grid[i_best]), float(y[i_best])
    if y_min >= thr:
        return None
    f = lambda w: solver.log_nf(j, k, w) - thr  # noqa: E731
    ia, ib = max(i0 - 1, 0), min(i1 + 1, last)
    e_lo = grid[0] if i0 == 0 and y[0] < thr else edge(f, grid[ia], w_min, y[ia] - thr,
                                                          y_min - thr)
    e_hi = grid[-1] if i1 == last and y[-1] < thr else edge(f, w_min, grid[ib], y_min - thr,
                                                               y[ib] - thr)
    lam = solver.basis(w_min).eigenvalues
    cause, partner = harmonic_cause(j, k, w_min, lam, sw.ref, sw.elastic)
    return Zone('parametric', j + 1, k, float(e_lo), float(e_hi), w_min, cause,
                nf_min=float(np.exp(y_min)), partner=partner, mode_hz=float(sw.ref[j]))


def _forced_zones(sw: ZoneSweep) -> list:
    """Forced coincidences k Omega = w_j(Omega) within the band (Campbell crossings)."""
    grid, s = sw.grid, sw.settings
    band = s.zone_forced_band
    zones = []
    for j in sw.positive:
        w = sw.res.eigenvalues[:, j].imag
        for k in range(1, s.zone_k_forced + 1):
            dev = (k * grid - w) / w
            for i0, i1 in intervals(np.abs(dev) <= band):
                sl = slice(max(i0 - 1, 0), min(i1 + 2, len(grid)))
                ds, gs = dev[sl], grid[sl]
                sgn = np.nonzero(np.diff(np.sign(ds)) != 0)[0]
                if len(sgn):
                    s0 = sgn[0]
                    w_c = gs[s0] - ds[s0] * (gs[s0 + 1] - gs[s0]) / (ds[s0 + 1] - ds[s0])
                else:
                    w_c = gs[int(np.argmin(np.abs(ds)))]
                # band edges from the local frequency (nearly constant over the band)
                wj = float(np.interp(w_c, grid, w))
                e_lo = max(wj * (1 - band) / k, grid[0])
                e_hi = min(wj * (1 + band) / k, grid[-1])
                zones.append(Zone('forced', j + 1, k, float(e_lo), float(e_hi), float(w_c),
                                  f'{k} x mesh = {wj / TWO_PI:.0f} Hz mode (forced)',
                                  mode_hz=float(sw.ref[j])))
    return zones


def _truncation_check(sw: ZoneSweep, zones: list) -> None:
    """Recompute each parametric and principal zone at n + TRUNCATION_DN: its edges must stay
    within EDGE_RTOL of Omega (and a parametric zone's NF minimum below nf_warn), else it is
    marked unconverged. Instability zones carry their exact-monodromy check already."""
    n2 = sw.settings.harmonics + TRUNCATION_DN
    fine = DirectSolver(sw.reduction, n2)
    order_check(sw, zones, fine)
    bad = []
    for z in zones:
        if z.kind not in ('parametric', 'principal'):
            continue
        shift, worst_ok = _recheck(sw, fine, z)
        z.converged = bool(worst_ok and shift <= EDGE_RTOL * z.omega_hi_rad_s)
        z.check = (f'vanishes at n = {n2}' if not worst_ok else
                   f'edges move by more than 0.1 % at n = {n2}' if np.isinf(shift) else
                   f'edges at n = {n2} within 0.1 % ({shift:.3g} rad/s)')
        if not z.converged:
            bad.append(f'{z.kind} zone of mode {z.mode} at {z.omega_worst_rad_s:.1f} rad/s')
    if bad:
        sw.notes.append(f'unconverged at n = {sw.settings.harmonics} (they move or vanish at '
                        f'n = {n2}): ' + '; '.join(bad))


def _recheck(sw: ZoneSweep, fine: DirectSolver, z: Zone) -> tuple[float, bool]:
    """(bound on the edge shift [rad/s], worst point still inside) of zone z at the finer
    n: each edge must stay within EDGE_RTOL (inf when it does not)."""
    j, n2 = z.mode - 1, fine.n
    if z.kind == 'parametric':
        thr = np.log(sw.settings.nf_warn) - 1e-6

        def f(w):
            return float(np.log(fine.basis(w).nf[j, n2 + z.harmonic])) - thr
    else:
        def f(w):                       # the pair alone: a sparse solve near it at n + dn
            a, b = fine.pair_near(w, j, sw.eigenvalue_at(j, w), z.harmonic)
            return abs(a.real - b.real) - float(sw.hill_floor(w))
    sign = -1.0 if z.kind == 'parametric' else 1.0      # "inside" is f < 0 or f > 0
    if sign * f(z.omega_worst_rad_s) <= 0:
        return float('inf'), False
    shift = 0.0
    for e_old in (z.omega_lo_rad_s, z.omega_hi_rad_s):
        if e_old in (sw.grid[0], sw.grid[-1]):
            continue                                   # the map's range cuts the zone
        # the edge must stay within EDGE_RTOL: a bracket that wide decides it (the sign
        # change inside the bracket is the test; its root is not needed), narrower for a
        # zone narrower than that (a bracket spanning the zone has no sign change)
        half = min(EDGE_RTOL * e_old, 0.25 * (z.omega_hi_rad_s - z.omega_lo_rad_s))
        if f(e_old - half) * f(e_old + half) > 0:
            return float('inf'), True                  # moved by more than EDGE_RTOL
        shift = max(shift, half)
    return shift, True




def _name_meshes(sw: ZoneSweep, zones: list) -> None:
    """Append the meshes (and planets) that drive each zone to its cause (several meshes)."""
    refs = sw.solver.refs
    rigid = len(sw.ref) - refs.right.shape[1]      # the map's labels start with the rigid ones
    for z in zones:
        modes = [z.mode] if z.kind == 'forced' or z.partner is None else [z.mode, z.partner]
        labels = [m - 1 - rigid for m in modes]
        if min(labels) < 0:
            continue
        text = driving_meshes(mesh_shares(sw.reduction, refs, labels, z.harmonic))
        if text:
            z.cause = f'{z.cause}; {text}'
