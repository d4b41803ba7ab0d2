"""Sub-pixel strokes from the image edges: the edge pass's crossings joined into line segments,
per-pixel line data, vector chains (SVG), and the figures that score a drawing against true lines.

Crossings (shaders/edges.frag, `edges.detect_edges`): every pair of 4-neighbour pixels holding a
discontinuity carries where between the two pixel centres its line crosses.  The pixel centres are
the vertices of a dual grid; the crossings lie on its edges and, inside each dual cell, are joined
as marching squares joins the zero crossings of a field (`cell_segments`, the same rules as
shaders/strokes_cells.comp, from which shaders/strokes_scatter.comp and strokes.comp draw them):

- two crossings make one segment;
- three make a T-junction: the two on opposite edges are the through line, the third a stub to
  its nearest point on it;
- four make two segments: the pairing of equal kinds, else the shorter pairing.

A crossing with no partner in either of its cells ends its line there; a lone crossing is no line,
and nor is the ring of crossings around a pixel unlike all four of its neighbours (a pinhole).

Coordinates are the contract's continuous pixel coordinates: x right, y down, pixel (c, r)
covering [c, c+1) x [r, r+1) with its centre at (c + 0.5, r + 0.5).

References
----------
W. E. Lorensen and H. E. Cline, "Marching cubes", SIGGRAPH 1987 (the 2D case: marching squares).
T. Saito and T. Takahashi, "Comprehensible rendering of 3-D shapes", SIGGRAPH 1990.
X. Jiang et al., "StrokeGen: a real-time stroke generation system", EGSR 2022 (chaining edge
pixels into vector strokes).
"""
from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np
from scipy.spatial import cKDTree

BIT_CONTOUR, BIT_CREASE, BIT_PART = 1, 2, 4
KIND_NAMES = {BIT_CONTOUR: "contour", BIT_CREASE: "crease", BIT_PART: "part"}


@dataclass(frozen=True, eq=False)
class Segments:
    """Line segments of the dual cells: a, b (n, 2) pixel coordinates; kinds (n,) uint8 bits;
    node_a, node_b (n,) int64 ids of the endpoints (a crossing's pair, or a T-junction's foot)
    for chaining."""

    a: np.ndarray
    b: np.ndarray
    kinds: np.ndarray
    node_a: np.ndarray
    node_b: np.ndarray
    cell: np.ndarray  # (n,) flat index r * (W - 1) + c of the dual cell holding the segment
    stub: np.ndarray | None = None  # (n,) bool: a T-junction's stub


def _closest(p, a, b):
    ab = b - a
    h = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    return a + h[..., None] * ab


def cell_segments(crossings: dict) -> Segments:
    """Join the crossings of every dual cell into segments (rules in the module notes).

    Parameters
    ----------
    crossings : dict
        float32 (H, W) `t_h`, `t_v` and uint8 (H, W) `kinds_h`, `kinds_v` (`EdgeMaps.crossings`).

    Returns
    -------
    Segments
    """
    th, tv = np.asarray(crossings["t_h"], np.float64), np.asarray(crossings["t_v"], np.float64)
    kh, kv = np.asarray(crossings["kinds_h"], np.uint8), np.asarray(crossings["kinds_v"], np.uint8)
    H, W = th.shape
    empty = Segments(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, np.uint8), np.zeros(0, np.int64),
                     np.zeros(0, np.int64), np.zeros(0, np.int64))
    if H < 2 or W < 2:
        return empty
    # the cells' edges in cyclic order 0 bottom (larger row), 1 right, 2 top, 3 left
    K = np.stack([kh[1:, :-1], kv[:-1, 1:], kh[:-1, :-1], kv[:-1, :-1]], -1)
    valid = K > 0
    n = valid.sum(-1)
    r, c = np.nonzero(n >= 2)
    if len(r) == 0:
        return empty
    Kc = K[r, c]
    vc = valid[r, c]
    nc = n[r, c]
    ox, oy = c + 0.5, r + 0.5
    X = np.empty((len(r), 4, 2))
    X[:, 0] = np.stack([ox + np.nan_to_num(th[r + 1, c]), oy + 1.0], -1)
    X[:, 1] = np.stack([ox + 1.0, oy + np.nan_to_num(tv[r, c + 1])], -1)
    X[:, 2] = np.stack([ox + np.nan_to_num(th[r, c]), oy], -1)
    X[:, 3] = np.stack([ox, oy + np.nan_to_num(tv[r, c])], -1)
    # node ids: horizontal pair (r, c) -> r W + c; vertical -> H W + r W + c; a T-junction's foot
    # -> 2 H W + cell
    N = np.stack([(r + 1) * W + c, H * W + r * W + c + 1, r * W + c, H * W + r * W + c], -1).astype(np.int64)
    cell = (r * (W - 1) + c).astype(np.int64)
    rows = np.arange(len(r))
    out_a, out_b, out_k, out_na, out_nb, out_cell, out_stub = [], [], [], [], [], [], []

    def emit(sel, ia, ib, pa=None, pb=None, na=None, nb=None, k=None, stub=False):
        out_stub.append(np.full(int(np.count_nonzero(sel)), stub))
        pa = X[rows[sel], ia] if pa is None else pa
        pb = X[rows[sel], ib] if pb is None else pb
        out_a.append(pa)
        out_b.append(pb)
        out_k.append(k if k is not None else (Kc[rows[sel], ia] | Kc[rows[sel], ib]))
        out_na.append(N[rows[sel], ia] if na is None else na)
        out_nb.append(N[rows[sel], ib] if nb is None else nb)
        out_cell.append(cell[sel])

    two = nc == 2
    if two.any():
        f = np.argmax(vc, 1)
        s = 3 - np.argmax(vc[:, ::-1], 1)
        # a ring around an isolated pixel (crossings on all four of its pairs): the corner that
        # edges f, s share when they are adjacent
        iso = np.zeros((H, W), bool)
        iso[:, 1:-1] = (kh[:, 1:-1] > 0) & (kh[:, :-2] > 0)
        iso[1:-1, :] &= (kv[1:-1, :] > 0) & (kv[:-2, :] > 0)
        iso[[0, -1], :] = False
        # corners (row offset, col offset) of edge pairs: (0, 1) bottom-right, (1, 2) top-right,
        # (2, 3) top-left, (3, 0) bottom-left
        cr = np.array([[1, 1], [0, 1], [0, 0], [1, 0]])
        adj = (s - f) == 1
        k_ = np.where(adj, f, 3)
        ring = (adj | ((f == 0) & (s == 3))) & iso[r + cr[k_, 0], c + cr[k_, 1]]
        two &= ~ring
        if two.any():
            emit(two, f[two], s[two])
    three = nc == 3
    if three.any():
        m = np.argmin(vc[three], 1)
        t1, t2, st = (m + 1) % 4, (m + 3) % 4, (m + 2) % 4
        R = rows[three]
        A, B, S = X[R, t1], X[R, t2], X[R, st]
        foot = _closest(S, A, B)
        fid = 2 * H * W + cell[three]
        kt = Kc[R, t1] | Kc[R, t2]
        emit(three, t1, None, pb=foot, nb=fid, k=kt)
        emit(three, t2, None, pb=foot, nb=fid, k=kt)
        emit(three, st, None, pb=foot, nb=fid, k=Kc[R, st], stub=True)
    four = nc == 4
    if four.any():
        R = rows[four]
        k4 = Kc[R]
        cross = (k4[:, 0] == k4[:, 2]) & (k4[:, 1] == k4[:, 3]) & (k4[:, 0] != k4[:, 1])
        X4 = X[R]
        la = np.linalg.norm(X4[:, 0] - X4[:, 1], axis=1) + np.linalg.norm(X4[:, 2] - X4[:, 3], axis=1)
        lb = np.linalg.norm(X4[:, 1] - X4[:, 2], axis=1) + np.linalg.norm(X4[:, 3] - X4[:, 0], axis=1)
        q = np.where(cross[:, None], [0, 2, 1, 3], np.where((la <= lb)[:, None], [0, 1, 2, 3], [1, 2, 3, 0]))
        emit(four, q[:, 0], q[:, 1])
        emit(four, q[:, 2], q[:, 3])
    return Segments(np.concatenate(out_a), np.concatenate(out_b), np.concatenate(out_k).astype(np.uint8),
                    np.concatenate(out_na), np.concatenate(out_nb), np.concatenate(out_cell), np.concatenate(out_stub))


def offsets_directions(mask: np.ndarray, crossings: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per marked pixel, the nearest point of its line relative to the pixel centre and the line's
    unit direction there, from the segments of the four dual cells around the pixel.

    Parameters
    ----------
    mask : bool (H, W)
        The marked pixels (e.g. `EdgeMaps.lines`).
    crossings : dict
        `EdgeMaps.crossings`.

    Returns
    -------
    offset, direction : float32 (H, W, 2) in pixels (x right, y down), NaN where `mask` is False
        or no segment lies around the pixel (a lone crossing).
    """
    H, W = mask.shape
    off = np.full((H, W, 2), np.nan, np.float32)
    dirn = np.full((H, W, 2), np.nan, np.float32)
    seg = cell_segments(crossings)
    r, c = np.nonzero(mask)
    if len(r) == 0 or len(seg.a) == 0:
        return off, dirn
    Wc, Hc = W - 1, H - 1
    # up to 4 segments per cell (a T-junction has 3): a table cell -> segment indices
    order = np.argsort(seg.cell, kind="stable")
    sc = seg.cell[order]
    first = np.searchsorted(sc, sc, side="left")
    slot = np.arange(len(sc)) - first
    table = np.full((Hc * Wc, 4), -1, np.int64)
    table[sc, np.minimum(slot, 3)] = order
    cand = []
    for dr, dc in ((-1, -1), (-1, 0), (0, -1), (0, 0)):
        rr, cc = r + dr, c + dc
        ok = (rr >= 0) & (cc >= 0) & (rr < Hc) & (cc < Wc)
        idx = np.where(ok[:, None], table[np.clip(rr, 0, Hc - 1) * Wc + np.clip(cc, 0, Wc - 1)], -1)
        cand.append(idx)
    cand = np.concatenate(cand, 1)  # (m, 16)
    P = np.stack([c + 0.5, r + 0.5], -1)
    A = seg.a[np.maximum(cand, 0)]
    B = seg.b[np.maximum(cand, 0)]
    Q = _closest(P[:, None, :], A, B)
    d = np.linalg.norm(Q - P[:, None, :], axis=-1)
    d = np.where(cand >= 0, d, np.inf)
    best = np.argmin(d, 1)
    have = np.isfinite(d[np.arange(len(r)), best])
    j = np.arange(len(r))
    q = Q[j, best]
    ab = B[j, best] - A[j, best]
    ab /= np.maximum(np.linalg.norm(ab, axis=1, keepdims=True), 1e-12)
    off[r[have], c[have]] = (q - P)[have]
    dirn[r[have], c[have]] = ab[have]
    return off, dirn


def _primary(kinds: np.ndarray) -> np.ndarray:
    """One kind per segment for grouping: contour over part over crease."""
    return np.where(kinds & BIT_CONTOUR, BIT_CONTOUR, np.where(kinds & BIT_PART, BIT_PART, BIT_CREASE)).astype(np.uint8)


def _by_position(seg: Segments) -> Segments:
    """Endpoint ids by position (a crossing on a cell's corner coincides with its neighbours'),
    zero-length segments dropped."""
    pts = np.round(np.concatenate([seg.a, seg.b]) * 4096.0).astype(np.int64)
    _, ids = np.unique(pts, axis=0, return_inverse=True)
    ids = ids.ravel()
    m = len(seg.a)
    keep = ids[:m] != ids[m:]
    return Segments(seg.a[keep], seg.b[keep], seg.kinds[keep], ids[:m][keep], ids[m:][keep], seg.cell[keep],
                    None if seg.stub is None else seg.stub[keep])


def _chain_labels(seg: Segments):
    """Chain label per segment (chains broken at junctions and kind changes), and each
    segment's two endpoint degrees before splitting."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(seg.a)
    kind = _primary(seg.kinds)
    nodes = np.concatenate([seg.node_a, seg.node_b])
    inc_kind = np.concatenate([kind, kind])
    uniq, inv, deg = np.unique(nodes, return_inverse=True, return_counts=True)
    kmin = np.full(len(uniq), 255, np.int64)
    kmax = np.zeros(len(uniq), np.int64)
    np.minimum.at(kmin, inv, inc_kind)
    np.maximum.at(kmax, inv, inc_kind)
    split = (deg[inv] > 2) | (kmin[inv] != kmax[inv])
    vid = np.where(split, len(uniq) + np.arange(2 * m), inv)
    nv = len(uniq) + 2 * m
    g = coo_matrix((np.ones(m), (vid[:m], vid[m:])), shape=(nv, nv)).tocsr()
    ncomp, lab = connected_components(g + g.T, directed=False)
    d = deg[inv]
    return lab[vid[:m]], (d[:m], d[m:]), ncomp


def chain_segments(seg: Segments, simplify_px: float = 0.1, min_px: float = 2.0) -> list[tuple[str, np.ndarray, bool]]:
    """Chains of segments: polylines broken at junctions (three or more segments at a point) and
    where the kind changes, each simplified (Ramer-Douglas-Peucker, `simplify_px`).  T-junction
    stubs shorter than a pixel (a crossing on a cell's corner, under the through line's ink) and
    open chains shorter than `min_px` (specks) are left out.

    Returns
    -------
    list of (kind name, (n, 2) float pixel coordinates, closed)
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components, depth_first_order

    seg = _by_position(seg)
    if len(seg.a) == 0:
        return []
    # spurs: short open branches hanging off a junction (a crossing on a cell's corner makes a
    # spurious T); dropped before chaining, so that the through line chains as one
    lab, nodes_deg, ncomp = _chain_labels(seg)
    seg_len = np.linalg.norm(seg.b - seg.a, axis=1)
    comp_len = np.bincount(lab, seg_len, ncomp)
    free = (nodes_deg[0] == 1) | (nodes_deg[1] == 1)
    at_junction = (nodes_deg[0] > 2) | (nodes_deg[1] > 2)
    comp_free = np.bincount(lab, free, ncomp) > 0
    comp_junction = np.bincount(lab, at_junction, ncomp) > 0
    spur = comp_free & comp_junction & (comp_len < min_px)
    keep = ~spur[lab]
    seg = Segments(seg.a[keep], seg.b[keep], seg.kinds[keep], seg.node_a[keep], seg.node_b[keep], seg.cell[keep],
                   None if seg.stub is None else seg.stub[keep])
    m = len(seg.a)
    if m == 0:
        return []
    kind = _primary(seg.kinds)
    # incidences (segment, end): split a node where it joins more than two segments or two
    # segments of different kinds, so that every chain is a path or a cycle of one kind
    nodes = np.concatenate([seg.node_a, seg.node_b])
    inc_kind = np.concatenate([kind, kind])
    uniq, inv, deg = np.unique(nodes, return_inverse=True, return_counts=True)
    kmin = np.full(len(uniq), 255, np.int64)
    kmax = np.zeros(len(uniq), np.int64)
    np.minimum.at(kmin, inv, inc_kind)
    np.maximum.at(kmax, inv, inc_kind)
    split = (deg[inv] > 2) | (kmin[inv] != kmax[inv])
    vid = np.where(split, len(uniq) + np.arange(2 * m), inv)
    ua, ub = vid[:m], vid[m:]
    pos = np.zeros((len(uniq) + 2 * m, 2))
    pos[ua], pos[ub] = seg.a, seg.b
    nv = len(pos)
    g = coo_matrix((np.ones(m), (ua, ub)), shape=(nv, nv)).tocsr()
    g = g + g.T
    ncomp, lab = connected_components(g, directed=False)
    used = np.zeros(nv, bool)
    used[ua] = used[ub] = True
    vdeg = np.asarray((g > 0).sum(1)).ravel()
    comp_kind = np.zeros(ncomp, np.uint8)
    comp_kind[lab[ua]] = kind
    # a start per component: an end (degree 1) where there is one, else any vertex (a cycle)
    verts = np.nonzero(used)[0]
    is_end = vdeg[verts] == 1
    start = np.full(ncomp, -1, np.int64)
    start[lab[verts[~is_end]]] = verts[~is_end]
    start[lab[verts[is_end]]] = verts[is_end]
    closed_c = np.ones(ncomp, bool)
    closed_c[lab[verts[is_end]]] = False
    import cv2

    out = []
    for comp in np.unique(lab[verts]):  # one graph walk per chain, in C
        order = depth_first_order(g, int(start[comp]), directed=False, return_predecessors=False)
        pts = pos[order]
        closed = bool(closed_c[comp]) and len(pts) > 2
        if not closed and float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) < min_px:
            continue
        if len(pts) > 2 and simplify_px > 0:
            pts = cv2.approxPolyDP(pts.astype(np.float32).reshape(-1, 1, 2), float(simplify_px), closed).reshape(-1, 2)
        out.append((KIND_NAMES[int(comp_kind[comp])], np.asarray(pts, np.float64), closed))
    return out


def edges_to_svg(crossings: dict, size, style) -> str:
    """An SVG document of the image edges as vector chains (one path per chain, grouped by kind:
    contour, part, crease), widths from the style as the renderer draws them."""
    from .scene import line_widths

    W, H = int(size[0]), int(size[1])
    widths, white = line_widths(style, H)
    chains = chain_segments(cell_segments(crossings))
    out = ['<?xml version="1.0" encoding="UTF-8" standalone="no"?>',
           f'<svg xmlns="http://www.w3.org/2000/svg" version="1.1" width="{W}" height="{H}" viewBox="0 0 {W} {H}">',
           '<title>gbuffer-npr image edges</title>',
           f'<rect x="0" y="0" width="{W}" height="{H}" fill="white"/>']
    for i, name in ((1, "crease"), (2, "part"), (0, "contour")):
        w = float(widths[i]) if float(widths[i]) > 0 else float(widths.max())
        colour = "white" if white[i] else "black"
        out.append(f'<g id={quoteattr(name)} fill="none" stroke="{colour}" stroke-linecap="round" '
                   f'stroke-linejoin="round" stroke-width="{max(w, 0.25):.3f}">')
        for kind, pts, closed in chains:
            if kind == name and len(pts) >= 2:
                d = "M" + " ".join(f"{x:.3f},{y:.3f}" for x, y in pts) + (" Z" if closed else "")
                out.append(f'<path d={quoteattr(d)}/>')
        out.append("</g>")
    out.append("</svg>")
    return "\n".join(out) + "\n"


# ------------------------------------------------------------------ scoring a drawing
def coverage(d: np.ndarray, width: float) -> np.ndarray:
    """Ink of a pixel at distance `d` from a line's centre: a band of the width box-filtered by the
    pixel (a pixel's profile scaled by the width below one pixel), as shaders/strokes.comp draws."""
    w = float(width)
    return np.clip(0.5 * max(w, 1.0) + 0.5 - d, 0.0, 1.0) * min(w, 1.0)


def ideal_stroke(points: np.ndarray, size, width: float) -> np.ndarray:
    """Darkness (H, W) in [0, 1] of an ideal anti-aliased stroke along densely sampled true line
    points (n, 2) (<= 0.05 px apart): the same profile at each pixel centre's exact distance."""
    W, H = int(size[0]), int(size[1])
    yy, xx = np.mgrid[0:H, 0:W]
    P = np.stack([xx.ravel() + 0.5, yy.ravel() + 0.5], -1)
    reach = 0.5 * max(width, 1.0) + 0.5
    d = np.full(len(P), np.inf)
    if len(points):
        d, _ = cKDTree(points).query(P, distance_upper_bound=reach + 0.5)
    return coverage(np.where(np.isfinite(d), d, 1e9), width).reshape(H, W)


def _bilinear(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """img sampled at continuous pixel coordinates (centres at +0.5), 0 outside."""
    from scipy.ndimage import map_coordinates

    return map_coordinates(img, [y - 0.5, x - 0.5], order=1, mode="constant", cval=0.0)


def sample_lines(polylines, gap: float = 0.25) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points <= gap px apart along polylines (each (n, 2)), their unit tangents and line index."""
    P, T, L = [], [], []
    for i, pl in enumerate(polylines):
        pl = np.asarray(pl, float)
        if len(pl) < 2:
            continue
        a, b = pl[:-1], pl[1:]
        seg = b - a
        ln = np.linalg.norm(seg, axis=1)
        ok = np.isfinite(ln) & (ln > 1e-9)
        a, seg, ln = a[ok], seg[ok], ln[ok]
        if len(a) == 0:
            continue
        k = np.maximum(np.ceil(ln / gap).astype(np.int64), 1)
        idx = np.repeat(np.arange(len(a)), k)
        t = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
        P.append(a[idx] + t[:, None] * seg[idx])
        T.append(seg[idx] / ln[idx, None])
        L.append(np.full(len(idx), i))
    if not P:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0, np.int64)
    return np.vstack(P), np.vstack(T), np.concatenate(L)


CHUNK = 20000  # line samples integrated at a time in `stroke_figures`


def stroke_figures(darkness: np.ndarray, polylines, width: float, *, gap: float = 0.25, margin: float = 3.0,
                   others=None) -> dict:
    """How well a drawing draws given true lines: ink across each line and where it sits.

    For every sample along the true lines (visible runs, in pixel coordinates), the darkness is
    integrated across the line (along its normal, out to half the width + 1 px): its ink, and
    the centroid of that ink (its distance from the true line).  Samples with another true line
    within that reach (junctions, close lines) or nearer than `margin` to the image border are
    left out of the line figures.

    Parameters
    ----------
    darkness : float (H, W) in [0, 1]
        1 - the drawing's intensity on a white background with no shading.
    polylines : list of (n, 2) arrays
    width : float
        The drawn line width in pixels.
    others : list of (n, 2) arrays, optional
        Further true lines that are not scored but crowd the scored ones (the other kinds' lines
        when one kind is scored: a sample at a junction with them is left out as well).

    Returns
    -------
    dict with
        centroid_p95_px : 95th percentile of the centroid's distance from the true line;
        ink_spread : median absolute deviation of the ink over its median;
        gap_share : the share of samples whose ink is under half the median;
        stray_share : the share of all ink farther than width / 2 + 1.5 px from every true line;
        n_samples : samples scored.  Figures without samples are None.

    References
    ----------
    P. Bénard and A. Hertzmann, "Line drawings from 3D models: a tutorial", Foundations and
    Trends in Computer Graphics and Vision 11(1-2), 2019.

    Examples
    --------
    An ideal 2 px stroke of a slanted line, scored against that line:

    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 2000)[:, None]
    >>> line = np.array([4.0, 10.3]) + t * np.array([56.0, 20.0])
    >>> fig = stroke_figures(ideal_stroke(line, (64, 40), 2.0), [line[[0, -1]]], 2.0)
    >>> fig["centroid_p95_px"] < 0.05, fig["gap_share"], fig["stray_share"]
    (True, 0.0, 0.0)
    """
    darkness = np.asarray(darkness, np.float64)
    H, W = darkness.shape
    P, T, L = sample_lines(polylines, gap)
    reach = 0.5 * max(width, 1.0) + 1.0
    res = {"centroid_p95_px": None, "ink_spread": None, "gap_share": None, "stray_share": None, "n_samples": 0}
    total = float(darkness.sum())
    if len(P) == 0:
        if total > 0:
            res["stray_share"] = 1.0
        return res
    tree = cKDTree(P)
    # stray ink: pixels whose centre is farther than width/2 + 1.5 from every true line point
    yy, xx = np.nonzero(darkness > 0)
    if total > 0 and len(yy):
        dd, _ = tree.query(np.stack([xx + 0.5, yy + 0.5], -1), distance_upper_bound=0.5 * width + 1.5 + gap)
        res["stray_share"] = float(darkness[yy, xx][~(dd <= 0.5 * width + 1.5)].sum() / total)
    N = np.stack([-T[:, 1], T[:, 0]], -1)
    # crowded: another line's sample within reach + width of the sample, off to the side
    pr = tree.query_pairs(reach + 0.5 * width + 0.5, output_type="ndarray")
    i, j = pr[:, 0], pr[:, 1]
    d = P[j] - P[i]  # each pair once: its offset seen across either sample's line
    crowded = np.zeros(len(P), bool)
    crowded[i[np.abs(d[:, 0] * N[i, 0] + d[:, 1] * N[i, 1]) > 0.75]] = True
    crowded[j[np.abs(d[:, 0] * N[j, 0] + d[:, 1] * N[j, 1]) > 0.75]] = True
    if others:
        Q = sample_lines(others, gap)[0]
        if len(Q):
            # any sample of an unscored line that near: a junction or a close line of another kind
            dq, _ = cKDTree(Q).query(P, distance_upper_bound=reach + 0.5 * width + 0.5)
            crowded |= np.isfinite(dq)
    inside = (P[:, 0] > margin) & (P[:, 0] < W - margin) & (P[:, 1] > margin) & (P[:, 1] < H - margin)
    keep = ~crowded & inside
    if not keep.any():
        return res
    Pk, Nk = P[keep], N[keep]
    # the darkness across each sample, bilinear between pixel centres (piecewise linear along the
    # normal, kinked where it crosses a row or column of centres), summed at ds steps: a tenth of
    # a pixel puts the ink within 1% and the centroid within 0.01 px of the exact integrals
    ds = 0.1
    s = np.arange(-reach, reach + ds / 2, ds)
    ink, first = np.empty(len(Pk)), np.empty(len(Pk))
    for lo in range(0, len(Pk), CHUNK):  # bounded memory: CHUNK x len(s) samples at a time
        hi = min(lo + CHUNK, len(Pk))
        X = Pk[lo:hi, None, 0] + s[None, :] * Nk[lo:hi, None, 0]
        Y = Pk[lo:hi, None, 1] + s[None, :] * Nk[lo:hi, None, 1]
        v = _bilinear(darkness, X.ravel(), Y.ravel()).reshape(X.shape)
        ink[lo:hi], first[lo:hi] = v.sum(1), v @ s
    cent = np.abs(first / np.maximum(ink, 1e-12))
    ink *= ds
    med = float(np.median(ink))
    res["n_samples"] = int(len(ink))
    if med <= 0:
        res["gap_share"] = 1.0
        return res
    inked = ink > 0.5 * med
    res["centroid_p95_px"] = float(np.percentile(cent[inked], 95)) if inked.any() else None
    res["ink_spread"] = float(np.median(np.abs(ink - med)) / med)
    res["gap_share"] = float(np.mean(~inked))
    return res
