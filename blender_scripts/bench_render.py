"""Side-by-side Workbench renders of meshes of one cloud, for blender_scripts/bench_fidelity.py.

In Blender only. Each panel is one mesh (flat-shaded faces on a light background, its edges drawn
by a Wireframe-modifier copy as the demo does), rendered with the same orthographic camera; the
panels of a view are put side by side into one PNG, <cloud>_<view>.png. The views are chosen per
model to show the problem areas (VIEWS); a view can zoom on a point of the model.
"""

from __future__ import annotations

import math
import os
import textwrap

import numpy as np

import bench_metrics
import bench_peers
import demo

PANEL_PX = 560  # each panel is PANEL_PX by PANEL_PX pixels
SURFACE_RGBA = (0.80, 0.82, 0.86, 1.0)
EDGE_RGBA = (0.10, 0.11, 0.14, 1.0)
BACKGROUND = (0.96, 0.96, 0.97)

# Per model: the axis that is up in the model's coordinates, and views (name, azimuth and
# elevation in degrees about that axis, looking from the front at azimuth 0, zoom, focus). The
# focus is a point in the model's coordinates relative to its bounding box: (0, 0, 0) the centre,
# +-0.5 the faces of the box, along the model's own x, y, z.
UP = {"bunny00": "y", "armadillo": "y", "elephant": "y", "fandisk": "y", "ChineseDragon-10kv": "y",
      "cow": "y", "camel": "y", "homer": "y", "triceratops": "y", "elk": "y", "kitten": "y"}  # others: z
DEFAULT_VIEWS = (("front", 30, 15, 1.1, None), ("back", 210, 15, 1.1, None))
VIEWS = {
    "bunny00": (("side", 0, 10, 1.1, None), ("front", 70, 15, 1.1, None),
                ("ears", 40, 20, 2.2, (-0.2, 0.3, -0.1))),
    "armadillo": (("front", 180, 5, 1.1, None), ("back", 0, 5, 1.1, None),
                  ("side", 90, 5, 1.1, None)),
    "elephant": (("front", 0, 5, 1.1, None), ("back", 180, 5, 1.1, None),
                 ("trunk", 30, 10, 2.0, (0.2, 0.25, 0.15))),
}


def up_rotation(axis):
    """3 by 3 rotation taking the model's up axis to +z (x stays the horizontal right axis)."""
    if axis == "y":
        return np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    return np.eye(3)


def view_rotation(azimuth, elevation):
    """3 by 3 rotation of the (z-up) model so the camera, looking along +y, sees it from the given
    azimuth (about z) and elevation (above the horizon)."""
    a, e = math.radians(azimuth), math.radians(elevation)
    rz = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, math.cos(e), -math.sin(e)], [0, math.sin(e), math.cos(e)]])
    return rx @ rz


def clear_scene(bpy):
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.curves, bpy.data.cameras,
                       bpy.data.materials):
        for item in list(collection):
            collection.remove(item)


def setup_render(bpy, scene):
    demo.workbench(bpy, scene, PANEL_PX, PANEL_PX, BACKGROUND, cavity=False)
    settings = scene.render.image_settings
    settings.color_mode = "BW"  # the pictures are grey: a third of the size
    settings.compression = 100
    scene.view_settings.view_transform = "Standard"


def add_mesh(bpy, mesh, name, transform):
    """[object, its edge copy] of the mesh (verts, corners, sizes), flat-shaded, moved by the 4 by
    4 transform."""
    import mathutils

    verts, corners, sizes = mesh
    obj = bench_peers.write_blender_mesh(bpy, verts, corners, sizes, name)
    obj.matrix_world = mathutils.Matrix(np.asarray(transform).tolist())
    obj.data.materials.append(demo.material(bpy, name + " surface", SURFACE_RGBA))
    v = np.asarray(verts, dtype=np.float64)
    tris = bench_metrics.fan_triangles(corners, sizes)  # b-c and c-d of each quad a b c d
    edge = float(np.median(np.linalg.norm(v[tris[:, 1]] - v[tris[:, 2]], axis=1)))
    wire = demo.wire_copy(bpy, obj, 0.09 * edge, demo.material(bpy, name + " edges", EDGE_RGBA))
    wire.modifiers[-1].use_even_offset = False  # even offset throws spikes at acute corners
    return [obj, wire]


def add_label(bpy, text, x, z, size):
    curve = bpy.data.curves.new("label", "FONT")
    curve.body = "\n".join(textwrap.fill(line, 40) for line in text.split("\n"))  # fits a panel
    curve.size = size
    obj = bpy.data.objects.new("label", curve)
    obj.location = (x, -2.0, z)
    obj.rotation_euler = (math.pi / 2, 0.0, 0.0)
    obj.data.materials.append(demo.material(bpy, "label", EDGE_RGBA))
    bpy.context.scene.collection.objects.link(obj)
    return obj


def compose(bpy, paths, out):
    """Put PNGs of the same height side by side into `out` (then removes the inputs); saved with
    the scene's image settings."""
    images = [bpy.data.images.load(p) for p in paths]
    w, h = images[0].size
    strips = []
    for image in images:
        px = np.empty(w * h * image.channels, dtype=np.float32)
        image.pixels.foreach_get(px)
        strips.append(px.reshape(h, w, image.channels)[:, :, :3])
    sheet = np.concatenate(strips, axis=1)
    rgba = np.concatenate([sheet, np.ones(sheet.shape[:2] + (1,), dtype=np.float32)], axis=2)
    result = bpy.data.images.new("sheet", sheet.shape[1], h, alpha=False)
    result.pixels.foreach_set(rgba.ravel())
    result.save_render(out, scene=bpy.context.scene)  # the scene's PNG settings: grey, compression 100
    for image in images + [result]:
        bpy.data.images.remove(image)
    for p in paths:
        os.remove(p)


def render_cloud(cloud, panels, out_dir, log):
    """PNG per view of `panels`, [(label, mesh or None)], all placed by the cloud's truth: returns
    the paths. A missing mesh gives a panel with its label only (which should say why)."""
    import bpy

    os.makedirs(out_dir, exist_ok=True)
    scene = bpy.context.scene
    clear_scene(bpy)
    setup_render(bpy, scene)
    truth = cloud["truth"]
    ref = truth.get("verts", truth["samples"])
    lo, hi = ref.min(axis=0), ref.max(axis=0)
    centre, size, diag = (lo + hi) / 2, hi - lo, truth["diag"]
    cam_data = bpy.data.cameras.new("camera")
    cam_data.type = "ORTHO"
    camera = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(camera)
    camera.rotation_euler = (math.pi / 2, 0.0, 0.0)  # looks along +y, z up
    cam_data.clip_end = 20.0
    scene.camera = camera
    paths = []
    for view, azimuth, elevation, zoom, focus in VIEWS.get(cloud["model"], DEFAULT_VIEWS):
        rot = view_rotation(azimuth, elevation) @ up_rotation(UP.get(cloud["model"], "z"))
        transform = np.eye(4)
        transform[:3, :3] = rot / diag
        transform[:3, 3] = -rot @ centre / diag
        target = rot @ (np.asarray(focus) * size) / diag if focus is not None else np.zeros(3)
        cam_data.ortho_scale = 1.0 / zoom
        camera.location = (target[0], -10.0, target[2])
        half = 0.5 / zoom
        files = []
        for i, (label, mesh) in enumerate(panels):
            made = add_mesh(bpy, mesh, "panel%d" % i, transform) if mesh is not None else []
            made.append(add_label(bpy, label,
                                  target[0] - 0.95 * half, target[2] + 0.84 * half, 0.09 * half))
            scene.render.filepath = os.path.join(out_dir, "_panel%d.png" % i)
            bpy.ops.render.render(write_still=True)
            files.append(scene.render.filepath)
            for obj in made:
                bpy.data.objects.remove(obj)
        out = os.path.join(out_dir, "%s_%s.png" % (cloud["name"].replace(" ", "_"), view))
        compose(bpy, files, out)
        log("  render: %s (%d KB)" % (out, os.path.getsize(out) // 1024))
        paths.append(out)
    return paths
