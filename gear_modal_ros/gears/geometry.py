"""Spur gear pair geometry from gear data (ISO 21771 / ISO 53 basic rack).

Inputs are the usual gear data: teeth ``z``, normal module ``m`` [mm], pressure angle ``alpha``
[deg], profile shift coefficients ``x``, addendum/dedendum coefficients ``h_a*``, ``h_f*`` of
the basic rack, the working centre distance ``a'`` [mm], face widths and hub/bore radii.
Lengths are in mm throughout this module (gear data are given in mm); the model converts to m.

Only spur gears (helix angle 0) are handled, as in the paper; a helical pair is refused with a
clear error rather than computed wrongly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..errors import GearDataError

__all__ = ['GearData', 'GearPair', 'PairGeometry', 'pair_geometry', 'involute',
           'inverse_involute', 'form_radius_mm', 'MAX_TEETH', 'MAX_MODULE_MM']

MAX_TEETH = 10000
"""Most teeth of a gear (bounds the radii, so messages and products stay finite)."""
MAX_MODULE_MM = 1000.0
"""Largest module [mm]."""


def involute(alpha_rad):
    """inv(alpha) = tan(alpha) - alpha."""
    return np.tan(alpha_rad) - alpha_rad


def inverse_involute(value: float) -> float:
    """alpha in (0, pi/2) with inv(alpha) = value (value > 0)."""
    if not value > 0:
        raise GearDataError(f'inverse involute of {value!r}: needs a positive value')
    return float(brentq(lambda a: involute(a) - value, 1e-9, np.pi / 2 - 1e-9, xtol=1e-15))


@dataclass(frozen=True)
class GearData:
    """One gear of the pair (lengths in mm).

    ``rim_thickness_mm`` / ``web_thickness_mm`` describe a webbed blank for ISO 6336's C_R (None:
    solid disc); ``bore_radius_mm`` is the hub bore, used by the fillet-foundation term.

    Parameters
    ----------
    teeth : int
        Number of teeth z.
    face_width_mm : float, mm
        Face width b of this gear.
    profile_shift : float, dimensionless, default 0
        Profile shift coefficient x (shift in units of the module).
    addendum_coefficient : float, dimensionless, default 1
        Addendum h_a* of the basic rack, in units of the module.
    dedendum_coefficient : float, dimensionless, default 1.25
        Dedendum h_f* of the basic rack, in units of the module.
    root_radius_coefficient : float, dimensionless, default 0.38
        Tip radius rho_fP / m of the basic rack (the root fillet it cuts; ISO 53 profile A).
    bore_radius_mm : float or None, mm, default None
        Hub bore radius, used by the fillet-foundation term (None: that term is left out).
    rim_thickness_mm : float or None, mm, default None
        Rim thickness s_R of a webbed blank (None: solid disc).
    web_thickness_mm : float or None, mm, default None
        Web thickness b_s of a webbed blank (None: solid disc).
    youngs_modulus_Pa : float, Pa, default 206e9
        Young's modulus E.
    poisson_ratio : float, dimensionless, default 0.3
        Poisson's ratio nu.
    """

    teeth: int
    face_width_mm: float
    profile_shift: float = 0.0
    addendum_coefficient: float = 1.0
    dedendum_coefficient: float = 1.25
    root_radius_coefficient: float = 0.38     # rho_fP / m of the basic rack (ISO 53 A)
    bore_radius_mm: float | None = None
    rim_thickness_mm: float | None = None
    web_thickness_mm: float | None = None
    youngs_modulus_Pa: float = 206.0e9
    poisson_ratio: float = 0.3


@dataclass(frozen=True)
class GearPair:
    """A spur gear pair: ``pinion`` (gear 1, fewer teeth) and ``wheel`` (gear 2).

    ``centre_distance_mm`` None means the working centre distance that follows from the teeth
    and profile shifts (zero backlash).

    Parameters
    ----------
    pinion : GearData
        Gear 1, the one with fewer teeth.
    wheel : GearData
        Gear 2.
    module_mm : float, mm
        Normal module m.
    pressure_angle_deg : float, deg, default 20
        Pressure angle alpha of the basic rack, 10..35 deg.
    helix_angle_deg : float, deg, default 0
        Helix angle beta; only 0 (spur gears) is supported.
    centre_distance_mm : float or None, mm, default None
        Working centre distance a' (None: the zero-backlash one of the teeth and shifts).
    centre_distance_tol_mm : float, mm, default 0.05
        How far a given ``centre_distance_mm`` may lie from the zero-backlash one (backlash).
    """

    pinion: GearData
    wheel: GearData
    module_mm: float
    pressure_angle_deg: float = 20.0
    helix_angle_deg: float = 0.0
    centre_distance_mm: float | None = None
    centre_distance_tol_mm: float = 0.05

    @property
    def face_width_mm(self) -> float:
        """The common (smaller) face width: the width in contact."""
        return min(self.pinion.face_width_mm, self.wheel.face_width_mm)

    def geometry(self) -> 'PairGeometry':
        """The derived geometry, :func:`pair_geometry` of this pair."""
        return pair_geometry(self)


@dataclass(frozen=True)
class PairGeometry:
    """Derived geometry of a spur pair; index 0 = pinion, 1 = wheel; lengths in mm, angles in rad.

    Made by :func:`pair_geometry`; the path of contact runs from A (start of contact, the wheel
    tip on the pinion flank) to E along the line of action T1 T2.

    Parameters
    ----------
    pair : GearPair
        The gear data the geometry follows from.
    pitch_radius_mm : ndarray, shape (2,), mm
        Reference pitch radii r = m z / 2.
    base_radius_mm : ndarray, shape (2,), mm
        Base circle radii r_b = r cos(alpha).
    tip_radius_mm : ndarray, shape (2,), mm
        Tip radii r_a = r + m (h_a* + x).
    root_radius_mm : ndarray, shape (2,), mm
        Root radii r_f = r - m (h_f* - x).
    working_pitch_radius_mm : ndarray, shape (2,), mm
        Working pitch radii r_b / cos(alpha_w).
    centre_distance_mm : float, mm
        Working centre distance a' the pair runs at.
    reference_centre_distance_mm : float, mm
        Reference centre distance a = r_1 + r_2.
    working_pressure_angle_rad : float, rad
        Working pressure angle alpha_w.
    base_pitch_mm : float, mm
        Base pitch p_b = pi m cos(alpha).
    path_of_contact_mm : float, mm
        Length g_alpha of the path of contact A..E.
    t1_a_mm : float, mm
        Distance from the pinion's base tangent point T1 to A.
    line_of_action_mm : float, mm
        Length T1 T2 = a' sin(alpha_w) of the line of action between the tangent points.
    """

    pair: GearPair
    pitch_radius_mm: np.ndarray
    base_radius_mm: np.ndarray
    tip_radius_mm: np.ndarray
    root_radius_mm: np.ndarray
    working_pitch_radius_mm: np.ndarray
    centre_distance_mm: float
    reference_centre_distance_mm: float
    working_pressure_angle_rad: float
    base_pitch_mm: float
    path_of_contact_mm: float            # g_alpha, length of the path of contact A..E
    t1_a_mm: float                       # from the pinion's base tangent point T1 to A
    line_of_action_mm: float             # T1 T2 = a' sin(alpha_w)

    @property
    def contact_ratio(self) -> float:
        """Transverse contact ratio eps_alpha = g_alpha / p_b."""
        return self.path_of_contact_mm / self.base_pitch_mm

    def contact_radii_mm(self, s_mm):
        """Radii of the contact point on pinion and wheel at path position s (0 = point A)."""
        s = np.asarray(s_mm, dtype=float)
        d1 = self.t1_a_mm + s
        d2 = self.line_of_action_mm - d1
        return (np.hypot(self.base_radius_mm[0], d1), np.hypot(self.base_radius_mm[1], d2))

    def summary(self) -> dict:
        """The main values by name (diameters in mm, angles in deg), for printing."""
        deg = 180.0 / np.pi
        return {
            'pitch_diameter_mm': (2 * self.pitch_radius_mm).tolist(),
            'base_diameter_mm': (2 * self.base_radius_mm).tolist(),
            'tip_diameter_mm': (2 * self.tip_radius_mm).tolist(),
            'root_diameter_mm': (2 * self.root_radius_mm).tolist(),
            'working_pitch_diameter_mm': (2 * self.working_pitch_radius_mm).tolist(),
            'centre_distance_mm': self.centre_distance_mm,
            'working_pressure_angle_deg': self.working_pressure_angle_rad * deg,
            'base_pitch_mm': self.base_pitch_mm,
            'path_of_contact_mm': self.path_of_contact_mm,
            'contact_ratio': self.contact_ratio,
        }


def form_radius_mm(z, x, hf, rho, module_mm, alpha_rad):
    """Form circle radius [mm]: where the rack-generated root fillet meets the involute.

    The rack's flank-to-tip-fillet tangency point, at depth (h_f* - x - rho* (1 - sin alpha)) m
    below the rolling line, generates the lowest involute point on the line of action, at
    depth / sin(alpha) from the pitch point (ISO 21771 generating rack)."""
    z, x, hf, rho = (np.asarray(v, dtype=float) for v in (z, x, hf, rho))
    r = module_mm * z / 2
    depth = (hf - x - rho * (1 - np.sin(alpha_rad))) * module_mm
    t = r * np.sin(alpha_rad) - depth / np.sin(alpha_rad)   # from the base tangent point
    return np.hypot(r * np.cos(alpha_rad), np.maximum(t, 0.0))


def pair_geometry(pair: GearPair) -> PairGeometry:
    """Radii, working pressure angle, path of contact and contact ratio (ISO 21771).

    Raises :class:`GearDataError` for a helical pair, a centre distance that does not fit the
    teeth and profile shifts, a tip inside the base circle, no tip clearance, interference (the
    path of contact reaching past a base tangent point, or a tip meeting the root fillet below
    the form circle) or a contact ratio below 1. A given centre distance within the tolerance
    (backlash) is the one the pair runs at. Tips are not shortened (no ISO 21771 k m).

    Parameters
    ----------
    pair : GearPair
        The spur gear pair (lengths in mm).

    Returns
    -------
    PairGeometry
        The derived geometry (lengths in mm, angles in rad).
    """
    _check_pair_data(pair)
    p, w = pair.pinion, pair.wheel
    m = pair.module_mm
    alpha = np.deg2rad(pair.pressure_angle_deg)
    z = np.array([p.teeth, w.teeth], dtype=float)
    x = np.array([p.profile_shift, w.profile_shift])
    ha = np.array([p.addendum_coefficient, w.addendum_coefficient])
    hf = np.array([p.dedendum_coefficient, w.dedendum_coefficient])
    r = m * z / 2
    rb = r * np.cos(alpha)
    a0 = r.sum()
    a_w, alpha_w = _working_centre_distance(pair, z, x, alpha, a0)
    ra = r + m * (ha + x)
    rf = r - m * (hf - x)
    _check_radii(pair, ra, rb, rf, a_w)
    line = a_w * np.sin(alpha_w)
    reach = np.sqrt(ra**2 - rb**2)           # from each base tangent point to its tip point
    t1_a = _start_of_contact_mm(pair, z, x, hf, alpha, rb, line, reach)
    g_alpha = reach.sum() - line
    pb = np.pi * m * np.cos(alpha)
    _check_finite_geometry(pair, r, ra, rf, a_w, line, t1_a, g_alpha / pb)
    if g_alpha / pb < 1.0:
        raise GearDataError(f'transverse contact ratio {g_alpha / pb:.3f} < 1: the pair does '
                            'not mesh continuously (tips too short or centre distance too large)')
    return PairGeometry(pair, r, rb, ra, rf, rb / np.cos(alpha_w), float(a_w), float(a0),
                        float(alpha_w), float(pb), float(g_alpha), float(t1_a), float(line))


def _check_finite_geometry(pair: GearPair, *values) -> None:
    """Refuse gear data whose derived radii, distances or contact ratio are not finite."""
    if not all(np.all(np.isfinite(v)) for v in values):
        raise GearDataError(f'module_mm = {pair.module_mm:g} with {pair.pinion.teeth}/'
                            f'{pair.wheel.teeth} teeth: the geometry is not finite (numbers '
                            'out of range)')


def _check_pair_data(pair: GearPair) -> None:
    """Refuse pair and gear data outside the range the geometry is defined for."""
    if pair.helix_angle_deg != 0.0:
        raise GearDataError(f'helix_angle_deg = {pair.helix_angle_deg!r}: the spur geometry '
                            'takes helix angle 0; a helical pair is computed in its transverse '
                            'section (gears.helical.transverse_pair)')
    if not (_finite(pair.module_mm) and 0 < pair.module_mm <= MAX_MODULE_MM):
        raise GearDataError(f'module_mm = {pair.module_mm!r}: must be positive (at most '
                            f'{MAX_MODULE_MM:g} mm)')
    if not (_finite(pair.pressure_angle_deg) and 10.0 <= pair.pressure_angle_deg <= 35.0):
        raise GearDataError(f'pressure_angle_deg = {pair.pressure_angle_deg!r}: expected '
                            '10..35 deg')
    a = pair.centre_distance_mm
    if a is not None and not (_finite(a) and a > 0):
        raise GearDataError(f'centre_distance_mm = {a!r}: must be a finite positive number')
    for name, gear in (('pinion', pair.pinion), ('wheel', pair.wheel)):
        _check_gear_data(name, gear)


# GearData fields that must be finite and positive (the optional ones may be None)
_POSITIVE = ('face_width_mm', 'addendum_coefficient', 'dedendum_coefficient', 'bore_radius_mm',
             'rim_thickness_mm', 'web_thickness_mm', 'youngs_modulus_Pa')
_OPTIONAL = ('bore_radius_mm', 'rim_thickness_mm', 'web_thickness_mm')


def _check_gear_data(name: str, gear: GearData) -> None:
    """Teeth a positive integer, every number finite and in its range (name: gear's role)."""
    t = gear.teeth
    if isinstance(t, bool) or not isinstance(t, (int, np.integer)) or not 1 <= t <= MAX_TEETH:
        shown = repr(t) if len(repr(t)) <= 24 else repr(t)[:21] + '...'
        raise GearDataError(f'{name}: teeth = {shown}: must be a positive integer (at most '
                            f'{MAX_TEETH})')
    for key in _POSITIVE:
        v = getattr(gear, key)
        if not (v is None and key in _OPTIONAL) and not (_finite(v) and v > 0):
            raise GearDataError(f'{name}: {key} = {v!r}: must be a finite positive number')
    if not _finite(gear.profile_shift):
        raise GearDataError(f'{name}: profile_shift = {gear.profile_shift!r}: must be finite')
    rho = gear.root_radius_coefficient
    if not (_finite(rho) and rho >= 0):
        raise GearDataError(f'{name}: root_radius_coefficient = {rho!r}: must be a finite, '
                            'non-negative number')
    if not (_finite(gear.poisson_ratio) and 0.0 <= gear.poisson_ratio < 0.5):
        raise GearDataError(f'{name}: poisson_ratio = {gear.poisson_ratio!r}: must lie in '
                            '[0, 0.5)')


def _finite(v) -> bool:
    """True for a finite real number (not a bool)."""
    return (isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
            and bool(np.isfinite(v)))


def _working_centre_distance(pair: GearPair, z, x, alpha: float, a0: float) -> tuple:
    """(a' [mm], alpha_w [rad]): zero backlash, or the given centre distance within tolerance."""
    p, w, m = pair.pinion, pair.wheel, pair.module_mm
    inv_w = involute(alpha) + 2 * np.tan(alpha) * x.sum() / z.sum()
    if inv_w <= 0:
        raise GearDataError(f'profile shifts x1 + x2 = {x.sum():g}: too negative for '
                            f'{p.teeth}/{w.teeth} teeth (no working pressure angle)')
    alpha_w = inverse_involute(inv_w)
    a_w = a0 * np.cos(alpha) / np.cos(alpha_w)
    if pair.centre_distance_mm is None:
        return a_w, alpha_w
    a_given = float(pair.centre_distance_mm)
    tol = pair.centre_distance_tol_mm
    if not (_finite(tol) and 0 < tol <= 0.005 * a0):
        shown = f'{tol:g}' if _finite(tol) else repr(tol)
        raise GearDataError(f'centre_distance_tolerance_mm = {shown}: must lie in '
                            f'(0, {0.005 * a0:.3g}] (0.5 % of the centre distance)')
    if abs(a_given - a_w) > tol:
        raise GearDataError(
            f'centre_distance_mm = {a_given:g} does not fit the teeth ({p.teeth}/{w.teeth}),'
            f' module {m:g} mm and profile shifts x1 = {x[0]:g}, x2 = {x[1]:g}: they give '
            f'{a_w:.3f} mm for zero backlash (tolerance {tol:g} mm);'
            ' correct the centre distance or the profile shifts')
    # the pair runs at the given centre distance (backlash within the tolerance)
    return a_given, float(np.arccos(a0 * np.cos(alpha) / a_given))


def _check_radii(pair: GearPair, ra, rb, rf, a_w: float) -> None:
    """Tips outside the base circles, roots and bores inside, clearance at each tip [mm]."""
    for i, name in enumerate(('pinion', 'wheel')):
        if ra[i] <= rb[i]:
            raise GearDataError(f'{name}: tip radius {ra[i]:.3f} mm lies inside the base '
                                f'circle {rb[i]:.3f} mm (addendum too small)')
        if rf[i] <= 0:
            raise GearDataError(f'{name}: root radius {rf[i]:.3f} mm is not positive')
        bore = (pair.pinion, pair.wheel)[i].bore_radius_mm
        if bore is not None and bore >= rf[i]:
            raise GearDataError(f'{name}: bore_radius_mm = {bore:g} does not lie inside the '
                                f'root circle (radius {rf[i]:.3f} mm)')
    for i, j, name in ((0, 1, 'pinion'), (1, 0, 'wheel')):
        if a_w - ra[i] - rf[j] <= 0:
            raise GearDataError(f'{name} tip (radius {ra[i]:.3f} mm) touches the mating root '
                                f'circle (radius {rf[j]:.3f} mm) at centre distance '
                                f'{a_w:.3f} mm: no tip clearance; shorten the tip or deepen the '
                                'mating dedendum')


def _start_of_contact_mm(pair: GearPair, z, x, hf, alpha: float, rb, line: float,
                         reach) -> float:
    """T1 A [mm], after checking that the active flanks are involute on both gears.

    Refuses involute interference (the path of contact passing a base tangent point) and
    tip-fillet interference (a mating tip reaching below the form circle).
    """
    p, w = pair.pinion, pair.wheel
    t1_a = line - reach[1]                   # A: the wheel tip meets the pinion flank
    if t1_a < 0 or line - reach[0] < 0:
        who = 'pinion' if t1_a < 0 else 'wheel'
        raise GearDataError(f'involute interference: the mating tip reaches below the {who} '
                            'base circle (path of contact passes its tangent point); '
                            'increase the profile shift of the ' + who)
    # the active flank must stay on the involute, above the rack-cut fillet (form circle)
    r_form = form_radius_mm(z, x, hf, np.array([p.root_radius_coefficient,
                                                w.root_radius_coefficient]), pair.module_mm,
                            alpha)
    r_start = (np.hypot(rb[0], t1_a), np.hypot(rb[1], line - reach[0]))
    for i, name, mate in ((0, 'pinion', 'wheel'), (1, 'wheel', 'pinion')):
        if r_start[i] < r_form[i] * (1 - 1e-12):
            raise GearDataError(f'tip-fillet interference: the {mate} tip meets the {name} at '
                                f'radius {r_start[i]:.3f} mm, below its form circle '
                                f'{r_form[i]:.3f} mm (the root fillet); reduce the {mate} '
                                f'addendum or increase the {name} profile shift')
    return float(t1_a)
