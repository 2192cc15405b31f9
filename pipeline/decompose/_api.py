"""One interface to EMD, EEMD, CEEMDAN, LMD and wavelet packets, with a fixed component count.

The fixed-count rule
--------------------
Every method returns exactly ``n_components`` (K) components, ordered from
the highest frequency down, and the components always sum to the input (to
rounding):

* ``'emd'``, ``'eemd'``, ``'ceemdan'``, ``'lmd'``: components 1 .. K-1 are
  the first K-1 IMFs (product functions for LMD), in the order the method
  extracts them. Component K is everything else: ``x`` minus the sum of
  components 1 .. K-1, i.e. the remaining IMFs plus the residue. When the
  method yields only ``m < K-1`` IMFs, components ``m+1 .. K-1`` are zero and
  component K is still ``x`` minus the sum. Example: a pure sine with K=6 has
  one IMF, so components 2 .. 5 are zero and component 6 holds the (tiny)
  residue. A constant signal has no IMF: components 1 .. K-1 are zero and
  component K is the constant. With K=1 the single component is ``x``.
* ``'wpt'``: K must be a power of two, ``K = 2**L``. The signal is split by a
  wavelet packet to level L into K frequency-ordered nodes; each node is
  reconstructed on its own to the signal length, and the K node signals are
  returned highest band first, so component 1 is the highest band like
  IMF 1. They sum to ``x`` by linearity of the inverse transform.
"""
from __future__ import annotations

from importlib import metadata
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted, validate_data
from numpy.typing import ArrayLike
import pywt

from .._validation import (
    ParameterError,
    as_signal,
    check_option,
    check_range,
    ensure_int,
    validate_type,
)
from ._common import check_min_length, check_options, check_random_state, library_seed
from ._emd import BACKENDS, EMD_CONFIG, EMD_MIN_SAMPLES, PYEMD_VERSION, emd_components
from ._lmd import LMD_MIN_SAMPLES, _lmd_batch
from ._wpt import check_level_length, check_mode, check_wavelet, wpt_components

__all__ = [
    "METHODS",
    "BACKENDS",
    "decompose",
    "emd",
    "eemd",
    "ceemdan",
    "wavelet_packet",
    "min_length",
    "decomposition_config",
    "Decomposer",
]

#: Names accepted by ``method``.
METHODS = ("emd", "eemd", "ceemdan", "lmd", "wpt")

#: Options each method takes through ``decompose(..., **options)``, with defaults.
METHOD_OPTIONS = {
    "emd": {},
    "eemd": {"trials": 50, "noise_width": 0.05},
    "ceemdan": {"trials": 50, "epsilon": 0.005},
    "lmd": {"max_iter": 30, "tol": 0.01},
    "wpt": {"wavelet": "db4", "mode": "symmetric"},
}


# ---------------------------------------------------------------- checks
def _check_n_components(n_components, method):
    n_components = ensure_int("n_components", n_components, minimum=1)
    if method == "wpt" and n_components & (n_components - 1):
        lower = 1 << (n_components.bit_length() - 1)
        raise ParameterError(
            f"method='wpt' needs 'n_components' to be a power of two (2**level), "
            f"got {n_components}. Use {lower} or {2 * lower}."
        )
    return n_components


def min_length(method: str, n_components: int = 4) -> int:
    """Shortest signal, in samples, that ``method`` accepts.

    Parameters
    ----------
    method : {'emd', 'eemd', 'ceemdan', 'lmd', 'wpt'}
        Decomposition method.
    n_components : int, default=4
        Number of components (sets the level for ``'wpt'``).

    Returns
    -------
    n : int
        16 for the EMD family and LMD, ``n_components`` (``2**level``) for
        ``'wpt'``.
    """
    check_option("method", method, METHODS)
    n_components = _check_n_components(n_components, method)
    if method == "wpt":
        return n_components
    return LMD_MIN_SAMPLES if method == "lmd" else EMD_MIN_SAMPLES


def _resolve_options(method, options):
    """Validate ``options`` for ``method`` and fill in the defaults."""
    check_options(method, options, METHOD_OPTIONS[method])
    opts = {**METHOD_OPTIONS[method], **options}
    if method in ("eemd", "ceemdan"):
        opts["trials"] = ensure_int("trials", opts["trials"], minimum=1)
        width = "noise_width" if method == "eemd" else "epsilon"
        opts[width] = check_range(width, opts[width], 0.0, None, low_inclusive=False)
    elif method == "lmd":
        opts["max_iter"] = ensure_int("max_iter", opts["max_iter"], minimum=1)
        opts["tol"] = check_range("tol", opts["tol"], 0.0, None, low_inclusive=False)
    elif method == "wpt":
        check_wavelet(opts["wavelet"])
        check_mode(opts["mode"])
    return opts


def _check_signal(x, method, n_components):
    x = as_signal(x, "x", min_samples=1, dtype=np.float64)
    if method == "wpt":
        return check_level_length(x, n_components.bit_length() - 1)
    return check_min_length(x, method, min_length(method, n_components))


# ---------------------------------------------------------------- work
def _check_backend(backend):
    validate_type("backend", backend, str)
    return check_option("backend", backend, BACKENDS)


def _run(x, method, n_components, seed, opts, backend="numba"):
    """Decompose validated ``x`` with validated parameters and a library ``seed``."""
    if method == "wpt":
        level = n_components.bit_length() - 1
        return wpt_components(x, level, check_wavelet(opts["wavelet"]), opts["mode"])
    if method == "lmd":
        res = _lmd_batch(x, n_components - 1, opts["max_iter"], opts["tol"])
        out = np.zeros((n_components,) + x.shape)
        k = res.pfs.shape[0]
        out[:k] = res.pfs
        out[-1] = x - out[:-1].sum(axis=0)
        return out
    if method == "emd":
        return emd_components(x, "emd", n_components, backend=backend)
    width = opts["noise_width"] if method == "eemd" else opts["epsilon"]
    return emd_components(x, method, n_components, seed=seed, trials=opts["trials"], width=width,
                          backend=backend)


_RULE_DOC = """
    Components follow the fixed-count rule: component 1 is the
    highest-frequency one. For the EMD family and LMD, components 1 .. K-1
    are the first K-1 IMFs (product functions) and component K is ``x``
    minus their sum (the remaining IMFs plus the residue); IMFs the method
    does not produce are zero-filled before that last component, so a pure
    sine with K=6 gives IMF 1, four zero rows and the residue, and a
    constant gives K-1 zero rows and the constant. For ``'wpt'``, K must be
    ``2**L``: the K frequency-ordered wavelet packet nodes of level L, each
    reconstructed alone, highest band first. In every case
    ``components.sum(axis=0) == x`` to rounding.
"""


def decompose(x: ArrayLike, method: str, *, n_components: int = 4,
              random_state: int | np.random.Generator | None = None, backend: str = "numba", **options) -> np.ndarray:
    """Decompose signals into a fixed number of components that sum to the signal.

    Parameters
    ----------
    x : array_like of shape (..., n_times)
        Signals, time along the last axis; any leading axes are a batch.
        At least 16 samples for the EMD family and LMD and ``n_components``
        samples for ``'wpt'``. Any real dtype; computed in float64.
    method : {'emd', 'eemd', 'ceemdan', 'lmd', 'wpt'}
        ``'emd'``: empirical mode decomposition [1]_ (the fixed
        :data:`EMD_CONFIG`). ``'eemd'``: ensemble EMD [2]_. ``'ceemdan'``:
        complete ensemble EMD with adaptive noise [3]_. ``'lmd'``: local mean
        decomposition [4]_ (own numpy implementation, see :func:`lmd`).
        ``'wpt'``: wavelet packet bands (PyWavelets).
    n_components : int, default=4
        Number of components K returned (see Notes). A power of two for
        ``'wpt'``.
    random_state : int, numpy.random.Generator or None, default=None
        Seeds the noise of ``'eemd'`` and ``'ceemdan'`` (ignored by the
        other methods). An int gives the same result on every call; a
        Generator is advanced by one draw per call; ``None`` draws fresh
        entropy, so results differ between calls. One library seed is
        derived per call and used for every signal of the batch, so a
        signal's components do not depend on the rest of the batch.
    backend : {'numba', 'pyemd'}, default='numba'
        Implementation of the EMD family: gearpipe's compiled kernels of
        PyEMD's algorithm (the default; the first call compiles them) or
        PyEMD itself. Ignored by ``'lmd'`` and ``'wpt'``.
    **options
        Method-specific options (unknown names raise ``ParameterError``):

        - ``'eemd'``: ``trials`` (int, default=50), ``noise_width`` (float,
          default=0.05; noise standard deviation relative to the signal's
          range).
        - ``'ceemdan'``: ``trials`` (int, default=50), ``epsilon`` (float,
          default=0.005; noise scale).
        - ``'lmd'``: ``max_iter`` (int, default=30) and ``tol`` (float,
          default=0.01), see :func:`lmd`.
        - ``'wpt'``: ``wavelet`` (str or ``pywt.Wavelet``, default='db4'),
          ``mode`` (PyWavelets extension mode, default='symmetric').
        - ``'emd'`` takes none: its configuration is fixed.

    Returns
    -------
    components : ndarray of shape (n_components, ..., n_times)
        float64. ``components.sum(axis=0)`` equals ``x`` to rounding.

    Raises
    ------
    ParameterError
        For an unknown ``method`` or option, ``x`` holding NaN or inf, a
        signal shorter than the method's minimum, ``n_components < 1`` or not
        a power of two for ``'wpt'``, or an option out of range.
    TypeError
        For a non-numeric ``x`` or a parameter of the wrong type.

    Warns
    -----
    UserWarning
        For ``'wpt'`` when the level exceeds ``pywt.dwt_max_level``.

    See Also
    --------
    Decomposer : the same as a scikit-learn transformer.
    lmd : local mean decomposition with envelopes and FM signals.
    decomposition_config : everything needed to reproduce a decomposition.

    Notes
    -----
    {rule}

    The compiled EMD family loops over the batch inside compiled code, LMD
    and PyEMD in Python; ``'wpt'`` is vectorised over the batch. Each
    signal is divided by its standard deviation before EMD sifting, so the
    result does not depend on the signal's units. Measured costs are listed
    in the docstring of ``gearpipe.decompose``.

    EEMD and CEEMDAN with ``backend='numba'`` draw trial ``i``'s noise from
    child ``i`` of ``SeedSequence(seed)``, PyEMD from one ``RandomState``
    stream: the same algorithm on other noise, so the two back ends agree
    only statistically for one ``random_state`` (and exactly when given the
    same noise).

    References
    ----------
    .. [1] N. E. Huang et al., "The empirical mode decomposition and the
       Hilbert spectrum for nonlinear and non-stationary time series
       analysis", Proc. R. Soc. Lond. A 454, 903--995, 1998.
    .. [2] Z. Wu and N. E. Huang, "Ensemble empirical mode decomposition: a
       noise-assisted data analysis method", Adv. Adapt. Data Anal. 1(1),
       1--41, 2009.
    .. [3] M. A. Colominas, G. Schlotthauer and M. E. Torres, "Improved
       complete ensemble EMD: a suitable tool for biomedical signal
       processing", Biomed. Signal Process. Control 14, 19--29, 2014.
    .. [4] J. S. Smith, "The local mean decomposition and its application to
       EEG perception data", J. R. Soc. Interface 2(5), 443--454, 2005.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(1024) / 1024
    >>> x = np.sin(2 * np.pi * 100 * t) + 0.5 * np.sin(2 * np.pi * 7 * t)
    >>> c = decompose(x, "emd", n_components=4)
    >>> c.shape
    (4, 1024)
    >>> bool(np.allclose(c.sum(axis=0), x))
    True
    >>> decompose(np.stack([x, 2 * x]), "wpt", n_components=8).shape
    (8, 2, 1024)
    """
    check_option("method", method, METHODS)
    n_components = _check_n_components(n_components, method)
    check_random_state(random_state)
    backend = _check_backend(backend)
    opts = _resolve_options(method, options)
    x = _check_signal(x, method, n_components)
    seed = library_seed(random_state) if method in ("eemd", "ceemdan") else None
    return _run(x, method, n_components, seed, opts, backend)


decompose.__doc__ = decompose.__doc__.replace("{rule}", _RULE_DOC.strip())


# ---------------------------------------------------------------- per-method functions
def emd(x: ArrayLike, *, n_components: int = 4, backend: str = "numba") -> np.ndarray:
    """Empirical mode decomposition with a fixed number of components.

    Parameters
    ----------
    x : array_like of shape (..., n_times)
        Signals, time last, at least 16 samples.
    n_components : int, default=4
        Number of components K: the first K-1 IMFs and the rest.
    backend : {'numba', 'pyemd'}, default='numba'
        Compiled kernels or PyEMD; see :func:`decompose`.

    Returns
    -------
    components : ndarray of shape (n_components, ..., n_times)
        float64; sums to ``x``.

    See Also
    --------
    decompose : the rule and the errors; same as ``decompose(x, 'emd', ...)``.

    References
    ----------
    .. [1] N. E. Huang et al., Proc. R. Soc. Lond. A 454, 903--995, 1998.
    """
    return decompose(x, "emd", n_components=n_components, backend=backend)


def eemd(x: ArrayLike, *, n_components: int = 4, trials: int = 50, noise_width: float = 0.05,
         random_state: int | np.random.Generator | None = None, backend: str = "numba") -> np.ndarray:
    """Ensemble empirical mode decomposition with a fixed number of components.

    Parameters
    ----------
    x : array_like of shape (..., n_times)
        Signals, time last, at least 16 samples.
    n_components : int, default=4
        Number of components K: the first K-1 ensemble IMFs and the rest.
    trials : int, default=50
        Number of noise realisations.
    noise_width : float, default=0.05
        Noise standard deviation relative to the signal's range.
    random_state : int, numpy.random.Generator or None, default=None
        Seeds the noise; see :func:`decompose`.
    backend : {'numba', 'pyemd'}, default='numba'
        Compiled kernels or PyEMD; see :func:`decompose`.

    Returns
    -------
    components : ndarray of shape (n_components, ..., n_times)
        float64; sums to ``x``.

    See Also
    --------
    decompose : same as ``decompose(x, 'eemd', ...)``.

    References
    ----------
    .. [1] Z. Wu and N. E. Huang, Adv. Adapt. Data Anal. 1(1), 1--41, 2009.
    """
    return decompose(x, "eemd", n_components=n_components, random_state=random_state,
                     backend=backend, trials=trials, noise_width=noise_width)


def ceemdan(x: ArrayLike, *, n_components: int = 4, trials: int = 50, epsilon: float = 0.005,
            random_state: int | np.random.Generator | None = None, backend: str = "numba") -> np.ndarray:
    """CEEMDAN with a fixed number of components.

    Parameters
    ----------
    x : array_like of shape (..., n_times)
        Signals, time last, at least 16 samples.
    n_components : int, default=4
        Number of components K: the first K-1 modes and the rest.
    trials : int, default=50
        Number of noise realisations.
    epsilon : float, default=0.005
        Scale of the added noise (PyEMD's ``epsilon``).
    random_state : int, numpy.random.Generator or None, default=None
        Seeds the noise; see :func:`decompose`.
    backend : {'numba', 'pyemd'}, default='numba'
        Compiled kernels or PyEMD; see :func:`decompose`.

    Returns
    -------
    components : ndarray of shape (n_components, ..., n_times)
        float64; sums to ``x``.

    See Also
    --------
    decompose : same as ``decompose(x, 'ceemdan', ...)``.

    References
    ----------
    .. [1] M. E. Torres, M. A. Colominas, G. Schlotthauer and P. Flandrin,
       "A complete ensemble empirical mode decomposition with adaptive
       noise", ICASSP 2011, 4144--4147.
    """
    return decompose(x, "ceemdan", n_components=n_components, random_state=random_state,
                     backend=backend, trials=trials, epsilon=epsilon)


def wavelet_packet(x: ArrayLike, *, n_components: int = 4, wavelet: str | pywt.Wavelet = "db4",
                   mode: str = "symmetric") -> np.ndarray:
    """Wavelet-packet band components, highest band first.

    Parameters
    ----------
    x : array_like of shape (..., n_times)
        Signals, time last, at least ``n_components`` samples.
    n_components : int, default=4
        Number of bands, ``2**level``.
    wavelet : str or pywt.Wavelet, default='db4'
        Discrete wavelet.
    mode : str, default='symmetric'
        PyWavelets signal-extension mode.

    Returns
    -------
    components : ndarray of shape (n_components, ..., n_times)
        float64; band signals, highest frequency first; sums to ``x``.

    See Also
    --------
    decompose : same as ``decompose(x, 'wpt', ...)``.

    References
    ----------
    .. [1] R. R. Coifman and M. V. Wickerhauser, "Entropy-based algorithms
       for best basis selection", IEEE Trans. Inf. Theory 38(2), 713--718,
       1992.
    """
    return decompose(x, "wpt", n_components=n_components, wavelet=wavelet, mode=mode)


def decomposition_config(method: str, *, n_components: int = 4, backend: str = "numba", **options) -> dict[str, Any]:
    """Everything that determines a decomposition, for a run manifest.

    Parameters
    ----------
    method : {'emd', 'eemd', 'ceemdan', 'lmd', 'wpt'}
        Decomposition method.
    n_components : int, default=4
        Number of components.
    backend : {'numba', 'pyemd'}, default='numba'
        Implementation of the EMD family (recorded for it only).
    **options
        Method options as for :func:`decompose`.

    Returns
    -------
    config : dict
        JSON-serialisable: ``method``, ``n_components``, the resolved
        ``options`` with defaults filled in, ``emd_config`` (the fixed
        :data:`EMD_CONFIG`) and ``backend``, for the EMD family, and
        library versions.
        The random seed is not included: record ``random_state`` yourself.
    """
    check_option("method", method, METHODS)
    n_components = _check_n_components(n_components, method)
    backend = _check_backend(backend)
    opts = _resolve_options(method, options)
    if method == "wpt" and not isinstance(opts["wavelet"], str):
        opts["wavelet"] = opts["wavelet"].name
    config = {"method": method, "n_components": n_components, "options": opts,
              "versions": {"gearpipe": _gearpipe_version()}}
    if method in ("emd", "eemd", "ceemdan"):
        config["emd_config"] = dict(EMD_CONFIG)
        config["backend"] = backend
        config["normalisation"] = "divide by standard deviation before sifting"
        config["versions"]["EMD-signal"] = PYEMD_VERSION
        if backend == "numba":
            config["versions"]["numba"] = metadata.version("numba")
    elif method == "wpt":
        config["versions"]["PyWavelets"] = metadata.version("PyWavelets")
    return config


def _gearpipe_version():
    from .. import __version__

    return __version__


# ---------------------------------------------------------------- estimator
class Decomposer(TransformerMixin, BaseEstimator):
    """Decompose each signal into a fixed number of components (transformer).

    Wraps :func:`decompose`. ``transform`` returns the components flattened
    per signal: row ``i`` is ``[component 1, ..., component K]`` of signal
    ``i``, each ``n_times`` long, i.e. ``decompose(X, ...)`` transposed to
    (n_signals, n_components, n_times) and reshaped. Undo it with
    :meth:`unflatten` (or ``Xt.reshape(n_signals, n_components, n_times)``);
    :meth:`inverse_transform` sums the components back to the signals.

    Parameters
    ----------
    method : {'emd', 'eemd', 'ceemdan', 'lmd', 'wpt'}, default='emd'
        Decomposition method.
    n_components : int, default=4
        Number of components K (a power of two for ``'wpt'``).
    random_state : int, numpy.random.Generator or None, default=None
        Seeds EEMD/CEEMDAN noise. ``fit`` derives one library seed from it
        (``seed_``) and every ``transform`` uses that seed, so a fitted
        estimator is deterministic; with an int the result equals
        ``decompose(X, ..., random_state=random_state)``.
    method_options : dict or None, default=None
        Options passed to :func:`decompose` (e.g. ``{'trials': 20}``).
    backend : {'numba', 'pyemd'}, default='numba'
        Implementation of the EMD family; see :func:`decompose`.

    Attributes
    ----------
    n_features_in_ : int
        Number of samples per signal (n_times) seen in ``fit``.
    n_components_ : int
        Validated ``n_components``.
    seed_ : int or None
        Library seed used for EEMD/CEEMDAN, None for the other methods.
    options_ : dict
        ``method_options`` with defaults filled in.

    See Also
    --------
    decompose : the function, and the fixed-count rule.

    Notes
    -----
    ``fit`` learns nothing from the data except its width. Signals shorter
    than the method's minimum (16 samples, or ``n_components`` for
    ``'wpt'``) are rejected in ``fit`` with scikit-learn's "Found array with
    N feature(s)" message.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.random.default_rng(0).standard_normal((3, 256))
    >>> dec = Decomposer(method="wpt", n_components=4).fit(X)
    >>> Xt = dec.transform(X)
    >>> Xt.shape
    (3, 1024)
    >>> dec.unflatten(Xt).shape
    (3, 4, 256)
    >>> bool(np.allclose(dec.inverse_transform(Xt), X))
    True
    """

    def __init__(self, method: str = "emd", n_components: int = 4,
                 random_state: int | np.random.Generator | None = None, method_options: dict[str, Any] | None = None,
                 backend: str = "numba") -> None:
        self.method = method
        self.n_components = n_components
        self.random_state = random_state
        self.method_options = method_options
        self.backend = backend

    def _validate_params(self):
        check_option("method", self.method, METHODS)
        n_components = _check_n_components(self.n_components, self.method)
        check_random_state(self.random_state)
        _check_backend(self.backend)
        options = self.method_options
        if options is not None:
            validate_type("method_options", options, dict, "dict or None")
        return n_components, _resolve_options(self.method, dict(options or {}))

    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> Decomposer:
        """Validate the parameters and record the signal length.

        Parameters
        ----------
        X : array_like of shape (n_signals, n_times)
            Training signals.
        y : array_like or None, default=None
            Ignored.

        Returns
        -------
        self : Decomposer
            The fitted estimator.
        """
        n_components, self.options_ = self._validate_params()
        validate_data(self, X, dtype=np.float64,
                      ensure_min_features=min_length(self.method, n_components))
        self.n_components_ = n_components
        stochastic = self.method in ("eemd", "ceemdan")
        self.seed_ = library_seed(self.random_state) if stochastic else None
        return self

    def transform(self, X: ArrayLike) -> np.ndarray:
        """Decompose each signal and flatten the components.

        Parameters
        ----------
        X : array_like of shape (n_signals, n_times)
            Signals, n_times equal to the one seen in ``fit``.

        Returns
        -------
        Xt : ndarray of shape (n_signals, n_components * n_times)
            float64; ``Xt[i, k * n_times:(k + 1) * n_times]`` is component
            ``k + 1`` of signal ``i``.
        """
        check_is_fitted(self)
        X = validate_data(self, X, dtype=np.float64, reset=False)
        comps = _run(X, self.method, self.n_components_, self.seed_, self.options_, self.backend)
        return np.ascontiguousarray(comps.transpose(1, 0, 2)).reshape(X.shape[0], -1)

    def unflatten(self, Xt: ArrayLike) -> np.ndarray:
        """Reshape ``transform`` output to (n_signals, n_components, n_times).

        Parameters
        ----------
        Xt : array_like of shape (n_signals, n_components * n_times)
            Output of :meth:`transform`.

        Returns
        -------
        components : ndarray of shape (n_signals, n_components, n_times)
        """
        check_is_fitted(self)
        Xt = np.asarray(Xt)
        expected = self.n_components_ * self.n_features_in_
        if Xt.ndim != 2 or Xt.shape[1] != expected:
            raise ParameterError(
                f"'Xt' must have shape (n_signals, {expected}) = (n_signals, n_components * "
                f"n_times), got {Xt.shape}."
            )
        return Xt.reshape(Xt.shape[0], self.n_components_, self.n_features_in_)

    def inverse_transform(self, Xt: ArrayLike) -> np.ndarray:
        """Sum the components back into signals.

        Parameters
        ----------
        Xt : array_like of shape (n_signals, n_components * n_times)
            Output of :meth:`transform`.

        Returns
        -------
        X : ndarray of shape (n_signals, n_times)
            The signals, to rounding.
        """
        return self.unflatten(Xt).sum(axis=1)
