"""Windowing keeps recording ids and labels; splits never leak a recording."""
import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import ParameterError
from gearpipe.io import (
    REQUIRED_META,
    SignalBatch,
    check_recording_split,
    concat_batches,
    group_kfold,
    leave_one_condition_out,
    split_by_condition,
    split_by_recording,
    window_batch,
)


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def _meta(n, loads=(0, 50)):
    rows = []
    for i in range(n):
        load = loads[i % len(loads)]
        fault = "healthy" if (i // len(loads)) % 2 == 0 else "crack"
        rows.append(dict(signal_id=f"rec{i}", recording_id=f"rec{i}", fault_type=fault,
                         severity=int(fault != "healthy"), severity_value=0.0, speed_hz=30.0,
                         load=float(load), mesh_hz=960.0, condition=f"load{load}"))
    return pd.DataFrame(rows, columns=list(REQUIRED_META))


@pytest.fixture
def batch3d(rng):
    n, fs = 4, 1000.0
    signals = rng.standard_normal((n, 2, 1000))
    speed = np.tile(np.linspace(20.0, 40.0, 1000), (n, 1))
    tach = [np.arange(0.0, 1.0, 1 / 30.0) + 0.001 * i for i in range(n)]
    return SignalBatch(signals=signals, fs=fs, meta=_meta(n), speed=speed, tach=tach,
                       channels=["x", "y"], units={"load": "%"})


def test_window_batch_values_and_meta(batch3d):
    w = window_batch(batch3d, 256, hop=128)
    n_win = 1 + (1000 - 256) // 128
    assert w.signals.shape == (4 * n_win, 2, 256)
    assert w.meta["signal_id"].is_unique
    assert list(w.meta["window_index"][:n_win]) == list(range(n_win))
    for k in [0, n_win + 3, len(w.meta) - 1]:
        row = w.meta.iloc[k]
        parent = int(row["parent_signal_id"][3:])
        s = int(row["start_sample"])
        np.testing.assert_array_equal(w.signals[k], batch3d.signals[parent][:, s:s + 256])
        np.testing.assert_array_equal(w.speed[k], batch3d.speed[parent, s:s + 256])
        assert row["speed_hz"] == pytest.approx(batch3d.speed[parent, s:s + 256].mean())
        assert row["mesh_hz"] == pytest.approx(row["speed_hz"] * 32)
        assert row["recording_id"] == f"rec{parent}"
        assert row["condition"] == batch3d.meta["condition"][parent]
        assert row["fault_type"] == batch3d.meta["fault_type"][parent]
        times = batch3d.tach[parent]
        t0 = s / batch3d.fs
        expected = times[(times >= t0) & (times < t0 + 256 / batch3d.fs)] - t0
        np.testing.assert_allclose(w.tach[k], expected)
        assert np.all((w.tach[k] >= 0) & (w.tach[k] < 256 / batch3d.fs))
    assert set(w.meta["recording_id"]) == set(batch3d.meta["recording_id"])
    assert w.channels == ["x", "y"] and w.units == {"load": "%"} and w.fs == batch3d.fs


def test_window_batch_2d_default_hop_and_twice(rng):
    b = SignalBatch(signals=rng.standard_normal((3, 100)), fs=None, meta=_meta(3))
    w = window_batch(b, 30)  # hop = length, the last 10 samples dropped
    assert w.signals.shape == (9, 30) and w.speed is None and w.tach is None
    np.testing.assert_array_equal(w.signals[4], b.signals[1, 30:60])
    ww = window_batch(w, 10, hop=10)
    assert ww.signals.shape == (27, 10)
    row = ww.meta.iloc[5]  # window 2 of window 1 of rec0 -> start 30 + 20
    assert row["start_sample"] == 50 and row["recording_id"] == "rec0"
    np.testing.assert_array_equal(ww.signals[5], b.signals[0, 50:60])
    assert ww.meta["signal_id"].is_unique


def test_window_errors(rng):
    b = SignalBatch(signals=rng.standard_normal((2, 100)), fs=None, meta=_meta(2))
    with pytest.raises(ParameterError, match="Window length 200 is longer than the signals \\(100 samples\\)"):
        window_batch(b, 200)
    with pytest.raises(ParameterError, match="'hop' must be at least 1"):
        window_batch(b, 10, hop=0)
    b.tach = [np.zeros(1), np.zeros(1)]
    with pytest.raises(ParameterError, match="tach times .* no sampling rate"):
        window_batch(b, 10)


def test_concat_batches_checks(rng):
    a = SignalBatch(signals=rng.standard_normal((2, 50)), fs=100.0, meta=_meta(2))
    b = SignalBatch(signals=rng.standard_normal((2, 50)), fs=200.0, meta=_meta(2))
    with pytest.raises(ParameterError, match="batch 1 has fs 200.0, batch 0 has 100.0"):
        concat_batches([a, b])
    with pytest.raises(ParameterError, match="duplicate signal_id 'rec0'"):
        concat_batches([a, a])


@pytest.fixture
def windows_meta(rng):
    """12 recordings x 2 loads, each cut into a variable number of windows."""
    b = SignalBatch(signals=rng.standard_normal((12, 1200)), fs=None, meta=_meta(12))
    return window_batch(b, 100, hop=50).meta


@pytest.mark.parametrize("seed", range(10))
def test_split_by_recording_never_leaks(windows_meta, seed):
    tr, te = split_by_recording(windows_meta, test_size=0.25, random_state=seed, stratify="fault_type")
    assert set(windows_meta.recording_id[tr]).isdisjoint(windows_meta.recording_id[te])
    assert len(tr) + len(te) == len(windows_meta) and len(np.intersect1d(tr, te)) == 0
    assert windows_meta.recording_id[te].nunique() == 3
    assert set(windows_meta.fault_type[te]) == {"healthy", "crack"}
    check_recording_split(windows_meta, tr, te)


def test_split_by_recording_reproducible(windows_meta):
    a = split_by_recording(windows_meta, random_state=3)
    b = split_by_recording(windows_meta, random_state=3)
    np.testing.assert_array_equal(a[0], b[0])
    g = split_by_recording(windows_meta, random_state=np.random.default_rng(3), test_size=4)
    assert windows_meta.recording_id[g[1]].nunique() == 4


def test_split_by_recording_errors(windows_meta):
    meta = windows_meta.copy()
    meta.loc[0, "fault_type"] = "other"  # one window of rec0 relabelled
    with pytest.raises(ParameterError, match="Recording 'rec0' has several stratify labels"):
        split_by_recording(meta, stratify="fault_type")
    with pytest.raises(ParameterError, match="Did you mean 'fault_type'"):
        split_by_recording(windows_meta, stratify="fault")
    with pytest.raises(ParameterError, match="at least 2 recordings"):
        split_by_recording(windows_meta[windows_meta.recording_id == "rec0"])


def test_check_recording_split_detects_leak(windows_meta):
    rng = np.random.default_rng(0)
    perm = rng.permutation(len(windows_meta))  # the leaky random split of windows
    with pytest.raises(ParameterError, match="appear in both train and test"):
        check_recording_split(windows_meta, perm[:100], perm[100:])


def test_split_by_condition(windows_meta):
    tr, te = split_by_condition(windows_meta, ["load50"])
    assert set(windows_meta.condition[te]) == {"load50"}
    assert set(windows_meta.condition[tr]) == {"load0"}
    tr2, te2 = split_by_condition(windows_meta, 50.0, column="load")
    np.testing.assert_array_equal(te, te2)
    with pytest.raises(ParameterError, match="Allowed values are 'load0' and 'load50', but got 'load5'.*"
                                             "Did you mean"):
        split_by_condition(windows_meta, ["load5"])


def test_split_by_condition_shared_recording(windows_meta):
    meta = windows_meta.copy()
    # rec0 (load0) gets windows binned into a second condition, as a run-up would
    first = np.flatnonzero(meta.recording_id == "rec0")[:3]
    meta.loc[first, "condition"] = "load50"
    with pytest.raises(ParameterError, match="1 recording\\(s\\) have rows in both.*'rec0'"):
        split_by_condition(meta, ["load50"])
    tr, te = split_by_condition(meta, ["load50"], shared="drop")
    assert "rec0" not in set(meta.recording_id[tr])
    assert set(meta.recording_id[tr]).isdisjoint(meta.recording_id[te])


def test_leave_one_condition_out(windows_meta):
    seen = []
    for cond, tr, te in leave_one_condition_out(windows_meta):
        seen.append(cond)
        assert set(windows_meta.condition[te]) == {cond}
        assert set(windows_meta.recording_id[tr]).isdisjoint(windows_meta.recording_id[te])
    assert seen == ["load0", "load50"]


@pytest.mark.parametrize("stratify", [None, "fault_type"])
def test_group_kfold(windows_meta, stratify):
    tests = []
    for tr, te in group_kfold(windows_meta, n_splits=4, stratify=stratify, shuffle=True, random_state=1):
        assert set(windows_meta.recording_id[tr]).isdisjoint(windows_meta.recording_id[te])
        tests.append(te)
    np.testing.assert_array_equal(np.sort(np.concatenate(tests)), np.arange(len(windows_meta)))
    with pytest.raises(ParameterError, match="exceeds the number of recordings \\(12\\)"):
        next(group_kfold(windows_meta, n_splits=13))
