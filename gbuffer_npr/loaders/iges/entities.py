"""IGES entities built into geometry: curves (100-130) as pieces, surfaces (108-198, 140) as
NURBS (`Builder`), plane frames and offset surfaces."""
from __future__ import annotations

import math
from collections import Counter
import numpy as np

from ...errors import InputError
from ...nurbs import NurbsSurface
from ...nurbs.basis import basis_matrix
from ..common import Piece, arc_piece as _arc_pieces, close, join_samples, sample_each, sample_pieces
from .lexer import ANALYTIC, Entity, IgesFile, Unbuildable


def _line_piece(p0, p1):
    return Piece(1, np.array([0.0, 0.0, 1.0, 1.0]), np.array([p0, p1], dtype=np.float64), np.ones(2), 0.0, 1.0)


class Builder:
    """Turns IGES entities into NurbsSurfaces with trim loops."""

    def __init__(self, f: IgesFile):
        self.f = f
        self.mm = f.mm_per_unit
        self.skipped = Counter()
        self._samples = {}  # (id of a piece, dims, tolerance) -> its points (`presample`)
        self.floor3 = 0.0  # the least default tolerance of model-space curves (file units)

    # ------------------------------------------------------------------ sampling
    def _tol(self, pieces, tol, dims):
        if tol is None:  # 1e-5 of the pieces' extent (`sample_pieces`); model-space: at least floor3
            P = np.concatenate([p.points for p in pieces])
            tol = 1e-5 * max(float(np.max(np.ptp(P[:, :dims], axis=0))), 1e-300)
            if dims == 3:
                tol = max(tol, self.floor3)
        return tol

    def presample(self, requests) -> None:
        """Sample the pieces of many (pieces, tol, dims) requests at once (`sample_each`, one
        pass per dims), for `sample` to find."""
        for dims in (2, 3):
            todo = {}
            for pieces, tol, d in requests:
                if d == dims:
                    tol = self._tol(pieces, tol, dims)
                    for p in pieces:
                        todo.setdefault((id(p), dims, tol), p)
            keys = list(todo)
            for key, X in zip(keys, sample_each([todo[k] for k in keys], [k[2] for k in keys], dims)):
                self._samples[key] = X

    def sample(self, pieces, tol, dims=3) -> np.ndarray:
        """`sample_pieces(pieces, tol, dims)`, from the points `presample` made where it made them."""
        tol = self._tol(pieces, tol, dims)
        got = [self._samples.get((id(p), dims, tol)) for p in pieces]
        if any(X is None for X in got):
            return sample_pieces(pieces, tol, dims)
        return join_samples(got)

    # ------------------------------------------------------------------ transforms
    def transform(self, e: Entity, depth=0):
        """(R, T) of the entity's 124 chain (identity when none)."""
        R, T = np.eye(3), np.zeros(3)
        if not e.transform:
            return R, T
        if depth > 32:
            self.f.fail("transformation chain too deep (a loop of 124 pointers?)", e, e.line)
        t = self.f.entities.get(abs(e.transform))
        if t is None or t.type != 124:
            self.f.fail(f"transformation matrix pointer {e.transform} is not a 124 entity (wrong pointer)", e, e.line)
        self.f.need(t, 12, "transformation matrix")
        M = self.f.floats(t, 0, 12).reshape(3, 4)
        R2, T2 = self.transform(t, depth + 1)
        return R2 @ M[:, :3], R2 @ M[:, 3] + T2

    # ------------------------------------------------------------------ curves -> pieces
    def curve(self, e: Entity, depth=0) -> list[Piece]:
        f = self.f
        if depth > 64:
            f.fail("composite curves nested too deeply", e, e.line)
        if e.type == 110:
            f.need(e, 6, "line")
            a = f.floats(e, 0, 6)
            pieces = [_line_piece(a[:3], a[3:])]
        elif e.type == 100:
            f.need(e, 7, "circular arc")
            zt, x1, y1, x2, y2, x3, y3 = f.floats(e, 0, 7)
            r = math.hypot(x2 - x1, y2 - y1)
            if not r > 0:
                raise Unbuildable(e, "circular arc of radius 0")
            a0 = math.atan2(y2 - y1, x2 - x1)
            a1 = math.atan2(y3 - y1, x3 - x1)
            while a1 <= a0 + 1e-12:
                a1 += 2 * math.pi
            pieces = [_arc_pieces(np.array([x1, y1, zt]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), r, a0, a1)]
        elif e.type == 126:
            pieces = [self.bspline_curve(e)]
        elif e.type == 112:
            pieces = [self.spline_curve(e)]
        elif e.type == 104:
            pieces = [self.conic_arc(e)]
        elif e.type == 102:
            f.need(e, 1, "composite curve")
            (n,) = f.ints(e, 0, 1)
            if n < 0:
                f.fail(f"composite curve with {n} members", e, f._line(e, 0))
            f.need(e, 1 + n, "composite curve")
            pieces = []
            for k in range(n):
                sub = f.get(e.params[1 + k], e, 1 + k)
                pieces += self.curve(sub, depth + 1)
        elif e.type == 130:
            pieces = [self.offset_curve(e, depth)]
        else:
            raise Unbuildable(e, f"type {e.type} (form {e.form}) is not a supported curve "
                                 "(100, 102, 104 ellipses, 110, 112, 126, 130)")
        R, T = self.transform(e)
        if e.transform:
            pieces = [p.transformed(R, T) for p in pieces]
        return pieces

    #: samples per knot span of the base curve of a 130 offset (a polyline through them)
    OFFSET_SAMPLES = 256

    def offset_curve(self, e: Entity, depth=0) -> Piece:
        """130 offset curve (IGES 5.3 sec. 4.60) with a constant distance (flag 1): the base curve
        C moved by d along V x T (V the unit normal of its plane, T its unit tangent: OpenCascade's
        reading of the entity, so that a positive d moves a counter-clockwise circle inwards), as a
        polyline (degree-1 piece) through OFFSET_SAMPLES points per knot span of each base piece,
        over the whole base curve (TT1 and TT2 are not read)."""
        f = self.f
        f.need(e, 14, "offset curve")
        bde, flag = f.ints(e, 0, 2)
        if flag != 1:
            raise Unbuildable(e, f"offset curve whose distance varies (flag {flag}); only constant offsets (1)")
        d = float(f.floats(e, 5, 1)[0])
        V = f.floats(e, 9, 3)
        if not np.linalg.norm(V) > 0:
            raise Unbuildable(e, "offset curve with a zero plane normal")
        V = V / np.linalg.norm(V)
        base = f.get(bde, e, 0)
        pts = []
        for p in self.curve(base, depth + 1):
            ks = np.unique(p.knots[p.degree: len(p.points) + 1])
            ks = ks[(ks > p.t0) & (ks < p.t1)]
            br = np.r_[p.t0, ks, p.t1]
            fr = np.linspace(0.0, 1.0, self.OFFSET_SAMPLES + 1)[:-1]
            t = np.r_[(br[:-1, None] + (br[1:] - br[:-1])[:, None] * fr[None, :]).ravel(), br[-1:]]
            X, dX = p.derivative(t)
            N = np.cross(V, dX)
            L = np.linalg.norm(N, axis=1)
            if not np.all(L > 0):
                raise Unbuildable(e, "offset curve whose base curve has no tangent across its plane's normal")
            Y = X + d * N / L[:, None]
            pts.append(Y if not pts else Y[1:] if np.allclose(Y[0], pts[-1][-1]) else Y)
        P = np.concatenate(pts)
        n = len(P)
        knots = np.r_[0.0, np.arange(n, dtype=np.float64), n - 1.0]
        return Piece(1, knots, P, np.ones(n), 0.0, float(n - 1))

    def bspline_curve(self, e: Entity) -> Piece:
        f = self.f
        f.need(e, 6, "rational B-spline curve")
        K, M, planar, closed, poly, periodic = f.ints(e, 0, 6)
        if K < 0 or M < 1 or K + 1 < M + 1 - 1 or K + 1 < M:
            f.fail(f"rational B-spline curve: bad upper index {K} or degree {M}", e, f._line(e, 0))
        nk = K + M + 2
        want = 6 + nk + (K + 1) + 3 * (K + 1) + 2
        f.need(e, want, f"rational B-spline curve (K={K}, M={M})")
        a = f.floats(e, 6, want - 6)
        knots = a[:nk]
        w = a[nk: nk + K + 1]
        P = a[nk + K + 1: nk + 4 * (K + 1)].reshape(K + 1, 3)
        v0, v1 = a[nk + 4 * (K + 1):][:2]
        if np.any(np.diff(knots) < 0):
            raise Unbuildable(e, f"knot sequence decreases (line {f._line(e, 6)})")
        if np.any(w <= 0):
            raise Unbuildable(e, f"non-positive weight (line {f._line(e, 6 + nk)})")
        k0, k1 = knots[M], knots[K + 1]
        if not v1 > v0:  # some writers leave the range empty: the knots' domain is the curve
            v0, v1 = k0, k1
        v0, v1 = max(v0, k0), min(v1, k1)
        if not v1 > v0:
            raise Unbuildable(e, f"B-spline curve with an empty parameter range [{v0}, {v1}]")
        return Piece(M, knots, P, w, float(v0), float(v1))

    def spline_curve(self, e: Entity) -> Piece:
        """112 parametric spline curve: N cubic polynomial segments, each turned into its Bezier
        control points (exact), joined as one B-spline with triple interior knots."""
        f = self.f
        f.need(e, 4, "parametric spline curve")
        ctype, H, ndim, N = f.ints(e, 0, 4)
        if N < 1 or H > 3 or H < 0:
            raise Unbuildable(e, f"parametric spline curve with {N} segments of degree {H}")
        want = 4 + (N + 1) + 12 * N
        f.need(e, want, f"parametric spline curve (N={N})")
        a = f.floats(e, 4, want - 4)
        T = a[:N + 1]
        h = np.diff(T)
        if np.any(h <= 0):
            raise Unbuildable(e, "breakpoints do not increase")
        C = a[N + 1:].reshape(N, 3, 4)  # segment, coordinate, (A, B, C, D) of A + B s + C s^2 + D s^3
        A0, B1, C2, D3 = (C[:, :, k] * h[:, None] ** k for k in range(4))
        P = np.stack([A0, A0 + B1 / 3, A0 + 2 * B1 / 3 + C2 / 3, A0 + B1 + C2 + D3], 1)  # (N, 4, 3)
        pts = np.concatenate([P[:, :3].reshape(-1, 3), P[-1:, 3]])
        knots = np.r_[np.full(4, T[0]), np.repeat(T[1:-1], 3), np.full(4, T[-1])]
        return Piece(3, knots, pts, np.ones(len(pts)), float(T[0]), float(T[-1]))

    def conic_arc(self, e: Entity) -> Piece:
        """104 conic arc: ellipses (A x^2 + C y^2 + F = 0 in definition space) as the affine image
        of a rational circle arc, counter-clockwise from the start to the end point."""
        f = self.f
        f.need(e, 11, "conic arc")
        A, B, C, D, E, F, zt, x1, y1, x2, y2 = f.floats(e, 0, 11)
        if abs(B) > 1e-12 * (abs(A) + abs(C)) or abs(D) + abs(E) > 1e-12 * (abs(A) + abs(C) + abs(F)):
            raise Unbuildable(e, "conic arc not in standard position")
        if not (A * C > 0 and F * A < 0):
            raise Unbuildable(e, "conic arc is a parabola or hyperbola (only ellipses are built)")
        ra, rb = math.sqrt(-F / A), math.sqrt(-F / C)
        a0 = math.atan2(y1 / rb, x1 / ra)
        a1 = math.atan2(y2 / rb, x2 / ra)
        while a1 <= a0 + 1e-12:
            a1 += 2 * math.pi
        return _arc_pieces(np.array([0.0, 0.0, zt]), np.array([ra, 0, 0]), np.array([0, rb, 0.0]), 1.0, a0, a1)

    # ------------------------------------------------------------------ surfaces
    def surface(self, e: Entity, depth: int = 0):
        """(NurbsSurface, uvmap, default outer loop or None).  uvmap maps IGES (u, v) arrays to the
        NURBS parameters (identity for 128).  A 108 plane gives ("plane", PlaneFrame, bound):
        its patch is sized to the loops that trim it.  Unbuildable for what cannot be built."""
        f = self.f
        where = f"{f.path}, {e.name()}"
        if e.type == 128:
            f.need(e, 9, "rational B-spline surface")
            K1, K2, M1, M2 = f.ints(e, 0, 4)
            if K1 < 1 or K2 < 1 or M1 < 1 or M2 < 1 or M1 > K1 or M2 > K2:
                f.fail(f"rational B-spline surface: bad indices K1={K1} K2={K2} M1={M1} M2={M2}", e, f._line(e, 0))
            n1, n2 = K1 + M1 + 2, K2 + M2 + 2
            nc = (K1 + 1) * (K2 + 1)
            want = 9 + n1 + n2 + nc + 3 * nc + 4
            f.need(e, want, f"rational B-spline surface (K1={K1}, K2={K2}, M1={M1}, M2={M2})")
            a = f.floats(e, 9, want - 9)
            ku, kv = a[:n1], a[n1: n1 + n2]
            o = n1 + n2
            W = a[o: o + nc].reshape(K2 + 1, K1 + 1).T  # IGES: first index fastest
            P = a[o + nc: o + 4 * nc].reshape(K2 + 1, K1 + 1, 3).transpose(1, 0, 2)
            u0, u1, v0, v1 = a[o + 4 * nc: o + 4 * nc + 4]
            R, T = self.transform(e)
            s = self._nurbs(M1, M2, ku, kv, (P @ R.T + T) * self.mm, W, where, e)
            (du0, du1), (dv0, dv1) = s.domain
            rect = None
            tol = 1e-9 * max(du1 - du0, dv1 - dv0)
            if u0 > du0 + tol or u1 < du1 - tol or v0 > dv0 + tol or v1 < dv1 - tol:
                rect = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1], [u0, v0]])
            return s, None, rect
        if e.type == 120:
            f.need(e, 4, "surface of revolution")
            axis = f.get(e.params[0], e, 0)
            gen = f.get(e.params[1], e, 1)
            sa, ta = f.floats(e, 2, 2)
            if axis.type != 110:
                raise Unbuildable(e, f"surface of revolution axis DE {axis.de} is type {axis.type}, not a line (110)")
            ap = self.curve(axis)[0].points
            gp = self.curve(gen)
            if len(gp) != 1:
                raise Unbuildable(e, f"surface of revolution with a composite generatrix (DE {gen.de})")
            if not ta > sa:
                raise Unbuildable(e, f"surface of revolution with empty angle range [{sa}, {ta}]")
            return self._revolve(gp[0], ap[0], ap[1] - ap[0], sa, ta, e, where)
        if e.type == 122:
            f.need(e, 4, "tabulated cylinder")
            dire = f.get(e.params[0], e, 0)
            L = f.floats(e, 1, 3)
            gp = self.curve(dire)
            if len(gp) != 1:
                raise Unbuildable(e, f"tabulated cylinder with a composite directrix (DE {dire.de})")
            return self._extrude(gp[0], L, e, where)
        if e.type == 108:
            return self._plane(e, where)
        if e.type == 114:
            return self.spline_surface(e, where), None, None
        if e.type == 140:
            return self._offset(e, where, depth)
        if e.type == 190:
            return self._plane_190(e)
        if e.type in ANALYTIC:
            return "analytic", e, None
        raise Unbuildable(e, f"type {e.type} (form {e.form}) is not a supported surface "
                             "(108, 114, 120, 122, 128, 140, 190-198)")

    def spline_surface(self, e: Entity, where: str) -> NurbsSurface:
        """114 parametric spline surface: M x N bicubic polynomial patches in the local
        parameters s = u - TU(i), t = v - TV(j), coefficient k of a coordinate multiplying
        s^(k mod 4) t^(k div 4); patches row by row (u outer), each row followed by one patch of
        arbitrary values, as IGES 5.3 lays them out.  Each patch becomes its Bezier net (exact),
        joined as a B-spline with triple interior knots in the IGES parameters."""
        f = self.f
        f.need(e, 4, "parametric spline surface")
        ctype, ptype, M, N = f.ints(e, 0, 4)
        if M < 1 or N < 1:
            raise Unbuildable(e, f"parametric spline surface with {M} x {N} patches")
        base = 4 + (M + 1) + (N + 1)
        want = base + 48 * ((M - 1) * (N + 1) + N)
        f.need(e, want, f"parametric spline surface ({M} x {N} patches)")
        TU = f.floats(e, 4, M + 1)
        TV = f.floats(e, 5 + M, N + 1)
        hu, hv = np.diff(TU), np.diff(TV)
        if np.any(hu <= 0) or np.any(hv <= 0):
            raise Unbuildable(e, "breakpoints do not increase")
        rows = [f.floats(e, base + 48 * i * (N + 1), 48 * N).reshape(N, 3, 4, 4) for i in range(M)]
        Cf = np.stack(rows)  # (M, N, xyz, t power, s power)
        Cf = np.transpose(Cf, (0, 1, 4, 3, 2))  # (M, N, s power a, t power b, xyz)
        a = np.arange(4)
        Cf = Cf * (hu[:, None, None, None, None] ** a[None, None, :, None, None]
                   * hv[None, :, None, None, None] ** a[None, None, None, :, None])
        # power basis on [0, 1] -> Bezier: b_k = sum_a C(k, a) / C(3, a) c_a
        Bm = np.array([[math.comb(k, j) / math.comb(3, j) if j <= k else 0.0 for j in range(4)] for k in range(4)])
        B = np.einsum("ka,mnabc,lb->mnklc", Bm, Cf, Bm)  # (M, N, 4, 4, xyz)
        P = np.zeros((3 * M + 1, 3 * N + 1, 3))
        for i in range(M):  # patches, not points: each writes its 4 x 4 net
            for j in range(N):
                P[3 * i: 3 * i + 4, 3 * j: 3 * j + 4] = B[i, j]
        ku = np.r_[np.full(4, TU[0]), np.repeat(TU[1:-1], 3), np.full(4, TU[-1])]
        kv = np.r_[np.full(4, TV[0]), np.repeat(TV[1:-1], 3), np.full(4, TV[-1])]
        R, T = self.transform(e)
        return self._nurbs(3, 3, ku, kv, (P @ R.T + T) * self.mm, None, where, e)

    # ------------------------------------------------------------------ 190-198 (B-rep analytic surfaces)
    def _vec(self, e: Entity, k: int, types) -> np.ndarray:
        """The coordinates of the 116 point or 123 direction parameter k of e points to."""
        p = self.f.get(e.params[k], e, k)
        if p.type not in types:
            raise Unbuildable(e, f"parameter {k + 1} points to a type {p.type}, not {' or '.join(map(str, types))}")
        self.f.need(p, 3, "point" if p.type == 116 else "direction")
        return self.f.floats(p, 0, 3)

    def _frame(self, e: Entity, k_axis: int, k_ref: int | None):
        """Unit axis Z and reference X perpendicular to it (from the reference direction if given)."""
        Z = self._vec(e, k_axis, (123,))
        if not np.linalg.norm(Z) > 0:
            raise Unbuildable(e, "zero axis direction")
        Z = Z / np.linalg.norm(Z)
        X = None
        if k_ref is not None and e.form == 1 and len(e.params) > k_ref:
            X = self._vec(e, k_ref, (123,))
            X = X - (X @ Z) * Z
            X = X / np.linalg.norm(X) if np.linalg.norm(X) > 0 else None
        if X is None:
            X = np.cross(Z, [1.0, 0, 0] if abs(Z[0]) < 0.9 else [0, 1.0, 0])
            X /= np.linalg.norm(X)
        return Z, X

    def _plane_190(self, e: Entity):
        f = self.f
        f.need(e, 2, "plane surface")
        P0 = self._vec(e, 0, (116,))
        N = self._vec(e, 1, (123,))
        if not np.linalg.norm(N) > 0:
            raise Unbuildable(e, "plane surface with a zero normal")
        R, T = self.transform(e)
        nw = R @ (N / np.linalg.norm(N))
        nw /= np.linalg.norm(nw)
        e1 = np.cross(nw, [1.0, 0, 0] if abs(nw[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        return "plane", PlaneFrame((P0 @ R.T + T) * self.mm, e1, np.cross(nw, e1)), None

    def analytic(self, e: Entity, X_world: np.ndarray | None):
        """192 cylinder, 194 cone, 196 sphere, 198 torus as exact NURBS surfaces of revolution
        (u along the generatrix, v the angle around the axis); cylinders and cones span the
        axial range of the face's boundary points X_world (mm), padded by 1%."""
        f = self.f
        where = f"{f.path}, {e.name()}"
        f.need(e, 3, "analytic surface")
        C = self._vec(e, 0, (116,))
        R, T = self.transform(e)
        if e.type in (192, 194):
            Z, X = self._frame(e, 1, 3 if e.type == 192 else 4)
            r = float(f.floats(e, 2, 1)[0])
            tan = math.tan(math.radians(float(f.floats(e, 3, 1)[0]))) if e.type == 194 else 0.0
            if X_world is None or not len(X_world):
                raise Unbuildable(e, "cylinder or cone with no boundary to size it")
            Cw, Zw = (C @ R.T + T) * self.mm, R @ Z
            t = (X_world - Cw) @ Zw / (self.mm * float(Zw @ Zw))
            t0, t1 = float(t.min()), float(t.max())
            pad = 0.01 * max(t1 - t0, 1e-9 * max(abs(r), 1.0))
            t0, t1 = t0 - pad, t1 + pad
            g = _line_piece(C + (r + t0 * tan) * X + t0 * Z, C + (r + t1 * tan) * X + t1 * Z)
        elif e.type == 196:
            r = float(f.floats(e, 1, 1)[0])
            Z, X = self._frame(e, 2, 3) if len(e.params) > 2 and e.form == 1 else (np.array([0, 0, 1.0]),
                                                                                      np.array([1.0, 0, 0]))
            g = _arc_pieces(C, X, Z, r, -math.pi / 2, math.pi / 2)
        else:
            f.need(e, 4, "toroidal surface")
            Z, X = self._frame(e, 1, 4)
            Rm, rm = (float(x) for x in f.floats(e, 2, 2))
            if not rm > 0:
                raise Unbuildable(e, f"torus with minor radius {rm}")
            g = _arc_pieces(C + Rm * X, X, Z, rm, 0.0, 2 * math.pi)
        if e.type != 198 and not r > 0:
            raise Unbuildable(e, f"radius {r}")
        return self._revolve(g, C, Z, 0.0, 2 * math.pi, e, where)

    def _nurbs(self, p, q, ku, kv, P, W, where, e):
        """A validated NurbsSurface; what the validation refuses makes the entity unbuildable."""
        try:
            return NurbsSurface(p, q, ku, kv, P, W, where=where)
        except InputError as err:
            why = str(err).split(": ", 1)[-1] if str(err).startswith(where) else str(err)
            raise Unbuildable(e, f"{why} (line {self.f._line(e, 0)})") from None

    def _revolve(self, g: Piece, origin, axis, sa, ta, e, where):
        """Exact NURBS surface of revolution (Piegl & Tiller A8.1): u along the generatrix, v the angle."""
        R, T = self.transform(e)
        a = axis / np.linalg.norm(axis)
        X = g.points - origin
        O = origin + np.outer(X @ a, a)  # projections on the axis
        xr = g.points - O
        yr = np.cross(a, xr)
        arc = _arc_pieces(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), 1.0, sa, ta)
        c, s = arc.points[:, 0], arc.points[:, 1]  # unit circle control points (with 1/w1 radii)
        P = O[:, None, :] + c[None, :, None] * xr[:, None, :] + s[None, :, None] * yr[:, None, :]
        W = g.weights[:, None] * arc.weights[None, :]
        P = (P @ R.T + T) * self.mm
        surf = self._nurbs(g.degree, 2, g.knots, arc.knots, P, W, where, e)
        gmap = g.remap

        def uvmap(u, v):
            return (gmap(u) if gmap else u), arc.remap(v)
        rect = self._rect_if_sub(surf, g, (sa, ta), gmap, arc.remap)
        return surf, uvmap, rect

    def _extrude(self, g: Piece, L, e, where):
        """Tabulated cylinder S(u, v) = C(t(u)) + v (L - C(t0)), u, v in [0, 1] (IGES 122)."""
        R, T = self.transform(e)
        c0 = g.evaluate(np.array([g.t0]))[0]
        d = L - c0
        P = np.stack([g.points, g.points + d], axis=1)
        W = np.stack([g.weights, g.weights], axis=1)
        P = (P @ R.T + T) * self.mm
        surf = self._nurbs(g.degree, 1, g.knots, [0.0, 0.0, 1.0, 1.0], P, W, where, e)
        t0, t1, gmap = g.t0, g.t1, g.remap

        def uvmap(u, v):
            t = t0 + np.asarray(u) * (t1 - t0)
            return (gmap(t) if gmap else t), v
        (du0, du1), _ = surf.domain
        rect = None
        if g.t0 > du0 + 1e-12 or g.t1 < du1 - 1e-12:
            rect = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
        return surf, uvmap, rect

    @staticmethod
    def _rect_if_sub(surf, g, vrange, umap, vmap):
        (du0, du1), _ = surf.domain
        if g.t0 > du0 + 1e-12 or g.t1 < du1 - 1e-12:
            return np.array([[g.t0, vrange[0]], [g.t1, vrange[0]], [g.t1, vrange[1]], [g.t0, vrange[1]],
                             [g.t0, vrange[0]]])
        return None

    def _plane(self, e, where):
        """108 plane as ("plane", PlaneFrame, bound): the frame maps model space (mm) to plane
        coordinates; bound is the closed uv polyline of a bounded plane's curve, or None."""
        f = self.f
        f.need(e, 4, "plane")
        A, B, C, D = f.floats(e, 0, 4)
        ptr = f.ints(e, 4, 1)[0] if len(e.params) > 4 else 0
        n = np.array([A, B, C])
        if not np.linalg.norm(n) > 0:
            raise Unbuildable(e, "plane with a zero normal")
        nn = n / np.linalg.norm(n)
        o = nn * D / np.linalg.norm(n)
        R, T = self.transform(e)
        nw = R @ nn
        nw /= np.linalg.norm(nw)
        e1 = np.cross(nw, [1.0, 0, 0] if abs(nw[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        frame = PlaneFrame((o @ R.T + T) * self.mm, e1, np.cross(nw, e1))
        bound = None
        if ptr != 0 and e.form == 1:
            pts = sample_pieces(self.curve(f.get(ptr, e, 4)), None)
            bound = close(frame.uv((pts @ R.T + T) * self.mm))
        return "plane", frame, bound

    def _offset(self, e, where, depth):
        """140 offset surface S + d n (n the unit normal S_u x S_v of the base): a bicubic
        B-spline interpolating it on a grid refined per span of the base until it is within
        1e-5 of the base's size at the cells' midpoints.  The base's parameters are kept, so its
        trimming curves apply unchanged."""
        f = self.f
        f.need(e, 5, "offset surface")
        d = float(f.floats(e, 3, 1)[0]) * self.mm
        base_e = f.get(e.params[4], e, 4)
        if depth > 8:
            raise Unbuildable(e, "offset surfaces nested too deeply")
        base = self.surface(base_e, depth + 1)
        if base[0] == "plane":
            raise Unbuildable(e, f"offset of a plane (DE {base_e.de}) is not built")
        sb, uvmap, rect = base
        R, T = self.transform(e)
        try:
            surf = offset_surface(sb, d)
        except np.linalg.LinAlgError:
            raise Unbuildable(e, "offset surface interpolation failed") from None
        if e.transform:
            P = surf.control_points @ R.T + T * self.mm
            surf = self._nurbs(3, 3, surf.knots_u, surf.knots_v, P, None, where, e)
        return surf, uvmap, rect


class PlaneFrame:
    """Plane coordinates (u, v) in mm: X = origin + u e1 + v e2."""

    def __init__(self, origin, e1, e2):
        self.origin, self.e1, self.e2 = np.asarray(origin, float), np.asarray(e1, float), np.asarray(e2, float)

    def uv(self, X: np.ndarray) -> np.ndarray:
        Y = np.asarray(X, float) - self.origin
        return np.stack([Y @ self.e1, Y @ self.e2], -1)

    def patch(self, loops, where) -> NurbsSurface:
        """The bilinear patch covering the loops (padded by 1e-3 of its size)."""
        pts = np.concatenate(loops)
        lo, hi = pts.min(0), pts.max(0)
        pad = max(1e-3 * float(np.max(hi - lo)), 1e-9)
        lo, hi = lo - pad, hi + pad
        corners = np.array([[[lo[0], lo[1]], [lo[0], hi[1]]], [[hi[0], lo[1]], [hi[0], hi[1]]]])
        P = self.origin + corners[..., :1] * self.e1 + corners[..., 1:] * self.e2
        return NurbsSurface(1, 1, [lo[0], lo[0], hi[0], hi[0]], [lo[1], lo[1], hi[1], hi[1]], P, None, where=where)


def offset_surface(sb: NurbsSurface, d: float, rel_tol: float = 1e-5) -> NurbsSurface:
    """A bicubic B-spline interpolating S + d n of `sb` on its own parameters (vectorised)."""
    (u0, u1), (v0, v1) = sb.domain
    lo, hi = sb.bounds()
    tol = rel_tol * (float(np.linalg.norm(hi - lo)) + abs(d))
    bu = np.unique(np.clip(sb.knots_u, u0, u1))
    bv = np.unique(np.clip(sb.knots_v, v0, v1))

    def grid(b, m):
        t = np.linspace(0, 1, m + 1)[:-1]
        return np.r_[(b[:-1, None] + (b[1:] - b[:-1])[:, None] * t[None, :]).ravel(), b[-1]]

    def offset(us, vs):
        U, V = np.meshgrid(us, vs, indexing="ij")
        return sb.evaluate(U, V) + d * sb.normals(U, V)

    def interp_knots(t):
        n = len(t)
        inner = np.array([t[j + 1: j + 4].mean() for j in range(n - 4)]) if n > 4 else np.zeros(0)
        return np.r_[np.full(4, t[0]), inner, np.full(4, t[-1])]

    surf = None
    for m in (4, 8, 16, 32):
        us, vs = grid(bu, m), grid(bv, m)
        if len(us) * len(vs) > 400_000:
            break
        X = offset(us, vs)
        ku, kv = interp_knots(us), interp_knots(vs)
        Nu = basis_matrix(ku, 3, len(us), us)[0]
        Nv = basis_matrix(kv, 3, len(vs), vs)[0]
        Q = np.linalg.solve(Nu, X.reshape(len(us), -1)).reshape(len(us), len(vs), 3)
        P = np.linalg.solve(Nv, Q.transpose(1, 0, 2).reshape(len(vs), -1)).reshape(len(vs), len(us), 3)
        surf = NurbsSurface(3, 3, ku, kv, P.transpose(1, 0, 2))
        um, vm = 0.5 * (us[:-1] + us[1:]), 0.5 * (vs[:-1] + vs[1:])
        Um, Vm = np.meshgrid(um, vm, indexing="ij")
        err = np.linalg.norm(surf.evaluate(Um, Vm) - offset(um, vm), axis=-1).max()
        if err <= tol:
            break
    return surf


# ---------------------------------------------------------------------------- scene
