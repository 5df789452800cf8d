"""Scan colours (issue 25): read from point files, carried onto the quad mesh by
scanquad.quad_mesh(points, colors=...), written out; accuracy against a known colour function on
a CGAL model, and the two sides of a thin part."""

import os
import sys
import tarfile

import numpy as np
import pytest

from sq_helpers import CGAL_DATA, assert_guarantees, sphere

import scanquad
from scanquad import colors, pointio

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "blender_scripts"))
import bench_colors  # noqa: E402  (the colour function and the measure the benchmark reports)

RNG = np.random.default_rng(25)
PTS = RNG.normal(size=(300, 3))
RGB = RNG.integers(0, 256, size=(300, 3)).astype(np.uint8)


# ------------------------------------------------------------------------------------ readers

def _write_ply(path, columns, fmt="binary_little_endian"):
    """A PLY vertex element of the given (name, numpy type code, values) columns."""
    header = ["ply", "format %s 1.0" % fmt, "element vertex %d" % len(columns[0][2])]
    names = {"f4": "float", "f8": "double", "u1": "uchar", "u2": "ushort", "i4": "int"}
    header += ["property %s %s" % (names[t], n) for n, t, _ in columns] + ["end_header"]
    order = ">" if fmt == "binary_big_endian" else "<"
    rows = np.empty(len(columns[0][2]), dtype=[(n, order + t) for n, t, _ in columns])
    for n, _, values in columns:
        rows[n] = values
    with open(path, "wb") as f:
        f.write(("\n".join(header) + "\n").encode())
        if fmt == "ascii":
            np.savetxt(f, np.column_stack([rows[n] for n, _, _ in columns]), fmt="%.9g")
        else:
            f.write(rows.tobytes())


@pytest.mark.parametrize("fmt", ["binary_little_endian", "binary_big_endian", "ascii"])
def test_ply_uchar_colours_read_exactly(tmp_path, fmt):
    path = tmp_path / "c.ply"
    _write_ply(path, [("x", "f4", PTS[:, 0]), ("y", "f4", PTS[:, 1]), ("z", "f4", PTS[:, 2]),
                      ("red", "u1", RGB[:, 0]), ("green", "u1", RGB[:, 1]), ("blue", "u1", RGB[:, 2])], fmt)
    cloud = colors.read_cloud(path)
    assert cloud.colors.dtype == np.uint8
    np.testing.assert_array_equal(cloud.colors, RGB)
    np.testing.assert_array_equal(cloud.points, pointio.read_points(path))
    assert "0-255" in cloud.note and "red/green/blue" in cloud.note


@pytest.mark.parametrize("names", [("r", "g", "b"), ("diffuse_red", "diffuse_green", "diffuse_blue")])
def test_ply_other_spellings_ushort_and_alpha(tmp_path, names):
    path = tmp_path / "c.ply"
    wide = RGB.astype(np.uint16) * 257
    alpha_name = {"r": "a", "diffuse_red": "diffuse_alpha"}[names[0]]
    _write_ply(path, [("x", "f8", PTS[:, 0]), ("y", "f8", PTS[:, 1]), ("z", "f8", PTS[:, 2])]
               + [(n, "u2", wide[:, k]) for k, n in enumerate(names)] + [(alpha_name, "u2", np.full(300, 65535))])
    cloud = colors.read_cloud(path)
    assert cloud.colors.shape == (300, 4) and cloud.colors.dtype == np.float32
    np.testing.assert_allclose(cloud.colors[:, :3] * 255, RGB, atol=1e-3)
    np.testing.assert_allclose(cloud.colors[:, 3], 1.0)
    assert "0-65535" in cloud.note and "RGBA" in cloud.note


def test_ply_float_colours_scale_decided_from_the_values(tmp_path):
    xyz = [("x", "f4", PTS[:, 0]), ("y", "f4", PTS[:, 1]), ("z", "f4", PTS[:, 2])]
    unit, bytes_ = tmp_path / "unit.ply", tmp_path / "bytes.ply"
    _write_ply(unit, xyz + [(n, "f4", RGB[:, k] / 255.0) for k, n in enumerate(("red", "green", "blue"))])
    _write_ply(bytes_, xyz + [(n, "f4", RGB[:, k].astype(float)) for k, n in enumerate(("red", "green", "blue"))])
    a, b = colors.read_cloud(unit), colors.read_cloud(bytes_)
    assert "0-1" in a.note and "0-255" in b.note
    np.testing.assert_allclose(a.colors * 255, RGB, atol=1e-3)
    np.testing.assert_array_equal(b.colors, RGB)


def test_ply_without_colours_reads_as_before(tmp_path):
    path = tmp_path / "plain.ply"
    pointio.write_ply(path, PTS)
    cloud = colors.read_cloud(path)
    assert cloud.colors is None and cloud.note == ""
    np.testing.assert_array_equal(cloud.points, pointio.read_points(path))


def test_column_files(tmp_path):
    six = tmp_path / "six.xyz"
    np.savetxt(six, np.column_stack([PTS, RGB]), fmt=["%.9g"] * 3 + ["%d"] * 3)
    unit = tmp_path / "unit.txt"
    np.savetxt(unit, np.column_stack([PTS, RGB / 255.0]), fmt="%.9g", delimiter=",")
    pts = tmp_path / "scan.pts"  # Leica: a count line, then x y z intensity r g b
    with open(pts, "w") as f:
        f.write("300\n")
        np.savetxt(f, np.column_stack([PTS, np.full(300, -1204), RGB]), fmt=["%.9g"] * 3 + ["%d"] * 4)
    titled = tmp_path / "titled.xyz"  # a CloudCompare title: colours after the normals
    with open(titled, "w") as f:
        f.write("//X,Y,Z,Nx,Ny,Nz,R,G,B\n")
        np.savetxt(f, np.column_stack([PTS, PTS, RGB]), fmt="%.9g", delimiter=",")
    for path, scale in ((six, "0-255"), (unit, "0-1"), (pts, "0-255"), (titled, "0-255")):
        cloud = colors.read_cloud(path)
        assert scale in cloud.note, (path, cloud.note)
        np.testing.assert_allclose(np.asarray(cloud.colors, dtype=float) * (255 if scale == "0-1" else 1), RGB,
                                   atol=1e-4, err_msg=str(path))
        np.testing.assert_allclose(cloud.points, PTS, rtol=1e-8, atol=1e-12)
    plain = tmp_path / "plain.xyz"
    np.savetxt(plain, PTS)
    assert colors.read_cloud(plain).colors is None
    normals = tmp_path / "normals.xyz"  # x y z nx ny nz: negative values are no colours
    np.savetxt(normals, np.column_stack([PTS, PTS / np.linalg.norm(PTS, axis=1)[:, None]]))
    cloud = colors.read_cloud(normals)
    assert cloud.colors is None and "not colours" in cloud.note


def test_npy_six_columns(tmp_path):
    path = tmp_path / "c.npy"
    np.save(path, np.column_stack([PTS, RGB]).astype(np.float32))
    cloud = colors.read_cloud(path)
    np.testing.assert_array_equal(cloud.colors, RGB)
    np.testing.assert_allclose(cloud.points, PTS.astype(np.float32))
    three = tmp_path / "p.npy"
    np.save(three, PTS)
    assert colors.read_cloud(three).colors is None


# ------------------------------------------------------------------------------------ writers

@pytest.mark.parametrize("binary", [True, False])
def test_ply_written_with_uchar_colours_reads_back(tmp_path, binary):
    path = tmp_path / "out.ply"
    quads = np.array([[0, 1, 2, 3], [4, 5, 6, 7]])
    pointio.write_ply(path, PTS[:8], quads, binary=binary, colors=RGB[:8] / 255.0)
    with open(path, "rb") as f:
        head = f.read(400).split(b"end_header")[0].decode()
    assert "property uchar red\nproperty uchar green\nproperty uchar blue" in head
    cloud = colors.read_cloud(path)
    np.testing.assert_array_equal(cloud.colors, RGB[:8])


def test_obj_written_with_vertex_colours(tmp_path):
    path = tmp_path / "out.obj"
    quads = np.array([[0, 1, 2, 3]])
    pointio.write_obj(path, PTS[:4], quads, colors=RGB[:4] / 255.0)
    rows = [line.split() for line in open(path) if line.startswith("v ")]
    got = np.array([[float(w) for w in r[1:]] for r in rows])
    np.testing.assert_allclose(got[:, :3], PTS[:4], rtol=1e-8)
    np.testing.assert_allclose(got[:, 3:] * 255, RGB[:4], atol=1e-3)
    np.testing.assert_allclose(pointio.read_obj(path), PTS[:4], rtol=1e-8)  # still plain v lines to readers


# ------------------------------------------------------------------------------------ the API

def test_quad_mesh_carries_colours_and_keeps_the_guarantees():
    p = sphere(20000, seed=3)
    plain = scanquad.quad_mesh(p, target_faces=1000)
    assert plain.colors is None and "colors" not in plain.report
    m = scanquad.quad_mesh(p, target_faces=1000, colors=((p + 1) * 127.5).astype(np.uint8))
    assert_guarantees(m)
    np.testing.assert_array_equal(m.vertices, plain.vertices)  # colours do not change the mesh
    assert m.colors.shape == (len(m.vertices), 3) and m.colors.dtype == np.float32
    assert m.colors.min() >= 0 and m.colors.max() <= 1
    expected = (m.vertices / np.linalg.norm(m.vertices, axis=1)[:, None] + 1) / 2
    assert np.abs(m.colors - expected).mean() < 2 / 255
    assert m.report["colors"]["from_samples"] + m.report["colors"]["from_neighbors"] == len(m.vertices)
    seconds = m.report["seconds"]
    assert list(seconds)[-2:] == ["colors", "total"] and seconds["colors"] > 0
    # Floats in 0-1, other integer types, RGBA: the same colours.
    as_float = scanquad.quad_mesh(p, target_faces=1000, colors=((p + 1) * 127.5).astype(np.uint8) / 255.0)
    np.testing.assert_allclose(as_float.colors, m.colors, atol=1e-6)
    rgba = np.column_stack([((p + 1) * 127.5).astype(np.int64), np.full(len(p), 255)])
    four = scanquad.quad_mesh(p, target_faces=1000, colors=rgba)
    np.testing.assert_allclose(four.colors[:, :3], m.colors, atol=1e-6)
    np.testing.assert_allclose(four.colors[:, 3], 1.0)


def test_non_finite_points_drop_their_colours():
    p = sphere(5000, seed=4)
    c = np.full((5000, 3), 0.25)
    clean = scanquad.quad_mesh(p, target_faces=200, colors=c)
    bad_p = np.vstack([p, [[np.nan, 0, 0], [0, np.inf, 0]]])
    bad_c = np.vstack([c, [[np.nan, 9.0, -1.0], [255.0, 255.0, 255.0]]])  # garbage: never read
    m = scanquad.quad_mesh(bad_p, target_faces=200, colors=bad_c)
    np.testing.assert_array_equal(m.colors, clean.colors)
    np.testing.assert_allclose(m.colors, 0.25, atol=1e-6)
    assert m.report["colors"]["samples"] == 5000


def test_debris_dropped_by_topology_auto_lends_no_colour():
    ball = sphere(20000, seed=6)
    debris = sphere(40, radius=0.05, center=(3.0, 0.0, 0.0), seed=7)  # a speck beside the ball
    p = np.vstack([ball, debris])
    c = np.zeros((len(p), 3), np.uint8)
    c[:len(ball), 2] = 255   # the ball blue
    c[len(ball):, 0] = 255   # the speck red
    m = scanquad.quad_mesh(p, target_faces=1000, topology="auto", colors=c)
    assert m.report["pieces_dropped"] == 1 and m.report["components"] == 1
    assert m.colors[:, 0].max() == 0 and m.colors[:, 2].min() > 0.999


@pytest.mark.parametrize("bad, words", [
    (np.zeros((10, 3), np.uint8), "one row per point"),
    (np.zeros((5000, 2), np.uint8), "N by 3"),
    (np.zeros((5000, 3), bool), "uint8"),
    (np.full((5000, 3), 300, np.int32), "0-255"),
    (np.full((5000, 3), 128.0), "divide 0-255 colours by 255"),
    (np.full((5000, 3), np.nan), "replace NaN"),
])
def test_bad_colours_are_refused_before_meshing(bad, words):
    with pytest.raises(ValueError, match=words):
        scanquad.quad_mesh(sphere(5000, seed=5), target_faces=200, colors=bad)


# ------------------------------------------------------------------------------------ accuracy

def _cgal_mesh(model):
    if not os.path.exists(CGAL_DATA):
        pytest.skip("libcgal-demo is not installed (%s missing)" % CGAL_DATA)
    import bench_quality

    with tarfile.open(CGAL_DATA) as tar:
        return bench_quality.read_off_mesh(tar.extractfile("data/meshes/%s.off" % model).read())


def test_gradient_and_stripes_on_a_cgal_model():
    """The armadillo sampled and coloured by a smooth gradient (red along x, green along y) and
    sharp stripes (blue, 8 along z); the colours at the vertices against the function there
    (docs/benchmarks.md, "Scan colours": 0.38/255 and 0.31/255 measured)."""
    v, tris = _cgal_mesh("armadillo")
    figures = bench_colors.accuracy(v, tris, samples=200_000, faces=4000, preset="raw", seed=3)
    assert figures["gradient_error"] <= 2 / 255, figures
    assert figures["stripes_wrong"] <= 0.002, figures   # vertices more than an edge from a stripe's border
    assert figures["from_neighbors"] <= 5, figures


def test_a_thin_part_keeps_each_sides_colour():
    """A plate 0.1 thick, red on top, blue below, green on the rim: the vertices of each side
    take its colour only (the native test colors_test.cpp shows the band that keeps the sides
    apart where nearest samples alone would mix them)."""
    figures = bench_colors.thin_plate(thickness=0.1, samples=60_000, faces=2000, preset="raw", seed=0)
    assert figures["top"] > 400 and figures["bottom"] > 400
    assert figures["wrong"] == 0 and figures["mixed"] == 0, figures
