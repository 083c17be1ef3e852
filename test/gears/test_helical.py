"""Helical pairs by slicing: the spur limit, the overlap ratio's effect on the variation and the
mean against ISO 6336-1 (the paper pair made helical)."""
import numpy as np
import pytest

from gear_modal_ros.errors import GearDataError
from gear_modal_ros.gears.geometry import GearData, GearPair
from gear_modal_ros.gears.helical import (helical_iso_stiffness, helical_mesh_stiffness,
                                          overlap_ratio, transverse_pair)
from gear_modal_ros.gears.iso6336 import iso_stiffness
from gear_modal_ros.gears.potential_energy import mesh_stiffness_curve

TORQUE_N_M = 17339.67           # the paper's pinion torque


def paper_pair(beta_deg, face_mm=(225.0, 215.0)):
    return GearPair(GearData(22, face_mm[0], bore_radius_mm=50.0),
                    GearData(95, face_mm[1], bore_radius_mm=150.0), 8.0, 20.0, beta_deg)


def test_helix_angle_zero_is_the_spur_curve_exactly():
    c, _ = helical_mesh_stiffness(paper_pair(0.0))
    spur = mesh_stiffness_curve(paper_pair(0.0).geometry()).stiffness()
    assert np.array_equal(c.positions_rad, spur.positions_rad)
    assert np.array_equal(c.values_N_per_m, spur.values_N_per_m)
    assert transverse_pair(paper_pair(0.0)) == paper_pair(0.0)


def test_variation_vanishes_as_the_overlap_ratio_reaches_an_integer():
    beta = 14.0
    # face width for eps_beta = 2 exactly, then a little below
    b2 = 2.0 * np.pi * 8.0 / np.sin(np.radians(beta))
    spur = mesh_stiffness_curve(transverse_pair(paper_pair(beta, (b2, b2))).geometry())
    fs = spur.stiffness().fourier(3)
    amp = {}
    for eps in (1.5, 1.8, 1.95, 2.0):
        b = b2 * eps / 2.0
        p = paper_pair(beta, (b, b))
        assert overlap_ratio(p) == pytest.approx(eps, rel=1e-12)
        c, _ = helical_mesh_stiffness(p)
        f = c.fourier(3)
        amp[eps] = np.abs(f[4:]).max() / f[3].real      # largest of |c_1..c_3| / c_0
        # each harmonic is the spur one (per face width) times the slices' phase sum:
        # -> sin(pi k eps) / (pi k eps), to 2e-3 of the spur harmonic
        for k in (1, 2, 3):
            i = np.arange(200) + 0.5
            factor = np.mean(np.exp(1j * k * 2 * np.pi * eps * i / 200))
            want = fs[3 + k] * b / b2 * factor
            assert abs(f[3 + k] - want) < 2e-3 * abs(fs[3 + k])
    assert amp[1.5] > amp[1.8] > amp[1.95] > amp[2.0]
    assert amp[2.0] < 1e-4 < amp[1.95]


@pytest.mark.parametrize('beta', [7.5, 14.0])
def test_mean_against_iso_6336_for_the_paper_pair_made_helical(beta):
    p = paper_pair(beta)
    c, curve = helical_mesh_stiffness(p)
    iso = helical_iso_stiffness(p, TORQUE_N_M)
    b_mm = p.face_width_mm
    mean_pe = c.fourier(0)[0].real
    mean_iso = iso.mesh_N_per_mm_um * b_mm * 1e6
    # measured: +5.2 % (7.5 deg) and +5.8 % (14 deg); the spur pair: +4.9 %
    assert 0.03 < mean_pe / mean_iso - 1 < 0.08
    spur = iso_stiffness(paper_pair(0.0).geometry(), TORQUE_N_M)
    assert iso.mesh_N_per_mm_um < spur.mesh_N_per_mm_um      # cos(beta), smaller eps_alpha
    assert curve.contact_ratio < paper_pair(0.0).geometry().contact_ratio
    # c_gamma_beta (across the face width) is 0.85 c_gamma_alpha, printed beside it
    assert iso.mesh_beta_N_per_mm_um == pytest.approx(0.85 * iso.mesh_N_per_mm_um, rel=1e-15)
    assert iso.summary()['c_gamma_beta'] == iso.mesh_beta_N_per_mm_um


def test_bad_helix_angles_are_refused():
    with pytest.raises(GearDataError, match='helix_angle_deg'):
        helical_mesh_stiffness(paper_pair(60.0))
    with pytest.raises(GearDataError, match='slices'):
        helical_mesh_stiffness(paper_pair(10.0), slices=0)


def test_a_helical_pair_in_a_model_file():
    import copy

    import yaml

    from conftest import CONFIG
    from gear_modal_ros.model.loader import model_from_dict
    data = yaml.safe_load((CONFIG / 'paper_gear_data.yaml').read_text())
    spur = model_from_dict(copy.deepcopy(data))
    gd = data['meshes'][0]['gear_data']
    gd['helix_angle_deg'] = 14.0
    del gd['centre_distance_mm']                 # the helical pair's own: m_t (z1 + z2) / 2
    hel = model_from_dict(data)
    m = hel.meshes[0]
    tp = transverse_pair(paper_pair(14.0))
    assert m.pinion.base_radius_m == pytest.approx(tp.geometry().base_radius_mm[0] * 1e-3,
                                                   rel=1e-12)
    iso = helical_iso_stiffness(paper_pair(14.0), 17339.67)
    mean = m.stiffness.fourier(0)[0].real
    assert mean == pytest.approx(iso.mesh_N_per_mm_um * 215.0 * 1e6, rel=1e-9)  # scale_to iso
    s_amp = abs(spur.meshes[0].stiffness.fourier(1)[2]) / spur.meshes[0].stiffness.fourier(
        0)[0].real
    h_amp = abs(m.stiffness.fourier(1)[2]) / mean
    assert h_amp < 0.2 * s_amp                   # eps_beta = 2.07: little variation left
