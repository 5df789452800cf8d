"""ScanQuad's Blender demo: mesh the bundled scan with the add-on's operator, render it.

    blender -b --factory-startup --python-exit-code 1 -P blender_scripts/demo.py -- \
        [INPUT] [--out FOLDER] [--target-faces N] [--preset NAME] [--resolution-percentage P]

INPUT defaults to tests/data/bunny.ply, FOLDER to out/ (both relative to the repository). Writes
FOLDER/demo.blend, FOLDER/demo.obj (the quad mesh) and FOLDER/demo.png (Workbench render: the
point cloud on the left, the quad mesh with its edges on the right), and prints one line of
figures. Exits 1 when meshing fails or the result is not a closed quad mesh.
"""

import argparse
import math
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def import_scanquad():
    try:
        import scanquad
    except ImportError:
        sys.path.insert(0, os.path.join(ROOT, "addon"))
        import scanquad
    return scanquad


def parse_args(argv):
    argv = argv[argv.index("--") + 1:] if "--" in argv else []
    parser = argparse.ArgumentParser(prog="blender -b --factory-startup -P blender_scripts/demo.py --",
                                     description="Mesh a scan with ScanQuad and render it.")
    parser.add_argument("input", nargs="?", default=os.path.join(ROOT, "tests", "data", "bunny.ply"))
    parser.add_argument("--out", default=os.path.join(ROOT, "out"), help="output folder")
    parser.add_argument("--target-faces", type=int, default=2000)
    parser.add_argument("--preset", default="quality")
    parser.add_argument("--resolution-percentage", type=int, default=100,
                        help="render size in percent of 1600 x 800 (tests use less)")
    return parser.parse_args(argv)


# ------------------------------------------------------------------------ scene building

def material(bpy, name, rgba):
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = rgba
    return mat


def points_object(bpy, name, points):
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(points))
    mesh.vertices.foreach_set("co", points.astype("float32").ravel())
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def _group_sockets(group):
    if hasattr(group, "interface"):  # Blender 4.0+
        group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    else:
        group.inputs.new("NodeSocketGeometry", "Geometry")
        group.outputs.new("NodeSocketGeometry", "Geometry")


def show_points(bpy, obj, radius, mat):
    """A geometry-nodes modifier turning the vertices into a point cloud of small spheres, which
    Workbench, EEVEE and Cycles all render (a vertex-only mesh renders as nothing)."""
    group = bpy.data.node_groups.new("ScanQuad Show Points", "GeometryNodeTree")
    _group_sockets(group)
    nodes, links = group.nodes, group.links
    source = nodes.new("NodeGroupInput")
    sink = nodes.new("NodeGroupOutput")
    to_points = nodes.new("GeometryNodeMeshToPoints")
    to_points.inputs["Radius"].default_value = radius
    paint = nodes.new("GeometryNodeSetMaterial")
    paint.inputs["Material"].default_value = mat
    links.new(source.outputs[0], to_points.inputs["Mesh"])
    links.new(to_points.outputs["Points"], paint.inputs["Geometry"])
    links.new(paint.outputs["Geometry"], sink.inputs[0])
    modifier = obj.modifiers.new("Show Points", "NODES")
    modifier.node_group = group


def wire_copy(bpy, obj, thickness, mat):
    """A second object on the same mesh with a Wireframe modifier: the quads' edges."""
    wire = bpy.data.objects.new(obj.name + "_edges", obj.data)
    bpy.context.scene.collection.objects.link(wire)
    wire.parent = obj  # follows the result wherever it is moved
    modifier = wire.modifiers.new("Edges", "WIREFRAME")
    modifier.thickness = thickness
    modifier.use_even_offset = True
    modifier.material_offset = 1
    wire.data.materials.append(None) if len(wire.data.materials) == 0 else None
    wire.material_slots[0].link = "OBJECT"
    wire.material_slots[0].material = mat
    if len(wire.material_slots) > 1:
        wire.material_slots[1].link = "OBJECT"
        wire.material_slots[1].material = mat
    return wire


def camera_and_render(bpy, scene, size, out_png, percentage=100):
    cam_data = bpy.data.cameras.new("Camera")
    cam_data.type = "ORTHO"
    cam_data.ortho_scale = size
    cam = bpy.data.objects.new("Camera", cam_data)
    scene.collection.objects.link(cam)
    elevation, distance = math.radians(12), 6.0 * size
    cam.location = (0.0, -distance * math.cos(elevation), distance * math.sin(elevation))
    cam.rotation_euler = (math.pi / 2 - elevation, 0.0, 0.0)
    cam_data.clip_end = 4 * distance
    scene.camera = cam
    workbench(bpy, scene, 1600, 800, (0.92, 0.93, 0.95), cavity=True)
    scene.render.resolution_percentage = percentage
    scene.render.filepath = out_png


def workbench(bpy, scene, width, height, background, cavity):
    """Workbench PNG renders of width by height pixels: studio light, material colours, 8 AA
    samples, on an opaque background of the given RGB colour."""
    render = scene.render
    render.engine = "BLENDER_WORKBENCH"
    render.resolution_x, render.resolution_y, render.resolution_percentage = width, height, 100
    render.film_transparent = False
    render.image_settings.file_format = "PNG"
    shading = scene.display.shading
    shading.light = "STUDIO"
    shading.color_type = "MATERIAL"
    shading.show_cavity = cavity
    scene.display.render_aa = "8"
    if scene.world is None:
        scene.world = bpy.data.worlds.new("World")
    scene.world.color = background


# ------------------------------------------------------------------------ the demo

def main(argv):
    args = parse_args(argv)
    scanquad = import_scanquad()
    from scanquad import pointio

    import bpy

    os.makedirs(args.out, exist_ok=True)
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    scanquad.register()

    start = time.perf_counter()
    points = pointio.read_points(args.input)
    name = os.path.splitext(os.path.basename(args.input))[0]
    cloud = points_object(bpy, name, points)
    cloud.rotation_euler.x = math.radians(90)  # scans are usually Y-up; Blender is Z-up
    for obj in bpy.context.selected_objects:
        obj.select_set(False)
    cloud.select_set(True)
    bpy.context.view_layer.objects.active = cloud
    bpy.ops.object.scanquad_mesh(preset=args.preset, resolution="FACES",
                                 target_faces=args.target_faces)
    result = bpy.context.active_object
    if result is None or result == cloud:
        print("demo: meshing failed", file=sys.stderr)
        return 1
    seconds = time.perf_counter() - start

    import numpy as np

    vertices = np.empty(len(result.data.vertices) * 3, dtype=np.float32)
    result.data.vertices.foreach_get("co", vertices)
    quads = np.empty(len(result.data.polygons) * 4, dtype=np.int32)
    result.data.polygons.foreach_get("vertices", quads)
    check = scanquad.check_mesh(vertices.reshape(-1, 3), quads.reshape(-1, 4))
    pointio.write_obj(os.path.join(args.out, "demo.obj"), vertices.reshape(-1, 3),
                      quads.reshape(-1, 4))

    extent = float(np.max(points.max(0) - points.min(0)))
    gap = 1.2 * extent
    cloud.location.x -= gap / 2
    result.location.x += gap / 2
    show_points(bpy, cloud, 0.0035 * extent, material(bpy, "Points", (0.85, 0.45, 0.15, 1)))
    result.data.materials.append(material(bpy, "Quads", (0.78, 0.80, 0.84, 1)))
    wire_copy(bpy, result, 0.0025 * extent, material(bpy, "Edges", (0.08, 0.09, 0.12, 1)))

    scene = bpy.context.scene
    camera_and_render(bpy, scene, 2.5 * extent, os.path.join(args.out, "demo.png"),
                      args.resolution_percentage)
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(args.out, "demo.blend"),
                                check_existing=False)
    bpy.ops.render.render(write_still=True)

    closed = check["watertight"] and check["manifold"] and check["oriented"] and check["quads_only"]
    print("demo: %s: %s points -> %s quads in %.2f s; watertight %s, manifold %s, genus %s; "
          "wrote %s/demo.blend, demo.obj, demo.png" % (
              os.path.basename(args.input), format(len(points), ","),
              format(len(quads) // 4, ","), seconds, check["watertight"], check["manifold"],
              check["genus"], args.out))
    return 0 if closed else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
