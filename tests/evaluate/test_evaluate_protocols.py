"""Evaluation protocols: whole conditions held out, never a recording on both sides."""
import warnings

import numpy as np
import pandas as pd
import pytest
from sklearn.base import BaseEstimator, ClassifierMixin

from gearpipe._validation import ParameterError
from gearpipe.evaluate import (
    cross_validate_by_recording,
    leave_one_condition_out_eval,
    sim_to_real_eval,
    train_test_by_condition,
)
from gearpipe.features import FEATURE_NAMES, OutOfRangeWarning
from gearpipe.models import make_severity_pipeline

pytestmark = pytest.mark.filterwarnings("ignore::gearpipe.features.OutOfRangeWarning")

D = len(FEATURE_NAMES)


def _table(rng, *, loads=(0, 30, 60), speeds=(20.0,), n_rec=6, windows=3, prefix="r", classes=(0, 1)):
    """Windows of recordings at a grid of speed x load, features carry the class (and a bit of the load)."""
    rows = []
    for s in speeds:
        for ld in loads:
            for c in classes:
                for r in range(n_rec):
                    rid = f"{prefix}-s{s:g}-l{ld}-c{c}-{r}"
                    for w in range(windows):
                        x = 0.3 * rng.standard_normal(D)
                        x[:3] += c
                        x[3] += ld / 60
                        rows.append([*x, s, float(ld), f"{rid}_w{w}", rid, c, f"speed{s:g}hz_load{ld}"])
    return pd.DataFrame(rows, columns=[*FEATURE_NAMES, "speed_hz", "load", "signal_id", "recording_id", "severity",
                                       "condition"])


class Spy(ClassifierMixin, BaseEstimator):
    """Records what it is trained on; predicts the class from feature 0 (the class moves it by 1)."""

    fits = []

    def fit(self, X, y):
        Spy.fits.append(X[["recording_id", "condition", "load", "speed_hz"]].copy())
        self.classes_ = np.unique(y)
        return self

    def predict(self, X):
        return (X[FEATURE_NAMES[0]].to_numpy() > 0.5).astype(int)


@pytest.fixture
def table():
    return _table(np.random.default_rng(0))


def test_loco_never_leaks(table):
    Spy.fits = []
    res = leave_one_condition_out_eval(table, Spy())
    folds, preds = res["folds"], res["predictions"]
    assert folds["held_out"].tolist() == ["speed20hz_load0", "speed20hz_load30", "speed20hz_load60"]
    assert len(Spy.fits) == 3
    for (_, fold), trained in zip(folds.iterrows(), Spy.fits):
        tested = table.loc[preds.loc[preds.fold == fold.held_out, "row"]]
        assert (tested["condition"] == fold.held_out).all()
        assert fold.held_out not in set(trained["condition"])
        assert set(trained["recording_id"]).isdisjoint(tested["recording_id"])
        assert len(trained) + len(tested) == len(table)
        assert fold.n_test == len(tested) and fold.n_test_recordings == 12 and fold.n_train_recordings == 24
    assert sorted(preds["row"]) == list(table.index)  # every row tested exactly once
    assert res["overall"]["n"] == len(table)
    assert res["overall"]["per_condition"].index.tolist() == sorted(folds["held_out"])
    assert res["mean_accuracy"] == pytest.approx(folds["accuracy"].mean())


def test_loco_with_a_real_pipeline_by_load(table):
    res = leave_one_condition_out_eval(table, lambda: make_severity_pipeline("logreg", random_state=0), by="load")
    assert res["folds"]["held_out"].tolist() == [0.0, 30.0, 60.0]
    assert (res["folds"]["accuracy"] > 0.9).all()
    assert res["overall"]["accuracy"] == pytest.approx(
        np.mean(res["predictions"]["y_true"] == res["predictions"]["y_pred"]))


def test_loco_errors(table):
    spans = table.copy()
    spans.loc[0, "condition"] = "speed20hz_load30"  # one recording now spans two conditions
    with pytest.raises(ParameterError, match="rows in both a test and a train condition"):
        leave_one_condition_out_eval(spans, Spy())
    with pytest.raises(ParameterError, match="at least 2 values of 'speed_hz'"):
        leave_one_condition_out_eval(table, Spy(), by="speed_hz")
    with pytest.raises(TypeError, match="must be an unfitted estimator or a callable"):
        leave_one_condition_out_eval(table, 3)


def test_train_test_by_condition(table):
    Spy.fits = []
    res = train_test_by_condition(table, ["speed20hz_load0", "speed20hz_load30"], "speed20hz_load60", Spy())
    trained = Spy.fits[-1]
    assert set(trained["condition"]) == {"speed20hz_load0", "speed20hz_load30"}
    tested = table.loc[res["predictions"]["row"]]
    assert set(tested["condition"]) == {"speed20hz_load60"}
    assert set(trained["recording_id"]).isdisjoint(tested["recording_id"])
    assert res["n_train"] == 2 * 36 and res["n_test"] == 36
    assert res["per_condition"].index.tolist() == ["speed20hz_load60"]
    assert res["accuracy"] == pytest.approx(np.mean(res["predictions"].y_true == res["predictions"].y_pred))
    with pytest.raises(ParameterError, match=r"in both train_conditions and test_conditions"):
        train_test_by_condition(table, ["speed20hz_load0"], ["speed20hz_load0"], Spy())
    with pytest.raises(ParameterError, match="'speed20hz_load90' does not occur"):
        train_test_by_condition(table, ["speed20hz_load0"], ["speed20hz_load90"], Spy())
    res = train_test_by_condition(table, [0.0], [60.0], Spy(), by="load")
    assert res["n_test"] == 36


def test_sim_to_real(table):
    rng = np.random.default_rng(1)
    real = _table(rng, loads=(30,), n_rec=4, windows=2)  # same ids pattern: prefixed apart
    real[list(FEATURE_NAMES[:3])] += 0.2  # a small sim-to-real gap
    Spy.fits = []
    with pytest.warns(UserWarning, match="prefixed"):
        res = sim_to_real_eval(table, real, Spy())
    trained = Spy.fits[-1]
    assert len(trained) == len(table) and trained["recording_id"].str.startswith("sim:").all()
    assert res["n_test"] == len(real)
    assert res["predictions"]["row"].tolist() == real.index.tolist()
    assert res["per_condition"].index.tolist() == ["speed20hz_load30"]
    distinct = real.assign(recording_id="x" + real["recording_id"], signal_id="x" + real["signal_id"])
    res = sim_to_real_eval(table, distinct, lambda: make_severity_pipeline("logreg", random_state=0))
    assert res["accuracy"] > 0.9
    assert res["model"].predict(distinct).shape == (len(real),)


# ------------------------------------------------------------------ cross-validation by recording
def _logreg():
    return make_severity_pipeline("logreg", projection=False, random_state=0)


def _cv_table(seed, *, n_rec, windows):
    """Three classes, further apart than in _table (shift 2 per class in 3 features)."""
    table = _table(np.random.default_rng(seed), loads=(0,), n_rec=n_rec, windows=windows, classes=(0, 1, 2))
    table[list(FEATURE_NAMES[:3])] += table[["severity"]].to_numpy()
    return table


def test_cv_by_recording_scores_every_window_when_each_class_has_recordings():
    table = _cv_table(1, n_rec=5, windows=4)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        warnings.filterwarnings("ignore", category=OutOfRangeWarning)
        res = cross_validate_by_recording(table, _logreg, n_splits=5, random_state=0)
    assert res["n_splits"] == 5 and res["n_scored"] == res["n_rows"] == len(table)
    assert res["folds"]["missing_classes"].map(len).sum() == 0
    assert res["overall"]["accuracy"] > 0.9  # chance 1/3
    assert res["summary"].startswith("cross-validated by recording (5 folds): accuracy")


def test_cv_by_recording_with_one_recording_per_class_is_impossible():
    table = _cv_table(2, n_rec=1, windows=12)
    with pytest.warns(UserWarning, match="cross-validation by recording impossible: every class"):
        res = cross_validate_by_recording(table, _logreg, n_splits=5)
    assert res["overall"] is None and res["n_splits"] == 0 and res["n_scored"] == 0
    assert res["single_recording_classes"] == [0, 1, 2]
    assert "0.000" not in res["summary"]


def test_cv_by_recording_flags_folds_that_lack_a_test_class():
    table = _cv_table(3, n_rec=4, windows=6)
    table.loc[table["severity"] == 2, "recording_id"] = "only-c2"  # class 2: a single recording
    with pytest.warns(UserWarning, match=r"training part lacks test class\(es\) \[2\].*single recording"):
        res = cross_validate_by_recording(table, _logreg, n_splits=4, random_state=0)
    folds = res["folds"]
    flagged = folds[folds["missing_classes"].map(len) > 0]
    assert len(flagged) == 1 and flagged["missing_classes"].iloc[0] == [2]
    assert res["n_scored"] == len(table) - int((table["severity"] == 2).sum())
    assert set(res["predictions"]["y_true"]) == {0, 1}
    assert res["overall"]["accuracy"] > 0.9  # the scored classes are learnt; class 2 is not counted as 0
