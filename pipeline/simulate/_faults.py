"""Tooth faults and profile modifications of the pinion, with graded severity.

A fault sits on one pinion tooth (tooth 0) and changes that tooth's
contribution to the mesh stiffness; a profile modification (tip relief)
enters the transmission error excitation e(t).  Each fault states its
physical size (``severity_value``) and the unit of it.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_option, check_range
from ._geometry import GearPair

__all__ = ["RootCrack", "Spall", "ToothChip", "TipRelief", "FAULT_TYPES", "make_fault", "max_crack_depth"]


def max_crack_depth(pair: GearPair, crack_angle_deg: float = 45.0) -> float:
    """Deepest root crack the model supports: its tip reaches the tooth centreline (m).

    The crack starts where the involute meets the base (or root) circle and
    runs at ``crack_angle_deg`` to the tooth centreline (Wu, Zuo & Parey 2008).

    Parameters
    ----------
    pair : GearPair
        The gear pair (pinion geometry).
    crack_angle_deg : float, default=45
        Angle between the crack and the tooth centreline in degrees.

    Returns
    -------
    float
        Crack depth in m.
    """
    from ._mesh_stiffness import _tooth_profile_start  # local: avoids an import cycle

    h_root = _tooth_profile_start(pair, 1)[1]
    return float(h_root / np.sin(np.deg2rad(crack_angle_deg)))


@dataclass(frozen=True)
class RootCrack:
    """Straight root crack of depth ``depth`` (m) on the loaded side of pinion tooth 0.

    Parameters
    ----------
    depth : float
        Crack length in m, from 0 (healthy) up to the depth at which its tip
        reaches the tooth centreline (:func:`max_crack_depth`).
    angle_deg : float, default=45
        Angle between the crack and the tooth centreline, degrees.
    extent : float, default=1.0
        Fraction of the face width that is cracked (the rest is healthy and
        works in parallel), in (0, 1].

    Notes
    -----
    The material beyond the line through the crack tip parallel to the
    centreline is taken as unloaded (Wu, Zuo & Parey 2008, J. Sound Vib.
    317:608-624; Tian 2004, MSc thesis, Univ. of Alberta).
    """

    depth: float
    angle_deg: float = 45.0
    extent: float = 1.0

    fault_type = "crack"
    unit = "mm"

    @property
    def severity_value(self) -> float:
        """Crack depth in mm (the size in the dataset's ``severity_value`` column)."""
        return self.depth * 1e3

    def check(self, pair: GearPair) -> RootCrack:
        """Check the crack against the pair's geometry.

        Parameters
        ----------
        pair : GearPair
            The gear pair; the depth is limited by :func:`max_crack_depth`.

        Returns
        -------
        RootCrack
            ``self``.

        Raises
        ------
        ParameterError
            If the depth, angle or extent is out of range.
        """
        check_range("angle_deg", self.angle_deg, 10, 80, unit="deg")
        check_range("extent", self.extent, 0, 1, low_inclusive=False)
        qmax = max_crack_depth(pair, self.angle_deg)
        check_range("depth", self.depth, 0, qmax, unit="m")
        return self


@dataclass(frozen=True)
class Spall:
    """Spall (pitting) on the flank of pinion tooth 0: contact lost over an area.

    Parameters
    ----------
    width : float
        Extent of the spall across the face, in m (0 < width < face width).
    length : float
        Extent along the line of action, in m, centred at ``center``.
    center : float, default=0.5
        Centre of the spall as a fraction of the pinion's active profile
        (0 = start of contact near the root, 1 = tip).

    Notes
    -----
    Spalls are shallow: they remove contact (the Hertzian and the bulk
    stiffness of the lost width) while the contact point crosses them, as in
    Chen & Shao (2013), Mech. Mach. Theory 62:63-74 (simplified to a
    rectangular spall).
    """

    width: float
    length: float
    center: float = 0.5

    fault_type = "spall"
    unit = "mm^2"

    @property
    def severity_value(self) -> float:
        """Spall area in mm^2."""
        return self.width * self.length * 1e6

    def check(self, pair: GearPair) -> Spall:
        """Check the spall against the pair's face width and active profile.

        Parameters
        ----------
        pair : GearPair
            The gear pair.

        Returns
        -------
        Spall
            ``self``.

        Raises
        ------
        ParameterError
            If the width, length or centre is out of range.
        """
        check_range("width", self.width, 0, pair.face_width, unit="m")
        active = pair.end_of_contact - pair.start_of_contact
        check_range("length", self.length, 0, active, unit="m")
        check_range("center", self.center, 0, 1)
        return self


@dataclass(frozen=True)
class ToothChip:
    """Chipped or broken tip of pinion tooth 0: contact length lost from the tip.

    Parameters
    ----------
    lost_length : float
        Length of the active profile lost from the tip, measured along the
        line of action, in m; the whole active profile is a broken tooth.
    width_fraction : float, default=1.0
        Fraction of the face width that is chipped, in (0, 1].

    Notes
    -----
    While the contact point lies on the lost part, the chipped width carries
    no load; below it the tooth is as stiff as a healthy one (the lost tip
    carries no bending moment).  Where a broken tooth leaves no pair in
    contact, the mesh stiffness is zero.
    """

    lost_length: float
    width_fraction: float = 1.0

    fault_type = "chip"
    unit = "mm"

    @property
    def severity_value(self) -> float:
        """Lost profile length in mm."""
        return self.lost_length * 1e3

    def check(self, pair: GearPair) -> ToothChip:
        """Check the chip against the pair's active profile.

        Parameters
        ----------
        pair : GearPair
            The gear pair.

        Returns
        -------
        ToothChip
            ``self``.

        Raises
        ------
        ParameterError
            If the lost length or the width fraction is out of range.
        """
        active = pair.end_of_contact - pair.start_of_contact
        check_range("lost_length", self.lost_length, 0, active, unit="m")
        check_range("width_fraction", self.width_fraction, 0, 1, low_inclusive=False)
        return self


@dataclass(frozen=True)
class TipRelief:
    """Tip relief (profile modification, seed 000 section 4) entering e(t).

    Parameters
    ----------
    amount : float
        Material removed at the tip, S, in m (along the line of action).
    length : float
        Length of the relief along the line of action, r, in m.
    kind : {'linear', 'parabolic'}, default='linear'
        Shape of the relief: deviation S ((s - s0)/r)**n with n = 1 or 2.
    on : {'both', 'pinion', 'gear'}, default='both'
        Which gear's tips are relieved.
    """

    amount: float
    length: float
    kind: str = "linear"
    on: str = "both"

    def check(self, pair: GearPair) -> TipRelief:
        """Check the relief against the pair's active profile.

        Parameters
        ----------
        pair : GearPair
            The gear pair.

        Returns
        -------
        TipRelief
            ``self``.

        Raises
        ------
        ParameterError
            If the amount, length, kind or side is not allowed.
        """
        check_range("amount", self.amount, 0, 2e-4, unit="m")
        active = pair.end_of_contact - pair.start_of_contact
        check_range("length", self.length, 0, active / 2, low_inclusive=False, unit="m")
        check_option("kind", self.kind, ("linear", "parabolic"))
        check_option("on", self.on, ("both", "pinion", "gear"))
        return self

    def deviation(self, pair: GearPair, s: ArrayLike) -> np.ndarray:
        """Profile deviation e in m of a pair at line-of-action positions ``s`` (from T1).

        Parameters
        ----------
        pair : GearPair
            The gear pair.
        s : array_like
            Positions along the line of action in m, measured from T1.

        Returns
        -------
        ndarray of the shape of ``s``
            Deviation in m (the relief of pinion tip plus gear tip).
        """
        n = 1 if self.kind == "linear" else 2
        s = np.asarray(s, float)
        e = np.zeros_like(s)
        if self.on in ("both", "pinion"):
            start = pair.end_of_contact - self.length
            e += self.amount * np.clip((s - start) / self.length, 0, None) ** n
        if self.on in ("both", "gear"):
            end = pair.start_of_contact + self.length
            e += self.amount * np.clip((end - s) / self.length, 0, None) ** n
        return e

    def to_dict(self) -> dict[str, Any]:
        """The relief's parameters as a dict.

        Returns
        -------
        dict
        """
        return asdict(self)


FAULT_TYPES = {"healthy": None, "crack": RootCrack, "spall": Spall, "chip": ToothChip}


def make_fault(fault_type: str, pair: GearPair, size_fraction: float,
               **options) -> RootCrack | Spall | ToothChip | None:
    """Build a fault from its type and a size as a fraction of its supported maximum.

    Parameters
    ----------
    fault_type : {'healthy', 'crack', 'spall', 'chip'}
        Kind of fault (a key of :data:`FAULT_TYPES`).
    pair : GearPair
        The gear pair whose geometry bounds the fault.
    size_fraction : float
        0 is healthy; 1 is the largest fault the model supports (a crack
        reaching the centreline, a spall over the full width, a tooth broken
        over its whole active profile).
    **options
        Shape options of the fault: ``angle_deg`` and ``extent`` for a crack,
        ``length_fraction`` (of the active profile, default 0.3) and ``center``
        for a spall, ``width_fraction`` for a chip.

    Returns
    -------
    fault : RootCrack, Spall, ToothChip or None
    """
    check_option("fault_type", fault_type, tuple(FAULT_TYPES))
    size_fraction = check_range("size_fraction", size_fraction, 0, 1)
    if fault_type == "healthy":
        if size_fraction != 0:
            raise ParameterError(f"A healthy tooth has severity 0, got size_fraction={size_fraction}.")
        return None
    active = pair.end_of_contact - pair.start_of_contact
    if fault_type == "crack":
        angle = options.get("angle_deg", 45.0)
        fault = RootCrack(size_fraction * max_crack_depth(pair, angle), angle, options.get("extent", 1.0))
    elif fault_type == "spall":
        fault = Spall(size_fraction * pair.face_width, options.get("length_fraction", 0.3) * active,
                      options.get("center", 0.5))
    else:
        fault = ToothChip(size_fraction * active, options.get("width_fraction", 1.0))
    unknown = set(options) - {"angle_deg", "extent", "length_fraction", "center", "width_fraction"}
    if unknown:
        raise ParameterError(f"Unknown fault option(s) {sorted(unknown)} for fault_type={fault_type!r}.")
    return fault.check(pair)
