"""Where the operator puts a result (issue 24, points 5, 12 and 13): by the source's world matrix
(constraints too), in world lengths under a non-uniform scale, re-centred on a cloud far from its
origin, found again however the source was renamed or moved during a run."""

import os
import time

import bpy
import numpy as np
import pytest

import scanquad
from conftest import (ROOT, Reports, assert_closed_quads, hold_worker, make_cloud, mesh_arrays, select,
                      sphere_points, tee_reports)
from scanquad import operators, pointio

BUNNY = os.path.join(ROOT, "tests", "data", "bunny.ply")
RAW = dict(preset="raw", target_faces=400)


@pytest.fixture(scope="module")
def bunny():
    return pointio.read_points(BUNNY)


@pytest.fixture
def reports(monkeypatch):
    return tee_reports(monkeypatch)


def _run(cloud, **options):
    """The operator on one source; the result object, its world matrix up to date."""
    select(cloud)
    assert bpy.ops.object.scanquad_mesh(**options) == {"FINISHED"}
    bpy.context.view_layer.update()
    return bpy.context.active_object


def _world(obj):
    vertices, quads = mesh_arrays(obj.data)
    m = np.array(obj.matrix_world, dtype=np.float64)
    return vertices.astype(np.float64) @ m[:3, :3].T + m[:3, 3], quads


def test_a_cloud_far_from_its_origin_is_recentred(scene, bunny, reports):
    # issue 24, point 5: the bunny 1e4 units out, in float32 vertices that still hold its detail
    # (steps of 0.001): the result's origin sits at the cloud's centre, its vertices relative to
    # it, and its world positions are the API's to float32 precision of the bunny, not of 1e4.
    points = (bunny.astype(np.float64) + [1e4, -8e3, 3e3]).astype(np.float32)
    cloud = make_cloud("Far", points)
    result = _run(cloud, **RAW)
    assert "lost precision" not in reports.text()
    assert tuple(result.location) == (1e4, -8e3, 3e3)  # the centre, rounded to the scan's size
    vertices, _ = mesh_arrays(result.data)
    assert np.abs(vertices).max() < 1.0
    direct = scanquad.quad_mesh(points, target_faces=400, **scanquad.PRESETS["raw"])
    world, quads = _world(result)
    np.testing.assert_array_equal(quads, direct.quads)
    assert np.abs(world - direct.vertices).max() < 1e-5  # float32 at 1e4 steps by 1e-3
    assert operators.LAST_RESULTS[-1]["offset"] == (1e4, -8e3, 3e3)


def test_a_source_whose_float32_coordinates_lost_precision_says_so(scene, bunny, reports):
    # The bunny at (5e5, 4.65e6, 0) in its float32 vertices: steps of 0.03 and 0.5, coarser than
    # its points' spacing. Whether it meshes or not, the report says why and what to do.
    points = (bunny.astype(np.float64) + [5e5, 4.65e6, 0.0]).astype(np.float32)
    cloud = make_cloud("Geo", points)
    select(cloud)
    try:
        bpy.ops.object.scanquad_mesh(**RAW)
    except RuntimeError:  # nothing could be meshed: an error, with the same words
        pass
    text = reports.text()
    assert "Geo: " in text and "the source's float32 coordinates have already lost precision" in text, text
    assert "float32 steps by 0.5" in text
    assert "Re-import the scan with its offset moved into the object's location" in text
    assert "blender_scripts/quadmesh.py" in text
    # the same scan held near its origin, the offset in the object's location: no warning, and
    # the result keeps the source's transform
    near = make_cloud("GeoLocal", bunny)
    near.location = (5e5, 4.65e6, 0.0)
    bpy.context.view_layer.update()
    reports.lines.clear()
    result = _run(near, **RAW)
    assert "lost precision" not in reports.text()
    assert tuple(result.matrix_world.translation) == (5e5, 4.65e6, 0.0)
    assert np.abs(mesh_arrays(result.data)[0]).max() < 1.0


def test_constraints_are_respected(scene):
    # issue 24, point 13: a Copy Location constraint moves the source; the result is placed by
    # the source's world matrix, on the cloud as seen.
    target = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(target)
    target.location = (19.5, -3.0, 2.0)
    cloud = make_cloud("Held", sphere_points(3000, seed=4))
    cloud.location = (1.0, 1.0, 1.0)
    constraint = cloud.constraints.new("COPY_LOCATION")
    constraint.target = target
    bpy.context.view_layer.update()
    result = _run(cloud, **RAW)
    np.testing.assert_allclose(np.array(result.matrix_world), np.array(cloud.matrix_world), atol=1e-6)
    world, _ = _world(result)
    centre = 0.5 * (world.min(axis=0) + world.max(axis=0))
    assert np.abs(centre - [19.5, -3.0, 2.0]).max() < 0.05, centre


def test_a_non_uniform_scale_does_not_stretch_the_quads(scene):
    # Scaled 3 times along x: meshed in world lengths, so the result is the API's on the world
    # points, with quads as long as they are wide; the result keeps the source's transform.
    points = sphere_points(6000, seed=6, stretch=(1.0, 1.0, 1.0))
    cloud = make_cloud("Stretched", points)
    cloud.scale = (3.0, 1.0, 1.0)
    bpy.context.view_layer.update()
    result = _run(cloud, **RAW)
    assert tuple(result.scale) == (3.0, 1.0, 1.0)
    world, quads = _world(result)
    direct = scanquad.quad_mesh(points.astype(np.float64) * [3.0, 1.0, 1.0], target_faces=400,
                                **scanquad.PRESETS["raw"])
    np.testing.assert_array_equal(quads, direct.quads)
    assert np.abs(world - direct.vertices).max() < 1e-5
    a, b, c, d = (world[quads[:, k]] for k in range(4))
    sides = np.linalg.norm(b - a, axis=1) + np.linalg.norm(d - c, axis=1)
    across = np.linalg.norm(c - b, axis=1) + np.linalg.norm(a - d, axis=1)
    ratio = np.maximum(sides, across) / np.minimum(sides, across)
    assert np.median(ratio) < 1.5, np.median(ratio)  # in local space they would be ~3 to 1


def test_renaming_or_moving_the_source_during_a_run_keeps_the_result(scene):
    # issue 24, point 12: the result is found by the source itself, not by its name.
    cloud = make_cloud("Before", sphere_points(3000, seed=8))
    shelf = bpy.data.collections.new("Shelf")
    scene.collection.children.link(shelf)
    select(cloud)
    reports = Reports()
    worker = operators.prepare_worker(bpy.context, scene.scanquad, reports)
    started, release = hold_worker(worker)
    run = operators.ModalRun(worker, reports)
    run.start(bpy.context)
    try:
        assert started.wait(20)
        cloud.name = "After"
        shelf.objects.link(cloud)
        scene.collection.objects.unlink(cloud)
        cloud.location = (4.0, 0.0, 0.0)
        release.set()
        deadline = time.monotonic() + 60
        while (state := run.tick(bpy.context)) == {"RUNNING_MODAL"}:
            assert time.monotonic() < deadline
            time.sleep(0.01)
    finally:
        release.set()
        for running in list(operators.RUNNING):
            running.cancel(bpy.context)
    assert state == {"FINISHED"}, reports.lines
    result = bpy.data.objects["After_quads"]
    assert_closed_quads(result)
    assert set(result.users_collection) == {shelf}
    assert tuple(result.location) == (4.0, 0.0, 0.0)
    assert reports.lines[0][1].startswith("After: ")
