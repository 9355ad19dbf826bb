"""ParaView export: particles, contacts and walls per snapshot, with .pvd time collections."""

import xml.etree.ElementTree as ET

import meshio
import numpy as np

import warpdem as wd
from warpdem.io.vtu import export_vtu
from warpdem.scene.packing import lattice_positions, random_orientations


def _results(tmp_path, superquadrics=False, periodic=False):
    scene = wd.Scene(gravity=(0, 0, -9.81))
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.4)
    pos = lattice_positions((0, 0, 0), (0.01, 0.01, 0.006), 0.0025, jitter=0.0002, seed=1)
    if superquadrics:
        scene.add_superquadrics(pos, (0.001, 0.0008, 0.0007), exponents=(0.7, 0.9), material="glass",
                                orientations=random_orientations(len(pos), 2))
    else:
        scene.add_spheres(pos, 0.001, "glass")
    if periodic:
        scene.set_domain((0, 0, -0.002), (0.01, 0.01, 0.02), periodic=(True, True, False))
        scene.add_plane((0, 0, -0.001), (0, 0, 1), "glass")
    else:
        scene.add_box((-0.001, -0.001, -0.001), (0.011, 0.011, 0.02), "glass")
    sim = wd.Simulation(scene, device="cpu")
    path = tmp_path / "results.h5"
    with wd.HDF5Writer(path, contacts=True) as out:
        sim.run(duration=0.03, output=out, output_interval=0.01)
    return sim, path


def test_export_writes_particles_contacts_walls_and_collections(tmp_path):
    sim, path = _results(tmp_path)
    res = wd.read_results(path)
    written = export_vtu(path, tmp_path / "vtu")
    k = len(res["time"]) - 1
    assert len(written["particles"]) == len(res["time"]) == len(written["contacts"]) == len(written["walls"])
    particles = meshio.read(written["particles"][k])
    np.testing.assert_allclose(particles.points, res["position"][k])
    np.testing.assert_allclose(particles.point_data["radius"], res["radius"])
    np.testing.assert_allclose(particles.point_data["velocity"], res["velocity"][k])
    contacts = meshio.read(written["contacts"][k])
    c = res["contacts"][k]
    lines = contacts.cells_dict["line"]
    assert len(lines) == len(c["i"]) > 0
    np.testing.assert_allclose(contacts.cell_data["normal_force"][0], c["normal_force"])
    # a pair's line runs centre to centre; a wall contact's to the contact point
    pair = c["wall"] < 0
    ends = contacts.points[lines[:, 1]]
    np.testing.assert_allclose(ends[pair], res["position"][k][c["j"][pair]], atol=1e-12)
    np.testing.assert_allclose(ends[~pair], c["point"][~pair], atol=1e-12)
    walls = meshio.read(written["walls"][k])
    assert len(walls.cells_dict["quad"]) == 6
    for series in ("particles", "contacts", "walls"):
        tree = ET.parse(tmp_path / "vtu" / f"{series}.pvd")
        sets = tree.getroot().findall("./Collection/DataSet")
        assert [float(s.get("timestep")) for s in sets] == list(res["time"])
        assert all((tmp_path / "vtu" / s.get("file")).exists() for s in sets)


def test_export_of_superquadrics_and_periodic_pairs(tmp_path):
    _, path = _results(tmp_path, superquadrics=True)
    res = wd.read_results(path)
    written = export_vtu(path, tmp_path / "sq")
    mesh = meshio.read(written["particles"][-1])
    np.testing.assert_allclose(mesh.point_data["orientation"], res["orientation"][-1])
    np.testing.assert_allclose(mesh.point_data["half_axes"][0], [0.001, 0.0008, 0.0007])
    # a pair touching across a periodic seam is drawn next to i, not across the box
    scene = wd.Scene(gravity=(0, 0, 0))
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.4)
    scene.add_spheres([[0.0005, 0.005, 0.005], [0.0095, 0.005, 0.005]], 0.0006, "glass")
    scene.set_domain((0, 0, 0), (0.01, 0.01, 0.01), periodic=(True, True, True))
    sim = wd.Simulation(scene, device="cpu", allow_overlap=True)
    path = tmp_path / "periodic.h5"
    with wd.HDF5Writer(path, contacts=True) as out:
        out.write(sim)
    written = export_vtu(path, tmp_path / "pv")
    contacts = meshio.read(written["contacts"][0])
    line = contacts.cells_dict["line"][0]
    length = np.linalg.norm(contacts.points[line[1]] - contacts.points[line[0]])
    assert abs(length - 0.001) < 1e-9  # the image distance, not 0.009 across the box


def test_cli_export(tmp_path):
    import subprocess
    import sys

    _, path = _results(tmp_path)
    out = subprocess.run([sys.executable, "-m", "warpdem", "export", str(path), "--vtu", str(tmp_path / "v")],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "particles" in out.stdout and (tmp_path / "v" / "particles.pvd").exists()


def test_vtu_written_during_the_run_equals_the_export(tmp_path):
    # HDF5Writer(vtu=DIR) writes each snapshot as it is taken; the files hold what the export
    # of the finished results file writes
    scene = wd.Scene(gravity=(0, 0, -9.81))
    scene.add_material("glass", density=2500.0, young=5e7, poisson=0.25, friction=0.5, restitution=0.4)
    scene.add_spheres(lattice_positions((0, 0, 0), (0.01, 0.01, 0.006), 0.0025, jitter=0.0002, seed=1), 0.001, "glass")
    scene.add_box((-0.001, -0.001, -0.001), (0.011, 0.011, 0.02), "glass")
    sim = wd.Simulation(scene, device="cpu")
    with wd.HDF5Writer(tmp_path / "r.h5", contacts=True, vtu=tmp_path / "live") as out:
        sim.run(duration=0.06, output=out, output_interval=0.02)
    exported = export_vtu(tmp_path / "r.h5", tmp_path / "after")
    counts = [len(c["i"]) for c in wd.read_results(tmp_path / "r.h5")["contacts"]]
    assert counts[-1] > 0
    for series in ("particles", "contacts"):
        live = sorted((tmp_path / "live").glob(f"{series}_*.vtu"))
        assert len(live) == len(exported[series]) == 4
        # (meshio cannot read back an empty compressed file: snapshots before the first contact)
        for a, b, n in zip(live, exported[series], counts):
            if series == "contacts" and n == 0:
                continue
            ma, mb = meshio.read(a), meshio.read(b)
            np.testing.assert_array_equal(ma.points, mb.points)
            for name in ma.point_data:
                np.testing.assert_array_equal(ma.point_data[name], mb.point_data[name])
            for name in ma.cell_data:
                np.testing.assert_array_equal(ma.cell_data[name][0], mb.cell_data[name][0])
    sets = ET.parse(tmp_path / "live" / "particles.pvd").getroot().findall("./Collection/DataSet")
    assert [float(s.get("timestep")) for s in sets] == list(wd.read_results(tmp_path / "r.h5")["time"])
