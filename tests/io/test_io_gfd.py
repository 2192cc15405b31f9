"""The GFD importer: on a synthetic folder with the same layout, and on the real data if present.

The real data is found through the environment variable GEARPIPE_DATA (a
folder holding ``gfd/``), by default ``../shared/data`` next to the repository.
Only the 0 % load files (2 of 20) and one more are read, to stay fast.
"""
import gzip
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from gearpipe._validation import DataFormatError, ParameterError
from gearpipe.io import estimate_samples_per_rev, import_gfd, load_dataset, read_gfd

DATA = Path(os.environ.get("GEARPIPE_DATA", Path(__file__).resolve().parents[2].parent / "shared" / "data"))
GFD = DATA / "gfd"
needs_gfd = pytest.mark.skipif(
    not (GFD / "h30hz0.csv.gz").is_file() or not (GFD / "b30hz0.csv.gz").is_file(),
    reason=f"GFD recordings not found at {GFD} (set GEARPIPE_DATA to the folder that holds gfd/)",
)


@pytest.fixture
def rng():
    return np.random.default_rng(5)


@pytest.fixture(scope="module")
def fake_gfd(tmp_path_factory):
    """A tiny folder in the GFD layout; a 32-tooth mesh at 430 samples/rev (431 for broken 50 %)."""
    rng = np.random.default_rng(5)
    root = tmp_path_factory.mktemp("fake") / "gfd"
    root.mkdir()
    lengths = {("h", 0): 6000, ("h", 50): 6500, ("b", 0): 6200, ("b", 50): 7000}
    for (kind, load), n in lengths.items():
        spr = 430.0 if (kind, load) != ("b", 50) else 431.0
        k = np.arange(n)
        cols = {f"a{c}": np.sin(2 * np.pi * 32 * k / spr + c) + 0.3 * rng.standard_normal(n) for c in range(1, 5)}
        with gzip.open(root / f"{kind}30hz{load}.csv.gz", "wt", compresslevel=1) as fh:
            pd.DataFrame(cols).to_csv(fh, index=False)
    (root / "README.txt").write_text("not a recording")
    return root


def test_read_gfd_fake_whole_files(fake_gfd):
    with pytest.warns(UserWarning, match="different lengths \\(6000 to 7000 samples\\); all are truncated to 6000"):
        b = read_gfd(fake_gfd, fs=None)
    assert b.signals.shape == (4, 6000) and b.fs is None and b.channels == ["a1"]
    m = b.meta
    assert list(m.recording_id) == ["h30hz0", "h30hz50", "b30hz0", "b30hz50"]
    assert list(m.fault_type) == ["healthy", "healthy", "broken_tooth", "broken_tooth"]
    assert list(m.severity) == [0, 0, 1, 1] and m.severity_value.isna().all()
    assert list(m.condition) == ["load0", "load50", "load0", "load50"]
    np.testing.assert_allclose(m.load, [0, 50, 0, 50])
    np.testing.assert_allclose(m.speed_hz, 30.0)
    np.testing.assert_allclose(m.mesh_hz, 960.0)
    assert list(m.n_samples_file) == [6000, 6500, 6200, 7000]
    np.testing.assert_allclose(m.samples_per_rev, [430, 430, 430, 431], rtol=2e-4)
    assert m.speed_hz_est.isna().all()
    assert b.units["load"] == "%"


def test_read_gfd_fake_windows_channels_fs(fake_gfd):
    b = read_gfd(fake_gfd, fs=12900.0, channels="all", loads=[50], window=2000, hop=1000)
    assert b.signals.shape[1:] == (4, 2000) and b.channels == ["a1", "a2", "a3", "a4"] and b.fs == 12900.0
    counts = b.meta.groupby("recording_id", sort=False).size()
    assert counts.to_dict() == {"h30hz50": 5, "b30hz50": 6}
    np.testing.assert_allclose(b.meta.speed_hz_est[b.meta.recording_id == "h30hz50"], 12900 / 430, rtol=2e-4)
    assert b.meta.signal_id.is_unique


def test_read_gfd_errors(fake_gfd, tmp_path):
    with pytest.raises(ParameterError, match="Allowed values are 0 and 50, but got 40"):
        read_gfd(fake_gfd, fs=None, loads=[40])
    with pytest.raises(ParameterError, match="got 'a11' instead. Did you mean 'a1'"):
        read_gfd(fake_gfd, fs=None, channels=["a11"])
    with pytest.raises(ParameterError, match="must lie in \\(0, inf\\] Hz"):
        read_gfd(fake_gfd, fs=-1.0)
    with pytest.raises(TypeError):
        read_gfd(fake_gfd)  # fs is required (None allowed)
    with pytest.raises(ParameterError, match="window=9000 is longer than the recording"):
        read_gfd(fake_gfd, fs=None, window=9000)
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataFormatError, match="no GFD files found"):
        read_gfd(tmp_path / "empty", fs=None)
    with pytest.raises(FileNotFoundError, match="GFD folder not found"):
        read_gfd(tmp_path / "nowhere", fs=None)


def test_import_gfd_fake(fake_gfd, tmp_path):
    out = import_gfd(fake_gfd, tmp_path / "ds", fs=None, faults="healthy", window=3000)
    b = load_dataset(out)
    assert b.fs is None and set(b.meta.fault_type) == {"healthy"} and b.signals.shape == (4, 3000)
    assert b.info["source"] == "gfd" and b.units["load"] == "%"


def test_estimate_samples_per_rev_known_answer(rng):
    k = np.arange(40000)
    x = np.sin(2 * np.pi * 32 * k / 433.3) + 0.5 * np.sin(2 * np.pi * 64 * k / 433.3) + rng.standard_normal(k.size)
    assert estimate_samples_per_rev(x) == pytest.approx(433.3, rel=1e-4)


# ----------------------------------------------------------------- real data


@pytest.fixture(scope="module")
def gfd0():
    if not (GFD / "h30hz0.csv.gz").is_file():
        pytest.skip(f"GFD recordings not found at {GFD} (set GEARPIPE_DATA to the folder that holds gfd/)")
    return read_gfd(GFD, fs=None, channels="all", loads=[0], window=4300)


@needs_gfd
def test_real_gfd_load0(gfd0):
    b = gfd0
    assert b.fs is None and b.channels == ["a1", "a2", "a3", "a4"] and b.signals.shape[1:] == (4, 4300)
    assert set(b.meta.recording_id) == {"h30hz0", "b30hz0"}
    files = b.meta.drop_duplicates("recording_id").set_index("recording_id")
    # lengths of these two files as shipped
    assert files.n_samples_file.to_dict() == {"h30hz0": 88832, "b30hz0": 88320}
    assert b.meta.groupby("recording_id").size().to_dict() == {"h30hz0": 88832 // 4300, "b30hz0": 88320 // 4300}
    # the brief: a 32:80 mesh at about 430 samples per input revolution
    np.testing.assert_allclose(files.samples_per_rev, 430.2, atol=0.3)
    assert np.isfinite(b.signals).all() and b.signals.std() > 1.0


@needs_gfd
def test_real_gfd_import_and_cli(tmp_path):
    import argparse
    import contextlib
    import io

    from gearpipe.cli import _import

    parser = argparse.ArgumentParser(prog="gearpipe")
    _import.add_parser(parser.add_subparsers(dest="command"))

    def run_cli(argv):
        args = parser.parse_args(argv)
        with contextlib.redirect_stdout(io.StringIO()) as buf:
            code = args.func(args)
        return code, buf.getvalue()

    code, out = run_cli(["import", "--gfd", str(GFD), "--out", str(tmp_path / "gfd"), "--fs", "unknown",
                         "--loads", "90", "--faults", "healthy", "--window", "8192"])
    assert code == 0 and "fs unknown" in out
    b = load_dataset(tmp_path / "gfd")
    assert b.fs is None and list(b.meta.recording_id.unique()) == ["h30hz90"]
    assert b.meta.samples_per_rev.iloc[0] == pytest.approx(432.1, abs=0.3)  # slower under load
    assert len(list(GFD.iterdir())) == 20  # nothing written next to the data
