"""Point files with their colours, with numpy only (no bpy); pointio reads the points.

``read_cloud(path)`` returns a :class:`Cloud`: the points as ``pointio.read_points`` gives them,
and their colours when the file has some:

- PLY: vertex properties ``red/green/blue`` (``r/g/b``, ``diffuse_red/...`` too, each with an
  optional alpha). ``uchar`` is 0-255 and ``ushort`` 0-65535; floats are 0-1, or 0-255 when a
  value exceeds 1; other integer types are 0-255 or, above 255, 0-65535.
- XYZ / TXT / PTS: a title line naming ``r g b`` (or ``red green blue``, each with an optional
  alpha) picks the columns; else 6 columns are ``x y z r g b`` and 7 are ``x y z intensity r g b``
  (the PTS layout). Whether they are 0-1, 0-255 or 0-65535 is decided per file from the values.
- NPY: an (N, 6) array is ``x y z r g b``, an (N, 7) one ``x y z r g b a``, scaled as columns are.
- OBJ: points only.

Colours come back as uint8 (0-255 files, as stored) or float32 in 0-1, ready for
``scanquad.quad_mesh(points, colors=...)``; ``Cloud.note`` says what was read and how it was
scaled (or why columns that could be colours were not taken). A file without colours reads
exactly as ``pointio.read_points`` reads it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import pointio

#: PLY colour property spellings, each (red, green, blue, alpha)
PLY_SPELLINGS = (
    ("red", "green", "blue", "alpha"),
    ("r", "g", "b", "a"),
    ("diffuse_red", "diffuse_green", "diffuse_blue", "diffuse_alpha"),
)


@dataclass
class Cloud:
    """``points`` (#P by 3), ``colors`` (#P by 3 or 4, uint8 or float32 in 0-1, or None) and
    ``note`` (what the colours are, for reports; "" without colours)."""

    points: np.ndarray
    colors: Optional[np.ndarray] = None
    note: str = ""


def read_cloud(path) -> Cloud:
    """The points of a PLY, XYZ/TXT/PTS, OBJ or NPY file and, when it has them, their colours."""
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix == ".ply":
        return _ply_cloud(path)
    if suffix in (".xyz", ".txt", ".pts"):
        return _columns_cloud(path)
    if suffix == ".npy":
        return _npy_cloud(path)
    return Cloud(pointio.read_points(path))  # OBJ, and the errors of every other path


def scaled(values, kind):
    """(colours, scale) of #P by C raw values: uint8 as stored for whole numbers in 0-255, else
    float32 in 0-1; scale says "0-1", "0-255" or "0-65535". kind: "u8" or "u16" (the file's type
    says so), "float" (0-1, or 0-255 when a value exceeds 1) or "any" (0-1, 0-255 or 0-65535, from
    the largest value). (None, reason) when they cannot be colours (negative, not finite, too large)."""
    values = np.asarray(values)
    if kind == "u8":
        return values.astype(np.uint8, copy=False), "0-255"
    if kind == "u16":
        return (values / 65535.0).astype(np.float32), "0-65535"
    if values.dtype.kind == "f" and not np.isfinite(values).all():
        return None, "some values are not finite"
    lo, hi = (float(values.min()), float(values.max())) if values.size else (0.0, 0.0)
    if lo < 0:
        return None, "values from %g to %g are not colours" % (lo, hi)
    if hi <= 1.0:
        return values.astype(np.float32), "0-1"
    if hi <= 255.0:
        if np.array_equal(values, np.rint(values)):
            return values.astype(np.uint8), "0-255"
        return (values / 255.0).astype(np.float32), "0-255"
    if hi <= 65535.0 and kind == "any":
        return (values / 65535.0).astype(np.float32), "0-65535"
    return None, "values up to %g are not colours" % hi


def _note(where, channels, scale):
    return "colours: %s (%s), %s" % (where, "RGBA" if channels == 4 else "RGB", scale)


# ---------------------------------------------------------------------------------------- PLY

def _ply_cloud(path):
    data = pointio.read_ply_vertices(path)
    points = pointio._stack_xyz(data)
    names = data.dtype.names if hasattr(data, "dtype") else tuple(data)
    for spelling in PLY_SPELLINGS:
        if all(name in names for name in spelling[:3]):
            break
    else:
        return Cloud(points)
    channels = [name for name in spelling if name in names]
    if len(channels) == 4 and spelling[3] != channels[3]:
        channels = channels[:3]
    types = _ply_types(path)
    stored = {types.get(name) for name in channels}
    kind = "u8" if stored == {"u1"} else "u16" if stored == {"u2"} else \
        "float" if all(t and t[0] == "f" for t in stored) else "any"
    raw = np.stack([np.asarray(data[name]) for name in channels], axis=1)
    colors, scale = scaled(raw, kind)
    where = "PLY %s" % "/".join(channels)
    if colors is None:
        return Cloud(points, None, "%s not read: %s" % (where, scale))
    return Cloud(points, colors, _note(where, len(channels), scale))


def _ply_types(path):
    """{property name: numpy type code} of the vertex element, as the header declares them."""
    with open(path, "rb") as f:
        _fmt, elements, _start = pointio._read_ply_header(path, f)
    _index, vertex = pointio._vertex_element(path, elements)
    types = {}
    for prop in vertex.properties:
        if len(prop) == 2:
            types.setdefault(prop[0], prop[1])
    return types


# ------------------------------------------------------------------------------- XYZ/TXT/PTS

def _columns_cloud(path):
    path = pointio._check_file(path)
    width, title = _first_row(path)
    picked = _color_columns(width, title, path.lower().endswith(".pts"))
    if picked is None:
        note = "" if width <= 4 else ("%d columns: no colours read (a title line naming r g b picks"
                                      " them)" % width)
        return Cloud(pointio.read_columns(path), None, note)
    data = pointio.read_columns(path, usecols=(0, 1, 2) + picked)
    points = np.ascontiguousarray(data[:, :3])
    colors, scale = scaled(data[:, 3:], "any")
    where = "columns %s" % ", ".join(str(c + 1) for c in picked)
    if colors is None:
        return Cloud(points, None, "%s not read: %s" % (where, scale))
    return Cloud(points, colors, _note(where, len(picked), scale))


def _first_row(path):
    """(the number of columns of the first data row, the words of the last title or comment line
    before it, lower-cased, or None)."""
    skip, _delimiter, _claimed = pointio._column_layout(path)
    with open(path, "rb") as f:
        head = f.read(1 << 16).decode("utf-8", errors="replace").splitlines()
    title = None
    for number, line in enumerate(head):
        if number < skip:
            words = line.strip().lstrip("#/").replace(",", " ").split()
            if words and not pointio._is_number(words[0]):
                title = [w.lower() for w in words]
            continue
        words = line.split("#")[0].split("//")[0].replace(",", " ").split()
        if words:
            return len(words), title
    return 0, title


def _color_columns(width, title, pts):
    """The indices of the r, g, b (and a) columns, or None."""
    if title and len(title) == width:
        for spelling in (("r", "g", "b", "a"), ("red", "green", "blue", "alpha")):
            if all(name in title for name in spelling[:3]):
                picked = tuple(title.index(name) for name in spelling if name in title)
                return picked if min(picked) >= 3 else None
    if width == 6:
        return (3, 4, 5)
    if width == 7 and (pts or not title):
        return (4, 5, 6)
    return None


# ---------------------------------------------------------------------------------------- NPY

def _npy_cloud(path):
    array = pointio.read_npy_array(path)
    points = pointio.npy_points(array)
    if array.shape[1] not in (6, 7):
        return Cloud(points)
    kind = "u8" if array.dtype == np.uint8 else "u16" if array.dtype == np.uint16 else \
        "float" if array.dtype.kind == "f" else "any"
    colors, scale = scaled(array[:, 3:], kind)
    where = "array columns 4-%d" % array.shape[1]
    if colors is None:
        return Cloud(points, None, "%s not read: %s" % (where, scale))
    return Cloud(points, colors, _note(where, array.shape[1] - 3, scale))
