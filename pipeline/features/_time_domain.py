"""The 13 time-domain parameters of a signal, vectorised over (..., n_times).

All of them are reductions along the time axis. Notation: ``x[n]`` for
``n = 0 .. N-1`` is one signal, ``mu`` its mean, ``sigma`` its (population)
standard deviation, ``P = max |x[n]|`` its peak.

Degenerate signals
------------------
Features must stay finite downstream (they are scaled to [0, 1] and fed to
classifiers), so the 0/0 cases get documented finite values:

* a **constant** signal (``sigma <= 1e-10 * P``, which includes all zeros)
  has skewness 0 and kurtosis 3: no asymmetry and the impulsiveness of a
  Gaussian, i.e. "nothing impulsive here";
* an **all-zero** signal (``P == 0``) has crest, clearance, shape and
  impulse factors of 1, which is their value for any non-zero constant and
  their lower bound for every signal (``P >= RMS >= mean|x| >= Xr``).

Everything else is computed from the definitions, on the signal divided by
its peak, so neither tiny nor huge amplitudes underflow or overflow.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_signal
from ._docs import fill_doc

__all__ = [
    "TIME_DOMAIN_NAMES",
    "mean_value",
    "standard_deviation",
    "rms",
    "sqrt_amplitude",
    "mean_abs",
    "peak",
    "peak_to_peak",
    "skewness",
    "kurtosis",
    "crest_factor",
    "clearance_factor",
    "shape_factor",
    "impulse_factor",
    "time_domain_features",
]

#: Names of the 13 time-domain parameters, in the order of
#: :func:`time_domain_features` (and of the ``c1_*`` columns of FEATURE_NAMES).
TIME_DOMAIN_NAMES = (
    "mean",
    "std",
    "rms",
    "sqrt_amplitude",
    "mean_abs",
    "peak",
    "peak_to_peak",
    "skewness",
    "kurtosis",
    "crest_factor",
    "clearance_factor",
    "shape_factor",
    "impulse_factor",
)

#: ``sigma <= _FLAT_RTOL * peak`` marks a constant signal (skewness 0, kurtosis 3).
_FLAT_RTOL = 1e-10
#: Values given to the moments of a constant signal.
_FLAT_SKEWNESS = 0.0
_FLAT_KURTOSIS = 3.0
#: Value given to the dimensionless factors of an all-zero signal.
_ZERO_FACTOR = 1.0


def _prepare(x, axis, name="x", min_samples=2):
    """Validate ``x`` once; return (float64 array with time last, output dtype)."""
    arr = np.asarray(x)
    if arr.ndim == 0:
        arr = as_signal(arr, name, min_samples=min_samples)  # raises the scalar error
    arr = np.moveaxis(arr, axis, -1)
    arr = as_signal(arr, name, min_samples=min_samples)
    return arr.astype(np.float64, copy=False), arr.dtype


def _out(values, dtype):
    return np.asarray(values).astype(dtype, copy=False)[()]


def _time_domain_kernel(x):
    """The 13 parameters of validated float64 ``x`` (..., n_times) as (..., 13)."""
    pk = np.max(np.abs(x), axis=-1)
    zero = pk == 0
    safe_pk = np.where(zero, 1.0, pk)
    u = x / safe_pk[..., None]  # peak-normalised: |u| <= 1

    mean_u = np.mean(u, axis=-1)
    absu = np.abs(u)
    mean_abs_u = np.mean(absu, axis=-1)
    rms_u = np.sqrt(np.mean(u * u, axis=-1))
    sra_u = np.mean(np.sqrt(absu), axis=-1) ** 2
    p2p_u = np.max(u, axis=-1) - np.min(u, axis=-1)
    d = u - mean_u[..., None]
    d2 = d * d
    var_u = np.mean(d2, axis=-1)
    std_u = np.sqrt(var_u)
    m3 = np.mean(d2 * d, axis=-1)
    m4 = np.mean(d2 * d2, axis=-1)

    flat = std_u <= _FLAT_RTOL  # relative to the peak, which is 1 for u (0 for all zeros)
    safe_std = np.where(flat, 1.0, std_u)
    skew = np.where(flat, _FLAT_SKEWNESS, m3 / safe_std**3)
    kurt = np.where(flat, _FLAT_KURTOSIS, m4 / (safe_std**2) ** 2)

    one = np.ones_like(pk)
    nz = lambda v: np.where(zero, 1.0, v)  # noqa: E731  (denominators are > 0 unless all zero)
    crest = np.where(zero, _ZERO_FACTOR, one / nz(rms_u))
    clearance = np.where(zero, _ZERO_FACTOR, one / nz(sra_u))
    shape = np.where(zero, _ZERO_FACTOR, rms_u / nz(mean_abs_u))
    impulse = np.where(zero, _ZERO_FACTOR, one / nz(mean_abs_u))

    return np.stack(
        [
            mean_u * pk,
            std_u * pk,
            rms_u * pk,
            sra_u * pk,
            mean_abs_u * pk,
            pk,
            p2p_u * pk,
            skew,
            kurt,
            crest,
            clearance,
            shape,
            impulse,
        ],
        axis=-1,
    )


def _single(index):
    def compute(x, axis):
        arr, dtype = _prepare(x, axis)
        return _out(_time_domain_kernel(arr)[..., index], dtype)

    return compute


@fill_doc
def mean_value(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Mean value of each signal.

    .. math:: \mu = \frac{1}{N} \sum_{n=0}^{N-1} x[n]

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(mean_value([1.0, 2.0, 3.0, 6.0]))
    3.0
    """
    return _single(0)(x, axis)


@fill_doc
def standard_deviation(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Population standard deviation of each signal (``ddof=0``).

    .. math:: \sigma = \sqrt{\frac{1}{N} \sum_{n} (x[n] - \mu)^2}

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(standard_deviation([1.0, -1.0, 1.0, -1.0]))
    1.0
    """
    return _single(1)(x, axis)


@fill_doc
def rms(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Root-mean-square value of each signal.

    .. math:: X_\mathrm{rms} = \sqrt{\frac{1}{N} \sum_{n} x[n]^2}

    A sine of amplitude ``A`` over whole periods has ``A / sqrt(2)``.

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(rms([3.0, -3.0, 3.0, -3.0]))
    3.0
    """
    return _single(2)(x, axis)


@fill_doc
def sqrt_amplitude(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Square-root amplitude of each signal.

    .. math:: X_r = \left(\frac{1}{N} \sum_{n} \sqrt{|x[n]|}\right)^2

    A square wave of amplitude ``A`` has ``A``.

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(sqrt_amplitude([4.0, -4.0, 4.0, -4.0]))
    4.0
    """
    return _single(3)(x, axis)


@fill_doc
def mean_abs(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Mean absolute value of each signal.

    .. math:: \overline{|x|} = \frac{1}{N} \sum_{n} |x[n]|

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(mean_abs([1.0, -3.0]))
    2.0
    """
    return _single(4)(x, axis)


@fill_doc
def peak(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Peak value of each signal.

    .. math:: P = \max_n |x[n]|

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(peak([1.0, -3.0, 2.0]))
    3.0
    """
    return _single(5)(x, axis)


@fill_doc
def peak_to_peak(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Peak-to-peak value of each signal.

    .. math:: X_\mathrm{pp} = \max_n x[n] - \min_n x[n]

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(peak_to_peak([1.0, -3.0, 2.0]))
    5.0
    """
    return _single(6)(x, axis)


@fill_doc
def skewness(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Skewness of each signal (third standardised moment, biased estimator).

    .. math:: S = \frac{\frac{1}{N} \sum_{n} (x[n] - \mu)^3}{\sigma^3}

    A sine over whole periods has 0. A constant signal
    (``sigma <= 1e-10 * peak``) has 0 by convention, not NaN.

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(skewness([0.0, 0.0, 0.0, 4.0]))  # doctest: +ELLIPSIS
    1.1547...
    """
    return _single(7)(x, axis)


@fill_doc
def kurtosis(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Kurtosis of each signal (fourth standardised moment, non-excess).

    .. math:: K = \frac{\frac{1}{N} \sum_{n} (x[n] - \mu)^4}{\sigma^4}

    Non-excess (Pearson) kurtosis: a sine over whole periods gives 1.5,
    Gaussian noise 3, impulsive signals more. A constant signal
    (``sigma <= 1e-10 * peak``) has 3 by convention, not NaN.

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(1024) / 1024
    >>> round(float(kurtosis(np.sin(2 * np.pi * 8 * t))), 6)
    1.5
    """
    return _single(8)(x, axis)


@fill_doc
def crest_factor(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Crest factor of each signal: peak over RMS.

    .. math:: C = \frac{P}{X_\mathrm{rms}}

    A sine sampled at its crest gives sqrt(2). An all-zero signal gives 1.

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(crest_factor([2.0, -2.0]))
    1.0
    """
    return _single(9)(x, axis)


@fill_doc
def clearance_factor(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Clearance (margin) factor of each signal: peak over square-root amplitude.

    .. math:: L = \frac{P}{X_r}

    An all-zero signal gives 1.

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(clearance_factor([0.0, 4.0]))
    4.0
    """
    return _single(10)(x, axis)


@fill_doc
def shape_factor(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Shape (waveform) factor of each signal: RMS over mean absolute value.

    .. math:: S_f = \frac{X_\mathrm{rms}}{\overline{|x|}}

    A sine gives pi / (2 sqrt(2)) ~= 1.1107. An all-zero signal gives 1.

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(shape_factor([1.0, -1.0]))
    1.0
    """
    return _single(11)(x, axis)


@fill_doc
def impulse_factor(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Impulse factor of each signal: peak over mean absolute value.

    .. math:: I = \frac{P}{\overline{|x|}}

    An all-zero signal gives 1.

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Examples
    --------
    >>> float(impulse_factor([0.0, 0.0, 0.0, 4.0]))
    4.0
    """
    return _single(12)(x, axis)


@fill_doc
def time_domain_features(x: ArrayLike, *, axis: int = -1) -> np.ndarray:
    """All 13 time-domain parameters of each signal in one pass.

    Parameters
    ----------
    %(x)s
    %(axis)s

    Returns
    -------
    ndarray of shape (..., 13)
        The parameters in the order of :data:`TIME_DOMAIN_NAMES`: mean, std,
        rms, sqrt_amplitude, mean_abs, peak, peak_to_peak, skewness,
        kurtosis, crest_factor, clearance_factor, shape_factor,
        impulse_factor; in the floating dtype of ``x``.

    Raises
    ------
    %(raises_signal)s

    See Also
    --------
    feature_vector : the 20-value vector of a decomposition.

    Notes
    -----
    See the functions of each parameter for its formula, and the module
    notes for the values of degenerate (constant, all-zero) signals.

    Examples
    --------
    >>> import numpy as np
    >>> time_domain_features(np.ones((3, 100))).shape
    (3, 13)
    """
    arr, dtype = _prepare(x, axis)
    return _out(_time_domain_kernel(arr), dtype)
