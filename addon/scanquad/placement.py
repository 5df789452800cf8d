"""Where a result goes, with no bpy: large (georeferenced) coordinates and scaled sources.

Blender keeps vertices and object locations in float32, and so do PLY files written in float, glTF
and most viewers: at 4.65e6 a float32 steps by 0.5. A result whose points lie far from the origin
is therefore re-centred: its vertices are stored relative to an offset (the cloud's centre, rounded
to a float32 so that an object location or a glTF node translation holds it exactly) and the
offset goes into the object's location, the node's translation and the JSON report.
"""

from __future__ import annotations

import numpy as np

#: re-centred when the cloud's centre lies farther from the origin than this many times its size
FAR = 10.0
#: coordinates at least this large are taken to be georeferenced when the points all coincide
_GEO = 1e5


def recentre_offset(points) -> np.ndarray:
    """3 float64: the offset to store #P by 3 points (or vertices) relative to, as float32.

    Zeros unless the bounding box's centre lies farther from the origin than FAR times the box's
    largest extent; then that centre rounded to a multiple of the largest power of two within the
    extent (a round number, such as (500000, 4650000, 0) for a bunny-sized scan there) and to
    float32 (exact in Blender and glTF).
    """
    p = np.asarray(points, dtype=np.float64)
    p = p[np.all(np.isfinite(p), axis=1)] if len(p) else p
    if len(p) == 0:
        return np.zeros(3)
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre = 0.5 * lo + 0.5 * hi
    extent = float((hi - lo).max())
    if np.linalg.norm(centre) <= FAR * extent:
        return np.zeros(3)
    step = 2.0 ** np.floor(np.log2(extent)) if extent > 0 else 1.0
    return (np.round(centre / step) * step).astype(np.float32).astype(np.float64)


def float32_precision_note(points):
    """None, or a sentence saying that #P by 3 coordinates held as float32 (as Blender holds
    vertices) have already lost precision.

    They have when the float32 step at their largest coordinate is coarser than a quarter of the
    points' spacing (estimated as the largest extent over the square root of the count, as for a
    surface); when they all coincide, when they are georeferenced-large (1e5 and more).
    """
    p = np.asarray(points, dtype=np.float64)
    if len(p) == 0:
        return None
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) == 0:
        return None
    magnitude = float(np.abs(p).max())
    step = float(np.spacing(np.float32(magnitude)))
    extent = float((p.max(axis=0) - p.min(axis=0)).max())
    spacing = extent / np.sqrt(len(p))
    if (spacing > 0 and step <= 0.25 * spacing) or (spacing == 0 and magnitude < _GEO):
        return None
    what = ("coarser than a quarter of the points' spacing (about %.3g)" % spacing if spacing > 0
            else "and every point fell onto the same one")
    return ("the source's float32 coordinates have already lost precision: they lie up to %.3g "
            "units from the object's origin, where float32 steps by %.3g, %s. Re-import the scan "
            "with its offset moved into the object's location, or mesh the file with "
            "blender_scripts/quadmesh.py, which keeps its double precision" % (magnitude, step, what))


def metric_frame(matrix):
    """(P, P^-1), 3 by 3 float64, for the 3 by 3 (or 4 by 4) world matrix of a source.

    P is the symmetric factor of the polar decomposition matrix = U P (U a rotation, or a rotation
    and a mirror): points P @ local have the source's world lengths and keep its own axes, so quads
    meshed on them are uniform in world space under a non-uniform scale, and P^-1 brings the
    result back into the source's local space. The identity when the matrix has no scale.
    """
    a = np.asarray(matrix, dtype=np.float64)[:3, :3]
    u, s, vt = np.linalg.svd(a)
    if s.min() <= 0 or not np.all(np.isfinite(s)):
        return np.eye(3), np.eye(3)  # a degenerate scale: mesh in the local space
    if np.allclose(s, 1.0, rtol=0, atol=1e-6):
        return np.eye(3), np.eye(3)
    p = vt.T @ np.diag(s) @ vt
    p_inv = vt.T @ np.diag(1.0 / s) @ vt
    return p, p_inv
