"""The fleet on a real local Ray (2 workers): equal to the serial replays bag for bag, a damaged
bag reported, a worker killed mid-task retried, every Ray server on loopback, an interrupted
run resumed without redoing the bags already done, results queried with DuckDB."""
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from gear_modal_ros.app.fleet import replay_bag
from gear_modal_ros.io.builds import build_monitor
from gear_modal_ros.io.fleet_store import TABLES, ResultStore, load_fleet
from gear_modal_ros.ros.demo_bag import write_demo_fleet

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def fleet(tmp_path_factory, demo_cache_home):
    """The demo fleet at 5 Hz, and its serial replays (no Ray) in a store of their own."""
    d = tmp_path_factory.mktemp('fleet')
    old = os.environ.get('XDG_CACHE_HOME')
    os.environ['XDG_CACHE_HOME'] = str(demo_cache_home)      # the demo's zone map, cached
    try:
        fleet_file = write_demo_fleet(d / 'bags', rate_hz=5.0)
        bags = load_fleet(fleet_file)
        build = build_monitor(bags[0].settings)
        serial = ResultStore(d / 'serial')
        for b in bags:
            r = replay_bag(b, build)
            serial.write(b.key, r['tables'], r['summary'])
        yield fleet_file, bags, serial, d
    finally:
        if old is None:
            os.environ.pop('XDG_CACHE_HOME', None)
        else:
            os.environ['XDG_CACHE_HOME'] = old


def _tables(store: ResultStore, key: str) -> dict:
    out = {}
    for name in TABLES:
        t = pq.read_table(store.folder(key) / f'{name}.parquet').to_pydict()
        t.pop('wall_s', None)                        # the only field that may differ
        # NaN (no NF inside a zone never entered) compares equal to NaN here
        out[name] = {k: ['NaN' if isinstance(v, float) and math.isnan(v) else v for v in col]
                     for k, col in t.items()}
    return out


def _descendants(pid: int) -> list[int]:
    parent = {}
    for p in Path('/proc').iterdir():
        if p.name.isdigit():
            try:
                parent[int(p.name)] = int((p / 'stat').read_text().rsplit(')', 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    out, todo = [], [pid]
    while todo:
        q = todo.pop()
        kids = [c for c, pp in parent.items() if pp == q]
        out += kids
        todo += kids
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f'/proc/{pid}/cmdline').read_bytes().replace(b'\0', b' ').decode()
    except OSError:
        return ''


def _listening(pids: set[int]) -> list[str]:
    """Local addresses the given processes listen on (TCP)."""
    out = subprocess.run(['ss', '-ltnpH'], capture_output=True, text=True).stdout
    addrs = []
    for line in out.splitlines():
        if any(f'pid={p},' in line for p in pids):
            addrs.append(line.split()[3])
    return addrs


def _start(fleet_file, out, env):
    return subprocess.Popen([sys.executable, '-m', 'gear_modal_ros', 'fleet', str(fleet_file),
                             '--out', str(out), '--workers', '2', '--no-progress'], cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait(cond, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f'timed out waiting for {what}')


def test_fleet_on_ray_equals_serial_retries_and_resumes(fleet):
    fleet_file, bags, serial, d = fleet
    out = d / 'ray'
    env = dict(os.environ)
    proc = _start(fleet_file, out, env)
    try:
        # a worker running a replay: every Ray server of this run listens on loopback only
        worker = _wait(lambda: next((p for p in _descendants(proc.pid)
                                     if _cmdline(p).startswith('ray::replay_bag')), None),
                       120, 'a worker running replay_bag')
        addrs = _listening(set(_descendants(proc.pid)) | {proc.pid})
        assert addrs and all(a.startswith(('127.0.0.1:', '[::ffff:127.0.0.1]:')) for a in addrs)
        os.kill(worker, signal.SIGKILL)                  # lost mid-task: Ray runs it again
        # stored results only: a staging folder (.<key>.<pid>.tmp) has its done.json before
        # it is renamed into place, and pathlib's '*' matches hidden names
        done = lambda: len([p for p in (out / 'bags').glob('*/done.json')  # noqa: E731
                            if not p.parent.name.startswith('.')])
        _wait(lambda: done() >= 3, 300, 'three bags stored')
        proc.send_signal(signal.SIGTERM)                 # interrupted midway
        first, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, first
    n_first = done()
    assert 3 <= n_first < len(bags), first
    assert not [p for p in _descendants(os.getpid()) if _cmdline(p).startswith('ray::')]
    again = subprocess.run([sys.executable, '-m', 'gear_modal_ros', 'fleet', str(fleet_file),
                            '--out', str(out), '--no-progress'], cwd=ROOT, env=env,
                           capture_output=True, text=True, timeout=600)
    assert again.returncode == 1, again.stdout + again.stderr     # 1: a bag failed
    assert (f'{len(bags) - n_first} bags replayed, {n_first} already done (skipped), '
            '1 failed') in again.stdout, again.stdout
    assert 'failed: T03' in again.stdout and 'not an MCAP file' in again.stdout
    assert not list((out / 'bags').glob('.*.tmp'))     # the interrupted writes cleared
    store = ResultStore(out)
    for b in bags:                                     # bag for bag, every table, every field
        assert _tables(store, b.key) == _tables(serial, b.key), b.path
    status = {str(b.path): store.summary(b.key)['status'] for b in bags}
    assert sorted(status.values()).count('done') == len(bags) - 1


def test_fleet_results_in_duckdb(fleet):
    """The views over the serial store: exposure per turbine and zone, levels, failures."""
    import duckdb
    from gear_modal_ros.io.fleet_store import write_views
    fleet_file, bags, serial, d = fleet
    db = write_views(serial.root, [b.key for b in bags])
    con = duckdb.connect(str(db), read_only=True)
    rows = con.execute('SELECT turbine, zone, time_inside_s, entries, time_warned_s, '
                       'min_margin_rad_s, bags FROM zone_exposure WHERE monitored '
                       'ORDER BY turbine, zone').fetchall()
    assert {r[0] for r in rows} == {'T01', 'T02', 'T03'}
    # every demo day passes the mode-3 combination zone (w3 + 2 Omega = w5) on its ramp
    combo = [r for r in rows if r[1].startswith('m3 ') and r[3] > 0]
    assert combo and all(r[2] > 0 and r[5] < 0 and r[6] == 2 for r in combo)
    assert all(r[4] >= 0 for r in rows)
    # entries agree with the zone events (no rebuilds here), bag by bag and zone by zone
    mismatch = con.execute(
        "SELECT x.bag, x.zone, x.entries, count(e.t_s) FROM exposure x LEFT JOIN events e "
        "ON e.key = x.key AND e.mode = x.mode AND e.cause = x.cause AND e.event = 'entered' "
        "GROUP BY x.bag, x.zone, x.entries HAVING x.entries != count(e.t_s)").fetchall()
    assert not mismatch, mismatch
    failed = con.execute("SELECT turbine, reason FROM bags WHERE status = 'failed'").fetchall()
    assert len(failed) == 1 and failed[0][0] == 'T03' and 'MCAP' in failed[0][1]
    levels = con.execute('SELECT sum(seconds) FROM levels WHERE mode = 3 AND '
                         "bag LIKE '%T01/day_1'").fetchone()[0]
    assert 230 < levels < 245                      # the 240 s day, one state at a time
    con.close()
