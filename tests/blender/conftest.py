"""Fixtures for the tests that run inside Blender (see run_in_blender.py)."""

import os
import sys

import numpy as np
import pytest

try:
    import bpy
except ImportError:  # plain Python: these tests only make sense inside Blender
    bpy = None
    collect_ignore_glob = ["test_*.py"]

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
BLENDER = os.environ.get("SCANQUAD_BLENDER", bpy.app.binary_path if bpy else "blender")
if os.path.join(ROOT, "addon") not in sys.path:
    sys.path.insert(0, os.path.join(ROOT, "addon"))


@pytest.fixture(scope="session", autouse=True)
def addon():
    import scanquad

    scanquad.register()
    yield scanquad
    scanquad.unregister()


@pytest.fixture
def scene():
    """An empty scene (objects and their data removed), in Object Mode."""
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.cameras, bpy.data.lights,
                       bpy.data.node_groups, bpy.data.materials, bpy.data.curves):
        for item in list(collection):
            collection.remove(item)
    for child in list(bpy.context.scene.collection.children):
        bpy.data.collections.remove(child)
    from scanquad import operators

    operators.LAST_RESULTS.clear()
    return bpy.context.scene


def sphere_points(count=4000, radius=1.0, seed=0, stretch=(1.0, 0.8, 0.6)):
    """#count by 3 float32 points on an ellipsoid."""
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(count, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    return (p * radius * np.asarray(stretch)).astype(np.float32)


def make_cloud(name, points=None, collection=None):
    """A vertex-only mesh object."""
    points = sphere_points() if points is None else np.asarray(points, dtype=np.float32)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(points))
    mesh.vertices.foreach_set("co", points.ravel())
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    (collection or bpy.context.scene.collection).objects.link(obj)
    return obj


def select(*objects):
    bpy.context.view_layer.update()
    for obj in bpy.context.selected_objects:
        obj.select_set(False)
    for obj in objects:
        obj.select_set(True)
    if objects:
        bpy.context.view_layer.objects.active = objects[-1]


def mesh_arrays(mesh):
    """(#V by 3 float32 vertices, #F by 4 int32 quads) of a quad mesh."""
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    quads = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", quads)
    return co.reshape(-1, 3), quads.reshape(-1, 4)


def assert_closed_quads(obj, components=1):
    """check_mesh's dict for obj after asserting every guarantee (genus 0, ``components``
    pieces)."""
    import scanquad

    vertices, quads = mesh_arrays(obj.data)
    sizes = np.empty(len(obj.data.polygons), dtype=np.int32)
    obj.data.polygons.foreach_get("loop_total", sizes)
    assert np.all(sizes == 4)
    check = scanquad.check_mesh(vertices, quads, self_intersections=False)  # no guarantee: not counted
    for key in ("watertight", "manifold", "oriented", "outward", "quads_only"):
        assert check[key], (key, check)
    assert check["genus"] == 0 and check["components"] == components, check
    return check


def not_built_yet(exc):
    """xfail when the native core says an option is not implemented yet."""
    if "not available in this build yet" in str(exc):
        pytest.xfail(str(exc))
