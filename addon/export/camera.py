"""The scene's camera -> the contract's camera (docs/addon.md, "Camera").

Only a perspective camera with square pixels renders faithfully; anything else is an
ExportError with one line that says what to change.
"""

from __future__ import annotations

from ..mapping import ExportError, camera_fov_and_shift, matrix4, render_size, unit


def _perspective_camera(scene):
    """The scene's camera object, checked to be a perspective camera."""
    cam_obj = scene.camera
    if cam_obj is None:
        raise ExportError(f"scene '{scene.name}': has no active camera (set Scene > Camera)")
    if cam_obj.type != "CAMERA":
        raise ExportError(
            f"camera '{cam_obj.name}': the scene's camera is a {cam_obj.type.lower()}, "
            "not a camera object"
        )
    if cam_obj.data.type != "PERSP":
        kind = {"ORTHO": "orthographic", "PANO": "panoramic"}.get(cam_obj.data.type)
        raise ExportError(
            f"camera '{cam_obj.name}': {kind or cam_obj.data.type} cameras are not supported "
            "(RayTree renders perspective cameras only)"
        )
    return cam_obj


def _image_size(scene):
    """The rendered (width, height); non-square pixels are refused."""
    render = scene.render
    if abs(render.pixel_aspect_x - render.pixel_aspect_y) > 1e-6:
        raise ExportError(
            f"scene '{scene.name}': pixel aspect {render.pixel_aspect_x:g}:"
            f"{render.pixel_aspect_y:g} is not supported (RayTree renders square pixels)"
        )
    return render_size(render.resolution_x, render.resolution_y, render.resolution_percentage)


def export_camera(scene):
    """The contract's camera dict: eye, look_at one unit along the view, up, horizontal fov,
    image size and shift (Blender's camera looks down its -Z with +Y up)."""
    cam_obj = _perspective_camera(scene)
    width, height = _image_size(scene)
    cam = cam_obj.data
    fov, shift = camera_fov_and_shift(
        cam.lens,
        cam.sensor_width,
        cam.sensor_height,
        cam.sensor_fit,
        width,
        height,
        (cam.shift_x, cam.shift_y),
    )
    m = matrix4(cam_obj.matrix_world)
    eye = m[:3, 3]
    forward = unit(-m[:3, 2], f"camera '{cam_obj.name}'")
    up = unit(m[:3, 1], f"camera '{cam_obj.name}'")
    return {
        "eye": eye.tolist(),
        "look_at": (eye + forward).tolist(),
        "up": up.tolist(),
        "fov_deg": fov,
        "width": width,
        "height": height,
        "shift": shift,
    }
