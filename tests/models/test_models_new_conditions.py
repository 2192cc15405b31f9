"""Severity recognition at an operating condition never trained on (small simulated set, split by condition)."""
import warnings

import numpy as np
import pandas as pd
import pytest

from gearpipe.evaluate import reference_mask, score_task
from gearpipe.features import feature_table
from gearpipe.models import SeverityFeatures, make_severity_pipeline, severity_fit_params
from gearpipe.simulate import default_config, generate_batch


@pytest.fixture(scope="module")
def sim():
    # 1-DOF, 3 crack severities, 3 speeds, 2 repetitions; 128 samples per revolution keeps the
    # analysed orders well below the 40 Hz signal's Nyquist order (128)
    cfg = default_config()
    cfg.update(model="1dof", fs=10240.0, n_samples=4096, speeds=[20.0, 30.0, 40.0], loads=[30.0], repetitions=2,
               severities=[0.0, 0.4, 0.8], warmup=0.01)
    batch = generate_batch(cfg, progress=False)
    return batch, feature_table(batch, features="sidebands", window_revs=2, samples_per_rev=128, progress=False)


@pytest.fixture(scope="module")
def table(sim):
    return sim[1]


@pytest.mark.parametrize("held_out", ["speed20hz", "speed40hz"])
def test_default_pipeline_above_chance_at_an_unseen_speed(table, held_out):
    test = table["condition"].str.startswith(held_out).to_numpy()
    ref = reference_mask(table, test)
    res = score_task(table, ~test, test, lambda: make_severity_pipeline(random_state=0), reference=ref,
                     fit_params=severity_fit_params)
    # 3 classes: chance 1/3; extrapolating in speed, both ways
    assert res["accuracy"] > 1 / 3 + 0.4, res


def _frame(speeds, load=30.0, n=20, seed=0):
    rng = np.random.default_rng(seed)
    return pd.DataFrame({"ind_a": rng.random(len(speeds) * n), "ind_b": rng.random(len(speeds) * n),
                         "speed_hz": np.repeat(speeds, n), "load": load,
                         "condition": [f"speed{s:g}hz" for s in np.repeat(speeds, n)]})


def test_condition_columns_stay_bounded_at_an_unseen_speed():
    train = _frame([20.0, 30.0])
    y = np.tile([0, 1], len(train) // 2)
    sf = SeverityFeatures(projection="none", condition_columns=("speed_hz",)).fit(train, y)
    out = sf.transform(_frame([40.0]))
    # speed 40 Hz, scaled by the physical range (0, 2 x 30 Hz): 0.67, not 70 training spreads out
    np.testing.assert_allclose(out[:, -1], 40 / 60)
    declared = SeverityFeatures(projection="none", condition_columns=("speed_hz",),
                                condition_ranges={"speed_hz": (0, 50)}).fit(train, y)
    np.testing.assert_allclose(declared.transform(_frame([40.0]))[:, -1], 0.8)


def test_one_training_condition_leaves_the_condition_columns_out():
    train = _frame([30.0])
    y = np.tile([0, 1], len(train) // 2)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sf = SeverityFeatures(projection="none").fit(train, y)
    msgs = [str(w.message) for w in caught if "carry no information" in str(w.message)]
    assert len(msgs) == 1 and "speed_hz" in msgs[0] and "load" in msgs[0]
    assert sf.condition_columns_ == [] and sf.transform(_frame([40.0])).shape[1] == 2


def test_model_predicts_raw_signals_with_its_own_windows(sim):
    from gearpipe.tracking import SeverityModel
    from gearpipe.transfer import fit_pipeline

    batch, table = sim
    train = table[~table["condition"].str.startswith("speed40hz")]
    pipe = fit_pipeline(make_severity_pipeline(random_state=0), train)
    cols = list(pipe.named_steps["features"].feature_columns_)
    model = SeverityModel(pipe, table.attrs["features"], cols)
    rows = np.flatnonzero(batch.meta["condition"].str.startswith("speed40hz").to_numpy())
    frame = pd.DataFrame({"signal": list(np.asarray(batch.signals)[rows]), "speed_hz": batch.meta["speed_hz"].iloc[rows],
                          "load": batch.meta["load"].iloc[rows], "fs": batch.fs})
    # order-tracked at the nominal speed (no speed profile in the frame), windows of 2 revolutions, a vote per row
    pred = model.predict(None, frame)
    assert pred.shape == (len(rows),)
    assert np.mean(pred == batch.meta["severity"].to_numpy()[rows]) > 0.6


def test_the_pipeline_defaults_are_the_benchmark_winner():
    from gearpipe.models import DEFAULT_SEVERITY

    pipe = make_severity_pipeline()
    assert type(pipe.named_steps["classifier"]).__name__ == {"rf": "RandomForestClassifier", "elm": "ExtremeLearningMachine",
                                                             "logreg": "LogisticRegression"}[DEFAULT_SEVERITY["classifier"]]
    feats = pipe.named_steps["features"]
    assert feats.projection == DEFAULT_SEVERITY["projection"]
    assert bool(feats.condition_columns) == DEFAULT_SEVERITY["conditions"]
