"""The incremental update gives the dense answers (the path that ran must not matter)."""
import numpy as np
import pytest

from gear_modal_ros.core import corrector
from gear_modal_ros.core.basis import ModeReferences
from gear_modal_ros.core.continuation import ContinuationTracker
from gear_modal_ros.model.generators import torsional_chain
from gear_modal_ros.core.hill import hyper_matrix


def compare(red, n, omegas, every, idx=None):
    inc = ContinuationTracker(red, n)
    r = inc.sweep(omegas)
    dense = ContinuationTracker(red, n, incremental=False)
    if idx is None:
        idx = np.arange(0, len(omegas), every)
    d = dense.sweep(omegas[idx])
    lam_rel = np.abs(r.eigenvalues[idx] - d.eigenvalues) / np.maximum(np.abs(d.eigenvalues), 1)
    fin = np.isfinite(d.nf)
    np.testing.assert_array_equal(np.isfinite(r.nf[idx]), fin)
    nf_rel = np.abs(r.nf[idx][fin] - d.nf[fin]) / d.nf[fin]
    return inc.stats, lam_rel.max(), nf_rel.max()


def test_paper_case_n18_sweep_matches_dense(paper_reduction):
    """Every 10th step here; ``make bench`` compares all 1491. A family clash among the
    candidates goes dense (the family-distinct optimum may need a member that is no
    candidate): 25 of the 1491 steps."""
    omegas = np.arange(10.0, 1500.0 + 1e-9, 1.0)
    stats, lam_err, nf_err = compare(paper_reduction, 18, omegas, 10)
    assert lam_err < 1e-8
    assert nf_err < 1e-6
    n_inc = stats['incremental'] + stats['incremental (contested)']
    assert n_inc > 0.97 * len(omegas)         # the corrector carried the sweep
    assert stats['dense'] < 0.03 * len(omegas)


def test_lock_in_regions_match_dense_at_every_step(paper_reduction):
    """Principal parametric regions 2 w_j = k Omega (mode 3: k = 6, 5, 4 near 836, 1003 and
    1253 rad/s): the partner label is tracked on its own family there (no dense fallback
    needed), and every step agrees with the dense solve."""
    omegas = np.arange(820.0, 1262.0, 1.0)
    near = np.zeros(len(omegas), dtype=bool)
    for c in (835.6, 1002.8, 1253.5):
        near |= np.abs(omegas - c) <= 8.0
    stats, lam_err, nf_err = compare(paper_reduction, 18, omegas, 1, np.nonzero(near)[0])
    assert lam_err < 1e-8 and nf_err < 1e-6
    assert stats['lock-in partners tracked'] > 0
    assert stats['dense'] < 0.05 * len(omegas)


def test_two_mesh_chain_matches_dense():
    model = torsional_chain(6, 2)
    red = model.system().elastic()
    omegas = np.arange(300.0, 700.0 + 1e-9, 2.0)
    stats, lam_err, nf_err = compare(red, 6, omegas, 10)
    assert lam_err < 1e-8 and nf_err < 1e-6
    assert stats['incremental'] + stats['incremental (contested)'] > 0.5 * len(omegas)


def test_planetary_stage_matches_dense():
    """Six coupling-vector meshes with a carrier term (config/planetary_small.yaml: three
    planets in phase, a degenerate planet-mode pair): the rank-one-per-mesh update gives the
    dense answers. (With sequential phasing the degenerate pair splits into families whose
    selection is ambiguous against the time-invariant references: the two paths then pick
    different Hill members at some Omega - open, see docs/method.md.)"""
    import yaml

    from conftest import CONFIG
    from gear_modal_ros.model.loader import model_from_dict
    data = yaml.safe_load((CONFIG / 'planetary_small.yaml').read_text())
    red = model_from_dict(data).system().elastic()
    omegas = np.arange(200.0, 3000.0 + 1e-9, 10.0)
    stats, lam_err, nf_err = compare(red, 4, omegas, 7)
    assert lam_err < 1e-8 and nf_err < 1e-6
    assert stats['incremental'] + stats['incremental (contested)'] > 0.8 * len(omegas)


def test_reverse_and_jumps_match_dense(paper_reduction):
    rng = np.random.default_rng(5)
    omegas = np.concatenate([np.arange(900.0, 800.0, -0.5), rng.uniform(200, 1400, 10),
                             np.arange(1000.0, 1010.0, 0.5)])
    stats, lam_err, nf_err = compare(paper_reduction, 8, omegas, 1)
    assert lam_err < 1e-8 and nf_err < 1e-6
    # a jump beyond MAX_SUBSTEPS incremental steps re-anchors densely; a smaller one is taken
    # in incremental sub-steps (and still matches the dense answers, above)
    T = ContinuationTracker
    far = sum(abs(b - a) > T.MAX_SUBSTEPS * max(T.STEP_FRAC * min(a, b), T.STEP_MIN_RAD_S)
              for a, b in zip(omegas[:-1], omegas[1:]))
    assert far >= 5 and stats['dense'] >= far
    assert stats['dense'] < far + 5            # the rest incremental


def test_three_mesh_chain_special_steps_match_dense():
    """Cleared loose family alarms (distinct families that look alike), contested members and
    lock-in partners on a multi-mesh chain: every such step agrees with the dense solve."""
    red = torsional_chain(12, 3).system().elastic()
    omegas = np.arange(300.0, 900.0, 2.0)
    tr = ContinuationTracker(red, 6)
    special = []
    for i, w in enumerate(omegas):
        before = dict(tr.stats)
        tr.update(w)
        if any(v != before.get(k, 0) for k, v in tr.stats.items() if k != 'incremental'):
            special.append(i)
    assert tr.stats['loose family alarms cleared'] > 0
    assert tr.stats['lock-in partners tracked'] > 0
    idx = np.union1d(special, np.arange(0, len(omegas), 30))
    stats, lam_err, nf_err = compare(red, 6, omegas, 1, idx)
    assert lam_err < 1e-8 and nf_err < 1e-6
    assert stats['dense'] < 0.05 * len(omegas)


def _residuals(sh, ah, n, om, lam, x, xl):
    """Relative right/left residuals of modal-frame eigenpairs on the state hyper-matrix."""
    A = hyper_matrix(ah, n, om)
    spec = sh.spectrum(om, lam, x, xl)
    r = spec.right.reshape(len(lam), -1)
    l = spec.left.reshape(len(lam), -1)
    rr = np.linalg.norm(r @ A.T - lam[:, None] * r, axis=1) / np.linalg.norm(r, axis=1)
    rl = (np.linalg.norm(l.conj() @ A - lam[:, None] * l.conj(), axis=1)
          / np.linalg.norm(l, axis=1))
    return rr / (np.abs(lam) + om), rl / (np.abs(lam) + om)


@pytest.mark.parametrize('chain', [False, True])
def test_corrector_one_lu_and_fallback_give_the_eigenpairs(paper_reduction, chain):
    """From a Taylor prediction one LU per eigenpair suffices; from a poor one (3 rad/s off)
    the Rayleigh-quotient fallback takes over. Both end on eigenpairs of the hyper-matrix
    (right and left residuals), the same ones."""
    red = torsional_chain(8, 2).system().elastic() if chain else paper_reduction
    n, om0, om = 8, 700.0, 700.5
    tr = ContinuationTracker(red, n)
    tr.update(om0)
    sh = tr.structured
    pos = tr._pos
    xr, _ = tr._modal
    pred = tr.predict(om)[pos]
    lam0, kk, q, p, c = sh._kernel_args
    ah = red.state_harmonics(2 * n)
    out = {}
    for name, sigma in (('taylor', pred), ('poor', pred + 3.0 + 3.0j)):
        lam, x, xl, res, lus = corrector.correct(lam0, kk, om, q, p, c, sigma, xr[pos], 1e-12,
                                                 3, 30)
        assert np.all(res < 1e-9)                 # what StructuredHill.correct accepts
        rr, rl = _residuals(sh, ah, n, om, lam, x, xl)
        assert rr.max() < 1e-10 and rl.max() < 1e-10
        out[name] = (lam, lus)
    assert np.all(out['taylor'][1] == 1)
    assert np.any(out['poor'][1] > 1)            # the fallback ran (far from the gap: not needed)
    np.testing.assert_allclose(out['poor'][0], out['taylor'][0], rtol=1e-11)


def test_mode_references_pair_conjugates_with_repeated_frequencies():
    """Chains of identical stages have (nearly) repeated frequencies; each positive-frequency
    mode must still be followed by its exact conjugate (the incremental path relies on it)."""
    refs = ModeReferences.of(torsional_chain(40, 10).system().elastic())
    w, v = refs.eigenvalues, refs.right
    f = np.abs(w[0::2].imag)
    assert np.min(np.diff(np.sort(f)) / f[1:].max()) < 1e-3      # close frequencies present
    assert np.all(w[0::2].imag > 0)
    np.testing.assert_array_equal(w[1::2], np.conj(w[0::2]))
    np.testing.assert_array_equal(v[:, 1::2], np.conj(v[:, 0::2]))


def test_nearly_decoupled_mode_matches_dense():
    """A chain mode with almost no mesh participation (W^T x ~ 1e-10) cannot be written in
    the kernel's small space; its full-space Rayleigh-quotient path takes it, and the result
    matches the dense solve. Its harmonic blocks are ~1e-10 of the stationary one (NF ~ 1e9):
    there neither solver resolves NF to 1e-6 (rounding of a block that small), so those NF
    are compared to 1e-3."""
    red = torsional_chain(20, 2).system().elastic()
    omegas = 800.0 + 0.5 * np.arange(0, 11)
    inc = ContinuationTracker(red, 4)
    r = inc.sweep(omegas)
    d = ContinuationTracker(red, 4, incremental=False).sweep(omegas)
    labels = len(inc._pos)
    assert inc.stats['incremental'] == len(omegas) - 1
    assert inc.structured.factorisations > labels * (len(omegas) - 1)   # fallback LUs ran
    lam_rel = np.abs(r.eigenvalues - d.eigenvalues) / np.maximum(np.abs(d.eigenvalues), 1)
    assert lam_rel.max() < 1e-8
    fin = np.isfinite(d.nf)
    np.testing.assert_array_equal(np.isfinite(r.nf), fin)
    rel = np.abs(r.nf[fin] - d.nf[fin]) / d.nf[fin]
    small = d.nf[fin] < 1e6
    assert rel[small].max() < 1e-6
    assert rel[~small].max() < 1e-3
