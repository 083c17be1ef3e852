"""The model loader: a model file (YAML) or mapping validated field by field into a GearModel.

A model file (see ``config/paper_case.yaml``) lists ``dofs`` (inertias), ``shafts`` (elastic,
or ``rigid: true`` to lock two DOFs together), ``meshes`` (wheel, pinion, stiffness, optional
``gear_data``; or a ``coupling`` vector for a periodic spring on any DOFs), ``damping``,
``load_N_m`` and the nominal and operating mesh frequencies; a ``planetary`` section adds a
planetary stage's DOFs and meshes (:mod:`.planetary`); units
are part of the key names. Every problem raises :class:`ModelError` naming the field
(``file: path.to.key``) and the reason, on one line of bounded length; an unknown key is
refused with the closest known spelling.

What is refused besides a wrong field: any NaN or infinity anywhere in the model (also in
stiffness tables and gear data); products that overflow; inertias or stiffnesses whose spread
double precision cannot resolve (:mod:`.checks`); YAML beyond the size, depth and alias limits
of :func:`~.yaml_limits.load_yaml`. Numbers may be written ``1e-1`` as in YAML 1.2 / JSON, in
scalars and lists alike (:mod:`.fields`). Messages never quote a file that is not a model.

Files a model names (stiffness tables) are found relative to the model file's directory; with
``allowed_dirs`` (:func:`load_model`, the node's ``model_dirs``) the model file and every file
it names must resolve, after symlinks and ``..``, inside one of those directories, or the load
is refused before the file is opened (the rule: :mod:`.files`).

The model dataclasses live in :mod:`.gear_model`; :class:`GearModel`, :class:`Mesh`,
:class:`Gear`, :class:`Shaft` and :class:`ModelError` are re-exported here for the callers that
import them with the loader.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import GearDataError, ModelError
from ..gears.geometry import MAX_MODULE_MM, MAX_TEETH, GearData, GearPair, PairGeometry
from ..gears.helical import transverse_pair
from ..gears.stiffness import (N_PER_MM_UM, FourierStiffness, LoadDependentStiffness,
                               RectangularStiffness)
from ..units import TWO_PI
from .checks import check_inertias, check_model
from .fields import FieldMap as _Map
from .fields import as_float as _as_float
from .fields import check_finite_tree, show
from .fields import fail as _fail
from .files import ModelFiles, allowed_directories, confine, path_text
from .gear_model import Gear, GearModel, Mesh, Shaft, model_hash
from .planetary import expand_planetary
from .rigid import RigidLink, merge_rigid
from .tables import read_table
from .yaml_limits import load_yaml

__all__ = ['load_model', 'model_from_dict', 'GearModel', 'Mesh', 'Gear', 'Shaft', 'ModelError']

STIFFNESS_KINDS = ('rectangular', 'table', 'fourier', 'gear_data', 'load_tables')
DAMPING_KINDS = ('none', 'stiffness_proportional', 'rayleigh', 'matrix')
MAX_DOFS = 2000
"""Most DOFs of a model (the checks and the analysis are dense in N)."""
MAX_HARMONICS = 1000
"""Most harmonics of a ``kind: fourier`` stiffness."""
MAX_MESH_FREQUENCY_RAD_S = 1e6
"""Largest mesh frequency of a range: the zone map's limit (``ZoneSettings.zone_max_rad_s``)."""


def load_model(path, allowed_dirs=None) -> GearModel:
    """Read and validate a model YAML file.

    Parameters
    ----------
    path : str or os.PathLike
        The model file; stiffness tables it names are found relative to its directory.
    allowed_dirs : iterable of str or os.PathLike, or None, default None
        Confine the model to these directories: the model file and every file it names
        (stiffness tables, also of a ``planetary`` section) must resolve, with symlinks and
        ``..`` resolved, inside one of them; the model file's own directory is not allowed
        by itself (see :mod:`.files`). A file outside is refused before it is opened. None:
        not confined.

    Returns
    -------
    GearModel
        The validated model, its ``source`` the file name and its ``hash`` set.

    Raises
    ------
    ModelError
        The file is missing, not a model (never quoted), beyond the YAML limits, a field
        is wrong (named with the reason), or the model file or a file it names resolves
        outside ``allowed_dirs`` (naming ``file: key.path`` and the resolved path).
    TypeError, ValueError
        ``allowed_dirs`` is not a list of non-empty paths (empty: give None instead).
    """
    p = Path(path)
    allowed = allowed_directories(allowed_dirs)
    read = confine(p, allowed, _path_text(p), 'model file')
    if not p.is_file():
        raise ModelError(f'{_path_text(p)}: model file not found')
    data = load_yaml(read, _path_text(p.name), error=ModelError)
    return model_from_dict(data, source=p.name, base_dir=p.parent, allowed_dirs=allowed)


def model_from_dict(data: dict, source: str = '<memory>', base_dir: Path | None = None,
                    allowed_dirs=None) -> GearModel:
    """Validate a model mapping (as read from YAML) and build the :class:`GearModel`.

    Parameters
    ----------
    data : dict
        The model mapping, keys as in a model file (``name``, ``dofs``, ``shafts``,
        ``meshes``, ``damping``, ``load_N_m``, ``nominal_mesh_frequency_rad_s``,
        ``operating_range_rad_s``).
    source : str, default '<memory>'
        Name of the input, the prefix of every error message and the model's ``source``.
    base_dir : str or os.PathLike or None, default None
        Directory that stiffness table files are relative to (None: the working directory).
    allowed_dirs : iterable of str or os.PathLike, or None, default None
        Every file the mapping names must resolve inside one of these directories (as in
        :func:`load_model`; ``base_dir`` is not allowed by itself). None: not confined.

    Returns
    -------
    GearModel
        The validated model with its ``hash`` set.

    Raises
    ------
    ModelError
        A field is wrong, a number is not finite or overflows, double precision cannot
        resolve the model, or a file it names lies outside ``allowed_dirs``; the message
        names the key and says why.
    TypeError, ValueError
        ``allowed_dirs`` is not a list of non-empty paths.
    """
    files = ModelFiles(base_dir, allowed_dirs)
    src = _path_text(source)
    check_finite_tree(data, src)
    top = _Map(data, '', src)
    if top.has('planetary'):
        top = _Map(expand_planetary(top), '', src)
    if not (top.has('dofs') or top.has('meshes')):
        _fail(src, 'not a model file (it has neither dofs: nor meshes:)')
    with np.errstate(over='ignore', invalid='ignore', divide='ignore'):
        model = _build(top, files)
    model.source = str(source)
    return model


def _path_text(p) -> str:
    """A path or source name for messages: one line, at most 120 characters."""
    return path_text(p)


def _build(top: _Map, files: ModelFiles) -> GearModel:
    """The model of a validated top-level mapping (rigid shafts merged, numerics checked)."""
    src = top.src
    name = top.string('name', default='unnamed model')
    names, inertia = _read_dofs(top)
    check_inertias(names, inertia, src)
    shafts, shaft_where, links = _read_shafts(top, names)
    meshes = _read_meshes(top, names, files)
    dkind, dparams, cmat = _read_damping(top, len(names))
    load = _read_load(top, names)
    nominal = top.number('nominal_mesh_frequency_rad_s', default=None, positive=True,
                         maximum=MAX_MESH_FREQUENCY_RAD_S)
    op = _read_operating_range(top)
    speed_in = _read_input(top, names)
    top.done()
    mesh_where = [f'{src}: meshes[{i}]' for i in range(len(meshes))]
    first = list(range(len(names)))
    if links:
        names, inertia, shafts, meshes, load, cmat, first = merge_rigid(
            names, inertia, shafts, shaft_where, meshes, mesh_where, load, cmat, links)
    model = GearModel(name, names, np.array(inertia, dtype=float), shafts, meshes, dkind,
                      dparams, np.asarray(load, dtype=float), nominal, op, src, '', cmat)
    model.input_speed = _input_on_merged(speed_in, names, src)
    _check_connected(model, src)
    if model.is_drivetrain and model.input_speed is not None and nominal is None and op is None:
        # monitored in the first stage's Omega: its nominal value and operating range
        first_stage = model.stage_model(model.stages[0])
        model.nominal_mesh_frequency_rad_s = first_stage.nominal_mesh_frequency_rad_s
        model.operating_range_rad_s = first_stage.operating_range_rad_s
    check_model(model, src, [f'{w}.stiffness_N_m_per_rad' for w in shaft_where]
                + [f'{w}.stiffness' for w in mesh_where],
                [f'{src}: dofs[{i}].inertia_kg_m2' for i in first])
    model.hash = model_hash(model)
    return model


def _read_input(top: _Map, names: list):
    """``input: {dof, nominal_rad_s, range_rad_s: [min, max]}``: the drivetrain's input
    shaft, whose speed drives every stage (None if not given)."""
    im = top.sub('input', default=None)
    if im is None:
        return None
    dof = names[_dof_index(im, 'dof', names)]
    nominal = im.number('nominal_rad_s', positive=True, maximum=1e4)
    rng = im.raw('range_rad_s')
    if not (isinstance(rng, list) and len(rng) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in rng)
            and 0 < rng[0] < rng[1] <= 1e4):
        _fail(im.loc('range_rad_s'), f'= {show(rng)}: expected [min, max] rad/s, 0 < min < max')
    im.done()
    return dof, nominal, (float(rng[0]), float(rng[1]))


def _input_on_merged(speed_in, names: list, src: str):
    """The input shaft as (DOF index, nominal, range) on the merged DOFs."""
    if speed_in is None:
        return None
    if speed_in[0] not in names:
        _fail(f'{src}: input.dof', f'= {speed_in[0]}: locked to another DOF by a rigid shaft')
    return (names.index(speed_in[0]),) + speed_in[1:]


# --------------------------------------------------------------------------------------------
# Validation helpers

def _finite_product(m: _Map, key: str, value: float, factor: float) -> float:
    """``value * factor`` (a unit conversion), refused naming ``key`` when it overflows."""
    out = value * factor
    if not np.isfinite(out):
        _fail(m.loc(key), f'= {value:g}: too large (overflows when converted to SI units)')
    return out


def _stiffness_value(m: _Map, base: str, face_width_m):
    """Read ``base_N_per_m`` (total) or ``base_N_per_mm_um`` (per face width) as N/m."""
    abs_key, pfw_key = f'{base}_N_per_m', f'{base}_N_per_mm_um'
    if m.has(abs_key) and m.has(pfw_key):
        _fail(m.loc(abs_key), f'give either {abs_key} or {pfw_key}, not both')
    if m.has(pfw_key):
        if face_width_m is None:
            _fail(m.loc(pfw_key), 'per-face-width stiffness needs the mesh face_width_mm')
        return _finite_product(m, pfw_key, m.number(pfw_key, positive=True),
                               N_PER_MM_UM * face_width_m)
    if m.has(abs_key):
        return m.number(abs_key, positive=True)
    _fail(m.loc(abs_key), f'missing (give {abs_key} or {pfw_key})')


# --------------------------------------------------------------------------------------------
# Gear data and mesh stiffness

@dataclass(frozen=True)
class _GearInput:
    """A mesh's validated ``gear_data``: the pair, its geometry (computed once), the design
    pinion torque [N m] and the application factor K_A."""

    pair: GearPair
    geometry: PairGeometry
    torque_N_m: float
    application_factor: float


def _gear_failure(where: str, what: str, exc: Exception):
    """Refuse gear data whose computation failed: the gear-data reason, or a generic one."""
    if isinstance(exc, GearDataError):
        _fail(where, f'{what}{exc}')
    _fail(where, f'{what}the gear data cannot be computed with ({type(exc).__name__}): '
                 'check their magnitudes')


def _read_gear_data(g: _Map) -> _GearInput:
    """The validated ``gear_data`` section of a mesh."""
    e_gpa, nu = _read_material(g)
    gears = {role: _read_gear_blank(g.sub(role), e_gpa, nu) for role in ('pinion', 'wheel')}
    if gears['pinion'].teeth > gears['wheel'].teeth:
        _fail(g.loc('pinion.teeth'), f'= {gears["pinion"].teeth}: the pinion is the gear with '
                                     f'fewer teeth (wheel has {gears["wheel"].teeth})')
    pair = GearPair(gears['pinion'], gears['wheel'],
                    g.number('module_mm', positive=True, maximum=MAX_MODULE_MM),
                    g.number('pressure_angle_deg', default=20.0, positive=True),
                    g.number('helix_angle_deg', default=0.0),
                    g.number('centre_distance_mm', default=None, positive=True),
                    g.number('centre_distance_tolerance_mm', default=0.05, positive=True))
    torque = g.number('pinion_torque_N_m', nonneg=True)
    ka = g.number('application_factor', default=1.0, positive=True)
    if ka < 1.0:
        _fail(g.loc('application_factor'), f'= {ka!r}: K_A is at least 1')
    g.done()
    try:
        geo = transverse_pair(pair).geometry()   # helical: the transverse section
    except (GearDataError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        _gear_failure(g.loc('').rstrip('.'), '', exc)
    return _GearInput(pair, geo, torque, ka)


def _read_material(g: _Map) -> tuple:
    """(Young's modulus [GPa], Poisson's ratio) of ``gear_data.material`` (default steel)."""
    mat = g.sub('material', default=None)
    if mat is None:
        return 206.0, 0.3
    e_gpa = mat.number('youngs_modulus_GPa', default=206.0, positive=True, maximum=1e4)
    nu = mat.number('poisson_ratio', default=0.3, lo=0.0, hi=0.5)
    mat.done()
    return e_gpa, nu


def _read_gear_blank(r: _Map, e_gpa: float, nu: float) -> GearData:
    """One gear of ``gear_data`` (pinion or wheel); the material defaults to the pair's."""
    opt = {k: r.number(k, default=None, positive=True)
           for k in ('bore_radius_mm', 'rim_thickness_mm', 'web_thickness_mm')}
    gear = GearData(
        teeth=r.integer('teeth', minimum=5, maximum=MAX_TEETH),
        face_width_mm=r.number('face_width_mm', positive=True, maximum=1e5),
        profile_shift=r.number('profile_shift', default=0.0, lo=-1.0, hi=2.0),
        addendum_coefficient=r.number('addendum_coefficient', default=1.0, positive=True),
        dedendum_coefficient=r.number('dedendum_coefficient', default=1.25, positive=True),
        root_radius_coefficient=r.number('root_radius_coefficient', default=0.38,
                                         nonneg=True),
        youngs_modulus_Pa=r.number('youngs_modulus_GPa', default=e_gpa, positive=True,
                                   maximum=1e4) * 1e9,
        poisson_ratio=r.number('poisson_ratio', default=nu, lo=0.0, hi=0.5),
        **opt)
    if (opt['rim_thickness_mm'] is None) != (opt['web_thickness_mm'] is None):
        miss = 'web_thickness_mm' if opt['web_thickness_mm'] is None else 'rim_thickness_mm'
        _fail(r.loc(miss), 'missing: a webbed blank (ISO C_R) needs both rim_thickness_mm '
                           'and web_thickness_mm')
    r.done()
    return gear


def _read_stiffness(m: _Map, face_width_m, files: ModelFiles, gear=None):
    """(MeshStiffness, GearStiffnessReport or None) of a mesh's ``stiffness`` section."""
    kind = m.string('kind', choices=STIFFNESS_KINDS)
    report = None
    if kind == 'gear_data':
        report = _read_gear_stiffness(m, gear)
        s = report.stiffness
    elif kind == 'load_tables':
        s = _read_load_tables(m, face_width_m, files, gear)
    elif kind == 'rectangular':
        s = _read_rectangular(m, face_width_m, gear)
    elif kind == 'table':
        s = read_table(files.path(m, 'file'), m.loc('file'), face_width_m, files.follow_symlinks)
    else:
        s = _read_fourier(m, face_width_m)
    m.done()
    return s, report


def _read_rectangular(m: _Map, face_width_m, gear) -> RectangularStiffness:
    """``kind: rectangular``: contact ratio (non-integer, as the gear data give) and levels."""
    eps = m.number('contact_ratio', lo=1.0, hi=3.0)
    if float(eps).is_integer():
        _fail(m.loc('contact_ratio'), f'= {eps!r}: an integer contact ratio gives a '
                                      'constant stiffness; use kind: fourier with no harmonics')
    hi = _stiffness_value(m, 'high', face_width_m)
    lo = _stiffness_value(m, 'low', face_width_m)
    if gear is not None:
        eps_geo = gear.geometry.contact_ratio
        if abs(eps - eps_geo) > 0.01 * eps_geo:
            _fail(m.loc('contact_ratio'), f'= {eps!r}: the gear data give {eps_geo:.4f}')
    return RectangularStiffness(eps, hi, lo)


def _read_fourier(m: _Map, face_width_m) -> FourierStiffness:
    """``kind: fourier``: mean and [re, im] harmonics, finite and positive everywhere."""
    mean = _stiffness_value(m, 'mean', face_width_m)
    key = 'harmonics_N_per_m' if m.has('harmonics_N_per_m') else 'harmonics_N_per_mm_um'
    scale = 1.0 if key == 'harmonics_N_per_m' else N_PER_MM_UM * (face_width_m or np.nan)
    if key == 'harmonics_N_per_mm_um' and face_width_m is None and m.has(key):
        _fail(m.loc(key), 'per-face-width stiffness needs the mesh face_width_mm')
    raw = m.items(key, default=[])
    if len(raw) > MAX_HARMONICS:
        _fail(m.loc(key), f'{len(raw)} harmonics: at most {MAX_HARMONICS}')
    h = []
    for i, c in enumerate(raw):
        re_im = [_as_float(x) for x in c] if isinstance(c, list) and len(c) == 2 else [None]
        if None in re_im:
            _fail(m.loc(f'{key}[{i}]'), f'= {show(c)}: expected [re, im] of c_{i + 1}, two '
                                        'finite numbers')
        h.append(complex(re_im[0], re_im[1]) * scale)
    s = FourierStiffness(mean, np.array(h, dtype=complex))
    values = s.evaluate(np.linspace(0, TWO_PI, 2048, endpoint=False))
    if not (np.all(np.isfinite(s.harmonics)) and np.all(np.isfinite(values))):
        _fail(m.loc(key), 'too large: the Fourier series overflows')
    if values.min() <= 0:
        _fail(m.loc(key), 'the Fourier series gives a non-positive stiffness somewhere')
    return s


def _read_gear_stiffness(m: _Map, gear):
    """``kind: gear_data``: the :class:`GearStiffnessReport` of the mesh's gear data."""
    from ..gears.gear_stiffness import SCALE_CHOICES, gear_mesh_stiffness
    if gear is None:
        _fail(m.loc('kind'), '= gear_data needs the mesh\'s gear_data section')
    pair, torque, ka = gear.pair, gear.torque_N_m, gear.application_factor
    for role in ('pinion', 'wheel'):
        if getattr(pair, role).bore_radius_mm is None:
            _fail(m.loc('kind'), f'= gear_data needs gear_data.{role}.bore_radius_mm (the '
                                 'fillet-foundation term depends on the gear body)')
    scale = m.string('scale_to', default='iso', choices=SCALE_CHOICES)
    mean = m.number('mean_N_per_mm_um', default=None, positive=True)
    if mean is not None and scale != 'value':
        _fail(m.loc('mean_N_per_mm_um'), f'only used with scale_to: value (here {scale})')
    torques = _read_table_torques(m, torque) if m.has('torques_N_m') else None
    plane = m.string('beam', default='plane_stress', choices=('plane_stress', 'plane_strain'))
    try:
        rep = gear_mesh_stiffness(pair, torque, scale, mean, torques, ka,
                                  plane == 'plane_strain')
    except (GearDataError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        _gear_failure(m.loc('kind'), 'gear_data: ', exc)
    return rep


def _read_table_torques(m: _Map, design_torque_N_m: float) -> list:
    """``torques_N_m`` of ``kind: gear_data``: numbers around the design pinion torque."""
    torques = m.numbers('torques_N_m')
    if not torques:
        _fail(m.loc('torques_N_m'), 'empty: give the torques of the tables (or leave the '
                                    'key out for the design torque only)')
    if len(torques) > 100:
        _fail(m.loc('torques_N_m'), f'{len(torques)} torques: at most 100 tables')
    if not min(torques) <= design_torque_N_m <= max(torques):
        _fail(m.loc('torques_N_m'), f'= {show(torques)}: the design torque gear_data.'
                                    f'pinion_torque_N_m = {design_torque_N_m:g} lies outside')
    return torques


def _read_load_tables(m: _Map, face_width_m, files: ModelFiles, gear=None):
    """``kind: load_tables``: one stiffness table file per torque, each torque once."""
    tables = m.items('tables')
    if len(tables) < 1:
        _fail(m.loc('tables'), 'at least one table is needed')
    if len(tables) > 100:
        _fail(m.loc('tables'), f'{len(tables)} tables: at most 100')
    rows = []
    for i, t in enumerate(tables):
        tm = _Map(t, f'{m.where}.tables[{i}]', m.src)
        torque = tm.number('torque_N_m', nonneg=True)
        rows.append((torque, read_table(files.path(tm, 'file'), tm.loc('file'),
                                         face_width_m, files.follow_symlinks)))
        tm.done()
    rows.sort(key=lambda r: r[0])
    ts = [r[0] for r in rows]
    if len(set(ts)) != len(ts):
        _fail(m.loc('tables'), f'torques {show(ts)}: each torque once')
    if gear is not None and not m.has('pinion_torque_N_m'):
        design = gear.torque_N_m
    else:
        design = m.number('pinion_torque_N_m', nonneg=True)
    if not ts[0] <= design <= ts[-1]:
        _fail(m.loc('pinion_torque_N_m'), f'= {design:g}: outside the tables\' torques '
                                          f'{ts[0]:g}..{ts[-1]:g}')
    return LoadDependentStiffness(tuple(ts), tuple(r[1] for r in rows), design)

# --------------------------------------------------------------------------------------------
# The sections of a model

def _read_dofs(top: _Map) -> tuple:
    """(names, inertias [kg m^2]) of the ``dofs`` list: unique names, positive inertias."""
    dofs = top.items('dofs')
    if not dofs:
        _fail(top.loc('dofs'), 'empty: at least one inertia is needed')
    if len(dofs) > MAX_DOFS:
        _fail(top.loc('dofs'), f'{len(dofs)} DOFs: at most {MAX_DOFS}')
    names, inertia = [], []
    for i, d in enumerate(dofs):
        dm = _Map(d, f'dofs[{i}]', top.src)
        nm = dm.string('name')
        if nm in names:
            _fail(dm.loc('name'), f'= {show(nm)}: duplicate DOF name')
        names.append(nm)
        inertia.append(dm.number('inertia_kg_m2', positive=True))
        dm.done()
    return names, inertia


def _dof_index(m: _Map, key: str, names: list) -> int:
    """Index of the DOF named by ``key``."""
    v = m.string(key)
    if v not in names:
        _fail(m.loc(key), f'= {show(v)}: unknown DOF; known: {", ".join(names)}')
    return names.index(v)


def _shaft_dofs(sm: _Map, names: list) -> list:
    """The DOF indices of a shaft's ``between``: [dof] (to ground) or two different DOFs."""
    between = sm.raw('between')
    if not isinstance(between, list) or not 1 <= len(between) <= 2:
        _fail(sm.loc('between'), f'= {show(between)}: expected [dof] (to ground) or [dof, dof]')
    idx = []
    for b in between:
        if not isinstance(b, str) or b not in names:
            _fail(sm.loc('between'), f'= {show(between)}: unknown DOF {show(b)}; known: '
                                     f'{", ".join(names)}')
        idx.append(names.index(b))
    if len(idx) == 2 and idx[0] == idx[1]:
        _fail(sm.loc('between'), f'= {show(between)}: a shaft needs two different DOFs')
    return idx


def _read_shafts(top: _Map, names: list) -> tuple:
    """(elastic shafts, their key paths, rigid links) of the ``shafts`` list."""
    shafts, where, links = [], [], []
    for i, s in enumerate(top.items('shafts', default=[])):
        sm = _Map(s, f'shafts[{i}]', top.src)
        idx = _shaft_dofs(sm, names)
        name = sm.string('name', default=f'shaft {i + 1}')
        if sm.boolean('rigid', default=False):
            if sm.has('stiffness_N_m_per_rad'):
                _fail(sm.loc('rigid'), 'a rigid shaft has no stiffness_N_m_per_rad (give '
                                       'rigid: true or a stiffness, not both)')
            if len(idx) != 2:
                _fail(sm.loc('rigid'), 'a rigid shaft to ground would fix its DOF: leave '
                                       'that DOF out of the model instead')
            links.append(RigidLink(tuple(idx), f'{top.src}: shafts[{i}]'))
        else:
            shafts.append(Shaft(name, tuple(idx), sm.number('stiffness_N_m_per_rad',
                                                            positive=True)))
            where.append(f'{top.src}: shafts[{i}]')
        sm.done()
    return shafts, where, links


def _read_meshes(top: _Map, names: list, files: ModelFiles) -> list:
    """The ``meshes`` list (at least one mesh)."""
    mesh_list = top.items('meshes')
    if not mesh_list:
        _fail(top.loc('meshes'), 'missing mesh: at least one gear mesh is needed')
    return [_read_mesh(_mesh_map(md, i, top.src), i, names, files)
            for i, md in enumerate(mesh_list)]


def _mesh_map(md, i: int, src: str) -> _Map:
    """A mesh's fields; one the planetary section generated names its place there."""
    if isinstance(md, dict) and '_where' in md:
        md = dict(md)
        return _Map(md, md.pop('_where'), src)
    return _Map(md, f'meshes[{i}]', src)


def _read_mesh(mm: _Map, i: int, names: list, files: ModelFiles) -> Mesh:
    """One mesh: optional gear data, wheel and pinion (or a coupling vector), face width,
    stiffness, name, phase."""
    if mm.has('coupling'):
        return _read_coupling_mesh(mm, i, names, files)
    gd = mm.sub('gear_data', default=None)
    gear = None if gd is None else _read_gear_data(gd)
    gears = []
    for role in ('wheel', 'pinion'):
        gm = mm.sub(role)
        gears.append(_read_gear(gm, _dof_index(gm, 'dof', names), role, gear))
        gm.done()
    if gears[0].dof == gears[1].dof:
        _fail(mm.loc('pinion.dof'), 'wheel and pinion must sit on different DOFs')
    fw_m = _read_face_width_m(mm, gear)
    stiff, report = _read_stiffness(mm.sub('stiffness'), fw_m, files, gear)
    mesh = Mesh(mm.string('name', default=f'mesh {i + 1}'), gears[0], gears[1], stiff,
                mm.number('phase_rad', default=0.0), report, fw_m,
                stage=mm.string('stage', default=''))
    mm.done()
    return mesh


def _read_coupling_mesh(mm: _Map, i: int, names: list, files: ModelFiles) -> Mesh:
    """A mesh given by its coupling vector ``coupling: {dof: g_i}`` (delta = sum g_i q_i, g_i
    in m/rad for a rotation, 1 for a spring on the coordinate itself) and ``teeth`` (Omega per
    unit speed of the measured shaft, default 1)."""
    for key in ('wheel', 'pinion'):
        if mm.has(key):
            _fail(mm.loc(key), 'give either coupling or wheel/pinion, not both')
    cm = mm.sub('coupling')
    if not cm.data:
        _fail(mm.loc('coupling'), 'empty: name at least one DOF and its coefficient')
    coupling = []
    for name in list(cm.data):
        if name not in names:
            _fail(cm.loc(name), f'unknown DOF; known: {", ".join(names)}')
        g = cm.number(name, maximum=1e3)
        if g == 0 or abs(g) > 1e3:
            _fail(cm.loc(name), f'= {g!r}: must be non-zero, |g| at most 1000')
        coupling.append((names.index(name), g))
    gd = mm.sub('gear_data', default=None)
    gear = None if gd is None else _read_gear_data(gd)
    if gear is not None:
        _check_coupling_radii(mm, gear, [g for _, g in coupling])
    fw_m = _read_face_width_m(mm, gear)
    stiff, report = _read_stiffness(mm.sub('stiffness'), fw_m, files, gear)
    speed_dof = (_dof_index(mm, 'speed_dof', names) if mm.has('speed_dof') else None)
    mesh = Mesh(mm.string('name', default=f'mesh {i + 1}'), None, None, stiff,
                mm.number('phase_rad', default=0.0), report, fw_m, coupling=tuple(coupling),
                teeth=mm.integer('teeth', default=1, minimum=1, maximum=MAX_TEETH),
                stage=mm.string('stage', default=''), speed_dof=speed_dof)
    mm.done()
    return mesh


def _check_coupling_radii(mm: _Map, gear, coeffs: list):
    """A coupling mesh with gear data: the pinion's and the wheel's base radii must be
    coefficients of its coupling vector (delta = r_b1 theta_1 + r_b2 theta_2 + ...)."""
    mags = np.abs(np.asarray(coeffs, dtype=float))
    for role, rb_mm in zip(('pinion', 'wheel'), gear.geometry.base_radius_mm):
        rb = float(rb_mm) * 1e-3
        if not np.any(np.abs(mags - rb) <= 1e-3 * rb):
            _fail(mm.loc('gear_data'), f'the {role} base radius {rb:.6f} m (gear data) is '
                                       'not a coefficient of the coupling: '
                                       + ', '.join(f'{g:.6f}' for g in coeffs))


def _read_face_width_m(mm: _Map, gear) -> float | None:
    """The mesh face width [m]: ``face_width_mm``, or the gear data's (which it must match)."""
    fw = mm.number('face_width_mm', default=None, positive=True, maximum=1e5)
    if gear is not None:
        fw_gear = gear.pair.face_width_mm
        if fw is not None and abs(fw - fw_gear) > 1e-9 * fw_gear:
            _fail(mm.loc('face_width_mm'), f'= {fw:g}: the gear data give {fw_gear:g} '
                                           '(the smaller face width)')
        fw = fw_gear
    return None if fw is None else fw * 1e-3


def _read_gear(gm: _Map, dof: int, role: str, gear) -> Gear:
    """Teeth and base radius of a mesh's wheel/pinion; derived from gear_data when given."""
    if gear is None:
        return Gear(dof, gm.integer('teeth', minimum=5, maximum=MAX_TEETH),
                    gm.number('base_radius_m', positive=True, maximum=1e3))
    pair, geo = gear.pair, gear.geometry
    i = 0 if role == 'pinion' else 1
    teeth = (pair.pinion, pair.wheel)[i].teeth
    rb = float(geo.base_radius_mm[i]) * 1e-3
    t = gm.integer('teeth', default=None, minimum=5, maximum=MAX_TEETH)
    if t is not None and t != teeth:
        _fail(gm.loc('teeth'), f'= {t}: gear_data.{role}.teeth is {teeth}')
    r = gm.number('base_radius_m', default=None, positive=True)
    if r is not None and abs(r - rb) > 1e-6 * rb:
        _fail(gm.loc('base_radius_m'), f'= {r!r}: gear_data gives {rb:.6f} m')
    return Gear(dof, teeth, rb)


def _read_damping(top: _Map, n: int) -> tuple:
    """(kind, parameters, explicit matrix or None) of the ``damping`` section (default none)."""
    dm = top.sub('damping', default=None)
    dparams, cmat = {}, None
    if dm is None:
        dkind = 'none'
    else:
        dkind = dm.string('kind', choices=DAMPING_KINDS)
        if dkind in ('stiffness_proportional', 'rayleigh'):
            required = dkind == 'stiffness_proportional'
            dparams['beta_s'] = dm.number('beta_s', nonneg=True, default=... if required else 0.0)
        if dkind == 'rayleigh':
            dparams['alpha_per_s'] = dm.number('alpha_per_s', nonneg=True, default=0.0)
        if dkind == 'matrix':
            cmat = _read_damping_matrix(dm, n)
        dm.done()
    if dkind == 'none':
        dkind, dparams = 'stiffness_proportional', {'beta_s': 0.0}
    return dkind, dparams, cmat


def _read_damping_matrix(dm: _Map, n: int) -> np.ndarray:
    """``matrix_N_m_s_per_rad``: n x n finite numbers, symmetric positive semi-definite."""
    key = 'matrix_N_m_s_per_rad'
    raw = dm.raw(key)
    raw = raw.tolist() if isinstance(raw, np.ndarray) else raw
    rows = raw if isinstance(raw, list) else None
    if rows is None or len(rows) != n or not all(isinstance(r, list) and len(r) == n
                                                 for r in rows):
        shape = (len(rows),) if rows is not None else ()
        if rows and all(isinstance(r, list) for r in rows):
            shape = (len(rows), len(rows[0]))
        _fail(dm.loc(key), f'shape {shape}: expected {n} x {n} finite numbers')
    vals = [[_as_float(x) for x in r] for r in rows]
    for i, r in enumerate(vals):
        if None in r:
            j = r.index(None)
            _fail(dm.loc(f'{key}[{i}][{j}]'), f'= {show(rows[i][j])}: expected a finite '
                                              'number')
    cmat = np.array(vals, dtype=float)
    scale = np.abs(cmat).max()
    if not np.isfinite(scale) or not np.allclose(cmat, cmat.T) or (
            np.linalg.eigvalsh(cmat).min() < -1e-9 * max(scale, 1.0)):
        _fail(dm.loc(key), 'must be symmetric positive semi-definite')
    return cmat


def _read_load(top: _Map, names: list) -> np.ndarray:
    """Static torque [N m] on each DOF from the ``load_N_m`` mapping (default zero)."""
    load = np.zeros(len(names))
    lm = top.sub('load_N_m', default=None)
    if lm is not None:
        for k in list(lm.data):
            if k not in names:
                _fail(lm.loc(k), f'unknown DOF; known: {", ".join(names)}')
            load[names.index(k)] = lm.number(k)
        lm.done()
    return load


def _read_operating_range(top: _Map) -> tuple | None:
    """``operating_range_rad_s`` as (min, max) with 0 < min < max <= 1e6 rad/s, or None.

    The same as the zone map needs (:data:`MAX_MESH_FREQUENCY_RAD_S`)."""
    op = top.raw('operating_range_rad_s', default=None)
    if op is None:
        return None
    vals = [_as_float(x) for x in op] if isinstance(op, list) and len(op) == 2 else [None]
    if None in vals or not 0 < vals[0] < vals[1] <= MAX_MESH_FREQUENCY_RAD_S:
        _fail(top.loc('operating_range_rad_s'),
              f'= {show(op)}: expected [min, max] mesh frequencies in rad/s, finite, with '
              f'0 < min < max <= {MAX_MESH_FREQUENCY_RAD_S:g} (the zone map\'s range)')
    return vals[0], vals[1]


def _check_connected(model: GearModel, source: str):
    """Every DOF must be coupled to the rest by a shaft or a mesh (else an undefined mode)."""
    n = model.ndof
    adj = np.eye(n, dtype=bool)
    for s in model.shafts:
        if len(s.dofs) == 2:
            adj[s.dofs[0], s.dofs[1]] = adj[s.dofs[1], s.dofs[0]] = True
    for m in model.meshes:
        d = list(m.dofs)
        adj[np.ix_(d, d)] = True
    from scipy.sparse.csgraph import connected_components
    count, label = connected_components(adj, directed=False)
    if count > 1:
        groups = [[model.dof_names[i] for i in range(n) if label[i] == g] for g in range(count)]
        lonely = min(groups, key=len)
        _fail(f'{source}: shafts/meshes', f'DOFs {show(lonely)} are not connected to the '
                                          'rest of the model by any shaft or mesh')
