"""The compiled EMD family against PyEMD: same IMFs, same ensembles on the same noise."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.decompose import Decomposer, decompose, decomposition_config
from gearpipe.decompose._emd import _new_emd, trial_noise
from gearpipe.features import extract_features
from gearpipe.simulate import demo_signals


def _rel_rms(a, b):
    """Relative RMS error of each component (rows of axis 0), against ``b``."""
    axes = tuple(range(1, a.ndim))
    return np.sqrt(np.mean((a - b) ** 2, axis=axes) / np.maximum(np.mean(b**2, axis=axes), 1e-300))


@pytest.fixture(scope="module")
def test_signals():
    """The seed paper's demonstration signals, a simulated cracked gear pair, a gear-mesh AM-FM
    signal with impacts, noise and a signal with plateaus."""
    from gearpipe.simulate import Case, GearPair, make_fault, simulate_gear_vibration

    pair = GearPair()
    sim = simulate_gear_vibration(pair, [Case(speed=30.0, load=20.0, fault=make_fault("crack", pair, 0.5))],
                                  fs=20480.0, n_samples=1024, model="1dof", warmup=0.005, oversample=1)
    rng = np.random.default_rng(3)
    demo = demo_signals(n_sets=1, random_state=0).signals[::3, :1024].astype(np.float64)
    t = np.arange(1024) / 20480
    mesh = (1 + 0.3 * np.sin(2 * np.pi * 25 * t)) * np.sin(2 * np.pi * 500 * t + 0.5 * np.sin(2 * np.pi * 25 * t))
    mesh[::205] += 3.0
    gear = mesh + 0.2 * rng.standard_normal(1024)
    noise = rng.standard_normal((2, 1024))
    plateau = np.round(4 * np.sin(2 * np.pi * 9 * np.arange(1024) / 1024))  # flat runs and exact zeros
    return np.vstack([demo, sim.acceleration, gear, noise, plateau])


def test_emd_equals_pyemd(test_signals):
    fast = decompose(test_signals, "emd", n_components=4, backend="numba")
    ref = decompose(test_signals, "emd", n_components=4, backend="pyemd")
    assert fast.shape == ref.shape == (4,) + test_signals.shape
    err = np.array([_rel_rms(fast[:, j], ref[:, j]) for j in range(test_signals.shape[0])])
    assert err.max() <= 1e-6, err
    np.testing.assert_allclose(fast.sum(axis=0), test_signals, atol=1e-10)


def test_batched_equals_one_by_one_and_constant(test_signals):
    x = np.vstack([test_signals[:3], np.full(1024, 2.5)]).reshape(2, 2, 1024)
    batched = decompose(x, "emd", n_components=5)
    for i in range(2):
        for j in range(2):
            np.testing.assert_array_equal(batched[:, i, j], decompose(x[i, j], "emd", n_components=5))
    np.testing.assert_array_equal(batched[:-1, 1, 1], 0.0)  # the constant: no IMF
    np.testing.assert_array_equal(batched[-1, 1, 1], 2.5)


def test_features_agree(test_signals):
    fast = extract_features(test_signals, method="emd", progress=False)
    ref = extract_features(test_signals, method="emd", progress=False, decompose_options={"backend": "pyemd"})
    np.testing.assert_allclose(fast.to_numpy(), ref.to_numpy(), rtol=1e-3, atol=1e-9)


def test_eemd_equals_pyemd_on_the_same_noise(test_signals, monkeypatch):
    from PyEMD import EEMD

    x = test_signals[4, :512]
    seed, trials = 11, 4
    fast = decompose(x, "eemd", n_components=4, trials=trials, random_state=seed)
    # PyEMD's EEMD fed the compiled back end's noise, trial by trial
    from gearpipe.decompose._common import library_seed

    z = iter(trial_noise(library_seed(seed), trials, x.size))
    s = x / np.std(x)
    eemd = EEMD(trials=trials, noise_width=0.05, ext_EMD=_new_emd(), parallel=False)
    monkeypatch.setattr(eemd, "generate_noise", lambda scale, size: scale * next(z))
    ref = eemd.eemd(s, max_imf=3)[:3] * np.std(x)
    assert _rel_rms(fast[:3], ref).max() <= 1e-6


def test_ceemdan_equals_pyemd_on_the_same_noise(test_signals, monkeypatch):
    from PyEMD import CEEMDAN

    from gearpipe.decompose._common import library_seed

    x = test_signals[3, :256]
    seed, trials = 5, 3
    fast = decompose(x, "ceemdan", n_components=4, trials=trials, random_state=seed)
    z = trial_noise(library_seed(seed), trials, x.size)
    ceemdan = CEEMDAN(trials=trials, epsilon=0.005, ext_EMD=_new_emd(), parallel=False)
    monkeypatch.setattr(ceemdan, "generate_noise", lambda scale, size: scale * z)
    ref = ceemdan.ceemdan(x / np.std(x), max_imf=3)[:-1][:3] * np.std(x)
    assert ref.shape[0] == 3
    assert _rel_rms(fast[:3], ref).max() <= 1e-6


def test_trial_noise_streams_are_per_trial():
    a = trial_noise(3, 6, 128)
    np.testing.assert_array_equal(trial_noise(3, 2, 128), a[:2])  # trial i does not depend on the count
    corr = np.corrcoef(a)
    assert np.abs(corr[~np.eye(6, dtype=bool)]).max() < 0.4  # no realisation reused
    assert not np.array_equal(trial_noise(4, 2, 128), a[:2])


def test_noise_assisted_seeding(test_signals):
    x = test_signals[4:6, :256]
    a = decompose(x, "eemd", trials=3, random_state=1)
    np.testing.assert_array_equal(a, decompose(x, "eemd", trials=3, random_state=1))
    assert not np.array_equal(a, decompose(x, "eemd", trials=3, random_state=2))
    # a signal's components do not depend on the rest of the batch
    np.testing.assert_array_equal(a[:, 1], decompose(x[1], "eemd", trials=3, random_state=1))
    np.testing.assert_allclose(a.sum(axis=0), x, atol=1e-10)


def test_backend_option():
    x = np.sin(np.linspace(0, 40, 256))
    with pytest.raises(ParameterError, match="'backend'.*'numba' and 'pyemd'"):
        decompose(x, "emd", backend="numpy")
    assert decomposition_config("emd", backend="pyemd")["backend"] == "pyemd"
    assert decomposition_config("emd")["backend"] == "numba"
    dec = Decomposer(backend="pyemd").fit(x[None])
    np.testing.assert_allclose(dec.transform(x[None]), Decomposer().fit(x[None]).transform(x[None]), atol=1e-12)


def test_compiles_without_a_writable_cache(monkeypatch):
    import numba

    from gearpipe import _jit

    real = numba.njit

    def no_cache(**options):
        if options.get("cache"):
            raise RuntimeError("cannot cache function 'f': no locator available for file 'f.py'")
        return real(**options)

    monkeypatch.setattr(_jit.numba, "njit", no_cache)
    add_one = _jit.njit(nogil=True)(lambda v: v + 1.0)
    assert add_one(1.0) == 2.0
