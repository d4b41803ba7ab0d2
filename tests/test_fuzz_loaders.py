"""Loaders fuzzed with hypothesis: whatever the bytes, only the project's InputError comes out.

Seeds are real files (the bundled Newell teapot, the Newell teaspoon, a `.bpt` copy of the
teapot) and JSON scenes of exact NURBS; mutations are random truncation, byte flips, numbers
replaced by huge, NaN, infinite or wrongly typed tokens, lines deleted or repeated (wrong counts),
and for JSON structural edits (a value anywhere replaced by a random JSON value, keys removed or
added, deep nesting).  A file that loads must give finite points and normals and a camera.

The default run is derandomised (the same few hundred examples every time, ~10 s); the test
marked slow runs thousands of fresh random ones (`pytest -m slow tests/test_fuzz_loaders.py`).
"""
from __future__ import annotations

import json
import os
import re
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gbuffer_npr.errors import InputError
from gbuffer_npr.loaders import default_scene_path, load_scene
from gbuffer_npr.loaders.common import DegenerateSurfaceWarning

from hard_cases.scenes import bpt_text, plane, scene_doc, sphere, torus

HERE = os.path.dirname(__file__)
TEASPOON = os.path.join(HERE, "hard_cases", "data", "newell_teaspoon_schneider1990.txt")


def _seed_files() -> dict:
    from gbuffer_npr.loaders import load_scene as _load

    teapot = _load(default_scene_path())
    nets = [s.control_points for s in teapot.surfaces]
    doc = scene_doc({"ball": [sphere()], "ring": [torus(center=(0, 0, -1))],
                     "floor": [plane((-3, -3, -1.5), (6, 0, 0), (0, 6, 0), degree=2)]},
                    camera={"projection": "perspective", "eye": [4, 3, 2], "target": [0, 0, 0],
                            "up": [0, 0, 1], "fov_y_deg": 35})
    doc["style"] = {"shading": "gooch", "line_weights": "two", "crease_angle": 40, "lines": ["contour"]}
    ortho = scene_doc({"ball": [sphere(radius=2)]},
                      camera={"projection": "orthographic", "eye": [0, -5, 0], "target": [0, 0, 0],
                              "up": [0, 0, 1], "ortho_height": 5, "near": 0.5, "far": 20})
    with open(default_scene_path(), "rb") as f:
        newell = f.read()
    with open(TEASPOON, "rb") as f:
        spoon = f.read()
    return {
        "json": [json.dumps(doc, indent=1).encode(), json.dumps(ortho).encode()],
        "bpt": [bpt_text(nets).encode(), bpt_text(nets[:3]).encode()],
        "txt": [newell, spoon],
    }


SEEDS = _seed_files()
EVIL_TOKENS = [b"1e308", b"-1e308", b"1e999", b"-1e999", b"NaN", b"Infinity", b"-Infinity", b"nan", b"inf",
               b"-inf", b"0", b"-0", b"-1", b"1e-320", b"99999999999999999999999999", b"4294967296",
               b"\"x\"", b"null", b"true", b"[]", b"{}", b"[[[[[[[[", b"]]]]", b"0x10", b"1_000", b"\xff\xfe",
               b"", b" ", b"\n", b"1e15", b"1e16", b"-2147483649"]
NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


# ---------------------------------------------------------------------------- the oracle
def assert_loads_or_input_error(path: str) -> None:
    """load_scene(path) either gives a usable scene or raises InputError with one line naming path.

    Any other exception (or a numpy overflow/invalid-value warning) fails the test.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        warnings.simplefilter("ignore", DegenerateSurfaceWarning)
        try:
            scene = load_scene(path)
        except InputError as e:
            msg = str(e)
            assert "\n" not in msg and "\r" not in msg, f"message is not one line: {msg!r}"
            assert path in msg, f"message does not name the file: {msg!r}"
            assert len(msg) < 400, f"message too long ({len(msg)} chars): {msg[:200]!r}..."
            return
        assert scene.surfaces, "a scene with no surface loaded without error"
        lo, hi = scene.bounds()
        assert np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))
        for s in scene.surfaces:
            (u0, u1), (v0, v1) = s.domain
            uu, vv = np.meshgrid(np.linspace(u0, u1, 5), np.linspace(v0, v1, 5), indexing="ij")
            P = s.evaluate(uu, vv)
            N = s.normals(uu, vv)
            assert np.all(np.isfinite(P)), f"{s.where}: non-finite point"
            assert np.all(np.isfinite(N)), f"{s.where}: non-finite normal"
            assert np.allclose(np.linalg.norm(N, axis=-1), 1.0), f"{s.where}: normal not unit"
        cam = scene.resolved_camera((64, 48))
        assert 0 < cam.near < cam.far < np.inf


# ---------------------------------------------------------------------------- byte mutations
@st.composite
def mutated_bytes(draw, fmt: str):
    data = draw(st.sampled_from(SEEDS[fmt]))
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["truncate", "flip", "token", "token", "line", "count"]))
        if not data:
            break
        if op == "truncate":
            data = data[: draw(st.integers(0, len(data) - 1))]
        elif op == "flip":
            b = bytearray(data)
            for _ in range(draw(st.integers(1, 6))):
                b[draw(st.integers(0, len(b) - 1))] = draw(st.integers(0, 255))
            data = bytes(b)
        elif op in ("token", "count"):
            spans = [m.span() for m in NUMBER.finditer(data)]
            if not spans:
                continue
            # "count": the first numbers of the file are the counts (patches, vertices, degrees)
            k = draw(st.integers(0, min(len(spans) - 1, 3) if op == "count" else len(spans) - 1))
            a, b_ = spans[k]
            if op == "count":
                old = float(data[a:b_])
                old = int(old) if abs(old) < 1e12 else 7
                tok = str(draw(st.sampled_from([old + 1, old - 1, 0, 2 * old, old * 1000, -old, 10**9]))).encode()
            else:
                tok = draw(st.sampled_from(EVIL_TOKENS))
            data = data[:a] + tok + data[b_:]
        else:
            lines = data.split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            if draw(st.booleans()):
                del lines[i]
            else:
                lines.insert(i, lines[i])
            data = b"\n".join(lines)
    return data


def _write(tmp_dir, data: bytes, ext: str) -> str:
    path = os.path.join(str(tmp_dir), f"fuzz.{ext}")
    with open(path, "wb") as f:
        f.write(data)
    return path


FAST = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SLOW = settings(max_examples=2500, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                         HealthCheck.data_too_large])


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@pytest.mark.parametrize("fmt", ["json", "bpt", "txt"])
@FAST
@given(data=st.data())
def test_byte_mutations_raise_only_input_error(fuzz_dir, fmt, data):
    assert_loads_or_input_error(_write(fuzz_dir, data.draw(mutated_bytes(fmt)), fmt))


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["json", "bpt", "txt"])
@SLOW
@given(data=st.data())
def test_byte_mutations_many(fuzz_dir, fmt, data):
    assert_loads_or_input_error(_write(fuzz_dir, data.draw(mutated_bytes(fmt)), fmt))


# ---------------------------------------------------------------------------- JSON structure
JSON_SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**30), 10**30), st.sampled_from([10**400, -(10**400), 2**63, 0, 1, -1]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e308, -1e308, 5e-324, 1e16, 1e-16]),
    st.text(max_size=8), st.sampled_from(["perspective", "orthographic", "matte", "metal", "view", "world", "gooch"]))
JSON_VALUES = st.recursive(JSON_SCALARS, lambda c: st.lists(c, max_size=5) | st.dictionaries(st.text(max_size=6), c, max_size=4),
                           max_leaves=20)


def _paths(doc, prefix=()):
    """Every path (tuple of keys / indices) into a JSON document."""
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, prefix + (i,))
    return out


def _get(doc, path):
    for k in path:
        doc = doc[k]
    return doc


@st.composite
def mutated_json(draw):
    doc = json.loads(draw(st.sampled_from(SEEDS["json"])))
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        path = draw(st.sampled_from(paths[1:]))
        parent, key = _get(doc, path[:-1]), path[-1]
        op = draw(st.sampled_from(["replace", "replace", "delete", "add_key", "grow", "shrink", "nest"]))
        if op == "replace":
            parent[key] = draw(JSON_VALUES)
        elif op == "delete":
            del parent[key]
        elif op == "add_key" and isinstance(parent, dict):
            parent[draw(st.text(max_size=6))] = draw(JSON_VALUES)
        elif op == "grow" and isinstance(parent, list):
            parent.insert(key, parent[key])  # one element too many: wrong counts
        elif op == "shrink" and isinstance(parent, list) and len(parent) > 1:
            del parent[draw(st.integers(0, len(parent) - 1))]
        elif op == "nest":
            v = parent[key]
            for _ in range(draw(st.integers(1, 50))):
                v = [v]
            parent[key] = v
    return json.dumps(doc, allow_nan=True).encode()


@FAST
@given(blob=mutated_json())
def test_json_structure_mutations_raise_only_input_error(fuzz_dir, blob):
    assert_loads_or_input_error(_write(fuzz_dir, blob, "json"))


@pytest.mark.slow
@SLOW
@given(blob=mutated_json())
def test_json_structure_mutations_many(fuzz_dir, blob):
    assert_loads_or_input_error(_write(fuzz_dir, blob, "json"))


# ---------------------------------------------------------------------------- targeted cases
@pytest.mark.parametrize("text", [
    "[" * 100_000 + "]" * 100_000,  # deeper than the interpreter's recursion limit
    '{"parts": ' + "[" * 5000 + "]" * 5000 + "}",
    '{"format": "gbuffer-npr-scene", "parts": [{"surfaces": [' + "{" * 3000 + "}" * 3000 + "]}]}",
    "",
    "\x00" * 64,
    '{"parts": [{"surfaces": [{"degree_u": 1e400}]}]}',
    '{"parts": [{"surfaces": [{"degree_u": 99999999999999999999999, "degree_v": 1, "knots_u": [], '
    '"knots_v": [], "control_points": []}]}]}',
])
def test_json_pathological_documents(fuzz_dir, text):
    path = _write(fuzz_dir, text.encode(), "json")
    with pytest.raises(InputError) as e:
        load_scene(path)
    assert path in str(e.value) and "\n" not in str(e.value)


def test_huge_declared_counts_fail_fast_without_allocating(fuzz_dir):
    """A header declaring a billion patches or vertices must not allocate for them."""
    for ext, text in [("bpt", "1000000\n3 3\n0 0 0\n"),
                      ("txt", "title\n16000000 1 1000000 1000000\n1 0 0 0\n2 1 0 0\n3 0 1 0\n")]:
        path = _write(fuzz_dir, text.encode(), ext)
        with pytest.raises(InputError, match="end of file|declares|expected"):
            load_scene(path)


def test_all_degenerate_scene_is_an_input_error(fuzz_dir):
    """Every surface collapsed to a point: a clear error, not an empty scene that breaks later."""
    text = bpt_text([np.full((4, 4, 3), 0.5)])
    path = _write(fuzz_dir, text.encode(), "bpt")
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        with pytest.raises(InputError, match="no usable"):
            load_scene(path)
    doc = scene_doc({"p": [sphere()]})
    doc["parts"][0]["surfaces"][0]["control_points"] = np.full((9, 5, 3), 2.0).tolist()
    path = _write(fuzz_dir, json.dumps(doc).encode(), "json")
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        with pytest.raises(InputError, match="no usable"):
            load_scene(path)


@pytest.mark.parametrize("field,value,match", [
    ("control_points", 1e300, "beyond the supported"),
    ("weights", 1e300, "outside the supported range"),
    ("weights", 1e-300, "outside the supported range"),
    ("knots_u", 1e300, "magnitude"),
])
def test_finite_but_unrepresentable_magnitudes_are_refused(fuzz_dir, field, value, match):
    """Finite numbers whose products overflow float64 (or whose squares overflow float32 on the
    GPU) are refused with the surface named, instead of giving inf/NaN points later."""
    doc = scene_doc({"p": [sphere()]})
    sd = doc["parts"][0]["surfaces"][0]
    if field == "control_points":
        sd["control_points"][3][2][0] = value
    elif field == "weights":
        sd["weights"][4][1] = value
    else:
        sd["knots_u"][-1] = value
        sd["knots_u"][-2] = value
        sd["knots_u"][-3] = value
    path = _write(fuzz_dir, json.dumps(doc).encode(), "json")
    with pytest.raises(InputError, match=match) as e:
        load_scene(path)
    assert "surface 1" in str(e.value) and path in str(e.value)
