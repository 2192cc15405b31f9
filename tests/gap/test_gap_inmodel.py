"""In-model candidates: effects applied by re-simulating the batch."""
import functools

import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.gap import (
    EFFECTS,
    IN_MODEL_EFFECTS,
    AdditiveNoise,
    DynamicModel,
    FaultGeometry,
    MeshBacklash,
    MeshDamping,
    MeshTipRelief,
    MeshToothErrors,
    calibrate_effect,
    diagnose_gap,
    gap_features,
)
from gearpipe.simulate import default_config, generate_batch

#: The grid of the session fixture ``small_batches`` (conftest.py): 12 signals a side, 2 classes, 1-DOF.
SMALL_GRID = {"n_samples": 4096, "speeds": [30.0], "loads": [30.0], "repetitions": 6, "severities": [0.0, 0.5],
              "model": "1dof", "warmup": 0.005}

#: A two-signal grid (healthy and cracked, one repetition): cheap to re-simulate.
TINY = dict(SMALL_GRID, repetitions=1)


@pytest.fixture(scope="module")
def tiny():
    cfg = default_config()
    cfg.update(TINY)
    return cfg, generate_batch(cfg, progress=False)


def test_registry_keeps_in_model_apart():
    assert set(IN_MODEL_EFFECTS) == {"MeshTipRelief", "MeshBacklash", "MeshDamping", "DynamicModel", "FaultGeometry",
                                     "MeshToothErrors"}
    assert not set(IN_MODEL_EFFECTS) & set(EFFECTS)
    assert all(cls.resimulates for cls in IN_MODEL_EFFECTS.values())


@pytest.mark.parametrize("name", sorted(IN_MODEL_EFFECTS))
def test_no_op_at_the_simulations_own_value(name, tiny):
    _, batch = tiny
    effect = IN_MODEL_EFFECTS[name]()
    effect.set_params(**effect.guess(batch, batch))
    out = effect.apply(batch)
    assert out is not batch and np.array_equal(out.signals, batch.signals)
    assert out.info["effects"][-1]["name"] == name and out.info["effects"][-1]["resimulated"]


def test_relief_equals_a_fresh_simulation_with_it(tiny):
    cfg, batch = tiny
    half = 0.5 * 14.481851650943584e-3  # half the active line of action of the default pair, m
    out = MeshTipRelief(amount_um=10.0, length_fraction=3e-3 / half).apply(batch)
    fresh = generate_batch(dict(cfg, relief={"amount": 10e-6, "length": 3e-3}), progress=False)
    scale = np.abs(fresh.signals).max()
    assert np.allclose(out.signals, fresh.signals, atol=1e-5 * scale)
    assert not np.allclose(out.signals, batch.signals, atol=1e-2 * scale)  # the relief changes the response
    assert out.info["generator"]["relief"]["amount"] == pytest.approx(10e-6)
    # a second in-model effect re-simulates with both changes; a subset re-simulates its own rows
    both = MeshDamping(damping_ratio=0.03).apply(out.subset([1]))
    assert both.info["generator"]["relief"]["amount"] == pytest.approx(10e-6)
    fresh2 = generate_batch(dict(cfg, relief={"amount": 10e-6, "length": 3e-3}, damping_ratio=0.03), progress=False)
    assert np.allclose(both.signals[0], fresh2.signals[1], atol=1e-5 * scale)


def test_tooth_errors_equal_a_fresh_simulation_with_them(tiny):
    cfg, batch = tiny
    out = MeshToothErrors(pitch_rms_um=3.0, seed=4).apply(batch)
    fresh = generate_batch(dict(cfg, tooth_errors={"pitch_rms_um": 3.0, "seed": 4}), progress=False)
    scale = np.abs(fresh.signals).max()
    assert np.allclose(out.signals, fresh.signals, atol=1e-5 * scale)
    assert not np.allclose(out.signals, batch.signals, atol=1e-2 * scale)
    # the simulation's own errors are no change (not simulated again), and guess starts there
    again = MeshToothErrors(**MeshToothErrors().guess(fresh, fresh), seed=4)
    assert again.pitch_rms_um == 3.0 and not again.changed(fresh.info["generator"])
    assert "pitch errors of 3 um RMS" in MeshToothErrors(pitch_rms_um=3.0).describe()


def test_model_switch_names_its_sensor(tiny):
    _, batch = tiny
    out = DynamicModel(model_index=3).apply(batch.subset([0]))
    assert out.channels == ["acc_pinion_bearing"] and batch.channels == ["acc_line_of_action"]
    assert out.info["generator"]["model"] == "6dof"
    assert DynamicModel(model_index=3).describe() == "the 6dof model"


def test_refusals(tiny):
    _, batch = tiny
    noisy = AdditiveNoise(snr_db=10.0).apply(batch, random_state=0)
    with pytest.raises(ParameterError, match="apply in-model effects first"):
        MeshBacklash(backlash_um=50.0).apply(noisy)
    import dataclasses

    recording = dataclasses.replace(batch, info={})
    with pytest.raises(ParameterError, match="simulated batches only"):
        MeshBacklash(backlash_um=50.0).apply(recording)
    with pytest.raises(ParameterError, match="'amount_um' must lie in"):
        MeshTipRelief(amount_um=-1.0).apply(batch)
    with pytest.raises(ParameterError, match="severities"):  # a size scale that merges two severities
        FaultGeometry(size_scale=2.0).apply(dict_grid_batch())


def dict_grid_batch():
    cfg = default_config()
    cfg.update(dict(TINY, severities=[0.0, 0.6, 0.9], n_samples=512))
    return generate_batch(cfg, progress=False).subset([0])


@pytest.mark.slow
def test_calibration_recovers_a_hidden_tip_relief(small_batches):
    """The issue's target: tip relief in the 'recording', the in-model candidate's parameters within 20 %."""
    sim, _ = small_batches
    cfg = default_config()
    cfg.update(SMALL_GRID)
    real = generate_batch(dict(cfg, seed=1, relief={"amount": 10e-6, "length": 3e-3}), progress=False)
    fn = functools.partial(gap_features, samples_per_rev=256)
    effect = MeshTipRelief()
    effect.search_rows = 6  # a cheap search on half of the signals; the final gap on all of them
    cal = calibrate_effect(effect, sim, fn(real), feature_fn=fn, budget=10, random_state=0)
    half = 0.5 * 14.481851650943584e-3
    assert cal.params["amount_um"] == pytest.approx(10.0, rel=0.2)
    assert cal.params["length_fraction"] * half == pytest.approx(3e-3, rel=0.2)
    assert cal.score_after < 0.2 * cal.score_before


@pytest.mark.slow
def test_diagnosis_names_the_model_and_says_resimulate():
    """A 6-DOF 'recording' against a 1-DOF simulation: DynamicModel named, 're-simulate with the 6dof model'."""
    cfg = default_config()
    cfg.update(dict(SMALL_GRID, repetitions=4))
    sim = generate_batch(cfg, progress=False)
    real = generate_batch(dict(cfg, seed=1, model="6dof"), progress=False)
    model = DynamicModel()
    model.search_rows = 4  # each of the five models tried on 4 signals, the final gap on all 16
    with pytest.warns(UserWarning, match="channel 'acc_line_of_action' and the recording's 'acc_pinion_bearing'"):
        d = diagnose_gap(sim, real, effects=[model], budget=6, n_boot=20, random_state=0)
    assert d.effects[0]["name"] == "DynamicModel" and d.effects[0]["params"]["model_index"] == 3
    assert "re-simulate with the 6dof model" in d.headline


@pytest.mark.slow
def test_calibration_recovers_hidden_tooth_errors(small_batches):
    """Pitch errors of 5 um RMS in the 'recording' (the same gear: the candidate's pattern), amount within 20 %."""
    sim, _ = small_batches
    cfg = default_config()
    cfg.update(SMALL_GRID)
    real = generate_batch(dict(cfg, seed=1, tooth_errors={"pitch_rms_um": 5.0}), progress=False)
    fn = functools.partial(gap_features, samples_per_rev=256)
    effect = MeshToothErrors()
    effect.search_rows = 4  # a cheap search on a third of the signals; the final gap on all of them
    cal = calibrate_effect(effect, sim, fn(real), feature_fn=fn, budget=8, random_state=0)
    assert cal.params["pitch_rms_um"] == pytest.approx(5.0, rel=0.2)
    assert cal.score_after < 0.2 * cal.score_before


def test_relief_ridge_keeps_the_length_out_of_load(tiny):
    """The ridge of a linear relief: amount halved and doubled, lengths around the one keeping r (1 - delta/S)."""
    from gearpipe.simulate import GearPair, mesh_stiffness

    cfg, batch = tiny
    gen = batch.info["generator"]
    pair = GearPair.from_dict(gen["pair"])
    k_mean = mesh_stiffness(pair, np.linspace(0, 2 * np.pi / pair.z1, 512, endpoint=False)).mean()
    delta = np.median(batch.meta['load']) / pair.base_radius2 / k_mean  # static mesh deflection, about 1.4 um
    half = 0.5 * (pair.end_of_contact - pair.start_of_contact)
    relief = MeshTipRelief(amount_um=10.0, length_fraction=3e-3 / half)
    groups = relief.ridge_points(gen, batch.meta)["amount_um"]
    assert [g[0]["amount_um"] for g in groups] == [5.0, 20.0]
    for fixed, free, (low, high) in groups:
        r2 = 0.5 * (low + high) * half  # the middle of the span searched
        assert free == "length_fraction"
        assert r2 * (1 - delta / (fixed["amount_um"] * 1e-6)) == pytest.approx(3e-3 * (1 - delta / 10e-6), rel=1e-9)
    assert "r(1 - delta/S) = 2.58 mm" in relief.describe(gen)
    # no ridge where the relief stays below the deflection, or for a parabolic relief
    assert relief.set_params(amount_um=1.0).ridge_points(gen, batch.meta) == {}
    assert MeshTipRelief(amount_um=10.0, kind="parabolic").ridge_points(gen, batch.meta) == {}


class _Product(MeshDamping):
    """A stand-in whose signals depend on the product a * b only (a ridge), or on a and b apart."""

    bounds = {"a": (0.1, 4.0), "b": (0.1, 4.0)}

    def __init__(self, a=1.0, b=1.0, apart=False, one_way=False):
        self.a = a
        self.b = b
        self.apart = apart
        self.one_way = one_way

    def apply(self, batch, *, random_state=None):
        import dataclasses

        x = np.asarray(batch.signals, dtype=float)
        tone = x.std() * np.sin(np.arange(x.shape[-1]))
        y = x * self.a * self.b if not self.apart else x * self.a + self.b * tone
        if self.one_way and self.a > 1.6:  # the ridge ends above a = 1.6
            y = y + 3 * self.a * tone
        return dataclasses.replace(batch, signals=y.astype(batch.signals.dtype))

    def ridge_points(self, config, meta=None):
        return {"a": [({"a": self.a * f}, "b", (0.1, 4.0)) for f in (0.5, 2.0)]}


def test_identification_check_follows_a_ridge(tiny):
    """One-at-a-time moves see a and b matter; along a * b = const the gap does not move: a is not identified.

    The one-way case also checks the ridge search: without it a would be marked identified (moving a up ends the
    ridge; with b fixed, moving a down changes the gap)."""
    from gearpipe.gap._calibrate import _score, unidentified_params

    def feats(b):
        x = np.asarray(b.signals, dtype=float)
        return np.column_stack([np.log(x.std(axis=-1)), np.log(np.abs(np.fft.rfft(x)[:, 1:40]).mean(axis=-1))])

    _, batch = tiny
    # a ridge both ways, none, and one way only (a = 1.5 cannot be told from 0.75 with b doubled)
    for apart, one_way, marked in ((False, False, ["a"]), (True, False, []), (False, True, ["a"])):
        truth = _Product(a=1.5, b=2.0, apart=apart, one_way=one_way)
        Xr = feats(truth.apply(batch))
        before, after = _score(feats(batch), Xr, "mmd", 0), _score(feats(truth.apply(batch)), Xr, "mmd", 0)
        assert unidentified_params(truth, batch, Xr, feats, "mmd", 0, 0, before, after) == marked


def test_relief_scan_finds_a_relief_about_the_static_deflection(small_batches, monkeypatch):
    """The mesh-line scan that starts a leading relief's second search, on a reduced grid around the truth.

    2 um over 3 mm (the static deflection is 1.39 um): 10 % off in either already leaves most of the gap.
    """
    import dataclasses

    from gearpipe.gap import _relief_scan

    monkeypatch.setattr(_relief_scan, "_COARSE_AMOUNTS", (1.0, 2.3, 5.0))
    monkeypatch.setattr(_relief_scan, "_COARSE_FRACTIONS", (0.35, 0.45, 0.55))
    monkeypatch.setattr(_relief_scan, "_FINE_AMOUNTS", 5)
    monkeypatch.setattr(_relief_scan, "_FINE_LENGTHS", 7)
    monkeypatch.setattr(_relief_scan, "_POLISH_STARTS", 1)
    monkeypatch.setattr(_relief_scan, "_POLISH_EVALS", 15)
    sim, _ = small_batches  # 6 signals per class a side: the recording's group means hold little scatter
    cfg = default_config()
    cfg.update(SMALL_GRID)
    real = generate_batch(dict(cfg, seed=1, relief={"amount": 2e-6, "length": 3e-3}), progress=False)
    start = MeshTipRelief().scan_start(sim, real)
    half = 0.5 * 14.481851650943584e-3
    assert start["amount_um"] == pytest.approx(2.0, rel=0.1)
    assert start["length_fraction"] * half == pytest.approx(3e-3, rel=0.05)
    # nothing to scan: a batch without the simulator's configuration, or one whose relief varies by class
    assert MeshTipRelief().scan_start(dataclasses.replace(sim, info={}), real) == {}
    by_class = dataclasses.replace(sim, info=dict(sim.info, generator=dict(sim.info["generator"], corrections=[{}])))
    assert MeshTipRelief().scan_start(by_class, real) == {}
