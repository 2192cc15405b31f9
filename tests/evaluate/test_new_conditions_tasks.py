"""The cross-condition benchmark's task list: whole recordings on each side, the ceiling within a condition."""
import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "new_conditions.py"


def _bench():
    spec = importlib.util.spec_from_file_location("new_conditions", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _table():
    rows = []
    for speed in ("speed15hz", "speed30hz", "speed45hz", "speedramp15-45hz"):
        for load in ("load20", "load60"):
            for label in range(3):
                for rep in range(2):
                    rid = f"{speed}-{load}-{label}-{rep}"
                    rows += [{"condition": f"{speed}_{load}", "label": label, "repetition": rep,
                              "recording_id": rid}] * 3
    return pd.DataFrame(rows)


def test_every_task_splits_whole_recordings_and_the_ceiling_stays_in_its_condition():
    table = _table()
    tasks = _bench().tasks("hard", table)
    kinds = pd.Series([name.split(":")[0] for name, *_ in tasks]).value_counts()
    assert kinds.to_dict() == {"same condition, other repetition": 8, "one condition": 7, "speed out": 4,
                               "load out": 2}
    for name, train, test, use_reference in tasks:
        assert train.any() and test.any(), name
        assert not set(table.loc[train, "recording_id"]) & set(table.loc[test, "recording_id"]), name
        if name.startswith("same condition"):
            assert not use_reference
            assert table.loc[train | test, "condition"].nunique() == 1
            assert set(table.loc[train, "repetition"]) == {0} and set(table.loc[test, "repetition"]) == {1}
        if name.startswith("one condition"):
            # from the middle constant speed at the first load, never from the run-up
            assert name.split(": ")[1].startswith("speed30hz_load20 ->"), name
            assert table.loc[train, "condition"].nunique() == 1


def test_gfd_tasks_are_the_two_load_directions():
    table = pd.DataFrame({"load": np.repeat(np.arange(0, 100, 10), 4), "recording_id": np.repeat(np.arange(10), 4)})
    tasks = _bench().tasks("gfd a1", table)
    assert [t[0] for t in tasks] == ["loads 0-40 -> 50-90", "loads 50-90 -> 0-40"]
    assert (tasks[0][1] == tasks[1][2]).all() and not (tasks[0][1] & tasks[0][2]).any()


def test_the_default_rule_ranks_by_the_mean_over_sets_among_configurations_that_keep_the_met_targets():
    rows = []
    # 'wide' scores higher everywhere but loses the main job's 40 Hz held out; 'fair' keeps every target
    for config, hard, speed40 in (("wide", 0.9, 0.90), ("fair", 0.5, 0.97), ("poor", 0.2, 0.99)):
        rows += [{"set": "default", "task": "speed out: speed40hz", "config": config, "accuracy": speed40},
                 {"set": "default", "task": "load out: load10", "config": config, "accuracy": 1.0},
                 {"set": "hard", "task": "speed out: speed15hz", "config": config, "accuracy": hard},
                 # the ceiling is not a cross-condition task: it must not count
                 {"set": "hard", "task": "same condition, other repetition: x", "config": config,
                  "accuracy": 1.0 - hard},
                 {"set": "gfd a1", "task": "loads 0-40 -> 50-90", "config": config, "accuracy": 1.0},
                 {"set": "gfd a2", "task": "loads 0-40 -> 50-90", "config": config, "accuracy": 0.6}]
    ranked = _bench().rank_configurations(pd.DataFrame(rows))
    assert list(ranked.index) == ["fair", "poor", "wide"]
    assert list(ranked["keeps targets"]) == [True, True, False]
    np.testing.assert_allclose(ranked.loc["fair", ["default", "hard", "gfd"]].astype(float), [0.985, 0.5, 0.8])
    np.testing.assert_allclose(ranked.loc["wide", "mean"], (0.95 + 0.9 + 0.8) / 3)
