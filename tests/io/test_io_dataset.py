"""The on-disk dataset format: round trip, validation, atomic writes."""
import json

import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import DataFormatError
from gearpipe.io import REQUIRED_META, SignalBatch, load_dataset, write_dataset


def _meta(n):
    return pd.DataFrame({
        "signal_id": [f"s{i}" for i in range(n)],
        "recording_id": [f"r{i // 2}" for i in range(n)],
        "fault_type": ["healthy"] * n,
        "severity": [0] * n,
        "severity_value": [0.0] * n,
        "speed_hz": [30.0] * n,
        "load": [10.0] * n,
        "mesh_hz": [600.0] * n,
        "condition": ["c0"] * n,
    })


@pytest.fixture
def batch():
    rng = np.random.default_rng(0)
    n, t = 4, 256
    return SignalBatch(
        signals=rng.standard_normal((n, t)).astype(np.float32),
        fs=1000.0,
        meta=_meta(n),
        speed=np.full((n, t), 30.0, np.float32),
        tach=[np.arange(3) / 30.0 + i for i in range(n)],
        channels=["acc"],
        units={"signals": "m/s^2"},
        info={"generator": {"seed": 1}},
    )


def test_round_trip(batch, tmp_path):
    path = write_dataset(batch, tmp_path / "ds")
    back = load_dataset(path)
    assert isinstance(back.signals, np.memmap)
    np.testing.assert_array_equal(back.signals, batch.signals)
    np.testing.assert_array_equal(back.speed, batch.speed)
    for a, b in zip(back.tach, batch.tach):
        np.testing.assert_allclose(a, b)
    pd.testing.assert_frame_equal(back.meta[list(REQUIRED_META)], batch.meta[list(REQUIRED_META)], check_dtype=False)
    manifest = json.loads((path / "manifest.json").read_text())
    assert manifest["format"] == "gearpipe-dataset" and manifest["n_signals"] == 4 and manifest["fs"] == 1000.0
    assert back.info == {"generator": {"seed": 1}}


def test_unknown_fs_round_trip(batch, tmp_path):
    batch.fs = None
    back = load_dataset(write_dataset(batch, tmp_path / "ds"))
    assert back.fs is None


def test_exists_without_overwrite(batch, tmp_path):
    write_dataset(batch, tmp_path / "ds")
    with pytest.raises(FileExistsError, match="overwrite"):
        write_dataset(batch, tmp_path / "ds")


def test_failed_write_keeps_old_dataset_and_leaves_no_temp(batch, tmp_path, monkeypatch):
    path = write_dataset(batch, tmp_path / "ds")
    before = (path / "signals.npy").read_bytes()

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pd.DataFrame, "to_csv", boom)
    with pytest.raises(KeyboardInterrupt):
        write_dataset(batch, path, overwrite=True)
    assert (path / "signals.npy").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: (d / "manifest.json").unlink(), "missing manifest.json"),
        (lambda d: (d / "meta.csv").unlink(), "missing meta.csv"),
        (lambda d: np.save(d / "signals.npy", np.zeros((4, 256))), "dtype is float64, expected float32"),
        (lambda d: np.save(d / "signals.npy", np.zeros((3, 256), np.float32)), "does not match the manifest"),
        (lambda d: pd.read_csv(d / "meta.csv").drop(columns="severity").to_csv(d / "meta.csv", index=False),
         r"missing required column\(s\) \['severity'\]"),
        (lambda d: pd.read_csv(d / "meta.csv").iloc[:2].to_csv(d / "meta.csv", index=False), "2 rows"),
        (lambda d: (d / "manifest.json").write_text("{not json"), "not valid JSON"),
        (lambda d: (d / "manifest.json").write_text(json.dumps({"format": "other", "version": 1, "n_signals": 4,
                                                                 "n_samples": 256, "fs": None, "channels": ["a"]})),
         "format is 'other'"),
    ],
)
def test_load_names_what_is_wrong(batch, tmp_path, mutate, match):
    path = write_dataset(batch, tmp_path / "ds")
    mutate(path)
    with pytest.raises(DataFormatError, match=match):
        load_dataset(path)


def test_batch_validation():
    meta = _meta(3)
    with pytest.raises(DataFormatError, match="metadata has 3 rows but there are 2 signals"):
        SignalBatch(np.zeros((2, 8), np.float32), 10.0, meta)
    with pytest.raises(DataFormatError, match=r"lacks the required column\(s\) \['condition'\]"):
        SignalBatch(np.zeros((3, 8), np.float32), 10.0, meta.drop(columns="condition"))
    with pytest.raises(DataFormatError, match="'speed' must have shape"):
        SignalBatch(np.zeros((3, 8), np.float32), 10.0, meta, speed=np.zeros((3, 7)))
    with pytest.raises(DataFormatError, match="'fs' must be a positive"):
        SignalBatch(np.zeros((3, 8), np.float32), -1.0, meta)
    with pytest.raises(DataFormatError, match="2 channel names"):
        SignalBatch(np.zeros((3, 1, 8), np.float32), 10.0, meta, channels=["a", "b"])
    with pytest.raises(DataFormatError, match="floating point"):
        SignalBatch(np.zeros((3, 8), np.int32), 10.0, meta)
