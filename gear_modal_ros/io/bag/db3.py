"""rosbag2 sqlite3 storage files (``.db3``, rosbag2's default storage before Jazzy), read with
the stdlib ``sqlite3`` module, read-only and with damage care.

Layout (rosbag2_storage_sqlite3 ``sqlite_storage.cpp``, by schema version):

- 1 (Dashing, Eloquent): ``topics(id, name, type, serialization_format)``,
  ``messages(id, topic_id, timestamp, data)``; no ``schema`` table;
- 2 (Foxy): ``topics`` gains ``offered_qos_profiles``;
- 3 (Humble): ``schema(schema_version, ros_distro)`` and ``metadata(id, metadata_version,
  metadata)`` tables;
- 4 (Iron and later): ``topics`` gains ``type_description_hash``; ``message_definitions``.

Only ``topics(id, name, type)`` and ``messages(id, topic_id, timestamp, data)`` are needed, so
every version reads the same way. ``timestamp`` is the receive time [ns]; there is no publish
time. rowid = ``id`` (``INTEGER PRIMARY KEY``), in insertion order.

Damage care: the file is opened read-only (``mode=ro``; with ``immutable=1`` when a journal
beside it cannot be used, which is said), with ``writable_schema`` on, so a file cut short is
not refused for its header's page count (nothing can be written on a read-only connection).
Each table is read in rowid order; where a damaged page stops the read, the next readable row
is searched (probes doubling their distance, then bisection between the last failed and the
first good probe) and the read resumes there; the rowids skipped are reported. A readable
island inside a skipped range is not looked for. A row whose fields have the wrong types (a
damaged cell) is skipped and counted.
"""
from __future__ import annotations

import os
import sqlite3
import struct
import tempfile
import urllib.parse
from pathlib import Path

from .files import _why

__all__ = ['SQLITE_MAGIC', 'Db3Unreadable', 'Db3File']

#: the first 16 bytes of every sqlite3 database file
SQLITE_MAGIC = b'SQLite format 3\x00'
_TOPIC_COLS = ('id', 'name', 'type')
_MESSAGE_COLS = ('id', 'topic_id', 'timestamp', 'data')
_FAR = 2 ** 62                      # probes stop beyond this rowid distance
_NO_KEY = -2 ** 63                  # the smallest int64: where a timestamp scan starts blind
_SLACK_NS = 1_000_000_000           # a row's time may stray this far from its neighbours' [ns]


class Db3Unreadable(Exception):
    """A .db3 file that cannot be read at all; the text is the reason (no file name)."""


def _uri(path: Path, mode: str) -> str:
    """A read-only sqlite URI of ``path`` (its bytes percent-encoded: any file name works)."""
    return f'file:{urllib.parse.quote(os.fsencode(os.path.abspath(path)))}?{mode}'


def _connect(path: Path, mode: str) -> sqlite3.Connection:
    """A read-only connection (``mode``: ``mode=ro`` or ``immutable=1``), its schema read."""
    con = sqlite3.connect(_uri(path, mode), uri=True)
    try:
        # a file cut short: its header's page count beyond the end is not refused (with
        # writable_schema off, sqlite calls the whole file malformed); read-only connection
        con.execute('PRAGMA writable_schema = ON')
        con.execute('PRAGMA trusted_schema = OFF')     # no functions run from the file's schema
        con.execute('PRAGMA query_only = ON')
        con.execute('PRAGMA cell_size_check = ON')     # a damaged cell is an error, not data
        con.execute('SELECT count(*) FROM sqlite_master').fetchone()
    except BaseException:
        con.close()
        raise
    return con


class Db3File:
    """One rosbag2 sqlite3 storage file, open read-only.

    A file whose size is not a whole number of pages (cut short inside a page) is read from a
    temporary copy of its whole pages: a row straddling the cut would read as zeros after it,
    looking like a real message. When the file shows damage (cut short, its header's page
    count disagrees with its size, a damaged page met, a row out of rowid order), every
    message row read is confirmed against the ``timestamp`` index (its own pages: a
    ``(timestamp, rowid)`` pair a damaged cell made up is not there), and the rows it does
    not confirm are dropped and counted. sqlite keeps no checksums: a damaged byte inside a
    message's data is not detectable, by this reader or any other.

    Parameters
    ----------
    path : path-like
        The .db3 file (a regular file whose first bytes are :data:`SQLITE_MAGIC`; checked by
        the caller).
    note : callable
        ``note(text)`` records a problem (what could not be read, how it was opened).

    Raises
    ------
    Db3Unreadable
        Not a readable sqlite3 database, or no ``topics``/``messages`` table with the columns
        rosbag2 writes.
    """

    def __init__(self, path, note):
        self.path, self.note = Path(path), note
        self.suspect = False            # damage seen: message rows are confirmed by the index
        self._copy = None               # a temporary whole-page copy of a file cut short
        source = self._whole_pages()
        try:
            self.con = self._open(source)
        except BaseException:
            self._drop_copy()
            raise
        try:
            for table, cols in (('topics', _TOPIC_COLS), ('messages', _MESSAGE_COLS)):
                self._check_table(table, cols)
        except BaseException:
            self.close()
            raise

    def _whole_pages(self) -> Path:
        """The file to open: the file itself, or a copy of its whole pages if it ends inside
        a page (then ``suspect``)."""
        with open(self.path, 'rb') as fh:
            head = fh.read(100)
            size = os.fstat(fh.fileno()).st_size
            if len(head) < 100:
                raise Db3Unreadable(f'not a sqlite3 database (only {size} bytes)')
            page = struct.unpack_from('>H', head, 16)[0]
            page = 65536 if page == 1 else page
            if page < 512 or page & (page - 1):
                raise Db3Unreadable(f'not a sqlite3 database (page size {page} in its header)')
            pages, valid = struct.unpack_from('>I', head, 28)[0], head[24:28] == head[92:96]
            wal = os.path.lexists(f'{self.path}-wal')     # its pages: not in the count yet
            if valid and pages and pages != -(-size // page) and not wal:
                self.suspect = True
                self.note(f'its header counts {pages} pages of {page} bytes, the file holds '
                          f'{size / page:.6g} (cut short or not finished)')
            if size % page == 0:
                return self.path
            self.suspect = True
            whole = size - size % page
            self.note(f'it ends inside page {whole // page + 1} ({size} bytes, pages of {page}):'
                      ' read without that page')
            return self._copy_of(fh, whole)

    def _copy_of(self, fh, n: int) -> Path:
        """A temporary copy of the first ``n`` bytes of ``fh`` (removed by :meth:`close`)."""
        fd, name = tempfile.mkstemp(prefix='gear_modal_db3_', suffix='.db3')
        self._copy = Path(name)
        try:
            with os.fdopen(fd, 'wb') as out:
                fh.seek(0)
                while n > 0:
                    part = fh.read(min(n, 1 << 20))
                    if not part:
                        break
                    out.write(part)
                    n -= len(part)
        except OSError as exc:
            self._drop_copy()
            raise Db3Unreadable(f'cut short inside a page, and no temporary copy of its whole '
                                f'pages could be made ({_why(exc)})') from None
        return self._copy

    def _drop_copy(self):
        if self._copy is not None:
            self._copy.unlink(missing_ok=True)
            self._copy = None

    def _open(self, source: Path) -> sqlite3.Connection:
        if source != self.path:                     # our own copy: no journal, no lock
            try:
                return _connect(source, 'immutable=1')
            except sqlite3.Error as exc:
                raise Db3Unreadable(f'not a readable sqlite3 database ({_why(exc)})') from None
        try:
            return _connect(source, 'mode=ro')
        except sqlite3.Error as exc:
            first = exc
        try:
            con = _connect(source, 'immutable=1')
        except sqlite3.Error:
            raise Db3Unreadable(f'not a readable sqlite3 database ({_why(first)})') from None
        journals = [self.path.name + j for j in ('-wal', '-journal')
                    if os.path.lexists(f'{self.path}{j}')]
        self.note(f'opened as immutable (read-only use failed: {_why(first)}); '
                  + (f'what only its journal ({", ".join(journals)}) holds is not read'
                     if journals else 'no journal beside it'))
        return con

    def _check_table(self, table: str, cols: tuple):
        try:
            kind = self.con.execute('SELECT type FROM sqlite_master WHERE name = ?',
                                    (table,)).fetchone()
            have = {r[1] for r in self.con.execute(f'PRAGMA table_info({table})')}
        except sqlite3.Error as exc:
            raise Db3Unreadable(f'its {table} table cannot be read ({_why(exc)})') from None
        if kind is None or kind[0] != 'table':
            raise Db3Unreadable(f'no {table} table (not a rosbag2 sqlite3 file)')
        missing = [c for c in cols if c not in have]
        if missing:
            raise Db3Unreadable(f'its {table} table has no column {", ".join(missing)} (not a '
                                'rosbag2 sqlite3 file)')

    def close(self):
        """Close the connection and remove a temporary copy."""
        try:
            con = getattr(self, 'con', None)
            if con is not None:
                con.close()
        finally:
            self._drop_copy()

    def topics(self) -> dict[int, tuple[str, str]]:
        """Topic id -> (name, type) of every readable row of ``topics``."""
        out, bad = {}, 0
        for tid, name, typ in self._rows('topics', 'SELECT rowid, name, type FROM topics'):
            if isinstance(name, str) and isinstance(typ, str):
                out[tid] = (name, typ)
            else:
                bad += 1
        if bad:
            self.note(f'topics: skipped {bad} damaged rows (fields of the wrong type)')
        return out

    def messages(self) -> list[tuple[int, int, bytes]]:
        """(topic_id, timestamp [ns], data) of every readable row of ``messages`` that its
        timestamp index confirms, in rowid order (rosbag2's insertion order); damaged rows
        skipped and counted."""
        rows, bad = [], 0
        sql = 'SELECT rowid, topic_id, timestamp, data FROM messages'
        for rid, tid, t_ns, data in self._rows('messages', sql):
            if type(tid) is int and type(t_ns) is int and isinstance(data, bytes):
                rows.append((rid, tid, t_ns, data))
            else:
                bad += 1
        if bad:
            self.note(f'messages: skipped {bad} damaged rows (fields of the wrong type)')
        return [r[1:] for r in self._confirmed(rows, bad > 0)]

    def _confirmed(self, rows: list, damaged: bool) -> list:
        """The rows the timestamp index confirms (it holds their (timestamp, rowid) pair) and
        those :func:`_vouched` keeps; all rows if the file has no such index (said if it shows
        damage)."""
        index = self._timestamp_index()
        if index is None:
            if damaged or self.suspect:
                self.note(f'no timestamp index to confirm the {len(rows)} message rows read '
                          'from this damaged file: kept unconfirmed')
            return rows
        ok, listed = self._in_index(index, rows)
        if ok.all():
            return rows
        if not ok.any() and not listed.any():
            self.note(f'the timestamp index is unreadable: the {len(rows)} message rows read '
                      'kept unconfirmed')
            return rows
        keep = _vouched(rows, ok, listed)
        kept = [r for r, k in zip(rows, keep) if k]
        vouched = int(keep.sum() - ok.sum())
        if len(kept) < len(rows):
            self.note(f'messages: dropped {len(rows) - len(kept)} of {len(rows)} rows read: '
                      'the timestamp index does not confirm their (timestamp, rowid), nor do '
                      'their timestamps fit between their neighbours\' (damaged cells, or '
                      'damaged parts of the index)')
        if vouched:
            self.note(f'messages: {vouched} rows kept that the timestamp index cannot confirm '
                      '(that part of it unreadable): their timestamps fit between their '
                      'neighbours\'')
        return kept

    def _in_index(self, index: str, rows: list):
        """Per row: the index holds its (timestamp, rowid) pair; the index holds its rowid.

        Returns
        -------
        (ndarray of bool, ndarray of bool)
            Both of shape (len(rows),).
        """
        import numpy as np
        sql = f'SELECT timestamp, rowid FROM messages INDEXED BY "{index}"'
        pairs = [(rid, t) for t, rid in self._rows('the timestamp index', sql, 'timestamp')
                 if type(rid) is int]
        idx = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        idx = idx[np.argsort(idx[:, 0], kind='stable')]
        rid = np.fromiter((r[0] for r in rows), np.int64, len(rows))
        t_ns = np.fromiter((r[2] for r in rows), np.int64, len(rows))
        if not len(idx):
            return np.zeros(len(rows), bool), np.zeros(len(rows), bool)
        pos = np.minimum(np.searchsorted(idx[:, 0], rid), len(idx) - 1)
        listed = idx[pos, 0] == rid
        return listed & (idx[pos, 1] == t_ns), listed

    def _timestamp_index(self) -> str | None:
        """The name of an index of ``messages`` on ``timestamp`` alone (rosbag2's
        ``timestamp_idx``), or None."""
        try:
            names = [r[0] for r in self.con.execute(
                "SELECT name FROM sqlite_master WHERE type = 'index' AND tbl_name = 'messages'")]
            for name in names:
                cols = [r[2] for r in self.con.execute(f'PRAGMA index_info("{name}")')]
                if cols == ['timestamp'] and '"' not in name:
                    return name
        except sqlite3.Error:
            pass
        return None

    # ----------------------------------------------------------------------------------------
    # ordered scans with resumption after damage

    def _rows(self, what: str, select: str, key: str = 'rowid'):
        """Every readable row of ``select`` (its first column ``key``: the rowid, strictly
        increasing, or the timestamp of an index scan, never decreasing), read in ``key``
        order and resumed after a damaged part (see module). A row out of that order (a
        damaged cell) is skipped and counted."""
        sql = f'{select} WHERE {key} >= ? ORDER BY {key}'
        strict = key == 'rowid'
        nxt, disorder = self._first(select, key), 0
        while nxt is not None:
            last = nxt - 1 if strict else nxt
            try:
                for row in self.con.execute(sql, (nxt,)):
                    k = row[0]
                    if type(k) is not int or k < last or (strict and k == last):
                        disorder += 1
                        continue
                    last = k
                    yield row
                break
            except sqlite3.Error as exc:
                why = _why(exc)
            self.suspect = True
            nxt = self._resume(sql, what, key, last + 1, why)
        if disorder:
            self.suspect = True
            self.note(f'{what}: skipped {disorder} rows out of {key} order (damaged cells)')

    def _first(self, select: str, key: str) -> int | None:
        """The smallest ``key`` (rowid 1, rosbag2's first, or the smallest int64 timestamp
        where it cannot be read); None: no rows."""
        try:
            row = self.con.execute(f'SELECT min({key}) FROM ({select})').fetchone()
        except sqlite3.Error:
            return 1 if key == 'rowid' else _NO_KEY
        return row[0] if row[0] is None or type(row[0]) is int else 1

    def _probe(self, sql: str, x: int):
        """The first fully readable row's key at or after ``x``: an int, None (no row there),
        or False (a damaged page in the way)."""
        try:
            row = self.con.execute(sql + ' LIMIT 1', (x,)).fetchone()
        except (sqlite3.Error, OverflowError):
            return False
        if row is None:
            return None
        return row[0] if type(row[0]) is int and row[0] >= x else False

    def _resume(self, sql: str, what: str, key: str, bad: int, why: str) -> int | None:
        """Where to read on after a failure at ``key`` value ``bad`` (None: nothing readable
        after it); what was skipped is reported."""
        step, lo, good = 1, bad, None
        while step <= _FAR:
            found = self._probe(sql, bad + step)
            if found is not False:
                good = (bad + step, found)
                break
            lo, step = bad + step, step * 2
        if good is not None:
            hi, found = good
            while hi - lo > 1:              # the first good probe after the last failed one
                mid = (lo + hi) // 2
                at = self._probe(sql, mid)
                if at is False:
                    lo = mid
                else:
                    hi, found = mid, at
        if good is None or found is None:
            at = 'the start' if bad <= _NO_KEY + 1 else f'{key} {bad}'
            self.note(f'{what}: rows from {at} on unreadable ({why})')
            return None
        self.note(f'{what}: rows with {key} {bad}..{found - 1} unreadable ({why}); read on '
                  f'from {key} {found}')
        return found


def _vouched(rows: list, ok, listed):
    """Which rows to keep: the confirmed (``ok``), and those whose rowid is not in the index
    (that part of it unreadable) whose timestamp fits between the row kept before and the next
    confirmed one (rowid order, ``_SLACK_NS`` either side), or, after the last confirmed row,
    lies within ``_SLACK_NS`` of the row kept before (before the first kept row: of the row
    kept after it). A row a damaged cell made up has a timestamp far from its neighbours'.

    Parameters
    ----------
    rows : list of (rowid, topic_id, timestamp, data)
    ok, listed : ndarray of bool, shape (len(rows),)
        See :meth:`Db3File._in_index`.

    Returns
    -------
    ndarray of bool, shape (len(rows),)
    """
    import numpy as np
    keep = np.array(ok, bool)
    t_next, seen = [None] * len(rows), None
    for i in range(len(rows) - 1, -1, -1):
        t_next[i] = seen
        seen = rows[i][2] if ok[i] else seen
    t_prev, first = None, None
    for i, r in enumerate(rows):
        if not ok[i] and not listed[i] and t_prev is not None:
            hi = t_next[i]
            keep[i] = (t_prev - _SLACK_NS <= r[2] <= hi + _SLACK_NS if hi is not None
                       else abs(r[2] - t_prev) <= _SLACK_NS)
        if keep[i]:
            t_prev, first = r[2], i if first is None else first
    for i in range(first - 1 if first is not None else -1, -1, -1):   # before the first kept
        if not listed[i] and abs(rows[i][2] - rows[first][2]) <= _SLACK_NS:
            keep[i], first = True, i
    return keep
