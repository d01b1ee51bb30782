"""Shared fixtures: a seeded random generator (scene builders are in scenekit.py)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng():
    """A seeded generator: the same random cases on every machine and every run."""
    return np.random.default_rng(1987)
