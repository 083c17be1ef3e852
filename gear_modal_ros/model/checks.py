"""Numerical checks of a built model: finite matrices and scales double precision resolves.

Every field of a model can be valid on its own while the model as a whole is not computable:

- products overflow (a stiffness of 1e308 N/(mm um) times the face width, beta times K);
- an inertia 1e-300 beside one of 10 kg m^2 makes the projected mass matrix singular;
- a shaft of 1e17 N m/rad beside meshes of 1e8 N m/rad (a "rigid" coupling written as a very
  stiff shaft) puts an elastic mode below the rigid-body threshold, so the analysis reports it
  as a 0 Hz rigid mode.

:func:`check_inertias` and :func:`check_model` refuse such models with a
:class:`~gear_modal_ros.errors.ModelError` that names the key and says why.
"""
from __future__ import annotations

import numpy as np

from ..errors import SystemMatrixError
from .fields import fail

__all__ = ['check_inertias', 'check_model', 'structural_rigid_count', 'MAX_INERTIA_RATIO',
           'MAX_EIGEN_SPREAD', 'OMEGA_MAX_RAD_S', 'OMEGA_MIN_RAD_S']

MAX_INERTIA_RATIO = 1e12
"""Largest over smallest inertia: beyond, E^T M E loses all but 4 of 16 digits."""
MAX_EIGEN_SPREAD = 1e12
"""Largest over smallest elastic omega^2 (a spread of 1e6 in natural frequency)."""
OMEGA_MAX_RAD_S = 1e15
OMEGA_MIN_RAD_S = 1e-6


def check_inertias(names: list, inertia_kg_m2, source: str) -> None:
    """Refuse inertias whose spread makes the mass matrix numerically singular.

    Parameters
    ----------
    names : list of str
        DOF names, in the order of the model file's ``dofs``.
    inertia_kg_m2 : array_like, kg m^2
        The inertias (finite, positive).
    source : str
        Name of the model file, for messages.
    """
    j = np.asarray(inertia_kg_m2, dtype=float)
    lo, hi = int(np.argmin(j)), int(np.argmax(j))
    if j[lo] * MAX_INERTIA_RATIO < j[hi]:
        fail(f'{source}: dofs[{lo}].inertia_kg_m2',
             f'= {j[lo]:g} is {j[hi] / j[lo]:.3g} times smaller than the largest inertia '
             f'({names[hi]}, {j[hi]:g} kg m^2): beyond a ratio of {MAX_INERTIA_RATIO:g} the '
             'mass matrix is numerically singular in double precision')


def check_model(model, source: str, coupling_where: list, dof_where: list | None = None
                ) -> None:
    """Refuse a built model that overflows or whose modes double precision cannot resolve.

    Parameters
    ----------
    model : GearModel
        The model as built by the loader.
    source : str
        Name of the model file, for messages.
    coupling_where : list of str
        Key path of each of ``model.shafts`` then each of ``model.meshes``
        (``'m.yaml: shafts[0].stiffness_N_m_per_rad'``), for messages.
    dof_where : list of str or None, default None
        Key path of each DOF's inertia (``'m.yaml: dofs[2].inertia_kg_m2'``; None: by name).
    """
    dof_where = dof_where or [f'{source}: dofs ({nm})' for nm in model.dof_names]
    _check_finite(model, source, coupling_where)
    _check_resolvable(model, source, coupling_where, dof_where)


def _terms(model) -> list:
    """(direction g, stiffness k) of each shaft then each mesh (mean): K_0 = sum k g g^T."""
    out = []
    for s in model.shafts:
        g = np.zeros(model.ndof)
        g[s.dofs[0]] = 1.0
        if len(s.dofs) == 2:
            g[s.dofs[1]] = -1.0
        out.append((g, s.stiffness_N_m_per_rad))
    for m in model.meshes:
        out.append((m.direction(model.ndof), m.stiffness.mean_N_per_m))
    return out


def _check_finite(model, source: str, coupling_where: list) -> None:
    """Every coupling, the stiffness harmonics, the damping and the load finite."""
    theta = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
    for (g, k), where, i in zip(_terms(model), coupling_where, range(len(coupling_where))):
        ok = np.isfinite(k) and np.isfinite(k * (g @ g))
        if i >= len(model.shafts):
            m = model.meshes[i - len(model.shafts)]
            ok = ok and np.all(np.isfinite(m.fourier(8))) and np.all(
                np.isfinite(m.evaluate(theta)))
        if not ok:
            fail(where, 'the stiffness is not finite: the numbers overflow (beyond 1.8e308) '
                        'when scaled to N/m or N m/rad')
    if not np.all(np.isfinite(model.stiffness_harmonics(8))):
        fail(f'{source}: shafts/meshes', 'the stiffness matrix overflows (its entries sum '
                                         'beyond 1.8e308)')
    if not np.all(np.isfinite(model.damping_matrix())):
        fail(f'{source}: damping', 'the damping matrix overflows (beyond 1.8e308)')
    if not np.all(np.isfinite(model.load_N_m)):
        fail(f'{source}: load_N_m', 'not finite')


def structural_rigid_count(model) -> int:
    """Rigid-body modes the connections allow: N - rank of the coupling directions.

    ``K_0 = sum k g g^T`` with every k > 0 vanishes exactly on the null space of the stacked
    directions g (normalised), whatever the magnitudes of k: this count does not depend on
    the precision the stiffness values are resolved with.
    """
    rows = [g / np.linalg.norm(g) for g, _ in _terms(model)]
    if not rows:
        return model.ndof
    return model.ndof - int(np.linalg.matrix_rank(np.array(rows), tol=1e-9))


def _check_resolvable(model, source: str, coupling_where: list, dof_where: list) -> None:
    """Natural frequencies in range, and no elastic mode lost in the rigid-body threshold."""
    d = 1.0 / np.sqrt(model.inertia_kg_m2)
    a = d[:, None] * model.stiffness_harmonics(0)[0].real * d[None, :]
    finite = bool(np.all(np.isfinite(a)))
    lam = np.linalg.eigvalsh(0.5 * (a + a.T)) if finite else np.array([np.inf])
    if lam[-1] > OMEGA_MAX_RAD_S ** 2:
        i = int(np.argmax(np.where(np.isfinite(np.diag(a)), np.diag(a), np.inf)))
        top = f'{np.sqrt(lam[-1]):.3g} rad/s' if np.isfinite(lam[-1]) else 'overflow'
        fail(dof_where[i], f'= {model.inertia_kg_m2[i]:g}: with the stiffness on this DOF the '
             f'natural frequencies exceed {OMEGA_MAX_RAD_S:g} rad/s ({top}): the inertia is '
             'too small or the stiffness too large')
    n_rigid = structural_rigid_count(model)
    elastic = lam[n_rigid:]
    lost = None
    if elastic.size and elastic[0] <= lam[-1] / MAX_EIGEN_SPREAD:
        lost = f'its omega^2 spread over more than {MAX_EIGEN_SPREAD:g}'
    else:
        try:
            # the rigid modes are those of the mean stiffness: any stage's model has them
            found = model.stage_model(model.stages[0]).system().elastic().n_rigid
        except SystemMatrixError as exc:
            fail(f'{source}: dofs', str(exc))
        if found > n_rigid:
            lost = (f'{found} rigid-body modes found where the shafts and meshes allow '
                    f'{n_rigid}: an elastic mode looks rigid')
    if lost:
        _fail_spread(model, coupling_where, lost)
    if elastic.size and elastic[0] < OMEGA_MIN_RAD_S ** 2:
        fail(f'{source}: shafts/meshes', f'the lowest natural frequency, '
             f'{np.sqrt(max(elastic[0], 0.0)):.3g} rad/s, is below {OMEGA_MIN_RAD_S:g} rad/s: '
             'the stiffnesses are too small for the inertias')


def _fail_spread(model, coupling_where: list, why: str):
    """Refuse naming the coupling farthest (in decades) from the others, against the other end.

    Couplings are compared by the size of their term in K_0 (k |g|^2, N m/rad)."""
    terms = _terms(model)
    size = np.array([max(k * (g @ g), 1e-300) for g, k in terms])
    logs = np.log10(size)
    hi, lo = int(np.argmax(size)), int(np.argmin(size))
    stiff_end = logs[hi] - np.median(logs) >= np.median(logs) - logs[lo]
    bad, other = (hi, lo) if stiff_end else (lo, hi)

    def label(i):
        if i < len(model.shafts):
            return f'{model.shafts[i].stiffness_N_m_per_rad:g} N m/rad'
        return f'mean {terms[i][1]:g} N/m'
    decades = abs(logs[hi] - logs[lo])
    ratio = f'{10.0 ** decades:.3g}' if decades < 300 else 'more than 1e+300'

    fix = ('; for a rigid coupling write rigid: true instead of a stiffness'
           if stiff_end and bad < len(model.shafts) else '')
    other_key = coupling_where[other].split(': ', 1)[-1].split('.')[0]
    fail(coupling_where[bad], f'= {label(bad)} is {ratio} times '
         f'{"as stiff as the softest" if stiff_end else "softer than the stiffest"} coupling '
         f'({other_key}, {label(other)}): double precision cannot resolve this model ({why})'
         f'{fix}')
