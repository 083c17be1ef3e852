"""The default blueprint: the viewer's layout of the recording.

It answers at a glance where the machine is, which zones are near, how the warnings evolved
and which mode shape is involved: the Campbell diagram beside the NF tabs (the worst per
mode; per stage and per cross-stage pair for a drivetrain; per mode), the level lanes and the
speed over the whole run; below them the zone tables, the warnings and the mode shapes.
"""
from __future__ import annotations

from ...monitor.zone_data import stage_name
from .campbell import CampbellAxes
from .shapes import shape_bounds

__all__ = ['blueprint']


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


def _bottom_row(n_modes: int):
    """Zone tables and informational events (tabs), the warnings, the mode shapes."""
    import rerun.blueprint as rrb
    from rerun.blueprint.encodings import TimelineColumn
    return rrb.Horizontal(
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
                          visual_bounds=shape_bounds(n_modes)),
        column_shares=[6, 4, 2])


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

    Returns
    -------
    rerun.blueprint.Blueprint
    """
    import rerun as rr
    import rerun.blueprint as rrb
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
            _bottom_row(len(modes)),
            row_shares=[3, 2]),
        rrb.TimePanel(timeline='time', play_state='following', state='collapsed'),
        collapse_panels=True,
    )
