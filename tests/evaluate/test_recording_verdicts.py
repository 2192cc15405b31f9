"""One verdict per recording: the class of most windows, and the suite's recording accuracy."""
import numpy as np
import pandas as pd
import pytest
from sklearn.base import BaseEstimator, ClassifierMixin

from gearpipe._validation import ParameterError
from gearpipe.evaluate import recording_verdicts, score_task


def test_the_class_of_most_windows_wins_and_a_tie_goes_to_the_smallest_class():
    pred = [2, 2, 1, 0, 3, 3, 1, 1]
    ids = ["a", "a", "a", "b", "b", "b", "b", "c"]
    v = recording_verdicts(pred, ids)
    assert v.loc["a", "verdict"] == 2 and v.loc["a", "n_votes"] == 2 and v.loc["a", "n_windows"] == 3
    assert v.loc["b", "verdict"] == 3 and v.loc["b", "n_votes"] == 2
    assert v.loc["c", "verdict"] == 1 and v.loc["c", "n_windows"] == 1
    tie = recording_verdicts([4, 1, 4, 1], ["r"] * 4)
    assert tie.loc["r", "verdict"] == 1


def test_mismatched_or_empty_input_is_refused():
    with pytest.raises(ParameterError, match="one recording per window"):
        recording_verdicts([0, 1], ["a"])
    with pytest.raises(ParameterError, match="one recording per window"):
        recording_verdicts([], [])


class _ReadsColumn(BaseEstimator, ClassifierMixin):
    """Predicts what the table's 'guess' column says: the test fixes every window's prediction."""

    def fit(self, X, y):
        self.classes_ = np.unique(y)
        return self

    def predict(self, X):
        return X["guess"].to_numpy()


def test_score_task_counts_a_recording_right_when_most_of_its_windows_are():
    # 4 test recordings of 5 windows: right on 4/5, 3/5, 2/5 and 0/5 windows
    rows = []
    for rec, (label, n_right) in enumerate([(0, 4), (1, 3), (0, 2), (1, 0)]):
        for w in range(5):
            rows.append({"recording_id": f"test{rec}", "severity": label,
                         "guess": label if w < n_right else 1 - label, "side": "test"})
    for rec in range(2):
        rows += [{"recording_id": f"train{rec}", "severity": rec, "guess": rec, "side": "train"}] * 3
    table = pd.DataFrame(rows)
    res = score_task(table, table["side"] == "train", table["side"] == "test", _ReadsColumn())
    assert res["accuracy"] == pytest.approx(9 / 20)
    assert res["recording_accuracy"] == pytest.approx(2 / 4)
    assert res["n_test_recordings"] == 4
