"""make_classifier: every name gives an unfitted estimator with the seed passed through; doctests."""
import doctest

import numpy as np
import pytest
from sklearn.base import clone, is_classifier
from sklearn.calibration import CalibratedClassifierCV
from sklearn.ensemble import RandomForestClassifier
from sklearn.exceptions import NotFittedError
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.svm import SVC
from sklearn.utils.validation import check_is_fitted

import gearpipe.models as models
from gearpipe._validation import ParameterError
from gearpipe.features import UnitRangeScaler
from gearpipe.models import CLASSIFIERS, ExtremeLearningMachine, MLPClassifierTorch, _baselines, _elm, _mlp, make_classifier

FAST = {"mlp": dict(max_epochs=5, hidden=(8,)), "rf": dict(n_estimators=10)}


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 1, (120, 5))
    y = np.digitize(X[:, 0], [0.33, 0.66])
    return X, y


@pytest.mark.parametrize("name", CLASSIFIERS)
def test_every_name_gives_an_unfitted_classifier(name, data):
    X, y = data
    est = make_classifier(name, random_state=3, **FAST.get(name, {}))
    assert is_classifier(est)
    with pytest.raises(NotFittedError):
        check_is_fitted(est)
    key = "estimator__random_state" if name == "svm" else "random_state"
    assert est.get_params()[key] == 3
    clone(est)  # get_params / set_params round trip
    pipe = make_pipeline(UnitRangeScaler(), est).fit(X, y)
    proba = pipe.predict_proba(X)
    assert proba.shape == (len(y), 3)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)


def test_types_and_defaults():
    assert isinstance(make_classifier("elm"), ExtremeLearningMachine)
    assert isinstance(make_classifier("mlp"), MLPClassifierTorch)
    lr, svm, rf = make_classifier("logreg"), make_classifier("svm"), make_classifier("rf")
    assert isinstance(lr, LogisticRegression) and lr.max_iter == 1000
    assert isinstance(svm, CalibratedClassifierCV) and not svm.ensemble
    assert isinstance(svm.estimator, SVC) and svm.estimator.kernel == "rbf"
    assert isinstance(rf, RandomForestClassifier) and rf.n_estimators == 200


def test_params_override_defaults():
    assert make_classifier("rf", n_estimators=7).n_estimators == 7
    assert make_classifier("svm", C=10.0).estimator.C == 10.0
    assert make_classifier("elm", n_hidden=11, activation="tanh").get_params()["n_hidden"] == 11
    with pytest.raises(TypeError):
        make_classifier("logreg", not_a_parameter=1)


def test_generator_seed_becomes_an_int_for_sklearn():
    seed = make_classifier("rf", random_state=np.random.default_rng(1)).random_state
    assert isinstance(seed, int)
    assert seed == make_classifier("rf", random_state=np.random.default_rng(1)).random_state
    gen = np.random.default_rng(2)
    assert make_classifier("elm", random_state=gen).random_state is gen  # ours take a Generator


def test_unknown_name():
    with pytest.raises(ParameterError, match="Did you mean 'svm'"):
        make_classifier("svc")
    with pytest.raises(TypeError, match="'name'"):
        make_classifier(3)


def test_public_names():
    for name in models.__all__:
        assert hasattr(models, name)


@pytest.mark.parametrize("module", [_elm, _mlp, _baselines], ids=lambda m: m.__name__)
def test_doctests(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
