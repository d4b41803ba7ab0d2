"""Many NURBS surfaces (or curves) evaluated at scattered parameters in one vectorised pass.

CAD models are hundreds of faces, each its own surface with its own knots: evaluating them one
by one costs a few dozen array operations per face whatever its number of points.  `SurfacePack`
packs the knot vectors and control nets of all surfaces of one degree pair end to end (and
`CurvePack` those of curves of one degree), so that
the spans of all points are one search, the basis functions one `basis_ders` call (its knot
indices are global: each span points into its own surface's knots) and the control points one
gather (Piegl & Tiller A2.1-A2.3, A3.5 and A4.4, as in `NurbsSurface`).
"""
from __future__ import annotations

import numpy as np

from .basis import basis_ders
from .normals import _cross, _last


class SurfacePack:
    """Surfaces packed for evaluation at scattered points (`derivatives`, `points_normals`).

    Parameters
    ----------
    surfaces : list of NurbsSurface
    """

    def __init__(self, surfaces: list):
        self.surfaces = list(surfaces)
        n = len(self.surfaces)
        deg = np.array([[s.degree_u, s.degree_v] for s in self.surfaces], np.int64).reshape(n, 2)
        self.group = np.zeros(n, np.int64)  # surface -> its degree pair's group
        self._groups = []
        for g, (p, q) in enumerate(np.unique(deg, axis=0)):
            members = np.nonzero((deg[:, 0] == p) & (deg[:, 1] == q))[0]
            self.group[members] = g
            self._groups.append(_Group(int(p), int(q), [self.surfaces[i] for i in members], members, n))
        self._facts = None

    def _evaluate(self, sid, u, v, order):
        """(derivatives dict (k, l) -> (3, N), span widths Lu, Lv) of surface sid[i] at (u[i], v[i])."""
        sid = np.asarray(sid, np.int64)
        u = np.asarray(u, np.float64)
        v = np.asarray(v, np.float64)
        keys = [(k, l) for k in range(order + 1) for l in range(order + 1 - k)]
        out = {key: np.empty((3, len(u))) for key in keys}
        Lu, Lv = np.empty(len(u)), np.empty(len(u))
        g_of = self.group[sid]
        for g, grp in enumerate(self._groups):
            idx = np.nonzero(g_of == g)[0] if len(self._groups) > 1 else np.arange(len(u))
            if not len(idx):
                continue
            S, Lu[idx], Lv[idx] = grp.evaluate(grp.local[sid[idx]], u[idx], v[idx], order)
            for key in keys:
                out[key][:, idx] = S[key]
        return out, Lu, Lv

    def derivatives(self, sid, u, v, order: int = 0) -> dict:
        """Rational derivatives S^(k,l), k + l <= order (0, 1 or 2), of surface sid[i] at
        (u[i], v[i]): dict (k, l) -> component-first (3, N) arrays."""
        return self._evaluate(sid, u, v, order)[0]

    def evaluate(self, sid, u, v) -> np.ndarray:
        """Points (N, 3) of surface sid[i] at (u[i], v[i])."""
        return _last(self.derivatives(sid, u, v, 0)[0, 0])

    def points_normals(self, sid, u, v) -> tuple[np.ndarray, np.ndarray]:
        """Points and unit normals (N, 3 each), the normals exactly as `NurbsSurface.normals`
        gives them: S_u x S_v normalised, and that method itself where it may do more (points
        on a (nearly) collapsed boundary row, points whose cross product is suspect by its
        scale-free test, every point of a surface with an artefact row next to a boundary)."""
        sid = np.asarray(sid, np.int64)
        u = np.asarray(u, np.float64)
        v = np.asarray(v, np.float64)
        S, Lu, Lv = self._evaluate(sid, u, v, 1)
        n = _cross(S[1, 0], S[0, 1])
        nn2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2]
        su2 = (S[1, 0] * S[1, 0]).sum(axis=0) * (Lu * Lu)
        sv2 = (S[0, 1] * S[0, 1]).sum(axis=0) * (Lv * Lv)
        s2 = su2 + sv2
        exact = ~(nn2 * (Lu * Lu) * (Lv * Lv) > 1e-16 * s2 * s2)
        deg, near, dom = self._boundary_facts()
        d, du, dv = deg[sid], dom[sid, 1] - dom[sid, 0], dom[sid, 3] - dom[sid, 2]
        exact |= near[sid]
        exact |= d[:, 0] & (u <= dom[sid, 0] + 1e-12 * du)
        exact |= d[:, 1] & (u >= dom[sid, 1] - 1e-12 * du)
        exact |= d[:, 2] & (v <= dom[sid, 2] + 1e-12 * dv)
        exact |= d[:, 3] & (v >= dom[sid, 3] - 1e-12 * dv)
        ok = ~exact
        n[:, ok] *= 1.0 / np.sqrt(nn2[ok])
        N = _last(n)
        if exact.any():  # per point, so the points of one surface can go on their own
            idx = np.nonzero(exact)[0]
            idx = idx[np.argsort(sid[idx], kind="stable")]
            for part in np.split(idx, np.flatnonzero(np.diff(sid[idx])) + 1):
                N[part] = self.surfaces[int(sid[part[0]])].normals(u[part], v[part])
        return _last(S[0, 0]), N

    def _boundary_facts(self):
        """Per surface: its (nearly) collapsed boundary rows (n, 4), whether one is an artefact
        row (n,), and its domain (n, 4) = u0, u1, v0, v1."""
        if self._facts is None:
            deg = np.array([s._degenerate_boundaries() for s in self.surfaces], bool).reshape(-1, 4)
            near = np.array([any(s._near_collapsed) for s in self.surfaces], bool)
            dom = np.array([[*s.domain[0], *s.domain[1]] for s in self.surfaces], np.float64).reshape(-1, 4)
            self._facts = (deg, near, dom)
        return self._facts


def grid_derivatives(surfaces: list, grids: list, order: int = 2) -> list:
    """`NurbsSurface.derivatives_grid(us, vs, order)` of many surfaces on their grids (us, vs),
    bitwise the same: the basis matrices of all surfaces of one degree come from one
    `basis_ders` call (the spans searched in the packed knots), the control-net products stay
    per surface."""
    from .surface import NurbsSurface

    items = [(s.knots_u, s.degree_u, s.shape[0], np.asarray(g[0], np.float64).ravel()) for s, g in zip(surfaces, grids)]
    items += [(s.knots_v, s.degree_v, s.shape[1], np.asarray(g[1], np.float64).ravel()) for s, g in zip(surfaces, grids)]
    B = basis_matrices(items, order)
    n = len(surfaces)
    return [{key: _last(val) for key, val in NurbsSurface._rational(s._homog_grid(g0, g1, order, B[i], B[n + i]),
                                                                     order).items()}
            for i, (s, (g0, g1)) in enumerate(zip(surfaces, grids))]


def basis_matrices(items: list, order: int = 0) -> list:
    """`basis_matrix(knots, degree, n_ctrl, t, order)` for many (knots, degree, n_ctrl, t), bitwise
    the same, one `basis_ders` call per degree."""
    out = [None] * len(items)
    deg = np.array([it[1] for it in items], np.int64)
    for p in np.unique(deg):
        members = np.nonzero(deg == p)[0]
        kn = _Knots([items[i][0] for i in members], int(p), np.array([items[i][2] for i in members], np.int64))
        lens = np.array([len(items[i][3]) for i in members], np.int64)
        j = np.repeat(np.arange(len(members)), lens)
        t = np.concatenate([items[i][3] for i in members])
        span = kn.spans(j, t)
        d = basis_ders(kn.flat, int(p), span, t, order)  # (k, r, N)
        local = span - kn.start[j]
        start = 0
        for m, i in enumerate(members):
            sl = slice(start, start + lens[m])
            start += lens[m]
            B = np.zeros((order + 1, lens[m], items[i][2]))
            cols = local[sl][None, :] - p + np.arange(p + 1)[:, None]
            B[:, np.arange(lens[m])[None, :], cols] = d[:, :, sl]
            out[i] = B
    return out


class CurvePack:
    """NURBS curves (degree, knots, homogeneous control points (n, 4) each) packed for
    evaluation at scattered parameters, one pass per degree (`evaluate`)."""

    def __init__(self, degrees, knots: list, Pw: list):
        self.degree = np.asarray(degrees, np.int64).reshape(-1)
        self._groups = []
        self.group = np.zeros(len(self.degree), np.int64)
        self.local = np.zeros(len(self.degree), np.int64)
        for g, p in enumerate(np.unique(self.degree)):
            members = np.nonzero(self.degree == p)[0]
            self.group[members] = g
            self.local[members] = np.arange(len(members))
            n = np.array([len(Pw[i]) for i in members], np.int64)
            kn = _Knots([knots[i] for i in members], int(p), n)
            self._groups.append((int(p), kn, np.concatenate([Pw[i] for i in members]), np.r_[0, np.cumsum(n)[:-1]]))

    def evaluate(self, cid, t) -> np.ndarray:
        """Points (N, 3) of curve cid[i] at t[i], clamped into its domain."""
        cid = np.asarray(cid, np.int64)
        t = np.asarray(t, np.float64)
        out = np.empty((len(t), 3))
        g_of = self.group[cid]
        for g, (p, kn, Pw, base) in enumerate(self._groups):
            idx = np.nonzero(g_of == g)[0] if len(self._groups) > 1 else np.arange(len(t))
            if not len(idx):
                continue
            j = self.local[cid[idx]]
            tt = np.minimum(np.maximum(t[idx], kn.lo[j]), kn.hi[j])
            span = kn.spans(j, tt)
            N = basis_ders(kn.flat, p, span, tt, 0)[0]  # (p + 1, n)
            rows = (base[j] + span - kn.start[j] - p)[:, None] + np.arange(p + 1)[None, :]
            H = np.einsum("an,nac->nc", N, Pw[rows])
            out[idx] = H[:, :3] / H[:, 3:]
        return out


class _Knots:
    """The knot vectors of one direction of many surfaces (one degree), end to end, and a
    search key per knot that orders them surface by surface: 2 j + (t - t0_j) / (t1_j - t0_j)."""

    def __init__(self, knots: list, degree: int, n_ctrl: np.ndarray):
        self.p = degree
        self.flat = np.concatenate(knots)
        lens = np.array([len(k) for k in knots], np.int64)
        self.start = np.r_[0, np.cumsum(lens)[:-1]]
        self.lo = self.flat[self.start + degree]  # domain start and end per surface
        self.hi = self.flat[self.start + n_ctrl]
        self.n_ctrl = n_ctrl
        # only the domain's knots (degree .. n_ctrl) are searched
        cnt = n_ctrl - degree + 1
        j = np.repeat(np.arange(len(knots)), cnt)
        sel = np.repeat(self.start + degree, cnt) + np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
        self.key = 2.0 * j + (self.flat[sel] - self.lo[j]) / (self.hi[j] - self.lo[j])
        self.sel = sel

    def spans(self, j: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Global knot index k of each t on surface j with flat[k] <= t < flat[k + 1] (P&T A2.1:
        the last non-empty span at and beyond the domain's end, the first before its start)."""
        lo, hi = self.lo[j], self.hi[j]
        key = 2.0 * j + np.clip((t - lo) / (hi - lo), 0.0, 1.0)
        k = self.sel[np.clip(np.searchsorted(self.key, key, side="right") - 1, 0, len(self.sel) - 1)]
        first = self.start[j] + self.p
        last = self.start[j] + self.n_ctrl[j] - 1
        k = np.minimum(np.maximum(k, first), last)
        for _ in range(self.p + 2):  # the key's rounding: at most a knot's multiplicity off
            up = (k < last) & (self.flat[np.minimum(k + 1, len(self.flat) - 1)] <= t)
            down = (k > first) & (self.flat[k] > t)
            if not (up.any() or down.any()):
                break
            k = k + up - down
        return k


class _Group:
    """Surfaces of one degree pair (p, q): knots and homogeneous control points end to end."""

    def __init__(self, p: int, q: int, surfaces: list, members: np.ndarray, n_all: int):
        self.p, self.q = p, q
        self.local = np.full(n_all, -1, np.int64)
        self.local[members] = np.arange(len(members))
        shape = np.array([s.shape for s in surfaces], np.int64)
        self.nv = shape[:, 1]
        self.ku = _Knots([s.knots_u for s in surfaces], p, shape[:, 0])
        self.kv = _Knots([s.knots_v for s in surfaces], q, shape[:, 1])
        self.Pw = np.concatenate([s._Pw_cf.reshape(4, -1) for s in surfaces], axis=1)  # (4, sum nu nv)
        self.base = np.r_[0, np.cumsum(shape[:, 0] * shape[:, 1])[:-1]]

    def evaluate(self, j, u, v, order):
        """(rational derivatives up to `order`, span widths Lu, Lv) at (u, v) of local surfaces j."""
        p, q = self.p, self.q
        su = self.ku.spans(j, u)
        sv = self.kv.spans(j, v)
        Du = basis_ders(self.ku.flat, p, su, u, order)  # (k, a, N)
        Dv = basis_ders(self.kv.flat, q, sv, v, order)
        iu = (su - self.ku.start[j] - p)[:, None] + np.arange(p + 1)[None, :]  # local control rows
        iv = (sv - self.kv.start[j] - q)[:, None] + np.arange(q + 1)[None, :]
        flat = (self.base[j][:, None] + iu * self.nv[j][:, None])[:, :, None] + iv[:, None, :]
        G = self.Pw[:, flat]  # (4, N, p+1, q+1)
        A = {}
        for k in range(order + 1):
            T = np.einsum("an,cnab->cnb", Du[k], G)
            for l in range(order + 1 - k):
                A[k, l] = np.einsum("bn,cnb->cn", Dv[l], T)
        from .surface import NurbsSurface

        return (NurbsSurface._rational(A, order), self.ku.flat[su + 1] - self.ku.flat[su],
                self.kv.flat[sv + 1] - self.kv.flat[sv])


__all__ = ["CurvePack", "SurfacePack", "basis_matrices", "grid_derivatives"]
