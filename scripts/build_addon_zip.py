"""Build the installable add-on, with the core vendored inside.

    python scripts/build_addon_zip.py [--out dist/raytree-0.1.0.zip]
    python scripts/build_addon_zip.py --extension [--out-dir dist/extension] [--blender-ext PATH]

The first form writes the zip for Blender 3.4 and later: one folder, ``raytree/``, holding the
add-on package (addon/ of this repository, with its ``bl_info`` and ``blender_manifest.toml``)
and ``raytree/raytree_core/``, a copy of the core (pure numpy, relative imports only). It
installs from Preferences > Add-ons > Install, and in 4.2+ also from Get Extensions > Install
from Disk, which finds the manifest in the zip's one folder.

``--extension`` builds the 4.2+ extension with Blender's own tool, ``blender_ext.py`` (the code
behind ``blender --command extension build`` and ``validate``), from the same files staged as
``raytree/``, then validates the result with it: ``{id}-{version}.zip``, the files at the
archive's root as Blender's extension platform expects. The tool is plain Python (3.11+ for
tomllib) and runs without Blender; it is found at ``--blender-ext``, ``$BLENDER_EXT``, inside
the bpy module (bpy/<version>/scripts/addons_core/bl_pkg/cli/) or beside a ``blender`` 4.2+.

The add-on's name once installed is the manifest's ``id``; the version is raytree_core's
``__version__``, of which ``bl_info`` and the manifest hold literal copies (Blender reads both
without importing any code): the build refuses to run when a copy disagrees. Zips are written to
a temporary name and renamed: never a half-written file.
"""

from __future__ import annotations

import ast
import glob
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(REPO, "addon")
CORE = os.path.join(REPO, "raytree_core")
MANIFEST = os.path.join(ADDON, "blender_manifest.toml")
TOOL_IN_BLENDER = ("scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py")


class BuildError(Exception):
    """Something the user must fix: ``str(e)`` is the one line to show."""


def default_out():
    """dist/raytree-VERSION.zip: the 3.4+ zip, named by the package and the one version."""
    return os.path.join(REPO, "dist", f"{PACKAGE}-{version()}.zip")


def manifest_field(name):
    """A top-level string of blender_manifest.toml (read as text: Python 3.10 has no tomllib)."""
    text = open(MANIFEST, encoding="utf-8").read().split("\n[", 1)[0]
    found = re.search(rf'^{name}\s*=\s*"([^"]*)"', text, re.M)
    if found is None:
        raise BuildError(f'{MANIFEST}: no {name} = "..."')
    return found.group(1)


PACKAGE = manifest_field("id")  # the add-on's module name once installed: "raytree"


def _assigned(path, name):
    """The literal value assigned to ``name`` at the top of a Python file, read without running
    it (as Blender reads bl_info)."""
    for node in ast.parse(open(path, encoding="utf-8").read()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise BuildError(f"{path}: no {name} = ...")


def version():
    """The one version: raytree_core's ``__version__`` (pyproject.toml reads it too)."""
    return _assigned(os.path.join(CORE, "__init__.py"), "__version__")


def check_copies():
    """Refuse to build when bl_info or the manifest disagrees with the version or the name."""
    want = version()
    bl_info = _assigned(os.path.join(ADDON, "__init__.py"), "bl_info")
    copies = {
        "addon/__init__.py bl_info version": ".".join(map(str, bl_info["version"])),
        "addon/blender_manifest.toml version": manifest_field("version"),
    }
    wrong = [f"{where} is {got}" for where, got in copies.items() if got != want]
    if bl_info["name"] != manifest_field("name"):
        wrong.append(f"bl_info name {bl_info['name']!r} is not the manifest's name")
    if wrong:
        raise BuildError(f"raytree_core.__version__ is {want} but " + ", ".join(wrong))
    return want


def sources(folder):
    """(path on disk, name inside the folder with '/') of the files to ship, sorted, no caches."""
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__" and not d.startswith("."))
        for name in sorted(files):
            if name.endswith((".py", ".toml")):
                path = os.path.join(root, name)
                yield path, os.path.relpath(path, folder).replace(os.sep, "/")


def package_files():
    """(path on disk, name inside the installed package) of everything the add-on ships."""
    for path, rel in sources(ADDON):
        if rel.split("/")[0] != "raytree_core":  # never a stale copy that sits in addon/
            yield path, rel
    for path, rel in sources(CORE):
        yield path, f"raytree_core/{rel}"


def _write_atomic(out, fill):
    """Call ``fill(temporary path)``, then rename the result to ``out``."""
    out = os.path.abspath(out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{PACKAGE}-", suffix=".zip", dir=os.path.dirname(out))
    os.close(fd)
    try:
        fill(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return out


def build(out):
    """The Blender 3.4+ zip (legacy add-on, bl_info): every file under ``raytree/``."""
    check_copies()

    def fill(tmp):
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            for path, rel in package_files():
                zf.write(path, f"{PACKAGE}/{rel}")

    return _write_atomic(out, fill)


def stage(folder):
    """Copy the package's files into ``folder/raytree/`` (the extension tool's source)."""
    root = os.path.join(folder, PACKAGE)
    for path, rel in package_files():
        target = os.path.join(root, *rel.split("/"))
        os.makedirs(os.path.dirname(target), exist_ok=True)
        shutil.copyfile(path, target)
    return root


def find_blender_ext(explicit=None):
    """The path of Blender's blender_ext.py, or None when no Blender 4.2+ copy is around."""
    if explicit:
        return explicit if os.path.isfile(explicit) else None
    if os.environ.get("BLENDER_EXT"):
        return os.environ["BLENDER_EXT"] if os.path.isfile(os.environ["BLENDER_EXT"]) else None
    roots = []
    spec = importlib.util.find_spec("bpy")  # found, not imported: bpy is slow to load
    if spec is not None and spec.submodule_search_locations:
        roots.extend(spec.submodule_search_locations)
    exe = shutil.which("blender")
    if exe is not None:
        roots.append(os.path.dirname(os.path.realpath(exe)))
        roots.append(os.path.join(os.path.dirname(os.path.dirname(exe)), "share", "blender"))
    for root in roots:
        found = sorted(glob.glob(os.path.join(root, "*", *TOOL_IN_BLENDER)))
        if found:
            return found[-1]
    return None


def run_tool(tool, *args):
    """Run blender_ext.py with this Python; BuildError with its last lines when it fails."""
    if sys.version_info < (3, 11):
        raise BuildError(f"{tool} needs Python 3.11 or later (tomllib)")
    proc = subprocess.run(
        [sys.executable, tool, *args], capture_output=True, text=True, timeout=300
    )
    text = (proc.stdout + proc.stderr).strip()
    if proc.returncode != 0:
        last = text.splitlines()[-1] if text else f"exit status {proc.returncode}"
        raise BuildError(f"blender_ext {args[0]}: {last}")
    return text


def validate(path, tool):
    """Blender's own check of a package (a zip or a folder): its manifest, fields and files."""
    return run_tool(tool, "validate", os.path.abspath(path))


def build_extension(out_dir, tool):
    """The 4.2+ extension, built by Blender's tool and validated by it: its path."""
    name = f"{PACKAGE}-{check_copies()}.zip"  # what blender_ext names it: {id}-{version}.zip
    out_dir = os.path.abspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".{PACKAGE}-", dir=out_dir) as tmp:
        source = stage(tmp)
        built = os.path.join(tmp, "out")
        os.makedirs(built)
        run_tool(tool, "build", "--source-dir", source, "--output-dir", built)
        validate(os.path.join(built, name), tool)
        os.replace(os.path.join(built, name), os.path.join(out_dir, name))
    return os.path.join(out_dir, name)


def main(argv=None):
    if REPO not in sys.path:
        sys.path.insert(0, REPO)
    from raytree_core.io.cli import OneLineParser

    p = OneLineParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", help="the 3.4+ zip (default dist/raytree-VERSION.zip)")
    p.add_argument("--extension", action="store_true", help="build the 4.2+ extension instead")
    p.add_argument("--out-dir", default=os.path.join(REPO, "dist", "extension"))
    p.add_argument("--blender-ext", help="Blender's blender_ext.py (found when not given)")
    args = p.parse_args(argv)
    try:
        if args.extension:
            tool = find_blender_ext(args.blender_ext)
            if tool is None:
                raise BuildError("no blender_ext.py found (Blender 4.2+ or the bpy module)")
            path = build_extension(args.out_dir, tool)
        else:
            path = build(args.out or default_out())
    except BuildError as exc:
        print(f"build_addon_zip: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"build_addon_zip: error: {exc.filename or ''}: {exc.strerror}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
