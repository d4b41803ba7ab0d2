"""Hidden-line drawings: time per view and error of our geometric lines with exact visibility
(`geometric_lines`, ray casting on the NURBS) against OpenCascade's exact HLRBRep_Algo and
polygonal HLRBRep_PolyAlgo on the same models and views, in one run.

Models: the torus case (exact rational NURBS: error against the closed-form visible silhouette),
the Newell teapot (32 bicubic patches, handed to OpenCascade as B-spline faces) and CAD files
from tests/data/cad (read by OpenCascade itself; by our loaders for ours).  Views: orthographic
(both tools draw the same parallel projection), three per model around the scene's
three-quarter view, at SIZE px.

* ours: `geometric_lines(..., visibility="exact")` per view, its view-independent model
  (`LineModel.build` and the intersection curves) built once and reported apart (model_s); peak
  memory of the view (tracemalloc, numpy's allocations included) from one more run of it, apart
  from the timed ones (tracing every allocation slows numpy code several times over).
* peers: each (algorithm, model, view) in its own subprocess with a time limit (`--peer-timeout`,
  seconds), so a hang is a row ('timeout'), not a stall; the time is the HLR computation
  (projector, Update, the visible-edge extraction), not the file reading; PolyAlgo's mesh
  (BRepMesh at a deflection of 0.5 px) is timed with it.
* error: for the torus the visible points' distance (px) to the true visible curve, p99 and max,
  and the coverage of the true visible curve (fraction within 0.25 px); for the other models the
  symmetric disagreement (p99, px) between the peer's visible lines and ours, marked 'vs ours'
  (no truth there).
* baseline (`--baseline REV`): our exact visibility as of git revision REV (its
  `silhouettes/hlr.py`, loaded beside the working one) on the same views, a row 'ours@REV'
  interleaved with the others: before and after a change in one run.
* timing rules: OPENBLAS_NUM_THREADS=1, medians of `--repeats` interleaved repeats (ours, the
  baseline and the peers alternate per repeat); ratios are the method's time / our time in the
  same run.

    python benchmarks/bench_hlr.py [--quick] [--out bench-hlr] [--peer-timeout 120] [--repeats 3]
                                   [--models torus,teapot] [--baseline HEAD~1]
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import csv
import subprocess
import sys
import time
import tracemalloc

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
TESTS = os.path.join(ROOT, "tests")
SIZE = (1024, 1024)
CAD_FILES = ("occt_bearing.iges", "occt_as1-oc-214-mat.stp", "trimesh_featuretype.STEP")
QUICK_CAD = ("trimesh_featuretype.STEP",)


# ---------------------------------------------------------------------------- models and views
def model_paths(quick: bool) -> dict:
    out = {"torus": os.path.join(TESTS, "data", "cases", "torus.json"), "teapot": None}
    for f in (QUICK_CAD if quick else CAD_FILES):
        p = os.path.join(TESTS, "data", "cad", f)
        if os.path.exists(p):
            out[os.path.splitext(f)[0]] = p
    return out


def load(name, path):
    from gbuffer_npr import load_default_scene, load_scene

    return load_default_scene() if path is None else load_scene(path)


def views(scene, n: int):
    """Orthographic views around the scene's three-quarter view (azimuth steps of 40 deg)."""
    from gbuffer_npr import Camera

    base = scene.resolved_camera(SIZE)
    lo, hi = scene.bounds()
    c = 0.5 * (lo + hi)
    diag = float(np.linalg.norm(hi - lo))
    e = np.asarray(base.eye) - c
    out = []
    for k in range(n):
        a = np.radians(40.0 * k)
        R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        d = R @ e
        d = d / np.linalg.norm(d)
        out.append(Camera(eye=tuple(c + 2.0 * diag * d), target=tuple(c), up=base.up, projection="orthographic",
                          ortho_height=1.05 * diag))
    return out


# ---------------------------------------------------------------------------- ours
HLR_NAMES = ("RayCaster", "exact_visibility", "neighbour_pairs", "silhouette_project")


def baseline_hlr(rev: str):
    """gbuffer_npr/silhouettes/hlr.py as of git revision rev, as a module beside the working one."""
    import types

    src = subprocess.run(["git", "show", f"{rev}:gbuffer_npr/silhouettes/hlr.py"], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    name = "gbuffer_npr.silhouettes._hlr_baseline"
    mod = types.ModuleType(name)
    mod.__package__ = "gbuffer_npr.silhouettes"
    sys.modules[name] = mod
    exec(compile(src, f"{rev}:gbuffer_npr/silhouettes/hlr.py", "exec"), mod.__dict__)
    return mod


def ours(scene, cams):
    """Our view-independent model (timed) and a function running one view, run(cam,
    hlr_module=None, memory=False) -> (time, peak memory or None, curves, camera); hlr_module:
    exact visibility from this module (`baseline_hlr`) instead of the working one; memory: the
    peak traced instead of the time (nan)."""
    import gbuffer_npr.silhouettes as sil
    from gbuffer_npr.silhouettes import LineModel, default_level, geometric_lines, intersection_curves

    cam0 = scene.resolved_camera(SIZE, cams[0])
    t = time.perf_counter()
    model = LineModel.build(scene, default_level(scene, cam0, SIZE))
    model.intersections = intersection_curves(scene)  # view-independent, cached on the model
    t_model = time.perf_counter() - t

    def run(cam, hlr_module=None, memory=False):
        cam = scene.resolved_camera(SIZE, cam)
        saved = {k: getattr(sil, k) for k in HLR_NAMES}
        if hlr_module is not None:
            for k in HLR_NAMES:
                setattr(sil, k, getattr(hlr_module, k))
        if memory:
            tracemalloc.start()
        try:
            t0 = time.perf_counter()
            curves = geometric_lines(scene, cam, SIZE, model=model)
            dt = time.perf_counter() - t0
            peak = tracemalloc.get_traced_memory()[1] if memory else None
        finally:
            if memory:
                tracemalloc.stop()
            for k, v in saved.items():
                setattr(sil, k, v)
        return (np.nan if memory else dt), peak, curves, cam
    return t_model, run


def visible_polylines(curves):
    out = []
    for c in curves:
        v = np.asarray(c.visible, bool)
        px = np.asarray(c.px, float)
        if c.closed:
            v, px = np.r_[v, v[:1]], np.vstack([px, px[:1]])
        m = np.concatenate([[False], v, [False]]).astype(np.int8)
        for a, b in zip(np.nonzero(np.diff(m) == 1)[0], np.nonzero(np.diff(m) == -1)[0]):
            if b - a >= 2:
                out.append(px[a:b])
    return out


# ---------------------------------------------------------------------------- the peers (child process)
def _occ_shape(name, path):
    """The OpenCascade shape: the file itself (STEP/IGES), or our NURBS as B-spline faces sewn
    into a shell."""
    if path is not None and not path.endswith(".json"):
        from gbuffer_npr.loaders.step_occ import read_shape

        return read_shape(path)
    import tempfile

    from gbuffer_npr.loaders.step_occ import read_shape

    # this OCP build has no TColgp arrays to build B-spline faces from: hand OpenCascade the
    # surfaces as an IGES file of rational B-spline surfaces (entity 128), which it reads as faces
    fd, tmp = tempfile.mkstemp(suffix=".igs")
    os.close(fd)
    try:
        write_iges(load(name, path).surfaces, tmp)
        faces = read_shape(tmp)
    finally:
        os.remove(tmp)
    # sewn into one shell, and the edges between faces that meet smoothly marked as such, so that
    # patch seams are smooth edges (not drawn), as they are not lines of ours
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Sewing
    from OCP.BRepLib import BRepLib

    sew = BRepBuilderAPI_Sewing(1e-6)
    sew.Add(faces)
    sew.Perform()
    shape = sew.SewedShape()
    BRepLib.EncodeRegularity_s(shape, 1e-3)
    return shape


def _iges_lines(text: str, letter: str, width: int = 72, tail=None):
    out = []
    for k, chunk in enumerate(text):
        body = chunk.ljust(width) if tail is None else chunk.ljust(64) + f"{tail[k]:>8}"
        out.append(f"{body}{letter}{k + 1:>7}")
    return out


def write_iges(surfaces, path: str) -> None:
    """An IGES 5.3 file of untrimmed rational B-spline surfaces (entity 128, u fastest)."""
    def g(x):
        return f"{float(x):.15G}"

    def h(t):
        return f"{len(t)}H{t}"

    glob = [",", ";", h("gbuffer-npr"), h(os.path.basename(path)), h("gbuffer-npr"), h("bench_hlr"), "32", "38", "6",
            "308", "15", h("gbuffer-npr"), "1.0", "2", h("MM"), "1", "1.0", h("20260101.000000"), "1E-07", "0.0",
            h("bench"), h("bench"), "11", "0"]
    gtext, line = [], ""
    for tok in [f"1H{glob[0]}", f"1H{glob[1]}"] + glob[2:]:
        piece = tok + ("," if tok != glob[-1] else ";")
        if len(line) + len(piece) > 72:
            gtext.append(line)
            line = ""
        line += piece
    gtext.append(line)
    de, pd, pd_ptr = [], [], []
    for i, s in enumerate(surfaces):
        nu, nv = s.shape
        w = s.weights if s.weights is not None else np.ones((nu, nv))
        (u0, u1), (v0, v1) = s.domain
        toks = ["128", str(nu - 1), str(nv - 1), str(s.degree_u), str(s.degree_v), "0", "0",
                "1" if s.weights is None else "0", "0", "0"]
        toks += [g(x) for x in s.knots_u] + [g(x) for x in s.knots_v]
        toks += [g(x) for x in np.asarray(w).T.ravel()]
        toks += [g(x) for x in np.asarray(s.control_points).transpose(1, 0, 2).reshape(-1)]
        toks += [g(u0), g(u1), g(v0), g(v1)]
        lines, line = [], ""
        for k, t in enumerate(toks):
            piece = t + (";" if k == len(toks) - 1 else ",")
            if len(line) + len(piece) > 64:
                lines.append(line)
                line = ""
            line += piece
        lines.append(line)
        de_seq = 2 * i + 1
        start = len(pd) + 1
        pd += lines
        pd_ptr += [de_seq] * len(lines)
        de.append(f"{128:>8}{start:>8}{0:>8}{0:>8}{0:>8}{0:>8}{0:>8}{0:>8}{'00000000':>8}")
        de.append(f"{128:>8}{0:>8}{0:>8}{len(lines):>8}{0:>8}{'':>8}{'':>8}{'':>8}{0:>8}")
    S = _iges_lines(["gbuffer-npr surfaces for bench_hlr"], "S")
    G = _iges_lines(gtext, "G")
    D = _iges_lines(de, "D")
    P = _iges_lines(pd, "P", tail=pd_ptr)
    T = [f"S{len(S):>7}G{len(G):>7}D{len(D):>7}P{len(P):>7}".ljust(72) + "T      1"]
    with open(path, "w") as fh:
        fh.write("\n".join(S + G + D + P + T) + "\n")


def _edges_px(compound, cam, size):
    """Points (px) of every edge of a projected OpenCascade compound, per edge."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.GCPnts import GCPnts_QuasiUniformDeflection
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    W, H = size
    f = cam.focal_px(H)
    out = []
    if compound is None or compound.IsNull():
        return out
    ex = TopExp_Explorer(compound, TopAbs_EDGE)
    defl = 0.05 / f
    while ex.More():
        e = TopoDS.Edge(ex.Current())
        c = BRepAdaptor_Curve(e)
        d = GCPnts_QuasiUniformDeflection(c, defl)
        if d.IsDone() and d.NbPoints() >= 2:
            pts = np.array([[d.Value(i).X(), d.Value(i).Y()] for i in range(1, d.NbPoints() + 1)])
            x0, y0 = np.asarray(cam.eye) @ cam.rotation[0], np.asarray(cam.eye) @ cam.rotation[1]
            out.append(np.stack([W / 2 + f * (pts[:, 0] - x0), H / 2 - f * (pts[:, 1] - y0)], 1))
        ex.Next()
    return out


def peer_child(algo, name, path, cam_args, out):
    """Run one peer view and write its time and visible polylines (npz)."""
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt
    from OCP.HLRAlgo import HLRAlgo_Projector
    from OCP.HLRBRep import HLRBRep_Algo, HLRBRep_HLRToShape, HLRBRep_PolyAlgo, HLRBRep_PolyHLRToShape

    from gbuffer_npr import Camera

    eye, target, up, oh = cam_args
    cam = Camera(eye=tuple(eye), target=tuple(target), up=tuple(up), projection="orthographic", ortho_height=oh)
    shape = _occ_shape(name, path)
    R = cam.rotation
    t0 = time.perf_counter()
    # the view frame at the world origin: the projected (x, y) are then X . R[0], X . R[1]
    proj = HLRAlgo_Projector(gp_Ax2(gp_Pnt(0.0, 0.0, 0.0), gp_Dir(*map(float, R[2])), gp_Dir(*map(float, R[0]))))
    if algo == "HLRBRep_Algo":
        a = HLRBRep_Algo()
        a.Add(shape)
        a.Projector(proj)
        a.Update()
        a.Hide()
        hs = HLRBRep_HLRToShape(a)
    else:
        from OCP.BRepMesh import BRepMesh_IncrementalMesh

        BRepMesh_IncrementalMesh(shape, 0.5 / cam.focal_px(SIZE[1]), False, 0.5, False)
        a = HLRBRep_PolyAlgo(shape)
        a.Projector(proj)
        a.Update()
        hs = HLRBRep_PolyHLRToShape()
        hs.Update(a)
    comps = [hs.VCompound(), hs.OutLineVCompound()]  # sharp edges and outlines (smooth edges: not drawn)
    dt = time.perf_counter() - t0
    lines = [p for comp in comps for p in _edges_px(comp, cam, SIZE)]
    np.savez(out, time=dt, n=len(lines), **{f"l{k}": p for k, p in enumerate(lines)})


def peer(algo, name, path, cam, timeout, workdir):
    out = os.path.join(workdir, f"peer_{os.getpid()}_{time.monotonic_ns()}.npz")
    args = [sys.executable, os.path.abspath(__file__), "--peer-child", algo, name, path or "-",
            "cam=" + ",".join(map(repr, [*cam.eye, *cam.target, *cam.up, cam.ortho_height])), out]
    try:
        r = subprocess.run(args, timeout=timeout, capture_output=True, text=True, cwd=ROOT,
                           env=dict(os.environ, PYTHONPATH=ROOT))
    except subprocess.TimeoutExpired:
        return "timeout", None, []
    if r.returncode != 0 or not os.path.exists(out):
        return "error: " + (r.stderr.strip().splitlines() or ["?"])[-1][:120], None, []
    z = np.load(out)
    lines = [z[f"l{k}"] for k in range(int(z["n"]))]
    os.remove(out)
    return "ok", float(z["time"]), lines


# ---------------------------------------------------------------------------- error
def _dist(q, lines):
    from scipy.spatial import cKDTree

    if not lines or len(q) == 0:
        return np.full(len(q), np.inf)
    A = np.concatenate([p[:-1] for p in lines])
    B = np.concatenate([p[1:] for p in lines])
    tree = cKDTree(0.5 * (A + B))
    half = 0.5 * float(np.linalg.norm(B - A, axis=1).max())
    d0, _ = tree.query(q)
    best = np.full(len(q), np.inf)
    for i, js in enumerate(tree.query_ball_point(q, d0 + 2 * half + 1e-9)):
        js = np.asarray(js, int)
        a, ab = A[js], B[js] - A[js]
        t = np.clip(np.sum((q[i] - a) * ab, 1) / np.maximum(np.sum(ab * ab, 1), 1e-300), 0, 1)
        best[i] = np.min(np.linalg.norm(q[i] - (a + t[:, None] * ab), axis=1))
    return best


def _points(lines, step=0.5):
    pts = []
    for P in lines:
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
        k = np.maximum(np.ceil(seg / step).astype(int), 1)
        rep = np.repeat(np.arange(len(seg)), k)
        f = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
        pts.append(P[:-1][rep] + (P[1:][rep] - P[:-1][rep]) * f[:, None])
    pts = np.vstack(pts) if pts else np.zeros((0, 2))
    inside = (pts[:, 0] >= 0) & (pts[:, 0] <= SIZE[0]) & (pts[:, 1] >= 0) & (pts[:, 1] <= SIZE[1])
    return pts[inside]


def torus_truth(cam):
    """Visible runs (px) of the torus's true silhouette and their ends (test_hlr's closed form)."""
    sys.path.insert(0, TESTS)
    import test_hlr as th

    old = th.SIZE
    th.SIZE = SIZE
    try:
        runs, _ = th._truth_visible(cam, [], True)
    finally:
        th.SIZE = old
    return runs


def error_row(lines, ref_lines, truth):
    if not lines:
        return dict(p99_px=np.nan, max_px=np.nan, coverage=np.nan, against="")
    q = _points(lines)
    if truth:
        d = _dist(q, ref_lines)
        cover = float(np.mean(_dist(_points(ref_lines, 0.25), lines) <= 0.25))
        return dict(p99_px=float(np.percentile(d, 99)), max_px=float(d.max()), coverage=cover, against="truth")
    d1 = _dist(q, ref_lines)
    d2 = _dist(_points(ref_lines), lines)
    d = np.concatenate([d1, d2])
    return dict(p99_px=float(np.percentile(d, 99)), max_px=float(d.max()), coverage=float(np.mean(d2 <= 1.0)),
                against="vs ours")


# ---------------------------------------------------------------------------- main
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="bench-hlr")
    ap.add_argument("--peer-timeout", type=float, default=120.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--views", type=int, default=3)
    ap.add_argument("--models", default="", help="comma-separated subset of the model names")
    ap.add_argument("--baseline", default="", metavar="REV", help="also time our exact visibility as of git REV")
    ap.add_argument("--peer-child", nargs=5, metavar=("ALGO", "NAME", "PATH", "CAMERA", "OUT"))
    args = ap.parse_args(argv)
    if args.peer_child:
        algo, name, path, cam, out = args.peer_child
        v = [float(x) for x in cam[len("cam="):].split(",")]
        peer_child(algo, name, None if path == "-" else path, (v[0:3], v[3:6], v[6:9], v[9]), out)
        return 0
    os.makedirs(args.out, exist_ok=True)
    repeats = 1 if args.quick else args.repeats
    nviews = 1 if args.quick else args.views
    rows = []
    chosen = [m for m in args.models.split(",") if m]
    base_mod = baseline_hlr(args.baseline) if args.baseline else None
    base = f"ours@{args.baseline}" if args.baseline else None
    for name, path in model_paths(args.quick).items():
        if chosen and name not in chosen:
            continue
        scene = load(name, path)
        cams = views(scene, nviews)
        t_model, run = ours(scene, cams)
        print(f"{name}: {len(scene.surfaces)} surfaces, model {t_model:.2f} s", flush=True)
        methods = ["ours"] + ([base] if base else []) + ["HLRBRep_Algo", "HLRBRep_PolyAlgo"]
        for vi, cam in enumerate(cams):
            times = {m: [] for m in methods}
            status = {}
            lines = {}
            ourselves = [("ours", None)] + ([(base, base_mod)] if base else [])
            mem = {m: run(cam, mod, memory=True)[1] for m, mod in ourselves}
            for _ in range(repeats):  # interleaved: ours, the baseline, then each peer, per repeat
                for m, mod in ourselves:
                    dt, _, curves, rcam = run(cam, mod)
                    times[m].append(dt)
                    lines[m] = visible_polylines(curves)
                for algo in ("HLRBRep_Algo", "HLRBRep_PolyAlgo"):
                    if status.get(algo, "ok") != "ok":
                        continue  # a peer that timed out or failed is not retried
                    st, t, ln = peer(algo, name, path, rcam, args.peer_timeout, args.out)
                    status[algo] = st
                    if st == "ok":
                        times[algo].append(t)
                        lines[algo] = ln
            truth = torus_truth(rcam) if name == "torus" else None
            t_ours = float(np.median(times["ours"]))
            for method in methods:
                st = status.get(method, "ok")
                t = float(np.median(times[method])) if times[method] else np.nan
                if truth is not None:
                    err = error_row(lines.get(method, []), truth, True)
                elif method == "ours":
                    err = dict(p99_px=np.nan, max_px=np.nan, coverage=np.nan, against="")
                else:
                    err = error_row(lines.get(method, []), lines["ours"], False)
                row = dict(model=name, surfaces=len(scene.surfaces), view=vi, method=method, status=st,
                           time_s=t, ratio_to_ours=t / t_ours if np.isfinite(t) else np.nan,
                           model_s=t_model if method == "ours" else np.nan,
                           peak_mb=mem[method] / 2**20 if method in mem else np.nan, **err)
                rows.append(row)
                print("  " + " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()),
                      flush=True)
    with open(os.path.join(args.out, "results.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
