"""The trustworthy-OK acceptance run: a live node over DDS fed a speed ramp through two zones
while ``/clock`` loops back three times (``ros2 bag play --loop --clock``), while lifecycle
requests (by id and by label, valid and not, 20 at once) and parameter sets arrive in every
state. Every zone entry after each loop is published, every request is answered, the node
never exits, /diagnostics never has a gap over two periods."""
import threading
import time

import pytest

from live_node import LiveNode

ZONES = ('w3 + 2 Omega = w5', '3 x mesh = 399 Hz')   # 584.2-586.3 and 818.2-851.6 rad/s
PASSES = 4                          # the first pass and three loops
RAMP_S, LO, HI = 10.0, 540.0, 880.0  # each pass: Omega LO -> HI in RAMP_S of sim time
PERIOD_S = 0.5                      # diagnostics_period_s of live_node.params
SIM_T0 = 1000                       # sim time at the start of every pass [s]


class SimClock:
    """/clock at 100 Hz: SIM_T0 + the wall time since the pass started; set back by loop()."""

    def __init__(self, node):
        from rosgraph_msgs.msg import Clock
        self.Clock, self.pub = Clock, node.create_publisher(Clock, '/clock', 10)
        self.t_wall0, self._stop = time.monotonic(), threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def sim_s(self) -> float:
        return SIM_T0 + time.monotonic() - self.t_wall0

    def loop(self):
        self.t_wall0 = time.monotonic()

    def _run(self):
        from builtin_interfaces.msg import Time
        while not self._stop.is_set():
            ns = int(self.sim_s() * 1e9)
            self.pub.publish(self.Clock(clock=Time(sec=ns // 10**9, nanosec=ns % 10**9)))
            time.sleep(0.01)

    def stop(self):
        self._stop.set()
        self.thread.join(5.0)


def _burst(live, n=20):
    """20 change_state requests at once: by id and by label, none valid while active (an
    active node can only be deactivated or shut down), and get_state; their futures."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState
    kinds = [(Transition.TRANSITION_ACTIVATE, ''), (Transition.TRANSITION_CONFIGURE, ''),
             (Transition.TRANSITION_CLEANUP, ''), (0, 'activate'), (0, 'configure'),
             (99, ''), (0, 'no_such_transition')]
    futs = []
    for i, cli in enumerate(live.change_clients[:n - 2]):
        tid, label = kinds[i % len(kinds)]
        futs.append(cli.call_async(ChangeState.Request(
            transition=Transition(id=tid, label=label))))
    futs += [c.call_async(GetState.Request()) for c in live.state_clients]
    return futs


def _change(live, label):
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    return live.change_clients[0].call_async(ChangeState.Request(
        transition=Transition(label=label)))


def _answered(futs, timeout_s=30.0):
    t0 = time.monotonic()
    while not all(f.done() for f in futs) and time.monotonic() - t0 < timeout_s:
        time.sleep(0.02)
    return [f.result() if f.done() else None for f in futs]


def _entries(live, t0, t1):
    """The zones entered (by cause) on /diagnostics between driver times t0 and t1."""
    got = set()
    for t, msg in list(live.stamped):
        if not t0 <= t <= t1:
            continue
        for st in msg.status:
            kv = {k.key: k.value for k in st.values}
            if kv.get('event') == 'entered':
                got |= {z for z in ZONES if kv.get('event_zone', '').startswith(z)}
    return got


def _clients(live):
    from lifecycle_msgs.srv import ChangeState, GetState
    live.change_clients = [live.node.create_client(ChangeState, '/gear_modal_monitor/'
                                                   'change_state') for _ in range(18)]
    live.state_clients = [live.node.create_client(GetState, '/gear_modal_monitor/get_state')
                          for _ in range(2)]
    for c in live.change_clients + live.state_clients:
        assert c.wait_for_service(timeout_sec=60)
    time.sleep(1.0)     # rmw_fastrtps drops an answer to a client its service has not matched


@pytest.mark.slow
def test_clock_loops_lifecycle_and_parameters_never_cost_a_zone_entry(tmp_path):
    live = LiveNode(tmp_path, tmp_path / 'out', 61, wait_for_input=False, extra={
        'use_sim_time': True, 'zone_max_rad_s': 900.0, 'monitored_max_rad_s': 900.0})
    clock = SimClock(live.node)
    try:
        t0 = time.monotonic()
        while live.pub.get_subscription_count() == 0:
            assert live.proc.poll() is None and time.monotonic() - t0 < 180
            time.sleep(0.1)
        _clients(live)
        answers, windows, asked = [], [], []      # asked: what each answer answers
        for k in range(PASSES):
            if k:
                clock.loop()                              # /clock jumps back ~RAMP_S + 1 s
            if k == 2:                                    # inactive for a while, and back
                asked += ['deactivate', 'set while inactive', 'activate']
                answers += _answered([_change(live, 'deactivate')])
                answers += live.set_params(horizon_s=4.0)  # set while inactive
                time.sleep(1.5)
                answers += _answered([_change(live, 'activate')])
            w0 = time.monotonic()
            futs = []
            while (t := time.monotonic() - w0) < RAMP_S + 1.0:
                live.pub.publish(live.Float64(data=LO + (HI - LO) * min(t / RAMP_S, 1.0)))
                if not futs and t > 2.0:
                    futs = _burst(live)
                    answers += live.set_params(horizon_s=5.0 + k)   # set while active
                    asked.append(f'pass {k}: set while active')
                time.sleep(0.02)
            windows.append((w0, time.monotonic()))
            answers += _answered(futs)
            asked += [f'pass {k}: burst request {i}' for i in range(len(futs))]
            assert live.proc.poll() is None, f'the node exited in pass {k}'
        time.sleep(1.0)
        for k, (a, b) in enumerate(windows):
            assert _entries(live, a, b + 1.0) == set(ZONES), f'pass {k}: {_entries(live, a, b)}'
        missing = [asked[i] for i, a in enumerate(answers) if a is None]
        assert not missing, f'{len(missing)} not answered: {missing}'
        times = [t for t, _ in live.stamped if windows[0][0] <= t <= windows[-1][1]]
        gaps = [b - a for a, b in zip(times, times[1:])]
        assert max(gaps) <= 2 * PERIOD_S, f'/diagnostics gap {max(gaps):.2f} s'
        _, values = live.status(': speed input')
        assert int(values['time_reversals']) == PASSES - 1, values
    finally:
        clock.stop()
        live.close()
    assert live.proc.returncode == 0, open(live.log.name).read()[-3000:]
