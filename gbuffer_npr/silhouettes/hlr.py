"""Exact hidden-line removal for the geometric lines: ray casting against the NURBS surfaces.

For every line point P the eye ray through P is intersected with the surfaces themselves:

1. candidates from a view tessellation (chordal error `tess_px`) binned into a uniform grid of
   screen cells.  With a pinhole (or parallel) camera every eye ray is one image point, so the
   ray/triangle test is a 2D point-in-triangle test against the projected triangles of the
   point's cell: no 3D BVH is needed, the grid is built in one vectorised pass (triangle bounding
   boxes expanded to their cells with `np.repeat`, sorted by cell) and queried for all points at
   once.  Triangles on the tessellation's contour (an edge whose two triangles face opposite
   ways, or an open edge) are also taken when the point is within `margin_px` of them, since
   there the tessellation and the surface may differ by the chordal error;
2. a candidate is decided on the tessellation where that is safe.  The tessellation falls into
   sheets (connected pieces of one facing); where the point lies inside the triangle and no
   boundary of the triangle's sheet (fold or open edge) passes within `SHEET_PX` of it in the
   image at about the seed's depth, the surface there is within the chordal error of the
   triangle, so it has one root along the ray, within DEPTH_CHORD tess_px / |cos| + DEPTH_PX
   pixel sizes of the seed's depth (cos between the triangle's normal and the ray): a seed
   beyond that in front is a layer, one beyond it behind is none, and one at P's own depth on a
   surface P lies on is P itself (also beside an open boundary through P, at P's parameters,
   where no fold is near);
3. every other candidate is refined on its NURBS surface by Newton (Levenberg-Marquardt damped,
   the parameters held in the domain) on S(u, v) = X(z), X(z) the point of the ray at view depth
   z; it is a hit when the residual is below `RESIDUAL_PX` pixels (at P's depth), (u, v) is in
   the trimmed domain and z < z_P; the second root near each hit and near P itself (where the
   ray passes a fold close by) comes from the local quadric;
4. self-occlusion: hits within `SELF_PX` pixel sizes of P are P itself (the point lies on its own
   surface and, for a boundary, on its neighbour's); on the surfaces P lies on (and those sharing
   an edge with them) hits within `OWN_PX` pixel sizes are the same fold of the surface (a
   silhouette point is where the ray is tangent, so a root of the ray equation sits at P with
   multiplicity two and any rounding of P splits it into two nearby roots).  Both radii are in
   pixel sizes at P's depth: scale-free;
5. the quantitative invisibility (QI) of P is the number of distinct hits in front of it (hits
   closer than `SELF_PX` pixel sizes in depth are one layer: two faces meeting on an edge, the
   same root found from two triangles).  A layer decided on the tessellation that lies within
   its depth tolerance of another hit is refined as well, so that the two are told apart by
   their roots.

Visibility changes between consecutive line points (QI differs) are then located by a
`SEARCH_K`-ary search along the curve's own parameter, every probe put back on the true curve (a
boundary or crease by its surface parameter, a silhouette onto E . n = 0, an intersection curve
onto both surfaces) and cast again, all lines' brackets together, until the bracket is below
`TRANSITION_PX` in the image (its size: the largest image step between the probes at and beside
it, so that a bracket across a cusp's tip, whose ends lie close together, goes on); both ends of
the bracket are inserted into the line, so each visible (or hidden) run ends within that
distance of the true T-junction, occluding contour crossing or intersection.

References
----------
A. Appel, "The notion of quantitative invisibility and the machine rendering of solids",
ACM National Conference 1967.
"""
from __future__ import annotations

import weakref

import numpy as np

from ..errors import InputError

SELF_PX = 1e-3  # a hit this close to P (pixel sizes at its depth) is P itself
OWN_PX = 0.5  # on P's own surfaces: a hit this close is the same fold (tangent ray at a silhouette)
RESIDUAL_PX = 1e-5  # a refined root is on the ray to this (pixel sizes): near misses of a fold are no root
SEARCH_K = 8  # the bracket is cut into this many pieces a round (8-ary search)
TRANSITION_PX = 0.005  # bisection bracket in the image (each run ends within this of the true change)
MAX_ROUNDS = 16  # search rounds per pass at most
NEWTON_ITERS = 30
GIVE_UP_ITER, GIVE_UP_PX = 3, 2.0  # a ray this far off its surface after this many iterations misses it
NEAR_ROOT_PX = 64.0  # the quadric's second root is sought up to this far (pixel sizes) in front
SEED_BEHIND = 1e-2  # candidates whose seed lies this fraction of P's depth behind it are dropped
MAX_PAIRS = 1_000_000  # candidate pairs per batch (memory: ~400 bytes a pair with the temporaries)
MAX_RECAST = 4  # rounds of refining layers decided on seeds that lie too close to another hit
STALL = 0.9  # Newton: a ray off its surface whose residual shrinks less than this an iteration misses it
CELL_FACTOR = 2.0  # candidate grid cells: this times the triangles' median extent
SHEET_PX = 1.5  # a pair is decided on the tessellation beyond this from its sheet's boundary (pixels)
DEPTH_CHORD, DEPTH_PX = 2.0, 2.0  # a seed's depth is within DEPTH_CHORD tess_px / |cos| + DEPTH_PX pixel sizes
WELD_REL = 1e-9  # tessellation vertices this close (relative to the extent) are one
REACH = 4.0  # a sheet boundary within SHEET_PX in the image is the seed's own within REACH SHEET_PX / |cos| in depth
COS_MIN = 0.05  # seeds on triangles steeper than this against the ray are always refined


# ---------------------------------------------------------------------------- evaluation
_BINOM = {}


def _bern_pair(n: int, t: np.ndarray) -> np.ndarray:
    """Bernstein basis of degree n and its first derivative at t: (m, 2, n + 1), from the basis
    of degree n - 1 (C(n-1, i) t^i (1 - t)^(n-1-i), powers by running products) and one de
    Casteljau step."""
    m = len(t)
    out = np.zeros((m, 2, n + 1))
    if n == 0:
        out[:, 0, 0] = 1.0
        return out
    k = n - 1
    c = _BINOM.get(k)
    if c is None:
        from math import comb

        c = _BINOM[k] = np.array([comb(k, i) for i in range(k + 1)], float)
    s = 1.0 - t
    b = np.empty((k + 1, m))
    b[0] = 1.0
    for i in range(1, k + 1):  # t^i, then times (1 - t)^(k - i) from the right
        b[i] = b[i - 1] * t
    p = np.ones(m)
    for i in range(k - 1, -1, -1):
        p = p * s
        b[i] *= p
    b *= c[:, None]
    bt = b.T
    out[:, 0, :n] = bt * s[:, None]
    out[:, 0, 1:] += bt * t[:, None]
    out[:, 1, :n] = -n * bt
    out[:, 1, 1:] += n * bt
    return out


class _PatchIds:
    """A SrfNode seen with patch numbers in place of its patches: its `locate` then gives each
    point's patch number (and gathers no patch)."""

    def __init__(self, sn):
        self._sn = sn
        self.bez = np.arange(len(sn.bez))

    def __getattr__(self, name):
        return getattr(self._sn, name)


class _DegreeNets:
    """A SrfNode's Bezier patches at their surfaces' own degrees, one stack per degree pair: the
    SrfNode holds every patch elevated to the largest degrees of the scene, and one high-degree
    surface would make every evaluation pay for them.  Each patch is recovered exactly (a
    polynomial of its own degree) by collocation at Chebyshev points."""

    def __init__(self, sn):
        from .srfnode import _collocation_inverse, bernstein

        self.ids = _PatchIds(sn)
        ns = len(sn.surfaces)
        deg = np.array([(s.degree_u, s.degree_v) for s in sn.surfaces], np.int64).reshape(-1, 2)
        pairs, self.group = np.unique(deg, axis=0, return_inverse=True)
        self.group = self.group.ravel()
        self.degrees = [tuple(int(x) for x in d) for d in pairs]
        npatch = np.diff(sn.patch_off)
        owner = np.repeat(np.arange(ns), npatch)
        self.local = np.zeros(len(sn.bez), np.int64)  # each patch's row in its group's stack
        self.nets = []
        for g, (p, q) in enumerate(self.degrees):
            rows = np.nonzero(self.group[owner] == g)[0]
            self.local[rows] = np.arange(len(rows))
            if (p, q) == (sn.max_p, sn.max_q):
                self.nets.append(sn.bez[rows])
                continue
            su, iu = _collocation_inverse(p)
            sv, iv = _collocation_inverse(q)
            Bu, Bv = bernstein(sn.max_p, su), bernstein(sn.max_q, sv)  # elevated basis at the points
            vals = np.einsum("ia,kabc,jb->kijc", Bu, sn.bez[rows], Bv, optimize=True)
            self.nets.append(np.einsum("ai,kijc,bj->kabc", iu, vals, iv, optimize=True))


_NETS = weakref.WeakKeyDictionary()


def _degree_nets(sn) -> _DegreeNets:
    nets = _NETS.get(sn)
    if nets is None:
        nets = _NETS[sn] = _DegreeNets(sn)
    return nets


def eval_derivs(sn, surf, u, v):
    """Points and first partial derivatives (S, S_u, S_v), each (n, 3), at scattered
    (surface, u, v), all surfaces at once, from the SrfNode's Bezier patches (at each surface's
    own degrees: one pass per degree pair)."""
    surf = np.asarray(surf, np.int64)
    D = _degree_nets(sn)
    pid, s, t, gu, gv = type(sn).locate(D.ids, surf, u, v)
    grp = D.group[surf]
    m = len(surf)
    H = np.empty((m, 3, 4))  # homogeneous value, d/ds, d/dt
    for g in np.unique(grp):
        k = np.nonzero(grp == g)[0] if len(D.degrees) > 1 else slice(None)
        p, q = D.degrees[g]
        G = D.nets[g][D.local[pid[k]]]  # (mk, p+1, q+1, 4)
        mk = G.shape[0]
        Bu2 = _bern_pair(p, s[k])  # (mk, 2, p+1)
        Bv2 = _bern_pair(q, t[k]).transpose(0, 2, 1)  # (mk, q+1, 2)
        T = np.matmul(Bu2, G.reshape(mk, p + 1, (q + 1) * 4)).reshape(mk, 2, q + 1, 4)  # sum over u
        R = np.matmul(T.transpose(0, 1, 3, 2), Bv2[:, None])  # (mk, 2, 4, 2): [u-order, k, v-order]
        H[k, 0], H[k, 1], H[k, 2] = R[:, 0, :, 0], R[:, 1, :, 0], R[:, 0, :, 1]
    w = H[:, 0, 3:]
    X = H[:, 0, :3] / w
    Su = (H[:, 1, :3] - H[:, 1, 3:] * X) / (w * sn.uwidth[gu][:, None])
    Sv = (H[:, 2, :3] - H[:, 2, 3:] * X) / (w * sn.vwidth[gv][:, None])
    return X, Su, Sv


def periodic_flags(sn) -> np.ndarray:
    """(n_surfaces, 2) bool: the surface closes on itself in u / in v (cached on the SrfNode)."""
    flags = sn._periodic
    if flags is None:
        from ..trim import closed_directions

        flags = np.array([closed_directions(s) for s in sn.surfaces], bool).reshape(-1, 2)
        sn._periodic = flags
    return flags


def to_domain(sn, surf, uv):
    """Parameters brought into the domain: wrapped round in a closed direction, else clamped."""
    dom = sn.dom[surf]
    lo, hi = dom[:, [0, 2]], dom[:, [1, 3]]
    per = periodic_flags(sn)[surf]
    span = hi - lo
    wrapped = lo + np.mod(uv - lo, np.where(span > 0, span, 1.0))
    return np.where(per, wrapped, np.clip(uv, lo, hi))


def _inside_trims(surfaces, surf, uv):
    """Whether each (surface, uv) lies in its trimmed domain (untrimmed: True)."""
    from ..trim import inside_trim

    ok = np.ones(len(surf), bool)
    trimmed = np.array([s.trim_loops is not None for s in surfaces], bool)
    if not trimmed.any() or len(surf) == 0:
        return ok
    sel = np.nonzero(trimmed[surf])[0]
    if len(sel) == 0:
        return ok
    order = sel[np.argsort(surf[sel], kind="stable")]
    ks, starts = np.unique(surf[order], return_index=True)
    ends = np.append(starts[1:], len(order))
    for k, a, b in zip(ks, starts, ends):  # one call per trimmed surface with hits
        idx = order[a:b]
        ok[idx] = inside_trim(surfaces[int(k)], uv[idx, 0], uv[idx, 1])
    return ok


# ---------------------------------------------------------------------------- the caster
class RayCaster:
    """Quantitative invisibility of world points for one view, by ray casting on the NURBS.

    Parameters
    ----------
    scene : Scene
    camera : Camera (near/far resolved)
    size : (W, H)
    srfnode : SrfNode
        Stacked Bezier patches of the scene's surfaces (for vectorised evaluation).
    mesh : Mesh, optional
        A tessellation of the view (default `tessellate(scene, camera, size, tess_px)`).
    tess_px : float
        Tessellation chordal error in pixels (of `mesh` too, when given).
    cell_px : float, optional
        Screen cell size of the candidate grid (default: from the triangles' mean size).
    margin_px : float
        Contour triangles are candidates within this distance of the point (pixels).
    neighbours : list of (int, int), optional
        0-based surface pairs that share an edge (their hits near P are P's own fold).
    """

    def __init__(self, scene, camera, size, srfnode, mesh=None, tess_px: float = 0.5, cell_px: float | None = None,
                 margin_px: float = 1.0, neighbours=None):
        from ..tessellate import tessellate

        self.surfaces = scene.surfaces
        self.cam = camera
        self.size = (int(size[0]), int(size[1]))
        self.sn = srfnode
        self.margin = float(margin_px)
        self.tess_px = float(tess_px)
        if mesh is None:
            mesh = tessellate(scene, camera, self.size, tol_px=tess_px)
        ns = len(self.surfaces)
        self.nbr = np.zeros((ns, ns), bool) if ns <= 4096 else None
        if self.nbr is not None:
            self.nbr[np.arange(ns), np.arange(ns)] = True
            for a, b in neighbours or ():
                self.nbr[a, b] = self.nbr[b, a] = True
        W, H = self.size
        pv = camera.to_view(mesh.positions)
        z = -pv[:, 2]
        px = camera.project_view(pv, self.size)
        T = mesh.triangles.astype(np.int64)
        near = camera.near or 0.0
        front = np.all(z[T] > max(near, 0.0) if not camera.is_ortho else np.isfinite(z[T]), axis=1)
        T = T[front]
        a, b, c = px[T[:, 0]], px[T[:, 1]], px[T[:, 2]]
        area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        keep = np.isfinite(area2) & (np.abs(area2) > 1e-12)
        T, a, b, c, area2 = T[keep], a[keep], b[keep], c[keep], area2[keep]
        lo = np.minimum(np.minimum(a, b), c)
        hi = np.maximum(np.maximum(a, b), c)
        inview = (hi[:, 0] >= -self.margin) & (lo[:, 0] <= W + self.margin) & (hi[:, 1] >= -self.margin) \
            & (lo[:, 1] <= H + self.margin)
        T, a, b, c, area2, lo, hi = T[inview], a[inview], b[inview], c[inview], area2[inview], lo[inview], hi[inview]
        contour, self.sheet, ent = self._topology(mesh, T, area2, px, z)
        self.nsheet = int(self.sheet.max()) + 1 if len(T) else 1
        lo = lo - np.where(contour, self.margin, 0.0)[:, None]
        hi = hi + np.where(contour, self.margin, 0.0)[:, None]
        self.tri, self.tri_px, self.area2, self.contour = T, np.stack([a, b, c], 1), area2, contour
        self.vz, self.vuv = z, mesh.uv
        self.tsurf = mesh.surface[T[:, 0]].astype(np.int64) - 1
        tuv = mesh.uv[T]
        self.tuv_ext = tuv.max(1) - tuv.min(1)  # (m, 2) each triangle's parameter extent
        # chordal error (pixels) per triangle: the tessellation's, none on a planar surface
        ns_mesh = int(self.tsurf.max()) + 1 if len(T) else 0
        self.tchord = np.where(_planar(mesh, ns_mesh)[self.tsurf], 0.0, self.tess_px) if len(T) else np.zeros(0)
        # |cos| between each triangle's plane normal and the eye ray through its centroid: the
        # depth of a seed is uncertain by the chordal error over it
        P0, P1, P2 = (mesh.positions[T[:, k]] for k in range(3))
        nt = np.cross(P1 - P0, P2 - P0)
        nt /= np.maximum(np.linalg.norm(nt, axis=1, keepdims=True), 1e-300)
        if camera.is_ortho:
            dv = np.broadcast_to(camera.rotation[2], nt.shape)
        else:
            dv = (P0 + P1 + P2) / 3.0 - np.asarray(camera.eye)
            dv = dv / np.maximum(np.linalg.norm(dv, axis=1, keepdims=True), 1e-300)
        self.tcos = np.abs(np.einsum("ij,ij->i", nt, dv))
        # the screen grid: cells of about the mean triangle extent
        ext = np.maximum(hi - lo, 1e-3)
        if cell_px is None:
            cell_px = float(np.clip(np.sqrt(np.median(ext[:, 0] * ext[:, 1])) * CELL_FACTOR, 2.0, 64.0)) if len(T) else 8.0
        self.cell = float(cell_px)
        self.gw = int(np.ceil((W + 2 * self.margin) / self.cell)) + 1
        self.gh = int(np.ceil((H + 2 * self.margin) / self.cell)) + 1
        self.cell_tri, self.cell_start = self._bin(lo, hi)
        # sheet-boundary segments, binned with their distance of interest around them
        self.ent_a, self.ent_b, self.ent_zlo, self.ent_zhi, self.ent_sheet, self.ent_fold = ent
        elo = np.minimum(self.ent_a, self.ent_b) - SHEET_PX
        ehi = np.maximum(self.ent_a, self.ent_b) + SHEET_PX
        self.cell_ent, self.ent_start = self._bin(elo, ehi)

    def _bin(self, lo, hi):
        """Items with screen boxes [lo, hi] (n, 2) sorted into the grid cells they overlap:
        (items by cell, start of each cell's run)."""
        g = np.array([self.gw - 1, self.gh - 1])
        c0 = np.clip(np.floor((lo + self.margin) / self.cell).astype(np.int64), 0, g)
        c1 = np.clip(np.floor((hi + self.margin) / self.cell).astype(np.int64), 0, g)
        nx, ny = c1[:, 0] - c0[:, 0] + 1, c1[:, 1] - c0[:, 1] + 1
        cnt = nx * ny
        tid = np.repeat(np.arange(len(lo)), cnt)
        k = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        cx = c0[tid, 0] + k % nx[tid]
        cy = c0[tid, 1] + k // nx[tid]
        cid = cy * self.gw + cx
        order = np.argsort(cid, kind="stable")
        return tid[order], np.searchsorted(cid[order], np.arange(self.gw * self.gh + 1))

    @staticmethod
    def _topology(mesh, T, area2, px, z):
        """The tessellation's contour and sheets.  Vertices are matched by position (to WELD_REL
        of the mesh's extent: a seam's vertices evaluated on its two surfaces differ by rounding),
        so welded seams between surfaces are not open.

        contour: (m,) bool, triangles with an edge on the contour: open, or between a front- and
        a back-facing triangle (by the sign of the projected area).
        sheet: (m,) int, connected pieces of one facing, joined across edges of exactly two
        triangles; their boundaries are the contour and the edges of three or more triangles.
        (a, b, zlo, zhi, sheet, fold): the boundary edges of the sheets in pixels ((k, 2) each)
        with their view depth range, once per sheet they bound, and whether each is a fold
        (between the two facings)."""
        m = len(T)
        if m == 0:
            z2 = np.zeros((0, 2))
            z1 = np.zeros(0)
            return np.zeros(0, bool), np.zeros(0, np.int64), (z2, z2, z1, z1, np.zeros(0, np.int64), np.zeros(0, bool))
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        vid = _weld(mesh.positions)
        Eo = np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
        E = np.sort(vid[Eo], axis=1)
        owner = np.tile(np.arange(m), 3)
        key = E[:, 0] * (int(vid.max()) + 1) + E[:, 1]
        order = np.argsort(key, kind="stable")
        ks, ow = key[order], owner[order]
        start = np.r_[True, ks[1:] != ks[:-1]]
        grp = np.cumsum(start) - 1
        n = np.bincount(grp)
        facing = np.sign(area2)[ow]
        fmin = np.full(len(n), 2.0)
        fmax = np.full(len(n), -2.0)
        np.minimum.at(fmin, grp, facing)
        np.maximum.at(fmax, grp, facing)
        bad_edge = (n == 1) | (fmin != fmax)
        contour = np.zeros(m, bool)
        contour[ow[bad_edge[grp]]] = True
        # sheets: the two triangles of each interior edge joined
        first = np.nonzero(start)[0]
        inner = first[(n == 2) & ~bad_edge]
        g = coo_matrix((np.ones(len(inner)), (ow[inner], ow[inner + 1])), shape=(m, m))
        sheet = connected_components(g, directed=False)[1].astype(np.int64)
        rim = np.nonzero((bad_edge | (n >= 3))[grp])[0]
        eo = Eo[order[rim]]
        za, zb = z[eo[:, 0]], z[eo[:, 1]]
        return contour, sheet, (px[eo[:, 0]], px[eo[:, 1]], np.minimum(za, zb), np.maximum(za, zb), sheet[ow[rim]],
                                (fmin != fmax)[grp[rim]])

    def _near_sheets(self, q, cid):
        """The sheet boundary edges passing within SHEET_PX of the image points q (n, 2) (cells
        cid): keys i * nsheet + sheet (sorted), their depth ranges and whether each is a fold."""
        cnt = self.ent_start[cid + 1] - self.ent_start[cid]
        rep = np.repeat(np.arange(len(q)), cnt)
        off = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        e = self.cell_ent[self.ent_start[cid][rep] + off]
        a, ab = self.ent_a[e], self.ent_b[e] - self.ent_a[e]
        w = q[rep] - a
        t = np.clip(np.einsum("ij,ij->i", w, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
        d2 = np.sum((w - t[:, None] * ab) ** 2, 1)
        near = np.nonzero(d2 <= SHEET_PX * SHEET_PX)[0]
        key = rep[near] * self.nsheet + self.ent_sheet[e[near]]
        order = np.argsort(key, kind="stable")
        e = e[near][order]
        return key[order], self.ent_zlo[e], self.ent_zhi[e], self.ent_fold[e]

    @staticmethod
    def _boundary_near(near, key, zs, reach):
        """For pairs (sheet keys `key`, seed depths zs): whether a boundary edge of the pair's
        sheet near its point (`_near_sheets`) comes within `reach` of the seed in depth, and
        whether such an edge is a fold."""
        ks, zlo, zhi, fold = near
        a = np.searchsorted(ks, key, side="left")
        cnt = np.searchsorted(ks, key, side="right") - a
        rep = np.repeat(np.arange(len(key)), cnt)
        j = np.repeat(a, cnt) + np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        hit = np.maximum(np.maximum(zlo[j] - zs[rep], zs[rep] - zhi[j]), 0.0) <= reach[rep]
        n = len(key)
        return np.bincount(rep[hit], minlength=n) > 0, np.bincount(rep[hit & fold[j]], minlength=n) > 0

    # ------------------------------------------------------------------ rays
    def _ray(self, pv, zhit):
        """World points at view depth zhit on the eye rays through view points pv, and dX/dz."""
        R = self.cam.rotation
        zp = -pv[:, 2]
        if self.cam.is_ortho:
            Xv = np.stack([pv[:, 0], pv[:, 1], -zhit], -1)
            dXv = np.broadcast_to(np.array([0.0, 0.0, -1.0]), pv.shape)
        else:
            dXv = pv / zp[:, None]
            Xv = dXv * zhit[:, None]
        return np.asarray(self.cam.eye) + Xv @ R, dXv @ R

    def qi(self, xyz, own=None, tangent=None, own_uv=None, other=None, other_uv=None):
        """Quantitative invisibility of world points: the number of surface layers between the
        eye and each point (0: visible); -1 for points behind the eye or off the image.

        own : (n,) 0-based surface each point lies on (-1: none).
        tangent : (n,) bool, points where the eye ray touches `own` (silhouette points): hits on
            `own` and its edge neighbours within OWN_PX pixel sizes are the point's own fold.
        own_uv, other, other_uv : the points' parameters on `own`, and a second surface they lie
            on (-1: none) with the parameters there: the eye ray's second root on these surfaces
            near the point (where it passes near their rims) is sought from the local quadric.

        Each (point, candidate triangle) pair is first judged on the tessellation: where the
        point lies inside the triangle, more than SHEET_PX from the boundary of the triangle's
        sheet (so the surface there has one root near the seed, within the chordal error over
        |cos| of the triangle's slope), a seed surely in front is a layer, one surely behind is
        none, and one at the point's own depth on a surface the point lies on is the point
        itself; every other pair is refined on the NURBS.  A layer from a seed that another hit
        of the point lies within the two depth tolerances of is refined too, so that the layers
        are told apart by their roots.
        """
        xyz = np.asarray(xyz, float).reshape(-1, 3)
        n = len(xyz)
        out = np.full(n, -1, np.int64)
        if n == 0:
            return out
        own = np.full(n, -1, np.int64) if own is None else np.asarray(own, np.int64)
        tang = np.zeros(n, bool) if tangent is None else np.asarray(tangent, bool)
        oth = np.full(n, -1, np.int64) if other is None else np.asarray(other, np.int64)
        fold = np.where(tang, own, -1)
        W, H = self.size
        pv = self.cam.to_view(xyz)
        zp = -pv[:, 2]
        p = self.cam.project_view(pv, self.size)
        ok = np.all(np.isfinite(p), 1) & (p[:, 0] >= 0) & (p[:, 0] <= W) & (p[:, 1] >= 0) & (p[:, 1] <= H)
        if not self.cam.is_ortho:
            ok &= zp > 0
        idx = np.nonzero(ok)[0]
        out[idx] = 0
        if len(idx) == 0 or len(self.tri) == 0:
            return out
        cell = np.floor((p[idx] + self.margin) / self.cell).astype(np.int64)
        cid = np.clip(cell[:, 1], 0, self.gh - 1) * self.gw + np.clip(cell[:, 0], 0, self.gw - 1)
        pt = dict(p=p, pv=pv, zp=zp, fold=fold, own=own, other=oth, tangent=tang,
                  own_uv=None if own_uv is None else np.asarray(own_uv, float),
                  other_uv=None if (other is None or other_uv is None) else np.asarray(other_uv, float))
        roots = [] if own_uv is None else [(own, own_uv), (other, other_uv)]
        hp, hz, ht, sid, seeds = self._cast_batched(idx, cid, pt)
        h1, z1 = self._point_roots(idx, roots, pt)
        hp, hz, ht, sid = np.r_[hp, h1], np.r_[hz, z1], np.r_[ht, np.zeros(len(h1))], np.r_[sid, np.full(len(h1), -1)]
        for _ in range(MAX_RECAST):
            # layers from seeds that another hit lies within their tolerance of: refined
            amb = self._ambiguous(hp, hz, ht)
            if not amb.any():
                break
            s = sid[amb]
            h2, z2 = self._solve(*(c[s] for c in seeds), pt)
            keep = ~amb
            hp, hz, ht = np.r_[hp[keep], h2], np.r_[hz[keep], z2], np.r_[ht[keep], np.zeros(len(h2))]
            sid = np.r_[sid[keep], np.full(len(h2), -1)]
        if len(hp):
            order = np.lexsort((hz, hp))
            hp, hz, ht = hp[order], hz[order], ht[order]
            gap = SELF_PX * self.cam.pixel_size_at(zp[hp], H)
            dz = hz[1:] - hz[:-1]
            same = hp[1:] == hp[:-1]
            tied = same & (ht[1:] > 0) & (ht[:-1] > 0) & (dz <= 1e-9 * (np.abs(hz[1:]) + 1.0))
            new = np.r_[True, ~same | ((dz > gap[1:]) & ~tied)]
            out += np.bincount(hp[new], minlength=n)
        return out

    def _point_roots(self, k, roots, pt):
        """The eye ray's second root near each point k (not tangent) on the surfaces it lies on
        (`_near_root` from its parameters there)."""
        hp, hz = [np.zeros(0, np.int64)], [np.zeros(0)]
        for sf, uvs in roots:
            if sf is None or uvs is None:
                continue
            sf = np.asarray(sf, np.int64)
            kk = k[(sf[k] >= 0) & ~pt["tangent"][k]]
            if len(kk):
                h, z = self._near_root(kk, sf[kk], np.asarray(uvs, float)[kk], pt["pv"], pt["zp"])
                hp.append(h)
                hz.append(z)
        return np.concatenate(hp), np.concatenate(hz)

    def _ambiguous(self, hp, hz, ht):
        """Mask of the hits decided on seeds (tolerance ht > 0) that another hit of the point lies
        within the two tolerances of, unless both are seeds at one depth (a shared edge or
        vertex of the tessellation): their layers cannot be told apart from the seeds."""
        out = np.zeros(len(hp), bool)
        if not (ht > 0).any():
            return out
        order = np.lexsort((hz, hp))
        p, z, t = hp[order], hz[order], ht[order]
        sure = t > 0
        dz = z[1:] - z[:-1]
        tied = sure[1:] & sure[:-1] & (dz <= 1e-9 * (np.abs(z[1:]) + 1.0))
        close = (p[1:] == p[:-1]) & ~tied & (sure[1:] | sure[:-1]) & (dz <= t[1:] + t[:-1])
        out[order[1:][close & sure[1:]]] = True
        out[order[:-1][close & sure[:-1]]] = True
        return out

    def _cast_batched(self, idx, cid, pt):
        """`_cast` over the points idx (cells cid) in batches of at most MAX_PAIRS pairs: the
        hits (point, depth, seed tolerance: 0 for refined roots, index into the seeds: -1 for
        refined roots) and the seeds of the hits decided on the tessellation (tri, point, uv,
        depth, pixel size, surface)."""
        cnt = self.cell_start[cid + 1] - self.cell_start[cid]
        csum = np.cumsum(cnt)
        bounds = np.searchsorted(csum, np.arange(0, csum[-1] + MAX_PAIRS, MAX_PAIRS)[1:], side="left")
        a0 = 0
        out = []
        for a1 in np.unique(np.minimum(np.r_[bounds + 1, len(idx)], len(idx))):
            if a1 <= a0:
                continue
            out.append(self._cast(idx[a0:a1], cid[a0:a1], cnt[a0:a1], pt))
            a0 = a1
        off = np.cumsum([0] + [len(o[4][0]) for o in out])[:-1]
        cat = np.concatenate
        hp, hz, ht = (cat([o[k] for o in out]) for k in range(3))
        sid = cat([np.where(o[3] >= 0, o[3] + f, -1) for o, f in zip(out, off)])
        seeds = tuple(cat([o[4][k] for o in out]) for k in range(6))
        return hp, hz, ht, sid, seeds

    def _cast(self, pts, cid, cnt, pt):
        """Hits in front of the points `pts` (`_cast_batched`): pairs clear on the tessellation
        decided there (`qi`), the others refined."""
        H = self.size[1]
        p, zp = pt["p"], pt["zp"]
        rep = np.repeat(np.arange(len(pts)), cnt)
        off = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        tri = self.cell_tri[self.cell_start[cid][rep] + off]
        q = p[pts][rep]
        V = self.tri_px[tri]  # (m, 3, 2)
        A2 = self.area2[tri]
        # barycentric coordinates and signed distances (pixels) to the three edges
        e0 = V[:, 2] - V[:, 1]
        e1 = V[:, 0] - V[:, 2]
        e2 = V[:, 1] - V[:, 0]
        l0 = (e0[:, 0] * (q[:, 1] - V[:, 1, 1]) - e0[:, 1] * (q[:, 0] - V[:, 1, 0])) / A2
        l1 = (e1[:, 0] * (q[:, 1] - V[:, 2, 1]) - e1[:, 1] * (q[:, 0] - V[:, 2, 0])) / A2
        l2 = 1.0 - l0 - l1
        lam = np.stack([l0, l1, l2], 1)
        strict = np.all(lam >= -1e-9, 1)
        inside = strict.copy()
        con = self.contour[tri]
        cand = np.nonzero(con & ~inside)[0]
        if len(cand):
            L = np.stack([np.linalg.norm(e0[cand], axis=1), np.linalg.norm(e1[cand], axis=1),
                          np.linalg.norm(e2[cand], axis=1)], 1)
            dist = lam[cand] * np.abs(A2[cand])[:, None] / np.maximum(L, 1e-300)
            inside[cand] = np.all(dist >= -self.margin, 1)
        keep = np.nonzero(inside)[0]
        tri, loc, lam, strict = tri[keep], rep[keep], np.clip(lam[keep], 0.0, None), strict[keep]
        pi = pts[loc]
        lam /= lam.sum(1, keepdims=True)
        vert = self.tri[tri]
        if self.cam.is_ortho:
            wgt = lam
        else:
            iz = lam / self.vz[vert]  # perspective-correct weights
            wgt = iz / iz.sum(1, keepdims=True)
        zseed = np.einsum("ij,ij->i", wgt, self.vz[vert])
        psz = self.cam.pixel_size_at(zp[pi], H)
        surf = self.tsurf[tri]
        uv = np.einsum("ij,ijk->ik", wgt, self.vuv[vert])
        # pairs clear of their sheet's boundary: one root near the seed, within tolz in depth
        cos = self.tcos[tri]
        ps = self.cam.pixel_size_at(np.minimum(zseed, zp[pi]), H)
        chord = self.tchord[tri]
        with np.errstate(divide="ignore", invalid="ignore"):
            tolz = np.where(chord == 0, DEPTH_PX, np.where(cos > COS_MIN, DEPTH_CHORD * chord / cos + DEPTH_PX, np.inf)) * ps
            reach = (REACH * SHEET_PX / np.maximum(cos, 1e-300) + DEPTH_PX) * ps + tolz
        bnear, fnear = self._boundary_near(self._near_sheets(p[pts], cid), loc * self.nsheet + self.sheet[tri],
                                           zseed, reach)
        clear = strict & ~bnear
        behind = clear & (zseed - tolz > zp[pi])
        infront = clear & (zseed + tolz < zp[pi])
        # the point itself: a seed at its depth on a surface it lies on (or an edge neighbour of
        # one), clear; or on no fold where the point's own parameters are (beside an open
        # boundary through the point)
        at_zp = ~pt["tangent"][pi] & (np.abs(zseed - zp[pi]) <= tolz)
        itself = at_zp & ((clear & self._on_own(surf, pi, pt, self.nbr)) | (~fnear & self._at_own_uv(surf, pi, uv, tri, pt)))
        s = np.nonzero(infront)[0]
        seeds = (tri[s], pi[s], uv[s], zseed[s], psz[s], surf[s])
        e = np.nonzero(~(behind | infront | itself))[0]
        hp, hz = self._solve(tri[e], pi[e], uv[e], zseed[e], psz[e], surf[e], pt)
        sid = np.r_[np.full(len(hp), -1), np.arange(len(s))]
        return np.r_[hp, pi[s]], np.r_[hz, zseed[s]], np.r_[np.zeros(len(hp)), tolz[s]], sid, seeds

    def _solve(self, tri, pi, uv, zseed, psz, surf, pt):
        """Candidates refined on the NURBS: the hits (point, depth) in front of their points, and
        the second root near each."""
        pv, zp, own = pt["pv"], pt["zp"], pt["fold"]
        # seeds well behind the point cannot hide it (chordal error and margin allowance)
        front = zseed < zp[pi] * (1.0 + SEED_BEHIND) + 8.0 * psz
        tri, pi, uv, zseed, psz, surf = tri[front], pi[front], uv[front], zseed[front], psz[front], surf[front]
        # seeds of one surface along one ray closer than a quarter pixel size in depth find one root
        key = np.round(zseed / (0.25 * psz))
        facing = self.area2[tri] > 0  # the two sheets at a fold face opposite ways
        order = np.lexsort((facing, key, surf, pi))
        cols = np.stack([pi, surf, key, facing], 1)[order]
        first = order[np.r_[True, np.any(cols[1:] != cols[:-1], axis=1)]] if len(order) else order
        tri, pi, uv, zseed, psz, surf = tri[first], pi[first], uv[first], zseed[first], psz[first], surf[first]
        if self.nbr is not None:
            mine = self.nbr[surf, np.maximum(own[pi], 0)] & (own[pi] >= 0)
        else:
            mine = surf == own[pi]
        # rays converging onto the point's own fold (linearly: a double root) stop there
        uv, zh, res = self._newton(surf, uv, zseed, pv[pi], psz, zp[pi], np.where(mine, OWN_PX * psz, 0.0))
        hit = (res <= RESIDUAL_PX * psz) & (zh < zp[pi])
        X = self._ray(pv[pi], zh)[0]
        dP = np.linalg.norm(X - self._ray(pv[pi], zp[pi])[0], axis=1)
        hit &= dP > SELF_PX * psz
        hit &= ~(mine & (dP <= OWN_PX * psz))
        sel = np.nonzero(hit)[0]
        sel = sel[_inside_trims(self.surfaces, surf[sel], uv[sel])]
        # the second root of each hit near a fold of its surface
        p2, z2 = self._near_root(pi[sel], surf[sel], uv[sel], pv, zp, zref=zh[sel], fold=mine[sel])
        return np.r_[pi[sel], p2], np.r_[zh[sel], z2]

    def _at_own_uv(self, surf, pi, uv, tri, pt):
        """Whether each pair's seed lies on the point's own surface (or its second one) within
        two of the triangle's parameter extents of the point's parameters there."""
        ext = 2.0 * self.tuv_ext[tri] + 1e-12
        out = np.zeros(len(surf), bool)
        for sf, uvs in ((pt["own"], pt["own_uv"]), (pt["other"], pt["other_uv"])):
            if uvs is None:
                continue
            out |= (surf == sf[pi]) & np.all(np.abs(uv - uvs[pi]) <= ext, 1)
        return out

    def _on_own(self, surf, pi, pt, nbr):
        """Whether each pair's surface is one its point lies on (own or other) or a neighbour of
        one in `nbr` (a boolean surface matrix; None: the surfaces themselves)."""
        own, oth = pt["own"][pi], pt["other"][pi]
        if nbr is not None:
            return (nbr[surf, np.maximum(own, 0)] & (own >= 0)) | (nbr[surf, np.maximum(oth, 0)] & (oth >= 0))
        return ((surf == own) & (own >= 0)) | ((surf == oth) & (oth >= 0))

    def _near_root(self, pts, surf, uv, pv, zp, zref=None, fold=None):
        """The eye ray's other root on a surface near a known one (at uv, depth zref: by default
        the point itself): from the local quadric n . (X - P) = II(w, w) / 2 along the ray,
        s* = 2 (n . d) / II(d_t, d_t), refined by Newton; kept when in front of the point and
        distinct from the known root.  Near a fold of the surface (an occluding contour) the ray
        meets it twice close together, and a seed from the tessellation finds only one of them.
        fold: (n,) bool, the surface is the point's own (tangent) surface: roots within OWN_PX
        pixel sizes of the point do not count."""
        at_point = zref is None
        zref = zp[pts] if at_point else zref
        H = self.size[1]
        sn = self.sn
        P, Su, Sv = eval_derivs(sn, surf, uv[:, 0], uv[:, 1])
        nrm = np.cross(Su, Sv)
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
        _, d = self._ray(pv[pts], zref)  # dX/dz
        dn = np.einsum("ij,ij->i", d, nrm)
        dt = d - dn[:, None] * nrm
        # parameter direction of the tangential part: [Su Sv] a = d_t (least squares)
        g11, g12, g22 = (np.einsum("ij,ij->i", Su, Su), np.einsum("ij,ij->i", Su, Sv), np.einsum("ij,ij->i", Sv, Sv))
        b1, b2 = np.einsum("ij,ij->i", Su, dt), np.einsum("ij,ij->i", Sv, dt)
        det = g11 * g22 - g12 * g12
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.stack([(g22 * b1 - g12 * b2) / det, (g11 * b2 - g12 * b1) / det], 1)
        psz = self.cam.pixel_size_at(zp[pts], H)
        an = np.linalg.norm(a, axis=1)
        h = np.where(an > 0, psz / np.maximum(an * np.linalg.norm(dt, axis=1), 1e-300), 0.0)[:, None]
        Xp = eval_derivs(sn, surf, *to_domain(sn, surf, uv + h * a).T)[0]
        Xm = eval_derivs(sn, surf, *to_domain(sn, surf, uv - h * a).T)[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            II = np.einsum("ij,ij->i", (Xp - 2 * P + Xm) / (h * h), nrm)
            s_star = 2.0 * dn / II
        ok = np.isfinite(s_star) & (np.abs(s_star) > SELF_PX * psz) & (np.abs(s_star) < NEAR_ROOT_PX * psz) \
            & (det > 0) & (zref + s_star < zp[pts])
        if at_point:
            ok &= s_star < 0
        k = np.nonzero(ok)[0]
        if len(k) == 0:
            return np.zeros(0, np.int64), np.zeros(0)
        uv0 = to_domain(sn, surf[k], uv[k] + s_star[k, None] * a[k])
        z0 = zref[k] + s_star[k]
        fk = np.zeros(len(k), bool) if fold is None else fold[k]
        uvh, zh, res = self._newton(surf[k], uv0, z0, pv[pts[k]], psz[k], zp[pts[k]], np.where(fk, OWN_PX * psz[k], 0.0))
        X = self._ray(pv[pts[k]], zh)[0]
        dP = np.linalg.norm(X - self._ray(pv[pts[k]], zp[pts[k]])[0], axis=1)
        dK = np.linalg.norm(X - P[k], axis=1)
        hit = (res <= RESIDUAL_PX * psz[k]) & (zh < zp[pts[k]]) & (dP > SELF_PX * psz[k]) & (dK > SELF_PX * psz[k])
        hit &= ~(fk & (dP <= OWN_PX * psz[k]))
        sel = np.nonzero(hit)[0]
        sel = sel[_inside_trims(self.surfaces, surf[k][sel], uvh[sel])]
        return pts[k][sel], zh[sel]

    def _newton(self, surf, uv, z, pv, psz, z_stop=None, r_stop=None):
        """Newton (LM-damped) on S(u, v) = X(z) along each ray; parameters kept in the domain.
        Rays still more than GIVE_UP_PX pixel sizes (psz) off the surface after GIVE_UP_ITER
        iterations miss it and stop, and so do rays off it by more than RESIDUAL_PX whose
        residual then shrinks by less than the factor STALL in an iteration (settling on the
        distance of the ray from the surface, where it passes by a fold); so do rays within
        r_stop of depth z_stop (a root that will not count).  Returns uv, z and the residual
        |S - X|."""
        uv = to_domain(self.sn, surf, uv)
        res = np.full(len(z), np.inf)
        prev = np.full(len(z), np.inf)
        act = np.arange(len(z))
        for it in range(NEWTON_ITERS):
            if len(act) == 0:
                break
            S, Su, Sv = eval_derivs(self.sn, surf[act], uv[act, 0], uv[act, 1])
            Xr, dX = self._ray(pv[act], z[act])
            F = S - Xr
            r = np.sqrt(np.einsum("ij,ij->i", F, F))
            res[act] = r
            step = _lm_step(Su, Sv, -dX, F)
            uv[act] = to_domain(self.sn, surf[act], uv[act] + step[:, :2])
            z[act] = z[act] + step[:, 2]
            # converged rays stop: the step is negligible against the scale of the residual
            scale = np.abs(z[act]) + 1.0
            done = (np.abs(step[:, 2]) < 1e-10 * scale) & (r < 1e-9 * scale)
            if it >= GIVE_UP_ITER:
                done |= r > GIVE_UP_PX * psz[act]
                done |= (r > RESIDUAL_PX * psz[act]) & (r > STALL * prev[act])
            if z_stop is not None and it >= 2:
                done |= np.abs(z[act] - z_stop[act]) < r_stop[act]
            prev[act] = r
            act = act[~done]
        if len(act):
            S = eval_derivs(self.sn, surf[act], uv[act, 0], uv[act, 1])[0]
            res[act] = np.linalg.norm(S - self._ray(pv[act], z[act])[0], axis=1)
        return uv, z, res


def _lm_step(a, b, c, F):
    """The Levenberg-Marquardt step -(J^T J + mu I)^-1 J^T F for J = [a b c] (columns, (m, 3)
    each), mu = 1e-12 trace(J^T J): the symmetric 3 x 3 systems solved by their adjugates;
    singular ones give no step."""
    dot = np.einsum
    g00, g01, g02 = dot("ij,ij->i", a, a), dot("ij,ij->i", a, b), dot("ij,ij->i", a, c)
    g11, g12, g22 = dot("ij,ij->i", b, b), dot("ij,ij->i", b, c), dot("ij,ij->i", c, c)
    mu = 1e-12 * (g00 + g11 + g22)
    g00, g11, g22 = g00 + mu, g11 + mu, g22 + mu
    r0, r1, r2 = dot("ij,ij->i", a, F), dot("ij,ij->i", b, F), dot("ij,ij->i", c, F)
    c00 = g11 * g22 - g12 * g12
    c01 = g02 * g12 - g01 * g22
    c02 = g01 * g12 - g02 * g11
    c11 = g00 * g22 - g02 * g02
    c12 = g01 * g02 - g00 * g12
    c22 = g00 * g11 - g01 * g01
    det = g00 * c00 + g01 * c01 + g02 * c02
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = -1.0 / det
        step = np.stack([(c00 * r0 + c01 * r1 + c02 * r2) * inv, (c01 * r0 + c11 * r1 + c12 * r2) * inv,
                         (c02 * r0 + c12 * r1 + c22 * r2) * inv], 1)
    return np.where(np.isfinite(step), step, 0.0)


def _planar(mesh, ns) -> np.ndarray:
    """(ns,) bool: the surface's tessellation vertices all have one normal (to 1e-12), so the
    surface is a plane and its triangles lie on it."""
    sf = mesh.surface.astype(np.int64) - 1
    N = np.asarray(mesh.normals, float)
    ok = (sf >= 0) & (sf < ns)
    sf, N = sf[ok], N[ok]
    first = np.full(ns, -1, np.int64)
    first[sf[::-1]] = np.arange(len(sf))[::-1]
    dev = np.zeros(ns)
    if len(sf):
        np.maximum.at(dev, sf, np.linalg.norm(N - N[first[sf]], axis=1))
    return (first >= 0) & (dev <= 1e-12)


def _weld(P) -> np.ndarray:
    """One id per distinct vertex position, positions matched on a grid of WELD_REL of the
    extent (a pair straddling a grid line stays apart: a chance of about its distance over the
    grid step)."""
    P = np.asarray(P, float)
    if len(P) == 0:
        return np.zeros(0, np.int64)
    lo = P.min(0)
    step = WELD_REL * max(float(np.max(P.max(0) - lo)), 1e-300)
    g = np.floor((P - lo) / step).astype(np.int64)
    return np.unique(g, axis=0, return_inverse=True)[1].ravel()


def neighbour_pairs(boundary_model) -> list:
    """0-based surface pairs that share an edge, from a BoundaryModel."""
    return [(int(a), int(b)) for a, _, b, _, _ in getattr(boundary_model, "shared", [])]


# ---------------------------------------------------------------------------- lines
def silhouette_project(sn, cam, surf, uv, iters: int = 5):
    """Move each (surface, uv) onto E . n = 0 along the gradient of g = E . n / |E| in the
    parameters (Newton, central-difference gradient), parameters kept in the domain; a point
    stops once its step is below 1e-13 of its parameter range.  Returns uv and the world
    points."""
    eye = np.asarray(cam.eye)
    dview = -cam.rotation[2]
    surf = np.asarray(surf, np.int64)
    dom = sn.dom[surf]
    span = np.stack([dom[:, 1] - dom[:, 0], dom[:, 3] - dom[:, 2]], 1)
    h = 1e-6 * span

    def g(x, sf):
        X, Su, Sv = eval_derivs(sn, sf, x[:, 0], x[:, 1])
        N = np.cross(Su, Sv)
        N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)
        if cam.is_ortho:
            return N @ dview
        E = X - eye
        return np.einsum("ij,ij->i", E, N) / np.linalg.norm(E, axis=1)

    x = to_domain(sn, surf, np.asarray(uv, float))
    act = np.arange(len(x))
    for _ in range(iters):
        if len(act) == 0:
            break
        xa, sa, ha, spa = x[act], surf[act], h[act], span[act]
        xs = np.concatenate([xa, xa + ha * [1, 0], xa - ha * [1, 0], xa + ha * [0, 1], xa - ha * [0, 1]])
        s5 = np.tile(sa, 5)
        gs = g(to_domain(sn, s5, xs), s5).reshape(5, -1)
        g0 = gs[0]
        grad = np.stack([(gs[1] - gs[2]) / (2 * ha[:, 0]), (gs[3] - gs[4]) / (2 * ha[:, 1])], 1)
        gg = np.einsum("ij,ij->i", grad, grad)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where((gg > 0)[:, None], -(g0 / gg)[:, None] * grad, 0.0)
        step = np.clip(np.nan_to_num(step), -0.05 * spa, 0.05 * spa)
        x[act] = to_domain(sn, sa, xa + step)
        act = act[np.any(np.abs(step) > 1e-13 * spa, 1)]
    return x, eval_derivs(sn, surf, x[:, 0], x[:, 1])[0]


def refine_intersection(sn, sa, sb, uva, uvb, X0, tangent, iters: int = 12):
    """`intersections.refine` for points of many surface pairs at once (per point surfaces sa,
    sb), evaluated on the SrfNode's patches; a point stops once its step is below 1e-13 of the
    parameter ranges.  Returns uva, uvb."""
    from .intersections import newton_on_both

    def derivs(x, rows):
        return (*eval_derivs(sn, sa[rows], x[:, 0], x[:, 1]), *eval_derivs(sn, sb[rows], x[:, 2], x[:, 3]))

    lo = np.concatenate([sn.dom[sa][:, [0, 2]], sn.dom[sb][:, [0, 2]]], 1)
    hi = np.concatenate([sn.dom[sa][:, [1, 3]], sn.dom[sb][:, [1, 3]]], 1)
    x = newton_on_both(derivs, np.concatenate([uva, uvb], 1).astype(float), lo, hi, X0, tangent, iters,
                       stop_rel=1e-13)
    return x[:, :2], x[:, 2:]


def _lerp_uv(sn, surf, ua, ub, s):
    """Parameters a fraction s from ua to ub; a step over more than half a parameter range is
    taken the short way round (neighbours across the seam of a closed surface), then wrapped."""
    dom = sn.dom[surf]
    lo, span = dom[:, [0, 2]], dom[:, [1, 3]] - dom[:, [0, 2]]
    du = ub - ua
    du = np.where(du > 0.5 * span, du - span, np.where(du < -0.5 * span, du + span, du))
    x = ua + s[:, None] * du
    return np.where(x < lo, x + span, np.where(x > lo + span, x - span, x))


KIND_CODE = {"silhouette": 0, "boundary": 1, "crease": 2, "intersection": 3}


class _Lines:
    """All raw lines' points in one set of arrays: xyz (N, 3), uv (N, 2), surface (N,), the line
    of each point, each line's kind code, other surface (-1: none) and offset; uv_other (N, 2)
    (zeros where a line has none)."""

    def __init__(self, raw):
        n = np.array([len(d["xyz"]) for _, d in raw], np.int64)
        self.n = n
        self.off = np.r_[0, np.cumsum(n)]
        N = int(self.off[-1])
        cat = np.concatenate
        self.xyz = cat([np.asarray(d["xyz"], float).reshape(-1, 3) for _, d in raw]) if N else np.zeros((0, 3))
        self.uv = cat([np.asarray(d["uv"], float).reshape(-1, 2) for _, d in raw]) if N else np.zeros((0, 2))
        self.surf = cat([np.broadcast_to(np.asarray(d["surface"], np.int64), (k,)) for (_, d), k in zip(raw, n)]) \
            if N else np.zeros(0, np.int64)
        self.line = np.repeat(np.arange(len(raw)), n)
        self.kind = np.array([KIND_CODE.get(k, 1) for k, _ in raw], np.int64)
        self.other = np.array([int(d.get("other", -1)) for _, d in raw], np.int64)
        self.has_uvo = np.array(["uv_other" in d for _, d in raw], bool)
        self.uvo = cat([np.asarray(d["uv_other"], float).reshape(-1, 2) if "uv_other" in d else np.zeros((k, 2))
                        for (_, d), k in zip(raw, n)]) if N else np.zeros((0, 2))
        self.closed = np.array([bool(d["closed"]) for _, d in raw], bool)

    def pairs(self):
        """Consecutive point pairs (ia, ib) of every line, the closing pair of closed lines
        (of more than two points) included."""
        j = np.arange(len(self.surf)) - self.off[self.line]
        nl = self.n[self.line]
        last = j == nl - 1
        ok = ~last | (self.closed[self.line] & (nl > 2))
        ia = np.nonzero(ok)[0]
        ib = np.where(last[ia], self.off[self.line[ia]], ia + 1)
        return ia, ib


def _points_between(caster, L, ia, ib, s):
    """Points on the true curves between samples ia and ib of the lines L, at fractions s:
    (xyz, uv, surface, uv_other, other, tangent).  A silhouette's points go onto E . n = 0, an
    intersection's onto both surfaces, a boundary's or crease's onto its surface by its
    parameters; between samples on two surfaces, the chord."""
    sn, cam = caster.sn, caster.cam
    line = L.line[ia]
    kind = L.kind[line]
    srf = L.surf[ia].copy()
    uvm = _lerp_uv(sn, srf, L.uv[ia], L.uv[ib], s)
    same = srf == L.surf[ib]
    X = L.xyz[ia] + s[:, None] * (L.xyz[ib] - L.xyz[ia])
    other = L.other[line]
    uvo = np.zeros_like(uvm)
    k = np.nonzero((kind == 0) & same)[0]
    if len(k):
        uvm[k], X[k] = silhouette_project(sn, cam, srf[k], uvm[k])
    k = np.nonzero(kind == 3)[0]
    if len(k):
        ok = other[k]
        uvo0 = _lerp_uv(sn, ok, L.uvo[ia[k]], L.uvo[ib[k]], s[k])
        tang = L.xyz[ib[k]] - L.xyz[ia[k]]
        uvm[k], uvo[k] = refine_intersection(sn, srf[k], ok, uvm[k], uvo0, X[k], tang)
        X[k] = eval_derivs(sn, srf[k], uvm[k, 0], uvm[k, 1])[0]
    k = np.nonzero(((kind == 1) | (kind == 2)) & same)[0]
    if len(k):
        X[k] = eval_derivs(sn, srf[k], uvm[k, 0], uvm[k, 1])[0]
    return X, uvm, srf, uvo, np.where(kind == 3, other, -1), kind == 0


def exact_visibility(raw, caster: RayCaster, transition_px: float = TRANSITION_PX, max_passes: int = 6):
    """QI of every point of the raw lines (list of (kind, dict) with xyz, uv, surface per point,
    closed; an intersection also other, uv_other), with the visibility changes located by
    bisection and inserted as points.  Returns a new list of (kind, dict) with `qi` (n,) int.

    Each pair of consecutive points whose QI differs is a bracket; a SEARCH_K-ary search on the
    curve parameter keeps the piece where the QI first changes, so it converges onto the first
    change, until the bracket spans at most `transition_px` in the image; where the bracket's far
    end then still differs from the next point (several changes between two samples), the rest
    of the pair is bracketed again (up to `max_passes` times).  All lines' brackets go through
    each round together."""
    if not raw:
        return []
    cam, size = caster.cam, caster.size
    L = _Lines(raw)
    tangent = L.kind[L.line] == 0
    other = np.where(L.kind[L.line] == 3, L.other[L.line], -1)
    q = caster.qi(L.xyz, L.surf, tangent, L.uv, other, L.uvo)
    ia, ib = L.pairs()
    ch = np.nonzero(q[ia] != q[ib])[0]  # the image border (QI -1 outside) included
    px = cam.project(L.xyz, size)
    # each point's step to the next point of its line, and its previous point (itself at ends)
    nstep = np.zeros(len(q))
    nstep[ia] = np.linalg.norm(px[ib] - px[ia], axis=1)
    nstep = np.where(np.isfinite(nstep), nstep, np.inf)
    prev = np.arange(len(q))
    prev[ib] = ia
    b = dict(ia=ia[ch], ib=ib[ch], s0=np.zeros(len(ch)), s1=np.ones(len(ch)), q0=q[ia[ch]], q1=q[ib[ch]],
             qend=q[ib[ch]])
    ins = []  # (ia, s, X, uv, surf, uvo, q) of the bracket ends
    j = np.arange(1, SEARCH_K) / SEARCH_K
    r = np.arange(SEARCH_K)
    for _ in range(max_passes):
        if len(b["ia"]) == 0:
            break
        # the bracket's ends in the image, and its size: the largest image step between
        # consecutive probes at and beside it (a bracket across a cusp's tip has its ends
        # close together, its neighbours' steps not)
        e0, e1 = px[b["ia"]].copy(), px[b["ib"]].copy()
        size_b = np.linalg.norm(e1 - e0, axis=1)
        first = b["s0"] == 0.0  # a whole pair: its neighbouring pairs' steps count too
        size_b[first] = np.maximum(size_b[first], np.maximum(nstep[prev[b["ia"][first]]], nstep[b["ib"][first]]))
        size_b = np.where(np.isfinite(size_b), size_b, np.inf)
        # rounds a bracket may take: those its size asks for, and two more (a cusp's tip; probes
        # that do not close in, where the curve is not one, give up there)
        with np.errstate(divide="ignore"):
            left = np.ceil(np.log(np.maximum(size_b, transition_px) / transition_px) / np.log(SEARCH_K)) + 2
        left = np.minimum(np.where(np.isfinite(left), left, MAX_ROUNDS), MAX_ROUNDS)
        for _ in range(MAX_ROUNDS):
            act = np.nonzero((size_b > transition_px) & (left > 0))[0]
            if len(act) == 0:
                break
            left[act] -= 1
            s0, s1 = b["s0"][act], b["s1"][act]
            s = (s0[:, None] + (s1 - s0)[:, None] * j).ravel()
            rep = np.repeat(act, SEARCH_K - 1)
            X, uvm, srf, uvo, oth, tg = _points_between(caster, L, b["ia"][rep], b["ib"][rep], s)
            m = caster.qi(X, srf, tg, uvm, oth, uvo).reshape(-1, SEARCH_K - 1)
            # the first sample whose QI differs from the bracket's start closes the bracket
            diff = np.concatenate([m != b["q0"][act, None], np.ones((len(act), 1), bool)], 1)
            f = np.argmax(diff, 1)
            S = np.concatenate([s0[:, None], s.reshape(-1, SEARCH_K - 1), s1[:, None]], 1)
            Q = np.concatenate([m, b["q1"][act, None]], 1)
            E = np.concatenate([e0[act, None], cam.project(X, size).reshape(-1, SEARCH_K - 1, 2), e1[act, None]], 1)
            step = np.linalg.norm(E[:, 1:] - E[:, :-1], axis=2)  # (n, K)
            step = np.where(np.isfinite(step), step, np.inf)
            near = (np.abs(r[None, :] - f[:, None]) <= 1)
            k = np.arange(len(act))
            b["s0"][act], b["s1"][act], b["q1"][act] = S[k, f], S[k, f + 1], Q[k, f]
            e0[act], e1[act] = E[k, f], E[k, f + 1]
            size_b[act] = np.max(np.where(near, step, 0.0), 1)
        for s, qq in ((b["s0"], b["q0"]), (b["s1"], b["q1"])):
            X, uvm, srf, uvo, _, _ = _points_between(caster, L, b["ia"], b["ib"], s)
            ins.append((b["ia"], s, X, uvm, srf, uvo, qq))
        more = (b["q1"] != b["qend"]) & (b["s1"] < 1.0)
        b = dict(ia=b["ia"][more], ib=b["ib"][more], s0=b["s1"][more], s1=np.ones(int(more.sum())),
                 q0=b["q1"][more], q1=b["qend"][more], qend=b["qend"][more])
    return _assemble(raw, L, q, ins)


def _assemble(raw, L, q, ins):
    """The lines with the bracket points inserted after their samples, in curve order."""
    cat = np.concatenate
    N = len(q)
    key = cat([np.arange(N, dtype=float)] + [p[0] + 1e-6 + p[1] * (1 - 2e-6) for p in ins])
    order = np.argsort(key, kind="stable")
    src = cat([np.arange(N)] + [p[0] for p in ins])[order]  # the sample each point follows
    line = L.line[src]
    xyz = cat([L.xyz] + [p[2] for p in ins])[order]
    uv = cat([L.uv] + [p[3] for p in ins])[order]
    surf = cat([L.surf] + [p[4] for p in ins])[order]
    qi = cat([q] + [p[6] for p in ins])[order]
    orig = cat([np.ones(N, bool)] + [np.zeros(len(p[0]), bool) for p in ins])[order]
    uvo = cat([L.uvo] + [p[5] for p in ins])[order]
    uvo = np.where((~orig & (L.kind[line] != 3))[:, None], uvo * np.nan, uvo)
    bounds = np.searchsorted(line, np.arange(len(raw) + 1))
    out = []
    for k, (kind, d) in enumerate(raw):
        a, b = bounds[k], bounds[k + 1]
        if b - a == L.n[k]:  # nothing inserted
            out.append((kind, dict(d, qi=q[L.off[k]:L.off[k + 1]])))
            continue
        nd = dict(d, xyz=xyz[a:b], uv=uv[a:b], surface=surf[a:b], qi=qi[a:b])
        if L.has_uvo[k]:
            nd["uv_other"] = uvo[a:b]
        out.append((kind, nd))
    return out


def check_kinds(kinds, allowed):
    bad = [k for k in kinds if k not in allowed]
    if bad:
        raise InputError(f"unknown line kind(s) {bad}: expected some of {list(allowed)}")
