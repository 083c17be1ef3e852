"""The zone map's data: one zone (:class:`Zone`), the map (:class:`ZoneMap`), its cache key.

Built by :func:`.zones.build_zone_map`; frequencies in rad/s, growth rates in 1/s, mode
numbers 1-based (the positive-frequency label of each elastic pair).
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from functools import cached_property

import numpy as np
from numba import njit

from .settings import ZoneSettings

__all__ = ['Zone', 'ZoneMap', 'DrivetrainZoneMap', 'zone_key', 'ZONE_KINDS', 'stage_name',
           'stage_text', 'edge_decimals']

def edge_decimals(lo: float, hi: float) -> int:
    """Decimals that tell a zone's edges apart in a table or a message: 1, up to 4 for a
    zone narrower than 0.1 (a principal tongue narrower than the grid).

    Parameters
    ----------
    lo, hi : float
        The edges (rad/s or rpm).
    """
    width = abs(hi - lo)
    if not np.isfinite(width) or width >= 0.1:
        return 1
    return int(min(4, max(1, np.ceil(-np.log10(max(width, 1e-12))) + 1)))


#: The kinds of zone, in the order the map lists a mode's zones at one Omega.
ZONE_KINDS = ('instability', 'principal', 'parametric', 'forced', 'modulation')


@dataclass
class Zone:
    """One zone of the map. Frequencies in rad/s, growth rate in 1/s, mode numbers 1-based.

    Parameters
    ----------
    kind : str
        ``parametric`` (NF_(j,k) < nf_warn, Eq. 23), ``instability`` (a Floquet multiplier
        |mu| > 1, confirmed by the exact monodromy), ``principal`` (a principal parametric
        region 2 w_j = k Omega, where the conjugate pair locks and the excitation consumes
        part of the damping; stable, with a margin), ``forced`` (k Omega = w_j) or
        ``modulation`` (NF_(j,k) < nf_warn without a family coincidence: frequency
        modulation of a mode far above Omega; informational, never monitored).
    mode : int
        The elastic mode (its positive-frequency member), 1-based.
    harmonic : int
        k: the harmonic of the mode (parametric, instability) or the mesh order (forced).
    omega_lo_rad_s, omega_hi_rad_s : float
        The zone's mesh-frequency interval [rad/s].
    omega_worst_rad_s : float
        NF minimum, largest growth or exact coincidence [rad/s].
    cause : str
        The mechanism in words (principal parametric, combination of sum/difference type...).
    nf_min : float
        Minimum NF in the zone (parametric).
    growth_rate_per_s : float
        Largest growth rate [1/s] (instability: max ln|mu| / T of the exact multipliers where
        they are available, else Re lambda of the Hill basis).
    partner : int or None
        The other family's mode number, 1-based.
    mode_hz : float
        The mode's time-invariant frequency [Hz].
    margin : float
        Principal: stability margin 1 - s*, s* the factor on the damping matrix at which the
        region turns unstable at its worst point (1: the excitation consumes no damping, 0: at
        the onset, negative: unstable at the nominal damping).
    converged : bool
        The truncation check: the zone's edges (and worst value) agree when recomputed at a
        larger n, or with the exact monodromy.
    check : str
        What the truncation check compared, in words.
    stage : str
        The drivetrain stage whose mesh harmonic is involved ('' for a one-stage model;
        ``'a:b'`` for a cross-stage zone of that pair, :mod:`.cross_zones`).
    omega_scale : float
        The stage's mesh frequency per unit of the map's Omega (1 for a one-stage model;
        a drivetrain's map is in the first stage's Omega, :class:`DrivetrainZoneMap`).
    harmonic2 : int
        A cross-stage zone's harmonic k2 of the pair's second stage (``harmonic`` is k1).
    """

    kind: str                  # 'parametric' | 'instability' | 'principal' | 'forced'
    mode: int                  # the elastic mode (positive-frequency member) it belongs to
    harmonic: int              # k (parametric: harmonic of mode; forced: mesh order; instability: k)
    omega_lo_rad_s: float
    omega_hi_rad_s: float
    omega_worst_rad_s: float   # NF minimum / largest growth / exact coincidence
    cause: str
    nf_min: float = float('nan')
    growth_rate_per_s: float = float('nan')
    partner: int | None = None  # the other family's mode number (1-based)
    mode_hz: float = float('nan')
    margin: float = float('nan')
    converged: bool = True
    check: str = ''
    stage: str = ''
    omega_scale: float = 1.0
    harmonic2: int = 0

    def __post_init__(self):
        # plain Python scalars (numpy ones do not serialise to JSON)
        self.mode, self.harmonic = int(self.mode), int(self.harmonic)
        self.partner = None if self.partner is None else int(self.partner)
        for name in ('omega_lo_rad_s', 'omega_hi_rad_s', 'omega_worst_rad_s', 'nf_min',
                     'growth_rate_per_s', 'mode_hz', 'margin', 'omega_scale'):
            setattr(self, name, float(getattr(self, name)))
        self.converged = bool(self.converged)

    @property
    def label(self) -> str:
        return f'mode {self.mode} ({self.mode_hz:.0f} Hz)'

    @property
    def monitorable(self) -> bool:
        """A zone that can raise a level (a modulation zone never does)."""
        return self.kind != 'modulation'

    def contains(self, omega_rad_s: float, widen_rad_s: float = 0.0) -> bool:
        return self.omega_lo_rad_s - widen_rad_s <= omega_rad_s <= self.omega_hi_rad_s + widen_rad_s


@dataclass
class ZoneMap:
    """Zones over a mesh-frequency range, with the sweep they were found on.

    Parameters
    ----------
    zones : list of Zone
        Sorted by their worst Omega.
    settings : ZoneSettings
        What the map was built from.
    model_hash : str
    key : str
        Cache key (model hash and settings).
    omega_rad_s : (S,) array
        Sweep grid [rad/s].
    nf : (S, 2N, 2n+1) array
        NF_(j,k) on the grid (Eq. 23).
    eigenvalues : (S, 2N) complex array
        Basis eigenvalues on the grid [1/s].
    reference_hz : (2N,) array
        Time-invariant frequencies of the labels [Hz] (0 for the rigid pair).
    notes : list of str
        What the map could not decide or resolve (rejected noise, unconverged zones).
    errors : (S, 2N) array or None
        Truncation error estimates of the eigenvalues on the grid [1/s]
        (:attr:`~gear_modal_ros.core.basis.BasisSolution.errors`).
    """

    zones: list
    settings: ZoneSettings
    model_hash: str
    key: str
    omega_rad_s: np.ndarray = field(repr=False)          # sweep grid
    nf: np.ndarray = field(repr=False)                   # (S, 2N, 2n+1)
    eigenvalues: np.ndarray = field(repr=False)          # (S, 2N)
    reference_hz: np.ndarray = field(repr=False)
    notes: list = field(default_factory=list)
    errors: np.ndarray | None = field(default=None, repr=False)

    # cached: the sample path asks for these at every evaluation; a map is never changed
    @cached_property
    def omega_range(self) -> tuple[float, float]:
        return float(self.omega_rad_s.min()), float(self.omega_rad_s.max())

    @cached_property
    def _log_nf(self) -> np.ndarray:
        return np.log(np.clip(self.nf, 1e-300, 1e300))

    def nf_at(self, mode: int, harmonic: int, omega_rad_s):
        """NF_(mode, harmonic) interpolated (in log) on the sweep grid: a float, or an array
        for an array of Omega."""
        n = (self.nf.shape[2] - 1) // 2
        y = self._log_nf[:, mode - 1, n + harmonic]
        if np.ndim(omega_rad_s) == 0:
            return float(np.exp(_interp(float(omega_rad_s), self.omega_rad_s, y)))
        return np.exp(np.interp(omega_rad_s, self.omega_rad_s, y))

    def eigenvalue_at(self, mode: int, omega_rad_s: float) -> complex:
        lam = self.eigenvalues[:, mode - 1]
        om = float(omega_rad_s)
        return complex(_interp(om, self.omega_rad_s, lam.real),
                       _interp(om, self.omega_rad_s, lam.imag))

    def zone_nf(self, zone: Zone, omega_rad_s):
        """NF_(mode, harmonic) of ``zone`` at Omega (a drivetrain map asks the zone's stage)."""
        return self.nf_at(zone.mode, zone.harmonic, omega_rad_s)

    def error_at(self, mode: int, omega_rad_s: float) -> float:
        """Truncation error estimate of the mode's eigenvalue at Omega [1/s] (NaN: unknown)."""
        if self.errors is None:
            return float('nan')
        return _interp(float(omega_rad_s), self.omega_rad_s, self.errors[:, mode - 1])

    @property
    def modes(self) -> list[int]:
        """Elastic modes with positive frequency (one per conjugate pair), 1-based."""
        return [j + 1 for j in range(len(self.reference_hz)) if self.reference_hz[j] > 0]

    def to_dict(self) -> dict:
        return {'model_hash': self.model_hash, 'key': self.key,
                'settings': asdict(self.settings),
                'zones': [asdict(z) | {'label': z.label} for z in self.zones],
                'notes': list(self.notes)}


def zone_key(model_hash: str, settings: ZoneSettings) -> str:
    """Cache key of a zone map: a hash of the model hash and every zone setting."""
    text = json.dumps({'model': model_hash, 'settings': asdict(settings), 'v': 5},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def stage_name(stage: str) -> str:
    """A stage's name in words: ``high_speed`` -> ``high speed``."""
    return stage.replace('_', ' ')


def stage_text(stage: str) -> str:
    """A stage's name in messages: ``high_speed`` -> ``high speed stage``."""
    return f'{stage_name(stage)} stage'


@dataclass
class DrivetrainZoneMap(ZoneMap):
    """A drivetrain's per-stage zone maps as one map over the first stage's mesh frequency.

    Each stage's map is built in its own Omega_s (its meshes periodic, the other stages at
    their mean stiffness: exact when only that stage varies); here its zones are moved to
    Omega = Omega_s / scale_s (scale_s from the kinematics, :meth:`GearModel.stage_scales`), so
    one speed trend and one predictor serve every stage. The grid, NF and eigenvalues of the
    base class are the first stage's (the time-invariant modes are the same in every stage
    map: the other stages sit at their mean stiffness).

    Parameters
    ----------
    stages : dict of str to ZoneMap
        Each stage's map in its own Omega_s, in the drivetrain's stage order.
    scales : dict of str to float
        Omega_s per unit of the first stage's Omega.
    """

    stages: dict = field(default_factory=dict, repr=False)
    scales: dict = field(default_factory=dict, repr=False)
    cross: dict = field(default_factory=dict, repr=False)

    def with_cross(self, sweeps: list, zones: list, lattice_harmonics: int
                   ) -> 'DrivetrainZoneMap':
        """This map with cross-stage sweeps (:class:`.cross_zones.CrossSweep`) and their
        zones added (sorted in); its key then covers the pairs and the lattice too."""
        text = json.dumps({'map': self.key, 'pairs': [s.pair for s in sweeps],
                           'lattice': int(lattice_harmonics)})
        return replace(self, zones=sorted(self.zones + zones, key=lambda z: (
            z.omega_worst_rad_s, z.mode, ZONE_KINDS.index(z.kind))),
            cross={s.pair: s for s in sweeps},
            key=hashlib.sha256(text.encode()).hexdigest()[:16])

    @classmethod
    def merge(cls, stages: dict, scales: dict, settings: ZoneSettings, model_hash: str
              ) -> 'DrivetrainZoneMap':
        """The drivetrain map of the stage maps (zones moved to the first stage's Omega,
        their causes and notes prefixed by the stage).

        Parameters
        ----------
        stages : dict of str to ZoneMap
        scales : dict of str to float
        settings : ZoneSettings
            The settings in the first stage's Omega (range, step).
        model_hash : str
            The drivetrain model's hash.
        """
        zones, notes = [], []
        for st, zm in stages.items():
            c = float(scales[st])
            zones += [replace(z, omega_lo_rad_s=z.omega_lo_rad_s / c,
                              omega_hi_rad_s=z.omega_hi_rad_s / c,
                              omega_worst_rad_s=z.omega_worst_rad_s / c,
                              cause=f'{stage_text(st)}: {z.cause}', stage=st, omega_scale=c)
                      for z in zm.zones]
            notes += [f'{stage_text(st)}: {n}' for n in zm.notes]
        zones.sort(key=lambda z: (z.omega_worst_rad_s, z.mode, ZONE_KINDS.index(z.kind)))
        text = json.dumps({'drivetrain': model_hash, 'stages': {st: zm.key for st, zm
                                                                  in stages.items()}})
        key = hashlib.sha256(text.encode()).hexdigest()[:16]
        ref = next(iter(stages.values()))
        return cls(zones, settings, model_hash, key, ref.omega_rad_s, ref.nf, ref.eigenvalues,
                   ref.reference_hz, notes, ref.errors, dict(stages),
                   {st: float(scales[st]) for st in stages})

    def zone_nf(self, zone: Zone, omega_rad_s):
        """NF_(mode, harmonic) of ``zone`` at Omega, from its stage's map at Omega_s (a
        cross-stage zone: NF_(mode,k1,k2) of its pair's lattice sweep)."""
        sweep = self.cross.get(zone.stage)
        if sweep is not None:
            rigid = len(self.reference_hz) - sweep.nf.shape[1]
            return sweep.nf_at(zone.mode - 1 - rigid, zone.harmonic, zone.harmonic2,
                               omega_rad_s)
        zm = self.stages.get(zone.stage)
        if zm is None:
            return super().zone_nf(zone, omega_rad_s)
        return zm.nf_at(zone.mode, zone.harmonic, np.asarray(omega_rad_s) * zone.omega_scale
                        if np.ndim(omega_rad_s) else float(omega_rad_s) * zone.omega_scale)

    def to_dict(self) -> dict:
        out = super().to_dict()
        out['stages'] = {st: {'scale': self.scales[st], 'key': zm.key}
                         for st, zm in self.stages.items()}
        return out


@njit(cache=True)
def _interp(x, xp, fp):  # pragma: no cover - compiled
    """np.interp at one point, compiled: the same number, without numpy's call overhead and
    without letting go of the GIL (a busy writer thread would keep it up to 5 ms)."""
    return np.interp(x, xp, fp)
