"""The whole diagnosis on a 'recording' with a hidden effect: verdict, localisation, leave-one-out, bad input."""
import dataclasses
import json
import warnings

import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.gap import GapDiagnosis, MainsInterference, diagnose_gap
from gearpipe.simulate import default_config, generate_batch

CANDIDATES = ["MainsInterference", "AdditiveNoise", "SensorBandLimit"]
MAINS_ORDER = 50.0 / 30.0  # 50 Hz on a 30 Hz shaft


@pytest.fixture(scope="module")
def batches():
    cfg = default_config()
    cfg.update(n_samples=4096, speeds=[30.0], loads=[30.0], repetitions=8, severities=[0.0, 0.5], model="1dof",
               warmup=0.005)
    sim = generate_batch(cfg, progress=False)
    base = generate_batch(dict(cfg, seed=1), progress=False)  # another seed: its own scatter
    real = MainsInterference(amplitude=0.5, n_harmonics=2).apply(base, random_state=2)
    return sim, real


@pytest.fixture(scope="module")
def diagnosis(batches):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return diagnose_gap(*batches, effects=CANDIDATES, budget=20, n_boot=30, random_state=0)


@pytest.fixture(scope="module")
def loo(batches):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return diagnose_gap(*batches, effects=CANDIDATES[1:], budget=20, n_boot=30, random_state=0)


def _band_holding(d, order):
    for name, ivs in d.spectra["bands"].items():
        ivs = [ivs] if isinstance(ivs, tuple) else ivs
        if any(lo <= order < hi for lo, hi in ivs):
            return name
    raise AssertionError(f"no band holds order {order}")


def test_names_the_hidden_effect_and_recovers_its_frequency(diagnosis):
    assert isinstance(diagnosis, GapDiagnosis) and diagnosis.explained
    assert diagnosis.verdict == "MainsInterference"
    assert diagnosis.effects[0]["params"]["amplitude"] == pytest.approx(0.5, rel=0.5)
    m = diagnosis.measures
    assert m.loc["mmd", "shrinkage"] > 0.5
    assert m.loc["mmd", "residual"] < 0.5 * m.loc["mmd", "baseline"]
    assert m.loc["mmd", "pvalue_baseline"] < 0.05


def test_locates_the_gap_at_the_mains_order(diagnosis):
    band = _band_holding(diagnosis, MAINS_ORDER)
    assert diagnosis.bands.iloc[0]["band"] == band
    top = diagnosis.bands.iloc[0]
    assert top["gap_db"] > 20 and abs(top["residual_gap_db"]) < 3  # the effect closes the band it opened
    assert diagnosis.localisation["features"].iloc[0]["feature"] == band
    # the explained band is no longer among the remaining parts
    assert band not in diagnosis.remaining["bands"]["band"].tolist()


def test_leave_one_out_is_unexplained_but_still_located(loo, diagnosis):
    assert loo.verdict == "unexplained" and not loo.explained and loo.effects == []
    assert (loo.measures["shrinkage"] == 0).all()
    assert loo.bands.iloc[0]["band"] == diagnosis.bands.iloc[0]["band"]
    assert loo.remaining["bands"].iloc[0]["band"] == diagnosis.bands.iloc[0]["band"]
    assert loo.combination.empty


def test_structured_result_is_json_writable(diagnosis):
    out = json.loads(json.dumps(diagnosis.to_dict()))
    assert out["verdict"] == "MainsInterference"
    assert {r["effect"] for r in out["ranking"]} == set(CANDIDATES)
    assert "MainsInterference" in diagnosis.summary()
    np.testing.assert_array_equal(diagnosis.spectra["orders"].shape, diagnosis.spectra["sim"].shape)


def test_bad_input(batches):
    sim, real = batches
    other = real.subset(np.arange(real.n_signals))
    other.meta["condition"] = "elsewhere"
    with pytest.raises(ParameterError, match="share no"):
        diagnose_gap(sim, other, effects=CANDIDATES[:1], budget=2)
    nofs = dataclasses.replace(sim, fs=None)
    with pytest.raises(ParameterError, match="sampling rate|fs"):
        diagnose_gap(nofs, real, effects=CANDIDATES[:1], budget=2)
    with pytest.raises(ParameterError, match="'measure'"):
        diagnose_gap(sim, real, measure="kl")
    z = real.subset(np.arange(real.n_signals))
    z.meta["mesh_hz"] = z.meta["speed_hz"] * 25
    with pytest.raises(ParameterError, match="mesh order"):
        diagnose_gap(sim, z, effects=CANDIDATES[:1], budget=2)


def test_two_seeds_of_one_design_have_no_significant_gap(small_batches):
    """A null case stops before calibrating: no effect named, no ranking, a 'no significant gap' headline."""
    lines = []
    sim, real = small_batches
    other_sensor = dataclasses.replace(real, channels=["acc_pinion_bearing"])
    mismatch = "channel 'acc_line_of_action' and the recording's 'acc_pinion_bearing' differ"
    with pytest.warns(UserWarning, match=mismatch):
        d = diagnose_gap(sim, other_sensor, budget=5, n_boot=20, progress=lines.append, random_state=0)
    assert d.status == d.verdict == "no significant gap" and not d.explained and d.effects == []
    assert d.ranking.empty and d.combination.empty
    assert d.measures.loc["mmd", "pvalue_baseline"] > 0.05
    assert d.headline.startswith("no significant gap") and lines and "no effect calibrated" in lines[-1]


def test_features_can_reach_every_usable_mesh_harmonic(small_batches):
    """n_harmonics='usable': the features cover the harmonics up to the usable order (a 1-DOF model rings at 7-11)."""
    from gearpipe.features import usable_harmonics

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        d = diagnose_gap(*small_batches, n_harmonics="usable", budget=2, n_boot=10, random_state=0)  # null: no fit
    s = d.settings
    assert s["second_look"] == "all"  # recorded in the report's settings
    expected = len(usable_harmonics(s["z1"], s["samples_per_rev"], sidebands=(3.5,)))
    assert s["features"]["n_harmonics"] == expected >= 10
    cols = set(d.sim_features.columns)
    assert {f"mesh{expected}", f"mesh{expected}_sb3"} <= cols and f"mesh{expected + 1}" not in cols
    with pytest.raises(ParameterError, match="n_harmonics"):
        diagnose_gap(*small_batches, n_harmonics="all", budget=2, n_boot=10)


def test_gap_feature_settings_are_the_diagnosis_features(batches, diagnosis):
    from gearpipe.gap import gap_feature_settings

    assert gap_feature_settings(*batches) == diagnosis.settings["features"]
