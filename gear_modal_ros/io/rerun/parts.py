"""The recording's .rrd parts: opening, log time and flushing, rotation, finishing, the CLI.

Few temporal entities and a 2 s batching tick keep the number of chunks small: the SDK keeps
a little bookkeeping per chunk for the file footer until the file is closed, so a stream of
many small chunks grows without bound. For runs of months the file is also rotated every
``rotate_s`` seconds of log time (``<name>.rrd``, ``<name>.1.rrd``, ...; same recording id, so
the viewer merges the parts); each part has the static entities and the default blueprint.
With ``connect_url`` the stream goes to the file and the viewer (both sinks). A part written
without its footer (the live node) gets it when it is closed (:func:`finish_part`).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import numpy as np

from ...monitor.session import went_back

__all__ = ['PartWriter', 'LogTimeRate', 'finish_part', 'rerun_cli', 'quiet_footer_warning',
           'FINISH_RESERVE_BYTES']

#: free space a part's finishing leaves on its disk beyond the part's size [bytes]
FINISH_RESERVE_BYTES = 256 << 20


def rerun_cli() -> str:
    """The ``rerun`` executable of this environment (else the one on PATH).

    Returns
    -------
    str
        Its path, or ``rerun``.
    """
    exe = Path(sys.executable).parent / 'rerun'
    return str(exe) if exe.exists() else 'rerun'


def finish_part(path, timeout_s: float) -> str:
    """Give a closed, footerless part its footer: ``rerun rrd optimize`` (the same data in
    fewer chunks, with the manifest) to a temporary file that then replaces the part.

    Parameters
    ----------
    path : path-like
        The closed part.
    timeout_s : float
        How long ``rerun rrd optimize`` may take [s].

    Returns
    -------
    str
        '' on success, else why the part was left as it is (still a valid, loadable RRD).
    """
    path = Path(path)
    tmp = path.with_name(path.name + '.finishing')
    try:
        free = shutil.disk_usage(path.parent).free
        if free < path.stat().st_size + FINISH_RESERVE_BYTES:
            # never the one to fill a disk the bag still writes to
            return f'{path.name} left without its footer: {free >> 20} MiB free on its disk'
        r = subprocess.run([rerun_cli(), 'rrd', 'optimize', '-o', str(tmp), str(path)],
                           capture_output=True, text=True, timeout=timeout_s)
        if r.returncode != 0 or not tmp.exists():
            raise OSError(r.stderr.strip().splitlines()[-1] if r.stderr.strip()
                          else f'exit {r.returncode}')
        os.replace(tmp, path)
        return ''
    except (OSError, subprocess.SubprocessError) as exc:
        tmp.unlink(missing_ok=True)
        return f'{path.name} left without its footer: {exc}'


def quiet_footer_warning() -> None:
    """The SDK warns about every part without a footer (a choice made here, see
    :class:`PartWriter`'s ``write_footer``); keep its other warnings. Only before rerun is
    imported, and only if the user did not set RUST_LOG."""
    if 'rerun' not in sys.modules and 'RUST_LOG' not in os.environ:
        os.environ['RUST_LOG'] = 'warn,re_log_encoding::rrd::file_sink=error'


class LogTimeRate:
    """Rate limits in log time, one per name.

    Attributes
    ----------
    last_ns : dict
        Name -> the log time it was last due [ns].
    """

    def __init__(self):
        self.last_ns: dict[str, int] = {}

    def due(self, what: str, t_ns: int, period_s: float) -> bool:
        """At most once per ``period_s`` of log time (slightly earlier log times are not due;
        after a time reversal the period restarts on the new time line).

        Parameters
        ----------
        what : str
            The name of the limit.
        t_ns : int
            Log time [ns].
        period_s : float
            The period [s].

        Returns
        -------
        bool
            True (and the period restarts at ``t_ns``) if due.
        """
        last = self.last_ns.get(what)
        if last is not None and (t_ns - last) * 1e-9 < period_s and not went_back(t_ns, last):
            return False
        self.last_ns[what] = t_ns
        return True


class PartWriter:
    """One recording written as parts: its stream ``rec``, static content, log time, flushes.

    Parameters
    ----------
    rr : module
        The ``rerun`` SDK.
    path : path-like
        The first part's file; later parts are ``<stem>.<i>.rrd`` beside it.
    blueprint : callable
        Returns the default blueprint of a part (called for each part).
    application_id : str
        The recording's application id.
    connect_url : str or None
        Also stream to a viewer at this gRPC url.
    rotate_s : float
        New part every ``rotate_s`` seconds of log time (0: never).
    flush_timeout_s : float
        > 0 (replay): wait that long for the sink at each flush tick, buffer the scalar rows
        as columns; 0 (live): never wait, log each row at once.
    write_footer : bool or None
        Write the RRD footer when a part is closed (None: only with ``flush_timeout_s`` > 0);
        without it each part is finished when closed (:func:`finish_part`).
    """

    FINISH_TIMEOUT_S = 3.0      # compacting a closed live part (inside the node's 5 s close)
    FLUSH_TICK_S = 2.0          # batching tick, wall clock and log time
    OFFLINE_FLUSH_S = 60.0      # a replay's flush in log time (each costs ~2 ms; 1 min of
                                # log time is well under a MiB)

    def __init__(self, rr, path, blueprint, application_id: str = 'gear_modal_ros',
                 connect_url: str | None = None, rotate_s: float = 3600.0,
                 flush_timeout_s: float = 0.0, write_footer: bool | None = None):
        self.rr = rr
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.blueprint = blueprint
        self.application_id = application_id
        self.connect_url = connect_url
        self.recording_id = str(uuid.uuid4())
        self.rotate_s = float(rotate_s)
        # > 0 (replay): wait for the sink, so a fast producer cannot queue data without bound;
        # 0 (live node): never block the monitoring thread on the viewer log
        self.flush_timeout_s = float(flush_timeout_s)
        self.write_footer = (self.flush_timeout_s > 0 if write_footer is None
                             else bool(write_footer))
        self.paths: list[Path] = []
        self.closed = False
        self.finish_error = ''                  # why the last part has no footer ('' if it has)
        self._finishing: list[threading.Thread] = []     # earlier parts being finished
        self.static: dict[str, list] = {}       # entity -> archetypes, re-logged in each part
        self.t0_ns: int | None = None           # first log time: origin of the run time
        self._part_start_ns = None
        self._rates = LogTimeRate()
        # a replay's scalar series buffered as columns: entity -> ([t_ns], [values]); one
        # send_columns per entity and flush instead of a log call per row (~0.1 ms each)
        self._cols: dict[str, tuple[list, list]] = {}
        self._open_part()

    def _open_part(self):
        rr = self.rr
        i = len(self.paths)
        path = self.path if i == 0 else self.path.with_name(f'{self.path.stem}.{i}.rrd')
        cfg = rr.ChunkBatcherConfig(flush_tick=self.FLUSH_TICK_S, flush_num_bytes=8 << 20,
                                    flush_num_rows=1 << 20)
        self.rec = rr.RecordingStream(self.application_id, recording_id=self.recording_id,
                                      batcher_config=cfg)
        sinks = [rr.FileSink(str(path), write_footer=self.write_footer)]
        if self.connect_url:                 # tee: the file keeps everything the viewer sees
            sinks.append(rr.GrpcSink(self.connect_url))
        self.rec.set_sinks(*sinks, default_blueprint=self.blueprint())
        self.paths.append(path)
        for entity, archetypes in self.static.items():
            self.rec.log(entity, *archetypes, static=True)

    def log_static(self, entity: str, *archetypes) -> None:
        """Log static content and keep it for the next parts.

        Parameters
        ----------
        entity : str
            The entity path.
        *archetypes
            Its archetypes (they replace what the entity had).
        """
        self.static[entity] = list(archetypes)
        self.rec.log(entity, *archetypes, static=True)

    def time(self, t_ns: int) -> None:
        """Log time ``t_ns`` for the next log calls (a new part, a flush when due).

        Parameters
        ----------
        t_ns : int
            Log time [ns].
        """
        self.advance(t_ns)
        self.rec.set_time('time', timestamp=np.datetime64(int(t_ns), 'ns'))

    def scalars(self, entity: str, t_ns: int, values) -> None:
        """A row of the scalar series ``entity`` at ``t_ns``: logged at once live (a viewer
        sees the last rows before a dropout), sent with the next flush in a replay.

        Parameters
        ----------
        entity : str
            The series' entity path.
        t_ns : int
            Log time [ns].
        values : array_like
            The row (flattened).
        """
        if self.flush_timeout_s <= 0:
            self.time(t_ns)
            self.rec.log(entity, self.rr.Scalars(np.asarray(values, float).ravel()))
            return
        self.advance(t_ns)
        ts, rows = self._cols.setdefault(entity, ([], []))
        ts.append(int(t_ns))
        rows.append(np.asarray(values, float).ravel())

    def _send_columns(self):
        """The buffered scalar rows to the recording: one ``send_columns`` per entity."""
        rr, cols, self._cols = self.rr, self._cols, {}
        for entity, (ts, rows) in cols.items():
            lengths = [len(r) for r in rows]
            self.rec.send_columns(
                entity, indexes=[rr.TimeColumn('time', timestamp=np.array(ts, 'datetime64[ns]'))],
                columns=rr.Scalars.columns(scalars=np.concatenate(rows)).partition(lengths))

    def advance(self, t_ns: int) -> None:
        """Log time has reached ``t_ns``: a new part every ``rotate_s``, a flush when due.

        Parameters
        ----------
        t_ns : int
            Log time [ns].

        Raises
        ------
        RuntimeError
            A replay's flush did not finish within ``flush_timeout_s`` (it is not waited for
            again).
        """
        if self.t0_ns is None:
            self.t0_ns = t_ns
        if self._part_start_ns is None:
            self._part_start_ns = t_ns
        elif self.rotate_s > 0 and (t_ns - self._part_start_ns) * 1e-9 >= self.rotate_s:
            self._rotate()
            self._part_start_ns = t_ns
        if self._rates.due('flush', t_ns, self.OFFLINE_FLUSH_S if self.flush_timeout_s > 0
                           else self.FLUSH_TICK_S):
            self._flush()

    def _close_part(self):
        """The buffered rows to the open part, then flush and close it."""
        self._send_columns()
        self.rec.flush()
        self.rec.disconnect()

    def _rotate(self):
        """Close the open part (finished on a thread of its own) and open the next."""
        self._close_part()                     # the rows before the new part's start
        if not self.write_footer:          # off the monitoring thread: it may take a while
            th = threading.Thread(target=finish_part, args=(self.paths[-1], 60.0),
                                  name='gear_modal_rrd_finish', daemon=True)
            th.start()
            self._finishing = [t for t in self._finishing if t.is_alive()] + [th]
        self._open_part()

    def _flush(self):
        """Also flush by log time: a fast replay would otherwise queue ~1 tick of data per
        wall-clock tick (tens of MiB); blocking gives the producer back-pressure."""
        try:
            self._send_columns()
            self.rec.flush(timeout_sec=self.flush_timeout_s)
        except Exception as exc:  # noqa: BLE001 - full or stalled storage
            if self.flush_timeout_s > 0:
                self.flush_timeout_s = 0.0          # never wait again
                raise RuntimeError(f'Rerun log stalled ({exc}); no longer waiting for '
                                   'it') from None

    def close(self) -> None:
        """Flush and close the recording (blocks until the file sink has it); without footers
        finish the last part and wait, within ``FINISH_TIMEOUT_S``, for the earlier ones."""
        if not self.closed:
            self.closed = True
            self._close_part()
            if not self.write_footer:
                deadline = time.monotonic() + self.FINISH_TIMEOUT_S
                self.finish_error = finish_part(self.paths[-1], self.FINISH_TIMEOUT_S)
                for th in self._finishing:          # earlier parts: finished meanwhile
                    th.join(max(deadline - time.monotonic(), 0.0))
