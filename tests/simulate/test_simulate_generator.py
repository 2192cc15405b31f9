"""Dataset generation: the grid, determinism, regeneration from the manifest, CLI, atomicity."""
import json

import numpy as np
import pytest

from gearpipe._validation import ParameterError
from gearpipe.cli._main import main
from gearpipe.io import load_dataset
from gearpipe.simulate import default_config, demo_signals, generate_batch, generate_dataset, load_config
import gearpipe.simulate._generator as generator


def small_config(**kw):
    cfg = default_config()
    cfg.update(n_samples=256, speeds=[25.0, {"kind": "ramp", "start": 20.0, "end": 30.0, "t_end": None}],
               loads=[20.0], repetitions=1, severities=[0.0, 0.5], fault_types=["crack", "chip"], model="1dof",
               warmup=0.005)
    cfg.update(kw)
    return cfg


@pytest.fixture(scope="module")
def small():
    return generate_batch(small_config(), progress=False)


def test_grid(small):
    meta = small.meta
    # healthy + crack level 1 + chip level 1, two speeds, one load
    assert len(meta) == 6
    assert sorted(meta.fault_type.unique()) == ["chip", "crack", "healthy"]
    assert set(meta.severity) == {0, 1}
    assert (meta.loc[meta.fault_type == "healthy", "severity_value"] == 0).all()
    assert (meta.loc[meta.fault_type != "healthy", "severity_value"] > 0).all()
    assert meta.recording_id.is_unique
    assert meta.condition.nunique() == 2
    np.testing.assert_allclose(meta.mesh_hz, meta.speed_hz * 20)
    assert small.signals.dtype == np.float32 and small.signals.shape == (6, 256)
    assert small.speed.shape == (6, 256)
    ramp = meta.speed_profile == "ramp"
    assert np.all(np.diff(small.speed[ramp.to_numpy()], axis=1) > 0)


def test_deterministic_and_regenerates_from_manifest(small, tmp_path):
    again = generate_batch(small_config(), progress=False)
    np.testing.assert_array_equal(again.signals, small.signals)
    path = generate_dataset(tmp_path / "ds", small_config(), progress=False)
    manifest = json.loads((path / "manifest.json").read_text())
    cfg = manifest["info"]["generator"]
    assert cfg["pair"]["z1"] == 20 and cfg["pair"]["youngs_modulus"] == 2.068e11
    regenerated = generate_batch(cfg, progress=False)
    np.testing.assert_array_equal(regenerated.signals, load_dataset(path).signals)
    other = generate_batch(small_config(seed=1), progress=False)
    assert not np.array_equal(other.signals, small.signals)


def test_batch_size_does_not_change_signals(small):
    split = generate_batch(small_config(batch_size=4), progress=False)
    np.testing.assert_array_equal(split.signals, small.signals)


def test_interrupted_generation_writes_nothing(tmp_path, monkeypatch):
    calls = []
    real = generator.simulate_gear_vibration

    def interrupted(*args, **kwargs):
        if calls:
            raise KeyboardInterrupt
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(generator, "simulate_gear_vibration", interrupted)
    with pytest.raises(KeyboardInterrupt):
        generate_dataset(tmp_path / "ds", small_config(batch_size=2), progress=False)
    assert list(tmp_path.iterdir()) == []


def test_severities_per_fault_type():
    # one list per fault type: the same levels, each its own size
    cfg = small_config(speeds=[25.0], severities={"crack": [0.0, 0.8], "chip": [0.0, 0.1]})
    meta = generate_batch(cfg, progress=False).meta.set_index("fault_type")
    assert meta.loc["crack", "severity"] == meta.loc["chip", "severity"] == 1
    uniform = generate_batch(small_config(speeds=[25.0], severities=[0.0, 0.8]), progress=False).meta.set_index("fault_type")
    assert meta.loc["crack", "severity_value"] == pytest.approx(uniform.loc["crack", "severity_value"])
    # a chip of 0.1 of the active profile is an eighth of one of 0.8
    assert meta.loc["chip", "severity_value"] == pytest.approx(uniform.loc["chip", "severity_value"] / 8)


@pytest.mark.parametrize(
    "override, match",
    [
        ({"severities": [0.2, 0.5]}, "must start at 0"),
        ({"severities": [0.0, 1.5]}, "'severities' must lie in"),
        ({"severities": {"crack": [0.0, 0.5]}}, "must name exactly the fault_types"),
        ({"severities": {"crack": [0.0, 0.5], "chip": [0.0, 0.1, 0.2]}}, "same number of levels"),
        ({"severities": {"crack": [0.0, 0.5], "chip": [0.1, 0.2]}}, "'severities\\['chip'\\]' must start at 0"),
        ({"speeds": [0.0]}, "speeds\\[0\\] must stay > 0"),
        ({"speeds": [-20.0]}, "must stay > 0"),
        ({"fault_types": ["dent"]}, "Allowed values are"),
        ({"fs": float("inf")}, "'fs' must be finite"),
        ({"colour": "red"}, "Unknown configuration key"),
        ({"pair": {"z1": 5}}, "'z1' must be at least 12"),
        ({"scatter": {"speed": 0.9}}, "scatter.speed"),
    ],
)
def test_bad_config(override, match):
    with pytest.raises(ParameterError, match=match):
        generate_batch(small_config(**override), progress=False)


def test_load_config_file(tmp_path):
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"repetitions": 3}))
    cfg = load_config(path, seed=7)
    assert cfg["repetitions"] == 3 and cfg["seed"] == 7
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_config(tmp_path / "nope.json")


def test_cli_simulate(tmp_path, capsys):
    out = tmp_path / "sim"
    code = main(["simulate", "--out", str(out), "--speeds", "25,ramp:20:30", "--loads", "15", "--repetitions", "1",
                 "--severities", "0,0.5", "--n-samples", "256", "--model", "1dof", "--no-progress"])
    assert code == 0
    ds = load_dataset(out)
    assert ds.n_signals == 4 and ds.fs == 20480.0
    assert "RMS acceleration" in capsys.readouterr().out
    # exists already: a clear error, the dataset untouched
    code = main(["simulate", "--out", str(out), "--n-samples", "256", "--no-progress"])
    assert code == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["simulate", "--out", str(tmp_path / "d"), "--severities", "0.3", "--no-progress"]) == 2
    assert "must start at 0" in capsys.readouterr().err


def test_cli_help_explains_options(capsys):
    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    text = capsys.readouterr().out
    for word in ("--speeds", "ramp:START:END", "--severities", "--seed", "--demo", "bit for bit"):
        assert word in text


def test_demo_signals_peaks():
    batch = demo_signals(n_sets=3)
    assert batch.signals.shape == (4 * 2 * 3, 1024)
    spec = np.abs(np.fft.rfft(batch.signals, axis=1))
    freqs = np.fft.rfftfreq(1024, 1 / batch.fs)
    peak = freqs[np.argmax(spec, axis=1)]
    # set-to-set scatter of 5 % in f_n
    np.testing.assert_allclose(peak, batch.meta.speed_hz, rtol=0.15)
    # severity 1 has twice the amplitude
    rms = np.sqrt((batch.signals**2).mean(axis=1))
    assert rms[batch.meta.severity == 1].mean() > 1.5 * rms[batch.meta.severity == 0].mean()



def _assert_same_batch(a, b):
    np.testing.assert_array_equal(a.signals, b.signals)
    np.testing.assert_array_equal(a.speed, b.speed)
    assert len(a.tach) == len(b.tach)
    for ta, tb in zip(a.tach, b.tach):
        np.testing.assert_array_equal(ta, tb)
    assert a.meta.equals(b.meta)


def test_jobs_do_not_change_signals(small, monkeypatch):
    _assert_same_batch(generate_batch(small_config(), progress=False, n_jobs=2), small)
    # the spawn-based pool, used where forking is not safe
    import gearpipe._parallel

    monkeypatch.setattr(gearpipe._parallel, "fork_is_safe", lambda: False)
    _assert_same_batch(generate_batch(small_config(), progress=False, n_jobs=2), small)


def test_dask_cluster_gives_the_same_signals(small):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=False, threads_per_worker=1,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        _assert_same_batch(generate_batch(small_config(), progress=False, client=client), small)


def test_progress_bar_counts_signals(capsys):
    generate_batch(small_config(severities=[0.0], fault_types=["crack"]), progress=True, n_jobs=1)
    err = capsys.readouterr().err
    assert "2/2" in err and "signal" in err


def test_cli_simulate_jobs(tmp_path, monkeypatch, capsys):
    seen = {}

    def fake(pair, drive, cases, config, **kwargs):  # the CLI's wiring only: no integration
        seen.update(kwargs)
        shape = (len(cases), config["n_samples"])
        return np.zeros(shape, np.float32), np.full(shape, 25.0, np.float32), [np.zeros(0)] * len(cases), 1

    monkeypatch.setattr(generator, "simulate_cases", fake)
    args = ["--speeds", "25", "--loads", "15", "--repetitions", "1", "--severities", "0,0.5",
            "--n-samples", "256", "--model", "1dof", "--no-progress"]
    assert main(["simulate", "--out", str(tmp_path / "a"), "--jobs", "2", *args]) == 0
    assert seen["n_jobs"] == 2 and seen["client"] is None
    assert load_dataset(tmp_path / "a").n_signals == 2
    with pytest.raises(SystemExit):
        main(["simulate", "--out", str(tmp_path / "c"), "--jobs", "0", *args])
    assert "--jobs" in capsys.readouterr().err
