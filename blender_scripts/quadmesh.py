"""Mesh point files into quad meshes with Blender, headless.

    blender -b --factory-startup -P blender_scripts/quadmesh.py -- INPUT [OUTPUT] [options]

INPUT is one point file (PLY, XYZ/TXT/PTS, OBJ, NPY) or a folder: then every point file in it
is meshed, except ScanQuad's own results and files that hold no point data (each skipped with a
note). OUTPUT's suffix picks the format (.obj, .ply, .glb, .blend); for a folder, OUTPUT is a
folder and --format picks the suffix. Point colours (PLY red/green/blue, colour columns, NPY
(N, 6)) are carried onto the mesh and written with it. Prints one line of figures per file; a
file that fails gets a message and the others are still done. Exit status: 0 when every file was
meshed, 1 when any failed, 2 for bad arguments. --report writes the figures of every file as JSON.

The defaults are the operator's: the quality preset and 5000 faces (scanquad.density).
"""

import argparse
import json
import os
import sys
import time

FORMATS = ("obj", "ply", "glb", "blend")
#: the comment ScanQuad writes into its OBJ and PLY results, so that a folder run knows them
MARKER = "ScanQuad quad mesh"
#: with --progress left out, stage lines are printed once a file has taken this long
PROGRESS_AFTER = 2.0


def import_scanquad():
    """The scanquad package: installed as an add-on, on sys.path, or from this repository."""
    try:
        import scanquad
    except ImportError:
        here = os.path.dirname(os.path.abspath(__file__))
        sys.path.insert(0, os.path.normpath(os.path.join(here, "..", "addon")))
        import scanquad
    return scanquad


def script_args(argv):
    """The arguments after Blender's '--'."""
    return argv[argv.index("--") + 1:] if "--" in argv else []


def build_parser(presets=("raw", "quality"), align_modes=("axis", "adaptive", "adaptive_regular"),
                 default_preset="quality", default_faces=5000):
    parser = argparse.ArgumentParser(
        prog="blender -b --factory-startup -P blender_scripts/quadmesh.py --",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Turn point clouds (3D scans) into watertight, manifold, quad-only meshes.\n"
                    "Reads PLY, XYZ/TXT/PTS columns, OBJ vertices or NPY arrays; writes OBJ, PLY,\n"
                    "GLB or .blend. Point colours in the file (PLY red/green/blue, 3 colour columns,\n"
                    "NPY (N, 6)) are carried onto the mesh: PLY red/green/blue, GLB COLOR_0, OBJ\n"
                    "'v x y z r g b', .blend the attribute \"Col\".\n"
                    "The defaults are the Blender operator's: the %s preset and\n"
                    "%d faces; options left out take the preset's value, then the API's."
                    % (default_preset, default_faces),
        epilog="examples:\n"
               "  ... -- scan.ply                      writes scan_quads.obj next to scan.ply\n"
               "  ... -- scan.xyz out/scan.blend --target-faces 8000\n"
               "  ... -- scan.ply scan.glb --edge-length 0.02\n"
               "  ... -- scans/ meshes/ --format glb --report meshes/report.json\n"
               "\noutputs:\n"
               "  OBJ   Y up, -Z forward (OBJ's convention: Blender's OBJ import and export\n"
               "        defaults), so a Z-up scan reads back the right way up; an OBJ INPUT is\n"
               "        read the same way. Coordinates in double precision (17 digits).\n"
               "  PLY   Z up, as the input; x, y, z in double precision.\n"
               "  GLB   Y up, as glTF requires (Blender's glTF exporter turns it); one shared\n"
               "        vertex per mesh vertex (smooth shading) so the quads stay watertight.\n"
               "  .blend Z up, one object. GLB and .blend hold float32: a result that lies far\n"
               "        from the origin (georeferenced) is re-centred on its cloud, the offset in\n"
               "        the object's location (the glTF node's translation) and in --report.\n"
               "  Results are shaded smooth (--no-shade-smooth: flat).\n"
               "\nfolders: every point file is meshed, except ScanQuad's own results (of this or\n"
               "an earlier run) and files that hold no point data: those are skipped with a note.\n"
               "\nexit status: 0 when every file was meshed, 1 when any failed, 2 for bad\n"
               "arguments (an unknown option or suffix, a missing INPUT, an option out of range).")
    parser.add_argument("input", metavar="INPUT", help="a point file, or a folder of them")
    parser.add_argument("output", metavar="OUTPUT", nargs="?",
                        help="output file (suffix .obj/.ply/.glb/.blend picks the format) or, for "
                             "a folder INPUT, an output folder. Default: <name>_quads.<format> "
                             "next to the input; for a folder, the folder <INPUT>_quads")
    parser.add_argument("--format", choices=FORMATS, default=None,
                        help="output format when OUTPUT is a folder or left out (default obj)")
    parser.add_argument("--preset", choices=tuple(presets), default=default_preset,
                        help="named option set the other options start from (default %s)"
                             % default_preset)
    density = parser.add_mutually_exclusive_group()
    density.add_argument("--target-faces", type=int, metavar="N",
                         help="number of quads of the result, whatever the preset (met to the "
                              "nearest achievable count; default %d)" % default_faces)
    density.add_argument("--edge-length", type=_positive, metavar="L",
                         help="mean edge length of the result in the input's units instead of a "
                              "face count (within 10%%: the count comes from the scan's surface "
                              "and up to three more runs correct it)")
    density.add_argument("--leaf-size", type=int, metavar="K",
                         help="the paper's density instead of a face count: leaves of at most K "
                              "points, counted at the final resolution (every preset gives about "
                              "the same faces)")
    parser.add_argument("--topology", choices=("sphere", "auto"),
                        help="sphere: one closed genus-0 piece, as in the paper (default); auto: "
                             "separate pieces, handles and dropped debris found from the points")
    parser.add_argument("--align", choices=tuple(align_modes),
                        help="split planes: axis (default), adaptive (principal axes; the "
                             "singularity reduction keeps their flow) or adaptive_regular (the "
                             "same axes; the reduction favours regular vertices over the flow)")
    parser.add_argument("--align-depth", type=int, metavar="D",
                        help="with an adaptive --align: kd-tree nodes down to depth D (root 0) may "
                             "take their own principal axes (0-16, default 8)")
    parser.add_argument("--rectify", type=int, metavar="N", help="tile rectification rounds")
    parser.add_argument("--smooth", type=int, metavar="N",
                        help="constrained smoothing rounds after the fill-up (moves vertices, "
                             "keeps the topology)")
    parser.add_argument("--reduce-singularities", action=argparse.BooleanOptionalAction,
                        default=None,
                        help="edge rotations and diagonal collapses that raise the share of "
                             "regular (valence-4) vertices and remove folded quads (facing "
                             "against the scan's surface); the face count stays the one asked")
    parser.add_argument("--untangle", action=argparse.BooleanOptionalAction, default=None,
                        help="re-embed folded regions (faces facing against the scan's surface) "
                             "before the smoothing, fold-free or with fewer folds; the topology is unchanged")
    parser.add_argument("--repair-corners", action=argparse.BooleanOptionalAction, default=None,
                        help="last, move the vertices of quads with a reflex or nearly flat "
                             "corner along the scan until the quads around them are well shaped")
    parser.add_argument("--unfold-pleats", action=argparse.BooleanOptionalAction, default=None,
                        help="with --untangle, last: where quads are left with a bad corner, relax the "
                             "folds at them on the scan in larger regions and repair the corners "
                             "again, keeping that result if it has fewer bad quads")
    parser.add_argument("--reconnect-bad-quads", action=argparse.BooleanOptionalAction, default=None,
                        help="last: where quads keep a bad corner, rotate their edges and repair the "
                             "corners around, keeping a rotation if fewer quads are bad and no more "
                             "folded; the face count and every guarantee are kept")
    parser.add_argument("--surface-adjacency", action=argparse.BooleanOptionalAction, default=None,
                        help="join the mesh only where the points are neighbours along the scanned "
                             "surface, not merely near in space (no quads across a gap; default off)")
    parser.add_argument("--subdiv", type=int, metavar="N",
                        help="Catmull-Clark subdivision levels (0-3)")
    parser.add_argument("--project-subdivision", action=argparse.BooleanOptionalAction,
                        default=None,
                        help="move the vertices added by subdivision onto the scan (default on; "
                             "--no-project-subdivision only rounds the base mesh)")
    parser.add_argument("--fill-weight-phi", type=float, metavar="PHI",
                        help="lambda_phi of the fill-up objective, the edge-length term (0-1, "
                             "default 0.5); the angle term lambda_theta is 1 - PHI")
    parser.add_argument("--fill-size-weight", type=float, metavar="W",
                        help="size term of the fill-up (0-100, default 0: the paper's); keeps the "
                             "last fill-up quads from spanning wide gaps")
    parser.add_argument("--fill-data-weight", type=float, metavar="W",
                        help="data term of the fill-up (0-100): quads far from every point close "
                             "last; default 0 with --topology sphere, 1 with auto")
    parser.add_argument("--interconnect-lambda", type=float, metavar="L",
                        help="lambda of the interconnection's lambda*m distance threshold (1-10, "
                             "default 4)")
    parser.add_argument("--threads", type=int, metavar="N",
                        help="threads for the kd-tree and leaf fits; 0: all cores (default). The "
                             "result is the same for every count")
    parser.add_argument("--shade-smooth", action=argparse.BooleanOptionalAction, default=True,
                        help="shade the result smooth (default); --no-shade-smooth: flat (GLB and "
                             ".blend; OBJ gets the matching smoothing group)")
    parser.add_argument("--report", metavar="JSON",
                        help="write per file: points, faces, seconds, genus, components, warnings, "
                             "the guarantees checked and the offset the output's coordinates are "
                             "relative to (GLB, .blend; zeros for OBJ and PLY), as JSON")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="a line per stage on stderr with the share of the file done; by "
                             "default only for files that take longer than %g s" % PROGRESS_AFTER)
    return parser


def _positive(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError("%r is not a number" % text) from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError("must be a positive length; got %s" % text)
    return value


#: flag (argparse dest) -> quad_mesh keyword
FLAG_OPTIONS = {
    "target_faces": "target_faces", "leaf_size": "leaf_size", "topology": "topology",
    "align": "align", "align_depth": "align_depth", "rectify": "rectify_iterations",
    "smooth": "smooth_iterations", "reduce_singularities": "reduce_singularities",
    "subdiv": "subdivision_levels", "project_subdivision": "project_subdivision", "untangle": "untangle",
    "repair_corners": "repair_corners", "unfold_pleats": "unfold_pleats",
    "reconnect_bad_quads": "reconnect_bad_quads", "surface_adjacency": "surface_adjacency",
    "fill_size_weight": "fill_size_weight", "fill_data_weight": "fill_data_weight",
    "interconnect_lambda": "interconnect_lambda", "threads": "threads",
}


#: flags of the density: at most one is given (argparse checks it)
DENSITY_FLAGS = {"target_faces": "faces", "edge_length": "edge_length", "leaf_size": "leaf_size"}


def api_options(args, presets):
    """quad_mesh keyword arguments from the preset and the flags given, but the density (see
    density_of)."""
    options = dict(presets[args.preset]) if args.preset else {}
    for dest, key in FLAG_OPTIONS.items():
        value = getattr(args, dest)
        if value is not None and dest not in DENSITY_FLAGS:
            options[key] = value
    if args.fill_weight_phi is not None:
        options["fill_weights"] = (args.fill_weight_phi, 1.0 - args.fill_weight_phi)
    return options


def density_of(args, default_faces=5000):
    """(mode, value) of scanquad.density: the one density flag given, else the default faces."""
    for dest, mode in DENSITY_FLAGS.items():
        if getattr(args, dest, None) is not None:
            return mode, getattr(args, dest)
    return "faces", default_faces


def check_options(scanquad, options, density):
    """Raise ValueError when the options (or the density) are out of range, before any file is
    read: quad_mesh validates every option before it reads a point, then a progress callback
    that cancels at its first call stops the run on a tiny cloud."""
    import numpy as np
    from scanquad import density as densities

    mode, value = density
    cube = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=np.float64)
    if mode == "edge_length":  # a positive length (argparse checked it): any count will do here
        mode, value = "faces", 6
    trial = dict(options, **densities.api_density(mode, value, options.get("subdivision_levels", 0)))
    try:
        scanquad.quad_mesh(cube, progress=lambda stage, fraction: False, **trial)
    except scanquad.Cancelled:
        pass


def plan(args, point_suffixes, looks_like_points=lambda path: True):
    """([(input path, output path)], [(skipped path, why)]), or raise ValueError.

    For a folder: its point files, but ScanQuad's own results (the outputs this run will write, a
    "<name>_quads" file next to "<name>", a file carrying MARKER) and files that hold no point
    data (looks_like_points(path) False): each of those gets a note instead.
    """
    source = args.input
    if os.path.isdir(source):
        fmt = args.format or "obj"
        out_dir = args.output or source.rstrip("/\\") + "_quads"
        names = sorted(n for n in os.listdir(source)
                       if os.path.splitext(n)[1].lower() in point_suffixes
                       and os.path.isfile(os.path.join(source, n)))
        stems = [os.path.splitext(n)[0] for n in names]
        targets = {n: os.path.join(out_dir, _unique_stem(n, stems) + "_quads." + fmt) for n in names}
        written = {os.path.abspath(t) for t in targets.values()}
        jobs, notes = [], []
        for name in names:
            path = os.path.join(source, name)
            own = _own_result(path, name, stems, written)
            if own:
                notes.append((path, own))
            elif not looks_like_points(path):
                notes.append((path, "not point data"))
            else:
                jobs.append((path, targets[name]))
        if not jobs:
            raise ValueError("%s: no point files (%s) to mesh in this folder%s" % (
                source, ", ".join(point_suffixes),
                "".join("; %s: %s" % (os.path.basename(p), why) for p, why in notes)))
        return jobs, notes
    if args.output:
        suffix = os.path.splitext(args.output)[1].lower().lstrip(".")
        if suffix not in FORMATS:
            raise ValueError("%s: unknown output type %r; use .obj, .ply, .glb or .blend"
                             % (args.output, suffix))
        if os.path.abspath(args.output) == os.path.abspath(source):
            raise ValueError("%s: OUTPUT would overwrite INPUT; name another file" % args.output)
        return [(source, args.output)], []
    stem = os.path.splitext(source)[0]
    return [(source, stem + "_quads." + (args.format or "obj"))], []


def _own_result(path, name, stems, written):
    """Why the file is a ScanQuad result, or None."""
    if os.path.abspath(path) in written:
        return "this run writes it"
    stem = os.path.splitext(name)[0]
    base = stem[:-len("_quads")] if stem.endswith("_quads") else None
    if base is not None and base in stems:
        return "a ScanQuad result of %s" % base
    try:
        with open(path, "rb") as f:
            head = f.read(512)
    except OSError:
        return None
    return "a ScanQuad result" if MARKER.encode() in head else None


def _unique_stem(name, stems):
    """'scan' for scan.ply, or 'scan_ply' when another file in the folder is also 'scan'."""
    stem, suffix = os.path.splitext(name)
    return stem if stems.count(stem) == 1 else stem + "_" + suffix.lstrip(".").lower()


# ------------------------------------------------------------------------ Blender side

def clear_scene(bpy):
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    for mesh in list(bpy.data.meshes):
        bpy.data.meshes.remove(mesh)


def export(bpy, obj, path, pointio, mesh, smooth=True):
    """Write the result by path's suffix: OBJ (Y up) and PLY in double precision from ``mesh``,
    GLB and .blend from ``obj`` (float32, re-centred where needed by the caller)."""
    suffix = os.path.splitext(path)[1].lower()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    for other in bpy.context.selected_objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    bpy.context.view_layer.update()  # exporters read the evaluated depsgraph
    if suffix == ".obj":
        pointio.write_obj(path, pointio.to_obj_axes(mesh.vertices), mesh.quads,
                          comments=(MARKER + ", Y up, -Z forward",), smooth=smooth, colors=mesh.colors)
    elif suffix == ".ply":
        pointio.write_ply(path, mesh.vertices, mesh.quads, double=True, comments=(MARKER,), colors=mesh.colors)
    elif suffix == ".glb":
        from scanquad import blender_colors

        colors = blender_colors.gltf_color_options() if mesh.colors is not None else {}
        bpy.ops.export_scene.gltf(filepath=path, export_format="GLB", use_selection=True, **colors)
    elif suffix == ".blend":
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(path), copy=True,
                                    check_existing=False)


class StageLines:
    """The progress callback of one file: a line on stderr at each stage, with the share of the
    file done (forward only: scanquad.progress), always, never, or (None) once the file has taken
    PROGRESS_AFTER seconds."""

    def __init__(self, name, points, options, several_runs, when=None):
        from scanquad import progress

        self.name, self.when, self.progress = name, when, progress
        self.model = progress.RunProgress([points], options, several_runs)
        self.model.start_job(0)
        self.start = time.perf_counter()
        self.shown = None

    def __call__(self, stage, fraction):
        share = self.model.update(stage, fraction)
        if self.when is False or (self.when is None and time.perf_counter() - self.start < PROGRESS_AFTER):
            return True
        where = (stage, self.model.piece, self.model.run)
        if where != self.shown:
            self.shown = where
            piece = ", piece %d" % self.model.piece if self.model.piece > 1 else ""
            print("  %s: %3d%% %s%s" % (self.name, int(100 * share), self.progress.stage_text(stage), piece),
                  file=sys.stderr, flush=True)
        return True


def mesh_one(bpy, scanquad, source, target, options, density=("faces", 5000), smooth=True,
             progress=None):
    """Mesh one file; returns (its figures line, its record for --report). Raises on any failure.

    progress: True, False or None (see StageLines)."""
    import numpy as np
    from scanquad import blender_colors, colors, density as densities, operators, placement, pointio

    start = time.perf_counter()
    cloud = colors.read_cloud(source)  # the points as pointio reads them, and their colours
    points = cloud.points
    if os.path.splitext(source)[1].lower() == ".obj":
        points = pointio.from_obj_axes(points)  # OBJ is Y up; the mesh is made Z up
    lines = StageLines(os.path.basename(source), len(points), options, density[0] == "edge_length",
                       progress)
    mesh = densities.quad_mesh(points, density[0], density[1], dict(options, colors=cloud.colors),
                               progress=lines)
    check = scanquad.check_mesh(mesh.vertices, mesh.quads)
    name = os.path.splitext(os.path.basename(source))[0] + "_quads"
    clear_scene(bpy)
    # GLB and .blend hold float32: re-centred where that would lose precision; OBJ and PLY: doubles
    float32 = os.path.splitext(target)[1].lower() in (".glb", ".blend")
    offset = placement.recentre_offset(mesh.vertices) if float32 else np.zeros(3)
    obj = bpy.data.objects.new(name, operators.mesh_from_quads(name, mesh.vertices - offset, mesh.quads,
                                                               smooth))
    obj.location = offset
    if mesh.colors is not None:
        blender_colors.write_point_colors(obj.data, mesh.colors)
    bpy.context.scene.collection.objects.link(obj)
    export(bpy, obj, target, pointio, mesh, smooth)
    native = mesh.report.get("seconds", {}).get("total", 0.0)
    line = ("%s: %s points -> %s quads, %s vertices; meshed in %.2f s, %.2f s in all; "
            "watertight %s, genus %s, %s component%s%s -> %s" % (
                os.path.basename(source), format(len(points), ","),
                format(len(mesh.quads), ","), format(len(mesh.vertices), ","), native,
                time.perf_counter() - start, "yes" if check["watertight"] else "NO",
                check["genus"], check["components"], "" if check["components"] == 1 else "s",
                "; " + cloud.note if cloud.note else "", target))
    return line, file_record(source, target, points, mesh, check, offset, time.perf_counter() - start)


#: check_mesh's keys that the report lists as the guarantees checked
GUARANTEES = ("quads_only", "all_vertices_used", "finite", "watertight", "manifold", "oriented",
              "outward")


def file_record(source, target, points, mesh, check, offset, wall):
    """The --report entry of a meshed file (plain JSON types)."""
    report = mesh.report
    seconds = dict(report.get("seconds", {}))
    return {
        "input": source, "output": target, "status": "meshed",
        "points": int(len(points)), "points_used": int(report.get("points", len(points))),
        "faces": int(len(mesh.quads)), "vertices": int(len(mesh.vertices)),
        "seconds": {"meshing": float(seconds.pop("total", 0.0)), "all": wall,
                    "stages": {k: float(v) for k, v in seconds.items()}},
        "genus": check["genus"], "components": int(check["components"]),
        "warnings": list(report.get("warnings", ())),
        "guarantees": {key: bool(check[key]) for key in GUARANTEES},
        "euler": int(check["euler"]),
        "offset": [float(x) for x in offset],
        "density": _plain(report.get("density", {})),
    }


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value.item() if hasattr(value, "item") else value


def write_report(path, args, options, density, records):
    summary = {status: sum(1 for r in records if r["status"] == status)
               for status in ("meshed", "failed", "skipped")}
    data = {"options": _plain(options), "density": {"mode": density[0], "value": density[1]},
            "files": records, "summary": summary}
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump(data, f, indent=1)


def usage_error(message):
    print("quadmesh: error: %s" % message, file=sys.stderr)
    return 2


def main(argv):
    scanquad = import_scanquad()
    from scanquad import density as densities, pointio

    args = build_parser(scanquad.PRESETS, scanquad.api.ALIGN_MODES, densities.DEFAULT_PRESET,
                        densities.DEFAULT_TARGET_FACES).parse_args(script_args(argv))
    if not os.path.exists(args.input):
        return usage_error("%s: no such file or folder" % args.input)
    try:
        jobs, notes = plan(args, pointio.POINT_SUFFIXES, pointio.looks_like_points)
    except ValueError as exc:
        return usage_error(exc)
    options = api_options(args, scanquad.PRESETS)
    density = density_of(args, densities.DEFAULT_TARGET_FACES)
    try:
        check_options(scanquad, options, density)
    except ValueError as exc:
        return usage_error(exc)
    import bpy

    records = [{"input": path, "status": "skipped", "note": why} for path, why in notes]
    for path, why in notes:
        print("skipped %s: %s" % (os.path.basename(path), why), flush=True)
    failed = 0
    for source, target in jobs:
        try:
            line, record = mesh_one(bpy, scanquad, source, target, options, density,
                                    args.shade_smooth, args.progress)
            print(line, flush=True)
        except Exception as exc:  # one bad file must not stop the others
            failed += 1
            record = {"input": source, "output": target, "status": "failed", "error": str(exc)}
            print("FAILED %s: %s" % (source, exc), file=sys.stderr, flush=True)
        records.append(record)
    if len(jobs) > 1 or notes:
        print("%d of %d files meshed%s%s" % (
            len(jobs) - failed, len(jobs), ", %d failed" % failed if failed else "",
            ", %d skipped" % len(notes) if notes else ""))
    if args.report:
        write_report(args.report, args, options, density, records)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
