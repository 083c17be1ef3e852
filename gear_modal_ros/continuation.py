"""Taylor-sorted continuation of the basis over the mesh frequency (paper Eq. 20, improved).

The paper predicts ``lambda(Omega_k)`` from two previous solutions by a finite difference and
identifies each new eigenvalue with the nearest prediction; it needs monotonic Omega, two unsorted
starting solutions and small steps. :class:`ContinuationTracker` instead

- predicts with the exact derivative d lambda/d Omega = l^H (dA_hat/dOmega) r / (l^H r), so one
  starting solution suffices and the sweep may run in either direction or jump about;
- assigns one-to-one (Hungarian assignment, no two labels on one eigenpair or one family) with
  the cost of :func:`basis.select_basis`: eigenvector similarity (content of the labelled
  time-invariant mode in the k = 0 block) and distance from the time-invariant eigenvalue, the
  Taylor prediction breaking ties. The labelled result is therefore a function of Omega alone:
  sweeps up, down or shuffled agree, and a mode keeps its identity through veering (mode 3 stays
  the mode whose stationary part is the 399 Hz shape while its +2 harmonic exchanges energy with
  mode 5 near w3 + 2 Omega = w5);
- between nearby Omegas corrects the tracked eigenpairs with the structured solver of
  :mod:`incremental` instead of a dense solve, with the same result (see ``_incremental``);
- reports every veering it passes (modes, harmonic, Omega) where the families interact.

The tracker's state (last basis, Omega, derivative) is what the ROS node updates as speed changes.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .basis import (BasisSolution, ModeReferences, basis_from_spectrum, content_scores,
                    same_family, select_basis)
from .hill import hyper_matrix_static, solve_dense
from .incremental import StructuredHill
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


def _shift(v: np.ndarray, m: int) -> np.ndarray:
    """Family member with shift m of harmonic blocks v (2n+1, s): v'_k = v_(k+m), zero-filled."""
    out = np.zeros_like(v)
    if m > 0:
        out[:-m] = v[m:]
    elif m < 0:
        out[-m:] = v[:m]
    else:
        out[:] = v
    return out


def _shared_pairs(lam: np.ndarray, x: np.ndarray, om: float) -> list:
    """Pairs (a, c), a < c, of these eigenpairs that may belong to one family (lambda_c ~
    lambda_a + i m Omega and x_c ~ x_a shifted by m). Deliberately loose (within 1e-2 Omega,
    overlap > 0.5: truncated members are not exactly congruent at small n), so a corrector that
    slid onto another track's family is always caught; the caller then goes dense."""
    return [tuple(p) for p in _shared_pairs_kernel(np.ascontiguousarray(lam),
                                                   np.ascontiguousarray(x), float(om))]


@njit(cache=True, error_model='numpy')
def _abs2(z):
    return z.real * z.real + z.imag * z.imag


@njit(cache=True, error_model='numpy')
def _shared_pairs_kernel(lam, x, om):
    L, R, s = x.shape
    out = []
    for a in range(L):
        for c in range(a + 1, L):
            d = lam[c] - lam[a]
            m = int(np.rint(d.imag / om))
            if m == 0 or not abs(d - 1j * m * om) < 1e-2 * om:
                continue
            # overlap of member m of a (v'_k = v_(k+m), zero-filled) with c
            dot, nv, nc = 0j, 0.0, 0.0
            for k in range(R):
                for i in range(s):
                    nc += _abs2(x[c, k, i])
                    if 0 <= k + m < R:
                        va = x[a, k + m, i]
                        nv += _abs2(va)
                        dot += np.conj(va) * x[c, k, i]
            if abs(dot) > 0.5 * (np.sqrt(nv * nc) + 1e-300):
                out.append((a, c))
    return out


@njit(cache=True, error_model='numpy')
def _contested_members(lam, x, psi, lam0, pred, om, margin, own_in):
    """Members (f, m) whose approximate selection cost for some label j comes within
    ``margin`` of ``own_in[j]``, or where that is NaN, of label j's own tracked member
    (f = j, m = n); sorted, unique. Also returns the costs used (L,).

    Cost of label j for member m of family f (block m becomes block 0), as in
    :func:`basis.select_basis`: -|x_(f,m,j)|^2 / ||r_f||^2 + 0.5 |lambda_fm - lambda0_j| / Omega
    + 1e-3 |lambda_fm - lambda_pred_j| / Omega, lambda_fm = lambda_f + i (m - n) Omega.
    """
    L, R, s = x.shape
    n = (R - 1) // 2
    energy = np.zeros(L)
    for f in range(L):
        for k in range(R):
            for i in range(s):
                acc = 0j
                for e in range(s):
                    acc += psi[i, e] * x[f, k, e]
                energy[f] += acc.real * acc.real + acc.imag * acc.imag
    own = np.empty(L)
    reach = np.empty(L)
    for j in range(L):
        own[j] = (-_abs2(x[j, n, j]) / energy[j] + 0.5 * abs(lam[j] - lam0[j]) / om
                  + 1e-3 * abs(lam[j] - pred[j]) / om)
        if not np.isnan(own_in[j]):
            own[j] = own_in[j]
        # the content term is at most 1, so farther members cannot come within the margin
        reach[j] = (2.0 * om * (own[j] + margin + 1.0)) ** 2
    hit = np.zeros((L, R), dtype=np.bool_)
    for f in range(L):
        for m in range(R):
            lfm = lam[f] + 1j * (m - n) * om
            for j in range(L):
                if f == j and m == n:
                    continue
                d0 = _abs2(lfm - lam0[j])
                if d0 > reach[j]:
                    continue
                cost = (-_abs2(x[f, m, j]) / energy[f] + 0.5 * np.sqrt(d0) / om
                        + 1e-3 * np.sqrt(_abs2(lfm - pred[j])) / om)
                if cost < own[j] + margin:
                    hit[f, m] = True
                    break
    out = []
    for f in range(L):
        for m in range(R):
            if hit[f, m]:
                out.append((f, m))
    return out, own


@njit(cache=True, error_model='numpy')
def _may_cross(im0, om0, im1, om1, n):
    """Quick test for :meth:`ContinuationTracker._veerings_between`: Im(lambda_a - lambda_b)
    + k Omega changes sign for some k != 0, |k| <= n, only if k lies between -Im(.)/Omega at
    the two ends."""
    L = im0.shape[0]
    for a in range(L):
        for b in range(L):
            if a == b:
                continue
            u0 = (im0[b] - im0[a]) / om0
            u1 = (im1[b] - im1[a]) / om1
            lo = np.ceil(min(u0, u1))
            hi = np.floor(max(u0, u1))
            if hi >= lo and (lo != 0 or hi != 0) and hi >= -n and lo <= n:
                return True
    return False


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
    incremental : use the structured corrector (:mod:`incremental`) between nearby Omegas and
        the dense solve only to (re-)anchor; ``stats`` counts which path ran and why.
    """

    # incremental path guards (see _incremental)
    STEP_FRAC = 0.02          # |dOmega| <= max(2 % of Omega, 2 rad/s)
    STEP_MIN_RAD_S = 2.0
    MEMBER_MARGIN = 0.05      # members within this selection cost of the tracked one: corrected
    MAX_CONTESTED = 24        # more contested members than this: dense

    def __init__(self, reduction: ElasticReduction, n: int, max_step_rad_s: float | None = None,
                 nf_veering: float = 2.0, incremental: bool = True):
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
        self.stats: Counter = Counter()
        self._modal = None                       # (right, left) modal vectors of the labels
        self.structured = None
        if incremental:
            try:
                self.structured = StructuredHill(reduction, self.n, self.refs)
            except (ValueError, np.linalg.LinAlgError):
                self.structured = None           # no rank-one structure: dense only
        # positive-frequency labels; their partners follow by symmetry on the incremental path
        self._pos = [i for i in range(len(self.refs.eigenvalues))
                     if self.refs.eigenvalues[i].imag > 0]
        nl = len(self.refs.eigenvalues)
        self._pairs_ok = (self._pos == list(range(0, nl, 2))
                          and all(abs(self.refs.eigenvalues[i + 1]
                                      - np.conj(self.refs.eigenvalues[i])) < 1e-9 * abs(
                                          self.refs.eigenvalues[i]) for i in self._pos))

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
        new = None
        if self.structured is not None and predicted is not None:
            new = self._incremental(om, predicted)
        if new is None:
            new = self._dense(om, predicted)
        if self.basis is not None:
            self.veerings.extend(self._veerings_between(self.basis, new))
        self.basis = new
        return new

    def _dense(self, om: float, predicted) -> BasisSolution:
        self.stats['dense'] += 1
        spec = solve_dense(self.state_harmonics, self.n, om, left=True, static=self._static)
        scores = content_scores(spec, self.refs)
        sel = select_basis(spec, self.refs, predicted, scores=scores)
        if self.structured is not None:
            sh = self.structured
            self._modal = (sh.to_modal(spec.right[sel]), spec.left[sel] @ sh.psi.conj())
        return basis_from_spectrum(spec, self.reduction, self.refs, sel,
                                   scores[np.arange(len(sel)), sel])

    def _incremental(self, om: float, predicted) -> BasisSolution | None:
        """Predictor-corrector update, or None (the reason counted in ``stats``) to go dense.

        1. Rayleigh-quotient correction of the tracked positive-frequency eigenpairs from the
           Taylor prediction (conjugates by symmetry).
        2. The dense selection cost of every label against every tracked family's members
           (shifted copies, exact for the tracked member itself). Where another member comes
           within ``MEMBER_MARGIN`` of the tracked one (veering, member switch), that member is
           corrected too and the dense path's own selection runs on the candidates: the result
           is the one the dense solve would give.
        """
        b, sh, n = self.basis, self.structured, self.n
        if self._modal is None or not self._pairs_ok:
            self.stats['dense: no modal state'] += 1
            return None
        if abs(om - b.omega_rad_s) > max(self.STEP_FRAC * om, self.STEP_MIN_RAD_S):
            self.stats['dense: large step'] += 1
            return None
        pos = self._pos
        xr, xl = self._modal
        lam, x, yl, ok, _ = sh.correct(om, predicted[pos], xr[pos])
        if not ok.all():
            self.stats['dense: corrector did not converge'] += 1
            return None
        if np.any(np.abs(lam - predicted[pos]) > 0.05 * om):
            self.stats['dense: corrector left the track'] += 1
            return None
        lam_all, x_all, xl_all = sh.with_conjugates(lam, x, yl)
        L = len(lam_all)
        shared = _shared_pairs(lam_all, x_all, om)
        conj = sorted({c for a, c in shared if c == a + 1 and a in pos})
        if len(conj) != len(shared):
            shared = self._real_overlaps(om, lam_all, x_all, shared, conj)
        extra = []
        if conj and len(conj) == len(shared):
            # near a principal parametric region (2 w_j ~ k Omega) the conjugate of family j
            # comes close to (inside: is) family j itself, so the partner label follows its own
            # family; both families' members at +-Im stay candidates and the dense rule picks
            lam_c, x_c, ok_c, _ = sh.refine(om, predicted[conj], xr[conj],
                                            deflate=(x_all[conj], xl_all[conj]))
            if not ok_c.all():
                self.stats['dense: lock-in partner did not converge'] += 1
                return None
            lam_sym = lam_all[conj].copy()
            if np.any(np.abs(lam_c - lam_sym) <= 1e-9 * np.abs(lam_sym)):
                self.stats['dense: lock-in partner on the same family'] += 1
                return None
            xl_c = sh.left_vectors(om, lam_c, xl[conj])
            extra.append((lam_sym, x_all[conj].copy(), xl_all[conj].copy()))
            extra.append(sh.conjugated(lam_c, x_c, xl_c))
            lam_all[conj], x_all[conj], xl_all[conj] = lam_c, x_c, xl_c
            self.stats['lock-in partners tracked'] += 1
            # the pair (j, partner) is now judged by the dense path's own family test
            shared = [(a, c) for a, c in _shared_pairs(lam_all, x_all, om)
                      if not (c in conj and a == c - 1 and not self._same_family(
                          lam_all[a], lam_all[c], x_all[a], x_all[c], om))]
            # a partner that the dense family test still counts as family j (close to the
            # region's edge) is not lost: the dense rule then gives the pair's weaker claim
            # another eigenpair, and the candidates include the symmetric conjugate
            shared = [(a, c) for a, c in shared if not (c in conj and a == c - 1)]
        # two tracks on one family (a corrector slid across a veering): the other family is
        # lost, re-anchor densely
        if shared:
            self.stats['dense: two tracks on one family'] += 1
            return None
        x_all = np.ascontiguousarray(x_all)
        pred_c = np.ascontiguousarray(predicted)
        fm, _ = _contested_members(lam_all, x_all, sh.psi, self.refs.eigenvalues, pred_c, om,
                                   self.MEMBER_MARGIN, np.full(L, np.nan))
        if not fm and not extra:
            self.stats['incremental'] += 1
            return self._accept(om, lam_all, x_all, xl_all, np.arange(L))
        if len(fm) > self.MAX_CONTESTED:
            self.stats['dense: many contested members'] += 1
            return None
        parts = [(lam_all, x_all, xl_all)] + extra
        if fm:
            # correct the contested members from their shifted copies
            f_idx = np.array([f for f, _ in fm])
            shifts = np.array([m - n for _, m in fm])
            x0 = np.stack([_shift(x_all[f], s) for f, s in zip(f_idx, shifts)])
            lam_c, x_c, xl_c, ok_c, _ = sh.correct(om, lam_all[f_idx] + 1j * shifts * om, x0)
            if not ok_c.all():
                self.stats['dense: contested member did not converge'] += 1
                return None
            parts.append((lam_c, x_c, xl_c))
        lam_u, x_u, xl_u = (np.concatenate([p[i] for p in parts]) for i in range(3))
        # then select as the dense path does
        spec = sh.spectrum(om, lam_u, x_u, xl_u)
        sel = select_basis(spec, self.refs, predicted)
        bad = [(a, c) for a, c in _shared_pairs(lam_u[sel], x_u[sel], om)
               if not (extra and c == a + 1 and a in pos and not self._same_family(
                   lam_u[sel[a]], lam_u[sel[c]], x_u[sel[a]], x_u[sel[c]], om))]
        if bad:
            bad = self._real_overlaps(om, lam_u[sel], x_u[sel], bad, [])
        if bad:
            self.stats['dense: contested selection shares a family'] += 1
            return None
        # every member that could beat a label's chosen eigenpair must have been a candidate
        # (a label may have had to give way, so its choice can cost more than its own member)
        _, chosen = _contested_members(lam_u[sel], np.ascontiguousarray(x_u[sel]), sh.psi,
                                       self.refs.eigenvalues, pred_c, om, self.MEMBER_MARGIN,
                                       np.full(L, np.nan))
        fm2, _ = _contested_members(lam_all, x_all, sh.psi, self.refs.eigenvalues, pred_c, om,
                                    self.MEMBER_MARGIN, chosen)
        if not set(fm2) <= set(fm) | {(f, n) for f in range(L)}:
            self.stats['dense: a choice has uncorrected rivals'] += 1
            return None
        self.stats['incremental (contested)'] += 1
        return self._accept(om, lam_u, x_u, xl_u, sel)

    def _real_overlaps(self, om, lam, x, pairs, conj):
        """The pairs (a, c) flagged by the loose :func:`_shared_pairs` test (conjugate pairs
        ``conj`` excepted) that really share a family: those the dense family test joins, and
        those where c is the member of family a with shift m (c slid onto a's family).

        The member is found by correcting the shifted copy of a: if that converges to another
        eigenpair than c, the two tracks are distinct families that merely look alike (close
        modes near a veering, common with many DOFs)."""
        keep, check = [], []
        for a, c in pairs:
            if c in conj and a == c - 1:
                keep.append((a, c))
            elif self._same_family(lam[a], lam[c], x[a], x[c], om):
                keep.append((a, c))
            else:
                check.append((a, c))
        if not check:
            return keep
        sh = self.structured
        shifts = [int(np.rint((lam[c] - lam[a]).imag / om)) for a, c in check]
        a_idx = [a for a, _ in check]
        x0 = np.stack([_shift(x[a], m) for a, m in zip(a_idx, shifts)])
        lam_m, _, _, ok, _ = sh.correct(om, lam[a_idx] + 1j * np.array(shifts) * om, x0)
        for (a, c), lm, good in zip(check, lam_m, ok):
            if not good or abs(lm - lam[c]) <= 1e-9 * (abs(lam[c]) + om):
                keep.append((a, c))
        self.stats['loose family alarms cleared'] += len(pairs) - len(keep)
        return keep

    def _same_family(self, la, lc, xa, xc, om) -> bool:
        """The dense selection's family test (:func:`basis.same_family`) on modal vectors."""
        sh = self.structured
        return same_family(la, lc, sh.to_state(xa), sh.to_state(xc), om)

    def _accept(self, om, lam, x, xl, sel):
        sh = self.structured
        spec = sh.spectrum(om, lam[sel], x[sel], xl[sel])
        self._modal = (x[sel], xl[sel])
        return basis_from_spectrum(spec, self.reduction, self.refs, np.arange(len(sel)))

    def _veerings_between(self, old: BasisSolution, new: BasisSolution) -> list[Veering]:
        """Coincidences w_a + k Omega = w_b passed between two solutions (sign change of
        Im(lambda_a + i k Omega - lambda_b)) where NF_(a,k) < nf_veering."""
        el = new.elastic_modes
        if not _may_cross(old.eigenvalues[el].imag, old.omega_rad_s, new.eigenvalues[el].imag,
                          new.omega_rad_s, new.n):
            return []
        k = new.harmonics
        ref = new.reference_hz
        g0 = (old.eigenvalues[el][:, None, None] + 1j * k[None, None, :] * old.omega_rad_s
              - old.eigenvalues[el][None, :, None]).imag                  # (a, b, k)
        g1 = (new.eigenvalues[el][:, None, None] + 1j * k[None, None, :] * new.omega_rad_s
              - new.eigenvalues[el][None, :, None]).imag
        nf_min = np.minimum(old.nf[el], new.nf[el])                        # (a, k)
        hit = (np.sign(g0) != np.sign(g1)) & (nf_min[:, None, :] < self.nf_veering)
        hit[:, :, new.n] = False
        hit[np.arange(len(el)), np.arange(len(el)), :] = False
        if not hit.any():
            return []
        out, seen = [], set()
        for ia, ib, ik in zip(*np.nonzero(hit)):
            a, b, kk = int(el[ia]), int(el[ib]), int(k[ik])
            f = g0[ia, ib, ik] / (g0[ia, ib, ik] - g1[ia, ib, ik])
            om = old.omega_rad_s + f * (new.omega_rad_s - old.omega_rad_s)
            # canonical form: mode a positive frequency and the lower-numbered of the two
            ca, cb = _conjugate_partner(a, ref), _conjugate_partner(b, ref)
            forms = [(a, b, kk), (b, a, -kk), (ca, cb, -kk), (cb, ca, kk)]
            good = [x for x in forms if ref[x[0]] > 0] or forms
            key = min(good, key=lambda x: (x[0] > x[1], x[0]))
            if key in seen:
                continue
            seen.add(key)
            out.append(Veering(key[0] + 1, key[1] + 1, key[2], float(om),
                               float(nf_min[ia, ik])))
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


def warm_up() -> None:
    """Build (first run) or load (numba's on-disk cache) the compiled kernels of the
    incremental path on a tiny chain, so a first real update does not wait for the compiler
    (about 20 s once per installation, well under 1 s to load afterwards)."""
    from .generator import torsional_chain
    tr = ContinuationTracker(torsional_chain(3, 1).system().elastic(), 2)
    tr.update(500.0)
    tr.update(500.5)
