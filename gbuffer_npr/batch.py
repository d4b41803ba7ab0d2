"""`gbuffer-npr batch`: every (scene, view) job of a JSON Lines manifest, on one machine or on a
Ray or Dask cluster (docs/contract.md section 3).

A manifest line is one object::

    {"scene": "parts/bracket.igs", "views": ["iso", "front", "orbit:8", {"name": "close", "eye": [..],
     "target": [..]}], "style": {"line_weights": "one"}, "outputs": ["png", "svg", "check"],
     "size": "1024x1024", "tol_px": 0.5}

Only "scene" is required (views default ["iso"], outputs ["png"], size 1024x1024, tol_px 0.5).
Relative paths are relative to the manifest.  Views are the presets iso, front, top, side
(orthographic, framed on the control points, whose hull holds every surface), orbit:N (N
perspective views around the scene's up axis, 30 degrees above the horizon, named
orbit-K-of-N) and scene (the scene file's own camera, else the default three-quarter view), or
cameras in the scene-file format with an optional "name".  "style" holds fields of
`gbuffer_npr.Style` laid over the scene file's style.  Every line is checked before any work:
a bad one is an `InputError` naming the manifest and its line (exit 2).

Outputs of the job (scene, view) go to DIR/<scene stem>/<view><ext> (`OUTPUTS`), each written
atomically, and DIR/<scene stem>/<view>.key records the job's key (a hash of the scene file's
bytes, the view, the style, the size, tol_px and the package version) once all of them are
written; a rerun skips a job whose key matches and whose outputs exist.  DIR/index.csv
(`COLUMNS`) is rewritten atomically as jobs finish, so a killed run leaves a consistent index.

`run_job` is the one job function every engine runs: it never raises for a bad scene or a
missing OpenGL, it returns the job's index row (status error, the exit status the single
command would have given: 2 bad input or over the memory budget, 3 no usable OpenGL, 1 a
timeout or anything else).  Each worker process (or thread) keeps one GL context for all its
jobs, made on its first job.
"""
from __future__ import annotations

import collections
import csv
import glob
import hashlib
import io
import json
import math
import os
import re
import socket
import sys
import threading
import time
import warnings
from dataclasses import replace

from .errors import GLError, InputError

#: output name -> file suffix after the view name
OUTPUTS = {"png": ".png", "svg": ".svg", "edges": ".edges.npz", "gbuffer": ".gbuffer.npz", "check": ".check.json"}
KEY_SUFFIX = ".key"
LINE_KEYS = {"scene", "views", "style", "outputs", "size", "tol_px"}
PRESETS = ("iso", "front", "top", "side", "scene")
#: view directions (toward the eye) and screen ups of the orthographic presets, in the frame
#: whose z is the scene's up axis: front looks along +y, side along -x, top down -z
PRESET_FRAMES = {"iso": ((1.0, -1.0, 1.0), (0.0, 0.0, 1.0)), "front": ((0.0, -1.0, 0.0), (0.0, 0.0, 1.0)),
                 "side": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)), "top": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0))}
ORBIT_ELEVATION_DEG = 30.0
ORBIT_MAX = 360
FRAME_FILL = 0.85  # share of the image the framed control points span (as Camera.three_quarter)
CHECK_TOL_PX = 1.5  # check's match tolerance (the command's default)
VIEW_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$")
COLUMNS = ["line", "scene", "view", "status", "seconds", "error", "exit_code", "load_s", "tessellate_s",
           "render_s", "edges_s", "gbuffer_s", "check_s", "write_s", "triangles", "f1", "warnings", "outputs",
           "size", "worker", "key"]
STAGES = ("load", "tessellate", "render", "edges", "gbuffer", "check", "write")
INSTALL_CLUSTER = 'pip install "gbuffer-npr[cluster]"'
ENGINES = ("local", "ray", "dask")
QUEUED_PER_SLOT = 2  # cluster engines: jobs in flight per worker slot (one running, one queued)
INDEX_EVERY_S = 0.5  # the index is rewritten at most this often while jobs finish (and at the end)


def _version() -> str:
    from . import __version__

    return __version__


# ---------------------------------------------------------------------------- the manifest
def _one_line(msg: str, limit: int = 300) -> str:
    msg = " ".join(str(msg).split())
    return msg if len(msg) <= limit else msg[:limit - 3] + "..."


def parse_size(text, where: str) -> tuple:
    if not isinstance(text, str) or not re.fullmatch(r"\s*\d+\s*[xX]\s*\d+\s*", text):
        raise InputError(f"{where}: size wants \"WxH\" (e.g. \"1024x768\"), got {json.dumps(text)[:40]}")
    w, h = (int(x) for x in text.lower().split("x"))
    if w < 1 or h < 1:
        raise InputError(f"{where}: size must be at least 1x1, got {text!r}")
    return (w, h)


def _parse_views(views, where: str) -> list:
    """[(name, spec)]: spec a preset string ("iso", "orbit:8:3" for view 3 of 8) or a camera dict."""
    from .loaders.json_scene import parse_camera

    if not isinstance(views, list) or not views:
        raise InputError(f"{where}: views must be a non-empty list of presets ({', '.join(PRESETS)}, orbit:N) "
                         "or camera objects")
    out = []
    for i, v in enumerate(views, 1):
        if isinstance(v, str):
            m = re.fullmatch(r"orbit:(\d+)", v)
            if m:
                n = int(m.group(1))
                if not 1 <= n <= ORBIT_MAX:
                    raise InputError(f"{where}: {v!r} wants 1 to {ORBIT_MAX} views")
                w = len(str(n - 1))
                out.extend((f"orbit-{k:0{w}d}-of-{n}", f"orbit:{n}:{k}") for k in range(n))
            elif v in PRESETS:
                out.append((v, v))
            else:
                raise InputError(f"{where}: unknown view {json.dumps(v)[:40]} (presets: {', '.join(PRESETS)}, "
                                 "orbit:N, or a camera object)")
        elif isinstance(v, dict):
            cam = dict(v)
            name = cam.pop("name", f"camera-{i}")
            if not isinstance(name, str) or not VIEW_NAME.match(name):
                raise InputError(f"{where}: view {i}: name must be letters, digits, '.', '_' or '-' "
                                 f"(a file name), got {json.dumps(name)[:40]}")
            parse_camera(cam, f"{where}: view {i} ({name})")  # checked here, rebuilt by the job
            out.append((name, cam))
        else:
            raise InputError(f"{where}: view {i} must be a preset name or a camera object")
    names = collections.Counter(n for n, _ in out)
    dup = [n for n, c in names.items() if c > 1]
    if dup:
        raise InputError(f"{where}: view {dup[0]!r} is listed twice")
    return out


def _parse_style(style, where: str) -> dict:
    """The style fields as given, under their Style names (checked as a scene file's "style")."""
    from .loaders.json_scene import parse_style
    from .scene import style_fields

    if not isinstance(style, dict):
        raise InputError(f"{where}: style must be an object of gbuffer_npr.Style fields")
    style = style_fields(style, f"{where}: style")
    parse_style(style, f"{where}: style")
    return {k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in sorted(style.items())}


def parse_manifest(path: str) -> list:
    """The jobs of a JSON Lines manifest, one dict per (scene, view), in manifest order.

    Raises
    ------
    InputError
        An unreadable manifest, no jobs, or a bad line (its number in the message): bad JSON,
        an unknown key, a bad view, style, output or size, two jobs writing the same files.
    """
    from .loaders import LOADERS

    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise InputError(f"{path}: cannot read the manifest ({e.strerror or e})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = raw[:e.start].count(b"\n") + 1
        raise InputError(f"{path}, line {line}: not UTF-8 text") from None
    base = os.path.dirname(os.path.abspath(path))
    known_ext = set(LOADERS) | {".txt", ".newell", ".teaset"}
    jobs, seen = [], {}
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        where = f"{path}, line {n}"
        try:
            obj = json.loads(line)
        except (ValueError, RecursionError) as e:
            raise InputError(f"{where}: not JSON ({_one_line(e, 120)})") from None
        if not isinstance(obj, dict):
            raise InputError(f"{where}: a line must be a JSON object with a \"scene\"")
        unknown = sorted(set(obj) - LINE_KEYS)
        if unknown:
            raise InputError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(sorted(LINE_KEYS))})")
        scene = obj.get("scene")
        if not isinstance(scene, str) or not scene.strip():
            raise InputError(f"{where}: \"scene\" must be a file path")
        ext = os.path.splitext(scene)[1].lower()
        if ext not in known_ext:
            raise InputError(f"{where}: scene {scene!r} has {('extension ' + repr(ext)) if ext else 'no extension'}; "
                             f"known: {', '.join(sorted(known_ext))}")
        scene_path = os.path.normpath(os.path.join(base, os.path.expanduser(scene)))
        stem = os.path.splitext(os.path.basename(scene_path))[0]
        if not stem or stem in (".", "..") or stem == "index.csv" or stem.startswith("."):
            raise InputError(f"{where}: scene {scene!r} has no usable file stem for its output folder")
        views = _parse_views(obj.get("views", ["iso"]), where)
        style = _parse_style(obj.get("style", {}), where)
        outputs = obj.get("outputs", ["png"])
        if (not isinstance(outputs, list) or not outputs or not all(isinstance(o, str) for o in outputs)
                or len(set(outputs)) != len(outputs)):
            raise InputError(f"{where}: outputs must be a non-empty list of distinct names among {', '.join(OUTPUTS)}")
        bad = [o for o in outputs if o not in OUTPUTS]
        if bad:
            raise InputError(f"{where}: unknown output {bad[0]!r} (known: {', '.join(OUTPUTS)})")
        size = parse_size(obj.get("size", "1024x1024"), where)
        tol = obj.get("tol_px", 0.5)
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol) or tol <= 0:
            raise InputError(f"{where}: tol_px must be a number > 0, got {json.dumps(tol)[:40]}")
        for name, spec in views:
            other = seen.get((stem, name))
            if other is not None:
                raise InputError(f"{where}: scene {scene!r} view {name!r} writes {stem}/{name}.* as line "
                                 f"{other} does (one scene stem and view per job)")
            seen[(stem, name)] = n
            jobs.append({"line": n, "scene_text": scene, "scene": scene_path, "stem": stem, "view": name,
                         "view_spec": spec, "style": style, "outputs": list(outputs), "size": list(size),
                         "tol_px": float(tol)})
    if not jobs:
        raise InputError(f"{path}: the manifest has no jobs (one JSON object per line)")
    return jobs


# ---------------------------------------------------------------------------- keys and resume
def file_sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def job_key(job: dict) -> str:
    """sha256 of what decides the job's outputs: the scene file's bytes (its hash), the view,
    the style, the size, tol_px and the package version."""
    doc = {"scene": job["sha256"], "view": [job["view"], job["view_spec"]], "style": job["style"],
           "size": job["size"], "tol_px": job["tol_px"], "version": _version()}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def output_names(job: dict) -> list:
    """The job's output files, relative to DIR."""
    return [f"{job['stem']}/{job['view']}{OUTPUTS[o]}" for o in job["outputs"]]


def key_path(job: dict) -> str:
    return os.path.join(job["out"], job["stem"], job["view"] + KEY_SUFFIX)


def done_before(job: dict) -> dict | None:
    """The row a previous run recorded for this job when its key file matches the job's key
    and every output it asks for exists; else None."""
    try:
        with open(key_path(job), "rb") as f:
            rec = json.loads(f.read())
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("key") != job["key"]:
        return None
    have = set(rec.get("outputs") or ())
    names = output_names(job)
    if not all(n in have and os.path.isfile(os.path.join(job["out"], n)) for n in names):
        return None
    return rec.get("row") if isinstance(rec.get("row"), dict) else {}


def remove_partial(out: str, job: dict) -> None:
    """Temporary files the atomic writer left for this job's outputs (a writer killed between
    write and rename); the final names are never partial."""
    for o in list(OUTPUTS.values()) + [KEY_SUFFIX]:
        for p in glob.glob(os.path.join(glob.escape(os.path.join(out, job["stem"])),
                                        f".tmp-*-{glob.escape(job['view'] + o)}")):
            try:
                os.unlink(p)
            except OSError:
                pass


# ---------------------------------------------------------------------------- cameras
def _frame(up) -> tuple:
    """An orthonormal frame (x, y, z) with z along the scene's up axis (x, y the world's when
    up is +z)."""
    import numpy as np

    z = np.asarray(up, float)
    z = z / np.linalg.norm(z)
    for cand in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)):
        x = np.asarray(cand) - np.dot(cand, z) * z
        if np.linalg.norm(x) > 0.5:
            x /= np.linalg.norm(x)
            return x, np.cross(z, x), z
    raise InputError("scene up axis is degenerate")  # unreachable for a unit z


def view_camera(scene, spec, size):
    """The camera of a view spec (near/far fitted): a preset, "orbit:N:K" or a camera dict."""
    import numpy as np

    from .camera import Camera
    from .loaders.json_scene import parse_camera

    if isinstance(spec, dict):
        return scene.resolved_camera(size, parse_camera(spec, "view camera"))
    if spec == "scene":
        return scene.resolved_camera(size)
    lo, hi = scene.bounds()
    pts = scene.control_points()
    if len(pts) > 20000:
        pts = pts[np.linspace(0, len(pts) - 1, 20000).astype(int)]
    fx, fy, fz = _frame(scene.up)
    W, H = size
    aspect = W / H
    if spec.startswith("orbit:"):
        _, n, k = spec.split(":")
        az = 2.0 * math.pi * int(k) / int(n)
        el = math.radians(ORBIT_ELEVATION_DEG)
        d = math.sin(az) * math.cos(el) * fx - math.cos(az) * math.cos(el) * fy + math.sin(el) * fz
        cam = Camera.three_quarter(lo, hi, up=tuple(fz), aspect=aspect, direction=tuple(d), points=pts)
        return scene.resolved_camera(size, cam)
    (a, b, c), (ua, ub, uc) = PRESET_FRAMES[spec]
    d = a * fx + b * fy + c * fz
    d = d / np.linalg.norm(d)
    up = ua * fx + ub * fy + uc * fz
    centre = 0.5 * (lo + hi)
    probe = Camera(eye=tuple(centre + d), target=tuple(centre), up=tuple(up), projection="orthographic",
                   ortho_height=1.0)
    pv = probe.to_view(pts)
    x0, x1 = float(pv[:, 0].min()), float(pv[:, 0].max())
    y0, y1 = float(pv[:, 1].min()), float(pv[:, 1].max())
    R = probe.rotation
    target = centre + 0.5 * (x0 + x1) * R[0] + 0.5 * (y0 + y1) * R[1]
    diag = float(np.linalg.norm(hi - lo)) or 1.0
    height = max(y1 - y0, (x1 - x0) / aspect) / FRAME_FILL or diag
    cam = Camera(eye=tuple(target + 2.0 * diag * d), target=tuple(target), up=tuple(up), projection="orthographic",
                 ortho_height=height)
    return scene.resolved_camera(size, cam)


# ---------------------------------------------------------------------------- the job
class JobTimeout(Exception):
    pass


_LOCAL = threading.local()  # per worker thread: its GL context, its Renderer and recently loaded scenes
SCENE_CACHE = 2  # scenes kept per worker: consecutive views of one scene load it once


def _context(size):
    """This thread's GL context, made on first use (a failure is retried on the next job)."""
    from .gl import create_context
    from .limits import check_image_size

    ctx = getattr(_LOCAL, "ctx", None)
    if ctx is None:
        ctx = _LOCAL.ctx = create_context()
    check_image_size(tuple(size), ctx)
    return ctx


def _renderer(ctx):
    """This thread's Renderer on `ctx`, kept across jobs (its shaders compile once per worker)."""
    from .render import Renderer

    r = getattr(_LOCAL, "renderer", None)
    if r is None or r.ctx is not ctx:
        _drop_renderer()
        r = _LOCAL.renderer = Renderer(ctx)
    return r


def _drop(name: str) -> None:
    """Forget this thread's `name` (a GL object) and release it, whatever state it is in."""
    obj = getattr(_LOCAL, name, None)
    setattr(_LOCAL, name, None)
    if obj is not None:
        try:
            obj.release()
        except Exception:
            pass


def _drop_renderer() -> None:
    _drop("renderer")


def _drop_context() -> None:
    _drop("renderer")  # its objects belong to the context
    _drop("ctx")


def _load(job: dict):
    from .loaders import load_scene

    cache = getattr(_LOCAL, "scenes", None)
    if cache is None:
        cache = _LOCAL.scenes = collections.OrderedDict()
    key = (job["scene"], job.get("sha256"))
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    scene = load_scene(job["scene"])
    cache[key] = scene
    while len(cache) > SCENE_CACHE:
        cache.popitem(last=False)
    return scene


def run_job(job: dict) -> dict:
    """Render every output of one (scene, view) job and write them; returns its index row.

    Every engine runs this function as it is.  Bad input, a missing OpenGL, a timeout
    (`job["timeout"]` seconds, checked between stages) and any other exception become a row
    with status "error"; only KeyboardInterrupt and SystemExit pass through.
    """
    t_start = time.monotonic()
    timeout = job.get("timeout")
    row = {"line": job["line"], "scene": job["scene_text"], "view": job["view"], "size": "x".join(map(str, job["size"])),
           "worker": f"{socket.gethostname()}:{os.getpid()}", "key": job.get("key", ""), "outputs": ""}
    stage_t = {}
    clock = [t_start]

    def stage(name):
        now = time.monotonic()
        stage_t[name] = stage_t.get(name, 0.0) + now - clock[0]
        clock[0] = now
        if timeout is not None and now - t_start > timeout:
            raise JobTimeout(f"timed out after {now - t_start:.1f} s (--job-timeout {timeout:g}) in {name}")

    gl_used = False
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                os.unlink(key_path(job))  # from here on the old key no longer vouches for the files
            except FileNotFoundError:
                pass
            files = _render_job(job, row, stage, _mark_gl)
        row["warnings"] = _one_line("; ".join(dict.fromkeys(str(w.message) for w in caught)), 300)
        row.update(status="ok", error="", exit_code=0, outputs=" ".join(files))
    except InputError as e:
        row.update(status="error", error=_one_line(e), exit_code=2)
    except GLError as e:
        row.update(status="error", error=_one_line(f"OpenGL: {e}"), exit_code=3)
        gl_used = True
    except JobTimeout as e:
        row.update(status="error", error=_one_line(e), exit_code=1)
    except MemoryError:
        row.update(status="error", error="out of memory", exit_code=1)
        gl_used = True
    except Exception as e:  # a bug or a hostile file the loaders did not foresee: this job only
        row.update(status="error", error=_one_line(f"{type(e).__name__}: {e}"), exit_code=1)
        gl_used = True
    if gl_used and getattr(_LOCAL, "gl_marked", False):
        _drop_context()  # a GL failure may leave the context unusable: the next job makes a new one
    _LOCAL.gl_marked = False
    row["seconds"] = round(time.monotonic() - t_start, 4)
    for s in STAGES:
        row[f"{s}_s"] = round(stage_t[s], 4) if s in stage_t else ""
    return row


def _mark_gl():
    _LOCAL.gl_marked = True


def _render_job(job: dict, row: dict, stage, mark_gl) -> list:
    from .edges import EdgeMaps
    from .io import atomic_write_bytes, encode_png

    scene = _load(job)
    style = replace(scene.style, **{k: (tuple(v) if isinstance(v, list) else v) for k, v in job["style"].items()})
    scene = replace(scene, style=style)
    size = tuple(job["size"])
    outputs = job["outputs"]
    stage("load")
    cam = view_camera(scene, job["view_spec"], size)
    ctx = _context(size)
    mark_gl()
    r = _renderer(ctx)
    blobs = {}
    try:
        cam = r.prepare(scene, cam, size, job["tol_px"])
        row["triangles"] = int(r.entry.mesh.n_triangles)
        stage("tessellate")
        if "png" in outputs:
            blobs["png"] = encode_png(r.render(scene, cam, size, style, job["tol_px"]))
            stage("render")
        em = None
        if any(o in outputs for o in ("svg", "edges", "check")):
            r.draw_gbuffer(cam, size)
            r.draw_edges(style.crease_angle, subpixel=False)
            em = EdgeMaps.from_bits(r.read_edge_bits())
            em.crossings = r.read_crossings()
            if "svg" in outputs:
                from .strokes import edges_to_svg

                blobs["svg"] = edges_to_svg(em.crossings, size, style).encode()
            if "edges" in outputs:
                blobs["edges"] = _npz(em.arrays())
            stage("edges")
        if "gbuffer" in outputs:
            blobs["gbuffer"] = _npz(r.read_gbuffer().arrays())
            stage("gbuffer")
    except BaseException:
        _drop_renderer()  # a pass that failed half-way leaves nothing behind for the next job
        raise
    if "check" in outputs:
        from .compare import check

        res = check(scene, cam, size, tol=CHECK_TOL_PX, crease_angle=style.crease_angle, tol_px=job["tol_px"],
                    edges=em, ctx=ctx)
        row["f1"] = "" if res.get("f1") is None else round(float(res["f1"]), 6)
        blobs["check"] = (json.dumps(res, separators=(",", ":")) + "\n").encode()
        stage("check")
    folder = os.path.join(job["out"], job["stem"])
    os.makedirs(folder, exist_ok=True)
    files = output_names(job)
    for o, name in zip(outputs, files):
        atomic_write_bytes(os.path.join(job["out"], name), blobs[o])
    stage("write")
    rec = {"key": job.get("key"), "outputs": files, "row": {k: row.get(k, "") for k in ("triangles", "f1", "worker")},
           "version": _version()}
    atomic_write_bytes(key_path(job), (json.dumps(rec, sort_keys=True) + "\n").encode())
    return files


def _npz(arrays: dict) -> bytes:
    import numpy as np

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def error_row(job: dict, message: str, exit_code: int = 1) -> dict:
    """The row of a job that never returned one (its worker died, it was killed at its timeout)."""
    row = {c: "" for c in COLUMNS}
    row.update(line=job["line"], scene=job["scene_text"], view=job["view"], status="error",
               error=_one_line(message), exit_code=exit_code, size="x".join(map(str, job["size"])),
               key=job.get("key", ""), seconds="")
    return row


# ---------------------------------------------------------------------------- the index
def write_index(path: str, rows: list) -> None:
    """index.csv, atomically: the rows in manifest order, `COLUMNS` first."""
    from .io import atomic_write_bytes

    extra = sorted({k for r in rows for k in r} - set(COLUMNS))
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS + extra, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k, "")) for k in COLUMNS + extra})
    atomic_write_bytes(path, buf.getvalue().encode())


def read_index(path: str) -> list:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# ---------------------------------------------------------------------------- engines
def check_engine(engine: str) -> None:
    """Refuse an engine whose library is missing (InputError, exit 2, with the install line)."""
    if engine not in ENGINES:
        raise InputError(f"batch: unknown engine {engine!r} (local, ray or dask)")
    mod = {"ray": "ray", "dask": "distributed"}.get(engine)
    if mod is None:
        return
    import importlib.util

    if importlib.util.find_spec(mod) is None:
        what = "Ray" if engine == "ray" else "Dask distributed"
        raise InputError(f"batch: --engine {engine} needs {what}, which is not installed: {INSTALL_CLUSTER}")


#: the environment every engine's worker processes start with, one worker per core: one thread
#: for the BLAS and OpenMP pools numpy's and the loaders' array work would otherwise start per
#: core in each worker.  A variable the driver's environment sets wins.  A cluster joined with
#: --address keeps its workers' own environment.
WORKER_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def worker_env() -> dict:
    """`WORKER_ENV` under the driver's own settings of those variables."""
    return {k: os.environ.get(k, v) for k, v in WORKER_ENV.items()}


class _environ:
    """Set environment variables for the processes started inside the block (a spawn pool's
    workers, Ray's daemons, Dask's nannies and workers), and restore the driver's after it."""

    def __init__(self, env: dict):
        self.env = dict(env)

    def __enter__(self):
        self.saved = {k: os.environ.get(k) for k in self.env}
        os.environ.update(self.env)
        return self

    def __exit__(self, *exc):
        for k, v in self.saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        return False


_STARTED = None  # in a local pool worker: the queue its jobs' starts are announced on


def _pool_init(started) -> None:
    global _STARTED
    _STARTED = started


def _pool_call(func, index: int, job: dict):
    if _STARTED is not None:
        _STARTED.put((index, os.getpid(), time.monotonic()))
    return func(job)


def run_local(jobs: list, workers: int, timeout: float | None = None, func=run_job):
    """Yield (index, row) as the jobs finish, on a spawn ProcessPoolExecutor of `workers`.

    Each job announces (index, pid, start time) on a SimpleQueue before it starts (written
    straight to a pipe, so it outlives a process killed a moment later), so the driver knows
    which process runs what since when.  A job past `timeout` (plus a grace for the job's own
    check between stages) has its process killed and is recorded as an error.  A process that
    dies (killed here, a crash, the out-of-memory killer) breaks the whole pool, and a new pool
    takes every job not finished.  When the pool broke without a kill from here, the jobs then
    running are suspects: one running at two such breaks is recorded as the worker's death.
    """
    import multiprocessing
    import signal
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    mp = multiprocessing.get_context("spawn")  # GL contexts do not survive fork
    started = mp.SimpleQueue()
    grace = 0.0 if timeout is None else max(1.0, 0.25 * timeout)
    strikes = collections.Counter()
    todo = list(range(len(jobs)))
    while todo:
        with _environ(worker_env()):  # the pool starts its processes as jobs are submitted
            pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=mp, initializer=_pool_init,
                                       initargs=(started,))
            futs = {pool.submit(_pool_call, func, i, jobs[i]): i for i in todo}
        todo = []
        running: dict = {}  # index -> (pid, start)
        killed: set = set()
        clean = False
        try:
            while futs:
                done, _ = wait(futs, timeout=0.2, return_when=FIRST_COMPLETED)
                while not started.empty():
                    i, pid, t0 = started.get()
                    running[i] = (pid, t0)
                for f in done:
                    i = futs.pop(f)
                    was_running = running.pop(i, None) is not None
                    try:
                        row = f.result()
                    except BrokenProcessPool:
                        if i in killed:
                            remove_partial(jobs[i]["out"], jobs[i])
                            yield i, error_row(jobs[i], f"timed out after {timeout:g} s (--job-timeout): its worker "
                                                        "process was killed", 1)
                            continue
                        if was_running and not killed:
                            strikes[i] += 1
                            remove_partial(jobs[i]["out"], jobs[i])
                        if strikes[i] >= 2:
                            yield i, error_row(jobs[i], "its worker process died while running it (twice): a crash "
                                                        "or the out-of-memory killer", 1)
                        else:
                            todo.append(i)
                        continue
                    except Exception as e:  # the job could not reach a worker (e.g. not picklable)
                        row = error_row(jobs[i], f"worker: {type(e).__name__}: {e}", 1)
                    yield i, row
                if timeout is not None:
                    now = time.monotonic()
                    for i, (pid, t0) in list(running.items()):
                        if i not in killed and now - t0 > timeout + grace:
                            killed.add(i)
                            try:
                                os.kill(pid, signal.SIGKILL)
                            except OSError:
                                pass
            clean = not todo
        finally:
            pool.shutdown(wait=clean, cancel_futures=True)
        todo.sort()


def _slots_loop(jobs, slots, timeout, submit, wait_some, cancel, describe_error):
    """The cluster engines' driver loop; yields (index, row).

    `slots` jobs run and as many more wait queued behind them on the cluster, so a worker that
    finishes one starts the next at once instead of idling for the round trip of its result to
    the driver and of the next job back.  Both engines start tasks in submission order, so the
    `slots` oldest unfinished tasks are taken as the running ones: a job's timeout runs from when
    it became one of them."""
    grace = 0.0 if timeout is None else max(5.0, 0.25 * timeout)
    queue = collections.deque(range(len(jobs)))
    flight: dict = {}  # handle -> [index, start or None], in submission order
    while queue or flight:
        while queue and len(flight) < QUEUED_PER_SLOT * slots:
            i = queue.popleft()
            flight[submit(jobs[i])] = [i, None]
        now = time.monotonic()
        for k, v in enumerate(flight.values()):
            if k >= slots:
                break
            if v[1] is None:
                v[1] = now
        for h, result, err in wait_some(list(flight)):
            i, _ = flight.pop(h)
            yield i, result if err is None else error_row(jobs[i], describe_error(err), 1)
        if timeout is not None:
            now = time.monotonic()
            for h, (i, t0) in list(flight.items()):
                if t0 is not None and now - t0 > timeout + grace:
                    flight.pop(h)
                    cancel(h)
                    yield i, error_row(jobs[i], f"timed out after {timeout:g} s (--job-timeout): cancelled", 1)


#: a local Ray's system settings: no metrics collection and no per-task event reports to the
#: GCS (what the dashboard and the state API would show), work its daemons and every worker
#: would otherwise do beside the jobs on the same cores.  Its workers keep Ray's nice 15, below
#: its daemons: at the driver's priority the jobs took longer (the daemons' work interleaved
#: with them on the same cores).
RAY_SYSTEM_CONFIG = {"enable_metrics_collection": False, "task_events_report_interval_ms": 0,
                     "enable_timeline": False}
#: a LocalCluster's settings: no statistical profiler in the workers (a stack sample of every
#: thread each 10 ms), the event loops' health tick each second instead of each 20 ms (in every
#: worker, the nannies and the scheduler, each tick takes the GIL from the job's thread), and
#: the nannies start the workers with `worker_env` only (Dask's own pre-spawn environment also
#: sets MALLOC_TRIM_THRESHOLD_, which slows the jobs' large arrays)
DASK_CONFIG = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s"}


def run_ray(jobs: list, workers: int | None, address: str | None, timeout: float | None = None, func=run_job):
    """Yield (index, row) as the jobs finish, each a Ray task of `func` (one CPU each), one
    queued behind each running one (`_slots_loop`).

    `address` None starts a local Ray of `workers` CPUs (no dashboard, `RAY_SYSTEM_CONFIG`, its
    workers with `worker_env`); "auto" or "ray://host:port" joins a cluster as it is set up.  A
    task past its timeout is cancelled with force (its worker process is killed)."""
    import ray

    own = not ray.is_initialized()
    if own:
        if address:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        else:
            with _environ(worker_env()):  # the raylet's environment is its workers'
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False,
                         _system_config=RAY_SYSTEM_CONFIG)
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(func)
        slots = max(1, int(ray.cluster_resources().get("CPU", workers or 1)))

        def wait_some(refs):
            ready, _ = ray.wait(refs, num_returns=1, timeout=0.2)
            out = []
            for r in ready:
                try:
                    out.append((r, ray.get(r), None))
                except Exception as e:  # the worker died, or the task could not run
                    out.append((r, None, e))
            return out

        yield from _slots_loop(jobs, slots, timeout, task.remote, wait_some,
                               lambda r: ray.cancel(r, force=True), _cluster_error)
    finally:
        if own:
            ray.shutdown()


def run_dask(jobs: list, workers: int | None, address: str | None, timeout: float | None = None, func=run_job):
    """Yield (index, row) as the jobs finish, each a Dask task of `func`.

    `address` None starts a LocalCluster of `workers` single-thread worker processes (spawned
    by nannies, with `worker_env` and `DASK_CONFIG`); "tcp://host:8786" joins a scheduler as it
    is set up.  One job waits queued behind each running one (`_slots_loop`).  Dask cannot stop a running task: one past its timeout
    is recorded as an error and released, and the job's own check between stages ends it at
    its next stage."""
    import logging

    import dask
    from distributed import Client, LocalCluster, wait as dwait

    cluster = None
    if address:
        client = Client(address)
    else:
        env = dict(worker_env(), PYTHONHASHSEED=os.environ.get("PYTHONHASHSEED", "6640"))
        with dask.config.set(dict(DASK_CONFIG, **{"distributed.nanny.pre-spawn-environ": env})), _environ(env):
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
        client = Client(cluster)
    try:
        slots = max(1, sum(client.nthreads().values()) or (workers or 1))

        def wait_some(futs):
            done, _ = dwait(futs, timeout=0.2, return_when="FIRST_COMPLETED") if futs else ((), ())
            out = []
            for f in done:
                try:
                    out.append((f, f.result(), None))
                except Exception as e:
                    out.append((f, None, e))
            return out

        def wait_or_timeout(futs):
            try:
                return wait_some(futs)
            except TimeoutError:  # nothing finished within the poll
                return []

        yield from _slots_loop(jobs, slots, timeout, lambda j: client.submit(func, j, pure=False), wait_or_timeout,
                               lambda f: f.cancel(), _cluster_error)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _cluster_error(e: Exception) -> str:
    return f"worker: {type(e).__name__}: {_one_line(e, 200)}"


# ---------------------------------------------------------------------------- the driver
def _lock(out: str):
    """An exclusive lock on DIR/.batch.lock for this run (released by the OS if the run dies)."""
    try:
        import fcntl
    except ImportError:  # no flock (Windows): runs are not guarded against each other
        return None
    # an empty file, never written: only its lock matters
    fd = os.open(os.path.join(out, ".batch.lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise InputError(f"batch: another gbuffer-npr batch is writing to {out}") from None
    return fd


def run_batch(manifest: str, out: str, engine: str = "local", workers: int | None = None, address: str | None = None,
              job_timeout: float | None = None, progress: bool | None = None, func=run_job) -> tuple:
    """Every job of `manifest` into `out`; returns (rows, exit status 0 all ok / 1 some failed).

    Raises InputError (exit 2) for a bad manifest, a missing engine library or an unusable DIR,
    before any job runs.  `progress` None shows the bar on a terminal only.
    """
    check_engine(engine)
    if address and engine == "local":
        raise InputError("batch: --address is for --engine ray or dask (the local engine runs on this machine)")
    if workers is not None and workers < 1:
        raise InputError(f"batch: --workers must be at least 1, got {workers}")
    if job_timeout is not None and not (math.isfinite(job_timeout) and job_timeout > 0):
        raise InputError(f"batch: --job-timeout must be > 0 seconds, got {job_timeout!r}")
    jobs = parse_manifest(manifest)
    out = os.path.abspath(os.fspath(out))
    if os.path.exists(out) and not os.path.isdir(out):
        raise InputError(f"batch: --out {out} is a file; give a folder")
    parent = os.path.dirname(out)
    if not os.path.isdir(parent):
        raise InputError(f"batch: --out {out}: the folder {parent} does not exist")
    os.makedirs(out, exist_ok=True)
    lock = _lock(out)
    try:
        return _run(jobs, out, engine, workers or os.cpu_count() or 1, address, job_timeout, progress, func)
    finally:
        if lock is not None:
            os.close(lock)


def _run(jobs, out, engine, workers, address, job_timeout, progress, func):
    index_path = os.path.join(out, "index.csv")
    rows: dict = {}
    hashes: dict = {}
    pending = []
    for i, job in enumerate(jobs):
        job["out"], job["timeout"] = out, job_timeout
        remove_partial(out, job)  # this run holds DIR's lock: any temporary file is a dead run's
        h = hashes.get(job["scene"])
        if h is None:
            try:
                h = file_sha256(job["scene"])
            except OSError as e:
                h = OSError(f"{job['scene_text']}: cannot read the scene ({e.strerror or e})")
            hashes[job["scene"]] = h
        if isinstance(h, OSError):
            job["sha256"], job["key"] = "", ""
            rows[i] = error_row(job, str(h), 2)
            continue
        job["sha256"] = h
        job["key"] = job_key(job)
        prev = done_before(job)
        if prev is not None:
            row = {c: "" for c in COLUMNS}
            row.update(prev)
            row.update(line=job["line"], scene=job["scene_text"], view=job["view"], status="skipped", seconds=0,
                       error="", exit_code=0, outputs=" ".join(output_names(job)), size="x".join(map(str, job["size"])),
                       key=job["key"])
            rows[i] = row
        else:
            pending.append(i)

    def flush():
        write_index(index_path, [rows[i] for i in sorted(rows)])

    flush()
    bar = _bar(len(jobs), len(rows), progress)
    n_err = sum(r["status"] == "error" for r in rows.values())
    last, every = time.monotonic(), INDEX_EVERY_S
    sub = [jobs[i] for i in pending]
    if engine == "local":
        stream = run_local(sub, workers, job_timeout, func)
    elif engine == "ray":
        stream = run_ray(sub, workers, address, job_timeout, func)
    else:
        stream = run_dask(sub, workers, address, job_timeout, func)
    try:
        for k, row in stream:
            i = pending[k]
            rows[i] = row
            n_err += row.get("status") == "error"
            if bar is not None:
                bar.update(1)
                if n_err:
                    bar.set_postfix(errors=n_err, refresh=False)
            now = time.monotonic()
            if now - last >= every:
                flush()
                last = time.monotonic()
                every = max(INDEX_EVERY_S, 10.0 * (last - now))  # the driver spends <= 10% rewriting it
    finally:
        stream.close()
        flush()
        if bar is not None:
            bar.close()
    ordered = [rows[i] for i in sorted(rows)]
    return ordered, (1 if any(r["status"] == "error" for r in ordered) else 0)


def _bar(total: int, initial: int, progress):
    if progress is False:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, initial=initial, unit="job", desc="batch", file=sys.stderr, dynamic_ncols=True,
                disable=None if progress is None else False, smoothing=0.1)


def summary(rows: list, out: str) -> str:
    c = collections.Counter(r["status"] for r in rows)
    return (f"batch: {len(rows)} jobs: {c.get('ok', 0)} ok, {c.get('skipped', 0)} skipped, {c.get('error', 0)} "
            f"failed; index {os.path.join(out, 'index.csv')}")
