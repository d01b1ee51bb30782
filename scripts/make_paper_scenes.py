"""Builds the eight scenes of the paper's Table 3 (da Cunha & Freitas 1987) in code, and writes
each as scene JSON and as a .blend file:

    python scripts/make_paper_scenes.py [--out DIR] [--no-blend] [--blender EXE]
    python scripts/make_paper_scenes.py --fit          # re-derive the cameras' fields of view
    python scripts/make_paper_scenes.py --check        # A's primary rays at 1024x768 vs the paper

writes ``DIR/paper_scene_<k>.json`` (default DIR: blend_samples/) and then, through Debian's
Blender 3.4 (``blender -b --factory-startup --python`` this same file), ``paper_scene_<k>.blend``
from those JSON files (a file saved by 3.4 opens in 3.4 and in 5.0).

Each scene matches one row of Table 3: the same number of polygons (n-gons where natural), the
same lights (a point and a spot; three points in scenes 7 and 8), the same tree depth, and a
camera whose field of view makes Algorithm A shoot, at 1024x768, within 5% of the paper's number
of rays (the paper counts primary rays: see docs/paper-tables.md). The scenes are built by
raytree_core/analysis/paper_scenes.py, whose fields of view ``FOV`` were found by ``--fit``
(bisection on the covered pixel count, with raytree_core's own primary visibility); the build
itself is plain arithmetic, so the same files come out on every machine.

Reading of the paper's "Nivel da ART": the number of levels of the ray tree, counting the primary
hit as level 1, which is the contract's ``max_depth`` (1 = primary hit alone, 2 = one generation
of reflected and transmitted rays). So level 2 -> max_depth 2, level 3 -> max_depth 3.

The scenes (black background, objects lit by the paper's kinds of lamps):
  1  91 polygons: a glass cube, a mirror octagonal prism and two pyramids on an 8x8 checkerboard.
  2 102 polygons: a dodecahedron, a glass icosahedron and a cube on a 7x8 checkerboard before a
     mirror wall of eight panels.
  3  88 polygons: eleven hexagonal columns (glass, mirror, plastic) in a ring, small in the frame.
  4 648 polygons: a glass sphere of 432 facets over a 12x18 checkerboard, small in the frame.
  5   5 polygons: a floor, a mirror, a glass hexagon, a pentagon and a triangle.
  6  10 polygons: a floor, a mirror, a glass cube, an octagon and a triangle.
  7 scene 4 under three point lamps.
  8 scene 7 with one more level of the ray tree.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

from raytree_core.analysis.paper_scenes import (  # noqa: E402
    PAPER,
    TOLERANCE,
    build,
    fit_fov,
    material_slots,
    polygon_count,
    primary_rays,
    scene_numbers,
)
from raytree_core.io.cliutil import OneLineParser, UsageError, error, os_error  # noqa: E402

PROG = "make_paper_scenes.py"
DEFAULT_OUT = os.path.join(REPO, "blend_samples")


# ---------------------------------------------------------------- .blend (inside Blender)


def _blend_material(bpy, entry):
    mat = bpy.data.materials.new(entry["name"])
    color = entry["color"]
    mat.diffuse_color = (*color, 1.0)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    node = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    glass = entry["kt"] > 0
    mirror = entry["ks"] >= 0.5 and not glass
    values = {
        "Base Color": (*color, 1.0),
        "Metallic": 1.0 if mirror else 0.0,
        "Roughness": 0.02 if (mirror or glass) else 0.45,
        "IOR": entry["ior"] if glass else 1.45,
        "Transmission Weight|Transmission": entry["kt"] if glass else 0.0,
    }
    for names, value in values.items():
        for sock in names.split("|"):
            if node.inputs.get(sock) is not None:
                node.inputs[sock].default_value = value
                break
    # RayTree's own coefficients (the add-on's material.raytree, "Override" on): the paper's
    # values exactly, whatever the mapping from the Principled BSDF would give.
    mat["raytree"] = {
        "use_override": 1,
        **{k: float(entry[k]) for k in ("ka", "kd", "ks", "shininess", "kt", "ior")},
    }
    return mat


def _look_matrix(Matrix, eye, forward, up):
    """A world matrix whose -Z looks along forward with +Y as near ``up`` as possible."""
    import math as _m

    def norm(v):
        n = _m.sqrt(sum(c * c for c in v))
        return [c / n for c in v]

    f = norm(forward)
    r = norm(
        [f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]]
    )
    u = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]]
    z = [-c for c in f]
    return Matrix(
        (
            (r[0], u[0], z[0], eye[0]),
            (r[1], u[1], z[1], eye[1]),
            (r[2], u[2], z[2], eye[2]),
            (0.0, 0.0, 0.0, 1.0),
        )
    )


def _blend_meshes(bpy, sc, scene) -> None:
    """One object a mesh, its n-gons kept, with a slot for each material its faces use."""
    mats = [_blend_material(bpy, e) for e in scene["materials"]]
    for entry in scene["meshes"]:
        data = bpy.data.meshes.new(entry["name"])
        data.from_pydata(
            [tuple(v) for v in entry["vertices"]], [], [tuple(f) for f in entry["faces"]]
        )
        used, indices = material_slots(entry)
        for g in used:
            data.materials.append(mats[g])
        data.polygons.foreach_set("material_index", indices)
        data.update()
        obj = bpy.data.objects.new(entry["name"], data)
        sc.collection.objects.link(obj)


def _blend_lights(bpy, Matrix, sc, lights) -> None:
    for i, lt in enumerate(lights):
        kind = {"point": "POINT", "spot": "SPOT"}[lt["type"]]
        name = f"{lt['type']} {i + 1}"
        light = bpy.data.lights.new(name, kind)
        light.color = lt["color"]
        light.energy = 1000.0 * lt["intensity"]  # the add-on's 1000 W = intensity 1
        light.shadow_soft_size = 0.0  # the paper's hard shadows
        obj = bpy.data.objects.new(name, light)
        if kind == "SPOT":
            light.spot_size = math.radians(lt["angle_deg"])
            light.spot_blend = lt["blend"]
            obj.matrix_world = _look_matrix(Matrix, lt["position"], lt["direction"], [0, 0, 1])
        else:
            obj.location = lt["position"]
        sc.collection.objects.link(obj)


def _blend_camera(bpy, Matrix, sc, cam) -> None:
    """Horizontal sensor fit: fov_deg is the full horizontal angle."""
    data = bpy.data.cameras.new("Camera")
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = 36.0
    data.lens = 18.0 / math.tan(math.radians(cam["fov_deg"]) / 2)
    data.clip_start, data.clip_end = 0.01, 1000.0
    obj = bpy.data.objects.new("Camera", data)
    forward = [cam["look_at"][i] - cam["eye"][i] for i in range(3)]
    obj.matrix_world = _look_matrix(Matrix, cam["eye"], forward, cam["up"])
    sc.collection.objects.link(obj)
    sc.camera = obj


def write_blend(scene: dict, path: str) -> None:
    """Saves a contract scene as a .blend: one mesh object per mesh (n-gons kept), point and
    spot lamps, the camera (horizontal sensor fit: fov_deg is the full horizontal angle)."""
    import bpy
    from mathutils import Matrix

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0  # no .blend1 beside the file
    sc = bpy.context.scene
    sc.name = scene["name"]
    sc.render.resolution_x = scene["camera"]["width"]
    sc.render.resolution_y = scene["camera"]["height"]
    sc.render.resolution_percentage = 100
    world = bpy.data.worlds.new("World")
    world.color = scene["background"]
    sc.world = world
    # RayTree's scene settings (the add-on's scene.raytree), stored as its properties are.
    sc["raytree"] = {
        "max_depth": int(scene["max_depth"]),
        "mesh": 4,
        "ambient": [float(c) for c in scene["ambient"]],
        "background": [float(c) for c in scene["background"]],
        "world_source": 1,  # Custom: the paper's own ambient and background, not the world's
        "glass_depth": False,  # the paper's tree depth (Table 3's), even for its glass
    }
    sc["raytree_description"] = scene["description"]
    _blend_meshes(bpy, sc, scene)
    _blend_lights(bpy, Matrix, sc, scene["lights"])
    _blend_camera(bpy, Matrix, sc, scene["camera"])
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)


def blender_main(argv) -> int:
    """Inside Blender: every paper_scene_<k>.json of --out to paper_scene_<k>.blend."""
    p = argparse.ArgumentParser(prog="make_paper_scenes.py (in Blender)")
    p.add_argument("--blend-only", action="store_true")
    p.add_argument("--out", default=DEFAULT_OUT)
    p.add_argument("--scenes", default="")
    args = p.parse_args(argv)
    wanted = scene_numbers(args.scenes)
    for k in wanted:
        src = os.path.join(args.out, f"paper_scene_{k}.json")
        with open(src, encoding="utf-8") as fh:
            scene = json.load(fh)
        dst = os.path.join(os.path.abspath(args.out), f"paper_scene_{k}.blend")
        write_blend(scene, dst)
        print(f"make_paper_scenes: wrote {dst}", file=sys.stderr)
    return 0


# ---------------------------------------------------------------- command line


def write_json(scene: dict, path: str) -> None:
    """Through a temporary file beside ``path`` (the core's writer): never a half-written scene."""
    from raytree_core.io.imageio import write_text

    write_text(path, json.dumps(scene, indent=1) + "\n")


def _parser() -> OneLineParser:
    p = OneLineParser(
        description="Build the eight scenes of the paper's Table 3 (JSON and .blend)."
    )
    p.add_argument("--out", default=DEFAULT_OUT, help="output folder (default blend_samples/)")
    p.add_argument("--scenes", default="", help="comma-separated scene numbers (default all)")
    p.add_argument("--no-blend", action="store_true", help="write the JSON files only")
    p.add_argument("--blender", default="blender", help="Blender 3.4 executable for the .blend")
    p.add_argument(
        "--fit",
        action="store_true",
        help="print the fields of view that match "
        "the paper's rays_A (the FOV table of this script) and exit",
    )
    p.add_argument(
        "--check",
        action="store_true",
        help="print A's primary rays at 1024x768 beside the paper's and exit",
    )
    return p


def fit(wanted) -> int:
    for k in wanted:
        fov, rays = fit_fov(k)
        dev = 100 * (rays / PAPER[k]["rays_A"] - 1)
        print(f"    {k}: {fov},  # {rays} primary rays ({dev:+.2f}% of the paper's)")
    return 0


def check(wanted) -> int:
    bad = 0
    for k in wanted:
        rays = primary_rays(build(k))
        dev = rays / PAPER[k]["rays_A"] - 1
        bad += abs(dev) > TOLERANCE
        print(
            f"scene {k}: {polygon_count(build(k))} polygons, A's primary rays {rays} "
            f"(paper {PAPER[k]['rays_A']}, {100 * dev:+.2f}%)"
        )
    return 1 if bad else 0


def blends(args) -> None:
    """The .blend files, written by Blender 3.4 running this file on the JSON just written."""
    exe = shutil.which(args.blender)
    if exe is None:
        raise UsageError(
            f"cannot find Blender ('{args.blender}'): the JSON files are written; install "
            "Debian's blender (3.4) or pass --blender EXE, or --no-blend"
        )
    cmd = [exe, "-b", "--factory-startup", "--python-exit-code", "1"]
    cmd += ["--python", os.path.abspath(__file__), "--", "--blend-only"]
    cmd += ["--out", os.path.abspath(args.out)]
    if args.scenes:
        cmd += ["--scenes", args.scenes]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["(no output)"]
        raise UsageError(f"Blender failed ({proc.returncode}): {tail[0]}")
    sys.stderr.write(
        "".join(line + "\n" for line in proc.stderr.splitlines() if "make_paper_scenes" in line)
    )


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        wanted = scene_numbers(args.scenes)
        if args.fit:
            return fit(wanted)
        if args.check:
            return check(wanted)
        os.makedirs(args.out, exist_ok=True)
        for k in wanted:
            path = os.path.join(args.out, f"paper_scene_{k}.json")
            write_json(build(k), path)
            print(f"make_paper_scenes: wrote {path}", file=sys.stderr)
        if not args.no_blend:
            blends(args)
        return 0
    except UsageError as exc:
        return error(PROG, exc)
    except OSError as exc:
        return os_error(PROG, exc)


def _in_blender() -> bool:
    try:
        import bpy  # noqa: F401
    except ImportError:
        return False
    return "--blend-only" in sys.argv


if __name__ == "__main__":
    if _in_blender():
        argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
        try:
            code = blender_main(argv)
        except (UsageError, OSError) as exc:
            code = error(PROG, exc)
        sys.exit(code)
    sys.exit(main())
