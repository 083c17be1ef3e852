"""The live node under faults: bad samples, bad parameter changes, unwritable/full log storage."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import ROOT
from live_node import LiveNode
from rosbag_check import level_of


def tiny_disk(tmp_path, size='160k'):
    """A small tmpfs (it fills up within seconds); skip where mounting is not allowed."""
    mnt = tmp_path / 'tiny'
    mnt.mkdir()
    r = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(mnt)],
                       capture_output=True)
    if r.returncode != 0:
        pytest.skip('cannot mount a small tmpfs here (needs root)')
    return mnt


def unmount(mnt):
    subprocess.run(['umount', '-l', str(mnt)])


def test_bad_samples_params_and_unwritable_logs(tmp_path):
    live = LiveNode(tmp_path, '/proc/gear_modal_cannot_write_here', 11)
    try:
        live.send([600.0] * 50)
        s3, kv3 = live.status('mode 3 (399 Hz)')
        assert s3 is not None and level_of(s3) == 0
        live.send([float('nan'), -20.0, 1e9, float('inf'), 5000.0] + [600.0] * 30)
        s, kv = live.status('speed input')
        assert int(kv['rejected']) == 5
        assert int(kv['rejected_not_finite']) == 2 and int(kv['rejected_negative']) == 1
        assert int(kv['rejected_above_maximum']) == 2
        assert kv['last_rejected_reason'] == 'above maximum'
        assert ('5 input messages not used (above maximum 2, not finite 2, negative 1'
                in s.message and level_of(s) == 1), s.message
        s3, kv3 = live.status('mode 3 (399 Hz)')
        assert level_of(s3) == 0 and abs(float(kv3['omega_rad_s']) - 600.0) < 1e-6
        # logging could not start: reported, monitoring goes on
        s, kv = live.status(': logging')
        assert s is not None and 'disabled' in s.message and level_of(s) == 1
        # parameter changes: invalid ones rejected with a reason, the node keeps its model
        res = live.set_params(nf_error=5.0)
        assert not res[0].successful and 'nf_error' in res[0].reason
        res = live.set_params(model_file='/nonexistent/model.yaml')
        assert not res[0].successful and 'not found' in res[0].reason
        res = live.set_params(harmonics=100)
        assert not res[0].successful
        bad = tmp_path / 'bad_model.yaml'
        bad.write_text((ROOT / 'config' / 'paper_case.yaml').read_text().replace(
            'inertia_kg_m2: 55.28', 'inertia_kg_m2: -1'))
        res = live.set_params(model_file=str(bad))
        assert not res[0].successful and 'must be positive' in res[0].reason
        res = live.set_params(horizon_s=10.0)                   # valid: rebuilds in service
        assert res[0].successful
        n0 = len(live.diags)
        live.send([600.0] * 40)
        assert live.proc.poll() is None and len(live.diags) > n0
        s3, _ = live.status('mode 3 (399 Hz)')
        assert level_of(s3) == 0
    finally:
        live.close()
    assert live.proc.returncode == 0, live.hung_stacks          # SIGTERM: clean exit


def test_disk_full_keeps_monitoring(tmp_path):
    """A full disk under the bag and the recording (rotated every 5 s, which flushes): the
    diagnostics keep their period, the failed sink is reported within 5 s of the disk filling
    up, and SIGTERM ends the node within 5 s saying what it could not finish. (The recording
    re-logs its static views, ~100 KiB, at every part: the disk must hold some of the bag.)"""
    mnt = tiny_disk(tmp_path, '480k')
    period = 0.2
    try:
        live = LiveNode(tmp_path, mnt, 23, extra={'mcap_chunk_bytes': 2048,
                                                  'diagnostics_period_s': period,
                                                  'rerun_rotate_s': 5.0})
        try:
            t_full = t_report = None
            t_start = time.monotonic()
            for i in range(1400):                                  # 14 s at 100 Hz
                live.pub.publish(live.Float64(data=600.0 + 0.01 * (i % 100)))
                time.sleep(0.01)
                if t_full is None and os.statvfs(mnt).f_bavail == 0:
                    t_full = time.monotonic()
                logging = live.status(': logging')[0]      # always there: OK until a fault
                if t_report is None and logging is not None and level_of(logging) >= 1:
                    t_report = time.monotonic()
            s, kv = live.status(': logging')
            # the gaps while the input runs and the disk fills (not the start-up's: before the
            # first samples the node reports at its STALE tick, and the first gap was 0.6-0.8 s)
            arrivals = [ta for ta, _ in live.stamped if ta >= t_start + 0.5]
            s3, kv3 = live.status('mode 3 (399 Hz)')
        finally:
            live.stop_driver()
            t_term = time.monotonic()
            live.proc.send_signal(signal.SIGTERM)
            try:
                live.proc.wait(timeout=20)
            finally:
                t_exit = time.monotonic() - t_term
                live.log.close()
        # what was written before the disk filled is recoverable, as the message says
        bag = next(mnt.glob('gear_modal_*')) / 'bag'
        rec = subprocess.run([sys.executable, '-m', 'gear_modal_ros', 'recover', str(bag),
                              '--out', str(tmp_path / 'recovered')], cwd=ROOT,
                             capture_output=True, text=True, timeout=120)
    finally:
        unmount(mnt)
    assert rec.returncode == 0, rec.stderr
    from rosbag_check import rosbags_messages
    recovered, _ = rosbags_messages(tmp_path / 'recovered')
    assert len(recovered.get('/test/speed', [])) > 50, rec.stdout
    assert t_full is not None, 'the tmpfs never filled up'
    print(f'disk full -> logging status {t_report - t_full:.2f} s, largest diagnostics gap '
          f'{np.diff(arrivals).max():.3f} s, SIGTERM -> exit {t_exit:.2f} s '
          f'(status {live.proc.returncode}): {s.message}')
    assert s is not None and level_of(s) >= 1, s
    assert 'MCAP bag' in s.message or 'Rerun recording' in s.message, s.message
    assert t_report - t_full < 5.0, (t_report - t_full, s.message)
    gaps = np.diff(arrivals)
    assert gaps.max() < 2 * period + 0.1, gaps.max()               # monitoring went on
    assert abs(float(kv3['omega_rad_s']) - 600.5) < 1.0
    log = open(live.log.name).read()
    assert t_exit < 5.0, t_exit
    assert live.proc.returncode in (0, 1), log[-2000:]
    if live.proc.returncode == 1:
        assert 'NOT finished' in log, log[-2000:]


def test_sigterm_finishes_the_bag(tmp_path):
    from rosbag_check import mcap_summary, rosbags_messages
    live = LiveNode(tmp_path, tmp_path / 'out', 31)
    try:
        live.send([650.0 + 0.5 * i for i in range(60)])
    finally:
        live.close()                                            # SIGTERM
    assert live.proc.returncode == 0, live.hung_stacks
    run = next((tmp_path / 'out').glob('gear_modal_*'))
    f = next((run / 'bag').glob('*.mcap'))
    header, chans, counts, meta = mcap_summary(f)              # needs a finished file
    msgs, _ = rosbags_messages(run / 'bag')
    assert counts['/test/speed'] == len(msgs['/test/speed']) >= 55
    assert meta and meta[0].name == 'rosbag2'
    rrd = next(run.glob('*.rrd'))
    from pathlib import Path
    r = subprocess.run([str(Path(sys.executable).parent / 'rerun'), 'rrd', 'verify', str(rrd)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_replay_into_a_full_disk_finishes(tmp_path, demo_cache_home):
    """The replay's outputs on a full disk: it ends (no hang), exit 1, and says what it could
    not finish; the monitoring result (the state changes) is printed all the same."""
    mnt = tiny_disk(tmp_path)
    env = dict(os.environ, XDG_CACHE_HOME=str(demo_cache_home))
    try:
        mk = subprocess.run([sys.executable, '-m', 'gear_modal_ros', 'make-demo-bag', '--out',
                             str(tmp_path / 'bag')], cwd=ROOT, env=env, capture_output=True,
                            text=True, timeout=120)
        assert mk.returncode == 0, mk.stderr
        t0 = time.monotonic()
        rep = subprocess.run([sys.executable, '-m', 'gear_modal_ros', 'replay',
                              str(tmp_path / 'bag'), '--params',
                              str(ROOT / 'config' / 'monitor.yaml'), '--out', str(mnt),
                              '--no-progress'], cwd=ROOT, env=env, capture_output=True,
                             text=True, timeout=300)
        elapsed = time.monotonic() - t0
    finally:
        unmount(mnt)
    assert rep.returncode == 1, rep.stderr[-2000:]
    assert 'outputs not finished' in rep.stderr and 'Traceback' not in rep.stderr
    assert 'state changes' in rep.stdout and 'zone events' in rep.stdout
    assert elapsed < 120, elapsed
