"""The live node in the field: lifecycle requests of every kind and at once, /diagnostics in every
state, parameters set while not active, namespaces and parameter files, bad command lines, stops
at any moment, a clock that goes back. Real nodes over DDS (loopback), no mocks."""
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import yaml

from conftest import CONFIG, ROOT
from live_node import LiveNode, params
from rosbag_check import level_of, mcap_summary

STALE = 3


# ---- helpers
def _wait(fut, timeout_s=60.0):
    t0 = time.monotonic()
    while not fut.done() and time.monotonic() - t0 < timeout_s:
        time.sleep(0.02)
    return fut.result() if fut.done() else None


def _wait_all(futs, timeout_s):
    """The answers (None where there was none) after all came or ``timeout_s`` passed."""
    t0 = time.monotonic()
    while not all(f.done() for f in futs) and time.monotonic() - t0 < timeout_s:
        time.sleep(0.02)
    return [f.result() if f.done() else None for f in futs]


def _clients(live, srv_type, name, n):
    """``n`` clients of one service, matched (and given time to match both ways: rmw_fastrtps
    drops an answer to a client whose reader the service has not matched yet)."""
    clients = [live.node.create_client(srv_type, f'/gear_modal_monitor/{name}')
               for _ in range(n)]
    assert all(c.wait_for_service(timeout_sec=60) for c in clients)
    return clients


def _change(client, transition_id=0, label=''):
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    return client.call_async(ChangeState.Request(transition=Transition(id=transition_id,
                                                                       label=label)))


def _transition(live, transition_id, timeout_s=120.0):
    from lifecycle_msgs.srv import ChangeState
    cli = _clients(live, ChangeState, 'change_state', 1)[0]
    time.sleep(0.5)
    res = _wait(_change(cli, transition_id), timeout_s)
    assert res is not None, f'change_state {transition_id}: no answer'
    return res.success


def _state(live):
    from lifecycle_msgs.srv import GetState
    cli = _clients(live, GetState, 'get_state', 1)[0]
    time.sleep(0.3)
    for _ in range(3):                  # get_state is idempotent: asked again if lost
        res = _wait(cli.call_async(GetState.Request()), 10.0)
        if res is not None:
            return res.current_state.label
    raise AssertionError('get_state: no answer')


def _statuses(msg, suffix):
    return [s for s in msg.status if s.name.endswith(suffix)]


def _arrays_since(live, t0):
    return [(t, m) for t, m in list(live.stamped) if t >= t0]


def _send_for(live, value, seconds, dt=0.02):
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        live.pub.publish(live.Float64(data=value))
        time.sleep(dt)


def _mode3_level(live):
    s, _ = live.status('mode 3 (399 Hz)')
    return None if s is None else level_of(s)


def _finished_bags(out_dir):
    """Every bag under ``out_dir`` is a finished MCAP file; their number."""
    files = list(out_dir.glob('gear_modal_*/bag/*.mcap'))
    for f in files:
        mcap_summary(f)                                  # make_reader needs a finished file
    return len(files)


# ---- item 3: lifecycle
def test_lifecycle_requests_are_all_answered_and_none_kills_the_node(tmp_path):
    """20 requests at once while the node is unconfigured (a configure among them, then ids
    that are not valid then, rcl's internal ones, get_state): each answered, one configure
    runs, the rest refused. Then invalid requests on an active node: refused, node alive."""
    from lifecycle_msgs.msg import Transition as T
    from lifecycle_msgs.srv import ChangeState, GetState
    live = LiveNode(tmp_path, tmp_path / 'out', 41, extra={'autostart': False},
                    wait_for_input=False)
    try:
        changes = _clients(live, ChangeState, 'change_state', 14)
        gets = _clients(live, GetState, 'get_state', 6)
        time.sleep(2.0)
        kinds = ([T.TRANSITION_CONFIGURE] * 4 + [T.TRANSITION_ACTIVATE] * 4 + [99, 10, 11]
                 + [T.TRANSITION_DEACTIVATE] * 3)
        futs = [_change(c, k) for k, c in zip(kinds, changes)]
        futs += [c.call_async(GetState.Request()) for c in gets]
        answers = _wait_all(futs, 60.0)
        assert all(a is not None for a in answers), \
            f'{sum(a is None for a in answers)} of {len(futs)} requests never answered'
        ok = [a.success for a in answers[:14]]
        assert ok[:4].count(True) == 1 and not any(ok[4:]), ok
        assert {a.current_state.label for a in answers[14:]} <= {'unconfigured', 'configuring'}
        assert live.proc.poll() is None
        assert _state(live) == 'inactive'
        assert _transition(live, T.TRANSITION_ACTIVATE)
        # on an active node: activate by id twice, configure, a label not offered, the
        # shutdown of another state, all at once
        asks = [(T.TRANSITION_ACTIVATE, ''), (T.TRANSITION_ACTIVATE, ''),
                (T.TRANSITION_CONFIGURE, ''), (0, 'activate'),
                (T.TRANSITION_UNCONFIGURED_SHUTDOWN, '')]
        futs = [_change(c, tid, label) for c, (tid, label) in zip(changes, asks)]
        answers = _wait_all(futs, 30.0)
        assert all(a is not None and not a.success for a in answers), answers
        assert live.proc.poll() is None and _state(live) == 'active'
        assert _transition(live, T.TRANSITION_DEACTIVATE)
        res = _wait(_change(changes[5], 0, 'shutdown'), 60.0)     # by label, as ros2 lifecycle
        assert res is not None and res.success
        assert _state(live) == 'finalized'
        res = live.set_params(nf_warn=0.9)[0]             # could never take effect now
        assert not res.successful and 'finalized' in res.reason, res.reason
    finally:
        live.close()
    assert live.proc.returncode == 0, live.hung_stacks
    log = open(live.log.name).read()
    assert 'Traceback' not in log, log[-3000:]
    assert 'change_state refused: transition id 99 is not available' in log


def test_diagnostics_in_every_state(tmp_path):
    """/diagnostics at its period whatever the state: unconfigured, inactive and deactivated
    are STALE with the reason (overall and the modes too), active says so; the logging status
    is always there."""
    from lifecycle_msgs.msg import Transition as T
    period = 0.2
    live = LiveNode(tmp_path, tmp_path / 'out', 43, wait_for_input=False,
                    extra={'autostart': False, 'diagnostics_period_s': period})
    try:
        def window(seconds):
            t0 = time.monotonic()
            time.sleep(seconds)
            got = _arrays_since(live, t0)
            return [m for _, m in got], [t for t, _ in got]
        t0 = time.monotonic()
        while not live.stamped:                              # the process is up
            assert live.proc.poll() is None and time.monotonic() - t0 < 60
            time.sleep(0.05)
        unconf, t_unconf = window(1.5)
        assert _transition(live, T.TRANSITION_CONFIGURE)
        inactive, _ = window(1.0)
        assert _transition(live, T.TRANSITION_ACTIVATE)
        _send_for(live, 600.0, 2.0)
        active = [m for _, m in list(live.stamped)[-3:]]
        assert _transition(live, T.TRANSITION_DEACTIVATE)
        deact, t_deact = window(1.5)
    finally:
        live.close()
    for msgs, times, what in ((unconf, t_unconf, 'unconfigured'),
                              (deact, t_deact, 'inactive')):
        assert len(msgs) >= 0.5 * 1.5 / period, (what, len(msgs))      # 7 due, at the period
        assert np.diff(times).max() < 3 * period + 0.2, (what, np.diff(times).max())
        for m in msgs:
            state = _statuses(m, ': state')[0]
            assert level_of(state) == STALE and state.message.startswith(what), state.message
            overall = _statuses(m, ': overall')[0]
            assert level_of(overall) == STALE and 'not monitoring' in overall.message
    assert all(level_of(_statuses(m, ': state')[0]) == STALE and 'configured' in
               _statuses(m, ': state')[0].message for m in inactive[1:])
    for m in active:
        state = _statuses(m, ': state')[0]
        assert level_of(state) == 0 and state.message == 'active: monitoring /test/speed'
        logging = _statuses(m, ': logging')[0]
        assert level_of(logging) == 0 and logging.message.startswith('writing MCAP bag')
    # deactivated: the modes the node had published are STALE, nothing says OK but the logs
    for m in deact:
        modes = [s for s in m.status if ': mode ' in s.name]
        assert len(modes) == 3 and all(level_of(s) == STALE for s in modes)
        assert [s.name for s in m.status if level_of(s) == 0] == \
            ['gear_modal_monitor: logging']


def test_parameters_set_while_not_active_take_effect(tmp_path, monkeypatch):
    """nf_error (NF 0.98 at 585.3 rad/s, inside the mode-3 zone: WARN above nf_error, ERROR
    below) set during configure, after deactivate and while unconfigured: in effect once
    active. (The first configure compiles the kernels, with the zone map cached and an empty
    numba cache: 5 s and more, so a request has time to land meanwhile.)"""
    from lifecycle_msgs.msg import Transition as T
    from lifecycle_msgs.srv import ChangeState
    from gear_modal_ros.io.builds import build_monitor
    from gear_modal_ros.io.params import load_params_file
    inside = 585.3                     # rad/s: in the mode-3 zone 584.2-586.3 (n = 3)
    build_monitor(load_params_file(params(tmp_path)))             # the zone map, cached
    (tmp_path / 'numba').mkdir()
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path / 'numba'))
    live = LiveNode(tmp_path, tmp_path / 'out', 45, extra={'autostart': False},
                    wait_for_input=False)

    def level_when_active():
        assert _transition(live, T.TRANSITION_ACTIVATE)
        _send_for(live, inside, 3.0)
        level = _mode3_level(live)
        assert _transition(live, T.TRANSITION_DEACTIVATE)
        return level
    try:
        assert live.set_params(nf_error=0.99)[0].successful
        cli = _clients(live, ChangeState, 'change_state', 1)[0]
        time.sleep(0.5)
        t0 = time.monotonic()
        configure = _change(cli, T.TRANSITION_CONFIGURE)
        while _state(live) != 'configuring':
            assert time.monotonic() - t0 < 30
        assert live.set_params(nf_error=0.5)[0].successful           # during configure
        assert not configure.done(), 'configure was over before the parameter was set'
        assert _wait(configure, 300.0).success
        print(f'configure with a parameter set meanwhile: {time.monotonic() - t0:.1f} s')
        assert level_when_active() == 1                             # 0.98 > 0.5: WARN
        assert live.set_params(nf_error=0.99)[0].successful          # inactive
        assert level_when_active() == 2                             # 0.98 < 0.99: ERROR
        assert _transition(live, T.TRANSITION_CLEANUP)
        assert live.set_params(nf_error=0.5)[0].successful           # unconfigured
        assert _transition(live, T.TRANSITION_CONFIGURE)
        assert level_when_active() == 1
    finally:
        live.close()
    assert live.proc.returncode == 0, live.hung_stacks


# ---- item 4: namespaces and parameter files
class _Node:
    """The node run as ``python -m gear_modal_ros.ros.node <args>`` with a /diagnostics
    listener in this process."""

    def __init__(self, tmp_path, args, offset, env=None):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        self.env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                        ROS_DOMAIN_ID=str((os.getpid() + offset) % 90 + 5), **(env or {}))
        os.environ['ROS_DOMAIN_ID'] = self.env['ROS_DOMAIN_ID']
        self.log_path = tmp_path / f'node{offset}.log'
        self.log = open(self.log_path, 'w')
        self.proc = subprocess.Popen([sys.executable, '-m', 'gear_modal_ros.ros.node', *args],
                                     cwd=ROOT, env=self.env, stdout=self.log,
                                     stderr=subprocess.STDOUT)
        rclpy.init()
        self.rclpy, self.node = rclpy, rclpy.create_node('gm_field_driver')
        self.diags = []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diags.append,
                                      QoSProfile(depth=100,
                                                 reliability=ReliabilityPolicy.RELIABLE))

    def wait_for(self, pred, timeout_s=60.0):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s and self.proc.poll() is None:
            self.rclpy.spin_once(self.node, timeout_sec=0.1)
            if any(pred(m) for m in self.diags):
                return True
        return False

    def close(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            self.proc.wait(timeout=30)
        self.node.destroy_node()
        self.rclpy.try_shutdown()
        self.log.close()
        return self.log_path.read_text()


def _run(args, offset, timeout_s=30):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str((os.getpid() + offset) % 90 + 5))
    return subprocess.run([sys.executable, '-m', 'gear_modal_ros.ros.node', *args], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=timeout_s)


def _keyed(tmp_path, key, name='keyed.yaml'):
    """The test parameters (live_node.params) under another node key."""
    p = yaml.safe_load(params(tmp_path).read_text())
    path = tmp_path / name
    path.write_text(yaml.safe_dump({key: p['gear_modal_monitor']}))
    return path


def test_shipped_parameter_files_apply_in_any_namespace(tmp_path):
    """config/*monitor*.yaml apply to the node in a namespace (as the launch file's
    namespace:=t1 or -r __ns:=/t1 runs it) and still read for gear-modal replay."""
    from gear_modal_ros.io.params import load_params_file
    want = load_params_file(CONFIG / 'monitor.yaml').outputs.hardware_id
    # a real node in /t1 on config/monitor.yaml (small overrides: a quick zone map) gets the
    # file's hardware_id, not the default
    small = ['-p', 'harmonics:=3', '-p', 'zone_min_rad_s:=450.0', '-p', 'zone_max_rad_s:=700.0',
             '-p', 'monitored_min_rad_s:=450.0', '-p', 'monitored_max_rad_s:=700.0',
             '-p', f'output_dir:={tmp_path / "out"}', '-p', f'zone_cache_dir:={tmp_path / "c"}']
    node = _Node(tmp_path, ['--ros-args', '--params-file', str(CONFIG / 'monitor.yaml'),
                            '-r', '__ns:=/t1', *small], 49)
    try:
        got = node.wait_for(lambda m: any(s.name == 'gear_modal_monitor: overall'
                                          and s.hardware_id == want for s in m.status))
    finally:
        log = node.close()
    assert got, ({s.hardware_id for m in node.diags for s in m.status}, log[-2000:])
    assert node.proc.returncode == 0, log[-2000:]
    from gear_modal_ros.io.params import node_sections, section_applies
    files = sorted(CONFIG.glob('*monitor*.yaml'))
    assert len(files) >= 2
    for f in files:
        keys = [k for k, _ in node_sections(f)]
        for fqn in ('/gear_modal_monitor', '/t1/gear_modal_monitor', '/a/b/gear_modal_monitor'):
            assert any(section_applies(k, fqn) for k in keys), (f.name, keys, fqn)
        assert load_params_file(f).outputs.hardware_id == \
            load_params_file(f, namespace='/t1').outputs.hardware_id


def test_a_parameter_file_without_a_section_for_the_node_is_refused(tmp_path):
    """A file keyed by the bare node name given to the node in /t1 (or renamed) would leave
    it on defaults: one line naming the file and the node's full name, exit 2; keyed
    /**, /t1/gear_modal_monitor or /*/gear_modal_monitor it runs."""
    bare = _keyed(tmp_path, 'gear_modal_monitor')
    for i, extra in enumerate((['-r', '__ns:=/t1'], ['-r', '__node:=gm_other'])):
        r = _run(['--ros-args', '--params-file', str(bare), *extra], 51 + i)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2 and len(lines) == 1, r.stderr[-2000:]
        fqn = '/t1/gear_modal_monitor' if i == 0 else '/gm_other'
        assert str(bare) in lines[0] and f'no section applies to this node ({fqn})' in \
            lines[0], lines[0]
    for i, key in enumerate(('/**', '/t1/gear_modal_monitor', '/*/gear_modal_monitor')):
        f = _keyed(tmp_path, key, f'k{i}.yaml')
        node = _Node(tmp_path, ['--ros-args', '--params-file', str(f), '-r', '__ns:=/t1'],
                     53 + i)
        try:
            got = node.wait_for(lambda m: any(s.hardware_id == 'test-gearbox'
                                              for s in m.status))
        finally:
            log = node.close()
        assert got and node.proc.returncode == 0, (key, log[-2000:])


def test_bad_command_lines_are_one_line_errors(tmp_path):
    """Every bad --ros-args input: exit 2, one line on stderr naming it, no traceback."""
    good = params(tmp_path)
    (tmp_path / 'alias.yaml').write_text('a: &x\n  ros__parameters:\n    harmonics: 3\n'
                                         'gear_modal_monitor: *x\n')
    (tmp_path / 'broken.yaml').write_text('gear_modal_monitor:\n  ros__parameters:\n'
                                          '    harmonics: [3\n')
    (tmp_path / 'empty.yaml').write_text('')
    (tmp_path / 'flat.yaml').write_text('gear_modal_monitor:\n  ros__parameters: 5\n')
    (tmp_path / 'a_dir').mkdir()
    pf = ['--ros-args', '--params-file', str(good)]
    cases = [(['--ros-args', '--params-file', str(tmp_path / 'missing.yaml')], 'missing.yaml'),
             (['--ros-args', '--params-file', str(tmp_path / 'alias.yaml')], 'alias'),
             (['--ros-args', '--params-file', str(tmp_path / 'broken.yaml')], 'not valid YAML'),
             (['--ros-args', '--params-file', '/etc/passwd'], '/etc/passwd'),
             (['--ros-args', '--params-file', str(tmp_path / 'empty.yaml')], 'empty.yaml'),
             (['--ros-args', '--params-file', str(tmp_path / 'flat.yaml')], 'flat.yaml'),
             (['--ros-args', '--params-file', str(tmp_path / 'a_dir')], 'a_dir'),
             (['--ros-args', '--params-file'], '--params-file'),
             (pf + ['--log-level', 'loud'], '--log-level loud'),
             (pf + ['--log-level', 'rcl:=shouty'], '--log-level rcl:=shouty'),
             (pf + ['-p', 'harmonics'], '-p harmonics'),
             (pf + ['-r', 'nonsense'], '-r nonsense'),
             (pf + ['-r', '__ns:=t1'], '-r __ns:=t1'),
             (pf + ['--no-such-flag'], '--no-such-flag'),
             (pf + ['-e', 'relative/enclave'], 'Enclave name is not valid')]
    for i, (args, named) in enumerate(cases):
        r = _run(args, 57)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert r.returncode == 2, (args, r.returncode, r.stderr[-2000:])
        assert len(lines) == 1 and named in lines[0], (args, r.stderr[-2000:])
        assert lines[0].startswith('gear_modal_monitor: ') and 'root:x:' not in lines[0]
    assert not (tmp_path / 'out').exists()                       # nothing left behind


# ---- item 5: stops
def _sigterm_and_time(proc, sig=signal.SIGTERM):
    t0 = time.monotonic()
    proc.send_signal(sig)
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    return time.monotonic() - t0


def test_sigterm_during_start_up_ends_within_5_s(tmp_path):
    """The zone map is ready (cached), the compiled kernels are not (a first run: numba
    compiles for tens of seconds): SIGTERM meanwhile ends the node within 5 s, exit 0, no
    traceback, no unfinished bag."""
    from gear_modal_ros.io.builds import build_monitor
    from gear_modal_ros.io.params import load_params_file
    pfile = params(tmp_path)
    build_monitor(load_params_file(pfile))                        # the zone map, cached
    (tmp_path / 'numba').mkdir()
    node = _Node(tmp_path, ['--ros-args', '--params-file', str(pfile)], 59,
                 env={'NUMBA_CACHE_DIR': str(tmp_path / 'numba'), 'PYTHONUNBUFFERED': '1'})
    try:
        t0 = time.monotonic()
        while 'configuring: building the zone map' not in node.log_path.read_text():
            assert node.proc.poll() is None and time.monotonic() - t0 < 60
            time.sleep(0.05)
        time.sleep(1.0)              # the map is loaded, the compile runs (~2.5 s quiet)
        log = node.log_path.read_text()
        assert 'active: monitoring' not in log, 'the start-up was over already'
        t_exit = _sigterm_and_time(node.proc)
    finally:
        log = node.close()
    print(f'SIGTERM during start-up -> exit {t_exit:.2f} s (code {node.proc.returncode})')
    assert node.proc.returncode == 0 and 'Traceback' not in log, log[-3000:]
    assert t_exit < 5.0, t_exit
    _finished_bags(tmp_path / 'out')


def test_sigterm_of_an_active_node_and_during_rebuilds_ends_within_5_s(tmp_path):
    """Input at 1 kHz, and twice a rebuild started just before the signal (and once SIGINT):
    exit 0 within 5 s, no traceback, the bag finished, the log says where and nothing more.
    (rclpy's own handler shut the context down under the running executor: an RCLError
    traceback in 1 of 20 stops during a rebuild, exit 120 from a failed flush at finalization
    in 2 of 20, "publisher's context is invalid" at every stop.)"""
    times = []
    for i, (rebuild, delay_s, sig) in enumerate(((None, 0.0, signal.SIGTERM),
                                                 (0.7, 0.3, signal.SIGTERM),
                                                 (0.9, 1.5, signal.SIGINT))):
        out = tmp_path / f'out{i}'
        live = LiveNode(tmp_path, out, 61 + i, extra={
            'harmonics': 5, 'zone_cache_dir': str(tmp_path / f'cache{i}')})
        stop = threading.Event()

        def publish():
            k = 0
            while not stop.is_set():
                live.pub.publish(live.Float64(data=600.0 + 0.1 * (k % 50)))
                k += 1
                time.sleep(0.001)
        pub = threading.Thread(target=publish, daemon=True)
        pub.start()
        try:
            time.sleep(2.0)
            if rebuild is not None:
                assert live.set_params(zone_step_rad_s=rebuild)[0].successful
                t0 = time.monotonic()             # the worker took it: a build runs
                while 'in the background' not in open(live.log.name).read():
                    assert time.monotonic() - t0 < 30
                    time.sleep(0.05)
                time.sleep(delay_s)
            times.append(_sigterm_and_time(live.proc, sig))
        finally:
            stop.set()
            pub.join()
            live.stop_driver()
            live.log.close()
        log = open(live.log.name).read()
        assert live.proc.returncode == 0 and 'Traceback' not in log, log[-3000:]
        run = next(out.glob('gear_modal_*'))
        # the truth and nothing else: where the logs are, no errors of a torn-down context
        assert log.rstrip().splitlines()[-1] == f'gear_modal_monitor: logs finished in {run}'
        assert not [ln for ln in log.splitlines() if '[ERROR]' in ln or 'context is invalid'
                    in ln or 'Exception' in ln or 'Error' in ln], log[-3000:]
        assert _finished_bags(out) == 1
    print('SIGTERM/SIGINT -> exit: ' + ', '.join(f'{t:.2f} s' for t in times))
    assert max(times) < 5.0, times


def test_unwritable_output_dir_says_no_logs_were_written(tmp_path):
    live = LiveNode(tmp_path, '/proc/gear_modal_cannot_write_here', 65)
    try:
        live.send([600.0] * 20)
    finally:
        live.close()
    log = open(live.log.name).read()
    assert live.proc.returncode == 0, log[-2000:]
    assert 'logs finished' not in log, log[-2000:]
    last = [ln for ln in log.splitlines() if ln.startswith('gear_modal_monitor: ')]
    assert last and last[-1].startswith('gear_modal_monitor: no logs were written: logging '
                                        'disabled: cannot create /proc/'), last


# ---- item 1 (node side): a clock that goes back
def test_a_clock_going_back_reaches_the_session_as_a_tick(tmp_path):
    """use_sim_time with a /clock that jumps back (ros2 bag play --loop --clock): the node
    queues a tick dated before the last sample, so the session sees the reversal."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64
    from builtin_interfaces.msg import Time
    from gear_modal_ros.ros.node import GearModalMonitor
    p = yaml.safe_load(params(tmp_path).read_text())['gear_modal_monitor']['ros__parameters']
    p.update(output_dir=str(tmp_path / 'out'), autostart=False)
    ctx = rclpy.Context()
    os.environ['ROS_DOMAIN_ID'] = str((os.getpid() + 67) % 90 + 5)
    rclpy.init(context=ctx)
    node = GearModalMonitor(context=ctx, parameter_overrides=[
        Parameter('use_sim_time', value=True)] + [Parameter(k, value=v) for k, v in p.items()])
    driver = rclpy.create_node('gm_clock_driver', context=ctx)
    clock = driver.create_publisher(Clock, '/clock', 10)
    speed = driver.create_publisher(Float64, '/test/speed', 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(driver)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.05)
    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    ticks = []
    try:
        node.trigger_configure()
        node.trigger_activate()
        assert node.session is not None
        real_tick = node.session.tick
        node.session.tick = lambda t_ns: (ticks.append(t_ns), real_tick(t_ns))
        for k in range(100):                     # 2 s of samples at t = 100..102 s
            clock.publish(Clock(clock=Time(sec=100 + k // 50, nanosec=(k % 50) * 20_000_000)))
            speed.publish(Float64(data=600.0))
            time.sleep(0.02)
        last = node._last_sample_ns
        assert last is not None and last >= 100e9
        n0 = len(ticks)
        for k in range(40):                      # the bag starts again: t = 40 s
            clock.publish(Clock(clock=Time(sec=40, nanosec=k * 20_000_000)))
            time.sleep(0.02)
        back = [t for t in ticks[n0:] if t < last]
    finally:
        stop.set()
        spinner.join(timeout=5)
        node.close()
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        driver.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert back and min(back) < 41e9, (ticks[n0:], last)
