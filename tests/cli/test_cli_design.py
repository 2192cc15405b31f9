"""``gearpipe design relief|bifurcation|modes|reliability``: figure, table, MLflow run, clear errors."""
import mlflow
import pandas as pd
import pytest

from gearpipe.cli._main import main


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("design")
    return root, f"sqlite:///{root}/mlflow.db"


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("command, extra, metric", [
    ("relief", ["--maxiter", "8", "--kinds", "linear"], "objective"),
    ("bifurcation", ["--n-values", "4", "--start", "0.6", "--stop", "1.0", "--transient", "20", "--points", "24",
                     "--steps", "64"], "chaotic_fraction"),
    ("modes", ["--measured", "20.5,600,930,1045,1215,4600"], "correction_max_rel_error"),
    ("reliability", ["--n", "50"], "reliability"),
])
def test_design_command_writes_figure_table_and_run(store, capsys, command, extra, metric):
    root, uri = store
    fig, table = root / f"{command}.png", root / f"{command}.csv"
    code = main(["design", command, *extra, "--out", str(fig), "--table", str(table), "--tracking-uri", uri])
    assert code == 0
    printed = capsys.readouterr().out
    assert f"figure {fig}" in printed and "MLflow run " in printed
    assert fig.stat().st_size > 5000 and len(pd.read_csv(table)) > 0
    client = mlflow.MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name("gearpipe")
    (run,) = client.search_runs([exp.experiment_id], filter_string=f"tags.`gearpipe.command` = 'design {command}'")
    assert run.info.status == "FINISHED" and metric in run.data.metrics
    names = {a.path for a in client.list_artifacts(run.info.run_id)}
    assert {fig.name, f"{command}.csv"} <= names


def test_design_errors_are_clear(store, capsys):
    root, _ = store
    assert main(["design", "bifurcation", "--start", "1.0", "--stop", "0.5", "--no-tracking",
                 "--out", str(root / "x.png")]) == 2
    assert "--stop" in capsys.readouterr().err
    assert main(["design", "reliability", "--params", "mesh", "--n", "10", "--no-tracking",
                 "--out", str(root / "y.png")]) == 2
    assert "Allowed values" in capsys.readouterr().err
