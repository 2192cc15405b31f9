"""Classifiers that cannot silently fail: early stopping by recording and by class, near-chance warnings."""
import doctest
import warnings

import numpy as np
import pytest

from gearpipe.models import (
    EarlyStoppingWarning,
    ExtremeLearningMachine,
    MLPClassifierTorch,
    NearChanceWarning,
    WDCNNClassifier,
    _chance,
    early_stopping_split,
)

FAST = dict(hidden=(32, 32), lr=1e-2, max_epochs=60, patience=10)
CLASSES = np.array(["healthy", "crack", "chip", "spall"])


def recordings(seed, *, n_windows=80, n_features=8):
    """One recording per class: windows scattered around a class centre, with a recording offset and a slow drift.

    The class centres are the same for every seed; the offsets, drifts and
    noise differ, so another seed gives new recordings of the same classes.
    """
    centres = np.random.default_rng(0).uniform(0.2, 0.8, (CLASSES.size, n_features))
    rng = np.random.default_rng(seed)
    X, y, groups = [], [], []
    for c, name in enumerate(CLASSES):
        offset = rng.normal(0, 0.03, n_features)
        drift = np.cumsum(rng.normal(0, 0.005, (n_windows, n_features)), axis=0)
        X.append(centres[c] + offset + drift + rng.normal(0, 0.05, (n_windows, n_features)))
        y += [name] * n_windows
        groups += [f"seed{seed}-{name}"] * n_windows
    return np.concatenate(X), np.array(y), np.array(groups)


def _no(category, record):
    return not any(issubclass(w.category, category) for w in record)


def test_mlp_with_one_recording_per_class_learns():
    """A group-only split would hold whole classes out of training (training accuracy at chance)."""
    X, y, groups = recordings(1)
    X_new, y_new, _ = recordings(2)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        clf = MLPClassifierTorch(random_state=0, **FAST).fit(X, y, groups=groups)
    messages = [str(w.message) for w in record if issubclass(w.category, EarlyStoppingWarning)]
    assert len(messages) == 1 and "every class has a single training recording" in messages[0]
    assert all(name in messages[0] for name in CLASSES)
    assert _no(NearChanceWarning, record)
    val = clf.validation_indices_
    assert set(y[val]) == set(np.delete(y, val)) == set(CLASSES)  # every class on both sides
    assert clf.best_epoch_ > 1
    assert clf.score(X, y) > 0.9                # chance is 0.25
    assert clf.score(X_new, y_new) > 0.9        # other recordings of the same classes


def test_split_by_recording_per_class_and_blocks_for_single_recordings():
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1, 2], [40, 40, 30])
    groups = np.concatenate([np.repeat([f"a{i}" for i in range(8)], 5), np.repeat([f"b{i}" for i in range(8)], 5),
                             np.full(30, "c0")])
    perm = rng.permutation(80)  # classes 0 and 1 in any row order; class 2's rows stay in time order at the end
    y[:80], groups[:80] = y[perm], groups[perm]
    labels = np.array(["h", "f1", "f2"])
    with pytest.warns(EarlyStoppingWarning, match=r"class\(es\) \['f2'\] have a single training recording"):
        train, val, single = early_stopping_split(y, groups, 0.25, 0, classes=labels, owner="test")
    assert single == ["f2"]
    assert np.intersect1d(train, val).size == 0 and np.union1d(train, val).size == y.size
    for c in (0, 1):  # whole recordings, some of each class on both sides
        tr, va = set(groups[train][y[train] == c]), set(groups[val][y[val] == c])
        assert tr and va and tr.isdisjoint(va)
    rows2 = np.flatnonzero(y == 2)
    np.testing.assert_array_equal(np.intersect1d(val, rows2), rows2[-round(0.25 * 30):])  # the last block


def test_split_is_reproducible_and_warns_only_when_needed():
    y = np.repeat([0, 1], 50)
    groups = np.repeat(np.arange(10), 10)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # two recordings or more per class: no warning
        a = early_stopping_split(y, groups, 0.2, 3, classes=np.array([0, 1]), owner="t")
        b = early_stopping_split(y, groups, 0.2, 3, classes=np.array([0, 1]), owner="t")
    np.testing.assert_array_equal(a[1], b[1])
    with pytest.warns(EarlyStoppingWarning, match="no class has two windows"):
        train, val, _ = early_stopping_split(np.array([0, 1]), np.array(["r0", "r1"]), 0.2, 0,
                                             classes=np.array([0, 1]), owner="t")
    assert val is None and train.tolist() == [0, 1]


@pytest.mark.filterwarnings("ignore::gearpipe.models.NearChanceWarning")  # 2 epochs learn little
def test_wdcnn_early_stopping_split_is_stratified_with_one_recording_per_class():
    """The CNN shares the split: with one recording per class it still early-stops, on every class."""
    rng = np.random.default_rng(1)
    n = 24
    X = rng.standard_normal((3 * n, 512))
    y = np.repeat([0, 1, 2], n)
    X[y == 1, ::64] += 6.0
    X[y == 2, ::32] += 6.0
    groups = np.repeat(["r0", "r1", "r2"], n)
    with pytest.warns(EarlyStoppingWarning, match="every class has a single training recording"):
        clf = WDCNNClassifier(max_epochs=2, random_state=0).fit(X, y, groups=groups)
    val = clf.validation_indices_
    assert val is not None and set(y[val]) == set(np.delete(y, val)) == {0, 1, 2}
    assert len(clf.validation_loss_curve_) == clf.n_epochs_


@pytest.mark.parametrize("make", [
    lambda: ExtremeLearningMachine(random_state=0),
    lambda: MLPClassifierTorch(random_state=0, **FAST),
], ids=["elm", "mlp"])
def test_near_chance_fit_warns_with_the_cause(make):
    X, y, groups = recordings(1)
    with pytest.warns(NearChanceWarning, match=r"training accuracy 0\.2\d+ is near chance.*every feature is constant"):
        make().fit(np.full_like(X, 0.5), y)
    with warnings.catch_warnings(record=True) as record:  # the same model on informative features: silent
        warnings.simplefilter("always")
        make().fit(X, y)
    assert _no(NearChanceWarning, record)


def test_wdcnn_on_constant_windows_warns():
    y = np.repeat([0, 1], 16)
    with pytest.warns(NearChanceWarning, match="every feature is constant"):
        WDCNNClassifier(max_epochs=2, early_stopping=False, random_state=0).fit(np.ones((32, 512)), y)


def test_chance_level_and_threshold():
    assert _chance.chance_level(np.array([0, 0, 0, 1])) == 0.75
    y = np.repeat([0, 1, 2, 3], 25)
    with pytest.warns(NearChanceWarning, match="mislabelled"):  # 0.30 < 0.25 + 0.1, no visible cause
        _chance.warn_if_near_chance(y, np.where(np.arange(100) % 20 < 6, y, (y + 1) % 4), owner="t")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _chance.warn_if_near_chance(y, np.where(np.arange(100) % 10 < 4, y, (y + 1) % 4), owner="t") == 0.4
    result = doctest.testmod(_chance)
    assert result.failed == 0 and result.attempted > 0


def test_split_with_fewer_windows_per_class_than_folds():
    # two one-window recordings per class: five folds cannot be stratified; the split takes what it can
    from gearpipe.models import early_stopping_split

    y = np.repeat([0, 1, 2, 3], 2)
    groups = np.array([f"r{i}" for i in range(8)])
    train, val, _ = early_stopping_split(y, groups, 0.2, 0, classes=np.arange(4), owner="test")
    assert set(y[train]) == set(y[val]) == {0, 1, 2, 3}
    assert not set(groups[train]) & set(groups[val])
