"""Benchmark of topology="auto" against "sphere" (issue 8). Runs with /usr/bin/python3, no Blender.

    PYTHONPATH=addon /usr/bin/python3 blender_scripts/bench_topology.py [--quick] [--no-cgal]
        [--faces 3000] [--seeds N [--sweep-faces 500,2000,6000] [--clouds sphere,torus,...]]
        [--no-table] [--no-timing] [--deb PATH]

The table: for each cloud (synthetic of known topology, the bundled bunny, CGAL's kitten, hippo and
armadillo, read as blender_scripts/bench_quality.py reads them) and mode, the genus and components
found against the truth, the bridges, the quads whose centre is farther than the mesh's mean edge
length from every sample ("far quads"), the mean distance from the ground truth to the mesh (in
thousandths of the cloud's bounding-box diagonal; the truth of a synthetic cloud is a dense
sampling of its analytic surface, 200k points, another seed; that of a real scan is its samples),
and the seconds; last, the genus and components the quality preset (topology "auto") finds, and
its far quads. Then the seconds "auto" adds at 1.4M points, to the plain pipeline and to the
quality preset.

--seeds N: the robustness sweep. Every cloud of --clouds (synthetic ones drawn with seeds 100 to
99 + N; each real scan, having one cloud only, subsampled to a different 90% with each seed) is
meshed in "auto" mode at each --sweep-faces resolution (at most one face per 4 samples); prints
every miss and the hit rate (genus and components both right) per cloud. Exits non-zero when a
mesh breaks a guarantee.
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import topology_clouds as tc  # noqa: E402
import scanquad  # noqa: E402
from scanquad import api  # noqa: E402

# Truth (genus, components) of the real scans: each is one closed genus-0 surface (kitten and
# hippo are scans of genus-0 statuettes, the armadillo mesh is genus 0).
CGAL_TRUTH = {"kitten": (0, 1), "hippo": (0, 1), "armadillo": (0, 1)}


def read_bunny():
    import bench_quality
    return bench_quality.bunny()


def cgal_scans(deb=None):
    """(name, points) of CGAL's kitten, hippo and armadillo, or [] when the package is missing."""
    import bench_quality
    clouds = bench_quality.load_clouds(list(CGAL_TRUTH), deb)
    return list(clouds.items())


def dense_truth(name, seed):
    """A dense sampling of the analytic surface of synthetic cloud `name` (another seed)."""
    pts, _, _ = tc.SYNTHETIC[name](n=200000, seed=seed + 1000)
    if name == "sphere_outliers":  # the truth is the sphere without its outliers
        pts = pts[:200000]
    return pts


def guarantees_hold(c):
    return (c["quads_only"] and c["all_vertices_used"] and c["finite"] and c["watertight"] and c["manifold"]
            and c["oriented"] and c["outward"] and c["genus"] is not None
            and c["euler"] == 2 * (c["components"] - c["genus"]))


def figures(points, mesh, truth):
    v, q = mesh.vertices, mesh.quads
    c = scanquad.check_mesh(v, q)
    edges = np.linalg.norm(v[q] - v[np.roll(q, 1, axis=1)], axis=2)
    m = float(edges.mean())
    centres = v[q].mean(axis=1)
    far = int(np.sum(_nearest(points, centres) > m))
    diag = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    mean_dist = 1000.0 * api.mesh_quality(truth, v, q)["mean_distance"] / diag
    return c, far, mean_dist


def _nearest(ref, query):
    """Distance from each query row to its nearest ref row."""
    try:
        from scipy.spatial import cKDTree
        return cKDTree(ref).query(query)[0]
    except ImportError:  # numpy only: chunked brute force
        out = np.empty(len(query))
        for s in range(0, len(query), 2048):
            qq = query[s:s + 2048]
            best = np.full(len(qq), np.inf)
            for t in range(0, len(ref), 8192):
                best = np.minimum(best, ((qq[:, None, :] - ref[None, t:t + 8192, :]) ** 2).sum(-1).min(1))
            out[s:s + 2048] = np.sqrt(best)
        return out


def table(args):
    clouds = []
    for name, fn in tc.SYNTHETIC.items():
        pts, g, c0 = fn()
        clouds.append((name, pts, g, c0, dense_truth(name, 0)))
    b = read_bunny()
    clouds.append(("bunny (bundled)", b, 0, 1, b))
    if not args.no_cgal:
        for name, pts in cgal_scans(args.deb):
            g, c0 = CGAL_TRUTH[name]
            clouds.append(("CGAL " + name, pts, g, c0, pts))
    faces = 1500 if args.quick else args.faces
    print("target_faces=%d" % faces)
    print()
    print("| cloud | points | truth g/C | sphere g/C | auto g/C | auto bridges split/merged "
          "| far quads sphere/auto | mean dist to truth sphere/auto | seconds sphere/auto "
          "| quality preset g/C, far quads |")
    print("|---|---:|---|---|---|---|---|---|---|---|")
    ok = True
    for name, pts, g, c0, truth in clouds:
        res = {}
        for topo in ("sphere", "auto"):
            t = time.perf_counter()
            m = scanquad.quad_mesh(pts, target_faces=faces, topology=topo)
            dt = time.perf_counter() - t
            c, far, md = figures(pts, m, truth)
            ok &= guarantees_hold(c)
            res[topo] = (c, far, md, dt, m.report)
        m = scanquad.quad_mesh(pts, target_faces=faces, **scanquad.PRESETS["quality"])
        qc, qfar, _ = figures(pts, m, truth)
        ok &= guarantees_hold(qc)
        s, a = res["sphere"], res["auto"]

        def found(c):
            text = "%d/%d" % (c["genus"], c["components"])
            return text if c["genus"] == g and c["components"] == c0 else "**%s**" % text

        print("| %s | %d | %d/%d | %d/%d | %s | %d/%d | %d/%d | %.2f/%.2f | %.2f/%.2f | %s, %d |" % (
            name, len(pts), g, c0, s[0]["genus"], s[0]["components"], found(a[0]),
            a[4]["bridges"]["split"], a[4]["bridges"]["merged"], s[1], a[1], s[2], a[2], s[3], a[3],
            found(qc), qfar))
        sys.stdout.flush()
    return ok


def sweep(args):
    names = [c for c in args.clouds.split(",") if c]
    resolutions = [int(f) for f in args.sweep_faces.split(",")]
    print("robustness sweep: %d seeds x faces %s, topology='auto'" % (args.seeds, resolutions))
    ok = True
    hits_all = total_all = 0
    scans = {"bunny": read_bunny()}
    if any(n in CGAL_TRUTH for n in names):
        scans.update(cgal_scans(args.deb))
    for name in names:
        hits = total = 0
        if name not in tc.SYNTHETIC and name not in scans:
            print("%s: skipped (not found)" % name)
            continue
        for seed in range(args.seeds):
            if name in scans:  # one cloud only: a different 90% of its samples with each seed
                b = scans[name]
                rng = np.random.default_rng(seed)
                pts = b[np.sort(rng.permutation(len(b))[: int(0.9 * len(b))])]
                g, c0 = CGAL_TRUTH.get(name, (0, 1))
            else:
                pts, g, c0 = tc.SYNTHETIC[name](seed=100 + seed)
            for faces in resolutions:
                faces = min(faces, len(pts) // 4)  # the most the pipeline makes (small scans)
                m = scanquad.quad_mesh(pts, target_faces=faces, topology="auto")
                c = scanquad.check_mesh(m.vertices, m.quads)
                ok &= guarantees_hold(c)
                total += 1
                if c["genus"] == g and c["components"] == c0:
                    hits += 1
                else:
                    print("  miss: %s seed %d faces %d: g/C %s/%s, truth %d/%d, bridges split/merged %d/%d"
                          % (name, seed, faces, c["genus"], c["components"], g, c0,
                             m.report["bridges"]["split"], m.report["bridges"]["merged"]))
                sys.stdout.flush()
        print("%s: %d/%d right" % (name, hits, total))
        hits_all += hits
        total_all += total
    print("all: %d/%d right (%.0f%%)" % (hits_all, total_all, 100.0 * hits_all / max(1, total_all)))
    return ok


def timing(args):
    n = 200000 if args.quick else 1400000
    pts, _, _ = tc.sphere(n=n)
    times = {}
    for topo in ("sphere", "auto"):
        best = None
        for _ in range(args.repeat):
            t = time.perf_counter()
            m = scanquad.quad_mesh(pts, target_faces=20000, topology=topo, threads=1)
            dt = time.perf_counter() - t
            best = dt if best is None else min(best, dt)
        times[topo] = (best, m.report["seconds"])
    print("\nAt %d points (sphere cloud, target_faces=20000, one thread, best of %d): sphere %.2f s, auto %.2f s,"
          " auto adds %.2f s." % (n, args.repeat, times["sphere"][0], times["auto"][0],
                                  times["auto"][0] - times["sphere"][0]))
    print("auto stages: " + ", ".join("%s %.2f" % kv for kv in times["auto"][1].items()))
    print("sphere stages: " + ", ".join("%s %.2f" % kv for kv in times["sphere"][1].items()))
    preset = {}
    for topo in ("sphere", "auto"):
        options = dict(scanquad.PRESETS["quality"], topology=topo)
        best = None
        for _ in range(args.repeat):
            t = time.perf_counter()
            scanquad.quad_mesh(pts, target_faces=20000, threads=1, **options)
            dt = time.perf_counter() - t
            best = dt if best is None else min(best, dt)
        preset[topo] = best
    print("The quality preset (topology 'auto'), same cloud and faces: %.2f s; with topology 'sphere' %.2f s;"
          " auto adds %.2f s." % (preset["auto"], preset["sphere"], preset["auto"] - preset["sphere"]))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="1500 faces, 200k points for the timing")
    p.add_argument("--no-cgal", action="store_true", help="skip CGAL's real scans")
    p.add_argument("--deb", help="path of libcgal-demo_*.deb (see bench_quality.py)")
    p.add_argument("--faces", type=int, default=3000, help="target_faces of the table")
    p.add_argument("--seeds", type=int, default=0, help="robustness sweep with this many seeds")
    p.add_argument("--sweep-faces", default="500,2000,6000")
    p.add_argument("--clouds", default="sphere,torus,double_torus,mug,two_spheres,sphere_outliers,bunny,"
                   "kitten,hippo,armadillo")
    p.add_argument("--no-table", action="store_true")
    p.add_argument("--no-timing", action="store_true")
    p.add_argument("--repeat", type=int, default=1, help="timing runs; the fastest is kept")
    args = p.parse_args(argv)
    ok = True
    if not args.no_table:
        ok &= table(args)
    if args.seeds > 0:
        ok &= sweep(args)
    if not args.no_timing:
        timing(args)
    if not ok:
        print("a mesh broke a guarantee", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
