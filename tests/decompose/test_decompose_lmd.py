"""Tests of the local mean decomposition (gearpipe.decompose.lmd)."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.decompose import decompose, lmd
from gearpipe.decompose._lmd import _extrema

FS = 1024.0
N = 1024


@pytest.fixture(scope="module")
def t():
    return np.arange(N) / FS


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(5)


@pytest.fixture(scope="module")
def amfm(t):
    """AM-FM carrier at 100 Hz over a 20 Hz tone: (x, high, low, true envelope)."""
    env = 1 + 0.5 * np.cos(2 * np.pi * 5 * t)
    high = env * np.cos(2 * np.pi * 100 * t + 0.5 * np.sin(2 * np.pi * 10 * t))
    low = 0.8 * np.cos(2 * np.pi * 20 * t)
    return high + low, high, low, env


def _check_pf_structure(res, x):
    np.testing.assert_allclose(res.pfs.sum(axis=0) + res.residue, x, rtol=0,
                               atol=1e-12 * np.max(np.abs(x)))
    np.testing.assert_array_equal(res.envelopes * res.fm, res.pfs)
    assert np.all(res.envelopes >= 0)
    assert np.all(np.abs(res.fm) <= 1 + 1e-6)
    assert np.all(np.isfinite(res.pfs))


def test_amfm_recovers_components(amfm):
    x, high, low, _ = amfm
    res = lmd(x, max_pfs=3)
    _check_pf_structure(res, x)
    assert np.corrcoef(res.pfs[0], high)[0, 1] > 0.9
    assert np.corrcoef(res.pfs[1], low)[0, 1] > 0.9


def test_envelope_and_fm_of_am_tone(t):
    """A pure AM tone: PF 1 envelope follows the true one, also at the ends (mirroring)."""
    env = 1 + 0.5 * np.cos(2 * np.pi * 3 * t + 0.4)
    carrier = np.sin(2 * np.pi * 60 * t + 0.3)
    res = lmd(env * carrier, max_pfs=2)
    _check_pf_structure(res, env * carrier)
    assert np.max(np.abs(res.envelopes[0] - env)) < 0.1
    assert np.corrcoef(res.fm[0], carrier)[0, 1] > 0.99


def test_full_decomposition_of_noise(rng):
    x = rng.standard_normal(N)
    res = lmd(x)
    assert res.pfs.shape[0] == int(res.n_pfs) >= 3
    _check_pf_structure(res, x)


def test_plateaus(t):
    """Flat extrema (quantised and clipped signals) count once and reconstruct."""
    s = np.sin(2 * np.pi * 20 * t)
    quantised = np.round(4 * s) / 4
    res = lmd(quantised, max_pfs=3)
    _check_pf_structure(res, quantised)
    assert np.corrcoef(res.pfs[0], s)[0, 1] > 0.99
    clipped = np.clip(s, -0.7, 0.7)
    res = lmd(clipped, max_pfs=3)
    _check_pf_structure(res, clipped)
    assert np.corrcoef(res.pfs[0], clipped)[0, 1] > 0.99


def test_extrema_plateau_midpoints():
    y = np.array([0, 1, 2, 2, 2, 1, 0, 0, 1, 3, 3, 2.0])
    pos, val = _extrema(y)
    np.testing.assert_array_equal(pos, [3, 6, 9])
    np.testing.assert_array_equal(val, [2, 0, 3])
    pos, _ = _extrema(np.ones(20))
    assert pos.size == 0


def test_monotonic_and_constant_have_no_pf(t):
    for x in (t ** 2, np.full(N, -2.0)):
        res = lmd(x)
        assert res.pfs.shape == (0, N) and int(res.n_pfs) == 0
        np.testing.assert_array_equal(res.residue, x)


def test_max_pfs(amfm):
    x = amfm[0]
    assert lmd(x, max_pfs=0).pfs.shape == (0, N)
    one, three = lmd(x, max_pfs=1), lmd(x, max_pfs=3)
    np.testing.assert_array_equal(one.pfs[0], three.pfs[0])


def test_batch_pads_and_matches(amfm, t, rng):
    x = np.stack([amfm[0], np.sin(2 * np.pi * 32 * t), rng.standard_normal(N)])
    res = lmd(x, max_pfs=4)
    assert res.pfs.shape == (4, 3, N)
    assert res.n_pfs.tolist() == [4, 1, 4]
    _check_pf_structure(res, x)
    for j in range(3):
        single = lmd(x[j], max_pfs=4)
        k = int(single.n_pfs)
        np.testing.assert_array_equal(res.pfs[:k, j], single.pfs)
        np.testing.assert_array_equal(res.pfs[k:, j], 0.0)
        np.testing.assert_array_equal(res.residue[j], single.residue)


def test_decompose_lmd_uses_pfs(amfm):
    x = amfm[0]
    comps = decompose(x, "lmd", n_components=3)
    res = lmd(x, max_pfs=2)
    np.testing.assert_array_equal(comps[:2], res.pfs)
    np.testing.assert_allclose(comps[2], res.residue, atol=1e-12)


def test_options_and_errors(amfm):
    x = amfm[0]
    loose = decompose(x, "lmd", max_iter=1)
    assert loose.shape == (4, N)
    with pytest.raises(ParameterError, match="'max_iter' must be at least 1"):
        lmd(x, max_iter=0)
    with pytest.raises(ParameterError, match="'tol' must lie in"):
        lmd(x, tol=0.0)
    with pytest.raises(ParameterError, match="method='lmd' needs at least 16 samples.*got 8"):
        lmd(np.arange(8.0))
    with pytest.raises(ParameterError, match="non-finite"):
        lmd(np.full(32, np.nan))
