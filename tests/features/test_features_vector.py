"""The 20-value feature vector on synthetic component arrays."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.features import (
    FEATURE_NAMES,
    N_FEATURES,
    component_energy,
    energy_entropy,
    envelope_entropy,
    feature_vector,
    spectral_entropy,
    time_domain_features,
)


@pytest.fixture(scope="module")
def components():
    rng = np.random.default_rng(3)
    t = np.arange(512) / 512
    c1 = 0.3 * rng.standard_normal((6, 512))
    c2 = np.sin(2 * np.pi * 40 * t) * rng.uniform(0.5, 2, (6, 1))
    c3 = np.sin(2 * np.pi * 5 * t) * rng.uniform(0.5, 2, (6, 1))
    c4 = np.full((6, 512), 0.1)
    return np.stack([c1, c2, c3, c4])


def test_names():
    assert len(FEATURE_NAMES) == N_FEATURES == 20
    assert len(set(FEATURE_NAMES)) == 20
    for name in ("c1_rms", "c1_kurtosis", "c1_spectral_entropy", "c2_envelope_entropy", "c1_energy",
                 "c2_energy", "energy_entropy"):
        assert name in FEATURE_NAMES
    assert sum(n.startswith("c1_") for n in FEATURE_NAMES) == 16
    assert sum(n.startswith("c2_") for n in FEATURE_NAMES) == 3


def test_columns_are_the_documented_features(components):
    f = feature_vector(components)
    assert f.shape == (6, 20)
    col = {n: f[:, k] for k, n in enumerate(FEATURE_NAMES)}
    np.testing.assert_array_equal(f[:, :13], time_domain_features(components[0]))
    np.testing.assert_array_equal(col["c1_spectral_entropy"], spectral_entropy(components[0]))
    np.testing.assert_array_equal(col["c2_envelope_entropy"], envelope_entropy(components[1]))
    np.testing.assert_array_equal(col["c1_energy"], component_energy(components[0]))
    np.testing.assert_array_equal(col["c2_energy"], component_energy(components[1]))
    np.testing.assert_array_equal(col["energy_entropy"], energy_entropy(components))
    assert np.all(col["c1_spectral_entropy"] > 0.9)  # noise
    assert np.all(col["c2_spectral_entropy"] < 0.25)  # tone


def test_batched_equals_per_signal(components):
    batched = feature_vector(components)
    for i in range(components.shape[1]):
        np.testing.assert_array_equal(batched[i], feature_vector(components[:, i]))
    deeper = feature_vector(components.reshape(4, 2, 3, 512))
    np.testing.assert_array_equal(deeper.reshape(6, 20), batched)


def test_dtype_preserved(components):
    assert feature_vector(components.astype(np.float32)).dtype == np.float32
    assert feature_vector(components).dtype == np.float64


def test_degenerate_components_are_finite():
    zeros = np.zeros((4, 64))
    f = feature_vector(zeros)
    assert np.all(np.isfinite(f))
    const = np.ones((3, 2, 64))
    assert np.all(np.isfinite(feature_vector(const)))


def test_errors():
    with pytest.raises(ParameterError, match="at least 2 components"):
        feature_vector(np.ones((1, 64)))
    with pytest.raises(ParameterError, match="too short: 3 samples"):
        feature_vector(np.ones((4, 3)))
    bad = np.ones((4, 64))
    bad[1, 5] = np.inf
    with pytest.raises(ParameterError, match=r"non-finite.*\(1, 5\)"):
        feature_vector(bad)
