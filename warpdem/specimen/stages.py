"""Multi-stage element-test workflows from a scene file's ``[[stages]]``.

Each stage names a procedure and its parameters, run in order on one simulation:

    [[stages]]
    name = "consolidate"
    procedure = "isotropic_compression"   # run | equilibrium | isotropic_compression |
    p0 = 5e4                              # radius_expansion | shear
    friction = 0.1                        # optional: particle friction during this stage only

The parameters are those of the ``element_tests`` function (``run``: duration or steps). At the
end of each stage ``OUT/stage_NN_NAME.h5`` holds the scene as it stands then (JSON of the scene
schema: particles, radii, walls at their positions), the stage's report, the specimen state and,
for ``shear``, its record; next to it ``stage_NN_NAME.ckpt`` is a checkpoint of that moment.
``warpdem run scene.toml --from-stage NAME`` starts from the checkpoint of the stage before NAME
instead of redoing the earlier stages, and continues bitwise as the full run would (on the same
device). Without the checkpoint it starts from the stage file's scene: the same particles with
fresh contacts (no tangential history in a scene), the same test but not the same bits.

Under ``mpirun -np K`` the stages run on K ranks (:class:`warpdem.parallel.DistributedSimulation`,
whose whole scene reads as one Simulation); the files are the same, the checkpoints are one part
per rank plus an index, and ``--from-stage`` resumes from them on any number of ranks (a
checkpoint of the other kind, one rank's or the ranks', is passed over for the stage file).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from warpdem.io.checkpoint import FORMAT
from warpdem.io.resume import check_resume_scene
from warpdem.scene.stage_schema import check_stages  # noqa: F401  (the schema, where it was)
from warpdem.scene.toml import scene_from_dict, scene_to_dict
from warpdem.simulation import Simulation
from warpdem.specimen import procedures as et

PROCEDURES = {
    "equilibrium": et.run_to_equilibrium,
    "isotropic_compression": et.isotropic_compression,
    "radius_expansion": et.radius_expansion,
    "shear": et.shear,
}


class OneRank:
    """How :func:`run_stages` builds, restarts and reports one Simulation (the MPI runner hands it
    its own: :class:`warpdem.parallel.run.OnRanks`)."""

    kind, rank = "one rank", 0

    def __init__(self, device):
        self.device = device

    def open(self, scene, allow_overlap: bool):
        settings = {k: v for k, v in scene.run_settings.items() if k not in ("duration", "steps", "device")}
        settings.pop("allow_overlap", None)
        return Simulation(scene, device=self.device or scene.run_settings.get("device"), allow_overlap=allow_overlap,
                          **settings)

    def resume(self, checkpoint: Path, scene):
        return Simulation.from_checkpoint(checkpoint, device=self.device or scene.run_settings.get("device"))

    def dry_run_report(self, sim) -> str:
        return str(sim.safety_report())


def stage_file(out_dir: Path, index: int, name: str) -> Path:
    return Path(out_dir) / f"stage_{index:02d}_{name}.h5"


def stage_checkpoint(out_dir: Path, index: int, name: str) -> Path:
    return Path(out_dir) / f"stage_{index:02d}_{name}.ckpt"


def run_stages(scene, device, out_dir: Path, from_stage: str | None = None, progress: bool = True,
               dry_run: bool = False, runner=None) -> None:
    """Run the scene's stages in order (from ``from_stage`` on, starting from the file the stage
    before it wrote), writing each stage's end state into ``out_dir``.

    ``runner`` builds and restarts the simulation (default: :class:`OneRank` on ``device``);
    under ``mpirun -np K`` the MPI runner's (:class:`warpdem.parallel.run.OnRanks`) — the same
    stages, files and checkpoints (one part per rank plus an index), rank 0 writing the stage
    files; bitwise the one-rank run with rows sorted by particle id (``rows_by_id``)."""
    stages = scene.stages
    if not stages:
        raise ValueError("run_stages: the scene has no [[stages]]")
    runner = OneRank(device) if runner is None else runner
    rank = runner.rank
    say = print if rank == 0 else (lambda *a, **k: None)
    start = 0
    out_dir = Path(out_dir)
    if rank == 0 and not dry_run:
        out_dir.mkdir(parents=True, exist_ok=True)
    sim = None
    if from_stage is not None:
        names = [s["name"] for s in stages]
        if from_stage not in names:
            raise ValueError(f"--from-stage {from_stage!r}: no such stage (stages: {', '.join(names)})")
        start = names.index(from_stage)
        if start > 0:
            checkpoint = stage_checkpoint(out_dir, start - 1, names[start - 1])
            previous = stage_file(out_dir, start - 1, names[start - 1])
            kind = _checkpoint_kind(checkpoint)
            if kind is not None:
                check_resume_scene(scene, checkpoint, option=f"--from-stage {from_stage!r}: stage {start}'s",
                                   state=False, remedy=", or run all stages again (without --from-stage)")
            if kind == runner.kind:
                sim = runner.resume(checkpoint, scene)
                say(f"resumed from {checkpoint} (bitwise)", flush=True)
            elif previous.exists():
                scene = read_stage_scene(previous, scene)
                why = "no checkpoint" if kind is None else f"its checkpoint is a {kind} run's"
                say(f"starting from {previous} ({why}: fresh contacts)", flush=True)
            else:
                raise ValueError(f"--from-stage {from_stage!r}: {previous} is missing; run the earlier stages first")
    if sim is None:
        sim = runner.open(scene, allow_overlap=start > 0)
    if dry_run:
        say(runner.dry_run_report(sim))
        for index in range(start, len(stages)):
            stage = dict(stages[index])
            say(f"stage {index + 1}/{len(stages)} {stage.pop('name')!r}: {stage.pop('procedure')} {stage}")
        say("dry run: the stages above would follow; nothing was run or written")
        return
    for index in range(start, len(stages)):
        stage = dict(stages[index])
        name, procedure = stage.pop("name"), stage.pop("procedure")
        friction = stage.pop("friction", None)
        say(f"stage {index + 1}/{len(stages)} {name!r}: {procedure} {stage}", flush=True)
        if friction is not None:
            sim.set_friction(friction)
        record = None
        shown = progress and rank == 0
        if procedure == "run":
            report = sim.run(progress=shown, **stage)
        elif procedure == "shear":
            record = et.shear(sim, progress=shown, **stage)
            report = f"sheared to axial strain {record['axial_strain'][-1]:+.4f}"
        else:
            report = PROCEDURES[procedure](sim, **stage)
        if friction is not None:
            sim.set_friction(None)
        say(f"  {report}", flush=True)
        path = stage_file(out_dir, index, name)
        write_stage(path, sim, name, procedure, str(report), record, write=rank == 0)
        sim.save_checkpoint(stage_checkpoint(out_dir, index, name))
        say(f"  wrote {path} and its checkpoint", flush=True)


def _checkpoint_kind(path: Path) -> str | None:
    """"one rank", "distributed" (:mod:`warpdem.parallel.parts`) or None (no such file)."""
    import h5py

    if not path.exists():
        return None
    with h5py.File(path, "r") as f:
        return "one rank" if f.attrs.get("format") == FORMAT else "distributed"


def write_stage(path: Path, sim, name: str, procedure: str, report: str, record: dict | None,
                write: bool = True) -> None:
    """One stage's end: the current scene (JSON), its report, the specimen state, the record
    (collective for a DistributedSimulation: every rank gathers, the one with ``write`` writes)."""
    import h5py

    data = scene_to_dict(sim.current_scene())
    state = et.specimen_state(sim) if sim.specimen is not None else None
    if not write:
        return
    with h5py.File(path, "w") as f:
        f.attrs["stage"] = name
        f.attrs["procedure"] = procedure
        f.attrs["report"] = report
        f.attrs["time"] = sim.time
        f.attrs["scene_json"] = json.dumps(data)
        if state is not None:
            group = f.create_group("state")
            for key, value in state.items():
                group.create_dataset(key, data=np.asarray(value, dtype=np.float64))
    if record is not None:
        et.write_record(path, record, group="record")


def read_stage_scene(path: Path, template=None):
    """The scene a stage file holds (with the template's [run], [output] and [[stages]])."""
    import h5py

    with h5py.File(path, "r") as f:
        scene = scene_from_dict(json.loads(f.attrs["scene_json"]))
    if template is not None:
        scene.run_settings, scene.output_settings = dict(template.run_settings), dict(template.output_settings)
        scene.stages = list(template.stages)
    return scene
