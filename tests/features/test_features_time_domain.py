"""Time-domain parameters against their closed forms on known signals."""
import doctest

import numpy as np
import pytest
from scipy.special import gamma

import gearpipe.features._extract
import gearpipe.features._scaling
import gearpipe.features._spectral
import gearpipe.features._time_domain
import gearpipe.features._vector
from gearpipe._validation import ParameterError
from gearpipe.features import (
    TIME_DOMAIN_NAMES,
    clearance_factor,
    crest_factor,
    impulse_factor,
    kurtosis,
    mean_abs,
    mean_value,
    peak,
    peak_to_peak,
    rms,
    shape_factor,
    skewness,
    sqrt_amplitude,
    standard_deviation,
    time_domain_features,
)

FUNCTIONS = dict(
    zip(
        TIME_DOMAIN_NAMES,
        (
            mean_value, standard_deviation, rms, sqrt_amplitude, mean_abs, peak, peak_to_peak,
            skewness, kurtosis, crest_factor, clearance_factor, shape_factor, impulse_factor,
        ),
    )
)
A = 2.5


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(20240611)


@pytest.fixture(scope="module")
def cosine():
    # 4 whole periods of 2048 samples, sampled at the crest (n = 0).
    n = np.arange(8192)
    return A * np.cos(2 * np.pi * 4 * n / n.size)


@pytest.fixture(scope="module")
def square():
    return A * np.where(np.arange(1000) % 100 < 50, 1.0, -1.0)


def test_names():
    assert len(TIME_DOMAIN_NAMES) == 13 and len(set(TIME_DOMAIN_NAMES)) == 13


def test_sine_closed_forms(cosine):
    # mean of sqrt|cos| over a period: (2/pi) * sqrt(pi) Gamma(3/4) / (2 Gamma(5/4))
    msqrt = np.sqrt(np.pi) * gamma(0.75) / (np.pi * gamma(1.25))
    expected = {
        "mean": 0.0,
        "std": A / np.sqrt(2),
        "rms": A / np.sqrt(2),
        "sqrt_amplitude": A * msqrt**2,
        "mean_abs": 2 * A / np.pi,
        "peak": A,
        "peak_to_peak": 2 * A,
        "skewness": 0.0,
        "kurtosis": 1.5,
        "crest_factor": np.sqrt(2),
        "clearance_factor": 1 / msqrt**2,
        "shape_factor": np.pi / (2 * np.sqrt(2)),
        "impulse_factor": np.pi / 2,
    }
    # sqrt|cos| has square-root cusps at the zeros: its sampled mean converges slowly.
    rel = {"sqrt_amplitude": 2e-4, "clearance_factor": 2e-4}
    for name, value in expected.items():
        got = float(FUNCTIONS[name](cosine))
        assert got == pytest.approx(value, rel=rel.get(name, 1e-6), abs=1e-12), name


def test_square_wave(square):
    assert float(sqrt_amplitude(square)) == pytest.approx(A, rel=1e-12)
    for f in (crest_factor, clearance_factor, shape_factor, impulse_factor, kurtosis):
        assert float(f(square)) == pytest.approx(1.0, rel=1e-12), f.__name__
    assert float(skewness(square)) == pytest.approx(0.0, abs=1e-12)


def test_gaussian_moments(rng):
    x = rng.standard_normal(200_000)
    assert float(kurtosis(x)) == pytest.approx(3.0, abs=0.05)
    assert float(skewness(x)) == pytest.approx(0.0, abs=0.02)
    assert float(crest_factor(x)) > 3


def test_skewness_sign(rng):
    x = rng.exponential(size=20_000)
    assert float(skewness(x)) == pytest.approx(2.0, rel=0.1)
    assert float(skewness(-x)) == pytest.approx(-2.0, rel=0.1)


def test_all_in_one_equals_single_functions(rng):
    x = rng.standard_normal((3, 4, 300))
    allf = time_domain_features(x)
    assert allf.shape == (3, 4, 13)
    for k, name in enumerate(TIME_DOMAIN_NAMES):
        np.testing.assert_array_equal(allf[..., k], FUNCTIONS[name](x))


def test_batched_equals_per_signal(rng):
    x = rng.standard_normal((5, 3, 257)) * rng.uniform(0.1, 10, (5, 3, 1))
    batched = time_domain_features(x)
    for i in range(5):
        for j in range(3):
            np.testing.assert_array_equal(batched[i, j], time_domain_features(x[i, j]))


def test_axis(rng):
    x = rng.standard_normal((6, 200))
    np.testing.assert_array_equal(time_domain_features(x.T, axis=0), time_domain_features(x))
    np.testing.assert_array_equal(kurtosis(x.T, axis=0), kurtosis(x))


def test_dtypes_and_readonly(rng):
    x = rng.standard_normal((2, 128))
    assert time_domain_features(x.astype(np.float32)).dtype == np.float32
    assert rms(np.arange(10)).dtype == np.float64
    assert isinstance(rms(np.arange(10)), np.floating)  # a scalar for 1-D input
    ro = x.copy()
    ro.flags.writeable = False
    np.testing.assert_array_equal(time_domain_features(ro), time_domain_features(x))


def test_scale_invariance_and_extremes(rng):
    x = rng.standard_normal(512)
    for scale in (1e-200, 1e200):
        ratios = time_domain_features(x * scale)[7:]
        np.testing.assert_allclose(ratios, time_domain_features(x)[7:], rtol=1e-12)
        assert np.all(np.isfinite(time_domain_features(x * scale)))


def test_constant_and_zero_signals_are_finite():
    const = time_domain_features(np.full(100, 0.1))
    zero = time_domain_features(np.zeros(100))
    for f in (const, zero):
        assert np.all(np.isfinite(f))
    named = dict(zip(TIME_DOMAIN_NAMES, const))
    assert named["skewness"] == 0.0 and named["kurtosis"] == 3.0
    assert named["crest_factor"] == pytest.approx(1.0) and named["shape_factor"] == pytest.approx(1.0)
    assert named["std"] == pytest.approx(0.0, abs=1e-15)
    named = dict(zip(TIME_DOMAIN_NAMES, zero))
    assert named["kurtosis"] == 3.0 and named["skewness"] == 0.0
    for k in ("crest_factor", "clearance_factor", "shape_factor", "impulse_factor"):
        assert named[k] == 1.0
    for k in ("mean", "std", "rms", "sqrt_amplitude", "mean_abs", "peak", "peak_to_peak"):
        assert named[k] == 0.0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_raises(bad):
    x = np.ones(50)
    x[7] = bad
    with pytest.raises(ParameterError, match=r"non-finite.*\(7,\)"):
        kurtosis(x)
    with pytest.raises(ParameterError, match="non-finite"):
        time_domain_features(x)


def test_bad_shapes_and_types():
    with pytest.raises(ParameterError, match="too short: 1 samples"):
        rms([1.0])
    with pytest.raises(ParameterError, match="scalar"):
        rms(3.0)
    with pytest.raises(TypeError, match="numeric"):
        rms(["a", "b"])


@pytest.mark.parametrize(
    "module",
    [
        gearpipe.features._time_domain,
        gearpipe.features._spectral,
        gearpipe.features._vector,
        gearpipe.features._scaling,
        gearpipe.features._extract,
    ],
)
def test_doctests(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0
