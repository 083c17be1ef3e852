"""Rigid couplings: shafts with ``rigid: true`` merge the DOFs they join into one.

A very stiff shaft (1e17 N m/rad, a common way to model a rigid coupling) makes a model whose
modes double precision cannot resolve; a rigid shaft instead locks its two DOFs together: they
become one DOF named ``'A+B'`` whose inertia is the sum, meshes and shafts on either act on it,
static loads add and an explicit damping matrix is condensed (``T^T C T``).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .fields import fail

__all__ = ['RigidLink', 'merge_rigid']


@dataclass(frozen=True)
class RigidLink:
    """A rigid shaft of the model file: the two DOF indices it locks and its key path.

    Parameters
    ----------
    dofs : tuple of int, shape (2,)
        The DOFs it locks together.
    where : str
        ``file: shafts[i]``, for messages.
    """

    dofs: tuple
    where: str


def _groups(n: int, links: list) -> np.ndarray:
    """New DOF index of each old DOF: the DOFs joined by rigid links share one (union-find)."""
    parent = list(range(n))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i
    for link in links:
        a, b = (root(i) for i in link.dofs)
        parent[max(a, b)] = min(a, b)
    roots = [root(i) for i in range(n)]
    order = sorted(set(roots))
    return np.array([order.index(r) for r in roots])


def merge_rigid(names: list, inertia, shafts: list, shaft_where: list, meshes: list,
                mesh_where: list, load, cmat, links: list) -> tuple:
    """Merge the DOFs joined by rigid links.

    Parameters
    ----------
    names : list of str, shape (N,)
        DOF names.
    inertia : array_like, shape (N,), kg m^2
        DOF inertias.
    shafts : list of Shaft
        The elastic shafts (old DOF indices); ``shaft_where`` their key paths.
    shaft_where : list of str
    meshes : list of Mesh
        The meshes (old DOF indices); ``mesh_where`` their key paths.
    mesh_where : list of str
    load : ndarray, shape (N,), N m
        Static load per DOF.
    cmat : ndarray or None, shape (N, N), N m s/rad
        Explicit damping matrix, if any.
    links : list of RigidLink
        The rigid shafts.

    Returns
    -------
    tuple
        ``(names, inertia, shafts, meshes, load, cmat, first)`` in the merged DOFs;
        ``first[j]`` is the index of the first old DOF merged into new DOF j.
    """
    n = len(names)
    new = _groups(n, links)
    m = int(new.max()) + 1
    t = _group_matrix(new, m)
    merged = ['+'.join(nm for i, nm in enumerate(names) if new[i] == j) for j in range(m)]
    out_shafts = []
    for s, where in zip(shafts, shaft_where):
        dofs = tuple(int(new[i]) for i in s.dofs)
        if len(dofs) == 2 and dofs[0] == dofs[1]:
            fail(where, f'joins {names[s.dofs[0]]} and {names[s.dofs[1]]}, which rigid shafts '
                        'lock together (an elastic shaft parallel to a rigid one)')
        out_shafts.append(replace(s, dofs=dofs))
    out_meshes = []
    for mesh, where in zip(meshes, mesh_where):
        out_meshes.append(_merged_mesh(mesh, new, m, where, fail))
    c = None if cmat is None else t.T @ cmat @ t
    first = [int(np.argmax(new == j)) for j in range(m)]
    return (merged, t.T @ np.asarray(inertia, dtype=float), out_shafts, out_meshes,
            t.T @ np.asarray(load, dtype=float), c, first)


def _merged_mesh(mesh, new: np.ndarray, m: int, where: str, fail):
    """``mesh`` on the merged DOFs (a coupling vector's entries on one group add up)."""
    if mesh.coupling is not None:
        g = mesh.direction(len(new)) @ _group_matrix(new, m)
        if not np.any(g):
            fail(where, 'the coupling vanishes on DOFs that rigid shafts lock together')
        sd = None if mesh.speed_dof is None else int(new[mesh.speed_dof])
        return replace(mesh, coupling=tuple((int(j), float(g[j])) for j in np.nonzero(g)[0]),
                       speed_dof=sd)
    w, p = int(new[mesh.wheel.dof]), int(new[mesh.pinion.dof])
    if w == p:
        fail(where, 'wheel and pinion sit on DOFs that rigid shafts lock together')
    return replace(mesh, wheel=replace(mesh.wheel, dof=w), pinion=replace(mesh.pinion, dof=p))


def _group_matrix(new: np.ndarray, m: int) -> np.ndarray:
    """T (N, m) with T[i, new[i]] = 1: old DOFs to merged ones."""
    t = np.zeros((len(new), m))
    t[np.arange(len(new)), new] = 1.0
    return t
