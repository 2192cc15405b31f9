"""The seed paper's severity pipeline: scaled features, condition projection, appended condition.

:class:`SeverityFeatures` turns a feature table (the output of
:func:`gearpipe.features.extract_features`) into the classifier's input:
the 20 features scaled to [0, 1] on the training data, the working
condition projected out of them (:class:`gearpipe.project.ConditionProjection`),
and the operating condition (speed, load) appended as extra scaled columns.
:func:`make_severity_pipeline` closes it with a classifier.
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.pipeline import Pipeline
from sklearn.utils.validation import check_is_fitted
from numpy.typing import ArrayLike

from .._validation import DataFormatError, ParameterError, check_option
from ..features import CONDITION_COLUMNS, UnitRangeScaler, feature_columns
from ..project import ConditionProjection, ConditionRegression, ConditionStableSelector, HealthyReference
from ._baselines import make_classifier

__all__ = ["SeverityFeatures", "make_severity_pipeline", "severity_fit_params", "PROJECTIONS", "DEFAULT_SEVERITY"]


def _columns(df, names, what):
    if not isinstance(df, pd.DataFrame):
        raise DataFormatError(f"{what}: expected a feature table (pandas DataFrame), got {type(df).__name__}.")
    missing = [c for c in names if c not in df.columns]
    if missing:
        raise DataFormatError(
            f"{what}: the feature table lacks column(s) {missing}; it has {list(df.columns)[:30]}. "
            "Extract features with the same settings as the fitted model."
        )
    # a DataFrame, so that the scalers' out-of-range reports name the columns
    return df[list(names)].astype(float)


#: The classifier settings that won the cross-condition suite (benchmarks/new_conditions.py; README):
#: keyword arguments of :func:`make_severity_pipeline`.
DEFAULT_SEVERITY = {"classifier": "rf", "classifier_params": None, "projection": "none", "conditions": False,
                    "select": "stable", "max_condition_ratio": 0.3, "min_features": 10}

#: Working-condition corrections of :class:`SeverityFeatures`.
PROJECTIONS = ("nap", "regression", "reference", "none")
#: Feature selections of :class:`SeverityFeatures`.
SELECTIONS = ("none", "stable")


def _projection_name(projection):
    """The projection's name; booleans are the former spelling (True: 'nap', False: 'none')."""
    if projection is True:
        return "nap"
    if projection is False or projection is None:
        return "none"
    check_option("projection", projection, PROJECTIONS)
    return projection


class SeverityFeatures(TransformerMixin, BaseEstimator):
    """Scale the features, correct them for the working condition, append the condition.

    Parameters
    ----------
    feature_columns : sequence of str or None, default=None
        Feature columns; None means every feature column of the table
        (:func:`gearpipe.features.feature_columns`: the paper's 20 and the
        indicator family, whichever are present).
    condition_columns : sequence of str, default=('speed_hz', 'load')
        Operating-condition columns appended after the features, scaled by
        ``condition_ranges``; empty for none.
    projection : {'nap', 'regression', 'reference', 'none'} or bool, default='nap'
        How the working condition is removed from the scaled features:
        'nap', the nuisance-attribute projection learned from the condition
        labels (:class:`~gearpipe.project.ConditionProjection`);
        'regression', the part linear in speed and load within each class
        (:class:`~gearpipe.project.ConditionRegression`, extrapolates);
        'reference', relative to healthy reference windows of each condition
        (:class:`~gearpipe.project.HealthyReference`; an unseen condition needs
        rows flagged in ``reference_column``); 'none'. True and False mean
        'nap' and 'none'.
    condition_column : str, default='condition'
        Column of the condition label ('nap' learns from it, 'reference' groups by it).
    n_components : int or 'auto', default='auto'
        Directions removed by 'nap' (see ConditionProjection).
    condition_ranges : dict or None, default=None
        Column -> (low, high) physical range that maps to [0, 1], e.g.
        ``{'speed_hz': (0, 50), 'load': (0, 100)}``; a column not given
        takes (0, 2 x its largest training magnitude), so an unseen speed
        lands at a bounded value instead of being scaled by the training
        spread.
    healthy_label : int or str, default=0
        The healthy class ('reference').
    reference_column : str, default='reference'
        Boolean column flagging healthy reference windows ('reference').
    select : {'none', 'stable'}, default='none'
        'stable' keeps the features whose means move between the training
        recordings of one class (``group_column``: other conditions, other
        repetitions) less than ``max_condition_ratio`` times as much as the
        class means differ (:class:`~gearpipe.project.ConditionStableSelector`);
        with one recording per class every feature is kept.
    max_condition_ratio : float, default=0.5
        The ratio for ``select='stable'``.
    group_column : str, default='recording_id'
        The units compared within a class by ``select='stable'`` (when the
        table has the column; else the conditions).
    min_features : int, default=1
        The most stable features ``select='stable'`` keeps whatever their ratio.

    Attributes
    ----------
    feature_columns_ : list of str
        The features used (after the selection).
    feature_scaler_ : UnitRangeScaler
        Fitted on the training table only.
    selector_ : ConditionStableSelector or None
    projection_ : ConditionProjection, ConditionRegression, HealthyReference or None
    condition_columns_ : list of str
        Condition columns appended (those constant in training are left out, with a warning).
    condition_ranges_ : dict
        Column -> (low, high) used for scaling.
    columns_ : list of str
        Output column names.
    """

    def __init__(self, feature_columns: Sequence[str] | None = None,
                 condition_columns: Sequence[str] = ("speed_hz", "load"), projection: str | bool = "nap",
                 condition_column: str = "condition", n_components: int | str = "auto",
                 condition_ranges: dict[str, Any] | None = None, healthy_label: int | str = 0,
                 reference_column: str = "reference", select: str = "none", max_condition_ratio: float = 0.5,
                 group_column: str = "recording_id", min_features: int = 1) -> None:
        self.feature_columns = feature_columns
        self.condition_columns = condition_columns
        self.projection = projection
        self.condition_column = condition_column
        self.n_components = n_components
        self.condition_ranges = condition_ranges
        self.healthy_label = healthy_label
        self.reference_column = reference_column
        self.select = select
        self.max_condition_ratio = max_condition_ratio
        self.group_column = group_column
        self.min_features = min_features

    def _condition_ranges(self, X):
        given = dict(self.condition_ranges or {})
        ranges, kept = {}, []
        for col in self.condition_columns or ():
            values = _columns(X, [col], "SeverityFeatures.fit")[col].to_numpy()
            lo, hi = given.get(col, (0.0, 2.0 * float(np.max(np.abs(values))) or 1.0))
            if not hi > lo:
                raise ParameterError(f"condition_ranges[{col!r}] must be (low, high) with high > low, got {(lo, hi)}.")
            ranges[col] = (float(lo), float(hi))
            if np.ptp(values) <= 0.01 * (hi - lo):
                continue
            kept.append(col)
        dropped = [c for c in self.condition_columns or () if c not in kept]
        if dropped:
            # one training condition: the columns hold no information, only a trap at a new condition
            warnings.warn(
                f"SeverityFeatures: the training data hold a single value of {dropped} (spread under 1 % of the "
                "range), so these condition columns carry no information; they are left out of the fit.",
                UserWarning, stacklevel=3)
        return ranges, kept

    def _conditions(self, X, what):
        cols = [c for c in CONDITION_COLUMNS if c in X.columns]
        return _columns(X, cols or list(CONDITION_COLUMNS), f"SeverityFeatures.{what}").to_numpy()

    def fit(self, X: pd.DataFrame, y: ArrayLike | None = None) -> SeverityFeatures:
        """Learn the feature scaling, the condition correction and the condition ranges.

        Parameters
        ----------
        X : DataFrame of shape (n_samples, n_columns)
            A feature table: feature columns, and the condition columns that
            the projection and ``condition_columns`` need.
        y : array_like of shape (n_samples,) or None, default=None
            Class labels; required by every projection but 'none'.

        Returns
        -------
        SeverityFeatures
            ``self``, fitted.

        Raises
        ------
        ParameterError
            If a projection is asked for without labels.
        DataFormatError
            If a column that is needed is missing.
        """
        name = _projection_name(self.projection)
        check_option("select", self.select, SELECTIONS)
        columns = list(self.feature_columns) if self.feature_columns is not None else feature_columns(X)
        for what, needed in (("projection", name != "none"), ("select", self.select != "none")):
            if needed and y is None:
                raise ParameterError(f"SeverityFeatures.fit: {what}={getattr(self, what)!r} needs the class labels y.")
        for what, needed in (("projection", name in ("nap", "reference")), ("select", self.select != "none")):
            if needed and self.condition_column not in X.columns:
                raise DataFormatError(f"SeverityFeatures.fit: the feature table lacks the condition column "
                                      f"{self.condition_column!r} that {what}={getattr(self, what)!r} needs.")
        self.selector_ = None
        if self.select == "stable":
            # the ratio is the same for any affine scale of a feature: no scaler needed here
            self.selector_ = ConditionStableSelector(max_ratio=self.max_condition_ratio, min_features=self.min_features).fit(
                _columns(X, columns, "SeverityFeatures.fit"), y,
                condition=X[self.condition_column].astype(str).to_numpy(),
                groups=X[self.group_column].astype(str).to_numpy() if self.group_column in X.columns else None)
            columns = [c for c, keep in zip(columns, self.selector_.support_) if keep]
        self.feature_columns_ = columns
        feats = _columns(X, self.feature_columns_, "SeverityFeatures.fit")
        self.feature_scaler_ = UnitRangeScaler().fit(feats)
        scaled = self.feature_scaler_.transform(feats)
        self.projection_ = None
        if name == "nap":
            cond = X[self.condition_column].astype(str).to_numpy()
            spans = pd.DataFrame({"y": np.asarray(y), "c": cond}).groupby("y")["c"].nunique()
            if spans.max() < 2:
                # nothing to learn a condition direction from: a degraded, not a wrong, result
                warnings.warn(
                    f"SeverityFeatures: no class of the {len(spans)} in the training table spans two or more of its "
                    f"{len(np.unique(cond))} condition(s), so the working condition cannot be separated from the "
                    "class; the projection is skipped for this fit.", UserWarning, stacklevel=2)
            else:
                self.projection_ = ConditionProjection(n_components=self.n_components).fit(scaled, y, condition=cond)
        elif name == "regression":
            self.projection_ = ConditionRegression().fit(scaled, y, conditions=self._conditions(X, "fit"))
        elif name == "reference":
            self.projection_ = HealthyReference(healthy_label=self.healthy_label).fit(
                scaled, y, groups=X[self.condition_column].astype(str).to_numpy())
        self.condition_ranges_, self.condition_columns_ = self._condition_ranges(X)
        self.columns_ = self.feature_columns_ + self.condition_columns_
        self.n_features_in_ = X.shape[1]
        self.feature_names_in_ = np.asarray(X.columns, dtype=object)
        return self

    def transform(self, X: pd.DataFrame) -> np.ndarray:
        """Scale, correct for the condition and append the scaled conditions.

        Parameters
        ----------
        X : DataFrame of shape (n_samples, n_columns)
            A feature table with the columns used in ``fit``.

        Returns
        -------
        ndarray of shape (n_samples, n_out)
            The features, then the conditions; ``n_out = len(columns_)``.
        """
        check_is_fitted(self, "columns_")
        feats = self.feature_scaler_.transform(_columns(X, self.feature_columns_, "SeverityFeatures.transform"))
        if isinstance(self.projection_, ConditionRegression):
            feats = self.projection_.transform(feats, conditions=self._conditions(X, "transform"))
        elif isinstance(self.projection_, HealthyReference):
            if self.condition_column not in X.columns:
                raise DataFormatError(f"SeverityFeatures.transform: the feature table lacks the condition column "
                                      f"{self.condition_column!r} that projection='reference' groups by.")
            ref = (X[self.reference_column].fillna(False).astype(bool).to_numpy()
                   if self.reference_column in X.columns else None)
            feats = self.projection_.transform(feats, groups=X[self.condition_column].astype(str).to_numpy(),
                                               reference=ref)
        elif self.projection_ is not None:
            feats = self.projection_.transform(feats)
        parts = [feats]
        if self.condition_columns_:
            cond = _columns(X, self.condition_columns_, "SeverityFeatures.transform").to_numpy()
            lo = np.array([self.condition_ranges_[c][0] for c in self.condition_columns_])
            hi = np.array([self.condition_ranges_[c][1] for c in self.condition_columns_])
            parts.append((cond - lo) / (hi - lo))
        return np.hstack(parts)

    def get_feature_names_out(self, input_features: ArrayLike | None = None) -> np.ndarray:
        """Names of the output columns: the feature columns, then the condition columns.

        Parameters
        ----------
        input_features : array_like of str or None, default=None
            Ignored (the names come from ``fit``); present for scikit-learn.

        Returns
        -------
        ndarray of str
            ``columns_``.
        """
        check_is_fitted(self, "columns_")
        return np.asarray(self.columns_, dtype=object)


def make_severity_pipeline(classifier: str | Any = "rf", *, projection: str | bool = "none", conditions: bool = False,
                           random_state: int | None = None, classifier_params: dict[str, Any] | None = None,
                           n_components: int | str = "auto", feature_columns: Sequence[str] | None = None,
                           condition_ranges: dict[str, Any] | None = None, select: str = "stable",
                           max_condition_ratio: float = 0.3, min_features: int = 10) -> Pipeline:
    """The whole learning half as an sklearn Pipeline: features -> condition correction -> classifier.

    The defaults are :data:`DEFAULT_SEVERITY`, the configuration that won the
    cross-condition suite (``benchmarks/new_conditions.py``); the seed
    paper's chain is ``make_severity_pipeline('elm', projection='nap', conditions=True)``.

    Parameters
    ----------
    classifier : str or estimator, default='rf'
        A name for :func:`make_classifier` ('elm', 'mlp', 'logreg', 'svm', 'rf') or an estimator.
    projection : {'nap', 'regression', 'reference', 'none'} or bool, default='none'
        How the working condition is removed from the features (see :class:`SeverityFeatures`).
    conditions : bool, default=False
        Append the operating condition (speed_hz, load), scaled by its physical range.
    random_state : int or None
        Seed of the classifier.
    classifier_params : dict or None
        Extra parameters of the named classifier.
    n_components : int or 'auto'
        Directions removed by the 'nap' projection.
    feature_columns : sequence of str or None
        Feature columns; None: every feature column of the training table.
    condition_ranges : dict or None
        Physical range per condition column (see :class:`SeverityFeatures`).
    select : {'none', 'stable'}, default='stable'
        Keep only the features the training recordings of a class move little
        against the classes (see :class:`SeverityFeatures`).
    max_condition_ratio : float, default=0.3
        The ratio for ``select='stable'``.
    min_features : int, default=10
        The most stable features ``select='stable'`` keeps whatever their ratio.

    Returns
    -------
    sklearn.pipeline.Pipeline
        Steps ``features`` (:class:`SeverityFeatures`) and ``classifier``; fit it on a
        feature table with ``fit(table, table['severity'], **severity_fit_params(pipe, table))``.
    """
    clf = classifier if hasattr(classifier, "fit") else make_classifier(
        classifier, random_state=random_state, **(classifier_params or {}))
    feats = SeverityFeatures(feature_columns=feature_columns,
                             condition_columns=CONDITION_COLUMNS if conditions else (),
                             projection=projection, n_components=n_components, condition_ranges=condition_ranges,
                             select=select, max_condition_ratio=max_condition_ratio, min_features=min_features)
    return Pipeline([("features", feats), ("classifier", clf)])


def severity_fit_params(pipe: Pipeline, table: pd.DataFrame, *, groups: str = "recording_id") -> dict[str, Any]:
    """Fit parameters routed to the classifier: recording ids for early stopping by group.

    Parameters
    ----------
    pipe : Pipeline
        The severity pipeline (:func:`make_severity_pipeline`).
    table : DataFrame
        The training table.
    groups : str, default='recording_id'
        Column whose values group the windows (the validation split keeps groups whole).

    Returns
    -------
    dict
        Keyword arguments for ``pipe.fit`` (empty when the classifier takes none).
    """
    import inspect

    steps = getattr(pipe, "named_steps", {})
    if "classifier" not in steps:
        return {}
    clf = steps["classifier"]
    if groups in table.columns and "groups" in inspect.signature(clf.fit).parameters:
        return {"classifier__groups": table[groups].astype(str).to_numpy()}
    return {}
