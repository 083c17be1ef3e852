"""Screenshots of a recording in the real Rerun viewer (``make screenshots``).

The viewer renders under Xvfb with Mesa's software Vulkan (``rerun FILE --window-size WxH
--screenshot-to PNG``; the GL backend fails there). With the default blueprint the viewer
follows the newest data, so a moment of the run is shown by the recording cut at that moment
(``rerun rrd split``): the viewer then shows what a live viewer showed at that time. Each
input is compacted first (``rerun rrd optimize``: a few hundred chunks instead of thousands),
since the viewer takes its screenshot after a fixed number of frames and a slow load on a busy
machine showed views half loaded. The Xvfb screen is larger than the window, so the pointer
(at the screen's centre) hovers over nothing. Usage::

    python -m gear_modal_ros.app.screenshots RRD --out docs/screenshots --at 89 --at 139
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from ..io.rerun import rerun_cli as _rerun

__all__ = ['first_time_ns', 'cut_at', 'compact', 'screenshot', 'main']

WINDOW = '1600x1000'
SCREEN = '3600x2400x24'          # larger than the window: the pointer is outside it


def first_time_ns(rrd) -> int:
    """The first value of the ``time`` timeline in a recording [ns since the epoch]."""
    from rerun.chunk import RrdReader
    reader = RrdReader(rrd)
    first = None
    for chunk in reader.stream(store=reader.recordings()[0]).to_chunks():
        if 'time' not in chunk.timeline_names:
            continue
        rb = chunk.to_record_batch()
        t = rb.column(rb.schema.get_field_index('time')).cast('int64').to_numpy()
        first = int(t.min()) if first is None else min(first, int(t.min()))
    if first is None:
        raise ValueError(f'{rrd}: no data on the "time" timeline')
    return first


def cut_at(rrd, seconds: float, workdir) -> Path:
    """The recording up to ``seconds`` after its first sample (blueprint and static data kept)."""
    t = np.datetime64(first_time_ns(rrd) + int(seconds * 1e9), 'ns')
    out = Path(workdir) / f'cut_{seconds:g}'
    out.mkdir(parents=True, exist_ok=True)
    r = subprocess.run([_rerun(), 'rrd', 'split', '--output-dir', str(out), '--timeline', 'time',
                        '-t', f'{t}Z', str(rrd)], capture_output=True, text=True, timeout=300)
    parts = sorted(out.glob('*.rrd'))
    if r.returncode != 0 or len(parts) != 2:
        raise RuntimeError(f'rerun rrd split of {rrd} at {seconds:g} s failed: {r.stderr[-500:]}')
    return parts[0]                    # parts sort by their start time: the first is [-inf, t)


def compact(rrd, out) -> Path:
    """``rerun rrd optimize``: the same recording in fewer, larger chunks (loads faster)."""
    r = subprocess.run([_rerun(), 'rrd', 'optimize', '-o', str(out), str(rrd)],
                       capture_output=True, text=True, timeout=300)
    if r.returncode != 0 or not Path(out).exists():
        raise RuntimeError(f'rerun rrd optimize of {rrd} failed: {r.stderr[-500:]}')
    return Path(out)


def screenshot(rrd, png, timeout_s: float = 300.0) -> Path:
    """Render ``rrd`` with its default blueprint in the native viewer under Xvfb to ``png``."""
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    if shutil.which('xvfb-run') is None:
        raise RuntimeError('xvfb-run not found: apt-get install -y xvfb mesa-vulkan-drivers')
    cmd = ['xvfb-run', '-a', '-s', f'-screen 0 {SCREEN}', _rerun(), str(rrd), '--window-size',
           WINDOW, '--screenshot-to', str(png), '--bind', '127.0.0.1', '--renderer', 'vulkan']
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    if r.returncode != 0 or not png.exists():
        raise RuntimeError(f'the viewer did not write {png} (exit {r.returncode}): '
                           f'{r.stderr[-800:]}')
    return png


def main(argv=None) -> int:
    """Screenshots of the whole run and of the run cut at each ``--at`` time."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('rrd', type=Path, help='the recording (.rrd with a default blueprint)')
    p.add_argument('--out', type=Path, default=Path('docs/screenshots'))
    p.add_argument('--at', type=float, action='append', default=[], metavar='S',
                   help='also the run up to S seconds after its first sample')
    p.add_argument('--prefix', default='demo')
    args = p.parse_args(argv)
    subprocess.run([_rerun(), 'analytics', 'disable'], capture_output=True)
    with tempfile.TemporaryDirectory(prefix='gm_shots_') as tmp:
        whole = compact(args.rrd, Path(tmp) / 'whole.rrd')
        written = [screenshot(whole, args.out / f'{args.prefix}_whole_run.png')]
        for s in args.at:
            cut = compact(cut_at(args.rrd, s, tmp), Path(tmp) / f'at_{s:g}.rrd')
            written.append(screenshot(cut, args.out / f'{args.prefix}_at_{s:g}s.png'))
    for w in written:
        print(f'wrote {w}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
