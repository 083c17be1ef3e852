"""A writer thread with a bounded queue, so storage never blocks monitoring.

Writes to a bag or a recording are handed to :class:`SinkThread` as callables. The caller never
waits: a full queue drops the write (counted), a write that fails is reported, a write that
hangs (a full or stalled disk) makes the sink *stuck* after ``stuck_after_s``, from then on it
drops everything and says so. :meth:`SinkThread.close` finishes within its timeout whatever the
disk does and says whether it could.
"""
from __future__ import annotations

import queue
import threading
import time
from typing import Callable

__all__ = ['SinkThread']

_CLOSE = object()


class SinkThread:
    """One storage sink (a bag, a recording) written by its own thread.

    Parameters
    ----------
    name : str
        What the sink is, for messages (``MCAP bag``, ``Rerun recording``).
    max_queue : int
        Writes waiting at most; beyond, new writes are dropped and counted.
    stuck_after_s : float
        A single write running longer than this marks the sink stuck [s].
    block : bool
        A full queue makes :meth:`submit` wait (a replay, which must record everything)
        instead of dropping (a live node, which must never wait); a stuck sink drops either way.
    """

    def __init__(self, name: str, max_queue: int = 20000, stuck_after_s: float = 3.0,
                 block: bool = False):
        self.name = name
        self.block = block
        self._lock = threading.Lock()
        self._finished = False
        self.stuck_after_s = float(stuck_after_s)
        self._q: queue.Queue = queue.Queue(maxsize=max_queue)
        self.dropped = 0
        self.errors: list[str] = []
        self.stuck = False
        self._busy_since: float | None = None
        self.cpu_s = 0.0                 # CPU time of this thread's writes [s]
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f'sink {name}', daemon=True)
        self._thread.start()

    def submit(self, fn: Callable[[], object]) -> bool:
        """Queue a write; False (and counted) if the sink is stuck, closed or its queue full."""
        if self.stuck or self._done.is_set():
            self._drop()
            return False
        while True:
            try:
                self._q.put(fn, timeout=0.2) if self.block else self._q.put_nowait(fn)
                return True
            except queue.Full:
                if not self.block or self.check_stuck():
                    self._drop()
                    return False

    def _drop(self):
        with self._lock:
            self.dropped += 1

    def check_stuck(self) -> bool:
        """Mark the sink stuck if a write has run longer than ``stuck_after_s``."""
        busy = self._busy_since
        if not self.stuck and busy is not None and time.monotonic() - busy > self.stuck_after_s:
            self.stuck = True
            self.errors.append(f'{self.name}: a write has not returned for '
                               f'{time.monotonic() - busy:.1f} s (storage full or stalled); '
                               'logging to it stopped, monitoring goes on')
        return self.stuck

    @property
    def failed(self) -> bool:
        """Stuck, or a write raised."""
        return self.stuck or bool(self.errors)

    def check(self) -> str | None:
        """The sink's problem, if any (stuck, failed writes, dropped writes), else None."""
        self.check_stuck()
        if self.errors:
            return self.errors[-1] + (f' ({self.dropped} writes dropped)' if self.dropped
                                      else '')
        if self.dropped:
            return f'{self.name}: {self.dropped} writes dropped (queue full)'
        return None

    def begin_close(self, finish: Callable[[], object] | None):
        """Queue ``finish`` (close the file) after the writes already queued, then the end."""
        self._finished = False

        def last():
            if finish is not None:
                finish()
            self._finished = True
        last.finish = True                      # run even when stuck: the disk may be back
        for item in (last, _CLOSE):
            while not self._done.is_set():
                try:
                    self._q.put(item, timeout=0.2)
                    break
                except queue.Full:
                    if self.check_stuck():
                        break

    def join(self, timeout_s: float) -> bool:
        """Wait at most ``timeout_s`` for the sink to finish.

        Returns
        -------
        bool
            True if ``finish`` ran without error; False if the sink is stuck, failed to finish,
            or did not finish in time (its thread is a daemon: it never keeps the process up).
        """
        self._thread.join(timeout=max(timeout_s, 0.0))
        if self._thread.is_alive():
            if not self.stuck:
                self.stuck = True
                self.errors.append(f'{self.name}: not finished within {timeout_s:.1f} s '
                                   '(storage stuck)')
            return False
        return self._finished

    def _run(self):
        while True:
            fn = self._q.get()
            if fn is _CLOSE:
                break
            if self.stuck and not getattr(fn, 'finish', False):
                self._drop()
                continue
            self._busy_since = time.monotonic()
            cpu0 = time.thread_time()
            try:
                fn()
            except Exception as exc:  # noqa: BLE001 - report it, the monitor goes on
                msg = f'{self.name}: {type(exc).__name__}: {exc}'
                if not self.errors or self.errors[-1] != msg:
                    self.errors.append(msg)
            finally:
                self._busy_since = None
                self.cpu_s += time.thread_time() - cpu0
        self._done.set()
