"""The one table of shading models: the value of a scene's ``"shading"`` key -> its model.

A model is a class built from the scene (shading/model.py says what it answers); adding one is
its own module and a row here. The scene contract's list of accepted names is
geometry/scene.py's ``SHADING_MODELS``.
"""

from __future__ import annotations

from .calibrated import CalibratedModel
from .model import ShadingModel
from .paper import PaperModel

MODELS = {"paper": PaperModel, "calibrated": CalibratedModel}


def shading_model(scene) -> ShadingModel:
    """The model named by ``scene.shading``, built for the scene."""
    return MODELS[scene.shading](scene)
