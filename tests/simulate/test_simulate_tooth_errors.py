"""Per-tooth pitch and profile errors in the mesh: the transmission error e(t) of each tooth pair."""
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.simulate import Case, GearPair, ToothErrors, default_config, generate_batch, simulate_gear_vibration

#: 1-DOF, 30 Hz, no scatter: 0.4 s = 12 pinion (6 gear) revolutions, every shaft line on an FFT bin.
GRID = {"n_samples": 8192, "speeds": [30.0], "loads": [30.0], "repetitions": 1, "severities": [0.0],
        "model": "1dof", "warmup": 0.005, "scatter": {"phase": False}}


@pytest.fixture(scope="module")
def pair():
    return GearPair()


@pytest.fixture(scope="module")
def cfg():
    c = default_config()
    c.update(GRID)
    return c


def _errors(pair, **arrays):
    out = {k: np.zeros(z) for k, z in (("pinion_pitch", pair.z1), ("gear_pitch", pair.z2),
                                        ("pinion_profile", pair.z1), ("gear_profile", pair.z2))}
    out.update(arrays)
    return ToothErrors(**out)


def _lines(batch, freqs):
    """Amplitude spectrum (Hann) of the one signal at the given frequencies (all on bins)."""
    x = batch.signals[0].astype(float)
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size)))
    return np.array([spec[int(round(f * x.size / batch.fs))] for f in freqs])


def test_zero_errors_reproduce_the_simulation_exactly(cfg, pair):
    plain = generate_batch(cfg, progress=False)
    for spec in ({"pitch_rms_um": 0.0, "profile_rms_um": 0.0, "seed": 3},
                 {"pinion_pitch_um": [0.0] * pair.z1, "gear_profile_um": [0.0] * pair.z2}):
        assert np.array_equal(generate_batch(dict(cfg, tooth_errors=spec), progress=False).signals, plain.signals)


def test_quasi_static_deflection_follows_the_error_of_the_tooth_in_contact(pair):
    """At 2 Hz (mesh 40 Hz, far below the mesh resonance) the mesh deflection is F / k + e: while tooth 3 carries
    the load alone, the deflection is shifted by its pitch error plus its profile slope at the contact point."""
    pitch, slope = 5e-6, 4e-6
    pp, pf = np.zeros(pair.z1), np.zeros(pair.z1)
    pp[3], pf[3] = pitch, slope
    cases = [Case(speed=2.0, load=30.0), Case(speed=2.0, load=30.0, tooth_errors=_errors(pair, pinion_pitch=pp)),
             Case(speed=2.0, load=30.0, tooth_errors=_errors(pair, pinion_profile=pf))]
    res = simulate_gear_vibration(pair, cases, fs=4096.0, n_samples=2048, model="1dof", warmup=0.05)
    u = np.mod(res.angle[0], 2 * np.pi) / (2 * np.pi / pair.z1)  # mesh periods since tooth 0 entered
    single = (u > 3 + pair.contact_ratio - 1 + 0.05) & (u < 4 - 0.05)  # tooth 3 alone in contact
    others = (u > 5) | (u < 2)  # tooth 3 out of contact
    shift = res.dte[1] - res.dte[0]
    assert np.allclose(shift[single], pitch, rtol=2e-3)
    assert np.abs(shift[others]).max() < 1e-3 * pitch
    # the slope: e rises linearly along the active profile, -h/2 at the root end to +h/2 at the tip
    s = pair.start_of_contact + pair.base_radius1 * (u - 3) * (2 * np.pi / pair.z1)
    mid, active = 0.5 * (pair.start_of_contact + pair.end_of_contact), pair.end_of_contact - pair.start_of_contact
    expected = slope * (s - mid) / active
    assert np.allclose((res.dte[2] - res.dte[0])[single], expected[single], atol=2e-3 * slope)


def test_one_tooth_spacing_error_gives_shaft_sidebands_that_grow_with_it(cfg, pair):
    fm, f1, f2 = 600.0, 30.0, 15.0  # mesh, pinion and gear shaft frequencies, Hz
    sidebands = [fm + k * f1 for k in (-2, -1, 1, 2)] + [2 * fm + k * f1 for k in (-1, 1)]
    meshes = [fm, 2 * fm]
    plain = generate_batch(cfg, progress=False)
    out = {}
    for amount in (2.0, 4.0):
        pp = [0.0] * pair.z1
        pp[3] = amount
        out[amount] = generate_batch(dict(cfg, tooth_errors={"pinion_pitch_um": pp}), progress=False)
    base = _lines(plain, sidebands)
    two, four = _lines(out[2.0], sidebands), _lines(out[4.0], sidebands)
    assert np.all(two > 100 * base)  # no sidebands without errors (exactly periodic in the mesh)
    assert np.allclose(four / two, 2.0, rtol=0.02)  # linear in the amount
    assert np.allclose(_lines(out[4.0], meshes), _lines(plain, meshes), rtol=0.01)  # the mesh lines stay
    # a pinion tooth repeats once per pinion revolution: nothing at the gear's shaft order (half the pinion's)
    gear_sb = [fm - f2, fm + f2]
    gg = [0.0] * pair.z2
    gg[7] = 4.0
    gear = generate_batch(dict(cfg, tooth_errors={"gear_pitch_um": gg}), progress=False)
    assert np.all(_lines(gear, gear_sb) > 100 * _lines(out[4.0], gear_sb))
    assert np.all(_lines(gear, gear_sb) > 0.1 * _lines(out[4.0], sidebands[1:3]))


def test_random_pattern_is_seeded_and_scaled(pair):
    a = ToothErrors.from_config({"pitch_rms_um": 3.0, "profile_rms_um": 1.0, "seed": 5}, pair)
    b = ToothErrors.from_config({"pitch_rms_um": 6.0, "profile_rms_um": 0.0, "seed": 5}, pair)
    assert a.rms_um() == pytest.approx({"pinion_pitch": 3.0, "gear_pitch": 3.0, "pinion_profile": 1.0,
                                        "gear_profile": 1.0})
    assert np.allclose(b.pinion_pitch, 2 * a.pinion_pitch) and np.allclose(b.gear_pitch, 2 * a.gear_pitch)
    assert abs(a.pinion_pitch.mean()) < 1e-18
    other = ToothErrors.from_config({"pitch_rms_um": 3.0, "seed": 6}, pair)
    assert not np.allclose(other.pinion_pitch, a.pinion_pitch)
    pinion = ToothErrors.from_config({"pitch_rms_um": 3.0, "on": "pinion"}, pair)
    assert not pinion.gear_pitch.any() and pinion.revolutions(pair) == 1
    assert a.revolutions(pair) == 2  # 20:40: the pair repeats every gear revolution
    assert ToothErrors.from_config({"pitch_rms_um": 0.0}, pair) is None


@pytest.mark.parametrize("spec, match", [
    ({"pitch_rms": 3.0}, "Unknown 'tooth_errors' key"),
    ({"pitch_rms_um": -1.0}, "tooth_errors.pitch_rms_um' must lie in"),
    ({"pinion_pitch_um": [1.0, 2.0]}, "one value per tooth: 20 values"),
    ({"gear_profile_um": [0.0] * 39 + [float("nan")]}, r"gear_profile_um'\[39\]"),
    ({"on": "wheel"}, "tooth_errors.on"),
    ("3um", "must be None or a dict"),
])
def test_bad_tooth_errors_are_named(cfg, spec, match):
    with pytest.raises(ParameterError, match=match):
        generate_batch(dict(cfg, tooth_errors=spec), progress=False)


def test_gear_errors_start_anywhere_in_the_hunting_period(cfg):
    batch = generate_batch(dict(cfg, n_samples=512, repetitions=8, scatter={"phase": True},
                                tooth_errors={"pitch_rms_um": 1.0}), progress=False)
    revs = np.floor(batch.meta["phase"].to_numpy() / (2 * np.pi))
    assert set(revs) == {0.0, 1.0}
