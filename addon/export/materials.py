"""Materials -> the contract's materials: the paper's coefficients from the Principled BSDF
(docs/addon.md, "Materials") and the calibrated model's closure weights (docs/cycles.md).

The arithmetic is in addon/mapping.py; here are the node-tree walks that find its inputs.
"""

from __future__ import annotations

import bpy
import numpy as np

from ..mapping import (
    add_principled_closures,
    closures_entry,
    mix_weights,
    new_closures,
    principled_lobes,
    principled_to_paper,
)
from . import images

DEFAULT_MATERIAL_NAME = "(default)"
# Deeper node trees are cut there (a guard against a cycle through node groups).
MAX_NODE_DEPTH = 16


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


def _value(node, *names, default=None):
    return _socket(node, *names, default=default)[0]


def _principled_inputs(node, mat, warnings, base_scale=None):
    """principled_to_paper's arguments from a Principled BSDF node (3.x or 4+ sockets); with
    ``base_scale`` (an image texture gives the colour) the base colour is that constant, the
    factor of the texel (white without a Multiply node, images.image_node)."""
    base, _ = _socket(node, "Base Color", default=(0.8, 0.8, 0.8, 1.0))
    if node.inputs.get("Specular IOR Level") is not None:
        specular, ior_level = _value(node, "Specular IOR Level"), True
    else:
        specular, ior_level = _value(node, "Specular", default=0.5), False
    return (
        base if base_scale is None else tuple(base_scale),
        _value(node, "Metallic", default=0.0),
        _value(node, "Roughness", default=0.5),
        _value(node, "Transmission Weight", "Transmission", default=0.0),
        _value(node, "IOR", default=1.45),
        specular,
        _value(node, "Alpha", default=1.0),
        ior_level,
    )


def _linked_inputs_warning(node, mat, textured, warnings):
    """One warning naming ``node`` and its linked inputs that RayTree reads as their own
    values (all but a Base Color or Color fed by an image texture)."""
    handled = images.colour_socket(node) if textured else None
    linked = [
        f"{sock.name} (from '{sock.links[0].from_node.name}')"
        for sock in node.inputs
        if sock.is_linked and sock != handled
    ]
    if linked:
        warnings.append(
            f"material '{mat.name}': '{node.name}' reads {', '.join(linked)} as the sockets' "
            "own values (only an Image Texture's colour is followed)"
        )


def _diffuse_node(mat):
    """The Diffuse BSDF that feeds the material's active output, or None."""
    node = _surface_node(mat)
    return node if node is not None and node.bl_idname == "ShaderNodeBsdfDiffuse" else None


def _viewport_inputs(mat):
    """No Principled BSDF: the material's viewport display values (Blender 3.x convention for
    its specular: F0 = 0.08 * specular)."""
    diffuse = tuple(mat.diffuse_color)
    return (
        diffuse[:3],
        mat.metallic,
        mat.roughness,
        0.0,
        1.45,
        mat.specular_intensity,
        diffuse[3],
        False,
    )


def material_to_paper(mat, warnings, image_table=None):
    """A Blender material (or None: Blender's default surface) -> a contract material dict.
    With ``image_table`` (images.ImageTable), an Image Texture feeding the Base Color (or a
    Diffuse BSDF's Color) becomes the entry's ``base_color_texture``."""
    if mat is None:
        entry = principled_to_paper((0.8, 0.8, 0.8), specular_is_ior_level=False)
        entry["name"] = DEFAULT_MATERIAL_NAME
        return entry
    node = _diffuse_node(mat) or _principled_node(mat)
    texture = None
    if node is not None and image_table is not None:
        texture = image_table.texture(node, mat.name)
    if node is not None:
        _linked_inputs_warning(node, mat, texture is not None, warnings)
    scale = images.texture_scale(node) if texture is not None else None
    if node is not None and node.bl_idname == "ShaderNodeBsdfPrincipled":
        inputs = _principled_inputs(node, mat, warnings, scale)
    else:
        inputs = _viewport_inputs(mat)
        if scale is not None:  # a textured Diffuse BSDF: the texel's factor, times the texture
            inputs = (tuple(scale), *inputs[1:])
    entry = principled_to_paper(*inputs)
    if texture is not None:
        entry["base_color_texture"] = texture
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


# ---------------------------------------------------------------- calibrated model
# The optional keys of the calibrated shading (docs/cycles.md): the BSDF weights that Cycles
# renders, read from the material's node tree.


def _mix_parts(node, warnings, mat_name):
    """(input socket, share) of a Mix or Add Shader's two shader inputs."""
    if node.bl_idname == "ShaderNodeMixShader":
        fac, linked = _socket(node, "Fac", default=0.5)
        if linked:
            warnings.append(f"material '{mat_name}': a linked Mix Shader factor is read as {fac:g}")
        shares = mix_weights(node.bl_idname, fac)
        return zip((node.inputs[1], node.inputs[2]), shares, strict=True)
    return zip((node.inputs[0], node.inputs[1]), mix_weights(node.bl_idname), strict=True)


def _bsdf_closures(node, weight, acc, warnings, mat_name):
    """Adds weight x one BSDF node's closures into acc (albedo, mirror, glass, transparent)."""
    kind = node.bl_idname
    color = np.array(_value(node, "Color", "Base Color", default=(0.8, 0.8, 0.8, 1))[:3])
    if images.texture_scale(node) is not None:  # times the texel (images.image_node)
        color = images.texture_scale(node)
    if kind == "ShaderNodeBsdfDiffuse":
        acc["albedo"] += weight * color
    elif kind in ("ShaderNodeBsdfGlossy", "ShaderNodeBsdfAnisotropic"):
        if _value(node, "Roughness", default=0.0) > 0:
            warnings.append(f"material '{mat_name}': a rough Glossy BSDF is rendered as a mirror")
        acc["mirror"] += weight * color
    elif kind in ("ShaderNodeBsdfGlass", "ShaderNodeBsdfRefraction"):
        acc["glass"] += weight * color
        acc["ior"] = float(_value(node, "IOR", default=1.45))
    elif kind == "ShaderNodeBsdfTransparent":
        acc["transparent"] += weight * float(color.mean())
    elif kind == "ShaderNodeBsdfPrincipled":
        _principled_closures(node, weight, color, acc, warnings, mat_name)
    elif kind != "ShaderNodeEmission":  # emission: export/lights.py material_emission
        warnings.append(f"material '{mat_name}': {node.bl_idname} is not in the calibrated model")


def _principled_closures(node, weight, color, acc, warnings, mat_name):
    """A Principled BSDF's closures, and its specular lobes as the ``principled`` key (one per
    material: a second Principled BSDF in a mix keeps only its diffuse, mirror and glass)."""
    metallic = float(_value(node, "Metallic", default=0.0))
    transmission = float(_value(node, "Transmission Weight", "Transmission", default=0))
    alpha = float(_value(node, "Alpha", default=1.0))
    ior = _value(node, "IOR", default=1.45)
    add_principled_closures(acc, weight, color, metallic, transmission, alpha, ior)
    if acc["principled"] is not None:
        warnings.append(f"material '{mat_name}': only one Principled BSDF's highlight is shaded")
        return
    v2 = node.inputs.get("Specular IOR Level") is not None
    tint = _value(node, "Specular Tint", default=(1.0, 1.0, 1.0) if v2 else 0.0)
    acc["principled"] = principled_lobes(
        weight,
        color,
        metallic,
        float(_value(node, "Roughness", default=0.5)),
        transmission,
        alpha,
        float(ior),
        float(_value(node, "Specular IOR Level", "Specular", default=0.5)),
        tint if not v2 or hasattr(tint, "__len__") else (tint,) * 3,
        2 if v2 else 1,
        getattr(node, "distribution", "GGX"),
    )


def _closure_weights(node, weight, acc, warnings, mat_name, depth=0):
    """Adds weight x (the closures of ``node``) into acc, through Mix and Add Shaders."""
    if depth > MAX_NODE_DEPTH:
        return
    if node.bl_idname not in ("ShaderNodeMixShader", "ShaderNodeAddShader"):
        _bsdf_closures(node, weight, acc, warnings, mat_name)
        return
    for sock, w in _mix_parts(node, warnings, mat_name):
        if sock.is_linked and w > 0:
            _closure_weights(
                sock.links[0].from_node, weight * w, acc, warnings, mat_name, depth + 1
            )


def _surface_node(mat):
    """The node that feeds the active material output's Surface, or None."""
    surface = None
    if mat is not None and mat.node_tree is not None:
        for out in mat.node_tree.nodes:
            if out.bl_idname == "ShaderNodeOutputMaterial" and out.is_active_output:
                sock = out.inputs.get("Surface")
                if sock is not None and sock.is_linked:
                    surface = sock.links[0].from_node
    return surface


def calibrated_material(mat, warnings):
    """The calibrated keys of a material: Blender's default surface (no material) is Cycles'
    grey diffuse 0.8; otherwise the closures that feed the active output's Surface."""
    acc = new_closures()
    surface = _surface_node(mat)
    if surface is not None:
        _closure_weights(surface, 1.0, acc, warnings, mat.name)
    elif mat is None:
        acc["albedo"] += 0.8
    else:
        acc["albedo"] += np.array(mat.diffuse_color[:3])
    return closures_entry(acc)


class MaterialTable:
    """The contract's materials, each Blender material once, in the order meshes meet them;
    ``sources`` holds the Blender material of each entry (None: Blender's default surface)."""

    def __init__(self, warnings):
        self.warnings = warnings
        self.entries, self.sources, self._index = [], [], {}
        self.images = images.ImageTable(warnings)

    def index(self, mat):
        """The entry index of ``mat`` (None: the default surface), added on first sight."""
        key = mat.name_full if mat is not None else None
        if key not in self._index:
            self._index[key] = len(self.entries)
            self.entries.append(material_to_paper(mat, self.warnings, self.images))
            self.sources.append(mat)
        return self._index[key]

    def slot_table(self, obj):
        """The entry index of each of ``obj``'s material slots (one default entry for none)."""
        table = [self.index(slot.material) for slot in obj.material_slots]
        if not table:
            table.append(self.index(None))
        return np.array(table, dtype=np.int64)

    def ensure_one(self):
        """A scene without any mesh still has one material (the contract asks for one)."""
        if not self.entries:
            self.entries.append(material_to_paper(None, self.warnings))
            self.sources.append(None)
