"""The plain baseline's features: seven statistics of the raw window.

Closed forms on a sine and on Gaussian noise, agreement with the
``gearpipe.features`` functions they reuse, the transformer's contracts, and
the baseline itself on the GFD recordings (skipped when the data are absent;
found through GEARPIPE_DATA, by default ``../shared/data`` next to the
repository).
"""
import os
import pickle
from pathlib import Path

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.estimator_checks import parametrize_with_checks

from gearpipe import features
from gearpipe._validation import ParameterError
from gearpipe.models._raw_stats import RAW_STAT_NAMES, RawStatsTransformer, raw_window_statistics

DATA = Path(os.environ.get("GEARPIPE_DATA", Path(__file__).resolve().parents[2].parent / "shared" / "data"))
GFD = DATA / "gfd"
_GFD_FILES = [f"{k}30hz{load}.csv.gz" for k in "hb" for load in range(0, 100, 10)]
needs_gfd = pytest.mark.skipif(
    not all((GFD / f).is_file() for f in _GFD_FILES),
    reason=f"GFD recordings (h30hz0..90, b30hz0..90) not found at {GFD} "
           "(set GEARPIPE_DATA to the folder that holds gfd/)",
)

A = 2.5  # sine amplitude
N = 1024
PERIODS = 8


@pytest.fixture
def rng():
    return np.random.default_rng(11)


@pytest.fixture(scope="module")
def sine():
    """A sine of amplitude A over whole periods, sampled at its crests (N / PERIODS divisible by 4)."""
    t = np.arange(N) / N
    return A * np.sin(2 * np.pi * PERIODS * t)


def _stat(values, name):
    return values[..., RAW_STAT_NAMES.index(name)]


def test_names():
    assert RAW_STAT_NAMES == ("std", "rms", "kurtosis", "skewness", "crest_factor", "peak_to_peak", "mean_abs")


def test_sine_closed_forms(sine):
    s = raw_window_statistics(sine)
    assert s.shape == (7,)
    np.testing.assert_allclose(_stat(s, "crest_factor"), np.sqrt(2), rtol=1e-12)
    np.testing.assert_allclose(_stat(s, "kurtosis"), 1.5, rtol=1e-12)
    np.testing.assert_allclose(_stat(s, "skewness"), 0.0, atol=1e-12)
    np.testing.assert_allclose(_stat(s, "rms"), A / np.sqrt(2), rtol=1e-12)
    np.testing.assert_allclose(_stat(s, "std"), A / np.sqrt(2), rtol=1e-12)  # zero mean
    np.testing.assert_allclose(_stat(s, "peak_to_peak"), 2 * A, rtol=1e-12)
    # sampled with P points per period, mean |A sin| = A (2 / P) cot(pi / P) (2A / pi as P -> inf)
    P = N // PERIODS
    np.testing.assert_allclose(_stat(s, "mean_abs"), A * 2 / P / np.tan(np.pi / P), rtol=1e-12)
    np.testing.assert_allclose(_stat(s, "mean_abs"), 2 * A / np.pi, rtol=3e-4)


def test_gaussian_noise(rng):
    x = rng.standard_normal((20, 20000))
    s = raw_window_statistics(x)
    np.testing.assert_allclose(_stat(s, "kurtosis").mean(), 3.0, atol=0.05)
    np.testing.assert_allclose(_stat(s, "skewness").mean(), 0.0, atol=0.02)
    np.testing.assert_allclose(_stat(s, "mean_abs").mean(), np.sqrt(2 / np.pi), rtol=0.01)


def test_equals_the_feature_functions(rng):
    """The statistics are those of gearpipe.features, not a second implementation."""
    x = rng.standard_normal((3, 5, 300)) * 4 + 1
    s = raw_window_statistics(x)
    funcs = {
        "std": features.standard_deviation,
        "rms": features.rms,
        "kurtosis": features.kurtosis,
        "skewness": features.skewness,
        "crest_factor": features.crest_factor,
        "peak_to_peak": features.peak_to_peak,
        "mean_abs": features.mean_abs,
    }
    for name, f in funcs.items():
        np.testing.assert_allclose(_stat(s, name), f(x), rtol=1e-12, err_msg=name)


def test_batch_axis_and_dtype(rng):
    x = rng.standard_normal((4, 3, 256))
    s = raw_window_statistics(x)
    assert s.shape == (4, 3, 7)
    np.testing.assert_allclose(s[2, 1], raw_window_statistics(x[2, 1]))
    np.testing.assert_allclose(raw_window_statistics(np.moveaxis(x, -1, 0), axis=0), s)
    assert raw_window_statistics(x.astype(np.float32)).dtype == np.float32
    assert raw_window_statistics(np.arange(10)).dtype == np.float64
    ro = x.copy()
    ro.flags.writeable = False
    np.testing.assert_array_equal(raw_window_statistics(ro), s)


def test_errors():
    x = np.ones((2, 64))
    x[1, 7] = np.nan
    with pytest.raises(ParameterError, match="non-finite"):
        raw_window_statistics(x)
    with pytest.raises(ParameterError, match="too short"):
        raw_window_statistics(np.ones((3, 1)))
    with pytest.raises(TypeError, match="numeric"):
        raw_window_statistics(np.array(["a", "b"]))


# ------------------------------------------------------------------ transformer


@parametrize_with_checks([RawStatsTransformer()])
def test_sklearn_compatible(estimator, check):
    check(estimator)


def test_transformer_matches_function(rng):
    X = rng.standard_normal((6, 128))
    t = RawStatsTransformer()
    np.testing.assert_array_equal(t.fit_transform(X), raw_window_statistics(X))
    assert t.n_features_in_ == 128
    assert list(t.get_feature_names_out()) == list(RAW_STAT_NAMES)
    assert clone(t).get_params() == {}
    t2 = pickle.loads(pickle.dumps(t))
    np.testing.assert_array_equal(t2.transform(X), t.transform(X))


def test_transformer_errors(rng):
    t = RawStatsTransformer().fit(rng.standard_normal((4, 128)))
    with pytest.raises(ValueError, match="128 features"):
        t.transform(rng.standard_normal((4, 64)))
    bad = rng.standard_normal((4, 128))
    bad[2, 3] = np.inf
    with pytest.raises(ParameterError, match=r"non-finite.*\(2, 3\)"):
        t.transform(bad)
    with pytest.raises(ValueError, match="2D array"):
        t.transform(bad[0])


# ------------------------------------------------------------------ the baseline on GFD


@pytest.fixture(scope="module")
def gfd_windows():
    from gearpipe.io import read_gfd

    batch = read_gfd(GFD, fs=None, channels=("a1",), window=1024, hop=1024)
    return np.asarray(batch.signals), batch.meta


@needs_gfd
def test_baseline_on_gfd_cross_load(gfd_windows, record_property):
    """Logistic regression on the 7 statistics, train loads 0-40 %, test 50-90 %, split by recording."""
    from gearpipe.io import split_by_condition

    X, meta = gfd_windows
    y = meta["severity"].to_numpy()
    train, test = split_by_condition(meta, [50, 60, 70, 80, 90], column="load")
    rec = meta["recording_id"].to_numpy()
    assert set(rec[train]).isdisjoint(rec[test])
    assert set(meta["load"].to_numpy()[train]) == {0, 10, 20, 30, 40}
    clf = make_pipeline(RawStatsTransformer(), StandardScaler(), LogisticRegression(max_iter=1000))
    clf.fit(X[train], y[train])
    acc = clf.score(X[test], y[test])
    record_property("gfd_a1_raw_stats_logreg_accuracy_0-40_to_50-90", acc)
    print(f"GFD a1, 1024-sample windows, raw stats + logistic regression, 0-40 -> 50-90: accuracy {acc:.4f}")
    assert acc > 0.7  # chance is 0.5; about 0.85 is expected
