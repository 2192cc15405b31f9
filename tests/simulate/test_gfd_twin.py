"""The simulated twin of the GFD gearbox: configuration, order spectrum, broken tooth, metadata.

The comparison with the recorded metadata needs the GFD data, found through
the environment variable GEARPIPE_DATA (the folder that holds ``gfd/``), by
default ``../shared/data`` next to the repository; it is skipped when absent.
"""
import os
from pathlib import Path

import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.order import order_spectrum, order_track
from gearpipe.simulate import GearPair, default_config, generate_batch, simulate_gfd_twin
from gearpipe.simulate._generator import validate_config
from gearpipe.simulate._twin import (
    GFD_TWIN_LOADS,
    _load_seed,
    gfd_load_torque,
    gfd_slip_speed,
    twin_config,
)

DATA = Path(os.environ.get("GEARPIPE_DATA", Path(__file__).resolve().parents[2].parent / "shared" / "data"))
GFD = DATA / "gfd"
LOADS = (0, 90)
N_SAMPLES = 2600  # about 6 revolutions, to keep the test fast


@pytest.fixture(scope="module")
def twin():
    return simulate_gfd_twin(loads=LOADS, repetitions=1, n_samples=N_SAMPLES)


def order_lines(x, samples_per_rev):
    x = np.asarray(x, np.float64)
    xa, _ = order_track(x - x.mean(), None, samples_per_rev_in=samples_per_rev, samples_per_rev=256)
    return order_spectrum(xa, 256)


def line(amp, orders, k):
    return amp[np.argmin(np.abs(orders - k))]


def sideband_ratio_db(amp, orders, centre=32):
    """Power of the shaft sidebands centre +- 1..3 relative to the mesh line, dB."""
    side = sum(line(amp, orders, centre + d) ** 2 for d in (-3, -2, -1, 1, 2, 3))
    return 10 * np.log10(side / line(amp, orders, centre) ** 2 + 1e-30)


def test_config_is_a_plain_generator_config():
    cfg = twin_config()
    assert set(cfg) <= set(default_config())
    validate_config(cfg)  # the generator accepts it as it is
    pair = GearPair.from_dict(cfg["pair"])
    assert (pair.z1, pair.z2) == (32, 80)
    assert 1.5 < pair.contact_ratio < 2.0
    assert cfg["fs"] == 430 * 30 and cfg["model"] == "6dof"
    assert cfg["fault_types"] == ["chip"] and cfg["severities"] == [0.0, 1.0]
    assert cfg["speeds"] == [30.0]
    np.testing.assert_allclose(cfg["loads"], [gfd_load_torque(v) for v in GFD_TWIN_LOADS])
    assert min(cfg["loads"]) > 0  # 0 % still loads the teeth
    # slip: 430.2 samples/rev at 0 %, 432.2 at 90 % (the recording's trend)
    assert cfg["fs"] / gfd_slip_speed(0) == pytest.approx(430.2, abs=0.1)
    assert cfg["fs"] / gfd_slip_speed(90) == pytest.approx(432.2, abs=0.1)


def test_meta_follows_gfd_conventions(twin):
    meta = twin.meta
    assert len(meta) == 2 * len(LOADS)
    assert twin.signals.shape == (len(meta), N_SAMPLES) and twin.fs == 12900.0
    assert meta.signal_id.is_unique and (meta.signal_id == meta.recording_id).all()
    assert set(meta.signal_id) == {f"twin_{k}30hz{v}_r00" for k in "hb" for v in LOADS}
    assert dict(zip(meta.fault_type, meta.severity)) == {"healthy": 0, "broken_tooth": 1}
    assert set(meta.condition) == {f"load{v}" for v in LOADS}
    assert (meta.condition == [f"load{v:g}" for v in meta.load]).all()
    assert (meta.speed_hz == 30.0).all() and (meta.mesh_hz == 960.0).all() and (meta.z1 == 32).all()
    assert twin.units["load"] == "%"
    np.testing.assert_allclose(meta.torque_nm, [gfd_load_torque(v) for v in meta.load], rtol=0.1)
    broken = meta.fault_type == "broken_tooth"
    assert (meta.severity_value[broken] > 0).all() and (meta.severity_value[~broken] == 0).all()
    for col in ("repetition", "phase", "stiffness_scale", "damping_ratio", "sim_condition"):
        assert col in meta


def test_samples_per_rev_is_fs_over_the_actual_speed(twin):
    meta = twin.meta
    actual = twin.speed.astype(np.float64).mean(axis=1)
    np.testing.assert_allclose(meta.samples_per_rev, twin.fs / actual, rtol=1e-6)
    np.testing.assert_allclose(meta.samples_per_rev, twin.fs / meta.speed_hz_est)
    by_load = meta.groupby("load").samples_per_rev.mean()
    assert by_load[0] == pytest.approx(430.2, abs=0.4)
    assert by_load[90] == pytest.approx(432.2, abs=0.4)
    # the tach agrees: one pulse every samples_per_rev samples
    for spr, tach in zip(meta.samples_per_rev, twin.tach):
        assert np.median(np.diff(tach)) * twin.fs == pytest.approx(spr, rel=1e-4)


def test_healthy_order_spectrum_peaks_at_a_mesh_harmonic(twin):
    meta = twin.meta
    for i in np.flatnonzero(meta.fault_type == "healthy"):
        amp, orders = order_lines(twin.signals[i], meta.samples_per_rev[i])
        above = orders > 5
        peak = orders[above][np.argmax(amp[above])]
        assert round(float(peak), 6) in (32.0, 64.0, 96.0), (meta.signal_id[i], peak)


def test_broken_tooth_raises_the_shaft_sidebands(twin):
    meta = twin.meta
    ratio = {}
    for i in range(len(meta)):
        amp, orders = order_lines(twin.signals[i], meta.samples_per_rev[i])
        ratio[meta.fault_type[i], meta.load[i]] = sideband_ratio_db(amp, orders)
    for v in LOADS:
        healthy, broken = ratio["healthy", v], ratio["broken_tooth", v]
        assert broken > -10, (v, broken)           # sidebands within 10 dB of the mesh line
        assert broken - healthy > 20, (v, healthy, broken)


@pytest.mark.skipif(not GFD.is_dir(), reason=f"GFD recordings not found at {GFD} "
                    "(set GEARPIPE_DATA to the folder that holds gfd/)")
def test_meta_matches_read_gfd(twin):
    from gearpipe.io import read_gfd

    real = read_gfd(GFD, fs=None, channels=("a1",), loads=list(LOADS), window=4300)
    window_cols = {"parent_signal_id", "window_index", "start_sample"}
    assert set(real.meta.columns) - window_cols <= set(twin.meta.columns)
    assert list(twin.meta.columns[:len(real.meta.columns) - len(window_cols)]) == \
        [c for c in real.meta.columns if c not in window_cols]
    assert set(real.meta.condition) == set(twin.meta.condition)
    assert set(real.meta.fault_type) == set(twin.meta.fault_type)
    for col in ("fault_type", "severity", "load", "condition", "speed_hz", "mesh_hz", "z1"):
        pairs = lambda m: set(map(tuple, m[["fault_type", col]].astype(str).to_numpy()))  # noqa: E731
        assert pairs(real.meta) == pairs(twin.meta), col
    # the slip model follows the recording's samples_per_rev within half a sample
    real_spr = real.meta.groupby("load").samples_per_rev.mean()
    twin_spr = twin.meta.groupby("load").samples_per_rev.mean()
    np.testing.assert_allclose(twin_spr, real_spr, atol=0.5)


def test_is_the_generator_run_on_the_twin_config():
    twin = simulate_gfd_twin(loads=[50], repetitions=1, n_samples=256, seed=3)
    cfg = twin_config()
    cfg.update(seed=_load_seed(3, 50), n_samples=256, repetitions=1, speeds=[gfd_slip_speed(50)],
               loads=[gfd_load_torque(50)])
    plain = generate_batch(cfg, progress=False)
    np.testing.assert_array_equal(twin.signals, plain.signals)
    np.testing.assert_array_equal(twin.meta.torque_nm, plain.meta.load)
    # without slip every load runs at 30 Hz (less the 0.03 % speed scatter): 430 samples per revolution
    flat = simulate_gfd_twin(loads=[90], repetitions=1, n_samples=128, slip=False)
    np.testing.assert_allclose(flat.meta.samples_per_rev, 430.0, atol=0.6)
    assert flat.info["per_load"][0]["speed_hz"] == 30.0


@pytest.mark.parametrize("kwargs, match", [
    ({"loads": [5.5]}, "load 5.5"),
    ({"loads": [-10]}, "load -10"),
    ({"loads": [0, 110]}, "load 110"),
    ({"loads": ["50"]}, "load '50'"),
    ({"loads": [True]}, "load True"),
    ({"loads": []}, "'loads' is empty"),
    ({"loads": [10, 10]}, r"\[10\] more than once"),
    ({"repetitions": 0}, "'repetitions'"),
    ({"repetitions": 1.5}, "'repetitions'"),
    ({"n_samples": 10}, "'n_samples'"),
    ({"seed": -1}, "'seed'"),
    ({"slip": "yes"}, "'slip'"),
    ({"config": {"seed": 1}}, r"may not set \['seed'\]"),
    ({"config": {"loads": [5.0]}}, r"may not set \['loads'\]"),
    ({"config": {"bogus": 1}}, "Unknown configuration key"),
    ({"config": {"pair": {"z1": 20}}}, "32:80"),
    ({"config": {"fs": -1.0}}, "'fs'"),
    ({"config": [1, 2]}, "'config' must be a dict"),
])
def test_bad_arguments_raise(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        simulate_gfd_twin(**kwargs)
