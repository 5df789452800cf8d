"""blender_scripts/quadmesh.py end to end, each run in its own `blender -b --factory-startup`."""

import importlib.util
import inspect
import json
import os
import subprocess

import numpy as np
import pytest

import scanquad

from conftest import BLENDER, ROOT, sphere_points
from scanquad import pointio

SCRIPT = os.path.join(ROOT, "blender_scripts", "quadmesh.py")
BUNNY = os.path.join(ROOT, "tests", "data", "bunny.ply")


def quadmesh(*args, cwd=None):
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "-P", SCRIPT, "--"]
                          + [str(a) for a in args], capture_output=True, text=True, timeout=120,
                          cwd=cwd)
    return done.returncode, done.stdout, done.stderr


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scans")
    points = sphere_points(6000, seed=11)
    if os.path.exists(BUNNY):
        ply = folder / "bunny.ply"
        ply.write_bytes(open(BUNNY, "rb").read())
    else:
        ply = folder / "ball.ply"
        pointio.write_ply(ply, points)
    pointio.write_xyz(folder / "egg.xyz", points)
    pointio.write_obj(folder / "pebble.obj", points[::2])
    return folder


def _read_back_closed(path):
    """Vertex count of a written closed genus-0 quad mesh, checked through the file."""
    vertices = pointio.read_points(path)
    return len(vertices)


def _faces_line(stdout, name):
    line = next(l for l in stdout.splitlines() if l.startswith(name + ":"))
    assert "watertight yes" in line and "genus 0" in line, line
    return int(line.split(" quads")[0].split()[-1].replace(",", ""))


def test_help_explains_usage():
    code, out, _ = quadmesh("--help")
    assert code == 0
    for word in ("INPUT", "OUTPUT", "--target-faces", "--leaf-size", "--align", "--rectify",
                 "--smooth", "--subdiv", "--preset", "--format", ".blend", "--topology",
                 "--reduce-singularities", "--no-project-subdivision", "--fill-weight-phi",
                 "--fill-size-weight", "--fill-data-weight", "--interconnect-lambda",
                 "--align-depth", "--threads", "--edge-length", "--report", "--progress",
                 "--no-shade-smooth", "quality preset and\n5000 faces"):
        assert word in out, word
    # what the user gets: the axes of each format, the re-centring, the exit status
    for words in ("OBJ   Y up, -Z forward", "PLY   Z up", "GLB   Y up", "re-centred on its cloud",
                  "skipped with a note", "0 when every file was meshed, 1 when any failed, 2 for bad"):
        assert words in out, words


@pytest.mark.parametrize("source,suffix", [("ply", "obj"), ("xyz", "ply"), ("obj", "blend")])
def test_one_file(inputs, tmp_path, source, suffix):
    name = next(n for n in os.listdir(inputs) if n.endswith("." + source))
    target = tmp_path / ("result." + suffix)
    code, out, err = quadmesh(inputs / name, target, "--target-faces", 401, "--preset", "raw")
    assert code == 0, err
    faces = _faces_line(out, name)
    assert faces == 402
    assert target.exists()
    if suffix == "blend":
        assert target.read_bytes()[:7] == b"BLENDER"
    else:
        assert _read_back_closed(target) == faces + 2  # V = F + 2 for a closed genus-0 mesh
    if suffix == "obj":
        faces_in_file = sum(1 for line in open(target) if line.startswith("f "))
        assert faces_in_file == faces
        _obj_reads_back_the_right_way_up(target, inputs / name)


def _obj_reads_back_the_right_way_up(path, source):
    # issue 24, point 7: the OBJ is written Y up, as Blender's OBJ import expects by default.
    import bpy

    direct = scanquad.quad_mesh(pointio.read_points(source), target_faces=401, **scanquad.PRESETS["raw"])
    before = set(bpy.data.objects)
    assert bpy.ops.wm.obj_import(filepath=str(path)) == {"FINISHED"}
    imported, = set(bpy.data.objects) - before
    co = np.empty(len(imported.data.vertices) * 3, dtype=np.float32)
    imported.data.vertices.foreach_get("co", co)
    world = co.reshape(-1, 3) @ np.array(imported.matrix_world)[:3, :3].T
    np.testing.assert_allclose(world, direct.vertices, atol=1e-5)  # Z up again, not turned
    assert all(p.use_smooth for p in imported.data.polygons)  # "s 1": shaded smooth
    assert open(path).readline().startswith("# ScanQuad")
    mesh = imported.data
    bpy.data.objects.remove(imported)
    bpy.data.meshes.remove(mesh)


def test_default_output_next_to_input(inputs):
    code, _, err = quadmesh(inputs / "egg.xyz", "--leaf-size", 60, "--no-shade-smooth")
    assert code == 0, err
    assert (inputs / "egg_quads.obj").exists()
    assert "s off\n" in open(inputs / "egg_quads.obj").read()  # flat, as asked
    assert "egg.xyz:  " not in err  # a short file prints no stage line without --progress
    os.remove(inputs / "egg_quads.obj")


def read_glb(path):
    """(#V by 3 float64 positions moved by the node's translation, #T by 3 triangles, the node,
    the primitive's attribute names) of a one-mesh GLB, read with numpy alone; glTF's Y-up axes
    turned back to Z up."""
    data = open(path, "rb").read()
    assert data[:4] == b"glTF"
    length = int(np.frombuffer(data, "<u4", 1, 12)[0])
    doc = json.loads(data[20:20 + length])
    blob = data[20 + length + 8:]
    node = next(n for n in doc["nodes"] if "mesh" in n)
    prim = doc["meshes"][node["mesh"]]["primitives"][0]

    def accessor(index, dtype, width):
        acc = doc["accessors"][index]
        view = doc["bufferViews"][acc["bufferView"]]
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        return np.frombuffer(blob, dtype, acc["count"] * width, start).reshape(acc["count"], width)

    kind = {5121: "<u1", 5123: "<u2", 5125: "<u4"}[doc["accessors"][prim["indices"]]["componentType"]]
    positions = accessor(prim["attributes"]["POSITION"], "<f4", 3).astype(np.float64)
    positions = positions + np.asarray(node.get("translation", [0, 0, 0]), dtype=np.float64)
    triangles = accessor(prim["indices"], kind, 1).reshape(-1, 3).astype(np.int64)
    z_up = np.stack([positions[:, 0], -positions[:, 2], positions[:, 1]], axis=1)
    return z_up, triangles, node, set(prim["attributes"])


def _undirected_edge_uses(triangles):
    t = np.asarray(triangles, dtype=np.int64)
    edges = np.sort(np.stack([t.ravel(), np.roll(t, -1, axis=1).ravel()], axis=1), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return counts


def test_glb_output_is_smooth_with_shared_vertices(inputs, tmp_path):
    # issue 24, point 6: one glTF vertex per mesh vertex, so the quads stay watertight.
    code, out, err = quadmesh(inputs / "egg.xyz", tmp_path / "egg.glb", "--target-faces", 500)
    assert code == 0, err
    faces = _faces_line(out, "egg.xyz")
    positions, triangles, node, attributes = read_glb(tmp_path / "egg.glb")
    assert "NORMAL" in attributes
    assert len(positions) == faces + 2 and len(triangles) == 2 * faces  # V = F + 2: shared
    assert np.all(_undirected_edge_uses(triangles) == 2)  # closed as the quad mesh is


def test_folder_with_a_corrupt_file(inputs, tmp_path):
    folder = tmp_path / "mixed"
    folder.mkdir()
    for name in os.listdir(inputs):
        if not name.endswith("_quads.obj"):
            (folder / name).write_bytes((inputs / name).read_bytes())
    (folder / "broken.ply").write_bytes(b"ply\nformat binary_little_endian 1.0\n"
                                        b"element vertex 5000\nproperty float x\n"
                                        b"property float y\nproperty float z\nend_header\n\0\0")
    (folder / "notes.md").write_text("not a point file\n")
    (folder / "notes.txt").write_text("Scanned on Tuesday; the ears are noisy.\n")
    out_dir = tmp_path / "meshes"
    code, out, err = quadmesh(folder, out_dir, "--format", "ply", "--preset", "raw",
                              "--target-faces", 200)
    assert code == 1  # a broken point file fails the batch; the notes do not
    assert "broken.ply" in err and "truncated" in err and "notes" not in err
    assert "skipped notes.txt: not point data" in out
    meshed = sorted(os.listdir(out_dir))
    expected = sorted(os.path.splitext(n)[0] + "_quads.ply" for n in os.listdir(folder)
                      if n.endswith((".ply", ".xyz", ".obj")) and n != "broken.ply")
    assert meshed == expected
    assert "3 of 4 files meshed, 1 failed, 1 skipped" in out
    for name in meshed:
        assert _read_back_closed(out_dir / name) > 8


def test_missing_file(tmp_path):
    code, _, err = quadmesh(tmp_path / "nowhere.ply", tmp_path / "x.obj")
    assert code == 2  # a bad argument
    assert "nowhere.ply" in err and "no such file" in err


def test_unknown_output_suffix(inputs, tmp_path):
    code, _, err = quadmesh(inputs / "egg.xyz", tmp_path / "x.stl")
    assert code == 2 and "unknown output type" in err


def test_an_output_never_overwrites_its_input(tmp_path):
    # the plan main() makes before anything is read: its ValueError is an exit status of 2, as
    # for an unknown suffix
    script = _script_module()
    args = script.build_parser().parse_args([str(tmp_path / "cloud.ply"), str(tmp_path / "cloud.ply")])
    with pytest.raises(ValueError, match="OUTPUT would overwrite INPUT"):
        script.plan(args, pointio.POINT_SUFFIXES)


def test_options_reach_the_api(inputs, tmp_path):
    code, out, err = quadmesh(inputs / "egg.xyz", tmp_path / "a.obj", "--leaf-size", 200)
    assert code == 0, err
    coarse = _faces_line(out, "egg.xyz")
    code, out, err = quadmesh(inputs / "egg.xyz", tmp_path / "b.obj", "--leaf-size", 25)
    assert code == 0, err
    assert _faces_line(out, "egg.xyz") > 4 * coarse
    code, out, err = quadmesh(inputs / "egg.xyz", tmp_path / "c.obj", "--leaf-size", 0)
    assert code == 2 and "leaf_size" in err and not (tmp_path / "c.obj").exists()
    code, out, err = quadmesh(inputs / "egg.xyz", tmp_path / "c.obj", "--leaf-size", 20,
                              "--target-faces", 300)
    assert code == 2 and "not allowed with argument" in err  # one density knob at a time


# ------------------------------------------------------------------------ every API option

def _script_module():
    spec = importlib.util.spec_from_file_location("quadmesh_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # no bpy at import time: main() imports it
    return module


def test_every_api_option_has_a_flag():
    script = _script_module()
    names = {name for name, p in inspect.signature(scanquad.quad_mesh).parameters.items()
             if p.default is not inspect.Parameter.empty and name not in ("progress", "colors")}
    assert set(script.FLAG_OPTIONS.values()) | {"fill_weights"} == names
    dests = {action.dest for action in script.build_parser()._actions}
    assert set(script.FLAG_OPTIONS) | {"fill_weight_phi"} <= dests
    for action in script.build_parser()._actions:
        assert action.help, action.dest


def test_flags_map_to_api_options():
    script = _script_module()
    parse = lambda *flags: script.api_options(  # noqa: E731
        script.build_parser(scanquad.PRESETS).parse_args(["in.xyz"] + list(flags)),
        scanquad.PRESETS)
    density = lambda *flags: script.density_of(  # noqa: E731
        script.build_parser(scanquad.PRESETS).parse_args(["in.xyz"] + list(flags)))
    assert parse() == scanquad.PRESETS["quality"]  # the operator's defaults
    assert density() == ("faces", 5000)
    assert density("--target-faces", "300") == ("faces", 300)
    assert density("--edge-length", "0.02") == ("edge_length", 0.02)
    assert density("--leaf-size", "40") == ("leaf_size", 40)
    options = parse("--preset", "raw", "--topology", "auto", "--reduce-singularities", "--no-project-subdivision",
                    "--fill-weight-phi", "0.25", "--fill-size-weight", "1.5",
                    "--fill-data-weight", "2", "--interconnect-lambda", "3", "--align",
                    "adaptive", "--align-depth", "5", "--threads", "2", "--smooth", "4",
                    "--subdiv", "1", "--rectify", "2", "--target-faces", "300")
    assert options == dict(scanquad.PRESETS["raw"], topology="auto", reduce_singularities=True,
                           project_subdivision=False, fill_weights=(0.25, 0.75), fill_size_weight=1.5,
                           fill_data_weight=2.0, interconnect_lambda=3.0, align="adaptive",
                           align_depth=5, threads=2, smooth_iterations=4, subdivision_levels=1,
                           rectify_iterations=2)  # the density is density_of's
    options = parse("--preset", "quality", "--no-reduce-singularities")
    assert options == dict(scanquad.PRESETS["quality"], reduce_singularities=False)
    # The finishing stages' flags, both ways.
    assert parse("--preset", "raw", "--untangle", "--repair-corners", "--unfold-pleats",
                 "--reconnect-bad-quads") == dict(scanquad.PRESETS["raw"], untangle=True, repair_corners=True,
                                                  unfold_pleats=True, reconnect_bad_quads=True)
    assert parse("--preset", "quality", "--no-unfold-pleats", "--no-repair-corners", "--no-reconnect-bad-quads") == dict(
        scanquad.PRESETS["quality"], unfold_pleats=False, repair_corners=False, reconnect_bad_quads=False)
    assert parse("--preset", "raw") == scanquad.PRESETS["raw"]
    assert parse("--align", "adaptive") == dict(scanquad.PRESETS["quality"], align="adaptive")
    assert script.build_parser(scanquad.PRESETS, scanquad.api.ALIGN_MODES).parse_args(
        ["in.xyz", "--align", "adaptive_regular"]).align == "adaptive_regular"


def _read_obj_quads(path):
    """(#V by 3 Z-up vertices, #F by 4 quads) of an OBJ the script wrote (Y up)."""
    vertices = pointio.from_obj_axes(pointio.read_points(path))
    quads = np.array([[int(t.split("/")[0]) - 1 for t in line.split()[1:]]
                      for line in open(path) if line.startswith("f ")], dtype=np.int32)
    return vertices, quads


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """Two spheres far apart."""
    points = np.concatenate([sphere_points(3000, seed=1),
                             sphere_points(3000, seed=2) + np.float32([6.0, 0.0, 0.0])])
    path = tmp_path_factory.mktemp("pair") / "pair.xyz"
    pointio.write_xyz(path, points)
    return path


def test_new_flags_end_to_end(pair, tmp_path):
    base = ("--preset", "raw", "--topology", "auto", "--leaf-size", 60, "--reduce-singularities",
            "--smooth", 3)
    code, out, err = quadmesh(pair, tmp_path / "a.obj", *base)
    assert code == 0, err
    line = next(l for l in out.splitlines() if l.startswith("pair.xyz:"))
    assert "genus 0, 2 components" in line, line
    v_a, q_a = _read_obj_quads(tmp_path / "a.obj")
    check = scanquad.check_mesh(v_a, q_a)
    assert check["watertight"] and check["components"] == 2

    code, out, err = quadmesh(pair, tmp_path / "b.obj", *base, "--subdiv", 1,
                              "--no-project-subdivision")
    assert code == 0, err
    v_b, q_b = _read_obj_quads(tmp_path / "b.obj")
    # a leaf size counts at the final resolution: the base mesh has leaves of 4 * 60 points
    direct = scanquad.quad_mesh(pointio.read_points(pair), topology="auto", leaf_size=240,
                                reduce_singularities=True, smooth_iterations=3,
                                subdivision_levels=1, project_subdivision=False)
    np.testing.assert_array_equal(q_b, direct.quads)  # the flags reached the API as given
    np.testing.assert_allclose(v_b, direct.vertices, atol=1e-9)  # OBJ: 17 digits, Y up read back


def test_out_of_range_flag_is_reported_by_the_api(inputs, tmp_path):
    code, _, err = quadmesh(inputs / "egg.xyz", tmp_path / "x.obj", "--fill-weight-phi", 1.5)
    assert code == 2 and "fill_weights" in err


# ------------------------------------------------------------------------ issue 24

def torus_points(count=6000, seed=3):
    """#count by 3 float32 points on a torus (radii 1 and 0.35): genus 1."""
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(0, 2 * np.pi, (2, count))
    r = 1.0 + 0.35 * np.cos(v)
    return np.stack([r * np.cos(u), r * np.sin(u), 0.35 * np.sin(v)], axis=1).astype(np.float32)


def test_defaults_are_the_operators(tmp_path):
    # issue 24, point 2: with no option the command line meshes as the operator does (quality
    # preset, 5000 faces): the torus keeps its hole, and both give the same mesh.
    import bpy
    from conftest import make_cloud, mesh_arrays, select

    points = torus_points()
    path = tmp_path / "torus.ply"
    pointio.write_ply(path, points)  # float32, as Blender holds the cloud
    code, out, err = quadmesh(path, tmp_path / "torus.obj")
    assert code == 0, err
    line = next(l for l in out.splitlines() if l.startswith("torus.ply:"))
    assert "-> 5,000 quads" in line and "genus 1," in line, line
    cli_vertices, cli_quads = _read_obj_quads(tmp_path / "torus.obj")

    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    select(make_cloud("Torus", points))
    assert bpy.ops.object.scanquad_mesh() == {"FINISHED"}
    vertices, quads = mesh_arrays(bpy.data.objects["Torus_quads"].data)
    np.testing.assert_array_equal(quads, cli_quads)
    np.testing.assert_allclose(vertices, cli_vertices, atol=1e-6)  # the .blend is float32
    assert scanquad.check_mesh(vertices, quads)["genus"] == 1


def test_folder_runs_skip_their_own_results_and_non_point_files(tmp_path):
    # issue 24, point 8: `-- f2 f2` twice meshes only the scan, and a notes.txt is a note.
    folder = tmp_path / "f2"
    folder.mkdir()
    pointio.write_xyz(folder / "torus.xyz", torus_points(2000))
    (folder / "notes.txt").write_text("The scan was taken with the turntable at 1 rpm.\n")
    options = ("--preset", "raw", "--target-faces", 100)
    code, first, err = quadmesh(folder, folder, *options)
    assert code == 0, err  # a skipped file is not a failure
    assert "skipped notes.txt: not point data" in first and "1 of 1 files meshed, 1 skipped" in first
    # a result renamed is still known by the mark ScanQuad writes into it, and "<name>_quads"
    # next to "<name>" by its name
    (folder / "mesh.obj").write_bytes((folder / "torus_quads.obj").read_bytes())
    pointio.write_xyz(folder / "torus_quads.xyz", torus_points(500))
    code, second, err = quadmesh(folder, folder, *options)
    assert code == 0, err
    for words in ("skipped torus_quads.obj: this run writes it", "skipped mesh.obj: a ScanQuad result",
                  "skipped torus_quads.xyz: a ScanQuad result of torus", "skipped notes.txt: not point data",
                  "1 of 1 files meshed, 4 skipped"):
        assert words in second, (words, second)
    assert sorted(os.listdir(folder)) == ["mesh.obj", "notes.txt", "torus.xyz", "torus_quads.obj",
                                          "torus_quads.xyz"]


def test_a_folder_with_nothing_to_mesh_is_a_bad_argument(tmp_path):
    script = _script_module()
    (tmp_path / "readme.txt").write_text("nothing here\n")
    args = script.build_parser().parse_args([str(tmp_path)])
    with pytest.raises(ValueError, match="no point files .* to mesh in this folder; readme.txt: not point data"):
        script.plan(args, pointio.POINT_SUFFIXES, pointio.looks_like_points)


def test_report_and_progress(inputs, tmp_path):
    # issue 24, point 9: --report has the figures of every file; --progress a line per stage.
    folder = tmp_path / "batch"
    folder.mkdir()
    pointio.write_xyz(folder / "a_torus.xyz", torus_points(3000))
    (folder / "b_broken.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 900\n"
                                          b"property float x\nproperty float y\nproperty float z\nend_header\n1 2 3\n")
    report = tmp_path / "report.json"
    # 800 faces: at 300 the quality preset's construction along the surface closes this torus's
    # hole (issue 23 open: the handles from the data at coarse resolutions); at 1000 and 1200 its
    # fill-up closes a loop with an extra vertex, which the report lists as a warning.
    code, out, err = quadmesh(folder, tmp_path / "out", "--target-faces", 800, "--report", report,
                              "--progress")
    assert code == 1, err
    data = json.loads(report.read_text())
    assert data["density"] == {"mode": "faces", "value": 800}
    assert data["options"]["topology"] == "auto"  # the quality preset
    assert data["summary"] == {"meshed": 1, "failed": 1, "skipped": 0}
    good, bad = data["files"]
    assert bad["status"] == "failed" and "b_broken.ply" in bad["error"]
    assert good["status"] == "meshed" and good["points"] == 3000
    assert good["genus"] == 1 and good["components"] == 1 and good["warnings"] == []
    assert all(good["guarantees"].values()) and set(good["guarantees"]) >= {
        "watertight", "manifold", "oriented", "outward", "quads_only"}
    assert good["seconds"]["meshing"] > 0 and "fillup" in good["seconds"]["stages"]
    vertices, quads = _read_obj_quads(good["output"])
    assert len(quads) == good["faces"] and len(vertices) == good["vertices"]
    assert good["offset"] == [0.0, 0.0, 0.0]
    # one line per stage on stderr, with the share of the file done, only moving forward
    lines = [l for l in err.splitlines() if l.startswith("  a_torus.xyz:")]
    shares = [int(l.split(":")[1].split("%")[0]) for l in lines]
    assert len(lines) >= 10 and shares == sorted(shares) and shares[-1] >= 80, err
    for stage in ("closing the surface", "subdividing", "smoothing"):
        assert any(l.endswith(stage) for l in lines), stage


def test_large_coordinates_keep_their_precision_in_every_format(tmp_path):
    # issue 24, point 5: the bunny moved to UTM-like coordinates, read in double: OBJ and PLY
    # hold doubles, GLB and .blend the mesh re-centred with the offset in the node's translation
    # and the object's location (and in the report). float32 would step by 0.5 there.
    import bpy

    points = pointio.read_points(BUNNY).astype(np.float64) + [5e5, 4.65e6, 0.0]
    source = tmp_path / "scan.ply"
    pointio.write_ply(source, points, double=True)
    options = ("--preset", "raw", "--target-faces", 400)
    direct = scanquad.quad_mesh(pointio.read_points(source), target_faces=400, **scanquad.PRESETS["raw"])
    assert np.abs(direct.vertices.astype(np.float32) - direct.vertices).max() > 0.05  # float32 would lose
    got = {}
    for fmt in ("obj", "ply", "glb", "blend"):
        code, out, err = quadmesh(source, tmp_path / ("geo." + fmt), *options, "--report",
                                  tmp_path / (fmt + ".json"))
        assert code == 0, err
        got[fmt] = json.loads((tmp_path / (fmt + ".json")).read_text())["files"][0]
    assert got["glb"]["offset"] == got["blend"]["offset"] == [500000.0, 4650000.0, 0.0]
    assert got["obj"]["offset"] == got["ply"]["offset"] == [0.0, 0.0, 0.0]  # absolute doubles
    obj_vertices, obj_quads = _read_obj_quads(tmp_path / "geo.obj")
    np.testing.assert_array_equal(obj_quads, direct.quads)
    assert np.abs(obj_vertices - direct.vertices).max() < 1e-9
    ply = pointio.read_points(tmp_path / "geo.ply")
    assert ply.dtype == np.float64 and np.array_equal(ply, direct.vertices)
    glb, _, node, _ = read_glb(tmp_path / "geo.glb")
    assert node["translation"] == [500000.0, 0.0, -4650000.0]  # Y up
    assert len(glb) == len(direct.vertices)
    nearest = np.linalg.norm(glb[:, None, :] - direct.vertices[None, :, :], axis=2).min(axis=1)
    assert nearest.max() < 1e-6  # the exporter may order the vertices its own way
    with bpy.data.libraries.load(str(tmp_path / "geo.blend")) as (data_from, data_to):
        data_to.objects = ["scan_quads"]
    obj = data_to.objects[0]
    assert tuple(obj.location) == (500000.0, 4650000.0, 0.0)
    co = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.vertices.foreach_get("co", co)
    assert np.abs(co.reshape(-1, 3) + np.array(obj.location) - direct.vertices).max() < 1e-6
    mesh = obj.data
    bpy.data.objects.remove(obj)
    bpy.data.meshes.remove(mesh)
