"""Nothing lost: outputs are written atomically, a failed or killed run leaves an existing
--out as it was, and loading never executes anything from a file.

The kill test is deterministic: a subprocess writes a large npz through gbuffer_npr.io; the test
polls for the temporary file, freezes the writer with SIGSTOP while the data is half on disk,
checks the target, then SIGKILLs it.
"""
from __future__ import annotations

import ast
import glob
import hashlib
import json
import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from gbuffer_npr.io import atomic_write_bytes, read_npz, write_json, write_npz, write_png, write_text

from hard_cases.scenes import sphere, write_json_scene

PKG = os.path.join(os.path.dirname(__file__), "..", "gbuffer_npr")
PY = sys.executable


def _digest(path) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def _cli(*args, env=None, timeout=120):
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run([PY, "-m", "gbuffer_npr", *args], capture_output=True, text=True, env=e, timeout=timeout)


# ---------------------------------------------------------------------------- the io layer
def test_every_writer_replaces_whole_files_and_leaves_no_temporaries(tmp_path):
    for name, write in [("a.png", lambda p: write_png(p, np.zeros((4, 5, 3), np.uint8))),
                        ("a.npz", lambda p: write_npz(p, x=np.arange(3))),
                        ("a.json", lambda p: write_json(p, {"k": 1})),
                        ("a.txt", lambda p: write_text(p, "hello"))]:
        p = tmp_path / name
        p.write_bytes(b"old")
        write(str(p))
        assert p.read_bytes() != b"old"
    assert sorted(os.listdir(tmp_path)) == ["a.json", "a.npz", "a.png", "a.txt"]  # no .tmp- leftovers


def test_an_exception_during_the_write_keeps_the_old_file(tmp_path, monkeypatch):
    p = tmp_path / "out.npz"
    write_npz(str(p), x=np.arange(10))
    before = _digest(p)

    def boom(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError):
        write_npz(str(p), x=np.arange(1000))
    assert _digest(p) == before
    assert os.listdir(tmp_path) == ["out.npz"]  # the temporary was removed


def test_a_missing_output_folder_is_an_input_error(tmp_path):
    from gbuffer_npr.errors import InputError

    with pytest.raises(InputError, match="does not exist"):
        write_text(str(tmp_path / "no" / "such" / "dir.txt"), "x")


WRITER = textwrap.dedent("""
    import sys, numpy as np
    from gbuffer_npr.io import write_npz
    rng = np.random.default_rng(1)
    # incompressible float32 so the npz is large (~50 MB) and takes a while to reach the disk
    write_npz(sys.argv[1], normal=rng.random((2048, 2048, 3), dtype=np.float32))
""")


def test_sigkill_mid_write_leaves_the_old_file_intact(tmp_path):
    target = tmp_path / "gb.npz"
    write_npz(str(target), depth=np.full((8, 8), 3.0, np.float32))
    before = _digest(target)
    proc = subprocess.Popen([PY, "-c", WRITER, str(target)])
    caught = None
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            tmps = glob.glob(str(tmp_path / ".tmp-*"))
            if tmps and os.path.getsize(tmps[0]) > 0:
                os.kill(proc.pid, signal.SIGSTOP)  # freeze it mid-write
                caught = (tmps[0], os.path.getsize(tmps[0]))
                break
            time.sleep(0.0005)
        assert caught is not None, "the writer finished before the test saw its temporary file"
        # frozen mid-write: the target is still the old file, byte for byte
        assert _digest(target) == before
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    assert proc.returncode == -signal.SIGKILL
    assert _digest(target) == before
    assert set(read_npz(str(target))) == {"depth"}
    # the partial data sits only in the temporary beside it, never at the target
    leftovers = [f for f in os.listdir(tmp_path) if f != "gb.npz"]
    assert all(f.startswith(".tmp-") for f in leftovers)


# ---------------------------------------------------------------------------- failed CLI runs
@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("scene")
    return write_json_scene(d / "ball.json", {"ball": [sphere()]},
                            camera={"eye": [4, 3, 2], "target": [0, 0, 0], "up": [0, 0, 1], "fov_y_deg": 35})


FAILURES = {
    # what goes wrong -> (extra args, environment)
    "bad scene path": (["--size", "64x64"], {}, "nosuch.json"),
    "bad size": (["--size", "64xx"], {}, None),
    "eye at target": (["--size", "64x64", "--eye", "0,0,0", "--target", "0,0,0"], {}, None),
    "over the memory budget": (["--size", "64x64"], {"GBUFFER_NPR_MEMORY_BUDGET": "1000"}, None),
}


@pytest.mark.parametrize("command,ext", [("render", "png"), ("gbuffer", "npz"), ("edges", "npz"),
                                         ("edges", "png"), ("silhouettes", "json"), ("silhouettes", "svg")])
@pytest.mark.parametrize("failure", list(FAILURES))
def test_a_failing_run_leaves_existing_out_unchanged(tmp_path, scene_file, command, ext, failure):
    args, env, scene = FAILURES[failure]
    out = tmp_path / f"out.{ext}"
    out.write_bytes(b"precious old output")
    r = _cli(command, scene or scene_file, "--out", str(out), *args, env=env)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert out.read_bytes() == b"precious old output"
    assert os.listdir(tmp_path) == [out.name]
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("gbuffer-npr:") and "Traceback" not in r.stderr, r.stderr


# ---------------------------------------------------------------------------- nothing executes
class _Exploit:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))  # unpickling would create the marker file


def test_npz_with_pickled_objects_is_refused_and_runs_nothing(tmp_path):
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.npz"
    arr = np.empty(1, dtype=object)
    arr[0] = _Exploit(str(marker))
    np.savez(evil, depth=arr)
    with pytest.raises(ValueError, match="allow_pickle"):
        read_npz(str(evil))
    assert not marker.exists()
    pickle.dumps(arr)  # the payload itself is a valid pickle: the refusal is what protects us


def _python_sources():
    return sorted(glob.glob(os.path.join(PKG, "**", "*.py"), recursive=True))


def _calls(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            yield node, name


def test_the_package_never_unpickles_or_evaluates_file_content():
    """Static guard over every module of the package: np.load only with
    allow_pickle=False, no pickle/marshal/shelve, no eval/exec."""
    problems = []
    for path in _python_sources():
        with open(path) as f:
            tree = ast.parse(f.read(), path)
        rel = os.path.relpath(path, PKG)
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                if any(n.split(".")[0] in ("pickle", "marshal", "shelve", "dill", "cloudpickle") for n in names):
                    problems.append(f"{rel}:{node.lineno} imports a pickle module")
        for node, name in _calls(tree):
            if name in ("eval", "exec") and isinstance(node.func, ast.Name):
                problems.append(f"{rel}:{node.lineno} calls {name}")
            if name == "load" and isinstance(node.func, ast.Attribute) and getattr(node.func.value, "id", "") in ("np", "numpy"):
                kw = {k.arg: k.value for k in node.keywords}
                if not (isinstance(kw.get("allow_pickle"), ast.Constant) and kw["allow_pickle"].value is False):
                    problems.append(f"{rel}:{node.lineno} np.load without allow_pickle=False")
    assert not problems, problems


#: modules allowed to write in place, and why (scratch files that are no command's output)
SCRATCH_WRITERS = {"io.py": "the atomic writers themselves",
                   "peers.py": "config and script for a Blender subprocess, in a temporary work folder"}


def test_outputs_go_through_the_atomic_writers():
    """Static guard: outside io.py no module writes a file in place (open for writing, np.save,
    cv2.imwrite, savefig, Path.write_*), so every command's output is atomic."""
    problems = []
    for path in _python_sources():
        rel = os.path.relpath(path, PKG)
        if rel in SCRATCH_WRITERS:
            continue
        with open(path) as f:
            tree = ast.parse(f.read(), path)
        # names bound to in-memory buffers (x = io.BytesIO()): writing into them is not in place
        buffers = {t.id for n in ast.walk(tree) if isinstance(n, ast.Assign) and isinstance(n.value, ast.Call)
                   and (getattr(n.value.func, "attr", "") or getattr(n.value.func, "id", "")) in ("BytesIO", "StringIO")
                   for t in n.targets if isinstance(t, ast.Name)}
        for node, name in _calls(tree):
            if node.args and isinstance(node.args[0], ast.Name) and node.args[0].id in buffers:
                continue
            if name == "open" and isinstance(node.func, ast.Name):
                mode = node.args[1] if len(node.args) > 1 else next((k.value for k in node.keywords if k.arg == "mode"), None)
                if isinstance(mode, ast.Constant) and isinstance(mode.value, str) and set(mode.value) & set("wax+"):
                    problems.append(f"{rel}:{node.lineno} open(..., {mode.value!r})")
                elif mode is not None and not isinstance(mode, ast.Constant):
                    problems.append(f"{rel}:{node.lineno} open with a computed mode")
            in_place = name in ("save", "savez", "savez_compressed", "savetxt", "imwrite", "savefig", "tofile",
                                "to_csv")
            # Path.write_text / write_bytes (a method); io.write_text called by name is the atomic one
            in_place |= name in ("write_text", "write_bytes") and isinstance(node.func, ast.Attribute) \
                and getattr(node.func.value, "id", "") != "io"
            if in_place:
                problems.append(f"{rel}:{node.lineno} {name}(...) writes in place")
    assert not problems, problems


def test_json_scene_loading_is_plain_data(tmp_path):
    """A scene file cannot smuggle in anything executable: objects with odd keys are errors."""
    from gbuffer_npr import load_scene
    from gbuffer_npr.errors import InputError

    p = tmp_path / "s.json"
    p.write_text(json.dumps({"parts": [], "__class__": "os.system", "!!python/object": "x"}))
    with pytest.raises(InputError, match="unknown key"):
        load_scene(str(p))


# ---------------------------------------------------------------------------- resource limits
def test_image_size_above_the_budget_is_refused_with_the_estimate():
    from gbuffer_npr.errors import ResourceError
    from gbuffer_npr.limits import BYTES_PER_PIXEL, check_image_size

    assert check_image_size((640, 480)) == (640, 480)
    with pytest.raises(ResourceError, match=r"100000x100000 would need about 1200\.00 GB.*budget of 4\.29 GB"):
        check_image_size((100_000, 100_000))
    budget = 1000 * 1000 * BYTES_PER_PIXEL
    check_image_size((1000, 1000), max_bytes=budget)
    with pytest.raises(ResourceError, match="above the memory budget"):
        check_image_size((1001, 1000), max_bytes=budget)


@pytest.mark.parametrize("command", ["silhouettes", "check"])
def test_geometric_lines_above_the_budget_are_refused_before_any_work(tmp_path, command):
    """A scene whose geometric lines are estimated above the budget is refused right after it is
    read (exit 2, one line with the estimate); a budget just above the estimate lets it run."""
    from gbuffer_npr.limits import BYTES_PER_LINE_SURFACE, LINES_BASE_BYTES

    balls = {f"ball{i}": [sphere(center=(3.0 * i, 0.0, 0.0))] for i in range(3)}
    scene = write_json_scene(tmp_path / "balls.json", balls,
                             camera={"eye": [3, -12, 4], "target": [3, 0, 0], "up": [0, 0, 1], "fov_y_deg": 40})
    need = LINES_BASE_BYTES + 3 * BYTES_PER_LINE_SURFACE
    out = tmp_path / "lines.json"
    args = ["--out", str(out)] if command == "silhouettes" else ["--json"]
    r = _cli(command, scene, "--size", "96x96", *args, env={"GBUFFER_NPR_MEMORY_BUDGET": str(need - 1)})
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "geometric lines of 3 surfaces would need about" in lines[0] and "balls.json" in lines[0]
    assert not out.exists() and r.stdout.strip() == ""
    r = _cli(command, scene, "--size", "96x96", *args, env={"GBUFFER_NPR_MEMORY_BUDGET": str(need + 1)})
    assert r.returncode == 0, r.stderr[-2000:]


def test_image_size_budget_follows_the_environment(monkeypatch):
    from gbuffer_npr.errors import ResourceError
    from gbuffer_npr.limits import check_image_size

    monkeypatch.setenv("GBUFFER_NPR_MEMORY_BUDGET", "1e6")
    with pytest.raises(ResourceError, match="budget of 0.00 GB"):
        check_image_size((256, 256))
    monkeypatch.setenv("GBUFFER_NPR_MEMORY_BUDGET", "lots")
    with pytest.raises(ResourceError, match="not a number"):
        check_image_size((2, 2))


@pytest.mark.parametrize("size", [(0, 5), (-1, 5), (2.5, 3), ("a", 3), (True, 2), (5,), None])
def test_bad_image_sizes_are_input_errors(size):
    from gbuffer_npr.errors import InputError
    from gbuffer_npr.limits import check_image_size

    with pytest.raises(InputError):
        check_image_size(size)


def test_image_size_above_the_gl_maximum_names_the_limit(gl_ctx):
    from gbuffer_npr.errors import ResourceError
    from gbuffer_npr.limits import check_image_size

    m = int(gl_ctx.info["GL_MAX_TEXTURE_SIZE"])
    assert check_image_size((m, 8), gl_ctx) == (m, 8)
    with pytest.raises(ResourceError, match=f"GL_MAX_TEXTURE_SIZE.*{m}x{m}"):
        check_image_size((m + 1, 8), gl_ctx)
    with pytest.raises(ResourceError, match="GL_MAX"):
        check_image_size((8, m + 1), gl_ctx)


def test_refinement_above_the_budget_is_refused_before_inserting():
    """refine_uniform(1e9) would list 4e9 knots before inserting any: refused at once."""
    from gbuffer_npr.errors import InputError, ResourceError

    s = sphere(where="ball.json, part 1, surface 1")
    with pytest.raises(ResourceError, match=r"surface 1: refinement to a 4000000005 x 2000000003 control net would need"):
        s.refine_uniform(10**9, 10**9)
    with pytest.raises(ResourceError, match="control net"):
        s.refine(np.linspace(0.01, 0.99, 5000), np.linspace(0.01, 0.99, 5000), max_bytes=10**6)
    r = s.refine_uniform(2, 2, max_bytes=10**6)  # small refinements still go through
    assert r.shape == (13, 7)
    with pytest.raises(InputError, match="per_span_u must be an integer"):
        s.refine_uniform(0, 2)
    with pytest.raises(InputError, match="within"):
        s.refine([1.5])


def test_refinement_budget_follows_the_environment(monkeypatch):
    from gbuffer_npr.errors import ResourceError

    monkeypatch.setenv("GBUFFER_NPR_MEMORY_BUDGET", "5000")
    with pytest.raises(ResourceError, match="budget of 0.00 GB"):
        sphere().refine_uniform(2, 2)


def test_tessellation_above_the_budget_is_refused_with_the_estimate():
    from gbuffer_npr import tessellate
    from gbuffer_npr.errors import ResourceError

    from hard_cases.scenes import scene_of

    with pytest.raises(ResourceError, match=r"tessellation would need about .* GB \(\d+ vertices\)"):
        tessellate(scene_of({"b": [sphere()]}), tol_world=1e-6, cull=False, max_bytes=10**8)


def _limited(max_as=6 * 1024**3):
    import resource

    def f():
        resource.setrlimit(resource.RLIMIT_AS, (max_as, max_as))
    return f


@pytest.mark.parametrize("command,ext", [("gbuffer", "npz"), ("render", "png"), ("edges", "npz")])
def test_cli_refuses_an_image_over_the_budget_up_front(tmp_path, scene_file, command, ext):
    """2000 x 2000 (about 0.48 GB) with a 100 MB budget: refused before rendering (exit 2, the estimate named).
    Run under an address-space limit so a missing check cannot hurt the machine."""
    out = tmp_path / f"o.{ext}"
    e = dict(os.environ, GBUFFER_NPR_MEMORY_BUDGET="1e8")
    r = subprocess.run([PY, "-m", "gbuffer_npr", command, scene_file, "--size", "2000x2000", "--out", str(out)],
                       capture_output=True, text=True, env=e, timeout=120, preexec_fn=_limited())
    assert r.returncode == 2, (r.returncode, r.stderr[-1500:])
    assert "2000x2000" in r.stderr and "GB" in r.stderr and "budget" in r.stderr
    assert not out.exists()


def test_cli_refuses_an_image_above_the_gl_maximum(tmp_path, scene_file, gl_ctx):
    """Above GL_MAX_TEXTURE_SIZE: exit 2 naming the limit, not a misleading driver error."""
    m = int(gl_ctx.info["GL_MAX_TEXTURE_SIZE"])
    out = tmp_path / "o.npz"
    r = subprocess.run([PY, "-m", "gbuffer_npr", "gbuffer", scene_file, "--size", f"{m + 16}x{m + 16}", "--out", str(out)],
                       capture_output=True, text=True, timeout=120, preexec_fn=_limited())
    assert r.returncode == 2, (r.returncode, r.stderr[-1500:])
    assert "GL_MAX" in r.stderr
    assert not out.exists()


def test_outputs_get_ordinary_file_modes(tmp_path):
    """Atomic writes go through mkstemp (0600): the result has the umask's mode, or the old file's."""
    from gbuffer_npr.io import atomic_write_bytes

    umask = os.umask(0o022)
    try:
        p = tmp_path / "new.bin"
        atomic_write_bytes(str(p), b"x")
        assert (p.stat().st_mode & 0o777) == 0o644
        q = tmp_path / "old.bin"
        q.write_bytes(b"old")
        q.chmod(0o640)
        atomic_write_bytes(str(q), b"new")
        assert (q.stat().st_mode & 0o777) == 0o640 and q.read_bytes() == b"new"
    finally:
        os.umask(umask)
