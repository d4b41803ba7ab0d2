"""Trimmed NURBS surfaces through the pipeline: point-in-domain, trimmed tessellation, boundaries.

Trim model: a NurbsSurface may carry `trim_loops`, a list of closed float64 (n, 2) polylines in
its (u, v) parameters (outer loop(s) counter-clockwise, holes clockwise; None = untrimmed).
The trimmed domain is the even-odd interior of all loops.

Tessellation (`tessellate_trimmed`) is a conforming Delaunay triangulation in the grid's index
space, where every cell of the view-dependent tensor grid (us, vs) is a unit square: the loops
are thinned to the view (`view_loops`: no segment longer than one cell, so the grid's error
bound covers it, and as few points as keep every chord within LOOP_TOL of the view's
tolerance of the loop as read), grid vertices closer than 1/2 cell to a loop segment are
dropped, and the Delaunay triangulation (Qhull via scipy) of the rest then contains every loop
segment whose diametral circle (radius <= 1/2 cell) is empty: Shewchuk's conforming
criterion.  Where two loops pass closer than that (a slot's outline beside a hole), the
segments missing from the triangulation are split and the triangulation redone until they are
edges, so triangles never cross a loop and the centroid test keeps exactly the trimmed domain.
Edges follow the loop polyline, whose uv error is below 1e-4 of the domain.

Loops from files (`fit_loops_to_domain`, `project_points`): trims crossing the seam of a closed
surface are cut at it; model-space trimming curves are projected onto the surface.
Shewchuk's `triangle` is not used: its licence forbids commercial use.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import Delaunay, cKDTree

LOOP_STEP = 0.25  # max loop segment in grid cells
CLEARANCE = 0.5  # grid vertices nearer than this (cells) to a loop are dropped
SAMPLES_PER_DIAGONAL = 400  # boundary classification: sample spacing, scene diagonal / this
LOOP_TOL = 0.25  # loop chords stay within this fraction of the view's tolerance of the trim curve
MIN_SPLIT = 1.0 / 32  # loop segments shorter than this (cells) are not split further
GAP = 4.0  # cells between two faces' grids in the shared index plane
BANDS = 8  # bands per grid row binning the loops' edges for the point-in-polygon test


def loops_of(surface) -> list | None:
    """The surface's trim loops, or None when it is untrimmed."""
    loops = surface.trim_loops
    return loops if loops else None


def inside_trim(surface, u, v) -> np.ndarray:
    """Whether parameters (u, v) lie in the surface's trimmed domain (even-odd over all loops).

    Parameters
    ----------
    surface : NurbsSurface
        With `trim_loops` (None: everything inside).
    u, v : array_like
        Parameters, one shape.

    Returns
    -------
    ndarray of bool, the shape of u.

    Examples
    --------
    >>> s.trim_loops = [np.array([[0, 0], [1, 0], [1, 1], [0, 0]], float)]  # doctest: +SKIP
    >>> inside_trim(s, [0.7, 0.2], [0.2, 0.7])  # doctest: +SKIP
    array([ True, False])
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u, v = np.broadcast_arrays(u, v)
    loops = loops_of(surface)
    if loops is None:
        return np.ones(u.shape, bool)
    return _even_odd(np.stack([u.ravel(), v.ravel()], -1), loops).reshape(u.shape)


def _even_odd(pts: np.ndarray, loops) -> np.ndarray:
    """Even-odd crossing count of points (N, 2) against closed polylines (vectorised over points)."""
    from skimage.measure import points_in_poly

    inside = np.zeros(len(pts), bool)
    for lp in loops:
        lo, hi = lp.min(0), lp.max(0)
        box = np.all((pts >= lo) & (pts <= hi), axis=1)
        if box.any():
            hit = np.zeros(len(pts), bool)
            hit[box] = points_in_poly(pts[box], lp)
            inside ^= hit
    return inside




class _Grids:
    """The tensor grids (us, vs) of many faces in one plane: within a face every cell is a unit
    square (the grid index, piecewise linear in the parameters), and the faces lie side by side
    GAP cells apart (`offset`), so that one triangulation, one k-d tree and one point-in-polygon
    pass serve them all without one face's points reaching another's."""

    def __init__(self, grids):
        F = len(grids)
        self.n = np.array([[len(us), len(vs)] for us, vs in grids], np.int64).reshape(F, 2)
        self.flat, self.start, self.key = [], [], []
        for d in (0, 1):
            n = self.n[:, d]
            flat = np.concatenate([np.asarray(g[d], np.float64) for g in grids]) if F else np.zeros(0)
            start = np.r_[0, np.cumsum(n)[:-1]].astype(np.int64)
            f = np.repeat(np.arange(F), n)
            lo, hi = flat[start], flat[start + n - 1]
            self.flat.append(flat)
            self.start.append(start)
            # a search key that orders every face's parameters after the previous face's
            self.key.append(2.0 * f + (flat - lo[f]) / (hi - lo)[f])
        self.offset = _shelf_layout(self.n - 1)

    def lo(self, d, f):
        return self.flat[d][self.start[d][f]]

    def hi(self, d, f):
        return self.flat[d][self.start[d][f] + self.n[f, d] - 1]

    def index(self, f, uv) -> np.ndarray:
        """Parameters (N, 2) of faces f (N,) -> their grid index (clamped to the grid)."""
        out = np.empty((len(f), 2))
        for d in (0, 1):
            lo, hi, start, n = self.lo(d, f), self.hi(d, f), self.start[d][f], self.n[f, d]
            x = np.minimum(np.maximum(uv[:, d], lo), hi)
            j = np.searchsorted(self.key[d], 2.0 * f + (x - lo) / (hi - lo), side="right") - 1
            j = np.minimum(np.maximum(j, start), start + n - 2)
            g0, g1 = self.flat[d][j], self.flat[d][j + 1]
            out[:, d] = np.minimum(np.maximum(j - start + (x - g0) / (g1 - g0), 0.0), n - 1)
        return out

    def param(self, f, xi) -> np.ndarray:
        """Grid index (N, 2) of faces f -> parameters (the inverse of `index`)."""
        out = np.empty((len(f), 2))
        for d in (0, 1):
            start, n = self.start[d][f], self.n[f, d]
            j = np.minimum(np.maximum(np.floor(xi[:, d]).astype(np.int64), 0), n - 2)
            g0, g1 = self.flat[d][start + j], self.flat[d][start + j + 1]
            out[:, d] = g0 + (xi[:, d] - j) * (g1 - g0)
        return out


def _shelf_layout(ext: np.ndarray) -> np.ndarray:
    """Corners (F, 2) of boxes of extents ext (F, 2) packed in shelves, GAP apart, about as wide
    as the whole is tall."""
    w, h = ext[:, 0] + GAP, ext[:, 1] + GAP
    width = max(float(w.max(initial=0.0)), math.sqrt(float((w * h).sum())))
    out = np.zeros((len(ext), 2))
    x = y = row = 0.0
    for i, (wi, hi) in enumerate(zip(w.tolist(), h.tolist())):
        if x > 0 and x + wi > width:
            x, y, row = 0.0, y + row, 0.0
        out[i] = x, y
        x, row = x + wi, max(row, hi)
    return out


def _cyclic_next(lid: np.ndarray) -> np.ndarray:
    """For points of cyclic polylines stored one after another (loop ids lid, non-decreasing):
    the index of each point's successor (the loop's first after its last)."""
    n = len(lid)
    i = np.arange(n)
    last = np.r_[lid[1:] != lid[:-1], True] if n else np.zeros(0, bool)
    first = np.r_[True, lid[1:] != lid[:-1]] if n else np.zeros(0, bool)
    start = np.maximum.accumulate(np.where(first, i, 0)) if n else i
    return np.where(last, start, i + 1)


def _split_segments(lengths: np.ndarray, step: float):
    """Each segment (of the given lengths) into ceil(length / step) equal pieces: the segment of
    every new point and its fraction along it (vectorised over all segments)."""
    k = np.maximum(1, np.ceil(lengths / step).astype(np.int64))
    rep = np.repeat(np.arange(len(lengths)), k)
    f = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
    return rep, f


def _resample(P: np.ndarray, lid: np.ndarray, lengths: np.ndarray, step: float):
    """Cyclic polylines P (loop ids lid) resampled linearly so that no piece is longer than
    `step` (segment lengths given, in any space): (points, their loop ids)."""
    nxt = _cyclic_next(lid)
    rep, f = _split_segments(lengths, step)
    return P[rep] + (P[nxt[rep]] - P[rep]) * f[:, None], lid[rep]


def _chord_dist(X: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances of points X (n, d) from the segments a-b (n, d each, per point)."""
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", X - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
    return np.linalg.norm(X - (a + t[:, None] * ab), axis=1)


def simplify_loops(lid: np.ndarray, X: np.ndarray, tol: np.ndarray, ix: np.ndarray, max_len: float = 1.0,
                   min_points: int = 4) -> np.ndarray:
    """Indices of the points kept of closed polylines stored one after another (loop ids lid;
    each loop's last point equal to its first), so that every dropped point lies within `tol`
    (per point) of the model-space chord X[a]-X[b] of the kept points around it, and no kept
    segment is longer than `max_len` in the grid's index space `ix` (so each spans at most one
    cell, where the grid's error bound holds).

    Decimation by halves: each round tries to drop every other kept point of every loop at once
    (its two neighbours stay, and each loop's first and last), one vectorised test over all of
    them; rounds go on while any is dropped, and no loop falls under min_points + 1 points.
    The same chords for the same points and tolerance: deterministic, no order dependence."""
    keep = np.arange(len(lid))
    n_loops = int(lid.max()) + 1 if len(lid) else 0
    for _ in range(64):
        kl = lid[keep]
        m = np.bincount(kl, minlength=n_loops)
        first = np.cumsum(m) - m
        r = np.arange(len(keep)) - first[kl]  # rank of each kept point in its loop
        mm = m[kl]
        ci = np.nonzero((r % 2 == 1) & (r + 1 <= mm - 1) & (mm > min_points + 1))[0]  # candidates
        if not len(ci):
            break
        a_i, b_i = keep[ci - 1], keep[ci + 1]
        # every original point strictly between a and b belongs to that candidate
        lens = b_i - a_i - 1
        grp = np.repeat(np.arange(len(ci)), lens)
        pts = np.repeat(a_i + 1, lens) + (np.arange(lens.sum()) - np.repeat(np.cumsum(lens) - lens, lens))
        d = _chord_dist(X[pts], X[a_i[grp]], X[b_i[grp]])
        bad = np.zeros(len(ci), bool)
        np.logical_or.at(bad, grp, d > tol[pts])
        bad |= np.linalg.norm(ix[b_i] - ix[a_i], axis=1) > max_len
        drop = ci[~bad]
        # no loop under min_points + 1 points: its first droppable candidates only
        dl = kl[drop]
        cnt = np.bincount(dl, minlength=n_loops)
        rank = np.arange(len(drop)) - (np.cumsum(cnt) - cnt)[dl]
        drop = drop[rank < m[dl] - min_points - 1]
        if not len(drop):
            break
        mask = np.ones(len(keep), bool)
        mask[drop] = False
        keep = keep[mask]
    return keep


def _view_loops(G: "_Grids", pack, lf: np.ndarray, P: np.ndarray, lid: np.ndarray, tol_fn, domains: np.ndarray):
    """Every face's trim loops for one view (cyclic, loop ids lid, loop faces lf): segments no
    longer than one grid cell (index space), then as few points as keep every chord within
    LOOP_TOL of the view's tolerance (`tol_fn`, model-space points -> tolerance there) of the
    loop as given.  Returns the kept points (cyclic) and their loop ids."""
    for _ in range(8):  # uniform in (u, v) is not uniform in index space: split until every step fits
        ix = G.index(lf[lid], P)
        L = np.linalg.norm(ix[_cyclic_next(lid)] - ix, axis=1)
        if not len(L) or L.max() <= 1.0:
            break
        P, lid = _resample(P, lid, L, 1.0)
    else:
        ix = G.index(lf[lid], P)
    # closed copies (each loop's first point repeated at its end) for the chord test
    first = np.r_[True, lid[1:] != lid[:-1]]
    last = np.r_[lid[1:] != lid[:-1], True]
    starts = np.nonzero(first)[0]
    closed = np.insert(np.arange(len(lid)), np.nonzero(last)[0] + 1, starts)
    clid = lid[closed]
    f = lf[lid]
    uv = np.stack([np.clip(P[:, 0], domains[f, 0], domains[f, 1]), np.clip(P[:, 1], domains[f, 2], domains[f, 3])], -1)
    X = pack.evaluate(f, uv[:, 0], uv[:, 1])
    tol = LOOP_TOL * np.asarray(tol_fn(X), dtype=np.float64)
    keep = simplify_loops(clid, X[closed], tol[closed], ix[closed])
    keep = keep[np.r_[clid[keep][1:] == clid[keep][:-1], False]]  # the closing copies dropped
    return P[closed[keep]], lid[closed[keep]]


def _even_odd_faces(pts: np.ndarray, pf: np.ndarray, e0: np.ndarray, e1: np.ndarray, ef: np.ndarray,
                    bands: float = BANDS, skip=None) -> np.ndarray:
    """Even-odd inside test of points (N, 2) of faces pf against the polygon edges e0 -> e1 of
    the same faces (ef), all faces at once: a ray towards +x from every point, crossings counted
    over the edges in its face and band of rows (edges binned by the bands they span, `bands` to
    a unit of y: BANDS to a grid row, so that a loop running along a row meets only the points
    beside it).  skip = (point groups, edge groups): a point's own group's edges not counted."""
    inside = np.zeros(len(pts), bool)
    y0, y1 = e0[:, 1], e1[:, 1]
    lo, hi = np.minimum(y0, y1), np.maximum(y0, y1)
    live = hi > lo  # horizontal edges cross no ray
    if not len(pts) or not live.any():
        return inside
    e0, e1, ef, lo, hi = e0[live], e1[live], ef[live], lo[live], hi[live]
    r0 = np.floor(lo * bands).astype(np.int64)
    rows = np.floor(hi * bands).astype(np.int64) - r0 + 1
    band = np.floor(pts[:, 1] * bands).astype(np.int64)
    rmax = int(max(band.max(), (r0 + rows).max())) + 2
    ent = np.repeat(np.arange(len(e0)), rows)
    row = np.repeat(r0, rows) + np.arange(rows.sum()) - np.repeat(np.cumsum(rows) - rows, rows)
    key = ef[ent] * rmax + row
    order = np.argsort(key, kind="stable")
    key, ent = key[order], ent[order]
    pk = pf * rmax + band
    a = np.searchsorted(key, pk, side="left")
    cnt = np.searchsorted(key, pk, side="right") - a
    pi = np.repeat(np.arange(len(pts)), cnt)
    ei = ent[np.repeat(a, cnt) + np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)]
    px, py = pts[pi, 0], pts[pi, 1]
    x0, yy0, x1, yy1 = e0[ei, 0], e0[ei, 1], e1[ei, 0], e1[ei, 1]
    hit = (np.minimum(yy0, yy1) <= py) & (py < np.maximum(yy0, yy1))
    xc = x0 + (py - yy0) * (x1 - x0) / np.where(yy1 != yy0, yy1 - yy0, 1.0)
    hit &= px < xc
    if skip is not None:
        hit &= skip[0][pi] != skip[1][live][ei]
    return np.bincount(pi[hit], minlength=len(pts)) % 2 == 1


def _even_odd_rows(pts: np.ndarray, pf: np.ndarray, e0: np.ndarray, e1: np.ndarray, ef: np.ndarray) -> np.ndarray:
    """`_even_odd_faces` for points on whole rows (grid vertices, y an integer): the crossings of
    every face's polygons with every row, sorted, and each point's count of those to its right
    by a vectorised binary search."""
    y0, y1 = e0[:, 1], e1[:, 1]
    lo, hi = np.minimum(y0, y1), np.maximum(y0, y1)
    r0 = np.ceil(lo).astype(np.int64)
    rows = np.maximum(np.ceil(hi).astype(np.int64) - r0, 0)  # rows r with lo <= r < hi
    if not len(pts) or not rows.any():
        return np.zeros(len(pts), bool)
    ent = np.repeat(np.arange(len(e0)), rows)
    row = (np.repeat(r0, rows) + np.arange(rows.sum()) - np.repeat(np.cumsum(rows) - rows, rows)).astype(np.float64)
    a, b = e0[ent], e1[ent]
    xc = a[:, 0] + (row - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    py = np.rint(pts[:, 1]).astype(np.int64)
    rmax = int(max(py.max(), row.max())) + 2
    key = ef[ent] * rmax + row.astype(np.int64)
    order = np.lexsort((xc, key))
    key, xc = key[order], xc[order]
    pk = pf * rmax + py
    lo_i = np.searchsorted(key, pk, side="left")
    end = np.searchsorted(key, pk, side="right")
    first, last = lo_i.copy(), end.copy()  # the first crossing right of the point: bisection
    px = pts[:, 0]
    for _ in range(int(np.ceil(np.log2(max(int((end - lo_i).max(initial=0)), 1) + 1))) + 1):
        live = first < last
        if not live.any():
            break
        mid = (first + last) // 2
        go = live & (xc[np.minimum(mid, len(xc) - 1)] <= px)
        first = np.where(go, mid + 1, first)
        last = np.where(live & ~go, mid, last)
    return (end - first) % 2 == 1


def _delaunay_faces(xi: np.ndarray, pf: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Delaunay triangles (global indices) of the points of the given faces, all in one Qhull
    call (the faces lie apart in the index plane); triangles joining two faces dropped.  Should
    Qhull fail on the union (degenerate input), face by face, a failing face getting none."""
    sel = np.nonzero(np.isin(pf, faces))[0]
    try:
        tri = sel[Delaunay(xi[sel]).simplices] if len(sel) >= 3 else np.zeros((0, 3), np.int64)
    except Exception:  # noqa: BLE001 - Qhull's errors: collinear or too few points
        out = [np.zeros((0, 3), np.int64)]
        for f in faces:
            s = sel[pf[sel] == f]
            try:
                out.append(s[Delaunay(xi[s]).simplices])
            except Exception:  # noqa: BLE001
                continue
        tri = np.concatenate(out)
    f = pf[tri]
    return tri[(f[:, 0] == f[:, 1]) & (f[:, 0] == f[:, 2])]


def _conforming_delaunay(G: "_Grids", xi, uv, pf, seg, rounds: int = 8):
    """Delaunay triangles of the index-plane points xi (faces pf) in which every loop segment is
    an edge: a segment that is not (another loop passes within its diametral circle, closer
    than the cell the loops are resampled to) is split at its midpoint and its face's
    triangulation redone, the classic recovery by splitting (Shewchuk 1997), vectorised over
    segments and faces.  Segments under MIN_SPLIT cells are left as they are: loops that
    overlap along a line (their points interleaved) could never have both sets of segments as
    edges.  Returns (triangles, xi, uv, pf, segments) with the split points appended."""
    active = np.unique(pf)
    done = []
    for _ in range(rounds):
        tri = _delaunay_faces(xi, pf, active)
        sa = seg[np.isin(pf[seg[:, 0]], active)]
        n = len(xi)
        e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
        e.sort(axis=1)
        ss = np.sort(sa, axis=1)
        missing = ~np.isin(ss[:, 0] * n + ss[:, 1], e[:, 0] * n + e[:, 1])
        missing &= np.linalg.norm(xi[sa[:, 0]] - xi[sa[:, 1]], axis=1) > MIN_SPLIT
        redo = np.unique(pf[sa[missing, 0]])
        done.append(tri[~np.isin(pf[tri[:, 0]], redo)])
        if not len(redo):
            return np.concatenate(done), xi, uv, pf, seg
        m = sa[missing]
        mid = 0.5 * (xi[m[:, 0]] + xi[m[:, 1]])
        mf = pf[m[:, 0]]
        k = n + np.arange(len(m))
        is_m = np.zeros(len(seg), bool)
        is_m[np.nonzero(np.isin(pf[seg[:, 0]], active))[0][missing]] = True
        seg = np.concatenate([seg[~is_m], np.stack([m[:, 0], k], -1), np.stack([k, m[:, 1]], -1)])
        xi = np.concatenate([xi, mid])
        uv = np.concatenate([uv, G.param(mf, mid - G.offset[mf])])
        pf = np.concatenate([pf, mf])
        active = redo
    done.append(_delaunay_faces(xi, pf, active))
    return np.concatenate(done), xi, uv, pf, seg


def _inside(tri: np.ndarray, pf: np.ndarray, xi: np.ndarray, seg: np.ndarray, trimmed: np.ndarray,
            edges: tuple) -> np.ndarray:
    """Which triangles (of the index-plane points xi, faces pf) lie in their face's trimmed
    domain.  Triangles that meet across an edge that is no loop segment `seg` lie on the same
    side of every loop: each connected piece of that adjacency (scipy.sparse.csgraph) is tested
    by one centroid (even-odd against the loops' `edges` = (starts, ends, faces)).  A face some
    loop segment of which is no edge of its triangulation (loops closer than MIN_SPLIT) is
    tested triangle by triangle."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    T, n = len(tri), len(xi)
    tf = pf[tri[:, 0]] if T else np.zeros(0, np.int64)
    if not T or not trimmed[tf].any():
        return np.ones(T, bool)
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    code = e[:, 0] * n + e[:, 1]
    s_ = np.sort(seg, axis=1)
    scode = s_[:, 0] * n + s_[:, 1]
    leaky = np.zeros(len(trimmed), bool)
    leaky[pf[seg[~np.isin(scode, code), 0]]] = True
    tid = np.tile(np.arange(T), 3)
    order = np.argsort(code, kind="stable")
    cs, ts, loop = code[order], tid[order], np.isin(code[order], scode)
    join = (cs[1:] == cs[:-1]) & ~loop[1:]
    g = coo_matrix((np.ones(int(join.sum())), (ts[:-1][join], ts[1:][join])), shape=(T, T))
    _, label = connected_components(g, directed=False)
    _, rep = np.unique(label, return_index=True)  # label k's first triangle
    cen = xi[tri].mean(axis=1)
    res = np.ones(len(rep), bool)
    test = trimmed[tf[rep]]
    res[test] = _even_odd_faces(cen[rep[test]], tf[rep[test]], *edges)
    inside = res[label]
    one = np.nonzero(leaky[tf] & trimmed[tf])[0]
    inside[one] = _even_odd_faces(cen[one], tf[one], *edges)
    return inside


def tessellate_trimmed_faces(surfaces: list, grids: list, tol_fn=None, pack=None) -> list:
    """Triangulate the trimmed domains of many surfaces, each on its tensor grid, at once.

    Parameters
    ----------
    surfaces : list of NurbsSurface
        With `trim_loops` (None: the whole grid).
    grids : list of (us, vs)
        Increasing grid parameters per surface (from the view-dependent density code).
    tol_fn : callable, optional
        Model-space points (n, 3) -> the view's tolerance there: the loops are then thinned to
        it (vertices at most a cell apart, fewer where straight).  None: the loops as given,
        resampled to a quarter cell.
    pack : SurfacePack, optional
        The surfaces packed for evaluation (made here when not given).

    Returns
    -------
    list of (uv (N, 2) float64, triangles (M, 3) int64), one per surface
        Vertices: grid vertices inside the domain and the (resampled) loop points; triangles
        counter-clockwise in (u, v), covering the trimmed domain.

    Notes
    -----
    Conforming Delaunay triangulation (Shewchuk 1997, "Delaunay refinement mesh generation",
    the diametral-circle criterion) in grid-index space; see the module docstring.  Every step
    is one vectorised pass over all faces' points: the faces' index planes lie side by side
    (`_Grids`), so one Qhull call, one k-d tree and one even-odd test serve them all.
    """
    from .nurbs.batch import SurfacePack

    F = len(surfaces)
    if F == 0:
        return []
    G = _Grids(grids)
    domains = np.array([[*s.domain[0], *s.domain[1]] for s in surfaces], np.float64).reshape(F, 4)
    loops = []
    for s in surfaces:  # cyclic: a closed loop's repeated last point dropped
        loops.append([lp[:-1] if len(lp) > 1 and np.all(lp[-1] == lp[0]) else lp for lp in (loops_of(s) or [])])
    lf = np.array([f for f, ls in enumerate(loops) for _ in ls], np.int64)
    lens = np.array([len(lp) for ls in loops for lp in ls], np.int64)
    P = np.concatenate([lp for ls in loops for lp in ls]) if len(lf) else np.zeros((0, 2))
    lid = np.repeat(np.arange(len(lf)), lens)
    if len(lf) and tol_fn is not None:  # the view's loops: vertices at most a cell apart, fewer where straight
        pack = pack if pack is not None else SurfacePack(surfaces)
        bnd, blid = _view_loops(G, pack, lf, P, lid, tol_fn, domains)
    elif len(lf):
        ix = G.index(lf[lid], P)
        bnd, blid = _resample(P, lid, np.linalg.norm(ix[_cyclic_next(lid)] - ix, axis=1), LOOP_STEP)
    else:
        bnd, blid = P, lid
    bf = lf[blid]
    # loops along the domain edge carry rounding noise (1e-15): snap them onto it, so collinear
    # points stay collinear and no zero-area sliver (which would bulge in 3D) survives
    for d in (0, 1):
        g0, g1 = G.lo(d, bf), G.hi(d, bf)
        eps = 1e-9 * (g1 - g0)
        x = bnd[:, d]
        x[np.abs(x - g0) < eps] = g0[np.abs(x - g0) < eps]
        x[np.abs(x - g1) < eps] = g1[np.abs(x - g1) < eps]
    bi = G.index(bf, bnd) + G.offset[bf]
    bnext = _cyclic_next(blid)
    # grid vertices: inside the loops, and not within CLEARANCE of them
    cnt = G.n[:, 0] * G.n[:, 1]
    gf = np.repeat(np.arange(F), cnt)
    k = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    gi_, gj_ = k // G.n[gf, 1], k % G.n[gf, 1]
    gi = np.stack([gi_, gj_], -1).astype(np.float64) + G.offset[gf]
    grid_uv = np.stack([G.flat[0][G.start[0][gf] + gi_], G.flat[1][G.start[1][gf] + gj_]], -1)
    trimmed = np.zeros(F, bool)
    trimmed[lf] = True
    keep = ~trimmed[gf]
    t_idx = np.nonzero(trimmed[gf])[0]
    keep[t_idx] = _even_odd_rows(gi[t_idx], gf[t_idx], bi, bi[bnext], bf)
    if len(bi):
        # distance to the loops' segments, from points along them 1/8 cell apart (1/16 off at most)
        if tol_fn is None:
            near, clear = bi, CLEARANCE
        else:
            near = _resample(bi, blid, np.linalg.norm(bi[bnext] - bi, axis=1), 0.125)[0]
            clear = CLEARANCE + 0.0625
        idx = np.nonzero(keep)[0]
        d, _ = cKDTree(near).query(gi[idx], distance_upper_bound=clear)
        keep[idx[d < clear]] = False
    gk, gkf = gi[keep], gf[keep]
    # grid vertices moved by under 1e-6 cell (a fixed pattern per face): a regular grid is all
    # cocircular quadruples, on which Qhull slows down a hundredfold; loops keep 1/2 cell from them
    per = np.bincount(gkf, minlength=F)
    j = (np.arange(len(gk)) - (np.cumsum(per) - per)[gkf]).astype(np.float64)
    gk = gk + 1e-7 * np.stack([np.sin(12.9898 * j), np.sin(78.233 * j)], -1)
    # loops can touch each other or the domain's edge: identical loop points would break Qhull
    _, first, inv = np.unique(np.round(bi, 12), axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    pos = np.empty(len(first), np.int64)
    pos[order] = np.arange(len(first))
    first = first[order]
    n_grid = len(gk)
    seg = pos[inv.ravel()[np.stack([np.arange(len(bi)), bnext], -1)]] + n_grid if len(bi) else np.zeros((0, 2), np.int64)
    seg = seg[seg[:, 0] != seg[:, 1]]
    xi = np.concatenate([gk, bi[first]])
    uv = np.concatenate([grid_uv[keep], bnd[first]])
    pf = np.concatenate([gkf, bf[first]])
    tri, xi, uv, pf, seg = _conforming_delaunay(G, xi, uv, pf, seg)
    a, b, c = xi[tri[:, 0]], xi[tri[:, 1]], xi[tri[:, 2]]
    cross = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    # drop slivers of (numerically) collinear loop points, whose centroid test means nothing and
    # whose 3D image spans the chord of a curved edge
    ok = np.abs(cross) > 1e-9
    tri, cross = tri[ok], cross[ok]
    keep_t = _inside(tri, pf, xi, seg, trimmed, (bi, bi[bnext], bf))
    tri, cross = tri[keep_t], cross[keep_t]
    tf = pf[tri[:, 0]]
    tri[cross < 0] = tri[cross < 0][:, [0, 2, 1]]  # counter-clockwise in (u, v)
    # per face: its used vertices in order, its triangles on them
    used = np.zeros(len(uv), bool)
    used[tri.ravel()] = True
    vid = np.nonzero(used)[0]
    vid = vid[np.argsort(pf[vid], kind="stable")]
    vcount = np.bincount(pf[vid], minlength=F)
    vstart = np.cumsum(vcount) - vcount
    newpos = np.empty(len(uv), np.int64)
    newpos[vid] = np.arange(len(vid))
    torder = np.argsort(tf, kind="stable")
    tri, tf = newpos[tri[torder]] - vstart[tf[torder]][:, None], tf[torder]
    tcount = np.bincount(tf, minlength=F)
    uv = uv[vid]
    vb, tb = np.r_[0, np.cumsum(vcount)], np.r_[0, np.cumsum(tcount)]
    return [(uv[vb[f]:vb[f + 1]], tri[tb[f]:tb[f + 1]].astype(np.int64)) for f in range(F)]


def tessellate_trimmed(surface, us, vs, tol_fn=None) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate the trimmed domain of one surface on the tensor grid (us, vs): uv (N, 2) and
    counter-clockwise triangles (M, 3), as `tessellate_trimmed_faces` (which see) for a list."""
    return tessellate_trimmed_faces([surface], [(np.asarray(us, np.float64), np.asarray(vs, np.float64))], tol_fn)[0]


def trimmed_meshes(surfaces: list, grids: list, tol_fn=None) -> list:
    """`tessellate_trimmed_faces` with the vertices evaluated: per surface (uv clamped to its
    domain, points (N, 3), unit normals (N, 3), triangles (M, 3)), all surfaces' loops and
    vertices through one `SurfacePack`."""
    from .nurbs.batch import SurfacePack

    if not surfaces:
        return []
    pack = SurfacePack(surfaces)
    out = tessellate_trimmed_faces(surfaces, grids, tol_fn, pack)
    sid = np.repeat(np.arange(len(surfaces)), [len(uv) for uv, _ in out])
    uv = np.concatenate([uv for uv, _ in out])
    dom = np.array([[*s.domain[0], *s.domain[1]] for s in surfaces], np.float64)
    uv = np.stack([np.clip(uv[:, 0], dom[sid, 0], dom[sid, 1]), np.clip(uv[:, 1], dom[sid, 2], dom[sid, 3])], -1)
    P, N = pack.points_normals(sid, uv[:, 0], uv[:, 1])
    b = np.r_[0, np.cumsum([len(u) for u, _ in out])]
    return [(uv[b[f]:b[f + 1]], P[b[f]:b[f + 1]], N[b[f]:b[f + 1]], tri) for f, (_, tri) in enumerate(out)]


def clamp_uv(surface, uv: np.ndarray) -> np.ndarray:
    """uv clipped into the surface's knot domain (trim curves may stray by a tolerance)."""
    (u0, u1), (v0, v1) = surface.domain
    return np.stack([np.clip(uv[:, 0], u0, u1), np.clip(uv[:, 1], v0, v1)], -1)


def trimmed_area(surface, n: int = 64) -> float:
    """Area of the trimmed surface by Gauss-Legendre quadrature over the grid, masked by the trim
    (an independent check of the tessellation; accurate to the masking of boundary cells)."""
    (u0, u1), (v0, v1) = surface.domain
    x, w = np.polynomial.legendre.leggauss(n)
    us = u0 + (x + 1) / 2 * (u1 - u0)
    vs = v0 + (x + 1) / 2 * (v1 - v0)
    D = surface.derivatives_grid(us, vs, 1)
    J = np.linalg.norm(np.cross(D[1, 0], D[0, 1]), axis=-1)
    U, V = np.meshgrid(us, vs, indexing="ij")
    m = inside_trim(surface, U, V)
    return float(np.sum(J * m * np.outer(w, w)) * (u1 - u0) * (v1 - v0) / 4)


def mesh_area(points: np.ndarray, triangles: np.ndarray) -> float:
    """Sum of triangle areas."""
    a, b, c = points[triangles[:, 0]], points[triangles[:, 1]], points[triangles[:, 2]]
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


# ---------------------------------------------------------------------------- model space -> parameters
def project_points(surface, X: np.ndarray, iters: int = 40, groups=None):
    """Closest points of a surface to the points X (N, 3): their parameters and distances.

    A start from the nearest sample of a grid over the domain (a k-d tree), then damped Newton
    steps on the two conditions (S - X) . S_u = 0 and (S - X) . S_v = 0, vectorised over the
    points, clipped to the domain (wrapped around in closed directions).

    groups : array_like of int, optional
        Points projected as separate calls would project each group: a group's points stop
        stepping together, when all of them have converged.

    Returns
    -------
    uv : ndarray (N, 2)
    dist : ndarray (N,)
    """
    X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
    return project_points_many([surface], np.zeros(len(X), np.int64), X, iters, groups)


def _projection_starts(surface, X: np.ndarray) -> np.ndarray:
    """Start parameters (N, 2) for `project_points`: the nearest sample of a grid over the
    domain, rows collapsed to a point (a pole) left out."""
    (u0, u1), (v0, v1) = surface.domain
    nu, nv = surface.shape
    mu = int(np.clip(4 * (nu - surface.degree_u + 1) + 16, 32, 400))
    mv = int(np.clip(4 * (nv - surface.degree_v + 1) + 16, 32, 400))
    us, vs = np.linspace(u0, u1, mu), np.linspace(v0, v1, mv)
    G = surface.derivatives_grid(us, vs, 0)[0, 0]
    # rows that collapse to a point (a pole) are no start: their parameter along the row is
    # arbitrary, and Newton cannot leave a pole for the right meridian
    size = float(np.ptp(G.reshape(-1, 3), axis=0).max()) or 1.0
    keep = np.ones((mu, mv), bool)
    keep[np.ptp(G, axis=1).max(axis=1) <= 1e-9 * size, :] = False
    keep[:, np.ptp(G, axis=0).max(axis=1) <= 1e-9 * size] = False
    if not keep.any():
        keep[:] = True
    cand = np.nonzero(keep.ravel())[0]
    _, k = cKDTree(G.reshape(-1, 3)[cand]).query(X)
    idx = cand[k]
    return np.stack([us[idx // mv], vs[idx % mv]], -1)


def project_points_many(surfaces: list, sid, X: np.ndarray, iters: int = 40, groups=None, per_point: bool = False):
    """`project_points` of points X (N, 3) onto surfaces[sid[i]], all surfaces at once: the
    starts per surface, the Newton steps for every point together through one `SurfacePack`.
    groups: as for `project_points` (ids across all the points); per_point: each point stops
    on its own once its step is under 1e-12 of the domain (groups ignored).  Returns uv (N, 2),
    dist (N,)."""
    from .nurbs.batch import SurfacePack, _last

    X = np.asarray(X, dtype=np.float64).reshape(-1, 3)
    sid = np.asarray(sid, np.int64)
    n = len(X)
    uv = np.zeros((n, 2))
    if n == 0:
        return uv, np.zeros(0)
    order = np.argsort(sid, kind="stable")
    cut = np.flatnonzero(np.diff(sid[order])) + 1
    for rows in np.split(order, cut):
        uv[rows] = _projection_starts(surfaces[int(sid[rows[0]])], X[rows])
    used = np.unique(sid)
    local = np.searchsorted(used, sid)
    pack = SurfacePack([surfaces[int(i)] for i in used])
    closed_directions_many([surfaces[int(i)] for i in used])
    dom = np.array([[*surfaces[int(i)].domain[0], *surfaces[int(i)].domain[1]] for i in used], np.float64)
    per = np.array([closed_directions(surfaces[int(i)]) for i in used], bool).reshape(-1, 2)
    lo, hi = dom[local][:, [0, 2]], dom[local][:, [1, 3]]
    span = hi - lo
    cl = per[local]
    groups = np.zeros(n, np.int64) if groups is None else np.asarray(groups, np.int64)
    # each surface's points are its own group family: groups never span two surfaces
    gkey = np.unique(np.stack([sid, groups], 1), axis=0, return_inverse=True)[1].ravel()
    u, v = uv[:, 0].copy(), uv[:, 1].copy()
    live = np.ones(n, bool)
    for _ in range(iters):
        i = np.nonzero(live)[0]
        D = pack.derivatives(local[i], u[i], v[i], 2)
        S, Su, Sv = _last(D[0, 0]), _last(D[1, 0]), _last(D[0, 1])
        Suu, Suv, Svv = _last(D[2, 0]), _last(D[1, 1]), _last(D[0, 2])
        r = S - X[i]
        fu = np.einsum("ij,ij->i", r, Su)
        fv = np.einsum("ij,ij->i", r, Sv)
        a = np.einsum("ij,ij->i", Su, Su) + np.einsum("ij,ij->i", r, Suu)
        b = np.einsum("ij,ij->i", Su, Sv) + np.einsum("ij,ij->i", r, Suv)
        c = np.einsum("ij,ij->i", Sv, Sv) + np.einsum("ij,ij->i", r, Svv)
        lam = 1e-9 * (np.abs(a) + np.abs(c)) + 1e-300
        a, c = a + lam, c + lam
        det = a * c - b * b
        bad = ~(np.abs(det) > 1e-14 * np.abs(a * c))
        det = np.where(bad, 1.0, det)
        du = np.where(bad, fu / a, (c * fu - b * fv) / det)
        dv = np.where(bad, fv / c, (a * fv - b * fu) / det)
        # no step longer than a quarter of the domain
        hu, hv = span[i, 0], span[i, 1]
        du = np.clip(du, -0.25 * hu, 0.25 * hu)
        dv = np.clip(dv, -0.25 * hv, 0.25 * hv)
        ui, vi = u[i] - du, v[i] - dv
        u[i] = np.where(cl[i, 0], lo[i, 0] + np.mod(ui - lo[i, 0], np.where(hu > 0, hu, 1.0)), np.clip(ui, lo[i, 0], hi[i, 0]))
        v[i] = np.where(cl[i, 1], lo[i, 1] + np.mod(vi - lo[i, 1], np.where(hv > 0, hv, 1.0)), np.clip(vi, lo[i, 1], hi[i, 1]))
        # a group is done when all its points stepped by under 1e-12 of the domain
        moving = (np.abs(du) > 1e-12 * hu) | (np.abs(dv) > 1e-12 * hv)
        live[i] = moving if per_point else np.isin(gkey[i], gkey[i][moving])
        if not live.any():
            break
    dist = np.linalg.norm(pack.evaluate(local, u, v) - X, axis=1)
    return np.stack([u, v], -1), dist


def join_poles(surface, uv: np.ndarray, rel_tol: float = 1e-7) -> np.ndarray:
    """A projected polyline through a pole (a collapsed row, where one parameter moves nothing)
    made to run along the collapsed edge: each point there becomes two, taking that parameter
    from the polyline's last point before and first point after it (a projection leaves it
    arbitrary)."""
    uv = np.asarray(uv, dtype=np.float64)
    n = len(uv)
    if n < 3:
        return uv
    (u0, u1), (v0, v1) = surface.domain
    D = surface.derivatives(uv[:, 0], uv[:, 1], 1)
    lo, hi = surface.bounds()
    tol = rel_tol * max(float(np.linalg.norm(hi - lo)), 1e-300)
    for k, free in ((1, np.linalg.norm(D[0, 1], axis=1) * (v1 - v0) <= tol),
                    (0, np.linalg.norm(D[1, 0], axis=1) * (u1 - u0) <= tol)):
        if not free.any() or free.all():
            continue
        idx = np.arange(n)
        prev = np.maximum.accumulate(np.where(~free, idx, -1))
        nxt = np.minimum.accumulate(np.where(~free, idx, n)[::-1])[::-1]
        fi = np.nonzero(free)[0]
        before = uv[np.where(prev[fi] >= 0, prev[fi], nxt[fi]), k]
        after = uv[np.where(nxt[fi] < n, nxt[fi], prev[fi]), k]
        rep = np.where(free, 2, 1)
        start = np.cumsum(rep) - rep
        out = np.repeat(uv, rep, axis=0)
        out[start[fi], k] = before
        out[start[fi] + 1, k] = after
        uv, n = out, len(out)
        if k == 1:  # recompute for the other direction on the new points
            D = surface.derivatives(uv[:, 0], uv[:, 1], 1)
    return uv


def closed_directions(surface, rel_tol: float = 1e-7) -> tuple[bool, bool]:
    """Whether the surface closes on itself in u (S(u0, v) = S(u1, v)) and in v."""
    cached = surface._closed_cache
    if cached is None:
        closed_directions_many([surface], rel_tol)
        cached = surface._closed_cache
    return cached


def closed_directions_many(surfaces: list, rel_tol: float = 1e-7) -> None:
    """`closed_directions` of many surfaces, evaluated in one `SurfacePack` pass and cached on
    each: 9 points along each pair of opposite edges, equal within rel_tol of the control net's
    size."""
    from .nurbs.batch import SurfacePack

    surfaces = [s for s in surfaces if s._closed_cache is None]
    if not surfaces:
        return
    n = len(surfaces)
    dom = np.array([[*s.domain[0], *s.domain[1]] for s in surfaces], np.float64)
    u0, u1, v0, v1 = (dom[:, k:k + 1] for k in range(4))
    t = np.linspace(0, 1, 9)[None, :]
    uu = np.concatenate([np.repeat(u0, 9, 1), np.repeat(u1, 9, 1), u0 + t * (u1 - u0), u0 + t * (u1 - u0)], 1)
    vv = np.concatenate([v0 + t * (v1 - v0), v0 + t * (v1 - v0), np.repeat(v0, 9, 1), np.repeat(v1, 9, 1)], 1)
    X = SurfacePack(surfaces).evaluate(np.repeat(np.arange(n), 36), uu.ravel(), vv.ravel()).reshape(n, 4, 9, 3)
    size = np.array([float(np.linalg.norm(np.subtract(*s.bounds()[::-1]))) for s in surfaces])
    tol = rel_tol * np.maximum(size, 1e-300)
    cu = np.linalg.norm(X[:, 0] - X[:, 1], axis=-1).max(axis=1) <= tol
    cv = np.linalg.norm(X[:, 2] - X[:, 3], axis=-1).max(axis=1) <= tol
    for s, a, b in zip(surfaces, cu.tolist(), cv.tolist()):
        s._closed_cache = (bool(a), bool(b))


def unwrap(surface, uv: np.ndarray) -> np.ndarray:
    """Densely sampled parameters made continuous across the seams of the surface's closed
    directions (a step over half a period is taken the short way round)."""
    (u0, u1), (v0, v1) = surface.domain
    uv = np.array(uv, dtype=np.float64)
    for k, (T, c) in enumerate(zip((u1 - u0, v1 - v0), closed_directions(surface))):
        if c and len(uv) > 1:
            d = np.diff(uv[:, k])
            uv[1:, k] -= np.cumsum(np.round(d / T) * (np.abs(d) > 0.5 * T)) * T
    return uv


def shift_to_join(surface, a_end: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """uv moved by whole periods of the closed directions so that it starts nearest a_end,
    unless the straight step from a_end to its start runs along a collapsed edge (a cone's apex,
    a sphere's pole: one point in model space), which joins them as they are."""
    (u0, u1), (v0, v1) = surface.domain
    uv = np.array(uv, dtype=np.float64)
    if not any(closed_directions(surface)):
        return uv
    f = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    step = a_end[None, :] + f[:, None] * (uv[0] - a_end)[None, :]
    # the step evaluated round the closed directions (clipped, a step of a whole period away
    # from the domain would read as one point), clipped in the others
    cu, cv = closed_directions(surface)
    su = u0 + np.mod(step[:, 0] - u0, u1 - u0) if cu and u1 > u0 else np.clip(step[:, 0], u0, u1)
    sv = v0 + np.mod(step[:, 1] - v0, v1 - v0) if cv and v1 > v0 else np.clip(step[:, 1], v0, v1)
    X = surface.evaluate(su, sv)
    lo, hi = surface.bounds()
    if np.linalg.norm(X - X[:1], axis=1).max() <= 1e-6 * float(np.linalg.norm(hi - lo)):
        return uv
    for k, (T, c) in enumerate(zip((u1 - u0, v1 - v0), closed_directions(surface))):
        if c:
            uv[:, k] -= np.round((uv[0, k] - a_end[k]) / T) * T
    return uv


def _clip_half(P: np.ndarray, k: int, c: float, keep_below: bool) -> np.ndarray:
    """Sutherland-Hodgman: the closed polygon P (last point = first) clipped to x_k <= c (or >=)."""
    if len(P) < 2:
        return P
    a, b = P[:-1], P[1:]
    ina = (a[:, k] <= c) if keep_below else (a[:, k] >= c)
    inb = (b[:, k] <= c) if keep_below else (b[:, k] >= c)
    den = b[:, k] - a[:, k]
    t = np.where(den != 0, (c - a[:, k]) / np.where(den != 0, den, 1), 0.0)
    X = a + t[:, None] * (b - a)
    X[:, k] = c
    # per edge: the crossing (if the edge crosses), then its end point (if inside)
    cross = ina != inb
    pts = np.stack([X, b], 1)
    take = np.stack([cross, inb], 1)
    out = pts[take]
    if len(out) == 0:
        return np.zeros((0, 2))
    return np.vstack([out, out[:1]])


def clip_to_rect(P: np.ndarray, lo, hi) -> np.ndarray:
    """A closed polygon clipped to the rectangle [lo, hi] (closed result, possibly empty)."""
    for k in (0, 1):
        P = _clip_half(P, k, lo[k], keep_below=False)
        P = _clip_half(P, k, hi[k], keep_below=True)
        if len(P) == 0:
            break
    return P


def fit_loops_to_domain(surface, loops: list, interior_left: bool | None = None) -> list:
    """Trim loops brought into the surface's domain across the seams of its closed directions.

    The loops must be continuous (see `unwrap`).  On a closed direction of period T (the
    domain's length) a loop is moved by whole periods to overlap the domain most.  A loop
    that still crosses the domain's edge (a trim from -pi/2 to pi/2 on a 0..2pi torus) is cut
    into the pieces of its copies shifted by -T, 0 and +T that fall inside: their even-odd union
    is the face.  A loop that goes once around the closed direction (its ends a period apart)
    is closed through the far side of the other parameter, so that two such loops bound the
    band between them.  A single such loop (a hemisphere's equator) bounds the side its face
    lies on: `interior_left` says whether that is to the left of the loop's direction in (u, v)
    (a B-rep loop runs counter-clockwise about its face's normal); unknown, the far side in
    the other parameter."""
    (u0, u1), (v0, v1) = surface.domain
    closed = closed_directions(surface)
    lo, hi = np.array([u0, v0]), np.array([u1, v1])
    T = hi - lo
    def opened(lp):
        """A loop closed by repeating its first point across a period: the repeat dropped."""
        lp = np.array(lp, dtype=np.float64)
        if len(lp) > 2 and np.all(lp[-1] == lp[0]):
            step = np.abs(lp[-1] - lp[-2])
            if any(closed[k] and step[k] > 0.5 * T[k] for k in (0, 1)):
                return lp[:-1]
        return lp
    loops = [opened(lp) for lp in loops]
    n_wrapping = sum(1 for lp in loops for k in (0, 1)
                     if closed[k] and abs(lp[-1, k] - lp[0, k]) > 0.5 * T[k])
    out = []
    first_side = None
    for lp in loops:
        wraps = [False, False]
        for k in (0, 1):
            if not closed[k]:
                continue
            if abs(lp[-1, k] - lp[0, k]) > 0.5 * T[k]:
                wraps[k] = True
            c = 0.5 * (lp[:, k].min() + lp[:, k].max())
            lp[:, k] -= np.round((c - 0.5 * (lo[k] + hi[k])) / T[k]) * T[k]
        for k in (0, 1):
            if wraps[k]:  # around the closed direction k: close through the far side of the other
                j = 1 - k
                side = +1
                if first_side is not None:
                    side = first_side
                elif interior_left is not None and n_wrapping % 2 == 1:
                    # moving along +u the left is +v; along +v the left is -u
                    d = np.sign(lp[-1, k] - lp[0, k])
                    side = int(d if k == 0 else -d) * (1 if interior_left else -1)
                first_side = side
                far = hi[j] + 0.5 * T[j] if side > 0 else lo[j] - 0.5 * T[j]
                a, b = lp[0].copy(), lp[-1].copy()
                a[j] = b[j] = far
                lp = np.vstack([lp, b, a, lp[:1]])
        eps = 1e-9 * T
        if np.all(lp.min(0) >= lo - eps) and np.all(lp.max(0) <= hi + eps):
            out.append(lp)
            continue
        shifts = [np.array([su, sv]) for su in ((-1, 0, 1) if closed[0] else (0,))
                  for sv in ((-1, 0, 1) if closed[1] else (0,))]
        for sh in shifts:
            piece = clip_to_rect(lp + sh * T, lo, hi)
            if len(piece) >= 4 and abs(_signed_area(piece)) > 1e-12 * T[0] * T[1]:
                out.append(piece)
    return out


def segment(surface, box, pad: float = 1e-3):
    """The same surface on the sub-domain box = (u0, u1, v0, v1) (padded by `pad` of the domain,
    kept inside it): knots inserted to full multiplicity at the cuts (Boehm), the control net
    outside dropped.  The trim loops' parameters stay valid; the net hugs the trimmed face, so
    the scene's bounds (and the default camera) frame what is drawn.  Returns the surface
    itself when the box covers nearly all of its domain."""
    (a0, a1), (b0, b1) = surface.domain
    u0, u1, v0, v1 = box
    pu, pv = pad * (a1 - a0), pad * (b1 - b0)
    u0, u1 = max(a0, u0 - pu), min(a1, u1 + pu)
    v0, v1 = max(b0, v0 - pv), min(b1, v1 + pv)
    if not (u1 > u0 and v1 > v0) or (u1 - u0 > 0.9 * (a1 - a0) and v1 - v0 > 0.9 * (b1 - b0)):
        return surface
    s = surface
    for d, lo, hi in (("u", u0, u1), ("v", v0, v1)):
        p = s.degree_u if d == "u" else s.degree_v
        for x in (lo, hi):
            U = s.knots_u if d == "u" else s.knots_v
            m = int(np.sum(U == x))
            if m < p + 1:
                s = s.insert_knot(d, x, p + 1 - m)
        U = s.knots_u if d == "u" else s.knots_v
        first = int(np.nonzero(U == lo)[0][0])
        last = int(np.nonzero(U == hi)[0][-1])
        Q = s.Pw if d == "u" else s.Pw.transpose(1, 0, 2)
        Q = Q[first: last - p]
        Unew = U[first: last + 1]
        if d == "v":
            Q = Q.transpose(1, 0, 2)
        s = s._from_homogeneous(np.ascontiguousarray(Q), Unew if d == "u" else s.knots_u,
                                Unew if d == "v" else s.knots_v)
    s.trim_loops = surface.trim_loops
    return s


def _signed_area(loop: np.ndarray) -> float:
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


# ---------------------------------------------------------------------------- boundaries
def _surface_loops(s):
    loops = loops_of(s)
    if loops is not None:
        return loops
    (u0, u1), (v0, v1) = s.domain
    f = np.linspace(0, 1, 33)[:-1]
    return [np.concatenate([np.stack([u0 + (u1 - u0) * f, np.full_like(f, v0)], -1),
                            np.stack([np.full_like(f, u1), v0 + (v1 - v0) * f], -1),
                            np.stack([u1 - (u1 - u0) * f, np.full_like(f, v1)], -1),
                            np.stack([np.full_like(f, u0), v1 - (v1 - v0) * f], -1), [[u0, v0]]])]


SUB = 8  # pieces per loop segment measuring its length along the surface


def _sample_loops(surfaces, loops, step: float):
    """Loops (surface, uv polyline) resampled in uv so that their 3D samples are at most `step`
    apart along the surface (each segment's length measured over SUB pieces, so an edge whose
    ends meet, a full circle, is sampled too), all surfaces at once: the loops [(surface, uv)],
    and the points and unit normals of all their samples."""
    from .nurbs.batch import SurfacePack

    pack = SurfacePack(surfaces)
    dom = np.array([[*sf.domain[0], *sf.domain[1]] for sf in surfaces], np.float64).reshape(-1, 4)

    def clamp(f, uv):
        return np.stack([np.clip(uv[:, 0], dom[f, 0], dom[f, 1]), np.clip(uv[:, 1], dom[f, 2], dom[f, 3])], -1)

    lens = np.array([len(lp) for _, lp in loops], np.int64)
    UV = np.concatenate([lp for _, lp in loops])
    lf = np.repeat(np.array([i for i, _ in loops], np.int64), lens)
    last = np.cumsum(lens) - 1
    seg = np.setdiff1d(np.arange(len(UV)), last)  # segment a -> a + 1 within each loop
    f = np.arange(SUB + 1) / SUB
    sub = UV[seg, None, :] + f[None, :, None] * (UV[seg + 1] - UV[seg])[:, None, :]
    sf = np.repeat(lf[seg], SUB + 1)
    X = pack.evaluate(sf, *clamp(sf, sub.reshape(-1, 2)).T).reshape(len(seg), SUB + 1, 3)
    L = np.linalg.norm(np.diff(X, axis=1), axis=2).sum(1)
    k = np.maximum(1, np.ceil(L / step).astype(np.int64))  # straight edges keep their 2 points
    rep = np.repeat(np.arange(len(seg)), k)
    t = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
    pts = UV[seg][rep] + (UV[seg + 1] - UV[seg])[rep] * t[:, None]
    # each loop: its segments' samples, then its last point
    owner = np.repeat(np.arange(len(loops)), lens - 1)[rep]
    key = np.r_[owner * 2, np.arange(len(loops)) * 2 + 1]
    allp = np.concatenate([pts, UV[last]])
    order = np.argsort(key, kind="stable")
    allp = allp[order]
    cnt = np.bincount(np.r_[owner, np.arange(len(loops))], minlength=len(loops))
    fl = np.repeat(np.array([i for i, _ in loops], np.int64), cnt)
    Pt, Nt = pack.points_normals(fl, *clamp(fl, allp).T)
    cut = np.cumsum(cnt)[:-1]
    recs = [(i, lp) for (i, _), lp in zip(loops, np.split(allp, cut))]
    return recs, Pt, Nt


def classify_boundaries(scene, rel_tol: float = 1e-4):
    """Sample every trim loop and classify each point: shared with another surface or not, and the
    angle between the two surfaces' normals there.

    Returns
    -------
    list of (surface_index0, loop uv (n, 2) closed, shared (n,) bool, angle_deg (n,), other (n,) int)
        `other` is the index of the neighbouring surface (-1 where unshared).  The angle is
        arccos |n_a . n_b| (face orientation in files is not reliable), so 0 at a tangent join.
    """
    # view-independent: cached on the scene, keyed by its surfaces' trim loops (objects)
    key = (rel_tol, tuple(id(s) for s in scene.surfaces), tuple(id(s.trim_loops) for s in scene.surfaces))
    cached = getattr(scene, "_classify_cache", None)
    if cached is not None and cached[0] == key:
        return cached[1]
    out = _classify_boundaries(scene, rel_tol)
    scene._classify_cache = (key, out)
    return out


def trim_neighbours(scene, rel_tol: float = 1e-4) -> list:
    """0-based pairs (a, b), a < b, of trimmed surfaces that share a stretch of trim boundary
    (`classify_boundaries`)."""
    pairs = set()
    for i, _, shared, _, other in classify_boundaries(scene, rel_tol):
        for o in np.unique(other[shared & (other >= 0)]):
            if int(o) != i:
                pairs.add((min(i, int(o)), max(i, int(o))))
    return sorted(pairs)


def _classify_boundaries(scene, rel_tol: float):
    surfaces = scene.surfaces
    lo, hi = scene.bounds()
    step = float(np.linalg.norm(hi - lo)) / SAMPLES_PER_DIAGONAL
    loops = [(i, lp) for i, sf in enumerate(surfaces) for lp in _surface_loops(sf)]
    if not loops:
        return []
    recs, P, N = _sample_loops(surfaces, loops, step)
    sid = np.concatenate([np.full(len(r[1]), r[0]) for r in recs])
    # polyline neighbours (for point-to-segment distances)
    lens = np.array([len(r[1]) for r in recs])
    starts = np.cumsum(lens) - lens
    local = np.arange(len(P)) - np.repeat(starts, lens)
    nxt = np.where(local + 1 < np.repeat(lens, lens), np.arange(len(P)) + 1, np.arange(len(P)))
    prv = np.where(local > 0, np.arange(len(P)) - 1, np.arange(len(P)))
    # closed loops (last point = first) wrap round: the first point's previous is the one before last
    ends = starts + lens - 1
    closed = (lens > 2) & np.all(np.concatenate([r[1][:1] for r in recs]) == np.concatenate([r[1][-1:] for r in recs]), 1)
    nxt[ends[closed]] = starts[closed] + 1
    prv[starts[closed]] = ends[closed] - 1
    tol = rel_tol * float(np.linalg.norm(hi - lo))
    tree = cKDTree(P)
    # a point of another surface, or of the same surface far away in its parameters (the two
    # sides of a closed surface's seam): the nearest among the k nearest, k growing for the points
    # whose own loop is sampled densely enough to fill them
    UV = np.concatenate([r[1] for r in recs])
    span = np.array([[np.ptp(surfaces[r[0]].domain[0]), np.ptp(surfaces[r[0]].domain[1])] for r in recs])
    span = np.repeat(span, [len(r[1]) for r in recs], axis=0)
    has = np.zeros(len(P), bool)
    jj3 = np.full((len(P), 3), -1, np.int64)
    todo = np.arange(len(P))
    k = 16
    while len(todo):
        kk = min(k, len(P))
        _, j = tree.query(P[todo], k=kk, distance_upper_bound=4.0 * step)
        j = np.atleast_2d(j).reshape(len(todo), kk)
        jc = np.minimum(j, len(P) - 1)
        far_uv = np.any(np.abs(UV[jc] - UV[todo, None, :]) > 0.25 * span[todo, None, :], axis=2)
        other = ((sid[jc] != sid[todo, None]) | far_uv) & (j < len(P))
        # the first three foreign points (the nearest's segments may both lead away from the
        # point: a corner of the foreign loop where its edge meets the seam)
        rank = np.argsort(~other, axis=1, kind="stable")[:, :3]
        r = np.arange(len(todo))[:, None]
        ok3 = other[r, rank]
        found = ok3[:, 0]
        has[todo[found]] = True
        jj3[todo[found]] = np.where(ok3, j[r, rank], -1)[found]
        # no foreign point among them, all of them within reach: look further
        full = j[:, -1] < len(P)
        todo = todo[~found & full]
        if kk == len(P):
            break
        k *= 8
    # distance to the two segments around each of those foreign points, allowing for the
    # segments' own sagitta (a chord of length L turning by theta at its ends bulges L theta / 8),
    # the foreign polyline's and the point's own loop's (a point inside a chord lies off the curve)
    d1, d0 = P[nxt] - P, P - P[prv]
    n0, n1 = np.linalg.norm(d0, axis=1), np.linalg.norm(d1, axis=1)
    cth = np.einsum("ij,ij->i", d0, d1) / np.maximum(n0 * n1, 1e-300)
    bend = np.maximum(n0, n1) * np.arccos(np.clip(np.where((n0 > 0) & (n1 > 0), cth, 1.0), -1.0, 1.0)) / 8.0
    own = np.maximum(bend, np.maximum(bend[prv], bend[nxt]))
    excess = np.full(len(P), np.inf)  # distance beyond the allowance, best over the candidates
    jj = np.arange(len(P))
    for c in range(3):
        jc = jj3[:, c]
        okc = jc >= 0
        jc = np.where(okc, jc, 0)
        d = np.full(len(P), np.inf)
        for nb in (nxt, prv):
            a, b = P[jc], P[nb[jc]]
            ab = b - a
            t = np.clip(np.einsum("ij,ij->i", P - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
            d = np.minimum(d, np.linalg.norm(P - (a + t[:, None] * ab), axis=1))
        ex = np.where(okc, d - tol - np.minimum(bend[jc] + own, 4.0 * tol), np.inf)
        better = ex < excess
        excess[better], jj[better] = ex[better], jc[better]
    shared = has & (excess <= 0.0)
    cosang = np.abs(np.einsum("ij,ij->i", N, N[jj]))
    angle = np.degrees(np.arccos(np.clip(cosang, 0, 1)))
    angle[~shared] = 180.0
    out, o = [], 0
    for (i, lp) in recs:
        n = len(lp)
        out.append((i, lp, shared[o:o + n], angle[o:o + n], np.where(shared[o:o + n], sid[jj[o:o + n]], -1)))
        o += n
    return out


def trim_boundary_curves(scene, crease_angle: float | None = None, tangent: bool = False, kinds: bool = False,
                         rel_tol: float = 1e-4):
    """Boundary lines from the trim loops of a scene with trimmed surfaces.

    A loop point is drawn where it is unshared, or shared with a surface meeting it at an angle
    above the crease angle (default: the scene style's).  Tangent joins (shared, angle below it)
    are returned too when `tangent` is True (to be drawn thin).  A shared line is returned once,
    on the lower-numbered surface.

    Parameters
    ----------
    scene : Scene
    crease_angle : float, optional
        Degrees (default: the scene style's).
    tangent : bool
        Also return tangent joins.
    kinds : bool
        Return 4-tuples with the kind 'boundary' or 'tangent'.
    rel_tol : float
        Sharing tolerance relative to the scene's diagonal.

    Returns
    -------
    list of (surface_index0, uv polyline (n, 2), closed) — or with a fourth element, the kind.
        Empty when no surface of the scene is trimmed.
    """
    surfaces = scene.surfaces
    if not any(loops_of(s) is not None for s in surfaces):
        return []
    crease = scene.style.crease_angle if crease_angle is None else float(crease_angle)
    out = []
    for i, lp, shared, angle, other in classify_boundaries(scene, rel_tol):
        boundary = ~shared | ((angle > crease) & (other > i))
        tan = shared & (angle <= crease) & (other > i)
        for mask, kind in ((boundary, "boundary"), (tan, "tangent")):
            if kind == "tangent" and not tangent:
                continue
            for run, closed in _runs(lp, mask):
                out.append((i, run, closed, kind) if kinds else (i, run, closed))
    return out


def _runs(lp: np.ndarray, mask: np.ndarray):
    """Maximal runs of a closed polyline (last point == first) where mask holds; a run covering
    the whole loop is returned closed."""
    m = mask[:-1] if len(mask) == len(lp) else mask
    n = len(m)
    if n == 0 or not m.any():
        return []
    if m.all():
        return [(lp, True)]
    # rotate so the loop starts at an undrawn point: runs then never wrap
    s = int(np.argmin(m))
    order = (np.arange(n + 1) + s) % n
    mm = m[order[:-1]]
    pts = lp[:-1][order]
    edges = np.diff(np.r_[0, mm.astype(np.int8), 0])
    begin, end = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    runs = []
    for b, e in zip(begin, end):
        seg = pts[max(b - 1, 0): min(e + 1, n + 1)]  # extend to the neighbouring points: no gaps at joints
        if len(seg) >= 2:
            runs.append((seg, False))
    return runs


__all__ = [
    "clamp_uv",
    "classify_boundaries",
    "inside_trim",
    "mesh_area",
    "tessellate_trimmed",
    "trim_boundary_curves",
    "trimmed_area",
]
