"""Reading a bag: :class:`BagMessage`, :class:`BagContents`, :func:`read_bag` and
:func:`recover_bag`.

The reader keeps what a standard reader keeps and more: whole files through their chunk
index, unfinished or damaged ones record by record with resynchronisation at the next readable
chunk (:mod:`.mcap_scan`); it reads every file of a bag directory, refuses what is not a
regular MCAP file and never follows ``relative_file_paths`` out of the directory
(:mod:`.listing`). It also reads rosbag2's sqlite3 storage (``.db3``, the default before
Jazzy) with the same care (:mod:`gear_modal_ros.io.bag.db3`), into the same ``BagContents``,
and zstd-compressed files or messages (``compression_mode: file`` or ``message``).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from ...errors import BagError
from .db3 import SQLITE_MAGIC, Db3File, Db3Unreadable
from .files import _Unusable, _open_regular, _why
from .listing import _STORAGE_NAMES, _bag
from .mcap_scan import _MAGIC, _FileScan, _Msg, _load_mcap
from .writer import BagWriter

__all__ = ['BagMessage', 'BagContents', 'read_bag', 'recover_bag']

_MAX_MESSAGE = 1 << 30                  # a decompressed message beyond this is refused [bytes]
_ZSTD_MAGIC = b'\x28\xb5\x2f\xfd'


@dataclass
class BagMessage:
    """One recorded message.

    Parameters
    ----------
    topic : str
    type : str
        ROS type name, e.g. ``std_msgs/msg/Float64`` ('' if the schema is missing).
    data : bytes
        The CDR-serialized message.
    log_time_ns, publish_time_ns : int
        Receive and publish times [ns since the epoch].
    """

    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


@dataclass
class BagContents:
    """What a bag holds: topics -> type and count, the readable messages, what was skipped.

    Parameters
    ----------
    path : Path
        The bag directory or file.
    topics : dict
        topic -> (type name, message count).
    messages : list of BagMessage
        In log-time order.
    problems : list of str
        What could not be read (corrupt chunks, an unfinished file).
    """

    path: Path
    topics: dict = field(default_factory=dict)        # topic -> (type, count)
    messages: list = field(default_factory=list)
    problems: list = field(default_factory=list)


class _FileReader:
    """Schemas, channels and messages of one .mcap file, added to a BagContents at the end (so
    a channel defined anywhere in the file, or in its summary, names its messages)."""

    def __init__(self, out: BagContents, topics: set | None):
        self.schemas, self.channels, self.messages = {}, {}, []
        self.out, self.topics = out, topics

    def summary(self, s):
        self.schemas.update(s.schemas)
        self.channels.update(s.channels)

    def handle(self, rec):
        from mcap.records import Channel, Message, Schema
        if isinstance(rec, (_Msg, Message)):
            self.messages.append(rec)
        elif isinstance(rec, Channel):
            self.channels[rec.id] = rec
        elif isinstance(rec, Schema):
            self.schemas[rec.id] = rec

    def _type(self, schema_id) -> str:
        sch = self.schemas.get(schema_id)
        return sch.name if sch else ''

    def finish(self, note) -> int:
        """Move the messages into ``out``; returns how many had a known channel."""
        types = {cid: (c.topic, self._type(c.schema_id)) for cid, c in self.channels.items()}
        for topic, typ in types.values():
            entry = self.out.topics.setdefault(topic, [typ, 0])
            entry[0] = entry[0] or typ
        lost, kept = {}, 0
        for rec in self.messages:
            if rec.channel_id not in types:
                lost[rec.channel_id] = lost.get(rec.channel_id, 0) + 1
                continue
            topic, typ = types[rec.channel_id]
            self.out.topics[topic][1] += 1
            kept += 1
            if self.topics is None or topic in self.topics:
                self.out.messages.append(BagMessage(topic, typ, rec.data, rec.log_time,
                                                    rec.publish_time))
        for cid, n in sorted(lost.items()):
            note(f'skipped {n} messages of channel {cid}: its Channel record is in no readable '
                 f'part of the file')
        self.messages = []
        return kept


def read_bag(path, topics: set | None = None, order: str = 'log_time') -> BagContents:
    """Read every readable message (all topics, or ``topics``) of a bag, in log-time order
    (or as recorded).

    Every file of a directory is read (see :func:`bag_files`), MCAP or sqlite3 (.db3) by its
    first bytes. A whole MCAP file is read through its chunk index, so a chunk with a damaged
    length field is still found; an unfinished or damaged one record by record, resuming at
    the next readable chunk after a damaged part. A chunk that fails its CRC or decompression
    is skipped. A .db3 file is read read-only in rowid order, resuming after damaged pages
    (see :mod:`gear_modal_ros.io.bag.db3`); its messages have no publish time (``publish_time_ns``
    = ``log_time_ns``). What was skipped, missing, not listed or refused is listed in
    ``problems``.

    Parameters
    ----------
    path : path-like
        A rosbag2 directory (MCAP or sqlite3 storage), one .mcap or one .db3 file.
    topics : set of str or None
        Only these topics (default: all; ``topics`` counts every topic anyway).
    order : {'log_time', 'recorded'}
        ``log_time``: sorted by log time (what ``ros2 bag play`` follows); ``recorded``: in
        the order they were written (file by file; record by record in an MCAP file, rowid
        order in a .db3), the order in which they were received even where the recorder's
        clock went backwards.

    Returns
    -------
    BagContents

    Raises
    ------
    BagError
        No such bag; a file given directly that is not a regular file, not an MCAP file or not
        a readable rosbag2 sqlite3 file; a directory none of whose files can be read.
    """
    p, files, counts, problems, single, mode = _bag(path)
    out = BagContents(p, problems=problems)
    readable = 0
    for f in files:
        def note(text, name=f.name):
            out.problems.append(f'{name}: {text}')
        try:
            n = _read_file(f, out, topics, note)
        except _Unusable as exc:
            if single:
                raise BagError(f'{f}: {exc}') from None
            note(str(exc))
            continue
        readable += 1
        listed = counts.get(os.path.normpath(f))
        if listed is not None and n < listed:
            note(f'metadata.yaml lists {listed} messages in it, {n} read')
    if not readable:
        raise BagError(f'{p}: no readable {_STORAGE_NAMES} file ({"; ".join(out.problems)})')
    if mode == 'message':
        _decompress(out)
    if order == 'log_time':
        out.messages.sort(key=lambda m: m.log_time_ns)
    out.topics = {k: (v[0], v[1]) for k, v in out.topics.items()}
    return out


def _read_file(f: Path, out: BagContents, topics: set | None, note,
               nested: bool = False) -> int:
    """The messages of one bag file (MCAP or sqlite3, by its first bytes, also zstd-compressed
    as a whole: rosbag2's ``compression_mode: file``; by its name when it is neither) into
    ``out``; returns how many had a known topic. _Unusable if it cannot be read at all."""
    with _open_regular(f) as fh:
        try:
            head = fh.read(len(SQLITE_MAGIC))
        except OSError as exc:
            raise _Unusable(f'cannot be read ({exc.strerror or exc})') from None
    if head == SQLITE_MAGIC:
        return _read_db3(f, out, topics, note)
    if head.startswith(_ZSTD_MAGIC) and not nested:
        return _read_compressed(f, out, topics, note)
    if f.suffix == '.db3' and not head.startswith(_MAGIC):
        raise _Unusable('not a sqlite3 file (empty)' if not head else
                        "not a sqlite3 file (no 'SQLite format 3' header)")
    data, pos = _load_mcap(f)
    reader = _FileReader(out, topics)
    scan = _FileScan(f.name, data, reader, out.problems)
    scan.run(pos)
    return reader.finish(scan.note)


def _read_compressed(f: Path, out: BagContents, topics: set | None, note) -> int:
    """A zstd-compressed bag file (``x.db3.zstd``, ``x.mcap.zstd``), decompressed to a
    temporary file and read from there; one cut short is read as far as it decompresses."""
    import tempfile
    with tempfile.TemporaryDirectory(prefix='gear_modal_bag_') as tmp:
        plain = Path(tmp) / (f.name[:-len('.zstd')] if f.name.endswith('.zstd')
                             else f.name + '.db3')
        why = _unzstd(f, plain)
        size = plain.stat().st_size
        if why and not size:
            raise _Unusable(f'zstd-compressed, and nothing of it decompresses ({why})')
        if why:
            note(f'zstd-compressed, and it decompresses only in part ({why}; {size} bytes): '
                 'read as far as that goes')
        return _read_file(plain, out, topics, note, nested=True)


def _unzstd(src: Path, dst: Path) -> str:
    """``src`` zstd-decompressed into ``dst``; '' or why it stopped early."""
    import zstandard
    dec = zstandard.ZstdDecompressor().decompressobj()
    try:
        with _open_regular(src) as fin, open(dst, 'wb') as fout:
            while part := fin.read(1 << 20):
                fout.write(dec.decompress(part))
    except (zstandard.ZstdError, OSError) as exc:
        return _why(exc)
    return '' if dec.eof else 'the compressed data ends early: cut short'


def _decompress(out: BagContents):
    """Every message's data zstd-decompressed (metadata.yaml: ``compression_mode: message``);
    one that cannot be is dropped, counted per topic in ``problems``."""
    import zstandard
    kept, bad = [], {}
    for m in out.messages:
        try:
            with zstandard.ZstdDecompressor().stream_reader(m.data) as r:
                data = r.read(_MAX_MESSAGE + 1)
            if len(data) > _MAX_MESSAGE:
                raise ValueError(f'more than {_MAX_MESSAGE} bytes')
        except (zstandard.ZstdError, ValueError):
            bad[m.topic] = bad.get(m.topic, 0) + 1
            continue
        m.data = data
        kept.append(m)
    out.messages = kept
    for topic, n in sorted(bad.items()):
        out.problems.append(f'{topic}: {n} messages not read: their data does not decompress '
                            '(metadata.yaml: compression_mode message, zstd)')


def _read_db3(f: Path, out: BagContents, topics: set | None, note) -> int:
    """The messages of one rosbag2 sqlite3 file into ``out`` (each with its topic's type from
    its row in ``topics``); returns how many had a known topic."""
    try:
        db = Db3File(f, note)
    except Db3Unreadable as exc:
        raise _Unusable(str(exc)) from None
    lost, kept = {}, 0
    try:
        names = db.topics()
        for name, typ in names.values():
            entry = out.topics.setdefault(name, [typ, 0])
            entry[0] = entry[0] or typ
        for tid, t_ns, data in db.messages():
            nt = names.get(tid)
            if nt is None:
                lost[tid] = lost.get(tid, 0) + 1
                continue
            out.topics[nt[0]][1] += 1
            kept += 1
            if topics is None or nt[0] in topics:
                out.messages.append(BagMessage(nt[0], nt[1], data, t_ns, t_ns))
    finally:
        db.close()
    for tid, n in sorted(lost.items()):
        note(f'skipped {n} messages of topic id {tid}: no readable row of its topics table '
             'has that id')
    return kept


def recover_bag(src, dst) -> tuple[BagContents, Path]:
    """Rewrite every readable message of a (possibly unfinished or damaged) bag as a clean,
    finished rosbag2 MCAP bag at ``dst``.

    Reads with :func:`read_bag` (so it keeps what that keeps, from MCAP or sqlite3 storage);
    messages whose schema was lost (no type) cannot be rewritten and are reported in
    ``problems``. The schemas written are the installed message definitions of each type (a
    type not installed here cannot be rewritten: FileNotFoundError). A .db3 source has no
    publish times: the log time stands for it.

    Parameters
    ----------
    src : path-like
        The damaged bag (directory, .mcap or .db3).
    dst : path-like
        A new bag directory.

    Returns
    -------
    (BagContents, Path)
        What was read, and ``dst``.

    Raises
    ------
    BagError
        ``src`` cannot be read at all (see :func:`read_bag`), or ``dst`` already holds a bag.
    """
    contents = read_bag(src)
    untyped: dict[str, int] = {}
    with BagWriter(dst) as w:
        for m in contents.messages:
            if not m.type:
                untyped[m.topic] = untyped.get(m.topic, 0) + 1
                continue
            w.write(m.topic, m.type, m.data, m.log_time_ns, m.publish_time_ns)
    for topic, n in untyped.items():
        contents.problems.append(f'{topic}: {n} messages not rewritten (their schema, hence '
                                 f'their type, was lost)')
    return contents, Path(dst)
