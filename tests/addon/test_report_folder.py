"""Where a comparison may write its report (addon/report_folder.py, no Blender needed)."""

from __future__ import annotations

import os

import pytest

from addon import report_folder as rf


def test_blend_relative_folder_stays_inside_the_blend_folder(tmp_path):
    blend = tmp_path / "project" / "shot.blend"
    blend.parent.mkdir()
    assert rf.resolve("//out/", str(blend)) == os.path.realpath(tmp_path / "project" / "out")
    assert rf.resolve("//a/../b", str(blend)) == os.path.realpath(tmp_path / "project" / "b")
    for climbing in ("//../../../../elsewhere/", "//..", "//out/../../x"):
        with pytest.raises(rf.FolderRefused, match="leads out of the .blend's folder"):
            rf.resolve(climbing, str(blend))
    # A symbolic link inside the folder that points outside it is followed, and refused.
    (tmp_path / "outside").mkdir()
    os.symlink(tmp_path / "outside", tmp_path / "project" / "link")
    with pytest.raises(rf.FolderRefused):
        rf.resolve("//link/", str(blend))
    with pytest.raises(rf.FolderRefused, match="not saved"):
        rf.resolve("//out/", "")
    with pytest.raises(rf.FolderRefused, match="no report folder"):
        rf.resolve("  ", str(blend))


def test_only_a_new_empty_or_marked_folder_is_written(tmp_path):
    new = tmp_path / "new"
    assert rf.claim(str(new)) == str(new) and (new / rf.MARKER).is_file()
    assert rf.claim(str(new)) == str(new), "RayTree's own folder is reused"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "report.md").write_text("the user's own notes")
    got = rf.claim(str(mine))
    assert got == str(mine / rf.SUBFOLDER) and (mine / rf.SUBFOLDER / rf.MARKER).is_file()
    assert (mine / "report.md").read_text() == "the user's own notes"
    assert not (mine / rf.MARKER).exists(), "the user's folder is not marked"
    (mine / rf.SUBFOLDER / rf.MARKER).unlink()
    (mine / rf.SUBFOLDER / "x.txt").write_text("also the user's")
    with pytest.raises(rf.FolderRefused, match="pick an empty folder"):
        rf.claim(str(mine))
    a_file = tmp_path / "file"
    a_file.write_text("")
    with pytest.raises(rf.FolderRefused, match="is a file"):
        rf.claim(str(a_file))
