"""Effect library: each effect changes the signal as its physics says."""
import numpy as np
import pandas as pd
import pytest
from scipy import signal
from scipy.special import j0, j1
from sklearn.base import clone

from gearpipe._validation import ParameterError
from gearpipe.gap import (
    EFFECTS,
    AdditiveNoise,
    BearingTone,
    Effect,
    MainsInterference,
    SensorBandLimit,
    ShaftModulation,
    SpeedFluctuation,
    TransmissionPath,
    register_effect,
)
from gearpipe.gap._effects import BacklashRattle, ToothProfileErrors
from gearpipe.io import REQUIRED_META, SignalBatch

FS = 20480.0
N = 20480  # 1 s: 1 Hz bins, 30 whole shaft revolutions at 30 Hz
SHAFT = 30.0
Z1 = 20
MESH = Z1 * SHAFT


def make_batch(signals, *, fs=FS, speed_hz=SHAFT, speed=None, tach=None, channels=None):
    signals = np.asarray(signals, dtype=np.float32)
    n = signals.shape[0]
    meta = pd.DataFrame({c: [0] * n for c in REQUIRED_META})
    meta["signal_id"] = [f"s{i}" for i in range(n)]
    meta["recording_id"] = [f"r{i}" for i in range(n)]
    meta["speed_hz"] = float(speed_hz)
    meta["mesh_hz"] = Z1 * float(speed_hz)
    channels = channels or (["acc"] if signals.ndim == 2 else [f"c{i}" for i in range(signals.shape[1])])
    return SignalBatch(signals=signals, fs=fs, meta=meta, speed=speed, tach=tach, channels=channels)


@pytest.fixture(scope="module")
def rng():
    return np.random.default_rng(7)


@pytest.fixture(scope="module")
def t():
    return np.arange(N) / FS


@pytest.fixture(scope="module")
def mesh_batch(t):
    """Three signals: a mesh tone at z1 = 20 of a 30 Hz shaft, with a harmonic."""
    x = np.cos(2 * np.pi * MESH * t) + 0.3 * np.cos(2 * np.pi * 2 * MESH * t + 0.5)
    return make_batch(np.tile(x, (3, 1)))


@pytest.fixture(scope="module")
def noise_batch(rng):
    return make_batch(rng.standard_normal((4, N)))


def _amp(x):
    return np.abs(np.fft.rfft(x, axis=-1)) / x.shape[-1] * 2


# ------------------------------------------------------------------ physics
def test_transmission_path_adds_resonance_peak(noise_batch):
    out = TransmissionPath(frequency=3000.0, damping=0.05, gain=5.0).apply(noise_batch)
    f, p_in = signal.welch(noise_batch.signals.astype(float), FS, nperseg=2048)
    _, p_out = signal.welch(out.signals.astype(float), FS, nperseg=2048)
    ratio = p_out.mean(0) / p_in.mean(0)
    assert abs(f[np.argmax(ratio)] - 3000.0) <= 2 * (f[1] - f[0])
    assert 10 * np.log10(ratio.max()) == pytest.approx(20 * np.log10(6.0), abs=1.0)
    far = (f > 8000) | (f < 500)
    assert np.all(np.abs(10 * np.log10(ratio[far])) < 1.0)  # direct path untouched far away


def test_transmission_path_several_resonances(noise_batch):
    out = TransmissionPath(frequency=[1500.0, 6000.0], damping=[0.02, 0.05], gain=[4.0, 8.0]).apply(noise_batch)
    f, p_in = signal.welch(noise_batch.signals.astype(float), FS, nperseg=2048)
    _, p_out = signal.welch(out.signals.astype(float), FS, nperseg=2048)
    ratio = p_out.mean(0) / p_in.mean(0)
    peaks, _ = signal.find_peaks(10 * np.log10(ratio), height=10)
    np.testing.assert_allclose(f[peaks], [1500, 6000], atol=2 * (f[1] - f[0]))


def test_transmission_path_needs_fs_and_nyquist(noise_batch):
    no_fs = make_batch(noise_batch.signals, fs=None)
    with pytest.raises(ParameterError, match="fs=None"):
        TransmissionPath().apply(no_fs)
    with pytest.raises(ParameterError, match="'frequency' must lie below the Nyquist"):
        TransmissionPath(frequency=12000.0).apply(noise_batch)
    with pytest.raises(ParameterError, match="one value per resonance"):
        TransmissionPath(frequency=[1000.0, 2000.0], gain=[1.0, 2.0, 3.0]).apply(noise_batch)


@pytest.mark.parametrize("snr_db", [0.0, 20.0])
@pytest.mark.parametrize("colour", [0.0, 1.0, 2.0])
def test_additive_noise_snr_and_colour(mesh_batch, snr_db, colour):
    out = AdditiveNoise(snr_db=snr_db, colour=colour).apply(mesh_batch, random_state=3)
    x = mesh_batch.signals.astype(float)
    noise = out.signals.astype(float) - x
    snr = 20 * np.log10(np.sqrt(np.mean(x**2, -1)) / np.sqrt(np.mean(noise**2, -1)))
    np.testing.assert_allclose(snr, snr_db, atol=0.5)
    f, p = signal.welch(noise, FS, nperseg=4096)
    sel = (f >= 20) & (f <= 5000)
    slope = np.polyfit(np.log10(f[sel]), np.log10(p.mean(0)[sel]), 1)[0]
    assert -slope == pytest.approx(colour, abs=0.3)


def test_speed_fluctuation_inst_frequency(t):
    f0, a, fr = 1000.0, 0.02, 5.0
    x = np.tile(np.cos(2 * np.pi * f0 * t), (2, 1))
    tach = [np.arange(0, 1, 1 / SHAFT)] * 2
    batch = make_batch(x, speed=np.full((2, N), SHAFT, np.float32), tach=tach)
    out = SpeedFluctuation(ripple_amplitude=a, ripple_hz=fr).apply(batch, random_state=1)
    phase = np.unwrap(np.angle(signal.hilbert(out.signals.astype(float), axis=-1)), axis=-1)
    inst = np.diff(phase, axis=-1) * FS / (2 * np.pi)
    keep = slice(500, N - 501)
    tt = t[:-1][keep]
    design = np.column_stack([np.ones_like(tt), np.sin(2 * np.pi * fr * tt), np.cos(2 * np.pi * fr * tt)])
    for row in inst[:, keep]:
        coef, *_ = np.linalg.lstsq(design, row, rcond=None)
        assert coef[0] == pytest.approx(f0, rel=1e-3)
        assert np.hypot(coef[1], coef[2]) == pytest.approx(a * f0, rel=0.05)
    # speed follows the same ripple; tach stays monotone with one pulse per revolution
    sp = out.speed.astype(float)
    assert sp.mean() == pytest.approx(SHAFT, rel=1e-3)
    assert (sp.max(1) - sp.min(1)) / 2 == pytest.approx(np.full(2, a * SHAFT), rel=0.05)
    assert all(len(tk) == 30 and np.all(np.diff(tk) > 0) for tk in out.tach)


def test_speed_fluctuation_random_walk_and_errors(mesh_batch):
    out = SpeedFluctuation(ripple_amplitude=0.0, walk_std=0.02).apply(mesh_batch, random_state=0)
    assert not np.allclose(out.signals, mesh_batch.signals)
    with pytest.raises(ParameterError, match="fs=None"):
        SpeedFluctuation().apply(make_batch(mesh_batch.signals, fs=None))


def _sideband_ratio(x):
    amp = _amp(x).mean(0)
    m = int(MESH)
    return amp[m - int(SHAFT)] / amp[m], amp[m + int(SHAFT)] / amp[m]


def test_shaft_modulation_am_sidebands(t):
    batch = make_batch(np.tile(np.cos(2 * np.pi * MESH * t), (2, 1)))
    out = ShaftModulation(am1=0.2).apply(batch)
    lower, upper = _sideband_ratio(out.signals.astype(float))
    assert lower == pytest.approx(0.1, rel=0.02) and upper == pytest.approx(0.1, rel=0.02)
    out2 = ShaftModulation(am1=0.0, am2=0.3).apply(batch)
    amp = _amp(out2.signals.astype(float)).mean(0)
    assert amp[int(MESH + 2 * SHAFT)] / amp[int(MESH)] == pytest.approx(0.15, rel=0.02)


def test_shaft_modulation_pm_sidebands(t):
    beta = 0.5
    batch = make_batch(np.tile(np.cos(2 * np.pi * MESH * t), (2, 1)))
    out = ShaftModulation(am1=0.0, pm1=beta).apply(batch)
    lower, upper = _sideband_ratio(out.signals.astype(float))
    expected = j1(beta) / j0(beta)
    assert lower == pytest.approx(expected, rel=0.03) and upper == pytest.approx(expected, rel=0.03)


def test_shaft_modulation_uses_speed_profile_and_errors(t):
    x = np.tile(np.cos(2 * np.pi * MESH * t), (1, 1))
    # a speed profile given per sample takes precedence over meta
    batch = make_batch(x, speed_hz=np.nan, speed=np.full((1, N), SHAFT, np.float32))
    lower, _ = _sideband_ratio(ShaftModulation(am1=0.2).apply(batch).signals.astype(float))
    assert lower == pytest.approx(0.1, rel=0.02)
    with pytest.raises(ParameterError, match="fs=None"):
        ShaftModulation().apply(make_batch(x, fs=None))
    with pytest.raises(ParameterError, match="shaft speed"):
        ShaftModulation().apply(make_batch(x, speed_hz=np.nan))
    with pytest.raises(ParameterError, match="am1 \\+ am2"):
        ShaftModulation(am1=0.7, am2=0.6).apply(make_batch(x))


def _resonance_envelope_spectrum(batch):
    """Mean envelope spectrum of the 3-5 kHz band (where the impacts ring): (freqs, amplitude)."""
    sos = signal.butter(4, [3000, 5000], btype="band", fs=FS, output="sos")
    band = signal.sosfiltfilt(sos, batch.signals.astype(float), axis=-1)
    env = np.abs(signal.hilbert(band, axis=-1))
    env -= env.mean(-1, keepdims=True)
    return np.fft.rfftfreq(N, 1 / FS), _amp(env).mean(0)


def test_bearing_tone_envelope_peak_at_order(mesh_batch):
    order = 3.57
    out = BearingTone(order=order, resonance_hz=4000.0, damping=0.05, amplitude=0.5, jitter=0.005).apply(
        mesh_batch, random_state=2
    )
    freqs, amp = _resonance_envelope_spectrum(out)
    sel = (freqs > 20) & (freqs < 500)
    peak_order = freqs[sel][np.argmax(amp[sel])] / SHAFT
    assert peak_order == pytest.approx(order, abs=0.05)
    added = out.signals.astype(float) - mesh_batch.signals
    ratio = np.sqrt(np.mean(added**2, -1) / np.mean(mesh_batch.signals.astype(float) ** 2, -1))
    np.testing.assert_allclose(ratio, 0.5, rtol=1e-3)


@pytest.mark.parametrize("mains", [50.0, 60.0])
def test_mains_interference_peak(noise_batch, mains):
    out = MainsInterference(frequency=mains, amplitude=0.5, n_harmonics=3).apply(noise_batch, random_state=0)
    amp = _amp(out.signals.astype(float)).mean(0)
    freqs = np.fft.rfftfreq(N, 1 / FS)
    sel = (freqs > 10) & (freqs < 100)
    assert freqs[sel][np.argmax(amp[sel])] == mains
    assert amp[int(mains)] == pytest.approx(0.5, rel=0.05)  # unit-RMS input
    assert amp[int(2 * mains)] == pytest.approx(0.25, rel=0.1)
    with pytest.raises(ParameterError, match="fs=None"):
        MainsInterference().apply(make_batch(noise_batch.signals, fs=None))


def test_sensor_band_limit_attenuates_above_cutoff(noise_batch):
    out = SensorBandLimit(cutoff=0.25, bits=24).apply(noise_batch)
    f, p_in = signal.welch(noise_batch.signals.astype(float), FS, nperseg=2048)
    _, p_out = signal.welch(out.signals.astype(float), FS, nperseg=2048)
    ratio_db = 10 * np.log10(p_out.mean(0) / p_in.mean(0))
    nyq = FS / 2
    assert np.all(ratio_db[f > 0.4 * nyq] < -30)
    assert np.all(np.abs(ratio_db[(f > 100) & (f < 0.15 * nyq)]) < 1.0)


def test_sensor_band_limit_clipping_and_quantisation(noise_batch):
    x = noise_batch.signals.astype(float)
    out = SensorBandLimit(cutoff=1.0, clip_level=0.5, bits=24).apply(noise_batch)
    y = out.signals.astype(float)
    peak = np.abs(x).max(-1)
    np.testing.assert_allclose(np.abs(y).max(-1), 0.5 * peak, rtol=1e-5)
    inside = np.abs(x) < 0.45 * peak[:, None]
    np.testing.assert_allclose(y[inside], x[inside], atol=1e-5)
    for bits in (6, 8):
        q = SensorBandLimit(cutoff=0.8, clip_level=0.7, bits=bits).apply(noise_batch).signals
        assert all(len(np.unique(row)) <= 2**bits for row in q)
        assert len(np.unique(q[0])) > 2 ** (bits - 1)


# ------------------------------------------------------------------ contracts
ALL_EFFECTS = sorted(EFFECTS)


def test_registry_lists_the_library():
    assert set(ALL_EFFECTS) >= {
        "TransmissionPath", "AdditiveNoise", "SpeedFluctuation", "ShaftModulation",
        "BearingTone", "MainsInterference", "SensorBandLimit", "ToothProfileErrors", "BacklashRattle",
    }
    for name, cls in EFFECTS.items():
        assert issubclass(cls, Effect) and cls.__name__ == name
        assert set(cls.bounds) <= set(cls().get_params())


def test_new_effect_plugs_in(mesh_batch):
    @register_effect
    class Gain(Effect):
        bounds = {"factor": (0.0, 10.0)}

        def __init__(self, factor=2.0):
            self.factor = factor

        def _apply(self, x, batch, rng):
            return self.factor * x

    try:
        out = EFFECTS["Gain"](factor=3.0).apply(mesh_batch)
        np.testing.assert_allclose(out.signals, 3 * mesh_batch.signals, rtol=1e-6)
        assert out.info["effects"][-1] == {"name": "Gain", "params": {"factor": 3.0}}
        with pytest.raises(ParameterError, match="Gain: 'factor' must lie in \\[0, 10\\], got 11"):
            EFFECTS["Gain"](factor=11.0).apply(mesh_batch)
    finally:
        EFFECTS.pop("Gain", None)
    with pytest.raises(TypeError, match="subclass of Effect"):
        register_effect(dict)


@pytest.mark.parametrize("name", ALL_EFFECTS)
def test_deterministic_and_input_untouched(mesh_batch, name):
    cls = EFFECTS[name]
    before = mesh_batch.signals.copy()
    meta_before = mesh_batch.meta.copy()
    a = cls().apply(mesh_batch, random_state=11)
    b = cls().apply(mesh_batch, random_state=np.random.default_rng(11))
    np.testing.assert_array_equal(a.signals, b.signals)
    np.testing.assert_array_equal(mesh_batch.signals, before)
    pd.testing.assert_frame_equal(mesh_batch.meta, meta_before)
    assert "effects" not in mesh_batch.info
    assert a.signals is not mesh_batch.signals and a.signals.dtype == np.float32
    assert a.signals.shape == mesh_batch.signals.shape
    assert not np.allclose(a.signals, before)
    assert a.info["effects"] == [{"name": name, "params": cls().get_params()}]


@pytest.mark.parametrize(
    "name",
    ["AdditiveNoise", "SpeedFluctuation", "BearingTone", "MainsInterference", "ToothProfileErrors", "BacklashRattle"],
)
def test_random_effects_change_with_the_seed(mesh_batch, name):
    a = EFFECTS[name]().apply(mesh_batch, random_state=1)
    b = EFFECTS[name]().apply(mesh_batch, random_state=2)
    assert not np.allclose(a.signals, b.signals)


@pytest.mark.parametrize("name", ALL_EFFECTS)
def test_multichannel_signals(mesh_batch, name):
    x = np.stack([mesh_batch.signals, 2 * mesh_batch.signals], axis=1)
    batch = make_batch(x)
    out = EFFECTS[name]().apply(batch, random_state=0)
    assert out.signals.shape == x.shape
    single = EFFECTS[name]().apply(mesh_batch, random_state=0)
    if name not in ("AdditiveNoise", "MainsInterference"):  # those draw per channel
        np.testing.assert_allclose(out.signals[:, 0], single.signals, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("name", ALL_EFFECTS)
def test_get_set_params_and_clone(name):
    est = EFFECTS[name]()
    params = est.get_params()
    assert set(params) == set(est.__init__.__code__.co_varnames[1 : est.__init__.__code__.co_argcount])
    copy = clone(est)
    assert copy.get_params() == params and copy is not est
    key = next(iter(est.bounds))
    low, high = est.bounds[key]
    est.set_params(**{key: high})
    assert est.get_params()[key] == high


@pytest.mark.parametrize(
    "cls, param, value",
    [
        (TransmissionPath, "damping", 0.9),
        (TransmissionPath, "frequency", [1000.0, -5.0]),
        (AdditiveNoise, "snr_db", 100.0),
        (AdditiveNoise, "colour", -0.5),
        (SpeedFluctuation, "ripple_amplitude", 0.5),
        (SpeedFluctuation, "walk_std", 1.0),
        (ShaftModulation, "am1", 1.5),
        (ShaftModulation, "pm1", 4.0),
        (BearingTone, "order", 0.1),
        (BearingTone, "jitter", 0.5),
        (MainsInterference, "frequency", 100.0),
        (MainsInterference, "n_harmonics", 0),
        (SensorBandLimit, "cutoff", 1.5),
        (SensorBandLimit, "clip_level", 0.0),
        (SensorBandLimit, "bits", 40),
        (ToothProfileErrors, "amplitude_rms", 0.6),
        (ToothProfileErrors, "spacing_rms", -0.1),
        (BacklashRattle, "rate", 0.0),
        (BacklashRattle, "rate", 1.5),
        (BacklashRattle, "amplitude_spread", 3.0),
    ],
)
def test_bounds_violation_names_parameter(mesh_batch, cls, param, value):
    low, high = cls.bounds[param]
    with pytest.raises(ParameterError, match=rf"{cls.__name__}: '{param}' must lie in \[{low:g}, {high:g}\]"):
        cls(**{param: value}).apply(mesh_batch)


def test_type_errors(mesh_batch):
    with pytest.raises(TypeError, match="'bits' must be an integer"):
        SensorBandLimit(bits=8.5).apply(mesh_batch)
    with pytest.raises(TypeError, match="'snr_db' must be a real number"):
        AdditiveNoise(snr_db="high").apply(mesh_batch)
    with pytest.raises(TypeError, match="'batch' must be an instance of SignalBatch"):
        AdditiveNoise().apply(mesh_batch.signals)


def test_effects_compose(mesh_batch):
    out = AdditiveNoise(snr_db=30.0).apply(TransmissionPath().apply(mesh_batch), random_state=0)
    assert [e["name"] for e in out.info["effects"]] == ["TransmissionPath", "AdditiveNoise"]


@pytest.fixture(scope="module")
def simulated():
    from gearpipe.simulate import default_config, generate_batch

    config = default_config()
    config.update(n_samples=1024, speeds=[30.0], loads=[30.0], repetitions=2, model="1dof")
    return generate_batch(config)


def test_chain_on_simulated_batch_feeds_features(simulated):
    from gearpipe.features import extract_features

    before = simulated.signals.copy()
    out = simulated
    for i, name in enumerate(ALL_EFFECTS):
        out = EFFECTS[name]().apply(out, random_state=i)
    np.testing.assert_array_equal(simulated.signals, before)
    assert out.speed.shape == simulated.speed.shape and out.speed.dtype == simulated.speed.dtype
    assert [e["name"] for e in out.info["effects"]] == ALL_EFFECTS
    feats = extract_features(out, method="wpt", progress=False)
    assert len(feats) == simulated.n_signals
    assert np.all(np.isfinite(feats.select_dtypes("number").to_numpy(float)))


def test_docstring_examples():
    import doctest
    import importlib

    mod = importlib.import_module("gearpipe.gap._effects")
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0


def test_effect_record_survives_dataset_round_trip(noise_batch, tmp_path):
    from gearpipe.io import load_dataset, write_dataset

    effect = TransmissionPath(frequency=np.array([1000.0, 2000.0], np.float32), gain=np.float32(2.0))
    out = effect.apply(noise_batch)
    write_dataset(out, tmp_path / "ds")
    back = load_dataset(tmp_path / "ds")
    assert back.info["effects"] == [
        {"name": "TransmissionPath",
         "params": {"frequency": [1000.0, 2000.0], "damping": 0.05, "gain": 2.0, "direct_gain": 1.0}}
    ]


# ------------------------------------------------------------------ in-mesh approximations
def _with_meta(batch, **columns):
    meta = batch.meta.copy()
    for key, value in columns.items():
        meta[key] = value
    return SignalBatch(signals=batch.signals, fs=batch.fs, meta=meta, speed=batch.speed, tach=batch.tach,
                       channels=list(batch.channels))


@pytest.fixture(scope="module")
def tone_batch(t):
    """Two signals: a pure mesh tone at z1 = 20 of a 30 Hz shaft."""
    return make_batch(np.tile(np.cos(2 * np.pi * MESH * t), (2, 1)))


def _sideband_power(x, mesh=MESH, shaft=SHAFT, z1=Z1):
    """Power of the sidebands at +-k shaft orders (k = 1 .. z1-1) around the mesh line, relative to it, per k."""
    amp = _amp(x).mean(0)
    m, k = int(mesh), np.arange(1, z1) * int(shaft)
    return (amp[m - k] ** 2 + amp[m + k] ** 2) / amp[m] ** 2


def test_tooth_profile_errors_sidebands_at_all_shaft_orders(tone_batch):
    x = tone_batch.signals.astype(float)
    amp_in = _amp(x).mean(0)
    assert np.all(amp_in[(np.arange(len(amp_in)) != int(MESH))] < 1e-5)  # a clean line to start from
    powers = {}
    for a_rms in (0.02, 0.05, 0.1):
        out = ToothProfileErrors(amplitude_rms=a_rms, spacing_rms=0.0).apply(tone_batch, random_state=4)
        sb = _sideband_power(out.signals.astype(float))
        powers[a_rms] = sb.sum()
        # AM by the per-tooth pattern: sidebands at (almost) every shaft order, not only 1 and 2 ...
        assert np.sum(sb[:10] > (1e-2 * a_rms) ** 2) >= 9
        # ... carrying ~3/4 of the mean square of the tooth errors (raised-cosine interpolation)
        assert 0.6 < powers[a_rms] / a_rms**2 < 0.9
    # power grows as amplitude_rms**2 (the same seed draws the same, rescaled errors)
    assert powers[0.05] / powers[0.02] == pytest.approx(6.25, rel=0.02)
    assert powers[0.1] / powers[0.05] == pytest.approx(4.0, rel=0.02)
    # timing errors alone: phase modulation with the same sideband pattern, power ~ 0.75 spacing_rms**2
    out = ToothProfileErrors(amplitude_rms=0.0, spacing_rms=0.05).apply(tone_batch, random_state=4)
    sb = _sideband_power(out.signals.astype(float))
    assert 0.6 < sb.sum() / 0.05**2 < 0.9
    assert np.sum(sb[:10] > (1e-2 * 0.05) ** 2) >= 9
    # nothing off the shaft-order grid: the pattern repeats exactly once per revolution
    amp = _amp(out.signals.astype(float)).mean(0)
    assert np.all(amp[np.arange(len(amp)) % int(SHAFT) != 0] < 1e-4)
    # ShaftModulation, for contrast, leaves orders 3 .. z1-1 empty
    sm = _sideband_power(ShaftModulation(am1=0.1, am2=0.1).apply(tone_batch).signals.astype(float))
    assert np.all(sm[2:] < 1e-8)


def test_tooth_profile_errors_keep_rms_for_small_errors(tone_batch):
    x = tone_batch.signals.astype(float)
    out = ToothProfileErrors(amplitude_rms=0.05, spacing_rms=0.05).apply(tone_batch, random_state=0)
    ratio = np.sqrt(np.mean(out.signals.astype(float) ** 2, -1) / np.mean(x**2, -1))
    np.testing.assert_allclose(ratio, 1.0, atol=5e-3)
    assert not np.allclose(out.signals, tone_batch.signals, atol=1e-2)


def test_tooth_profile_errors_one_gear_for_the_batch(t):
    """Signals at different speeds see the same per-tooth errors along the shaft angle."""
    speeds = np.array([30.0, 24.0])
    x = np.cos(2 * np.pi * Z1 * speeds[:, None] * t)
    batch = _with_meta(make_batch(x), speed_hz=speeds, mesh_hz=Z1 * speeds)
    a_rms = 0.1

    def tooth_values(seed):
        out = ToothProfileErrors(amplitude_rms=a_rms, spacing_rms=0.0).apply(batch, random_state=seed)
        env = np.abs(signal.hilbert(out.signals.astype(float), axis=-1))
        vals = []
        for i, f in enumerate(speeds):
            revs = np.arange(2, int(f) - 2)[:, None]
            centres = (revs + (np.arange(Z1) + 0.5) / Z1) / f  # s, tooth centres of revolutions 2 .. f-3
            vals.append(np.interp(centres, t, env[i]).mean(0) - 1.0)  # 1 + a_j at tooth j
        return np.array(vals)

    a = tooth_values(3)
    np.testing.assert_allclose(a[0], a[1], atol=2e-3)  # the same gear in both signals
    assert np.sqrt(np.mean(a[0] ** 2)) == pytest.approx(a_rms, rel=0.02)  # exact RMS over the z1 teeth
    assert abs(a[0].mean()) < 2e-3
    np.testing.assert_allclose(tooth_values(3), a)  # same seed, same errors
    assert abs(np.corrcoef(a[0], tooth_values(4)[0])[0, 1]) < 0.9  # another seed, another gear


def test_tooth_profile_errors_zero_is_identity_and_z1_source(mesh_batch, tone_batch):
    out = ToothProfileErrors(amplitude_rms=0.0, spacing_rms=0.0).apply(mesh_batch, random_state=0)
    np.testing.assert_array_equal(out.signals, mesh_batch.signals)
    # z1 from meta['z1'] takes precedence over mesh_hz / speed_hz
    with_z1 = _with_meta(tone_batch, z1=Z1, mesh_hz=np.nan)
    a = ToothProfileErrors().apply(with_z1, random_state=1)
    b = ToothProfileErrors().apply(tone_batch, random_state=1)
    np.testing.assert_array_equal(a.signals, b.signals)
    with pytest.raises(ParameterError, match="ToothProfileErrors needs the number of teeth z1"):
        ToothProfileErrors().apply(_with_meta(tone_batch, mesh_hz=np.nan))
    with pytest.raises(ParameterError, match="number of teeth z1"):
        BacklashRattle().apply(_with_meta(tone_batch, z1=1))
    with pytest.raises(ParameterError, match="fs=None"):
        ToothProfileErrors().apply(make_batch(tone_batch.signals, fs=None))


def test_backlash_rattle_envelope_at_mesh_order_and_rms(mesh_batch):
    out = BacklashRattle(amplitude=0.5, rate=0.7, resonance_hz=4000.0, damping=0.05, jitter=0.01).apply(
        mesh_batch, random_state=2
    )
    freqs, amp = _resonance_envelope_spectrum(out)
    sel = (freqs > 20) & (freqs < 1000)
    assert freqs[sel][np.argmax(amp[sel])] / SHAFT == pytest.approx(Z1, abs=0.05)
    assert amp[sel].max() > 10 * np.median(amp[sel])
    added = out.signals.astype(float) - mesh_batch.signals
    ratio = np.sqrt(np.mean(added**2, -1) / np.mean(mesh_batch.signals.astype(float) ** 2, -1))
    np.testing.assert_allclose(ratio, 0.5, rtol=1e-3)
    with pytest.raises(ParameterError, match="BacklashRattle: 'resonance_hz' must lie below the Nyquist"):
        BacklashRattle(resonance_hz=12000.0).apply(mesh_batch)
    with pytest.raises(ParameterError, match="fs=None"):
        BacklashRattle().apply(make_batch(mesh_batch.signals, fs=None))


@pytest.mark.parametrize("rate", [1.0, 0.3])
def test_backlash_rattle_rate_is_the_fraction_of_rattling_engagements(mesh_batch, rate):
    # equal impacts, no jitter, short ringing (2.7 samples time constant) against a 34-sample tooth period
    effect = BacklashRattle(amplitude=0.5, rate=rate, amplitude_spread=0.0, resonance_hz=4000.0, damping=0.3,
                            jitter=0.0)
    out = effect.apply(mesh_batch, random_state=5)
    added = np.abs(out.signals.astype(float) - mesh_batch.signals)
    starts = np.rint(np.arange(Z1 * int(SHAFT)) * FS / MESH).astype(int)  # engagements at 2 pi k / z1
    peaks = np.stack([added[:, s : s + 15].max(-1) for s in starts], axis=1)
    hit = peaks > 0.5 * peaks.max(-1, keepdims=True)
    np.testing.assert_allclose(hit.mean(-1), rate, atol=0.06)
    gaps = np.stack([added[:, s + 20 : s + 30].max(-1) for s in starts], axis=1)
    assert np.all(gaps < 0.02 * peaks.max(-1, keepdims=True))  # nothing between engagements


# ------------------------------------------------------------------ benchmark draws
FS_BENCH = (20480.0, 12900.0)


@pytest.fixture(scope="module")
def sim_batches():
    from gearpipe.simulate import default_config, generate_batch

    batches = {}
    for fs in FS_BENCH:
        cfg = default_config()
        cfg.update(fs=fs, n_samples=1024, speeds=[30.0], loads=[30.0], repetitions=2, severities=[0.0, 0.5],
                   model="1dof", warmup=0.005)
        batches[fs] = generate_batch(cfg, progress=False)
    return batches


def _log_psd_distance(y, x, fs):
    """Mean absolute change of the Welch PSD in dB (floor at -60 dB of the input's peak)."""
    _, px = signal.welch(x, fs, nperseg=256)
    _, py = signal.welch(y, fs, nperseg=256)
    floor = 1e-6 * px.max()
    return float(np.mean(np.abs(10 * np.log10((py + floor) / (px + floor)))))


EXPECTED_FREQUENCY_PARAMS = {
    "TransmissionPath": ("frequency",),
    "BearingTone": ("resonance_hz",),
    "BacklashRattle": ("resonance_hz",),
    "MainsInterference": ("frequency",),
    "SpeedFluctuation": ("ripple_hz",),
}


@pytest.mark.parametrize("name", ALL_EFFECTS)
def test_benchmark_ranges_and_frequency_params_declared(name):
    cls = EFFECTS[name]
    assert cls.frequency_params == EXPECTED_FREQUENCY_PARAMS.get(name, ())
    assert cls.benchmark_ranges and set(cls.benchmark_ranges) <= set(cls.bounds)
    for key, ranges in cls.benchmark_ranges.items():
        assert len(ranges) == 3
        low_b, high_b = cls.bounds[key]
        for low, high in ranges:
            assert low_b <= low <= high <= high_b
            if key in cls.frequency_params:
                assert high < 0.45 * min(FS_BENCH)  # valid for every benchmark sampling rate


@pytest.mark.parametrize("name", ALL_EFFECTS)
@pytest.mark.parametrize("strength", [1, 2, 3])
def test_random_instance_is_valid_and_applies(sim_batches, name, strength):
    cls = EFFECTS[name]
    effect = cls.random_instance(strength, random_state=strength)
    assert type(effect) is cls
    defaults = cls().get_params()
    for key, value in effect.get_params().items():
        if key in cls.benchmark_ranges:
            low, high = cls.benchmark_ranges[key][strength - 1]
            assert low <= value <= high
            assert isinstance(value, int) if key in cls.integer_params else isinstance(value, float)
        else:
            assert value == defaults[key]
    again = cls.random_instance(strength, random_state=strength)
    assert again.get_params() == effect.get_params()
    for batch in sim_batches.values():
        out = effect.apply(batch, random_state=0)
        assert out.signals.shape == batch.signals.shape and np.all(np.isfinite(out.signals))
        assert not np.allclose(out.signals, batch.signals)


@pytest.mark.parametrize("name", ALL_EFFECTS)
def test_strong_changes_the_signal_more_than_weak(sim_batches, name):
    cls = EFFECTS[name]
    for fs, batch in sim_batches.items():
        x = batch.signals.astype(float)
        dist = {
            s: np.mean([
                _log_psd_distance(cls.random_instance(s, random_state=seed).apply(batch, random_state=seed)
                                  .signals.astype(float), x, fs)
                for seed in range(3)
            ])
            for s in (1, 2, 3)
        }
        assert dist[1] > 0.2, (fs, dist)  # weak is already visible (dB, averaged over the spectrum)
        assert dist[1] < dist[2] < dist[3], (fs, dist)
        assert dist[3] > 1.3 * dist[1], (fs, dist)


@pytest.mark.parametrize("strength", [0, 4, -1, 2.0, True, "2", None])
def test_random_instance_bad_strength(strength):
    with pytest.raises(ParameterError, match=r"AdditiveNoise.random_instance: 'strength' must be 1 \(weak\), "
                                             r"2 \(medium\) or 3 \(strong\), got"):
        AdditiveNoise.random_instance(strength)


def test_random_instance_without_ranges_and_registration_checks():
    class Gain(Effect):
        bounds = {"factor": (0.0, 10.0)}

        def __init__(self, factor=2.0):
            self.factor = factor

        def _apply(self, x, batch, rng):
            return self.factor * x

    with pytest.raises(ParameterError, match="Gain.random_instance needs the class attribute 'benchmark_ranges'"):
        Gain.random_instance(1)
    Gain.benchmark_ranges = {"factor": ((1.0, 2.0), (3.0, 4.0), (5.0, 6.0))}
    assert 5.0 <= Gain.random_instance(3, random_state=0).factor <= 6.0
    bad = [
        ({"factor": ((1.0, 2.0), (3.0, 4.0))}, "three \\(low, high\\) ranges"),
        ({"factor": ((1.0, 2.0), (3.0, 4.0), (5.0, 20.0))}, "strength 3 is \\(5, 20\\).*bounds \\[0, 10\\]"),
        ({"gain": ((1.0, 2.0),) * 3}, "names 'gain', which is not in bounds"),
    ]
    for ranges, message in bad:
        Gain.benchmark_ranges = ranges
        with pytest.raises(TypeError, match=message):
            register_effect(Gain)
    Gain.benchmark_ranges = {}
    Gain.frequency_params = ("frequency",)
    with pytest.raises(TypeError, match="frequency_params must be a tuple of parameter names in bounds"):
        register_effect(Gain)
    assert "Gain" not in EFFECTS


#: Every effect at zero strength, with how far from the input it may then lie (relative RMS).
ZERO_STRENGTH = {
    "TransmissionPath": ({"gain": 0.0}, 1e-6),
    "AdditiveNoise": ({"snr_db": 80.0}, 1.5e-4),  # its weakest setting: 80 dB below the signal
    "SpeedFluctuation": ({"ripple_amplitude": 0.0, "walk_std": 0.0}, 1e-6),
    "ShaftModulation": ({"am1": 0.0, "am2": 0.0, "pm1": 0.0, "pm2": 0.0}, 1e-6),
    "BearingTone": ({"amplitude": 0.0}, 1e-6),
    "MainsInterference": ({"amplitude": 0.0}, 1e-6),
    "SensorBandLimit": ({"cutoff": 1.0, "clip_level": 1.0, "bits": 24}, 1e-6),
    "ToothProfileErrors": ({"amplitude_rms": 0.0, "spacing_rms": 0.0}, 1e-6),
    "BacklashRattle": ({"amplitude": 0.0}, 1e-6),
}


@pytest.mark.parametrize("name", sorted(EFFECTS))
def test_every_effect_is_a_no_op_at_zero_strength(name, mesh_batch):
    """An effect with its strength at zero leaves the signal alone (else a calibration 'explains' with nothing)."""
    params, tol = ZERO_STRENGTH[name]  # a new effect must say what its zero strength is
    x = np.asarray(mesh_batch.signals, dtype=float)
    y = np.asarray(EFFECTS[name](**params).apply(mesh_batch, random_state=0).signals, dtype=float)
    assert y.shape == x.shape
    assert np.sqrt(np.mean((y - x) ** 2)) <= tol * np.sqrt(np.mean(x**2))
