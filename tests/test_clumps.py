"""Clump templates (warpdem/scene/clumps.py): mass properties of the union of overlapping
spheres against closed forms and independent quadratures, the principal frame, bad input."""

import numpy as np
import pytest

from warpdem.scene.clumps import ClumpTemplate, union_mass_properties


def _lens_volume(r1, r2, d):
    return np.pi * (r1 + r2 - d) ** 2 * (d * d + 2 * d * r2 - 3 * r2 * r2 + 2 * d * r1 + 6 * r1 * r2 - 3 * r1 * r1) / (12 * d)


def _axial_union(r1, r2, d, points=16):
    """Volume, centre and (I_axis, I_transverse about the centre) of two spheres on the z axis (at
    0 and d) by Gauss-Legendre over z: each piece's profile rho^2 is a polynomial (exact)."""
    z_cross = (d * d + r1 * r1 - r2 * r2) / (2 * d)  # the circle where the surfaces meet
    pieces = [(-r1, z_cross, 0.0, r1), (z_cross, d + r2, d, r2)]
    x, w = np.polynomial.legendre.leggauss(points)
    moments = np.zeros(5)  # V, int z, int z^2 rho^2 pi, int pi rho^4 / 2, int pi rho^2 z^2
    for lo, hi, zc, r in pieces:
        z = 0.5 * (hi + lo) + 0.5 * (hi - lo) * x
        wz = 0.5 * (hi - lo) * w
        rho2 = r * r - (z - zc) ** 2
        area = np.pi * rho2
        moments += [(wz * area).sum(), (wz * area * z).sum(), 0.0, (wz * np.pi * rho2 ** 2 / 2).sum(),
                    (wz * area * z * z).sum()]
    volume, first = moments[0], moments[1]
    center = first / volume
    axis = moments[3]
    transverse = moments[3] / 2 + moments[4] - volume * center ** 2
    return volume, center, axis, transverse


@pytest.mark.parametrize("r1, r2, d", [(1.0, 1.0, 0.5), (1.0, 1.0, 1.5), (1.0, 0.6, 1.2), (0.8, 1.1, 0.4)])
def test_two_spheres_match_the_lens_and_an_axial_quadrature(r1, r2, d):
    p = union_mass_properties([[0.0, 0.0, 0.0], [0.0, 0.0, d]], [r1, r2])
    exact = 4.0 / 3.0 * np.pi * (r1 ** 3 + r2 ** 3) - _lens_volume(r1, r2, d)
    assert p.volume == pytest.approx(exact, rel=1e-9)
    volume, center, axis, transverse = _axial_union(r1, r2, d)
    assert volume == pytest.approx(exact, rel=1e-12)  # the reference agrees with the closed form
    np.testing.assert_allclose(p.center, [0.0, 0.0, center], rtol=0, atol=1e-9 * d)
    np.testing.assert_allclose(np.diag(p.inertia), [transverse, transverse, axis], rtol=1e-9)
    assert np.abs(p.inertia - np.diag(np.diag(p.inertia))).max() < 1e-9 * axis
    assert p.error < 1e-5


def test_centres_a_radius_apart_give_two_and_a_quarter_pi_r_cubed():
    r = 0.7e-3  # the union of two spheres of radius R with centres +-R/2: 2.25 pi R^3 (VALIDATION.md)
    p = union_mass_properties([[-r / 2, 0.0, 0.0], [r / 2, 0.0, 0.0]], r)
    assert p.volume == pytest.approx(2.25 * np.pi * r ** 3, rel=1e-12)


def test_the_union_not_the_sum_and_its_invariances():
    centers = np.array([[0.0, 0.0, 0.0], [1.2, 0.0, 0.0], [0.5, 0.9, 0.3], [0.3, 0.2, 1.0]])
    radii = np.array([1.0, 0.8, 0.7, 0.9])
    p = union_mass_properties(centers, radii)
    assert p.volume < (4.0 / 3.0 * np.pi * radii ** 3).sum()
    # a coarse voxel count of the same union (independent, 1e-3)
    lo, hi = (centers - radii[:, None]).min(0), (centers + radii[:, None]).max(0)
    n = 120
    axes = [lo[k] + (hi[k] - lo[k]) * (np.arange(n) + 0.5) / n for k in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    inside = (((grid[:, None] - centers) ** 2).sum(-1) < radii ** 2).any(1)
    assert p.volume == pytest.approx(inside.sum() * np.prod((hi - lo) / n), rel=2e-3)
    # moved and turned: the same volume, the centre moved, the inertia turned
    angle = 0.7
    turn = np.array([[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0], [0.0, 0.0, 1.0]])
    q = union_mass_properties(centers @ turn.T + [3.0, -1.0, 2.0], radii)
    assert q.volume == pytest.approx(p.volume, rel=1e-12)
    np.testing.assert_allclose(q.center, turn @ p.center + [3.0, -1.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(q.inertia, turn @ p.inertia @ turn.T, atol=1e-11 * np.abs(p.inertia).max())
    # a member inside another, and a repeated member, change nothing
    r = union_mass_properties(np.vstack([centers, [0.1, 0.0, 0.0], centers[1]]), np.append(radii, [0.5, 0.8]))
    assert r.volume == pytest.approx(p.volume, rel=1e-12)
    np.testing.assert_allclose(r.inertia, p.inertia, atol=1e-12 * np.abs(p.inertia).max())


def test_a_template_is_in_its_principal_frame_about_its_centre_of_mass():
    given = np.array([[0.0, 0.0, 0.0], [0.0012, 0.0004, 0.0], [0.0005, 0.001, 0.0006], [0.0003, 0.0002, 0.0011]])
    t = ClumpTemplate.from_members("tetra", given, [0.001, 0.0008, 0.0007, 0.0009])
    again = union_mass_properties(t.centers, t.radii)
    np.testing.assert_allclose(again.center, 0.0, atol=1e-15)
    np.testing.assert_allclose(again.inertia, np.diag(t.inertia), atol=1e-9 * t.inertia.max())
    assert np.all(np.diff(t.inertia) >= 0) and np.linalg.det(t.rotation) == pytest.approx(1.0)
    np.testing.assert_allclose((given - t.offset) @ t.rotation.T, t.centers, atol=1e-15)
    assert t.equivalent_diameter == pytest.approx((6 * t.volume / np.pi) ** (1 / 3))
    one = ClumpTemplate.from_members("one", [[0.0, 0.0, 0.0]], 0.001, density=2650.0)
    assert one.volume == pytest.approx(4 / 3 * np.pi * 1e-9, rel=1e-12)
    np.testing.assert_allclose(one.inertia, 0.4 * one.volume * 1e-6, rtol=1e-12)  # 2/5 V r^2


@pytest.mark.parametrize("centers, radii, message", [
    (np.zeros((0, 3)), [], "non-empty"),
    ([[0.0, 0.0, np.nan]], [0.001], "NaN"),
    ([[0.0, 0.0, 0.0], [0.001, 0.0, 0.0]], [0.001, -0.001], r"radii\[1\] = -0.001"),
    ([[0.0, 0.0, 0.0], [0.001, 0.0, 0.0]], [0.001, np.inf], r"radii\[1\]"),
    ([[0.0, 0.0, 0.0], [0.001, 0.0, 0.0]], [0.001, 0.001, 0.001], "one per member"),
    ([[0.0, 0.0, 0.0], [0.0015, 0.0, 0.0], [0.01, 0.0, 0.0]], [0.001, 0.001, 0.001],
     "member 2 neither touches nor overlaps.*gap 0.0065 m"),
])
def test_bad_templates_are_refused_with_the_reason(centers, radii, message):
    with pytest.raises(ValueError, match=message):
        ClumpTemplate.from_members("grain", centers, radii)


def test_touching_members_are_one_body():
    t = ClumpTemplate.from_members("pair", [[0.0, 0.0, 0.0], [0.002, 0.0, 0.0]], 0.001)
    assert t.volume == pytest.approx(2 * 4 / 3 * np.pi * 1e-9, rel=1e-12)


# ---------------------------------------------------------------- filling a grain's surface mesh
from warpdem.scene import clumps  # noqa: E402
from warpdem.walls.mesh import shapes as mesh_shapes  # noqa: E402


def _closed_box(lo, hi):
    """A closed box with outward normals: the open box (inward normals) turned, and its lid (+z)."""
    v, t = mesh_shapes.open_box(lo, hi)
    return mesh_shapes.merge((v, t[:, ::-1]), mesh_shapes.rectangle(np.array(lo, float) + [0, 0, hi[2] - lo[2]],
                                                                    (hi[0] - lo[0], 0, 0), (0, hi[1] - lo[1], 0)))


def test_a_meshs_mass_properties_are_exact_and_bad_meshes_are_refused(tmp_path):
    a, b, c = 0.003, 0.002, 0.001
    p = clumps.mesh_mass_properties(_closed_box((0.0, 0.0, 0.0), (a, b, c)))
    assert p.volume == pytest.approx(a * b * c, rel=1e-12)
    np.testing.assert_allclose(p.center, [a / 2, b / 2, c / 2], rtol=1e-12)
    np.testing.assert_allclose(np.diag(p.inertia), a * b * c / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b]),
                               rtol=1e-10)
    with pytest.raises(ValueError, match="not a closed surface.*5 open edges|not a closed surface"):
        clumps.mesh_mass_properties(mesh_shapes.open_box((0, 0, 0), (a, b, c)))
    v, t = _closed_box((0.0, 0.0, 0.0), (a, b, c))
    with pytest.raises(ValueError, match="encloses no volume.*inside-out"):
        clumps.mesh_mass_properties((v, t[:, ::-1]))
    (tmp_path / "grain.stl").write_text("not a mesh")
    with pytest.raises(ValueError, match="grain.stl"):
        clumps.from_mesh(tmp_path / "grain.stl", spheres=3)
    for bad, message in [(dict(spheres=3, tolerance=0.1), "either spheres"), (dict(spheres=0), "spheres = 0"),
                         (dict(tolerance=1.5), "tolerance = 1.5"), (dict(spheres=3, voxels=4), "voxels = 4")]:
        with pytest.raises(ValueError, match=message):
            clumps.from_mesh((v, t), **bad)


def test_filling_a_grain_converges_toward_its_volume_and_inertia(tmp_path):
    """More members cover more of the grain: the union's volume rises toward the mesh's from below
    (members are inscribed) and the principal moments approach the mesh's; from an STL file too,
    the same template (deterministic)."""
    vertices, triangles = mesh_shapes.ellipsoid((0.002, 0.0012, 0.0008), bumps=0.1, seed=3)
    errors = []
    for count in (1, 4, 12):
        template, report = clumps.from_mesh((vertices, triangles), spheres=count, voxels=32)
        assert report.spheres == count == len(template.radii)
        assert -1.0 < report.volume_error < 0.0
        errors.append((report.volume_error, report.inertia_error))
    volume_errors, inertia_errors = np.array(errors).T
    assert np.all(np.diff(volume_errors) > 0) and np.all(np.diff(inertia_errors) < 0)
    mesh_shapes.write_mesh(tmp_path / "grain.stl", vertices, triangles)
    again, report = clumps.from_mesh(tmp_path / "grain.stl", spheres=12, voxels=32)
    np.testing.assert_allclose(again.radii, template.radii, rtol=1e-6)
    assert "12 spheres" in report.summary()


# ---------------------------------------------------------------- clumps in a scene and its file
import warpdem as wd  # noqa: E402
from warpdem.scene.toml import scene_from_dict, scene_to_dict  # noqa: E402


def _clump_scene():
    scene = wd.Scene(precision="float64")
    scene.add_material("sand", density=2650.0, young=1e8, poisson=0.25)
    scene.add_clump_template("dimer", [[0.0, 0.0, 0.0], [0.0012, 0.0, 0.0]], 0.001)
    scene.add_clump_template("heavy", [[0.0, 0.0, 0.0]], [0.001], density=7800.0)
    ids = scene.add_clumps([[0.0, 0.0, 0.01], [0.005, 0.0, 0.01]], "dimer", material="sand",
                           orientations=wd.packing.random_orientations(2, seed=1), velocities=[[0.0, 0.0, -0.1]] * 2)
    assert ids.tolist() == [0, 1]
    assert scene.add_clumps([[0.0, 0.005, 0.01]], "heavy", material="sand").tolist() == [2]
    return scene


def test_clumps_in_a_scene_survive_the_toml_round_trip_and_are_not_simulated_yet(tmp_path):
    scene = _clump_scene()
    assert scene.clump_count == 3 and "3 clumps (2 templates)" in scene.summary()
    data = scene_to_dict(scene)
    again = scene_from_dict(data)
    assert scene_to_dict(again) == data
    np.testing.assert_array_equal(again.clump_templates["dimer"].centers, scene.clump_templates["dimer"].centers)
    np.testing.assert_array_equal(again.clumps[0].orientations, scene.clumps[0].orientations)
    assert again.clump_templates["heavy"].density == 7800.0
    with pytest.raises(ValueError, match="3 clumps.*does not simulate them yet"):
        wd.Simulation(scene, device="cpu")
    # a template filled from a mesh file named relative to the scene file
    vertices, triangles = mesh_shapes.ellipsoid((0.002, 0.0012, 0.0008))
    mesh_shapes.write_mesh(tmp_path / "grain.stl", vertices, triangles)
    (tmp_path / "s.toml").write_text(
        '[materials.sand]\ndensity = 2650.0\nyoung = 1e8\npoisson = 0.25\n'
        '[[clump_templates]]\nname = "grain"\nmesh = "grain.stl"\nspheres = 4\nvoxels = 24\n'
        '[[clumps]]\ntemplate = "grain"\nmaterial = "sand"\nrandom_orientations = true\nseed = 3\n'
        'lattice = { lo = [0.0, 0.0, 0.0], hi = [0.02, 0.02, 0.01], spacing = 0.005 }\n')
    read = wd.Scene.from_toml(tmp_path / "s.toml")
    assert len(read.clump_templates["grain"].radii) == 4 and read.clump_count > 1
    assert scene_to_dict(scene_from_dict(scene_to_dict(read))) == scene_to_dict(read)


def test_bad_clumps_are_refused_before_anything_is_built(tmp_path):
    scene = _clump_scene()
    with pytest.raises(ValueError, match="name = 'dimer': already defined"):
        scene.add_clump_template("dimer", [[0.0, 0.0, 0.0]], 0.001)
    with pytest.raises(ValueError, match=r"template = 'trimer': unknown clump template \(known: 'dimer', 'heavy'\)"):
        scene.add_clumps([[0.0, 0.0, 0.0]], "trimer", material="sand")
    scene.add_material("steel", young=2e11, poisson=0.3)  # no density
    with pytest.raises(ValueError, match="density = None"):
        scene.add_clumps([[0.0, 0.0, 0.0]], "dimer", material="steel")
    scene.add_clumps([[0.0, 0.0, 0.0]], "heavy", material="steel")  # the template's density serves
    with pytest.raises(ValueError, match="add_clumps orientations.*unit quaternion"):
        scene.add_clumps([[0.0, 0.0, 0.0]], "dimer", material="sand", orientations=[[2.0, 0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="add_clumps positions"):
        scene.add_clumps([[0.0, np.nan, 0.0]], "dimer", material="sand")
    path = tmp_path / "s.toml"
    path.write_text('[[clump_templates]]\nname = "g"\ncenters = [[0.0, 0.0, 0.0]]\nradius = 0.001\nspheres = 3\n')
    with pytest.raises(ValueError, match=r"\[\[clump_templates\]\] #1: spheres only go with a mesh"):
        wd.Scene.from_toml(path)
    path.write_text('[[clump_templates]]\nname = "g"\ncenters = [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]]\nradius = 0.001\n')
    with pytest.raises(ValueError, match=r"\[\[clump_templates\]\] #1: .*member 1 neither touches"):
        wd.Scene.from_toml(path)
    path.write_text('[[clumps]]\ntemplate = "g"\nmaterial = "sand"\npositions = [[0.0, 0.0, 0.0]]\n')
    with pytest.raises(ValueError, match=r"\[\[clumps\]\] #1: add_clumps template = 'g': unknown"):
        wd.Scene.from_toml(path)
