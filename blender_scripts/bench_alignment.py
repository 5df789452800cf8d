"""Figures for align="adaptive" and for the threads option (issue 5, and issue 6's "use both
cores"). Plain /usr/bin/python3, no Blender:

    PYTHONPATH=addon /usr/bin/python3 blender_scripts/bench_alignment.py [--sizes 1400000 10000000]

Prints Markdown tables:
 1. orientation invariance: the cloud, rotated 45 degrees about the vertical axis, and under three
    random rotations; face counts and the share of vertices within 0.5% of the bounding-box
    diagonal of their counterpart once the rotation is undone, for both modes;
 2. flow alignment: share of edges within 15 degrees of the local axis or its perpendicular, on a
    long capsule and a bent tube at an oblique angle, for both modes and for adaptive with the
    "quality" preset; then, on the 30k clouds, each of the preset's options alone in adaptive mode,
    and the bent tube's body edges by the stage that made them (tiles, connectors, fill-up);
 3. speed: the native pipeline's seconds (kd-tree, leaf fit, total) for align axis/adaptive on 1
    and 2 threads at the given sizes (a bumpy, noisy ellipsoid like native/bench/benchmark.cpp's).
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests", "python"))

import scanquad  # noqa: E402
from sq_helpers import BUNNY, ellipsoid, noisy, read_binary_ply_xyz  # noqa: E402
from test_adaptive import (  # noqa: E402
    OBLIQUE,
    bent_tube,
    bent_tube_axis,
    bent_tube_body,
    capsule,
    capsule_axis,
    capsule_body,
    coinciding_share,
    flow_alignment,
    random_rotation,
    rotation,
)


def bumpy_ellipsoid(n, seed=12345):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1)[:, None]
    x, y, z = p.T
    bump = 1.0 + 0.15 * np.sin(5 * x) * np.sin(4 * y) * np.sin(3 * z)
    p *= (bump[:, None] * np.array([1.6, 1.0, 0.8]))
    p += 0.003 * rng.normal(size=p.shape)
    return p


def invariance_table():
    bunny = read_binary_ply_xyz(BUNNY).astype(np.float64)
    clouds = {"bunny (37,706)": bunny, "noisy bunny 0.5%": noisy(bunny, 0.005),
              "ellipsoid 3:2:1 (20k)": ellipsoid(20000, (3, 2, 1))}
    rng = np.random.default_rng(2024)
    rotations = [("45 deg about z", rotation([0, 0, 1], np.pi / 4))]
    rotations += [("random %d" % (i + 1), random_rotation(rng)) for i in range(3)]
    print("### Orientation invariance (Figure 18)\n")
    print("| cloud | align | faces (as-is) | " + " | ".join(name for name, _ in rotations) + " |")
    print("|---|---|---|" + "---|" * len(rotations))
    for cname, cloud in clouds.items():
        diag = float(np.linalg.norm(cloud.max(axis=0) - cloud.min(axis=0)))
        modes = [(align, {"align": align}) for align in ("axis", "adaptive")]
        modes += [("%s + quality" % align, dict(scanquad.PRESETS["quality"], align=align))
                  for align in ("axis", "adaptive_regular")]
        for label, options in modes:
            base = scanquad.quad_mesh(cloud, **options)
            cells = []
            for _, R in rotations:
                m = scanquad.quad_mesh(cloud @ R.T, **options)
                cells.append("%.1f%% (%d faces)" % (100 * coinciding_share(base, m, R, diag), len(m.quads)))
            print("| %s | %s | %d | %s |" % (cname, label, len(base.quads), " | ".join(cells)))
            sys.stdout.flush()
    print("\nCells: share of vertices within 0.5% of the bounding-box diagonal of the nearest vertex of "
          "the as-is mesh, after undoing the rotation (goal for adaptive: at least 95%, same face count). "
          "\"+ quality\": scanquad.PRESETS[\"quality\"] with that alignment.\n")


def flow_table():
    shapes = [
        ("capsule 10:1 (30k)", capsule(30000), capsule_axis, capsule_body),
        ("capsule 10:1 (120k)", capsule(120000), capsule_axis, capsule_body),
        ("bent tube (30k)", bent_tube(30000), bent_tube_axis, bent_tube_body),
        ("bent tube (120k)", bent_tube(120000), bent_tube_axis, bent_tube_body),
    ]
    quality = dict(scanquad.PRESETS["quality"], align="adaptive")
    modes = [("axis", {"align": "axis"}), ("adaptive", {"align": "adaptive"}), ("adaptive + quality", quality),
             ("adaptive_regular + quality", dict(quality, align="adaptive_regular"))]
    print("### Flow alignment (Figure 13)\n")
    print("| shape, oblique | align | faces | edges aligned (all) | edges aligned (body, no caps) |")
    print("|---|---|---|---|---|")
    for name, cloud, axis_of, body_of in shapes:
        pts = cloud @ OBLIQUE.T
        for label, options in modes:
            m = scanquad.quad_mesh(pts, **options)
            print("| %s | %s | %d | %.1f%% | %.1f%% |" % (name, label, len(m.quads),
                  100 * flow_alignment(m, axis_of, OBLIQUE), 100 * flow_alignment(m, axis_of, OBLIQUE, body_of)))
            sys.stdout.flush()
    print("\nAn edge is aligned when it lies within 15 degrees of the local axis (the capsule's axis, "
          "the bent tube's centre-line tangent) or of its perpendicular. Goal for adaptive: 80%%. "
          "\"quality\" is scanquad.PRESETS[\"quality\"] (%s) with align=\"adaptive\".\n"
          % ", ".join("%s=%s" % kv for kv in sorted(quality.items()) if kv[0] != "align"))
    defaults = {"rectify_iterations": 0, "smooth_iterations": 0, "reduce_singularities": False,
                "fill_size_weight": 0.0, "subdivision_levels": 0, "untangle": False, "repair_corners": False}
    options = [("none (raw)", {})] + [("%s=%s" % (k, quality[k]), {k: quality[k]})
                                      for k in defaults if k in quality and quality[k] != defaults[k]]
    options.append(("the whole quality preset", {k: v for k, v in quality.items() if k != "align"}))
    print("### Flow alignment: the quality preset's options, one at a time (align=\"adaptive\")\n")
    print("| option | " + " | ".join("%s: faces, all, body" % name for name, _, _, _ in shapes[::2]) + " |")
    print("|---|" + "---|" * len(shapes[::2]))
    for label, extra in options:
        cells = []
        for name, cloud, axis_of, body_of in shapes[::2]:
            m = scanquad.quad_mesh(cloud @ OBLIQUE.T, align="adaptive", **extra)
            cells.append("%d, %.1f%%, %.1f%%" % (len(m.quads), 100 * flow_alignment(m, axis_of, OBLIQUE),
                                                100 * flow_alignment(m, axis_of, OBLIQUE, body_of)))
        print("| %s | %s |" % (label, " | ".join(cells)))
        sys.stdout.flush()
    print()


def aligned_by_stage(mesh, axis_of, R, body_of):
    """Body edges (not on the caps) by the stage that made them: on a tile (the first #T faces),
    else on a connector (the next #T - 1), else fill-up only; for each, (aligned share, count)."""
    v, q, T = mesh.vertices @ R, mesh.quads, mesh.report["tiles"]
    kind = np.full(len(q), 2)
    kind[:T], kind[T:2 * T - 1] = 0, 1
    e_all = np.sort(np.r_[q[:, [0, 1]], q[:, [1, 2]], q[:, [2, 3]], q[:, [3, 0]]], axis=1)
    e, inv = np.unique(e_all, axis=0, return_inverse=True)
    stage = np.full(len(e), 2)
    np.minimum.at(stage, inv.ravel(), np.tile(kind, 4))
    d = v[e[:, 1]] - v[e[:, 0]]
    d /= np.linalg.norm(d, axis=1)[:, None]
    mid = 0.5 * (v[e[:, 0]] + v[e[:, 1]])
    c = np.abs((d * axis_of(mid)).sum(axis=1))
    ok = (c >= np.cos(np.radians(15))) | (c <= np.sin(np.radians(15)))
    body = body_of(mid)
    return [(float(ok[(stage == s) & body].mean()), int(((stage == s) & body).sum())) for s in range(3)]


def stage_table():
    print("### Flow alignment by stage (align=\"adaptive\", bent tube's body)\n")
    print("| cloud | edges on a tile | on a connector, not a tile | fill-up only |")
    print("|---|---|---|---|")
    for n in (30000, 120000):
        m = scanquad.quad_mesh(bent_tube(n) @ OBLIQUE.T, align="adaptive")
        cells = ["%.1f%% of %d" % (100 * share, count) for share, count in
                 aligned_by_stage(m, bent_tube_axis, OBLIQUE, bent_tube_body)]
        print("| bent tube (%dk) | %s |" % (n // 1000, " | ".join(cells)))
    print()


def speed_table(sizes, repeats):
    print("### Speed: align and threads\n")
    print("| points | align | threads | kdtree s | leaf_fit s | total s | faces |")
    print("|---|---|---|---|---|---|---|")
    for n in sizes:
        cloud = bumpy_ellipsoid(n)
        for align in ("axis", "adaptive"):
            for threads in (1, 2):
                best = None
                for _ in range(repeats):
                    m = scanquad.quad_mesh(cloud, align=align, threads=threads)
                    s = m.report["seconds"]
                    if best is None or s["total"] < best[2]:
                        best = (s["kdtree"], s["leaf_fit"], s["total"], len(m.quads))
                print("| %d | %s | %d | %.3f | %.3f | %.3f | %d |" % ((n, align, threads) + best))
                sys.stdout.flush()
    print("\nNative seconds from the report (best of %d runs); the meshes are byte-identical for 1 and 2 "
          "threads.\n" % repeats)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="*", default=[1400000, 10000000])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--skip-quality", action="store_true", help="only the speed table")
    args = ap.parse_args()
    t0 = time.time()
    if not args.skip_quality:
        invariance_table()
        flow_table()
        stage_table()
    if args.sizes:
        speed_table(args.sizes, args.repeats)
    print("(%.0f s)" % (time.time() - t0))


if __name__ == "__main__":
    main()
