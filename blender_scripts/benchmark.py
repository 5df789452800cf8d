"""ScanQuad against the tools a Blender user would pick instead; speed and scale.

    blender -b --factory-startup --python-exit-code 1 -P blender_scripts/benchmark.py -- [options]

Default: mesh every cloud of the set (the bundled bunny scan, clouds sampled from CGAL models,
the paper's density tests, noisy copies, 1.4M and 10M points) with ScanQuad (API defaults and the
"quality" preset) and with the peers, all at the same target face count:
  volume             Geometry Nodes Points to Volume -> Volume to Mesh (voxel size from the target)
  volume+quadriflow  that, remeshed with Blender's QuadriFlow to the target
  poisson            Open3D screened Poisson (normals by estimate_normals and
                     orient_normals_consistent_tangent_plane), in /usr/bin/python3
  poisson+quadriflow that, remeshed with QuadriFlow
prints a Markdown table and, with --doc, rewrites the section "## Against the alternatives" of
docs/benchmarks.md and the plots docs/bench_time.png, bench_error.png, bench_valence.png.
--quick: three small clouds, for development (about two minutes).
--scale: the speed-and-scale figures instead: the native benchmark (native/bench/benchmark.cpp,
built in build-bench/) from 100k to 100M points with its single-thread nth_element floor, 100M
float32 points through the Python API with the peak memory, and the headless script on a
1.4M-point PLY; with --doc it rewrites "## Speed and scale" and docs/bench_scale.png.

Not a test: nothing here asserts a timing. Peers run in their own processes with a time cap
(--peer-timeout); a peer that fails, crashes or times out is recorded as such. Open3D is
optional: install it with `apt-get install python3-open3d` (and matplotlib for the plots with
`apt-get install python3-matplotlib`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, ".."))
sys.path.insert(0, HERE)
import bench_data  # noqa: E402
import bench_metrics  # noqa: E402

BLENDER_ARGS = ["-b", "--factory-startup", "--python-exit-code", "1"]
PEER_PYTHON = "/usr/bin/python3"
DISTANCE_SAMPLES = 200_000  # distance measures use at most this many random samples per cloud
GT_SAMPLES = 200_000  # points sampled on each output surface for the distance to the ground truth
METHODS = ("scanquad", "scanquad quality", "volume", "volume+quadriflow", "poisson",
           "poisson+quadriflow")


def import_scanquad():
    try:
        import scanquad
    except ImportError:
        sys.path.insert(0, os.path.join(REPO, "addon"))
        import scanquad
    return scanquad


def blender_binary():
    try:
        import bpy

        return bpy.app.binary_path or "blender"
    except ImportError:
        return "blender"


def target_for(n_points, override=None):
    """The shared target face count: n/20, at least 1,000 and at most 20,000."""
    return override or int(min(max(n_points // 20, 1000), 20000))


# ---------------------------------------------------------------------------------- running

def run_scanquad(scanquad, points, target, options):
    with bench_metrics.PeakMemory() as mem:
        start = time.perf_counter()
        mesh = scanquad.quad_mesh(points, target_faces=target, **options)
        seconds = time.perf_counter() - start
    corners, sizes = bench_metrics.quads_to_polys(mesh.quads)
    return (mesh.vertices, corners, sizes), {"seconds": seconds, "peak_mib": mem.mib,
                                             "native_s": mesh.report.get("seconds", {}).get("total")}


def run_worker(cmd, out, timeout, log, env=None):
    """Run one peer process; returns its JSON results, or {} with the failure recorded."""
    start = time.perf_counter()
    try:
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              timeout=timeout, env=env)
        text = proc.stdout
        status = None if proc.returncode == 0 else "exit status %d" % proc.returncode
    except subprocess.TimeoutExpired as exc:
        text = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        status = "timed out after %d s (--peer-timeout)" % timeout
    for line in text.splitlines():
        if line.startswith("bench_peers:"):
            log("    " + line)
    results = {}
    if os.path.exists(out + ".json"):
        with open(out + ".json") as f:
            results = json.load(f)
    results["_status"] = status
    results["_wall_s"] = time.perf_counter() - start
    if status and not results.get("_tail"):
        results["_tail"] = "\n".join(text.splitlines()[-5:])
    return results


def load_mesh(path):
    d = np.load(path)
    return d["verts"], d["corners"], d["sizes"]


def peers(cloud_path, work, target, timeout, log):
    """{method: (mesh or None, info)} for the four peer methods."""
    blender = blender_binary()
    out = {}
    prefix = os.path.join(work, "peer")
    for stale in [n for n in os.listdir(work) if n.startswith("peer")]:
        os.remove(os.path.join(work, stale))
    res = run_worker([blender] + BLENDER_ARGS + ["-P", os.path.join(HERE, "bench_peers.py"), "--",
                      "volume", cloud_path, prefix + "_vol", "--target", str(target),
                      "--quadriflow"], prefix + "_vol", timeout, log)
    for step, method in (("volume", "volume"), ("volume_quadriflow", "volume+quadriflow")):
        out[method] = _peer_result(res, step, prefix + "_vol." + step + ".npz")
    out.update(poisson_quadriflow(cloud_path, prefix, target, timeout, log))
    return out


def poisson_quadriflow(cloud_path, prefix, target, timeout, log):
    """{"poisson": (mesh or None, info), "poisson+quadriflow": (...)}: Open3D's Poisson in
    /usr/bin/python3, then Blender's QuadriFlow on its mesh, each process capped at `timeout`
    seconds; files PREFIX_o3d.*, PREFIX_o3dqf.*. The second's seconds and memory are the
    pipeline's (Poisson's plus QuadriFlow's; the larger peak)."""
    out = {}
    if not os.path.exists(PEER_PYTHON):
        out["poisson"] = out["poisson+quadriflow"] = (None, {"ok": False, "skipped": True,
                                                             "error": "no %s" % PEER_PYTHON})
        return out
    res = run_worker([PEER_PYTHON, os.path.join(HERE, "bench_peers.py"), "open3d", cloud_path,
                      prefix + "_o3d", "--target", str(target)], prefix + "_o3d", timeout, log,
                     env=dict(os.environ, OMP_WAIT_POLICY="PASSIVE"))
    out["poisson"] = _peer_result(res, "open3d", prefix + "_o3d.open3d.npz")
    if out["poisson"][0] is None:
        why = out["poisson"][1].get("error", "Poisson failed")
        out["poisson+quadriflow"] = (None, {"ok": False, "skipped": out["poisson"][1].get("skipped"),
                                            "error": "no Poisson mesh (%s)" % why})
        return out
    res = run_worker([blender_binary()] + BLENDER_ARGS + ["-P", os.path.join(HERE, "bench_peers.py"), "--",
                      "quadriflow", prefix + "_o3d.open3d.npz", prefix + "_o3dqf", "--target",
                      str(target)], prefix + "_o3dqf", timeout, log)
    mesh, info = _peer_result(res, "quadriflow", prefix + "_o3dqf.quadriflow.npz")
    if info.get("ok"):  # the pipeline's time and memory: Poisson, then QuadriFlow
        info = dict(info, quadriflow_s=info["seconds"],
                    seconds=info["seconds"] + out["poisson"][1]["seconds"],
                    peak_mib=max(info["peak_mib"], out["poisson"][1]["peak_mib"]))
    out["poisson+quadriflow"] = (mesh, info)
    return out


def _peer_result(res, step, npz):
    info = res.get(step)
    if info is None:
        why = res.get("_status") or "no result"
        return None, {"ok": False, "error": why + (": " + res["_tail"] if res.get("_tail") else "")}
    if not info.get("ok") or not os.path.exists(npz):
        return None, info
    return load_mesh(npz), info


def measure(scanquad, mesh, points, cloud, diag, log):
    """Topology (scanquad.check_mesh for quad meshes, the numpy checker for others; both are
    run on quad meshes and must agree), self-intersections and distances."""
    verts, corners, sizes = mesh
    row = bench_metrics.mesh_topology(scanquad, verts, corners, sizes, log)
    row["self_intersections"] = bench_metrics.self_intersections(verts, corners, sizes)
    tree = bench_metrics.bvh(verts, corners, sizes)
    d = bench_metrics.nearest_distances(tree, points, limit=DISTANCE_SAMPLES, seed=1)
    row["mean_pct"], row["max_pct"] = bench_metrics.summary(d, diag)
    row["gt_mean_pct"] = row["gt_max_pct"] = None
    if cloud["gt_kind"] == "mesh":
        surface = bench_metrics.sample_polygons(verts, corners, sizes, GT_SAMPLES, seed=2)
        gt = cloud["_gt_tree"]
        row["gt_mean_pct"], row["gt_max_pct"] = bench_metrics.summary(
            bench_metrics.nearest_distances(gt, surface), diag)
    elif cloud["gt_kind"] == "analytic":
        surface = bench_metrics.sample_polygons(verts, corners, sizes, GT_SAMPLES, seed=2)
        row["gt_mean_pct"], row["gt_max_pct"] = bench_metrics.summary(
            bench_data.analytic_distance(cloud["gt"], surface), diag)
    return row


def compare(args, log):
    scanquad = import_scanquad()
    work = os.path.join(args.cache, "work")
    os.makedirs(work, exist_ok=True)
    clouds = bench_data.cloud_set(REPO, args.cache, "quick" if args.quick else "full", log)
    if args.only:
        clouds = [c for c in clouds if any(o.lower() in c["name"].lower() for o in args.only)]
    earlier = {}
    if args.peers_from:
        with open(args.peers_from) as f:
            for r in json.load(f)["rows"]:
                if r["method"] in METHODS[2:]:
                    earlier[(r["cloud"], r["points"], r["target"], r["method"])] = r
    rows = []
    for cloud in clouds:
        points = cloud["points"]
        n = len(points)
        diag = bench_data.bbox_diagonal(points)
        target = target_for(n, args.target_faces)
        log("%s: %s points, target %d faces" % (cloud["name"], format(n, ","), target))
        if cloud["gt_kind"] == "mesh":
            v, f = cloud["gt"]
            cloud["_gt_tree"] = bench_metrics.bvh(v, f.ravel(), np.full(len(f), 3))
        results = {}
        for method, opts in (("scanquad", {}), ("scanquad quality", dict(scanquad.PRESETS["quality"]))):
            try:
                results[method] = run_scanquad(scanquad, points, target, opts)
            except Exception as exc:  # recorded like a peer's failure
                results[method] = (None, {"ok": False, "error": "%s: %s" % (type(exc).__name__, exc)})
        kept = [earlier.get((cloud["name"], n, target, m)) for m in METHODS[2:]]
        if cloud["peers"] and not args.scanquad_only and all(kept):
            log("  peers: the rows of %s" % args.peers_from)
            for r in kept:
                results[r["method"]] = (None, dict(r, reused=True))
        elif cloud["peers"] and not args.scanquad_only:
            cloud_path = os.path.join(work, "cloud.npy")
            np.save(cloud_path, points)
            results.update(peers(cloud_path, work, target, args.peer_timeout, log))
        else:
            for method in METHODS[2:]:
                results[method] = (None, {"ok": False, "skipped": True,
                                          "error": "not run on %s points (the peers would take too "
                                                   "long)" % format(n, ",") if not cloud["peers"]
                                          else "not run (--scanquad-only)"})
        for method in METHODS:
            mesh, info = results[method]
            row = {"cloud": cloud["name"], "points": n, "target": target, "method": method,
                   "note": cloud["note"]}
            row.update({k: v for k, v in info.items() if k != "calibration_runs"})
            if info.get("reused"):  # measured in the earlier run
                rows.append(row)
                log("  " + one_line(row))
                continue
            if mesh is not None:
                try:
                    row.update(measure(scanquad, mesh, points, cloud, diag, log))
                except Exception as exc:
                    row.update(ok=False, error="measuring failed: %s: %s" % (type(exc).__name__, exc))
            row["ok"] = mesh is not None and row.get("ok", True) is not False
            rows.append(row)
            log("  " + one_line(row))
        cloud.pop("_gt_tree", None)
    floor = native_benchmark(args, sorted({r["points"] for r in rows if r["points"] >= 100_000}), log)
    return rows, floor


def one_line(r):
    if not r["ok"]:
        return "%-18s %s" % (r["method"], ("skipped: " if r.get("skipped") else "FAILED: ") + str(r.get("error")))
    return ("%-18s %6d faces %7.2f s %7.1f MiB closed %s manifold %s quads %3.0f%% val4 %3.0f%% "
            "comp %d genus %s selfx %d dist %.3f/%.3f%% gt %s" % (
                r["method"], r["faces"], r["seconds"], r["peak_mib"], yn(r["closed"]),
                yn(r["manifold"]), 100 * r["quad_share"], 100 * r["valence4_share"],
                r["components"], r["genus"], r["self_intersections"], r["mean_pct"], r["max_pct"],
                "-" if r["gt_mean_pct"] is None else "%.3f/%.3f%%" % (r["gt_mean_pct"], r["gt_max_pct"])))


def yn(b):
    return "yes" if b else "no"


# --------------------------------------------------------------------------- native floor

def native_binary(args):
    return os.path.join(args.build_dir, "scanquad_benchmark")


NATIVE_BUILD = ("cmake -S {repo} -B {build} -DCMAKE_BUILD_TYPE=Release -DPYBIND11_FINDPYTHON=ON "
                "-DPython_EXECUTABLE=/usr/bin/python3 -DSCANQUAD_MODULE_DIR={build}/python/scanquad "
                "&& cmake --build {build} -j2 --target scanquad_benchmark")


def native_benchmark(args, sizes, log):
    """Rows of native/bench/benchmark.cpp's table for the given point counts (its own bumpy
    ellipsoid cloud, single thread floor), or [] with a message when it is not built."""
    exe = native_binary(args)
    if args.build_native:
        cmd = NATIVE_BUILD.format(repo=REPO, build=args.build_dir)
        log("building the native benchmark: " + cmd)
        subprocess.run(cmd, shell=True, check=False, stdout=subprocess.DEVNULL)
    if not sizes:
        return []
    if not os.path.exists(exe):
        log("native benchmark not built (%s); build it with: %s" % (
            exe, NATIVE_BUILD.format(repo=REPO, build=args.build_dir)))
        return []
    log("native benchmark: %s %s" % (exe, " ".join(map(str, sizes))))
    proc = subprocess.run([exe] + [str(s) for s in sizes], stdout=subprocess.PIPE, text=True)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("|")]
    header = [h.strip() for h in lines[0].strip("|").split("|")]
    rows = []
    for ln in lines[2:]:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        row = {h: float(c) for h, c in zip(header, cells)}
        # The program prints one- and two-thread totals; the scale figures are the two-thread ones.
        aliases = {"total s": "total s (2 threads)", "total/floor": "2 threads / floor",
                   "peak/input": "peak / input"}
        for short, full in aliases.items():
            if short not in row and full in row:
                row[short] = row[full]
        rows.append(row)
    for ln in lines:
        log("  " + ln)
    return rows


# ------------------------------------------------------------------------------- scale mode

SCALE_SIZES = (100_000, 300_000, 1_000_000, 1_400_000, 3_000_000, 10_000_000, 30_000_000,
               100_000_000)

API_100M = r"""
import resource, sys, time, numpy as np
sys.path.insert(0, %(addon)r)
import scanquad
n = %(n)d
rng = np.random.default_rng(12345)
pts = np.empty((n, 3), dtype=np.float32)
for s in range(0, n, 5_000_000):  # the native benchmark's bumpy ellipsoid, made in float32 chunks
    m = min(5_000_000, n - s)
    g = rng.standard_normal((m, 3))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    bump = 1.0 + 0.15 * np.sin(5 * g[:, 0]) * np.sin(4 * g[:, 1]) * np.sin(3 * g[:, 2])
    pts[s:s + m] = (g * bump[:, None] * (1.6, 1.0, 0.8) + 0.003 * rng.standard_normal((m, 3)))
del g
def kib(field):
    for line in open("/proc/self/status"):
        if line.startswith(field + ":"):
            return int(line.split()[1])
open("/proc/self/clear_refs", "w").write("5")
before = kib("VmRSS")
t = time.perf_counter()
mesh = scanquad.quad_mesh(pts)
seconds = time.perf_counter() - t
peak = kib("VmHWM")
print("RESULT", n, len(mesh.quads), seconds, before / 1024, peak / 1024, pts.nbytes / 2**20,
      mesh.report["seconds"].get("total"), mesh.report.get("leaves"))
"""


def scale(args, log):
    out = {"machine": machine()}
    sizes = list(SCALE_SIZES) if not args.quick else [100_000, 1_000_000, 1_400_000]
    out["native"] = native_benchmark(args, sizes, log)
    n = 100_000_000 if not args.quick else 2_000_000
    log("python API, %s float32 points, default options ..." % format(n, ","))
    proc = subprocess.run([PEER_PYTHON, "-c", API_100M % {"addon": os.path.join(REPO, "addon"), "n": n}],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT")]
    if line:
        f = line[0].split()[1:]
        out["api"] = dict(points=int(f[0]), faces=int(f[1]), seconds=float(f[2]),
                          rss_before_mib=float(f[3]), peak_mib=float(f[4]), input_mib=float(f[5]),
                          native_s=float(f[6]), leaves=int(f[7]))
        log("  %(points)d points -> %(faces)d quads in %(seconds).1f s; peak RSS %(peak_mib).0f MiB "
            "(input %(input_mib).0f MiB, RSS before the call %(rss_before_mib).0f MiB)" % out["api"])
    else:
        out["api"] = {"error": proc.stdout[-2000:]}
        log("  FAILED: " + proc.stdout[-500:])
    out["headless"] = headless(args, log)
    return out


def headless(args, log, repeats=3):
    """Median wall time of quadmesh.py on a 1.4M-point binary PLY minus Blender's start-up."""
    script = os.path.join(HERE, "quadmesh.py")
    if not os.path.exists(script):
        log("headless: %s not there yet; skipped" % script)
        return {"error": "blender_scripts/quadmesh.py missing"}
    models = bench_data.cgal_models(args.cache, ("armadillo",))
    ply = os.path.join(args.cache, "armadillo_1.4M.ply")
    if not os.path.exists(ply):
        if "armadillo" in models:
            pts = bench_data.sample_triangles(*bench_data.read_off(models["armadillo"]), 1_400_000, 30)
        else:
            pts = bench_data.hemisphere_sphere(1_400_000, 1)
        bench_data.write_ply_points(ply, pts)
    obj = os.path.join(args.cache, "work", "headless_out.obj")
    os.makedirs(os.path.dirname(obj), exist_ok=True)
    blender = blender_binary()
    base_cmd = [blender, "-b", "--factory-startup", "--python-expr", "pass"]
    # the paper's density and method, as measured since the start (the script's own defaults are
    # the operator's: the quality preset and 5000 faces)
    run_cmd = [blender, "-b", "--factory-startup", "-P", script, "--", ply, obj, "--preset", "raw",
               "--leaf-size", "100"]

    def wall(cmd):
        t = time.perf_counter()
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        return time.perf_counter() - t, proc

    base, full, last = [], [], None
    for _ in range(repeats):
        base.append(wall(base_cmd)[0])
        seconds, last = wall(run_cmd)
        full.append(seconds)
    result = {"startup_s": float(np.median(base)), "script_s": float(np.median(full)),
              "repeats": repeats, "command": " ".join(shlex.quote(c) for c in run_cmd),
              "exit": last.returncode,
              "line": next((ln for ln in last.stdout.splitlines() if "quads" in ln), "")}
    result["beyond_startup_s"] = result["script_s"] - result["startup_s"]
    log("headless: %.2f s with the script, %.2f s Blender start-up alone: %.2f s beyond (median of %d)"
        % (result["script_s"], result["startup_s"], result["beyond_startup_s"], repeats))
    log("  " + result["line"])
    return result


def machine():
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    try:
        with open("/proc/meminfo") as f:
            mem = int(f.readline().split()[1]) / 2 ** 20
    except OSError:
        mem = 0
    try:
        import bpy

        blender = bpy.app.version_string
    except ImportError:
        blender = "-"
    return {"cpu": cpu, "cores": os.cpu_count(), "ram_gib": round(mem, 1), "blender": blender,
            "load": os.getloadavg()[0] if hasattr(os, "getloadavg") else None}


# -------------------------------------------------------------------------------- reporting

def fmt(v, spec="%.3f"):
    return "-" if v is None else spec % v


def compare_table(rows):
    head = ("| cloud | points | method | faces | s | peak MiB | closed | manifold | quads | valence 4 "
            "| comp. | genus | self-x | mean d | max d | GT mean | GT max |\n"
            "|---|---:|---|---:|---:|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    lines = []
    for r in rows:
        pts = format(r["points"], ",")
        if not r["ok"]:
            what = ("skipped: " if r.get("skipped") else "**failed**: ") + str(r.get("error", "")).replace("|", "/").replace("\n", " ")[:160]
            lines.append("| %s | %s | %s | %s |%s" % (r["cloud"], pts, r["method"], what, " |" * 13))
            continue
        lines.append("| %s | %s | %s | %s | %.2f | %.0f | %s | %s | %.0f%% | %.0f%% | %d | %s | %d | %s | %s | %s | %s |" % (
            r["cloud"], pts, r["method"], format(r["faces"], ","), r["seconds"], r["peak_mib"],
            yn(r["closed"]), yn(r["manifold"]), 100 * r["quad_share"], 100 * r["valence4_share"],
            r["components"], "-" if r["genus"] is None else r["genus"], r["self_intersections"],
            fmt(r["mean_pct"]), fmt(r["max_pct"]), fmt(r["gt_mean_pct"]), fmt(r["gt_max_pct"])))
    return head + "\n".join(lines) + "\n"


def native_table(rows):
    if not rows:
        return "(the native benchmark was not built)\n"
    head = ("| points | leaves | faces | total s | floor s | total/floor | peak MiB | input MiB | "
            "peak/input | ns per point |\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    return head + "\n".join(
        "| %s | %s | %s | %.3f | %.3f | %.2f | %.0f | %.0f | %.2f | %.0f |" % (
            format(int(r["points"]), ","), format(int(r["leaves"]), ","), format(int(r["faces"]), ","),
            r["total s"], r["floor s"], r["total/floor"], r["peak MiB"], r["input MiB"],
            r["peak/input"], 1e9 * r["total s"] / r["points"]) for r in rows) + "\n"


def replace_section(path, heading, body):
    """Rewrite `## heading` (up to the next `## `) of a Markdown file, keeping everything else."""
    text = open(path).read() if os.path.exists(path) else "# Benchmarks\n"
    marker = "## " + heading
    start = text.find("\n" + marker + "\n")
    block = marker + "\n\n" + body.strip() + "\n"
    if start < 0:
        text = text.rstrip() + "\n\n" + block
    else:
        nxt = text.find("\n## ", start + len(marker) + 2)
        text = text[:start + 1] + block + ("\n" + text[nxt + 1:] if nxt >= 0 else "")
    with open(path, "w") as f:
        f.write(text)


def command_line(argv):
    return "blender -b --factory-startup --python-exit-code 1 -P blender_scripts/benchmark.py -- " + \
        " ".join(shlex.quote(a) for a in argv)


def compare_doc(rows, floor, argv, elapsed):
    mc = machine()
    qf_scaled = "Blender's QuadriFlow refuses meshes with any edge shorter than 1e-4 units"
    reused = any(r.get("reused") for r in rows)
    body = """Made by `%s` (%.0f s in all) on %s, %d cores (shared with other jobs: load %.1f
when the run ended), %.0f GiB, Blender %s. Figures are of one run%s.

Every method gets the same target face count, n/20 clamped to 1,000...20,000 (the `target`
below); the peers get it as their own parameter. Methods:

- **scanquad**: `scanquad.quad_mesh(points, target_faces=target)`; **scanquad quality**: the same
  with `scanquad.PRESETS["quality"]`. In the benchmark's Blender process.
- **volume**: Geometry Nodes *Points to Volume* (voxel amount, point radius = max(voxel,
  2 x the 99th-percentile nearest-neighbour distance) so the shell is closed) then *Volume to
  Mesh* (grid). The voxel size comes from the target: an area estimate from the sample spacing
  (A = 4 n d^2) gives the first guess, and up to three untimed calibration runs rescale it by
  sqrt(faces/target); the timed run is the last. The splatted points make a shell: an outer and
  an inner sheet (2 components), both counted in the faces.
- **volume+quadriflow**: that mesh through `bpy.ops.object.quadriflow_remesh(target_faces=target)`.
- **poisson**: Open3D %s screened Poisson in `/usr/bin/python3`: `estimate_normals()`,
  `orient_normals_consistent_tangent_plane(100)` (k = 30 above 50k points),
  `create_from_point_cloud_poisson(depth)` with the smallest depth giving 4 x target triangles.
  Triangles, so quads 0%%. Run with `OMP_WAIT_POLICY=PASSIVE`: on this shared 2-core machine
  OpenMP's spin-waiting made Poisson up to 10x slower.
- **poisson+quadriflow**: that mesh through QuadriFlow; seconds and memory are Poisson's plus
  QuadriFlow's (peak: the larger).

%s (as "needs to be manifold"), which marching-cubes output of a unit-sized object always has;
QuadriFlow runs on a copy scaled to a 100-unit diagonal and the result is scaled back.

Columns: **s** the meshing call only (not start-up, I/O, parameter search); **peak MiB** the peak
resident memory during the call minus the resident memory before it, of the process doing the
work (Linux VmHWM reset through `/proc/self/clear_refs`; Blender or Python itself not counted);
**closed** every edge in two faces, once in each direction; **manifold** edge- and vertex-manifold;
topology by `scanquad.check_mesh` for all-quad meshes (cross-checked by the benchmark's numpy
polygon checker) and by that checker for the others; **quads** share of 4-sided faces;
**valence 4** share of vertices with 4 edges; **comp.**/**genus** from V - E + F per component
(closed manifold meshes only); **self-x** pairs of faces that intersect and share no vertex
(`scanquad.self_intersections`, exact tests); **mean d / max d** distance from the samples to the
surface (`BVHTree.find_nearest`, at most %s random samples); **GT mean / GT max** distance from
%s points sampled on the output surface (plus its vertices) to the surface the cloud was made
from (the CGAL mesh, or the exact sphere/square). Distances in %% of the cloud's bounding-box
diagonal.

%s
Time against points (log-log; the floor is native/bench/benchmark.cpp's single-thread
nth_element median split of the same number of points, its own cloud, measured in the same run):

![time](bench_time.png)

Distance to the samples and to the ground truth, and valence-4 share, per method:

![error](bench_error.png)

![valence](bench_valence.png)

The native floor in this run:

%s""" % (command_line(argv), elapsed, mc["cpu"], mc["cores"], mc["load"] or 0, mc["ram_gib"],
         mc["blender"],
         "; the peers' rows (volume, QuadriFlow, Poisson) are those of an earlier run of the same clouds\n"
         "and targets on the same machine, read from `--peers-from` (their code did not change; their\n"
         "seconds were measured at another load)" if reused else "",
         open3d_version(), qf_scaled, format(DISTANCE_SAMPLES, ","),
         format(GT_SAMPLES, ","), compare_table(rows), native_table(floor))
    return body


def open3d_version():
    try:
        out = subprocess.run([PEER_PYTHON, "-c", "import open3d; print(open3d.__version__)"],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, timeout=120)
        return out.stdout.strip() or "(missing)"
    except (OSError, subprocess.SubprocessError):
        return "(missing)"


def scale_doc(res, argv, elapsed):
    mc = res["machine"]
    native = res["native"]
    api, hl = res.get("api", {}), res.get("headless", {})
    lines = ["Made by `%s` (%.0f s in all) on %s, %d cores (shared with other jobs: load %.1f "
             "when the run ended), %.0f GiB." % (command_line(argv), elapsed, mc["cpu"], mc["cores"],
                                                 mc["load"] or 0, mc["ram_gib"]), ""]
    lines += ["Native pipeline (`build-bench/scanquad_benchmark`, native/bench/benchmark.cpp: a bumpy "
              "ellipsoid with 0.1% noise, float64 in, leaf_size 100) against its single-thread floor, "
              "a bare nth_element median split of the same points to the same leaf count, in the "
              "same run:", "", native_table(native)]
    for n in (1_400_000, 10_000_000):
        r = next((r for r in native if int(r["points"]) == n), None)
        if r:
            lines.append("- %s points: whole pipeline %.3f s, floor %.3f s: **%.2fx the floor** "
                         "(goal: at most 1.5x)." % (format(n, ","), r["total s"], r["floor s"], r["total/floor"]))
    if api.get("points"):
        lines.append("- %s points, float32 in, through the Python API (`scanquad.quad_mesh(points)`, "
                     "default options, in /usr/bin/python3): %s quads in %.1f s (%.0f ns per point); "
                     "**peak resident memory %.0f MiB** (%.2f GiB), of which the float32 input "
                     "is %.0f MiB and the process held %.0f MiB before the call."
                     % (format(api["points"], ","), format(api["faces"], ","), api["seconds"],
                        1e9 * api["seconds"] / api["points"], api["peak_mib"], api["peak_mib"] / 1024,
                        api["input_mib"], api["rss_before_mib"]))
    elif api:
        lines.append("- The 100M-point API run failed: `%s`" % api.get("error", "")[-300:].replace("\n", " "))
    if hl.get("script_s"):
        lines.append("- Headless, file to file: `%s` takes %.2f s, Blender's own start-up "
                     "(`blender -b --factory-startup --python-expr pass`) %.2f s: **%.2f s beyond "
                     "start-up** (median of %d each; goal: at most 2 s). Its line: `%s`"
                     % (hl["command"].replace(REPO + "/", "").replace(os.path.expanduser("~"), "~"),
                        hl["script_s"], hl["startup_s"], hl["beyond_startup_s"], hl["repeats"], hl["line"]))
    elif hl:
        lines.append("- Headless timing: not measured (%s)." % hl.get("error"))
    lines += ["", "Time per point from 100k to 100M points (pipeline and floor):", "",
              "![time per point](bench_scale.png)", ""]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------ plots

def plots(rows, floor, docs, log):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log("matplotlib missing: no plots (install it with: apt-get install python3-matplotlib)")
        return
    colors = dict(zip(METHODS, ("C0", "C9", "C1", "C3", "C2", "C4")))
    ok = [r for r in rows if r["ok"]]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for m in METHODS:
        pts = sorted((r["points"], r["seconds"]) for r in ok if r["method"] == m)
        if pts:
            ax.plot(*zip(*pts), "o", color=colors[m], label=m, alpha=0.8)
    if floor:
        ax.plot([r["points"] for r in floor], [r["floor s"] for r in floor], "k--", label="floor (nth_element, 1 thread)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("points")
    ax.set_ylabel("seconds")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Meshing time against points")
    fig.tight_layout()
    fig.savefig(os.path.join(docs, "bench_time.png"), dpi=110)
    plt.close(fig)

    clouds = list(dict.fromkeys(r["cloud"] for r in rows))
    width = 0.8 / len(METHODS)
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    for ax, key, title in ((axes[0], "mean_pct", "mean distance samples -> surface (% diagonal)"),
                           (axes[1], "gt_mean_pct", "mean distance surface -> ground truth (% diagonal)")):
        for i, m in enumerate(METHODS):
            vals = [next((r[key] for r in ok if r["cloud"] == c and r["method"] == m and r.get(key) is not None), np.nan)
                    for c in clouds]
            ax.bar(np.arange(len(clouds)) + (i - len(METHODS) / 2 + 0.5) * width, vals, width,
                   color=colors[m], label=m)
        ax.set_yscale("log")
        ax.set_title(title, fontsize=10)
        ax.grid(True, axis="y", which="both", alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3)
    axes[1].set_xticks(np.arange(len(clouds)))
    axes[1].set_xticklabels(clouds, rotation=30, ha="right", fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(docs, "bench_error.png"), dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(10, 4))
    for i, m in enumerate(METHODS):
        vals = [next((100 * r["valence4_share"] for r in ok if r["cloud"] == c and r["method"] == m), np.nan)
                for c in clouds]
        ax.bar(np.arange(len(clouds)) + (i - len(METHODS) / 2 + 0.5) * width, vals, width,
               color=colors[m], label=m)
    ax.set_ylabel("vertices of valence 4 (%)")
    ax.set_xticks(np.arange(len(clouds)))
    ax.set_xticklabels(clouds, rotation=30, ha="right", fontsize=8)
    ax.set_ylim(0, 100)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(os.path.join(docs, "bench_valence.png"), dpi=110)
    plt.close(fig)
    log("wrote %s/bench_time.png, bench_error.png, bench_valence.png" % docs)


def scale_plot(res, docs, log):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        log("matplotlib missing: no plot (install it with: apt-get install python3-matplotlib)")
        return
    native = res["native"]
    if not native:
        return
    n = np.array([r["points"] for r in native])
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(n, [1e9 * r["total s"] / r["points"] for r in native], "o-", label="native pipeline (total)")
    ax.plot(n, [1e9 * r["floor s"] / r["points"] for r in native], "k--", label="floor (nth_element, 1 thread)")
    for stage, style in (("kdtree s", ":"), ("interconnect s", "-.")):
        ax.plot(n, [1e9 * r[stage] / r["points"] for r in native], style, label=stage.replace(" s", ""))
    api = res.get("api", {})
    if api.get("points"):
        ax.plot([api["points"]], [1e9 * api["seconds"] / api["points"]], "s", color="C3",
                label="Python API, float32 in")
    ax.set_xscale("log")
    ax.set_xlabel("points")
    ax.set_ylabel("ns per point")
    ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Time per point")
    fig.tight_layout()
    fig.savefig(os.path.join(docs, "bench_scale.png"), dpi=110)
    plt.close(fig)
    log("wrote %s/bench_scale.png" % docs)


# ------------------------------------------------------------------------------------- main

def parse(argv):
    p = argparse.ArgumentParser(prog="blender -b --factory-startup --python-exit-code 1 -P "
                                "blender_scripts/benchmark.py --", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="a few small clouds (development)")
    p.add_argument("--scale", action="store_true", help="speed and scale figures instead")
    p.add_argument("--doc", action="store_true", help="rewrite this mode's section of docs/benchmarks.md and its plots")
    p.add_argument("--only", nargs="*", help="clouds whose name contains one of these words")
    p.add_argument("--target-faces", type=int, help="one target for every cloud (default n/20, 1k-20k)")
    p.add_argument("--peer-timeout", type=int, default=300, help="seconds per peer process (default 300)")
    p.add_argument("--scanquad-only", action="store_true", help="leave out the peers")
    p.add_argument("--cache", default=os.path.join(REPO, "build-bench", "bench-cache"),
                   help="downloaded models and work files (default build-bench/bench-cache)")
    p.add_argument("--build-dir", default=os.path.join(REPO, "build-bench"),
                   help="where scanquad_benchmark is built (default build-bench)")
    p.add_argument("--build-native", action="store_true", help="(re)build scanquad_benchmark first")
    p.add_argument("--json", help="also write the raw results here")
    p.add_argument("--peers-from", metavar="JSON",
                   help="take the peers' rows from an earlier --json run, for the clouds and targets it "
                        "holds (their code does not change with ours); ScanQuad is measured again")
    return p.parse_args(argv)


def main(argv):
    args = parse(argv)
    os.makedirs(args.cache, exist_ok=True)
    start = time.perf_counter()

    def log(msg):
        print(msg, flush=True)

    docs = os.path.join(REPO, "docs")
    if args.scale:
        res = scale(args, log)
        print()
        print(scale_doc(res, argv, time.perf_counter() - start))
        if args.doc:
            os.makedirs(docs, exist_ok=True)
            scale_plot(res, docs, log)
            replace_section(os.path.join(docs, "benchmarks.md"), "Speed and scale",
                            scale_doc(res, argv, time.perf_counter() - start))
        data = res
    else:
        rows, floor = compare(args, log)
        print()
        print(compare_table(rows))
        if args.doc:
            os.makedirs(docs, exist_ok=True)
            plots(rows, floor, docs, log)
            replace_section(os.path.join(docs, "benchmarks.md"), "Against the alternatives",
                            compare_doc(rows, floor, argv, time.perf_counter() - start))
            log("rewrote the section 'Against the alternatives' of %s/benchmarks.md" % docs)
        data = {"rows": rows, "floor": floor}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(data, f, indent=1, default=str)
    log("benchmark finished in %.0f s" % (time.perf_counter() - start))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []))
