"""Fleet files (errors that name the entry), every matched path a row, result keys, and the
DuckDB views."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import duckdb
import pytest

from gear_modal_ros.errors import GearModalError
from gear_modal_ros.io.bag import BagWriter
from gear_modal_ros.io.fleet_store import FleetError, load_fleet, write_views
from gear_modal_ros.ros.demo_bag import write_demo_bag

PARAMS_ABS = Path(__file__).resolve().parents[2] / 'config' / 'monitor.yaml'


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    d = tmp_path_factory.mktemp('bags')
    write_demo_bag(d / 'a', 5.0, 5.0)
    return d / 'a'


def _fleet(tmp_path, text: str):
    f = tmp_path / 'fleet.yaml'
    f.write_text(text)
    return f


@pytest.mark.parametrize('text, message', [
    ('turbines: 3', 'expected a mapping with "turbines:"'),
    ('turbines: {T1: {bags: [a]}}\nextra: 1', 'unknown keys extra'),
    ('turbines: {T1: {bags: [a]}}', 'turbines.T1: no "params"'),
    ('params: 5\nturbines: {T1: {bags: [a]}}', 'turbines.T1.params: expected a path, got int'),
    ('params: P\nturbines: {T1: {bags: [a], model: [x]}}', 'T1.model: expected a path'),
    ('params: P\nturbines: {T1: {bags: 7}}', 'T1.bags: expected a path or a list'),
    ('params: P\nturbines: {T1: {bags: [nothing_*]}}', "'nothing_*' matches no bag"),
    ('params: P\nturbines: {T1: {bags: [notes.*]}}', "'notes.*' matches no bag"),
    ('params: P\nturbines: {}', 'no turbine has a bag'),
    ('params: P\nturbines: {T1: {bags: [a], model: nope.yaml}}', 'model file'),
])
def test_bad_fleet_files_name_the_entry(tmp_path, bag, text, message):
    shutil.copytree(bag, tmp_path / 'a')
    (tmp_path / 'notes.txt').write_text('not a bag')
    f = _fleet(tmp_path, text.replace('P', str(PARAMS_ABS)))
    with pytest.raises(FleetError, match=message.replace('*', r'\*').replace('(', r'\(')):
        load_fleet(f)
    assert issubclass(FleetError, GearModalError)


def test_keys_follow_content_settings_and_turbine(tmp_path, bag):
    shutil.copytree(bag, tmp_path / 'a')
    shutil.copytree(bag, tmp_path / 'copy')
    f = _fleet(tmp_path, f'params: {PARAMS_ABS}\nturbines:\n  T1: {{bags: [a, copy]}}\n'
                         '  T2: {bags: [a]}\n')
    b = load_fleet(f)
    assert b[0].bag_hash == b[1].bag_hash == b[2].bag_hash      # content, not the path
    assert b[0].key == b[1].key != b[2].key                     # the turbine is in the key
    # a setting that changes the result changes the key; where outputs go does not
    p2 = tmp_path / 'p2.yaml'
    p2.write_text(PARAMS_ABS.read_text().replace('nf_warn: 1.0', 'nf_warn: 0.9'))
    p3 = tmp_path / 'p3.yaml'
    p3.write_text(PARAMS_ABS.read_text().replace('output_dir: "out/monitor"',
                                                 'output_dir: "elsewhere"'))
    assert 'nf_warn: 0.9' in p2.read_text() and 'elsewhere' in p3.read_text()
    keys = [load_fleet(_fleet(tmp_path, f'params: {p}\nturbines: {{T1: {{bags: [a]}}}}\n'))[0]
            .settings_hash for p in (PARAMS_ABS, p2, p3)]
    assert keys[0] != keys[1] and keys[0] == keys[2]


def test_views_of_an_empty_store_have_their_columns(tmp_path):
    db = write_views(tmp_path, [])
    con = duckdb.connect(str(db), read_only=True)
    assert con.execute('SELECT count(*) FROM zone_exposure').fetchone() == (0,)
    cols = [r[0] for r in con.execute('DESCRIBE exposure').fetchall()]
    assert {'turbine', 'mode', 'zone', 'time_inside_s', 'min_nf_inside'} <= set(cols)
    con.close()



def _rows(bags):
    return [(b.turbine, b.path.name, b.error, Path(b.duplicate_of).name if b.duplicate_of
             else '') for b in bags]


def test_every_matched_path_is_a_row(tmp_path, bag):
    """Nothing a glob matches aborts the fleet or vanishes: a path that is no bag is a row
    with its reason, a copy is a duplicate of the first path, identical bags are each a row."""
    d = tmp_path / 'T1'
    shutil.copytree(bag, d / 'day_1')
    shutil.copytree(bag, d / 'day_1_copy')
    with BagWriter(d / 'empty_0'):                 # a bag without messages, copied twice
        pass
    for i in (1, 2):
        shutil.copytree(d / 'empty_0', d / f'empty_{i}')
    os.symlink('loop.mcap', d / 'loop.mcap')       # a symlink loop the glob matches
    os.symlink('gone', d / 'latest')               # a dangling symlink
    (d / 'no_bag_here').mkdir()                    # a folder without bag files
    os.mkfifo(d / 'pipe.mcap')                     # a FIFO the glob matches
    (d / 'notes.txt').write_text('not a bag')      # no row: a glob's file that is no bag
    shutil.copytree(bag, d / 'odd')
    (d / 'odd' / 'extra.mcap').mkdir()             # inside a bag: the bag's problem, keyed
    os.mkfifo(d / 'odd' / 'fifo.mcap')             # ... without reading it (no hang)
    f = _fleet(tmp_path, f'params: {PARAMS_ABS}\nturbines:\n'
                         '  T1: {bags: [T1/*, T1/day_1]}\n'    # day_1 named twice: one row
                         '  T2: {bags: [/dev/zero, T1/missing, T1/day_1]}\n')
    bags = load_fleet(f)
    assert _rows(bags) == [
        ('T1', 'day_1', '', ''),
        ('T1', 'day_1_copy', '', 'day_1'),
        ('T1', 'empty_0', '', ''),
        ('T1', 'empty_1', '', 'empty_0'),
        ('T1', 'empty_2', '', 'empty_0'),
        ('T1', 'latest', 'a symlink that cannot be followed (No such file or directory)', ''),
        ('T1', 'loop.mcap', 'a symlink that cannot be followed (Too many levels of symbolic '
         'links)', ''),
        ('T1', 'no_bag_here', 'no .mcap or .db3 files in this directory', ''),
        ('T1', 'odd', '', ''),                 # not a copy of day_1: one member more
        ('T1', 'pipe.mcap', 'a FIFO, not a regular file (a bag is a rosbag2 directory, an '
         '.mcap or a .db3 file)', ''),
        ('T2', 'zero', 'a character device, not a regular file (a bag is a rosbag2 directory,'
         ' an .mcap or a .db3 file)', ''),
        ('T2', 'missing', 'no such bag (a rosbag2 directory, an .mcap or a .db3 file)', ''),
        ('T2', 'day_1', '', ''),               # another turbine: its own key
    ]
    keys = [b.key for b in bags]
    assert keys[0] == keys[1] != keys[2] == keys[3] == keys[4] != keys[-1]
    assert all(b.key == '' for b in bags if b.error)


def _drop_dac(cmd):
    """``cmd`` without the capabilities that let root read what its mode forbids."""
    if os.geteuid() != 0:
        return cmd
    if shutil.which('setpriv') is None:
        pytest.skip('running as root without setpriv: permissions cannot be tested')
    caps = '-dac_override,-dac_read_search'
    return ['setpriv', f'--bounding-set={caps}', f'--inh-caps={caps}', '--'] + cmd


def test_unreadable_folders_and_files_are_rows_not_tracebacks(tmp_path, bag):
    """A glob over a folder that cannot be listed, a bag folder that cannot be listed and a
    bag whose .mcap cannot be read: each a row (the last keyed, its replay says why)."""
    d = tmp_path / 'T1'
    shutil.copytree(bag, d / 'day_1')
    shutil.copytree(bag, d / 'locked')
    shutil.copytree(bag, d / 'noperm')
    shutil.copytree(bag, tmp_path / 'shut' / 'day_9')
    for f in (d / 'noperm').glob('*.mcap'):
        f.chmod(0)
    (d / 'locked').chmod(0)
    (tmp_path / 'shut').chmod(0)
    f = _fleet(tmp_path, f'params: {PARAMS_ABS}\nturbines:\n'
                         '  T1: {bags: [T1/*, shut/*]}\n')
    code = ('import sys\nfrom gear_modal_ros.io.fleet_store import load_fleet\n'
            'for b in load_fleet(sys.argv[1]):\n'
            '    print(b.path.name, bool(b.key), b.error, sep="|")\n')
    try:
        r = subprocess.run(_drop_dac([sys.executable, '-c', code, str(f)]),
                           capture_output=True, text=True, timeout=120,
                           env=dict(os.environ, PYTHONPATH=str(PARAMS_ABS.parents[1])))
    finally:
        (d / 'locked').chmod(0o755)
        (tmp_path / 'shut').chmod(0o755)
    assert r.returncode == 0 and 'Traceback' not in r.stderr, r.stderr
    assert r.stdout.splitlines() == [
        'day_1|True|',
        'locked|False|cannot be read (Permission denied)',
        'noperm|True|',
        "shut|False|cannot be looked into for 'shut/*' (Permission denied): the bags in it, if "
        'any, are not known',
    ]
