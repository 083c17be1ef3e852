"""Opening a bag's files for reading: regular files only, never blocking on a FIFO or a
device; :class:`_Unusable` says why a member cannot be read at all.

Package-internal: the names are for the other modules of :mod:`gear_modal_ros.io.bag`.
"""
from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ['_Unusable', '_why', '_kind', '_open_regular', '_O_CLOEXEC']

_O_CLOEXEC = getattr(os, 'O_CLOEXEC', 0)
_NOT_REGULAR = ((stat.S_ISFIFO, 'a FIFO'), (stat.S_ISCHR, 'a character device'),
                (stat.S_ISBLK, 'a block device'), (stat.S_ISSOCK, 'a socket'),
                (stat.S_ISDIR, 'a directory'))


class _Unusable(Exception):
    """A bag member that cannot be read at all; the text is the reason (no file name)."""


def _why(exc: BaseException) -> str:
    text = str(exc)
    return f'{type(exc).__name__}: {text}' if text else type(exc).__name__


def _kind(st: os.stat_result) -> str | None:
    """None for a regular file, else what it is ('a FIFO, not a regular file')."""
    if stat.S_ISREG(st.st_mode):
        return None
    name = next((n for test, n in _NOT_REGULAR if test(st.st_mode)), 'something else')
    return f'{name}, not a regular file'


def _open_regular(path: Path):
    """``path`` opened for reading if it is a regular file; never blocks on a FIFO or a device
    (checked with stat before opening, opened non-blocking, checked again with fstat)."""
    try:
        kind = _kind(os.stat(path))
        if kind is None:
            fd = os.open(path, os.O_RDONLY | getattr(os, 'O_NONBLOCK', 0) | _O_CLOEXEC
                         | getattr(os, 'O_NOCTTY', 0))
    except FileNotFoundError:
        raise _Unusable('missing') from None
    except OSError as exc:
        raise _Unusable(f'cannot be opened ({exc.strerror or exc})') from None
    if kind is None:
        fh = os.fdopen(fd, 'rb')
        kind = _kind(os.fstat(fh.fileno()))
        if kind is None:
            return fh
        fh.close()
    raise _Unusable(kind)
