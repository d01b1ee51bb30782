"""Errors the core raises for bad input and for a cancelled render."""

from __future__ import annotations


class SceneError(ValueError):
    """A scene that breaks the contract: says where (a JSON path) and what is wrong.

    ``str(error)`` is the one line a user sees, e.g.
    ``scene.json: meshes[0].faces[12]: vertex index 40 out of range (mesh has 38 vertices)``.
    """

    def __init__(self, where: str, what: str, source: str | None = None):
        self.where = where
        self.what = what
        self.source = source
        super().__init__(str(self))

    def with_source(self, source: str) -> SceneError:
        return SceneError(self.where, self.what, source)

    def __str__(self) -> str:
        parts = [p for p in (self.source, self.where) if p]
        return ": ".join([*parts, self.what])


class RenderCancelled(Exception):
    """Raised by a render whose ``cancel`` callback returned True between two chunks of work."""


class WorkerError(RuntimeError):
    """A worker process (parallel.py) died or failed while rendering a tile."""
