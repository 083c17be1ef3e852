"""Fleet files, bag and settings keys, and the fleet's result store (Parquet + DuckDB).

A fleet file (YAML) maps turbines to their bags and settings::

    params: ../config/monitor.yaml      # default ros__parameters file (relative to this file)
    turbines:
      T01:
        bags: [bags/T01/*]              # rosbag2 directories, .mcap files, globs
      T02:
        params: t02.yaml                # this turbine's parameters
        model: models/t02.yaml          # replaces the parameters' model_file
        bags: [bags/T02/day_1, bags/T02/day_2]

The store keeps one folder per replayed bag, ``bags/<key>/``, named by the bag's content hash,
the settings hash (model file content included) and the turbine, written atomically (a temporary folder
renamed when complete), so an interrupted run resumes and a bag replayed with the same
settings is never replayed again. Its Parquet tables are the union over the bags; DuckDB views
over them are in ``fleet.duckdb`` (:func:`write_views`).
"""
from __future__ import annotations

import glob
import hashlib
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import GearModalError
from .bag import bag_files
from .params import load_params_file

__all__ = ['FleetError', 'FleetBag', 'load_fleet', 'bag_key', 'settings_key', 'TABLES',
           'table_schema', 'ResultStore', 'write_views']

#: the per-bag tables (one Parquet file each in a bag's folder)
TABLES = ('bags', 'exposure', 'levels', 'histograms', 'changes', 'events')
#: settings that do not change a replay's result (where outputs go, how they are logged)
_NOT_IN_KEY = {'output_dir', 'mcap_enabled', 'rerun_enabled', 'rerun_connect',
               'rerun_rotate_s', 'mcap_max_bytes', 'mcap_chunk_bytes', 'hardware_id'}
_KEY_VERSION = 1                # bump when the replay or the tables change meaning


class FleetError(GearModalError):
    """A fleet file is invalid; the message names the entry."""


@dataclass
class FleetBag:
    """One bag of one turbine, with the settings to replay it with."""

    turbine: str
    path: Path
    settings: object                  # MonitorSettings
    model_file: str = ''
    key: str = ''                     # bag content + settings (set by load_fleet)
    bag_hash: str = ''
    settings_hash: str = ''
    notes: list = field(default_factory=list)


def _as_list(v, where: str) -> list:
    if isinstance(v, str):
        return [v]
    if isinstance(v, list) and all(isinstance(x, str) for x in v):
        return v
    raise FleetError(f'{where}: expected a path or a list of paths')


def _expand(base: Path, pattern: str, where: str) -> list[Path]:
    """Bag paths of one entry: a glob (sorted) or a path; a rosbag2 directory or .mcap."""
    p = Path(pattern).expanduser()
    p = p if p.is_absolute() else base / p
    hits = sorted(Path(h) for h in glob.glob(str(p))) if glob.has_magic(str(p)) else [p]
    # a glob over a folder of bags may also match their metadata or other files: keep bags
    hits = [h for h in hits if h.is_dir() or h.suffix == '.mcap' or not glob.has_magic(str(p))]
    if not hits:
        raise FleetError(f'{where}: {pattern!r} matches no bag')
    return hits


def load_fleet(path) -> list[FleetBag]:
    """The bags of a fleet file with their settings, keys and hashes.

    Raises
    ------
    FleetError
        The file, an entry, a parameters file or a model file is invalid or missing.
    """
    import yaml
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise FleetError(f'{path}: cannot read the fleet file ({exc})') from None
    if not isinstance(data, dict) or not isinstance(data.get('turbines'), dict):
        raise FleetError(f'{path}: expected a mapping with "turbines:" (name -> bags)')
    unknown = set(data) - {'params', 'model', 'turbines'}
    if unknown:
        raise FleetError(f'{path}: unknown keys {", ".join(sorted(unknown))} (params, '
                         'model, turbines)')
    base, out = path.parent, []
    for name, entry in data['turbines'].items():
        where = f'{path}: turbines.{name}'
        if not isinstance(entry, dict) or 'bags' not in entry:
            raise FleetError(f'{where}: expected a mapping with "bags:"')
        bad = set(entry) - {'params', 'model', 'bags'}
        if bad:
            raise FleetError(f'{where}: unknown keys {", ".join(sorted(bad))}')
        settings, model = _turbine_settings(base, entry, data, where)
        s_hash = settings_key(settings, model)
        t_hash = hashlib.blake2b(str(name).encode(), digest_size=3).hexdigest()
        for pattern in _as_list(entry['bags'], f'{where}.bags'):
            for bag in _expand(base, pattern, f'{where}.bags'):
                b_hash = bag_key(bag)
                out.append(FleetBag(str(name), bag, settings, model,
                                    f'{b_hash}-{s_hash}-{t_hash}', b_hash, s_hash))
    if not out:
        raise FleetError(f'{path}: no turbine has a bag')
    return out


def _path_entry(v, where: str) -> str | None:
    if v is not None and not isinstance(v, str):
        raise FleetError(f'{where}: expected a path, got {type(v).__name__}')
    return v


def _turbine_settings(base: Path, entry: dict, data: dict, where: str):
    params = _path_entry(entry.get('params', data.get('params')), f'{where}.params')
    if params is None:
        raise FleetError(f'{where}: no "params" (the turbine\'s or the fleet\'s)')
    params = Path(params) if Path(params).is_absolute() else base / params
    try:
        settings = load_params_file(params)
    except GearModalError as exc:
        raise FleetError(f'{where}: {exc}') from None
    model = _path_entry(entry.get('model', data.get('model')), f'{where}.model')
    if model is not None:
        model = Path(model) if Path(model).is_absolute() else base / model
        if not model.is_file():
            raise FleetError(f'{where}: model file {model} not found')
        settings = settings.replace(model_file=str(model.resolve()))
    return settings, settings.session.model_file


def _digest(paths) -> str:
    h = hashlib.blake2b(digest_size=8)
    for p in paths:
        with open(p, 'rb') as f:
            h.update(hashlib.file_digest(f, 'blake2b').digest())
    return h.hexdigest()


def bag_key(path) -> str:
    """A hash of the bag's content (its .mcap files and metadata, not their names or
    times): the same recording copied elsewhere has the same key.

    Raises
    ------
    FleetError
        Not a bag (no such path, no .mcap files).
    """
    try:
        files = bag_files(path)
    except GearModalError as exc:
        raise FleetError(f'bag {path}: {exc}') from None
    meta = Path(path) / 'metadata.yaml'
    return _digest(files + ([meta] if meta.is_file() else []))


def settings_key(settings, model_file: str = '') -> str:
    """A hash of everything that decides a replay's result: the settings (not where outputs
    go), the model file's content and the store's version."""
    flat = {k: v for k, v in settings.to_flat().items() if k not in _NOT_IN_KEY}
    flat.pop('model_file', None)
    text = json.dumps({'settings': flat, 'v': _KEY_VERSION}, sort_keys=True, default=str)
    h = hashlib.blake2b(text.encode(), digest_size=8)
    if model_file:
        h.update(Path(model_file).read_bytes())
    return h.hexdigest()


def table_schema(name: str):
    """The pyarrow schema of one of :data:`TABLES`."""
    return _schemas()[name]


def _schemas():
    import pyarrow as pa
    s, f, i, b = pa.string(), pa.float64(), pa.int64(), pa.bool_()
    common = [('turbine', s), ('bag', s), ('key', s)]
    return {name: pa.schema(cols) for name, cols in {
        'bags': common + [('status', s), ('reason', s), ('problems', s), ('samples', i),
                          ('skipped', i), ('start_ns', i), ('duration_s', f), ('wall_s', f),
                          ('model_hash', s), ('bag_hash', s), ('settings_hash', s)],
        'exposure': common + [('mode', i), ('zone', s), ('kind', s), ('harmonic', i),
                              ('cause', s), ('omega_lo_rad_s', f), ('omega_hi_rad_s', f),
                              ('monitored', b), ('time_inside_s', f), ('entries', i),
                              ('time_warned_s', f), ('min_margin_rad_s', f),
                              ('min_nf_inside', f)],
        'levels': common + [('mode', i), ('level', s), ('seconds', f)],
        'histograms': common + [('quantity', s), ('bin_lo', f), ('bin_hi', f), ('seconds', f)],
        'changes': common + [('t_s', f), ('mode', i), ('label', s), ('old', i), ('new', i),
                             ('message', s)],
        'events': common + [('t_s', f), ('mode', i), ('label', s), ('event', s), ('cause', s),
                            ('omega_rad_s', f), ('shaft_rpm', f), ('informational', b)],
    }.items()}



class ResultStore:
    """The fleet's results: ``<root>/bags/<key>/<table>.parquet`` and ``done.json``.

    Parameters
    ----------
    root : path-like
    """

    def __init__(self, root):
        self.root = Path(root)
        (self.root / 'bags').mkdir(parents=True, exist_ok=True)

    def clear_partial(self) -> int:
        """Remove the staging folders of writes an interrupted run left (``.<key>.<pid>.tmp``,
        never renamed into place: not results); returns how many."""
        stale = list((self.root / 'bags').glob('.*.tmp'))
        for d in stale:
            shutil.rmtree(d, ignore_errors=True)
        return len(stale)

    def folder(self, key: str) -> Path:
        return self.root / 'bags' / key

    def done(self, key: str) -> bool:
        """A complete result for this key is stored."""
        return (self.folder(key) / 'done.json').is_file()

    def write(self, key: str, tables: dict, summary: dict) -> Path:
        """Store one bag's tables (name -> pyarrow Table) atomically."""
        import pyarrow.parquet as pq
        final = self.folder(key)
        tmp = final.with_name(f'.{key}.{os.getpid()}.tmp')
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        for name in TABLES:
            pq.write_table(tables[name], tmp / f'{name}.parquet')
        (tmp / 'done.json').write_text(json.dumps(summary, indent=1, default=str))
        shutil.rmtree(final, ignore_errors=True)        # an incomplete earlier attempt
        os.replace(tmp, final)
        return final

    def summary(self, key: str) -> dict:
        return json.loads((self.folder(key) / 'done.json').read_text())


def write_views(root, keys: list[str]) -> Path:
    """``<root>/fleet.duckdb``: one view per table over the given bags' Parquet files, plus
    ``zone_exposure`` (per turbine and zone, summed over bags) and ``turbine_levels``.

    Returns
    -------
    Path
        The database file.
    """
    import duckdb
    root = Path(root)
    db = root / 'fleet.duckdb'
    tmp = root / '.fleet.duckdb.tmp'
    tmp.unlink(missing_ok=True)
    con = duckdb.connect(str(tmp))
    try:
        for name in TABLES:
            files = [_empty_table(root, name)] + [
                (root / 'bags' / k / f'{name}.parquet').resolve() for k in keys]
            listing = ', '.join("'" + str(f).replace("'", "''") + "'" for f in files)
            con.execute(f'CREATE VIEW {name} AS SELECT * FROM read_parquet([{listing}], '
                        'union_by_name = true)')
        con.execute(_ZONE_EXPOSURE)
        con.execute(_TURBINE_LEVELS)
    finally:
        con.close()
    os.replace(tmp, db)
    return db


def _empty_table(root: Path, name: str) -> Path:
    """A Parquet file with the table's columns and no rows: the views have their columns
    even for a fleet without results."""
    import pyarrow.parquet as pq
    path = (root / 'schema' / f'{name}.parquet').resolve()
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table_schema(name).empty_table(), path)
    return path


_ZONE_EXPOSURE = """
CREATE VIEW zone_exposure AS
SELECT turbine, mode, zone, kind, cause, any_value(monitored) AS monitored,
       sum(time_inside_s) AS time_inside_s, sum(entries) AS entries,
       sum(time_warned_s) AS time_warned_s, min(min_margin_rad_s) AS min_margin_rad_s,
       min(min_nf_inside) AS min_nf_inside, count(*) AS bags
FROM exposure GROUP BY turbine, mode, zone, kind, cause
"""

_TURBINE_LEVELS = """
CREATE VIEW turbine_levels AS
SELECT turbine, mode, level, sum(seconds) AS seconds FROM levels GROUP BY turbine, mode, level
"""
