"""blender_scripts/quadmesh.py end to end, each run in its own `blender -b --factory-startup`."""

import importlib.util
import inspect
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
                 "--align-depth", "--threads"):
        assert word in out


@pytest.mark.parametrize("source,suffix", [("ply", "obj"), ("xyz", "ply"), ("obj", "blend")])
def test_one_file(inputs, tmp_path, source, suffix):
    name = next(n for n in os.listdir(inputs) if n.endswith("." + source))
    target = tmp_path / ("result." + suffix)
    code, out, err = quadmesh(inputs / name, target, "--target-faces", 401)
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


def test_default_output_next_to_input(inputs):
    code, _, err = quadmesh(inputs / "egg.xyz", "--leaf-size", 60)
    assert code == 0, err
    assert (inputs / "egg_quads.obj").exists()
    os.remove(inputs / "egg_quads.obj")


def test_glb_output(inputs, tmp_path):
    code, _, err = quadmesh(inputs / "egg.xyz", tmp_path / "egg.glb")
    assert code == 0, err
    assert (tmp_path / "egg.glb").read_bytes()[:4] == b"glTF"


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
    out_dir = tmp_path / "meshes"
    code, out, err = quadmesh(folder, out_dir, "--format", "ply", "--preset", "raw")
    assert code == 1
    assert "broken.ply" in err and "truncated" in err
    meshed = sorted(os.listdir(out_dir))
    expected = sorted(os.path.splitext(n)[0] + "_quads.ply" for n in os.listdir(folder)
                      if n.endswith((".ply", ".xyz", ".obj")) and n != "broken.ply")
    assert meshed == expected
    assert "3 of 4 files meshed, 1 failed" in out
    for name in meshed:
        assert _read_back_closed(out_dir / name) > 8


def test_missing_file(tmp_path):
    code, _, err = quadmesh(tmp_path / "nowhere.ply", tmp_path / "x.obj")
    assert code == 1
    assert "nowhere.ply" in err and "no such file" in err


def test_unknown_output_suffix(inputs, tmp_path):
    code, _, err = quadmesh(inputs / "egg.xyz", tmp_path / "x.stl")
    assert code == 1 and "unknown output type" in err


def test_options_reach_the_api(inputs, tmp_path):
    code, out, err = quadmesh(inputs / "egg.xyz", tmp_path / "a.obj", "--leaf-size", 200)
    assert code == 0, err
    coarse = _faces_line(out, "egg.xyz")
    code, out, err = quadmesh(inputs / "egg.xyz", tmp_path / "b.obj", "--leaf-size", 25)
    assert code == 0, err
    assert _faces_line(out, "egg.xyz") > 4 * coarse
    code, out, err = quadmesh(inputs / "egg.xyz", tmp_path / "c.obj", "--leaf-size", 0)
    assert code == 1 and "leaf_size" in err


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
    assert parse() == {}  # everything left to the API
    options = parse("--topology", "auto", "--reduce-singularities", "--no-project-subdivision",
                    "--fill-weight-phi", "0.25", "--fill-size-weight", "1.5",
                    "--fill-data-weight", "2", "--interconnect-lambda", "3", "--align",
                    "adaptive", "--align-depth", "5", "--threads", "2", "--smooth", "4",
                    "--subdiv", "1", "--rectify", "2", "--target-faces", "300")
    assert options == dict(topology="auto", reduce_singularities=True, project_subdivision=False,
                           fill_weights=(0.25, 0.75), fill_size_weight=1.5,
                           fill_data_weight=2.0, interconnect_lambda=3.0, align="adaptive",
                           align_depth=5, threads=2, smooth_iterations=4, subdivision_levels=1,
                           rectify_iterations=2, target_faces=300)
    options = parse("--preset", "quality", "--no-reduce-singularities")
    assert options == dict(scanquad.PRESETS["quality"], reduce_singularities=False)
    # The finishing stages' flags, both ways.
    assert parse("--untangle", "--repair-corners", "--unfold-pleats", "--reconnect-bad-quads") == dict(
        untangle=True, repair_corners=True, unfold_pleats=True, reconnect_bad_quads=True)
    assert parse("--preset", "quality", "--no-unfold-pleats", "--no-repair-corners", "--no-reconnect-bad-quads") == dict(
        scanquad.PRESETS["quality"], unfold_pleats=False, repair_corners=False, reconnect_bad_quads=False)
    assert parse("--preset", "raw") == scanquad.PRESETS["raw"]
    assert parse("--align", "adaptive_regular") == dict(align="adaptive_regular")
    assert script.build_parser(scanquad.PRESETS, scanquad.api.ALIGN_MODES).parse_args(
        ["in.xyz", "--align", "adaptive_regular"]).align == "adaptive_regular"


def _read_obj_quads(path):
    vertices = pointio.read_points(path)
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
    base = ("--topology", "auto", "--leaf-size", 60, "--reduce-singularities", "--smooth", 3)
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
    assert len(q_b) == 4 * len(q_a)
    direct = scanquad.quad_mesh(pointio.read_points(pair), topology="auto", leaf_size=60,
                                reduce_singularities=True, smooth_iterations=3,
                                subdivision_levels=1, project_subdivision=False)
    np.testing.assert_array_equal(q_b, direct.quads)  # the flags reached the API as given
    np.testing.assert_allclose(v_b, direct.vertices, atol=1e-5)


def test_out_of_range_flag_is_reported_by_the_api(inputs, tmp_path):
    code, _, err = quadmesh(inputs / "egg.xyz", tmp_path / "x.obj", "--fill-weight-phi", 1.5)
    assert code == 1 and "fill_weights" in err
