"""The mode shapes: ``mode_shapes/mode_<j>``, one shape per monitored mode over the DOF names.

A shape is the mean over one mesh period of the displacement part of r_j(theta), rotated by
the phase of its largest component so it is real where it matters and normalised to 1 there,
with its range over the period as a band. The modes are rows of a 2D scene
``SHAPE_WIDTH`` wide, ``SHAPE_ROW`` high each.
"""
from __future__ import annotations

import numpy as np

from ...units import TWO_PI
from .style import mode_color, mode_names, rgba

__all__ = ['SHAPE_WIDTH', 'SHAPE_ROW', 'mode_shape_entities', 'shape_bounds']

SHAPE_WIDTH, SHAPE_ROW = 300.0, 120.0   # mode-shape scene: DOFs over the width, a row a mode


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


def _mode_row(rr, entity: str, shape, x, row: int, label: str) -> list:
    """The entities of one mode's row: ``entity`` (its shape, band and zero line) and
    ``<entity>/label``."""
    mean, lo, hi = _shape_profile(shape)
    base = row * SHAPE_ROW
    y = lambda v: base - 0.35 * SHAPE_ROW * v  # noqa: E731
    band = [np.column_stack([x, y(lo)]), np.column_stack([x, y(hi)])]
    color = mode_color(row)
    lines = rr.LineStrips2D(
        [np.column_stack([x, y(mean)])] + band + [[[x[0], base], [x[-1], base]]],
        colors=[color, rgba(color, 110), rgba(color, 110), (110, 110, 110)],
        radii=[rr.Radius.ui_points(2.5), rr.Radius.ui_points(0.8),
               rr.Radius.ui_points(0.8), rr.Radius.ui_points(0.5)])
    points = rr.Points2D(np.column_stack([x, y(mean)]), colors=[color],
                         radii=rr.Radius.ui_points(4.0))
    title = rr.Points2D([[0.5 * SHAPE_WIDTH, base - 0.62 * SHAPE_ROW]], labels=[label],
                        colors=[color], radii=0.01, show_labels=True)
    return [(entity, [lines, points]), (f'{entity}/label', [title])]


def mode_shape_entities(rr, basis, modes, dof_names=None) -> list:
    """The static mode-shape entities: ``mode_shapes/mode_<j>`` (shape and band),
    ``mode_shapes/mode_<j>/label``, the DOF names ``mode_shapes/dofs`` and a note.

    Parameters
    ----------
    rr : module
        The ``rerun`` SDK.
    basis : Basis
        A basis (``mode_shapes(theta)``, ``reference_hz``, ``omega_rad_s``, ``n``).
    modes : list of int
        The monitored modes (1-based), a row each.
    dof_names : list of str or None
        Names of the DOFs (None: ``q1``, ``q2``, ...).

    Returns
    -------
    list of (str, list)
        (entity, archetypes) in the order they are logged.
    """
    shapes = basis.mode_shapes(np.linspace(0, TWO_PI, 73)[:-1])     # (T, N, 2N)
    n_dof = shapes.shape[1]
    names = list(dof_names or [f'q{i + 1}' for i in range(n_dof)])[:n_dof]
    x = np.linspace(0.0, SHAPE_WIDTH, n_dof)
    out = []
    for r, (j, label) in enumerate(zip(modes, mode_names(modes, basis.reference_hz))):
        out += _mode_row(rr, f'mode_shapes/mode_{j}', shapes[:, :, j - 1], x, r, label)
    bottom = (len(modes) - 0.55) * SHAPE_ROW
    out.append(('mode_shapes/dofs', [rr.Points2D(
        np.column_stack([x, np.full(n_dof, bottom)]), labels=names, radii=0.01,
        colors=[(220, 220, 220)], show_labels=True)]))
    out.append(('mode_shapes/note', [rr.Points2D(
        [[0.5 * SHAPE_WIDTH, bottom + 0.22 * SHAPE_ROW]], radii=0.01, colors=[(170, 170, 170)],
        labels=[f'mean over a mesh period (thin: range)\nOmega {basis.omega_rad_s:.0f} '
                f'rad/s, n = {basis.n}'], show_labels=True)]))
    return out


def shape_bounds(n_modes: int):
    """The mode-shape view's visual bounds: every row of ``n_modes`` modes and its labels.

    Parameters
    ----------
    n_modes : int
        The number of monitored modes.

    Returns
    -------
    rerun.blueprint.VisualBounds2D
    """
    import rerun.blueprint as rrb
    return rrb.VisualBounds2D(x_range=(-0.2 * SHAPE_WIDTH, 1.2 * SHAPE_WIDTH),
                              y_range=(-0.7 * SHAPE_ROW, SHAPE_ROW * (n_modes - 0.1)))
