"""Property tests: a mutated dataset, manifest, metadata table or recording file either loads correctly or
raises the project's error class, never another exception.

Few examples each (``max_examples`` fixed, no deadline) to keep the suite short.
"""
import json
import shutil

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gearpipe._validation import DataFormatError, GearpipeError
from gearpipe.io import load_dataset, read_signal
from gearpipe.io._validate import validate_manifest, validate_meta

from .corpus import N_SAMPLES, N_SIGNALS, _meta, make_dataset

SETTINGS = settings(max_examples=30, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

JSON = st.recursive(st.none() | st.booleans() | st.integers(-10, 10**6) | st.floats(allow_nan=True)
                    | st.text(max_size=8), lambda c: st.lists(c, max_size=3)
                    | st.dictionaries(st.text(max_size=5), c, max_size=3), max_leaves=6)
MANIFEST_KEYS = ("format", "version", "n_signals", "n_samples", "fs", "channels", "dtype", "has_speed", "has_tach")
META_COLUMNS = ("signal_id", "recording_id", "fault_type", "severity", "severity_value", "speed_hz", "load",
                "mesh_hz", "condition")


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    root = tmp_path_factory.mktemp("valid")
    path = make_dataset(root / "ds")
    return path, load_dataset(path, mmap=False)


def _copy(valid, tmp_path_factory):
    dst = tmp_path_factory.mktemp("mut") / "ds"
    shutil.copytree(valid[0], dst)
    return dst


_KEEP = object()


def _same(a, b, *, fs=_KEEP):
    np.testing.assert_array_equal(np.asarray(a.signals), np.asarray(b.signals))
    pd.testing.assert_frame_equal(a.meta, b.meta)
    np.testing.assert_array_equal(np.asarray(a.speed), np.asarray(b.speed))
    assert len(a.tach) == len(b.tach) and all(np.array_equal(x, y) for x, y in zip(a.tach, b.tach))
    assert a.fs == (b.fs if fs is _KEEP else fs) and a.channels == b.channels


@SETTINGS
@given(key=st.sampled_from(MANIFEST_KEYS), value=JSON)
def test_manifest_field_mutation_loads_identically_or_is_refused(valid, tmp_path_factory, key, value):
    ds = _copy(valid, tmp_path_factory)
    manifest = json.loads((ds / "manifest.json").read_text())
    manifest[key] = value
    (ds / "manifest.json").write_text(json.dumps(manifest))
    try:
        back = load_dataset(ds)
    except DataFormatError:
        return
    _same(back, valid[1], fs=value if key == "fs" else _KEEP)


@SETTINGS
@given(name=st.sampled_from(["signals.npy", "speed.npy", "tach.npz", "manifest.json"]), frac=st.floats(0, 0.999))
def test_truncated_file_is_refused(valid, tmp_path_factory, name, frac):
    ds = _copy(valid, tmp_path_factory)
    data = (ds / name).read_bytes()
    keep = int(frac * len(data))
    if name == "manifest.json":
        keep = min(keep, data.rstrip().rfind(b"}"))  # cut before the closing brace
    (ds / name).write_bytes(data[:keep])
    with pytest.raises(DataFormatError, match=name.split(".")[0]):
        load_dataset(ds)


@SETTINGS
@given(name=st.sampled_from(["signals.npy", "speed.npy", "tach.npz", "meta.csv", "manifest.json"]),
       pos=st.floats(0, 0.999), byte=st.integers(0, 255))
def test_flipped_byte_never_escapes_as_another_exception(valid, tmp_path_factory, name, pos, byte):
    ds = _copy(valid, tmp_path_factory)
    data = bytearray((ds / name).read_bytes())
    data[int(pos * len(data))] = byte
    (ds / name).write_bytes(bytes(data))
    try:
        back = load_dataset(ds)
    except DataFormatError:
        return
    # it loaded: what the validation layer guarantees holds
    assert back.signals.dtype == np.float32 and back.signals.shape[0] == len(back.meta) == back.n_signals
    assert back.meta["signal_id"].is_unique and (back.meta["severity"] >= 0).all()
    assert np.isfinite(np.asarray(back.speed)).all() and (np.asarray(back.speed) >= 0).all()


@SETTINGS
@given(column=st.sampled_from(META_COLUMNS), row=st.integers(0, N_SIGNALS - 1),
       value=st.text(max_size=6) | st.floats(allow_nan=True).map(str) | st.integers(-5, 5).map(str))
def test_meta_cell_mutation_is_valid_or_refused(column, row, value):
    meta = _meta().astype(str)
    meta.loc[row, column] = value
    try:
        out = validate_meta(meta, "meta.csv")
    except DataFormatError as err:
        assert "meta.csv" in str(err)
        return
    assert out["severity"].dtype == np.int64 and (out["severity"] >= 0).all()
    assert np.isfinite(out["speed_hz"]).all() and (out["speed_hz"] > 0).all()
    assert out["signal_id"].is_unique


@SETTINGS
@given(manifest=st.dictionaries(st.sampled_from(MANIFEST_KEYS), JSON, min_size=len(MANIFEST_KEYS)))
def test_validate_manifest_raises_only_dataformaterror(manifest):
    try:
        validate_manifest(manifest, "manifest.json")
    except DataFormatError as err:
        assert str(err).startswith("manifest.json: ")
        return
    assert manifest["n_signals"] >= 1 and manifest["n_samples"] >= 1 and isinstance(manifest["channels"], list)


@SETTINGS
@given(ext=st.sampled_from(["npy", "npz", "mat", "wav", "csv"]), payload=st.binary(max_size=400),
       prefix=st.sampled_from([b"", b"\x93NUMPY", b"PK\x03\x04", b"MATLAB 5.0 MAT-file", b"RIFF", b"acc\n"]))
def test_import_readers_refuse_garbage_cleanly(tmp_path_factory, ext, payload, prefix):
    path = tmp_path_factory.mktemp("rd") / f"x.{ext}"
    path.write_bytes(prefix + payload)
    try:
        data, fs, names = read_signal(path, fs=1000.0)
    except (GearpipeError, TypeError) as err:  # TypeError only for a wrong argument type, never here
        assert not isinstance(err, TypeError), err
        assert str(path) in str(err) or "x." in str(err)
        return
    assert np.issubdtype(np.asarray(data).dtype, np.floating) and np.isfinite(data).all()


def test_the_valid_dataset_loads(valid):
    assert valid[1].n_signals == N_SIGNALS and valid[1].n_samples == N_SAMPLES
