"""The Blender operators: Point Cloud to Quad Mesh, and Check Mesh.

Geometry moves with foreach_get/foreach_set and numpy. In the UI the native work runs on a
Python thread polled by a modal timer; the thread never touches bpy, its progress callback only
stores (stage, fraction) and returns the cancel flag. In background mode, and on redo from the
Adjust Last Operation panel, the same work runs synchronously in execute().
"""

import json
import threading
import time

import bpy
import numpy as np
from bpy.props import BoolProperty

from . import api, meshcheck, props

POINT_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META", "POINTCLOUD"}
_SAMPLE_SEED = 0

#: what the sidebar shows while a modal run is going on (written on the main thread only)
RUN_STATE = {"running": False, "text": "", "fraction": 0.0}
_ACTIVE_WORKERS = set()
#: the last run's results, one dict per source: name, object (result name or None), error,
#: report (the API's report dict), seconds (wall time of quad_mesh)
LAST_RESULTS = []
#: the ModalRun objects now running (at most one: the operator's poll refuses a second)
RUNNING = []


def cancel_all():
    """Ask every running worker to stop (used by unregister)."""
    for worker in list(_ACTIVE_WORKERS):
        worker.cancel = True
    _ACTIVE_WORKERS.clear()
    RUNNING.clear()
    RUN_STATE.update(running=False, text="", fraction=0.0)


# ------------------------------------------------------------------------ reading geometry

def _vertex_array(collection, name="co"):
    out = np.empty(len(collection) * 3, dtype=np.float32)
    collection.foreach_get(name, out)
    return out.reshape(-1, 3)


def _sample_surface(mesh, co, count):
    """count points scattered uniformly (by area) over the mesh's faces, seeded for
    repeatable results."""
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", tris)
    a, b, c = (co[tris[i::3]].astype(np.float64) for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    total = area.sum()
    if not np.isfinite(total) or total <= 0:
        raise ValueError("its faces have no area to sample; set Meshes with Faces to "
                         "Use Vertices")
    rng = np.random.default_rng(_SAMPLE_SEED)
    pick = rng.choice(len(area), size=count, p=area / total)
    r1 = np.sqrt(rng.random(count))[:, None]
    r2 = rng.random(count)[:, None]
    return (1 - r1) * a[pick] + r1 * (1 - r2) * b[pick] + r1 * r2 * c[pick]


def _instanced_point_clouds(obj, depsgraph):
    """Points of point-cloud geometry that geometry nodes made on obj, in obj's local space."""
    chunks = []
    inverse = np.array(obj.matrix_world.inverted(), dtype=np.float64)
    for inst in depsgraph.object_instances:
        other = inst.object
        parent = inst.parent if inst.is_instance else None
        owner = parent.original if parent is not None else other.original
        if other.type != "POINTCLOUD" or owner != obj:
            continue
        pts = _vertex_array(other.data.points).astype(np.float64)
        to_local = inverse @ np.array(inst.matrix_world, dtype=np.float64)
        chunks.append(pts @ to_local[:3, :3].T + to_local[:3, 3])
    return np.concatenate(chunks) if chunks else np.empty((0, 3))


def object_points(obj, depsgraph, faces_mode="SAMPLE", sample_count=20000):
    """#P by 3 points of the evaluated object (modifiers, geometry nodes) in its local space.

    Raises ValueError with the reason when the object has no usable points.
    """
    if obj.type not in POINT_TYPES:
        kind = obj.type.lower().replace("_", " ")
        raise ValueError("%s %s has no points; select meshes, curves or point clouds"
                         % ("an" if kind[:1] in "aeiou" else "a", kind))
    evaluated = obj.evaluated_get(depsgraph)
    if obj.type == "POINTCLOUD":
        points = _vertex_array(evaluated.data.points)
    else:
        points = _mesh_points(evaluated, faces_mode, sample_count)
    if len(points) == 0:
        points = _instanced_point_clouds(obj, depsgraph)
    if len(points) == 0:
        raise ValueError("it has no vertices")
    return points


def _mesh_points(evaluated, faces_mode, sample_count):
    data = evaluated.data
    if isinstance(data, bpy.types.Mesh) and (len(data.polygons) == 0 or faces_mode != "SAMPLE"):
        return _vertex_array(data.vertices)  # the evaluated mesh itself: no copy
    mesh = evaluated.to_mesh()
    try:
        if mesh is None:
            return np.empty((0, 3), dtype=np.float32)
        co = _vertex_array(mesh.vertices)
        if len(mesh.polygons) and faces_mode == "SAMPLE":
            return _sample_surface(mesh, co, sample_count)
        return co
    finally:
        evaluated.to_mesh_clear()


# ------------------------------------------------------------------------ writing results

_LOOP_TOTAL_WRITABLE = not bpy.types.MeshPolygon.bl_rna.properties["loop_total"].is_readonly


def mesh_from_quads(name, vertices, quads):
    """A new mesh datablock from #V by 3 vertices and #F by 4 quads."""
    quads = np.ascontiguousarray(quads, dtype=np.int32).reshape(-1, 4)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(vertices))
    mesh.vertices.foreach_set("co", np.asarray(vertices, dtype=np.float32).ravel())
    mesh.loops.add(quads.size)
    mesh.loops.foreach_set("vertex_index", quads.ravel())
    mesh.polygons.add(len(quads))
    mesh.polygons.foreach_set("loop_start", np.arange(0, quads.size, 4, dtype=np.int32))
    if _LOOP_TOTAL_WRITABLE:  # Blender < 4.0 stores sizes; newer ones derive them
        mesh.polygons.foreach_set("loop_total", np.full(len(quads), 4, dtype=np.int32))
    mesh.update(calc_edges=True)
    return mesh


def mesh_arrays(mesh):
    """(#V by 3 float32 vertices, #C corner vertex indices, #F face sizes) of a mesh."""
    corners = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", corners)
    sizes = np.empty(len(mesh.polygons), dtype=np.int32)
    mesh.polygons.foreach_get("loop_total", sizes)
    return _vertex_array(mesh.vertices), corners, sizes


def add_result_object(context, source, vertices, quads):
    """"<source>_quads" in the source's collections, with its parent and transform."""
    name = source.name + "_quads"
    obj = bpy.data.objects.new(name, mesh_from_quads(name, vertices, quads))
    collections = source.users_collection or (context.scene.collection,)
    for collection in collections:
        collection.objects.link(obj)
    obj.parent = source.parent
    obj.parent_type = source.parent_type
    obj.parent_bone = source.parent_bone
    obj.matrix_parent_inverse = source.matrix_parent_inverse.copy()
    obj.rotation_mode = source.rotation_mode
    obj.matrix_basis = source.matrix_basis.copy()
    return obj


# ------------------------------------------------------------------------ the work

class Job:
    """One source object: its points in, its mesh (or the reason it failed) out."""

    def __init__(self, name, points):
        self.name = name
        self.points = points
        self.mesh = None
        self.error = None
        self.seconds = 0.0


class Worker:
    """Meshes the jobs one after another; run() on a thread or directly. No bpy in here."""

    def __init__(self, jobs, options):
        self.jobs = jobs
        self.options = options
        self.cancel = False
        self.cancelled = False
        self.index = 0
        self.stage = "starting"
        self.fraction = 0.0
        self.thread = None

    def start(self):
        self.thread = threading.Thread(target=self.run, name="scanquad-worker", daemon=True)
        self.thread.start()

    def done(self):
        return self.thread is None or not self.thread.is_alive()

    def progress(self, stage, fraction):
        self.stage = str(stage)
        self.fraction = float(fraction)
        return not self.cancel

    def overall(self):
        return min(1.0, (self.index + max(0.0, min(self.fraction, 1.0))) / max(len(self.jobs), 1))

    def run(self):
        for index, job in enumerate(self.jobs):
            if self.cancel:
                self.cancelled = True
                return
            self.index, self.stage, self.fraction = index, "starting", 0.0
            start = time.perf_counter()
            try:
                job.mesh = api.quad_mesh(job.points, progress=self.progress, **self.options)
            except api.Cancelled:
                self.cancelled = True
                return
            except Exception as exc:  # every native or validation error becomes a report
                job.error = str(exc) or exc.__class__.__name__
            job.seconds = time.perf_counter() - start
            job.points = None  # free the memory early


def collect_jobs(objects, depsgraph, settings):
    """([Job], [error lines]) for the objects: reading geometry happens here, on the main
    thread."""
    jobs, errors = [], []
    for obj in objects:
        try:
            points = object_points(obj, depsgraph, settings.faces_mode, settings.sample_count)
        except ValueError as exc:
            errors.append("%s: %s" % (obj.name, exc))
            continue
        jobs.append(Job(obj.name, points))
    return jobs, errors


def native_problem():
    """None when the compiled core loads, else the full explanation for a report."""
    status = api.native_status()
    if status["ok"]:
        return None
    return ("ScanQuad's compiled core cannot be loaded. Running Python %s needs %s; found: %s. "
            "%s" % (status["python"], status["expected_file"],
                    ", ".join(status["found_files"]) or "nothing", status["error"] or ""))


def _summary(job, options=None):
    """'Bunny: 12,346 quads in 0.41 s', plus the genus and the pieces found with topology
    "auto"."""
    faces = len(job.mesh.quads)
    report = job.mesh.report
    seconds = report.get("seconds", {}).get("total", job.seconds)
    line = "%s: %s quads in %.2f s" % (job.name, format(faces, ","), seconds)
    if (options or {}).get("topology") == "auto":
        line += ", " + topology_text(report)
    return line


def topology_text(report):
    """'genus 1, 2 pieces' (and what was dropped) from a report."""
    components = report.get("components", 1)
    text = "genus %s, %d piece%s" % (report.get("genus", "?"), components,
                                     "" if components == 1 else "s")
    dropped = report.get("pieces_dropped", 0)
    if dropped:
        text += " (%d dropped as debris, %s points)" % (
            dropped, format(report.get("debris_points", 0), ","))
    return text


# ------------------------------------------------------------------------ the operators

def prepare_worker(context, holder, report, is_set=None):
    """A Worker for the selected objects (geometry read here, on the main thread), or None
    when there is nothing to do; problems go to report(type_set, text)."""
    problem = native_problem()
    if problem:
        report({"ERROR"}, problem)
        return None
    depsgraph = context.evaluated_depsgraph_get()
    objects = sorted(context.selected_objects, key=lambda o: o.name)
    jobs, errors = collect_jobs(objects, depsgraph, holder)
    for line in errors:
        report({"ERROR"}, line)
    if not jobs:
        return None
    return Worker(jobs, props.api_options(holder, is_set))


def finish_results(context, worker, report):
    """Add "<name>_quads" for every job that succeeded, report a line per object, select the
    results. Returns the operator's result set."""
    results = []
    LAST_RESULTS.clear()
    for job in worker.jobs:
        source = bpy.data.objects.get(job.name)
        if job.error is None and source is None:
            job.error = "the object was removed while it was being meshed"
        entry = {"name": job.name, "object": None, "error": job.error,
                 "report": job.mesh.report if job.mesh is not None else None,
                 "seconds": job.seconds, "options": dict(worker.options),
                 "faces": len(job.mesh.quads) if job.mesh is not None else 0,
                 "vertices": len(job.mesh.vertices) if job.mesh is not None else 0}
        LAST_RESULTS.append(entry)
        if job.error is not None:
            report({"ERROR"}, "%s: %s" % (job.name, job.error))
            continue
        results.append(add_result_object(context, source, job.mesh.vertices, job.mesh.quads))
        entry["object"] = results[-1].name
        report({"INFO"}, _summary(job, worker.options))
        for warning in job.mesh.report.get("warnings", ()):
            report({"WARNING"}, "%s: %s" % (job.name, warning))
    if not results:
        return {"CANCELLED"}
    for obj in context.selected_objects:
        obj.select_set(False)
    for obj in results:
        obj.select_set(True)
    context.view_layer.objects.active = results[-1]
    return {"FINISHED"}


class ModalRun:
    """One run in the UI: the worker thread, the timer, the status bar and the panel's progress.

    Kept apart from the Operator so that tests can drive it headless: tick() is what the
    operator's modal() does on each timer event, cancel() what it does on Esc.
    """

    def __init__(self, worker, report):
        self.worker = worker
        self.report = report
        self.timer = None

    def start(self, context):
        wm = context.window_manager
        _ACTIVE_WORKERS.add(self.worker)
        RUNNING.append(self)
        self.worker.start()
        self.timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 1000)
        self.show_progress(context)

    def tick(self, context):
        if not self.worker.done():
            self.show_progress(context)
            return {"RUNNING_MODAL"}
        self.stop(context)
        if self.worker.cancelled:
            return {"CANCELLED"}
        return finish_results(context, self.worker, self.report)

    def cancel(self, context):
        """Stop the worker and leave the scene as it was (nothing has been added yet)."""
        self.worker.cancel = True
        if self.worker.thread is not None:
            self.worker.thread.join(timeout=0.5)
        was_running = self in RUNNING
        self.stop(context)
        if was_running:
            self.report({"WARNING"}, "ScanQuad cancelled; nothing was added")
        return {"CANCELLED"}

    def show_progress(self, context):
        worker = self.worker
        job = worker.jobs[min(worker.index, len(worker.jobs) - 1)]
        overall = worker.overall()
        text = "ScanQuad: %s (%d/%d) - %s %d%%   Esc to cancel" % (
            job.name, worker.index + 1, len(worker.jobs), worker.stage.replace("_", " "),
            round(100 * worker.fraction))
        RUN_STATE.update(running=True, text=text, fraction=overall)
        if context.workspace is not None:
            context.workspace.status_text_set(text)
        context.window_manager.progress_update(int(1000 * overall))
        _redraw_sidebars(context)

    def stop(self, context):
        _ACTIVE_WORKERS.discard(self.worker)
        if self in RUNNING:
            RUNNING.remove(self)
        wm = context.window_manager
        if self.timer is not None:
            wm.event_timer_remove(self.timer)
            self.timer = None
            wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        RUN_STATE.update(running=False, text="", fraction=0.0)
        _redraw_sidebars(context)


class OBJECT_OT_scanquad_mesh(bpy.types.Operator):
    """Turn every selected object's points into a watertight quad-only mesh "<name>_quads\""""

    bl_idname = "object.scanquad_mesh"
    bl_label = "Point Cloud to Quad Mesh"
    bl_options = {"REGISTER", "UNDO"}

    __annotations__ = dict(
        props.option_properties(),
        show_advanced=BoolProperty(
            name="Advanced", default=False,
            description="Show the advanced options (fill-up weights, interconnection, "
                        "alignment depth, threads)"),
    )

    _run = None

    @classmethod
    def poll(cls, context):
        if RUN_STATE["running"]:
            cls.poll_message_set("ScanQuad is already meshing; press Esc to cancel it")
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode")
            return False
        if not context.selected_objects:
            cls.poll_message_set("Select the point-cloud objects to mesh")
            return False
        return True

    def draw(self, context):
        # The redo panel re-runs the operator on any change there, this toggle too (same
        # options, so the same result).
        draw_options(self.layout, self)
        box = self.layout.box()
        box.prop(self, "show_advanced", emboss=False,
                 icon="TRIA_DOWN" if self.show_advanced else "TRIA_RIGHT")
        if self.show_advanced:
            draw_advanced_options(box, self)

    def _worker(self, context):
        return prepare_worker(context, self, self.report, self.properties.is_property_set)

    def execute(self, context):
        """Synchronous: background mode, scripts, and redo from Adjust Last Operation."""
        worker = self._worker(context)
        if worker is None:
            return {"CANCELLED"}
        worker.run()
        if worker.cancelled:
            return {"CANCELLED"}
        return finish_results(context, worker, self.report)

    def invoke(self, context, event):
        if bpy.app.background:
            return self.execute(context)
        worker = self._worker(context)
        if worker is None:
            return {"CANCELLED"}
        self._run = ModalRun(worker, self.report)
        self._run.start(context)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC" and event.value == "PRESS":
            return self._run.cancel(context)
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        return self._run.tick(context)

    def cancel(self, context):
        """Blender calls this when it tears the modal operator down (file load, quit)."""
        if self._run is not None:
            self._run.cancel(context)


def _redraw_sidebars(context):
    screen = context.screen
    for area in screen.areas if screen is not None else ():
        if area.type == "VIEW_3D":
            area.tag_redraw()


def draw_options(layout, holder):
    """The main option widgets, for the sidebar (Scene settings) and the redo panel
    (operator); the others are drawn by draw_advanced_options."""
    layout.use_property_split = True
    layout.use_property_decorate = False
    layout.prop(holder, "preset")
    layout.prop(holder, "resolution")
    layout.prop(holder, "target_faces" if holder.resolution == "FACES" else "leaf_size")
    layout.prop(holder, "topology")
    layout.prop(holder, "align")
    col = layout.column(align=True)
    col.prop(holder, "rectify_iterations")
    col.prop(holder, "smooth_iterations")
    layout.prop(holder, "reduce_singularities")
    layout.prop(holder, "untangle")
    layout.prop(holder, "repair_corners")
    col = layout.column(align=True)
    col.prop(holder, "subdivision_levels")
    row = col.row()
    row.active = holder.subdivision_levels > 0
    row.prop(holder, "project_subdivision")
    layout.prop(holder, "faces_mode")
    row = layout.row()
    row.active = holder.faces_mode == "SAMPLE"
    row.prop(holder, "sample_count")


def draw_advanced_options(layout, holder):
    """Pleat unfolding, bad-quad reconnection, fill-up weights, interconnection, alignment depth, threads."""
    layout.use_property_split = True
    layout.use_property_decorate = False
    row = layout.row()
    row.active = holder.untangle  # a second untangling: only with the first
    row.prop(holder, "unfold_pleats")
    layout.prop(holder, "reconnect_bad_quads")
    row = layout.row()
    row.active = holder.align != "axis"  # only the adaptive alignments read it
    row.prop(holder, "align_depth")
    col = layout.column(align=True)
    col.prop(holder, "fill_weight_phi")
    col.label(text="Angle weight (theta): %.3f" % (1.0 - holder.fill_weight_phi))
    layout.prop(holder, "fill_size_weight")
    col = layout.column(align=True)
    col.prop(holder, "use_fill_data_weight")
    row = col.row()
    row.active = holder.use_fill_data_weight
    row.prop(holder, "fill_data_weight")
    layout.prop(holder, "interconnect_lambda")
    layout.prop(holder, "threads")


def check_object_mesh(obj, depsgraph):
    """check_mesh's dict for the evaluated mesh of obj (native for quad meshes, else numpy)."""
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        vertices, corners, sizes = mesh_arrays(mesh)
    finally:
        evaluated.to_mesh_clear()
    if len(sizes) and np.all(sizes == 4) and native_problem() is None:
        result = dict(api.check_mesh(vertices, corners.reshape(-1, 4)))
        result["checked_by"] = "native"
        return result
    result = meshcheck.check_polygons(vertices, corners, sizes)
    if native_problem() is None:  # the exact test is native: any polygons, fanned into triangles
        result["self_intersections"] = api.self_intersections(vertices, corners, sizes=sizes)
    return result


class OBJECT_OT_scanquad_check_mesh(bpy.types.Operator):
    """Check the active mesh: closed, manifold, oriented, quads only, genus, components, self-intersections"""

    bl_idname = "object.scanquad_check_mesh"
    bl_label = "Check Mesh"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.type not in {"MESH", "CURVE", "SURFACE", "FONT", "META"}:
            cls.poll_message_set("Make a mesh object active")
            return False
        return True

    def execute(self, context):
        obj = context.active_object
        try:
            result = check_object_mesh(obj, context.evaluated_depsgraph_get())
        except Exception as exc:  # a broken mesh must not take Blender down
            self.report({"ERROR"}, "%s: cannot check the mesh: %s" % (obj.name, exc))
            return {"CANCELLED"}
        settings = context.scene.scanquad
        settings.check_object = obj.name
        settings.check_result = json.dumps(_jsonable(result))
        self.report({"INFO"}, "%s: %s" % (obj.name, check_summary(result)))
        return {"FINISHED"}


def _jsonable(result):
    out = {}
    for key, value in result.items():
        if isinstance(value, (np.generic,)):
            value = value.item()
        if isinstance(value, dict):
            value = {str(k): (v.item() if isinstance(v, np.generic) else v)
                     for k, v in value.items()}
        out[key] = value
    return out


def check_summary(result):
    """One line: 'closed, manifold, oriented, quads only, genus 0, 1 component' and, when known,
    ', 0 self-intersecting face pairs'."""
    words = [
        "closed" if result.get("watertight") else "open",
        "manifold" if result.get("manifold") else "non-manifold",
        "oriented" if result.get("oriented") else "not oriented",
        "quads only" if result.get("quads_only") else "not quads only",
    ]
    if result.get("genus") is not None:
        words.append("genus %d" % result["genus"])
    components = result.get("components")
    if components is not None:
        words.append("%d component%s" % (components, "" if components == 1 else "s"))
    crossing = result.get("self_intersections")
    if crossing is not None:
        words.append("%d self-intersecting face pair%s" % (crossing, "" if crossing == 1 else "s"))
    return ", ".join(words)


def menu_func(self, _context):
    self.layout.operator(OBJECT_OT_scanquad_mesh.bl_idname, icon="MOD_REMESH")
