"""ISO 6336-1:2006 method B tooth stiffness: single stiffness c' and mesh stiffness c_gamma_alpha.

Clause 9 of ISO 6336-1 (stiffness values in N/(mm um), per mm of face width; the equation
numbers of the standard are not repeated here because they differ between editions):

    q'        = C1 + C2/z_n1 + C3/z_n2 + C4 x1 + C5 x1/z_n1 + C6 x2 + C7 x2/z_n2
                + C8 x1^2 + C9 x2^2
    c'_th     = 1 / q'
    c'        = c'_th C_M C_R C_B cos(beta)           (Ft KA / b >= 100 N/mm)
    c'        = c'_th C_M C_R C_B cos(beta) (Ft KA / b) / 100   (below)
    c_gamma_a = c' (0.75 eps_alpha + 0.25)
    c_gamma_b = 0.85 c_gamma_a                    (for the face load factor K_H_beta)

with C_M = 0.8, the gear blank factor C_R = 1 + ln(b_s / b) / (5 exp(s_R / (5 m_n))) (1 for
solid discs) and the basic rack factor C_B = [1 + 0.5 (1.2 - h_fP / m_n)]
[1 - 0.02 (20 deg - alpha_Pn)] averaged over the two gears when their racks differ.
z_n are the virtual teeth counts (z / cos^3 beta; spur gears: z_n = z). The values hold for
steel/steel; other materials scale c' by E / E_st (E = 2 E1 E2 / (E1 + E2), E_st = 206 GPa).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GearDataError
from .geometry import PairGeometry

__all__ = ['IsoStiffness', 'iso_stiffness', 'blank_factor', 'Q_COEFFS', 'C_M', 'E_STEEL_PA']

# ISO 6336-1:2006 clause 9.3: coefficients C1..C9 of q'
Q_COEFFS = (0.04723, 0.15551, 0.25791, -0.00635, -0.11654, -0.00193, -0.24188, 0.00529, 0.00182)
C_M = 0.8
E_STEEL_PA = 206.0e9        # method B values are for steel/steel


@dataclass(frozen=True)
class IsoStiffness:
    """ISO 6336-1 method B values of a pair at one load, N/(mm um) per mm of face width.

    Made by :func:`iso_stiffness`.

    Parameters
    ----------
    q_prime_mm_um_per_N : float, mm um/N
        Minimum flexibility q' of a tooth pair (the C1..C9 polynomial).
    c_th_N_per_mm_um : float, N/(mm um)
        Theoretical single stiffness c'_th = 1 / q'.
    c_R : float, dimensionless
        Gear blank factor C_R, the mean of the two gears' (1 for solid discs).
    c_B : float, dimensionless
        Basic rack factor C_B, the mean of the two gears'.
    low_load_factor : float, dimensionless
        (Ft KA / b) / 100 when the load is below 100 N/mm, else 1.
    single_N_per_mm_um : float, N/(mm um)
        Single stiffness c'.
    mesh_N_per_mm_um : float, N/(mm um)
        Mesh stiffness c_gamma_alpha = c' (0.75 eps_alpha + 0.25).
    load_per_width_N_per_mm : float, N/mm
        Ft KA / b, the line load the low-load correction is based on.
    """

    q_prime_mm_um_per_N: float
    c_th_N_per_mm_um: float
    c_R: float
    c_B: float
    low_load_factor: float             # (Ft KA / b) / 100 when below 100 N/mm, else 1
    single_N_per_mm_um: float          # c'
    mesh_N_per_mm_um: float            # c_gamma_alpha
    load_per_width_N_per_mm: float     # Ft KA / b

    @property
    def mesh_beta_N_per_mm_um(self) -> float:
        """c_gamma_beta = 0.85 c_gamma_alpha, the mesh stiffness ISO 6336-1 uses across the
        face width (face load factor); helical and spur alike."""
        return 0.85 * self.mesh_N_per_mm_um

    def summary(self) -> dict:
        """The values by their ISO 6336 symbols, for printing."""
        return {"q'": self.q_prime_mm_um_per_N, "c'_th": self.c_th_N_per_mm_um,
                'C_M': C_M, 'C_R': self.c_R, 'C_B': self.c_B,
                'low-load factor': self.low_load_factor, "c'": self.single_N_per_mm_um,
                'c_gamma_alpha': self.mesh_N_per_mm_um,
                'c_gamma_beta': self.mesh_beta_N_per_mm_um,
                'Ft KA / b [N/mm]': self.load_per_width_N_per_mm}


def blank_factor(rim_thickness_mm, web_thickness_mm, face_width_mm, module_mm) -> float:
    """C_R: 1 for a solid disc; b_s/b is limited to 0.2..1.2, s_R/m_n to >= 1."""
    if rim_thickness_mm is None or web_thickness_mm is None:
        return 1.0
    bs_b = float(np.clip(web_thickness_mm / face_width_mm, 0.2, 1.2))
    sr_m = max(rim_thickness_mm / module_mm, 1.0)
    return float(1.0 + np.log(bs_b) / (5.0 * np.exp(sr_m / 5.0)))


def iso_stiffness(geo: PairGeometry, pinion_torque_N_m: float, application_factor: float = 1.0,
                  virtual_teeth: tuple | None = None, helix_angle_rad: float | None = None
                  ) -> IsoStiffness:
    """c' and c_gamma_alpha for the pair at a pinion torque (N m) and application factor K_A.

    The face width is the common (smaller) one; C_R is the mean of the two gears' factors.

    Parameters
    ----------
    geo : PairGeometry
        Geometry of the spur pair (:func:`pair_geometry`).
    pinion_torque_N_m : float, N m
        Torque on the pinion, finite and non-negative.
    application_factor : float, dimensionless, default 1
        Application factor K_A (at least 1) that multiplies the tangential load.
    virtual_teeth : (float, float) or None
        z_n of pinion and wheel (helical pairs; None: the teeth of ``geo``).
    helix_angle_rad : float or None, rad
        beta in c' (helical pairs given by their transverse section; None: the pair's).

    Returns
    -------
    IsoStiffness
        q', c'_th, C_R, C_B, the low-load factor, c' and c_gamma_alpha [N/(mm um)].
    """
    pair = geo.pair
    p, w = pair.pinion, pair.wheel
    if not pinion_torque_N_m >= 0 or not np.isfinite(pinion_torque_N_m):
        raise GearDataError(f'pinion torque {pinion_torque_N_m!r} N m: must be a finite, '
                            'non-negative number')
    if not (np.isfinite(application_factor) and application_factor >= 1.0):
        raise GearDataError(f'application_factor = {application_factor!r}: K_A is at least 1')
    x1, x2 = p.profile_shift, w.profile_shift
    zn1, zn2 = (float(p.teeth), float(w.teeth)) if virtual_teeth is None else virtual_teeth
    c = Q_COEFFS
    q = (c[0] + c[1] / zn1 + c[2] / zn2 + c[3] * x1 + c[4] * x1 / zn1 + c[5] * x2
         + c[6] * x2 / zn2 + c[7] * x1**2 + c[8] * x2**2)
    c_th = 1.0 / q
    b = pair.face_width_mm
    m = pair.module_mm
    c_r = 0.5 * (blank_factor(p.rim_thickness_mm, p.web_thickness_mm, b, m)
                 + blank_factor(w.rim_thickness_mm, w.web_thickness_mm, b, m))
    alpha_deg = pair.pressure_angle_deg
    c_b = float(np.mean([(1 + 0.5 * (1.2 - g.dedendum_coefficient))
                         * (1 - 0.02 * (20.0 - alpha_deg)) for g in (p, w)]))
    ft = 2000.0 * pinion_torque_N_m / (2.0 * geo.pitch_radius_mm[0])     # N (d in mm)
    load = ft * application_factor / b
    low = min(load / 100.0, 1.0)
    # other materials than steel/steel: c' scales with E / E_st, E = 2 E1 E2 / (E1 + E2)
    e_pair = 2 * p.youngs_modulus_Pa * w.youngs_modulus_Pa / (p.youngs_modulus_Pa
                                                               + w.youngs_modulus_Pa)
    beta = np.deg2rad(pair.helix_angle_deg) if helix_angle_rad is None else helix_angle_rad
    single = (c_th * C_M * c_r * c_b * np.cos(beta) * low
              * e_pair / E_STEEL_PA)
    mesh = single * (0.75 * geo.contact_ratio + 0.25)
    return IsoStiffness(float(q), float(c_th), float(c_r), c_b, float(low), float(single),
                        float(mesh), float(load))
