"""RayTree's settings, saved in the .blend: ``scene.raytree`` and ``material.raytree``."""

from __future__ import annotations

import bpy
from bpy.props import (
    BoolProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from .core import core

# The paper's algorithms are always offered; any further ones the core lists (e.g. "C", "D")
# follow, so a core that gains an algorithm shows it here without a change to the add-on.
_DESCRIPTIONS = {
    "A": ("A", "Algorithm A: one ray tree per covered pixel (the paper's section 3.1)"),
    "B": ("B", "Algorithm B: rays at the corners of n x n cells, bilinear blend (section 4.2)"),
    "B-adaptive": (
        "B adaptive",
        "Algorithm B, splitting cells whose corners disagree (beyond the paper)",
    ),
    "C": ("C", "Algorithm A with the polygons in an octree (the paper's conclusion)"),
    "D": ("D", "Algorithm B with the polygons in an octree (the paper's conclusion)"),
}
# Algorithms that shoot a ray per pixel and so have no mesh size n (C is A with an octree).
WITHOUT_MESH = {"A", "C"}


def _enum_id(name):
    """Operator/property identifiers cannot hold '-': the core's "B-adaptive" is B_ADAPTIVE."""
    return name.replace("-", "_").replace(" ", "_").upper()


_CORE_NAMES = ["A", "B", "B-adaptive"] + [
    a for a in getattr(core, "ALGORITHMS", ()) if a not in ("A", "B", "B-adaptive")
]
ALGORITHMS = [
    (_enum_id(a), *_DESCRIPTIONS.get(a, (a, f"Algorithm {a} of raytree_core"))) for a in _CORE_NAMES
]
# Enum identifier -> the core's name, and back.
CORE_ALGORITHM = {_enum_id(a): a for a in _CORE_NAMES}
ENUM_ALGORITHM = {a: _enum_id(a) for a in _CORE_NAMES}


def image_name(algorithm, mesh):
    """The image a render button writes: "RayTree A", "RayTree B n=4", "RayTree B-adaptive n=4"."""
    label = CORE_ALGORITHM.get(algorithm, algorithm)
    if label in WITHOUT_MESH:
        return f"RayTree {label}"
    return f"RayTree {label} n={mesh}"


# Blender 4.5+ wants path properties that accept "//" (relative to the .blend) to say so; older
# versions do not know the option.
_BLEND_RELATIVE = (
    {"options": {"PATH_SUPPORTS_BLEND_RELATIVE"}} if bpy.app.version >= (4, 5, 0) else {}
)


class RayTreeSceneSettings(bpy.types.PropertyGroup):
    algorithm: EnumProperty(
        name="Algorithm", items=ALGORITHMS, default="A", description="Algorithm used by F12"
    )
    mesh: IntProperty(
        name="Mesh Size",
        default=4,
        min=2,
        soft_max=8,
        max=64,
        description="n of Algorithm B: rays are shot at the corners of n x n pixel cells",
    )
    max_depth: IntProperty(
        name="Tree Depth",
        default=2,
        min=1,
        max=16,
        description="Levels of the ray tree: 1 = primary hit only, 2 = one reflection/refraction",
    )
    visibility: EnumProperty(
        name="Visibility",
        items=[
            ("NEAREST", "Nearest", "The polygon truly nearest at each pixel's centre"),
            (
                "PAPER",
                "Paper's Sort",
                "The paper's order: polygons sorted by distance, first one found wins "
                "(wrong for interpenetrating polygons; for comparison)",
            ),
        ],
        default="NEAREST",
    )
    workers: IntProperty(
        name="Workers",
        default=1,
        min=1,
        soft_max=8,
        max=64,
        description="Worker processes that grow the ray trees (2 uses both cores of a "
        "2-core machine); the image is the same for any number",
    )
    shading: EnumProperty(
        name="Shading",
        items=[
            (
                "PAPER",
                "Paper",
                "The paper's Phong model: light without fall-off, reflected and transmitted "
                "colour divided by distance",
            ),
            (
                "CALIBRATED",
                "Calibrated",
                "Blender's light units with inverse-square fall-off and physically based "
                "terms, for comparison with Cycles (docs/cycles.md)",
            ),
        ],
        default="PAPER",
    )
    ambient: FloatVectorProperty(
        name="Ambient",
        subtype="COLOR",
        size=3,
        min=0.0,
        soft_max=1.0,
        default=(0.1, 0.1, 0.1),
        description="The paper's ambient light Ia (linear RGB)",
    )
    background: FloatVectorProperty(
        name="Background",
        subtype="COLOR",
        size=3,
        min=0.0,
        soft_max=1.0,
        default=(0.0, 0.0, 0.0),
        description="Colour of pixels where no polygon is seen (linear RGB)",
    )
    compare_dir: StringProperty(
        name="Report Folder",
        subtype="DIR_PATH",
        default="//raytree_compare/",
        **_BLEND_RELATIVE,
        description="Where 'Compare mesh sizes' writes results.json, report.md and the plots",
    )
    # The last render made by a RayTree button (RayTree's own bookkeeping, shown in the panel).
    last_image: StringProperty(name="Last Image", default="")
    last_rays: IntProperty(name="Rays", default=0, min=0)
    last_seconds: FloatProperty(name="Seconds", default=0.0, min=0.0)
    last_summary: StringProperty(name="Last Render", default="")
    last_compare: StringProperty(name="Last Comparison", default="")


class RayTreeMaterialSettings(bpy.types.PropertyGroup):
    use_override: BoolProperty(
        name="Override",
        default=False,
        description="Use these coefficients instead of the ones mapped from the material",
    )
    ka: FloatProperty(name="ka", default=1.0, min=0.0, soft_max=1.0, description="Ambient")
    kd: FloatProperty(name="kd", default=0.7, min=0.0, soft_max=1.0, description="Diffuse")
    ks: FloatProperty(
        name="ks", default=0.0, min=0.0, soft_max=1.0, description="Specular and mirror"
    )
    shininess: FloatProperty(
        name="Shininess", default=10.0, min=0.0, soft_max=500.0, description="Phong exponent"
    )
    kt: FloatProperty(
        name="kt", default=0.0, min=0.0, max=1.0, description="Transmission (also dims shadows)"
    )
    ior: FloatProperty(
        name="IOR", default=1.0, min=0.01, soft_max=3.0, description="Index of refraction"
    )


CLASSES = (RayTreeSceneSettings, RayTreeMaterialSettings)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.raytree = PointerProperty(type=RayTreeSceneSettings)
    bpy.types.Material.raytree = PointerProperty(type=RayTreeMaterialSettings)


def unregister():
    del bpy.types.Material.raytree
    del bpy.types.Scene.raytree
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
