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

from dataclasses import dataclass, field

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


def _side_params(s, side, t):
    (u0, u1), (v0, v1) = s.domain
    if side == "u0":
        return np.full_like(t, u0), v0 + (v1 - v0) * t
    if side == "u1":
        return np.full_like(t, u1), v0 + (v1 - v0) * t
    if side == "v0":
        return u0 + (u1 - u0) * t, np.full_like(t, v0)
    return u0 + (u1 - u0) * t, np.full_like(t, v1)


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


def _inward_tangent(s, side, u, v):
    """Unit tangent across the boundary, pointing into the surface, perpendicular to the boundary."""
    D = s.derivatives(u, v, 1)
    Su, Sv = D[1, 0], D[0, 1]
    along, across = (Sv, Su) if side[0] == "u" else (Su, Sv)
    sign = 1.0 if side[1] == "0" else -1.0
    T = along / np.linalg.norm(along, axis=-1, keepdims=True).clip(1e-300)
    c = across - np.sum(across * T, -1, keepdims=True) * T
    nc = np.linalg.norm(c, axis=-1, keepdims=True)
    scale = np.linalg.norm(across, axis=-1, keepdims=True) + np.linalg.norm(along, axis=-1, keepdims=True)
    degenerate = (nc <= 1e-9 * scale) | (np.linalg.norm(along, axis=-1, keepdims=True) <= 1e-9 * scale)
    return np.where(degenerate, np.nan, sign * c / nc.clip(1e-300))


def line_mask(surfaces, spec: LineSpec, t: np.ndarray, crease_angle: float) -> np.ndarray:
    """Where along spec (running parameter values t) the line is drawn."""
    s = surfaces[spec.surface]
    cos_lim = np.cos(np.radians(crease_angle))
    if spec.kind == "boundary":
        if spec.partner is None:
            return np.ones(len(t), bool)
        u, v = _side_params(s, spec.side, (t - spec.t0) / (spec.t1 - spec.t0))
        ta = _inward_tangent(s, spec.side, u, v)
        sb, side_b, rev = spec.partner
        f = (t - spec.t0) / (spec.t1 - spec.t0)
        ub, vb = _side_params(surfaces[sb], side_b, 1.0 - f if rev else f)
        tb = _inward_tangent(surfaces[sb], side_b, ub, vb)
        bend_cos = -np.sum(ta * tb, -1)  # 1 for a smooth join, -1 for a fin; NaN where degenerate
        return bend_cos < cos_lim  # NaN (a pole on the boundary) is no line
    (u0, u1), (v0, v1) = s.domain
    if spec.fixed == "u":
        eps = 1e-7 * (u1 - u0)
        na = s.normals(np.full_like(t, spec.value - eps), t)
        nb = s.normals(np.full_like(t, spec.value + eps), t)
    else:
        eps = 1e-7 * (v1 - v0)
        na = s.normals(t, np.full_like(t, spec.value - eps))
        nb = s.normals(t, np.full_like(t, spec.value + eps))
    return np.sum(na * nb, -1) < cos_lim


def sample_lines(surfaces, model: BoundaryModel, camera, size, crease_angle: float, seg_px: float = 1.0):
    """Sample every boundary and crease line for a view, split into runs where it is drawn.

    Returns a list of dicts: kind, surface (0-based), uv (n, 2), xyz (n, 3), closed.
    Points are about seg_px apart in the image (at least 9 per line).
    """
    out = []
    for spec in model.specs:
        s = surfaces[spec.surface]
        t = np.linspace(spec.t0, spec.t1, 65)
        u, v = (np.full_like(t, spec.value), t) if spec.fixed == "u" else (t, np.full_like(t, spec.value))
        px = camera.project(s.evaluate(u, v), size)
        L = float(np.nansum(np.linalg.norm(np.diff(px, axis=0), axis=1)))
        n = int(np.clip(np.ceil(L / seg_px) + 1, 9, 20001)) if np.isfinite(L) else 65
        t = np.linspace(spec.t0, spec.t1, n)
        mask = line_mask(surfaces, spec, t, crease_angle)
        if not np.any(mask):
            continue
        u, v = (np.full_like(t, spec.value), t) if spec.fixed == "u" else (t, np.full_like(t, spec.value))
        X = s.evaluate(u, v)
        closed = bool(np.all(mask) and np.linalg.norm(X[0] - X[-1]) <= 1e-9 * (np.ptp(X, axis=0).max() + 1e-300))
        # runs of mask
        m = np.concatenate([[False], mask, [False]]).astype(np.int8)
        starts = np.nonzero(np.diff(m) == 1)[0]
        ends = np.nonzero(np.diff(m) == -1)[0]
        for a, b in zip(starts, ends):
            if b - a < 2:
                continue
            sl = slice(a, b)
            xyz, uv = X[sl], np.stack([u[sl], v[sl]], -1)
            if closed:
                xyz, uv = xyz[:-1], uv[:-1]
            out.append(dict(kind=spec.kind, surface=spec.surface, uv=uv, xyz=xyz, closed=closed))
    return out
