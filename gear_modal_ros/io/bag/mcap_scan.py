"""One MCAP file's bytes, read with damage recovery.

A whole file is read through its chunk index (its summary), so a chunk with a damaged length
field is still found; the data section is also walked record by record, and an unfinished or
damaged file resynchronises at the next readable chunk after a damaged part (see
:class:`_FileScan`). A chunk that fails its CRC or decompression is skipped. Every record read
is handed to a reader object (``summary(s)``, ``handle(record)``; the bag reader's
``_FileReader``); every damage is one line in ``problems``.

Package-internal: the names are for :mod:`gear_modal_ros.io.bag.reader`.
"""
from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from .files import _Unusable, _open_regular, _why

__all__ = ['_MAGIC', '_load_mcap', '_Msg', '_FileScan']

_MAGIC = b'\x89MCAP0\r\n'
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_DATA_END = 0x0F
_CHUNK_HEAD = 9 + 8 + 8 + 8 + 4 + 4     # opcode, length, times, sizes, crc, compression length
_MAX_CHUNK = 4 * 2 ** 30                # mcap's default record size limit
_COMPRESSIONS = (b'', b'zstd', b'lz4')
_CHUNK_CUT = 'the file ends inside a chunk'
_CUT = 'a record runs past the end of the file (cut short, or a damaged length)'


def _u64(data, offset: int) -> int:
    return struct.unpack_from('<Q', data, offset)[0]


def _load_mcap(path: Path) -> tuple[bytes, int]:
    """The bytes of one .mcap file and the offset just past its Header record; _Unusable if it
    is not a regular file or not an MCAP file."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Header
    with _open_regular(path) as fh:
        try:
            data = fh.read(len(_MAGIC))
            if data == _MAGIC:
                data += fh.read()
        except OSError as exc:
            raise _Unusable(f'cannot be read ({exc.strerror or exc})') from None
    if not data:
        raise _Unusable('not an MCAP file (empty)')
    if data[:len(_MAGIC)] != _MAGIC:
        raise _Unusable('not an MCAP file (no magic)')
    if len(data) < 17 or data[8] != _OP_HEADER:
        raise _Unusable('not an MCAP file (no header record after the magic)')
    end = 17 + _u64(data, 9)
    try:
        if end > len(data):
            raise ValueError('cut short')
        Header.read(ReadDataStream(io.BytesIO(data[17:end])))
    except Exception as exc:  # noqa: BLE001 - any decoder error: not a readable header
        raise _Unusable(f'not an MCAP file (unreadable header record: {_why(exc)})') from None
    if end == len(data):
        raise _Unusable('not an MCAP file (magic and header only, nothing recorded)')
    return data, end


def _inflate(compression: str, raw: bytes, size: int) -> bytes:
    """A chunk's records, decompressed to at most ``size`` + 1 bytes (a damaged frame cannot
    claim gigabytes), checked to be exactly ``size``."""
    if compression == 'zstd':
        import zstandard
        parts, total = [], 0
        with zstandard.ZstdDecompressor().stream_reader(raw) as r:
            while total <= size:
                part = r.read(min(1 << 20, size + 1 - total))
                if not part:
                    break
                parts.append(part)
                total += len(part)
        data = b''.join(parts)
    elif compression == 'lz4':
        try:
            import lz4.frame
        except ImportError:
            raise ValueError('lz4 compression needs the lz4 package') from None
        data = lz4.frame.LZ4FrameDecompressor().decompress(raw, max_length=size + 1)
    else:
        data = raw
    if len(data) != size:
        raise ValueError(f'{len(data)} bytes after decompression, the chunk says {size}')
    return data


class _Msg(NamedTuple):
    """A Message record's fields (what the reader keeps of it)."""

    channel_id: int
    log_time: int
    publish_time: int
    data: bytes


_MSG_HEAD = struct.Struct('<BQHIQQ')       # opcode, length, channel, sequence, log, publish


def _chunk_records(data: bytes) -> list:
    """The Schema, Channel and Message records of decompressed chunk data.

    Message records (nearly all of them) are split here, the rest by the mcap library; any
    record that does not fit its chunk leaves the whole chunk to the library (which says
    why it cannot be read)."""
    out, pos, n, head = [], 0, len(data), _MSG_HEAD.size
    view = memoryview(data)
    while pos < n:
        if data[pos] != _OP_MESSAGE or pos + head > n:
            return _library_records(data)
        _, length, cid, _, log, pub = _MSG_HEAD.unpack_from(data, pos)
        end = pos + 9 + length
        if length < head - 9 or end > n:
            return _library_records(data)
        out.append(_Msg(cid, log, pub, bytes(view[pos + head:end])))
        pos = end
    return out


def _library_records(data: bytes) -> list:
    from mcap.records import Chunk
    from mcap.stream_reader import breakup_chunk
    return breakup_chunk(Chunk(compression='', data=data, message_end_time=0,
                               message_start_time=0, uncompressed_crc=0,
                               uncompressed_size=len(data)))


@dataclass
class _ChunkAt:
    """A chunk record's fields as found at ``offset`` (its data is ``[begin, end)``)."""

    offset: int
    length: int             # the record length field
    start_ns: int
    end_ns: int
    size: int               # uncompressed
    crc: int
    compression: str
    begin: int
    end: int
    fixed: str = ''         # how damaged length fields were worked around

    @property
    def exact(self) -> bool:
        """Its record length field agrees with its contents."""
        return self.length == self.end - self.offset - 9


class _FileScan:
    """Every readable record of one .mcap file's bytes, handed to ``reader`` (the bag
    reader's ``_FileReader``: ``summary(s)``, ``handle(record)``).

    A whole file's chunk index (its summary) locates chunks whatever their length fields say;
    the data section is also walked record by record, and after a damaged part the walk
    resynchronises at the next chunk record that decodes (opcode 0x06, plausible fields, its
    data decompressing to the stated size with the stated CRC). A chunk that fails its CRC or
    decompression is skipped. Each such event is one line in ``problems``.
    """

    def __init__(self, name: str, data: bytes, reader, problems: list):
        self.name, self.data, self.reader, self.problems = name, data, reader, problems
        self.index: dict = {}               # chunk offset -> ChunkIndex (from the summary)
        self.visited: set = set()           # chunk offsets read (or reported)
        self._decoded: dict = {}            # chunk offset -> records or error, found by resync

    def note(self, text: str):
        self.problems.append(f'{self.name}: {text}')

    def run(self, pos: int):
        """Read from ``pos`` (just past the header), then every indexed chunk not yet read."""
        self._summary()
        self._walk(pos)
        for off in sorted(set(self.index) - self.visited):
            c = self._fields(off) if off < len(self.data) else 'beyond the end of the file'
            if isinstance(c, str):
                self.note(f'the chunk index points at byte {off}, where no chunk can be read '
                          f'({c})')
                continue
            self.visited.add(off)
            self._take(c, self._decode(c))

    def _summary(self):
        from mcap.reader import make_reader
        d = self.data
        if len(d) < 2 * len(_MAGIC) + 29 or d[-len(_MAGIC):] != _MAGIC:
            return                                      # unfinished: no summary, no footer
        try:
            s = make_reader(io.BytesIO(d)).get_summary()
        except Exception as exc:  # noqa: BLE001 - a damaged summary: walk the data instead
            self.note(f'its summary is unreadable ({_why(exc)}); read record by record')
            return
        if s is not None:
            self.reader.summary(s)
            self.index = {ci.chunk_start_offset: ci for ci in s.chunk_indexes}

    def _walk(self, pos: int):
        """The data section record by record, from ``pos`` to DataEnd or the footer."""
        d, n = self.data, len(self.data)
        while pos < n:
            if d[pos] in (_OP_DATA_END, _OP_FOOTER) and self._fits(pos):
                return
            nxt = self._chunk(pos) if d[pos] == _OP_CHUNK else self._record(pos)
            if isinstance(nxt, str):
                nxt = self._resync(pos + 1, pos, nxt)
            if nxt is None:
                return
            pos = nxt
        self.note('unfinished (it ends without a footer: its writer did not finish it); '
                  'every complete record read')

    def _fits(self, off: int) -> bool:
        return off + 9 <= len(self.data) and off + 9 + _u64(self.data, off + 1) <= len(self.data)

    def _plausible(self, off: int) -> bool:
        """A record can start at ``off``: a valid opcode and a sane length (a record cut off
        by the end of the file counts: it is reported when reached), or the end of the file."""
        d = self.data
        if off >= len(d):
            return off == len(d)
        if d[off] == _OP_CHUNK:
            c = self._fields(off)
            return not isinstance(c, str) or c == _CHUNK_CUT
        if not (_OP_HEADER <= d[off] <= _OP_DATA_END or d[off] >= 0x80):
            return False
        return off + 9 > len(d) or _u64(d, off + 1) <= _MAX_CHUNK

    def _record(self, pos: int):
        """A record other than a chunk: the next offset, or why it is damaged. A Schema or
        Channel whose fields fill its length exactly is trusted (what follows is checked when
        reached); another record only if a plausible record follows it."""
        from mcap.data_stream import ReadDataStream
        from mcap.records import Channel, Message, Schema
        d, op = self.data, self.data[pos]
        if not (_OP_HEADER <= op <= _OP_DATA_END or op >= 0x80):
            return f'no valid record there (opcode 0x{op:02x})'
        if not self._fits(pos):
            return _CUT
        length = _u64(d, pos + 1)
        end, rec, exact = pos + 9 + length, None, False
        kinds = {_OP_SCHEMA: Schema, _OP_CHANNEL: Channel, _OP_MESSAGE: Message}
        if op in kinds:
            stream = ReadDataStream(io.BytesIO(d[pos + 9:end]))
            try:
                rec = (Message.read(stream, length) if op == _OP_MESSAGE
                       else kinds[op].read(stream))
            except Exception as exc:  # noqa: BLE001 - a damaged record
                return f'an unreadable {kinds[op].__name__} record ({_why(exc)})'
            exact = op != _OP_MESSAGE and stream.count == length
        if not exact and not self._plausible(end):
            return f'no valid record after a record of opcode 0x{op:02x} (a damaged length?)'
        if rec is not None:
            self.reader.handle(rec)
        return end

    def _chunk(self, pos: int):
        """The chunk at ``pos``: its records taken (or it reported as corrupt); the next
        offset (where a damage is reported when reached), or why it is damaged (str)."""
        c = self._fields(pos)
        if isinstance(c, str):
            return c
        records = self._decoded.pop(pos) if pos in self._decoded else self._decode(c)
        if isinstance(records, str) and not c.exact and pos not in self.index:
            return f'a damaged chunk ({records})'       # no trustworthy end: resynchronise
        if pos not in self.visited:
            self.visited.add(pos)
            self._take(c, records)
        ends = c.offset + 9 + c.length
        return ends if not self._plausible(c.end) and self._plausible(ends) else c.end

    def _take(self, c: _ChunkAt, records):
        if isinstance(records, str):
            self.note(f'skipped a corrupt chunk at byte {c.offset} (messages {c.start_ns}..'
                      f'{c.end_ns} ns): {records}')
        else:
            for r in records:
                self.reader.handle(r)
        if not c.fixed and not c.exact and not self._plausible(c.offset + 9 + c.length):
            c.fixed = (f'the chunk at byte {c.offset} has a damaged record length ({c.length}; '
                       f'its contents take {c.end - c.offset - 9} bytes): read by its contents')
        if c.fixed:
            self.note(c.fixed)

    def _fields(self, off: int):
        """The chunk fields at ``off`` (_ChunkAt), or why there is no chunk there. With a chunk
        index entry for ``off``, its compression and compressed size are used (and a damaged
        length field in the file is said in ``fixed``)."""
        d, n, hint = self.data, len(self.data), self.index.get(off)
        if off + _CHUNK_HEAD > n:
            return _CHUNK_CUT
        if d[off] != _OP_CHUNK and hint is None:
            return 'no chunk there'
        t0, t1, size, crc, clen = struct.unpack_from('<QQQII', d, off + 9)
        comp = bytes(d[off + _CHUNK_HEAD:off + _CHUNK_HEAD + clen]) if clen <= 8 else None
        own = None
        if comp in _COMPRESSIONS and off + _CHUNK_HEAD + clen + 8 <= n:
            own = (comp.decode(), _u64(d, off + _CHUNK_HEAD + clen))
        fixed = ''
        if hint is not None:
            found = (hint.compression, hint.compressed_size)
            if own != found:
                fixed = (f'the chunk at byte {off} has damaged fields (compression, size: '
                         f'{own or "unreadable"}; its index says {found}); read by its index')
            own = found
        if own is None:
            return 'no valid chunk header'
        begin = off + _CHUNK_HEAD + len(own[0]) + 8
        if size > _MAX_CHUNK or (not own[0] and size != own[1]):
            return 'no valid chunk header'
        if begin + own[1] > n:
            return _CHUNK_CUT
        return _ChunkAt(off, _u64(d, off + 1), t0, t1, size, crc, own[0], begin,
                        begin + own[1], fixed)

    def _decode(self, c: _ChunkAt):
        """The chunk's records, or why they cannot be read."""
        try:
            data = _inflate(c.compression, self.data[c.begin:c.end], c.size)
            if c.crc and zlib.crc32(data) != c.crc:
                return (f'CRC mismatch (stored {c.crc:#010x}, computed '
                        f'{zlib.crc32(data):#010x})')
            return _chunk_records(data)
        except Exception as exc:  # noqa: BLE001 - damaged data: any decoder error
            return _why(exc)

    def _resync(self, start: int, bad: int, why: str):
        """The offset of the next chunk from ``start`` on that can be read, or None."""
        d, off = self.data, start
        while (off := d.find(b'\x06', off)) >= 0:
            if off not in self.visited and self._resumable(off):
                self.note(f'skipped bytes {bad}..{off} of {len(d)} ({why}); resumed at the '
                          f'chunk there')
                return off
            off += 1
        self.note(f'stopped at a damaged or unfinished part at byte {bad} of {len(d)} ({why}); '
                  f'no readable chunk after it')
        return None

    def _resumable(self, off: int) -> bool:
        """A chunk starts at ``off``: indexed there, or plausible fields and either its data
        decodes or its record length agrees exactly (a corrupt chunk, reported as such)."""
        if off in self.index:
            return True
        c = self._fields(off)
        if isinstance(c, str):
            return False
        self._decoded[off] = records = self._decode(c)
        if isinstance(records, str) and not c.exact:
            del self._decoded[off]
            return False
        return True
