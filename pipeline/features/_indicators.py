"""Gear condition indicators of a time-synchronous average (TSA), in the angle domain.

The input is the TSA ``x`` of one revolution of the gear under test, ``N``
samples per revolution, so FFT bin ``k`` is shaft order ``k`` and the mesh
harmonics of a gear with ``z`` teeth sit at bins ``k * z``. From its FFT come

* the regular signal ``y``: the mean, the mesh harmonics and their sidebands
  at shaft orders ``+-1 .. n_sidebands``;
* the difference signal ``d = x - y``;
* the residual signal ``r = x - (mean + mesh harmonics)``;

and on them the classical indicators FM0, FM4, M6A, M8A, NA4, NB4, energy
ratio, sideband level factor and sideband index (Stewart 1977; Zakrajsek
1993; Zakrajsek, Handschuh, Decker 1994; reviewed by Lebold et al. 2000), the
log sideband-to-mesh ratios of the first mesh harmonics, the level of each
mesh harmonic relative to the TSA's RMS, and envelope-order
band levels at chosen orders (e.g. bearing defect orders).

Degenerate signals
------------------
Indicators feed scalers and classifiers, so they stay finite:

* a normalised moment (FM4, M6A, M8A, NA4, NB4) of a signal whose standard
  deviation is below ``1e-10`` times that of ``x`` (e.g. ``d`` of a pure sum
  of mesh harmonics and sidebands) takes its Gaussian value, 3, 15 or 105:
  "nothing impulsive here", as the kurtosis of a constant in
  :mod:`gearpipe.features._time_domain`;
* amplitudes and RMS values in a denominator are floored at ``floor`` times
  the RMS of ``x`` (default ``1e-6``); when a denominator needs the floor (no
  mesh harmonic in the TSA: usually a wrong ``z`` or a TSA of the wrong
  shaft) a :class:`FlooredAmplitudeWarning` names how many records. An
  all-zero TSA gives 0 for FM0, ER, SLF, SI and the Gaussian values for the
  moments.
"""
from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .._validation import ParameterError, as_signal, check_range, ensure_int
from ._docs import fill_doc
from ._warnings import warn_external

__all__ = [
    "INDICATOR_NAMES",
    "FlooredAmplitudeWarning",
    "tsa_components",
    "gear_indicators",
    "reference_variances",
    "sideband_ratios",
    "sideband_ratio_names",
    "mean_sideband_ratios",
    "mean_sideband_ratio_names",
    "mesh_harmonic_levels",
    "mesh_level_names",
    "indicator_features",
    "envelope_order_bands",
    "envelope_band_names",
]

#: Column order of :func:`gear_indicators`.
INDICATOR_NAMES = ("FM0", "FM4", "M6A", "M8A", "NA4", "NB4", "ER", "SLF", "SI")

#: Standard deviation below ``_FLAT_RTOL * std(x)`` marks a flat signal.
_FLAT_RTOL = 1e-10
#: Moments of a Gaussian: the value given to a flat signal's normalised moments.
_GAUSSIAN_MOMENT = {4: 3.0, 6: 15.0, 8: 105.0}
_DEFAULT_FLOOR = 1e-6


class FlooredAmplitudeWarning(UserWarning):
    """A mesh amplitude or RMS in a denominator was below the floor and was replaced by it."""


# ---------------------------------------------------------------------------- helpers


def _prepare(tsa, axis, name="tsa", min_samples=4):
    """Validate once; return (float64 array with angle last, output dtype)."""
    arr = np.asarray(tsa)
    if arr.ndim == 0:
        as_signal(arr, name)  # raises the scalar error
    if not isinstance(axis, numbers.Integral) or isinstance(axis, bool):
        raise TypeError(f"'axis' must be an integer, got {axis!r}.")
    if not -arr.ndim <= axis < arr.ndim:
        raise ParameterError(f"'axis' ({axis}) is out of range for {name!r} with {arr.ndim} dimension(s).")
    arr = as_signal(np.moveaxis(arr, axis, -1), name, min_samples=min_samples)
    return arr.astype(np.float64, copy=False), arr.dtype


def _check_teeth(z, n, name="z"):
    z = ensure_int(name, z, minimum=1)
    if z > n // 2:
        raise ParameterError(
            f"The mesh order z={z} lies above the Nyquist order {n // 2} of a TSA with {n} samples per "
            "revolution. Check 'z' (teeth of the gear whose shaft the TSA follows) or resample with more "
            "samples per revolution."
        )
    return z


def _check_floor(floor):
    return check_range("floor", floor, 0.0, 1.0, low_inclusive=False)


def _amplitudes(spec, n):
    """Single-sided amplitude per order bin of an rfft over ``n`` samples."""
    amp = np.abs(spec) * (2.0 / n)
    amp[..., 0] /= 2.0
    if n % 2 == 0:
        amp[..., -1] /= 2.0
    return amp


def _mesh_bins(z, n):
    return np.arange(z, n // 2 + 1, z)


def _masks(z, n, n_sidebands):
    """Boolean rfft masks (mean + mesh, mean + mesh + sidebands)."""
    n_bins = n // 2 + 1
    mesh = np.zeros(n_bins, bool)
    mesh[0] = True
    mesh_bins = _mesh_bins(z, n)
    mesh[mesh_bins] = True
    regular = mesh.copy()
    for s in range(1, n_sidebands + 1):
        for side in (mesh_bins - s, mesh_bins + s):
            side = side[(side >= 1) & (side < n_bins)]
            regular[side] = True
    return mesh, regular


def _decompose(x, z, n_sidebands):
    """Spectrum, amplitudes, y, d, r of validated float64 ``x`` (..., N)."""
    n = x.shape[-1]
    spec = np.fft.rfft(x, axis=-1)
    mesh, regular = _masks(z, n, n_sidebands)
    y = np.fft.irfft(spec * regular, n=n, axis=-1)
    r = x - np.fft.irfft(spec * mesh, n=n, axis=-1)
    return spec, _amplitudes(spec, n), y, x - y, r


def _check_n_sidebands(n_sidebands, z):
    n_sidebands = ensure_int("n_sidebands", n_sidebands, minimum=0)
    if 2 * n_sidebands >= z:
        raise ParameterError(
            f"'n_sidebands' ({n_sidebands}) must be below z / 2 = {z / 2:g}: sidebands at +-{n_sidebands} "
            "shaft orders would reach those of the neighbouring mesh harmonic."
        )
    return n_sidebands


def _floored(value, floor_abs):
    """``max(value, floor_abs)`` and where the floor replaced a value of a signal that is not all zero."""
    low = value <= floor_abs
    # an all-zero signal has floor 0: use 1 so that 0 / 1 = 0
    return np.where(low, np.where(floor_abs > 0, floor_abs, 1.0), value), low & (floor_abs > 0)


def _warn_floored(what, low):
    if np.any(low):
        warn_external(
            f"{what} below the floor in {int(np.count_nonzero(low))} of {low.size} record(s) and replaced "
            "by it. Is 'z' the tooth count of the gear whose shaft the TSA follows?",
            FlooredAmplitudeWarning,
        )


def _normalised_moment(v, p, scale, ref_var=None):
    """``mean((v - mean v)**p) / var**(p/2)``, ``var`` from ``v`` or ``ref_var``.

    ``scale`` (...) is the standard deviation of the TSA: ``v`` with a
    standard deviation below ``_FLAT_RTOL * scale`` counts as flat.
    """
    dev = v - v.mean(axis=-1, keepdims=True)
    mp = np.mean(dev**p, axis=-1)
    if ref_var is not None:
        return mp / ref_var ** (p // 2)
    var = np.mean(dev * dev, axis=-1)
    flat = var <= (_FLAT_RTOL * scale) ** 2
    safe = np.where(flat, 1.0, var)
    return np.where(flat, _GAUSSIAN_MOMENT[p], mp / safe ** (p // 2))


def _nb4_band(band, z, n):
    if band is None:
        band = max(1, z // 2 - 1)
    band = ensure_int("band", band, minimum=1)
    if band >= z:
        raise ParameterError(
            f"'band' ({band} shaft orders each side of the mesh order) must be below z={z}, so that the "
            "band-pass stays above order 0."
        )
    return z - band, min(z + band, n // 2)


def _envelope(spec, n, lo, hi):
    """|analytic signal| of the rfft bins lo..hi (inclusive) of a length-``n`` signal."""
    full = np.zeros(spec.shape[:-1] + (n,), complex)
    full[..., lo : hi + 1] = 2.0 * spec[..., lo : hi + 1]
    if n % 2 == 0 and hi == n // 2:
        full[..., hi] /= 2.0  # the Nyquist bin is its own mirror
    return np.abs(np.fft.ifft(full, axis=-1))


def _variances(r, env):
    return np.stack([r.var(axis=-1), env.var(axis=-1)], axis=-1)


def _out(values, dtype):
    return np.asarray(values).astype(dtype, copy=False)


# ---------------------------------------------------------------------------- public


@fill_doc
def tsa_components(tsa: ArrayLike, z: int, *, n_sidebands: int = 1,
                   axis: int = -1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Regular, difference and residual signals of a time-synchronous average.

    Parameters
    ----------
    %(tsa)s
    %(z)s
    n_sidebands : int, default=1
        Sidebands kept in the regular signal: shaft orders
        ``k * z +- 1 .. n_sidebands`` of every mesh harmonic (1 is the
        literature's "first-order sidebands"). Must be below ``z / 2``.
    %(axis_angle)s

    Returns
    -------
    regular : ndarray of shape (..., N)
        ``y``: the mean, the mesh harmonics and their sidebands.
    difference : ndarray of shape (..., N)
        ``d = x - y``.
    residual : ndarray of shape (..., N)
        ``r = x - (mean + mesh harmonics)``.

    All three keep the axes (and ``axis``) of ``tsa``, in its floating dtype.

    Raises
    ------
    ParameterError
        If ``tsa`` holds non-finite values or fewer than 4 samples, ``z`` lies
        above the Nyquist order, or ``n_sidebands >= z / 2``.
    TypeError
        If ``z`` or ``n_sidebands`` is not an integer.

    See Also
    --------
    gear_indicators : The indicators computed on these signals.

    Notes
    -----
    The components are exact FFT masks of ``x``: ``y + d == x`` and the
    masked orders are removed completely (the TSA holds whole revolutions,
    so every shaft order falls on a bin). The mean (order 0) belongs to
    ``y`` and to the mesh part, so ``d`` and ``r`` have zero mean. Some
    authors also remove the low shaft orders (1, 2) from ``d`` and ``r``
    [2]_; here they stay, as the indicator definitions of [1]_ have them.

    References
    ----------
    %(refs_zakrajsek_lebold)s

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.features import tsa_components
    >>> theta = np.arange(256) / 256
    >>> x = (1 + 0.2 * np.cos(2 * np.pi * theta)) * np.cos(2 * np.pi * 20 * theta)
    >>> y, d, r = tsa_components(x, 20)
    >>> bool(np.allclose(y, x)), bool(np.allclose(d, 0))
    (True, True)
    >>> bool(np.allclose(r, 0.2 * np.cos(2 * np.pi * theta) * np.cos(2 * np.pi * 20 * theta)))
    True
    """
    x, dtype = _prepare(tsa, axis)
    z = _check_teeth(z, x.shape[-1])
    n_sidebands = _check_n_sidebands(n_sidebands, z)
    _, _, y, d, r = _decompose(x, z, n_sidebands)
    return tuple(np.moveaxis(_out(v, dtype), -1, axis) for v in (y, d, r))


@fill_doc
def reference_variances(tsa: ArrayLike, z: int, *, band: int | None = None, axis: int = -1) -> np.ndarray:
    """Per-record variances of the residual and of the mesh-band envelope (NA4 / NB4 denominators).

    Average them over the records that define "normal" (the healthy
    training records, or the run so far) and pass the mean as
    ``reference_variance`` to :func:`gear_indicators`.

    Parameters
    ----------
    %(tsa)s
    %(z)s
    band : int or None, default=None
        Half-width of the NB4 band-pass in shaft orders, as for
        :func:`gear_indicators`.
    %(axis_angle)s

    Returns
    -------
    ndarray of shape (..., 2)
        Column 0: the variance (mean squared deviation, in the squared unit
        of ``tsa``) of the residual ``r``; column 1: that of the envelope of
        ``x`` band-passed around the mesh order.

    Raises
    ------
    ParameterError
        As for :func:`gear_indicators`.

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.features import gear_indicators, reference_variances
    >>> rng = np.random.default_rng(0)
    >>> theta = np.arange(256) / 256
    >>> healthy = np.cos(2 * np.pi * 20 * theta) + 0.1 * rng.standard_normal((8, 256))
    >>> ref = reference_variances(healthy, 20).mean(axis=0)
    >>> gear_indicators(healthy, 20, reference_variance=ref).shape
    (8, 9)
    """
    x, dtype = _prepare(tsa, axis)
    n = x.shape[-1]
    z = _check_teeth(z, n)
    lo, hi = _nb4_band(band, z, n)
    spec, _, _, _, r = _decompose(x, z, 0)
    return _out(_variances(r, _envelope(spec, n, lo, hi)), dtype)


@fill_doc
def gear_indicators(tsa: ArrayLike, z: int, *, reference_variance: str | ArrayLike | None = None,
                    band: int | None = None, n_sidebands: int = 1, floor: float = _DEFAULT_FLOOR,
                    axis: int = -1) -> np.ndarray:
    """FM0, FM4, M6A, M8A, NA4, NB4, energy ratio, sideband level factor and sideband index.

    With ``x`` the TSA, ``A(k)`` the amplitude of shaft order ``k`` in it,
    ``y, d, r`` from :func:`tsa_components`, ``N`` the samples per
    revolution and ``e`` the envelope of ``x`` band-passed to the orders
    ``z - band .. z + band``:

    * ``FM0 = (max x - min x) / sum_k A(k z)`` [3]_, over all mesh harmonics
      below the Nyquist order;
    * ``FM4 = N sum (d - mean d)^4 / (sum (d - mean d)^2)^2``, the kurtosis
      of ``d`` [1]_; ``M6A`` and ``M8A`` the same with the 6th and 8th
      moments (``N^2``, ``N^3`` in front, the sum of squares to the power 3
      and 4) [5]_;
    * ``NA4 = N sum (r - mean r)^4 / [(1/M) sum_j sum_i (r_ij - mean r_j)^2]^2``
      [1]_: the 4th moment of ``r`` over the squared residual variance
      averaged over ``M`` records. With ``reference_variance=None`` (one
      record) it is the kurtosis of ``r``;
    * ``NB4``: the same on ``e`` [4]_;
    * ``ER = rms(d) / rms(y - mean y)``, the energy ratio [2]_;
    * ``SLF = (A(z - 1) + A(z + 1)) / rms(x - mean x)``, the sideband level
      factor (over the standard deviation of the TSA) [2]_;
    * ``SI = (A(z - 1) + A(z + 1)) / 2``, the sideband index [2]_.

    All but SI are level-free (a gain on ``x`` leaves them unchanged); SI is
    in the unit of ``x``.

    Parameters
    ----------
    %(tsa)s
    %(z)s
    reference_variance : None, 'run' or array_like of shape (2,) or (..., 2), default=None
        Denominators of NA4 and NB4: the variance of the residual (column 0)
        and of the envelope (column 1) averaged over the reference records,
        e.g. ``reference_variances(healthy_tsa, z).mean(axis=0)`` (the trend
        aware form of [1]_: NA4 rises above 3 as the residual grows beyond
        its healthy level). ``None`` uses each record's own variance (the
        kurtosis). ``'run'`` treats axis 0 of the batch as the records of
        one run in time order and divides record ``j`` by the variances
        averaged over records ``0 .. j``, as in [1]_.
    band : int or None, default=None
        Half-width of the NB4 band-pass, in shaft orders each side of the
        mesh order ``z``; ``None`` uses ``max(1, z // 2 - 1)``. Must be below
        ``z``; orders above the Nyquist order are dropped.
    n_sidebands : int, default=1
        Sidebands in the regular signal (see :func:`tsa_components`).
    floor : float, default=1e-6
        Floor of the amplitudes and RMS values in denominators, relative to
        ``rms(x - mean x)`` (see the module's notes), in (0, 1].
    %(axis_angle)s

    Returns
    -------
    ndarray of shape (..., 9)
        The indicators in the order of :data:`INDICATOR_NAMES`, in the
        floating dtype of ``tsa``.

    Raises
    ------
    ParameterError
        If ``tsa`` holds non-finite values or fewer than 4 samples, ``z + 1``
        lies above the Nyquist order, ``band`` is not below ``z``,
        ``reference_variance`` is not positive or does not broadcast to
        (..., 2), or ``'run'`` is asked for with 1-D ``tsa``.

    Warns
    -----
    FlooredAmplitudeWarning
        When the mesh amplitudes (FM0) or the regular signal (ER) of a
        record fall below the floor.

    See Also
    --------
    tsa_components, reference_variances, sideband_ratios

    Notes
    -----
    FM4 of a signal with only mesh harmonics and first-order sidebands is 3
    by the flat-signal convention of the module (``d`` is zero). The
    kurtosis of Gaussian noise is 3 and of a single sinusoid 1.5; a fault on
    one or two teeth makes ``d`` and ``r`` impulsive and raises FM4 and NA4.

    References
    ----------
    %(refs_zakrajsek_lebold)s
    .. [3] Stewart, R. M. (1977). Some useful data analysis techniques for
       gearbox diagnostics. Report MHM/R/10/77, Machine Health Monitoring
       Group, Institute of Sound and Vibration Research, Southampton.
    .. [4] Zakrajsek, J. J., Handschuh, R. F., Decker, H. J. (1994).
       Application of fault detection techniques to spiral bevel gear fatigue
       data. NASA TM-106467.
    .. [5] Martin, H. R. (1989). Statistical moment analysis as a means of
       surface damage detection. Proc. 7th International Modal Analysis
       Conference, 1016-1021.

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.features import INDICATOR_NAMES, gear_indicators
    >>> theta = np.arange(512) / 512
    >>> x = (1 + 0.2 * np.cos(2 * np.pi * theta)) * np.cos(2 * np.pi * 20 * theta)
    >>> x[100] += 1.0                                  # an impulse on one tooth
    >>> ind = dict(zip(INDICATOR_NAMES, gear_indicators(x, 20)))
    >>> bool(ind["FM4"] > 100), round(float(ind["SI"]), 3)
    (True, 0.101)
    """
    x, dtype = _prepare(tsa, axis)
    n = x.shape[-1]
    z = _check_teeth(z, n)
    if z + 1 > n // 2:
        raise ParameterError(
            f"The sideband z + 1 = {z + 1} lies above the Nyquist order {n // 2} of a TSA with {n} samples "
            "per revolution; resample with more samples per revolution."
        )
    n_sidebands = _check_n_sidebands(n_sidebands, z)
    floor = _check_floor(floor)
    lo, hi = _nb4_band(band, z, n)

    spec, amp, y, d, r = _decompose(x, z, n_sidebands)
    env = _envelope(spec, n, lo, hi)
    ref = _reference(reference_variance, _variances(r, env), x.shape[:-1])

    sx = x.std(axis=-1)
    floor_abs = floor * sx
    mesh_sum, low_mesh = _floored(amp[..., _mesh_bins(z, n)].sum(axis=-1), floor_abs)
    rms_y, low_y = _floored(y.std(axis=-1), floor_abs)
    _warn_floored("The sum of mesh amplitudes (FM0) or the RMS of the regular signal (ER) is", low_mesh | low_y)
    fm0 = np.ptp(x, axis=-1) / mesh_sum
    fm4 = _normalised_moment(d, 4, sx)
    m6a = _normalised_moment(d, 6, sx)
    m8a = _normalised_moment(d, 8, sx)
    na4 = _normalised_moment(r, 4, sx, None if ref is None else ref[..., 0])
    nb4 = _normalised_moment(env, 4, sx, None if ref is None else ref[..., 1])
    er = np.sqrt(np.mean(d * d, axis=-1)) / rms_y
    sb = amp[..., z - 1] + amp[..., z + 1]
    slf = sb / np.where(sx > 0, sx, 1.0)
    si = sb / 2.0
    return _out(np.stack([fm0, fm4, m6a, m8a, na4, nb4, er, slf, si], axis=-1), dtype)


def _reference(reference_variance, variances, batch_shape):
    """The (..., 2) denominators of NA4 / NB4, or None for the records' own variances."""
    if reference_variance is None:
        return None
    if isinstance(reference_variance, str):
        if reference_variance != "run":
            raise ParameterError(
                f"Invalid value for the 'reference_variance' parameter: {reference_variance!r}. Use None, "
                "'run', or an array of shape (2,) or (..., 2) of variances."
            )
        if len(batch_shape) == 0:
            raise ParameterError(
                "reference_variance='run' needs a batch of records along axis 0 of 'tsa' (time order); "
                "got a single record."
            )
        counts = np.arange(1, batch_shape[0] + 1).reshape((-1,) + (1,) * len(batch_shape))
        return np.cumsum(variances, axis=0) / counts
    ref = np.asarray(reference_variance, dtype=np.float64)
    if ref.ndim == 0 or ref.shape[-1] != 2:
        raise ParameterError(
            f"'reference_variance' must have shape (2,) or (..., 2) (residual and envelope variance), got "
            f"shape {ref.shape}. Use reference_variances(tsa_train, z).mean(axis=0)."
        )
    if not np.all(np.isfinite(ref)) or np.any(ref <= 0):
        raise ParameterError(f"'reference_variance' must be finite and positive, got {ref.tolist()}.")
    try:
        return np.broadcast_to(ref, batch_shape + (2,))
    except ValueError:
        raise ParameterError(
            f"'reference_variance' of shape {ref.shape} does not broadcast to the batch shape "
            f"{batch_shape} + (2,) of 'tsa'."
        ) from None


def _check_orders(name, values, low, high):
    if isinstance(values, numbers.Number):
        values = (values,)
    try:
        values = tuple(values)
    except TypeError:
        raise TypeError(f"{name!r} must be a sequence of integers, got {values!r}.") from None
    if not values:
        raise ParameterError(f"{name!r} must not be empty.")
    out = []
    for v in values:
        v = ensure_int(name, v, minimum=low)
        if high is not None and v > high:
            raise ParameterError(f"{name!r} holds {v}, above the largest allowed, {high}.")
        out.append(v)
    return tuple(out)


def sideband_ratio_names(harmonics: Sequence[int] = (1, 2, 3, 4),
                         sidebands: Sequence[int] = (1, 2, 3)) -> tuple[str, ...]:
    """Column names of :func:`sideband_ratios`: ``'log_sbr_h{k}_s{s}'``, harmonic-major.

    Parameters
    ----------
    harmonics : sequence of int, default=(1, 2, 3, 4)
        Mesh harmonics, as passed to :func:`sideband_ratios`.
    sidebands : sequence of int, default=(1, 2, 3)
        Sideband spacings in shaft orders, as passed to :func:`sideband_ratios`.

    Returns
    -------
    tuple of str
        One name per column.

    Examples
    --------
    >>> from gearpipe.features import sideband_ratio_names
    >>> sideband_ratio_names((1, 2), (1,))
    ('log_sbr_h1_s1', 'log_sbr_h2_s1')
    """
    return tuple(f"log_sbr_h{k}_s{s}" for k in harmonics for s in sidebands)


@fill_doc
def sideband_ratios(tsa: ArrayLike, z: int, *, harmonics: Sequence[int] = (1, 2, 3, 4),
                    sidebands: Sequence[int] = (1, 2, 3), floor: float = _DEFAULT_FLOOR, axis: int = -1) -> np.ndarray:
    """Log sideband-to-mesh ratios of the mesh harmonics of a TSA.

    ``log10((A(k z - s) + A(k z + s)) / A(k z))`` for each harmonic ``k`` and
    sideband spacing ``s`` (shaft orders), ``A`` the amplitude spectrum of
    the TSA. An amplitude modulation of depth ``m`` by the shaft,
    ``(1 + m cos(2 pi s theta)) cos(2 pi k z theta)``, gives sidebands of
    ``m / 2`` each and a ratio of ``log10(m)``. The ratios are level-free
    (a gain or a transfer path that is flat over a few shaft orders cancels)
    and track the modulation a local tooth fault adds once per revolution,
    so they separate crack severities across speeds and loads.

    Parameters
    ----------
    %(tsa)s
    %(z)s
    harmonics : sequence of int, default=(1, 2, 3, 4)
        Mesh harmonics ``k`` (orders ``k z``); ``k z + max(sidebands)`` must
        not exceed the Nyquist order ``N // 2``.
    sidebands : sequence of int, default=(1, 2, 3)
        Sideband spacings ``s`` in shaft orders, each below ``z / 2`` (so that
        a sideband belongs to one harmonic).
    floor : float, default=1e-6
        Amplitudes below ``floor * rms(x - mean x)`` are raised to it, so that
        a missing sideband or mesh harmonic gives a finite ratio (bounded by
        about ``+-log10(2 / floor)``); a mesh harmonic below it also raises
        :class:`FlooredAmplitudeWarning`.
    %(axis_angle)s

    Returns
    -------
    ndarray of shape (..., len(harmonics) * len(sidebands))
        The log10 ratios (dimensionless), harmonic-major, named by
        :func:`sideband_ratio_names`.

    Raises
    ------
    ParameterError
        If a sideband lies above the Nyquist order, a spacing is not below
        ``z / 2``, or ``tsa`` is invalid.

    Warns
    -----
    FlooredAmplitudeWarning
        When a mesh harmonic's amplitude is below the floor.

    See Also
    --------
    gear_indicators : SLF and SI are the unnormalised first-harmonic forms.

    References
    ----------
    .. [1] Randall, R. B. (1982). A new method of modeling gear faults.
       Journal of Mechanical Design, 104(2), 259-267 (sidebands of the mesh
       harmonics from amplitude and phase modulation).
    .. [2] Lebold, M., et al. (2000). Review of vibration analysis methods
       for gearbox diagnostics and prognostics. Proc. 54th MFPT, 623-634.

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.features import sideband_ratios
    >>> theta = np.arange(256) / 256
    >>> x = (1 + 0.1 * np.cos(2 * np.pi * theta)) * np.cos(2 * np.pi * 20 * theta)
    >>> np.round(sideband_ratios(x, 20, harmonics=(1,), sidebands=(1,)), 6)
    array([-1.])
    """
    x, dtype = _prepare(tsa, axis)
    n = x.shape[-1]
    z = _check_teeth(z, n)
    harmonics = _check_orders("harmonics", harmonics, 1, None)
    sidebands = _check_orders("sidebands", sidebands, 1, None)
    if 2 * max(sidebands) >= z:
        raise ParameterError(
            f"'sidebands' must be below z / 2 = {z / 2:g} shaft orders, got {max(sidebands)}: a sideband "
            "that far belongs as much to the neighbouring mesh harmonic."
        )
    top = max(harmonics) * z + max(sidebands)
    if top > n // 2:
        raise ParameterError(
            f"Order {top} (harmonic {max(harmonics)} of z={z} plus sideband {max(sidebands)}) lies above the "
            f"Nyquist order {n // 2} of a TSA with {n} samples per revolution. Use fewer 'harmonics' or "
            "more samples per revolution."
        )
    floor = _check_floor(floor)
    amp = _amplitudes(np.fft.rfft(x, axis=-1), n)
    floor_abs = (floor * x.std(axis=-1))[..., None]
    kz = np.array(harmonics) * z
    mesh, low = _floored(amp[..., kz], floor_abs)
    _warn_floored(f"A mesh-harmonic amplitude (harmonics {harmonics}) is", low.any(axis=-1))
    cols = []
    for i, k in enumerate(kz):
        for s in sidebands:
            sb = np.maximum(amp[..., k - s] + amp[..., k + s], floor_abs[..., 0])
            sb = np.where(sb > 0, sb, 1.0)  # an all-zero TSA: log10(1 / 1) = 0
            cols.append(np.log10(sb / mesh[..., i]))
    return _out(np.stack(cols, axis=-1), dtype)


@fill_doc
def indicator_features(tsa: ArrayLike, z: int, *, harmonics: Sequence[int] = (1, 2, 3, 4),
                       sidebands: Sequence[int] = (1, 2, 3), reference_variance: str | ArrayLike | None = None,
                       band: int | None = None, n_sidebands: int = 1, floor: float = _DEFAULT_FLOOR,
                       axis: int = -1) -> tuple[np.ndarray, tuple[str, ...]]:
    """The indicator family of a TSA in one table: :func:`gear_indicators` then :func:`sideband_ratios`.

    Parameters
    ----------
    %(tsa)s
    %(z)s
    harmonics : sequence of int, default=(1, 2, 3, 4)
        Mesh harmonics of :func:`sideband_ratios`.
    sidebands : sequence of int, default=(1, 2, 3)
        Sideband spacings of :func:`sideband_ratios`, in shaft orders.
    reference_variance : None, 'run' or array_like of shape (..., 2), default=None
        NA4 / NB4 denominators, as for :func:`gear_indicators`.
    band : int or None, default=None
        NB4 band half-width in shaft orders, as for :func:`gear_indicators`.
    n_sidebands : int, default=1
        Sidebands of the regular signal, as for :func:`gear_indicators`.
    floor : float, default=1e-6
        Relative amplitude floor, as for :func:`gear_indicators`.
    %(axis_angle)s

    Returns
    -------
    values : ndarray of shape (..., 9 + len(harmonics) * len(sidebands))
        The indicators, in the floating dtype of ``tsa``.
    names : tuple of str
        :data:`INDICATOR_NAMES` followed by :func:`sideband_ratio_names`.

    Raises
    ------
    ParameterError
        As for :func:`gear_indicators` and :func:`sideband_ratios`.

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.features import indicator_features
    >>> theta = np.arange(256) / 256
    >>> x = (1 + 0.1 * np.cos(2 * np.pi * theta)) * np.cos(2 * np.pi * 20 * theta)
    >>> values, names = indicator_features(x, 20, harmonics=(1,), sidebands=(1, 2))
    >>> names[-2:], values.shape
    (('log_sbr_h1_s1', 'log_sbr_h1_s2'), (11,))
    """
    ind = gear_indicators(tsa, z, reference_variance=reference_variance, band=band, n_sidebands=n_sidebands,
                          floor=floor, axis=axis)
    sbr = sideband_ratios(tsa, z, harmonics=harmonics, sidebands=sidebands, floor=floor, axis=axis)
    return np.concatenate([ind, sbr], axis=-1), INDICATOR_NAMES + sideband_ratio_names(harmonics, sidebands)


def mean_sideband_ratio_names(sidebands: Sequence[int] = (1, 2, 3)) -> tuple[str, ...]:
    """Column names of :func:`mean_sideband_ratios`: ``'log_sbr_mean_s{s}'`` then ``'log_sbr_mean'``.

    Parameters
    ----------
    sidebands : sequence of int, default=(1, 2, 3)
        Sideband spacings in shaft orders.

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> from gearpipe.features import mean_sideband_ratio_names
    >>> mean_sideband_ratio_names((1, 2))
    ('log_sbr_mean_s1', 'log_sbr_mean_s2', 'log_sbr_mean')
    """
    return tuple(f"log_sbr_mean_s{s}" for s in sidebands) + ("log_sbr_mean",)


@fill_doc
def mean_sideband_ratios(tsa: ArrayLike, z: int, *, harmonics: Sequence[int] = (1, 2, 3, 4),
                         sidebands: Sequence[int] = (1, 2, 3), floor: float = _DEFAULT_FLOOR,
                         axis: int = -1) -> np.ndarray:
    """Log sideband-to-mesh ratios averaged over the mesh harmonics.

    For each sideband spacing ``s``, the mean over the harmonics ``k`` of
    ``log10((A(k z - s) + A(k z + s)) / A(k z))`` (:func:`sideband_ratios`),
    and, last, the mean over ``k`` of ``log10(sum_s (A(k z - s) + A(k z + s)) / A(k z))``.

    A structural resonance amplifies the harmonics near it, and which ones
    depends on the speed; a ratio summed over amplitudes follows the
    resonant harmonics, while the mean of the logarithms weighs every
    harmonic alike. On the default simulation (crack depths 0.25, 0.5, 0.75
    at 20-40 Hz) the mean log ratio moves 0.12 decades with the speed
    within a severity and 0.32 between neighbouring severities; the ratio
    of summed amplitudes moves 0.32 with the speed.

    Parameters
    ----------
    %(tsa)s
    %(z)s
    harmonics : sequence of int, default=(1, 2, 3, 4)
        Mesh harmonics averaged over.
    sidebands : sequence of int, default=(1, 2, 3)
        Sideband spacings, in shaft orders.
    floor : float, default=1e-6
        Relative amplitude floor, as for :func:`sideband_ratios`.
    %(axis_angle)s

    Returns
    -------
    ndarray of shape (..., len(sidebands) + 1)
        Columns :func:`mean_sideband_ratio_names`.

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.features import mean_sideband_ratios
    >>> u = np.arange(256) / 256
    >>> tsa = sum((1 + 0.1 * np.cos(2 * np.pi * u)) * np.cos(2 * np.pi * k * 20 * u) for k in (1, 2))
    >>> np.round(mean_sideband_ratios(tsa, 20, harmonics=(1, 2), sidebands=(1,)), 3)  # log10(0.1)
    array([-1., -1.])
    """
    harmonics, sidebands = tuple(harmonics), tuple(sidebands)
    r = sideband_ratios(tsa, z, harmonics=harmonics, sidebands=sidebands, floor=floor, axis=axis)
    return _ratio_means(r, len(harmonics), len(sidebands)).astype(
        np.result_type(np.asarray(tsa).dtype, np.float32), copy=False)


def _ratio_means(ratios: np.ndarray, n_harmonics: int, n_sidebands: int) -> np.ndarray:
    """:func:`mean_sideband_ratios` from the output of :func:`sideband_ratios` (harmonic-major, last axis).

    Returns float64 of shape (..., n_sidebands + 1).
    """
    r = np.moveaxis(np.asarray(ratios, dtype=np.float64), -1, 0)
    r = r.reshape((n_harmonics, n_sidebands) + r.shape[1:])
    per_s = r.mean(axis=0)
    total = np.log10((10.0 ** r).sum(axis=1)).mean(axis=0)
    return np.moveaxis(np.concatenate([per_s, total[None]], axis=0), 0, -1)


def mesh_level_names(harmonics: Sequence[int] = (1, 2, 3, 4)) -> tuple[str, ...]:
    """Column names of :func:`mesh_harmonic_levels`: ``'mesh_level_h{k}'``.

    Parameters
    ----------
    harmonics : sequence of int, default=(1, 2, 3, 4)
        Mesh harmonics ``k``.

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> from gearpipe.features import mesh_level_names
    >>> mesh_level_names((1, 2))
    ('mesh_level_h1', 'mesh_level_h2')
    """
    return tuple(f"mesh_level_h{k}" for k in harmonics)


@fill_doc
def mesh_harmonic_levels(tsa: ArrayLike, z: int, *, harmonics: Sequence[int] = (1, 2, 3, 4),
                         floor: float = _DEFAULT_FLOOR, axis: int = -1) -> np.ndarray:
    """Level of each mesh harmonic of a TSA relative to the TSA's RMS, in decades.

    ``log10(A(k z) / rms(x - mean x))`` for each harmonic ``k``, ``A`` the
    amplitude spectrum of the TSA ``x``. A pure mesh tone gives
    ``log10(sqrt 2) = 0.15``. The levels describe the shape of the
    transmission error's harmonic series, which a profile correction (tip
    relief) changes at the same load whatever the speed; a gain cancels,
    but a transmission path weighs each harmonic by its response at
    ``k z f_shaft``, so across speeds they are compared through a healthy
    reference measured at the same condition (``projection='reference'``).

    Parameters
    ----------
    %(tsa)s
    %(z)s
    harmonics : sequence of int, default=(1, 2, 3, 4)
        Mesh harmonics ``k``; ``k z`` must not exceed the Nyquist order ``N // 2``.
    floor : float, default=1e-6
        Amplitudes below ``floor * rms(x - mean x)`` are raised to it (a
        missing harmonic gives about ``log10(floor)``, finite).
    %(axis_angle)s

    Returns
    -------
    ndarray of shape (..., len(harmonics))
        The log10 levels (dimensionless), named by :func:`mesh_level_names`;
        0 for an all-zero TSA.

    Raises
    ------
    ParameterError
        If a harmonic lies above the Nyquist order or ``tsa`` is invalid.

    References
    ----------
    .. [1] Welbourn, D. B. (1979). Fundamental knowledge of gear noise: a
       survey. Proc. Conf. Noise and Vibration of Engines and Transmissions,
       IMechE (the transmission error's harmonics as the source of mesh
       vibration).

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.features import mesh_harmonic_levels
    >>> u = np.arange(256) / 256
    >>> x = np.cos(2 * np.pi * 20 * u) + 0.1 * np.cos(2 * np.pi * 40 * u)
    >>> np.round(mesh_harmonic_levels(x, 20, harmonics=(1, 2)), 3)
    array([ 0.148, -0.852])
    """
    x, dtype = _prepare(tsa, axis)
    n = x.shape[-1]
    z = _check_teeth(z, n)
    harmonics = _check_orders("harmonics", harmonics, 1, None)
    if max(harmonics) * z > n // 2:
        raise ParameterError(
            f"Order {max(harmonics) * z} (harmonic {max(harmonics)} of z={z}) lies above the Nyquist order "
            f"{n // 2} of a TSA with {n} samples per revolution. Use fewer 'harmonics' or more samples per revolution.")
    floor = _check_floor(floor)
    amp = _amplitudes(np.fft.rfft(x, axis=-1), n)
    rms = x.std(axis=-1)[..., None]
    level = np.maximum(amp[..., np.array(harmonics) * z], floor * rms)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(rms > 0, np.log10(level / np.where(rms > 0, rms, 1.0)), 0.0)
    return _out(out, dtype)


def envelope_band_names(orders: Sequence[float]) -> tuple[str, ...]:
    """Column names of :func:`envelope_order_bands`: ``'env_o{order:g}'``.

    Parameters
    ----------
    orders : sequence of float
        Centre orders, as passed to :func:`envelope_order_bands`.

    Returns
    -------
    tuple of str
        One name per column.

    Examples
    --------
    >>> from gearpipe.features import envelope_band_names
    >>> envelope_band_names((3.57, 5.43))
    ('env_o3.57', 'env_o5.43')
    """
    return tuple(f"env_o{float(o):g}" for o in orders)


@fill_doc
def envelope_order_bands(x_angle: ArrayLike, samples_per_rev: float, orders: Sequence[float], *,
                         half_width: float = 0.5, band: tuple[float, float] | None = None,
                         axis: int = -1) -> np.ndarray:
    """Share of the envelope's RMS in narrow bands around chosen orders (e.g. bearing defect orders).

    The envelope-order spectrum ``E`` of the signal (optionally band-passed
    first, :func:`gearpipe.order.envelope_order_spectrum`) gives, for each
    order ``o``, ``sqrt(sum_{|f - o| <= half_width} E(f)^2 / sum_f E(f)^2)``:
    the fraction of the RMS of the envelope (its mean removed) that lies
    within ``+-half_width`` of ``o``. A modulation at ``o`` that dominates
    the envelope gives values near 1, none gives values near
    ``sqrt(bins in band / all bins)``. The value is level-free and, unlike a
    sum of amplitudes over the band, does not depend on how many bins the
    window's main lobe spreads a line over.

    Parameters
    ----------
    x_angle : array_like of shape (..., n_angles)
        Signal sampled uniformly in shaft angle (e.g. from
        :func:`gearpipe.order.order_track`); leading axes are a batch.
    samples_per_rev : float
        Samples per revolution of ``x_angle`` (samples/rev).
    orders : sequence of float
        Centre orders of the bands, in cycles per revolution, each with
        ``half_width < order`` and ``order + half_width`` below the Nyquist
        order ``samples_per_rev / 2``.
    half_width : float, default=0.5
        Half-width of each band in orders; each band must hold at least one
        bin of the spectrum (resolution ``1 / n_revs``).
    band : tuple of float (low, high) or None, default=None
        Pass band in orders before the envelope, as for
        :func:`gearpipe.order.envelope_order_spectrum` (e.g. a resonance
        excited by the impacts); ``None`` uses the whole signal.
    %(axis_angle)s

    Returns
    -------
    ndarray of shape (..., len(orders))
        The RMS fractions in [0, 1], named by :func:`envelope_band_names`,
        in the floating dtype of ``x_angle``. A signal with a constant
        envelope gives 0.

    Raises
    ------
    ParameterError
        If an order band lies outside (0, Nyquist), holds no bin, or as for
        :func:`gearpipe.order.envelope_order_spectrum`.

    See Also
    --------
    gearpipe.order.envelope_order_spectrum

    References
    ----------
    .. [1] Randall, R. B., Antoni, J. (2011). Rolling element bearing
       diagnostics: a tutorial. Mechanical Systems and Signal Processing,
       25(2), 485-520.

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.features import envelope_order_bands
    >>> theta = np.arange(128 * 32) / 128
    >>> x = (1 + 0.5 * np.cos(2 * np.pi * 3 * theta)) * np.cos(2 * np.pi * 20 * theta)
    >>> np.round(envelope_order_bands(x, 128, (3.0, 7.0), band=(10, 30)), 2)
    array([1., 0.])
    """
    from ..order import envelope_order_spectrum

    x, dtype = _prepare(x_angle, axis, name="x_angle", min_samples=2)
    half_width = check_range("half_width", half_width, 0.0, None, low_inclusive=False, unit="orders")
    spr = check_range("samples_per_rev", samples_per_rev, 0.0, None, low_inclusive=False, unit="samples/rev")
    if isinstance(orders, numbers.Number):
        orders = (orders,)
    orders = tuple(check_range("orders", o, 0.0, None, low_inclusive=False, unit="orders") for o in orders)
    if not orders:
        raise ParameterError("'orders' must not be empty.")
    amp, freqs = envelope_order_spectrum(x, spr, band=band)
    power = amp.astype(np.float64) ** 2
    total = power.sum(axis=-1)
    safe = np.where(total > 0, total, 1.0)
    cols = []
    for o in orders:
        if o - half_width <= 0 or o + half_width >= spr / 2:
            raise ParameterError(
                f"The band {o:g} +- {half_width:g} orders must lie within (0, {spr / 2:g}) (the Nyquist order)."
            )
        sel = np.abs(freqs - o) <= half_width
        if not np.any(sel):
            raise ParameterError(
                f"The band {o:g} +- {half_width:g} orders holds no bin of the envelope spectrum (resolution "
                f"{freqs[1]:g} orders). Widen 'half_width' or use more revolutions."
            )
        cols.append(np.sqrt(power[..., sel].sum(axis=-1) / safe))
    return _out(np.stack(cols, axis=-1), dtype)
