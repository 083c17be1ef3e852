"""Taylor-sorted continuation of the basis over the mesh frequency (paper Eq. 20, improved).

The paper predicts ``lambda(Omega_k)`` from two previous solutions by a finite difference and
identifies each new eigenvalue with the nearest prediction; it needs monotonic Omega, two unsorted
starting solutions and small steps. :class:`ContinuationTracker` instead

- predicts with the exact derivative d lambda/d Omega = l^H (dA_hat/dOmega) r / (l^H r), so one
  starting solution suffices and the sweep may run in either direction or jump about;
- assigns one-to-one (Hungarian assignment, no two tracks on one eigenvalue or one family) on a
  cost that combines the prediction error with eigenvector similarity (content of the labelled
  time-invariant mode in the k = 0 block), so a mode keeps its identity through veering: mode 3
  stays the mode whose stationary part is the 399 Hz shape while its +2 harmonic exchanges
  energy with mode 5 near w3 + 2 Omega = w5;
- reports every veering it passes (modes, harmonic, Omega) where the families interact.

The tracker's state (last basis, Omega, derivative) is what the ROS node updates as speed changes.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .basis import BasisSolution, ModeReferences, basis_from_spectrum, content_scores, select_basis
from .hill import hyper_matrix_static, solve_dense
from .system import ElasticReduction


@dataclass(frozen=True)
class Veering:
    """A passed coincidence w_a + k Omega = w_b where the two families interact.

    mode_a, mode_b : 1-based mode numbers (Table 2 numbering); harmonic : k of mode a;
    omega_rad_s : interpolated Omega of the coincidence; min_nf : smallest NF_(a,k) seen there.
    """

    mode_a: int
    mode_b: int
    harmonic: int
    omega_rad_s: float
    min_nf: float

    def describe(self) -> str:
        k = self.harmonic
        sign = '+' if k > 0 else '-'
        mult = '' if abs(k) == 1 else f'{abs(k)} '
        return (f'w{self.mode_a} {sign} {mult}Omega = w{self.mode_b} at Omega = '
                f'{self.omega_rad_s:.1f} rad/s (NF_{self.mode_a},{k:+d} min {self.min_nf:.3g})')


@dataclass
class SweepResult:
    """Tracked basis over a sequence of mesh frequencies (arrays indexed [step, mode, ...])."""

    omega_rad_s: np.ndarray
    n: int
    eigenvalues: np.ndarray      # (S, 2N) complex
    derivative: np.ndarray       # (S, 2N) complex, d lambda / d Omega
    nf: np.ndarray               # (S, 2N, 2n+1)
    scores: np.ndarray           # (S, 2N_e) content of the labelled mode in the k=0 block
    block0: np.ndarray           # (S, 2N, 2N) r_(j,0) per mode (columns)
    reference_hz: np.ndarray     # (2N,) time-invariant frequency of each label
    veerings: list = field(default_factory=list)

    @property
    def harmonics(self) -> np.ndarray:
        return np.arange(-self.n, self.n + 1)

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.eigenvalues.imag / (2 * np.pi)

    @property
    def damping_ratios(self) -> np.ndarray:
        with np.errstate(invalid='ignore', divide='ignore'):
            z = -self.eigenvalues.real / np.abs(self.eigenvalues)
        z[:, self.reference_hz == 0] = np.nan
        return z


def _conjugate_partner(j: int, ref_hz: np.ndarray) -> int:
    """Index of the conjugate partner of elastic mode j (pairs are adjacent in label order)."""
    if ref_hz[j] > 0:
        return j + 1
    if ref_hz[j] < 0:
        return j - 1
    return j


class ContinuationTracker:
    """Follows the labelled basis eigenvalues as Omega changes.

    Parameters
    ----------
    reduction : the elastic system (``model.system().elastic()``).
    n : number of harmonics.
    max_step_rad_s : beyond this |Delta Omega| the prediction is not trusted (re-anchor on the
        eigenvectors alone). Default: Omega/4 at the new point.
    nf_veering : a coincidence counts as a veering when NF_(a,k) drops below this there.
    """

    def __init__(self, reduction: ElasticReduction, n: int, max_step_rad_s: float | None = None,
                 nf_veering: float = 2.0):
        if n < 0:
            raise ValueError(f'n = {n}: the number of harmonics must be >= 0')
        self.reduction = reduction
        self.n = int(n)
        self.refs = ModeReferences.of(reduction)
        self.state_harmonics = reduction.state_harmonics(2 * self.n)
        self._static = hyper_matrix_static(self.state_harmonics, self.n)
        self.max_step_rad_s = max_step_rad_s
        self.nf_veering = nf_veering
        self.basis: BasisSolution | None = None
        self.veerings: list[Veering] = []

    @property
    def omega_rad_s(self) -> float | None:
        return None if self.basis is None else self.basis.omega_rad_s

    def reset(self):
        """Forget the history: the next update anchors from the eigenvectors alone."""
        self.basis = None

    def predict(self, omega_rad_s: float) -> np.ndarray | None:
        """Taylor prediction (Eq. 20 with the exact derivative) of the elastic basis eigenvalues."""
        b = self.basis
        if b is None:
            return None
        step = omega_rad_s - b.omega_rad_s
        limit = self.max_step_rad_s if self.max_step_rad_s is not None else 0.25 * omega_rad_s
        if abs(step) > limit:
            return None
        el = b.elastic_modes
        return b.eigenvalues[el] + b.derivative[el] * step

    def update(self, omega_rad_s: float) -> BasisSolution:
        """Solve at ``omega_rad_s`` and assign labels by continuation from the last solution."""
        om = float(omega_rad_s)
        if not np.isfinite(om) or om <= 0:
            raise ValueError(f'mesh frequency {omega_rad_s!r} rad/s: must be positive and finite')
        predicted = self.predict(om)
        spec = solve_dense(self.state_harmonics, self.n, om, left=True, static=self._static)
        scores = content_scores(spec, self.refs)
        sel = select_basis(spec, self.refs, predicted, scores=scores)
        new = basis_from_spectrum(spec, self.reduction, self.refs, sel,
                                  scores[np.arange(len(sel)), sel])
        if self.basis is not None:
            self.veerings.extend(self._veerings_between(self.basis, new))
        self.basis = new
        return new

    def _veerings_between(self, old: BasisSolution, new: BasisSolution) -> list[Veering]:
        el = new.elastic_modes
        k = new.harmonics
        nz = k != 0
        ref = new.reference_hz
        out, seen = [], set()
        for a in el:
            la0, la1 = old.eigenvalues[a], new.eigenvalues[a]
            for b in el:
                if b == a:
                    continue
                g0 = (la0 + 1j * k * old.omega_rad_s - old.eigenvalues[b]).imag
                g1 = (la1 + 1j * k * new.omega_rad_s - new.eigenvalues[b]).imag
                hit = nz & (np.sign(g0) != np.sign(g1))
                for kk in k[hit]:
                    i = kk + new.n
                    nf_min = float(min(old.nf[a, i], new.nf[a, i]))
                    if nf_min >= self.nf_veering:
                        continue
                    f = g0[i] / (g0[i] - g1[i])
                    om = old.omega_rad_s + f * (new.omega_rad_s - old.omega_rad_s)
                    # canonical form: mode a positive frequency and the lower-numbered of the two
                    ca, cb = _conjugate_partner(a, ref), _conjugate_partner(b, ref)
                    forms = [(a, b, kk), (b, a, -kk), (ca, cb, -kk), (cb, ca, kk)]
                    good = [x for x in forms if ref[x[0]] > 0] or forms
                    aa, bb, kc = min(good, key=lambda x: (x[0] > x[1], x[0]))
                    key = (aa, bb, kc)
                    if key in seen:
                        continue
                    seen.add(key)
                    out.append(Veering(int(aa) + 1, int(bb) + 1, int(kc), float(om), nf_min))
        return out

    def sweep(self, omegas, progress: bool = False, desc: str = 'sweep') -> SweepResult:
        """Update along ``omegas`` (any order) and collect the tracked results."""
        om = np.asarray(omegas, dtype=float).ravel()
        it = om
        if progress:
            from tqdm import tqdm
            it = tqdm(om, desc=desc, unit='Omega', leave=False)
        first_veering = len(self.veerings)
        lam, dl, nf, sc, b0 = [], [], [], [], []
        for w in it:
            b = self.update(w)
            lam.append(b.eigenvalues)
            dl.append(b.derivative)
            nf.append(b.nf)
            sc.append(b.scores)
            b0.append(b.layers[b.n])
        return SweepResult(om, self.n, np.array(lam), np.array(dl), np.array(nf), np.array(sc),
                           np.array(b0), self.basis.reference_hz.copy(),
                           list(self.veerings[first_veering:]))
