"""Torch MLP: sklearn contract, nonlinear fit, determinism, group-wise early stopping, fine-tuning."""
import pickle

import numpy as np
import pytest
import torch
from sklearn.linear_model import LogisticRegression
from sklearn.utils.estimator_checks import parametrize_with_checks

from gearpipe._validation import ParameterError
from gearpipe.models import MLPClassifierTorch
from gearpipe.models import EarlyStoppingWarning, early_stopping_split

FAST = dict(hidden=(32, 32), lr=1e-2, max_epochs=60, patience=10)


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(5)


@pytest.fixture(scope="module")
def xor(rng):
    X = rng.uniform(-1, 1, (800, 2))
    y = (X[:, 0] * X[:, 1] > 0).astype(int)
    return X[:600], X[600:], y[:600], y[600:]


@pytest.fixture(scope="module")
def fitted(xor):
    Xtr, _, ytr, _ = xor
    return MLPClassifierTorch(random_state=0, **FAST).fit(Xtr, ytr)


# max_epochs small for speed; lr high enough that check_classifiers_train's blobs are learnt.
@parametrize_with_checks([MLPClassifierTorch(hidden=(16,), lr=1e-2, max_epochs=20, patience=5)])
def test_sklearn_compatible(estimator, check):
    check(estimator)


def test_learns_xor_where_logistic_regression_cannot(xor, fitted):
    Xtr, Xte, ytr, yte = xor
    assert LogisticRegression().fit(Xtr, ytr).score(Xte, yte) < 0.7
    assert fitted.score(Xte, yte) > 0.9
    assert 1 <= fitted.best_epoch_ <= fitted.n_iter_ <= FAST["max_epochs"]
    assert len(fitted.loss_curve_) == len(fitted.validation_loss_curve_) == fitted.n_iter_


def test_deterministic_for_a_seed_and_seeds_differ(xor, fitted):
    Xtr, Xte, ytr, _ = xor
    again = MLPClassifierTorch(random_state=0, **FAST).fit(Xtr, ytr)
    np.testing.assert_array_equal(again.predict_proba(Xte), fitted.predict_proba(Xte))
    np.testing.assert_array_equal(again.predict(Xte), fitted.predict(Xte))
    other = MLPClassifierTorch(random_state=1, **FAST).fit(Xtr, ytr)
    assert not np.array_equal(other.predict_proba(Xte), fitted.predict_proba(Xte))


def test_leaves_torch_global_state_alone(xor):
    Xtr, _, ytr, _ = xor
    state, threads = torch.get_rng_state(), torch.get_num_threads()
    MLPClassifierTorch(random_state=0, hidden=(8,), max_epochs=3).fit(Xtr, ytr)
    assert torch.equal(torch.get_rng_state(), state)
    assert torch.get_num_threads() == threads


def _split(y, groups, fraction, seed):
    train, val, _ = early_stopping_split(y, groups, fraction, seed, classes=np.unique(y), owner="test")
    return train, val


def test_validation_split_is_by_group(rng):
    y = np.repeat([0, 1], 50)
    groups = np.repeat(np.arange(20), 5)  # 20 recordings of 5 windows
    train, val = _split(y, groups, 0.2, 0)
    assert set(groups[train]).isdisjoint(groups[val])
    assert len(set(groups[val])) == 4
    assert set(y[val]) == set(y[train]) == {0, 1}
    # without groups: stratified by class
    train, val = _split(y, None, 0.2, 0)
    assert np.bincount(y[val]).tolist() == [10, 10]
    assert _split(y, None, 0.0, 0)[1] is None


def test_fit_with_groups(xor):
    Xtr, Xte, ytr, yte = xor
    groups = np.arange(Xtr.shape[0]) // 10
    clf = MLPClassifierTorch(random_state=0, **FAST).fit(Xtr, ytr, groups=groups)
    assert clf.score(Xte, yte) > 0.85
    with pytest.raises(ParameterError, match="groups"):
        MLPClassifierTorch(max_epochs=1).fit(Xtr, ytr, groups=groups[:10])
    with pytest.warns(EarlyStoppingWarning, match="every class has a single training recording"):
        clf = MLPClassifierTorch(max_epochs=1).fit(Xtr, ytr, groups=np.zeros(len(ytr)))
    assert set(ytr[clf.validation_indices_]) == {0, 1}


def test_pickle_round_trip(xor, fitted):
    _, Xte, _, _ = xor
    again = pickle.loads(pickle.dumps(fitted))
    np.testing.assert_array_equal(again.predict_proba(Xte), fitted.predict_proba(Xte))


# ------------------------------------------------------------------ fine-tuning
@pytest.fixture(scope="module")
def shifted(rng):
    """Target condition: the same rule, inputs shifted and scaled."""
    X = rng.uniform(-1, 1, (300, 2))
    y = (X[:, 0] * X[:, 1] > 0).astype(int)
    return 0.5 * X + 0.4, y


def test_fine_tune_returns_an_adapted_copy(fitted, shifted):
    Xt, yt = shifted
    before = fitted.predict_proba(Xt)
    tuned = fitted.fine_tune(Xt[:200], yt[:200], mode="all", epochs=60, lr=1e-2)
    assert tuned is not fitted and tuned.module_ is not fitted.module_
    np.testing.assert_array_equal(fitted.predict_proba(Xt), before)  # source untouched
    assert tuned.score(Xt[200:], yt[200:]) > fitted.score(Xt[200:], yt[200:]) + 0.1
    assert len(tuned.fine_tune_loss_curve_) == 60
    again = fitted.fine_tune(Xt[:200], yt[:200], mode="all", epochs=60, lr=1e-2)
    np.testing.assert_array_equal(again.predict_proba(Xt), tuned.predict_proba(Xt))


def test_fine_tune_head_changes_only_the_output_layer(fitted, shifted):
    Xt, yt = shifted
    tuned = fitted.fine_tune(Xt[:50], yt[:50], mode="head", epochs=10)
    old, new = fitted.module_.layers, tuned.module_.layers
    for a, b in zip(old[:-1], new[:-1]):
        assert torch.equal(a.weight, b.weight) and torch.equal(a.bias, b.bias)
    assert not torch.equal(old[-1].weight, new[-1].weight)
    assert all(p.requires_grad for p in tuned.module_.parameters())


def test_fine_tune_errors(fitted, shifted):
    Xt, yt = shifted
    with pytest.raises(ParameterError, match="does not know"):
        fitted.fine_tune(Xt[:3], np.array([0, 1, 5]))
    with pytest.raises(ParameterError, match="'mode'"):
        fitted.fine_tune(Xt, yt, mode="body")
    with pytest.raises(ValueError, match="features"):
        fitted.fine_tune(Xt[:, :1], yt)


# ------------------------------------------------------------------ errors
def test_wrong_number_of_features(fitted, xor):
    _, Xte, _, _ = xor
    with pytest.raises(ValueError, match="X has 3 features, but MLPClassifierTorch is expecting 2"):
        fitted.predict(np.c_[Xte, Xte[:, 0]])


def test_nan_input(xor, fitted):
    Xtr, Xte, ytr, _ = xor
    bad = Xte.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fitted.predict_proba(bad)
    with pytest.raises(ValueError, match="NaN"):
        MLPClassifierTorch().fit(bad, ytr[: len(bad)])


def test_invalid_parameters(xor):
    Xtr, _, ytr, _ = xor
    with pytest.raises(ParameterError, match="'hidden'"):
        MLPClassifierTorch(hidden=(8, 0)).fit(Xtr, ytr)
    with pytest.raises(ValueError, match="dropout"):
        MLPClassifierTorch(dropout=1.0).fit(Xtr, ytr)
    with pytest.raises(ParameterError, match="device"):
        MLPClassifierTorch(device="not-a-device").fit(Xtr, ytr)
