"""Recorded-dataset manifests: import, metadata, speed sources and failures that write nothing."""
import json

import numpy as np
import pandas as pd
import pytest
import scipy.io.wavfile

from gearpipe._validation import DataFormatError, ParameterError
from gearpipe.io import import_recorded, load_dataset, read_manifest, read_recorded

FS = 2000.0


@pytest.fixture
def rng():
    return np.random.default_rng(11)


def _tach(n, fs, shaft_hz, ppr):
    """A 0-5 V pulse train (edges a few samples wide) with ``ppr`` pulses per revolution."""
    phase = np.cumsum(np.full(n, shaft_hz) if np.ndim(shaft_hz) == 0 else shaft_hz) / fs
    return 2.5 * (1.0 + np.tanh(3.0 * np.sin(2 * np.pi * ppr * phase)))


@pytest.fixture
def rig(tmp_path, rng):
    """A folder of CSV recordings and their JSON manifest."""
    d = tmp_path / "rig"
    (d / "raw").mkdir(parents=True)
    n = 4000
    rows = []
    for i, (fault, sev, load) in enumerate([("healthy", 0, 0), ("healthy", 0, 50), ("crack", 2, 0), ("crack", 2, 50)]):
        frame = pd.DataFrame({"acc_x": rng.standard_normal(n), "acc_y": rng.standard_normal(n),
                              "rpm": np.full(n, 1500.0) + rng.standard_normal(n)})
        frame.to_csv(d / "raw" / f"r{i}.csv.gz", index=False)
        rows.append({"path": f"raw/r{i}.csv.gz", "load": load, "fault_type": fault, "severity": sev,
                     "severity_value": 0.0 if sev == 0 else 1.5, "meta_operator": "ab"})
    manifest = {
        "name": "test-rig",
        "licence": "CC0",
        "defaults": {"fs": FS, "channels": ["acc_x", "acc_y"], "speed": 25, "z1": 20, "load_unit": "%",
                     "severity_unit": "mm"},
        "recordings": rows,
    }
    (d / "manifest.json").write_text(json.dumps(manifest))
    return d


def test_import_recorded_json(rig, tmp_path):
    out = import_recorded(rig / "manifest.json", tmp_path / "ds")
    b = load_dataset(out)
    assert b.signals.shape == (4, 2, 4000) and b.fs == FS and b.channels == ["acc_x", "acc_y"]
    m = b.meta
    assert list(m.recording_id) == ["r0", "r1", "r2", "r3"]
    assert list(m.signal_id) == ["r0", "r1", "r2", "r3"]
    assert list(m.condition) == ["speed25hz_load0", "speed25hz_load50", "speed25hz_load0", "speed25hz_load50"]
    np.testing.assert_allclose(m.speed_hz, 25.0)
    np.testing.assert_allclose(m.mesh_hz, 500.0)
    assert list(m.severity) == [0, 0, 2, 2] and list(m.severity_value) == [0.0, 0.0, 1.5, 1.5]
    assert list(m.operator) == ["ab"] * 4 and list(m.source_file)[0] == "raw/r0.csv.gz"
    assert b.units["load"] == "%" and b.units["severity_value"] == "mm"
    assert b.info["name"] == "test-rig" and b.info["licence"] == "CC0"
    raw = pd.read_csv(rig / "raw" / "r2.csv.gz")
    np.testing.assert_allclose(b.signals[2, 1], raw["acc_y"].to_numpy(), rtol=1e-6)


def test_import_recorded_windows_and_overwrite(rig, tmp_path):
    out = import_recorded(rig / "manifest.json", tmp_path / "ds", window=1000, hop=500)
    b = load_dataset(out)
    assert b.signals.shape == (4 * 7, 2, 1000)
    assert b.meta.groupby("recording_id").size().tolist() == [7] * 4
    with pytest.raises(FileExistsError, match="overwrite"):
        import_recorded(rig / "manifest.json", tmp_path / "ds")
    import_recorded(rig / "manifest.json", tmp_path / "ds", overwrite=True)
    assert load_dataset(tmp_path / "ds").n_signals == 4


def test_csv_manifest_unknown_fs_and_speed_column(tmp_path, rng):
    d = tmp_path / "m"
    d.mkdir()
    n = 3000
    for i in range(2):
        pd.DataFrame({"a1": rng.standard_normal(n), "a2": rng.standard_normal(n),
                      "speed": np.linspace(1200, 1800, n)}).to_csv(d / f"f{i}.csv", index=False)
    (d / "manifest.csv").write_text(
        "path,channels,fs,speed,speed_unit,load,load_unit,fault_type,severity,recording_id,z1\n"
        "f0.csv,a1;a2,,speed,rpm,10,Nm,healthy,0,run7,\n"
        "f1.csv,a1,,speed,rpm,10,Nm,pitting,1,run7,18\n"
    )
    with pytest.raises(DataFormatError, match=r"row 2 \(line 3\): number of channels 1 differs from 2"):
        read_recorded(d / "manifest.csv")
    text = (d / "manifest.csv").read_text().replace("f1.csv,a1,", "f1.csv,a1;a2,")
    (d / "manifest.csv").write_text(text)
    b = read_recorded(d / "manifest.csv")
    assert b.fs is None and b.speed.shape == (2, n)
    np.testing.assert_allclose(b.speed[0], np.linspace(20, 30, n))
    np.testing.assert_allclose(b.meta.speed_hz, 25.0)
    assert np.isnan(b.meta.mesh_hz[0]) and b.meta.mesh_hz[1] == pytest.approx(25.0 * 18)
    # both files belong to one recording: distinct signal ids, one recording id
    assert list(b.meta.signal_id) == ["run7_part0", "run7_part1"] and b.meta.recording_id.nunique() == 1
    assert b.units["load"] == "Nm" and list(b.meta.condition) == ["speed25hz_load10"] * 2
    # an fs given on the command line fills the empty rows
    assert read_recorded(d / "manifest.csv", fs=5000).fs == 5000.0


def test_tach_channel(tmp_path):
    d = tmp_path / "t"
    d.mkdir()
    n = 20000
    shaft = np.linspace(10.0, 14.0, n)
    acc = np.sin(2 * np.pi * np.cumsum(shaft) / FS * 20)
    np.savez(d / "run.npz", acc=acc, tach=_tach(n, FS, shaft, ppr=2))
    (d / "m.json").write_text(json.dumps([
        {"path": "run.npz", "variable": ["acc", "tach"], "channels": None, "fs": FS, "tach": 1,
         "pulses_per_rev": 2, "channel_names": ["acc"], "load": 5, "fault_type": "healthy", "severity": 0}
    ]))
    b = read_recorded(d / "m.json", window=4000)
    assert b.channels == ["acc"] and b.signals.shape == (5, 4000)
    whole = read_recorded(d / "m.json")
    inner = slice(1000, n - 1000)
    np.testing.assert_allclose(whole.speed[0, inner], shaft[inner], rtol=5e-3)
    revs = whole.tach[0]
    np.testing.assert_allclose(np.diff(revs), 1 / np.interp(revs[:-1], np.arange(n) / FS, shaft), rtol=0.03)
    assert b.meta.speed_hz.is_monotonic_increasing
    assert all(len(t) > 0 and t.min() >= 0 and t.max() < 4000 / FS for t in b.tach)
    # without fs there is no time base for the tach
    doc = json.loads((d / "m.json").read_text())
    doc[0]["fs"] = None
    (d / "m.json").write_text(json.dumps(doc))
    with pytest.raises(ParameterError, match=r"recordings\[0\]: a 'tach' channel needs the sampling rate"):
        read_recorded(d / "m.json")


def test_wav_fs_from_file_and_conflict(tmp_path, rng):
    d = tmp_path / "w"
    d.mkdir()
    scipy.io.wavfile.write(d / "a.wav", 8000, rng.standard_normal(800).astype(np.float32))
    (d / "m.json").write_text(json.dumps([{"path": "a.wav", "speed": 20, "fault_type": "healthy", "severity": 0}]))
    b = read_recorded(d / "m.json")
    assert b.fs == 8000.0 and b.meta.condition[0] == "speed20hz" and np.isnan(b.meta.load[0])
    with pytest.raises(ParameterError, match="states fs=8000 Hz but fs=4000 Hz"):
        read_recorded(d / "m.json", fs=4000)


def test_missing_file_names_row_and_path_and_writes_nothing(rig, tmp_path):
    doc = json.loads((rig / "manifest.json").read_text())
    doc["recordings"][2]["path"] = "raw/gone.csv.gz"
    (rig / "manifest.json").write_text(json.dumps(doc))
    with pytest.raises(FileNotFoundError, match=r"manifest\.json recordings\[2\]: file 'raw/gone\.csv\.gz' not found "
                                                r"\(looked for .*raw/gone\.csv\.gz\)"):
        import_recorded(rig / "manifest.json", tmp_path / "ds")
    assert not (tmp_path / "ds").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".ds")]


def test_bad_file_names_row_and_keeps_existing_dataset(rig, tmp_path):
    out = import_recorded(rig / "manifest.json", tmp_path / "ds")
    before = (out / "signals.npy").read_bytes()
    frame = pd.read_csv(rig / "raw" / "r3.csv.gz")
    frame.loc[1234, "acc_y"] = np.nan
    frame.to_csv(rig / "raw" / "r3.csv.gz", index=False)
    with pytest.raises(DataFormatError, match=r"recordings\[3\]: .*r3\.csv\.gz: column 'acc_y' .* at row 1234"):
        import_recorded(rig / "manifest.json", out, overwrite=True)
    assert (out / "signals.npy").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds", "rig"]


def test_manifest_field_errors(tmp_path, rng):
    d = tmp_path / "e"
    d.mkdir()
    pd.DataFrame({"a": rng.standard_normal(100)}).to_csv(d / "x.csv", index=False)
    (d / "m.csv").write_text("path,speed,fault_type,severty\nx.csv,30,healthy,1\n")
    with pytest.raises(DataFormatError, match="unknown field 'severty'. Did you mean 'severity'"):
        read_manifest(d / "m.csv")
    (d / "m.csv").write_text("path,speed,fault_type\nx.csv,30,healthy\n")
    with pytest.raises(DataFormatError, match=r"row 1 \(line 2\): missing required field\(s\) \['severity'\]"):
        read_manifest(d / "m.csv")
    (d / "m.csv").write_text("path,fault_type,severity\nx.csv,healthy,0\n")
    with pytest.raises(DataFormatError, match="no speed given"):
        read_recorded(d / "m.csv")
    (d / "m.csv").write_text("path,speed,fault_type,severity,channels\nx.csv,30,healthy,0,b\n")
    with pytest.raises(DataFormatError, match=r"row 1 \(line 2\): .*x\.csv: no column 'b'. Available columns are \['a'\]"):
        read_recorded(d / "m.csv")
    (d / "m.yaml").write_text("- path: x.csv\n")
    with pytest.raises(DataFormatError, match="YAML is not supported"):
        read_manifest(d / "m.yaml")
    table, info = read_manifest(d / "m.csv")
    assert list(table.path) == ["x.csv"] and table.abs_path[0].endswith("x.csv") and info == {}


def test_different_lengths_warn_and_truncate(tmp_path, rng):
    d = tmp_path / "l"
    d.mkdir()
    for i, n in enumerate([500, 700]):
        np.save(d / f"{i}.npy", rng.standard_normal(n))
    (d / "m.json").write_text(json.dumps({"defaults": {"speed": 10, "fault_type": "healthy", "severity": 0},
                                          "recordings": [{"path": "0.npy"}, {"path": "1.npy"}]}))
    with pytest.warns(UserWarning, match="different lengths \\(500 to 700 samples\\); all are truncated to 500"):
        b = read_recorded(d / "m.json")
    assert b.signals.shape == (2, 500) and list(b.meta.n_samples_file) == [500, 700]
    with pytest.raises(ParameterError, match=r"recordings\[0\]: the file has 500 samples, fewer than the window"):
        read_recorded(d / "m.json", window=600)
