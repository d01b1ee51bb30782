"""The one table of algorithms: what each name means, read by the core, the CLI and the add-on.

A and B are the paper's (sections 3.1 and 4.2); B-adaptive is B whose cells split where their
corners disagree (docs/algorithms.md); C and D are A and B with the polygons in an octree, the
algorithms the paper's conclusion announces. Every other place asks this table rather than
comparing names.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

SEARCHES = ("brute force", "octree")  # the searches for hits (accel/): the paper's, C and D's


@dataclass(frozen=True)
class Algorithm:
    name: str  # as the CLI and the scene tools spell it: "A", "B", "B-adaptive", "C", "D"
    base: str  # the algorithm whose image it makes: "A" (a tree per pixel) or "B" (cells)
    search: str  # "brute force" (the paper's) or "octree"
    adaptive: bool  # B's cells split where their corners disagree
    description: str

    @property
    def needs_mesh(self) -> bool:
        """True when the mesh size n means something (every B-based algorithm)."""
        return self.base == "B"

    @property
    def identifier(self) -> str:
        """The name as a Blender enum or operator identifier, which cannot hold '-'."""
        return self.name.replace("-", "_").upper()


TABLE = (
    Algorithm("A", "A", "brute force", False, "one ray tree per covered pixel (section 3.1)"),
    Algorithm("B", "B", "brute force", False, "ray trees at the corners of n x n cells (4.2)"),
    Algorithm(
        "B-adaptive", "B", "brute force", True, "B with the cells split where corners disagree"
    ),
    Algorithm("C", "A", "octree", False, "Algorithm A with the polygons in an octree"),
    Algorithm("D", "B", "octree", False, "Algorithm B with the polygons in an octree"),
)
BY_NAME = {a.name: a for a in TABLE}
NAMES = tuple(a.name for a in TABLE)


def algorithm(name: str) -> Algorithm:
    """The table's row for ``name``; ValueError naming the choices for any other value."""
    try:
        return BY_NAME[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown algorithm {name!r} (one of {', '.join(NAMES)})") from None


def with_search(spec: Algorithm, search: str | None) -> Algorithm:
    """The row ``spec`` with its search replaced by ``search`` (None: kept): A over the octree
    is C and B is D (B-adaptive over the octree has no name of its own). ValueError naming
    the choices for any other value."""
    if search is None or search == spec.search:
        return spec
    if search not in SEARCHES:
        raise ValueError(f"unknown search {search!r} (one of {', '.join(map(repr, SEARCHES))})")
    return dataclasses.replace(spec, search=search)
