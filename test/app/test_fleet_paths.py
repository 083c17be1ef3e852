"""The fleet's bags table: every matched path a row (done, failed with its reason, duplicate),
sqlite3 (.db3) bags replayed like MCAP ones, and the input messages a replay did not use
counted by reason in the tables and the report."""
import dataclasses
import math
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import duckdb
import pyarrow.parquet as pq
import pytest

from gear_modal_ros.app.fleet import bag_tables, fleet_report, path_rows, unused_inputs
from gear_modal_ros.io.bag import BagWriter
from gear_modal_ros.io.builds import build_monitor
from gear_modal_ros.io.fleet_store import ResultStore, load_fleet, write_views
from gear_modal_ros.ros.demo_bag import write_demo_bag

ROOT = Path(__file__).resolve().parents[2]
PARAMS = ROOT / 'config' / 'monitor.yaml'
DB3_DIR = os.fsdecode(b'day_1_db3_\xe9')          # a folder name that is no UTF-8
DB3_SHOWN = 'day_1_db3_\\xe9'                       # ... as the tables and the output show it


def to_db3(src: Path, dst: Path):
    """The MCAP bag ``src`` rewritten as a rosbag2 sqlite3 bag by rosbags (the same messages,
    byte for byte, at the same log times)."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([src], default_typestore=ts) as r, \
            Writer(dst, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        conns = {c.id: w.add_connection(c.topic, c.msgtype, typestore=ts)
                 for c in r.connections}
        for c, t, raw in r.messages():
            w.write(conns[c.id], t, raw)
    return dst


@pytest.fixture(scope='module')
def cache_env(demo_cache_home):
    old = os.environ.get('XDG_CACHE_HOME')
    os.environ['XDG_CACHE_HOME'] = str(demo_cache_home)      # the demo's zone map, cached
    yield dict(os.environ)
    if old is None:
        os.environ.pop('XDG_CACHE_HOME', None)
    else:
        os.environ['XDG_CACHE_HOME'] = old


@pytest.fixture(scope='module')
def fleet_dir(tmp_path_factory):
    """T1: a demo day, its copy, its .db3 rewrite (in a folder whose name is no UTF-8), three
    copies of one empty bag, a symlink loop, a folder without bag files and a text file (no
    row); T2: /dev/zero and a missing path."""
    d = tmp_path_factory.mktemp('fleet')
    t1 = d / 'T1'
    write_demo_bag(t1 / 'day_1', 60.0, 5.0)
    shutil.copytree(t1 / 'day_1', t1 / 'day_1_copy')
    to_db3(t1 / 'day_1', t1 / 'day_1_db3').rename(t1 / DB3_DIR)
    with BagWriter(t1 / 'empty_0'):
        pass
    shutil.copytree(t1 / 'empty_0', t1 / 'empty_1')
    shutil.copytree(t1 / 'empty_0', t1 / 'empty_2')
    os.symlink('loop', t1 / 'loop')
    (t1 / 'no_bag_here').mkdir()
    (t1 / 'notes.txt').write_text('not a bag')
    fleet = d / 'fleet.yaml'
    fleet.write_text(f'params: {PARAMS}\nturbines:\n  T1: {{bags: [T1/*]}}\n'
                     '  T2: {bags: [/dev/zero, T2/missing]}\n')
    return fleet


def _replayed(bag, build):
    """A real replay of one fleet bag: (ReplayResult, ExposureCollector)."""
    from gear_modal_ros.monitor.exposure import ExposureCollector
    from gear_modal_ros.ros.replay import replay
    settings = bag.settings.replace(mcap_enabled=False, rerun_enabled=False)
    held = {}

    def observer(session):
        held['c'] = ExposureCollector(session.pipe.predictor, 1.0,
                                      session.model.pinion_torque_N_m)
        return held['c']
    with tempfile.TemporaryDirectory() as tmp:
        res = replay(bag.path, settings, tmp, first=build, observer=observer)
    return res, held['c']


def test_bag_tables_count_every_input_not_used(fleet_dir, cache_env, tmp_path):
    """A ReplayResult with rejections and time reversals (built by hand from a real replay):
    its counts reach the bags row, the rejections table, the DuckDB views and the report; a
    failed bag has none."""
    bags = load_fleet(fleet_dir)
    day = bags[0]
    res, collector = _replayed(day, build_monitor(day.settings))
    res = dataclasses.replace(res, rejections={'jump': 7, 'wrong type std_msgs/msg/String': 2,
                                               'undecodable': 0},
                              time_reversals=[(res.start_ns + 10**9, 0.25),
                                              (res.start_ns + 2 * 10**9, 1.5)])
    assert res.rejected == 9
    out = bag_tables(day, res, collector, 1.0)
    row = out['summary']
    assert (row['status'], row['rejected'], row['time_reversals']) == ('done', 9, 2)
    assert out['tables']['rejections'].to_pydict() == {
        'turbine': ['T1', 'T1'], 'bag': [str(day.path)] * 2, 'key': [day.key] * 2,
        'reason': ['jump', 'wrong type std_msgs/msg/String'], 'count': [7, 2]}
    failed = bag_tables(bags[3], None, None, 0.0, 'ReplayError: no speed topic')
    assert (failed['summary']['rejected'], failed['summary']['time_reversals']) == (0, 0)
    assert failed['tables']['rejections'].num_rows == 0
    store = ResultStore(tmp_path / 'store')
    for b, r in ((day, out), (bags[3], failed)):
        store.write(b.key, r['tables'], r['summary'])
    assert pq.read_table(store.folder(day.key) / 'rejections.parquet').num_rows == 2
    db = write_views(store.root, [day.key, bags[3].key], path_rows(bags, store))
    con = duckdb.connect(str(db), read_only=True)
    assert con.execute('SELECT reason, count FROM rejections ORDER BY count DESC'
                       ).fetchall() == [('jump', 7), ('wrong type std_msgs/msg/String', 2)]
    assert con.execute("SELECT rejected, time_reversals FROM bags WHERE bag = ?",
                       [str(day.path)]).fetchall() == [(9, 2)]
    con.close()
    assert unused_inputs(db) == [('T1', str(day.path), 9,
                                  {'jump': 7, 'wrong type std_msgs/msg/String': 2}, 2)]
    html = fleet_report(db, store.root)[1].read_text()
    assert 'Input messages not used' in html and 'jump 7, wrong type std_msgs/msg/String 2' in html


def _rows(con, sql, *args):
    """The rows, NaN (no NF inside a zone never entered) as 'NaN' so that rows compare."""
    return [tuple('NaN' if isinstance(v, float) and math.isnan(v) else v for v in row)
            for row in con.execute(sql, list(args)).fetchall()]


def test_fleet_gives_every_path_a_row_and_replays_db3(fleet_dir, cache_env, tmp_path):
    """The whole fleet on local Ray: nothing aborts it, no traceback; 3 replays (the day, its
    .db3 rewrite, one empty bag) for 10 rows; the .db3 day's tables equal the MCAP day's."""
    out = tmp_path / 'out'
    r = subprocess.run([sys.executable, '-m', 'gear_modal_ros', 'fleet', str(fleet_dir),
                        '--out', str(out), '--workers', '1', '--no-progress'], cwd=ROOT,
                       env=cache_env, capture_output=True, text=True, timeout=600)
    text = r.stdout + r.stderr
    assert r.returncode == 1 and 'Traceback' not in text, text            # 1: some failed
    assert '3 bags replayed, 0 already done (skipped), 7 failed, 1 duplicates' in r.stdout
    t1 = fleet_dir.parent / 'T1'
    assert f'duplicate: T1 {t1}/day_1_copy: the same content as {t1}/day_1' in r.stdout
    con = duckdb.connect(str(out / 'fleet.duckdb'), read_only=True)
    rows = {Path(b).name: (s, why, dup) for b, s, why, dup in _rows(
        con, 'SELECT bag, status, reason, duplicate_of FROM bags')}
    assert len(rows) == 10 and 'notes.txt' not in rows
    assert {k: v[0] for k, v in rows.items()} == {
        'day_1': 'done', 'day_1_copy': 'duplicate', DB3_SHOWN: 'done', 'empty_0': 'failed',
        'empty_1': 'failed', 'empty_2': 'failed', 'loop': 'failed', 'no_bag_here': 'failed',
        'zero': 'failed', 'missing': 'failed'}
    assert rows['day_1_copy'][2] == str(t1 / 'day_1')
    assert 'no speed topic' in rows['empty_0'][1]
    for i in (1, 2):                              # identical bags: each failed, same reason
        assert rows[f'empty_{i}'][1].startswith(rows['empty_0'][1])
        assert rows[f'empty_{i}'][2] == str(t1 / 'empty_0')
    assert 'symlink that cannot be followed' in rows['loop'][1]
    assert 'no .mcap or .db3 files' in rows['no_bag_here'][1]
    assert 'character device' in rows['zero'][1] and 'no such bag' in rows['missing'][1]
    # the .db3 rewrite replays exactly as the MCAP day (its problems: none either)
    keys = dict(_rows(con, "SELECT bag, key FROM bags WHERE status = 'done'"))
    mcap, db3 = keys[str(t1 / 'day_1')], keys[f'{t1}/{DB3_SHOWN}']
    assert mcap != db3
    for table in ('exposure', 'levels', 'histograms', 'changes', 'events'):
        cols = [c[0] for c in con.execute(f'DESCRIBE {table}').fetchall()
                if c[0] not in ('bag', 'key')]
        sql = f'SELECT {", ".join(cols)} FROM {table} WHERE key = ? ORDER BY ALL'
        a, b = _rows(con, sql, mcap), _rows(con, sql, db3)
        assert a == b and (a or table == 'events'), table
    assert _rows(con, "SELECT samples, problems, rejected, time_reversals FROM bags "
                      "WHERE status = 'done' ORDER BY bag") == [(300, '', 0, 0)] * 2
    assert _rows(con, 'SELECT count(*) FROM rejections') == [(0,)]
    con.close()
