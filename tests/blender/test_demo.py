"""blender_scripts/demo.py end to end: the README's demo writes the .blend, the OBJ and the render."""

import os
import subprocess

from conftest import BLENDER, ROOT
from scanquad import pointio


def test_demo_writes_blend_obj_and_png(tmp_path):
    script = os.path.join(ROOT, "blender_scripts", "demo.py")
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1",
                           "-P", script, "--", "--out", str(tmp_path), "--target-faces", "500",
                           "--resolution-percentage", "25"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    line = next(l for l in done.stdout.splitlines() if l.startswith("demo: "))
    assert "watertight True" in line and "genus 0" in line
    assert (tmp_path / "demo.blend").read_bytes()[:7] == b"BLENDER"
    assert (tmp_path / "demo.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert os.path.getsize(tmp_path / "demo.png") > 5_000  # a real picture, not a blank
    vertices = pointio.read_obj(tmp_path / "demo.obj")
    faces = sum(1 for line in open(tmp_path / "demo.obj") if line.startswith("f "))
    # The quality preset meets the count exactly: 125 base faces collapsed from a finer tree, then
    # one subdivision level.
    assert faces == 500 and len(vertices) == faces + 2
