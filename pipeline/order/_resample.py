"""Angle-domain resampling (computed order tracking)."""
from __future__ import annotations

import functools
import math
import warnings
from collections.abc import Sequence

import numpy as np
from scipy import signal as sps
from scipy.interpolate import BSpline, make_interp_spline
from numpy.typing import ArrayLike

from .._validation import ParameterError, as_signal, check_fs, check_option, check_range, ensure_int
from ._docs import fill_doc
from ._speed import _angle_from_tach, angle_from_speed

__all__ = ["order_track"]

# Anti-aliasing keeps orders up to this fraction of the angular Nyquist (samples_per_rev / 2).
_AA_PASS = 0.8


def _check_angle(angle, name="angle"):
    d = np.diff(angle, axis=-1)
    if np.any(d <= 0):
        idx = tuple(int(i) for i in np.argwhere(d <= 0)[0])
        raise ParameterError(
            f"{name!r} must be strictly increasing along the last axis (cumulative shaft angle "
            f"in revolutions), but it does not increase after index {idx}. The shaft must turn "
            "one way throughout: cut the record to where it does, or check the speed/tach input."
        )


class _RowValues:
    """Rows of ``x2d`` (B, n), sampled at integer indices, evaluated at fractional indices.

    The cubic splines (interpolating, not-a-knot) of all rows are solved in
    one call on first use: their coefficients are those of the rows solved
    one at a time, to the last bit, at a fraction of the cost.
    """

    def __init__(self, x2d, kind):
        self.x2d, self.kind, self._spline = x2d, kind, None

    def at(self, rows, u):
        """Values of ``rows`` (row indices; ``range(B)``: all) at the fractional indices ``u``, (len(rows), len(u))."""
        if self.kind == "linear":
            idx = np.arange(self.x2d.shape[1], dtype=np.float64)
            return np.stack([np.interp(u, idx, self.x2d[r]) for r in rows])
        if self._spline is None:
            self._spline = make_interp_spline(np.arange(self.x2d.shape[1], dtype=np.float64), self.x2d.T, k=3)
        s = self._spline
        if isinstance(rows, range) and len(rows) == self.x2d.shape[0]:  # every row at the same points
            return s(u).T
        # the B-spline basis at u is shared by the rows: evaluated once, each row's value is what it alone gives
        return BSpline.construct_fast(s.t, s.c[:, list(rows)], s.k)(u).T


@functools.lru_cache(maxsize=None)
def _decimation_filter(q):
    """The FIR of ``resample_poly(x, 1, q, window=('kaiser', 8.0))``, designed once per ``q`` (read-only)."""
    h = sps.firwin(20 * q + 1, 1.0 / q, window=("kaiser", 8.0))
    h.flags.writeable = False
    return h


def _resample_rows(x2d, angle2d, grid, spr, kind, antialias, values=None):
    """Resample rows of ``x2d`` (B, n) at angles ``grid`` (revolutions).

    ``angle2d`` is (B, n) or (1, n) (shared), strictly increasing. Where the
    slowest speed gives fewer than ``spr`` samples per revolution in time
    (undersampling), the row is first interpolated onto ``q * spr`` samples per
    revolution (no undersampling), low-passed in the order domain and decimated
    by ``q`` (polyphase FIR, zero delay), so the anti-alias cutoff follows the
    speed. ``values(rows, u)`` evaluates rows at fractional sample indices
    (by default :class:`_RowValues` of ``x2d``).
    """
    n_rows, n = x2d.shape
    values = _RowValues(x2d, kind).at if values is None else values
    out = np.empty((n_rows, grid.size))
    idx = np.arange(n, dtype=np.float64)
    shared = angle2d.shape[0] == 1
    groups = [range(n_rows)] if shared else [[b] for b in range(n_rows)]
    for rows in groups:
        ang = angle2d[0 if shared else rows[0]]
        # input samples per revolution at the slowest speed
        spr_in_max = 1.0 / float(np.min(np.diff(ang)))
        q = math.ceil(spr_in_max / spr) if antialias else 1
        if q <= 1:
            u = np.interp(grid, ang, idx)
            out[list(rows)] = values(rows, u)
            continue
        # fine grid: q points per output point, plus a margin for the decimation filter
        margin = 10 * q
        j = np.arange(-margin, grid.size * q + margin)
        fine = grid[0] + j / (q * spr)
        fine = np.clip(fine, ang[0], ang[-1])
        u = np.interp(fine, ang, idx)
        vals = values(rows, u)  # (R, n_fine)
        # the filter resample_poly would design for window=('kaiser', 8.0), designed once
        dec = sps.resample_poly(vals, 1, q, axis=-1, window=_decimation_filter(q), padtype="line")
        # resample_poly keeps sample 0 aligned: fine index margin + k*q -> dec index margin//q + k
        start = margin // q
        out[list(rows)] = dec[:, start : start + grid.size]
    return out


def _angle_grid(ang_rows, spr, whole_revs, stacklevel=3):
    """The output angles (revolutions) of a batch of angle rows (B, n): the whole revolutions common to all."""
    start = math.ceil(float(np.max(ang_rows[:, 0])) - 1e-9)
    end = float(np.min(ang_rows[:, -1]))
    span = end - start
    if whole_revs:
        n_revs = math.floor(span + 1e-9)
        n_out = n_revs * spr
    else:
        n_out = math.floor(span * spr + 1e-9) + 1
    if span < 1 or n_out < 2:
        raise ParameterError(
            f"The signal covers {span:.3g} whole revolution(s) from angle {start} rev (common "
            "range of the batch); order tracking needs at least one. Use a longer record, or "
            "check the speed/angle units (Hz and revolutions)."
        )
    per_row = ang_rows[:, -1] - ang_rows[:, 0]
    lost = 1 - (n_out / spr) / per_row
    if ang_rows.shape[0] > 1 and np.max(lost) > 0.05 + 1.0 / np.min(per_row) + 1.0 / spr:
        warnings.warn(
            f"The batch's angle ranges differ: cutting to the common {n_out / spr:.4g} revolutions "
            f"drops up to {100 * np.max(lost):.0f} % of a signal ({np.max(per_row):.4g} revolutions "
            "long). Track signals of different lengths separately to keep all of them.",
            stacklevel=stacklevel,
        )
    return start + np.arange(n_out) / spr


def track_rows(x2d: np.ndarray, angles: np.ndarray, samples_per_rev: int, *, interp: str = "cubic",
               antialias: bool = True, whole_revs: bool = True) -> list[tuple[np.ndarray, np.ndarray]]:
    """Order-track every row on its own angle grid, as :func:`order_track` does one row at a time.

    Row ``i`` gives what ``order_track(x2d[i], None, angle=angles[i], ...)``
    gives, to the last bit; the rows' cubic splines are solved in one call,
    and rows with identical angles (one constant speed) are evaluated and
    decimated together (the cost of order tracking a batch of signals at
    their own speeds).

    Parameters
    ----------
    x2d : ndarray of shape (n_rows, n_times)
        float64 signals, uniform in time.
    angles : ndarray of shape (n_rows, n_times)
        Input-shaft angle (revolutions) of every sample of every row,
        strictly increasing (not checked here).
    samples_per_rev, interp, antialias, whole_revs
        As :func:`order_track`.

    Returns
    -------
    list of (x_angle, angle)
        Per row, the resampled signal and its angles, as :func:`order_track`.
    """
    values = _RowValues(x2d, interp)
    n_rows = x2d.shape[0]
    out = [None] * n_rows
    for group in _same_angle_rows(angles):
        ang = angles[group[0] : group[0] + 1]
        grid = _angle_grid(ang, samples_per_rev, whole_revs)
        xa = _resample_rows(x2d[group], ang, grid, samples_per_rev, interp, antialias,
                            values=lambda rows, u, g=group: values.at(range(n_rows) if len(g) == n_rows else g, u))
        for j, i in enumerate(group):
            out[i] = (xa[j], grid)
    return out


def _same_angle_rows(angles):
    """Row indices of ``angles`` (B, n) grouped by identical rows (signals at one constant speed share a grid)."""
    groups: dict[bytes, list[int]] = {}
    for i, row in enumerate(np.ascontiguousarray(angles)):
        groups.setdefault(row.tobytes(), []).append(i)
    return list(groups.values())


@fill_doc
def order_track(
    x: ArrayLike,
    fs: float | None,
    *,
    speed: ArrayLike | None = None,
    angle: ArrayLike | None = None,
    tach: ArrayLike | Sequence[ArrayLike] | None = None,
    samples_per_rev_in: float | None = None,
    samples_per_rev: int = 256,
    pulses_per_rev: int = 1,
    interp: str = "cubic",
    antialias: bool = True,
    whole_revs: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Resample a signal from uniform time to uniform input-shaft angle (computed order tracking).

    The shaft angle at every sample comes from exactly one of ``speed``
    (integrated), ``angle`` (given), ``tach`` (pulses, see
    :func:`angle_from_tach`) or ``samples_per_rev_in`` (constant speed known
    only as input samples per revolution, no ``fs`` needed). The times at
    which the shaft passes the angles of a uniform grid are found by inverting
    the angle, and the signal is interpolated there.

    Parameters
    ----------
    x : array_like of shape (..., n_times)
        Signal sampled uniformly in time; leading axes are a batch.
    fs : float or None
        Sampling frequency in Hz. Required with ``speed`` or ``tach``; may be
        ``None`` with ``angle`` or ``samples_per_rev_in``.
    speed : array_like of shape (..., n_times), optional
        Input-shaft speed in Hz at every sample, > 0; batch shape broadcastable
        to that of ``x``.
    angle : array_like of shape (..., n_times), optional
        Input-shaft angle in revolutions at every sample, strictly increasing;
        batch shape broadcastable to that of ``x``.
    tach : array_like or sequence of 1-D arrays, optional
        Tach pulse times in s, measured from the first sample (sample ``i`` is
        at ``i / fs``): shape (n_pulses,) for all signals, or one array per
        signal. Angle zero is the first pulse.
    samples_per_rev_in : float, optional
        Input samples per input-shaft revolution, for a signal at constant
        speed whose ``fs`` is unknown (e.g. about 430 for the recorded GFD
        data). Angle zero is the first sample.
    samples_per_rev : int, default=256
        Samples per revolution of the output (>= 4); orders up to about
        ``0.8 * samples_per_rev / 2`` come through unattenuated.
    %(pulses_per_rev)s
        Used with ``tach`` only.
    interp : {'cubic', 'linear'}, default='cubic'
        Interpolation of the signal between its time samples. ``'cubic'`` (an
        interpolating cubic B-spline) has a flat passband to about a quarter
        of ``fs`` and little imaging; ``'linear'`` attenuates and images the
        upper half of the band (its response is a squared sinc) and is kept for
        speed and comparison. The angle itself is inverted linearly between
        samples, which is accurate because the angle is smooth at the scale of
        one sample.
    antialias : bool, default=True
        When the slowest speed gives more than ``samples_per_rev`` input
        samples per revolution (the output would undersample), interpolate
        first onto ``q * samples_per_rev`` per revolution (``q`` the smallest
        integer that avoids undersampling), low-pass in the order domain and
        decimate by ``q`` with a zero-delay polyphase FIR
        (:func:`scipy.signal.resample_poly`). The cutoff is thus fixed in
        orders (about 0.8 to 1.0 of ``samples_per_rev / 2``) and follows the
        speed, so no order below it is lost at high speed, as a fixed
        time-domain low-pass tuned to the lowest speed would do.
    whole_revs : bool, default=True
        Keep a whole number of revolutions (integer orders then fall on bins
        of :func:`order_spectrum`, and :func:`time_synchronous_average` uses
        every sample).

    Returns
    -------
    x_angle : ndarray of shape (..., n_angles)
        Signal at uniform angle, dtype of ``x``; batch shape is the broadcast
        of those of ``x`` and of the angle input.
    angle : ndarray of shape (n_angles,)
        Angle of each output sample in revolutions:
        ``start + np.arange(n_angles) / samples_per_rev`` with ``start`` the
        first whole revolution covered by every signal of the batch (0 for
        an angle starting at 0 or a tach), so ``x_angle[..., 0]`` lies on a
        once-per-revolution reference.

    Raises
    ------
    ParameterError
        If not exactly one of ``speed``, ``angle``, ``tach`` and
        ``samples_per_rev_in`` is given; ``fs`` is missing for ``speed`` or
        ``tach``; the speed is <= 0 or the angle not strictly increasing;
        shapes do not match; or the common range is shorter than one
        revolution.

    Warns
    -----
    UserWarning
        If signals of a batch cover different angle ranges and more than 5 %
        of one signal's revolutions are cut to the common range.

    See Also
    --------
    order_spectrum, envelope_order_spectrum, time_synchronous_average
    estimate_speed : A speed for ``speed=`` without a tach.

    Notes
    -----
    A batch shares one angle grid, so every signal is cut to the angle range
    common to all. The output begins at a whole revolution, so the first up
    to one revolution of each record may be dropped.

    References
    ----------
    .. [1] Fyfe, K. R., Munck, E. D. S. (1997). Analysis of computed order
       tracking. Mechanical Systems and Signal Processing, 11(2), 187-205.
    .. [2] Bonnardot, F., El Badaoui, M., Randall, R. B., Danière, J.,
       Guillet, F. (2005). Use of the acceleration signal of a gearbox in
       order to perform angular resampling (with limited speed fluctuation).
       Mechanical Systems and Signal Processing, 19(4), 766-785.

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.order import order_track
    >>> fs = 5000.0
    >>> t = np.arange(10_000) / fs
    >>> theta = 10 * t + 2.5 * t**2                    # 10 -> 20 Hz in 2 s
    >>> x = np.cos(2 * np.pi * 20 * theta)             # order 20
    >>> xa, ang = order_track(x, fs, speed=10 + 5 * t, samples_per_rev=64)
    >>> xa.shape, ang[:3]
    ((1856,), array([0.      , 0.015625, 0.03125 ]))
    >>> bool(np.allclose(xa[100:-100], np.cos(2 * np.pi * 20 * ang[100:-100]), atol=1e-3))
    True
    """
    x = as_signal(x, "x")
    n = x.shape[-1]
    spr = ensure_int("samples_per_rev", samples_per_rev, minimum=4)
    check_option("interp", interp, ("cubic", "linear"))
    given = {k: v for k, v in dict(speed=speed, angle=angle, tach=tach,
                                    samples_per_rev_in=samples_per_rev_in).items() if v is not None}
    if len(given) != 1:
        got = ", ".join(given) if given else "none"
        raise ParameterError(
            "Give exactly one of 'speed' (Hz per sample, needs fs), 'angle' (revolutions per "
            "sample), 'tach' (pulse times in s, needs fs) or 'samples_per_rev_in' (constant "
            f"speed, no fs needed); got {got}."
        )
    (source,) = given
    if source in ("speed", "tach") and fs is None:
        raise ParameterError(
            f"'fs' (sampling rate in Hz) is required to turn {source!r} into a shaft angle, but "
            "fs is None (unknown). If the speed is constant, pass samples_per_rev_in=<input "
            "samples per revolution> instead (about 430 for the GFD recordings) and work in "
            "orders; or pass the angle per sample with angle=."
        )
    if source == "speed":
        fs = check_fs(fs)
        sp = as_signal(speed, "speed")
        if sp.shape[-1] != n:
            raise ParameterError(
                f"'speed' must have one value per sample of 'x': last axis {sp.shape[-1]} != {n}."
            )
        ang = angle_from_speed(sp, fs)
    elif source == "angle":
        ang = as_signal(angle, "angle").astype(np.float64, copy=False)
        if ang.shape[-1] != n:
            raise ParameterError(
                f"'angle' must have one value per sample of 'x': last axis {ang.shape[-1]} != {n}."
            )
        _check_angle(ang)
    elif source == "tach":
        fs = check_fs(fs)
        ang = _angle_from_tach(tach, np.arange(n) / fs, pulses_per_rev, "cubic", stacklevel=3)
    else:
        spr_in = check_range("samples_per_rev_in", samples_per_rev_in, 0.0, None,
                             low_inclusive=False, unit="samples/rev")
        if spr_in < 2:
            raise ParameterError(
                f"'samples_per_rev_in' must be at least 2 samples per revolution, got {spr_in:g}."
            )
        ang = np.arange(n) / spr_in
    try:
        batch = np.broadcast_shapes(x.shape[:-1], ang.shape[:-1])
    except ValueError:
        raise ParameterError(
            f"The batch shapes of 'x' {x.shape[:-1]} and of the {source} {ang.shape[:-1]} do not "
            "broadcast; give one per signal with matching leading axes, or one for all."
        ) from None

    ang_rows = ang.reshape(-1, n)
    grid = _angle_grid(ang_rows, spr, whole_revs)
    n_out = grid.size

    x_b = np.broadcast_to(x, batch + (n,)).reshape(-1, n).astype(np.float64, copy=False)
    if ang_rows.shape[0] == 1:
        a_b = ang_rows
    else:
        a_b = np.broadcast_to(ang, batch + (n,)).reshape(-1, n)
    out = _resample_rows(x_b, a_b, grid, spr, interp, antialias)
    return out.reshape(batch + (n_out,)).astype(x.dtype, copy=False), grid
