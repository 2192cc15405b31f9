"""Correction severity as simulated classes: the generator's tip-relief grid, combined with faults."""
import json
from pathlib import Path

import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.io import load_dataset, write_dataset
from gearpipe.simulate import default_config, generate_batch, load_config

ROOT = Path(__file__).resolve().parents[2]


def small(**kw):
    cfg = default_config()
    cfg.update(n_samples=128, speeds=[30.0], loads=[40.0], repetitions=1, severities=[0.0, 0.5], model="1dof",
               warmup=0.003, backlash=1e-4, oversample=2,
               corrections={"amounts_um": [0.0, 5.0], "lengths_um": [1000.0, 2500.0], "kind": "linear", "on": "both"})
    cfg.update(kw)
    return cfg


@pytest.fixture(scope="module")
def batch():
    return generate_batch(small(), progress=False)


def test_correction_classes_cross_the_fault_classes(batch, tmp_path):
    meta = batch.meta
    # healthy and crack, each with no relief and 5 um relief at two lengths
    assert len(meta) == 6
    assert sorted(zip(meta["severity"], meta["correction"])) == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2)]
    rows = meta.set_index(["severity", "correction"])
    assert rows.loc[(1, 2), "correction_amount_um"] == 5.0 and rows.loc[(1, 2), "correction_length_um"] == 2500.0
    assert rows.loc[(0, 0), "correction_amount_um"] == 0.0
    # the relief changes the vibration (contact-ratio change), and the classes differ from each other
    keys = zip(meta["severity"], meta["correction"])
    rms = {k: float(np.sqrt(np.mean(batch.signals[i] ** 2))) for i, k in enumerate(keys)}
    assert abs(rms[(0, 1)] / rms[(0, 0)] - 1) > 0.05 and abs(rms[(0, 2)] / rms[(0, 1)] - 1) > 0.02
    # the physical sizes and the class table go into the manifest
    path = write_dataset(batch, tmp_path / "corr")
    manifest = json.loads((path / "manifest.json").read_text())
    classes = manifest["units"]["correction"]["classes"]
    assert classes[2] == {"correction": 2, "amount_um": 5.0, "length_um": 2500.0}
    assert "um" in manifest["units"]["correction"]["amount"]
    assert list(load_dataset(path).meta["correction"]) == list(meta["correction"])


def test_without_corrections_the_grid_is_unchanged(batch):
    cfg = small(corrections=None, severities=[0.0])
    b = generate_batch(cfg, progress=False)
    assert "correction" not in b.meta.columns and len(b.meta) == 1
    # the same signal as the no-relief class of the grid with corrections (same seed, same position)
    np.testing.assert_array_equal(b.signals[0], batch.signals[0])


def test_shipped_configuration_and_errors():
    cfg = load_config(ROOT / "data" / "correction_simulation.json")
    assert cfg["corrections"]["amounts_um"][0] == 0.0 and cfg["backlash"] > 0
    with pytest.raises(ParameterError, match="start at 0"):
        load_config(corrections={"amounts_um": [2.0, 5.0], "lengths_um": [1000.0]})
    with pytest.raises(ParameterError, match="length"):
        load_config(corrections={"amounts_um": [0.0, 5.0], "lengths_um": [1e6]})
    with pytest.raises(ParameterError, match="one of them"):
        load_config(relief={"amount": 1e-6, "length": 1e-3},
                    corrections={"amounts_um": [0.0, 5.0], "lengths_um": [1000.0]})
    with pytest.raises(ParameterError, match="Unknown 'corrections'"):
        load_config(corrections={"amounts": [0.0, 5.0]})
