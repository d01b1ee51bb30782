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

from .core import limits, parallel, table
from .registration import classes_factory, remove_property

# The enum offers every algorithm of the core's table (A and B of the paper, B-adaptive, C and D
# with the octree), in the table's order; a row added there appears here with no change.
ALGORITHMS = [
    (a.identifier, a.name.replace("-", " "), f"Algorithm {a.name}: {a.description}")
    for a in table.TABLE
]
DEFAULT_ALGORITHM = table.TABLE[0].identifier
# Enum identifier -> the table's row; -> the core's name, and back.
ROWS = {a.identifier: a for a in table.TABLE}
CORE_ALGORITHM = {a.identifier: a.name for a in table.TABLE}
ENUM_ALGORITHM = {a.name: a.identifier for a in table.TABLE}


def row(algorithm):
    """The table's row for an enum identifier ("B_ADAPTIVE") or a core name ("B-adaptive")."""
    return ROWS[algorithm] if algorithm in ROWS else table.algorithm(algorithm)


def needs_mesh(algorithm):
    """True when the mesh size n means something for ``algorithm`` (every B-based one)."""
    return row(algorithm).needs_mesh


def label(algorithm, mesh):
    """ "A", "B n=4", "B-adaptive n=4": the algorithm, with n only where n means something."""
    a = row(algorithm)
    return f"{a.name} n={mesh}" if a.needs_mesh else a.name


def image_name(algorithm, mesh):
    """The image a render button writes: "RayTree A", "RayTree B n=4", "RayTree B-adaptive n=4"."""
    return f"RayTree {label(algorithm, mesh)}"


# Blender 4.5+ wants path properties that accept "//" (relative to the .blend) to say so; older
# versions do not know the option.
_BLEND_RELATIVE = (
    {"options": {"PATH_SUPPORTS_BLEND_RELATIVE"}} if bpy.app.version >= (4, 5, 0) else {}
)


def warm_up_workers(settings, _context=None):
    """Workers set above 1: their processes start now, in the background, and wait as
    standby workers (parallel.warm_up), so that even the next F12 does not wait for Python
    and numpy to start in them; a render with workers keeps them for the one after."""
    if settings.workers > 1:
        try:
            parallel.warm_up(settings.workers)
        except (OSError, parallel.WorkerError) as exc:  # the render will say it again
            print(f"RayTree: cannot start worker processes: {exc}")


def _colour(default, name, description):
    """A linear RGB colour setting (the paper's light and background values)."""
    return FloatVectorProperty(
        name=name,
        subtype="COLOR",
        size=3,
        min=0.0,
        soft_max=1.0,
        default=default,
        description=description,
    )


class RayTreeSceneSettings(bpy.types.PropertyGroup):
    algorithm: EnumProperty(
        name="Algorithm",
        items=ALGORITHMS,
        default=DEFAULT_ALGORITHM,
        description="Algorithm used by F12",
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
        max=limits.MAX_WORKERS,  # the one rule of every entry point
        description="Worker processes that grow the ray trees (2 uses both cores of a "
        "2-core machine); the image is the same for any number. Above 1, they start when "
        "set and stay, idle, between renders",
        update=warm_up_workers,
    )
    scheduler: StringProperty(
        name="Dask Scheduler",
        default="",
        description="Address of a Dask scheduler (tcp://HOST:8786): F12 and the panel's "
        "renders run their tasks on that cluster's workers instead of local worker processes, "
        "with the same image (docs/performance.md says how to start one); empty: this machine",
    )
    area_samples: IntProperty(
        name="Area Samples",
        default=1,
        min=1,
        soft_max=16,
        max=64,
        description="Calibrated shading: k x k shadow rays over each area lamp, so its shadow is "
        "soft as in Cycles (1: the lamp is one point, hard shadows)",
    )
    octree_search: BoolProperty(
        name="Octree for A and B",
        default=False,
        description="A's and B's image coherence over the octree (A is then C, B is D: the "
        "same image, far faster on big meshes); off: the paper's brute force",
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
    glass_depth: BoolProperty(
        name="Depth for Glass",
        default=True,
        description="Render a scene with glass (a material that refracts) at tree depth 3 at "
        "least: entering and leaving glass takes 3 levels, and at depth 2 glass renders black",
    )
    world_source: EnumProperty(
        name="World",
        items=[
            (
                "WORLD",
                "World",
                "The world's Background colour x strength is the background and the ambient "
                "light, as Blender shows it (a scene without a world uses the colours below)",
            ),
            (
                "CUSTOM",
                "Custom",
                "The paper's own Ambient and Background colours below (the paper's shading; "
                "the calibrated shading always uses the world, as Cycles does)",
            ),
        ],
        default="WORLD",
    )
    ambient: _colour((0.1, 0.1, 0.1), "Ambient", "The paper's ambient light Ia (linear RGB)")
    background: _colour(
        (0.0, 0.0, 0.0), "Background", "Colour of pixels where no polygon is seen (linear RGB)"
    )
    emission_lights: BoolProperty(
        name="Emission Lights",
        default=False,
        description="Each emissive polygon also lights the scene as the paper's flap (one per "
        "side, with the power Cycles gives it); off: emitters are seen but light nothing",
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


OVERRIDE_KEYS = ("ka", "kd", "ks", "shininess", "kt", "ior")


def start_override_from_mapped(settings, _context):
    """Ticking Override starts from the coefficients the panel showed (those mapped from the
    material), not from the properties' defaults: the user edits what they saw."""
    if not settings.use_override:
        return
    from .export import material_to_paper  # here: export reads these settings

    settings["use_override"] = False  # the mapping reads it; set raw, no update called again
    try:
        mapped = material_to_paper(settings.id_data, [])
    finally:
        settings["use_override"] = True
    for key in OVERRIDE_KEYS:
        setattr(settings, key, float(mapped[key]))


class RayTreeMaterialSettings(bpy.types.PropertyGroup):
    use_override: BoolProperty(
        name="Override",
        default=False,
        description="Use these coefficients instead of the ones mapped from the material "
        "(ticking it starts from the mapped ones)",
        update=start_override_from_mapped,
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


classes = (RayTreeSceneSettings, RayTreeMaterialSettings)
_register_classes, _unregister_classes = classes_factory(classes)


def register():
    _register_classes()
    bpy.types.Scene.raytree = PointerProperty(type=RayTreeSceneSettings)
    bpy.types.Material.raytree = PointerProperty(type=RayTreeMaterialSettings)


def unregister():
    remove_property(bpy.types.Material, "raytree")
    remove_property(bpy.types.Scene, "raytree")
    _unregister_classes()
