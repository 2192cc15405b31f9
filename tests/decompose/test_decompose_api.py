"""Contract tests of gearpipe.decompose.decompose and the per-method functions."""
import numpy as np
import pytest
import pywt

from gearpipe._validation import ParameterError
from gearpipe.decompose import (
    EMD_CONFIG,
    METHODS,
    ceemdan,
    decompose,
    decomposition_config,
    eemd,
    emd,
    min_length,
    wavelet_packet,
)
from gearpipe.decompose._wpt import freq_order_paths

FS = 1024.0
N = 512
FAST = {"eemd": {"trials": 5}, "ceemdan": {"trials": 5}}


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(20240611)


@pytest.fixture(scope="module")
def t():
    return np.arange(N) / FS


@pytest.fixture(scope="module")
def signal(t, rng):
    """Two tones, a slow trend and a little noise: several IMFs."""
    return (np.sin(2 * np.pi * 150 * t) + 0.6 * np.sin(2 * np.pi * 23 * t)
            + 0.3 * t + 0.05 * rng.standard_normal(t.size))


@pytest.fixture(scope="module")
def batch(t, rng):
    """Shape (2, 2, N): a batch with two leading axes."""
    tones = [np.sin(2 * np.pi * f * t + p) for f, p in [(90, 0), (130, 1), (170, 2), (60, 3)]]
    return np.reshape(tones, (2, 2, N)) + 0.1 * rng.standard_normal((2, 2, N))


def _rel_err(comps, x):
    return np.max(np.abs(comps.sum(axis=0) - x)) / np.max(np.abs(x))


# ------------------------------------------------------------------ reconstruction & count
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("k", [1, 2, 4, 8])
def test_fixed_count_and_exact_sum(method, k, signal):
    comps = decompose(signal, method, n_components=k, random_state=0, **FAST.get(method, {}))
    assert comps.shape == (k, N)
    assert comps.dtype == np.float64
    assert _rel_err(comps, signal) < 1e-10


@pytest.mark.parametrize("method", ["emd", "lmd"])
def test_pure_sine_zero_fills_before_residue(method, t):
    """A pure sine has one IMF: components 2..5 are zero, 6 holds the residue."""
    x = np.sin(2 * np.pi * 32 * t)  # whole periods, extrema on samples: exactly one IMF
    comps = decompose(x, method, n_components=6)
    assert np.corrcoef(comps[0], x)[0, 1] > 0.99
    assert np.all(comps[1:5] == 0.0)
    np.testing.assert_allclose(comps[5], x - comps[0], atol=1e-12)
    assert np.max(np.abs(comps[5])) < 0.2 * np.max(np.abs(x))


def test_emd_rule_keeps_first_imfs(signal):
    """Components 1..K-1 equal the first IMFs of a longer decomposition."""
    c3 = emd(signal, n_components=3)
    c6 = emd(signal, n_components=6)
    np.testing.assert_allclose(c3[:2], c6[:2], atol=1e-12)
    np.testing.assert_allclose(c3[2], c6[2:].sum(axis=0), atol=1e-12)


def test_emd_equals_direct_pyemd(signal):
    """Components 1..K-1 are PyEMD's first IMFs with EMD_CONFIG on the std-scaled signal."""
    from PyEMD import EMD

    scale = np.std(signal)
    imfs = EMD(**EMD_CONFIG).emd(signal / scale) * scale   # full decomposition, no max_imf
    assert imfs.shape[0] > 4
    comps = emd(signal, n_components=4)
    np.testing.assert_allclose(comps[:3], imfs[:3], atol=1e-12)
    np.testing.assert_allclose(comps[3], imfs[3:].sum(axis=0), atol=1e-10)


@pytest.mark.parametrize("method", METHODS)
def test_constant_signal(method):
    x = np.full(64, 3.5)
    comps = decompose(x, method, n_components=4, random_state=0, **FAST.get(method, {}))
    np.testing.assert_allclose(comps[:-1], 0.0, atol=1e-12)
    np.testing.assert_allclose(comps[-1], 3.5, atol=1e-12)


def test_emd_scale_invariant(signal):
    """Normalisation before sifting: emd(c x) == c emd(x)."""
    np.testing.assert_allclose(emd(1e-4 * signal), 1e-4 * emd(signal), atol=1e-16)


def test_first_component_is_highest_frequency(t):
    lo = np.sin(2 * np.pi * 10 * t)
    for method, f_hi in [("emd", 200), ("lmd", 200), ("wpt", 450)]:  # wpt top band: 384-512 Hz
        hi = np.sin(2 * np.pi * f_hi * t)
        comps = decompose(lo + hi, method, n_components=4)
        assert np.corrcoef(comps[0], hi)[0, 1] > 0.9, method


# ------------------------------------------------------------------ batches and inputs
@pytest.mark.parametrize("method", METHODS)
def test_batched_equals_per_signal(method, batch):
    opts = FAST.get(method, {})
    comps = decompose(batch, method, n_components=4, random_state=3, **opts)
    assert comps.shape == (4,) + batch.shape
    for idx in np.ndindex(batch.shape[:-1]):
        single = decompose(batch[idx], method, n_components=4, random_state=3, **opts)
        np.testing.assert_allclose(comps[(slice(None),) + idx], single, rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_empty_batch(method):
    assert decompose(np.zeros((0, 64)), method, **FAST.get(method, {})).shape == (4, 0, 64)


def test_thread_safe(batch):
    """No state is shared between calls: concurrent calls give the serial result."""
    from concurrent.futures import ThreadPoolExecutor

    rows = batch.reshape(-1, N)
    serial = [decompose(r, m, random_state=0, trials=3) if m == "eemd" else decompose(r, m)
              for m in ("emd", "eemd", "lmd") for r in rows]
    with ThreadPoolExecutor(4) as pool:
        futures = [pool.submit(decompose, r, m, random_state=0, trials=3) if m == "eemd"
                   else pool.submit(decompose, r, m) for m in ("emd", "eemd", "lmd") for r in rows]
        threaded = [f.result() for f in futures]
    for a, b in zip(serial, threaded):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("method", METHODS)
def test_readonly_and_dtypes(method, signal):
    opts = FAST.get(method, {})
    ref = decompose(signal, method, random_state=1, **opts)
    ro = signal.copy()
    ro.flags.writeable = False
    np.testing.assert_array_equal(decompose(ro, method, random_state=1, **opts), ref)
    assert decompose(signal.astype(np.float32), method, random_state=1, **opts).dtype == np.float64
    ints = decompose(np.round(100 * signal).astype(int), method, random_state=1, **opts)
    assert ints.dtype == np.float64
    assert decompose(list(signal), method, random_state=1, **opts).shape == ref.shape


# ------------------------------------------------------------------ randomness
@pytest.mark.parametrize("method", ["eemd", "ceemdan"])
def test_seed_determinism(method, signal):
    a = decompose(signal, method, random_state=7, trials=5)
    b = decompose(signal, method, random_state=7, trials=5)
    c = decompose(signal, method, random_state=8, trials=5)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[:-1], c[:-1])


def test_generator_random_state(signal):
    a = eemd(signal, trials=5, random_state=np.random.default_rng(1))
    b = eemd(signal, trials=5, random_state=np.random.default_rng(1))
    np.testing.assert_array_equal(a, b)
    gen = np.random.default_rng(1)
    first, second = (eemd(signal, trials=5, random_state=gen) for _ in range(2))
    assert not np.allclose(first[:-1], second[:-1])


def test_eemd_differs_from_emd_and_options_matter(signal):
    e = eemd(signal, trials=5, random_state=0)
    assert not np.allclose(e[:-1], emd(signal)[:-1])
    wider = eemd(signal, trials=5, noise_width=0.2, random_state=0)
    assert not np.allclose(e[:-1], wider[:-1])


def test_function_aliases(signal):
    np.testing.assert_array_equal(emd(signal), decompose(signal, "emd"))
    np.testing.assert_array_equal(
        ceemdan(signal, trials=5, random_state=2),
        decompose(signal, "ceemdan", trials=5, random_state=2),
    )
    np.testing.assert_array_equal(
        wavelet_packet(signal, n_components=8, wavelet="sym5"),
        decompose(signal, "wpt", n_components=8, wavelet="sym5"),
    )


# ------------------------------------------------------------------ wavelet packets
@pytest.mark.parametrize("mode", ["symmetric", "periodization", "zero"])
@pytest.mark.parametrize("n", [512, 509])
def test_wpt_matches_pywt_node_reconstruction(mode, n, rng):
    x = rng.standard_normal((3, n))
    comps = wavelet_packet(x, n_components=8, mode=mode)
    assert comps.shape == (8, 3, n)
    assert _rel_err(comps, x) < 1e-12
    wp = pywt.WaveletPacket(x, "db4", mode=mode, maxlevel=3, axis=-1)
    paths = [node.path for node in wp.get_level(3, "freq")]
    assert paths == freq_order_paths(3)
    if mode == "periodization" and n % 2:
        return  # pywt crops odd periodized trees differently; the sum check above holds
    for k, path in enumerate(reversed(paths)):
        alone = pywt.WaveletPacket(None, "db4", mode=mode, maxlevel=3, axis=-1)
        alone[path] = wp[path].data
        np.testing.assert_allclose(comps[k], alone.reconstruct(update=False)[..., :n], atol=1e-12)


def test_wpt_bands_ordered_high_to_low(t):
    # Tone at the centre of band k (of 4, each FS/8 wide) lands in component 4 - k.
    width = FS / 8
    for k in range(4):
        x = np.sin(2 * np.pi * (k + 0.5) * width * t)
        energy = (wavelet_packet(x, n_components=4) ** 2).sum(axis=-1)
        assert np.argmax(energy) == 3 - k


def test_wpt_high_level_warns(rng):
    with pytest.warns(UserWarning, match="boundary effects"):
        wavelet_packet(rng.standard_normal(64), n_components=32)


# ------------------------------------------------------------------ errors
def test_bad_method(signal):
    with pytest.raises(ParameterError, match=r"'method'.*'emd', 'eemd'.*but got 'EMD'"):
        decompose(signal, "EMD")
    with pytest.raises(ParameterError, match="Did you mean 'eemd'"):
        decompose(signal, "eemdd")


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite(bad, signal):
    x = signal.copy()
    x[10] = bad
    with pytest.raises(ParameterError, match="non-finite"):
        decompose(x, "emd")


@pytest.mark.parametrize("method", ["emd", "eemd", "ceemdan", "lmd"])
def test_too_short(method):
    with pytest.raises(ParameterError, match=rf"method='{method}' needs at least 16 samples.*got 10"):
        decompose(np.arange(10.0), method)


def test_wpt_too_short_and_power_of_two():
    with pytest.raises(ParameterError, match=r"method='wpt'.*at least 16 samples.*got 10"):
        decompose(np.arange(10.0), "wpt", n_components=16)
    with pytest.raises(ParameterError, match="power of two.*got 6. Use 4 or 8"):
        decompose(np.arange(64.0), "wpt", n_components=6)
    assert min_length("wpt", 16) == 16 and min_length("lmd") == 16


def test_bad_parameters(signal):
    with pytest.raises(ParameterError, match="'n_components' must be at least 1"):
        decompose(signal, "emd", n_components=0)
    with pytest.raises(TypeError, match="'n_components' must be an integer"):
        decompose(signal, "emd", n_components=2.0)
    with pytest.raises(ParameterError, match=r"unexpected option 'trial'.*Did you mean 'trials'"):
        decompose(signal, "eemd", trial=5)
    with pytest.raises(ParameterError, match="method='emd' got an unexpected option 'trials'. It takes no"):
        decompose(signal, "emd", trials=5)
    with pytest.raises(ParameterError, match="'trials' must be at least 1"):
        decompose(signal, "ceemdan", trials=0)
    with pytest.raises(ParameterError, match="'wavelet'.*Did you mean 'db4'"):
        decompose(signal, "wpt", wavelet="db44")
    with pytest.raises(ParameterError, match="'mode'"):
        decompose(signal, "wpt", mode="mirror")
    with pytest.raises(TypeError, match="'random_state'"):
        decompose(signal, "eemd", random_state="0")
    with pytest.raises(ParameterError, match="'random_state' must be at least 0"):
        decompose(signal, "eemd", random_state=-1)
    with pytest.raises(TypeError, match="numeric"):
        decompose(np.array(["a"] * 32), "emd")
    with pytest.raises(ParameterError, match="scalar"):
        decompose(1.0, "emd")


# ------------------------------------------------------------------ configuration
def test_decomposition_config():
    cfg = decomposition_config("eemd", n_components=5, trials=10)
    assert cfg["options"] == {"trials": 10, "noise_width": 0.05}
    assert cfg["emd_config"] == EMD_CONFIG and cfg["emd_config"] is not EMD_CONFIG
    assert cfg["versions"]["EMD-signal"] == "1.10.0"
    assert decomposition_config("wpt")["options"] == {"wavelet": "db4", "mode": "symmetric"}
    assert decomposition_config("lmd")["options"] == {"max_iter": 30, "tol": 0.01}
