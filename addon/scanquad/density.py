"""How dense the mesh is, for the entry points a user meets (the Blender operator and
blender_scripts/quadmesh.py): one knob, in one of three forms, that means the same for every preset.

- ``"faces"``: the final face count, met to the nearest achievable count (the default, 5000, as
  QuadriFlow and Quad Remesher do, so that the face count does not depend on the scan's points);
- ``"edge_length"``: a mean edge length in the points' units (QuadriFlow's Edge Length mode); the
  face count comes from the samples' surface, and up to three more runs correct it while the result's
  mean edge length is more than 5% off;
- ``"leaf_size"``: the paper's k, counted at the final resolution: with subdivision the base mesh
  is built from leaves of k * 4**levels samples, so every preset gives about the same faces.

The API's own defaults stay the paper's: ``scanquad.quad_mesh(points)`` splits leaves of 100.
No bpy here.
"""

from __future__ import annotations

import math

import numpy as np

from . import api

DEFAULT_PRESET = "quality"
DEFAULT_TARGET_FACES = 5000
MODES = ("faces", "edge_length", "leaf_size")

#: mean edge length / sqrt(surface / faces) of the quality preset's meshes, measured on real scans
#: (the bundled bunny, CGAL's kitten, hippo and blobby at 1000 and 3000 faces: 1.09 to 1.39; the
#: surface is the components stage's estimate, which misses the caps over the scans' holes).
EDGE_FACTOR = 1.2
#: a run's mean edge length is accepted within this share of the length asked
EDGE_TOLERANCE = 0.05
#: runs at most: the first from the surface, the others to correct the face count
EDGE_RUNS = 4


def mean_edge_length(vertices, quads) -> float:
    """Mean length of the distinct edges of #V by 3 vertices and #F by 4 quads."""
    q = np.asarray(quads, dtype=np.int64)
    if q.size == 0:
        return 0.0
    edges = np.sort(np.stack([q.ravel(), np.roll(q, -1, axis=1).ravel()], axis=1), axis=1)
    edges = np.unique(edges, axis=0)
    v = np.asarray(vertices, dtype=np.float64)
    return float(np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1).mean())


def _check_length(edge_length):
    if isinstance(edge_length, bool) or not isinstance(edge_length, (int, float, np.floating)) \
            or not math.isfinite(edge_length) or edge_length <= 0:
        raise ValueError("edge_length must be a positive number of scene units; got %r" % (edge_length,))
    return float(edge_length)


def faces_for_edge_length(points, edge_length) -> int:
    """The face count whose quads have about ``edge_length`` as their mean edge, from the surface
    of the #P by 3 points (the pieces topology "auto" keeps, from the cells they occupy)."""
    edge_length = _check_length(edge_length)
    native = api._load_native()
    area = native.surface_area(np.ascontiguousarray(api._as_points(points), dtype=np.float64))["area"]
    return _clamp_faces(EDGE_FACTOR ** 2 * area / edge_length ** 2)


def _clamp_faces(faces):
    return int(min(max(round(faces), 6), 2**31 - 1))


def api_density(mode, value, subdivision_levels=0, points=None) -> dict:
    """{"target_faces": ..., "leaf_size": ...} of quad_mesh for one of MODES.

    "leaf_size" scales k by 4 per subdivision level, "edge_length" needs the points (and gives the
    first run's face count: see mesh_at_edge_length for the correction).
    """
    if mode == "faces":
        return {"target_faces": value}
    if mode == "leaf_size":
        return {"target_faces": None, "leaf_size": int(value) * 4 ** int(subdivision_levels)}
    if mode == "edge_length":
        if points is None:
            raise ValueError("an edge length needs the points to find the face count")
        return {"target_faces": faces_for_edge_length(points, value)}
    raise ValueError("the density mode must be one of %s; got %r" % (", ".join(MODES), mode))


def quad_mesh(points, mode, value, options, progress=None, mesher=None):
    """scanquad.quad_mesh at the density (mode, value) with the other keyword ``options``.

    For "edge_length" the first run takes its face count from the surface; while the result's mean
    edge length is more than EDGE_TOLERANCE off, up to EDGE_RUNS runs in all correct the count (see
    _next_faces), and the nearest result is returned. ``progress(stage, fraction)`` is called as quad_mesh calls it,
    and with ``("edge_length_run", run)`` before each further run. The report gets ``density``:
    mode, value, target_faces and, for a length, mean_edge_length and runs.
    """
    mesher = mesher or api.quad_mesh
    options = dict(options)
    levels = options.get("subdivision_levels", 0)
    if mode != "edge_length":
        options.update(api_density(mode, value, levels))
        mesh = mesher(points, progress=progress, **options)
        mesh.report["density"] = {"mode": mode, "value": value,
                                  "target_faces": options.get("target_faces")}
        return mesh
    edge_length = _check_length(value)
    faces = faces_for_edge_length(points, edge_length)
    tries = []  # (how far off, faces, mean edge length, mesh)
    while True:
        if tries and progress is not None and progress("edge_length_run", float(len(tries))) is False:
            raise api.Cancelled("quad_mesh was cancelled by its progress callback")
        mesh = mesher(points, progress=progress, **dict(options, target_faces=faces))
        mean = mean_edge_length(mesh.vertices, mesh.quads)
        tries.append((abs(mean / edge_length - 1.0), faces, mean, mesh))
        following = _next_faces(tries, edge_length)
        if tries[-1][0] <= EDGE_TOLERANCE or len(tries) == EDGE_RUNS or following in {t[1] for t in tries}:
            break
        faces = following
    _, faces, mean, mesh = min(tries, key=lambda t: t[0])
    mesh.report["density"] = {"mode": mode, "value": edge_length, "target_faces": faces,
                              "mean_edge_length": mean, "runs": len(tries)}
    return mesh


def _next_faces(tries, edge_length):
    """The face count of the next run, from the (off, faces, mean edge length, mesh) tries so far:
    along the line on log scales through the nearest tries on either side of the length asked
    when there are such (regula falsi: the mean edge length of a scan's mesh does not fall
    evenly with the count), else through the last two, else as faces ~ 1 / length**2 (uniform
    quads). The slope is kept within [-1, -0.2] so that a noisy pair cannot send the count far."""
    longer = [t for t in tries if t[2] > edge_length]
    shorter = [t for t in tries if 0 < t[2] <= edge_length]
    if longer and shorter:
        a, b = min(longer, key=lambda t: t[2]), max(shorter, key=lambda t: t[2])
    elif len(tries) >= 2:
        a, b = tries[-2], tries[-1]
    else:
        a = b = tries[-1]
    _, faces, mean, _ = b
    if mean <= 0:
        return faces
    slope = -0.5
    if a is not b and a[1] != faces and a[2] > 0 and a[2] != mean:
        slope = min(max(math.log(mean / a[2]) / math.log(faces / a[1]), -1.0), -0.2)
    return _clamp_faces(faces * (edge_length / mean) ** (1.0 / slope))
