"""gear-modal command line: outputs, figures, clear errors (no tracebacks) for user mistakes."""
import csv
import subprocess
import sys

import numpy as np
import pytest

from conftest import PAPER_CASE, ROOT


def run(*args, cwd=None):
    return subprocess.run([sys.executable, '-m', 'gear_modal_ros', *args],
                          capture_output=True, text=True, cwd=cwd or ROOT, timeout=300)


def test_sweep_writes_csv_npz_and_figures(tmp_path):
    out = tmp_path / 'sw'
    r = run('sweep', '--model', str(PAPER_CASE), '--harmonics', '3', '--omega', '500:700:20',
            '--out', str(out), '--plot', str(tmp_path / 'plots'), '--no-progress')
    assert r.returncode == 0, r.stderr
    data = np.load(out.with_suffix('.npz'))
    assert data['eigenvalues'].shape == (11, 8) and data['nf'].shape == (11, 8, 7)
    np.testing.assert_allclose(data['omega_rad_s'], np.arange(500, 701, 20))
    rows = list(csv.DictReader(open(out.with_suffix('.csv'))))
    assert len(rows) == 11 * 8
    r3 = [r for r in rows if r['mode'] == '3']
    f = np.array([float(r['frequency_hz']) for r in r3])
    np.testing.assert_allclose(f, data['frequency_hz'][:, 2], rtol=1e-8)
    nf = np.array([float(r['nf_k+2']) for r in r3])
    np.testing.assert_allclose(nf, data['nf'][:, 2, 5], rtol=1e-5)
    assert abs(f - 399).max() < 5
    assert 'w3 + 2 Omega = w5' in r.stdout
    for name in ('campbell', 'nf_map', 'mode_shapes', 'hill_spectrum', 'quasi_static',
                 'fundamental_change'):
        png = tmp_path / 'plots' / f'{name}_paper_case.png'     # the model file in the name
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 10_000


def test_drivetrain_sweep_is_one_sweep_per_stage_at_its_own_omega(tmp_path):
    """A drivetrain: OUT_<stage>.npz per stage, each over Omega_s = scale_s Omega."""
    out = tmp_path / 'grc'
    r = run('sweep', '--model', str(ROOT / 'config' / 'grc750_drivetrain.yaml'), '-n', '2',
            '--omega', '100:110:5', '--out', str(out), '--no-progress')
    assert r.returncode == 0, r.stderr
    for st, scale in (('planetary', 1.0), ('intermediate', 4.733044), ('high_speed', 18.10904)):
        data = np.load(tmp_path / f'grc_{st}.npz')
        np.testing.assert_allclose(data['omega_rad_s'], scale * np.array([100.0, 105.0, 110.0]),
                                   rtol=1e-6)
        assert f'== {st}: Omega_s' in r.stdout


@pytest.mark.parametrize('args, expect', [
    (['sweep', '--omega', '100:50:5'], 'STEP must be non-zero and point from START to STOP'),
    (['sweep', '--omega', '1:2'], 'expected START:STOP:STEP'),
    (['sweep', '--omega', '0:10:1'], 'must be positive'),
    (['sweep', '--model', 'nowhere.yaml'], 'nowhere.yaml: model file not found'),
])
def test_user_mistakes_give_clear_errors(args, expect, tmp_path):
    r = run(*args, '--out', str(tmp_path / 'x'), '--no-progress')
    assert r.returncode == 2
    assert expect in r.stderr
    assert 'Traceback' not in r.stderr


def test_bad_model_file_message(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(PAPER_CASE.read_text().replace('inertia_kg_m2: 55.28', 'inertia_kg_m2: 0'))
    r = run('sweep', '--model', str(bad), '--omega', '500:510:5', '--out', str(tmp_path / 'x'))
    assert r.returncode == 2
    assert 'bad.yaml: dofs[1].inertia_kg_m2: = 0.0: must be positive' in r.stderr
    assert 'Traceback' not in r.stderr


def test_bad_harmonics_is_argparse_error():
    r = run('sweep', '--harmonics', 'many')
    assert r.returncode == 2 and "'many' is not an integer" in r.stderr


def test_help_explains():
    r = run('--help')
    assert r.returncode == 0 and 'sweep' in r.stdout and 'validate' in r.stdout
    r = run('sweep', '--help')
    assert 'START:STOP:STEP' in r.stdout and 'NF' in r.stdout


def test_default_model_found_from_other_directory(tmp_path):
    r = run('sweep', '--harmonics', '1', '--omega', '600:610:10', '--out', str(tmp_path / 'd'),
            '--no-progress', cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert 'Pedersen' in r.stdout


def test_core_imports_no_ros():
    code = ('import sys, gear_modal_ros.model.loader, gear_modal_ros.core.continuation, '
            'gear_modal_ros.core.response, gear_modal_ros.core.floquet, '
            'gear_modal_ros.app.validation, gear_modal_ros.core.quasistatic, '
            'gear_modal_ros.io.sweep_files, gear_modal_ros.monitor.session, '
            'gear_modal_ros.io.builds; '
            'bad = [m for m in sys.modules if m.split(".")[0] in ("rclpy", "rosidl_runtime_py", '
            '"std_msgs", "diagnostic_msgs")]; print(bad); sys.exit(1 if bad else 0)')
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


def test_zones_table_json_and_cache(tmp_path):
    import json
    args = ('zones', '--harmonics', '3', '--range', '540:640', '--step', '2',
            '--cache-dir', str(tmp_path), '--no-progress')
    r = run(*args)
    assert r.returncode == 0, r.stderr
    assert 'w3 + 2 Omega = w5 (combination, difference type)' in r.stdout
    assert '(from cache)' not in r.stdout
    r2 = run(*args)
    assert '(from cache)' in r2.stdout
    j = json.loads(run(*args, '--json').stdout)
    z = [z for z in j['zones'] if z['kind'] == 'parametric' and z['mode'] == 3]
    assert len(z) == 1 and 560 < z[0]['omega_worst_rad_s'] < 610
    assert z[0]['label'] == 'mode 3 (399 Hz)'


def test_zones_bad_settings_file(tmp_path):
    p = tmp_path / 's.yaml'
    p.write_text('zones:\n  harmonix: 4\n')
    r = run('zones', '--settings', str(p), '--no-progress', '--cache-dir', str(tmp_path))
    assert r.returncode == 2 and 'zones.harmonix: unknown key' in r.stderr
    assert 'Traceback' not in r.stderr


SMALL_DRIVETRAIN = '''\
name: small two-stage drivetrain
dofs:
  - {name: rotor, inertia_kg_m2: 10.0}
  - {name: w1, inertia_kg_m2: 2.0}
  - {name: p1, inertia_kg_m2: 0.2}
  - {name: w2, inertia_kg_m2: 0.5}
  - {name: p2, inertia_kg_m2: 0.05}
  - {name: gen, inertia_kg_m2: 1.0}
shafts:
  - {name: s0, between: [rotor, w1], stiffness_N_m_per_rad: 1.0e7}
  - {name: s1, between: [p1, w2], stiffness_N_m_per_rad: 2.0e6}
  - {name: s2, between: [p2, gen], stiffness_N_m_per_rad: 5.0e5}
meshes:
  - name: first
    stage: one
    wheel: {dof: w1, teeth: 60, base_radius_m: 0.15}
    pinion: {dof: p1, teeth: 20, base_radius_m: 0.05}
    stiffness: {kind: rectangular, contact_ratio: 1.6, high_N_per_m: 6.0e8, low_N_per_m: 4.0e8}
  - name: second
    stage: two
    wheel: {dof: w2, teeth: 50, base_radius_m: 0.1}
    pinion: {dof: p2, teeth: 25, base_radius_m: 0.05}
    stiffness: {kind: rectangular, contact_ratio: 1.5, high_N_per_m: 3.0e8, low_N_per_m: 2.0e8}
damping: {kind: stiffness_proportional, beta_s: 2.0e-6}
input: {dof: rotor, nominal_rad_s: 20.0, range_rad_s: [10.0, 30.0]}
'''


def test_zones_json_stdout_is_only_json_progress_on_stderr(tmp_path):
    """A drivetrain's stages are built side by side, a 'zone map: <stage> done' line each:
    on stderr, so the whole stdout is the JSON (cold, then from the cache). Also the one-stage
    path with its progress bar (the only other --json of the CLI)."""
    import json
    model = tmp_path / 'dt.yaml'
    model.write_text(SMALL_DRIVETRAIN)
    args = ('zones', '--model', str(model), '--json', '--harmonics', '2', '--k-max', '2',
            '--range', '600:800', '--step', '25', '--cache-dir', str(tmp_path / 'cache'))
    cold = run(*args)
    assert cold.returncode == 0, cold.stderr
    j = json.loads(cold.stdout)
    assert j['settings']['zone_min_rad_s'] == pytest.approx(600) and j['zones']
    for stage in ('one', 'two'):
        assert f'zone map: {stage} stage done' in cold.stderr
    warm = run(*args)
    assert warm.returncode == 0 and json.loads(warm.stdout) == j
    assert 'zone map:' not in warm.stderr                 # from the cache: nothing built
    one = run('zones', '--json', '--harmonics', '3', '--range', '540:560', '--step', '5',
              '--cache-dir', str(tmp_path / 'cache'))
    assert one.returncode == 0, one.stderr
    assert json.loads(one.stdout)['settings']['zone_max_rad_s'] == pytest.approx(560)
