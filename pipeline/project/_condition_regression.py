"""Two alternatives to the nuisance-attribute projection that extrapolate to unseen conditions.

:class:`ConditionRegression` fits how each feature moves with the physical
operating condition (speed, load) and removes that part, so the correction
continues linearly to a speed never trained on. :class:`HealthyReference`
measures the healthy state at each condition from reference windows known
to be healthy (in deployment the healthy data at a new condition come
first) and expresses every window relative to it.
"""
from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted
from numpy.typing import ArrayLike

from .._validation import DataFormatError, ParameterError, check_option

__all__ = ["ConditionRegression", "HealthyReference"]

#: A condition spread below this share of its magnitude is a single set point (its scatter, not a trend).
_MIN_SPREAD = 0.05


def _as_2d(a, name, n):
    a = np.asarray(a, dtype=np.float64)
    a = a[:, None] if a.ndim == 1 else a
    if a.ndim != 2 or a.shape[0] != n:
        raise DataFormatError(f"{name!r} must have one row per sample ({n}), got shape {a.shape}.")
    if not np.all(np.isfinite(a)):
        raise DataFormatError(f"{name!r} holds NaN or inf.")
    return a


class ConditionRegression(TransformerMixin, BaseEstimator):
    """Remove the part of each feature that a linear model in the operating condition explains.

    ``fit`` regresses every feature on the conditions ``C`` (e.g. speed in
    Hz and load), either with one intercept per class and slopes shared by
    all classes (``reference='within-class'``) or on the healthy rows alone
    (``reference='healthy'``); ``transform`` subtracts
    ``(C - c_mean_) @ coef_``. Being linear in the physical condition, the
    correction extrapolates to an unseen speed, unlike a projection learned
    from condition labels.

    Parameters
    ----------
    reference : {'within-class', 'healthy'}, default='within-class'
        Which rows define the condition effect.
    healthy_label : int or str, default=0
        The healthy class for ``reference='healthy'``.
    ridge : float, default=1e-6
        Ridge penalty on the slopes, relative to the condition variance
        (keeps a nearly constant condition from blowing up a slope).

    Attributes
    ----------
    coef_ : ndarray of shape (n_conditions, n_features)
        Slope of each feature per unit of each condition.
    c_mean_ : ndarray of shape (n_conditions,)
        Mean condition of the rows the slopes were fitted on.
    fitted_conditions_ : ndarray of bool, shape (n_conditions,)
        The conditions whose training spread exceeds 5 % of their magnitude;
        the others get zero slope (one set point holds no slope to learn).
    n_features_in_ : int
    """

    def __init__(self, reference: str = "within-class", healthy_label: int | str = 0, ridge: float = 1e-6) -> None:
        self.reference = reference
        self.healthy_label = healthy_label
        self.ridge = ridge

    def fit(self, X: ArrayLike, y: ArrayLike, *, conditions: ArrayLike) -> ConditionRegression:
        """Fit the slopes of the features on the operating condition.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Scaled features.
        y : array_like of shape (n_samples,)
            Class labels (slopes are fitted within classes, or on the healthy class).
        conditions : array_like of shape (n_samples,) or (n_samples, n_conditions)
            Operating condition of each row (e.g. speed in Hz, load).

        Returns
        -------
        ConditionRegression
            ``self``, fitted.

        Raises
        ------
        ParameterError
            If ``reference='healthy'`` and the healthy class has too few rows.
        """
        check_option("reference", self.reference, ("within-class", "healthy"))
        X = np.asarray(X, dtype=np.float64)
        y = np.asarray(y)
        C = _as_2d(conditions, "conditions", X.shape[0])
        if self.reference == "healthy":
            rows = y == self.healthy_label
            if rows.sum() < C.shape[1] + 1:
                raise ParameterError(
                    f"ConditionRegression(reference='healthy') needs at least {C.shape[1] + 1} rows of the healthy "
                    f"class {self.healthy_label!r} in the training data, got {int(rows.sum())}.")
            Xr, Cr = X[rows], C[rows]
            Xc = Xr - Xr.mean(0)
            Cc = Cr - Cr.mean(0)
        else:
            Xr, Cr = X, C
            Xc, Cc = X.copy(), C.copy()
            for label in np.unique(y):  # remove each class's mean: slopes within classes
                m = y == label
                Xc[m] -= X[m].mean(0)
                Cc[m] -= C[m].mean(0)
        # a condition that barely varies in training (scatter around one set point) has no slope to learn:
        # fitted on the scatter, it would extrapolate noise
        # (measured on the centred conditions: a condition that varies between classes but not within
        # them leaves no within-class slope either)
        spread = np.ptp(Cc, axis=0) > _MIN_SPREAD * np.maximum(np.abs(Cr).max(axis=0), 1e-300)
        self.coef_ = np.zeros((C.shape[1], X.shape[1]))
        if spread.any():
            Cs = Cc[:, spread]
            gram = Cs.T @ Cs
            gram += self.ridge * np.trace(gram) / Cs.shape[1] * np.eye(Cs.shape[1])
            self.coef_[spread] = np.linalg.solve(gram, Cs.T @ Xc)
        self.fitted_conditions_ = spread
        self.c_mean_ = Cr.mean(0)
        self.n_features_in_ = X.shape[1]
        return self

    def transform(self, X: ArrayLike, *, conditions: ArrayLike) -> np.ndarray:
        """Remove the fitted condition trend: ``X - (C - c_mean_) @ coef_``.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Scaled features.
        conditions : array_like of shape (n_samples,) or (n_samples, n_conditions)
            Operating condition of each row.

        Returns
        -------
        ndarray of shape (n_samples, n_features)
            Features at the mean training condition.
        """
        check_is_fitted(self, "coef_")
        X = np.asarray(X, dtype=np.float64)
        C = _as_2d(conditions, "conditions", X.shape[0])
        return X - (C - self.c_mean_) @ self.coef_


class HealthyReference(TransformerMixin, BaseEstimator):
    """Express every window relative to the healthy state measured at its own condition.

    ``fit`` takes the healthy rows of each training condition as that
    condition's reference; ``transform`` subtracts, from every row, the mean
    of the reference rows of its condition, and divides by the pooled
    within-condition healthy standard deviation of the training data (so the
    features stay on one scale). At a condition not seen in training, the
    rows flagged ``reference=True`` in ``transform`` (healthy windows of that
    condition, recorded before the ones to classify) give its reference; a
    condition with neither raises, naming it.

    Parameters
    ----------
    healthy_label : int or str, default=0
        The healthy class.
    scale : bool, default=True
        Divide by the pooled healthy standard deviation of the training data.

    Attributes
    ----------
    means_ : dict
        Condition -> mean healthy feature vector (training conditions).
    scale_ : ndarray of shape (n_features,)
    n_features_in_ : int
    """

    def __init__(self, healthy_label: int | str = 0, scale: bool = True) -> None:
        self.healthy_label = healthy_label
        self.scale = scale

    def fit(self, X: ArrayLike, y: ArrayLike, *, groups: ArrayLike) -> HealthyReference:
        """Learn each training condition's healthy mean and the pooled healthy spread.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Scaled features.
        y : array_like of shape (n_samples,)
            Class labels.
        groups : array_like of shape (n_samples,)
            Operating condition of each row.

        Returns
        -------
        HealthyReference
            ``self``, fitted.

        Raises
        ------
        ParameterError
            If no row is of the healthy class.
        """
        X = np.asarray(X, dtype=np.float64)
        y, groups = np.asarray(y), np.asarray(groups).astype(str)
        self.means_ = {}
        resid = []
        for g in np.unique(groups):
            rows = (groups == g) & (y == self.healthy_label)
            if rows.any():
                self.means_[g] = X[rows].mean(0)
                resid.append(X[rows] - self.means_[g])
        if not self.means_:
            raise ParameterError(f"HealthyReference: the training data hold no row of the healthy class "
                                 f"{self.healthy_label!r}.")
        resid = np.vstack(resid)
        sd = resid.std(0) if len(resid) > 1 else np.ones(X.shape[1])
        # a feature constant in healthy data keeps its unit scale
        self.scale_ = np.where(sd > 1e-12, sd, 1.0) if self.scale else np.ones(X.shape[1])
        self.n_features_in_ = X.shape[1]
        return self

    def transform(self, X: ArrayLike, *, groups: ArrayLike, reference: ArrayLike | None = None) -> np.ndarray:
        """Subtract each row's condition reference and divide by the healthy spread.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Scaled features.
        groups : array_like of shape (n_samples,)
            Operating condition of each row.
        reference : array_like of bool, shape (n_samples,), or None
            Rows that are healthy references of their condition; they set the
            reference of that condition (required at a condition not seen in ``fit``).

        Returns
        -------
        ndarray of shape (n_samples, n_features)
            Features relative to the healthy state at their condition.

        Raises
        ------
        ParameterError
            If a condition has neither training nor reference rows.
        """
        check_is_fitted(self, "means_")
        X = np.asarray(X, dtype=np.float64)
        groups = np.asarray(groups).astype(str)
        reference = np.zeros(len(X), bool) if reference is None else np.asarray(reference, bool)
        out = np.empty_like(X)
        for g in np.unique(groups):
            rows = groups == g
            ref = rows & reference
            if ref.any():
                mean = X[ref].mean(0)
            elif g in self.means_:
                mean = self.means_[g]
            else:
                raise ParameterError(
                    f"HealthyReference: condition {str(g)!r} was not seen in training and has no reference rows: flag "
                    "healthy windows of that condition with reference=True (a 'reference' column), or choose "
                    "another projection.")
            out[rows] = (X[rows] - mean) / self.scale_
        return out
