"""What comes in from a .blend, headless (scripts/render_blend.py), in both Blender lanes: files
that are not a whole .blend or need a newer Blender (one line, exit 2, before Blender reads
them), a missing linked library (a warning naming it), a NaN vertex (the object and vertex
named), a render that runs out of memory (exit 1, what ran out and what to try), and the PNG
written with the scene's colour management as F12's saved image is (.npy stays linear)."""

from __future__ import annotations

import gzip
import os
import resource
import struct
import subprocess
import sys

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.dirname(os.path.abspath(__file__))
RENDER_BLEND = os.path.join(REPO, "scripts", "render_blend.py")
MAKE = os.path.join(HERE, "make_input_blends.py")
sys.path.insert(0, os.path.join(REPO, "scripts"))

import blend_header  # noqa: E402


def have_bpy():
    return subprocess.run([sys.executable, "-c", "import bpy"], capture_output=True).returncode == 0


class Lane:
    """One Blender: how render_blend.py is run in it, and the .blend files it built."""

    def __init__(self, name, blender, folder):
        self.name, self.blender, self.folder = name, blender, folder

    def blend(self, name):
        return os.path.join(self.folder, name)

    def commands(self, blend, *args):
        """Every documented way of running render_blend.py on a file the script opens."""
        if self.blender is None:  # the bpy module
            return [[sys.executable, RENDER_BLEND, blend, *args]]
        return [
            [sys.executable, RENDER_BLEND, "--blender", self.blender, blend, *args],
            [self.blender, "-b", "--python", RENDER_BLEND, "--", blend, *args],
        ]

    def run(self, blend, *args, which=0, limit_memory=False):
        def limit():
            gib6 = 6 << 30  # far below what a 65536 x 65536 render allocates
            resource.setrlimit(resource.RLIMIT_AS, (gib6, gib6))

        cmd = self.commands(blend, *args)[which]
        return subprocess.run(
            cmd,
            capture_output=True,
            text=True,
            timeout=300,
            cwd=REPO,
            preexec_fn=limit if limit_memory else None,
        )


def _build(cmd, folder):
    proc = subprocess.run([*cmd, str(folder)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and (folder / "missing_lib.blend").exists(), proc.stderr[-3000:]


@pytest.fixture(
    scope="module",
    params=[
        pytest.param("3.4", marks=pytest.mark.blender_cli),
        pytest.param("5.0", marks=pytest.mark.blender),
    ],
)
def lane(request, tmp_path_factory):
    import shutil

    folder = tmp_path_factory.mktemp("blends" + request.param)
    if request.param == "3.4":
        exe = shutil.which("blender")
        if exe is None:
            pytest.skip("Debian's blender (3.4) is not installed")
        _build([exe, "-b", "--factory-startup", "--python", MAKE, "--"], folder)
        return Lane("3.4", exe, str(folder))
    if not have_bpy():
        pytest.skip("the bpy module (Blender 5.0) is missing")
    _build([sys.executable, MAKE], folder)
    return Lane("5.0", None, str(folder))


def error_lines(proc):
    return [ln for ln in proc.stderr.splitlines() if ln.startswith("render_blend:")]


def assert_one_line(proc, status, *words, unwritten=()):
    assert proc.returncode == status, (proc.returncode, proc.stdout[-1500:], proc.stderr[-1500:])
    lines = error_lines(proc)
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert len(lines[0]) <= 200 and lines[0].isprintable(), lines[0]
    for word in words:
        assert word in lines[0], lines[0]
    for path in unwritten:
        assert not os.path.exists(path), f"{path} written despite the error"
    return lines[0]


# ---------------------------------------------------------------- files Blender cannot read


def glob_offset(data):
    """Where the GLOB block's data starts in an uncompressed .blend (either header format)."""
    at = data.index(b"GLOB")
    return at + (32 if data[7:9] == b"17" else 24)


def too_new(data):
    """The file with its GLOB minversion raised to 9.99: a file only Blender 9.99 reads."""
    data = bytearray(data)
    struct.pack_into("<h", data, glob_offset(data) + 6, 999)
    return bytes(data)


BAD_FILES = {
    # name: (how the bytes are made from raw.blend and zstd.blend, what the line says)
    "junk": (lambda raw, z: os.urandom(300), "not a .blend file"),
    "empty": (lambda raw, z: b"", "empty"),
    "header_only": (lambda raw, z: raw[:7], "truncated"),
    "truncated": (lambda raw, z: raw[: len(raw) // 2], "truncated"),
    "truncated_zstd": (lambda raw, z: z[: len(z) // 2], "truncated"),
    "truncated_gzip": (lambda raw, z: gzip.compress(raw)[:20000], "gzip data ends early"),
    "too_new": (lambda raw, z: too_new(raw), "needs Blender 9.99 or later"),
}


# The executable's second form (`blender -b --python render_blend.py -- file`) runs the same
# check inside Blender: two cases are enough to show it.
SECOND_FORM = ("junk", "too_new")


@pytest.fixture(scope="module")
def bad_file_runs(lane, tmp_path_factory):
    """{(case, form): (the finished process, its output path)}, all run at once: each is a
    Blender (or Python) start that fails at once, so they overlap well."""
    folder = tmp_path_factory.mktemp("bad" + lane.name)
    with open(lane.blend("raw.blend"), "rb") as fh, open(lane.blend("zstd.blend"), "rb") as fz:
        raw, zstd = fh.read(), fz.read()
    started = {}
    for case, (make, _) in BAD_FILES.items():
        bad = folder / f"{case}.blend"
        bad.write_bytes(make(raw, zstd))
        for which, cmd in enumerate(lane.commands(str(bad), "--out", str(folder / case))):
            if which == 0 or case in SECOND_FORM:
                out = folder / f"{case}_{which}.png"
                cmd[-1] = str(out)
                proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
                started[case, which] = (proc, out)
    done = {}
    for key, (proc, out) in started.items():
        stdout, stderr = proc.communicate(timeout=300)
        done[key] = (
            subprocess.CompletedProcess(
                proc.args, proc.returncode, stdout.decode(), stderr.decode()
            ),
            out,
        )
    return done


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_a_file_blender_cannot_read_is_one_line_before_blender_reads_it(bad_file_runs, case):
    words = BAD_FILES[case][1]
    runs = [value for key, value in bad_file_runs.items() if key[0] == case]
    assert runs
    for proc, out in runs:
        assert_one_line(proc, 2, f"{case}.blend", words, unwritten=[out])


@pytest.mark.blender_cli
def test_a_file_saved_by_blender_50_in_blender_34(blender_cli, tmp_path):
    """The real thing: Blender 5.0's own file (zstd-compressed, 17-byte header) in 3.4."""
    if not have_bpy():
        pytest.skip("needs the bpy module (5.0) to save the file")
    lane = Lane("3.4", blender_cli, str(tmp_path))
    new = tmp_path / "new.blend"
    code = "import bpy, sys; bpy.ops.wm.save_as_mainfile(filepath=sys.argv[1])"
    subprocess.run([sys.executable, "-c", code, str(new)], check=True, capture_output=True)
    out = tmp_path / "out.png"
    for which in (0, 1):
        proc = lane.run(str(new), "--out", str(out), which=which)
        assert_one_line(proc, 2, "saved by Blender 5.0", "needs Blender 4.5 or later")


@pytest.mark.blender_cli
def test_blender_given_the_file_itself_quits_before_any_script(blender_cli, tmp_path):
    """What Blender allows (docs/addon.md): `blender -b bad.blend --python script` reads the
    file first and quits with status 1 and its message on stdout; the script never runs."""
    bad = tmp_path / "bad.blend"
    bad.write_bytes(b"not a blend file at all")
    cmd = [blender_cli, "-b", str(bad), "--python", RENDER_BLEND, "--", "--out", "x.png"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1 and not error_lines(proc), proc.stderr
    assert "Error:" in proc.stdout


# ---------------------------------------------------------------- what the file holds


def test_a_missing_library_is_a_warning_naming_it(lane, tmp_path):
    out = tmp_path / "out.npy"
    proc = lane.run(lane.blend("missing_lib.blend"), "--out", str(out))
    assert proc.returncode == 0, proc.stderr[-2000:]
    warnings = [ln for ln in error_lines(proc) if ln.startswith("render_blend: warning:")]
    assert any(
        "library 'lib.blend'" in ln and "is missing" in ln and "object 'LibCube'" in ln
        for ln in warnings
    ), proc.stderr
    assert out.exists()


def test_a_nan_vertex_names_the_object_and_the_vertex(lane, tmp_path):
    out = tmp_path / "out.png"
    proc = lane.run(lane.blend("nan.blend"), "--out", str(out))
    assert_one_line(proc, 2, "object 'box', vertex 3: not a finite number", unwritten=[out])


def test_running_out_of_memory_is_a_failed_render(lane, tmp_path):
    out = tmp_path / "out.png"
    proc = lane.run(lane.blend("huge.blend"), "--out", str(out), limit_memory=True)
    assert_one_line(proc, 1, "memory", "try", unwritten=[out])


# ---------------------------------------------------------------- colour management


def read_png(path):
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB")).astype(int)


def f12_png(lane, blend, folder):
    """The PNG Blender itself writes for F12's render: `-o //x -F PNG -f 1` (3.4), or
    render(write_still=True) with the PNG format (the bpy module reads no such options)."""
    register = f"import sys; sys.path.insert(0, {REPO!r}); import addon; addon.register()"
    if lane.blender is not None:
        cmd = [lane.blender, "-b", blend, "--python-expr", register]
        cmd += ["-o", os.path.join(folder, "f12_"), "-F", "PNG", "-f", "1"]
        path = os.path.join(folder, "f12_0001.png")
    else:
        path = os.path.join(folder, "f12.png")
        code = (
            f"{register}; import bpy; bpy.ops.wm.open_mainfile(filepath={blend!r}); "
            "s = bpy.context.scene; s.render.image_settings.file_format = 'PNG'; "
            f"s.render.filepath = {path!r}; bpy.ops.render.render(write_still=True)"
        )
        cmd = [sys.executable, "-c", code]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and os.path.exists(path), proc.stdout[-2000:] + proc.stderr
    return read_png(path)


def png_and_plain(lane, blend, tmp_path):
    """render_blend.py's PNG of ``blend`` and its .npy, sRGB-encoded by the core (8-bit)."""
    from raytree_core.io import imageio

    png, npy = tmp_path / "out.png", tmp_path / "out.npy"
    for path in (png, npy):
        proc = lane.run(blend, "--out", str(path))
        assert proc.returncode == 0, proc.stderr[-2000:]
    return read_png(png), imageio.to_8bit(np.load(npy)).astype(int)


def test_png_has_the_view_transform_of_f12_and_npy_stays_linear(lane, tmp_path):
    blend = lane.blend("scene.blend")
    ours, plain = png_and_plain(lane, blend, tmp_path)
    f12 = f12_png(lane, blend, str(tmp_path))
    assert ours.shape == f12.shape, (ours.shape, f12.shape)
    assert np.abs(ours - f12).max() <= 1, np.abs(ours - f12).max()
    # The default view transform (Filmic in 3.4, AgX in 5.0) is far from plain sRGB: the
    # .npy, linear, sRGB-encoded, is not the PNG.
    assert np.abs(plain - ours).mean() > 5, np.abs(plain - ours).mean()


def test_standard_view_transform_is_plain_srgb(lane, tmp_path):
    ours, plain = png_and_plain(lane, lane.blend("standard.blend"), tmp_path)
    assert np.abs(plain - ours).max() <= 1, np.abs(plain - ours).max()


# ---------------------------------------------------------------- the header check alone


def synthetic_blend(new_format=False, pointer=8, endian="<", min_version=304, cut=None):
    """A smallest .blend: header, GLOB, DNA1, ENDB, in either header format."""
    if new_format:
        head, bhead = b"BLENDER17-01v0500", struct.Struct(endian + "4siQqq")

        def block(code, body):
            return bhead.pack(code, 0, 1, len(body), 1) + body
    else:
        ptr = {4: ("_", "I"), 8: ("-", "Q")}[pointer]
        mark = "v" if endian == "<" else "V"
        head, bhead = (
            f"BLENDER{ptr[0]}{mark}304".encode(),
            struct.Struct(endian + "4si" + ptr[1] + "ii"),
        )

        def block(code, body):
            return bhead.pack(code, len(body), 1, 0, 1) + body

    glob = b"   6" + struct.pack(endian + "hhh", 6, min_version, 3) + bytes(100)
    data = head + block(b"GLOB", glob) + block(b"DNA1", bytes(64)) + block(b"ENDB", b"")
    return data[:cut] if cut is not None else data


@pytest.mark.parametrize(
    "kind",
    [
        {},
        {"pointer": 4},
        {"endian": ">"},
        {"new_format": True},
    ],
)
def test_header_check_reads_every_header_format(kind, tmp_path):
    path = tmp_path / "s.blend"
    path.write_bytes(synthetic_blend(**kind))
    assert blend_header.check(str(path), (304, 6)) in ("3.4", "5.0")
    path.write_bytes(synthetic_blend(min_version=305, **kind))
    with pytest.raises(blend_header.BlendFileError, match="needs Blender 3.5 or later"):
        blend_header.check(str(path), (304, 6))
    whole = synthetic_blend(**kind)
    for cut in range(len(whole) - 1, 0, -7):  # every length cut short is refused
        path.write_bytes(whole[:cut])
        with pytest.raises(blend_header.BlendFileError):
            blend_header.check(str(path), (304, 6))
