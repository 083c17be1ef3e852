"""Stiffness table files (CSV) of a model: one period of c(theta), read within limits.

A table has a header naming one position column (``position_rad``, ``position_fraction`` or
``position_deg``) and one stiffness column (``stiffness_N_per_m``, or ``stiffness_N_per_mm_um``
when the mesh gives its face width), then one row per point; blank lines and lines starting
with ``#`` are skipped. Errors name the row (the header is row 1) and the line of the file and
say why, but never quote the file: a path that is not a table (``/etc/passwd``) gives "line 1
is not a header of column names", not its first line.
"""
from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np

from ..gears.stiffness import N_PER_MM_UM, TabulatedStiffness
from ..units import TWO_PI
from .fields import as_float, fail, show
from .files import read_regular

__all__ = ['read_table', 'MAX_TABLE_BYTES', 'MAX_TABLE_ROWS']

MAX_TABLE_BYTES = 8 << 20
MAX_TABLE_ROWS = 100_000
_COLUMN_NAME = re.compile(r'[A-Za-z_][A-Za-z0-9_]{0,39}')
POSITION_COLUMNS = {'position_rad': 1.0, 'position_fraction': TWO_PI,
                    'position_deg': np.pi / 180}


def read_table(path: Path, where: str, face_width_m, follow_symlinks: bool = True
               ) -> TabulatedStiffness:
    """A stiffness table CSV: one position and one stiffness column, one period at most.

    Parameters
    ----------
    path : pathlib.Path
        The CSV file, already confined by the caller (:class:`~.files.ModelFiles`); a
        FIFO, device or directory is refused without blocking (:func:`~.files.read_regular`).
    where : str
        ``file: key.path`` of the key that names the table, the prefix of every message.
    face_width_m : float or None, m
        Mesh face width (None: a per-face-width stiffness column is refused).
    follow_symlinks : bool, default True
        False (a confined, resolved path): a symlink as the file is refused, not followed.

    Returns
    -------
    TabulatedStiffness
        Positions in rad, stiffness in N/m.
    """
    name = show(path.name)
    rows = _read_rows(path, where, name, follow_symlinks)
    if len(rows) < 3:
        fail(where, f'stiffness table {name} needs a header and at least 2 rows')
    stiff_cols = {'stiffness_N_per_m': 1.0}
    if face_width_m is not None:
        stiff_cols['stiffness_N_per_mm_um'] = N_PER_MM_UM * face_width_m
    pc, sc = _header(rows[0], where, name, stiff_cols)
    header = [h.strip() for h in rows[0][1]]
    ip, is_ = header.index(pc), header.index(sc)
    arr = _data(rows, where, name)
    x = arr[:, ip] * POSITION_COLUMNS[pc]
    y = arr[:, is_] * stiff_cols[sc]
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        fail(where, f'stiffness table {name}: a value overflows when converted to rad and N/m')
    if np.any(np.diff(x) < 0):
        fail(where, f'stiffness table {name}: positions must be non-decreasing')
    if x[-1] - x[0] > TWO_PI + 1e-12:
        fail(where, f'stiffness table {name}: positions span {x[-1] - x[0]:.6g} rad, '
                    'more than one mesh period (2 pi)')
    if np.any(y <= 0):
        fail(where, f'stiffness table {name}: stiffness must be positive '
                    f'(row {int(np.argmax(y <= 0)) + 2} has {y[y <= 0][0]!r})')
    return TabulatedStiffness(x, y)


def _read_rows(path: Path, where: str, name: str, follow_symlinks: bool = True) -> list:
    """[(line number, cells)] of the non-blank, non-comment rows of the file."""
    try:
        raw = read_regular(path, MAX_TABLE_BYTES, follow_symlinks)
    except OSError as exc:
        fail(where, f'cannot read stiffness table {name}: {exc.strerror or type(exc).__name__}')
    if raw is None:
        fail(where, f'stiffness table {show(str(path))} not found (or not a regular file)')
    if len(raw) > MAX_TABLE_BYTES:
        fail(where, f'stiffness table {name}: larger than {MAX_TABLE_BYTES} bytes')
    try:
        text = raw.decode('utf-8-sig')
    except UnicodeDecodeError as exc:
        fail(where, f'stiffness table {name}: not a UTF-8 text file (byte {exc.start + 1})')
    reader = csv.reader(io.StringIO(text, newline=''))
    rows = []
    try:
        for r in reader:
            if r and not r[0].lstrip().startswith('#') and any(c.strip() for c in r):
                rows.append((reader.line_num, r))
                if len(rows) > MAX_TABLE_ROWS + 1:
                    fail(where, f'stiffness table {name}: more than {MAX_TABLE_ROWS} rows')
    except csv.Error as exc:
        fail(where, f'stiffness table {name} line {reader.line_num}: not CSV '
                    f'({show(str(exc))})')
    return rows


def _header(first, where: str, name: str, stiff_cols: dict) -> tuple:
    """(position column, stiffness column) of the header row ``(line, cells)``."""
    line, cells = first
    header = [h.strip() for h in cells]
    pc = [h for h in header if h in POSITION_COLUMNS]
    sc = [h for h in header if h in stiff_cols]
    if len(header) == 2 and len(pc) == 1 and len(sc) == 1:
        return pc[0], sc[0]
    expect = f'one of {sorted(POSITION_COLUMNS)} and one of {sorted(stiff_cols)}'
    if len(header) <= 4 and all(_COLUMN_NAME.fullmatch(h) for h in header):
        fail(where, f'stiffness table {name}: header {header} must be {expect}')
    fail(where, f'stiffness table {name}: line {line} is not a header of column names '
                f'(expected two columns, {expect})')


def _data(rows: list, where: str, name: str) -> np.ndarray:
    """The numbers of the data rows (after the header), shape (n, 2)."""
    data = []
    for k, (line, r) in enumerate(rows[1:], start=2):
        if len(r) != 2:
            fail(where, f'stiffness table {name} row {k} (line {line}): {len(r)} columns, '
                        'expected 2')
        vals = [as_float(c) for c in r]
        for j, v in enumerate(vals):
            if v is None:
                fail(where, f'stiffness table {name} row {k} (line {line}), column {j + 1}: '
                            'not a finite number')
        data.append(vals)
    return np.array(data)
