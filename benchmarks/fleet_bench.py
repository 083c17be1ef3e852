"""Replay and fleet throughput (``make bench`` sections 6 and 7; alone: ``python
benchmarks/fleet_bench.py``).

6. Replay of a 10 min, 100 Hz demo bag (60 000 speed samples), the replay loop timed (bag
   reading and zone map build apart), with outputs on (MCAP bag and .rrd) and off (a fleet
   replay's): the Theil-Sen trend (``trend_pairs: all``, the default, the same state changes
   as before) and Theil's disjoint pairs, beside the reference of 2026-12-15 (issue 19: 49 s,
   ~1 200 samples/s) and the 50 000 samples/s target; the CPU time of the replay thread, the
   basis updates on it and the two writer threads, the whole process's (native threads too),
   and from the process CPU with outputs on less that with them off the replay rate the
   outputs alone would allow on one core.
7. Fleet: the demo fleet (3 turbines, 6 readable bags of 240 s at 20 Hz and one damaged) on a
   local Ray with 1 and 2 workers, fresh stores; bags/s and samples/s, Ray's start-up apart.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import gear_modal_ros.ros.replay as replay_mod  # noqa: E402
from gear_modal_ros.io.params import load_params_file  # noqa: E402
from gear_modal_ros.ros.demo_bag import write_demo_bag, write_demo_fleet  # noqa: E402

REFERENCE_2026_12_15 = 1200.0      # samples/s (issue 19: 60 000 samples in 49 s)
TARGET = 50_000.0


def _timed_loop(bag, settings, out) -> tuple[float, object, float]:
    """(loop seconds, ReplayResult, process CPU seconds of the whole replay) of one replay;
    the process CPU also counts the native threads (Rerun's encoder and file writer)."""
    spent = {}
    run = replay_mod._run

    def timed(*a, **k):
        t0 = time.perf_counter()
        try:
            return run(*a, **k)
        finally:
            spent['loop'] = time.perf_counter() - t0
    replay_mod._run = timed
    cpu0 = time.process_time()
    try:
        res = replay_mod.replay(bag, settings, out)
    finally:
        replay_mod._run = run
    return spent['loop'], res, time.process_time() - cpu0


def replay_throughput():
    print('\n6. replay of a 10 min, 100 Hz demo bag, the loop timed; CPU per thread')
    cfg = load_params_file(ROOT / 'config' / 'monitor.yaml')
    off = dict(mcap_enabled=False, rerun_enabled=False)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bag600'
        write_demo_bag(bag, 600.0, 100.0)
        replay_mod.replay(bag, cfg, Path(tmp) / 'warm')     # zone map cached, kernels loaded
        for pairs in ('all', 'disjoint'):
            process_cpu = {}
            for outputs in ('on', 'off'):
                c = cfg.replace(trend_pairs=pairs, **({} if outputs == 'on' else off))
                out = Path(tmp) / (pairs + outputs)
                loop, res, process_cpu[outputs] = _timed_loop(bag, c, out)
                n, cpu = res.samples, res.cpu_s
                print(f'   trend_pairs {pairs:8s} outputs {outputs:3s}: {n} samples in '
                      f'{loop:.2f} s = {n / loop:6.0f} samples/s ({len(res.changes)} state '
                      f'changes); {n / loop / REFERENCE_2026_12_15:4.1f}x the 2026-12-15 '
                      f'figure, {100 * n / loop / TARGET:3.0f} % of the target; CPU s: '
                      + ', '.join(f'{k} {v:.2f}' for k, v in cpu.items())
                      + f' (basis in loop); process {process_cpu[outputs]:.2f}')
            outputs_cpu = process_cpu['on'] - process_cpu['off']
            if outputs_cpu > 0:
                print(f'   -> the outputs (basis updates, messages, bag and recording, their '
                      f'threads) cost {outputs_cpu:.2f} s CPU: with a monitor that took no time '
                      f'at all, one core would replay at most {n / outputs_cpu:.0f} samples/s '
                      'with outputs on')


def fleet_throughput():
    from gear_modal_ros.app.fleet import run_fleet
    print('\n7. fleet: demo fleet (3 turbines, 6 bags of 240 s at 20 Hz + 1 damaged), local Ray')
    with tempfile.TemporaryDirectory() as tmp:
        fleet = write_demo_fleet(Path(tmp) / 'bags', rate_hz=20.0)
        for workers in (1, 2):
            t0 = time.perf_counter()
            run = run_fleet(fleet, Path(tmp) / f'store{workers}', workers=workers,
                            progress=False)
            wall = time.perf_counter() - t0
            busy = sum(_wall(run, k) for k in run.done)
            print(f'   {workers} worker(s): {len(run.done)} bags ({len(run.failed)} failed) in '
                  f'{wall:.1f} s = {len(run.done) / wall:.2f} bags/s, {run.samples / wall:.0f} '
                  f'samples/s; replay time in the tasks {busy:.1f} s')


def _wall(run, key: str) -> float:
    import json
    return float(json.loads((run.root / 'bags' / key / 'done.json').read_text())['wall_s'])


if __name__ == '__main__':
    replay_throughput()
    fleet_throughput()
