"""Where the add-on finds raytree_core, and the parts of it the add-on uses, imported by name.

The installable zip vendors the core inside the add-on package (``raytree/raytree_core``), so an
installed add-on never depends on what happens to be on ``sys.path``. In a checkout (tests,
scripts/render_blend.py) there is no vendored copy and the repository's own package is used.
"""

from __future__ import annotations

import os

if os.path.isdir(os.path.join(os.path.dirname(__file__), "raytree_core")):  # the zip's copy
    from . import raytree_core as core
    from .raytree_core.algorithms import limits, parallel, table
    from .raytree_core.analysis import compare, metrics
    from .raytree_core.io import imageio
else:  # a checkout of the repository, with its root on sys.path
    import raytree_core as core
    from raytree_core.algorithms import limits, parallel, table
    from raytree_core.analysis import compare, metrics
    from raytree_core.io import imageio

__all__ = ["compare", "core", "imageio", "limits", "metrics", "parallel", "table"]
