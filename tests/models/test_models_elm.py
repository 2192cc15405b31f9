"""Extreme learning machine: sklearn contract, nonlinear fit, determinism, transfer update."""
import pickle

import numpy as np
import pytest
import scipy.linalg
from sklearn.linear_model import LogisticRegression
from sklearn.utils.estimator_checks import parametrize_with_checks

from gearpipe._validation import ParameterError
from gearpipe.models import ACTIVATIONS, ExtremeLearningMachine, elm_output_update


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(7)


@pytest.fixture(scope="module")
def xor(rng):
    """XOR-like quadrants: the class is the sign of x0 * x1; no line separates it."""
    X = rng.uniform(-1, 1, (800, 2))
    y = (X[:, 0] * X[:, 1] > 0).astype(int)
    return X[:600], X[600:], y[:600], y[600:]


@pytest.fixture(scope="module")
def source_target(rng):
    X = rng.uniform(0, 1, (300, 4))
    y = np.digitize(X[:, 0] + X[:, 1], [0.7, 1.3])  # 3 classes
    Xt = rng.uniform(0, 1, (150, 4)) + 0.2
    yt = np.digitize(Xt[:, 0] + Xt[:, 1], [1.1, 1.7])
    return X, y, Xt, yt


@parametrize_with_checks(
    [ExtremeLearningMachine(), ExtremeLearningMachine(n_hidden=30, activation="relu", alpha=0.1)]
)
def test_sklearn_compatible(estimator, check):
    check(estimator)


@pytest.mark.parametrize("activation", ACTIVATIONS)
def test_learns_xor_where_logistic_regression_cannot(xor, activation):
    Xtr, Xte, ytr, yte = xor
    assert LogisticRegression().fit(Xtr, ytr).score(Xte, yte) < 0.7
    elm = ExtremeLearningMachine(activation=activation, random_state=0).fit(Xtr, ytr)
    assert elm.score(Xte, yte) > 0.9


def test_shapes_and_consistency(source_target):
    X, y, _, _ = source_target
    elm = ExtremeLearningMachine(n_hidden=50, random_state=0).fit(X, y)
    assert elm.input_weights_.shape == (4, 50) and elm.biases_.shape == (50,)
    assert elm.output_weights_.shape == (50, 3)
    proba = elm.predict_proba(X)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    np.testing.assert_array_equal(elm.classes_[proba.argmax(1)], elm.predict(X))
    np.testing.assert_array_equal(elm.decision_function(X).argmax(1), proba.argmax(1))
    np.testing.assert_allclose(elm.hidden_activations(X) @ elm.output_weights_, elm.decision_function(X))


def test_output_weights_are_the_ridge_solution(source_target):
    """Primal (n >= n_hidden) and dual (n < n_hidden) solves both give (H'H + aI)^-1 H'T."""
    X, y, _, _ = source_target
    for n in (300, 40):  # 300 > 100 hidden units: primal; 40 < 100: dual
        elm = ExtremeLearningMachine(n_hidden=100, alpha=0.05, random_state=1).fit(X[:n], y[:n])
        H = elm.hidden_activations(X[:n])
        T = np.eye(3)[y[:n]]
        expected = scipy.linalg.solve(H.T @ H + 0.05 * np.eye(100), H.T @ T)
        np.testing.assert_allclose(elm.output_weights_, expected, rtol=1e-6, atol=1e-9)


def test_deterministic_for_a_seed_and_seeds_differ(xor):
    Xtr, Xte, ytr, _ = xor
    a = ExtremeLearningMachine(random_state=3).fit(Xtr, ytr)
    b = ExtremeLearningMachine(random_state=3).fit(Xtr, ytr)
    c = ExtremeLearningMachine(random_state=4).fit(Xtr, ytr)
    np.testing.assert_array_equal(a.predict_proba(Xte), b.predict_proba(Xte))
    np.testing.assert_array_equal(a.predict(Xte), b.predict(Xte))
    assert not np.array_equal(a.predict_proba(Xte), c.predict_proba(Xte))
    gen = ExtremeLearningMachine(random_state=np.random.default_rng(3)).fit(Xtr, ytr)
    assert gen.predict_proba(Xte).shape == (Xte.shape[0], 2)


def test_pickle_round_trip(xor):
    Xtr, Xte, ytr, _ = xor
    elm = ExtremeLearningMachine(random_state=0).fit(Xtr, ytr)
    again = pickle.loads(pickle.dumps(elm))
    np.testing.assert_array_equal(again.predict_proba(Xte), elm.predict_proba(Xte))


# ------------------------------------------------------------------ transfer
def test_transfer_large_lambda_returns_source_weights(source_target):
    X, y, Xt, yt = source_target
    source = ExtremeLearningMachine(n_hidden=60, random_state=0).fit(X, y)
    for n in (150, 10):  # primal and dual (Woodbury) branches
        target = elm_output_update(source, Xt[:n], yt[:n], lam=1e12)
        np.testing.assert_allclose(target.output_weights_, source.output_weights_, atol=1e-8)
        np.testing.assert_array_equal(target.input_weights_, source.input_weights_)


def test_transfer_small_lambda_matches_target_only_fit(source_target):
    X, y, Xt, yt = source_target
    source = ExtremeLearningMachine(n_hidden=20, random_state=0).fit(X, y)
    H = source.hidden_activations(Xt)
    T = np.eye(3)[np.searchsorted(source.classes_, yt)]
    least_squares = np.linalg.lstsq(H, T, rcond=None)[0]
    exact = elm_output_update(source, Xt, yt, lam=0.0)
    np.testing.assert_allclose(exact.output_weights_, least_squares, rtol=1e-8, atol=1e-10)
    # H is ill-conditioned (sigmoids of similar inputs), so compare what the weights produce:
    # the outputs H beta are well-conditioned even where beta itself is not.
    gaps = [
        np.abs(H @ elm_output_update(source, Xt, yt, lam=lam).output_weights_ - H @ least_squares).max()
        for lam in (1e-6, 1e-9, 1e-12)
    ]
    assert gaps[0] > gaps[1] > gaps[2] and gaps[2] < 1e-6


def test_transfer_closed_form_and_branches_agree(source_target):
    X, y, Xt, yt = source_target
    source = ExtremeLearningMachine(n_hidden=40, random_state=2).fit(X, y)
    Xs, ys = Xt[:15], yt[:15]  # 15 < 40 hidden units: the dual branch
    H = source.hidden_activations(Xs)
    T = np.eye(3)[np.searchsorted(source.classes_, ys)]
    lam = 0.3
    expected = np.linalg.solve(H.T @ H + lam * np.eye(40), H.T @ T + lam * source.output_weights_)
    got = elm_output_update(source, Xs, ys, lam=lam)
    np.testing.assert_allclose(got.output_weights_, expected, rtol=1e-6, atol=1e-9)
    method = source.fit_transfer(Xs, ys, lam=lam)
    np.testing.assert_array_equal(method.output_weights_, got.output_weights_)


def test_transfer_leaves_the_source_alone_and_helps_on_target(source_target):
    X, y, Xt, yt = source_target
    source = ExtremeLearningMachine(n_hidden=100, random_state=0).fit(X, y)
    before = source.output_weights_.copy()
    target = elm_output_update(source, Xt[:100], yt[:100], lam=1.0)
    np.testing.assert_array_equal(source.output_weights_, before)
    assert target is not source
    assert target.score(Xt[100:], yt[100:]) > source.score(Xt[100:], yt[100:])


def test_transfer_errors(source_target):
    X, y, Xt, yt = source_target
    source = ExtremeLearningMachine(n_hidden=20, random_state=0).fit(X, y)
    with pytest.raises(ParameterError, match="does not know"):
        elm_output_update(source, Xt[:5], np.array([0, 1, 2, 7, 1]), lam=1.0)
    with pytest.raises(ParameterError, match="'lam'"):
        elm_output_update(source, Xt, yt, lam=-1.0)
    with pytest.raises(ValueError, match="features"):
        elm_output_update(source, Xt[:, :3], yt, lam=1.0)
    with pytest.raises(TypeError, match="ExtremeLearningMachine"):
        elm_output_update(LogisticRegression(), Xt, yt, lam=1.0)


# ------------------------------------------------------------------ errors
def test_wrong_number_of_features(source_target):
    X, y, _, _ = source_target
    elm = ExtremeLearningMachine(n_hidden=10, random_state=0).fit(X, y)
    with pytest.raises(ValueError, match="X has 3 features, but ExtremeLearningMachine is expecting 4"):
        elm.predict(X[:, :3])


def test_nan_input(source_target):
    X, y, _, _ = source_target
    bad = X.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ExtremeLearningMachine().fit(bad, y)
    elm = ExtremeLearningMachine(n_hidden=10, random_state=0).fit(X, y)
    with pytest.raises(ValueError, match="NaN"):
        elm.predict_proba(bad)


def test_invalid_parameters(source_target):
    X, y, _, _ = source_target
    with pytest.raises(ValueError, match="activation"):
        ExtremeLearningMachine(activation="softplus").fit(X, y)
    with pytest.raises(ValueError, match="n_hidden"):
        ExtremeLearningMachine(n_hidden=0).fit(X, y)
    with pytest.raises(ValueError, match="Unknown label type"):
        ExtremeLearningMachine().fit(X, X[:, 0])


def test_predicts_only_known_classes(source_target):
    X, y, Xt, _ = source_target
    elm = ExtremeLearningMachine(n_hidden=20, random_state=0).fit(X, y)
    assert set(np.unique(elm.predict(Xt + 5.0))) <= set(elm.classes_)
