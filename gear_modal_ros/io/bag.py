"""rosbag2-compatible MCAP bags: writer (chunked, size-rotated, finished on exit) and reader.

Writer layout (what ``ros2 bag`` and the ``rosbags`` reader expect):

- a bag directory with ``metadata.yaml`` and ``<name>_<i>.mcap`` files;
- MCAP header profile ``ros2``; schema name ``pkg/msg/Type``, encoding ``ros2msg``, text = the
  root .msg then every nested dependency once (``=====...`` separator, ``MSG: pkg/Type``);
- channel message encoding ``cdr``, metadata ``offered_qos_profiles`` (YAML list as a string,
  Jazzy policy names) and ``topic_type_hash`` (RIHS01 from ``share/<pkg>/msg/<Type>.json``);
- a ``rosbag2`` metadata record with ``serialized_metadata`` in each file;
- each schema and channel also once as a plain record outside the chunks (an identical
  repeat, allowed by the MCAP spec), so a damaged first chunk does not orphan the channels;
- every file created exclusively, never through a symlink (see ``BagWriter``);
- ``metadata.yaml`` at version 9, key for key as rosbag2 Jazzy (0.26.x) writes it
  (``rosbag2_storage/yaml.hpp``, ``convert<BagMetadata>::encode``): ``offered_qos_profiles`` is
  a YAML sequence of profiles there (a string only before version 9), with policy names and
  ``{sec, nsec}`` durations (``qos.cpp``, ``convert<rclcpp::QoS>::encode``); times
  ``{nanoseconds_since_epoch}``, durations ``{nanoseconds}``; an empty ``custom_data`` is null
  (yaml-cpp writes ``~``) and a file or bag without messages starts at INT64_MAX, as
  ``SequentialWriter::init_metadata`` leaves it;
- payload = ``rclpy.serialization.serialize_message``; log_time = receive time.

The reader keeps what a standard reader keeps and more: whole files through their chunk
index, unfinished or damaged ones record by record with resynchronisation at the next readable
chunk; it reads every file of a bag directory, refuses what is not a regular MCAP file and
never follows ``relative_file_paths`` out of the directory (see ``read_bag``). It also reads
rosbag2's sqlite3 storage (``.db3``, the default before Jazzy) with the same care
(:mod:`gear_modal_ros.io.db3`), into the same ``BagContents``.

This module needs the ROS message packages only for schema text (files under share/) and for
(de)serialisation in the reader helpers; it never starts rclpy.
"""
from __future__ import annotations

import io
import json
import os
import re
import stat
import struct
import sys
import sysconfig
import threading
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import yaml

from ..errors import BagError
from .db3 import SQLITE_MAGIC, Db3File, Db3Unreadable

__all__ = ['BagWriter', 'BagMessage', 'BagContents', 'read_bag', 'recover_bag', 'bag_files',
           'schema_text', 'type_hash', 'share_dirs']

PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def share_dirs() -> list[Path]:
    """Where message definitions are looked up.

    Returns
    -------
    list of Path
        ``<prefix>/share`` of every ``AMENT_PREFIX_PATH`` entry, then of this Python's data
        and ``sys.prefix`` directories.
    """
    dirs = []
    for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if p:
            dirs.append(Path(p) / 'share')
    dirs += [Path(sysconfig.get_paths()['data']) / 'share', Path(sys.prefix) / 'share']
    return dirs


def _msg_file(pkg: str, name: str, ext: str) -> Path:
    for d in share_dirs():
        p = d / pkg / 'msg' / f'{name}.{ext}'
        if p.is_file():
            return p
    raise FileNotFoundError(f'message definition {pkg}/msg/{name}.{ext} not found under '
                            f'{", ".join(str(d) for d in share_dirs())}')


def _split(type_name: str) -> tuple[str, str]:
    parts = type_name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise BagError(f'message type {type_name!r}: expected pkg/msg/Type')


def schema_text(type_name: str) -> str:
    """ros2msg schema: root definition, then each nested type once, depth first.

    Parameters
    ----------
    type_name : str
        ``pkg/msg/Type`` (or ``pkg/Type``).

    Returns
    -------
    str
        The schema text rosbag2 writes (``=====...`` separator, ``MSG: pkg/Type``).
    """
    pkg, name = _split(type_name)
    root = _msg_file(pkg, name, 'msg').read_text()
    out, seen = [root], set()

    def deps(text, ctx_pkg):
        found = []
        for line in text.splitlines():
            tokens = line.split('#', 1)[0].split()
            if len(tokens) < 2 or '=' in tokens[1]:
                continue                      # blank, comment or constant
            base = re.sub(r'<=\d+$', '', re.sub(r'\[.*\]$', '', tokens[0]))
            if base in PRIMITIVES:
                continue
            if '/' in base:
                p, n = base.split('/')[0], base.split('/')[-1]
            elif base == 'Header':
                p, n = 'std_msgs', 'Header'
            else:
                p, n = ctx_pkg, base
            found.append((p, n))
        return found

    def visit(text, ctx):
        for p, n in deps(text, ctx):
            if (p, n) in seen:
                continue
            seen.add((p, n))
            t = _msg_file(p, n, 'msg').read_text()
            out.append('\n' + '=' * 80 + '\n' + f'MSG: {p}/{n}\n' + t)
            visit(t, p)

    visit(root, pkg)
    return ''.join(out)


def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``type_name`` (``pkg/msg/Type``) from its installed .json.

    Parameters
    ----------
    type_name : str

    Returns
    -------
    str
        ``RIHS01_<hex>``.
    """
    pkg, name = _split(type_name)
    data = json.loads(_msg_file(pkg, name, 'json').read_text())
    full = f'{pkg}/msg/{name}'
    for h in data.get('type_hashes', []):
        if h.get('type_name') == full:
            return h['hash_string']
    raise KeyError(f'no type hash for {full}')


def qos_yaml(reliable: bool, depth: int = 10, transient_local: bool = False) -> str:
    """offered_qos_profiles as rosbag2 Jazzy writes it in MCAP channel metadata: a YAML list as a
    string (``serialize_rclcpp_qos_vector``, version 9 forms: policy names, ``{sec, nsec}``
    durations, RMW_DURATION_INFINITE = 9223372036 s 854775807 ns). metadata.yaml (version 9)
    holds the same list as a YAML sequence, not a string.

    Parameters
    ----------
    reliable : bool
        Reliability ``reliable`` (else ``best_effort``).
    depth : int
        History depth (keep_last).
    transient_local : bool
        Durability ``transient_local`` (else ``volatile``).

    Returns
    -------
    str
        The YAML text (no trailing newline).
    """
    inf = {'sec': 9223372036, 'nsec': 854775807}
    prof = {'history': 'keep_last', 'depth': depth,
            'reliability': 'reliable' if reliable else 'best_effort',
            'durability': 'transient_local' if transient_local else 'volatile',
            'deadline': dict(inf), 'lifespan': dict(inf), 'liveliness': 'automatic',
            'liveliness_lease_duration': dict(inf), 'avoid_ros_namespace_conventions': False}
    return yaml.safe_dump([prof], sort_keys=False).rstrip('\n')


class _Dumper(yaml.SafeDumper):
    """Plain YAML: no ``&id``/``*id`` aliases (yaml-cpp writes none either)."""

    def ignore_aliases(self, data):
        return True


def _dump(data) -> str:
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False)


# rosbag2's "no message yet" time: time_point(nanoseconds::max()) (SequentialWriter::init_metadata)
_NO_TIME = 2 ** 63 - 1


@dataclass
class _Topic:
    name: str
    type: str
    qos: str
    hash: str
    count: int = 0


@dataclass
class _File:
    path: str
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0


# Output files are created exclusively (O_EXCL) and never through a symlink (O_NOFOLLOW), relative
# to the bag directory opened without following a symlink either: a link planted at a file's or
# at the directory's name is refused or (metadata.yaml.tmp, our own scratch name) removed, never
# written through.
_O_CLOEXEC = getattr(os, 'O_CLOEXEC', 0)
_O_NOFOLLOW = getattr(os, 'O_NOFOLLOW', 0)
_DIR_FD = os.open in os.supports_dir_fd and hasattr(os, 'O_DIRECTORY')
_TMP = 'metadata.yaml.tmp'


class BagWriter:
    """Thread-safe rosbag2 MCAP bag writer with size rotation.

    ``write(topic, type, data, log_time_ns, publish_time_ns)``; topics are registered on first
    use (``reliable`` picks the QoS recorded). ``close()`` finishes the current file and writes
    metadata.yaml; it is idempotent and safe to call from a signal handler's finally.

    Every schema and channel is written twice in each file: inside the current chunk (as every
    MCAP writer does) and once more as a plain record just before it, outside any chunk, so a
    reader of an unfinished file whose first chunk is damaged still knows every channel.

    Parameters
    ----------
    directory : path-like
        The bag directory (created; refused if it already holds a bag or is a symlink).
    max_bytes : int
        Start a new .mcap file beyond this size [bytes].
    chunk_size : int
        MCAP chunk size [bytes]: after a crash every completed chunk is recoverable.
    name : str or None
        File name stem (default: the directory's name).
    """

    def __init__(self, directory, max_bytes: int = 256 * 1024 * 1024,
                 chunk_size: int = 256 * 1024, name: str | None = None):
        from mcap.writer import CompressionType, Writer
        self._Writer, self._compression = Writer, CompressionType.ZSTD
        self.dir = Path(directory)
        self.name = name or self.dir.name
        if not self.name or self.name in ('.', '..') or '/' in self.name or os.sep in self.name:
            raise BagError(f'{self.dir}: {self.name!r} cannot name the bag files (a plain file '
                           f'name stem is needed)')
        if os.path.lexists(self.dir / 'metadata.yaml') or any(self.dir.glob('*.mcap')):
            raise BagError(f'{self.dir}: a bag is already there (choose a new directory)')
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f'{self.dir}: cannot create the bag directory '
                           f'({exc.strerror or exc})') from None
        os.close(self._open_dir())      # refuse a symlinked directory before writing anything
        self.max_bytes, self.chunk_size = int(max_bytes), int(chunk_size)
        self.topics: dict[str, _Topic] = {}
        self.files: list[_File] = []
        self._lock = threading.RLock()
        self._fh = self._w = None
        self._failed: BagError | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq = 0
        self.closed = False
        self._open_next()
        self._write_metadata()          # a killed writer still leaves a listing of its files

    def _open_dir(self) -> int:
        """A descriptor of the bag directory, opened without following a symlink (-1 where the
        platform has no ``dir_fd`` support: then paths are used)."""
        if not _DIR_FD:
            return -1
        try:
            return os.open(self.dir, os.O_RDONLY | os.O_DIRECTORY | _O_NOFOLLOW | _O_CLOEXEC)
        except OSError as exc:
            why = ('it is a symlink (give a new directory)' if os.path.islink(self.dir)
                   else exc.strerror or str(exc))
            raise BagError(f'{self.dir}: cannot write the bag there: {why}') from None

    def _create(self, dfd: int, name: str) -> int:
        """A new file ``name`` in the bag directory: exclusive create, no symlink followed."""
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | _O_NOFOLLOW | _O_CLOEXEC
        if dfd < 0:
            return os.open(self.dir / name, flags, 0o644)
        return os.open(name, flags, 0o644, dir_fd=dfd)

    def _open_next(self):
        f = _File(f'{self.name}_{len(self.files)}.mcap')
        dfd = self._open_dir()
        try:
            fd = self._create(dfd, f.path)
        except OSError as exc:
            why = ('something is already there (a file or a symlink): not overwritten'
                   if isinstance(exc, FileExistsError) else exc.strerror or str(exc))
            raise BagError(f'{self.dir / f.path}: cannot create it: {why}') from None
        finally:
            if dfd >= 0:
                os.close(dfd)
        self._fh = os.fdopen(fd, 'wb')
        self.files.append(f)
        self._w = self._Writer(self._fh, chunk_size=self.chunk_size, compression=self._compression)
        self._w.start(profile='ros2', library='gear_modal_ros')
        self._schemas, self._channels = {}, {}
        for t in self.topics.values():
            self._register(t)

    def _register(self, t: _Topic):
        from mcap.records import Channel, Schema
        if t.type not in self._schemas:
            data = schema_text(t.type).encode()
            sid = self._w.register_schema(name=t.type, encoding='ros2msg', data=data)
            self._schemas[t.type] = sid
            self._plain(Schema(id=sid, name=t.type, encoding='ros2msg', data=data))
        meta = {'offered_qos_profiles': t.qos, 'topic_type_hash': t.hash}
        cid = self._w.register_channel(topic=t.name, message_encoding='cdr',
                                       schema_id=self._schemas[t.type], metadata=meta)
        self._channels[t.name] = cid
        self._plain(Channel(id=cid, topic=t.name, message_encoding='cdr',
                            schema_id=self._schemas[t.type], metadata=meta))

    def _plain(self, record):
        """``record`` (a Schema or Channel the mcap Writer just put in its current chunk) once
        more outside any chunk. Between two calls the Writer has written every record that is
        not in the chunk being built, so this lands between records; an identical repeat is
        allowed by the MCAP spec, and data-section CRCs are off (DataEnd CRC 0)."""
        from mcap.data_stream import RecordBuilder
        rb = RecordBuilder()
        record.write(rb)
        self._fh.write(rb.end())

    def add_topic(self, topic: str, type_name: str, reliable: bool = True):
        """Register ``topic`` (ROS type ``type_name``) now; ``write`` does it on first use."""
        with self._lock:
            if topic in self.topics:
                return
            t = _Topic(topic, type_name, qos_yaml(reliable), type_hash(type_name))
            self.topics[topic] = t
            if self._w is not None:
                self._register(t)

    def write(self, topic: str, type_name: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, reliable: bool = True):
        """Add one serialized message (ignored once closed); rotates beyond ``max_bytes``.

        Raises
        ------
        BagError
            The next file of a rotation could not be created (then every later write too).
        """
        self.write_many(topic, type_name, [(data, log_time_ns, publish_time_ns)], reliable)

    def write_many(self, topic: str, type_name: str, messages, reliable: bool = True):
        """Add serialized messages of one topic, in order: ``(data, log_time_ns,
        publish_time_ns or None)`` each (a replay's recorded inputs, in batches); as
        :meth:`write`, once per batch for the lock and the bookkeeping."""
        with self._lock:
            if self.closed:
                return
            if self._failed is not None:
                raise self._failed
            if topic not in self.topics:
                self.add_topic(topic, type_name, reliable)
            i = 0
            while i < len(messages):
                i = self._add(topic, messages, i)
                self._rotate_if_full()

    def _add(self, topic: str, messages, i: int) -> int:
        """Messages from index ``i`` on, until the file is full; the index after the last."""
        add, cid, f = self._w.add_message, self._channels[topic], self.files[-1]
        start = i
        lo = hi = None
        try:
            while i < len(messages):
                data, t_ns, pub_ns = messages[i]
                t_ns = int(t_ns)
                add(channel_id=cid, log_time=t_ns, data=data,
                    publish_time=int(pub_ns or t_ns), sequence=self._seq + i - start)
                lo = t_ns if lo is None or t_ns < lo else lo
                hi = t_ns if hi is None or t_ns > hi else hi
                i += 1
                if self._fh.tell() >= self.max_bytes:
                    break
        finally:                         # the messages written count, even if one failed
            self._seq += i - start
            self.topics[topic].count += i - start
            f.count += i - start
            if lo is not None:
                f.start_ns = lo if f.start_ns is None else min(f.start_ns, lo)
                f.end_ns = hi if f.end_ns is None else max(f.end_ns, hi)
        return i

    def _rotate_if_full(self):
        """A new file beyond ``max_bytes`` (the footer of this one written first)."""
        f = self.files[-1]
        if self._fh.tell() >= self.max_bytes:
            try:
                self._finish_file()
            except OSError as exc:          # the footer did not fit: no further file
                self._failed = BagError(f'{self.dir}: finishing {f.path} failed '
                                        f'({exc.strerror or exc}); later messages not '
                                        'recorded')
                raise self._failed from None
            try:
                self._open_next()
            except BagError as exc:
                self._failed = exc
                raise
            finally:
                self._write_metadata()

    def _metadata(self) -> dict:
        """metadata.yaml content, version 9, as rosbag2 Jazzy writes it
        (rosbag2_storage/yaml.hpp, ``convert<BagMetadata>::encode``)."""
        starts = [f.start_ns for f in self.files if f.start_ns is not None]
        ends = [f.end_ns for f in self.files if f.end_ns is not None]
        start = min(starts) if starts else _NO_TIME
        return {'rosbag2_bagfile_information': {
            'version': 9,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': (max(ends) - start) if ends else 0},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(t.count for t in self.topics.values()),
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type, 'serialization_format': 'cdr',
                                    # v9: a sequence of profiles, parsed from the very string
                                    # the MCAP channel carries (so both always agree)
                                    'offered_qos_profiles': yaml.safe_load(t.qos) or [],
                                    'type_description_hash': t.hash},
                 'message_count': t.count} for t in self.topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [f.path for f in self.files],
            'files': [{'path': f.path,
                       'starting_time': {'nanoseconds_since_epoch': _NO_TIME
                                         if f.start_ns is None else f.start_ns},
                       'duration': {'nanoseconds': (f.end_ns - f.start_ns)
                                    if f.start_ns is not None else 0},
                       'message_count': f.count} for f in self.files],
            'custom_data': None,        # empty map: yaml-cpp writes ~
            'ros_distro': 'jazzy',
        }}

    def _finish_file(self):
        meta = self._metadata()['rosbag2_bagfile_information']
        try:
            self._w.add_metadata('rosbag2', {'serialized_metadata': _dump(meta)})
            self._w.finish()
        finally:
            # the descriptor is closed even when the disk refused the footer
            fh, self._fh, self._w = self._fh, None, None
            fh.close()

    def close(self):
        with self._lock:
            if self.closed:
                return
            self.closed = True
            try:
                if self._w is not None:
                    self._finish_file()
            finally:
                self._write_metadata()

    def _write_metadata(self):
        """metadata.yaml, replaced atomically: written to a new metadata.yaml.tmp (a stale or
        planted entry of that name is removed first, a symlink as a link), then renamed over
        metadata.yaml (a rename replaces a symlink there, it does not follow it)."""
        text = _dump(self._metadata()).encode()
        dfd = self._open_dir()
        at = {} if dfd < 0 else {'dir_fd': dfd}
        tmp = _TMP if dfd >= 0 else str(self.dir / _TMP)
        try:
            try:
                fd = self._create(dfd, _TMP)
            except FileExistsError:
                os.unlink(tmp, **at)
                fd = self._create(dfd, _TMP)
            with os.fdopen(fd, 'wb') as fh:
                fh.write(text)
            os.replace(tmp, 'metadata.yaml' if dfd >= 0 else str(self.dir / 'metadata.yaml'),
                       src_dir_fd=at.get('dir_fd'), dst_dir_fd=at.get('dir_fd'))
        except OSError as exc:
            raise BagError(f'{self.dir / "metadata.yaml"}: cannot write it '
                           f'({exc.strerror or exc})') from None
        finally:
            if dfd >= 0:
                os.close(dfd)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# --------------------------------------------------------------------------------------------
# Reading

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


_MAGIC = b'\x89MCAP0\r\n'
#: the storage files of a bag directory: rosbag2's MCAP and sqlite3 storages
_STORAGE_EXTS = ('.mcap', '.db3')
_STORAGE_NAMES = '.mcap or .db3'
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_DATA_END = 0x0F
_CHUNK_HEAD = 9 + 8 + 8 + 8 + 4 + 4     # opcode, length, times, sizes, crc, compression length
_MAX_CHUNK = 4 * 2 ** 30                # mcap's default record size limit
_COMPRESSIONS = (b'', b'zstd', b'lz4')
_MAX_METADATA = 64 * 2 ** 20
_MAX_MESSAGE = 1 << 30                  # a decompressed message beyond this is refused [bytes]
_ZSTD_MAGIC = b'\x28\xb5\x2f\xfd'
_CHUNK_CUT = 'the file ends inside a chunk'
_CUT = 'a record runs past the end of the file (cut short, or a damaged length)'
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


class _FileScan:
    """Every readable record of one .mcap file's bytes, handed to a _FileReader.

    A whole file's chunk index (its summary) locates chunks whatever their length fields say;
    the data section is also walked record by record, and after a damaged part the walk
    resynchronises at the next chunk record that decodes (opcode 0x06, plausible fields, its
    data decompressing to the stated size with the stated CRC). A chunk that fails its CRC or
    decompression is skipped. Each such event is one line in ``problems``.
    """

    def __init__(self, name: str, data: bytes, reader: _FileReader, problems: list):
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


def read_bag(path, topics: set | None = None, order: str = 'log_time') -> BagContents:
    """Read every readable message (all topics, or ``topics``) of a bag, in log-time order
    (or as recorded).

    Every file of a directory is read (see :func:`bag_files`), MCAP or sqlite3 (.db3) by its
    first bytes. A whole MCAP file is read through its chunk index, so a chunk with a damaged
    length field is still found; an unfinished or damaged one record by record, resuming at
    the next readable chunk after a damaged part. A chunk that fails its CRC or decompression
    is skipped. A .db3 file is read read-only in rowid order, resuming after damaged pages
    (see :mod:`gear_modal_ros.io.db3`); its messages have no publish time (``publish_time_ns``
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
