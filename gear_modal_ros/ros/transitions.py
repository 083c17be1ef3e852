"""The lifecycle services of a node, with transitions run one at a time on a thread of their own.

rclpy 7.1 (the Jazzy wheels) serves ``~/change_state`` badly:

- its callback (``LifecycleNodeMixin.__on_change_state``) triggers a transition given by id
  without checking that it is valid in the current state: activate on an active node raises
  ``RCLError`` in the executor and ends the node (ros2/rclpy#1209, fixed upstream in #1319);
- it runs the transition in the executor: a configure that builds a zone map for seconds holds
  every other request back;
- rcl creates the lifecycle services with the default service QoS, which keeps the last 10
  requests: of 20 concurrent requests 9 were never answered (and 3 of 14 still with the
  executor free: a burst outruns any executor).

:class:`LifecycleServices` serves the five lifecycle services and ``~/transition_event`` in
their place (the node is made with ``enable_communication_interface=False``), with a request
queue of :data:`REQUEST_DEPTH`. A ``change_state`` request is checked against the transitions
the state machine offers now and refused (``success = false``, said in the log) if it names
none of them or while another transition runs; else the transition runs on its own thread
and its answer goes out when it is done, while the executor goes on answering the rest.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Callable

from lifecycle_msgs.msg import State, Transition, TransitionDescription, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.qos import QoSProfile, ReliabilityPolicy

__all__ = ['LifecycleServices', 'PUBLIC_TRANSITIONS', 'REQUEST_DEPTH']

#: the transitions a client may ask for (the others are the state machine's own)
PUBLIC_TRANSITIONS = frozenset({
    Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_CLEANUP,
    Transition.TRANSITION_ACTIVATE, Transition.TRANSITION_DEACTIVATE,
    Transition.TRANSITION_UNCONFIGURED_SHUTDOWN, Transition.TRANSITION_INACTIVE_SHUTDOWN,
    Transition.TRANSITION_ACTIVE_SHUTDOWN})
#: requests each lifecycle service keeps until the executor takes them (rcl's: 10)
REQUEST_DEPTH = 1000
_SERVICE_QOS = QoSProfile(depth=REQUEST_DEPTH, reliability=ReliabilityPolicy.RELIABLE)


@dataclass
class _Job:
    """Transitions run in a row, and the answer of the request that asked for them."""

    ids: list[int]
    response: object = None          # ChangeState.Response, or None (the node's own)
    header: object = None            # the request's header, once the executor hands it over
    done: bool = False
    results: list[bool] = field(default_factory=list)


def _description(t: tuple) -> TransitionDescription:
    """A state machine's (id, label, start id, start label, goal id, goal label) as a msg."""
    tid, label, sid, slabel, gid, glabel = t
    return TransitionDescription(transition=Transition(id=tid, label=label),
                                 start_state=State(id=sid, label=slabel),
                                 goal_state=State(id=gid, label=glabel))


class LifecycleServices:
    """The lifecycle services of ``node``; its transitions one at a time on a thread.

    Parameters
    ----------
    node : rclpy.lifecycle.LifecycleNode
        Made with ``enable_communication_interface=False``.
    log : callable
        ``log(text)`` for refused requests and failed transitions.
    stopping : threading.Event, optional
        Set when the process stops: a transition that fails then says nothing (the node may
        be destroyed under it).
    """

    def __init__(self, node, log: Callable[[str], None],
                 stopping: threading.Event | None = None):
        self.node, self._log = node, log
        self._stopping = stopping or threading.Event()
        self._sm = node._state_machine
        self._lock = threading.Lock()            # the running job and its answer
        self._send_lock = threading.Lock()       # one answer at a time on the service
        self._job: _Job | None = None
        self._thread: threading.Thread | None = None
        self._events = node.create_publisher(TransitionEvent, '~/transition_event',
                                             QoSProfile(depth=10))
        svc = node.create_service(ChangeState, '~/change_state', self._on_change_state,
                                  qos_profile=_SERVICE_QOS)
        self._send_now = svc.send_response
        svc.send_response = self._send           # answers of running transitions wait
        for srv_type, name, cb in (
                (GetState, '~/get_state', self._on_get_state),
                (GetAvailableStates, '~/get_available_states', self._on_available_states),
                (GetAvailableTransitions, '~/get_available_transitions',
                 self._on_available_transitions),
                (GetAvailableTransitions, '~/get_transition_graph', self._on_graph)):
            node.create_service(srv_type, name, cb, qos_profile=_SERVICE_QOS)

    def log(self, text: str):
        if not self._stopping.is_set():
            self._log(text)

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

    # ---- the services (executor thread)
    def _on_change_state(self, request, response):
        tid, why = self._resolve(request.transition)
        if why is None and not self.start([tid], response):
            why = 'another transition is running'
        if why is not None:
            self.log(f'change_state refused: {why}')
            response.success = False
        return response

    def _resolve(self, transition) -> tuple[int | None, str | None]:
        """(transition id, None) if it may run now, else (None, why not). A label names the
        transition when given (as rclpy does), else the id."""
        available = {tid: label for tid, label, *_ in self._sm.available_transitions
                     if tid in PUBLIC_TRANSITIONS}
        if transition.label:
            ids = [tid for tid, label in available.items() if label == transition.label]
            if ids:
                return ids[0], None
            asked = repr(transition.label[:40])
        elif transition.id in available:
            return transition.id, None
        else:
            asked = f'id {transition.id}'
        offered = ', '.join(f'{label} ({tid})' for tid, label in available.items()) or 'none'
        return None, (f'transition {asked} is not available in state '
                      f'{self._sm.current_state[1]} (available: {offered})')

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

    def _on_get_state(self, request, response):
        response.current_state.id, response.current_state.label = self._sm.current_state
        return response

    def _on_available_states(self, request, response):
        response.available_states = [State(id=i, label=lab)
                                     for i, lab in self._sm.available_states]
        return response

    def _on_available_transitions(self, request, response):
        response.available_transitions = [_description(t)
                                          for t in self._sm.available_transitions]
        return response

    def _on_graph(self, request, response):
        response.available_transitions = [_description(t) for t in self._sm.transition_graph]
        return response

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
        """rclpy's ``__change_state``: to the transition state, its callback, to the goal
        (through errorprocessing on ERROR); a failure never ends the node."""
        try:
            first = LifecycleState(label=self._sm.current_state[1],
                                   state_id=self._sm.current_state[0])
            self._trigger(tid)
            ret = self._callback(first)
            self._trigger(ret.to_label())
            if ret == TransitionCallbackReturn.ERROR:
                self._trigger(self._callback(first).to_label())
        except Exception as exc:  # noqa: BLE001 - say it, refuse the transition
            self.log(f'transition {tid} failed: {type(exc).__name__}: {exc}')
            return False
        return ret == TransitionCallbackReturn.SUCCESS

    def _callback(self, previous: LifecycleState) -> TransitionCallbackReturn:
        cb = self.node._callbacks.get(self._sm.current_state[0])
        if cb is None:
            return TransitionCallbackReturn.SUCCESS
        try:
            return cb(previous)
        except Exception as exc:  # noqa: BLE001 - as rclpy: an exception is ERROR
            self.log(f'{self._sm.current_state[1]}: {type(exc).__name__}: {exc}')
            return TransitionCallbackReturn.ERROR

    def _trigger(self, which: int | str):
        """Take the transition (by id or label) and publish its ``~/transition_event``."""
        desc = next(t for t in self._sm.available_transitions
                    if (t[0] if isinstance(which, int) else t[1]) == which)
        self._sm.trigger_transition_by_id(desc[0], False)
        event = _description(desc)
        self._events.publish(TransitionEvent(
            timestamp=self.node.get_clock().now().nanoseconds, transition=event.transition,
            start_state=event.start_state, goal_state=event.goal_state))
