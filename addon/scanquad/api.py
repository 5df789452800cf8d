"""The numpy-level API: validation in Python, the work in the compiled ``_native`` module.

No bpy here: this module is used unchanged by the Blender add-on, by headless scripts and by
plain ``/usr/bin/python3``.
"""

from __future__ import annotations

import math
import numbers
import sys
import time
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

ALIGN_MODES = ("axis", "adaptive", "adaptive_regular")
TOPOLOGY_MODES = ("sphere", "auto")

# Named option sets. "raw" is the paper's plain output; "quality" is what we recommend to artists.
PRESETS = {
    "raw": {
        "align": "axis",
        "topology": "sphere",
        "rectify_iterations": 0,
        "smooth_iterations": 0,
        "subdivision_levels": 0,
        "fill_size_weight": 0.0,
        "reduce_singularities": False,
        "untangle": False,
        "repair_corners": False,
        "unfold_pleats": False,
        "reconnect_bad_quads": False,
        "surface_adjacency": False,
    },
    # What we recommend to artists (docs/benchmarks.md, "Mesh optimisation"): a quarter of the faces
    # optimised, then one Catmull-Clark level projected onto the scan and relaxed again, so three
    # vertices in four are regular by construction. topology "auto": the genus and the separate
    # pieces come from the data ("Topology from the data"). align "adaptive_regular": the shape's
    # own axes, so the result depends less on how the scan lies, and the reduction free to trade
    # flow for regular vertices and well-shaped quads (the clean clouds' bad quads: 24 in axis mode,
    # 3 with it; "Mesh optimisation", "The quality preset's alignment").
    "quality": {
        "align": "adaptive_regular",
        "topology": "auto",
        "rectify_iterations": 3,
        "smooth_iterations": 20,
        "subdivision_levels": 1,
        "project_subdivision": True,
        "fill_size_weight": 0.5,
        "reduce_singularities": True,
        "untangle": False,
        "repair_corners": True,
        "unfold_pleats": False,
        "reconnect_bad_quads": True,
        "surface_adjacency": True,
    },
    # The same optimisation at the full face count, without subdivision: closest to the scan.
    "detail": {
        "align": "axis",
        "topology": "auto",
        "rectify_iterations": 3,
        "smooth_iterations": 10,
        "subdivision_levels": 0,
        "fill_size_weight": 0.5,
        "reduce_singularities": True,
        "untangle": False,
        "repair_corners": True,
        "unfold_pleats": False,
        "reconnect_bad_quads": True,
        "surface_adjacency": True,
    },
}


class Cancelled(Exception):
    """Raised by :func:`quad_mesh` when the progress callback returned False."""


class NativeModuleError(ImportError):
    """The compiled module ``scanquad._native`` is missing or was built for another Python."""


def _native_file_hint() -> str:
    import sysconfig

    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    return "_native" + suffix


def native_status() -> dict:
    """What is known about the compiled module, without raising.

    Returns a dict with ``ok`` (bool), ``python`` (the running interpreter's version),
    ``expected_file`` (the module file name this Python loads), ``found_files`` (the ``_native``
    files next to this package) and ``error`` (the import error text, or None).
    """
    import os

    here = os.path.dirname(os.path.abspath(__file__))
    found = sorted(name for name in os.listdir(here) if name.startswith("_native"))
    status = {
        "ok": True,
        "python": "%d.%d.%d" % sys.version_info[:3],
        "expected_file": _native_file_hint(),
        "found_files": found,
        "error": None,
    }
    try:
        _load_native()
    except NativeModuleError as exc:
        status["ok"] = False
        status["error"] = str(exc)
    return status


def _load_native():
    try:
        from . import _native
    except ImportError as exc:
        import os

        here = os.path.dirname(os.path.abspath(__file__))
        found = sorted(name for name in os.listdir(here) if name.startswith("_native"))
        running = "%d.%d" % sys.version_info[:2]
        if found:
            what = "found %s, but this Python (%s) cannot load it: %s" % (", ".join(found), running, exc)
        else:
            what = "no compiled module next to %s" % here
        raise NativeModuleError(
            "ScanQuad's compiled core is not usable: %s. This Python %s needs %s. Build it with "
            "'bash blender_scripts/setup.sh' from the ScanQuad source folder (it builds for "
            "/usr/bin/python3, Python 3.11, which Blender 3.4 and 4.1+ run too)."
            % (what, running, _native_file_hint())
        ) from exc
    return _native


@dataclass
class QuadMesh:
    """A closed quad mesh: ``vertices`` (#V by 3 float64), ``quads`` (#F by 4 int32,
    counter-clockwise seen from outside), the run's ``report`` dict and, when the points carried
    colours, ``colors`` (#V by 3 or 4 float32 in 0-1; else None)."""

    vertices: np.ndarray
    quads: np.ndarray
    report: dict = field(default_factory=dict)
    colors: Optional[np.ndarray] = None

    def triangles(self) -> np.ndarray:
        """#F*2 by 3 int32: each quad split along its diagonal 0-2."""
        q = self.quads
        return np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]], axis=0)

    def __repr__(self) -> str:
        return "QuadMesh(%d vertices, %d quads)" % (len(self.vertices), len(self.quads))


def _as_points(points) -> np.ndarray:
    """#P by 3 float32/float64 array, any memory layout, copied only when the dtype needs it."""
    try:
        arr = np.asarray(points)
    except Exception as exc:  # ragged lists and the like
        raise ValueError("points must be an N by 3 array of numbers: %s" % exc) from None
    if arr.dtype.kind in "iub" or arr.dtype == np.float16:
        arr = arr.astype(np.float64)
    elif arr.dtype.kind != "f":
        raise ValueError(
            "points must hold real numbers (float32 or float64); got dtype %s" % arr.dtype
        )
    elif arr.dtype not in (np.float32, np.float64):
        arr = arr.astype(np.float64)  # longdouble
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(
            "points must be an N by 3 array (one x, y, z row per point); got shape %s"
            % (arr.shape,)
        )
    return arr


def _as_colors(colors, points) -> np.ndarray:
    """#P by 3 or 4 colours as uint8, uint16, float32 or float64 (any memory layout), checked
    against the #P by 3 points they go with."""
    try:
        arr = np.asarray(colors)
    except Exception as exc:
        raise ValueError("colors must be an N by 3 or N by 4 array of numbers: %s" % exc) from None
    if arr.ndim != 2 or arr.shape[1] not in (3, 4):
        raise ValueError("colors must be an N by 3 (RGB) or N by 4 (RGBA) array, one row per point;"
                         " got shape %s" % (arr.shape,))
    if len(arr) != len(points):
        raise ValueError("colors must have one row per point: %d points but %d colour rows"
                         % (len(points), len(arr)))
    if arr.dtype.kind in "iu" and arr.dtype not in (np.uint8, np.uint16):
        lo, hi = (int(arr.min()), int(arr.max())) if arr.size else (0, 0)
        if lo < 0 or hi > 255:
            raise ValueError("integer colors must be 0-255 (or uint16 0-65535); got values from %d to"
                             " %d" % (lo, hi))
        arr = arr.astype(np.uint8)
    elif arr.dtype.kind == "f" and arr.dtype not in (np.float32, np.float64):
        arr = arr.astype(np.float64)  # float16, longdouble
    elif arr.dtype.kind not in "uf":
        raise ValueError("colors must be uint8 (0-255), uint16 (0-65535) or floats (0-1); got dtype %s"
                         % arr.dtype)
    if arr.dtype.kind == "f" and arr.size and not (arr.min() >= 0.0 and arr.max() <= 1.0):
        # Rows whose point is not finite are dropped with their colours: only the others count.
        bad = ~((arr >= 0.0) & (arr <= 1.0)).all(axis=1) & np.isfinite(points).all(axis=1)
        if bad.any():
            row = int(np.argmax(bad))
            raise ValueError("colors: float colours must lie in 0-1, but row %d holds (%s); divide 0-255"
                             " colours by 255 (or pass them as uint8) and replace NaN"
                             % (row, ", ".join("%g" % c for c in arr[row])))
    return arr


# The largest whole number any option takes: vertex indices are int32.
_MAX_COUNT = 2**31 - 1


def _count(name, value, minimum, allow_none=False, maximum=_MAX_COUNT):
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError("%s must be a whole number; got %r" % (name, value))
    value = int(value)
    if value < minimum:
        raise ValueError("%s must be at least %d; got %d" % (name, minimum, value))
    if value > maximum:
        raise ValueError("%s must be at most %d; got %d" % (name, maximum, value))
    return value


def _real(name, value, lo, hi):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError("%s must be a number from %g to %g; got %r" % (name, lo, hi, value))
    value = float(value)
    if not lo <= value <= hi:
        raise ValueError("%s must be from %g to %g; got %g" % (name, lo, hi, value))
    return value


def quad_mesh(
    points,
    target_faces=None,
    leaf_size=100,
    align="axis",
    rectify_iterations=0,
    smooth_iterations=0,
    subdivision_levels=0,
    progress=None,
    *,
    fill_weights=(0.5, 0.5),
    topology="sphere",
    fill_data_weight=None,
    fill_size_weight=0.0,
    interconnect_lambda=4.0,
    reduce_singularities=False,
    project_subdivision=True,
    untangle=False,
    repair_corners=False,
    unfold_pleats=False,
    reconnect_bad_quads=False,
    surface_adjacency=False,
    align_depth=8,
    threads=0,
    colors=None,
) -> QuadMesh:
    """Mesh an unoriented point cloud into a closed, manifold, outward-oriented quad mesh.

    points:             #P by 3 array-like of float32 or float64, any memory layout.
    target_faces:       final face count (met to the nearest achievable 4T-2, times 4 per
                        subdivision level); None: use leaf_size.
    leaf_size:          k of the paper: nodes holding more than k samples are split.
    align:              "axis" (the paper's default split planes), "adaptive" (robust principal
                        axes per node, paper 5.1: the quads follow the shape, and the singularity
                        reduction keeps that flow) or "adaptive_regular" (the same axes, but the
                        reduction may cut across the flow for regular vertices and well-shaped
                        quads: more faces to collapse and a corner floor before subdivision, as
                        in "axis").
    rectify_iterations: rounds of tile rectification before the interconnection.
    smooth_iterations:  rounds of constrained smoothing after the fill-up.
    subdivision_levels: Catmull-Clark levels after smoothing (0-3).
    progress:           callable(stage: str, fraction: float) -> bool; returning False cancels
                        and raises Cancelled.
    fill_weights:       (lambda_phi, lambda_theta) of the fill-up objective; they must sum to 1.
    topology:           "sphere" (the paper: one closed genus-0 piece) or "auto" (the genus and
                        the separate pieces from the data: the cloud is split into connected
                        pieces, debris is dropped, handles are bridged; report["genus"] and
                        report["components"] say what was found, report["genus_estimate"] how
                        many handles the samples show (-1: unknown, as for an open scan), and a
                        warning says when the resolution was too coarse to open them all).
    fill_data_weight:   weight of the fill-up's data term (quads far from every sample close
                        last); None: 0 (the paper's objective) with "sphere", 1 with "auto".
    fill_size_weight:   weight of a size term beyond the paper (0: the paper's objective) that
                        keeps the last fill-up quads from spanning wide gaps.
    interconnect_lambda: the lambda of the lambda*m distance threshold of the interconnection.
    reduce_singularities: edge rotations and diagonal collapses (Tarini et al. 2010) after the
                        fill-up that raise the share of valence-4 vertices and remove folded
                        quads (facing against the samples' oriented surface: they collapse
                        first; report["optimisation"]["singularity_unfolded"] counts those
                        removed); each keeps every guarantee. The mesh is built finer and collapsed
                        back, so the face count is the one asked (below 30 faces a few
                        collapses may remove faces).
    project_subdivision: move the vertices added by subdivision onto a local fit of the nearest
                        samples (detail from the scan) instead of only rounding the base mesh.
    untangle:           find folded regions (faces facing against the samples' oriented
                        surface, a pleat where the mesh doubles back) before the smoothing, and
                        again after a subdivision's projection, and re-embed them with the
                        topology unchanged, fold-free or with fewer folds;
                        report["optimisation"]["untangled_regions"] counts the re-embeddings
                        kept, ["folded_faces"] the folded faces found.
    repair_corners:     last, move the vertices of quads with a reflex or near-degenerate corner
                        (or folded against the samples) along the scan until the quads around
                        them are well shaped; the count of such quads never grows, and only
                        positions change. report["optimisation"]["corners_bad_before"] and
                        ["corners_bad_after"] count them.
    unfold_pleats:      with untangle, last: where quads are left with a bad corner, the folds
                        at them (pleats no disk holds, such as an annulus about a torus's inner
                        ring) are relaxed on the samples in regions grown up to a quarter of the
                        mesh, untangled again and the corners repaired again (with
                        repair_corners); that result is kept if it has fewer bad quads and no
                        more folded ones. Where bad quads remain, a second pass does the same
                        for the faces standing more than 70 degrees across the surface (pleats
                        that fold no face). Both together leave the samples at most 5% farther.
                        report["optimisation"]["unfolded_regions"] counts the regions of the
                        kept results (0 if none was kept). Only positions change.
    reconnect_bad_quads: last: where quads keep a bad corner (the connectivity forces it: a
                        sliver next to a quad folded right over, a quad twisted about a thin
                        tube), each of their edges is rotated in turn (the two quads on it become
                        the two others of their hexagon, as in the singularity reduction) and the
                        corners around repaired; the best rotation is kept if the mesh then has
                        fewer bad quads, no more folded ones and the samples no more than 5%
                        farther. Without repair_corners the corners are repaired first. Nothing
                        is rotated when more than 15% of the quads are folded (a base too coarse
                        for the shape). The face count, genus and every guarantee are kept; a kept
                        rotation makes up to four vertices irregular. report["optimisation"]
                        ["reconnected_edges"] counts the rotations kept.
    surface_adjacency:  join vertices only where the samples show them adjacent along the surface
                        (their k-nearest-neighbour graph), not merely near in space: kd-tree
                        nodes holding several pieces of surface (two ears, both sheets of a thin
                        part) are split by piece, and the tiles, the interconnection and the
                        fill-up connect adjacent leaves only, so no quad webs across a gap.
                        report["interconnect_pieces"] counts the disks the interconnection left
                        apart, report["fallbacks"]["fillup_off_surface"] the fill-up quads whose
                        new edge is not along the surface.
    align_depth:        align="adaptive" or "adaptive_regular": kd-tree nodes down to this
                        depth (root 0) may take their own robust principal axes where their
                        shape differs (0-16).
    threads:            threads for the kd-tree and the leaf fits; 0: all cores. The result is
                        the same for every thread count.
    colors:             None, or the points' colours: #P by 3 (RGB) or 4 (RGBA), uint8 (0-255),
                        uint16 (0-65535) or floats (0-1). The result's ``colors`` (#V by 3 or 4
                        float32 in 0-1) holds each vertex's distance-weighted mean of its 8 nearest
                        samples on its own side of the surface (never from the other side of a
                        thin part); points with non-finite coordinates drop their colours with
                        them. report["colors"] counts the vertices coloured from samples and those
                        (far from every sample, across a filled hole) that took their
                        neighbours' colour; report["seconds"]["colors"] is its time.
    """
    arr = _as_points(points)
    color_array = None if colors is None else _as_colors(colors, arr)
    target_faces = _count("target_faces", target_faces, 6, allow_none=True)
    leaf_size = _count("leaf_size", leaf_size, 1)
    rectify_iterations = _count("rectify_iterations", rectify_iterations, 0, maximum=1000)
    smooth_iterations = _count("smooth_iterations", smooth_iterations, 0, maximum=1000)
    subdivision_levels = _count("subdivision_levels", subdivision_levels, 0)
    if subdivision_levels > 3:
        raise ValueError("subdivision_levels must be 0 to 3; got %d" % subdivision_levels)
    if align not in ALIGN_MODES:
        raise ValueError("align must be one of %s; got %r" % (", ".join(ALIGN_MODES), align))
    if progress is not None and not callable(progress):
        raise ValueError("progress must be a callable(stage, fraction) -> bool, or None")
    try:
        w_phi, w_theta = (float(w) for w in fill_weights)
    except (TypeError, ValueError):
        raise ValueError("fill_weights must be two numbers (lambda_phi, lambda_theta)") from None
    if not (w_phi >= 0 and w_theta >= 0 and abs(w_phi + w_theta - 1.0) <= 1e-9):  # NaN fails too
        raise ValueError(
            "fill_weights must be two non-negative numbers summing to 1; got (%g, %g)"
            % (w_phi, w_theta)
        )
    fill_size_weight = _real("fill_size_weight", fill_size_weight, 0.0, 100.0)
    if topology not in TOPOLOGY_MODES:
        raise ValueError("topology must be one of %s; got %r" % (", ".join(TOPOLOGY_MODES), topology))
    if fill_data_weight is None:
        fill_data_weight = 1.0 if topology == "auto" else 0.0
    try:
        fill_data_weight = float(fill_data_weight)
    except (TypeError, ValueError):
        raise ValueError("fill_data_weight must be a number or None; got %r" % (fill_data_weight,)) from None
    if not 0.0 <= fill_data_weight <= 100.0:
        raise ValueError("fill_data_weight must be between 0 and 100; got %g" % fill_data_weight)
    interconnect_lambda = _real("interconnect_lambda", interconnect_lambda, 1.0, 10.0)
    align_depth = _count("align_depth", align_depth, 0)
    if align_depth > 16:
        raise ValueError("align_depth must be 0 to 16; got %d" % align_depth)
    threads = _count("threads", threads, 0)
    if threads > 64:
        raise ValueError("threads must be 0 (all cores) to 64; got %d" % threads)
    for name, flag in (("reduce_singularities", reduce_singularities), ("project_subdivision", project_subdivision),
                       ("untangle", untangle), ("repair_corners", repair_corners),
                       ("unfold_pleats", unfold_pleats), ("reconnect_bad_quads", reconnect_bad_quads),
                       ("surface_adjacency", surface_adjacency)):
        if not isinstance(flag, (bool, np.bool_)):
            raise ValueError("%s must be True or False; got %r" % (name, flag))

    native = _load_native()
    options = {
        "target_faces": 0 if target_faces is None else target_faces,
        "leaf_size": leaf_size,
        "align": align,
        "rectify_iterations": rectify_iterations,
        "smooth_iterations": smooth_iterations,
        "subdivision_levels": subdivision_levels,
        "fill_weight_phi": w_phi,
        "fill_weight_theta": w_theta,
        "fill_weight_size": fill_size_weight,
        "topology": topology,
        "fill_weight_data": fill_data_weight,
        "interconnect_lambda": interconnect_lambda,
        "reduce_singularities": bool(reduce_singularities),
        "project_subdivision": bool(project_subdivision),
        "untangle": bool(untangle),
        "repair_corners": bool(repair_corners),
        "unfold_pleats": bool(unfold_pleats),
        "reconnect_bad_quads": bool(reconnect_bad_quads),
        "surface_adjacency": bool(surface_adjacency),
        "align_depth": align_depth,
        "threads": threads,
    }
    try:
        vertices, quads, report = native.quad_mesh(arr, options, progress)
    except native.Cancelled:
        raise Cancelled("quad_mesh was cancelled by its progress callback") from None
    mesh = QuadMesh(vertices, quads, report)
    if color_array is not None:
        start = time.perf_counter()
        mesh.colors, report["colors"] = native.transfer_colors(arr, color_array, vertices, quads,
                                                               threads=threads)
        seconds = report.setdefault("seconds", {})
        total = seconds.pop("total", 0.0)
        seconds["colors"] = time.perf_counter() - start
        seconds["total"] = total + seconds["colors"]
    return mesh


def check_mesh(vertices, quads, self_intersections=True) -> dict:
    """Check a quad mesh against ScanQuad's guarantees.

    vertices: #V by 3 array-like of numbers; quads: #F by 4 array-like of vertex indices.
    Returns a dict: quads_only, all_vertices_used, finite, watertight (every edge in exactly two
    faces), oriented (once in each direction), manifold (edge- and vertex-manifold: one fan per
    vertex), signed_volume, outward, euler, components, genus (None unless closed, oriented and
    manifold), self_intersections (pairs of quads that intersect and share no vertex, from exact
    tests: see :func:`self_intersections`; None with self_intersections=False, which skips that
    test, the only costly one), plus counts (vertices, faces, edges, boundary_edges) and valence
    shares.
    """
    v, q = _mesh_arrays(vertices, quads, "quads", 4)
    native = _load_native()
    result = native.check_mesh(v, q)
    result["self_intersections"] = (
        native.self_intersections(v, q.ravel(), np.arange(0, 4 * len(q) + 1, 4, dtype=np.int64))[0]
        if self_intersections else None
    )
    return result


def self_intersections(vertices, faces, sizes=None, pairs=False, threads=1):
    """Pairs of faces that intersect and share no vertex.

    vertices: #V by 3 array-like of numbers. faces: #F by 3 triangles or #F by 4 quads (vertex
    indices); or, with sizes (#F corner counts), the flat list of every face's corners, one face
    after another, for any polygons. Faces are fanned from their first corner into triangles (a
    quad split along its 0-2 diagonal, as ``QuadMesh.triangles`` splits it); a pair of faces counts
    once whichever of their triangles meet. The tests are exact: faces that only touch count,
    zero-area triangles and faces with a non-finite corner are left out.
    threads: worker threads (0: all cores); the result is the same for any count.
    Returns the count, or with pairs=True (count, #count by 2 int32 array of face pairs (f, g),
    f < g, in increasing order).
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError("vertices must be an N by 3 array; got shape %s" % (v.shape,))
    if sizes is None:
        f = np.asarray(faces)
        if f.size == 0:
            f = f.astype(np.int32).reshape(0, f.shape[-1] if f.ndim == 2 and f.shape[-1] in (3, 4) else 3)
        if f.ndim != 2 or f.shape[1] not in (3, 4):
            raise ValueError("faces must be an F by 3 or F by 4 array of vertex indices (or give sizes); "
                             "got shape %s" % (f.shape,))
        corners = f.ravel()
        offsets = np.arange(0, f.size + 1, f.shape[1], dtype=np.int64)
    else:
        corners = np.asarray(faces).ravel()
        if corners.size == 0:
            corners = corners.astype(np.int32)
        n = np.asarray(sizes)
        if n.ndim != 1 or n.dtype.kind not in "iu" or (n.size and n.min() < 0):
            raise ValueError("sizes must be a flat array of corner counts, one per face")
        offsets = np.concatenate([[0], np.cumsum(n, dtype=np.int64)])
        if offsets[-1] != len(corners):
            raise ValueError("sizes add up to %d corners, but faces holds %d" % (offsets[-1], len(corners)))
    _check_indices(corners, len(v), "faces")
    threads = _count("threads", threads, 0, maximum=64)
    count, found = _load_native().self_intersections(
        np.ascontiguousarray(v), np.ascontiguousarray(corners, dtype=np.int32), offsets, bool(pairs), threads)
    return (count, found) if pairs else count


def _check_indices(indices, num_vertices, name):
    if indices.dtype.kind not in "iu":
        raise ValueError("%s must hold integer vertex indices; got dtype %s" % (name, indices.dtype))
    if indices.size and (indices.min() < 0 or indices.max() >= num_vertices):
        raise ValueError(
            "%s refer to vertex %d, but there are only %d vertices"
            % (name, int(indices.max()) if indices.max() >= num_vertices else int(indices.min()), num_vertices)
        )


def _mesh_arrays(vertices, faces, name, width):
    """(#V by 3 float64, #F by width int32) contiguous arrays, validated."""
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError("vertices must be an N by 3 array; got shape %s" % (v.shape,))
    if f.size == 0:
        f = f.reshape(0, width)
    if f.ndim != 2 or f.shape[1] != width:
        raise ValueError("%s must be an F by %d array of vertex indices; got shape %s" % (name, width, f.shape))
    _check_indices(f, len(v), name)
    return np.ascontiguousarray(v), np.ascontiguousarray(f, dtype=np.int32)


def mesh_quality(points, vertices, quads, folds=False) -> dict:
    """Figures of a quad mesh against the samples it was made from (the optimisation benchmark's).

    points: #P by 3 samples; vertices: #V by 3; quads: #F by 4 vertex indices.
    Returns a dict: bad_corner_share (quads with a reflex or near-degenerate corner, a corner whose
    signed sine about the quad's normal is below sin 10 degrees), reflex_share (signed sine <= 0),
    worst_corner_sine, valence_deviation (sum of (valence - 4)^2), mean_distance and max_distance
    (from the samples to the quads split along their 0-2 diagonals).
    With folds=True also folded_share (quads facing against the samples' own orientation, as the
    untangling judges them; no ground truth needed) and bad_at_fold_share (quads with a bad corner
    that are folded or share a vertex with a folded quad). The samples' orientation makes it slower.
    """
    native = _load_native()
    return native.mesh_quality(
        np.ascontiguousarray(_as_points(points), dtype=np.float64),
        np.ascontiguousarray(vertices, dtype=np.float64),
        np.ascontiguousarray(quads, dtype=np.int32),
        bool(folds),
    )
