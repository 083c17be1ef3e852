"""The rosbag2 MCAP bag writer (chunked, size-rotated, finished on exit) and metadata.yaml.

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
"""
from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from pathlib import Path

import yaml

from ...errors import BagError
from .files import _O_CLOEXEC
from .schema import qos_yaml, schema_text, type_hash

__all__ = ['BagWriter']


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
