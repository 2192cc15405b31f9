"""The README is a test: every command block runs, in order, in one temporary folder, at small sizes.

How the commands are run
------------------------
Every fenced ``sh`` block of README.md is a test (in README order, sharing one
working folder, so ``train`` finds what ``features`` wrote). Each line of a
block is one command, its trailing ``# comment`` dropped:

- ``.venv/bin/gearpipe ARGS`` runs the console script's function,
  ``gearpipe.cli._main.main(ARGS)``, in this process (the imports are paid
  once, not per line) with the working folder as cwd; ``.venv/bin/python FILE
  ARGS`` runs the repository's FILE in a subprocess with this interpreter and
  this checkout on PYTHONPATH; ``make run`` runs
  ``gearpipe run`` and ``make gap-bench`` runs ``gearpipe gap benchmark``
  (the Makefile's own commands); ``make test`` is this suite and is not run
  again from inside it.
- Sizes shrink by *appending* options to a command (:data:`SHRINK`): argparse
  keeps the last value of an option, so the README's own options are what is
  tested and only the grid and trial sizes change (fewer severities,
  repetitions and samples, a 1-DOF model with a short warm-up; fewer seeds,
  budgets and bootstrap replicates). Every appended option is an ordinary
  documented option of that command.
- ``../shared/data`` becomes ``$GEARPIPE_DATA`` (default ``../shared/data``).
  A command that needs the recorded data, or a dataset imported from it, is
  skipped, with its reason, when the data are absent.
- ``recording.csv`` (the user's recording in the README) is written by the
  test from one signal of the simulated dataset ``runs/sim``.
- Lines in :data:`NOT_RUN` are not run, each with its reason (printed).
"""
from __future__ import annotations

import contextlib
import json
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
DATA = Path(os.environ.get("GEARPIPE_DATA", REPO.parent / "shared" / "data"))
#: A simulation configuration for small sizes: 1-DOF, a short warm-up, less oversampling, short signals.
TINY_CONFIG = {"model": "1dof", "warmup": 0.005, "oversample": 4, "n_samples": 1024}
#: The same for ``gearpipe run`` (its grid comes from the configuration): 2 severities, 2 loads.
# the main job cuts windows of 4 revolutions: 0.4 s (8 revolutions at 20 Hz), at a low rate to stay cheap
TINY_RUN = dict(TINY_CONFIG, fs=5120.0, n_samples=2048, severities=[0.0, 0.5], loads=[10.0, 50.0])

#: Command prefix -> options appended to make it small ({tiny} is the tiny configuration file).
SHRINK = {
    "gearpipe run": "--config {tiny_run} --ks 0,1 --seeds 0",
    "gearpipe simulate --out runs/sim ": "--config {tiny} --severities 0,0.5 --repetitions 2",
    "gearpipe simulate --twin gfd": "--loads 0 --repetitions 2 --n-samples 2150 --model 1dof",
    "gearpipe import --gfd": "--loads 0",
    "gearpipe features": "--jobs 1",  # worker start-up would cost more than these few windows
    "gearpipe transfer": "--seeds 0,1",
    "gearpipe gap diagnose": "--effects AdditiveNoise,TransmissionPath --budget 4 --n-boot 10",
    "gearpipe gap benchmark": "--effects AdditiveNoise --strengths 2 --seeds 0 --repetitions 3 --budget 4 --n-boot 10 --jobs 1 --controls none --candidates library",
    "benchmarks/simulate.py": "--n-signals 2 --n-samples 64 --n-ref 1 --model 1dof --grid-samples 256",
    "benchmarks/features.py": "--n 8 --n-times 256 --jobs 1 --n-parallel 8 --n-eemd 2 --repeats 1 --ceiling-seconds 0.02",
    "benchmarks/features_memory.py": "--windows 200 --window 64",
    "benchmarks/order_track.py": "--n 4 --repeats 1",
    "benchmarks/one_recording_per_class.py": "--loads 0 --seeds 0",
}
#: Lines that are not run, with the reason.
NOT_RUN = {
    "make test": "it is this test suite",
    "make gap-bench": "the same command as the 'gearpipe gap benchmark' line of the gap section, run there (reduced)",
    "benchmarks/gfd_gap.py": "simulates the GFD twin at all ten loads (minutes); the README's gap example runs the "
                             "same diagnosis on one load",
}
#: Lines that need the recorded data (or what was imported from it).
NEEDS_DATA = ("../shared/data", "--real runs/gfd", "benchmarks/one_recording_per_class.py")
SECONDS = 300


def _blocks():
    text = README.read_text()
    return [m.group(1) for m in re.finditer(r"```sh\n(.*?)```", text, flags=re.S)]


def _commands(block):
    out = []
    for line in block.splitlines():
        line = re.sub(r"\s+#.*$", "", line).strip()
        if line and not line.startswith("#"):
            out.append(line)
    return out


def _argv(line, work):
    """The argv of one README line at small size, or a str saying why it is not run."""
    for key, reason in NOT_RUN.items():
        if key in line:
            return reason
    if any(key in line for key in NEEDS_DATA) and not (DATA / "gfd").is_dir():
        return f"needs the recorded data ({DATA / 'gfd'} is absent; set GEARPIPE_DATA)"
    line = line.replace("../shared/data", str(DATA))
    line = re.sub(r"^make run$", ".venv/bin/gearpipe run", line)
    line = re.sub(r"^make gap-bench$", ".venv/bin/gearpipe gap benchmark --jobs 2", line)
    plain = line.replace(".venv/bin/", "")
    for key, extra in SHRINK.items():
        if plain.startswith(key) or (key.startswith("benchmarks/") and key in plain):
            line = f"{line} {extra.format(tiny=work / 'tiny.json', tiny_run=work / 'tiny_run.json')}"
    argv = shlex.split(line)
    if argv[0] == ".venv/bin/gearpipe":
        return ["gearpipe", *argv[1:]]
    if argv[0] == ".venv/bin/python":
        return [sys.executable, str(REPO / argv[1]), *argv[2:]]
    raise AssertionError(f"README line {line!r}: no rule to run it; add one to tests/test_readme.py")


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    root = tmp_path_factory.mktemp("readme")
    (root / "tiny.json").write_text(json.dumps(TINY_CONFIG))
    (root / "tiny_run.json").write_text(json.dumps(TINY_RUN))
    return root


def _recording_csv(work):
    """The README's recording.csv: one cracked signal of runs/sim, as a one-column CSV."""
    from gearpipe.io import load_dataset

    batch = load_dataset(work / "runs" / "sim")
    i = int(np.flatnonzero(batch.meta["severity"].to_numpy() > 0)[0])
    np.savetxt(work / "recording.csv", np.asarray(batch.signals[i], dtype=float), header="acc", comments="")


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(_blocks())), ids=lambda i: f"block{i + 1}")
def test_readme_block_runs(index, work, monkeypatch, capsys):
    from gearpipe.cli._main import main

    monkeypatch.chdir(work)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("GEARPIPE_DATA", str(DATA))
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    skipped = []
    for line in _commands(_blocks()[index]):
        argv = _argv(line, work)
        if isinstance(argv, str):
            skipped.append(f"{line!r}: {argv}")
            continue
        if " predict recording.csv" in line:
            _recording_csv(work)
        t0 = time.perf_counter()
        if argv[0] == "gearpipe":
            with pytest.raises(SystemExit) if "--help" in argv else contextlib.nullcontext():
                code = main(argv[1:] + (["--no-progress"] if _takes_no_progress(argv) else []))
                assert code == 0, f"README line {line!r} failed ({code}):\n{capsys.readouterr().err[-3000:]}"
            out = capsys.readouterr()
            stdout, stderr = out.out, out.err
        else:
            proc = subprocess.run(argv, cwd=work, env=env, capture_output=True, text=True, timeout=SECONDS)
            assert proc.returncode == 0, f"README line {line!r} failed ({proc.returncode}):\n{proc.stderr[-3000:]}"
            stdout, stderr = proc.stdout, proc.stderr
        with capsys.disabled():
            print(f"\n{time.perf_counter() - t0:6.1f} s  {line}", end="")
        _check_output(line, stdout, stderr, work)
    if skipped:
        with capsys.disabled():
            print("\nnot run: " + "; ".join(skipped))
        if len(skipped) == len(_commands(_blocks()[index])):
            pytest.skip("; ".join(skipped))


def _takes_no_progress(argv):
    return argv[1] in ("run", "simulate", "features", "train", "evaluate", "transfer")


def _check_output(line, stdout, stderr, work):
    """What a newcomer would look at after the command."""
    if " transfer " in line:
        assert (work / "k.png").stat().st_size > 0
        # 1 window per signal, 2 repetitions: 2 windows per class and condition, so k >= 5 are dropped, once
        assert stderr.count("dropped") == 1, stderr
    if " train " in line:
        assert "models:/gear-severity@current" in stdout
    if " predict " in line:
        assert "p_0" in stdout and "windows per severity" in stdout and "the recording as a whole" in stdout
