"""Round-trips and error messages of gearpipe.io.read_signal, one file format at a time."""
import gzip

import h5py
import numpy as np
import pandas as pd
import pytest
import scipy.io
import scipy.io.wavfile

from gearpipe._validation import DataFormatError, ParameterError
from gearpipe.io import SUPPORTED_FORMATS, read_signal


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)


@pytest.fixture
def table(rng):
    """Three channels of 500 samples, as a DataFrame."""
    return pd.DataFrame(rng.standard_normal((500, 3)), columns=["a1", "a2", "tach"])


# ----------------------------------------------------------------------- CSV


def test_csv_by_name_and_index(tmp_path, table):
    path = tmp_path / "rec.csv"
    table.to_csv(path, index=False)
    data, fs, names = read_signal(path, column="a2")
    assert data.shape == (500,) and fs is None and names == ["a2"]
    np.testing.assert_allclose(data, table["a2"].to_numpy(), rtol=1e-12)
    data, _, names = read_signal(path, column=[2, "a1"])
    assert data.shape == (2, 500) and names == ["tach", "a1"]
    np.testing.assert_allclose(data, table[["tach", "a1"]].to_numpy().T, rtol=1e-12)
    data, _, names = read_signal(path)
    assert data.shape == (3, 500) and names == ["a1", "a2", "tach"]
    # a list of one column keeps the channel axis
    data, _, _ = read_signal(path, column=["a1"])
    assert data.shape == (1, 500)


def test_csv_gz_roundtrip(tmp_path, table):
    path = tmp_path / "rec.csv.gz"
    table.to_csv(path, index=False, compression="gzip")
    data, _, names = read_signal(path, column=["a1", "a2"], fs=1000.0)
    np.testing.assert_allclose(data, table[["a1", "a2"]].to_numpy().T, rtol=1e-12)
    assert read_signal(path, fs=1000.0)[1] == 1000.0


def test_csv_without_header(tmp_path, table):
    path = tmp_path / "nohead.csv.gz"
    with gzip.open(path, "wt") as fh:
        table.to_csv(fh, index=False, header=False)
    data, _, names = read_signal(path, column=1)
    np.testing.assert_allclose(data, table["a2"].to_numpy(), rtol=1e-12)
    assert names == ["col1"]
    with pytest.raises(DataFormatError, match="no header row.*0-based index"):
        read_signal(path, column="a2")
    # forcing header=True takes the first data line as names
    data, _, _ = read_signal(path, header=True, column=0)
    assert data.shape == (499,)


def test_csv_missing_column_lists_available(tmp_path, table):
    path = tmp_path / "rec.csv"
    table.to_csv(path, index=False)
    with pytest.raises(DataFormatError, match=r"rec\.csv: no column 'a_2'.*'a1', 'a2', 'tach'.*Did you mean 'a2'"):
        read_signal(path, column="a_2")
    with pytest.raises(DataFormatError, match="column index 7 is out of range; the file has 3"):
        read_signal(path, column=7)


@pytest.mark.parametrize("bad", ["nan", "", "inf", "oops"])
def test_csv_non_finite_names_file_column_row(tmp_path, table, bad):
    path = tmp_path / "bad.csv"
    lines = table.to_csv(index=False).splitlines()
    fields = lines[1 + 42].split(",")
    fields[1] = bad
    lines[1 + 42] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match=r"bad\.csv: column 'a2' .* at row 42 \(line 44 of the file\)"):
        read_signal(path, column="a2")
    # the other columns are fine
    assert read_signal(path, column="a1")[0].shape == (500,)


def test_unknown_extension_lists_formats(tmp_path):
    path = tmp_path / "rec.tdms"
    path.write_bytes(b"\x00")
    with pytest.raises(DataFormatError, match=r"rec\.tdms: unknown file format.*\.csv\.gz.*\.mat.*\.parquet"):
        read_signal(path)
    assert ".wav" in SUPPORTED_FORMATS


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothere.csv"):
        read_signal(tmp_path / "nothere.csv")


def test_variable_rejected_for_tables(tmp_path, table):
    path = tmp_path / "rec.csv"
    table.to_csv(path, index=False)
    with pytest.raises(ParameterError, match="use 'column' instead"):
        read_signal(path, variable="a1")


# ------------------------------------------------------------------ MATLAB v5


@pytest.fixture
def cwru_like(rng):
    return {
        "X097_DE_time": rng.standard_normal((600, 1)),
        "X097_FE_time": rng.standard_normal((600, 1)),
        "X097RPM": np.array([[1797.0]]),
        "fs": np.array([[12000.0]]),
        "multi": rng.standard_normal((600, 2)),
    }


def test_mat_v5_by_name_glob_and_regex(tmp_path, cwru_like):
    path = tmp_path / "97.mat"
    scipy.io.savemat(path, cwru_like)
    data, fs, names = read_signal(path, variable="X097_DE_time")
    np.testing.assert_array_equal(data, cwru_like["X097_DE_time"][:, 0])
    assert names == ["X097_DE_time"] and fs is None
    data, _, names = read_signal(path, variable="*_DE_time")
    assert names == ["X097_DE_time"]
    data, _, names = read_signal(path, variable="re:FE_time$")
    np.testing.assert_array_equal(data, cwru_like["X097_FE_time"][:, 0])
    # several variables become channels
    data, _, names = read_signal(path, variable=["*_DE_time", "*_FE_time"])
    assert data.shape == (2, 600) and names == ["X097_DE_time", "X097_FE_time"]
    # a 2-D variable: samples along the longer axis, columns are channels
    data, _, names = read_signal(path, variable="multi")
    np.testing.assert_array_equal(data, cwru_like["multi"].T)
    assert names == ["multi[0]", "multi[1]"]
    data, _, _ = read_signal(path, variable="multi", column=1)
    np.testing.assert_array_equal(data, cwru_like["multi"][:, 1])
    # fs stored in the file
    assert read_signal(path, variable="*_DE_time", fs_variable="fs")[1] == 12000.0
    with pytest.raises(ParameterError, match="states fs=12000 Hz but fs=10000 Hz"):
        read_signal(path, variable="*_DE_time", fs_variable="fs", fs=10000.0)


def test_mat_v5_missing_variable_lists_available(tmp_path, cwru_like):
    path = tmp_path / "97.mat"
    scipy.io.savemat(path, cwru_like)
    with pytest.raises(DataFormatError, match=r"97\.mat: no variable 'X098_DE_time'.*'X097_DE_time'.*'X097_FE_time'"
                                              r".*Did you mean 'X097_DE_time'"):
        read_signal(path, variable="X098_DE_time")
    with pytest.raises(DataFormatError, match="pattern '\\*_time' matches 2 names"):
        read_signal(path, variable="*_time")
    with pytest.raises(DataFormatError, match="say which one with variable"):
        read_signal(path)


def test_mat_v5_struct_field(tmp_path, rng):
    acc = rng.standard_normal(300)
    path = tmp_path / "s.mat"
    scipy.io.savemat(path, {"rec": {"acc": acc.reshape(-1, 1), "label": "healthy"}})
    data, _, names = read_signal(path, variable="rec.acc")
    np.testing.assert_array_equal(data, acc)
    assert names == ["rec.acc"]


def test_mat_v5_nan(tmp_path, rng):
    x = rng.standard_normal((400, 1))
    x[123, 0] = np.nan
    path = tmp_path / "nan.mat"
    scipy.io.savemat(path, {"acc": x})
    with pytest.raises(DataFormatError, match=r"nan\.mat: column 'acc' holds a non-finite value .* at sample 123"):
        read_signal(path)


# ---------------------------------------------------------------- MATLAB v7.3


def _write_mat73(path, variables, struct=None):
    """An HDF5 file laid out as MATLAB -v7.3 writes it (512-byte header, column-major arrays)."""
    with h5py.File(path, "w", userblock_size=512) as fh:
        for name, arr in variables.items():
            arr = np.atleast_2d(np.asarray(arr, dtype=np.float64))
            ds = fh.create_dataset(name, data=arr.T)  # MATLAB (n, k) is stored as (k, n)
            ds.attrs["MATLAB_class"] = np.bytes_("double")
        if struct:
            grp = fh.create_group(struct[0])
            grp.attrs["MATLAB_class"] = np.bytes_("struct")
            for name, arr in struct[1].items():
                ds = grp.create_dataset(name, data=np.atleast_2d(arr).T)
                ds.attrs["MATLAB_class"] = np.bytes_("double")
        fh.create_group("#refs#")
        label = fh.create_dataset("label", data=np.frombuffer("healthy".encode("utf-16-le"), np.uint16)[:, None])
        label.attrs["MATLAB_class"] = np.bytes_("char")
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Tue Jun 11 12:00:00 2024 HDF5 schema 1.00 ."
    with open(path, "r+b") as fh:
        fh.write(header.ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02" + b"IM")


def test_mat_v73_roundtrip(tmp_path, rng):
    acc = rng.standard_normal((700, 1))
    multi = rng.standard_normal((700, 3))
    path = tmp_path / "v73.mat"
    _write_mat73(path, {"acc": acc, "multi": multi, "Fs": [[25600.0]]}, struct=("rec", {"tach": acc[:, 0] * 2}))
    data, fs, names = read_signal(path, variable="acc", fs_variable="Fs")
    np.testing.assert_array_equal(data, acc[:, 0])
    assert fs == 25600.0 and names == ["acc"]
    data, _, names = read_signal(path, variable="multi")
    np.testing.assert_array_equal(data, multi.T)
    assert names == ["multi[0]", "multi[1]", "multi[2]"]
    data, _, _ = read_signal(path, variable="rec.tach")
    np.testing.assert_array_equal(data, acc[:, 0] * 2)
    data, _, _ = read_signal(path, variable="re:^mul", column=[0, 2])
    np.testing.assert_array_equal(data, multi[:, [0, 2]].T)


def test_mat_v73_missing_variable_lists_available(tmp_path, rng):
    path = tmp_path / "v73.mat"
    _write_mat73(path, {"acc": rng.standard_normal((50, 1)), "speed": rng.standard_normal((50, 1))})
    with pytest.raises(DataFormatError, match=r"v73\.mat: no variable 'accel'\. Available variables are "
                                              r"\['acc', 'speed'\]"):
        read_signal(path, variable="accel")


# ------------------------------------------------------------------ npy / npz


def test_npy_orientation_and_columns(tmp_path, rng):
    arr = rng.standard_normal((800, 3))  # (n_samples, n_channels) on disk
    np.save(tmp_path / "a.npy", arr)
    data, fs, names = read_signal(tmp_path / "a.npy")
    np.testing.assert_array_equal(data, arr.T)
    assert names == ["ch0", "ch1", "ch2"] and fs is None
    data, _, names = read_signal(tmp_path / "a.npy", column=2)
    np.testing.assert_array_equal(data, arr[:, 2])
    np.save(tmp_path / "b.npy", arr.T.astype(np.float32))
    data, _, _ = read_signal(tmp_path / "b.npy", column=[0])
    assert data.dtype == np.float32 and data.shape == (1, 800)
    data, _, _ = read_signal(tmp_path / "b.npy", time_axis=0)  # forced: 3 samples of 800 channels
    assert data.shape == (800, 3)


def test_npz_key(tmp_path, rng):
    x, y = rng.standard_normal(256), rng.standard_normal(256)
    np.savez(tmp_path / "r.npz", vib=x, tacho=y, fs=np.array(5000.0))
    data, fs, names = read_signal(tmp_path / "r.npz", variable="vib", fs_variable="fs")
    np.testing.assert_array_equal(data, x)
    assert fs == 5000.0 and names == ["vib"]
    with pytest.raises(DataFormatError, match=r"r\.npz: no key 'vibration'.*'vib'.*'tacho'"):
        read_signal(tmp_path / "r.npz", variable="vibration")
    with pytest.raises(DataFormatError, match="holds 3 keys"):
        read_signal(tmp_path / "r.npz")
    np.savez(tmp_path / "one.npz", only=x)
    np.testing.assert_array_equal(read_signal(tmp_path / "one.npz")[0], x)


# ----------------------------------------------------------------------- WAV


def test_wav_int16_scaled_fs_from_file(tmp_path, rng):
    pcm = (rng.uniform(-1, 1, (1000, 2)) * 32000).astype(np.int16)
    path = tmp_path / "r.wav"
    scipy.io.wavfile.write(path, 48000, pcm)
    data, fs, names = read_signal(path)
    assert fs == 48000.0 and names == ["ch0", "ch1"] and data.shape == (2, 1000)
    np.testing.assert_allclose(data, pcm.T / 32768.0)
    data, _, _ = read_signal(path, column=1, fs=48000)
    np.testing.assert_allclose(data, pcm[:, 1] / 32768.0)
    with pytest.raises(ParameterError, match="states fs=48000 Hz but fs=44100 Hz"):
        read_signal(path, fs=44100)


def test_wav_float(tmp_path, rng):
    x = rng.standard_normal(500).astype(np.float32)
    scipy.io.wavfile.write(tmp_path / "f.wav", 20000, x)
    data, fs, names = read_signal(tmp_path / "f.wav")
    np.testing.assert_array_equal(data, x)
    assert fs == 20000.0 and names == ["ch0"]


# ------------------------------------------------------------------- Parquet


def test_parquet_roundtrip_and_missing_column(tmp_path, table):
    path = tmp_path / "r.parquet"
    table.to_parquet(path)
    data, _, names = read_signal(path, column=["a1", "tach"])
    np.testing.assert_array_equal(data, table[["a1", "tach"]].to_numpy().T)
    data, _, _ = read_signal(path, column=1)
    np.testing.assert_array_equal(data, table["a2"].to_numpy())
    with pytest.raises(DataFormatError, match=r"r\.parquet: no column 'A1'.*\['a1', 'a2', 'tach'\]"):
        read_signal(path, column="A1")
    bad = table.copy()
    bad.loc[7, "a1"] = np.nan
    bad.to_parquet(tmp_path / "bad.parquet")
    with pytest.raises(DataFormatError, match=r"bad\.parquet: column 'a1' .* at row 7"):
        read_signal(tmp_path / "bad.parquet", column="a1")
