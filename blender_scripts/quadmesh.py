"""Mesh point files into quad meshes with Blender, headless.

    blender -b --factory-startup -P blender_scripts/quadmesh.py -- INPUT [OUTPUT] [options]

INPUT is one point file (PLY, XYZ/TXT/PTS, OBJ, NPY) or a folder: then every point file in it
is meshed. OUTPUT's suffix picks the format (.obj, .ply, .glb, .blend); for a folder, OUTPUT is a
folder and --format picks the suffix. Point colours (PLY red/green/blue, colour columns, NPY
(N, 6)) are carried onto the mesh and written with it. Prints one line of figures per file; a file that fails gets
a message and the others are still done; the exit status is 1 when any file failed.
"""

import argparse
import os
import sys
import time

FORMATS = ("obj", "ply", "glb", "blend")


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


def build_parser(presets=("raw", "quality"), align_modes=("axis", "adaptive", "adaptive_regular")):
    parser = argparse.ArgumentParser(
        prog="blender -b --factory-startup -P blender_scripts/quadmesh.py --",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Turn point clouds (3D scans) into watertight, manifold, quad-only meshes.\n"
                    "Reads PLY, XYZ/TXT/PTS columns, OBJ vertices or NPY arrays; writes OBJ, PLY,\n"
                    "GLB or .blend. Point colours in the file (PLY red/green/blue, 3 colour columns,\n"
                    "NPY (N, 6)) are carried onto the mesh: PLY red/green/blue, GLB COLOR_0, OBJ\n"
                    "'v x y z r g b', .blend the attribute \"Col\".\n"
                    "Options left out take the preset's value, then the API's.",
        epilog="examples:\n"
               "  ... -- scan.ply                      writes scan_quads.obj next to scan.ply\n"
               "  ... -- scan.xyz out/scan.blend --target-faces 5000\n"
               "  ... -- scans/ meshes/ --format glb --preset quality\n"
               "\nexit status: 0 when every file was meshed, 1 when any failed, 2 on bad usage.")
    parser.add_argument("input", metavar="INPUT", help="a point file, or a folder of them")
    parser.add_argument("output", metavar="OUTPUT", nargs="?",
                        help="output file (suffix .obj/.ply/.glb/.blend picks the format) or, for "
                             "a folder INPUT, an output folder. Default: <name>_quads.<format> "
                             "next to the input; for a folder, the folder <INPUT>_quads")
    parser.add_argument("--format", choices=FORMATS, default=None,
                        help="output format when OUTPUT is a folder or left out (default obj)")
    parser.add_argument("--preset", choices=tuple(presets),
                        help="named option set the other options start from")
    parser.add_argument("--target-faces", type=int, metavar="N",
                        help="final face count, met to the nearest achievable 4T-2 (times 4 per "
                             "subdivision level); default: use --leaf-size")
    parser.add_argument("--leaf-size", type=int, metavar="K",
                        help="split nodes holding more than K points (default 100)")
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
    return parser


#: flag (argparse dest) -> quad_mesh keyword
FLAG_OPTIONS = {
    "target_faces": "target_faces", "leaf_size": "leaf_size", "topology": "topology",
    "align": "align", "align_depth": "align_depth", "rectify": "rectify_iterations",
    "smooth": "smooth_iterations", "reduce_singularities": "reduce_singularities",
    "subdiv": "subdivision_levels", "project_subdivision": "project_subdivision", "untangle": "untangle",
    "repair_corners": "repair_corners", "unfold_pleats": "unfold_pleats",
    "reconnect_bad_quads": "reconnect_bad_quads",
    "fill_size_weight": "fill_size_weight", "fill_data_weight": "fill_data_weight",
    "interconnect_lambda": "interconnect_lambda", "threads": "threads",
}


def api_options(args, presets):
    """quad_mesh keyword arguments from the preset and the flags given."""
    options = dict(presets[args.preset]) if args.preset else {}
    for dest, key in FLAG_OPTIONS.items():
        value = getattr(args, dest)
        if value is not None:
            options[key] = value
    if args.fill_weight_phi is not None:
        options["fill_weights"] = (args.fill_weight_phi, 1.0 - args.fill_weight_phi)
    return options


def plan(args, point_suffixes):
    """[(input path, output path)] and the output format, or raise ValueError."""
    source = args.input
    if os.path.isdir(source):
        fmt = args.format or "obj"
        out_dir = args.output or source.rstrip("/\\") + "_quads"
        names = sorted(n for n in os.listdir(source)
                       if os.path.splitext(n)[1].lower() in point_suffixes
                       and os.path.isfile(os.path.join(source, n)))
        if not names:
            raise ValueError("%s: no point files (%s) in this folder"
                             % (source, ", ".join(point_suffixes)))
        stems = [os.path.splitext(n)[0] for n in names]
        return [(os.path.join(source, n),
                 os.path.join(out_dir, _unique_stem(n, stems) + "_quads." + fmt))
                for n in names]
    if args.output:
        suffix = os.path.splitext(args.output)[1].lower().lstrip(".")
        if suffix not in FORMATS:
            raise ValueError("%s: unknown output type %r; use .obj, .ply, .glb or .blend"
                             % (args.output, suffix))
        return [(source, args.output)]
    stem = os.path.splitext(source)[0]
    return [(source, stem + "_quads." + (args.format or "obj"))]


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


def export(bpy, obj, path, pointio, mesh):
    """Write the one selected object by path's suffix."""
    suffix = os.path.splitext(path)[1].lower()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    for other in bpy.context.selected_objects:
        other.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    bpy.context.view_layer.update()  # exporters read the evaluated depsgraph
    if suffix == ".obj":
        pointio.write_obj(path, mesh.vertices, mesh.quads, colors=mesh.colors)
    elif suffix == ".ply" and mesh.colors is not None:  # Blender 3.4's exporter drops point colours
        pointio.write_ply(path, mesh.vertices, mesh.quads, colors=mesh.colors)
    elif suffix == ".ply":
        export_ply(bpy, path)
    elif suffix == ".glb":
        from scanquad import blender_colors

        colors = blender_colors.gltf_color_options() if mesh.colors is not None else {}
        bpy.ops.export_scene.gltf(filepath=path, export_format="GLB", use_selection=True, **colors)
    elif suffix == ".blend":
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(path), copy=True,
                                    check_existing=False)


def export_ply(bpy, path):
    if bpy.app.version >= (3, 6, 0):
        bpy.ops.wm.ply_export(filepath=path, export_selected_objects=True, forward_axis="Y",
                              up_axis="Z", export_normals=False, export_uv=False,
                              export_colors="NONE", export_triangulated_mesh=False)
        return
    import addon_utils

    addon_utils.enable("io_mesh_ply", default_set=False)
    bpy.ops.export_mesh.ply(filepath=path, use_selection=True, use_normals=False,
                            use_uv_coords=False, use_colors=False, axis_forward="Y", axis_up="Z")


def mesh_one(bpy, scanquad, source, target, options):
    """Mesh one file; returns its figures line. Raises on any failure."""
    from scanquad import blender_colors, colors, operators, pointio

    start = time.perf_counter()
    cloud = colors.read_cloud(source)  # the points as pointio reads them, and their colours
    points = cloud.points
    mesh = scanquad.quad_mesh(points, colors=cloud.colors, **options)
    check = scanquad.check_mesh(mesh.vertices, mesh.quads)
    name = os.path.splitext(os.path.basename(source))[0] + "_quads"
    clear_scene(bpy)
    obj = bpy.data.objects.new(name, operators.mesh_from_quads(name, mesh.vertices, mesh.quads))
    if mesh.colors is not None:
        blender_colors.write_point_colors(obj.data, mesh.colors)
    bpy.context.scene.collection.objects.link(obj)
    export(bpy, obj, target, pointio, mesh)
    native = mesh.report.get("seconds", {}).get("total", 0.0)
    return ("%s: %s points -> %s quads, %s vertices; meshed in %.2f s, %.2f s in all; "
            "watertight %s, genus %s, %s component%s%s -> %s" % (
                os.path.basename(source), format(len(points), ","),
                format(len(mesh.quads), ","), format(len(mesh.vertices), ","), native,
                time.perf_counter() - start, "yes" if check["watertight"] else "NO",
                check["genus"], check["components"], "" if check["components"] == 1 else "s",
                "; " + cloud.note if cloud.note else "", target))


def main(argv):
    scanquad = import_scanquad()
    from scanquad import pointio

    args = build_parser(scanquad.PRESETS, scanquad.api.ALIGN_MODES).parse_args(script_args(argv))
    try:
        jobs = plan(args, pointio.POINT_SUFFIXES)
    except ValueError as exc:
        print("quadmesh: error: %s" % exc, file=sys.stderr)
        return 1
    if not os.path.exists(args.input):
        print("quadmesh: error: %s: no such file or folder" % args.input, file=sys.stderr)
        return 1
    import bpy

    options = api_options(args, scanquad.PRESETS)
    failed = 0
    for source, target in jobs:
        try:
            print(mesh_one(bpy, scanquad, source, target, options), flush=True)
        except Exception as exc:  # one bad file must not stop the others
            failed += 1
            print("FAILED %s: %s" % (source, exc), file=sys.stderr, flush=True)
    if len(jobs) > 1:
        print("%d of %d files meshed%s" % (len(jobs) - failed, len(jobs),
                                           ", %d failed" % failed if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
