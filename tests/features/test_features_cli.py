"""``gearpipe features``: parser, output formats, atomic writes, errors."""
import argparse

import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import DataFormatError, ParameterError
from gearpipe.cli import _features
from gearpipe.features import CONDITION_COLUMNS, FEATURE_NAMES, extract_features
from gearpipe.io import REQUIRED_META, SignalBatch, load_dataset, write_dataset


def _meta(n):
    return pd.DataFrame(
        {
            "signal_id": [f"s{i}" for i in range(n)],
            "recording_id": [f"r{i // 2}" for i in range(n)],
            "fault_type": ["healthy"] * n,
            "severity": [0] * n,
            "severity_value": np.zeros(n),
            "speed_hz": np.linspace(20, 30, n),
            "load": np.linspace(0, 1, n),
            "mesh_hz": np.linspace(400, 600, n),
            "condition": ["a"] * n,
        }
    )


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    rng = np.random.default_rng(5)
    sig = rng.standard_normal((6, 256)).astype(np.float32)
    path = tmp_path_factory.mktemp("ds") / "sim"
    write_dataset(SignalBatch(signals=sig, fs=None, meta=_meta(6)), path)
    return path


@pytest.fixture(scope="module")
def multichannel(tmp_path_factory):
    rng = np.random.default_rng(6)
    sig = rng.standard_normal((4, 2, 256)).astype(np.float32)
    path = tmp_path_factory.mktemp("ds") / "multi"
    write_dataset(SignalBatch(signals=sig, fs=1000.0, meta=_meta(4), channels=["a1", "a2"]), path)
    return path


def run(*argv):
    parser = argparse.ArgumentParser(prog="gearpipe")
    sub = parser.add_subparsers(dest="command")
    _features.add_parser(sub)
    argv = [str(a) for a in argv]
    if "--features" not in argv:  # the paper features of whole signals: these datasets have no shaft angle
        argv += ["--features", "paper", "--window", "0"]
    args = parser.parse_args(["features", *argv])
    return args.func(args)


def test_registered_in_main():
    from gearpipe.cli import _main

    assert "gearpipe.cli._features" in _main._COMMANDS


def test_writes_parquet_with_features_and_metadata(dataset, tmp_path, capsys):
    out = tmp_path / "feat" / "f.parquet"
    assert run(dataset, "--method", "emd", "--out", out, "--no-progress") == 0
    df = pd.read_parquet(out)
    assert list(df.columns[:20]) == list(FEATURE_NAMES)
    assert list(df.columns[20:22]) == list(CONDITION_COLUMNS)
    assert set(REQUIRED_META) <= set(df.columns)
    assert len(df) == 6
    expected = extract_features(load_dataset(dataset), progress=False)
    np.testing.assert_array_equal(df[list(FEATURE_NAMES)].to_numpy(), expected[list(FEATURE_NAMES)].to_numpy())
    assert df["signal_id"].tolist() == [f"s{i}" for i in range(6)]
    assert df.attrs["features"]["method"] == "emd"  # the configuration travels with the file
    assert "wrote 6 row(s)" in capsys.readouterr().out
    assert [p.name for p in out.parent.iterdir()] == ["f.parquet"]  # no temporary file left behind


def test_csv_channel_seed_jobs(multichannel, tmp_path):
    out = tmp_path / "f.csv"
    assert run(multichannel, "--method", "wpt", "--channel", "a2", "--seed", "3", "--jobs", "2",
               "--n-components", "4", "--out", out, "--no-progress") == 0
    df = pd.read_csv(out)
    expected = extract_features(load_dataset(multichannel), method="wpt", channel="a2", progress=False)
    # atol: before pandas 3 read_csv's default float converter is not round-trip exact (a few 1e-16 off
    # near zero, 0.0 with float_precision="round_trip"); a wrong channel or seed is off by far more
    np.testing.assert_allclose(df[list(FEATURE_NAMES)].to_numpy(), expected[list(FEATURE_NAMES)].to_numpy(),
                               rtol=1e-14, atol=1e-14)
    out2 = tmp_path / "g.csv"
    run(multichannel, "--method", "wpt", "--channel", "1", "--out", out2, "--no-progress")
    pd.testing.assert_frame_equal(pd.read_csv(out2), df)


def test_errors(dataset, multichannel, tmp_path):
    with pytest.raises(ParameterError, match=r"unknown extension '\.xlsx'.*\.csv, \.parquet, \.pq"):
        run(dataset, "--out", tmp_path / "f.xlsx", "--no-progress")
    assert not any(tmp_path.iterdir())
    with pytest.raises(ParameterError, match="2 channels \\['a1', 'a2'\\]"):
        run(multichannel, "--method", "wpt", "--out", tmp_path / "f.csv", "--no-progress")
    with pytest.raises(ParameterError, match="'channel'.*'a1' and 'a2'.*got 'a' instead"):
        run(multichannel, "--method", "wpt", "--channel", "a", "--out", tmp_path / "f.csv", "--no-progress")
    with pytest.raises(ParameterError, match="--n-components must be at least 2"):
        run(dataset, "--n-components", "1", "--out", tmp_path / "f.csv", "--no-progress")
    with pytest.raises(DataFormatError, match="nope: not a dataset directory"):
        run(tmp_path / "nope", "--out", tmp_path / "f.csv", "--no-progress")
    with pytest.raises(SystemExit):
        run(dataset, "--method", "EMD", "--out", tmp_path / "f.csv")
    with pytest.raises(SystemExit):
        run(dataset, "--jobs", "0", "--out", tmp_path / "f.csv")


def test_existing_output_is_kept_unless_overwrite(dataset, tmp_path):
    out = tmp_path / "f.csv"
    out.write_text("precious\n")
    with pytest.raises(FileExistsError, match="--overwrite"):
        run(dataset, "--method", "wpt", "--out", out, "--no-progress")
    assert out.read_text() == "precious\n"
    run(dataset, "--method", "wpt", "--out", out, "--no-progress", "--overwrite")
    assert list(pd.read_csv(out).columns[:20]) == list(FEATURE_NAMES)


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    df = pd.DataFrame({"a": [1.0]})

    def boom(self, *a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(pd.DataFrame, "to_parquet", boom)
    with pytest.raises(OSError, match="disk full"):
        _features.write_table(df, tmp_path / "x.parquet")
    assert not any(tmp_path.iterdir())


def test_through_main(dataset, tmp_path, capsys):
    from gearpipe.cli._main import build_parser, main

    try:
        build_parser()
    except ImportError as err:  # another sub-command not written yet
        pytest.skip(f"gearpipe's parser cannot be built yet: {err}")
    out = tmp_path / "f.parquet"
    assert main(["features", str(dataset), "--method", "wpt", "--features", "paper", "--window", "0",
                 "--out", str(out), "--no-progress"]) == 0
    assert list(pd.read_parquet(out).columns[:20]) == list(FEATURE_NAMES)
    capsys.readouterr()
    assert main(["features", str(dataset), "--features", "paper", "--out", str(tmp_path / "f.txt"),
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gearpipe features: error: --out") and "unknown extension '.txt'" in err


def test_scheduler(dataset, tmp_path):
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "f.parquet"
    with distributed.LocalCluster(n_workers=2, processes=False, threads_per_worker=1, dashboard_address=None) as cl:
        assert run(dataset, "--method", "wpt", "--scheduler", cl.scheduler_address, "--out", out, "--no-progress") == 0
    expected = extract_features(load_dataset(dataset), method="wpt", progress=False)
    pd.testing.assert_frame_equal(pd.read_parquet(out), expected, check_exact=True)


def test_default_windows_in_revolutions_need_the_shaft_angle(dataset, tmp_path):
    # the default is windows of whole revolutions; a dataset without speed, tach or fs cannot give them
    with pytest.raises(ParameterError, match="no way to find the shaft angle"):
        run(dataset, "--features", "sidebands", "--out", tmp_path / "f.parquet", "--no-progress")
    assert not (tmp_path / "f.parquet").exists()


def test_level_drift_option_reaches_the_settings():
    from gearpipe.cli._common import add_window_args, window_settings

    parser = argparse.ArgumentParser()
    add_window_args(parser)
    parser.add_argument("--seed", type=int, default=0)
    assert window_settings(parser.parse_args(["--level-drift", "remove"]))["level_drift"] == "remove"
    assert window_settings(parser.parse_args([]))["level_drift"] == "keep"
    assert window_settings(parser.parse_args(["--window", "1024"]))["level_drift"] == "keep"
    with pytest.raises(SystemExit):
        parser.parse_args(["--level-drift", "flatten"])
