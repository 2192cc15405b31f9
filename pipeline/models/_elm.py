"""Extreme learning machine: a random hidden layer and ridge-regression output weights."""
from __future__ import annotations

import copy
from numbers import Integral, Real

import numpy as np
import scipy.linalg
from scipy.special import expit, softmax
from sklearn.base import BaseEstimator, ClassifierMixin
from .._sklearn import Interval, StrOptions, fit_context as _fit_context
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data
from numpy.typing import ArrayLike

from .._validation import ParameterError, check_range
from ._chance import warn_if_near_chance

__all__ = ["ExtremeLearningMachine", "elm_output_update", "ACTIVATIONS"]

#: Activations of the hidden layer.
ACTIVATIONS = ("sigmoid", "tanh", "relu")


def _activate(Z, activation):
    if activation == "sigmoid":
        return expit(Z, out=Z)
    if activation == "tanh":
        return np.tanh(Z, out=Z)
    return np.maximum(Z, 0.0, out=Z)


def _solve_pos(A, B):
    """Solve ``A x = B`` for a symmetric positive (semi-)definite ``A``; least squares if Cholesky fails."""
    try:
        return scipy.linalg.solve(A, B, assume_a="pos")
    except np.linalg.LinAlgError:
        return scipy.linalg.lstsq(A, B)[0]


def _ridge(H, T, alpha):
    """``(H^T H + alpha I)^-1 H^T T``, through the smaller of the primal and dual systems."""
    n, m = H.shape
    if alpha == 0:
        return np.linalg.lstsq(H, T, rcond=None)[0]
    if n >= m:
        A = H.T @ H
        A[np.diag_indices_from(A)] += alpha
        return _solve_pos(A, H.T @ T)
    # dual form: H^T (H H^T + alpha I)^-1 T, the same matrix when n < m
    K = H @ H.T
    K[np.diag_indices_from(K)] += alpha
    return H.T @ _solve_pos(K, T)


class ExtremeLearningMachine(ClassifierMixin, BaseEstimator):
    """Extreme learning machine classifier (single hidden layer, random and fixed).

    The input weights ``W`` and biases ``b`` of the hidden layer are drawn at
    random and never trained; the hidden activations ``H = g(X W + b)`` are
    fitted to the one-hot targets ``T`` by ridge regression, which has a
    closed form::

        beta = (H^T H + alpha I)^-1 H^T T.

    Parameters
    ----------
    n_hidden : int, default=200
        Number of hidden units.
    activation : {'sigmoid', 'tanh', 'relu'}, default='sigmoid'
        Activation ``g`` of the hidden layer.
    alpha : float, default=0.1
        Ridge penalty on the output weights (0 gives the minimum-norm least
        squares solution through the pseudo-inverse).  On features scaled to
        [0, 1], 1e-3 over-fits when the test conditions extrapolate the
        training ones (GFD a1, loads 0-40 % -> 50-90 %: 93.6 % against
        99.9 % at 0.1; benchmarks/gfd_cross_load.py).
    random_state : None, int or numpy.random.Generator, default=None
        Seed of the hidden layer: ``W`` and ``b`` are uniform on [-1, 1],
        drawn from ``numpy.random.default_rng(random_state)``. ``None`` draws
        fresh entropy at every ``fit``.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
        Class labels.
    input_weights_ : ndarray of shape (n_features, n_hidden)
        ``W``.
    biases_ : ndarray of shape (n_hidden,)
        ``b``.
    output_weights_ : ndarray of shape (n_hidden, n_classes)
        ``beta``.
    n_features_in_ : int
        Number of features seen in ``fit``.
    feature_names_in_ : ndarray of shape (n_features,)
        Feature names, when ``fit`` got a DataFrame with string column names.

    See Also
    --------
    elm_output_update : re-solve ``beta`` on target data, regularised toward this model.
    MLPClassifierTorch : a trained multilayer perceptron.

    Notes
    -----
    The input weights are not scaled to the data: they suit features of
    order one, such as the [0, 1] features of
    :class:`~gearpipe.features.UnitRangeScaler`. Scale other data first.

    ``predict_proba`` is the softmax of the raw outputs ``H beta``: a score
    in [0, 1] that sums to one and ranks like the outputs, but it is not
    calibrated (the outputs regress one-hot targets, so they lie near
    [0, 1], and their softmax is much flatter than the true class
    probabilities). Use :class:`~sklearn.calibration.CalibratedClassifierCV`
    when probabilities matter.

    References
    ----------
    .. [1] G.-B. Huang, Q.-Y. Zhu and C.-K. Siew, "Extreme learning machine:
       theory and applications", Neurocomputing 70 (2006), pp. 489-501.
    .. [2] G.-B. Huang, H. Zhou, X. Ding and R. Zhang, "Extreme learning
       machine for regression and multiclass classification", IEEE Trans.
       Systems, Man, and Cybernetics B 42 (2012), pp. 513-529.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(-1, 1, (400, 2))
    >>> y = (X[:, 0] * X[:, 1] > 0).astype(int)
    >>> elm = ExtremeLearningMachine(random_state=0).fit(X[:300], y[:300])
    >>> bool(elm.score(X[300:], y[300:]) > 0.9)
    True
    """

    _parameter_constraints = {
        "n_hidden": [Interval(Integral, 1, None, closed="left")],
        "activation": [StrOptions(set(ACTIVATIONS))],
        "alpha": [Interval(Real, 0, None, closed="left")],
        "random_state": [None, Interval(Integral, 0, None, closed="left"), np.random.Generator],
    }

    def __init__(self, n_hidden: int = 200, activation: str = "sigmoid", alpha: float = 0.1,
                 random_state: int | np.random.Generator | None = None) -> None:
        self.n_hidden = n_hidden
        self.activation = activation
        self.alpha = alpha
        self.random_state = random_state

    # ------------------------------------------------------------------ internals
    def _hidden(self, X):
        Z = X @ self.input_weights_
        Z += self.biases_
        return _activate(Z, self.activation)

    def _targets(self, y_idx):
        T = np.zeros((y_idx.shape[0], self.classes_.shape[0]))
        T[np.arange(y_idx.shape[0]), y_idx] = 1.0
        return T

    def _encode(self, y, owner):
        """Indices of ``y`` in ``classes_``; raise for labels the model does not know."""
        y = np.asarray(y)
        known = np.isin(y, self.classes_)
        if not known.all():
            unknown = np.unique(y[~known])
            raise ParameterError(
                f"{owner}: y holds label(s) {list(unknown[:5])} that the fitted model does not know; its classes "
                f"are {list(self.classes_)}. Target data must use the source classes (a subset is fine)."
            )
        return np.searchsorted(self.classes_, y)

    # ------------------------------------------------------------------ API
    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: ArrayLike, y: ArrayLike) -> ExtremeLearningMachine:
        """Draw the hidden layer and solve the output weights.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Training features, finite.
        y : array_like of shape (n_samples,)
            Class labels.

        Returns
        -------
        self : ExtremeLearningMachine
            The fitted classifier.

        Raises
        ------
        ValueError
            If ``X`` holds NaN or inf, or ``y`` is not a classification
            target (scikit-learn's messages).

        Warns
        -----
        NearChanceWarning
            When the training accuracy stays near chance (with the likely
            causes, such as constant features).
        """
        X, y = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y)
        self.classes_, y_idx = np.unique(y, return_inverse=True)
        rng = np.random.default_rng(self.random_state)
        self.input_weights_ = rng.uniform(-1.0, 1.0, (X.shape[1], self.n_hidden))
        self.biases_ = rng.uniform(-1.0, 1.0, self.n_hidden)
        H = self._hidden(X)
        self.output_weights_ = _ridge(H, self._targets(y_idx), float(self.alpha))
        warn_if_near_chance(y_idx, np.argmax(H @ self.output_weights_, axis=1), owner=f"{type(self).__name__}.fit",
                            X=X)
        return self

    def hidden_activations(self, X: ArrayLike) -> np.ndarray:
        """The hidden-layer activations ``H = g(X W + b)``.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Features.

        Returns
        -------
        H : ndarray of shape (n_samples, n_hidden)
            Hidden activations.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        return self._hidden(X)

    def _outputs(self, X):
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, dtype=np.float64)
        return self._hidden(X) @ self.output_weights_

    def decision_function(self, X: ArrayLike) -> np.ndarray:
        """Raw outputs ``H beta``.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Features.

        Returns
        -------
        scores : ndarray of shape (n_samples,) or (n_samples, n_classes)
            One column per class; for two classes the difference of the
            outputs (class 1 minus class 0), positive for ``classes_[1]``.
        """
        out = self._outputs(X)
        if self.classes_.shape[0] == 2:
            return out[:, 1] - out[:, 0]
        return out

    def predict(self, X: ArrayLike) -> np.ndarray:
        """Class of the largest output.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Features.

        Returns
        -------
        y_pred : ndarray of shape (n_samples,)
            Predicted labels.
        """
        scores = self._outputs(X)
        return self.classes_[np.argmax(scores, axis=1)]

    def predict_proba(self, X: ArrayLike) -> np.ndarray:
        """Softmax of the outputs: a score per class, not a calibrated probability.

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Features.

        Returns
        -------
        proba : ndarray of shape (n_samples, n_classes)
            Rows sum to one and rank like :meth:`decision_function`; see the
            Notes of the class on calibration.
        """
        return softmax(self._outputs(X), axis=1)

    def fit_transfer(self, X: ArrayLike, y: ArrayLike, *, lam: float = 1.0) -> ExtremeLearningMachine:
        """A copy whose output weights are re-solved on target data, regularised toward this model.

        Same as :func:`elm_output_update` (``self`` is not changed).

        Parameters
        ----------
        X : array_like of shape (n_samples, n_features)
            Target-condition features.
        y : array_like of shape (n_samples,)
            Their labels, among ``classes_``.
        lam : float, default=1.0
            Pull toward the source output weights.

        Returns
        -------
        model : ExtremeLearningMachine
            The updated copy.
        """
        return elm_output_update(self, X, y, lam=lam)


def elm_output_update(model: ExtremeLearningMachine, X: ArrayLike, y: ArrayLike, *,
                      lam: float) -> ExtremeLearningMachine:
    """Re-solve an ELM's output weights on target data, regularised toward the source weights.

    Keeps the hidden layer of ``model`` and solves::

        beta_t = argmin ||H_t beta - T_t||^2 + lam ||beta - beta_s||^2
               = (H_t^T H_t + lam I)^-1 (H_t^T T_t + lam beta_s),

    where ``H_t`` are the hidden activations of the target samples, ``T_t``
    their one-hot labels and ``beta_s`` the output weights of ``model``.
    As ``lam`` grows the result returns to ``beta_s``; as it shrinks to 0 it
    becomes the least-squares fit of the target data alone on the same
    hidden layer. The source ridge ``alpha`` is not applied again: the pull
    toward ``beta_s`` takes its place.

    Parameters
    ----------
    model : ExtremeLearningMachine
        A fitted (source) model; not changed.
    X : array_like of shape (n_samples, n_features)
        Target-condition features (few samples are fine).
    y : array_like of shape (n_samples,)
        Their labels; each must be one of ``model.classes_`` (classes absent
        from the target data keep being predicted through ``beta_s``).
    lam : float
        Strength of the pull toward ``beta_s``, >= 0. With ``lam=0`` and
        fewer target samples than hidden units the least-squares problem is
        underdetermined and the minimum-norm solution is returned.

    Returns
    -------
    model_t : ExtremeLearningMachine
        A deep copy of ``model`` with ``output_weights_ = beta_t``.

    Raises
    ------
    ParameterError
        If ``y`` holds a label the model does not know, or ``lam`` is
        negative or not finite.
    ValueError
        If ``X`` has another number of features than the model, or holds
        NaN or inf.

    References
    ----------
    .. [1] L. Zhang and D. Zhang, "Domain adaptation extreme learning
       machines for drift compensation in E-nose systems", IEEE Trans.
       Instrumentation and Measurement 64 (2015), pp. 1790-1801.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(0, 1, (100, 3)); y = (X[:, 0] > 0.5).astype(int)
    >>> source = ExtremeLearningMachine(n_hidden=20, random_state=0).fit(X, y)
    >>> target = elm_output_update(source, X[:10] + 0.1, y[:10], lam=1e9)
    >>> bool(np.allclose(target.output_weights_, source.output_weights_))
    True
    """
    if not isinstance(model, ExtremeLearningMachine):
        raise TypeError(f"'model' must be an ExtremeLearningMachine, got {type(model).__name__}.")
    check_is_fitted(model)
    lam = check_range("lam", lam, 0.0, None)
    owner = "elm_output_update"
    X, y = validate_data(model, X, y, reset=False, dtype=np.float64)
    y_idx = model._encode(y, owner)
    H = model._hidden(X)
    T = model._targets(y_idx)
    beta_s = model.output_weights_
    if lam == 0:
        beta_t = np.linalg.lstsq(H, T, rcond=None)[0]
    else:
        n, m = H.shape
        if n >= m:
            A = H.T @ H
            A[np.diag_indices_from(A)] += lam
            beta_t = _solve_pos(A, H.T @ T + lam * beta_s)
        else:
            # Woodbury: beta_s + H^T (H H^T + lam I)^-1 (T - H beta_s), the same solution
            K = H @ H.T
            K[np.diag_indices_from(K)] += lam
            beta_t = beta_s + H.T @ _solve_pos(K, T - H @ beta_s)
    out = copy.deepcopy(model)
    out.output_weights_ = beta_t
    return out
