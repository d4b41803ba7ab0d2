"""Strokes: sub-pixel, even, anti-aliased lines, scored against analytic silhouettes.

Each drawing is made with no shading on white (the lines alone) and scored by
`gbuffer_npr.strokes.stroke_figures` against the true curve; the same figures for an ideal
anti-aliased stroke of the true curve and for the per-pixel lines (`subpixel_lines=False`) are
computed beside them, so each threshold sits between what is possible and what masks give.
"""
from __future__ import annotations

import copy
import json
import os
from dataclasses import replace

import numpy as np
import pytest

import analytic
from datapaths import CASES
from gbuffer_npr import load_scene
from gbuffer_npr.edges import detect_edges
from gbuffer_npr.render import Renderer
from gbuffer_npr.strokes import cell_segments, chain_segments, edges_to_svg, ideal_stroke, stroke_figures


@pytest.fixture(scope="module")
def renderer(gl_ctx):
    r = Renderer(gl_ctx)
    yield r
    r.release()


def _lines_only(scene):
    for p in scene.parts:
        p.material = replace(p.material, color=(1.0, 1.0, 1.0))
    scene.background = (1.0, 1.0, 1.0)
    return scene


def _draw(renderer, scene, size, tol_px=0.5, pixel_lines=False):
    st = replace(scene.style, shading="none", line_weights="one", subpixel_lines=not pixel_lines)
    img = renderer.render(scene, None, size, st, tol_px)
    return 1.0 - img.astype(np.float64).mean(-1) / 255.0, st.line_width * size[1]


def _runs(px, vis, closed=False):
    """Visible runs of an ordered curve as pixel polylines."""
    if closed:
        px, vis = np.vstack([px, px[:1]]), np.append(vis, vis[0])
    out, cur = [], []
    for p, v in zip(px, vis):  # a test helper over a few thousand truth points
        if v:
            cur.append(p)
        elif cur:
            out.append(np.array(cur))
            cur = []
    if cur:
        out.append(np.array(cur))
    return [o for o in out if len(o) >= 2]


def _ideal(polylines, size, width):
    dense = np.vstack(polylines)
    return np.round(ideal_stroke(dense, size, width) * 255) / 255  # 8 bits, as the drawing


TARGETS = {"centroid_p95_px": 0.25, "ink_spread": 0.05, "gap_share": 0.002, "stray_share": 0.005}


def _meets(fig):
    return all(fig[k] is not None and fig[k] <= v for k, v in TARGETS.items())


# ------------------------------------------------------------------ sphere
@pytest.mark.parametrize("size,tol_px", [(256, 0.5), (512, 0.5), (1024, 0.5)])
def test_sphere_strokes_meet_the_targets(renderer, size, tol_px):
    sc = _lines_only(load_scene(os.path.join(CASES, "sphere.json")))
    cam = sc.resolved_camera((size, size))
    truth = cam.project(analytic.sphere_silhouette((0, 0, 0), 1.0, cam, (size, size), max_gap=0.05), (size, size))
    lines = [np.vstack([truth, truth[:1]])]
    dark, w = _draw(renderer, sc, (size, size), tol_px)
    got = stroke_figures(dark, lines, w)
    ideal = stroke_figures(_ideal(lines, (size, size), w), lines, w)
    assert _meets(ideal), ideal
    assert _meets(got), (got, "ideal", ideal)
    # the per-pixel lines sit up to half a pixel off and vary in ink: the figures see it
    px_dark, _ = _draw(renderer, sc, (size, size), tol_px, pixel_lines=True)
    old = stroke_figures(px_dark, lines, w)
    assert old["centroid_p95_px"] > 2 * got["centroid_p95_px"] and old["ink_spread"] > 2 * got["ink_spread"], (old, got)


def test_thin_lines_fade_evenly_instead_of_breaking(renderer):
    """At 256 px the 3/1024 width is 0.75 px: the line keeps even ink, with no gaps."""
    size = 256
    sc = _lines_only(load_scene(os.path.join(CASES, "sphere.json")))
    cam = sc.resolved_camera((size, size))
    truth = cam.project(analytic.sphere_silhouette((0, 0, 0), 1.0, cam, (size, size), max_gap=0.05), (size, size))
    lines = [np.vstack([truth, truth[:1]])]
    dark, w = _draw(renderer, sc, (size, size))
    assert w < 1.0
    got = stroke_figures(dark, lines, w)
    assert got["gap_share"] == 0.0 and got["ink_spread"] <= 0.05, got
    # the ink across the line is its width: the whole drawing holds width x length of ink
    length = float(np.linalg.norm(np.diff(lines[0], axis=0), axis=1).sum())
    assert abs(float(dark.sum()) / (w * length) - 1.0) < 0.05


# ------------------------------------------------------------------ torus
def _torus(renderer, size, eye):
    sc = _lines_only(load_scene(os.path.join(CASES, "torus.json")))
    from gbuffer_npr.camera import Camera

    base = sc.resolved_camera((size, size))
    cam = sc.resolved_camera((size, size), Camera(eye=tuple(eye), target=(0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0),
                                                  fov_y_deg=base.fov_y_deg))
    occ = [lambda o, d: analytic.ray_torus(o, d, 1.5, 0.5)]
    lines = []
    for br in analytic.torus_silhouette(1.5, 0.5, cam, (size, size), max_gap=0.05):
        ok = np.all(np.isfinite(br), 1)
        px = cam.project(br, (size, size))
        vis = analytic.visible(br, cam, occ) & ok
        lines += _runs(px, vis)
    st = replace(sc.style, shading="none", line_weights="one")
    img = renderer.render(sc, cam, (size, size), st)
    return 1.0 - img.astype(np.float64).mean(-1) / 255.0, st.line_width * size, lines


@pytest.mark.parametrize("eye", [(-4.0, 5.0, 2.5), (-5.0, 4.0, 0.8)], ids=["oblique", "near-edge-on"])
def test_torus_strokes(renderer, eye):
    dark, w, lines = _torus(renderer, 512, eye)
    got = stroke_figures(dark, lines, w)
    ideal = stroke_figures(_ideal(lines, (512, 512), w), lines, w)
    assert got["n_samples"] > 0.5 * ideal["n_samples"]
    assert got["centroid_p95_px"] <= 0.25 and got["ink_spread"] <= 0.05, (got, "ideal", ideal)
    assert got["gap_share"] <= 0.01 and got["stray_share"] <= 0.01, (got, "ideal", ideal)


# ------------------------------------------------------------------ two spheres, close outlines
def _two_spheres(center2, radius2, name="spheres"):
    with open(os.path.join(CASES, "sphere.json")) as f:
        doc = json.load(f)
    part = doc["parts"][0]
    other = copy.deepcopy(part)
    other["name"] = "front"
    for s in other["surfaces"]:
        s["control_points"] = (np.asarray(s["control_points"]) * radius2 + np.asarray(center2)).tolist()
    doc["parts"].append(other)
    return doc


@pytest.mark.parametrize("size", [512, 1024])
def test_close_outlines_stay_apart(renderer, tmp_path, size):
    """A small sphere in front of a larger one, outlines concentric about 3 px apart at 512 px
    (6 px at 1024): two lines with paper between them along at least 95% of their length."""
    sc0 = load_scene(os.path.join(CASES, "sphere.json"))
    cam = sc0.resolved_camera((512, 512))
    e = np.asarray(cam.eye)
    f_px = cam.focal_px(512)
    dist = np.linalg.norm(e)
    t1 = np.tan(np.arcsin(1.0 / dist))
    r_big = f_px * t1
    t2 = (r_big - 3.0) / f_px
    D2 = 3.0
    r2 = D2 * np.sin(np.arctan(t2))
    c2 = e - e / dist * D2
    doc = _two_spheres(c2.tolist(), float(r2))
    doc["camera"] = {"projection": "perspective", "eye": cam.eye.tolist() if hasattr(cam.eye, "tolist") else list(cam.eye),
                     "target": [0, 0, 0], "up": [0, 0, 1], "fov_y_deg": float(cam.fov_y_deg)}
    p = tmp_path / "two.json"
    p.write_text(json.dumps(doc))
    sc = _lines_only(load_scene(str(p)))
    cam = sc.resolved_camera((size, size))
    centre = cam.project(np.zeros((1, 3)), (size, size))[0]
    outer = cam.project(analytic.sphere_silhouette((0, 0, 0), 1.0, cam, (size, size), max_gap=0.05), (size, size))
    inner = cam.project(analytic.sphere_silhouette(c2, r2, cam, (size, size), max_gap=0.05), (size, size))
    ro = np.linalg.norm(outer - centre, axis=1).mean()
    ri = np.linalg.norm(inner - cam.project(c2[None], (size, size))[0], axis=1).mean()
    assert 2.5 < (ro - ri) * 512 / size < 3.5, (ro, ri)

    from scipy.ndimage import map_coordinates

    def separated(dark):
        th = np.linspace(0, 2 * np.pi, 720, endpoint=False)
        s = np.linspace(ri - 1.0, ro + 1.0, 81)
        X = centre[0] + np.cos(th)[:, None] * s[None, :]
        Y = centre[1] + np.sin(th)[:, None] * s[None, :]
        v = map_coordinates(dark, [Y.ravel() - 0.5, X.ravel() - 0.5], order=1).reshape(X.shape)
        mid = np.abs(s - 0.5 * (ri + ro)) <= 0.5
        near_i, near_o = np.abs(s - ri) <= 0.5, np.abs(s - ro) <= 0.5
        peak = np.minimum(v[:, near_i].max(1), v[:, near_o].max(1))
        return float(np.mean(v[:, mid].min(1) < 0.5 * peak))

    dark, w = _draw(renderer, sc, (size, size))
    ideal = _ideal([outer, inner], (size, size), w)
    assert separated(ideal) >= 0.99
    assert separated(dark) >= 0.95, separated(dark)


# ------------------------------------------------------------------ crossings and vector output
@pytest.mark.parametrize("name", ["torus", "tube"])
def test_gpu_crossings_match_the_cpu_reference(renderer, tmp_path, name):
    """The GPU's crossings, line pieces included (the torus's contour, the tube's open rims), as
    the numpy reference gives them."""
    sc = load_scene(os.path.join(CASES, "torus.json")) if name == "torus" else _tube_scene(tmp_path)
    size = (384, 320)
    renderer.prepare(sc, None, size)
    renderer.draw_gbuffer(with_uv=True)
    renderer.draw_edges()
    gpu = renderer.read_crossings()
    cpu = detect_edges(renderer.read_gbuffer(), pieces=renderer.line_pieces()).crossings
    for a in "hv":
        kg, kc = gpu[f"kinds_{a}"], cpu[f"kinds_{a}"]
        assert np.mean(kg == kc) > 0.9995
        both = (kg > 0) & (kc > 0)
        assert both.sum() > 100
        dt = np.abs(gpu[f"t_{a}"][both] - cpu[f"t_{a}"][both])
        assert np.mean(dt <= 1.5 / 255) > 0.99, np.percentile(dt, 99)


def test_segments_chain_into_closed_vector_lines(renderer):
    sc = load_scene(os.path.join(CASES, "sphere.json"))
    size = (256, 256)
    renderer.prepare(sc, None, size)
    renderer.draw_gbuffer()
    renderer.draw_edges()
    cr = renderer.read_crossings()
    seg = cell_segments(cr)
    chains = chain_segments(seg)
    # the outline in a few contour chains (a crossing on a pixel centre can break one), their
    # vertices on the true circle, and together the whole circle
    assert 1 <= len(chains) <= 3 and all(k == "contour" for k, _, _ in chains)
    cam = sc.resolved_camera(size)
    truth = cam.project(analytic.sphere_silhouette((0, 0, 0), 1.0, cam, size, max_gap=0.05), size)
    from scipy.spatial import cKDTree

    verts = np.vstack([p for _, p, _ in chains])
    d, _ = cKDTree(truth).query(verts)
    assert np.percentile(d, 95) < 0.35
    from gbuffer_npr.strokes import sample_lines

    dense = sample_lines([np.vstack([p, p[:1]]) if c else p for _, p, c in chains], gap=0.05)[0]
    covered, _ = cKDTree(dense).query(truth)
    assert np.percentile(covered, 99) < 0.5  # together the chains run along the whole circle
    svg = edges_to_svg(cr, size, sc.style)
    import xml.etree.ElementTree as ET

    root = ET.fromstring(svg)
    paths = root.findall(".//{http://www.w3.org/2000/svg}path")
    assert len(paths) == len(chains)


def test_check_scores_the_drawing(gl_ctx):
    from gbuffer_npr.compare import check

    sc = load_scene(os.path.join(CASES, "sphere.json"))
    res = check(sc, size=(512, 512), ctx=gl_ctx)
    st = res["stroke"]
    assert set(TARGETS) <= set(st) and st["n_samples"] > 1000
    assert _meets(st), st
    assert set(st["by_kind"]) == {"silhouette"}
    # the scene itself is not changed by the lines-only drawing
    assert sc.background != (1.0, 1.0, 1.0) or sc.parts[0].material.color != (1.0, 1.0, 1.0)


def test_crossings_sit_on_the_true_silhouette(renderer):
    """The sphere's contour crossings at 1024 px and the default 0.5 px tessellation: the mesh's
    own silhouette lies up to the tolerance inside the true one; the sagitta moves the crossings
    out onto it."""
    from scipy.spatial import cKDTree

    size = (1024, 1024)
    sc = load_scene(os.path.join(CASES, "sphere.json"))
    cam = renderer.prepare(sc, None, size, 0.5)
    renderer.draw_gbuffer(with_uv=True)
    renderer.draw_edges()
    cr = renderer.read_crossings()
    r, c = np.nonzero(np.isfinite(cr["t_h"]))
    pts = [np.stack([c + 0.5 + cr["t_h"][r, c], r + 0.5], -1)]
    r, c = np.nonzero(np.isfinite(cr["t_v"]))
    pts.append(np.stack([c + 0.5, r + 0.5 + cr["t_v"][r, c]], -1))
    P = np.vstack(pts)
    truth = cam.project(analytic.sphere_silhouette((0, 0, 0), 1.0, cam, size, max_gap=0.02), size)
    d, _ = cKDTree(truth).query(P)
    assert len(P) > 2000 and np.percentile(d, 95) <= 0.12, np.percentile(d, 95)
    gb = renderer.read_gbuffer()
    # the sagitta: none on the background, positive (the sphere bulges past its chords) and
    # under the tolerance on the sphere
    assert np.all(gb.sag[gb.id == 0] == 0)
    s = gb.sag[gb.id > 0]
    assert np.median(s) > 0 and np.percentile(s, 99) <= 0.5


def test_no_sagitta_on_a_plane(renderer):
    sc = load_scene(os.path.join(CASES, "plane_and_sphere.json"))
    renderer.prepare(sc, None, (256, 256))
    renderer.draw_gbuffer(with_uv=True)
    gb = renderer.read_gbuffer()
    plane = gb.id > 0
    plane &= gb.surface == max(int(gb.surface.max()), 1)  # the plane patch is the last surface
    assert plane.sum() > 1000 and np.abs(gb.sag[plane]).max() <= 1.0 / 256


def test_interpenetrating_spheres_strokes(renderer, tmp_path):
    """Two unit spheres as two parts, interpenetrating: their visible silhouettes and the circle
    where they meet (a part line), at 512 px."""
    size = (512, 512)
    c1, c2 = np.array([-0.7, 0.0, 0.0]), np.array([0.7, 0.0, 0.0])
    with open(os.path.join(CASES, "sphere.json")) as f:
        doc = json.load(f)
    base = doc["parts"][0]
    doc["parts"] = []
    for name, c in (("left", c1), ("right", c2)):
        part = copy.deepcopy(base)
        part["name"] = name
        for s in part["surfaces"]:
            s["control_points"] = (np.asarray(s["control_points"]) + c).tolist()
        doc["parts"].append(part)
    doc["camera"] = {"projection": "perspective", "eye": [3.0, -3.0, 3.0], "target": [0, 0, 0], "up": [0, 0, 1],
                     "fov_y_deg": 40}
    p = tmp_path / "two.json"
    p.write_text(json.dumps(doc))
    sc = _lines_only(load_scene(str(p)))
    cam = sc.resolved_camera(size)
    occ = [lambda o, d: analytic.ray_sphere(o, d, c1, 1.0), lambda o, d: analytic.ray_sphere(o, d, c2, 1.0)]
    cc, n, rad = analytic.sphere_intersection_circle(c1, 1.0, c2, 1.0)
    lines = []
    for P in (analytic.sphere_silhouette(c1, 1.0, cam, size, max_gap=0.05),
              analytic.sphere_silhouette(c2, 1.0, cam, size, max_gap=0.05),
              analytic.circle_curve(cc, n, rad, cam, size, max_gap=0.05)):
        P = np.vstack([P, P[:1]])
        lines += _runs(cam.project(P, size), analytic.visible(P, cam, occ))
    dark, w = _draw(renderer, sc, size)
    got = stroke_figures(dark, lines, w)
    ideal = stroke_figures(_ideal(lines, size, w), lines, w)
    assert _meets(ideal), ideal
    assert _meets(got), (got, "ideal", ideal)


# ------------------------------------------------------------------ boundaries
def _tube_scene(tmp_path):
    """An open tube x^2 + y^2 = 1, 0 <= z <= 1 (an exact rational quadratic circle swept
    linearly), seen from above at an angle: its top rim lies against the background behind and
    against the tube's own inside in front, its bottom rim in front against the background."""
    h = np.sqrt(0.5)
    ring = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0)]
    w = [1, h, 1, h, 1, h, 1, h, 1]
    surf = {"degree_u": 2, "degree_v": 1, "knots_u": [0, 0, 0, .25, .25, .5, .5, .75, .75, 1, 1, 1],
            "knots_v": [0, 0, 1, 1], "control_points": [[[x, y, 0.0], [x, y, 1.0]] for x, y in ring],
            "weights": [[wi, wi] for wi in w]}
    doc = {"format": "gbuffer-npr-scene", "version": 1,
           "camera": {"projection": "perspective", "eye": [2.5, -3.5, 3.0], "target": [0, 0, 0.4], "up": [0, 0, 1],
                      "fov_y_deg": 40},
           "parts": [{"name": "tube", "material": {"type": "matte", "color": [1, 1, 1]}, "surfaces": [surf]}]}
    p = tmp_path / "tube.json"
    p.write_text(json.dumps(doc))
    return _lines_only(load_scene(str(p)))


def _tube_hit(o, d):
    """Nearest ray parameter where rays o + t d (t > 1e-9) meet the open tube, inf if none."""
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = 2 * (o[:, 0] * d[:, 0] + o[:, 1] * d[:, 1])
    c = o[:, 0] ** 2 + o[:, 1] ** 2 - 1
    disc = np.sqrt(np.maximum(b * b - 4 * a * c, 0))
    best = np.full(len(o), np.inf)
    for t in ((-b - disc) / (2 * a), (-b + disc) / (2 * a)):
        z = o[:, 2] + t * d[:, 2]
        ok = (b * b - 4 * a * c >= 0) & (t > 1e-9) & (z >= 0) & (z <= 1)
        best = np.where(ok & (t < best), t, best)
    return best


def _tube_truth(cam, size):
    """The tube's visible lines in pixels: both rims (ray-cast visibility) and the two silhouette
    generators, through the tangent points of the eye's lines to the unit circle."""
    th = np.linspace(0, 2 * np.pi, 20000)
    eye = np.asarray(cam.eye, float)
    lines = []
    for z in (0.0, 1.0):
        P = np.stack([np.cos(th), np.sin(th), np.full_like(th, z)], -1)
        d = P - eye
        vis = _tube_hit(np.repeat(eye[None], len(P), 0), d) >= 1 - 1e-7
        lines += _runs(cam.project(P, size), vis)
    rho, phi = np.hypot(eye[0], eye[1]), np.arctan2(eye[1], eye[0])
    gens = []
    for s in (-1, 1):
        a = phi + s * np.arccos(1 / rho)
        G = np.stack([np.full(400, np.cos(a)), np.full(400, np.sin(a)), np.linspace(0, 1, 400)], -1)
        gens.append(cam.project(G, size))
    return lines, gens


def test_boundary_crossings_sit_on_the_rim(renderer, tmp_path):
    """Where a surface simply ends the G-buffer knows only which pixel centres it covers; the
    pieces pass puts the crossing on the boundary curve itself (typically to a hundredth of a
    pixel), not halfway between the centres (up to half a pixel off).  Where the curve passes
    beyond the uncovered centre (the mesh's chord lies inside it by up to the tessellation
    tolerance) the crossing stays at that centre, hence the 95th percentile's bound."""
    from scipy.spatial import cKDTree

    size = (512, 512)
    sc = _tube_scene(tmp_path)
    cam = renderer.prepare(sc, None, size)
    renderer.draw_gbuffer()
    renderer.draw_edges()
    cr = renderer.read_crossings()
    th = np.linspace(0, 2 * np.pi, 40000)
    rim = cam.project(np.stack([np.cos(th), np.sin(th), np.ones_like(th)], -1), size)
    _, gens = _tube_truth(cam, size)
    pts = []
    for a in "hv":
        r, c = np.nonzero((cr[f"kinds_{a}"] & 1) > 0)
        t = cr[f"t_{a}"][r, c]
        pts.append(np.stack([c + 0.5 + (t if a == "h" else 0), r + 0.5 + (t if a == "v" else 0)], -1))
    P = np.vstack(pts)
    d, _ = cKDTree(rim).query(P)
    dg, _ = cKDTree(np.vstack(gens)).query(P)
    on_rim = (d < 1.5) & (dg > 3.0)
    assert on_rim.sum() > 800
    assert np.median(d[on_rim]) <= 0.03, np.median(d[on_rim])
    assert np.percentile(d[on_rim], 95) <= 0.15, np.percentile(d[on_rim], 95)


def test_tube_strokes(renderer, tmp_path):
    size = (512, 512)
    sc = _tube_scene(tmp_path)
    cam = sc.resolved_camera(size)
    lines, gens = _tube_truth(cam, size)
    lines = lines + gens
    dark, w = _draw(renderer, sc, size)
    got = stroke_figures(dark, lines, w)
    ideal = stroke_figures(_ideal(lines, size, w), lines, w)
    assert _meets(ideal), ideal
    assert _meets(got), (got, "ideal", ideal)


def test_other_lines_crowd_a_scored_kind():
    """Scoring one kind's lines, the other kinds' lines still make the samples next to them
    crowded (a junction: the centroid there is the pair's), as when all lines are scored."""
    t = np.linspace(0.0, 1.0, 4000)[:, None]
    a = np.array([8.0, 30.3]) + t * np.array([80.0, 0.0])          # one kind, horizontal
    b = np.array([40.2, 8.0]) + t * np.array([0.0, 22.0])          # another, ending on it (a T)
    size, w = (96, 48), 3.0
    dark = ideal_stroke(np.vstack([a, b]), size, w)
    alone = stroke_figures(dark, [a[[0, -1]]], w)
    crowded = stroke_figures(dark, [a[[0, -1]]], w, others=[b[[0, -1]]])
    both = stroke_figures(dark, [a[[0, -1]], b[[0, -1]]], w)
    assert alone["centroid_p95_px"] > 0.05  # the T's ink pulls the centroid off the line
    assert crowded["centroid_p95_px"] < 0.02 and both["centroid_p95_px"] < 0.02
    assert crowded["n_samples"] < alone["n_samples"]


def test_hard_curvature_is_no_crease_stroke():
    """Normals turning 50 degrees a pixel between neighbours that turn 30 (a lip rolled within a
    few pixels) mark creases in the mask but draw no crease stroke; two planes meeting at 90
    degrees do both."""
    from gbuffer_npr import Camera
    from gbuffer_npr.gbuffer import GBuffer

    H, W = 8, 12
    cam = Camera(eye=(0, 0, 10), up=(0, 1, 0), projection="orthographic", ortho_height=2.0, near=1, far=20)
    depth = np.full((H, W), 9.0, np.float32)
    part = np.ones((H, W), np.uint32)

    def edges(angles):
        a = np.radians(np.asarray(angles, np.float32))[None, :].repeat(H, 0)
        n = np.stack([np.sin(a), np.zeros_like(a), np.cos(a)], -1).astype(np.float32)
        gb = GBuffer(depth, n, part, part, np.zeros((H, W, 2), np.float32), cam, (W, H))
        return detect_edges(gb, crease_angle=40.0)

    rolled = edges([-80, -80, -80, -80, -50, 0, 50, 80, 80, 80, 80, 80])
    rolled_cols = np.flatnonzero(rolled.crease.any(0))
    assert len(rolled_cols) > 0
    assert not np.any(rolled.crossings["kinds_h"] & 2)
    creased = edges(np.where(np.arange(W) < 6, -45.0, 45.0))
    assert creased.crease.any() and np.any(creased.crossings["kinds_h"] & 2)
    # a surface seen edge-on (n . v = 0.05) whose normal, turned toward the eye, flips across a
    # pixel: a crease in the mask, no stroke
    flip = edges([-60, -70, -80, -87, 87, 80, 70, 60, 60, 60, 60, 60])
    assert flip.crease[:, 3].any() and not np.any(flip.crossings["kinds_h"][:, 3] & 2)


def test_strokes_after_an_unlisted_edge_pass_match_the_frame(renderer):
    """The strokes read the crossings from a list that the frame's edge pass makes as it stores
    them; after `draw_edges` (which makes none) the renderer lists them itself: the same image."""
    from datapaths import DATA

    scene = load_scene(os.path.join(DATA, "newell_teapot_schneider1990.txt"))
    st = replace(scene.style, subpixel_lines=True, line_weights="two")
    framed = renderer.render(scene, None, (384, 384), st)
    renderer.draw_gbuffer()
    renderer.draw_edges(st.crease_angle)
    renderer.draw_composite(st)
    composed = renderer.read_image()
    d = np.abs(framed.astype(int) - composed.astype(int))
    dark = framed.min(-1) < 128
    assert dark.sum() > 2000  # the lines are there
    assert d.max() <= 1, (d.max(), (d > 1).sum())


def test_a_view_drawn_again_or_after_another_matches_pieces_found_anew(gl_ctx):
    """A renderer keeps the line pieces of the view it drew last; drawing that view again, or
    another view, or the first one after it, gives the image of pieces found anew."""
    from datapaths import DATA

    scene = load_scene(os.path.join(DATA, "newell_teapot_schneider1990.txt"))
    size = (320, 320)
    cam_a = scene.resolved_camera(size)
    cam_b = replace(cam_a, eye=tuple(np.asarray(cam_a.eye) * np.array([1.0, 1.0, -1.0])))
    def draw(r, cam):  # one mesh for every view (as the window keeps it), so only the view changes
        r.draw_frame(scene, cam, size, reuse_mesh=True)
        return r.read_image()

    views = (cam_a, cam_a, cam_b, cam_a)
    with Renderer(gl_ctx) as used:
        seen = [draw(used, c) for c in views]
    with Renderer(gl_ctx) as fresh:  # the same mesh, its pieces found anew for every frame
        for c, img in zip(views, seen):
            fresh._contour_key = None
            assert np.array_equal(img, draw(fresh, c))
    assert not np.array_equal(seen[0], seen[2])
