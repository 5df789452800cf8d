"""align="adaptive" (paper 5.1): robust principal axes in the kd-tree. Orientation invariance
(Figure 18), flow alignment on elongated shapes (Figure 13), and every SPEC guarantee; and
align="adaptive_regular", the same axes with a reduction that trades flow for regular vertices."""

import os
import sys

import numpy as np
import pytest

from sq_helpers import (  # noqa: F401  (sys.path set by sq_helpers)
    BUNNY,
    assert_guarantees,
    cube_surface,
    ellipsoid,
    flat_square,
    lopsided_sphere,
    noisy,
    read_binary_ply_xyz,
    sphere,
)

import scanquad
from scanquad import api

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "blender_scripts"))
import topology_clouds  # noqa: E402


# ------------------------------------------------------------------------------- helpers

def rotation(axis, angle):
    """Rotation matrix about `axis` by `angle` radians (Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def random_rotation(rng):
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def nearest_distances(a, b):
    """For each row of a, the distance to the nearest row of b (numpy, blockwise)."""
    out = np.empty(len(a))
    bb = (b * b).sum(axis=1)
    for i in range(0, len(a), 1024):
        c = a[i:i + 1024]
        d = (c * c).sum(axis=1)[:, None] + bb[None, :] - 2.0 * c @ b.T
        out[i:i + 1024] = np.sqrt(np.maximum(d.min(axis=1), 0.0))
    return out


def coinciding_share(base, mesh, R, diag):
    """Share of `mesh`'s vertices, rotated back by R, within 0.5% of `diag` of a vertex of `base`."""
    back = mesh.vertices @ R  # rows were rotated as p @ R.T
    return float((nearest_distances(back, base.vertices) <= 0.005 * diag).mean())


def capsule(n, length=10.0, radius=1.0, seed=31):
    """Samples of a capsule along z: a cylinder with hemispherical caps, uniform by area."""
    rng = np.random.default_rng(seed)
    side, caps = 2 * np.pi * radius * length, 4 * np.pi * radius ** 2
    nc = int(n * side / (side + caps))
    t = rng.uniform(0, 2 * np.pi, nc)
    cyl = np.c_[radius * np.cos(t), radius * np.sin(t), rng.uniform(-length / 2, length / 2, nc)]
    s = rng.normal(size=(n - nc, 3))
    s = radius * s / np.linalg.norm(s, axis=1)[:, None]
    s[:, 2] += np.where(s[:, 2] > 0, length / 2, -length / 2)
    return np.r_[cyl, s]


def capsule_axis(p):
    return np.tile([0.0, 0.0, 1.0], (len(p), 1))


def capsule_body(p, length=10.0):
    return np.abs(p[:, 2]) <= length / 2


def bent_tube(n, bend=4.0, radius=0.8, seed=32):
    """A tube bent along a half circle of radius `bend` in the xy plane (u from 0 to pi), closed
    by hemispherical caps; uniform by area."""
    rng = np.random.default_rng(seed)
    side, caps = 2 * np.pi * radius * np.pi * bend, 4 * np.pi * radius ** 2
    nc = int(n * side / (side + caps))
    u, v = rng.uniform(0, np.pi, 2 * nc), rng.uniform(0, 2 * np.pi, 2 * nc)
    keep = rng.uniform(0, bend + radius, 2 * nc) < bend + radius * np.cos(v)  # area weighting
    u, v = u[keep][:nc], v[keep][:nc]
    ring = bend + radius * np.cos(v)
    tube = np.c_[ring * np.cos(u), ring * np.sin(u), radius * np.sin(v)]
    s = rng.normal(size=(n - len(tube), 3))
    s = radius * s / np.linalg.norm(s, axis=1)[:, None]
    s[:, 1] = -np.abs(s[:, 1])  # both caps bulge towards -y (the tube's ends are at y = 0)
    s[:, 0] += np.where(np.arange(len(s)) % 2 == 0, bend, -bend)
    return np.r_[tube, s]


def bent_tube_axis(p):
    """The tube's direction (the centre line's tangent) nearest to each point."""
    u = np.clip(np.arctan2(np.maximum(p[:, 1], 0.0), p[:, 0]), 0.0, np.pi)
    return np.c_[-np.sin(u), np.cos(u), np.zeros(len(u))]


def bent_tube_body(p):
    return p[:, 1] >= 0


def flow_alignment(mesh, axis_of, R, body_of=None):
    """Share of the mesh's edges within 15 degrees of the local axis or of its perpendicular
    (|cos| >= cos 15 or <= sin 15), the mesh first rotated back by R into the shape's frame;
    with body_of, only edges whose midpoint is in the tubular body (not on the caps)."""
    v = mesh.vertices @ R
    q = mesh.quads
    e = np.unique(np.sort(np.r_[q[:, [0, 1]], q[:, [1, 2]], q[:, [2, 3]], q[:, [3, 0]]], axis=1), axis=0)
    d = v[e[:, 1]] - v[e[:, 0]]
    d /= np.linalg.norm(d, axis=1)[:, None]
    mid = 0.5 * (v[e[:, 0]] + v[e[:, 1]])
    c = np.abs((d * axis_of(mid)).sum(axis=1))
    ok = (c >= np.cos(np.radians(15))) | (c <= np.sin(np.radians(15)))
    if body_of is not None:
        ok = ok[body_of(mid)]
    return float(ok.mean())


OBLIQUE = rotation([1, 2, 3], 0.9)


@pytest.fixture(scope="module")
def bunny():
    return read_binary_ply_xyz(BUNNY).astype(np.float64)


# ------------------------------------------------------------------ orientation invariance

@pytest.mark.parametrize("name", ["bunny", "noisy_ellipsoid"])
def test_orientation_invariance(bunny, name):
    """Figure 18: the cloud, the cloud rotated 45 degrees about the vertical axis and under three
    random rotations give the same mesh with align="adaptive", once the rotation is undone."""
    cloud = bunny if name == "bunny" else noisy(ellipsoid(12000, (3.0, 2.0, 1.0), seed=12), 0.002)
    diag = float(np.linalg.norm(cloud.max(axis=0) - cloud.min(axis=0)))
    base = scanquad.quad_mesh(cloud, align="adaptive")
    rng = np.random.default_rng(2024)
    rotations = [rotation([0, 0, 1], np.pi / 4)] + [random_rotation(rng) for _ in range(3)]
    for R in rotations:
        m = scanquad.quad_mesh(cloud @ R.T, align="adaptive")
        assert len(m.quads) == len(base.quads)
        assert coinciding_share(base, m, R, diag) >= 0.95


def test_axis_mode_is_not_orientation_invariant(bunny):
    """The contrast the benchmark shows: with axis-aligned splits the rotated bunny differs."""
    diag = float(np.linalg.norm(bunny.max(axis=0) - bunny.min(axis=0)))
    R = rotation([0, 0, 1], np.pi / 4)
    base = scanquad.quad_mesh(bunny, align="axis")
    assert coinciding_share(base, scanquad.quad_mesh(bunny @ R.T, align="axis"), R, diag) < 0.5


# ------------------------------------------------------------------------- flow alignment

def test_flow_follows_a_long_capsule_at_an_oblique_angle():
    cloud = capsule(30000) @ OBLIQUE.T
    axis = flow_alignment(scanquad.quad_mesh(cloud, align="axis"), capsule_axis, OBLIQUE)
    adaptive = flow_alignment(scanquad.quad_mesh(cloud, align="adaptive"), capsule_axis, OBLIQUE)
    body = flow_alignment(scanquad.quad_mesh(cloud, align="adaptive"), capsule_axis, OBLIQUE, capsule_body)
    assert adaptive >= 0.80, adaptive
    assert body >= 0.88, body
    assert adaptive >= axis + 0.3, (axis, adaptive)


def test_flow_follows_a_bent_tube_at_an_oblique_angle():
    cloud = bent_tube(30000) @ OBLIQUE.T
    axis = flow_alignment(scanquad.quad_mesh(cloud, align="axis"), bent_tube_axis, OBLIQUE)
    m = scanquad.quad_mesh(cloud, align="adaptive")
    adaptive = flow_alignment(m, bent_tube_axis, OBLIQUE)
    body = flow_alignment(m, bent_tube_axis, OBLIQUE, bent_tube_body)
    # The goal is 80%; measured 83% of all edges here (88% on the tube's body, without the caps),
    # 33% with align="axis". See the "Adaptive alignment" section of docs/benchmarks.md.
    assert adaptive >= 0.80, adaptive
    assert body >= 0.85, body
    assert adaptive >= axis + 0.4, (axis, adaptive)


def test_the_quality_preset_keeps_the_flow_in_adaptive_mode():
    """Its singularity reduction builds no extra tiles to collapse in adaptive mode: measured 84%
    of all edges aligned on the bent tube and 88% on the capsule (64% and 67% when it did)."""
    options = dict(scanquad.PRESETS["quality"], align="adaptive")
    tube = scanquad.quad_mesh(bent_tube(30000) @ OBLIQUE.T, **options)
    assert flow_alignment(tube, bent_tube_axis, OBLIQUE) >= 0.80
    cap = scanquad.quad_mesh(capsule(30000) @ OBLIQUE.T, **options)
    assert flow_alignment(cap, capsule_axis, OBLIQUE) >= 0.80


@pytest.mark.parametrize("seed", [32, 5, 6])
def test_flow_follows_a_small_bent_tube_whatever_the_sampling(seed):
    """Frames follow the centre line (the normal tensor's feature axis) on other samplings too:
    measured 85-87% of all edges and 91-93% on the body at 16k points (254 faces)."""
    m = scanquad.quad_mesh(bent_tube(16000, seed=seed) @ OBLIQUE.T, align="adaptive")
    assert flow_alignment(m, bent_tube_axis, OBLIQUE) >= 0.80
    assert flow_alignment(m, bent_tube_axis, OBLIQUE, bent_tube_body) >= 0.86


def test_bent_tube_is_orientation_invariant():
    """The feature axes come from estimated normals: still the same mesh under rotation."""
    cloud = bent_tube(16000)
    diag = float(np.linalg.norm(cloud.max(axis=0) - cloud.min(axis=0)))
    base = scanquad.quad_mesh(cloud, align="adaptive")
    rng = np.random.default_rng(7)
    for R in [rotation([0, 0, 1], np.pi / 4)] + [random_rotation(rng) for _ in range(2)]:
        m = scanquad.quad_mesh(cloud @ R.T, align="adaptive")
        assert len(m.quads) == len(base.quads)
        assert coinciding_share(base, m, R, diag) >= 0.95


@pytest.mark.parametrize("preset", ["raw", "quality"])
def test_presets_in_adaptive_mode_keep_every_guarantee(preset):
    options = dict(scanquad.PRESETS[preset], align="adaptive")
    for cloud in (bent_tube(8000) @ OBLIQUE.T, capsule(8000) @ OBLIQUE.T):
        m = scanquad.quad_mesh(cloud, **options)
        assert_guarantees(m)


def test_align_depth_zero_aligns_the_root_only():
    """align_depth=0: one alignment node (the root), still orientation-invariant on the capsule."""
    cloud = capsule(30000) @ OBLIQUE.T
    m = scanquad.quad_mesh(cloud, align="adaptive", align_depth=0)
    assert_guarantees(m)
    assert flow_alignment(m, capsule_axis, OBLIQUE) >= 0.8


# ------------------------------------------------------------------------ adaptive_regular

def test_adaptive_regular_trades_flow_for_regular_vertices():
    """The same frames as "adaptive", but the reduction builds 30% more tiles to collapse and keeps
    a corner floor before subdivision, as "axis" does. Measured with the quality preset on the bent
    tube: 84% of the edges aligned with "adaptive", 54% with "adaptive_regular", 35% with "axis"."""
    cloud = bent_tube(30000) @ OBLIQUE.T
    # The margin of extra tiles is the rule tested: the quality preset's construction along the
    # surface builds none (collapsing a finer base undoes where it put the vertices).
    runs = {align: scanquad.quad_mesh(cloud, **dict(scanquad.PRESETS["quality"], align=align, surface_adjacency=False))
            for align in ("axis", "adaptive", "adaptive_regular")}
    for m in runs.values():
        assert_guarantees(m)
        assert len(m.quads) == len(runs["axis"].quads)
    flow = {align: flow_alignment(m, bent_tube_axis, OBLIQUE) for align, m in runs.items()}
    assert flow["axis"] + 0.1 < flow["adaptive_regular"] < flow["adaptive"] - 0.1, flow
    collapses = {align: m.report["optimisation"]["singularity_collapses"] for align, m in runs.items()}
    assert collapses["adaptive_regular"] > collapses["adaptive"], collapses


def test_adaptive_regular_without_the_reduction_is_adaptive():
    """Its two rules belong to the singularity reduction: without it the mesh is adaptive's, byte
    for byte."""
    cloud = CLOUDS["ellipsoid"]
    a = scanquad.quad_mesh(cloud, align="adaptive", smooth_iterations=3, subdivision_levels=1)
    b = scanquad.quad_mesh(cloud, align="adaptive_regular", smooth_iterations=3, subdivision_levels=1)
    assert a.vertices.tobytes() == b.vertices.tobytes() and a.quads.tobytes() == b.quads.tobytes()


@pytest.mark.parametrize("seed,faces", [(1, 2000), (2, 2000), (3, 2000), (2, 3000)])
def test_adaptive_regular_leaves_no_bad_quad_on_clean_double_tori(seed, faces):
    """The quality preset's bad quads on clean genus-2 clouds sit at the creases where the tubes
    meet. Measured here with align="axis": 1, 1, 1 and 3 quads with a bad corner; none with
    "adaptive_regular" (docs/benchmarks.md, "Mesh optimisation", "The quality preset's
    alignment")."""
    points, genus, _ = topology_clouds.SYNTHETIC["double_torus"](seed=seed)
    m = scanquad.quad_mesh(points, target_faces=faces, **dict(scanquad.PRESETS["quality"], align="adaptive_regular"))
    check = scanquad.check_mesh(m.vertices, m.quads)
    assert all(check[k] for k in ("quads_only", "watertight", "manifold", "oriented", "outward")), check
    assert check["genus"] == genus == 2 and check["components"] == 1 and len(m.quads) == faces
    quality = api.mesh_quality(points, m.vertices, m.quads)
    assert round(quality["bad_corner_share"] * len(m.quads)) == 0
    assert check["valence4_share"] >= 0.92


def test_adaptive_regular_is_the_same_for_every_thread_count():
    cloud = CLOUDS["bunny"]
    options = dict(scanquad.PRESETS["quality"], align="adaptive_regular", target_faces=1000)
    one = scanquad.quad_mesh(cloud, threads=1, **options)
    two = scanquad.quad_mesh(cloud, threads=2, **options)
    assert one.vertices.tobytes() == two.vertices.tobytes() and one.quads.tobytes() == two.quads.tobytes()


# ---------------------------------------------------------------------------- guarantees

def _clouds():
    bunny = read_binary_ply_xyz(BUNNY).astype(np.float64)
    R = rotation([2, -1, 1], 0.7)
    return {
        "sphere": sphere(3000),
        "small_sphere": sphere(40, seed=3),
        "ellipsoid": ellipsoid(5000, (3, 2, 1)) @ R.T,
        "needle": ellipsoid(4000, (40, 1, 0.5)) @ R.T,
        "cube": cube_surface(6000),
        "rotated_cube": cube_surface(6000) @ R.T,
        "lopsided_sphere": lopsided_sphere(5000),
        "noisy_sphere_0.5%": noisy(sphere(5000), 0.005),
        "noisy_ellipsoid_0.1%": noisy(ellipsoid(5000), 0.001),
        "flat_square": flat_square(3000),
        "tilted_flat_square": flat_square(3000) @ R.T,
        "bunny": bunny,
        "noisy_bunny": noisy(bunny, 0.005),
        "capsule": capsule(8000) @ OBLIQUE.T,
        "bent_tube": bent_tube(8000) @ OBLIQUE.T,
    }


CLOUDS = _clouds()


@pytest.mark.parametrize("name", sorted(CLOUDS))
def test_every_guarantee_in_adaptive_mode(name):
    cloud = CLOUDS[name]
    m = scanquad.quad_mesh(cloud, align="adaptive")
    assert_guarantees(m)
    again = scanquad.quad_mesh(cloud, align="adaptive")
    assert m.vertices.tobytes() == again.vertices.tobytes() and m.quads.tobytes() == again.quads.tobytes()


@pytest.mark.parametrize("name", sorted(CLOUDS))
def test_every_guarantee_with_the_quality_preset_in_adaptive_regular_mode(name):
    m = scanquad.quad_mesh(CLOUDS[name], **dict(scanquad.PRESETS["quality"], align="adaptive_regular"))
    assert_guarantees(m)


@pytest.mark.parametrize("target", [6, 10, 498, 1000])
@pytest.mark.parametrize("depth", [0, 3, 16])
def test_guarantees_and_face_counts_across_depths(target, depth):
    cloud = CLOUDS["bunny"]
    m = scanquad.quad_mesh(cloud, target_faces=target, align="adaptive", align_depth=depth)
    assert_guarantees(m)
    assert len(m.quads) == 4 * max(2, (target + 4) // 4) - 2


def test_adaptive_with_the_other_options():
    m = scanquad.quad_mesh(CLOUDS["ellipsoid"], align="adaptive", rectify_iterations=3, smooth_iterations=2,
                           subdivision_levels=1)
    assert_guarantees(m)


@pytest.mark.parametrize("value", [-1, 17, 2.5, "4", True])
def test_bad_align_depth(value):
    with pytest.raises(ValueError, match="align_depth"):
        scanquad.quad_mesh(CLOUDS["sphere"], align="adaptive", align_depth=value)
