"""Datasets and tables written atomically still get the umask's permissions (not mkdtemp's private ones)."""
import os
import stat

import numpy as np
import pandas as pd
import pytest

from gearpipe.io import SignalBatch, write_dataset, write_table


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def _mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


def test_outputs_follow_the_umask(tmp_path, umask_022):
    meta = pd.DataFrame({"signal_id": ["s0"], "recording_id": ["r0"], "fault_type": ["healthy"], "severity": [0],
                         "severity_value": [0.0], "speed_hz": [30.0], "load": [0.0], "mesh_hz": [600.0],
                         "condition": ["c"]})
    batch = SignalBatch(signals=np.zeros((1, 64)), fs=1000.0, meta=meta)
    ds = write_dataset(batch, tmp_path / "ds")
    assert _mode(ds) == 0o755
    assert _mode(ds / "signals.npy") == 0o644
    table = write_table(pd.DataFrame({"x": [1.0]}), tmp_path / "t.parquet")
    assert _mode(table) == 0o644
    os.umask(0o077)  # a private umask is respected too
    assert _mode(write_table(pd.DataFrame({"x": [1.0]}), tmp_path / "u.csv")) == 0o600
