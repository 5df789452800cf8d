"""The installable zip: built by addon/package.cmake (what the CMake target `package` runs),
installed into an empty Blender user folder, enabled, disabled, enabled again, used."""

import glob
import os
import shutil
import subprocess
import textwrap
import zipfile

import pytest

from conftest import BLENDER, ROOT

ADDON_DIR = os.path.join(ROOT, "addon", "scanquad")

INSTALL_SCRIPT = textwrap.dedent('''
    import sys, addon_utils, bpy, numpy as np
    zip_path, scripts = sys.argv[sys.argv.index("--") + 1:]
    assert not any("/addon" == p[-6:] for p in sys.path), sys.path
    bpy.ops.preferences.addon_install(filepath=zip_path)
    mod = addon_utils.enable("scanquad", default_set=True, handle_error=None)
    assert mod is not None, "enable failed"
    assert mod.__file__.startswith(scripts), mod.__file__
    assert mod.native_status()["ok"], mod.native_status()
    assert hasattr(bpy.types.Scene, "scanquad")

    def mesh(name):
        p = np.random.default_rng(0).normal(size=(3000, 3)).astype(np.float32)
        p /= np.linalg.norm(p, axis=1)[:, None]
        me = bpy.data.meshes.new(name)
        me.vertices.add(len(p)); me.vertices.foreach_set("co", p.ravel())
        ob = bpy.data.objects.new(name, me); bpy.context.scene.collection.objects.link(ob)
        for o in bpy.context.selected_objects: o.select_set(False)
        ob.select_set(True); bpy.context.view_layer.objects.active = ob
        assert bpy.ops.object.scanquad_mesh(resolution="LEAF", leaf_size=25) == {"FINISHED"}
        assert name + "_quads" in bpy.data.objects

    mesh("First")
    addon_utils.disable("scanquad", default_set=True)
    assert not hasattr(bpy.types.Scene, "scanquad")
    assert not hasattr(bpy.types, "OBJECT_OT_scanquad_mesh")
    addon_utils.enable("scanquad", default_set=True, handle_error=None)
    assert hasattr(bpy.types.Scene, "scanquad")
    mesh("Second")
    print("INSTALL-OK")
''')


@pytest.fixture(scope="module")
def zip_path(tmp_path_factory):
    if shutil.which("cmake") is None:
        pytest.skip("cmake is needed to build the package")
    modules = glob.glob(os.path.join(ADDON_DIR, "_native*.so"))
    assert modules, "build the compiled module first"
    stage = tmp_path_factory.mktemp("package")
    out = stage / "dist" / "scanquad-test.zip"
    done = subprocess.run(["cmake", "-DSCANQUAD_ADDON_DIR=" + ADDON_DIR, "-DMODULE=" + modules[0],
                           "-DSTAGE=" + str(stage / "stage"), "-DOUT=" + str(out),
                           "-P", os.path.join(ROOT, "addon", "package.cmake")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    return out


def test_zip_holds_the_package(zip_path):
    names = zipfile.ZipFile(zip_path).namelist()
    for name in ("scanquad/__init__.py", "scanquad/api.py", "scanquad/operators.py",
                 "scanquad/blender_manifest.toml"):
        assert name in names
    assert any(n.startswith("scanquad/_native") and n.endswith(".so") for n in names)
    assert not any("__pycache__" in n for n in names)


def test_install_enable_disable_enable(zip_path, tmp_path):
    config, scripts = tmp_path / "config", tmp_path / "scripts"
    config.mkdir()
    scripts.mkdir()
    script = tmp_path / "install.py"
    script.write_text(INSTALL_SCRIPT)
    env = dict(os.environ, BLENDER_USER_CONFIG=str(config), BLENDER_USER_SCRIPTS=str(scripts))
    env.pop("PYTHONPATH", None)
    done = subprocess.run([BLENDER, "-b", "--factory-startup", "--python-exit-code", "1",
                           "-P", str(script), "--", str(zip_path), str(scripts)],
                          capture_output=True, text=True, timeout=180, env=env, cwd=str(tmp_path))
    assert done.returncode == 0 and "INSTALL-OK" in done.stdout, done.stdout + done.stderr
    assert (scripts / "addons" / "scanquad" / "__init__.py").exists()
