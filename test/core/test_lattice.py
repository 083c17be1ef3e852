"""The two-frequency basis of a stage pair (core.lattice): the modal-frame operator is the
lattice hyper-matrix, one stage switched off gives the single-frequency basis and NF, and the
incremental continuation gives the dense answers."""
import copy

import numpy as np
import pytest

from gear_modal_ros.core.continuation import ContinuationTracker
from gear_modal_ros.core.lattice import LatticeTracker, StagePair
from gear_modal_ros.core.quasiperiodic import hyper_matrix_2f
from gear_modal_ros.model.loader import model_from_dict

VARYING = {'kind': 'fourier', 'mean_N_per_m': 5.0e8,
           'harmonics_N_per_m': [[4.0e7, 1.5e7], [-1.0e7, 6.0e6]]}
TWO_STAGES = {'name': 'two stages', 'dofs': [
    {'name': 'a', 'inertia_kg_m2': 5.0}, {'name': 'b', 'inertia_kg_m2': 0.5},
    {'name': 'c', 'inertia_kg_m2': 0.4}, {'name': 'd', 'inertia_kg_m2': 0.05}],
    'shafts': [{'name': 's', 'between': ['b', 'c'], 'stiffness_N_m_per_rad': 2e6}],
    'meshes': [
        {'name': 'one', 'stage': 'one', 'wheel': {'dof': 'a', 'teeth': 80, 'base_radius_m': 0.2},
         'pinion': {'dof': 'b', 'teeth': 20, 'base_radius_m': 0.05},
         'stiffness': {'kind': 'fourier', 'mean_N_per_m': 5.0e8,
                       'harmonics_N_per_m': [[6.0e7, 2.0e7], [-1.5e7, 8.0e6]]}},
        {'name': 'two', 'stage': 'two', 'wheel': {'dof': 'c', 'teeth': 52,
                                                  'base_radius_m': 0.15},
         'pinion': {'dof': 'd', 'teeth': 15, 'base_radius_m': 0.0375}, 'stiffness': VARYING}],
    'damping': {'kind': 'stiffness_proportional', 'beta_s': 1e-5},
    'input': {'dof': 'a', 'nominal_rad_s': 10.0, 'range_rad_s': [1.0, 20.0]}}


def _pair(n1=4, n2=2, flat_two=False):
    data = copy.deepcopy(TWO_STAGES)
    if flat_two:
        data['meshes'][1]['stiffness'] = {'kind': 'fourier', 'mean_N_per_m': 5.0e8,
                                          'harmonics_N_per_m': []}
    m = model_from_dict(data)
    sc = m.stage_scales()
    pair = StagePair(m.stage_model('one').system().elastic(),
                     m.stage_model('two').system().elastic(), n1, n2, sc['two'] / sc['one'])
    return m, pair


def _match(a, b):
    d = np.abs(a[:, None] - b[None, :]).min(axis=1)
    return float(np.max(d / np.maximum(np.abs(a), 1.0)))


def test_commensurate_stages_are_refused():
    """Omega2 = 3 Omega1 (z = 60): points (k1, k2) and (k1 + 3, k2 - 1) are one harmonic."""
    data = copy.deepcopy(TWO_STAGES)
    data['meshes'][1]['wheel']['teeth'] = 60
    m = model_from_dict(data)
    with pytest.raises(ValueError, match='commensurate'):
        StagePair(m.stage_model('one').system().elastic(),
                  m.stage_model('two').system().elastic(), 3, 2, 3.0)


def test_modal_operator_is_the_lattice_hyper_matrix():
    _, pair = _pair(3, 2)
    tr = LatticeTracker(pair)
    om = 700.0
    a = hyper_matrix_2f(pair.state0, pair.var1, pair.var2, 3, 2, *pair.omegas(om))
    b = tr.op.dense_modal(om)
    ea, eb = np.linalg.eigvals(a), np.linalg.eigvals(b)
    assert _match(ea, eb) < 1e-10 and _match(eb, ea) < 1e-10


@pytest.mark.parametrize('om', [300.0, 700.0, 1300.0])
def test_stage_two_off_gives_the_single_frequency_basis_and_nf(om):
    """Acceptance: with stage two's variation off, the two-frequency basis eigenvalues are the
    single-frequency ones within 1e-10 relative, NF at (k1, 0) is NF_(j,k1) and at k2 != 0
    infinite (no content there)."""
    m, pair = _pair(4, 2, flat_two=True)
    single = ContinuationTracker(m.stage_model('one').system().elastic(), 4).update(om)
    el = single.elastic_modes
    k2_zero = pair.points[:, 1] == 0
    for anchor in ('seeded', 'dense'):
        b2 = LatticeTracker(pair, anchor=anchor).update(om)
        rel = np.abs(b2.eigenvalues - single.eigenvalues[el]) / np.abs(single.eigenvalues[el])
        assert rel.max() < 1e-10, (anchor, rel)
        nf1 = b2.nf[:, k2_zero]                   # (labels, 2 n1 + 1) in k1 order
        np.testing.assert_allclose(nf1, single.nf[el], rtol=1e-7)
        assert np.all(b2.nf[:, ~k2_zero] > 1e6)


def test_incremental_continuation_matches_dense_anchors():
    """A sweep of Omega1 with both stages varying: every corrected step equals a dense anchor
    at the same Omega1 (eigenvalues 1e-9 relative, NF 1e-6), and the corrector carried it."""
    _, pair = _pair(3, 2)
    tr = LatticeTracker(pair)
    omegas = np.arange(600.0, 640.0, 0.5)
    got = [tr.update(w) for w in omegas]
    assert tr.stats['incremental'] >= len(omegas) - 3, tr.stats
    for i in (5, 40, len(omegas) - 1):
        ref = LatticeTracker(pair).update(omegas[i])
        rel = np.abs(got[i].eigenvalues - ref.eigenvalues) / np.abs(ref.eigenvalues)
        assert rel.max() < 1e-9, (omegas[i], rel)
        np.testing.assert_allclose(got[i].nf, ref.nf, rtol=1e-6)
    # the seeded anchor (stage 1's basis continued on the lattice) is the dense one here
    for w in (300.0, 620.0, 1300.0):
        a, b = LatticeTracker(pair).update(w), LatticeTracker(pair, anchor='dense').update(w)
        assert np.max(np.abs(a.eigenvalues - b.eigenvalues) / np.abs(b.eigenvalues)) < 1e-9
    # the Taylor prediction (Eq. 20 with kappa) agrees with a finite difference
    h = 1e-3
    fd = (LatticeTracker(pair).update(620.0 + h).eigenvalues
          - LatticeTracker(pair).update(620.0 - h).eigenvalues) / (2 * h)
    np.testing.assert_allclose(LatticeTracker(pair).update(620.0).derivative, fd, rtol=1e-5,
                               atol=1e-8)


def _integrate(pair, om1, z0, t):
    """z' = A(t) z with both stages' harmonics (those the lattice holds), complex z0 as two
    real integrations."""
    from scipy.integrate import solve_ivp
    n1, n2, c = pair.n1, pair.n2, pair.scale

    def a_of_t(tt):
        a = pair.state0.copy()
        for k in range(1, 2 * n1 + 1):
            a = a + 2 * (pair.var1[2 * n1 + k] * np.exp(1j * k * om1 * tt)).real
        for k in range(1, 2 * n2 + 1):
            a = a + 2 * (pair.var2[2 * n2 + k] * np.exp(1j * k * c * om1 * tt)).real
        return a.real

    parts = [solve_ivp(lambda tt, y: a_of_t(tt) @ y, (0.0, t[-1]), part, method='DOP853',
                       rtol=1e-11, atol=1e-14, t_eval=t).y.T for part in (z0.real, z0.imag)]
    return parts[0] + 1j * parts[1]


def test_cross_stage_zone_against_time_integration():
    """Acceptance: the cross-stage principal combination 2 w5 = Omega1 + 2 Omega2 of the
    475 Hz mode ((k1, k2) = (-1, -2): NF 1.0 at Omega1 = 964.5..965 rad/s, found by a lattice
    sweep) against a time integration with both stages varying: the response is the lattice
    mode (within 0.6 % of its peak), the spectrum's largest peaks lie on the predicted lines
    Im(lambda) + (k1 + c k2) Omega1, and the (-1, -2) sideband is amplified 137x against
    Omega1 = 940 rad/s outside the zone (measured by a least-squares fit of the lines; 1/NF
    predicts 138x), while the per-stage analyses (each stage alone at its own Omega) have no
    NF below 3 for that mode. Lattice |k1|, |k2| <= 5: at 4 the response is off by 0.6 %."""
    m, pair = _pair(5, 5)
    pts, j = pair.points, 2
    side = int(np.flatnonzero((pts == [-1, -2]).all(axis=1))[0])
    t = np.linspace(0.0, 0.08, 8001)
    amp = {}
    for om1 in (964.75, 940.0):
        b = LatticeTracker(pair).update(om1)
        lam, r = b.eigenvalues[j], b.right[j]
        z = _integrate(pair, om1, r.sum(axis=0), t)
        modal = np.exp(lam * t)[:, None] * (np.exp(1j * np.outer(t, pair.kappa * om1)) @ r)
        assert np.abs(z - modal).max() < 3e-3 * np.abs(modal).max()
        y = z * np.exp(-lam.real * t)[:, None]                 # the decay taken out
        # each line's amplitude by a joint least-squares fit of all lattice lines (no leakage)
        e = np.exp(1j * np.outer(t, lam.imag + pair.kappa * om1))
        fit = np.linalg.norm(np.linalg.lstsq(e, y, rcond=None)[0], axis=1)
        amp[om1] = (fit[side] / fit[pair.origin], 1.0 / b.nf[j, side])
        # the spectrum's five largest peaks lie on the predicted lines (within a bin)
        spec = np.abs(np.fft.fft(y[:, 0] * np.hanning(len(t))))
        f = 2 * np.pi * np.fft.fftfreq(len(t), t[1] - t[0])
        peaks = [i for i in range(1, len(f) - 1) if spec[i] >= spec[i - 1]
                 and spec[i] >= spec[i + 1]]
        top = sorted(peaks, key=lambda i: -spec[i])[:5]
        lines = lam.imag + pair.kappa * om1
        bin_w = 2 * np.pi / t[-1]
        assert all(np.abs(lines - f[i]).min() < 1.5 * bin_w for i in top), (om1, f[top])
    (inside, pred_in), (outside, pred_out) = amp[964.75], amp[940.0]
    print(f'sideband (-1, -2) / origin: inside {inside:.4g} (1/NF {pred_in:.4g}), outside '
          f'{outside:.4g} (1/NF {pred_out:.4g}); amplification {inside / outside:.1f}x')
    assert inside > 0.8 and outside < 0.02
    assert abs((inside / outside) / (pred_in / pred_out) - 1) < 0.05
    # per-stage analysis: stage one at Omega1, stage two at Omega2 = c Omega1: no zone
    for st, om in (('one', 964.75), ('two', 964.75 * pair.scale)):
        single = ContinuationTracker(m.stage_model(st).system().elastic(), 4).update(om)
        nf = single.nf[single.elastic_modes[j]]
        assert np.delete(nf, 4).min() > 3.0


def test_cross_stage_zone_in_the_drivetrain_zone_map_and_the_predictor(tmp_path):
    """With cross_stage_pairs the drivetrain's zone map lists the cross-stage zone of the
    test above (stage "one:two", k1 = -1, k2 = -2, locked: NF 1.00004 at 964.75 rad/s) beside the
    per-stage zones, and the predictor reads its NF from the lattice sweep."""
    from gear_modal_ros.io.zone_cache import zone_map_for
    from gear_modal_ros.monitor.prediction import ResonancePredictor
    from gear_modal_ros.monitor.settings import PredictionSettings, ZoneSettings
    m = model_from_dict(copy.deepcopy(TWO_STAGES))
    s = ZoneSettings(harmonics=4, zone_min_rad_s=955.0, zone_max_rad_s=975.0,
                     zone_step_rad_s=0.25, zone_k_max=2, cross_stage_pairs=['one:two'],
                     lattice_harmonics=5)
    zm, _ = zone_map_for(m, s, tmp_path, use_cache=False)
    cross = [z for z in zm.zones if z.stage == 'one:two']
    assert cross, [z.cause for z in zm.zones]
    z = min(cross, key=lambda z: z.nf_min)
    assert (z.mode, z.harmonic, z.harmonic2) == (5, -1, -2)
    assert 963.5 < z.omega_lo_rad_s < z.omega_worst_rad_s < z.omega_hi_rad_s < 966.0
    assert z.nf_min < 1.01 and z.cause.startswith('cross-stage one x two: w5 -1 Omega_one')
    assert zm.zone_nf(z, z.omega_worst_rad_s) == pytest.approx(z.nf_min, rel=1e-9)
    assert zm.zone_nf(z, 956.0) > 5.0
    pred = ResonancePredictor(zm, PredictionSettings(), m.omega_per_speed)
    assert pred.monitored_zone(z)
    # the per-stage maps alone (no pairs) have no zone of mode 5 there
    plain, _ = zone_map_for(m, ZoneSettings(harmonics=4, zone_min_rad_s=955.0,
                                            zone_max_rad_s=975.0, zone_step_rad_s=0.25,
                                            zone_k_max=2), tmp_path, use_cache=False)
    assert not [z for z in plain.zones if z.mode == 5 and z.kind == 'parametric']
