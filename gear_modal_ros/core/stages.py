"""Per-stage analysis of a drivetrain: one continuation per stage, all driven by one Omega.

A drivetrain's stages mesh at fixed multiples of the input speed, Omega_s = scale_s Omega
(Omega the first stage's mesh frequency). The per-stage analysis treats stage s alone as
periodic (its meshes at Omega_s, every other stage's meshes at their mean stiffness): one
periodic system per stage, exact when only that stage varies. :class:`StageTrackers` keeps a
:class:`~.continuation.ContinuationTracker` per stage and updates each at its own Omega_s;
:class:`StageBases` holds the stages' basis solutions at one Omega.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from .basis import BasisSolution
from .continuation import ContinuationTracker

__all__ = ['StageBases', 'StageTrackers']


@dataclass
class StageBases:
    """The stages' basis solutions at one Omega (per-stage analysis).

    Parameters
    ----------
    omega_rad_s : float, rad/s
        The first stage's mesh frequency Omega.
    stages : dict of str to BasisSolution
        Each stage's basis at its own Omega_s = scale_s Omega.
    scales : dict of str to float
        scale_s of each stage.
    cross : dict of str to LatticeBasis
        The two-frequency bases of stage pairs ``'a:b'`` at Omega_a = scale_a Omega.
    """

    omega_rad_s: float
    stages: dict
    scales: dict
    cross: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of harmonics (the same for every stage)."""
        return next(iter(self.stages.values())).n

    @property
    def reference_hz(self) -> np.ndarray:
        """Time-invariant signed frequency of each label [Hz] (the same for every stage: the
        stages share the drivetrain's DOFs and mean stiffness)."""
        return next(iter(self.stages.values())).reference_hz

    @property
    def eigenvalues(self) -> np.ndarray:
        """(S, 2N) complex, 1/s: each stage's basis eigenvalues."""
        return np.stack([b.eigenvalues for b in self.stages.values()])

    @property
    def nf(self) -> np.ndarray:
        """(S, 2N, 2n+1): each stage's NF_(j,k) (Eq. 23), k of its own Omega_s."""
        return np.stack([b.nf for b in self.stages.values()])

    @property
    def frequencies_hz(self) -> np.ndarray:
        """(2N,) Hz: Im(lambda) / 2 pi of the first stage's basis (the modal frequencies move
        with every stage's mean only, so the stages agree to the modulation)."""
        return next(iter(self.stages.values())).frequencies_hz


class StageTrackers:
    """One continuation tracker per stage, each updated at Omega_s = scale_s Omega.

    Parameters
    ----------
    reductions : dict of str to ElasticReduction
        Each stage's periodic system (its meshes varying, the others at their mean).
    scales : dict of str to float
        scale_s = Omega_s / Omega (1 for the first stage).
    n : int
        Number of harmonics (>= 0), the same for every stage.
    pairs : dict of str to LatticeTracker, optional
        Two-frequency trackers of stage pairs ``'a:b'`` (Omega1 = Omega_a).
    """

    def __init__(self, reductions: dict, scales: dict, n: int, pairs: dict | None = None):
        if set(reductions) != set(scales):
            raise ValueError(f'stages {sorted(reductions)} and scales {sorted(scales)} differ')
        self.scales = {st: float(scales[st]) for st in reductions}
        self.trackers = {st: ContinuationTracker(r, n) for st, r in reductions.items()}
        self.n = int(n)
        self.pairs = dict(pairs or {})
        self._omega: float | None = None

    @property
    def omega_rad_s(self) -> float | None:
        """Omega (first stage) of the last update, None before the first."""
        return self._omega

    @property
    def stats(self) -> Counter:
        """Which path ran, summed over the stages."""
        return sum((t.stats for t in self.trackers.values()), Counter())

    def reset(self):
        """Forget every stage's history (the next update anchors densely)."""
        for t in list(self.trackers.values()) + list(self.pairs.values()):
            t.reset()
        self._omega = None

    def update(self, omega_rad_s: float) -> StageBases:
        """Every stage's basis at its own Omega_s = scale_s ``omega_rad_s``."""
        om = float(omega_rad_s)
        if not np.isfinite(om) or om <= 0:
            raise ValueError(f'mesh frequency {omega_rad_s!r} rad/s: must be positive and finite')
        out: dict[str, BasisSolution] = {st: t.update(om * self.scales[st])
                                         for st, t in self.trackers.items()}
        cross = {p: t.update(om * self.scales[p.partition(':')[0]])
                 for p, t in self.pairs.items()}
        self._omega = om
        return StageBases(om, out, dict(self.scales), cross)
