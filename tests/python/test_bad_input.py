"""Unusable input and options: a ValueError that says what is wrong; never a crash or output."""

import numpy as np
import pytest

from sq_helpers import assert_guarantees, sphere  # noqa: F401  (sys.path set by sq_helpers)

import scanquad


@pytest.fixture(scope="module")
def cloud():
    return sphere(2000, seed=51)


def rejects(points, *words, **kwargs):
    with pytest.raises(ValueError) as info:
        scanquad.quad_mesh(points, **kwargs)
    msg = str(info.value).lower()
    for w in words:
        assert w.lower() in msg, (w, msg)
    return msg


# ------------------------------------------------------------------------------------ clouds

def test_no_points():
    rejects(np.zeros((0, 3)), "no points")
    rejects([], "n by 3")


@pytest.mark.parametrize("n", [1, 2, 7])
def test_fewer_than_eight_points(n):
    rejects(sphere(n), "too few points", "8", "got %d" % n)


def test_fewer_than_eight_finite_points():
    pts = sphere(12)
    pts[:5, 1] = np.nan
    msg = rejects(pts, "too few points", "got 7")
    assert "nan" in msg
    all_nan = np.full((100, 3), np.nan)
    rejects(all_nan, "too few points", "got 0")
    rejects(np.full((100, 3), np.inf), "too few points")


def test_all_points_coincide():
    rejects(np.tile([1.0, 2.0, 3.0], (100, 1)), "coincide")
    rejects(np.zeros((50, 3), dtype=np.float32), "coincide")


def test_all_points_on_one_line():
    t = np.linspace(0, 1, 500)[:, None]
    rejects(t * np.array([1.0, 2.0, 3.0]), "one line")
    rejects(1e7 + t * np.array([0.0, 0.0, 1e-3]), "one line")
    rejects(t * np.array([1.0, 0.0, 0.0]), "one line")


def test_eight_points_are_enough():
    assert_guarantees(scanquad.quad_mesh(sphere(8)))


# -------------------------------------------------------------------------- shapes and dtypes

@pytest.mark.parametrize("shape", [(100, 2), (100, 4), (300,), (10, 10, 3), (3, 100), (100, 1), (100, 0)])
def test_wrong_shapes(shape):
    rejects(np.ones(shape), "n by 3", "shape")


def test_scalar_and_ragged():
    rejects(5.0, "n by 3")
    rejects([[0, 0, 0], [1, 1]], "n by 3")


@pytest.mark.parametrize("arr", [
    np.ones((100, 3), dtype=np.complex128),
    np.full((100, 3), "1.0"),
    np.array([[object()] * 3] * 100, dtype=object),
    np.zeros((100, 3), dtype="datetime64[s]"),
])
def test_wrong_dtypes(arr):
    rejects(arr, "dtype")


# ----------------------------------------------------------------------------------- options

@pytest.mark.parametrize("value,words", [
    (5, ("target_faces", "at least 6")),
    (0, ("target_faces", "at least 6")),
    (-10, ("target_faces",)),
    (100.0, ("target_faces", "whole number")),
    (True, ("target_faces", "whole number")),
    ("100", ("target_faces", "whole number")),
])
def test_bad_target_faces(cloud, value, words):
    rejects(cloud, *words, target_faces=value)


@pytest.mark.parametrize("value", [0, -1, 2.5, False, None])
def test_bad_leaf_size(cloud, value):
    rejects(cloud, "leaf_size", leaf_size=value)


@pytest.mark.parametrize("value", ["diagonal", "AXIS", None, 1, "adaptive-regular"])
def test_bad_align(cloud, value):
    rejects(cloud, "align", "axis, adaptive, adaptive_regular", align=value)


def test_bad_subdivision_levels(cloud):
    rejects(cloud, "subdivision_levels", "0 to 3", subdivision_levels=4)
    rejects(cloud, "subdivision_levels", subdivision_levels=-1)


@pytest.mark.parametrize("key", ["rectify_iterations", "smooth_iterations"])
def test_bad_iterations(cloud, key):
    rejects(cloud, key, **{key: -1})
    rejects(cloud, key, **{key: 1.5})


@pytest.mark.parametrize("weights", [(0.5, 0.6), (1.0, 1.0), (-0.5, 1.5), (0.2,), "ab", None, (np.nan, 0.5)])
def test_bad_fill_weights(cloud, weights):
    rejects(cloud, "fill_weights", fill_weights=weights)


def test_good_fill_weights(cloud):
    for w in ((1.0, 0.0), (0.0, 1.0), (0.3, 0.7)):
        assert_guarantees(scanquad.quad_mesh(cloud, fill_weights=w))


@pytest.mark.parametrize("value", [0.5, 11, np.nan])
def test_bad_interconnect_lambda(cloud, value):
    rejects(cloud, "interconnect_lambda", interconnect_lambda=value)


@pytest.mark.parametrize("value", [1, "progress", object()])
def test_progress_not_callable(cloud, value):
    rejects(cloud, "progress", "callable", progress=value)


def test_unknown_keyword(cloud):
    with pytest.raises(TypeError):
        scanquad.quad_mesh(cloud, leafsize=10)


# --------------------------------------------------------------------------- nothing printed

def test_native_code_prints_nothing(cloud, capfd):
    bad = cloud.copy()
    bad[::50] = np.nan
    scanquad.quad_mesh(bad, target_faces=100, progress=lambda s, f: True)
    scanquad.quad_mesh(cloud[:20], target_faces=1000)  # too few points for the target: a warning
    scanquad.quad_mesh(np.zeros((100, 3)) + np.array([[1.0, 0, 0]]) * np.arange(100)[:, None] ** 0.5
                       + np.array([[0, 1.0, 0]]) * (np.arange(100)[:, None] % 3))
    scanquad.check_mesh(np.zeros((4, 3)), np.array([[0, 1, 2, 3]]))
    for pts in (np.zeros((0, 3)), sphere(3), np.ones((50, 3)), np.linspace(0, 1, 30)[:, None] * [1, 1, 1]):
        with pytest.raises(ValueError):
            scanquad.quad_mesh(pts)
    with pytest.raises(scanquad.Cancelled):
        scanquad.quad_mesh(cloud, progress=lambda s, f: False)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


@pytest.mark.parametrize("key,value", [
    ("target_faces", 10**30),
    ("leaf_size", 10**30),
    ("rectify_iterations", 2**40),
    ("smooth_iterations", 2**40),
])
def test_out_of_range_whole_numbers_are_value_errors(cloud, key, value):
    # Not pybind11's "Unable to cast Python instance to C++ type" RuntimeError.
    rejects(cloud, key, **{key: value})


def test_interconnect_lambda_of_the_wrong_type(cloud):
    rejects(cloud, "interconnect_lambda", interconnect_lambda=None)
    rejects(cloud, "interconnect_lambda", interconnect_lambda="four")


@pytest.mark.parametrize("scale", [1e-300, 1e-200, 1e-100, 1e100, 1e200, 1e300])
def test_extreme_scales_are_surfaces_not_lines(scale):
    # A unit sphere scaled by any finite factor is the same surface (SPEC: input is centred and
    # scaled; input.cpp's second moments must not overflow or underflow).
    m = scanquad.quad_mesh(sphere(1000) * scale)
    assert_guarantees(m)
