"""A planetary stage in a model file: sun, N planets, ring and carrier as DOFs and 2N meshes.

The ``planetary`` section of a model file is expanded into ``dofs`` and coupling-vector meshes
before the rest of the file is read, so the Hill, incremental and zone paths see ordinary
meshes. The model is the purely rotational one in the carrier frame (Lin & Parker 1999, its
rotational part; Kahraman 1994), with rotations theta (rad) as coordinates and rigid planet
bearings, so a planet centre moves with the carrier. Mesh deflections along the lines of
action (base radii r_b; r_c cos(alpha_s) = r_bs + r_bp, r_c cos(alpha_r) = r_br - r_bp):

    delta_sn = r_bs theta_s + r_bp theta_n - (r_bs + r_bp) theta_c      (sun-planet n)
    delta_rn = r_br theta_r - r_bp theta_n - (r_br - r_bp) theta_c      (ring-planet n)

Both vanish for a rigid rotation of the whole stage; with the ring fixed they give the stage
ratio theta_s / theta_c = 1 + z_r / z_s. Mesh phasing (Parker & Lin 2004), in mesh periods,
for planet n at angle psi_n from planet 1 (in the direction of the carrier's rotation):

    gamma_sn = frac(z_s psi_n / 2 pi),   gamma_rn = frac(-z_r psi_n / 2 pi) + gamma_rs

gamma_rs (ring mesh against sun mesh of one planet) depends on the tooth geometry; the section
gives it (``ring_sun_phase``, default 0, an assumption the file should state). A mesh with phase
gamma has the stiffness c(theta - 2 pi gamma). The mesh frequency is Omega = z_r (omega_c -
omega_r); with the ring fixed and the carrier speed measured, ``teeth`` = z_r.

Planets translate with the carrier: their mass adds N m_p r_c^2 to the carrier's inertia when
``planet.mass_kg`` and ``carrier.radius_m`` are given (else ``carrier.inertia_kg_m2`` must
include it). Left out: the translations of the central members and of the planets on their
bearings (the translational modes of the planar model), and, for helical gears, the axial
forces and tilting moments (see :mod:`..gears.helical`).
"""
from __future__ import annotations

import copy

import numpy as np

from ..gears.geometry import MAX_TEETH
from ..units import TWO_PI
from .fields import FieldMap, fail

__all__ = ['expand_planetary', 'planet_angles_rad', 'mesh_phases', 'stage_couplings']

MAX_PLANETS = 12
BASE_PITCH_RTOL = 1e-4
"""Largest relative difference of the members' base pitches (rounding of the radii)."""


def planet_angles_rad(planets: int) -> np.ndarray:
    """psi_n of ``planets`` equally spaced planets [rad], shape (N,), psi_1 = 0."""
    return TWO_PI * np.arange(planets) / planets


def mesh_phases(sun_teeth: int, ring_teeth: int, psi_rad, ring_sun_phase: float = 0.0):
    """(gamma_sn, gamma_rn) of each planet in mesh periods, in [0, 1) (Parker & Lin 2004).

    Parameters
    ----------
    sun_teeth, ring_teeth : int
        z_s and z_r.
    psi_rad : array_like, shape (N,)
        Planet angles from planet 1 [rad], in the direction of the carrier's rotation.
    ring_sun_phase : float
        gamma_rs: the ring mesh of planet 1 against its sun mesh [mesh periods].

    Returns
    -------
    gamma_s, gamma_r : ndarray, shape (N,)
    """
    psi = np.asarray(psi_rad, dtype=float)
    gs = np.mod(sun_teeth * psi / TWO_PI, 1.0)
    gr = np.mod(-ring_teeth * psi / TWO_PI + ring_sun_phase, 1.0)
    # exact multiples of the tooth pitch come out as 1 - 1e-16: call them 0
    return np.where(np.isclose(gs, 1.0), 0.0, gs), np.where(np.isclose(gr, 1.0), 0.0, gr)


def stage_couplings(rb_sun_m: float, rb_planet_m: float, rb_ring_m: float, planets: int,
                    ring_fixed: bool) -> list:
    """Coupling vectors of the 2N meshes as {'sun'|'ring'|'carrier'|'planet<n>': g} [m/rad].

    Sun meshes first (planets 1..N), then the ring meshes; a fixed ring has no coordinate.
    """
    out = []
    for n in range(1, planets + 1):
        out.append({'sun': rb_sun_m, f'planet{n}': rb_planet_m,
                    'carrier': -(rb_sun_m + rb_planet_m)})
    for n in range(1, planets + 1):
        g = {f'planet{n}': -rb_planet_m, 'carrier': -(rb_ring_m - rb_planet_m)}
        if not ring_fixed:
            g = {'ring': rb_ring_m, **g}
        out.append(g)
    return out


def expand_planetary(top: FieldMap) -> dict:
    """The model mapping with its ``planetary`` section replaced by DOFs and meshes.

    The stage's DOFs come first (carrier, sun, ring unless fixed, planet1..N, each named
    ``<name>.<member>``), its meshes before the file's own (they set the mesh frequency).
    """
    pm = top.sub('planetary')
    name = pm.string('name', default='planetary')
    sun, planet, ring, carrier = (pm.sub(k) for k in ('sun', 'planet', 'ring', 'carrier'))
    zs, zp, zr = (m.integer('teeth', minimum=3, maximum=MAX_TEETH) for m in (sun, planet, ring))
    rbs, rbp, rbr = (m.number('base_radius_m', positive=True, hi=50.0)
                     for m in (sun, planet, ring))
    if zr != zs + 2 * zp:
        fail(ring.loc('teeth'), f'= {zr}: a planetary stage needs z_r = z_s + 2 z_p = '
                                f'{zs + 2 * zp}')
    # meshing gears share the base pitch 2 pi r_b / z: the couplings then give the stage's
    # kinematic ratios exactly
    pitch = TWO_PI * np.array([rbs, rbp, rbr]) / np.array([zs, zp, zr])
    for m, p in ((planet, pitch[1]), (ring, pitch[2])):
        if abs(p - pitch[0]) > BASE_PITCH_RTOL * pitch[0]:
            fail(m.loc('base_radius_m'), f'base pitch {p * 1e3:.4f} mm differs from the '
                                         f"sun's {pitch[0] * 1e3:.4f} mm (2 pi r_b / z)")
    psi = _read_planet_angles(pm, zs, zr)
    n_pl = len(psi)
    fixed = ring.boolean('fixed', default=True)
    dofs = [{'name': f'{name}.carrier', 'inertia_kg_m2': _carrier_inertia(carrier, planet,
                                                                          n_pl)},
            {'name': f'{name}.sun', 'inertia_kg_m2': sun.number('inertia_kg_m2',
                                                                 positive=True)}]
    if not fixed:
        dofs.append({'name': f'{name}.ring',
                     'inertia_kg_m2': ring.number('inertia_kg_m2', positive=True)})
    ip = planet.number('inertia_kg_m2', positive=True)
    dofs += [{'name': f'{name}.planet{n}', 'inertia_kg_m2': ip} for n in range(1, n_pl + 1)]
    g_rs = pm.number('ring_sun_phase', default=0.0, lo=-1.0, hi=1.0)
    gs, gr = mesh_phases(zs, zr, psi, g_rs)
    meshes = _stage_meshes(pm, name, stage_couplings(rbs, rbp, rbr, n_pl, fixed),
                           np.concatenate([gs, gr]), zr)
    stage = pm.string('stage', default='')
    for m in meshes:
        if stage:
            m['stage'] = stage
        if fixed:                       # Omega = z_r x the carrier's speed (ring fixed)
            m['speed_dof'] = f'{name}.carrier'
    for m in (sun, planet, ring, carrier, pm):
        m.done()
    data = dict(top.data)
    del data['planetary']
    data['dofs'] = dofs + list(data.get('dofs') or [])
    data['meshes'] = meshes + list(data.get('meshes') or [])
    return data


def _read_planet_angles(pm: FieldMap, zs: int, zr: int) -> np.ndarray:
    """Planet angles [rad]: ``planets`` equally spaced, or ``planet_angles_deg``; each must
    let the planet assemble (z_s + z_r) psi / 2 pi an integer (Parker & Lin 2004)."""
    if pm.has('planet_angles_deg'):
        if pm.has('planets'):
            fail(pm.loc('planets'), 'give planets (equally spaced) or planet_angles_deg')
        deg = pm.numbers('planet_angles_deg')
        if not 2 <= len(deg) <= MAX_PLANETS or deg[0] != 0:
            fail(pm.loc('planet_angles_deg'), f'{len(deg)} angles: 2..{MAX_PLANETS}, the '
                                              'first 0 (planet 1)')
        psi = np.radians(np.asarray(deg, dtype=float))
    else:
        psi = planet_angles_rad(pm.integer('planets', minimum=2, maximum=MAX_PLANETS))
    turns = (zs + zr) * psi / TWO_PI
    bad = np.abs(turns - np.round(turns)) > 1e-6
    if bad.any():
        key = 'planet_angles_deg' if pm.has('planet_angles_deg') else 'planets'
        fail(pm.loc(key), f'planet {int(np.argmax(bad)) + 1} cannot be assembled: (z_s + z_r) '
                          'psi / 360 deg must be an integer')
    return psi


def _carrier_inertia(carrier: FieldMap, planet: FieldMap, planets: int) -> float:
    """I_c, plus N m_p r_c^2 when the planet mass and the carrier radius are given."""
    ic = carrier.number('inertia_kg_m2', positive=True)
    if planet.has('mass_kg') != carrier.has('radius_m'):
        key = (planet if planet.has('mass_kg') else carrier).loc(
            'mass_kg' if planet.has('mass_kg') else 'radius_m')
        fail(key, 'planet.mass_kg and carrier.radius_m go together (the planets\' '
                  'translation with the carrier)')
    if planet.has('mass_kg'):
        ic += planets * planet.number('mass_kg', positive=True) * carrier.number(
            'radius_m', positive=True) ** 2
    return ic


def _stage_meshes(pm: FieldMap, name: str, couplings: list, gammas, ring_teeth: int) -> list:
    """Mesh mappings: sun-planet n and ring-planet n, their stiffness from the section (the
    sun-planet pair may give ``gear_data``: the sun and a planet as an external pair)."""
    given = {}
    for k in ('sun_planet', 'ring_planet'):
        km = pm.sub(k)
        if k == 'ring_planet' and km.has('gear_data'):
            fail(km.loc('gear_data'), 'the ring is an internal gear and gear data cover '
                                      'external pairs only: give ring_planet.stiffness as '
                                      'rectangular, table or fourier')
        given[k] = {key: copy.deepcopy(km.raw(key))
                    for key in ('stiffness', 'face_width_mm', 'gear_data') if km.has(key)}
        km.raw('stiffness')                 # required
        km.done()
    n_pl = len(couplings) // 2
    out = []
    for i, (g, gamma) in enumerate(zip(couplings, gammas)):
        kind, n = ('sun_planet', 'sun') if i < n_pl else ('ring_planet', 'ring')
        planet = i % n_pl + 1
        out.append({'name': f'{name}.{n}-planet{planet}',
                    'coupling': {f'{name}.{d}': v for d, v in g.items()},
                    'teeth': ring_teeth, 'phase_rad': -TWO_PI * float(gamma),
                    **copy.deepcopy(given[kind]), '_where': f'planetary.{kind}'})
    return out
