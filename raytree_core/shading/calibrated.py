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

from dataclasses import replace

import numpy as np

from . import principled
from .emission import add_emission
from .lights import toward_lights
from .model import Branches
from .paper import light_through
from .principled import fresnel_dielectric
from .textures import base_color

__all__ = ["CalibratedModel", "fresnel_dielectric", "local_radiance", "radiant_intensity"]

FOUR_PI = 4.0 * np.pi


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


# An elliptical lamp's cell is weighed by the share of it inside the ellipse, measured on this
# many sub-points a side, and put at their centroid.
ELLIPSE_SUB = 8


def _cells(k, ellipse):
    """(x, y, share) of the k x k cells of the unit square centred at 0 (the lamp's width and
    height 1): cell centres and equal shares; for an ellipse, the centroid of each cell's part
    inside it, and that part's share of the whole ellipse's (cells outside dropped)."""
    c = (np.arange(k) + 0.5) / k - 0.5
    if not ellipse:
        x, y = np.meshgrid(c, c, indexing="ij")
        return x.ravel(), y.ravel(), np.full(k * k, 1.0 / (k * k))
    sub = ((np.arange(ELLIPSE_SUB) + 0.5) / ELLIPSE_SUB - 0.5) / k
    px = (c[:, None] + sub[None, :]).ravel()  # k * ELLIPSE_SUB sub-points a side
    X, Y = np.meshgrid(px, px, indexing="ij")
    inside = ((2 * X) ** 2 + (2 * Y) ** 2 <= 1.0).reshape(k, ELLIPSE_SUB, k, ELLIPSE_SUB)
    n = inside.sum(axis=(1, 3)).astype(np.float64)
    Xs = X.reshape(k, ELLIPSE_SUB, k, ELLIPSE_SUB)
    Ys = Y.reshape(k, ELLIPSE_SUB, k, ELLIPSE_SUB)
    keep = n > 0
    with np.errstate(invalid="ignore"):
        x = (Xs * inside).sum(axis=(1, 3)) / n
        y = (Ys * inside).sum(axis=(1, 3)) / n
    return x[keep], y[keep], n[keep] / n.sum()


def area_samples(light):
    """Blender's area lamp as ``light.samples``^2 flaps: a deterministic k x k grid of cells
    over its rectangle (an ellipse: ``_cells``), each cell a flap of the lamp's power times its
    share of the area, so that the sum over the cells of radiance P / (pi A) x cos at both ends
    / r^2 x cell area converges to the lamp's exact irradiance (soft shadows, near field) as k
    grows. k = 1: the lamp itself, unchanged."""
    k = int(getattr(light, "samples", 1))
    if light.kind != "flap" or k <= 1:
        return [light]
    x, y, share = _cells(k, getattr(light, "shape", "rectangle") == "ellipse")
    points = (
        light.position
        + (x * light.size[0])[:, None] * light.right
        + (y * light.size[1])[:, None] * light.up
    )
    return [
        replace(light, position=p, power=light.power * w, samples=1)
        for p, w in zip(points, share, strict=True)
    ]


def _expanded_lights(scene):
    """The lights the calibrated model traces, and the index of the scene light of each."""
    lights, parent = [], []
    for li, light in enumerate(scene.lights):
        cells = area_samples(light)
        lights += cells
        parent += [li] * len(cells)
    return lights, parent


def local_radiance(scene, hits, stats, search, monitor=None, lobes=None):
    """Direct light reflected by the diffuse part of each hit (and, with ``lobes``, by the
    Principled BSDF's specular lobes, principled.py), and the lights that reached it;
    ``monitor`` is ticked once per light (as in paper.local_colour)."""
    m = scene.materials
    mat = hits.material
    albedo = base_color(scene, hits, m.albedo)  # m.albedo[mat], times its texture's texel
    reach = np.any(albedo > 0, axis=1)
    if lobes is not None:
        mu = np.einsum("ij,ij->i", hits.normal, hits.view)
        albedo = albedo * principled.diffuse_layer(lobes, mat, mu)[:, None]
        reach |= lobes.rows(mat)
    C = add_emission(albedo * scene.ambient, scene, mat)
    lit_bits = np.zeros(len(mat), dtype=np.int64)
    shadow_t = m.transparent[scene.polygons.material]
    P = hits.point
    lights, parent = _expanded_lights(scene)
    for li, light, L, dist, n_dot_l in toward_lights(scene, hits, monitor, lights):
        idx = np.nonzero((n_dot_l > 0) & (dist > 0) & reach)[0]
        if len(idx) == 0:
            continue
        intensity = radiant_intensity(light, P[idx])
        keep = np.any(intensity > 0, axis=1)
        idx, intensity = idx[keep], intensity[keep]
        if len(idx) == 0:
            continue
        S = light_through(hits, idx, L, dist, search, shadow_t, stats)
        lit_bits[idx] |= np.where(S > 0, 1 << min(parent[li], 62), 0)
        # E = I cos(theta) / r^2 (inverse square), L_o = albedo / pi * E
        E = intensity * (S * n_dot_l[idx] / (dist[idx] * dist[idx]))[:, None]
        if lobes is None:
            C[idx] += albedo[idx] / np.pi * E
            continue
        spec, diffuse = principled.reflected(
            lobes, mat[idx], hits.normal[idx], hits.view[idx], L[idx], n_dot_l[idx]
        )
        C[idx] += (albedo[idx] * diffuse[:, None]) / np.pi * E
        C[idx] += spec * intensity * (S / (dist[idx] * dist[idx]))[:, None]
    return C, lit_bits


class CalibratedModel:
    """The calibrated model for the ray tree (shading/model.py): Cycles' units locally, the
    BSDF weights of the module's docstring for the children, no 1/D."""

    def __init__(self, scene):
        self.scene = scene
        m = scene.materials
        used = scene.polygons.material
        # The Principled BSDF's lobes (principled.py), tables built once per material.
        self.lobes = principled.build(m)
        kinds = np.unique(used)
        glossy = self.lobes is not None and bool(
            np.any(principled.mirror_weight(self.lobes, kinds, np.ones(len(kinds))) > 0)
        )
        self.branches = bool(
            np.any(m.mirror[used] > 0)
            or np.any(m.glass[used] > 0)
            or np.any(m.transparent[used] > 0)
            or glossy
        )
        # A child ray that hits nothing sees the background: its weight times it, added to the
        # parent at once (the child leaves the batch).
        self.sees_background = bool(np.any(scene.background > 0))

    def local(self, hits, stats, search, monitor=None):
        return local_radiance(self.scene, hits, stats, search, monitor, self.lobes)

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
        if self.lobes is not None:  # the Principled BSDF's reflection (principled.mirror_weight)
            mu = np.clip(cos_i, 0.0, 1.0)
            w_reflect = w_reflect + principled.mirror_weight(self.lobes, mat, mu)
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
