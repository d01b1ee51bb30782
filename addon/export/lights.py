"""Lamps -> the contract's lights, and the calibrated model's lamp power and world radiance.

docs/addon.md ("Lamps and the energy conversion") gives the mapping; the arithmetic is in
addon/mapping.py. A sun becomes a point lamp far away (the paper has no parallel light).
"""

from __future__ import annotations

import math

import bpy
import numpy as np

from ..mapping import (
    SUN_DISTANCE_RADII,
    ExportError,
    area_power_w,
    area_size,
    lamp_color,
    lamp_intensity,
    lamp_power,
    mix_weights,
    sun_position,
    sun_power_w,
    unit,
)
from .materials import MAX_NODE_DEPTH
from .materials import _surface_node as surface_node


def _power(light):
    return lamp_power(light.energy, getattr(light, "exposure", 0.0))


def _point(light, m, name, warnings, sphere):
    return {"type": "point", "position": m[:3, 3].tolist()}, lamp_intensity("POINT", _power(light))


def _spot(light, m, name, warnings, sphere):
    if getattr(light, "use_square", False):
        warnings.append(f"lamp '{name}': a square spot is exported as a round cone")
    entry = {
        "type": "spot",
        "position": m[:3, 3].tolist(),
        "direction": unit(-m[:3, 2], f"lamp '{name}'").tolist(),
        "angle_deg": math.degrees(light.spot_size),
        "blend": float(light.spot_blend),
    }
    return entry, lamp_intensity("SPOT", _power(light))


def _area(light, m, name, warnings, sphere):
    """A flap: its size is the lamp's size times its object's scale."""
    size = area_size(
        light.shape,
        light.size,
        light.size_y,
        float(np.linalg.norm(m[:3, 0])),
        float(np.linalg.norm(m[:3, 1])),
    )
    entry = {
        "type": "flap",
        "position": m[:3, 3].tolist(),
        "direction": unit(-m[:3, 2], f"lamp '{name}'").tolist(),
        "up": unit(m[:3, 1], f"lamp '{name}'").tolist(),
        "size": size,
    }
    intensity = lamp_intensity(
        "AREA",
        _power(light),
        area=size[0] * size[1],
        normalize=bool(getattr(light, "normalize", True)),
        blender_version=bpy.app.version,
    )
    return entry, intensity


def _sun(light, m, name, warnings, sphere):
    warnings.append(
        f"lamp '{name}': the paper has no sun lamp; exported as a point lamp "
        f"{SUN_DISTANCE_RADII:g} scene radii away along its direction (parallel light)"
    )
    far = sun_position(sphere[0], unit(-m[:3, 2], f"lamp '{name}'"), sphere[1])
    return {"type": "point", "position": far.tolist()}, lamp_intensity("SUN", _power(light))


_KINDS = {"POINT": _point, "SPOT": _spot, "AREA": _area, "SUN": _sun}


def light_entry(obj, matrix, warnings, sphere):
    """The contract entry of lamp object ``obj`` placed by ``matrix`` (4 x 4); ``sphere``
    (centre, radius) bounds the scene's geometry (where a sun is put)."""
    light = obj.data
    # Checked first, as every kind needs a direction but a point lamp.
    unit(-matrix[:3, 2], f"lamp '{obj.name}'")
    color = lamp_color(
        light.color, light.temperature_color if getattr(light, "use_temperature", False) else None
    )
    if getattr(light, "use_nodes", False):
        warnings.append(f"lamp '{obj.name}': its node tree is ignored (colour and power used)")
    kind = _KINDS.get(light.type)
    if kind is None:
        raise ExportError(f"lamp '{obj.name}': unsupported lamp type {light.type}")
    entry, intensity = kind(light, matrix, obj.name, warnings, sphere)
    entry.update(color=color.tolist(), intensity=intensity)
    return entry


def calibrated_light(entry, obj, sun_distance=None, area_samples=1):
    """Adds ``power_w`` (and ``axis_cosine`` for a 3.x spot) to a lamp's contract entry; an
    area lamp also gets its ``shape`` and ``samples`` (k x k shadow rays, the add-on's Area
    Samples).

    Area: Blender 4.0+'s power (3.x's times pi / 4, as 4.0 converts old files); per square
    metre when not normalized. Sun: the power that gives its irradiance at the exported point's
    distance d, strength * 4 pi d^2.
    """
    light = obj.data
    power = _power(light)
    if light.type == "AREA":
        normalize = getattr(light, "normalize", True)
        power = area_power_w(power, entry["size"], normalize, bpy.app.version)
        entry["shape"] = "ellipse" if light.shape in ("DISK", "ELLIPSE") else "rectangle"
        entry["samples"] = int(area_samples)
    elif light.type == "SUN" and sun_distance is not None:
        power = sun_power_w(power, sun_distance)
    entry["power_w"] = power
    if light.type == "SPOT" and bpy.app.version < (4, 0, 0):
        entry["axis_cosine"] = True  # Cycles < 4.0 multiplies the spot's edge by cos(angle)
    return entry


def _background_radiance(world, node_tree, warnings):
    """The radiance of the world's active output: a Background node's colour x strength."""
    for out in node_tree.nodes:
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


def world_radiance(scene, warnings):
    """The world's uniform radiance (Background colour x strength), for the calibrated model's
    ambient and background; 0 where the world is not a plain colour."""
    world = scene.world
    if world is None:
        return [0.0, 0.0, 0.0]
    uses_nodes = bpy.app.version >= (5, 0, 0) or getattr(world, "use_nodes", False)
    if world.node_tree is not None and uses_nodes:
        return _background_radiance(world, world.node_tree, warnings)
    return [float(c) for c in world.color]


# ---------------------------------------------------------------- emission
# An emissive surface is seen by every ray in both models and, with the panel's "Emission
# Lights", lights the scene as the paper's flaps (raytree_core/shading/emission.py).

EMISSION_SOCKETS = {
    # node: (colour socket names, strength socket names); Blender 4.0 renamed Principled's
    "ShaderNodeEmission": (("Color",), ("Strength",)),
    "ShaderNodeBsdfPrincipled": (("Emission Color", "Emission"), ("Emission Strength",)),
}


def _emitted(node, mat_name, warnings):
    """Colour x strength of an Emission shader or of a Principled BSDF's emission (RGB)."""
    colours, strengths = EMISSION_SOCKETS[node.bl_idname]
    colour = next((node.inputs[n] for n in colours if node.inputs.get(n) is not None), None)
    strength = next((node.inputs[n] for n in strengths if node.inputs.get(n) is not None), None)
    if colour is None or strength is None:
        return np.zeros(3)
    value = np.array(colour.default_value[:3], dtype=np.float64) * float(strength.default_value)
    if value.any() and (colour.is_linked or strength.is_linked):
        warnings.append(
            f"material '{mat_name}': its emission is driven by a node link; RayTree uses the "
            "sockets' own colour and strength"
        )
    return value


def _emission_of(node, weight, mat_name, warnings, depth=0):
    """weight x the emission of the shader ``node``, through Mix and Add Shaders."""
    kind = node.bl_idname
    if kind in EMISSION_SOCKETS:
        return weight * _emitted(node, mat_name, warnings)
    total = np.zeros(3)
    if kind not in ("ShaderNodeMixShader", "ShaderNodeAddShader") or depth > MAX_NODE_DEPTH:
        return total
    if kind == "ShaderNodeMixShader":
        fac = node.inputs[0]
        parts = zip(node.inputs[1:3], mix_weights(kind, float(fac.default_value)), strict=True)
    else:
        parts = zip(node.inputs[0:2], mix_weights(kind), strict=True)
    for sock, w in parts:
        if sock.is_linked and w > 0:
            total += _emission_of(
                sock.links[0].from_node, weight * w, mat_name, warnings, depth + 1
            )
    return total


def material_emission(mat, warnings):
    """The contract's emission keys of a Blender material (None: Blender's default surface):
    ``{"emission": [r, g, b]}`` (Emission colour x strength) where it emits, else {}. A surface
    that is an Emission shader alone neither diffuses nor reflects: its paper coefficients
    are zero, as Cycles renders it (unless the material's RayTree override is on)."""
    surface = surface_node(mat)
    if surface is None:
        return {}
    value = _emission_of(surface, 1.0, mat.name, warnings)
    if not value.any():
        return {}
    keys = {"emission": value.tolist()}
    settings = getattr(mat, "raytree", None)
    if surface.bl_idname == "ShaderNodeEmission" and not (settings and settings.use_override):
        keys.update(ka=0.0, kd=0.0, ks=0.0, kt=0.0)
    return keys
