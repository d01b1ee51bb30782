"""The paper's polygons and the data precomputed for each (section 2).

Every polygon carries its vertices, the equation of its plane, its bounding sphere and its
material; the screen envelope depends on the camera and lives in camera.py. Polygons stay
polygons (n-gons): nothing here triangulates.

For vectorised tests the vertices are also kept in *buckets* of padded arrays: a polygon of k
vertices sits in the bucket of width K >= k, its last vertex repeated to fill the row. A repeated
vertex makes a zero-length edge, which no containment test counts, so padding changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EPS = np.finfo(np.float64).eps


@dataclass
class Bucket:
    width: int
    polygons: np.ndarray  # (m,) polygon indices in this bucket
    vertices: np.ndarray  # (m, width, 3) padded vertices


@dataclass
class Polygons:
    count: np.ndarray  # (P,) vertices per polygon
    offsets: np.ndarray  # (P + 1,) start of each polygon in `vertices`
    vertices: np.ndarray  # (sum(count), 3) vertices in polygon order
    normal: np.ndarray  # (P, 3) unit plane normal, right-handed with the vertex order
    centroid: np.ndarray  # (P, 3) the plane's reference point (mean of the vertices)
    center: np.ndarray  # (P, 3) bounding-sphere centre
    radius: np.ndarray  # (P,) bounding-sphere radius, inflated to stay conservative
    magnitude: np.ndarray  # (P,) largest |coordinate| of a vertex: scale of rounding errors
    material: np.ndarray  # (P,) material index
    face_id: np.ndarray  # (P,) the face's number in input order across meshes
    buckets: list[Bucket]
    bucket_of: np.ndarray  # (P,) which bucket
    slot: np.ndarray  # (P,) row within its bucket
    n_degenerate: int
    degenerate_faces: list[int]
    extent: float  # diagonal of the bounding box of all vertices

    def __len__(self) -> int:
        return len(self.count)

    @property
    def plane_d(self) -> np.ndarray:
        """d of the plane equation N.x = d."""
        return np.einsum("ij,ij->i", self.normal, self.centroid)

    def polygon_vertices(self, p: int) -> np.ndarray:
        return self.vertices[self.offsets[p] : self.offsets[p + 1]]

    @classmethod
    def from_meshes(cls, mesh_vertices, mesh_faces, mesh_materials) -> Polygons:
        """Flattens meshes into polygons; skips degenerate faces (counted, never drawn)."""
        counts, flat, mats = [], [], []
        base = 0
        for verts, faces, fmats in zip(mesh_vertices, mesh_faces, mesh_materials, strict=True):
            for face in faces:
                counts.append(len(face))
                flat.extend(i + base for i in face)
            mats.extend(fmats)
            base += len(verts)
        all_v = np.concatenate(mesh_vertices) if mesh_vertices else np.zeros((0, 3))
        all_v = all_v.reshape(-1, 3)
        count = np.array(counts, dtype=np.int64)
        material = np.array(mats, dtype=np.int64)
        face_id = np.arange(len(count), dtype=np.int64)
        verts = all_v[np.array(flat, dtype=np.int64)] if flat else np.zeros((0, 3))
        keep, normal, centroid = _planes(verts, count)
        degenerate = np.nonzero(~keep)[0]
        if len(degenerate):
            # Keep only the good faces; their face ids stay those of the input.
            vmask = np.repeat(keep, count)
            verts = verts[vmask]
            count, material, face_id = count[keep], material[keep], face_id[keep]
            normal, centroid = normal[keep], centroid[keep]
        offsets = np.concatenate([[0], np.cumsum(count)]).astype(np.int64)
        owner = np.repeat(np.arange(len(count)), count)
        # Bounding sphere: centroid and farthest vertex. Welzl's smallest sphere breaks on
        # cocircular and duplicated points (regular polygons are cocircular), and culling only
        # needs *an* enclosing sphere. Inflated by its own rounding error so it stays enclosing.
        if len(count):
            dist = np.linalg.norm(verts - centroid[owner], axis=1)
            radius = np.maximum.reduceat(dist, offsets[:-1])
            magnitude = np.maximum.reduceat(np.abs(verts).max(axis=1), offsets[:-1])
        else:
            radius = np.zeros(0)
            magnitude = np.zeros(0)
        radius = radius * (1 + 64 * EPS) + 64 * EPS * magnitude
        extent = float(np.linalg.norm(verts.max(axis=0) - verts.min(axis=0))) if len(verts) else 0.0
        buckets, bucket_of, slot = _make_buckets(verts, count, offsets)
        return cls(
            count=count,
            offsets=offsets,
            vertices=verts,
            normal=normal,
            centroid=centroid,
            center=centroid.copy(),
            radius=radius,
            magnitude=magnitude,
            material=material,
            face_id=face_id,
            buckets=buckets,
            bucket_of=bucket_of,
            slot=slot,
            n_degenerate=len(degenerate),
            degenerate_faces=[int(i) for i in degenerate],
            extent=extent,
        )


def _planes(verts: np.ndarray, count: np.ndarray):
    """Plane of each polygon: (keep mask, unit normal, centroid).

    Newell's method (the sum of edge cross products) is exact for planar polygons and a
    least-squares-like fit for slightly non-planar ones. It is taken about the centroid so that
    large coordinates (a scene far from the origin) do not swamp the small edge vectors.
    Newell's sum cancels for self-intersecting polygons (a symmetric bow-tie sums to zero), so
    where it is small against the polygon's unsigned area the plane comes from the vertices'
    principal axes instead. A polygon whose unsigned area is at rounding level is degenerate.
    """
    P = len(count)
    if P == 0:
        return np.zeros(0, bool), np.zeros((0, 3)), np.zeros((0, 3))
    offsets = np.concatenate([[0], np.cumsum(count)])
    starts = offsets[:-1]
    owner = np.repeat(np.arange(P), count)
    centroid = np.add.reduceat(verts, starts, axis=0) / count[:, None]
    rel = verts - centroid[owner]
    # In units of each polygon's own size, a power of two (so exactly): the squares below of
    # a polygon 1e-100 across underflow to 0 and would call it degenerate (docs/stability.md).
    size = np.maximum.reduceat(np.abs(rel).max(axis=1), starts)
    _, size_exp = np.frexp(np.where(size > 0, size, 1.0))
    rel = np.ldexp(rel, -size_exp[owner][:, None])
    nxt = np.arange(len(verts)) + 1
    ends = offsets[1:] - 1
    nxt[ends] = starts  # the edge from the last vertex closes the polygon
    cross = np.cross(rel, rel[nxt])
    newell = np.add.reduceat(cross, starts, axis=0)
    unsigned = np.add.reduceat(np.linalg.norm(cross, axis=1), starts)
    r2 = np.maximum.reduceat(np.einsum("ij,ij->i", rel, rel), starts)
    keep = unsigned > 256 * EPS * r2
    n_len = np.linalg.norm(newell, axis=1)
    normal = np.zeros((P, 3))
    good = keep & (n_len > 0.25 * unsigned)
    normal[good] = newell[good] / n_len[good, None]
    weak = np.nonzero(keep & ~good)[0]
    for p in weak:  # rare: self-intersecting polygons only
        pts = rel[starts[p] : offsets[p + 1]]
        _, _, vt = np.linalg.svd(pts, full_matrices=False)
        n = vt[-1]
        if np.dot(n, newell[p]) < 0:
            n = -n
        normal[p] = n / np.linalg.norm(n)
    return keep, normal, centroid


def _make_buckets(verts, count, offsets):
    P = len(count)
    # Exact widths for the common small polygons (3 to 8 vertices), powers of two above.
    pow2 = np.left_shift(1, np.ceil(np.log2(np.maximum(count, 1))).astype(np.int64))
    width_of = np.where(count <= 8, count, pow2)
    buckets = []
    bucket_of = np.zeros(P, dtype=np.int64)
    slot = np.zeros(P, dtype=np.int64)
    for b, width in enumerate(np.unique(width_of)):
        members = np.nonzero(width_of == width)[0]
        k = count[members]
        # Column j of row m holds vertex min(j, k_m - 1): the last vertex repeats as padding.
        col = np.minimum(np.arange(width)[None, :], (k - 1)[:, None])
        idx = offsets[members][:, None] + col
        buckets.append(Bucket(int(width), members, verts[idx]))
        bucket_of[members] = b
        slot[members] = np.arange(len(members))
    return buckets, bucket_of, slot
