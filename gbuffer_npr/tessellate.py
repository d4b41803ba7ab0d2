"""View-dependent tessellation: as fine as the view needs, exact normals, no cracks.

Each surface gets a tensor grid, uniform inside each knot span, with a number of segments per
span from the error of linear interpolation over the two triangles of a cell h_u x h_v.  Over a
triangle with vertices V_i, the point p = sum l_i V_i errs by (1/2) sum l_i (V_i - p)^T D2 (V_i - p)
(D2 the second derivatives, Taylor at p), which for the right triangles of a cell is at most
e = (h_u^2 |S_uu| + 2 h_u h_v |S_uv| + h_v^2 |S_vv|) / 8  (sum l_i d_u^2 <= h_u^2 / 4, and so on).
The density holds e <= tol at every sample of second derivatives in the span (5 x 5, span ends
included), so cells are sized by the curvature where they lie, not by the span's maxima of
each term taken at different places; tests measure the real error against dense sampling.  The
tolerance is in world units, or in pixels given a camera and an image size (converted at the
span's nearest depth).  Surfaces that share a boundary get the same segments along it and the
same boundary vertices (welded), so their triangles meet without cracks; trimmed faces, each
triangulated on its own grid, are joined to their neighbours afterwards (`seams.close_seams`:
rim vertices snapped, T-junctions split).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .camera import Camera
from .errors import ResourceError
from .limits import memory_budget
from .scene import Scene

# factor on the sampled second-derivative norms.  The samples include the span ends, where the
# norm of a bicubic's S_uu (linear in u) and S_vv peak; measured error at most 0.83 of the tolerance
# on the Newell set, torus and sphere (tests/test_tessellate.py measures it against dense sampling)
SAFETY = 1.0
SAMPLES = 5  # samples per span and direction for the density
MAX_SEGMENTS_PER_SPAN = 1024
BYTES_PER_VERTEX = 256  # float64 points, normals, derivatives and temporaries while tessellating


@dataclass
class SurfaceGrid:
    """Where one surface's grid sits in the mesh."""

    surface: int  # 1-based surface number
    part: int  # 1-based part number
    us: np.ndarray
    vs: np.ndarray
    offset: int  # first vertex index


@dataclass
class Mesh:
    """A tessellated scene.  Positions and normals in float64 world space; `view_arrays` gives
    float32 view-space copies computed relative to the eye."""

    positions: np.ndarray  # (N, 3) float64
    normals: np.ndarray  # (N, 3) float64, unit, S_u x S_v orientation
    uv: np.ndarray  # (N, 2) float64
    part: np.ndarray  # (N,) uint32
    surface: np.ndarray  # (N,) uint32
    triangles: np.ndarray  # (M, 3) uint32
    grids: list = field(default_factory=list)

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])

    def view_arrays(self, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
        """float32 view-space positions and normals (float64 arithmetic relative to the eye)."""
        R = camera.rotation
        pv = (self.positions - np.asarray(camera.eye)) @ R.T
        nv = self.normals @ R.T
        return pv.astype(np.float32), nv.astype(np.float32)


# ---------------------------------------------------------------------------- density
def _span_samples(knots, degree, n_ctrl, k=SAMPLES):
    """Distinct non-empty spans [a, b] and k sample parameters inside each."""
    ks = np.unique(knots[degree : n_ctrl + 1])
    a, b = ks[:-1], ks[1:]
    f = np.linspace(0.0, 1.0, k)
    return a, b, (a[:, None] + (b - a)[:, None] * f[None, :])


def _density_samples(surface, k=SAMPLES, D=None):
    """View-independent part of the density, cached on the surface: spans, sample points
    (mu, k, mv, k, 3) and the norms of S_uu, S_uv, S_vv at the k x k samples of every span pair,
    (mu, mv, k * k) each (x SAFETY).  D: the second-order `derivatives_grid` at the samples,
    where the caller has it (`_sample_grid` gives the parameters)."""
    cache = surface._density_cache
    if cache is not None and cache[0] == k:
        return cache[1]
    (au, bu, su), (av, bv, sv) = _sample_grid(surface, k)
    if D is None:
        D = surface.derivatives_grid(su.ravel(), sv.ravel(), 2)
    mu, mv = len(au), len(av)

    def per_sample(x):  # (mu*k, mv*k, 3) -> (mu, mv, k*k)
        m = np.linalg.norm(x, axis=-1).reshape(mu, k, mv, k).transpose(0, 2, 1, 3)
        return m.reshape(mu, mv, k * k) * SAFETY

    out = (au, bu, av, bv, D[0, 0].reshape(mu, k, mv, k, 3), per_sample(D[2, 0]), per_sample(D[1, 1]),
           per_sample(D[0, 2]))
    surface._density_cache = (k, out)
    return out


def _sample_grid(surface, k=SAMPLES):
    """The spans of both directions and their k sample parameters (`_span_samples`)."""
    nu, nv = surface.shape
    return (_span_samples(surface.knots_u, surface.degree_u, nu, k),
            _span_samples(surface.knots_v, surface.degree_v, nv, k))


def segment_counts(surfaces, tol_fn, k=SAMPLES) -> tuple:
    """Segments per knot span in u and v, per surface, so that the chordal error stays under
    tolerance: [((a_u, b_u, counts_u), (a_v, b_v, counts_v)), ...], and the world tolerance of
    every span pair, [(mu, mv) array, ...].

    tol_fn(points (..., 3)) -> world tolerance at those points (smallest used per span pair).
    Every surface's span pairs go through one vectorised call (models of many patches).
    """
    todo = [s for s in surfaces if s._density_cache is None or s._density_cache[0] != k]
    if len(todo) > 1:  # the samples' derivatives of all new surfaces at once
        from .nurbs.batch import grid_derivatives

        grids = [(u[2].ravel(), v[2].ravel()) for u, v in (_sample_grid(s, k) for s in todo)]
        for s, D in zip(todo, grid_derivatives(todo, grids, 2)):
            _density_samples(s, k, D)
    samples = [_density_samples(s, k) for s in surfaces]
    if not samples:
        return [], []
    flat = lambda x: x.reshape(-1, x.shape[-1])  # noqa: E731  (mu, mv, n) -> (mu mv, n)
    P = np.concatenate([d[4].transpose(0, 2, 1, 3, 4).reshape(-1, k * k, 3) for d in samples])
    A = np.concatenate([flat(d[5]) for d in samples])
    C = np.concatenate([flat(d[6]) for d in samples])
    B = np.concatenate([flat(d[7]) for d in samples])
    Lu = np.concatenate([np.repeat(d[1] - d[0], len(d[2])) for d in samples])
    Lv = np.concatenate([np.tile(d[3] - d[2], len(d[0])) for d in samples])
    tol = tol_fn(P).min(axis=-1)
    hu, hv = _cell_sizes(A[None], C[None], B[None], tol[None], Lu[None], Lv[None])
    with np.errstate(divide="ignore", invalid="ignore"):
        cu = np.nan_to_num(np.ceil(Lu / hu[0] - 1e-9), nan=1.0, posinf=MAX_SEGMENTS_PER_SPAN)
        cv = np.nan_to_num(np.ceil(Lv / hv[0] - 1e-9), nan=1.0, posinf=MAX_SEGMENTS_PER_SPAN)
    out, tols, start = [], [], 0
    for au, bu, av, bv, *_ in samples:
        mu, mv = len(au), len(av)
        su, sv = cu[start:start + mu * mv].reshape(mu, mv), cv[start:start + mu * mv].reshape(mu, mv)
        start += mu * mv
        nu_seg = np.clip(su.max(axis=1), 1, MAX_SEGMENTS_PER_SPAN).astype(int)  # per u span (over all v spans)
        nv_seg = np.clip(sv.max(axis=0), 1, MAX_SEGMENTS_PER_SPAN).astype(int)
        out.append(((au, bu, nu_seg), (av, bv, nv_seg)))
        tols.append(tol[start - mu * mv:start].reshape(mu, mv))
    return out, tols


# cell aspects h_u / h_v tried, times the span's aspect (a quarter octave apart over 2^-8..2^8)
RATIOS = 2.0 ** np.arange(-8, 8.01, 0.5)


def _cell_sizes(A, C, B, tol, Lu, Lv):
    """Cell sides (h_u, h_v) per span pair: the fewest cells with, at every sample x of the span,
    e(x) = (h_u^2 |S_uu(x)| + 2 h_u h_v |S_uv(x)| + h_v^2 |S_vv(x)|) / 8 <= tol.

    A, C, B: (mu, mv, n) the sampled norms.  The aspect h_u / h_v is searched over RATIOS (all at
    once, on a leading axis); a side longer than its span is cut to it and the other side
    re-solved from the samples' quadratics (a straight direction, all its norms 0, takes the whole
    span).  e grows with either side, so the finer grid that the counts round up to (and the
    maximum over the other direction's spans) keeps it under tol.
    """
    r = RATIOS[:, None, None] * (Lu / Lv)[None]  # (R, mu, mv): h_u = r h_v
    Bt = (8.0 * tol)[None, ..., None]  # (1, mu, mv, 1)
    A, C, B = A[None], C[None], B[None]
    Lu, Lv = np.broadcast_to(Lu, r.shape), np.broadcast_to(Lv, r.shape)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        def root(M, c, d):  # largest h >= 0 with M h^2 + 2 c h + d <= Bt at every sample
            room = np.maximum(Bt - d, 0.0)
            disc = np.sqrt(c * c + M * room)
            h = np.where(M > 0, (disc - c) / np.where(M > 0, M, 1.0), np.where(c > 0, room / (2 * c), np.inf))
            return h.min(axis=-1)

        rs = r[..., None]
        q = (rs * rs * A + 2 * rs * C + B).max(axis=-1)
        hv = np.sqrt(8.0 * tol[None] / q)
        hu = r * hv
        cut = ~(hu <= Lu)  # too long, or unbounded (nan: a straight direction)
        hu = np.where(cut, Lu, hu)
        hv = np.where(cut, root(B, C * hu[..., None], A * (hu * hu)[..., None]), hv)
        cut = ~(hv <= Lv)
        hv = np.where(cut, Lv, hv)
        hu = np.where(cut, np.minimum(Lu, root(A, C * hv[..., None], B * (hv * hv)[..., None])), hu)
        hu, hv = np.minimum(hu, Lu), np.minimum(hv, Lv)
        cells = np.nan_to_num(np.ceil(Lu / hu - 1e-9) * np.ceil(Lv / hv - 1e-9), nan=np.inf)
    best = np.argmin(cells, axis=0)[None]
    return np.take_along_axis(hu, best, 0)[0], np.take_along_axis(hv, best, 0)[0]


def _params(a, b, counts):
    pieces = [np.linspace(a[i], b[i], counts[i] + 1)[:-1] for i in range(len(a))]
    return np.concatenate(pieces + [b[-1:]])


# ---------------------------------------------------------------------------- culling
def _in_frustum(lo, hi, camera: Camera, size) -> bool:
    """Conservative: False only when the box is surely outside the view frustum."""
    W, H = size
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    pv = camera.to_view(c)
    z = -pv[:, 2]
    if np.all(z < (camera.near or 0.0)) or (camera.far is not None and np.all(z > camera.far)):
        return False
    if camera.is_ortho:
        sx = camera.ortho_height * W / H / 2
        sy = camera.ortho_height / 2
        x, y = pv[:, 0], pv[:, 1]
        return not (np.all(x > sx) or np.all(x < -sx) or np.all(y > sy) or np.all(y < -sy))
    t = np.tan(np.radians(camera.fov_y_deg) / 2)
    tx = t * W / H
    x, y = pv[:, 0], pv[:, 1]
    return not (np.all(x > tx * z) or np.all(x < -tx * z) or np.all(y > t * z) or np.all(y < -t * z))


# ---------------------------------------------------------------------------- sharing
def _boundary_signatures(surfaces):
    """Five sample points along each of the 4 boundaries of every surface: (S, 4, 5, 3)."""
    from .nurbs.batch import SurfacePack

    f = np.linspace(0.0, 1.0, 5)
    uu, vv = [], []
    for s in surfaces:
        (u0, u1), (v0, v1) = s.domain
        uu.append(np.concatenate([np.full(5, u0), np.full(5, u1), u0 + (u1 - u0) * f, u0 + (u1 - u0) * f]))
        vv.append(np.concatenate([v0 + (v1 - v0) * f, v0 + (v1 - v0) * f, np.full(5, v0), np.full(5, v1)]))
    sid = np.repeat(np.arange(len(surfaces)), 20)
    return SurfacePack(surfaces).evaluate(sid, np.concatenate(uu), np.concatenate(vv)).reshape(len(surfaces), 4, 5, 3)


EDGE_DIR = {0: "v", 1: "v", 2: "u", 3: "u"}  # edges u0, u1 run along v; v0, v1 along u


def shared_edges(surfaces, rel_tol: float = 1e-7):
    """Pairs of surface boundaries that coincide (same curve, either direction).

    Returns a list of (surface_a, edge_a, surface_b, edge_b, reversed); edge 0..3 = u0, u1, v0, v1.
    The tolerance is relative to the scene's size (scale-free).  Collapsed edges never match.
    """
    from scipy.spatial import cKDTree

    if len(surfaces) < 2:
        return []
    sig = _boundary_signatures(surfaces)
    flat = sig.reshape(-1, 5, 3)
    lo, hi = flat.reshape(-1, 3).min(0), flat.reshape(-1, 3).max(0)
    tol = rel_tol * max(float(np.linalg.norm(hi - lo)), 1e-300)
    length = np.linalg.norm(np.diff(flat, axis=1), axis=-1).sum(axis=1)
    live = length > 100 * tol
    mid = flat[:, 2]
    tree = cKDTree(mid)
    out = []
    for a, b in sorted(tree.query_pairs(10 * tol)):
        if not (live[a] and live[b]) or a // 4 == b // 4:
            continue
        fwd = np.abs(flat[a] - flat[b]).max() <= 10 * tol
        rev = np.abs(flat[a] - flat[b][::-1]).max() <= 10 * tol
        if fwd or rev:
            out.append((a // 4, a % 4, b // 4, b % 4, bool(rev and not fwd)))
    return out


def _project_onto(surface, P, uv0, iters=8):
    """Closest points of `surface` to P by vectorised Newton steps from uv0 (point inversion,
    Piegl & Tiller 6.1): returns the distances |S(uv) - P|."""
    (u0, u1), (v0, v1) = surface.domain
    uv = uv0.copy()
    for _ in range(iters):
        D = surface.derivatives(uv[:, 0], uv[:, 1], 1)
        r = D[0, 0] - P
        Su, Sv = D[1, 0], D[0, 1]
        a = np.einsum("ij,ij->i", Su, Su)
        b = np.einsum("ij,ij->i", Su, Sv)
        c = np.einsum("ij,ij->i", Sv, Sv)
        gu = np.einsum("ij,ij->i", Su, r)
        gv = np.einsum("ij,ij->i", Sv, r)
        det = a * c - b * b
        ok = np.abs(det) > 1e-300
        du = np.where(ok, (c * gu - b * gv) / np.where(ok, det, 1), 0.0)
        dv = np.where(ok, (a * gv - b * gu) / np.where(ok, det, 1), 0.0)
        uv[:, 0] = np.clip(uv[:, 0] - du, u0, u1)
        uv[:, 1] = np.clip(uv[:, 1] - dv, v0, v1)
    return np.linalg.norm(surface.evaluate(uv[:, 0], uv[:, 1]) - P, axis=1)


def duplicate_surfaces(surfaces, part_of, rel_tol: float = 1e-7) -> set:
    """Surfaces of a later part that coincide entirely with a surface of an earlier part.

    The same geometry in two parts (a copy, or the same patch parametrised differently) would
    z-fight: depths agree only to rounding or to the tessellation error, so the winner per pixel
    would be noise.  Rule: the lower part number wins; the duplicate is not drawn.  Detection:
    equal bounding boxes, then each surface's 9 x 9 samples lie on the other (Newton projection)
    within rel_tol of the scene's size.  Returns 0-based indices of the duplicates.
    """
    from scipy.spatial import cKDTree

    if len(surfaces) < 2:
        return set()
    boxes = np.array([np.concatenate(s.bounds()) for s in surfaces])
    lo, hi = boxes[:, :3].min(0), boxes[:, 3:].max(0)
    diag = max(float(np.linalg.norm(hi - lo)), 1e-300)
    tol = rel_tol * diag
    tree = cKDTree(boxes / diag)
    f = np.linspace(0.0, 1.0, 9)
    samples = {}

    def grid(i):
        if i not in samples:
            s = surfaces[i]
            (u0, u1), (v0, v1) = s.domain
            U, V = np.meshgrid(u0 + (u1 - u0) * f, v0 + (v1 - v0) * f, indexing="ij")
            uv = np.stack([U.ravel(), V.ravel()], -1)
            samples[i] = (uv, s.evaluate(uv[:, 0], uv[:, 1]))
        return samples[i]

    def on(i, j):  # samples of i lie on j
        uvj, Pj = grid(j)
        _, Pi = grid(i)
        near = cKDTree(Pj).query(Pi)[1]
        return bool(np.all(_project_onto(surfaces[j], Pi, uvj[near]) <= tol))

    out = set()
    for a, b in sorted(tree.query_pairs(1e-6)):
        if part_of[a] == part_of[b] or a in out or b in out:
            continue
        if on(a, b) and on(b, a):
            out.add(b if part_of[b] > part_of[a] else a)
    return out


# ---------------------------------------------------------------------------- main entry
def _check_budget(counts, budget, source=None) -> None:
    n_vert = sum(int((c[0][2].sum() + 1) * (c[1][2].sum() + 1)) for c in counts if c is not None)
    if n_vert * BYTES_PER_VERTEX > budget:
        raise ResourceError(f"{source + ': ' if source else ''}tessellation would need about {n_vert * BYTES_PER_VERTEX / 1e9:.2f} GB "
                            f"({n_vert} vertices), above the memory budget of {budget / 1e9:.2f} GB "
                            "(raise the tolerance or GBUFFER_NPR_MEMORY_BUDGET)")


def _unify_shared(counts, sharing, keep) -> None:
    """Surfaces sharing a boundary get the same segments per span along it (in place: the
    maximum over every direction joined to it through shared boundaries)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(counts)
    # graph of 2n nodes (2i: u direction of surface i, 2i+1: v direction), an edge where two
    # directions share a boundary with as many spans
    ends = []
    for a, ea, b, eb, _ in sharing:
        da, db = EDGE_DIR[ea], EDGE_DIR[eb]
        if not (keep[a] and keep[b]):
            continue
        ca = counts[a][0 if da == "u" else 1][2]
        cb = counts[b][0 if db == "u" else 1][2]
        if len(ca) == len(cb):
            ends.append((2 * a + (da == "v"), 2 * b + (db == "v")))
    e = np.array(ends, dtype=np.int64).reshape(-1, 2)
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(2 * n, 2 * n))
    _, label = connected_components(graph, directed=False)
    classes: dict = {}
    for i in range(n):
        if not keep[i]:
            continue
        for d in (0, 1):
            classes.setdefault(int(label[2 * i + d]), []).append((i, d))
    for members in classes.values():
        if len(members) < 2:
            continue
        k = max(len(counts[i][d][2]) for i, d in members)
        if any(len(counts[i][d][2]) != k for i, d in members):
            continue
        # spans may run in opposite directions: symmetrise so reversal does not matter
        m = np.max([counts[i][d][2] for i, d in members], axis=0)
        m = np.maximum(m, m[::-1])
        for i, d in members:
            a_, b_, _ = counts[i][d]
            counts[i] = (counts[i][0], (a_, b_, m)) if d == 1 else ((a_, b_, m), counts[i][1])


# the measured check: a span pair whose grid errs above CHECK_LIMIT x tol at the midpoints of its
# cells' edges and diagonals (where linear interpolation errs most: module notes) gets its counts
# scaled to aim at CHECK_TARGET x tol, for at most CHECK_ROUNDS rounds
CHECK_LIMIT = 0.9
CHECK_TARGET = 0.7
CHECK_ROUNDS = 4


def _refine_where_over(surfaces, counts, span_tol, passed) -> bool:
    """Measure every surface's grid error at its cells' midpoints against its span pairs'
    tolerances and refine the spans where it is over CHECK_LIMIT of it (in place); True if any
    count changed.  `passed` maps a surface to the counts it last passed with: those are not
    measured again (a round after a refinement re-measures only what it, or sharing, changed)."""
    def doubled(t):  # the grid's parameters and their midpoints, interleaved
        t2 = np.empty(2 * len(t) - 1)
        t2[::2], t2[1::2] = t, 0.5 * (t[:-1] + t[1:])
        return t2

    params = {i: (doubled(_params(*c[0])), doubled(_params(*c[1]))) for i, c in enumerate(counts)
              if c is not None and not (i in passed and all(np.array_equal(c[d][2], passed[i][d]) for d in (0, 1)))}
    bases = _batched_bases(surfaces, params, order=0)
    changed = False
    for i, (us2, vs2) in params.items():
        (au, bu, nu_seg), (av, bv, nv_seg) = counts[i]
        A = surfaces[i]._homog_grid(us2, vs2, 0, *bases[i])[0, 0]
        X = A[:3] / A[3]  # (3, 2 cu + 1, 2 cv + 1)
        V = X[:, ::2, ::2]

        def err2(mid, lin):
            d = mid - lin
            return np.einsum("k...,k...->...", d, d)

        eu = err2(X[:, 1::2, ::2], 0.5 * (V[:, :-1] + V[:, 1:]))  # (cu, cv + 1): midpoints of u edges
        ev = err2(X[:, ::2, 1::2], 0.5 * (V[:, :, :-1] + V[:, :, 1:]))  # (cu + 1, cv)
        ec = err2(X[:, 1::2, 1::2], 0.5 * (V[:, :-1, :-1] + V[:, 1:, 1:]))  # (cu, cv): the diagonal a-c
        cell = np.maximum.reduce([ec, eu[:, :-1], eu[:, 1:], ev[:-1], ev[1:]])
        tol = span_tol[i]
        if cell.max() <= (CHECK_LIMIT * tol.min()) ** 2:  # the usual case: nowhere near
            passed[i] = (nu_seg, nv_seg)
            continue
        span = np.sqrt(np.maximum.reduceat(np.maximum.reduceat(cell, np.r_[0, np.cumsum(nu_seg)[:-1]], axis=0),
                                           np.r_[0, np.cumsum(nv_seg)[:-1]], axis=1)) / tol
        over = span > CHECK_LIMIT
        if not over.any():
            passed[i] = (nu_seg, nv_seg)
            continue
        f = np.where(over, np.sqrt(span / CHECK_TARGET), 1.0)
        nu_new = np.maximum(np.minimum(np.ceil(nu_seg * f.max(axis=1)), MAX_SEGMENTS_PER_SPAN).astype(int), nu_seg)
        nv_new = np.maximum(np.minimum(np.ceil(nv_seg * f.max(axis=0)), MAX_SEGMENTS_PER_SPAN).astype(int), nv_seg)
        if np.array_equal(nu_new, nu_seg) and np.array_equal(nv_new, nv_seg):
            continue
        counts[i] = ((au, bu, nu_new), (av, bv, nv_new))
        changed = True
    return changed


def tessellate(scene: Scene, camera: Camera | None = None, size=(1024, 1024), tol_px: float = 0.5,
               tol_world: float | None = None, cull: bool = True, max_bytes: int | None = None,
               sharing=None) -> Mesh:
    """Tessellate every surface of the scene for one view.

    Parameters
    ----------
    scene : Scene
    camera : Camera, optional
        With `size`, turns `tol_px` into world units per span (nearest depth); defaults to the
        scene's resolved camera.  Ignored for the tolerance when `tol_world` is given.
    size : (W, H)
    tol_px : float
        Chordal error bound in pixels (default 0.5).
    tol_world : float or callable, optional
        Chordal error bound in world units (view-independent tessellation), or a function of the
        world points (..., 3) giving the bound there (the smallest over a span's samples is used).
    cull : bool
        Give nothing to surfaces outside the view frustum.
    max_bytes : int, optional
        Memory budget; a tessellation estimated above it raises ResourceError up front.
    sharing : list, optional
        Precomputed `shared_edges(scene.surfaces)` (reuse across views).

    Returns
    -------
    Mesh
    """
    surfaces = scene.surfaces
    part_of = scene.part_of_surface()
    cam = scene.resolved_camera(size, camera) if (camera is None or camera.near is None) else camera
    H = size[1]
    if callable(tol_world):
        tol_fn = tol_world
    elif tol_world is not None:
        def tol_fn(P):
            return np.full(P.shape[:-1], float(tol_world))
    else:
        near = cam.near or 1e-12

        def tol_fn(P):
            z = -cam.to_view(P)[..., 2]
            return tol_px * cam.pixel_size_at(np.maximum(z, near), H)

    keep = np.ones(len(surfaces), bool)
    dup = getattr(scene, "_duplicates_cache", None)  # view-independent: cached on the scene
    if dup is None or dup[0] != len(surfaces):
        dup = (len(surfaces), duplicate_surfaces(surfaces, part_of))
        scene._duplicates_cache = dup
    for i in dup[1]:
        keep[i] = False
    if cull and tol_world is None:
        for i, s in enumerate(surfaces):
            keep[i] = keep[i] and _in_frustum(*s.bounds(), cam, size)
    kept = [i for i in range(len(surfaces)) if keep[i]]
    counts, span_tol = [None] * len(surfaces), [None] * len(surfaces)
    for i, c, t in zip(kept, *segment_counts([surfaces[i] for i in kept], tol_fn)):
        counts[i], span_tol[i] = c, t
    if sharing is None:  # view-independent: cached on the scene
        cached = getattr(scene, "_shared_edges_cache", None)
        if cached is None or cached[0] != len(surfaces):
            cached = (len(surfaces), shared_edges(surfaces))
            scene._shared_edges_cache = cached
        sharing = cached[1]
    _unify_shared(counts, sharing, keep)
    # the density is an estimate from samples: measure the grid's error and refine where it is over
    budget = memory_budget() if max_bytes is None else max_bytes
    passed: dict = {}
    for _ in range(CHECK_ROUNDS):
        _check_budget(counts, budget, scene.source)
        if not _refine_where_over(surfaces, counts, span_tol, passed):
            break
        _unify_shared(counts, sharing, keep)
    _check_budget(counts, budget, scene.source)

    params = {i: (_params(*c[0]), _params(*c[1])) for i, c in enumerate(counts) if c is not None}
    bases = _batched_bases(surfaces, {i: p for i, p in params.items() if not surfaces[i].trim_loops})
    trimmed, trim_mesh = [i for i in params if surfaces[i].trim_loops], {}
    if trimmed:  # the trimmed domains triangulated on their grids, all at once (trim.py)
        from .trim import trimmed_meshes
        trim_mesh = dict(zip(trimmed, trimmed_meshes([surfaces[i] for i in trimmed], [params[i] for i in trimmed],
                                                     tol_fn)))
    pos, nrm, uvs, parts, surf, tris, grids = [], [], [], [], [], [], []
    offset = 0
    for i, s in enumerate(surfaces):
        if counts[i] is None:
            continue
        us, vs = params[i]
        if s.trim_loops:
            uv_t, P_t, N_t, tri_t = trim_mesh[i]
            pos.append(P_t)
            nrm.append(N_t)
            uvs.append(uv_t)
            parts.append(np.full(len(uv_t), part_of[i], np.uint32))
            surf.append(np.full(len(uv_t), i + 1, np.uint32))
            tris.append(tri_t + offset)
            offset += len(uv_t)
            continue
        P, N = s.points_normals_grid(us, vs, *bases[i])
        nu_, nv_ = len(us), len(vs)
        U, V = np.meshgrid(us, vs, indexing="ij")
        idx = np.arange(nu_ * nv_, dtype=np.int64).reshape(nu_, nv_) + offset
        a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
        # the two triangles of a cell next to each other, cells row by row: neighbours in the index
        # buffer are neighbours on screen (llvmpipe's vertex cache and binning: 6-7% off the G-buffer)
        tris.append(np.stack([np.stack([a, b, c], -1), np.stack([a, c, d], -1)], -2).reshape(-1, 3))
        pos.append(P.reshape(-1, 3))
        nrm.append(N.reshape(-1, 3))
        uvs.append(np.stack([U.ravel(), V.ravel()], -1))
        parts.append(np.full(nu_ * nv_, part_of[i], np.uint32))
        surf.append(np.full(nu_ * nv_, i + 1, np.uint32))
        grids.append(SurfaceGrid(surface=i + 1, part=int(part_of[i]), us=us, vs=vs, offset=offset))
        offset += nu_ * nv_
    if not pos:
        z3 = np.zeros((0, 3))
        return Mesh(z3, z3.copy(), np.zeros((0, 2)), np.zeros(0, np.uint32), np.zeros(0, np.uint32),
                    np.zeros((0, 3), np.uint32), [])
    mesh = Mesh(np.concatenate(pos), np.concatenate(nrm), np.concatenate(uvs), np.concatenate(parts),
                np.concatenate(surf), np.concatenate(tris).astype(np.uint32), grids)
    _weld(mesh, sharing)
    if trimmed:  # trimmed faces meet their neighbours with vertices of their own: cracks closed
        from .seams import close_seams

        close_seams(mesh, tol_fn)
    return mesh


def _batched_bases(surfaces, params, order=1):
    """Basis matrices (values and derivatives up to `order`) for every surface's grid parameters,
    computed in one vectorised call per distinct (knot vector, degree): models of many Bezier
    patches share one knot vector, so this replaces hundreds of small calls by a few large ones."""
    from .nurbs.basis import basis_matrix

    groups: dict = {}
    for i, (us, vs) in params.items():
        s = surfaces[i]
        for d, t in ((0, us), (1, vs)):
            knots = s.knots_u if d == 0 else s.knots_v
            deg = s.degree_u if d == 0 else s.degree_v
            n = s.shape[d]
            groups.setdefault((knots.tobytes(), deg, n), []).append((i, d, t, knots))
    out = {i: [None, None] for i in params}
    for (_, deg, n), items in groups.items():
        allt = np.concatenate([t for _, _, t, _ in items])
        B = basis_matrix(items[0][3], deg, n, allt, order)
        start = 0
        for i, d, t, _ in items:
            out[i][d] = B[:, start : start + len(t)]
            start += len(t)
    return out


def _edge_vertices(g: SurfaceGrid, edge: int) -> np.ndarray:
    nu_, nv_ = len(g.us), len(g.vs)
    idx = np.arange(nu_ * nv_).reshape(nu_, nv_) + g.offset
    return {0: idx[0, :], 1: idx[-1, :], 2: idx[:, 0], 3: idx[:, -1]}[edge]


def _weld(mesh: Mesh, sharing):
    """Copy boundary vertex positions from one surface to its neighbour (bitwise-equal seams)."""
    by_surface = {g.surface - 1: g for g in mesh.grids}
    for a, ea, b, eb, rev in sharing:
        if a not in by_surface or b not in by_surface:
            continue
        ia = _edge_vertices(by_surface[a], ea)
        ib = _edge_vertices(by_surface[b], eb)
        if len(ia) != len(ib):
            continue
        if rev:
            ib = ib[::-1]
        mesh.positions[ib] = mesh.positions[ia]
