"""The ``[[stages]]`` schema of a scene file: which procedures a stage may name and their keys,
checked when the file is read (the runner is :mod:`warpdem.specimen.stages`).

The keys of each procedure are its function's parameters (after the simulation) in
:mod:`warpdem.specimen.procedures`, written out here so that the scene layer needs nothing above
it; tests/test_stages.py checks that the two agree."""

from __future__ import annotations

import re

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
        out.append(dict(stage))
    return out
