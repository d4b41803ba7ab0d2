"""Geometric lines: Srf-Node silhouettes against closed-form truth, boundaries, creases, junctions,
visibility, JSON and SVG output."""
import os
import xml.etree.ElementTree as ET
from dataclasses import replace

import analytic
import numpy as np
import pytest
from scipy.spatial import cKDTree

from gbuffer_npr import Camera, NurbsSurface, load_default_scene, load_scene
from gbuffer_npr.compare import sample_visible
from gbuffer_npr.gbuffer import render_gbuffer
from gbuffer_npr.scene import Part, Scene, Style
from gbuffer_npr.silhouettes import LineModel, geometric_lines, lines_to_json, lines_to_svg
from gbuffer_npr.silhouettes.boundaries import build_boundaries, line_mask
from gbuffer_npr.silhouettes.srfnode import ZERO_COS, SrfNode, bernstein

from datapaths import CASES
SIZE = (384, 384)
R_MAJOR, R_MINOR = 1.5, 0.5


def _cam(eye, target=(0, 0, 0), up=(0, 0, 1), **kw):
    return Camera(eye=eye, target=target, up=up, **kw)


SPHERE_CAMS = {
    "case": None,
    "pole": _cam((0.0, 0.0, 4.0), up=(0, 1, 0)),
    "near_pole": _cam((0.02, 0.01, 5.0), up=(0, 1, 0)),
    "close": _cam((1.2, -1.5, 0.6), fov_y_deg=80),
    "ortho": _cam((3, 2, -1), projection="orthographic", ortho_height=2.6),
}
TORUS_CAMS = {
    "case": None,
    "edge_on": _cam((7.0, 0.5, 0.3)),
    "above": _cam((0.3, -0.4, 9.0), up=(0, 1, 0)),
    "oblique": _cam((3.0, 4.0, 1.2)),
    "ortho": _cam((-2, 3, 1.5), projection="orthographic", ortho_height=4.5),
}


def _truth_sphere(cam):
    return [analytic.sphere_silhouette((0, 0, 0), 1.0, cam, SIZE, max_gap=0.05)]


def _truth_torus(cam):
    return [b for b in analytic.torus_silhouette(R_MAJOR, R_MINOR, cam, SIZE, max_gap=0.05) if len(b)]


def _occluders(name):
    if name == "sphere":
        return [lambda o, d: analytic.ray_sphere(o, d, (0, 0, 0), 1.0)]
    return [lambda o, d: analytic.ray_torus(o, d, R_MAJOR, R_MINOR)]


def _silhouettes(curves):
    return [c for c in curves if c.kind == "silhouette"]


def _dist_to_polylines(q, branches, cam):
    """Distance (px) from points q (n, 2) to the projected truth polylines (point to segment)."""
    best = np.full(len(q), np.inf)
    for B in branches:
        P = cam.project(B, SIZE)
        _, i = cKDTree(P).query(q)
        for j in (np.maximum(i - 1, 0), i):
            a, b = P[j], P[np.minimum(j + 1, len(P) - 1)]
            ab = b - a
            t = np.clip(np.sum((q - a) * ab, 1) / np.maximum(np.sum(ab * ab, 1), 1e-300), 0, 1)
            best = np.minimum(best, np.linalg.norm(q - (a + t[:, None] * ab), axis=1))
    return best


def _transitions(truth, cam, occluders):
    """Image positions where the truth's visibility changes (ends of occluded runs)."""
    out = [np.zeros((0, 2))]
    for B in truth:
        v = analytic.visible(B, cam, occluders) & analytic.in_image(cam.project(B, SIZE), SIZE)
        k = np.nonzero(v[1:] != v[:-1])[0]
        out.append(cam.project(B[k], SIZE))
    return np.vstack(out)


def _far_from(q, pts, r):
    return np.ones(len(q), bool) if len(pts) == 0 else cKDTree(pts).query(q)[0] > r


def _errors(curves, truth, cam, occluders):
    """Distances (px) from our visible silhouette points to the truth, and truth coverage
    (away from the ends of occluded runs, which are resolved to about a pixel)."""
    T = np.vstack(truth)
    tpx = cam.project(T, SIZE)
    ours = np.vstack([c.px[c.visible] for c in _silhouettes(curves)])
    d_ours = _dist_to_polylines(ours, truth, cam)
    vis_truth = analytic.visible(T, cam, occluders) & analytic.in_image(tpx, SIZE)
    vis_truth &= _far_from(tpx, _transitions(truth, cam, occluders), 1.5)
    mine = sample_visible(_silhouettes(curves), SIZE)
    covered = cKDTree(mine).query(tpx[vis_truth])[0] <= 1.0
    # every truth point (seen or not) near some polyline: no loop missed
    allpts = sample_visible([replace(c, visible=np.ones(len(c.px), bool)) for c in _silhouettes(curves)], SIZE)
    in_img = analytic.in_image(tpx, SIZE)
    near_any = cKDTree(allpts).query(tpx[in_img])[0] <= 1.0
    return d_ours, covered, near_any


@pytest.fixture(scope="module")
def scenes():
    return {n: load_scene(os.path.join(CASES, f"{n}.json")) for n in ("sphere", "torus", "plane_and_sphere")}


@pytest.mark.parametrize("name,view", [("sphere", k) for k in SPHERE_CAMS] + [("torus", k) for k in TORUS_CAMS])
def test_polished_silhouette_matches_truth(scenes, gl_ctx, name, view):
    sc = scenes[name]
    cam = sc.resolved_camera(SIZE, (SPHERE_CAMS if name == "sphere" else TORUS_CAMS)[view])
    truth = _truth_sphere(cam) if name == "sphere" else _truth_torus(cam)
    curves = geometric_lines(sc, cam, SIZE, ctx=gl_ctx)
    assert all(np.all(np.isfinite(c.xyz)) and np.all(np.isfinite(c.px)) for c in curves)
    d, covered, near_any = _errors(curves, truth, cam, _occluders(name))
    assert np.percentile(d, 99) <= 0.25, f"p99 {np.percentile(d, 99):.3f} px"
    assert covered.mean() >= 0.99, f"visible truth covered {covered.mean():.4f}"
    assert near_any.all(), f"{(~near_any).sum()} truth points far from every polyline (missed loop)"
    # the visibility agrees with ray casting on the points themselves (away from junctions)
    P = np.vstack([c.xyz for c in _silhouettes(curves)])
    V = np.concatenate([c.visible for c in _silhouettes(curves)])
    truth_vis = analytic.visible(P, cam, _occluders(name)) & analytic.in_image(cam.project(P, SIZE), SIZE)
    away = _far_from(cam.project(P, SIZE), _transitions(truth, cam, _occluders(name)), 1.5)
    assert np.mean((V == truth_vis)[away]) >= 0.99
    if name == "sphere":
        sil = _silhouettes(curves)
        assert len(sil) == 1 and sil[0].closed, [(len(c.xyz), c.closed) for c in sil]


def _unpolished_error(model, sc, cam, truth):
    res = model.silhouettes(cam, SIZE, polish=False)
    X = np.vstack([p["xyz"] for p in res.polylines])
    return _dist_to_polylines(cam.project(X, SIZE), truth, cam)


@pytest.mark.parametrize("name", ["sphere", "torus"])
def test_interpolation_error_falls_with_node_density(scenes, name):
    sc = scenes[name]
    cam = sc.resolved_camera(SIZE)
    truth = _truth_sphere(cam) if name == "sphere" else _truth_torus(cam)
    errs = []
    for level in (1, 2, 3, 4):
        d = _unpolished_error(SrfNode(sc.surfaces, level), sc, cam, truth)
        errs.append((level, float(np.max(d)), float(np.percentile(d, 95))))
    print(f"\n{name}: thesis angle interpolation error without polish (level, max px, p95 px): {errs}")
    mx, p95 = [e[1] for e in errs], [e[2] for e in errs]
    assert all(b < 0.6 * a for a, b in zip(p95, p95[1:])), p95  # about O(h^2): a quarter per level or better
    assert mx[-1] < 0.2 * mx[0]
    polished = SrfNode(sc.surfaces, 1).silhouettes(cam, SIZE, polish=True, tol_px=0.002)
    X = np.vstack([p["xyz"] for p in polished.polylines])
    d = _dist_to_polylines(cam.project(X, SIZE), truth, cam)
    assert d.max() < min(0.01, mx[0])


def _mixed_surfaces(scenes):
    """Surfaces of several degrees, rational and not, with unequal knot spans."""
    rng = np.random.default_rng(3)
    ku = [0, 0, 0, 0, 0.2, 0.7, 0.7, 1, 1, 1, 1]
    kv = [-1, -1, -1, 0.5, 2, 2, 2]
    P = np.stack(np.meshgrid(np.arange(7.0), np.arange(4.0), indexing="ij"), -1)
    P = np.concatenate([P, rng.normal(0, 0.3, (7, 4, 1))], -1)
    free = NurbsSurface(3, 2, ku, kv, P, rng.uniform(0.5, 2.0, (7, 4)))
    return [scenes["sphere"].surfaces[0], free, load_default_scene().surfaces[0]]


def test_bezier_patches_reproduce_the_surfaces(scenes):
    """SrfNode's stacked Bezier patches (the surfaces' grid evaluation at collocation points,
    degree-elevated to the largest degree) give the surfaces' points and normals, on knots too."""
    surfs = _mixed_surfaces(scenes)
    model = SrfNode(surfs, 2)
    rng = np.random.default_rng(4)
    for si, s in enumerate(surfs):
        (u0, u1), (v0, v1) = s.domain
        ku, kv = np.unique(s.knots_u), np.unique(s.knots_v)
        u = np.concatenate([rng.uniform(u0, u1, 50), ku[(ku >= u0) & (ku <= u1)]])
        v = np.concatenate([rng.uniform(v0, v1, 50), kv[(kv >= v0) & (kv <= v1)]])
        U, V = (a.ravel() for a in np.meshgrid(u, v, indexing="ij"))
        X, n = model.eval_points_normals(np.full(len(U), si), U, V)
        scale = np.abs(s.control_points).max()
        assert np.abs(X - s.evaluate(U, V)).max() < 1e-12 * scale
        D = s.derivatives(U, V, 1)
        cross = np.linalg.norm(np.cross(D[1, 0], D[0, 1]), axis=1)
        ok = cross > 1e-6 * cross.max()  # off poles and collapsed rows
        assert ok.mean() > 0.9
        assert np.abs(n[ok] - s.normals(U[ok], V[ok])).max() < 1e-9


def test_tile_cofactors_are_the_silhouette_function(scenes):
    """g = C . E_h from a tile's Bernstein coefficients is det[P, P_u, P_v, E_h] (homogeneous P)
    up to the tile's positive scale."""
    rng = np.random.default_rng(5)
    for s in _mixed_surfaces(scenes):
        (u0, u1), (v0, v1) = s.domain
        tu = np.unique(np.r_[s.knots_u[s.degree_u: s.shape[0] + 1], 0.5 * (u0 + u1)])
        tv = np.unique(s.knots_v[s.degree_v: s.shape[1] + 1])
        coef = SrfNode._tile_cofactors(s, tu, tv)  # (ntu, ntv, 4, K)
        du, dv = 3 * s.degree_u - 1, 3 * s.degree_v - 1
        Eh = np.r_[rng.normal(size=3) * 10, 1.0]
        for i in range(len(tu) - 1):
            for j in range(len(tv) - 1):
                a, b = rng.uniform(0.05, 0.95, 6), rng.uniform(0.05, 0.95, 6)
                us, vs = tu[i] + a * (tu[i + 1] - tu[i]), tv[j] + b * (tv[j + 1] - tv[j])
                H = s._homog_grid(us, vs, 1)
                M = np.stack([H[0, 0], H[1, 0], H[0, 1], np.broadcast_to(Eh[:, None, None], H[0, 0].shape)])
                truth = np.linalg.det(np.moveaxis(M, (0, 1), (-1, -2)))  # rows: the four 4-vectors
                net = (coef[i, j].reshape(4, du + 1, dv + 1) * Eh[:, None, None]).sum(0)
                ours = bernstein(du, a) @ net @ bernstein(dv, b).T
                ratio = truth / ours
                assert np.all(ratio > 0) and np.ptp(ratio) < 1e-8 * ratio.mean(), (i, j, ratio)


def test_pruning_changes_nothing_and_skips_cells(scenes):
    sc = scenes["torus"]
    model = SrfNode(sc.surfaces, 4)
    for cam in (sc.resolved_camera(SIZE), sc.resolved_camera(SIZE, TORUS_CAMS["edge_on"])):
        a = model.silhouettes(cam, SIZE, polish=False, prune=True)
        b = model.silhouettes(cam, SIZE, polish=False, prune=False)
        assert len(a.polylines) == len(b.polylines)
        key = lambda r: np.sort(np.vstack([p["xyz"] for p in r.polylines]).round(12), axis=0)
        np.testing.assert_array_equal(key(a), key(b))
        assert a.n_cells_visited < 0.6 * b.n_cells_visited


@pytest.mark.parametrize("eye", [(5.0, 0.0, 0.0), (0.0, -5.0, 0.0)], ids=["node_lines", "seam"])
def test_pruning_keeps_tiles_with_the_silhouette_on_their_edge(scenes, eye):
    """The sphere seen along x has its silhouette on the node lines u = 1/4, 3/4, along y on the
    closed seam u = 0 = 1: tile edges, where the coefficients of g are 0 but for rounding.  Rounding
    of either sign there keeps the tile, so the loop stays whole and closed."""
    sc = scenes["sphere"]
    model = SrfNode(sc.surfaces, 3)
    cam = sc.resolved_camera(SIZE, _cam(eye, projection="orthographic", ortho_height=2.5))
    full = model.silhouettes(cam, SIZE, polish=False, prune=False)
    assert len(full.polylines) == 1 and full.polylines[0]["closed"]
    Eh = np.append(-cam.rotation[2], 0.0)
    c = int(np.argmax(np.abs(Eh)))
    assert np.count_nonzero(Eh) == 1  # g = C[c] Eh[c]: the test sets g's signs through C[c]
    C0 = model.tile_C.copy()
    g = np.einsum("tck,c->tk", C0, Eh)
    zero = np.abs(g) < 1e-12 * np.abs(g).max(axis=1, keepdims=True)
    assert zero.any()
    try:
        for sign in (1.0, -1.0):
            C = C0.copy()
            t, k = np.nonzero(zero)
            C[t, c, k] = sign * 1e-17 / Eh[c]
            model.tile_C = C
            g = np.einsum("tck,c->tk", C, Eh)
            assert np.all(np.sign(g[zero]) == sign)
            a = model.silhouettes(cam, SIZE, polish=False, prune=True)
            assert a.n_crossings == full.n_crossings and a.n_cells_visited < full.n_cells_visited
            assert len(a.polylines) == 1 and a.polylines[0]["closed"]
            np.testing.assert_array_equal(a.polylines[0]["xyz"], full.polylines[0]["xyz"])
    finally:
        model.tile_C = C0


def test_silhouette_through_a_node(scenes, gl_ctx):
    """delta = 0 on a node: the eye lies in the tangent plane of a node point."""
    sc = scenes["sphere"]
    model = SrfNode(sc.surfaces, 3)
    k = int(np.argmin(np.abs(model.P[:, 2] - 0.3) + np.abs(model.UV[:, 0] - 0.3)))
    X, n = model.P[k], model.N[k]
    t = np.cross(n, [0.0, 0.0, 1.0])
    t /= np.linalg.norm(t)
    eye = X + 3.0 * t
    cam = sc.resolved_camera(SIZE, _cam(tuple(eye)))
    assert abs(model.cosines(cam, np.array([k]))[0]) == 0.0  # the node's sign really is 0
    assert abs(np.dot(X - eye, n)) / np.linalg.norm(X - eye) <= ZERO_COS
    for polish in (False, True):
        res = model.silhouettes(cam, SIZE, polish=polish)
        assert len(res.polylines) == 1 and res.polylines[0]["closed"]
        P = res.polylines[0]["xyz"]
        assert np.all(np.isfinite(P))
        d = _dist_to_polylines(cam.project(P, SIZE), _truth_sphere(cam), cam)
        assert d.max() < (0.1 if polish else 1.0)
        assert np.min(np.linalg.norm(P - X, axis=1)) < 1e-9  # a crossing sits on the node
    curves = geometric_lines(sc, cam, SIZE, ctx=gl_ctx)
    assert len(_silhouettes(curves)) == 1


def _plane(z=0.0, half=2.0, degree=3):
    n = degree + 1
    g = np.linspace(-half, half, n)
    X, Y = np.meshgrid(g, g, indexing="ij")
    P = np.stack([X, Y, np.full_like(X, z)], -1)
    kn = [0.0] * n + [1.0] * n
    return NurbsSurface(degree, degree, kn, kn, P)


def test_eye_in_the_plane_of_a_plane_patch(gl_ctx):
    sc = Scene(parts=[Part("plane", [_plane()])])
    for eye in ((6.0, 0.7, 0.0), (-5.0, -3.0, 0.0)):
        cam = sc.resolved_camera(SIZE, _cam(eye, target=(0, 0, 0)))
        res = SrfNode(sc.surfaces, 3).silhouettes(cam, SIZE)
        assert res.polylines == []
        curves = geometric_lines(sc, cam, SIZE, ctx=gl_ctx)
        assert all(np.all(np.isfinite(c.xyz)) for c in curves)
        assert _silhouettes(curves) == []


def test_grazing_plane_has_no_false_silhouette(scenes, gl_ctx):
    sc = scenes["plane_and_sphere"]
    cam = sc.resolved_camera(SIZE)
    curves = geometric_lines(sc, cam, SIZE, ctx=gl_ctx)
    plane_surface = [i + 1 for i, s in enumerate(sc.surfaces) if np.ptp(s.control_points[..., 2]) == 0][0]
    assert all(c.surface != plane_surface for c in _silhouettes(curves))
    sph = [i for i, s in enumerate(sc.surfaces) if i + 1 != plane_surface][0]
    lo, hi = sc.surfaces[sph].bounds()
    c = 0.5 * (lo + hi)
    r = 0.5 * (hi - lo)[0]
    truth = analytic.sphere_silhouette(c, r, cam, SIZE, max_gap=0.05)
    ours = np.vstack([cc.px for cc in _silhouettes(curves)])
    assert np.percentile(_dist_to_polylines(ours, [truth], cam), 99) <= 0.25


# ---------------------------------------------------------------------------- teapot
@pytest.fixture(scope="module")
def teapot():
    sc = load_default_scene()
    return sc, LineModel.build(sc, 3)


def test_teapot_lid_knob_has_no_false_silhouette(teapot):
    sc, model = teapot
    S = sc.surfaces
    knob = [20, 21, 22, 23]  # surfaces 21-24, collapsed (nearly) at u = 0
    # the trap is real: the naive normal on the knob's top row disagrees with the limit normal
    v = np.linspace(0.05, 0.95, 7)
    D = S[20].derivatives(np.zeros_like(v), v, 1)
    naive = np.cross(D[1, 0], D[0, 1])
    assert np.any(np.sum(naive * S[20].normals(np.zeros_like(v), v), -1) < 0)
    top = S[20].evaluate(np.zeros(1), np.zeros(1))[0]
    for eye in ((0.3, -0.2, 4.0), (2.5, -2.0, 2.5), (-3.0, 1.0, 1.6), (0.05, 0.02, 3.0)):
        cam = sc.resolved_camera(SIZE, _cam(eye, target=(0, 0, 0.4)))
        res = model.srfnode.silhouettes(cam, SIZE)
        for pl in res.polylines:
            on_knob = np.isin(pl["surface"], knob)
            near_top = np.linalg.norm(pl["xyz"] - top, axis=1) < 0.02
            assert not np.any(on_knob & near_top), eye


def test_teapot_joins_are_lines_only_where_surfaces_meet_at_an_angle(teapot):
    sc, model = teapot
    S = sc.surfaces
    bm = model.boundaries
    # every shared join of the Newell data is smooth (G1): none is drawn at the default angle
    for spec in bm.specs:
        if spec.partner is not None:
            assert not np.any(line_mask(S, spec, np.linspace(spec.t0, spec.t1, 65), 40.0))
    # the knob's collapsed top rows are no line
    assert sorted(bm.collapsed) == [(20, "u0"), (21, "u0"), (22, "u0"), (23, "u0")]
    unshared = {(s.surface, s.side) for s in bm.specs if s.partner is None}
    assert {(24, "u1"), (25, "u1"), (26, "u1"), (27, "u1")} <= unshared  # the lid's rim
    assert {(0, "u0"), (1, "u0"), (2, "u0"), (3, "u0")} <= unshared  # the body's rim
    # the spout and handle, sunk into the body, meet it along junction lines at a steep angle
    cam = sc.resolved_camera(SIZE)
    curves = geometric_lines(sc, cam, SIZE, kinds=("boundary",), model=model, gbuffer=render_gbuffer(sc, cam, SIZE))
    body = np.concatenate([s.evaluate(*np.meshgrid(np.linspace(0, 1, 120), np.linspace(0, 1, 120))).reshape(-1, 3)
                           for s in S[4:12]])
    tree = cKDTree(body)
    for group in ([17, 18, 19, 20], [13, 14, 15, 16]):
        j = [c for c in curves if c.surface in group and tree.query(c.xyz)[0].max() < 5e-3]
        assert j, f"no junction line on surfaces {group}"


def test_shared_boundary_drawn_by_dihedral_angle():
    def patch(p0, p1, p2, p3):
        P = np.array([[p0, p3], [p1, p2]], float)
        return NurbsSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], P)

    for bend, want40, want10 in ((90.0, True, True), (20.0, False, True)):
        a = np.radians(bend)
        q = (1 + np.cos(a), 0.0, np.sin(a))
        A = patch((0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0))
        B = patch((1, 0, 0), q, (q[0], 1, q[2]), (1, 1, 0))
        bm = build_boundaries([A, B])
        assert len(bm.shared) == 1
        spec = [s for s in bm.specs if s.partner is not None][0]
        t = np.linspace(spec.t0, spec.t1, 17)
        assert np.all(line_mask([A, B], spec, t, 40.0)) == want40
        assert np.all(line_mask([A, B], spec, t, 10.0)) == want10
        assert np.any(line_mask([A, B], spec, t, 40.0)) == want40


def test_crease_only_where_the_normal_jumps(scenes):
    # a bilinear-in-u 'roof': knot 0.5 of multiplicity 1 = degree, bent by 60 degrees
    P = np.array([[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 0]], [[1.5, 0, 0.866], [1.5, 1, 0.866]]], float)
    roof = NurbsSurface(1, 1, [0, 0, 0.5, 1, 1], [0, 0, 1, 1], P)
    flat = NurbsSurface(1, 1, [0, 0, 0.5, 1, 1], [0, 0, 1, 1], P * [1, 1, 0])
    bm = build_boundaries([roof, flat])
    creases = [s for s in bm.specs if s.kind == "crease"]
    assert len(creases) == 2
    t = np.linspace(0, 1, 9)
    assert np.all(line_mask([roof, flat], creases[0], t, 40.0))
    assert not np.any(line_mask([roof, flat], creases[1], t, 40.0))
    # sphere and torus: double knots everywhere, no crease drawn; closed seams and poles no line
    for name in ("sphere", "torus"):
        sc = scenes[name]
        cam = sc.resolved_camera(SIZE)
        from gbuffer_npr.silhouettes.boundaries import sample_lines

        assert sample_lines(sc.surfaces, build_boundaries(sc.surfaces), cam, SIZE, 40.0) == []


def _reference_lines(S, bm, cam, size, crease_angle):
    """`sample_lines` one spec at a time, straight from `NurbsSurface.evaluate`, `derivatives`
    and `normals` (the tangents across a shared boundary: the cross derivative less its part
    along the boundary)."""
    cos_lim = np.cos(np.radians(crease_angle))

    def on_side(s, side, f):
        (u0, u1), (v0, v1) = s.domain
        fixed = {"u0": u0, "u1": u1, "v0": v0, "v1": v1}[side]
        run = v0 + (v1 - v0) * f if side[0] == "u" else u0 + (u1 - u0) * f
        return (np.full_like(f, fixed), run) if side[0] == "u" else (run, np.full_like(f, fixed))

    def inward(s, side, u, v):
        D = s.derivatives(u, v, 1)
        along, across = (D[0, 1], D[1, 0]) if side[0] == "u" else (D[1, 0], D[0, 1])
        T = along / np.linalg.norm(along, axis=-1, keepdims=True)
        c = across - np.sum(across * T, -1, keepdims=True) * T
        return (1.0 if side[1] == "0" else -1.0) * c / np.linalg.norm(c, axis=-1, keepdims=True)

    out, partial = [], set()
    for spec in bm.specs:
        s = S[spec.surface]

        def uv(t):
            return (np.full_like(t, spec.value), t) if spec.fixed == "u" else (t, np.full_like(t, spec.value))

        px = cam.project(s.evaluate(*uv(np.linspace(spec.t0, spec.t1, 65))), size)
        n = int(np.clip(np.ceil(np.linalg.norm(np.diff(px, axis=0), axis=1).sum()) + 1, 9, 20001))
        t = np.linspace(spec.t0, spec.t1, n)
        f = (t - spec.t0) / (spec.t1 - spec.t0)
        if spec.kind == "crease":
            (u0, u1), (v0, v1) = s.domain
            eps = 1e-7 * ((u1 - u0) if spec.fixed == "u" else (v1 - v0))
            a, b = np.full_like(t, spec.value - eps), np.full_like(t, spec.value + eps)
            na, nb = (s.normals(a, t), s.normals(b, t)) if spec.fixed == "u" else (s.normals(t, a), s.normals(t, b))
            mask = np.sum(na * nb, -1) < cos_lim
        elif spec.partner is None:
            mask = np.ones(n, bool)
        else:
            sb, side_b, rev = spec.partner
            ta = inward(s, spec.side, *on_side(s, spec.side, f))
            tb = inward(S[sb], side_b, *on_side(S[sb], side_b, 1.0 - f if rev else f))
            mask = -np.sum(ta * tb, -1) < cos_lim
        if mask.any() and not mask.all():
            partial.add(spec.kind)
        u, v = uv(t)
        X = s.evaluate(u, v)
        closed = bool(mask.all() and np.linalg.norm(X[0] - X[-1]) <= 1e-9 * np.ptp(X, axis=0).max())
        m = np.diff(np.r_[0, mask.astype(int), 0])
        for i, j in zip(np.nonzero(m == 1)[0], np.nonzero(m == -1)[0]):
            if j - i >= 2:
                j = j - 1 if closed else j
                out.append((spec.kind, spec.surface, np.stack([u[i:j], v[i:j]], -1), X[i:j], closed))
    return out, partial


@pytest.mark.parametrize("batch", [None, (7, 50)])
def test_sample_lines_match_each_line_evaluated_on_its_own(batch, monkeypatch):
    from gbuffer_npr.silhouettes import boundaries
    from gbuffer_npr.silhouettes.boundaries import sample_lines

    if batch is not None:  # evaluations and line batches cut mid-line
        monkeypatch.setattr(boundaries, "EVAL_CHUNK", batch[0])
        monkeypatch.setattr(boundaries, "LINE_BATCH", batch[1])
    # A, flat; B, joined to A along x = 1, turning from flat (y = 0) to upright (y = 1): the
    # shared boundary is drawn on part of its length only
    lin = [0, 0, 1, 1]
    A = NurbsSurface(1, 1, lin, lin, np.array([[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 0]]], float))
    B = NurbsSurface(1, 1, lin, lin, np.array([[[1, 0, 0], [1, 1, 0]], [[2, 0, 0], [1, 1, 1]]], float))
    # C: C0 at u = 0.5 (degree 1 in u, quadratic in v), its second half bent from 0 to 80 degrees
    # along v: a crease drawn on part of its length
    b = np.radians(80.0)
    C = NurbsSurface(1, 2, [0, 0, 0.5, 1, 1], [0, 0, 0, 1, 1, 1], np.array(
        [[[0, y, 3] for y in (0, 0.5, 1)], [[1, y, 3] for y in (0, 0.5, 1)],
         [[2, 0, 3], [1.9, 0.5, 3.3], [1 + np.cos(b), 1, 3 + np.sin(b)]]], float))
    # D: a rational cylinder (closed seam shared with itself, never drawn; circles drawn closed)
    r = np.sqrt(0.5)
    ring = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1], [1, 0]], float)
    w = np.array([1, r, 1, r, 1, r, 1, r, 1])
    D = NurbsSurface(2, 1, [0, 0, 0, .25, .25, .5, .5, .75, .75, 1, 1, 1], [0, 0, 1, 1],
                     np.array([[[x + 4, y, 0], [x + 4, y, 1]] for x, y in 0.5 * ring]),
                     np.repeat(w[:, None], 2, 1))
    S = [A, C, B, D]
    bm = build_boundaries(S)
    assert any(s.partner is not None and s.partner[0] != s.surface for s in bm.specs)
    cam = _cam((3.0, -6.0, 5.0), target=(2.0, 0.5, 0.8))
    got = sample_lines(S, bm, cam, SIZE, 40.0)
    want, partial = _reference_lines(S, bm, cam, SIZE, 40.0)
    assert partial == {"boundary", "crease"}
    assert any(w[4] for w in want)
    assert len(got) == len(want)
    for g, (kind, surface, uv, xyz, closed) in zip(got, want):
        assert (g["kind"], g["surface"], g["closed"]) == (kind, surface, closed)
        assert g["uv"].shape == uv.shape and g["xyz"].shape == xyz.shape
        assert np.abs(g["uv"] - uv).max() <= 1e-12
        assert np.abs(g["xyz"] - xyz).max() <= 1e-12


# ---------------------------------------------------------------------------- output
def test_json_and_svg(scenes, gl_ctx):
    sc = scenes["torus"]
    cam = sc.resolved_camera(SIZE)
    curves = geometric_lines(sc, cam, SIZE, ctx=gl_ctx)
    js = lines_to_json(curves, SIZE)
    assert js["image_size"] == list(SIZE)
    for c, d in zip(curves, js["curves"]):
        assert {"kind", "part", "surface", "uv", "xyz", "px", "visible"} <= set(d)
        n = len(d["xyz"])
        assert len(d["uv"]) == len(d["px"]) == len(d["visible"]) == n
        assert d["kind"] in ("silhouette", "boundary", "crease")
        np.testing.assert_allclose(np.array(d["px"]), cam.project(np.array(d["xyz"]), SIZE), atol=1e-5)
    for weights in ("one", "two", "depth"):
        svg = lines_to_svg(curves, SIZE, replace(Style(), line_weights=weights), hidden=True)
        root = ET.fromstring(svg.split("?>", 1)[1])
        assert root.tag == "{http://www.w3.org/2000/svg}svg" and root.get("viewBox") == f"0 0 {SIZE[0]} {SIZE[1]}"
        groups = {g.get("id"): g for g in root.iter("{http://www.w3.org/2000/svg}g")}
        assert len(groups["silhouette"]) >= 1 and len(groups["hidden"]) >= 1  # torus: some hidden silhouette
        assert groups["hidden-1"].get("stroke-dasharray") and len(groups["hidden-1"]) >= 1
        assert float(groups["silhouette"].get("stroke-width")) == pytest.approx(Style().line_width * SIZE[1])
    cube = Scene(parts=[Part("roof", [NurbsSurface(1, 1, [0, 0, 0.5, 1, 1], [0, 0, 1, 1], np.array(
        [[[0, 0, 0], [0, 1, 0]], [[1, 0, 0], [1, 1, 0]], [[1.5, 0, 0.866], [1.5, 1, 0.866]]], float))])])
    c2 = geometric_lines(cube, cube.resolved_camera(SIZE), SIZE, ctx=gl_ctx)
    root = ET.fromstring(lines_to_svg(c2, SIZE, Style()).split("?>", 1)[1])
    g = {e.get("id"): e for e in root.iter("{http://www.w3.org/2000/svg}g")}
    assert len(g["crease"]) == 1
    assert float(g["crease"].get("stroke-width")) < float(g["boundary"].get("stroke-width"))
