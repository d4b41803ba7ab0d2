"""`gbuffer-npr batch`: manifests, the local pool against `render`, failures of one file or one
job, a run killed halfway and resumed, and the Ray and Dask engines giving the same images."""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from datapaths import CASES, CORRUPT, DATA, ROOT
from gbuffer_npr import batch, cli

SIZE = (96, 72)  # not square: the presets' framing and the CLI's --size both see the aspect
# 4 scenes x 3 views: every preset kind, an explicit camera, a style laid over the scene's
LIBRARY = [
    {"scene": os.path.join(DATA, "teapot.bpt"), "views": ["iso", "top", "scene"]},
    {"scene": os.path.join(DATA, "newell_teacup_schneider1990.txt"), "views": ["front", "side", "orbit:1"],
     "style": {"line_weights": "one"}},
    {"scene": os.path.join(DATA, "igesio_single_rounded_cube.igs"), "views": ["iso", "orbit:1", "scene"]},
    {"scene": os.path.join(CASES, "torus.json"), "views": [
        "top", "scene", {"name": "low", "eye": [5, -3, 0.5], "target": [0, 0, 0], "fov_y_deg": 40}]},
]
CLI_STYLE = {"line_weights": ["--line-weights", "one"]}


def _manifest(tmp_path, lines, name="m.jsonl") -> str:
    path = tmp_path / name
    path.write_text("".join(json.dumps(x) + "\n" for x in lines))
    return str(path)


def _batch(*args, timeout=240, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gbuffer_npr", "batch", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, **kw)


def _rows(out) -> list:
    with open(os.path.join(out, "index.csv"), newline="") as f:
        return list(csv.DictReader(f))


def _library_manifest(tmp_path) -> str:
    size = f"{SIZE[0]}x{SIZE[1]}"
    return _manifest(tmp_path, [dict(x, size=size, outputs=["png"]) for x in LIBRARY])


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """The library through the local pool (2 workers), once for the module."""
    tmp = tmp_path_factory.mktemp("batch_local")
    man = _library_manifest(tmp)
    out = tmp / "out"
    p = _batch(man, "--out", str(out), "--workers", "2")
    assert p.returncode == 0, p.stderr
    return man, out


# ---------------------------------------------------------------------------- the manifest
def test_manifest_lines_expand_to_jobs(tmp_path):
    (tmp_path / "parts").mkdir()
    man = _manifest(tmp_path, [{"scene": "parts/a.bpt", "views": ["iso", "orbit:3", {"eye": [1, 2, 3], "target": [0, 0, 0]}],
                                "style": {"lines": ["contour"], "line_width": 0.004}, "outputs": ["svg", "check"],
                                "size": "64x32"},
                               {"scene": "b.igs"}])
    jobs = batch.parse_manifest(man)
    assert [(j["stem"], j["view"]) for j in jobs] == [
        ("a", "iso"), ("a", "orbit-0-of-3"), ("a", "orbit-1-of-3"), ("a", "orbit-2-of-3"), ("a", "camera-3"),
        ("b", "iso")]
    assert jobs[0]["scene"] == str(tmp_path / "parts" / "a.bpt")  # relative to the manifest
    assert jobs[0]["size"] == [64, 32] and jobs[0]["outputs"] == ["svg", "check"]
    assert jobs[0]["style"] == {"line_width": 0.004, "lines": ["contour"]}
    assert jobs[5]["size"] == [1024, 1024] and jobs[5]["outputs"] == ["png"] and jobs[5]["line"] == 2
    assert jobs[2]["view_spec"] == "orbit:3:1" and jobs[4]["view_spec"]["eye"] == [1, 2, 3]


def test_manifest_style_takes_the_crease_angle_under_both_names(tmp_path):
    man = _manifest(tmp_path, [{"scene": "a.bpt", "style": {"crease_angle_deg": 30}},
                               {"scene": "b.bpt", "style": {"crease_angle": 30}}])
    assert [j["style"] for j in batch.parse_manifest(man)] == [{"crease_angle": 30}] * 2


@pytest.mark.parametrize("line, says", [
    ("{not json", "not JSON"),
    ('["a list"]', "JSON object"),
    ('{"scene": "a.bpt", "colour": 1}', "unknown key 'colour'"),
    ('{"views": ["iso"]}', '"scene"'),
    ('{"scene": "a.doc"}', "extension '.doc'"),
    ('{"scene": "a.bpt", "views": ["isometric"]}', "unknown view"),
    ('{"scene": "a.bpt", "views": ["orbit:0"]}', "1 to 360"),
    ('{"scene": "a.bpt", "views": [{"eye": [1, 2], "target": [0, 0, 0]}]}', "view 1"),
    ('{"scene": "a.bpt", "views": [{"name": "../x", "eye": [1, 2, 3], "target": [0, 0, 0]}]}', "file name"),
    ('{"scene": "a.bpt", "views": ["iso", "iso"]}', "listed twice"),
    ('{"scene": "a.bpt", "style": {"shading": "toon"}}', "shading"),
    ('{"scene": "a.bpt", "style": {"sparkle": 1}}', "sparkle"),
    ('{"scene": "a.bpt", "outputs": ["png", "jpeg"]}', "unknown output 'jpeg'"),
    ('{"scene": "a.bpt", "size": "1024"}', "WxH"),
    ('{"scene": "a.bpt", "size": "0x10"}', "at least 1x1"),
    ('{"scene": "a.bpt", "tol_px": -1}', "tol_px"),
    ('{"scene": "other/teapot.bpt"}', "line 1"),  # same stem and view as line 1: the same files
])
def test_bad_manifest_line_exits_2_naming_it_before_any_work(tmp_path, capsys, line, says):
    shutil.copy(os.path.join(DATA, "teapot.bpt"), tmp_path / "teapot.bpt")
    man = tmp_path / "m.jsonl"
    man.write_text('{"scene": "teapot.bpt", "size": "32x32"}\n\n' + line + "\n")
    out = tmp_path / "out"
    assert cli.main(["batch", str(man), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert "m.jsonl, line 3" in err and says in err, err
    assert not out.exists()  # nothing was started


def test_empty_manifest_and_missing_engine_exit_2(tmp_path, capsys, monkeypatch):
    man = tmp_path / "m.jsonl"
    man.write_text("\n")
    assert cli.main(["batch", str(man), "--out", str(tmp_path / "o")]) == 2
    assert "no jobs" in capsys.readouterr().err
    man.write_text(json.dumps({"scene": os.path.join(DATA, "teapot.bpt")}) + "\n")
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name in ("ray", "distributed")
                        else real(name, *a))
    for engine in ("ray", "dask"):
        assert cli.main(["batch", str(man), "--out", str(tmp_path / "o"), "--engine", engine]) == 2
        err = capsys.readouterr().err
        assert 'pip install "gbuffer-npr[cluster]"' in err and f"--engine {engine}" in err
    assert not (tmp_path / "o").exists()
    assert cli.main(["batch", str(man), "--out", str(tmp_path / "o"), "--address", "tcp://h:8786"]) == 2
    assert "--address is for --engine ray or dask" in capsys.readouterr().err
    monkeypatch.undo()
    (tmp_path / "o").mkdir()
    lock = batch._lock(str(tmp_path / "o"))  # a run already writing there
    try:
        assert cli.main(["batch", str(man), "--out", str(tmp_path / "o")]) == 2
        assert "another gbuffer-npr batch is writing to" in capsys.readouterr().err
    finally:
        os.close(lock)
    assert not (tmp_path / "o" / "index.csv").exists()


def test_view_presets_frame_the_scene():
    from gbuffer_npr import load_scene

    scene = load_scene(os.path.join(DATA, "teapot.bpt"))
    size = (200, 100)
    for spec in ("iso", "front", "top", "side", "orbit:8:3"):
        cam = batch.view_camera(scene, spec, size)
        xy = cam.project(scene.control_points(), size)
        assert np.all(xy >= 0) and np.all(xy[:, 0] <= size[0]) and np.all(xy[:, 1] <= size[1]), spec
        span = xy.max(0) - xy.min(0)
        fill = max(span[0] / size[0], span[1] / size[1])
        if cam.is_ortho:  # the control points' box, centred, spans FRAME_FILL of the tight side
            assert fill == pytest.approx(batch.FRAME_FILL, abs=1e-6), spec
        else:  # Camera.three_quarter: 85% about the target, so less for a scene off-centre in the view
            assert 0.6 < fill <= batch.FRAME_FILL + 1e-6, spec
    assert batch.view_camera(scene, "top", size).is_ortho
    assert not batch.view_camera(scene, "orbit:4:0", size).is_ortho
    front = batch.view_camera(scene, "front", size)
    assert np.allclose(np.asarray(front.target) - np.asarray(front.eye), [0, np.linalg.norm(
        np.asarray(front.target) - np.asarray(front.eye)), 0])  # looks along +y


# ---------------------------------------------------------------------------- the local pool
def _cli_camera_args(scene_path, spec, size) -> list:
    from gbuffer_npr import load_scene

    if spec == "scene":
        return []
    cam = batch.view_camera(load_scene(scene_path), spec, size)
    vec = lambda v: ",".join(repr(float(x)) for x in v)  # noqa: E731
    args = [f"--eye={vec(cam.eye)}", f"--target={vec(cam.target)}", f"--up={vec(cam.up)}"]
    return args + ([f"--ortho={cam.ortho_height!r}"] if cam.is_ortho else [f"--fov={cam.fov_y_deg!r}"])


def test_local_pool_gives_the_images_of_render(local_run, tmp_path):
    man, out = local_run
    jobs = batch.parse_manifest(man)
    rows = _rows(out)
    assert len(rows) == len(jobs) == 12
    assert [(r["view"], r["status"]) for r in rows] == [(j["view"], "ok") for j in jobs]
    assert all(int(r["triangles"]) > 0 and float(r["seconds"]) > 0 and r["key"] for r in rows)
    assert len({r["worker"] for r in rows}) <= 2
    size = f"{SIZE[0]}x{SIZE[1]}"
    for job in jobs:
        ref = tmp_path / f"{job['stem']}-{job['view']}.png"
        style = [a for k in job["style"] for a in CLI_STYLE[k]]
        if isinstance(job["view_spec"], dict):
            c = job["view_spec"]
            cam = [f"--eye={','.join(map(str, c['eye']))}", f"--target={','.join(map(str, c['target']))}",
                   f"--fov={c['fov_y_deg']}"]
        else:
            cam = _cli_camera_args(job["scene"], job["view_spec"], SIZE)
        assert cli.main(["render", job["scene"], "--size", size, *cam, *style, "--out", str(ref)]) == 0
        got = (out / job["stem"] / f"{job['view']}.png").read_bytes()
        assert got == ref.read_bytes(), f"{job['stem']}/{job['view']}.png differs from render"
        assert (out / job["stem"] / f"{job['view']}.key").is_file()


def test_all_outputs_match_their_commands(tmp_path):
    """png, svg, edges, gbuffer and check of one job against render, edges, gbuffer and check."""
    scene = os.path.join(DATA, "teapot.bpt")
    man = _manifest(tmp_path, [{"scene": scene, "views": ["scene"], "size": "64x48",
                                "outputs": ["png", "svg", "edges", "gbuffer", "check"]}])
    out = tmp_path / "out"
    p = _batch(man, "--out", str(out), "--workers", "1")
    assert p.returncode == 0, p.stderr
    (row,) = _rows(out)
    assert row["status"] == "ok" and 0 < float(row["f1"]) <= 1
    for stage in ("load", "tessellate", "render", "edges", "gbuffer", "check", "write"):
        assert float(row[f"{stage}_s"]) >= 0
    d = out / "teapot"
    for ext in (".png", ".svg"):
        cmd = "render" if ext == ".png" else "edges"
        assert cli.main([cmd, scene, "--size", "64x48", "--out", str(tmp_path / f"ref{ext}")]) == 0
        assert (d / f"scene{ext}").read_bytes() == (tmp_path / f"ref{ext}").read_bytes(), ext
    for cmd in ("edges", "gbuffer"):
        assert cli.main([cmd, scene, "--size", "64x48", "--out", str(tmp_path / f"{cmd}.npz")]) == 0
        with np.load(tmp_path / f"{cmd}.npz") as ref, np.load(d / f"scene.{cmd}.npz") as got:
            assert sorted(ref.files) == sorted(got.files)
            for k in ref.files:
                np.testing.assert_array_equal(got[k], ref[k], err_msg=f"{cmd} {k}")
    assert cli.main(["check", scene, "--size", "64x48", "--out", str(tmp_path / "check.json")]) == 0
    assert json.loads((d / "scene.check.json").read_text()) == json.loads((tmp_path / "check.json").read_text())
    assert float(row["f1"]) == pytest.approx(json.loads((tmp_path / "check.json").read_text())["f1"], abs=1e-6)


def test_a_corrupt_file_fails_its_own_jobs_only(tmp_path):
    hostile = tmp_path / "hostile.json"
    hostile.write_text('{"parts": [{"name": "x", "surfaces": [{"degree_u": 1e308, "degree_v": NaN}]}]}')
    man = _manifest(tmp_path, [
        {"scene": os.path.join(DATA, "teapot.bpt"), "views": ["iso", "front"], "size": "48x48"},
        {"scene": os.path.join(CORRUPT, "cube_truncated.igs"), "views": ["iso", "top"], "size": "48x48"},
        {"scene": str(hostile), "views": ["side"], "size": "48x48"},
        {"scene": "missing.bpt", "size": "48x48"},
        {"scene": os.path.join(DATA, "newell_teaspoon_schneider1990.txt"), "views": ["side"], "size": "48x48"},
    ])
    out = tmp_path / "out"
    p = _batch(man, "--out", str(out), "--workers", "2")
    assert p.returncode == 1, p.stderr
    rows = {(r["scene"].rsplit("/", 1)[-1], r["view"]): r for r in _rows(out)}
    assert len(rows) == 7
    for k in [("teapot.bpt", "iso"), ("teapot.bpt", "front"), ("newell_teaspoon_schneider1990.txt", "side")]:
        assert rows[k]["status"] == "ok", rows[k]
    for k, says in [(("cube_truncated.igs", "iso"), "cube_truncated.igs"), (("cube_truncated.igs", "top"), "truncated"),
                    (("hostile.json", "side"), "hostile.json"), (("missing.bpt", "iso"), "cannot read")]:
        r = rows[k]
        assert r["status"] == "error" and r["exit_code"] == "2" and says in r["error"], r
        assert "\n" not in r["error"]
    assert not (out / "cube_truncated").exists() or not any((out / "cube_truncated").iterdir())
    assert "7 jobs: 3 ok, 0 skipped, 4 failed" in p.stdout


# ---------------------------------------------------------------------------- failures of one job
def hang_or_crash(job):
    """A job function for the pool tests: `front` never returns, `side` kills its process."""
    if job["view"] == "front":
        time.sleep(600)
    if job["view"] == "side":
        os.kill(os.getpid(), signal.SIGKILL)
    return batch.run_job(job)


def test_pool_records_a_hung_job_and_a_crashing_job_and_goes_on(tmp_path):
    jobs = batch.parse_manifest(_manifest(tmp_path, [
        {"scene": os.path.join(DATA, "teapot.bpt"), "views": ["iso", "front", "side", "top"], "size": "32x32"}]))
    for j in jobs:
        j.update(out=str(tmp_path), timeout=4.0, sha256="x", key="k")  # a fresh worker's first job takes ~1.5 s
    rows = dict(batch.run_local(jobs, workers=1, timeout=4.0, func=hang_or_crash))
    assert sorted(rows) == [0, 1, 2, 3]
    assert rows[0]["status"] == "ok" and rows[3]["status"] == "ok"
    assert rows[1]["status"] == "error" and "timed out" in rows[1]["error"] and rows[1]["exit_code"] == 1
    assert rows[2]["status"] == "error" and "died" in rows[2]["error"] and rows[2]["exit_code"] == 1


def test_job_timeout_between_stages_and_no_egl_are_rows(tmp_path, monkeypatch):
    (job,) = batch.parse_manifest(_manifest(tmp_path, [{"scene": os.path.join(DATA, "teapot.bpt"), "size": "32x32"}]))
    job.update(out=str(tmp_path), sha256="x", key="k", timeout=1e-9)
    row = batch.run_job(job)
    assert row["status"] == "error" and row["exit_code"] == 1 and "timed out" in row["error"]
    assert not (tmp_path / "teapot" / "iso.png").exists()

    import gbuffer_npr.gl as gl
    from gbuffer_npr.errors import GLError

    def no_egl():
        raise GLError("no libEGL found: install Mesa's EGL")

    monkeypatch.setattr(gl, "create_context", no_egl)
    job["timeout"] = None
    got = []
    t = threading.Thread(target=lambda: got.append(batch.run_job(job)))  # a thread of its own: no context yet
    t.start()
    t.join()
    (row,) = got
    assert row["status"] == "error" and row["exit_code"] == 3 and row["error"].startswith("OpenGL: no libEGL")


# ---------------------------------------------------------------------------- kill and resume
def _state(out) -> dict:
    """(stem/view) -> {file: (inode, mtime_ns)} for every job that has a key file."""
    st = {}
    for key in out.glob("*/*.key"):
        rec = json.loads(key.read_text())
        st[key.relative_to(out).as_posix()[:-4]] = {n: (os.stat(out / n).st_ino, os.stat(out / n).st_mtime_ns)
                                                    for n in rec["outputs"]}
    return st


def test_a_run_killed_halfway_resumes_with_no_job_done_twice(tmp_path):
    man = _manifest(tmp_path, [{"scene": os.path.join(DATA, "teapot.bpt"), "views": ["orbit:24"], "size": "96x96",
                                "outputs": ["png", "edges", "gbuffer"]}])
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "gbuffer_npr", "batch", man, "--out", str(out), "--workers", "1"],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "index.csv").exists() and sum(r["status"] == "ok" for r in _rows(out)) >= 3:
                break
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the batch process and its workers, mid-job
        proc.wait()
    first = _rows(out)  # the index a killed run leaves: whole rows of finished jobs
    assert 3 <= len(first) < 24 and all(r["status"] == "ok" for r in first)
    before = _state(out)
    assert {f"teapot/{r['view']}" for r in first} <= set(before)
    for job_files in before.values():  # no final file is partial
        for name in job_files:
            if name.endswith(".png"):
                import cv2

                assert cv2.imread(str(out / name)) is not None, name
            else:
                with np.load(out / name) as z:
                    assert len(z.files) > 0
    p = _batch(man, "--out", str(out), "--workers", "2")
    assert p.returncode == 0, p.stderr
    second = _rows(out)
    assert len(second) == 24
    skipped = {f"teapot/{r['view']}" for r in second if r["status"] == "skipped"}
    done = {f"teapot/{r['view']}" for r in second if r["status"] == "ok"}
    assert skipped == set(before) and len(done) == 24 - len(before) and not skipped & done
    after = _state(out)
    for job, files in before.items():  # the jobs done before the kill were not done again
        assert after[job] == files, job
    assert sorted(p.name for p in out.rglob(".tmp-*")) == []
    p = _batch(man, "--out", str(out), "--workers", "2")  # a third run has nothing to do
    assert p.returncode == 0 and {r["status"] for r in _rows(out)} == {"skipped"}


def test_a_changed_scene_or_style_is_redone(tmp_path):
    scene = tmp_path / "t.bpt"
    shutil.copy(os.path.join(DATA, "teapot.bpt"), scene)
    line = {"scene": "t.bpt", "views": ["top"], "size": "32x32"}
    man = _manifest(tmp_path, [line])
    out = str(tmp_path / "out")
    assert batch.run_batch(man, out, workers=1, progress=False)[1] == 0
    assert batch.run_batch(man, out, workers=1, progress=False)[0][0]["status"] == "skipped"
    man = _manifest(tmp_path, [dict(line, style={"shading": "none"})])
    assert batch.run_batch(man, out, workers=1, progress=False)[0][0]["status"] == "ok"
    scene.write_bytes(scene.read_bytes() + b"\n")
    assert batch.run_batch(man, out, workers=1, progress=False)[0][0]["status"] == "ok"
    man = _manifest(tmp_path, [dict(line, style={"shading": "none"}, outputs=["png", "svg"])])
    rows, rc = batch.run_batch(man, out, workers=1, progress=False)
    assert rc == 0 and rows[0]["status"] == "ok" and rows[0]["outputs"] == "t/top.png t/top.svg"


# ---------------------------------------------------------------------------- Ray and Dask
@pytest.mark.parametrize("engine, lib", [("ray", "ray"), ("dask", "distributed")])
def test_cluster_engines_give_the_local_pool_images(local_run, tmp_path, engine, lib):
    pytest.importorskip(lib, reason=f"--engine {engine} needs {lib}: pip install -e \".[test]\" brings it")
    man, local_out = local_run
    out = tmp_path / "out"
    p = _batch(man, "--out", str(out), "--engine", engine, "--workers", "2")
    assert p.returncode == 0, p.stderr
    rows = _rows(out)
    assert len(rows) == 12 and {r["status"] for r in rows} == {"ok"}
    for r in rows:
        name = r["outputs"]
        assert (out / name).read_bytes() == (local_out / name).read_bytes(), f"{engine}: {name}"


# ---------------------------------------------------------------------------- engine settings
REPORTED_VARS = tuple(batch.WORKER_ENV) + ("MALLOC_TRIM_THRESHOLD_",)


def report_env(job):
    """A job function that records its worker's environment, priority and Dask's profiler
    setting instead of rendering."""
    dask = sys.modules.get("dask")
    row = {"line": job["line"], "scene": job["scene_text"], "view": job["view"], "status": "ok", "error": "",
           "exit_code": 0, "worker": f"host:{os.getpid()}", "nice": os.nice(0),
           "profile": "" if dask is None else str(dask.config.get("distributed.worker.profile.enabled"))}
    row.update({f"env_{k}": os.environ.get(k, "-") for k in REPORTED_VARS})
    return row


@pytest.mark.parametrize("engine, lib", [("local", None), ("ray", "ray"), ("dask", "distributed")])
def test_every_engine_starts_its_workers_with_the_same_threads(tmp_path, monkeypatch, engine, lib):
    if lib:
        pytest.importorskip(lib, reason=f"--engine {engine} needs {lib}: pip install -e \".[test]\" brings it")
    if engine == "ray":
        import ray.cloudpickle

        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # Ray's workers lack tests/ on sys.path
    for k in REPORTED_VARS:
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")  # the driver's own setting wins
    man = _manifest(tmp_path, [{"scene": os.path.join(DATA, "teapot.bpt"), "views": ["iso", "top", "front", "side"]}])
    rows, rc = batch.run_batch(man, str(tmp_path / "out"), engine=engine, workers=2, progress=False, func=report_env)
    assert rc == 0 and len(rows) == 4
    want = {"env_OMP_NUM_THREADS": "1", "env_MKL_NUM_THREADS": "1", "env_OPENBLAS_NUM_THREADS": "2",
            "env_MALLOC_TRIM_THRESHOLD_": "-"}
    for r in rows:
        assert {k: r[k] for k in want} == want, r
        # the driver's priority; a local Ray's workers keep Ray's nice 15, below its daemons
        assert r["nice"] == (min(19, os.nice(0) + 15) if engine == "ray" else os.nice(0))
        if engine == "dask":
            assert r["profile"] == "False"
    # the driver's environment is as it was
    assert [os.environ.get(k) for k in REPORTED_VARS] == [None, "2", None, None]


class _FifoCluster:
    """One worker running submitted jobs in order on a fake clock: job i takes durations[i]
    seconds (inf: until cancelled); each poll advances the clock by a second."""

    def __init__(self, durations):
        self.durations, self.clock, self.queue, self.started, self.most_in_flight = durations, 0.0, [], None, 0

    def monotonic(self):
        return self.clock

    def submit(self, job):
        self.queue.append(job["line"])
        if self.started is None:
            self.started = self.clock
        return job["line"]

    def _next(self):
        self.queue.pop(0)
        self.started = self.clock if self.queue else None

    def wait_some(self, handles):
        self.most_in_flight = max(self.most_in_flight, len(handles))
        self.clock += 1.0
        if self.queue and self.clock - self.started >= self.durations[self.queue[0]]:
            h = self.queue[0]
            self._next()
            return [(h, {"line": h, "status": "ok"}, None)]
        return []

    def cancel(self, h):
        if self.queue and self.queue[0] == h:
            self._next()
        else:
            self.queue.remove(h)


def test_cluster_loop_queues_a_job_behind_each_slot_and_times_only_running_ones(monkeypatch):
    fake = _FifoCluster([math.inf, 12.0, 3.0, 3.0])
    monkeypatch.setattr(batch, "time", type("FakeTime", (), {"monotonic": staticmethod(fake.monotonic)}))
    jobs = [{"line": i, "scene_text": "s", "view": f"v{i}", "size": [1, 1]} for i in range(4)]
    # timeout 10 s plus a grace of 5: job 0 hangs and is cancelled at 16 s; job 1, queued behind
    # it since 0 s, runs 16-28 s and must not be timed out with it
    rows = dict(batch._slots_loop(jobs, 1, 10.0, fake.submit, fake.wait_some, fake.cancel, str))
    assert rows[0]["status"] == "error" and "timed out" in rows[0]["error"]
    assert [rows[i]["status"] for i in (1, 2, 3)] == ["ok"] * 3
    assert fake.most_in_flight == batch.QUEUED_PER_SLOT == 2
    assert fake.clock == 16 + 12 + 3 + 3
