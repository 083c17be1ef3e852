"""Benchmarks (run by `make bench`; timings are not asserted by tests).

Dense Hill solve per Omega on the paper case at several n, and a tracked sweep.
"""
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gear_modal_ros.continuation import ContinuationTracker  # noqa: E402
from gear_modal_ros.hill import solve_dense  # noqa: E402
from gear_modal_ros.model import load_model  # noqa: E402


def best_of(fn, repeat=5):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def main():
    red = load_model(ROOT / 'config' / 'paper_case.yaml').system().elastic()
    print('dense Hill solve per Omega, paper case (elastic state size 6)')
    print(f'{"n":>4} {"size":>6} {"eig only [ms]":>14} {"eig+left [ms]":>14} {"tracked update [ms]":>20}')
    for n in (5, 10, 18, 30):
        ah = red.state_harmonics(2 * n)
        t1 = best_of(lambda: solve_dense(ah, n, 1357.59, left=False))
        t2 = best_of(lambda: solve_dense(ah, n, 1357.59, left=True))
        tr = ContinuationTracker(red, n)
        tr.update(1357.0)
        om = iter(1357.0 + np.arange(1, 100))
        t3 = best_of(lambda: tr.update(next(om)))
        print(f'{n:4d} {6 * (2 * n + 1):6d} {t1 * 1e3:14.2f} {t2 * 1e3:14.2f} {t3 * 1e3:20.2f}')
    n = 18
    tr = ContinuationTracker(red, n)
    om = np.arange(10.0, 1500.0 + 1e-9, 1.0)
    sub = om[::50]
    t = time.perf_counter()
    tr.sweep(sub)
    dt = time.perf_counter() - t
    print(f'\nsweep 10 -> 1500 rad/s, 1 rad/s steps, n = 18: {len(om)} points; dense tracked '
          f'update {dt / len(sub) * 1e3:.1f} ms/point (timed on {len(sub)}) -> '
          f'{dt / len(sub) * len(om):.1f} s for the full sweep')


if __name__ == '__main__':
    main()
