"""Fuzzing the scene loader: scenes mutated from the bundled ones (byte flips, truncation, deep
nesting, huge numbers, type swaps, unicode, other encodings) are read from a file, and every one
either loads or raises SceneError whose message is one printable line of at most 200 characters.
Any other exception, a traceback, is a bug. The seed is fixed: the same cases on every run."""

from __future__ import annotations

import json
import pathlib

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scenekit import material, scene

from raytree_core import load_scene
from raytree_core.errors import LINE_LIMIT, SceneError

SAMPLES = pathlib.Path(__file__).resolve().parents[2] / "blend_samples"
# The bundled scenes up to 16 KB (the three larger ones only have longer vertex lists).
BASES = [p.read_text() for p in sorted(SAMPLES.glob("*.json")) if p.stat().st_size < 16_000]

ODD_TEXT = [
    "",
    "5",
    "\n",
    "\x1b[2J\x1b[31mred",
    "\u202eevil",
    "\ud800",
    "\ufeff",
    "\x00",
    "é" * 300,
]
ODD_VALUES = [
    "5",
    True,
    False,
    None,
    [],
    {},
    [[]],
    "x" * 100_000,
    -1,
    0,
    1e308,
    -1e308,
    5e-324,
    2**53 + 1,
    [1, 2],
    [1, 2, 3, 4],
    ["1", "2", "3"],
    [True, False, True],
    {"a": 1},
]
# Number literals written into the text as they are (json.dumps cannot write them).
ODD_LITERALS = [
    "1" + "0" * 400,
    "-1" + "0" * 400,
    "9" * 4301,
    "1e400",
    "-1e400",
    "1e-400",
    "NaN",
    "Infinity",
    "-Infinity",
    "1" + "0" * 308,
    "0.0000000000000000000001",
]


def _paths(node, prefix=()):
    """Every place in a JSON value, as a tuple of keys and indices."""
    yield prefix
    items = (
        node.items()
        if isinstance(node, dict)
        else enumerate(node)
        if isinstance(node, list)
        else ()
    )
    for key, child in items:
        yield from _paths(child, prefix + (key,))


def _replace(node, path, value):
    if not path:
        return value
    node[path[0]] = _replace(node[path[0]], path[1:], value)
    return node


MARK = "@@MUTANT@@"


@st.composite
def mutant(draw) -> bytes:
    base = json.loads(draw(st.sampled_from(BASES)))
    paths = list(_paths(base))[1:]  # the whole scene replaced tells little: its parts
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths))
        kind = draw(st.sampled_from(["value", "text", "deep", "literal", "drop"]))
        if kind == "value":
            new = draw(st.sampled_from(ODD_VALUES) | st.floats() | st.integers() | st.text())
        elif kind == "text":
            new = draw(st.sampled_from(ODD_TEXT)) * draw(st.integers(1, 3))
        elif kind == "deep":
            depth = draw(st.sampled_from([2, 50, 500, 990, 1000, 3000]))
            new = MARK + "deep" + str(depth)
        elif kind == "literal":
            new = MARK + str(ODD_LITERALS.index(draw(st.sampled_from(ODD_LITERALS))))
        elif path and isinstance(path[-1], str):  # drop a key
            parent = base
            for key in path[:-1]:
                parent = parent[key]
            parent.pop(path[-1], None)
            paths = list(_paths(base))[1:]
            continue
        else:
            new = None
        base = _replace(base, path, new)
        paths = list(_paths(base))[1:] or [()]
    text = json.dumps(base, ensure_ascii=draw(st.booleans()), allow_nan=True)
    text = _expand_marks(text)
    data = text.encode("utf-8", "surrogatepass")
    return _byte_mutations(draw, data)


def _expand_marks(text: str) -> str:
    while MARK in text:
        start = text.index('"' + MARK)
        end = text.index('"', start + 1) + 1
        token = text[start + 1 + len(MARK) : end - 1]
        if token.startswith("deep"):
            depth = int(token[4:])
            literal = "[" * depth + "1" + "]" * depth
        else:
            literal = ODD_LITERALS[int(token)]
        text = text[:start] + literal + text[end:]
    return text


def _byte_mutations(draw, data: bytes) -> bytes:
    kind = draw(st.sampled_from(["none"] * 6 + ["flip", "truncate", "utf16", "latin1", "bom"]))
    if kind == "flip":
        data = bytearray(data)
        for _ in range(draw(st.integers(1, 8))):
            data[draw(st.integers(0, len(data) - 1))] ^= draw(st.integers(1, 255))
        return bytes(data)
    if kind == "truncate":
        return data[: draw(st.integers(0, len(data)))]
    if kind == "utf16":
        return data.decode("utf-8", "surrogatepass").encode(
            draw(st.sampled_from(["utf-16", "utf-16-le", "utf-32"])), "surrogatepass"
        )
    if kind == "latin1":
        return data.replace(b'"', '\xe9"'.encode("latin-1"), 1)
    if kind == "bom":
        return b"\xef\xbb\xbf" + data
    return data


def assert_one_short_line(error: SceneError) -> None:
    line = str(error)
    assert "\n" not in line and "\r" not in line
    assert len(line) <= LINE_LIMIT, line
    assert line.isprintable(), repr(line)


@settings(
    derandomize=True,
    max_examples=2500,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    database=None,
)
@given(data=mutant())
def test_01_a_mutated_scene_loads_or_raises_scene_error_in_one_short_line(tmp_path, data):
    path = tmp_path / "scene.json"
    path.write_bytes(data)
    try:
        load_scene(path)
    except SceneError as exc:
        assert_one_short_line(exc)


@pytest.mark.parametrize("text", BASES[:3])
def test_02_the_bundled_scenes_load(text, tmp_path):
    """The cases are mutants of valid scenes: the unmutated ones load."""
    path = tmp_path / "scene.json"
    path.write_text(text)
    assert len(load_scene(path).polygons) > 0


def _grid_mesh(n):
    """n x n quads over (n + 1)^2 vertices: a mesh of n^2 faces, every index in range."""
    verts = [[x, y, 0.0] for y in range(n + 1) for x in range(n + 1)]
    faces = [
        [y * (n + 1) + x, y * (n + 1) + x + 1, (y + 1) * (n + 1) + x + 1, (y + 1) * (n + 1) + x]
        for y in range(n)
        for x in range(n)
    ]
    return verts, faces


@pytest.mark.parametrize(
    "bad,message",
    [
        ([0, 1, 441], "vertex index 441 out of range (mesh has 441 vertices)"),
        ([0, 1, -1], "vertex index -1 out of range (mesh has 441 vertices)"),
        ([0, 1, 2**70], f"vertex index {2**70} out of range (mesh has 441 vertices)"),
        ([0, 1, True], "vertex index true is not an integer"),
        ([0, 1, 2.0], "vertex index 2.0 is not an integer"),
        ([0, 1], "a face needs a list of at least 3 vertex indices"),
        ("0 1 2", "a face needs a list of at least 3 vertex indices"),
    ],
)
def test_03_one_bad_face_among_many_is_named_with_its_index(bad, message):
    # A big mesh's faces are checked in a few passes over all the indices (_faces_fine); one
    # bad face among 400 good ones must still be named, by its place, with why.
    verts, faces = _grid_mesh(20)
    faces[237] = bad
    data = scene([{"vertices": verts, "faces": faces}], [material()], eye=(10, -20, 30))
    with pytest.raises(SceneError) as err:
        load_scene(data)
    assert str(err.value) == f"meshes[0].faces[237]: {message}"
    data["meshes"][0]["faces"][237] = [0, 1, 22]  # mended: it loads, every face kept
    assert len(load_scene(data).polygons) == 400
