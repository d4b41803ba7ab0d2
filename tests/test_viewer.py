"""The preview window (`gbuffer-npr view`), run for real under Xvfb, and its camera/light math.

Window runs are subprocesses under `xvfb-run` (a virtual X server; llvmpipe draws through GLX).
Their screenshots are checked against the offscreen `render` of the same view (EGL, another
context and another tessellation), against analytic camera motion, and frame against frame.
"""
from __future__ import annotations

import itertools
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from scipy.ndimage import binary_dilation

from gbuffer_npr.camera import Camera
from gbuffer_npr.errors import InputError
from gbuffer_npr.loaders import load_default_scene, load_scene
from gbuffer_npr.loaders.json_scene import parse_scene
from gbuffer_npr.loaders.scene_writer import scene_to_document
from gbuffer_npr.scene import Light, Scene
from gbuffer_npr.camera_motion import light_from_screen, light_in_space, pan, trackball, turntable, zoom
from gbuffer_npr.viewer.input import parse_keys
from gbuffer_npr.viewer.tessellation import TessellationCache, needed_tolerance

XVFB = shutil.which("xvfb-run")
needs_xvfb = pytest.mark.skipif(XVFB is None, reason="xvfb-run missing: apt-get install xvfb xauth (.ci/run does)")
SIZE = (360, 270)
LINE_WIDTH = 7.6  # heavy lines 2 px at 270 rows (--line-width is in px at 1024 rows)


def read_png(path) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert img is not None, f"no PNG at {path}"
    return img[..., ::-1].astype(np.int16)  # RGB


def line_mask(img) -> np.ndarray:
    """Black line pixels: every channel dark (Gooch tones keep a channel above 140, highlights white)."""
    return img.max(axis=-1) < 90


def tolerant_iou(a: np.ndarray, b: np.ndarray, tol_px: int = 1) -> float:
    """IoU with a tolerance: a pixel of one mask within tol_px (8-neighbourhood) of the other
    counts as shared.  |B near A| / (|B| + |A not near B|); 1 for equal masks and for a 1 px shift."""
    st = np.ones((2 * tol_px + 1, 2 * tol_px + 1), bool)
    b_hit = b & binary_dilation(a, st)
    a_miss = a & ~binary_dilation(b, st)
    return float(b_hit.sum()) / max(float(b.sum() + a_miss.sum()), 1.0)


def run_view(tmp_path, *args, env=None, timeout=120):
    cmd = [sys.executable, "-m", "gbuffer_npr", "view", "--size", f"{SIZE[0]}x{SIZE[1]}", *args]
    if env is None:
        cmd = [XVFB, "-a", "-s", "-screen 0 1280x1024x24", *cmd]
    return subprocess.run(cmd, check=False, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=timeout)


def offscreen(scene_or_path, size=SIZE):
    from gbuffer_npr.render import render_image

    scene = scene_or_path if isinstance(scene_or_path, Scene) else load_scene(str(scene_or_path))
    return render_image(scene, None, size).astype(np.int16)


# ---------------------------------------------------------------------------- window runs
@pytest.fixture(scope="module")
def orbit_run(tmp_path_factory):
    """8 frames orbiting 1 degree per frame, every frame written, the view saved at the last."""
    if XVFB is None:
        pytest.skip("xvfb-run missing")
    d = tmp_path_factory.mktemp("orbit")
    p = run_view(d, "--frames", "8", "--orbit", "1", "--line-width", str(LINE_WIDTH), "--keys", "7:v",
                 "--view-file", str(d / "view.json"), "--screenshot", str(d / "f_{frame:02d}.png"),
                 "--stats", str(d / "stats.json"))
    assert p.returncode == 0, p.stderr
    return d, p


@needs_xvfb
def test_window_shows_the_model_with_lines_like_render(orbit_run):
    d, _ = orbit_run
    img = read_png(d / "f_07.png")
    bg = np.all(img == 255, axis=-1)
    assert 0.15 < 1 - bg.mean() < 0.8  # the teapot fills a good part of the frame, not all of it
    lines = line_mask(img)
    assert lines.sum() > 400  # black edge lines are drawn
    # lines lie on the model or its outline: within 2 px of a non-background pixel
    assert (lines & ~binary_dilation(~bg, iterations=2)).sum() == 0
    # the saved view renders offscreen (EGL, its own tessellation) to the same picture
    ref = offscreen(d / "view.json")
    diff = np.abs(img - ref).max(axis=-1)
    assert (diff > 24).mean() <= 0.01, f"{(diff > 24).mean():.4f} of pixels differ"


@needs_xvfb
def test_orbit_moves_the_eye_about_the_up_axis(orbit_run):
    d, _ = orbit_run
    scene = load_default_scene()
    start = scene.resolved_camera(SIZE)
    saved = load_scene(str(d / "view.json")).camera
    # frame 7 is the start view turned 7 degrees about +z through the target (eye to its right)
    a = np.radians(7.0)
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    t = np.asarray(start.target)
    np.testing.assert_allclose(saved.eye, t + Rz @ (np.asarray(start.eye) - t), atol=1e-9)
    np.testing.assert_allclose(saved.target, start.target, atol=1e-12)
    stats = json.loads((d / "stats.json").read_text())
    assert stats["frames"] == 8 and stats["tessellations"] == 1  # an orbit reuses the one mesh


@needs_xvfb
def test_orbit_lines_coherent_frame_to_frame(orbit_run):
    d, _ = orbit_run
    masks = [line_mask(read_png(d / f"f_{i:02d}.png")) for i in range(8)]
    ious = [tolerant_iou(a, b) for a, b in itertools.pairwise(masks)]
    assert min(ious) >= 0.9, ious
    # and the masks do change: the view really turns (2 px shifts far from the axis)
    assert tolerant_iou(masks[0], masks[7], tol_px=0) < 0.9


@needs_xvfb
def test_scripted_keys_toggle_lines_and_escape_exits_cleanly(tmp_path):
    # the interactive loop (no --frames): keys at frames 1..3, then escape closes the window
    p = run_view(tmp_path, "--line-width", str(LINE_WIDTH), "--keys", "1:l,2:l,2:m,2:v,3:.,3:v,3:escape",
                 "--view-file", str(tmp_path / "view.json"),
                 "--screenshot", str(tmp_path / "k_{frame}.png"), "--stats", str(tmp_path / "stats.json"))
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    frames = [read_png(tmp_path / f"k_{i}.png") for i in range(3)]
    assert not (tmp_path / "k_3.png").exists()  # escape closed the window before frame 3
    assert json.loads((tmp_path / "stats.json").read_text())["frames"] == 3
    on, off, again = (int(line_mask(f).sum()) for f in frames)
    assert on > 400 and again > 400 and off == 0
    np.testing.assert_array_equal(frames[0], frames[2])
    # m switched to "move viewpoint": the light is now fixed in the scene, pointing where it did
    saved = load_scene(str(tmp_path / "view.json"))
    assert saved.light.space == "world"
    # . raised the crease angle 5 degrees, saved (the second v) under the Style field's name
    assert saved.style.crease_angle == load_default_scene().style.crease_angle + 5.0
    assert "crease_angle" in json.loads((tmp_path / "view.json").read_text())["style"]
    np.testing.assert_allclose(saved.light.view_direction(saved.camera), np.array([1.0, 1.0, 0.0]) / np.sqrt(2),
                               atol=1e-12)
    # with lines off the window shows what `render --lines ''` shows
    scene = load_default_scene()
    from dataclasses import replace

    scene.style = replace(scene.style, lines=())
    ref = offscreen(scene)
    assert (np.abs(frames[1] - ref).max(axis=-1) > 24).mean() <= 0.01


def test_no_display_exits_3_with_how_to_get_a_window(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    p = run_view(tmp_path, "--frames", "1", env=env, timeout=60)
    assert p.returncode == 3
    err = p.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "DISPLAY" in err and "xvfb-run" in err


# ---------------------------------------------------------------------------- motion, no window
def _cam():
    return Camera(eye=(4.0, -3.0, 2.0), target=(0.1, 0.2, 0.3), up=(0.0, 0.0, 1.0))


def test_turntable_full_turn_and_elevation_clamp():
    c = _cam()
    d0 = np.linalg.norm(np.subtract(c.eye, c.target))
    x = c
    for _ in range(36):
        x = turntable(x, 10.0)
    np.testing.assert_allclose(x.eye, c.eye, atol=1e-9)
    up = turntable(c, 0.0, -500.0)  # dragging far up stops 1 degree short of the pole
    e = np.subtract(up.eye, up.target)
    assert np.isclose(np.linalg.norm(e), d0)
    assert np.isclose(np.degrees(np.arcsin(e[2] / np.linalg.norm(e))), 89.0)


def test_trackball_turns_the_model_under_the_cursor():
    c = _cam()
    x = trackball(c, 30.0, 0.0)  # drag right
    # the model turns +30 degrees about the view's up axis, so the world point half a unit in
    # front of the target (toward the eye) is seen sin(30) * 0.5 to the right of the target
    p = np.asarray(c.target) + 0.5 * np.asarray(c.rotation[2])
    pv = x.to_view(p) - x.to_view(x.target)
    np.testing.assert_allclose(pv, (0.5 * np.sin(np.radians(30.0)), 0.0, 0.5 * np.cos(np.radians(30.0))), atol=1e-9)
    y = trackball(c, 0.0, 30.0)  # drag down: the front point goes down
    pv = y.to_view(p) - y.to_view(y.target)
    np.testing.assert_allclose(pv, (0.0, -0.5 * np.sin(np.radians(30.0)), 0.5 * np.cos(np.radians(30.0))), atol=1e-9)
    # distance kept, up stays orthogonal to the gaze
    assert np.isclose(np.linalg.norm(np.subtract(x.eye, x.target)), np.linalg.norm(np.subtract(c.eye, c.target)))
    assert abs(np.dot(x.rotation[1], np.asarray(x.up))) > 0.999


def test_zoom_and_pan():
    c = _cam()
    z = zoom(c, 0.5)
    assert np.isclose(np.linalg.norm(np.subtract(z.eye, z.target)), 0.5 * np.linalg.norm(np.subtract(c.eye, c.target)))
    H = 300
    p = pan(c, 10.0, 0.0, H)
    # the target's old position now projects 10 px to the right of the image centre
    px = p.project(c.target, (400, H))
    np.testing.assert_allclose(px, (210.0, 150.0), atol=1e-9)


def test_light_modes_keep_the_picture_when_switching():
    c = _cam()
    lv = Light(direction=(1.0, 1.0, 0.0), space="view")
    lw = light_in_space(lv, "world", c)
    np.testing.assert_allclose(lw.view_direction(c), lv.view_direction(c), atol=1e-12)
    np.testing.assert_allclose(light_in_space(lw, "view", c).direction, lv.direction, atol=1e-12)
    # object mode: a view light is unchanged by any camera motion; viewpoint mode: a world light
    # seen from an orbited camera turns against the orbit
    c2 = turntable(c, 40.0)
    np.testing.assert_allclose(lv.view_direction(c2), lv.view_direction(c))
    assert np.dot(lw.view_direction(c2), lw.view_direction(c)) < np.cos(np.radians(20))


def test_light_from_screen_sphere():
    np.testing.assert_allclose(light_from_screen(200, 150, (400, 300)), (0, 0, 1))  # centre: toward the eye
    np.testing.assert_allclose(light_from_screen(400, 0, (400, 300)), np.array([200, 150, 0]) / 250)  # rim
    d = light_from_screen(250, 100, (400, 300))
    assert np.isclose(np.linalg.norm(d), 1) and d[0] > 0 and d[1] > 0 and d[2] > 0


def test_parse_keys():
    ks = parse_keys("l, 5:s,shift+b,B,12:escape,[")
    assert [(k.frame, k.name, k.shift) for k in ks] == [(0, "l", False), (5, "s", False), (0, "b", True),
                                                        (0, "b", True), (12, "escape", False), (0, "[", False)]
    for bad in ("nokey", "x:l", "-1:l"):
        with pytest.raises(InputError):
            parse_keys(bad)


def test_saved_scene_document_round_trips():
    scene = load_default_scene()
    cam = scene.resolved_camera((300, 200))
    light = Light(direction=(0.2, 0.9, 0.1), space="world")
    from dataclasses import replace

    style = replace(scene.style, shading="phong", lines=("contour",), line_weights="depth", gooch_b=0.55)
    doc = json.loads(json.dumps(scene_to_document(scene, cam, light, style, (0.9, 0.9, 0.8))))
    back = parse_scene(doc, "saved.json")
    assert back.camera == cam and back.style == style and back.light.space == "world"
    np.testing.assert_allclose(back.light.direction, light.direction, atol=1e-15)
    assert back.background == (0.9, 0.9, 0.8)
    u = np.linspace(0, 1, 7)
    U, V = np.meshgrid(u, u, indexing="ij")
    for a, b in zip(scene.surfaces, back.surfaces):
        np.testing.assert_allclose(a.evaluate(U, V), b.evaluate(U, V), atol=1e-12)


def test_tessellation_follows_zoom_in_the_background():
    scene = load_default_scene()
    size = (320, 240)
    cam = scene.resolved_camera(size)
    cache = TessellationCache(scene, tol_px=0.5)
    assert cache.update(cam, size)  # the first mesh is made at once
    first, tol0 = cache.entry, cache.tol_world
    assert np.isclose(tol0, needed_tolerance(scene, cam, size, 0.5))
    assert not cache.update(turntable(cam, 90.0), size) and not cache.pending  # orbiting: same mesh
    def ratio(c):
        return tol0 / needed_tolerance(scene, c, size, 0.5)

    small, near = zoom(cam, 0.97), zoom(cam, 0.7)
    assert 1.0 < ratio(small) < 1.5 and ratio(near) > 1.5
    assert not cache.update(small, size) and not cache.pending  # within the factor: same mesh
    cache.update(near, size)
    assert cache.pending and cache.entry is first  # the frame goes on with the old mesh
    assert cache.update(near, size, block=True)
    assert cache.tol_world < tol0 / 1.5 and cache.entry.mesh.n_triangles > first.mesh.n_triangles
    cache.close()


@needs_xvfb
def test_motion_scale_moving_frames_then_full_resolution_at_rest(tmp_path):
    # frames 1..3 move (drawn at half resolution, stretched); the last frame is the final picture
    p = run_view(tmp_path, "--frames", "4", "--orbit", "2", "--motion-scale", "2", "--line-width", str(LINE_WIDTH),
                 "--keys", "3:v", "--view-file", str(tmp_path / "view.json"), "--screenshot", str(tmp_path / "m.png"),
                 "--stats", str(tmp_path / "stats.json"))
    assert p.returncode == 0, p.stderr
    assert json.loads((tmp_path / "stats.json").read_text())["moving"] == [False, True, True, False]
    img = read_png(tmp_path / "m.png")
    ref = offscreen(tmp_path / "view.json")
    assert img.shape == ref.shape
    assert (np.abs(img - ref).max(axis=-1) > 24).mean() <= 0.01


def test_window_mesh_meets_the_pixel_tolerance_from_every_orbit_view():
    """The window's one mesh (per-point bound: a point is never nearer than d - |P - c|) measured
    against the surface: every triangle's chordal error, in pixels at its own depth, stays under
    the tolerance for eye positions all around the orbit and above/below it."""
    scene = load_default_scene()
    size = (640, 480)
    cam = scene.resolved_camera(size)
    cache = TessellationCache(scene, tol_px=0.5)
    cache.update(cam, size)
    mesh = cache.entry.mesh
    g = np.linspace(0, 1, 6)
    b1, b2 = np.meshgrid(g, g, indexing="ij")
    keep = b1 + b2 <= 1
    bary = np.stack([1 - b1[keep] - b2[keep], b1[keep], b2[keep]], -1)
    tri = mesh.triangles.astype(np.int64)
    sid = mesh.surface[tri[:, 0]]
    err = np.zeros(len(tri))
    for k, s in enumerate(scene.surfaces):
        sel = np.nonzero(sid == k + 1)[0]
        uv = np.einsum("kj,tjc->tkc", bary, mesh.uv[tri[sel]])
        lin = np.einsum("kj,tjc->tkc", bary, mesh.positions[tri[sel]])
        err[sel] = np.linalg.norm(s.evaluate(uv[..., 0], uv[..., 1]) - lin, axis=-1).max(axis=1)
    centroid = mesh.positions[tri].mean(axis=1)
    worst = 0.0
    for yaw, pitch in itertools.product(range(0, 360, 30), (-60.0, 0.0, 60.0)):
        c = scene.resolved_camera(size, turntable(cam, float(yaw), pitch))
        depth = -c.to_view(mesh.positions[tri])[..., 2].min(axis=1)
        ahead = depth > 0
        px = err[ahead] / c.pixel_size_at(depth[ahead], size[1])
        worst = max(worst, float(px.max()))
    assert worst <= 0.5, worst
    assert worst >= 0.05  # and not absurdly fine: the bound follows the view
    cache.close()
