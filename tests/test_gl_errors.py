"""OpenGL trouble gives exit 3 and one line saying what failed and what to install; --debug
shows the full detail.  Context creation is made to fail for real, by environments that break
EGL on this machine (no vendor library, no driver, a GL version below the one required), and
shaders fail to compile or link for real, in the driver.
"""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from gbuffer_npr.errors import GLError

from hard_cases.scenes import sphere, write_json_scene

PY = sys.executable


def _unloadable_libegl() -> str:
    """A folder whose libEGL.so.1 / libEGL.so are not libraries: first on LD_LIBRARY_PATH, it makes
    loading libEGL fail for real, as on a machine without a usable libegl1."""
    import atexit
    import shutil
    import tempfile

    d = tempfile.mkdtemp(prefix="npr-no-egl-")
    atexit.register(shutil.rmtree, d, True)
    for name in ("libEGL.so.1", "libEGL.so"):
        with open(os.path.join(d, name), "w") as f:
            f.write("not a shared library\n")
    return d


# environment -> what the one-line message must say failed
BROKEN_EGL = {
    "libEGL cannot be loaded": ({"LD_LIBRARY_PATH": _unloadable_libegl()}, "libEGL.so.1 not loaded"),
    "no EGL vendor library": ({"__EGL_VENDOR_LIBRARY_FILENAMES": "/nonexistent/vendor.json"}, "found 0 devices"),
    "no DRI driver": ({"LIBGL_DRIVERS_PATH": "/nonexistent", "GALLIUM_DRIVER": "bogus"}, "eglInitialize failed"),
    "GL version too low": ({"MESA_GL_VERSION_OVERRIDE": "3.3"}, "eglCreateContext failed"),
}


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("glerr")
    return write_json_scene(d / "ball.json", {"ball": [sphere()]},
                            camera={"eye": [4, 3, 2], "target": [0, 0, 0], "up": [0, 0, 1], "fov_y_deg": 35})


def _cli(args, env):
    e = {k: v for k, v in os.environ.items() if k not in ("EGL_LOG_LEVEL",)}
    e.update(env)
    return subprocess.run([PY, "-m", "gbuffer_npr", *args], capture_output=True, text=True, env=e, timeout=120)


@pytest.mark.parametrize("case", list(BROKEN_EGL))
@pytest.mark.parametrize("command,ext", [("gbuffer", "npz"), ("render", "png")])
def test_broken_egl_exits_3_with_one_line(tmp_path, scene_file, case, command, ext):
    env, detail = BROKEN_EGL[case]
    out = tmp_path / f"out.{ext}"
    r = _cli([command, scene_file, "--size", "32x32", "--out", str(out)], env)
    assert r.returncode == 3, (r.returncode, r.stderr[-3000:])
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    # exactly one line: ours (the driver's own "libEGL warning" chatter must be silenced too)
    assert len(lines) == 1, lines
    msg = lines[0]
    assert msg.startswith("gbuffer-npr: OpenGL:") and "Traceback" not in r.stderr
    assert "context" in msg and detail in msg  # what failed
    assert "install" in msg and "libegl1" in msg  # what to install
    assert not out.exists()


@pytest.mark.parametrize("case", list(BROKEN_EGL))
def test_debug_shows_the_full_detail(tmp_path, scene_file, case):
    env, detail = BROKEN_EGL[case]
    r = _cli(["gbuffer", scene_file, "--size", "32x32", "--out", str(tmp_path / "o.npz"), "--debug"], env)
    assert r.returncode not in (0, 2, 3)  # the exception propagates
    assert "Traceback" in r.stderr and "gbuffer_npr.errors.GLError" in r.stderr
    assert "create_context" in r.stderr and detail in r.stderr


def test_version_too_low_names_the_version_required(tmp_path, scene_file):
    r = _cli(["gbuffer", scene_file, "--size", "32x32", "--out", str(tmp_path / "o.npz")],
             {"MESA_GL_VERSION_OVERRIDE": "3.3"})
    assert r.returncode == 3 and "4.3" in r.stderr


# ---------------------------------------------------------------------------- shaders
@pytest.fixture(scope="module")
def ctx():
    from gbuffer_npr.gl import create_context

    c = create_context()
    yield c
    c.release()


VERT = """#version 430
in vec3 in_pos;
out vec3 v_pos;
void main() { v_pos = in_pos; gl_Position = vec4(in_pos, 1.0); }
"""
BROKEN = {
    "syntax error": ("#version 430\nout vec4 o;\nvoid main() { o = vec4(1.0) }\n", "compiling"),
    "undeclared identifier": ("#version 430\nout vec4 o;\nvoid main() { o = vec4(undeclared_thing); }\n",
                              "undeclared_thing"),
    "extension the driver lacks": ("#version 430\n#extension GL_NV_shader_thread_group : require\n"
                                   "out vec4 o;\nvoid main() { o = vec4(gl_ThreadInWarpNV); }\n", "GL_NV_shader_thread_group"),
    "version the driver lacks": ("#version 470\nout vec4 o;\nvoid main() { o = vec4(1.0); }\n", "4.70"),
    "link error (input no stage writes)": ("#version 430\nin vec3 v_pos;\nin vec3 v_missing;\nout vec4 o;\n"
                                            "void main() { o = vec4(v_pos + v_missing, 1.0); }\n", "v_missing"),
}


@pytest.fixture
def shader_dir(tmp_path, monkeypatch):
    """Point the shader loader at a folder of our own (the shaders themselves go to the driver)."""
    import gbuffer_npr.gl.programs as programs

    (tmp_path / "t.vert").write_text(VERT)
    monkeypatch.setattr(programs, "files", lambda package: tmp_path)
    return tmp_path


@pytest.mark.parametrize("case", list(BROKEN))
def test_a_shader_that_fails_in_the_driver_is_a_glerror(ctx, shader_dir, case):
    from gbuffer_npr.gl import load_program

    src, needle = BROKEN[case]
    (shader_dir / "bad.frag").write_text(src)
    with pytest.raises(GLError) as e:
        load_program(ctx, "t.vert", "bad.frag")
    msg = str(e.value)
    assert "\n" not in msg and "bad.frag" in msg and needle in msg, msg


def test_the_same_loader_compiles_a_good_shader(ctx, shader_dir):
    """Control for the cases above: the folder redirection itself works."""
    from gbuffer_npr.gl import load_program

    (shader_dir / "good.frag").write_text("#version 430\nin vec3 v_pos;\nout vec4 o;\nvoid main() { o = vec4(v_pos, 1.0); }\n")
    prog = load_program(ctx, "t.vert", "good.frag")
    assert "in_pos" in prog


def test_a_missing_shader_is_a_glerror(ctx, shader_dir):
    from gbuffer_npr.gl import load_program

    with pytest.raises(GLError, match="missing"):
        load_program(ctx, "t.vert", "nosuch.frag")


def test_a_broken_compute_shader_is_a_glerror(ctx, shader_dir):
    from gbuffer_npr.gl import load_compute

    (shader_dir / "bad.comp").write_text("#version 430\nlayout(local_size_x = 2000) in;\nvoid main() { }\n")
    with pytest.raises(GLError, match="bad.comp"):
        load_compute(ctx, "bad.comp")
