"""Drivetrain models: stages with their own mesh frequencies (issue 18, per-stage analysis)."""
import numpy as np
import pytest

from conftest import CONFIG
from gear_modal_ros.errors import ModelError
from gear_modal_ros.model.loader import load_model, model_from_dict


@pytest.fixture(scope='module')
def grc():
    return load_model(CONFIG / 'grc750_drivetrain.yaml')


def test_grc_stage_kinematics_from_the_rigid_motion(grc):
    """The mesh frequencies per carrier (rotor) speed: 99 : 468.57 : 1792.80 (the tooth
    counts: z_r; (1 + z_r / z_s) z_int; and that times z_int / z_int,p x z_hs)."""
    assert grc.stages == ['planetary', 'intermediate', 'high_speed']
    rotor = grc.dof_names.index('rotor')
    sun = (1 + 99 / 21)
    exact = [99.0, sun * 82, sun * 82 / 23 * 88]
    got = [grc.stage_ratio(s, rotor) for s in grc.stages]
    np.testing.assert_allclose(got, exact, rtol=1e-6)
    np.testing.assert_allclose(got, [99.0, 468.57, 1792.80], atol=0.006)   # as published
    v = grc.rigid_speeds()
    assert abs(v[grc.dof_names.index('generator')]) == pytest.approx(1.0)   # the fastest


def test_stage_model_varies_one_stage_and_maps_the_input_range(grc):
    rotor = grc.dof_names.index('rotor')
    for s in grc.stages:
        sm = grc.stage_model(s)
        assert sm.stages == [s]
        r = grc.stage_ratio(s, rotor)
        assert sm.nominal_mesh_frequency_rad_s == pytest.approx(r * 2.314)
        assert sm.operating_range_rad_s == pytest.approx((r * 0.5, r * 2.6))
        k = sm.stiffness_harmonics(3)
        varying = [m for m in sm.meshes if np.any(m.fourier(3)[[0, 1, 5, 6]] != 0)]
        assert {m.name for m in varying} == {m.name for m in grc.meshes if m.stage == s}
        # the mean stiffness is the drivetrain's: only the variation of the others is gone
        np.testing.assert_allclose(k[3], grc.stiffness_harmonics(3)[3], rtol=1e-12)
    with pytest.raises(ModelError, match='analyse one stage at a time'):
        grc.system()
    with pytest.raises(ModelError, match="no stage 'gearbox'"):
        grc.stage_model('gearbox')


def test_stage_model_is_exact_when_only_that_stage_varies(grc):
    """A drivetrain whose other stages have constant stiffness: the stage model's periodic
    system is the drivetrain's own (same harmonics, same elastic spectrum)."""
    flat = {'kind': 'fourier', 'mean_N_per_m': 5.0e9, 'harmonics_N_per_m': []}
    data = {'name': 'two stages', 'dofs': [
        {'name': 'a', 'inertia_kg_m2': 5.0}, {'name': 'b', 'inertia_kg_m2': 0.5},
        {'name': 'c', 'inertia_kg_m2': 0.4}, {'name': 'd', 'inertia_kg_m2': 0.05}],
        'shafts': [{'name': 's', 'between': ['b', 'c'], 'stiffness_N_m_per_rad': 2e6}],
        'meshes': [
            {'name': 'one', 'stage': 'one', 'wheel': {'dof': 'a', 'teeth': 80,
                                                      'base_radius_m': 0.2},
             'pinion': {'dof': 'b', 'teeth': 20, 'base_radius_m': 0.05},
             'stiffness': {'kind': 'rectangular', 'low_N_per_m': 4e8, 'high_N_per_m': 6e8,
                           'contact_ratio': 1.5}},
            {'name': 'two', 'stage': 'two', 'wheel': {'dof': 'c', 'teeth': 60,
                                                      'base_radius_m': 0.15},
             'pinion': {'dof': 'd', 'teeth': 15, 'base_radius_m': 0.0375},
             'stiffness': flat}],
        'damping': {'kind': 'stiffness_proportional', 'beta_s': 1e-5},
        'input': {'dof': 'a', 'nominal_rad_s': 10.0, 'range_rad_s': [1.0, 20.0]}}
    m = model_from_dict(data)
    one = m.stage_model('one')
    np.testing.assert_array_equal(one.stiffness_harmonics(4),
                                  m.stage_model('one').stiffness_harmonics(4))
    full = m.stiffness_harmonics(4)                  # the drivetrain's, stage two constant
    np.testing.assert_allclose(one.stiffness_harmonics(4), full, rtol=0, atol=1e-6)
    assert m.stage_ratio('one', 0) == pytest.approx(80.0)
    assert m.stage_ratio('two', 0) == pytest.approx(80 / 20 * 60)


def test_drivetrain_file_errors_name_the_field():
    base = {'dofs': [{'name': 'a', 'inertia_kg_m2': 1.0}, {'name': 'b', 'inertia_kg_m2': 1.0}],
            'meshes': [{'wheel': {'dof': 'a', 'teeth': 40, 'base_radius_m': 0.1},
                        'pinion': {'dof': 'b', 'teeth': 20, 'base_radius_m': 0.05},
                        'stiffness': {'kind': 'rectangular', 'low_N_per_m': 4e8,
                                      'high_N_per_m': 6e8, 'contact_ratio': 1.5}}]}
    with pytest.raises(ModelError, match='input.dof'):
        model_from_dict(dict(base, input={'dof': 'x', 'nominal_rad_s': 1.0,
                                          'range_rad_s': [0.5, 2.0]}))
    with pytest.raises(ModelError, match='range_rad_s'):
        model_from_dict(dict(base, input={'dof': 'a', 'nominal_rad_s': 1.0,
                                          'range_rad_s': [2.0, 1.0]}))
    with pytest.raises(ModelError, match='stage'):
        model_from_dict(dict(base, meshes=[dict(base['meshes'][0], stage=3)]))
