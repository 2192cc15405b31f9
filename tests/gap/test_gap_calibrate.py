"""Calibration, ranking and diagnosis of candidate effects on a withheld effect."""
import itertools

import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import ParameterError
from gearpipe.gap import AdditiveNoise, MainsInterference, SensorBandLimit
from gearpipe.gap._calibrate import (
    Calibration,
    calibrate_effect,
    diagnose_effects,
    gap_score,
    rank_effects,
)
from gearpipe.simulate import default_config, generate_batch

BUDGET = 40


def cheap_features(batch):
    """Six log-spaced spectral-band log powers, log RMS and kurtosis (numpy only)."""
    x = np.asarray(batch.signals, dtype=float)
    x = x - x.mean(axis=-1, keepdims=True)
    P = np.abs(np.fft.rfft(x * np.hanning(x.shape[-1]), axis=-1)) ** 2
    edges = np.geomspace(2, P.shape[-1], 7).astype(int)
    bands = [np.log10(P[:, a:b].mean(axis=-1) + 1e-300) for a, b in itertools.pairwise(edges)]
    rms = np.sqrt((x**2).mean(axis=-1))
    return np.column_stack(bands + [np.log10(rms), (x**4).mean(axis=-1) / rms**4])


@pytest.fixture(scope="module")
def sim():
    cfg = default_config()
    cfg.update(n_samples=1024, speeds=[30.0], loads=[30.0], repetitions=10, severities=[0.0, 0.5],
               model="1dof", warmup=0.005)
    return generate_batch(cfg, progress=False)


@pytest.fixture(scope="module")
def real(sim):
    """The 'recording': the simulation plus a hidden AdditiveNoise(snr_db=10)."""
    return cheap_features(AdditiveNoise(snr_db=10.0).apply(sim, random_state=1))


@pytest.fixture(scope="module")
def diagnosis(sim, real):
    return diagnose_effects([AdditiveNoise(), MainsInterference(), SensorBandLimit()], sim, real,
                            feature_fn=cheap_features, budget=BUDGET, random_state=0)


@pytest.fixture(scope="module")
def loo(sim):
    """Hidden mains pick-up, left out of the candidates: neither noise nor the sensor chain makes lines.

    (Leaving the noise out of the noise case is no test on these 8 coarse features: a comb of 20
    equal mains harmonics removes 0.59 [0.50, 0.66] of that gap, a partial mimic at the threshold.)
    """
    real = cheap_features(MainsInterference(amplitude=0.5, n_harmonics=3).apply(sim, random_state=1))
    return diagnose_effects([AdditiveNoise(), SensorBandLimit()], sim, real,
                            feature_fn=cheap_features, budget=BUDGET, random_state=0)


def test_gap_score_zero_for_same_distribution_and_scale_fixed_by_real():
    rng = np.random.default_rng(0)
    Xr = rng.normal(size=(60, 4))
    near = gap_score(rng.normal(size=(60, 4)), Xr)
    far = gap_score(rng.normal(1.5, 1.0, size=(60, 4)), Xr)
    assert abs(near) < 0.05 < far
    # rescaling both tables by the same factor does not change the score
    assert gap_score(3 * Xr[:30], 3 * Xr[30:]) == pytest.approx(gap_score(Xr[:30], Xr[30:]))
    auc = gap_score(rng.normal(3.0, 1.0, size=(60, 4)), Xr, measure="auc")
    assert 0.4 < auc <= 0.5


def test_top1_is_the_hidden_effect(diagnosis):
    ranking = diagnosis["ranking"]
    assert isinstance(ranking, pd.DataFrame)
    assert list(ranking.columns[:7]) == ["effect", "params", "score_before", "score_after", "shrinkage",
                                         "shrinkage_low", "shrinkage_high"]
    assert ranking["shrinkage"].is_monotonic_decreasing
    top = ranking.iloc[0]
    assert top["effect"] == "AdditiveNoise"
    assert abs(top["params"]["snr_db"] - 10.0) <= 3.0
    assert top["shrinkage"] > 0.7
    assert top["significant"] and top["shrinkage_low"] < top["shrinkage_high"]
    assert diagnosis["best"] == "AdditiveNoise"
    assert diagnosis["residual_score"] == pytest.approx(top["score_after"])
    assert diagnosis["residual_score"] < 0.3 * diagnosis["baseline_score"]
    assert not ranking["significant"].iloc[1:].any()


def test_leave_one_out_is_unexplained(loo):
    assert loo["best"] == "unexplained"
    assert loo["params"] == {} and loo["residual_score"] == loo["baseline_score"]
    assert not loo["ranking"]["significant"].any()


def test_deterministic(sim, real):
    a = calibrate_effect(AdditiveNoise(), sim, real, feature_fn=cheap_features, budget=12, random_state=3)
    b = calibrate_effect(AdditiveNoise(), sim, real, feature_fn=cheap_features, budget=12, random_state=3)
    assert isinstance(a, Calibration) and a == b
    assert a.n_evals <= 12


def test_calibrated_params_within_bounds(diagnosis, loo):
    from gearpipe import gap

    for table in (diagnosis["ranking"], loo["ranking"]):
        for name, params in zip(table["effect"], table["params"]):
            for key, (low, high) in getattr(gap, name).bounds.items():
                assert low <= params[key] <= high, (name, key, params[key])
    # integer parameters are fitted as integers
    sbl = loo["ranking"].set_index("effect").loc["SensorBandLimit", "params"]
    assert isinstance(sbl["bits"], int) and isinstance(sbl["filter_order"], int)


def test_input_effect_is_not_modified(sim, real):
    eff = AdditiveNoise(snr_db=20.0, colour=0.5)
    calibrate_effect(eff, sim, real, feature_fn=cheap_features, budget=5)
    assert eff.get_params() == {"snr_db": 20.0, "colour": 0.5}


def test_errors(sim, real):
    with pytest.raises(ParameterError, match="'effects' is empty"):
        rank_effects([], sim, real, feature_fn=cheap_features)
    with pytest.raises(ParameterError, match="same number of features"):
        rank_effects([AdditiveNoise()], sim, real[:, :5], feature_fn=cheap_features)
    with pytest.raises(ParameterError, match="same number of features"):
        calibrate_effect(AdditiveNoise(), sim, real[:, :5], feature_fn=cheap_features)
    with pytest.raises(ParameterError, match="more than once"):
        rank_effects([AdditiveNoise(), AdditiveNoise()], sim, real, feature_fn=cheap_features)
    with pytest.raises(ParameterError, match="Allowed values are 'mmd', 'auc' and 'wasserstein'"):
        gap_score(real, real, measure="mdd")
    with pytest.raises(ParameterError, match="'params'"):
        calibrate_effect(SensorBandLimit(), sim, real, feature_fn=cheap_features, params=["bitz"])
    with pytest.raises(TypeError, match="feature_fn"):
        calibrate_effect(AdditiveNoise(), sim, real, feature_fn=None)
    with pytest.raises(ParameterError, match="at least 1"):
        calibrate_effect(AdditiveNoise(), sim, real, feature_fn=cheap_features, budget=0)


def test_emulator_finds_the_narrow_basin_of_a_shaft_modulation(small_batches):
    """Depths and phase of a shaft modulation: in recorded standard deviations the basin of the true
    parameters is a few hundredths of the box wide.  With 80 evaluations the emulator found it from
    every one of 4 seeds (gap left 0.1-5 %, am1 within 0.004); Nelder-Mead from the best
    Latin-hypercube point left 68-76 % of the gap with the same 80 evaluations."""
    import functools

    from gearpipe.gap import ShaftModulation
    from gearpipe.gap._features import gap_features, input_samples_per_rev, max_revs

    sim, base = small_batches
    spr = input_samples_per_rev(sim)
    ff = functools.partial(gap_features, z1=20, samples_per_rev=int(0.9 * spr.min()),
                           n_revs=max_revs(sim.n_samples, spr), n_floor_bands=8)
    hidden = ShaftModulation(am1=0.447, am2=0.154, pm1=0.528, pm2=0.0, phase=2.04)
    real = ff(hidden.apply(base, random_state=1)).to_numpy()
    cal = calibrate_effect(ShaftModulation(), sim, real, feature_fn=ff, budget=80, random_state=0)
    assert cal.score_after < 0.15 * cal.score_before
    assert abs(cal.params["am1"] - 0.447) < 0.02


def test_auc_agreement_rejects_a_mimic_the_classifier_still_sees():
    """The MMD may shrink while a classifier still separates the two: the domain AUC must agree."""
    from gearpipe.gap._calibrate import auc_agrees

    gen = np.random.default_rng(4)
    Xr = gen.normal(size=(40, 4))
    mimic = gen.normal(size=(40, 4))
    mimic[:, 3] += 4.0  # one feature still far apart: AUC stays near 1
    assert not auc_agrees(mimic, Xr, 0.05, 20, 0.05, np.random.default_rng(0))
    assert auc_agrees(gen.normal(size=(40, 4)), Xr, 0.05, 20, 0.05, np.random.default_rng(0))
    assert auc_agrees(mimic, Xr, 0.8, 30, 0.05, np.random.default_rng(0))  # a large AUC shrinkage agrees


def test_local_search_ends_in_a_basin_narrower_than_the_emulator_resolves():
    """From a point a hundredth of the box off a basin a few thousandths wide, Nelder-Mead on the measure
    itself goes the rest of the way within its evaluations, and stops at the budget."""
    from gearpipe.gap._calibrate import _BudgetExhausted, _local_search

    centre, width = np.array([0.31, 0.62]), np.array([0.003, 0.01])
    cache, limit = {}, [3]

    def evaluate(u):
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        key = tuple(np.round(u, 12))
        if key not in cache:
            if len(cache) >= limit[0]:
                raise _BudgetExhausted
            cache[key] = (float(np.sum(((u - centre) / width) ** 2)), u, np.zeros((1, 1)))
        return cache[key]

    for u in ([0.32, 0.61], [0.35, 0.60], [0.30, 0.66]):  # where an emulator's search ended
        evaluate(u)
    start = min(v[0] for v in cache.values())
    limit[0] = 3 + 30
    _local_search(evaluate, cache)
    assert len(cache) == limit[0]
    assert min(v[0] for v in cache.values()) < 0.05 * start
    _local_search(evaluate, {})  # nothing evaluated: nothing to start from


class _LocalNoise(AdditiveNoise):
    """Additive noise whose calibration keeps half of its evaluations for the local search."""

    local_share = 0.5


def test_calibration_keeps_the_local_share_of_the_budget(sim, real, monkeypatch):
    """The emulator stops short of the budget by the effect's local share; the local search spends the rest."""
    from gearpipe.gap import _calibrate

    seen = []
    original = _calibrate._local_search

    def spy(evaluate, cache):
        seen.append(len(cache))
        original(evaluate, cache)

    monkeypatch.setattr(_calibrate, "_local_search", spy)
    cal = calibrate_effect(_LocalNoise(), sim, real, feature_fn=cheap_features, budget=12, random_state=0)
    assert seen == [6] and cal.n_evals == 12
    calibrate_effect(AdditiveNoise(), sim, real, feature_fn=cheap_features, budget=12, random_state=0)
    assert seen == [6]  # no local share: no local search


def test_final_point_prefers_the_near_best_fit_without_a_mean_shift():
    """Of two fits within 1 % of the plain gap of each other, the one whose means match the recording's is
    kept, even with the (slightly) larger MMD: a half-sd shift in two correlated features is what the domain
    classifier separates and the MMD hardly sees.  Farther apart, the smaller gap wins as before."""
    from gearpipe.gap._calibrate import _final_point, _mean_distance

    gen = np.random.default_rng(3)
    Xr = gen.normal(size=(24, 27))
    clean = gen.normal(size=(24, 27))
    shifted = clean.copy()
    shifted[:, :2] += 0.6
    assert _mean_distance(shifted, Xr) > _mean_distance(clean, Xr) + 0.3
    u_shift, u_clean = np.array([0.2]), np.array([0.8])
    cache = {(0.2,): (0.010, u_shift, shifted), (0.8,): (0.015, u_clean, clean),
             (0.5,): (0.5, np.array([0.5]), None)}  # a refused point never wins
    np.testing.assert_array_equal(_final_point(cache, Xr, score_before=1.0), u_clean)
    # beyond the tolerance (0.005 > 0.01 * 0.1) the smaller gap is kept
    np.testing.assert_array_equal(_final_point(cache, Xr, score_before=0.1), u_shift)
    # no gap to speak of: the smallest score
    np.testing.assert_array_equal(_final_point(cache, Xr, score_before=-1.0), u_shift)


class _ScannedNoise(AdditiveNoise):
    """AdditiveNoise with a scan that points at the hidden SNR, counting its calls."""

    calls = []

    def scan_start(self, sim_batch, real_batch):
        type(self).calls.append(real_batch.n_signals)
        return {"snr_db": 10.0}


def test_a_leading_candidate_with_a_scan_resumes_its_search_from_it(sim):
    # a starved search (2 evaluations a budget) ends far from the hidden 10 dB; the leader's scan puts it there
    real_batch = AdditiveNoise(snr_db=10.0).apply(sim, random_state=1)
    real = cheap_features(real_batch)
    kw = dict(feature_fn=cheap_features, budget=2, n_boot=10, refine=1, real_batch=real_batch, random_state=0)
    _ScannedNoise.calls = []
    lines = []
    scanned = rank_effects([_ScannedNoise(), MainsInterference()], sim, real, progress=lines.append,
                           **kw).set_index("effect")
    assert lines[-1].startswith("second look at _ScannedNoise from its scan (snr_db=10): removes")
    plain = rank_effects([AdditiveNoise(), MainsInterference()], sim, real, **kw).set_index("effect")
    assert _ScannedNoise.calls == [sim.n_signals]
    assert scanned.loc["_ScannedNoise", "n_evals"] == plain.loc["AdditiveNoise", "n_evals"] + 2
    assert scanned.loc["_ScannedNoise", "params"]["snr_db"] == pytest.approx(10.0, abs=0.3)
    assert abs(plain.loc["AdditiveNoise", "params"]["snr_db"] - 10.0) > 0.3
    assert scanned.loc["MainsInterference", "params"] == plain.loc["MainsInterference", "params"]


def test_leader_scans_no_candidate_that_does_not_lead_or_removes_too_little(sim):
    real_batch = MainsInterference(amplitude=0.5, n_harmonics=3).apply(sim, random_state=1)
    real = cheap_features(real_batch)
    kw = dict(feature_fn=cheap_features, budget=2, n_boot=10, refine=1, real_batch=real_batch, random_state=0,
              second_look="leader")
    _ScannedNoise.calls = []
    ranked = rank_effects([_ScannedNoise(), MainsInterference()], sim, real, **kw)
    assert ranked["effect"].iloc[0] == "MainsInterference" and _ScannedNoise.calls == []
    alone = rank_effects([_ScannedNoise()], sim, real, **kw)  # leads, but noise makes no lines
    assert alone["shrinkage"].iloc[0] < 0.5 and _ScannedNoise.calls == []


def test_second_look_all_by_default_scans_a_trailing_candidate_and_none_scans_nothing(sim):
    real_batch = MainsInterference(amplitude=0.5, n_harmonics=3).apply(sim, random_state=1)
    real = cheap_features(real_batch)
    kw = dict(feature_fn=cheap_features, budget=4, n_boot=10, refine=0, real_batch=real_batch, random_state=0)
    _ScannedNoise.calls = []
    ranked = rank_effects([_ScannedNoise(), MainsInterference()], sim, real, **kw)  # 'all', the default
    assert ranked["effect"].iloc[0] == "MainsInterference" and _ScannedNoise.calls == [sim.n_signals]
    assert ranked.set_index("effect").loc["_ScannedNoise", "n_evals"] == 8  # its budget, then one more
    noisy = AdditiveNoise(snr_db=10.0).apply(sim, random_state=1)
    rank_effects([_ScannedNoise()], sim, cheap_features(noisy), second_look="none", **dict(kw, real_batch=noisy))
    assert _ScannedNoise.calls == [sim.n_signals]
    with pytest.raises(ParameterError, match="second_look"):
        rank_effects([_ScannedNoise()], sim, real, second_look="first", **kw)
    from gearpipe.gap import diagnose_gap

    with pytest.raises(ParameterError, match="second_look"):
        diagnose_gap(sim, real_batch, second_look="first")
