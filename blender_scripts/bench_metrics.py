"""Mesh measures for blender_scripts/benchmark.py.

Topology with numpy only (any polygons: triangles, quads, n-gons); self-intersections with
``scanquad.self_intersections`` (exact); distances with Blender's ``mathutils.bvhtree``, imported
only inside the functions that need it.

A mesh is (verts #V by 3, corners #C vertex indices face after face, sizes #F corner counts).
"""

from __future__ import annotations

import os

import numpy as np


# ------------------------------------------------------------------------------ memory / time

def rss_kib(field="VmRSS") -> int:
    """This process's resident set (VmRSS) or its peak (VmHWM) in KiB, from /proc/self/status."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return -1


def reset_peak() -> bool:
    """Reset VmHWM to the current RSS (Linux: write 5 to /proc/self/clear_refs)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


class PeakMemory:
    """with PeakMemory() as m: ...; m.mib = peak RSS during the block minus RSS before it."""

    def __enter__(self):
        self.resettable = reset_peak()
        self.before = rss_kib("VmRSS")
        return self

    def __exit__(self, *exc):
        self.peak = rss_kib("VmHWM")
        self.mib = max(self.peak - self.before, 0) / 1024.0
        self.peak_mib = self.peak / 1024.0
        return False


# ----------------------------------------------------------------------------------- topology

def quads_to_polys(quads):
    q = np.asarray(quads, dtype=np.int64)
    return q.ravel(), np.full(len(q), 4, dtype=np.int64)


def _face_starts(sizes):
    return np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if len(sizes) else sizes


def _next_corner(sizes):
    starts = _face_starts(sizes)
    nxt = np.arange(int(sizes.sum()), dtype=np.int64) + 1
    if len(sizes):
        nxt[starts + sizes - 1] = starts
    return nxt


def _min_label(n, a, b):
    """Connected components of n nodes with edges a-b: min-label hooking plus pointer jumping."""
    label = np.arange(n, dtype=np.int64)
    while True:
        la, lb = label[a], label[b]
        low = np.minimum(la, lb)
        changed = la != lb
        if not changed.any():
            return label
        np.minimum.at(label, la[changed], low[changed])
        np.minimum.at(label, lb[changed], low[changed])
        while True:
            jumped = label[label]
            if np.array_equal(jumped, label):
                break
            label = jumped


def polygon_topology(verts, corners, sizes) -> dict:
    """closed, oriented, manifold, components, euler, genus, quad/valence shares of a polygon mesh.

    closed: every edge in exactly two faces, once in each direction. manifold: edge-manifold and
    one fan of faces per vertex (checked where the mesh is closed and oriented). genus: from
    V - E + F = 2C - 2g, only for closed manifold meshes."""
    corners = np.asarray(corners, dtype=np.int64)
    sizes = np.asarray(sizes, dtype=np.int64)
    nv = len(verts)
    nxt = _next_corner(sizes)
    head = corners[nxt]
    directed = corners * nv + head
    lo, hi = np.minimum(corners, head), np.maximum(corners, head)
    keys, inverse, use = np.unique(lo * nv + hi, return_inverse=True, return_counts=True)
    order = np.argsort(directed, kind="stable")
    sorted_dir = directed[order]
    oriented = bool(len(sorted_dir)) and not np.any(sorted_dir[1:] == sorted_dir[:-1])
    closed = bool(len(keys)) and bool(np.all(use == 2)) and oriented
    edge_manifold = bool(np.all(use <= 2))
    used = np.zeros(nv, dtype=bool)
    used[corners] = True
    n_v, n_e, n_f = int(used.sum()), len(keys), len(sizes)

    manifold = edge_manifold
    if closed:
        # around vertex v: corner c (v -> head) continues to the corner at v in the face holding
        # the twin head -> v, which is the corner after the twin's start. One cycle per vertex.
        twin_pos = np.searchsorted(sorted_dir, head * nv + corners)
        around = nxt[order[twin_pos]]
        label = _min_label(len(corners), np.arange(len(corners)), around)
        fans = np.bincount(corners[label == np.arange(len(corners))], minlength=nv)
        manifold = bool(np.all(fans[used] == 1))

    ekeys_a, ekeys_b = keys // nv, keys % nv
    comp_label = _min_label(nv, ekeys_a, ekeys_b)
    components = int(len(np.unique(comp_label[used])))
    euler = n_v - n_e + n_f
    valence = np.bincount(np.concatenate([ekeys_a, ekeys_b]), minlength=nv)[used]
    genus = (2 * components - euler) // 2 if closed and manifold else None
    return {
        "closed": closed,
        "oriented": oriented,
        "manifold": manifold,
        "components": components,
        "euler": euler,
        "genus": genus,
        "vertices": n_v,
        "faces": n_f,
        "edges": n_e,
        "boundary_edges": int(np.sum(use == 1)),
        "quad_share": float(np.mean(sizes == 4)) if n_f else 0.0,
        "valence4_share": float(np.mean(valence == 4)) if n_v else 0.0,
    }


def mesh_topology(scanquad, verts, corners, sizes, log=print) -> dict:
    """polygon_topology's dict; for an all-quad mesh closed, manifold, components and genus are
    scanquad.check_mesh's (cross-checked against the numpy checker: a disagreement is logged and
    kept under "checker_disagreement"). No self-intersection count: self_intersections() counts
    it for any mesh."""
    topo = polygon_topology(verts, corners, sizes)
    row = dict(topo, checked_by="numpy")
    if topo["quad_share"] == 1.0:
        check = scanquad.check_mesh(verts, np.asarray(corners).reshape(-1, 4), self_intersections=False)
        row.update(closed=bool(check["watertight"] and check["oriented"]),
                   manifold=bool(check["manifold"]), components=int(check["components"]),
                   genus=check["genus"], checked_by="scanquad.check_mesh")
        same = (row["closed"] == topo["closed"] and row["manifold"] == topo["manifold"]
                and row["components"] == topo["components"] and row["genus"] == topo["genus"])
        if not same:
            row["checker_disagreement"] = {k: topo[k] for k in ("closed", "manifold", "components", "genus")}
            log("    WARNING: check_mesh and the numpy checker disagree: %s" % row["checker_disagreement"])
    return row


# ----------------------------------------------------------------------------------- geometry

def _poly_lists(verts, corners, sizes):
    starts = _face_starts(sizes)
    flat = np.asarray(corners).tolist()
    polys = [flat[s:s + n] for s, n in zip(starts.tolist(), np.asarray(sizes).tolist())]
    return np.asarray(verts, dtype=np.float64).tolist(), polys


def bvh(verts, corners, sizes):
    from mathutils.bvhtree import BVHTree

    v, p = _poly_lists(verts, corners, sizes)
    return BVHTree.FromPolygons(v, p, all_triangles=False, epsilon=0.0)


def self_intersections(verts, corners, sizes, threads=0) -> int:
    """Pairs of faces that intersect and share no vertex: scanquad.self_intersections, exact
    tests (faces fanned from their first corner into triangles; touching faces count)."""
    import scanquad

    return scanquad.self_intersections(verts, np.asarray(corners, dtype=np.int64), sizes=np.asarray(sizes, dtype=np.int64),
                                       threads=threads)


def nearest_distances(tree, points, limit=None, seed=0) -> np.ndarray:
    """Distance from each point (or a random subset of `limit`) to the BVH's surface."""
    pts = np.asarray(points, dtype=np.float64)
    if limit is not None and len(pts) > limit:
        pts = pts[np.random.default_rng(seed).choice(len(pts), limit, replace=False)]
    find = tree.find_nearest
    return np.fromiter((find(p)[3] for p in pts.tolist()), dtype=np.float64, count=len(pts))


def fan_triangles(corners, sizes) -> np.ndarray:
    """#T by 3 vertex indices: each face fanned from its first corner (a quad a b c d gives
    a b c and a c d, its 0-2 diagonal)."""
    corners = np.asarray(corners, dtype=np.int64)
    sizes = np.asarray(sizes, dtype=np.int64)
    starts = _face_starts(sizes)
    offs = np.arange(len(corners)) - np.repeat(starts, sizes)
    inner = (offs >= 1) & (offs <= np.repeat(sizes, sizes) - 2)
    first = np.repeat(corners[starts], sizes)[inner]
    return np.column_stack([first, corners[inner], corners[np.flatnonzero(inner) + 1]])


def sample_polygons(verts, corners, sizes, n, seed=0) -> np.ndarray:
    """n points area-weighted on a polygon mesh (faces fanned into triangles) plus its vertices."""
    v = np.asarray(verts, dtype=np.float64)
    corners = np.asarray(corners, dtype=np.int64)
    tris = fan_triangles(corners, sizes)
    a, b, c = v[tris[:, 0]], v[tris[:, 1]], v[tris[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    rng = np.random.default_rng(seed)
    cdf = np.cumsum(area)
    if not len(cdf) or cdf[-1] <= 0:
        return v
    tri = np.minimum(np.searchsorted(cdf, rng.random(n) * cdf[-1]), len(area) - 1)
    r1 = np.sqrt(rng.random(n))[:, None]
    r2 = rng.random(n)[:, None]
    pts = (1 - r1) * a[tri] + r1 * (1 - r2) * b[tri] + r1 * r2 * c[tri]
    return np.concatenate([pts, v[np.unique(corners)]])


def summary(d, diag) -> tuple:
    """(mean, max) of distances d as % of the diagonal."""
    if not len(d):
        return (None, None)
    return (100.0 * float(d.mean()) / diag, 100.0 * float(d.max()) / diag)


def available_mib():
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
    except (ValueError, OSError):
        return None


# ---------------------------------------------------------------- distances with Open3D (python3)

def open3d_distances(queries, verts=None, tris=None, points=None) -> np.ndarray:
    """Distance from each of #Q by 3 queries to a triangle mesh (verts #V by 3, tris #T by 3;
    Open3D's RaycastingScene, float32; triangles of no area in float32 left out) or to a point set
    (points #P by 3: the nearest point, Open3D's NearestNeighborSearch, float64). For
    /usr/bin/python3 with python3-open3d."""
    import open3d as o3d

    q = np.ascontiguousarray(queries, dtype=np.float64)
    if points is not None:
        nns = o3d.core.nns.NearestNeighborSearch(o3d.core.Tensor(np.ascontiguousarray(points, dtype=np.float64)))
        nns.knn_index()
        _, d2 = nns.knn_search(o3d.core.Tensor(q), 1)
        return np.sqrt(d2.numpy()[:, 0])
    # Open3D 0.16's closest-point search asserts (and aborts) on a triangle that is degenerate in
    # float32; such a triangle adds no surface, and its edges are its neighbours' in a closed mesh.
    v = np.ascontiguousarray(verts, dtype=np.float32)
    t = np.asarray(tris, dtype=np.int64)
    a, b, c = (v[t[:, i]].astype(np.float64) for i in range(3))
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    diag = float(np.linalg.norm(v.max(axis=0).astype(np.float64) - v.min(axis=0)))
    t = t[area2 > 1e-12 * diag * diag]
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(np.ascontiguousarray(t, dtype=np.uint32)))
    return scene.compute_distance(o3d.core.Tensor(q.astype(np.float32))).numpy().astype(np.float64)
