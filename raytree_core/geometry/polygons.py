"""The paper's polygons and the data precomputed for each (section 2).

Every polygon carries its vertices, the equation of its plane, its bounding sphere and its
material; the screen envelope depends on the camera and lives in camera.py. Planar polygons
stay polygons (n-gons). The paper's polygons are planar, so a face whose vertices leave its plane
by more than PLANARITY_TOLERANCE of its size is split into triangles (``_split``), every piece
keeping the face's input number (``face_id``).

For vectorised tests the vertices are also kept in *buckets* of padded arrays: a polygon of k
vertices sits in the bucket of width K >= k, its last vertex repeated to fill the row. A repeated
vertex makes a zero-length edge, which no containment test counts, so padding changes nothing.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

EPS = np.finfo(np.float64).eps
# A face whose vertices leave its (Newell) plane by more than this fraction of its radius (the
# bounding-sphere radius, centroid to farthest vertex) is split into triangles. Why 1e-6: hit
# points lie on the plane, so a non-planar face puts them up to that far off the surface its
# neighbours meet, and a shadow or reflected ray leaving such a point can be stopped by the
# neighbour (the black pixels of a scanned mesh). The band of pixels this can touch next to an
# edge is the deviation over tan(angle of the ray), so at 1e-6 of the polygon it is below a
# pixel for any polygon under a million pixels across. And it is far above the rounding of
# Blender's float32 coordinates (2^-24 = 6e-8 of their magnitude), so a face that is planar in
# Blender stays whole (docs/scene-format.md, "Choices where the paper is silent").
PLANARITY_TOLERANCE = 1e-6


@dataclass
class Bucket:
    width: int
    polygons: np.ndarray  # (m,) polygon indices in this bucket
    vertices: np.ndarray  # (m, width, 3) padded vertices
    corner_normals: np.ndarray | None = None  # (m, width, 3) padded like the vertices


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
    n_split: int = 0  # faces split into triangles for leaving their plane
    smooth: np.ndarray | None = None  # (P,) shaded with interpolated corner normals (normals.py)
    uvs: np.ndarray | None = None  # (sum(count), 2) corner UVs in `vertices` order (textures.py)
    mesh_id: np.ndarray | None = None  # (P,) the input mesh (object) of each polygon

    def __len__(self) -> int:
        return len(self.count)

    @property
    def plane_d(self) -> np.ndarray:
        """d of the plane equation N.x = d."""
        return np.einsum("ij,ij->i", self.normal, self.centroid)

    def polygon_vertices(self, p: int) -> np.ndarray:
        return self.vertices[self.offsets[p] : self.offsets[p + 1]]

    @classmethod
    def from_meshes(
        cls, mesh_vertices, mesh_faces, mesh_materials, corner_normals=None, smooth=None, uvs=None
    ) -> Polygons:
        """Flattens meshes into polygons; skips degenerate faces (counted, never drawn) and
        splits non-planar ones into triangles (counted in ``n_split``).

        ``corner_normals`` (one (corners, 3) unit array or None per mesh, corners in the faces'
        order) and ``smooth`` (one bool per face per mesh) give the shading normals of
        geometry/normals.py; without them every polygon is flat. ``uvs`` (one (corners, 2) array
        or None per mesh) follow the corners as the normals do, through the split too.
        """
        count, flat, material = _flatten(mesh_vertices, mesh_faces, mesh_materials)
        all_v = np.concatenate(mesh_vertices) if mesh_vertices else np.zeros((0, 3))
        verts = all_v.reshape(-1, 3)[flat] if len(flat) else np.zeros((0, 3))
        face_id = np.arange(len(count), dtype=np.int64)
        normals, smooth_face = _corner_data(corner_normals, smooth, mesh_faces, count)
        normals, n_cols = _with_uvs(normals, uvs, mesh_faces)
        keep, normal, centroid = _planes(verts, count)
        degenerate = np.nonzero(~keep)[0]
        # Keep only the good faces; their face ids stay those of the input.
        per_polygon = (material, face_id, normal, centroid)
        count, verts, normals, per_polygon = _select(keep, count, verts, normals, per_polygon)
        material, face_id, normal, centroid = per_polygon
        bent = _non_planar(verts, count, normal, centroid)
        n_split = int(np.count_nonzero(bent))
        if n_split:
            count, verts, normals, per_polygon = _split_bent(
                count, verts, normals, per_polygon, bent
            )
            material, face_id, normal, centroid = per_polygon
        normals, uvs = _without_uvs(normals, n_cols)
        offsets = np.concatenate([[0], np.cumsum(count)]).astype(np.int64)
        radius, magnitude = _spheres(verts, count, offsets, centroid)
        extent = float(np.linalg.norm(verts.max(axis=0) - verts.min(axis=0))) if len(verts) else 0.0
        normals = _oriented(normals, count, offsets, normal)
        buckets, bucket_of, slot = _make_buckets(verts, count, offsets, normals)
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
            n_split=n_split,
            smooth=None if smooth_face is None else smooth_face[face_id],
            uvs=uvs,
            # (through face_id, so the triangles of a split face keep their mesh)
            mesh_id=np.repeat(np.arange(len(mesh_faces)), [len(f) for f in mesh_faces])[face_id],
        )


def _flatten(mesh_vertices, mesh_faces, mesh_materials):
    """(vertices per face, corner -> index into all meshes' vertices, material per face)."""
    # (fromiter over the chained faces: a Python loop per corner took 0.09 s of the 70k scan's
    # load, this 0.02 s)
    counts, flat, mats = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    base = 0
    for verts, faces, fmats in zip(mesh_vertices, mesh_faces, mesh_materials, strict=True):
        count = np.fromiter(map(len, faces), dtype=np.int64, count=len(faces))
        corners = np.fromiter(itertools.chain.from_iterable(faces), np.int64, int(count.sum()))
        counts.append(count)
        flat.append(corners + base)
        mats.append(np.asarray(fmats, dtype=np.int64).reshape(-1))
        base += len(verts)
    return np.concatenate(counts), np.concatenate(flat), np.concatenate(mats)


def _corner_data(corner_normals, smooth, mesh_faces, count):
    """All meshes' corner normals in one (corners, 3) array and the smooth flag of every input
    face, or (None, None) when no mesh has corner normals (every polygon flat). A mesh without
    them gets zeros, never read: its faces are flat."""
    if corner_normals is None or all(c is None for c in corner_normals):
        return None, None
    normals = np.concatenate(
        [
            np.zeros((sum(map(len, faces)), 3))
            if c is None
            else np.asarray(c, dtype=np.float64).reshape(-1, 3)
            for c, faces in zip(corner_normals, mesh_faces, strict=True)
        ]
    )
    flags = np.concatenate([np.asarray(f, dtype=bool) for f in smooth]) if smooth else None
    if flags is None or len(normals) != int(count.sum()):
        raise ValueError("corner normals and smooth flags must cover every face's corners")
    return normals, flags


def _split_bent(count, verts, normals, per_polygon, bent):
    """The polygons with the ``bent`` ones split into triangles (``_split``): their counts,
    vertices, corner data and (material, face id, normal, centroid), as ``_select`` returns."""
    material, face_id, normal, _ = per_polygon
    corner, count, source = _split(verts, count, normal, bent)
    verts = verts[corner]
    normals = None if normals is None else normals[corner]
    keep, normal, centroid = _planes(verts, count)
    # A sliver triangle of zero area covers nothing: dropped without a word.
    per_polygon = (material[source], face_id[source], normal, centroid)
    return _select(keep, count, verts, normals, per_polygon)


def _with_uvs(normals, corner_uvs, mesh_faces):
    """The corners' UVs ride along with the normals, as two more columns, so that whatever
    selects or splits corners keeps them together. Returns (the corner normals with the UVs,
    the normals' column count: 3, or 0 without normals); the normals alone when no mesh has
    UVs (zeros for a mesh without them: its UVs are (0, 0), as Blender reads a missing map)."""
    n_cols = 0 if normals is None else 3
    if corner_uvs is None or all(u is None for u in corner_uvs):
        return normals, n_cols
    uvs = np.concatenate(
        [
            np.zeros((sum(map(len, faces)), 2)) if u is None else np.asarray(u, np.float64)
            for u, faces in zip(corner_uvs, mesh_faces, strict=True)
        ]
    ).reshape(-1, 2)
    return (uvs if normals is None else np.hstack([normals, uvs])), n_cols


def _without_uvs(corners, n_cols):
    """_with_uvs undone: (corner normals or None, corner UVs or None)."""
    if corners is None or corners.shape[1] == n_cols:
        return corners, None
    return (corners[:, :n_cols] if n_cols else None), corners[:, n_cols:]


def _select(keep, count, verts, normals, per_polygon):
    """The kept polygons' counts, vertices, corner normals and ``per_polygon`` arrays."""
    if keep.all():
        return count, verts, normals, per_polygon
    vmask = np.repeat(keep, count)
    normals = None if normals is None else normals[vmask]
    return count[keep], verts[vmask], normals, tuple(a[keep] for a in per_polygon)


def _spheres(verts, count, offsets, centroid):
    """(radius, magnitude) of each polygon's bounding sphere about its centroid."""
    if not len(count):
        return np.zeros(0), np.zeros(0)
    owner = np.repeat(np.arange(len(count)), count)
    # Bounding sphere: centroid and farthest vertex. Welzl's smallest sphere breaks on
    # cocircular and duplicated points (regular polygons are cocircular), and culling only
    # needs *an* enclosing sphere. Inflated by its own rounding error so it stays enclosing.
    dist = np.linalg.norm(verts - centroid[owner], axis=1)
    radius = np.maximum.reduceat(dist, offsets[:-1])
    magnitude = np.maximum.reduceat(np.abs(verts).max(axis=1), offsets[:-1])
    return radius * (1 + 64 * EPS) + 64 * EPS * magnitude, magnitude


def _oriented(normals, count, offsets, normal):
    """Corner normals turned, polygon by polygon, to the side of its plane they point to on
    average: a mirrored instance reverses the vertex order but not Blender's normals, and the
    shading normal is flipped to the ray's side as the plane's normal is (normals.py)."""
    if normals is None or not len(count):
        return normals
    owner = np.repeat(np.arange(len(count)), count)
    side = np.add.reduceat(np.einsum("ij,ij->i", normals, normal[owner]), offsets[:-1])
    return np.where((side < 0)[owner, None], -normals, normals)


def _non_planar(verts, count, normal, centroid) -> np.ndarray:
    """Polygons whose vertices leave their plane by more than PLANARITY_TOLERANCE of their
    radius (triangles never do)."""
    if not len(count):
        return np.zeros(0, dtype=bool)
    starts = np.concatenate([[0], np.cumsum(count)[:-1]])
    owner = np.repeat(np.arange(len(count)), count)
    rel = verts - centroid[owner]
    off = np.abs(np.einsum("ij,ij->i", rel, normal[owner]))
    deviation = np.maximum.reduceat(off, starts)
    radius = np.maximum.reduceat(np.linalg.norm(rel, axis=1), starts)
    return (count > 3) & (deviation > PLANARITY_TOLERANCE * radius)


def _split(verts, count, normal, bent):
    """Non-planar polygons split into triangles, each in the place of its polygon.

    Returns (corner: index into ``verts`` of every new corner, the new counts, the source
    polygon of every new polygon). The triangles come from ear clipping in the polygon's
    (Newell) plane, which holds for concave polygons too (``_ear_clip``).
    """
    P = len(count)
    offsets = np.concatenate([[0], np.cumsum(count)])
    pieces = np.where(bent, count - 2, 1)
    source = np.repeat(np.arange(P), pieces)
    new_count = np.where(bent[source], 3, count[source])
    first = np.concatenate([[0], np.cumsum(pieces)[:-1]])
    # Triangles of the bent polygons: local corners, (k - 2) x 3 per polygon, in one flat list.
    tri_start = np.zeros(P, dtype=np.int64)
    tri_start[bent] = np.concatenate([[0], np.cumsum(3 * (count[bent] - 2))[:-1]])
    local = np.zeros(int(np.sum(3 * (count[bent] - 2))), dtype=np.int64)
    for k in np.unique(count[bent]):
        members = np.nonzero(bent & (count == k))[0]
        pts = verts[offsets[members][:, None] + np.arange(k)]
        tris = _ear_clip(pts, normal[members])
        where = tri_start[members][:, None] + np.arange(3 * (k - 2))
        local[where] = tris.reshape(len(members), -1)
    owner = np.repeat(np.arange(len(new_count)), new_count)
    j = np.arange(int(new_count.sum())) - np.concatenate([[0], np.cumsum(new_count)[:-1]])[owner]
    p = source[owner]
    piece = owner - first[p]
    corner = np.where(bent[p], 0, j)
    at = np.nonzero(bent[p])[0]
    corner[at] = local[tri_start[p[at]] + 3 * piece[at] + j[at]]
    return offsets[p] + corner, new_count, source


def _ear_clip(pts: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Triangles (m, k - 2, 3) of local corner indices of m polygons of k vertices each.

    Each step cuts, from every polygon at once, the ear (a convex corner whose triangle holds no
    other remaining vertex) with the shortest new diagonal, the lowest corner on a tie, as
    triangle (previous, ear, next); the last three corners, in order, are the last triangle.
    For a quad that is the shorter diagonal (Blender's "Shortest Diagonal"). Where rounding
    leaves no ear, the shortest diagonal of any remaining corner is cut.
    """
    m, k = pts.shape[:2]
    u = np.cross(normal, np.where(np.abs(normal[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(normal, u)  # (u, w, normal) right-handed: the polygon runs counter-clockwise
    rel = pts - pts.mean(axis=1, keepdims=True)
    xy = np.stack([np.einsum("mkj,mj->mk", rel, u), np.einsum("mkj,mj->mk", rel, w)], axis=-1)
    rows = np.arange(m)[:, None]
    active = np.ones((m, k), dtype=bool)
    tris = np.empty((m, k - 2, 3), dtype=np.int64)
    for step in range(k - 3):
        prev, nxt = _neighbours(active)
        a, b, c = xy[rows, prev], xy, xy[rows, nxt]
        convex = _cross2(b - a, c - b) > 0
        length = np.sum((c - a) ** 2, axis=-1)
        ear = active & convex & _empty(xy, active, prev, nxt, a, b, c)
        score = np.where(ear, length, np.inf)
        none = ~ear.any(axis=1)
        score[none] = np.where(active[none], length[none], np.inf)
        i = np.argmin(score, axis=1)
        r = np.arange(m)
        tris[:, step] = np.stack([prev[r, i], i, nxt[r, i]], axis=1)
        active[r, i] = False
    tris[:, k - 3] = np.nonzero(active)[1].reshape(m, 3)
    return tris


def _neighbours(active):
    """The previous and next remaining corner of every corner, cyclically."""
    m, k = active.shape
    ar = np.arange(k)
    low = np.where(active, ar, -1)
    before = np.maximum.accumulate(np.concatenate([low - k, low], axis=1), axis=1)
    high = np.where(active, ar, 2 * k + 1)
    after = np.minimum.accumulate(np.concatenate([high, high + k], axis=1)[:, ::-1], axis=1)
    prev = before[:, k - 1 : 2 * k - 1] % k
    nxt = after[:, ::-1][:, 1 : k + 1] % k
    return prev, nxt


def _cross2(p, q):
    return p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0]


def _empty(xy, active, prev, nxt, a, b, c):
    """Whether the triangle (a, b, c) of each corner holds no other remaining corner (on its
    edges included): (m, k) from (m, k, k) point-in-triangle tests."""
    k = xy.shape[1]
    p = xy[:, None, :, :]  # the other corners, along the last corner axis
    A, B, C = a[:, :, None, :], b[:, :, None, :], c[:, :, None, :]
    inside = (
        (_cross2(B - A, p - A) >= 0) & (_cross2(C - B, p - B) >= 0) & (_cross2(A - C, p - C) >= 0)
    )
    ar = np.arange(k)
    own = (ar[None, None, :] == prev[:, :, None]) | (ar[None, None, :] == nxt[:, :, None])
    own |= ar[None, None, :] == ar[None, :, None]
    return ~np.any(inside & active[:, None, :] & ~own, axis=2)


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


def _make_buckets(verts, count, offsets, corner_normals=None):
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
        padded = None if corner_normals is None else corner_normals[idx]
        buckets.append(Bucket(int(width), members, verts[idx], padded))
        bucket_of[members] = b
        slot[members] = np.arange(len(members))
    return buckets, bucket_of, slot
