"""Limits that every entry point shares (the core's render(), the CLI, scripts/render_blend.py
and the add-on's settings), so that one rule holds everywhere.

Workers: each worker process holds its own copy of the scene and the search (about 40 MB for a
small scene, more for a large one) and the machine has a handful of cores; 64 is far beyond any
gain and still well inside what a machine can start.
"""

from __future__ import annotations

import numpy as np

MAX_WORKERS = 64


def check_workers(workers) -> int:
    """``workers`` as an int in 1..MAX_WORKERS; ValueError saying the rule otherwise."""
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)):
        raise ValueError(f"workers must be a whole number from 1 to {MAX_WORKERS}, got {workers!r}")
    if not 1 <= workers <= MAX_WORKERS:
        raise ValueError(f"workers must be from 1 to {MAX_WORKERS}, got {int(workers)}")
    return int(workers)
