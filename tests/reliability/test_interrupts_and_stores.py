"""Ctrl-C, concurrent trainers on one fresh store, unreachable stores, and CSV tables that keep their settings."""
import argparse
import os
import signal
import threading
import time

import pytest

from gearpipe.cli import _main
from gearpipe.io import read_table, write_table

from .corpus import make_table


def test_ctrl_c_prints_one_line_and_exits_130(monkeypatch, capsys, tmp_path):
    """A real SIGINT while a command works: one line on stderr, exit 130, nothing left at --out."""
    timers = []
    main_thread = threading.main_thread().ident

    def slow_generate(config, progress=True, **kwargs):  # the signal comes while the command works
        # to the main thread: os.kill may hand a process signal to any thread, and then the sleep goes on
        timers.append(threading.Timer(0.2, signal.pthread_kill, (main_thread, signal.SIGINT)))
        timers[0].start()
        time.sleep(30)

    monkeypatch.setattr("gearpipe.simulate.generate_batch", slow_generate)
    # the interpreter's own Ctrl-C handler, whatever a library loaded by another test left installed
    old_handler = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        code = _main.main(["simulate", "--out", str(tmp_path / "sim"), "--no-progress"])
    finally:
        signal.signal(signal.SIGINT, old_handler)
        for t in timers:
            t.cancel()
    err = capsys.readouterr().err.strip()
    assert code == 130
    assert err.count("\n") == 0 and err.startswith("gearpipe simulate: interrupted")
    assert "Traceback" not in err and not (tmp_path / "sim").exists() and timers


def _train_in_child(uri, i):
    """Fork; the child opens the store, starts a run and logs a metric; return its exit status."""
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            from gearpipe.tracking import Tracker

            tr = Tracker(uri, "concurrent")
            tr.client()
            with tr.run(f"trainer {i}"):
                tr.log_metrics({"accuracy": 0.5 + i / 10})
            code = 0
        except BaseException as err:  # noqa: BLE001 - reported through the exit status
            print(f"trainer {i}: {type(err).__name__}: {err}", flush=True)
        finally:
            os._exit(code)
    return pid


@pytest.mark.slow
def test_two_trainers_on_a_fresh_sqlite_store_both_succeed(tmp_path):
    import mlflow
    import mlflow.store.tracking.sqlalchemy_store  # noqa: F401 - imported once, before the fork

    import gearpipe.tracking  # noqa: F401

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    pids = [_train_in_child(uri, i) for i in range(2)]
    codes = [os.waitstatus_to_exitcode(os.waitpid(p, 0)[1]) for p in pids]
    assert codes == [0, 0]
    client = mlflow.MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name("concurrent")
    runs = client.search_runs([exp.experiment_id])
    assert sorted(r.data.metrics["accuracy"] for r in runs) == [0.5, 0.6]
    assert {r.info.status for r in runs} == {"FINISHED"}


def test_unreachable_tracking_server_fails_within_seconds():
    from gearpipe.tracking import Tracker, TrackingError

    start = time.monotonic()
    with pytest.raises(TrackingError, match="Cannot reach the tracking server 'http://127.0.0.1:9/'"):
        Tracker("http://127.0.0.1:9/").client()
    assert time.monotonic() - start < 10  # not MLflow's minutes of retries


def test_a_blackholed_tracking_server_times_out(monkeypatch):
    """A host that never answers (the connect times out) is reported as such, after the bounded wait."""
    import socket

    from gearpipe.tracking import Tracker, TrackingError, _mlflow

    def never(address, timeout=None):
        assert timeout is not None and timeout <= 10
        raise socket.timeout("timed out")

    monkeypatch.setattr(socket, "create_connection", never)
    with pytest.raises(TrackingError, match=r"no answer within 5 s"):
        Tracker("http://10.255.255.1:5000").client()
    assert _mlflow._CONNECT_TIMEOUT == 5.0


def test_csv_feature_table_keeps_its_settings_for_train(tmp_path):
    """'gearpipe features --out x.csv' tables are accepted by the learning commands."""
    from gearpipe.cli._common import load_features

    table = make_table()
    path = write_table(table, tmp_path / "f.csv")
    back = read_table(path)
    assert back.attrs == table.attrs
    assert back.drop(columns=[]).shape == table.shape
    args = argparse.Namespace(data=str(path), command="train", by="condition", window=None, allow_constant=False)
    loaded, info, _, cfg = load_features(args)
    assert cfg["method"] == "emd" and cfg["n_components"] == 4 and info["window"] == table.attrs["features"]["window"]
    assert len(loaded) == len(table)


def test_csv_settings_of_another_table_version_are_refused(tmp_path):
    from gearpipe._validation import DataFormatError

    path = write_table(make_table(), tmp_path / "f.csv")
    with open(path, "a") as fh:  # the CSV changed after 'gearpipe features' wrote its settings
        fh.write(path.read_text().splitlines()[1] + "\n")
    with pytest.raises(DataFormatError, match="belong to another version of f.csv"):
        read_table(path)
    write_table(make_table(), tmp_path / "g.csv")
    plain = make_table()
    plain.attrs = {}
    write_table(plain, tmp_path / "g.csv", overwrite=True)  # no attrs now: the old sidecar goes
    assert not (tmp_path / "g.csv.attrs.json").exists() and read_table(tmp_path / "g.csv").attrs == {}


def test_a_server_that_accepts_but_never_answers_fails_within_seconds():
    import socket

    from gearpipe.tracking import Tracker, TrackingError

    preset = "MLFLOW_HTTP_REQUEST_TIMEOUT" in os.environ
    with socket.socket() as srv:  # the kernel completes the connection; nothing ever replies
        srv.bind(("127.0.0.1", 0))
        srv.listen(4)
        uri = f"http://127.0.0.1:{srv.getsockname()[1]}"
        start = time.monotonic()
        with pytest.raises(TrackingError, match="Cannot open the tracking store"):
            Tracker(uri).client()
    assert time.monotonic() - start < 30  # MLflow alone: 120 s per try, with retries
    assert preset or "MLFLOW_HTTP_REQUEST_TIMEOUT" not in os.environ  # the bound was for the probe only


def test_simulate_checks_out_before_simulating(monkeypatch, tmp_path, capsys):
    """An existing --out (or a file there) is refused before the long simulation, not after it."""
    def never(*args, **kwargs):
        raise AssertionError("the simulation ran before --out was checked")

    monkeypatch.setattr("gearpipe.simulate.generate_batch", never)
    (tmp_path / "afile").write_text("precious")
    assert _main.main(["simulate", "--out", str(tmp_path / "afile"), "--overwrite", "--no-progress"]) == 2
    assert "not a folder" in capsys.readouterr().err and (tmp_path / "afile").read_text() == "precious"
