"""Input clouds for blender_scripts/benchmark.py, with numpy only (no bpy, no scanquad).

Each cloud is a dict: name, points (#P by 3 float32 or float64), ground truth (a triangle mesh
(V, F), an analytic shape name, or None) and a note on how it was made. Mesh models come from
CGAL's data set in Debian's ``libcgal-demo`` package, fetched at run time into a cache folder
(``apt-get download``, no root needed) and never committed.
"""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np

CGAL_PACKAGE = "libcgal-demo"
CGAL_TARBALL = "usr/share/doc/libcgal-dev/data.tar.gz"
CGAL_MODELS = ("armadillo", "bunny00", "elephant", "fandisk")


# ------------------------------------------------------------------------------------- files

def read_ply_points(path) -> np.ndarray:
    """#P by 3 float32 points of a binary little-endian PLY whose vertex element starts x y z
    (float32). Other PLY flavours: use scanquad.pointio.read_points."""
    with open(path, "rb") as f:
        head = f.read(4096)
        end = head.index(b"end_header\n") + len(b"end_header\n")
        lines = head[:end].decode("ascii").splitlines()
        if "format binary_little_endian 1.0" not in lines:
            raise ValueError("%s: only binary little-endian PLY is read here" % path)
        count, props, in_vertex = 0, [], False
        for line in lines:
            words = line.split()
            if words[:2] == ["element", "vertex"]:
                count, in_vertex = int(words[2]), True
            elif words[:1] == ["element"]:
                in_vertex = False
            elif words[:1] == ["property"] and in_vertex:
                props.append((words[-1], words[1]))
        if props[:3] != [("x", "float"), ("y", "float"), ("z", "float")] or any(
                kind != "float" for _, kind in props):
            raise ValueError("%s: vertex properties must be float x, y, z first" % path)
        f.seek(end)
        data = np.fromfile(f, dtype="<f4", count=count * len(props))
    return np.ascontiguousarray(data.reshape(count, len(props))[:, :3])


def write_ply_points(path, points) -> None:
    """A binary little-endian float32 PLY with x y z only."""
    pts = np.ascontiguousarray(points, dtype="<f4")
    with open(path, "wb") as f:
        f.write(b"ply\nformat binary_little_endian 1.0\nelement vertex %d\n"
                b"property float x\nproperty float y\nproperty float z\nend_header\n" % len(pts))
        pts.tofile(f)


def read_off(path):
    """(V #V by 3 float64, F #F by 3 int64) of a triangle OFF file (polygons are fanned).

    Accepts the OFF variants with extra per-vertex or per-face fields (COFF, NOFF, colours after
    a face's indices): only the coordinates and the indices are read."""
    with open(path, "r") as f:
        tokens = []
        for line in f:
            line = line.split("#", 1)[0].strip()
            if line:
                tokens.append(line)
    keyword = tokens[0].split()[0]
    if not keyword.endswith("OFF") or "4" in keyword:
        raise ValueError("%s: not a 3D OFF file" % path)
    header = tokens[0][len(keyword):].split() or tokens.pop(1).split()
    nv, nf = int(header[0]), int(header[1])
    body = tokens[1:]
    verts = np.array([row.split()[:3] for row in body[:nv]], dtype=np.float64)
    tris = []
    for row in body[nv:nv + nf]:
        words = row.split()
        n = int(words[0])
        ring = [int(x) for x in words[1:1 + n]]
        tris.extend((ring[0], ring[i], ring[i + 1]) for i in range(1, n - 1))
    return verts, np.array(tris, dtype=np.int64)


def read_xyz(path) -> np.ndarray:
    """#P by 3 float64 points of a whitespace-separated text file (x y z first on each line)."""
    return np.loadtxt(path, usecols=(0, 1, 2), dtype=np.float64, ndmin=2)


def cap_holes(verts, tris):
    """(verts, tris, loop lengths) with every boundary loop closed by a fan around its centroid (a
    triangle hole by one triangle): the repair for models with a few small holes or a flat cut.
    Loops are followed along the boundary's directed edges, so the caps keep the orientation.
    The caller checks the result (bench_metrics.polygon_topology), e.g. for pinched loops."""
    tris = np.asarray(tris, dtype=np.int64)
    directed = np.stack([tris, np.roll(tris, -1, axis=1)], axis=-1).reshape(-1, 2)
    edges = set(map(tuple, directed.tolist()))
    boundary = [(a, b) for a, b in directed.tolist() if (b, a) not in edges]
    after = {b: a for a, b in boundary}  # each boundary edge a -> b; the hole runs b -> a
    verts = [np.asarray(verts, dtype=np.float64)]
    caps, lengths, seen, n_v = [], [], set(), len(verts[0])
    for start in after:
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            seen.add(v)
            loop.append(v)
            v = after[v]
        lengths.append(len(loop))
        if len(loop) == 3:
            caps.append(loop)
            continue
        verts.append(verts[0][loop].mean(axis=0, keepdims=True))
        caps.extend((loop[i], loop[(i + 1) % len(loop)], n_v) for i in range(len(loop)))
        n_v += 1
    if not caps:
        return verts[0], tris, []
    return np.concatenate(verts), np.concatenate([tris, np.array(caps, dtype=np.int64)]), lengths


def cgal_models(cache_dir, names=CGAL_MODELS):
    """{name: path of data/meshes/<name>.off}, extracting what is missing into cache_dir
    (cgal_files). Returns {} with a printed message when the data set is unavailable."""
    paths = cgal_files(cache_dir, ["data/meshes/%s.off" % n for n in names])
    return {n: paths["data/meshes/%s.off" % n] for n in names if paths}


def cgal_files(cache_dir, members):
    """{member: path} of files of CGAL's data set (members like "data/points_3/kitten.xyz"),
    extracting what is missing into cache_dir.

    Uses /usr/share/doc/libcgal-dev/data.tar.gz when libcgal-demo is installed, else
    ``apt-get download libcgal-demo`` + ``dpkg -x`` into the cache. Returns {} with a printed
    message when neither works (the benchmark then skips those clouds); a member the data set
    does not have raises tar's error."""
    out_dir = os.path.join(cache_dir, "cgal")
    paths = {m: os.path.join(out_dir, m) for m in members}
    missing = [m for m, p in paths.items() if not os.path.exists(p)]
    if not missing:
        return paths
    os.makedirs(out_dir, exist_ok=True)
    tarball = "/" + CGAL_TARBALL
    if not os.path.exists(tarball):
        tarball = os.path.join(out_dir, "pkg", CGAL_TARBALL)
    if not os.path.exists(tarball):
        try:
            debs = [n for n in os.listdir(out_dir) if n.startswith(CGAL_PACKAGE) and n.endswith(".deb")]
            if not debs:
                subprocess.run(["apt-get", "download", CGAL_PACKAGE], cwd=out_dir, check=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=300)
                debs = [n for n in os.listdir(out_dir) if n.startswith(CGAL_PACKAGE) and n.endswith(".deb")]
            subprocess.run(["dpkg", "-x", os.path.join(out_dir, debs[0]), os.path.join(out_dir, "pkg")],
                           check=True, timeout=300)
        except (OSError, IndexError, subprocess.SubprocessError) as exc:
            print("benchmark: CGAL models unavailable (%s); install them with "
                  "'apt-get install libcgal-demo' or check 'apt-get download libcgal-demo'. "
                  "Skipping the mesh-sampled clouds." % exc)
            return {}
    subprocess.run(["tar", "-xzf", tarball, "-C", out_dir] + missing, check=True, timeout=300)
    shutil.rmtree(os.path.join(out_dir, "pkg"), ignore_errors=True)
    return paths


# ---------------------------------------------------------------------------------- sampling

def bbox_diagonal(points) -> float:
    p = np.asarray(points)
    return float(np.linalg.norm(p.max(axis=0).astype(np.float64) - p.min(axis=0)))


def sample_triangles(verts, tris, n, seed, dtype=np.float32, chunk=2_000_000) -> np.ndarray:
    """n points area-weighted on the triangles (uniform on the surface), deterministic."""
    rng = np.random.default_rng(seed)
    a, b, c = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    cdf = np.cumsum(area)
    cdf /= cdf[-1]
    out = np.empty((n, 3), dtype=dtype)
    for start in range(0, n, chunk):
        m = min(chunk, n - start)
        face = np.minimum(np.searchsorted(cdf, rng.random(m)), len(tris) - 1)
        r1 = np.sqrt(rng.random(m))[:, None]
        r2 = rng.random(m)[:, None]
        out[start:start + m] = (1 - r1) * a[face] + r1 * (1 - r2) * b[face] + r1 * r2 * c[face]
    return out


def hemisphere_sphere(n, seed) -> np.ndarray:
    """Unit sphere, 90% of the samples on the upper (z > 0) and 10% on the lower hemisphere."""
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    upper = np.arange(n) < int(0.9 * n)
    p[:, 2] = np.where(upper, np.abs(p[:, 2]), -np.abs(p[:, 2]))
    return p.astype(np.float32)


SQUARE_C = 0.1  # density in y is proportional to 1 / (y + SQUARE_C)^2: 121 times denser at y = 0


def density_square(n, seed) -> np.ndarray:
    """The unit square z = 0, uniform in x, inverse-quadratic decreasing density in y."""
    rng = np.random.default_rng(seed)
    total = 1.0 / SQUARE_C - 1.0 / (1.0 + SQUARE_C)
    y = 1.0 / (1.0 / SQUARE_C - rng.random(n) * total) - SQUARE_C  # inverse CDF
    p = np.column_stack([rng.random(n), y, np.zeros(n)])
    return p.astype(np.float32)


def add_noise(points, fraction, seed) -> np.ndarray:
    """Gaussian noise of standard deviation fraction * bbox diagonal on every coordinate."""
    rng = np.random.default_rng(seed)
    sigma = fraction * bbox_diagonal(points)
    return (points + rng.normal(scale=sigma, size=points.shape)).astype(points.dtype)


TORUS_RADII = (1.0, 0.35)  # the analytic torus: tube radius 0.35 around a circle of radius 1 in z = 0


def torus(n, seed) -> np.ndarray:
    """n area-uniform samples of the torus of TORUS_RADII (topology_clouds' sampler)."""
    import topology_clouds

    return topology_clouds.torus(n, seed, *TORUS_RADII)[0]


def analytic_distance(shape, points) -> np.ndarray:
    """Distance of #P by 3 points to an analytic ground truth: 'sphere' (unit), 'square' or
    'torus' (TORUS_RADII)."""
    p = np.asarray(points, dtype=np.float64)
    if shape == "sphere":
        return np.abs(np.linalg.norm(p, axis=1) - 1.0)
    if shape == "torus":
        big, small = TORUS_RADII
        return np.abs(np.hypot(np.hypot(p[:, 0], p[:, 1]) - big, p[:, 2]) - small)
    if shape == "square":
        dx = np.maximum(np.maximum(-p[:, 0], p[:, 0] - 1.0), 0.0)
        dy = np.maximum(np.maximum(-p[:, 1], p[:, 1] - 1.0), 0.0)
        return np.sqrt(dx * dx + dy * dy + p[:, 2] ** 2)
    raise ValueError("unknown analytic shape %r" % shape)


# ------------------------------------------------------------------------------- the cloud set

def cloud_set(repo, cache_dir, mode, log=print):
    """The benchmark's clouds for mode 'quick' or 'full'.

    Returns [dict(name, points, gt, gt_kind, note, peers)], where gt is (V, F) for a mesh,
    a shape name for 'analytic', or None; peers False marks clouds too large for the peers."""
    clouds = []
    bunny = read_ply_points(os.path.join(repo, "tests", "data", "bunny.ply"))
    models = cgal_models(cache_dir, CGAL_MODELS)
    meshes = {name: read_off(path) for name, path in models.items()}

    def add(name, points, gt=None, kind=None, note="", peers=True):
        clouds.append(dict(name=name, points=points, gt=gt, gt_kind=kind, note=note, peers=peers))

    add("bunny scan", bunny, meshes.get("bunny00"), "mesh" if "bunny00" in meshes else None,
        "tests/data/bunny.ply (the vertices of CGAL's bunny00.off; ground truth: that mesh)")
    if mode == "quick":
        add("sphere 90/10", hemisphere_sphere(20_000, 1), "sphere", "analytic",
            "unit sphere, 90% of 20k samples on the upper hemisphere")
        if "fandisk" in meshes:
            add("fandisk 20k", sample_triangles(*meshes["fandisk"], 20_000, 2), meshes["fandisk"],
                "mesh", "20k samples, area-weighted, from CGAL fandisk.off")
        return clouds
    for i, name in enumerate(("armadillo", "elephant", "fandisk")):
        if name in meshes:
            add("%s 100k" % name, sample_triangles(*meshes[name], 100_000, 10 + i), meshes[name],
                "mesh", "100k samples, area-weighted, from CGAL %s.off" % name)
    add("sphere 90/10", hemisphere_sphere(100_000, 1), "sphere", "analytic",
        "unit sphere, 100k samples, 90% on the upper hemisphere (paper, Fig. 20)")
    add("square 1/y^2", density_square(100_000, 2), "square", "analytic",
        "unit square, 100k samples, uniform in x, density 1/(y+0.1)^2 in y (paper, Fig. 20)")
    if "armadillo" in meshes:
        base = clouds[1]["points"]
        for frac in (0.001, 0.005):
            add("armadillo 100k noise %.1f%%" % (100 * frac), add_noise(base, frac, 20),
                meshes["armadillo"], "mesh",
                "the armadillo 100k cloud plus Gaussian noise, sigma %.1f%% of the diagonal" % (100 * frac))
        arm = meshes["armadillo"]
        add("armadillo 1.4M", sample_triangles(*arm, 1_400_000, 30), arm, "mesh",
            "1.4M samples from CGAL armadillo.off")
        add("armadillo 10M", sample_triangles(*arm, 10_000_000, 31), arm, "mesh",
            "10M samples from CGAL armadillo.off; ScanQuad only (the peers would take too long)",
            peers=False)
    return clouds
