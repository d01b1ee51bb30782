"""Blender scene -> the core's scene contract (version 1), read from an evaluated depsgraph.

Everything here reads; nothing writes to the user's data. One ``ExportContext`` carries what
the parts share (the scene, the warnings, the material table, the meshes and lamps met); each
kind of data has its module: camera.py, meshes.py, materials.py, lights.py. The arithmetic of
the mappings (materials, lamps, camera) is in addon/mapping.py, free of bpy, and documented in
docs/addon.md; the calibrated model's keys in docs/cycles.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..mapping import (
    REFERENCE_IRRADIANCE,
    REFERENCE_POWER_W,
    SHININESS_RANGE,
    SUN_DISTANCE_RADII,
    ExportError,
    camera_fov_and_shift,
    lamp_intensity,
    principled_to_paper,
    scene_sphere,
)
from .camera import export_camera
from .libraries import missing_library_warnings
from .lights import calibrated_light, light_entry, material_emission, world_radiance
from .materials import DEFAULT_MATERIAL_NAME, MaterialTable, calibrated_material, material_to_paper
from .meshes import GEOMETRY_TYPES, MeshReader

__all__ = [
    "DEFAULT_MATERIAL_NAME",
    "GEOMETRY_TYPES",
    "REFERENCE_IRRADIANCE",
    "REFERENCE_POWER_W",
    "SHININESS_RANGE",
    "SUN_DISTANCE_RADII",
    "ExportContext",
    "ExportError",
    "calibrated_keys",
    "calibrated_light",
    "calibrated_material",
    "camera_fov_and_shift",
    "export_scene",
    "GLASS_DEPTH",
    "lamp_intensity",
    "material_emission",
    "material_to_paper",
    "refracts",
    "principled_to_paper",
    "world_radiance",
]


@dataclass
class ExportContext:
    """What one export reads and collects: the warnings in the order they are met, the
    materials in the order meshes meet them, the meshes and lamps of the rendered instances."""

    depsgraph: object
    warnings: list = field(default_factory=list)
    materials: MaterialTable = None
    reader: MeshReader = None
    world: list = None  # the world's radiance, read once (its warning said once)

    def __post_init__(self):
        self.materials = MaterialTable(self.warnings)
        self.reader = MeshReader(self.materials)

    @property
    def scene(self):
        return self.depsgraph.scene

    def world_radiance(self):
        if self.world is None:
            self.world = world_radiance(self.scene, self.warnings)
        return list(self.world)

    def sphere(self):
        """(centre, radius) around the meshes read so far (a sun's distance is in radii)."""
        return scene_sphere(self.reader.lo, self.reader.hi)


def calibrated_keys(data, sources, lamp_objects, sun_distance, warnings=None, area_samples=1):
    """Adds the calibrated model's keys to an exported scene dict, in place (docs/cycles.md).

    ``sources``: the Blender material of each material entry; ``lamp_objects``: the lamp object
    of each light entry, in order; ``area_samples``: k of the area lamps' k x k shadow rays.
    """
    warnings = [] if warnings is None else warnings
    for entry, mat in zip(data["materials"], sources, strict=True):
        entry.update(calibrated_material(mat, warnings))
    for entry, obj in zip(data["lights"], lamp_objects, strict=True):
        calibrated_light(entry, obj, sun_distance, area_samples)
    return data


# Entering and leaving a glass object takes three levels of the ray tree (the primary hit,
# the ray inside, the ray out); at depth 2 the ray inside is the last and glass renders black.
GLASS_DEPTH = 3


def refracts(entry):
    """Whether a contract material is glass: it transmits and bends light (the paper's kt with an
    ior other than 1, or the calibrated glass weight), so that a glass object needs GLASS_DEPTH
    levels to be seen through. A straight-through (alpha, Transparent BSDF) material is most
    often a single sheet (a leaf, a window pane), seen through at depth 2: left as it is."""
    paper = entry.get("kt", 0) > 0 and entry.get("ior", 1.0) != 1.0
    return bool(paper or any(g > 0 for g in entry.get("glass", ())))


def _raise_depth_for_glass(ctx, data):
    """The panel's "Depth for Glass" (default on): a scene whose materials transmit renders at
    GLASS_DEPTH levels at least, and says so."""
    settings = ctx.scene.raytree
    depth = data["max_depth"]
    if depth >= GLASS_DEPTH or not any(refracts(e) for e in data["materials"]):
        return
    if getattr(settings, "glass_depth", True):
        data["max_depth"] = GLASS_DEPTH
        ctx.warnings.append(
            f"tree depth {depth} raised to {GLASS_DEPTH} for glass (entering and leaving it "
            "takes 3 levels; the panel's Depth for Glass)"
        )
    else:
        ctx.warnings.append(
            f"tree depth {depth}: glass renders black (seeing through it takes "
            f"{GLASS_DEPTH} levels)"
        )


def _world_or_custom(ctx):
    """(background, ambient): the world's radiance (the panel's World "World", the default, as
    Blender shows it), or the paper's own colours ("Custom", and a scene without a world,
    which offers no light to take)."""
    settings = ctx.scene.raytree
    if getattr(settings, "world_source", "WORLD") == "CUSTOM" or ctx.scene.world is None:
        return [float(c) for c in settings.background], [float(c) for c in settings.ambient]
    return ctx.world_radiance(), ctx.world_radiance()


def _add_emission(ctx, data):
    """Each emissive material's ``emission`` (and the option to light with it)."""
    for entry, mat in zip(data["materials"], ctx.materials.sources, strict=True):
        entry.update(material_emission(mat, ctx.warnings))
    if getattr(ctx.scene.raytree, "emission_lights", False):
        data["emission_lights"] = True


def _scene_dict(ctx, camera, lights):
    settings = ctx.scene.raytree
    background, ambient = _world_or_custom(ctx)
    return {
        "format": "raytree-scene",
        "version": 1,
        "camera": camera,
        "background": background,
        "ambient": ambient,
        "max_depth": int(settings.max_depth),
        "visibility": "paper" if settings.visibility == "PAPER" else "nearest",
        "materials": ctx.materials.entries,
        "meshes": ctx.reader.meshes,
        "lights": lights,
        **ctx.materials.images.keys(),  # images the materials' textures read (images.py)
    }


def _make_calibrated(ctx, data, radius):
    lamp_objects = [obj for obj, _ in ctx.reader.lamps]
    sources = ctx.materials.sources
    k = int(getattr(ctx.scene.raytree, "area_samples", 1))
    calibrated_keys(data, sources, lamp_objects, SUN_DISTANCE_RADII * radius, ctx.warnings, k)
    # Cycles' world lights the scene and is seen where nothing is: the calibrated ambient
    # and background are its radiance, not the paper's settings.
    data["ambient"], data["background"] = ctx.world_radiance(), ctx.world_radiance()
    data["shading"] = "calibrated"


def export_scene(depsgraph, warnings=None, shading=None, camera=None):
    """The scene contract dict of ``depsgraph`` (evaluated), and the warnings met on the way.

    ``shading`` "calibrated" (default: the scene's ``raytree.shading`` setting where the add-on
    has one, else "paper") also writes the calibrated model's keys (calibrated_keys).

    Raises ExportError for a scene that cannot be rendered faithfully (no camera, orthographic
    or panoramic camera, non-square pixels, a vertex that is not a finite number). A linked
    library that Blender could not read is a warning (libraries.py). ``camera`` (a contract
    camera dict, e.g. the 3D viewport's) replaces the scene camera's.
    """
    ctx = ExportContext(depsgraph, [] if warnings is None else warnings)
    # First: a render that lacks what a missing library held must say so before anything else.
    ctx.warnings.extend(missing_library_warnings())
    camera = export_camera(ctx.scene) if camera is None else camera
    ctx.reader.read(depsgraph)
    sphere = ctx.sphere()
    lights = [light_entry(obj, m, ctx.warnings, sphere) for obj, m in ctx.reader.lamps]
    ctx.materials.ensure_one()
    data = _scene_dict(ctx, camera, lights)
    if shading is None:
        shading = str(getattr(ctx.scene.raytree, "shading", "PAPER")).lower()
    if shading == "calibrated":
        _make_calibrated(ctx, data, sphere[1])
    _add_emission(ctx, data)
    _raise_depth_for_glass(ctx, data)
    return data
