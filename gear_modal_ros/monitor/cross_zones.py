"""Cross-stage zones of a drivetrain: a stage pair's two-frequency sweep (:mod:`..core.lattice`).

Along the zone map's grid (the first stage's Omega) the pair's lattice basis is continued at
Omega_a = scale_a Omega; a cross-stage zone is a run of grid points where NF_(j,k1,k2)
(Eq. 23 on the lattice) is below ``nf_warn`` at a point with k1 k2 != 0 and |k1|, |k2| <=
``zone_k_max`` (or within :data:`LOCK_NF` of 1 with nf_warn = 1: a lock-in, both members
equal): the member w_j + k1 Omega_a + k2 Omega_b carries as much of the mode as its
stationary part, a combination resonance neither per-stage map contains. Its edges are
interpolated in ln NF between grid points (not refined: the lattice is the expensive part),
so such a zone is marked unconverged with that check.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.lattice import LatticeTracker, StagePair
from ..errors import SettingsError
from .zone_data import Zone, stage_name
from .zone_sweep import grid_edges, intervals

__all__ = ['CrossSweep', 'stage_pair', 'cross_sweep', 'cross_zones', 'LOCK_NF']

#: NF up to which a member counts as locked with the basis member (equal mix: NF = 1).
LOCK_NF = 1.01


@dataclass
class CrossSweep:
    """A stage pair's lattice NF along the zone map's grid.

    Parameters
    ----------
    pair : str
        ``'a:b'``.
    omega_rad_s : (S,) float array, rad/s
        The grid in the first stage's Omega.
    nf : (S, s, L) float array
        NF_(j,k1,k2) of the elastic labels at each lattice point.
    points : (L, 2) int array
        The lattice points (k1, k2).
    """

    pair: str
    omega_rad_s: np.ndarray
    nf: np.ndarray
    points: np.ndarray

    def nf_at(self, label: int, k1: int, k2: int, omega_rad_s):
        """NF of elastic label ``label`` at (k1, k2), interpolated in ln NF over the grid."""
        p = int(np.flatnonzero((self.points == [k1, k2]).all(axis=1))[0])
        y = np.log(self.nf[:, label, p])
        return np.exp(np.interp(omega_rad_s, self.omega_rad_s, y))


def stage_pair(model, pair: str, m: int, reductions: dict | None = None
               ) -> tuple[StagePair, float]:
    """(the :class:`~..core.lattice.StagePair` of ``pair`` ``'a:b'`` of a drivetrain
    ``model`` with |k1|, |k2| <= m, scale_a), ``reductions`` the stage models' elastic
    systems if already built.

    Raises
    ------
    SettingsError
        A stage the model does not have, or a commensurate pair (named).
    """
    a, _, b = pair.partition(':')
    scales = model.stage_scales()
    for st in (a, b):
        if st not in scales:
            raise SettingsError(f'cross_stage_pairs: {pair!r}: no stage {st!r} in the model '
                                f'(stages: {", ".join(model.stages)})')
    reds = reductions or {st: model.stage_model(st).system().elastic() for st in (a, b)}
    try:
        return StagePair(reds[a], reds[b], m, m, scales[b] / scales[a]), scales[a]
    except ValueError as exc:
        raise SettingsError(f'cross_stage_pairs: {pair!r}: {exc}') from None


def cross_sweep(name: str, pair: StagePair, scale_a: float, grid) -> CrossSweep:
    """The lattice sweep of ``pair`` (named ``name``, Omega_a = scale_a Omega) over ``grid``
    (first-stage Omega, rad/s)."""
    tracker = LatticeTracker(pair)
    nf = np.array([tracker.update(w * scale_a).nf for w in np.asarray(grid, dtype=float)])
    return CrossSweep(name, np.asarray(grid, dtype=float), nf, pair.points)


def cross_zones(sw: CrossSweep, settings, reference_hz: np.ndarray, rigid: int) -> list:
    """The cross-stage zones of a :class:`CrossSweep` (module docstring); ``reference_hz``
    the labels' time-invariant frequencies (rigid first), ``rigid`` their count."""
    a, _, b = sw.pair.partition(':')
    # a lock-in mixes its two members equally: NF = 1 to rounding of the lattice (1.00004 at
    # the test drivetrain's 2 w5 = Omega1 + 2 Omega2), so with nf_warn = 1 it counts from
    # LOCK_NF on
    thr = np.log(max(settings.nf_warn, LOCK_NF) if settings.nf_warn >= 1.0
                 else settings.nf_warn)
    km = settings.zone_k_max
    zones = []
    pts = sw.points
    for p in np.flatnonzero((pts[:, 0] != 0) & (pts[:, 1] != 0)
                            & (np.abs(pts).max(axis=1) <= km)):
        k1, k2 = (int(v) for v in pts[p])
        for j in range(sw.nf.shape[1]):
            if reference_hz[j + rigid] <= 0:
                continue                          # one zone per mode: its positive label
            y = np.log(sw.nf[:, j, p])
            for i0, i1 in intervals(y < thr):
                zones.append(_zone(sw, j, k1, k2, y, i0, i1, thr, a, b, reference_hz, rigid))
    return zones


def _zone(sw, j, k1, k2, y, i0, i1, thr, a, b, reference_hz, rigid) -> Zone:
    grid = sw.omega_rad_s
    lo, hi = grid_edges(grid, y, i0, i1, thr)
    iw = i0 + int(np.argmin(y[i0:i1 + 1]))
    mode = j + rigid + 1
    cause = (f'cross-stage {stage_name(a)} x {stage_name(b)}: w{mode} '
             f'{k1:+d} Omega_{a} {k2:+d} Omega_{b} (combination, two-frequency analysis)')
    return Zone('parametric', mode, k1, lo, hi, float(grid[iw]), cause,
                nf_min=float(np.exp(y[iw])), mode_hz=float(reference_hz[j + rigid]),
                converged=False, check='from the lattice sweep grid (not refined)',
                stage=sw.pair, harmonic2=k2)
