"""Spectral and energy features: spectrum entropies, energy, energy entropy.

None of them needs the sampling rate: an entropy is a property of the shape
of the spectrum over its bins, not of where the bins lie in Hz, and energy is
a sum over samples. They work unchanged on order-domain (angle-resampled)
signals and when ``fs`` is unknown.

Entropy normalisation
---------------------
Every entropy here is a Shannon entropy with natural logarithms divided by
the log of the number of outcomes, so it lies in [0, 1]: 1 for a flat
distribution, 0 when everything sits in one outcome. A distribution whose
total is (numerically) zero has entropy 0 by convention: "nothing spread".
"""
from __future__ import annotations

import functools

import numpy as np
from scipy.signal import hilbert, windows
from scipy.special import entr
from numpy.typing import ArrayLike

from .._validation import ParameterError, as_signal, check_option
from ._docs import fill_doc
from ._time_domain import _out, _prepare

__all__ = [
    "spectral_entropy",
    "envelope_entropy",
    "component_energy",
    "energy_entropy",
]

#: A spectrum whose sum is at most this fraction of ``n_times * peak`` counts as zero
#: (round-off of a constant signal or of the flat envelope of a pure tone).
_ZERO_SPECTRUM_RTOL = 1e-10
#: Spectrum entropies need at least two non-DC bins, hence 4 samples.
_MIN_SPECTRAL_SAMPLES = 4
#: Window applied before the FFT of the spectrum entropies.
DEFAULT_WINDOW = "hann"
_WINDOWS = ("hann", "boxcar")


def _normalised_entropy(w, zero, total=None):
    """Shannon entropy / log(K) of non-negative weights ``w`` (..., K); 0 where ``zero``."""
    k = w.shape[-1]
    if total is None:
        total = np.sum(w, axis=-1)
    p = w / np.where(zero, 1.0, total)[..., None]
    h = np.sum(entr(p), axis=-1) / np.log(k)  # entr(p) = -p ln p, 0 at p = 0
    h = np.where(zero, 0.0, h)
    # Round-off can push a flat distribution a hair outside [0, 1].
    return np.clip(h, 0.0, 1.0)


@functools.lru_cache(maxsize=32)
def _window(n, window):
    if window == "hann":
        w = windows.hann(n, sym=False)
        w.flags.writeable = False
        return w
    return None


def _amplitude_entropy_kernel(x, window=DEFAULT_WINDOW):
    """Entropy of the one-sided amplitude spectrum of ``x`` (mean removed, windowed) without DC."""
    n = x.shape[-1]
    d = x - np.mean(x, axis=-1, keepdims=True)
    w = _window(n, window)
    if w is not None:
        d *= w
    amp = np.abs(np.fft.rfft(d, axis=-1)[..., 1:])
    scale = n * np.max(np.abs(x), axis=-1)
    total = np.sum(amp, axis=-1)
    zero = total <= _ZERO_SPECTRUM_RTOL * scale
    return _normalised_entropy(amp, zero, total)


def _envelope_entropy_kernel(x, window=DEFAULT_WINDOW):
    """Entropy of the amplitude spectrum of the Hilbert envelope with its mean removed."""
    env = np.abs(hilbert(x, axis=-1))
    return _amplitude_entropy_kernel(env, window)


def _energy_kernel(x):
    return np.sum(x * x, axis=-1)


def _energy_entropy_kernel(c):
    """Normalised entropy of the energies of components ``c`` (K, ..., n_times)."""
    pk = np.max(np.abs(c), axis=(0, -1))
    zero = pk == 0
    u = c / np.where(zero, 1.0, pk)[None, ..., None]
    e = np.moveaxis(np.sum(u * u, axis=-1), 0, -1)  # (..., K)
    return _normalised_entropy(e, zero)


@fill_doc
def spectral_entropy(x: ArrayLike, *, axis: int = -1, window: str = DEFAULT_WINDOW) -> np.ndarray | float:
    r"""Normalised Shannon entropy of the amplitude spectrum of each signal.

    The signal's mean is removed, a periodic Hann window applied (unless
    ``window='boxcar'``) and ``A_k = |X_k|`` taken of its one-sided DFT
    (``numpy.fft.rfft``) on the bins ``k = 1 .. K``, ``K = floor(N/2)``
    (the DC bin is left out):

    .. math::

        p_k = \frac{A_k}{\sum_j A_j}, \qquad
        H = -\frac{1}{\ln K} \sum_k p_k \ln p_k \in [0, 1]

    Dividing by ``ln K``, the entropy of a flat spectrum, puts ``H`` in
    [0, 1] whatever the signal length. White noise gives close to 1 (about
    0.98 for 1024 samples); a pure tone gives about 0.2 with the Hann window
    wherever its frequency falls, and with ``window='boxcar'`` 0 on a bin
    but up to 0.7 between bins, as the leakage of the rectangular window
    decays only as 1/k. A signal without any fluctuation (constant, all
    zeros: the spectrum sums to at most ``1e-10 * N * max|x|``) gives 0.

    Parameters
    ----------
    %(x)s
    %(axis)s
    window : {'hann', 'boxcar'}, default='hann'
        Window applied to the mean-removed signal before the DFT.

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    See Also
    --------
    envelope_entropy : the same on the Hilbert envelope.

    Notes
    -----
    No sampling rate is needed: the entropy depends on how the amplitude is
    spread over the bins, not on their frequencies. At least 4 samples are
    needed (two non-DC bins).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> float(spectral_entropy(rng.standard_normal(4096))) > 0.9
    True
    >>> t = np.arange(1024) / 1024
    >>> float(spectral_entropy(np.sin(2 * np.pi * 32.4 * t))) < 0.25
    True
    """
    check_option("window", window, _WINDOWS)
    arr, dtype = _prepare(x, axis, min_samples=_MIN_SPECTRAL_SAMPLES)
    return _out(_amplitude_entropy_kernel(arr, window), dtype)


@fill_doc
def envelope_entropy(x: ArrayLike, *, axis: int = -1, window: str = DEFAULT_WINDOW) -> np.ndarray | float:
    r"""Normalised Shannon entropy of the envelope spectrum of each signal.

    The envelope is the modulus of the analytic signal,
    ``e[n] = |hilbert(x)[n]|`` (:func:`scipy.signal.hilbert`); its mean is
    removed and :func:`spectral_entropy` is taken of what remains:

    .. math::

        E_k = |\mathrm{DFT}(w \cdot (e - \bar e))_k|, \quad
        p_k = \frac{E_k}{\sum_j E_j}, \quad
        H = -\frac{1}{\ln K} \sum_k p_k \ln p_k \in [0, 1]

    with ``w`` the window and ``k = 1 .. floor(N/2)``. Normalised by
    ``ln K`` as :func:`spectral_entropy`. A tone with one modulation
    frequency gives a low value; an unmodulated tone over whole periods has
    a flat envelope, whose spectrum is round-off and counts as zero: 0.

    Parameters
    ----------
    %(x)s
    %(axis)s
    window : {'hann', 'boxcar'}, default='hann'
        Window applied to the mean-removed envelope before the DFT.

    Returns
    -------
    %(returns_reduced)s

    Raises
    ------
    %(raises_signal)s

    Notes
    -----
    No sampling rate is needed. At least 4 samples are needed.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(1024) / 1024
    >>> am = (1 + 0.5 * np.cos(2 * np.pi * 4 * t)) * np.sin(2 * np.pi * 128 * t)
    >>> float(envelope_entropy(am)) < 0.25
    True
    """
    check_option("window", window, _WINDOWS)
    arr, dtype = _prepare(x, axis, min_samples=_MIN_SPECTRAL_SAMPLES)
    return _out(_envelope_entropy_kernel(arr, window), dtype)


@fill_doc
def component_energy(x: ArrayLike, *, axis: int = -1) -> np.ndarray | float:
    r"""Energy of each signal: the sum of squares, not normalised by length.

    .. math:: E = \sum_{n=0}^{N-1} x[n]^2

    It grows with the number of samples ``N`` (``E = N * rms**2``), so compare
    energies of signals of one length only; :func:`energy_entropy` does not
    depend on ``N``.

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
    >>> float(component_energy([1.0, -2.0, 2.0]))
    9.0
    """
    arr, dtype = _prepare(x, axis, min_samples=1)
    return _out(_energy_kernel(arr), dtype)


def _prepare_components(components, name="components", *, min_samples=1):
    arr = np.asarray(components)
    if arr.ndim < 2:
        raise ParameterError(
            f"{name!r} must have shape (n_components, ..., n_times) with at least 2 dimensions, "
            f"got shape {arr.shape}. Pass the output of gearpipe.decompose.decompose."
        )
    if arr.shape[0] < 2:
        raise ParameterError(
            f"{name!r} must hold at least 2 components along axis 0, got {arr.shape[0]} "
            f"(shape {arr.shape}). Decompose with n_components >= 2."
        )
    arr = as_signal(arr, name, min_samples=min_samples)
    return arr.astype(np.float64, copy=False), arr.dtype


@fill_doc
def energy_entropy(components: ArrayLike) -> np.ndarray | float:
    r"""Normalised entropy of the energy distribution over the components.

    With ``E_i`` the energy (:func:`component_energy`) of component ``i`` of
    ``K``:

    .. math::

        p_i = \frac{E_i}{\sum_j E_j}, \qquad
        H = -\frac{1}{\ln K} \sum_i p_i \ln p_i \in [0, 1]

    1 when all components carry equal energy, 0 when one carries it all (and
    for an all-zero decomposition).

    Parameters
    ----------
    %(components)s

    Returns
    -------
    ndarray of shape (...) or float
        One value per decomposed signal, in the floating dtype of
        ``components``.

    Raises
    ------
    ParameterError
        If ``components`` has fewer than 2 dimensions or components, or
        holds NaN or inf.

    Examples
    --------
    >>> import numpy as np
    >>> float(energy_entropy(np.ones((4, 100))))
    1.0
    """
    arr, dtype = _prepare_components(components)
    return _out(_energy_entropy_kernel(arr), dtype)
