"""WDCNNClassifier: it learns a synthetic fault signature, and keeps the estimator contracts.

scikit-learn's ``check_estimator`` is not run: its checks feed arrays of a
few columns, far below the CNN's minimum input length. The contracts that
matter are tested one by one: clone and parameters, pickling, determinism for
a seed with torch's global state untouched, input checks with clear errors.
"""
import pickle
import time

import numpy as np
import pytest
import torch
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from gearpipe._sklearn import InvalidParameterError

from gearpipe._validation import ParameterError
from gearpipe.models import EarlyStoppingWarning
from gearpipe.models._cnn import WDCNNClassifier, _build_network, wdcnn_min_length

N_TIMES = 1024


def bursts(n, rng, *, amp=3.0, n_times=N_TIMES, freq=0.05, tau=30.0, period=(100.0, 140.0)):
    """Class 1: a resonance (``freq`` cycles/sample, decay ``tau`` samples) struck once per period, in
    unit white noise; class 0: the noise alone. Period and phase are random per window."""
    X = rng.standard_normal((n, n_times))
    y = np.tile([0, 1], n // 2)
    k = np.arange(int(8 * tau))
    burst = amp * np.exp(-k / tau) * np.sin(2 * np.pi * freq * k)
    for i in np.flatnonzero(y):
        p = rng.uniform(*period)
        for s in np.arange(rng.uniform(0, p), n_times, p).astype(int):
            seg = burst[: n_times - s]
            X[i, s: s + seg.size] += seg
    return X, y


@pytest.fixture
def rng():
    return np.random.default_rng(3)


@pytest.fixture(scope="module")
def small():
    """A small problem for the contract tests: 64 windows of 512 samples."""
    return bursts(64, np.random.default_rng(7), n_times=512)


@pytest.fixture(scope="module")
def fitted(small):
    X, y = small
    return WDCNNClassifier(max_epochs=3, early_stopping=False, random_state=0).fit(X, y)


# ------------------------------------------------------------------ learning


def test_learns_periodic_impulses_held_out(record_property):
    """~400 training windows of 1024 samples; > 0.9 on 400 fresh windows, in well under 20 s."""
    rng = np.random.default_rng(0)
    X, y = bursts(400, rng)
    X_test, y_test = bursts(400, rng)
    t0 = time.perf_counter()
    clf = WDCNNClassifier(random_state=0).fit(X, y)
    elapsed = time.perf_counter() - t0
    acc = clf.score(X_test, y_test)
    record_property("synthetic_held_out_accuracy", acc)
    record_property("fit_seconds", elapsed)
    print(f"WDCNN synthetic bursts: held-out accuracy {acc:.4f}, fit {elapsed:.1f} s, {clf.n_epochs_} epochs")
    assert acc > 0.9
    assert elapsed < 20.0
    assert 1 <= clf.best_epoch_ <= clf.n_epochs_ <= clf.max_epochs
    assert len(clf.loss_curve_) == len(clf.validation_loss_curve_) == clf.n_epochs_
    assert clf.validation_groups_ is None


def test_predict_proba(fitted, small):
    X, _ = small
    proba = fitted.predict_proba(X)
    assert proba.shape == (64, 2) and proba.dtype == np.float64
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, rtol=1e-6)
    np.testing.assert_array_equal(fitted.predict(X), fitted.classes_[proba.argmax(axis=1)])


def test_string_labels_and_multichannel(small):
    X, y = small
    labels = np.array(["healthy", "broken"])[y]
    X2 = np.stack([X, X[:, ::-1]], axis=1)  # (n, 2 channels, t)
    clf = WDCNNClassifier(max_epochs=1, early_stopping=False, random_state=0).fit(X2, labels)
    assert clf.n_channels_in_ == 2 and clf.n_times_in_ == 512
    assert set(clf.predict(X2)) <= {"healthy", "broken"}
    assert list(clf.classes_) == ["broken", "healthy"]
    with pytest.raises(ParameterError, match="fitted on 2"):
        clf.predict(X)


def test_window_normalisation_removes_level(fitted, small):
    X, _ = small
    np.testing.assert_allclose(fitted.predict_proba(7.0 * X + 3.0), fitted.predict_proba(X), atol=1e-5)


def test_groups_make_validation_whole_groups(small):
    X, y = small
    groups = np.repeat([f"rec{i}" for i in range(8)], 8)  # 8 recordings, each of one class
    y = np.repeat([0, 1] * 4, 8)
    clf = WDCNNClassifier(max_epochs=2, validation_fraction=0.25, random_state=0).fit(X, y, groups=groups)
    held = set(clf.validation_groups_)
    assert len(held) == 2  # 25 % of 4 recordings per class, one per class
    label_of = dict(zip(groups, y))
    assert {label_of[g] for g in held} == {0, 1}
    assert len(clf.validation_loss_curve_) == clf.n_epochs_


def test_one_recording_per_class_validates_on_a_block_of_each_class(small):
    """No recording can be held out: the validation part is the last block of each class's windows."""
    X, y = small
    groups = np.where(y == 1, "rec_b", "rec_h")
    with pytest.warns(EarlyStoppingWarning, match="every class has a single training recording"):
        clf = WDCNNClassifier(max_epochs=2, random_state=0).fit(X, y, groups=groups)
    val = clf.validation_indices_
    train = np.setdiff1d(np.arange(len(y)), val)
    assert set(y[val]) == set(y[train]) == {0, 1}  # stratified: every class on both sides
    for c in (0, 1):
        rows = np.flatnonzero(y == c)
        np.testing.assert_array_equal(np.intersect1d(val, rows), rows[-round(0.2 * rows.size):])
    assert len(clf.validation_loss_curve_) == clf.n_epochs_ >= 1


# ------------------------------------------------------------------ contracts


def test_clone_and_params(fitted):
    params = fitted.get_params()
    assert params["random_state"] == 0 and params["normalize"] == "window"
    assert params["channels"] == (16, 32, 64, 64, 64) and params["first_kernel"] == 64
    c = clone(fitted)
    assert c.get_params() == params
    assert not hasattr(c, "module_")
    with pytest.raises(NotFittedError):
        c.predict(np.zeros((1, 512)))
    assert c.set_params(normalize="none").normalize == "none"


def test_pickle_round_trip(fitted, small):
    X, _ = small
    restored = pickle.loads(pickle.dumps(fitted))
    np.testing.assert_array_equal(restored.predict_proba(X), fitted.predict_proba(X))
    assert restored.get_params() == fitted.get_params()


def test_deterministic_for_a_seed_and_leaves_torch_alone(small):
    X, y = small
    torch_state = torch.random.get_rng_state().clone()
    threads = torch.get_num_threads()
    np_state = np.random.get_state()[1].copy()
    kw = dict(max_epochs=2, random_state=42)
    a = WDCNNClassifier(**kw).fit(X, y)
    b = WDCNNClassifier(**kw).fit(X, y)
    c = WDCNNClassifier(**{**kw, "random_state": 43}).fit(X, y)
    np.testing.assert_array_equal(a.predict_proba(X), b.predict_proba(X))
    assert a.loss_curve_ == b.loss_curve_
    assert not np.array_equal(a.predict_proba(X), c.predict_proba(X))
    assert torch.equal(torch.random.get_rng_state(), torch_state)
    assert torch.get_num_threads() == threads
    np.testing.assert_array_equal(np.random.get_state()[1], np_state)


def test_generator_random_state_is_not_written_back(small):
    X, y = small
    gen = np.random.default_rng(5)
    clf = WDCNNClassifier(max_epochs=1, early_stopping=False, random_state=gen).fit(X, y)
    assert clf.random_state is gen


def test_predict_does_not_change_state(fitted, small):
    X, _ = small
    before = {k: v for k, v in vars(fitted).items() if k != "module_"}
    weights = {k: v.clone() for k, v in fitted.module_.state_dict().items()}
    fitted.predict(X)
    after = {k: v for k, v in vars(fitted).items() if k != "module_"}
    assert before.keys() == after.keys()
    for k, v in fitted.module_.state_dict().items():
        assert torch.equal(v, weights[k]), k


# ------------------------------------------------------------------ errors


def test_min_length_formula_matches_the_network():
    for kw in (dict(), dict(n_pools=3), dict(first_kernel=32, first_stride=8, n_pools=4)):
        n_pools = kw.pop("n_pools", 5)
        m = wdcnn_min_length(n_pools=n_pools, **kw)
        chans = (4,) * n_pools
        net = _build_network(1, m, 2, channels=chans, first_kernel=kw.get("first_kernel", 64),
                             first_stride=kw.get("first_stride", 16), kernel_size=3, hidden=5, dropout=0.0)
        net.eval()
        assert net(torch.zeros(1, 1, m)).shape == (1, 2)
        with pytest.raises(RuntimeError):
            net[:-4](torch.zeros(1, 1, m - 1))  # the last pooling layer gets an empty input
    assert wdcnn_min_length() == 512


def test_too_short_input_names_the_minimum(rng):
    X = rng.standard_normal((10, 300))
    y = np.tile([0, 1], 5)
    with pytest.raises(ParameterError, match=r"300 samples per window.*at least 512.*first_kernel=64"):
        WDCNNClassifier().fit(X, y)
    WDCNNClassifier(channels=(8, 8, 8), max_epochs=1, early_stopping=False).fit(X, y)  # min 128


def test_wrong_length_at_predict(fitted, rng):
    with pytest.raises(ParameterError, match="fitted on windows of 512 samples"):
        fitted.predict(rng.standard_normal((3, 1024)))


def test_nan_and_inf_are_rejected(fitted, small):
    X, y = small
    bad = X.copy()
    bad[5, 100] = np.nan
    with pytest.raises(ParameterError, match=r"non-finite.*\(5, 100\)"):
        WDCNNClassifier(max_epochs=1).fit(bad, y)
    bad[5, 100] = np.inf
    with pytest.raises(ParameterError, match="non-finite"):
        fitted.predict(bad)


@pytest.mark.parametrize(
    "X_shape, y, match",
    [
        ((8, 512), [0] * 8, "at least 2 classes"),
        ((8, 512), [0, 1] * 3, "6 labels but 'X' has 8"),
        ((512,), [0], "Reshape a single window"),
        ((0, 512), [], "no windows"),
    ],
)
def test_bad_X_or_y(X_shape, y, match):
    with pytest.raises(ParameterError, match=match):
        WDCNNClassifier(max_epochs=1).fit(np.ones(X_shape), np.asarray(y))


def test_bad_groups(small):
    X, y = small
    with pytest.raises(ParameterError, match=r"one entry per window \(64,\)"):
        WDCNNClassifier(max_epochs=1).fit(X, y, groups=np.arange(10))


@pytest.mark.parametrize(
    "params, error, match",
    [
        (dict(normalize="global"), InvalidParameterError, "normalize"),
        (dict(dropout=1.0), InvalidParameterError, "dropout"),
        (dict(validation_fraction=0.0), InvalidParameterError, "validation_fraction"),
        (dict(channels=(16, 0, 8)), ParameterError, "positive integers"),
        (dict(kernel_size=4), ParameterError, "odd"),
        (dict(first_stride=80), ParameterError, "must not exceed 'first_kernel'"),
    ],
)
def test_bad_parameters(small, params, error, match):
    X, y = small
    with pytest.raises(error, match=match):
        WDCNNClassifier(max_epochs=1, **params).fit(X, y)


def test_not_fitted():
    with pytest.raises(NotFittedError):
        WDCNNClassifier().predict_proba(np.zeros((2, 1024)))
