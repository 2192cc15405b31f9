"""Batch extraction: equality across execution modes, seeds, metadata, bad input."""
import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import Pipeline

import gearpipe.decompose
from gearpipe._validation import ParameterError
from gearpipe.decompose import decompose
from gearpipe.features import (
    CONDITION_COLUMNS,
    FEATURE_NAMES,
    FeatureExtractionError,
    FeatureExtractor,
    UnitRangeScaler,
    extract_features,
    feature_vector,
)
from gearpipe.features import _extract
from gearpipe.io import REQUIRED_META, SignalBatch

N_TIMES = 256
EEMD = dict(method="eemd", decompose_options={"trials": 3}, progress=False)


def _signals(n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(N_TIMES) / N_TIMES
    f = rng.uniform(10, 40, (n, 1))
    x = np.sin(2 * np.pi * f * t) + 0.5 * np.sin(2 * np.pi * 3 * f * t) + 0.3 * rng.standard_normal((n, N_TIMES))
    impulsive = np.arange(n) % 2 == 1
    x[impulsive, ::32] += 4.0  # a "fault": periodic impacts
    return x, impulsive.astype(int)


@pytest.fixture(scope="module")
def signals():
    return _signals(12)[0]


@pytest.fixture(scope="module")
def serial_emd(signals):
    return extract_features(signals, method="emd", progress=False)


@pytest.fixture(scope="module")
def serial_eemd(signals):
    return extract_features(signals, random_state=7, **EEMD)


def _batch(signals, channels=("acc",), fs=None):
    n = signals.shape[0]
    meta = pd.DataFrame(
        {
            "signal_id": [f"s{i:03d}" for i in range(n)],
            "recording_id": [f"r{i // 4}" for i in range(n)],
            "fault_type": ["tooth_crack"] * n,
            "severity": [["healthy", "slight", "severe"][i % 3] for i in range(n)],
            "severity_value": np.arange(n) % 3 / 2.0,
            "speed_hz": 20.0 + np.arange(n),
            "load": np.linspace(0, 90, n),
            "mesh_hz": 20.0 * (20.0 + np.arange(n)),
            "condition": ["c0"] * n,
            "extra": np.arange(n),
        }
    )
    return SignalBatch(signals=signals.astype(np.float32), fs=fs, meta=meta, channels=list(channels))


def test_equals_decompose_then_feature_vector(signals, serial_emd):
    assert list(serial_emd.columns) == list(FEATURE_NAMES)
    for method, df in (("emd", serial_emd), ("wpt", extract_features(signals, method="wpt", progress=False))):
        expected = np.stack([feature_vector(decompose(x, method, n_components=4)) for x in signals])
        np.testing.assert_array_equal(df.to_numpy(), expected)
        assert np.all(np.isfinite(df.to_numpy()))


def test_processes_equal_serial_exactly(signals, serial_emd, serial_eemd, monkeypatch):
    for chunk_size in (None, 1, 5):
        par = extract_features(signals, method="emd", n_jobs=2, chunk_size=chunk_size, progress=False)
        pd.testing.assert_frame_equal(par, serial_emd, check_exact=True)
    par = extract_features(signals, random_state=7, n_jobs=2, chunk_size=2, **EEMD)
    pd.testing.assert_frame_equal(par, serial_eemd, check_exact=True)
    # the joblib (loky) path, used when forking is not safe
    monkeypatch.setattr(_extract, "_fork_is_safe", lambda: False)
    par = extract_features(signals, random_state=7, n_jobs=2, chunk_size=5, **EEMD)
    pd.testing.assert_frame_equal(par, serial_eemd, check_exact=True)


def test_fork_workers_read_inherited_signals_exactly(signals, serial_emd, tmp_path):
    """Workers slice the signals they inherit: a channel of float32 signals and a memmap give the serial features."""
    from gearpipe import _parallel

    two = np.stack([signals[::-1], signals], axis=1)  # (n, 2, n_times): channel 1 is the strided view
    batch = _batch(two, channels=("a", "b"))
    par = extract_features(batch, method="emd", channel="b", n_jobs=2, chunk_size=3, progress=False)
    ser = extract_features(batch, method="emd", channel="b", progress=False)
    pd.testing.assert_frame_equal(par, ser, check_exact=True)
    mm = np.lib.format.open_memmap(tmp_path / "x.npy", mode="w+", dtype=np.float64, shape=signals.shape)
    mm[:] = signals
    mm.flush()
    for n_jobs in (2, 3):
        par = extract_features(np.load(tmp_path / "x.npy", mmap_mode="r"), method="emd", n_jobs=n_jobs, progress=False)
        pd.testing.assert_frame_equal(par, serial_emd, check_exact=True)
    assert _parallel._INHERITED is None  # the parent keeps no reference to the signals
    with pytest.raises(RuntimeError, match="Nothing was inherited"):
        _parallel.inherited()


def _blas_threads():
    from threadpoolctl import threadpool_info

    return sorted({int(i["num_threads"]) for i in threadpool_info()})


def test_fork_pool_workers_run_one_blas_thread_and_the_parent_keeps_its_own():
    from threadpoolctl import threadpool_limits

    from gearpipe._parallel import start_fork_pool

    with threadpool_limits(2):  # a parent with more than one thread per library
        before = _blas_threads()
        pool = start_fork_pool(2)
        try:
            assert pool.submit(_blas_threads).result() == [1]
        finally:
            pool.shutdown()
        assert _blas_threads() == before


def test_local_cluster_equals_serial_exactly(signals, serial_eemd):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, processes=False, threads_per_worker=1, dashboard_address=None
    ) as cluster, distributed.Client(cluster) as client:
        par = extract_features(signals, random_state=7, client=client, chunk_size=3, **EEMD)
        pd.testing.assert_frame_equal(par, serial_eemd, check_exact=True)
        by_address = extract_features(signals, random_state=7, client=cluster.scheduler_address, **EEMD)
        pd.testing.assert_frame_equal(by_address, serial_eemd, check_exact=True)


def test_seeds(signals, serial_eemd):
    again = extract_features(signals, random_state=7, chunk_size=1, **EEMD)
    pd.testing.assert_frame_equal(again, serial_eemd, check_exact=True)
    other = extract_features(signals, random_state=8, **EEMD)
    assert not np.array_equal(other.to_numpy(), serial_eemd.to_numpy())
    # the seed of a signal depends on its position only: a prefix gives the same rows
    head = extract_features(signals[:5], random_state=7, **EEMD)
    np.testing.assert_array_equal(head.to_numpy(), serial_eemd.to_numpy()[:5])
    # None draws fresh entropy and records it, so the run can be repeated
    fresh = extract_features(signals[:3], random_state=None, **EEMD)
    entropy = fresh.attrs["features"]["random_state_entropy"]
    np.testing.assert_array_equal(
        extract_features(signals[:3], random_state=entropy, **EEMD).to_numpy(), fresh.to_numpy()
    )
    gen = np.random.default_rng(1)
    a = extract_features(signals[:2], random_state=gen, **EEMD)
    b = extract_features(signals[:2], random_state=gen, **EEMD)
    assert not np.array_equal(a.to_numpy(), b.to_numpy())  # the generator advanced
    assert _extract._signal_seed(7, 3) == _extract._signal_seed(7, 3) != _extract._signal_seed(7, 4)


def test_signal_batch_columns_and_metadata(signals, serial_emd):
    batch = _batch(signals)
    df = extract_features(batch, progress=False)
    meta_cols = [c for c in batch.meta.columns if c not in CONDITION_COLUMNS]
    assert list(df.columns) == [*FEATURE_NAMES, *CONDITION_COLUMNS, *meta_cols]
    for col in REQUIRED_META:
        pd.testing.assert_series_equal(df[col], batch.meta[col], check_names=False)
    # float32 on disk is decomposed in float64
    expected = extract_features(signals.astype(np.float32).astype(np.float64), progress=False)
    pd.testing.assert_frame_equal(df[list(FEATURE_NAMES)], expected, check_exact=True)
    cfg = df.attrs["features"]
    assert cfg["method"] == "emd" and cfg["n_components"] == 4 and cfg["channel"] == "acc"
    assert cfg["decomposition"]["emd_config"]  # the fixed EMD configuration is recorded


def test_fs_is_not_needed(signals):
    batch = _batch(signals[:2], fs=None)
    assert batch.fs is None
    assert extract_features(batch, method="wpt", progress=False).shape[0] == 2


def test_multichannel(signals):
    stacked = np.stack([signals[:4], 2 * signals[:4]], axis=1)  # (4, 2, n_times)
    batch = _batch(stacked, channels=("a1", "a2"))
    by_name = extract_features(batch, method="wpt", channel="a2", progress=False)
    by_index = extract_features(batch, method="wpt", channel=1, progress=False)
    pd.testing.assert_frame_equal(by_name, by_index)
    pd.testing.assert_frame_equal(extract_features(batch, method="wpt", channel="1", progress=False), by_index)
    expected = extract_features(2 * signals[:4].astype(np.float32).astype(np.float64), method="wpt", progress=False)
    np.testing.assert_array_equal(by_name[list(FEATURE_NAMES)].to_numpy(), expected.to_numpy())
    assert by_name.attrs["features"]["channel"] == "a2"
    with pytest.raises(ParameterError, match=r"2 channels \['a1', 'a2'\].*channel="):
        extract_features(batch, method="wpt", progress=False)
    with pytest.raises(ParameterError, match="'channel'.*'a1' and 'a2'.*'a3'"):
        extract_features(batch, method="wpt", channel="a3", progress=False)
    with pytest.raises(ParameterError, match=r"0\.\.1"):
        extract_features(batch, method="wpt", channel=5, progress=False)
    arr = extract_features(stacked.astype(np.float32), method="wpt", channel=1, progress=False)
    np.testing.assert_array_equal(arr.to_numpy(), by_index[list(FEATURE_NAMES)].to_numpy())


def test_bad_input(signals):
    bad = signals[:4].copy()
    bad[2, 17] = np.nan
    with pytest.raises(ParameterError, match="Signal 2 holds a non-finite value .*nan.* at sample 17"):
        extract_features(bad, progress=False)
    batch = _batch(np.where(np.isnan(bad), np.inf, bad))
    with pytest.raises(ParameterError, match="Signal 2 \\(signal_id 's002'\\) holds a non-finite value"):
        extract_features(batch, progress=False)
    with pytest.raises(ParameterError, match="too short: 8 samples, at least 16 needed.*'emd'"):
        extract_features(np.ones((2, 8)), progress=False)
    with pytest.raises(ParameterError, match="'method'.*but got 'emdd'.*Did you mean 'emd'"):
        extract_features(signals, method="emdd", progress=False)
    with pytest.raises(ParameterError, match="'n_components' must be at least 2"):
        extract_features(signals, n_components=1, progress=False)
    with pytest.raises(ParameterError, match="power of two"):
        extract_features(signals, method="wpt", n_components=3, progress=False)
    with pytest.raises(ParameterError, match="unexpected option 'trails'.*Did you mean 'trials'"):
        extract_features(signals, method="eemd", decompose_options={"trails": 3}, progress=False)
    with pytest.raises(ParameterError, match="must not set \\['random_state'\\]"):
        extract_features(signals, decompose_options={"random_state": 3}, progress=False)
    with pytest.raises(ParameterError, match="'n_jobs' must not be 0"):
        extract_features(signals, n_jobs=0, progress=False)
    with pytest.raises(TypeError, match="DataFrame"):
        extract_features(pd.DataFrame(signals), progress=False)
    with pytest.raises(ParameterError, match=r"shape \(n_signals, n_times\).*got shape \(256,\)"):
        extract_features(signals[0], progress=False)
    with pytest.raises(TypeError, match="random_state"):
        extract_features(signals, random_state="seed", progress=False)


def test_worker_errors_name_the_signal(signals, monkeypatch):
    def failing(x, method, **kw):
        if np.array_equal(x, signals[3]):
            raise ParameterError("cannot sift this one")
        return decompose(x, method, **kw)

    monkeypatch.setattr(gearpipe.decompose, "decompose", failing)
    with pytest.raises(ParameterError, match="^signal 3: cannot sift this one"):
        extract_features(signals[:5], progress=False)

    monkeypatch.setattr(gearpipe.decompose, "decompose", lambda x, method, **kw: np.zeros((3, x.shape[-1])))
    with pytest.raises(FeatureExtractionError, match=r"signal 0: .*returned shape \(3, 256\), expected \(4, 256\)"):
        extract_features(signals[:2], progress=False)


def test_progress_bar(signals, capsys):
    extract_features(signals[:3], method="wpt", progress=True)
    assert "features (wpt)" in capsys.readouterr().err
    extract_features(signals[:3], method="wpt", progress=False)
    assert capsys.readouterr().err == ""


@pytest.mark.filterwarnings("ignore::gearpipe.features.OutOfRangeWarning")
def test_feature_extractor_in_pipeline():
    X, y = _signals(16, seed=1)
    pipe = Pipeline(
        [("features", FeatureExtractor(method="wpt")), ("scale", UnitRangeScaler()), ("clf", LogisticRegression())]
    )
    pipe.fit(X[:12], y[:12])
    assert pipe.predict(X[12:]).shape == (4,)
    assert pipe.score(X, y) > 0.9  # impacts are easy to see in kurtosis and crest factor
    np.testing.assert_array_equal(
        pipe.named_steps["features"].transform(X), extract_features(X, method="wpt", progress=False).to_numpy()
    )
    assert list(pipe[:-1].get_feature_names_out()) == list(FEATURE_NAMES)
    est = clone(FeatureExtractor(method="eemd", n_components=4, random_state=3, decompose_options={"trials": 2}))
    assert est.get_params()["random_state"] == 3
    out = est.set_output(transform="pandas").fit_transform(X[:2])
    assert list(out.columns) == list(FEATURE_NAMES)
    np.testing.assert_array_equal(
        out.to_numpy(), extract_features(X[:2], random_state=3, **{**EEMD, "decompose_options": {"trials": 2}}).to_numpy()
    )


def test_feature_extractor_errors():
    X, _ = _signals(4)
    est = FeatureExtractor(method="wpt").fit(X)
    with pytest.raises(ValueError, match="features"):
        est.transform(X[:, :128])
    with pytest.raises(ParameterError, match="Did you mean 'lmd'"):
        FeatureExtractor(method="lmdd").fit(X)
    with pytest.raises(ValueError, match="n_components"):
        FeatureExtractor(n_components=1).fit(X)
    bad = X.copy()
    bad[1, 4] = np.inf
    with pytest.raises(ParameterError, match="Signal 1 holds a non-finite value"):
        est.transform(bad)
