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
         'stiffness': {'kind': 'rectangular', 'low_N_per_m': 4e8, 'high_N_per_m': 6e8,
                       'contact_ratio': 1.5}},
        {'name': 'two', 'stage': 'two', 'wheel': {'dof': 'c', 'teeth': 60,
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
    b2 = LatticeTracker(pair).update(om)
    single = ContinuationTracker(m.stage_model('one').system().elastic(), 4).update(om)
    el = single.elastic_modes
    rel = np.abs(b2.eigenvalues - single.eigenvalues[el]) / np.abs(single.eigenvalues[el])
    assert rel.max() < 1e-10, rel
    k2_zero = pair.points[:, 1] == 0
    nf1 = b2.nf[:, k2_zero]                       # (labels, 2 n1 + 1) in k1 order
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
    # the Taylor prediction (Eq. 20 with kappa) agrees with a finite difference
    h = 1e-3
    fd = (LatticeTracker(pair).update(620.0 + h).eigenvalues
          - LatticeTracker(pair).update(620.0 - h).eigenvalues) / (2 * h)
    np.testing.assert_allclose(LatticeTracker(pair).update(620.0).derivative, fd, rtol=1e-5,
                               atol=1e-8)
