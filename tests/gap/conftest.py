"""Shared fixtures of the gap tests."""
import pytest

from gearpipe.gap._benchmark import benchmark_batches

#: The small benchmark grid: 12 signals a side (2 classes), about 6 input revolutions each.
SMALL_GRID = {"n_samples": 4096, "speeds": [30.0], "loads": [30.0], "repetitions": 6, "severities": [0.0, 0.5],
              "model": "1dof", "warmup": 0.005}


@pytest.fixture(scope="session")
def small_batches():
    """The plain simulation and an independent one (the 'recording' base) on the small grid, seed 0."""
    return benchmark_batches(SMALL_GRID, seed=0)
