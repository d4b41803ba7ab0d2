"""Intersection curves: where two surfaces cross (different parts, or surfaces of one part whose
interiors interpenetrate, like the Newell teapot's spout, handle and knob sunk into the body).

1. Candidates from a view-independent tessellation: for each pair of surfaces whose boxes
   overlap, the triangle pairs whose centroids are closer than their radii allow (k-d trees on
   the centroids) and whose boxes overlap are cut exactly (each triangle against the other's
   plane; the two chords overlap on the planes' common line).  Triangles that share a vertex
   (surfaces glued along a boundary or touching at a corner) are no candidates: a shared
   boundary is no intersection.  The faces of one trimmed part (a B-rep solid) meet only along
   their trim edges, never crossing: only surfaces of different parts are paired there.
2. Each overlap end is a crossing of a mesh edge of one surface with a triangle of the other; it
   is keyed by (edge, triangle), so the segments of neighbouring triangle pairs share their ends
   and chain into polylines per surface pair (`srfnode._chain`).  Where an edge of one mesh
   crosses an edge of the other, neighbouring pairs may key one point twice: coincident ends
   with the same parameters are merged.
3. Every point is refined onto both true surfaces: Newton on S_a(u_a, v_a) = S_b(u_b, v_b) in
   the 4 unknowns with a 4th equation that holds the point in the plane through the seed normal
   to the curve (or, where a parameter would leave its domain, holds that parameter on the
   boundary), vectorised over points.  Chords are then split until neighbours are at most
   `spacing` apart and the new points refined the same way.  Points that do not converge, or
   that sit on a boundary of both surfaces (a seam touching, not crossing), split the curve.
"""
from __future__ import annotations

import numpy as np

TESS_REL = 2e-4  # tessellation tolerance for the candidates, relative to the scene's diagonal
CONVERGED_REL = 1e-11  # |S_a - S_b| below this fraction of the diagonal: on both surfaces
SPACING_REL = 1e-3  # refined points at most this fraction of the diagonal apart
BOUNDARY_REL = 1e-9  # a parameter this close (relative to its range) to a domain end is on it
NEWTON_ITERS = 12
MERGE_REL = 1e-10  # segment ends closer than this fraction of the diagonal are one node


def _tessellation(scene, tol_rel: float):
    from ..tessellate import tessellate

    lo, hi = scene.bounds()
    diag = float(np.linalg.norm(np.asarray(hi) - np.asarray(lo))) or 1.0
    mesh = tessellate(scene, tol_world=tol_rel * diag, cull=False)
    return mesh, diag


def _candidates(P, T, surf, diag, allowed):
    """Triangle pairs (i, j), i on a lower-numbered surface than j, whose boxes overlap and that
    share no vertex position; and the surface pairs that do share one (glued or touching).
    allowed (S, S) bool: which surface pairs may cross."""
    from scipy.spatial import cKDTree

    V = P[T]  # (m, 3, 3)
    lo, hi = V.min(1), V.max(1)
    c = V.mean(1)
    rad = np.linalg.norm(V - c[:, None], axis=-1).max(1)
    area2 = np.linalg.norm(np.cross(V[:, 1] - V[:, 0], V[:, 2] - V[:, 0]), axis=-1)
    live = area2 > (1e-12 * diag) ** 2
    groups = {}  # surface -> (its live triangles, k-d tree of their centroids, largest radius)
    for k in np.unique(surf):
        idx = np.nonzero((surf == k) & live)[0]
        if len(idx):
            groups[int(k)] = (idx, cKDTree(c[idx]), float(rad[idx].max()), lo[idx].min(0), hi[idx].max(0))
    keys = np.array(sorted(groups))
    if len(keys) < 2:
        return np.zeros((0, 2), np.int64), set()
    blo = np.array([groups[k][3] for k in keys])
    bhi = np.array([groups[k][4] for k in keys])
    overlap = np.all(blo[:, None] <= bhi[None], -1) & np.all(blo[None] <= bhi[:, None], -1)
    overlap &= allowed[np.ix_(keys, keys)]
    pairs = []
    for p, q in zip(*np.nonzero(np.triu(overlap, 1))):  # surface pairs whose boxes overlap
        ia, ta, ra = groups[int(keys[p])][:3]
        ib, tb, rb = groups[int(keys[q])][:3]
        sm = ta.sparse_distance_matrix(tb, ra + rb, output_type="ndarray")
        if len(sm):
            pairs.append(np.stack([ia[sm["i"]], ib[sm["j"]]], -1))
    if not pairs:
        return np.zeros((0, 2), np.int64), set()
    pr = np.concatenate(pairs).astype(np.int64)
    i, j = pr[:, 0], pr[:, 1]
    keep = np.all(lo[i] <= hi[j], 1) & np.all(lo[j] <= hi[i], 1)
    i, j = i[keep], j[keep]
    # a shared vertex position: glued along a boundary or touching at a corner
    d = np.linalg.norm(V[i][:, :, None, :] - V[j][:, None, :, :], axis=-1).min((1, 2))
    touch = d <= 1e-9 * diag
    touching = {(int(x), int(y)) for x, y in np.unique(np.stack([surf[i[touch]], surf[j[touch]]], -1), axis=0)}
    return np.stack([i[~touch], j[~touch]], -1), touching


def _chords(Va, Vb):
    """Where triangles Va (k, 3, 3) cross the planes of Vb: signed distances, the two crossed
    edges (local 0..2 as (0,1), (1,2), (2,0)) and their crossing fractions.  A vertex on the
    plane counts as above it (a consistent perturbation)."""
    nb = np.cross(Vb[:, 1] - Vb[:, 0], Vb[:, 2] - Vb[:, 0])
    nb /= np.linalg.norm(nb, axis=-1, keepdims=True)
    d = np.einsum("kij,kj->ki", Va - Vb[:, None, 0], nb)
    s = d >= 0
    e0, e1 = np.array([0, 1, 2]), np.array([1, 2, 0])
    crossed = s[:, e0] != s[:, e1]  # (k, 3): exactly 0 or 2 per triangle
    ok = crossed.sum(1) == 2
    da, db = d[:, e0], d[:, e1]
    with np.errstate(invalid="ignore", divide="ignore"):
        f = np.clip(da / (da - db), 0.0, 1.0)
    order = np.argsort(~crossed, axis=1, kind="stable")[:, :2]  # the two crossed edges
    return ok, order, np.take_along_axis(f, order, 1), nb


def _segments(mesh, pairs):
    """Exact triangle-triangle cuts: per surviving pair, the two overlap ends, each with its
    world point, uv on both surfaces and a key (a mesh edge crossing a triangle)."""
    P, T, UV = mesh.positions, mesh.triangles.astype(np.int64), mesh.uv
    ta, tb = pairs[:, 0], pairs[:, 1]
    Va, Vb = P[T[ta]], P[T[tb]]
    oka, ea, fa, nb = _chords(Va, Vb)
    okb, eb, fb, na = _chords(Vb, Va)
    ok = oka & okb
    L = np.cross(na, nb)
    Ln = np.linalg.norm(L, axis=-1)
    ok &= Ln > 1e-9
    sel = np.nonzero(ok)[0]
    ta, tb, ea, fa, eb, fb, L = ta[sel], tb[sel], ea[sel], fa[sel], eb[sel], fb[sel], L[sel]
    e1 = np.array([1, 2, 0])
    k = np.arange(len(sel))[:, None]

    def ends(tri, e, f):
        vi, vj = T[tri][k, e], T[tri][k, e1[e]]  # (k, 2) vertex indices of the crossed edges
        X = P[vi] + f[..., None] * (P[vj] - P[vi])
        U = UV[vi] + f[..., None] * (UV[vj] - UV[vi])
        return X, U, np.minimum(vi, vj), np.maximum(vi, vj)

    Xa, Ua, a0, a1 = ends(ta, ea, fa)
    Xb, Ub, b0, b1 = ends(tb, eb, fb)
    sa = np.einsum("kij,kj->ki", Xa, L)
    sb = np.einsum("kij,kj->ki", Xb, L)
    oa, ob = np.argsort(sa, 1), np.argsort(sb, 1)  # each chord from low to high along L
    sa, sb = np.take_along_axis(sa, oa, 1), np.take_along_axis(sb, ob, 1)

    def reorder(A, o):
        return np.take_along_axis(A, o[..., None] if A.ndim == 3 else o, 1)

    Xa, Ua, a0, a1 = reorder(Xa, oa), reorder(Ua, oa), reorder(a0, oa), reorder(a1, oa)
    Xb, Ub, b0, b1 = reorder(Xb, ob), reorder(Ub, ob), reorder(b0, ob), reorder(b1, ob)
    lo, hi = np.maximum(sa[:, 0], sb[:, 0]), np.minimum(sa[:, 1], sb[:, 1])
    good = hi > lo
    nv = len(P)

    def at(s, sx, X, U):  # linear along a chord (uv is linear in the triangle, so along the chord)
        w = np.clip((s - sx[:, 0]) / np.maximum(sx[:, 1] - sx[:, 0], 1e-300), 0, 1)[:, None]
        return X[:, 0] + w * (X[:, 1] - X[:, 0]), U[:, 0] + w * (U[:, 1] - U[:, 0])

    out = []
    for end, s in ((0, lo), (1, hi)):
        from_a = (sa[:, end] >= sb[:, end]) if end == 0 else (sa[:, end] <= sb[:, end])
        X_a, U_a = at(s, sa, Xa, Ua)
        X_b, U_b = at(s, sb, Xb, Ub)
        X = np.where(from_a[:, None], X_a, X_b)
        # key: an edge of a crossing a triangle of b, or an edge of b crossing a triangle of a
        edge = np.where(from_a, a0[:, end] * nv + a1[:, end], b0[:, end] * nv + b1[:, end])
        tri = np.where(from_a, tb, ta)
        out.append((X, U_a, U_b, np.stack([from_a.astype(np.int64), edge, tri], -1)))
    g = np.nonzero(good)[0]
    return [(X[g], Ua_[g], Ub_[g], key[g]) for X, Ua_, Ub_, key in out], ta[g], tb[g]


def refine(sa, sb, uva, uvb, X0, tangent, iters: int = NEWTON_ITERS):
    """Newton on S_a(uva) = S_b(uvb) for points near a curve of both surfaces.

    The 4th equation holds (S_a - X0) . tangent = 0 (the plane through the seed normal to the
    curve); where a parameter would leave its domain it is held on the boundary instead.
    Returns uva, uvb (refined, inside the domains) and the residual |S_a - S_b|.
    """
    def derivs(x, rows):
        Da = sa.derivatives(x[:, 0], x[:, 1], 1)
        Db = sb.derivatives(x[:, 2], x[:, 3], 1)
        return Da[0, 0], Da[1, 0], Da[0, 1], Db[0, 0], Db[1, 0], Db[0, 1]

    dom = np.array([sa.domain[0], sa.domain[1], sb.domain[0], sb.domain[1]], float)  # (4, 2)
    n = len(uva)
    lo, hi = np.broadcast_to(dom[:, 0], (n, 4)), np.broadcast_to(dom[:, 1], (n, 4))
    x = newton_on_both(derivs, np.concatenate([uva, uvb], 1).astype(float), lo, hi, X0, tangent, iters)
    res = np.linalg.norm(sa.evaluate(x[:, 0], x[:, 1]) - sb.evaluate(x[:, 2], x[:, 3]), axis=1)
    return x[:, :2], x[:, 2:], res


def newton_on_both(derivs, x, lo, hi, X0, tangent, iters: int, stop_rel: float | None = None):
    """`refine`'s iteration for parameters x (n, 4) = (u_a, v_a, u_b, v_b) in per-point domains
    [lo, hi] (n, 4); derivs(x[rows], rows) gives S_a, S_a,u, S_a,v, S_b, S_b,u, S_b,v at them.
    With stop_rel, a point stops once its step is below stop_rel of its parameter ranges."""
    x = x.copy()
    n = len(x)
    span = hi - lo
    fixed = np.full(n, -1)  # the parameter held on its boundary, per point
    fval = np.zeros(n)
    act = np.arange(n)
    for _ in range(iters):
        if len(act) == 0:
            break
        xa, fx = x[act], fixed[act]
        Pa, Pau, Pav, Pb, Pbu, Pbv = derivs(xa, act)
        m = len(act)
        J = np.zeros((m, 4, 4))
        J[:, :3, 0], J[:, :3, 1], J[:, :3, 2], J[:, :3, 3] = Pau, Pav, -Pbu, -Pbv
        plane = fx < 0
        tg = tangent[act]
        J[plane, 3, 0] = np.einsum("ij,ij->i", Pau[plane], tg[plane])
        J[plane, 3, 1] = np.einsum("ij,ij->i", Pav[plane], tg[plane])
        rhs = np.zeros((m, 4))
        rhs[:, :3] = -(Pa - Pb)
        rhs[plane, 3] = -np.einsum("ij,ij->i", Pa[plane] - X0[act][plane], tg[plane])
        fp = np.nonzero(~plane)[0]
        J[fp, 3, fx[fp]] = 1.0
        rhs[fp, 3] = fval[act[fp]] - xa[fp, fx[fp]]
        det = np.linalg.det(J)
        okd = np.abs(det) > 1e-300
        dx = np.zeros((m, 4))
        if np.any(okd):
            dx[okd] = np.linalg.solve(J[okd], rhs[okd][..., None])[..., 0]
        xn = xa + dx
        # a parameter leaving its domain: held on that boundary from now on (one per point)
        la, ha = lo[act], hi[act]
        below, above = xn < la, xn > ha
        newly = plane & (below | above).any(1)
        if np.any(newly):
            rows = np.nonzero(newly)[0]
            k = np.argmax((np.maximum(la - xn, xn - ha) / (ha - la))[rows], 1)
            fixed[act[rows]] = k
            fval[act[rows]] = np.where(below[rows, k], la[rows, k], ha[rows, k])
        x[act] = np.clip(xn, la, ha)
        if stop_rel is not None:
            act = act[np.any(np.abs(dx) > stop_rel * span[act], 1) | newly]
    return x


def _on_boundary(s, uv):
    (u0, u1), (v0, v1) = s.domain
    eu, ev = BOUNDARY_REL * (u1 - u0), BOUNDARY_REL * (v1 - v0)
    return (uv[:, 0] <= u0 + eu) | (uv[:, 0] >= u1 - eu) | (uv[:, 1] <= v0 + ev) | (uv[:, 1] >= v1 - ev)


def intersection_curves(scene, tess_rel: float = TESS_REL, spacing_rel: float = SPACING_REL) -> list:
    """Intersection curves of a scene's surfaces (view-independent).

    Returns a list of dicts: kind 'intersection', surface (0-based, the lower-numbered of the
    two), other (the other surface), uv (n, 2) on surface, uv_other (n, 2), xyz (n, 3) on both
    surfaces, closed (the last point joins the first).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    from .srfnode import _chain

    surfaces = scene.surfaces
    if len(surfaces) < 2:
        return []
    part = scene.part_of_surface().astype(np.int64)
    trimmed = np.array([s.trim_loops is not None for s in surfaces])
    brep_part = np.bincount(part, trimmed, part.max() + 1) > 0
    allowed = (part[:, None] != part[None]) | ~brep_part[part][:, None]
    if not np.triu(allowed, 1).any():
        return []
    mesh, diag = _tessellation(scene, tess_rel)
    if mesh.n_triangles == 0:
        return []
    surf = mesh.surface.astype(np.int64) - 1
    tri_surf = surf[mesh.triangles[:, 0].astype(np.int64)]
    pairs, touching = _candidates(mesh.positions, mesh.triangles.astype(np.int64), tri_surf, diag, allowed)
    if len(pairs) == 0:
        return []
    ends, ta, tb = _segments(mesh, pairs)
    if len(ta) == 0:
        return []
    # one node per distinct (surface pair, key): the segments of neighbouring triangle pairs meet
    pair_id = tri_surf[ta] * len(surfaces) + tri_surf[tb]
    keys = [np.concatenate([pair_id[:, None], e[3]], 1) for e in ends]
    uv_scale = max(max(s.domain[0][1] - s.domain[0][0], s.domain[1][1] - s.domain[1][0]) for s in surfaces)
    allkeys = np.concatenate(keys)
    uniq, inv = np.unique(allkeys, axis=0, return_inverse=True)
    inv = inv.ravel()
    # where a mesh edge of one surface crosses a mesh edge of the other, neighbouring pairs may
    # key the same point differently: ends that coincide (same surface pair) are one node
    Xall = np.concatenate([ends[0][0], ends[1][0]])
    near = cKDTree(Xall).query_pairs(MERGE_REL * diag, output_type="ndarray")
    # (and the same parameters: across a closed surface's seam the two sides stay two curves'
    # ends, each with its own side's parameters)
    Uall = np.concatenate([np.concatenate([ends[0][1], ends[1][1]]), np.concatenate([ends[0][2], ends[1][2]])], 1)
    same_uv = np.abs(Uall[near[:, 0]] - Uall[near[:, 1]]).max(1) <= 1e-6 * uv_scale
    near = near[(allkeys[near[:, 0], 0] == allkeys[near[:, 1], 0]) & same_uv]
    if len(near):
        G = coo_matrix((np.ones(len(near)), (inv[near[:, 0]], inv[near[:, 1]])), shape=(len(uniq),) * 2)
        inv = connected_components(G, directed=False)[1][inv]
    m = len(ta)
    seg = np.stack([inv[:m], inv[m:]], -1)
    nn = int(inv.max()) + 1
    X0 = np.zeros((nn, 3))
    UA, UB = np.zeros((nn, 2)), np.zeros((nn, 2))
    X0[inv] = np.concatenate([ends[0][0], ends[1][0]])
    UA[inv] = np.concatenate([ends[0][1], ends[1][1]])
    UB[inv] = np.concatenate([ends[0][2], ends[1][2]])
    node_pair = np.zeros(nn, np.int64)
    node_pair[inv] = allkeys[:, 0]
    out = []
    tol = CONVERGED_REL * diag
    spacing = spacing_rel * diag
    seg_pair = pair_id
    for pid in np.unique(seg_pair):
        a, b = int(pid // len(surfaces)), int(pid % len(surfaces))
        sa, sb = surfaces[a], surfaces[b]
        nodes = np.nonzero(node_pair == pid)[0]
        local = np.full(nn, -1)
        local[nodes] = np.arange(len(nodes))
        e = local[seg[seg_pair == pid]]
        for idx, closed in _chain(len(nodes), e, np.zeros((0, 2), np.int64)):
            if len(idx) < 2:
                continue
            g = nodes[idx]
            out += _refined_runs(sa, sb, a, b, UA[g], UB[g], X0[g], closed, tol, spacing, (a, b) in touching)
    return out


def _refined_runs(sa, sb, a, b, uva, uvb, X0, closed, tol, spacing, touching):
    """Refine one chained seed polyline, densify it to `spacing`, split it where points fail
    (off either surface, or, for surfaces glued along a boundary, on a boundary of both)."""
    if closed:
        uva, uvb, X0 = np.vstack([uva, uva[:1]]), np.vstack([uvb, uvb[:1]]), np.vstack([X0, X0[:1]])
    # the seed chord direction as the plane normal (robust where the normals are nearly parallel)
    T = np.gradient(X0, axis=0)
    T /= np.linalg.norm(T, axis=1, keepdims=True).clip(1e-300)
    ua, ub, res = refine(sa, sb, uva, uvb, X0, T)
    X = sa.evaluate(ua[:, 0], ua[:, 1])
    # densify: split each chord into pieces at most `spacing` long, refine the new points
    L = np.linalg.norm(np.diff(X, axis=0), axis=1)
    k = np.where(np.isfinite(L), np.clip(np.ceil(L / spacing), 1, 4096), 1).astype(np.int64)
    if np.any(k > 1):
        rep = np.repeat(np.arange(len(L)), k)
        f = ((np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k))[:, None]
        ua2 = np.vstack([ua[:-1][rep] + f * (ua[1:][rep] - ua[:-1][rep]), ua[-1:]])
        ub2 = np.vstack([ub[:-1][rep] + f * (ub[1:][rep] - ub[:-1][rep]), ub[-1:]])
        X2 = np.vstack([X[:-1][rep] + f * (X[1:][rep] - X[:-1][rep]), X[-1:]])
        T2 = np.vstack([(X[1:] - X[:-1])[rep], (X[-1:] - X[-2:-1])])
        T2 /= np.linalg.norm(T2, axis=1, keepdims=True).clip(1e-300)
        seed = np.ones(len(X2), bool)
        seed[np.cumsum(np.concatenate([[0], k]))] = False  # the already refined points
        ua2[~seed], ub2[~seed], X2[~seed] = ua, ub, X
        r2 = np.zeros(len(X2))
        r2[~seed] = res
        if np.any(seed):
            ua2[seed], ub2[seed], r2[seed] = refine(sa, sb, ua2[seed], ub2[seed], X2[seed], T2[seed])
        ua, ub, res = ua2, ub2, r2
    good = res <= tol
    if touching:
        good &= ~(_on_boundary(sa, ua) & _on_boundary(sb, ub))
    X = sa.evaluate(ua[:, 0], ua[:, 1])
    if closed:
        ua, ub, X, good = ua[:-1], ub[:-1], X[:-1], good[:-1]
        if np.all(good):
            return [dict(kind="intersection", surface=a, other=b, uv=ua, uv_other=ub, xyz=X, closed=True)]
        shift = int(np.argmin(good))  # start the runs at a failed point
        ua, ub, X, good = (np.roll(z, -shift, 0) for z in (ua, ub, X, good))
    m = np.concatenate([[False], good, [False]]).astype(np.int8)
    out = []
    for s0, s1 in zip(np.nonzero(np.diff(m) == 1)[0], np.nonzero(np.diff(m) == -1)[0]):
        if s1 - s0 >= 2:
            out.append(dict(kind="intersection", surface=a, other=b, uv=ua[s0:s1], uv_other=ub[s0:s1],
                            xyz=X[s0:s1], closed=False))
    return out
