"""The modal (UI) path, driven headless.

A background Blender has no event loop: bpy.ops with INVOKE_DEFAULT runs execute(), and no Esc
can be sent. The operator's modal() only forwards to operators.ModalRun (tick() on each timer
event, cancel() on Esc), so these tests drive a ModalRun exactly as modal() does, with the same
worker thread, timer, status text and progress."""

import time

import bpy
import numpy as np
import pytest

import scanquad
from conftest import Reports, assert_closed_quads, hold_worker, make_cloud, select, sphere_points
from scanquad import operators


@pytest.fixture
def reports():
    collected = Reports()
    yield collected
    for run in list(operators.RUNNING):  # never leave a worker behind
        run.cancel(bpy.context)


pytestmark = pytest.mark.usefixtures("quick_settings")  # the sidebar's settings: coarse


def _start(objects, reports):
    select(*objects)
    worker = operators.prepare_worker(bpy.context, bpy.context.scene.scanquad, reports)
    run = operators.ModalRun(worker, reports)
    run.start(bpy.context)
    assert operators.RUN_STATE["running"]
    assert not bpy.ops.object.scanquad_mesh.poll()  # one run at a time
    return run


def test_modal_run_finishes_with_results(scene, reports):
    clouds = [make_cloud("M%d" % i, sphere_points(5000, seed=i)) for i in range(3)]
    run = _start(clouds, reports)
    deadline = time.monotonic() + 60
    while True:
        state = run.tick(bpy.context)
        if state != {"RUNNING_MODAL"}:
            break
        assert "Esc to cancel" in operators.RUN_STATE["text"]
        assert time.monotonic() < deadline
        time.sleep(0.01)
    assert state == {"FINISHED"}
    assert not operators.RUN_STATE["running"]
    for i in range(3):
        assert_closed_quads(bpy.data.objects["M%d_quads" % i])
    assert bpy.context.view_layer.objects.active.name == "M2_quads"
    assert [kind for kind, _ in reports.lines] == ["INFO"] * 3
    assert reports.lines[0][1].startswith("M0: ") and " quads in " in reports.lines[0][1]


def test_esc_leaves_no_partial_object(scene, reports):
    clouds = [make_cloud("E%d" % i, sphere_points(20000, seed=i)) for i in range(4)]
    objects_before = set(bpy.data.objects.keys())
    meshes_before = set(bpy.data.meshes.keys())
    run = _start(clouds, reports)
    run.tick(bpy.context)
    assert run.cancel(bpy.context) == {"CANCELLED"}
    assert not operators.RUN_STATE["running"]
    assert reports.lines[-1] == ("WARNING", "ScanQuad cancelled; nothing was added")
    worker = run.worker
    worker.thread.join(timeout=30)
    assert worker.cancel and not worker.thread.is_alive()
    assert set(bpy.data.objects.keys()) == objects_before
    assert set(bpy.data.meshes.keys()) == meshes_before
    assert bpy.ops.object.scanquad_mesh.poll()  # ready for the next run


def test_cancel_from_the_progress_callback_stops_the_worker(scene):
    jobs = [operators.Job("J%d" % i, sphere_points(20000, seed=i)) for i in range(3)]
    worker = operators.Worker(jobs, {"leaf_size": 50})
    calls = []

    def progress(stage, fraction):
        calls.append((stage, fraction))
        return False  # the user pressed Esc

    worker.progress = progress
    worker.run()
    assert worker.cancelled
    assert calls and all(job.mesh is None for job in jobs)


def test_api_cancel_raises_cancelled():
    with pytest.raises(scanquad.Cancelled):
        scanquad.quad_mesh(sphere_points(5000), progress=lambda stage, fraction: False)


def test_progress_is_reported_from_the_worker_thread(scene):
    jobs = [operators.Job("T", sphere_points(20000))]
    worker = operators.Worker(jobs, {"leaf_size": 50})
    seen = []
    original = worker.progress

    def progress(stage, fraction):
        seen.append((stage, fraction))
        return original(stage, fraction)

    worker.progress = progress
    worker.start()
    worker.thread.join(timeout=60)
    assert worker.done() and jobs[0].mesh is not None
    assert seen and all(0.0 <= f <= 1.0 for _, f in seen)
    assert worker.overall() == 1.0 or worker.index == 0


def test_modal_wrapper_forwards_to_the_run():
    """The Operator's modal() is a thin switch over ModalRun (the part a test cannot reach)."""
    import inspect

    source = inspect.getsource(operators.OBJECT_OT_scanquad_mesh.modal)
    assert "self._run.cancel(context)" in source and "self._run.tick(context)" in source
    assert "PASS_THROUGH" in source


def _wait(run, deadline=60):
    end = time.monotonic() + deadline
    while (state := run.tick(bpy.context)) == {"RUNNING_MODAL"}:
        assert time.monotonic() < end
        time.sleep(0.01)
    return state


def test_esc_keeps_the_objects_already_finished(scene, reports):
    # issue 24, point 11: Esc during the second object keeps the first (the run FINISHES, so
    # one undo step removes what it added) and says how far it got.
    clouds = [make_cloud("K%d" % i, sphere_points(4000, seed=i)) for i in range(2)]
    bpy.ops.ed.undo_push(message="before ScanQuad")
    select(*clouds)
    worker = operators.prepare_worker(bpy.context, bpy.context.scene.scanquad, reports)
    second, release = hold_worker(worker, when=lambda worker: worker.index == 1)
    run = operators.ModalRun(worker, reports)
    run.start(bpy.context)
    assert second.wait(60)
    try:
        state = run.cancel(bpy.context)
    finally:
        release.set()
    assert state == {"FINISHED"}
    assert reports.lines[-1] == ("WARNING", "ScanQuad cancelled after 1 of 2 objects; the finished one was kept")
    assert_closed_quads(bpy.data.objects["K0_quads"])
    assert "K1_quads" not in bpy.data.objects
    assert [entry["name"] for entry in operators.LAST_RESULTS] == ["K0"]
    assert list(bpy.context.selected_objects) == [bpy.data.objects["K0_quads"]]
    bpy.ops.ed.undo_push(message="Point Cloud to Quad Mesh")  # what FINISHED makes Blender do
    bpy.ops.ed.undo()
    assert "K0_quads" not in bpy.data.objects and {"K0", "K1"} <= set(bpy.data.objects.keys())


def test_one_progress_bar_over_the_whole_run(scene, reports):
    # issue 24, point 14: the bar only moves forward over every object and every stage (and the
    # pieces of a cloud), and the status line names the stage.
    pair = np.concatenate([sphere_points(3000, seed=1), sphere_points(3000, seed=2) + np.float32([5, 0, 0])])
    clouds = [make_cloud("A", pair), make_cloud("B", sphere_points(3000, seed=3))]
    select(*clouds)
    worker = operators.prepare_worker(bpy.context, bpy.context.scene.scanquad, reports)
    seen = []
    original = worker.progress

    def progress(stage, fraction):
        keep = original(stage, fraction)
        seen.append((worker.index, stage, worker.overall(), operators.progress_text(worker)[0]))
        return keep

    worker.progress = progress
    run = operators.ModalRun(worker, reports)
    run.start(bpy.context)
    assert _wait(run) == {"FINISHED"}
    overall = [f for _, _, f, _ in seen]
    assert overall == sorted(overall) and overall[0] < 0.05 and overall[-1] > 0.95
    assert run.worker.overall() == 1.0
    first = [f for index, _, f, _ in seen if index == 0]
    assert first[-1] < 0.7  # the first object holds its share (by points) of the bar
    texts = {text for _, _, _, text in seen}
    assert any("A (1/2), piece 2, " in text for text in texts)  # the pair's second piece
    for words in ("closing the surface", "smoothing", "subdividing"):
        assert any(words in text for text in texts), words
    assert all(text.startswith("ScanQuad ") and "%: " in text for text in texts)
