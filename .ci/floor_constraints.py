"""Print a pip constraints file that pins every ``>=`` dependency of pyproject.toml to its floor.

``make floors`` installs gearpipe with it (``pip install -c FILE -e '.[test]'``), so the
lowest versions the package declares are the ones installed and tested. Only
``[project] dependencies`` are pinned: ``==`` pins stay as they are, extras in
brackets are dropped (a constraint names the distribution), and the ``test``
extra is left free (see the Makefile's ``floors`` target).

Usage: ``python .ci/floor_constraints.py [pyproject.toml] > constraints.txt``
"""
from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: name, optional [extras], a single ">=" bound, optional "; marker"
FLOOR = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(?:\[[^\]]*\])?\s*>=\s*([^\s,;]+)\s*(;.*)?$")


def floor_constraints(pyproject):
    """The constraint lines ``name==floor`` for the ``>=`` dependencies of a pyproject.toml.

    Parameters
    ----------
    pyproject : path-like
        The pyproject.toml to read.

    Returns
    -------
    list of str
        One ``name==version`` line (with the requirement's marker, if any) per
        dependency whose only bound is ``>=``, in the file's order.

    Raises
    ------
    ValueError
        If a dependency has a lower bound together with other bounds (``>=1,<2``),
        whose floor this script would not know how to pin.
    """
    deps = tomllib.loads(Path(pyproject).read_text())["project"]["dependencies"]
    lines = []
    for req in deps:
        m = FLOOR.match(req)
        if m:
            name, version, marker = m.groups()
            lines.append(f"{name}=={version}" + (f" {marker}" if marker else ""))
        elif ">=" in req:
            raise ValueError(f"dependency {req!r}: only a single '>=' bound can be pinned to its floor")
    return lines


if __name__ == "__main__":
    path = sys.argv[1] if len(sys.argv) > 1 else REPO / "pyproject.toml"
    print("\n".join(floor_constraints(path)))
