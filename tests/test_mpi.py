"""warpdem.parallel over real MPI ranks (mpiexec -n 2..4 on this machine); skipped without mpi4py."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mpi4py")


def _mpiexec():
    here = Path(sys.executable).parent / "mpiexec"  # the mpich wheel installs it beside python
    return str(here) if here.exists() else shutil.which("mpiexec")


def _run(script: str, ranks: int):
    mpiexec = _mpiexec()
    if mpiexec is None:
        pytest.skip("no mpiexec")
    path = Path(__file__).with_name(script)
    result = subprocess.run([mpiexec, "-n", str(ranks), sys.executable, str(path)], capture_output=True,
                            text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    assert f"ok on {ranks} ranks" in result.stdout


@pytest.mark.parametrize("ranks", [2, 3, 4])
def test_ghost_exchange_and_migration_over_mpi(ranks):
    """Each rank's ghosts and fields against the whole-cloud answer; migration loses and doubles
    nothing (tests/mpi_exchange_check.py)."""
    _run("mpi_exchange_check.py", ranks)


@pytest.mark.parametrize("ranks", [2, 3, 4])
def test_runs_on_several_ranks_are_the_single_rank_runs(ranks):
    """A falling pile with friction and walls, and a periodic gas across its seam, on K ranks
    (slabs, re-decomposed at every list rebuild, particles migrating with their contact history)
    against one Simulation: the same to round-off (tests/mpi_runner_check.py)."""
    _run("mpi_runner_check.py", ranks)
