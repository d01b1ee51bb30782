"""Emissive polygons: seen by every ray, and (on request) the paper's flaps that light the scene.

A material's ``emission`` (RGB radiance L: Blender's Emission colour x strength) is added to
the local colour of every hit on it, in both models, so that an emitter is seen by the camera
and in reflections and transmissions. The calibrated model adds radiance to radiance, as Cycles
does. The paper model adds it unchanged as well: a pixel that sees an emitter of radiance L
shows L, the value Blender shows for it (the paper's colours are on the same 0..1 display
scale), whatever the paper's light intensities.

Emission lights nothing by itself: a Whitted tree sends shadow rays to lights only. With the
scene key ``"emission_lights": true`` every emissive polygon becomes the paper's flap (section
3.1.3, a rectangle that lights the half-space in front of it), one per side, because Cycles
lights a scene from both sides of an emissive mesh (``EMISSION_SAMPLING_FRONT_BACK``, the
default of a material's Emission Sampling "Auto", intern/cycles/scene/shader.cpp). Each side of
a Lambertian emitter of radiance L and area A emits pi L A watts: the flap's ``power`` (RGB
watts), which the calibrated model treats as Blender's area lamp of that power (radiance
P / (pi A) = L). The paper model's flap gets the intensity that the add-on gives an area lamp of
that power (addon/mapping.py ``lamp_intensity``: on-axis P / pi relative to a 1000 W point
lamp's P / 4 pi), i.e. 4 pi L A / 1000.

A rectangle (four corners at right angles) is its own flap. Any other polygon becomes a
rectangle of the same area, centred at its centroid, with the proportions of its extent along
its longest edge and across it, and a warning says how many per material.

Each flap lies a hair (FLAP_OFFSET of the polygon's size and coordinates, far above their
rounding) in front of the side it lights: a shadow ray toward it ends before the polygon, which
therefore never shadows its own light, and the polygon's own points lie behind the flap, which
lights nothing behind it (a flap in the polygon's plane would meet both at the rounding's
mercy).
"""

from __future__ import annotations

import numpy as np

from ..errors import SceneError
from .lights import Light

# REFERENCE_POWER_W of the scene contract: a lamp of intensity 1.0 is 1000 W (addon/mapping.py)
REFERENCE_POWER_W = 1000.0
# Four corners whose edges meet at |cos| below this are a rectangle (a flap as it is).
RIGHT_ANGLE_COS = 1e-6
# How far in front of its polygon a flap lies, relative to the polygon's size and coordinates.
FLAP_OFFSET = 1e-6
# More emitters than this: each is two lights, and the render time grows with every one.
MANY_EMITTERS = 64


def add_emission(C, scene, material):
    """Adds each hit's emission to its local colour ``C`` in place (nothing for a scene without
    an emitter, so that its images stay bit for bit what they were)."""
    emission = scene.materials.emission
    if emission is not None and emission.any():
        C += emission[material]
    return C


def use_emission_lights(data) -> bool:
    """The scene key ``emission_lights`` (default false)."""
    value = data.get("emission_lights", False)
    if not isinstance(value, bool):
        raise SceneError("emission_lights", "expected true or false")
    return value


def _rectangle(corners, normal):
    """(centre, up, size) of the flap of one polygon, and whether it is a true rectangle."""
    edges = np.roll(corners, -1, axis=0) - corners
    lengths = np.linalg.norm(edges, axis=1)
    unit = edges / np.maximum(lengths, 1e-300)[:, None]
    if len(corners) == 4:
        cosines = np.einsum("ij,ij->i", unit, np.roll(unit, -1, axis=0))
        if np.all(np.abs(cosines) < RIGHT_ANGLE_COS):
            return corners.mean(axis=0), unit[1], (lengths[0], lengths[1]), True
    up = unit[np.argmax(lengths)]
    right = np.cross(normal, up)
    rel = corners - corners.mean(axis=0)
    extent = np.ptp(rel @ right), np.ptp(rel @ up)
    # Newell's area of a planar polygon: half the length of the sum of its edges' cross products
    area = 0.5 * np.linalg.norm(np.cross(corners, np.roll(corners, -1, axis=0)).sum(axis=0))
    scale = np.sqrt(area / max(extent[0] * extent[1], 1e-300))
    return corners.mean(axis=0), up, (extent[0] * scale, extent[1] * scale), False


def _flaps(corners, normal, L):
    """The two flaps (front and back) of one emissive polygon of radiance L (RGB)."""
    centre, up, size, exact = _rectangle(corners, normal)
    area = size[0] * size[1]
    offset = FLAP_OFFSET * (max(size) + np.abs(corners).max())
    lights = []
    for side in (normal, -normal):
        position = centre + offset * side
        light = Light.flap(position, L * (4 * np.pi * area / REFERENCE_POWER_W), side, up, size)
        light.power = L * (np.pi * area)
        lights.append(light)
    return lights, exact


def emission_lights(polygons, materials, enabled, warnings):
    """The flaps of every emissive polygon when ``enabled``; otherwise none, and a warning per
    emissive material that its emission lights nothing."""
    emission = materials.emission
    if emission is None or not emission.any():
        return []
    used = np.unique(polygons.material)
    emissive = [int(m) for m in used if emission[m].any()]
    if not enabled:
        for m in emissive:
            warnings.append(
                f"material '{materials.names[m]}': its emission is seen but lights nothing "
                "(set emission_lights, the panel's 'Emission Lights', to light with it)"
            )
        return []
    lights, approximated = [], {}
    polys = np.nonzero(np.isin(polygons.material, emissive))[0]
    for p in polys:
        m = int(polygons.material[p])
        pair, exact = _flaps(polygons.polygon_vertices(p), polygons.normal[p], emission[m])
        lights += pair
        approximated[m] = approximated.get(m, 0) + (not exact)
    for m, count in approximated.items():
        if count:
            warnings.append(
                f"material '{materials.names[m]}': {count} emissive polygon(s) are not "
                "rectangles; each lights as a rectangle of the same area"
            )
    if len(polys) > MANY_EMITTERS:
        warnings.append(
            f"{len(polys)} emissive polygons light the scene as {len(lights)} flaps: "
            "the render time grows with each"
        )
    return lights
