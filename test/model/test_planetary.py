"""Planetary stage builder: kinematics, mesh phasing, and the rotational model's exact modal
structure (planet modes of multiplicity N - 1, rotational modes with all planets alike)."""
import copy

import numpy as np
import pytest
import scipy.linalg as sla
import yaml

from conftest import CONFIG
from gear_modal_ros.errors import ModelError
from gear_modal_ros.model.loader import model_from_dict
from gear_modal_ros.model.planetary import mesh_phases, planet_angles_rad

SMALL = yaml.safe_load((CONFIG / 'planetary_small.yaml').read_text())


def stage(planets=3, **section):
    data = copy.deepcopy(SMALL)
    data['planetary'].update(planets=planets, **section)
    return model_from_dict(data, source='stage.yaml')


def modes(model):
    k0 = model.stiffness_harmonics(0)[0].real
    w2, v = sla.eigh(k0, model.mass_matrix())
    return np.sqrt(np.abs(w2)), v


def test_a_rigid_rotation_and_the_stage_ratio_strain_no_mesh():
    free = stage(ring={'teeth': 99, 'base_radius_m': 0.4651478473, 'fixed': False,
                       'inertia_kg_m2': 30.0})
    g = np.array([mesh.direction(free.ndof) for mesh in free.meshes])
    assert free.ndof == 8 and np.abs(g @ np.ones(free.ndof)).max() < 1e-15
    m = stage()
    idx = {n: i for i, n in enumerate(m.dof_names)}
    g = np.array([mesh.direction(m.ndof) for mesh in m.meshes])
    # ring fixed, carrier turned by 1: the sun turns 1 + z_r / z_s, planet n 1 - z_r / z_p
    q = np.zeros(m.ndof)
    q[idx['ps.carrier']] = 1.0
    q[idx['ps.sun']] = 1.0 + 99 / 21
    for n in (1, 2, 3):
        q[idx[f'ps.planet{n}']] = 1.0 - 99 / 39
    assert np.abs(g @ q).max() < 1e-9
    assert m.mesh_teeth == 99 and len(m.meshes) == 6


@pytest.mark.parametrize('planets', [3, 4, 5])
def test_planet_modes_have_multiplicity_n_minus_1_and_rotational_modes_move_planets_alike(
        planets):
    m = stage(planets)
    w, v = modes(m)
    pl = [i for i, n in enumerate(m.dof_names) if '.planet' in n]
    central = [i for i in range(m.ndof) if i not in pl]
    sp, rp = m.meshes[0].stiffness, m.meshes[planets].stiffness
    k_mean = sp.fourier(0)[0].real + rp.fourier(0)[0].real
    w_planet = np.sqrt(k_mean * 0.1832400611 ** 2 / 1.5)
    close = np.abs(w - w_planet) <= 1e-9 * w_planet
    assert close.sum() == planets - 1
    for j in np.nonzero(close)[0]:
        x = v[:, j] / np.abs(v[:, j]).max()
        assert np.abs(x[central]).max() < 1e-9 and abs(x[pl].sum()) < 1e-9
    for j in np.nonzero(~close)[0]:                # every other mode: all planets alike
        x = v[:, j] / np.abs(v[:, j]).max()
        assert np.ptp(x[pl]) < 1e-9
    assert len(w) == planets + 4                   # carrier, sun, planets, rotor, output


def test_mesh_phasing_from_tooth_counts_and_planet_angles():
    # in phase: z_s / N = 7; sequential: z_s = 20, N = 3 -> 0, 2/3, 1/3 for sun and ring alike
    gs, gr = mesh_phases(21, 99, planet_angles_rad(3))
    assert np.abs(gs).max() == 0 and np.abs(gr).max() == 0
    gs, gr = mesh_phases(20, 100, planet_angles_rad(3))
    assert gs == pytest.approx([0, 2 / 3, 1 / 3], abs=1e-12)
    assert gr == pytest.approx(gs, abs=1e-12)
    data = copy.deepcopy(SMALL)
    data['planetary'].update(sun={'teeth': 20, 'base_radius_m': 0.094, 'inertia_kg_m2': 0.5},
                             planet={'teeth': 40, 'base_radius_m': 0.188,
                                     'inertia_kg_m2': 1.5},
                             ring={'teeth': 100, 'base_radius_m': 0.47, 'fixed': True},
                             carrier={'inertia_kg_m2': 40.0})
    m = model_from_dict(data)
    phases = [mesh.phase_rad / (-2 * np.pi) % 1.0 for mesh in m.meshes]
    assert phases == pytest.approx([0, 2 / 3, 1 / 3] * 2, abs=1e-12)
    # unequal spacing: each planet where it assembles, (z_s + z_r) psi / 360 an integer
    gs, _ = mesh_phases(21, 99, np.radians([0.0, 117.0, 243.0]))
    assert gs == pytest.approx(np.mod(21 * np.array([0, 117, 243]) / 360, 1.0), abs=1e-12)


@pytest.mark.parametrize('change, where', [
    ({'ring': {'teeth': 98, 'base_radius_m': 0.46, 'fixed': True}}, 'planetary.ring.teeth'),
    ({'planet_angles_deg': [0.0, 100.0, 240.0], 'planets': None}, 'planetary.planet_angles_deg'),
    ({'carrier': {'inertia_kg_m2': 40.0}}, 'planetary.planet.mass_kg'),
    ({'sun_planet': {'stiffness': {'kind': 'rectangular', 'contact_ratio': 1.6,
                                   'high_N_per_m': 1e9}}},
     'planetary.sun_planet.stiffness.low_N_per_m'),
])
def test_bad_planetary_sections_name_the_field(change, where):
    data = copy.deepcopy(SMALL)
    data['planetary'].update(change)
    if change.get('planets', 0) is None:
        del data['planetary']['planets']
    with pytest.raises(ModelError, match=where.replace('.', r'\.')):
        model_from_dict(data, source='stage.yaml')


def test_grc_750_kw_stage_files():
    """The GRC 750 kW stages: published tooth counts give the published overall ratio 81.49
    (rotor 22.1 rpm -> generator 1800 rpm); the planetary stage has the planet-mode pair, the
    helical parallel stages little mesh-stiffness variation (eps_beta 2.05 and 2.62)."""
    from gear_modal_ros.model.loader import load_model
    pl = load_model(CONFIG / 'grc750_planetary.yaml')
    im = load_model(CONFIG / 'grc750_intermediate.yaml')
    hs = load_model(CONFIG / 'grc750_high_speed.yaml')
    ratio = (1 + 99 / 21) * (82 / 23) * (88 / 22)
    assert ratio == pytest.approx(81.49, abs=0.01)
    assert 22.1 * ratio == pytest.approx(1800.0, rel=1e-3)
    w, _ = modes(pl)
    assert np.sum(np.isclose(w, w[4], rtol=1e-9)) == 2          # N - 1 = 2 planet modes
    assert pl.mesh_teeth == 99 and len(pl.meshes) == 6
    for m, teeth in ((im, 82), (hs, 88)):
        c = m.meshes[0].stiffness.fourier(1)
        assert m.mesh_teeth == teeth and abs(c[2]) / c[1].real < 0.02
        assert m.meshes[0].gear_report.geometry.pair.helix_angle_deg == 0.0   # transverse


SUN_PLANET_GEARS = {'module_mm': 10.0, 'pressure_angle_deg': 20.0, 'pinion_torque_N_m': 2000.0,
                    'pinion': {'teeth': 21, 'face_width_mm': 100.0, 'bore_radius_mm': 40.0},
                    'wheel': {'teeth': 39, 'face_width_mm': 100.0, 'bore_radius_mm': 50.0}}


def test_sun_planet_stiffness_from_gear_data():
    """The sun-planet meshes may come from gear data (an external pair): each planet's mesh
    has the stand-alone pair's stiffness, its base radii are the coupling's; the ring, an
    internal gear, is refused."""
    m = stage(sun_planet={'gear_data': copy.deepcopy(SUN_PLANET_GEARS),
                          'stiffness': {'kind': 'gear_data', 'scale_to': 'iso'}})
    pair_model = model_from_dict({
        'name': 'pair', 'dofs': [{'name': 's', 'inertia_kg_m2': 0.5},
                                 {'name': 'p', 'inertia_kg_m2': 1.5}],
        'meshes': [{'name': 'sp', 'wheel': {'dof': 'p'}, 'pinion': {'dof': 's'},
                    'gear_data': copy.deepcopy(SUN_PLANET_GEARS),
                    'stiffness': {'kind': 'gear_data', 'scale_to': 'iso'}}],
        'load_N_m': {}}, source='pair.yaml')
    ref = pair_model.meshes[0].stiffness
    sun = [x for x in m.meshes if '.sun-' in x.name]
    assert len(sun) == 3 and all(x.gear_report is not None for x in sun)
    for x in sun:
        for k in range(4):
            assert x.stiffness.fourier(k)[0] == pytest.approx(ref.fourier(k)[0], rel=1e-12)
    assert 0.5e9 < ref.fourier(0)[0].real < 5e9          # ~ ISO c_gamma_alpha x 100 mm
    # a sun base radius that is not the gear data's: refused with both values
    with pytest.raises(ModelError, match=r'pinion base radius 0\.098668 m .* 0\.099000'):
        stage(sun={'teeth': 21, 'base_radius_m': 0.0990, 'inertia_kg_m2': 0.5},
              planet={'teeth': 39, 'base_radius_m': 0.0990 * 39 / 21, 'inertia_kg_m2': 1.5,
                      'mass_kg': 60.0},
              ring={'teeth': 99, 'base_radius_m': 0.0990 * 99 / 21, 'fixed': True},
              sun_planet={'gear_data': copy.deepcopy(SUN_PLANET_GEARS),
                          'stiffness': {'kind': 'gear_data'}})
    with pytest.raises(ModelError, match='ring_planet.gear_data: the ring is an internal gear'):
        stage(ring_planet={'gear_data': copy.deepcopy(SUN_PLANET_GEARS),
                           'stiffness': {'kind': 'gear_data'}})
