"""The scene writer (`gbuffer_npr.loaders.scene_writer`): what it writes, `parse_scene` reads back
to the same surfaces, camera, light, background and style."""
from __future__ import annotations

import json
import os
from dataclasses import replace

import numpy as np
import pytest

from gbuffer_npr.camera import Camera
from gbuffer_npr.errors import InputError
from gbuffer_npr.loaders import load_default_scene, load_scene
from gbuffer_npr.loaders.json_scene import parse_scene
from gbuffer_npr.loaders.scene_writer import scene_to_document
from gbuffer_npr.scene import Light

TORUS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "cases", "torus.json")


def round_trip(scene, **view):
    doc = json.loads(json.dumps(scene_to_document(scene, **view)))  # through JSON text, as a file is
    return doc, parse_scene(doc, "written.json")


def assert_same_parts(a, b):
    assert [p.name for p in a.parts] == [p.name for p in b.parts]
    assert [p.material for p in a.parts] == [p.material for p in b.parts]
    assert len(a.surfaces) == len(b.surfaces)
    for s, t in zip(a.surfaces, b.surfaces):
        assert (s.degree_u, s.degree_v) == (t.degree_u, t.degree_v)
        for name in ("knots_u", "knots_v", "control_points", "weights"):
            np.testing.assert_array_equal(getattr(s, name), getattr(t, name), err_msg=name)


def assert_same_light(a, b):
    """Equal up to the reader's renormalisation of the (already unit) direction: an ulp."""
    assert a.space == b.space
    np.testing.assert_allclose(a.direction, b.direction, rtol=0, atol=1e-15)


@pytest.mark.parametrize("which", ["teapot", "torus"])
def test_scene_round_trips_through_the_writer(which):
    scene = load_default_scene() if which == "teapot" else load_scene(TORUS)
    camera = scene.camera or scene.resolved_camera((400, 300))
    doc, back = round_trip(scene, camera=camera, light=scene.light, style=scene.style, background=scene.background)
    assert_same_parts(scene, back)
    assert back.camera == camera
    assert_same_light(back.light, scene.light)
    assert back.style == scene.style
    assert back.background == tuple(scene.background)
    assert list(doc) == ["format", "version", "camera", "light", "background", "style", "parts"]


def test_rational_weights_are_written_and_unit_weights_left_out():
    torus = load_scene(TORUS)
    assert any(not np.all(s.weights == 1.0) for s in torus.surfaces)
    doc = scene_to_document(torus)
    assert all("weights" in sd for p in doc["parts"] for sd in p["surfaces"])
    teapot = scene_to_document(load_default_scene())
    assert not any("weights" in sd for p in teapot["parts"] for sd in p["surfaces"])


def test_a_view_left_out_reads_back_as_the_defaults():
    scene = load_scene(TORUS)
    doc, back = round_trip(scene)
    assert list(doc) == ["format", "version", "parts"]
    assert back.camera is None and back.background == (1.0, 1.0, 1.0)
    assert_same_light(back.light, Light())
    assert_same_parts(scene, back)


def test_orthographic_camera_world_light_and_style_round_trip():
    scene = load_default_scene()
    cam = Camera(eye=(3.0, -4.0, 2.0), target=(0.0, 0.0, 0.5), up=(0.0, 0.0, 1.0), projection="orthographic",
                 ortho_height=4.5, near=0.25, far=40.0)
    light = Light(direction=(0.2, 0.9, 0.1), space="world")
    style = replace(scene.style, shading="phong", lines=("contour",), line_weights="depth", gooch_b=0.55)
    _, back = round_trip(scene, camera=cam, light=light, style=style, background=(0.9, 0.9, 0.8))
    assert back.camera == cam and back.style == style
    assert_same_light(back.light, light)
    assert back.background == (0.9, 0.9, 0.8)


def test_crease_angle_is_written_as_crease_angle_and_read_under_both_names():
    scene = load_default_scene()
    style = replace(scene.style, crease_angle=25.0)
    doc, back = round_trip(scene, style=style)
    assert doc["style"]["crease_angle"] == 25.0 and "crease_angle_deg" not in doc["style"]
    assert back.style.crease_angle == 25.0
    old = dict(doc["style"])
    old["crease_angle_deg"] = old.pop("crease_angle")
    assert parse_scene({**doc, "style": old}, "old.json").style == style
    with pytest.raises(InputError, match="'crease_angle' and 'crease_angle_deg' name the same field"):
        parse_scene({**doc, "style": {**doc["style"], "crease_angle_deg": 25.0}}, "both.json")
    with pytest.raises(InputError, match=r"both.json, style: style crease_angle must be in \(0, 180\) degrees"):
        parse_scene({**doc, "style": {"crease_angle_deg": 180}}, "both.json")
