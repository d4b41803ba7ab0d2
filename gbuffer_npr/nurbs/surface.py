"""Rational tensor-product B-spline (NURBS) surfaces, vectorised over parameter arrays.

S(u, v) = sum_ij N_i,p(u) N_j,q(v) w_ij P_ij / sum_ij N_i,p(u) N_j,q(v) w_ij
(CONTRACT section 1; Piegl & Tiller ch. 4).  `control_points[i][j]` is P_ij, i along u.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .basis import basis_ders, basis_matrix, find_span, greville, multiplicities
from .normals import PoleSafeNormals, _last


#: Largest magnitude accepted for coordinates, weights and knots: squared distances stay finite in
#: float32 on the GPU (1e30 < 3.4e38) and products of derivatives finite in float64.
MAX_MAGNITUDE = 1e15
#: Smallest weight accepted (weights are scale-free, so this bounds the weight ratio at 1e30).
MIN_WEIGHT = 1e-15


def _fail(where: str, msg: str):
    raise InputError(f"{where}: {msg}" if where else msg)


def _check_knots(knots, degree: int, n_ctrl: int, name: str, where: str) -> np.ndarray:
    try:
        k = np.asarray(knots, dtype=np.float64)
    except (TypeError, ValueError):
        _fail(where, f"{name} must be a list of numbers")
    if k.ndim != 1:
        _fail(where, f"{name} must be a flat list of numbers, got shape {k.shape}")
    want = n_ctrl + degree + 1
    if k.shape[0] != want:
        _fail(where, f"{name} has {k.shape[0]} knots, want {want} (control points {n_ctrl} + degree {degree} + 1)")
    if not np.all(np.isfinite(k)):
        _fail(where, f"{name} contains NaN or infinite values")
    if np.abs(k).max() > MAX_MAGNITUDE:
        _fail(where, f"{name} has a knot of magnitude {np.abs(k).max():.3g}, above the supported {MAX_MAGNITUDE:.0e}")
    if np.any(np.diff(k) < 0):
        i = int(np.nonzero(np.diff(k) < 0)[0][0])
        _fail(where, f"{name} is not non-decreasing (knot {i + 1} = {k[i + 1]!r} < knot {i} = {k[i]!r})")
    lo, hi = k[degree], k[n_ctrl]
    if not hi > lo:
        _fail(where, f"{name} has an empty domain [{lo!r}, {hi!r}]")
    vals, counts = np.unique(k, return_counts=True)
    if np.any(counts > degree + 1):
        v = vals[np.argmax(counts)]
        _fail(where, f"{name}: knot {v!r} has multiplicity {counts.max()}, more than degree + 1 = {degree + 1}")
    inner = (vals > lo) & (vals < hi)
    if np.any(counts[inner] > degree):
        v = vals[inner][np.argmax(counts[inner])]
        _fail(where, f"{name}: interior knot {v!r} has multiplicity above the degree {degree} (the surface would break apart)")
    return k


@dataclass(frozen=True, eq=False)
class NurbsCurve:
    """A rational B-spline curve (used for surface boundaries and isolines)."""

    degree: int
    knots: np.ndarray
    control_points: np.ndarray  # (n, 3)
    weights: np.ndarray  # (n,)

    def evaluate(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        shape = t.shape
        n = self.control_points.shape[0]
        B = basis_matrix(self.knots, self.degree, n, t.ravel())[0]
        Pw = np.concatenate([self.control_points * self.weights[:, None], self.weights[:, None]], axis=1)
        H = B @ Pw
        return (H[:, :3] / H[:, 3:]).reshape(*shape, 3)

    @property
    def domain(self) -> tuple[float, float]:
        return float(self.knots[self.degree]), float(self.knots[self.control_points.shape[0]])


class NurbsSurface(PoleSafeNormals):
    """A rational tensor-product B-spline surface of any degree and knot domain.

    Parameters
    ----------
    degree_u, degree_v : int
        Degrees (>= 1).
    knots_u, knots_v : array_like
        Knot vectors, ``len(knots_u) == n_u + degree_u + 1``; clamped or not, any range.
    control_points : array_like, shape (n_u, n_v, 3)
        P_ij, the first index along u.
    weights : array_like, shape (n_u, n_v), optional
        Positive weights (default all 1).
    where : str, optional
        Prefix for error messages (file, part, surface).

    Examples
    --------
    >>> s = NurbsSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], [[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 0]]])
    >>> s.evaluate(np.array([0.5]), np.array([0.5]))
    array([[0.5, 0.5, 0. ]])
    """

    def __init__(self, degree_u, degree_v, knots_u, knots_v, control_points, weights=None, where: str = ""):
        self.where = where
        for name, d in (("degree_u", degree_u), ("degree_v", degree_v)):
            if isinstance(d, bool) or not isinstance(d, (int, np.integer)):
                if not (isinstance(d, float) and d.is_integer()):
                    _fail(where, f"{name} must be an integer, got {d!r}")
            if int(d) < 1:
                _fail(where, f"{name} must be >= 1, got {d!r}")
            if int(d) > 32:
                _fail(where, f"{name} = {d!r} is above the supported maximum 32")
        p, q = int(degree_u), int(degree_v)
        try:
            P = np.asarray(control_points, dtype=np.float64)
        except (TypeError, ValueError):
            _fail(where, "control_points must be an n_u x n_v grid of [x, y, z] points (ragged or non-numeric)")
        if P.ndim != 3 or P.shape[2] != 3:
            _fail(where, f"control_points must have shape (n_u, n_v, 3), got {P.shape}")
        nu, nv = P.shape[:2]
        if nu < p + 1 or nv < q + 1:
            _fail(where, f"control_points grid {nu} x {nv} is too small for degrees ({p}, {q}): need at least {p + 1} x {q + 1}")
        if not np.all(np.isfinite(P)):
            _fail(where, "control_points contain NaN or infinite values")
        if np.abs(P).max() > MAX_MAGNITUDE:
            i, j, c = np.unravel_index(int(np.argmax(np.abs(P))), P.shape)
            _fail(where, f"control point [{i}][{j}] has a coordinate {P[i, j, c]:.3g}, beyond the supported "
                         f"+-{MAX_MAGNITUDE:.0e} (rescale the model)")
        if weights is None:
            W = np.ones((nu, nv))
        else:
            try:
                W = np.asarray(weights, dtype=np.float64)
            except (TypeError, ValueError):
                _fail(where, "weights must be an n_u x n_v grid of numbers (ragged or non-numeric)")
            if W.shape != (nu, nv):
                _fail(where, f"weights must have shape ({nu}, {nv}) like control_points, got {W.shape}")
            if not np.all(np.isfinite(W)):
                _fail(where, "weights contain NaN or infinite values")
            if np.any(W <= 0):
                i, j = np.argwhere(W <= 0)[0]
                _fail(where, f"weights must be > 0, weight [{i}][{j}] is {W[i, j]!r}")
            if W.max() > MAX_MAGNITUDE or W.min() < MIN_WEIGHT:
                i, j = np.argwhere((W > MAX_MAGNITUDE) | (W < MIN_WEIGHT))[0]
                _fail(where, f"weight [{i}][{j}] = {W[i, j]:.3g} is outside the supported range "
                             f"[{MIN_WEIGHT:.0e}, {MAX_MAGNITUDE:.0e}]")
        self.degree_u, self.degree_v = p, q
        self.knots_u = _check_knots(knots_u, p, nu, "knots_u", where)
        self.knots_v = _check_knots(knots_v, q, nv, "knots_v", where)
        self.control_points = P
        self.weights = W
        self.Pw = np.concatenate([P * W[..., None], W[..., None]], axis=2)  # homogeneous (nu, nv, 4)
        #: the trimmed domain: closed (n, 2) float64 uv polylines, outer loops counter-clockwise
        #: and holes clockwise (gbuffer_npr.trim); None: the whole domain
        self.trim_loops: list | None = None
        #: the face's own colour (r, g, b) in [0, 1] where the file gives one (a STEP styled item),
        #: over its part's material colour; None: the part's
        self.color: tuple | None = None
        self._init_caches()

    def _init_caches(self) -> None:
        """The derived data computed on first use: the power-basis control net (`_Pw_cf`), the
        normals' boundary facts and hull bound (`PoleSafeNormals`), the tessellation's
        second-derivative samples (`tessellate._density_samples`) and whether the surface closes
        on itself (`trim.closed_directions`)."""
        self._pw_cf_cache = None
        self._density_cache = None
        self._closed_cache = None
        self._hull_bound_cache = None
        self._deg_cache = None
        self._near_collapsed = self._limit_rows = None

    # ------------------------------------------------------------------ basic facts
    @property
    def shape(self) -> tuple[int, int]:
        return self.control_points.shape[:2]

    @property
    def domain(self) -> tuple[tuple[float, float], tuple[float, float]]:
        nu, nv = self.shape
        return ((float(self.knots_u[self.degree_u]), float(self.knots_u[nu])),
                (float(self.knots_v[self.degree_v]), float(self.knots_v[nv])))

    @property
    def is_rational(self) -> bool:
        return bool(np.ptp(self.weights) > 0)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned box of the control points (contains the surface: convex hull property)."""
        P = self.control_points.reshape(-1, 3)
        return P.min(axis=0), P.max(axis=0)

    def greville_u(self) -> np.ndarray:
        return greville(self.knots_u, self.degree_u, self.shape[0])

    def greville_v(self) -> np.ndarray:
        return greville(self.knots_v, self.degree_v, self.shape[1])

    def interior_knots(self, direction: str) -> tuple[np.ndarray, np.ndarray]:
        """Distinct interior knots of 'u' or 'v' and their multiplicities."""
        (u0, u1), (v0, v1) = self.domain
        if direction == "u":
            return multiplicities(self.knots_u, u0, u1)
        return multiplicities(self.knots_v, v0, v1)

    def c0_isolines(self, direction: str) -> np.ndarray:
        """Interior knots of multiplicity >= degree (where the surface may be only C0)."""
        vals, counts = self.interior_knots(direction)
        deg = self.degree_u if direction == "u" else self.degree_v
        return vals[counts >= deg]

    # ------------------------------------------------------------------ evaluation
    # Internally arrays are component-first, (3 or 4, ...): contiguous per component, so
    # products, crosses and norms stream through memory.
    def _homog_scattered(self, u, v, order):
        """Homogeneous derivatives A^(k,l), k + l <= order, at scattered points: dict -> (4, N)."""
        p, q = self.degree_u, self.degree_v
        nu, nv = self.shape
        su = find_span(self.knots_u, p, nu, u)
        sv = find_span(self.knots_v, q, nv, v)
        Du = basis_ders(self.knots_u, p, su, u, order)  # (k, a, N)
        Dv = basis_ders(self.knots_v, q, sv, v, order)
        iu = su[:, None] - p + np.arange(p + 1)[None, :]
        iv = sv[:, None] - q + np.arange(q + 1)[None, :]
        G = self._Pw_cf[:, iu[:, :, None], iv[:, None, :]]  # (4, N, p+1, q+1)
        out = {}
        for k in range(order + 1):
            T = np.einsum("an,cnab->cnb", Du[k], G)
            for l in range(order + 1 - k):
                out[k, l] = np.einsum("bn,cnb->cn", Dv[l], T)
        return out

    def _homog_grid(self, us, vs, order, Bu=None, Bv=None):
        """Homogeneous derivatives on the tensor grid us x vs: dict -> (4, len(us), len(vs)).

        The package's one grid evaluation of the control net: `derivatives_grid`, the pole-safe
        normals, the tessellation and Srf-Node's silhouette function and Bezier patches
        (`silhouettes.srfnode`) all take it.  A parameter on a knot is in the span to its right,
        one at the domain's end in the last span (`find_span`).
        Bu, Bv: precomputed `basis_matrix` results (callers batching many surfaces)."""
        nu, nv = self.shape
        if Bu is None:
            Bu = basis_matrix(self.knots_u, self.degree_u, nu, us, order)
        if Bv is None:
            Bv = basis_matrix(self.knots_v, self.degree_v, nv, vs, order)
        out = {}
        Nu, Nv = Bu.shape[1], Bv.shape[1]
        P2 = self.Pw.reshape(nu, nv * 4)  # two plain 2-D products per derivative (BLAS-friendly)
        for k in range(order + 1):
            T = (Bu[k] @ P2).reshape(Nu, nv, 4).transpose(2, 0, 1).reshape(4 * Nu, nv)
            for l in range(order + 1 - k):
                out[k, l] = (T @ Bv[l].T).reshape(4, Nu, Nv)
        return out

    @property
    def _Pw_cf(self):
        cf = self._pw_cf_cache
        if cf is None:
            cf = np.ascontiguousarray(np.moveaxis(self.Pw, -1, 0))
            self._pw_cf_cache = cf
        return cf

    @staticmethod
    def _rational(A, order):
        """Rational derivatives from homogeneous ones (P&T A4.4), up to second order."""
        w = {key: val[3] for key, val in A.items()}
        a = {key: val[:3] for key, val in A.items()}
        inv = 1.0 / w[0, 0]
        S = {(0, 0): a[0, 0] * inv}
        if order >= 1:
            S[1, 0] = (a[1, 0] - w[1, 0] * S[0, 0]) * inv
            S[0, 1] = (a[0, 1] - w[0, 1] * S[0, 0]) * inv
        if order >= 2:
            S[2, 0] = (a[2, 0] - 2 * w[1, 0] * S[1, 0] - w[2, 0] * S[0, 0]) * inv
            S[1, 1] = (a[1, 1] - w[1, 0] * S[0, 1] - w[0, 1] * S[1, 0] - w[1, 1] * S[0, 0]) * inv
            S[0, 2] = (a[0, 2] - 2 * w[0, 1] * S[0, 1] - w[0, 2] * S[0, 0]) * inv
        return S

    def _prep(self, u, v):
        u = np.asarray(u, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        if u.shape != v.shape:
            u, v = np.broadcast_arrays(u, v)
        return u.shape, u.ravel(), v.ravel()

    def derivatives(self, u, v, order: int = 1) -> dict:
        """Rational partial derivatives S^(k,l) for k + l <= order (order 0, 1 or 2).

        Returns a dict mapping (k, l) to arrays of shape (..., 3) like u.
        """
        if order not in (0, 1, 2):
            raise InputError(f"derivative order must be 0, 1 or 2, got {order!r}")
        shape, uf, vf = self._prep(u, v)
        S = self._rational(self._homog_scattered(uf, vf, order), order)
        return {k: _last(val).reshape(*shape, 3) for k, val in S.items()}

    def evaluate(self, u, v) -> np.ndarray:
        """Surface points, shape (..., 3) like u and v, float64."""
        return self.derivatives(u, v, 0)[0, 0]

    def derivatives_grid(self, us, vs, order: int = 1) -> dict:
        """Rational derivatives on the grid us x vs: arrays of shape (len(us), len(vs), 3)."""
        us = np.asarray(us, dtype=np.float64).ravel()
        vs = np.asarray(vs, dtype=np.float64).ravel()
        S = self._rational(self._homog_grid(us, vs, order), order)
        return {k: _last(val) for k, val in S.items()}

    # ------------------------------------------------------------------ normals
    def insert_knot(self, direction: str, value: float, times: int = 1) -> "NurbsSurface":
        """Boehm knot insertion (P&T A5.3), vectorised over the control net; the surface does not move."""
        s = self
        for _ in range(times):
            s = s._insert_once(direction, float(value))
        return s

    def _insert_once(self, direction, x):
        p = self.degree_u if direction == "u" else self.degree_v
        U = self.knots_u if direction == "u" else self.knots_v
        Pw = self.Pw if direction == "u" else self.Pw.transpose(1, 0, 2)
        n = Pw.shape[0]
        k = int(find_span(U, p, n, np.array([x]))[0])
        i = np.arange(n + 1)
        with np.errstate(divide="ignore", invalid="ignore"):
            denom = U[np.minimum(i + p, len(U) - 1)] - U[np.minimum(i, len(U) - 1)]
            alpha = np.where(denom > 0, (x - U[np.minimum(i, len(U) - 1)]) / denom, 0.0)
        alpha = np.where(i <= k - p, 1.0, np.where(i >= k + 1, 0.0, alpha))
        Pprev = np.concatenate([Pw[:1], Pw], axis=0)  # P_{i-1}
        Pcur = np.concatenate([Pw, Pw[-1:]], axis=0)  # P_i
        Q = alpha[:, None, None] * Pcur + (1 - alpha[:, None, None]) * Pprev
        Unew = np.insert(U, k + 1, x)
        if direction == "v":
            Q = Q.transpose(1, 0, 2)
        return self._from_homogeneous(Q, Unew if direction == "u" else self.knots_u,
                                      Unew if direction == "v" else self.knots_v)

    def _from_homogeneous(self, Q, ku, kv):
        s = object.__new__(NurbsSurface)
        s.where = self.where
        s.degree_u, s.degree_v = self.degree_u, self.degree_v
        s.knots_u, s.knots_v = np.asarray(ku, float), np.asarray(kv, float)
        s.Pw = Q
        s.weights = Q[..., 3].copy()
        s.control_points = Q[..., :3] / Q[..., 3:4]
        s.trim_loops = None
        s.color = getattr(self, "color", None)
        s._init_caches()
        return s

    def refine(self, new_u=(), new_v=(), max_bytes: int | None = None) -> "NurbsSurface":
        """Knot refinement: insert every value of new_u and new_v (repeats insert repeatedly).

        The refined control net's size is checked against the memory budget before any insertion
        (`limits.check_control_net`; ResourceError with the estimate)."""
        from ..limits import check_control_net

        new_u = np.sort(np.asarray(new_u, float).ravel())
        new_v = np.sort(np.asarray(new_v, float).ravel())
        for name, vals, U in (("u", new_u, self.knots_u), ("v", new_v, self.knots_v)):
            if len(vals) and not (np.all(np.isfinite(vals)) and vals[0] >= U[0] and vals[-1] <= U[-1]):
                _fail(self.where, f"refine: {name} knots must be finite and within [{U[0]!r}, {U[-1]!r}]")
        nu, nv = self.shape
        check_control_net(nu + len(new_u), nv + len(new_v), self.where, max_bytes)
        s = self
        for x in new_u:
            s = s._insert_once("u", float(x))
        for x in new_v:
            s = s._insert_once("v", float(x))
        return s

    def refine_uniform(self, per_span_u: int, per_span_v: int, max_bytes: int | None = None) -> "NurbsSurface":
        """Split every non-empty knot span into per_span equal parts by knot insertion.

        The refined net's size is checked against the memory budget before the new knots are
        even listed (`limits.check_control_net`)."""
        from ..limits import check_control_net

        for name, k in (("per_span_u", per_span_u), ("per_span_v", per_span_v)):
            if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
                _fail(self.where, f"refine_uniform: {name} must be an integer >= 1, got {k!r}")
        nu, nv = self.shape
        spans_u = len(np.unique(self.knots_u[self.degree_u : nu + 1])) - 1
        spans_v = len(np.unique(self.knots_v[self.degree_v : nv + 1])) - 1
        check_control_net(nu + spans_u * (int(per_span_u) - 1), nv + spans_v * (int(per_span_v) - 1),
                          self.where, max_bytes)

        def extra(U, p, n, k):
            ks = np.unique(U[p : n + 1])
            a, b = ks[:-1], ks[1:]
            f = np.arange(1, k)[None, :] / k
            return (a[:, None] + (b - a)[:, None] * f).ravel()
        return self.refine(extra(self.knots_u, self.degree_u, nu, per_span_u),
                           extra(self.knots_v, self.degree_v, nv, per_span_v), max_bytes)

    # ------------------------------------------------------------------ boundaries
    def boundary_curves(self) -> dict:
        """The four boundary curves, keyed 'u0', 'u1' (u fixed; curves in v) and 'v0', 'v1'.

        Exact for clamped knot vectors; evaluated by interpolation otherwise is not needed:
        unclamped directions are first clamped by knot insertion.
        """
        s = self.clamped()
        P, W = s.control_points, s.weights
        return {
            "u0": NurbsCurve(s.degree_v, s.knots_v, P[0], W[0]),
            "u1": NurbsCurve(s.degree_v, s.knots_v, P[-1], W[-1]),
            "v0": NurbsCurve(s.degree_u, s.knots_u, P[:, 0], W[:, 0]),
            "v1": NurbsCurve(s.degree_u, s.knots_u, P[:, -1], W[:, -1]),
        }

    def clamped(self) -> "NurbsSurface":
        """The same surface with clamped knot vectors (end knots of multiplicity degree + 1)."""
        s = self
        for d in ("u", "v"):
            p = s.degree_u if d == "u" else s.degree_v
            U = s.knots_u if d == "u" else s.knots_v
            n = s.shape[0] if d == "u" else s.shape[1]
            lo, hi = U[p], U[n]
            m_lo = int(np.sum(U == lo))
            m_hi = int(np.sum(U == hi))
            if m_lo < p + 1:
                s = s.insert_knot(d, lo, p + 1 - m_lo)
            if m_hi < p + 1:
                s = s.insert_knot(d, hi, p + 1 - m_hi)
            # drop the now-unused outer knots and control points
            U = s.knots_u if d == "u" else s.knots_v
            n = s.shape[0] if d == "u" else s.shape[1]
            first = int(np.nonzero(U == lo)[0][0])
            last = int(np.nonzero(U == hi)[0][-1])
            Q = s.Pw if d == "u" else s.Pw.transpose(1, 0, 2)
            Q = Q[first : last - p]
            Unew = U[first : last + 1]
            if d == "v":
                Q = Q.transpose(1, 0, 2)
            s = s._from_homogeneous(Q, Unew if d == "u" else s.knots_u, Unew if d == "v" else s.knots_v)
        return s

    def __repr__(self) -> str:
        nu, nv = self.shape
        return f"NurbsSurface(degree=({self.degree_u}, {self.degree_v}), control net {nu} x {nv}{', rational' if self.is_rational else ''})"


