"""What the command lines over a .blend share (scripts/render_blend.py, scripts/compare_cycles.py):
one-line errors, the .blend given either to the bpy module or to the blender executable, and
the exit status.

    python scripts/SCRIPT.py SCENE.blend [options]                       # bpy module (5.0)
    blender -b SCENE.blend --python scripts/SCRIPT.py -- [options]       # the executable
"""

from __future__ import annotations

import argparse
import os
import sys

LINE_LIMIT = 200  # the longest error line, as the core's (raytree_core/errors.py)


def one_line(text, limit=LINE_LIMIT):
    """``text`` as one printable line of at most ``limit`` characters (escapes shown)."""
    text = " ".join(str(text).split())
    if not text.isprintable():
        text = "".join(c if c.isprintable() else ascii(c)[1:-1] for c in text)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def shown_path(path, limit=60):
    """A path as a message shows it: its end (the file's name) kept when it is long."""
    path = str(path)
    return path if len(path) <= limit else "..." + path[-(limit - 3) :]


class BadInput(Exception):
    """Bad input or a failed run: one line on stderr, no traceback, exit status 2."""


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not a usage block
        raise BadInput(message)


def parser(prog, doc):
    """A Parser named ``prog`` described by the first line of ``doc``, with the positional
    .blend of the bpy-module mode."""
    p = Parser(prog=prog, description=doc.split("\n")[0])
    p.add_argument("blend", nargs="?", help="the .blend (bpy-module mode only)")
    return p


def in_blender_binary():
    """True when run by the blender executable (--python), False with the bpy module."""
    return "--python" in sys.argv or "-P" in sys.argv


def blend_given_to_blender():
    """The .blend that blender was started with (the argument before --python), or None."""
    args = sys.argv[: sys.argv.index("--")] if "--" in sys.argv else sys.argv
    blends = [a for a in args[1:] if a.lower().endswith(".blend")]
    return blends[0] if blends else None


def arguments(parse, script_opens=False):
    """(parsed arguments, the .blend path): from after ``--`` and blender's own arguments when
    run by the executable, from the command line with the bpy module; the file must exist.

    Run by the executable, the .blend is either Blender's (before ``--python``: Blender has
    read it, or quit with status 1 before any script runs when it could not) or the script's
    (after ``--``, where ``script_opens``: the script checks and opens it, so a bad file is one
    line, exit 2)."""
    if in_blender_binary():
        args = parse(sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else [])
        blend = blend_given_to_blender()
        if args.blend and (blend or not script_opens):
            raise BadInput("give the .blend to blender, before --python")
        blend = blend or args.blend
    else:
        args = parse(sys.argv[1:])
        blend = args.blend
    if not blend:
        raise BadInput("no .blend given")
    if not os.path.isfile(blend):
        raise BadInput(f"{blend}: no such file")
    return args, blend


def check_blend(blend, running=None):
    """BadInput naming ``blend`` unless it is a whole .blend that Blender of file version
    ``running`` reads (blend_header.py); the saving Blender's version, e.g. "3.4"."""
    import blend_header

    try:
        return blend_header.check(blend, running)
    except blend_header.BlendFileError as exc:
        raise BadInput(f"{shown_path(blend)}: {exc}") from None


def open_blend(bpy, blend):
    """Checks ``blend`` against this Blender and opens it (unless Blender opened it already)."""
    if bpy.data.filepath and os.path.samefile(bpy.data.filepath, blend):
        return
    major, minor, sub = bpy.app.version_file
    check_blend(blend, (major * 100 + minor, sub))
    try:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(blend))
    except RuntimeError as exc:
        raise BadInput(f"{blend}: cannot open ({str(exc).strip().splitlines()[-1]})") from None


def run(main, prog):
    """Runs ``main`` and exits with its status; 2 with one line for BadInput or an OSError."""
    try:
        code = main()
    except BadInput as exc:
        print(one_line(f"{prog}: error: {exc}"), file=sys.stderr)
        code = 2
    except OSError as exc:
        where = shown_path(exc.filename or "")
        print(one_line(f"{prog}: error: {where}: {exc.strerror or exc}"), file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        code = 130
    sys.stdout.flush()
    sys.exit(code)
