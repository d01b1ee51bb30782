"""Light sources and their beams (section 3.1.3): point ("pontual"), spot and flap.

A point light lights every direction. A spot and a flap light only the points inside their beam;
the lights whose beam holds a point form that point's *effective light set* (the paper's CEFL).
Beams are computed only for the lights that have one, so a scene without spots or flaps does no
cone or prism test at all.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
            return spot_edge(rel, self.direction, self.cos_half, self.blend)
        # Flap: the prism of cross-section size along (right, up), extending along direction.
        z = rel @ self.direction
        x = rel @ self.right
        y = rel @ self.up
        half = self.size / 2
        inside = (z > 0) & (np.abs(x) <= half[0]) & (np.abs(y) <= half[1])
        return inside.astype(np.float64)


def smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def spot_edge(rel: np.ndarray, axis: np.ndarray, cos_half: float, blend: float) -> np.ndarray:
    """Blender's spot cone: 1 inside, 0 outside, softened over the fraction ``blend``.

    Cycles (intern/cycles/kernel/light/spot.h, ``spot_attenuation``) evaluates
    ``smoothstep(0, 1, (cos(theta) - cos_half) / ((1 - cos_half) * blend))``; blend 0 is a hard
    edge. Points at the apex (rel = 0) are outside: they have no direction from the light.
    """
    dist = np.linalg.norm(rel, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos_theta = np.where(dist > 0, (rel @ axis) / np.where(dist > 0, dist, 1), -1.0)
    if blend <= 0:
        return (cos_theta > cos_half).astype(np.float64)
    width = (1 - cos_half) * blend
    return smoothstep((cos_theta - cos_half) / width)
