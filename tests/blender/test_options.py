"""Every option of scanquad.quad_mesh as a property of object.scanquad_mesh and of the sidebar
settings: it exists, it reaches the API with the right value, presets set it, and it changes the
result the way it should."""

import inspect
import os

import bpy
import numpy as np
import pytest

import scanquad
from conftest import QUICK, assert_closed_quads, make_cloud, mesh_arrays, select, sphere_points
from scanquad import api, operators, pointio, props, ui

CHECK_KEYS = ("watertight", "manifold", "oriented", "outward", "quads_only")
API_QUAD_MESH = api.quad_mesh  # before any test replaces it


def api_option_names():
    """The keyword options of quad_mesh, read from its signature (follows api.py); progress and
    colors are not options."""
    return {name for name, p in inspect.signature(API_QUAD_MESH).parameters.items()
            if p.default is not inspect.Parameter.empty and name not in ("progress", "colors")}


def _mesh(cloud_name="Opt", points=None, components=1, **options):
    """Run the operator on one cloud; (vertices, quads, report, check) of the result, which is
    then removed."""
    cloud = bpy.data.objects.get(cloud_name) or make_cloud(
        cloud_name, sphere_points(8000, seed=5) if points is None else points)
    select(cloud)
    assert bpy.ops.object.scanquad_mesh(**options) == {"FINISHED"}
    result = bpy.context.active_object
    check = assert_closed_quads(result, components=components)
    vertices, quads = mesh_arrays(result.data)
    report = operators.LAST_RESULTS[-1]["report"]
    bpy.data.objects.remove(result)
    return vertices, quads, report, check


CUSTOM = dict(preset="custom", **QUICK)  # the quality preset's values at 100 points per base leaf


# ------------------------------------------------------------------------ they exist

def test_every_api_option_has_properties():
    assert set(props.API_OPTIONS) == api_option_names(), "quad_mesh gained or lost an option"
    operator = set(bpy.ops.object.scanquad_mesh.get_rna_type().properties.keys())
    settings = set(bpy.context.scene.scanquad.bl_rna.properties.keys())
    for option in props.API_OPTIONS:
        for name in props.properties_of(option):
            assert name in operator and name in settings, name
            assert name in props.OPTION_NAMES, name
    assert set(props.OPTION_NAMES) == set(props.MAIN_OPTIONS) | set(props.ADVANCED_OPTIONS)


def test_every_preset_option_is_a_property():
    for name, preset in scanquad.PRESETS.items():
        assert set(preset) <= set(props.API_OPTIONS), name


def test_property_ranges_match_the_api():
    rna = bpy.ops.object.scanquad_mesh.get_rna_type().properties
    for name, lo, hi in (("subdivision_levels", 0, 3), ("align_depth", 0, 16),
                         ("threads", 0, 64), ("interconnect_lambda", 1, 10),
                         ("fill_size_weight", 0, 100), ("fill_data_weight", 0, 100),
                         ("fill_weight_phi", 0, 1)):
        assert (rna[name].hard_min, rna[name].hard_max) == (lo, hi), name
    assert [item.identifier for item in rna["topology"].enum_items] == list(api.TOPOLOGY_MODES)
    assert [item.identifier for item in rna["align"].enum_items] == list(api.ALIGN_MODES)
    assert rna["align"].enum_items["adaptive_regular"].name == "Adaptive, Regular"
    assert rna["topology"].enum_items["sphere"].name == "Sphere (genus 0)"
    assert rna["topology"].enum_items["auto"].name == "From the Data"
    assert rna["reduce_singularities"].name == "Reduce Singularities"
    assert "valence-4" in rna["reduce_singularities"].description
    assert rna["project_subdivision"].name == "Project Subdivision onto Scan"
    assert rna["align_depth"].name == "Alignment Depth"
    assert rna["fill_size_weight"].name == "Fill Size Weight"


def test_defaults_are_the_quality_preset_and_5000_faces_then_the_api():
    settings = bpy.context.scene.scanquad  # a fresh factory scene
    defaults = props.api_options(settings)
    quality = scanquad.PRESETS["quality"]
    signature = {name: p.default for name, p in
                 inspect.signature(API_QUAD_MESH).parameters.items()}
    signature["target_faces"] = 5000  # QuadriFlow's and Quad Remesher's default too
    for option in api_option_names():
        expected = quality.get(option, signature[option])
        assert props.same_value(defaults[option], expected), option
    assert props.density_of(settings) == ("faces", 5000, [])
    assert settings.preset == "quality" and settings.shade_smooth


# ------------------------------------------------------------------------ they reach the API

@pytest.fixture
def recorded(monkeypatch):
    """The keyword arguments of every quad_mesh call the operator makes."""
    calls = []
    real = api.quad_mesh

    def record(points, **options):
        calls.append(options)
        return real(points, **options)

    monkeypatch.setattr(api, "quad_mesh", record)
    return calls


def test_operator_properties_reach_the_api(scene, recorded):
    select(make_cloud("R", sphere_points(3000)))
    given = dict(topology="auto", reduce_singularities=False, project_subdivision=False,
                 fill_size_weight=1.5, fill_weight_phi=0.25, use_fill_data_weight=True,
                 fill_data_weight=2.0, interconnect_lambda=2.5, align="adaptive", align_depth=4,
                 threads=3, smooth_iterations=2, subdivision_levels=1, rectify_iterations=1,
                 resolution="FACES", target_faces=400)
    assert bpy.ops.object.scanquad_mesh(**given) == {"FINISHED"}
    options = recorded[-1]
    expected = dict(given, fill_weights=(0.25, 0.75))
    for name in ("fill_weight_phi", "use_fill_data_weight", "resolution"):
        del expected[name]
    for key, value in expected.items():
        assert props.same_value(options[key], value), (key, options[key], value)
    assert set(options) - {"progress", "colors"} == api_option_names()


def test_data_weight_checkbox_off_means_the_api_default(scene, recorded):
    select(make_cloud("D", sphere_points(3000)))
    bpy.ops.object.scanquad_mesh(use_fill_data_weight=False, fill_data_weight=7.0, **QUICK)
    assert recorded[-1]["fill_data_weight"] is None


@pytest.mark.parametrize("preset", ["raw", "quality", "detail"])
def test_operator_preset_sets_its_options(scene, recorded, preset):
    select(make_cloud("P", sphere_points(3000)))
    bpy.ops.object.scanquad_mesh(preset=preset, **QUICK)
    for key, value in scanquad.PRESETS[preset].items():
        assert props.same_value(recorded[-1][key], value), key
    bpy.ops.object.scanquad_mesh(**QUICK)  # the operator's default is "quality"
    for key, value in scanquad.PRESETS["quality"].items():
        assert props.same_value(recorded[-1][key], value), key


def test_sidebar_preset_switching_covers_every_preset_option(scene):
    settings = scene.scanquad
    for preset in ("raw", "quality", "raw"):
        settings.preset = preset
        assert settings.preset == preset
        options = props.api_options(settings)
        for key, value in scanquad.PRESETS[preset].items():
            assert props.same_value(options[key], value), (preset, key)
    for name, value in (("reduce_singularities", True), ("fill_size_weight", 2.0),
                        ("topology", "auto")):
        settings.preset = "raw"
        setattr(settings, name, value)
        assert settings.preset == "custom", name
    settings.preset = "quality"
    settings.threads = 2  # not a preset option: the preset stays
    assert settings.preset == "quality"
    settings.threads = 0


def test_sidebar_button_passes_every_option(scene, recorded):
    settings = scene.scanquad
    settings.preset = "raw"
    settings.reduce_singularities = True  # -> custom
    settings.fill_weight_phi = 0.75
    settings.interconnect_lambda = 6.0

    class Op:
        pass

    op = Op()
    props.copy_options(settings, op)
    options = props.api_options(op, is_set=lambda name: True)
    assert options["reduce_singularities"] is True and options["fill_weights"] == (0.75, 0.25)
    assert options["interconnect_lambda"] == 6.0
    settings.preset = "quality"
    settings.fill_weight_phi, settings.interconnect_lambda = 0.5, 4.0


# ------------------------------------------------------------------------ they do what they say

def test_smoothing_moves_vertices_but_keeps_the_topology(scene):
    v0, q0, _, _ = _mesh(**CUSTOM, smooth_iterations=0)
    v1, q1, _, _ = _mesh(**CUSTOM, smooth_iterations=5)
    np.testing.assert_array_equal(q0, q1)
    assert not np.allclose(v0, v1)


def test_reduce_singularities_raises_the_regular_share(scene):
    _, q0, r0, c0 = _mesh(**CUSTOM, reduce_singularities=False)
    _, q1, r1, c1 = _mesh(**CUSTOM, reduce_singularities=True)
    assert c1["valence4_share"] > c0["valence4_share"]
    assert len(q1) <= len(q0)  # diagonal collapses take a few faces away
    moves = r1["optimisation"]
    assert moves["singularity_rotations"] + moves["singularity_collapses"] > 0
    assert r0["optimisation"]["singularity_rotations"] == 0
    for key in CHECK_KEYS + ("all_vertices_used", "finite"):
        assert c1[key], key


def test_untangle_and_corner_repair_move_vertices_only_on_a_real_scan(scene):
    # The bundled bunny scan at 2000 faces with the singularity reduction has folds and bad corners.
    path = os.path.join(os.path.dirname(__file__), "..", "data", "bunny.ply")
    points = pointio.read_points(path)
    base = dict(preset="custom", resolution="FACES", target_faces=2000, topology="sphere", align="axis",
                rectify_iterations=0, smooth_iterations=0, subdivision_levels=0,
                reduce_singularities=True, reconnect_bad_quads=False)
    runs = {}
    for untangle, repair in ((False, False), (True, False), (True, True)):
        v, q, report, _ = _mesh("Bunny", points, **base, untangle=untangle, repair_corners=repair)
        runs[untangle, repair] = (v, q, report["optimisation"], api.mesh_quality(points, v, q))
    (v0, q0, o0, _), (v1, q1, o1, m1), (v2, q2, o2, m2) = runs.values()
    np.testing.assert_array_equal(q0, q1)  # only positions change
    np.testing.assert_array_equal(q1, q2)
    assert not np.allclose(v0, v1) and not np.allclose(v1, v2)
    assert o0["untangled_regions"] == 0 and 0 < o1["untangled_regions"] <= o1["folded_faces"]
    assert o1["corners_bad_before"] == 0  # the repair did not run
    assert o2["corners_bad_after"] < o2["corners_bad_before"]
    assert m2["bad_corner_share"] < m1["bad_corner_share"]


def test_unfold_pleats_moves_vertices_only_on_a_real_scan(scene):
    # The bundled bunny, raw output with the untangling (measured: 299 bad quads, 272 with the unfolding).
    path = os.path.join(os.path.dirname(__file__), "..", "data", "bunny.ply")
    points = pointio.read_points(path)
    base = dict(preset="custom", resolution="FACES", target_faces=2000, topology="sphere", align="axis",
                rectify_iterations=0, smooth_iterations=0, subdivision_levels=0,
                reduce_singularities=False, untangle=True, repair_corners=False, reconnect_bad_quads=False,
                surface_adjacency=False)  # the paper's construction, whose pleats the stage opens
    v0, q0, r0, _ = _mesh("Bunny", points, **base, unfold_pleats=False)
    v1, q1, r1, _ = _mesh("Bunny", points, **base, unfold_pleats=True)
    np.testing.assert_array_equal(q0, q1)  # only positions change
    assert r0["optimisation"]["unfolded_regions"] == 0 and r1["optimisation"]["unfolded_regions"] >= 1
    assert "unfold" in r1["seconds"] and "unfold" not in r0["seconds"]
    assert api.mesh_quality(points, v1, q1)["bad_corner_share"] < api.mesh_quality(points, v0, q0)["bad_corner_share"]


def test_reconnect_bad_quads_mends_bad_quads_on_a_real_scan(scene):
    # The bundled bunny with the detail preset's options (measured with the API: 9 bad quads
    # without the reconnection, 2 with it).
    path = os.path.join(os.path.dirname(__file__), "..", "data", "bunny.ply")
    points = pointio.read_points(path)
    base = dict(preset="custom", resolution="FACES", target_faces=2000, topology="sphere", align="axis",
                rectify_iterations=3, smooth_iterations=10, subdivision_levels=0, fill_size_weight=0.5,
                reduce_singularities=True, untangle=True, repair_corners=True, unfold_pleats=True,
                surface_adjacency=False)  # the construction whose bad quads were counted
    v0, q0, r0, c0 = _mesh("Bunny", points, **base, reconnect_bad_quads=False)
    v1, q1, r1, c1 = _mesh("Bunny", points, **base, reconnect_bad_quads=True)
    assert len(q0) == len(q1) == 2000 and c1["genus"] == 0
    assert r0["optimisation"]["reconnected_edges"] == 0 and r1["optimisation"]["reconnected_edges"] >= 1
    assert "reconnect" in r1["seconds"] and "reconnect" not in r0["seconds"]
    assert api.mesh_quality(points, v1, q1)["bad_corner_share"] < api.mesh_quality(points, v0, q0)["bad_corner_share"]


def test_subdivision_keeps_the_face_count_and_projection_moves_vertices(scene):
    # A target counts the final faces: a subdivision level makes a quarter of them first.
    faces = dict(preset="custom", resolution="FACES", target_faces=402, reduce_singularities=False)
    _, q0, _, _ = _mesh(**faces, subdivision_levels=0)
    v1, q1, r1, _ = _mesh(**faces, subdivision_levels=1, project_subdivision=True)
    v2, q2, _, _ = _mesh(**faces, subdivision_levels=1, project_subdivision=False)
    assert len(q0) == 402 and len(q1) == len(q2) == 4 * 102 and r1["tiles"] == 26
    np.testing.assert_array_equal(q1, q2)
    assert not np.allclose(v1, v2)


def test_topology_from_the_data_finds_two_pieces(scene):
    first = sphere_points(4000, seed=1)
    points = np.concatenate([first, sphere_points(4000, seed=2) + np.float32([6.0, 0.0, 0.0])])
    make_cloud("Pair", points)
    _, _, report, check = _mesh("Pair", components=2, preset="custom", topology="auto",
                                leaf_size=60)
    assert report["components"] == 2 and report["genus"] == 0
    assert check["components"] == 2 and check["genus"] == 0
    entry = operators.LAST_RESULTS[-1]
    job = operators.Job("Pair", None)
    job.mesh = scanquad.QuadMesh(np.zeros((12, 3)), np.zeros((10, 4), np.int32), report)
    line = operators._summary(job, entry["options"])
    assert line.endswith("genus 0, 2 pieces"), line
    texts = " ".join(text for text, _ in ui.result_lines(entry))
    assert "genus 0, 2 pieces" in texts
    _mesh("Pair", preset="custom", topology="sphere", leaf_size=60)  # one piece, as the paper


def test_sphere_result_line_has_no_topology(scene):
    _mesh(**CUSTOM, topology="sphere")
    entry = operators.LAST_RESULTS[-1]
    texts = " ".join(text for text, _ in ui.result_lines(entry))
    assert "quads" in texts and "Topology" not in texts


@pytest.mark.parametrize("option,base,changed", [
    ("fill_weight_phi", 0.5, 0.9),
    ("fill_size_weight", 0.0, 5.0),
    ("align", "axis", "adaptive"),
    ("align", "adaptive", "adaptive_regular"),
])
def test_option_changes_the_result(scene, option, base, changed):
    v0, q0, _, _ = _mesh(**CUSTOM, **{option: base})
    v1, q1, _, _ = _mesh(**CUSTOM, **{option: changed})
    assert q0.shape != q1.shape or not np.array_equal(q0, q1) or not np.allclose(v0, v1)


def test_alignment_depth_matters_with_adaptive_alignment(scene):
    v0, _, _, _ = _mesh(**CUSTOM, align="adaptive", align_depth=0)
    v1, _, _, _ = _mesh(**CUSTOM, align="adaptive", align_depth=8)
    assert v0.shape != v1.shape or not np.allclose(v0, v1)


def test_fill_data_weight(scene):
    # Axis mode: on this clean cloud the data term changes the quality mesh in axis mode; with the
    # adaptive alignments the fill-ups choose the same quads at weights 0 and 5 (measured).
    sphere = dict(CUSTOM, topology="sphere", align="axis")
    v0, q0, _, _ = _mesh(**sphere, use_fill_data_weight=False)
    v1, q1, _, _ = _mesh(**sphere, use_fill_data_weight=True, fill_data_weight=0.0)
    np.testing.assert_array_equal(q0, q1)  # None is 0 with topology "sphere"
    np.testing.assert_array_equal(v0, v1)
    _, q2, _, _ = _mesh(**sphere, use_fill_data_weight=True, fill_data_weight=5.0)
    assert q2.shape != q0.shape or not np.array_equal(q0, q2)


def test_interconnect_lambda_sets_the_distance_threshold(scene):
    # The threshold of the paper's interconnection (section 4.1); along the surface there is none.
    _, _, loose, _ = _mesh(**dict(CUSTOM, surface_adjacency=False), interconnect_lambda=4.0)
    _, _, tight, _ = _mesh(**dict(CUSTOM, surface_adjacency=False), interconnect_lambda=1.0)
    assert tight["fallbacks"]["interconnect_relaxed"] > loose["fallbacks"]["interconnect_relaxed"]


def test_thread_count_does_not_change_the_result(scene):
    v0, q0, _, _ = _mesh(**CUSTOM, threads=0)
    v1, q1, _, _ = _mesh(**CUSTOM, threads=1)
    np.testing.assert_array_equal(q0, q1)
    np.testing.assert_array_equal(v0, v1)
