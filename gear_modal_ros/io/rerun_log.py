"""Rerun logging of the monitor (adapter layer; rerun-sdk 0.41 API).

The default blueprint answers at a glance where the machine is, which zones are near, how the
warnings evolved and which mode shape is involved. Timeline ``time`` = message log time.

Static entities (logged when the recording opens and again when a rebuild is in service, so
the live node's views have data before the first sample):

- ``campbell/...`` the Campbell diagram against mesh frequency, drawn in a 2D view (a
  diagram over Omega is not a time series): labelled axes with Omega [rad/s] and the wheel
  shaft [rpm] below it, frequency [Hz] on a log axis, the modal frequency lines of the zone
  map's sweep, the mesh orders k Omega / 2 pi, the zones as shaded Omega bands coloured by
  their kind (a legend entry per kind, any kind) and labelled ``m<mode> k<harmonic>``
  (monitored zones in colour, informational ones grey);
- ``zones/monitored``, ``zones/informational`` the zone tables (markdown);
- ``mode_shapes/mode_<j>`` one shape per mode over the DOF names: the mean over one mesh
  period of the displacement part of r_j(theta), and its range over the period (band).

Temporal entities:

- ``campbell/now`` the operating point: Omega and the modal frequencies now, coloured by each
  mode's level, at most every ``NOW_PERIOD_S`` of log time (moves with the time cursor);
- ``nf/cross/<a:b>`` (with ``cross_stage_pairs``) log10 of the smallest two-frequency
  NF_(j,k1,k2), k1 k2 != 0, per mode: the cross-stage members;
- ``nf/worst`` log10 of the smallest NF_(j,k), 0 < |k| <= k_max, per mode; ``nf/mode_<j>``
  log10 NF_(j,k) per harmonic (``k=+2``); ``nf/thresholds`` log10 nf_warn and nf_error; for
  a drivetrain (per-stage analysis) ``nf/stage/<stage>`` the smallest per mode of that stage's
  harmonics k Omega_s, ``nf/mode_<j>`` a series per stage and harmonic and ``nf/worst`` the
  smallest over the stages; the Campbell diagram's mesh orders are every stage's k Omega_s;
- ``speed`` Omega [rad/s] and the wheel shaft [rpm], at most every ``OMEGA_PERIOD_S``;
- ``warnings`` level changes (levels by name: OK, WARN, ERROR, STALE), zone events in the
  monitored range and session events; ``events/informational`` the zone events outside it.

Few temporal entities and a 2 s batching tick keep the number of chunks small: the SDK keeps
a little bookkeeping per chunk for the file footer until the file is closed, so a stream of
many small chunks grows without bound. For runs of months the file is also rotated every
``rotate_s`` seconds of log time (``<name>.rrd``, ``<name>.1.rrd``, ...; same recording id, so
the viewer merges the parts); each part has the static entities and the default blueprint.
With ``connect_url`` the stream goes to the file and the viewer (both sinks).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time
import uuid
import zlib
from pathlib import Path

import numpy as np

from ..monitor.levels import START, Level, level_name
from ..monitor.session import went_back
from ..monitor.zone_data import edge_decimals, stage_name
from ..units import TWO_PI

__all__ = ['RerunLogger', 'blueprint', 'CampbellAxes', 'MESH_ORDERS']

MESH_ORDERS = (1, 2, 3)
ZONE_LABEL_ROWS = 6             # rows of zone labels above the Campbell plot
LABEL_DY = 0.025                # a 2D label hangs below its anchor: raise it by this * H
NF_CLIP = (1e-3, 1e3)           # log10 NF is drawn in [-3, 3]
SHAPE_WIDTH, SHAPE_ROW = 300.0, 120.0   # mode-shape scene: DOFs over the width, a row a mode

_MODE_COLORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40),
                (148, 103, 189), (140, 86, 75), (227, 119, 194), (188, 189, 34),
                (23, 190, 207)]
_LEVEL_COLORS = {Level.OK: (80, 200, 80), Level.WARN: (255, 170, 0),
                 Level.ERROR: (255, 50, 50), Level.STALE: (150, 150, 150)}
_KIND_COLORS = {'parametric': (230, 120, 40), 'forced': (70, 140, 255),
                'instability': (235, 40, 40)}
_GREY = (140, 140, 140)
_TEXT_LEVEL = {Level.OK: 'OK', Level.WARN: 'WARN', Level.ERROR: 'ERROR', Level.STALE: 'STALE'}


def mode_color(index: int) -> tuple:
    """Colour of the ``index``-th monitored mode (0-based), the same in every view."""
    return _MODE_COLORS[index % len(_MODE_COLORS)]


def kind_color(kind: str) -> tuple:
    """Colour of a zone kind; a kind without its own colour gets a stable one from its name."""
    if kind in _KIND_COLORS:
        return _KIND_COLORS[kind]
    return _MODE_COLORS[zlib.crc32(kind.encode()) % len(_MODE_COLORS)]


def _rgba(rgb, alpha: int) -> tuple:
    return (*rgb[:3], alpha)


def _nice_ticks(lo: float, hi: float, count: int = 7) -> np.ndarray:
    """Round tick values inside [lo, hi], about ``count`` of them."""
    raw = (hi - lo) / max(count, 1)
    mag = 10 ** np.floor(np.log10(raw))
    step = min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=10 * mag)
    return np.arange(np.ceil(lo / step) * step, hi + 1e-9 * step, step)


def _log_ticks(lo_hz: float, hi_hz: float) -> list:
    """1-2-5 ticks of a log axis inside [lo_hz, hi_hz]."""
    ticks = []
    for e in range(int(np.floor(np.log10(lo_hz))), int(np.ceil(np.log10(hi_hz))) + 1):
        ticks += [m * 10.0 ** e for m in (1, 2, 5) if lo_hz <= m * 10.0 ** e <= hi_hz]
    return ticks


class CampbellAxes:
    """Scene coordinates of the Campbell diagram: Omega [rad/s] to x, frequency [Hz] to y.

    The plot area is ``W`` x ``H`` scene units, y growing downwards (a 2D view); the
    frequency axis is logarithmic (modes from tens of Hz to kHz stay apart).

    Parameters
    ----------
    omega_range_rad_s : (float, float)
        Mesh-frequency range of the x axis [rad/s].
    hz_range : (float, float)
        Frequency range of the y axis [Hz], both > 0.
    rpm_per_rad_s : float
        Wheel-shaft rpm per rad/s of mesh frequency (the second row of x labels).
    """

    W, H = 1000.0, 620.0

    def __init__(self, omega_range_rad_s, hz_range, rpm_per_rad_s: float):
        self.om_lo, self.om_hi = (float(v) for v in omega_range_rad_s)
        self.f_lo, self.f_hi = (float(v) for v in hz_range)
        if not (self.om_hi > self.om_lo and self.f_hi > self.f_lo > 0):
            raise ValueError(f'Campbell axes: Omega range {omega_range_rad_s} rad/s and '
                             f'frequency range {hz_range} Hz must be increasing, Hz > 0')
        self.rpm_per_rad_s = float(rpm_per_rad_s)

    @classmethod
    def for_zone_map(cls, zone_map, modes, rpm_per_rad_s: float, orders=MESH_ORDERS):
        """Axes covering the zone map's Omega range, its modes and the mesh orders."""
        lo, hi = zone_map.omega_range
        f = np.abs(zone_map.eigenvalues.imag[:, np.asarray(modes) - 1]) / TWO_PI
        f_max = max(float(f.max()), max(orders) * hi / TWO_PI)
        f_min = min(float(f.min()), min(orders) * lo / TWO_PI)
        return cls((lo, hi), (max(f_min, 1e-3) / 1.6, f_max * 1.6), rpm_per_rad_s)

    def x(self, omega_rad_s):
        return (np.asarray(omega_rad_s, float) - self.om_lo) / (self.om_hi - self.om_lo) * self.W

    def y(self, hz):
        g = np.log10(np.clip(np.asarray(hz, float), self.f_lo, self.f_hi))
        g0, g1 = np.log10(self.f_lo), np.log10(self.f_hi)
        return self.H * (1.0 - (g - g0) / (g1 - g0))

    def xy(self, omega_rad_s, hz) -> np.ndarray:
        """(n, 2) scene points of (Omega, frequency) pairs."""
        om, f = np.broadcast_arrays(np.asarray(omega_rad_s, float), np.asarray(hz, float))
        return np.column_stack([self.x(om), self.y(f)])

    @classmethod
    def bounds(cls):
        """(x range, y range) of the view: the plot with room for the labels (the same for
        every model: the blueprint fixes it before the zone map is known)."""
        return (-0.09 * cls.W, 1.32 * cls.W), (-0.33 * cls.H, 1.17 * cls.H)


def _axes_archetypes(rr, ax: CampbellAxes):
    """Frame, grid, tick labels and axis titles of the Campbell diagram."""
    W, H = ax.W, ax.H
    grid, labels, pos = [], [], []
    for om in _nice_ticks(ax.om_lo, ax.om_hi):
        x = float(ax.x(om))
        grid.append([[x, 0.0], [x, H]])
        pos += [[x, H + 0.01 * H], [x, H + 0.06 * H]]
        labels += [f'{om:.0f}', f'{om * ax.rpm_per_rad_s:.1f}']
    for f in _log_ticks(ax.f_lo, ax.f_hi):
        y = float(ax.y(f))
        grid.append([[0.0, y], [W, y]])
        pos.append([-0.04 * W, y - LABEL_DY * H])       # labels hang below their anchor
        labels.append(f'{f:g} Hz')
    pos += [[0.5 * W, H + 0.12 * H], [-0.06 * W, H + 0.01 * H], [-0.06 * W, H + 0.06 * H]]
    labels += ['mesh frequency Omega [rad/s] (upper row), wheel shaft [rpm] (lower row)',
               'rad/s', 'rpm']
    frame = [[[0, 0], [W, 0], [W, H], [0, H], [0, 0]]]
    return (rr.LineStrips2D(grid, colors=[(90, 90, 90, 120)], radii=rr.Radius.ui_points(0.5),
                            draw_order=1.0),
            rr.LineStrips2D(frame, colors=[(200, 200, 200)], radii=rr.Radius.ui_points(1.0),
                            draw_order=2.0),
            rr.Points2D(pos, labels=labels, radii=0.01, colors=[(230, 230, 230)],
                        show_labels=True))


def _pack_rows(spans, max_rows: int = 4) -> list:
    """Row index per (x0, x1) label span, so labels in one row do not overlap."""
    ends, rows = [], []
    for x0, x1 in spans:
        r = next((i for i, e in enumerate(ends) if e < x0), None)
        if r is None and len(ends) < max_rows:
            r = len(ends)
            ends.append(x1)
        elif r is None:                       # all rows taken: the one that ends first
            r = int(np.argmin(ends))
        ends[r] = x1
        rows.append(r)
    return rows


def _hatch(rr, spans, colors, height: float, step: float = 2.0, extra=()):
    """Fill of Omega bands: vertical lines ``step`` scene units apart over the height (one
    archetype per entity: ``extra`` strips, e.g. label leaders, are drawn thin with them)."""
    strips, cols = [], []
    for (x0, x1), c in zip(spans, colors):
        for x in np.arange(x0 + 0.5 * step, x1, step) if x1 - x0 > step else [0.5 * (x0 + x1)]:
            strips.append([[x, 0.0], [x, height]])
            cols.append(c)
    radii = [0.6 * step] * len(strips) + [rr.Radius.ui_points(0.5)] * len(extra)
    return rr.LineStrips2D(strips + list(extra), colors=cols + list(colors[:len(extra)]),
                           radii=radii, draw_order=0.5)


def zone_short_label(z) -> str:
    """A band's label: mode and harmonic (its colour is the kind: legend; the cause is in the
    zone table)."""
    return f'm{z.mode} k{z.harmonic:+d}'


class RerunLogger:
    """Writes an .rrd file (and optionally streams to a viewer at ``connect_url``).

    Parameters
    ----------
    path : path-like
        The first part's file; later parts are ``<stem>.<i>.rrd`` beside it.
    modes : list of int
        The monitored elastic modes (1-based, positive-frequency members).
    k_max : int
        Harmonics 0 < |k| <= k_max of the NF views.
    connect_url : str or None
        Also stream to a viewer at this gRPC url.
    rotate_s : float
        New part every ``rotate_s`` seconds of log time (0: never).
    flush_timeout_s : float
        > 0 (replay): wait that long for the sink at each flush tick; 0 (live): never wait.
    nf_error : float
        The ERROR threshold of NF (drawn with nf_warn of the zone map in the NF views).
    write_footer : bool or None
        Write the RRD footer (a manifest of every chunk, for random access) when a part is
        closed. The SDK keeps that manifest in memory while the part is open, ~0.4-2 KiB per
        chunk, i.e. ~0.4 MiB/min for the live node's ~10 entities flushed every 2 s; so the
        live node (``flush_timeout_s`` = 0, the default None) writes none and its memory stays
        flat however long it runs. Each of its parts gets the footer when it is closed
        (:func:`finish_part`: ``rerun rrd optimize``, which also compacts the chunks, ~3x
        smaller); a part the process could not finish (killed) loads all the same, without
        random access. A replay (a bounded run) writes the footer itself.
    """

    FINISH_TIMEOUT_S = 3.0      # compacting a closed live part (inside the node's 5 s close)
    FLUSH_TICK_S = 2.0          # batching tick, wall clock and log time
    OFFLINE_FLUSH_S = 60.0      # a replay's flush in log time (each costs ~2 ms; 1 min of
                                # log time is well under a MiB)
    OMEGA_PERIOD_S = 0.1        # speed at 10 Hz of log time (the bag has every sample)
    NOW_PERIOD_S = 1.0          # operating point on the Campbell diagram at 1 Hz
    THRESHOLD_PERIOD_S = 2.0    # the NF threshold lines: a point per batching tick

    def __init__(self, path, modes, k_max: int = 3, connect_url: str | None = None,
                 application_id: str = 'gear_modal_ros', rotate_s: float = 3600.0,
                 flush_timeout_s: float = 0.0, nf_error: float = 0.3,
                 write_footer: bool | None = None, stages=(), pairs=()):
        _quiet_footer_warning()
        import rerun as rr
        self.rr = rr
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.modes = list(modes)
        self.stages = list(stages) if len(stages) > 1 else []   # a drivetrain's stages
        self.pairs = list(pairs)                                  # its cross-stage pairs
        self.k_max = k_max
        self.nf_error = float(nf_error)
        self.nf_warn = 1.0
        self.connect_url = connect_url
        self.application_id = application_id
        self.recording_id = str(uuid.uuid4())
        self.rotate_s = float(rotate_s)
        # > 0 (replay): wait for the sink, so a fast producer cannot queue data without bound;
        # 0 (live node): never block the monitoring thread on the viewer log
        self.flush_timeout_s = float(flush_timeout_s)
        self.write_footer = (self.flush_timeout_s > 0 if write_footer is None
                             else bool(write_footer))
        self.paths: list[Path] = []
        self.closed = False
        self.finish_error = ''                  # why the last part has no footer ('' if it has)
        self._finishing: list[threading.Thread] = []     # earlier parts being finished
        self.axes: CampbellAxes | None = None
        self.rpm_per_rad_s = float('nan')
        self._static: dict[str, list] = {}      # entity -> archetypes, re-logged in each part
        self._levels: dict[str, Level] = {}     # mode label -> level now
        self._now = None                        # (Omega, frequencies) of the operating point
        self._ref_hz = None                     # time-invariant frequencies, once styled
        self._part_start_ns = None
        self._t0_ns: int | None = None          # first log time: origin of the run time
        self._last_ns: dict[str, int] = {}      # rate limits in log time: what -> last time
        # a replay's scalar series buffered as columns: entity -> ([t_ns], [values]); one
        # send_columns per entity and flush instead of a log call per row (~0.1 ms each)
        self._cols: dict[str, tuple[list, list]] = {}
        self._open_part()

    # ---- parts, time, static content
    def _open_part(self):
        rr = self.rr
        i = len(self.paths)
        path = self.path if i == 0 else self.path.with_name(f'{self.path.stem}.{i}.rrd')
        cfg = rr.ChunkBatcherConfig(flush_tick=self.FLUSH_TICK_S, flush_num_bytes=8 << 20,
                                    flush_num_rows=1 << 20)
        self.rec = rr.RecordingStream(self.application_id, recording_id=self.recording_id,
                                      batcher_config=cfg)
        sinks = [rr.FileSink(str(path), write_footer=self.write_footer)]
        if self.connect_url:                 # tee: the file keeps everything the viewer sees
            sinks.append(rr.GrpcSink(self.connect_url))
        self.rec.set_sinks(*sinks, default_blueprint=blueprint(self.modes, self.k_max, self.stages,
                                                               self.pairs))
        self.paths.append(path)
        for entity, archetypes in self._static.items():
            self.rec.log(entity, *archetypes, static=True)

    def _log_static(self, entity: str, *archetypes):
        """Log static content and keep it for the next parts."""
        self._static[entity] = list(archetypes)
        self.rec.log(entity, *archetypes, static=True)

    def _due(self, what: str, t_ns: int, period_s: float) -> bool:
        """At most once per ``period_s`` of log time (slightly earlier log times are not due;
        after a time reversal the period restarts on the new time line)."""
        last = self._last_ns.get(what)
        if last is not None and (t_ns - last) * 1e-9 < period_s and not went_back(t_ns, last):
            return False
        self._last_ns[what] = t_ns
        return True

    def _time(self, t_ns: int):
        """Log time ``t_ns`` for the next log calls (a new part, a flush when due)."""
        self._advance(t_ns)
        self.rec.set_time('time', timestamp=np.datetime64(int(t_ns), 'ns'))

    def _scalars(self, entity: str, t_ns: int, values):
        """A row of the scalar series ``entity`` at ``t_ns``: logged at once live (a viewer
        sees the last rows before a dropout), sent with the next flush in a replay."""
        if self.flush_timeout_s <= 0:
            self._time(t_ns)
            self.rec.log(entity, self.rr.Scalars(np.asarray(values, float).ravel()))
            return
        self._advance(t_ns)
        ts, rows = self._cols.setdefault(entity, ([], []))
        ts.append(int(t_ns))
        rows.append(np.asarray(values, float).ravel())

    def _send_columns(self):
        """The buffered scalar rows to the recording: one ``send_columns`` per entity."""
        rr, cols, self._cols = self.rr, self._cols, {}
        for entity, (ts, rows) in cols.items():
            lengths = [len(r) for r in rows]
            self.rec.send_columns(
                entity, indexes=[rr.TimeColumn('time', timestamp=np.array(ts, 'datetime64[ns]'))],
                columns=rr.Scalars.columns(scalars=np.concatenate(rows)).partition(lengths))

    def _advance(self, t_ns: int):
        if self._t0_ns is None:
            self._t0_ns = t_ns
        if self._part_start_ns is None:
            self._part_start_ns = t_ns
        elif self.rotate_s > 0 and (t_ns - self._part_start_ns) * 1e-9 >= self.rotate_s:
            self._send_columns()                # the rows before the new part's start
            self.rec.flush()
            self.rec.disconnect()
            if not self.write_footer:          # off the monitoring thread: it may take a while
                th = threading.Thread(target=finish_part, args=(self.paths[-1], 60.0),
                                      name='gear_modal_rrd_finish', daemon=True)
                th.start()
                self._finishing = [t for t in self._finishing if t.is_alive()] + [th]
            self._open_part()
            self._part_start_ns = t_ns
        if self._due('flush', t_ns, self.OFFLINE_FLUSH_S if self.flush_timeout_s > 0
                      else self.FLUSH_TICK_S):
            # also flush by log time: a fast replay would otherwise queue ~1 tick of data per
            # wall-clock tick (tens of MiB); blocking gives the producer back-pressure
            try:
                self._send_columns()
                self.rec.flush(timeout_sec=self.flush_timeout_s)
            except Exception as exc:  # noqa: BLE001 - full or stalled storage
                if self.flush_timeout_s > 0:
                    self.flush_timeout_s = 0.0          # never wait again
                    raise RuntimeError(f'Rerun log stalled ({exc}); no longer waiting for '
                                       'it') from None

    def _harmonics(self, n: int):
        km = min(self.k_max, n)
        return [k for k in range(-km, km + 1) if k]

    def _mode_names(self, reference_hz) -> list[str]:
        return [f'mode {j} ({reference_hz[j - 1]:.0f} Hz)' for j in self.modes]

    # ---- static content: zone map, Campbell diagram, mode shapes
    def log_zones(self, zone_map, rpm_per_rad_s: float, monitored_range_rad_s=None,
                  nf_error: float | None = None):
        """The zone map: Campbell diagram (modes, mesh orders, zone bands) and zone tables.

        Parameters
        ----------
        zone_map : ZoneMap
        rpm_per_rad_s : float
            Wheel-shaft rpm per rad/s of mesh frequency.
        monitored_range_rad_s : (float, float) or None
            Zones outside it are informational (grey, in their own table); None: the map's
            range.
        nf_error : float or None
            The ERROR threshold drawn in the NF views (None: keep the one given before).
        """
        rr = self.rr
        lo, hi = monitored_range_rad_s or zone_map.omega_range
        self.rpm_per_rad_s = float(rpm_per_rad_s)
        self.nf_warn = float(zone_map.settings.nf_warn)
        if nf_error is not None:
            self.nf_error = float(nf_error)
        orders = tuple(range(1, int(zone_map.settings.zone_k_forced) + 1)) or MESH_ORDERS
        lines = _order_specs(orders, getattr(zone_map, 'scales', None))
        ax = CampbellAxes.for_zone_map(zone_map, self.modes, rpm_per_rad_s,
                                       [m for m, _, _ in lines])
        self.axes = ax
        self._style_nf(zone_map.reference_hz, zone_map.settings.harmonics)
        # a modulation zone is informational wherever it lies (it never raises a level)
        monitored = [z for z in zone_map.zones if z.monitorable and z.omega_hi_rad_s >= lo
                     and z.omega_lo_rad_s <= hi]
        info = [z for z in zone_map.zones if z not in monitored]
        grid, frame, labels = _axes_archetypes(rr, ax)
        self._log_static('campbell/axes', grid)
        self._log_static('campbell/frame', frame)
        self._log_static('campbell/axes/labels', labels)
        self._log_static('campbell/monitored_range', *self._range_shading(lo, hi))
        self._log_static('campbell/zones/monitored', *self._zone_bands(monitored, True))
        self._log_static('campbell/zones/informational', *self._zone_bands(info, False))
        self._log_static('campbell/modes', self._mode_lines(zone_map))
        self._log_static('campbell/mesh_orders', *self._order_lines(lines))
        self._log_static('campbell/legend', self._legend(monitored + info))
        self._now_style()
        self._log_static('zones/monitored', rr.TextDocument(
            _zone_table(monitored, rpm_per_rad_s, f'Zones in the monitored range {lo:.0f}..'
                        f'{hi:.0f} rad/s ({lo * rpm_per_rad_s:.1f}..{hi * rpm_per_rad_s:.1f} '
                        f'rpm)'), media_type='text/markdown'))
        self._log_static('zones/informational', rr.TextDocument(
            _zone_table(info, rpm_per_rad_s, 'Informational zones (outside the monitored '
                        'range, or modulation without a family coincidence: reported, never '
                        'warned)'), media_type='text/markdown'))

    def _band(self, z_lo, z_hi):
        """(x0, x1) of an Omega interval in scene units, at least 0.4 % of the width wide."""
        ax = self.axes
        x0, x1 = float(ax.x(max(z_lo, ax.om_lo))), float(ax.x(min(z_hi, ax.om_hi)))
        pad = max(0.0, 0.002 * ax.W - 0.5 * (x1 - x0))
        return x0 - pad, x1 + pad

    def _zone_bands(self, zones, labelled: bool):
        """Shaded Omega bands (boxes over the plot height), labelled above the plot; every
        archetype even without zones, so a rebuilt map replaces all of the old one."""
        rr, ax = self.rr, self.axes
        zones = sorted(zones, key=lambda z: z.omega_lo_rad_s)
        spans = [self._band(z.omega_lo_rad_s, z.omega_hi_rad_s) for z in zones]
        colors = [_rgba(kind_color(z.kind) if labelled else _GREY, 70 if labelled else 40)
                  for z in zones]
        out = [rr.Boxes2D(mins=np.array([[x0, 0.0] for x0, _ in spans]).reshape(-1, 2),
                          sizes=np.array([[x1 - x0, ax.H] for x0, x1 in spans]).reshape(-1, 2),
                          colors=colors, radii=rr.Radius.ui_points(0.5), draw_order=3.0)]
        if labelled:
            text = [zone_short_label(z) for z in zones]
            mids = [0.5 * (x0 + x1) for x0, x1 in spans]
            rows = _pack_rows([(m - 7.0 * len(t) - 15, m + 7.0 * len(t) + 15)
                               for m, t in zip(mids, text)], max_rows=ZONE_LABEL_ROWS)
            pos = [[m, -0.025 * ax.H - 0.04 * ax.H * r] for m, r in zip(mids, rows)]
            leaders = [[[m, p[1]], [m, 0.0]] for m, p in zip(mids, pos)]
            out.append(_hatch(rr, spans, colors, ax.H, extra=leaders))
            out.append(rr.Points2D(np.array(pos).reshape(-1, 2), labels=text, radii=0.01,
                                   show_labels=True,
                                   colors=[kind_color(z.kind) for z in zones], draw_order=9.0))
        return out

    def _range_shading(self, lo, hi):
        """Grey over the parts of the axis outside the monitored range."""
        rr, ax = self.rr, self.axes
        boxes = [(ax.om_lo, lo), (hi, ax.om_hi)]
        boxes = [(float(ax.x(a)), float(ax.x(b))) for a, b in boxes if b > a]
        return [_hatch(rr, boxes, [(70, 70, 70, 90)] * len(boxes), ax.H, step=4.0),
                rr.Boxes2D(mins=np.array([[x0, 0.0] for x0, _ in boxes]).reshape(-1, 2),
                           sizes=np.array([[x1 - x0, ax.H] for x0, x1 in boxes]).reshape(-1, 2),
                           colors=[(110, 110, 110, 60)], labels=['outside the monitored range']
                           * len(boxes), show_labels=False, draw_order=0.2)]

    def _mode_lines(self, zone_map):
        """Basis eigenfrequencies of the monitored modes over the zone map's sweep."""
        ax, om = self.axes, zone_map.omega_rad_s
        names = self._mode_names(zone_map.reference_hz)
        strips = [ax.xy(om, np.abs(zone_map.eigenvalues[:, j - 1].imag) / TWO_PI)
                  for j in self.modes]
        return self.rr.LineStrips2D(strips, labels=names, show_labels=False,
                                    colors=[mode_color(i) for i in range(len(self.modes))],
                                    radii=self.rr.Radius.ui_points(2.0), draw_order=6.0)

    def _order_lines(self, lines):
        """The mesh-order lines of :func:`_order_specs`."""
        ax = self.axes
        om = np.linspace(ax.om_lo, ax.om_hi, 200)
        strips = [ax.xy(om, m * om / TWO_PI) for m, _, _ in lines]
        ends = [s[-1] + [0.03 * ax.W, -LABEL_DY * ax.H] for s in strips]
        return (self.rr.LineStrips2D(strips, labels=[name for _, _, name in lines],
                                     show_labels=False, colors=[(170, 170, 170)],
                                     radii=self.rr.Radius.ui_points(0.8), draw_order=5.0),
                self.rr.Points2D(ends, labels=[t for _, t, _ in lines], radii=0.01,
                                 colors=[(190, 190, 190)], show_labels=True))

    def _legend(self, zones):
        """Right of the plot: the mode names, the mesh orders, the zone kinds present."""
        ax, rr = self.axes, self.rr
        x, y, dy = 1.19 * ax.W, 0.02 * ax.H, 0.07 * ax.H
        names = self._mode_names(self._ref_hz) if self._ref_hz is not None else []
        items = [(n, mode_color(i)) for i, n in enumerate(names)]
        items.append(('k x mesh (grey)', (170, 170, 170)))
        kinds = list(dict.fromkeys(z.kind for z in zones))
        items += [(f'zone: {k}', kind_color(k)) for k in kinds]
        items += [('zone, informational', _GREY), ('now (colour: level)',
                                                    _LEVEL_COLORS[Level.OK])]
        return rr.Points2D([[x, y + i * dy] for i in range(len(items))],
                           labels=[t for t, _ in items], colors=[c for _, c in items],
                           radii=rr.Radius.ui_points(5.0), show_labels=True)

    def log_mode_shapes(self, basis, dof_names=None):
        """One shape per monitored mode over the DOFs (static): the mean over one mesh period
        of the displacement part of r_j(theta), phase-aligned and normalised to 1, with its
        range over the period as a band."""
        rr = self.rr
        th = np.linspace(0, TWO_PI, 73)[:-1]
        shapes = basis.mode_shapes(th)                      # (T, N, 2N)
        n_dof = shapes.shape[1]
        names = list(dof_names or [f'q{i + 1}' for i in range(n_dof)])[:n_dof]
        row_h = SHAPE_ROW
        x = np.linspace(0.0, SHAPE_WIDTH, n_dof)
        for r, j in enumerate(self.modes):
            mean, lo, hi = _shape_profile(shapes[:, :, j - 1])
            base = r * row_h
            y = lambda v: base - 0.35 * row_h * v  # noqa: E731
            band = [np.column_stack([x, y(lo)]), np.column_stack([x, y(hi)])]
            label = f'mode {j} ({basis.reference_hz[j - 1]:.0f} Hz)'
            self._log_static(f'mode_shapes/mode_{j}', rr.LineStrips2D(
                [np.column_stack([x, y(mean)])] + band + [[[x[0], base], [x[-1], base]]],
                colors=[mode_color(r), _rgba(mode_color(r), 110), _rgba(mode_color(r), 110),
                        (110, 110, 110)],
                radii=[rr.Radius.ui_points(2.5), rr.Radius.ui_points(0.8),
                       rr.Radius.ui_points(0.8), rr.Radius.ui_points(0.5)]),
                rr.Points2D(np.column_stack([x, y(mean)]), colors=[mode_color(r)],
                            radii=rr.Radius.ui_points(4.0)))
            self._log_static(f'mode_shapes/mode_{j}/label', rr.Points2D(
                [[0.5 * SHAPE_WIDTH, base - 0.62 * row_h]], labels=[label],
                colors=[mode_color(r)], radii=0.01, show_labels=True))
        bottom = (len(self.modes) - 0.55) * row_h
        self._log_static('mode_shapes/dofs', rr.Points2D(
            np.column_stack([x, np.full(n_dof, bottom)]), labels=names, radii=0.01,
            colors=[(220, 220, 220)], show_labels=True))
        self._log_static('mode_shapes/note', rr.Points2D(
            [[0.5 * SHAPE_WIDTH, bottom + 0.22 * row_h]], radii=0.01, colors=[(170, 170, 170)],
            labels=[f'mean over a mesh period (thin: range)\nOmega {basis.omega_rad_s:.0f} '
                    f'rad/s, n = {basis.n}'], show_labels=True))

    def _style_nf(self, reference_hz, n: int):
        rr = self.rr
        self._ref_hz = np.asarray(reference_hz)
        names = self._mode_names(reference_hz)
        self._log_static('nf/worst', rr.SeriesLines(
            names=names,
            colors=[mode_color(i) for i in range(len(names))], widths=1.5))
        self._log_static('nf/thresholds', rr.SeriesLines(
            names=[f'warn NF {self.nf_warn:g}', f'error NF {self.nf_error:g}'],
            colors=[_LEVEL_COLORS[Level.WARN], _LEVEL_COLORS[Level.ERROR]], widths=1.0))
        for p in self.pairs:
            self._log_static(f'nf/cross/{p}', rr.SeriesLines(
                names=names, colors=[mode_color(i) for i in range(len(names))], widths=1.5))
        for st in self.stages:
            self._log_static(f'nf/stage/{st}', rr.SeriesLines(
                names=names, colors=[mode_color(i) for i in range(len(names))], widths=1.5))
        for j in self.modes:
            ks = self._harmonics(n)
            series = ([f'{stage_name(st)} k={k:+d}' for st in self.stages for k in ks]
                      or [f'k={k:+d}' for k in ks])
            self._log_static(f'nf/mode_{j}', rr.SeriesLines(
                names=series, widths=1.0, colors=[mode_color(i) for i in range(len(series))]))
        self._log_static('speed', rr.SeriesLines(
            names=['mesh frequency Omega [rad/s]', 'wheel shaft [rpm]'],
            colors=[(120, 180, 255), (255, 210, 90)], widths=1.5))

    # ---- temporal content
    def omega_due(self, t_ns: int) -> bool:
        """A speed row at ``t_ns`` would be kept (:meth:`log_omega`'s rate limit; the caller
        may ask on another thread first: the check is then done once, here)."""
        return self._due('omega', t_ns, self.OMEGA_PERIOD_S)

    def log_omega(self, t_ns: int, omega: float, due: bool = False):
        """Omega [rad/s] and the wheel shaft [rpm] (rate-limited in log time; ``due``: the
        caller already asked :meth:`omega_due`)."""
        if not (due or self.omega_due(t_ns)):
            return
        self._scalars('speed', t_ns, (omega, omega * self.rpm_per_rad_s))

    def log_basis(self, t_ns: int, basis):
        """NF now (log10, per mode and harmonic, the worst, the thresholds) and the operating
        point on the Campbell diagram."""
        rr = self.rr
        if self._ref_hz is None:
            self._style_nf(basis.reference_hz, basis.n)
        idx = np.asarray(self.modes) - 1
        cols = basis.n + np.asarray(self._harmonics(basis.n))
        nf = basis.nf if self.stages else basis.nf[None]           # (S, 2N, 2n+1)
        lg = np.log10(np.clip(nf[:, idx][:, :, cols], *NF_CLIP))   # (S, modes, harmonics)
        for row, j in enumerate(self.modes):
            self._scalars(f'nf/mode_{j}', t_ns, lg[:, row])
        for i, st in enumerate(self.stages):
            self._scalars(f'nf/stage/{st}', t_ns, lg[i].min(axis=1))
        self._scalars('nf/worst', t_ns, lg.min(axis=(0, 2)))
        for pair, b in getattr(basis, 'cross', {}).items():
            rigid = len(basis.reference_hz) - b.nf.shape[0]     # lattice: elastic labels
            self._scalars(f'nf/cross/{pair}', t_ns, _cross_worst(b, idx - rigid))
        thresholds = self._due('thresholds', t_ns, self.THRESHOLD_PERIOD_S)
        now = self.axes is not None and self._due('now', t_ns, self.NOW_PERIOD_S)
        if thresholds or now:                   # logged directly: at this log time
            self._time(t_ns)
        if thresholds:
            self.rec.log('nf/thresholds', rr.Scalars(np.log10([self.nf_warn, self.nf_error])))
        if now:
            self._log_now(basis.omega_rad_s, basis.frequencies_hz[idx])

    def _log_now(self, omega: float, f_hz):
        rr, ax = self.rr, self.axes
        self._now = (omega, f_hz)
        om = min(max(omega, ax.om_lo), ax.om_hi)
        levels = [self._levels.get(n, Level.OK) for n in self._mode_names(self._ref_hz)]
        x = float(ax.x(om))
        worst = max(levels, default=Level.OK)
        text = (f'now: Omega {omega:.1f} rad/s = wheel shaft {omega * self.rpm_per_rad_s:.1f} '
                f'rpm, {_TEXT_LEVEL.get(worst, level_name(worst))}')
        # only what moves: the style is static (_now_style), fewer columns per row
        self.rec.log('campbell/now', rr.Points2D.from_fields(
            positions=ax.xy(np.full(len(f_hz), om), np.abs(f_hz)),
            colors=[_LEVEL_COLORS.get(lv, _GREY) for lv in levels]),
            rr.LineStrips2D.from_fields(strips=[[[x, 0.0], [x, ax.H]]]))
        self.rec.log('campbell/now/status', rr.Points2D.from_fields(
            labels=[text], colors=[_LEVEL_COLORS.get(worst, _GREY)]))

    def _now_style(self):
        """Static style of the operating point and its status line (the part that does not
        move)."""
        rr, ax = self.rr, self.axes
        self._log_static('campbell/now', rr.Points2D.from_fields(
            radii=rr.Radius.ui_points(7.0), draw_order=10.0), rr.LineStrips2D.from_fields(
            colors=[(255, 255, 255)], radii=rr.Radius.ui_points(1.0), draw_order=8.0))
        self._log_static('campbell/now/status', rr.Points2D.from_fields(
            positions=[[0.25 * ax.W, -0.3 * ax.H]], radii=0.01, show_labels=True))

    def _run_time(self, t_ns: int) -> str:
        """``+h:mm:ss.ss`` since the recording's first log time (the text log's time)."""
        s = max(t_ns - (self._t0_ns or t_ns), 0) * 1e-9
        return f'+{int(s // 3600)}:{int(s % 3600 // 60):02d}:{s % 60:05.2f}'

    def _level_entity(self, label: str) -> str:
        """``levels/mode_<j>`` for a monitored mode's label, else ``levels/<label>``."""
        names = self._mode_names(self._ref_hz) if self._ref_hz is not None else []
        if label in names:
            return f'levels/mode_{self.modes[names.index(label)]}'
        return 'levels/' + ''.join(ch if ch.isalnum() else '_' for ch in label)

    def log_changes(self, t_ns: int, changes):
        """Level changes to ``levels/...`` (a lane each in the state timeline) and to
        ``warnings`` (levels by name; the first OK is not a change)."""
        self._time(t_ns)
        for c in changes:
            self._levels[c.label] = Level(c.new)
            entity = self._level_entity(c.label)
            if entity not in self._static:
                self._log_static(entity, _level_states(self.rr))
            self.rec.log(entity, self.rr.StateChange(state=level_name(c.new)))
            if c.old == START and c.new == Level.OK:
                continue
            self.rec.log('warnings', self.rr.TextLog(
                f'{self._run_time(t_ns)}  {c.label}: {level_name(c.old)} -> '
                f'{level_name(c.new)}: {c.message}',
                level=_TEXT_LEVEL.get(Level(c.new), level_name(c.new))))
        if changes and self._now is not None:
            self._log_now(*self._now)              # the operating point's colours follow

    def log_text(self, t_ns: int, text: str, level: str = 'INFO', informational: bool = False):
        """A line in the ``warnings`` text log (zone events, rebuilds, failures), or in
        ``events/informational`` for zone events outside the monitored range."""
        self._time(t_ns)
        self.rec.log('events/informational' if informational else 'warnings',
                     self.rr.TextLog(f'{self._run_time(t_ns)}  {text}', level=level))

    def close(self):
        """Flush and close the recording (blocks until the file sink has it)."""
        if not self.closed:
            self.closed = True
            self._send_columns()
            self.rec.flush()
            self.rec.disconnect()
            if not self.write_footer:
                deadline = time.monotonic() + self.FINISH_TIMEOUT_S
                self.finish_error = finish_part(self.paths[-1], self.FINISH_TIMEOUT_S)
                for th in self._finishing:          # earlier parts: finished meanwhile
                    th.join(max(deadline - time.monotonic(), 0.0))

    def abandon(self):
        """The recording cannot be finished (storage stuck or full): do not let the SDK's
        exit handler wait for it, so the process ends in bounded time."""
        self.rr.unregister_shutdown()


def rerun_cli() -> str:
    """The ``rerun`` executable of this environment (else the one on PATH)."""
    exe = Path(sys.executable).parent / 'rerun'
    return str(exe) if exe.exists() else 'rerun'


#: free space a part's finishing leaves on its disk beyond the part's size [bytes]
FINISH_RESERVE_BYTES = 256 << 20


def finish_part(path, timeout_s: float) -> str:
    """Give a closed, footerless part its footer: ``rerun rrd optimize`` (the same data in
    fewer chunks, with the manifest) to a temporary file that then replaces the part.

    Returns
    -------
    str
        '' on success, else why the part was left as it is (still a valid, loadable RRD).
    """
    path = Path(path)
    tmp = path.with_name(path.name + '.finishing')
    try:
        free = shutil.disk_usage(path.parent).free
        if free < path.stat().st_size + FINISH_RESERVE_BYTES:
            # never the one to fill a disk the bag still writes to
            return f'{path.name} left without its footer: {free >> 20} MiB free on its disk'
        r = subprocess.run([rerun_cli(), 'rrd', 'optimize', '-o', str(tmp), str(path)],
                           capture_output=True, text=True, timeout=timeout_s)
        if r.returncode != 0 or not tmp.exists():
            raise OSError(r.stderr.strip().splitlines()[-1] if r.stderr.strip()
                          else f'exit {r.returncode}')
        os.replace(tmp, path)
        return ''
    except (OSError, subprocess.SubprocessError) as exc:
        tmp.unlink(missing_ok=True)
        return f'{path.name} left without its footer: {exc}'


def _quiet_footer_warning():
    """The SDK warns about every part without a footer (a choice made here, see
    ``write_footer``); keep its other warnings. Only before rerun is imported, and only if
    the user did not set RUST_LOG."""
    if 'rerun' not in sys.modules and 'RUST_LOG' not in os.environ:
        os.environ['RUST_LOG'] = 'warn,re_log_encoding::rrd::file_sink=error'


def _level_states(rr):
    """Names and colours of the levels in the state timeline."""
    return rr.StateConfiguration(values=[lv.name for lv in Level],
                                 colors=[_LEVEL_COLORS[lv] for lv in Level])


def _shape_profile(s: np.ndarray):
    """(mean, min, max) over theta of Re(e^(-i phi) s(theta)) / max|mean|, (N,) each.

    ``s`` is (T, N) complex; phi is the phase of the mean's largest component, so the mean
    is real where it matters and its largest component is +1.
    """
    mean = s.mean(axis=0)
    i = int(np.argmax(np.abs(mean)))
    scale = mean[i] if abs(mean[i]) > 0 else 1.0
    r = (s / scale).real
    return (mean / scale).real, r.min(axis=0), r.max(axis=0)


def _zone_table(zones, rpm_per_rad_s: float, title: str) -> str:
    """Markdown table of zones: one row per zone, every column short but the cause."""
    if not zones:
        return f'**{title}**\n\nnone'
    growth = any(np.isfinite(z.growth_rate_per_s) for z in zones)
    head = ['mode', 'kind', 'Omega [rad/s]', 'shaft [rpm]', 'NF min'] + (
        ['growth [1/s]'] if growth else []) + ['cause']
    lines = [f'**{title}**', '', '| ' + ' | '.join(head) + ' |', '|---' * len(head) + '|']
    for z in sorted(zones, key=lambda z: z.omega_lo_rad_s):
        row = [f'{z.mode} ({z.mode_hz:.0f} Hz)', z.kind,
               _edges(z.omega_lo_rad_s, z.omega_hi_rad_s),
               _edges(z.omega_lo_rad_s * rpm_per_rad_s, z.omega_hi_rad_s * rpm_per_rad_s),
               _num(z.nf_min)] + ([_num(z.growth_rate_per_s)] if growth else []) + [z.cause]
        lines.append('| ' + ' | '.join(row) + ' |')
    return '\n'.join(lines)


def _num(v: float) -> str:
    return '-' if not np.isfinite(v) else f'{v:.3g}'


def _shape_bounds(n_modes: int):
    import rerun.blueprint as rrb
    return rrb.VisualBounds2D(x_range=(-0.2 * SHAPE_WIDTH, 1.2 * SHAPE_WIDTH),
                              y_range=(-0.7 * SHAPE_ROW, SHAPE_ROW * (n_modes - 0.1)))


def _edges(lo: float, hi: float) -> str:
    d = edge_decimals(lo, hi)
    return f'{lo:.{d}f}..{hi:.{d}f}'


def _cross_worst(lattice_basis, idx) -> np.ndarray:
    """log10 of the smallest NF_(j,k1,k2) with k1 k2 != 0 (the cross-stage members) of the
    elastic labels ``idx`` (0-based)."""
    nf, pts = lattice_basis.nf, lattice_basis.points
    cross = (pts[:, 0] != 0) & (pts[:, 1] != 0)
    return np.log10(np.clip(nf[np.asarray(idx)][:, cross].min(axis=1), *NF_CLIP))


def _order_specs(orders, scales=None) -> list:
    """(multiple of Omega, short label, name) of each mesh-order line: k Omega ('2x',
    '2 x mesh'), or for a drivetrain k Omega_s = k scale_s Omega of every stage ('2x high
    speed', '2 x high speed mesh')."""
    if not scales or len(scales) < 2:
        return [(float(k), f'{k}x', f'{k} x mesh') for k in orders]
    return [(k * float(c), f'{k}x {stage_name(st)}', f'{k} x {stage_name(st)} mesh')
            for st, c in scales.items() for k in orders]


def _nf_tabs(modes, k_max, stages, pairs, whole, x_all) -> list:
    """The NF views: the worst per mode, per stage, per cross-stage pair, per mode."""
    import rerun.blueprint as rrb
    nf_axis = rrb.ScalarAxis(range=(-2.0, 4.0))       # legend in the empty top left

    def view(contents, name):
        return rrb.TimeSeriesView(origin='/nf', contents=[contents, '/nf/thresholds'], name=name,
                                  plot_legend=rrb.PlotLegend('LeftTop'), axis_y=nf_axis,
                                  time_ranges=whole, axis_x=x_all)
    return ([view('/nf/worst', f'log10 NF per mode, worst harmonic 0 < |k| <= {k_max} (below '
                  'the warn line: in a zone)')]
            + [view(f'/nf/stage/{st}', f'log10 NF per mode, {stage_name(st)} stage')
               for st in stages]
            + [view(f'/nf/cross/{p}', f'log10 NF per mode, cross-stage {p.replace(":", " x ")} '
                    '(k1 k2 != 0)') for p in pairs]
            + [view(f'/nf/mode_{j}', f'log10 NF mode {j}') for j in modes])


def blueprint(modes, k_max: int = 3, stages=(), pairs=()):
    """The default blueprint: Campbell diagram, NF and speed over the whole run, zone tables,
    warnings, mode shapes.

    Parameters
    ----------
    modes : list of int
        The monitored modes (one NF tab each).
    k_max : int
        Harmonics 0 < |k| <= k_max in the NF views.
    stages : list of str
        A drivetrain's stages (one NF tab each: the worst NF per mode of that stage's
        harmonics); empty for one stage.
    pairs : list of str
        Cross-stage pairs ``a:b`` (one NF tab each: the worst two-frequency NF per mode over
        the lattice points with k1 k2 != 0).
    """
    import rerun as rr
    import rerun.blueprint as rrb
    from rerun.blueprint.encodings import TimelineColumn
    inf = rrb.TimeRangeBoundary.infinite()
    whole = rrb.VisibleTimeRange('time', start=inf, end=inf)
    x_all = rrb.TimeAxis(view_range=rr.TimeRange(start=inf, end=inf))
    x_range, y_range = CampbellAxes.bounds()
    bounds = rrb.VisualBounds2D(x_range=x_range, y_range=y_range)
    nf_tabs = _nf_tabs(modes, k_max, stages, pairs, whole, x_all)
    campbell = rrb.Spatial2DView(origin='/campbell', name='Campbell diagram (x: mesh frequency '
                                 'Omega, y: frequency, log; bands: zones; white line: now)',
                                 visual_bounds=bounds, background=(12, 12, 16))
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                campbell,
                rrb.Vertical(rrb.Tabs(*nf_tabs),
                             rrb.StateTimelineView(origin='/levels', name='Levels over the run '
                                                   '(OK, WARN, ERROR, STALE)', time_view=x_all),
                             rrb.TimeSeriesView(origin='/speed', name='Speed: Omega [rad/s], '
                                                'wheel shaft [rpm]', time_ranges=whole,
                                                plot_legend=rrb.PlotLegend('LeftTop'),
                                                axis_x=x_all),
                             row_shares=[4, 4, 3]),
                column_shares=[3, 2]),
            rrb.Horizontal(
                rrb.Tabs(rrb.TextDocumentView(origin='/zones/monitored', name='Zones'),
                         rrb.TextDocumentView(origin='/zones/informational',
                                              name='Informational zones'),
                         rrb.TextLogView(origin='/events/informational',
                                         name='Informational zone events')),
                rrb.TextLogView(origin='/warnings', name='Warnings and zone events (time: '
                                'since the first sample)', columns=rrb.TextLogColumns(
                                    timeline_columns=[TimelineColumn('time', visible=False)],
                                    text_log_columns=['loglevel', 'body'])),
                rrb.Spatial2DView(origin='/mode_shapes', name='Mode shapes',
                                  visual_bounds=_shape_bounds(len(modes))),
                column_shares=[6, 4, 2]),
            row_shares=[3, 2]),
        rrb.TimePanel(timeline='time', play_state='following', state='collapsed'),
        collapse_panels=True,
    )
