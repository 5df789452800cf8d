"""Mesh optimisation (issue 4): every option keeps every SPEC guarantee on many inputs; smoothing
keeps vertices near their samples and never increases their mean distance; subdivision multiplies
the faces by exactly 4^levels; presets; validation."""

import os
import sys

import numpy as np
import pytest

from sq_helpers import (  # noqa: F401  (sq_helpers puts addon/ on sys.path)
    BUNNY,
    CGAL_DATA,
    assert_guarantees,
    cube_surface,
    ellipsoid,
    flat_square,
    lopsided_sphere,
    nearest_faces,
    noisy,
    read_binary_ply_xyz,
    sphere,
)

import scanquad  # noqa: E402
from scanquad import api  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "blender_scripts"))
import topology_clouds  # noqa: E402

# The stage tests below that name a cloud, a seed and a face count were measured with the quality
# preset's options in axis mode, its alignment until it took "adaptive_regular" (docs/benchmarks.md,
# "Mesh optimisation", "The quality preset's alignment"); they keep that alignment so each still
# meets the case it was written for (the folds, doublets and bad quads it counts).
# They run on the presets' construction before it went along the surface (surface_adjacency off,
# untangle and unfold_pleats on): the construction along the surface no longer makes those cases.
BEFORE = {name: dict(scanquad.PRESETS[name], surface_adjacency=False, untangle=True, unfold_pleats=True)
          for name in ("quality", "detail")}
QUALITY_AXIS = dict(BEFORE["quality"], align="axis")


def _bunny():
    return read_binary_ply_xyz(BUNNY)


CLOUDS = {
    "sphere": lambda: sphere(6000),
    "ellipsoid": lambda: ellipsoid(6000),
    "cube": lambda: cube_surface(8000),
    "noisy sphere": lambda: noisy(sphere(6000), 0.01),
    "noisy cube": lambda: noisy(cube_surface(8000), 0.005),
    "flat square": lambda: flat_square(4000),
    "lopsided": lambda: lopsided_sphere(6000),
    "bunny": _bunny,
    "noisy bunny": lambda: noisy(_bunny(), 0.002),
    "tiny sphere": lambda: sphere(60),
}

OPTIONS = {
    "rectify": dict(rectify_iterations=3),
    "reduce": dict(reduce_singularities=True),
    "smooth": dict(smooth_iterations=5),
    "subdiv1": dict(subdivision_levels=1),
    "subdiv2 unprojected": dict(subdivision_levels=2, project_subdivision=False),
    # The preset with the default topology: "auto" (another issue's) may give genus > 0 on purpose.
    "quality": dict(scanquad.PRESETS["quality"], topology="sphere"),
    "detail": dict(scanquad.PRESETS["detail"], topology="sphere"),
    "everything": dict(rectify_iterations=2, reduce_singularities=True, smooth_iterations=3, subdivision_levels=1),
    "untangle": dict(reduce_singularities=True, untangle=True, smooth_iterations=3),
    "untangle subdiv1": dict(reduce_singularities=True, untangle=True, subdivision_levels=1),
    "repair corners": dict(reduce_singularities=True, repair_corners=True),
    "repair corners subdiv1": dict(reduce_singularities=True, subdivision_levels=1, repair_corners=True),
    "unfold pleats": dict(reduce_singularities=True, untangle=True, smooth_iterations=3, unfold_pleats=True),
    "unfold pleats subdiv1": dict(reduce_singularities=True, untangle=True, subdivision_levels=1, repair_corners=True,
                                  unfold_pleats=True),
    "reconnect": dict(reconnect_bad_quads=True),
    "reconnect subdiv1": dict(reduce_singularities=True, subdivision_levels=1, repair_corners=True,
                              reconnect_bad_quads=True),
}


@pytest.fixture(scope="module")
def clouds():
    return {name: make() for name, make in CLOUDS.items()}


@pytest.mark.parametrize("option", sorted(OPTIONS))
@pytest.mark.parametrize("cloud", sorted(CLOUDS))
def test_every_option_keeps_every_guarantee(clouds, cloud, option):
    pts = clouds[cloud]
    faces = 200 if len(pts) > 1000 else 10
    m = scanquad.quad_mesh(pts, target_faces=faces, **OPTIONS[option])
    assert_guarantees(m)
    again = scanquad.quad_mesh(pts, target_faces=faces, **OPTIONS[option])
    assert np.array_equal(m.quads, again.quads) and np.array_equal(m.vertices, again.vertices)


@pytest.mark.parametrize("levels", [1, 2, 3])
@pytest.mark.parametrize("project", [True, False])
def test_subdivision_multiplies_faces_by_four_per_level(clouds, levels, project):
    pts = clouds["bunny"]
    base = scanquad.quad_mesh(pts, leaf_size=200, reduce_singularities=True)
    m = scanquad.quad_mesh(pts, leaf_size=200, reduce_singularities=True, subdivision_levels=levels,
                           project_subdivision=project)
    assert len(m.quads) == len(base.quads) * 4 ** levels
    assert_guarantees(m)


def test_target_faces_counts_the_subdivided_faces(clouds):
    m = scanquad.quad_mesh(clouds["sphere"], target_faces=1600, subdivision_levels=2)
    assert len(m.quads) == 16 * nearest_faces(100)  # the base aims at 1600 / 16 faces


def test_projection_brings_subdivided_vertices_back_to_the_scan(clouds):
    pts = clouds["sphere"]
    plain = scanquad.quad_mesh(pts, target_faces=400, subdivision_levels=2, project_subdivision=False)
    projected = scanquad.quad_mesh(pts, target_faces=400, subdivision_levels=2)
    err = lambda m: np.abs(np.linalg.norm(m.vertices, axis=1) - 1.0).mean()  # noqa: E731
    assert err(projected) < 0.5 * err(plain)
    assert (api.mesh_quality(pts, projected.vertices, projected.quads)["mean_distance"]
            < api.mesh_quality(pts, plain.vertices, plain.quads)["mean_distance"])


@pytest.mark.parametrize("cloud", ["sphere", "noisy sphere", "cube", "bunny", "noisy bunny", "ellipsoid"])
def test_smoothing_keeps_vertices_near_their_samples_and_never_increases_the_distance(clouds, cloud):
    pts = clouds[cloud]
    raw = scanquad.quad_mesh(pts, target_faces=300)
    smooth = scanquad.quad_mesh(pts, target_faces=300, smooth_iterations=10)
    assert np.array_equal(raw.quads, smooth.quads)  # topology unchanged
    q_raw = api.mesh_quality(pts, raw.vertices, raw.quads)
    q_smooth = api.mesh_quality(pts, smooth.vertices, smooth.quads)
    assert q_smooth["mean_distance"] <= q_raw["mean_distance"] * (1 + 1e-9)
    assert q_smooth["bad_corner_share"] <= q_raw["bad_corner_share"]
    # Within the samples' neighbourhood (each vertex stays inside its leaf's box, about one edge
    # across; tested exactly in tests/cpp/smoothing_test.cpp): each vertex moves by less than 1.5
    # mean edge lengths, and its nearest sample is closer than half a mean edge length.
    e = smooth.vertices[smooth.quads] - np.roll(smooth.vertices[smooth.quads], 1, axis=1)
    edge = float(np.linalg.norm(e, axis=2).mean())
    assert np.linalg.norm(smooth.vertices - raw.vertices, axis=1).max() < 1.5 * edge
    for v in smooth.vertices[:: max(1, len(smooth.vertices) // 200)]:
        assert np.linalg.norm(pts - v, axis=1).min() < 0.5 * edge


def test_singularity_reduction_raises_the_valence_4_share(clouds):
    for name in ("sphere", "bunny", "cube"):
        pts = clouds[name]
        raw = scanquad.quad_mesh(pts, target_faces=400)
        reduced = scanquad.quad_mesh(pts, target_faces=400, reduce_singularities=True)
        r0 = scanquad.check_mesh(raw.vertices, raw.quads)
        r1 = scanquad.check_mesh(reduced.vertices, reduced.quads)
        assert r1["valence4_share"] > r0["valence4_share"], name
        assert (api.mesh_quality(pts, reduced.vertices, reduced.quads)["valence_deviation"]
                < api.mesh_quality(pts, raw.vertices, raw.quads)["valence_deviation"])
        opt = reduced.report["optimisation"]
        assert opt["singularity_rotations"] + opt["singularity_collapses"] + opt["singularity_doublets"] > 0
        assert len(reduced.quads) == 400  # built finer and collapsed back to exactly the target


@pytest.mark.parametrize("cloud", ["sphere", "bunny", "noisy cube", "lopsided", "flat square"])
@pytest.mark.parametrize("target", [6, 7, 21, 33, 250, 401, 1000])
def test_singularity_reduction_meets_target_faces_exactly(clouds, cloud, target):
    pts = clouds[cloud]
    raw = scanquad.quad_mesh(pts, target_faces=target)
    m = scanquad.quad_mesh(pts, target_faces=target, reduce_singularities=True)
    assert_guarantees(m)
    # From 8 tiles (30 faces) up the tree is built finer and collapsed back to exactly the target;
    # below, collapses only remove faces where they help.
    assert len(m.quads) == target if len(raw.quads) >= 30 else len(m.quads) <= len(raw.quads)
    # With subdivision the base gets the nearest whole count: final = 4 * round(target / 4).
    s = scanquad.quad_mesh(pts, target_faces=target, reduce_singularities=True, subdivision_levels=1)
    assert_guarantees(s)
    if round(target / 4) >= 30:
        assert len(s.quads) == 4 * round(target / 4)


def test_quality_preset_makes_most_bunny_vertices_regular(clouds):
    # Before a subdivision the reduction may leave poor base corners (the refinement repairs
    # most): 92.3% of the vertices had valence 4 with no new bad base corner allowed, 95.0% then.
    # Since the reduction may not add self-intersections and the base is built along the surface,
    # 91.1% at 2000 faces (93.1% at 8000), with 36 intersecting face pairs where there were 58.
    pts = clouds["bunny"]
    m = scanquad.quad_mesh(pts, target_faces=2000, **dict(scanquad.PRESETS["quality"], topology="sphere"))
    assert_guarantees(m)
    assert len(m.quads) == 2000
    assert scanquad.check_mesh(m.vertices, m.quads)["valence4_share"] >= 0.91
    assert api.mesh_quality(pts, m.vertices, m.quads)["bad_corner_share"] < 0.02


def test_large_cloud_with_the_quality_preset():
    pts = noisy(sphere(200_000, seed=11), 0.002)
    m = scanquad.quad_mesh(pts, target_faces=20_000, **dict(scanquad.PRESETS["quality"], topology="sphere"))
    assert_guarantees(m)


def test_untangle_leaves_fewer_bad_corners_on_a_torus_with_the_quality_preset():
    # Measured at 3000 faces: 13 quads with a bad corner without it, 7 with it; mean distance lower.
    # (Without the corner repair and the reconnection, which would mend most of the rest.)
    pts, genus, _ = topology_clouds.torus()
    runs = {}
    for flag in (False, True):
        m = scanquad.quad_mesh(pts, target_faces=3000,
                               **dict(QUALITY_AXIS, untangle=flag, repair_corners=False, reconnect_bad_quads=False))
        c = scanquad.check_mesh(m.vertices, m.quads)
        assert all(c[k] for k in ("quads_only", "watertight", "manifold", "oriented", "outward")), c
        assert c["genus"] == genus and c["components"] == 1 and len(m.quads) == 3000, c
        runs[flag] = api.mesh_quality(pts, m.vertices, m.quads)
    assert runs[True]["bad_corner_share"] < runs[False]["bad_corner_share"]
    assert runs[True]["mean_distance"] <= runs[False]["mean_distance"]


def test_presets():
    assert {"raw", "quality", "detail"} <= set(scanquad.PRESETS)
    assert scanquad.PRESETS["raw"]["reduce_singularities"] is False
    assert scanquad.PRESETS["quality"]["reduce_singularities"] is True
    assert scanquad.PRESETS["quality"]["smooth_iterations"] > 0
    assert scanquad.PRESETS["quality"]["subdivision_levels"] == 1
    assert scanquad.PRESETS["detail"]["subdivision_levels"] == 0
    # The construction along the surface leaves no fold for untangle and unfold_pleats to open
    # (docs/benchmarks.md, "Fidelity against the peers": either on or off, the same figures).
    for name in ("quality", "detail"):
        assert scanquad.PRESETS[name]["surface_adjacency"] is True
        assert scanquad.PRESETS[name]["untangle"] is False
        assert scanquad.PRESETS[name]["unfold_pleats"] is False
    assert scanquad.PRESETS["raw"]["surface_adjacency"] is False
    assert scanquad.PRESETS["raw"]["untangle"] is False
    assert scanquad.PRESETS["quality"]["repair_corners"] is True
    assert scanquad.PRESETS["detail"]["repair_corners"] is True
    assert scanquad.PRESETS["raw"]["repair_corners"] is False
    pts = sphere(3000)
    raw = scanquad.quad_mesh(pts, target_faces=100, **scanquad.PRESETS["raw"])
    plain = scanquad.quad_mesh(pts, target_faces=100)
    assert np.array_equal(raw.quads, plain.quads)


@pytest.mark.parametrize("kwargs,match", [
    (dict(smooth_iterations=-1), "smooth_iterations"),
    (dict(subdivision_levels=4), "subdivision_levels"),
    (dict(subdivision_levels=-1), "subdivision_levels"),
    (dict(reduce_singularities="yes"), "reduce_singularities"),
    (dict(project_subdivision=1), "project_subdivision"),
    (dict(untangle="no"), "untangle"),
    (dict(repair_corners=1), "repair_corners"),
    (dict(unfold_pleats="on"), "unfold_pleats"),
])
def test_bad_options_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        scanquad.quad_mesh(sphere(500), **kwargs)


def test_mesh_quality_figures():
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    q = np.array([[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [0, 4, 7, 3], [1, 2, 6, 5]], np.int32)
    pts = np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 1.5]])
    r = api.mesh_quality(pts, v, q)
    assert r["bad_corner_share"] == 0 and r["reflex_share"] == 0
    assert r["valence_deviation"] == 8
    assert r["mean_distance"] == pytest.approx(0.25) and r["max_distance"] == pytest.approx(0.5)


def test_mesh_quality_counts_folds_against_the_samples():
    pts = sphere(6000)
    m = scanquad.quad_mesh(pts, target_faces=600, **scanquad.PRESETS["quality"])
    clean = api.mesh_quality(pts, m.vertices, m.quads, folds=True)
    assert clean["folded_share"] == 0 and clean["bad_at_fold_share"] == 0
    assert "folded_share" not in api.mesh_quality(pts, m.vertices, m.quads)  # only when asked
    # A regular vertex pushed past the opposite corner of one of its quads folds that quad over.
    valence = np.bincount(m.quads.ravel())
    f = next(i for i, q in enumerate(m.quads) if valence[q[0]] == 4)
    p, o = m.quads[f][0], m.quads[f][2]
    v = m.vertices.copy()
    v[p] = v[o] + 0.5 * (v[o] - v[p])
    folded = api.mesh_quality(pts, v, m.quads, folds=True)
    n = len(m.quads)
    assert 1 <= round(folded["folded_share"] * n) <= 4
    assert 1 <= round(folded["bad_at_fold_share"] * n) <= round(folded["bad_corner_share"] * n)


def test_untangle_reports_and_keeps_the_faces():
    pts = _bunny()
    plain = scanquad.quad_mesh(pts, target_faces=2000, reduce_singularities=True)
    m = scanquad.quad_mesh(pts, target_faces=2000, reduce_singularities=True, untangle=True)
    assert_guarantees(m)
    opt = m.report["optimisation"]
    assert opt["folded_faces"] > 0 and 0 < opt["untangled_regions"] <= opt["folded_faces"]
    assert plain.report["optimisation"]["untangled_regions"] == 0
    # Only vertex positions change: the same quads, the same face count.
    assert np.array_equal(m.quads, plain.quads)


def _meshed_torus(seed, faces, preset="quality"):
    """A clean torus cloud meshed with a preset in axis mode (see QUALITY_AXIS), checked against
    the SPEC guarantees."""
    pts = topology_clouds.SYNTHETIC["torus"](seed=seed)[0]
    m = scanquad.quad_mesh(pts, target_faces=faces, **dict(BEFORE[preset], align="axis"))
    c = scanquad.check_mesh(m.vertices, m.quads)
    assert all(c[k] for k in ("quads_only", "watertight", "manifold", "oriented", "outward")), c
    assert c["genus"] == 1 and len(m.quads) == faces
    return pts, m


def test_untangle_keeps_partial_unfoldings():
    # Measured on this torus with the quality preset: when only complete unfoldings were kept, 39
    # quads stayed folded (against the samples' orientation) and 11 had a bad corner; none and 1 now.
    pts, m = _meshed_torus(1, 4000)
    q = api.mesh_quality(pts, m.vertices, m.quads, folds=True)
    assert round(q["folded_share"] * 4000) <= 5 and round(q["bad_corner_share"] * 4000) <= 3
    opt = m.report["optimisation"]
    assert 0 < opt["untangled_regions"] <= opt["folded_faces"]


@pytest.mark.parametrize("preset,seed,faces", [
    ("quality", 3, 2000),  # measured before the retiling: one vertex of valence 2, one bad quad
    ("detail", 4, 4000),   # three and three
])
def test_the_reduction_leaves_no_vertex_of_valence_two(preset, seed, faces):
    # A valence-2 vertex always leaves a flat or reflex corner; where its neighbours have valence 3
    # the reduction retiles the disc around it and keeps the face count.
    pts, m = _meshed_torus(seed, faces, preset)
    valence = np.bincount(m.quads.ravel(), minlength=len(m.vertices))
    assert valence.min() >= 3
    assert m.report["optimisation"]["singularity_doublets"] >= 1
    q = api.mesh_quality(pts, m.vertices, m.quads)
    assert round(q["bad_corner_share"] * faces) == 0
    # The retiling and the collapses after it are deterministic, whatever the thread count.
    for threads in (1, 2):
        again = scanquad.quad_mesh(pts, target_faces=faces, threads=threads,
                                   **dict(BEFORE[preset], align="axis"))
        assert np.array_equal(m.quads, again.quads) and np.array_equal(m.vertices, again.vertices)


@pytest.mark.parametrize("name,seed,faces", [
    ("bunny", 0, 2000),          # measured: 6 bad quads without the repair, 1 with it
    ("double_torus", 2, 3000),   # 24 and 3 (all at a fold)
    ("torus", 4, 3000),          # 20 and 5
])
def test_corner_repair_mends_most_bad_quads_of_the_quality_preset(name, seed, faces):
    pts, genus = (_bunny(), 0) if name == "bunny" else topology_clouds.SYNTHETIC[name](seed=seed)[:2]
    runs = {}
    for flag in (False, True):
        # The repair alone: the pleat unfolding and the reconnection repair again where it leaves
        # bad quads (tested below).
        options = dict(QUALITY_AXIS, repair_corners=flag, unfold_pleats=False, reconnect_bad_quads=False)
        m = scanquad.quad_mesh(pts, target_faces=faces, **options)
        c = scanquad.check_mesh(m.vertices, m.quads)
        assert all(c[k] for k in ("quads_only", "watertight", "manifold", "oriented", "outward")), c
        assert c["genus"] == genus and c["components"] == 1 and len(m.quads) == faces, c
        runs[flag] = (m, api.mesh_quality(pts, m.vertices, m.quads))
    (plain, before), (repaired, after) = runs[False], runs[True]
    assert np.array_equal(plain.quads, repaired.quads)  # only positions change
    bad_before = round(before["bad_corner_share"] * faces)
    bad_after = round(after["bad_corner_share"] * faces)
    opt = repaired.report["optimisation"]
    assert opt["corners_bad_before"] == bad_before and opt["corners_bad_after"] == bad_after
    assert bad_before >= 5 and bad_after <= bad_before / 3
    # The repaired vertices stay on the scan: the mean distance moves by at most 2%.
    assert after["mean_distance"] <= 1.02 * before["mean_distance"]
    assert plain.report["optimisation"]["corners_bad_before"] == 0


@pytest.mark.parametrize("name,seed,faces,bad", [
    ("torus", 4, 3000, 5),  # the fill-up's web across the inner ring: a pleat no disk holds
    ("mug", 3, 2000, 1),
])
def test_unfold_pleats_opens_the_folds_the_untangling_leaves(name, seed, faces, bad):
    # Measured without unfold_pleats: `bad` quads with a bad corner, all at a fold; none with it
    # (the reconnection, which changes the quads, off in both).
    pts = topology_clouds.SYNTHETIC[name](seed=seed)[0]
    options = dict(QUALITY_AXIS, reconnect_bad_quads=False)
    runs = {}
    for flag in (False, True):
        m = scanquad.quad_mesh(pts, target_faces=faces, **dict(options, unfold_pleats=flag))
        c = scanquad.check_mesh(m.vertices, m.quads)
        assert all(c[k] for k in ("quads_only", "watertight", "manifold", "oriented", "outward")), c
        assert c["genus"] == 1 and c["components"] == 1 and len(m.quads) == faces, c
        runs[flag] = (m, api.mesh_quality(pts, m.vertices, m.quads, folds=True))
    (plain, before), (unfolded, after) = runs[False], runs[True]
    assert np.array_equal(plain.quads, unfolded.quads)  # only positions change
    assert round(before["bad_corner_share"] * faces) == bad and round(after["bad_corner_share"] * faces) == 0
    assert after["folded_share"] < before["folded_share"]
    opt = unfolded.report["optimisation"]
    assert opt["unfolded_regions"] >= 1 and opt["corners_bad_after"] == 0 and "unfold" in unfolded.report["seconds"]
    assert plain.report["optimisation"]["unfolded_regions"] == 0 and "unfold" not in plain.report["seconds"]
    # The relaxed folds stay on the scan (measured: mean distance +3.8% on the torus, +0.2% on the mug).
    assert after["mean_distance"] <= 1.05 * before["mean_distance"]
    # Deterministic, whatever the thread count.
    again = scanquad.quad_mesh(pts, target_faces=faces, threads=1, **options)
    assert np.array_equal(unfolded.vertices, again.vertices)


def test_unfold_pleats_on_a_real_scan_keeps_every_guarantee():
    # The bundled bunny, raw output with the untangling: measured 299 bad quads and 129 folded
    # without the unfolding, 272 and 116 with it (five regions kept, mean distance +4.5%).
    pts = _bunny()
    options = dict(scanquad.PRESETS["raw"], untangle=True)
    plain = scanquad.quad_mesh(pts, target_faces=2000, **options)
    m = scanquad.quad_mesh(pts, target_faces=2000, **dict(options, unfold_pleats=True))
    assert_guarantees(m)
    assert np.array_equal(m.quads, plain.quads)  # only positions change
    assert m.report["optimisation"]["unfolded_regions"] >= 1
    before = api.mesh_quality(pts, plain.vertices, plain.quads, folds=True)
    after = api.mesh_quality(pts, m.vertices, m.quads, folds=True)
    assert after["bad_corner_share"] < before["bad_corner_share"]
    assert after["folded_share"] <= before["folded_share"]
    assert after["mean_distance"] <= 1.05 * before["mean_distance"]
    for threads in (1, 2):  # deterministic, whatever the thread count
        again = scanquad.quad_mesh(pts, target_faces=2000, threads=threads, **dict(options, unfold_pleats=True))
        assert np.array_equal(again.vertices, m.vertices)


@pytest.mark.parametrize("name, faces, seed, bad", [("torus", 3000, 7, 2), ("double_torus", 4000, 4, 1)])
def test_unfold_pleats_opens_pleats_with_no_folded_quad_and_untangles_what_it_leaves(name, faces, seed, bad):
    # Measured with the quality preset before the unfolding's second pass and its untangling: the
    # torus kept 2 bad quads on a pleat with no folded face (they stood at 67 and 82 degrees to
    # the surface), which only the pass over steep faces opens; the double torus kept 1 bad quad
    # and 6 folded, the relaxation on the samples alone left 2 bad and 2 folded, and its result
    # with the folds untangled again has none of either. With the unfolding off (checked below)
    # they keep the same 2 and 1 bad quads. The reconnection, which would mend them too, is off.
    pts = topology_clouds.SYNTHETIC[name](seed=seed)[0]
    quality = dict(BEFORE["quality"], reconnect_bad_quads=False)
    m = scanquad.quad_mesh(pts, target_faces=faces, **quality)
    c = scanquad.check_mesh(m.vertices, m.quads)
    assert all(c[k] for k in ("quads_only", "watertight", "manifold", "oriented", "outward")), c
    assert c["genus"] == {"torus": 1, "double_torus": 2}[name] and len(m.quads) == faces, c
    opt = m.report["optimisation"]
    assert opt["unfolded_regions"] >= 1 and opt["corners_bad_after"] == 0
    q = api.mesh_quality(pts, m.vertices, m.quads)
    assert q["bad_corner_share"] == 0 and q["reflex_share"] == 0
    plain = scanquad.quad_mesh(pts, target_faces=faces, **dict(quality, unfold_pleats=False))
    assert round(api.mesh_quality(pts, plain.vertices, plain.quads)["bad_corner_share"] * faces) == bad
    assert np.array_equal(m.quads, plain.quads)  # only positions change


@pytest.mark.skipif(not os.path.exists(CGAL_DATA), reason="libcgal-demo is not installed")
def test_unfold_pleats_both_passes_on_a_real_scan_keep_every_guarantee():
    # CGAL's armadillo, detail preset, 2000 faces: both passes are kept there (measured: the
    # folds' pass, then the steep faces'; 9 bad and 74 folded quads without the unfolding, 5 and
    # 56 with it, mean distance +4.5%). The reconnection, which changes the quads, is off.
    import bench_quality
    pts = bench_quality.load_clouds(["armadillo"], None)["armadillo"]
    detail = dict(BEFORE["detail"], reconnect_bad_quads=False)
    plain = scanquad.quad_mesh(pts, target_faces=2000, **dict(detail, unfold_pleats=False))
    m = scanquad.quad_mesh(pts, target_faces=2000, **detail)
    assert_guarantees(m)
    assert len(m.quads) == 2000 and np.array_equal(m.quads, plain.quads)  # only positions change
    assert m.report["optimisation"]["unfolded_regions"] >= 2
    before = api.mesh_quality(pts, plain.vertices, plain.quads, folds=True)
    after = api.mesh_quality(pts, m.vertices, m.quads, folds=True)
    assert after["bad_corner_share"] < before["bad_corner_share"]
    assert after["folded_share"] <= before["folded_share"]
    assert after["mean_distance"] <= 1.05 * before["mean_distance"]  # both passes together
    again = scanquad.quad_mesh(pts, target_faces=2000, threads=1, **detail)
    assert np.array_equal(again.vertices, m.vertices)  # deterministic, whatever the thread count


@pytest.mark.parametrize("name, faces, seed", [
    ("torus", 2000, 4),   # a sliver next to a quad folded right over, at the inner equator
    ("mug", 2000, 0),     # a tangle on the top cap, inside the rim
    ("mug", 2000, 6),     # a tangle on the handle
    ("mug", 2000, 7),     # a quad twisted about the handle's inner side
    ("mug", 3000, 8),     # a quad at a fold on the body's side
])
def test_reconnect_mends_the_bad_quads_the_other_stages_leave_on_clean_clouds(name, faces, seed):
    # The clean clouds' runs (docs/benchmarks.md, --clean 10) that kept a bad quad with every other
    # stage of the quality preset: measured 1 each with the reconnection off, none with it.
    pts = topology_clouds.SYNTHETIC[name](seed=seed)[0]
    runs = {}
    for flag in (False, True):
        m = scanquad.quad_mesh(pts, target_faces=faces, **dict(BEFORE["quality"], reconnect_bad_quads=flag))
        c = scanquad.check_mesh(m.vertices, m.quads)
        assert all(c[k] for k in ("quads_only", "all_vertices_used", "finite", "watertight", "manifold", "oriented",
                                  "outward")), c
        assert c["genus"] == 1 and c["components"] == 1 and len(m.quads) == faces, c
        runs[flag] = (m, api.mesh_quality(pts, m.vertices, m.quads, folds=True))
    (plain, before), (m, after) = runs[False], runs[True]
    assert round(before["bad_corner_share"] * faces) == 1
    assert after["bad_corner_share"] == 0 and after["reflex_share"] == 0
    assert after["folded_share"] <= before["folded_share"]
    assert after["mean_distance"] <= 1.05 * before["mean_distance"]
    opt = m.report["optimisation"]
    assert opt["reconnected_edges"] >= 1 and opt["corners_bad_after"] == 0 and "reconnect" in m.report["seconds"]
    assert plain.report["optimisation"]["reconnected_edges"] == 0 and "reconnect" not in plain.report["seconds"]
    again = scanquad.quad_mesh(pts, target_faces=faces, threads=1, **BEFORE["quality"])
    assert np.array_equal(again.quads, m.quads) and np.array_equal(again.vertices, m.vertices)


def test_reconnect_on_a_real_scan_keeps_every_guarantee():
    # The bundled bunny, detail preset, 2000 faces: measured 9 bad quads without the reconnection,
    # 2 with it (4 rotations kept), valence 4 68.2% and 68.3%, mean distance 1.452 and 1.449
    # (thousandths of the diagonal).
    pts = _bunny()
    plain = scanquad.quad_mesh(pts, target_faces=2000, **dict(BEFORE["detail"], reconnect_bad_quads=False))
    m = scanquad.quad_mesh(pts, target_faces=2000, **BEFORE["detail"])
    assert_guarantees(m)
    assert len(m.quads) == 2000 and m.report["optimisation"]["reconnected_edges"] >= 1
    before = api.mesh_quality(pts, plain.vertices, plain.quads, folds=True)
    after = api.mesh_quality(pts, m.vertices, m.quads, folds=True)
    assert after["bad_corner_share"] <= before["bad_corner_share"] / 3
    assert after["folded_share"] <= before["folded_share"]
    assert after["mean_distance"] <= 1.05 * before["mean_distance"]
    # Each kept rotation makes up to four vertices irregular: at most 4 per rotation fewer of valence 4.
    regular = lambda mesh: scanquad.check_mesh(mesh.vertices, mesh.quads)["valence4_share"] * len(mesh.vertices)  # noqa: E731
    assert regular(m) >= regular(plain) - 4 * m.report["optimisation"]["reconnected_edges"]
    for threads in (1, 2):  # deterministic, whatever the thread count
        again = scanquad.quad_mesh(pts, target_faces=2000, threads=threads, **BEFORE["detail"])
        assert np.array_equal(again.quads, m.quads) and np.array_equal(again.vertices, m.vertices)


def test_unfold_pleats_does_not_run_without_bad_quads():
    m = scanquad.quad_mesh(topology_clouds.sphere(seed=0)[0], target_faces=3000, **scanquad.PRESETS["quality"])
    assert m.report["optimisation"]["corners_bad_after"] == 0
    assert "unfold" not in m.report["seconds"] and m.report["optimisation"]["unfolded_regions"] == 0


@pytest.mark.parametrize("name", ["sphere", "torus", "double_torus", "mug", "two_spheres", "sphere_outliers"])
def test_quality_preset_leaves_no_bad_corner_on_clean_clouds(name):
    # 3000 faces, seed 0. docs/benchmarks.md has 5 and 10 seeds of each at 2000, 3000 and 4000
    # faces: none in 90 of 90 runs and in 180 of 180 (the five runs that kept one bad quad before
    # the reconnection are in test_reconnect_mends_the_bad_quads_the_other_stages_leave_on_clean_clouds).
    pts = topology_clouds.SYNTHETIC[name](seed=0)[0]
    m = scanquad.quad_mesh(pts, target_faces=3000, **scanquad.PRESETS["quality"])
    assert api.mesh_quality(pts, m.vertices, m.quads)["bad_corner_share"] == 0
    assert api.mesh_quality(pts, m.vertices, m.quads)["reflex_share"] == 0
    # No self-intersection (issue 23), but for the mug's, which the fill-up still makes where the
    # handle meets the cup (10 pairs of faces): that one is a known defect, not an accepted result.
    count = scanquad.check_mesh(m.vertices, m.quads)["self_intersections"]
    if name == "mug" and count > 0:
        pytest.xfail("the mug's handle: %d intersecting face pairs (issue 23 open)" % count)
    assert count == 0


def test_quality_reduction_collapses_folded_quads_on_a_torus():
    # Seed 4 at 3000 faces: the fill-up webs the inner ring with wide quads, 16 of them folded, which
    # no re-embedding unfolds. Measured: the reduction removes 12 folded quads, and the untangling
    # then finds 31 (both passes) where it found 60 when the reduction ignored folds.
    pts, m = _meshed_torus(4, 3000)
    opt = m.report["optimisation"]
    assert opt["singularity_unfolded"] >= 8 and opt["singularity_collapses"] > 0
    assert opt["folded_faces"] < 60
    # The reduction alone judges folds too (it orients the samples itself): measured 20 removed.
    plain = scanquad.quad_mesh(pts, target_faces=3000, reduce_singularities=True)
    assert plain.report["optimisation"]["singularity_unfolded"] >= 10


def test_corner_repair_makes_no_spikes_on_a_needle():
    # A 1000:1:1 ellipsoid: the samples' local fit is poor across the needle. Without the tangent
    # box and the nearest-sample bound, mended vertices stood up to 3.9 off the axis (radius 1);
    # without the box of the nearest samples, 1.95 in axis mode and 3.18 with "adaptive_regular";
    # 1.44 and 1.26 with it and adaptive rectification's principal boxes (largest |y| or |z|).
    rng = np.random.default_rng(0)
    p = rng.normal(size=(4000, 3))
    p = p / np.linalg.norm(p, axis=1, keepdims=True) * [1000.0, 1.0, 1.0]
    for options in (scanquad.PRESETS["quality"], QUALITY_AXIS):
        m = scanquad.quad_mesh(p, target_faces=2000, **options)
        opt = m.report["optimisation"]
        assert opt["corners_bad_after"] < opt["corners_bad_before"]
        assert np.abs(m.vertices[:, 1:]).max() <= 1.75
