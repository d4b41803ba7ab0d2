"""Line pieces from the tessellation: where the strokes place contour lines.

The edge pass sees pixels only.  Where a surface ends it knows which pixel centres the mesh
covers, not where between the last covered centre and the first uncovered one the line lies,
and at a silhouette that curls within a pixel (a lid's rolled rim) its extrapolation of n . v
has too few samples.  The mesh knows both lines:

- the open boundary, the triangle edges that belong to one triangle, and the sharp seams, the
  edges two surfaces share at an angle (`boundary_segments`), each divided in parameter space and evaluated on its surface, so the pieces follow the boundary
  curve rather than the tessellation's chord;
- the smooth contour (Hertzmann and Zorin 2000), the zero set of g = n . (eye - p) with the
  exact vertex normals interpolated over each triangle (`contour_segments`): on every triangle
  whose vertices' g differ in sign, the zeros on its two sign-changing edges, each lifted off
  the flat triangle onto the curved surface by the halved Phong sagitta (the G-buffer's own
  correction, shaders/gbuffer_packed.frag).

The renderer's pieces pass (shaders/contours.comp finds the contour on the GPU, shaders/
pieces.comp moves each contour crossing onto the piece that crosses its pair, line_pieces.glsl;
numpy mirrors: `contour_segments` and `edges.refine_crossings`) leaves the masks alone.

Edges are matched by position, so the seams that the tessellator welds (bitwise-equal shared
vertices between surfaces, and a closed surface's own seam) are not boundaries; positions are
compared after rounding to 1e-9 of the model's size, which joins seam vertices that a closed
surface evaluates a rounding error apart.
"""
from __future__ import annotations

import numpy as np

SUBDIVIDE = 4  # pieces per boundary edge: a chord within tol_px / 16 of the curve
SHARP_COS = 0.985  # seams between surfaces whose normals turn by more than arccos of this (10 deg) are lines


def boundary_edges(mesh, sharp_cos: float = SHARP_COS) -> np.ndarray:
    """Vertex index pairs (n, 2) of the mesh's open boundary and sharp seams: the triangle edges
    that belong to exactly one triangle (matched by rounded position), and those shared by two
    triangles of different surfaces whose vertex normals at the edge's ends turn by more than
    arccos(sharp_cos) (a B-rep edge between faces that `seams.close_seams` joined; once each);
    zero-length edges (collapsed poles) left out."""
    tri = np.asarray(mesh.triangles, np.int64)
    if len(tri) == 0:
        return np.zeros((0, 2), np.int64)
    P = np.asarray(mesh.positions, np.float64)
    scale = float(np.max(np.ptp(P, axis=0))) or 1.0
    q = np.round(P / (scale * 1e-9)).astype(np.int64)
    _, pid = np.unique(q, axis=0, return_inverse=True)
    pid = pid.ravel()
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    a, b = pid[e[:, 0]], pid[e[:, 1]]
    keep = a != b
    e, a, b = e[keep], a[keep], b[keep]
    key = np.minimum(a, b) * (int(pid.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    start = np.r_[True, ks[1:] != ks[:-1]]
    grp = np.cumsum(start) - 1
    cnt = np.bincount(grp)
    first = order[start]
    out = [first[cnt == 1]]
    two = np.nonzero(cnt == 2)[0]
    if len(two):
        i, j = first[two], order[np.nonzero(start)[0][two] + 1]
        sf = np.asarray(mesh.surface)
        N = np.asarray(mesh.normals, np.float64)
        # the other triangle's vertex at each end of the edge: the one at the same position
        ei, ej = e[i], e[j]
        same = pid[ej[:, 0]] == pid[ei[:, 0]]
        j0 = np.where(same, ej[:, 0], ej[:, 1])
        j1 = np.where(same, ej[:, 1], ej[:, 0])
        turn = np.minimum(np.einsum("ij,ij->i", N[ei[:, 0]], N[j0]), np.einsum("ij,ij->i", N[ei[:, 1]], N[j1]))
        out.append(i[(sf[ei[:, 0]] != sf[ej[:, 0]]) & (turn < sharp_cos)])
    return e[np.sort(np.concatenate(out))]


def boundary_segments(mesh, surfaces, subdivide: int = SUBDIVIDE) -> tuple[np.ndarray, np.ndarray]:
    """World-space pieces (n, 2, 3) float64 of the mesh's open boundary and their part numbers
    (n,) uint32: each boundary edge cut into `subdivide` pieces at equal steps of its parameters
    and evaluated on its surface (`surfaces[mesh.surface - 1]`), so the pieces lie on the
    surface's boundary curve."""
    E = boundary_edges(mesh)
    if len(E) == 0:
        return np.zeros((0, 2, 3)), np.zeros(0, np.uint32)
    k = max(int(subdivide), 1)
    s = np.arange(k + 1) / k
    sid = np.asarray(mesh.surface, np.int64)[E[:, 0]]
    uv = np.asarray(mesh.uv, np.float64)
    UV = uv[E[:, 0], None, :] + s[None, :, None] * (uv[E[:, 1]] - uv[E[:, 0]])[:, None, :]  # (n, k+1, 2)
    pts = np.empty(UV.shape[:2] + (3,))
    P = np.asarray(mesh.positions, np.float64)
    order = np.argsort(sid, kind="stable")
    bounds = np.flatnonzero(np.diff(np.r_[-1, sid[order], -1]))
    for lo, hi in zip(bounds[:-1], bounds[1:]):  # one vectorised evaluation per surface
        rows = order[lo:hi]
        w = UV[rows].reshape(-1, 2)
        pts[rows] = surfaces[sid[rows[0]] - 1].evaluate(w[:, 0], w[:, 1]).reshape(len(rows), k + 1, 3)
    # the ends are the mesh's own vertices (welded seams stay bitwise), the inside on the curve
    pts[:, 0], pts[:, -1] = P[E[:, 0]], P[E[:, 1]]
    parts = np.repeat(np.asarray(mesh.part, np.uint32)[E[:, 0]], k)
    return np.stack([pts[:, :-1], pts[:, 1:]], 2).reshape(-1, 2, 3), parts


def contour_segments(mesh, camera) -> tuple[np.ndarray, np.ndarray]:
    """View-space pieces (n, 2, 3) float64 of the mesh's smooth contour for `camera`, lifted by
    the Phong sagitta, and their part numbers (n,) (numpy mirror of shaders/contours.comp)."""
    tri = np.asarray(mesh.triangles, np.int64)
    if len(tri) == 0:
        return np.zeros((0, 2, 3)), np.zeros(0, np.uint32)
    pv = camera.to_view(mesh.positions)
    nv = camera.dir_to_view(mesh.normals)
    g = nv[:, 2] if camera.is_ortho else -(nv * pv).sum(1)
    neg = g < 0
    mixed = neg[tri].any(1) & ~neg[tri].all(1)
    T = tri[mixed]
    ends = []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        a, b = T[:, i], T[:, j]
        ch = neg[a] != neg[b]
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(ch, g[a] / np.where(ch, g[a] - g[b], 1.0), 0.0)[:, None]
        X = pv[a] + w * (pv[b] - pv[a])
        n = (1 - w) * nv[a] + w * nv[b]
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        sag = 0.5 * ((1 - w[:, 0]) * ((pv[a] - X) * nv[a]).sum(1) + w[:, 0] * ((pv[b] - X) * nv[b]).sum(1))
        ends.append((ch, X + sag[:, None] * n))
    # each mixed triangle has exactly two sign-changing edges: the first and the second in order
    ch = np.stack([c for c, _ in ends], 1)
    pts = np.stack([q for _, q in ends], 1)
    first = np.argmax(ch, axis=1)
    second = 2 - np.argmax(ch[:, ::-1], axis=1)
    r = np.arange(len(T))
    segs = np.stack([pts[r, first], pts[r, second]], 1)
    return segs, np.asarray(mesh.part, np.uint32)[T[:, 0]]


def project_view_segments(pv: np.ndarray, camera, size, parts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`project_segments` for pieces already in view space."""
    if len(pv) == 0:
        return np.zeros((0, 2, 3)), np.zeros(0, np.uint32)
    flat = pv.reshape(-1, 3)
    out = np.concatenate([camera.project_view(flat, size), -flat[:, 2:3]], 1).reshape(-1, 2, 3)
    return _keep_in_view(out, camera, size, parts)


def project_segments(segments: np.ndarray, camera, size, parts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pieces in front of the eye in pixel coordinates (contract rows: row 0 at the top) with
    their view depth, (n, 2, 3) float64 of (x, y, depth), and their part numbers; pieces behind
    the near plane or wholly outside the image are left out."""
    if len(segments) == 0:
        return np.zeros((0, 2, 3)), np.zeros(0, np.uint32)
    return project_view_segments(camera.to_view(segments.reshape(-1, 3)).reshape(-1, 2, 3), camera, size, parts)


def _keep_in_view(out: np.ndarray, camera, size, parts):
    W, H = int(size[0]), int(size[1])
    near = float(camera.near or 0.0)
    front = np.all(out[..., 2] > near, axis=1) if not camera.is_ortho else np.ones(len(out), bool)
    lo, hi = out[..., :2].min(1), out[..., :2].max(1)
    inside = (hi[:, 0] >= -2) & (lo[:, 0] <= W + 2) & (hi[:, 1] >= -2) & (lo[:, 1] <= H + 2)
    ok = front & inside & np.all(np.isfinite(out), axis=(1, 2))
    return out[ok], np.asarray(parts)[ok]
