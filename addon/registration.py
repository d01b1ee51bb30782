"""Registering RayTree's classes so that unregistering never fails on another copy's doing.

Two copies of the add-on can live in one Blender: the one installed in the user's config
(module ``raytree``, enabled at start-up) and one a script imports and registers itself (the
repository's ``addon``, e.g. scripts/render_blend.py). Classes with the same ``bl_idname``
replace each other ("has been registered before, unregistering previous"), so at exit, when
Blender disables the installed add-on, its classes are no longer registered, and
``bpy.utils.register_classes_factory``'s unregister raised "unregister_class(...): missing
bl_rna attribute" for each. Here unregister skips a class that is not registered (any more),
and a property another copy already removed.
"""

from __future__ import annotations

import bpy


def classes_factory(classes):
    """(register, unregister) like bpy.utils.register_classes_factory, whose unregister only
    unregisters the classes of ``classes`` that are still registered."""

    def register():
        for cls in classes:
            bpy.utils.register_class(cls)

    def unregister():
        for cls in reversed(classes):
            if cls.is_registered:
                bpy.utils.unregister_class(cls)

    return register, unregister


def remove_property(owner, name):
    """``del owner.name`` unless another copy of the add-on removed it already."""
    if hasattr(owner, name):
        delattr(owner, name)
