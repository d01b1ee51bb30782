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


def arguments(parse):
    """(parsed arguments, the .blend path): from after ``--`` and blender's own arguments when
    run by the executable, from the command line with the bpy module; the file must exist."""
    if in_blender_binary():
        args = parse(sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else [])
        if args.blend:
            raise BadInput("give the .blend to blender, before --python")
        blend = blend_given_to_blender()
    else:
        args = parse(sys.argv[1:])
        blend = args.blend
    if not blend:
        raise BadInput("no .blend given")
    if not os.path.isfile(blend):
        raise BadInput(f"{blend}: no such file")
    return args, blend


def open_blend(bpy, blend):
    """Opens ``blend`` in the bpy module (the executable has opened it already)."""
    try:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(blend))
    except RuntimeError as exc:
        raise BadInput(f"{blend}: cannot open ({str(exc).strip().splitlines()[-1]})") from None


def run(main, prog):
    """Runs ``main`` and exits with its status; 2 with one line for BadInput or an OSError."""
    try:
        code = main()
    except BadInput as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        code = 2
    except OSError as exc:
        print(f"{prog}: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
        code = 2
    sys.stdout.flush()
    sys.exit(code)
