"""Lifecycle transitions on a thread of their own, behind a guarded ``change_state`` service.

rclpy 7.1 (the Jazzy wheels) has two problems with ``~/change_state``:

- its callback (``LifecycleNodeMixin.__on_change_state``) triggers a transition given by id
  without checking that it is valid in the current state: activate on an active node raises
  ``RCLError`` in the executor and ends the node (ros2/rclpy#1209, fixed upstream in #1319);
- it runs the transition in the executor: a configure that builds a zone map for seconds holds
  every other request back, and a service keeps only its last 10 requests (the services' QoS):
  of 20 concurrent requests 9 were never answered.

:class:`TransitionRunner` replaces that callback. A request is checked against the transitions
the state machine offers now and refused (``success = false``, said in the log) if it names
none of them or while another transition runs; else the transition runs on its own thread and
the answer goes out when it is done, while the executor goes on answering everything else.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Callable

from lifecycle_msgs.msg import Transition
from rclpy.lifecycle import TransitionCallbackReturn

__all__ = ['TransitionRunner', 'TRIGGERS']

#: the transitions a client may ask for, by id -> the LifecycleNode method that runs it
TRIGGERS = {Transition.TRANSITION_CONFIGURE: 'trigger_configure',
            Transition.TRANSITION_CLEANUP: 'trigger_cleanup',
            Transition.TRANSITION_ACTIVATE: 'trigger_activate',
            Transition.TRANSITION_DEACTIVATE: 'trigger_deactivate',
            Transition.TRANSITION_UNCONFIGURED_SHUTDOWN: 'trigger_shutdown',
            Transition.TRANSITION_INACTIVE_SHUTDOWN: 'trigger_shutdown',
            Transition.TRANSITION_ACTIVE_SHUTDOWN: 'trigger_shutdown'}


@dataclass
class _Job:
    """Transitions run in a row, and the answer of the request that asked for them."""

    ids: list[int]
    response: object = None          # ChangeState.Response, or None (the node's own)
    header: object = None            # the request's header, once the executor hands it over
    done: bool = False
    results: list[bool] = field(default_factory=list)


class TransitionRunner:
    """Runs a lifecycle node's transitions one at a time on a thread, answering when done.

    Parameters
    ----------
    node : rclpy.lifecycle.LifecycleNode
        Its ``change_state`` service is taken over (callback and answer).
    log : callable
        ``log(text)`` for refused requests and failed transitions.
    """

    def __init__(self, node, log: Callable[[str], None]):
        self.node, self.log = node, log
        self._lock = threading.Lock()            # the running job and its answer
        self._send_lock = threading.Lock()       # one answer at a time on the service
        self._job: _Job | None = None
        self._thread: threading.Thread | None = None
        svc = node._service_change_state
        self._send_now = svc.send_response
        svc.callback = self._on_request
        svc.send_response = self._send           # answers of running transitions wait

    @property
    def busy(self) -> bool:
        """A transition is running."""
        t = self._thread
        return t is not None and t.is_alive()

    def start(self, ids: list[int], response=None,
              done: Callable[[list[bool]], None] | None = None) -> bool:
        """Run the transitions ``ids`` in a row (stopping at the first that fails) on a new
        thread; False if one is running already. ``done(results)`` is called at the end."""
        with self._lock:
            if self.busy:
                return False
            self._job = _Job(list(ids), response)
            self._thread = threading.Thread(target=self._run, args=(self._job, done),
                                            name='gear_modal_transition', daemon=True)
            self._thread.start()
        return True

    def wait(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for a running transition; True if none runs."""
        t = self._thread
        if t is not None:
            t.join(max(timeout_s, 0.0))
        return not self.busy

    # ---- the service (executor thread)
    def _on_request(self, request, response):
        tid, why = self._resolve(request.transition)
        if why is None and not self.start([tid], response):
            why = 'another transition is running'
        if why is not None:
            self.log(f'change_state refused: {why}')
            response.success = False
        return response

    def _resolve(self, transition) -> tuple[int | None, str | None]:
        """(transition id, None) if it may run now, else (None, why not)."""
        available = {tid: label for tid, label, *_ in
                     self.node._state_machine.available_transitions if tid in TRIGGERS}
        state = self.node._state_machine.current_state[1]
        if transition.label:
            ids = [tid for tid, label in available.items() if label == transition.label]
            if ids:
                return ids[0], None
            asked = f'{transition.label!r}'
        elif transition.id in available:
            return transition.id, None
        else:
            asked = f'id {transition.id}'
        offered = ', '.join(f'{label} ({tid})' for tid, label in available.items()) or 'none'
        return None, f'transition {asked} is not available in state {state} (available: ' \
                     f'{offered})'

    def _send(self, response, header):
        """The executor's answer: held back while its transition runs."""
        with self._lock:
            job = self._job
            if job is not None and job.response is response and not job.done:
                job.header = header
                return
        self._answer(response, header)

    def _answer(self, response, header):
        with self._send_lock:
            try:
                self._send_now(response, header)
            except Exception:  # noqa: BLE001 - shutting down: nobody to answer
                pass

    # ---- the transition thread
    def _run(self, job: _Job, done):
        for tid in job.ids:
            ok = self._transition(tid)
            job.results.append(ok)
            if not ok:
                break
        with self._lock:
            job.done = True
            header = job.header
            if job.response is not None:
                job.response.success = all(job.results)
        if header is not None:
            self._answer(job.response, header)
        if done is not None:
            done(job.results)

    def _transition(self, tid: int) -> bool:
        try:
            ret = getattr(self.node, TRIGGERS[tid])()
        except Exception as exc:  # noqa: BLE001 - a transition never ends the node
            self.log(f'transition {tid} failed: {type(exc).__name__}: {exc}')
            return False
        return ret == TransitionCallbackReturn.SUCCESS
