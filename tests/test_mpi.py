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


@pytest.mark.parametrize("ranks", [2, 3, 4])
def test_ghost_exchange_and_migration_over_mpi(ranks):
    mpiexec = _mpiexec()
    if mpiexec is None:
        pytest.skip("no mpiexec")
    script = Path(__file__).with_name("mpi_exchange_check.py")
    result = subprocess.run([mpiexec, "-n", str(ranks), sys.executable, str(script)], capture_output=True,
                            text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"ok on {ranks} ranks" in result.stdout
