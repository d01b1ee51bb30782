"""Light sources and their beams (section 3.1.3): point ("pontual"), spot and flap.

A point light lights every direction. A spot and a flap light only the points inside their beam;
the lights whose beam holds a point form that point's *effective light set* (the paper's CEFL).
Beams are computed only for the lights that have one, so a scene without spots or flaps does no
cone or prism test at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.normals import light_cosine


@dataclass
class Light:
    kind: str  # "point", "spot" or "flap"
    position: np.ndarray
    radiance: np.ndarray  # colour times intensity
    direction: np.ndarray | None = None
    angle_deg: float = 0.0
    blend: float = 0.0
    up: np.ndarray | None = None
    right: np.ndarray | None = None
    size: np.ndarray | None = None
    # For the calibrated shading (calibrated.py) only: the lamp's power as RGB watts (colour
    # times Blender's Power) and whether the spot's edge is also multiplied by the cosine of the
    # angle from its axis (Cycles before 4.0). The paper's model ignores both.
    power: np.ndarray | None = None
    axis_cosine: bool = False
    # Calibrated only: a flap traced as samples x samples cells, its shape "rectangle" or
    # "ellipse" (calibrated.area_samples).
    samples: int = 1
    shape: str = "rectangle"

    @classmethod
    def point(cls, position, radiance):
        return cls("point", np.asarray(position, float), np.asarray(radiance, float))

    @classmethod
    def spot(cls, position, radiance, direction, angle_deg, blend):
        return cls(
            "spot",
            np.asarray(position, float),
            np.asarray(radiance, float),
            np.asarray(direction, float),
            float(angle_deg),
            float(blend),
        )

    @classmethod
    def flap(cls, position, radiance, direction, up, size):
        d = np.asarray(direction, float)
        right = np.cross(d, np.asarray(up, float))
        right /= np.linalg.norm(right)
        true_up = np.cross(right, d)  # up made exactly orthogonal to the direction
        return cls(
            "flap",
            np.asarray(position, float),
            np.asarray(radiance, float),
            d,
            up=true_up,
            right=right,
            size=np.asarray(size, float),
        )

    @property
    def has_beam(self) -> bool:
        return self.kind != "point"

    @property
    def cos_half(self) -> float:
        return float(np.cos(np.radians(self.angle_deg) / 2))

    def beam(self, points: np.ndarray) -> np.ndarray:
        """How much of the light reaches each point through its beam, in [0, 1]."""
        if self.kind == "point":
            return np.ones(len(points))
        rel = points - self.position
        if self.kind == "spot":
            half = np.radians(self.angle_deg) / 2
            return spot_edge(rel, self.direction, self.cos_half, self.blend, half_angle=half)
        # Flap: the prism of cross-section size along (right, up), extending along direction.
        z = rel @ self.direction
        x = rel @ self.right
        y = rel @ self.up
        half = self.size / 2
        inside = (z > 0) & (np.abs(x) <= half[0]) & (np.abs(y) <= half[1])
        # A flap of zero width has no cross-section: it lights nothing (the closed test above
        # would light the points that happen to round onto its axis, a speckle).
        inside &= bool((half > 0).all())
        return inside.astype(np.float64)


def _spot_edge_angles(rel, axis, half, blend):
    """spot_edge from angles (see there); identical to the cosine form in exact arithmetic."""
    along = rel @ axis
    across = np.linalg.norm(np.cross(rel, axis), axis=-1)
    theta = np.arctan2(across, along)
    apex = (along == 0) & (across == 0)
    omc_t = 2 * np.sin(theta / 2) ** 2  # 1 - cos(theta), without cancellation
    omc_h = 2 * np.sin(half / 2) ** 2
    width = omc_h * blend
    if width > 0:
        out = smoothstep((omc_h - omc_t) / width)
    else:  # blend 0, or a cone so narrow that its width underflows: a hard edge
        out = (theta < half).astype(np.float64)
    return np.where(apex, 0.0, out)


def smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def spot_edge(
    rel: np.ndarray, axis: np.ndarray, cos_half: float, blend: float, half_angle=None
) -> np.ndarray:
    """Blender's spot cone: 1 inside, 0 outside, softened over the fraction ``blend``.

    Cycles (intern/cycles/kernel/light/spot.h, ``spot_attenuation``) evaluates
    ``smoothstep(0, 1, (cos(theta) - cos_half) / ((1 - cos_half) * blend))``; blend 0 is a hard
    edge. Points at the apex (rel = 0) are outside: they have no direction from the light.

    With ``half_angle`` (radians) the same function is evaluated in a form that stays accurate
    for narrow cones: cos(x) rounds to 1 for x below about 1e-8 rad, so the cosine form lights
    nothing (not even the axis) and its blend divides 0 by 0. Here theta comes from atan2 of
    the sine and cosine parts and 1 - cos(x) is taken as 2 sin^2(x / 2).
    """
    if half_angle is not None:
        return _spot_edge_angles(rel, axis, float(half_angle), blend)
    dist = np.linalg.norm(rel, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_theta = np.where(dist > 0, (rel @ axis) / np.where(dist > 0, dist, 1), -1.0)
    if blend <= 0:
        return (cos_theta > cos_half).astype(np.float64)
    width = (1 - cos_half) * blend
    return smoothstep((cos_theta - cos_half) / width)


def toward_lights(scene, hits, monitor=None, lights=None):
    """For each light of the scene, in order: (index, light, unit vectors L from the hit points
    to it, distances, and the cosine N.L with the shading normal, geometry/normals.py), the
    quantities every shading model starts from. ``monitor`` is ticked once per light, so that a
    scene of thousands of lights still reports progress and hears a cancel. ``lights``: these
    instead of the scene's (the calibrated model's area-lamp cells)."""
    lights = scene.lights if lights is None else lights
    for li, light in enumerate(lights):
        if monitor is not None:
            monitor.tick(li, len(lights), "light")
        to_light = light.position - hits.point
        dist = np.linalg.norm(to_light, axis=1)
        L = np.divide(to_light, dist[:, None], out=np.zeros_like(to_light), where=dist[:, None] > 0)
        yield li, light, L, dist, light_cosine(scene, hits, L)
