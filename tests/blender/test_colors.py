"""Scan colours in Blender (issue 25): the operator reads the source's point colour attribute and
writes "Col" on the result; File > Import > Point Cloud for ScanQuad keeps a file's colours and
re-centres far-off coordinates; quadmesh.py writes the colours to PLY, GLB, OBJ and .blend."""

import importlib.util
import json
import os
import struct

import bpy
import numpy as np
import pytest

from conftest import ROOT, assert_closed_quads, make_cloud, mesh_arrays, select, sphere_points
from scanquad import blender_colors, colors, importer, operators, pointio

SCRIPT = os.path.join(ROOT, "blender_scripts", "quadmesh.py")


def gradient(points):
    """sRGB-encoded colours in 0-1 that vary linearly over the ellipsoid of sphere_points."""
    p = np.asarray(points, dtype=np.float64)
    return np.clip(np.column_stack([(p[:, 0] + 1) / 2, (p[:, 1] + 1) / 2, (p[:, 2] + 1) / 2]), 0, 1)


def add_colors(obj, values, name="Col", data_type="BYTE_COLOR", domain="POINT"):
    attr = obj.data.color_attributes.new(name, data_type, domain)
    rgba = np.column_stack([values, np.ones(len(values))]).astype(np.float32)
    attr.data.foreach_set("color_srgb", rgba.ravel())
    return attr


def result_colors(obj, name="Col"):
    attr = obj.data.color_attributes[name]
    out = np.empty(len(attr.data) * 4, dtype=np.float32)
    attr.data.foreach_get("color_srgb", out)
    return attr, out.reshape(-1, 4)


@pytest.mark.parametrize("data_type", ["BYTE_COLOR", "FLOAT_COLOR"])
def test_operator_carries_the_point_colours(scene, data_type):
    points = sphere_points(8000, seed=7)
    cloud = make_cloud("Scan", points)
    add_colors(cloud, gradient(points), "Scan colours", data_type)
    select(cloud)
    assert bpy.ops.object.scanquad_mesh(preset="raw", resolution="FACES", target_faces=800) == {"FINISHED"}
    result = bpy.data.objects["Scan_quads"]
    assert_closed_quads(result)
    attr, rgba = result_colors(result)
    assert attr.domain == "POINT" and attr.data_type == data_type
    assert result.data.color_attributes.active_color.name == "Col"
    vertices, _ = mesh_arrays(result.data)
    assert np.abs(rgba[:, :3] - gradient(vertices)).mean() < 3 / 255
    assert operators.LAST_RESULTS[0]["report"]["colors"]["channels"] == 4


def test_the_active_point_colour_attribute_is_read_else_the_first(scene):
    points = sphere_points(4000, seed=8)
    cloud = make_cloud("Two", points)
    add_colors(cloud, np.tile([1.0, 0.0, 0.0], (len(points), 1)), "Red")
    blue = add_colors(cloud, np.tile([0.0, 0.0, 1.0], (len(points), 1)), "Blue")
    cloud.data.color_attributes.active_color = blue
    select(cloud)
    bpy.ops.object.scanquad_mesh(preset="raw", resolution="FACES", target_faces=300)
    _, rgba = result_colors(bpy.data.objects["Two_quads"])
    np.testing.assert_allclose(rgba[:, :3], np.tile([0.0, 0.0, 1.0], (len(rgba), 1)), atol=1 / 255)
    # The active one on the corners (a mesh with faces): the first on the points is read.
    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24)
    globe = bpy.context.active_object
    globe.name = "Globe"
    count = len(globe.data.vertices)
    add_colors(globe, np.tile([0.0, 1.0, 0.0], (count, 1)), "Green")
    corner = globe.data.color_attributes.new("Corners", "BYTE_COLOR", "CORNER")
    globe.data.color_attributes.active_color = corner
    select(globe)
    bpy.ops.object.scanquad_mesh(preset="raw", resolution="FACES", target_faces=300, faces_mode="SAMPLE",
                                 sample_count=6000)
    _, rgba = result_colors(bpy.data.objects["Globe_quads"])
    np.testing.assert_allclose(rgba[:, :3], np.tile([0.0, 1.0, 0.0], (len(rgba), 1)), atol=1 / 255)


def test_sources_without_colours_give_results_without(scene):
    select(make_cloud("Plain", sphere_points(3000, seed=9)))
    bpy.ops.object.scanquad_mesh(preset="raw", resolution="FACES", target_faces=300)
    result = bpy.data.objects["Plain_quads"]
    assert len(result.data.color_attributes) == 0
    assert "colors" not in operators.LAST_RESULTS[0]["report"]


def test_import_keeps_colours_and_recentres_far_off_coordinates(scene, tmp_path):
    assert any(getattr(f, "__name__", "") == "menu_func_import"
               for f in getattr(bpy.types.TOPBAR_MT_file_import.draw, "_draw_funcs", ()))
    rng = np.random.default_rng(3)
    local = sphere_points(5000, seed=10).astype(np.float64) * 20.0  # a 40 m scan
    far = local + np.array([512345.678, 4651234.567, 123.25])       # in UTM-like coordinates
    rgb = rng.integers(0, 256, size=(len(far), 3)).astype(np.uint8)
    path = tmp_path / "site.ply"
    rows = np.empty(len(far), dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8"),
                                     ("red", "u1"), ("green", "u1"), ("blue", "u1")])
    for k, axis in enumerate("xyz"):
        rows[axis] = far[:, k]
    for k, name in enumerate(("red", "green", "blue")):
        rows[name] = rgb[:, k]
    header = ("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty double x\n"
              "property double y\nproperty double z\nproperty uchar red\nproperty uchar green\n"
              "property uchar blue\nend_header\n" % len(far))
    path.write_bytes(header.encode() + rows.tobytes())
    assert bpy.ops.import_scene.scanquad_points(filepath=str(path)) == {"FINISHED"}
    obj = bpy.context.active_object
    assert obj.name == "site" and len(obj.data.vertices) == len(far) and len(obj.data.polygons) == 0
    offset = np.array(obj.location, dtype=np.float64)
    np.testing.assert_array_equal(offset, np.array(obj["scanquad_offset"]))
    co = mesh_arrays(obj.data)[0]
    assert np.abs(co).max() < 100  # near the origin: float32 keeps the scan's detail
    np.testing.assert_allclose(co + offset, far, atol=1e-5)
    attr, rgba = result_colors(obj)
    assert attr.domain == "POINT" and attr.data_type == "BYTE_COLOR"
    np.testing.assert_array_equal(np.round(rgba[:, :3] * 255).astype(np.uint8), rgb)
    # Near the origin, nothing moves.
    near = tmp_path / "desk.xyz"
    np.savetxt(near, local)
    bpy.ops.import_scene.scanquad_points(filepath=str(near))
    assert tuple(bpy.context.active_object.location) == (0.0, 0.0, 0.0)
    assert len(bpy.context.active_object.data.color_attributes) == 0


def test_import_reports_unreadable_files(scene, tmp_path):
    path = tmp_path / "broken.ply"
    path.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 5\nproperty float x\nend_header\n")
    with pytest.raises(RuntimeError, match="broken.ply"):
        bpy.ops.import_scene.scanquad_points(filepath=str(path))


def _script():
    spec = importlib.util.spec_from_file_location("quadmesh_colours", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _glb_colour_accessor(path):
    data = open(path, "rb").read()
    length = struct.unpack("<I", data[12:16])[0]
    gltf = json.loads(data[20:20 + length])
    attributes = gltf["meshes"][0]["primitives"][0]["attributes"]
    return attributes, gltf["accessors"][attributes["COLOR_0"]] if "COLOR_0" in attributes else None


def test_quadmesh_writes_colours_to_every_format(scene, tmp_path):
    points = sphere_points(8000, seed=12).astype(np.float64)
    rgb = np.round(gradient(points) * 255).astype(np.uint8)
    source = tmp_path / "egg.ply"
    pointio.write_ply(source, points, colors=rgb)
    script = _script()
    outputs = {suffix: tmp_path / ("egg_quads." + suffix) for suffix in ("ply", "obj", "glb", "blend")}
    for out in outputs.values():
        assert script.main(["blender", "--", str(source), str(out), "--preset", "raw",
                            "--target-faces", "600"]) == 0
    written = colors.read_cloud(outputs["ply"])  # uchar red, green, blue
    assert written.colors.dtype == np.uint8 and "red/green/blue" in written.note
    assert np.abs(written.colors / 255.0 - gradient(written.points)).mean() < 3 / 255
    rows = np.array([[float(w) for w in line.split()[1:]] for line in open(outputs["obj"])
                     if line.startswith("v ")])
    assert rows.shape == (len(written.points), 6)
    np.testing.assert_allclose(rows[:, 3:], written.colors / 255.0, atol=0.51 / 255)
    attributes, accessor = _glb_colour_accessor(outputs["glb"])
    assert accessor is not None, attributes
    assert accessor["type"] == "VEC4" and accessor["count"] >= len(written.points)
    with bpy.data.libraries.load(str(outputs["blend"])) as (data_from, data_to):
        data_to.meshes = [name for name in data_from.meshes if name.startswith("egg_quads")]
    mesh = data_to.meshes[0]
    assert mesh.color_attributes.active_color.name == "Col"
    attr = mesh.color_attributes["Col"]
    values = np.empty(len(attr.data) * 4, dtype=np.float32)
    attr.data.foreach_get("color_srgb", values)
    np.testing.assert_allclose(values.reshape(-1, 4)[:, :3], written.colors / 255.0, atol=0.51 / 255)


def test_colour_helpers_leave_other_meshes_alone(scene):
    mesh = bpy.data.meshes.new("m")
    mesh.vertices.add(3)
    assert blender_colors.read_point_colors(mesh, 3) is None
    blender_colors.write_point_colors(mesh, np.array([[1.0, 0.5, 0.0]] * 3))
    assert mesh.color_attributes.active_color.name == "Col"
    got = blender_colors.read_point_colors(mesh, 3)
    np.testing.assert_allclose(got.values, [[1.0, 128 / 255, 0.0, 1.0]] * 3, atol=1e-6)
    assert importer.recentre_offset(np.array([[0.0, 0, 0], [1, 1, 1]])).tolist() == [0, 0, 0]
