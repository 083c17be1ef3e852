"""Damaged bags: truncated, unfinished (writer killed), corrupt chunks, wrong topics/types."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64, String

from conftest import ROOT
from gear_modal_ros.io.bag import BagWriter, read_bag
from rosbag_check import mcap_summary, rosbags_messages


def demo(tmp_path, n=3000, chunk=4096):
    bag = tmp_path / 'bag'
    with BagWriter(bag, chunk_size=chunk) as w:
        for i in range(n):
            w.write('/rotor_speed', 'std_msgs/msg/Float64',
                    serialize_message(Float64(data=60.0 + 0.001 * i)), 10**18 + i * 10**7,
                    reliable=False)
    return bag, next(bag.glob('*.mcap'))


def run_cli(*args, cwd=ROOT):
    return subprocess.run([sys.executable, '-m', 'gear_modal_ros', *args],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def test_truncated_file_keeps_complete_chunks(tmp_path):
    bag, f = demo(tmp_path)
    data = f.read_bytes()
    f.write_bytes(data[:len(data) // 2])                       # cut in the middle
    c = read_bag(bag)
    assert 0.3 * 3000 < len(c.messages) < 3000
    vals = [float(np.frombuffer(m.data[4:12], '<f8')[0]) for m in c.messages]
    np.testing.assert_allclose(vals, 60.0 + 0.001 * np.arange(len(vals)))   # a clean prefix
    assert any('stopped at a damaged or unfinished part' in p for p in c.problems)


def test_corrupt_chunk_is_skipped_and_the_rest_read(tmp_path):
    bag, f = demo(tmp_path)
    data = bytearray(f.read_bytes())
    # the compressed payload of the 16th chunk (zstd frames start with 28 b5 2f fd)
    starts = [i for i in range(len(data) - 4) if data[i:i + 4] == b'\x28\xb5\x2f\xfd']
    assert len(starts) > 20
    s0 = starts[15]
    data[s0 + 20:s0 + 52] = bytes(32)                           # damage that chunk only
    f.write_bytes(bytes(data))
    c = read_bag(bag)
    assert any('skipped a corrupt chunk' in p for p in c.problems)
    n = len(c.messages)
    assert 0.8 * 3000 < n < 3000                                # only that chunk lost
    t = np.array([m.log_time_ns for m in c.messages])
    assert t[-1] == 10**18 + 2999 * 10**7                       # read past the damage


def test_replay_and_recover_of_damaged_bag(tmp_path):
    bag, f = demo(tmp_path)
    data = f.read_bytes()
    f.write_bytes(data[:int(len(data) * 0.7)])
    r = run_cli('recover', str(bag), '--out', str(tmp_path / 'clean'))
    assert r.returncode == 0, r.stderr
    assert 'recovered' in r.stdout and 'note:' in r.stdout
    header, chans, counts, _ = mcap_summary(next((tmp_path / 'clean').glob('*.mcap')))
    assert counts['/rotor_speed'] == int(r.stdout.split('recovered ')[1].split()[0])
    msgs, _ = rosbags_messages(tmp_path / 'clean')
    assert len(msgs['/rotor_speed']) == counts['/rotor_speed']


def test_bag_without_speed_topic_or_wrong_type(tmp_path):
    bag = tmp_path / 'other'
    with BagWriter(bag) as w:
        w.write('/chatter', 'std_msgs/msg/String', serialize_message(String(data='hi')), 10**18)
    r = run_cli('replay', str(bag), '--out', str(tmp_path / 'o'), '--no-progress')
    assert r.returncode == 2 and 'no speed topic' in r.stderr and '/chatter' in r.stderr
    assert 'Traceback' not in r.stderr
    bag2 = tmp_path / 'wrongtype'
    with BagWriter(bag2) as w:
        w.write('/rotor_speed', 'std_msgs/msg/String', serialize_message(String(data='x')),
                10**18)
    r = run_cli('replay', str(bag2), '--out', str(tmp_path / 'o2'), '--no-progress')
    assert r.returncode == 2 and 'has type std_msgs/msg/String' in r.stderr
    r = run_cli('replay', str(tmp_path / 'missing'), '--no-progress')
    assert r.returncode == 2 and 'no such bag' in r.stderr


def test_node_killed_hard_leaves_recoverable_bag(tmp_path):
    import rclpy
    from rclpy.qos import qos_profile_sensor_data
    from live_node import params
    pfile = params(tmp_path)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str((os.getpid() + 37) % 90 + 5))
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    proc = subprocess.Popen([sys.executable, '-m', 'gear_modal_ros', 'monitor', '--params',
                             str(pfile), '--ros-args', '-p', 'mcap_chunk_bytes:=2048'],
                            cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('gm_kill_driver')
    pub = node.create_publisher(Float64, '/test/speed', qos_profile_sensor_data)
    try:
        t0 = time.monotonic()
        while pub.get_subscription_count() == 0:
            assert proc.poll() is None and time.monotonic() - t0 < 120
            time.sleep(0.1)
        time.sleep(0.3)
        for i in range(250):                                    # 5 s at 50 Hz
            pub.publish(Float64(data=600.0 + 0.1 * i))
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    run_dir = next((tmp_path / 'out').glob('gear_modal_*'))
    c = read_bag(run_dir / 'bag')
    speed = [m for m in c.messages if m.topic == '/test/speed']
    assert len(speed) > 100                                     # all but the last chunk
    vals = [float(np.frombuffer(m.data[4:12], '<f8')[0]) for m in speed]
    # best effort: the first samples may go out before the node's reader has matched the
    # publisher (seen once in CI: 600.0 missing); from the first one in the bag, no gap
    first = int(round((vals[0] - 600.0) / 0.1))
    assert 0 <= first < 10, vals[0]
    np.testing.assert_allclose(vals, 600.0 + 0.1 * (first + np.arange(len(vals))), atol=1e-9)
    assert any(m.topic == '/diagnostics' for m in c.messages)
    r = run_cli('recover', str(run_dir / 'bag'), '--out', str(tmp_path / 'rec'))
    assert r.returncode == 0, r.stderr
    msgs, _ = rosbags_messages(tmp_path / 'rec')
    assert len(msgs['/test/speed']) == len(speed)
    r = run_cli('replay', str(run_dir / 'bag'), '--params', str(pfile), '--out',
                str(tmp_path / 'rep'), '--no-progress')
    assert r.returncode == 0, r.stderr
    assert f'replayed {len(speed)} samples' in r.stdout
