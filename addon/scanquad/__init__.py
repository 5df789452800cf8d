"""ScanQuad: unoriented point clouds to watertight, manifold, quad-only meshes.

This package is both the Python API (numpy in, numpy out; usable in any Python 3.11) and the
Blender add-on. Nothing here imports bpy at import time: the Blender layer is loaded only by
``register()``.
"""

bl_info = {
    "name": "ScanQuad",
    "author": "ScanQuad developers",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > ScanQuad",
    "description": "Turn scanned point clouds into watertight quad-only meshes",
    "category": "Mesh",
}

__version__ = ".".join(str(part) for part in bl_info["version"])

from .api import (  # noqa: E402  (bl_info must stay the first statement for Blender)
    Cancelled,
    NativeModuleError,
    PRESETS,
    QuadMesh,
    check_mesh,
    native_status,
    quad_mesh,
    self_intersections,
)

__all__ = [
    "Cancelled",
    "NativeModuleError",
    "PRESETS",
    "QuadMesh",
    "check_mesh",
    "native_status",
    "quad_mesh",
    "self_intersections",
]


def register():
    from . import blender_addon

    blender_addon.register()


def unregister():
    from . import blender_addon

    blender_addon.unregister()
