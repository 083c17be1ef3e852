"""Scalable test models: torsional chains with N inertias and M meshes sharing the mesh period.

``torsional_chain(n_inertias, n_meshes)`` builds inertias J_i joined by shafts, with M of the
joints replaced by gear meshes (rectangular single/double-contact stiffness, phase offsets
spread over the mesh period), damping C = beta K_mean. Used by the benchmarks to show how the
dense and incremental costs grow with the model size.
"""
from __future__ import annotations

import numpy as np

from .model import model_from_dict


def torsional_chain(n_inertias: int, n_meshes: int = 1, seed: int = 0):
    if n_inertias < 2 or not 1 <= n_meshes < n_inertias:
        raise ValueError('need n_inertias >= 2 and 1 <= n_meshes < n_inertias')
    rng = np.random.default_rng(seed)
    names = [f'J{i + 1}' for i in range(n_inertias)]
    dofs = [{'name': nm, 'inertia_kg_m2': float(rng.uniform(0.5, 5.0))} for nm in names]
    mesh_at = set(np.linspace(0, n_inertias - 2, n_meshes).round().astype(int).tolist())
    while len(mesh_at) < n_meshes:
        mesh_at.add(int(rng.integers(0, n_inertias - 1)))
    shafts, meshes = [], []
    for i in range(n_inertias - 1):
        if i in mesh_at:
            meshes.append({
                'name': f'mesh {len(meshes) + 1}',
                'wheel': {'dof': names[i], 'teeth': 60, 'base_radius_m': 0.2},
                'pinion': {'dof': names[i + 1], 'teeth': 60, 'base_radius_m': 0.2},
                'phase_rad': float(2 * np.pi * len(meshes) / max(n_meshes, 1)),
                'stiffness': {'kind': 'rectangular', 'contact_ratio': 1.6,
                              'high_N_per_m': 1.1e9, 'low_N_per_m': 0.9e9}})
        else:
            shafts.append({'between': [names[i], names[i + 1]],
                           'stiffness_N_m_per_rad': float(rng.uniform(2e7, 8e7))})
    data = {'name': f'chain N={n_inertias} M={n_meshes}', 'dofs': dofs, 'shafts': shafts,
            'meshes': meshes, 'damping': {'kind': 'stiffness_proportional', 'beta_s': 2e-6},
            'operating_range_rad_s': [100.0, 1500.0]}
    return model_from_dict(data, source=f'chain-{n_inertias}-{n_meshes}')
