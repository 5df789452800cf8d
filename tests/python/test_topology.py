"""topology="auto" (issue 8): pieces, debris, handles. Every SPEC guarantee except genus 0 holds,
and V - E + F = 2 (C - g) with the genus and components the report states."""

import os
import sys

import numpy as np
import pytest

import scanquad
from sq_helpers import assert_guarantees  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "blender_scripts"))
import topology_clouds as tc  # noqa: E402

SMALL = {  # (cloud function, points, target_faces): small, so the suite stays fast
    "sphere": (tc.sphere, 8000, 600),
    "torus": (tc.torus, 12000, 1000),
    "double_torus": (tc.double_torus, 12000, 900),
    "mug": (tc.mug, 12000, 900),
    "two_spheres": (tc.two_spheres, 8000, 600),
    "sphere_outliers": (tc.sphere_with_outliers, 8000, 600),
}


def _cloud(name):
    fn, n, faces = SMALL[name]
    points, genus, components = fn(n=n)
    return points, genus, components, faces


def _guarantees(m):
    c = scanquad.check_mesh(m.vertices, m.quads)
    assert c["quads_only"] and c["all_vertices_used"] and c["finite"], c
    assert c["watertight"] and c["manifold"] and c["oriented"], c
    assert c["outward"], c
    assert c["genus"] is not None
    assert c["euler"] == 2 * (c["components"] - c["genus"])
    assert m.report["genus"] == c["genus"] and m.report["components"] == c["components"]
    return c


@pytest.mark.parametrize("name", sorted(SMALL))
def test_auto_keeps_every_guarantee_but_genus(name):
    points, _, _, faces = _cloud(name)
    _guarantees(scanquad.quad_mesh(points, target_faces=faces, topology="auto"))


@pytest.mark.parametrize("name", sorted(SMALL))
def test_sphere_mode_stays_one_genus_zero_piece(name):
    points, _, _, faces = _cloud(name)
    m = scanquad.quad_mesh(points, target_faces=faces, topology="sphere")
    c = _guarantees(m)
    assert c["genus"] == 0 and c["components"] == 1


def test_sphere_mode_is_the_default():
    points, _, _, faces = _cloud("torus")
    a = scanquad.quad_mesh(points, target_faces=faces)
    b = scanquad.quad_mesh(points, target_faces=faces, topology="sphere")
    assert a.vertices.tobytes() == b.vertices.tobytes() and a.quads.tobytes() == b.quads.tobytes()


def test_auto_sphere_stays_genus_zero():
    points, _, _, faces = _cloud("sphere")
    c = _guarantees(scanquad.quad_mesh(points, target_faces=faces, topology="auto"))
    assert c["genus"] == 0 and c["components"] == 1


def test_auto_torus_gets_its_handle():
    points, _, _, faces = _cloud("torus")
    m = scanquad.quad_mesh(points, target_faces=faces, topology="auto")
    assert _guarantees(m)["genus"] == 1
    assert m.report["bridges"]["merged"] == 1


def test_auto_two_spheres_are_two_components_sharing_target_faces():
    points, _, _, _ = _cloud("two_spheres")
    m = scanquad.quad_mesh(points, target_faces=1000, topology="auto")
    c = _guarantees(m)
    assert c["components"] == 2 and c["genus"] == 0
    # The spheres (radius 1 at x=-2, radius 0.8 at x=2.5) share the faces by their surface: 1 : 0.64.
    left = int(np.sum(m.vertices[m.quads[:, 0], 0] < 0))
    right = len(m.quads) - left
    assert abs(left / (left + right) - 1 / 1.64) < 0.08, (left, right)


def test_auto_drops_outliers():
    points, _, _, faces = _cloud("sphere_outliers")
    m = scanquad.quad_mesh(points, target_faces=faces, topology="auto")
    c = _guarantees(m)
    assert c["components"] == 1 and c["genus"] == 0
    outliers = len(points) - 8000
    assert m.report["debris_points"] >= outliers // 2
    assert m.report["pieces_dropped"] >= 1
    assert any("too small to mesh" in w for w in m.report["warnings"])


def test_auto_is_deterministic():
    points, _, _, faces = _cloud("two_spheres")
    a = scanquad.quad_mesh(points, target_faces=faces, topology="auto")
    b = scanquad.quad_mesh(points, target_faces=faces, topology="auto")
    assert a.vertices.tobytes() == b.vertices.tobytes() and a.quads.tobytes() == b.quads.tobytes()


def test_auto_with_leaf_size():
    points, _, _, _ = _cloud("two_spheres")
    _guarantees(scanquad.quad_mesh(points, leaf_size=60, topology="auto"))


def test_data_term_alone_keeps_every_guarantee():
    points, _, _, faces = _cloud("torus")
    c = _guarantees(scanquad.quad_mesh(points, target_faces=faces, fill_data_weight=1.0))
    assert c["genus"] == 0 and c["components"] == 1


def test_bunny_auto():
    path = os.path.join(os.path.dirname(__file__), "..", "data", "bunny.ply")
    data = open(path, "rb").read()
    start = data.index(b"end_header\n") + len(b"end_header\n")
    points = np.frombuffer(data[start:], dtype="<f4").reshape(-1, 3)
    m = scanquad.quad_mesh(points, target_faces=800, topology="auto")
    c = _guarantees(m)
    assert c["components"] == 1


def _bunny():
    path = os.path.join(os.path.dirname(__file__), "..", "data", "bunny.ply")
    data = open(path, "rb").read()
    start = data.index(b"end_header\n") + len(b"end_header\n")
    return np.frombuffer(data[start:], dtype="<f4").reshape(-1, 3)


@pytest.mark.parametrize("faces", [500, 2000, 3000])
def test_auto_bunny_gets_no_false_handle(faces):
    # The bundled scan is genus 0; a handle between its ear and head was found at 3000 faces before
    # the handles were capped by the data's own genus estimate.
    c = _guarantees(scanquad.quad_mesh(_bunny(), target_faces=faces, topology="auto"))
    assert c["genus"] == 0 and c["components"] == 1


@pytest.mark.parametrize("name", ["torus", "double_torus", "mug"])
@pytest.mark.parametrize("seed", [100, 101])
def test_auto_finds_the_handles_on_other_seeds(name, seed):
    fn, n, faces = SMALL[name]
    if name == "mug":  # its thin handle needs denser samples and finer faces (docs/benchmarks.md)
        n, faces = 30000, 2000
    points, genus, components = fn(n=n, seed=seed)
    c = _guarantees(scanquad.quad_mesh(points, target_faces=faces, topology="auto"))
    assert (c["genus"], c["components"]) == (genus, components)


@pytest.mark.parametrize("name", ["sphere", "two_spheres"])
@pytest.mark.parametrize("faces", [500, 3000])
def test_auto_genus_zero_clouds_get_no_handle(name, faces):
    fn = SMALL[name][0]
    points, genus, components = fn(n=20000, seed=7)
    m = scanquad.quad_mesh(points, target_faces=faces, topology="auto")
    c = _guarantees(m)
    assert (c["genus"], c["components"]) == (genus, components)
    assert m.report["bridges"]["merged"] == 0


def test_auto_gives_no_handle_when_the_samples_do_not_close_up():
    points, _, _ = tc.torus(n=12000)
    m = scanquad.quad_mesh(points[points[:, 2] > -0.2], target_faces=1000, topology="auto")
    assert _guarantees(m)["genus"] == 0 and m.report["bridges"]["merged"] == 0
    assert "genus_estimate" in m.report["seconds"]


def test_auto_joins_a_fragment_seen_through_a_gap():
    # A sphere with a hole at its pole and a small cap inside the hole, farther than the link
    # radius from the rest: one object seen through a gap, so one component.
    p, _, _ = tc.sphere(n=12000)
    p = p[(p[:, 2] < 0.8) | (p[:, 2] > 0.97)]
    c = _guarantees(scanquad.quad_mesh(p, target_faces=600, topology="auto"))
    assert c["components"] == 1 and c["genus"] == 0


CGAL_DATA = "/usr/share/doc/libcgal-dev/data.tar.gz"


@pytest.mark.skipif(not os.path.exists(CGAL_DATA), reason="libcgal-demo is not installed")
@pytest.mark.parametrize("name", ["kitten", "hippo", "armadillo"])
def test_auto_real_scans_are_one_genus_zero_piece(name):
    import bench_quality
    points = bench_quality.load_clouds([name], None)[name]
    for faces in (500, 1000):
        c = _guarantees(scanquad.quad_mesh(points, target_faces=faces, topology="auto"))
        assert c["genus"] == 0 and c["components"] == 1, (name, faces, c)


def test_all_debris_is_meshed_as_one_piece():
    """Five far-apart clusters of 20 points, each too small to be more than debris."""
    rng = np.random.default_rng(0)
    clusters = [rng.uniform(-0.1, 0.1, size=(20, 3)) + [10.0 * k, 0, 0] for k in range(5)]
    m = scanquad.quad_mesh(np.concatenate(clusters), topology="auto")
    assert _guarantees(m)["components"] == 1
    assert any("as one piece" in w for w in m.report["warnings"])


@pytest.mark.parametrize("bad", [dict(topology="genus"), dict(topology=None), dict(fill_data_weight=-1),
                                 dict(fill_data_weight="a")])
def test_bad_options_raise(bad):
    points, _, _, _ = _cloud("sphere")
    with pytest.raises(ValueError):
        scanquad.quad_mesh(points, **bad)


def test_presets_use_the_data_topology_except_raw():
    # Issue 8: the recommended presets find genus and pieces from the data; "raw" is the paper's.
    assert scanquad.PRESETS["quality"]["topology"] == "auto"
    assert scanquad.PRESETS["detail"]["topology"] == "auto"
    assert scanquad.PRESETS["raw"]["topology"] == "sphere"


def test_auto_meshes_a_cloud_of_many_times_duplicated_points_as_one_surface():
    """Every point 100 times over: the density is that of the distinct points, so the cloud is one
    piece, meshed as "sphere" meshes it, without a warning."""
    rng = np.random.default_rng(3)
    p = rng.normal(size=(300, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    m = scanquad.quad_mesh(np.repeat(p, 100, axis=0), topology="auto")
    assert_guarantees(m)
    assert m.report["components"] == 1 and m.report["genus"] == 0
    assert m.report["pieces_dropped"] == 0 and m.report["warnings"] == []


def test_auto_says_when_the_resolution_is_too_coarse_for_a_handle():
    """The mug's handle (tube radius 0.08) at 250 faces is about two faces around: not opened.
    The report says how many handles the samples show and a warning says what to change."""
    p, g, _ = tc.mug()
    coarse = scanquad.quad_mesh(p, target_faces=250, topology="auto")
    assert_guarantees(coarse)
    assert coarse.report["genus"] == 0 and coarse.report["genus_estimate"] == g == 1
    assert any("show 1 handle but the mesh has 0" in w and "raise target_faces" in w
               for w in coarse.report["warnings"])
    fine = scanquad.quad_mesh(p, target_faces=2000, topology="auto")
    assert fine.report["genus"] == fine.report["genus_estimate"] == 1
    assert not any("handle" in w for w in fine.report["warnings"])


def test_genus_estimate_is_unknown_for_an_open_scan_and_zero_in_sphere_mode():
    points = _hemisphere()
    assert scanquad.quad_mesh(points, target_faces=300, topology="auto").report["genus_estimate"] == -1
    assert scanquad.quad_mesh(points, target_faces=300).report["genus_estimate"] == 0


def _hemisphere(n=6000, seed=8):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return p[p[:, 2] > 0]


def test_auto_meshes_a_small_cloud_of_one_piece_without_a_warning():
    """Fewer samples than a debris piece may hold, but nothing beside them: that is the object."""
    rng = np.random.default_rng(4)
    p = rng.normal(size=(48, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    m = scanquad.quad_mesh(p, topology="auto")
    assert_guarantees(m)
    assert m.report["components"] == 1 and m.report["warnings"] == []


def test_auto_sums_the_optimisation_figures_of_its_pieces():
    p, _, _ = tc.two_spheres(n=6000)
    m = scanquad.quad_mesh(p, target_faces=600, **scanquad.PRESETS["quality"])
    assert m.report["components"] == 2
    o = m.report["optimisation"]
    assert o["singularity_collapses"] > 0 and o["singularity_rotations"] > 0
    assert m.report["tiles_reversed"] > 0


def test_auto_can_be_cancelled_in_every_stage():
    p, _, _ = tc.torus(n=6000)
    seen = []
    m = scanquad.quad_mesh(p, target_faces=400, topology="auto", progress=lambda s, f: seen.append(s) or True)
    stages = list(dict.fromkeys(seen))
    assert "components" in stages and "genus_estimate" in stages and "fillup" in stages
    # Every stage in the report's seconds reports progress, so Esc can stop it.
    assert not set(m.report["seconds"]) - set(stages) - {"total"}, m.report["seconds"].keys()
    for stage in stages:
        with pytest.raises(scanquad.Cancelled):
            scanquad.quad_mesh(p, target_faces=400, topology="auto", progress=lambda s, f, stop=stage: s != stop)


@pytest.mark.skipif(not os.path.exists(CGAL_DATA), reason="libcgal-demo is not installed")
def test_thin_parts_do_not_hide_the_handles_of_the_data(tmp_path_factory):
    """Issue 23: CGAL's elephant (genus 3: two tusks joining its trunk, its tail's loop) and 3torus
    (genus 3, sharp thin rims), 100k area-uniform samples as the fidelity benchmark draws them. Their
    thin parts split the voxel shell's inside into many cavities; the estimate from the filled
    solid still finds every handle (before: unknown, so no handle at all). The quality preset
    opens the 3torus's three (measured: genus 3; the elephant gets one of its three)."""
    import zlib
    import bench_data
    cache = str(tmp_path_factory.mktemp("cgal"))
    paths = bench_data.cgal_models(cache, ("elephant", "3torus"))
    for name in ("elephant", "3torus"):
        verts, tris = bench_data.read_off(paths[name])
        points = bench_data.sample_triangles(verts, tris, 100_000, zlib.crc32(("%s:0" % name).encode()))
        m = scanquad.quad_mesh(points, target_faces=2000, topology="auto")
        assert m.report["genus_estimate"] == 3, (name, m.report["genus_estimate"])
        _guarantees(m)
        if name == "3torus":
            q = scanquad.quad_mesh(points, target_faces=8000, **scanquad.PRESETS["quality"])
            assert _guarantees(q)["genus"] == 3 and q.report["components"] == 1


@pytest.mark.skipif(not os.path.exists(CGAL_DATA), reason="libcgal-demo is not installed")
def test_lone_tiles_do_not_send_the_quality_preset_back_to_the_paper_construction(tmp_path_factory):
    """Issue 23: along the surface, five tiles of CGAL's dino (four on its soles) join nothing and
    closed on themselves as two faces back to back, so the base fell into 6 pieces and the quality
    preset meshed it with the paper's construction (Hausdorff 6.65%, 1,461 self-intersecting
    pairs). Left out, the pieces around close over them: one piece along the surface (measured:
    2.43%, 251 pairs)."""
    import zlib
    import bench_data
    paths = bench_data.cgal_models(str(tmp_path_factory.mktemp("cgal")), ("dino",))
    verts, tris = bench_data.read_off(paths["dino"])
    points = bench_data.sample_triangles(verts, tris, 100_000, zlib.crc32(b"dino:0"))
    m = scanquad.quad_mesh(points, target_faces=8000, **scanquad.PRESETS["quality"])
    c = _guarantees(m)
    assert c["genus"] == 0 and c["components"] == 1
    assert m.report["interconnect_pieces"] == 1  # no fallback: the paper's construction records the pieces
    assert c["self_intersections"] < 400
