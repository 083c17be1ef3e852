"""Taylor-sorted continuation of the basis over the mesh frequency (paper Eq. 20, improved).

The paper predicts ``lambda(Omega_k)`` from two previous solutions by a finite difference and
identifies each new eigenvalue with the nearest prediction; it needs monotonic Omega, two unsorted
starting solutions and small steps. :class:`ContinuationTracker` instead

- predicts with the exact derivative d lambda/d Omega = l^H (dA_hat/dOmega) r / (l^H r), so one
  starting solution suffices and the sweep may run in either direction or jump about;
- assigns one-to-one (Hungarian assignment, no two labels on one eigenpair or one family) with
  the one selection cost of :mod:`basis` (:data:`basis.SELECTION_COST`): eigenvector similarity
  (content of the labelled time-invariant mode in the k = 0 block) and distance from the
  time-invariant eigenvalue, the Taylor prediction breaking ties. The labelled result is
  therefore a function of Omega alone: sweeps up, down or shuffled agree, and a mode keeps its
  identity through veering (mode 3 stays the mode whose stationary part is the 399 Hz shape
  while its +2 harmonic exchanges energy with mode 5 near w3 + 2 Omega = w5);
- between nearby Omegas corrects the tracked eigenpairs with the structured solver of
  :mod:`incremental` instead of a dense solve, with the same result (see ``_incremental``);
- reports every veering it passes (modes, harmonic, Omega) where the families interact.

The tracker's state (last basis, Omega, derivative) is what the ROS node updates as speed changes.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .basis import (SELECTION_COST, BasisSolution, ModeReferences, _abs2,
                    basis_from_spectrum, content_scores, contested_members,
                    same_family, select_basis)
from .hill import hyper_matrix_static, solve_dense
from .incremental import StructuredHill
from .system import ElasticReduction

__all__ = ['Veering', 'SweepResult', 'ContinuationTracker']


@dataclass(frozen=True)
class Veering:
    """A passed coincidence w_a + k Omega = w_b where the two families interact (veering).

    Parameters
    ----------
    mode_a : int
        1-based number of the mode whose harmonic k meets mode b (Table 2 numbering); the
        positive-frequency one where possible.
    mode_b : int
        1-based number of the other mode.
    harmonic : int
        k of mode a.
    omega_rad_s : float, rad/s
        Mesh frequency of the coincidence (linear interpolation between the two updates).
    min_nf : float
        Smallest NF_(a,k) (Eq. 23) at the two updates around it.
    """

    mode_a: int
    mode_b: int
    harmonic: int
    omega_rad_s: float
    min_nf: float

    def describe(self) -> str:
        """One line, e.g. 'w3 + 2 Omega = w5 at Omega = 585.5 rad/s (NF_3,+2 min 0.877)'."""
        k = self.harmonic
        sign = '+' if k > 0 else '-'
        mult = '' if abs(k) == 1 else f'{abs(k)} '
        return (f'w{self.mode_a} {sign} {mult}Omega = w{self.mode_b} at Omega = '
                f'{self.omega_rad_s:.1f} rad/s (NF_{self.mode_a},{k:+d} min {self.min_nf:.3g})')


@dataclass
class SweepResult:
    """Tracked basis over a sequence of mesh frequencies (:meth:`ContinuationTracker.sweep`).

    Parameters
    ----------
    omega_rad_s : (S,) float array, rad/s
        Mesh frequencies, in the order swept.
    n : int
        Number of harmonics.
    eigenvalues : (S, 2N) complex array, 1/s
        Basis eigenvalues per step, label order.
    derivative : (S, 2N) complex array
        d lambda / d Omega (dimensionless).
    nf : (S, 2N, 2n+1) float array
        Normalization factors NF_(j,k) (Eq. 23).
    scores : (S, 2Ne) float array
        Content of each labelled mode in the k = 0 block of its eigenpair.
    block0 : (S, 2N, 2N) complex array
        Stationary blocks r_(j,0), one column per mode.
    reference_hz : (2N,) float array, Hz
        Time-invariant signed frequency of each label.
    veerings : list of Veering, optional
        Veerings passed during the sweep.
    errors : (S, 2N) float array, 1/s, optional
        Truncation error estimates of the eigenvalues (:func:`.basis.truncation_errors`).
    """

    omega_rad_s: np.ndarray
    n: int
    eigenvalues: np.ndarray
    derivative: np.ndarray
    nf: np.ndarray
    scores: np.ndarray
    block0: np.ndarray
    reference_hz: np.ndarray
    veerings: list = field(default_factory=list)
    errors: np.ndarray | None = None

    @property
    def harmonics(self) -> np.ndarray:
        """Harmonic numbers k = -n..n."""
        return np.arange(-self.n, self.n + 1)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Damped frequencies Im(lambda) / 2 pi (S, 2N), signed."""
        return self.eigenvalues.imag / (2 * np.pi)

    @property
    def damping_ratios(self) -> np.ndarray:
        """-Re(lambda) / |lambda| (S, 2N), NaN for the rigid pair."""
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
def _shared_pairs_kernel(lam, x, om):
    """:func:`_shared_pairs`, compiled: a list of (a, c)."""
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
    """Follows the labelled basis eigenvalues as Omega changes (Eq. 20 continuation).

    Parameters
    ----------
    reduction : ElasticReduction
        The elastic system (``model.system().elastic()``).
    n : int
        Number of harmonics (>= 0).
    max_step_rad_s : float, rad/s, optional
        Beyond this |Delta Omega| the Taylor prediction is not trusted and the labels re-anchor
        on the eigenvectors alone. Default: Omega / 4 at the new point.
    nf_veering : float, optional
        A coincidence w_a + k Omega = w_b counts as a veering when NF_(a,k) (Eq. 23) drops
        below this there.
    incremental : bool, optional
        Use the structured corrector (:mod:`incremental`) between nearby Omegas and the dense
        solve only to (re-)anchor; ``stats`` counts which path ran and why.

    Raises
    ------
    ValueError
        If ``n < 0``.
    """

    # incremental path guards (see _incremental)
    STEP_FRAC = 0.02          # |dOmega| <= max(2 % of Omega, 2 rad/s)
    STEP_MIN_RAD_S = 2.0
    MAX_SUBSTEPS = 8          # a larger step is solved densely
    TRACK_FRAC = 0.05         # a corrected eigenvalue farther than 5 % of Omega from its
                              # prediction has left the track: dense
    MEMBER_MARGIN = 0.05      # members within this selection cost of the tracked one: corrected
    MAX_CONTESTED = 24        # more contested members than this: dense
    CLASH_MARGIN = 0.5        # a family clash among the candidates: members this close too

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
        """Mesh frequency of the last update (rad/s), None before the first."""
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
        for w in self._substeps(om):
            self._step(w)
        return self._step(om)

    def _substeps(self, om: float) -> np.ndarray:
        """Intermediate mesh frequencies for a step a little too large for one incremental
        update (a start-up ramp, a basis period with a fast speed change): up to MAX_SUBSTEPS
        incremental updates (~0.6 ms each at n = 10) instead of a dense solve (~35 ms)."""
        b = self.basis
        if b is None or self.structured is None or self._modal is None:
            return np.empty(0)
        lo = min(om, b.omega_rad_s)
        k = math.ceil(abs(om - b.omega_rad_s) / max(self.STEP_FRAC * lo, self.STEP_MIN_RAD_S))
        if not 1 < k <= self.MAX_SUBSTEPS:
            return np.empty(0)
        return np.linspace(b.omega_rad_s, om, k + 1)[1:-1]

    def _step(self, om: float) -> BasisSolution:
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
        """Dense solve and selection; also (re-)anchors the incremental path's modal vectors."""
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
           Taylor prediction, conjugates by symmetry (:meth:`_correct_tracked`).
        2. Every track on a family of its own; near a principal parametric region the partner
           label is tracked on its own family too (:meth:`_separate_families`).
        3. The dense selection cost of every label against every tracked family's members
           (shifted copies, exact for the tracked member itself). Where another member comes
           within ``MEMBER_MARGIN`` of the tracked one (veering, member switch), that member is
           corrected too (:meth:`_candidates`) and the dense path's own selection runs on the
           candidates (:meth:`_select_contested`): the result is the one the dense solve would
           give.
        """
        if not self._step_is_incremental(om):
            return None
        tracked = self._correct_tracked(om, predicted)
        if tracked is None:
            return None
        lam, x, xl = tracked
        partners = self._separate_families(om, predicted, lam, x, xl)
        if partners is None:
            return None
        x = np.ascontiguousarray(x)
        pred = np.ascontiguousarray(predicted)
        contested, _ = self._contested(om, lam, x, pred)
        if not contested and not partners:
            self.stats['incremental'] += 1
            return self._accept(om, lam, x, xl, np.arange(len(lam)))
        if len(contested) > self.MAX_CONTESTED:
            self.stats['dense: many contested members'] += 1
            return None
        candidates = self._candidates(om, lam, x, xl, contested, partners)
        if candidates is None:
            return None
        return self._select_contested(om, pred, lam, x, contested, bool(partners), candidates)

    def _step_is_incremental(self, om: float) -> bool:
        """Is the step from the last update small enough, and the modal state usable?"""
        if self._modal is None or not self._pairs_ok:
            self.stats['dense: no modal state'] += 1
            return False
        if abs(om - self.basis.omega_rad_s) > max(self.STEP_FRAC * om, self.STEP_MIN_RAD_S):
            self.stats['dense: large step'] += 1
            return False
        return True

    def _correct_tracked(self, om: float, predicted):
        """Step 1: (lam, x, xl) of all labels, modal frame, or None to go dense."""
        sh, pos = self.structured, self._pos
        lam, x, xl, ok, _ = sh.correct(om, predicted[pos], self._modal[0][pos])
        if not ok.all():
            self.stats['dense: corrector did not converge'] += 1
            return None
        if np.any(np.abs(lam - predicted[pos]) > self.TRACK_FRAC * om):
            self.stats['dense: corrector left the track'] += 1
            return None
        return sh.with_conjugates(lam, x, xl)

    def _separate_families(self, om: float, predicted, lam, x, xl):
        """Step 2: check that no two tracks share a family. Returns the lock-in partners'
        extra candidates ([] if none), or None to go dense; a partner's track in (lam, x, xl)
        is replaced in place.

        The loose test flags pairs that may share a family; those that really do mean a
        corrector slid across a veering and another family is lost. The exception is the
        conjugate partner near a principal parametric region (2 w_j ~ k Omega), where the
        conjugate of family j comes close to (inside: is) family j itself."""
        shared = _shared_pairs(lam, x, om)
        conj = sorted({c for a, c in shared if c == a + 1 and a in self._pos})
        if len(conj) != len(shared):
            shared = self._real_overlaps(om, lam, x, shared, conj)
        partners = []
        if conj and len(conj) == len(shared):
            partners = self._track_lock_in_partners(om, predicted, conj, lam, x, xl)
            if partners is None:
                return None
            # the pair (j, partner) is left to the dense selection's own family test: a partner
            # it still counts as family j (close to the region's edge) is not lost, the dense
            # rule gives the pair's weaker claim another eigenpair among the candidates
            shared = [(a, c) for a, c in _shared_pairs(lam, x, om)
                      if not (c in conj and a == c - 1)]
        if shared:
            self.stats['dense: two tracks on one family'] += 1
            return None
        return partners

    def _track_lock_in_partners(self, om: float, predicted, conj, lam, x, xl):
        """Track the partner labels ``conj`` on their own families (Rayleigh-quotient
        iteration deflated of family j) and write them into (lam, x, xl). Returns the extra
        candidates, [(symmetric conjugates), (conjugates of the partners' tracks)], or None to
        go dense, so both families' members at +-Im stay candidates and the dense rule picks."""
        sh = self.structured
        xr_prev, xl_prev = self._modal
        lam_c, x_c, ok_c, _ = sh.refine(om, predicted[conj], xr_prev[conj],
                                        deflate=(x[conj], xl[conj]))
        if not ok_c.all():
            self.stats['dense: lock-in partner did not converge'] += 1
            return None
        lam_sym = lam[conj].copy()
        if np.any(np.abs(lam_c - lam_sym) <= 1e-9 * np.abs(lam_sym)):
            self.stats['dense: lock-in partner on the same family'] += 1
            return None
        xl_c = sh.left_vectors(om, lam_c, xl_prev[conj])
        partners = [(lam_sym, x[conj].copy(), xl[conj].copy()), sh.conjugated(lam_c, x_c, xl_c)]
        lam[conj], x[conj], xl[conj] = lam_c, x_c, xl_c
        self.stats['lock-in partners tracked'] += 1
        return partners

    def _contested(self, om: float, lam, x, pred, own=None):
        """:func:`basis.contested_members` with the selection cost of the dense path: the
        members (f, m) within ``MEMBER_MARGIN`` of ``own`` (default: each label's tracked
        member's cost), and the costs used."""
        own = np.full(len(lam), np.nan) if own is None else own
        cost = SELECTION_COST
        return contested_members(lam, x, self.structured.psi, self.refs.eigenvalues, pred, om,
                                 cost.anchor_weight, cost.prediction_weight, self.MEMBER_MARGIN,
                                 own)

    def _candidates(self, om: float, lam, x, xl, contested, partners):
        """Step 3: the tracked eigenpairs, the lock-in partners' candidates and the contested
        members (f, m), each corrected from its shifted copy; (lam, x, xl) concatenated, or
        None to go dense."""
        parts = [(lam, x, xl)] + partners
        if contested:
            members = self._correct_members(om, lam, x, contested)
            if members is None:
                self.stats['dense: contested member did not converge'] += 1
                return None
            parts.append(members)
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))

    def _correct_members(self, om: float, lam, x, members):
        """The family members (f, m), each corrected from the shifted copy of track f:
        (lam, x, xl) of them, or None if one does not converge."""
        f_idx = np.array([f for f, _ in members])
        shifts = np.array([m - self.n for _, m in members])
        x0 = np.stack([_shift(x[f], m) for f, m in zip(f_idx, shifts)])
        lam_c, x_c, xl_c, ok_c, _ = self.structured.correct(om, lam[f_idx] + 1j * shifts * om,
                                                            x0)
        return (lam_c, x_c, xl_c) if ok_c.all() else None

    def _select_contested(self, om: float, pred, lam, x, contested, partners: bool,
                          candidates):
        """Step 3, selection: the dense rule (:func:`basis.select_basis`) on the candidates,
        accepted if no two choices share a family and every member that could beat a choice
        was a candidate; otherwise None to go dense."""
        lam_u, x_u, xl_u = candidates
        spec = self.structured.spectrum(om, lam_u, x_u, xl_u)
        sel = select_basis(spec, self.refs, pred, resolve_clash=False)
        if sel is None:
            # the family-distinct optimum may need a member that is no candidate: widen
            widened = self._widen_for_clash(om, pred, lam, x, contested, candidates)
            if widened is None:
                self.stats['dense: family clash among the candidates'] += 1
                return None
            if widened[1] is not candidates:
                contested, (lam_u, x_u, xl_u) = widened
                spec = self.structured.spectrum(om, lam_u, x_u, xl_u)
            sel = select_basis(spec, self.refs, pred, resolve_clash=True)
            self.stats['family clash resolved among widened candidates'] += 1
        if self._selection_shares_family(om, lam_u[sel], x_u[sel], partners):
            self.stats['dense: contested selection shares a family'] += 1
            return None
        # a label may have had to give way, so its choice can cost more than its own member:
        # rivals are judged against the cost of the choice
        _, chosen = self._contested(om, lam_u[sel], np.ascontiguousarray(x_u[sel]), pred)
        rivals, _ = self._contested(om, lam, x, pred, chosen)
        if not set(rivals) <= set(contested) | {(f, self.n) for f in range(len(lam))}:
            self.stats['dense: a choice has uncorrected rivals'] += 1
            return None
        self.stats['incremental (contested)'] += 1
        return self._accept(om, lam_u, x_u, xl_u, sel)

    def _widen_for_clash(self, om: float, pred, lam, x, contested, candidates):
        """A family clash among the candidates: correct every member within ``CLASH_MARGIN``
        of its label's own cost as well, so the family-distinct optimum (a label giving way
        to a dearer member of another family) is among them (inside a principal region it
        usually is already: the lock-in partners' families). The caller's rival check still
        applies. Returns (contested, candidates) - the given ones when nothing new is in reach -
        or None when too much is in reach or a member does not converge."""
        cost = SELECTION_COST
        wide, _ = contested_members(lam, x, self.structured.psi, self.refs.eigenvalues, pred,
                                    om, cost.anchor_weight, cost.prediction_weight,
                                    self.CLASH_MARGIN, np.full(len(lam), np.nan))
        have = set(contested)
        extra = [c for c in wide if c not in have and c[1] != self.n]
        if len(have) + len(extra) > 2 * self.MAX_CONTESTED:
            return None
        if not extra:                       # the optimum is among the candidates already
            return contested, candidates
        members = self._correct_members(om, lam, x, extra)
        if members is None:
            return None
        return (sorted(have | set(extra)),
                tuple(np.concatenate([c, e]) for c, e in zip(candidates, members)))

    def _selection_shares_family(self, om: float, lam, x, partners: bool) -> bool:
        """Do two of the selected eigenpairs (lam, x) share a family? With lock-in partners
        tracked, the pair (j, partner) counts only where the dense family test joins it."""
        pos = self._pos
        bad = [(a, c) for a, c in _shared_pairs(lam, x, om)
               if not (partners and c == a + 1 and a in pos
                       and not self._same_family(lam[a], lam[c], x[a], x[c], om))]
        if bad:
            bad = self._real_overlaps(om, lam, x, bad, [])
        return bool(bad)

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
        """The basis of the eigenpairs ``sel`` of (lam, x, xl); they become the tracked state."""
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

    def sweep(self, omegas, progress=None, desc: str = 'sweep') -> SweepResult:
        """Update along ``omegas`` (any order) and collect the tracked results.

        Parameters
        ----------
        omegas : (S,) array_like
            Mesh frequencies Omega [rad/s].
        progress : callable, optional
            ``progress(iterable, desc) -> iterable``, e.g. a progress bar.
        desc : str
            Passed to ``progress``.

        Returns
        -------
        SweepResult
        """
        om = np.asarray(omegas, dtype=float).ravel()
        it = om if progress is None else progress(om, desc)
        first_veering = len(self.veerings)
        lam, dl, nf, sc, b0, err = [], [], [], [], [], []
        for w in it:
            b = self.update(w)
            lam.append(b.eigenvalues)
            dl.append(b.derivative)
            nf.append(b.nf)
            sc.append(b.scores)
            b0.append(b.layers[b.n])
            err.append(b.errors)
        return SweepResult(om, self.n, np.array(lam), np.array(dl), np.array(nf), np.array(sc),
                           np.array(b0), self.basis.reference_hz.copy(),
                           list(self.veerings[first_veering:]), np.array(err))
