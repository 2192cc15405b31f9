"""A small version of ``gearpipe gap benchmark``: hidden effects found, left-out effects flagged.

12 signals a side and a budget of 20 are far below the full benchmark's; at this size the
diagnosis names about a third of the hidden effects (the README gives the full run). The two
cases here are ones it gets right at this size: a regression in the calibration, the ranking,
the verdict or the leave-one-out logic turns them wrong.
"""
import mlflow
import pytest

from gearpipe._validation import ParameterError
from gearpipe.gap import EFFECTS
from gearpipe.gap._benchmark import (
    TARGETS,
    format_benchmark,
    gap_benchmark,
    log_benchmark,
    summarise_benchmark,
)
from gearpipe.tracking import Tracker

HIDDEN = ["AdditiveNoise", "ToothProfileErrors"]


@pytest.fixture(scope="module")
def batches(small_batches):
    return small_batches


@pytest.fixture(scope="module")
def cases(batches):
    # the post-processing library as candidates (the in-model ones re-simulate: test_gap_inmodel.py)
    return gap_benchmark(*batches, effects=HIDDEN, strengths=(2,), seeds=(0,), budget=20, n_boot=20,
                         candidates=list(EFFECTS))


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


def test_parallel_cases_give_the_serial_table(batches, cases):
    parallel = gap_benchmark(*batches, effects=HIDDEN, strengths=(2,), seeds=(0,), budget=20, n_boot=20, n_jobs=2,
                             candidates=list(EFFECTS))
    cols = ["effect", "verdict", "shrinkage_mmd", "shrinkage_auc", "param_error", "loo_verdict"]
    assert parallel[cols].equals(cases[cols])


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
