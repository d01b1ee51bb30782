"""Where a comparison may write its report, decided without bpy (tested without Blender).

A report folder comes from the .blend (``scene.raytree.compare_dir``), and a .blend can come from
anyone: ``//../../../../elsewhere/`` would send the report far from the file, over files that
happen to share the report's names. So:

* ``//`` means the .blend's folder, as everywhere in Blender, and the folder must stay inside it
  (after following ``..`` and symbolic links); one that climbs out is refused.
* An absolute folder is one the user picked (the folder browser writes absolute paths unless
  "Relative Path" is ticked).
* RayTree writes only into a folder it made or marked as its own: a new or empty folder gets the
  marker file ``.raytree-report``; a folder holding other files without the marker is not
  written into: the report goes to a ``raytree_report`` subfolder there instead, under the same
  rule. So a file that is not a RayTree report is never overwritten.
"""

from __future__ import annotations

import os

MARKER = ".raytree-report"
SUBFOLDER = "raytree_report"


class FolderRefused(ValueError):
    """One line for the user: which folder, and why RayTree will not write there."""


def resolve(setting, blend_path):
    """The absolute folder that ``setting`` names; FolderRefused for a '//' path of an unsaved
    .blend or one that leaves the .blend's folder."""
    if not setting.strip():
        raise FolderRefused("no report folder set (pick one in the Compare panel)")
    if not setting.startswith("//"):
        return os.path.realpath(os.path.expanduser(setting))
    if not blend_path:
        raise FolderRefused(
            f"report folder '{setting}' is relative to the .blend, which is not saved yet "
            "(save it or pick an absolute folder)"
        )
    base = os.path.realpath(os.path.dirname(os.path.abspath(blend_path)))
    folder = os.path.realpath(os.path.join(base, setting[2:]))
    if os.path.commonpath([base, folder]) != base:
        raise FolderRefused(
            f"report folder '{setting}' leads out of the .blend's folder ({base}) to {folder}: "
            "pick the folder again (the folder browser)"
        )
    return folder


def _ours_or_new(folder):
    """True when RayTree may write into ``folder``: missing, empty, or carrying the marker."""
    if not os.path.exists(folder):
        return True
    if not os.path.isdir(folder):
        raise FolderRefused(f"report folder {folder} is a file, not a folder")
    return os.path.isfile(os.path.join(folder, MARKER)) or not os.listdir(folder)


def claim(folder):
    """The folder to write the report into (``folder`` or its ``raytree_report`` subfolder),
    made and marked; FolderRefused when neither is RayTree's to write."""
    for candidate in (folder, os.path.join(folder, SUBFOLDER)):
        if _ours_or_new(candidate):
            try:
                os.makedirs(candidate, exist_ok=True)
                with open(os.path.join(candidate, MARKER), "w", encoding="utf-8") as fh:
                    fh.write("A RayTree comparison report: RayTree rewrites its files here.\n")
            except OSError as exc:
                raise FolderRefused(
                    f"cannot write the report into {candidate}: {exc.strerror or exc}"
                ) from None
            return candidate
    raise FolderRefused(
        f"report folder {folder} and its '{SUBFOLDER}' subfolder hold files that are not a "
        "RayTree report: pick an empty folder"
    )


def report_folder(setting, blend_path):
    """``resolve`` then ``claim``: where the report goes, ready to be written."""
    return claim(resolve(setting, blend_path))
