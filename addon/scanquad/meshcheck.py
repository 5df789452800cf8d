"""A numpy check of any polygon mesh (triangles, quads, n-gons), with no bpy and no native code.

``scanquad.check_mesh`` (native) checks quad meshes; the sidebar's Check Mesh uses this module
for meshes with other faces, or when the compiled core is missing. Same keys as check_mesh.
"""

from __future__ import annotations

import numpy as np


def check_polygons(vertices, corners, sizes) -> dict:
    """Topology and orientation of a polygon mesh.

    vertices: #V by 3 positions; corners: #C vertex indices, the faces' corners one face after
    another; sizes: #F corner counts (sum = #C).
    Vertex fans are checked where every edge is used once in each direction; elsewhere
    ``manifold`` means edge-manifold only.
    """
    v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    corner_v = np.asarray(corners, dtype=np.int64).ravel()
    sizes = np.asarray(sizes, dtype=np.int64).ravel()
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]) if len(sizes) else sizes
    nxt = np.arange(len(corner_v)) + 1
    if len(sizes):
        nxt[starts + sizes - 1] = starts  # the corner after a face's last corner is its first
    head = corner_v[nxt]  # each corner's outgoing edge: corner_v -> head

    nv = max(len(v), 1)
    directed = corner_v * nv + head
    undirected = np.minimum(corner_v, head) * nv + np.maximum(corner_v, head)
    edge_keys, edge_use = np.unique(undirected, return_counts=True)
    directed_unique = len(np.unique(directed)) == len(directed)
    used = np.zeros(len(v), dtype=bool)
    used[corner_v] = True

    watertight = bool(len(edge_keys)) and bool(np.all(edge_use == 2))
    oriented = directed_unique and watertight
    edge_manifold = bool(np.all(edge_use <= 2))
    manifold = edge_manifold and (not directed_unique or _one_fan_per_vertex(
        corner_v, head, nxt, directed, nv))
    volume = _signed_volume(v, corner_v, starts, sizes)
    n_v, n_e, n_f = int(used.sum()), len(edge_keys), len(sizes)
    components = _components(len(v), corner_v, head, used)
    euler = n_v - n_e + n_f
    closed_ok = watertight and oriented and manifold
    return {
        "quads_only": bool(n_f) and bool(np.all(sizes == 4)),
        "all_vertices_used": bool(np.all(used)),
        "finite": bool(np.all(np.isfinite(v))),
        "watertight": watertight,
        "oriented": oriented,
        "manifold": manifold,
        "signed_volume": volume,
        "outward": closed_ok and volume > 0,
        "euler": euler,
        "components": components,
        "genus": (2 * components - euler) // 2 if closed_ok else None,
        "vertices": n_v,
        "faces": n_f,
        "edges": n_e,
        "boundary_edges": int(np.sum(edge_use == 1)),
        "boundary_loops": boundary_loops(corner_v, sizes, len(v)),
        "consistently_oriented": directed_unique,
        "points": len(v),
        "face_sizes": {int(k): int(c) for k, c in zip(*np.unique(sizes, return_counts=True))},
        "checked_by": "numpy",
    }


def open_figures(corners, sizes, vertex_count) -> dict:
    """What tells an open mesh apart: boundary_loops, consistently_oriented (no edge used twice in
    the same direction: the faces agree on a side, holes or not) and points (the vertex count,
    used by faces or not)."""
    corner_v = np.asarray(corners, dtype=np.int64).ravel()
    sizes = np.asarray(sizes, dtype=np.int64).ravel()
    if len(sizes):
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        nxt = np.arange(len(corner_v)) + 1
        nxt[starts + sizes - 1] = starts
        directed = corner_v * max(int(vertex_count), 1) + corner_v[nxt]
        consistent = len(np.unique(directed)) == len(directed)
    else:
        consistent = False
    return {"boundary_loops": boundary_loops(corner_v, sizes, vertex_count),
            "consistently_oriented": consistent, "points": int(vertex_count)}


def boundary_loops(corners, sizes, vertex_count) -> int:
    """The number of holes of a polygon mesh: connected chains of edges used by one face only.

    corners: #C vertex indices, the faces' corners one face after another; sizes: #F corner counts.
    """
    corner_v = np.asarray(corners, dtype=np.int64).ravel()
    sizes = np.asarray(sizes, dtype=np.int64).ravel()
    if not len(sizes):
        return 0
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    nxt = np.arange(len(corner_v)) + 1
    nxt[starts + sizes - 1] = starts
    a, b = corner_v, corner_v[nxt]
    nv = max(int(vertex_count), 1)
    keys, first, counts = np.unique(np.minimum(a, b) * nv + np.maximum(a, b), return_index=True,
                                    return_counts=True)
    once = first[counts == 1]
    if not len(once):
        return 0
    on_boundary = np.zeros(nv, dtype=bool)
    on_boundary[a[once]] = on_boundary[b[once]] = True
    return _components(nv, a[once], b[once], on_boundary)


def _signed_volume(v, corner_v, starts, sizes):
    """Sum of the tetrahedra (origin, fan triangles of each face)."""
    if not len(sizes):
        return 0.0
    first = np.repeat(corner_v[starts], sizes)
    offsets = np.arange(len(corner_v)) - np.repeat(starts, sizes)
    inner = (offsets >= 1) & (offsets <= np.repeat(sizes, sizes) - 2)
    a = v[first[inner]]
    b = v[corner_v[inner]]
    c = v[corner_v[np.flatnonzero(inner) + 1]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _one_fan_per_vertex(corner_v, head, nxt, directed, nv):
    """True when the faces around every vertex form one fan (a single cycle or path)."""
    order = np.argsort(directed)
    # the corner around the same vertex in the next face: the face holding the twin edge
    # head -> corner_v, at its corner whose outgoing edge leaves corner_v, i.e. the corner after
    # the twin's start.
    twin_key = head * nv + corner_v
    pos = np.searchsorted(directed, twin_key, sorter=order)
    pos = np.minimum(pos, len(order) - 1)
    twin = order[pos]
    has_twin = directed[twin] == twin_key
    around = np.where(has_twin, nxt[twin], -1)  # corner at the same vertex, next face round
    has_pred = np.zeros(len(corner_v), dtype=bool)
    has_pred[around[around >= 0]] = True
    path_starts = np.bincount(corner_v[~has_pred], minlength=nv)
    on_boundary = np.bincount(corner_v[around < 0], minlength=nv) > 0
    if np.any(path_starts > 1):
        return False
    label = np.arange(len(corner_v))
    step = np.where(around >= 0, around, label)
    while True:  # pointer jumping: each cycle's corners end with the cycle's smallest index
        new = np.minimum(label, label[step])
        step = step[step]
        if np.array_equal(new, label):
            break
        label = new
    roots = label == np.arange(len(corner_v))
    cycles = np.bincount(corner_v[roots], minlength=nv)
    return bool(np.all(cycles[~on_boundary] <= 1))


def _components(n, a, b, used):
    """Connected components of the used vertices along the edges a[i]-b[i]."""
    parent = np.arange(n)
    while True:
        pa, pb = parent[a], parent[b]
        if np.array_equal(pa, pb):
            break
        np.minimum.at(parent, np.maximum(pa, pb), np.minimum(pa, pb))
        while True:
            grand = parent[parent]
            if np.array_equal(grand, parent):
                break
            parent = grand
    return int(len(np.unique(parent[used])))
