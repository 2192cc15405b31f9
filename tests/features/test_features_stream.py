"""A long feature extraction streams in parts of consecutive signals and still equals one pass."""
import numpy as np
import pandas as pd
import pytest

from gearpipe.features import _table, feature_table
from gearpipe.io import load_dataset, write_dataset
from gearpipe.simulate import default_config, generate_batch


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    cfg = default_config()
    cfg.update(model="1dof", fs=10240.0, n_samples=3072, speeds=[30.0, 35.0], loads=[20.0], repetitions=1,
               severities=[0.0, 0.8], warmup=0.01)
    path = write_dataset(generate_batch(cfg, progress=False), tmp_path_factory.mktemp("stream") / "sim")
    return load_dataset(path)  # memory-mapped, as the command line reads it


@pytest.mark.parametrize("kwargs", [
    # revolutions, both families, raw statistics, a noise-assisted method (seeds follow the window's position)
    dict(features="all", window_revs=2, samples_per_rev=256, method="eemd", decompose_options={"trials": 4},
         raw_statistics=True),
    # overlapping windows in samples
    dict(window=512, hop=256, method="eemd", decompose_options={"trials": 4}, random_state=3),
])
def test_streamed_equals_one_pass(dataset, monkeypatch, kwargs):
    whole = feature_table(dataset, progress=False, **kwargs)
    # parts of one signal each
    monkeypatch.setattr(_table, "_STREAM_SAMPLES", dataset.n_samples)
    parts = _table._stream_parts(dataset, kwargs.get("window"), kwargs.get("hop"), kwargs.get("window_revs"), None)
    assert len(parts) == dataset.n_signals
    streamed = feature_table(dataset, progress=False, **kwargs)
    pd.testing.assert_frame_equal(streamed, whole)
    assert streamed.attrs == whole.attrs
    # the pages dropped from the memory map read back unchanged
    assert np.isfinite(np.asarray(dataset.signals)).all()


def test_streamed_root_seed_drawn_once(dataset, monkeypatch):
    monkeypatch.setattr(_table, "_STREAM_SAMPLES", dataset.n_samples)
    kwargs = dict(window=1024, method="eemd", decompose_options={"trials": 4}, progress=False)
    streamed = feature_table(dataset, random_state=None, **kwargs)
    assert streamed.attrs["features"]["random_state"] is None
    # the recorded root seed repeats the whole streamed table in one pass
    monkeypatch.setattr(_table, "_STREAM_SAMPLES", 2**40)
    again = feature_table(dataset, random_state=streamed.attrs["features"]["random_state_entropy"], **kwargs)
    pd.testing.assert_frame_equal(again, streamed)
