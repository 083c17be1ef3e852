"""Soak test (not a unit test): 1 kHz speed input for ``--minutes`` (10) into the live node.

Reports the node's RSS at start and end, the sample-to-diagnostics latency per minute (no
growth means no backlog), and reads every rotated MCAP file back (mcap reader and rosbags).
Figures go into benchmarks/RESULTS.md. ``SOAK_DUMP=lat.npy`` saves (time since start [s], latency [ms]) of
every /diagnostics message.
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
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'test'))


def rss_mib(pid):
    with open(f'/proc/{pid}/status') as fh:
        for line in fh:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    return float('nan')


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--minutes', type=float, default=10.0)
    ap.add_argument('--rate', type=float, default=1000.0)
    ap.add_argument('--no-rerun', action='store_true', help='node without the Rerun log')
    ap.add_argument('--rerun-rotate-s', type=float, default=3600.0,
                    help='the node\'s rerun_rotate_s (a new .rrd part every so many seconds)')
    args = ap.parse_args()
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from std_msgs.msg import Float64
    tmp = Path(tempfile.mkdtemp(prefix='gm_soak_'))
    p = {'gear_modal_monitor': {'ros__parameters': {
        'harmonics': 10, 'speed_topics': ['/soak/speed'], 'speed_types': ['std_msgs/msg/Float64'],
        'speed_units': ['rad/s'], 'speed_ratios': [1.0 / 95.0], 'speed_joint_names': [''],
        'zone_min_rad_s': 500.0, 'zone_max_rad_s': 1500.0, 'output_dir': str(tmp / 'out'),
        'zone_cache_dir': str(tmp / 'cache'), 'mcap_max_bytes': 8 * 1024 * 1024,
        'diagnostics_period_s': 0.1, 'rerun_enabled': not args.no_rerun,
        'rerun_rotate_s': args.rerun_rotate_s}}}
    (tmp / 'p.yaml').write_text(yaml.safe_dump(p))
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_DOMAIN_ID=str(os.getpid() % 90 + 5))
    os.environ.update({k: env[k] for k in ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_DOMAIN_ID')})
    proc = subprocess.Popen([sys.executable, '-m', 'gear_modal_ros', 'monitor', '--params',
                             str(tmp / 'p.yaml')], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    rclpy.init()
    node = rclpy.create_node('gm_soak_driver')
    lat = []
    node.create_subscription(DiagnosticArray, '/diagnostics', lambda m: lat.append(
        (time.monotonic(), (time.time_ns() - (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec))
         * 1e-6)), QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    pub = node.create_publisher(Float64, '/soak/speed', qos_profile_sensor_data)
    threading.Thread(target=lambda: rclpy.spin(node), daemon=True).start()
    try:
        t0 = time.monotonic()
        while pub.get_subscription_count() == 0 and time.monotonic() - t0 < 300:
            time.sleep(0.1)
        time.sleep(2.0)
        rss0 = rss_mib(proc.pid)
        start = time.monotonic()
        sent = 0
        period = 1.0 / args.rate
        rss_log = [(0.0, rss0)]
        next_rss = 60.0
        while time.monotonic() - start < args.minutes * 60:
            t = time.monotonic() - start
            pub.publish(Float64(data=1100.0 + 150.0 * np.sin(2 * np.pi * t / 120.0)
                                + 3.0 * np.sin(9.0 * t)))
            sent += 1
            if t > next_rss:
                rss_log.append((t, rss_mib(proc.pid)))
                next_rss += 60.0
            delay = start + sent * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        time.sleep(2.0)
        rss1 = rss_mib(proc.pid)
        elapsed = time.monotonic() - start
        print(f'soak: {sent} samples in {elapsed:.0f} s ({sent / elapsed:.0f} Hz); node RSS '
              f'start {rss0:.1f} MiB, end {rss1:.1f} MiB')
        print('RSS per minute [MiB]: ' + ', '.join(f'{r:.1f}' for _, r in rss_log + [(0, rss1)]))
        a = np.array(lat)
        if os.environ.get("SOAK_DUMP"):
            np.save(os.environ["SOAK_DUMP"], a - [start, 0])
        a = a[a[:, 0] >= start]
        minutes = ((a[:, 0] - start) // 60).astype(int)
        print('latency median / p99 per minute [ms]: ' + ', '.join(
            f'{np.median(a[minutes == m, 1]):.1f}/{np.percentile(a[minutes == m, 1], 99):.1f}'
            for m in np.unique(minutes)))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    from gear_modal_ros.io.bag import read_bag
    from rosbag_check import rosbags_messages
    run = next((tmp / 'out').glob('gear_modal_*'))
    files = sorted((run / 'bag').glob('*.mcap'))
    c = read_bag(run / 'bag')
    msgs, _ = rosbags_messages(run / 'bag')
    n_rb = sum(len(v) for v in msgs.values())
    print(f'MCAP: {len(files)} rotated files, {sum(f.stat().st_size for f in files) / 2**20:.1f} '
          f'MiB; read back {len(c.messages)} messages (mcap), {n_rb} (rosbags), speed samples '
          f'logged {len(msgs.get("/soak/speed", []))} of {sent}; problems: {c.problems or "none"}')
    rrds = sorted(run.glob('*.rrd'))
    if rrds:
        rerun = Path(sys.executable).parent / 'rerun'
        ok = all(subprocess.run([str(rerun), 'rrd', 'verify', str(r)], capture_output=True)
                 .returncode == 0 for r in rrds)
        print(f'Rerun: {len(rrds)} part(s), {sum(r.stat().st_size for r in rrds) / 2**20:.1f} '
              f'MiB, rerun rrd verify: {"ok" if ok else "FAILED"}')


if __name__ == '__main__':
    main()
