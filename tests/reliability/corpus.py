"""The bad-input and fault corpus of the gearpipe command line.

Each :class:`Case` builds its input from small valid material (a dataset of 8
signals x 512 samples, a synthetic feature table, a recording) by one
mutation, runs ``gearpipe`` in-process and says what must come out: the exit
status, a fragment naming the culprit in a one-line message, and what must be
on disk afterwards.  :func:`run_case` classifies the outcome as

* ``clear``: the expected exit status and one line ``gearpipe CMD: error: ...``
  naming the culprit (or, for a valid input, success);
* ``traceback``: an exception escaped, or the message is not one line or does
  not name the culprit;
* ``accepted``: garbage went through with exit status 0;
* ``data loss``: what was on disk before is gone or damaged.

``python tests/reliability/corpus.py`` prints the counts per class (run it
with another ``PYTHONPATH`` to count an older tree).  The tests in
``test_cli_corpus.py`` run every case.
"""
from __future__ import annotations

import contextlib
import io
import json
import signal
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

N_SIGNALS, N_SAMPLES = 8, 512
FEATURES = (
    "c1_mean", "c1_std", "c1_rms", "c1_sqrt_amplitude", "c1_mean_abs", "c1_skewness", "c1_kurtosis",
    "c1_peak", "c1_peak_to_peak", "c1_crest_factor", "c1_clearance_factor", "c1_shape_factor",
    "c1_impulse_factor", "c1_spectral_entropy", "c2_spectral_entropy", "c1_envelope_entropy",
    "c2_envelope_entropy", "c1_energy", "c2_energy", "energy_entropy",
)


# ----------------------------------------------------------------------------- valid material
def _meta(n=N_SIGNALS):
    sev = np.arange(n) % 2
    speed = np.where(np.arange(n) < n // 2, 20.0, 30.0)
    return pd.DataFrame({
        "signal_id": [f"s{i}" for i in range(n)],
        "recording_id": [f"r{i}" for i in range(n)],
        "fault_type": np.where(sev == 0, "healthy", "crack"),
        "severity": sev,
        "severity_value": sev * 0.5,
        "speed_hz": speed,
        "load": 10.0,
        "mesh_hz": speed * 20,
        "condition": [f"speed{s:g}hz_load10" for s in speed],
    })


def make_dataset(path):
    """A valid dataset: 8 signals x 512 samples, two classes, two speeds, with speed and tach."""
    from gearpipe.io import SignalBatch, write_dataset

    rng = np.random.default_rng(0)
    t = np.arange(N_SAMPLES) / 4096.0
    meta = _meta()
    sig = np.stack([np.sin(2 * np.pi * m * t) * (1 + s) + 0.3 * rng.standard_normal(N_SAMPLES)
                    for m, s in zip(meta["mesh_hz"], meta["severity"])]).astype(np.float32)
    speed = np.repeat(meta["speed_hz"].to_numpy()[:, None], N_SAMPLES, axis=1).astype(np.float32)
    tach = [np.arange(0, N_SAMPLES / 4096.0, 1 / f) for f in meta["speed_hz"]]
    batch = SignalBatch(signals=sig, fs=4096.0, meta=meta, speed=speed, tach=tach, channels=["acc"],
                        units={"signals": "m/s^2"}, info={"corpus": True})
    return write_dataset(batch, path)


def make_table(n=24, seed=0):
    """A synthetic feature table as 'gearpipe features' writes it: 20 features, metadata, attrs."""
    rng = np.random.default_rng(seed)
    sev = np.arange(n) % 2
    speed = np.where(np.arange(n) % 4 < 2, 20.0, 30.0)
    df = pd.DataFrame(rng.standard_normal((n, len(FEATURES))) + sev[:, None], columns=list(FEATURES))
    df["speed_hz"], df["load"] = speed, 10.0
    df["signal_id"] = [f"s{i}" for i in range(n)]
    df["recording_id"] = [f"r{i}" for i in range(n)]
    df["fault_type"] = np.where(sev == 0, "healthy", "crack")
    df["severity"], df["severity_value"] = sev, sev * 0.5
    df["mesh_hz"] = speed * 20
    df["condition"] = [f"speed{s:g}hz_load10" for s in speed]
    df.attrs["features"] = {"method": "emd", "n_components": 4, "random_state_entropy": 0,
                            "decompose_options": {}, "window": N_SAMPLES}
    return df


def write_parquet(df, path):
    df.to_parquet(path, index=False)
    return path


# ----------------------------------------------------------------------------- cases
@dataclass
class Case:
    """One bad input or fault: ``build(work) -> argv``; ``state(work) -> None or what is wrong on disk``."""

    name: str
    group: str
    build: object
    culprit: str
    code: int = 1
    state: object = None
    needs: tuple = ()
    tags: dict = field(default_factory=dict)


def _copy_dataset(work, name="ds"):
    import shutil

    dst = work / name
    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(work / "base", dst)
    return dst


def _dataset_case(name, mutate, culprit, code=1):
    """A corrupt dataset given to 'gearpipe features'."""
    def build(work):
        ds = _copy_dataset(work)
        mutate(ds)
        return ["features", str(ds), "--out", str(work / "f.parquet"), "--no-progress"]

    return Case(name, "dataset", build, culprit, code)


def _manifest(ds, **changes):
    m = json.loads((ds / "manifest.json").read_text())
    m.update(changes)
    (ds / "manifest.json").write_text(json.dumps(m))


def _meta_edit(ds, func):
    meta = pd.read_csv(ds / "meta.csv", dtype=str)
    func(meta)
    meta.to_csv(ds / "meta.csv", index=False)


def _meta_rows(ds, n):
    meta = pd.read_csv(ds / "meta.csv", dtype=str)
    meta.iloc[:n].to_csv(ds / "meta.csv", index=False)


def _set(col, row, value):
    def f(meta):
        meta.loc[row, col] = value
    return f


def _truncate(name, keep=200):
    def f(ds):
        data = (ds / name).read_bytes()
        (ds / name).write_bytes(data[:keep])
    return f


def _tach(times=None, offsets=None):
    def f(ds):
        with np.load(ds / "tach.npz") as z:
            t, o = z["times"], z["offsets"]
        np.savez(ds / "tach.npz", times=t if times is None else times(t), offsets=o if offsets is None else offsets(o))
    return f


def _speed(func):
    def f(ds):
        s = np.load(ds / "speed.npy")
        np.save(ds / "speed.npy", func(s.copy()))
    return f


def _zero_signals(ds):
    s = np.load(ds / "signals.npy")
    s[:] = 0
    np.save(ds / "signals.npy", s)


def _nan_signal(ds):
    s = np.load(ds / "signals.npy")
    s[1, 7] = np.nan
    np.save(ds / "signals.npy", s)


def _dataset_cases():
    C = _dataset_case
    return [
        C("truncated signals.npy", _truncate("signals.npy"), "signals.npy"),
        C("object-dtype signals.npy", lambda ds: np.save(ds / "signals.npy", np.array([[1, "a"]] * N_SIGNALS,
                                                                                    dtype=object)), "signals.npy"),
        C("float64 signals.npy", lambda ds: np.save(ds / "signals.npy",
                                                    np.load(ds / "signals.npy").astype(np.float64)), "float64"),
        C("NaN in signals", _nan_signal, "NaN"),
        C("signals of the wrong shape", lambda ds: np.save(ds / "signals.npy",
                                                           np.zeros((N_SIGNALS, 100), np.float32)), "shape"),
        C("signals.npy missing", lambda ds: (ds / "signals.npy").unlink(), "signals.npy"),
        C("all-zero signals (dead sensor)", _zero_signals, "constant"),
        C("manifest.json missing", lambda ds: (ds / "manifest.json").unlink(), "manifest.json"),
        C("manifest.json not JSON", lambda ds: (ds / "manifest.json").write_text("{not json"), "manifest.json"),
        C("manifest.json a list", lambda ds: (ds / "manifest.json").write_text("[1, 2]"), "manifest.json"),
        C("manifest without fs", lambda ds: _manifest_drop(ds, "fs"), "fs"),
        C("manifest fs 'abc'", lambda ds: _manifest(ds, fs="abc"), "fs"),
        C("manifest fs negative", lambda ds: _manifest(ds, fs=-1), "fs"),
        C("manifest n_signals text", lambda ds: _manifest(ds, n_signals="8"), "n_signals"),
        C("manifest format foreign", lambda ds: _manifest(ds, format="other"), "format"),
        C("manifest version newer", lambda ds: _manifest(ds, version=99), "version"),
        C("manifest dtype float64 over float32", lambda ds: _manifest(ds, dtype="float64"), "dtype"),
        C("manifest channels not a list", lambda ds: _manifest(ds, channels="acc"), "channels"),
        C("has_speed true, speed.npy missing", lambda ds: (ds / "speed.npy").unlink(), "has_speed"),
        C("has_tach true, tach.npz missing", lambda ds: (ds / "tach.npz").unlink(), "has_tach"),
        C("tach offsets not increasing", _tach(offsets=lambda o: o[::-1].copy()), "offsets"),
        C("tach.npz corrupt", _truncate("tach.npz", 50), "tach.npz"),
        C("speed.npy NaN", _speed(lambda s: np.where(np.arange(s.shape[1]) == 3, np.nan, s).astype(np.float32)),
          "speed"),
        C("speed.npy negative", _speed(lambda s: -s), "speed"),
        C("speed.npy truncated", _truncate("speed.npy", 100), "speed.npy"),
        C("empty meta.csv", lambda ds: (ds / "meta.csv").write_text(""), "meta.csv"),
        C("meta.csv missing", lambda ds: (ds / "meta.csv").unlink(), "meta.csv"),
        C("meta.csv lacks severity", lambda ds: _meta_edit(ds, lambda m: m.pop("severity")),
          "severity"),
        C("meta.csv one row short", lambda ds: _meta_rows(ds, N_SIGNALS - 1), "rows"),
        C("speed_hz negative", lambda ds: _meta_edit(ds, _set("speed_hz", 2, "-20")), "speed_hz"),
        C("speed_hz zero", lambda ds: _meta_edit(ds, _set("speed_hz", 2, "0")), "speed_hz"),
        C("speed_hz NaN", lambda ds: _meta_edit(ds, _set("speed_hz", 2, "")), "speed_hz"),
        C("load 'heavy'", lambda ds: _meta_edit(ds, _set("load", 1, "heavy")), "load"),
        C("duplicate signal_id", lambda ds: _meta_edit(ds, _set("signal_id", 3, "s0")), "signal_id"),
        C("severity 'abc'", lambda ds: _meta_edit(ds, _set("severity", 1, "abc")), "severity"),
        C("severity -1", lambda ds: _meta_edit(ds, _set("severity", 1, "-1")), "severity"),
        C("severity 1.5", lambda ds: _meta_edit(ds, _set("severity", 1, "1.5")), "severity"),
        C("healthy with severity 2", lambda ds: _meta_edit(ds, _set("severity", 0, "2")), "healthy"),
        C("one recording_id, two classes", lambda ds: _meta_edit(ds, _set("recording_id", 1, "r0")),
          "recording_id"),
        C("dataset path is a file", lambda ds: _replace_by_file(ds), "not a dataset directory"),
    ]


def _manifest_drop(ds, key):
    m = json.loads((ds / "manifest.json").read_text())
    m.pop(key)
    (ds / "manifest.json").write_text(json.dumps(m))


def _replace_by_file(ds):
    import shutil

    shutil.rmtree(ds)
    ds.write_text("not a dataset")


# --- feature tables given to train / evaluate
def _table_case(name, mutate, culprit, code=1, command=("train",), extra=(), fmt="parquet"):
    def build(work):
        df = make_table()
        df = mutate(df) if mutate is not None else df
        path = work / f"t.{fmt}"
        if fmt == "parquet":
            write_parquet(df, path)
        else:
            df.to_csv(path, index=False)
        return [*command, str(path), "--tracking-uri", work.store_uri, "--no-progress", *extra]

    return Case(name, "table", build, culprit, code)


def _drop(col):
    return lambda df: df.drop(columns=col)


def _with(col, values):
    def f(df):
        df = df.copy()
        df[col] = values
        return df
    return f


def _table_cases():
    T = _table_case
    n = len(make_table())
    return [
        T("table without severity", _drop("severity"), "severity"),
        T("table without recording_id", _drop("recording_id"), "recording_id"),
        T("empty table", lambda df: df.iloc[:0], "no rows"),
        T("one class", _with("severity", 0) if False else (lambda df: _one_class(df)), "two severity classes"),
        T("one class, 3 rows", lambda df: _one_class(df).iloc[:3], "two severity classes"),
        T("float severities", _with("severity", np.linspace(0, 1, n)), "severity"),
        T("NaN severities", _with("severity", np.where(np.arange(n) == 2, np.nan, np.arange(n) % 2)), "severity"),
        T("text severities", _with("severity", ["abc"] * n), "severity"),
        T("NaN in a feature", _with("c1_rms", np.where(np.arange(n) == 4, np.nan, 1.0)), "c1_rms"),
        T("--by a column that does not exist", None, "nonexist_col", code=2, extra=("--by", "nonexist_col")),
        T("evaluate loco on one class", lambda df: _one_class(df), "two severity classes",
          command=("evaluate", "--protocol", "loco")),
        T("CSV table without settings", None, "does not record", code=2, fmt="csv"),
    ]


def _one_class(df):
    df = df.copy()
    df["severity"], df["fault_type"], df["severity_value"] = 0, "healthy", 0.0
    return df


# --- predict
def _recording(work, zero=False):
    path = work / ("zero.npy" if zero else "rec.npy")
    x = np.zeros(4 * N_SAMPLES) if zero else np.random.default_rng(1).standard_normal(4 * N_SAMPLES)
    np.save(path, x)
    return path


def _predict_case(name, extra, culprit, code=2, zero=False):
    def build(work):
        uri = work.model_uri
        return ["predict", str(_recording(work, zero)), "--model-uri", uri, "--speed", "20", "--load", "10",
                "--tracking-uri", work.store_uri, *extra]

    return Case(name, "predict", build, culprit, code, needs=("model",))


def _predict_cases():
    P = _predict_case
    return [
        P("predict --window 0", ("--window", "0"), "--window"),
        P("predict --hop 0", ("--hop", "0"), "--hop"),
        P("predict --hop -5", ("--hop", "-5"), "--hop"),
        P("predict --speed -5", ("--speed", "-5"), "--speed"),
        P("predict --speed 0", ("--speed", "0"), "--speed"),
        P("predict --out /proc/x.csv", ("--out", "/proc/gearpipe-x.csv"), "/proc/gearpipe-x.csv", code=1),
        P("predict at another window than trained", ("--window", "256"), "--window"),
        P("predict on an all-zero recording", (), "constant", code=1, zero=True),
    ]


# --- import readers
def _import_case(name, write, culprit, code=1, rows=None):
    def build(work):
        d = work / "rec"
        d.mkdir(exist_ok=True)
        fname = write(d)
        recs = rows(fname) if rows else [{"path": fname, "speed": 30, "load": 10, "fault_type": "healthy",
                                           "severity": 0}]
        (d / "m.json").write_text(json.dumps(recs))
        return ["import", str(d / "m.json"), "--out", str(work / "imported"), "--fs", "1000"]

    return Case(name, "import", build, culprit, code)


def _good_csv(d, name="good.csv"):
    pd.DataFrame({"acc": np.random.default_rng(2).standard_normal(2000)}).to_csv(d / name, index=False)
    return name


def _two_rows(first, second):
    def rows(fname):
        return [{"path": fname, "speed": 30, "load": 10, **first}, {"path": fname, "speed": 30, "load": 10, **second}]
    return rows


def _import_cases():
    I = _import_case

    def bad_mat(d):
        (d / "x.mat").write_bytes(b"MATLAB 5.0 MAT-file" + b"\0" * 120 + b"\x01\x02garbage")
        return "x.mat"

    def bad_npz(d):
        (d / "x.npz").write_bytes(b"PK\x03\x04 this is no zip")
        return "x.npz"

    def empty_wav(d):
        (d / "x.wav").write_bytes(b"")
        return "x.wav"

    def header_wav(d):
        import scipy.io.wavfile

        scipy.io.wavfile.write(d / "x.wav", 1000, np.zeros(0, np.int16))
        return "x.wav"

    def bad_npy(d):
        np.save(d / "x.npy", np.arange(1000.0))
        (d / "x.npy").write_bytes((d / "x.npy").read_bytes()[:300])
        return "x.npy"

    def text_csv(d):
        (d / "x.csv").write_text("acc\n1\n2\nabc\n")
        return "x.csv"

    def zip_npz(d):
        with zipfile.ZipFile(d / "x.npz", "w") as z:
            z.writestr("acc.npy", b"\x93NUMPY garbage")
        return "x.npz"

    return [
        I("malformed .mat", bad_mat, "x.mat"),
        I("malformed .npz (not a zip)", bad_npz, "x.npz"),
        I("malformed .npz (bad member)", zip_npz, "x.npz"),
        I("zero-length WAV", empty_wav, "x.wav"),
        I("WAV with no samples", header_wav, "x.wav"),
        I("truncated .npy", bad_npy, "x.npy"),
        I("text in a CSV column", text_csv, "x.csv"),
        I("severity -1", _good_csv, "severity",
          rows=lambda f: [{"path": f, "speed": 30, "load": 10, "fault_type": "crack", "severity": -1}]),
        I("healthy with severity 2", _good_csv, "healthy",
          rows=lambda f: [{"path": f, "speed": 30, "load": 10, "fault_type": "healthy", "severity": 2}]),
        I("one file twice with conflicting labels", _good_csv, "listed again",
          rows=_two_rows({"fault_type": "healthy", "severity": 0}, {"fault_type": "crack", "severity": 1})),
        I("one file twice, two recording_ids, conflicting labels", _good_csv, "listed again",
          rows=_two_rows({"fault_type": "healthy", "severity": 0, "recording_id": "a"},
                         {"fault_type": "crack", "severity": 1, "recording_id": "b"})),
        I("two files under one recording_id, two classes", lambda d: _good_csv(d, "a.csv") and _good_csv(d, "b.csv"),
          "recording_id", rows=lambda f: [
              {"path": "a.csv", "speed": 30, "load": 10, "fault_type": "healthy", "severity": 0, "recording_id": "r"},
              {"path": "b.csv", "speed": 30, "load": 10, "fault_type": "crack", "severity": 1, "recording_id": "r"}]),
        I("negative speed", _good_csv, "speed",
          rows=lambda f: [{"path": f, "speed": -30, "load": 10, "fault_type": "healthy", "severity": 0}]),
    ]


# --- simulate options and targets
_SMALL = ("--model", "1dof", "--n-samples", "256", "--repetitions", "1", "--severities", "0,0.5", "--no-progress")


def _sim_case(name, extra, culprit, code=2, out=None, prepare=None, state=None, small=True):
    def build(work):
        target = out(work) if callable(out) else (out or str(work / "sim"))
        if prepare is not None:
            prepare(work)
        opts = dict(zip(["--speeds", "--loads"], ["20", "10"]))
        extra_keys = set(extra[::2])
        base = [a for k, v in opts.items() if k not in extra_keys for a in (k, v)]
        return ["simulate", "--out", target, *(list(_SMALL) if small else []), *base, *extra]

    return Case(name, "simulate", build, culprit, code, state)


def _user_file(work):
    (work / "afile").write_text("precious")


def _file_intact(work):
    p = work / "afile"
    return None if p.is_file() and p.read_text() == "precious" else "the user's file at --out was replaced"


def _user_folder(work):
    (work / "notes").mkdir(exist_ok=True)
    (work / "notes" / "todo.txt").write_text("precious")


def _folder_intact(work):
    p = work / "notes" / "todo.txt"
    return None if p.is_file() and p.read_text() == "precious" else "the user's folder at --out was replaced"


def _existing_dataset(work):
    _copy_dataset(work, "sim")


def _dataset_intact(work):
    from gearpipe.io import load_dataset

    try:
        ds = load_dataset(work / "sim")
    except Exception as err:  # noqa: BLE001 - any failure means the dataset is damaged
        return f"the existing dataset no longer loads ({err})"
    return None if ds.n_signals == N_SIGNALS else "the existing dataset was replaced"


def _simulate_cases():
    S = _sim_case
    return [
        S("--speeds 1e6 (mesh above Nyquist)", ("--speeds", "1e6"), "Nyquist"),
        S("--loads 1e9", ("--loads", "1e9"), "loads"),
        S("--loads -10", ("--loads", "-10"), "loads"),
        S("--loads 0 (all-zero signals)", ("--loads", "0"), "loads"),
        S("--fault-types crack,crack", ("--fault-types", "crack,crack"), "more than once"),
        S("--speeds 20,20", ("--speeds", "20,20"), "more than once"),
        S("--n-samples 1e11", ("--n-samples", "100000000000"), "n_samples", small=False),
        S("--out /sys/gp", (), "/sys/gp", code=1, out="/sys/gp"),
        S("--out /proc/gp", (), "/proc/gp", code=1, out="/proc/gp"),
        S("--out a regular file", (), "not a folder", out=lambda w: str(w / "afile"), prepare=_user_file,
          state=_file_intact),
        S("--out a regular file --overwrite", ("--overwrite",), "not a folder", out=lambda w: str(w / "afile"),
          prepare=_user_file, state=_file_intact),
        S("--out a user folder --overwrite", ("--overwrite",), "not a gearpipe dataset",
          out=lambda w: str(w / "notes"), prepare=_user_folder, state=_folder_intact),
        S("--out an existing dataset, no --overwrite", (), "already exists", prepare=_existing_dataset,
          state=_dataset_intact),
        S("--out an existing dataset and a bad option", ("--loads", "-10", "--overwrite"), "loads",
          prepare=_existing_dataset, state=_dataset_intact),
    ]


# --- tracking stores
def _tracking_cases():
    def build(uri):
        def b(work):
            write_parquet(make_table(), work / "t.parquet")
            return ["train", str(work / "t.parquet"), "--tracking-uri", uri, "--no-progress"]
        return b

    return [
        Case("tracking server that does not answer", "tracking", build("http://127.0.0.1:9/"), "127.0.0.1:9"),
        Case("file store in /proc", "tracking", build("file:///proc/mlruns"), "/proc"),
        Case("sqlite store in a missing folder", "tracking", build("sqlite:////nonexistent/folder/mlflow.db"),
             "/nonexistent/folder"),
    ]


def all_cases():
    return _dataset_cases() + _table_cases() + _predict_cases() + _import_cases() + _simulate_cases() \
        + _tracking_cases()


# ----------------------------------------------------------------------------- running
class Work(type(Path())):
    """The case folder, carrying the shared store URI and model URI."""

    store_uri = ""
    model_uri = ""


def _one_line_error(err, command):
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith(f"gearpipe {command}: error: ") or ": error: " in ln]
    return errors[-1] if len(errors) == 1 and not any("Traceback" in ln for ln in lines) else None


class _Timeout(Exception):
    pass


def run_case(case, work, *, timeout=120):
    """Run ``case`` in ``work``; return (outcome, exit status, the error line or what went wrong)."""
    import warnings

    from gearpipe.cli._main import main

    argv = case.build(work)
    err, out = io.StringIO(), io.StringIO()

    def alarm(signum, frame):
        raise _Timeout

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(timeout)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse
                code = exc.code
    except _Timeout:
        return "accepted", None, f"still running after {timeout} s"
    except BaseException as exc:  # noqa: BLE001 - classified, not hidden
        lost = case.state(work) if case.state else None
        return ("data loss" if lost else "traceback"), None, f"{type(exc).__name__}: {exc}"[:300]
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    lost = case.state(work) if case.state else None
    if lost:
        return "data loss", code, lost
    if code == 0:
        return "accepted", code, "exit 0"
    line = _one_line_error(err.getvalue(), argv[0])
    if line is None or case.culprit.lower() not in line.lower():
        return "traceback", code, (line or err.getvalue().strip()[-300:])
    return "clear", code, line  # the tests check the exit status too; the counts do not


def prepare_work(root, name):
    """A fresh case folder under ``root`` holding a copy-source dataset 'base'."""
    import shutil

    work = Work(root / name)
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    base = Path(root) / "_base"
    if not base.exists():
        make_dataset(base)
    shutil.copytree(base, work / "base")
    return work


def train_model(root):
    """Train once on the synthetic table; return (store URI, model URI)."""
    from gearpipe.cli._main import main

    root = Path(root)
    uri = f"sqlite:///{root / 'mlflow.db'}"
    table = write_parquet(make_table(), root / "train.parquet")
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert main(["train", str(table), "--tracking-uri", uri, "--no-progress", "--cv", "2"]) == 0
    model = [ln.split()[1] for ln in out.getvalue().splitlines() if ln.startswith("model ")][0]
    return uri, model


def count(root):
    """Run the whole corpus under ``root``; print one line per case and the counts per class."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    uri, model = train_model(root)
    totals, rows = {}, []
    for i, case in enumerate(all_cases()):
        work = prepare_work(root, f"c{i:03d}")
        work.store_uri, work.model_uri = uri, model
        outcome, code, text = run_case(case, work)
        totals.setdefault(case.group, {}).setdefault(outcome, 0)
        totals[case.group][outcome] += 1
        rows.append((case.group, case.name, outcome, code, text))
        status = "" if code == case.code or outcome != "clear" else f" (exit {code}, the rule says {case.code})"
        print(f"{outcome:10s} {case.group:9s} {case.name:45s} exit={code}{status} {text[:160]}", flush=True)
    print()
    classes = ("clear", "traceback", "accepted", "data loss")
    print(f"{'group':10s} " + " ".join(f"{c:>10s}" for c in classes))
    for group, t in totals.items():
        print(f"{group:10s} " + " ".join(f"{t.get(c, 0):10d}" for c in classes))
    allc = {c: sum(t.get(c, 0) for t in totals.values()) for c in classes}
    print(f"{'all':10s} " + " ".join(f"{allc[c]:10d}" for c in classes) + f"   ({len(rows)} cases)")
    return rows


if __name__ == "__main__":  # python tests/reliability/corpus.py [ROOT]
    import tempfile

    count(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="gearpipe-corpus-")))
