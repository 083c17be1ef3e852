"""A bag path's members: the files a rosbag2 directory's metadata.yaml lists (and its
per-file message counts and compression mode), then every other ``*.mcap`` and ``*.db3`` there;
never a member that leads out of the directory (:func:`_outside`).
"""
from __future__ import annotations

import os
import stat
from pathlib import Path

import yaml

from ...errors import BagError
from .files import _Unusable, _kind, _open_regular, _why

__all__ = ['bag_files', '_bag', '_STORAGE_NAMES']

#: the storage files of a bag directory: rosbag2's MCAP and sqlite3 storages
_STORAGE_EXTS = ('.mcap', '.db3')
_STORAGE_NAMES = '.mcap or .db3'
_MAX_METADATA = 64 * 2 ** 20


def _outside(root: Path, bag: Path, rel) -> str | None:
    """Why the bag member ``rel`` is not read (it leads outside the bag directory), or None."""
    if not isinstance(rel, str) or not rel.strip():
        return 'not a file name'
    if os.path.isabs(rel):
        return 'an absolute path, outside the bag directory'
    try:
        real = (bag / rel).resolve()
    except (OSError, RuntimeError) as exc:
        return f'cannot be resolved ({_why(exc)})'
    if real != root and root not in real.parents:
        return 'it leads outside the bag directory'
    return None


def _listing(bag: Path, problems: list):
    """metadata.yaml's relative_file_paths (None without a readable metadata.yaml), its
    per-file message counts {normalised path: count} and its compression mode ('', 'file' or
    'message', lower case; rosbag2 writes upper case). Before metadata version 4 the paths
    start with the bag folder's name (rosbag2_cpp's ``resolve_relative_paths`` reads them from
    the bag's parent): that first part is dropped, so a renamed bag folder still reads."""
    meta = bag / 'metadata.yaml'
    if not os.path.lexists(meta):
        return None, {}, ''
    try:
        with _open_regular(meta) as fh:
            if os.fstat(fh.fileno()).st_size > _MAX_METADATA:
                raise _Unusable(f'larger than {_MAX_METADATA} bytes')
            info = yaml.safe_load(fh.read())['rosbag2_bagfile_information']
        listed = info['relative_file_paths']
        if not isinstance(listed, list):
            raise TypeError('relative_file_paths is not a list')
        files = info.get('files') or []
        version = info.get('version')
        mode = str(info.get('compression_mode') or '').lower()
    except (_Unusable, OSError, yaml.YAMLError, KeyError, TypeError, AttributeError,
            UnicodeDecodeError) as exc:
        why = str(exc) if isinstance(exc, _Unusable) else f'unreadable ({_why(exc)})'
        problems.append(f'metadata.yaml: {why}; every {_STORAGE_NAMES} file of the directory '
                        'read')
        return None, {}, ''
    if isinstance(version, int) and version < 4:
        listed = [_in_bag_folder(rel) for rel in listed]
    counts = {os.path.normpath(bag / e['path']): e['message_count'] for e in files
              if isinstance(e, dict) and isinstance(e.get('path'), str)
              and isinstance(e.get('message_count'), int)}
    return listed, counts, mode


def _in_bag_folder(rel):
    """A relative_file_paths entry of metadata before version 4 (``<bag folder>/<file>``)
    relative to the bag folder itself."""
    if not isinstance(rel, str) or os.path.isabs(rel):
        return rel
    parts = Path(rel).parts
    return str(Path(*parts[1:])) if len(parts) > 1 else rel


def _storage_files(bag: Path) -> list[Path]:
    """Every ``*.mcap`` and ``*.db3`` of a directory (hidden names left out, as a glob does),
    sorted; OSError if the directory cannot be listed (a glob would say nothing)."""
    return sorted(bag / n for n in os.listdir(bag)
                  if not n.startswith('.') and n.endswith(_STORAGE_EXTS))


def _members(bag: Path):
    """(files, listed message counts, problems, compression mode) of a bag directory: the
    files metadata.yaml lists, in its order (missing ones reported), then every other
    ``*.mcap`` and ``*.db3`` there (reported as not listed); a member that leads outside the
    directory is reported and not read."""
    problems: list[str] = []
    listed, counts, mode = _listing(bag, problems)
    root = bag.resolve()
    files, seen = [], set()
    for rel in listed or []:
        why = _outside(root, bag, rel)
        key = os.path.normpath(bag / rel) if isinstance(rel, str) else None
        if why:
            problems.append(f'metadata.yaml: {rel!r} not read: {why}')
        elif not os.path.lexists(bag / rel):
            problems.append(f'{rel}: listed in metadata.yaml but missing')
        elif key not in seen:
            files.append(bag / rel)
        seen.add(key)
    for f in _storage_files(bag):
        if os.path.normpath(f) in seen:
            continue
        why = _outside(root, bag, f.name)
        if why:
            problems.append(f'{f.name}: not read: {why}')
            continue
        if listed is not None:
            problems.append(f'{f.name}: not listed in metadata.yaml; read anyway')
        files.append(f)
    return files, counts, problems, mode


def _bag(path) -> tuple[Path, list, dict, list, bool, str]:
    """(path, files, listed counts, problems, single file, compression mode) of a bag path;
    BagError if it is neither a directory nor a regular file."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise BagError(f'{p}: no such bag (a rosbag2 directory, an .mcap or a .db3 file)'
                       ) from None
    except OSError as exc:
        raise BagError(f'{p}: cannot be read ({exc.strerror or exc})') from None
    if stat.S_ISDIR(st.st_mode):
        try:
            files, counts, problems, mode = _members(p)
        except OSError as exc:          # the directory cannot be listed
            raise BagError(f'{p}: cannot be read ({exc.strerror or exc})') from None
        if not files:
            raise BagError(f'{p}: no {_STORAGE_NAMES} files in this directory'
                           + (f' ({"; ".join(problems)})' if problems else ''))
        return p, files, counts, problems, False, mode
    kind = _kind(st)
    if kind:
        raise BagError(f'{p}: {kind} (a bag is a rosbag2 directory, an .mcap or a .db3 file)')
    return p, [p], {}, [], True, ''


def bag_files(path) -> list[Path]:
    """The files a bag is read from.

    Parameters
    ----------
    path : path-like
        A rosbag2 directory, one .mcap or one .db3 file.

    Returns
    -------
    list of Path
        For a directory: the files ``metadata.yaml`` lists (in its order, those present and
        inside the directory; before metadata version 4 without their first part, the bag
        folder's name),
        then every other ``*.mcap`` and ``*.db3`` there; else ``[path]``.

    Raises
    ------
    BagError
        No such path, not a directory or regular file, a directory that cannot be listed or
        has no .mcap or .db3 files.
    """
    return _bag(path)[1]
