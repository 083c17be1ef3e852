"""Rerun logger: the default blueprint (views and what each holds), the static Campbell diagram,
zone tables and mode shapes, the temporal entities, rate limits, rotation into parts of one
recording.

The recordings are read back with ``rerun.chunk.RrdReader`` (recording and blueprint stores)
and checked with the rerun CLI (``rrd verify``). The zone map is a stand-in with the fields the
logger reads (a real map needs a sweep of seconds); its zones include a kind the logger has no
colour for, which must show up by its name.
"""
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from gear_modal_ros.core.continuation import ContinuationTracker
from gear_modal_ros.io.rerun import CampbellAxes, RerunLogger
from gear_modal_ros.monitor.levels import START, Level
from gear_modal_ros.monitor.zone_data import Zone

RERUN = Path(sys.executable).parent / 'rerun'
T0 = 1_700_000_000 * 10**9
MODES = [3, 5, 7]


@pytest.fixture(scope='module')
def sweep(paper_reduction):
    return ContinuationTracker(paper_reduction, 3).sweep(np.linspace(400.0, 1500.0, 12))


@pytest.fixture(scope='module')
def bases(paper_reduction):
    tr = ContinuationTracker(paper_reduction, 3)
    return [tr.update(om) for om in np.linspace(900.0, 910.0, 5)]


def _zone(kind, mode, k, lo, hi, cause, nf_min=float('nan')):
    hz = {3: 399.0, 5: 585.0, 7: 3216.0}[mode]
    return Zone(kind, mode, k, lo, hi, 0.5 * (lo + hi), cause, nf_min=nf_min, mode_hz=hz)


@pytest.fixture(scope='module')
def zone_map(sweep):
    zones = [_zone('parametric', 7, 1, 410.0, 440.0, 'harmonic +1 of w7: parametric '
                   'modulation, no family coincidence', 0.2),
             _zone('parametric', 3, 2, 584.3, 586.3, 'w3 + 2 Omega = w5 (combination, '
                   'difference type)', 0.82),
             _zone('forced', 3, 3, 818.2, 851.4, '3 x mesh = 399 Hz mode (forced)'),
             _zone('principal region', 5, 2, 1160.0, 1180.0, '2 w5 = 2 Omega (principal '
                   'parametric), margin 0.4')]
    settings = SimpleNamespace(nf_warn=1.0, zone_k_forced=3, harmonics=3)
    return SimpleNamespace(zones=zones, settings=settings, omega_range=(400.0, 1500.0),
                           omega_rad_s=sweep.omega_rad_s, eigenvalues=sweep.eigenvalues,
                           reference_hz=sweep.reference_hz, modes=MODES)


def _change(label, old, new, message):
    return SimpleNamespace(label=label, old=old, new=new, message=message)


def _record(path, zone_map, bases, seconds=6.0, rotate_s=0.0):
    """A short run: the static content at open, then 20 Hz Omega, 10 Hz bases, changes."""
    log = RerunLogger(path, MODES, rotate_s=rotate_s, nf_error=0.3)
    log.log_zones(zone_map, 0.1005, monitored_range_rad_s=(500.0, 1500.0))
    log.log_mode_shapes(bases[0], ['J1', 'J2', 'J3', 'J4'])
    for i in range(int(seconds * 20)):
        t = T0 + i * 50_000_000
        log.log_omega(t, 900.0 + i * 0.02)
        if i % 2 == 0:
            log.log_basis(t, bases[(i // 2) % len(bases)])
        if i == 0:
            log.log_changes(t, [_change('mode 3 (399 Hz)', START, Level.OK, 'ok')])
        if i == 40:
            log.log_changes(t, [_change('mode 3 (399 Hz)', Level.OK, Level.STALE,
                                        'no valid speed for 2.2 s')])
            log.log_text(t, 'mode 7 (3216 Hz): entered harmonic +1 of w7', informational=True)
            log.log_text(t, 'mode 3 (399 Hz): entered 3 x mesh = 399 Hz mode (forced)')
    log.close()
    return log


def _read(path):
    """(entity -> list of (column -> values), blueprint views [(class, name, origin, query)],
    timelines per entity) of one .rrd."""
    from rerun.chunk import RrdReader
    reader = RrdReader(path)
    rows, timelines = {}, {}
    for chunk in reader.stream(store=reader.recordings()[0]).to_chunks():
        ent = str(chunk.entity_path)
        rb = chunk.to_record_batch()
        cols = {f.name: rb.column(i) for i, f in enumerate(rb.schema)
                if 'time' not in str(f.type) and f.name != 'rerun.controls.RowId'}
        rows.setdefault(ent, []).append({k: v.to_pylist() for k, v in cols.items()})
        timelines.setdefault(ent, set()).update(chunk.timeline_names)
    views, queries = {}, {}
    for chunk in reader.stream(store=reader.blueprints()[-1]).to_chunks():
        ent = str(chunk.entity_path)
        rb = chunk.to_record_batch()
        cols = {f.name: rb.column(i).to_pylist() for i, f in enumerate(rb.schema)
                if 'time' not in str(f.type)}
        if 'ViewBlueprint:class_identifier' in cols:
            views[ent] = (cols['ViewBlueprint:class_identifier'][0][0],
                          cols['ViewBlueprint:display_name'][0][0],
                          cols['ViewBlueprint:space_origin'][0][0])
        if 'ViewContents:query' in cols:
            queries[ent.rsplit('/', 1)[0]] = cols['ViewContents:query'][0]
    return rows, [(*v, queries.get(k, [])) for k, v in views.items()], timelines


def _values(rows, entity, column):
    """Every value of ``column`` in the chunks of ``entity``, flattened one level."""
    out = []
    for r in rows.get(entity, []):
        for cell in r.get(column, []):
            out.extend(cell or [])
    return out


@pytest.fixture(scope='module')
def run(tmp_path_factory, zone_map, bases):
    path = tmp_path_factory.mktemp('rr') / 'run.rrd'
    _record(path, zone_map, bases)
    return _read(path)


def test_default_blueprint_has_every_view_with_its_contents(run):
    _, views, _ = run
    by = {(cls, origin): (name, query) for cls, name, origin, query in views}
    for key in [('2D', '/campbell'), ('2D', '/mode_shapes'), ('TimeSeries', '/speed'),
                ('StateTimeline', '/levels'), ('TextDocument', '/zones/monitored'),
                ('TextDocument', '/zones/informational'), ('TextLog', '/warnings'),
                ('TextLog', '/events/informational')]:
        assert key in by, (key, sorted(by))
    nf = [q for cls, _, origin, q in views if cls == 'TimeSeries' and origin == '/nf']
    assert ['/nf/worst', '/nf/thresholds'] in nf                 # the overview tab
    assert all(['/nf/mode_%d' % j, '/nf/thresholds'] in nf for j in MODES)   # a tab a mode
    assert 'mesh frequency' in by[('2D', '/campbell')][0]


def test_every_view_has_data_from_the_first_seconds(run):
    rows, views, _ = run
    for cls, name, origin, query in views:
        prefixes = [q.replace('$origin', origin).rstrip('*').rstrip('/') for q in query]
        assert any(e == p or e.startswith(p + '/') for e in rows for p in prefixes), name


def test_campbell_diagram_against_mesh_frequency(run, zone_map):
    rows, _, timelines = run
    ax = CampbellAxes.for_zone_map(zone_map, MODES, 0.1005)
    # mode lines: one strip per monitored mode over the sweep's Omega, at its frequency
    strips = _values(rows, '/campbell/modes', 'LineStrips2D:strips')
    assert len(strips) == len(MODES)
    f3 = np.abs(zone_map.eigenvalues[:, 2].imag) / (2 * np.pi)
    np.testing.assert_allclose(np.array(strips[0]), ax.xy(zone_map.omega_rad_s, f3), rtol=1e-5)
    assert _values(rows, '/campbell/mesh_orders', 'LineStrips2D:labels') == [
        '1 x mesh', '2 x mesh', '3 x mesh']
    labels = _values(rows, '/campbell/axes/labels', 'Points2D:labels')
    assert any('mesh frequency Omega [rad/s]' in t for t in labels)
    assert '1000 Hz' in labels and 'rpm' in labels
    assert f'{1000 * 0.1005:.1f}' in labels                     # wheel-shaft rpm row
    # monitored zones labelled by kind (a new kind by its name), informational ones grey
    assert _values(rows, '/campbell/zones/monitored', 'Points2D:labels') == [
        'm3 k+2', 'm3 k+3', 'm5 k+2']
    kinds = _values(rows, '/campbell/zones/monitored', 'Points2D:colors')
    assert len(set(kinds)) == 3                          # a colour a kind, named in the legend
    assert len(_values(rows, '/campbell/zones/informational', 'Boxes2D:half_sizes')) == 1
    assert 'zone: principal region' in _values(rows, '/campbell/legend', 'Points2D:labels')
    # the operating point moves with the time: at most every NOW_PERIOD_S of log time
    assert 'time' in timelines['/campbell/now']
    n_now = len(_values(rows, '/campbell/now', 'Points2D:positions'))
    # every NOW_PERIOD_S over 6 s, and again at each of the 2 level changes (the colours)
    assert n_now == len(MODES) * (6.0 / RerunLogger.NOW_PERIOD_S + 2)
    assert not timelines['/campbell/modes'] - {'log_time'}        # static


def test_zone_tables_split_monitored_and_informational(run):
    rows, _, _ = run
    mon = _values(rows, '/zones/monitored', 'TextDocument:text')[0]
    info = _values(rows, '/zones/informational', 'TextDocument:text')[0]
    assert '| mode | kind | Omega [rad/s] | shaft [rpm] | NF min | cause |' in mon
    assert 'w3 + 2 Omega = w5 (combination, difference type)' in mon
    assert 'principal region' in mon and 'harmonic +1 of w7' not in mon
    assert 'harmonic +1 of w7' in info and '410.0..440.0' in info


def test_nf_in_log10_with_thresholds_and_levels_by_name(run):
    rows, _, _ = run
    thr = _values(rows, '/nf/thresholds', 'Scalars:scalars')
    np.testing.assert_allclose(thr[:2], [0.0, np.log10(0.3)])
    worst = np.array(_values(rows, '/nf/worst', 'Scalars:scalars')).reshape(-1, len(MODES))
    per_k = np.array(_values(rows, '/nf/mode_3', 'Scalars:scalars')).reshape(-1, 6)
    np.testing.assert_allclose(worst[:, 0], per_k.min(axis=1))
    assert np.all(np.abs(per_k) <= 3.0)                          # log10 of the clipped NF
    assert _values(rows, '/levels/mode_3', 'StateChange:state') == ['OK', 'STALE']
    levels = _values(rows, '/warnings', 'TextLog:level')
    text = _values(rows, '/warnings', 'TextLog:text')
    assert levels == ['STALE', 'INFO']                            # STALE by its name
    assert text[0].startswith('+0:00:02.00  mode 3 (399 Hz): OK -> STALE')
    assert _values(rows, '/events/informational', 'TextLog:text') == [
        '+0:00:02.00  mode 7 (3216 Hz): entered harmonic +1 of w7']
    speed = np.array(_values(rows, '/speed', 'Scalars:scalars')).reshape(-1, 2)
    np.testing.assert_allclose(speed[:, 1], speed[:, 0] * 0.1005)


def test_mode_shapes_one_per_mode_with_dof_names(run):
    rows, _, _ = run
    assert _values(rows, '/mode_shapes/dofs', 'Points2D:labels') == ['J1', 'J2', 'J3', 'J4']
    for j in MODES:
        strips = _values(rows, f'/mode_shapes/mode_{j}', 'LineStrips2D:strips')
        assert len(strips) == 4 and all(len(s) == 4 for s in strips[:3])   # mean, band, zero
        assert _values(rows, f'/mode_shapes/mode_{j}/label', 'Points2D:labels')[0].startswith(
            f'mode {j} (')


def test_rotation_gives_verified_parts_of_one_recording(tmp_path, zone_map, bases):
    log = _record(tmp_path / 'run.rrd', zone_map, bases, seconds=25.0, rotate_s=10.0)
    assert [p.name for p in log.paths] == ['run.rrd', 'run.1.rrd', 'run.2.rrd']
    ids = set()
    for p in log.paths:
        r = subprocess.run([str(RERUN), 'rrd', 'verify', str(p)], capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 0, (p, r.stderr)
        rows, views, _ = _read(p)
        for ent in ('/campbell/modes', '/campbell/zones/monitored', '/zones/monitored',
                    '/mode_shapes/mode_3', '/nf/mode_3', '/speed', '/campbell/now'):
            assert ent in rows, (p, ent)                 # static content in every part
        assert any(origin == '/campbell' for _, _, origin, _ in views)
        from rerun.chunk import RrdReader
        ids.add(RrdReader(p).recordings()[0].recording_id)
    assert ids == {log.recording_id}                     # every part: the same recording id


def test_mesh_frequency_is_rate_limited_in_log_time(tmp_path):
    log = RerunLogger(tmp_path / 'r.rrd', [3], rotate_s=0.0)
    kept = 0
    for i in range(1000):                        # 1 s at 1 kHz
        before = log.rates.last_ns.get('omega')
        log.log_omega(T0 + i * 1_000_000, 900.0)
        kept += log.rates.last_ns.get('omega') != before
    log.close()
    assert kept == 10                            # 10 Hz of log time
    assert log.paths == [tmp_path / 'r.rrd']


def test_live_parts_are_written_without_footer_and_finished_at_close(tmp_path, zone_map,
                                                                      bases):
    """The live logger keeps no chunk manifest in memory (no footer while a part is open:
    the SDK's manifest grows with every chunk); closing a part compacts it and adds the
    footer; a replay's logger writes the footer itself. A part left footerless still loads."""
    from gear_modal_ros.io.rerun import finish_part
    log = _record(tmp_path / 'live.rrd', zone_map, bases, seconds=25.0, rotate_s=10.0)
    assert not log.write_footer and log.finish_error == ''
    for p in log.paths:                                   # every part finished, none pending
        r = subprocess.run([str(RERUN), 'rrd', 'verify', str(p)], capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 0, (p, r.stderr)
    assert not list(tmp_path.glob('*.finishing'))
    assert RerunLogger(tmp_path / 'replay.rrd', MODES, flush_timeout_s=5.0).write_footer
    raw = RerunLogger(tmp_path / 'raw.rrd', MODES)
    raw.log_omega(T0, 900.0)
    raw.rec.flush()
    raw.rec.disconnect()                                  # closed without finishing (killed)
    r = subprocess.run([str(RERUN), 'rrd', 'verify', str(tmp_path / 'raw.rrd')],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and 'footer' in r.stderr.lower()
    r = subprocess.run([str(RERUN), 'rrd', 'verify', '--check-footers', 'false',
                        str(tmp_path / 'raw.rrd')], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert finish_part(tmp_path / 'raw.rrd', 60.0) == ''
    assert finish_part(tmp_path / 'missing.rrd', 60.0).startswith('missing.rrd left without')
