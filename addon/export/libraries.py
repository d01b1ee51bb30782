"""Linked libraries whose file is missing: what Blender left as empty placeholders.

Blender opens a .blend whose library file is gone without an error: each linked data-block
becomes a placeholder (an object without data, shown as an Empty), so the render silently
lacks it. The export says so, naming the library and what is missing. Blender 4.x marks the
placeholders (``ID.is_missing``, ``Library.is_missing``); Blender 3.x has neither, so a library
is missing there when its file does not exist, and every data-block linked from it is a
placeholder.
"""

from __future__ import annotations

import os

import bpy

# The kinds of data-blocks named in the warning, in the order a user looks for them.
LINKED_KINDS = ("objects", "collections", "meshes", "materials", "lights", "cameras", "worlds")
NAMES_SHOWN = 3  # a library of 500 objects gives one readable line


def quoted(name, limit=40, keep_end=False):
    """A Blender name as a message shows it: in quotes, printable, at most ``limit`` chars
    (a path keeps its end, the file's name)."""
    text = "".join(c if c.isprintable() else ascii(c)[1:-1] for c in str(name))
    if len(text) > limit:
        text = "..." + text[3 - limit :] if keep_end else text[: limit - 3] + "..."
    return "'" + text + "'"


def library_path(lib):
    """The library's file as an absolute path (relative to the library that links it, if any)."""
    return os.path.normpath(bpy.path.abspath(lib.filepath, library=lib.parent))


def library_missing(lib):
    missing = getattr(lib, "is_missing", None)  # Blender 4.x
    return bool(missing) if missing is not None else not os.path.isfile(library_path(lib))


def _placeholders(lib, whole_library):
    """'object 'Cube'', ... of the data-blocks linked from ``lib`` that Blender could not read."""
    found = []
    for kind in LINKED_KINDS:
        for item in getattr(bpy.data, kind):
            if item.library != lib:
                continue
            if whole_library or getattr(item, "is_missing", False):
                found.append(f"{kind[:-1]} {quoted(item.name)}")
    return found


def _line(lib, found, whole_library):
    shown = ", ".join(found[:NAMES_SHOWN]) + (
        f" and {len(found) - NAMES_SHOWN} more" if len(found) > NAMES_SHOWN else ""
    )
    if whole_library:
        path = quoted(library_path(lib), 80, keep_end=True)
        head = f"library {quoted(lib.name)} ({path}) is missing"
        what = f"{shown} not rendered" if found else "what is linked from it is not rendered"
    else:
        head = f"library {quoted(lib.name)} lacks what the file links from it"
        what = f"{shown} not rendered"
    return f"{head}: {what} (File > External Data > Find Missing Files)"


def missing_library_warnings():
    """One warning per linked library that Blender could not read (or read only in part)."""
    warnings = []
    for lib in bpy.data.libraries:
        whole = library_missing(lib)
        found = _placeholders(lib, whole)
        if whole or found:
            warnings.append(_line(lib, found, whole))
    return warnings
