"""RayTree: the ray tracer of da Cunha and Freitas (1987) as a Blender render engine.

Everything that touches bpy lives in this package; the renderer itself is raytree_core (numpy
only), which sees nothing but the scene contract dict that export.py builds.
"""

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

# Registered in this order, unregistered in the reverse one: properties first (the engine and
# the panels read them), panels last. cycles_compare (the Cycles comparison, its own issue) is
# optional: when it is missing or fails to load, the add-on still works and the panel's
# "Compare with Cycles" button reports that it is not available.
_MODULE_NAMES = ("props", "engine", "operators", "mesh_compare", "cycles_compare", "ui")
_OPTIONAL = {"cycles_compare"}

# What register() did, so that unregister() undoes exactly that.
_registered = []
_stand_in = []


def _load(name):
    import importlib

    try:
        return importlib.import_module(f".{name}", __name__), None
    except Exception as exc:  # only for the optional module: the add-on works without it
        if name not in _OPTIONAL:
            raise
        missing = isinstance(exc, ModuleNotFoundError) and exc.name == f"{__name__}.{name}"
        return None, None if missing else f"{name} failed to load ({type(exc).__name__}: {exc})"


def _has_operator(idname):
    import bpy

    group, name = idname.split(".")
    try:
        getattr(getattr(bpy.ops, group), name).get_rna_type()
    except (AttributeError, KeyError):
        return False
    return True


def register():
    problems = []
    for name in _MODULE_NAMES:
        module, problem = _load(name)
        if problem:
            problems.append(problem)
            print(f"RayTree: {problem}")
        if module is None:
            continue
        if name in _OPTIONAL:
            try:
                module.register()
            except Exception as exc:  # a broken optional module must not break the add-on
                print(f"RayTree: {name}.register() failed ({type(exc).__name__}: {exc})")
                problems.append(f"{name} failed to register")
                continue
        else:
            module.register()
        _registered.append(module)
    from . import operators

    if not _has_operator(operators.COMPARE_CYCLES_IDNAME):
        import bpy

        stand_in = operators.RAYTREE_OT_compare_cycles
        stand_in.reason = "; ".join(problems) or operators.CYCLES_MISSING
        bpy.utils.register_class(stand_in)
        _stand_in.append(stand_in)


def unregister():
    import bpy

    while _stand_in:
        bpy.utils.unregister_class(_stand_in.pop())
    while _registered:
        _registered.pop().unregister()
