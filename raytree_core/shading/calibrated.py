"""The calibrated shading (``"shading": "calibrated"``): the paper's ray tree with Cycles' units.

The paper's model (paper.py) is kept for what it is; this one exists so that a
comparison with Cycles measures the algorithm and not the unit conventions. Each formula below
names the Cycles source (blender/blender, intern/cycles/...) it follows; docs/cycles.md has them
all together.

Lights, at a hit point P with normal N, unit vector L to the lamp at distance r:

* point of power P_w (RGB watts: colour x Power): radiant intensity I = P_w / (4 pi) W/sr.
  Cycles sets ``eval_fac = 1 / (4 pi)`` (scene/light.cpp, ``M_1_PI_F * 0.25f``, with
  ``invarea = 1`` for radius 0) and, for radius 0, "uses intensity instead of radiance":
  ``eval_fac /= sqr(t)`` (kernel/light/spot.h; point.h's pdf ``light_pdf_area_to_solid_angle``
  does the same), so the irradiance is E = I cos(theta) / r^2, inverse-square fall-off.
* spot: the same I times ``smoothstepf((cos(alpha) - cos_half_spot_angle) * spot_smooth)``
  (kernel/light/spot.h, ``spot_light_attenuation``; spot_smooth = 1 / ((1 - cos_half) * blend),
  scene/light.cpp), with alpha the angle from the spot's axis; not renormalised to the cone.
  Cycles before 4.0 (kernel/light/light.h ``spot_light_attenuation``) also multiplied by
  ``dot(dir, N) = cos(alpha)``: the lamp's ``axis_cosine`` key (the add-on sets it for 3.x).
* flap (Blender's area lamp, a documented mapping): the far field of a rectangle of radiance
  P_w / (pi A) (Blender 4.0+; kernel/light/area.h, scene/light.cpp ``eval_fac = M_1_PI_F *
  invarea``), i.e. a point source at its centre with I(omega) = P_w / pi * max(0, cos(theta_e)),
  theta_e the angle between the lamp's direction and the direction to P. The paper's prism
  beam is not used: an area lamp lights its whole front half-space. Exact only far from the
  lamp (distance >> size); soft shadows are not modelled (the shadow ray goes to the centre).

Surfaces (two-sided: N faces the incoming ray, as Cycles flips its shading normal):

* Lambertian diffuse: f = albedo / pi (closure/bsdf_diffuse.h: ``*eval = M_1_PI_F * cosNO``),
  so L_o = albedo / pi * sum of E_l, each E_l times the shadow transmittance.
* perfect mirror with reflectance ``mirror`` (RGB): the Glossy BSDF at roughness 0 is a sharp
  reflection of weight colour (closure/bsdf_microfacet.h, roughness 0 is treated as singular).
* glass with tint ``glass``: reflected weight F, refracted weight 1 - F, both times the tint,
  F the exact dielectric Fresnel term (util/math / closure/bsdf_util.h
  ``fresnel_dielectric_cos``); total internal reflection gives F = 1. Radiance is not scaled by
  eta^2 on refraction (Cycles does not for camera paths). Glass blocks shadow rays, as in Cycles.
* Transparent BSDF of weight ``transparent``: the ray goes straight on with that weight, and
  shadow rays pass with that transmissivity (Cycles' transparent shadows).
* uniform world radiance ``ambient``: adds albedo * ambient, unoccluded (Cycles' world light
  with zero diffuse bounces would be occluded; the reference scenes use a black world). A
  child ray that hits nothing sees ``background``.

The ray tree (algorithms/raytree.py, the same as the paper's) is combined as
C_A = C_A + w_B * C_B + w_C * C_C, the children's weights above (``CalibratedModel``): no 1/D
(radiance does not fall off along a ray).
"""

from __future__ import annotations

import numpy as np

from .emission import add_emission
from .lights import toward_lights
from .model import Branches
from .paper import light_through
from .textures import base_color

FOUR_PI = 4.0 * np.pi


def fresnel_dielectric(cos_i: np.ndarray, eta_ratio: np.ndarray) -> np.ndarray:
    """Unpolarised Fresnel reflectance of a dielectric interface.

    Cycles' ``fresnel_dielectric_cos(cosi, eta)`` (kernel/closure/bsdf_util.h), with
    ``eta_ratio`` = n_transmitted / n_incident (the ior when entering, 1/ior when leaving):
    g^2 = eta^2 - 1 + c^2; F = 1/2 ((g - c)/(g + c))^2 (1 + ((c(g + c) - 1)/(c(g - c) + 1))^2),
    and F = 1 where g^2 <= 0 (total internal reflection).
    """
    c = np.abs(cos_i)
    g2 = eta_ratio * eta_ratio - 1.0 + c * c
    tir = g2 <= 0
    g = np.sqrt(np.where(tir, 1.0, g2))
    with np.errstate(divide="ignore", invalid="ignore"):
        A = (g - c) / (g + c)
        B = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
        F = 0.5 * A * A * (1.0 + B * B)
    return np.where(tir, 1.0, np.clip(np.nan_to_num(F, nan=1.0), 0.0, 1.0))


def radiant_intensity(light, points: np.ndarray) -> np.ndarray:
    """(N, 3) radiant intensity (W/sr) of ``light`` towards each point (see the module doc)."""
    power = light.power if light.power is not None else np.ones(3)
    n = len(points)
    if light.kind == "point":
        return np.broadcast_to(power / FOUR_PI, (n, 3))
    if light.kind == "spot":
        edge = light.beam(points)  # lights.spot_edge: Cycles' smoothstep edge
        if light.axis_cosine:  # Cycles < 4.0: times dot(axis, direction to the point)
            rel = points - light.position
            dist = np.linalg.norm(rel, axis=1)
            cos_a = np.divide(rel @ light.direction, dist, out=np.zeros(n), where=dist > 0)
            edge = edge * np.maximum(cos_a, 0.0)
        return edge[:, None] * (power / FOUR_PI)
    # flap: far field of Blender's area lamp, I = P / pi * cos(theta_e) in front of it
    rel = points - light.position
    dist = np.linalg.norm(rel, axis=1)
    cos_e = np.divide(rel @ light.direction, dist, out=np.zeros(n), where=dist > 0)
    return np.maximum(cos_e, 0.0)[:, None] * (power / np.pi)


def local_radiance(scene, hits, stats, search, monitor=None):
    """Direct light reflected by the diffuse part of each hit, and the lights that reached it;
    ``monitor`` is ticked once per light (as in paper.local_colour)."""
    m = scene.materials
    mat = hits.material
    albedo = base_color(scene, hits, m.albedo)  # m.albedo[mat], times its texture's texel
    C = add_emission(albedo * scene.ambient, scene, mat)
    lit_bits = np.zeros(len(mat), dtype=np.int64)
    shadow_t = m.transparent[scene.polygons.material]
    P = hits.point
    diffuse = np.any(albedo > 0, axis=1)
    for li, light, L, dist, n_dot_l in toward_lights(scene, hits, monitor):
        idx = np.nonzero((n_dot_l > 0) & (dist > 0) & diffuse)[0]
        if len(idx) == 0:
            continue
        intensity = radiant_intensity(light, P[idx])
        keep = np.any(intensity > 0, axis=1)
        idx, intensity = idx[keep], intensity[keep]
        if len(idx) == 0:
            continue
        S = light_through(hits, idx, L, dist, search, shadow_t, stats)
        lit_bits[idx] |= np.where(S > 0, 1 << min(li, 62), 0)
        # E = I cos(theta) / r^2 (inverse square), L_o = albedo / pi * E
        E = intensity * (S * n_dot_l[idx] / (dist[idx] * dist[idx]))[:, None]
        C[idx] += albedo[idx] / np.pi * E
    return C, lit_bits


class CalibratedModel:
    """The calibrated model for the ray tree (shading/model.py): Cycles' units locally, the
    BSDF weights of the module's docstring for the children, no 1/D."""

    def __init__(self, scene):
        self.scene = scene
        m = scene.materials
        used = scene.polygons.material
        self.branches = bool(
            np.any(m.mirror[used] > 0)
            or np.any(m.glass[used] > 0)
            or np.any(m.transparent[used] > 0)
        )
        # A child ray that hits nothing sees the background: its weight times it, added to the
        # parent at once (the child leaves the batch).
        self.sees_background = bool(np.any(scene.background > 0))

    def local(self, hits, stats, search, monitor=None):
        return local_radiance(self.scene, hits, stats, search, monitor)

    def children(self, hits, direction) -> Branches:
        """Reflected and transmitted children with their RGB weights: the mirror, and the glass
        split by Fresnel (F reflected, 1 - F transmitted); the Transparent BSDF goes straight
        on. Under total internal reflection (the tree drops that transmitted child) F = 1
        already: all the glass weight went to the reflection."""
        m = self.scene.materials
        mat = hits.material
        mirror, glass, transparent = m.mirror[mat], m.glass[mat], m.transparent[mat]
        d = direction
        has_glass = np.any(glass > 0, axis=1)
        # Fresnel at every glass hit: eta_ratio = n_t / n_i (ior entering, 1 / ior leaving).
        entering = np.einsum("ij,ij->i", d, hits.geometric) < 0
        ior = m.ior[mat]
        eta_ratio = np.where(entering, ior, 1.0 / ior)
        cos_i = -np.einsum("ij,ij->i", d, hits.normal)
        F = np.where(has_glass, fresnel_dielectric(cos_i, eta_ratio), 0.0)
        w_reflect = mirror + F[:, None] * glass
        w_transmit = (1.0 - F)[:, None] * glass + transparent[:, None]
        r_idx = np.nonzero(np.any(w_reflect > 0, axis=1))[0]
        t_idx = np.nonzero(np.any(w_transmit > 0, axis=1))[0]
        # Glass bends the ray (Snell, eta = n_i / n_t); a Transparent BSDF lets it go straight.
        eta = np.where(has_glass[t_idx], 1.0 / eta_ratio[t_idx], 1.0)
        return Branches(r_idx, w_reflect[r_idx], t_idx, eta, w_transmit[t_idx])

    def contribution(self, weight, distance, colour):
        """w * C: radiance does not fall off along a ray (``distance`` is not used)."""
        return weight * colour

    def background(self, weight):
        return weight * self.scene.background
