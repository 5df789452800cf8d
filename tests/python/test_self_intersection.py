"""check_mesh's self_intersections and scanquad.self_intersections: the key is there, hand-made
intersections are counted, and a vertex of a real meshed scan pushed through the surface is caught."""

import numpy as np
import pytest

from sq_helpers import BUNNY, read_binary_ply_xyz

import scanquad

CUBE_V = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], dtype=np.float64)
CUBE_Q = np.array([[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]], dtype=np.int32)


def with_blade(v, q, blade):
    """The mesh plus one quad over 4 new vertices."""
    return np.concatenate([v, blade]), np.concatenate([q, len(v) + np.arange(4, dtype=np.int32)[None, :]])


def test_check_mesh_reports_self_intersections():
    r = scanquad.check_mesh(CUBE_V, CUBE_Q)
    assert r["self_intersections"] == 0
    assert scanquad.check_mesh(CUBE_V, CUBE_Q, self_intersections=False)["self_intersections"] is None
    # An upright square through the middle of the top face z = 1 (face 1).
    v, q = with_blade(CUBE_V, CUBE_Q, [[0.4, 0.5, 0.8], [0.6, 0.5, 0.8], [0.6, 0.5, 1.2], [0.4, 0.5, 1.2]])
    assert scanquad.check_mesh(v, q)["self_intersections"] == 1
    count, pairs = scanquad.self_intersections(v, q, pairs=True)
    assert count == 1 and pairs.tolist() == [[1, 6]] and pairs.dtype == np.int32


def test_self_intersections_takes_triangles_quads_and_polygons():
    v, q = with_blade(CUBE_V, CUBE_Q, [[0.4, 0.5, 0.8], [0.6, 0.5, 0.8], [0.6, 0.5, 1.2], [0.4, 0.5, 1.2]])
    assert scanquad.self_intersections(v, q.tolist()) == 1
    assert scanquad.self_intersections(v, q.ravel(), sizes=np.full(len(q), 4)) == 1
    # Triangles: the top face's two (along its 0-2 diagonal) against the blade's.
    tris = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    count, pairs = scanquad.self_intersections(v, tris, pairs=True, threads=2)
    assert count == len(pairs) >= 1
    assert all(6 in (a % 7, b % 7) and 1 in (a % 7, b % 7) for a, b in pairs.tolist())
    # Mixed: the cube's quads, a triangle for the blade, and a pentagon far away.
    corners = np.concatenate([q[:6].ravel(), [8, 9, 10], [0, 0, 0, 0, 0]])
    sizes = np.array([4] * 6 + [3, 5])
    assert scanquad.self_intersections(v, corners, sizes=sizes) == 1
    assert scanquad.self_intersections(v, np.zeros((0, 4), dtype=np.int32)) == 0
    with pytest.raises(ValueError, match="only 12 vertices"):
        scanquad.self_intersections(v, q + 4)
    with pytest.raises(ValueError, match="F by 3 or F by 4"):
        scanquad.self_intersections(v, q[:, :2])
    with pytest.raises(ValueError, match="sizes add up"):
        scanquad.self_intersections(v, corners, sizes=sizes[:-1])


def test_a_vertex_pushed_through_a_meshed_scan_is_caught():
    points = read_binary_ply_xyz(BUNNY).astype(np.float64)
    m = scanquad.quad_mesh(points, target_faces=2000)
    before_count, before = scanquad.self_intersections(m.vertices, m.quads, pairs=True)
    # The vertex furthest along +x, moved straight through the body and out the far side.
    v = int(np.argmax(m.vertices[:, 0]))
    moved = m.vertices.copy()
    moved[v, 0] = m.vertices[:, 0].min() - 0.1 * np.ptp(m.vertices[:, 0])
    check = scanquad.check_mesh(moved, m.quads)
    after_count, after = scanquad.self_intersections(moved, m.quads, pairs=True)
    assert check["self_intersections"] == after_count > before_count
    star = set(np.flatnonzero((m.quads == v).any(axis=1)).tolist())
    old = {tuple(p) for p in before.tolist()}
    new = {tuple(p) for p in after.tolist()}
    # The pairs away from the moved vertex's faces are the same; every new one holds one of them.
    assert {p for p in old if not set(p) & star} == {p for p in new if not set(p) & star}
    added = new - old
    assert added and all(len(set(p) & star) == 1 for p in added)
    # And each of them is the pair that one face's own query names.
    for f, g in sorted(added)[:5]:
        _, alone = scanquad.self_intersections(moved, m.quads[[f, g]], pairs=True)
        assert alone.tolist() == [[0, 1]]
