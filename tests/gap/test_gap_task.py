"""Task gap: compatibility checks and sim-trained accuracy on sim versus real."""
import doctest
import importlib
import warnings

import numpy as np
import pandas as pd
import pytest
from sklearn.compose import ColumnTransformer
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import Pipeline

from gearpipe._validation import DataFormatError, ParameterError
from gearpipe.gap._task import Compatibility, check_compatible, task_gap
from gearpipe.io import check_recording_split


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(11)


def _table(rng, *, shift=0.0, n_rec=4, n_win=10, prefix="s", classes=(0, 1), conditions=("a", "b")):
    """Two classes separated along f0 (class 1 at +4); ``shift`` moves every row along f0."""
    rows = []
    for cond in conditions:
        for c in classes:
            for r in range(n_rec):
                rid = f"{prefix}-{cond}-{c}-{r}"
                f0 = 4.0 * c + shift + rng.normal(size=n_win)
                f1 = rng.normal(size=n_win)
                rows.append(pd.DataFrame({"f0": f0, "f1": f1, "severity": c, "condition": cond,
                                          "recording_id": rid}))
    return pd.concat(rows, ignore_index=True)


def make_model():
    cols = ColumnTransformer([("f", "passthrough", ["f0", "f1"])])
    return Pipeline([("select", cols), ("logreg", LogisticRegression())])


@pytest.fixture(scope="module")
def sim(rng):
    return _table(rng)


def test_shifted_real_opens_a_gap(rng, sim):
    real = _table(rng, shift=3.0, prefix="r")
    res = task_gap(sim, real, make_model)
    assert res["sim_accuracy"] > 0.9
    assert res["gap"] > 0.2
    assert res["gap"] == pytest.approx(res["sim_accuracy"] - res["real_accuracy"])
    assert 0 <= res["real_macro_f1"] <= 1 and res["sim_macro_f1"] > 0.9
    pc = res["per_class"]
    assert list(pc.index) == [0, 1] and list(pc.columns) == ["n", "accuracy"]
    # the shift pushes class 0 over the boundary; class 1 moves further away from it
    assert pc.loc[0, "accuracy"] < 0.5 < pc.loc[1, "accuracy"]
    assert list(res["per_condition"].index) == ["a", "b"]
    assert res["per_condition"]["n"].sum() == res["n_real"] == len(real)


def test_same_distribution_no_gap(rng, sim):
    real = _table(rng, prefix="r")
    res = task_gap(sim, real, make_model(), random_state=1)
    assert abs(res["gap"]) < 0.1
    assert res["real_accuracy"] > 0.9


def test_sim_split_keeps_recordings_on_one_side(rng, sim):
    res = task_gap(sim, _table(rng, prefix="r"), make_model, test_size=0.25, random_state=3)
    tr, te = set(res["sim_train_recordings"]), set(res["sim_test_recordings"])
    assert tr and te and tr.isdisjoint(te)
    assert tr | te == set(sim["recording_id"])
    rec = sim["recording_id"].to_numpy()
    check_recording_split(sim, np.flatnonzero(np.isin(rec, list(tr))), np.flatnonzero(np.isin(rec, list(te))))
    assert res["n_sim_train"] + res["n_sim_test"] == len(sim)
    # stratified by class: both classes are on both sides
    assert {int(r.split("-")[2]) for r in te} == {0, 1}


def test_only_shared_classes_used(rng, sim):
    real = _table(rng, prefix="r", classes=(0, 1, 2))
    with pytest.warns(UserWarning, match=r"dropped 0 simulated rows .* 80 recorded rows of class\(es\) \[2\]"):
        res = task_gap(sim, real, make_model)
    assert res["classes"] == [0, 1] and res["n_real"] == 160
    assert list(res["per_class"].index) == [0, 1]


def test_compatible_returns_shared(rng, sim):
    real = _table(rng, prefix="r", classes=(1, 2), conditions=("b", "c"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = check_compatible(sim, real)
    assert out == Compatibility([1], ["b"])
    classes, conditions = out
    assert classes == [1] and conditions == ["b"]


def test_no_shared_class(rng, sim):
    real = _table(rng, prefix="r", classes=(2, 3))
    with pytest.raises(ParameterError, match=r"share no class .*simulated has \[0, 1\], recorded has \[2, 3\]"):
        check_compatible(sim, real)
    with pytest.raises(ParameterError, match="share no class"):
        task_gap(sim, real, make_model)


def test_no_shared_class_type_hint(sim):
    real = sim.assign(severity=sim["severity"].astype(str))
    with pytest.raises(ParameterError, match="different types"):
        check_compatible(sim, real)


def test_no_shared_condition(rng, sim):
    real = _table(rng, prefix="r", conditions=("c", "d"))
    with pytest.raises(ParameterError, match=r"operating condition .*\['a', 'b'\], recorded has \['c', 'd'\]"):
        check_compatible(sim, real)


def test_fs_mismatch(rng, sim):
    with pytest.raises(ParameterError, match=r"fs_sim=25600 Hz, fs_real=20000 Hz"):
        check_compatible(sim, sim, fs_sim=25600.0, fs_real=20000.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_compatible(sim, sim, fs_sim=25600.0, fs_real=25600.0)
        check_compatible(sim, sim)  # both unknown: nothing to compare


def test_one_fs_unknown_warns_orders(sim):
    with pytest.warns(UserWarning, match=r"fs_real=20000 Hz is known \(fs_sim is None\).*in orders"):
        check_compatible(sim, sim, fs_real=20000.0)


def test_bad_fs_value(sim):
    with pytest.raises(ParameterError, match="fs_sim"):
        check_compatible(sim, sim, fs_sim=-1.0)


def test_low_power_warning(rng, sim):
    real = _table(rng, prefix="r", n_rec=1, n_win=4)
    with pytest.warns(UserWarning, match=r"4 of the 4 .*min_per_group=10.*4 recorded.*low statistical power"):
        check_compatible(sim, real)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_compatible(sim, real, min_per_group=4)


def test_low_power_only_shared_groups(rng, sim):
    # condition 'c' exists only in the recording: not a shared group, so no power warning for it
    real = pd.concat([_table(rng, prefix="r"), _table(rng, prefix="q", n_rec=1, n_win=2, conditions=("c",))])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_compatible(sim, real).conditions == ["a", "b"]


def test_missing_column_and_empty(sim):
    with pytest.raises(DataFormatError, match="'real_table' lacks the column"):
        check_compatible(sim, sim.drop(columns="condition"))
    with pytest.raises(ParameterError, match="'sim_table' is empty"):
        check_compatible(sim.iloc[:0], sim)
    with pytest.raises(TypeError, match="'sim_table' must be an instance of DataFrame"):
        check_compatible(sim.to_numpy(), sim)
    with pytest.raises(DataFormatError, match="recording_id"):
        task_gap(sim.drop(columns="recording_id"), sim, make_model)


def test_doctests():
    mod = importlib.import_module("gearpipe.gap._task")
    assert doctest.testmod(mod).failed == 0
