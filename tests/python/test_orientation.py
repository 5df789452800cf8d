"""Orientation of the quads against the true surface: the tiles are oriented before
interconnection (native/src/orientation.h), so no region of the mesh comes out inside out.

Inside-out regions pass every SPEC check (the mesh is consistently oriented and outward by volume)
but fold the surface along their border, so these tests measure them against known normals: the
radial direction of a sphere, and the normals of CGAL's closed meshes (Debian's libcgal-demo)."""

import os
import tarfile

import numpy as np
import pytest

from sq_helpers import CGAL_DATA, assert_guarantees, noisy, sphere  # noqa: F401

import scanquad  # noqa: E402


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


def read_off(tar, member):
    words = tar.extractfile(member).read().decode().split()
    assert words[0] == "OFF"
    nv, nf = int(words[1]), int(words[2])
    v = np.array(words[4:4 + 3 * nv], dtype=np.float64).reshape(nv, 3)
    faces, i = [], 4 + 3 * nv
    for _ in range(nf):
        k = int(words[i])
        f = [int(x) for x in words[i + 1:i + 1 + k]]
        faces += [(f[0], f[j], f[j + 1]) for j in range(1, k - 1)]
        i += 1 + k
    return v, np.array(faces)


def vertex_normals(v, tris):
    n = np.cross(v[tris[:, 1]] - v[tris[:, 0]], v[tris[:, 2]] - v[tris[:, 0]])
    acc = np.zeros_like(v)
    for k in range(3):
        np.add.at(acc, tris[:, k], n)
    volume = np.einsum("ij,ij->i", v[tris[:, 0]], np.cross(v[tris[:, 1]], v[tris[:, 2]])).sum()
    return np.sign(volume) * acc / (np.linalg.norm(acc, axis=1, keepdims=True) + 1e-300)


@pytest.mark.parametrize("model", ["bunny00", "armadillo"])
def test_real_models_have_few_inside_out_quads(model):
    if not os.path.exists(CGAL_DATA):
        pytest.skip("libcgal-demo is not installed (%s missing)" % CGAL_DATA)
    with tarfile.open(CGAL_DATA) as tar:
        v, tris = read_off(tar, "data/meshes/%s.off" % model)
    truth = vertex_normals(v, tris)
    m = scanquad.quad_mesh(v, target_faces=2000)  # the mesh's vertices as a bare point cloud
    assert_guarantees(m)
    centres, normals = quad_normals(m)
    edge = np.linalg.norm(m.vertices[m.quads] - np.roll(m.vertices[m.quads], -1, axis=1), axis=2).mean()
    inward = on_surface = 0
    for s in range(0, len(centres), 256):
        d = ((centres[s:s + 256, None, :] - v[None]) ** 2).sum(axis=2)
        near = np.sqrt(d.min(axis=1)) < 0.25 * edge  # webs across gaps have no true normal
        facing = np.einsum("ij,ij->i", normals[s:s + 256], truth[d.argmin(axis=1)])
        on_surface += near.sum()
        inward += (near & (facing < 0)).sum()
    # Measured: 4.2% (bunny00) and 5.1% (armadillo); 27.4% and 19.4% with the orientation
    # decided at each join from one pair of edges, as the paper does.
    assert on_surface > 0.75 * len(centres)
    assert inward / on_surface < 0.10, inward / on_surface
