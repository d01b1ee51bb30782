"""Colour at a hit point (section 3.1.3): Phong over the effective light set, with shadows.

The paper's ("paper") model, in the form of Rogers (1985) that it cites, for the local colour:

    C = ka * Ia * color + sum over lights l of  S_l * I_l * (kd * color * (N.L) + ks * (R.V)^n)

with N the normal facing the incoming ray, L the unit vector to the light, R the mirror of L
about N, V the unit vector back along the incoming ray, I_l the light's colour in its beam (no
fall-off with distance), and S_l the product of the kt of every polygon the segment to the light
crosses. A light behind the surface (N.L <= 0) adds nothing, its highlight included: it cannot
reach the side being seen.

The ks*S and kt*T terms come from the ray tree (algorithms/raytree.py), which this model tells
how to weigh them (``PaperModel``): every hit spawns a reflected ray (left child) where its
material has ks > 0 and a transmitted ray (right child) where it has kt > 0; a child ray that
hits nothing adds nothing. Then, children before parents,

    C_A = C_A + ks_A * C_B / D_AB + kt_A * C_C / D_AC

where D is the distance between the two hit points. As D goes to 0 (touching polygons, a
concave corner) 1/D blows up, so the distance used is ``max(D, min_distance)`` with the scene's
``min_distance``, by default 1 scene unit: the division then attenuates and never amplifies
(for D < 1 the paper's formula would make a polygon touching a mirror glow brighter than the
light it receives; the paper's scenes, in screen-sized units, had D >> 1). Every ratio stays
below ks / min_distance, so the output is bounded; for D >= min_distance the paper's formula
holds exactly.

Transmission (Snell's law): a ray that meets the side of a polygon its normal points to (the
right-handed vertex order) enters the material, eta = 1 / ior; from the other side it leaves,
eta = ior. Under total internal reflection there is no transmitted child (nothing bends out;
the reflected child, if ks > 0, is there as always) and ``total_internal_reflections`` counts it.
"""

from __future__ import annotations

import numpy as np

from ..geometry.rays import Rays
from .emission import add_emission
from .lights import toward_lights
from .model import Branches
from .textures import base_color

# What one child adds is saturated here: with a tiny min_distance, a deep tree of nearly
# touching mirrors multiplies the colour by ks / D at every level and would overflow float64
# (and numpy would warn). Any colour this large is far beyond float32's range (3.4e38), so the
# pixel is counted as non-finite either way; the ceiling keeps every sum of the tree (at most
# two children and the local colour per node) and Algorithm B's blends finite.
COLOUR_CEILING = 1e300


def phong(color, kd, ks, shininess, n_dot_l, r_dot_v, light):
    """The paper's diffuse and specular terms for one light (ambient is added once, apart)."""
    diffuse = kd[:, None] * color * n_dot_l[:, None]
    specular = ks[:, None] * (np.maximum(0.0, r_dot_v) ** shininess)[:, None]
    return light * (diffuse + specular)


def light_through(hits, idx, L, dist, search, transmissivity, stats):
    """The shadow rays: the share of a light that reaches the hit points ``idx`` along the unit
    directions ``L`` over the distances ``dist``, the product of the transmissivity of every
    polygon the segment crosses (0 behind an opaque one). A ray leaving a polygon never meets
    that polygon again: it is skipped by index, not by an offset along the ray."""
    shadow_rays = Rays.make(
        hits.point[idx],
        L[idx],
        tmax=dist[idx],
        origin_error=hits.point_error[idx],
        skip=hits.poly[idx],
    )
    stats.rays["shadow"] += len(idx)
    return search.transmittance(shadow_rays, transmissivity, stats.culling)


def local_colour(scene, hits, stats, search, monitor=None):
    """Local colour of each hit and, per light, whether the light reached it (for adaptive B).

    ``hits`` has point, normal (facing the incoming ray), view (unit, towards the ray's origin),
    poly, material and point_error. Shadow rays are cast only toward lights whose beam holds the
    point and which face it, and only where the light can add something (kd or ks > 0).
    ``monitor`` (stats.Monitor) is ticked once per light: a scene of many lights is a long loop,
    which must still report progress and hear a cancel.
    """
    m = scene.materials
    mat = hits.material
    color = base_color(scene, hits, m.color)  # m.color[mat], times its texture's texel
    ka, kd, ks, shin = m.ka[mat], m.kd[mat], m.ks[mat], m.shininess[mat]
    C = add_emission(ka[:, None] * scene.ambient * color, scene, mat)
    lit_bits = np.zeros(len(mat), dtype=np.int64)
    kt_poly = m.kt[scene.polygons.material]
    P, N, V = hits.point, hits.normal, hits.view
    for li, light, L, dist, n_dot_l in toward_lights(scene, hits, monitor):
        reach = (n_dot_l > 0) & (dist > 0) & ((kd > 0) | (ks > 0))
        idx = np.nonzero(reach)[0]
        if light.has_beam and len(idx):
            beam = light.beam(P[idx])
            inside = beam > 0
            idx, beam = idx[inside], beam[inside]
        else:
            beam = np.ones(len(idx))
        if len(idx) == 0:
            continue
        S = light_through(hits, idx, L, dist, search, kt_poly, stats)
        lit_bits[idx] |= np.where(S > 0, 1 << min(li, 62), 0)
        nl = n_dot_l[idx]
        R = 2 * nl[:, None] * N[idx] - L[idx]
        rv = np.einsum("ij,ij->i", R, V[idx])
        light_in = (S * beam)[:, None] * light.radiance
        C[idx] += phong(color[idx], kd[idx], ks[idx], shin[idx], nl, rv, light_in)
    return C, lit_bits


class PaperModel:
    """The paper's model for the ray tree (shading/model.py): Phong locally, ks / D and kt / D
    for the children (the module's docstring)."""

    sees_background = False  # a child ray that hits nothing adds nothing

    def __init__(self, scene):
        self.scene = scene
        self.branches = scene.uses_reflection or scene.uses_transmission

    def local(self, hits, stats, search, monitor=None):
        return local_colour(self.scene, hits, stats, search, monitor)

    def children(self, hits, direction) -> Branches:
        """Reflected where ks > 0, weight ks; transmitted where kt > 0, weight kt, with eta
        1 / ior entering (the side the normal points to) and ior leaving."""
        m = self.scene.materials
        ks, kt, ior = m.ks[hits.material], m.kt[hits.material], m.ior[hits.material]
        r_idx = np.nonzero(ks > 0)[0]
        t_idx = np.nonzero(kt > 0)[0]
        entering = np.einsum("ij,ij->i", direction[t_idx], hits.geometric[t_idx]) < 0
        eta = np.where(entering, 1.0 / ior[t_idx], ior[t_idx])
        return Branches(r_idx, ks[r_idx], t_idx, eta, kt[t_idx])

    def contribution(self, weight, distance, colour):
        """ks * C / D or kt * C / D, with D = max(D, min_distance), at most COLOUR_CEILING.
        weight / D is finite (the loader keeps min_distance >= 1e-300), so the product of two
        finite non-negative numbers can overflow to inf but never become NaN."""
        D = np.maximum(distance, self.scene.min_distance)
        with np.errstate(over="ignore"):
            add = (weight / D)[:, None] * colour
        return np.minimum(add, COLOUR_CEILING)

    def background(self, weight):
        return np.zeros((len(weight), 3))  # (never asked: sees_background is False)
