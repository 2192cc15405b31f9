"""The level of an angle-domain signal over the surrounding revolution, and the signal without its drift.

On a run-up the response grows with the speed (an accelerometer's reading with the square of
it, a resonance fixed in Hz as the mesh harmonics sweep past), so a window of a few
revolutions holds a level that rises from one revolution to the next. Its time-synchronous
average then wraps that rise into a step at the revolution's start: shaft-order sidebands
that look like a local tooth fault. Dividing by the level over one revolution removes the
drift and leaves every once-per-revolution pattern: the moving mean over exactly one
revolution of a signal periodic in the revolution is a constant.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.ndimage import uniform_filter1d

from .._validation import ParameterError, ensure_int

__all__ = ["revolution_rms", "remove_level_drift"]


def revolution_rms(x: ArrayLike, samples_per_rev: int, *, axis: int = -1) -> np.ndarray:
    """RMS over the revolution around every angle sample.

    The mean square over one revolution, centred on each sample, is averaged
    over one revolution once more (so the level is smooth, and has no
    content at any whole shaft order), then its square root taken.

    Parameters
    ----------
    x : array_like of shape (..., n_angles, ...)
        Angle-domain signals (any unit), ``samples_per_rev`` samples per
        input-shaft revolution along ``axis``.
    samples_per_rev : int
        Samples per revolution (at least 2).
    axis : int, default=-1
        The angle axis.

    Returns
    -------
    ndarray of the shape of ``x``
        The level, in the unit of ``x``. Within one revolution of either
        end the average reflects the signal at that end.

    Raises
    ------
    ParameterError
        If the signal holds fewer samples than one revolution along ``axis``.

    Examples
    --------
    >>> import numpy as np
    >>> theta = np.arange(8 * 64) / 64
    >>> x = np.cos(2 * np.pi * 20 * theta) * (1 + 0.5 * np.cos(2 * np.pi * theta))
    >>> level = revolution_rms(x, 64)
    >>> bool(np.ptp(level[64:-64]) < 1e-9)   # a once-per-revolution pattern has a constant level
    True
    """
    spr = ensure_int("samples_per_rev", samples_per_rev, minimum=2)
    x = np.asarray(x, dtype=np.float64)
    if x.shape[axis] < spr:
        raise ParameterError(f"revolution_rms needs at least one revolution ({spr} samples) along axis {axis}, "
                             f"got {x.shape[axis]}.")
    power = uniform_filter1d(x * x, spr, axis=axis, mode="reflect")
    power = uniform_filter1d(power, spr, axis=axis, mode="reflect")
    return np.sqrt(np.maximum(power, 0.0))


def remove_level_drift(x: ArrayLike, samples_per_rev: int, *, axis: int = -1) -> np.ndarray:
    """The signal divided by its level over the surrounding revolution (:func:`revolution_rms`).

    A signal periodic in the revolution comes back divided by one constant,
    its RMS (every ratio of its orders unchanged); a level that drifts over
    the revolutions (a run-up, a load or gain change along the record) is
    taken out. Where the level is zero (a silent stretch) the signal is left
    as it is.

    Parameters
    ----------
    x : array_like of shape (..., n_angles, ...)
        Angle-domain signals, ``samples_per_rev`` samples per revolution along ``axis``.
    samples_per_rev : int
        Samples per revolution.
    axis : int, default=-1
        The angle axis.

    Returns
    -------
    ndarray of the shape of ``x``, float64
        Dimensionless (the level's unit divided out).

    Raises
    ------
    ParameterError
        As :func:`revolution_rms`: a signal shorter than one revolution.

    Examples
    --------
    >>> import numpy as np
    >>> growing = np.cos(2 * np.pi * 20 * np.arange(512) / 64) * np.linspace(1.0, 1.8, 512)
    >>> y = remove_level_drift(growing, 64)
    >>> [round(float(np.sqrt(np.mean(y[a:a + 64] ** 2))), 2) for a in (64, 384)]   # first and last revolution
    [1.0, 1.0]
    """
    x = np.asarray(x, dtype=np.float64)
    level = revolution_rms(x, samples_per_rev, axis=axis)
    return np.divide(x, level, out=x.copy(), where=level > 0)
