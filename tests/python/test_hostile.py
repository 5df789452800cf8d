"""Hostile inputs (tests/HOSTILE_INPUTS.md): each row of the table is a test here. Every input
either gives a mesh that keeps every guarantee, or a clear ValueError / MemoryError / Cancelled;
never a crash, an abort or a hang."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

try:
    import scanquad
except ImportError:  # run without PYTHONPATH=addon
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "addon"))
    import scanquad

UNDER_ASAN = "asan" in os.environ.get("LD_PRELOAD", "")


def sphere(n, seed=1):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    return p / np.linalg.norm(p, axis=1)[:, None]


def meshes(points, **options):
    """Meshes `points` and checks every SPEC guarantee; returns the QuadMesh."""
    m = scanquad.quad_mesh(points, **options)
    c = scanquad.check_mesh(m.vertices, m.quads)
    for key in ("quads_only", "all_vertices_used", "finite", "watertight", "manifold", "oriented", "outward"):
        assert c[key], (key, c)
    assert c["genus"] == 0 and c["components"] == 1, c
    assert len(m.quads) > 0 and m.quads.dtype == np.int32
    return m


def rejects(points, error=ValueError, **options):
    with pytest.raises(error) as info:
        scanquad.quad_mesh(points, **options)
    message = str(info.value)
    assert message, "an error without a message"
    return message


# ------------------------------------------------------------------------------ unusable clouds

def test_empty():
    msg = rejects(np.zeros((0, 3)))
    assert msg == "no points: give an N by 3 array with at least 8 points", msg


def test_under_eight_points():
    msg = rejects(sphere(7))
    assert msg.startswith("too few points: ScanQuad needs at least 8 points with finite coordinates"), msg
    assert msg.endswith("got 7"), msg


def test_all_identical():
    msg = rejects(np.full((1000, 3), 2.5))
    assert msg.startswith("all 1000 points coincide: there is no surface to mesh"), msg


def test_collinear():
    t = np.linspace(-1, 1, 500)[:, None]
    msg = rejects(t * np.array([[1.0, 2.0, 3.0]]) + 5.0)
    assert msg.startswith("all points lie on one line"), msg


def test_two_points_repeated_1000_times():
    pts = np.repeat(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]), 1000, axis=0)
    msg = rejects(pts)
    assert msg.startswith("all points lie on one line"), msg


@pytest.mark.parametrize("dtype", ["int32", "int64", "uint8", "bool"])
def test_integer_dtypes_are_converted(dtype):
    rng = np.random.default_rng(3)
    pts = rng.integers(-50, 50, size=(3000, 3))
    pts = pts[np.abs(pts).max(axis=1) > 0]
    if dtype in ("uint8", "bool"):
        pts = (rng.integers(0, 255, size=(3000, 3)) if dtype == "uint8" else rng.integers(0, 2, size=(3000, 3)))
    m = meshes(pts.astype(dtype), target_faces=30 if dtype == "bool" else None)
    assert m.vertices.dtype == np.float64


@pytest.mark.parametrize("arr", [np.zeros((10, 3), dtype=complex), np.array([["a", "b", "c"]] * 10),
                                 np.array([[object()] * 3] * 10)])
def test_non_real_dtypes(arr):
    msg = rejects(arr)
    assert "points must hold real numbers (float32 or float64)" in msg, msg


@pytest.mark.parametrize("shape", [(100, 2), (100, 4), (300,), (10, 10, 3), ()])
def test_wrong_shapes(shape):
    msg = rejects(np.zeros(shape))
    assert msg.startswith("points must be an N by 3 array (one x, y, z row per point); got shape"), msg


def test_ragged_list():
    msg = rejects([[0, 0, 0], [1, 2]])
    assert msg.startswith("points must be an N by 3 array of numbers"), msg


# ------------------------------------------------------------------- clouds that must be meshed

def test_nan_and_inf_mixed_in():
    pts = sphere(3000)
    pts[::10, 0] = np.nan
    pts[5::10, 1] = np.inf
    pts[7::50, 2] = -np.inf
    m = meshes(pts)
    dropped = m.report["points_dropped"]
    assert dropped == 600 + 60
    assert "dropped %d points with NaN or Inf coordinates" % dropped in m.report["warnings"]


def test_needle_1000_1_1():
    m = meshes(sphere(4000) * np.array([1000.0, 1.0, 1.0]))
    extent = m.vertices.max(axis=0) - m.vertices.min(axis=0)
    assert extent[0] > 100 * extent[1]


def test_rectified_needle_stays_thin():
    # Squaring the tiles of a part thinner than a tile would inflate it: corners stay in their box.
    m = meshes(sphere(4000) * np.array([1000.0, 1.0, 1.0]), rectify_iterations=3)
    assert np.abs(m.vertices[:, 1:]).max() <= 1.0 + 1e-6


def test_offset_1e9():
    m = meshes(sphere(3000) + 1e9)
    assert np.all(np.abs(m.vertices - 1e9) <= 1.0 + 1e-6)


def test_scale_1e_minus_9():
    m = meshes(sphere(3000) * 1e-9)
    assert np.abs(m.vertices).max() <= 1.0000001e-9


def test_every_point_duplicated_100_times():
    m = meshes(np.repeat(sphere(300), 100, axis=0))
    assert m.report["points"] == 30000


def test_two_clusters_far_apart():
    pts = np.concatenate([sphere(2000, seed=4), sphere(2000, seed=5) + np.array([1e6, 0, 0])])
    meshes(pts)  # the default topology ("sphere") gives one closed component over both


def test_half_uniform_outliers_around_a_sphere():
    rng = np.random.default_rng(6)
    pts = np.concatenate([sphere(3000), rng.uniform(-2, 2, size=(3000, 3))])
    meshes(pts)


def test_float32_odd_strides_and_reversed_views():
    big = np.zeros((3000, 7), dtype=np.float32)
    big[:, 1:6:2] = sphere(3000)
    meshes(big[::-1, 1:6:2])


# -------------------------------------------------------------------------- memory and cancel

MEMORY_SCRIPT = textwrap.dedent("""
    import resource, sys
    import numpy as np
    import scanquad
    n = 100_000_000
    pts = np.zeros((n, 3), dtype=np.float32)     # 1.2 GB, all but a few rows left zero
    pts[:8] = [[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)]
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    # Address space for what is mapped now plus 1 GB: the core's own copy (another 1.2 GB) fails.
    with open("/proc/self/statm") as f:
        mapped = int(f.read().split()[0]) * resource.getpagesize()
    resource.setrlimit(resource.RLIMIT_AS, (mapped + (1 << 30), hard))
    try:
        scanquad.quad_mesh(pts)
    except MemoryError as e:
        print("MemoryError:", e)
        sys.exit(0)
    except ValueError as e:
        print("ValueError:", e)
        sys.exit(0)
    print("no error")
    sys.exit(3)
""")


@pytest.mark.skipif(UNDER_ASAN, reason="ASan reserves terabytes of address space: RLIMIT_AS cannot work")
def test_100m_points_on_too_little_memory():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    run = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT], capture_output=True, text=True, env=env,
                         timeout=600)
    assert run.returncode == 0, (run.returncode, run.stdout, run.stderr[-2000:])  # not -6 (abort)
    out = run.stdout.strip()
    assert out.startswith("MemoryError: not enough memory"), out


def stage_names():
    names = []
    scanquad.quad_mesh(sphere(2000), progress=lambda s, f: names.append(s) or True)
    return list(dict.fromkeys(names))


def test_stage_names_include_the_pipeline_stages():
    names = stage_names()
    for stage in ("input", "kdtree", "leaf_fit", "tiles", "orient_tiles", "interconnect", "fillup", "orient"):
        assert stage in names, names


@pytest.mark.parametrize("options", [{}, {"smooth_iterations": 2, "subdivision_levels": 1,
                                          "reduce_singularities": True, "rectify_iterations": 2}],
                         ids=["raw", "all-stages"])
def test_cancel_at_every_stage(options):
    names = []
    scanquad.quad_mesh(sphere(2000), progress=lambda s, f: names.append(s) or True, **options)
    stages = list(dict.fromkeys(names))
    assert len(stages) >= 7, stages
    for stage in stages:
        calls = []

        def cancel(s, f, stage=stage):
            calls.append(s)
            return s != stage

        with pytest.raises(scanquad.Cancelled) as info:
            scanquad.quad_mesh(sphere(2000), progress=cancel, **options)
        assert str(info.value) == "quad_mesh was cancelled by its progress callback"
        assert calls[-1] == stage  # stopped at that stage's first call, ran nothing after it


def test_a_long_rectification_reports_progress_and_cancels_between_rounds():
    # The API's most rounds (1000) on 5001 tiles: measured 0.3 s in the rectification, which
    # reported no progress between its start and its end; a callback now stops it between rounds.
    seen = []

    def cancel_mid_rectification(stage, fraction):
        seen.append((stage, fraction))
        return not (stage == "tiles" and 0.0 < fraction < 1.0)

    with pytest.raises(scanquad.Cancelled):
        scanquad.quad_mesh(sphere(100000), target_faces=20000, rectify_iterations=1000,
                           progress=cancel_mid_rectification)
    stage, fraction = seen[-1]
    assert stage == "tiles" and 0.0 < fraction < 1.0, seen[-3:]


def test_a_progress_callback_that_raises_stops_the_run():
    def boom(stage, fraction):
        if stage == "fillup":
            raise KeyError("from the callback")
        return True

    with pytest.raises(KeyError, match="from the callback"):
        scanquad.quad_mesh(sphere(2000), progress=boom)
