"""File > Import > Point Cloud for ScanQuad (.ply/.xyz/.pts/.npy): a vertex-only object with the
file's colours as the point colour attribute "Col" (Blender 3.4's PLY importer drops the colours of
a points-only PLY), re-centred when its coordinates lie far off (the object's location holds the
offset, and its custom property "scanquad_offset" the exact one in float64).
"""

import os

import bpy
import numpy as np
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

from . import blender_colors, colors

IMPORT_SUFFIXES = (".ply", ".xyz", ".txt", ".pts", ".npy")
#: coordinates this far from the origin keep only centimetre steps in float32
FAR_COORDINATE = 1e5
#: ... and a centre this many diagonals away loses detail relative to the cloud's own size
FAR_DIAGONALS = 100.0


def recentre_offset(points):
    """The offset to subtract from #P by 3 float64 points: the centre of their bounding box when
    it lies far off (farther than FAR_COORDINATE along an axis or FAR_DIAGONALS diagonals from
    the origin), rounded to a float32 so that the object's location holds it exactly; else 0."""
    finite = points[np.isfinite(points).all(axis=1)]
    if len(finite) == 0:
        return np.zeros(3)
    lo, hi = finite.min(axis=0), finite.max(axis=0)
    centre = 0.5 * lo + 0.5 * hi
    diagonal = float(np.linalg.norm(hi - lo))
    far = np.abs(centre).max() > FAR_COORDINATE or np.linalg.norm(centre) > FAR_DIAGONALS * max(diagonal, 1e-12)
    return centre.astype(np.float32).astype(np.float64) if far else np.zeros(3)


def cloud_object(name, cloud, recentre=True):
    """A new vertex-only object (not linked) from a colors.Cloud: its points (less the offset, in
    float32), its colours as "Col" and the offset as its location; returns (object, offset)."""
    points = np.asarray(cloud.points, dtype=np.float64)
    offset = recentre_offset(points) if recentre else np.zeros(3)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(points))
    mesh.vertices.foreach_set("co", (points - offset).astype(np.float32).ravel())
    if cloud.colors is not None:
        values = cloud.colors
        if values.dtype == np.uint8:
            values, data_type = values.astype(np.float32) / 255.0, "BYTE_COLOR"
        else:
            data_type = "FLOAT_COLOR"
        blender_colors.write_point_colors(mesh, values, data_type)
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    obj.location = offset
    if offset.any():
        obj["scanquad_offset"] = [float(c) for c in offset]
    return obj, offset


class IMPORT_SCENE_OT_scanquad_points(bpy.types.Operator, ImportHelper):
    """Import a point file as a vertex-only object with its colours, ready for Point Cloud to Quad Mesh"""

    bl_idname = "import_scene.scanquad_points"
    bl_label = "Import Point Cloud for ScanQuad"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".ply"
    filter_glob: StringProperty(default="*.ply;*.xyz;*.txt;*.pts;*.npy", options={"HIDDEN"})
    recentre: BoolProperty(
        name="Re-centre Far-off Coordinates", default=True,
        description="When the points lie far from the origin (georeferenced scans), move them to "
                    "it and keep the offset as the object's location, so float32 keeps their detail")

    def execute(self, context):
        path = self.filepath
        try:
            cloud = colors.read_cloud(path)
        except (ValueError, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        name = os.path.splitext(os.path.basename(path))[0] or "points"
        obj, offset = cloud_object(name, cloud, self.recentre)
        context.collection.objects.link(obj)
        for other in context.selected_objects:
            other.select_set(False)
        obj.select_set(True)
        context.view_layer.objects.active = obj
        line = "%s: %s points" % (obj.name, format(len(cloud.points), ","))
        if cloud.note:
            line += "; " + cloud.note
        if offset.any():
            line += "; re-centred by (%.3f, %.3f, %.3f)" % tuple(offset)
        self.report({"INFO"}, line)
        if cloud.colors is not None and not bpy.app.background:
            blender_colors.show_attribute_colors(context)
        return {"FINISHED"}


def menu_func_import(self, _context):
    self.layout.operator(IMPORT_SCENE_OT_scanquad_points.bl_idname,
                         text="Point Cloud for ScanQuad (.ply/.xyz/.pts/.npy)")
