"""The observer: a perspective camera, its primary rays, and polygons' screen envelopes.

Pixel (row i, column j) is seen along the ray through its centre,
``x = ((j + 0.5) / W * 2 - 1) * tan(fov/2) + 2 * shift_x * tan(fov/2)`` along the camera's right
and ``y = (1 - (i + 0.5) / H * 2) * tan(fov/2) * H / W + 2 * shift_y * tan(fov/2)`` along its up;
row 0 is the top of the image. ``fov`` is the full horizontal angle; ``shift`` is in units of the
image width (Blender's shift_x/shift_y with a horizontal sensor fit).
"""

from __future__ import annotations

import numpy as np


class Camera:
    def __init__(self, eye, look_at, up, fov_deg, width, height, shift=(0.0, 0.0)):
        self.eye = np.asarray(eye, dtype=np.float64)
        self.look_at = np.asarray(look_at, dtype=np.float64)
        self.fov_deg = float(fov_deg)
        self.width = int(width)
        self.height = int(height)
        self.shift = np.asarray(shift, dtype=np.float64)
        f = self.look_at - self.eye
        self.forward = f / np.linalg.norm(f)
        r = np.cross(self.forward, np.asarray(up, dtype=np.float64))
        self.right = r / np.linalg.norm(r)
        self.up = np.cross(self.right, self.forward)
        self.tan_half = float(np.tan(np.radians(self.fov_deg) / 2))

    def screen_xy(self, rows, cols):
        """Image-plane coordinates (at distance 1) of pixel centres, or any fractional pixel."""
        rows = np.asarray(rows, dtype=np.float64)
        cols = np.asarray(cols, dtype=np.float64)
        t, W, H = self.tan_half, self.width, self.height
        x = ((cols + 0.5) / W * 2 - 1) * t + 2 * self.shift[0] * t
        y = (1 - (rows + 0.5) / H * 2) * t * H / W + 2 * self.shift[1] * t
        return x, y

    def directions(self, rows, cols) -> np.ndarray:
        """Unit directions of the primary rays through the given pixels' centres."""
        x, y = self.screen_xy(rows, cols)
        # Component by component (each a long array) rather than (N, 3) broadcasts: the same
        # operations in the same order, so the same numbers, twice as fast.
        a, b, c = (self.forward[k] + x * self.right[k] + y * self.up[k] for k in range(3))
        norm = np.sqrt(a * a + b * b + c * c)
        d = np.empty(x.shape + (3,))
        for k, comp in enumerate((a, b, c)):
            np.divide(comp, norm, out=d[..., k])
        return d

    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points to camera coordinates (right, up, forward)."""
        rel = np.asarray(points, dtype=np.float64) - self.eye
        return np.stack([rel @ self.right, rel @ self.up, rel @ self.forward], axis=-1)

    def pixel_coords(self, cam: np.ndarray):
        """Camera coordinates (z > 0) to fractional (row, col) pixel positions; inverse of
        screen_xy."""
        t, W, H = self.tan_half, self.width, self.height
        x = cam[..., 0] / cam[..., 2] - 2 * self.shift[0] * t
        y = cam[..., 1] / cam[..., 2] - 2 * self.shift[1] * t
        col = (x / t + 1) / 2 * W - 0.5
        row = (1 - y / (t * H / W)) / 2 * H - 0.5
        return row, col

    def near_plane(self, polygons) -> float:
        """A plane just in front of the eye, at a distance tiny against the scene's size:
        projecting at z -> 0 sends points to infinity."""
        if len(polygons.vertices) == 0:
            return 0.0
        scale = max(float(np.abs(polygons.vertices - self.eye).max()), 1e-300)
        return 1e-9 * scale

    def screen_vertices(self, polygons):
        """Projected vertices (row, col) of every polygon wholly in front of the eye, in the
        layout of polygons.buckets: (front mask (P,), list of (m, K, 2) arrays)."""
        z_near = self.near_plane(polygons)
        out = []
        front = np.zeros(len(polygons), dtype=bool)
        for bk in polygons.buckets:
            cam = self.to_camera(bk.vertices)
            ok = (cam[..., 2] > z_near).all(axis=1)
            front[bk.polygons] = ok
            proj = np.full(cam.shape[:2] + (2,), np.nan)
            proj[ok, :, 0], proj[ok, :, 1] = self.pixel_coords(cam[ok])
            out.append(proj)
        return front, out

    def envelopes(self, polygons):
        """Screen envelope of every polygon: inclusive pixel ranges (r0, r1, c0, c1).

        A polygon that crosses the plane of the eye is clipped to the part in front of it
        before projecting (a vertex behind the eye projects to the wrong side). Envelopes are
        widened by one pixel: they only choose candidate pixels, and the exact containment test
        decides, so a wider envelope costs a few tests and never changes the image.
        Polygons entirely behind the eye get an empty envelope (r0 > r1).
        """
        P = len(polygons)
        r0 = np.zeros(P, dtype=np.int64)
        r1 = np.full(P, -1, dtype=np.int64)
        c0 = np.zeros(P, dtype=np.int64)
        c1 = np.full(P, -1, dtype=np.int64)
        if P == 0:
            return r0, r1, c0, c1
        (rmin, rmax, cmin, cmax), visible = self._projected_bounds(polygons)
        H, W = self.height, self.width
        with np.errstate(invalid="ignore"):
            lo_r = np.clip(np.floor(rmin) - 1, 0, H - 1)
            hi_r = np.clip(np.ceil(rmax) + 1, 0, H - 1)
            lo_c = np.clip(np.floor(cmin) - 1, 0, W - 1)
            hi_c = np.clip(np.ceil(cmax) + 1, 0, W - 1)
        inside = visible & (rmax >= -1) & (rmin <= H) & (cmax >= -1) & (cmin <= W)
        r0[inside] = lo_r[inside]
        r1[inside] = hi_r[inside]
        c0[inside] = lo_c[inside]
        c1[inside] = hi_c[inside]
        return r0, r1, c0, c1

    def _projected_bounds(self, polygons):
        """Fractional pixel bounds (rmin, rmax, cmin, cmax) of every polygon's projection (of
        its part in front of the eye), and which polygons have any such part (visible)."""
        cam = self.to_camera(polygons.vertices)
        z = cam[:, 2]
        z_near = self.near_plane(polygons)
        starts = polygons.offsets[:-1]
        zmin = np.minimum.reduceat(z, starts)
        zmax = np.maximum.reduceat(z, starts)
        front = zmin > z_near
        # Polygons wholly in front: project every vertex, take the bounding box.
        rows = np.full(len(z), np.nan)
        cols = np.full(len(z), np.nan)
        ok = z > z_near
        rows[ok], cols[ok] = self.pixel_coords(cam[ok])
        fill_lo = np.where(ok, rows, np.inf)
        fill_hi = np.where(ok, rows, -np.inf)
        rmin = np.minimum.reduceat(fill_lo, starts)
        rmax = np.maximum.reduceat(fill_hi, starts)
        cmin = np.minimum.reduceat(np.where(ok, cols, np.inf), starts)
        cmax = np.maximum.reduceat(np.where(ok, cols, -np.inf), starts)
        # Polygons that cross the eye's plane: clip (Sutherland-Hodgman against z = z_near).
        crossing = np.nonzero(~front & (zmax > z_near))[0]
        for p in crossing:
            pc = _clip_near(cam[polygons.offsets[p] : polygons.offsets[p + 1]], z_near)
            rr, cc = self.pixel_coords(pc)
            rmin[p], rmax[p], cmin[p], cmax[p] = rr.min(), rr.max(), cc.min(), cc.max()
        visible = front.copy()
        visible[crossing] = True
        close = self._near_eye(polygons, np.nonzero(~front & (zmax > 0))[0], z_near)
        rmin[close], rmax[close], cmin[close], cmax[close] = -1, self.height, -1, self.width
        visible[close] = True
        return (rmin, rmax, cmin, cmax), visible

    def _near_eye(self, polygons, near, z_near):
        """Of the polygons ``near`` (not wholly in front of the near plane), those whose plane
        passes within reach of the eye: their envelope is the whole image.

        The clip leaves out a polygon's points closer to the eye than z_near (1e-9 of the
        scene's size); within the view they lie within a few z_near of the eye, so only a
        polygon whose plane passes that close to the eye can show them (an eye 1e-6 from a
        surface of a 1e3 scene: docs/stability.md). The exact test d, in ray space, decides
        each pixel.
        """
        if len(near) == 0:
            return near
        H, W = self.height, self.width
        reach = 4 * z_near * (1 + self.tan_half * (1 + H / W + 2 * np.abs(self.shift).sum()))
        gap = np.abs(
            np.einsum("ij,ij->i", polygons.normal[near], polygons.centroid[near] - self.eye)
        )
        return near[gap <= reach + 64 * np.finfo(np.float64).eps * polygons.magnitude[near]]


def _clip_near(pts: np.ndarray, z_near: float) -> np.ndarray:
    """The part of a polygon (camera coordinates) with z >= z_near."""
    out = []
    n = len(pts)
    for k in range(n):
        a, b = pts[k], pts[(k + 1) % n]
        ina, inb = a[2] >= z_near, b[2] >= z_near
        if ina:
            out.append(a)
        if ina != inb:
            s = (z_near - a[2]) / (b[2] - a[2])
            q = a + s * (b - a)
            q[2] = z_near
            out.append(q)
    return np.array(out)
