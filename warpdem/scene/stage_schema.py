"""The ``[[stages]]`` schema of a scene file: which procedures a stage may name and their keys,
checked when the file is read (the runner is :mod:`warpdem.specimen.stages`).

The keys of each procedure are its function's parameters (after the simulation) in
:mod:`warpdem.specimen.procedures`, written out here so that the scene layer needs nothing above
it; tests/test_stages.py checks that the two agree."""

from __future__ import annotations

import math
import re

from warpdem.errors import check_choice, check_flag, check_number, check_positive, check_range, check_whole_count

PROCEDURE_KEYS = {
    "run": ("duration", "steps"),
    "equilibrium": ("unbalanced", "kinetic_energy", "max_time", "check_every", "condition", "kinetic_ratio",
                    "max_steps", "max_wall_time", "progress", "warn"),
    "isotropic_compression": ("p0", "tolerance", "unbalanced", "max_time", "max_steps", "progress"),
    "radius_expansion": ("porosity", "mean_stress", "growth_per_step", "check_every", "stress_tolerance",
                         "unbalanced", "max_time", "max_steps"),
    "shear": ("sigma3", "axial_strain_rate", "axial_strain", "axis", "constant_volume", "records", "progress"),
}
COMMON_KEYS = ("name", "procedure", "friction")
# the values a scene file may give, by key: (check, unit); checked when the file is read, before
# anything is built (the procedures check them again when they run from Python)
VALUE_CHECKS = {
    "duration": ("positive", "s"), "steps": ("whole", "steps"), "unbalanced": ("positive", "-"),
    "kinetic_energy": ("positive", "J"), "max_time": ("positive", "s"), "check_every": ("whole", "steps"),
    "kinetic_ratio": ("positive", "-"), "max_steps": ("whole", "steps"), "max_wall_time": ("positive", "s"),
    "progress": ("flag", ""), "warn": ("flag", ""), "p0": ("positive", "Pa"), "tolerance": ("positive", "-"),
    "porosity": ("fraction", "-"), "mean_stress": ("positive", "Pa"), "growth_per_step": ("positive", "-"),
    "stress_tolerance": ("positive", "-"), "sigma3": ("positive", "Pa"), "axial_strain_rate": ("number", "1/s"),
    "axial_strain": ("number", "-"), "axis": ("axis", ""), "constant_volume": ("flag", ""),
    "records": ("whole", "samples"), "friction": ("friction", "-"),
    "condition": ("python", ""),  # a function: from Python only
}


def check_stage_value(where: str, key: str, value):
    """One stage value by its key's check (VALUE_CHECKS); returns it, converted."""
    kind, unit = VALUE_CHECKS[key]
    field = f"{where} {key}"
    if kind == "positive":
        return check_positive(field, value, unit)
    if kind == "whole":
        return check_whole_count(field, value, unit)
    if kind == "flag":
        return check_flag(field, value)
    if kind == "fraction":
        return check_range(field, value, 0.0, 1.0, unit, lo_open=True, hi_open=True)
    if kind == "friction":
        return check_range(field, value, 0.0, 10.0, unit)
    if kind == "axis":
        return check_choice(field, value, ("x", "y", "z"))
    if kind == "number":
        number = check_number(field, value, unit)
        if not math.isfinite(number):
            raise ValueError(f"{field} = {value!r}: must be a finite number [{unit}]")
        return number
    raise ValueError(f"{field}: a Python function, not a scene-file value (run the procedure from Python)")


def check_stages(stages) -> list[dict]:
    """Validate ``[[stages]]`` tables: names unique and file-safe, procedures known, parameters
    those of the procedure. Returns them as plain dicts."""
    if not isinstance(stages, list):
        raise ValueError("stages: expected an array of tables [[stages]]")
    seen, out = set(), []
    for k, stage in enumerate(stages):
        where = f"[[stages]] #{k + 1}"
        if not isinstance(stage, dict):
            raise ValueError(f"{where}: expected a table")
        name, procedure = stage.get("name"), stage.get("procedure")
        if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_-]+", name):
            raise ValueError(f"{where} name = {name!r}: required, letters, digits, '_' or '-' (it names a file)")
        if name in seen:
            raise ValueError(f"{where} name = {name!r}: used by an earlier stage")
        seen.add(name)
        if procedure not in PROCEDURE_KEYS:
            raise ValueError(f"{where} procedure = {procedure!r}: must be one of "
                             f"{', '.join(repr(p) for p in PROCEDURE_KEYS)}")
        allowed = COMMON_KEYS + PROCEDURE_KEYS[procedure]
        unknown = sorted(set(stage) - set(allowed))
        if unknown:
            raise ValueError(f"{where} ({procedure}): unknown key {unknown[0]!r}; allowed: {', '.join(allowed)}")
        if procedure == "run" and ("duration" in stage) == ("steps" in stage):
            raise ValueError(f"{where} (run): give exactly one of duration [s] and steps")
        out.append({key: value if key in ("name", "procedure") else check_stage_value(f"{where} ({procedure})", key, value)
                    for key, value in stage.items()})
    return out
