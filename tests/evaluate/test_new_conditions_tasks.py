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


class _Stop(Exception):
    pass


def _settings_of_run(monkeypatch, argv):
    """The table settings and cache path main() hands to _table for ``argv`` (nothing computed)."""
    mod = _bench()
    seen = {}

    class Batch:
        n_signals, n_samples = 4, 1024

    def table(name, batch, settings, cache, jobs, progress):
        seen.update(settings=settings, path=mod._table_path(name, batch, settings, cache))
        raise _Stop

    monkeypatch.setattr(mod, "_simulated", lambda *a, **k: Batch())
    monkeypatch.setattr(mod, "_check_windows", lambda *a: None)
    monkeypatch.setattr(mod, "_table", table)
    try:
        mod.main(["--sets", "hard", "--no-progress", *argv])
    except _Stop:
        pass
    return seen["settings"], seen["path"]


def test_the_window_options_reach_the_table_settings_and_its_cache_key(monkeypatch):
    from gearpipe.features import DEFAULT_FEATURES

    settings, path = _settings_of_run(monkeypatch, [])
    # without the options the run's settings (so the cached tables) are the default's
    assert settings == {k: v for k, v in DEFAULT_FEATURES.items() if k != "features"}
    assert _settings_of_run(monkeypatch, ["--hop-revs", str(DEFAULT_FEATURES["window_revs"])])[1] == path
    longer, longer_path = _settings_of_run(monkeypatch, ["--window-revs", "8", "--hop-revs", "2"])
    assert longer["window_revs"] == 8 and longer["hop_revs"] == 2
    assert longer_path != path
    other_hop = _settings_of_run(monkeypatch, ["--window-revs", "8", "--hop-revs", "4"])[1]
    assert len({path, longer_path, other_hop}) == 3


def test_the_table_is_cut_with_the_run_window(monkeypatch, tmp_path):
    import gearpipe.features

    mod = _bench()
    calls = []

    def fake(batch, **kw):
        calls.append(kw)
        return pd.DataFrame({"x": [float(kw["window_revs"])]})

    class Batch:
        n_signals, n_samples = 4, 1024

    monkeypatch.setattr(gearpipe.features, "feature_table", fake)
    a = mod._table("hard", Batch(), mod.table_settings(8, 2), tmp_path, 1, False)
    b = mod._table("hard", Batch(), mod.table_settings(16, 4), tmp_path, 1, False)
    assert [(c["window_revs"], c.get("hop_revs")) for c in calls] == [(8, 2), (16, 4)]
    assert a["x"].iloc[0] == 8 and b["x"].iloc[0] == 16 and len(list(tmp_path.glob("*.parquet"))) == 2
    mod._table("hard", Batch(), mod.table_settings(8, 2), tmp_path, 1, False)  # read from its own cache
    assert len(calls) == 2


def test_records_too_short_for_the_window_stop_with_the_set_named():
    import pytest
    from gearpipe._validation import ParameterError
    from gearpipe.io import SignalBatch

    meta = pd.DataFrame([dict(signal_id="r0", recording_id="r0", fault_type="healthy", severity=0,
                              severity_value=0.0, speed_hz=20.0, load=10.0, mesh_hz=400.0, condition="c")])
    x = np.sin(2 * np.pi * 400 * np.arange(8192) / 20480.0)[None].astype(np.float32)  # 8 revolutions
    batch = SignalBatch(x, fs=20480.0, meta=meta)
    mod = _bench()
    mod._check_windows("default", batch, mod.table_settings(4, 2))
    with pytest.raises(ParameterError, match="set 'default'.*revs=8"):
        mod._check_windows("default", batch, mod.table_settings(8, 2))
    # with speed profiles only the signal covering the fewest revolutions is tracked, and it is the one named
    two = pd.concat([meta.assign(signal_id="fast", recording_id="fast", speed_hz=40.0), meta.assign(signal_id="slow")])
    t = np.arange(8192) / 20480.0
    x2 = np.stack([np.sin(2 * np.pi * 800 * t), np.sin(2 * np.pi * 400 * t)]).astype(np.float32)
    speed = np.stack([np.full(t.size, 40.0), np.full(t.size, 20.0)]).astype(np.float32)
    batch2 = SignalBatch(x2, fs=20480.0, meta=two.reset_index(drop=True), speed=speed)
    mod._check_windows("default", batch2, mod.table_settings(4, 2))
    with pytest.raises(ParameterError, match="set 'default'.*'slow' covers"):
        mod._check_windows("default", batch2, mod.table_settings(8, 2))


def test_repetitions_reach_the_simulation_and_its_cache_key(monkeypatch, tmp_path):
    import gearpipe.io
    import gearpipe.simulate

    mod = _bench()
    configs = []

    class Batch:
        meta = pd.DataFrame({"severity": [0, 1]})

    def fake(config, progress=True):
        configs.append(dict(config))
        return Batch()

    written = []
    monkeypatch.setattr(gearpipe.simulate, "generate_batch", fake)
    monkeypatch.setattr(gearpipe.io, "write_dataset", lambda batch, path: written.append(path))
    own = mod._simulated("default", False, False, tmp_path)
    more = mod._simulated("default", False, False, tmp_path, repetitions=4)
    assert configs[1]["repetitions"] == 4 and configs[0]["repetitions"] != 4
    assert len(set(written)) == 2  # another number of recordings is another cached set
    assert list(own.meta["label"]) == [0, 1] and more is not own


def test_configs_option_scores_the_named_ones_beside_those_the_summary_compares(monkeypatch):
    import gearpipe.evaluate
    import pytest

    mod = _bench()
    names = ["default", "projection none", "baseline: logreg on 7 raw statistics", "select none", "features paper"]
    monkeypatch.setattr(mod, "configurations", lambda table, default: {n: object for n in names})
    monkeypatch.setattr(mod, "tasks", lambda name, table: [("load out: load20", None, None, False)])
    monkeypatch.setattr(gearpipe.evaluate, "score_task",
                        lambda *a, **k: {"accuracy": 0.5, "recording_accuracy": 0.5})
    df = mod.run_set("hard", None, {}, only=["select none"])
    assert sorted(df["config"]) == sorted(["select none", *mod.ALWAYS_SCORED])
    assert len(mod.run_set("hard", None, {})) == len(names)
    with pytest.raises(SystemExit, match="unknown configuration.*'no such'"):
        mod.run_set("hard", None, {}, only=["no such"])
