"""Image Texture nodes -> the contract's ``images`` and ``materials[i].base_color_texture``.

A texture is honoured where an Image Texture node's Color output feeds a Principled BSDF's
Base Color or a Diffuse BSDF's Color, directly, through Reroute nodes (which pass their input
unchanged) or through a Mix node multiplying it by a constant colour (image_node). Its Vector
input is a UV map: a UV Map node's, else the mesh's active render UV map (what Blender uses
for an unlinked Vector). The texels come from ``Image.pixels`` with ``foreach_get``, which
covers packed, file and generated images and every format Blender reads.
Reading ``pixels`` loads the image into memory; nothing is saved, packed or changed.

``Image.pixels`` of an 8-bit image are the stored (sRGB-encoded) values, not linearised: the
colour space is written beside them and the core decodes after interpolating, as Cycles does.
Float images are held linear by Blender, so they are written as ``Linear``.
"""

from __future__ import annotations

import os
import re

import numpy as np

MAX_REROUTES = 16
# Blender colour spaces read as the core's ones; another name is read as sRGB, with a warning.
NON_COLOR = {"Non-Color", "Raw", "Generic Data"}
TEXEL_LIMIT = 1e3  # the core's range of texels (shading/textures.py)
# Images up to this many texels are written inside an exported JSON file (a 64 x 64 RGBA image
# is some 100 KB of text); larger ones go to a .npy file beside it (with_files).
INLINE_TEXELS = 64 * 64


def image_node(socket, depth=0):
    """(the Image Texture node whose Color output feeds ``socket``, the constant RGB that
    multiplies its colour on the way), or (None, None). Followed: Reroutes, and a Mix node
    (or 3.x MixRGB) that multiplies the texture by a constant colour, as glTF's importer writes
    baseColorFactor: Multiply with factor f and constant C gives texel ((1 - f) + f C), still
    the texel times a constant, which is what the core multiplies (shading/textures.py)."""
    if socket is None or not socket.is_linked or depth > MAX_REROUTES:
        return None, None
    link = socket.links[0]
    node = link.from_node
    if node.bl_idname == "NodeReroute":
        return image_node(node.inputs[0], depth + 1)
    if node.bl_idname in ("ShaderNodeMix", "ShaderNodeMixRGB"):
        return _multiplied(node, depth)
    if node.bl_idname != "ShaderNodeTexImage" or link.from_socket.name != "Color":
        return None, None
    return (node, np.ones(3)) if node.image is not None and not node.mute else (None, None)


def _multiplied(mix, depth):
    """image_node through a Multiply mix whose first colour is the texture and whose factor and
    second colour are constants (with factor 1 the two colours may be either way round)."""
    rgba = getattr(mix, "data_type", "RGBA") == "RGBA"
    sockets = [s for s in mix.inputs if s.enabled and s.type in ("RGBA", "VALUE")]
    if mix.mute or not rgba or mix.blend_type != "MULTIPLY" or len(sockets) != 3:
        return None, None
    fac, first, second = sockets  # Fac / Factor, Color1 / A, Color2 / B
    if fac.is_linked or first.is_linked == second.is_linked:
        return None, None
    f = float(np.clip(fac.default_value, 0.0, 1.0))
    texture_side, constant = (first, second) if first.is_linked else (second, first)
    if texture_side is second and f != 1.0:
        return None, None  # A (1 - f + f texel) is not the texel times a constant
    tex, scale = image_node(texture_side, depth + 1)
    if tex is None:
        return None, None
    return tex, scale * ((1.0 - f) + f * np.array(constant.default_value[:3], dtype=np.float64))


def colour_socket(node):
    """The socket of a BSDF node that a texture replaces: Base Color or Color."""
    return node.inputs.get("Base Color") or node.inputs.get("Color")


def texture_scale(node):
    """The constant RGB that multiplies the texel of a BSDF node's textured colour (the node's
    constant colour in the core's terms), or None when its colour is not an image texture."""
    return image_node(colour_socket(node))[1]


def _uv_map(tex, mat_name, warnings):
    """The UV map a texture node reads: a UV Map node's (empty: the active render map)."""
    vector = tex.inputs.get("Vector")
    if vector is None or not vector.is_linked:
        return ""
    source = vector.links[0].from_node
    if source.bl_idname == "ShaderNodeUVMap":
        return source.uv_map
    if not (source.bl_idname == "ShaderNodeTexCoord" and vector.links[0].from_socket.name == "UV"):
        warnings.append(
            f"material '{mat_name}': the Vector of '{tex.name}' comes from '{source.name}'; "
            "RayTree reads the active render UV map instead"
        )
    return ""


def colorspace(image, warnings) -> str:
    """The core's colour space of a Blender image's ``pixels`` (the module's docstring)."""
    if image.is_float:
        return "Linear"
    name = image.colorspace_settings.name
    if name in NON_COLOR:
        return "Non-Color"
    if name == "sRGB":
        return "sRGB"
    if name.startswith("Linear"):
        return "Linear"
    warnings.append(f"image '{image.name}': colour space '{name}' is read as sRGB")
    return "sRGB"


class ImageTable:
    """The images the materials' textures read, each Blender image once."""

    def __init__(self, warnings):
        self.warnings = warnings
        self.entries, self._names = [], {}

    def texture(self, node, mat_name):
        """The contract's ``base_color_texture`` of a BSDF node, or None (no texture, or an
        image without pixels: a warning, and the constant colour stays)."""
        tex, _ = image_node(colour_socket(node))
        if tex is None:
            return None
        name = self._add(tex.image)
        if name is None:
            return None
        if tex.projection != "FLAT":
            self.warnings.append(
                f"material '{mat_name}': '{tex.name}' projects {tex.projection}; "
                "RayTree reads it flat through the UV map"
            )
        return {
            "image": name,
            "interpolation": tex.interpolation,
            "extension": tex.extension,
            "uv_map": _uv_map(tex, mat_name, self.warnings),
        }

    def _add(self, image):
        key = image.name_full
        if key not in self._names:
            pixels = _pixels(image)
            if pixels is None:
                self.warnings.append(
                    f"image '{image.name}' has no pixels (a missing file?): "
                    "its material keeps its constant colour"
                )
            else:
                entry = {"name": key, "pixels": pixels}
                entry["colorspace"] = colorspace(image, self.warnings)
                self.entries.append(entry)
            self._names[key] = None if pixels is None else key
        return self._names[key]

    def keys(self) -> dict:
        """The scene's ``images`` key (none without textures)."""
        return {"images": self.entries} if self.entries else {}


def _pixels(image):
    """(H, W, channels) float32 texels of a Blender image, row 0 at the bottom, or None."""
    width, height = image.size
    channels = image.channels
    if width * height * channels == 0:
        return None
    flat = np.empty(width * height * channels, dtype=np.float32)
    image.pixels.foreach_get(flat)
    # Float images may hold negative or huge values (HDR): the core reads texels in [0, 1e3].
    return np.clip(np.nan_to_num(flat), 0.0, TEXEL_LIMIT).reshape(height, width, channels)


def corner_uvs(mesh, uv_map):
    """(loops, 2) float64 UVs of a mesh's UV map ``uv_map`` (empty or missing: the active
    render one), or None when the mesh has no UV map."""
    layers = mesh.uv_layers
    if not len(layers):
        return None
    layer = layers.get(uv_map) if uv_map else None
    if layer is None:
        layer = next((la for la in layers if la.active_render), layers[0])
    uv = np.empty(len(mesh.loops) * 2, dtype=np.float32)
    if hasattr(layer, "uv"):  # Blender 3.5+: the UV attribute
        layer.uv.foreach_get("vector", uv)
    else:
        layer.data.foreach_get("uv", uv)
    return uv.reshape(-1, 2).astype(np.float64)


def _file_stem(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "image"


def with_files(data: dict, json_path: str, write_array) -> dict:
    """A copy of the exported scene ``data`` fit for a JSON file at ``json_path``: a small
    image (up to INLINE_TEXELS texels) inline as nested lists, a larger one a ``.npy`` file
    beside it, written by ``write_array`` (atomically, as every file the add-on writes)."""
    images = data.get("images")
    if not images:
        return data
    folder = os.path.dirname(os.path.abspath(json_path))
    stem = os.path.splitext(os.path.basename(json_path))[0]
    out = []
    for i, entry in enumerate(images):
        pixels = np.asarray(entry["pixels"], dtype=np.float32)
        copy = {k: v for k, v in entry.items() if k != "pixels"}
        if pixels.shape[0] * pixels.shape[1] <= INLINE_TEXELS:
            copy["pixels"] = pixels.tolist()
        else:
            copy["file"] = f"{stem}.{i}.{_file_stem(entry['name'])}.npy"
            write_array(os.path.join(folder, copy["file"]), np.ascontiguousarray(pixels))
        out.append(copy)
    return {**data, "images": out}
