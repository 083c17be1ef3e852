"""The live node under hostile input and configuration: parameters that cannot take effect are
refused, bad topic names and params files are one-line errors, foreign publishers and losses in
transport are reported."""
import os
import subprocess
import sys
import time

import yaml

from conftest import ROOT
from live_node import LiveNode, params
from rosbag_check import level_of, rosbags_messages


def _run_node(tmp_path, offset, overrides=None, ros_args=()):
    """Start the node with a params file (plus ``--ros-args`` extras); (exit code, stderr)."""
    pfile = params(tmp_path)
    p = yaml.safe_load(pfile.read_text())
    p['gear_modal_monitor']['ros__parameters'].update(overrides or {})
    pfile.write_text(yaml.safe_dump(p))
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str((os.getpid() + offset) % 90 + 5))
    args = [sys.executable, '-m', 'gear_modal_ros.ros.node', '--ros-args', '--params-file',
            str(pfile), *ros_args]
    r = subprocess.run(args, cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    return r.returncode, r.stderr


def test_parameters_that_cannot_take_effect_are_refused(tmp_path):
    live = LiveNode(tmp_path, tmp_path / 'out', 61)
    try:
        live.send([600.0] * 20)
        res = live.set_params(output_dir=str(tmp_path / 'elsewhere'))
        assert not res[0].successful and 'read-only' in res[0].reason
        res = live.set_params(speed_topics=['/other'])
        assert not res[0].successful and 'read-only' in res[0].reason
        res = live.set_params(no_such_setting=1.0)
        assert not res[0].successful and "unknown setting 'no_such_setting'" in res[0].reason
        # a zone range that does not fit the running model: refused now, not in the background
        res = live.set_params(zone_max_rad_s=50.0)
        assert not res[0].successful and 'zone range' in res[0].reason, res[0].reason
        from rcl_interfaces.srv import GetParameters
        cli = live.node.create_client(GetParameters, '/gear_modal_monitor/get_parameters')
        assert cli.wait_for_service(timeout_sec=10)
        fut = cli.call_async(GetParameters.Request(names=['output_dir', 'zone_max_rad_s']))
        t0 = time.monotonic()
        while not fut.done() and time.monotonic() - t0 < 10:
            time.sleep(0.02)
        values = fut.result().values
        assert values[0].string_value == str(tmp_path / 'out')
        assert values[1].double_value == 700.0
        live.send([600.0] * 10)
        assert live.proc.poll() is None
    finally:
        live.close()


def test_bad_topic_names_params_files_and_duplicates_are_one_line_errors(tmp_path):
    cases = [({'speed_topics': ['bad topic']}, (), 'not a valid ROS topic name'),
             ({'speed_topics': ['/t', '/t'], 'speed_types': ['std_msgs/msg/Float64'] * 2,
               'speed_units': ['rad/s'] * 2, 'speed_ratios': [1.0, 1.0],
               'speed_joint_names': ['', '']}, (), 'listed more than once'),
             ({'no_such_parameter': 3}, (), 'unknown parameter(s) no_such_parameter'),
             ({'harmonics': 'ten'}, (), 'harmonics'),
             ({}, ('-p', 'harmonics:=500'), 'harmonics = 500')]
    for i, (overrides, extra, text) in enumerate(cases):
        (tmp_path / str(i)).mkdir()
        code, err = _run_node(tmp_path / str(i), 67 + i, overrides, extra)
        assert code == 2, (overrides, err[-1500:])
        assert 'Traceback' not in err, err[-2000:]
        lines = [ln for ln in err.splitlines() if 'configuration error' in ln]
        assert len(lines) == 1 and text in lines[0], (text, err[-1500:])
        assert not list((tmp_path / str(i)).glob('out/gear_modal_*'))   # nothing left behind


def test_foreign_publishers_and_losses_are_reported(tmp_path):
    live = LiveNode(tmp_path, tmp_path / 'out', 73, extra={'diagnostics_period_s': 0.2})
    code = ('import rclpy, time\n'
            'from rclpy.qos import qos_profile_sensor_data\n'
            'from std_msgs.msg import String\n'
            'rclpy.init(); n = rclpy.create_node("stranger")\n'
            'pub = n.create_publisher(String, "/test/speed", qos_profile_sensor_data)\n'
            'for i in range(80): pub.publish(String(data="620")); time.sleep(0.05)\n'
            'rclpy.shutdown()\n')
    stranger = subprocess.Popen([sys.executable, '-c', code], env=live.env)
    try:
        seen = None
        t0 = time.monotonic()
        while time.monotonic() - t0 < 6.0 and seen is None:
            live.send([600.0] * 5)
            s, kv = live.status('speed input')
            if s is not None and 'stranger publishes std_msgs/msg/String' in s.message:
                seen = (s, time.monotonic() - t0)
        assert seen is not None, live.status('speed input')[0]
        assert level_of(seen[0]) == 1
        stranger.wait(timeout=30)
        # sequence gaps are judged once the node sees one publisher again (graph check: 2 s)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 10.0:
            live.send([600.0] * 5)
            s, kv = live.status('speed input')
            if 'stranger' not in s.message and 'losses_not_observable_on' not in kv:
                break
        assert 'stranger' not in s.message, s.message
        # a burst faster than the node reads: what never arrived is counted, not hidden
        sent = 30000
        for i in range(sent):
            live.pub.publish(live.Float64(data=650.0 + 1e-5 * i))
        time.sleep(2.0)
        live.send([600.0] * 20)
        s, kv = live.status('speed input')
    finally:
        live.close()
        if stranger.poll() is None:
            stranger.kill()
    run = next((tmp_path / 'out').glob('gear_modal_*'))
    msgs, _ = rosbags_messages(run / 'bag')
    burst_logged = sum(1 for _, m in msgs['/test/speed'] if 650.0 <= m.data < 651.0)
    lost = int(kv.get('lost_in_transport', 0))
    print(f'burst of {sent}: {burst_logged} in the bag, {lost} reported lost in transport; '
          f'foreign publisher named after {seen[1]:.1f} s')
    # every burst message is in the bag or counted lost (the paced messages around the burst
    # may add a few gaps of their own)
    assert sent <= burst_logged + lost <= sent + 25, (burst_logged, lost, kv)
    if burst_logged < sent:
        assert 'lost in transport' in s.message, s.message


def test_run_time_model_files_are_confined_to_model_dirs(tmp_path):
    models = tmp_path / 'models'
    models.mkdir()
    inside = models / 'paper.yaml'
    inside.write_text((ROOT / 'config' / 'paper_case.yaml').read_text())
    live = LiveNode(tmp_path, tmp_path / 'out', 79, extra={'model_dirs': [str(models)]})
    try:
        live.send([600.0] * 10)
        res = live.set_params(model_file='/etc/passwd')
        assert not res[0].successful and 'outside model_dirs' in res[0].reason
        assert 'root:x:' not in res[0].reason                     # nothing of the file echoed
        res = live.set_params(model_file=str(models / '..' / '..' / 'x.yaml'))
        assert not res[0].successful and 'outside model_dirs' in res[0].reason
        # a model inside whose stiffness table lies outside: refused before it is opened
        data = yaml.safe_load(inside.read_text())
        data['meshes'][0]['stiffness'] = {'kind': 'table', 'file': '../../../../etc/passwd'}
        escaping = models / 'escaping.yaml'
        escaping.write_text(yaml.safe_dump(data))
        res = live.set_params(model_file=str(escaping))
        assert not res[0].successful and 'outside the allowed directories' in res[0].reason
        assert 'meshes[0].stiffness.file' in res[0].reason and 'root:x:' not in res[0].reason
        res = live.set_params(model_file=str(inside))
        assert res[0].successful, res[0].reason
    finally:
        live.close()


def test_models_that_cannot_run_are_refused_at_the_request(tmp_path):
    """A model with a non-finite number, and a file that is not a model: refused when asked
    (never "success" followed by a failure in the background), nothing of the file echoed."""
    nan_model = tmp_path / 'nan.yaml'
    text = (ROOT / 'config' / 'paper_case.yaml').read_text()
    nan_model.write_text(text.replace('inertia_kg_m2: 55.28', 'inertia_kg_m2: .nan'))
    secret = tmp_path / 'secret.txt'
    secret.write_text('root:x:0:0:secret-line\n' * 50)
    live = LiveNode(tmp_path, tmp_path / 'out', 83)
    try:
        live.send([600.0] * 10)
        res = live.set_params(model_file=str(nan_model))
        assert not res[0].successful and 'inertia_kg_m2' in res[0].reason, res[0].reason
        res = live.set_params(model_file=str(secret))
        assert not res[0].successful
        assert 'secret-line' not in res[0].reason and len(res[0].reason) < 300, res[0].reason
        res = live.set_params(nf_warn=0.9)                     # still works afterwards
        assert res[0].successful
    finally:
        live.close()
