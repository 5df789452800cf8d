"""Fidelity against the peers: does the quad mesh lie on the scanned shape (issue 23)?

Meshes a set of clouds with ScanQuad (the quality preset by default) and with Open3D Poisson +
Blender QuadriFlow at the same target face count, and measures each mesh against the surface the
cloud was sampled from. Run it in Blender (QuadriFlow and the renders need it); it starts
/usr/bin/python3 itself for the Open3D parts (Poisson, and the distances):

    blender -b --factory-startup --python-exit-code 1 -P blender_scripts/bench_fidelity.py -- [options]

    (no options)                  every default cloud at 100k points and bunny00 at 1.4M, quality
                                  preset, 8000 faces, one thread, peers included
    --models bunny00 elephant     only these (CGAL model names, "kitten", "torus"; NAME:POINTS
                                  gives one cloud its own point count)
    --points 100000 1400000       every chosen model at each of these point counts
    --seed 0 1                    the samplings (each a base of the per-model seeds); with several,
                                  each cloud at each, named "<cloud> seed N"
    --target-faces 8000           the target face count of every method
    --preset raw --opt untangle=False --opt fill_size_weight=0.3
                                  ScanQuad's options: a preset, then KEY=VALUE overrides (Python
                                  literals), to A/B an option; --threads N (default 1)
    --markdown FILE  --json FILE  the table also to FILE; every figure to FILE (ScanQuad's meshes
                                  go next to it, in FILE's name + ".meshes/")
    --compare OLD.json            deltas of ScanQuad's figures per cloud against an earlier --json
    --render DIR                  PNGs DIR/<cloud>_<view>.png: ScanQuad | Poisson+QuadriFlow
    --before OLD.json             renders: ScanQuad of OLD.json | ScanQuad now | Poisson+QuadriFlow
    --from-json RUN.json          take ScanQuad's meshes and figures from RUN.json instead of
                                  meshing (with --render/--before: the before/after pictures);
                                  figures of an older version of these measures are made again
    --peer-timeout 600            seconds per peer process; --rerun-peers ignores the cache;
                                  --no-peers leaves them out
    --cache DIR                   default build-bench/fidelity

The clouds: area-uniform samples (bench_data.sample_triangles; the seed is the CRC-32 of
"<model>:<--seed>") of CGAL's closed models, data/meshes/*.off of libcgal-demo's data set (models
with a few boundary loops are repaired by capping them, bench_data.cap_holes, and must then be
closed and manifold; the true genus and components come from that mesh), CGAL's kitten scan
(data/points_3/kitten.xyz, 5,210 points, genus 1: its distances are to the scan's points) and an
analytic torus (radii 1 and 0.35, genus 1).

The peers are cached per cloud (model, points, seed, target) in CACHE/peers/<key>/: their meshes
and figures, and their failures (a timeout is re-tried only with a larger --peer-timeout). Re-running
ScanQuad alone then takes its own seconds plus a few per cloud for the measures.

Figures per mesh, distances in % of the true surface's bounding-box diagonal:
  H        two-sided Hausdorff: the largest of the distances from 200k area-uniform samples of the
           mesh (plus its vertices) to the true surface and from 200k samples of the true surface
           to the mesh (Open3D's RaycastingScene, in /usr/bin/python3)
  mean     the mean of the two one-sided means (both are in the JSON)
  self-x   pairs of faces that intersect and share no vertex: scanquad.self_intersections (exact
           tests, check_mesh's count; bench_metrics.self_intersections is the one place to change)
  genus    closed manifold meshes only (scanquad.check_mesh for quad meshes, the numpy checker of
           bench_metrics otherwise), with the components; valence 4 and quads shares; s the
           meshing call (Poisson + QuadriFlow for the peer: normals, orientation, Poisson, remesh)

The distance worker the main process starts (its job file holds the truth and the meshes):
    /usr/bin/python3 blender_scripts/bench_fidelity.py distances JOB.npz OUT.json
"""

from __future__ import annotations

import argparse
import ast
import inspect
import json
import os
import shlex
import shutil
import subprocess
import sys
import time
import zlib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, ".."))
sys.path.insert(0, HERE)
import bench_data  # noqa: E402
import bench_metrics  # noqa: E402
import bench_peers  # noqa: E402
import benchmark  # noqa: E402

MODELS = ("bunny00", "armadillo", "elephant", "fandisk", "ChineseDragon-10kv", "hand", "knot1",
          "knot2", "cow", "camel", "dino", "homer", "bull", "triceratops", "mannequin-devil", "elk",
          "3torus", "double-torus-example", "kitten", "torus")
DEFAULT_EXTRA = (("bunny00", 1_400_000),)  # with the default set: more points are never worse
KITTEN = "data/points_3/kitten.xyz"
KITTEN_TRUTH = (1, 1)  # genus, components: the kitten's tail joins its body
SAMPLES = 200_000  # per surface and direction
MESH_SEED, TRUTH_SEED_OFFSET = 2, 1
FIGURES_VERSION = 2  # figures of another version (cached peers', --from-json's) are measured again
SELF_X = "scanquad.self_intersections"  # version 1 counted with BVHTree.overlap


# ------------------------------------------------------------------------------------ clouds

def cloud_seed(model, base):
    return zlib.crc32(("%s:%d" % (model, base)).encode())


def cloud_specs(args):
    """[(model, points)] from --models and --points."""
    points = args.points or [100_000]
    if not args.models:
        extra = [] if args.points else list(DEFAULT_EXTRA)
        return [(m, n) for n in points for m in MODELS] + extra
    specs = []
    for item in args.models:
        name, _, count = item.partition(":")
        specs += [(name, int(float(count)))] if count else [(name, n) for n in points]
    return specs


def load_truth(model, cache, log):
    """A closed mesh model as dict(kind="mesh", verts, tris, genus, components, note), or None."""
    paths = bench_data.cgal_models(cache, (model,))
    if not paths:
        return None
    verts, tris = bench_data.read_off(paths[model])
    note = "CGAL %s.off" % model
    topo = bench_metrics.polygon_topology(verts, tris.ravel(), np.full(len(tris), 3))
    if not topo["closed"]:
        verts, tris, loops = bench_data.cap_holes(verts, tris)
        topo = bench_metrics.polygon_topology(verts, tris.ravel(), np.full(len(tris), 3))
        note += ", %d boundary loop%s capped (%s edges)" % (len(loops), "s" * (len(loops) > 1),
                                                             "+".join(map(str, loops)))
    if not (topo["closed"] and topo["manifold"]):
        log("%s: not closed and manifold even after capping its holes; skipped" % model)
        return None
    return dict(kind="mesh", verts=verts, tris=tris, genus=topo["genus"],
                components=topo["components"], note=note)


def make_cloud(model, n, base, args, log):
    """dict(name, model, points, seed, truth=dict(kind, ..., genus, components, diag, samples)):
    sampling `base` (--seed) of the model."""
    seed = cloud_seed(model, base)
    if model == "kitten":
        paths = bench_data.cgal_files(args.cache, [KITTEN])
        if not paths:
            return None
        points = bench_data.read_xyz(paths[KITTEN])
        truth = dict(kind="points", points=points, samples=points, genus=KITTEN_TRUTH[0],
                     components=KITTEN_TRUTH[1], note="CGAL kitten.xyz, a scan: distances to its points")
    elif model == "torus":
        points = bench_data.torus(n, seed)
        big, small = bench_data.TORUS_RADII
        truth = dict(kind="analytic", shape="torus", genus=1, components=1,
                     samples=bench_data.torus(SAMPLES, seed + TRUTH_SEED_OFFSET),
                     bbox=np.array([[-big - small, -big - small, -small], [big + small, big + small, small]]),
                     note="analytic torus, radii %g and %g" % (big, small))
    else:
        truth = load_truth(model, args.cache, log)
        if truth is None:
            return None
        points = bench_data.sample_triangles(truth["verts"], truth["tris"], n, seed)
        truth["samples"] = bench_data.sample_triangles(truth["verts"], truth["tris"], SAMPLES,
                                                       seed + TRUTH_SEED_OFFSET, dtype=np.float64)
    box = truth.pop("bbox", None)
    ref = truth.get("verts", truth["samples"]) if box is None else box
    truth["diag"] = bench_data.bbox_diagonal(ref)
    name = model if n == 100_000 or model == "kitten" else "%s %s" % (model, short(n))
    if len(args.seed) > 1:
        name += " seed %d" % base
    return dict(name=name, model=model, points=points, seed=seed, truth=truth,
                key="%s-%d-seed%d-t%d" % (model, len(points), seed, args.target_faces))


def short(n):
    return "%gM" % (n / 1e6) if n >= 1_000_000 else "%gk" % (n / 1e3)


# --------------------------------------------------------------------------------- measures

def measure(scanquad, meshes, cloud, work, log):
    """Figures of each (verts, corners, sizes) mesh against the cloud's truth: topology and
    self-intersections here, the distances in /usr/bin/python3 (distances_worker)."""
    rows = []
    for verts, corners, sizes in meshes:
        row = bench_metrics.mesh_topology(scanquad, verts, corners, sizes, log)
        row.update(self_intersections=bench_metrics.self_intersections(verts, corners, sizes),
                   self_intersections_by=SELF_X, figures_version=FIGURES_VERSION)
        rows.append(row)
    if not meshes:
        return rows
    truth = cloud["truth"]
    job = os.path.join(work, "distances_%d.npz" % os.getpid())
    arrays = dict(kind=truth["kind"], diag=truth["diag"], samples=truth["samples"], count=len(meshes))
    arrays.update({k: truth[k] for k in ("verts", "tris", "points", "shape") if k in truth})
    for i, (verts, corners, sizes) in enumerate(meshes):
        arrays.update({"verts%d" % i: verts, "corners%d" % i: corners, "sizes%d" % i: sizes})
    np.savez(job, **arrays)
    out = job[:-len(".npz")] + ".json"
    if os.path.exists(out):
        os.remove(out)
    proc = subprocess.run([benchmark.PEER_PYTHON, os.path.abspath(__file__), "distances", job, out],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          env=dict(os.environ, OMP_WAIT_POLICY="PASSIVE"))
    if proc.returncode != 0 or not os.path.exists(out):
        raise RuntimeError("the distance worker failed (%s needs python3-open3d: %s):\n%s"
                           % (benchmark.PEER_PYTHON, bench_peers.OPEN3D_INSTALL, proc.stdout[-2000:]))
    with open(out) as f:
        for row, dist in zip(rows, json.load(f)):
            row.update(dist)
    os.remove(job)
    os.remove(out)
    return rows


def distances_worker(job, out):
    """In /usr/bin/python3: both one-sided distances of every mesh of JOB.npz, in % of its diag."""
    d = np.load(job)
    kind, diag = str(d["kind"]), float(d["diag"])
    if kind == "mesh":
        to_truth = lambda q: bench_metrics.open3d_distances(q, d["verts"], d["tris"])  # noqa: E731
    elif kind == "points":
        to_truth = lambda q: bench_metrics.open3d_distances(q, points=d["points"])  # noqa: E731
    else:
        to_truth = lambda q: bench_data.analytic_distance(str(d["shape"]), q)  # noqa: E731
    results = []
    for i in range(int(d["count"])):
        verts, corners, sizes = d["verts%d" % i], d["corners%d" % i], d["sizes%d" % i]
        surface = bench_metrics.sample_polygons(verts, corners, sizes, SAMPLES, seed=MESH_SEED)
        forward = to_truth(surface)
        backward = bench_metrics.open3d_distances(d["samples"], verts,
                                                  bench_metrics.fan_triangles(corners, sizes))
        f_mean, f_max = bench_metrics.summary(forward, diag)
        b_mean, b_max = bench_metrics.summary(backward, diag)
        results.append(dict(h_pct=max(f_max, b_max), mean_pct=(f_mean + b_mean) / 2,
                            to_truth_mean_pct=f_mean, to_truth_max_pct=f_max,
                            from_truth_mean_pct=b_mean, from_truth_max_pct=b_max,
                            to_truth_p99_pct=100.0 * float(np.percentile(forward, 99)) / diag,
                            from_truth_p99_pct=100.0 * float(np.percentile(backward, 99)) / diag))
    with open(out, "w") as f:
        json.dump(results, f)


# ------------------------------------------------------------------------------------- peers

def peer(scanquad, cloud, args, log):
    """Poisson+QuadriFlow's mesh (or None) and figures for the cloud, from the cache when they
    are there: {"mesh": (verts, corners, sizes) or None, "row": {...}}."""
    folder = os.path.join(args.cache, "peers", cloud["key"])
    meta_path = os.path.join(folder, "result.json")
    prefix = os.path.join(folder, "peer")
    npz = prefix + "_o3dqf.quadriflow.npz"
    meta = None
    if os.path.exists(meta_path) and not args.rerun_peers:
        with open(meta_path) as f:
            meta = json.load(f)
        if meta.get("timed_out") and args.peer_timeout > meta.get("timeout", 0):
            meta = None  # a longer timeout may let it finish
    if meta is None:
        shutil.rmtree(folder, ignore_errors=True)
        os.makedirs(folder)
        cloud_path = os.path.join(folder, "cloud.npy")
        np.save(cloud_path, cloud["points"])
        log("  peers: Poisson then QuadriFlow (at most %d s each) ..." % args.peer_timeout)
        res = benchmark.poisson_quadriflow(cloud_path, prefix, args.target_faces, args.peer_timeout, log)
        os.remove(cloud_path)
        info = res["poisson+quadriflow"][1]
        meta = {"info": info, "poisson": res["poisson"][1], "timeout": args.peer_timeout,
                "timed_out": "timed out" in str(info.get("error", ""))}
        write_json(meta_path, meta)
    else:
        log("  peers: cached in %s" % folder)
    mesh = benchmark.load_mesh(npz) if meta["info"].get("ok") and os.path.exists(npz) else None
    if mesh is not None and meta.get("row", {}).get("figures_version") != FIGURES_VERSION:
        meta["row"] = measured(scanquad, mesh, cloud, args, log)
        write_json(meta_path, meta)
    row = dict(meta.get("row", {}), seconds=meta["info"].get("seconds"),
               poisson_s=meta["poisson"].get("seconds"), quadriflow_s=meta["info"].get("quadriflow_s"),
               cache=folder)
    if mesh is None:
        row.update(ok=False, error=failure(meta, prefix + "_o3d.open3d.npz"))
    row.setdefault("ok", True)
    return {"mesh": mesh, "row": row}


def write_json(path, data):
    with open(path, "w") as f:
        json.dump(data, f, indent=1, default=str)


def failure(meta, poisson_npz):
    """A short reason why the peer has no mesh: which step failed, and how."""
    step = "Poisson" if not meta["poisson"].get("ok") else "QuadriFlow"
    error = str((meta["poisson"] if step == "Poisson" else meta["info"]).get("error", "failed"))
    if "timed out" in error:
        return "%s timed out after %d s" % (step, meta["timeout"])
    if step == "QuadriFlow" and "unchanged" in error and os.path.exists(poisson_npz):
        topo = bench_metrics.polygon_topology(*benchmark.load_mesh(poisson_npz))
        if not topo["manifold"] or not topo["closed"]:
            return "QuadriFlow refused Poisson's mesh (%s, %d piece%s)" % (
                "not manifold" if not topo["manifold"] else "not closed", topo["components"],
                "s" * (topo["components"] > 1))
    return "%s failed: %s" % (step, error.splitlines()[0][:100])


def work_dir(args):
    path = os.path.join(args.cache, "work")
    os.makedirs(path, exist_ok=True)
    return path


# --------------------------------------------------------------------------------------- run

def scanquad_options(scanquad, args):
    options = dict(scanquad.PRESETS[args.preset])
    known = set(inspect.signature(scanquad.quad_mesh).parameters) - {"points", "target_faces", "progress"}
    for item in args.opt or []:
        key, sep, text = item.partition("=")
        if not sep or key not in known:
            raise SystemExit("--opt %r: expected KEY=VALUE with KEY one of %s" % (item, ", ".join(sorted(known))))
        try:
            options[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            options[key] = text
    options.setdefault("threads", args.threads)
    return options


def mesh_dir(json_path):
    return os.path.splitext(json_path)[0] + ".meshes"


def run(scanquad, args, log):
    options = scanquad_options(scanquad, args)
    earlier = load_run(args.from_json) if args.from_json else None
    before = load_run(args.before) if args.before else None
    if args.json:
        os.makedirs(mesh_dir(args.json), exist_ok=True)
    rows = []
    for model, n, base in [(m, n, b) for b in args.seed for m, n in cloud_specs(args)]:
        cloud = make_cloud(model, n, base, args, log)
        if cloud is None:
            continue
        truth = cloud["truth"]
        log("%s: %s points (seed %d), true genus %s, %d component(s); %s"
            % (cloud["name"], format(len(cloud["points"]), ","), cloud["seed"], truth["genus"],
               truth["components"], truth["note"]))
        row = dict(cloud=cloud["name"], model=model, points=len(cloud["points"]), seed=cloud["seed"],
                   target=args.target_faces, key=cloud["key"],
                   truth={k: truth[k] for k in ("kind", "genus", "components", "diag", "note")})
        meshes = {}
        if earlier is not None:
            old = earlier["rows"].get(cloud["key"])
            if old is None:
                log("  not in %s; skipped" % args.from_json)
                continue
            row["scanquad"], meshes["scanquad"] = old["scanquad"], earlier["meshes"](cloud["key"])
            if meshes["scanquad"] is not None and old["scanquad"].get("figures_version") != FIGURES_VERSION:
                timing = {k: old["scanquad"][k] for k in ("seconds", "peak_mib", "native_s") if k in old["scanquad"]}
                row["scanquad"] = dict(measured(scanquad, meshes["scanquad"], cloud, args, log), **timing)
        else:
            row["scanquad"], meshes["scanquad"] = run_scanquad(scanquad, cloud, options, args, log)
        if meshes["scanquad"] is not None and args.json:
            path = os.path.join(mesh_dir(args.json), cloud["key"] + ".npz")
            bench_peers.save_mesh(path, *meshes["scanquad"])
            row["scanquad"]["mesh"] = os.path.relpath(path, os.path.dirname(os.path.abspath(args.json)))
        if not args.no_peers:
            p = peer(scanquad, cloud, args, log)
            row["peer"], meshes["peer"] = p["row"], p["mesh"]
        log("  " + one_line("ScanQuad", row["scanquad"], truth))
        if "peer" in row:
            log("  " + one_line("Poisson+QF", row["peer"], truth))
        if args.render:
            import bench_render

            panels = []
            if before is not None and cloud["key"] in before["rows"]:
                panels.append(("ScanQuad, before", before["meshes"](cloud["key"])))
            panels.append(("ScanQuad" + (", after" if before is not None else ""), meshes["scanquad"]))
            if "peer" in row:
                panels.append(("Poisson+QuadriFlow" if meshes["peer"] is not None else
                               "Poisson+QuadriFlow:\n" + row["peer"]["error"], meshes["peer"]))
            row["renders"] = bench_render.render_cloud(cloud, panels, args.render, log)
        rows.append(row)
    return rows, options


def run_scanquad(scanquad, cloud, options, args, log):
    try:
        mesh, info = benchmark.run_scanquad(scanquad, cloud["points"], args.target_faces, options)
    except Exception as exc:  # a failure is a result
        return {"ok": False, "error": "%s: %s" % (type(exc).__name__, exc)}, None
    row = measured(scanquad, mesh, cloud, args, log)
    row.update(info)
    return row, mesh


def measured(scanquad, mesh, cloud, args, log):
    """measure() of one mesh, with ok=True; a failure is recorded (ok=False, error), not raised."""
    try:
        return dict(measure(scanquad, [mesh], cloud, work_dir(args), log)[0], ok=True)
    except Exception as exc:
        log("  measuring failed: %s: %s" % (type(exc).__name__, exc))
        return {"ok": False, "error": "measuring failed: %s: %s" % (type(exc).__name__, str(exc)[:300])}


def load_run(path):
    """{"rows": {key: row}, "meshes": key -> mesh or None, ...} of an earlier --json."""
    with open(path) as f:
        data = json.load(f)
    rows = {r["key"]: r for r in data["rows"]}
    base = os.path.dirname(os.path.abspath(path))

    def meshes(key):
        rel = rows.get(key, {}).get("scanquad", {}).get("mesh")
        return benchmark.load_mesh(os.path.join(base, rel)) if rel and os.path.exists(os.path.join(base, rel)) else None
    return dict(data, rows=rows, meshes=meshes)


# ---------------------------------------------------------------------------------- reporting

def topology_text(row):
    """"2" (genus), "0, 3 pieces" (genus and components), or why there is no genus."""
    if not row.get("closed") or not row.get("manifold"):
        return "open" if not row.get("closed") else "not manifold"
    return str(row["genus"]) + ("" if row["components"] == 1 else ", %d pieces" % row["components"])


def genus_text(row, truth, with_truth):
    found, true = topology_text(row), topology_text(dict(truth, closed=True, manifold=True))
    if found in ("open", "not manifold"):
        return "**%s**" % found
    wrong = found != true
    text = "%s (%s)" % (found, ("true " if wrong else "") + true) if with_truth or wrong else found
    return "**%s**" % text if wrong else text


def cells(r, truth, with_truth, valence):
    if r is None:
        return ["-"] * (6 if valence else 5)
    if not r.get("ok"):
        why = str(r.get("error") or "failed").replace("|", "/").replace("\n", " ")
        return ["(%s)" % why[:120]] + [""] * (5 if valence else 4)
    out = ["%.2f" % r["h_pct"], "%.3f" % r["mean_pct"], str(r["self_intersections"]),
           genus_text(r, truth, with_truth), "%.1f" % r["seconds"]]
    return out + (["%.1f%%" % (100 * r["valence4_share"])] if valence else [])


def table(rows):
    head = ("| cloud | points | ScanQuad H | mean | self-x | genus (true) | s | valence 4 "
            "| Poisson+QuadriFlow H | mean | self-x | genus | s |\n"
            "|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---|---:|\n")
    lines = ["| %s | %s | %s | %s |" % (r["cloud"], format(r["points"], ","),
                                         " | ".join(cells(r["scanquad"], r["truth"], True, True)),
                                         " | ".join(cells(r.get("peer"), r["truth"], False, False)))
             for r in rows]
    return head + "\n".join(lines) + "\n"


def one_line(label, r, truth):
    if not r.get("ok"):
        return "%-10s %s" % (label, r.get("error"))
    return ("%-10s H %.2f%% mean %.3f%% (to/from the truth %.3f/%.3f) self-x %d genus %s comp %d "
            "(true %s/%d) quads %.0f%% val4 %.1f%% faces %d %.1f s" % (
                label, r["h_pct"], r["mean_pct"], r["to_truth_mean_pct"], r["from_truth_mean_pct"],
                r["self_intersections"], r["genus"], r["components"], truth["genus"],
                truth["components"], 100 * r["quad_share"], 100 * r["valence4_share"], r["faces"],
                r["seconds"]))


BAR_H_PCT, BAR_MEAN_PCT = 2.0, 0.06  # issue 23: at or better than Poisson+QuadriFlow

LEGEND = """H: two-sided Hausdorff distance to the true surface, mean: the mean of the two one-sided
mean distances, both in %% of the true surface's bounding-box diagonal (%s area-uniform samples of
each surface, the mesh's vertices added to its own; the kitten's true surface is its 5,210 scan
points). self-x: pairs of faces that intersect and share no vertex (%s). genus: of the closed
manifold mesh (pieces: components), bold when it is not the true one. s: the meshing call
(ScanQuad, %s; the peer: Open3D normals, orientation and Poisson, then QuadriFlow)."""


def markdown(rows, options, args, argv):
    by = sorted({r[m].get("self_intersections_by") for r in rows for m in ("scanquad", "peer")
                 if r.get(m, {}).get("ok")} - {None})
    what = '`scanquad.PRESETS["%s"]`' % args.preset + "".join(", %s" % o for o in args.opt or [])
    what += ", threads=%s" % options["threads"]
    return ("Made by `%s` at %d target faces, %s.\n\n%s\n%s\n\n%s\n" % (
        command_line(argv), args.target_faces, what, table(rows),
        LEGEND % (format(SAMPLES, ","), " and ".join(by) or "-", what), summary(rows)))


def summary(rows):
    """Against issue 23's bars, per method: the clouds within them and the intersecting pairs in all."""
    parts = []
    for method, label in (("scanquad", "ScanQuad"), ("peer", "Poisson+QuadriFlow")):
        meshed = [r for r in rows if r.get(method, {}).get("ok")]
        if not meshed:
            continue
        tried = sum(1 for r in rows if method in r)
        within = sum(r[method]["h_pct"] <= BAR_H_PCT for r in meshed)
        close = sum(r[method]["mean_pct"] <= BAR_MEAN_PCT for r in meshed)
        genus = sum(topology_text(r[method]) == topology_text(dict(r["truth"], closed=True, manifold=True))
                    for r in meshed)
        pairs = sum(r[method]["self_intersections"] for r in meshed)
        parts.append("%s: of %d clouds (%d meshed), H <= %.1f%% on %d, mean <= %.2f%% on %d, the true "
                     "genus on %d; self-intersecting pairs in all: %s" % (
                         label, tried, len(meshed), BAR_H_PCT, within, BAR_MEAN_PCT, close, genus,
                         format(pairs, ",")))
    return "Within the bars of issue 23: " + ". ".join(parts) + "." if parts else ""


def command_line(argv):
    return ("blender -b --factory-startup --python-exit-code 1 -P blender_scripts/bench_fidelity.py --"
            + "".join(" " + shlex.quote(a) for a in argv))


COMPARED = (("h_pct", "H", "%.2f"), ("mean_pct", "mean", "%.3f"), ("self_intersections", "self-x", "%d"),
            ("genus", "genus", None), ("seconds", "s", "%.1f"), ("valence4_share", "valence 4 %", "%.1f"))


def compare(rows, old_path):
    """Markdown table of ScanQuad's figures, OLD -> now (delta), per cloud in both runs."""
    old = load_run(old_path)["rows"]
    head = "| cloud | " + " | ".join(c[1] for c in COMPARED) + " |\n|---|" + "---:|" * len(COMPARED) + "\n"
    lines, notes = [], set()
    for r in rows:
        o, n = old.get(r["key"], {}).get("scanquad"), r["scanquad"]
        if o is None:
            continue
        if not (o.get("ok") and n.get("ok")):
            state = ["ok" if x.get("ok") else "failed" for x in (o, n)]
            lines.append("| %s | %s -> %s |" % (r["cloud"], state[0], state[1]) + " |" * (len(COMPARED) - 1))
            continue
        if o.get("self_intersections_by") != n.get("self_intersections_by"):
            notes.add("self-x was counted by %s before, by %s now" % (o.get("self_intersections_by"),
                                                                       n.get("self_intersections_by")))
        parts = []
        for key, _, spec in COMPARED:
            a, b = o.get(key), n.get(key)
            if key == "genus":
                a, b = topology_text(o), topology_text(n)
            if spec is None or a is None or b is None:
                parts.append("%s -> %s" % (a, b))
                continue
            scale = 100.0 if key == "valence4_share" else 1.0
            parts.append("%s -> %s (%+g)" % (spec % (scale * a), spec % (scale * b),
                                             float(spec % (scale * (b - a)))))
        lines.append("| %s | %s |" % (r["cloud"], " | ".join(parts)))
    return ("ScanQuad against %s:\n\n" % old_path + head + "\n".join(lines) + "\n"
            + "".join("\n(%s)\n" % note for note in sorted(notes)))


# -------------------------------------------------------------------------------------- main

def parse(argv):
    p = argparse.ArgumentParser(prog="blender -b --factory-startup --python-exit-code 1 -P "
                                "blender_scripts/bench_fidelity.py --",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--models", nargs="+", help="models (CGAL names, kitten, torus; NAME:POINTS)")
    p.add_argument("--points", nargs="+", type=lambda s: int(float(s)), help="point counts (default 100000)")
    p.add_argument("--seed", type=int, nargs="+", default=[0], help="samplings: bases of the per-model seeds")
    p.add_argument("--target-faces", type=int, default=8000)
    p.add_argument("--preset", default="quality")
    p.add_argument("--opt", action="append", metavar="KEY=VALUE", help="a quad_mesh option over the preset")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--peer-timeout", type=int, default=600)
    p.add_argument("--rerun-peers", action="store_true")
    p.add_argument("--no-peers", action="store_true")
    p.add_argument("--cache", default=os.path.join(REPO, "build-bench", "fidelity"))
    p.add_argument("--markdown", metavar="FILE")
    p.add_argument("--json", metavar="FILE")
    p.add_argument("--compare", metavar="OLD.json")
    p.add_argument("--render", metavar="DIR")
    p.add_argument("--before", metavar="OLD.json", help="renders: OLD's ScanQuad meshes first")
    p.add_argument("--from-json", metavar="RUN.json", help="ScanQuad's meshes and figures from RUN.json")
    return p.parse_args(argv)


def main(argv):
    if argv[:1] == ["distances"]:  # the worker, in /usr/bin/python3
        distances_worker(*argv[1:3])
        return 0
    args = parse(argv)
    try:
        import scanquad
    except ImportError:
        sys.path.insert(0, os.path.join(REPO, "addon"))
        import scanquad
    start = time.perf_counter()

    def log(msg):
        print(msg, flush=True)

    rows, options = run(scanquad, args, log)
    text = markdown(rows, options, args, argv)
    print("\n" + text)
    if args.markdown:
        with open(args.markdown, "w") as f:
            f.write(text)
    if args.compare:
        print(compare(rows, args.compare))
    if args.json:
        write_json(args.json, {"command": command_line(argv), "preset": args.preset, "options": options,
                               "target": args.target_faces, "machine": benchmark.machine(),
                               "seconds": time.perf_counter() - start, "rows": rows})
    log("bench_fidelity: %d clouds in %.0f s" % (len(rows), time.perf_counter() - start))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]))
