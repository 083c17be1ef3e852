"""Fleet reanalysis (``gear-modal fleet FLEET.yaml``): every bag of every turbine replayed as a
Ray task, the exposure to every zone stored as Parquet and queried with DuckDB.

- Each bag is replayed by :func:`replay_bag`: the bag replay of the live node's monitoring
  session (:func:`~gear_modal_ros.ros.replay.replay`, outputs off unless ``--outputs``) with an
  :class:`~gear_modal_ros.monitor.exposure.ExposureCollector` watching every evaluation.
- The model and zone map are built once per distinct settings on the driver (from the zone
  cache when it has them) and shipped to the workers through Ray's object store.
- Local Ray by default (``--workers`` processes, bound to 127.0.0.1, no dashboard); an existing
  cluster with ``--address``. A task whose worker is lost is retried (``MAX_RETRIES``); a bag
  that cannot be read is stored as failed with its reason, the others go on.
- Every path the fleet file names or matches is one row of the ``bags`` table: ``done``,
  ``failed`` (with the reason: also a path that is no readable bag, which is never replayed)
  or ``duplicate`` (the same content, settings and turbine as an earlier path, named in
  ``duplicate_of``: replayed once; a duplicate of a failed bag is failed too).
- Every input message a replay did not use is counted by reason (``bags.rejected``, the
  ``rejections`` table), and so are the times its log time went backwards
  (``bags.time_reversals``).
- Results are keyed by the bag's content and the settings (model file included): a re-run
  skips every bag already done, so an interrupted run resumes.
"""
from __future__ import annotations

import html
import math
import os
import signal
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..errors import GearModalError
from ..io.fleet_store import ResultStore, load_fleet, table_of, write_views

__all__ = ['MAX_RETRIES', 'FleetRun', 'replay_bag', 'bag_tables', 'path_rows', 'run_fleet',
           'unused_inputs', 'fleet_report']

#: a task whose worker process died is run again this many times
MAX_RETRIES = 2


@dataclass
class FleetRun:
    """What a fleet run did."""

    root: Path
    done: list = field(default_factory=list)       # keys replayed now
    skipped: list = field(default_factory=list)    # keys done before
    failed: list = field(default_factory=list)     # (turbine, bag, reason), every path
    duplicates: list = field(default_factory=list)  # (turbine, bag, the path it duplicates)
    # bags with input messages not used or time reversals: (turbine, bag, rejected,
    # {reason: count}, time reversals)
    unused: list = field(default_factory=list)
    wall_s: float = 0.0
    samples: int = 0
    database: Path | None = None
    report: list = field(default_factory=list)


def replay_bag(bag, build, outputs_dir=None) -> dict:
    """Replay one fleet bag and return its tables (name -> pyarrow Table) and a summary.

    A bag that cannot be replayed (unreadable, no speed topic) gives a ``failed`` row with the
    reason instead of an exception.
    """
    from ..monitor.exposure import ExposureCollector
    from ..ros.replay import replay
    t0 = time.perf_counter()
    settings = bag.settings if outputs_dir else bag.settings.replace(
        mcap_enabled=False, rerun_enabled=False)
    holder = {}

    def observer(session):
        p = settings.prediction
        holder['c'] = ExposureCollector(session.pipe.predictor, p.stale_s + 0.25,
                                        session.model.pinion_torque_N_m)
        return holder['c']
    with tempfile.TemporaryDirectory(prefix='gear_modal_fleet_') as tmp:
        try:
            res = replay(bag.path, settings, outputs_dir or tmp, first=build, observer=observer)
        except (GearModalError, OSError) as exc:
            return bag_tables(bag, None, None, time.perf_counter() - t0,
                              f'{type(exc).__name__}: {exc}')
    return bag_tables(bag, res, holder['c'], time.perf_counter() - t0)


def _row(bag, **values) -> dict:
    """A ``bags`` row of ``bag``: failed, nothing counted, unless ``values`` say otherwise."""
    row = {'turbine': bag.turbine, 'bag': str(bag.path), 'key': bag.key, 'status': 'failed',
           'reason': '', 'problems': '', 'samples': 0, 'skipped': 0, 'rejected': 0,
           'time_reversals': 0, 'start_ns': 0, 'duration_s': 0.0, 'wall_s': 0.0,
           'model_hash': '', 'bag_hash': bag.bag_hash, 'settings_hash': bag.settings_hash,
           'duplicate_of': bag.duplicate_of}
    row.update(values)
    return row


def bag_tables(bag, res, collector, wall_s: float, reason: str = '') -> dict:
    """The tables of one replayed bag (or of one that failed, with ``reason``).

    Parameters
    ----------
    bag : FleetBag
    res : ReplayResult or None
        The replay (None: it failed).
    collector : ExposureCollector or None
        What watched the replay's evaluations.
    wall_s : float
        The replay's wall time [s].
    reason : str
        Why it failed (``res`` None).

    Returns
    -------
    dict
        ``tables`` (name -> pyarrow Table, every one of ``TABLES``) and ``summary`` (the
        ``bags`` row).
    """
    who = {'turbine': bag.turbine, 'bag': str(bag.path), 'key': bag.key}
    row = _row(bag, reason=reason, wall_s=wall_s)
    if res is not None:
        row.update(status='done', problems='; '.join(res.problems), samples=res.samples,
                   skipped=res.skipped, rejected=res.rejected,
                   time_reversals=len(res.time_reversals), start_ns=res.start_ns,
                   duration_s=collector.duration_s,
                   model_hash=collector.pred.zone_map.model_hash)
    tables = {'bags': [row], 'exposure': [], 'levels': [], 'histograms': [], 'changes': [],
              'events': [], 'rejections': []}
    if res is not None:
        tables['exposure'] = [dict(who, **asdict(e)) for e in collector.finish()]
        tables['levels'] = [dict(who, mode=m, level=lv, seconds=sec)
                            for (m, lv), sec in sorted(collector.level_s.items())]
        tables['histograms'] = [dict(who, quantity=q, bin_lo=lo, bin_hi=hi, seconds=sec)
                                for q, lo, hi, sec in collector.histograms()]
        tables['changes'] = [dict(who, t_s=c.t_s, mode=c.mode, label=c.label, old=int(c.old),
                                  new=int(c.new), message=c.message) for c in res.changes]
        tables['events'] = [dict(who, **asdict(e)) for e in res.events]
        tables['rejections'] = [dict(who, reason=str(why), count=int(n))
                                for why, n in sorted(res.rejections.items()) if n]
    return {'tables': {k: table_of(k, v) for k, v in tables.items()}, 'summary': row}


def path_rows(bags, store) -> list[dict]:
    """The ``bags`` table of a fleet: one row per path, in the fleet file's order.

    Parameters
    ----------
    bags : list of FleetBag
        From :func:`~gear_modal_ros.io.fleet_store.load_fleet`.
    store : ResultStore
        Holding every replayed bag's result.

    Returns
    -------
    list of dict
        A replayed bag's stored row (with the path as listed now); a path that is no
        readable bag failed, with its error; a duplicate's row names its first path, failed
        with that one's reason if it failed.
    """
    rows = []
    for b in bags:
        if b.error:
            rows.append(_row(b, reason=b.error))
            continue
        first = store.summary(b.key) if store.done(b.key) else None
        if first is None:
            rows.append(_row(b, reason='no result stored (not replayed)'))
        elif not b.duplicate_of:
            rows.append({**_row(b), **first, 'bag': str(b.path), 'duplicate_of': ''})
        elif first['status'] == 'failed':
            rows.append(_row(b, reason=f"{first['reason']} (the same content as "
                                       f'{b.duplicate_of}: not replayed again)'))
        else:
            rows.append(_row(b, status='duplicate', reason=f'the same content as '
                                                           f'{b.duplicate_of}: replayed once'))
    return rows


def _start_ray(workers: int, address: str | None):
    """Local Ray on loopback (no dashboard, no usage reporting), or the cluster at
    ``address``."""
    os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')
    if address is None:
        # Ray's local-only mode: the node IP is 127.0.0.1 and every server binds to it
        os.environ['RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER'] = '0'
    import ray
    kw = dict(include_dashboard=False, logging_level='ERROR', log_to_driver=False,
              configure_logging=True)
    if address is None:
        kw.update(num_cpus=workers, object_store_memory=256 << 20,
                  _node_ip_address='127.0.0.1')
    else:
        kw.update(address=address)
    ray.init(**kw)
    return ray


def _builds(ray, bags) -> dict:
    """One model and zone map per distinct settings, in the object store."""
    from ..io.builds import build_monitor
    refs = {}
    for b in bags:
        if b.settings_hash not in refs:
            refs[b.settings_hash] = ray.put(build_monitor(b.settings))
    return refs


def run_fleet(fleet_file, out_dir, workers: int = 2, address: str | None = None,
              progress: bool = True, outputs: bool = False) -> FleetRun:
    """Replay every bag of a fleet not already in the store at ``out_dir`` (see module).

    Returns
    -------
    FleetRun
    """
    t0 = time.perf_counter()
    bags = load_fleet(fleet_file)
    store = ResultStore(out_dir)
    store.clear_partial()          # staging folders of an interrupted run: never results
    first = [b for b in bags if b.key and not b.duplicate_of]     # each key once
    run = FleetRun(store.root, skipped=[b.key for b in first if store.done(b.key)])
    todo = [b for b in first if not store.done(b.key)]
    if todo:
        _run_tasks(todo, store, run, workers, address, progress, outputs)
    rows = path_rows(bags, store)
    run.failed = [(r['turbine'], r['bag'], r['reason']) for r in rows if r['status'] == 'failed']
    run.duplicates = [(r['turbine'], r['bag'], r['duplicate_of']) for r in rows
                      if r['status'] == 'duplicate']
    run.database = write_views(store.root, [b.key for b in first], rows)
    run.unused = unused_inputs(run.database)
    run.report = fleet_report(run.database, store.root)
    run.wall_s = time.perf_counter() - t0
    return run


def unused_inputs(database) -> list:
    """The bags (replayed, not duplicates) with input messages not used or time reversals.

    Parameters
    ----------
    database : path-like
        ``fleet.duckdb`` (:func:`~gear_modal_ros.io.fleet_store.write_views`).

    Returns
    -------
    list of (turbine, bag, rejected, {reason: count}, time reversals)
        In turbine and bag order.
    """
    import duckdb
    con = duckdb.connect(str(database), read_only=True)
    try:
        bags = con.execute("SELECT turbine, bag, key, rejected, time_reversals FROM bags "
                           "WHERE status = 'done' AND (rejected > 0 OR time_reversals > 0) "
                           'ORDER BY turbine, bag').fetchall()
        why = con.execute('SELECT key, reason, count FROM rejections '
                          'ORDER BY key, count DESC, reason').fetchall()
    finally:
        con.close()
    reasons: dict = {}
    for key, reason, n in why:
        reasons.setdefault(key, {})[reason] = n
    return [(tb, bag, n, reasons.get(key, {}), rev) for tb, bag, key, n, rev in bags]


def _run_tasks(todo, store, run, workers, address, progress, outputs):
    handler = signal.getsignal(signal.SIGTERM)
    ray = _start_ray(workers, address)
    # ray.init installs its own SIGTERM handler (it exits at once): keep the caller's, so an
    # interrupted run shuts Ray down and keeps every result stored so far
    signal.signal(signal.SIGTERM, handler)
    try:
        task = ray.remote(max_retries=MAX_RETRIES, num_cpus=1)(replay_bag)
        builds = _builds(ray, todo)
        pending = {}
        for b in todo:
            out = str(store.root / 'outputs' / b.turbine) if outputs else None
            pending[task.remote(b, builds[b.settings_hash], out)] = b
        bar = _bar(len(pending), progress)
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            b = pending.pop(ready[0])
            result = _result(ray, ready[0], b)
            store.write(b.key, result['tables'], result['summary'])
            run.done.append(b.key)
            run.samples += result['summary']['samples']
            bar.update(1)
        bar.close()
    finally:
        ray.shutdown()


def _result(ray, ref, bag) -> dict:
    """The task's result; a task lost for good (its worker died every time) is a failure."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayError as exc:       # task errors, workers lost every time
        why = str(exc).strip().splitlines()[0][:300]
        return bag_tables(bag, None, None, 0.0, f'{type(exc).__name__}: {why}')


def _bar(total: int, progress: bool):
    from tqdm import tqdm
    return tqdm(total=total, desc='fleet', unit='bag', disable=not progress, leave=False)


def fleet_report(database, root) -> list[Path]:
    """``fleet_report.png`` (time inside and warned per turbine and monitored zone; the
    warnings of every turbine over time) and ``fleet_report.html`` (the tables: exposure,
    every path with its status, the input messages not used where a bag had any).

    Parameters
    ----------
    database : path-like
        ``fleet.duckdb``.
    root : path-like
        Where the report is written.

    Returns
    -------
    list of Path
        The PNG and the HTML file.
    """
    import duckdb
    con = duckdb.connect(str(database), read_only=True)
    try:
        expo = con.execute(
            'SELECT turbine, zone, cause, time_inside_s, time_warned_s, entries, '
            'min_margin_rad_s, min_nf_inside, bags FROM zone_exposure WHERE monitored '
            'ORDER BY turbine, zone').fetchall()
        bags = con.execute('SELECT turbine, bag, status, reason, samples, rejected, '
                           'time_reversals, duration_s FROM bags ORDER BY turbine, bag'
                           ).fetchall()
        changes = con.execute('SELECT c.turbine, c.bag, c.t_s, c.new FROM changes c '
                              'WHERE c.mode = 0 ORDER BY c.turbine, c.bag, c.t_s').fetchall()
        spans = con.execute("SELECT turbine, bag, start_ns * 1e-9, duration_s FROM bags "
                            "WHERE status = 'done' ORDER BY turbine, start_ns").fetchall()
    finally:
        con.close()
    root = Path(root)
    png = _report_png(expo, _level_spans(spans, changes), root / 'fleet_report.png')
    html = root / 'fleet_report.html'
    html.write_text(_report_html(expo, bags, unused_inputs(database), png.name))
    return [png, html]


def _level_spans(spans, changes) -> dict:
    """Per turbine: (start, length, level) of the overall level on its operating time (its
    bags one after the other, the gaps between them left out) and the bag boundaries [s]."""
    out: dict = {}
    for turbine, bag, t0, dur in spans:
        rows, bounds = out.setdefault(turbine, ([], [0.0]))
        off = bounds[-1]
        ch = [(t - t0, lv) for tb, b, t, lv in changes if tb == turbine and b == bag]
        for (t, lv), nxt in zip(ch, ch[1:] + [(dur, None)]):
            rows.append((off + max(t, 0.0), max(nxt[0] - t, 0.0), lv))
        bounds.append(off + dur)
    return out


def _report_png(expo, levels: dict, path: Path) -> Path:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    expo = [r for r in expo if r[3] > 0 or r[4] > 0]              # zones the fleet met
    turbines = sorted({r[0] for r in expo} | set(levels))
    zones = sorted({r[1] for r in expo})
    fig, ax = plt.subplots(2, 1, figsize=(11, 8), gridspec_kw={'height_ratios': [3, 2]})
    width = 0.8 / max(len(turbines), 1)
    for i, tb in enumerate(turbines):
        inside = [next((r[3] for r in expo if r[0] == tb and r[1] == z), 0.0) for z in zones]
        warned = [next((r[4] for r in expo if r[0] == tb and r[1] == z), 0.0) for z in zones]
        x = np.arange(len(zones)) + i * width
        ax[0].bar(x, warned, width, color=f'C{i}', alpha=0.35)
        ax[0].bar(x, inside, width * 0.5, color=f'C{i}', label=tb)
    ax[0].set_xticks(np.arange(len(zones)) + 0.4 - width / 2, zones, rotation=30, ha='right')
    ax[0].set_ylabel('time [s] (narrow: inside the zone, wide: mode warned)')
    ax[0].set_title('Exposure per turbine and monitored zone met, summed over bags')
    ax[0].legend(title='turbine')
    _level_lanes(ax[1], turbines, levels)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


_LANE_COLORS = {0: '#4caf50', 1: '#ff9800', 2: '#e53935', 3: '#9e9e9e'}


def _level_lanes(ax, turbines, levels: dict):
    """One lane per turbine: its overall level along its operating time."""
    import numpy as np
    from matplotlib.patches import Patch
    total = max((b[-1] for _, b in levels.values()), default=0.0)
    scale, unit = (3600.0, 'h') if total > 7200 else (60.0, 'min')
    for i, tb in enumerate(turbines):
        rows, bounds = levels.get(tb, ([], [0.0]))
        for lv in _LANE_COLORS:
            segs = [(t / scale, d / scale) for t, d, v in rows if v == lv]
            ax.broken_barh(segs, (i - 0.35, 0.7), color=_LANE_COLORS[lv])
        ax.vlines(np.asarray(bounds[1:-1]) / scale, i - 0.45, i + 0.45, color='k', lw=1.5)
    ax.set_yticks(range(len(turbines)), turbines)
    ax.set_ylim(-0.6, len(turbines) + 0.2)                   # room for the legend
    ax.set_xlabel(f'operating time [{unit}] (the bags one after the other; black: a new bag)')
    ax.set_title('Overall level over each turbine\'s operating time')
    ax.legend(handles=[Patch(color=c, label=n) for c, n in
                       zip(_LANE_COLORS.values(), ('OK', 'WARN', 'ERROR', 'STALE'))],
              loc='upper right', ncols=4, fontsize=8)


def _report_html(expo, bags, unused, png: str) -> str:
    def cell(v):
        if isinstance(v, float):
            return '' if math.isnan(v) else ('inf' if math.isinf(v) else f'{v:.3g}')
        return html.escape(str(v))

    def table(head, rows):
        h = ''.join(f'<th>{x}</th>' for x in head)
        body = ''.join('<tr>' + ''.join(f'<td>{cell(v)}</td>' for v in r) + '</tr>'
                       for r in rows)
        return f'<table border="1" cellpadding="3"><tr>{h}</tr>{body}</table>'
    unused_rows = [(tb, bag, n, ', '.join(f'{why} {k}' for why, k in reasons.items()), rev)
                   for tb, bag, n, reasons, rev in unused]
    return ('<html><head><meta charset="utf-8"><title>gear_modal_ros fleet report</title>'
            '</head><body><h1>Fleet report</h1>'
            f'<img src="{png}" width="900"><h2>Exposure per turbine and monitored zone</h2>'
            + table(['turbine', 'zone', 'cause', 'inside [s]', 'warned [s]', 'entries',
                     'min margin [rad/s]', 'min NF inside', 'bags'], expo)
            + '<h2>Bags</h2>'
            + table(['turbine', 'bag', 'status', 'reason', 'samples', 'not used',
                     'time reversals', 'duration [s]'], bags)
            + ('<h2>Input messages not used</h2>' + table(
                ['turbine', 'bag', 'not used', 'by reason', 'time reversals'], unused_rows)
               if unused_rows else '')
            + '</body></html>')
