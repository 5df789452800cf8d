"""Colour attributes in Blender: a source's point colours in, "Col" on the result out, and the
viewport switched to show it. Values cross as sRGB-encoded floats in 0-1 (``color_srgb``, Blender
3.4 on), the encoding of scan files, so a round trip through a file keeps each byte.

Imported only inside Blender (by the operators, the importer and the headless scripts).
"""

import bpy
import numpy as np

COLOR_TYPES = ("BYTE_COLOR", "FLOAT_COLOR")
#: the result's attribute
RESULT_NAME = "Col"


class PointColors:
    """#P by 4 float32 sRGB-encoded RGBA values in 0-1 and the attribute type they came from."""

    def __init__(self, values, data_type="BYTE_COLOR"):
        self.values = values
        self.data_type = data_type


def point_color_attribute(data):
    """The colour attribute on the points of a mesh or point cloud: the active colour attribute
    when it lies on points, else the first colour attribute that does; None without one."""
    group = getattr(data, "color_attributes", None)  # meshes; point clouds have attributes only
    active = getattr(group, "active_color", None) if group is not None else None
    if active is not None and active.domain == "POINT" and active.data_type in COLOR_TYPES:
        return active
    for attribute in getattr(data, "attributes", ()):
        if attribute.domain == "POINT" and attribute.data_type in COLOR_TYPES:
            return attribute
    return None


def read_point_colors(data, count):
    """PointColors of the point colour attribute of `data` (which has `count` points), or None.
    Float colours beyond 0-1 (emission-like values) are clipped."""
    attribute = point_color_attribute(data)
    if attribute is None or len(attribute.data) != count or count == 0:
        return None
    values = np.empty(count * 4, dtype=np.float32)
    attribute.data.foreach_get("color_srgb", values)
    return PointColors(np.clip(values.reshape(-1, 4), 0.0, 1.0), attribute.data_type)


def barycentric(values, tris, pick, r1, r2):
    """Per-vertex `values` (#V by C) at points picked on triangles (the weights of
    operators._sample_surface)."""
    a, b, c = (values[tris[i::3]][pick] for i in range(3))
    return ((1 - r1) * a + r1 * (1 - r2) * b + r1 * r2 * c).astype(np.float32)


def concatenate(parts):
    """PointColors of several point sets, or None unless every set had colours."""
    if not parts or any(p is None for p in parts):
        return None
    types = {p.data_type for p in parts}
    return PointColors(np.concatenate([p.values for p in parts]),
                       "FLOAT_COLOR" if "FLOAT_COLOR" in types else "BYTE_COLOR")


def write_point_colors(mesh, values, data_type="BYTE_COLOR", name=RESULT_NAME):
    """A point colour attribute `name` on `mesh` from #V by 3 or 4 sRGB-encoded values in 0-1
    (alpha 1 when absent), made the active colour and the one rendered (and exported)."""
    values = np.asarray(values, dtype=np.float32)
    if values.shape[1] == 3:
        values = np.column_stack([values, np.ones(len(values), dtype=np.float32)])
    attribute = mesh.color_attributes.new(name, data_type, "POINT")
    attribute.data.foreach_set("color_srgb", np.ascontiguousarray(values).ravel())
    name = attribute.name  # Blender may have made it unique
    group = mesh.color_attributes
    group.active_color = attribute
    if hasattr(group, "default_color_name"):  # 3.5 and later: the render colour by name
        group.default_color_name = name
    group.render_color_index = [a.name for a in group].index(name)
    return attribute


def show_attribute_colors(context):
    """Solid shading in the 3D views of the current screen shows colour attributes
    ("Attribute" colour)."""
    screen = getattr(context, "screen", None)
    for area in screen.areas if screen is not None else ():
        if area.type != "VIEW_3D":
            continue
        for space in area.spaces:
            if space.type == "VIEW_3D" and space.shading.type == "SOLID":
                space.shading.color_type = "VERTEX"


def gltf_color_options():
    """Keyword arguments that make the glTF exporter write the active colour attribute as
    COLOR_0 (4.2 and later export colours only where a material uses them, by default)."""
    names = bpy.ops.export_scene.gltf.get_rna_type().properties.keys()
    if "export_vertex_color" in names:
        return {"export_vertex_color": "ACTIVE"}
    if "export_colors" in names:
        return {"export_colors": True}
    return {}
