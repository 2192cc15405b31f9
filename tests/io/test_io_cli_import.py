"""``gearpipe import``, called through its own parser (other sub-commands may not exist yet)."""
import argparse
import contextlib
import io
import json

import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import GearpipeError
from gearpipe.cli import _import
from gearpipe.io import load_dataset


def run_cli(argv):
    """Parse ``argv`` with a parser holding only ``import``; return (exit code, stdout)."""
    parser = argparse.ArgumentParser(prog="gearpipe")
    sub = parser.add_subparsers(dest="command")
    _import.add_parser(sub)
    args = parser.parse_args(argv)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = args.func(args)
    return code, buf.getvalue()


@pytest.fixture
def manifest(tmp_path):
    rng = np.random.default_rng(3)
    for i in range(3):
        pd.DataFrame({"acc": rng.standard_normal(1000)}).to_csv(tmp_path / f"r{i}.csv", index=False)
    rows = [{"path": f"r{i}.csv", "channels": "acc", "speed": 20 + i, "load": 0, "fault_type": "healthy",
             "severity": 0} for i in range(3)]
    path = tmp_path / "m.json"
    path.write_text(json.dumps(rows))
    return path


def test_cli_import_manifest(manifest, tmp_path):
    code, out = run_cli(["import", str(manifest), "--out", str(tmp_path / "ds"), "--fs", "1000",
                         "--window", "400", "--hop", "200"])
    assert code == 0
    assert "wrote 12 signal(s) of 400 samples from 3 recording(s)" in out and "fs 1000 Hz" in out
    b = load_dataset(tmp_path / "ds")
    assert b.fs == 1000.0 and list(b.meta.condition.unique()) == ["speed20hz_load0", "speed21hz_load0",
                                                                 "speed22hz_load0"]
    with pytest.raises(FileExistsError):
        run_cli(["import", str(manifest), "--out", str(tmp_path / "ds")])
    code, _ = run_cli(["import", str(manifest), "--out", str(tmp_path / "ds"), "--overwrite"])
    assert code == 0 and load_dataset(tmp_path / "ds").fs is None


def test_cli_import_errors(manifest, tmp_path):
    with pytest.raises(GearpipeError, match="either a MANIFEST or --gfd"):
        run_cli(["import", "--out", str(tmp_path / "x")])
    with pytest.raises(GearpipeError, match="--fs is required with --gfd"):
        run_cli(["import", "--gfd", str(tmp_path), "--out", str(tmp_path / "x")])
    with pytest.raises(GearpipeError, match="--loads applies to --gfd only"):
        run_cli(["import", str(manifest), "--out", str(tmp_path / "x"), "--loads", "0"])
    with pytest.raises(GearpipeError, match="--hop needs --window"):
        run_cli(["import", str(manifest), "--out", str(tmp_path / "x"), "--hop", "5"])
    with pytest.raises(SystemExit), contextlib.redirect_stderr(io.StringIO()) as err:
        run_cli(["import", str(manifest), "--out", str(tmp_path / "x"), "--fs", "fast"])
    assert "expected a sampling rate in Hz or 'unknown'" in err.getvalue()
    assert not (tmp_path / "x").exists()


def test_cli_help_mentions_both_modes():
    with pytest.raises(SystemExit), contextlib.redirect_stdout(io.StringIO()) as out:
        run_cli(["import", "--help"])
    text = out.getvalue()
    assert "--gfd ROOT" in text and "HZ|unknown" in text and "MANIFEST" in text and "--overwrite" in text


def test_registered_in_main():
    from gearpipe.cli import _main

    assert "gearpipe.cli._import" in _main._COMMANDS


def test_main_prints_clean_error(manifest, tmp_path, monkeypatch, capsys):
    from gearpipe.cli import _main

    monkeypatch.setattr(_main, "_COMMANDS", ("gearpipe.cli._import",))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([{"path": "missing.csv", "speed": 30, "fault_type": "healthy", "severity": 0}]))
    assert _main.main(["import", str(bad), "--out", str(tmp_path / "y")]) == 1  # a data error (usage errors exit 2)
    err = capsys.readouterr().err
    assert err.startswith("gearpipe import: error: ") and "recordings[0]: file 'missing.csv' not found" in err
    assert _main.main(["import", str(manifest), "--out", str(tmp_path / "y")]) == 0
