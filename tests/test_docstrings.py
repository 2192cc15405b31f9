"""Every public function, class and method has a numpydoc docstring that documents its parameters.

The public API is what the API reference (``make docs``) shows: the names in
``__all__`` of each stage package (and of ``gearpipe.plots``), and the public
methods and properties that those classes define themselves (what they inherit
from scikit-learn or the standard library is documented there).

The checks (numpydoc's ``validate`` codes), chosen for what a user of the
reference needs and what the reference would otherwise render wrongly:

- GL08: the object has a docstring at all;
- PR01: every parameter of the signature is documented;
- PR02: nothing is documented that the signature does not have (a renamed or
  removed parameter, or a section that numpydoc misparses);
- PR03: parameters are documented in signature order;
- PR07: every documented parameter has a description.

Left out on purpose: the style checks (summary wording, capitals, full stops:
SS0x, PR08-PR09, RT04), the presence of See Also, Examples and an extended
summary (SA01, EX01, ES01), which are not errors in a reference, and the
Returns checks (RT01-RT03), since properties and ``fit`` returning ``self`` are
conventionally written without a Returns section.

A record type (a dataclass or NamedTuple whose constructor arguments are its
fields) may document its fields under Attributes instead of Parameters: PR01
then counts a field as documented if it is listed in either section.
"""
from __future__ import annotations

import dataclasses
import importlib
import inspect

import pytest

numpydoc_validate = pytest.importorskip("numpydoc.validate")
from numpydoc.docscrape import ClassDoc  # noqa: E402

#: The stage packages (one API page each) and the public plotting module.
PUBLIC_MODULES = ("simulate", "io", "order", "decompose", "features", "project", "models", "transfer",
                  "evaluate", "tracking", "gap", "design", "plots")
CHECKS = ("GL08", "PR01", "PR02", "PR03", "PR07")


def _is_record(cls):
    return dataclasses.is_dataclass(cls) or (issubclass(cls, tuple) and hasattr(cls, "_fields"))


def _own_members(cls):
    """Public methods and properties defined by ``cls`` itself (not inherited)."""
    for name, value in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(value, (staticmethod, classmethod)):
            value = value.__func__
        if inspect.isfunction(value) or isinstance(value, property):
            if _is_record(cls) and name in getattr(cls, "_fields", ()):
                continue  # a NamedTuple field accessor
            yield name


def public_api():
    """Import paths of every public function, class and own method, in reference order."""
    paths = []
    for stage in PUBLIC_MODULES:
        module = importlib.import_module(f"gearpipe.{stage}")
        for name in module.__all__:
            obj = getattr(module, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                continue  # constants
            path = f"gearpipe.{stage}.{name}"
            paths.append(path)
            if inspect.isclass(obj) and not issubclass(obj, BaseException):
                paths.extend(f"{path}.{member}" for member in _own_members(obj))
    return paths


def _resolve(path):
    module_path, _, rest = path.partition(".")  # 'gearpipe', 'stage.Name[.member]'
    stage, _, rest = rest.partition(".")
    obj = importlib.import_module(f"{module_path}.{stage}")
    for part in rest.split("."):
        obj = getattr(obj, part)
    return obj


def _problems(path):
    result = numpydoc_validate.validate(path)
    errors = [(code, msg) for code, msg in result["errors"] if code in CHECKS]
    obj = _resolve(path)
    if inspect.isclass(obj) and _is_record(obj):
        doc = ClassDoc(obj)
        documented = {name.strip(" *") for section in ("Parameters", "Attributes") for p in doc[section]
                      for name in p.name.split(",")}  # 'z1, z2 : int' documents both
        missing = set(inspect.signature(obj).parameters) - documented
        errors = [(code, msg) for code, msg in errors if code != "PR01"]
        if missing:
            errors.append(("PR01", f"Fields {sorted(missing)} documented neither as Parameters nor Attributes"))
    return errors


def test_public_api_is_found():
    paths = public_api()
    # a check that found nothing would pass vacuously: the reference has a few hundred objects
    assert len(paths) > 300
    for path in ("gearpipe.simulate.generate_batch", "gearpipe.features.UnitRangeScaler.transform",
                 "gearpipe.io.SignalBatch", "gearpipe.plots.plot_spectrum"):
        assert path in paths


def test_validation_catches_an_undocumented_parameter():
    """The checks would fail on a docstring that leaves out a parameter or names one that is gone."""

    def f(x, fs, *, axis=-1):
        """Do something.

        Parameters
        ----------
        x : ndarray
            Signal.
        nperseg : int
            Gone.
        """

    f.__module__ = __name__
    globals()["_undocumented_example"] = f
    try:
        codes = {code for code, _ in numpydoc_validate.validate(f"{__name__}._undocumented_example")["errors"]}
    finally:
        del globals()["_undocumented_example"]
    assert {"PR01", "PR02"} <= codes


def test_every_public_docstring_documents_its_parameters():
    failures = [f"{path}: {code} {msg}" for path in public_api() for code, msg in _problems(path)]
    assert not failures, f"{len(failures)} docstring problems:\n" + "\n".join(failures)
