"""ConditionStableSelector keeps what the class moves and the recording does not."""
import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import DataFormatError, ParameterError
from gearpipe.models import make_severity_pipeline
from gearpipe.project import ConditionStableSelector, condition_stability


def _table(rng, speeds=(20.0, 30.0, 40.0), reps=2, n=20, noise=0.1, drift=2.0):
    rows = []
    for s in speeds:
        for c in range(3):
            for r in range(reps):
                stable = c + noise * rng.standard_normal(n)                       # the class alone
                drifting = c + drift * (s - 30) / 10 + 0.02 * rng.standard_normal(n)  # the class and the speed
                rows.append(pd.DataFrame({"stable": stable, "drifting": drifting, "severity": c, "speed_hz": s,
                                          "load": 10.0, "condition": f"speed{s:g}", "recording_id": f"{s}-{c}-{r}"}))
    return pd.concat(rows, ignore_index=True)


def test_ratio_separates_a_stable_from_a_drifting_feature():
    t = _table(np.random.default_rng(0))
    ratio = condition_stability(t[["stable", "drifting"]], t["severity"], t["condition"], t["recording_id"])
    assert ratio[0] < 0.05 and ratio[1] > 1.0
    sel = ConditionStableSelector(max_ratio=0.3).fit(t[["stable", "drifting"]], t["severity"],
                                                     condition=t["condition"], groups=t["recording_id"])
    assert sel.support_.tolist() == [True, False]
    assert sel.transform(t[["stable", "drifting"]].to_numpy()).shape == (len(t), 1)
    # min_features keeps the best ones whatever their ratio
    both = ConditionStableSelector(max_ratio=0.01, min_features=2).fit(
        t[["stable", "drifting"]], t["severity"], condition=t["condition"])
    assert both.support_.all()


def test_one_recording_per_class_keeps_everything():
    t = _table(np.random.default_rng(1), speeds=(30.0,), reps=1)
    sel = ConditionStableSelector().fit(t[["stable", "drifting"]], t["severity"], condition=t["condition"],
                                        groups=t["recording_id"])
    assert np.isnan(sel.ratio_).all() and sel.support_.all()


def test_selection_extrapolates_where_the_drifting_feature_misleads():
    rng = np.random.default_rng(2)
    # 'drifting' is the cleaner feature in training, so a forest leans on it; at 40 Hz it has moved
    # by more than a class step
    kw = dict(noise=0.2, drift=1.5)
    train, test = _table(rng, speeds=(20.0, 30.0), **kw), _table(rng, speeds=(45.0,), **kw)
    cols = ["stable", "drifting"]
    acc = {}
    for select in ("none", "stable"):
        pipe = make_severity_pipeline("rf", select=select, feature_columns=cols, random_state=0,
                                      min_features=1).fit(train, train["severity"])
        acc[select] = float(np.mean(pipe.predict(test) == test["severity"]))
    assert acc["stable"] > 0.95 and acc["stable"] > acc["none"] + 0.1, acc


def test_bad_input_is_named():
    t = _table(np.random.default_rng(3))
    with pytest.raises(ParameterError, match="needs the class labels"):
        ConditionStableSelector().fit(t[["stable"]], None, condition=t["condition"])
    with pytest.raises(DataFormatError, match="2-D"):
        condition_stability(np.zeros(5), np.zeros(5), np.zeros(5))
    with pytest.raises(DataFormatError, match="condition"):
        make_severity_pipeline(select="stable", feature_columns=["stable"]).fit(
            t.drop(columns="condition"), t["severity"])
