"""Mesh-optimisation benchmark (issue 4): prints figures, runs with /usr/bin/python3, no Blender.

For the bundled bunny scan and real clouds from Debian's libcgal-demo package (kitten, hippo,
armadillo; extracted at run time, never committed), and for raw output, each optimisation option
alone and the "detail" and "quality" presets, it prints: faces, share of valence-4 vertices, share of quads with
a reflex or near-degenerate corner (signed corner sine below sin 10 degrees; reflex: <= 0), the
share of quads facing inward against the true surface (bunny and armadillo, whose CGAL meshes give
true normals), mean
and max distance from the samples to the surface (in thousandths of the cloud's bounding-box
diagonal), and seconds (the run's total, and what the option adds to the raw run).

    PYTHONPATH=addon /usr/bin/python3 blender_scripts/bench_quality.py [--deb PATH] [--markdown]
        [--clouds bunny,kitten,hippo,armadillo] [--repeat N] [--sweep] [--clean N] [--align MODE]

--sweep: instead, the quality and detail presets at half, once and twice each cloud's face count.
--clean N: instead, the quality preset with and without repair_corners and reconnect_bad_quads on
the clean synthetic clouds of topology_clouds.py (N seeds each, at 2000, 3000 and 4000 faces): quads
with a bad corner, how many of them are folded or touch a folded quad (facing against the samples'
own orientation), the folded quads, and the mean distance.
--align MODE: the presets' alignment replaced by MODE (in every table), to compare the modes.

The CGAL clouds come from, in order: --deb, /var/cache/apt/archives/libcgal-demo_*.deb, the
installed package's /usr/share/doc/libcgal-dev/data.tar.gz, or `apt-get download libcgal-demo`
into a temporary folder. Clouds that cannot be found are skipped with a note.
"""

from __future__ import annotations

import argparse
import glob
import io
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
try:
    import scanquad  # PYTHONPATH first: a private build may be there
except ImportError:
    sys.path.insert(0, os.path.join(ROOT, "addon"))
    import scanquad  # noqa: E402
from scanquad import api  # noqa: E402

CGAL_FILES = {
    "kitten": "data/points_3/kitten.xyz",
    "hippo": "data/points_3/hippo1.ply",
    "armadillo": "data/meshes/armadillo.off",
}
# Final face counts per cloud (about one face per 10-20 samples).
FACES = {"bunny": 2000, "kitten": 500, "hippo": 500, "armadillo": 2000}


def read_ply(data: bytes) -> np.ndarray:
    end = data.index(b"end_header") + len(b"end_header")
    end = data.index(b"\n", end) + 1
    header = data[:end].decode("ascii", "replace")
    count = int(re.search(r"element vertex (\d+)", header).group(1))
    props = []
    in_vertex = False
    for line in header.splitlines():
        parts = line.split()
        if parts[:2] == ["element", "vertex"]:
            in_vertex = True
        elif parts[:1] == ["element"]:
            in_vertex = False
        elif in_vertex and parts[:1] == ["property"]:
            props.append((parts[1], parts[2]))
    kinds = {"float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8", "uchar": "u1", "int": "<i4"}
    if "binary_little_endian" in header:
        dtype = np.dtype([(name, kinds[t]) for t, name in props])
        rows = np.frombuffer(data[end:end + dtype.itemsize * count], dtype=dtype)
        return np.stack([rows["x"], rows["y"], rows["z"]], axis=1).astype(np.float64)
    rows = np.loadtxt(io.StringIO(data[end:].decode()), max_rows=count)
    names = [name for _, name in props]
    return rows[:, [names.index("x"), names.index("y"), names.index("z")]]


def read_xyz(data: bytes) -> np.ndarray:
    return np.loadtxt(io.StringIO(data.decode()))[:, :3]


def read_off(data: bytes) -> np.ndarray:
    tokens = data.decode().split()
    assert tokens[0] == "OFF"
    nv = int(tokens[1])
    return np.array(tokens[4:4 + 3 * nv], dtype=np.float64).reshape(nv, 3)


def cgal_data_tar(deb: str | None) -> tarfile.TarFile | None:
    """The libcgal-dev data.tar.gz, from a .deb or the installed package."""
    candidates = [deb] if deb else []
    candidates += sorted(glob.glob("/var/cache/apt/archives/libcgal-demo_*.deb"))
    for path in candidates:
        if path and os.path.exists(path):
            return _data_tar_from_deb(path)
    installed = "/usr/share/doc/libcgal-dev/data.tar.gz"
    if os.path.exists(installed):
        return tarfile.open(installed)
    tmp = tempfile.mkdtemp(prefix="sq-cgal-")
    try:
        subprocess.run(["apt-get", "download", "libcgal-demo"], cwd=tmp, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except (OSError, subprocess.CalledProcessError):
        return None
    debs = glob.glob(os.path.join(tmp, "libcgal-demo_*.deb"))
    return _data_tar_from_deb(debs[0]) if debs else None


def _data_tar_from_deb(path: str) -> tarfile.TarFile | None:
    fs = subprocess.run(["dpkg-deb", "--fsys-tarfile", path], check=True, stdout=subprocess.PIPE).stdout
    with tarfile.open(fileobj=io.BytesIO(fs)) as outer:
        for member in outer.getmembers():
            if member.name.endswith("libcgal-dev/data.tar.gz"):
                return tarfile.open(fileobj=io.BytesIO(outer.extractfile(member).read()))
    return None


# Closed triangle meshes whose vertices are the clouds: their normals tell which quads face inward.
TRUTH_FILES = {"bunny": "data/meshes/bunny00.off", "armadillo": "data/meshes/armadillo.off"}


def read_off_mesh(data: bytes):
    words = data.decode().split()
    nv, nf = int(words[1]), int(words[2])
    v = np.array(words[4:4 + 3 * nv], dtype=np.float64).reshape(nv, 3)
    tris, i = [], 4 + 3 * nv
    for _ in range(nf):
        k = int(words[i])
        f = [int(x) for x in words[i + 1:i + 1 + k]]
        tris += [(f[0], f[j], f[j + 1]) for j in range(1, k - 1)]
        i += 1 + k
    return v, np.array(tris)


def truth_normals(v, tris):
    """Unit vertex normals of a closed triangle mesh, turned outward by its signed volume."""
    n = np.cross(v[tris[:, 1]] - v[tris[:, 0]], v[tris[:, 2]] - v[tris[:, 0]])
    acc = np.zeros_like(v)
    for k in range(3):
        np.add.at(acc, tris[:, k], n)
    volume = np.einsum("ij,ij->i", v[tris[:, 0]], np.cross(v[tris[:, 1]], v[tris[:, 2]])).sum()
    return np.sign(volume) * acc / (np.linalg.norm(acc, axis=1, keepdims=True) + 1e-300)


def inward_share(truth, vertices, quads):
    """Of the quads whose centre lies within a quarter edge of the true surface's vertices (webs
    across gaps have no true normal), the share whose normal faces against the true one."""
    points, normals = truth
    p = vertices[quads]
    centres, n = p.mean(axis=1), np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 1])
    edge = np.linalg.norm(p - np.roll(p, -1, axis=1), axis=2).mean()
    inward = near_count = 0
    for s in range(0, len(centres), 256):
        d = ((centres[s:s + 256, None, :] - points[None]) ** 2).sum(axis=2)
        near = np.sqrt(d.min(axis=1)) < 0.25 * edge
        near_count += near.sum()
        inward += (near & (np.einsum("ij,ij->i", n[s:s + 256], normals[d.argmin(axis=1)]) < 0)).sum()
    return inward / max(1, near_count)


def load_truths(names, deb):
    tar = cgal_data_tar(deb)
    truths = {}
    for name in names:
        if tar and name in TRUTH_FILES:
            v, tris = read_off_mesh(tar.extractfile(TRUTH_FILES[name]).read())
            truths[name] = (v, truth_normals(v, tris))
    return truths


def bunny() -> np.ndarray:
    with open(os.path.join(ROOT, "tests", "data", "bunny.ply"), "rb") as f:
        return read_ply(f.read())


def load_clouds(names, deb):
    clouds = {}
    tar = None
    for name in names:
        if name == "bunny":
            clouds[name] = bunny()
            continue
        if tar is None:
            tar = cgal_data_tar(deb) or False
        if not tar:
            print("# %s skipped: libcgal-demo not found (pass --deb)" % name)
            continue
        member = CGAL_FILES[name]
        data = tar.extractfile(member).read()
        reader = read_xyz if member.endswith(".xyz") else read_ply if member.endswith(".ply") else read_off
        clouds[name] = reader(data)
    return clouds


def preset(name, align=None):
    """The options of a preset, with its alignment replaced by `align` when given."""
    options = dict(scanquad.PRESETS[name])
    if align:
        options["align"] = align
    return options


def configurations(align=None):
    raw = preset("raw", align)
    return [
        ("raw", raw),
        ("rectify_iterations=3", dict(raw, rectify_iterations=3)),
        ("reduce_singularities", dict(raw, reduce_singularities=True)),
        ("smooth_iterations=10", dict(raw, smooth_iterations=10)),
        ("untangle", dict(raw, untangle=True)),
        ("untangle, unfold_pleats", dict(raw, untangle=True, unfold_pleats=True)),
        ("reconnect_bad_quads", dict(raw, reconnect_bad_quads=True)),
        ("repair_corners", dict(raw, repair_corners=True)),
        ("subdivision_levels=1, no projection", dict(raw, subdivision_levels=1, project_subdivision=False)),
        ("subdivision_levels=1", dict(raw, subdivision_levels=1)),
        ("detail preset", preset("detail", align)),
        ("quality preset", preset("quality", align)),
        # The preset in the paper's axis mode (its alignment before "adaptive_regular"), to compare.
        ("quality preset, align=axis", dict(preset("quality"), align="axis")),
    ]


def measure(points, faces, options, repeat, truth=None):
    best = None
    for _ in range(repeat):
        start = time.perf_counter()
        m = scanquad.quad_mesh(points, target_faces=faces, **options)
        seconds = time.perf_counter() - start
        best = seconds if best is None else min(best, seconds)
    check = scanquad.check_mesh(m.vertices, m.quads)
    ok = all(check[k] for k in ("quads_only", "watertight", "manifold", "oriented", "outward")) and check["genus"] == 0
    quality = api.mesh_quality(points, m.vertices, m.quads)
    diag = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    return {
        "faces": len(m.quads),
        "v4": check["valence4_share"],
        "bad": quality["bad_corner_share"],
        "reflex": quality["reflex_share"],
        "mean": 1000.0 * quality["mean_distance"] / diag,
        "max": 1000.0 * quality["max_distance"] / diag,
        "seconds": best,
        "ok": ok,
        "inward": inward_share(truth, m.vertices, m.quads) if truth is not None else None,
    }


def sweep(clouds, truths, repeat, align=None):
    """The quality and detail presets at 1/2, 1 and 2 times FACES: one Markdown row per run, then
    the range and mean of each column and how many runs reach 92% valence 4."""
    print("| cloud | faces | preset | valence 4 | bad corners | inward | mean dist | seconds |")
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    failed = False
    figures = {"quality": [], "detail": []}
    for name, points in clouds.items():
        for scale in (0.5, 1.0, 2.0):
            faces = int(FACES.get(name, 2000) * scale)
            for kind in figures:
                r = measure(points, faces, preset(kind, align), repeat, truths.get(name))
                failed |= not r["ok"]
                figures[kind].append(r)
                inward = "-" if r["inward"] is None else "%.1f%%" % (100 * r["inward"])
                print("| %s | %d | %s | %.1f%% | %.1f%% | %s | %.3f | %.2f |%s" % (
                    name, r["faces"], kind, 100 * r["v4"], 100 * r["bad"], inward, r["mean"], r["seconds"],
                    "" if r["ok"] else " GUARANTEE FAILED"))
                sys.stdout.flush()
    print()
    for kind, rows in figures.items():
        v4 = [100 * r["v4"] for r in rows]
        bad = [100 * r["bad"] for r in rows]
        print("%s: %d runs; valence 4 %.1f-%.1f%% (mean %.1f%%), %d reach 92%%; bad corners %.1f-%.1f%% (mean %.2f%%)"
              % (kind, len(rows), min(v4), max(v4), sum(v4) / len(v4), sum(v >= 92.0 for v in v4),
                 min(bad), max(bad), sum(bad) / len(bad)))
    return 1 if failed else 0


CLEAN_FACES = (2000, 3000, 4000)


def clean(seeds, align=None):
    """The quality preset with and without the corner repair (and the reconnection, which repairs
    too) on the clean synthetic clouds of topology_clouds (SEEDS seeds each, at each of
    CLEAN_FACES): bad-corner quads per run, how many
    of them are folded or touch a folded quad, the folded quads (against the samples' own
    orientation), and the mean distance."""
    import topology_clouds
    print("| cloud | genus | faces | runs | bad quads, no repair | bad quads | runs with none | bad at a fold "
          "| folded quads | mean dist, no repair | mean dist |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    failed = False
    totals = {}
    for name, make in topology_clouds.SYNTHETIC.items():
        for faces in CLEAN_FACES:
            counts = {False: [], True: []}
            means = {False: [], True: []}
            at_fold = folded = 0
            genus = None
            for seed in range(seeds):
                points, genus, _ = make(seed=seed)
                diag = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
                for flag in (False, True):
                    m = scanquad.quad_mesh(points, target_faces=faces,
                                           **dict(preset("quality", align), repair_corners=flag,
                                                  reconnect_bad_quads=flag))
                    check = scanquad.check_mesh(m.vertices, m.quads)
                    failed |= not all(check[k] for k in ("quads_only", "watertight", "manifold", "oriented", "outward"))
                    quality = api.mesh_quality(points, m.vertices, m.quads, folds=flag)
                    counts[flag].append(int(round(quality["bad_corner_share"] * len(m.quads))))
                    means[flag].append(1000.0 * quality["mean_distance"] / diag)
                    if flag:
                        at_fold += int(round(quality["bad_at_fold_share"] * len(m.quads)))
                        folded += int(round(quality["folded_share"] * len(m.quads)))
            bad = sum(counts[True])
            none = sum(c == 0 for c in counts[True])
            t = totals.setdefault(genus, [0, 0, 0, 0])
            t[0] += seeds
            t[1] += none
            t[2] += bad
            t[3] += at_fold
            print("| %s | %d | %d | %d | %d | %d | %d | %d | %d | %.3f | %.3f |" % (
                name, genus, faces, seeds, sum(counts[False]), bad, none, at_fold, folded,
                sum(means[False]) / seeds, sum(means[True]) / seeds))
            sys.stdout.flush()
    print()
    for genus in sorted(totals):
        runs, none, bad, at_fold = totals[genus]
        print("genus %d: %d runs, %d with no bad quad; %d bad quads, %d of them at a fold" % (genus, runs, none, bad, at_fold))
    return 1 if failed else 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--deb", help="path of libcgal-demo_*.deb")
    parser.add_argument("--clouds", default="bunny,kitten,hippo,armadillo")
    parser.add_argument("--repeat", type=int, default=1, help="runs per figure; the fastest is kept")
    parser.add_argument("--markdown", action="store_true", help="print Markdown tables")
    parser.add_argument("--sweep", action="store_true",
                        help="instead: the presets at half, once and twice each cloud's face count")
    parser.add_argument("--clean", type=int, metavar="SEEDS",
                        help="instead: the quality preset with and without repair_corners on the "
                             "clean synthetic clouds, SEEDS seeds each at 2000, 3000 and 4000 faces")
    parser.add_argument("--align", choices=api.ALIGN_MODES,
                        help="replace the presets' alignment by this mode in every table")
    args = parser.parse_args(argv)
    if args.clean:
        return clean(args.clean, args.align)
    clouds = load_clouds([c for c in args.clouds.split(",") if c], args.deb)
    truths = load_truths(list(clouds), args.deb)
    if args.sweep:
        return sweep(clouds, truths, args.repeat, args.align)
    for name in ("detail", "quality"):
        print("# %s preset: %r" % (name, preset(name, args.align)))
    failed = False
    for name, points in clouds.items():
        faces = FACES.get(name, 2000)
        print()
        print("%s: %d samples, target_faces=%d" % (name, len(points), faces))
        if args.markdown:
            print()
            print("| option | faces | valence 4 | bad corners | reflex | inward | mean dist | max dist | seconds | added |")
            print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        raw_seconds = None
        for label, options in configurations(args.align):
            r = measure(points, faces, options, args.repeat, truths.get(name))
            failed |= not r["ok"]
            raw_seconds = r["seconds"] if raw_seconds is None else raw_seconds
            added = r["seconds"] - raw_seconds
            inward = "-" if r["inward"] is None else "%.1f%%" % (100 * r["inward"])
            cells = (label, r["faces"], 100 * r["v4"], 100 * r["bad"], 100 * r["reflex"], inward, r["mean"],
                     r["max"], r["seconds"], added)
            if args.markdown:
                row = "| %s | %d | %.1f%% | %.1f%% | %.1f%% | %s | %.3f | %.2f | %.2f | %+.2f |" % cells
                print(row if r["ok"] else row + " GUARANTEE FAILED")
            else:
                print("  %-36s faces %6d  v4 %5.1f%%  bad %5.1f%%  reflex %5.1f%%  inward %6s  mean %.3f  max %6.2f"
                      "  %.2f s (%+.2f)%s" % (cells + ("" if r["ok"] else "  GUARANTEE FAILED",)))
    print()
    print("distances in thousandths of the bounding-box diagonal; bad corners: signed sine < sin 10 deg;")
    print("inward: quads on the true surface facing against its normal (clouds with a CGAL mesh only)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
