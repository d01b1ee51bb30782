"""Build the installable add-on zip, with the core vendored inside.

    python scripts/build_addon_zip.py [--out dist/raytree-0.1.0.zip]

The zip holds one folder, ``raytree/``: the add-on package (addon/ of this repository, with its
``bl_info`` and ``blender_manifest.toml``) and ``raytree/raytree_core/``, a copy of the core
(pure numpy, relative imports only). It installs in Blender 3.4+ from Preferences > Add-ons >
Install, and in 4.2+ also as an extension (Get Extensions > Install from Disk), which reads the
manifest. The zip is written to a temporary name and renamed: never a half-written file.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import zipfile

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = "raytree"  # the add-on's module name once installed


def version():
    text = open(os.path.join(REPO, "addon", "blender_manifest.toml"), encoding="utf-8").read()
    return re.search(r'^version\s*=\s*"([^"]+)"', text, re.M).group(1)


def sources(folder):
    """(path on disk, name inside the package) of the files to ship, sorted, no caches."""
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__" and not d.startswith("."))
        for name in sorted(files):
            if name.endswith((".py", ".toml")):
                path = os.path.join(root, name)
                yield path, os.path.relpath(path, folder)


def build(out):
    out = os.path.abspath(out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".raytree-", suffix=".zip", dir=os.path.dirname(out))
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
            for path, rel in sources(os.path.join(REPO, "addon")):
                if rel.split(os.sep)[0] == "raytree_core":
                    continue  # never ship a stale copy that happens to sit in addon/
                zf.write(path, f"{PACKAGE}/{rel}")
            for path, rel in sources(os.path.join(REPO, "raytree_core")):
                zf.write(path, f"{PACKAGE}/raytree_core/{rel}")
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return out


def main(argv=None):
    if REPO not in sys.path:
        sys.path.insert(0, REPO)
    from raytree_core.io.cli import OneLineParser

    p = OneLineParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default=os.path.join(REPO, "dist", f"{PACKAGE}-{version()}.zip"))
    args = p.parse_args(argv)
    try:
        path = build(args.out)
    except OSError as exc:
        print(
            f"build_addon_zip: error: {exc.filename or args.out}: {exc.strerror}", file=sys.stderr
        )
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
