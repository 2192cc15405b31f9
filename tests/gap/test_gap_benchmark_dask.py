"""The gap benchmark's cases on a Dask cluster give the serial table; the command line takes --scheduler."""
import pytest

from gearpipe.gap import _benchmark
from gearpipe.gap._benchmark import control_benchmark

distributed = pytest.importorskip("distributed")

GRID = {"n_samples": 4096, "speeds": [30.0], "loads": [30.0], "severities": [0.0, 0.5], "model": "1dof",
        "warmup": 0.005}  # the repetitions follow from the size


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, processes=False, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        yield cluster


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:localise_gap:UserWarning")  # 4 signals per group at this size
def test_cases_on_a_cluster_equal_the_serial_table(cluster):
    # a null case ('no significant gap') and one the library cannot explain (every candidate calibrated)
    # two candidates (the dispatch is the property, not the diagnosis)
    kw = dict(sizes=(8,), cases=("null", "square_law"), budget=1, n_boot=10, config=GRID,
              effects=["AdditiveNoise", "TransmissionPath"])
    serial = control_benchmark(**kw)
    seen = []
    with distributed.Client(cluster) as client:
        on_cluster = control_benchmark(client=client, progress=seen.append, **kw)
    cols = [c for c in serial.columns if c != "seconds"]
    assert serial.loc[0, "status"] == "no significant gap" and serial.loc[1, "status"] == "unexplained"
    assert on_cluster[cols].equals(serial[cols])
    assert sorted(row["case"] for row in seen) == ["null", "square_law"]  # every row reported as it finished


def test_cli_scheduler_reaches_both_parts(cluster, monkeypatch, tmp_path, capsys):
    from gearpipe.cli._main import main

    seen = {}

    def fake_cases(sim, real, **kwargs):  # the wiring only: no diagnosis
        seen["cases"] = kwargs["client"], kwargs["client"].scheduler.address
        return _benchmark.pd.DataFrame()

    def fake_controls(**kwargs):
        seen["controls"] = kwargs["client"], kwargs["client"].scheduler.address
        return _benchmark.pd.DataFrame()

    monkeypatch.setattr(_benchmark, "benchmark_batches", lambda config: (None, None))
    monkeypatch.setattr(_benchmark, "gap_benchmark", fake_cases)
    monkeypatch.setattr(_benchmark, "control_benchmark", fake_controls)
    monkeypatch.setattr(_benchmark, "format_benchmark", lambda cases: "")
    monkeypatch.setattr(_benchmark, "format_controls", lambda ctrl: "")
    monkeypatch.setattr(_benchmark, "summarise_benchmark", lambda cases: ({"top1_rate": 0.0},))
    monkeypatch.setattr(_benchmark, "summarise_controls", lambda ctrl: _benchmark.pd.DataFrame())
    status = main(["gap", "benchmark", "--scheduler", cluster.scheduler_address, "--controls", "null",
                   "--no-tracking"])
    assert status == 0
    for part in ("cases", "controls"):
        assert isinstance(seen[part][0], distributed.Client)
        assert seen[part][1] == cluster.scheduler_address
    assert seen["cases"][0] is seen["controls"][0]  # one client for the whole benchmark
    assert seen["cases"][0].status == "closed"  # and closed again
