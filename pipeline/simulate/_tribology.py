"""Tooth-contact tribology for the dynamics: sliding kinematics, friction, film damping.

Along the line of action, a tooth pair touches at distance s from T1 (the
pinion's base-circle tangency point).  The surfaces move across the line of
action (the off-line direction) at u1 = omega1 s (pinion) and
u2 = omega2 (L - s) (gear), L = T1T2; they slide at V_s = u1 - u2, which
changes sign at the pitch point s_p = rb1 tan(alpha), and entrain the
lubricant at V_e = (u1 + u2) / 2.  The radii of curvature of the two
involutes there are s and L - s.

Friction coefficients:

* Coulomb, a constant mu;
* Xu, Kahraman, Anderson & Maddock (2007), the regression of thermal EHL
  predictions, mu = exp(f) P_h^b2 |SR|^b3 V_e^b6 nu0^b7 R^b8 with
  f = b1 + b4 |SR| P_h log10(nu0) + b5 exp(-|SR| P_h log10(nu0)) + b9 exp(S)
  (P_h in GPa, SR = V_s / V_e, V_e in m/s, nu0 in mPa s, R in m, S in um);
  it is zero at the pitch point (SR = 0) and grows with load.

Film damping: the squeeze of an isoviscous film between a rigid cylinder of
radius R and a plane at central clearance h, from Reynolds' equation (review
seed 001 eq. 9 without the sliding term, d/dx(h^3 dp/dx) = 12 eta dh/dt,
h = h0 + x^2/(2R), p = 0 far away), integrates to the force
F = 3 sqrt(2) pi eta b (R/h0)^(3/2) (-dh0/dt), i.e. the damping
c = dF/du' = 3 sqrt(2) pi eta b (R/h0)^(3/2) (seed 001 eq. 10); h0 is the
Dowson & Higginson minimum film thickness of the line contact,
h/R = 2.65 U^0.70 G^0.54 W^-0.13.

References
----------
Xu, H., Kahraman, A., Anderson, N. E., Maddock, D. G. (2007). Prediction of
mechanical efficiency of parallel-axis gear pairs. J. Mech. Des. 129, 58-68.
Dowson, D., Higginson, G. R. (1977). Elasto-hydrodynamic lubrication, SI ed.
Pergamon, Oxford.
Hamrock, B. J., Schmid, S. R., Jacobson, B. O. (2004). Fundamentals of fluid
film lubrication, 2nd ed., ch. 11 (normal squeeze film bearings). Dekker.
Johnson, K. L. (1985). Contact mechanics, eq. 4.45 (Hertz line contact).
Cambridge University Press.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import check_range
from ._geometry import GearPair

__all__ = [
    "Lubricant",
    "contact_kinematics",
    "hertz_pressure",
    "xu_friction_coefficient",
    "film_thickness",
    "squeeze_film_damping",
]

# Xu et al. (2007), Table 2 (b1 ... b9)
_XU_B = (-8.916465, 1.03303, 1.036077, -0.354068, 2.812084, -0.100601, 0.752755, -0.390958, 0.620305)


@dataclass(frozen=True)
class Lubricant:
    """Gear oil and surface finish for friction and film damping.

    Parameters
    ----------
    viscosity : float, default=0.05
        Dynamic viscosity at the inlet temperature, Pa s (ISO VG 68 near 45 C).
    pressure_viscosity : float, default=2e-8
        Barus pressure-viscosity coefficient, 1/Pa (mineral oil).
    roughness : float, default=0.4e-6
        Composite RMS surface roughness of the two flanks, m (ground gears).
    """

    viscosity: float = 0.05
    pressure_viscosity: float = 2e-8
    roughness: float = 0.4e-6

    def __post_init__(self):
        check_range("viscosity", self.viscosity, 1e-4, 10.0, unit="Pa s")
        check_range("pressure_viscosity", self.pressure_viscosity, 0.0, 1e-7, unit="1/Pa")
        check_range("roughness", self.roughness, 0.0, 5e-6, unit="m")

    def to_dict(self) -> dict[str, Any]:
        """The lubricant's parameters as a dict.

        Returns
        -------
        dict
        """
        return asdict(self)


def contact_kinematics(pair, s, omega1):
    """Sliding and entraining velocities and the effective radius at contact positions.

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    s : ndarray
        Contact positions along the line of action, m from T1.
    omega1 : float or ndarray broadcasting with ``s``
        Pinion speed in rad/s (> 0).

    Returns
    -------
    v_slide : ndarray
        Sliding velocity u1 - u2 of the pinion flank over the gear flank,
        m/s, in the off-line direction; < 0 before the pitch point.
    v_entrain : ndarray
        Entraining velocity (u1 + u2) / 2, m/s.
    radius : ndarray
        Effective radius of curvature s (L - s) / L, m.
    """
    s = np.asarray(s, float)
    L = pair.line_of_action_length
    omega2 = omega1 * pair.base_radius1 / pair.base_radius2
    u1, u2 = omega1 * s, omega2 * (L - s)
    return u1 - u2, 0.5 * (u1 + u2), s * (L - s) / L


def _reduced_modulus(pair):
    """E* = E / (2 (1 - nu^2)) for two flanks of the same steel, Pa."""
    return pair.youngs_modulus / (2 * (1 - pair.poisson**2))


def hertz_pressure(pair, load, radius):
    """Peak Hertz pressure p0 = sqrt(w E* / (pi R)) of a line contact, Pa.

    ``load`` is the normal load of the tooth pair in N (over the face width);
    ``radius`` the effective radius in m.
    """
    w = np.maximum(np.asarray(load, float), 0.0) / pair.face_width
    return np.sqrt(w * _reduced_modulus(pair) / (np.pi * radius))


def xu_friction_coefficient(pair: GearPair, s: np.ndarray, omega1: float | np.ndarray, load: np.ndarray,
                            lubricant: Lubricant) -> np.ndarray:
    """Friction coefficient of Xu et al. (2007) at contact positions ``s``.

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    s : ndarray
        Contact positions, m from T1.
    omega1 : float or ndarray
        Pinion speed, rad/s.
    load : ndarray
        Normal load of each pair, N.
    lubricant : Lubricant
        The oil (viscosity) and the surface roughness.

    Returns
    -------
    mu : ndarray
        Friction coefficient (>= 0), 0 at the pitch point and without load.
    """
    b1, b2, b3, b4, b5, b6, b7, b8, b9 = _XU_B
    v_s, v_e, radius = contact_kinematics(pair, s, omega1)
    sr = np.abs(v_s) / np.maximum(v_e, 1e-12)
    p_h = hertz_pressure(pair, load, radius) * 1e-9           # GPa
    nu0 = lubricant.viscosity * 1e3                          # mPa s
    x = sr * p_h * np.log10(nu0)
    f = b1 + b4 * x + b5 * np.exp(-x) + b9 * np.exp(lubricant.roughness * 1e6)
    with np.errstate(divide="ignore"):
        mu = np.exp(f) * p_h**b2 * sr**b3 * np.maximum(v_e, 1e-12) ** b6 * nu0**b7 * radius**b8
    return np.where(p_h > 0, mu, 0.0)


def film_thickness(pair, s, omega1, load, lubricant):
    """Dowson & Higginson minimum film thickness h = 2.65 R U^0.70 G^0.54 W^-0.13, m.

    U = eta V_e / (E' R), G = alpha E', W = w / (E' R), with E' = 2 E* and w
    the load per unit face width.  Without load the film is unbounded (inf).
    """
    _, v_e, radius = contact_kinematics(pair, s, omega1)
    e_prime = 2 * _reduced_modulus(pair)
    u = lubricant.viscosity * np.maximum(v_e, 1e-6) / (e_prime * radius)
    g = lubricant.pressure_viscosity * e_prime
    w = np.maximum(load, 0.0) / pair.face_width / (e_prime * radius)
    with np.errstate(divide="ignore"):
        return 2.65 * radius * u**0.70 * g**0.54 * w**-0.13


def squeeze_film_damping(pair: GearPair, s: ArrayLike, omega1: float | ArrayLike, load: float | ArrayLike,
                         lubricant: Lubricant) -> np.ndarray:
    """Normal squeeze-film damping of one tooth pair, c = 3 sqrt(2) pi eta b (R / h)^1.5, N s/m.

    The isoviscous film between a rigid cylinder (the effective radius R) and
    a plane at the film thickness h of :func:`film_thickness`.  In the mesh it
    acts in parallel with the tooth stiffness, as the review's lumped damper;
    the film really lies in series with the tooth, so this is an upper bound
    on its share of the mesh damping.  It vanishes without load (as W^0.195).

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    s : array_like
        Contact position along the line of action in m, from T1.
    omega1 : float or array_like
        Pinion angular speed in rad/s.
    load : float or array_like
        Normal load carried by the pair in N.
    lubricant : Lubricant
        The oil (viscosity, pressure-viscosity coefficient).

    Returns
    -------
    ndarray
        Damping in N s/m, broadcast over ``s``, ``omega1`` and ``load``.
    """
    _, _, radius = contact_kinematics(pair, s, omega1)
    h = film_thickness(pair, s, omega1, load, lubricant)
    return 3 * np.sqrt(2) * np.pi * lubricant.viscosity * pair.face_width * (radius / h) ** 1.5
