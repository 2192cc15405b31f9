"""train / evaluate / transfer / predict end to end, with a temporary MLflow store read back."""
import mlflow
import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import DataFormatError
from gearpipe.cli._main import main
from gearpipe.features import FEATURE_NAMES, extract_features
from gearpipe.io import write_table
from gearpipe.simulate import demo_signals
from gearpipe.tracking import Tracker, predict_table


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    root = tmp_path_factory.mktemp("learn")
    batch = demo_signals(n_sets=12, random_state=0)
    table = extract_features(batch, method="wpt", progress=False)
    write_table(table, root / "demo.parquet")
    return {"root": root, "uri": f"sqlite:///{root / 'mlflow.db'}", "batch": batch, "table": table}


def _client(work):
    return mlflow.MlflowClient(tracking_uri=work["uri"])


def _runs(work, command):
    exp = _client(work).get_experiment_by_name("gearpipe")
    return _client(work).search_runs([exp.experiment_id], filter_string=f"tags.`gearpipe.command` = '{command}'")


@pytest.fixture(scope="module")
def trained(work):
    code = main(["train", str(work["root"] / "demo.parquet"), "--model", "logreg", "--projection", "regression",
                 "--conditions", "--tracking-uri", work["uri"], "--no-progress"])
    assert code == 0
    (run,) = _runs(work, "train")
    return run


def test_train_logs_params_metrics_artifacts(work, trained):
    run = trained
    assert run.info.status == "FINISHED"
    assert run.data.params["model"] == "logreg" and run.data.params["projection"] == "regression"
    assert run.data.metrics["cv_accuracy"] > 0.85   # demo severities are separable; chance is 0.5
    assert len(run.data.tags["gearpipe.dataset_hash"]) == 16
    assert run.data.tags["gearpipe.code_version"].startswith("0.1.0")
    names = {a.path for a in _client(work).list_artifacts(run.info.run_id)}
    assert {"cv_confusion_matrix.png", "feature_scaler.pkl", "cv_accuracy_per_condition.csv"} <= names


def test_logged_model_predicts_from_features_and_raw_signals(work, trained):
    exp = _client(work).get_experiment_by_name("gearpipe")
    models = mlflow.MlflowClient(tracking_uri=work["uri"]).search_logged_models(experiment_ids=[exp.experiment_id])
    model = Tracker(work["uri"]).load_model(f"models:/{models[0].model_id}")
    table = work["table"]
    pred = model.predict(table)
    assert np.mean(pred == table["severity"].to_numpy()) > 0.9
    batch = work["batch"]
    raw = pd.DataFrame({"signal": list(batch.signals[:16]), "speed_hz": batch.meta.speed_hz[:16],
                        "load": batch.meta.load[:16]})
    np.testing.assert_array_equal(model.predict(raw), pred[:16])


def test_predict_table_names_missing_columns(work, trained):
    with pytest.raises(DataFormatError, match=r"lacks column\(s\) \['c1_rms'\]"):
        predict_table(None, work["table"].drop(columns="c1_rms"), list(FEATURE_NAMES))


def test_evaluate_loco_nested_runs(work):
    code = main(["evaluate", str(work["root"] / "demo.parquet"), "--model", "logreg", "--projection", "regression",
                 "--conditions", "--protocol", "loco", "--tracking-uri", work["uri"], "--no-progress"])
    assert code == 0
    (parent,) = _runs(work, "evaluate")
    # the frequency moves the features linearly within a class: the regression correction extrapolates (0.99 here)
    assert parent.data.metrics["mean_accuracy"] > 0.9
    exp = _client(work).get_experiment_by_name("gearpipe")
    children = _client(work).search_runs([exp.experiment_id],
                                         filter_string=f"tags.`mlflow.parentRunId` = '{parent.info.run_id}'")
    assert len(children) == 4  # one per held-out frequency
    assert all(c.info.status == "FINISHED" for c in children)


def test_transfer_logs_curve(work, tmp_path, capsys):
    png = tmp_path / "k.png"
    code = main(["transfer", str(work["root"] / "demo.parquet"), "--model", "elm", "--no-projection", "--conditions", "--ks", "0,5",
                 "--seeds", "0", "--methods", "source_only,elm_update", "--plot", str(png),
                 "--tracking-uri", work["uri"], "--no-progress"])
    assert code == 0
    assert png.stat().st_size > 1000
    out = capsys.readouterr().out
    assert "elm_update" in out and "k=5" in out
    runs = _runs(work, "transfer")
    names = {a.path for a in _client(work).list_artifacts(runs[0].info.run_id)}
    assert {"accuracy_vs_k.png", "transfer_curve.csv", "transfer_summary.csv"} <= names


def test_predict_recording(work, trained, tmp_path, capsys):
    exp = _client(work).get_experiment_by_name("gearpipe")
    (logged,) = _client(work).search_logged_models(experiment_ids=[exp.experiment_id])
    batch = work["batch"]
    strong = np.flatnonzero(batch.meta.severity.to_numpy() == 1)[0]
    rec = tmp_path / "rec.csv"
    pd.DataFrame({"acc": np.tile(batch.signals[strong], 3)}).to_csv(rec, index=False)
    code = main(["predict", str(rec), "--model-uri", f"models:/{logged.model_id}", "--window", "1024", "--speed",
                 str(batch.meta.speed_hz[strong]), "--load", "0", "--tracking-uri", work["uri"]])
    assert code == 0
    out = capsys.readouterr().out
    assert "windows per severity: 1: 3" in out
    assert "the recording as a whole: severity 1 (3 of 3 windows)" in out


def test_failed_run_ends_failed(work, monkeypatch):
    import gearpipe.evaluate as evaluate

    def boom(*a, **k):
        raise RuntimeError("deliberate failure")

    monkeypatch.setattr(evaluate, "leave_one_condition_out_eval", boom)
    with pytest.raises(RuntimeError, match="deliberate"):
        main(["evaluate", str(work["root"] / "demo.parquet"), "--experiment", "failing",
              "--tracking-uri", work["uri"], "--no-progress"])
    exp = _client(work).get_experiment_by_name("failing")
    (run,) = _client(work).search_runs([exp.experiment_id])
    assert run.info.status == "FAILED"


def test_unopenable_tracking_store(work, capsys):
    code = main(["train", str(work["root"] / "demo.parquet"), "--tracking-uri",
                 "sqlite:////nonexistent/folder/mlflow.db", "--no-progress"])
    assert code == 1  # a data error (the store), not a usage error
    assert "Cannot open the tracking store" in capsys.readouterr().err


def test_help_of_every_learning_command(capsys):
    for cmd in ("train", "evaluate", "transfer", "predict", "run"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        assert "usage: gearpipe" in capsys.readouterr().out


def test_train_with_one_recording_per_class_says_cv_is_impossible(work, tmp_path, capsys):
    """Each fold would test a class its training part lacks: say so, and print no accuracy of 0."""
    table = work["table"].copy()
    table["recording_id"] = "rec-severity-" + table["severity"].astype(str)
    write_table(table, tmp_path / "one.parquet")
    # the command gathers warnings into one summary on stderr (gearpipe.cli._output)
    code = main(["train", str(tmp_path / "one.parquet"), "--model", "logreg", "--projection", "regression",
                 "--conditions", "--experiment", "one-recording-per-class", "--tracking-uri", work["uri"], "--no-progress"])
    assert code == 0
    captured = capsys.readouterr()
    out = captured.out
    assert "cross-validation by recording impossible: every class" in captured.err
    assert "cross-validation by recording impossible" in out and "no cross-validated accuracy" in out
    assert "0.000" not in out
    (run,) = _client(work).search_runs([_client(work).get_experiment_by_name("one-recording-per-class").experiment_id])
    assert "cv_accuracy" not in run.data.metrics and run.data.metrics["cv_folds"] == 0
    assert run.data.metrics["train_accuracy"] > 0.9  # the model itself is fitted and logged
