"""Writes the seed corpora of the fuzz harnesses into tests/fuzz_corpus/<harness>/seed-*.

    python3 native/fuzz/make_seeds.py

Deterministic; re-running rewrites the same files. Findings kept as regression inputs are named
crash-* (or timeout-*, oom-*) in the same folders and are never touched by this script.
"""

import os
import struct

import numpy as np

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
CORPUS = os.path.join(ROOT, "tests", "fuzz_corpus")


def write(harness, name, data):
    folder = os.path.join(CORPUS, harness)
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, "seed-" + name), "wb") as f:
        f.write(data)


# ------------------------------------------------------------------------------------ readers
# First byte: 0 auto, 1 PLY, 2 columns, 3 OBJ; the rest is the file.

def ply(fmt, props, rows, extra_before=b"", count=None):
    n = len(rows) if count is None else count
    head = b"ply\nformat %s 1.0\ncomment seed\n" % fmt.encode()
    head += extra_before
    head += b"element vertex %d\n" % n
    for kind, name in props:
        head += b"property %s %s\n" % (kind.encode(), name.encode())
    head += b"end_header\n"
    return head


def readers():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(12, 3))
    # binary PLY, both byte orders, several types
    for order, fmt in (("<", "binary_little_endian"), (">", "binary_big_endian")):
        for kind, code in (("float", "f4"), ("double", "f8"), ("int", "i4"), ("uchar", "u1"), ("short", "i2")):
            props = [(kind, "x"), (kind, "y"), (kind, "z")]
            body = (pts * 10).astype(order + code).tobytes()
            write("fuzz_readers", "ply-%s-%s" % (fmt, kind), b"\x01" + ply(fmt, props, pts) + body)
    # extra properties, a face element after the vertices, a list element before them
    dt = np.dtype([("nx", "<f4"), ("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("red", "u1")])
    rows = np.zeros(12, dtype=dt)
    rows["x"], rows["y"], rows["z"] = pts.T
    faces = b"".join(struct.pack("<B4i", 4, 0, 1, 2, 3) for _ in range(3))
    head = ply("binary_little_endian", [("float", "nx"), ("double", "x"), ("double", "y"), ("double", "z"),
                                        ("uchar", "red")], pts)
    head = head.replace(b"end_header\n", b"element face 3\nproperty list uchar int vertex_indices\nend_header\n")
    write("fuzz_readers", "ply-extra-props-faces", b"\x00" + head + rows.tobytes() + faces)
    before = b"element material 2\nproperty list uchar float values\nproperty uchar id\n"
    mats = struct.pack("<B2fB", 2, 1.0, 2.0, 7) + struct.pack("<B1fB", 1, 3.0, 8)
    write("fuzz_readers", "ply-list-element-first",
          b"\x01" + ply("binary_little_endian", [("float", "x"), ("float", "y"), ("float", "z")], pts,
                        extra_before=before) + mats + pts.astype("<f4").tobytes())
    # ascii PLY
    text = "".join("%.6g %.6g %.6g\n" % tuple(p) for p in pts).encode()
    write("fuzz_readers", "ply-ascii", b"\x01" + ply("ascii", [("float", "x"), ("float", "y"), ("float", "z")], pts)
          + text + b"4 0 1 2 3\n")
    write("fuzz_readers", "ply-ascii-crlf", b"\x00" + ply("ascii", [("double", "x"), ("double", "y"),
                                                                    ("double", "z")], pts).replace(b"\n", b"\r\n")
          + text.replace(b"\n", b"\r\n"))
    # lying header, truncated
    write("fuzz_readers", "ply-lying", b"\x01" + ply("binary_little_endian", [("float", "x"), ("float", "y"),
                                                                              ("float", "z")], pts, count=10**12)
          + pts.astype("<f4").tobytes())
    # columns
    write("fuzz_readers", "xyz", b"\x02" + text)
    write("fuzz_readers", "csv", b"\x02x,y,z\n" + text.replace(b" ", b","))
    write("fuzz_readers", "pts", b"\x02" + b"12\n" + b"".join(b"%.4f %.4f %.4f 10 200 100 50\n" % tuple(p)
                                                               for p in pts))
    write("fuzz_readers", "xyz-comments-nan", b"\x00# scan\n1 2 3\n// note\nnan inf -inf\n4 5 6 # end\n1e400 -1e-400 +7\n")
    # OBJ
    obj = b"# obj\no thing\n" + b"".join(b"v %.5f %.5f %.5f\n" % tuple(p) for p in pts) + b"vn 0 0 1\nf 1 2 3 4\n"
    write("fuzz_readers", "obj", b"\x03" + obj)
    write("fuzz_readers", "obj-auto", b"\x00" + obj)


# ----------------------------------------------------------------------------------- pipeline

def recipe(flags=0, twice=1, cancel=0, target=(0,), leaf=(2, 40, 0), rectify=0, smooth=0, subdiv=0,
           bits=1, align_depth=8 * 16, threads=2 * 16, wsize=(0,), wdata=(0,), weights=(0,), lam=(0,), shape=1, n=400, seed=1, scale=12, offset=(1,),
           noise=1, repeat=(1,), edits=(0,), colors=()):
    """Bytes in the order fuzz_pipeline.cpp reads them (see its fuzz_* functions)."""
    b = bytes([flags, twice]) + struct.pack("<H", cancel)
    b += bytes(target[:1]) + bytes(target[1:])
    b += bytes(leaf)
    b += bytes([rectify, smooth, subdiv, bits, align_depth, threads]) + bytes(wsize) + bytes(wdata)
    b += bytes(weights) + bytes(lam)
    b += bytes([shape]) + struct.pack("<HI", n, seed) + bytes([scale]) + bytes(offset) + bytes([noise])
    b += bytes(repeat) + bytes(edits) + bytes(colors)
    return b


def pipeline():
    # Default-ish runs of every shape, both dtypes, and every layout.
    for shape in range(1, 9):
        write("fuzz_pipeline", "shape%d" % shape, recipe(shape=shape))
        write("fuzz_pipeline", "shape%d-f32-strided" % shape, recipe(flags=1 | (0b1011 << 1), shape=shape, n=700))
    # target_faces in range, leaf sizes, rectification, weights, lambda
    write("fuzz_pipeline", "target-faces", recipe(target=(5, 0x2c, 0x01), n=900))
    write("fuzz_pipeline", "leaf-size-1", recipe(leaf=(2, 0, 0), n=64))
    write("fuzz_pipeline", "rectify-quality", recipe(rectify=3 * 16 + 3, n=800))
    write("fuzz_pipeline", "smooth-subdiv", recipe(smooth=2 * 16, subdiv=1 * 16, bits=1 | 4, n=800))
    write("fuzz_pipeline", "adaptive", recipe(bits=0, n=900, shape=6))
    # adaptive_regular: adaptive, reduction, one level, untangle/repair/unfold and the regular rules
    write("fuzz_pipeline", "adaptive-regular", recipe(bits=4, smooth=2 * 16, subdiv=1 * 16,
                                                      weights=(4 | 8 | 16 | 32,), n=1600, shape=6))
    write("fuzz_pipeline", "topology-auto", recipe(bits=0x31, n=1200, shape=4))
    write("fuzz_pipeline", "bridges", recipe(bits=0xC1, n=1200, shape=7, wdata=(6, 0, 0, 0, 0x10)))
    write("fuzz_pipeline", "twice-threads", recipe(twice=0, threads=3 * 16, n=2000))
    write("fuzz_pipeline", "weights", recipe(weights=(1, 0x00, 0x00, 0x00, 0x40), lam=(6, 0, 0, 0, 0x80)))
    # the largest whole numbers the API lets through
    write("fuzz_pipeline", "target-faces-int64-max", recipe(target=(3,) + tuple(struct.pack("<q", 2**63 - 1))))
    write("fuzz_pipeline", "leaf-size-int64-max", recipe(leaf=(7,) + tuple(struct.pack("<q", 2**63 - 1))))
    # a cancel at the 3rd progress call
    write("fuzz_pipeline", "cancel", recipe(cancel=0x8003))
    # raw-bytes cloud (shape 0) with NaN/Inf mixed in
    raw = np.random.default_rng(2).normal(size=(60, 3))
    raw[::7] = np.nan
    raw[3] = np.inf
    write("fuzz_pipeline", "raw-f64", recipe(shape=0, n=60) + raw.astype("<f8").tobytes())
    # duplicates x8, 1e9 offset and 1e-9 scale, edits with special values
    write("fuzz_pipeline", "dups", recipe(repeat=(0, 7), n=200))
    write("fuzz_pipeline", "offset-1e9", recipe(offset=(0, 9), scale=3))
    write("fuzz_pipeline", "edits", recipe(edits=(6, 1, 0, 0, 5, 0, 1, 9, 0, 2, 30, 0, 8, 4, 0, 3, 55, 0, 7)))
    # colours carried onto the mesh: uint8 RGB, float32 RGBA, float64 RGB with a NaN and a 255
    write("fuzz_pipeline", "colors-u8", recipe(n=1200, colors=(1, 7, 0, 0, 0, 7, 1)))
    write("fuzz_pipeline", "colors-f32-rgba", recipe(n=800, shape=7, colors=(2, 9, 0, 0, 0, 3, 2)))
    write("fuzz_pipeline", "colors-f64-bad", recipe(n=600, colors=(3, 5, 0, 0, 0, 2, 10, 0, 0, 40, 0, 3, 4, 0)))
    # tiny inputs around the minimum of 8 points
    for n in (0, 1, 7, 8, 9, 16):
        write("fuzz_pipeline", "n%d" % n, recipe(n=n))


if __name__ == "__main__":
    readers()
    pipeline()
    print("seeds written to", CORPUS)
