"""Blender scene -> the core's scene contract (version 1), read from an evaluated depsgraph.

Everything here reads; nothing writes to the user's data. Meshes come from
``evaluated_object.to_mesh()`` (modifiers applied, freed in ``finally``), arrays from
``foreach_get`` into numpy, positions in world space. Faces stay polygons (n-gons are not
triangulated). The mappings (materials, lamps, camera) are documented in docs/addon.md; the
functions that compute them are plain functions of numbers so that tests can check them.
"""

from __future__ import annotations

import math

import bpy
import numpy as np

# Types whose evaluated objects can give a mesh through to_mesh(): curves, text and surfaces are
# rendered by Blender as their tessellated mesh, so RayTree does the same.
GEOMETRY_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META"}

# Lamp energy -> the paper's light intensity (no fall-off). Blender's default point lamp (the one
# in the factory startup file, 1000 W) becomes the contract's default light, intensity 1.0.
REFERENCE_POWER_W = 1000.0
# Sun strength is an irradiance (W/m2); Blender's default sun (1.0) becomes intensity 1.0.
REFERENCE_IRRADIANCE = 1.0
# A sun is exported as a point lamp this many scene radii away: with no fall-off in the paper's
# model, its light is then parallel to within 1/SUN_DISTANCE_RADII radians across the scene.
SUN_DISTANCE_RADII = 1000.0

# Shininess is bounded so that roughness 0 gives a finite, very sharp highlight.
SHININESS_RANGE = (1.0, 10000.0)

DEFAULT_MATERIAL_NAME = "(default)"


class ExportError(Exception):
    """A scene RayTree cannot render faithfully; ``str(e)`` is one line naming what and why."""


# ---------------------------------------------------------------- pure mappings (tested)


def principled_to_paper(
    base_color,
    metallic=0.0,
    roughness=0.5,
    transmission=0.0,
    ior=1.45,
    specular=0.5,
    alpha=1.0,
    specular_is_ior_level=True,
):
    """Principled BSDF inputs -> the paper's coefficients (see docs/addon.md, "Materials").

    * Fresnel reflectance at normal incidence F0: for a dielectric, Blender 4+'s
      ``((ior-1)/(ior+1))^2 * 2 * specular_ior_level``; Blender 3.x's ``0.08 * specular`` (its
      Specular input is independent of IOR). A metal reflects its base colour (luminance).
    * ks = alpha * F0 * (1 - roughness): the paper uses ks both for the highlight and for the
      mirror ray, and a rough surface is a weak mirror.
    * kd = ka = alpha * (1 - metallic) * (1 - transmission): the light that is neither mirrored
      by a metal nor transmitted is diffused; ambient is diffuse light from everywhere.
    * kt = (1 - alpha) + alpha * (1 - metallic) * transmission: alpha lets light through
      unbent (like Cycles' transparent shadows); transmission refracts with the IOR.
    * shininess: the Phong exponent equivalent to GGX alpha = roughness^2,
      n = 2 / alpha^2 - 2 (Walter et al. 2007), clamped to SHININESS_RANGE.
    """
    base = np.clip(np.asarray(base_color, dtype=np.float64)[:3], 0.0, None)
    m = float(np.clip(metallic, 0.0, 1.0))
    r = float(np.clip(roughness, 0.0, 1.0))
    t = float(np.clip(transmission, 0.0, 1.0))
    a = float(np.clip(alpha, 0.0, 1.0))
    ior = float(ior) if ior > 0 else 1.0
    if specular_is_ior_level:
        f0_dielectric = ((ior - 1.0) / (ior + 1.0)) ** 2 * 2.0 * max(float(specular), 0.0)
    else:
        f0_dielectric = 0.08 * max(float(specular), 0.0)
    luminance = float(base @ np.array([0.2126, 0.7152, 0.0722]))
    f0 = min((1.0 - m) * f0_dielectric + m * luminance, 1.0)
    kd = a * (1.0 - m) * (1.0 - t)
    ks = a * f0 * (1.0 - r)
    refracting = a * (1.0 - m) * t
    kt = min((1.0 - a) + refracting, 1.0)
    ggx_alpha = max(r * r, 1e-6)
    shininess = float(np.clip(2.0 / ggx_alpha**2 - 2.0, *SHININESS_RANGE))
    return {
        "color": [float(c) for c in base],
        "ka": kd,
        "kd": kd,
        "ks": ks,
        "shininess": shininess,
        "kt": kt,
        "ior": ior if refracting > 0 else 1.0,
    }


def lamp_intensity(kind, power, *, area=None, normalize=True, blender_version=(5, 0, 0)):
    """A lamp's power (W; sun: strength in W/m2) -> the contract's intensity.

    Point and spot: power / REFERENCE_POWER_W (Cycles gives both the same radiant intensity
    P / 4pi W/sr). Area: the same rule applied to its on-axis radiant intensity, which Blender
    4.0+ makes P / pi (radiance P / (pi A)), four times a point lamp's, and Blender 3.x made
    P / 4 (radiance P / (4 A)), pi times a point lamp's; Blender 4.0 multiplies the power of
    older files' area lamps by pi/4 on load, so a .blend gives the same intensity in both.
    When an area lamp is not normalized (4.0+), its power is per square metre: times its area.
    Sun: strength / REFERENCE_IRRADIANCE.
    """
    if kind in ("POINT", "SPOT"):
        return power / REFERENCE_POWER_W
    if kind == "AREA":
        if not normalize and area is not None:
            power *= area
        ratio = 4.0 if tuple(blender_version) >= (4, 0, 0) else math.pi
        return ratio * power / REFERENCE_POWER_W
    if kind == "SUN":
        return power / REFERENCE_IRRADIANCE
    raise ValueError(kind)


def camera_fov_and_shift(lens, sensor_width, sensor_height, sensor_fit, width, height, shift):
    """Blender's lens/sensor/fit/shift -> (full horizontal fov in degrees, contract shift).

    Blender fits the sensor to a "view factor": the image width (HORIZONTAL, or AUTO when the
    image is at least as wide as tall, using sensor_width) or its height (VERTICAL with
    sensor_height, or AUTO with sensor_width when the image is taller than wide). Its shift is
    in units of that view factor; the contract's shift is in units of the width.
    """
    if sensor_fit == "HORIZONTAL":
        sensor, view = sensor_width, width
    elif sensor_fit == "VERTICAL":
        sensor, view = sensor_height, height
    else:  # AUTO
        sensor, view = sensor_width, max(width, height)
    tan_half = sensor / (2.0 * lens) * width / view
    fov = math.degrees(2.0 * math.atan(tan_half))
    k = view / width
    return fov, [float(shift[0]) * k, float(shift[1]) * k]


# ---------------------------------------------------------------- reading Blender data


def _matrix(m):
    return np.array(m, dtype=np.float64).reshape(4, 4)


def _unit(v, what):
    n = float(np.linalg.norm(v))
    if not n > 0:
        raise ExportError(f"{what}: has a zero scale, so it has no direction")
    return v / n


def _principled_node(mat):
    """The Principled BSDF that feeds the active material output, else any Principled BSDF."""
    if mat.node_tree is None:
        return None
    # Blender 5.0 deprecates use_nodes (node materials are always used); 3.4 honours it.
    if bpy.app.version < (5, 0, 0) and not mat.use_nodes:
        return None
    nodes = mat.node_tree.nodes
    outputs = [n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial"]
    outputs.sort(key=lambda n: (not n.is_active_output, n.target not in ("ALL", "CYCLES")))
    for out in outputs:
        surface = out.inputs.get("Surface")
        if surface is not None and surface.is_linked:
            node = surface.links[0].from_node
            if node.bl_idname == "ShaderNodeBsdfPrincipled":
                return node
    for node in nodes:
        if node.bl_idname == "ShaderNodeBsdfPrincipled":
            return node
    return None


def _socket(node, *names, default=None):
    """A socket's own value, by name (names changed in Blender 4.0), and whether it is linked."""
    for name in names:
        sock = node.inputs.get(name)
        if sock is not None:
            value = sock.default_value
            if hasattr(value, "__len__"):
                value = tuple(value)
            return value, sock.is_linked
    return default, False


def material_to_paper(mat, warnings):
    """A Blender material (or None: Blender's default surface) -> a contract material dict."""
    if mat is None:
        entry = principled_to_paper((0.8, 0.8, 0.8), specular_is_ior_level=False)
        entry["name"] = DEFAULT_MATERIAL_NAME
        return entry
    node = _principled_node(mat)
    if node is not None:
        base, linked = _socket(node, "Base Color", default=(0.8, 0.8, 0.8, 1.0))
        metallic, _ = _socket(node, "Metallic", default=0.0)
        roughness, _ = _socket(node, "Roughness", default=0.5)
        transmission, _ = _socket(node, "Transmission Weight", "Transmission", default=0.0)
        ior, _ = _socket(node, "IOR", default=1.45)
        alpha, _ = _socket(node, "Alpha", default=1.0)
        if node.inputs.get("Specular IOR Level") is not None:
            specular, _ = _socket(node, "Specular IOR Level")
            ior_level = True
        else:
            specular, _ = _socket(node, "Specular", default=0.5)
            ior_level = False
        if linked:
            warnings.append(
                f"material '{mat.name}': Base Color is driven by a node link (texture?); "
                "RayTree uses the socket's own colour"
            )
        entry = principled_to_paper(
            base, metallic, roughness, transmission, ior, specular, alpha, ior_level
        )
    else:
        # No Principled BSDF: the material's viewport display values (Blender 3.x convention
        # for its specular: F0 = 0.08 * specular).
        diffuse = tuple(mat.diffuse_color)
        entry = principled_to_paper(
            diffuse[:3],
            mat.metallic,
            mat.roughness,
            0.0,
            1.45,
            mat.specular_intensity,
            diffuse[3],
            False,
        )
    settings = getattr(mat, "raytree", None)
    if settings is not None and settings.use_override:
        entry.update(
            ka=float(settings.ka),
            kd=float(settings.kd),
            ks=float(settings.ks),
            shininess=float(settings.shininess),
            kt=float(settings.kt),
            ior=float(settings.ior),
        )
    entry["name"] = mat.name
    return entry


# ---------------------------------------------------------------- calibrated mode (issue 5)
# The optional keys of the calibrated shading (docs/cycles.md): the BSDF weights that Cycles
# renders, read from the material's node tree, and each lamp's power in watts.


def _closure_weights(node, weight, acc, warnings, mat_name, depth=0):
    """Adds weight x (the closures of ``node``) into acc: albedo, mirror, glass, transparent."""
    kind = node.bl_idname
    if depth > 16:
        return
    if kind in ("ShaderNodeMixShader", "ShaderNodeAddShader"):
        if kind == "ShaderNodeMixShader":
            fac, linked = _socket(node, "Fac", default=0.5)
            if linked:
                warnings.append(
                    f"material '{mat_name}': a linked Mix Shader factor is read as {fac:g}"
                )
            parts = ((node.inputs[1], 1.0 - fac), (node.inputs[2], fac))
        else:
            parts = ((node.inputs[0], 1.0), (node.inputs[1], 1.0))
        for sock, w in parts:
            if sock.is_linked and w > 0:
                _closure_weights(
                    sock.links[0].from_node, weight * w, acc, warnings, mat_name, depth + 1
                )
        return
    color = np.array(_socket(node, "Color", "Base Color", default=(0.8, 0.8, 0.8, 1))[0][:3])
    if kind == "ShaderNodeBsdfDiffuse":
        acc["albedo"] += weight * color
    elif kind in ("ShaderNodeBsdfGlossy", "ShaderNodeBsdfAnisotropic"):
        if _socket(node, "Roughness", default=0.0)[0] > 0:
            warnings.append(f"material '{mat_name}': a rough Glossy BSDF is rendered as a mirror")
        acc["mirror"] += weight * color
    elif kind in ("ShaderNodeBsdfGlass", "ShaderNodeBsdfRefraction"):
        acc["glass"] += weight * color
        acc["ior"] = float(_socket(node, "IOR", default=1.45)[0])
    elif kind == "ShaderNodeBsdfTransparent":
        acc["transparent"] += weight * float(color.mean())
    elif kind == "ShaderNodeBsdfPrincipled":
        # An approximation (docs/cycles.md): the dielectric specular layer is left out.
        metallic = float(_socket(node, "Metallic", default=0.0)[0])
        transmission = float(_socket(node, "Transmission Weight", "Transmission", default=0)[0])
        alpha = float(_socket(node, "Alpha", default=1.0)[0])
        acc["albedo"] += weight * alpha * (1 - metallic) * (1 - transmission) * color
        acc["mirror"] += weight * alpha * metallic * color
        acc["glass"] += weight * alpha * (1 - metallic) * transmission * color
        acc["transparent"] += weight * (1 - alpha)
        acc["ior"] = float(_socket(node, "IOR", default=1.45)[0])
    else:
        warnings.append(f"material '{mat_name}': {node.bl_idname} is not in the calibrated model")


def calibrated_material(mat, warnings):
    """The calibrated keys of a material: Blender's default surface (no material) is Cycles'
    grey diffuse 0.8; otherwise the closures that feed the active output's Surface."""
    acc = {
        "albedo": np.zeros(3),
        "mirror": np.zeros(3),
        "glass": np.zeros(3),
        "transparent": 0.0,
        "ior": None,
    }
    surface = None
    if mat is not None and mat.node_tree is not None:
        for out in mat.node_tree.nodes:
            if out.bl_idname == "ShaderNodeOutputMaterial" and out.is_active_output:
                sock = out.inputs.get("Surface")
                if sock is not None and sock.is_linked:
                    surface = sock.links[0].from_node
    if surface is not None:
        _closure_weights(surface, 1.0, acc, warnings, mat.name)
    elif mat is None:
        acc["albedo"] += 0.8
    else:
        acc["albedo"] += np.array(mat.diffuse_color[:3])
    out = {
        "albedo": acc["albedo"].tolist(),
        "mirror": acc["mirror"].tolist(),
        "glass": acc["glass"].tolist(),
        "transparent": float(min(acc["transparent"], 1.0)),
    }
    if acc["ior"] is not None and np.any(acc["glass"] > 0):
        out["ior"] = acc["ior"]
    return out


def calibrated_keys(data, sources, lamp_objects, sun_distance, warnings=None):
    """Adds the calibrated model's keys to an exported scene dict, in place (docs/cycles.md).

    ``sources``: the Blender material of each material entry; ``lamp_objects``: the lamp object
    of each light entry, in order.
    """
    warnings = [] if warnings is None else warnings
    for entry, mat in zip(data["materials"], sources, strict=True):
        entry.update(calibrated_material(mat, warnings))
    for entry, obj in zip(data["lights"], lamp_objects, strict=True):
        calibrated_light(entry, obj, sun_distance)
    return data


def world_radiance(scene, warnings):
    """The world's uniform radiance (Background colour x strength), for the calibrated model's
    ambient and background; 0 where the world is not a plain colour."""
    world = scene.world
    if world is None:
        return [0.0, 0.0, 0.0]
    uses_nodes = bpy.app.version >= (5, 0, 0) or getattr(world, "use_nodes", False)
    if world.node_tree is not None and uses_nodes:
        for out in world.node_tree.nodes:
            if out.bl_idname != "ShaderNodeOutputWorld" or not out.is_active_output:
                continue
            sock = out.inputs.get("Surface")
            if sock is None or not sock.is_linked:
                return [0.0, 0.0, 0.0]
            node = sock.links[0].from_node
            if node.bl_idname != "ShaderNodeBackground" or node.inputs["Color"].is_linked:
                warnings.append(f"world '{world.name}': not a plain colour; RayTree uses black")
                return [0.0, 0.0, 0.0]
            strength = float(node.inputs["Strength"].default_value)
            return [float(c) * strength for c in node.inputs["Color"].default_value[:3]]
        return [0.0, 0.0, 0.0]
    return [float(c) for c in world.color]


def calibrated_light(entry, obj, sun_distance=None):
    """Adds ``power_w`` (and ``axis_cosine`` for a 3.x spot) to a lamp's contract entry.

    Area: Blender 4.0+'s power (3.x's times pi / 4, as 4.0 converts old files); per square
    metre when not normalized. Sun: the power that gives its irradiance at the exported point's
    distance d, strength * 4 pi d^2.
    """
    light = obj.data
    power = float(light.energy) * 2.0 ** float(getattr(light, "exposure", 0.0))
    if light.type == "AREA":
        w, h = entry["size"]
        if not getattr(light, "normalize", True):
            power *= w * h
        if bpy.app.version < (4, 0, 0):
            power *= math.pi / 4
    elif light.type == "SUN" and sun_distance is not None:
        power *= 4 * math.pi * sun_distance**2
    entry["power_w"] = power
    if light.type == "SPOT" and bpy.app.version < (4, 0, 0):
        entry["axis_cosine"] = True  # Cycles < 4.0 multiplies the spot's edge by cos(angle)
    return entry


def _mesh_arrays(obj):
    """(vertices float64 (n, 3) in object space, corner vertex indices, starts, totals,
    material index per face) of an evaluated object, via to_mesh() and foreach_get."""
    mesh = obj.to_mesh()
    try:
        if mesh is None:
            return None
        nv, nl, nf = len(mesh.vertices), len(mesh.loops), len(mesh.polygons)
        co = np.empty(nv * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        corners = np.empty(nl, dtype=np.int32)
        mesh.loops.foreach_get("vertex_index", corners)
        starts = np.empty(nf, dtype=np.int32)
        totals = np.empty(nf, dtype=np.int32)
        mats = np.empty(nf, dtype=np.int32)
        mesh.polygons.foreach_get("loop_start", starts)
        mesh.polygons.foreach_get("loop_total", totals)
        mesh.polygons.foreach_get("material_index", mats)
        return co.reshape(-1, 3).astype(np.float64), corners, starts, totals, mats
    finally:
        obj.to_mesh_clear()


def _face_lists(corners, starts, totals):
    """Faces as lists of vertex indices, in Blender's order, without a loop over vertices."""
    if len(totals) == 0:
        return []
    k = int(totals[0])
    if np.all(totals == k) and np.array_equal(starts, np.arange(len(totals)) * k):
        return corners.reshape(-1, k).tolist()
    flat = corners.tolist()
    return [flat[s : s + t] for s, t in zip(starts.tolist(), totals.tolist(), strict=True)]


def _export_camera(scene):
    cam_obj = scene.camera
    if cam_obj is None:
        raise ExportError(f"scene '{scene.name}': has no active camera (set Scene > Camera)")
    if cam_obj.type != "CAMERA":
        raise ExportError(
            f"camera '{cam_obj.name}': the scene's camera is a {cam_obj.type.lower()}, "
            "not a camera object"
        )
    cam = cam_obj.data
    if cam.type != "PERSP":
        kind = {"ORTHO": "orthographic", "PANO": "panoramic"}.get(cam.type, cam.type)
        raise ExportError(
            f"camera '{cam_obj.name}': {kind} cameras are not supported "
            "(RayTree renders perspective cameras only)"
        )
    render = scene.render
    width = max(1, render.resolution_x * render.resolution_percentage // 100)
    height = max(1, render.resolution_y * render.resolution_percentage // 100)
    if abs(render.pixel_aspect_x - render.pixel_aspect_y) > 1e-6:
        raise ExportError(
            f"scene '{scene.name}': pixel aspect {render.pixel_aspect_x:g}:"
            f"{render.pixel_aspect_y:g} is not supported (RayTree renders square pixels)"
        )
    fov, shift = camera_fov_and_shift(
        cam.lens,
        cam.sensor_width,
        cam.sensor_height,
        cam.sensor_fit,
        width,
        height,
        (cam.shift_x, cam.shift_y),
    )
    m = _matrix(cam_obj.matrix_world)
    eye = m[:3, 3]
    forward = _unit(-m[:3, 2], f"camera '{cam_obj.name}'")
    up = _unit(m[:3, 1], f"camera '{cam_obj.name}'")
    return {
        "eye": eye.tolist(),
        "look_at": (eye + forward).tolist(),
        "up": up.tolist(),
        "fov_deg": fov,
        "width": int(width),
        "height": int(height),
        "shift": shift,
    }


def _light_entry(obj, matrix, warnings, scene_center, scene_radius):
    light = obj.data
    name = obj.name
    m = matrix
    position = m[:3, 3]
    direction = _unit(-m[:3, 2], f"lamp '{name}'")
    power = float(light.energy) * 2.0 ** float(getattr(light, "exposure", 0.0))
    color = np.array(light.color, dtype=np.float64)
    if getattr(light, "use_temperature", False):
        color = color * np.array(light.temperature_color, dtype=np.float64)
    if getattr(light, "use_nodes", False):
        warnings.append(f"lamp '{name}': its node tree is ignored (colour and power used)")
    kind = light.type
    if kind == "POINT":
        return {
            "type": "point",
            "position": position.tolist(),
            "color": color.tolist(),
            "intensity": lamp_intensity("POINT", power),
        }
    if kind == "SPOT":
        if getattr(light, "use_square", False):
            warnings.append(f"lamp '{name}': a square spot is exported as a round cone")
        return {
            "type": "spot",
            "position": position.tolist(),
            "direction": direction.tolist(),
            "angle_deg": math.degrees(light.spot_size),
            "blend": float(light.spot_blend),
            "color": color.tolist(),
            "intensity": lamp_intensity("SPOT", power),
        }
    if kind == "AREA":
        sx = float(np.linalg.norm(m[:3, 0]))
        sy = float(np.linalg.norm(m[:3, 1]))
        if light.shape in ("RECTANGLE", "ELLIPSE"):
            size = [light.size * sx, light.size_y * sy]
        else:  # SQUARE, DISK: one size; disc and ellipse by their bounding rectangle
            size = [light.size * sx, light.size * sy]
        return {
            "type": "flap",
            "position": position.tolist(),
            "direction": direction.tolist(),
            "up": _unit(m[:3, 1], f"lamp '{name}'").tolist(),
            "size": size,
            "color": color.tolist(),
            "intensity": lamp_intensity(
                "AREA",
                power,
                area=size[0] * size[1],
                normalize=bool(getattr(light, "normalize", True)),
                blender_version=bpy.app.version,
            ),
        }
    if kind == "SUN":
        warnings.append(
            f"lamp '{name}': the paper has no sun lamp; exported as a point lamp "
            f"{SUN_DISTANCE_RADII:g} scene radii away along its direction (parallel light)"
        )
        far = scene_center - direction * SUN_DISTANCE_RADII * scene_radius
        return {
            "type": "point",
            "position": far.tolist(),
            "color": color.tolist(),
            "intensity": lamp_intensity("SUN", power),
        }
    raise ExportError(f"lamp '{name}': unsupported lamp type {kind}")


def _visible(instance):
    """Whether a depsgraph instance is rendered: hide_render is honoured here too because the
    operators read the viewport depsgraph, which only knows viewport visibility."""
    obj = instance.object
    if not instance.show_self:
        return False
    if obj.hide_render or (obj.original is not None and obj.original.hide_render):
        return False
    parent = instance.parent if instance.is_instance else None
    return not (parent is not None and parent.original.hide_render)


def export_scene(depsgraph, warnings=None, shading=None):
    """The scene contract dict of ``depsgraph`` (evaluated), and the warnings met on the way.

    ``shading`` "calibrated" (default: the scene's ``raytree.shading`` setting where the add-on
    has one, else "paper") also writes the calibrated model's keys (calibrated_keys).

    Raises ExportError for a scene that cannot be rendered faithfully (no camera, orthographic
    or panoramic camera, non-square pixels).
    """
    if warnings is None:
        warnings = []
    scene = depsgraph.scene
    settings = scene.raytree
    camera = _export_camera(scene)

    materials, material_index = [], {}
    sources = []  # the Blender material of each entry (None: the default surface)

    def material_slot_table(obj):
        table = []
        for slot in obj.material_slots:
            mat = slot.material
            key = mat.name_full if mat is not None else None
            if key not in material_index:
                material_index[key] = len(materials)
                materials.append(material_to_paper(mat, warnings))
                sources.append(mat)
            table.append(material_index[key])
        if not table:
            if None not in material_index:
                material_index[None] = len(materials)
                materials.append(material_to_paper(None, warnings))
                sources.append(None)
            table.append(material_index[None])
        return np.array(table, dtype=np.int64)

    meshes, lamps = [], []
    cache = {}
    counts = {}
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in GEOMETRY_TYPES and obj.type != "LIGHT":
            continue
        if not _visible(inst):
            continue
        matrix = _matrix(inst.matrix_world)
        if obj.type == "LIGHT":
            lamps.append((obj, matrix))
            continue
        # The same evaluated object instanced many times gives the same mesh: read it once.
        key = (obj.as_pointer(), obj.data.as_pointer() if obj.data is not None else 0)
        if key not in cache:
            arrays = _mesh_arrays(obj)
            if arrays is None or len(arrays[2]) == 0:
                cache[key] = None
            else:
                co, corners, starts, totals, mats = arrays
                table = material_slot_table(obj)
                per_face = table[np.clip(mats, 0, len(table) - 1)]
                cache[key] = (co, _face_lists(corners, starts, totals), per_face)
        entry = cache[key]
        if entry is None:
            continue
        co, faces, per_face = entry
        world = co @ matrix[:3, :3].T + matrix[:3, 3]
        if len(world):
            lo, hi = np.minimum(lo, world.min(axis=0)), np.maximum(hi, world.max(axis=0))
        base = inst.parent.name + "/" + obj.name if inst.is_instance else obj.name
        counts[base] = counts.get(base, 0) + 1
        name = base if counts[base] == 1 else f"{base}#{counts[base]}"
        uniform = bool(np.all(per_face == per_face[0]))
        meshes.append(
            {
                "name": name,
                "vertices": world.tolist(),
                "faces": faces,
                "material": int(per_face[0]) if uniform else per_face.tolist(),
            }
        )

    if np.all(hi >= lo):
        center, radius = (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1.0)
    else:
        center, radius = np.zeros(3), 1.0
    lights = [_light_entry(obj, m, warnings, center, radius) for obj, m in lamps]
    if not materials:
        materials.append(material_to_paper(None, warnings))
        sources.append(None)

    data = {
        "format": "raytree-scene",
        "version": 1,
        "camera": camera,
        "background": [float(c) for c in settings.background],
        "ambient": [float(c) for c in settings.ambient],
        "max_depth": int(settings.max_depth),
        "visibility": "paper" if settings.visibility == "PAPER" else "nearest",
        "materials": materials,
        "meshes": meshes,
        "lights": lights,
    }
    if shading is None:
        shading = str(getattr(settings, "shading", "PAPER")).lower()
    if shading == "calibrated":
        lamp_objects = [obj for obj, _ in lamps]
        calibrated_keys(data, sources, lamp_objects, SUN_DISTANCE_RADII * radius, warnings)
        # Cycles' world lights the scene and is seen where nothing is: the calibrated ambient
        # and background are its radiance, not the paper's settings.
        data["ambient"] = data["background"] = world_radiance(scene, warnings)
        data["shading"] = "calibrated"
    return data
