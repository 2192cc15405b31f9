"""Profile-correction severity as simulated classes: a grid of tip-relief amount x length.

The configuration key ``corrections`` of the generator (None: off)::

    {"amounts_um": [0, 2, 5, 10], "lengths_um": [1000, 2500], "kind": "linear", "on": "both"}

gives the classes ``correction`` = 0 (no relief) and one class per amount > 0
and length, numbered amount-major (level 1 + i_amount' * n_lengths + i_length),
each signal's relief amount and length in um in the meta columns
``correction_amount_um`` and ``correction_length_um``, and the class table
in the manifest (``units['correction']``).  It multiplies the fault classes,
so faults and corrections combine.
"""
from __future__ import annotations

from .._validation import ParameterError, check_keys, check_option, check_range
from ._faults import TipRelief

__all__ = ["validate_corrections", "correction_classes", "correction_units"]

_KEYS = ("amounts_um", "lengths_um", "kind", "on")


def validate_corrections(spec, pair, relief=None):
    """Check a ``corrections`` configuration against ``pair``; return a normalised copy (or None)."""
    if spec is None:
        return None
    check_keys("corrections", spec, _KEYS)
    if relief:
        raise ParameterError("'relief' and 'corrections' both set a tip relief; give one of them.")
    out = {"amounts_um": [float(a) for a in spec.get("amounts_um", [])],
           "lengths_um": [float(v) for v in spec.get("lengths_um", [])],
           "kind": spec.get("kind", "linear"), "on": spec.get("on", "both")}
    a = out["amounts_um"]
    if len(a) < 2 or a[0] != 0 or any(y <= x for x, y in zip(a, a[1:])):
        raise ParameterError(f"'corrections.amounts_um' must start at 0 (no relief) and increase strictly, got {a}.")
    if not out["lengths_um"] or len(set(out["lengths_um"])) != len(out["lengths_um"]):
        raise ParameterError(f"'corrections.lengths_um' must list distinct lengths, got {out['lengths_um']}.")
    check_option("corrections.kind", out["kind"], ("linear", "parabolic"))
    check_option("corrections.on", out["on"], ("both", "pinion", "gear"))
    for amount in a[1:]:
        for length in out["lengths_um"]:
            check_range("corrections.amounts_um", amount, 0, 200, unit="um")
            TipRelief(amount * 1e-6, length * 1e-6, out["kind"], out["on"]).check(pair)
    return out


def correction_classes(spec, pair, relief=None):
    """The correction classes: a list of (TipRelief or None, meta columns).

    With ``spec`` None there is one class, the configuration's fixed
    ``relief``, and no extra columns (the grid is then what it was without
    corrections, signal for signal).
    """
    if spec is None:
        return [(relief, {})]
    out = [(None, {"correction": 0, "correction_amount_um": 0.0, "correction_length_um": 0.0})]
    for amount in spec["amounts_um"][1:]:
        for length in spec["lengths_um"]:
            tr = TipRelief(amount * 1e-6, length * 1e-6, spec["kind"], spec["on"]).check(pair)
            out.append((tr, {"correction": len(out), "correction_amount_um": amount, "correction_length_um": length}))
    return out


def correction_units(spec):
    """Manifest units of the correction columns (empty without corrections)."""
    if spec is None:
        return {}
    classes = [{"correction": 0, "amount_um": 0.0, "length_um": 0.0}]
    for amount in spec["amounts_um"][1:]:
        for length in spec["lengths_um"]:
            classes.append({"correction": len(classes), "amount_um": amount, "length_um": length})
    return {"correction": {"amount": "um (tip relief S along the line of action)",
                           "length": "um (relief length r along the line of action)",
                           "kind": spec["kind"], "on": spec["on"], "classes": classes}}
