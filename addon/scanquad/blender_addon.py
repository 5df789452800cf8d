"""Registration of ScanQuad's Blender classes. Imported only by the package's register()."""

import bpy
from bpy.app.handlers import persistent

from . import importer, operators, props, ui

classes = (
    props.SCANQUAD_PG_settings,
    operators.OBJECT_OT_scanquad_mesh,
    operators.OBJECT_OT_scanquad_check_mesh,
    ui.SCANQUAD_OT_explain,
    importer.IMPORT_SCENE_OT_scanquad_points,
    ui.VIEW3D_PT_scanquad,
    ui.VIEW3D_PT_scanquad_advanced,
    ui.VIEW3D_PT_scanquad_result,
    ui.VIEW3D_PT_scanquad_result_details,
    ui.VIEW3D_PT_scanquad_check,
)


@persistent
def clear_last_results(*_args):
    """Another file is loaded: the Last Result of the previous one no longer applies."""
    operators.LAST_RESULTS.clear()


def register():
    for cls in classes:
        if getattr(cls, "is_registered", False):  # a register() without unregister() before
            bpy.utils.unregister_class(cls)
        bpy.utils.register_class(cls)
    bpy.types.Scene.scanquad = bpy.props.PointerProperty(type=props.SCANQUAD_PG_settings)
    bpy.types.VIEW3D_MT_object.remove(operators.menu_func)
    bpy.types.VIEW3D_MT_object.append(operators.menu_func)
    _remove_handler()
    bpy.app.handlers.load_post.append(clear_last_results)


def _remove_handler():
    for handler in list(bpy.app.handlers.load_post):
        if getattr(handler, "__name__", "") == clear_last_results.__name__ \
                and getattr(handler, "__module__", "") == clear_last_results.__module__:
            bpy.app.handlers.load_post.remove(handler)
    bpy.types.TOPBAR_MT_file_import.remove(importer.menu_func_import)
    bpy.types.TOPBAR_MT_file_import.append(importer.menu_func_import)


def unregister():
    operators.cancel_all()
    operators.LAST_RESULTS.clear()
    _remove_handler()
    bpy.types.VIEW3D_MT_object.remove(operators.menu_func)
    bpy.types.TOPBAR_MT_file_import.remove(importer.menu_func_import)
    if hasattr(bpy.types.Scene, "scanquad"):
        del bpy.types.Scene.scanquad
    for cls in reversed(classes):
        if getattr(cls, "is_registered", False):
            bpy.utils.unregister_class(cls)
