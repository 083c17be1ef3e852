"""The paper's results on the reconstructed case (Figs. 9a, 10, Section 3.7) and the Floquet check."""
import numpy as np
import pytest

from gear_modal_ros.app import validation as V


def test_fig10_fundamental_frequencies_and_naive_trap(paper_reduction):
    ns = list(range(1, 21))
    change, naive = V.fundamental_change(paper_reduction, ns)
    assert np.abs(change).max() < V.PAPER['fig10_max_change_pct']   # %, every n in 1..20
    assert np.abs(change).max() > 1e-3                        # the time variation is felt
    f0 = np.sort(V.table2(paper_reduction)[2:])
    naive_err = np.max(np.abs(naive - f0) / f0, axis=1)
    tol = V.TOLERANCES['naive_pick_rel']
    assert naive_err[ns.index(15)] > tol                      # the naive pick fails at n = 15
    assert naive_err[ns.index(10)] < tol                      # ... but not everywhere


def test_floquet_multipliers_match_exact_monodromy(paper_reduction):
    ns = list(range(10, 31))
    err = V.floquet_errors(paper_reduction, ns)               # (n, [3,4,5,6,7,8])
    assert err[:, 0:4].max() < V.TOLERANCES['floquet_low_rel']   # 399, 585 Hz, n = 10..30
    assert err[-1, 0:4].max() < 2e-5                          # ... at n = 30 (tighter here)
    assert err[:, 4:6].max() < V.TOLERANCES['floquet_high_rel']  # 3216 Hz pair


def test_fig9a_modal_solution_converges_to_integration(paper_system):
    d, span = V.fig9a(paper_system, [1, 18])
    assert 3e-4 < span < 8e-4                                 # q3 spans about 5e-4 rad
    assert d[0] / d[1] >= 5
    assert d[1] < V.TOLERANCES['fig9a_converged_rad']


@pytest.mark.parametrize('n', [2, 3, 5, 10])
def test_nf_observations(paper_reduction, n):
    om = np.arange(100.0, 1500.0 + 1e-9, 5.0)
    obs = V.nf_observations(V.nf_sweep(paper_reduction, n, om))
    assert obs['rigid_min_nf'] > 1                            # 1: k = 0 dominant for rigid modes
    assert obs['symmetry'] < 1e-6                             # 2: NF_(j,k) = NF_(conj j,-k)
    # ... except where the pair locks into a principal parametric resonance 2 w_j = k Omega
    w = np.abs(V.table2(paper_reduction)) * 2 * np.pi
    assert len(obs['lockin']) < 0.05 * len(om)                # narrow regions
    for mode, om_l in obs['lockin']:
        k = np.rint(2 * w[mode - 1] / om_l)
        assert abs(2 * w[mode - 1] / k - om_l) / om_l < 0.01, (mode, om_l)
    assert abs(obs['mode3_p2_min_omega'] - obs['mode3_p2_expected']) <= 25   # 3
    assert obs['mode3_p2_min'] < 1.5
    if n in (3, 10):                                          # 5
        assert obs['modes78_min_at_400'] < 1
        assert obs['modes78_min_600_1500'] > 1


def test_rigid_pair_from_unsplit_hill_is_k0(paper_reduction, paper_system):
    """Observation 1 without the exact split: in the full-DOF hyper-matrix the eigenvectors of
    the near-zero family members are rigid-body shapes concentrated on one harmonic block."""
    from gear_modal_ros.core.hill import solve_dense
    from gear_modal_ros.core.system import ElasticReduction
    full = ElasticReduction(paper_system, np.zeros((4, 0)), np.eye(4), paper_system.mass,
                            paper_system.damping)
    n = 3
    spec = solve_dense(full.state_harmonics(2 * n), n, 600.0, left=False)
    near0 = np.argsort(np.abs(spec.eigenvalues))[:2]
    phi = paper_reduction.rigid[:, 0] / np.linalg.norm(paper_reduction.rigid[:, 0])
    for i in near0:
        v = spec.right[i]
        e = np.linalg.norm(v, axis=1)
        assert e[n] / np.linalg.norm(e) > 0.999                # k = 0 block carries it
        d = v[n, :4] / np.linalg.norm(v[n, :4])
        assert abs(np.vdot(phi, d)) > 0.999                    # the rigid shape
