"""Type stub of the compiled core. Use the functions of the scanquad package instead."""

from typing import Any, Callable, Optional

import numpy as np

class Cancelled(Exception): ...
class InvalidInput(ValueError): ...

def quad_mesh(
    points: np.ndarray,
    options: dict[str, Any],
    progress: Optional[Callable[[str, float], Optional[bool]]] = ...,
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """points: #P by 3 float32 or float64 (any strides). Returns (#V by 3 float64 vertices,
    #F by 4 int32 quads, report)."""

def check_mesh(vertices: np.ndarray, quads: np.ndarray) -> dict[str, Any]:
    """vertices: #V by 3 float64; quads: #F by 4 int32. Returns the check's dict (without
    self_intersections, which scanquad.check_mesh adds from self_intersections below)."""

def self_intersections(
    vertices: np.ndarray, corners: np.ndarray, offsets: np.ndarray, list_pairs: bool = ..., threads: int = ...
) -> tuple[int, Optional[np.ndarray]]:
    """vertices: #V by 3 float64; corners: #C int32, face after face; offsets: #F + 1 int64 (face f
    has corners[offsets[f]:offsets[f + 1]]). Returns (the number of face pairs that intersect and
    share no vertex, #K by 2 int32 pairs (f, g), f < g, increasing, or None without list_pairs)."""

def mesh_quality(points: np.ndarray, vertices: np.ndarray, quads: np.ndarray, folds: bool = ...) -> dict[str, Any]:
    """points: #P by 3, vertices: #V by 3 float64; quads: #F by 4 int32. Returns the figures' dict."""
