"""colcon build (colcon-core + colcon-ros from PyPI) installs the package the ROS way, and the
installed console scripts run from their install space in an unrelated folder."""
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT

PY = f'python{sys.version_info.major}.{sys.version_info.minor}'


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    """``colcon build`` of a copy of the package; returns its install prefix."""
    ws = tmp_path_factory.mktemp('colcon') / 'ws'
    src = ws / 'src' / 'gear_modal_ros'
    src.mkdir(parents=True)
    for name in ('package.xml', 'setup.py', 'setup.cfg', 'README.md'):
        shutil.copy(ROOT / name, src / name)
    for d in ('resource', 'gear_modal_ros', 'config', 'launch'):
        if (ROOT / d).is_dir():
            shutil.copytree(ROOT / d, src / d, ignore=shutil.ignore_patterns('__pycache__'))
    bindir = Path(sys.executable).parent
    env = dict(os.environ, PATH=f'{bindir}{os.pathsep}{os.environ.get("PATH", "")}')
    r = subprocess.run([str(bindir / 'colcon'), 'build', '--base-paths', 'src'], cwd=ws,
                       env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    return ws / 'install' / 'gear_modal_ros'


def sourced_env(inst: Path) -> dict:
    """What sourcing the install space sets: the package's site-packages and its prefix."""
    site = inst / 'lib' / PY / 'site-packages'
    return dict(os.environ, PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(inst),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                ROS_DOMAIN_ID=str((os.getpid() + 53) % 90 + 5), PYTHONUNBUFFERED='1')


def test_colcon_build_installs_executable_index_and_config(install):
    inst = install
    exe = inst / 'lib' / 'gear_modal_ros' / 'gear_modal_monitor'
    assert exe.is_file() and os.access(exe, os.X_OK)
    assert (inst / 'lib' / 'gear_modal_ros' / 'gear-modal').is_file()
    assert (inst / 'share' / 'ament_index' / 'resource_index' / 'packages' /
            'gear_modal_ros').is_file()
    assert (inst / 'share' / 'gear_modal_ros' / 'package.xml').is_file()
    for cfg in ('paper_case.yaml', 'monitor.yaml', 'prediction.yaml',
                'diagnostics_aggregator.yaml'):
        assert (inst / 'share' / 'gear_modal_ros' / 'config' / cfg).is_file()
    assert (inst / 'share' / 'gear_modal_ros' / 'launch' / 'gear_modal_monitor.launch.py').is_file()


def test_installed_package_finds_its_share_from_any_folder(install, tmp_path):
    env = sourced_env(install)
    code = ('import gear_modal_ros, gear_modal_ros.io.resources as r; '
            'print(gear_modal_ros.__file__); print(r.default_model_path())')
    out = subprocess.run([sys.executable, '-c', code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    assert out[0].startswith(str(install))                 # the installed copy, not the source
    assert Path(out[1]) == install / 'share' / 'gear_modal_ros' / 'config' / 'paper_case.yaml'
    # without the ament index too: found beside the installed package
    env.pop('AMENT_PREFIX_PATH')
    out = subprocess.run([sys.executable, '-c', code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    assert Path(out[1]) == install / 'share' / 'gear_modal_ros' / 'config' / 'paper_case.yaml'


def test_installed_gear_modal_zones_runs_elsewhere(install, tmp_path):
    exe = install / 'lib' / 'gear_modal_ros' / 'gear-modal'
    r = subprocess.run([str(exe), 'zones', '--harmonics', '3', '--range', '540:640',
                        '--cache-dir', str(tmp_path / 'cache'), '--no-progress'],
                       cwd=tmp_path, env=sourced_env(install), capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert 'w3 + 2 Omega = w5' in r.stdout


def test_installed_monitor_node_publishes_diagnostics_elsewhere(install, tmp_path):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    env = sourced_env(install)
    os.environ['ROS_DOMAIN_ID'] = env['ROS_DOMAIN_ID']
    exe = install / 'lib' / 'gear_modal_ros' / 'gear_modal_monitor'
    log = open(tmp_path / 'node.log', 'w')
    proc = subprocess.Popen([str(exe), '--ros-args', '-p', 'harmonics:=3',
                             '-p', 'zone_min_rad_s:=500.0', '-p', 'zone_max_rad_s:=700.0',
                             '-p', f'zone_cache_dir:={tmp_path / "cache"}',
                             '-p', f'output_dir:={tmp_path / "out"}'],
                            cwd=tmp_path, env=env, stdout=log, stderr=subprocess.STDOUT)
    rclpy.init()
    node = rclpy.create_node('gm_colcon_probe')
    got = []

    def on_diag(msg):
        if any(': mode ' in s.name for s in msg.status):
            got.append(msg)             # a mode evaluation (STALE: no speed input here)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag,
                             QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    try:
        t0 = time.monotonic()
        while not got and time.monotonic() - t0 < 120 and proc.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.2)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        proc.terminate()
        proc.wait(timeout=30)
        log.close()
    text = (tmp_path / 'node.log').read_text()
    assert got, text
    names = {s.name for s in got[0].status}
    assert 'gear_modal_monitor: overall' in names, names
    assert 'gear_modal_monitor: mode 3 (399 Hz)' in names, names   # the paper case, found
    assert f'logging to {tmp_path / "out"}' in text
