"""The hostile inputs of tests/HOSTILE_INPUTS.md that a Blender object can carry, run through
object.scanquad_mesh inside a real Blender (issue 7, item 5).

All of them are selected together with good objects and meshed by one operator call; then:
Blender is still responsive, every source is byte-for-byte unchanged, every unusable object got
exactly one WARNING naming it and saying why (a warning: the others were meshed, so a script gets
no exception), the usable ones got a result passing check_mesh (and a WARNING where points were
dropped), and nothing partial was left for the failed ones. Then the
cancel path is driven at every stage name, synchronously (the operator's execute) and modally (the
ModalRun that the operator's modal() forwards to, with Esc), and must leave nothing behind.

Blender vertices are float32, so some rows differ from the numpy table: see "## In Blender" in
tests/HOSTILE_INPUTS.md.
"""

import threading
import time

import bpy
import numpy as np
import pytest

import scanquad
from conftest import QUICK, assert_closed_quads, make_cloud, mesh_arrays, select, sphere_points
from scanquad import operators

OPERATOR = operators.OBJECT_OT_scanquad_mesh
PIPELINE_STAGES = ("input", "kdtree", "leaf_fit", "tiles", "orient_tiles", "interconnect", "fillup", "orient")


def _unit_sphere(count, seed=1):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(count, 3))
    return p / np.linalg.norm(p, axis=1)[:, None]


def _nan_inf_cloud():
    p = _unit_sphere(3000)
    p[::10, 0] = np.nan
    p[5::10, 1] = np.inf
    p[7::50, 2] = -np.inf
    return p  # 600 + 60 unusable rows


def _mesh_object(scene, name, vertices, faces):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(v) for v in vertices], [], faces)
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    return obj


def _zero_area_faces(scene, name):
    """20 triangles, each on a line (zero area), and a few quads with all corners equal."""
    vertices, faces = [], []
    for i in range(20):
        base = len(vertices)
        vertices += [(i, 0, 0), (i + 1, 1, 1), (i + 2, 2, 2)]
        faces.append((base, base + 1, base + 2))
    base = len(vertices)
    vertices += [(5.0, 5.0, 5.0)] * 4
    faces.append((base, base + 1, base + 2, base + 3))
    return _mesh_object(scene, name, vertices, faces)


def _data_object(scene, name, data):
    obj = bpy.data.objects.new(name, data)
    scene.collection.objects.link(obj)
    return obj


def _text(scene, name):
    curve = bpy.data.curves.new(name, type="FONT")
    curve.body = "ScanQuad"
    curve.extrude = 0.1
    return _data_object(scene, name, curve)


def _flat_text(scene, name):
    curve = bpy.data.curves.new(name, type="FONT")
    curve.body = "Flat"
    return _data_object(scene, name, curve)


def _bezier_circle(scene, name):
    curve = bpy.data.curves.new(name, type="CURVE")
    spline = curve.splines.new("BEZIER")
    spline.bezier_points.add(3)
    for point, (x, y) in zip(spline.bezier_points, [(1, 0), (0, 1), (-1, 0), (0, -1)]):
        point.co = (x, y, 0.0)
        point.handle_left_type = point.handle_right_type = "AUTO"
    spline.use_cyclic_u = True
    return _data_object(scene, name, curve)


def _tube_curve(scene, name):
    """A bevelled bezier circle: a torus-like surface."""
    obj = _bezier_circle(scene, name)
    obj.data.bevel_depth = 0.3
    return obj


# name: (builder(scene, name), outcome). Outcomes: ("ERROR", words the message must hold) for
# an object that gives no mesh (reported as a WARNING, since the others are meshed); ("MESH", None) or ("MESH", words of the one WARNING) for a mesh,
# optionally followed by its number of closed pieces when that is not 1 (the default preset finds
# the separate pieces: topology "auto").
def _cloud(points):
    return lambda scene, name: make_cloud(name, np.asarray(points, dtype=np.float64))


def _world_far(scene, name):
    obj = make_cloud(name, sphere_points(3000, seed=7))
    obj.location = (1e9, -1e9, 1e9)
    return obj


def _camera(scene, name):
    return _data_object(scene, name, bpy.data.cameras.new(name))


def _empty(scene, name):
    return _data_object(scene, name, None)


HOSTILE = {
    "H01_empty_mesh": (_cloud(np.zeros((0, 3))), ("ERROR", "it has no vertices")),
    "H02_three_vertices": (_cloud([[0, 0, 0], [1, 0, 0], [0, 1, 0]]),
                           ("ERROR", "too few points: ScanQuad needs at least 8 points")),
    "H03_all_identical": (_cloud(np.full((1000, 3), 2.5)),
                          ("ERROR", "all 1000 points coincide: there is no surface to mesh")),
    "H04_collinear": (_cloud(np.linspace(-1, 1, 500)[:, None] * [[1.0, 2.0, 3.0]] + 5.0),
                      ("ERROR", "all points lie on one line")),
    "H05_two_points_x1000": (_cloud(np.repeat([[0.0, 0, 0], [1, 1, 1]], 1000, axis=0)),
                             ("ERROR", "all points lie on one line")),
    "H06_nan_and_inf": (_cloud(_nan_inf_cloud()),
                        ("MESH", "dropped 660 points with NaN or Inf coordinates")),
    "H07_needle_1000_1_1": (_cloud(_unit_sphere(4000) * [1000.0, 1.0, 1.0]), ("MESH", None)),
    "H08_offset_1e9": (_cloud(_unit_sphere(3000) + 1e9), ("ERROR", "points coincide")),
    "H09_scale_1e-9": (_cloud(_unit_sphere(3000) * 1e-9), ("MESH", None)),
    "H10_world_offset_1e9": (_world_far, ("MESH", None)),
    "H11_duplicated_x100": (_cloud(np.repeat(_unit_sphere(300), 100, axis=0)), ("MESH", None)),
    "H12_two_clusters_1e6": (_cloud(np.concatenate([_unit_sphere(2000, 4),
                                                    _unit_sphere(2000, 5) + [1e6, 0, 0]])),
                             ("MESH", None, 2)),
    "H13_half_outliers": (_cloud(np.concatenate([
        _unit_sphere(3000), np.random.default_rng(6).uniform(-2, 2, size=(3000, 3))])),
        ("MESH", None)),
    "H14_zero_area_faces": (_zero_area_faces, ("ERROR", "its faces have no area to sample")),
    "H15_text": (_text, ("MESH", None)),
    "H16_flat_text": (_flat_text, ("MESH", None, 4)),  # F, l, a, t
    "H17_bezier_circle": (_bezier_circle, ("MESH", None)),
    # A torus-like tube at the default leaf size is too coarse for its hole: closed, and said so.
    "H18_tube_curve": (_tube_curve, ("MESH", "the samples show 1 handle but the mesh has 0")),
    "H19_camera": (_camera, ("ERROR", "a camera has no points")),
    "H20_empty": (_empty, ("ERROR", "an empty has no points")),
    "Z_good": (_cloud(sphere_points(3000, seed=2)), ("MESH", None)),
}


# ------------------------------------------------------------------------ helpers

def _floats(collection, name, width):
    out = np.empty(len(collection) * width, dtype=np.float32)
    collection.foreach_get(name, out)
    return out.tobytes()


def _snapshot(obj):
    """Everything of a source that meshing could touch, as comparable values (bytes for
    coordinates, so that NaN compares equal to itself)."""
    state = [obj.name, obj.type, tuple(map(tuple, obj.matrix_world)),
             tuple(map(tuple, obj.matrix_basis)), [m.name for m in obj.modifiers],
             obj.parent.name if obj.parent else None, sorted(c.name for c in obj.users_collection)]
    data = obj.data
    if data is not None:
        state.append(data.name)
    if isinstance(data, bpy.types.Mesh):
        loops = np.empty(len(data.loops), dtype=np.int32)
        data.loops.foreach_get("vertex_index", loops)
        state += [_floats(data.vertices, "co", 3), loops.tobytes(), len(data.vertices),
                  len(data.edges), len(data.polygons), len(data.loops),
                  sorted(a.name for a in data.attributes)]
    elif isinstance(data, bpy.types.Curve):
        for spline in data.splines:
            state += [spline.type, _floats(spline.bezier_points, "co", 3),
                      _floats(spline.bezier_points, "handle_left", 3),
                      _floats(spline.bezier_points, "handle_right", 3),
                      _floats(spline.points, "co", 4)]
        state += [data.bevel_depth, data.extrude, getattr(data, "body", None)]
    elif isinstance(data, bpy.types.Camera):
        state += [data.lens, data.type]
    return state


class Reports:
    """Tees every self.report(...) of the operator: [(kind, text)]."""

    def __init__(self):
        self.lines = []

    def __call__(self, kind, text):
        self.lines.append((next(iter(kind)), text))

    def about(self, name):
        return [(kind, text) for kind, text in self.lines if text.startswith(name + ": ")]


def _tee_reports(monkeypatch):
    """Collect what the operator reports. Operator.report is an RNA function (a Python
    attribute cannot shadow it), and execute() reports only through prepare_worker and
    finish_results, so those two get a report callable that records and then forwards."""
    reports = Reports()
    for name in ("prepare_worker", "finish_results"):
        original = getattr(operators, name)

        def tee(*args, original=original, **kwargs):
            args = list(args)
            forward = args[2]

            def report(kind, text):
                reports(kind, text)
                return forward(kind, text)

            args[2] = report
            return original(*args, **kwargs)

        monkeypatch.setattr(operators, name, tee)
    return reports


def _clear_scene():
    for collection in (bpy.data.objects, bpy.data.meshes, bpy.data.cameras, bpy.data.curves,
                       bpy.data.lights, bpy.data.materials):
        for item in list(collection):
            collection.remove(item)
    operators.LAST_RESULTS.clear()


def _names():
    return {kind: set(getattr(bpy.data, kind).keys())
            for kind in ("objects", "meshes", "curves", "cameras", "collections")}


# ------------------------------------------------------------------------ one run over all

@pytest.fixture(scope="module")
def hostile_run():
    """Build every hostile object and a good one, select all, run the operator once."""
    _clear_scene()
    scene = bpy.context.scene
    objects = {name: build(scene, name) for name, (build, _) in HOSTILE.items()}
    bpy.context.view_layer.update()
    before = {name: _snapshot(obj) for name, obj in objects.items()}
    names_before = _names()
    select(*objects.values())
    patch = pytest.MonkeyPatch()
    reports = _tee_reports(patch)
    start = time.perf_counter()
    try:
        try:
            result = bpy.ops.object.scanquad_mesh(faces_mode="SAMPLE", sample_count=5000, **QUICK)
            raised = None
        except RuntimeError as exc:  # bpy.ops raises when an ERROR was reported
            result, raised = None, str(exc)
    finally:
        patch.undo()
    seconds = time.perf_counter() - start
    bpy.context.view_layer.update()
    run = dict(objects=objects, before=before, names_before=names_before, reports=reports,
               result=result, raised=raised, seconds=seconds,
               after={name: _snapshot(bpy.data.objects[name]) for name in objects},
               names_after=_names(), last_results=[dict(e) for e in operators.LAST_RESULTS],
               selected=sorted(o.name for o in bpy.context.selected_objects))
    print("\nhostile run: %.2f s\n%s" % (seconds, "\n".join("  %s %s" % line
                                                              for line in reports.lines)))
    yield run
    _clear_scene()


def test_every_source_is_unchanged(hostile_run):
    for name, before in hostile_run["before"].items():
        assert hostile_run["after"][name] == before, name


def test_every_report_is_a_known_kind_with_a_message(hostile_run):
    lines = hostile_run["reports"].lines
    assert lines
    for kind, text in lines:
        assert kind in {"ERROR", "WARNING", "INFO"}, (kind, text)
        name, _, why = text.partition(": ")
        assert name in HOSTILE and len(why) > 10, text
    # every report names one object, and every object got at least one report
    assert {text.partition(": ")[0] for _, text in lines} == set(HOSTILE)


@pytest.mark.parametrize("name", [n for n, (_, o) in HOSTILE.items() if o[0] == "ERROR"])
def test_unusable_object_gets_one_error_and_no_object(hostile_run, name):
    words = HOSTILE[name][1][1]
    about = hostile_run["reports"].about(name)
    assert len(about) == 1 and about[0][0] == "WARNING", about
    assert words in about[0][1], about
    assert hostile_run["raised"] is None  # something was meshed: a script gets no exception
    assert name + "_quads" not in hostile_run["names_after"]["objects"]
    assert name + "_quads" not in hostile_run["names_after"]["meshes"]


@pytest.mark.parametrize("name", [n for n, (_, o) in HOSTILE.items() if o[0] == "MESH"])
def test_usable_object_is_meshed(hostile_run, name):
    warning = HOSTILE[name][1][1]
    about = hostile_run["reports"].about(name)
    kinds = [kind for kind, _ in about]
    assert kinds == ["INFO"] + (["WARNING"] if warning else []), about
    assert " quads in " in about[0][1]
    if warning:
        assert warning in about[1][1], about
    result = bpy.data.objects[name + "_quads"]
    assert result.name in hostile_run["selected"]
    check = assert_closed_quads(result, components=(HOSTILE[name][1] + (1,))[2])
    assert check["finite"] and check["all_vertices_used"], check
    source = hostile_run["objects"][name]
    np.testing.assert_array_equal(np.array(result.matrix_world), np.array(source.matrix_world))
    entry = next(e for e in hostile_run["last_results"] if e["name"] == name)
    assert entry["error"] is None and entry["object"] == result.name


def _source_box(obj):
    """(low, high) corners of the source's finite points, in its local coordinates."""
    if isinstance(obj.data, bpy.types.Mesh) and not obj.data.polygons:
        co = np.frombuffer(_floats(obj.data.vertices, "co", 3), dtype=np.float32).reshape(-1, 3)
        co = co[np.all(np.isfinite(co), axis=1)]
    else:
        co = np.array([tuple(corner) for corner in obj.bound_box])
    return co.min(axis=0), co.max(axis=0)


@pytest.mark.parametrize("name", [n for n, (_, o) in HOSTILE.items() if o[0] == "MESH"])
def test_result_stays_in_the_sources_box(hostile_run, name):
    """Within the box of the source's points, give or take a tenth of its largest extent."""
    low, high = _source_box(hostile_run["objects"][name])
    margin = 0.1 * (high - low).max()
    vertices, _ = mesh_arrays(bpy.data.objects[name + "_quads"].data)
    assert np.all(vertices >= low - margin) and np.all(vertices <= high + margin), (
        name, low, high, vertices.min(axis=0), vertices.max(axis=0))


def test_placement_of_tiny_and_far_results(hostile_run):
    vertices, _ = mesh_arrays(bpy.data.objects["H09_scale_1e-9_quads"].data)
    assert 0 < np.abs(vertices).max() <= 1.01e-9
    far = bpy.data.objects["H10_world_offset_1e9_quads"]
    np.testing.assert_array_equal(np.array(far.matrix_world.translation), [1e9, -1e9, 1e9])
    vertices, _ = mesh_arrays(far.data)
    assert np.abs(vertices).max() < 1.1  # local coordinates: the huge offset stays in the matrix


def test_a_source_whose_float32_coordinates_lost_precision_says_so(hostile_run):
    # A unit sphere stored 1e9 from its origin in float32 (steps of 64): the points coincide.
    (kind, text), = hostile_run["reports"].about("H08_offset_1e9")
    assert "points coincide" in text and "float32 coordinates have already lost precision" in text
    assert "Re-import the scan with its offset moved into the object's location" in text
    for name in ("H03_all_identical", "H04_collinear", "H10_world_offset_1e9", "Z_good"):
        assert "lost precision" not in " ".join(t for _, t in hostile_run["reports"].about(name)), name


def test_needle_result_stays_thin(hostile_run):
    # The quality preset rectifies tiles; each tile's corners stay inside its samples' box.
    vertices, _ = mesh_arrays(bpy.data.objects["H07_needle_1000_1_1_quads"].data)
    assert np.abs(vertices[:, 1:]).max() <= 2.0  # the cloud's cross-section is +-1
    extent = vertices.max(axis=0) - vertices.min(axis=0)
    assert extent[0] > 100 * extent[1]


@pytest.mark.parametrize("name", ["H16_flat_text", "H17_bezier_circle"])
def test_flat_sources_give_a_flat_closed_result_without_a_warning(hostile_run, name):
    """A planar cloud is not rejected (only a line is): the result passes every check but has
    no volume (check_mesh's "flat"), and the operator says nothing about it."""
    vertices, quads = mesh_arrays(bpy.data.objects[name + "_quads"].data)
    check = scanquad.check_mesh(vertices, quads)
    assert check["flat"] and check["signed_volume"] == 0.0, check
    assert [kind for kind, _ in hostile_run["reports"].about(name)] == ["INFO"]


def test_nothing_partial_is_left(hostile_run):
    made = {n + "_quads" for n, (_, o) in HOSTILE.items() if o[0] == "MESH"}
    before, after = hostile_run["names_before"], hostile_run["names_after"]
    assert after["objects"] == before["objects"] | made
    assert after["meshes"] == before["meshes"] | made
    for kind in ("curves", "cameras", "collections"):
        assert after[kind] == before[kind], kind
    assert hostile_run["result"] == {"FINISHED"} and hostile_run["raised"] is None
    assert sorted(hostile_run["selected"]) == sorted(made)
    assert not operators.RUNNING and not operators.RUN_STATE["running"]


def test_blender_is_still_responsive(hostile_run):
    # A bound against hangs, not a speed goal: the batch took 20.8 s in a full suite run on a
    # 2-core machine, as the quality preset meshes the objects its construction along the surface
    # cannot close as one (the needle, the repeated points, the text) up to three times.
    assert hostile_run["seconds"] < 40
    assert bpy.ops.object.select_all(action="DESELECT") == {"FINISHED"}
    assert bpy.ops.mesh.primitive_cube_add(size=1.0, location=(5, 0, 0)) == {"FINISHED"}
    fresh = make_cloud("Fresh", sphere_points(2000, seed=11))
    select(fresh)
    assert bpy.ops.object.scanquad_mesh.poll()
    assert bpy.ops.object.scanquad_mesh(**QUICK) == {"FINISHED"}
    assert_closed_quads(bpy.data.objects["Fresh_quads"])
    assert bpy.ops.object.scanquad_check_mesh() == {"FINISHED"}
    assert bpy.context.scene.scanquad.check_object == "Fresh_quads"


# ------------------------------------------------------------------------ cancel at every stage

def _stage_names(scene):
    """Stage names of a normal operator run (default options) and its report's seconds keys."""
    cloud = make_cloud("Stages", sphere_points(2000, seed=3))
    select(cloud)
    names = []
    original = operators.Worker.progress

    def progress(self, stage, fraction):
        names.append(stage)
        return original(self, stage, fraction)

    operators.Worker.progress = progress
    try:
        assert bpy.ops.object.scanquad_mesh(**QUICK) == {"FINISHED"}
    finally:
        operators.Worker.progress = original
    seconds = operators.LAST_RESULTS[0]["report"]["seconds"]
    for obj in (bpy.data.objects["Stages_quads"], cloud):
        mesh = obj.data
        bpy.data.objects.remove(obj)
        bpy.data.meshes.remove(mesh)
    return list(dict.fromkeys(names)), [key for key in seconds if key != "total"]


@pytest.fixture
def stages(scene):
    names, timed = _stage_names(scene)
    for stage in PIPELINE_STAGES:
        assert stage in names, names
    missing = [key for key in timed if key not in names]
    assert not missing, "stages in report['seconds'] that never call progress: %s" % missing
    return names


def _two_sources():
    clouds = [make_cloud("C%d" % i, sphere_points(2000, seed=20 + i)) for i in range(2)]
    bpy.context.view_layer.update()
    return clouds, [_snapshot(c) for c in clouds], _names()


def test_cancel_at_every_stage_in_execute(scene, stages, monkeypatch):
    """Esc's flag (worker.cancel) set at the first call of each stage: execute() returns
    CANCELLED, the second object is never started, nothing is added, sources unchanged."""
    clouds, before, names = _two_sources()
    original = operators.Worker.progress
    for stage in stages:
        calls = []

        def progress(self, name, fraction, stage=stage):
            calls.append((self.index, name))
            if name == stage:
                self.cancel = True
            return original(self, name, fraction)

        monkeypatch.setattr(operators.Worker, "progress", progress)
        reports = _tee_reports(monkeypatch)
        operators.LAST_RESULTS.clear()
        select(*clouds)
        assert bpy.ops.object.scanquad_mesh(**QUICK) == {"CANCELLED"}, stage
        assert calls[-1] == (0, stage) and calls.count((0, stage)) == 1, (stage, calls[-3:])
        assert not [line for line in reports.lines if line[0] == "ERROR"], reports.lines
        assert _names() == names, stage
        assert [_snapshot(c) for c in clouds] == before, stage
        assert operators.LAST_RESULTS == [] and not operators.RUNNING
    monkeypatch.undo()
    select(*clouds)
    assert bpy.ops.object.scanquad_mesh(**QUICK) == {"FINISHED"}  # and the next run works


@pytest.fixture
def modal_reports():
    collected = Reports()
    yield collected
    for run in list(operators.RUNNING):  # never leave a worker behind
        run.cancel(bpy.context)


def test_esc_at_every_stage_in_the_modal_run(scene, stages, modal_reports, quick_settings):
    """The ModalRun that modal() forwards to; Esc (run.cancel) pressed while the worker thread
    is inside each stage's first progress call."""
    clouds, before, names = _two_sources()
    settings = quick_settings
    for stage in stages:
        select(*clouds)
        worker = operators.prepare_worker(bpy.context, settings, modal_reports)
        reached = threading.Event()
        calls = []
        original = worker.progress

        def progress(name, fraction, stage=stage, worker=worker, original=original):
            calls.append((worker.index, name))
            if name == stage and not reached.is_set():
                reached.set()
                deadline = time.monotonic() + 20
                while not worker.cancel and time.monotonic() < deadline:
                    time.sleep(0.002)  # the user is reaching for Esc
            return original(name, fraction)

        worker.progress = progress
        run = operators.ModalRun(worker, modal_reports)
        run.start(bpy.context)
        assert reached.wait(20), (stage, calls[-3:])
        assert operators.RUN_STATE["running"] and not bpy.ops.object.scanquad_mesh.poll()
        assert run.cancel(bpy.context) == {"CANCELLED"}
        worker.thread.join(timeout=20)
        assert not worker.thread.is_alive() and worker.cancelled, stage
        assert calls[-1] == (0, stage), (stage, calls[-3:])
        assert all(job.mesh is None for job in worker.jobs), stage
        assert modal_reports.lines[-1] == ("WARNING", "ScanQuad cancelled; nothing was added")
        assert not operators.RUN_STATE["running"] and not operators.RUNNING
        assert bpy.ops.object.scanquad_mesh.poll(), stage
        assert _names() == names, stage
        assert [_snapshot(c) for c in clouds] == before, stage
    assert not [line for line in modal_reports.lines if line[0] == "ERROR"]
