"""A logged model a colleague can load: from its URI, in a fresh process, from the bundled code, both input forms."""
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import mlflow
import numpy as np
import pytest

from gearpipe.cli._main import main
from gearpipe.features import features_from_settings
from gearpipe.io import write_table
from gearpipe.simulate import demo_signals

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("portable")
    # whole signals through the one extraction function, which records their length (n_times)
    table = features_from_settings(demo_signals(n_sets=8, random_state=0),
                                  {"method": "wpt", "n_components": 4, "random_state": 0, "window": 0})
    write_table(table, root / "demo.parquet")
    uri = f"sqlite:///{root / 'mlflow.db'}"
    # --select none: the demo's features move with its frequency sets, which the default selection
    # reads as a nuisance; this test is about the model's portability
    code = main(["train", str(root / "demo.parquet"), "--model", "logreg", "--no-projection", "--select", "none",
                 "--cv", "2",
                 "--register", "demo-severity", "--tracking-uri", uri, "--no-progress", "-q"])
    assert code == 0
    return {"root": root, "uri": uri, "table": table}


_LOAD = r"""
import json, sys
import mlflow, numpy as np, pandas as pd
mlflow.set_tracking_uri(sys.argv[1])
model = mlflow.pyfunc.load_model("models:/demo-severity@current")
import gearpipe
path = mlflow.artifacts.download_artifacts("models:/demo-severity@current")
raw = pd.read_json(f"{path}/artifacts/raw_input_example.json", orient="split")
raw["signal"] = raw["signal"].map(np.asarray)
raw[["speed_hz", "load"]] = raw[["speed_hz", "load"]].astype(float)  # JSON drops the .0
table = pd.read_parquet(sys.argv[2])
cols = model.metadata.metadata["gearpipe"]["required_columns"]
out = {"package_file": gearpipe.__file__,
       "features": model.predict(table[cols]).tolist(),
       "raw": model.predict(raw).tolist(),
       "proba_columns": list(model.predict(table[cols].head(3), params={"proba": True}).columns),
       "truth": table["severity"].tolist()}
print(json.dumps(out))
"""


def test_model_loads_in_a_fresh_process_from_its_own_code(trained, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MLFLOW_TRACKING_URI")}
    proc = subprocess.run([sys.executable, "-c", _LOAD, trained["uri"], str(trained["root"] / "demo.parquet")],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    # the pickled pipeline was resolved against the code logged with the model, not this checkout
    assert "/code/" in out["package_file"] and not out["package_file"].startswith(str(REPO))
    assert np.mean(np.equal(out["features"], out["truth"])) > 0.85  # the demo severities separate; chance 0.5
    assert len(out["raw"]) == 2 and set(out["raw"]) <= {0, 1}
    assert out["proba_columns"] == ["0", "1"]


def test_model_declares_what_a_colleague_needs(trained):
    client = mlflow.MlflowClient(tracking_uri=trained["uri"])
    version = client.get_model_version_by_alias("demo-severity", "current")
    run = client.get_run(version.run_id)
    inputs = run.inputs.dataset_inputs
    assert inputs and inputs[0].dataset.name == "demo.parquet"
    assert {t.value for t in inputs[0].tags} >= {"training"}
    mlflow.set_tracking_uri(trained["uri"])
    path = Path(mlflow.artifacts.download_artifacts("models:/demo-severity@current"))
    reqs = (path / "requirements.txt").read_text().split()
    names = {r.split("==")[0] for r in reqs}
    assert {"gearpipe", "numpy", "scipy", "scikit-learn", "PyWavelets", "EMD-signal", "torch", "mlflow"} <= names
    assert all("==" in r for r in reqs)
    info = mlflow.models.get_model_info("models:/demo-severity@current")
    cols = {c["name"]: c for c in info.signature.inputs.to_dict()}
    assert "signal" in cols and cols["signal"]["type"] == "array" and not cols["signal"]["required"]
    assert not cols["c1_rms"]["required"]
    assert info.saved_input_example_info is not None
    settings = info.metadata["gearpipe"]["features"]
    assert settings["method"] == "wpt" and settings["window"] is None and settings["n_times"] == 1024


def test_predict_uses_the_models_window_and_refuses_another(trained, tmp_path, capsys):
    rec = tmp_path / "rec.csv"
    np.savetxt(rec, np.random.default_rng(0).standard_normal(2048), header="acc", comments="")
    base = ["predict", str(rec), "--model-uri", "models:/demo-severity@current", "--speed", "20", "--load", "0",
            "--tracking-uri", trained["uri"], "-q"]
    assert main(base + ["--window", "512"]) == 2
    assert "trained on windows of 1024 samples" in capsys.readouterr().err
    assert main(base + ["--proba"]) == 0  # its own window: 2 windows of 1024
    out = capsys.readouterr().out
    assert "p_0" in out and "windows per severity" in out and out.count("\n") >= 3


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_train_and_predict_against_a_tracking_server(trained, tmp_path, capsys):
    port = _free_port()
    mlflow_bin = Path(sys.executable).with_name("mlflow")
    server = subprocess.Popen(
        [str(mlflow_bin), "server", "--host", "127.0.0.1", "--port", str(port), "--workers", "1",
         "--backend-store-uri", f"sqlite:///{tmp_path / 'server.db'}", "--artifacts-destination",
         str(tmp_path / "artifacts")],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            assert server.poll() is None, "mlflow server exited"
            assert time.monotonic() < deadline, "mlflow server did not come up within 120 s"
            time.sleep(1)
        uri = f"http://127.0.0.1:{port}"
        assert main(["train", str(trained["root"] / "demo.parquet"), "--model", "logreg", "--no-projection",
                     "--cv", "2", "--register", "shared-severity", "--tracking-uri", uri, "-q"]) == 0
        assert "models:/shared-severity@current" in capsys.readouterr().out
        batch = demo_signals(n_sets=8, random_state=0)
        strong = int(np.flatnonzero(batch.meta["severity"].to_numpy() == 1)[0])
        rec = tmp_path / "rec.csv"
        np.savetxt(rec, np.tile(batch.signals[strong], 2), header="acc", comments="")
        assert main(["predict", str(rec), "--model-uri", "models:/shared-severity@current", "--speed",
                     str(batch.meta["speed_hz"][strong]), "--load", "0", "--tracking-uri", uri, "-q"]) == 0
        assert "windows per severity: 1: 2" in capsys.readouterr().out
        assert any((tmp_path / "artifacts").rglob("MLmodel"))  # the artifacts went through the server
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:  # a loaded machine: the server's workers were slow to stop
            os.killpg(server.pid, signal.SIGKILL)
            server.wait(timeout=30)


def test_an_unreachable_tracking_server_fails_within_seconds(tmp_path, capsys):
    port = _free_port()  # nothing listens there
    t0 = time.monotonic()
    code = main(["train", str(tmp_path / "t.parquet"), "--tracking-uri", f"http://127.0.0.1:{port}", "-q"])
    assert code == 1 and time.monotonic() - t0 < 15  # an environment error (exit 1), not a usage error
    assert f"Cannot reach the tracking server 'http://127.0.0.1:{port}'" in capsys.readouterr().err
