"""Errors the core raises for bad input, for a render that cannot fit or was cancelled, and the
one way every message quotes what it echoes (``shown`` for a value, ``shown_path`` for a file's
path, ``one_line`` for a whole line)."""

from __future__ import annotations

import json
import os

# The longest line a SceneError makes (file, place and problem together), and the longest
# rendering of one echoed value within it: a message is read on a terminal, in one line.
LINE_LIMIT = 200
VALUE_LIMIT = 40


def _clip(text: str, limit: int, keep_end: bool = False) -> str:
    """``text`` shortened to ``limit`` characters with "..." where it was cut."""
    if len(text) <= limit:
        return text
    if keep_end:  # a file's path: its name, at the end, is what tells it apart
        return "..." + text[-(limit - 3) :]
    return text[: limit - 3] + "..."


def _printable(text: str) -> str:
    """Control characters, escape sequences and line breaks written as backslash escapes, so
    that an echoed value can neither split the line nor reach the terminal as a command."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else ascii(c)[1:-1] for c in text)


def _sketch(value, budget: int, depth: int = 0) -> str:
    """A short JSON-like rendering of ``value`` that never walks more of it than ``budget``
    characters need: a value from a scene can be a 1 GB list or nested 900 deep."""
    if isinstance(value, str):
        return json.dumps(value[: budget + 1], ensure_ascii=False)
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, int):
        if value.bit_length() > 128:  # str() of a 5,000-digit integer is refused by Python
            return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple, dict)):
        opening, closing = ("{", "}") if isinstance(value, dict) else ("[", "]")
        if depth >= 3:
            return opening + "..." + closing if value else opening + closing
        items = value.items() if isinstance(value, dict) else enumerate(value)
        parts, used = [], 0
        for key, item in items:
            if used > budget:
                parts.append("...")
                break
            text = _sketch(item, budget - used, depth + 1)
            if isinstance(value, dict):
                text = f"{_sketch(str(key), 20)}: {text}"
            parts.append(text)
            used += len(text) + 2
        return opening + ", ".join(parts) + closing
    return type(value).__name__


def shown_path(path, limit: int = LINE_LIMIT // 2) -> str:
    """A file's path as a message shows it: printable (control characters escaped), at most
    ``limit`` characters, shortened at the start (its end, the name, tells files apart)."""
    if not isinstance(path, str):
        path = os.fsdecode(path)
    return _clip(_printable(path), limit, keep_end=True)


def one_line(text, limit: int = LINE_LIMIT) -> str:
    """A whole message as one printable line of at most ``limit`` characters."""
    return _clip(_printable(str(text)), limit)


def shown(value, limit: int = VALUE_LIMIT) -> str:
    """A value from the input as a SceneError message shows it: JSON-quoted, one line of
    printable ASCII, at most ``limit`` characters. Every message that echoes input uses it."""
    return _clip(_printable(_sketch(value, limit)), limit)


class SceneError(ValueError):
    """A scene that breaks the contract: says where (a JSON path) and what is wrong.

    ``str(error)`` is the one line a user sees, e.g.
    ``scene.json: meshes[0].faces[12]: vertex index 40 out of range (mesh has 38 vertices)``;
    whatever it echoes, it is one line of at most LINE_LIMIT printable characters.
    """

    def __init__(self, where: str, what: str, source: str | None = None):
        self.where = where
        self.what = what
        self.source = source
        super().__init__(str(self))

    def with_source(self, source: str) -> SceneError:
        return SceneError(self.where, self.what, source)

    def __str__(self) -> str:
        source = self.source
        # The file's path gets at most half the line, the problem the rest.
        parts = [shown_path(source)] if source else []
        if self.where:
            parts.append(_clip(_printable(self.where), 60))
        line = ": ".join([*parts, _printable(self.what)])
        return _clip(line, LINE_LIMIT)


class RenderCancelled(Exception):
    """Raised by a render whose ``cancel`` callback returned True between two chunks of work."""


class WorkerError(RuntimeError):
    """A worker process (parallel.py) died or failed while rendering a tile."""


class ResourceError(RuntimeError):
    """A render that cannot fit: the memory it needs (limits.estimate_memory) is over the limit.
    Raised before anything large is allocated; ``str(error)`` is one line."""


def check_per_corner(given, faces: list, place: str, what: str) -> None:
    """A scene key that holds one ``what`` per face corner, in the faces' order (a mesh's
    corner_normals, corner_uvs): a list of exactly that many, else SceneError at ``place``."""
    corners = sum(len(f) for f in faces)
    if not isinstance(given, list) or len(given) != corners:
        size = len(given) if isinstance(given, list) else shown(given)
        raise SceneError(place, f"expected {corners} {what} (one per face corner), got {size}")
