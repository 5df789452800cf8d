"""View3D > Sidebar > ScanQuad: options, the button, progress, and Check Mesh."""

import json
import textwrap
import time

import bpy

from . import api, operators, props

_STATUS_CACHE = {"time": -1e9, "status": None}


def cached_native_status(max_age=2.0):
    """native_status(), re-checked at most every max_age seconds (panels redraw often)."""
    now = time.monotonic()
    if _STATUS_CACHE["status"] is None or now - _STATUS_CACHE["time"] > max_age:
        _STATUS_CACHE.update(time=now, status=api.native_status())
    return _STATUS_CACHE["status"]


def _wrapped(layout, text, width=42, icon="NONE"):
    lines = textwrap.wrap(text, width, break_long_words=False, break_on_hyphens=False)
    for index, line in enumerate(lines or [""]):
        layout.label(text=line, icon=icon if index == 0 else "NONE")


class ScanQuadPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "ScanQuad"


def draw_native_problem(layout, status):
    """Exactly what is wrong with the compiled module and how to fix it."""
    box = layout.box()
    box.alert = True
    box.label(text="Compiled core not loaded", icon="ERROR")
    col = box.column(align=True)
    col.label(text="Running: Python %s (Blender %s)" % (status["python"],
                                                       bpy.app.version_string))
    col.label(text="Needs: %s" % status["expected_file"])
    found = ", ".join(status["found_files"]) or "nothing"
    _wrapped(col, "Found: %s" % found)
    col.separator()
    col.label(text="Build it from the ScanQuad source:")
    col.label(text="bash blender_scripts/setup.sh")
    if status["error"]:
        col.separator()
        _wrapped(col, status["error"])


class VIEW3D_PT_scanquad(ScanQuadPanel, bpy.types.Panel):
    bl_label = "ScanQuad"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.scanquad
        status = cached_native_status()
        if not status["ok"]:
            draw_native_problem(layout, status)
        operators.draw_options(layout.column(), settings)
        layout.separator()
        draw_run(layout, context, settings)


def draw_run(layout, context, settings):
    """The button, or the progress of the run going on."""
    state = operators.RUN_STATE
    if state["running"]:
        box = layout.box()
        if hasattr(box, "progress"):  # Blender 4.0+
            box.progress(factor=state["fraction"], type="BAR",
                         text="%d%%" % round(100 * state["fraction"]))
        _wrapped(box, state["text"].replace("ScanQuad: ", ""), icon="TIME")
        return
    count = sum(1 for obj in context.selected_objects if obj.type in operators.POINT_TYPES)
    row = layout.row()
    row.scale_y = 1.4
    op = row.operator(operators.OBJECT_OT_scanquad_mesh.bl_idname, icon="MOD_REMESH")
    props.copy_options(settings, op)
    layout.label(text="%d object%s selected" % (count, "" if count == 1 else "s"))


class VIEW3D_PT_scanquad_advanced(ScanQuadPanel, bpy.types.Panel):
    bl_label = "Advanced"
    bl_parent_id = "VIEW3D_PT_scanquad"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        operators.draw_advanced_options(self.layout.column(), context.scene.scanquad)


def result_lines(entry):
    """[(text, icon)] describing one object of the last run (operators.LAST_RESULTS)."""
    if entry.get("error"):
        return [("%s: %s" % (entry["name"], entry["error"]), "ERROR")]
    report = entry.get("report") or {}
    options = entry.get("options") or {}
    seconds = report.get("seconds", {}).get("total", entry.get("seconds", 0.0))
    lines = [("%s -> %s" % (entry["name"], entry.get("object") or "-"), "OBJECT_DATA"),
             ("%s quads, %s vertices, %.2f s" % (format(entry.get("faces", 0), ","),
                                                 format(entry.get("vertices", 0), ","),
                                                 seconds), "NONE")]
    if options.get("topology") == "auto" or report.get("components", 1) != 1 \
            or report.get("genus", 0) != 0:
        lines.append(("Topology: " + operators.topology_text(report), "NONE"))
    bridges = report.get("bridges") or {}
    if bridges.get("merged") or bridges.get("split"):
        lines.append(("Bridges: %d merged (handles), %d split"
                      % (bridges.get("merged", 0), bridges.get("split", 0)), "NONE"))
    opt = report.get("optimisation") or {}
    moves = [(opt.get(key, 0), word) for key, word in (
        ("singularity_rotations", "rotations"), ("singularity_collapses", "collapses"),
        ("singularity_doublets", "doublets"))]
    if opt.get("singularity_unfolded", 0) > 0:
        moves.append((opt["singularity_unfolded"], "folded quads removed"))
    if any(count for count, _ in moves):
        lines.append(("Singularities: " + ", ".join("%d %s" % m for m in moves), "NONE"))
    if opt.get("untangled_regions"):
        lines.append(("Folds untangled: %d regions (%d folded quads found)"
                      % (opt["untangled_regions"], opt.get("folded_faces", 0)), "NONE"))
    if opt.get("unfolded_regions"):
        lines.append(("Pleats unfolded: %d regions" % opt["unfolded_regions"], "NONE"))
    if opt.get("reconnected_edges"):
        lines.append(("Bad quads reconnected: %d edge rotations" % opt["reconnected_edges"], "NONE"))
    if opt.get("corners_bad_before"):
        lines.append(("Poor corners mended: %d of %d quads"
                      % (opt["corners_bad_before"] - opt.get("corners_bad_after", 0),
                         opt["corners_bad_before"]), "NONE"))
    reverted = [(opt.get(key, 0), word) for key, word in (
        ("smoothing_reverted", "smoothing"), ("subdivision_reverted", "subdivision"))]
    if any(count for count, _ in reverted):
        lines.append(("Moves undone (folds): " + ", ".join(
            "%s %d" % (word, count) for count, word in reverted), "NONE"))
    if report.get("fillup_unsupported"):
        lines.append(("%d fill-up quads far from the points" % report["fillup_unsupported"],
                      "NONE"))
    fallbacks = sum(int(v) for v in (report.get("fallbacks") or {}).values())
    if fallbacks:
        lines.append(("Fallbacks used: %d" % fallbacks, "NONE"))
    if report.get("points_dropped"):
        lines.append(("%s non-finite points dropped" % format(report["points_dropped"], ","),
                      "NONE"))
    for warning in report.get("warnings", ()):
        lines.append((warning, "ERROR"))
    return lines


class VIEW3D_PT_scanquad_result(ScanQuadPanel, bpy.types.Panel):
    bl_label = "Last Result"
    bl_parent_id = "VIEW3D_PT_scanquad"

    @classmethod
    def poll(cls, context):
        return bool(operators.LAST_RESULTS)

    def draw(self, context):
        for entry in operators.LAST_RESULTS:
            box = self.layout.box()
            box.alert = bool(entry.get("error"))
            col = box.column(align=True)
            for text, icon in result_lines(entry):
                _wrapped(col, text, icon=icon)


class VIEW3D_PT_scanquad_check(ScanQuadPanel, bpy.types.Panel):
    bl_label = "Check Mesh"
    bl_parent_id = "VIEW3D_PT_scanquad"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.scanquad
        layout.operator(operators.OBJECT_OT_scanquad_check_mesh.bl_idname, icon="CHECKMARK")
        if not settings.check_result:
            return
        try:
            result = json.loads(settings.check_result)
        except ValueError:
            return
        box = layout.box()
        box.label(text=settings.check_object, icon="OBJECT_DATA")
        col = box.column(align=True)
        for key, label in (("watertight", "Closed"), ("manifold", "Manifold"),
                           ("oriented", "Oriented"), ("outward", "Outward"),
                           ("quads_only", "Quads only")):
            ok = bool(result.get(key))
            col.label(text="%s: %s" % (label, "yes" if ok else "no"),
                      icon="CHECKMARK" if ok else "X")
        genus = result.get("genus")
        col.label(text="Genus: %s" % ("-" if genus is None else genus))
        col.label(text="Components: %s" % result.get("components", "-"))
        crossing = result.get("self_intersections")
        col.label(text="Self-intersections: %s" % ("-" if crossing is None else format(crossing, ",")),
                  icon="NONE" if crossing is None else ("CHECKMARK" if crossing == 0 else "ERROR"))
        col.label(text="%s vertices, %s faces, %s edges" % tuple(
            format(result.get(key, 0), ",") for key in ("vertices", "faces", "edges")))
