"""The exporter's arithmetic: Blender's numbers -> the scene contract's, as plain functions.

Nothing here imports bpy or mathutils (numpy only), so that every mapping can be checked
without Blender (tests/addon/test_mapping.py). addon/export/ reads the values from Blender's
data and calls these; docs/addon.md ("Materials", "Lamps and the energy conversion", "Camera")
and docs/cycles.md (the calibrated keys) describe them.
"""

from __future__ import annotations

import math

import numpy as np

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

# Rec. 709 luminance weights (Blender's default scene-linear space): a metal's F0 from its colour.
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


class ExportError(Exception):
    """A scene RayTree cannot render faithfully; ``str(e)`` is one line naming what and why."""


# ---------------------------------------------------------------- materials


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
    luminance = float(base @ LUMINANCE)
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


def new_closures():
    """The calibrated model's closure weights of a surface, all zero (docs/cycles.md)."""
    return {
        "albedo": np.zeros(3),
        "mirror": np.zeros(3),
        "glass": np.zeros(3),
        "transparent": 0.0,
        "ior": None,
        "principled": None,
    }


def mix_weights(kind, fac=0.5):
    """The shares of a Mix Shader's two shader inputs, (1 - fac, fac), or an Add Shader's, (1, 1)
    (Cycles adds both closures at full weight)."""
    if kind == "ShaderNodeMixShader":
        return 1.0 - fac, fac
    return 1.0, 1.0


def add_principled_closures(acc, weight, color, metallic, transmission, alpha, ior):
    """A Principled BSDF's share of acc (an approximation, docs/cycles.md: its dielectric
    specular layer is left out): alpha of it is the surface, (1 - alpha) is transparent; of the
    surface, metallic mirrors, the rest transmits by ``transmission`` and diffuses the rest."""
    acc["albedo"] += weight * alpha * (1 - metallic) * (1 - transmission) * color
    acc["mirror"] += weight * alpha * metallic * color
    acc["glass"] += weight * alpha * (1 - metallic) * transmission * color
    acc["transparent"] += weight * (1 - alpha)
    acc["ior"] = float(ior)


def closures_entry(acc):
    """The calibrated keys of a material from its accumulated closures: transparency at most 1,
    an ``ior`` only where some light goes through glass."""
    out = {
        "albedo": acc["albedo"].tolist(),
        "mirror": acc["mirror"].tolist(),
        "glass": acc["glass"].tolist(),
        "transparent": float(min(acc["transparent"], 1.0)),
    }
    if acc["ior"] is not None and np.any(acc["glass"] > 0):
        out["ior"] = acc["ior"]
    if acc.get("principled") is not None:
        out["principled"] = acc["principled"]
    return out


def ior_from_f0(f0):
    """Cycles' ``ior_from_F0``: the IOR whose normal-incidence reflectance is f0."""
    r = math.sqrt(min(max(f0, 0.0), 0.99))
    return (1.0 + r) / (1.0 - r)


def _v2_lobes(base, metallic, transmission, ior, level, tint):
    """Principled v2's layer (kernel/svm/closure.h): the IOR Level scales F0 and moves eta."""
    eta = max(float(ior), 1e-5)
    f0 = ((eta - 1.0) / (eta + 1.0)) ** 2
    if level != 0.5:
        f0 *= 2.0 * max(float(level), 0.0)
        eta = ior_from_f0(f0) if ior >= 1.0 else 1.0 / ior_from_f0(f0)
    tint = np.clip(np.asarray(tint, dtype=np.float64)[:3], 0.0, None)
    specular = (1 - metallic) * (1 - transmission) if eta != 1.0 else 0.0
    return {
        "specular": specular,
        "f0": np.clip(f0 * tint, 0.0, 1.0).tolist(),
        "ior": eta,
        "metallic": metallic,
        "metal_f0": np.clip(base, 0.0, 1.0).tolist(),
        "metal_f82": np.minimum(tint, 1.0).tolist(),
    }


def _v1_lobes(base, metallic, transmission, specular, tint):
    """Principled v1's one lobe (3.x kernel/svm/closure.h): F0 = 0.08 x Specular, tinted
    towards the base colour's hue, mixed with the base colour by Metallic (cspec0)."""
    lum = 0.3 * base[0] + 0.6 * base[1] + 0.1 * base[2]
    hue = base / lum if lum > 0 else np.ones(3)
    tint = float(tint)
    cspec0 = (specular * 0.08 * ((1.0 - tint) + hue * tint)) * (1 - metallic) + base * metallic
    weight = 1.0 - transmission * (1 - metallic)
    has = specular > 1e-5 or metallic > 1e-5
    return {
        "specular": weight if has else 0.0,
        "f0": np.clip(cspec0, 0.0, 1.0).tolist(),
        "ior": 2.0 / (1.0 - math.sqrt(max(0.08 * specular, 0.0))) - 1.0,
        "metallic": metallic,
    }


def principled_lobes(
    weight, base_color, metallic, roughness, transmission, alpha, ior, specular, tint,
    version, distribution,
):  # fmt: skip
    """The ``principled`` key of a Principled BSDF (docs/cycles.md) that makes up ``weight`` of
    a material: its lobes' weights (times weight x alpha), F0, the Fresnel's eta, roughness, and
    whether it is Multiscatter GGX; ``version`` 2 for Blender 4.0+, 1 for 3.x (``specular``
    is then the Specular input, else the Specular IOR Level; ``tint`` a colour, else a number).
    """
    base = np.clip(np.asarray(base_color, dtype=np.float64)[:3], 0.0, None)
    m = float(np.clip(metallic, 0.0, 1.0))
    t = float(np.clip(transmission, 0.0, 1.0))
    r = float(np.clip(roughness, 0.0, 1.0))
    if version >= 2:
        out = _v2_lobes(base, m, t, ior, float(specular), tint)
        multiscatter = distribution == "MULTI_GGX"
    else:
        out = _v1_lobes(base, m, t, max(float(specular), 0.0), tint)
        multiscatter = distribution == "MULTI_GGX" and r > 0.075  # 3.x: single below
    share = weight * float(np.clip(alpha, 0.0, 1.0))
    out["specular"] *= share
    out["metallic"] *= share
    out.update(version=2 if version >= 2 else 1, roughness=r, multiscatter=multiscatter)
    return out


# ---------------------------------------------------------------- lamps


def lamp_power(energy, exposure=0.0):
    """A lamp's power (W) from its Power and its Exposure (Blender 4.1+: power x 2^exposure)."""
    return float(energy) * 2.0 ** float(exposure)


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


def area_power_w(power, size, normalize=True, blender_version=(5, 0, 0)):
    """An area lamp's calibrated power: Blender 4.0+'s (3.x's times pi / 4, as 4.0 converts old
    files on load); per square metre of its (w, h) size when not normalized."""
    if not normalize:
        w, h = size
        power *= w * h
    if tuple(blender_version) < (4, 0, 0):
        power *= math.pi / 4
    return power


def sun_power_w(strength, distance):
    """The power of a point lamp at ``distance`` whose irradiance there is the sun's strength:
    E = P / (4 pi d^2), so P = strength * 4 pi d^2."""
    return strength * (4 * math.pi * distance**2)


def lamp_color(color, temperature_color=None):
    """The lamp's colour, times its blackbody colour where it uses a temperature (Blender 4.2+)."""
    out = np.array(color, dtype=np.float64)
    if temperature_color is not None:
        out = out * np.array(temperature_color, dtype=np.float64)
    return out


def area_size(shape, size, size_y, scale_x, scale_y):
    """An area lamp's (width, height) in the world: its object's scale times Size (SQUARE, DISK)
    or Size and Size Y (RECTANGLE, ELLIPSE); a disc or ellipse by its bounding rectangle."""
    if shape in ("RECTANGLE", "ELLIPSE"):
        return [size * scale_x, size_y * scale_y]
    return [size * scale_x, size * scale_y]


def scene_sphere(lo, hi):
    """(centre, radius) of the box lo..hi, radius at least 1; the origin and 1 for no box (no
    geometry). A sun is placed SUN_DISTANCE_RADII of these radii away."""
    if np.all(hi >= lo):
        return (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 1.0)
    return np.zeros(3), 1.0


def sun_position(center, direction, radius):
    """Where a sun shining along ``direction`` is put: far behind the scene's centre, against
    its direction."""
    return center - direction * SUN_DISTANCE_RADII * radius


# ---------------------------------------------------------------- camera and geometry


def render_size(resolution_x, resolution_y, percentage):
    """The rendered image's (width, height): Blender's resolution times its percentage, floored,
    at least one pixel."""
    width = max(1, resolution_x * percentage // 100)
    height = max(1, resolution_y * percentage // 100)
    return int(width), int(height)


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


def matrix4(m):
    """A 4 x 4 float64 array of a Blender matrix (or any 16 numbers, row by row)."""
    return np.array(m, dtype=np.float64).reshape(4, 4)


def unit(v, what):
    """v / |v|; an ExportError naming ``what`` for a zero vector (an object scaled to zero)."""
    n = float(np.linalg.norm(v))
    if not n > 0:
        raise ExportError(f"{what}: has a zero scale, so it has no direction")
    return v / n


def face_lists(corners, starts, totals):
    """Faces as lists of vertex indices, in Blender's order, without a loop over vertices."""
    if len(totals) == 0:
        return []
    k = int(totals[0])
    if np.all(totals == k) and np.array_equal(starts, np.arange(len(totals)) * k):
        return corners.reshape(-1, k).tolist()
    flat = corners.tolist()
    return [flat[s : s + t] for s, t in zip(starts.tolist(), totals.tolist(), strict=True)]


def to_world(co, matrix):
    """Object-space points (n, 3) -> world space by a 4 x 4 affine matrix."""
    return co @ matrix[:3, :3].T + matrix[:3, 3]
