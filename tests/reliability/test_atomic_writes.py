"""Nothing already written is lost: kills at every step of a dataset write, concurrent writers, stale temp folders.

A kill is real: a forked child runs ``write_dataset`` with a step hook that
calls ``os._exit`` at the chosen step (no cleanup runs, as with SIGKILL); the
parent then checks what is on disk, and that the next write cleans up.
"""
import os
import threading
import time

import numpy as np
import pytest

from gearpipe.io import _atomic, load_dataset, write_dataset
from gearpipe.io._validate import validate_meta

from .corpus import N_SIGNALS, make_dataset


def _batch(n_signals, seed):
    from gearpipe.io import SignalBatch

    from .corpus import _meta

    rng = np.random.default_rng(seed)
    return SignalBatch(signals=rng.standard_normal((n_signals, 64)).astype(np.float32), fs=1000.0,
                       meta=validate_meta(_meta(n_signals), "test"))


def _killed_write(path, step, *, overwrite, exchange=True):
    """Fork; the child writes a 4-signal dataset and dies at ``step``; return the child's exit status."""
    pid = os.fork()
    if pid == 0:  # child
        try:
            def hook(name):
                if name == step:
                    os._exit(9)
            _atomic._STEP_HOOK = hook
            if not exchange:
                _atomic._exchange = lambda a, b: False
            write_dataset(_batch(4, 1), path, overwrite=overwrite)
            os._exit(0)
        except BaseException:  # noqa: BLE001 - the child must never return into pytest
            os._exit(3)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


def _leftovers(path):
    return sorted(p.name for p in path.parent.iterdir() if p.name.startswith(f".{path.name}."))


STEPS_FRESH = ["written", "locked", "moved"]
STEPS_SWAP = ["written", "locked", "swapped"]
STEPS_FALLBACK = ["written", "locked", "renamed-old", "moved"]


@pytest.mark.parametrize("step", STEPS_FRESH)
def test_kill_during_a_fresh_write(tmp_path, step):
    path = tmp_path / "ds"
    assert _killed_write(path, step, overwrite=False) == 9
    # the path holds nothing or the complete new dataset, never a half-written one
    if path.exists():
        assert load_dataset(path).n_signals == 4
    with pytest.warns(RuntimeWarning, match="interrupted write") if _leftovers(path) else _nothing():
        write_dataset(_batch(4, 2), tmp_path / "ds", overwrite=True)
    assert load_dataset(path).n_signals == 4
    assert _leftovers(path) == []  # the dead writer's temp folder went with the next write


@pytest.mark.parametrize("exchange,step", [(True, s) for s in STEPS_SWAP] + [(False, s) for s in STEPS_FALLBACK])
def test_kill_during_a_replace_keeps_old_or_new(tmp_path, exchange, step):
    path = make_dataset(tmp_path / "ds")
    assert _killed_write(path, step, overwrite=True, exchange=exchange) == 9
    # at every step a complete dataset loads from the path (the old one, or the new one after the swap);
    # with the two-rename fallback, a kill between them is recovered from '.ds.old' by the next read
    with pytest.warns(RuntimeWarning, match="recovered") if not path.exists() else _nothing():
        n = load_dataset(path).n_signals
    assert n == (4 if step in ("swapped", "moved") else N_SIGNALS)
    write_dataset(_batch(4, 2), path, overwrite=True)
    assert load_dataset(path).n_signals == 4
    assert _leftovers(path) == []


def test_two_writers_without_overwrite_one_wins_one_fails(tmp_path):
    """Both check that the path is free, then both finish: the second move must fail, not replace."""
    path = tmp_path / "ds"
    barrier = threading.Barrier(2)
    results = {}

    def hook(name):
        if name == "written":
            barrier.wait(timeout=30)  # both have written their temp folder and passed the early check

    def writer(i):
        try:
            write_dataset(_batch(2 + i, i), path)
            results[i] = "ok"
        except FileExistsError as err:
            results[i] = str(err)

    _atomic._STEP_HOOK = hook
    try:
        threads = [threading.Thread(target=writer, args=(i,)) for i in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
    finally:
        _atomic._STEP_HOOK = None
    winners = [i for i, r in results.items() if r == "ok"]
    assert len(winners) == 1, results
    loser = 1 - winners[0]
    assert "appeared while this run was writing" in results[loser] and "left untouched" in results[loser]
    assert load_dataset(path).n_signals == 2 + winners[0]  # the winner's dataset, intact
    assert _leftovers(path) == []


def test_a_live_writers_temp_folder_is_not_removed(tmp_path):
    path = tmp_path / "ds"
    seen = {}

    def hook(name):
        if name == "written":  # another write of the same path starts while this one is unfinished
            seen["other"] = _atomic._remove_stale(path)
            seen["mine"] = _leftovers(path)

    _atomic._STEP_HOOK = hook
    try:
        write_dataset(_batch(3, 0), path)
    finally:
        _atomic._STEP_HOOK = None
    assert seen["other"] == [] and len(seen["mine"]) == 1
    assert load_dataset(path).n_signals == 3


def test_a_temp_folder_just_created_is_not_swept_by_a_concurrent_writer(tmp_path):
    """A second writer starts right after the first has created its temp folder: its stale sweep must not
    take that folder (not yet filled) for a dead writer's and remove it under the first writer."""
    path = tmp_path / "ds"
    first_created, results = threading.Event(), {}

    def hook(name):
        if name == "created" and threading.current_thread().name == "first":
            first_created.set()
            time.sleep(0.5)  # the second writer reaches its sweep inside this window unless the sweep waits

    def writer(i):
        try:
            write_dataset(_batch(2 + i, i), path)
            results[i] = "ok"
        except Exception as err:  # noqa: BLE001 - the test reports what each writer met
            results[i] = f"{type(err).__name__}: {err}"

    _atomic._STEP_HOOK = hook
    try:
        first = threading.Thread(target=writer, args=(0,), name="first")
        first.start()
        assert first_created.wait(30)
        second = threading.Thread(target=writer, args=(1,), name="second")
        second.start()
        first.join(60)
        second.join(60)
    finally:
        _atomic._STEP_HOOK = None
    # the first writer's folder survived the second's sweep: whichever finished first won, and the other
    # was refused cleanly (before the fix the first failed on its removed folder with an OutputError)
    winners = [i for i, r in results.items() if r == "ok"]
    assert len(winners) == 1, results
    assert results[1 - winners[0]].startswith("FileExistsError"), results
    assert load_dataset(path).n_signals == 2 + winners[0]


def test_a_file_at_the_path_is_refused_before_anything(tmp_path):
    target = tmp_path / "afile"
    target.write_text("precious")
    for overwrite in (False, True):
        with pytest.raises(FileExistsError, match="not a folder"):
            write_dataset(_batch(2, 0), target, overwrite=overwrite)
    assert target.read_text() == "precious" and _leftovers(target) == []


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
