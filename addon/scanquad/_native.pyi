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
    """vertices: #V by 3 float64; quads: #F by 4 int32. Returns the check's dict."""

def mesh_quality(points: np.ndarray, vertices: np.ndarray, quads: np.ndarray, folds: bool = ...) -> dict[str, Any]:
    """points: #P by 3, vertices: #V by 3 float64; quads: #F by 4 int32. Returns the figures' dict."""

def transfer_colors(
    points: np.ndarray, colors: np.ndarray, vertices: np.ndarray, quads: np.ndarray, neighbors: int = ..., threads: int = ...
) -> tuple[np.ndarray, dict[str, Any]]:
    """points: #P by 3 float32 or float64; colors: #P by 3 or 4 uint8, uint16, float32 or float64 (any strides);
    vertices: #V by 3, quads: #F by 4. Returns (#V by 3 or 4 float32 colours in 0-1, stats)."""
