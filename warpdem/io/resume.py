"""Is this checkpoint the scene file's? What ``--resume`` and ``--from-stage`` check before a
checkpoint continues under a scene file: the scene it was written for (one-rank or distributed),
compared field by field, the first difference named."""

from __future__ import annotations

import json
from pathlib import Path

import h5py

from warpdem.io.checkpoint import DISTRIBUTED_FORMAT, checkpoint_scene
from warpdem.scene.toml import scene_from_text, scene_to_dict


def first_difference(a, b, where: str = "") -> str | None:
    """Where two plain-data trees (dicts, lists, values) first differ, as 'key.key[3]: x != y'."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b), key=str):
            if key not in a or key not in b:
                return f"{where}{key}: only in {'the checkpoint' if key in a else 'the scene file'}"
            found = first_difference(a[key], b[key], f"{where}{key}.")
            if found:
                return found
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{where.rstrip('.')}: {len(a)} entries in the checkpoint, {len(b)} in the scene file"
        for k, (x, y) in enumerate(zip(a, b)):
            found = first_difference(x, y, f"{where.rstrip('.')}[{k}].")
            if found:
                return found
        return None
    return None if a == b else f"{where.rstrip('.')}: {a!r} in the checkpoint, {b!r} in the scene file"


def written_for_scene(checkpoint, base_dir=Path(".")) -> dict | None:
    """The scene (scene_to_dict's form, as JSON data) a checkpoint was written for: a one-rank
    checkpoint's own record, or a distributed checkpoint's scene text read again (relative files
    against ``base_dir``); None where a distributed run from the API recorded no text."""

    try:
        with h5py.File(checkpoint, "r") as f:
            distributed = f.attrs.get("format") == DISTRIBUTED_FORMAT
            text = str(f.attrs.get("scene", "")) if distributed else None
    except OSError as exc:
        raise ValueError(f"checkpoint {str(checkpoint)!r}: cannot be opened as HDF5 ({exc})") from None
    if not distributed:
        return checkpoint_scene(checkpoint)
    if not text:
        return None
    return json.loads(json.dumps(scene_to_dict(scene_from_text(text, base_dir=base_dir))))


PARTICLE_BLOCKS = ("spheres", "superquadrics")


def check_resume_scene(scene, checkpoint, option: str = "--resume", base_dir=None, state: bool = True,
                       remedy: str = ", or pass --scene-from-checkpoint to continue the checkpoint's own scene") -> None:
    """Refuse a checkpoint written for another scene (its particles would run under this file's
    settings, and the results would name this file's scene as theirs). ``state`` False (a
    stage's checkpoint, whose particles the earlier stages moved): compare what stages do not
    change (materials, walls, domain, law, fluid) and the particle count."""

    theirs = written_for_scene(checkpoint, base_dir or scene.source_dir or Path("."))
    if theirs is None:
        return
    ours = json.loads(json.dumps(scene_to_dict(scene)))
    if not state:
        def count(data):
            return sum(len(block["positions"]) for key in PARTICLE_BLOCKS for block in data.get(key, []))

        theirs, ours = ({**{k: v for k, v in d.items() if k not in PARTICLE_BLOCKS}, "particle count": count(d)}
                        for d in (theirs, ours))
    difference = first_difference(theirs, ours)
    if difference:
        raise ValueError(f"{option} {checkpoint}: the checkpoint was written for another scene (first difference: "
                         f"{difference}); run with the scene file it was written for{remedy}")
