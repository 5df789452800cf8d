"""Registration, the sidebar panels, the 'compiled core missing' panel and report, Check Mesh."""

import json
import subprocess

import bpy
import numpy as np
import pytest

import scanquad
from conftest import ROOT, make_cloud, select
from scanquad import api, blender_addon, operators, ui


class Layout:
    """Records what a panel draws (a stand-in for bpy.types.UILayout)."""

    def __init__(self, log=None):
        self.log = [] if log is None else log
        self.alert = self.active = self.use_property_split = self.use_property_decorate = False
        self.scale_y = 1.0

    def label(self, text="", icon="NONE"):
        self.log.append(("label", text))

    def prop(self, holder, name, **_):
        self.log.append(("prop", name))

    def operator(self, idname, **_):
        self.log.append(("operator", idname))
        return type("OperatorProperties", (), {})()

    def separator(self):
        pass

    def box(self):
        return Layout(self.log)

    column = row = lambda self, **_: Layout(self.log)

    def texts(self):
        return " ".join(text for kind, text in self.log if kind == "label")


def _draw(panel, context=None):
    layout = Layout()
    panel.draw(type("Panel", (), {"layout": layout})(), context or bpy.context)
    return layout


MISSING = {"ok": False, "python": "3.11.2",
           "expected_file": "_native.cpython-311-x86_64-linux-gnu.so",
           "found_files": ["_native.cpython-310-x86_64-linux-gnu.so"],
           "error": "ScanQuad's compiled core is not usable: built for another Python"}


@pytest.fixture
def native_missing(monkeypatch):
    monkeypatch.setattr(api, "native_status", lambda: dict(MISSING))
    monkeypatch.setitem(ui._STATUS_CACHE, "status", None)
    yield
    ui._STATUS_CACHE["status"] = None


def test_register_unregister_register_leaves_nothing_behind():
    operators.LAST_RESULTS.append({"name": "x"})
    blender_addon.unregister()
    assert not hasattr(bpy.types.Scene, "scanquad")
    assert not hasattr(bpy.types, "OBJECT_OT_scanquad_mesh")
    for cls in blender_addon.classes:
        assert not hasattr(bpy.types, cls.__name__), cls
        assert not getattr(cls, "is_registered", False), cls
    assert not operators.LAST_RESULTS and not operators.RUNNING
    assert not any(getattr(f, "__name__", "") == "menu_func"
                   for f in getattr(bpy.types.VIEW3D_MT_object.draw, "_draw_funcs", ()))
    blender_addon.register()
    blender_addon.register()  # twice in a row is harmless too
    assert hasattr(bpy.types.Scene, "scanquad")
    assert bpy.ops.object.scanquad_mesh.get_rna_type().name == "Point Cloud to Quad Mesh"
    scanquad.unregister()
    scanquad.register()
    assert bpy.types.VIEW3D_PT_scanquad.bl_category == "ScanQuad"


def test_every_api_option_is_an_operator_property():
    from scanquad import props

    names = set(bpy.ops.object.scanquad_mesh.get_rna_type().properties.keys())
    for option in ("target_faces", "leaf_size", "align", "rectify_iterations",
                   "smooth_iterations", "subdivision_levels", "preset", "resolution",
                   "faces_mode", "sample_count") + props.OPTION_NAMES:
        assert option in names
    assert {"REGISTER", "UNDO"} <= operators.OBJECT_OT_scanquad_mesh.bl_options
    assert bpy.context.scene.scanquad.preset == "quality"


def test_panel_draws_options_and_button(scene):
    from scanquad import props

    layout = _draw(ui.VIEW3D_PT_scanquad)
    drawn = [name for kind, name in layout.log if kind in ("prop", "operator")]
    assert "object.scanquad_mesh" in drawn
    for name in ("preset", "resolution", "leaf_size", "align", "rectify_iterations",
                 "smooth_iterations", "subdivision_levels", "faces_mode", "sample_count"):
        assert name in drawn
    for name in props.MAIN_OPTIONS:
        assert name in drawn or name == "target_faces", name  # target_faces: by resolution
    for name in props.ADVANCED_OPTIONS:
        assert name not in drawn, name  # those are in the Advanced sub-panel
    assert "Compiled core" not in layout.texts()
    assert ui.VIEW3D_PT_scanquad_advanced.bl_parent_id == "VIEW3D_PT_scanquad"
    assert "DEFAULT_CLOSED" in ui.VIEW3D_PT_scanquad_advanced.bl_options
    advanced = [name for kind, name in _draw(ui.VIEW3D_PT_scanquad_advanced).log
                if kind == "prop"]
    assert set(advanced) == set(props.ADVANCED_OPTIONS)
    bpy.context.scene.scanquad.resolution = "FACES"
    try:
        assert ("prop", "target_faces") in _draw(ui.VIEW3D_PT_scanquad).log
    finally:
        bpy.context.scene.scanquad.resolution = "LEAF"


def test_redo_panel_draws_every_option_with_advanced_open():
    from scanquad import props

    settings = bpy.context.scene.scanquad

    class Op:
        """Stands in for the operator: its properties are the settings' values."""

        def __init__(self, show_advanced):
            self.layout = Layout()
            self.show_advanced = show_advanced

        def __getattr__(self, name):
            return getattr(settings, name)

    closed, opened = Op(False), Op(True)
    operators.OBJECT_OT_scanquad_mesh.draw(closed, bpy.context)
    operators.OBJECT_OT_scanquad_mesh.draw(opened, bpy.context)
    closed_props = {name for kind, name in closed.layout.log if kind == "prop"}
    opened_props = {name for kind, name in opened.layout.log if kind == "prop"}
    assert "show_advanced" in closed_props and not closed_props & set(props.ADVANCED_OPTIONS)
    assert set(props.OPTION_NAMES) - {"target_faces"} <= opened_props


def test_last_result_panel(scene):
    assert not ui.VIEW3D_PT_scanquad_result.poll(bpy.context)
    select(make_cloud("L"))
    bpy.ops.object.scanquad_mesh()
    assert ui.VIEW3D_PT_scanquad_result.poll(bpy.context)
    text = _draw(ui.VIEW3D_PT_scanquad_result).texts()
    assert "L -> L_quads" in text and " quads, " in text and " vertices, " in text
    assert "Singularities:" in text  # the quality preset reduces them
    operators.LAST_RESULTS.append({"name": "Bad", "object": None, "error": "it has no vertices",
                                   "report": None})
    text = _draw(ui.VIEW3D_PT_scanquad_result).texts()
    assert "Bad: it has no vertices" in text


def test_result_lines_tell_what_the_optimisation_mended():
    entry = {"name": "S", "object": None, "options": {},
             "report": {"faces": 100, "vertices": 102, "seconds": {"total": 0.5},
                        "optimisation": {"untangled_regions": 3, "folded_faces": 12,
                                         "corners_bad_before": 10, "corners_bad_after": 2,
                                         "singularity_rotations": 5, "singularity_collapses": 7,
                                         "singularity_unfolded": 4, "unfolded_regions": 2,
                                         "reconnected_edges": 3}}}
    text = [t for t, _ in ui.result_lines(entry)]
    assert "Folds untangled: 3 regions (12 folded quads found)" in text, text
    assert "Singularities: 5 rotations, 7 collapses, 0 doublets, 4 folded quads removed" in text, text
    assert "Poor corners mended: 8 of 10 quads" in text, text
    assert "Pleats unfolded: 2 regions" in text, text
    assert "Bad quads reconnected: 3 edge rotations" in text, text
    entry["report"]["optimisation"] = {}
    text = [t for t, _ in ui.result_lines(entry)]
    assert not [t for t in text if t.startswith(("Folds", "Poor corners", "Pleats", "Bad quads"))], text


def test_panel_shows_progress_while_running(scene):
    operators.RUN_STATE.update(running=True, text="ScanQuad: Bunny (1/1) - fillup 40%",
                               fraction=0.4)
    try:
        layout = _draw(ui.VIEW3D_PT_scanquad)
    finally:
        operators.RUN_STATE.update(running=False, text="", fraction=0.0)
    assert "Bunny (1/1) - fillup 40%" in layout.texts()
    assert ("operator", "object.scanquad_mesh") not in layout.log


def test_panel_explains_a_missing_module(scene, native_missing):
    text = _draw(ui.VIEW3D_PT_scanquad).texts()
    assert "Compiled core not loaded" in text
    assert "Python 3.11.2" in text
    assert "_native.cpython-311-x86_64-linux-gnu.so" in text
    assert "_native.cpython-310-x86_64-linux-gnu.so" in text
    assert "bash blender_scripts/setup.sh" in text


def test_operator_reports_a_missing_module(scene, native_missing):
    select(make_cloud("C"))
    with pytest.raises(RuntimeError) as info:
        bpy.ops.object.scanquad_mesh()
    message = str(info.value)
    assert "Python 3.11.2" in message and "cpython-311" in message and "cpython-310" in message
    assert "C_quads" not in bpy.data.objects


def test_package_imports_without_bpy():
    code = ("import sys; sys.path.insert(0, %r); import scanquad, scanquad.pointio, "
            "scanquad.meshcheck; assert 'bpy' not in sys.modules; print(scanquad.__version__)"
            % (ROOT + "/addon"))
    done = subprocess.run(["/usr/bin/python3", "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == scanquad.__version__


def test_check_mesh_on_a_result_and_on_other_meshes(scene):
    select(make_cloud("K"))
    bpy.ops.object.scanquad_mesh()
    assert bpy.ops.object.scanquad_check_mesh() == {"FINISHED"}
    settings = bpy.context.scene.scanquad
    result = json.loads(settings.check_result)
    assert settings.check_object == "K_quads"
    assert result["watertight"] and result["manifold"] and result["oriented"]
    assert result["quads_only"] and result["genus"] == 0 and result["components"] == 1
    assert result["checked_by"] == "native"
    assert isinstance(result["self_intersections"], int) and result["self_intersections"] >= 0

    bpy.ops.mesh.primitive_torus_add()
    bpy.ops.object.scanquad_check_mesh()
    result = json.loads(settings.check_result)
    assert result["watertight"] and result["genus"] == 1 and result["quads_only"]
    assert result["self_intersections"] == 0

    bpy.ops.mesh.primitive_cone_add()  # triangles and an n-gon: the numpy check
    bpy.ops.object.scanquad_check_mesh()
    result = json.loads(settings.check_result)
    assert result["checked_by"] == "numpy"
    assert result["watertight"] and result["oriented"] and not result["quads_only"]
    assert result["genus"] == 0 and result["self_intersections"] == 0
    # A triangle through a square: one pair, found for meshes that are not all quads too.
    mesh = bpy.data.meshes.new("Crossing")
    mesh.from_pydata([(0, 0, 0), (2, 0, 0), (2, 2, 0), (0, 2, 0), (1, 1, -1), (1.5, 1, 1), (0.5, 1, 1)], [],
                     [(0, 1, 2, 3), (4, 5, 6)])
    crossing = bpy.data.objects.new("Crossing", mesh)
    bpy.context.scene.collection.objects.link(crossing)
    bpy.context.view_layer.objects.active = crossing
    bpy.ops.object.scanquad_check_mesh()
    result = json.loads(settings.check_result)
    assert result["checked_by"] == "numpy" and result["self_intersections"] == 1

    bpy.ops.mesh.primitive_plane_add()
    bpy.ops.object.scanquad_check_mesh()
    result = json.loads(settings.check_result)
    assert not result["watertight"] and result["boundary_edges"] == 4

    text = _draw(ui.VIEW3D_PT_scanquad_check).texts()
    assert "Closed: no" in text and "Plane" in text and "Self-intersections: 0" in text


def test_check_mesh_summary_line():
    line = operators.check_summary({"watertight": True, "manifold": True, "oriented": True,
                                    "quads_only": True, "genus": 0, "components": 1})
    assert line == "closed, manifold, oriented, quads only, genus 0, 1 component"
    line = operators.check_summary({"watertight": True, "manifold": True, "oriented": True,
                                    "quads_only": True, "genus": 0, "components": 1,
                                    "self_intersections": 3})
    assert line.endswith("1 component, 3 self-intersecting face pairs")


def test_numpy_check_agrees_with_native_on_a_result(scene):
    select(make_cloud("N"))
    bpy.ops.object.scanquad_mesh()
    mesh = bpy.data.objects["N_quads"].data
    vertices, corners, sizes = operators.mesh_arrays(mesh)
    native = scanquad.check_mesh(vertices, corners.reshape(-1, 4))
    from scanquad import meshcheck

    mine = meshcheck.check_polygons(vertices, corners, sizes)
    for key in ("watertight", "manifold", "oriented", "outward", "euler", "genus",
                "components", "vertices", "faces", "edges"):
        assert mine[key] == native[key], key
    assert np.isclose(mine["signed_volume"], native["signed_volume"], rtol=1e-4)

