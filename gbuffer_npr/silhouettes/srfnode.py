"""Srf-Node silhouettes on NURBS surfaces (Gooch 1998, thesis section 4.1.2.4).

A silhouette point is where E(u, v) . n(u, v) = 0, E the vector from the eye to S(u, v) (for an
orthographic camera the view direction).  The Srf-Node method:

1. once per surface: refine by knot insertion (each knot span split into k = 2**level pieces) and
   take the surface point and the pole-safe unit normal at every node (the Greville abscissae
   t*_i = (t_{i+1} + ... + t_{i+p}) / p of the refined knot vector, one per control point);
2. per view, vectorised over all surfaces at once: the sign table delta_ij of E . n at the nodes
   (a node with E . n = 0, to rounding, counts as "+": a crossing then lands exactly on it);
   crossings between nodes of opposite sign placed by the thesis's angle interpolation
   t* = t2 - (t2 - t1)(theta2 - pi/2)/(theta2 - theta1), theta = arccos(E . n / |E|);
3. 2D marching squares over the node grid joins crossings into polylines (the two ambiguous cells
   are resolved by the sign of the mean of their four corner values, a consistent rule), chained
   across shared surface boundaries and closed seams; closed loops stay closed;
4. polish (optional): each crossing moves along its cell edge onto E . n = 0 on the true surface by
   the Illinois variant of the secant method (regula falsi), to a tolerance in pixels.

Cost follows the silhouette: the silhouette function g(u, v) = det[P, P_u, P_v, E_h]
= w^3 (S - eye) . (S_u x S_v) (homogeneous P = (wS, w), E_h = (eye, 1), or (d, 0) for an
orthographic view direction d) is a polynomial of degree (3p - 1, 3q - 1) on each knot span, and
linear in E_h: its Bernstein coefficients on small tiles are precomputed once as four cofactor
nets C (g = C . E_h).  By the variation-diminishing (convex hull) property, a tile whose control
net of g has one strict sign holds no silhouette, so per view only the node cells of the other
tiles are visited.  Strict is beyond a margin of the tile's own scale: where g vanishes along a
tile's edge (a silhouette on a closed seam or on a node line) the coefficients there are 0 but for
rounding, and the tile stays.  The result is exactly that of the unpruned method (a test checks it).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera
from ..nurbs.basis import greville

ZERO_COS = 1e-12  # |cos theta| below this is E . n = 0 (rounding): the node counts as "+"
PRUNE_REL = 1e-9  # a tile is clear when all coefficients of g exceed this fraction of the tile's scale


# ---------------------------------------------------------------------------- Bernstein tools
def bernstein(n: int, t: np.ndarray) -> np.ndarray:
    """Bernstein basis B_i^n(t), shape (len(t), n + 1)."""
    from math import comb

    t = np.asarray(t, dtype=np.float64)[:, None]
    i = np.arange(n + 1)[None, :]
    c = np.array([comb(n, k) for k in range(n + 1)], dtype=np.float64)[None, :]
    return c * t**i * (1.0 - t) ** (n - i)


def bernstein_d(n: int, t: np.ndarray) -> np.ndarray:
    """First derivative of the Bernstein basis, shape (len(t), n + 1)."""
    t = np.asarray(t, dtype=np.float64)
    if n == 0:
        return np.zeros((t.shape[0], 1))
    b = bernstein(n - 1, t)
    z = np.zeros((t.shape[0], 1))
    return n * (np.concatenate([z, b], 1) - np.concatenate([b, z], 1))


def _collocation_inverse(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Sample points (n + 1, Chebyshev, strictly inside [0, 1]) and the inverse collocation matrix:
    Bernstein coefficients = inv @ values for a polynomial of degree n."""
    k = np.arange(n + 1)
    s = 0.5 - 0.5 * np.cos((2 * k + 1) * np.pi / (2 * (n + 1)))
    return s, np.linalg.inv(bernstein(n, s))


def _cofactors(a, b, c):
    """C with C . x = det[a, b, c, x] for 4-vectors, component-first arrays (4, ...) -> (4, ...)."""
    def det3(r0, r1, r2):
        return (a[r0] * (b[r1] * c[r2] - b[r2] * c[r1])
                - b[r0] * (a[r1] * c[r2] - a[r2] * c[r1])
                + c[r0] * (a[r1] * b[r2] - a[r2] * b[r1]))
    return np.stack([-det3(1, 2, 3), det3(0, 2, 3), -det3(0, 1, 3), det3(0, 1, 2)])


def _spans(knots, degree, n_ctrl):
    ks = np.unique(knots[degree: n_ctrl + 1])
    return ks[:-1], ks[1:]


def _refined_knots(knots, degree, n_ctrl, k):
    """The knot vector after inserting k - 1 equally spaced knots into every non-empty span."""
    a, b = _spans(knots, degree, n_ctrl)
    f = np.arange(1, k)[None, :] / k
    extra = (a[:, None] + (b - a)[:, None] * f).ravel()
    return np.sort(np.concatenate([knots, extra]))


# ---------------------------------------------------------------------------- the model
@dataclass
class SrfNodeResult:
    """Silhouette polylines of one view, before visibility (world xyz, per-point surface and uv)."""

    polylines: list  # of dicts: xyz (n,3), uv (n,2), surface (n,) 0-based, closed bool
    n_crossings: int
    n_cells_visited: int
    n_cells_total: int


class SrfNode:
    """Precomputed Srf-Node data for a list of surfaces (view-independent, build once).

    Parameters
    ----------
    surfaces : list of NurbsSurface
    level : int or sequence of int
        Each knot span is split into 2**level pieces by knot insertion (one level for all
        surfaces, or one per surface).
    tile_cells : int
        Target node cells per tile side for the pruning test (tiles never cross a knot span).

    References
    ----------
    A. Gooch, "Interactive Non-Photorealistic Technical Illustration", MS thesis, Utah 1998, 4.1.2.4.
    """

    def __init__(self, surfaces, level=3, tile_cells: int = 4):
        self.surfaces = list(surfaces)
        self._periodic = None  # hlr.periodic_flags, on first use
        ns = len(self.surfaces)
        levels = np.broadcast_to(np.asarray(level, dtype=int), (ns,))
        self.levels = levels.copy()
        P_all, N_all, UV_all, S_all = [], [], [], []
        corners, cedges = [], []
        ea, eb, edir, eside, esurf = [], [], [], [], []
        tiles_C, tile_surf = [], []
        cell_tile_pairs = []
        self.grids = []
        node_off = edge_off = cell_off = tile_off = 0
        self.max_p = max(s.degree_u for s in self.surfaces) if ns else 1
        self.max_q = max(s.degree_v for s in self.surfaces) if ns else 1
        Kmax = max((3 * s.degree_u) * (3 * s.degree_v) for s in self.surfaces) if ns else 1
        for si, s in enumerate(self.surfaces):
            k = 2 ** int(levels[si])
            p, q = s.degree_u, s.degree_v
            nu, nv = s.shape
            ku = _refined_knots(s.knots_u, p, nu, k)
            kv = _refined_knots(s.knots_v, q, nv, k)
            us = greville(ku, p, len(ku) - p - 1)
            vs = greville(kv, q, len(kv) - q - 1)
            (u0, u1), (v0, v1) = s.domain
            us = np.clip(us, u0, u1)
            vs = np.clip(vs, v0, v1)
            P, N = s.points_normals_grid(us, vs)  # pole-safe unit normals
            Nu, Nv = len(us), len(vs)
            U, V = np.meshgrid(us, vs, indexing="ij")
            P_all.append(P.reshape(-1, 3))
            N_all.append(N.reshape(-1, 3))
            UV_all.append(np.stack([U.ravel(), V.ravel()], -1))
            S_all.append(np.full(Nu * Nv, si, np.int32))
            nid = np.arange(Nu * Nv).reshape(Nu, Nv) + node_off
            # edges: u-edges (i,j)-(i+1,j) then v-edges (i,j)-(i,j+1)
            n_ue = (Nu - 1) * Nv
            ue = np.arange(n_ue).reshape(Nu - 1, Nv) + edge_off
            ve = np.arange(Nu * (Nv - 1)).reshape(Nu, Nv - 1) + edge_off + n_ue
            ea += [nid[:-1, :].ravel(), nid[:, :-1].ravel()]
            eb += [nid[1:, :].ravel(), nid[:, 1:].ravel()]
            edir += [np.zeros(n_ue, np.int8), np.ones(Nu * (Nv - 1), np.int8)]
            jj = np.broadcast_to(np.arange(Nv)[None, :], (Nu - 1, Nv))
            side_u = np.where(jj == 0, 2, np.where(jj == Nv - 1, 3, -1)).ravel()
            ii = np.broadcast_to(np.arange(Nu)[:, None], (Nu, Nv - 1))
            side_v = np.where(ii == 0, 0, np.where(ii == Nu - 1, 1, -1)).ravel()
            eside += [side_u, side_v]
            esurf.append(np.full(n_ue + Nu * (Nv - 1), si, np.int32))
            # cells (i,j): corners 00,10,11,01; edges bottom, right, top, left
            corners.append(np.stack([nid[:-1, :-1], nid[1:, :-1], nid[1:, 1:], nid[:-1, 1:]], -1).reshape(-1, 4))
            cedges.append(np.stack([ue[:, :-1], ve[1:, :], ue[:, 1:], ve[:-1, :]], -1).reshape(-1, 4))
            # tiles: each knot span split into T x T, T ~ k / tile_cells
            T = max(1, k // max(1, tile_cells))
            au, bu = _spans(s.knots_u, p, nu)
            av, bv = _spans(s.knots_v, q, nv)
            fu = np.arange(T + 1) / T
            tu = np.unique(np.concatenate([a + (b - a) * fu for a, b in zip(au, bu)]))
            tv = np.unique(np.concatenate([a + (b - a) * fu for a, b in zip(av, bv)]))
            C = self._tile_cofactors(s, tu, tv)  # (ntu, ntv, 4, K)
            ntu, ntv = len(tu) - 1, len(tv) - 1
            K = C.shape[-1]
            if K < Kmax:  # pad by repeating a coefficient: the sign test is unchanged
                C = np.concatenate([C, np.repeat(C[..., :1], Kmax - K, axis=-1)], axis=-1)
            tiles_C.append(C.reshape(-1, 4, Kmax))
            tile_surf.append(np.full(ntu * ntv, si, np.int32))
            # which tiles a cell overlaps (positive area)
            lo_u = np.searchsorted(tu, us[:-1], side="right") - 1
            hi_u = np.searchsorted(tu, us[1:], side="left") - 1
            lo_v = np.searchsorted(tv, vs[:-1], side="right") - 1
            hi_v = np.searchsorted(tv, vs[1:], side="left") - 1
            lo_u, hi_u = np.clip(lo_u, 0, ntu - 1), np.clip(hi_u, 0, ntu - 1)
            lo_v, hi_v = np.clip(lo_v, 0, ntv - 1), np.clip(hi_v, 0, ntv - 1)
            hi_u, hi_v = np.maximum(hi_u, lo_u), np.maximum(hi_v, lo_v)
            cid = (np.arange((Nu - 1) * (Nv - 1)) + cell_off).reshape(Nu - 1, Nv - 1)
            mu, mv = int((hi_u - lo_u).max()) + 1, int((hi_v - lo_v).max()) + 1
            for du in range(mu):
                for dv in range(mv):
                    tu_i = lo_u[:, None] + du
                    tv_j = lo_v[None, :] + dv
                    ok = (tu_i <= hi_u[:, None]) & (tv_j <= hi_v[None, :])
                    tid = tile_off + np.broadcast_to(tu_i, ok.shape) * ntv + np.broadcast_to(tv_j, ok.shape)
                    cell_tile_pairs.append(np.stack([tid[ok], cid[ok]], -1))
            self.grids.append(dict(us=us, vs=vs, node_off=node_off, shape=(Nu, Nv)))
            node_off += Nu * Nv
            edge_off += n_ue + Nu * (Nv - 1)
            cell_off += (Nu - 1) * (Nv - 1)
            tile_off += ntu * ntv
        cat = np.concatenate
        self.P = cat(P_all)
        self.N = cat(N_all)
        self.UV = cat(UV_all)
        self.node_surf = cat(S_all)
        self.cell_corners = cat(corners)
        self.cell_edges = cat(cedges)
        self.edge_a = cat(ea)
        self.edge_b = cat(eb)
        self.edge_dir = cat(edir)
        self.edge_side = cat(eside).astype(np.int8)
        self.edge_surf = cat(esurf)
        self.tile_C = cat(tiles_C)
        self.tile_Cmax = np.abs(self.tile_C).max(axis=2)  # (tiles, 4): each cofactor's scale on the tile
        self.tile_surf = cat(tile_surf)
        pairs = cat(cell_tile_pairs)
        order = np.argsort(pairs[:, 0], kind="stable")
        pairs = pairs[order]
        self.tile_cells = pairs[:, 1]
        self.tile_ptr = np.searchsorted(pairs[:, 0], np.arange(tile_off + 1))
        self.n_cells = cell_off
        self._build_bezier()

    # ------------------------------------------------------------------ precompute helpers
    @staticmethod
    def _tile_cofactors(s, tu, tv):
        """Bernstein coefficients of the cofactor vector C(u, v) (g = C . E_h) on every tile:
        a polynomial of degree (3p - 1, 3q - 1) per span, recovered exactly by collocation."""
        du, dv = 3 * s.degree_u - 1, 3 * s.degree_v - 1
        su, iu = _collocation_inverse(du)
        sv, iv = _collocation_inverse(dv)
        uu = (tu[:-1, None] + (tu[1:] - tu[:-1])[:, None] * su[None, :]).ravel()
        vv = (tv[:-1, None] + (tv[1:] - tv[:-1])[:, None] * sv[None, :]).ravel()
        H = s._homog_grid(uu, vv, 1)  # (4, Nu, Nv) each
        C = _cofactors(H[0, 0], H[1, 0], H[0, 1])  # (4, Nu, Nv)
        ntu, ntv = len(tu) - 1, len(tv) - 1
        C = C.reshape(4, ntu, du + 1, ntv, dv + 1)
        coef = np.einsum("ia,ctajb,kb->tjcik", iu, C, iv, optimize=True)  # (ntu, ntv, 4, du+1, dv+1)
        coef /= np.abs(coef).max(axis=(2, 3, 4), keepdims=True).clip(1e-300)  # per-tile scale: sign test only
        return coef.reshape(ntu, ntv, 4, -1)

    def _build_bezier(self):
        """Every knot span of every surface as a rational Bezier patch of degree (max_p, max_q)
        (exact: the homogeneous polynomial piece recovered by collocation, degree-elevated by the
        same step), stacked for vectorised evaluation across surfaces."""
        Pd, Qd = self.max_p, self.max_q
        su, iu = _collocation_inverse(Pd)
        sv, iv = _collocation_inverse(Qd)
        nets, keys_u, keys_v = [], [], []
        ustart, uwidth, vstart, vwidth = [], [], [], []
        self.patch_off = np.zeros(len(self.surfaces) + 1, np.int64)
        self.nspan_v = np.zeros(len(self.surfaces), np.int64)
        self.uspan_off = np.zeros(len(self.surfaces) + 1, np.int64)
        self.vspan_off = np.zeros(len(self.surfaces) + 1, np.int64)
        for si, s in enumerate(self.surfaces):
            au, bu = _spans(s.knots_u, s.degree_u, s.shape[0])
            av, bv = _spans(s.knots_v, s.degree_v, s.shape[1])
            uu = (au[:, None] + (bu - au)[:, None] * su[None, :]).ravel()
            vv = (av[:, None] + (bv - av)[:, None] * sv[None, :]).ravel()
            H = s._homog_grid(uu, vv, 0)[0, 0].reshape(4, len(au), Pd + 1, len(av), Qd + 1)
            net = np.einsum("ia,csajb,kb->sjikc", iu, H, iv, optimize=True)  # (nsu, nsv, P+1, Q+1, 4)
            nets.append(net.reshape(-1, Pd + 1, Qd + 1, 4))
            (u0, u1), (v0, v1) = s.domain
            keys_u.append(2.0 * si + (au - u0) / (u1 - u0))
            keys_v.append(2.0 * si + (av - v0) / (v1 - v0))
            ustart.append(au)
            uwidth.append(bu - au)
            vstart.append(av)
            vwidth.append(bv - av)
            self.patch_off[si + 1] = self.patch_off[si] + len(au) * len(av)
            self.nspan_v[si] = len(av)
            self.uspan_off[si + 1] = self.uspan_off[si] + len(au)
            self.vspan_off[si + 1] = self.vspan_off[si] + len(av)
        cat = np.concatenate
        self.bez = cat(nets)
        self.keys_u, self.keys_v = cat(keys_u), cat(keys_v)
        self.ustart, self.uwidth = cat(ustart), cat(uwidth)
        self.vstart, self.vwidth = cat(vstart), cat(vwidth)
        self.dom = np.array([[*s.domain[0], *s.domain[1]] for s in self.surfaces])

    # ------------------------------------------------------------------ evaluation
    def locate(self, surf, u, v):
        """The Bezier patch of each scattered (surface, u, v): its homogeneous net G (m, P+1, Q+1, 4),
        the local parameters s, t in [0, 1], and the spans gu, gv (into ustart/uwidth, vstart/vwidth)."""
        d = self.dom[surf]
        ku = 2.0 * surf + (u - d[:, 0]) / (d[:, 1] - d[:, 0])
        kv = 2.0 * surf + (v - d[:, 2]) / (d[:, 3] - d[:, 2])
        gu = np.clip(np.searchsorted(self.keys_u, ku, side="right") - 1, self.uspan_off[surf], self.uspan_off[surf + 1] - 1)
        gv = np.clip(np.searchsorted(self.keys_v, kv, side="right") - 1, self.vspan_off[surf], self.vspan_off[surf + 1] - 1)
        s = (u - self.ustart[gu]) / self.uwidth[gu]
        t = (v - self.vstart[gv]) / self.vwidth[gv]
        pid = self.patch_off[surf] + (gu - self.uspan_off[surf]) * self.nspan_v[surf] + (gv - self.vspan_off[surf])
        return self.bez[pid], s, t, gu, gv

    def eval_points_normals(self, surf, u, v, normals=True):
        """Points (and unit normals S_u x S_v) at scattered (surface, u, v), all surfaces at once."""
        G, s, t, _, _ = self.locate(surf, u, v)  # G (M, P+1, Q+1, 4)
        Bu, Bv = bernstein(self.max_p, s), bernstein(self.max_q, t)
        T0 = np.einsum("ma,mabk->mbk", Bu, G)
        H = np.einsum("mbk,mb->mk", T0, Bv)
        X = H[:, :3] / H[:, 3:]
        if not normals:
            return X, None
        T1 = np.einsum("ma,mabk->mbk", bernstein_d(self.max_p, s), G)
        Hu = np.einsum("mbk,mb->mk", T1, Bv)
        Hv = np.einsum("mbk,mb->mk", T0, bernstein_d(self.max_q, t))
        Su = Hu[:, :3] - Hu[:, 3:] * X  # times w: positive scale, direction kept
        Sv = Hv[:, :3] - Hv[:, 3:] * X
        n = np.cross(Su, Sv)
        nn = np.linalg.norm(n, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            n = n / nn
        return X, n

    # ------------------------------------------------------------------ per view
    def cosines(self, camera: Camera, nodes):
        """cos theta = E . n / |E| at the given nodes (orthographic: d . n)."""
        if camera.is_ortho:
            d = -camera.rotation[2]
            c = self.N[nodes] @ d
        else:
            E = self.P[nodes] - np.asarray(camera.eye)
            c = np.einsum("ij,ij->i", E, self.N[nodes]) / np.linalg.norm(E, axis=1).clip(1e-300)
        return np.where(np.abs(c) <= ZERO_COS, 0.0, c)

    def candidate_cells(self, camera: Camera, prune: bool = True) -> np.ndarray:
        """Cells that may hold a silhouette: those overlapping a tile whose control net of g
        changes sign (variation-diminishing property); all cells when prune is False."""
        if not prune:
            return np.arange(self.n_cells)
        Eh = np.append(-camera.rotation[2], 0.0) if camera.is_ortho else np.append(np.asarray(camera.eye), 1.0)
        g = np.einsum("tck,c->tk", self.tile_C, Eh)
        # one margin per tile, from the largest cofactors: a coefficient that is 0 but for
        # rounding (g vanishing along the tile's edge) has no sign of its own
        scale = (self.tile_Cmax @ np.abs(Eh))[:, None] * PRUNE_REL
        clear = np.all(g > scale, axis=1) | np.all(g < -scale, axis=1)
        cand = np.nonzero(~clear)[0]
        if cand.size == 0:
            return np.zeros(0, np.int64)
        starts, ends = self.tile_ptr[cand], self.tile_ptr[cand + 1]
        lens = ends - starts
        tot = int(lens.sum())
        if tot == 0:
            return np.zeros(0, np.int64)
        pos = np.repeat(starts - np.cumsum(lens) + lens, lens) + np.arange(tot)
        return np.unique(self.tile_cells[pos])

    def silhouettes(self, camera: Camera, size, polish: bool = True, tol_px: float = 0.1, prune: bool = True,
                    max_iter: int = 16) -> SrfNodeResult:
        """Silhouette polylines for one view (see the module docstring).

        Parameters
        ----------
        camera : Camera
        size : (W, H)
        polish : bool
            Illinois secant along each crossing's cell edge onto E . n = 0.
        tol_px : float
            Polish tolerance in pixels.
        prune : bool
            Skip tiles whose silhouette-function net has one sign (same result, less work).

        Returns
        -------
        SrfNodeResult
        """
        cells = self.candidate_cells(camera, prune)
        n_visit = int(cells.size)
        empty = SrfNodeResult([], 0, n_visit, self.n_cells)
        if cells.size == 0:
            return empty
        cc = self.cell_corners[cells]  # (Nc, 4)
        nodes, inv = np.unique(cc, return_inverse=True)
        cval = self.cosines(camera, nodes)
        c4 = cval[inv.reshape(cc.shape)]
        s4 = c4 >= 0
        # sign change on cell edges: bottom 00-10, right 10-11, top 01-11, left 00-01
        ch = np.stack([s4[:, 0] != s4[:, 1], s4[:, 1] != s4[:, 2], s4[:, 3] != s4[:, 2], s4[:, 0] != s4[:, 3]], 1)
        nch = ch.sum(1)
        live = nch > 0
        if not np.any(live):
            return empty
        cells, cc, c4, s4, ch, nch = cells[live], cc[live], c4[live], s4[live], ch[live], nch[live]
        ce = self.cell_edges[cells]
        xedges = np.unique(ce[ch])
        # ---- crossings: thesis angle interpolation
        a, b = self.edge_a[xedges], self.edge_b[xedges]
        ca, cb = self._node_values(camera, a, b, nodes, cval)
        tha, thb = np.arccos(np.clip(ca, -1, 1)), np.arccos(np.clip(cb, -1, 1))
        frac = 1.0 - (thb - np.pi / 2) / (thb - tha)  # t* = t2 - (t2 - t1)(theta2 - pi/2)/(theta2 - theta1)
        frac = np.clip(np.nan_to_num(frac, nan=0.5), 0.0, 1.0)
        surf = self.edge_surf[xedges]
        ua, ub = self.UV[a], self.UV[b]
        if polish:
            frac, X = self._polish(camera, size, surf, ua, ub, frac, ca, cb, tol_px, max_iter)
        uv = ua + frac[:, None] * (ub - ua)
        if not polish:
            X, _ = self.eval_points_normals(surf, uv[:, 0], uv[:, 1], normals=False)
        # ---- marching squares: segments between crossings on each cell
        seg = cell_segments(ch, np.searchsorted(xedges, ce), c4)
        links = self._boundary_links(camera, size, xedges, X, tol_px)
        polylines = _chain(len(xedges), seg, links)
        out = []
        for idx, closed in polylines:
            pts = X[idx]
            keep = np.ones(len(idx), bool)
            keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
            if closed and len(idx) > 1 and np.all(pts[-1] == pts[0]):
                keep[-1] = False
            idx = idx[keep]
            if len(idx) < 2:
                continue
            out.append(dict(xyz=X[idx], uv=uv[idx], surface=surf[idx], closed=bool(closed and len(idx) > 2)))
        return SrfNodeResult(out, len(xedges), n_visit, self.n_cells)

    def _node_values(self, camera, a, b, nodes, cval):
        ia, ib = np.searchsorted(nodes, a), np.searchsorted(nodes, b)
        return cval[ia], cval[ib]

    def _polish(self, camera, size, surf, ua, ub, frac, ca, cb, tol_px, max_iter):
        """Illinois regula falsi along each crossing's cell edge onto E . n = 0 (true surface)."""
        eye = np.asarray(camera.eye)
        dview = -camera.rotation[2]
        # pixel length of each edge, from the true surface points at its ends
        Xa, _ = self.eval_points_normals(surf, ua[:, 0], ua[:, 1], normals=False)
        Xb, _ = self.eval_points_normals(surf, ub[:, 0], ub[:, 1], normals=False)
        Lpx = np.linalg.norm(camera.project(Xb, size) - camera.project(Xa, size), axis=1)
        Lpx = np.nan_to_num(Lpx, nan=1e6, posinf=1e6)
        lo, hi = np.zeros_like(frac), np.ones_like(frac)
        flo, fhi = ca.copy(), cb.copy()
        slo = flo >= 0
        x = frac.copy()
        side = np.zeros(len(x), np.int8)
        active = np.ones(len(x), bool)
        for _ in range(max_iter):
            idx = np.nonzero(active)[0]
            if idx.size == 0:
                break
            uv = ua[idx] + x[idx, None] * (ub[idx] - ua[idx])
            X, n = self.eval_points_normals(surf[idx], uv[:, 0], uv[:, 1])
            if camera.is_ortho:
                f = n @ dview
            else:
                E = X - eye
                f = np.einsum("ij,ij->i", E, n) / np.linalg.norm(E, axis=1).clip(1e-300)
            bad = ~np.isfinite(f)
            f = np.where(bad, 0.0, f)
            same = (f >= 0) == slo[idx]
            # Illinois: halve the value kept twice on the same side
            il, ih = idx[same], idx[~same]
            lo[il], flo[il] = x[il], f[same]
            hi[ih], fhi[ih] = x[ih], f[~same]
            fhi[il] = np.where(side[il] == 1, fhi[il] * 0.5, fhi[il])
            flo[ih] = np.where(side[ih] == -1, flo[ih] * 0.5, flo[ih])
            side[il], side[ih] = 1, -1
            den = fhi[idx] - flo[idx]
            with np.errstate(invalid="ignore", divide="ignore"):
                xn = (lo[idx] * fhi[idx] - hi[idx] * flo[idx]) / den
            xn = np.where(np.isfinite(xn), xn, 0.5 * (lo[idx] + hi[idx]))
            xn = np.clip(xn, lo[idx], hi[idx])
            step_px = np.abs(xn - x[idx]) * Lpx[idx]
            x[idx] = xn
            # converged: the step, or the bracket itself, is below the tolerance on screen
            done = (step_px < 0.25 * tol_px) | ((hi[idx] - lo[idx]) * Lpx[idx] < tol_px) | bad | (np.abs(f) == 0)
            active[idx[done]] = False
        uv = ua + x[:, None] * (ub - ua)
        X, _ = self.eval_points_normals(surf, uv[:, 0], uv[:, 1], normals=False)
        return x, X

    def _boundary_links(self, camera, size, xedges, X, tol_px):
        """Pairs of crossings on surface boundaries (shared edges, closed seams) at one point."""
        from scipy.spatial import cKDTree

        side = self.edge_side[xedges]
        bidx = np.nonzero(side >= 0)[0]
        if bidx.size < 2:
            return np.zeros((0, 2), np.int64)
        Xb = X[bidx]
        z = np.maximum(-camera.to_view(Xb)[:, 2], 1e-300)
        pix = camera.pixel_size_at(z, size[1])
        r_px = max(4.0 * tol_px, 0.5)
        ref = float(np.median(pix))
        tree = cKDTree(Xb / ref)
        pairs = tree.query_pairs(r_px * 4.0, output_type="ndarray")
        if pairs.size == 0:
            return np.zeros((0, 2), np.int64)
        d = np.linalg.norm(Xb[pairs[:, 0]] - Xb[pairs[:, 1]], axis=1)
        ok = d <= r_px * np.minimum(pix[pairs[:, 0]], pix[pairs[:, 1]])
        sa = self.edge_surf[xedges[bidx[pairs[:, 0]]]] * 4 + side[bidx[pairs[:, 0]]]
        sb = self.edge_surf[xedges[bidx[pairs[:, 1]]]] * 4 + side[bidx[pairs[:, 1]]]
        ok &= sa != sb
        pairs, d = pairs[ok], d[ok]
        used = set()
        out = []
        for k in np.argsort(d, kind="stable"):
            i, j = int(pairs[k, 0]), int(pairs[k, 1])
            if i in used or j in used:
                continue
            used.add(i)
            used.add(j)
            out.append((bidx[i], bidx[j]))
        return np.array(out, np.int64).reshape(-1, 2)


def cell_segments(ch: np.ndarray, xid: np.ndarray, c4: np.ndarray) -> np.ndarray:
    """Marching squares' segments, for cells with corners 00, 10, 11, 01 and edges bottom
    (00-10), right (10-11), top (01-11), left (00-01).

    ch (n, 4) bool: the sign changes on each cell's edges; xid (n, 4) int: the crossing on each
    edge (read where ch); c4 (n, 4): the corner values.  Returns (m, 2) pairs of crossings: one
    per cell with two changes, two per ambiguous cell (four changes), where the corners sharing
    the sign of the cell's mean are joined and the other pair cut off."""
    nch = ch.sum(1)
    two = nch == 2
    e_two = np.argsort(~ch[two], axis=1, kind="stable")[:, :2]
    seg = [np.take_along_axis(xid[two], e_two, 1)]
    amb = nch == 4
    if np.any(amb):
        xa = xid[amb]
        # join 00-11: cut corners 10 (edges 0, 1) and 01 (edges 2, 3); else cut 00 (3, 0) and 11 (1, 2)
        join_00_11 = (c4[amb].mean(1) >= 0) == (c4[amb, 0] >= 0)
        seg += [np.where(join_00_11[:, None], xa[:, [0, 1]], xa[:, [3, 0]]),
                np.where(join_00_11[:, None], xa[:, [2, 3]], xa[:, [1, 2]])]
    return np.concatenate(seg)


def _chain(n: int, seg: np.ndarray, links: np.ndarray):
    """Order the points of a max-degree-2 graph into polylines: [(indices, closed)].

    One depth-first pass from a virtual root tied to one start per component (an end point
    where there is one), so every component comes out contiguous and in path order.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components, depth_first_order

    e = np.concatenate([seg, links]) if links.size else seg
    e = e[e[:, 0] != e[:, 1]]
    deg = np.bincount(e.ravel(), minlength=n)
    G = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    ncomp, lab = connected_components(G, directed=False)
    # start per component: the smallest-index node of degree 1, else the smallest index
    key = np.where(deg == 1, 0, 1) * (n + 1) + np.arange(n)
    order = np.lexsort((key, lab))
    first = np.ones(n, bool)
    first[1:] = lab[order][1:] != lab[order][:-1]
    starts = order[first]
    root = n
    rows = np.concatenate([e[:, 0], np.full(len(starts), root)])
    cols = np.concatenate([e[:, 1], starts])
    G2 = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n + 1, n + 1)).tocsr()
    visit, pred = depth_first_order(G2, root, directed=False, return_predecessors=True)
    visit = visit[1:]
    pr = pred[visit]
    brk = np.ones(len(visit), bool)
    brk[1:] = pr[1:] != visit[:-1]
    bpos = np.nonzero(brk)[0]
    ends = np.append(bpos[1:], len(visit))
    comp_all_deg2 = np.bincount(lab, weights=(deg != 2).astype(float), minlength=ncomp) == 0
    comp_size = np.bincount(lab, minlength=ncomp)
    out = []
    for s, t in zip(bpos, ends):
        idx = visit[s:t]
        if pr[s] != root:  # a branch: start from its parent to stay connected
            idx = np.concatenate([[pr[s]], idx])
            closed = False
        else:
            c = lab[idx[0]]
            closed = bool(comp_all_deg2[c] and comp_size[c] >= 3 and t - s == comp_size[c])
        out.append((idx, closed))
    return out
