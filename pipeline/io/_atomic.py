"""Atomic folder writes: nothing already written is lost, whatever is killed when.

A folder output (a dataset, a gap report) is written to a temporary sibling
``.<name>.<random>.tmp`` and moved into place at the end:

* the final step holds a lock on the parent folder, so "does the target
  exist?" and the move are one step for every gearpipe writer: a run without
  ``overwrite`` never replaces a folder another run has just finished;
* replacing swaps the two folders in one ``renameat2(RENAME_EXCHANGE)`` call
  (Linux), so the path holds the old or the new folder at every instant; where
  the call is missing, the old folder is first renamed to ``.<name>.old`` and a
  later write or read puts it back if the writer died between the renames;
* each writer holds a lock on its temporary folder; the next write to the
  same path removes the temporary folders whose lock is free (their writer is
  dead) and says so.
"""
from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import os
import re
import shutil
import tempfile
import warnings
from pathlib import Path

from .._validation import OutputError, umask_mode

__all__ = ["check_folder_target", "atomic_folder", "replace_dir", "recover_folder", "folder_lock"]

# Tests set this to a callable that receives the name of each step of a write
# ("created", "written", "locked", "swapped", "renamed-old", "moved"), e.g. to kill the process there.
_STEP_HOOK = None

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _step(name):
    if _STEP_HOOK is not None:
        _STEP_HOOK(name)


def _old_path(path):
    return path.with_name(f".{path.name}.old")


def _exists(path):
    return path.exists() or path.is_symlink()


def recover_folder(path):
    """Put back ``.<name>.old`` at ``path`` if a writer died between the two renames of a swap.

    Returns True if a folder was recovered.
    """
    path = Path(path)
    old = _old_path(path)
    if not _exists(path) and old.is_dir():
        try:
            os.rename(old, path)
        except OSError:
            return False
        warnings.warn(f"{path}: recovered the previous version from {old.name} (an interrupted write had "
                      "moved it aside).", RuntimeWarning, stacklevel=2)
        return True
    return False


def _writable_ancestor(path):
    """The nearest existing ancestor folder of ``path`` (which is created later)."""
    parent = path.parent
    while not _exists(parent):
        parent = parent.parent
    return parent


def check_folder_target(path, overwrite, *, option="--out", kind="dataset", is_kind=None):
    """Refuse an output folder before any work: an existing non-folder, an existing folder without
    ``overwrite``, a non-empty folder that is not a ``kind``, or a location that cannot be written.

    Parameters
    ----------
    path : str or Path
    overwrite : bool
    option : str, default='--out'
        How the user gave the path, for the messages.
    kind : str, default='dataset'
    is_kind : callable or None
        ``is_kind(path) -> bool`` tells whether an existing folder may be replaced.

    Returns
    -------
    Path

    Raises
    ------
    FileExistsError
        The target exists and may not be replaced.
    OutputError
        The location cannot be written.
    """
    path = Path(path)
    recover_folder(path)
    if _exists(path):
        if not path.is_dir():
            raise FileExistsError(f"{option} {str(path)!r} exists and is not a folder; a {kind} is a folder, so "
                                  "it will not replace that file. Choose another path.")
        if not overwrite:
            raise FileExistsError(f"{path} already exists; pass overwrite=True (--overwrite) to replace it.")
        if is_kind is not None and any(path.iterdir()) and not is_kind(path):
            raise FileExistsError(f"{option} {str(path)!r} is a non-empty folder that is not a gearpipe {kind}; "
                                  "refusing to replace it. Choose a new folder.")
    parent = _writable_ancestor(path)
    if not parent.is_dir():
        raise OutputError(f"{option} {str(path)!r}: {parent} is not a folder.")
    try:  # a probe is the only reliable test (root, /proc, read-only mounts)
        os.rmdir(tempfile.mkdtemp(prefix=f".{path.name}.probe.", dir=parent))
    except OSError as err:
        raise OutputError(f"{option} {str(path)!r}: cannot write in {parent} ({err.strerror or err}).") from None
    return path


@contextlib.contextmanager
def folder_lock(folder):
    """Hold an exclusive lock on ``folder`` (kernel-released if the process dies)."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _exchange(a, b):
    """Swap the folders ``a`` and ``b`` atomically; False where the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _stale_pattern(path):
    return re.compile(rf"^\.{re.escape(path.name)}\.[A-Za-z0-9_]{{8}}\.tmp$")


def _remove_stale(path):
    """Remove the temporary folders of dead writers of ``path`` (and a finished swap's ``.old``); return their names."""
    with folder_lock(path.parent):
        return _remove_stale_locked(path)


def _remove_stale_locked(path):
    pattern = _stale_pattern(path)
    removed = []
    old = _old_path(path)
    if _exists(path) and old.is_dir():  # the swap finished, its writer died before removing the old folder
        shutil.rmtree(old, ignore_errors=True)
        removed.append(old.name)
    for entry in path.parent.iterdir():
        if not pattern.match(entry.name) or not entry.is_dir() or entry.is_symlink():
            continue
        try:
            fd = os.open(entry, os.O_RDONLY)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # a live writer holds it
            os.close(fd)
            continue
        try:
            shutil.rmtree(entry, ignore_errors=True)
        finally:
            os.close(fd)
        removed.append(entry.name)
    return removed


def replace_dir(tmp, path, *, overwrite=False):
    """Move the complete folder ``tmp`` to ``path``, exclusively unless ``overwrite``.

    Under a lock on the parent folder: if ``path`` exists and not
    ``overwrite``, raise FileExistsError and leave both folders as they are;
    else swap atomically and remove the old folder.
    """
    tmp, path = Path(tmp), Path(path)
    with folder_lock(path.parent):
        _step("locked")
        recover_folder(path)
        if _exists(path):
            if not overwrite:
                raise FileExistsError(f"{path} appeared while this run was writing (another run?); it was left "
                                      "untouched and nothing was written. Pass --overwrite to replace it.")
            if not path.is_dir():
                raise FileExistsError(f"{path} is not a folder; refusing to replace it.")
            if _exchange(tmp, path):
                _step("swapped")
                shutil.rmtree(tmp)  # now the old folder
            else:
                old = _old_path(path)
                if _exists(old):
                    shutil.rmtree(old)
                os.rename(path, old)
                _step("renamed-old")
                try:
                    os.rename(tmp, path)
                except BaseException:
                    os.rename(old, path)
                    raise
                _step("moved")
                shutil.rmtree(old)
        else:
            os.rename(tmp, path)
            _step("moved")


@contextlib.contextmanager
def atomic_folder(path, *, overwrite=False, option="--out", kind="dataset", is_kind=None):
    """Yield a temporary folder to fill; on success it replaces ``path`` as :func:`replace_dir` does.

    Stale temporary folders of dead writers of ``path`` are removed first
    (with a warning); on failure or interruption the temporary folder is
    removed and ``path`` is untouched.
    """
    path = check_folder_target(path, overwrite, option=option, kind=kind, is_kind=is_kind)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # Creating and locking the temp folder under the parent's lock: another writer's stale sweep
        # (also under that lock) must never see it unlocked and take it for a dead writer's.
        with folder_lock(path.parent):
            removed = _remove_stale_locked(path)
            tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
            _step("created")
            tmp.chmod(umask_mode(directory=True))  # mkdtemp is private (0o700); the output is not
            fd = os.open(tmp, os.O_RDONLY)
            fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError as err:
        raise OutputError(f"{option} {str(path)!r}: cannot write in {path.parent} ({err.strerror or err}).") from None
    if removed:
        warnings.warn(f"{path}: removed {len(removed)} temporary folder(s) left by an interrupted write: "
                      f"{', '.join(removed)}.", RuntimeWarning, stacklevel=3)
    try:
        yield tmp
        _step("written")
        replace_dir(tmp, path, overwrite=overwrite)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        os.close(fd)
