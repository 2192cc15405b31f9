"""Windows in shaft revolutions: order tracking per signal, then whole-revolution windows."""
import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import ParameterError
from gearpipe.io import SignalBatch
from gearpipe.order import angle_windows, order_spectrum, order_track

FS = 8192.0
Z = 20


def _meta(n, speed_hz):
    return pd.DataFrame({"signal_id": [f"s{i}" for i in range(n)], "recording_id": [f"s{i}" for i in range(n)],
                         "fault_type": "healthy", "severity": 0, "severity_value": 0.0, "speed_hz": speed_hz,
                         "load": 10.0, "mesh_hz": Z * np.asarray(speed_hz), "condition": "c"})


def _runup(n_samples=16384, f0=10.0, f1=30.0):
    """A mesh tone (order 20) on a linear run-up, with its true speed profile."""
    t = np.arange(n_samples) / FS
    speed = f0 + (f1 - f0) * t / t[-1]
    angle = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2) / FS])
    x = np.sin(2 * np.pi * Z * angle)
    return x, speed


def test_runup_windows_hold_a_sharp_mesh_order():
    x, speed = _runup()
    batch = SignalBatch(x[None].astype(np.float32), fs=FS, meta=_meta(1, float(speed.mean())),
                        speed=speed[None].astype(np.float32))
    w = angle_windows(batch, 4, samples_per_rev=128)
    assert w.fs is None and w.signals.shape[1] == 4 * 128
    amp, orders = order_spectrum(np.asarray(w.signals, float), 128)
    peak = orders[np.argmax(amp, axis=-1)]
    # every window, slow or fast, has its line at the mesh order
    np.testing.assert_allclose(peak, Z, atol=0.3)
    # the window speed follows the run-up and stays inside it
    sp = w.meta["speed_hz"].to_numpy()
    assert np.all(np.diff(sp) > 0) and sp[0] > 10 and sp[-1] < 30
    assert list(w.meta["start_rev"]) == [1 + 4 * i for i in range(len(w.meta))]


def test_constant_speed_from_samples_per_rev_without_fs():
    spr_in = 100.0
    n = 3000
    x = np.sin(2 * np.pi * Z * np.arange(n) / spr_in)
    meta = _meta(2, 30.0).assign(samples_per_rev=spr_in)
    batch = SignalBatch(np.stack([x, 2 * x]).astype(np.float32), fs=None, meta=meta)
    w = angle_windows(batch, 2, samples_per_rev=64, edge_revs=1)
    whole = order_track(x, None, samples_per_rev_in=spr_in, samples_per_rev=64)[0].size // 64
    assert whole in (29, 30)
    # the whole revolutions, less one at each end, in windows of 2
    per_signal = w.meta.groupby("parent_signal_id").size()
    assert per_signal.tolist() == [(whole - 2) // 2] * 2
    assert (w.meta["samples_per_rev"] == 64).all()


def test_errors_name_the_problem():
    x, speed = _runup(2048)
    batch = SignalBatch(x[None].astype(np.float32), fs=FS, meta=_meta(1, 15.0), speed=speed[None].astype(np.float32))
    with pytest.raises(ParameterError, match="fewer than a window of revs=50"):
        angle_windows(batch, 50, samples_per_rev=64)
    no_angle = SignalBatch(x[None].astype(np.float32), fs=None, meta=_meta(1, 15.0))
    with pytest.raises(ParameterError, match="no way to find the shaft angle"):
        angle_windows(no_angle, 1, samples_per_rev=64)
    with pytest.raises(ParameterError, match="speed_source"):
        angle_windows(batch, 1, speed_source="laser")
    holed = x.copy()
    holed[100] = np.nan
    two = SignalBatch(np.stack([x, holed]).astype(np.float32), fs=FS, meta=_meta(2, 15.0),
                      speed=np.stack([speed, speed]).astype(np.float32))
    with pytest.raises(ParameterError, match="'s1' holds non-finite values"):
        angle_windows(two, 1, samples_per_rev=64)


@pytest.mark.parametrize("source", ["speed", "tach", "constant"])
def test_windows_are_order_track_of_each_signal(source, monkeypatch):
    # the signals are tracked in batches (splines solved together): each window must be what order_track
    # gives the signal alone, to the last bit, with several channels and chunks of the batch
    import gearpipe.order._windows as windows

    monkeypatch.setattr(windows, "_TRACK_CHUNK", 2)
    rng = np.random.default_rng(3)
    n = 8192
    runs = [_runup(n, 10.0 + i, 30.0 - i) for i in range(3)]
    x = np.stack([np.stack([xi, 0.5 * xi + 0.1 * rng.standard_normal(n)]) for xi, _ in runs])  # 2 channels
    speed = np.stack([sp for _, sp in runs])
    t = np.arange(n) / FS
    ang = [np.concatenate([[0.0], np.cumsum((sp[1:] + sp[:-1]) / 2) / FS]) for sp in speed]
    tach = [np.interp(np.arange(int(a[-1]) + 1), a, t) for a in ang]  # one pulse per revolution, from angle 0
    batch = SignalBatch(x.astype(np.float32), fs=FS, meta=_meta(3, [20.0, 21.0, 22.0]), channels=["a", "b"],
                        speed=speed.astype(np.float32), tach=tach)
    w = angle_windows(batch, 2, samples_per_rev=64, speed_source=source, edge_revs=0)
    for i in range(3):
        xi = np.asarray(batch.signals[i], dtype=np.float64)
        given = {"speed": dict(speed=np.asarray(batch.speed[i], dtype=np.float64)), "tach": dict(tach=tach[i]),
                 "constant": dict(samples_per_rev_in=FS / (20.0 + i))}[source]
        single = order_track(xi, None if source == "constant" else FS, samples_per_rev=64, **given)[0]
        mine = w.signals[w.meta["parent_signal_id"].to_numpy() == f"s{i}"]
        n_win = single.shape[-1] // 128
        assert len(mine) == n_win
        expected = single[:, : n_win * 128].reshape(2, n_win, 128).transpose(1, 0, 2).astype(np.float32)
        np.testing.assert_array_equal(mine, expected)
