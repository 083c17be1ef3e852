"""Benchmarks (``make bench``): timings and ratios measured side by side in one run.

1. per-Omega update on the paper case at n = 5, 10, 18, 30: incremental (tracked step) vs the
   dense solve (numpy eig of the hyper-matrix, the paper's method) vs scipy shift-invert
   (``eigs`` with sigma at each predicted eigenvalue);
2. full sweep 10 -> 1500 rad/s in 1 rad/s steps at n = 18, incremental vs the dense tracker on
   every point (``--quick``: every 50th, scaled), with the agreement at every compared step;
3. growth with size: torsional chains N = 4, 10, 20, 40 DOFs at n = 10, with N/4 meshes and
   with two meshes;
4. node end-to-end: 100 Hz speed input for ``--node-seconds`` (60), latency from the sample's
   arrival at the node (diagnostics header stamp) to the diagnostics' arrival back at the
   publisher (median, p99), and the node's CPU use;
5. node during background rebuilds: two settings changes that need a new zone map at 20 Hz
   input; the rebuild time, the largest gap of /diagnostics and of the recorded input;
6. replay throughput of a 10 min, 100 Hz bag, both trend estimators (``fleet_bench.py``);
7. fleet throughput on a local Ray with 1 and 2 workers (``fleet_bench.py``);
8. the GRC 750 kW drivetrain (three stages, per-stage analysis): the cold zone-map build,
   the per-stage update dense vs incremental at rated speed, and the node end-to-end at
   100 Hz rotor-speed input (latency median and p99).

Timings are wall-clock minima/medians on this machine; tests never assert them.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from gear_modal_ros.core.continuation import ContinuationTracker  # noqa: E402
from gear_modal_ros.model.generators import torsional_chain  # noqa: E402
from gear_modal_ros.core.hill import hyper_matrix  # noqa: E402
from gear_modal_ros.model.loader import load_model  # noqa: E402
from fleet_bench import fleet_throughput, replay_throughput  # noqa: E402


def timed(fn, repeat=5):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts), float(np.median(ts))


def incremental_step_time(red, n, omega, steps=60, dw=0.25):
    """Mean wall time of one tracked update (eigenvalues, eigenvectors, left vectors,
    d lambda / d Omega and NF all computed), after a dense anchor at ``omega``."""
    tr = ContinuationTracker(red, n)
    tr.update(omega)
    tr.update(omega + 1e-3)                # first incremental step loads the compiled kernels
    ws = omega + dw * np.arange(1, steps + 1)
    lus0 = tr.structured.factorisations if tr.structured is not None else 0
    inc0 = tr.stats['incremental'] + tr.stats['incremental (contested)']
    t = time.perf_counter()
    for w in ws:
        b = tr.update(w)
        b.nf, b.derivative                  # noqa: B018 (part of the update's product)
    dt = (time.perf_counter() - t) / steps
    inc = tr.stats['incremental'] + tr.stats['incremental (contested)'] - inc0
    lus = ((tr.structured.factorisations - lus0) / steps) if tr.structured is not None else 0
    return dt, inc, steps, tr, lus


def per_omega(red):
    print('1. per-Omega update, paper case (elastic state size 6), Omega ~ 1357.6 rad/s')
    print(f'{"n":>4} {"size":>5} {"dense numpy eig":>16} {"shift-invert eigs":>18} '
          f'{"incremental":>12} {"dense/incr":>11} {"eigs/incr":>10}')
    rows = []
    for n in (5, 10, 18, 30):
        ah = red.state_harmonics(2 * n)
        A = hyper_matrix(ah, n, 1357.6)
        t_dense, _ = timed(lambda: np.linalg.eig(A), 5)
        t_inc, inc, steps, tr, lus = incremental_step_time(red, n, 1357.6)
        lam = tr.basis.eigenvalues[tr.basis.elastic_modes][tr._pos]
        As = sp.csc_matrix(A)

        def si():
            for s in lam:
                spla.eigs(As, k=1, sigma=s + 1e-3, which='LM')
        t_si, _ = timed(si, 3)
        rows.append((n, t_dense, t_si, t_inc))
        print(f'{n:4d} {A.shape[0]:5d} {t_dense * 1e3:13.2f} ms {t_si * 1e3:15.2f} ms '
              f'{t_inc * 1e3:9.3f} ms {t_dense / t_inc:10.1f}x {t_si / t_inc:9.1f}x'
              f'   ({inc}/{steps} steps incremental, {lus:.1f} LUs per step)')
    return rows


def full_sweep(red, n=18, quick=False):
    om = np.arange(10.0, 1500.0 + 1e-9, 1.0)
    tr = ContinuationTracker(red, n)
    tr.update(5.0)                            # load the compiled kernels outside the timing
    tr = ContinuationTracker(red, n)
    t = time.perf_counter()
    r = tr.sweep(om)
    t_inc = time.perf_counter() - t
    idx = np.arange(0, len(om), 50 if quick else 1)
    td = ContinuationTracker(red, n, incremental=False)
    t = time.perf_counter()
    d = td.sweep(om[idx])
    t_dense = (time.perf_counter() - t) / len(idx) * len(om)
    how = f'timed on {len(idx)} points, scaled' if quick else 'measured on every point'
    print(f'\n2. full sweep 10 -> 1500 rad/s, 1 rad/s steps, n = {n}: {len(om)} points')
    print(f'   incremental (measured): {t_inc:.2f} s   dense ({how}): {t_dense:.1f} s   '
          f'ratio {t_dense / t_inc:.1f}x')
    print('   paths: ' + ', '.join(f'{k} {v}' for k, v in sorted(tr.stats.items())))
    lam_rel = (np.abs(r.eigenvalues[idx] - d.eigenvalues)
               / np.maximum(np.abs(d.eigenvalues), 1)).max(axis=1)
    fin = np.isfinite(d.nf)
    same = np.array_equal(np.isfinite(r.nf[idx]), fin)
    with np.errstate(invalid='ignore'):
        nf_rel = np.where(fin, np.abs(r.nf[idx] - d.nf) / np.where(fin, d.nf, 1.0), 0.0)
    nf_rel = nf_rel.reshape(len(idx), -1).max(axis=1)
    bad = np.sum((lam_rel > 1e-8) | (nf_rel > 1e-6))
    print(f'   agreement with dense at {len(idx)} steps: eigenvalues max {lam_rel.max():.1e} '
          f'relative (at {om[idx][lam_rel.argmax()]:.0f} rad/s), NF max {nf_rel.max():.1e} '
          f'(at {om[idx][nf_rel.argmax()]:.0f} rad/s), infinite-NF pattern '
          f'{"identical" if same else "DIFFERENT"}; steps outside 1e-8 / 1e-6: {bad}')
    return t_inc, t_dense


def growth(meshes):
    label = 'N/4 meshes' if meshes is None else f'{meshes} meshes'
    print(f'\n3. growth with size, torsional chains with {label} at n = 10 (per-Omega update)')
    print(f'{"N":>4} {"meshes":>6} {"size":>6} {"dense numpy eig":>16} {"incremental":>12} '
          f'{"ratio":>8}')
    prev = None
    for N in (4, 10, 20, 40):
        M = max(1, N // 4) if meshes is None else meshes
        red = torsional_chain(N, M).system().elastic()
        n = 10
        A = hyper_matrix(red.state_harmonics(2 * n), n, 800.0)
        t_dense, _ = timed(lambda: np.linalg.eig(A), 2 if N < 40 else 1)
        t_inc, inc, steps, _, lus = incremental_step_time(red, n, 800.0, steps=20, dw=0.1)
        grow = ('' if prev is None else
                f'   growth from the row above: dense x{t_dense / prev[0]:.1f}, '
                f'incremental x{t_inc / prev[1]:.1f}')
        prev = (t_dense, t_inc)
        print(f'{N:4d} {M:6d} {A.shape[0]:6d} {t_dense * 1e3:13.1f} ms {t_inc * 1e3:9.2f} ms '
              f'{t_dense / t_inc:7.1f}x   ({inc}/{steps} incremental, {lus:.0f} LUs per step)'
              + grow)


class LiveNode:
    """The monitor node in a subprocess (loopback DDS, own domain) and a driver node."""

    def __init__(self, extra: dict, topic: str = '/bench/speed'):
        import rclpy
        import yaml
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from std_msgs.msg import Float64
        self.tmp = Path(tempfile.mkdtemp(prefix='gm_bench_'))
        params = {'gear_modal_monitor': {'ros__parameters': {
            'harmonics': 10, 'speed_topics': [topic], 'speed_types': ['std_msgs/msg/Float64'],
            'speed_units': ['rad/s'], 'speed_ratios': [1.0 / 95.0], 'speed_joint_names': [''],
            'output_dir': str(self.tmp / 'out'), 'zone_cache_dir': str(self.tmp / 'cache'),
            'rerun_enabled': True, 'mcap_enabled': True, **extra}}}
        pfile = self.tmp / 'params.yaml'
        pfile.write_text(yaml.safe_dump(params))
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                   ROS_DOMAIN_ID=str(os.getpid() % 90 + 5))
        os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})
        self.log = open(self.tmp / 'node.log', 'w')
        self.proc = subprocess.Popen([sys.executable, '-m', 'gear_modal_ros', 'monitor',
                                      '--params', str(pfile)], cwd=ROOT, env=env,
                                     stdout=self.log, stderr=subprocess.STDOUT)
        rclpy.init()
        self.rclpy, self.Float64 = rclpy, Float64
        self.node = rclpy.create_node('gm_bench_driver')
        self.diags = []                 # (arrival time.time_ns(), msg)
        self.node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda m: self.diags.append((time.time_ns(), m)),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.pub = self.node.create_publisher(Float64, topic, qos_profile_sensor_data)
        threading.Thread(target=lambda: rclpy.spin(self.node), daemon=True).start()
        t0 = time.monotonic()
        while self.pub.get_subscription_count() == 0 and time.monotonic() - t0 < 180:
            time.sleep(0.1)
        time.sleep(1.0)

    def cpu_s(self) -> float:
        with open(f'/proc/{self.proc.pid}/stat') as fh:
            f = fh.read().split(')')[1].split()
        return (int(f[11]) + int(f[12])) / os.sysconf('SC_CLK_TCK')

    def publish_for(self, seconds: float, rate_hz: float, omega, until=None) -> int:
        """Publish omega(t) at rate_hz for ``seconds`` (or until ``until()``); returns the count."""
        sent, t_start = 0, time.monotonic()
        while time.monotonic() - t_start < seconds and not (until and until()):
            self.pub.publish(self.Float64(data=float(omega(time.monotonic() - t_start))))
            sent += 1
            time.sleep(max(0.0, t_start + sent / rate_hz - time.monotonic()))
        return sent

    def set_params(self, **kw):
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter
        cli = self.node.create_client(SetParameters, '/gear_modal_monitor/set_parameters')
        cli.wait_for_service(timeout_sec=10)
        fut = cli.call_async(SetParameters.Request(parameters=[
            Parameter(k, value=v).to_parameter_msg() for k, v in kw.items()]))
        while not fut.done():
            time.sleep(0.02)
        return fut.result().results

    def close(self) -> Path:
        """Stop the node (SIGINT: bag and recording finished); returns its run directory."""
        self.node.destroy_node()
        self.rclpy.try_shutdown()
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.log.close()
        return next((self.tmp / 'out').glob('gear_modal_*'))


def node_latency(seconds: float):
    print(f'\n4. node end-to-end: 100 Hz input for {seconds:g} s (n = 10, diagnostics every '
          'sample)')
    live = LiveNode({'zone_min_rad_s': 1000.0, 'zone_max_rad_s': 1500.0,
                     'zone_step_rad_s': 2.0, 'diagnostics_period_s': 0.01})
    try:
        c0, w0 = live.cpu_s(), time.monotonic()
        live.diags.clear()
        sent = live.publish_for(seconds, 100.0, lambda t: 1250.0 + 40.0 * np.sin(0.2 * t)
                                + 2.0 * np.sin(7 * t))
        time.sleep(1.0)
        c1, w1 = live.cpu_s(), time.monotonic()
        a = np.array([(now - (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec))
                      * 1e-6 for now, m in live.diags])
        print(f'   sent {sent} samples, received {len(a)} diagnostics; latency median '
              f'{np.median(a):.2f} ms, p99 {np.percentile(a, 99):.2f} ms, max {a.max():.1f} ms; '
              f'node CPU {100 * (c1 - c0) / (w1 - w0):.0f} % of one core')
        half = len(a) // 2
        print(f'   backlog check: median latency first half {np.median(a[:half]):.2f} ms, '
              f'second half {np.median(a[half:]):.2f} ms')
    finally:
        live.close()


def node_rebuild():
    """Settings that need a new zone map, on a live node at 20 Hz input (n = 10, whole range)."""
    print('\n5. node during background rebuilds: 20 Hz input, n = 10 over 100..1500 rad/s, '
          'diagnostics every 0.5 s; nf_warn 1.0 -> 0.9, then -> 0.8')
    from rosbags.rosbag2 import Reader
    live = LiveNode({'diagnostics_period_s': 0.5})
    try:
        sent = live.publish_for(3.0, 20.0, lambda t: 620.0)
        t_mark = time.time_ns()
        done = []
        for nf in (0.9, 0.8):
            ok = live.set_params(nf_warn=nf)[0].successful
            t_req = time.monotonic()
            n_built = open(live.tmp / 'node.log').read().count('zone map rebuilt')
            sent += live.publish_for(300.0, 20.0, lambda t: 620.0, until=lambda: open(
                live.tmp / 'node.log').read().count('zone map rebuilt') > n_built)
            done.append((ok, time.monotonic() - t_req))
        sent += live.publish_for(2.0, 20.0, lambda t: 620.0)
        time.sleep(0.5)
        arrivals = np.array([t for t, _ in live.diags if t >= t_mark]) * 1e-9
    finally:
        run = live.close()
    with Reader(run / 'bag') as r:
        speed = np.array([t for c, t, _ in r.messages() if c.topic == '/bench/speed']) * 1e-9
    print('   rebuild (request -> in service): '
          + ', '.join(f'{dt:.1f} s' + ('' if ok else ' (refused)') for ok, dt in done))
    print(f'   /diagnostics during the rebuilds: {len(arrivals)} arrivals, largest gap '
          f'{np.diff(arrivals).max():.2f} s (period 0.5 s)')
    print(f'   speed messages: {sent} sent, {len(speed)} in the bag, largest gap '
          f'{np.diff(speed).max():.3f} s')


def drivetrain(seconds: float):
    """Section 8: the GRC drivetrain's zone map, per-stage updates and node latency."""
    from gear_modal_ros.core.basis import solve_basis
    from gear_modal_ros.io.zone_cache import zone_map_for
    from gear_modal_ros.monitor.settings import ZoneSettings
    model = load_model(ROOT / 'config' / 'grc750_drivetrain.yaml')
    print('\n8. GRC 750 kW drivetrain, per-stage analysis (n = 10, Omega = planetary mesh '
          'frequency)')
    with tempfile.TemporaryDirectory() as cache:
        t = time.perf_counter()
        zm, _ = zone_map_for(model, ZoneSettings(harmonics=10), cache)
        print(f'   zone map, cold (3 stages, 2 processes): {time.perf_counter() - t:.1f} s, '
              f'{len(zm.zones)} zones')
    om = model.nominal_mesh_frequency_rad_s
    tot_d = tot_i = 0.0
    for st, c in model.stage_scales().items():
        red = model.stage_model(st).system().elastic()
        t_dense, _ = timed(lambda: solve_basis(red, 10, om * c), 3)
        t_inc, inc, steps, _, lus = incremental_step_time(red, 10, om * c, steps=30,
                                                          dw=0.05 * c)
        tot_d, tot_i = tot_d + t_dense, tot_i + t_inc
        print(f'   {st:13s} Omega_s = {om * c:7.1f} rad/s  size {2 * red.n_elastic * 21:5d}  dense '
              f'{t_dense * 1e3:7.1f} ms  incremental {t_inc * 1e3:6.2f} ms  '
              f'{t_dense / t_inc:5.1f}x  ({inc}/{steps} incremental)')
    print(f'   one drivetrain update (all stages): dense {tot_d * 1e3:.1f} ms, incremental '
          f'{tot_i * 1e3:.1f} ms ({tot_d / tot_i:.1f}x)')
    two_frequency(model, om)
    live = LiveNode({'model_file': 'grc750_drivetrain.yaml', 'speed_ratios': [1.0],
                     'zone_step_rad_s': 2.0, 'monitored_min_rad_s': 49.5,
                     'monitored_max_rad_s': 257.4, 'max_mesh_frequency_rad_s': 400.0,
                     'max_accel_rad_s2': 100.0, 'omega_deadband_rad_s': 0.5,
                     'diagnostics_period_s': 0.01,
                     'cross_stage_pairs': ['intermediate:high_speed'], 'lattice_harmonics': 3})
    try:
        live.diags.clear()
        sent = live.publish_for(seconds, 100.0, lambda t: 2.0 + 0.3 * np.sin(0.1 * t)
                                + 0.01 * np.sin(7 * t))
        time.sleep(1.0)
        a = np.array([(now - (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec))
                      * 1e-6 for now, m in live.diags])
        print(f'   node with the intermediate x high-speed lattice (|k| <= 3) beside the stages, '
              f'100 Hz rotor speed for {seconds:g} s: sent {sent}, received '
              f'{len(a)} diagnostics; latency median {np.median(a):.2f} ms, p99 '
              f'{np.percentile(a, 99):.2f} ms, max {a.max():.1f} ms')
    finally:
        live.close()


def two_frequency(model, om_p: float):
    """The intermediate/high-speed pair on the lattice |k1|, |k2| <= 3 (size 980): dense,
    seeded and incremental updates at rated speed."""
    from gear_modal_ros.core.lattice import LatticeTracker, StagePair
    sc = model.stage_scales()
    c = sc['intermediate']
    pair = StagePair(model.stage_model('intermediate').system().elastic(),
                     model.stage_model('high_speed').system().elastic(), 3, 3,
                     sc['high_speed'] / c)
    om = om_p * c
    t_dense, _ = timed(lambda: LatticeTracker(pair, anchor='dense').update(om), 1)
    t_seed, _ = timed(lambda: LatticeTracker(pair).update(om), 2)
    tr = LatticeTracker(pair)
    tr.update(om)
    ts = []
    for w in om + 0.05 * c * np.arange(1, 61):
        t = time.perf_counter()
        tr.update(w)
        ts.append(time.perf_counter() - t)
    t_inc = float(np.median(ts))
    print(f'   two-frequency (intermediate x high-speed, |k1|, |k2| <= 3, size '
          f'{2 * pair.reduction1.n_elastic * len(pair.points)}): dense anchor '
          f'{t_dense * 1e3:.0f} ms, seeded anchor {t_seed * 1e3:.0f} ms, incremental '
          f'{t_inc * 1e3:.1f} ms median ({np.percentile(ts, 99) * 1e3:.1f} ms p99), '
          f'{t_dense / t_inc:.0f}x dense; paths {tr.stats}')


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--node-seconds', type=float, default=60.0)
    ap.add_argument('--skip-node', action='store_true')
    ap.add_argument('--skip-growth', action='store_true')
    ap.add_argument('--quick', action='store_true',
                    help='dense sweep on every 50th point only (scaled), not on all 1491')
    ap.add_argument('--only-node', action='store_true', help='sections 4 and 5 only')
    ap.add_argument('--only-fleet', action='store_true', help='sections 6 and 7 only')
    ap.add_argument('--only-drivetrain', action='store_true', help='section 8 only')
    args = ap.parse_args()
    if args.only_drivetrain:
        drivetrain(args.node_seconds)
        return
    if args.only_node:
        node_latency(args.node_seconds)
        node_rebuild()
        return
    if args.only_fleet:
        replay_throughput()
        fleet_throughput()
        return
    red = load_model(ROOT / 'config' / 'paper_case.yaml').system().elastic()
    per_omega(red)
    full_sweep(red, quick=args.quick)
    if not args.skip_growth:
        growth(None)
        growth(2)
    if not args.skip_node:
        node_latency(args.node_seconds)
        node_rebuild()
    replay_throughput()
    fleet_throughput()
    drivetrain(args.node_seconds)


if __name__ == '__main__':
    main()
