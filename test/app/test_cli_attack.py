"""The command line under bad arguments: one line, exit 2, bounded work; SIGTERM ends a replay
with its outputs finished."""
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from conftest import ROOT


def run(*args, timeout=120, **kw):
    return subprocess.run([sys.executable, '-m', 'gear_modal_ros', *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout, **kw)


@pytest.mark.parametrize('args, text', [
    (('sweep', '--harmonics', '0'), 'harmonics must be in 1..40'),
    (('zones', '--harmonics', '3', '--step', 'nan', '--no-progress'), 'zone_step_rad_s'),
    (('zones', '--harmonics', '3', '--range', '100:1e9', '--no-progress'), 'zone_max_rad_s'),
    (('zones', '--harmonics', '3', '--range', '100:900000', '--step', '1', '--no-progress'),
     'more than 200000 sweep points'),
    (('stiffness', '--terms', '100000000'), '--terms 100000000: must be in 1..1000'),
    (('stiffness', '--model', 'config/paper_gear_data.yaml', '--torque', 'nan'),
     '--torque nan: must be a positive number'),
])
def test_bad_arguments_are_one_line(args, text):
    t0 = time.monotonic()
    r = run(*args)
    assert r.returncode == 2, r.stderr
    assert 'Traceback' not in r.stderr and text in r.stderr, r.stderr
    errors = [ln for ln in r.stderr.splitlines() if 'error' in ln]
    assert len(errors) == 1, r.stderr                              # argparse adds its usage
    assert time.monotonic() - t0 < 60


def test_cache_dir_that_is_a_file(tmp_path):
    f = tmp_path / 'not_a_dir'
    f.write_text('x')
    r = run('zones', '--harmonics', '3', '--range', '540:640', '--cache-dir', str(f),
            '--no-progress')
    assert r.returncode == 2 and 'is not a directory' in r.stderr, r.stderr


def test_zones_json_is_strict(tmp_path):
    r = run('zones', '--harmonics', '3', '--range', '540:640', '--cache-dir', str(tmp_path),
            '--no-progress', '--json')
    assert r.returncode == 0, r.stderr
    assert 'NaN' not in r.stdout and 'Infinity' not in r.stdout
    data = json.loads(r.stdout, parse_constant=lambda c: pytest.fail(f'non-JSON {c}'))
    assert any(z['growth_rate_per_s'] is None for z in data['zones'])


def test_sigterm_finishes_a_replay(tmp_path, demo_cache_home):
    env = dict(os.environ, XDG_CACHE_HOME=str(demo_cache_home))
    # 100 Hz: a replay of several seconds (the 20 Hz demo bag may be done before the signal)
    assert run('make-demo-bag', '--out', str(tmp_path / 'bag'), '--rate', '100',
               env=env).returncode == 0
    proc = subprocess.Popen([sys.executable, '-m', 'gear_modal_ros', 'replay',
                             str(tmp_path / 'bag'), '--params', str(ROOT / 'config' /
                                                                    'monitor.yaml'),
                             '--out', str(tmp_path / 'out'), '--no-progress'], cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not list((tmp_path / 'out').glob('replay_*/bag/*.mcap')) and \
            time.monotonic() - t0 < 120:
        time.sleep(0.05)
    # samples flow once the recording's static views are out (seconds under load): wait for
    # the bag's first chunk on disk, so the interrupt lands mid-replay
    mcap = next((tmp_path / 'out').glob('replay_*/bag/*.mcap'))
    size0, t1 = mcap.stat().st_size, time.monotonic()
    while mcap.stat().st_size < size0 + 4096 and time.monotonic() - t1 < 60:
        time.sleep(0.05)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and 'interrupted' in err, err[-2000:]
    run_dir = next((tmp_path / 'out').glob('replay_*'))
    from rosbag_check import mcap_summary
    header, chans, counts, meta = mcap_summary(next((run_dir / 'bag').glob('*.mcap')))
    assert meta and counts                                      # a finished MCAP file
    r = subprocess.run([str(os.path.dirname(sys.executable)) + '/rerun', 'rrd', 'verify',
                        str(next(run_dir.glob('*.rrd')))], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_settings_file_limits(tmp_path):
    """A billion-laughs settings file and a deeply nested one: one short line, quickly."""
    levels = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, 9):
        levels.append(f'l{i}: &l{i} [' + ', '.join([f'*l{i - 1}'] * 9) + ']')
    bomb = tmp_path / 'bomb.yaml'
    bomb.write_text('\n'.join(levels) + '\n')
    deep = tmp_path / 'deep.yaml'
    deep.write_text('gear_modal_monitor:\n  ros__parameters:\n    x: ' + '[' * 5000 + ']' * 5000)
    for f in (bomb, deep):
        t0 = time.monotonic()
        r = run('zones', '--settings', str(f), '--harmonics', '3', '--no-progress')
        assert r.returncode == 2, r.stderr
        assert 'Traceback' not in r.stderr and len(r.stderr) < 400, r.stderr
        assert str(f) in r.stderr and time.monotonic() - t0 < 20
