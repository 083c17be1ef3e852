"""Fleet files, bag and settings keys, and the fleet's result store (Parquet + DuckDB).

A fleet file (YAML) maps turbines to their bags and settings::

    params: ../config/monitor.yaml      # default ros__parameters file (relative to this file)
    turbines:
      T01:
        bags: [bags/T01/*]              # rosbag2 directories, .mcap or .db3 files, globs
      T02:
        params: t02.yaml                # this turbine's parameters
        model: models/t02.yaml          # replaces the parameters' model_file
        bags: [bags/T02/day_1, bags/T02/day_2]

Every path a fleet file names or a glob matches is one :class:`FleetBag`, in the file's
order: a path that cannot be read as a bag (missing, a device, a symlink loop, a folder
without bag files, a folder the glob could not look into) carries its ``error``; a bag whose
content, settings and turbine equal an earlier one's carries ``duplicate_of`` (that path) and
is replayed once. A glob keeps, of what it matches, folders, ``.mcap`` and ``.db3`` files and
symlinks that cannot be followed (other files, e.g. metadata.yaml, are no bags).

The store keeps one folder per replayed bag, ``bags/<key>/``, named by the bag's content hash,
the settings hash (model file content included) and the turbine, written atomically (a
temporary folder renamed when complete), so an interrupted run resumes and a bag replayed with
the same settings is never replayed again. ``paths.parquet``, rewritten by each run, is the
fleet's ``bags`` table: one row per path (replayed, failed, duplicate). The other Parquet
tables are the union over the stored bags; DuckDB views over them are in ``fleet.duckdb``
(:func:`write_views`).
"""
from __future__ import annotations

import fnmatch
import glob
import hashlib
import json
import os
import shutil
import stat
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import FleetError, GearModalError
from .bag import bag_files
from .params import load_params_file

__all__ = ['FleetError', 'FleetBag', 'load_fleet', 'bag_key', 'settings_key', 'TABLES',
           'table_schema', 'table_of', 'ResultStore', 'write_views']

#: the per-bag tables (one Parquet file each in a bag's folder)
TABLES = ('bags', 'exposure', 'levels', 'histograms', 'changes', 'events', 'rejections')
#: what a glob keeps of the files it matches (folders are kept too)
BAG_SUFFIXES = ('.mcap', '.db3')
#: settings that do not change a replay's result (where outputs go, how they are logged)
_NOT_IN_KEY = {'output_dir', 'mcap_enabled', 'rerun_enabled', 'rerun_connect',
               'rerun_rotate_s', 'mcap_max_bytes', 'mcap_chunk_bytes', 'hardware_id'}
_KEY_VERSION = 2                # bump when the replay or the tables change meaning
# 2: bags.rejected, bags.time_reversals, bags.duplicate_of and the rejections table


@dataclass
class FleetBag:
    """One bag of one turbine, with the settings to replay it with."""

    turbine: str
    path: Path
    settings: object                  # MonitorSettings
    model_file: str = ''
    key: str = ''                     # bag content + settings (set by load_fleet; '' if error)
    bag_hash: str = ''
    settings_hash: str = ''
    notes: list = field(default_factory=list)
    error: str = ''                   # why the path cannot be read as a bag (never replayed)
    duplicate_of: str = ''            # the earlier path with the same key (replayed once)


def _as_list(v, where: str) -> list:
    if isinstance(v, str):
        return [v]
    if isinstance(v, list) and all(isinstance(x, str) for x in v):
        return v
    raise FleetError(f'{where}: expected a path or a list of paths')


def _expand(base: Path, pattern: str, where: str) -> list[tuple[Path, str]]:
    """Bag paths of one entry, each with why it is no readable bag ('' if it may be one): a
    path as given, or a glob's matches (sorted) that may be bags and the folders it could not
    look into.

    Raises
    ------
    FleetError
        A glob that matches nothing (and met no folder it could not look into).
    """
    p = Path(pattern).expanduser()
    p = p if p.is_absolute() else base / p
    if not glob.has_magic(str(p)):
        return [(p, '')]
    hits, blind = _glob(p)
    out = sorted((h, why) for h in hits if (why := _candidate(h)) is not None)
    out += [(d, f'cannot be looked into for {pattern!r} ({why}): the bags in it, if any, '
                'are not known') for d, why in sorted(blind)]
    if not out:
        raise FleetError(f'{where}: {pattern!r} matches no bag')
    return out


def _glob(pattern: Path) -> tuple[list[Path], list[tuple[Path, str]]]:
    """The matches of an absolute glob ``pattern`` (as :func:`glob.glob`: hidden names only
    for a part that starts with a dot) and the folders on the way that could not be listed or
    examined (folder, why): glob.glob says nothing about those."""
    parts = pattern.parts
    current, blind = [Path(parts[0])], []
    for i, part in enumerate(parts[1:], 1):
        found = []
        for d in current:
            if not glob.has_magic(part):
                found.append(d / part)
                continue
            try:
                names = os.listdir(d)
            except OSError as exc:
                blind.append((d, exc.strerror or str(exc)))
                continue
            found += [d / n for n in fnmatch.filter(names, part)
                      if not n.startswith('.') or part.startswith('.')]
        if i == len(parts) - 1:
            return [f for f in found if os.path.lexists(f)], blind
        current = []
        for f in found:                             # folders to look into
            try:
                if stat.S_ISDIR(os.stat(f).st_mode):
                    current.append(f)
            except (FileNotFoundError, NotADirectoryError):
                pass
            except OSError as exc:                  # a symlink loop, no permission
                blind.append((f, exc.strerror or str(exc)))
    return current, blind


def _candidate(path: Path) -> str | None:
    """For a glob's match: '' if it may be a bag (a folder, an .mcap or .db3 file of any
    kind), why it cannot be one if it is a symlink that cannot be followed, else None (another
    file: no bag)."""
    try:
        st = os.stat(path)
    except OSError as exc:
        return f'a symlink that cannot be followed ({exc.strerror or exc})'
    return '' if stat.S_ISDIR(st.st_mode) or path.suffix in BAG_SUFFIXES else None


def load_fleet(path) -> list[FleetBag]:
    """The bags of a fleet file with their settings, keys and hashes.

    Parameters
    ----------
    path : path-like
        The fleet file (YAML, see module).

    Returns
    -------
    list of FleetBag
        Every path its entries name or their globs match, in the file's order (a path named
        twice for one turbine: once): a bag to replay; one that cannot be read as a bag
        (``error`` set, no key); or a ``duplicate_of`` an earlier one (same key).

    Raises
    ------
    FleetError
        The file, an entry, a parameters file or a model file is invalid or missing, or a
        glob matches nothing. A bag path that cannot be read is no error (see ``error``).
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
        out += _turbine_bags(base, str(name), entry, data, where)
    if not out:
        raise FleetError(f'{path}: no turbine has a bag')
    _mark_duplicates(out)
    return out


def _turbine_bags(base: Path, name: str, entry: dict, data: dict, where: str) -> list:
    """One turbine's FleetBags: every path its entries name or match, once each, keyed (or
    with the error that keeps it from being a bag)."""
    settings, model = _turbine_settings(base, entry, data, where)
    s_hash = settings_key(settings, model)
    t_hash = hashlib.blake2b(name.encode(), digest_size=3).hexdigest()
    out, seen = [], set()
    for pattern in _as_list(entry['bags'], f'{where}.bags'):
        for bag, error in _expand(base, pattern, f'{where}.bags'):
            norm = os.path.normpath(bag)
            if norm in seen:                        # the same path named twice: one row
                continue
            seen.add(norm)
            b = FleetBag(name, bag, settings, model, settings_hash=s_hash, error=error)
            if not error:
                try:
                    b.bag_hash = bag_key(bag)
                    b.key = f'{b.bag_hash}-{s_hash}-{t_hash}'
                except FleetError as exc:         # the row names the path already
                    b.error = str(exc).removeprefix(f'{bag}: ')
            out.append(b)
    return out


def _mark_duplicates(bags: list):
    """``duplicate_of`` of every bag whose key an earlier one has (that one's path)."""
    first = {}
    for b in bags:
        if b.key:
            b.duplicate_of = str(first[b.key].path) if b.key in first else ''
            first.setdefault(b.key, b)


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
        h.update(_file_digest(Path(p)))
    return h.hexdigest()


def _file_digest(path: Path) -> bytes:
    """The content hash of one file. A file that cannot be read (not a regular file, no
    permission) is named, with its kind and size, instead: the bag still has a key (which
    changes once the file can be read), and its replay says what is wrong. Never blocks on a
    FIFO (opened non-blocking, checked again after opening)."""
    try:
        st = os.stat(path)
        if stat.S_ISREG(st.st_mode):
            fd = os.open(path, os.O_RDONLY | getattr(os, 'O_NONBLOCK', 0)
                         | getattr(os, 'O_CLOEXEC', 0))
            with os.fdopen(fd, 'rb') as f:
                if stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                    return hashlib.file_digest(f, 'blake2b').digest()
        why = f'mode {stat.S_IFMT(st.st_mode):o}, {st.st_size} bytes'
    except OSError as exc:
        why = f'errno {exc.errno}'
    return hashlib.blake2b(f'unreadable {path.name}: {why}'.encode('utf-8', 'replace')).digest()


def bag_key(path) -> str:
    """A hash of the bag's content (its .mcap or .db3 files, their sqlite write-ahead logs and
    metadata, not their names or times): the same recording copied elsewhere has the same key.

    Parameters
    ----------
    path : path-like
        A rosbag2 directory, an .mcap or a .db3 file.

    Returns
    -------
    str
        16 hex digits.

    Raises
    ------
    FleetError
        Not a bag (no such path, not a regular file or directory, no bag files in it, a folder
        that cannot be listed); the message is the reader's, naming the path.
    """
    try:
        files = bag_files(path)
    except GearModalError as exc:
        raise FleetError(str(exc)) from None
    extra = [Path(f'{f}-wal') for f in files] + [Path(path) / 'metadata.yaml']
    return _digest(files + [f for f in extra if os.path.lexists(f)])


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
                          ('skipped', i), ('rejected', i), ('time_reversals', i),
                          ('start_ns', i), ('duration_s', f), ('wall_s', f),
                          ('model_hash', s), ('bag_hash', s), ('settings_hash', s),
                          ('duplicate_of', s)],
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
        'rejections': common + [('reason', s), ('count', i)],
    }.items()}


def table_of(name: str, rows: list[dict]):
    """One of :data:`TABLES` as a pyarrow Table from its rows (dicts with every column).
    Text that is not valid UTF-8 (a path of undecodable bytes, kept by Python as surrogate
    escapes) is stored with those bytes as ``\\xNN`` escapes: Arrow strings are UTF-8.

    Parameters
    ----------
    name : str
        The table (see :func:`table_schema`).
    rows : list of dict
        Column -> value.

    Returns
    -------
    pyarrow.Table
    """
    import pyarrow as pa
    schema = table_schema(name)
    text = {f.name for f in schema if pa.types.is_string(f.type)}
    return pa.table({n: [_utf8(r[n]) if n in text else r[n] for r in rows]
                     for n in schema.names}, schema=schema)


def _utf8(v):
    if not isinstance(v, str):
        return v
    return v.encode('utf-8', 'surrogateescape').decode('utf-8', 'backslashreplace')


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


def write_views(root, keys: list[str], bag_rows: list[dict] | None = None) -> Path:
    """``<root>/fleet.duckdb``: one view per table over the given bags' Parquet files, plus
    ``zone_exposure`` (per turbine and zone, summed over bags) and ``turbine_levels``.

    Parameters
    ----------
    root : path-like
        The store.
    keys : list of str
        The stored bags the views cover.
    bag_rows : list of dict or None
        The ``bags`` table, one row per path of the fleet (see :func:`load_fleet`): written
        to ``<root>/paths.parquet`` (replaced), the ``bags`` view then reads that alone (its
        ``bag`` is the path as listed now; the other tables name the path a bag was first
        replayed from: join on ``key``). None: ``bags`` is the stored bags' own rows.

    Returns
    -------
    Path
        The database file.
    """
    import duckdb
    root = Path(root)
    listing = None if bag_rows is None else _write_path_rows(root, bag_rows)
    db = root / 'fleet.duckdb'
    tmp = root / '.fleet.duckdb.tmp'
    tmp.unlink(missing_ok=True)
    con = duckdb.connect(str(tmp))
    try:
        for name in TABLES:
            files = [_empty_table(root, name)]
            if name == 'bags' and listing is not None:
                files.append(listing)
            else:
                files += [(root / 'bags' / k / f'{name}.parquet').resolve()
                          for k in dict.fromkeys(keys)]
            quoted = ', '.join("'" + str(f).replace("'", "''") + "'" for f in files)
            con.execute(f'CREATE VIEW {name} AS SELECT * FROM read_parquet([{quoted}], '
                        'union_by_name = true)')
        con.execute(_ZONE_EXPOSURE)
        con.execute(_TURBINE_LEVELS)
    finally:
        con.close()
    os.replace(tmp, db)
    return db


def _write_path_rows(root: Path, rows: list[dict]) -> Path:
    """``<root>/paths.parquet`` (``bags`` rows), written to a temporary file and renamed."""
    import pyarrow.parquet as pq
    path, tmp = root / 'paths.parquet', root / '.paths.parquet.tmp'
    pq.write_table(table_of('bags', rows), tmp)
    os.replace(tmp, path)
    return path.resolve()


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
