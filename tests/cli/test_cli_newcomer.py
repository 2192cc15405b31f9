"""The newcomer's path: windows on features, --label, options checked before the work, quiet output."""
import warnings

import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import ParameterError
from gearpipe.cli._common import add_label, condition_values
from gearpipe.cli._main import main
from gearpipe.cli._output import command_output
from gearpipe.features import feature_settings
from gearpipe.io import read_table, write_dataset
from gearpipe.simulate import demo_signals


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("newcomer")
    batch = demo_signals(n_sets=4, random_state=0)  # 32 signals of 1024 samples, 4 frequencies as conditions
    return write_dataset(batch, root / "demo")


def test_features_cut_windows_and_record_them(dataset, tmp_path):
    out = tmp_path / "f.parquet"
    assert main(["features", str(dataset), "--method", "wpt", "--window", "512", "--hop", "256", "--out", str(out),
                 "--no-progress", "-q"]) == 0
    table = read_table(out)
    assert len(table) == 32 * 3  # (1024 - 512) / 256 + 1 windows per signal
    assert sorted(table["start_sample"].unique()) == [0, 256, 512]
    s = feature_settings(table)
    assert (s["window"], s["hop"], s["n_times"], s["method"]) == (512, 256, 512, "wpt")
    # a table keeps its windows: another --window on it is refused by name
    code = main(["evaluate", str(out), "--window", "1024", "--no-progress", "-q"])
    assert code == 2


def test_options_are_checked_before_any_feature_is_extracted(dataset, monkeypatch, capsys):
    import gearpipe.features as features

    def never(*a, **k):
        raise AssertionError("features were extracted before the options were checked")

    monkeypatch.setattr(features, "feature_table", never)
    for argv, message in [
        (["evaluate", str(dataset), "--by", "speed_nominal"], "--by 'speed_nominal'"),
        (["evaluate", str(dataset), "--protocol", "split", "--by", "speed_hz", "--train-conditions", "20",
          "--test-conditions", "25"], "value(s) ['25'] of 'speed_hz' are not in the data; it has 20, 40, 60, 80"),
        (["train", str(dataset), "--label", "fault_type,colour"], "'colour'"),
        (["transfer", str(dataset), "--ks", "0,1,1"], "distinct integers"),
        (["transfer", str(dataset), "--plot", "curve.pdf"], "ending in .png"),
        (["transfer", str(dataset), "--target", "domain=real"], "domain"),
    ]:
        assert main(argv + ["--tracking-uri", "sqlite:///:memory:", "-q"]) == 2, argv
        err = capsys.readouterr().err
        assert message in err and err.startswith("gearpipe "), (argv, err)


def test_condition_values_one_parser_for_every_command():
    meta = pd.DataFrame({"load": [0.0, 0.0, 50.0], "condition": ["a", "b", "a"]})
    assert condition_values(meta, "load", "0,50", "--train-conditions") == [0.0, 50.0]  # '0' is load 0.0
    assert condition_values(meta, "condition", "b", "--x") == ["b"]
    with pytest.raises(ParameterError, match=r"--x: value\(s\) \['c'\] of 'condition' .* it has a, b"):
        condition_values(meta, "condition", "a,c", "--x")


def test_label_joins_several_columns():
    table = pd.DataFrame({"fault_type": ["crack", "chip", "healthy"], "severity": [1, 1, 0]})
    name = add_label(table, "fault_type,severity")
    assert name == "fault_type+severity" and table[name].tolist() == ["crack/1", "chip/1", "healthy/0"]
    assert add_label(table, "severity") == "severity"


def test_evaluate_with_a_joined_label(dataset, tmp_path, capsys):
    import mlflow

    uri = f"sqlite:///{tmp_path / 'm.db'}"
    code = main(["evaluate", str(dataset), "--method", "wpt", "--window", "0", "--label", "fault_type,severity",
                 "--model", "logreg", "--no-projection", "--protocol", "split", "--by", "speed_hz",
                 "--train-conditions", "20,40,60", "--test-conditions", "80", "--tracking-uri", uri, "--jobs", "1",
                 "--no-progress", "-q"])
    assert code == 0
    client = mlflow.MlflowClient(tracking_uri=uri)
    (run,) = client.search_runs([client.get_experiment_by_name("gearpipe").experiment_id])
    assert run.data.params["label"] == "fault_type+severity"
    cm = pd.read_csv(client.download_artifacts(run.info.run_id, "confusion_matrix.csv", str(tmp_path)))
    assert {"healthy/0"} <= set(cm.columns) | set(cm.iloc[:, 0].astype(str))  # the classes are the joined values


def test_one_summary_per_kind_of_warning(capsys):
    with command_output("train", 0):
        for i in range(3):
            warnings.warn(f"value {i} out of range", UserWarning)
        warnings.warn("something else", RuntimeWarning)
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["gearpipe: UserWarning (3 times; the first shown): value 0 out of range",
                   "gearpipe: RuntimeWarning: something else"]
    with command_output("train", -1):
        warnings.warn("hidden", UserWarning)
    assert capsys.readouterr().err == ""


def test_twin_refuses_options_it_fixes(tmp_path, capsys):
    assert main(["simulate", "--twin", "gfd", "--out", str(tmp_path / "t"), "--speeds", "20", "-q"]) == 2
    assert "--twin gfd fixes the gear pair, faults and speed; drop --speeds" in capsys.readouterr().err
    assert not (tmp_path / "t").exists()
