"""Basis eigenvalues and eigenvectors: one representative per family (paper Section 2.3).

Each Hill eigenvalue belongs to a family ``lambda_j + i k Omega`` whose eigenvectors are the same
vector shifted by k blocks. The basis eigenvalue is the centred member: the one whose stationary
block r_0 carries the mode. Modes are labelled by the time-invariant (n = 0) modes, numbered as in
Table 2: rigid-body pair first, then each elastic pair by frequency, positive frequency first.

Selection (why not "smallest |Im|" or "harmonic centroid"): near a coincidence such as
w3 + 2 Omega = w5 two families veer and those rules jump to the wrong member. Here each label j
scores every eigenpair by the content of reference mode j in its k = 0 block,

    S_ij = |phi_j^H r_(i,0)|^2 / ||r_i||^2       (phi_j: left time-invariant mode, phi^H psi = 1),

adds penalties for distance from the time-invariant and the predicted eigenvalue (Taylor
prediction, Eq. 20), and solves a one-to-one assignment (no two labels on one eigenpair, no two
labels on one family). The cost (:data:`SELECTION_COST`, :func:`label_cost`) is defined here
once: the dense selection (:func:`select_basis`) and the incremental path's screen of family
members (:func:`contested_members`) both use it. The rigid-body pair is not solved for: it is
split off exactly (see :mod:`system`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numba.extending import register_jitable
from scipy.optimize import linear_sum_assignment

from .hill import HillSpectrum, harmonic_indices, solve_dense
from .nf import normalization_factors
from .system import ElasticReduction

__all__ = ['SelectionCost', 'SELECTION_COST', 'label_cost', 'ModeReferences', 'content_scores',
           'same_family', 'select_basis', 'contested_members', 'BasisSolution',
           'basis_from_spectrum', 'solve_basis', 'truncation_errors']


@dataclass(frozen=True)
class SelectionCost:
    """Weights of the basis-selection cost (:func:`label_cost`), dimensionless.

    Parameters
    ----------
    anchor_weight : float
        Weight of |lambda_i - lambda_j^0| / Omega, the distance from the time-invariant
        eigenvalue: it picks the family member continuously connected to the n = 0 mode
        (members lie Omega apart, the fundamental frequencies move far less, Fig. 10).
    prediction_weight : float
        Weight of |lambda_i - lambda_j^pred| / Omega, the distance from the Taylor prediction
        (Eq. 20); small, so it only breaks ties and the selection stays a function of Omega.
    """

    anchor_weight: float = 0.5
    prediction_weight: float = 1e-3


#: The one selection cost of the package: dense (:func:`select_basis`) and incremental
#: (:func:`contested_members`, via :class:`~.continuation.ContinuationTracker`) alike.
SELECTION_COST = SelectionCost()


@register_jitable
def label_cost(content, anchor_distance, prediction_distance, omega_rad_s, anchor_weight,
               prediction_weight):
    """Cost of giving label j the eigenpair i (smaller is better); numpy arrays or scalars, and
    callable from compiled kernels.

    Parameters
    ----------
    content : float or array
        S_ij, content of reference mode j in the k = 0 block of eigenpair i (at most ~1).
    anchor_distance : float or array, 1/s
        |lambda_i - lambda_j^0|.
    prediction_distance : float or array, 1/s
        |lambda_i - lambda_j^pred| (0 without a prediction).
    omega_rad_s : float, rad/s
        Mesh frequency Omega, the scale of the distances.
    anchor_weight : float
        :attr:`SelectionCost.anchor_weight`.
    prediction_weight : float
        :attr:`SelectionCost.prediction_weight`.

    Returns
    -------
    float or array
        -S_ij + anchor_weight d0 / Omega + prediction_weight d_pred / Omega.
    """
    return (-content + anchor_weight * anchor_distance / omega_rad_s
            + prediction_weight * prediction_distance / omega_rad_s)


@dataclass
class ModeReferences:
    """Time-invariant elastic modes (eigenpairs of A_0 of the elastic system), in label order.

    The labels of the basis: positive frequency first of each conjugate pair, pairs by
    frequency (Table 2 numbering after the rigid pair). Build with :meth:`of`.

    Parameters
    ----------
    eigenvalues : (s,) complex array, 1/s
        Eigenvalues lambda_j^0 of A_0, s = 2 Ne.
    right : (s, s) complex array
        Right modes psi_j (unit columns).
    left : (s, s) complex array
        Left modes phi_j (columns), phi_j^H psi_k = delta_jk.
    """

    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray

    @classmethod
    def of(cls, reduction: ElasticReduction) -> 'ModeReferences':
        """The time-invariant modes of ``reduction`` in label order."""
        a0 = reduction.state_harmonics(0)[0]
        # A_0 is real; the real solver returns exactly conjugate vector pairs
        w, vr = np.linalg.eig(a0.real if not np.any(a0.imag) else a0)
        # label order: by |Im| (then |lambda|), positive frequency first of each pair
        order = np.lexsort((-np.sign(w.imag), np.round(np.abs(w), 9), np.round(np.abs(w.imag), 9)))
        vr = vr / np.linalg.norm(vr, axis=0)
        order = _adjacent_pairs(order, w, vr)
        w, vr = w[order], vr[:, order]
        vr = _canonical_degenerate(w, vr, reduction.state_harmonics(DEGENERATE_KMAX))
        vl = np.linalg.inv(vr).conj().T          # phi_j^H psi_k = delta_jk
        return cls(w, vr, vl)


#: Stiffness harmonics that orient a repeated mode's eigenspace (:func:`_canonical_degenerate`).
DEGENERATE_KMAX = 4


def _canonical_degenerate(w, vr, ah):
    """``vr`` with each repeated frequency's modes (identical planets in phase, identical
    stages) rotated to a basis that does not depend on LAPACK: the eigenvectors of
    Q^H (sum_(k != 0) A_k^H A_k) Q over the orthonormalised eigenspace Q, most strongly
    modulated first (the zeroth-order states of degenerate perturbation theory), each with
    its largest component real and positive; the conjugate labels get the conjugates."""
    vr = vr.copy()
    kmax = ah.shape[0] // 2
    m = sum(a.conj().T @ a for k, a in enumerate(ah) if k != kmax)
    pos = [i for i in range(len(w)) if w[i].imag > 0]
    done = set()
    for i in pos:
        if i in done:
            continue
        grp = [j for j in pos if abs(w[j] - w[i]) <= 1e-8 * abs(w[i])]
        done.update(grp)
        if len(grp) < 2:
            continue
        q, _ = np.linalg.qr(vr[:, grp])
        _, u = np.linalg.eigh(q.conj().T @ m @ q)
        v = q @ u[:, ::-1]
        big = v[np.argmax(np.abs(v), axis=0), np.arange(v.shape[1])]
        v = v * (np.abs(big) / big)
        vr[:, grp] = v
        vr[:, [j + 1 for j in grp]] = v.conj()        # pairs are adjacent (_adjacent_pairs)
    return vr


def _adjacent_pairs(order, w, vr):
    """``order`` with each positive-frequency mode followed by its conjugate partner.

    With repeated frequencies (identical stages in a chain) the sort alone gives +a +b -a -b;
    the partner of a is the mode whose vector is conj(psi_a) (exact for a real A_0)."""
    out, used = [], set()
    for i in order:
        if i in used or w[i].imag < 0:
            continue
        out.append(i)
        used.add(i)
        if w[i].imag > 0:
            rest = [j for j in order if j not in used and w[j].imag < 0]
            j = min(rest, key=lambda j: np.linalg.norm(vr[:, j] - np.conj(vr[:, i])))
            out.append(j)
            used.add(j)
    out += [j for j in order if j not in used]      # unpaired (cannot happen for real A_0)
    return np.array(out)


def content_scores(spectrum: HillSpectrum, refs: ModeReferences) -> np.ndarray:
    """S (labels, eigenpairs): share of reference mode j in the k = 0 block of eigenpair i,
    |phi_j^H r_(i,0)|^2 / ||r_i||^2."""
    n = spectrum.n
    v = spectrum.right
    block0 = v[:, n, :]                                        # (P, s)
    energy = np.einsum('pks,pks->p', v.conj(), v).real
    a = refs.left.conj().T @ block0.T                           # (labels, P)
    return np.abs(a) ** 2 / energy[None, :]


def same_family(lam_a, lam_b, a, b, omega_rad_s: float, tol: float = 1e-4) -> bool:
    """Are eigenpairs (lam_a, a) and (lam_b, b) members of one family (shifted copies of each
    other)? a, b: harmonic blocks (2n+1, s) in state coordinates. Congruent within
    tol max(Omega, |lam_a|), overlap of the shifted blocks > 0.9."""
    om = omega_rad_s
    n = (a.shape[0] - 1) // 2
    d = lam_b - lam_a
    m = int(np.rint(d.imag / om))
    if m == 0 or abs(d - 1j * m * om) > tol * max(om, abs(lam_a)):
        return False
    # member with shift m: r'_k = r_(k+m)
    lo, hi = max(-n, -n - m), min(n, n - m)
    if lo > hi:
        return False
    ka = np.arange(lo + m, hi + m + 1) + n
    kb = np.arange(lo, hi + 1) + n
    ov = abs(np.vdot(a[ka].ravel(), b[kb].ravel()))
    return ov > 0.9 * np.linalg.norm(a) * np.linalg.norm(b)


def _same_family(spectrum: HillSpectrum, i: int, j: int, tol: float) -> bool:
    """:func:`same_family` for eigenpairs i and j of ``spectrum``."""
    return same_family(spectrum.eigenvalues[i], spectrum.eigenvalues[j], spectrum.right[i],
                       spectrum.right[j], spectrum.omega_rad_s, tol)


def _family_clash(spectrum: HillSpectrum, sel: np.ndarray):
    """The first pair of labels (a, b) whose selected eigenpairs share a family, or None."""
    for a in range(len(sel)):
        for b in range(a + 1, len(sel)):
            # loose congruence (truncated members differ slightly), decided by overlap
            if _same_family(spectrum, sel[a], sel[b], 1e-4):
                return a, b
    return None


def select_basis(spectrum: HillSpectrum, refs: ModeReferences, predicted=None,
                 anchor_weight: float = SELECTION_COST.anchor_weight,
                 prediction_weight: float = SELECTION_COST.prediction_weight,
                 scores: np.ndarray | None = None, resolve_clash: bool = True
                 ) -> np.ndarray | None:
    """Choose the basis member of each labelled elastic mode among the eigenpairs of a spectrum.

    Minimises the total :func:`label_cost` by a one-to-one assignment,

        -S_ij + anchor_weight |lambda_i - lambda_j^0| / Omega
              + prediction_weight |lambda_i - lambda_j^pred| / Omega,

    subject to one label per family: when the plain assignment puts two labels on one family,
    labels are assigned to families instead (each at its cheapest member), which is the
    constrained optimum, not a greedy repair. lambda_j^0 is the time-invariant
    eigenvalue: the basis member is the one continuously connected to it as the stiffness
    variation is switched on. The Taylor prediction (Eq. 20) only breaks ties, so the result is
    a function of Omega alone: sweeps in either direction agree.

    Parameters
    ----------
    spectrum : HillSpectrum
        Eigenpairs at one Omega (all of them, or the incremental path's candidates).
    refs : ModeReferences
        The labels (s = 2 Ne time-invariant modes).
    predicted : (s,) complex array_like, 1/s, optional
        Taylor-predicted eigenvalue of each label; no tie-break without.
    anchor_weight : float, optional
        Weight of the distance from lambda_j^0 (default :data:`SELECTION_COST`).
    prediction_weight : float, optional
        Weight of the distance from the prediction (default :data:`SELECTION_COST`).
    scores : (s, P) float array, optional
        :func:`content_scores` of ``spectrum``, if already computed.
    resolve_clash : bool, optional
        False: return None instead of resolving a family clash (the incremental path, whose
        candidates may lack the member the constrained optimum needs, then solves densely).

    Returns
    -------
    (s,) int array or None
        Index into ``spectrum`` of each label's basis eigenpair, in label order.
    """
    S = content_scores(spectrum, refs) if scores is None else scores
    om = max(spectrum.omega_rad_s, 1e-12)
    lam = spectrum.eigenvalues[None, :]
    to_prediction = 0.0 if predicted is None else np.abs(lam - np.asarray(predicted)[:, None])
    cost = label_cost(S, np.abs(lam - refs.eigenvalues[:, None]), to_prediction, om,
                      anchor_weight, prediction_weight)
    rows, cols = linear_sum_assignment(cost)
    sel = cols[np.argsort(rows)]
    if _family_clash(spectrum, sel) is not None:
        if not resolve_clash:
            return None
        sel = _family_distinct(spectrum, cost, sel)
    return _conjugate_ties(sel, cost, spectrum.eigenvalues, refs.eigenvalues)


#: Cost difference below which two assignments are equal claims (rounding decides them).
TIE_COST = 1e-9


def _conjugate_ties(sel: np.ndarray, cost: np.ndarray, lam: np.ndarray,
                    lam0: np.ndarray) -> np.ndarray:
    """Equal claims of a conjugate label pair decided by physics, not rounding.

    Inside a principal parametric region the pair locks onto two self-conjugate families
    with split damping, and both labels claim both equally. The positive-frequency label then
    takes the member with the larger Re(lambda) (the one the excitation feeds): every solution
    path agrees, and causes and growth rates always sit on the positive label."""
    out = sel.copy()
    for j in range(len(sel) - 1):
        if not (lam0[j].imag > 0 and abs(lam0[j + 1] - np.conj(lam0[j])) <= 1e-9 * abs(lam0[j])):
            continue
        a, b = out[j], out[j + 1]
        if lam[b].real <= lam[a].real:
            continue
        # the other assignment: each label takes the conjugate of the other's member
        c, d = (int(np.argmin(np.abs(lam - np.conj(lam[i])))) for i in (b, a))
        exact = (abs(lam[c] - np.conj(lam[b])) <= 1e-9 * abs(lam[b])
                 and abs(lam[d] - np.conj(lam[a])) <= 1e-9 * abs(lam[a]))
        swapped = cost[j, c] + cost[j + 1, d] - cost[j, a] - cost[j + 1, b]
        if exact and c != d and abs(swapped) <= TIE_COST:
            out[j], out[j + 1] = c, d
    return out


#: Members per label considered by the family-distinct assignment: a label's choice is always
#: among its cheapest few (members of one family lie Omega apart, their cost rises fast).
FAMILY_CANDIDATES = 6


def _family_distinct(spectrum: HillSpectrum, cost: np.ndarray, sel: np.ndarray) -> np.ndarray:
    """The assignment of least total cost with one label per family (global, not greedy).

    Labels are assigned to families, each at its cheapest member: a family-distinct choice
    never gains from a dearer member, so an assignment of labels to families (the
    ``FAMILY_CANDIDATES`` cheapest members of each label and the clashing choice, grouped
    into families) solves the constrained problem exactly."""
    labels, pairs = cost.shape
    k = min(FAMILY_CANDIDATES, pairs)
    cand = np.unique(np.concatenate([np.argsort(cost, axis=1)[:, :k].ravel(), sel]))
    family = _families(spectrum, cand)
    fams = np.unique(family)
    if fams.size < labels:
        # families merge at an exceptional point (a lock-in edge): no family-distinct choice
        # among the cheapest members; keep the plain assignment
        return sel
    fam_cost = np.full((labels, fams.size), 1e6)
    member = np.zeros((labels, fams.size), dtype=int)
    for c, f in enumerate(fams):
        idx = cand[family == f]
        best = np.argmin(cost[:, idx], axis=1)
        member[:, c] = idx[best]
        fam_cost[:, c] = cost[np.arange(labels), idx[best]]
    rows, cols = linear_sum_assignment(fam_cost)
    out = np.empty(labels, dtype=int)
    out[rows] = member[rows, cols]
    return out


def _families(spectrum: HillSpectrum, cand: np.ndarray) -> np.ndarray:
    """Family id of each candidate eigenpair (union of :func:`same_family` relations)."""
    fam = np.arange(cand.size)
    for a in range(cand.size):
        for b in range(a + 1, cand.size):
            if fam[b] != b:
                continue                     # already joined to an earlier family
            if _same_family(spectrum, cand[a], cand[b], 1e-4):
                fam[b] = fam[a]
    return fam


@njit(cache=True, error_model='numpy')
def _abs2(z):
    """|z|^2 without the square root."""
    return z.real * z.real + z.imag * z.imag


@njit(cache=True, error_model='numpy')
def contested_members(lam, x, psi, lam0, pred, om, anchor_weight, prediction_weight, margin,
                      own_in):
    """Family members that could win a label in :func:`select_basis` (incremental screen).

    Each tracked family f (eigenpair lam[f], modal-frame blocks x[f]) has members
    lambda_fm = lambda_f + i (m - n) Omega whose block m becomes block 0; in the modal frame the
    content of label j in that block is |x_(f,m,j)|^2 / ||r_f||^2. A member is contested when
    its :func:`label_cost` for some label j comes within ``margin`` of ``own_in[j]`` or, where
    that is NaN, of label j's own tracked member (f = j, m = n).

    Parameters
    ----------
    lam : (L,) complex array, 1/s
        Tracked eigenvalues, label order.
    x : (L, 2n+1, s) complex array
        Their right eigenvectors in the modal frame (C-contiguous).
    psi : (s, s) complex array
        Time-invariant right modes (modal frame -> state coordinates).
    lam0 : (s,) complex array, 1/s
        Time-invariant eigenvalues lambda_j^0.
    pred : (s,) complex array, 1/s
        Taylor-predicted eigenvalues.
    om : float, rad/s
        Mesh frequency Omega.
    anchor_weight : float
        :attr:`SelectionCost.anchor_weight`.
    prediction_weight : float
        :attr:`SelectionCost.prediction_weight`.
    margin : float
        Cost margin (dimensionless, as the cost).
    own_in : (L,) float array
        Reference cost per label, NaN for the own member's.

    Returns
    -------
    list of (int, int)
        Contested members (f, m), sorted, unique.
    (L,) float array
        The reference costs used.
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
        own[j] = label_cost(_abs2(x[j, n, j]) / energy[j], abs(lam[j] - lam0[j]),
                            abs(lam[j] - pred[j]), om, anchor_weight, prediction_weight)
        if not np.isnan(own_in[j]):
            own[j] = own_in[j]
        # the content term is at most 1 and the prediction term >= 0, so members farther
        # from lambda_j^0 than this cannot come within the margin
        reach[j] = (om * (own[j] + margin + 1.0) / anchor_weight) ** 2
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
                cost = label_cost(_abs2(x[f, m, j]) / energy[f], np.sqrt(d0),
                                  np.sqrt(_abs2(lfm - pred[j])), om, anchor_weight,
                                  prediction_weight)
                if cost < own[j] + margin:
                    hit[f, m] = True
                    break
    out = []
    for f in range(L):
        for m in range(R):
            if hit[f, m]:
                out.append((f, m))
    return out, own


@dataclass
class BasisSolution:
    """The 2N basis eigenvalues and periodic eigenvectors at one mesh frequency.

    Built by :func:`solve_basis` or :meth:`ContinuationTracker.update`.

    Parameters
    ----------
    omega_rad_s : float, rad/s
        Mesh frequency Omega.
    n : int
        Number of harmonics.
    eigenvalues : (2N,) complex array, 1/s
        Basis eigenvalues in label order (rigid pair first, then elastic pairs).
    layers : (2n+1, 2N, 2N) complex array
        R_k = [r_(1,k) ... r_(2N,k)], k = -n..n, in full-DOF state coordinates (Section 2.2);
        each elastic column normalised to ||r_(j,0)|| = 1, the largest displacement entry of
        r_(j,0) real positive. Rigid pair: r_1 = [phi; 0], r_2 = [0; phi] (a Jordan chain,
        A r_2 = r_1), k = 0 only.
    derivative : (2N,) complex array
        Exact d lambda / d Omega (dimensionless, Section 2.3 improved), the slope of the Taylor
        prediction (Eq. 20); 0 for the rigid pair, NaN without left eigenvectors.
    n_dof : int
        Number of DOFs N.
    jordan : list of (int, int)
        Rigid chains (a, b) with r_b the generalised vector of r_a.
    reference_hz : (2N,) float array, Hz
        Time-invariant (n = 0) signed frequency of each label, 0 for the rigid pair.
    spectrum_index : (2Ne,) int array, optional
        Index of each elastic label's eigenpair in the spectrum it was selected from.
    scores : (2Ne,) float array, optional
        Content of each label's reference mode in the k = 0 block of its eigenpair.
    _tail : tuple, optional
        What :attr:`errors` is computed from on first use (internal; leave None).
    _errors : (2N,) float array, optional
        Cache of :attr:`errors` (internal; leave None).
    _left : (2n+1, 2N, 2N) complex array, optional
        Cache of :attr:`left_layers` (internal; leave None).
    _nf : (2N, 2n+1) float array, optional
        Cache of :attr:`nf` (internal; computed from ``layers`` when None).
    """

    omega_rad_s: float
    n: int
    eigenvalues: np.ndarray
    layers: np.ndarray
    derivative: np.ndarray
    n_dof: int
    jordan: list
    reference_hz: np.ndarray
    spectrum_index: np.ndarray | None = None
    scores: np.ndarray | None = None
    _tail: tuple | None = field(default=None, repr=False)
    _errors: np.ndarray | None = field(default=None, repr=False)
    _left: np.ndarray | None = field(default=None, repr=False)
    _nf: np.ndarray | None = field(default=None, repr=False)

    @property
    def errors(self) -> np.ndarray:
        """(2N,) truncation error estimate of each basis eigenvalue [1/s]
        (:func:`truncation_errors`, computed on first use; 0 for the exact rigid pair, NaN
        where it is not known)."""
        if self._errors is None:
            err = np.full(self.n_modes, np.nan)
            err[self.rigid_modes] = 0.0
            if self._tail is not None:
                err[self.elastic_modes] = truncation_errors(*self._tail)
            self._errors = err
        return self._errors

    @property
    def n_modes(self) -> int:
        """Number of basis modes 2N."""
        return self.eigenvalues.size

    @property
    def harmonics(self) -> np.ndarray:
        """Harmonic numbers k = -n..n of the layers."""
        return harmonic_indices(self.n)

    @property
    def rigid_modes(self) -> np.ndarray:
        """Indices of the rigid-body modes."""
        return np.arange(2 * len(self.jordan))       # the rigid chains come first

    @property
    def elastic_modes(self) -> np.ndarray:
        """Indices of the elastic modes."""
        return np.arange(2 * len(self.jordan), self.n_modes)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Damped frequency Im(lambda) / 2 pi (signed: the conjugate partner is negative)."""
        return self.eigenvalues.imag / (2 * np.pi)

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """|lambda| / 2 pi, the undamped natural frequency for proportional damping."""
        return np.abs(self.eigenvalues) / (2 * np.pi)

    @property
    def damping_ratios(self) -> np.ndarray:
        """-Re(lambda) / |lambda|, NaN for the rigid pair."""
        with np.errstate(invalid='ignore', divide='ignore'):
            z = -self.eigenvalues.real / np.abs(self.eigenvalues)
        z[self.rigid_modes] = np.nan
        return z

    @property
    def period_s(self) -> float:
        """Mesh period T = 2 pi / Omega in s."""
        return 2 * np.pi / self.omega_rad_s

    @property
    def multipliers(self) -> np.ndarray:
        """Floquet multipliers exp(lambda T)."""
        return np.exp(self.eigenvalues * self.period_s)

    @property
    def nf(self) -> np.ndarray:
        """Normalization factors NF_(j,k) (Eq. 23), shape (2N, 2n+1)."""
        if self._nf is None:
            self._nf = normalization_factors(self.layers)
        return self._nf

    def label(self, j: int) -> str:
        """Human label of mode index j (0-based), e.g. 'mode 3 (399 Hz)'."""
        return f'mode {j + 1} ({abs(self.reference_hz[j]):.0f} Hz)'

    # ---- periodic eigenvectors in time (Eq. 7, 11-14)
    def phase_factors(self, t_s) -> np.ndarray:
        """e^(i k Omega t) for times t_s (T,) and k = -n..n, shape (T, 2n+1)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        return np.exp(1j * self.omega_rad_s * np.multiply.outer(t, self.harmonics))

    def mode_matrix(self, t_s) -> np.ndarray:
        """R(t) = sum_k R_k e^{i k Omega t} (Eq. 7, 11), shape (T, 2N, 2N)."""
        return np.einsum('tk,kij->tij', self.phase_factors(t_s), self.layers)

    def mode_shapes(self, theta_rad) -> np.ndarray:
        """Displacement part of r_j over mesh position theta = Omega t (Fig. 7): (T, N, 2N)."""
        t = np.asarray(theta_rad, dtype=float) / self.omega_rad_s
        return self.mode_matrix(t)[:, :self.n_dof, :]

    @property
    def left_layers(self) -> np.ndarray:
        """L_l, l = -n..n, from the truncated block-Toeplitz system sum_l R_(r-l) L_l = delta_r0 I
        (Eq. 13-14). Shape (2n+1, 2N, 2N)."""
        if self._left is None:
            n, m = self.n, self.n_modes
            kk = harmonic_indices(n)
            d = kk[:, None] - kk[None, :]
            ok = np.abs(d) <= n
            blocks = np.where(ok[:, :, None, None], self.layers[np.clip(d + n, 0, 2 * n)], 0)
            big = blocks.transpose(0, 2, 1, 3).reshape((2 * n + 1) * m, (2 * n + 1) * m)
            rhs = np.zeros(((2 * n + 1) * m, m), dtype=complex)
            rhs[n * m:(n + 1) * m] = np.eye(m)
            self._left = np.linalg.solve(big, rhs).reshape(2 * n + 1, m, m)
        return self._left

    def left_matrix(self, t_s) -> np.ndarray:
        """L(t) = sum_l L_l e^{i l Omega t} (Eq. 12), shape (T, 2N, 2N)."""
        return np.einsum('tk,kij->tij', self.phase_factors(t_s), self.left_layers)


@njit(cache=True, error_model='numpy')
def _assemble(vec, left, n, basis, refs_left, layers, col0):
    """Normalise the selected elastic eigenvectors and write them into ``layers``.

    vec, left : (L, 2n+1, 2Ne) right/left harmonic blocks (left may have zero rows: no
    derivative); basis : (N, Ne) orthonormal elastic basis E; refs_left : (2Ne, 2Ne) phi_j.
    Column col0 + j of layers (2n+1, 2N, *) gets r_j in full-DOF state coordinates with
    ||r_(j,0)|| = 1 and the largest displacement entry of r_(j,0) real positive.
    Returns d lambda / d Omega (L,) (Section 2.3), NF (L, 2n+1) (Eq. 23) and the content of
    label j in the k = 0 block of eigenpair j (L,).
    """
    L, R, s = vec.shape
    nd, ne = basis.shape
    dl = np.full(L, np.nan + 0j)
    nf = np.empty((L, R))
    score = np.empty(L)
    for j in range(L):
        # pivot: largest displacement entry of r_0
        best, ip, n0, energy = -1.0, 0, 0.0, 0.0
        for i in range(s):
            a = vec[j, n, i]
            m = a.real * a.real + a.imag * a.imag
            n0 += m
            if i < ne and m > best:
                best, ip = m, i
        piv = vec[j, n, ip]
        scale = (abs(piv) / piv) / np.sqrt(n0) if n0 > 0 else 1.0 + 0j
        num, den = 0j, 0j
        for r in range(R):
            nr = 0.0
            for i in range(s):
                a = vec[j, r, i]
                nr += a.real * a.real + a.imag * a.imag
            energy += nr
            nf[j, r] = np.sqrt(n0 / nr) if nr > 0 else np.inf
            for d in range(nd):
                u, v = 0j, 0j
                for e in range(ne):
                    u += basis[d, e] * vec[j, r, e]
                    v += basis[d, e] * vec[j, r, ne + e]
                layers[r, d, col0 + j] = u * scale
                layers[r, nd + d, col0 + j] = v * scale
            if left.shape[0]:
                for i in range(s):
                    c = np.conj(left[j, r, i]) * vec[j, r, i]
                    num += c * (-1j * (r - n))
                    den += c
        nf[j, n] = 1.0
        if left.shape[0] and den != 0:
            dl[j] = num / den
        a0 = 0j
        for i in range(s):
            a0 += np.conj(refs_left[i, j]) * vec[j, n, i]
        score[j] = (a0.real * a0.real + a0.imag * a0.imag) / energy if energy > 0 else 0.0
    return dl, nf, score


def basis_from_spectrum(spectrum: HillSpectrum, reduction: ElasticReduction,
                        refs: ModeReferences, sel: np.ndarray,
                        scores: np.ndarray | None = None) -> BasisSolution:
    """Assemble the full-DOF :class:`BasisSolution` from selected elastic eigenpairs
    (``scores``: the label contents if already known; computed otherwise)."""
    n, om = spectrum.n, spectrum.omega_rad_s
    ndof, p = reduction.system.ndof, reduction.n_rigid
    sel = np.asarray(sel)
    vec = np.ascontiguousarray(spectrum.right[sel])                 # (s, 2n+1, 2Ne)
    left = (np.ascontiguousarray(spectrum.left[sel]) if spectrum.left is not None
            else np.zeros((0,) + vec.shape[1:], dtype=complex))
    layers, nf_rigid, jordan = _rigid_part(reduction, n)
    dl_el, nf_el, sc = _assemble(vec, left, n, np.ascontiguousarray(reduction.basis),
                                 np.ascontiguousarray(refs.left), layers, 2 * p)
    lam = np.zeros(2 * p + len(sel), dtype=complex)
    lam[2 * p:] = spectrum.eigenvalues[sel]
    dl = np.zeros_like(lam)
    dl[2 * p:] = dl_el
    if spectrum.left is None:
        dl[:] = np.nan
    ref_hz = np.concatenate([np.zeros(2 * p), refs.eigenvalues.imag / (2 * np.pi)])
    # the error estimate costs about an incremental update: computed only when asked for
    tail = (vec, left if spectrum.left is not None else None, spectrum.eigenvalues[sel],
            _state_harmonics(reduction, n), n, om)
    return BasisSolution(om, n, lam, layers, dl, ndof, list(jordan), ref_hz, sel,
                         sc if scores is None else scores, tail,
                         _nf=np.concatenate([nf_rigid, nf_el]))


def _state_harmonics(reduction: ElasticReduction, n: int) -> np.ndarray:
    """A_k, |k| <= 2n, of ``reduction`` (cached per n): what the truncated blocks couple to."""
    cache = reduction.__dict__.setdefault('_state_harmonics', {})
    if n not in cache:
        cache[n] = np.ascontiguousarray(reduction.state_harmonics(2 * n))
    return cache[n]


def _tail_couplings(ah: np.ndarray, n: int):
    """(C_out, C_in, k) for the dropped blocks k, n < |k| <= 2n: C_out (K s, (2n+1) s) maps
    the kept blocks m to sum_m A_(k-m) r_m, C_in the same with A_(m-k)^H for left vectors
    (zero where |k - m| > 2n); cached on the array."""
    key = (id(ah), n)
    hit = _TAIL_CACHE.get(key)
    if hit is not None and hit[0] is ah:
        return hit[1]
    k = np.concatenate([np.arange(n + 1, 2 * n + 1), np.arange(-2 * n, -n)])
    m = np.arange(-n, n + 1)
    d = k[:, None] - m[None, :]
    ok = (np.abs(d) <= 2 * n)[..., None, None]
    idx = np.clip(d, -2 * n, 2 * n) + 2 * n
    s = ah.shape[1]
    c_out = np.where(ok, ah[idx], 0).transpose(0, 2, 1, 3).reshape(k.size * s, m.size * s)
    c_in = np.where(ok, ah[4 * n - idx].conj().swapaxes(-1, -2), 0).transpose(
        0, 2, 1, 3).reshape(k.size * s, m.size * s)
    out = (c_out, c_in, k)
    _TAIL_CACHE.clear()                          # one model at a time is the common case
    _TAIL_CACHE[key] = (ah, out)
    return out


_TAIL_CACHE: dict = {}


def truncation_errors(vec: np.ndarray, left: np.ndarray, lam: np.ndarray, ah: np.ndarray,
                      n: int, omega_rad_s: float) -> np.ndarray:
    """Error estimate of truncated Hill eigenvalues from their eigenvectors' tails.

    The truncated eigenpair (lambda, r), with its left vector l, leaves in the blocks
    n < |k| <= 2n that the truncation drops the residual res_k = sum_m A_(k-m) r_m (the
    eigenvector's tail couples to them: the PeriodicMatrices.jl ``psceighr`` idea). One step of
    the Schur complement of those blocks (Eq. 9: block k is A_0 - i k Omega) gives the
    eigenvalue they would add,

        d lambda = sum_k lres_k^H (lambda + i k Omega - A_0)^-1 res_k / (l^H r),
        lres_k = sum_m A_(m-k)^H l_m,

    second order in the tail: |d lambda| [1/s] estimates the truncation error.

    Parameters
    ----------
    vec, left : (L, 2n+1, s) complex array
        Right and left eigenvectors, blocks k = -n..n in state coordinates.
    lam : (L,) complex array, 1/s
    ah : (4n+1, s, s) complex array
        State-matrix harmonics A_k, k = -2n..2n.
    n : int
    omega_rad_s : float, rad/s

    Returns
    -------
    (L,) float array, 1/s (NaN without left vectors)
    """
    if left is None or left.shape[0] != vec.shape[0]:
        return np.full(vec.shape[0], np.nan)
    c_out, c_in, k = _tail_couplings(ah, n)
    L, s = vec.shape[0], vec.shape[2]
    res = (vec.reshape(L, -1) @ c_out.T).reshape(L, k.size, s)           # (L, K, s)
    lres = (left.reshape(L, -1) @ c_in.T).reshape(L, k.size, s)
    g = (lam[:, None] + 1j * omega_rad_s * k[None, :])[..., None, None] * np.eye(vec.shape[2])
    g = g - ah[2 * n]
    d_lam = np.einsum('lki,lki->l', lres.conj(), np.linalg.solve(g, res[..., None])[..., 0])
    norm = np.einsum('lks,lks->l', left.conj(), vec)
    return np.abs(d_lam / norm)


def _rigid_part(reduction: ElasticReduction, n: int):
    """Layers (2n+1, 2N, 2N) holding only the rigid chains (r_1 = [phi; 0], r_2 = [0; phi],
    k = 0), their NF rows and the Jordan pairs; cached per reduction and n."""
    cache = reduction.__dict__.setdefault('_rigid_layers', {})
    if n not in cache:
        ndof, p = reduction.system.ndof, reduction.n_rigid
        layers = np.zeros((2 * n + 1, 2 * ndof, 2 * ndof), dtype=complex)
        nf = np.full((2 * p, 2 * n + 1), np.inf)
        nf[:, n] = 1.0
        jordan = []
        for r in range(p):
            phi = reduction.rigid[:, r] / np.linalg.norm(reduction.rigid[:, r])
            phi = phi * np.sign(phi[np.argmax(np.abs(phi))])
            layers[n, :ndof, 2 * r] = phi
            layers[n, ndof:, 2 * r + 1] = phi
            jordan.append((2 * r, 2 * r + 1))
        cache[n] = (layers, nf, tuple(jordan))
    layers, nf, jordan = cache[n]
    return layers.copy(), nf, jordan


def solve_basis(reduction: ElasticReduction, n: int, omega_rad_s: float,
                refs: ModeReferences | None = None, predicted=None,
                state_harmonics: np.ndarray | None = None) -> BasisSolution:
    """The basis at one Omega from a dense Hill solve and :func:`select_basis` (no history).

    Parameters
    ----------
    reduction : ElasticReduction
        The elastic system.
    n : int
        Number of harmonics.
    omega_rad_s : float, rad/s
        Mesh frequency Omega.
    refs : ModeReferences, optional
        The labels; computed from ``reduction`` when omitted.
    predicted : (2Ne,) complex array_like, 1/s, optional
        Taylor-predicted elastic eigenvalues (Eq. 20), a tie-break for the selection.
    state_harmonics : (4n+1, 2Ne, 2Ne) complex array, 1/s, optional
        ``reduction.state_harmonics(2 n)``, if already computed.

    Returns
    -------
    BasisSolution
        Eigenvalues, layers, NF (Eq. 23) and d lambda / d Omega of the 2N basis modes.
    """
    refs = ModeReferences.of(reduction) if refs is None else refs
    ah = reduction.state_harmonics(2 * n) if state_harmonics is None else state_harmonics
    spec = solve_dense(ah, n, omega_rad_s, left=True)
    scores = content_scores(spec, refs)
    sel = select_basis(spec, refs, predicted, scores=scores)
    return basis_from_spectrum(spec, reduction, refs, sel, scores[np.arange(len(sel)), sel])
