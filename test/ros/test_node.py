"""The live node over DDS (subprocess, loopback only), its MCAP and .rrd, and replay agreement."""
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from conftest import ROOT
from live_node import params
from rosbag_check import level_of, mcap_summary, rosbags_messages

ZONE = (584.0, 587.0)      # mode-3 combination zone at n = 3 (checked against the map below)


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    """Start the node, publish a ramp into the mode-3 zone, dwell, stop; collect diagnostics."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64
    tmp = tmp_path_factory.mktemp('live')
    pfile = params(tmp)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(os.getpid() % 90 + 5), PYTHONUNBUFFERED='1')
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    log = open(tmp / 'node.log', 'w')
    proc = subprocess.Popen([sys.executable, '-m', 'gear_modal_ros', 'monitor', '--params',
                             str(pfile)], cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node('gear_modal_test_driver')
    got = []
    node.create_subscription(DiagnosticArray, '/diagnostics',
                             lambda m: got.append((time.monotonic(), m)),
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    pub = node.create_publisher(Float64, '/test/speed', qos_profile_sensor_data)
    spin = threading.Thread(target=lambda: rclpy.spin(node), daemon=True)
    spin.start()
    try:
        # wait until the node listens (zone map built, subscription matched)
        t0 = time.monotonic()
        while pub.get_subscription_count() == 0:
            assert proc.poll() is None, (tmp / 'node.log').read_text()
            assert time.monotonic() - t0 < 120, 'node did not come up'
            time.sleep(0.1)
        time.sleep(0.5)
        sent = []
        rate, dt = 12.0, 0.02                          # rad/s^2, 50 Hz
        w, t_start = 480.0, time.monotonic()
        while True:                                    # ramp to the middle of the zone
            w = min(480.0 + rate * (time.monotonic() - t_start), 585.3)
            pub.publish(Float64(data=w))               # Omega = 95 * (w / 95)
            sent.append((time.monotonic(), w))
            if w >= 585.3:
                break
            time.sleep(dt)
        t_dwell = time.monotonic()
        while time.monotonic() - t_dwell < 3.0:        # dwell inside
            pub.publish(Float64(data=585.3))
            sent.append((time.monotonic(), 585.3))
            time.sleep(dt)
        t_stop = time.monotonic()
        time.sleep(3.0)                                # input stops: STALE after stale_s
        yield {'got': list(got), 'sent': sent, 't_stop': t_stop, 'proc': proc, 'tmp': tmp,
               'params': pfile}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
        log.close()


def mode3(msg):
    for s in msg.status:
        if s.name.startswith('gear_modal_monitor: mode 3 ('):
            return s, {kv.key: kv.value for kv in s.values}
    return None, None


def test_live_warning_sequence(live_run):
    seq = []
    for t, m in live_run['got']:
        s, kv = mode3(m)
        if s is not None:
            seq.append((t, level_of(s), kv))
    assert seq, 'no diagnostics received'
    # the zone of the running map
    kv_zone = [kv for _, _, kv in seq if kv['zone_kind'] == 'parametric'][0]
    lo, hi = float(kv_zone['zone_lo_rad_s']), float(kv_zone['zone_hi_rad_s'])
    assert ZONE[0] < lo < hi < ZONE[1]
    warn_before = [(t, float(kv['time_to_entry_s']), float(kv['omega_rad_s']))
                   for t, lv, kv in seq if lv == 1 and float(kv['omega_rad_s']) < lo
                   and kv['time_to_entry_s'] not in ('inf', '0')]
    assert warn_before, 'no predicted WARN before entry'
    assert warn_before[0][1] <= 5.0 + 0.5               # within the horizon
    tte = [x[1] for x in warn_before]
    assert tte[-1] < tte[0] and np.all(np.diff(tte) < 0.5)   # decreasing (to noise)
    inside = [(lv, kv) for t, lv, kv in seq if lo <= float(kv['omega_rad_s']) <= hi
              and t < live_run['t_stop']]
    assert inside and all(lv == 1 for lv, _ in inside)  # NF 0.86 > nf_error: WARN inside
    assert inside[-1][1]['zone_kind'] == 'parametric' and inside[-1][1]['time_to_entry_s'] == '0'
    after = [(t, lv) for t, lv, kv in seq if t > live_run['t_stop']]
    stale = [t for t, lv in after if lv == 3]
    assert stale and stale[0] - live_run['t_stop'] < 1.0 + 1.5
    # hardware id and an overall status
    s0 = live_run['got'][-1][1].status
    assert all(s.hardware_id == 'test-gearbox' for s in s0)
    assert any(s.name == 'gear_modal_monitor: overall' for s in s0)


def _run_dir(live_run):
    dirs = sorted((live_run['tmp'] / 'out').glob('gear_modal_*'))
    assert len(dirs) == 1
    return dirs[0]


@pytest.fixture(scope='module')
def finished(live_run):
    proc = live_run['proc']
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    return _run_dir(live_run)


def test_sigint_finishes_logs(live_run, finished):
    assert live_run['proc'].returncode == 0, (live_run['tmp'] / 'node.log').read_text()
    files = sorted((finished / 'bag').glob('*.mcap'))
    assert files and (finished / 'bag' / 'metadata.yaml').is_file()
    header, chans, counts, meta = mcap_summary(files[0])     # make_reader needs a finished file
    assert header.profile == 'ros2'
    expected = {'/test/speed': 'std_msgs/msg/Float64',
                '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
                '/gear_modal_monitor/resonance_warnings': 'diagnostic_msgs/msg/DiagnosticArray',
                '/gear_modal_monitor/basis_eigenvalues': 'std_msgs/msg/Float64MultiArray',
                '/gear_modal_monitor/normalization_factors': 'std_msgs/msg/Float64MultiArray',
                '/gear_modal_monitor/mesh_frequency': 'std_msgs/msg/Float64'}
    assert {t: s.name for t, (s, c) in chans.items()} == expected
    for t, (s, c) in chans.items():
        assert c.metadata['topic_type_hash'].startswith('RIHS01_') and 'offered_qos_profiles' in \
            c.metadata


def test_mcap_reads_back_with_rosbags(live_run, finished):
    msgs, types = rosbags_messages(finished / 'bag')
    info = yaml.safe_load((finished / 'bag' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    for tm in info['topics_with_message_count']:
        assert len(msgs[tm['topic_metadata']['name']]) == tm['message_count']
    # every speed sample the test published was received and logged with its value
    logged = np.array([m.data for _, m in msgs['/test/speed']])
    sent = np.array([w for _, w in live_run['sent']])
    assert len(logged) >= 0.98 * len(sent)
    assert np.isin(logged, sent).all()
    # the diagnostics the test received are in the bag, value for value
    bag_diag = {(m.header.stamp.sec, m.header.stamp.nanosec): m for _, m in msgs['/diagnostics']}
    n_match = 0
    for _, m in live_run['got']:
        b = bag_diag.get((m.header.stamp.sec, m.header.stamp.nanosec))
        assert b is not None
        assert [s.name for s in b.status] == [s.name for s in m.status]
        assert [s.message for s in b.status] == [s.message for s in m.status]
        assert [int(s.level) for s in b.status] == [level_of(s) for s in m.status]
        n_match += 1
    assert n_match == len(live_run['got'])
    nf = msgs['/gear_modal_monitor/normalization_factors'][-1][1]
    assert [d.label for d in nf.layout.dim][0] == 'mode' and nf.layout.dim[0].size == 8
    assert nf.layout.dim[1].size == 7 and len(nf.data) == 56
    om = msgs['/gear_modal_monitor/mesh_frequency'][-1][1].data
    assert abs(om - 585.3) < 2.0


def test_rrd_verifies_and_has_blueprint_and_entities(finished):
    rrd = next(finished.glob('*.rrd'))
    rerun = Path(sys.executable).parent / 'rerun'
    r = subprocess.run([str(rerun), 'rrd', 'verify', str(rrd)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = subprocess.run([str(rerun), 'rrd', 'print', str(rrd)], capture_output=True,
                         text=True).stdout
    assert 'Blueprint' in out
    for ent in ('/campbell/modes', '/campbell/mesh_orders', '/campbell/zones/monitored',
                '/campbell/now', '/nf/mode_3', '/nf/thresholds', '/mode_shapes/mode_3',
                '/zones/monitored', '/warnings', '/speed', '/levels/mode_3'):
        assert ent in out, ent


def diag_changes(msgs):
    """(status name, level) at each change, from recorded /diagnostics of the monitoring (the
    live node's arrays while not active, STALE "not monitoring", have no replay counterpart)."""
    last, seq = {}, []
    for _, m in msgs:
        if any(s.name.endswith(': state') and not s.message.startswith('active')
               for s in m.status):
            continue
        for s in m.status:
            if 'mode' not in s.name and 'overall' not in s.name:
                continue
            lv = int(s.level)
            if last.get(s.name) != lv:
                seq.append((s.name, lv))
                last[s.name] = lv
    return seq


def test_live_and_replay_agree(live_run, finished, tmp_path):
    r = subprocess.run([sys.executable, '-m', 'gear_modal_ros', 'replay',
                        str(finished / 'bag'), '--params', str(live_run['params']), '--out',
                        str(tmp_path), '--no-progress'], capture_output=True, text=True,
                       cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    assert 'state changes' in r.stdout and '/test/speed' in r.stdout
    live, _ = rosbags_messages(finished / 'bag')
    rep_dir = next(tmp_path.glob('replay_*'))
    rep, _ = rosbags_messages(rep_dir / 'bag')
    a, b = diag_changes(live['/diagnostics']), diag_changes(rep['/diagnostics'])
    assert len(a) >= 4
    assert a == b
