"""predict on a run-up: the windows follow the shaft angle of the recording's own speed column."""
import numpy as np
import pandas as pd
import pytest

from gearpipe.cli._main import main
from gearpipe.features import DEFAULT_FEATURES, feature_table
from gearpipe.io import write_table
from gearpipe.order import angle_windows
from gearpipe.simulate import default_config, generate_batch


def _config(**changes):
    cfg = default_config()
    cfg.update({"model": "1dof", "n_samples": 8192, "loads": [30.0], "repetitions": 2, "severities": [0.0, 0.9],
                "warmup": 0.01, **changes})
    return cfg


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    root = tmp_path_factory.mktemp("runup")
    batch = generate_batch(_config(speeds=[20.0, 30.0, 40.0]), progress=False)
    settings = {k: v for k, v in DEFAULT_FEATURES.items() if k != "features"}
    table = feature_table(batch, features=DEFAULT_FEATURES["features"], progress=False, **settings)
    write_table(table, root / "train.parquet")
    uri = f"sqlite:///{root / 'mlflow.db'}"
    assert main(["train", str(root / "train.parquet"), "--register", "runup", "--tracking-uri", uri, "-q"]) == 0
    return root, uri


@pytest.mark.slow
def test_a_run_up_is_cut_in_revolutions_of_its_own_speed(logged, tmp_path, capsys):
    root, uri = logged
    capsys.readouterr()
    ramp = {"kind": "ramp", "start": 20.0, "end": 40.0, "t_end": None}
    # a recording the model never saw: other seed, a 1.6 s run-up through the training speeds, severe crack
    rec = generate_batch(_config(speeds=[ramp], repetitions=1, seed=7, n_samples=32768), progress=False)
    i = int(np.flatnonzero(rec.meta["severity"].to_numpy() == 1)[0])
    path = tmp_path / "runup.csv"
    pd.DataFrame({"acc": rec.signals[i], "speed": rec.speed[i]}).to_csv(path, index=False)
    code = main(["predict", str(path), "--model-uri", "models:/runup@current", "--column", "acc",
                 "--speed-column", "speed", "--fs", str(rec.fs), "--load", "30", "--tracking-uri", uri,
                 "--proba", "--out", str(tmp_path / "pred.csv")])
    assert code == 0
    assert "the recording as a whole: severity 1 (" in capsys.readouterr().out  # one verdict for the run-up
    out = pd.read_csv(tmp_path / "pred.csv")
    # as many windows as the angle windows of the recording's own speed profile give
    expected = angle_windows(rec.subset([i]), DEFAULT_FEATURES["window_revs"],
                             samples_per_rev=DEFAULT_FEATURES["samples_per_rev"], speed_source="speed")
    assert len(out) == expected.n_signals > 3
    # the window starts in seconds follow the run-up: later revolutions come faster
    gaps = np.diff(out["start_s"].to_numpy())
    assert gaps[-1] < 0.8 * gaps[0]
    assert (out["severity"] == 1).mean() > 0.8  # the cracked gear is recognised along the run-up


def test_speed_column_is_checked(logged, tmp_path, capsys):
    root, uri = logged
    path = tmp_path / "bad.csv"
    pd.DataFrame({"acc": np.random.default_rng(0).standard_normal(4096), "speed": -1.0}).to_csv(path, index=False)
    code = main(["predict", str(path), "--model-uri", "models:/runup@current", "--column", "acc",
                 "--speed-column", "speed", "--fs", "20480", "--load", "30", "--tracking-uri", uri])
    assert code == 1
    assert "--speed-column 'speed' must hold positive speeds" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # one speed source, not both
        main(["predict", str(path), "--model-uri", "m", "--speed", "30", "--speed-column", "speed", "--load", "0"])
