"""Shared helpers of the Python tests: deterministic clouds and the check of every SPEC guarantee."""

import os
import sys
import tarfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "addon"))

import scanquad  # noqa: E402

DATA = os.path.join(os.path.dirname(__file__), "..", "data")
BUNNY = os.path.join(DATA, "bunny.ply")
CGAL_DATA = "/usr/share/doc/libcgal-dev/data.tar.gz"


# --------------------------------------------------------------------------------- clouds

def sphere(n, radius=1.0, center=(0, 0, 0), seed=1):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    return np.asarray(center, dtype=np.float64) + radius * p


def ellipsoid(n, axes=(3.0, 2.0, 1.0), seed=2):
    return sphere(n, seed=seed) * np.asarray(axes, dtype=np.float64)


def cube_surface(n, h=1.0, seed=3):
    """Samples of the surface of [-h, h]^3: sharp edges and corners."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(-h, h, size=(n, 3))
    face = np.arange(n) % 6
    p[np.arange(n), face // 2] = np.where(face % 2, h, -h)
    return p


def flat_square(n, seed=4):
    rng = np.random.default_rng(seed)
    p = np.zeros((n, 3))
    p[:, :2] = rng.uniform(-1, 1, size=(n, 2))
    return p


def lopsided_sphere(n, fraction=0.9, seed=5):
    """A unit sphere with `fraction` of its samples on the upper hemisphere."""
    p = sphere(n, seed=seed)
    upper = np.arange(n) < fraction * n
    p[:, 2] = np.where(upper, np.abs(p[:, 2]), -np.abs(p[:, 2]))
    return p


def inverse_quadratic_square(n, seed=6):
    """The unit square with density proportional to 1 / y^2 (y in [1/21, 1])."""
    rng = np.random.default_rng(seed)
    p = np.zeros((n, 3))
    p[:, 0] = rng.uniform(size=n)
    p[:, 1] = 1.0 / (1.0 + 20.0 * rng.uniform(size=n))
    return p


def noisy(p, fraction_of_diagonal, seed=7):
    rng = np.random.default_rng(seed)
    diag = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
    return p + rng.normal(scale=fraction_of_diagonal * diag, size=p.shape)


def read_binary_ply_xyz(path):
    """The x, y, z float32 columns of a binary little-endian PLY vertex element (numpy only)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header") + len(b"end_header")
    end = data.index(b"\n", end) + 1
    header = data[:end].decode("ascii").splitlines()
    assert header[0] == "ply" and "binary_little_endian" in header[1], header[:2]
    count, props, in_vertex = 0, [], False
    sizes = {"float": "f4", "float32": "f4", "double": "f8", "float64": "f8", "uchar": "u1", "uint8": "u1",
             "int": "i4", "int32": "i4", "uint": "u4", "short": "i2", "ushort": "u2", "char": "i1"}
    for line in header:
        words = line.split()
        if words[:1] == ["element"]:
            in_vertex = words[1] == "vertex"
            if in_vertex:
                count = int(words[2])
        elif words[:1] == ["property"] and in_vertex:
            props.append((words[2], "<" + sizes[words[1]]))
    rows = np.frombuffer(data, dtype=np.dtype(props), count=count, offset=end)
    return np.stack([rows["x"], rows["y"], rows["z"]], axis=1)


def cgal_points(member, tmp_path):
    """x, y, z columns of an ASCII .xyz member of CGAL's data set, or None if not installed."""
    if not os.path.exists(CGAL_DATA):
        return None
    with tarfile.open(CGAL_DATA) as tar:
        tar.extract(member, path=tmp_path)
    return np.loadtxt(os.path.join(tmp_path, member), usecols=(0, 1, 2))


# ------------------------------------------------------------------------------ guarantees

def directed_edges(quads):
    q = np.asarray(quads, dtype=np.int64)
    return np.stack([q.ravel(), np.roll(q, -1, axis=1).ravel()], axis=1)


def assert_guarantees(mesh, allow_flat=True):
    """Checks every guarantee of SPEC.md on a scanquad.QuadMesh, both through
    scanquad.check_mesh and directly with numpy."""
    v, q = mesh.vertices, mesh.quads
    # 1. Quads of four distinct vertices, every vertex used, finite coordinates.
    assert isinstance(v, np.ndarray) and v.dtype == np.float64 and v.ndim == 2 and v.shape[1] == 3, (v.dtype, v.shape)
    assert isinstance(q, np.ndarray) and q.dtype == np.int32 and q.ndim == 2 and q.shape[1] == 4, (q.dtype, q.shape)
    nv, nf = len(v), len(q)
    assert nf >= 6, nf
    assert q.min() >= 0 and q.max() < nv
    s = np.sort(q, axis=1)
    assert np.all(s[:, 1:] != s[:, :-1]), "a face repeats a vertex"
    assert np.array_equal(np.unique(q), np.arange(nv)), "a vertex is unused"
    assert np.all(np.isfinite(v))
    # 2. Closed and consistently oriented: every directed edge once, and its reverse once.
    e = directed_edges(q)
    key = e[:, 0] * nv + e[:, 1]
    assert len(np.unique(key)) == len(key), "a directed edge is used twice"
    rev = e[:, 1] * nv + e[:, 0]
    assert np.all(np.isin(rev, key)), "an edge has no opposite half-edge (a hole)"
    n_edges = len(key) // 2
    # 5. V - E + F = 2, and F = V - 2 for a closed quad mesh.
    assert nv - n_edges + nf == 2, (nv, n_edges, nf)
    assert nf == nv - 2
    # 4. Outward: positive signed volume (or a flat, double-sided sheet).
    # In the unit box about the bounding box's centre, so that no scale over- or underflows.
    lo, hi = v.min(axis=0), v.max(axis=0)
    half = float((0.5 * hi - 0.5 * lo).max())
    a, b, cc, d = ((v[q[:, k]] - (0.5 * lo + 0.5 * hi)) / half for k in range(4))
    vol = (np.einsum("ij,ij->i", a, np.cross(b, cc)) + np.einsum("ij,ij->i", a, np.cross(cc, d))).sum() / 6.0
    flat = abs(vol) <= 1e-8
    assert vol > 0 or (allow_flat and flat), vol
    # The same through the native check (self-intersections are no guarantee: not counted here).
    r = scanquad.check_mesh(v, q, self_intersections=False)
    for name in ("quads_only", "all_vertices_used", "finite", "watertight", "manifold", "oriented", "outward"):
        assert r[name] is True, (name, r)
    assert r["euler"] == 2 and r["genus"] == 0 and r["components"] == 1, r
    assert r["vertices"] == nv and r["faces"] == nf and r["edges"] == n_edges, r
    for name in ("boundary_edges", "nonmanifold_edges", "nonmanifold_vertices", "misoriented_edges",
                 "degenerate_faces", "unused_vertices"):
        assert r[name] == 0, (name, r)
    assert r["flat"] or r["signed_volume"] > 0 or half ** 3 == 0.0  # the volume may underflow
    # 3. Manifold: one fan of faces around every vertex, walked with numpy-built half-edges.
    assert_vertex_fans(q, nv)
    return r


def assert_vertex_fans(q, nv):
    """Every vertex's corners form one cycle when walked across edges (closed meshes)."""
    q = np.asarray(q, dtype=np.int64)
    nf = len(q)
    # Corner (f, k) at vertex q[f, k]; the next corner around that vertex is in the face across
    # the edge arriving at it: the half-edge q[f, k-1] -> q[f, k], reversed, lies in face g.
    e = directed_edges(q)
    key = e[:, 0] * nv + e[:, 1]
    order = np.argsort(key)
    rev = e[:, 1] * nv + e[:, 0]
    where = order[np.searchsorted(key[order], rev)]  # half-edge index of each reverse
    # half-edge h = 4f + k goes q[f,k] -> q[f,k+1]; its twin t = 4g + j goes q[f,k+1] -> q[f,k],
    # so corner (f, k+1) rotates to corner (g, j) around vertex q[f, k+1].
    h = np.arange(4 * nf)
    f, k = h // 4, h % 4
    src_corner = 4 * f + (k + 1) % 4
    nxt = np.empty(4 * nf, dtype=np.int64)
    nxt[src_corner] = where
    # Following nxt from any corner must visit every corner of its vertex: count cycles per vertex.
    vertex_of = q.ravel()
    seen = np.zeros(4 * nf, dtype=bool)
    cycles = np.zeros(nv, dtype=np.int64)
    for start in range(4 * nf):
        if seen[start]:
            continue
        cycles[vertex_of[start]] += 1
        c = start
        while not seen[c]:
            seen[c] = True
            c = nxt[c]
    assert np.all(cycles == 1), "vertices with more than one fan: %s" % np.nonzero(cycles != 1)[0][:10]


def nearest_faces(f):
    """The nearest achievable face count to f (4T - 2, T >= 2), ties to more faces."""
    return 4 * max(2, (f + 4) // 4) - 2
