"""The numpy-level API: dtypes and memory layouts, the input left alone, progress, cancel, report."""

import threading

import numpy as np
import pytest

from sq_helpers import assert_guarantees, ellipsoid, sphere  # noqa: F401  (sys.path set by sq_helpers)

import scanquad

STAGES = {"input", "kdtree", "leaf_fit", "tiles", "orient_tiles", "interconnect", "fillup", "orient"}


@pytest.fixture(scope="module")
def cloud():
    return ellipsoid(6000, (2, 1, 0.7), seed=41)


def same_mesh(a, b):
    return a.vertices.tobytes() == b.vertices.tobytes() and a.quads.tobytes() == b.quads.tobytes()


def test_public_names():
    for name in ("quad_mesh", "check_mesh", "Cancelled", "PRESETS", "QuadMesh"):
        assert hasattr(scanquad, name), name
    assert {"raw", "quality"} <= set(scanquad.PRESETS)
    assert issubclass(scanquad.Cancelled, Exception)


def test_output_types(cloud):
    m = scanquad.quad_mesh(cloud)
    assert isinstance(m, scanquad.QuadMesh)
    assert m.vertices.dtype == np.float64 and m.vertices.shape[1] == 3 and m.vertices.flags.c_contiguous
    assert m.quads.dtype == np.int32 and m.quads.shape[1] == 4 and m.quads.flags.c_contiguous
    assert m.triangles().shape == (2 * len(m.quads), 3)
    assert_guarantees(m)


@pytest.mark.parametrize("preset", ["raw", "quality", "detail"])
def test_presets_are_valid_options(cloud, preset):
    assert_guarantees(scanquad.quad_mesh(cloud, **scanquad.PRESETS[preset]))


def test_float32_and_float64(cloud):
    c32 = cloud.astype(np.float32)
    a = scanquad.quad_mesh(c32)
    b = scanquad.quad_mesh(c32.astype(np.float64))  # the same values in float64
    assert_guarantees(a)
    assert same_mesh(a, b)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_non_contiguous_and_read_only_arrays_give_the_same_mesh(cloud, dtype):
    base = np.ascontiguousarray(cloud, dtype=dtype)
    ref = scanquad.quad_mesh(base)
    wide = np.concatenate([base, -base], axis=1)  # (N, 6): x y z and three more columns
    fortran = np.asfortranarray(base)
    doubled = np.repeat(base, 2, axis=0)
    readonly = base.copy()
    readonly.flags.writeable = False
    reversed_cols = np.ascontiguousarray(base[:, ::-1])[:, ::-1]  # a negative column stride
    for arr in (wide[:, :3], fortran, doubled[::2], readonly, reversed_cols):
        assert np.array_equal(arr, base)
        m = scanquad.quad_mesh(arr)
        assert same_mesh(m, ref)
    # A negative row stride holds the same points in reverse order: a valid mesh either way.
    assert_guarantees(scanquad.quad_mesh(base[::-1]))


def test_the_input_array_is_not_modified(cloud):
    arr = cloud.copy()
    arr32 = cloud.astype(np.float32)
    before, before32 = arr.copy(), arr32.copy()
    scanquad.quad_mesh(arr)
    scanquad.quad_mesh(arr32, target_faces=100)
    with_nan = arr.copy()
    with_nan[::100] = np.nan
    nan_before = with_nan.copy()
    scanquad.quad_mesh(with_nan)
    assert np.array_equal(arr, before)
    assert np.array_equal(arr32, before32)
    assert np.array_equal(with_nan, nan_before, equal_nan=True)


@pytest.mark.parametrize("dtype", [np.int32, np.int64, np.int16, np.uint8, np.float16, np.longdouble])
def test_other_real_dtypes_work(dtype):
    rng = np.random.default_rng(3)
    pts = rng.integers(0, 100, size=(2000, 3)).astype(dtype)
    m = scanquad.quad_mesh(pts)
    assert_guarantees(m)
    assert m.report["points"] == 2000


def test_lists_work():
    pts = sphere(200).tolist()
    assert_guarantees(scanquad.quad_mesh(pts))


def test_progress_stages_fractions_and_completion(cloud):
    calls = []
    m = scanquad.quad_mesh(cloud, progress=lambda stage, f: calls.append((stage, f)) or True)
    assert_guarantees(m)
    assert calls
    last = {}
    for stage, f in calls:
        assert isinstance(stage, str) and stage in STAGES, stage
        assert isinstance(f, float) and 0.0 <= f <= 1.0, f
        assert f >= last.get(stage, 0.0), (stage, f, last)
        last[stage] = f
    assert set(last) == STAGES
    assert all(f == 1.0 for f in last.values()), last
    assert calls[-1][1] == 1.0


def test_progress_returning_none_continues(cloud):
    assert_guarantees(scanquad.quad_mesh(cloud, progress=lambda stage, f: None))


@pytest.mark.parametrize("stop_stage", sorted(STAGES))
def test_returning_false_cancels(cloud, stop_stage):
    seen = []

    def progress(stage, f):
        seen.append(stage)
        return stage != stop_stage

    with pytest.raises(scanquad.Cancelled):
        scanquad.quad_mesh(cloud, progress=progress)
    assert seen[-1] == stop_stage


def test_exceptions_in_the_callback_propagate_unchanged(cloud):
    class Boom(Exception):
        pass

    err = Boom("from the callback")

    def progress(stage, f):
        if stage == "interconnect":
            raise err

    with pytest.raises(Boom) as info:
        scanquad.quad_mesh(cloud, progress=progress)
    assert info.value is err
    with pytest.raises(KeyboardInterrupt):
        scanquad.quad_mesh(cloud, progress=lambda s, f: (_ for _ in ()).throw(KeyboardInterrupt()))
    # The module still works afterwards.
    assert_guarantees(scanquad.quad_mesh(cloud))


def test_gil_is_released():
    pts = sphere(1_000_000, seed=5)
    ticks = []
    done = threading.Event()

    def ticker():
        while not done.is_set():
            ticks.append(1)
            done.wait(0.001)

    t = threading.Thread(target=ticker)
    t.start()
    try:
        scanquad.quad_mesh(pts, leaf_size=10)
    finally:
        done.set()
        t.join()
    assert len(ticks) > 5


def test_report_keys_and_values(cloud):
    m = scanquad.quad_mesh(cloud, leaf_size=50)
    r = m.report
    for key in ("points", "points_dropped", "leaves", "tiles", "vertices", "faces", "seconds", "fallbacks", "warnings"):
        assert key in r, key
    assert r["points"] == len(cloud)
    assert r["points_dropped"] == 0
    assert r["vertices"] == len(m.vertices) and r["faces"] == len(m.quads)
    assert r["leaves"] == 4 * r["tiles"]
    if r["fallbacks"]["fillup_split_vertices"] == 0:
        assert r["leaves"] == r["vertices"]
    assert r["faces"] == r["vertices"] - 2
    assert r["leaves"] * 50 >= r["points"] and r["leaves"] & (r["leaves"] - 1) == 0
    seconds = r["seconds"]
    assert set(seconds) == STAGES | {"total"}
    assert all(isinstance(s, float) and s >= 0 for s in seconds.values())
    assert abs(seconds["total"] - sum(v for k, v in seconds.items() if k != "total")) < 1e-6
    assert set(r["fallbacks"]) >= {"leaf_plane_fits", "interconnect_relaxed", "fillup_relaxed", "fillup_split_vertices"}
    assert all(isinstance(v, int) and v >= 0 for v in r["fallbacks"].values())
    assert r["warnings"] == []
    assert isinstance(r["flipped_outward"], bool)


def test_non_finite_rows_are_dropped_counted_and_warned(cloud):
    pts = cloud.copy()
    pts[0, 0] = np.nan
    pts[5, 1] = np.inf
    pts[9, 2] = -np.inf
    pts[17] = np.nan
    m = scanquad.quad_mesh(pts)
    assert_guarantees(m)
    assert m.report["points_dropped"] == 4
    assert m.report["points"] == len(pts) - 4
    assert any("4" in w and ("NaN" in w or "Inf" in w) for w in m.report["warnings"]), m.report["warnings"]
    # Dropping them gives the same mesh as removing them first.
    clean = np.delete(pts, [0, 5, 9, 17], axis=0)
    assert same_mesh(m, scanquad.quad_mesh(clean))


def test_check_mesh_on_hand_made_meshes():
    v = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], dtype=np.float64)
    q = np.array([[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]], dtype=np.int32)
    r = scanquad.check_mesh(v, q)
    assert r["watertight"] and r["manifold"] and r["oriented"] and r["outward"]
    assert (r["euler"], r["genus"], r["components"]) == (2, 0, 1)
    assert abs(r["signed_volume"] - 1.0) < 1e-12
    r = scanquad.check_mesh(v, q[:, ::-1])
    assert r["oriented"] and not r["outward"]
    r = scanquad.check_mesh(v, q[:5])
    assert not r["watertight"] and r["boundary_edges"] == 4 and r["genus"] is None
    # Any integer dtype and lists work.
    assert scanquad.check_mesh(v.tolist(), q.astype(np.int64).tolist())["watertight"]
    with pytest.raises(ValueError, match="quads"):
        scanquad.check_mesh(v, q[:, :3])
    with pytest.raises(ValueError, match="vertices"):
        scanquad.check_mesh(v[:, :2], q)
    with pytest.raises(ValueError, match="vertex 8"):
        scanquad.check_mesh(v, q + 1)
    with pytest.raises(ValueError, match="integer"):
        scanquad.check_mesh(v, q.astype(np.float64))


def test_check_mesh_with_a_non_finite_vertex_is_not_outward():
    v = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], dtype=np.float64)
    q = np.array([[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]], dtype=np.int32)
    v[3, 1] = np.nan
    r = scanquad.check_mesh(v, q)
    assert r["finite"] is False
    assert r["outward"] is False, "outward cannot be established with a NaN vertex"
    assert r["flat"] is False
