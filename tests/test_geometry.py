"""Icosahedron geometry follows docs/conventions.md, "Face numbering and neighbours" (the
paper's face numbers)."""

import numpy as np
import pytest

from tensegrity_mj import geometry


def test_faces_match_paper_numbering():
    f = geometry.faces()
    assert f.shape == (20, 3)
    assert tuple(f[4]) == (0, 8, 10) and tuple(f[9]) == (1, 8, 10)
    assert all(a < b < c for a, b, c in f)


def test_each_face_has_three_neighbours_symmetrically():
    nb = geometry.face_neighbours()
    assert all(len(n) == 3 for n in nb)
    for i, n in enumerate(nb):
        for j in n:
            assert i in nb[j]
            assert len(geometry.shared_edge(i, j)) == 2


def test_unknown_face_is_a_clear_error():
    with pytest.raises(ValueError, match="faces are numbered 0 to 19"):
        geometry.check_face(20)
    with pytest.raises(ValueError, match="not neighbours"):
        geometry.shared_edge(4, 9 if 9 not in geometry.face_neighbours()[4] else 0)


def test_normals_point_outward_and_are_unit():
    x = geometry.shell_nodes(0.2)
    n = geometry.face_normals(x)
    centroids = x[geometry.faces()].mean(axis=1)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", n, centroids) > 0)
    # Takeoff faces: with face 4 on the ground the propellers (body +z) point up, i.e. n4 ~ -z.
    assert n[4][2] < -0.5 and n[9][2] < -0.5


def test_member_lengths_and_self_stress_ratio():
    x = geometry.shell_nodes(1.0)
    rods = np.linalg.norm(x[geometry.RODS[:, 1]] - x[geometry.RODS[:, 0]], axis=1)
    strings = np.linalg.norm(x[geometry.STRINGS[:, 1]] - x[geometry.STRINGS[:, 0]], axis=1)
    assert np.allclose(rods, 1.0) and np.allclose(strings, np.sqrt(6) / 4)
    rod_f, str_f = geometry.self_stress(x)
    assert np.allclose(str_f, 1.0) and np.allclose(rod_f, np.sqrt(6))


def test_quad_rods_lie_in_body_xy_plane():
    x = geometry.shell_nodes(1.0)
    for k in geometry.QUAD_RODS:
        a, b = geometry.RODS[k]
        assert x[a][2] == 0 and x[b][2] == 0
