"""What the package declares matches what the code needs: floors, typing marker, licence, sklearn internals."""
import re
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
SOURCES = {p: p.read_text() for p in (REPO / "pipeline").rglob("*.py")}


def _floor(name):
    for req in PYPROJECT["project"]["dependencies"]:
        m = re.match(rf"{re.escape(name)}(?:\[[^\]]*\])?\s*(>=|==)\s*([\d.]+)", req, flags=re.I)
        if m:
            return tuple(int(v) for v in m.group(2).split("."))
    raise AssertionError(f"{name} is not a dependency")


def _uses(pattern):
    return [str(p.relative_to(REPO)) for p, text in SOURCES.items() if re.search(pattern, text)]


def test_floors_cover_the_apis_used():
    # (distribution, the first version with the API, a pattern that finds a use of it)
    needs = [
        ("scikit-learn", (1, 6), r"\bvalidate_data\b|ensure_all_finite"),
        # StratifiedGroupKFold(shuffle=True) keeps each group's class counts with the group since 1.8
        ("scikit-learn", (1, 8), r"StratifiedGroupKFold\(n_splits=n_splits, \*\*kw\)"),
        ("mlflow", (3, 0), r"log_model\(\s*name=|search_logged_models"),
        # to_parquet/read_parquet keep DataFrame.attrs since pandas 2.1 (write_table's feature settings)
        ("pandas", (2, 1), r"\.attrs = [^\n]*\n\s*\w+\.to_parquet\("),
    ]
    for dist, first, pattern in needs:
        users = _uses(pattern)
        assert users, f"nothing uses {pattern!r} any more: drop this check"
        assert _floor(dist) >= first, f"{dist} floor {_floor(dist)} < {first}, needed by {users}"


def test_sklearn_internals_only_in_one_module():
    private = _uses(r"from sklearn[\w.]*\._\w+ import|from sklearn[\w.]* import [^\n]*\b_\w+")
    assert private == ["pipeline/_sklearn.py"], private


def test_typing_marker_and_spdx_licence():
    assert (REPO / "pipeline" / "py.typed").is_file()
    assert "py.typed" in PYPROJECT["tool"]["setuptools"]["package-data"]["gearpipe"]
    assert PYPROJECT["project"]["license"] == "BSD-3-Clause"  # an SPDX expression, not a table
    build = PYPROJECT["build-system"]["requires"]
    assert any(re.fullmatch(r"setuptools>=(\d+)", r) and int(r.split(">=")[1]) >= 77 for r in build), build


def test_every_sub_package_is_installed_as_gearpipe():
    # the folder pipeline/ maps to the import package gearpipe; a sub-package missing from the
    # list would install without its modules
    setup = PYPROJECT["tool"]["setuptools"]
    assert setup["package-dir"] == {"gearpipe": "pipeline"}
    found = sorted("gearpipe" + "".join("." + part for part in p.parent.relative_to(REPO / "pipeline").parts)
                   for p in (REPO / "pipeline").rglob("__init__.py"))
    assert sorted(setup["packages"]) == found


def test_import_name_is_gearpipe_and_pickles_say_so():
    import pickle

    import gearpipe
    from gearpipe.models import make_severity_pipeline

    assert Path(gearpipe.__file__).resolve().parent == REPO / "pipeline"
    blob = pickle.dumps(make_severity_pipeline())
    assert b"gearpipe.models" in blob and b"pipeline.models" not in blob


def test_floors_job_pins_every_lower_bound():
    # make floors installs with these constraints: every ">=" dependency at its floor, "==" pins as they are
    import importlib.util

    spec = importlib.util.spec_from_file_location("floor_constraints", REPO / ".ci" / "floor_constraints.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    pins = dict(line.split("==") for line in module.floor_constraints(REPO / "pyproject.toml"))
    lower = [re.match(r"[\w.-]+", req).group() for req in PYPROJECT["project"]["dependencies"] if ">=" in req]
    assert sorted(pins) == sorted(lower)
    for name, version in pins.items():
        assert tuple(int(v) for v in version.split(".")) == _floor(name)
