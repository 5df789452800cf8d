"""One density knob in the operator (issue 24, points 1, 3 and 4): a Target Faces, Edge Length or
Leaf Size that the user sets is the one used, and means the same for every preset."""

import os

import bpy
import numpy as np
import pytest

from conftest import ROOT, assert_closed_quads, make_cloud, mesh_arrays, select, sphere_points, tee_reports
from scanquad import density, operators, pointio, props, ui

BUNNY = os.path.join(ROOT, "tests", "data", "bunny.ply")


@pytest.fixture(scope="module")
def bunny():
    return pointio.read_points(BUNNY)


def _faces(name, points=None, **options):
    cloud = bpy.data.objects.get(name) or make_cloud(name, points)
    select(cloud)
    assert bpy.ops.object.scanquad_mesh(**options) == {"FINISHED"}
    result = bpy.context.active_object
    assert_closed_quads(result)
    faces = len(result.data.polygons)
    bpy.data.objects.remove(result)
    return faces


def test_a_density_value_set_alone_is_the_one_used(scene, monkeypatch):
    # issue 24, point 1: target_faces alone is enough, whatever the resolution's default, and
    # so is leaf_size; a value set that the resolution does not use is reported, not dropped.
    points = sphere_points(6000, seed=5)
    assert _faces("S", points, preset="raw", target_faces=402) == 402
    assert _faces("S", preset="raw", leaf_size=200) == 4 * (32 // 4) - 2  # 6000 / 200 -> 32 leaves
    reports = tee_reports(monkeypatch)
    assert _faces("S", preset="raw", resolution="FACES", target_faces=202, leaf_size=50) == 202
    assert ("WARNING", "leaf_size=50 was not used: the density is set by target_faces "
                       "(resolution='FACES')") in reports.lines, reports.lines


@pytest.fixture
def settings(scene):
    """The sidebar's settings, restored after the test."""
    settings = scene.scanquad
    names = tuple(props.DENSITY_PROPERTY.values()) + ("resolution",)  # the resolution last:
    before = {name: getattr(settings, name) for name in names}   # a value sets it
    yield settings
    for name in names:
        setattr(settings, name, before[name])


def test_the_sidebar_follows_the_value_edited(settings):
    settings.resolution = "LEAF"
    settings.target_faces = 800
    assert settings.resolution == "FACES" and props.density_of(settings) == ("faces", 800, [])
    settings.edge_length = 0.25
    assert settings.resolution == "EDGE" and props.density_of(settings)[:2] == ("edge_length", 0.25)
    settings.leaf_size = 40
    assert settings.resolution == "LEAF" and props.density_of(settings)[:2] == ("leaf_size", 40)
    settings.target_faces = 5000

    class Op:  # the sidebar's button copies only the density in use: nothing is "not used"
        pass

    op = Op()
    props.copy_options(settings, op, density_in_use_only=True)
    assert hasattr(op, "target_faces") and not hasattr(op, "leaf_size") and not hasattr(op, "edge_length")


def test_presets_keep_the_face_count(scene, bunny):
    # issue 24, point 3, on a real scan (the bundled bunny, every 4th point): a face count comes
    # out for every preset, to the nearest achievable count; so does a leaf size's density.
    points = bunny[::4]
    faces = {preset: _faces("Bunny", points, preset=preset, target_faces=600)
             for preset in ("raw", "detail", "quality")}
    assert faces == {"raw": 602, "detail": 600, "quality": 600}, faces  # raw: 4T - 2
    leaves = {preset: _faces("Bunny", preset=preset, resolution="LEAF", leaf_size=25)
              for preset in ("raw", "detail", "quality")}
    # 9427 points / 25: 512 leaves, 128 tiles, 510 faces; the quality preset builds 32 tiles of 4
    # times the points and subdivides them: 4 * (4 * 32 - 2) = 504
    assert leaves == {"raw": 510, "detail": 510, "quality": 504}, leaves


def test_edge_length_in_world_units(scene, bunny):
    # issue 24, point 4: the mean edge length of the result within 10% of the length asked, in
    # world units (the source is scaled 2 times), on the bundled bunny scan.
    cloud = make_cloud("Scaled", bunny[::2])
    cloud.scale = (2.0, 2.0, 2.0)
    bpy.context.view_layer.update()
    select(cloud)
    for length in (0.12, 0.2):
        assert bpy.ops.object.scanquad_mesh(preset="raw", edge_length=length) == {"FINISHED"}
        result = bpy.context.active_object
        vertices, quads = mesh_arrays(result.data)
        world = vertices @ np.array(result.matrix_world)[:3, :3].T
        mean = density.mean_edge_length(world, quads)
        assert abs(mean / length - 1) <= 0.1, (length, mean)
        entry = operators.LAST_RESULTS[-1]
        assert entry["report"]["density"]["mode"] == "edge_length"
        assert any(text.startswith("Mean edge length") for text, _ in ui.result_lines(entry))
        bpy.data.objects.remove(result)
        select(cloud)
