"""Angle-domain analysis: order spectrum, envelope order spectrum, time-synchronous average."""
from __future__ import annotations

import numbers

import numpy as np
from scipy import signal as sps
from numpy.typing import ArrayLike

from .._validation import ParameterError, as_signal, check_range, ensure_int
from ._docs import fill_doc

__all__ = ["order_spectrum", "envelope_order_spectrum", "time_synchronous_average"]


def _check_spr(samples_per_rev):
    return check_range("samples_per_rev", samples_per_rev, 0.0, None, low_inclusive=False,
                       unit="samples/rev")


def _check_window(window, n):
    """The window as an array of length ``n``; ParameterError for an unknown window."""
    try:
        return sps.get_window(window, n, fftbins=True)
    except (ValueError, TypeError) as err:
        raise ParameterError(
            f"Invalid value for the 'window' parameter: {window!r} ({err}). Use a name of "
            "scipy.signal.get_window, e.g. 'hann', 'hamming', 'blackmanharris', or "
            "('kaiser', 8.0)."
        ) from None


def _amplitude_spectrum(x, spr, window):
    n = x.shape[-1]
    w = _check_window(window, n)
    spec = np.fft.rfft(x * w.astype(x.dtype, copy=False), axis=-1)
    amp = np.abs(spec) * (2.0 / np.sum(w))
    amp[..., 0] /= 2.0
    if n % 2 == 0:
        amp[..., -1] /= 2.0
    return amp.astype(x.dtype, copy=False), np.fft.rfftfreq(n, 1.0 / spr)


@fill_doc
def order_spectrum(x_angle: ArrayLike, samples_per_rev: float, *,
                   window: str | tuple = "hann") -> tuple[np.ndarray, np.ndarray]:
    """Amplitude spectrum of an angle-domain signal, against order.

    Parameters
    ----------
    %(x_angle)s
    %(samples_per_rev)s
    %(window)s

    Returns
    -------
    %(spectrum_returns)s

    Raises
    ------
    ParameterError
        If ``samples_per_rev`` is not positive, ``x_angle`` holds non-finite
        values or fewer than 2 samples, or the window is unknown.

    See Also
    --------
    order_track : Produces ``x_angle`` from a time signal.
    envelope_order_spectrum

    Notes
    -----
    The dtype of ``x_angle`` (float32 or float64) is kept. The mean is not
    removed; the order-0 bin holds it.

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.order import order_spectrum
    >>> theta = np.arange(64 * 32) / 64                # 32 revolutions, 64 samples/rev
    >>> amp, orders = order_spectrum(2.0 * np.cos(2 * np.pi * 20 * theta), 64)
    >>> float(orders[np.argmax(amp)]), round(float(amp.max()), 6)
    (20.0, 2.0)
    """
    x = as_signal(x_angle, "x_angle")
    spr = _check_spr(samples_per_rev)
    return _amplitude_spectrum(x, spr, window)


@fill_doc
def envelope_order_spectrum(x_angle: ArrayLike, samples_per_rev: float, *, band: tuple[float, float] | None = None,
                            window: str | tuple = "hann", filter_order: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Order spectrum of the Hilbert envelope, optionally of an order band only.

    The signal is band-pass filtered in the order domain (zero-phase
    Butterworth, :func:`scipy.signal.sosfiltfilt`) when ``band`` is given,
    its envelope is the magnitude of the analytic signal
    (:func:`scipy.signal.hilbert`), and the envelope minus its mean goes
    through :func:`order_spectrum`. An amplitude modulation
    ``(1 + m cos(2 pi k theta)) * carrier`` shows as a peak of height ``m``
    (times the carrier amplitude) at order ``k``, e.g. at order 1 for a
    once-per-revolution modulation of the mesh by a local tooth fault.

    Parameters
    ----------
    %(x_angle)s
    %(samples_per_rev)s
    band : tuple of float (low, high) or None, default=None
        Pass band in orders, ``0 < low < high < samples_per_rev / 2``, e.g.
        ``(z1 - 5, z1 + 5)`` around the mesh order; ``None`` uses the whole
        signal.
    %(window)s
    filter_order : int, default=4
        Order of the Butterworth band-pass (applied forward and backward).

    Returns
    -------
    %(spectrum_returns)s

    Raises
    ------
    ParameterError
        If ``band`` is not (low, high) within (0, samples_per_rev / 2), or as
        for :func:`order_spectrum`.

    See Also
    --------
    order_spectrum

    References
    ----------
    .. [1] Randall, R. B., Antoni, J. (2011). Rolling element bearing
       diagnostics: a tutorial. Mechanical Systems and Signal Processing,
       25(2), 485-520 (envelope analysis, section 3).

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.order import envelope_order_spectrum
    >>> theta = np.arange(128 * 32) / 128
    >>> x = (1 + 0.5 * np.cos(2 * np.pi * theta)) * np.cos(2 * np.pi * 20 * theta)
    >>> amp, orders = envelope_order_spectrum(x, 128, band=(15, 25))
    >>> float(orders[np.argmax(amp)]), round(float(amp.max()), 2)
    (1.0, 0.5)
    """
    x = as_signal(x_angle, "x_angle")
    spr = _check_spr(samples_per_rev)
    filter_order = ensure_int("filter_order", filter_order, minimum=1)
    if band is not None:
        try:
            lo, hi = band
        except (TypeError, ValueError):
            raise ParameterError(
                f"'band' must be a pair (low, high) of orders or None, got {band!r}."
            ) from None
        lo = check_range("band[0]", lo, 0.0, None, low_inclusive=False, unit="orders")
        hi = check_range("band[1]", hi, 0.0, None, low_inclusive=False, unit="orders")
        nyq = spr / 2
        if not lo < hi < nyq:
            raise ParameterError(
                f"'band' must satisfy 0 < low < high < samples_per_rev / 2 = {nyq:g} orders, got "
                f"({lo:g}, {hi:g}). Resample with more samples per revolution to reach higher orders."
            )
        sos = sps.butter(filter_order, [lo / nyq, hi / nyq], btype="bandpass", output="sos")
        xf = sps.sosfiltfilt(sos, x.astype(np.float64, copy=False), axis=-1)
    else:
        xf = x.astype(np.float64, copy=False)
    env = np.abs(sps.hilbert(xf, axis=-1))
    env -= env.mean(axis=-1, keepdims=True)
    amp, orders = _amplitude_spectrum(env, spr, window)
    return amp.astype(x.dtype, copy=False), orders


@fill_doc
def time_synchronous_average(x_angle: ArrayLike, samples_per_rev: int, *,
                             n_revs: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Average an angle-domain signal over whole revolutions (time-synchronous average).

    Components locked to the shaft (its orders, e.g. the mesh and its
    harmonics for a gear on that shaft) are kept; everything not synchronous
    with the shaft (noise, other shafts' components) is attenuated, random
    noise by ``sqrt(n_revs)`` in amplitude.

    Parameters
    ----------
    %(x_angle)s
        The first sample must lie on the once-per-revolution reference (angle
        zero), as in the output of :func:`order_track`.
    samples_per_rev : int
        Samples per revolution of ``x_angle``; must be an integer so that
        every revolution has the same samples.
    n_revs : int or None, default=None
        Number of revolutions to average, from the first; ``None`` uses all
        whole revolutions (a trailing partial revolution is dropped).

    Returns
    -------
    tsa : ndarray of shape (..., samples_per_rev)
        The averaged revolution, dtype of ``x_angle``.
    angle : ndarray of shape (samples_per_rev,)
        Angle of each sample within the revolution, in revolutions
        (``np.arange(samples_per_rev) / samples_per_rev``).

    Raises
    ------
    ParameterError
        If ``samples_per_rev`` is not an integer, ``x_angle`` holds less than
        one revolution, or ``n_revs`` exceeds the revolutions available.

    See Also
    --------
    order_track : Resample to an integer number of samples per revolution first.

    References
    ----------
    .. [1] McFadden, P. D. (1987). A revised model for the extraction of
       periodic waveforms by time domain averaging. Mechanical Systems and
       Signal Processing, 1(1), 83-95.

    Examples
    --------
    >>> import numpy as np
    >>> from gearpipe.order import time_synchronous_average
    >>> rng = np.random.default_rng(0)
    >>> theta = np.arange(64 * 100) / 64
    >>> x = np.sin(2 * np.pi * theta) + rng.standard_normal(theta.size)
    >>> tsa, ang = time_synchronous_average(x, 64)
    >>> tsa.shape, bool(np.std(tsa - np.sin(2 * np.pi * ang)) < 0.15)
    ((64,), True)
    """
    x = as_signal(x_angle, "x_angle")
    if (isinstance(samples_per_rev, numbers.Real) and not isinstance(samples_per_rev, bool)
            and not isinstance(samples_per_rev, numbers.Integral)):
        if not float(samples_per_rev).is_integer():
            raise ParameterError(
                "The time-synchronous average needs an integer number of samples per revolution, "
                f"got samples_per_rev={samples_per_rev!r}. Resample first with "
                "order_track(x, fs, ..., samples_per_rev=256)."
            )
        samples_per_rev = int(samples_per_rev)
    spr = ensure_int("samples_per_rev", samples_per_rev, minimum=1)
    available = x.shape[-1] // spr
    if available < 1:
        raise ParameterError(
            f"'x_angle' holds {x.shape[-1]} samples, less than one revolution of "
            f"samples_per_rev={spr}."
        )
    if n_revs is None:
        n_revs = available
    else:
        n_revs = ensure_int("n_revs", n_revs, minimum=1)
        if n_revs > available:
            raise ParameterError(
                f"'n_revs' ({n_revs}) exceeds the {available} whole revolutions in 'x_angle' "
                f"({x.shape[-1]} samples at {spr} per revolution)."
            )
    revs = x[..., : n_revs * spr].reshape(x.shape[:-1] + (n_revs, spr))
    return revs.mean(axis=-2, dtype=np.float64).astype(x.dtype, copy=False), np.arange(spr) / spr
