"""The plain baseline: seven statistics of the raw window.

No decomposition, no spectrum: the standard deviation, RMS, kurtosis,
skewness, crest factor, peak-to-peak value and mean absolute value of each
raw vibration window, computed by :func:`gearpipe.features.time_domain_features`.
Logistic regression on these seven numbers (standardised on the training data
only) is the bar that any richer model of gearpipe has to clear: on GFD
channel ``a1`` with 1024-sample windows, split by recording, it reaches about
85 % (train loads 0-40 % -> test 50-90 %) and 90 % (the reverse); see
``benchmarks/gfd_baseline.py``.

Beware that on GFD ``a1`` the level (std, RMS, peak-to-peak, mean absolute
value) is confounded with the class (see ``data/cards/gfd.md``): a good score
here partly measures the sensor mount, not the broken tooth.
"""
from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import FLOAT_DTYPES, check_is_fitted, validate_data
from numpy.typing import ArrayLike
from sklearn.pipeline import Pipeline

from .._sklearn import fit_context as _fit_context
from .._validation import as_signal
from ..features import TIME_DOMAIN_NAMES, time_domain_features

__all__ = ["RAW_STAT_NAMES", "RAW_STAT_COLUMNS", "raw_window_statistics", "RawStatsTransformer", "make_raw_baseline"]

#: Names of the seven raw-window statistics, in the order of the last axis of
#: :func:`raw_window_statistics` (the names of :data:`gearpipe.features.TIME_DOMAIN_NAMES`).
RAW_STAT_NAMES = ("std", "rms", "kurtosis", "skewness", "crest_factor", "peak_to_peak", "mean_abs")

#: Their columns in a feature table (``feature_table(..., raw_statistics=True)``).
RAW_STAT_COLUMNS = tuple(f"raw_{name}" for name in RAW_STAT_NAMES)

_INDEX = [TIME_DOMAIN_NAMES.index(name) for name in RAW_STAT_NAMES]


def make_raw_baseline() -> Pipeline:
    """The plain baseline on a feature table: the seven raw statistics, standardised, and logistic regression.

    Returns
    -------
    sklearn.pipeline.Pipeline
        Reads the :data:`RAW_STAT_COLUMNS` of a table made with
        ``feature_table(..., raw_statistics=True)``.
    """
    from sklearn.compose import make_column_transformer
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    return make_pipeline(make_column_transformer((StandardScaler(), list(RAW_STAT_COLUMNS))),
                         LogisticRegression(max_iter=2000))


def raw_window_statistics(x: ArrayLike, *, axis: int = -1) -> np.ndarray:
    """Seven statistics of each raw window: std, RMS, kurtosis, skewness, crest factor, peak-to-peak, mean ``|x|``.

    Parameters
    ----------
    x : array_like of shape (..., n_times)
        Window(s); time is along ``axis``, any other axes are a batch.
        Integer input is converted to float64; floating input keeps its dtype
        in the result (the computation runs in float64). At least 2 samples.
    axis : int, default=-1
        Axis of ``x`` along which time runs.

    Returns
    -------
    stats : ndarray of shape (..., 7)
        The statistics in the order of :data:`RAW_STAT_NAMES`: population
        standard deviation, RMS, kurtosis (non-excess: 3 for Gaussian noise,
        1.5 for a sine), skewness, crest factor (peak / RMS), peak-to-peak
        value and mean absolute value. The leading axes of ``x`` (without
        ``axis``) are kept.

    Raises
    ------
    ParameterError
        If ``x`` holds NaN or inf (the message gives the first index) or has
        fewer than 2 samples along ``axis``.
    TypeError
        If ``x`` is not numeric.

    See Also
    --------
    RawStatsTransformer : the same as a scikit-learn transformer.
    gearpipe.features.time_domain_features : all 13 time-domain parameters,
        of which these are seven.

    Notes
    -----
    The values come from :func:`gearpipe.features.time_domain_features`, so
    the conventions for degenerate windows are the same: a constant window
    has skewness 0 and kurtosis 3, an all-zero window crest factor 1.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(1024) / 1024
    >>> s = raw_window_statistics(np.sin(2 * np.pi * 8 * t))
    >>> dict(zip(RAW_STAT_NAMES, np.round(s, 4).tolist()))  # doctest: +NORMALIZE_WHITESPACE
    {'std': 0.7071, 'rms': 0.7071, 'kurtosis': 1.5, 'skewness': 0.0,
     'crest_factor': 1.4142, 'peak_to_peak': 2.0, 'mean_abs': 0.6365}
    """
    return time_domain_features(x, axis=axis)[..., _INDEX]


class RawStatsTransformer(TransformerMixin, BaseEstimator):
    """Map raw windows to their seven statistics (:func:`raw_window_statistics`).

    Learns nothing but the window length: put a scaler and a classifier after
    it, e.g. ``make_pipeline(RawStatsTransformer(), StandardScaler(),
    LogisticRegression())`` for the plain baseline.

    Attributes
    ----------
    n_features_in_ : int
        Number of samples per window (``n_times``) seen in ``fit``.
        ``transform`` requires the same: peak-to-peak and crest factor grow
        with the window length, so statistics of windows of different
        lengths are not comparable.

    See Also
    --------
    raw_window_statistics : the function.
    gearpipe.features.FeatureExtractor : the 20 features of a decomposition.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.random.default_rng(0).standard_normal((4, 256))
    >>> RawStatsTransformer().fit_transform(X).shape
    (4, 7)
    """

    _parameter_constraints = {}

    def __init__(self) -> None:
        pass

    def _check_X(self, X, reset):
        X = validate_data(self, X, reset=reset, dtype=FLOAT_DTYPES, ensure_all_finite=False,
                          ensure_min_features=2 if reset else 1)
        return as_signal(X, "X", min_samples=2)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> RawStatsTransformer:
        """Check the windows and record their length.

        Parameters
        ----------
        X : array_like of shape (n_windows, n_times)
            Raw windows; finite, at least 2 samples each.
        y : array_like or None, default=None
            Ignored.

        Returns
        -------
        self : RawStatsTransformer
            The fitted transformer.

        Raises
        ------
        ValueError
            If ``X`` is not 2-D, is empty, or has fewer than 2 samples per
            window (scikit-learn's messages).
        ParameterError
            If ``X`` holds NaN or inf (the message gives the first index).
        """
        self._check_X(X, reset=True)
        return self

    def transform(self, X: ArrayLike) -> np.ndarray:
        """Compute the seven statistics of each window.

        Parameters
        ----------
        X : array_like of shape (n_windows, n_times)
            Raw windows of the length seen in ``fit``.

        Returns
        -------
        stats : ndarray of shape (n_windows, 7)
            In the order of :data:`RAW_STAT_NAMES`, in the floating dtype of
            ``X`` (float64 for integer input).

        Raises
        ------
        ValueError
            If the windows' length differs from the one seen in ``fit``.
        ParameterError
            As in :meth:`fit`.
        """
        check_is_fitted(self)
        X = self._check_X(X, reset=False)
        return raw_window_statistics(X, axis=-1)

    def get_feature_names_out(self, input_features: ArrayLike | None = None) -> np.ndarray:
        """Names of the seven output features.

        Parameters
        ----------
        input_features : array_like of str or None, default=None
            Ignored (the names do not depend on the input).

        Returns
        -------
        ndarray of str
            :data:`RAW_STAT_NAMES`.
        """
        check_is_fitted(self)
        return np.asarray(RAW_STAT_NAMES, dtype=object)
