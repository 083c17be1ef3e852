"""Torsional gear-stage models: inertias, shafts, meshes with periodic stiffness, damping, load.

The dataclasses a model file is loaded into (:mod:`.loader` validates the file); units are part
of the field names.

Mesh convention (paper Section 3.5): the deflection along the line of action is
``delta = rb_pinion q_pinion - rb_wheel q_wheel`` (base radii in m, rotations in rad), so the mesh
adds ``c(theta + phase) g g^T`` to the stiffness with ``g = rb_p e_p - rb_w e_w``. A mesh may
instead give its coupling vector g directly (``delta = sum_i g_i q_i``): a periodic spring on one
DOF against ground (the Mathieu and Meissner oscillators) or between any DOFs. All meshes of a
model share the mesh period (phase offsets allowed); the mesh frequency Omega (rad/s) is the
wheel's tooth count times its shaft speed.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from ..core.system import PeriodicSystem
from ..errors import ModelError
from ..gears.stiffness import FourierStiffness, LoadDependentStiffness, MeshStiffness
from ..units import TWO_PI

if TYPE_CHECKING:
    from ..gears.gear_stiffness import GearStiffnessReport

__all__ = ['Gear', 'Mesh', 'Shaft', 'GearModel', 'model_hash']


@dataclass(frozen=True)
class Gear:
    """One gear of a mesh: the DOF it turns with, its teeth and its base radius.

    Parameters
    ----------
    dof : int
        Index of the model DOF (inertia) the gear sits on.
    teeth : int
        Number of teeth z.
    base_radius_m : float, m
        Base circle radius r_b.
    """

    dof: int
    teeth: int
    base_radius_m: float


@dataclass(frozen=True)
class Mesh:
    """A gear mesh: wheel, pinion and the periodic mesh stiffness along the line of action.

    Parameters
    ----------
    name : str
        Name of the mesh, for messages and plots.
    wheel : Gear
        The wheel (gear 2); its teeth and shaft speed give the mesh frequency.
    pinion : Gear
        The pinion (gear 1).
    stiffness : MeshStiffness
        Mesh stiffness c(theta) [N/m] over one mesh period.
    phase_rad : float, rad, default 0
        Phase offset: the mesh stiffness is c(theta + phase_rad).
    gear_report : GearStiffnessReport or None, default None
        What the stiffness was computed from, when the model gives gear data (None: given
        directly).
    face_width_m : float or None, m, default None
        Face width in contact, when the model gives one.
    coupling : tuple of (int, float) or None, default None
        The coupling vector as (DOF index, g_i) pairs, delta = sum_i g_i q_i, instead of a
        wheel and a pinion (which are then None).
    teeth : int, default 1
        With ``coupling``: the mesh frequency Omega per unit speed of the measured shaft (the
        two-gear form takes the wheel's teeth).
    stage : str, default ''
        The gear stage the mesh belongs to: the meshes of a stage share its mesh frequency;
        a drivetrain has several stages (:meth:`GearModel.stage_model`).
    speed_dof : int or None, default None
        With ``coupling``: the DOF whose speed times ``teeth`` is Omega (a planetary stage's
        carrier, the ring fixed), for the drivetrain's kinematics.
    """

    name: str
    wheel: Gear | None
    pinion: Gear | None
    stiffness: MeshStiffness
    phase_rad: float = 0.0
    gear_report: GearStiffnessReport | None = field(default=None, compare=False, repr=False)
    face_width_m: float | None = None
    coupling: tuple | None = None
    teeth: int = 1
    stage: str = ''
    speed_dof: int | None = None

    @property
    def mesh_teeth(self) -> int:
        """Omega over the measured shaft's speed: the wheel's teeth, or :attr:`teeth`."""
        return self.wheel.teeth if self.wheel is not None else self.teeth

    @property
    def dofs(self) -> tuple:
        """The DOF indices the mesh acts on."""
        if self.coupling is not None:
            return tuple(d for d, _ in self.coupling)
        return (self.pinion.dof, self.wheel.dof)

    @property
    def load_dependent(self) -> bool:
        """True when the stiffness has tables at several torques."""
        return isinstance(self.stiffness, LoadDependentStiffness) and len(
            self.stiffness.tables) > 1

    def direction(self, ndof: int) -> np.ndarray:
        """g with delta = g . q (Section 3.5)."""
        g = np.zeros(ndof)
        if self.coupling is not None:
            for dof, gi in self.coupling:
                g[dof] += gi
            return g
        g[self.pinion.dof] += self.pinion.base_radius_m
        g[self.wheel.dof] -= self.wheel.base_radius_m
        return g

    def fourier(self, kmax: int) -> np.ndarray:
        """c_k of c(theta + phase): c_k exp(i k phase)."""
        k = np.arange(-kmax, kmax + 1)
        return self.stiffness.fourier(kmax) * np.exp(1j * k * self.phase_rad)

    def evaluate(self, theta_rad) -> np.ndarray:
        """c(theta + phase) [N/m] at mesh positions ``theta_rad``."""
        return self.stiffness.evaluate(np.asarray(theta_rad) + self.phase_rad)


@dataclass(frozen=True)
class Shaft:
    """A torsional shaft between two DOFs, or from one DOF to ground.

    Parameters
    ----------
    name : str
        Name of the shaft, for messages.
    dofs : tuple of int, shape (2,) or (1,)
        The DOF indices it joins, ``(i, j)``, or ``(i,)`` for a shaft to ground.
    stiffness_N_m_per_rad : float, N m/rad
        Torsional stiffness.
    """

    name: str
    dofs: tuple  # (i, j) or (i,) for a shaft to ground
    stiffness_N_m_per_rad: float


@dataclass(eq=False)
class GearModel:
    """A torsional gear-stage model: N inertias joined by shafts and periodic gear meshes.

    Made by :func:`load_model` or :func:`model_from_dict`; :meth:`system` gives the periodic
    system the analysis works on.

    Parameters
    ----------
    name : str
        Name of the model.
    dof_names : list of str, shape (N,)
        Names of the DOFs (inertias).
    inertia_kg_m2 : ndarray, shape (N,), kg m^2
        Mass moment of inertia of each DOF.
    shafts : list of Shaft
        The shafts.
    meshes : list of Mesh
        The gear meshes, sharing one mesh period.
    damping_kind : {'stiffness_proportional', 'rayleigh', 'matrix'}
        How the damping matrix is formed.
    damping_params : dict of str to float
        ``beta_s`` [s] (stiffness proportional, Rayleigh) and ``alpha_per_s`` [1/s] (Rayleigh).
    load_N_m : ndarray, shape (N,), N m
        Static torque on each DOF.
    nominal_mesh_frequency_rad_s : float or None, rad/s, default None
        Nominal mesh frequency Omega, if the model gives one.
    operating_range_rad_s : tuple of float or None, shape (2,), rad/s, default None
        (min, max) mesh frequency of the operating range, if given.
    source : str, default '<memory>'
        Where the model came from (file name), for messages.
    hash : str, default ''
        Content hash of the dynamics (:func:`model_hash`, 16 hex digits); the loader sets it.
    _damping_matrix : ndarray or None, shape (N, N), N m s/rad, default None
        The explicit damping matrix when ``damping_kind`` is 'matrix' (None otherwise).
    input_speed : tuple or None, default None
        A drivetrain's input shaft: (DOF index, nominal speed [rad/s], (min, max) [rad/s]);
        its speed drives every stage (:meth:`stage_model`, :meth:`stage_ratio`).
    """

    name: str
    dof_names: list
    inertia_kg_m2: np.ndarray
    shafts: list
    meshes: list
    damping_kind: str
    damping_params: dict
    load_N_m: np.ndarray
    nominal_mesh_frequency_rad_s: float | None = None
    operating_range_rad_s: tuple | None = None
    source: str = '<memory>'
    hash: str = ''
    _damping_matrix: np.ndarray | None = field(default=None, repr=False)
    #: the drivetrain's input shaft: (DOF index, nominal speed rad/s, (min, max) rad/s) or None
    input_speed: tuple | None = None

    @property
    def ndof(self) -> int:
        """Number of DOFs N."""
        return len(self.dof_names)

    def mass_matrix(self) -> np.ndarray:
        """Diagonal inertia matrix M [kg m^2], shape (N, N)."""
        return np.diag(self.inertia_kg_m2)

    def shaft_stiffness(self) -> np.ndarray:
        """Stiffness of the shafts alone [N m/rad], shape (N, N)."""
        k = np.zeros((self.ndof, self.ndof))
        for s in self.shafts:
            g = np.zeros(self.ndof)
            g[s.dofs[0]] = 1.0
            if len(s.dofs) == 2:
                g[s.dofs[1]] = -1.0
            k += s.stiffness_N_m_per_rad * np.outer(g, g)
        return k

    def stiffness_harmonics(self, kmax: int) -> np.ndarray:
        """K_k (Eq. 5, 10), k = -kmax..kmax: shafts in K_0, each mesh c_k g g^T."""
        out = np.zeros((2 * kmax + 1, self.ndof, self.ndof), dtype=complex)
        out[kmax] += self.shaft_stiffness()
        for m in self.meshes:
            g = m.direction(self.ndof)
            out += m.fourier(kmax)[:, None, None] * np.outer(g, g)[None]
        return out

    def stiffness_at(self, theta_rad) -> np.ndarray:
        """Unexpanded K(theta), shape (T, N, N), for time integration."""
        th = np.atleast_1d(np.asarray(theta_rad, dtype=float))
        out = np.broadcast_to(self.shaft_stiffness(), (th.size, self.ndof, self.ndof)).copy()
        for m in self.meshes:
            g = m.direction(self.ndof)
            out += m.evaluate(th)[:, None, None] * np.outer(g, g)[None]
        return out

    def damping_matrix(self) -> np.ndarray:
        """Damping matrix C [N m s/rad], shape (N, N): explicit, or beta K_mean (+ alpha M)."""
        if self.damping_kind == 'matrix':
            return self._damping_matrix
        k_mean = self.stiffness_harmonics(0)[0].real
        c = self.damping_params.get('beta_s', 0.0) * k_mean
        if self.damping_kind == 'rayleigh':
            c = c + self.damping_params.get('alpha_per_s', 0.0) * self.mass_matrix()
        return c

    def jumps_rad(self) -> np.ndarray:
        """Mesh positions in [0, 2 pi) where some mesh stiffness jumps (phases included)."""
        j = [np.mod(m.stiffness.jumps_rad - m.phase_rad, TWO_PI) for m in self.meshes]
        return np.unique(np.concatenate(j)) if j else np.empty(0)

    def system(self) -> PeriodicSystem:
        """The periodic system M q'' + C q' + K(theta) q = load of this model.

        Raises
        ------
        ModelError
            The model has several stages (their meshes do not share one mesh period):
            analyse one at a time, :meth:`stage_model`.
        """
        if len(self.stages) > 1:
            raise ModelError(f'{self.source}: a drivetrain of stages '
                             f'{", ".join(self.stages)} with their own mesh frequencies: '
                             'analyse one stage at a time (stage_model; gear-modal zones '
                             '--stage NAME)')
        return PeriodicSystem(
            mass=self.mass_matrix(), damping=self.damping_matrix(),
            harmonics=self.stiffness_harmonics, stiffness_at=self.stiffness_at,
            jumps_rad=self.jumps_rad(),
            piecewise_constant=all(m.stiffness.piecewise_constant for m in self.meshes),
            load=self.load_N_m,
            mesh_factors=lambda kmax: [(m.direction(self.ndof), m.fourier(kmax))
                                       for m in self.meshes],
            mesh_names=tuple(m.name for m in self.meshes))

    @property
    def mesh_teeth(self) -> int:
        """Omega over the measured shaft's speed (the first mesh's wheel teeth)."""
        return self.meshes[0].mesh_teeth

    @property
    def stages(self) -> list[str]:
        """The gear stages of the meshes, in file order ([''] for a one-stage model)."""
        return list(dict.fromkeys(m.stage for m in self.meshes))

    @property
    def is_drivetrain(self) -> bool:
        """Several stages with their own mesh frequencies (analysed per stage)."""
        return len(self.stages) > 1

    @property
    def omega_per_speed(self) -> float:
        """The monitor's Omega per unit speed of the measured shaft: the first mesh's wheel
        teeth (:attr:`mesh_teeth`); for a drivetrain with an ``input``, the first stage's
        mesh frequency per unit input speed (the drivetrain is monitored in the first stage's
        Omega, every stage at its own multiple of it: :meth:`stage_scales`)."""
        if self.is_drivetrain and self.input_speed is not None:
            return self.stage_ratio(self.stages[0], self.input_speed[0])
        return float(self.mesh_teeth)

    def stage_scales(self) -> dict[str, float]:
        """Each stage's mesh frequency per unit of the first stage's ({'': 1.0} for one
        stage): Omega_s = scale_s Omega_1, from the rigid-body kinematics."""
        if not self.is_drivetrain:
            return {self.stages[0]: 1.0}
        ref = self.meshes[0].wheel.dof if self.meshes[0].wheel is not None else \
            self.meshes[0].speed_dof
        r0 = self.stage_ratio(self.stages[0], ref)
        return {st: self.stage_ratio(st, ref) / r0 for st in self.stages}

    def stage_model(self, stage: str) -> 'GearModel':
        """The per-stage analysis of a drivetrain: the meshes of ``stage`` periodic at its
        own mesh frequency, every other stage's meshes at their mean stiffness. Exact when
        only this stage varies; a model of one stage is its own stage model.

        Raises
        ------
        ModelError
            No such stage.
        """
        if stage not in self.stages:
            raise ModelError(f'{self.source}: no stage {stage!r}; stages: '
                             + ', '.join(repr(x) for x in self.stages))
        if len(self.stages) == 1:
            return self
        mine = [m for m in self.meshes if m.stage == stage]
        # the other stages' meshes: constant springs at their mean, in this stage's model
        rest = [replace(m, stage=stage, stiffness=FourierStiffness(
                    float(m.stiffness.fourier(0)[0].real), np.zeros(0, complex)))
                for m in self.meshes if m.stage != stage]
        nominal = op = None
        if self.input_speed is not None:            # the stage's Omega from the input's
            dof, w0, (lo, hi) = self.input_speed
            r = self.stage_ratio(stage, dof)
            nominal, op = r * w0, (r * lo, r * hi)
        out = replace(self, name=f'{self.name}: {stage}', meshes=mine + rest,
                      nominal_mesh_frequency_rad_s=nominal, operating_range_rad_s=op)
        out.hash = model_hash(out)
        return out

    def rigid_speeds(self) -> np.ndarray:
        """The rigid-body motion's speed of every DOF (the kinematics: no mesh deflects, no
        shaft twists), scaled to a largest |speed| of 1, shape (N,).

        Raises
        ------
        ModelError
            The shafts and meshes do not allow exactly one rigid-body motion.
        """
        from scipy.linalg import null_space
        rows = [m.direction(self.ndof) for m in self.meshes]
        for sh in self.shafts:
            g = np.zeros(self.ndof)
            g[sh.dofs[0]] = 1.0
            if len(sh.dofs) == 2:
                g[sh.dofs[1]] = -1.0
            rows.append(g)
        ns = null_space(np.array(rows)) if rows else np.eye(self.ndof)
        if ns.shape[1] != 1:
            raise ModelError(f'{self.source}: {ns.shape[1]} rigid-body motions (shafts and '
                             'meshes must leave exactly one for the stage kinematics)')
        v = ns[:, 0]
        return v / v[np.argmax(np.abs(v))]

    def stage_ratio(self, stage: str, dof: int) -> float:
        """The stage's mesh frequency per unit speed of DOF ``dof`` (from
        :meth:`rigid_speeds`): teeth x the reference gear's speed (the stage's first mesh's
        wheel, or its ``speed_dof``)."""
        m = next((m for m in self.meshes if m.stage == stage), None)
        if m is None:
            raise ModelError(f'{self.source}: no stage {stage!r}')
        ref = m.wheel.dof if m.wheel is not None else m.speed_dof
        if ref is None:
            raise ModelError(f'{self.source}: stage {stage!r}: mesh {m.name!r} gives no '
                             'speed_dof (the DOF whose speed times teeth is Omega)')
        v = self.rigid_speeds()
        if abs(v[dof]) < 1e-12:
            raise ModelError(f'{self.source}: {self.dof_names[dof]} does not turn in the '
                             'rigid-body motion')
        return float(m.mesh_teeth * abs(v[ref] / v[dof]))

    @property
    def load_dependent(self) -> bool:
        """True when some mesh has stiffness tables at several torques."""
        return any(m.load_dependent for m in self.meshes)

    @property
    def pinion_torque_N_m(self) -> float | None:
        """Torque at which the first load-dependent mesh is evaluated (None: no tables)."""
        for m in self.meshes:
            if m.load_dependent:
                return m.stiffness.torque_N_m
        return None

    def with_torque(self, pinion_torque_N_m: float) -> 'GearModel':
        """The model with its stiffness tables evaluated at a new pinion torque [N m].

        The torque is that of the first load-dependent mesh; the other load-dependent meshes
        move in proportion to their design torques (one load path through the drivetrain).
        """
        ref = self.pinion_torque_N_m
        if ref is None:
            raise ModelError(f'{self.source}: no mesh has load-dependent stiffness tables')
        scale = pinion_torque_N_m / ref if ref else 1.0
        meshes = [replace(m, stiffness=m.stiffness.at(m.stiffness.torque_N_m * scale))
                  if m.load_dependent else m for m in self.meshes]
        out = replace(self, meshes=meshes)
        out.hash = model_hash(out)
        return out


def model_hash(model: GearModel) -> str:
    """Short content hash of the numbers that define the dynamics.

    Parameters
    ----------
    model : GearModel
        The model to hash (its name and source do not enter).

    Returns
    -------
    str
        The first 16 hex digits of a SHA-256 of inertias, shafts, meshes, damping and load.
    """
    parts = {
        'inertia': model.inertia_kg_m2.tolist(),
        'shafts': [(s.dofs, s.stiffness_N_m_per_rad) for s in model.shafts],
        'meshes': [_mesh_key(m) for m in model.meshes],
        'damping': np.round(model.damping_matrix(), 12).tolist(),
        'load': model.load_N_m.tolist(),
    }
    text = json.dumps(parts, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _mesh_key(m: Mesh) -> tuple:
    """What of a mesh enters :func:`model_hash` (the two-gear form as before couplings)."""
    if m.coupling is None:
        head = (m.wheel.dof, m.wheel.teeth, m.wheel.base_radius_m, m.pinion.dof,
                m.pinion.teeth, m.pinion.base_radius_m)
    else:
        head = ('coupling', [list(c) for c in m.coupling], m.teeth)
    # a stage name only where there is one: one-stage models keep their hashes (zone caches)
    stage = (m.stage,) if m.stage else ()
    return head + stage + (m.phase_rad, [[c.real, c.imag] for c in m.stiffness.fourier(64)])
