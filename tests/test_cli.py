"""The command line as a user meets it: values after a space, --out formats and folders, messages,
defaults said in --help, the automatic up, and check's undefined figures.

Commands run in-process through `gbuffer_npr.cli.main` on the session's EGL context (gl_ctx).
"""
from __future__ import annotations

import json
import os
import warnings
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

import gbuffer_npr as npr
from gbuffer_npr import cli
from gbuffer_npr.camera import Camera
from gbuffer_npr.errors import InputError
from gbuffer_npr.io import read_npz, read_tiff_pages, write_png

from datapaths import CASES, DATA

SPHERE = os.path.join(CASES, "sphere.json")
TORUS = os.path.join(CASES, "torus.json")
HAMMER = os.path.join(DATA, "occt_hammer.iges")
CUBE = os.path.join(DATA, "igesio_single_rounded_cube.igs")
SMALL = ["--size", "48x40"]


@pytest.fixture
def run(gl_ctx, monkeypatch, capsys):
    """run(*argv) -> (exit status, stdout, stderr) of one command on the shared GL context."""
    import gbuffer_npr.gl

    monkeypatch.setattr(gbuffer_npr.gl, "create_context", lambda *a, **k: gl_ctx)

    def go(*argv):
        capsys.readouterr()
        rc = cli.main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return rc, out, err

    return go


def _one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("gbuffer-npr: ") and lines[0].count("gbuffer-npr") == 1, err
    return lines[0]


# ---------------------------------------------------------------------------- values with a minus
def test_join_minus_values():
    j = cli.join_minus_values
    assert j(["render", "--eye", "-2,6,1", "--size", "-3x4"]) == ["render", "--eye=-2,6,1", "--size=-3x4"]
    assert j(["--line-width", "-1", "--orbit", "-.5", "--x", "-inf"]) == ["--line-width=-1", "--orbit=-.5", "--x=-inf"]
    assert j(["--eye=-2,6,1", "--debug", "s.json"]) == ["--eye=-2,6,1", "--debug", "s.json"]
    assert j(["--eye", "--debug"]) == ["--eye", "--debug"]  # an option, not a value
    assert j(["--", "--eye", "-1,0,0"]) == ["--", "--eye", "-1,0,0"]


@pytest.mark.parametrize("option,value", [("--eye", "-2,6,1"), ("--target", "-0.25,0,0.1"), ("--up", "-1,0,1"),
                                          ("--light", "-1,1,0.3")])
def test_minus_value_after_a_space_means_the_same_as_after_equals(run, tmp_path, option, value):
    spaced, joined = tmp_path / "spaced.png", tmp_path / "joined.png"
    rc, _, err = run("render", SPHERE, *SMALL, option, value, "--out", spaced)
    assert rc == 0, err
    rc, _, err = run("render", SPHERE, *SMALL, f"{option}={value}", "--out", joined)
    assert rc == 0, err
    assert np.array_equal(cv2.imread(str(spaced)), cv2.imread(str(joined)))


@pytest.mark.parametrize("argv,needle", [
    (["--size", "-3x4"], "argument --size: width and height must be at least 1, got '-3x4'"),
    (["--line-width", "-1"], "argument --line-width: must be >= 0, got '-1'"),
    (["--crease-angle", "-5"], "argument --crease-angle: must be in (0, 180) degrees, got '-5'"),
    (["--background", "-0.5,0,0"], "-0.5"),
    (["--color", "-0.5,0,0"], "-0.5"),
    (["--gooch", "-0.1,0.4,0.2,0.6"], "-0.1"),
])
def test_minus_value_after_a_space_reaches_the_validator(run, tmp_path, argv, needle):
    out = tmp_path / "r.png"
    rc, _, err = run("render", SPHERE, *SMALL, *argv, "--out", out)
    assert rc == 2
    line = _one_error_line(err)
    assert needle in line and "expected one argument" not in line
    assert not out.exists()


def test_crease_angle_option_is_the_style_field_in_degrees():
    from dataclasses import replace

    scene = npr.load_scene(SPHERE)
    scene = replace(scene, style=replace(scene.style, crease_angle=33.0))
    args = cli.build_parser().parse_args(["render", SPHERE, "--crease-angle", "25"])
    assert cli.style_from_args(scene, args).style.crease_angle == 25.0
    for command in ("edges", "silhouettes", "check"):
        args = cli.build_parser().parse_args([command, SPHERE])
        assert cli._crease_angle(args, scene) == 33.0  # the scene style's
        args = cli.build_parser().parse_args([command, SPHERE, "--crease-angle", "25"])
        assert cli._crease_angle(args, scene) == 25.0


# ---------------------------------------------------------------------------- messages
def test_usage_errors_name_the_program_once(run):
    rc, _, err = run("render", SPHERE, "--size", "0x3")
    assert rc == 2
    assert _one_error_line(err) == "gbuffer-npr: render: argument --size: width and height must be at least 1, got '0x3'"
    rc, _, err = run("frobnicate")
    assert rc == 2 and "invalid choice: 'frobnicate'" in _one_error_line(err)


def test_line_width_message_quotes_what_was_typed(run):
    rc, _, err = run("render", SPHERE, *SMALL, "--line-width", "-1", "--out", "x.png")
    line = _one_error_line(err)
    assert rc == 2 and "'-1'" in line and "0.0009765625" not in line


def test_tol_px_zero_is_refused_in_one_clean_line(run, tmp_path):
    rc, _, err = run("render", SPHERE, *SMALL, "--tol-px", "0", "--out", tmp_path / "r.png")
    line = _one_error_line(err)
    assert rc == 2 and "argument --tol-px: must be > 0, got '0'" in line and " ," not in line
    assert not (tmp_path / "r.png").exists()


def test_memory_budget_message_has_no_stray_comma(monkeypatch):
    from gbuffer_npr.errors import ResourceError
    from gbuffer_npr.tessellate import tessellate

    monkeypatch.setenv("GBUFFER_NPR_MEMORY_BUDGET", "1000")
    with pytest.raises(ResourceError) as e:
        tessellate(npr.load_scene(SPHERE), size=(64, 64))
    assert " ," not in str(e.value) and "vertices), above the memory budget" in str(e.value)


# ---------------------------------------------------------------------------- --out
def test_out_an_existing_folder_is_one_clear_line(run, tmp_path):
    (tmp_path / "keep").write_bytes(b"x")
    rc, out, err = run("render", SPHERE, *SMALL, "--out", tmp_path)
    assert rc == 2
    line = _one_error_line(err)
    assert f"--out {tmp_path} is a folder" in line and os.path.join(str(tmp_path), "render.png") in line
    assert sorted(os.listdir(tmp_path)) == ["keep"]
    with pytest.raises(InputError, match="is a folder"):  # the API refuses it too
        write_png(str(tmp_path), np.zeros((2, 2), np.uint8))


MAGIC = {".png": b"\x89PNG", ".jpg": b"\xff\xd8\xff", ".jpeg": b"\xff\xd8\xff", ".tif": b"II*\x00",
         ".tiff": b"II*\x00"}


def test_render_writes_the_format_its_extension_names(run, tmp_path):
    imgs = {}
    for ext, magic in MAGIC.items():
        out = tmp_path / f"r{ext}"
        rc, _, err = run("render", SPHERE, *SMALL, "--out", out)
        assert rc == 0, err
        assert out.read_bytes()[:len(magic)] == magic, ext
        imgs[ext] = cv2.imread(str(out))
        assert imgs[ext].shape == (40, 48, 3)
    assert np.array_equal(imgs[".png"], imgs[".tif"]) and np.array_equal(imgs[".png"], imgs[".tiff"])
    assert np.abs(imgs[".jpg"].astype(int) - imgs[".png"]).mean() < 4  # lossy, quality 95
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".tmp-")]


@pytest.mark.parametrize("command,name,accepted", [
    ("render", "noext", ".png, .jpg, .jpeg, .tif, .tiff"),
    ("render", "x.bmp", ".png, .jpg, .jpeg, .tif, .tiff"),
    ("gbuffer", "gb.png", ".npz, .tif, .tiff"),
    ("edges", "e.txt", ".npz, .png"),
    ("silhouettes", "l.txt", ".json, .svg"),
    ("check", "c.txt", ".json"),
])
def test_out_with_an_extension_the_command_does_not_write_exits_2(run, tmp_path, command, name, accepted):
    out = tmp_path / name
    rc, _, err = run(command, SPHERE, *SMALL, "--out", out)
    assert rc == 2
    line = _one_error_line(err)
    ext = os.path.splitext(name)[1]
    assert (f"extension '{ext}'" if ext else "no extension") in line and accepted in line
    assert os.listdir(tmp_path) == []


def test_gbuffer_tiff_holds_the_npz_arrays(run, tmp_path):
    rc, _, err = run("gbuffer", TORUS, *SMALL, "--out", tmp_path / "gb.npz")
    assert rc == 0, err
    rc, _, err = run("gbuffer", TORUS, *SMALL, "--out", tmp_path / "gb.tif")
    assert rc == 0, err
    npz, tif = read_npz(str(tmp_path / "gb.npz")), read_tiff_pages(str(tmp_path / "gb.tif"))
    assert list(tif) == ["depth", "normal", "id", "surface", "uv"]
    for k, a in npz.items():
        assert tif[k].dtype == a.dtype and tif[k].shape == a.shape and np.array_equal(tif[k], a), k
    assert np.isinf(tif["depth"]).any()  # background kept as +inf


def test_edges_png_and_npz(run, tmp_path):
    assert run("edges", TORUS, *SMALL, "--out", tmp_path / "e.npz")[0] == 0
    assert run("edges", TORUS, *SMALL, "--out", tmp_path / "e.png")[0] == 0
    lines = read_npz(str(tmp_path / "e.npz"))["lines"]
    png = cv2.imread(str(tmp_path / "e.png"), cv2.IMREAD_GRAYSCALE)
    assert np.array_equal(png == 0, lines) and lines.any()


def test_render_without_out_writes_render_png_and_help_says_so(run, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = run("render", SPHERE, *SMALL)
    assert rc == 0, err
    assert (tmp_path / "render.png").read_bytes()[:4] == b"\x89PNG" and "wrote render.png" in out
    help_text = " ".join(cli.build_parser()._subparsers._group_actions[0].choices["render"].format_help().split())
    assert "default render.png" in help_text


def test_help_lists_only_options_with_a_meaning(run):
    choices = cli.build_parser()._subparsers._group_actions[0].choices
    view = choices["view"].format_help()
    assert "--out" not in view and "--screenshot" in view and "1024x768" in view
    rc, _, err = run("view", "--out", "x.png")
    assert rc == 2
    gb = " ".join(choices["gbuffer"].format_help().split())
    assert ".tif" in gb and "float32 depth" in gb


def test_check_out_writes_the_json_report(run, tmp_path):
    rc, out, err = run("check", SPHERE, *SMALL, "--json", "--out", tmp_path / "c.json")
    assert rc == 0, err
    printed = json.loads(out)
    assert json.loads((tmp_path / "c.json").read_text()) == printed
    rc, out, err = run("check", SPHERE, *SMALL, "--out", tmp_path / "d.json")  # table printed, JSON written
    assert rc == 0 and "precision" in out
    assert json.loads((tmp_path / "d.json").read_text())["tol_px"] == 1.5


@pytest.fixture
def tessellations(monkeypatch):
    """The tol_px of every tessellate() call made while the test runs."""
    import importlib

    tm = importlib.import_module("gbuffer_npr.tessellate")
    seen = []
    real = tm.tessellate

    def spy(*a, **k):
        seen.append(k.get("tol_px"))
        return real(*a, **k)

    monkeypatch.setattr(tm, "tessellate", spy)
    return seen


def test_silhouettes_tessellates_visibility_at_tol_px(run, tmp_path, tessellations):
    rc, _, err = run("silhouettes", SPHERE, *SMALL, "--tol-px", "0.25", "--out", tmp_path / "l.json")
    assert rc == 0, err
    assert tessellations.count(0.25) == 1  # one tessellation at --tol-px: the G-buffer the visibility reads


def test_check_tessellates_once(run, tmp_path, tessellations):
    """check's edge masks, geometric-line visibility and stroke drawing share one mesh."""
    rc, _, err = run("check", SPHERE, *SMALL, "--tol-px", "0.4", "--json")
    assert rc == 0, err
    assert tessellations.count(0.4) == 1


# ---------------------------------------------------------------------------- up along the line of sight
def test_eye_above_the_target_chooses_another_up_and_says_so(run, tmp_path):
    out = tmp_path / "top.png"
    rc, _, err = run("render", SPHERE, *SMALL, "--eye", "0,0,10", "--out", out)
    assert rc == 0, err
    warn = [ln for ln in err.splitlines() if ln.strip()]
    assert len(warn) == 1 and warn[0].startswith("gbuffer-npr: warning: camera: up (0, 0, 1) is parallel")
    assert "using up (0, 1, 0)" in warn[0]
    explicit = tmp_path / "explicit.png"
    assert run("render", SPHERE, *SMALL, "--eye", "0,0,10", "--up", "0,1,0", "--out", explicit)[0] == 0
    assert np.array_equal(cv2.imread(str(out)), cv2.imread(str(explicit)))


def test_camera_api_replaces_an_up_along_the_line_of_sight():
    with pytest.warns(UserWarning, match=r"parallel .* using up \(0, 1, 0\)"):
        cam = Camera(eye=(0, 0, 10), target=(0, 0, 0), up=(0, 0, 1))
    assert cam.up == (0.0, 1.0, 0.0)
    np.testing.assert_allclose(cam.rotation, [[1, 0, 0], [0, 1, 0], [0, 0, 1]], atol=1e-15)
    with pytest.warns(UserWarning, match=r"using up \(0, 0, 1\)"):
        assert Camera(eye=(3, 0, 0), up=(-2, 0, 0)).up == (0.0, 0.0, 1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Camera(eye=(0, 0, 10), up=(0, 1, 0))  # a good up: no warning
    sc = npr.load_scene(SPHERE)
    with pytest.warns(UserWarning):
        cam = sc.resolved_camera((32, 32), Camera(eye=(0, 0, -10)))
    assert cam.up == (0.0, 1.0, 0.0) and cam.near is not None
    with pytest.raises(InputError, match="up must not be"):
        Camera(up=(0, 0, 0))


# ---------------------------------------------------------------------------- IGES messages
def test_truncated_iges_says_it_looks_truncated(run, tmp_path):
    text = open(CUBE, "rb").read()
    cut = tmp_path / "cut.igs"
    cut.write_bytes(text[:20040])  # mid-line, before column 73
    with pytest.raises(InputError, match="looks truncated") as e:
        npr.load_scene(str(cut))
    assert "column 73 is" not in str(e.value)
    rc, _, err = run("gbuffer", cut, "--out", tmp_path / "gb.npz")
    assert rc == 2 and "the file looks truncated" in _one_error_line(err)


def test_iges_skipped_entities_are_named_in_words():
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        npr.load_scene(HAMMER)
    msgs = [str(x.message) for x in w if "not drawn" in str(x.message)]
    assert len(msgs) == 1 and "associativity entity (402 form 1, a group; not geometry) x1" in msgs[0]


# ---------------------------------------------------------------------------- check: undefined figures
def test_check_json_reports_undefined_figures_as_null(run):
    rc, out, err = run("check", SPHERE, *SMALL, "--json")
    assert rc == 0, err
    res = json.loads(out)
    for kind in ("crease", "boundary"):  # a sphere has neither
        row = res["by_kind"][kind]
        assert row["n_edge"] == 0 and row["n_line"] == 0
        assert all(row[k] is None for k in ("precision", "recall", "f1", "mean_px", "p95_px", "max_px")), row
    sil = res["by_kind"]["silhouette"]
    assert sil["precision"] > 0.9 and sil["f1"] > 0.9
    rc, table, _ = run("check", SPHERE, *SMALL)
    assert rc == 0 and any(ln.startswith("crease") and ln.split()[1:] == ["-"] * 6 for ln in table.splitlines())


def test_score_lines_undefined_figures():
    from gbuffer_npr.compare import score_lines
    from gbuffer_npr.silhouettes import Curve

    def EdgeMaps(**masks):  # the masks score_lines reads
        return SimpleNamespace(**masks)

    size = (40, 30)
    z = np.zeros((30, 40), bool)
    crease = z.copy()
    crease[10, 5:30] = True
    em = EdgeMaps(contour=z, crease=crease, part=z, lines=crease)
    res = score_lines(em, [], size)  # edges but no lines
    assert res["precision"] == 0.0 and res["recall"] is None and res["f1"] is None
    assert res["mean_px"] is None and res["by_kind"]["crease"]["precision"] == 0.0
    json.dumps(res, allow_nan=False)  # no Infinity
    line = Curve(kind="crease", part=1, surface=1, uv=np.zeros((2, 2)), xyz=np.zeros((2, 3)),
                 px=np.array([[5.5, 10.5], [29.5, 10.5]]), visible=np.array([True, True]))
    res = score_lines(EdgeMaps(contour=z, crease=z, part=z, lines=z), [line], size)  # lines but no edges
    assert res["precision"] is None and res["recall"] == 0.0 and res["f1"] is None
    json.dumps(res, allow_nan=False)

