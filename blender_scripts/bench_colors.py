"""Benchmark of the scan colours (issue 25). Runs with /usr/bin/python3, no Blender.

    PYTHONPATH=addon /usr/bin/python3 blender_scripts/bench_colors.py [--models armadillo,bunny00,elephant]
        [--presets raw,detail,quality] [--samples 200000] [--faces 4000] [--no-cost]

Accuracy: each CGAL model (Debian's libcgal-demo) is sampled uniformly on its surface and each
sample coloured by a known function of its position, quantised to 8 bits as a scan stores it:
red and green smooth gradients along x and y over the bounding box, blue sharp stripes (8 along
z). The colours the mesh's vertices get are compared with the function at the vertices: the mean
error on the gradient (red and green, in 255ths), and the share of vertices farther than the mesh's
median edge from every stripe border whose blue is on the wrong side of one half. Then a plate
coloured red on top and blue below: the vertices of each side that take a trace of the other.
Cost: the raw preset at 1.4M points through scanquad.quad_mesh with and without uint8 colours
(the best of five runs each, all cores and one thread).
"""

import argparse
import os
import sys
import tarfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import bench_data  # noqa: E402
import bench_quality  # noqa: E402
import scanquad  # noqa: E402

STRIPES = 8


def colour_function(points, lo, size):
    """#P by 3 colours in 0-1 of the benchmark's function at `points` (box lo, size)."""
    g = (np.asarray(points, dtype=np.float64) - lo) / size
    return np.column_stack([g[:, 0], g[:, 1], np.floor(g[:, 2] * STRIPES) % 2])


def accuracy(verts, tris, samples=200_000, faces=4000, preset="raw", seed=3):
    """Figures of the colours carried from `samples` samples of a triangle mesh onto a quad mesh
    of `faces` faces (dict: gradient_error in 0-1, stripes_wrong share, vertices, seconds, and
    the transfer's from_neighbors and thin_vertices)."""
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    size = hi - lo
    pts = bench_data.sample_triangles(verts, tris, samples, seed, dtype=np.float64)
    stored = np.round(colour_function(pts, lo, size) * 255).astype(np.uint8)
    start = time.perf_counter()
    m = scanquad.quad_mesh(pts, target_faces=faces, colors=stored, **scanquad.PRESETS[preset])
    seconds = time.perf_counter() - start
    err = np.abs(m.colors - colour_function(m.vertices, lo, size))
    z = (m.vertices[:, 2] - lo[2]) / size[2] * STRIPES
    border = np.abs(z - np.round(z)) * size[2] / STRIPES
    edge = float(np.median(np.linalg.norm(m.vertices[m.quads[:, 0]] - m.vertices[m.quads[:, 1]], axis=1)))
    inside = border > edge
    return {"gradient_error": float(err[:, :2].mean()), "stripes_wrong": float((err[inside, 2] > 0.5).mean()),
            "vertices": len(m.vertices), "seconds": seconds, "from_neighbors": m.report["colors"]["from_neighbors"],
            "thin_vertices": m.report["colors"]["thin_vertices"]}


def plate(thickness, samples, seed):
    """(#P by 3 samples, #P by 3 uint8 colours) of the surface of [-1, 1]^2 x [-t/2, t/2]: red
    on top, blue below, green on the rim."""
    rng = np.random.default_rng(seed)
    t = thickness
    area = np.array([4.0, 4.0, 2 * t, 2 * t, 2 * t, 2 * t])
    face = rng.choice(6, size=samples, p=area / area.sum())
    p = rng.uniform(-1, 1, size=(samples, 3))
    p[:, 2] *= t / 2
    p[face == 0, 2], p[face == 1, 2] = t / 2, -t / 2
    p[face == 2, 0], p[face == 3, 0], p[face == 4, 1], p[face == 5, 1] = 1, -1, 1, -1
    c = np.zeros((samples, 3), dtype=np.uint8)
    c[face == 0, 0], c[face == 1, 2], c[face >= 2, 1] = 255, 255, 255
    return p, c


def thin_plate(thickness=0.1, samples=60_000, faces=2000, preset="raw", seed=0):
    """Figures of a plate's two sides (dict: top, bottom: vertices more than a quarter of the
    thickness off the middle and 0.2 from the rim; wrong: those whose colour is the other side's;
    mixed: those with more than 1% of the other side's colour; thin_vertices)."""
    p, c = plate(thickness, samples, seed)
    m = scanquad.quad_mesh(p, target_faces=faces, colors=c, **scanquad.PRESETS[preset])
    v, col = m.vertices, m.colors
    inner = (np.abs(v[:, 0]) < 0.8) & (np.abs(v[:, 1]) < 0.8)
    top, bottom = inner & (v[:, 2] > thickness / 4), inner & (v[:, 2] < -thickness / 4)
    other = np.where(top, col[:, 2], np.where(bottom, col[:, 0], 0.0))
    return {"top": int(top.sum()), "bottom": int(bottom.sum()), "wrong": int((other > 0.5).sum()),
            "mixed": int((other > 0.01).sum()), "thin_vertices": m.report["colors"]["thin_vertices"]}


def cost(points=1_400_000, runs=5):
    """Seconds of the raw preset on the benchmark's 1.4M-point cloud with and without colours:
    {threads: (without, with, colour stage)}, the best of `runs` each."""
    rng = np.random.default_rng(12345)
    p = rng.normal(size=(points, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    bump = 1 + 0.15 * np.sin(5 * p[:, 0]) * np.sin(4 * p[:, 1]) * np.sin(3 * p[:, 2])
    p = p * bump[:, None] * np.array([1.6, 1.0, 0.8]) + 0.003 * rng.normal(size=(points, 3))
    c = np.clip(127.5 + 127 * np.sin(3 * p), 0, 255).astype(np.uint8)
    out = {}
    for threads in (0, 1):
        without, with_, stage = [], [], []
        for _ in range(runs):
            start = time.perf_counter()
            scanquad.quad_mesh(p, threads=threads, **scanquad.PRESETS["raw"])
            without.append(time.perf_counter() - start)
            start = time.perf_counter()
            m = scanquad.quad_mesh(p, threads=threads, colors=c, **scanquad.PRESETS["raw"])
            with_.append(time.perf_counter() - start)
            stage.append(m.report["seconds"]["colors"])
        out[threads] = (min(without), min(with_), min(stage))
    return out


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", default="armadillo,bunny00,elephant")
    parser.add_argument("--presets", default="raw,detail,quality")
    parser.add_argument("--samples", type=int, default=200_000)
    parser.add_argument("--faces", type=int, default=4000)
    parser.add_argument("--no-cost", action="store_true")
    args = parser.parse_args(argv)
    print("| model | preset | vertices | gradient error (255ths) | stripes wrong | from neighbours | seconds |")
    print("|---|---|---:|---:|---:|---:|---:|")
    with tarfile.open("/" + bench_data.CGAL_TARBALL) as tar:
        for model in args.models.split(","):
            verts, tris = bench_quality.read_off_mesh(tar.extractfile("data/meshes/%s.off" % model).read())
            for preset in args.presets.split(","):
                f = accuracy(verts, tris, args.samples, args.faces, preset)
                print("| %s | %s | %d | %.2f | %.2f%% | %d | %.2f |" % (
                    model, preset, f["vertices"], 255 * f["gradient_error"], 100 * f["stripes_wrong"],
                    f["from_neighbors"], f["seconds"]), flush=True)
    print("\n| plate thickness | preset | top vertices | bottom vertices | wrong side | with >1% of the other side |")
    print("|---:|---|---:|---:|---:|---:|")
    for thickness, preset in ((0.1, "raw"), (0.1, "detail"), (0.05, "raw"), (0.05, "detail")):
        f = thin_plate(thickness, preset=preset)
        print("| %.2f | %s | %d | %d | %d | %d |" % (thickness, preset, f["top"], f["bottom"], f["wrong"], f["mixed"]),
              flush=True)
    if not args.no_cost:
        print("\n| threads | raw preset s | with colours s | colour stage s | added |")
        print("|---|---:|---:|---:|---:|")
        for threads, (without, with_, stage) in cost().items():
            print("| %s | %.3f | %.3f | %.4f | %.1f%% |" % (
                "all (0)" if threads == 0 else threads, without, with_, stage, 100 * (with_ - without) / without))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
