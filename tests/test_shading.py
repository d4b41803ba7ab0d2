"""The composite's tone models against the numpy formulas of Gooch 1998 (gbuffer_npr/shading.py),
on real renders of an exact NURBS sphere."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hard_cases.scenes import sphere

from gbuffer_npr import Camera, Light, Material, Part, Scene, Style
from gbuffer_npr.render import Renderer
from gbuffer_npr.shading import diffuse_tone, gooch_tone, two_light_tone

SIZE = (160, 128)
KD = (0.7, 0.5, 0.3)


def ball(light=Light((1.0, 1.0, 0.0), "view"), material=None, style=None):
    return Scene(parts=[Part("ball", [sphere()], material or Material("matte", KD))], light=light,
                 style=style or Style(lines=(), highlights=False))


@pytest.fixture(scope="module")
def renderer(gl_ctx):
    r = Renderer(gl_ctx)
    yield r
    r.release()


def render(renderer, scene, camera=Camera(eye=(4.0, 3.0, 2.0), fov_y_deg=35), style=None):
    img = renderer.render(scene, camera, SIZE, style)
    return img, renderer.read_gbuffer()


def ndotl(gb, scene):
    lv = scene.light.view_direction(gb.camera)
    return gb.normal @ (lv / np.linalg.norm(lv))


@pytest.mark.parametrize("mode,formula", [("gooch", gooch_tone), ("two-light", two_light_tone)])
def test_tone_matches_the_formula(renderer, mode, formula):
    sc = ball(style=Style(shading=mode, lines=(), highlights=False))
    img, gb = render(renderer, sc)
    fg = gb.id > 0
    exact = gooch_tone(ndotl(gb, sc)[fg], KD)  # the tone model itself (two-light must equal it)
    assert np.allclose(formula(ndotl(gb, sc)[fg], KD), exact, atol=1e-12)
    err = np.abs(img[fg].astype(float) - np.clip(exact, 0, 1) * 255)
    assert err.max() <= 1.0 + 1e-9, err.max()  # within 1/255 (one 8-bit level, rounding)


def test_diffuse_baseline_matches(renderer):
    sc = ball(style=Style(shading="diffuse", lines=(), highlights=False))
    img, gb = render(renderer, sc)
    fg = gb.id > 0
    exact = np.clip(diffuse_tone(ndotl(gb, sc)[fg], KD), 0, 1) * 255
    assert np.abs(img[fg] - exact).max() <= 1.0 + 1e-9


def test_warm_side_faces_the_light(renderer):
    sc = ball()
    img, gb = render(renderer, sc)
    nl = ndotl(gb, sc)
    fg = gb.id > 0
    warmth = img[..., 0].astype(float) + img[..., 1] - 2.0 * img[..., 2]  # yellow minus blue
    lit, dark = fg & (nl > 0.5), fg & (nl < -0.5)
    assert lit.sum() > 100 and dark.sum() > 100
    assert warmth[lit].min() > warmth[dark].max()


def test_white_phong_highlight(renderer):
    sc = ball(style=Style(shading="gooch", lines=(), highlights=True, shininess=40))
    img, gb = render(renderer, sc)
    fg = gb.id > 0
    assert img[fg].min(axis=-1).max() >= 250  # a white spot
    plain, _ = render(renderer, ball())
    assert np.mean(np.any(img != plain, axis=-1)[fg]) < 0.2  # only near the highlight


def _warm_direction(img, gb):
    fg = gb.id > 0
    warmth = img[..., 0].astype(float) + img[..., 1] - 2.0 * img[..., 2]
    r, c = np.nonzero(fg)
    w = warmth[r, c] - warmth[r, c].mean()
    v = np.array([np.sum(w * (c - c.mean())), -np.sum(w * (r - r.mean()))])  # x right, y up
    return v / np.linalg.norm(v)


def test_view_space_light_follows_the_camera(renderer):
    cams = [Camera(eye=(4.0, 3.0, 2.0), fov_y_deg=35), Camera(eye=(-4.0, 3.0, 1.0), fov_y_deg=35)]
    view = [_warm_direction(*render(renderer, ball(Light((1.0, 1.0, 0.0), "view")), c)) for c in cams]
    world = [_warm_direction(*render(renderer, ball(Light((1.0, 1.0, 0.0), "world")), c)) for c in cams]
    # light (1, 1, 0) in view space: warm toward the upper right of the image from every camera
    for v in view:
        assert v @ (np.array([1.0, 1.0]) / np.sqrt(2)) > 0.95
    assert view[0] @ view[1] > 0.99
    assert world[0] @ world[1] < 0.9  # fixed in the scene: the warm side moves in the image


def test_metal_bands(renderer):
    sc = ball(material=Material("metal", (0.6, 0.6, 0.6)), style=Style(lines=(), highlights=False))
    img, gb = render(renderer, sc)
    fg = gb.id > 0
    grey = img[fg].astype(int)
    assert np.abs(grey[:, 0] - grey[:, 2]).max() <= 1  # achromatic stripes
    assert grey.max() >= 240  # the stripe nearest the light is white (linear between centres)
    assert np.mean(grey[:, 0] <= 128) > 0.3  # the others in [0, 0.5]
    other = render(renderer, sc, style=replace(sc.style, metal_seed=99))[0]
    assert np.any(other[fg] != img[fg])  # the stripes are the seeded random ones
