"""Colours and names shared by the views of the recording.

A mode has the same colour in every view (Campbell diagram, NF series, mode shapes), a zone
kind the same in its bands and the legend, a level the same in the state timeline and at the
operating point.
"""
from __future__ import annotations

import zlib

from ...monitor.levels import Level

__all__ = ['mode_color', 'kind_color', 'rgba', 'mode_names', 'LEVEL_COLORS', 'GREY',
           'TEXT_LEVEL']

_MODE_COLORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40),
                (148, 103, 189), (140, 86, 75), (227, 119, 194), (188, 189, 34),
                (23, 190, 207)]
_KIND_COLORS = {'parametric': (230, 120, 40), 'forced': (70, 140, 255),
                'instability': (235, 40, 40)}
#: colour of each level (state timeline, operating point)
LEVEL_COLORS = {Level.OK: (80, 200, 80), Level.WARN: (255, 170, 0),
                Level.ERROR: (255, 50, 50), Level.STALE: (150, 150, 150)}
#: colour of what is informational (zones outside the monitored range, unknown levels)
GREY = (140, 140, 140)
#: text-log level of each level
TEXT_LEVEL = {Level.OK: 'OK', Level.WARN: 'WARN', Level.ERROR: 'ERROR', Level.STALE: 'STALE'}


def mode_color(index: int) -> tuple:
    """Colour of the ``index``-th monitored mode (0-based), the same in every view.

    Parameters
    ----------
    index : int
        Position of the mode in the monitored modes.

    Returns
    -------
    tuple
        (r, g, b), 0..255.
    """
    return _MODE_COLORS[index % len(_MODE_COLORS)]


def kind_color(kind: str) -> tuple:
    """Colour of a zone kind; a kind without its own colour gets a stable one from its name.

    Parameters
    ----------
    kind : str
        The zone's kind (``parametric``, ``forced``, ``instability``, any other).

    Returns
    -------
    tuple
        (r, g, b), 0..255.
    """
    if kind in _KIND_COLORS:
        return _KIND_COLORS[kind]
    return _MODE_COLORS[zlib.crc32(kind.encode()) % len(_MODE_COLORS)]


def rgba(rgb, alpha: int) -> tuple:
    """``rgb`` with the opacity ``alpha`` (0..255).

    Parameters
    ----------
    rgb : tuple
        (r, g, b) or (r, g, b, a); a given a is replaced.
    alpha : int
        Opacity, 0..255.

    Returns
    -------
    tuple
        (r, g, b, alpha).
    """
    return (*rgb[:3], alpha)


def mode_names(modes, reference_hz) -> list[str]:
    """The label of each monitored mode, ``mode <j> (<f> Hz)``: series names, legend, levels.

    Parameters
    ----------
    modes : list of int
        The monitored modes (1-based).
    reference_hz : array_like
        Reference frequency of every mode [Hz] (0-based by mode - 1).

    Returns
    -------
    list of str
        One label per monitored mode.
    """
    return [f'mode {j} ({reference_hz[j - 1]:.0f} Hz)' for j in modes]
