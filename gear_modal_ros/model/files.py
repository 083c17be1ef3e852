"""The files of a model: where they are found, where they may lie, and how they are read.

A model file names other files (stiffness tables: ``stiffness.file`` of ``kind: table``,
``stiffness.tables[i].file`` of ``kind: load_tables``, also inside a ``planetary`` section).
:class:`ModelFiles` finds them relative to the model file's directory and, when the model is
loaded with allowed directories (the node's ``model_dirs``), confines them.

The rule of confinement
-----------------------
With ``allowed_dirs`` given, the model file itself and every file it names must *resolve*
inside one of the allowed directories: the path (relative names joined to the model file's
directory, absolute names as they are) with every symlink and ``..`` resolved
(:meth:`pathlib.Path.resolve`) lies in or below one of the allowed directories, themselves
resolved. The model file's own directory is not allowed by itself: since the model file must
resolve inside an allowed directory, a name beside or below it is allowed whenever that is,
and ``../`` out of it is allowed only as far as it stays inside. So a symlink inside an
allowed directory that points outside is refused; one outside that points inside is accepted
(what is read is where it points). A refused path is a
:class:`~gear_modal_ros.errors.ModelError` naming the key (``file: key.path``), the name as
given and the resolved path, raised before the file is opened (resolving reads only the
directory entries and symlinks on the way: a FIFO or a device outside is never opened). The
resolved path, free of symlinks at the check, is the one then read, and a table not through
a symlink (one swapped for a symlink after the check is refused, not followed); a directory
on that path replaced between the check and the open is not detected, so the allowed
directories should not be writable by whoever the confinement is against.

Without ``allowed_dirs`` (None) nothing is confined: a command line user's model may name
any table.

Reading: :func:`read_regular` reads a regular file and refuses anything else (a directory, a
FIFO, a device) without blocking on it, also when the path changes to a FIFO between a check
and the open. This module uses only the standard library and
:mod:`gear_modal_ros.errors`, so :mod:`.yaml_limits` can use it.
"""
from __future__ import annotations

import os
import stat
from collections.abc import Iterable
from pathlib import Path

from ..errors import ModelError

__all__ = ['ModelFiles', 'allowed_directories', 'read_regular', 'path_text']


def path_text(p, limit: int = 120) -> str:
    """A path for messages: one line, at most ``limit`` characters (the end kept)."""
    text = ' '.join(str(p).split())
    return text if len(text) <= limit else '...' + text[-(limit - 3):]


def allowed_directories(allowed_dirs) -> tuple[Path, ...] | None:
    """The allowed directories, resolved (None: no confinement).

    Parameters
    ----------
    allowed_dirs : iterable of str or os.PathLike, or None
        Directories a model and its files must lie in; relative ones are taken from the
        working directory. A directory that does not exist allows nothing.

    Returns
    -------
    tuple of Path or None

    Raises
    ------
    TypeError
        ``allowed_dirs`` is a single path (a string would be taken letter by letter) or an
        entry is not a path.
    ValueError
        ``allowed_dirs`` is empty (give None for no confinement) or an entry is an empty
        string (it would silently mean the working directory).
    """
    if allowed_dirs is None:
        return None
    if isinstance(allowed_dirs, (str, bytes, os.PathLike)) or not isinstance(allowed_dirs,
                                                                            Iterable):
        raise TypeError(f'allowed_dirs must be a list of directories or None, not '
                        f'{type(allowed_dirs).__name__}')
    out = []
    for i, d in enumerate(allowed_dirs):
        if not isinstance(d, (str, os.PathLike)):
            raise TypeError(f'allowed_dirs[{i}] must be a path, not {type(d).__name__}')
        if not os.fspath(d):
            raise ValueError(f'allowed_dirs[{i}] is empty: name a directory (None for no '
                             'confinement)')
        out.append(_resolve(Path(d), f'allowed_dirs[{i}]', ValueError))
    if not out:
        raise ValueError('allowed_dirs is empty: name at least one directory (None for no '
                         'confinement)')
    return tuple(out)


def _resolve(p: Path, where: str, error=ModelError) -> Path:
    """``p`` with symlinks and ``..`` resolved; a loop, a NUL byte ... raise ``error``."""
    try:
        return p.resolve()
    except (OSError, RuntimeError, ValueError) as exc:   # RuntimeError: a loop (Python < 3.13)
        raise error(f'{where}: {path_text(p)} cannot be resolved '
                    f'({type(exc).__name__}: a symlink loop or an invalid name)') from None


def _dirs_text(allowed: tuple) -> str:
    """The allowed directories for a message (the first three)."""
    shown = ', '.join(path_text(d, 80) for d in allowed[:3])
    return shown + (f' and {len(allowed) - 3} more' if len(allowed) > 3 else '')


def confine(p: Path, allowed: tuple | None, where: str, what: str) -> Path:
    """The resolved ``p`` when it lies inside one of ``allowed`` (or ``p`` unchanged when
    ``allowed`` is None), else a :class:`ModelError` ``where: ...`` before anything is opened.

    Parameters
    ----------
    p : Path
        The file, as found (relative names already joined to their directory).
    allowed : tuple of Path or None
        :func:`allowed_directories`.
    where : str
        ``file: key.path`` of the key that names the file, or the model file's name (the
        message prefix).
    what : str
        What the path is, as the message says it: ``= 'name'`` (the name as written in the
        model, quoted and bounded) or ``model file``.

    Returns
    -------
    Path
    """
    if allowed is None:
        return p
    target = _resolve(p, where)
    if any(target.is_relative_to(d) for d in allowed):
        return target
    raise ModelError(' '.join(
        f'{where}: {what} resolves to {path_text(target)}, outside the allowed '
        f'directories ({_dirs_text(allowed)}): refused, not opened'.split()))


class ModelFiles:
    """Where the files a model names are found (``base_dir``) and may lie (``allowed``).

    Parameters
    ----------
    base_dir : str or os.PathLike or None
        Directory that relative names are joined to (None: the working directory).
    allowed_dirs : iterable of paths or None
        See :func:`allowed_directories` and the module docstring (None: not confined).
    """

    def __init__(self, base_dir=None, allowed_dirs=None):
        self.base_dir = Path(base_dir if base_dir is not None else '.')
        self.allowed = allowed_directories(allowed_dirs)

    @property
    def follow_symlinks(self) -> bool:
        """Whether a file is read through a symlink: only when not confined (a confined path
        is resolved, so a symlink there appeared after the check)."""
        return self.allowed is None

    def path(self, m, key: str) -> Path:
        """The file named by the string ``key`` of the model mapping ``m`` (a
        :class:`~.fields.FieldMap`): joined to ``base_dir``, confined (resolved) when
        allowed directories are set.

        Raises
        ------
        ModelError
            The key is not a string, or the file resolves outside the allowed directories
            (naming ``file: key.path`` and the resolved path).
        """
        name = m.string(key)
        given = '= ' + path_text(repr(name), 80)
        return confine(self.base_dir / name, self.allowed, m.loc(key), given)


def read_regular(path: Path, max_bytes: int, follow_symlinks: bool = True) -> bytes | None:
    """At most ``max_bytes + 1`` bytes of a regular file; None when ``path`` is not one.

    Never blocks: a FIFO, a device or a directory is refused by its status before it is
    opened, and the file is opened non-blocking and checked again on the open descriptor (a
    path swapped for a FIFO in between is refused, not waited on).

    Parameters
    ----------
    path : Path
    max_bytes : int
        The caller's limit (one byte more is read, so that "too large" can be told).
    follow_symlinks : bool, default True
        False: a symlink as the last part of ``path`` is not a regular file (a confined path
        is resolved, so a symlink there appeared after the check).

    Returns
    -------
    bytes or None
        None: missing, not a regular file, or an invalid name.

    Raises
    ------
    OSError
        The file exists but cannot be read (permission, I/O error).
    """
    flags = os.O_RDONLY | getattr(os, 'O_NONBLOCK', 0) | getattr(os, 'O_CLOEXEC', 0)
    if not follow_symlinks:
        flags |= getattr(os, 'O_NOFOLLOW', 0)
    try:
        if not stat.S_ISREG(os.stat(path, follow_symlinks=follow_symlinks).st_mode):
            return None
        fd = os.open(path, flags)
    except (FileNotFoundError, NotADirectoryError, ValueError):
        return None
    with os.fdopen(fd, 'rb') as fh:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        return fh.read(max_bytes + 1)
