"""Per-tooth manufacturing errors of both wheels: spacing (pitch) and profile-slope deviations.

Each tooth of the pinion and of the gear carries its own deviation, so the
static transmission error e(t) of seed 000 eq. (5) (delta = theta_p R_p -
theta_g R_g - e(t)) is no longer the same for every mesh cycle:

* a **pitch deviation** f_j (m along the line of action; the cumulative
  pitch deviation of ISO 1328-1, the flank's offset from its nominal
  position, positive where material is missing) shifts the pair's e by f_j
  over the tooth's whole contact;
* a **profile-slope deviation** h_j (m; ISO 1328-1 f_Ha) tilts the tooth's
  profile: the pair's e grows linearly from -h_j / 2 at the tooth's root end
  of the active profile to +h_j / 2 at its tip.

The deviation of a tooth pair is the sum of its pinion tooth's and its gear
tooth's.  A pinion tooth's pattern repeats once per pinion revolution, a
gear tooth's once per gear revolution, so the excitation holds the mesh
harmonics' sidebands at the shaft orders of both wheels (Smith 2003,
ch. 3; Mark 1978).  The table of e runs over ``z2 / gcd(z1, z2)`` pinion
revolutions, after which both wheels return to the same relative position
(the hunting period); pinion tooth 0 meets gear tooth 0 at pinion angle 0.

References
----------
Mark, W. D. (1978). Analysis of the vibratory excitation of gear systems:
basic theory. J. Acoust. Soc. Am. 63, 1409-1430.
Smith, J. D. (2003). Gear Noise and Vibration, 2nd ed. Marcel Dekker.
ISO 1328-1:2013, Cylindrical gears - ISO system of flank tolerance
classification - Part 1.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_keys, check_option, check_range, ensure_int
from ._geometry import GearPair

__all__ = ["ToothErrors", "TOOTH_ERROR_KEYS"]

#: The keys of a ``tooth_errors`` configuration (amounts in um).
TOOTH_ERROR_KEYS = ("pitch_rms_um", "profile_rms_um", "seed", "on", "pinion_pitch_um", "gear_pitch_um",
                    "pinion_profile_um", "gear_profile_um")
_MAX_UM = 200.0  # far beyond the coarsest ISO 1328 class for these sizes


@dataclass(frozen=True, eq=False)
class ToothErrors:
    """Per-tooth pitch and profile-slope deviations of pinion and gear (module docstring).

    Parameters
    ----------
    pinion_pitch, gear_pitch : ndarray of shape (z1,) and (z2,)
        Pitch (flank position) deviation of each tooth in m along the line of
        action; positive: material missing (the tooth meets later).
    pinion_profile, gear_profile : ndarray of shape (z1,) and (z2,)
        Profile-slope deviation of each tooth in m (its e rises by this much
        from the root end of the active profile to the tip).
    """

    pinion_pitch: np.ndarray
    gear_pitch: np.ndarray
    pinion_profile: np.ndarray
    gear_profile: np.ndarray

    @classmethod
    def from_config(cls, spec: dict[str, Any] | None, pair: GearPair) -> ToothErrors | None:
        """The errors a ``tooth_errors`` configuration asks for, or None when there are none.

        Parameters
        ----------
        spec : dict or None
            ``pitch_rms_um`` and ``profile_rms_um`` (>= 0, default 0): RMS
            of a seeded random pattern (``seed``, default 0; zero mean and
            exactly that RMS over each wheel's teeth, the same pattern for
            any amount); ``on`` ('both', 'pinion' or 'gear', default 'both'):
            which wheels carry it; or explicit per-tooth arrays in um
            (``pinion_pitch_um``, ``gear_pitch_um``, ``pinion_profile_um``,
            ``gear_profile_um``, of length z1 or z2), which replace the random
            pattern of that wheel and kind.
        pair : GearPair
            The gear pair (tooth counts).

        Returns
        -------
        ToothErrors or None
            None when ``spec`` is None or every deviation is 0 (then the
            simulation is exactly the one without tooth errors).

        Raises
        ------
        ParameterError
            For an unknown key, an amount out of [0, 200] um, an array of the
            wrong length or with a non-finite or too large value.
        """
        if spec is None:
            return None
        check_keys("tooth_errors", spec, TOOTH_ERROR_KEYS)
        rms = {kind: check_range(f"tooth_errors.{kind}_rms_um", spec.get(f"{kind}_rms_um", 0.0), 0, _MAX_UM,
                                 unit="um") for kind in ("pitch", "profile")}
        seed = ensure_int("tooth_errors.seed", spec.get("seed", 0), minimum=0)
        on = check_option("tooth_errors.on", spec.get("on", "both"), ("both", "pinion", "gear"))
        # all four patterns always drawn, in one order: each is the same for any amount of the others
        rng = np.random.default_rng(seed)
        teeth = {"pinion": pair.z1, "gear": pair.z2}
        random = {(w, k): _unit_pattern(rng, teeth[w]) for k in ("pitch", "profile") for w in ("pinion", "gear")}
        out = {}
        for wheel, z in teeth.items():
            for kind in ("pitch", "profile"):
                key = f"{wheel}_{kind}_um"
                if key in spec:
                    out[f"{wheel}_{kind}"] = _explicit(key, spec[key], z) * 1e-6
                else:
                    carried = on in ("both", wheel)
                    out[f"{wheel}_{kind}"] = random[wheel, kind] * (rms[kind] * 1e-6 if carried else 0.0)
        errors = cls(**out)
        return errors if errors.any() else None

    def any(self) -> bool:
        """Whether any tooth deviates.

        Returns
        -------
        bool
        """
        return any(np.any(a != 0) for a in (self.pinion_pitch, self.gear_pitch, self.pinion_profile,
                                            self.gear_profile))

    def revolutions(self, pair: GearPair) -> int:
        """Pinion revolutions over which the pair's deviation repeats.

        Parameters
        ----------
        pair : GearPair
            The gear pair.

        Returns
        -------
        int
            1 when only the pinion's teeth deviate, else z2 / gcd(z1, z2).
        """
        if not (np.any(self.gear_pitch != 0) or np.any(self.gear_profile != 0)):
            return 1
        return pair.z2 // math.gcd(pair.z1, pair.z2)

    def deviation(self, pair: GearPair, theta: ArrayLike) -> np.ndarray:
        """Deviation e (m) of the two tooth-pair slots at pinion angles ``theta``.

        Parameters
        ----------
        pair : GearPair
            The gear pair (tooth counts must match the arrays).
        theta : array_like
            Pinion angle in rad from the instant pinion tooth 0 meets gear
            tooth 0; any shape.

        Returns
        -------
        ndarray of shape (2, \\*theta.shape)
            The newer pair (slot A) and the older pair (slot B, which entered
            one mesh period earlier), as in :func:`~gearpipe.simulate.mesh_tables`;
            defined whether or not the pair is in contact.
        """
        self._check(pair)
        step = 2 * np.pi / pair.z1
        period = self.revolutions(pair) * 2 * np.pi
        x = np.mod(np.asarray(theta, float), period) / step
        m = np.floor(x + 1e-9)  # the tolerance of _pair_slots: a tooth boundary counts as its entry
        u = np.clip(x - m, 0.0, None) * step
        m = m.astype(np.int64)
        s_mid = 0.5 * (pair.start_of_contact + pair.end_of_contact)
        active = pair.end_of_contact - pair.start_of_contact
        out = []
        for mesh, local in ((m, u), (m - 1, u + step)):
            j, g = mesh % pair.z1, mesh % pair.z2
            rel = (pair.start_of_contact + pair.base_radius1 * local - s_mid) / active
            # the pinion's tip is at the end of contact, the gear's at the start
            out.append(self.pinion_pitch[j] + self.gear_pitch[g] + self.pinion_profile[j] * rel
                       - self.gear_profile[g] * rel)
        return np.stack(out)

    def table(self, pair: GearPair, n_per_mesh: int, transition: float) -> np.ndarray:
        """Slot deviations over the repeat period, smoothed like the mesh stiffness.

        The stiffness-weighted deviation k e of each slot is smoothed and
        divided by the smoothed stiffness, so that the mesh force's excitation
        term sum_i k_i e_i is the smoothed one of the tooth pairs (a pair
        moving from the newer to the older slot keeps its own deviation).

        Parameters
        ----------
        pair : GearPair
            The gear pair.
        n_per_mesh : int
            Table points per mesh period (as the stiffness table).
        transition : float
            Fraction of a mesh period smoothed over (as the stiffness table).

        Returns
        -------
        ndarray of shape (2, revolutions * z1 * n_per_mesh)
            e of slots A and B in m at pinion angles
            ``2 pi revolutions * arange(N) / N``.
        """
        from ._mesh_stiffness import _smooth, tooth_pair_stiffness

        revs = self.revolutions(pair)
        n = revs * pair.z1 * n_per_mesh
        theta = 2 * np.pi * revs * np.arange(n) / n
        local = np.arange(2 * n_per_mesh) * (2 * np.pi / pair.z1) / n_per_mesh
        k_pair = tooth_pair_stiffness(pair, local)
        idx = np.arange(n) % n_per_mesh
        k = np.stack([k_pair[idx], k_pair[idx + n_per_mesh]])
        e = np.where(k > 0, self.deviation(pair, theta), 0.0)
        smooth = _smooth(np.concatenate([k, k * e]), transition, n_per_mesh)
        ks, kes = smooth[:2], smooth[2:]
        floor = 1e-9 * float(k.max())
        return np.where(ks > floor, kes / np.where(ks > floor, ks, 1.0), 0.0)

    def rms_um(self) -> dict[str, float]:
        """RMS of each wheel's pitch and profile deviations, um.

        Returns
        -------
        dict
            ``{'pinion_pitch': ..., 'gear_pitch': ..., 'pinion_profile': ..., 'gear_profile': ...}``.
        """
        return {k: float(np.sqrt(np.mean(getattr(self, k) ** 2)) * 1e6)
                for k in ("pinion_pitch", "gear_pitch", "pinion_profile", "gear_profile")}

    def _check(self, pair):
        for wheel, z in (("pinion", pair.z1), ("gear", pair.z2)):
            for kind in ("pitch", "profile"):
                if np.shape(getattr(self, f"{wheel}_{kind}")) != (z,):
                    raise ParameterError(f"ToothErrors.{wheel}_{kind} needs one value per tooth ({z}), got shape "
                                         f"{np.shape(getattr(self, f'{wheel}_{kind}'))}.")


def _unit_pattern(rng, z):
    """A random per-tooth pattern of zero mean and RMS 1 (a common offset is only a rotation)."""
    x = rng.standard_normal(z)
    x -= x.mean()
    return x / np.sqrt(np.mean(x**2))


def _explicit(key, values, z):
    if isinstance(values, (str, bytes)) or not all(isinstance(v, numbers.Real) and not isinstance(v, bool)
                                                   for v in np.ravel(values)):
        raise ParameterError(f"'tooth_errors.{key}' must be a list of {z} numbers (um), got {values!r}.")
    arr = np.asarray(values, dtype=float)
    if arr.shape != (z,):
        raise ParameterError(f"'tooth_errors.{key}' needs one value per tooth: {z} values, got shape {arr.shape}.")
    bad = ~np.isfinite(arr) | (np.abs(arr) > _MAX_UM)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ParameterError(f"'tooth_errors.{key}'[{i}] = {arr[i]:g} um: every value must be finite and within "
                             f"+-{_MAX_UM:g} um.")
    return arr
