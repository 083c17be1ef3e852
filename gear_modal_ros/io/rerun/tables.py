"""The zone tables: ``zones/monitored`` and ``zones/informational`` (markdown documents).

One row per zone, every column short but the cause: mode, kind, the Omega interval [rad/s]
and the wheel shaft's [rpm], the smallest NF in the zone, the growth rate where the map has
one, the cause.
"""
from __future__ import annotations

import numpy as np

from ...monitor.zone_data import edge_decimals

__all__ = ['zone_table', 'zone_table_entities']


def _num(v: float) -> str:
    return '-' if not np.isfinite(v) else f'{v:.3g}'


def _edges(lo: float, hi: float) -> str:
    d = edge_decimals(lo, hi)
    return f'{lo:.{d}f}..{hi:.{d}f}'


def zone_table(zones, rpm_per_rad_s: float, title: str) -> str:
    """Markdown table of zones: one row per zone, every column short but the cause.

    Parameters
    ----------
    zones : list of Zone
        The zones of the table (sorted here by their lower Omega).
    rpm_per_rad_s : float
        Wheel-shaft rpm per rad/s of mesh frequency.
    title : str
        The table's heading (bold).

    Returns
    -------
    str
        The markdown text (``none`` under the title without zones).
    """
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


def zone_table_entities(rr, zones, rpm_per_rad_s: float, monitored_range_rad_s) -> list:
    """The two zone tables as static entities.

    Parameters
    ----------
    rr : module
        The ``rerun`` SDK.
    zones : (list of Zone, list of Zone)
        The monitored and the informational zones.
    rpm_per_rad_s : float
        Wheel-shaft rpm per rad/s of mesh frequency.
    monitored_range_rad_s : (float, float)
        The monitored Omega range [rad/s] (in the first table's title).

    Returns
    -------
    list of (str, list)
        ``zones/monitored`` and ``zones/informational``.
    """
    monitored, info = zones
    lo, hi = monitored_range_rad_s
    title = (f'Zones in the monitored range {lo:.0f}..{hi:.0f} rad/s '
             f'({lo * rpm_per_rad_s:.1f}..{hi * rpm_per_rad_s:.1f} rpm)')
    info_title = ('Informational zones (outside the monitored range, or modulation without a '
                  'family coincidence: reported, never warned)')
    return [('zones/monitored', [rr.TextDocument(zone_table(monitored, rpm_per_rad_s, title),
                                                 media_type='text/markdown')]),
            ('zones/informational', [rr.TextDocument(zone_table(info, rpm_per_rad_s,
                                                                info_title),
                                                     media_type='text/markdown')])]
