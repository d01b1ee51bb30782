"""A launcher for scripts run inside the blender executable: the .blend is checked before
Blender starts, then handed to the script (after ``--``), which opens it itself.

    python scripts/render_blend.py --blender /usr/bin/blender scene.blend [options]

runs ``blender -b --python-exit-code 1 --python scripts/render_blend.py -- scene.blend
[options]``. Why: ``blender -b scene.blend --python script.py`` makes Blender read the file
before any script runs; when it cannot (not a .blend, cut short, saved by a newer Blender),
Blender prints "Error: ..." on stdout and quits with status 1, and no script, handler or
option of Blender's can turn that into a message of the script's. Here the file is checked in
plain Python first (scripts/blend_header.py, against the version ``blender --version`` gives):
one line on stderr and exit 2. Blender's stdout passes through; a Blender that crashes or fails
without the script's own line is one line too, exit 1.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys

from blend_cli import BadInput, check_blend


def blender_version(exe):
    """(major * 100 + minor) of the Blender at ``exe``, from ``blender --version``."""
    try:
        proc = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BadInput(f"--blender {exe}: cannot run it ({exc})") from None
    found = re.search(r"Blender (\d+)\.(\d+)", proc.stdout)
    if found is None:
        raise BadInput(f"--blender {exe}: not a Blender (`{exe} --version` names no version)")
    return int(found.group(1)) * 100 + int(found.group(2))


def without_blender_option(argv):
    """The command line less ``--blender PATH`` / ``--blender=PATH``."""
    out, skip = [], False
    for arg in argv:
        if skip:
            skip = False
        elif arg == "--blender":
            skip = True
        elif not arg.startswith("--blender="):
            out.append(arg)
    return out


def blender_environment():
    """Our environment less this interpreter's folders on PATH. A Blender built against the
    system's Python (Debian's) finds its standard library through the first ``python3.X`` on
    PATH: started from a virtualenv's or pyenv's Python it would take that one's, without the
    system's numpy."""
    own = {os.path.dirname(sys.executable), os.path.dirname(os.path.realpath(sys.executable))}
    path = [p for p in os.environ.get("PATH", "").split(os.pathsep) if p and p not in own]
    return dict(os.environ, PATH=os.pathsep.join(path))


def _forward(proc, prog):
    """Copies the child's stderr to ours; whether a line of the script's own was among it."""
    own = False
    for line in proc.stderr:
        own = own or line.startswith(prog + ":")
        sys.stderr.write(line)
        sys.stderr.flush()
    return own


def launch(prog, parse, checked_arguments):
    """Checks the command line and the .blend, then runs the script in ``--blender``."""
    args, blend = checked_arguments()
    exe = shutil.which(args.blender)
    if exe is None:
        raise BadInput(f"--blender {args.blender}: no such executable")
    check_blend(blend, (blender_version(exe), 999))  # the subversion is not printed
    script = os.path.abspath(sys.argv[0])
    rest = without_blender_option(sys.argv[1:])
    cmd = [exe, "-b", "--python-exit-code", "1", "--python", script, "--", *rest]
    proc = subprocess.Popen(
        cmd, stderr=subprocess.PIPE, text=True, errors="replace", env=blender_environment()
    )
    try:
        own = _forward(proc, prog)
        code = proc.wait()
    except KeyboardInterrupt:  # Ctrl-C reached Blender too (one process group)
        proc.wait()
        raise
    if code < 0:
        name = signal.Signals(-code).name
        print(f"{prog}: error: {blend}: Blender died of {name}", file=sys.stderr)
        return 1
    if code != 0 and not own:
        print(f"{prog}: error: {blend}: Blender exited with status {code}", file=sys.stderr)
        return 1
    return code
