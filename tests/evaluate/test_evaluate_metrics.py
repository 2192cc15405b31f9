"""evaluate_predictions against hand-computed values; the confusion-matrix plot."""
import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from sklearn.metrics import accuracy_score, confusion_matrix, f1_score  # noqa: E402

from gearpipe._validation import ParameterError  # noqa: E402
from gearpipe.evaluate import evaluate_predictions, plot_confusion_matrix  # noqa: E402


@pytest.fixture
def rng():
    return np.random.default_rng(11)


def test_hand_computed_three_classes():
    y_true = [0, 0, 0, 1, 1, 2, 2, 2, 2, 1]
    y_pred = [0, 1, 0, 1, 2, 2, 2, 0, 2, 1]
    cond = ["a"] * 5 + ["b"] * 5
    res = evaluate_predictions(y_true, y_pred, conditions=cond)
    assert res["n"] == 10
    assert res["accuracy"] == pytest.approx(7 / 10)
    # per class (TP, FP, FN): 0 -> (2, 1, 1), 1 -> (2, 1, 1), 2 -> (3, 1, 1); F1 = 2TP / (2TP + FP + FN)
    assert res["macro_f1"] == pytest.approx(np.mean([4 / 6, 4 / 6, 6 / 8]))
    cm = res["confusion_matrix"]
    assert cm.index.name == "true" and cm.columns.name == "predicted"
    assert cm.index.tolist() == [0, 1, 2] and cm.columns.tolist() == [0, 1, 2]
    np.testing.assert_array_equal(cm.to_numpy(), [[2, 1, 0], [0, 2, 1], [1, 0, 3]])
    per = res["per_condition"]
    assert per.index.tolist() == ["a", "b"]
    assert per.loc["a", "n"] == 5 and per.loc["a", "accuracy"] == pytest.approx(3 / 5)  # 0,1,0,1,2 vs 0,0,0,1,1
    assert per.loc["b", "accuracy"] == pytest.approx(4 / 5)
    # condition a: classes 0 (TP2 FP0 FN1), 1 (TP1 FP1 FN1), 2 (TP0 FP1 FN0)
    assert per.loc["a", "macro_f1"] == pytest.approx(np.mean([4 / 5, 2 / 4, 0.0]))


def test_matches_scikit_learn(rng):
    y_true = rng.integers(0, 4, 300)
    y_pred = np.where(rng.uniform(size=300) < 0.7, y_true, rng.integers(0, 4, 300))
    res = evaluate_predictions(y_true, y_pred)
    assert res["accuracy"] == pytest.approx(accuracy_score(y_true, y_pred))
    assert res["macro_f1"] == pytest.approx(f1_score(y_true, y_pred, average="macro"))
    np.testing.assert_array_equal(res["confusion_matrix"].to_numpy(), confusion_matrix(y_true, y_pred))
    assert res["per_condition"] is None


def test_labels_order_and_string_classes():
    res = evaluate_predictions(pd.Series(["mild", "severe", "healthy"]), ["mild", "mild", "healthy"],
                               labels=["healthy", "mild", "severe", "broken"])
    cm = res["confusion_matrix"]
    assert cm.index.tolist() == ["healthy", "mild", "severe", "broken"]
    assert cm.loc["severe", "mild"] == 1 and cm.loc["broken"].sum() == 0
    # 'broken' never occurs: left out of the macro average; healthy 1, mild 2/3, severe 0
    assert res["macro_f1"] == pytest.approx(np.mean([1.0, 2 / 3, 0.0]))


def test_errors():
    with pytest.raises(ParameterError, match="same length, got 3 and 2"):
        evaluate_predictions([0, 1, 1], [0, 1])
    with pytest.raises(ParameterError, match="are empty"):
        evaluate_predictions([], [])
    with pytest.raises(ParameterError, match=r"class\(es\) \[2\] that are not in labels=\[0, 1\]"):
        evaluate_predictions([0, 1, 2], [0, 1, 1], labels=[0, 1])
    with pytest.raises(ParameterError, match="one value per sample"):
        evaluate_predictions([0, 1], [0, 1], conditions=["a"])
    with pytest.raises(ParameterError, match="must be 1-D"):
        evaluate_predictions([[0, 1]], [[0, 1]])


def test_plot_confusion_matrix():
    cm = evaluate_predictions([0, 0, 1, 1, 1], [0, 1, 1, 1, 0])["confusion_matrix"]
    fig = plot_confusion_matrix(cm)
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.texts] == ["1", "1", "1", "2"]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0", "1"]
    fig2, ax2 = plt.subplots()
    assert plot_confusion_matrix(cm, ax=ax2, normalize=True) is fig2
    assert [t.get_text() for t in ax2.texts] == ["0.50", "0.50", "0.33", "0.67"]
    with pytest.raises(ParameterError, match="square"):
        plot_confusion_matrix(np.zeros((2, 3)))
    plt.close("all")
