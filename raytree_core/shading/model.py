"""What a shading model is: the one interface through which the ray tree (algorithms/raytree.py)
asks for colour, so that the tree is grown and combined once whatever the model.

The tree hands a model the hits of one level (``Hits``) and asks, in this order:

* ``local(hits, stats, search, monitor)``: the local colour of each hit and, per hit, a bit
  per light that reached it (adaptive B compares them); ``monitor.tick(...)`` (algorithms/
  stats.Monitor) once per light, so that many lights still report progress and hear a cancel;
* ``branches``: whether any material of the scene can spawn a child at all (if not, the tree
  stops at its roots);
* ``children(hits, direction)``: which hits spawn a reflected and which a transmitted child,
  the Snell ratio eta = n_i / n_t of each transmitted one, and each child's weight (``Branches``);
* ``contribution(weight, distance, colour)``: what a child that hit something adds to its
  parent's colour (the tree accumulates it, children before parents);
* ``sees_background`` and ``background(weight)``: whether a child that hits nothing adds
  something to its parent (at once, as it leaves the batch), and what.

The tree reflects and refracts about ``hits.normal`` (the polygon's normal, facing the ray).

A model is built for one scene (``shading_model(scene)``, shading/table.py) once per render
(and once per worker process). The paper's model is in paper.py, the calibrated one (Cycles'
units) in calibrated.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass
class Hits:
    """The hit points of one level of the ray tree."""

    point: np.ndarray
    normal: np.ndarray  # facing the incoming ray
    geometric: np.ndarray  # the polygon's own normal
    view: np.ndarray  # unit, towards the ray's origin
    poly: np.ndarray
    material: np.ndarray
    point_error: np.ndarray  # bound of the hit point's rounding (culling.plane_distance)


@dataclass
class Branches:
    """The children a level of hits spawns: indices into the hits, with their weights."""

    reflect: np.ndarray  # hits with a reflected child
    reflect_weight: np.ndarray  # (per model: one number or an RGB triple per child)
    transmit: np.ndarray  # hits with a transmitted child (unless totally reflected)
    eta: np.ndarray  # n_i / n_t of each transmitted child (1: straight on)
    transmit_weight: np.ndarray


class ShadingModel(Protocol):
    """The interface of the module's docstring (paper.PaperModel, calibrated.CalibratedModel)."""

    branches: bool
    sees_background: bool

    def local(self, hits: Hits, stats, search, monitor=None) -> tuple[np.ndarray, np.ndarray]: ...

    def children(self, hits: Hits, direction: np.ndarray) -> Branches: ...

    def contribution(
        self, weight: np.ndarray, distance: np.ndarray, colour: np.ndarray
    ) -> np.ndarray: ...

    def background(self, weight: np.ndarray) -> np.ndarray: ...
