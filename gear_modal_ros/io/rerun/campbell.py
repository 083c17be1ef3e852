"""The Campbell diagram: its scene geometry, the mesh-order lines and the zone bands.

The diagram is drawn in a 2D view against the mesh frequency Omega (a diagram over Omega is
not a time series): labelled axes with Omega [rad/s] and the wheel shaft [rpm] below it,
frequency [Hz] on a log axis, the modal frequency lines of the zone map's sweep, the mesh
orders k Omega / 2 pi (for a drivetrain every stage's k Omega_s), the zones as shaded Omega
bands coloured by their kind (a legend entry per kind, any kind) and labelled
``m<mode> k<harmonic>`` (monitored zones in colour, informational ones grey), and the
operating point now, coloured by each mode's level.

Everything here builds archetypes; the logger (:mod:`.logger`) logs them.
"""
from __future__ import annotations

import numpy as np

from ...monitor.levels import Level, level_name
from ...monitor.zone_data import stage_name
from ...units import TWO_PI
from .style import GREY, LEVEL_COLORS, TEXT_LEVEL, kind_color, mode_color, rgba

__all__ = ['CampbellAxes', 'CampbellScene', 'MESH_ORDERS', 'mesh_order_lines', 'split_zones',
           'zone_short_label']

MESH_ORDERS = (1, 2, 3)
ZONE_LABEL_ROWS = 6             # rows of zone labels above the Campbell plot
LABEL_DY = 0.025                # a 2D label hangs below its anchor: raise it by this * H
_ORDER_GREY = (170, 170, 170)   # the mesh-order lines and their legend entry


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
        """Axes covering the zone map's Omega range, its modes and the mesh orders.

        Parameters
        ----------
        zone_map : ZoneMap
            Its ``omega_range`` and the ``eigenvalues`` of its sweep.
        modes : list of int
            The monitored modes (1-based).
        rpm_per_rad_s : float
            Wheel-shaft rpm per rad/s of mesh frequency.
        orders : sequence of float
            Multiples of Omega drawn as mesh-order lines.

        Returns
        -------
        CampbellAxes
        """
        lo, hi = zone_map.omega_range
        f = np.abs(zone_map.eigenvalues.imag[:, np.asarray(modes) - 1]) / TWO_PI
        f_max = max(float(f.max()), max(orders) * hi / TWO_PI)
        f_min = min(float(f.min()), min(orders) * lo / TWO_PI)
        return cls((lo, hi), (max(f_min, 1e-3) / 1.6, f_max * 1.6), rpm_per_rad_s)

    def x(self, omega_rad_s):
        """Scene x of mesh frequencies [rad/s] (an array like ``omega_rad_s``)."""
        return (np.asarray(omega_rad_s, float) - self.om_lo) / (self.om_hi - self.om_lo) * self.W

    def y(self, hz):
        """Scene y of frequencies [Hz], clipped to the axis (an array like ``hz``)."""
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


def _span_boxes(rr, spans, height: float, **kwargs):
    """Boxes over the plot height, one per (x0, x1) span (none: an empty archetype)."""
    return rr.Boxes2D(mins=np.array([[x0, 0.0] for x0, _ in spans]).reshape(-1, 2),
                      sizes=np.array([[x1 - x0, height] for x0, x1 in spans]).reshape(-1, 2),
                      **kwargs)


def zone_short_label(z) -> str:
    """A band's label: mode and harmonic (its colour is the kind: legend; the cause is in the
    zone table).

    Parameters
    ----------
    z : Zone
        A zone of the zone map.

    Returns
    -------
    str
        ``m<mode> k<harmonic>``, e.g. ``m3 k+2``.
    """
    return f'm{z.mode} k{z.harmonic:+d}'


def _order_specs(orders, scales=None) -> list:
    """(multiple of Omega, short label, name) of each mesh-order line: k Omega ('2x',
    '2 x mesh'), or for a drivetrain k Omega_s = k scale_s Omega of every stage ('2x high
    speed', '2 x high speed mesh')."""
    if not scales or len(scales) < 2:
        return [(float(k), f'{k}x', f'{k} x mesh') for k in orders]
    return [(k * float(c), f'{k}x {stage_name(st)}', f'{k} x {stage_name(st)} mesh')
            for st, c in scales.items() for k in orders]


def mesh_order_lines(zone_map) -> list:
    """The mesh-order lines of a zone map: k = 1 .. its ``zone_k_forced`` (else
    :data:`MESH_ORDERS`), every stage's for a drivetrain.

    Parameters
    ----------
    zone_map : ZoneMap
        Its ``settings.zone_k_forced`` and, for a drivetrain, its stage ``scales``.

    Returns
    -------
    list of (float, str, str)
        (multiple of Omega, short label, name) per line.
    """
    orders = tuple(range(1, int(zone_map.settings.zone_k_forced) + 1)) or MESH_ORDERS
    return _order_specs(orders, getattr(zone_map, 'scales', None))


def split_zones(zones, monitored_range_rad_s) -> tuple[list, list]:
    """The monitored zones (monitorable, touching the monitored range) and the others.

    A modulation zone is informational wherever it lies (it never raises a level).

    Parameters
    ----------
    zones : list of Zone
        The zone map's zones.
    monitored_range_rad_s : (float, float)
        The monitored Omega range [rad/s].

    Returns
    -------
    (list of Zone, list of Zone)
        The monitored zones and the informational ones, each in the map's order.
    """
    lo, hi = monitored_range_rad_s
    monitored = [z for z in zones if z.monitorable and z.omega_hi_rad_s >= lo
                 and z.omega_lo_rad_s <= hi]
    return monitored, [z for z in zones if z not in monitored]


class CampbellScene:
    """The archetypes of the Campbell diagram on one set of axes.

    Each method returns ``(entity, [archetypes])`` pairs in the order they are logged.

    Parameters
    ----------
    rr : module
        The ``rerun`` SDK.
    axes : CampbellAxes
        The diagram's scene coordinates.
    names : list of str
        The monitored modes' labels (:func:`.style.mode_names`), in the order of the modes.
    """

    def __init__(self, rr, axes: CampbellAxes, names):
        self.rr, self.axes, self.names = rr, axes, list(names)

    def static(self, zone_map, modes, lines, zones, monitored_range_rad_s) -> list:
        """The diagram's static entities ``campbell/...``: axes, frame, the shading outside
        the monitored range, the zone bands, the mode and mesh-order lines, the legend.

        Parameters
        ----------
        zone_map : ZoneMap
            Its sweep (``omega_rad_s``, ``eigenvalues``) gives the mode lines.
        modes : list of int
            The monitored modes (1-based).
        lines : list of (float, str, str)
            The mesh-order lines (:func:`mesh_order_lines`).
        zones : (list of Zone, list of Zone)
            The monitored and the informational zones (:func:`split_zones`).
        monitored_range_rad_s : (float, float)
            The monitored Omega range [rad/s].

        Returns
        -------
        list of (str, list)
        """
        monitored, info = zones
        grid, frame, labels = _axes_archetypes(self.rr, self.axes)
        return [('campbell/axes', [grid]), ('campbell/frame', [frame]),
                ('campbell/axes/labels', [labels]),
                ('campbell/monitored_range', self._range_shading(*monitored_range_rad_s)),
                ('campbell/zones/monitored', self._zone_bands(monitored, True)),
                ('campbell/zones/informational', self._zone_bands(info, False)),
                ('campbell/modes', [self._mode_lines(zone_map, modes)]),
                ('campbell/mesh_orders', list(self._order_lines(lines))),
                ('campbell/legend', [self._legend(monitored + info)])]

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
        colors = [rgba(kind_color(z.kind) if labelled else GREY, 70 if labelled else 40)
                  for z in zones]
        out = [_span_boxes(rr, spans, ax.H, colors=colors, radii=rr.Radius.ui_points(0.5),
                           draw_order=3.0)]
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
                _span_boxes(rr, boxes, ax.H, colors=[(110, 110, 110, 60)],
                            labels=['outside the monitored range'] * len(boxes),
                            show_labels=False, draw_order=0.2)]

    def _mode_lines(self, zone_map, modes):
        """Basis eigenfrequencies of the monitored modes over the zone map's sweep."""
        ax, om = self.axes, zone_map.omega_rad_s
        strips = [ax.xy(om, np.abs(zone_map.eigenvalues[:, j - 1].imag) / TWO_PI)
                  for j in modes]
        return self.rr.LineStrips2D(strips, labels=self.names, show_labels=False,
                                    colors=[mode_color(i) for i in range(len(modes))],
                                    radii=self.rr.Radius.ui_points(2.0), draw_order=6.0)

    def _order_lines(self, lines):
        """The mesh-order lines of :func:`mesh_order_lines`, labelled at their right end."""
        ax = self.axes
        om = np.linspace(ax.om_lo, ax.om_hi, 200)
        strips = [ax.xy(om, m * om / TWO_PI) for m, _, _ in lines]
        ends = [s[-1] + [0.03 * ax.W, -LABEL_DY * ax.H] for s in strips]
        return (self.rr.LineStrips2D(strips, labels=[name for _, _, name in lines],
                                     show_labels=False, colors=[_ORDER_GREY],
                                     radii=self.rr.Radius.ui_points(0.8), draw_order=5.0),
                self.rr.Points2D(ends, labels=[t for _, t, _ in lines], radii=0.01,
                                 colors=[(190, 190, 190)], show_labels=True))

    def _legend(self, zones):
        """Right of the plot: the mode names, the mesh orders, the zone kinds present."""
        ax, rr = self.axes, self.rr
        x, y, dy = 1.19 * ax.W, 0.02 * ax.H, 0.07 * ax.H
        items = [(n, mode_color(i)) for i, n in enumerate(self.names)]
        items.append(('k x mesh (grey)', _ORDER_GREY))
        kinds = list(dict.fromkeys(z.kind for z in zones))
        items += [(f'zone: {k}', kind_color(k)) for k in kinds]
        items += [('zone, informational', GREY), ('now (colour: level)', LEVEL_COLORS[Level.OK])]
        return rr.Points2D([[x, y + i * dy] for i in range(len(items))],
                           labels=[t for t, _ in items], colors=[c for _, c in items],
                           radii=rr.Radius.ui_points(5.0), show_labels=True)

    def now_style(self) -> list:
        """Static style of the operating point and its status line (the part that does not
        move).

        Returns
        -------
        list of (str, list)
            ``campbell/now`` and ``campbell/now/status``.
        """
        rr, ax = self.rr, self.axes
        return [('campbell/now', [rr.Points2D.from_fields(
                    radii=rr.Radius.ui_points(7.0), draw_order=10.0),
                    rr.LineStrips2D.from_fields(colors=[(255, 255, 255)],
                                                radii=rr.Radius.ui_points(1.0),
                                                draw_order=8.0)]),
                ('campbell/now/status', [rr.Points2D.from_fields(
                    positions=[[0.25 * ax.W, -0.3 * ax.H]], radii=0.01, show_labels=True)])]

    def now(self, omega: float, f_hz, levels) -> list:
        """The operating point: Omega and the modal frequencies now, coloured by each mode's
        level, with a vertical line and a status line (only what moves: the style is
        static, :meth:`now_style`, fewer columns per row).

        Parameters
        ----------
        omega : float
            Mesh frequency now [rad/s] (drawn clipped to the axis).
        f_hz : array_like
            The monitored modes' frequencies now [Hz].
        levels : list of Level
            Each monitored mode's level now.

        Returns
        -------
        list of (str, list)
            ``campbell/now`` and ``campbell/now/status``.
        """
        rr, ax = self.rr, self.axes
        om = min(max(omega, ax.om_lo), ax.om_hi)
        x = float(ax.x(om))
        worst = max(levels, default=Level.OK)
        text = (f'now: Omega {omega:.1f} rad/s = wheel shaft {omega * ax.rpm_per_rad_s:.1f} '
                f'rpm, {TEXT_LEVEL.get(worst, level_name(worst))}')
        return [('campbell/now', [rr.Points2D.from_fields(
                    positions=ax.xy(np.full(len(f_hz), om), np.abs(f_hz)),
                    colors=[LEVEL_COLORS.get(lv, GREY) for lv in levels]),
                    rr.LineStrips2D.from_fields(strips=[[[x, 0.0], [x, ax.H]]])]),
                ('campbell/now/status', [rr.Points2D.from_fields(
                    labels=[text], colors=[LEVEL_COLORS.get(worst, GREY)])])]
