"""Rays as a structure of arrays, and the directions of reflected and transmitted rays.

A batch of N rays is a handful of arrays of length N; rays that finish leave the batch by
compaction (``Rays.take``), never by a Python loop over rays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EPS = np.finfo(np.float64).eps


@dataclass
class Rays:
    origin: np.ndarray  # (N, 3)
    direction: np.ndarray  # (N, 3), unit length
    tmax: np.ndarray  # (N,) the ray is the segment t in (tmin, tmax); inf for open rays
    origin_error: np.ndarray  # (N,) bound on how far the computed origin is from the true one
    skip: np.ndarray  # (N,) polygon the ray leaves (never its own hit), -1 for none

    def __len__(self) -> int:
        return len(self.origin)

    @classmethod
    def make(cls, origin, direction, tmax=None, origin_error=None, skip=None) -> Rays:
        n = len(direction)
        origin = np.broadcast_to(np.asarray(origin, dtype=np.float64), (n, 3))
        return cls(
            origin=np.ascontiguousarray(origin),
            direction=np.ascontiguousarray(direction, dtype=np.float64),
            tmax=np.full(n, np.inf) if tmax is None else np.asarray(tmax, dtype=np.float64),
            origin_error=np.zeros(n) if origin_error is None else np.asarray(origin_error),
            skip=np.full(n, -1, dtype=np.int64) if skip is None else np.asarray(skip),
        )

    def take(self, idx) -> Rays:
        return Rays(
            self.origin[idx],
            self.direction[idx],
            self.tmax[idx],
            self.origin_error[idx],
            self.skip[idx],
        )


def basis(d: np.ndarray):
    """Two unit vectors (u, w) that complete a unit direction d to an orthonormal basis.

    Branchless construction of Duff et al., "Building an Orthonormal Basis, Revisited" (JCGT
    2017): no division by a small number for any d, so containment in ray space (culling.py)
    stays accurate for every direction.
    """
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    sign = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (sign + z)
    b = x * y * a
    u = np.stack([1 + sign * x * x * a, sign * b, -sign * x], axis=-1)
    w = np.stack([b, sign + y * y * a, -y], axis=-1)
    return u, w


def reflect(d: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Mirror direction of d about the normal n (either side)."""
    r = d - 2 * np.einsum("ij,ij->i", d, n)[:, None] * n
    return r / np.linalg.norm(r, axis=1, keepdims=True)


def refract(d: np.ndarray, n: np.ndarray, eta: np.ndarray):
    """Snell's law: direction of the transmitted ray, and a mask of total internal reflection.

    ``n`` faces the incoming ray (d . n <= 0) and ``eta`` is n_incident / n_transmitted. Where
    sin^2(theta_t) >= 1 there is no transmitted ray (total internal reflection): those rows of
    the returned direction are zero and the mask is True; no square root of a negative number
    is taken, so no NaN appears.
    """
    cos_i = np.clip(-np.einsum("ij,ij->i", d, n), 0.0, 1.0)
    # cos^2(theta_t) = 1 - eta^2 (1 - cos_i^2), written as (1 - eta^2) + eta^2 cos_i^2: the
    # plain form rounds 1 - cos_i^2 to 1 at grazing incidence (cos_i < 1e-8) and so flagged
    # total internal reflection for eta = 1 (docs/stability.md); this one gives cos_t = cos_i.
    cos2_t = (1.0 - eta * eta) + eta * eta * (cos_i * cos_i)
    tir = cos2_t <= 0.0
    cos_t = np.sqrt(np.maximum(0.0, cos2_t))
    t = eta[:, None] * d + (eta * cos_i - cos_t)[:, None] * n
    t[tir] = 0.0
    norm = np.linalg.norm(t, axis=1, keepdims=True)
    t = np.divide(t, norm, out=np.zeros_like(t), where=norm > 0)
    return t, tir
