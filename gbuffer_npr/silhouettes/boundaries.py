"""View-independent lines on the NURBS: surface boundaries and creases (thesis 4.1.1).

Boundaries (Gooch 1998, after Hamann's "unshared" boundaries): every surface boundary is sampled
and matched against all others (and the opposite side of the same surface, for closed seams),
forward or reversed, with a tolerance relative to the scene's size.  Collapsed boundaries (a pole,
a degenerate patch edge, or one shorter than 1% of its surface) are no line; unshared ones are
lines; shared ones are lines only where the two surfaces meet at an angle: the bend between the
cross-boundary tangents of the two sides (orientation-free: a smooth join has them opposite)
exceeds the crease angle.

Creases: isolines at interior knots of multiplicity >= degree (where the surface may be only C0),
kept where the normals on the two sides of the knot actually differ by more than the crease angle.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

SIDES = ("u0", "u1", "v0", "v1")
MATCH_REL = 1e-6  # boundary match tolerance, relative to the scene's bounding diagonal
COLLAPSED_REL = 1e-2  # a boundary shorter than this fraction of its surface's size is collapsed
N_SIG = 9  # samples per boundary for matching


@dataclass
class LineSpec:
    """One view-independent line: a parameter segment on one surface, with an on/off mask rule."""

    kind: str  # 'boundary' | 'crease'
    surface: int  # 0-based
    fixed: str  # 'u' or 'v': the parameter held fixed
    value: float  # its value
    t0: float  # range of the running parameter
    t1: float
    partner: tuple | None = None  # (surface, side, reversed) for a shared boundary
    side: str | None = None


@dataclass
class BoundaryModel:
    """Boundary classification of a scene's surfaces (built once)."""

    specs: list = field(default_factory=list)
    collapsed: list = field(default_factory=list)  # (surface, side)
    shared: list = field(default_factory=list)  # (sa, side_a, sb, side_b, reversed)


def _sides_uv(dom, side, t):
    """(u, v) at fraction t along boundary `side` (an index into SIDES) of the domain
    dom = (..., 4) = u0, u1, v0, v1; dom[..., 0], side and t broadcast together."""
    dom = np.asarray(dom, np.float64)
    u0, u1, v0, v1 = dom[..., 0], dom[..., 1], dom[..., 2], dom[..., 3]
    on_u = np.asarray(side) < 2
    upper = np.asarray(side) % 2 == 1
    fixed = np.where(on_u, np.where(upper, u1, u0), np.where(upper, v1, v0))
    run = np.where(on_u, v0 + (v1 - v0) * t, u0 + (u1 - u0) * t)
    return np.where(on_u, fixed, run), np.where(on_u, run, fixed)


def _side_params(s, side, t):
    """(u, v) at fractions t along boundary `side` ('u0', 'u1', 'v0' or 'v1') of surface s."""
    (u0, u1), (v0, v1) = s.domain
    return _sides_uv([u0, u1, v0, v1], SIDES.index(side), np.asarray(t, np.float64))


def build_boundaries(surfaces) -> BoundaryModel:
    """Classify every boundary of every surface: collapsed, unshared, or shared (with partner)."""
    from scipy.spatial import cKDTree

    f = np.linspace(0.0, 1.0, N_SIG)
    ns = len(surfaces)
    sig = np.empty((ns, 4, N_SIG, 3))
    size = np.empty(ns)
    for i, s in enumerate(surfaces):
        for k, side in enumerate(SIDES):
            u, v = _side_params(s, side, f)
            sig[i, k] = s.evaluate(u, v)
        lo, hi = s.bounds()
        size[i] = np.linalg.norm(hi - lo)
    flat = sig.reshape(-1, N_SIG, 3)
    allp = flat.reshape(-1, 3)
    diag = float(np.linalg.norm(allp.max(0) - allp.min(0))) or 1.0
    tol = MATCH_REL * diag
    length = np.linalg.norm(np.diff(flat, axis=1), axis=-1).sum(1)
    collapsed = length <= COLLAPSED_REL * np.repeat(size, 4)
    model = BoundaryModel()
    partner = {}
    tree = cKDTree(flat[:, N_SIG // 2])
    for a, b in sorted(tree.query_pairs(10 * tol)):
        if collapsed[a] or collapsed[b] or a in partner or b in partner:
            continue
        fwd = np.abs(flat[a] - flat[b]).max() <= 10 * tol
        rev = np.abs(flat[a] - flat[b][::-1]).max() <= 10 * tol
        if fwd or rev:
            partner[a] = (b, bool(rev and not fwd))
            partner[b] = (a, bool(rev and not fwd))
            model.shared.append((a // 4, SIDES[a % 4], b // 4, SIDES[b % 4], bool(rev and not fwd)))
    for i, s in enumerate(surfaces):
        (u0, u1), (v0, v1) = s.domain
        for k, side in enumerate(SIDES):
            g = 4 * i + k
            if collapsed[g]:
                model.collapsed.append((i, side))
                continue
            fixed = "u" if side[0] == "u" else "v"
            value = {"u0": u0, "u1": u1, "v0": v0, "v1": v1}[side]
            t0, t1 = (v0, v1) if fixed == "u" else (u0, u1)
            if g in partner:
                b, rev = partner[g]
                if b < g:
                    continue  # each shared pair once
                model.specs.append(LineSpec("boundary", i, fixed, value, t0, t1, (b // 4, SIDES[b % 4], rev), side))
            else:
                model.specs.append(LineSpec("boundary", i, fixed, value, t0, t1, None, side))
        for fixed in ("u", "v"):
            t0, t1 = (v0, v1) if fixed == "u" else (u0, u1)
            for val in s.c0_isolines(fixed):
                model.specs.append(LineSpec("crease", i, fixed, float(val), t0, t1))
    return model


EVAL_CHUNK = 1 << 16  # points per batched surface evaluation (bounds its temporaries)
LINE_BATCH = 1 << 20  # line samples (or probes) handled together in `sample_lines` (bounds its flat arrays)


def _chunked(fn, sid, u, v) -> tuple:
    """fn(sid, u, v) -> tuple of per-point arrays, over consecutive chunks of the points, joined."""
    parts = [fn(sid[i:i + EVAL_CHUNK], u[i:i + EVAL_CHUNK], v[i:i + EVAL_CHUNK])
             for i in range(0, max(len(u), 1), EVAL_CHUNK)]
    return tuple(np.concatenate(p) for p in zip(*parts))


def _points(pack, sid, u, v) -> np.ndarray:
    """Points (N, 3) of pack's surfaces sid[i] at (u[i], v[i])."""
    return _chunked(lambda s, a, b: (pack.evaluate(s, a, b),), sid, u, v)[0]


def _inward_tangents(Su, Sv, side):
    """Unit tangents (N, 3) across boundaries side[i] (indices into SIDES), pointing into the
    surface, perpendicular to the boundary, from the partial derivatives Su, Sv (N, 3) there;
    NaN where the boundary or the cross direction degenerates."""
    on_u = (np.asarray(side) < 2)[:, None]
    sign = np.where(np.asarray(side) % 2 == 0, 1.0, -1.0)[:, None]
    along, across = np.where(on_u, Sv, Su), np.where(on_u, Su, Sv)
    T = along / np.linalg.norm(along, axis=-1, keepdims=True).clip(1e-300)
    c = across - np.sum(across * T, -1, keepdims=True) * T
    nc = np.linalg.norm(c, axis=-1, keepdims=True)
    scale = np.linalg.norm(across, axis=-1, keepdims=True) + np.linalg.norm(along, axis=-1, keepdims=True)
    degenerate = (nc <= 1e-9 * scale) | (np.linalg.norm(along, axis=-1, keepdims=True) <= 1e-9 * scale)
    return np.where(degenerate, np.nan, sign * c / nc.clip(1e-300))


class _SpecTable:
    """The fields of many LineSpecs as arrays (one entry per spec), with the surfaces' domains."""

    def __init__(self, surfaces, specs):
        self.dom = np.array([[*s.domain[0], *s.domain[1]] for s in surfaces], np.float64).reshape(-1, 4)
        self.crease = np.array([sp.kind == "crease" for sp in specs], bool)
        self.surface = np.array([sp.surface for sp in specs], np.int64)
        self.fixed_u = np.array([sp.fixed == "u" for sp in specs], bool)
        self.value = np.array([sp.value for sp in specs], np.float64)
        self.t0 = np.array([sp.t0 for sp in specs], np.float64)
        self.t1 = np.array([sp.t1 for sp in specs], np.float64)
        self.paired = np.array([sp.partner is not None for sp in specs], bool)
        self.side = np.array([SIDES.index(sp.side) if sp.side else 0 for sp in specs], np.int64)
        self.partner = np.array([sp.partner[0] if sp.partner else 0 for sp in specs], np.int64)
        self.partner_side = np.array([SIDES.index(sp.partner[1]) if sp.partner else 0 for sp in specs], np.int64)
        self.rev = np.array([bool(sp.partner[2]) if sp.partner else False for sp in specs], bool)

    def uv(self, k, t):
        """(u, v) of the points at running parameters t[i] along specs k[i]."""
        fu = self.fixed_u[k]
        val = self.value[k]
        return np.where(fu, val, t), np.where(fu, t, val)

    def linspace(self, idx, n):
        """np.linspace(t0, t1, n[i]) of specs idx[i], end to end: (spec index, t) per point."""
        k = np.repeat(idx, n)
        first = np.cumsum(n) - n
        step = (self.t1[idx] - self.t0[idx]) / (n - 1)
        t = (np.arange(len(k)) - np.repeat(first, n)) * np.repeat(step, n) + self.t0[k]
        t[first + n - 1] = self.t1[idx]
        return k, t


def _line_masks(pack, table: _SpecTable, k, t, crease_angle: float) -> np.ndarray:
    """Where the points t[i] (running parameter) along specs k[i] are drawn (`line_mask` of
    many specs at once): the inward tangents of both sides of every shared boundary point, and
    the normals a little before and after every crease point, each in one batched evaluation."""
    cos_lim = np.cos(np.radians(crease_angle))
    mask = np.ones(len(t), bool)
    sel = np.nonzero(table.paired[k] & ~table.crease[k])[0]
    if sel.size:
        kk = k[sel]
        f = (t[sel] - table.t0[kk]) / (table.t1[kk] - table.t0[kk])
        sa, sb = table.surface[kk], table.partner[kk]
        ua, va = _sides_uv(table.dom[sa], table.side[kk], f)
        ub, vb = _sides_uv(table.dom[sb], table.partner_side[kk], np.where(table.rev[kk], 1.0 - f, f))

        def tangents(sid, u, v):
            D = pack.derivatives(sid, u, v, 1)
            return D[1, 0].T, D[0, 1].T

        Su, Sv = _chunked(tangents, np.r_[sa, sb], np.r_[ua, ub], np.r_[va, vb])
        T = _inward_tangents(Su, Sv, np.r_[table.side[kk], table.partner_side[kk]])
        bend_cos = -np.sum(T[:len(sel)] * T[len(sel):], -1)  # 1 for a smooth join, -1 for a fin; NaN where degenerate
        mask[sel] = bend_cos < cos_lim  # NaN (a pole on the boundary) is no line
    sel = np.nonzero(table.crease[k])[0]
    if sel.size:
        kk = k[sel]
        sid = table.surface[kk]
        fu = table.fixed_u[kk]
        dom = table.dom[sid]
        eps = 1e-7 * np.where(fu, dom[:, 1] - dom[:, 0], dom[:, 3] - dom[:, 2])
        a, b = table.value[kk] - eps, table.value[kk] + eps
        ts = t[sel]
        u = np.r_[np.where(fu, a, ts), np.where(fu, b, ts)]
        v = np.r_[np.where(fu, ts, a), np.where(fu, ts, b)]
        N = _chunked(lambda s, uu, vv: pack.points_normals(s, uu, vv)[1:], np.r_[sid, sid], u, v)[0]
        mask[sel] = np.sum(N[:len(sel)] * N[len(sel):], -1) < cos_lim
    return mask


def line_mask(surfaces, spec: LineSpec, t: np.ndarray, crease_angle: float) -> np.ndarray:
    """Where along spec (running parameter values t) the line is drawn."""
    from ..nurbs.batch import SurfacePack

    ids = [spec.surface] + ([spec.partner[0]] if spec.partner is not None else [])
    local = replace(spec, surface=0, partner=None if spec.partner is None else (1, *spec.partner[1:]))
    sub = [surfaces[i] for i in ids]
    t = np.asarray(t, np.float64)
    return _line_masks(SurfacePack(sub), _SpecTable(sub, [local]), np.zeros(len(t), np.int64), t, crease_angle)


def _sample_counts(pack, table: _SpecTable, idx, camera, size, seg_px: float) -> np.ndarray:
    """Samples per line idx[i]: about one per seg_px of its length in the image, measured on 65
    probes (at least 9, at most 20001; 65 where the length is not finite)."""
    k, t = table.linspace(idx, np.full(len(idx), 65))
    px = camera.project(_points(pack, table.surface[k], *table.uv(k, t)), size).reshape(len(idx), 65, 2)
    L = np.nansum(np.linalg.norm(np.diff(px, axis=1), axis=-1), axis=1)
    return np.where(np.isfinite(L), np.clip(np.ceil(L / seg_px) + 1, 9, 20001), 65).astype(np.int64)


def _drawn_runs(pack, table: _SpecTable, specs, idx, n, crease_angle: float) -> list:
    """The runs where lines idx[i], sampled at n[i] points each, are drawn (`sample_lines`'s
    dicts, in order): masks at all samples, then the points of the lines drawn anywhere, the
    runs cut from those flat arrays."""
    k, t = table.linspace(idx, n)
    mask = _line_masks(pack, table, k, t, crease_angle)
    drawn = np.logical_or.reduceat(mask, np.cumsum(n) - n)
    if not drawn.any():
        return []
    keep = np.repeat(drawn, n)  # the points of the lines drawn anywhere
    k, t, mask = k[keep], t[keep], mask[keep]
    lines, n = idx[drawn], n[drawn]
    first = np.cumsum(n) - n
    last = first + n - 1
    u, v = table.uv(k, t)
    X = _points(pack, table.surface[k], u, v)
    UV = np.stack([u, v], -1)
    extent = (np.maximum.reduceat(X, first) - np.minimum.reduceat(X, first)).max(1)
    closed = np.logical_and.reduceat(mask, first) & (np.linalg.norm(X[first] - X[last], axis=1)
                                                    <= 1e-9 * (extent + 1e-300))
    # runs of mask, none across two lines
    prev_off = np.r_[True, ~mask[:-1]]
    prev_off[first] = True
    next_off = np.r_[~mask[1:], True]
    next_off[last] = True
    starts = np.nonzero(mask & prev_off)[0]
    ends = np.nonzero(mask & next_off)[0] + 1
    line_of = np.searchsorted(first, starts, side="right") - 1
    out = []
    for a, b, j in zip(starts.tolist(), ends.tolist(), line_of.tolist()):
        if b - a < 2:
            continue
        c = bool(closed[j])
        spec = specs[lines[j]]
        b = b - 1 if c else b
        out.append(dict(kind=spec.kind, surface=spec.surface, uv=UV[a:b], xyz=X[a:b], closed=c))
    return out


def _batches(sizes) -> list:
    """Consecutive runs of indices into sizes, each adding up to about LINE_BATCH at most (one
    index at least)."""
    g = (np.cumsum(sizes) - sizes) // LINE_BATCH
    return np.split(np.arange(len(sizes)), np.flatnonzero(np.diff(g)) + 1)


def sample_lines(surfaces, model: BoundaryModel, camera, size, crease_angle: float, seg_px: float = 1.0):
    """Sample every boundary and crease line for a view, split into runs where it is drawn.

    Returns a list of dicts: kind, surface (0-based), uv (n, 2), xyz (n, 3), closed.
    Points are about seg_px apart in the image (at least 9 per line).

    The lines are evaluated together through one `SurfacePack`, in batches of about LINE_BATCH
    points: first their probes (`_sample_counts`), then their samples (`_drawn_runs`).
    """
    from ..nurbs.batch import SurfacePack

    specs = model.specs
    if not specs:
        return []
    pack = SurfacePack(surfaces)
    table = _SpecTable(surfaces, specs)
    n = np.concatenate([_sample_counts(pack, table, idx, camera, size, seg_px)
                        for idx in _batches(np.full(len(specs), 65))])
    return [run for idx in _batches(n) for run in _drawn_runs(pack, table, specs, idx, n[idx], crease_angle)]


# ---------------------------------------------------------------------------- junctions
JUNCTION_NEAR = 0.25  # an unshared boundary within this fraction of its length of another surface (sunk in)
JUNCTION_GRID = 129  # samples per direction on the attached surface
OTHER_GRID = 97  # samples per direction on each surface it may meet


def _components(n, shared):
    """Connected components of surfaces glued along shared boundaries."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if not shared:
        return np.arange(n)
    e = np.array([(a, b) for a, _, b, _, _ in shared])
    G = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    return connected_components(G, directed=False)[1]


def contour_grid(F: np.ndarray, valid: np.ndarray):
    """Marching squares on a grid of values F (Nu, Nv): the zero set as polylines of fractional
    grid coordinates [(points (n, 2), closed)], linear interpolation, ambiguous cells resolved by
    the sign of the cell mean.  Cells with an invalid corner are skipped."""
    from .srfnode import _chain, cell_segments

    Nu, Nv = F.shape
    S = F >= 0
    c00, c10, c11, c01 = S[:-1, :-1], S[1:, :-1], S[1:, 1:], S[:-1, 1:]
    ok = valid[:-1, :-1] & valid[1:, :-1] & valid[1:, 1:] & valid[:-1, 1:]
    ch = np.stack([c00 != c10, c10 != c11, c01 != c11, c00 != c01], -1) & ok[..., None]
    # edge ids: u-edges (i,j)-(i+1,j): i*Nv + j; v-edges (i,j)-(i,j+1): off + i*(Nv-1) + j
    off = (Nu - 1) * Nv
    I, J = np.meshgrid(np.arange(Nu - 1), np.arange(Nv - 1), indexing="ij")
    ce = np.stack([I * Nv + J, off + (I + 1) * (Nv - 1) + J, I * Nv + J + 1, off + I * (Nv - 1) + J], -1)
    nch = ch.sum(-1)
    cells = np.nonzero(nch.ravel() > 0)[0]
    if cells.size == 0:
        return []
    ch2, ce2 = ch.reshape(-1, 4)[cells], ce.reshape(-1, 4)[cells]
    xe = np.unique(ce2[ch2])
    isu = xe < off
    i = np.where(isu, xe // Nv, (xe - off) // (Nv - 1))
    j = np.where(isu, xe % Nv, (xe - off) % (Nv - 1))
    fa = F[i, j]
    fb = np.where(isu, F[np.minimum(i + 1, Nu - 1), j], F[i, np.minimum(j + 1, Nv - 1)])
    t = np.clip(fa / (fa - fb), 0, 1)
    pts = np.stack([i + np.where(isu, t, 0), j + np.where(isu, 0, t)], -1).astype(float)
    ii, jj = cells // (Nv - 1), cells % (Nv - 1)
    c4 = np.stack([F[ii, jj], F[ii + 1, jj], F[ii + 1, jj + 1], F[ii, jj + 1]], -1)
    seg = cell_segments(ch2, np.searchsorted(xe, ce2), c4)
    return [(pts[idx], closed) for idx, closed in _chain(len(xe), seg, np.zeros((0, 2), np.int64)) if len(idx) >= 2]


def build_junctions(surfaces, model: BoundaryModel):
    """Junction lines: where a surface attached by an unshared boundary to another (a spout or a
    handle sunk into a body) meets it, the intersection curve, kept where the two surfaces meet at
    more than the crease angle.  Found as the zero set, on the attached surface's parameter grid,
    of the signed distance to the other surfaces (nearest of dense samples, with their normals).

    Returns a list of dicts like `sample_lines` (kind 'boundary', uv on the attached surface) with
    `cos`, |n_A . n_B| per point (`junction_lines` keeps the runs meeting at an angle).
    """
    from scipy.spatial import cKDTree

    n = len(surfaces)
    comp = _components(n, model.shared)
    cache = {}

    def samples(k):
        if k not in cache:
            s = surfaces[k]
            (u0, u1), (v0, v1) = s.domain
            us, vs = np.linspace(u0, u1, OTHER_GRID), np.linspace(v0, v1, OTHER_GRID)
            P, N = s.points_normals_grid(us, vs)
            edge = np.zeros((OTHER_GRID, OTHER_GRID), bool)
            edge[0], edge[-1], edge[:, 0], edge[:, -1] = True, True, True, True
            cache[k] = (P.reshape(-1, 3), N.reshape(-1, 3), edge.ravel())
        return cache[k]

    out = []
    f = np.linspace(0, 1, 33)
    for spec in model.specs:
        if spec.kind != "boundary" or spec.partner is not None:
            continue
        a = spec.surface
        sA = surfaces[a]
        u, v = _side_params(sA, spec.side, f)
        Xb = sA.evaluate(u, v)
        L = float(np.linalg.norm(np.diff(Xb, axis=0), axis=1).sum())
        lo, hi = Xb.min(0) - JUNCTION_NEAR * L, Xb.max(0) + JUNCTION_NEAR * L
        others = []
        for k in range(n):
            if comp[k] == comp[a]:
                continue
            blo, bhi = surfaces[k].bounds()
            if np.all(bhi >= lo) and np.all(blo <= hi):
                others.append(k)
        if not others:
            continue
        P = np.concatenate([samples(k)[0] for k in others])
        Nn = np.concatenate([samples(k)[1] for k in others])
        Ed = np.concatenate([samples(k)[2] for k in others])
        tree = cKDTree(P, balanced_tree=False, compact_nodes=False)
        d, _ = tree.query(Xb, distance_upper_bound=JUNCTION_NEAR * L)
        if not np.median(d) <= JUNCTION_NEAR * L:
            continue
        (u0, u1), (v0, v1) = sA.domain
        us, vs = np.linspace(u0, u1, JUNCTION_GRID), np.linspace(v0, v1, JUNCTION_GRID)
        PA, _ = sA.points_normals_grid(us, vs)
        dd, idx = tree.query(PA.reshape(-1, 3), distance_upper_bound=0.5 * L)
        near = np.isfinite(dd)
        idx = np.where(near, idx, 0)
        sd = np.einsum("ij,ij->i", PA.reshape(-1, 3) - P[idx], Nn[idx]).reshape(PA.shape[:2])
        valid = (~Ed[idx] & near).reshape(PA.shape[:2])
        for pts, closed in contour_grid(sd, valid):
            uu = np.interp(pts[:, 0], np.arange(JUNCTION_GRID), us)
            vv = np.interp(pts[:, 1], np.arange(JUNCTION_GRID), vs)
            X = sA.evaluate(uu, vv)
            nA = sA.normals(uu, vv)
            _, j = tree.query(X)
            out.append(dict(kind="boundary", surface=a, uv=np.stack([uu, vv], -1), xyz=X, closed=bool(closed),
                            cos=np.abs(np.sum(nA * Nn[j], -1))))
    return out


def junction_lines(junctions, crease_angle: float):
    """The runs of the junction curves where the surfaces meet at more than the crease angle."""
    cos_lim = np.cos(np.radians(crease_angle))
    out = []
    for jn in junctions:
        ok = jn["cos"] < cos_lim
        if np.all(ok):
            out.append({k: jn[k] for k in ("kind", "surface", "uv", "xyz", "closed")})
            continue
        m = np.concatenate([[False], ok, [False]]).astype(np.int8)
        for s0, s1 in zip(np.nonzero(np.diff(m) == 1)[0], np.nonzero(np.diff(m) == -1)[0]):
            if s1 - s0 >= 2:
                out.append(dict(kind="boundary", surface=jn["surface"], uv=jn["uv"][s0:s1], xyz=jn["xyz"][s0:s1],
                                closed=False))
    return out
