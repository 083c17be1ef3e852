"""Resonance zone map over the operating range of mesh frequency Omega.

Built once per model and settings from a continuation sweep (and cached on disk, keyed by a hash
of both):

- **parametric** zones: for each elastic mode j (one per conjugate pair) and harmonic
  1 <= |k| <= k_max, the Omega-intervals where NF_(j,k) < nf_warn (Eq. 23), with the minimum NF
  and where it occurs (refined between grid points by direct solves);
- **instability** zones: Omega-intervals where a basis eigenvalue has Re(lambda) > 0 (rigid pair
  excluded: it is split off exactly), with the largest growth rate;
- **forced** coincidences: k Omega within a band of a basis eigenfrequency, k <= k_forced (the
  Campbell-diagram crossings operators know).

Every zone carries its cause in words, derived from the eigenvalue families at the zone's worst
point: the harmonic k of mode j oscillates at w_j + k Omega; the family it meets there names the
mechanism (principal parametric 2 w_j = |k| Omega, combination of difference type
w_j + k Omega = w_l, or of sum type w_j + w_l = |k| Omega).
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from .basis import ModeReferences, solve_basis
from .continuation import ContinuationTracker, SweepResult

TWO_PI = 2 * np.pi


@dataclass
class ZoneSettings:
    """What the zone map is built from (part of the cache key)."""

    harmonics: int = 10                 # n of the Hill problem
    omega_min_rad_s: float | None = None  # default: the model's operating range
    omega_max_rad_s: float | None = None
    step_rad_s: float = 2.0
    k_max: int = 3                      # parametric harmonics 1..k_max
    nf_warn: float = 1.0
    k_forced: int = 3                   # forced mesh orders 1..k_forced
    forced_band: float = 0.02           # |k Omega - w| <= band * w

    def validate(self):
        if not isinstance(self.harmonics, int) or self.harmonics < 1:
            raise ValueError(f'harmonics = {self.harmonics!r}: must be an integer >= 1')
        if self.k_max < 1 or self.k_max > self.harmonics:
            raise ValueError(f'k_max = {self.k_max}: must lie in 1..harmonics ({self.harmonics})')
        if self.step_rad_s <= 0:
            raise ValueError(f'step_rad_s = {self.step_rad_s}: must be positive')
        if not self.nf_warn > 0:
            raise ValueError(f'nf_warn = {self.nf_warn}: must be positive')
        if self.k_forced < 0:
            raise ValueError(f'k_forced = {self.k_forced}: must be >= 0')
        if not 0 < self.forced_band < 0.5:
            raise ValueError(f'forced_band = {self.forced_band}: must lie in (0, 0.5)')


@dataclass
class Zone:
    """One zone of the map. Frequencies in rad/s, growth rate in 1/s, mode numbers 1-based."""

    kind: str                  # 'parametric' | 'instability' | 'forced'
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

    def __post_init__(self):
        # plain Python scalars (numpy ones do not serialise to JSON)
        self.mode, self.harmonic = int(self.mode), int(self.harmonic)
        self.partner = None if self.partner is None else int(self.partner)
        for name in ('omega_lo_rad_s', 'omega_hi_rad_s', 'omega_worst_rad_s', 'nf_min',
                     'growth_rate_per_s', 'mode_hz'):
            setattr(self, name, float(getattr(self, name)))

    @property
    def label(self) -> str:
        return f'mode {self.mode} ({self.mode_hz:.0f} Hz)'

    def contains(self, omega_rad_s: float, widen_rad_s: float = 0.0) -> bool:
        return self.omega_lo_rad_s - widen_rad_s <= omega_rad_s <= self.omega_hi_rad_s + widen_rad_s


@dataclass
class ZoneMap:
    zones: list
    settings: ZoneSettings
    model_hash: str
    key: str
    omega_rad_s: np.ndarray = field(repr=False)          # sweep grid
    nf: np.ndarray = field(repr=False)                   # (S, 2N, 2n+1)
    eigenvalues: np.ndarray = field(repr=False)          # (S, 2N)
    reference_hz: np.ndarray = field(repr=False)

    @property
    def omega_range(self) -> tuple[float, float]:
        return float(self.omega_rad_s.min()), float(self.omega_rad_s.max())

    def nf_at(self, mode: int, harmonic: int, omega_rad_s: float) -> float:
        """NF_(mode, harmonic) interpolated (in log) on the sweep grid."""
        n = (self.nf.shape[2] - 1) // 2
        y = np.log(np.clip(self.nf[:, mode - 1, n + harmonic], 1e-300, 1e300))
        return float(np.exp(np.interp(omega_rad_s, self.omega_rad_s, y)))

    def eigenvalue_at(self, mode: int, omega_rad_s: float) -> complex:
        lam = self.eigenvalues[:, mode - 1]
        return complex(np.interp(omega_rad_s, self.omega_rad_s, lam.real),
                       np.interp(omega_rad_s, self.omega_rad_s, lam.imag))

    def for_mode(self, mode: int) -> list:
        return [z for z in self.zones if z.mode == mode]

    @property
    def modes(self) -> list[int]:
        """Elastic modes with positive frequency (one per conjugate pair), 1-based."""
        return [j + 1 for j in range(len(self.reference_hz)) if self.reference_hz[j] > 0]

    def to_dict(self) -> dict:
        return {'model_hash': self.model_hash, 'key': self.key,
                'settings': asdict(self.settings),
                'zones': [asdict(z) | {'label': z.label} for z in self.zones]}


def _cause(mode_idx: int, harmonic: int, omega: float, lam: np.ndarray, ref_hz: np.ndarray,
           elastic: np.ndarray) -> tuple[str, int | None]:
    """Name the mechanism from the families: which family does w_j + k Omega meet?"""
    j = mode_idx
    target = lam[j].imag + harmonic * omega
    cands = [l for l in elastic if l != j or harmonic != 0]
    dist = np.array([abs(lam[l].imag - target) for l in cands])
    l = cands[int(np.argmin(dist))]
    tol = 0.25 * omega
    a = j + 1
    if dist.min() > tol:
        return (f'harmonic {harmonic:+d} of w{a}: parametric modulation, no family coincidence',
                None)
    k = abs(harmonic)
    kk = '' if k == 1 else f'{k} '
    pos_l = ref_hz[l] > 0
    if not pos_l and abs(ref_hz[l] + ref_hz[j]) < 1e-9 * max(abs(ref_hz[j]), 1):
        return (f'2 w{a} = {kk}Omega (principal parametric)', l + 1)
    if pos_l:
        sign = '+' if harmonic > 0 else '-'
        return (f'w{a} {sign} {kk}Omega = w{l + 1} (combination, difference type)', l + 1)
    # l is the negative-frequency partner of some mode m: w_j + w_m = |k| Omega
    m = l          # partner index of negative frequency; its positive mode is the one before
    mpos = m - 1 if m >= 1 and ref_hz[m - 1] > 0 else m
    return (f'w{a} + w{mpos + 1} = {kk}Omega (combination, sum type)', mpos + 1)


def _intervals(mask: np.ndarray):
    """(start, stop) index pairs of True runs."""
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0] - 1))


class _Solver:
    """Direct basis evaluation at any Omega (path-independent selection), for refinement."""

    def __init__(self, reduction, n):
        self.reduction, self.n = reduction, n
        self.refs = ModeReferences.of(reduction)
        self.ah = reduction.state_harmonics(2 * n)
        self.cache = {}

    def basis(self, om):
        om = float(om)
        if om not in self.cache:
            self.cache[om] = solve_basis(self.reduction, self.n, om, self.refs,
                                         state_harmonics=self.ah)
        return self.cache[om]

    def log_nf(self, j, k, om):
        return float(np.log(self.basis(om).nf[j, self.n + k]))


def _edge(f, a, b, fa, fb):
    """Root of f between grid points a, b (signs differ); linear guess if brentq fails."""
    try:
        return brentq(f, a, b, xtol=1e-6 * max(abs(a), 1.0))
    except (ValueError, RuntimeError):
        return a + (b - a) * fa / (fa - fb)


def build_zone_map(reduction, settings: ZoneSettings, model_hash: str = '',
                   progress: bool = False) -> ZoneMap:
    """Sweep the range and extract parametric, instability and forced zones."""
    settings.validate()
    lo, hi = settings.omega_min_rad_s, settings.omega_max_rad_s
    if lo is None or hi is None or not 0 < lo < hi:
        raise ValueError(f'omega range [{lo}, {hi}] rad/s: need 0 < min < max')
    n = settings.harmonics
    grid = np.arange(lo, hi + 0.5 * settings.step_rad_s, settings.step_rad_s)
    grid = grid[grid <= hi + 1e-9]
    res: SweepResult = ContinuationTracker(reduction, n).sweep(grid, progress=progress,
                                                                desc='zone map')
    solver = _Solver(reduction, n)
    ref = res.reference_hz
    elastic = np.nonzero(ref != 0)[0]
    positive = [j for j in elastic if ref[j] > 0]
    zones = []
    # NF = 1 to rounding where two families lock (equal mixes inside a tongue): not below it
    thr = np.log(settings.nf_warn) - 1e-6

    # parametric zones: NF_(j,k) < nf_warn
    for j in positive:
        for k in [kk for kk in range(-settings.k_max, settings.k_max + 1) if kk != 0]:
            y = np.log(res.nf[:, j, n + k])
            cand = list(_intervals(y < thr))
            # local minima just above the threshold between grid points: refine them too
            for i in range(1, len(y) - 1):
                if y[i] <= y[i - 1] and y[i] <= y[i + 1] and thr <= y[i] < thr + np.log(1.3):
                    cand.append((i, i))
            for i0, i1 in cand:
                a, b = grid[max(i0 - 1, 0)], grid[min(i1 + 1, len(grid) - 1)]
                r = minimize_scalar(lambda w: solver.log_nf(j, k, w), bounds=(a, b),
                                    method='bounded', options={'xatol': 1e-3})
                w_min, y_min = float(r.x), float(r.fun)
                i_best = i0 + int(np.argmin(y[i0:i1 + 1]))
                if y[i_best] < y_min:
                    w_min, y_min = float(grid[i_best]), float(y[i_best])
                if y_min >= thr:
                    continue
                f = lambda w: solver.log_nf(j, k, w) - thr  # noqa: E731
                e_lo = grid[0] if i0 == 0 and y[0] < thr else _edge(
                    f, grid[max(i0 - 1, 0)], w_min, y[max(i0 - 1, 0)] - thr, y_min - thr)
                e_hi = grid[-1] if i1 == len(grid) - 1 and y[-1] < thr else _edge(
                    f, w_min, grid[min(i1 + 1, len(grid) - 1)], y_min - thr,
                    y[min(i1 + 1, len(grid) - 1)] - thr)
                if any(z.kind == 'parametric' and z.mode == j + 1 and z.harmonic == k
                       and z.contains(w_min) for z in zones):
                    continue
                lam = solver.basis(w_min).eigenvalues
                cause, partner = _cause(j, k, w_min, lam, ref, elastic)
                zones.append(Zone('parametric', j + 1, k, float(e_lo), float(e_hi), w_min,
                                  cause, nf_min=float(np.exp(y_min)), partner=partner,
                                  mode_hz=float(ref[j])))

    # instability zones: Re(lambda) > 0 of any elastic basis eigenvalue
    re = res.eigenvalues.real[:, elastic]
    for i0, i1 in _intervals(re.max(axis=1) > 0):
        sl = slice(i0, i1 + 1)
        col = int(np.argmax(re[sl].max(axis=0)))
        j = int(elastic[col])
        i_w = i0 + int(np.argmax(re[sl, col]))
        w_worst, growth = float(grid[i_w]), float(re[i_w, col])

        def g(w):
            return float(solver.basis(w).eigenvalues.real[elastic].max())
        e_lo = grid[0] if i0 == 0 else _edge(g, grid[i0 - 1], grid[i0], re[i0 - 1].max(),
                                             re[i0].max())
        e_hi = grid[-1] if i1 == len(grid) - 1 else _edge(g, grid[i1], grid[i1 + 1],
                                                          re[i1].max(), re[i1 + 1].max())
        lam = res.eigenvalues[i_w]
        # the partner family: same Im mod Omega, different Re (coalescence)
        best, kbest = None, 0
        for l in elastic:
            if l == j:
                continue
            d = (lam[l].imag - lam[j].imag) / w_worst
            kk = int(np.rint(d))
            if abs(d - kk) < 0.05 and (best is None or abs(lam[l].real - lam[j].real) > 0):
                best, kbest = l, kk
        mpos = j if ref[j] > 0 else j - 1
        if best is not None:
            cause, partner = _cause(j, kbest, w_worst, lam, ref, elastic)
            cause = cause.replace('(principal parametric)', '(principal parametric, unstable)')
            cause = cause.replace('type)', 'type, unstable)')
        else:
            cause, partner = f'w{j + 1} unstable (Re lambda > 0)', None
        zones.append(Zone('instability', mpos + 1, kbest, float(e_lo), float(e_hi), w_worst,
                          cause, growth_rate_per_s=growth, partner=partner,
                          mode_hz=float(ref[mpos])))

    # forced coincidences: k Omega = w_j(Omega) within the band
    for j in positive:
        w = res.eigenvalues[:, j].imag
        for k in range(1, settings.k_forced + 1):
            dev = (k * grid - w) / w
            for i0, i1 in _intervals(np.abs(dev) <= settings.forced_band):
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
                e_lo = max(wj * (1 - settings.forced_band) / k, grid[0])
                e_hi = min(wj * (1 + settings.forced_band) / k, grid[-1])
                hz = wj / TWO_PI
                zones.append(Zone('forced', j + 1, k, float(e_lo), float(e_hi), float(w_c),
                                  f'{k} x mesh = {hz:.0f} Hz mode (forced)',
                                  mode_hz=float(ref[j])))
    zones.sort(key=lambda z: (z.omega_worst_rad_s, z.mode))
    return ZoneMap(zones, settings, model_hash, zone_key(model_hash, settings), res.omega_rad_s,
                   res.nf, res.eigenvalues, ref)


def zone_key(model_hash: str, settings: ZoneSettings) -> str:
    text = json.dumps({'model': model_hash, 'settings': asdict(settings), 'v': 1},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def default_cache_dir() -> Path:
    import os
    base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
    return Path(base) / 'gear_modal_ros'


def save_zone_map(zmap: ZoneMap, path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + '.tmp.npz')
    np.savez_compressed(tmp, meta=json.dumps(zmap.to_dict()), omega_rad_s=zmap.omega_rad_s,
                        nf=zmap.nf, eigenvalues=zmap.eigenvalues, reference_hz=zmap.reference_hz)
    tmp.replace(p)       # atomic: a reader never sees half a file
    return p


def load_zone_map(path) -> ZoneMap:
    with np.load(path, allow_pickle=False) as d:
        meta = json.loads(str(d['meta']))
        zones = []
        for z in meta['zones']:
            z = dict(z)
            z.pop('label', None)
            zones.append(Zone(**z))
        return ZoneMap(zones, ZoneSettings(**meta['settings']), meta['model_hash'], meta['key'],
                       d['omega_rad_s'], d['nf'], d['eigenvalues'], d['reference_hz'])


def zone_map_for(model, settings: ZoneSettings, cache_dir=None, progress=False,
                 use_cache: bool = True) -> tuple[ZoneMap, bool]:
    """The model's zone map, from the disk cache when the key matches. Returns (map, cached)."""
    s = ZoneSettings(**asdict(settings))
    if s.omega_min_rad_s is None or s.omega_max_rad_s is None:
        if model.operating_range_rad_s is None:
            raise ValueError('no mesh-frequency range: give omega_min/max_rad_s or the model\'s '
                             'operating_range_rad_s')
        s.omega_min_rad_s = s.omega_min_rad_s or model.operating_range_rad_s[0]
        s.omega_max_rad_s = s.omega_max_rad_s or model.operating_range_rad_s[1]
    s.validate()
    key = zone_key(model.hash, s)
    path = Path(cache_dir or default_cache_dir()) / f'zones-{key}.npz'
    if use_cache and path.is_file():
        try:
            zm = load_zone_map(path)
            if zm.key == key:
                return zm, True
        except (OSError, ValueError, KeyError, TypeError):
            pass                 # unreadable cache entry: rebuild it
    zm = build_zone_map(model.system().elastic(), s, model.hash, progress=progress)
    if use_cache:
        try:
            save_zone_map(zm, path)
        except OSError:
            pass                 # a read-only cache only costs a rebuild next time
    return zm, False
