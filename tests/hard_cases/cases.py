"""The hard cases: each a function returning its measured error and its bound.

`tests/test_hard_cases.py` asserts error <= bound for every case; `benchmarks/stability.py`
prints them all as a markdown table.  Truth is always independent of the code under test:
closed-form geometry (sphere, torus, planes), symmetry, or finite differences of positions.
"""
from __future__ import annotations

import os
import warnings
from dataclasses import dataclass

import numpy as np

from gbuffer_npr import NurbsSurface, tessellate
from gbuffer_npr.loaders import default_scene_path, load_scene

from .scenes import angle, plane, scene_of, sphere, sphere_error, torus, torus_error

EPS = np.finfo(np.float64).eps
HERE = os.path.dirname(__file__)
TEASPOON = os.path.join(HERE, "data", "newell_teaspoon_schneider1990.txt")


@dataclass
class Result:
    """One measured quantity of a hard case against its bound (passes when error <= bound)."""

    case: str
    quantity: str
    error: float
    bound: float
    unit: str = ""

    @property
    def ok(self) -> bool:
        return bool(np.isfinite(self.error) and self.error <= self.bound)


CASES: list = []  # (name, group, needs_gl, function)


def case(name: str, group: str, needs_gl: bool = False):
    def deco(fn):
        CASES.append((name, group, needs_gl, fn))
        return fn
    return deco


def _grid(s: NurbsSurface, n: int = 65):
    (u0, u1), (v0, v1) = s.domain
    return np.meshgrid(np.linspace(u0, u1, n), np.linspace(v0, v1, n), indexing="ij")


def _fd_normal(s: NurbsSurface, u, v, h):
    """Normal from central differences of positions only (an oracle independent of derivatives)."""
    pu = s.evaluate(u + h, v) - s.evaluate(u - h, v)
    pv = s.evaluate(u, v + h) - s.evaluate(u, v - h)
    n = np.cross(pu, pv)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


# ============================================================================ geometry only
@case("sphere and torus, scale 1e-4..1e4, offset 0 or 1e6", "geometry")
def analytic_scales(ctx=None):
    """Points and normals of the exact sphere and torus against closed form; the bound follows
    float64 rounding of the coordinates: k * eps * (|offset| + size) / size."""
    worst = {"point": 0.0, "normal": 0.0, "ratio_p": 0.0, "ratio_n": 0.0}
    for scale in (1e-4, 1e-2, 1.0, 1e2, 1e4):
        for off in (0.0, 1e6):
            c = np.array([off, -0.5 * off, 0.25 * off])
            for kind in ("sphere", "torus"):
                if kind == "sphere":
                    s = sphere(c, scale)
                    uu, vv = _grid(s)
                    ep, en = sphere_error(s.evaluate(uu, vv), s.normals(uu, vv), c, scale)
                else:
                    s = torus(c, 1.5 * scale, 0.5 * scale)
                    uu, vv = _grid(s)
                    ep, en = torus_error(s.evaluate(uu, vv), s.normals(uu, vv), c, 1.5 * scale, 0.5 * scale)
                rel = EPS * (np.linalg.norm(c) + 2 * scale) / (0.5 * scale if kind == "torus" else scale)
                worst["point"] = max(worst["point"], ep)
                worst["normal"] = max(worst["normal"], en)
                worst["ratio_p"] = max(worst["ratio_p"], ep / rel)
                worst["ratio_n"] = max(worst["ratio_n"], en / rel)
    name = "sphere and torus, scale 1e-4..1e4, offset 0 or 1e6"
    return [Result(name, "point error / (eps (|c| + r) / r)", worst["ratio_p"], 16.0, "x"),
            Result(name, "normal angle / (eps (|c| + r) / r)", worst["ratio_n"], 64.0, "x"),
            Result(name, "worst normal angle (r = 1e-4 at 1e6)", worst["normal"], 1e-4, "rad")]


def _weighted_sphere(lo=1e-3, hi=1e3):
    """The exact sphere with weights w_ij * a^i * b^j spanning [lo, hi]: a rational Bezier with
    w_k -> w_k c^k is the same curve re-parametrised (a Moebius map), segment by segment."""
    s = sphere()
    nu, nv = s.shape
    a = (hi / lo) ** (0.5 / (nu - 1))
    b = (hi / lo) ** (0.5 / (nv - 1))
    W = s.weights * a ** np.arange(nu)[:, None] * b ** np.arange(nv)[None, :]
    W *= lo / W.min()
    return NurbsSurface(2, 2, s.knots_u, s.knots_v, s.control_points, W, where="weighted sphere"), W


@case("weights from 1e-3 to 1e3", "geometry")
def extreme_weights(ctx=None):
    s, W = _weighted_sphere()
    uu, vv = _grid(s, 129)
    ep, en = sphere_error(s.evaluate(uu, vv), s.normals(uu, vv))
    mesh = tessellate(scene_of({"ball": [s]}), tol_world=1e-3, cull=False)
    tri = mesh.positions[mesh.triangles]
    # chordal error: distance of triangle centroids and edge midpoints from the sphere
    probes = np.concatenate([tri.mean(1), 0.5 * (tri[:, 0] + tri[:, 1]), 0.5 * (tri[:, 1] + tri[:, 2])])
    chord = float(np.max(1 - np.linalg.norm(probes, axis=-1)))
    name = f"weights from {W.min():.0e} to {W.max():.0e}"
    return [Result(name, "point error (relative)", ep, 1e-13),
            Result(name, "normal angle", en, 1e-11, "rad"),
            Result(name, "tessellation chordal error / tol (tol_world 1e-3)", chord / 1e-3, 1.0, "x")]


@case("interior knots of full multiplicity", "geometry")
def full_multiplicity(ctx=None):
    """A bicubic sheet folded at 90 degrees: interior u knot of multiplicity 3 = degree.  At the
    knot the surface is continuous, the normals on either side are the two planes' normals, and
    the knot is reported as a C0 isoline."""
    # control net: x from 0 to 1 in the floor z = 0, then up the wall x = 1 (fold at u = 0.5)
    xs = np.array([0, 1 / 3, 2 / 3, 1, 1, 1, 1])
    zs = np.array([0, 0, 0, 0, 1 / 3, 2 / 3, 1])
    ys = np.linspace(0, 1, 4)
    P = np.stack(np.broadcast_arrays(xs[:, None], ys[None, :], zs[:, None]), -1).astype(float)
    ku = [0, 0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1, 1]
    kv = [0, 0, 0, 0, 1, 1, 1, 1]
    s = NurbsSurface(3, 3, ku, kv, P, where="folded sheet")
    v = np.linspace(0, 1, 33)
    h = 1e-12
    left = s.normals(np.full_like(v, 0.5 - h), v)
    right = s.normals(np.full_like(v, 0.5 + h), v)
    at = s.normals(np.full_like(v, 0.5), v)
    gap = np.abs(s.evaluate(np.full_like(v, 0.5 - h), v) - s.evaluate(np.full_like(v, 0.5 + h), v)).max()
    speed = np.linalg.norm(s.derivatives(np.full_like(v, 0.25), v, 1)[1, 0], axis=-1).max()  # |S_u| = 2 everywhere
    gap_bound = 2 * h * speed * (1 + 1e-3) + 8 * EPS
    floor_n = np.array([0, 0, 1.0])
    wall_n = np.array([-1.0, 0, 0])
    e_side = max(angle(np.abs(left), np.abs(floor_n)).max(), angle(np.abs(right), np.abs(wall_n)).max())
    # at the knot itself: one of the two sides' normals, finite and unit
    e_at = np.minimum(angle(np.abs(at), np.abs(floor_n)), angle(np.abs(at), np.abs(wall_n))).max()
    found = s.c0_isolines("u")
    e_iso = 0.0 if (len(found) == 1 and found[0] == 0.5) else 1.0
    name = "interior knots of full multiplicity"
    return [Result(name, "gap across the knot, +-1e-12 in u (world)", gap, gap_bound),
            Result(name, "normal either side vs planes", float(e_side), 1e-9, "rad"),
            Result(name, "normal at the knot vs one side", float(e_at), 1e-9, "rad"),
            Result(name, "C0 isoline found at u = 0.5 (0 = yes)", e_iso, 0.0)]


@case("knots off [0, 1] with spans of 1e-9", "geometry")
def tiny_spans(ctx=None):
    """The sphere with knots mapped u -> 3 + 4e-9 u (spans of 1e-9 far from 0): still the sphere,
    and view-independent tessellation gives the same vertex count as on [0, 1]."""
    s = sphere()
    a, k = 3.0, 4e-9
    t = NurbsSurface(2, 2, a + k * s.knots_u, a + k * s.knots_v, s.control_points, s.weights, where="tiny spans")
    uu, vv = _grid(t, 129)
    ep, en = sphere_error(t.evaluate(uu, vv), t.normals(uu, vv))
    # the same parameter through both: rounding of a + k u is eps * a, i.e. eps * a / k relative
    u01, v01 = (uu - a) / k, (vv - a) / k
    diff = np.abs(t.evaluate(uu, vv) - s.evaluate(u01, v01)).max()
    bound_diff = 64 * EPS * a / k
    m1 = tessellate(scene_of({"b": [s]}), tol_world=1e-3, cull=False)
    m2 = tessellate(scene_of({"b": [t]}), tol_world=1e-3, cull=False)
    name = "knots on [3, 3 + 4e-9] (spans 1e-9)"
    return [Result(name, "point error (relative)", ep, 1e-13),
            Result(name, "normal angle", en, 1e-9, "rad"),
            Result(name, "vs [0, 1] knots at the same parameter", diff, bound_diff),
            Result(name, "tessellation vertex count ratio - 1", abs(len(m2.positions) / len(m1.positions) - 1), 0.0)]


@case("all control points coincide", "geometry")
def coincident_points(ctx=None, tmp_dir=None):
    """A .bpt with a real patch and a patch collapsed to one point (also one collapsed to 1e-9 at
    an offset of 1e6, below float64 resolution): skipped with a warning naming each surface."""
    import tempfile

    from gbuffer_npr.loaders.common import DegenerateSurfaceWarning

    from .scenes import bpt_text

    good = sphere().control_points[:3, :3]  # any non-degenerate 3 x 3 net
    point = np.full((4, 4, 3), 0.25)
    tiny = 1e6 + 1e-9 * np.random.default_rng(0).random((4, 4, 3))
    d = tmp_dir or tempfile.mkdtemp()
    path = os.path.join(str(d), "collapsed.bpt")
    with open(path, "w") as f:
        f.write(bpt_text([good, point, tiny]))
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        sc = load_scene(path)
    msgs = [str(x.message) for x in w if issubclass(x.category, DegenerateSurfaceWarning)]
    named = sum(any(f"surface {k}" in m and path in m for m in msgs) for k in (2, 3))
    name = "all control points coincide"
    return [Result(name, "surfaces kept - 1", abs(len(sc.surfaces) - 1), 0.0),
            Result(name, "collapsed surfaces not named in a warning", 2 - named, 0.0)]


@case("teapot lid knob (nearly collapsed top row)", "geometry")
def teapot_lid(ctx=None):
    """Newell's lid knob patches 21-24: their top row is offset by ~1.4e-4 instead of one point.
    The normal along it must point up the axis (the lid is a surface of revolution), never flip."""
    sc = load_scene(default_scene_path())
    v = np.linspace(0, 1, 201)
    e_axis, flips, bad = 0.0, 0, 0
    for k in (21, 22, 23, 24):
        s = sc.surfaces[k - 1]
        for u0 in (0.0, 1e-9, 1e-6, 1e-4):
            N = s.normals(np.full_like(v, u0), v)
            bad += int(np.sum(~np.isfinite(N).all(-1)))
            up = N[:, 2]
            flips += int(np.sum(up <= 0))
            if u0 == 0.0:
                e_axis = max(e_axis, float(angle(N, np.array([0, 0, 1.0])).max()))
    name = "teapot lid knob, patches 21-24"
    return [Result(name, "normal at the top vs +z", e_axis, 2e-3, "rad"),
            Result(name, "normals pointing down (flips)", flips, 0),
            Result(name, "non-finite normals", bad, 0)]


@case("teaspoon patches 12-15 (zero S_u x S_v)", "geometry")
def teaspoon(ctx=None):
    """Teaspoon patches 12-15 have points where S_u x S_v = 0 and nearly collapsed rows.
    On a 201 x 201 grid (boundaries at 1e-6): normals finite and unit; where the data's own
    normal S_u x S_v does not flip against the normal 5% of the domain further inside, the normal
    is the exact one (oracle: central differences of positions, independent of the derivative
    code); where it flips (a row spread by ~7e-4 instead of collapsed, as on the teapot lid), the
    normal keeps the inner side."""
    sc = load_scene(TEASPOON)
    t = np.clip(np.linspace(0, 1, 201), 1e-6, 1 - 1e-6)
    uu, vv = np.meshgrid(t, t, indexing="ij")
    bad, unit, dev, wrong_side, n_flip = 0, 0.0, 0.0, 0, 0
    for k in (12, 13, 14, 15):
        s = sc.surfaces[k - 1]
        N = s.normals(uu, vv)
        bad += int(np.sum(~np.isfinite(N).all(-1)))
        unit = max(unit, float(np.abs(np.linalg.norm(N, axis=-1) - 1).max()))
        exact = _fd_normal(s, uu, vv, 1e-7)
        # the normal 5% of the domain toward the centre (the side a smooth surface keeps)
        inner = _fd_normal(s, uu + 0.05 * np.sign(0.5 - uu), vv + 0.05 * np.sign(0.5 - vv), 1e-7)
        flips = np.sum(exact * inner, axis=-1) < 0
        ok = np.isfinite(exact).all(-1)
        n_flip += int(np.sum(flips & ok))
        dev = max(dev, float(np.max(np.where(ok & ~flips, angle(N, exact), 0.0))))
        wrong_side += int(np.sum(ok & flips & (np.sum(N * inner, axis=-1) <= 0)))
    name = f"teaspoon patches 12-15 ({n_flip} grid points where the data's normal flips)"
    return [Result(name, "non-finite normals", bad, 0),
            Result(name, "| |n| - 1 |", unit, 1e-12),
            Result(name, "normal vs exact where the data does not flip", dev, 1e-5, "rad"),
            Result(name, "flipped normals not turned to the inner side", wrong_side, 0)]
