"""The 3D viewport's own camera as the scene contract's camera, free of bpy (tested without
Blender, tests/addon/test_viewcam.py).

Blender gives the view as two matrices (``RegionView3D.view_matrix``, world to view, the view
looking down -Z with +Y up, and ``window_matrix``, the OpenGL projection of the region). The
projection holds everything Blender derives from the lens: outside camera view, the 3D view's
``lens`` on a 72 mm sensor (Blender's convention for the viewport: a 36 mm sensor at twice the
zoom), fitted to the region's larger side; in camera view, the scene camera's lens, sensor,
shift and the view's zoom and offset. So reading the projection gives the view the user sees,
in both cases, with no second copy of Blender's rules:

a point at view coordinates (x, y, -d) lands at NDC ``x_ndc = P00 x / d - P02``, while the
core's pixel ray is ``x / d = x_ndc tan(fov/2) + 2 shift_x tan(fov/2)``, so
``tan(fov/2) = 1 / P00`` and ``shift_x = P02 / 2``; likewise ``y / d = (y_ndc + P12) / P11`` is
``y_ndc tan(fov/2) H / W + 2 shift_y tan(fov/2)``, so ``shift_y = P12 P00 / (2 P11)`` (and
``P11 = P00 W / H`` for square pixels).
"""

from __future__ import annotations

import math


def view_camera(view_matrix, window_matrix, width, height):
    """The contract's camera (dict) of a perspective view: 4 x 4 matrices as rows (nested
    sequences), the region's size in pixels. Raises ValueError for an orthographic view, which
    the paper's camera (an eye point) cannot show."""
    p = [[float(v) for v in row] for row in window_matrix]
    if abs(p[3][3]) > 1e-12 or abs(p[3][2] + 1) > 1e-9:
        raise ValueError("an orthographic view: RayTree renders perspective views only")
    m = _rigid_inverse([[float(v) for v in row] for row in view_matrix])
    eye = [m[0][3], m[1][3], m[2][3]]
    forward = [-m[0][2], -m[1][2], -m[2][2]]
    up = [m[0][1], m[1][1], m[2][1]]
    p00, p02, p11, p12 = p[0][0], p[0][2], p[1][1], p[1][2]
    return {
        "eye": eye,
        "look_at": [e + f for e, f in zip(eye, forward, strict=True)],
        "up": up,
        "fov_deg": math.degrees(2 * math.atan(1 / p00)),
        "width": int(width),
        "height": int(height),
        "shift": [p02 / 2, p12 * p00 / (2 * p11)],
    }


def _rigid_inverse(m):
    """Inverse of a rotation + translation (a view matrix): the transposed rotation, and the
    translation rotated back."""
    r = [[m[j][i] for j in range(3)] for i in range(3)]
    t = [-sum(r[i][k] * m[k][3] for k in range(3)) for i in range(3)]
    return [r[0] + [t[0]], r[1] + [t[1]], r[2] + [t[2]], [0.0, 0.0, 0.0, 1.0]]


def view_key(view_matrix, window_matrix, width, height):
    """What makes one view differ from another: a changed key restarts the viewport render."""
    flat = tuple(
        round(float(v), 9) for rows in (view_matrix, window_matrix) for r in rows for v in r
    )
    return flat + (int(width), int(height))
