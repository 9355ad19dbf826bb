"""Triangle-mesh reading and checks (warpdem.mesh): merging, placement, bad meshes."""

import meshio
import numpy as np
import pytest

from warpdem.walls.mesh.io import load_mesh, mesh_from_arrays, placement_matrix

CUBE_V = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
# outward-facing, counter-clockwise seen from outside
CUBE_T = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                   [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


def test_stl_cube_is_merged_closed_and_outward(tmp_path):
    # an STL stores each triangle's corners separately: 36 points become the cube's 8
    soup = CUBE_V[CUBE_T].reshape(-1, 3)
    meshio.Mesh(soup, [("triangle", np.arange(36).reshape(12, 3))]).write(tmp_path / "cube.stl", binary=True)
    mesh = load_mesh(tmp_path / "cube.stl")
    assert len(mesh.vertices) == 8 and mesh.triangle_count == 12
    assert mesh.boundary_edges == 0 and mesh.non_manifold_edges == 0
    assert (mesh.neighbors >= 0).all()
    centres = mesh.vertices[mesh.triangles].mean(axis=1)
    assert (np.einsum("ij,ij->i", mesh.normals, centres - 0.5) > 0).all()  # outward
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)


def test_placement_and_quads(tmp_path):
    quad = meshio.Mesh(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float), [("quad", np.array([[0, 1, 2, 3]]))])
    quad.write(tmp_path / "quad.vtu")
    # a quarter turn about x, scaled 2x, moved up 3: the square stands in the plane y = 0 at z 3..5
    m = placement_matrix(scale=2.0, rotation=(np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0), translation=(0, 0, 3))
    mesh = load_mesh(tmp_path / "quad.vtu", transform=m)
    assert mesh.triangle_count == 2 and mesh.boundary_edges == 4
    assert np.allclose(mesh.vertices[:, 1], 0.0, atol=1e-12)
    assert np.allclose(sorted(set(np.round(mesh.vertices[:, 2], 9))), [3.0, 5.0])
    assert np.allclose(np.abs(mesh.normals[:, 1]), 1.0)


def test_bad_meshes_give_clear_errors_and_warnings(tmp_path):
    (tmp_path / "junk.stl").write_text("solid nothing here\n garbage\n")
    with pytest.raises(ValueError, match="cannot be read"):
        load_mesh(tmp_path / "junk.stl")
    with pytest.raises(ValueError, match="cannot be read"):
        load_mesh(tmp_path / "missing.obj")
    meshio.Mesh(CUBE_V, [("line", np.array([[0, 1]]))]).write(tmp_path / "lines.vtu")
    with pytest.raises(ValueError, match="no triangles"):
        load_mesh(tmp_path / "lines.vtu")
    with pytest.raises(ValueError, match="not finite"):
        mesh_from_arrays([[0, 0, 0], [1, 0, np.nan], [0, 1, 0]], [[0, 1, 2]])
    with pytest.raises(ValueError, match="outside"):
        mesh_from_arrays(CUBE_V, [[0, 1, 9]])
    with pytest.warns(UserWarning, match="dropped 1 degenerate"):
        mesh = mesh_from_arrays(CUBE_V, np.vstack([CUBE_T, [[0, 1, 1]]]))
    assert mesh.triangle_count == 12
    with pytest.warns(UserWarning, match="non-manifold"):
        fin = mesh_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]],
                               [[0, 1, 2], [1, 0, 3], [0, 1, 4]])  # three triangles on edge 0-1
    assert fin.non_manifold_edges == 1
    with pytest.raises(ValueError, match="rotation"):
        placement_matrix(rotation=np.ones((3, 3)))
