"""``gear-modal``: command line of the time-variant modal analysis.

Sub-commands: ``sweep`` (tracked basis over a speed range, CSV/NPZ and PNG figures),
``zones`` (the resonance zone map), ``stiffness`` (mesh stiffness and its spectrum, from gear
data when given), ``monitor``, ``replay``, ``recover``, ``make-demo-bag`` and ``validate`` (the
paper's results beside the engine's).
"""
from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

import numpy as np

from ..errors import GearModalError, SettingsError
from ..io.progress import bar
from ..io.resources import config_path, default_model_path
from ..model.loader import load_model
from ..units import RPM_PER_RAD_S, TWO_PI, rpm_per_mesh_rad_s


def parse_omega_range(text: str) -> np.ndarray:
    """'START:STOP:STEP' in rad/s (STOP included when on the grid; STEP may be negative)."""
    parts = text.split(':')
    if len(parts) != 3:
        raise GearModalError(f'--omega {text!r}: expected START:STOP:STEP in rad/s, '
                             'e.g. 100:1500:5')
    try:
        start, stop, step = (float(p) for p in parts)
    except ValueError:
        raise GearModalError(f'--omega {text!r}: START, STOP and STEP must be numbers') from None
    if not all(np.isfinite([start, stop, step])):
        raise GearModalError(f'--omega {text!r}: values must be finite')
    if start <= 0 or stop <= 0:
        raise GearModalError(f'--omega {text!r}: mesh frequencies must be positive')
    if step == 0 or (stop - start) * step < 0:
        raise GearModalError(f'--omega {text!r}: STEP must be non-zero and point from START '
                             'to STOP')
    count = int(np.floor((stop - start) / step + 1e-9)) + 1
    if count > 1_000_000:
        raise GearModalError(f'--omega {text!r}: {count} points is too many (limit 1e6)')
    return start + step * np.arange(count)


class _Fmt(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Defaults in the help, once: none for options whose help gives it (``[10]``) or that
    have none."""

    def _get_help_string(self, action):
        if action.default in (None, False) or '[' in (action.help or ''):
            return action.help
        return super()._get_help_string(action)


def _json_safe(obj):
    """``obj`` with every non-finite float as None (strict JSON has no NaN or Infinity)."""
    if isinstance(obj, dict):
        return {k: _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


def _harmonics(text: str) -> int:
    from ..monitor.settings import BY_NAME
    lo, hi = int(BY_NAME['harmonics'].lo), int(BY_NAME['harmonics'].hi)
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
    if not lo <= n <= hi:
        raise argparse.ArgumentTypeError(f'{n}: the number of harmonics must be in {lo}..{hi}')
    return n


def _model_arg(parser):
    parser.add_argument('--model', type=Path, default=None,
                        help='model YAML (default: the embedded paper case)')


def build_parser() -> argparse.ArgumentParser:
    """The ``gear-modal`` argument parser, one sub-command per ``_add_*`` function."""
    p = argparse.ArgumentParser(
        prog='gear-modal', formatter_class=_Fmt,
        description='Periodic time-variant modal analysis of gear stages (Hill\'s method, '
                    'Pedersen, Santos & Hede 2010): basis eigenvalues, normalization factors '
                    'and their continuation over the mesh frequency Omega.',
        epilog='examples:\n'
               '  gear-modal validate\n'
               '  gear-modal sweep --harmonics 10 --omega 100:1500:5 --out out/sweep '
               '--plot out/plots\n'
               '  gear-modal stiffness --model config/paper_gear_data.yaml --plot out/plots\n')
    sub = p.add_subparsers(dest='command', required=True, metavar='COMMAND')
    _add_sweep(sub)
    _add_zones(sub)
    _add_monitor(sub)
    _add_replay(sub)
    _add_recover(sub)
    _add_make_demo_bag(sub)
    _add_fleet(sub)
    _add_stiffness(sub)
    _add_validate(sub)
    _add_status(sub)
    return p


def _add_sweep(sub):
    """The ``sweep`` command's arguments."""
    p = sub.add_parser('sweep', formatter_class=_Fmt,
                       help='track basis eigenvalues and NF over a mesh-frequency range',
                       description='Continuation sweep (Eq. 20 with the exact derivative) of the '
                                   'basis eigenvalues: writes OUT.csv (a row per Omega and mode: '
                                   'frequency, damping ratio, eigenvalue, d lambda/d Omega, '
                                   'NF per harmonic) and OUT.npz (the same as arrays). A '
                                   'drivetrain: one sweep per stage over its own Omega_s = '
                                   'scale_s Omega (OUT_<stage>.*; --omega in the first '
                                   'stage\'s Omega), figures per stage.')
    _model_arg(p)
    p.add_argument('--harmonics', '-n', type=_harmonics, default=10,
                   help='number of harmonics n (hyper-matrix size 2N(2n+1))')
    p.add_argument('--omega', default='100:1500:5',
                   help='mesh frequencies START:STOP:STEP in rad/s (negative STEP sweeps down)')
    p.add_argument('--out', type=Path, default=Path('out/sweep'),
                   help='output path without suffix: writes OUT.csv and OUT.npz')
    p.add_argument('--plot', type=Path, default=None, metavar='DIR',
                   help='also write PNG figures (Campbell, NF maps, mode shapes, Hill spectrum, '
                        'quasi-static frequencies, fundamental frequencies vs n) into DIR')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')


def _add_zones(sub):
    """The ``zones`` command's arguments."""
    p = sub.add_parser('zones', formatter_class=_Fmt,
                       help='print the resonance zone map of the operating range',
                       description='Parametric zones (NF_(j,k) < nf_warn), instability zones '
                                   '(Floquet multiplier |mu| > 1, confirmed by the exact '
                                   'monodromy), principal parametric regions of a damped system '
                                   'with their stability margin, and forced mesh-harmonic '
                                   'coincidences over the model\'s operating range, each with its '
                                   'cause and a truncation check. The map is cached on disk, '
                                   'keyed by a hash of the model and settings.')
    _model_arg(p)
    p.add_argument('--settings', type=Path, default=None,
                   help='settings YAML with a zones: section (e.g. config/prediction.yaml); '
                        'the options below override it')
    p.add_argument('--harmonics', '-n', type=_harmonics, default=None,
                   help='number of harmonics n [10]')
    p.add_argument('--range', dest='omega_range', default=None, metavar='MIN:MAX',
                   help='mesh-frequency range in rad/s [the model\'s operating_range_rad_s]')
    p.add_argument('--step', type=float, default=None, help='sweep step in rad/s [2]')
    p.add_argument('--k-max', type=int, default=None, help='parametric harmonics 1..k_max [3]')
    p.add_argument('--nf-warn', type=float, default=None,
                   help='NF threshold of a parametric zone [1.0]')
    p.add_argument('--k-forced', type=int, default=None, help='forced mesh orders 1..k_forced [3]')
    p.add_argument('--forced-band', type=float, default=None,
                   help='relative band |k Omega - w| <= band w of a forced coincidence [0.02]')
    p.add_argument('--stage', default=None, metavar='NAME',
                   help='a drivetrain model\'s stage: its meshes periodic at its own mesh '
                        'frequency, the other stages at their mean stiffness')
    p.add_argument('--json', action='store_true', help='print the map as JSON instead')
    p.add_argument('--cache-dir', type=Path, default=None,
                   help='zone-map cache (default: $XDG_CACHE_HOME/gear_modal_ros)')
    p.add_argument('--no-cache', action='store_true', help='rebuild and do not store the map')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')


def _add_monitor(sub):
    """The ``monitor`` command's arguments."""
    p = sub.add_parser('monitor', formatter_class=_Fmt,
                       help='run the ROS 2 monitor node (same as ros2 run gear_modal_ros '
                            'gear_modal_monitor)',
                       description='Starts the gear_modal_monitor node. Parameters come from '
                                   '--params (a ros__parameters YAML) and any --ros-args after '
                                   'it.')
    p.add_argument('--params', type=Path, default=None,
                   help='ros__parameters file (e.g. config/monitor.yaml)')


def _add_replay(sub):
    """The ``replay`` command's arguments."""
    p = sub.add_parser('replay', formatter_class=_Fmt,
                       help='replay a recorded bag through the monitor pipeline',
                       description='Runs the monitor pipeline on the speed messages of a '
                                   'rosbag2 bag (directory or .mcap) in log-time order, as fast '
                                   'as it can; writes the outputs as an MCAP bag and an .rrd '
                                   'and prints the warnings. With --realtime --publish it '
                                   'republishes the speed messages into the ROS graph at the '
                                   'recorded rate instead.')
    p.add_argument('bag', type=Path, help='rosbag2 bag directory or .mcap file')
    p.add_argument('--params', type=Path, default=None,
                   help='ros__parameters file with the speed sources and thresholds '
                        '(default: config/monitor.yaml)')
    p.add_argument('--topic', default=None, help='speed topic (default: found by name or type)')
    p.add_argument('--out', type=Path, default=Path('out/replay'), help='output directory')
    p.add_argument('--realtime', action='store_true', help='keep the recorded timing')
    p.add_argument('--all-events', action='store_true',
                   help='also list zone events outside the monitored range')
    p.add_argument('--publish', action='store_true',
                   help='with --realtime: republish the speed messages (no local pipeline)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')


def _add_status(sub):
    """The ``status`` command's arguments."""
    p = sub.add_parser('status', formatter_class=_Fmt,
                       help='show a running monitor\'s states in the terminal',
                       description='Subscribes to /diagnostics and prints a table per monitor '
                                   'status: level, Omega, margin, time to entry, zone event '
                                   '(refreshed every second; Ctrl-C ends it). Uses the '
                                   'ROS_DOMAIN_ID and discovery range of the environment.')
    p.add_argument('--node', default='gear_modal_monitor', help='the monitor node\'s name')
    p.add_argument('--once', action='store_true', help='print one table and exit')
    p.add_argument('--timeout', type=float, default=30.0,
                   help='give up after this many seconds without its diagnostics')


def cmd_status(args) -> int:
    from ..ros.status import status
    return status(args.node, once=args.once, timeout_s=args.timeout)


def _add_recover(sub):
    """The ``recover`` command's arguments."""
    p = sub.add_parser('recover', formatter_class=_Fmt,
                        help='rewrite a damaged or unfinished bag as a clean, finished one',
                        description='Reads every readable message of a bag whose writer was '
                                    'killed (or whose chunks are damaged) and writes them to a '
                                    'new, finished rosbag2 MCAP bag.')
    p.add_argument('bag', type=Path, help='rosbag2 bag directory or .mcap file')
    p.add_argument('--out', type=Path, required=True, help='new bag directory')


def _add_make_demo_bag(sub):
    """The ``make-demo-bag`` command's arguments."""
    p = sub.add_parser('make-demo-bag', formatter_class=_Fmt,
                       help='write a synthetic turbine run as a rosbag2 MCAP bag',
                       description='Start-up, a dwell near the mode-3 combination zone, gusts '
                                   'near the 2 x mesh forced coincidence, nominal operation and '
                                   'a shutdown, on /rotor_speed and /generator/joint_states.')
    p.add_argument('--out', type=Path, default=Path('out/demo_bag'), help='bag directory')
    p.add_argument('--duration', type=float, default=None,
                   help='length in s (default 240; 250 with --drivetrain)')
    p.add_argument('--rate', type=float, default=20.0, help='sample rate in Hz')
    p.add_argument('--drivetrain', action='store_true',
                   help='the GRC 750 kW drivetrain run instead (one /rotor_speed topic, a ramp '
                        'through a zone of each stage; 250 s by default; replay it with '
                        '--params config/grc750_monitor.yaml)')


def _add_fleet(sub):
    """The ``fleet`` and ``make-demo-fleet`` commands' arguments."""
    p = sub.add_parser('fleet', formatter_class=_Fmt,
                       help='replay every bag of a fleet on Ray: zone exposure per turbine',
                       description='Replays every bag of a fleet file (turbines -> bags, '
                                   'parameters, model) as a Ray task and stores per turbine, '
                                   'bag, mode and zone the time inside, the time warned, the '
                                   'entries, the closest approach and the minimum NF, the '
                                   'levels and the speed and load histograms, as Parquet with '
                                   'DuckDB views (fleet.duckdb) and a report. Bags already '
                                   'done with the same settings are skipped (resume).')
    p.add_argument('fleet', type=Path, help='fleet file (YAML)')
    p.add_argument('--out', type=Path, default=Path('out/fleet'), help='result store')
    p.add_argument('--workers', type=int, default=2, help='local Ray worker processes')
    p.add_argument('--address', default=None,
                   help='an existing Ray cluster (e.g. ray://head:10001 or auto) instead of '
                        'the local one')
    p.add_argument('--outputs', action='store_true',
                   help='also keep each replay\'s MCAP bag and .rrd (under OUT/outputs)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p = sub.add_parser('make-demo-fleet', formatter_class=_Fmt,
                       help='write a synthetic fleet of three turbines (one damaged bag)')
    p.add_argument('--out', type=Path, default=Path('out/demo_fleet'), help='fleet directory')


def _add_stiffness(sub):
    """The ``stiffness`` command's arguments."""
    p = sub.add_parser('stiffness', formatter_class=_Fmt,
                        help='print and plot the mesh stiffness of each mesh (Fig. 5)',
                        description='Per mesh: the stiffness over one mesh period and its '
                                    'Fourier components. For meshes given by gear data also '
                                    'the geometry (radii, working pressure angle, path of '
                                    'contact, contact ratio), ISO 6336-1 method B c\', '
                                    'c_gamma_alpha and c_gamma_beta, the potential-energy '
                                    'terms and the load tables.')
    _model_arg(p)
    p.add_argument('--torque', type=float, default=None, metavar='N_M',
                    help='evaluate load-dependent stiffness at this pinion torque [the '
                         'model\'s design torque]')
    p.add_argument('--terms', type=int, default=30, help='Fourier components to print/plot')
    p.add_argument('--plot', type=Path, default=None, metavar='DIR',
                    help='write stiffness_<model file>_<mesh>.png per mesh into DIR')


def _add_validate(sub):
    """The ``validate`` command's arguments."""
    p = sub.add_parser('validate', formatter_class=_Fmt,
                       help='print the paper\'s results beside what the engine computes',
                       description='Table 2, Fig. 10, Fig. 9(a), the Floquet cross-check and the '
                                   'NF observations of Section 3.7, for the paper case.')
    _model_arg(p)
    p.add_argument('--plot', type=Path, default=None, metavar='DIR',
                   help='also write the convergence figure (Figs. 9a, 10) into DIR')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')


def _load(path):
    return load_model(path if path is not None else default_model_path())


def cmd_sweep(args) -> int:
    omegas = parse_omega_range(args.omega)
    model = _load(args.model)
    if not model.is_drivetrain:
        _sweep_report(model, omegas, args, args.out, _model_tag(args.model), model.mesh_teeth,
                      2.0)
        return 0
    # a drivetrain: every stage over its own Omega_s = scale_s Omega (Omega: the first stage's)
    for st, c in model.stage_scales().items():
        print(f'== {st}: Omega_s = {c:.4g} x Omega ==')
        _sweep_report(model.stage_model(st), omegas * c, args,
                      args.out.with_name(f'{args.out.name}_{st}'),
                      f'{_model_tag(args.model)}_{st}', model.omega_per_speed * c, 2.0 * c)
    return 0


def _sweep_report(model, omegas, args, out, tag: str, teeth: float, zone_step: float) -> None:
    """One periodic system's sweep: CSV/NPZ, the summary table and (``--plot``) figures (the
    zones from a map of step ``zone_step`` rad/s)."""
    from ..core.basis import solve_basis
    from ..core.continuation import ContinuationTracker
    from ..io.sweep_files import write_sweep
    red = model.system().elastic()
    res = ContinuationTracker(red, args.harmonics).sweep(
        omegas, progress=None if args.no_progress else bar)
    csv_path, npz_path = write_sweep(res, out, model.hash)
    print(f'{model.name}: {len(omegas)} mesh frequencies {omegas[0]:g} .. {omegas[-1]:g} rad/s, '
          f'n = {args.harmonics}, model hash {model.hash}')
    print(f'wrote {csv_path} and {npz_path}')
    el = [j for j in range(len(res.reference_hz)) if res.reference_hz[j] > 0]
    print('  mode   f(n=0) Hz   f range Hz               min NF (k != 0)   at Omega rad/s')
    k = res.harmonics
    for j in el:
        f = res.frequencies_hz[:, j]
        nf = res.nf[:, j][:, k != 0]
        i = np.unravel_index(np.argmin(nf), nf.shape)
        print(f'  {j + 1:4d}   {res.reference_hz[j]:9.2f}   {f.min():9.2f} .. {f.max():9.2f}'
              f'     {nf[i]:8.3f} (k={k[k != 0][i[1]]:+d})   {res.omega_rad_s[i[0]]:9.1f}')
    if res.veerings:
        print('veerings passed:')
        for v in res.veerings:
            print('  ' + v.describe())
    if args.plot is not None:
        from .plots import write_sweep_figures
        om_nom = model.nominal_mesh_frequency_rad_s or float(np.median(omegas))
        b = solve_basis(red, args.harmonics, om_nom)
        paths = write_sweep_figures(res, red, b, args.plot, model.dof_names, tag=tag,
                                    zones=_plot_zones(model, args.harmonics, omegas,
                                                      zone_step),
                                    rpm_per_rad_s=rpm_per_mesh_rad_s(teeth))
        print('figures: ' + ', '.join(str(p) for p in paths))


def _model_tag(path) -> str:
    """The model file's stem as a file-name part (figures of two models do not collide)."""
    import re
    stem = Path(path if path is not None else default_model_path()).stem
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', stem).strip('_') or 'model'


def _plot_zones(model, n: int, omegas, step: float = 2.0) -> list:
    """The zones over a sweep's range (zone map of the default settings at ``n`` and ``step``
    rad/s, cached)."""
    from ..io.zone_cache import zone_map_for
    from ..monitor.settings import ZoneSettings
    lo, hi = float(np.min(omegas)), float(np.max(omegas))
    settings = ZoneSettings(harmonics=n, zone_k_max=min(3, n), zone_min_rad_s=lo,
                            zone_max_rad_s=hi, zone_step_rad_s=step)
    return zone_map_for(model, settings)[0].zones


def _zone_settings(args):
    """Zone settings from ``--settings`` (if given) with the command-line options on top."""
    from dataclasses import replace

    from ..monitor.settings import ZoneSettings
    lo = hi = None
    if args.omega_range:
        try:
            lo, hi = (float(x) for x in args.omega_range.split(':'))
        except ValueError:
            raise SettingsError(f'--range {args.omega_range!r}: expected MIN:MAX in rad/s'
                                ) from None
    if args.settings is not None:
        from ..io.params import load_settings
        settings = load_settings(args.settings).zones
    else:
        settings = ZoneSettings()
    given = {'harmonics': args.harmonics, 'zone_min_rad_s': lo, 'zone_max_rad_s': hi,
             'zone_step_rad_s': args.step, 'zone_k_max': args.k_max, 'nf_warn': args.nf_warn,
             'zone_k_forced': args.k_forced, 'zone_forced_band': args.forced_band}
    return replace(settings, **{k: v for k, v in given.items() if v is not None})


def cmd_zones(args) -> int:
    import json

    from ..io.zone_cache import zone_map_for
    model = _load(args.model)
    if args.stage is not None:
        model = model.stage_model(args.stage)
    settings = _zone_settings(args)
    zmap, cached = zone_map_for(model, settings, args.cache_dir, progress=not args.no_progress,
                                use_cache=not args.no_cache)
    if args.json:
        print(json.dumps(_json_safe(zmap.to_dict()), indent=2, default=float, allow_nan=False))
        return 0
    _print_zone_table(model, settings, zmap, cached)
    return 0


def _print_zone_table(model, settings, zmap, cached: bool):
    """The zone map as a table: one zone per line, unconverged ones starred, then its notes."""
    teeth = model.mesh_teeth
    rpm = rpm_per_mesh_rad_s(teeth)
    lo, hi = zmap.omega_range
    print(f'{model.name}: zone map {lo:g}..{hi:g} rad/s, n = {settings.harmonics}, '
          f'model hash {model.hash}' + (' (from cache)' if cached else ''))
    print(f'shaft rpm = Omega / {teeth}' + (' teeth' if model.meshes[0].wheel else '')
          + f'; {len(zmap.zones)} zones')
    if model.input_speed is not None:                 # a drivetrain's stage: its input too
        dof = model.input_speed[0]
        ratio = model.stage_ratio(model.stages[0], dof)
        print(f'stage {model.stages[0]}: Omega = {ratio:.3f} x the {model.dof_names[dof]} '
              f'speed; {model.dof_names[dof]} rpm = Omega / {ratio / RPM_PER_RAD_S:.4f}')
    head = (f'{"kind":12s} {"mode":>15s} {"k":>3s} {"Omega lo..hi [rad/s]":>22s} '
            f'{"shaft rpm":>17s} {"worst":>8s} {"NF min":>7s} {"growth":>7s} {"margin":>6s}'
            '  cause')
    print(head)
    print('-' * len(head))
    for z in zmap.zones:
        nf = f'{z.nf_min:7.3f}' if z.kind == 'parametric' else '      -'
        gr = f'{z.growth_rate_per_s:7.3g}' if z.kind == 'instability' else '      -'
        mg = f'{z.margin:6.2f}' if z.kind == 'principal' else '     -'
        star = '' if z.converged else ' *'
        print(f'{z.kind:12s} {z.label:>15s} {z.harmonic:+3d} {z.omega_lo_rad_s:10.2f}..'
              f'{z.omega_hi_rad_s:<10.2f} {z.omega_lo_rad_s * rpm:8.2f}..{z.omega_hi_rad_s * rpm:<7.2f}'
              f' {z.omega_worst_rad_s:8.2f} {nf} {gr} {mg}  {z.cause}{star}')
    if any(not z.converged for z in zmap.zones):
        print('* unconverged: the zone moves or vanishes at a larger n (see the notes)')
    for note in zmap.notes:
        print(f'note: {note}')


def _monitor_params(path):
    from ..io.params import load_params_file
    if path is None:
        path = config_path('monitor.yaml')
    return load_params_file(path), path


def cmd_monitor(args, rest) -> int:
    from ..ros.node import main as node_main
    ros_args = list(rest)
    if args.params is not None:
        _monitor_params(args.params)           # validate before starting ROS
        ros_args = ['--ros-args', '--params-file', str(args.params)] + [
            a for a in ros_args if a != '--ros-args']
    return node_main(['gear_modal_monitor'] + ros_args)


def cmd_make_demo_bag(args) -> int:
    from ..ros.demo_bag import write_demo_bag, write_drivetrain_bag
    duration = args.duration if args.duration is not None else (
        250.0 if args.drivetrain else 240.0)
    if duration <= 0 or args.rate <= 0:
        raise GearModalError('--duration and --rate must be positive')
    write = write_drivetrain_bag if args.drivetrain else write_demo_bag
    counts = write(args.out, duration, args.rate)
    print(f'wrote demo bag {args.out}: ' + ', '.join(f'{t} ({n})' for t, n in counts.items()))
    return 0


def cmd_fleet(args) -> int:
    from .fleet import run_fleet
    if args.workers < 1:
        raise GearModalError(f'--workers {args.workers}: need at least 1')
    run = run_fleet(args.fleet, args.out, args.workers, args.address,
                    progress=not args.no_progress, outputs=args.outputs)
    rate = f', {run.samples / run.wall_s:.0f} samples/s' if run.done else ''
    dups = f', {len(run.duplicates)} duplicates' if run.duplicates else ''
    _say(f'fleet {args.fleet}: {len(run.done)} bags replayed, {len(run.skipped)} already done '
         f'(skipped), {len(run.failed)} failed{dups}; {run.wall_s:.1f} s{rate}')
    for turbine, bag, why in run.failed:
        _say(f'  failed: {turbine} {bag}: {why}')
    for turbine, bag, first in run.duplicates:
        _say(f'  duplicate: {turbine} {bag}: the same content as {first} (replayed once)')
    for turbine, bag, n, reasons, reversals in run.unused:
        _say(f'  not used: {turbine} {bag}: {_unused_text(n, reasons, reversals)}')
    _say(f'results: {run.root}/bags/*/*.parquet; views: {run.database}')
    _say(f'report: {", ".join(str(p) for p in run.report)}')
    _say(f"query: duckdb {run.database} \"SELECT * FROM zone_exposure WHERE monitored\"")
    return 1 if run.failed else 0


def _unused_text(n: int, reasons: dict, reversals: int) -> str:
    """'12 input messages not used (jump 10, undecodable 2); 1 time reversal'."""
    parts = []
    if n:
        parts.append(f'{n} input messages not used ('
                     + ', '.join(f'{why} {k}' for why, k in reasons.items()) + ')')
    if reversals:
        parts.append(f'{reversals} time reversal{"s" if reversals > 1 else ""}')
    return '; '.join(parts)


def _say(text: str):
    """Print a line that may hold a path of undecodable bytes (surrogate escapes), which a
    strict UTF-8 stdout would refuse: those bytes are shown as ``\\xNN``."""
    print(text.encode('utf-8', 'surrogateescape').decode('utf-8', 'backslashreplace'))


def cmd_make_demo_fleet(args) -> int:
    from ..ros.demo_bag import write_demo_fleet
    fleet = write_demo_fleet(args.out)
    print(f'wrote demo fleet {fleet} (3 turbines, 7 bags, T03/day_3 damaged)')
    return 0


def cmd_recover(args) -> int:
    from ..io.bag import recover_bag
    contents, dst = recover_bag(args.bag, args.out)
    n = len(contents.messages)
    print(f'recovered {n} messages from {args.bag} into {dst}: ' + ', '.join(
        f'{t} ({c})' for t, (_, c) in sorted(contents.topics.items())))
    for p in contents.problems:
        print(f'  note: {p}')
    return 0 if n else 1


def cmd_replay(args) -> int:
    from ..io.bag import bag_files
    bag_files(args.bag)                        # clear error for a missing bag
    cfg, params = _monitor_params(args.params)
    if args.realtime and args.publish:
        from ..ros.republish import republish
        return republish(args.bag, cfg, args.topic)
    from ..ros.replay import replay
    res = replay(args.bag, cfg, args.out, args.topic, progress=not args.no_progress)
    print(f'replayed {res.samples} samples of {res.source.topic} [{res.source.msg_type}, '
          f'{res.source.unit}, ratio {res.source.ratio:g}] from {args.bag}'
          + (f'; skipped {res.skipped}' if res.skipped else ''))
    for p in res.problems:
        print(f'  note: {p}')
    for t_ns, tq in res.load_changes:
        print(f'  load: stiffness and zone map rebuilt at {tq:.1f} N m (t = '
              f'{(t_ns - res.start_ns) * 1e-9:.2f} s)')
    _print_changes(res)
    _print_events(res, args.all_events)
    print(f'outputs: {res.run_dir}/bag (MCAP), {res.run_dir}/{res.run_dir.name}.rrd')
    print(f'open in the Rerun viewer: .venv/bin/rerun {res.run_dir}/{res.run_dir.name}.rrd')
    if res.unfinished:
        print('gear-modal replay: error: outputs not finished: ' + '; '.join(res.unfinished),
              file=sys.stderr)
        return 1
    if res.samples == 0:
        print('gear-modal replay: error: no usable speed sample in the bag', file=sys.stderr)
        return 1
    return 0


def _print_changes(res):
    from ..monitor.levels import level_name
    shown = [c for c in res.changes if not (c.old == -1 and c.new == 0)]
    print(f'{len(shown)} state changes:')
    print(f'  {"t [s]":>8}  {"status":24s} {"change":14s} message')
    for c in shown:
        t = c.t_s - res.start_ns * 1e-9
        print(f'  {t:8.2f}  {c.label:24s} {level_name(c.old) if c.old >= 0 else "-":>5} -> '
              f'{level_name(c.new):5s}  {c.message}')


def _print_events(res, all_events: bool = False):
    """Every zone the replay entered and left, in time order."""
    shown = [e for e in res.events if all_events or not e.informational]
    print(f'{len(shown)} zone events (entered / left):')
    print(f'  {"t [s]":>8}  {"mode":18s} {"event":8s} {"Omega rad/s":>11} {"shaft rpm":>9}  zone')
    for e in shown:
        t = e.t_s - res.start_ns * 1e-9
        note = ' (outside the monitored range)' if e.informational else ''
        print(f'  {t:8.2f}  {e.label:18s} {e.event:8s} {e.omega_rad_s:11.1f} '
              f'{e.shaft_rpm:9.2f}  {e.cause}{note}')
    hidden = len(res.events) - len(shown)
    if hidden:
        print(f'  (+{hidden} events in zones outside the monitored range; --all-events lists '
              'them)')


def _mesh_kinematics(m, model) -> str:
    """The wheel and pinion of a mesh, or its coupling vector, in words."""
    if m.coupling is not None:
        terms = ' + '.join(f'{g:g} {model.dof_names[d]}' for d, g in m.coupling)
        return f'coupling delta = {terms}, Omega = {m.teeth} x shaft speed'
    return (f'wheel z={m.wheel.teeth} rb={m.wheel.base_radius_m * 1e3:.3f} mm, pinion '
            f'z={m.pinion.teeth} rb={m.pinion.base_radius_m * 1e3:.3f} mm')


def cmd_stiffness(args) -> int:
    import re
    model = _load(args.model)
    if args.torque is not None:
        if not (np.isfinite(args.torque) and args.torque > 0):
            raise GearModalError(f'--torque {args.torque}: must be a positive number (N m)')
        if not model.load_dependent:
            raise GearModalError('--torque: the model has no load-dependent stiffness')
        model = model.with_torque(args.torque)
    if not 1 <= args.terms <= 1000:
        raise GearModalError(f'--terms {args.terms}: must be in 1..1000')
    for m in model.meshes:
        fw = m.face_width_m
        per = (lambda v: v / (1e9 * fw)) if fw else (lambda v: v)
        unit = 'N/(mm um)' if fw else 'N/m'
        print(f'mesh {m.name!r}: {type(m.stiffness).__name__}, {_mesh_kinematics(m, model)}'
              + (f', face width {fw * 1e3:g} mm' if fw else ''))
        rep = m.gear_report
        if rep is not None:
            geo = rep.geometry.summary()
            print('  geometry: ' + ', '.join(
                f'{k} {np.round(v, 4).tolist() if isinstance(v, list) else round(v, 4)}'
                for k, v in geo.items()))
            iso = rep.iso.summary()
            print('  ISO 6336-1 method B at the design torque: ' + ', '.join(
                f'{k} {v:.4g}' for k, v in iso.items()))
            cur = rep.curve
            mid = np.argmin(np.abs(cur.path_mm - cur.path_mm[-1] / 2))
            terms = ', '.join(f'{k} {per(1.0 / v[mid]):.4g}' for k, v in cur.pair_terms.items()
                              if v[mid] > 0)
            print(f'  potential energy, single pair at mid path: {per(cur.pair_N_per_m[mid]):.4g}'
                  f' {unit} ({terms}); mesh mean {per(cur.mean_N_per_m):.4g}, min '
                  f'{per(cur.mesh_N_per_m.min()):.4g}, max {per(cur.mesh_N_per_m.max()):.4g}')
        s = m.stiffness
        if m.load_dependent:
            print(f'  load tables [pinion torque N m -> mean {unit}]: ' + ', '.join(
                f'{t:g} -> {per(tab.mean_N_per_m):.4g}' for t, tab in zip(s.torques_N_m,
                                                                           s.tables)))
            print(f'  in use at {s.torque_N_m:g} N m'
                  + ('' if s.in_range else ' (outside the tables: nearest table used)'))
        c = s.fourier(args.terms)
        th = np.linspace(0, TWO_PI, 4001)
        v = s.evaluate(th)
        print(f'  c(theta): mean c_0 {per(c[args.terms].real):.4g} {unit}, min '
              f'{per(v.min()):.4g}, max {per(v.max()):.4g}')
        amp = 2 * np.abs(c[args.terms + 1:])
        print('  A_k = 2|c_k|, k = 1..{}: '.format(args.terms)
              + ' '.join(f'{per(a):.3g}' for a in amp))
        if args.plot is not None:
            from .plots import mesh_stiffness
            args.plot.mkdir(parents=True, exist_ok=True)
            name = re.sub(r'[^A-Za-z0-9_.-]+', '_', m.name).strip('_') or 'mesh'
            png = args.plot / f'stiffness_{_model_tag(args.model)}_{name}.png'
            print(f'  wrote {mesh_stiffness(m, png, args.terms)}')
    return 0


def cmd_validate(args) -> int:
    """The paper's results beside the engine's; exit 1 if any check differs."""
    model = _load(args.model)
    sysm = model.system()
    red = sysm.elastic()
    rows: list = []
    conv = _validate_frequencies(red, sysm, rows)
    _validate_nf(red, rows, progress=not args.no_progress)
    _print_table(f'{model.name} (model hash {model.hash})', ('result', 'paper', 'engine', 'check'),
                 rows)
    if args.plot is not None:
        from .plots import convergence
        args.plot.mkdir(parents=True, exist_ok=True)
        p = args.plot / f'convergence_{_model_tag(args.model)}.png'
        convergence(*conv, p)
        print(f'figure: {p}')
    return 0 if all(r[3] == 'ok' for r in rows) else 1


def _row(rows, what, paper, engine, ok):
    rows.append((what, paper, engine, 'ok' if ok else 'DIFFERS'))


def _validate_frequencies(red, sysm, rows):
    """Table 2, Fig. 10, Fig. 9(a) and the Floquet cross-check; returns the Fig. 9a/10 data."""
    from . import validation as V
    f = V.table2(red)
    for j, (pf, ef) in enumerate(zip(V.PAPER['table2_hz'], f)):
        if j % 2 == 0:
            _row(rows, f'Table 2, modes {j + 1}-{j + 2} [Hz]', f'{pf:.0f}', f'{ef:.2f}',
                 abs(pf - ef) <= V.TOLERANCES['table2_hz'])
    ns = list(range(1, 21))
    change, naive = V.fundamental_change(red, ns)
    worst = np.abs(change).max()
    top, tol = V.PAPER['fig10_max_change_pct'], V.TOLERANCES
    _row(rows, 'Fig. 10, max change n=1..20 [%]', f'< {top:g}', f'{worst:.3f}', worst < top)
    ref = np.sort(f[2:])
    bad_naive = [n for n, fr in zip(ns, naive)
                 if np.max(np.abs(fr - ref) / ref) > tol['naive_pick_rel']]
    _row(rows, '  naive centroid pick wrong at n', '(n = 15)',
         ','.join(map(str, bad_naive)) or 'none', True)
    ns9 = [1, 5, 10, 15, 18]
    d9, span = V.fig9a(sysm, ns9)
    for n, d in zip(ns9, d9):
        _row(rows, f'Fig. 9a, max|dq3| n={n} [rad]', '~1e-5 for n>=15' if n >= 15 else 'large',
             f'{d:.2e}', True if n < 15 else d < tol['fig9a_converged_rad'])
    _row(rows, 'Fig. 9a, q3 span in window [rad]', '~5e-4', f'{span:.2e}', True)
    for n, e in zip([10, 20, 30], V.floquet_errors(red, [10, 20, 30])):
        _row(rows, f'Floquet |dmu|/|mu| n={n} (399/585/3216)', '(exact monodromy)',
             f'{e[0]:.1e}/{e[2]:.1e}/{e[4]:.1e}', max(e[0], e[2]) < tol['floquet_low_rel']
             and e[4] < tol['floquet_high_rel'])
    for n, (est, act) in zip([10, 20], V.error_estimates(red, [10, 20])):
        _row(rows, f'error estimate n={n} [1/s] (399/585/3216)',
             '/'.join(f'{a:.2g}' for a in act) + ' (Floquet)',
             '/'.join(f'{x:.2g}' for x in est), bool(np.all((est < 10 * act) & (act < 10 * est))))
    return ns, change, (ns9, d9)


def _validate_nf(red, rows, progress: bool):
    """The NF observations of Section 3.7 at n = 3 and 10."""
    from . import validation as V
    om = np.arange(100.0, 1500.0 + 1e-9, 5.0)
    for n in (3, 10):
        obs = V.nf_observations(V.nf_sweep(red, n, om, progress=progress))
        _row(rows, f'NF obs. 1, n={n}: rigid k=0 dominant', 'NF > 1',
             f'min {obs["rigid_min_nf"]:.3g}', obs['rigid_min_nf'] > 1)
        _row(rows, f'NF obs. 2, n={n}: NF_j,k = NF_j+1,-k', 'equal', f'{obs["symmetry"]:.1e}',
             obs['symmetry'] < 1e-6)
        if obs['lockin']:
            _row(rows, f'  except lock-in 2 w_j = k Omega, n={n}', '(not discussed)',
                 ', '.join(f'mode {m} @ {w:.0f}' for m, w in obs['lockin']), True)
        _row(rows, f'NF obs. 3, n={n}: mode 3 +2 minimum [rad/s]',
             f'~600 ((w5-w3)/2 = {obs["mode3_p2_expected"]:.1f})',
             f'{obs["mode3_p2_min_omega"]:.0f} (NF {obs["mode3_p2_min"]:.2f})',
             abs(obs['mode3_p2_min_omega'] - obs['mode3_p2_expected']) <= 25)
        _row(rows, f'NF obs. 5, n={n}: modes 7-8 min NF @400', '< 1',
             f'{obs["modes78_min_at_400"]:.2f}', obs['modes78_min_at_400'] < 1)
        _row(rows, f'NF obs. 5, n={n}: modes 7-8 min NF 600..1500', '> 1',
             f'{obs["modes78_min_600_1500"]:.2f}', obs['modes78_min_600_1500'] > 1)


def _print_table(title: str, head: tuple, rows: list):
    w = [max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(head)]
    print(title)
    print('  '.join(h.ljust(x) for h, x in zip(head, w)))
    print('  '.join('-' * x for x in w))
    for r in rows:
        print('  '.join(c.ljust(x) for c, x in zip(r, w)))


def _interrupt(signum, frame):
    """SIGTERM and Ctrl-C: a running replay stops at its next message; anything else (or a
    second signal) is interrupted at once."""
    replay = sys.modules.get('gear_modal_ros.ros.replay')     # loaded if a replay runs
    if replay is None or not replay.request_stop():
        raise KeyboardInterrupt


def main(argv=None) -> int:
    parser = build_parser()
    args, rest = parser.parse_known_args(argv)
    if rest and args.command != 'monitor':
        parser.error(f'unrecognized arguments: {" ".join(rest)}')
    if args.command != 'monitor':
        # SIGTERM ends a replay or a sweep like Ctrl-C: outputs are finished on the way out
        signal.signal(signal.SIGTERM, _interrupt)
        signal.signal(signal.SIGINT, _interrupt)
    try:
        if args.command == 'monitor':
            return cmd_monitor(args, rest)
        return {'sweep': cmd_sweep, 'zones': cmd_zones, 'validate': cmd_validate,
                'stiffness': cmd_stiffness,
                'replay': cmd_replay, 'make-demo-bag': cmd_make_demo_bag,
                'recover': cmd_recover, 'status': cmd_status, 'fleet': cmd_fleet,
                'make-demo-fleet': cmd_make_demo_fleet}[args.command](args)
    except (GearModalError, ValueError, FileNotFoundError, FileExistsError) as exc:
        print(f'gear-modal {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('gear-modal: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
