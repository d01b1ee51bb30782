"""RayTree's renderer: the algorithms of da Cunha and Freitas (1987) in numpy.

This package never imports bpy: a scene crosses into it only as the scene contract (a JSON file
or a dict, docs/scene-format.md), so every scene renders and tests without Blender.
"""

from .algorithms.render import ALGORITHMS, RenderResult, render
from .errors import RenderCancelled, ResourceError, SceneError, WorkerError
from .geometry.scene import Scene, load_scene

__version__ = "0.1.0"
__all__ = [
    "ALGORITHMS",
    "RenderCancelled",
    "RenderResult",
    "ResourceError",
    "Scene",
    "SceneError",
    "WorkerError",
    "load_scene",
    "render",
]
