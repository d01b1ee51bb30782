"""RayTree: the ray tracer of da Cunha and Freitas (1987) as a Blender render engine.

Everything that touches bpy lives in this package; the renderer itself is raytree_core (numpy
only), which sees nothing but the scene contract dict that export/ builds.
"""

# Blender reads bl_info (3.4) and blender_manifest.toml (4.2+) without importing this file, so
# both hold literal copies of the version in raytree_core/__init__.py (tests/addon/
# test_packaging.py keeps them equal).
bl_info = {
    "name": "RayTree",
    "author": "RayTree project",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "Properties > Render > Render Engine: RayTree",
    "description": "Whitted ray tracing over planar polygons (da Cunha & Freitas 1987, "
    "Algorithms A and B), with Phong shading",
    "category": "Render",
}


def modules():
    """The modules that register classes, in order: the properties first (the engine and the
    panels read them), the panels last. Imported here, not at the top, so that the package's
    bpy-free parts (mapping.py, cycles_report.py) import without Blender."""
    from . import cycles_compare, engine, mesh_compare, operators, props, ui

    return (props, engine, operators, mesh_compare, cycles_compare, ui)


def register():
    for module in modules():
        module.register()


def unregister():
    for module in reversed(modules()):
        module.unregister()
