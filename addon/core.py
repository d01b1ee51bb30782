"""Where the add-on finds raytree_core.

The installable zip vendors the core inside the add-on package (``raytree/raytree_core``), so an
installed add-on never depends on what happens to be on ``sys.path``. In a checkout (tests,
scripts/render_blend.py) there is no vendored copy and the repository's own package is used.
"""

from __future__ import annotations

try:  # installed from the zip: the vendored copy (the core uses relative imports only)
    from . import raytree_core as core  # type: ignore[attr-defined]
except ImportError:  # a checkout of the repository, with its root on sys.path
    import raytree_core as core  # noqa: F401

__all__ = ["core"]
