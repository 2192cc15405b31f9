"""Scaling of the features to [0, 1], fitted on training data only.

New data from new operating conditions routinely fall outside the range of
the training data; that is the situation gearpipe is about, so the scalers
here report it (a warning with the numbers, :meth:`out_of_range_report`)
and by default leave the values unclipped.
"""
from __future__ import annotations

from numbers import Real
from collections.abc import Sequence

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, OneToOneFeatureMixin, TransformerMixin
from .._sklearn import Interval, fit_context as _fit_context
from sklearn.utils.validation import FLOAT_DTYPES, check_is_fitted, validate_data
from numpy.typing import ArrayLike

from .._validation import ParameterError, _suggest
from ._docs import fill_doc
from ._vector import CONDITION_COLUMNS, FEATURE_NAMES
from ._warnings import OutOfRangeWarning, warn_external

__all__ = ["UnitRangeScaler", "ConditionAppender"]

_REPORT_COLUMNS = ("n_below", "n_above", "fraction_out", "scaled_min", "scaled_max", "fitted_min", "fitted_max")
_MAX_LISTED = 5


def _check_all_finite(X, names, owner):
    bad = ~np.isfinite(X)
    if bad.any():
        row, col = (int(i) for i in np.argwhere(bad)[0])
        n_bad = int(bad.sum())
        raise ParameterError(
            f"{owner}: the input holds {n_bad} NaN or inf value(s); the first is {X[row, col]!r} "
            f"in feature {names[col]!r} (column {col}) at row {row}. Drop or impute those rows first."
        )


@fill_doc
class UnitRangeScaler(OneToOneFeatureMixin, TransformerMixin, BaseEstimator):
    """Scale each feature to [0, 1] by the range of the training data.

    ``fit`` learns each feature's minimum and maximum; ``transform`` maps
    them to 0 and 1: ``(X - data_min_) / data_range_``. The training data
    land in [0, 1] exactly. New data outside the fitted range are
    **reported, not hidden**: ``transform`` warns (:class:`OutOfRangeWarning`)
    with the count, fraction and extremes per feature, and
    :meth:`out_of_range_report` gives the same numbers as a table. They are
    clipped only when ``clip=True``, and then still reported.

    Parameters
    ----------
    %(clip)s
    %(tol)s

    Attributes
    ----------
    data_min_ : ndarray of shape (n_features,)
        Per-feature minimum of the training data.
    data_max_ : ndarray of shape (n_features,)
        Per-feature maximum of the training data.
    data_range_ : ndarray of shape (n_features,)
        ``data_max_ - data_min_``. A feature constant in the training data
        (range 0) is divided by 1 instead: its training value maps to 0, and
        any other value counts as out of range (whatever ``tol``).
    n_features_in_ : int
        Number of features seen in ``fit``.
    feature_names_in_ : ndarray of shape (n_features,)
        Column names, when ``fit`` got a DataFrame with string column names.

    See Also
    --------
    ConditionAppender : the 20 features and the operating condition from a DataFrame.
    sklearn.preprocessing.MinMaxScaler : the same map, which clips or extrapolates silently.

    Notes
    -----
    The scaler learns from ``fit`` only; ``transform`` and
    :meth:`out_of_range_report` never change it.

    Examples
    --------
    >>> import numpy as np
    >>> scaler = UnitRangeScaler().fit([[0.0, 10.0], [2.0, 20.0]])
    >>> scaler.transform([[1.0, 15.0]])
    array([[0.5, 0.5]])
    """

    _parameter_constraints = {
        "clip": ["boolean"],
        "tol": [Interval(Real, 0, None, closed="left")],
    }

    def __init__(self, *, clip: bool = False, tol: float = 1e-9) -> None:
        self.clip = clip
        self.tol = tol

    def _names(self):
        if hasattr(self, "feature_names_in_"):
            return [str(n) for n in self.feature_names_in_]
        return [f"x{i}" for i in range(self.n_features_in_)]

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: ArrayLike | pd.DataFrame, y: ArrayLike | None = None) -> UnitRangeScaler:
        """Learn the per-feature minimum and maximum of the training data.

        Parameters
        ----------
        X : array_like or DataFrame of shape (n_samples, n_features)
            Training data; finite.
        y : array_like or None, default=None
            Ignored.

        Returns
        -------
        self : UnitRangeScaler
            The fitted scaler.

        Raises
        ------
        ParameterError
            If ``X`` holds NaN or inf (naming the feature and row).
        """
        X = validate_data(self, X, dtype=FLOAT_DTYPES, ensure_all_finite=False)
        _check_all_finite(X, self._names(), f"{type(self).__name__}.fit")
        self.data_min_ = np.min(X, axis=0)
        self.data_max_ = np.max(X, axis=0)
        self.data_range_ = self.data_max_ - self.data_min_
        return self

    def _scaled(self, X, owner):
        """Return (scaled X, constant-feature deviations below, above)."""
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=FLOAT_DTYPES, copy=True, ensure_all_finite=False)
        _check_all_finite(X, self._names(), owner)
        const = self.data_range_ == 0
        # A feature constant in training has no range: any other value is out of it.
        const_below = const & (X < self.data_min_)
        const_above = const & (X > self.data_max_)
        divisor = np.where(const, 1.0, self.data_range_).astype(X.dtype, copy=False)
        X -= self.data_min_.astype(X.dtype, copy=False)
        X /= divisor
        return X, const_below, const_above

    def _report(self, scaled):
        Xt, const_below, const_above = scaled
        below = (Xt < -self.tol) | const_below
        above = (Xt > 1 + self.tol) | const_above
        n = max(Xt.shape[0], 1)
        report = pd.DataFrame(
            {
                "n_below": below.sum(axis=0),
                "n_above": above.sum(axis=0),
                "fraction_out": (below | above).sum(axis=0) / n,
                "scaled_min": Xt.min(axis=0) if Xt.shape[0] else np.nan,
                "scaled_max": Xt.max(axis=0) if Xt.shape[0] else np.nan,
                "fitted_min": self.data_min_,
                "fitted_max": self.data_max_,
            },
            index=pd.Index(self._names(), name="feature"),
        )
        return report.loc[:, list(_REPORT_COLUMNS)]

    def _transform(self, X, owner):
        scaled = self._scaled(X, owner)
        Xt = scaled[0]
        report = self._report(scaled)
        out = report[report["fraction_out"] > 0]
        if len(out):
            n_values = int(out["n_below"].sum() + out["n_above"].sum())
            worst = out.sort_values("fraction_out", ascending=False).head(_MAX_LISTED)
            listed = "; ".join(
                f"{name}: {row.fraction_out:.1%} (scaled min {row.scaled_min:.4g}, max {row.scaled_max:.4g})"
                for name, row in worst.iterrows()
            )
            more = f"; and {len(out) - _MAX_LISTED} more feature(s)" if len(out) > _MAX_LISTED else ""
            action = "clipped to [0, 1] (clip=True)" if self.clip else "left unclipped (clip=False)"
            warn_external(
                f"{owner}: {n_values} of {Xt.size} values in {len(out)} of {Xt.shape[1]} feature(s) "
                f"fall outside the range fitted on the training data (by more than tol={self.tol:g}): "
                f"{listed}{more}. They are {action}; see out_of_range_report(X) for every feature.",
                OutOfRangeWarning,
            )
        if self.clip:
            np.clip(Xt, 0.0, 1.0, out=Xt)
        return Xt

    def transform(self, X: ArrayLike | pd.DataFrame) -> np.ndarray:
        """Scale ``X`` by the fitted range; warn when values fall outside [0, 1].

        Parameters
        ----------
        X : array_like or DataFrame of shape (n_samples, n_features)
            Data to scale; finite, with the features of ``fit``.

        Returns
        -------
        Xt : ndarray of shape (n_samples, n_features)
            Scaled data, in the floating dtype of ``X``. Values outside
            [0, 1] (by more than ``tol``) stay as they are unless ``clip``.

        Warns
        -----
        OutOfRangeWarning
            When any value falls outside [-tol, 1 + tol], with the counts and
            extremes of the worst features.

        Raises
        ------
        ParameterError
            If ``X`` holds NaN or inf (naming the feature and row).
        """
        return self._transform(X, f"{type(self).__name__}.transform")

    def out_of_range_report(self, X: ArrayLike | pd.DataFrame) -> pd.DataFrame:
        """Per feature, how much of ``X`` falls outside the fitted range.

        Parameters
        ----------
        X : array_like or DataFrame of shape (n_samples, n_features)
            Data to check, as for :meth:`transform`.

        Returns
        -------
        report : DataFrame of shape (n_features, 7)
            Indexed by feature name, with the columns ``n_below`` and
            ``n_above`` (values below ``-tol`` and above ``1 + tol`` after
            scaling), ``fraction_out`` (their share of the rows),
            ``scaled_min`` and ``scaled_max`` (extremes after scaling, before
            any clipping) and ``fitted_min`` and ``fitted_max`` (the training
            range in the units of the feature).
        """
        return self._report(self._scaled(X, f"{type(self).__name__}.out_of_range_report"))

    def inverse_transform(self, X: ArrayLike) -> np.ndarray:
        """Map scaled values back to the units of the features.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Scaled data.

        Returns
        -------
        X_orig : ndarray of shape (n_samples, n_features)
            ``X * data_range_ + data_min_`` (features constant in training
            use a range of 1).
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=FLOAT_DTYPES, copy=True, ensure_all_finite=False)
        _check_all_finite(X, self._names(), f"{type(self).__name__}.inverse_transform")
        divisor = np.where(self.data_range_ == 0, 1.0, self.data_range_).astype(X.dtype, copy=False)
        X *= divisor
        X += self.data_min_.astype(X.dtype, copy=False)
        return X

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.transformer_tags.preserves_dtype = ["float64", "float32"]
        return tags


@fill_doc
class ConditionAppender(TransformerMixin, BaseEstimator):
    """Scale the 20 features and append the scaled operating condition.

    Takes the DataFrame of :func:`extract_features` (feature columns,
    condition columns, metadata), picks the feature columns and then the
    condition columns, and scales all of them to [0, 1] with one
    :class:`UnitRangeScaler` fitted on the training data: the paper's
    "operating conditions treated as features next to the signal features".
    Other columns (labels, ids) are ignored.

    Parameters
    ----------
    feature_columns : sequence of str or None, default=None
        Feature columns, in output order; ``None`` means :data:`FEATURE_NAMES`.
    condition_columns : sequence of str, default=('speed_hz', 'load')
        Operating-condition columns appended after the features; may be empty.
    %(clip)s
    %(tol)s

    Attributes
    ----------
    columns_ : list of str
        The output columns: ``feature_columns`` then ``condition_columns``.
    scaler_ : UnitRangeScaler
        The fitted scaler of ``columns_``.
    n_features_in_ : int
        Number of columns of the DataFrame seen in ``fit``.

    See Also
    --------
    UnitRangeScaler : the scaler; use it inside a
        :class:`sklearn.compose.ColumnTransformer` for other layouts.

    Examples
    --------
    >>> import pandas as pd
    >>> df = pd.DataFrame({"f": [1.0, 3.0], "speed_hz": [20.0, 30.0], "label": ["a", "b"]})
    >>> ConditionAppender(feature_columns=["f"], condition_columns=["speed_hz"]).fit_transform(df)
    array([[0., 0.],
           [1., 1.]])
    """

    _parameter_constraints = {
        "feature_columns": [None, list, tuple],
        "condition_columns": [list, tuple],
        "clip": ["boolean"],
        "tol": [Interval(Real, 0, None, closed="left")],
    }

    def __init__(self, *, feature_columns: Sequence[str] | None = None,
                 condition_columns: Sequence[str] = CONDITION_COLUMNS, clip: bool = False, tol: float = 1e-9) -> None:
        self.feature_columns = feature_columns
        self.condition_columns = condition_columns
        self.clip = clip
        self.tol = tol

    def _columns(self):
        features = list(FEATURE_NAMES if self.feature_columns is None else self.feature_columns)
        columns = features + list(self.condition_columns)
        dup = sorted({c for c in columns if columns.count(c) > 1})
        if dup:
            raise ParameterError(f"ConditionAppender: column(s) {dup} listed more than once.")
        return columns

    def _select(self, X, columns, owner):
        if not isinstance(X, pd.DataFrame):
            raise TypeError(
                f"{owner}: X must be a pandas DataFrame with the columns {columns[:3]}..., got "
                f"{type(X).__name__}. Pass the DataFrame of gearpipe.features.extract_features, or use "
                "UnitRangeScaler on arrays."
            )
        present = [str(c) for c in X.columns]
        missing = [c for c in columns if c not in X.columns]
        if missing:
            hint = _suggest(missing[0], present)
            raise ParameterError(
                f"{owner}: the DataFrame lacks the column(s) {missing} (it has {len(present)} columns).{hint}"
            )
        sub = X.loc[:, columns]
        bad = [c for c in columns if not pd.api.types.is_numeric_dtype(sub[c]) or pd.api.types.is_bool_dtype(sub[c])]
        if bad:
            raise TypeError(f"{owner}: column(s) {bad} must be numeric, got dtypes {[str(sub[c].dtype) for c in bad]}.")
        return sub

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: pd.DataFrame, y: ArrayLike | None = None) -> ConditionAppender:
        """Pick the columns and fit the scaler on them.

        Parameters
        ----------
        X : DataFrame of shape (n_samples, n_columns)
            Training table with at least the feature and condition columns.
        y : array_like or None, default=None
            Ignored.

        Returns
        -------
        self : ConditionAppender
            The fitted transformer.

        Raises
        ------
        ParameterError
            If a column is missing (named, with a close match) or holds NaN or inf.
        TypeError
            If ``X`` is not a DataFrame or a column is not numeric.
        """
        columns = self._columns()
        sub = self._select(X, columns, "ConditionAppender.fit")
        self.scaler_ = UnitRangeScaler(clip=self.clip, tol=self.tol).fit(sub)
        self.columns_ = columns
        self.n_features_in_ = X.shape[1]
        return self

    def transform(self, X: pd.DataFrame) -> np.ndarray:
        """Scale the feature and condition columns of ``X``.

        Parameters
        ----------
        X : DataFrame of shape (n_samples, n_columns)
            Table with the columns of ``fit``.

        Returns
        -------
        Xt : ndarray of shape (n_samples, n_out)
            Scaled features, then scaled conditions, ``n_out = len(columns_)`` (a DataFrame with
            ``set_output(transform="pandas")``).

        Warns
        -----
        OutOfRangeWarning
            When values fall outside the training range, as in
            :meth:`UnitRangeScaler.transform`.
        """
        check_is_fitted(self)
        sub = self._select(X, self.columns_, "ConditionAppender.transform")
        return self.scaler_._transform(sub, "ConditionAppender.transform")

    def out_of_range_report(self, X: pd.DataFrame) -> pd.DataFrame:
        """Per column, how much of ``X`` falls outside the fitted range.

        Parameters
        ----------
        X : DataFrame of shape (n_samples, n_columns)
            Table with the columns of ``fit``.

        Returns
        -------
        report : DataFrame
            As :meth:`UnitRangeScaler.out_of_range_report`, one row per
            column of ``columns_``.
        """
        check_is_fitted(self)
        sub = self._select(X, self.columns_, "ConditionAppender.out_of_range_report")
        return self.scaler_.out_of_range_report(sub)

    def get_feature_names_out(self, input_features: ArrayLike | None = None) -> np.ndarray:
        """Names of the output columns.

        Parameters
        ----------
        input_features : array_like of str or None, default=None
            Ignored (the output columns are fixed by ``fit``).

        Returns
        -------
        ndarray of str
            ``columns_``.
        """
        check_is_fitted(self)
        return np.asarray(self.columns_, dtype=object)
