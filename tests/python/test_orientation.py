"""Orientation of the quads against the true surface: the tiles are oriented before
interconnection (native/src/orientation.h), so no region of the mesh comes out inside out.

Inside-out regions pass every SPEC check (the mesh is consistently oriented and outward by volume)
but fold the surface along their border, so these tests measure them against known normals: the
radial direction of a sphere, and the normals of CGAL's closed meshes (Debian's libcgal-demo)."""

import os
import sys
import tarfile

import numpy as np
import pytest

from sq_helpers import CGAL_DATA, assert_guarantees, noisy, sphere  # noqa: F401

import scanquad  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "blender_scripts"))
import bench_quality  # noqa: E402  (its measures are the ones tested here)


def quad_normals(m):
    p = m.vertices[m.quads]
    return p.mean(axis=1), np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])


@pytest.mark.parametrize("noise", [0.0, 0.002, 0.005])
@pytest.mark.parametrize("faces", [500, 2000])
def test_noisy_sphere_has_no_inside_out_region(noise, faces):
    pts = sphere(40000, seed=21)
    if noise:
        pts = noisy(pts, noise, seed=22)
    m = scanquad.quad_mesh(pts, target_faces=faces)
    assert_guarantees(m)
    centres, normals = quad_normals(m)
    inward = np.einsum("ij,ij->i", centres, normals) < 0
    # Before the tiles were oriented first, 0.5% noise at 2000 faces turned 39% of the quads inward.
    assert inward.mean() < 0.05, inward.mean()


def _cgal_model(model):
    """(vertices, triangles) of one of CGAL's closed meshes; skips when libcgal-demo is missing."""
    if not os.path.exists(CGAL_DATA):
        pytest.skip("libcgal-demo is not installed (%s missing)" % CGAL_DATA)
    with tarfile.open(CGAL_DATA) as tar:
        return bench_quality.read_off_mesh(tar.extractfile("data/meshes/%s.off" % model).read())


@pytest.mark.parametrize("model", ["bunny00", "armadillo"])
def test_real_models_have_few_inside_out_quads(model):
    v, tris = _cgal_model(model)
    m = scanquad.quad_mesh(v, target_faces=2000)  # the mesh's vertices as a bare point cloud
    assert_guarantees(m)
    # The benchmark's measure (docs/benchmarks.md, "Mesh optimisation"): of the quads within a
    # quarter edge of the true surface, the share facing against its normal. Measured: 4.3%
    # (bunny00) and 6.4% (armadillo); 27.4% and 19.4% with the orientation decided at each join
    # from one pair of edges, as the paper does.
    inward = bench_quality.inward_share((v, bench_quality.truth_normals(v, tris)), m.vertices, m.quads)
    assert inward < 0.10, inward


@pytest.mark.parametrize("model", ["bunny00", "armadillo"])
def test_untangle_lowers_the_inward_share(model):
    v, tris = _cgal_model(model)
    truth = (v, bench_quality.truth_normals(v, tris))
    options = dict(scanquad.PRESETS["detail"], reconnect_bad_quads=False)  # it changes the quads
    before = scanquad.quad_mesh(v, target_faces=2000, **dict(options, untangle=False))
    after = scanquad.quad_mesh(v, target_faces=2000, **dict(options, untangle=True))
    check = scanquad.check_mesh(after.vertices, after.quads)
    assert all(check[k] for k in ("quads_only", "watertight", "manifold", "oriented", "outward"))
    assert np.array_equal(before.quads, after.quads)  # only vertex positions change
    b = bench_quality.inward_share(truth, before.vertices, before.quads)
    a = bench_quality.inward_share(truth, after.vertices, after.quads)
    # bench_quality, detail preset (bundled bunny against bunny00; armadillo): 5.6% -> 4.9%, 5.6% -> 5.2%.
    assert a < b, (b, a)
