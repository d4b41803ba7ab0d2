"""Seams between faces tessellated apart: the cracks closed where two faces share an edge.

Trimmed faces are triangulated each on its own grid (`trim.tessellate_trimmed_faces`), so the two
faces on either side of a B-rep edge put their boundary vertices at different places along it,
each on the true curve: the two chains of chords differ by up to the tessellation's error, and
the background shows through the slivers between them (a dashed line along the edge in the
image, a pinhole where a corner is missed), while the ray caster (`silhouettes.hlr`) sees every
face's boundary as an open rim it must refine beside.

`close_seams` makes the mesh watertight along such edges.  Every open edge (one triangle by
position) of every face is matched against the open-rim vertices of the other faces:

1. rim vertices of different faces (or of one face, on the two sides of its seam) closer than `SNAP` of the view's tolerance are one vertex
   (their positions made bitwise equal, so rasterisation leaves no pinhole at a corner);
2. a rim vertex of another face that lies within `REACH` of the tolerance of an open edge's
   chord, strictly between its ends, is a T-junction: the edge is split there, its triangle
   fanned from the opposite corner, the new vertex given the other face's position exactly
   (parameters and normal interpolated along the edge).

After both directions are split, the two faces' rims are one chain of the union of their
vertices: the same positions, so the edges between them are shared and no longer open.  Every
step is one vectorised pass over all open edges (a k-d tree query for the candidates); a
triangle with T-junctions on several edges takes one a round.
"""
from __future__ import annotations

import numpy as np

SNAP = 0.25  # rim vertices of two faces this close (times the view's tolerance) are one: the modelling gap
REACH = 1.0  # a rim vertex this close to another face's open chord (times the tolerance) splits it
END = 0.01  # a T-junction lies this far (times the tolerance) inside its edge at least
ROUNDS = 6  # split rounds at most (one edge per triangle a round)


def _position_ids(P: np.ndarray) -> np.ndarray:
    """One id per distinct position (bitwise)."""
    if len(P) == 0:
        return np.zeros(0, np.int64)
    v = np.ascontiguousarray(P, np.float64).view(np.dtype((np.void, 24))).ravel()
    return np.unique(v, return_inverse=True)[1].ravel().astype(np.int64)


def _open_edges(T: np.ndarray, pid: np.ndarray):
    """The open edges (used by one triangle, vertices matched by position): triangle, local edge
    k (vertices k, k + 1), and its end vertices a, b."""
    m = len(T)
    a = T.T.ravel()  # edge k of triangle t at k * m + t
    b = T[:, [1, 2, 0]].T.ravel()
    pa, pb = pid[a], pid[b]
    lo, hi = np.minimum(pa, pb), np.maximum(pa, pb)
    key = lo * (int(pid.max()) + 1 if len(pid) else 1) + hi
    _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
    e = np.nonzero(cnt[inv.ravel()] == 1)[0]
    return e % m, e // m, a[e], b[e]


def _apart(mesh, ext: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Whether vertices i and j lie on different faces, or on one face at parameters far apart
    (the two sides of a closed surface's seam: a quarter of the face's parameter extent, `ext`
    from `_uv_extent`)."""
    si, sj = mesh.surface[i], mesh.surface[j]
    far = np.any(np.abs(mesh.uv[i] - mesh.uv[j]) > 0.25 * ext[si], axis=1)
    return (si != sj) | far


def _uv_extent(mesh) -> np.ndarray:
    """Per surface number, the extent of its vertices' parameters (ns + 1, 2)."""
    sf = mesh.surface.astype(np.int64)
    n = int(sf.max()) + 1 if len(sf) else 1
    lo = np.full((n, 2), np.inf)
    hi = np.full((n, 2), -np.inf)
    np.minimum.at(lo, sf, mesh.uv)
    np.maximum.at(hi, sf, mesh.uv)
    return np.where(hi > lo, hi - lo, np.inf)


def _snap(mesh, ext, rim: np.ndarray, tol: np.ndarray) -> int:
    """Rim vertices of different faces closer than SNAP tol made one (the lowest index's
    position).  Returns how many moved."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    P = mesh.positions[rim]
    r = SNAP * tol
    pairs = cKDTree(P).query_pairs(float(r.max()), output_type="ndarray")
    if len(pairs) == 0:
        return 0
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.linalg.norm(P[i] - P[j], axis=1)
    ok = (d <= np.minimum(r[i], r[j])) & _apart(mesh, ext, rim[i], rim[j]) & (d > 0)
    i, j = i[ok], j[ok]
    if len(i) == 0:
        return 0
    n = len(rim)
    _, comp = connected_components(coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)), directed=False)
    first = np.full(comp.max() + 1, n, np.int64)
    np.minimum.at(first, comp, np.arange(n))
    moved = np.nonzero(first[comp] != np.arange(n))[0]
    mesh.positions[rim[moved]] = P[first[comp[moved]]]
    return len(moved)


def _t_junctions(mesh, ext, edges, pid, tol_fn):
    """(edge row, rim vertex, t along the edge) of every rim vertex of another face lying within
    REACH tol of an open edge's chord, strictly inside it; one per edge and position."""
    from scipy.spatial import cKDTree

    tri, k, a, b = edges
    P = mesh.positions
    rim = np.unique(np.r_[a, b])
    A, B = P[a], P[b]
    mid = 0.5 * (A + B)
    half = 0.5 * np.linalg.norm(B - A, axis=1)
    r = REACH * np.asarray(tol_fn(mid), float)
    rs = END * r  # not at an end: those were snapped
    lists = cKDTree(P[rim]).query_ball_point(mid, half + r)
    cnt = np.fromiter((len(x) for x in lists), np.int64, len(lists))
    if cnt.sum() == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    row = np.repeat(np.arange(len(a)), cnt)
    v = rim[np.concatenate([np.asarray(x, np.int64) for x in lists if len(x)])]
    ok = _apart(mesh, ext, v, a[row]) & (pid[v] != pid[a[row]]) & (pid[v] != pid[b[row]])
    row, v = row[ok], v[ok]
    ab = B[row] - A[row]
    w = P[v] - A[row]
    t = np.einsum("ij,ij->i", w, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
    d = np.linalg.norm(w - t[:, None] * ab, axis=1)
    L = 2.0 * half[row]
    ok = (d <= r[row]) & (t * L > rs[row]) & ((1.0 - t) * L > rs[row])
    row, v, t = row[ok], v[ok], t[ok]
    # one insertion per edge and position (several faces' rims can meet at one point)
    _, first = np.unique(np.stack([row, pid[v]], 1), axis=0, return_index=True)
    return row[first], v[first], t[first]


def _split(mesh, edges, row, v, t) -> int:
    """Split the open edges at their T-junctions, one edge per triangle (the others wait for the
    next round): each split triangle (a, b, c) becomes the fan (a, q1, c), (q1, q2, c), ...,
    (qm, b, c) over the new vertices q sorted along a-b.  Returns the triangles split."""
    tri_e, k_e, a_e, b_e = edges
    tri = tri_e[row]
    # one edge per triangle: the first edge (by local number) with T-junctions
    first_k = np.full(len(mesh.triangles), 3, np.int64)
    np.minimum.at(first_k, tri, k_e[row])
    keep = k_e[row] == first_k[tri]
    row, v, t, tri = row[keep], v[keep], t[keep], tri[keep]
    order = np.lexsort((t, tri))
    row, v, t, tri = row[order], v[order], t[order], tri[order]
    a, b = a_e[row], b_e[row]
    T = mesh.triangles.astype(np.int64)
    k = k_e[row]
    c = T[tri, (k + 2) % 3]
    # the new vertices: the other face's position exactly, this face's ids, uv and normal along a-b
    N0 = len(mesh.positions)
    q = N0 + np.arange(len(v))
    tt = t[:, None]
    uv = (1.0 - tt) * mesh.uv[a] + tt * mesh.uv[b]
    nrm = (1.0 - tt) * mesh.normals[a] + tt * mesh.normals[b]
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    start = np.r_[True, tri[1:] != tri[:-1]]
    last = np.r_[tri[1:] != tri[:-1], True]
    prev = np.where(start, a, np.r_[0, q[:-1]])
    fan = np.stack([prev, q, c], 1)
    ends = np.stack([q[last], b[last], c[last]], 1)
    split = tri[last]
    alive = np.ones(len(T), bool)
    alive[split] = False
    mesh.positions = np.concatenate([mesh.positions, mesh.positions[v]])
    mesh.normals = np.concatenate([mesh.normals, nrm])
    mesh.uv = np.concatenate([mesh.uv, uv])
    mesh.part = np.concatenate([mesh.part, mesh.part[a]])
    mesh.surface = np.concatenate([mesh.surface, mesh.surface[a]])
    mesh.triangles = np.concatenate([T[alive], fan, ends]).astype(mesh.triangles.dtype)
    return len(split)


def close_seams(mesh, tol_fn) -> dict:
    """Close the cracks between faces whose tessellations meet along an edge with different
    vertices (see the module docstring).  Modifies `mesh` in place: rim vertices snapped, open
    edges split at the other faces' rim vertices (new vertices appended, triangles replaced).

    Parameters
    ----------
    mesh : Mesh
    tol_fn : callable
        World points (n, 3) -> the view's tessellation tolerance there (world units).

    Returns
    -------
    dict
        snapped (vertices moved), split (triangles split), open_before and open_after (open
        edges), rounds.
    """
    stats = dict(snapped=0, split=0, open_before=0, open_after=0, rounds=0)
    if len(mesh.triangles) == 0:
        return stats
    T = mesh.triangles.astype(np.int64)
    pid = _position_ids(mesh.positions)
    edges = _open_edges(T, pid)
    stats["open_before"] = len(edges[0])
    if len(edges[0]) == 0:
        return stats
    rim = np.unique(np.r_[edges[2], edges[3]])
    ext = _uv_extent(mesh)  # the split vertices' parameters interpolate their edges': inside it
    stats["snapped"] = _snap(mesh, ext, rim, np.asarray(tol_fn(mesh.positions[rim]), float))
    for _ in range(ROUNDS + 1):  # the last pass only counts what stays open
        pid = _position_ids(mesh.positions)
        edges = _open_edges(mesh.triangles.astype(np.int64), pid)
        if len(edges[0]) == 0 or stats["rounds"] == ROUNDS:
            break
        row, v, t = _t_junctions(mesh, ext, edges, pid, tol_fn)
        if len(row) == 0:
            break
        stats["split"] += _split(mesh, edges, row, v, t)
        stats["rounds"] += 1
    stats["open_after"] = len(edges[0])
    return stats
