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
