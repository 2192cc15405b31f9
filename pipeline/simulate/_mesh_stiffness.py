"""Time-varying mesh stiffness of a spur gear pair.

Three models, all functions of the pinion rotation angle theta (rad, theta = 0
when pinion tooth 0 enters contact), so that speed may vary:

* potential energy method (Yang & Lin 1987; Tian 2004; review seed 001
  Table 3 and eq. 8): bending, shear and axial compressive energy of each
  tooth as a non-uniform cantilever from its base (or root) circle, plus the
  Hertzian contact stiffness kh = pi E L / (4 (1 - nu^2)); both teeth in
  series, tooth pairs in contact in parallel;
* rectangular wave between single- and double-pair stiffness, built from the
  contact ratio (seed 000 eq. 3, "approximated by a rectangular wave");
* Fourier series in the mesh angle, k0 + sum_i a_i cos(i z1 theta) +
  b_i sin(i z1 theta) (seed 000 eq. 3), fitted to either of the above.

Each tooth runs from its root circle: the involute from the base circle
up, and below the base circle (z < 42) a straight section of the base
thickness (Chen & Shao 2011); the deflection of the gear body under the
tooth is the fillet-foundation compliance of Sainsot et al. (2004).

References
----------
Tian, X. (2004). Dynamic simulation for system response of gearbox including
localized gear faults. MSc thesis, University of Alberta.
Wu, S., Zuo, M. J., Parey, A. (2008). Simulation of spur gear dynamics and
estimation of fault growth. J. Sound Vib. 317, 608-624.
Chen, Z., Shao, Y. (2011). Dynamic simulation of spur gear with tooth root
crack propagating along tooth width and crack depth. Eng. Fail. Anal. 18,
2149-2164.
Sainsot, P., Velex, P., Duverger, O. (2004). Contribution of gear body to
tooth deflections - a new bidimensional analytical formula. J. Mech. Des.
126, 748-752.
"""
from __future__ import annotations

import functools

import numpy as np
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_option, check_range, ensure_int
from ._faults import RootCrack, Spall, ToothChip
from ._faults import TipRelief
from ._geometry import GearPair

__all__ = [
    "hertzian_stiffness",
    "tooth_pair_stiffness",
    "mesh_stiffness",
    "rectangular_mesh_stiffness",
    "fit_fourier_series",
    "fourier_series",
    "single_double_stiffness",
    "mesh_tables",
]

_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(96)
# Sainsot et al. (2004), Table 1: X* = A/tf^2 + B hf^2 + C hf/tf + D/tf + E hf + F
# for X* in (L*, M*, P*, Q*), hf = r_root / r_bore, tf = half root angle of the tooth.
_FILLET_COEFFS = np.array([
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],
])


def hertzian_stiffness(pair: GearPair, width: float | None = None) -> float:
    """Hertzian contact stiffness kh = pi E L / (4 (1 - nu^2)) in N/m.

    Parameters
    ----------
    pair : GearPair
        The gear pair (Young's modulus E and Poisson's ratio nu).
    width : float or None, default=None
        Contact width L in m; None takes the face width.

    Returns
    -------
    float
        Stiffness in N/m.
    """
    width = pair.face_width if width is None else width
    return np.pi * pair.youngs_modulus * width / (4 * (1 - pair.poisson**2))


def _tooth_profile_start(pair, which):
    """Roll angle, half thickness and height where the modelled tooth begins.

    The involute starts at the base circle; when the root circle lies above it
    (z > 41 for standard gears) the tooth begins at the root circle.
    """
    rb = pair.base_radius1 if which == 1 else pair.base_radius2
    rf = pair.root_radius1 if which == 1 else pair.root_radius2
    a2 = pair.half_base_tooth_angle(which)
    phi0 = np.sqrt(max(rf / rb, 1.0) ** 2 - 1.0)
    a = phi0 - a2
    h0 = rb * (phi0 * np.cos(a) - np.sin(a))
    y0 = rb * (np.cos(a) + phi0 * np.sin(a))
    return phi0, h0, y0


def _tooth_compliance(pair, which, phi_c, crack=None):
    """Bending + shear + axial compliance of one tooth per unit face width (m * m/N).

    ``phi_c`` is the roll angle of the contact point on this tooth's involute.
    A point of the involute with roll angle phi lies at half thickness
    h = rb (phi cos a - sin a) and height y = rb (cos a + phi sin a) above the
    centre, with a = phi - a2; the load at the contact makes the angle
    a1 = phi_c - a2 with the normal to the tooth centreline.
    """
    rb = pair.base_radius1 if which == 1 else pair.base_radius2
    a2 = pair.half_base_tooth_angle(which)
    phi0, h_root, _ = _tooth_profile_start(pair, which)
    rf = pair.root_radius1 if which == 1 else pair.root_radius2
    phi_c = np.asarray(phi_c, float)[..., None]
    # Gauss-Legendre nodes on [phi0, phi_c] along the involute ...
    half = (phi_c - phi0) / 2
    phi = phi0 + half * (_GAUSS_X + 1)
    w = half * _GAUSS_W
    a = phi - a2
    h = rb * (phi * np.cos(a) - np.sin(a))
    y = rb * (np.cos(a) + phi * np.sin(a))
    dy = rb * phi * np.cos(a) * w
    # ... and on the straight section from the root circle to the involute start.
    _, _, y0 = _tooth_profile_start(pair, which)
    y_root = np.sqrt(max(rf**2 - h_root**2, 0.0))
    if y0 > y_root:
        ys = y_root + (y0 - y_root) * (_GAUSS_X + 1) / 2
        shape = phi_c.shape[:-1] + ys.shape
        y = np.concatenate([np.broadcast_to(ys, shape), y], axis=-1)
        h = np.concatenate([np.full(shape, h_root), h], axis=-1)
        dy = np.concatenate([np.broadcast_to((y0 - y_root) / 2 * _GAUSS_W, shape), dy], axis=-1)
    a1 = phi_c - a2
    h_c = rb * (phi_c * np.cos(a1) - np.sin(a1))
    y_c = rb * (np.cos(a1) + phi_c * np.sin(a1))
    if crack is None:
        thick = 2 * h
    else:
        # Loaded side limited by the line through the crack tip parallel to the centreline.
        h_q = h_root - crack.depth * np.sin(np.deg2rad(crack.angle_deg))
        thick = h + np.minimum(h, h_q)
    E = pair.youngs_modulus
    G = E / (2 * (1 + pair.poisson))
    moment = (y_c - y) * np.cos(a1) - h_c * np.sin(a1)
    integrand = (
        12 * moment**2 / (E * thick**3)
        + 1.2 * np.cos(a1) ** 2 / (G * thick)
        + np.sin(a1) ** 2 / (E * thick)
    )
    return np.sum(integrand * dy, axis=-1) + _fillet_compliance(pair, which, y_c[..., 0], h_c[..., 0], a1[..., 0])


def _fillet_compliance(pair, which, y_c, h_c, a1):
    """Fillet-foundation compliance per unit face width (Sainsot et al. 2004)."""
    rf = pair.root_radius1 if which == 1 else pair.root_radius2
    r_bore = pair.bore_radius(which)
    _, h_root, _ = _tooth_profile_start(pair, which)
    theta_f = np.arcsin(h_root / rf)
    s_f = 2 * rf * theta_f
    h_f = rf / r_bore
    terms = np.array([1 / theta_f**2, h_f**2, h_f / theta_f, 1 / theta_f, h_f, 1.0])
    l_, m_, p_, q_ = _FILLET_COEFFS @ terms
    # distance from the root circle to where the load line crosses the centreline
    u_f = y_c - h_c * np.tan(a1) - rf
    ratio = u_f / s_f
    return np.cos(a1) ** 2 / pair.youngs_modulus * (l_ * ratio**2 + m_ * ratio + p_ * (1 + q_ * np.tan(a1) ** 2))


def _slices(pair, fault):
    """Face-width slices (width, crack, lost-contact interval in s) of the faulted tooth."""
    L = pair.face_width
    if fault is None:
        return [(L, None, None)]
    if isinstance(fault, RootCrack):
        out = [(fault.extent * L, fault, None)]
        if fault.extent < 1:
            out.append(((1 - fault.extent) * L, None, None))
        return out
    s_a, s_e = pair.start_of_contact, pair.end_of_contact
    if isinstance(fault, Spall):
        mid = s_a + fault.center * (s_e - s_a)
        lost = (mid - fault.length / 2, mid + fault.length / 2)
        return [(L - fault.width, None, None), (fault.width, None, lost)]
    if isinstance(fault, ToothChip):
        lost = (s_e - fault.lost_length, np.inf)
        out = [(fault.width_fraction * L, None, lost)]
        if fault.width_fraction < 1:
            out.append(((1 - fault.width_fraction) * L, None, None))
        return out
    raise ParameterError(f"Unknown fault {fault!r}; expected RootCrack, Spall, ToothChip or None.")


def tooth_pair_stiffness(pair: GearPair, angle: ArrayLike, *,
                         fault: RootCrack | Spall | ToothChip | None = None) -> np.ndarray:
    """Stiffness of one tooth pair as it rolls through the mesh (potential energy method).

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    angle : array_like
        Pinion rotation in rad since this pair entered contact; the pair is in
        contact for 0 <= angle < eps * 2 pi / z1.
    fault : RootCrack, Spall, ToothChip or None
        Fault on the pinion tooth of this pair.

    Returns
    -------
    k : ndarray, same shape as ``angle``
        Pair stiffness in N/m; 0 outside contact.
    """
    angle = np.asarray(angle, float)
    if fault is not None:
        fault.check(pair)
    s = pair.start_of_contact + pair.base_radius1 * angle
    in_contact = (s >= pair.start_of_contact) & (s < pair.end_of_contact)
    s_c = np.clip(s, pair.start_of_contact, pair.end_of_contact)
    phi1 = s_c / pair.base_radius1
    phi2 = (pair.line_of_action_length - s_c) / pair.base_radius2
    c_gear = _tooth_compliance(pair, 2, phi2)
    c_hertz = 4 * (1 - pair.poisson**2) / (np.pi * pair.youngs_modulus)
    k = np.zeros_like(s_c)
    healthy_c1 = None
    for width, crack, lost in _slices(pair, fault):
        if width <= 0:
            continue
        if crack is None:
            if healthy_c1 is None:
                healthy_c1 = _tooth_compliance(pair, 1, phi1)
            c1 = healthy_c1
        else:
            c1 = _tooth_compliance(pair, 1, phi1, crack=crack)
        k_slice = width / (c_hertz + c1 + c_gear)
        if lost is not None:
            k_slice = np.where((s_c >= lost[0]) & (s_c < lost[1]), 0.0, k_slice)
        k = k + k_slice
    return np.where(in_contact, k, 0.0)


def _pair_slots(pair, theta):
    """Split pinion angles into the two tooth-pair slots that may be in contact.

    Returns the local angle and pinion tooth index of the newer pair (slot A)
    and of the older pair (slot B), which entered one mesh period earlier.
    """
    step = 2 * np.pi / pair.z1
    x = np.mod(np.asarray(theta, float), 2 * np.pi) / step
    # a tolerance so that angles on a tooth boundary (up to rounding) count as its entry
    j_float = np.floor(x + 1e-9)
    u = np.clip(x - j_float, 0.0, None) * step
    j = j_float.astype(int) % pair.z1
    return (u, j), (u + step, (j - 1) % pair.z1)


def mesh_stiffness(pair: GearPair, theta: ArrayLike, *, fault: RootCrack | Spall | ToothChip | None = None,
                   method: str = "potential_energy", n_harmonics: int | None = None) -> np.ndarray:
    """Total mesh stiffness at pinion angles ``theta``.

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    theta : array_like
        Pinion rotation angle in rad; theta = 0 when pinion tooth 0 (the
        faulted one) enters contact.  Any shape.
    fault : RootCrack, Spall, ToothChip or None
        Fault on pinion tooth 0; it acts on that tooth's mesh interval,
        once per pinion revolution.
    method : {'potential_energy', 'rectangular'}, default='potential_energy'
    n_harmonics : int or None
        If given, return the Fourier series of that many mesh harmonics
        fitted to the healthy curve of ``method`` (seed 000 eq. 3); only for
        a healthy pair, whose curve is periodic in the mesh angle.

    Returns
    -------
    k : ndarray, same shape as ``theta``
        Mesh stiffness in N/m.
    """
    check_option("method", method, ("potential_energy", "rectangular"))
    theta = np.asarray(theta, float)
    if n_harmonics is not None:
        if fault is not None:
            raise ParameterError("n_harmonics applies to a healthy pair only (its curve repeats every mesh period).")
        n_harmonics = ensure_int("n_harmonics", n_harmonics, minimum=0)
        grid = np.arange(4096) * (2 * np.pi / pair.z1) / 4096
        coeffs = fit_fourier_series(mesh_stiffness(pair, grid, method=method), n_harmonics)
        return fourier_series(pair.z1 * theta, coeffs)
    if method == "rectangular":
        if fault is not None:
            raise ParameterError("Faults are modelled by the potential energy method only; use method='potential_energy'.")
        k_single, k_double = single_double_stiffness(pair)
        return rectangular_mesh_stiffness(theta, pair.z1, pair.contact_ratio, k_single, k_double)
    (ua, ja), (ub, jb) = _pair_slots(pair, theta)
    ka, kb = tooth_pair_stiffness(pair, ua), tooth_pair_stiffness(pair, ub)
    if fault is not None:
        # only tooth 0's own contact interval changes
        sel_a, sel_b = ja == 0, jb == 0
        ka[sel_a] = tooth_pair_stiffness(pair, ua[sel_a], fault=fault)
        kb[sel_b] = tooth_pair_stiffness(pair, ub[sel_b], fault=fault)
    return ka + kb


def single_double_stiffness(pair: GearPair, n: int = 2048) -> tuple[float, float]:
    """Mean potential-energy stiffness over the single- and the double-pair zones (N/m).

    Parameters
    ----------
    pair : GearPair
        The (healthy) gear pair.
    n : int, default=2048
        Points per mesh period.

    Returns
    -------
    k_single, k_double : float
        Mean stiffness in N/m over the single- and the double-contact zones.
    """
    step = 2 * np.pi / pair.z1
    u = (np.arange(n) + 0.5) * step / n
    k = mesh_stiffness(pair, u)
    double = u < (pair.contact_ratio - 1) * step
    return float(k[~double].mean()), float(k[double].mean())


def rectangular_mesh_stiffness(theta: ArrayLike, z1: int, contact_ratio: float, k_single: float,
                               k_double: float) -> np.ndarray:
    """Rectangular-wave mesh stiffness (seed 000, section 3.2).

    Within each mesh period 2 pi / z1 the first (eps - 1) of the period is
    double contact (``k_double``) and the rest single contact (``k_single``).

    Parameters
    ----------
    theta : array_like
        Pinion angle in rad.
    z1 : int
        Pinion tooth number.
    contact_ratio : float
        In (1, 2).
    k_single, k_double : float
        Stiffness in N/m.

    Returns
    -------
    ndarray of the shape of ``theta``, N/m.
    """
    if not 1 < contact_ratio < 2:
        raise ParameterError(f"contact_ratio must lie in (1, 2), got {contact_ratio}.")
    phase = np.mod(np.asarray(theta, float) * z1 / (2 * np.pi), 1.0)
    return np.where(phase < contact_ratio - 1, k_double, k_single)


def fit_fourier_series(values: np.ndarray, n_harmonics: int) -> np.ndarray:
    """Fourier coefficients of one period of a curve sampled uniformly.

    Parameters
    ----------
    values : ndarray of shape (n_points,)
        One period, sampled at phases 2 pi i / n_points.
    n_harmonics : int
        Number of harmonics to keep.

    Returns
    -------
    coeffs : ndarray of shape (2 * n_harmonics + 1,)
        ``[k0, a1, b1, a2, b2, ...]`` with
        k(phase) = k0 + sum a_i cos(i phase) + b_i sin(i phase).
    """
    values = np.asarray(values, float)
    n = values.size
    if n_harmonics >= n // 2:
        raise ParameterError(f"n_harmonics={n_harmonics} needs more than {2 * n_harmonics} samples per period, got {n}.")
    spec = np.fft.rfft(values) / n
    coeffs = [spec[0].real]
    for i in range(1, n_harmonics + 1):
        coeffs += [2 * spec[i].real, -2 * spec[i].imag]
    return np.asarray(coeffs)


def fourier_series(phase: ArrayLike, coeffs: ArrayLike) -> np.ndarray:
    """Evaluate k0 + sum a_i cos(i phase) + b_i sin(i phase) (see :func:`fit_fourier_series`).

    Parameters
    ----------
    phase : array_like
        Mesh phase in rad (2 pi per mesh period).
    coeffs : array_like of shape (2 n_harmonics + 1,)
        ``[k0, a1, b1, a2, b2, ...]`` as returned by :func:`fit_fourier_series`.

    Returns
    -------
    ndarray of the shape of ``phase``
        The series.
    """
    phase = np.asarray(phase, float)
    out = np.full(phase.shape, coeffs[0], dtype=float)
    for i in range(1, (len(coeffs) - 1) // 2 + 1):
        out += coeffs[2 * i - 1] * np.cos(i * phase) + coeffs[2 * i] * np.sin(i * phase)
    return out


def mesh_tables(pair: GearPair, *, fault: RootCrack | Spall | ToothChip | None = None, relief: TipRelief | None = None,
                n_per_mesh: int = 512, method: str = "potential_energy", n_harmonics: int | None = None,
                transition: float = 0.0) -> np.ndarray:
    """Per-revolution tables of the two tooth-pair slots, for the dynamics.

    Parameters
    ----------
    pair : GearPair
        The gear pair.
    fault : RootCrack, Spall, ToothChip or None
        Fault on pinion tooth 0.
    relief : TipRelief or None
        Profile modification; gives each pair's profile deviation e.
    n_per_mesh : int, default=512
        Table points per mesh period (the dynamics interpolates linearly).
    method, n_harmonics
        As in :func:`mesh_stiffness`.  Other than the potential energy
        method without ``n_harmonics``, the total stiffness goes in row 0
        (there are no separate pairs), and faults and relief are not allowed.
    transition : float, default=0.0
        Fraction of a mesh period over which every change is smoothed (Hann
        window): loaded teeth enter and leave contact gradually, through
        their deflection (extended contact), rather than in a step.

    Returns
    -------
    tables : ndarray of shape (4, z1 * n_per_mesh)
        Stiffness (N/m) and profile deviation (m) of the newer pair (rows 0, 2)
        and of the older pair (rows 1, 3) at pinion angles
        ``2 pi * arange(z1 * n_per_mesh) / (z1 * n_per_mesh)``.
    """
    n_per_mesh = ensure_int("n_per_mesh", n_per_mesh, minimum=16)
    n = pair.z1 * n_per_mesh
    theta = 2 * np.pi * np.arange(n) / n
    if method != "potential_energy" or n_harmonics is not None:
        if relief is not None:
            raise ParameterError("Tip relief needs the tooth pairs of method='potential_energy' without n_harmonics.")
        k = mesh_stiffness(pair, theta, fault=fault, method=method, n_harmonics=n_harmonics)
        zero = np.zeros(n)
        return _smooth(np.stack([k, zero, zero, zero]), transition, n_per_mesh)
    (ua, ja), (ub, jb) = _pair_slots(pair, theta)
    # healthy curve on one contact interval, reused for every healthy tooth
    k_healthy = _pair_curve(pair, n_per_mesh, None)
    idx_a = np.arange(n) % n_per_mesh
    ka, kb = k_healthy[idx_a], k_healthy[idx_a + n_per_mesh]
    if fault is not None:
        k_fault = _pair_curve(pair, n_per_mesh, fault.check(pair))
        ka = np.where(ja == 0, k_fault[idx_a], ka)
        kb = np.where(jb == 0, k_fault[idx_a + n_per_mesh], kb)
    if relief is None:
        ea = eb = np.zeros(n)
    else:
        relief.check(pair)
        s0, rb1 = pair.start_of_contact, pair.base_radius1
        ea = np.where(ka > 0, relief.deviation(pair, s0 + rb1 * ua), 0.0)
        eb = np.where(kb > 0, relief.deviation(pair, s0 + rb1 * ub), 0.0)
    return _smooth(np.stack([ka, kb, ea, eb]), transition, n_per_mesh)


@functools.lru_cache(maxsize=64)
def _pair_curve(pair, n_per_mesh, fault):
    """One tooth pair's stiffness over two mesh periods, read-only.

    Cached because a re-simulation with another relief, load or damping needs
    the same curve again: a two-signal re-simulation takes 0.77 of the time
    with the cache (``benchmarks/simulate.py --resimulate``).  Pair and fault
    are frozen dataclasses.
    """
    step = 2 * np.pi / pair.z1
    k = tooth_pair_stiffness(pair, np.arange(2 * n_per_mesh) * step / n_per_mesh, fault=fault)
    k.setflags(write=False)
    return k


def _smooth(tables, transition, n_per_mesh):
    """Circular Hann smoothing of the table rows over ``transition`` of a mesh period."""
    check_range("transition", transition, 0, 0.2)
    width = int(round(transition * n_per_mesh))
    if width < 3:
        return tables
    win = np.hanning(width + 2)[1:-1]
    kernel = np.zeros(tables.shape[-1])
    kernel[:width] = win / win.sum()
    kernel = np.roll(kernel, -(width // 2))
    n = tables.shape[-1]
    out = np.fft.irfft(np.fft.rfft(tables, axis=-1) * np.fft.rfft(kernel), n=n, axis=-1)
    # the kernel is positive: anything below zero is rounding, and a stiffness is never negative
    out[:2] = np.maximum(out[:2], 0.0)
    return out
