"""Stability regions of the zone map: instability zones and principal parametric regions.

- **instability**: where a Floquet multiplier has |mu| > 1. Candidates are the grid runs where
  a Hill basis eigenvalue has Re(lambda) above the Hill noise floor (and, for a
  piecewise-constant stiffness, where the exact growth rate is above its floor: that scan
  also finds tongues the truncation cannot resolve). A candidate is a zone only when the exact
  monodromy confirms it; its edges and growth rate come from the exact multipliers, and the
  Hill edges are its truncation check.
- **principal**: principal parametric regions 2 w_j = k Omega of a damped system, where the
  conjugate pair locks (two self-conjugate families, real multipliers) and its damping splits:
  the excitation consumes part of the mode's damping. Edges where the split leaves the noise
  floor; the margin is 1 - s*, s* the damping scale at which the region turns unstable at its
  worst point (:func:`..core.stability.onset_damping_scale`).

Sum-type combination regions of a damped system (w_a + w_b = k Omega, two modes with
different damping) have no lock-in as clean as the conjugate pair's; they appear as parametric
zones (NF) and, when unstable, as instability zones, not as a region with a margin.
"""
from __future__ import annotations

import functools
from dataclasses import replace

import numpy as np
from scipy.optimize import minimize_scalar

from ..core.stability import floquet_growth_rate, onset_damping_scale
from .zone_data import Zone
from .zone_sweep import (DirectSolver, ZoneSweep, edge, intervals, lock_split, pair_cause,
                         positive_label)

__all__ = ['instability_zones', 'principal_zones', 'narrow_principal_zones', 'EDGE_RTOL']

#: Relative agreement of two edge estimates (Hill and exact, or n and n + dn) of a converged
#: zone: 0.1 % of Omega.
EDGE_RTOL = 1e-3

#: A principal tongue narrower than the grid is a zone only if its lock-in consumes at least
#: this share of the mode's damping at its centre (fainter ones are counted in a note).
NARROW_MIN_CONSUMED = 0.1

#: Largest damping scale searched for the onset of a region unstable at the nominal damping.
MAX_DAMPING_SCALE = 8.0


def instability_zones(sw: ZoneSweep) -> list:
    """Zones where the exact Floquet multipliers confirm growth, with exact edges and rate."""
    grid, el = sw.grid, sw.elastic
    gh = sw.res.eigenvalues.real[:, el].max(axis=1)
    above_hill = gh > sw.hill_floor(grid)
    cand = above_hill.copy()
    if sw.exact_is_cheap:
        cand |= np.array([sw.exact_growth(w) for w in grid]) > sw.exact_floor(grid)
    zones, rejected = [], 0
    for i0, i1 in intervals(cand):
        z = _instability_zone(sw, i0, i1, gh, above_hill)
        if z is None:
            rejected += 1
        else:
            zones.append(z)
    if rejected:
        sw.notes.append(f'{rejected} grid run(s) with Re(lambda) above the Hill noise floor '
                        'not confirmed by the exact Floquet multipliers (rounding or '
                        'truncation artefacts): not zones')
    return zones


def _instability_zone(sw: ZoneSweep, i0: int, i1: int, gh, above_hill):
    """The confirmed zone of candidate run i0..i1, or None."""
    grid = sw.grid
    seen = bool(above_hill[i0:i1 + 1].any())
    iw = i0 + int(np.argmax(gh[i0:i1 + 1])) if seen else i0 + int(np.argmax(
        [sw.exact_growth(w) for w in grid[i0:i1 + 1]]))

    def fe(w):
        return sw.exact_growth(w) - float(sw.exact_floor(w))
    w_worst, growth = _refine_max(sw.exact_growth, grid, iw)
    if growth <= float(sw.exact_floor(w_worst)):
        return None
    n = sw.settings.harmonics
    if seen:
        (lo, ok_lo), (hi, ok_hi) = (_edge_near(sw, fe, h, i, iw, step) for h, i, step in
                                    zip(_hill_edges(sw, i0, i1), (i0, i1), (-1, 1)))
        converged = ok_lo and ok_hi
        check = (f'edges at n = {n} within 0.1 % of the exact monodromy' if converged else
                 f'edges at n = {n} off the exact monodromy by more than 0.1 %: unconverged')
    else:
        lo, hi = _exact_edge(sw, fe, i0, iw, -1), _exact_edge(sw, fe, i1, iw, +1)
        converged, check = False, (f'unstable by the exact monodromy only: n = {n} does not '
                                   'resolve it')
    cause, mode, partner, k = _growth_cause(sw, w_worst)
    if not seen:
        cause += f' (not resolved at n = {n})'
    return Zone('instability', mode + 1, k, lo, hi, w_worst, cause, growth_rate_per_s=growth,
                partner=None if partner is None else partner + 1,
                mode_hz=float(sw.ref[mode]), converged=converged, check=check)


def _refine_max(f, grid, i: int, rtol: float = 1e-6) -> tuple[float, float]:
    """(argmax, max) of f near grid point i (bounded search between its neighbours, to
    ``rtol`` of Omega)."""
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    best = (float(grid[i]), f(grid[i]))
    if b > a:
        r = minimize_scalar(lambda w: -f(w), bounds=(a, b), method='bounded',
                            options={'xatol': rtol * b})
        if -r.fun > best[1]:
            best = (float(r.x), float(-r.fun))
    return best


def _exact_edge(sw: ZoneSweep, fe, i_end: int, i_in: int, step: int) -> float:
    """Edge of the exact zone (fe = 0) beyond grid point ``i_in`` in direction ``step``,
    starting the search at the candidate run's end ``i_end``."""
    grid, last = sw.grid, len(sw.grid) - 1
    i = i_end
    while i != i_in and fe(grid[i]) <= 0:       # the run overhangs the exact zone: walk in
        i -= step
    while 0 <= i + step <= last and fe(grid[i + step]) > 0:  # or falls short: walk out
        i += step
    if not 0 <= i + step <= last:
        return float(grid[i])                   # the zone runs past the map's range
    a, b = sorted((grid[i], grid[i + step]))
    return float(edge(fe, a, b, fe(a), fe(b)))


def _growth_cause(sw: ZoneSweep, w: float):
    """(cause, mode index, partner index, k) at ``w`` from the growing Hill family and the
    family it coalesces with (same Im(lambda) modulo Omega)."""
    lam = sw.solver.basis(w).eigenvalues
    el = sw.elastic
    j = int(el[np.argmax(lam.real[el])])
    best = None
    for l in el:
        d = (lam[l].imag - lam[j].imag) / w
        if l != j and abs(d - np.rint(d)) < 0.05:
            if best is None or abs(lam[l].real - lam[j].real) > abs(lam[best].real
                                                                   - lam[j].real):
                best = int(l)
    mode = positive_label(j, sw.ref)
    if best is None:
        return f'w{mode + 1} unstable (no coalescing family found)', mode, None, 0
    cause, mode, partner, k = pair_cause(j, best, w, lam, sw.ref)
    cause = cause.replace('(principal parametric)', '(principal parametric, unstable)')
    return cause.replace('type)', 'type, unstable)'), mode, partner, k


def _hill_edges(sw: ZoneSweep, i0: int, i1: int) -> tuple[float, float]:
    """Where the Hill growth crosses its noise floor around grid run i0..i1."""
    grid, el, solver = sw.grid, sw.elastic, sw.solver

    def fh(w):
        return solver.growth(w, el) - float(sw.hill_floor(w))
    ends = []
    for i, step in ((i0, -1), (i1, +1)):
        j = i + step
        if not 0 <= j < len(grid) or fh(grid[i]) <= 0:
            ends.append(float(grid[i]))
            continue
        a, b = sorted((grid[i], grid[j]))
        # a guess for the exact edge's bracket (EDGE_RTOL wide): 1e-4 of that is plenty
        ends.append(float(edge(fh, a, b, fh(a), fh(b), rtol=1e-4 * EDGE_RTOL)))
    return ends[0], ends[1]


def _edge_near(sw: ZoneSweep, fe, guess: float, i_end: int, i_in: int, step: int):
    """(exact edge, within EDGE_RTOL of ``guess``): a narrow bracket around the Hill edge
    (few exact evaluations), the grid walk of :func:`_exact_edge` when it does not hold."""
    if guess in (sw.grid[0], sw.grid[-1]):
        return guess, True                       # cut by the map's range
    a, b = guess * (1 - EDGE_RTOL), guess * (1 + EDGE_RTOL)
    fa, fb = fe(a), fe(b)
    if fa * fb < 0:
        return float(edge(fe, a, b, fa, fb)), True
    return _exact_edge(sw, fe, i_end, i_in, step), False


def principal_zones(sw: ZoneSweep) -> list:
    """Principal parametric regions of the damped modes (lock-in of the conjugate pair)."""
    if not np.any(sw.reduction.damping):
        return []                  # undamped: a lock-in is an instability zone
    zones = []
    lam = sw.res.eigenvalues
    for j in sw.positive:
        c = j + 1
        if c >= len(sw.ref) or sw.ref[c] != -sw.ref[j]:
            continue
        split = np.abs(lam[:, j].real - lam[:, c].real)
        found = [_principal_zone(sw, j, i0, i1, split)
                 for i0, i1 in intervals(split > sw.hill_floor(sw.grid))]
        zones += _merge_touching([z for z in found if z is not None], 2.5 * sw.settings.
                                 zone_step_rad_s)
    return zones


def narrow_principal_zones(sw: ZoneSweep, zones: list) -> list:
    """Principal regions narrower than the grid step, which the sweep steps over: a mode
    the mesh barely modulates (a drivetrain's rotor mode) locks only within ~1e-4 of its
    tongue centre. Each tongue 2 w_j = k Omega (k <= n) in the range that no zone covers is
    located by the fixed point Omega = 2 Im(lambda_j) / k and tested for lock-in there at
    the map's n (:meth:`DirectSolver.pair_near`); a locked one is a zone, edges where the
    split leaves the noise floor, margin as for :func:`principal_zones`; a faint one (its
    lock-in consumes less than :data:`NARROW_MIN_CONSUMED` of the damping) is only counted."""
    if not np.any(sw.reduction.damping):
        return []
    lo, hi = float(sw.grid[0]), float(sw.grid[-1])
    out = []
    for j in sw.positive:
        w_j = np.abs(sw.res.eigenvalues[:, j].imag)
        for k in range(1, sw.settings.harmonics + 1):
            om = _tongue_centre(sw.grid, w_j, k)
            if om is None:
                continue
            a = sw.eigenvalue_at(j, om)
            for _ in range(2):                   # the fixed point, from the sweep's guess
                a, _b = sw.solver.pair_near(om, j, a, k)
                om = 2 * abs(a.imag) / k
            if not lo < om < hi or _covered(zones + out, j, k, om):
                continue
            pair = sw.solver.pair_near(om, j, a, k)
            if not _locked(sw, pair, om):
                continue
            if _consumed(pair) < NARROW_MIN_CONSUMED:
                sw.faint.add((j, k))
                continue
            out.append(_narrow_zone(sw, j, k, om, a))
    if sw.faint:
        sw.notes.append(f'{len(sw.faint)} principal tongue(s) narrower than the grid consume '
                        f'less than {NARROW_MIN_CONSUMED:.0%} of their mode\'s damping: not zones')
    return out


def _consumed(pair) -> float:
    """Share of the pair's damping the lock-in consumes (1 at the onset of instability)."""
    a, b = pair
    return abs(a.real - b.real) / max(abs(a.real + b.real), 1e-300)


def _covered(zones: list, j: int, k: int, om: float) -> bool:
    return any(z.mode == j + 1 and z.kind in ('principal', 'instability') and z.harmonic == k
               and z.omega_lo_rad_s <= om <= z.omega_hi_rad_s for z in zones)


def _narrow_zone(sw: ZoneSweep, j: int, k: int, om: float, lam) -> Zone:
    """The principal region of mode j locked at ``om`` (tongue centre), its edges from an
    outward search in relative steps of 4x from 1e-8 of Omega."""
    def f(w):
        a, b = sw.solver.pair_near(w, j, lam, k)
        return abs(a.real - b.real) - float(sw.hill_floor(w))
    edges = []
    for side in (-1.0, 1.0):
        d = 1e-8 * om
        while f(om + side * d) > 0 and d < sw.settings.zone_step_rad_s:
            d *= 4.0
        a, b = sorted((om + side * d / 4.0, om + side * d))
        edges.append(float(edge(f, a, b, f(a), f(b), rtol=1e-9)))
    kk = '' if k == 1 else f'{k} '
    margin = 1.0 - _onset_scale(sw, j, om, k)
    return Zone('principal', j + 1, k, edges[0], edges[1], float(om),
                f'2 w{j + 1} = {kk}Omega (principal parametric, narrower than the grid)',
                margin=margin, partner=j + 1, mode_hz=float(sw.ref[j]))


def _merge_touching(zones: list, gap_rad_s: float) -> list:
    """One region from pieces of a mode's region that touch (within ``gap_rad_s``): a
    degenerate pair (planet modes) swaps its conjugate labels inside the region and splits
    it; the merged one keeps the smallest margin and its worst Omega."""
    out = []
    for z in sorted(zones, key=lambda z: z.omega_lo_rad_s):
        last = out[-1] if out else None
        if last is not None and z.harmonic == last.harmonic and \
                z.omega_lo_rad_s <= last.omega_hi_rad_s + gap_rad_s:
            worst = z if z.margin < last.margin else last
            out[-1] = replace(worst, omega_lo_rad_s=last.omega_lo_rad_s,
                              omega_hi_rad_s=max(last.omega_hi_rad_s, z.omega_hi_rad_s))
        else:
            out.append(z)
    return out


def _principal_zone(sw: ZoneSweep, j: int, i0: int, i1: int, split):
    """The principal region of mode j over grid run i0..i1 with its margin."""
    grid, solver, last, c = sw.grid, sw.solver, len(sw.grid) - 1, j + 1

    def f(w):
        return lock_split(solver.basis(w).eigenvalues, j) - float(sw.hill_floor(w))

    def consumed(w):
        e = solver.basis(w).eigenvalues
        return lock_split(e, j) / abs(e[j].real + e[c].real)
    iw = i0 + int(np.argmax(split[i0:i1 + 1]))
    w_worst, _ = _refine_max(consumed, grid, iw, rtol=1e-4)
    rt = 0.1 * EDGE_RTOL                         # a tenth of what the truncation check allows
    lo = grid[0] if i0 == 0 else edge(f, grid[i0 - 1], grid[i0], f(grid[i0 - 1]), f(grid[i0]),
                                      rt)
    hi = grid[-1] if i1 == last else edge(f, grid[i1], grid[i1 + 1], f(grid[i1]),
                                          f(grid[i1 + 1]), rt)
    e = solver.basis(w_worst).eigenvalues
    k = int(np.rint(2 * e[j].imag / w_worst))
    kk = '' if k == 1 else f'{k} '
    margin = 1.0 - _onset_scale(sw, j, w_worst, k)
    return Zone('principal', j + 1, k, float(lo), float(hi), w_worst,
                f'2 w{j + 1} = {kk}Omega (principal parametric)', margin=margin,
                partner=j + 1, mode_hz=float(sw.ref[j]))


def _onset_scale(sw: ZoneSweep, j: int, w: float, k: int) -> float:
    """s*: the damping scale at which mode j's region turns unstable at ``w`` (exact growth
    where it is cheap, the Hill basis otherwise)."""
    red = sw.reduction
    if sw.exact_is_cheap:
        def growth(s):
            return floquet_growth_rate(red.with_damping_scale(s), w)
        floor = float(sw.exact_floor(w))
    else:
        guess = sw.solver.basis(w).eigenvalues[j]

        def growth(s):                  # the pair alone (a sparse solve near it), no dense one
            a, b = DirectSolver(red.with_damping_scale(s), sw.settings.harmonics).pair_near(
                w, j, guess, k)
            return max(a.real, b.real)
        floor = float(sw.hill_floor(w))
    # one value per damping scale: the check below and the root search judge the same
    # numbers (eigenvalues at the noise floor can differ in the last bits between calls)
    growth = functools.lru_cache(maxsize=None)(growth)
    hi = 1.0 if growth(1.0) <= floor else MAX_DAMPING_SCALE
    return onset_damping_scale(growth, floor, hi)


def order_check(sw: ZoneSweep, zones: list, fine: DirectSolver) -> None:
    """State which principal tongue orders the map resolves (in ``sw.notes``).

    For each mode j and order k <= n + dn whose tongue 2 w_j = k Omega lies in the range, the
    finer solver locates the tongue by the fixed point Omega = 2 Im(lambda_j(Omega)) / k and
    tests the lock-in there (undamped: growth). A tongue locked at the finer n but without a
    principal or instability zone of that mode and order at n is beyond the map's truncation
    (a faint one, locked at n too but too weak to be a zone, :func:`narrow_principal_zones`,
    is not). The pair is solved alone near its guess (:meth:`DirectSolver.pair_near`).
    """
    lo, hi = float(sw.grid[0]), float(sw.grid[-1])
    missed = []
    for j in sw.positive:
        w_j = np.abs(sw.res.eigenvalues[:, j].imag)
        for k in range(1, fine.n + 1):
            om = _tongue_centre(sw.grid, w_j, k)
            if om is None or (j, k) in sw.faint:       # locked at n already, too weak
                continue
            a, _ = fine.pair_near(om, j, sw.eigenvalue_at(j, om), k)
            om = 2 * abs(a.imag) / k                     # one step at the finer n
            if not lo <= om <= hi or not _locked(sw, fine.pair_near(om, j, a, k), om):
                continue
            if not any(z.mode == j + 1 and z.kind in ('principal', 'instability')
                       and z.harmonic == k and z.contains(om, sw.settings.zone_step_rad_s)
                       for z in zones):
                kk = '' if k == 1 else f'{k} '
                missed.append((k, f'2 w{j + 1} = {kk}Omega near {om:.1f} rad/s'))
    n = sw.settings.harmonics
    if missed:
        k_min = min(k for k, _ in missed)
        sw.notes.append(f'principal tongues resolved up to order {k_min - 1} at n = {n}; '
                        f'seen at n = {fine.n} only: ' + '; '.join(t for _, t in missed))
    else:
        sw.notes.append(f'every principal tongue of order <= {fine.n} in range is resolved '
                        f'at n = {n} (checked at n = {fine.n}; higher orders not checked)')


def _tongue_centre(grid: np.ndarray, w_j: np.ndarray, k: int):
    """Omega where 2 w_j(Omega) = k Omega on the sweep (w_j [rad/s] on ``grid``), None if the
    tongue is not in the range."""
    d = 2 * w_j - k * grid
    i = np.nonzero(np.diff(np.sign(d)) != 0)[0]
    if not len(i):
        return None
    i = int(i[0])
    return float(grid[i] - d[i] * (grid[i + 1] - grid[i]) / (d[i + 1] - d[i]))


def _locked(sw: ZoneSweep, pair: tuple, om: float) -> bool:
    """Is mode j's conjugate pair (lambda_j, lambda_(j+1) at the finer n) locked at ``om``:
    split damping or growth above the Hill noise floor?"""
    a, b = pair
    floor = float(sw.hill_floor(om))
    return abs(a.real - b.real) > floor or max(a.real, b.real) > floor
