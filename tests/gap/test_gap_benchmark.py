"""A small version of ``gearpipe gap benchmark``: hidden effects found, left-out effects flagged.

12 signals a side and a budget of 20 are far below the full benchmark's; at this size the
diagnosis names about a third of the hidden effects (the README gives the full run). The two
cases here are ones it gets right at this size: a regression in the calibration, the ranking,
the verdict or the leave-one-out logic turns them wrong.
"""
import mlflow
import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.gap._benchmark import (
    TARGETS,
    format_benchmark,
    gap_benchmark,
    log_benchmark,
    summarise_benchmark,
)
from gearpipe.tracking import Tracker

HIDDEN = ["AdditiveNoise", "ToothProfileErrors"]
#: Candidates: the hidden effects and the ones that mimicked them best in the full benchmark (best other).
CANDIDATES = HIDDEN + ["BacklashRattle", "ShaftModulation", "BearingTone"]


@pytest.fixture(scope="module")
def batches(small_batches):
    return small_batches


@pytest.fixture(scope="module")
def cases(batches):
    # the hidden effects and their closest mimics as candidates (the whole library costs 3 times as much;
    # the in-model ones re-simulate: test_gap_inmodel.py)
    return gap_benchmark(*batches, effects=HIDDEN, strengths=(2,), seeds=(0,), budget=20, n_boot=20,
                         candidates=CANDIDATES)


def test_independent_recording_base(batches):
    sim, real = batches
    assert sim.n_signals == real.n_signals == 12
    assert not (sim.signals == real.signals).all()  # another seed, another scatter


def test_hidden_effects_are_named_and_left_out_ones_flagged(cases):
    assert list(cases["effect"]) == HIDDEN
    assert cases["named"].all(), cases[["effect", "verdict"]]
    # named: the classifier agreed and no new gap opened (what the row says of a refusal)
    assert cases["true_auc_agrees"].all() and (cases["true_new_gaps"] == "").all()
    assert cases["true_shrinkage_auc"].notna().all()
    assert (cases["shrinkage_mmd"] > 0.7).all()
    assert cases["loo_flagged"].all(), cases[["effect", "loo_verdict", "best_other_low"]]
    assert cases["located"].all()
    assert (cases["param_error"] < 0.1).all()


def test_summary_and_table(cases, tmp_path):
    summary, per_effect = summarise_benchmark(cases)
    assert summary["top1_rate"] == cases["named"].mean()
    assert set(summary["passed"]) == set(TARGETS)
    assert list(per_effect.index) == HIDDEN
    text = format_benchmark(cases)
    assert "top1_rate" in text and "ToothProfileErrors" in text
    tr = Tracker(f"sqlite:///{tmp_path}/mlflow.db", "bench-test")
    run_id = log_benchmark(cases, tr, params={"budget": 20})
    run = mlflow.MlflowClient(tracking_uri=tr.uri).get_run(run_id)
    assert run.data.metrics["top1_rate"] == pytest.approx(summary["top1_rate"])
    assert run.data.params["budget"] == "20"


def test_errors(batches):
    with pytest.raises(ParameterError, match="cannot be hidden"):
        gap_benchmark(*batches, effects=["NoSuchEffect"])
    with pytest.raises(ParameterError, match="strengths"):
        gap_benchmark(*batches, effects=["AdditiveNoise"], strengths=(4,))
    with pytest.raises(ParameterError, match="second_look"):
        gap_benchmark(*batches, effects=["AdditiveNoise"], second_look="first")


def test_parallel_cases_give_the_serial_table(batches):
    # a cheap benchmark (two candidates, a small budget): the property is the dispatch, not the diagnosis
    kw = dict(effects=["AdditiveNoise"], strengths=(1, 2), seeds=(0,), budget=3, n_boot=10,
              candidates=["AdditiveNoise", "TransmissionPath"])
    serial = gap_benchmark(*batches, **kw)
    parallel = gap_benchmark(*batches, n_jobs=2, **kw)
    assert list(serial["strength"]) == [1, 2]
    cols = [c for c in serial.columns if c != "seconds"]
    assert parallel[cols].equals(serial[cols])


def test_null_control_answers_no_significant_gap():
    from gearpipe.gap._benchmark import control_benchmark, format_controls, summarise_controls

    grid = {"n_samples": 4096, "speeds": [30.0], "loads": [30.0], "severities": [0.0, 0.5], "model": "1dof",
            "warmup": 0.005}  # the repetitions follow from the size
    controls = control_benchmark(sizes=(12,), cases=("null",), budget=5, n_boot=20, config=grid)
    assert controls[["case", "n_side", "status", "named"]].values.tolist() == [["null", 12, "no significant gap",
                                                                                  False]]
    rates = summarise_controls(controls)
    assert rates.loc[12, "false_named_rate"] == 0.0 and rates.loc[12, "null_no_gap_rate"] == 1.0
    assert "false-named rate" in format_controls(controls)
    with pytest.raises(ParameterError, match="multiples"):
        control_benchmark(sizes=(13,), cases=("null",))
    with pytest.raises(ParameterError, match="Unknown control"):
        control_benchmark(cases=("nothing",))
    # severities given per fault type: 3 levels of 2 fault types at one condition are 5 groups, not 3
    per_type = {"fault_types": ["crack", "chip"], "severities": {"crack": [0.0, 0.5, 0.8], "chip": [0.0, 0.1, 0.2]},
                "speeds": [30.0], "loads": [30.0]}
    with pytest.raises(ParameterError, match="multiples of the 5"):
        control_benchmark(sizes=(12,), cases=("null",), config=per_type)


def test_in_model_cases_are_not_counted_as_false_namings():
    """An in-model case should name its candidate: the false-named rate counts the controls alone."""
    import pandas as pd

    from gearpipe.gap._benchmark import IN_MODEL_CASES, summarise_controls

    rows = pd.DataFrame({"case": ["null", "notch", "tip_relief"], "n_side": [36, 36, 36],
                         "named": [False, False, True], "no_gap": [True, False, False],
                         "expected": ["", "", IN_MODEL_CASES["tip_relief"][1]]})
    assert summarise_controls(rows).loc[36, "false_named_rate"] == 0.0
    rows.loc[1, "named"] = True
    assert summarise_controls(rows).loc[36, "false_named_rate"] == 0.5


@pytest.fixture(scope="module")
def tiny_grid():
    """The benchmark grid with one repetition (2 signals): cheap to simulate."""
    from gearpipe.gap._benchmark import BENCHMARK_CONFIG
    from gearpipe.simulate import default_config

    cfg = default_config()
    cfg.update(dict(BENCHMARK_CONFIG, repetitions=1))
    return cfg


def test_relief_cases_simulate_their_truth(tiny_grid):
    """Both relief cases' 'recordings' are simulated with the relief of IN_MODEL_TRUTH, and differ."""
    from gearpipe.gap._benchmark import IN_MODEL_CASES, IN_MODEL_TRUTH, _control_recording
    from gearpipe.simulate import generate_batch

    base = generate_batch(dict(tiny_grid, seed=1), progress=False)
    out = {}
    for case in ("tip_relief", "tip_relief_small"):
        assert IN_MODEL_CASES[case][1] == "MeshTipRelief"
        out[case] = _control_recording(case, base, tiny_grid, 0)
        relief = out[case].info["generator"]["relief"]
        assert relief["amount"] == pytest.approx(IN_MODEL_TRUTH[case]["amount_um"] * 1e-6)
        assert relief["length"] == pytest.approx(IN_MODEL_TRUTH[case]["length_mm"] * 1e-3)
    assert not (out["tip_relief"].signals == out["tip_relief_small"].signals).all()


def test_relief_errors_and_the_length_out_of_load(tiny_grid):
    """Signed errors of a relief fit: exact at the truth; along the ridge the amount is off, r (1 - delta/S) is not."""
    from gearpipe.gap._benchmark import IN_MODEL_TRUTH, _in_model_errors, _out_of_load_error
    from gearpipe.gap._inmodel import _active_half, _static_deflection
    from gearpipe.simulate import generate_batch

    sim = generate_batch(dict(tiny_grid, seed=0), progress=False)
    gen = sim.info["generator"]
    half, delta = _active_half(gen), _static_deflection(gen, sim.meta)
    truth = IN_MODEL_TRUTH["tip_relief"]
    at_truth = {"amount_um": truth["amount_um"], "length_fraction": truth["length_mm"] * 1e-3 / half}
    assert _in_model_errors("tip_relief", at_truth, sim) == pytest.approx({"amount_um": 0.0, "length_mm": 0.0})
    assert _out_of_load_error("tip_relief", at_truth, sim) == pytest.approx(0.0, abs=1e-12)
    # the amount doubled, the length chosen to keep the tip out of load over the same r (1 - delta/S)
    S2 = 2 * truth["amount_um"]
    kept = truth["length_mm"] * 1e-3 * (1 - delta / (truth["amount_um"] * 1e-6)) / (1 - delta / (S2 * 1e-6))
    ridge = {"amount_um": S2, "length_fraction": kept / half}
    errors = _in_model_errors("tip_relief", ridge, sim)
    assert errors["amount_um"] == pytest.approx(1.0)
    assert errors["length_mm"] == pytest.approx(kept * 1e3 / truth["length_mm"] - 1) and errors["length_mm"] < 0
    assert _out_of_load_error("tip_relief", ridge, sim) == pytest.approx(0.0, abs=1e-12)
    # a fitted amount below the deflection has no length out of load
    small = {"amount_um": 0.5 * delta * 1e6, "length_fraction": 0.4}
    assert np.isnan(_out_of_load_error("tip_relief_small", small, sim))
    assert np.isnan(_out_of_load_error("model_6dof", {"model_index": 3}, sim))


def test_refusal_names_the_failed_tests():
    """The control table says which test of the decision rule refused the top-ranked candidate."""
    import pandas as pd

    from gearpipe.gap._benchmark import _refusal

    row = {"effect": "MeshTipRelief", "significant": False, "shrinkage_low": 0.86, "new_gaps": [],
           "auc_agrees": False, "auc_before": 0.999, "auc_after": 0.95, "shrinkage_auc": 0.1}
    text = _refusal(pd.DataFrame([row]), 0.5)
    assert text == "the domain AUC disagrees (0.999 -> 0.950: 10% of its excess over 0.5 removed)"
    text = _refusal(pd.DataFrame([dict(row, shrinkage_low=0.3, auc_agrees=True, new_gaps=["kurtosis"])]), 0.5)
    assert text == "MMD lower end 0.30 <= 0.5; opens new gaps in ['kurtosis']"
    assert _refusal(pd.DataFrame([dict(row, significant=True)]), 0.5) == ""
    assert _refusal(pd.DataFrame(columns=list(row)), 0.5) == ""
