"""Spur gear pair geometry: radii, line of action, contact ratio.

Standard involute spur gears (addendum 1 m, dedendum 1.25 m, no profile
shift).  Lengths in metres, angles in radians unless a name says ``_deg``.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from .._validation import ParameterError, check_range, ensure_int

__all__ = ["GearPair", "involute"]


def involute(alpha):
    """Involute function inv(a) = tan(a) - a, a in radians."""
    return np.tan(alpha) - alpha


@dataclass(frozen=True)
class GearPair:
    """Geometry, material and inertia of a spur gear pair (pinion 1 drives gear 2).

    Defaults are the test pair of Chaari, Fakhfakh & Haddar (2009),
    "Analytical modelling of spur gear tooth crack and influence on gearmesh
    stiffness", Eur. J. Mech. A/Solids 28:461-468, with the drive-train
    inertias of their dynamic model.

    Parameters
    ----------
    z1, z2 : int
        Tooth numbers of pinion and gear.
    module : float, default=3e-3
        Module in m.
    face_width : float, default=0.023
        Face width in m.
    pressure_angle_deg : float, default=20
        Pressure angle in degrees.
    youngs_modulus : float, default=2.068e11
        Young's modulus in Pa.
    poisson : float, default=0.3
        Poisson's ratio.
    mass1, mass2 : float
        Pinion and gear mass in kg.
    inertia_motor, inertia1, inertia2, inertia_load : float
        Polar moments of inertia in kg m^2.
    bore_radius1, bore_radius2 : float or None
        Radius of the gear body's bore in m (enters the fillet-foundation
        compliance through r_root / r_bore); None takes 0.4 r_root.
    """

    z1: int = 20
    z2: int = 40
    module: float = 3e-3
    face_width: float = 0.023
    pressure_angle_deg: float = 20.0
    youngs_modulus: float = 2.068e11
    poisson: float = 0.3
    mass1: float = 0.6
    mass2: float = 1.5
    inertia_motor: float = 4.3e-3
    inertia1: float = 2.7e-4
    inertia2: float = 2.7e-3
    inertia_load: float = 4.5e-3
    bore_radius1: float | None = None
    bore_radius2: float | None = None

    def __post_init__(self):
        ensure_int("z1", self.z1, minimum=12)
        ensure_int("z2", self.z2, minimum=12)
        check_range("module", self.module, 0, 0.1, low_inclusive=False, unit="m")
        check_range("face_width", self.face_width, 0, 1.0, low_inclusive=False, unit="m")
        check_range("pressure_angle_deg", self.pressure_angle_deg, 10, 35, unit="deg")
        check_range("youngs_modulus", self.youngs_modulus, 1e9, 1e12, unit="Pa")
        check_range("poisson", self.poisson, 0.0, 0.5, high_inclusive=False)
        for name in ("mass1", "mass2", "inertia_motor", "inertia1", "inertia2", "inertia_load"):
            check_range(name, getattr(self, name), 0, None, low_inclusive=False)
        for i in (1, 2):
            rf, rbore = getattr(self, f"root_radius{i}"), getattr(self, f"bore_radius{i}")
            if rbore is None:
                continue
            if not 0 < rbore < rf:
                raise ParameterError(f"'bore_radius{i}' must lie in (0, {rf:g}) m (below the root circle), got {rbore:g} m.")
        if self.start_of_contact <= 0:
            raise ParameterError(
                f"The pair z1={self.z1}, z2={self.z2} interferes (contact would start below the pinion base "
                "circle); the model supports non-interfering standard gears only."
            )
        eps = self.contact_ratio
        if not 1.0 < eps < 2.0:
            raise ParameterError(
                f"Contact ratio {eps:.3f} is outside what the model supports, (1, 2): "
                "at most two tooth pairs may share the load."
            )

    # --- radii -------------------------------------------------------------
    @property
    def pressure_angle(self) -> float:
        """Pressure angle in rad."""
        return np.deg2rad(self.pressure_angle_deg)

    @property
    def pitch_radius1(self) -> float:
        """Pitch radius of the pinion, m z1 / 2, in m."""
        return self.module * self.z1 / 2

    @property
    def pitch_radius2(self) -> float:
        """Pitch radius of the gear, m z2 / 2, in m."""
        return self.module * self.z2 / 2

    @property
    def base_radius1(self) -> float:
        """Base radius of the pinion, rb = m z cos(a) / 2, in m."""
        return self.pitch_radius1 * np.cos(self.pressure_angle)

    @property
    def base_radius2(self) -> float:
        """Base radius of the gear in m."""
        return self.pitch_radius2 * np.cos(self.pressure_angle)

    @property
    def addendum_radius1(self) -> float:
        """Tip (addendum) radius of the pinion, pitch radius + m, in m."""
        return self.pitch_radius1 + self.module

    @property
    def addendum_radius2(self) -> float:
        """Tip (addendum) radius of the gear in m."""
        return self.pitch_radius2 + self.module

    @property
    def root_radius1(self) -> float:
        """Root radius of the pinion, pitch radius - 1.25 m, in m."""
        return self.pitch_radius1 - 1.25 * self.module

    @property
    def root_radius2(self) -> float:
        """Root radius of the gear in m."""
        return self.pitch_radius2 - 1.25 * self.module

    def bore_radius(self, which: int) -> float:
        """Bore radius of gear 1 or 2 in m (0.4 r_root unless given).

        Parameters
        ----------
        which : {1, 2}
            1 for the pinion, 2 for the gear.

        Returns
        -------
        float
            Radius in m.
        """
        r = self.bore_radius1 if which == 1 else self.bore_radius2
        rf = self.root_radius1 if which == 1 else self.root_radius2
        return 0.4 * rf if r is None else r

    @property
    def center_distance(self) -> float:
        """Centre distance m (z1 + z2) / 2 in m."""
        return self.module * (self.z1 + self.z2) / 2

    @property
    def ratio(self) -> float:
        """Speed ratio z2 / z1 (> 1 for a reduction)."""
        return self.z2 / self.z1

    # --- line of action ----------------------------------------------------
    @property
    def base_pitch(self) -> float:
        """pb = pi m cos(a), the tooth spacing along the line of action."""
        return np.pi * self.module * np.cos(self.pressure_angle)

    @property
    def line_of_action_length(self) -> float:
        """Distance T1T2 between the tangency points on the two base circles."""
        return self.center_distance * np.sin(self.pressure_angle)

    @property
    def start_of_contact(self) -> float:
        """Distance from T1 where a tooth pair enters contact (gear tip meets pinion flank)."""
        ra2, rb2 = self.addendum_radius2, self.base_radius2
        return self.line_of_action_length - np.sqrt(ra2**2 - rb2**2)

    @property
    def end_of_contact(self) -> float:
        """Distance from T1 where a pair leaves contact (pinion tip)."""
        ra1, rb1 = self.addendum_radius1, self.base_radius1
        return np.sqrt(ra1**2 - rb1**2)

    @property
    def contact_ratio(self) -> float:
        """eps = [sqrt(ra1^2-rb1^2) + sqrt(ra2^2-rb2^2) - a sin(a)] / (pi m cos(a))."""
        ra1, rb1 = self.addendum_radius1, self.base_radius1
        ra2, rb2 = self.addendum_radius2, self.base_radius2
        num = np.sqrt(ra1**2 - rb1**2) + np.sqrt(ra2**2 - rb2**2) - self.center_distance * np.sin(self.pressure_angle)
        return float(num / (np.pi * self.module * np.cos(self.pressure_angle)))

    def half_base_tooth_angle(self, which: int) -> float:
        """Half tooth angle on the base circle, a2 = pi/(2z) + inv(a0), of gear 1 or 2.

        Parameters
        ----------
        which : {1, 2}
            1 for the pinion, 2 for the gear.

        Returns
        -------
        float
            Angle in rad.
        """
        z = self.z1 if which == 1 else self.z2
        return np.pi / (2 * z) + involute(self.pressure_angle)

    @property
    def equivalent_mass(self) -> float:
        """Equivalent mass on the line of action, J1 J2 / (J1 rb2^2 + J2 rb1^2), in kg."""
        j1, j2 = self.inertia1, self.inertia2
        return j1 * j2 / (j1 * self.base_radius2**2 + j2 * self.base_radius1**2)

    def to_dict(self) -> dict[str, Any]:
        """The pair's parameters as a dict (JSON-serialisable; :meth:`from_dict` reads it back).

        Returns
        -------
        dict
        """
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GearPair:
        """Build a pair from a dict of parameters, refusing unknown keys.

        Parameters
        ----------
        d : dict
            Parameters by name, as written by :meth:`to_dict`; missing ones keep their defaults.

        Returns
        -------
        GearPair
        """
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ParameterError(f"Unknown gear-pair field(s) {unknown}; allowed are {sorted(names)}.")
        return cls(**d)
