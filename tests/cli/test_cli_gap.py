"""``gearpipe gap diagnose`` end to end: two datasets on disk -> report folder and MLflow run; clear errors."""
import mlflow
import pytest

from gearpipe.cli._main import main
from gearpipe.gap import AdditiveNoise
from gearpipe.io import write_dataset
from gearpipe.simulate import default_config, generate_batch


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """A small simulation and a 'recording': the same signals with a hidden AdditiveNoise(snr_db=10)."""
    root = tmp_path_factory.mktemp("gapcli")
    cfg = default_config()
    cfg.update(n_samples=2048, speeds=[60.0], loads=[30.0], repetitions=5, severities=[0.0, 0.5], model="1dof",
               warmup=0.005)
    sim = generate_batch(cfg, progress=False)
    write_dataset(sim, root / "sim")
    real = AdditiveNoise(snr_db=10.0).apply(sim, random_state=1)
    write_dataset(real, root / "real")
    real.meta["condition"] = "speed61hz_load30"  # a recording at an operating condition never simulated
    write_dataset(real, root / "real-elsewhere")
    return root


def _args(root, out, *extra, real="real"):
    return ["gap", "diagnose", "--sim", str(root / "sim"), "--real", str(root / real), "--out", str(out), *extra]


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_gap_diagnose_writes_the_report_and_logs_one_run(data, capsys):
    uri = f"sqlite:///{data}/mlflow.db"
    out = data / "report"
    code = main(_args(data, out, "--effects", "AdditiveNoise", "--budget", "8", "--n-boot", "20",
                      "--tracking-uri", uri))
    assert code == 0
    captured = capsys.readouterr()
    printed = captured.out
    assert printed.startswith("verdict: ") and "mmd: baseline" in printed
    assert "calibrated AdditiveNoise (1 of 1)" in captured.err  # progress per calibrated candidate
    assert f"report {out / 'report.md'}" in printed and "MLflow run " in printed
    assert (out / "report.md").read_text().count("**Verdict: ") == 1
    assert (out / "diagnosis.json").is_file() and (out / "figures" / "order_spectra.png").is_file()
    client = mlflow.MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name("gearpipe")
    (run,) = client.search_runs([exp.experiment_id], filter_string="tags.`gearpipe.command` = 'gap diagnose'")
    assert run.info.status == "FINISHED"
    assert {"mmd_residual", "auc_baseline", "explained", "seconds_diagnose"} <= set(run.data.metrics)
    assert run.data.params["budget"] == "8" and run.data.params["effects"] == '["AdditiveNoise"]'
    assert len(run.data.tags["gearpipe.sim_hash"]) == 16
    names = {a.path for a in client.list_artifacts(run.info.run_id)}
    assert {"report.md", "diagnosis.json", "figures", "tables"} <= names
    # the same folder again: refused before any work, the report kept
    before = (out / "report.md").read_text()
    assert main(_args(data, out, "--no-tracking")) == 2
    assert "already exists" in capsys.readouterr().err
    assert (out / "report.md").read_text() == before


def test_missing_dataset_is_a_clear_error(data, capsys):
    out = data / "never"
    assert main(_args(data, out, "--no-tracking", real="no-such-dir")) == 1  # a data error
    err = capsys.readouterr().err
    assert err.startswith("gearpipe gap: error: ")
    assert "no-such-dir" in err and "not a dataset directory" in err
    assert not out.exists()


def test_incompatible_datasets_are_a_clear_error(data, capsys):
    out = data / "never"
    assert main(_args(data, out, "--no-tracking", real="real-elsewhere")) == 2
    err = capsys.readouterr().err
    assert err.startswith("gearpipe gap: error: ") and "share no" in err and "speed61hz_load30" in err
    assert not out.exists()


def test_unknown_effect_is_refused_with_a_suggestion(data, capsys):
    assert main(_args(data, data / "never", "--effects", "AdditivNoise", "--no-tracking")) == 2
    err = capsys.readouterr().err
    assert err.startswith("gearpipe gap: error: ") and "Did you mean 'AdditiveNoise'" in err


def test_gap_needs_a_subcommand(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["gap"])
    assert exc.value.code == 2
    assert "GAP_COMMAND" in capsys.readouterr().err
