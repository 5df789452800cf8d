"""Point files in and out, with numpy only (no bpy).

Readers return a #P by 3 float array (float32 when the file stores float32, else float64):

- PLY: ascii, binary_little_endian, binary_big_endian; the ``vertex`` element's x, y, z of any
  numeric type; every other property and element is skipped. Binary sizes are checked against the
  file size before anything is allocated.
- XYZ / TXT / PTS: columns split by whitespace or commas; the first three columns are x, y, z;
  ``#`` and ``//`` start comments; a PTS file may start with a point-count line.
- OBJ: the ``v`` lines only.
- NPY: an (N, 3) or (N, >=3) numeric array, loaded with ``allow_pickle=False``.

Every problem with a file (missing, a folder, truncated, a header that lies, garbage) raises
``ValueError`` with a message that starts with the file name. The points' colours: see
``scanquad.colors.read_cloud``; ``write_ply`` and ``write_obj`` write colours when given them.
"""

from __future__ import annotations

import os
import re
import warnings

import numpy as np

POINT_SUFFIXES = (".ply", ".xyz", ".txt", ".pts", ".obj", ".npy")

_PLY_TYPES = {
    "char": "i1", "int8": "i1",
    "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4",
    "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4",
    "double": "f8", "float64": "f8",
}
_PLY_FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
_PLY_MAX_HEADER = 1 << 20


class _Element:
    """One ``element`` of a PLY header: name, count, [(name, type) or (name, 'list', ...)]."""

    def __init__(self, name, count):
        self.name = name
        self.count = count
        self.properties = []

    @property
    def has_lists(self):
        return any(len(p) > 2 for p in self.properties)

    def dtype(self, order):
        return np.dtype([(name, order + kind) for name, kind in self.properties])


def _fail(path, message):
    raise ValueError("%s: %s" % (os.path.basename(str(path)) or str(path), message))


def _check_file(path):
    path = os.fspath(path)
    if not os.path.exists(path):
        _fail(path, "no such file (%s)" % os.path.abspath(path))
    if os.path.isdir(path):
        _fail(path, "is a folder, not a point file")
    return path


def read_points(path) -> np.ndarray:
    """#P by 3 points from a PLY, XYZ/TXT/PTS, OBJ or NPY file, chosen by the suffix."""
    path = _check_file(path)
    suffix = os.path.splitext(path)[1].lower()
    readers = {
        ".ply": read_ply, ".xyz": read_columns, ".txt": read_columns, ".pts": read_columns,
        ".obj": read_obj, ".npy": read_npy,
    }
    if suffix not in readers:
        _fail(path, "unknown point file type %r; use one of %s"
              % (suffix or "(none)", ", ".join(POINT_SUFFIXES)))
    return readers[suffix](path)


# ---------------------------------------------------------------------------------------- PLY

def _read_ply_header(path, f):
    head = f.read(_PLY_MAX_HEADER)
    if not head.startswith(b"ply"):
        _fail(path, "not a PLY file (it does not start with 'ply')")
    match = re.search(rb"end_header[ \t]*\r?\n", head)
    if match is None:
        _fail(path, "PLY header has no 'end_header' line (truncated or not a PLY file)")
    text = head[: match.start()].decode("ascii", errors="replace")
    fmt, elements = None, []
    for number, line in enumerate(text.splitlines()[1:], start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            if len(words) < 2 or words[1] not in _PLY_FORMATS:
                _fail(path, "unknown PLY format line %d: %r" % (number, line))
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                _fail(path, "bad PLY element line %d: %r" % (number, line))
            elements.append(_Element(words[1], int(words[2])))
        elif words[0] == "property":
            if not elements:
                _fail(path, "PLY property before any element, line %d" % number)
            elements[-1].properties.append(_ply_property(path, words, number))
        else:
            _fail(path, "unexpected PLY header line %d: %r" % (number, line))
    if fmt is None:
        _fail(path, "PLY header has no 'format' line")
    return fmt, elements, match.end()


def _ply_property(path, words, number):
    if len(words) == 5 and words[1] == "list":
        if words[2] not in _PLY_TYPES or words[3] not in _PLY_TYPES:
            _fail(path, "unknown PLY list type on header line %d" % number)
        return (words[4], "list", _PLY_TYPES[words[2]], _PLY_TYPES[words[3]])
    if len(words) != 3 or words[1] not in _PLY_TYPES:
        _fail(path, "bad PLY property line %d: %r" % (number, " ".join(words)))
    return (words[2], _PLY_TYPES[words[1]])


def _vertex_element(path, elements):
    names = [e.name for e in elements]
    if "vertex" not in names:
        _fail(path, "PLY file has no 'vertex' element")
    index = names.index("vertex")
    vertex = elements[index]
    props = [p[0] for p in vertex.properties]
    missing = [axis for axis in "xyz" if axis not in props]
    if missing:
        _fail(path, "PLY vertex element has no %s property" % ", ".join(missing))
    return index, vertex


def read_ply(path) -> np.ndarray:
    """#P by 3 vertex positions of a PLY file (ascii or binary, either byte order)."""
    return _stack_xyz(read_ply_vertices(path))


def read_ply_vertices(path):
    """The scalar properties of a PLY file's vertex element, by name: a numpy structured array
    (binary files, the stored types) or a dict of float64 columns (ascii)."""
    path = _check_file(path)
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        fmt, elements, data_start = _read_ply_header(path, f)
    index, vertex = _vertex_element(path, elements)
    if fmt == "ascii":
        return _read_ply_ascii(path, elements, index, data_start, size)
    order = _PLY_FORMATS[fmt]
    offset = data_start
    for element in elements[:index]:
        if element.has_lists:
            _fail(path, "binary PLY element %r with list properties comes before the vertices;"
                  " this reader needs the vertex element first" % element.name)
        offset += element.count * element.dtype(order).itemsize
    if vertex.has_lists:
        _fail(path, "binary PLY vertex element has list properties; not supported")
    dtype = vertex.dtype(order)
    need = offset + vertex.count * dtype.itemsize
    if need > size:
        _fail(path, "truncated or lying PLY header: it claims %d vertices (%d bytes of data) but"
              " the file has only %d bytes after the header"
              % (vertex.count, vertex.count * dtype.itemsize, max(size - offset, 0)))
    return np.fromfile(path, dtype=dtype, count=vertex.count, offset=offset)


def _stack_xyz(data):
    kinds = {(data[axis].dtype.kind, data[axis].dtype.itemsize) for axis in "xyz"}
    out_type = np.float32 if kinds == {("f", 4)} else np.float64
    out = np.empty((len(data["x"]), 3), dtype=out_type)
    for column, axis in enumerate("xyz"):
        out[:, column] = data[axis]
    return out


def _read_ply_ascii(path, elements, index, data_start, size):
    vertex = elements[index]
    if vertex.has_lists:
        _fail(path, "ascii PLY vertex element has list properties; not supported")
    width = len(vertex.properties)
    if vertex.count * 2 * width > size - data_start:  # each value takes >= 2 characters
        _fail(path, "truncated or lying PLY header: it claims %d vertices but the file has only"
              " %d bytes after the header" % (vertex.count, size - data_start))
    with open(path, "rb") as f:
        f.seek(data_start)
        lines = f.read().splitlines()
    skip = sum(e.count for e in elements[:index])
    rows = lines[skip: skip + vertex.count]
    if len(rows) < vertex.count:
        _fail(path, "truncated PLY file: it claims %d vertices but has only %d vertex lines"
              % (vertex.count, len(rows)))
    try:
        values = np.array(b" ".join(rows).split(), dtype=np.float64)
    except ValueError:
        _fail(path, "PLY vertex lines hold something that is not a number")
    if values.size != vertex.count * width:
        _fail(path, "PLY vertex lines do not all hold %d values" % width)
    values = values.reshape(vertex.count, width)
    # Listed backwards so that the first of repeated names wins.
    return {p[0]: values[:, column] for column, p in reversed(list(enumerate(vertex.properties)))}


def _color_bytes(colors):
    """#P by C uint8 from uint8 colours or floats in 0-1 (rounded, clipped)."""
    colors = np.asarray(colors)
    if colors.dtype == np.uint8:
        return colors
    return np.clip(np.rint(np.asarray(colors, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)


def write_ply(path, points, quads=None, binary=True, byteorder="<", double=False, comments=(), colors=None):
    """Write #P by 3 points (and optionally #F by 4 quads) as PLY: binary (either byte order,
    x, y, z as float32, or float64 with double) or ascii; each of ``comments`` as a comment line.
    colors: #P by 3 or 4 in 0-1 (floats) or uint8, written as uchar red, green, blue (and alpha)."""
    points = np.asarray(points, dtype=np.float64)
    quads = None if quads is None else np.asarray(quads, dtype=np.int32).reshape(-1, 4)
    fmt = "ascii" if not binary else ("binary_little_endian" if byteorder == "<"
                                      else "binary_big_endian")
    kind = "double" if double else "float"
    header = ["ply", "format %s 1.0" % fmt] + ["comment %s" % c for c in comments] + [
        "element vertex %d" % len(points),
        "property %s x" % kind, "property %s y" % kind, "property %s z" % kind]
    if colors is not None:
        colors = _color_bytes(colors)
        header += ["property uchar %s" % name for name in ("red", "green", "blue", "alpha")[:colors.shape[1]]]
        vertex = np.dtype([(axis, byteorder + ("f8" if double else "f4")) for axis in "xyz"]
                          + [("rgba", "u1", (colors.shape[1],))])
        rows = np.empty(len(points), dtype=vertex)
        for column, axis in enumerate("xyz"):
            rows[axis] = points[:, column]
        rows["rgba"] = colors
    if quads is not None:
        header += ["element face %d" % len(quads), "property list uchar int vertex_indices"]
    header.append("end_header")
    with open(path, "wb") as f:
        f.write(("\n".join(header) + "\n").encode("ascii"))
        if binary:
            f.write(points.astype(byteorder + ("f8" if double else "f4")).tobytes() if colors is None
                    else rows.tobytes())
            if quads is not None:
                face = np.dtype([("n", "u1"), ("v", byteorder + "i4", (4,))])
                rows = np.empty(len(quads), dtype=face)
                rows["n"], rows["v"] = 4, quads
                f.write(rows.tobytes())
        else:
            digits = "%.17g" if double else "%.9g"
            if colors is None:
                np.savetxt(f, points, fmt=digits)
            else:
                np.savetxt(f, np.column_stack([points, colors]), fmt=[digits] * 3 + ["%d"] * colors.shape[1])
            if quads is not None:
                np.savetxt(f, np.column_stack([np.full(len(quads), 4), quads]), fmt="%d")


# ------------------------------------------------------------------------------- XYZ/TXT/PTS

def _column_layout(path):
    """(rows to skip, delimiter, claimed count or None) from the first lines of a column file."""
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    if b"\0" in head:
        _fail(path, "binary data in a text point file")
    lines = head.decode("utf-8", errors="replace").splitlines()
    skip, claimed = 0, None
    for line in lines:
        words = line.replace(",", " ").split()
        if not words or words[0].startswith(("#", "//")):
            skip += 1
            continue
        if len(words) == 1 and words[0].isdigit() and claimed is None:
            claimed = int(words[0])  # PTS count line
            skip += 1
            continue
        if not _is_number(words[0]):
            skip += 1  # a column title line such as "x y z"
            continue
        return skip, ("," if "," in line else None), claimed
    return skip, None, claimed


def _is_number(word):
    try:
        float(word)
    except ValueError:
        return False
    return True


def read_columns(path, usecols=(0, 1, 2)) -> np.ndarray:
    """#P by 3: the first three numeric columns of an XYZ/TXT/PTS file (or the columns
    ``usecols``)."""
    path = _check_file(path)
    skip, delimiter, claimed = _column_layout(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "input contained no data": reported below
            data = np.loadtxt(path, usecols=usecols, delimiter=delimiter, comments=("#", "//"),
                              skiprows=skip, dtype=np.float64, ndmin=2, encoding="utf-8")
    except ValueError as exc:
        _fail(path, "not a file of x y z columns (%s)" % exc)
    if len(data) == 0:
        _fail(path, "no points in the file")
    if claimed is not None and claimed != len(data):
        _fail(path, "the count line says %d points but the file holds %d" % (claimed, len(data)))
    return data


def write_xyz(path, points, delimiter=" "):
    """Write #P by 3 points as x y z text columns."""
    np.savetxt(path, np.asarray(points, dtype=np.float64), fmt="%.9g", delimiter=delimiter)


# ---------------------------------------------------------------------------------------- OBJ

_OBJ_VERTEX = re.compile(rb"^v[ \t]+(\S+)[ \t]+(\S+)[ \t]+(\S+)", re.MULTILINE)


def read_obj(path) -> np.ndarray:
    """#P by 3: the ``v`` lines of an OBJ file (faces and everything else ignored)."""
    path = _check_file(path)
    with open(path, "rb") as f:
        text = f.read()
    rows = _OBJ_VERTEX.findall(text)
    if not rows:
        _fail(path, "no 'v x y z' lines in the OBJ file")
    try:
        return np.array(rows, dtype=np.float64)
    except ValueError:
        _fail(path, "an OBJ 'v' line holds something that is not a number")


# OBJ's convention, which Blender's OBJ import and export follow by default: Y up, -Z forward.
# A Z-up point (x, y, z) is written (x, z, -y).
def to_obj_axes(points):
    """#P by 3 Z-up points (Blender's, PLY's, the scanners') in OBJ's Y-up axes."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1)


def from_obj_axes(points):
    """#P by 3 points of an OBJ file (Y up) in Z-up axes, as Blender's OBJ import reads them."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[:, 0], -p[:, 2], p[:, 1]], axis=1)


def write_obj(path, vertices, quads=None, comments=(), smooth=None, colors=None):
    """Write #V by 3 vertices and optional #F by 4 quads (0-based) as OBJ, coordinates in full
    double precision (17 digits), as given (see to_obj_axes); each of ``comments`` as a ``#``
    line, with smooth True or False a smoothing group (``s 1`` or ``s off``) for the faces, and
    colors (#V by 3, or 4 with alpha dropped, in 0-1) as the common ``v x y z r g b`` extension."""
    with open(path, "w") as f:
        for comment in comments:
            f.write("# %s\n" % comment)
        if colors is None:
            np.savetxt(f, np.asarray(vertices, dtype=np.float64), fmt="v %.17g %.17g %.17g")
        else:
            rgb = np.asarray(colors, dtype=np.float64)[:, :3]
            np.savetxt(f, np.column_stack([np.asarray(vertices, dtype=np.float64), rgb]),
                       fmt="v %.17g %.17g %.17g %.6g %.6g %.6g")
        if quads is not None and len(quads):
            if smooth is not None:
                f.write("s 1\n" if smooth else "s off\n")
            np.savetxt(f, np.asarray(quads, dtype=np.int64) + 1, fmt="f %d %d %d %d")


# ---------------------------------------------------------------------------------------- NPY

def read_npy(path) -> np.ndarray:
    """#P by 3 from an .npy file holding a numeric (N, 3) or (N, >=3) array."""
    return npy_points(read_npy_array(path))


def npy_points(array) -> np.ndarray:
    """#P by 3: the first three columns of an (N, >=3) array, float32/float64 kept."""
    points = array[:, :3]
    return points if points.dtype.kind == "f" and points.dtype.itemsize >= 4 \
        else points.astype(np.float64)


def read_npy_array(path) -> np.ndarray:
    """The whole numeric (N, >=3) array of an .npy file, checked against the file's size."""
    path = _check_file(path)
    shape, dtype, data_start = _npy_header(path)
    if len(shape) != 2 or shape[1] < 3:
        _fail(path, "the array has shape %s; it must be (N, 3) or (N, more than 3)" % (shape,))
    if dtype.kind not in "iuf":
        _fail(path, "the array holds %s, not numbers" % dtype)
    need = data_start + int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if need > os.path.getsize(path):
        _fail(path, "truncated .npy file: its header claims shape %s (%d bytes) but the file has"
              " %d bytes" % (shape, need, os.path.getsize(path)))
    try:
        array = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        _fail(path, "cannot read the .npy file (%s)" % exc)
    return array


def _npy_header(path):
    fmt = np.lib.format
    try:
        with open(path, "rb") as f:
            version = fmt.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = fmt.read_array_header_1_0(f)
            else:
                shape, fortran, dtype = fmt.read_array_header_2_0(f)
            return shape, dtype, f.tell()
    except (ValueError, OSError, EOFError) as exc:
        _fail(path, "not a valid .npy file (%s)" % exc)


# ------------------------------------------------------------------------------ sniffing

def looks_like_points(path) -> bool:
    """False when a file of a point suffix cannot hold point data at all (a ``notes.txt`` of
    prose, a PLY without its magic): a folder run skips it with a note. True does not mean the
    file is sound: a truncated PLY is point data that fails to read."""
    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    try:
        with open(path, "rb") as f:
            head = f.read(1 << 16)
    except OSError:
        return True  # let the reader say what is wrong
    if suffix == ".ply":
        return head.startswith(b"ply")
    if suffix == ".npy":
        return head.startswith(b"\x93NUMPY")
    if b"\0" in head:
        return False
    lines = head.decode("utf-8", errors="replace").splitlines()
    if suffix == ".obj":
        return any(_OBJ_VERTEX.match(line.encode()) for line in lines) or len(head) == 1 << 16
    for line in lines[:-1] if len(head) == 1 << 16 else lines:
        words = line.replace(",", " ").split()
        if len(words) >= 3 and all(_is_number(w) for w in words[:3]):
            return True
    return False
