"""A long feature extraction streams in parts of consecutive signals and still equals one pass."""
import mmap
import os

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


def _rss_file_mib():
    with open("/proc/self/status") as fh:
        return next(int(line.split()[1]) / 1024 for line in fh if line.startswith("RssFile:"))


@pytest.mark.skipif(not hasattr(mmap, "MADV_DONTNEED") or not os.path.exists("/proc/self/status"),
                    reason="needs madvise and /proc (Linux)")
def test_release_pages_drops_a_read_map(tmp_path):
    from gearpipe.io._dataset import release_pages

    np.save(tmp_path / "x.npy", np.ones((40, 250_000), np.float32))  # 40 MB
    x = np.load(tmp_path / "x.npy", mmap_mode="r")
    assert float(x.sum()) == 1e7  # every page read, so resident
    before = _rss_file_mib()
    release_pages(x[3:5])  # a view releases the whole map
    assert before - _rss_file_mib() > 30
    assert float(x[-1].sum()) == 250_000  # read again from the page cache
    release_pages(np.ones(3))  # any other array: nothing to do


def test_streamed_progress_counts_signals(dataset, monkeypatch, capsys):
    monkeypatch.setattr(_table, "_STREAM_SAMPLES", dataset.n_samples)
    feature_table(dataset, window=1024, method="wpt", progress=True)
    err = capsys.readouterr().err
    assert f"{dataset.n_signals}/{dataset.n_signals}" in err and "4 parts" in err
