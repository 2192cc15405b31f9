"""The controls of ``gearpipe gap benchmark``: seeds that give independent recordings, and the
out-of-library kinds (a foreign line series, a random load) built as described.

No diagnosis runs here (``_run_control`` is replaced by one that keeps the 'recordings'):
the diagnoses of the controls are tested in test_gap_benchmark.py and test_gap_benchmark_dask.py.
"""
import argparse
import hashlib

import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.gap import _benchmark
from gearpipe.gap._benchmark import CONTROL_CASES, IN_MODEL_CASES, _control_recording, control_benchmark
from gearpipe.gap._features import order_spectra

GRID = {"n_samples": 4096, "speeds": [30.0], "loads": [30.0], "severities": [0.0, 0.5], "model": "1dof",
        "warmup": 0.005}  # the repetitions follow from the size


def _digest(batch):
    return hashlib.sha1(np.ascontiguousarray(batch.signals).tobytes()).hexdigest()


@pytest.fixture(scope="module")
def kept(request):
    """control_benchmark at 8 a side, seeds 0 and 1, with a stand-in diagnosis that keeps the batches."""
    seen = []

    def keep(case, n, seed, sim, real, measure, budget, n_boot, effects=None, second_look="all"):
        seen.append((case, n, seed, sim, real))
        return {"case": case, "n_side": n, "seed": seed, "sim": _digest(sim), "real": _digest(real),
                "second_look": second_look}

    mp = pytest.MonkeyPatch()
    mp.setattr(_benchmark, "_run_control", keep)
    try:
        table = control_benchmark(sizes=(8,), cases=("null", "foreign_line", "random_am"), seeds=(0, 1),
                                  config=GRID, second_look="leader")
    finally:
        mp.undo()
    return table, seen


def test_two_seeds_give_two_rows_per_case_with_independent_recordings(kept):
    table, _ = kept
    assert len(table) == 6
    assert table.groupby(["case", "n_side"])["seed"].apply(sorted).tolist() == [[0, 1]] * 3
    for case, rows in table.groupby("case"):
        assert rows["sim"].nunique() == 2 and rows["real"].nunique() == 2, case  # another seed, another batch
    null = table[table["case"] == "null"]
    assert not set(null["sim"]) & set(null["real"])  # no seed's simulation is another seed's 'recording'


def test_every_case_has_a_seed_index_and_the_old_cases_keep_theirs():
    order = _benchmark._CASE_SEED_ORDER
    assert set(order) == set(CONTROL_CASES) | set(IN_MODEL_CASES)
    old = ("null", "square_law", "notch", "tip_relief", "model_6dof", "tooth_errors")
    assert [order[c] for c in old] == list(range(6))
    # the control kinds, which are counted together, never share one
    controls = [order[c] for c in CONTROL_CASES]
    assert len(set(controls)) == len(controls)


def test_foreign_lines_at_a_non_integer_order(kept):
    import dataclasses

    _, seen = kept
    case, n, seed, sim, real = next(s for s in seen if s[0] == "foreign_line" and s[2] == 0)
    base = next(s[4] for s in seen if s[0] == "null" and s[2] == 0)
    added = np.asarray(real.signals, float) - np.asarray(base.signals, float)
    amp, orders = order_spectra(dataclasses.replace(base, signals=added))
    power = amp**2
    at_lines = np.zeros(orders.size, dtype=bool)
    for h, amplitude in zip((1, 2, 3), (0.2, 0.1, 0.05)):  # the lines at 5.37, 10.74, 16.11, halving
        near = np.abs(orders - h * 5.37) <= 0.5
        at_lines |= near
        if h > 1:
            ratio = np.sqrt(power[:, near].sum(axis=1) / power[:, np.abs(orders - 5.37) <= 0.5].sum(axis=1))
            assert np.allclose(ratio, amplitude / 0.2, rtol=0.1), h
    assert (power[:, at_lines].sum(axis=1) > 0.99 * power.sum(axis=1)).all()  # nothing else added
    rms = np.sqrt(np.mean(np.asarray(base.signals, float) ** 2, axis=-1))
    assert np.allclose(np.sqrt(np.mean(added**2, axis=-1)) / rms, np.sqrt((0.2**2 + 0.1**2 + 0.05**2) / 2), rtol=0.1)


def test_random_load_modulates_without_a_period(kept):
    _, seen = kept
    case, n, seed, sim, real = next(s for s in seen if s[0] == "random_am" and s[2] == 0)
    base = next(s[4] for s in seen if s[0] == "null" and s[2] == 0)
    x, y = np.asarray(base.signals, float), np.asarray(real.signals, float)
    ok = np.abs(x) > 0.2 * np.abs(x).max(axis=-1, keepdims=True)
    g = np.where(ok, y / np.where(ok, x, 1.0) - 1, np.nan)
    assert np.allclose(np.nanstd(g, axis=-1), 0.3, rtol=0.25)  # depth 0.3 (RMS)
    assert not np.allclose(g[0][ok[0] & ok[1]], g[1][ok[0] & ok[1]], atol=0.05)  # drawn afresh per signal


def test_recordings_repeat_for_a_seed_and_differ_between_seeds(kept):
    _, seen = kept
    base = next(s[4] for s in seen if s[0] == "null" and s[2] == 0)
    cfg = {}
    for case in ("foreign_line", "random_am"):
        once, again = (_control_recording(case, base, cfg, 0) for _ in range(2))
        other = _control_recording(case, base, cfg, 2)  # seed 1's draws on the same base
        assert np.array_equal(once.signals, again.signals), case
        assert not np.allclose(once.signals, other.signals), case


def test_cli_passes_control_seeds(monkeypatch, capsys):
    from gearpipe.cli._main import main

    seen = {}

    def fake_controls(**kwargs):
        seen.update(kwargs)
        return _benchmark.pd.DataFrame()

    monkeypatch.setattr(_benchmark, "control_benchmark", fake_controls)
    monkeypatch.setattr(_benchmark, "format_controls", lambda ctrl: "")
    args = ["gap", "benchmark", "--no-hidden", "--controls", "null,foreign_line", "--no-tracking"]
    assert main(args) == 0
    assert seen["seeds"] == [0]  # the default: one seed, as before the option
    assert main(args + ["--control-seeds", "0,1,2"]) == 0
    assert seen["seeds"] == [0, 1, 2] and seen["cases"] == ["null", "foreign_line"]
    assert seen["second_look"] == "all"  # the default, as diagnose_gap's
    from gearpipe.cli._gap import _add_second_look
    from gearpipe.gap._calibrate import SECOND_LOOKS

    parser = argparse.ArgumentParser()
    _add_second_look(parser)
    option = parser._option_string_actions["--second-look"]
    assert tuple(option.choices) == SECOND_LOOKS and option.default == SECOND_LOOKS[0]
    assert main(args + ["--second-look", "leader"]) == 0
    assert seen["second_look"] == "leader"
    for bad in ("0,0", "-1", "a", ""):
        assert main(args + ["--control-seeds", bad]) == 2
        assert "--control-seeds must be" in capsys.readouterr().err


def test_unknown_case_is_refused():
    with pytest.raises(ParameterError, match="Unknown control"):
        control_benchmark(cases=("foreign",))
    with pytest.raises(ParameterError, match="second_look"):
        control_benchmark(cases=("null",), second_look="first")


def test_second_look_reaches_every_diagnosis(kept):
    table, _ = kept
    assert set(table["second_look"]) == {"leader"}


def test_false_named_rate_with_its_exact_upper_bound():
    import pandas as pd

    from gearpipe.gap._benchmark import summarise_controls

    def rows(n, k):
        return pd.DataFrame({"case": ["null"] * n, "n_side": [36] * n, "named": [True] * k + [False] * (n - k),
                             "no_gap": [False] * k + [True] * (n - k)})

    for n in (3, 58, 59):  # no false naming: the bound is 1 - 0.05^(1/n), below 5 % from 59 cases on
        r = summarise_controls(rows(n, 0)).loc[36]
        assert r["false_named"] == 0 and r["n_cases"] == n
        assert r["false_named_upper"] == pytest.approx(1 - 0.05 ** (1 / n))
        assert r["shown"] == (n >= 59) and r["passed"]
    r = summarise_controls(rows(20, 1)).loc[36]
    from scipy import stats  # one in 20: P(X <= 1) = 5 % at the bound

    assert stats.binom.cdf(1, 20, r["false_named_upper"]) == pytest.approx(0.05)
    assert r["false_named_rate"] == 0.05 and r["passed"] and not r["shown"]
    assert summarise_controls(rows(2, 2)).loc[36, "false_named_upper"] == 1.0


def test_in_model_cases_alone_give_no_rate_and_print():
    # a run of in-model cases only (they should name an effect) has no false-named rate to give, and says so
    import pandas as pd

    from gearpipe.gap._benchmark import format_controls, summarise_controls

    ctrl = pd.DataFrame({"case": ["tip_relief"], "n_side": [36], "seed": [0], "status": ["explained"],
                         "verdict": ["MeshTipRelief"], "pvalue_baseline": [0.005], "auc_baseline": [1.0],
                         "best": ["MeshTipRelief"], "best_low": [0.99], "named": [True], "no_gap": [False],
                         "expected": ["MeshTipRelief"]})
    assert summarise_controls(ctrl).empty
    text = format_controls(ctrl)
    assert "tip_relief" in text and "no control cases (in-model cases only)" in text
    mixed = pd.concat([ctrl, ctrl.assign(case="null", expected="", named=False, no_gap=True)], ignore_index=True)
    assert summarise_controls(mixed).loc[36, "n_cases"] == 1
