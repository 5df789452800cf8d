"""object.scanquad_mesh inside a real Blender: results, sources, selection, errors, undo, options."""

import bpy
import numpy as np
import pytest

from conftest import QUICK, assert_closed_quads, make_cloud, mesh_arrays, select, sphere_points, tee_reports
from scanquad import operators


def _snapshot(obj):
    """Every array of the source that meshing could touch, as bytes."""
    mesh = obj.data
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    loops = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", loops)
    return (co.tobytes(), loops.tobytes(), len(mesh.edges), len(mesh.polygons),
            sorted(a.name for a in mesh.attributes), [m.name for m in obj.modifiers],
            tuple(map(tuple, obj.matrix_world)), obj.name, mesh.name)


def _run(**options):
    result = bpy.ops.object.scanquad_mesh(**options)
    assert result == {"FINISHED"}
    return result


def test_vertex_only_object(scene):
    parent = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(parent)
    parent.location = (0.5, -1.0, 2.0)
    folder = bpy.data.collections.new("Scans")
    scene.collection.children.link(folder)
    cloud = make_cloud("Bunny", collection=folder)
    cloud.parent = parent
    cloud.location = (1.0, 2.0, 3.0)
    cloud.rotation_euler = (0.3, 0.2, 0.1)
    cloud.scale = (2.0, 2.0, 0.5)
    bpy.context.view_layer.update()
    before = _snapshot(cloud)
    select(cloud)
    _run(leaf_size=50)
    result = bpy.data.objects["Bunny_quads"]
    assert_closed_quads(result)
    assert _snapshot(cloud) == before
    assert result.parent == parent
    assert set(result.users_collection) == {folder}
    bpy.context.view_layer.update()
    np.testing.assert_allclose(np.array(result.matrix_world), np.array(cloud.matrix_world),
                               atol=1e-6)
    assert list(bpy.context.selected_objects) == [result]
    assert bpy.context.view_layer.objects.active == result
    assert operators.LAST_RESULTS[0]["report"]["points"] == 4000


def test_result_lies_on_the_cloud(scene):
    cloud = make_cloud("Ball", sphere_points(6000, stretch=(1, 1, 1)))
    select(cloud)
    _run(leaf_size=40)
    vertices, _ = mesh_arrays(bpy.data.objects["Ball_quads"].data)
    radius = np.linalg.norm(vertices, axis=1)
    assert 0.8 < radius.min() and radius.max() < 1.05


def test_several_objects_at_once(scene):
    clouds = [make_cloud(name, sphere_points(3000, seed=i)) for i, name in enumerate("CAB")]
    for i, cloud in enumerate(clouds):
        cloud.location.x = 3 * i
    select(*clouds)
    _run(**QUICK)
    results = [bpy.data.objects[name + "_quads"] for name in "ABC"]
    for result in results:
        assert_closed_quads(result)
    assert set(bpy.context.selected_objects) == set(results)
    assert bpy.context.view_layer.objects.active == results[-1]
    assert [entry["name"] for entry in operators.LAST_RESULTS] == ["A", "B", "C"]


def _uv_sphere(name):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=32, ring_count=16, radius=1.0)
    obj = bpy.context.active_object
    obj.name = name
    return obj


def test_mesh_with_faces_in_both_modes(scene):
    sphere = _uv_sphere("Globe")
    before = _snapshot(sphere)
    select(sphere)
    _run(faces_mode="SAMPLE", sample_count=5000, **QUICK)
    assert operators.LAST_RESULTS[0]["report"]["points"] == 5000
    assert_closed_quads(bpy.data.objects["Globe_quads"])
    select(sphere)
    _run(faces_mode="VERTICES", **QUICK)
    assert operators.LAST_RESULTS[0]["report"]["points"] == len(sphere.data.vertices)
    assert_closed_quads(bpy.data.objects["Globe_quads.001"])
    assert _snapshot(sphere) == before


def test_surface_samples_are_repeatable(scene):
    sphere = _uv_sphere("Globe")
    first = operators.object_points(sphere, bpy.context.evaluated_depsgraph_get(), "SAMPLE", 999)
    again = operators.object_points(sphere, bpy.context.evaluated_depsgraph_get(), "SAMPLE", 999)
    assert first.shape == (999, 3)
    np.testing.assert_array_equal(first, again)
    assert np.allclose(np.linalg.norm(first, axis=1), 1.0, atol=0.02)  # on the surface


def test_modifiers_are_applied(scene):
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    cube = bpy.context.active_object
    cube.name = "Box"
    modifier = cube.modifiers.new("Subdivide", "SUBSURF")
    modifier.levels = 3
    before = _snapshot(cube)
    select(cube)
    _run(faces_mode="VERTICES", leaf_size=20)
    evaluated = cube.evaluated_get(bpy.context.evaluated_depsgraph_get())
    assert operators.LAST_RESULTS[0]["report"]["points"] == len(evaluated.data.vertices) > 8
    assert _snapshot(cube) == before
    assert_closed_quads(bpy.data.objects["Box_quads"])


def test_geometry_nodes_point_cloud_output(scene):
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=4)
    obj = bpy.context.active_object
    obj.name = "Scatter"
    group = bpy.data.node_groups.new("to points", "GeometryNodeTree")
    if hasattr(group, "interface"):
        group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    else:
        group.inputs.new("NodeSocketGeometry", "Geometry")
        group.outputs.new("NodeSocketGeometry", "Geometry")
    source, sink = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
    to_points = group.nodes.new("GeometryNodeMeshToPoints")
    group.links.new(source.outputs[0], to_points.inputs["Mesh"])
    group.links.new(to_points.outputs["Points"], sink.inputs[0])
    obj.modifiers.new("points", "NODES").node_group = group
    select(obj)
    _run(leaf_size=20)
    assert len(obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.vertices) == 0
    assert operators.LAST_RESULTS[0]["report"]["points"] == len(obj.data.vertices)
    assert_closed_quads(bpy.data.objects["Scatter_quads"])


def test_unusable_objects_are_warnings_when_a_good_one_is_meshed(scene, monkeypatch):
    # A mixed selection: the good cloud is meshed, the others are reported as warnings, and a
    # script does not get an exception (issue 24, point 10).
    good = make_cloud("Good")
    empty = make_cloud("Nothing", np.zeros((0, 3)))
    tiny = make_cloud("Five", [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
    camera = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(camera)
    select(good, empty, tiny, camera)
    reports = tee_reports(monkeypatch)
    assert bpy.ops.object.scanquad_mesh(**QUICK) == {"FINISHED"}
    text = " | ".join(text for _, text in reports.lines)
    assert reports.kinds("Nothing") == ["WARNING"] and "Nothing: it has no vertices" in text
    assert reports.kinds("Five") == ["WARNING"] and "needs at least 8 points" in text
    assert reports.kinds("Cam") == ["WARNING"] and "Cam: a camera has no points" in text
    assert reports.kinds("Good") == ["INFO"]
    assert_closed_quads(bpy.data.objects["Good_quads"])
    for name in ("Nothing_quads", "Five_quads", "Cam_quads"):
        assert name not in bpy.data.objects
    assert list(bpy.context.selected_objects) == [bpy.data.objects["Good_quads"]]
    assert [entry["name"] for entry in operators.LAST_RESULTS] == ["Five", "Good"]


def test_an_error_only_when_nothing_could_be_meshed(scene):
    empty = make_cloud("Nothing", np.zeros((0, 3)))
    tiny = make_cloud("Five", [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
    camera = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(camera)
    select(empty, tiny, camera)
    with pytest.raises(RuntimeError) as info:
        bpy.ops.object.scanquad_mesh(**QUICK)
    message = str(info.value)
    for words in ("Nothing: it has no vertices", "Five:", "needs at least 8 points", "Cam: a camera has no points"):
        assert words in message
    assert not [o for o in bpy.data.objects if o.name.endswith("_quads")]
    assert operators.LAST_RESULTS == []  # a run that made nothing leaves no Last Result


def test_native_errors_become_reports(scene):
    cloud = make_cloud("Flat", np.full((100, 3), 0.5))  # all points identical
    select(cloud)
    with pytest.raises(RuntimeError) as info:
        bpy.ops.object.scanquad_mesh()
    assert "Flat:" in str(info.value)
    assert "Flat_quads" not in bpy.data.objects


def test_undo_removes_the_results(scene):
    first, second = make_cloud("U1"), make_cloud("U2", sphere_points(seed=3))
    bpy.ops.ed.undo_push(message="before ScanQuad")  # headless Blender has no initial step
    select(first, second)
    # undo=True: push an undo step as a button press does (plain bpy.ops calls do not)
    assert bpy.ops.object.scanquad_mesh("EXEC_DEFAULT", True, **QUICK) == {"FINISHED"}
    assert {"U1_quads", "U2_quads"} <= set(bpy.data.objects.keys())
    bpy.ops.ed.undo()
    names = set(bpy.data.objects.keys())
    assert {"U1", "U2"} <= names
    assert not {"U1_quads", "U2_quads"} & names
    assert "U1_quads" not in bpy.data.meshes
    bpy.ops.ed.redo()
    assert {"U1_quads", "U2_quads"} <= set(bpy.data.objects.keys())


# ------------------------------------------------------------------------ every option

def _faces(**options):
    cloud = bpy.data.objects.get("Opt") or make_cloud("Opt", sphere_points(8000, seed=5))
    select(cloud)
    _run(**options)
    result = bpy.context.active_object
    assert_closed_quads(result)
    vertices, quads = mesh_arrays(result.data)
    bpy.data.objects.remove(result)
    return vertices, quads


@pytest.mark.parametrize("target", [50, 401, 1199])
def test_target_faces_is_met(scene, target):
    _, quads = _faces(resolution="FACES", target_faces=target, preset="raw")
    assert len(quads) == 4 * round((target + 2) / 4) - 2


def test_leaf_size_sets_the_density(scene):
    coarse = len(_faces(leaf_size=200, preset="raw")[1])
    fine = len(_faces(leaf_size=25, preset="raw")[1])
    assert fine > 4 * coarse


def test_a_leaf_size_counts_at_the_final_resolution(scene):
    # A leaf size means the same density with or without subdivision (issue 24, point 3): the
    # base mesh is built from leaves of 4 ** level times the points, so T tiles of the base at
    # level 0 become T / 4 ** level, and 4T - 2 faces become 4 ** level (4T / 4 ** level - 2).
    base = dict(preset="custom", resolution="LEAF", leaf_size=25)
    faces = len(_faces(**base, subdivision_levels=0)[1])
    for level in (1, 2):
        assert len(_faces(**base, subdivision_levels=level)[1]) == faces + 2 - 2 * 4 ** level


def test_target_faces_counts_the_subdivided_faces(scene):
    _, quads = _faces(preset="custom", resolution="FACES", target_faces=600, subdivision_levels=1,
                      reduce_singularities=False)  # its collapses would take a few faces away
    assert len(quads) == 4 * (4 * round((600 / 4 + 2) / 4) - 2)


@pytest.mark.parametrize("option,value", [("rectify_iterations", 3), ("smooth_iterations", 3),
                                          ("align", "adaptive")])
def test_optimisation_options_change_the_result(scene, option, value):
    base = dict(preset="custom", align="axis", rectify_iterations=0, smooth_iterations=0, **QUICK)
    plain, _ = _faces(**base)
    changed, _ = _faces(**dict(base, **{option: value}))
    assert plain.shape != changed.shape or not np.allclose(plain, changed)


def test_preset_decides_unset_options(scene):
    from scanquad import PRESETS, props

    holder = bpy.context.scene.scanquad
    holder.preset = "custom"
    holder.rectify_iterations, holder.smooth_iterations, holder.subdivision_levels = 9, 9, 1
    holder.reduce_singularities = not PRESETS["raw"]["reduce_singularities"]
    holder.fill_size_weight = 3.0
    holder.preset = "raw"  # the sidebar: switching applies the preset
    options = props.api_options(holder)
    for key, value in PRESETS["raw"].items():
        assert props.same_value(options[key], value), key
    # the operator: options not set explicitly take the preset's value
    holder.preset = "custom"
    holder.rectify_iterations = 9

    class Holder:
        pass

    for name in props.OPTION_NAMES:
        setattr(Holder, name, getattr(holder, name))
    Holder.preset = "raw"
    options = props.api_options(Holder, is_set=lambda name: False)
    for key, value in PRESETS["raw"].items():
        assert props.same_value(options[key], value), key
    options = props.api_options(Holder, is_set=lambda name: name == "rectify_iterations")
    assert options["rectify_iterations"] == 9
    holder.preset = "quality"


def test_scene_settings_preset_switching(scene):
    from scanquad import PRESETS

    settings = scene.scanquad
    settings.preset = "raw"
    assert settings.rectify_iterations == PRESETS["raw"]["rectify_iterations"]
    settings.rectify_iterations = 7
    assert settings.preset == "custom"
    settings.preset = "quality"
    assert settings.rectify_iterations == PRESETS["quality"]["rectify_iterations"]
    assert settings.preset == "quality"


def test_fast_path_moves_geometry_without_python_loops(scene):
    points = sphere_points(200_000, seed=9)
    cloud = make_cloud("Many", points)
    got = operators.object_points(cloud, bpy.context.evaluated_depsgraph_get())
    np.testing.assert_array_equal(got, points)
    vertices = np.random.default_rng(1).normal(size=(50_000, 3))
    quads = np.arange(200_000, dtype=np.int32).reshape(-1, 4) % 50_000
    mesh = operators.mesh_from_quads("big", vertices, quads)
    back, back_quads = mesh_arrays(mesh)
    np.testing.assert_allclose(back, vertices, rtol=1e-6)
    np.testing.assert_array_equal(back_quads, quads)


def test_results_are_shaded_smooth_unless_asked_flat(scene):
    # issue 24, point 16
    cloud = make_cloud("Smooth", sphere_points(3000, seed=2))
    for smooth in (True, False):
        select(cloud)
        options = {} if smooth else {"shade_smooth": False}
        _run(preset="raw", target_faces=200, **options)
        result = bpy.context.active_object
        flags = np.empty(len(result.data.polygons), dtype=bool)
        result.data.polygons.foreach_get("use_smooth", flags)
        assert flags.size == 202 and np.all(flags == smooth), smooth
        bpy.data.objects.remove(result)
