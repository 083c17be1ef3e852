"""The time series: NF per mode, harmonic, stage and cross-stage pair, its thresholds, speed.

- ``nf/worst`` log10 of the smallest NF_(j,k), 0 < |k| <= k_max, per mode; ``nf/mode_<j>``
  log10 NF_(j,k) per harmonic (``k=+2``); ``nf/thresholds`` log10 nf_warn and nf_error;
- for a drivetrain (per-stage analysis) ``nf/stage/<stage>`` the smallest per mode of that
  stage's harmonics k Omega_s, ``nf/mode_<j>`` a series per stage and harmonic and
  ``nf/worst`` the smallest over the stages;
- ``nf/cross/<a:b>`` (with ``cross_stage_pairs``) log10 of the smallest two-frequency
  NF_(j,k1,k2), k1 k2 != 0, per mode: the cross-stage members;
- ``speed`` Omega [rad/s] and the wheel shaft [rpm].

Their styles (names, colours, widths) are static; their rows are temporal.
"""
from __future__ import annotations

import numpy as np

from ...monitor.levels import Level
from ...monitor.zone_data import stage_name
from .style import LEVEL_COLORS, mode_color, mode_names

__all__ = ['NF_CLIP', 'NfSeries', 'harmonics']

NF_CLIP = (1e-3, 1e3)           # log10 NF is drawn in [-3, 3]


def harmonics(k_max: int, n: int) -> list[int]:
    """The harmonics 0 < |k| <= min(k_max, n) of the NF views, ascending.

    Parameters
    ----------
    k_max : int
        The largest |k| shown.
    n : int
        The basis's harmonic order (it has harmonics -n..n).

    Returns
    -------
    list of int
    """
    km = min(k_max, n)
    return [k for k in range(-km, km + 1) if k]


def _cross_worst(lattice_basis, idx) -> np.ndarray:
    """log10 of the smallest NF_(j,k1,k2) with k1 k2 != 0 (the cross-stage members) of the
    elastic labels ``idx`` (0-based)."""
    nf, pts = lattice_basis.nf, lattice_basis.points
    cross = (pts[:, 0] != 0) & (pts[:, 1] != 0)
    return np.log10(np.clip(nf[np.asarray(idx)][:, cross].min(axis=1), *NF_CLIP))


class NfSeries:
    """Styles and rows of the NF and speed series of the monitored modes.

    Parameters
    ----------
    modes : list of int
        The monitored modes (1-based).
    k_max : int
        Harmonics 0 < |k| <= k_max of the NF views.
    stages : list of str
        A drivetrain's stages (empty for one stage).
    pairs : list of str
        Cross-stage pairs ``a:b``.
    nf_error : float
        The ERROR threshold of NF (``nf_warn`` comes with the zone map, 1 until then).

    Attributes
    ----------
    reference_hz : ndarray or None
        The modes' time-invariant frequencies once styled (:meth:`styles`), else None.
    """

    def __init__(self, modes, k_max: int, stages, pairs, nf_error: float):
        self.modes, self.k_max = list(modes), k_max
        self.stages, self.pairs = list(stages), list(pairs)
        self.nf_warn, self.nf_error = 1.0, float(nf_error)
        self.reference_hz = None

    def names(self) -> list[str]:
        """The modes' labels (:func:`.style.mode_names`); empty before :meth:`styles`."""
        return [] if self.reference_hz is None else mode_names(self.modes, self.reference_hz)

    def styles(self, rr, reference_hz, n: int) -> list:
        """The static styles of every series (and the mode labels from now on).

        Parameters
        ----------
        rr : module
            The ``rerun`` SDK.
        reference_hz : array_like
            Every mode's time-invariant frequency [Hz].
        n : int
            The basis's harmonic order.

        Returns
        -------
        list of (str, list)
            (entity, archetypes) in the order they are logged.
        """
        self.reference_hz = np.asarray(reference_hz)
        names = mode_names(self.modes, reference_hz)

        def per_mode(width):
            return rr.SeriesLines(names=names, widths=width,
                                  colors=[mode_color(i) for i in range(len(names))])
        out = [('nf/worst', [per_mode(1.5)]),
               ('nf/thresholds', [rr.SeriesLines(
                   names=[f'warn NF {self.nf_warn:g}', f'error NF {self.nf_error:g}'],
                   colors=[LEVEL_COLORS[Level.WARN], LEVEL_COLORS[Level.ERROR]], widths=1.0)])]
        out += [(f'nf/cross/{p}', [per_mode(1.5)]) for p in self.pairs]
        out += [(f'nf/stage/{st}', [per_mode(1.5)]) for st in self.stages]
        ks = harmonics(self.k_max, n)
        series = ([f'{stage_name(st)} k={k:+d}' for st in self.stages for k in ks]
                  or [f'k={k:+d}' for k in ks])
        out += [(f'nf/mode_{j}', [rr.SeriesLines(
            names=series, widths=1.0, colors=[mode_color(i) for i in range(len(series))])])
            for j in self.modes]
        out.append(('speed', [rr.SeriesLines(
            names=['mesh frequency Omega [rad/s]', 'wheel shaft [rpm]'],
            colors=[(120, 180, 255), (255, 210, 90)], widths=1.5)]))
        return out

    def rows(self, basis) -> list:
        """The NF rows of a basis: per mode and harmonic (and stage), per stage, the worst,
        per cross-stage pair; log10 of NF clipped to :data:`NF_CLIP`.

        Parameters
        ----------
        basis : Basis
            A basis (``nf`` (2N, 2n+1), or (S, 2N, 2n+1) for a drivetrain; ``cross``, the
            lattice bases of the cross-stage pairs, if any).

        Returns
        -------
        list of (str, ndarray)
            (entity, values) in the order they are logged.
        """
        idx = np.asarray(self.modes) - 1
        cols = basis.n + np.asarray(harmonics(self.k_max, basis.n))
        nf = basis.nf if self.stages else basis.nf[None]           # (S, 2N, 2n+1)
        lg = np.log10(np.clip(nf[:, idx][:, :, cols], *NF_CLIP))   # (S, modes, harmonics)
        out = [(f'nf/mode_{j}', lg[:, row]) for row, j in enumerate(self.modes)]
        out += [(f'nf/stage/{st}', lg[i].min(axis=1)) for i, st in enumerate(self.stages)]
        out.append(('nf/worst', lg.min(axis=(0, 2))))
        for pair, b in getattr(basis, 'cross', {}).items():
            rigid = len(basis.reference_hz) - b.nf.shape[0]     # lattice: elastic labels
            out.append((f'nf/cross/{pair}', _cross_worst(b, idx - rigid)))
        return out

    def thresholds(self) -> np.ndarray:
        """log10 of (nf_warn, nf_error): a row of ``nf/thresholds``."""
        return np.log10([self.nf_warn, self.nf_error])
