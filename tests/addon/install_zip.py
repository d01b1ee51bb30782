"""Install the built zip the way a user would, then enable, disable and enable it again.

    BLENDER_USER_SCRIPTS=TMP blender -b --factory-startup --python install_zip.py -- ZIP OUT.json
    BLENDER_USER_RESOURCES=TMP python install_zip.py ZIP OUT.json        # bpy 5.0: an extension

Writes {"ok": bool, "steps": [...], "error": "..."} to OUT.json. The repository is NOT put on
sys.path: the add-on must run from what the zip holds (its vendored core).
"""

import json
import re
import sys
import traceback
import zipfile

argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
zip_path, out_path = argv[0], argv[1]
steps = []
report = {"ok": False, "steps": steps}


def manifest_id(path):
    """The add-on's name once installed: the id in the zip's blender_manifest.toml (in the zip's
    one folder, raytree/, or at its root as Blender's extension tool builds it)."""
    with zipfile.ZipFile(path) as zf:
        name = next(n for n in zf.namelist() if n.split("/")[-1] == "blender_manifest.toml")
        text = zf.read(name).decode("utf-8")
    return re.search(r'^id\s*=\s*"([^"]+)"', text, re.M).group(1)


try:
    package = manifest_id(zip_path)
    import bpy  # noqa: I001  first: the bpy module puts Blender's own modules on sys.path
    import addon_utils

    if bpy.app.version >= (4, 2, 0):
        bpy.ops.extensions.package_install_files(
            filepath=zip_path, repo="user_default", enable_on_install=True
        )
        module = f"bl_ext.user_default.{package}"
        steps.append("installed as an extension")
    else:
        bpy.ops.preferences.addon_install(filepath=zip_path)
        module = package
        bpy.ops.preferences.addon_enable(module=module)
        steps.append("installed from Preferences > Add-ons > Install")
    assert addon_utils.check(module)[1], f"{module} is not enabled"
    core_module = sys.modules[module + ".core"].core
    assert core_module.__name__ == module + ".raytree_core", core_module.__name__
    steps.append(f"core: {core_module.__name__}")
    assert hasattr(bpy.types.Scene, "raytree")
    scene = bpy.context.scene
    scene.render.engine = "RAYTREE"
    scene.render.resolution_x, scene.render.resolution_y = 32, 24
    assert bpy.ops.raytree.render(algorithm="A") == {"FINISHED"}
    steps.append("rendered RayTree A")
    bpy.ops.preferences.addon_disable(module=module)
    assert not hasattr(bpy.types.Scene, "raytree"), "disable removes the settings"
    assert not hasattr(bpy.types, "RAYTREE_OT_render"), "disable removes the operators"
    steps.append("disabled")
    bpy.ops.preferences.addon_enable(module=module)
    assert hasattr(bpy.types.Scene, "raytree")
    assert bpy.ops.raytree.render(algorithm="A") == {"FINISHED"}
    steps.append("enabled again and rendered")
    report["ok"] = True
except Exception:
    report["error"] = traceback.format_exc()
with open(out_path, "w", encoding="utf-8") as fh:
    json.dump(report, fh, indent=1)
