"""Zone-map cache on disk: one ``.npz`` per (model hash, zone settings), written atomically.

The map itself is built by :func:`gear_modal_ros.monitor.zones.build_zone_map`; this module only
stores and finds it, so a cache test needs no map build.
"""
from __future__ import annotations

import json
import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import SettingsError
from ..monitor.settings import ZoneSettings
from ..monitor.cross_zones import cross_sweep, cross_zones, stage_pair
from ..monitor.zone_data import DrivetrainZoneMap, stage_text
from ..monitor.zones import Zone, ZoneMap, build_zone_map, zone_key
from .progress import bar

__all__ = ['zone_key', 'default_cache_dir', 'save_zone_map', 'load_zone_map', 'zone_map_for',
           'cached']


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/gear_modal_ros`` (default ``~/.cache/gear_modal_ros``)."""
    base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
    return Path(base) / 'gear_modal_ros'


def save_zone_map(zmap: ZoneMap, path) -> Path:
    """Write a zone map as ``.npz`` atomically (a reader never sees half a file).

    Parameters
    ----------
    zmap : ZoneMap
    path : path-like

    Returns
    -------
    Path
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(p.name + '.tmp.npz')
    np.savez_compressed(tmp, meta=json.dumps(zmap.to_dict()), omega_rad_s=zmap.omega_rad_s,
                        nf=zmap.nf, eigenvalues=zmap.eigenvalues, reference_hz=zmap.reference_hz,
                        **({} if zmap.errors is None else {'errors': zmap.errors}))
    tmp.replace(p)       # atomic: a reader never sees half a file
    return p


def load_zone_map(path) -> ZoneMap:
    """Read a zone map written by :func:`save_zone_map` (no pickles).

    Parameters
    ----------
    path : path-like

    Returns
    -------
    ZoneMap
    """
    with np.load(path, allow_pickle=False) as d:
        meta = json.loads(str(d['meta']))
        zones = []
        for z in meta['zones']:
            z = dict(z)
            z.pop('label', None)
            zones.append(Zone(**z))
        return ZoneMap(zones, ZoneSettings(**meta['settings']), meta['model_hash'], meta['key'],
                       d['omega_rad_s'], d['nf'], d['eigenvalues'], d['reference_hz'],
                       list(meta.get('notes', [])), d['errors'] if 'errors' in d else None)


def zone_map_for(model, settings: ZoneSettings, cache_dir=None, progress=False,
                 use_cache: bool = True) -> tuple[ZoneMap, bool]:
    """The model's zone map, from the disk cache when the key matches.

    Parameters
    ----------
    model : GearModel
        Its hash and operating range (for a zero range end in ``settings``) are used.
    settings : ZoneSettings
    cache_dir : path or None
        None: :func:`default_cache_dir`.
    progress : bool or callable
        True: a progress bar while a map is built and, for a drivetrain whose stages are
        built side by side, a ``zone map: <stage> done`` line per stage, both on stderr
        (stdout stays the caller's: ``gear-modal zones --json``); a callable
        ``progress(iterable, desc)`` wraps the sweep (progress reports).
    use_cache : bool
        False: always build, never write.

    Returns
    -------
    (ZoneMap, bool)
        The map and whether it came from the cache.
    """
    s = settings.resolved(model.operating_range_rad_s)
    if model.is_drivetrain:
        return _drivetrain_map(model, s, cache_dir, progress, use_cache)

    def build() -> ZoneMap:
        wrap = bar if progress is True else (progress or None)
        return build_zone_map(model.system().elastic(), s, model.hash, progress=wrap)
    return cached(zone_key(model.hash, s), build, cache_dir, use_cache)


def _drivetrain_map(model, settings: ZoneSettings, cache_dir, progress, use_cache
                    ) -> tuple[DrivetrainZoneMap, bool]:
    """Each stage's map (cached on its own) over its Omega_s = scale_s Omega, the range
    and step of ``settings`` (in the first stage's Omega) scaled alike, merged. Stages not
    in the cache are built side by side (:func:`_build_stages`)."""
    scales = model.stage_scales()
    jobs = {st: (model.stage_model(st), _stage_settings(settings, st, c))
            for st, c in scales.items()}
    built = _build_stages({st: j for st, j in jobs.items()
                           if not _is_cached(j[0], j[1], cache_dir, use_cache)}, progress)
    maps, hits = {}, []
    for st, (m, s) in jobs.items():
        wrap = bar if progress is True else (progress or None)
        maps[st], hit = cached(zone_key(m.hash, s), lambda m=m, s=s, st=st: built.get(st) or
                               build_zone_map(m.system().elastic(), s, m.hash, progress=wrap),
                               cache_dir, use_cache)
        hits.append(hit)
    merged = DrivetrainZoneMap.merge(maps, scales, settings, model.hash)
    return _with_cross(merged, model, settings), all(hits)


def _with_cross(zmap: DrivetrainZoneMap, model, settings: ZoneSettings) -> DrivetrainZoneMap:
    """The map with the cross-stage sweeps and zones of ``settings.cross_stage_pairs`` (a
    lattice continuation along the map's grid: ~1 s for a GRC pair, not cached)."""
    pairs = settings.pairs()
    if not pairs:
        return zmap
    sweeps, zones = [], []
    for p in pairs:
        sw = cross_sweep(p, *stage_pair(model, p, settings.lattice_harmonics), zmap.omega_rad_s)
        sweeps.append(sw)
        rigid = len(zmap.reference_hz) - sw.nf.shape[1]      # the lattice: elastic labels
        zones += cross_zones(sw, settings, zmap.reference_hz, rigid)
    return zmap.with_cross(sweeps, zones, settings.lattice_harmonics)


def _stage_settings(settings: ZoneSettings, stage: str, scale: float) -> ZoneSettings:
    try:
        # a stage's own map does not depend on the cross-stage pairs (not in its cache key)
        return replace(settings, zone_min_rad_s=settings.zone_min_rad_s * scale,
                       zone_max_rad_s=settings.zone_max_rad_s * scale,
                       zone_step_rad_s=settings.zone_step_rad_s * scale,
                       cross_stage_pairs=[''],
                       lattice_harmonics=ZoneSettings().lattice_harmonics)
    except SettingsError as exc:
        raise SettingsError(f'{stage_text(stage)} (Omega x {scale:.4g}): {exc}') from None


def _is_cached(model, settings, cache_dir, use_cache) -> bool:
    return bool(use_cache) and _cache_path(zone_key(model.hash, settings), cache_dir).is_file()


def _cache_path(key: str, cache_dir) -> Path:
    return Path(cache_dir or default_cache_dir()) / f'zones-{key}.npz'


#: Processes that build a drivetrain's stage maps side by side (each with one BLAS thread:
#: the dense solves are too small to gain from more, and two threaded builds on two cores
#: oversubscribe them: measured 117 s against 17 s for two GRC stages).
STAGE_WORKERS = 2


def _build_stages(jobs: dict, progress) -> dict:
    """{stage: ZoneMap} of ``jobs`` ({stage: (stage model, settings)}), built in a pool of
    :data:`STAGE_WORKERS` spawned processes when there are several (one: built here)."""
    workers = min(STAGE_WORKERS, len(jobs), os.cpu_count() or 1)
    if workers < 2:
        return {}
    import concurrent.futures as cf
    import multiprocessing as mp
    out = {}
    # spawn, never fork: the caller may be a node with DDS and executor threads
    with cf.ProcessPoolExecutor(workers, mp_context=mp.get_context('spawn'),
                                initializer=_one_blas_thread) as pool:
        futs = {pool.submit(_build_one, m, s): st for st, (m, s) in jobs.items()}
        for f in cf.as_completed(futs):
            out[futs[f]] = f.result()
            if progress is True:
                print(f'zone map: {stage_text(futs[f])} done', file=sys.stderr, flush=True)
    return out


def _one_blas_thread():
    from threadpoolctl import threadpool_limits
    global _BLAS_LIMIT
    _BLAS_LIMIT = threadpool_limits(limits=1, user_api='blas')


def _build_one(model, settings):
    return build_zone_map(model.system().elastic(), settings, model.hash)


def cached(key: str, build, cache_dir=None, use_cache: bool = True) -> tuple[ZoneMap, bool]:
    """The zone map stored under ``key``, else ``build()`` stored there.

    Parameters
    ----------
    key : str
        :func:`~gear_modal_ros.monitor.zones.zone_key` of the model and settings.
    build : callable
        ``build() -> ZoneMap``, called only on a miss (absent, unreadable or another key).
    cache_dir : path or None
    use_cache : bool
        False: build and do not store.

    Returns
    -------
    (ZoneMap, bool)
        The map and whether it came from the cache.
    """
    if use_cache and cache_dir is not None and Path(cache_dir).exists() \
            and not Path(cache_dir).is_dir():
        raise SettingsError(f'zone cache {cache_dir}: exists and is not a directory')
    path = _cache_path(key, cache_dir)
    if use_cache and path.is_file():
        try:
            zm = load_zone_map(path)
            if zm.key == key:
                return zm, True
        except (OSError, ValueError, KeyError, TypeError):
            pass                 # unreadable cache entry: rebuild it
    zm = build()
    if use_cache:
        try:
            save_zone_map(zm, path)
        except OSError:
            pass                 # a read-only cache only costs a rebuild next time
    return zm, False
