"""Fleet files (errors that name the entry), result keys, and the DuckDB views."""
import shutil
from pathlib import Path

import duckdb
import pytest

from gear_modal_ros.errors import GearModalError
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
    ('params: P\nturbines: {T1: {bags: [missing]}}', 'bag'),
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

