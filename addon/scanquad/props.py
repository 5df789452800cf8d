"""The meshing options as Blender properties, shared by the Scene settings and the operator.

``option_properties()`` builds one fresh set of property definitions; the PropertyGroup on the
Scene (what the sidebar edits) and the operator (what the Adjust Last Operation panel edits) each
get their own copy, so both show exactly the same options.

Every keyword option of ``scanquad.quad_mesh`` is a property. Most map one to one (same name,
same range); four are shaped for the UI:

``target_faces``     ``resolution`` ("FACES": ``target_faces``, the default; "EDGE": ``edge_length``;
                     "LEAF": ``leaf_size``): the density, resolved per object by density.py (an
                     edge length needs the points; a leaf size counts at the final resolution)
``fill_weights``     ``fill_weight_phi`` only: (lambda_phi, lambda_theta) = (phi, 1 - phi)
``fill_data_weight`` ``use_fill_data_weight`` off means None (the API's default: 0 with
                     topology "sphere", 1 with "auto"); on means the value of ``fill_data_weight``
``progress``         not an option: the operator reports progress itself

Defaults are the "quality" preset's values and a target of 5000 faces (density.py), then the
API's own defaults (read from the signature of ``quad_mesh``, so they follow api.py). Two
properties are not API options: ``edge_length`` (a density) and ``shade_smooth`` (the result's
shading).
"""

import inspect
import math

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from . import api, density
from .api import ALIGN_MODES, PRESETS

#: the API's defaults, from quad_mesh's signature (points, colors and progress are not options)
API_DEFAULTS = {name: param.default
                for name, param in inspect.signature(api.quad_mesh).parameters.items()
                if param.default is not inspect.Parameter.empty and name not in ("progress", "colors")}

#: API option -> the properties that hold it (where the names differ)
_SHAPED = {
    "target_faces": ("resolution", "target_faces"),
    "fill_weights": ("fill_weight_phi",),
    "fill_data_weight": ("use_fill_data_weight", "fill_data_weight"),
}
#: API options held by a property of the same name
DIRECT = (
    "leaf_size", "align", "rectify_iterations", "smooth_iterations", "subdivision_levels",
    "topology", "reduce_singularities", "project_subdivision", "untangle", "repair_corners", "unfold_pleats",
    "reconnect_bad_quads", "surface_adjacency", "fill_size_weight", "interconnect_lambda", "align_depth", "threads",
)
#: every API option the add-on exposes
API_OPTIONS = tuple(_SHAPED) + DIRECT

#: the property names that are copied from the sidebar settings into the operator
OPTION_NAMES = (
    "preset", "resolution", "target_faces", "edge_length", "leaf_size", "topology", "align",
    "rectify_iterations", "smooth_iterations", "subdivision_levels", "project_subdivision",
    "reduce_singularities", "untangle", "repair_corners", "unfold_pleats", "reconnect_bad_quads", "align_depth",
    "surface_adjacency", "fill_weight_phi", "fill_size_weight", "use_fill_data_weight", "fill_data_weight",
    "interconnect_lambda", "threads", "shade_smooth", "faces_mode", "sample_count",
)
#: drawn in the main part of the panels (what the result looks like); the method's own options
#: sit under "Advanced"
MAIN_OPTIONS = (
    "preset", "resolution", "target_faces", "edge_length", "leaf_size", "topology", "subdivision_levels",
    "shade_smooth", "faces_mode", "sample_count",
)
ADVANCED_OPTIONS = (
    "align", "align_depth", "rectify_iterations", "smooth_iterations", "project_subdivision",
    "reduce_singularities", "untangle", "repair_corners", "unfold_pleats", "reconnect_bad_quads",
    "surface_adjacency", "fill_weight_phi", "fill_size_weight", "use_fill_data_weight", "fill_data_weight", "interconnect_lambda", "threads",
)
#: resolution -> the property holding its value, and the density mode it means
DENSITY_PROPERTY = {"FACES": "target_faces", "EDGE": "edge_length", "LEAF": "leaf_size"}
DENSITY_MODE = {"FACES": "faces", "EDGE": "edge_length", "LEAF": "leaf_size"}
_applying_preset = False


def properties_of(option):
    """The property names holding API option ``option``."""
    return _SHAPED.get(option, (option,))


def api_value(holder, option):
    """The API value of one option, read from a holder of the properties."""
    if option == "target_faces":
        return holder.target_faces if holder.resolution == "FACES" else None
    if option == "fill_weights":
        phi = float(holder.fill_weight_phi)
        return (phi, 1.0 - phi)
    if option == "fill_data_weight":
        return float(holder.fill_data_weight) if holder.use_fill_data_weight else None
    return getattr(holder, option)


def property_values(option, value):
    """{property: value} that make api_value(holder, option) == value (used by presets)."""
    if option == "target_faces":
        return {"resolution": "LEAF"} if value is None else {"resolution": "FACES",
                                                             "target_faces": int(value)}
    if option == "fill_weights":
        return {"fill_weight_phi": float(value[0])}
    if option == "fill_data_weight":
        if value is None:
            return {"use_fill_data_weight": False}
        return {"use_fill_data_weight": True, "fill_data_weight": float(value)}
    return {option: value}


def same_value(a, b):
    """Equal, with floats compared at float32 precision (Blender stores floats as float32)."""
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None or isinstance(a, bool) or isinstance(b, bool):
            return a == b
        return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6)
    return a == b


def _preset_items():
    described = {
        "quality": "Recommended: fewest singularities and cleanest quads (optimised, then subdivided once onto the scan)",
        "detail": "Closest to the scan: the same optimisation at the full face count, no subdivision",
        "raw": "The paper's plain output, no optimisation",
    }
    items = [(name, name.title(), described.get(name, "Preset %r" % name)) for name in PRESETS]
    items.append(("custom", "Custom", "Options as set below"))
    return items


def _apply_preset(self, _context):
    global _applying_preset
    values = PRESETS.get(self.preset)
    if values is None:
        return
    _applying_preset = True
    try:
        for option, value in values.items():
            if option not in API_OPTIONS:
                continue  # an option the add-on does not show: api_options passes it on
            for name, prop_value in property_values(option, value).items():
                if not same_value(getattr(self, name), prop_value):
                    setattr(self, name, prop_value)
    finally:
        _applying_preset = False


def differs_from_preset(holder, preset):
    """True when some option of the preset has another value in the holder."""
    values = PRESETS.get(preset, {})
    return any(not same_value(api_value(holder, option), value)
               for option, value in values.items() if option in API_OPTIONS)


def _mark_custom(self, _context):
    if _applying_preset or self.preset == "custom":
        return
    if differs_from_preset(self, self.preset):
        self.preset = "custom"


def _density_update(resolution):
    """An update callback for a density value: setting it chooses its resolution (a value the
    user set is never silently ignored), then marks the preset custom as any option does."""

    def update(self, context):
        if self.resolution != resolution:
            self.resolution = resolution
        _mark_custom(self, context)

    return update


def _default(option):
    quality = PRESETS.get("quality", {})
    return quality.get(option, API_DEFAULTS.get(option))


def _option_flag(option, name, description):
    """The BoolProperty of an API flag: its quality-preset default, marking the preset custom."""
    return BoolProperty(name=name, default=bool(_default(option)), update=_mark_custom, description=description)


_ALIGN_TEXT = {
    "axis": ("Axis", "Split along the bounding box's longest axis (the paper's default)"),
    "adaptive": ("Adaptive", "Split along robust principal axes (paper section 5.1); the "
                 "singularity reduction keeps the quads' flow along the shape"),
    "adaptive_regular": ("Adaptive, Regular", "Split along robust principal axes; the singularity "
                         "reduction may cut across the flow for regular vertices and well-shaped quads"),
}
_TOPOLOGY_TEXT = {
    "sphere": ("Sphere (genus 0)", "One closed genus-0 piece, as in the paper"),
    "auto": ("From the Data", "Separate pieces, handles and dropped debris found from the points"),
}


def option_properties(density_follows=False):
    """A fresh dict of name -> bpy property for every meshing option (use as __annotations__).

    density_follows: editing a density value switches the resolution to it (the sidebar's
    settings; an operator decides from the properties set explicitly instead: density_of).
    """
    follow = _density_update if density_follows else (lambda _resolution: _mark_custom)
    fill_weights = _default("fill_weights") or (0.5, 0.5)
    data_weight = _default("fill_data_weight")
    return {
        "preset": EnumProperty(
            name="Preset", items=_preset_items(), default="quality", update=_apply_preset,
            description="Named option set; editing one of its options switches to Custom"),
        "resolution": EnumProperty(
            name="Density", default="FACES",
            items=[("FACES", "Face Count", "Aim for a number of quads, whatever the preset (met to "
                    "the nearest achievable count)"),
                   ("EDGE", "Edge Length", "Aim for a mean edge length in scene units (the face "
                    "count comes from the scan's surface, and more runs correct it when the mean "
                    "edge is more than 5% off)"),
                   ("LEAF", "Leaf Size", "Split the cloud until a leaf holds at most Leaf Size "
                    "points (the paper's k), counted at the final resolution")],
            update=_mark_custom, description="How the mesh density is chosen"),
        "target_faces": IntProperty(
            name="Target Faces", default=density.DEFAULT_TARGET_FACES, min=6,
            soft_max=200000, update=follow("FACES"),
            description="Number of quads of the result, whatever the preset (met to the nearest "
                        "achievable count)"),
        "edge_length": FloatProperty(
            name="Edge Length", default=0.1, min=1e-6, soft_min=1e-4, soft_max=10.0, step=1,
            precision=4, subtype="DISTANCE", unit="LENGTH", update=follow("EDGE"),
            description="Mean edge length of the result, in scene units (world space)"),
        "leaf_size": IntProperty(
            name="Leaf Size", default=_default("leaf_size"), min=1, soft_min=8, soft_max=5000,
            update=follow("LEAF"),
            description="Points per leaf of the paper's kd-tree (fewer: denser mesh), counted "
                        "at the final resolution so that every preset gives about the same faces"),
        "topology": EnumProperty(
            name="Topology", default=_default("topology"),
            items=[(mode,) + _TOPOLOGY_TEXT.get(mode, (mode.title(), mode))
                   for mode in api.TOPOLOGY_MODES],
            update=_mark_custom,
            description="One genus-0 piece, or the pieces and handles found in the points"),
        "align": EnumProperty(
            name="Alignment", default=_default("align"),
            items=[(mode,) + _ALIGN_TEXT.get(mode, (mode.title(), mode)) for mode in ALIGN_MODES],
            update=_mark_custom, description="How split planes are chosen"),
        "rectify_iterations": IntProperty(
            name="Rectify", default=_default("rectify_iterations"), min=0, max=1000,
            soft_max=20, update=_mark_custom,
            description="Rounds of tile rectification before interconnection"),
        "smooth_iterations": IntProperty(
            name="Smooth", default=_default("smooth_iterations"), min=0, max=1000, soft_max=50,
            update=_mark_custom,
            description="Rounds of constrained smoothing after the fill-up (moves vertices, "
                        "keeps the topology)"),
        "reduce_singularities": _option_flag(
            "reduce_singularities", "Reduce Singularities",
            "Edge rotations and diagonal collapses after the fill-up that raise the "
            "share of regular (valence-4) vertices and remove folded quads; the face "
            "count stays the one asked"),
        "untangle": _option_flag(
            "untangle", "Untangle Folds",
            "Find folded regions (faces facing against the scan's surface) before "
            "the smoothing and re-embed them, fold-free or with fewer folds; the topology "
            "is unchanged"),
        "repair_corners": _option_flag(
            "repair_corners", "Repair Corners",
            "Last, move the vertices of quads with a reflex or nearly flat corner "
            "along the scan until the quads around them are well shaped"),
        "unfold_pleats": _option_flag(
            "unfold_pleats", "Unfold Pleats",
            "With Untangle Folds, last: where quads are left with a bad corner, relax "
            "the folds and steep pleats at them on the scan in larger regions and repair "
            "the corners again, keeping that result if it has fewer bad quads"),
        "reconnect_bad_quads": _option_flag(
            "reconnect_bad_quads", "Reconnect Bad Quads",
            "Last: where quads keep a bad corner, rotate their edges and repair the "
            "corners around, keeping a rotation if fewer quads are bad and no more are "
            "folded; the face count and the topology are kept"),
        "surface_adjacency": _option_flag(
            "surface_adjacency", "Join Along the Surface",
            "Join the mesh only where the points are neighbours along the scanned surface, not "
            "merely near in space, so that no quads web across a gap (two ears, both sides of a "
            "thin part)"),
        "subdivision_levels": IntProperty(
            name="Subdivision", default=_default("subdivision_levels"), min=0, max=3,
            update=_mark_custom, description="Catmull-Clark levels at the end (each: 4x faces)"),
        "project_subdivision": _option_flag(
            "project_subdivision", "Project Subdivision onto Scan",
            "Move the vertices added by subdivision onto a local fit of the nearest "
            "points (detail from the scan) instead of only rounding the base mesh"),
        "align_depth": IntProperty(
            name="Alignment Depth", default=_default("align_depth"), min=0, max=16,
            update=_mark_custom,
            description="Adaptive alignments only: kd-tree nodes down to this depth (root 0) may "
                        "take their own robust principal axes where their shape differs"),
        "fill_weight_phi": FloatProperty(
            name="Fill Edge-Length Weight", default=float(fill_weights[0]), min=0.0, max=1.0,
            step=5, precision=3, update=_mark_custom,
            description="lambda_phi of the fill-up objective (paper Eq. 5): weight of the "
                        "edge-length term; the angle term gets 1 minus this (lambda_theta)"),
        "fill_size_weight": FloatProperty(
            name="Fill Size Weight", default=float(_default("fill_size_weight")), min=0.0,
            max=100.0, soft_max=5.0, step=10, precision=2, update=_mark_custom,
            description="Keeps the last fill-up quads from spanning wide gaps (a size term "
                        "beyond the paper; 0: the paper's objective)"),
        "use_fill_data_weight": BoolProperty(
            name="Set Fill Data Weight", default=data_weight is not None, update=_mark_custom,
            description="Off: the default data weight (0, the paper's objective, with Sphere "
                        "topology; 1 with From the Data). On: use Fill Data Weight"),
        "fill_data_weight": FloatProperty(
            name="Fill Data Weight", default=1.0 if data_weight is None else float(data_weight),
            min=0.0, max=100.0, soft_max=5.0, step=10, precision=2, update=_mark_custom,
            description="Weight of the fill-up's data term: quads far from every point close "
                        "last (used when Set Fill Data Weight is on)"),
        "interconnect_lambda": FloatProperty(
            name="Interconnect Lambda", default=float(_default("interconnect_lambda")),
            min=1.0, max=10.0, step=10, precision=2, update=_mark_custom,
            description="The lambda of the interconnection's lambda*m distance threshold"),
        "threads": IntProperty(
            name="Threads", default=_default("threads"), min=0, max=64, update=_mark_custom,
            description="Threads for the kd-tree and the leaf fits; 0: all cores (the result "
                        "is the same for every count)"),
        "shade_smooth": BoolProperty(
            name="Shade Smooth", default=True,
            description="Shade the result smooth (off: flat, one normal per quad)"),
        "faces_mode": EnumProperty(
            name="Meshes with Faces", default="SAMPLE",
            items=[("SAMPLE", "Sample Surface", "Scatter Sample Count points over the faces"),
                   ("VERTICES", "Use Vertices", "Use the mesh's vertices as the point cloud")],
            description="What to use as points when a selected mesh has faces"),
        "sample_count": IntProperty(
            name="Sample Count", default=20000, min=100, soft_max=2000000,
            description="Points scattered over the surface of a mesh with faces"),
    }


def api_options(settings, is_set=None) -> dict:
    """The keyword arguments of scanquad.quad_mesh for an object holding the options.

    is_set(name) -> bool, when given (an operator's ``properties.is_property_set``), lets the
    preset decide every preset option none of whose properties was set explicitly, so
    ``bpy.ops.object.scanquad_mesh(preset="raw")`` means the raw preset. A preset option the
    add-on has no property for is passed on as the preset says.
    """
    options = {option: api_value(settings, option) for option in API_OPTIONS}
    preset = PRESETS.get(settings.preset)
    if preset is not None:
        for option, value in preset.items():
            if option not in API_OPTIONS:
                options[option] = value
            elif is_set is not None and not any(is_set(name) for name in properties_of(option)):
                options[option] = value
    return options


def density_of(holder, is_set=None):
    """(mode, value, [lines]) of the density: a mode of density.MODES, its value, and a line for
    every density value that was set explicitly but is not used.

    Without is_set, or when ``resolution`` was set explicitly, the resolution decides. Else a
    density value set explicitly decides (``bpy.ops.object.scanquad_mesh(target_faces=8000)``
    means 8000 faces): the first set of Target Faces, Edge Length and Leaf Size.
    """
    resolution = holder.resolution
    given = [key for key, name in DENSITY_PROPERTY.items() if is_set is not None and is_set(name)]
    if is_set is not None and not is_set("resolution") and given:
        resolution = given[0]
    unused = ["%s=%s was not used: the density is set by %s (resolution=%r)" % (
        DENSITY_PROPERTY[key], _shown(getattr(holder, DENSITY_PROPERTY[key])),
        DENSITY_PROPERTY[resolution], resolution) for key in given if key != resolution]
    return DENSITY_MODE[resolution], getattr(holder, DENSITY_PROPERTY[resolution]), unused


def _shown(value):
    return "%g" % value if isinstance(value, float) else str(value)


def copy_options(source, target, density_in_use_only=False):
    """Copy every option from one holder (settings or operator properties) to another; with
    density_in_use_only, of the density values only the one the resolution uses (so that the
    others do not count as set explicitly)."""
    for name in OPTION_NAMES:
        if density_in_use_only and name in DENSITY_PROPERTY.values() \
                and name != DENSITY_PROPERTY[source.resolution]:
            continue
        setattr(target, name, getattr(source, name))


class SCANQUAD_PG_settings(bpy.types.PropertyGroup):
    """ScanQuad's sidebar settings (Scene.scanquad) and the last Check Mesh result."""

    __annotations__ = dict(
        option_properties(density_follows=True),
        check_object=StringProperty(name="Checked Object"),
        check_result=StringProperty(name="Check Result", description="JSON of check_mesh"),
    )
