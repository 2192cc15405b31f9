"""Input-shaft speed and angle: from a tachometer, from a speed channel, or from the signal.

Speed is always the input-shaft rotation rate in Hz (revolutions per second)
and angle is always the cumulative input-shaft angle in revolutions.
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from scipy import signal as sps
from scipy.integrate import cumulative_trapezoid
from scipy.interpolate import CubicSpline, PchipInterpolator
from numpy.typing import ArrayLike

from .._validation import (
    ParameterError,
    as_signal,
    check_fs,
    check_option,
    check_range,
    ensure_int,
)
from ._docs import fill_doc
from ._spectra import _check_window

__all__ = ["speed_from_tach", "angle_from_tach", "angle_from_speed", "estimate_speed"]


# ----------------------------------------------------------------------------
# validation helpers specific to speed and tach input
# ----------------------------------------------------------------------------
def _check_pulses(p, name):
    p = np.asarray(p)
    if p.dtype == object or not np.issubdtype(p.dtype, np.number):
        raise TypeError(f"{name!r} must hold numeric pulse times in s, got dtype {p.dtype}.")
    p = p.astype(np.float64)
    if p.ndim != 1:
        raise ParameterError(f"{name!r} must be 1-D pulse times of one signal, got shape {p.shape}.")
    if p.size < 2:
        raise ParameterError(
            f"{name!r} holds {p.size} tach pulse(s); at least 2 pulses are needed to measure a "
            "period. Record a longer segment, or give the speed with 'speed' instead."
        )
    if not np.all(np.isfinite(p)):
        raise ParameterError(f"{name!r} holds non-finite pulse times (NaN or inf).")
    d = np.diff(p)
    if np.any(d <= 0):
        k = int(np.argmax(d <= 0))
        raise ParameterError(
            f"{name!r} must be strictly increasing pulse times, but pulse {k + 1} "
            f"({p[k + 1]:g} s) does not follow pulse {k} ({p[k]:g} s). Sort the pulses and "
            "remove duplicates."
        )
    return p


def _as_tach(tach_times, name="tach_times"):
    """Return ``(batch_shape, list of 1-D pulse arrays)`` for one or many signals."""
    if isinstance(tach_times, (list, tuple)) and len(tach_times) and all(
        np.ndim(item) == 1 for item in tach_times
    ):
        lengths = {len(item) for item in tach_times}
        if len(lengths) > 1:  # ragged: one 1-D array per signal
            pulses = [_check_pulses(p, f"{name}[{i}]") for i, p in enumerate(tach_times)]
            return (len(pulses),), pulses
    arr = np.asarray(tach_times)
    if arr.ndim == 0:
        raise ParameterError(
            f"{name!r} must be an array of pulse times of shape (n_pulses,) or (..., n_pulses), "
            "got a scalar; at least 2 pulses are needed."
        )
    batch = arr.shape[:-1]
    flat = arr.reshape(int(np.prod(batch, dtype=int)), arr.shape[-1])
    pulses = [
        _check_pulses(
            p, name if not batch else f"{name}[{', '.join(str(int(j)) for j in np.unravel_index(i, batch))}]"
        )
        for i, p in enumerate(flat)
    ]
    return batch, pulses


def _check_speed_positive(speed, name):
    if np.any(speed <= 0):
        idx = tuple(int(i) for i in np.argwhere(speed <= 0)[0])
        raise ParameterError(
            f"{name!r} must be strictly positive (input-shaft speed in Hz), got "
            f"{speed[idx]:g} at index {idx}. The angle must increase monotonically: "
            "order tracking cannot follow a shaft that stops or reverses; cut the "
            "record to the part where the shaft turns."
        )


def _broadcast_batch(batch_a, batch_b, name_a, name_b):
    try:
        return np.broadcast_shapes(tuple(batch_a), tuple(batch_b))
    except ValueError:
        raise ParameterError(
            f"The batch shapes of {name_a!r} {tuple(batch_a)} and {name_b!r} {tuple(batch_b)} "
            "do not broadcast. Give one per signal with matching leading axes, or a single one "
            "for all signals."
        ) from None


# ----------------------------------------------------------------------------
# tach
# ----------------------------------------------------------------------------
def _tach_speed_interp(p, ppr):
    """Speed (Hz) from one signal's pulses, as a callable of time."""
    f = 1.0 / (np.diff(p) * ppr)  # mean speed over each pulse interval
    tm = 0.5 * (p[1:] + p[:-1])  # = speed at the interval's midpoint for a linear ramp
    if f.size == 1:
        return lambda tt: np.full(np.shape(tt), f[0])
    pchip = PchipInterpolator(tm, f, extrapolate=True)
    # inside the pulse range: PCHIP through the midpoints (its end pieces cover the half
    # intervals to the first/last pulse); outside the pulse range: held constant.
    return lambda tt: pchip(np.clip(tt, p[0], p[-1]))


@fill_doc
def speed_from_tach(tach_times: ArrayLike | Sequence[ArrayLike], t: ArrayLike, *,
                    pulses_per_rev: int = 1) -> np.ndarray:
    """Input-shaft speed at the sample times, from tach pulse times.

    Each pulse interval gives the mean speed ``1 / (pulses_per_rev * dt)``
    over that interval, which is placed at the interval's midpoint (exact for
    a linearly changing speed). These values are interpolated to ``t`` with a
    shape-preserving cubic (PCHIP), so the speed is smooth, never overshoots
    the measured values, and reproduces a linear ramp exactly between the
    first and the last pulse. Outside the pulse range the speed is held at its
    value at the first or last pulse.

    Parameters
    ----------
    %(tach_times)s
    t : array_like of shape (n_times,) or (..., n_times)
        Sample times in s, on the same clock as ``tach_times`` (e.g.
        ``np.arange(n_times) / fs``).
    %(pulses_per_rev)s

    Returns
    -------
    speed : ndarray of shape (..., n_times)
        Input-shaft speed in Hz at ``t``, float64; the batch shape is the
        broadcast of those of ``tach_times`` and ``t``.

    Raises
    ------
    ParameterError
        If a tach holds fewer than 2 pulses, is not strictly increasing, or
        the batch shapes do not broadcast.

    See Also
    --------
    angle_from_tach : Cumulative angle from the same pulses.
    estimate_speed : Speed from the vibration signal itself (no tach).

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.order import speed_from_tach
    >>> # 10 -> 40 Hz in 2 s, angle 10 t + 7.5 t**2 rev: pulses where it is 0, 1, 2, ...
    >>> pulses = (-10 + np.sqrt(100 + 30 * np.arange(50))) / 15
    >>> t = np.linspace(0.2, 1.8, 5)
    >>> np.round(speed_from_tach(pulses, t), 6)
    array([13., 19., 25., 31., 37.])
    """
    ppr = ensure_int("pulses_per_rev", pulses_per_rev, minimum=1)
    batch_p, pulses = _as_tach(tach_times)
    t = as_signal(t, "t", min_samples=1).astype(np.float64, copy=False)
    batch = _broadcast_batch(batch_p, t.shape[:-1], "tach_times", "t")
    out = np.empty(batch + (t.shape[-1],))
    p_idx = np.arange(len(pulses)).reshape(batch_p) if batch_p else np.zeros((), int)
    p_idx = np.broadcast_to(p_idx, batch)
    t_b = np.broadcast_to(t, batch + (t.shape[-1],))
    for idx in np.ndindex(*batch):
        out[idx] = _tach_speed_interp(pulses[int(p_idx[idx])], ppr)(t_b[idx])
    return out


def _tach_angle_1d(p, tt, ppr, method, stacklevel):
    rev = np.arange(p.size) / ppr
    inside = (tt >= p[0]) & (tt <= p[-1])
    out = np.empty_like(tt, dtype=np.float64)
    if method == "linear" or p.size == 2:
        out[inside] = np.interp(tt[inside], p, rev)
    elif method == "cubic":
        out[inside] = CubicSpline(p, rev, bc_type="not-a-knot")(tt[inside])
        if np.any(np.diff(out[inside]) <= 0):
            warnings.warn(
                "The cubic-spline angle through the tach pulses is not monotonic between pulses "
                f"(pulse intervals range from {np.diff(p).min():.4g} s to "
                f"{np.diff(p).max():.4g} s); using method='pchip', which is monotone by "
                "construction, for this signal.",
                stacklevel=stacklevel,
            )
            method = "pchip"
    if method == "pchip" and p.size > 2:
        out[inside] = PchipInterpolator(p, rev)(tt[inside])
    # outside the pulses: extend at the speed held by speed_from_tach
    speed = _tach_speed_interp(p, ppr)
    before, after = tt < p[0], tt > p[-1]
    if np.any(before):
        out[before] = rev[0] + speed(p[0]) * (tt[before] - p[0])
    if np.any(after):
        out[after] = rev[-1] + speed(p[-1]) * (tt[after] - p[-1])
    period_first, period_last = p[1] - p[0], p[-1] - p[-2]
    if max(p[0] - tt.min() - period_first, tt.max() - p[-1] - period_last) > 0:
        warnings.warn(
            f"The sample times reach {max(p[0] - tt.min(), 0):.4g} s before the first tach pulse "
            f"and {max(tt.max() - p[-1], 0):.4g} s after the last (more than one pulse interval, "
            f"{period_first:.4g} s / {period_last:.4g} s); the angle there is extrapolated at "
            "constant speed and may drift.",
            stacklevel=stacklevel,
        )
    return out


def _angle_from_tach(tach_times, t, pulses_per_rev, method, stacklevel):
    ppr = ensure_int("pulses_per_rev", pulses_per_rev, minimum=1)
    check_option("method", method, ("cubic", "pchip", "linear"))
    batch_p, pulses = _as_tach(tach_times)
    t = as_signal(t, "t", min_samples=1).astype(np.float64, copy=False)
    if t.shape[-1] > 1 and np.any(np.diff(t, axis=-1) <= 0):
        raise ParameterError("'t' must be strictly increasing sample times in s.")
    batch = _broadcast_batch(batch_p, t.shape[:-1], "tach_times", "t")
    out = np.empty(batch + (t.shape[-1],))
    p_idx = np.arange(len(pulses)).reshape(batch_p) if batch_p else np.zeros((), int)
    p_idx = np.broadcast_to(p_idx, batch)
    t_b = np.broadcast_to(t, batch + (t.shape[-1],))
    for idx in np.ndindex(*batch):
        out[idx] = _tach_angle_1d(pulses[int(p_idx[idx])], t_b[idx], ppr, method, stacklevel + 1)
    return out


@fill_doc
def angle_from_tach(tach_times: ArrayLike | Sequence[ArrayLike], t: ArrayLike, *, pulses_per_rev: int = 1,
                    method: str = "cubic") -> np.ndarray:
    """Cumulative input-shaft angle at the sample times, from tach pulse times.

    The angle is exactly ``k / pulses_per_rev`` revolutions at pulse ``k``
    (so angle zero is the first pulse, the once-per-revolution reference of
    :func:`time_synchronous_average`) and interpolated in between. Before the
    first and after the last pulse it is extended at the constant speed of
    :func:`speed_from_tach`; a warning is given when that reaches more than
    one pulse interval.

    Parameters
    ----------
    %(tach_times)s
    t : array_like of shape (n_times,) or (..., n_times)
        Sample times in s, on the same clock as ``tach_times``, increasing.
    %(pulses_per_rev)s
    method : {'cubic', 'pchip', 'linear'}, default='cubic'
        Interpolation of the angle between pulses. ``'cubic'`` (not-a-knot
        cubic spline) is exact for a constant acceleration (error ~1e-6 rev
        on a 10 -> 40 Hz ramp) but can overshoot after abrupt speed changes;
        if it is not monotonic, ``'pchip'`` is used instead with a warning.
        ``'pchip'`` (monotone piecewise cubic Hermite) is monotone by
        construction, but its slopes at the pulses are less accurate (error
        ~1e-3 rev on the same ramp). ``'linear'`` gives a piecewise-constant
        speed.

    Returns
    -------
    angle : ndarray of shape (..., n_times)
        Input-shaft angle in revolutions (float64), increasing; the batch
        shape is the broadcast of those of ``tach_times`` and ``t``.

    Raises
    ------
    ParameterError
        If a tach holds fewer than 2 pulses or is not strictly increasing,
        ``t`` is not strictly increasing, or the batch shapes do not broadcast.

    Warns
    -----
    UserWarning
        If the sample times extend more than one pulse interval beyond the
        pulses, or the cubic angle is not monotonic (PCHIP is used then).

    See Also
    --------
    speed_from_tach, angle_from_speed, order_track

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.order import angle_from_tach
    >>> pulses = np.arange(5) / 25.0                   # 25 Hz, one pulse per rev
    >>> angle_from_tach(pulses, np.array([0.0, 0.02, 0.1, 0.16]))
    array([0. , 0.5, 2.5, 4. ])
    """
    return _angle_from_tach(tach_times, t, pulses_per_rev, method, stacklevel=3)


# ----------------------------------------------------------------------------
# speed channel
# ----------------------------------------------------------------------------
@fill_doc
def angle_from_speed(speed_hz: ArrayLike, fs: float, *, initial_angle: float = 0.0) -> np.ndarray:
    """Cumulative input-shaft angle from a per-sample speed, by trapezoidal integration.

    Parameters
    ----------
    speed_hz : array_like of shape (..., n_times)
        Input-shaft speed in Hz at each sample, strictly positive.
    %(fs)s
    initial_angle : float, default=0.0
        Angle of the first sample, in revolutions.

    Returns
    -------
    angle : ndarray of shape (..., n_times)
        Input-shaft angle in revolutions (float64), strictly increasing;
        ``angle[..., 0] == initial_angle``.

    Raises
    ------
    ParameterError
        If ``fs`` is missing or not positive, or any speed is <= 0.

    See Also
    --------
    angle_from_tach, order_track

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.order import angle_from_speed
    >>> angle_from_speed(np.full(5, 25.0), fs=100.0)
    array([0.  , 0.25, 0.5 , 0.75, 1.  ])
    """
    fs = check_fs(fs)
    initial_angle = check_range("initial_angle", initial_angle, unit="rev")
    speed = as_signal(speed_hz, "speed_hz", min_samples=1).astype(np.float64, copy=False)
    _check_speed_positive(speed, "speed_hz")
    return initial_angle + cumulative_trapezoid(speed, dx=1.0 / fs, axis=-1, initial=0.0)


# ----------------------------------------------------------------------------
# tacholess: ridge of a known order in the short-time spectrum
# ----------------------------------------------------------------------------
def _check_speed_range(speed_range):
    try:
        lo, hi = speed_range
    except (TypeError, ValueError):
        raise ParameterError(
            f"'speed_range' must be a pair (low, high) of input-shaft speeds in Hz, got {speed_range!r}."
        ) from None
    lo = check_range("speed_range[0]", lo, 0.0, None, low_inclusive=False, unit="Hz")
    hi = check_range("speed_range[1]", hi, 0.0, None, low_inclusive=False, unit="Hz")
    if hi <= lo:
        raise ParameterError(
            f"'speed_range' must be (low, high) with low < high, got ({lo:g}, {hi:g}) Hz."
        )
    return lo, hi


def _log_power_ratio(power, axis):
    """ln(power / median power) along ``axis``: ~0 on a noise floor, ~ln(SNR) on a tone."""
    med = np.median(power, axis=axis, keepdims=True)
    tiny = 1e-30 * (np.max(power) + 1e-300)
    return np.log((power + tiny) / (med + tiny))


def _viterbi(score, freqs, penalty):
    """Best path through ``score`` (n_frames, n_cand) with a quadratic jump cost.

    ``freqs`` are the candidate frequencies in the unit in which a jump of 1
    costs ``penalty``.
    """
    n_frames, n_cand = score.shape
    trans = penalty * (freqs[:, None] - freqs[None, :]) ** 2  # (to, from)
    acc = score[0].copy()
    back = np.empty((n_frames, n_cand), dtype=np.intp)
    for k in range(1, n_frames):
        cand = acc[None, :] - trans
        back[k] = np.argmax(cand, axis=1)
        acc = cand[np.arange(n_cand), back[k]] + score[k]
    path = np.empty(n_frames, dtype=np.intp)
    path[-1] = int(np.argmax(acc))
    for k in range(n_frames - 1, 0, -1):
        path[k - 1] = back[k, path[k]]
    return path


def _refine_peak(mag_frame, k, half_width):
    """Sub-bin peak near bin ``k``: local maximum within ``half_width`` bins, then a
    parabola through the log magnitudes of the three bins around it."""
    n = mag_frame.size
    a, b = max(k - half_width, 1), min(k + half_width, n - 2)
    if b < a:
        return float(k), 0.0
    j = a + int(np.argmax(mag_frame[a : b + 1]))
    ym, y0, yp = np.log(mag_frame[j - 1 : j + 2] + 1e-300)
    den = ym - 2 * y0 + yp
    delta = 0.5 * (ym - yp) / den if den < 0 else 0.0
    return j + float(np.clip(delta, -0.5, 0.5)), float(mag_frame[j]) ** 2


def _smooth_frames(values, width):
    """Hann-weighted moving average over ``width`` frames (about one window).

    The ends are padded by point reflection (``2 v[0] - v[k]``), which keeps a
    linear trend unbiased up to the last frame.
    """
    width = int(width)
    if width < 2 or values.size < 3:
        return values
    width += 1 - width % 2  # odd, so the average is centred
    half = min(width // 2, values.size - 1)
    w = np.hanning(2 * half + 3)[1:-1]
    w /= w.sum()
    padded = np.concatenate([
        2 * values[0] - values[half:0:-1], values, 2 * values[-1] - values[-2 : -half - 2 : -1]
    ])
    return np.convolve(padded, w, mode="valid")


def _frames_to_samples(t_frames, values, t, n_fit=4):
    """PCHIP through frame-centre values inside the frame range; outside, a least-squares
    line through the ``n_fit`` outermost frames (exact for a linear ramp)."""
    out = PchipInterpolator(t_frames, values, extrapolate=False)(t)
    before, after = t < t_frames[0], t > t_frames[-1]
    for mask, sl in ((before, slice(None, n_fit)), (after, slice(-n_fit, None))):
        if np.any(mask):
            slope, icpt = np.polyfit(t_frames[sl], values[sl], 1)
            out[mask] = slope * t[mask] + icpt
    return out


def _frame_ratios(xa, starts, length, nfft, order, n_harmonics, spr):
    """Measured / nominal order of the tracked component in angle-domain frames.

    Frames of ``length`` samples start at ``starts``; returns the ratio per
    frame (NaN where no peak stands 10x above the frame's median power) and
    the frame centres in samples.
    """
    win = sps.get_window("hann", length, fftbins=False)
    idx = np.asarray(starts)[:, None] + np.arange(length)[None, :]
    mag = np.abs(np.fft.rfft(xa[idx] * win, n=nfft, axis=-1))  # (n_frames, n_orders)
    d_o = spr / nfft  # order step of the grid
    half = max(int(0.45 / d_o), 1)  # search +-0.45 order: shaft sidebands lie at +-1
    ratio = np.full(len(starts), np.nan)
    for k, frame in enumerate(mag):
        num = den = 0.0
        floor = np.median(frame**2) + 1e-300
        for h in range(1, n_harmonics + 1):
            kk = int(round(h * order / d_o))
            if kk + half >= frame.size - 1:
                break
            pk, w = _refine_peak(frame, kk, half)
            if w > 10 * floor:
                num += w * pk * d_o / (h * order)
                den += w
        if den > 0:
            ratio[k] = num / den
    return ratio, np.asarray(starts) + (length - 1) / 2


def _refine_speed(x_row, fs, s, order, n_harmonics, refine_revs):
    """One angle-domain refinement pass of the speed ``s`` (n,) of signal ``x_row`` (n,).

    Resample with the current speed (which removes most of the chirp), take
    spectra of frames of ``refine_revs`` revolutions (a quarter-frame apart,
    plus half-length frames flush with both ends, so the unmeasured edges span
    only ``refine_revs / 4``), and read the residual order of the tracked
    component: the true speed is the current one times (measured order /
    nominal order). Between frame centres the refined values are joined by
    PCHIP; beyond the outermost centres the previous estimate is scaled by the
    outermost correction. Returns None when fewer than 2 frames can be
    measured.
    """
    from ._resample import _resample_rows  # local: _resample imports this module

    n = x_row.size
    t = np.arange(n) / fs
    ang = cumulative_trapezoid(s, dx=1.0 / fs, initial=0.0)
    spr = int(2 ** np.ceil(np.log2(4 * order * n_harmonics)))
    nseg = int(round(refine_revs * spr))
    n_grid = int(np.floor(ang[-1] * spr)) + 1
    if nseg > n_grid:
        return None
    grid = np.arange(n_grid) / spr
    xa = _resample_rows(x_row[None, :], ang[None, :], grid, spr, "cubic", True)[0]
    nfft = 4 * nseg
    hop = max(nseg // 4, 1)
    starts = list(range(0, n_grid - nseg + 1, hop))
    if starts[-1] != n_grid - nseg:
        starts.append(n_grid - nseg)
    r_main, c_main = _frame_ratios(xa, starts, nseg, nfft, order, n_harmonics, spr)
    short = nseg // 2
    r_edge, c_edge = _frame_ratios(xa, [0, n_grid - short], short, nfft, order, n_harmonics, spr)
    ratio = np.concatenate([r_edge[:1], r_main, r_edge[1:]])
    centre = np.concatenate([c_edge[:1], c_main, c_edge[1:]])
    ok = np.isfinite(ratio)
    ok[1:] &= np.diff(centre) > 0
    if ok.sum() < 2:
        return None
    t_c = np.interp(centre[ok] / spr, ang, t)
    out = PchipInterpolator(t_c, np.interp(t_c, t, s) * ratio[ok], extrapolate=False)(t)
    # beyond the outermost frame centres: keep the previous estimate's shape, scaled by the
    # correction measured at the outermost frame (no extrapolation of a curved profile)
    before, after = t < t_c[0], t > t_c[-1]
    out[before] = s[before] * ratio[ok][0]
    out[after] = s[after] * ratio[ok][-1]
    return out


@fill_doc
def estimate_speed(
    x: ArrayLike,
    fs: float,
    *,
    order: float,
    speed_range: tuple[float, float],
    nperseg: int | None = None,
    noverlap: int | None = None,
    zero_pad: int = 2,
    n_harmonics: int = 1,
    penalty: float = 0.1,
    refine: int = 2,
    refine_revs: float = 6.0,
    window: str | tuple = "hann",
) -> np.ndarray:
    """Tacholess input-shaft speed from the ridge of a known order (e.g. the mesh order).

    Two stages, after [1]_ and [2]_:

    1. **Ridge.** In the short-time Fourier transform
       (:func:`scipy.signal.stft`), each frame's power within the band
       ``order * speed_range`` is scored as ``ln(power / median power)``
       (summed over ``n_harmonics`` harmonics). A Viterbi tracker [3]_ picks
       the path of maximal summed score minus ``penalty`` times the squared
       shaft acceleration each step implies (in units of
       ``(speed_range[1] - speed_range[0])`` Hz per s), so the ridge cannot
       hop to another component or to noise. On the path each peak is
       refined to sub-bin precision by a parabola through the log magnitudes
       of the three bins around the local maximum; the frame values are
       smoothed over one window, divided by ``order`` and joined by PCHIP.
    2. **Angle-domain refinement** (``refine`` passes). The signal is
       resampled to the angle domain with the current estimate, which removes
       most of the chirp that smears the ridge of stage 1, and frames of
       ``refine_revs`` revolutions are searched within +-0.45 order of
       ``order`` (the shaft-order sidebands at +-1 are excluded). The ratio of
       the measured to the nominal order corrects the speed at each frame
       centre. This removes the bias that shaft-rate modulation sidebands
       cause in stage 1 when the ridge is smeared across them.

    Parameters
    ----------
    x : array_like of shape (..., n_times)
        Vibration signal; leading axes are a batch, each tracked on its own.
    %(fs)s
    order : float
        Order of the tracked component, in cycles per input-shaft revolution
        (the mesh order is the input gear's tooth count ``z1``). It must be
        the dominant component near ``order`` x speed.
    speed_range : tuple of float (low, high)
        Range of the input-shaft speed in Hz, ``0 < low < high``; the search
        band is ``order * speed_range`` and the result is clipped to it.
        Keep it tight enough that no other strong component (another mesh,
        a harmonic) falls in the band for long.
    nperseg : int or None, default=None
        STFT window in samples. ``None`` picks the smallest power of two with
        ``nperseg >= fs / speed_range[0]``: the window spans at least one
        revolution at the lowest speed, so the bin width does not exceed the
        lowest shaft speed and shaft-order sidebands fall at least one bin
        from the ridge. Shorten it for very fast speed changes (the ridge
        smears over ``nperseg / fs`` s).
    noverlap : int or None, default=None
        Overlap of the frames in samples; ``None`` gives ``3 * nperseg // 4``.
    zero_pad : int, default=2
        FFT length as a multiple of ``nperseg``.
    n_harmonics : int, default=1
        Harmonics of ``order`` used in the score and the refinement (use 2 or
        3 when the fundamental is weak); ``n_harmonics * order *
        speed_range[1]`` must stay below ``fs / 2``.
    penalty : float, default=0.1
        Weight of the jump cost of the tracker (see stage 1): a step at
        a shaft acceleration of ``(high - low)`` Hz/s costs ``penalty`` per
        frame, against scores of ~2-10 per frame for a clear ridge.
        0 gives a frame-by-frame maximum.
    refine : int, default=2
        Number of angle-domain refinement passes; 0 returns stage 1.
    refine_revs : float, default=6.0
        Revolutions per refinement frame (>= 1). Longer frames average out
        shaft-rate modulation better but resolve speed changes less: speed
        fluctuations faster than about one per ``refine_revs`` revolutions
        are smoothed out.
    %(window)s
        Used in stage 1.

    Returns
    -------
    speed : ndarray of shape (..., n_times)
        Estimated input-shaft speed in Hz at every sample (float64).

    Raises
    ------
    ParameterError
        If ``fs`` is missing, ``speed_range`` is not (low, high) with
        0 < low < high, the search band reaches ``fs / 2``, ``nperseg``
        exceeds the signal length or ``noverlap >= nperseg``.

    Warns
    -----
    UserWarning
        If the signal is shorter than the default ``nperseg`` (a single frame:
        constant speed), or covers fewer than ``refine_revs`` revolutions
        (refinement skipped).

    See Also
    --------
    speed_from_tach : Speed from tach pulses, when a tach is available.
    order_track : Resample to the angle domain with this speed.

    Notes
    -----
    **Edges.** No frame is centred on the outer half window, so the estimate
    there is extrapolated: in stage 1 along a least-squares line through the
    4 outermost frames (exact for a linear ramp); in stage 2, half-length
    frames flush with both ends measure the correction down to
    ``refine_revs / 4`` revolutions from the ends, and beyond that the
    outermost correction is held. The figures below include the edges.

    **Accuracy** (this package's tests, ``tests/order/test_order_speed.py``):
    synthetic run-up, z1 = 20, shaft 10 -> 40 Hz linearly in 2 s, fs =
    20 kHz, three mesh harmonics (amplitudes 1, 0.5, 0.3) phase-modulated at
    shaft order 1 (0.5-1 rad), white noise of standard deviation 1:
    over all samples, edges included, and 10 noise seeds, the relative error
    has a median of ~0.03 % (worst seed 0.04 %) and a 95th percentile of
    ~0.4 % (worst 0.7 %; acceptance bound 1 %); the largest errors, 1.5-3 %,
    sit in the outer ~1.5 revolutions, and the 95th percentile without the
    outer 0.1 s is ~0.16 %. Without refinement (``refine=0``): median ~0.2 %,
    95th percentile ~1.3 % (worst 1.7 %). A 2 s signal takes ~30 ms. A
    run-up at 60 Hz/s with noise of standard deviation 6 defeats stage 1
    with the default window; shorten ``nperseg`` there.

    **Cost.** The tracker is O(n_frames x n_candidates^2); candidates are
    max-pooled to at most 1024 per frame.

    References
    ----------
    .. [1] Bonnardot, F., El Badaoui, M., Randall, R. B., Danière, J.,
       Guillet, F. (2005). Use of the acceleration signal of a gearbox in
       order to perform angular resampling (with limited speed fluctuation).
       Mechanical Systems and Signal Processing, 19(4), 766-785.
    .. [2] Urbanek, J., Barszcz, T., Antoni, J. (2013). A two-step procedure
       for estimation of instantaneous rotational speed with large
       fluctuations. Mechanical Systems and Signal Processing, 38(1), 96-102.
    .. [3] Forney, G. D. (1973). The Viterbi algorithm. Proceedings of the
       IEEE, 61(3), 268-278.

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.order import estimate_speed
    >>> fs = 10_000.0
    >>> t = np.arange(20_000) / fs
    >>> theta = 15 * t + 2.5 * t**2                    # 15 -> 25 Hz in 2 s
    >>> x = np.cos(2 * np.pi * 20 * theta)
    >>> speed = estimate_speed(x, fs, order=20, speed_range=(10, 30))
    >>> bool(np.max(np.abs(speed / (15 + 5 * t) - 1)) < 0.01)
    True
    """
    fs = check_fs(fs)
    x = as_signal(x, "x")
    order = check_range("order", order, 0.0, None, low_inclusive=False, unit="cycles/rev")
    lo, hi = _check_speed_range(speed_range)
    n_harmonics = ensure_int("n_harmonics", n_harmonics, minimum=1)
    zero_pad = ensure_int("zero_pad", zero_pad, minimum=1)
    penalty = check_range("penalty", penalty, 0.0, None)
    refine = ensure_int("refine", refine, minimum=0)
    refine_revs = check_range("refine_revs", refine_revs, 1.0, None, unit="rev")
    if n_harmonics * order * hi >= fs / 2:
        raise ParameterError(
            f"The search band reaches {n_harmonics * order * hi:g} Hz "
            f"(n_harmonics={n_harmonics} x order={order:g} x speed_range[1]={hi:g} Hz), at or above "
            f"the Nyquist frequency fs/2 = {fs / 2:g} Hz. Lower speed_range[1] or n_harmonics, "
            "or track a lower order."
        )
    n = x.shape[-1]
    if nperseg is None:
        nperseg = int(2 ** np.ceil(np.log2(fs / lo)))
        if nperseg > n:
            warnings.warn(
                f"The signal ({n} samples) is shorter than the default nperseg={nperseg} "
                f"(one revolution at {lo:g} Hz); using nperseg={n}, a single frame, so the "
                "stage-1 speed is constant.",
                stacklevel=2,
            )
            nperseg = n
    else:
        nperseg = ensure_int("nperseg", nperseg, minimum=8)
        if nperseg > n:
            raise ParameterError(
                f"'nperseg' ({nperseg}) exceeds the signal length ({n} samples). Pass a smaller "
                "nperseg or a longer signal."
            )
    if noverlap is None:
        noverlap = 3 * nperseg // 4
    else:
        noverlap = ensure_int("noverlap", noverlap, minimum=0)
        if noverlap >= nperseg:
            raise ParameterError(
                f"'noverlap' ({noverlap}) must be less than 'nperseg' ({nperseg})."
            )
    win = _check_window(window, nperseg)
    nfft = zero_pad * nperseg

    batch = x.shape[:-1]
    xf = x.reshape(-1, n).astype(np.float64, copy=False)
    f_axis, t_frames, Z = sps.stft(
        xf, fs=fs, window=win, nperseg=nperseg, noverlap=noverlap, nfft=nfft,
        detrend=False, boundary=None, padded=False, axis=-1,
    )
    mag = np.abs(Z)  # (B, n_freq, n_frames)
    power = mag**2
    df = fs / nfft
    hop_s = (nperseg - noverlap) / fs
    k_lo, k_hi = int(np.floor(order * lo / df)), int(np.ceil(order * hi / df))
    k_hi = min(k_hi, mag.shape[1] - 2)
    pool = max(1, int(np.ceil((k_hi - k_lo + 1) / 1024)))  # candidates per tracker cell
    cand = np.arange(k_lo, k_hi + 1)
    cand_hz = cand * df
    n_cells = int(np.ceil(cand.size / pool))
    cell_hz = cand_hz[:: pool]
    t_samples = np.arange(n) / fs
    out = np.empty((xf.shape[0], n))
    skipped = False
    for b in range(xf.shape[0]):
        score = np.zeros((t_frames.size, cand.size))
        for h in range(1, n_harmonics + 1):
            band = slice(int(np.floor(h * k_lo)), min(int(np.ceil(h * k_hi)) + 1, mag.shape[1]))
            z = _log_power_ratio(power[b, band, :], axis=0)  # (n_band, n_frames)
            f_band = f_axis[band]
            score += np.stack([np.interp(h * cand_hz, f_band, z[:, k]) for k in range(z.shape[1])])
        if pool > 1:  # max-pool the candidates so the tracker stays O(1024^2) per frame
            padded = np.full((t_frames.size, n_cells * pool), -np.inf)
            padded[:, : cand.size] = score
            cells = padded.reshape(t_frames.size, n_cells, pool)
            best = np.argmax(cells, axis=2)
            score = np.take_along_axis(cells, best[..., None], axis=2)[..., 0]
        # a step is scored as the shaft acceleration it implies, in units of (hi - lo) per s
        path = _viterbi(score, cell_hz / (order * (hi - lo) * hop_s), penalty)
        f_est = np.empty(t_frames.size)
        for k, i in enumerate(path):
            k_peak = cand[i * pool + (best[k, i] if pool > 1 else 0)]
            num = den = 0.0
            for h in range(1, n_harmonics + 1):
                kk = int(round(h * k_peak))
                if kk >= mag.shape[1] - 1:
                    break
                pk, w = _refine_peak(mag[b, :, k], kk, half_width=zero_pad * h)
                num += w * pk / h
                den += w
            f_est[k] = (num / den if den > 0 else k_peak) * df
        sf = f_est / order
        if t_frames.size > 2:
            sf = _smooth_frames(sf, nperseg // (nperseg - noverlap))
        out[b] = sf[0] if t_frames.size == 1 else _frames_to_samples(t_frames, sf, t_samples)
        np.clip(out[b], lo, hi, out=out[b])
        for _ in range(refine):
            refined = _refine_speed(xf[b], fs, out[b], order, n_harmonics, refine_revs)
            if refined is None:
                skipped = True
                break
            out[b] = np.clip(refined, lo, hi)
    if skipped:
        warnings.warn(
            f"The angle-domain refinement was skipped for some signals: they cover fewer than "
            f"refine_revs={refine_revs:g} revolutions (or show no clear peak at order {order:g}); "
            "their speed is the stage-1 ridge estimate. Lower refine_revs or pass refine=0.",
            stacklevel=2,
        )
    return out.reshape(batch + (n,))
