"""The profile correction as a label: mesh-harmonic levels against a healthy reference at an unseen speed."""
import numpy as np
import pytest

from gearpipe.evaluate import reference_mask, score_task
from gearpipe.features import family_columns, feature_table
from gearpipe.models import make_severity_pipeline, severity_fit_params
from gearpipe.simulate import load_config

from pathlib import Path

CONFIG = Path(__file__).resolve().parents[2] / "data" / "correction_simulation.json"


@pytest.fixture(scope="module")
def table():
    from gearpipe.simulate import generate_batch

    cfg = load_config(CONFIG)
    cfg.update(model="1dof", loads=[30.0], repetitions=2, n_samples=8192, warmup=0.01,
               corrections={**cfg["corrections"], "amounts_um": [0.0, 10.0], "lengths_um": [2500.0]})
    t = feature_table(generate_batch(cfg, progress=False), features="all", window_revs=4, progress=False)
    t["label"] = t["correction"]
    return t


@pytest.mark.slow
def test_relief_is_recognised_at_an_unseen_speed_through_a_healthy_reference(table):
    speed = table["speed_hz"].round(-1).to_numpy()
    train, test = speed != 40, speed == 40
    ref = reference_mask(table, test, label="label", random_state=0)
    cols = family_columns(table, "harmonics")
    acc = score_task(table, train, test,
                     lambda: make_severity_pipeline(feature_columns=cols, projection="reference", select="none",
                                                    classifier="rf", random_state=0),
                     label="label", reference=ref, fit_params=severity_fit_params)["accuracy"]
    assert acc >= 0.8  # two classes (no relief, 10 um over 2.5 mm): chance 0.5
