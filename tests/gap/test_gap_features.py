"""Order-domain gap features: known lines, level independence, fs-free recordings."""
import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import ParameterError
from gearpipe.gap import gap_bands, gap_features, order_spectra
from gearpipe.io import SignalBatch

FS, SPEED, Z1 = 12800.0, 25.0, 20  # 512 samples per revolution


def _batch(x, *, fs=FS, **columns):
    x = np.atleast_2d(x)
    n = len(x)
    meta = pd.DataFrame({"signal_id": [f"s{i}" for i in range(n)], "recording_id": [f"s{i}" for i in range(n)],
                         "fault_type": "healthy", "severity": 0, "severity_value": 0.0, "speed_hz": SPEED,
                         "load": 10.0, "mesh_hz": SPEED * Z1, "condition": "c"}, index=range(n))
    for k, v in columns.items():
        meta[k] = v
    return SignalBatch(signals=x, fs=fs, meta=meta)


def _modulated(depth, n=16384, noise=0.0, seed=0):
    t = np.arange(n) / FS
    theta = 2 * np.pi * SPEED * t
    x = (1 + depth * np.cos(theta)) * np.cos(Z1 * theta)
    return x + noise * np.random.default_rng(seed).standard_normal(n)


def test_mesh_line_and_sideband_depth():
    F = gap_features(_batch(np.stack([_modulated(0.2), _modulated(0.05)])), samples_per_rev=256)
    # AM of depth m: two sidebands of amplitude m/2 each, power m**2/2 relative to the mesh line
    assert F["mesh1_sb1"].to_numpy() == pytest.approx(10 * np.log10(np.array([0.2, 0.05]) ** 2 / 2), abs=0.3)
    assert F["mesh1"].to_numpy() == pytest.approx(10 * np.log10(1 / (1 + np.array([0.2, 0.05]) ** 2 / 2)), abs=0.1)
    assert (F["mesh1_sb2"] < -60).all() and (F["mesh2"] < -60).all()
    assert F["env_shaft1"].iloc[0] > F["env_shaft1"].iloc[1] + 10  # the envelope carries the modulation


def test_features_do_not_depend_on_level():
    x = _modulated(0.1, noise=0.05)
    a = gap_features(_batch(x))
    b = gap_features(_batch(1000.0 * x))
    pd.testing.assert_frame_equal(a, b, rtol=1e-6, atol=1e-8)


def test_noise_raises_the_floor():
    clean = gap_features(_batch(_modulated(0.1, noise=0.001)))
    noisy = gap_features(_batch(_modulated(0.1, noise=0.3)))
    floors = [c for c in clean.columns if c.startswith("floor")]
    assert (noisy[floors].to_numpy() > clean[floors].to_numpy() + 10).all()


def test_unknown_fs_with_samples_per_rev_matches_known_fs():
    x = _modulated(0.2, noise=0.01)
    known = gap_features(_batch(x))
    unknown = gap_features(_batch(x, fs=None, samples_per_rev=FS / SPEED, z1=Z1, speed_hz=np.nan))
    pd.testing.assert_frame_equal(known, unknown)


def test_shared_order_axis_with_n_revs():
    short, long_ = _batch(_modulated(0.1, n=8192)), _batch(_modulated(0.1, n=16384))
    a, oa = order_spectra(short, samples_per_rev=256, n_revs=10)
    b, ob = order_spectra(long_, samples_per_rev=256, n_revs=10)
    np.testing.assert_array_equal(oa, ob)
    assert a.shape == b.shape


def test_bands_cover_the_floor_without_overlap():
    bands = gap_bands(20, top=102.4)
    assert bands["mesh1"] == (19.5, 20.5)
    assert bands["mesh1_sb1"] == [(18.5, 19.5), (20.5, 21.5)]
    floor = [iv for k, v in bands.items() if k.startswith("floor") for iv in v]
    for lo, hi in floor:
        for k in ("mesh1", "mesh2", "mesh3"):
            m_lo, m_hi = bands[k]
            assert hi <= m_lo or lo >= m_hi


def test_errors():
    x = _modulated(0.1)
    with pytest.raises(ParameterError, match="samples per revolution"):
        gap_features(_batch(x, fs=None))
    with pytest.raises(ParameterError, match="mesh order"):
        gap_features(_batch(x, mesh_hz=np.nan))
    with pytest.raises(ParameterError, match="too short"):
        gap_features(_batch(x[:1000]))
    with pytest.raises(ParameterError, match="above the highest"):
        gap_features(_batch(x), z1=40, samples_per_rev=256)
    holed = np.stack([x, x])
    holed[1, 500] = np.nan
    with pytest.raises(ParameterError, match="'s1' holds non-finite values"):
        gap_features(_batch(holed))
    with pytest.raises(ParameterError, match="'s1' holds non-finite values"):
        order_spectra(_batch(holed))
