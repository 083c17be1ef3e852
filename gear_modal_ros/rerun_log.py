"""Rerun logging of the monitor (adapter layer; rerun-sdk 0.41 API).

Entities (timeline ``time`` = message log time; ``mesh_frequency`` = Omega in mrad/s as a
sequence, for the Campbell view against mesh frequency):

- ``campbell/time/mode_<j>`` basis eigenfrequencies [Hz], ``campbell/time/mesh_x<k>`` k Omega;
- ``campbell/omega/...`` the same on the ``mesh_frequency`` timeline;
- ``nf/mode_<j>/k_p<k>``, ``k_m<k>`` NF_(j,+k), NF_(j,-k) for |k| <= k_max;
- ``mode_shapes/mode_<j>`` displacement part of r_j(theta) over one mesh period (Fig. 7);
- ``zones`` the zone map as a markdown table;
- ``warnings`` state changes as a text log with levels;
- ``mesh_frequency`` Omega [rad/s].

A default blueprint with these views is stored in the recording (``save(..., default_blueprint)``).
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

LEVEL_TEXT = {0: 'INFO', 1: 'WARN', 2: 'ERROR', 3: 'WARN'}


def blueprint(modes):
    import rerun.blueprint as rrb
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                rrb.TimeSeriesView(origin='/campbell/time', name='Campbell vs time'),
                rrb.TimeSeriesView(origin='/campbell/omega', name='Campbell vs mesh frequency',
                                   time_ranges=None),
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin='/nf', name='Normalization factors'),
                rrb.Spatial2DView(origin='/mode_shapes', name='Mode shapes (one mesh period)'),
            ),
            rrb.Horizontal(
                rrb.TextDocumentView(origin='/zones', name='Zone map'),
                rrb.TextLogView(origin='/warnings', name='Warnings'),
                rrb.TimeSeriesView(origin='/mesh_frequency', name='Mesh frequency'),
            ),
        ),
        collapse_panels=True,
    )


class RerunLogger:
    """Writes an .rrd file (and optionally streams to a viewer at ``connect_url``)."""

    def __init__(self, path, modes, k_max: int = 3, connect_url: str | None = None,
                 application_id: str = 'gear_modal_ros'):
        import rerun as rr
        self.rr = rr
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.modes = list(modes)
        self.k_max = k_max
        self.rec = rr.RecordingStream(application_id)
        self.rec.save(str(self.path), default_blueprint=blueprint(self.modes))
        if connect_url:
            self.rec.connect_grpc(connect_url, default_blueprint=blueprint(self.modes))
        self._styled = False
        self.closed = False
        self._flushed = time.monotonic()

    FLUSH_EVERY_S = 1.0       # the SDK's batcher otherwise holds ~100 MiB per 10 min of logs

    def _time(self, t_ns: int, omega: float | None = None):
        now = time.monotonic()
        if now - self._flushed > self.FLUSH_EVERY_S:
            self._flushed = now
            self.rec.flush()
        self.rec.set_time('time', timestamp=np.datetime64(int(t_ns), 'ns'))
        if omega is not None:
            self.rec.set_time('mesh_frequency', sequence=int(round(omega * 1000)))

    def _style(self, basis):
        rr = self.rr
        for j in self.modes:
            name = f'mode {j} ({basis.reference_hz[j - 1]:.0f} Hz)'
            for base in ('campbell/time', 'campbell/omega'):
                self.rec.log(f'{base}/mode_{j}', rr.SeriesLines(names=name), static=True)
        for k in (1, 2, 3):
            for base in ('campbell/time', 'campbell/omega'):
                self.rec.log(f'{base}/mesh_x{k}', rr.SeriesLines(names=f'{k} x mesh', widths=0.5),
                             static=True)
        self._styled = True

    def log_zones(self, zone_map, rpm_per_rad_s: float):
        lines = ['| kind | mode | k | Omega lo..hi [rad/s] | rpm lo..hi | worst | NF min | '
                 'growth | cause |', '|---|---|---|---|---|---|---|---|---|']
        for z in zone_map.zones:
            lines.append(f'| {z.kind} | {z.label} | {z.harmonic:+d} | {z.omega_lo_rad_s:.2f}..'
                         f'{z.omega_hi_rad_s:.2f} | {z.omega_lo_rad_s * rpm_per_rad_s:.2f}..'
                         f'{z.omega_hi_rad_s * rpm_per_rad_s:.2f} | {z.omega_worst_rad_s:.2f} | '
                         f'{z.nf_min:.3g} | {z.growth_rate_per_s:.3g} | {z.cause} |')
        self.rec.log('zones', self.rr.TextDocument('\n'.join(lines), media_type='text/markdown'),
                     static=True)

    def log_omega(self, t_ns: int, omega: float):
        self._time(t_ns)
        self.rec.log('mesh_frequency', self.rr.Scalars(omega))

    def log_basis(self, t_ns: int, basis):
        rr = self.rr
        if not self._styled:
            self._style(basis)
        om = basis.omega_rad_s
        self._time(t_ns, om)
        f = basis.frequencies_hz
        for base in ('campbell/time', 'campbell/omega'):
            for j in self.modes:
                self.rec.log(f'{base}/mode_{j}', rr.Scalars(f[j - 1]))
            for k in (1, 2, 3):
                self.rec.log(f'{base}/mesh_x{k}', rr.Scalars(k * om / (2 * np.pi)))
        nf = basis.nf
        n = basis.n
        for j in self.modes:
            for k in range(-min(self.k_max, n), min(self.k_max, n) + 1):
                if k:
                    self.rec.log(f'nf/mode_{j}/{harmonic_path(k)}',
                                 rr.Scalars(min(nf[j - 1, n + k], 1e6)))
        th = np.linspace(0, 2 * np.pi, 73)
        shapes = basis.mode_shapes(th)                      # (T, N, 2N)
        for j in self.modes:
            s = shapes[:, :, j - 1].real
            s = s / max(np.abs(s).max(), 1e-300)
            strips = [np.column_stack([th, s[:, i]]) for i in range(s.shape[1])]
            self.rec.log(f'mode_shapes/mode_{j}', rr.LineStrips2D(
                strips, labels=[f'q{i + 1}' for i in range(s.shape[1])]))

    def log_changes(self, t_ns: int, changes):
        self._time(t_ns)
        for c in changes:
            if c.old == -1 and c.new == 0:
                continue
            self.rec.log('warnings', self.rr.TextLog(
                f'{c.label}: {_name(c.old)} -> {_name(c.new)}: {c.message}',
                level=LEVEL_TEXT.get(c.new, 'INFO')))

    def log_text(self, t_ns: int, text: str, level: str = 'INFO'):
        self._time(t_ns)
        self.rec.log('warnings', self.rr.TextLog(text, level=level))

    def close(self):
        if not self.closed:
            self.closed = True
            self.rec.flush()
            self.rec.disconnect()


def harmonic_path(k: int) -> str:
    """Entity-path name of harmonic k: k_p2 for +2, k_m1 for -1 ('+' is escaped in paths)."""
    return f'k_{"p" if k > 0 else "m"}{abs(k)}'


def _name(level: int) -> str:
    return {-1: 'START', 0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}.get(level, str(level))
