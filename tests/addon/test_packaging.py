"""The package's one name and one version, and the 4.2+ extension built by Blender's own tool.

Blender reads ``bl_info`` (3.4) and ``blender_manifest.toml`` (4.2+) without importing any
code, so both hold literal copies of the version whose one source is raytree_core's
``__version__`` (pyproject.toml reads it too): every copy must agree, read here as Blender and
pip read them. These tests need no Blender, except the last ones, which need its extension tool.
"""

from __future__ import annotations

import ast
import importlib.metadata
import os
import warnings
import zipfile

import pytest

import raytree_core

tomllib = pytest.importorskip("tomllib", reason="Python 3.11+ reads TOML (tomllib)")

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ADDON_INIT = os.path.join(REPO, "addon", "__init__.py")
MANIFEST = os.path.join(REPO, "addon", "blender_manifest.toml")
PYPROJECT = os.path.join(REPO, "pyproject.toml")


def bl_info():
    """bl_info as Blender 3.4's add-on list reads it: the file parsed, nothing run."""
    for node in ast.parse(open(ADDON_INIT, encoding="utf-8").read()).body:
        if isinstance(node, ast.Assign) and node.targets[0].id == "bl_info":
            return ast.literal_eval(node.value)
    raise AssertionError("addon/__init__.py has no bl_info")


def toml(path):
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def test_bl_info_and_the_manifest_hold_the_core_version():
    version = raytree_core.__version__
    assert ".".join(map(str, bl_info()["version"])) == version
    assert toml(MANIFEST)["version"] == version


def test_pyproject_takes_its_version_from_the_core():
    project = toml(PYPROJECT)
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    attr = project["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "raytree_core.__version__"
    # What pip computes: setuptools expands the attribute (read statically, numpy never loaded).
    pyprojecttoml = pytest.importorskip("setuptools.config.pyprojecttoml")
    with warnings.catch_warnings():  # setuptools 65 calls [tool.setuptools] "beta"
        warnings.simplefilter("ignore")
        expanded = pyprojecttoml.read_configuration(PYPROJECT, expand=True)
    assert expanded["project"]["version"] == raytree_core.__version__


def test_the_installed_distribution_has_the_core_version():
    try:
        installed = importlib.metadata.version("raytree")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("raytree is not pip-installed here (pip install -e .)")
    assert installed == raytree_core.__version__, "reinstall: pip install -e ."


def test_the_zip_is_named_after_the_package_and_the_version():
    import build_addon_zip

    assert build_addon_zip.version() == raytree_core.__version__
    assert os.path.basename(build_addon_zip.default_out()) == (
        f"raytree-{raytree_core.__version__}.zip"
    )


def test_one_name_for_the_package():
    """Installed, the add-on is the module ``raytree``: the manifest's id, the zip's folder, the
    distribution's name; its display name is the same in bl_info and the manifest."""
    import build_addon_zip

    manifest = toml(MANIFEST)
    assert manifest["id"] == "raytree" == build_addon_zip.PACKAGE
    assert toml(PYPROJECT)["project"]["name"] == manifest["id"]
    assert bl_info()["name"] == manifest["name"]


def test_the_zip_holds_one_folder_named_by_the_manifest(tmp_path):
    import build_addon_zip

    out = build_addon_zip.build(str(tmp_path / "x.zip"))
    names = zipfile.ZipFile(out).namelist()
    assert {n.split("/")[0] for n in names} == {toml(MANIFEST)["id"]}
    assert "raytree/raytree_core/__init__.py" in names, "the core is vendored"


def test_a_disagreeing_copy_stops_the_build(tmp_path, monkeypatch):
    import build_addon_zip

    monkeypatch.setattr(build_addon_zip, "version", lambda: "9.9.9")
    with pytest.raises(build_addon_zip.BuildError, match="9.9.9"):
        build_addon_zip.build(str(tmp_path / "x.zip"))
    assert not os.listdir(tmp_path), "nothing written"


@pytest.fixture(scope="module")
def blender_ext():
    import build_addon_zip

    tool = build_addon_zip.find_blender_ext()
    if tool is None:
        pytest.skip("Blender's extension tool (blender_ext.py, Blender 4.2+) is not installed")
    return tool


@pytest.mark.blender
def test_the_extension_is_built_and_validated_by_blenders_tool(blender_ext, tmp_path):
    import build_addon_zip

    out = build_addon_zip.build_extension(str(tmp_path), blender_ext)
    assert os.path.basename(out) == f"raytree-{raytree_core.__version__}.zip"
    names = zipfile.ZipFile(out).namelist()
    # The extension platform's layout: the package's files at the archive's root.
    assert "blender_manifest.toml" in names and "__init__.py" in names
    assert "raytree_core/algorithms/render.py" in names, "the core is vendored"
    assert "raytree_core/algorithms/table.py" in names
    assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
    assert "Success" in build_addon_zip.validate(out, blender_ext)


@pytest.mark.blender
def test_blenders_tool_validates_the_34_zip_and_refuses_a_bad_manifest(blender_ext, tmp_path):
    import build_addon_zip

    out = build_addon_zip.build(str(tmp_path / "x.zip"))
    build_addon_zip.validate(out, blender_ext)  # Install from Disk reads it in 4.2+
    # The tool is a real check: a manifest Blender would refuse makes the build fail.
    source = build_addon_zip.stage(str(tmp_path / "stage"))
    path = os.path.join(source, "blender_manifest.toml")
    text = open(path, encoding="utf-8").read()
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text.replace('tagline = "', 'tagline = "' + "x" * 64))
    with pytest.raises(build_addon_zip.BuildError, match="tagline"):
        build_addon_zip.validate(source, blender_ext)


def test_one_workers_rule_everywhere():
    # The core's limit (render() and the CLI check it) is the headless script's, which has to
    # write it out (it checks its arguments before Blender, in any Python), and the panel's.
    from raytree_core.algorithms.limits import MAX_WORKERS

    with open(os.path.join(REPO, "scripts", "render_blend.py"), encoding="utf-8") as fh:
        script = fh.read()
    assert f"MAX_WORKERS = {MAX_WORKERS}\n" in script
    with open(os.path.join(REPO, "addon", "props.py"), encoding="utf-8") as fh:
        props = fh.read()
    assert "max=limits.MAX_WORKERS" in props
