"""The bench's drivers: `Suite` runs our methods (image edges, full frames, tessellation, mesh
silhouettes, Srf-Node, surface evaluation) and the peers (`peers.py`) on each model of a plan and
collects their rows; `run_suite` runs a whole plan.
"""
from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np

from .models import Model, bench_models
from .plan import Plan, Progress, measure
from .report import machine_info
from .scoring import (
    HEADLINE,
    SIL,
    Row,
    build_reference,
    curve_points,
    make_row,
    mask_points,
    score,
    segment_curve,
)

HERE = os.path.dirname(os.path.abspath(__file__))  # benchmarks/


class Suite:
    """Runs the plan: owns the GL context, renderer and results."""

    def __init__(self, plan: Plan, out_dir: str, progress: Progress | None = None):
        from gbuffer_npr.gl import create_context
        from gbuffer_npr.render import Renderer

        self.plan, self.out_dir = plan, out_dir
        self.ctx = create_context()
        self.renderer = Renderer(self.ctx)
        self.rows: list[Row] = []
        self.notes: list[str] = []
        self.progress = progress or Progress(1)
        self.peer_versions: dict = {}
        self._welded: dict = {}  # id(mesh) -> (mesh, welded arrays); cleared per model
        self.gl_info = {k: self.ctx.info.get(k, "?") for k in ("GL_RENDERER", "GL_VERSION", "GL_VENDOR")}

    def welded(self, mesh):
        """Our tessellation with its seams welded (`peers.welded`), as every peer gets it."""
        from .peers import welded

        hit = self._welded.get(id(mesh))
        if hit is None or hit[0] is not mesh:
            hit = self._welded[id(mesh)] = (mesh, welded(mesh.positions, mesh.triangles, mesh.normals))
        return hit[1]

    def note(self, text: str) -> None:
        self.notes.append(text)
        self.progress.note(text)

    def add(self, row: Row) -> Row:
        self.rows.append(row)
        return row

    def time_views(self, views, per_view):
        """per_view(k, cam) -> callable to time; returns (all samples, last results per view)."""
        samples, results = [], []
        for k, cam in enumerate(views):
            s, out = measure(per_view(k, cam), self.plan.repeats, self.plan.budget_s / max(1, len(views)))
            samples += s
            results.append(out)
        return samples, results

    # ---- image space: G-buffer + edges (GPU and CPU), full frame, Canny
    def image_methods(self, m: Model, refs: list) -> None:
        from gbuffer_npr.edges import EdgeMaps, detect_edges

        r, ctx, R = self.renderer, self.ctx, self.plan.ref_size
        style = m.scene.style
        noline = replace(style, lines=())  # the shaded image Canny sees
        for S in self.plan.sizes:
            size = (S, S)
            tris = 0
            res = {"gpu": ([], []), "cpu": ([], []), "frame": ([], []), "frame_px": ([], []), "canny": ([], [])}
            strokes = {"frame": [], "frame_px": []}
            pixel_style = replace(style, subpixel_lines=False)
            for k, view in enumerate(m.views):
                cam = r.prepare(m.scene, view, size, tol_px=0.5)  # this size's tessellation at 0.5 px
                tris = max(tris, r.entry.mesh.n_triangles)

                def gpu():
                    r.draw_gbuffer()
                    r.draw_edges(style.crease_angle)
                    ctx.finish()

                def cpu():
                    r.draw_gbuffer()
                    return detect_edges(r.read_gbuffer(), crease_angle=style.crease_angle)

                def frame(cam=cam, size=size):
                    r.draw_frame(m.scene, cam, size, style=style)
                    ctx.finish()

                def frame_px(cam=cam, size=size):
                    r.draw_frame(m.scene, cam, size, style=pixel_style)
                    ctx.finish()

                def canny(cam=cam, size=size):
                    from .peers import canny_edges

                    r.draw_frame(m.scene, cam, size, style=noline)
                    return canny_edges(r.read_image())

                for name, fn in (("gpu", gpu), ("cpu", cpu), ("frame", frame), ("frame_px", frame_px), ("canny", canny)):
                    s, out = measure(fn, self.plan.repeats, self.plan.budget_s / len(m.views))
                    if name in strokes:
                        strokes[name].append(self.stroke_scores(m, cam, size, refs[k],
                                                                style if name == "frame" else pixel_style))
                    if name in ("gpu", "frame", "frame_px"):
                        r.draw_gbuffer()
                        r.draw_edges(style.crease_angle)
                        out = EdgeMaps.from_bits(r.read_edge_bits()).lines
                    elif name == "cpu":
                        out = out.lines
                    res[name][0].extend(s)
                    res[name][1].append(score(mask_points(out, R), refs[k].all_pts))
            labels = {"gpu": ("image edges (GPU)", "ours"), "cpu": ("image edges (CPU reference)", "ours"),
                      "frame": ("full frame (GPU)", "ours"), "frame_px": ("full frame, per-pixel lines (GPU)", "ours"),
                      "canny": ("Canny on shaded render", "peer")}
            for name, (samples, scores) in res.items():
                if samples:
                    meth, fam = labels[name]
                    row = self.add(make_row(m.name, meth, f"{S}x{S}, tess 0.5 px", fam, samples, scores,
                                            image_size=S, triangles=tris, views=len(m.views)))
                    for key in ("centroid_p95_px", "ink_spread", "gap_share", "stray_share"):
                        vals = [f[key] for f in strokes.get(name, []) if f.get(key) is not None]
                        if vals:
                            setattr(row, f"stroke_{key}", float(np.median(vals)))
            self.progress.step(f"{m.name}: image edges {S}x{S}")

    def stroke_scores(self, m: Model, cam, size, ref, style) -> dict:
        """The drawn lines of one view (no shading, one weight, white) against the reference's
        visible lines scaled to this size."""
        from gbuffer_npr.compare import visible_runs
        from gbuffer_npr.strokes import stroke_figures

        st = replace(style, shading="none", line_weights="one", highlights=False)
        parts = [replace(p, material=replace(p.material, type="matte", color=(1.0, 1.0, 1.0))) for p in m.scene.parts]
        drawing = replace(m.scene, parts=parts, background=(1.0, 1.0, 1.0), style=st)
        img = self.renderer.render(drawing, cam, size, st, 0.5)
        dark = 1.0 - img.astype(np.float64).mean(-1) / 255.0
        k = size[1] / self.plan.ref_size
        return stroke_figures(dark, [pl * k for pl in visible_runs(ref.curves)], float(st.line_width) * size[1])

    # ---- tessellation and mesh-based methods at several tolerances
    def mesh_methods(self, m: Model, refs: list) -> dict:
        """Tessellation, G-buffer edges at the reference size, mesh silhouettes and VTK per
        tolerance.  Returns {peer_tol: [mesh per view]} (the peers' meshes; the others are dropped)."""
        from gbuffer_npr.edges import EdgeMaps
        from gbuffer_npr.tessellate import tessellate

        R, r, ctx = self.plan.ref_size, self.renderer, self.ctx
        size = (R, R)
        meshes = {}
        for tol in self.plan.mesh_tols_for(m.name):
            samples, ms = self.time_views(m.views, lambda k, cam, tol=tol: (
                lambda: tessellate(m.scene, cam, size, tol_px=tol)))
            if tol == self.plan.peer_tol:
                meshes[tol] = ms
            tris = max(x.n_triangles for x in ms)
            self.add(make_row(m.name, "tessellation", f"{tol} px", "ours", samples, image_size=R, triangles=tris,
                              views=len(ms)))
            # G-buffer + GPU edges on this mesh
            gs, gsc = [], []
            for k, cam in enumerate(m.views):
                r.prepare(m.scene, cam, size, tol_px=tol)

                def gpu():
                    r.draw_gbuffer()
                    r.draw_edges(m.scene.style.crease_angle)
                    ctx.finish()

                s, _ = measure(gpu, self.plan.repeats, self.plan.budget_s / len(m.views))
                gs += s
                gsc.append(score(mask_points(EdgeMaps.from_bits(r.read_edge_bits()).lines, R), refs[k].all_pts))
            self.add(make_row(m.name, "image edges (GPU) by mesh size", f"{R}x{R}, tess {tol} px", "ours", gs, gsc,
                              image_size=R, triangles=tris, views=len(ms)))
            self.mesh_silhouettes(m, refs, tol, ms)
            self.progress.step(f"{m.name}: meshes at {tol} px")
        return meshes

    def mesh_silhouettes(self, m: Model, refs, tol, meshes) -> None:
        """Markosian et al. 1997 silhouette edges on our tessellation (silhouettes.mesh), when that
        module is present; and VTK's vtkPolyDataSilhouette on the same mesh."""
        R = self.plan.ref_size
        size = (R, R)
        fn = _mesh_silhouette_fn()
        tris = max(x.n_triangles for x in meshes)
        if fn is None:
            if not any("mesh silhouettes" in n for n in self.notes):
                self.note("mesh silhouettes skipped: gbuffer_npr.silhouettes.mesh has no MeshEdges")
        else:
            build, per_view = fn
            samples, scores = [], []
            for k, cam in enumerate(m.views):
                state = build(meshes[k])
                s, seg = measure(lambda state=state, cam=cam: per_view(state, cam), self.plan.repeats,
                                 self.plan.budget_s / len(m.views))
                samples += s
                a, b = seg
                curves = segment_curve(a, b, cam, refs[k].gbuffer, size, tol + 0.1)
                scores.append(score(curve_points(curves, R), refs[k].all_pts, refs[k].sil_pts))
            self.add(make_row(m.name, "mesh silhouettes", f"tess {tol} px", "ours", samples, scores, SIL,
                              image_size=R, triangles=tris, views=len(m.views)))
        ok, ver = self.peer("vtk")
        if ok:
            from .peers import vtk_silhouettes

            samples, scores = [], []
            for k, cam in enumerate(m.views):
                P, T, _ = self.welded(meshes[k])
                pt = vtk_silhouettes(P, T, [cam], size, repeats=self.plan.repeats)
                samples += pt.times[0]
                P, conn = pt.points[0]
                curves = segment_curve(P[conn[:, 0]], P[conn[:, 1]], cam, refs[k].gbuffer, size, tol + 0.1)
                scores.append(score(curve_points(curves, R), refs[k].all_pts, refs[k].sil_pts))
            self.add(make_row(m.name, "VTK vtkPolyDataSilhouette", f"tess {tol} px", "peer", samples, scores,
                              SIL, image_size=R, triangles=tris, views=len(m.views), note=ver))

    # ---- Srf-Node
    def srfnode(self, m: Model, refs, line_models: dict) -> None:
        from gbuffer_npr.silhouettes import LineModel, geometric_lines

        R = self.plan.ref_size
        size = (R, R)
        for L in self.plan.levels_for(m.name):
            t0 = time.perf_counter()
            lm = line_models.get(L) or LineModel.build(m.scene, L)
            build_s = time.perf_counter() - t0
            self.add(make_row(m.name, "Srf-Node precompute", f"level {L}", "ours", [build_s], image_size=R,
                              nodes=len(lm.srfnode.P), note="view-independent, once per model"))
            for polish in (True, False):
                samples, curves = self.time_views(m.views, lambda k, cam, polish=polish, lm=lm: (
                    lambda: geometric_lines(m.scene, cam, size, polish=polish, gbuffer=refs[k].gbuffer, model=lm)))
                scores = [score(curve_points(c, R), refs[k].all_pts) for k, c in enumerate(curves)]
                self.add(make_row(m.name, "Srf-Node" + (" + polish" if polish else ""), f"level {L}", "ours",
                                  samples, scores, image_size=R, nodes=len(lm.srfnode.P), views=len(m.views),
                                  note="visibility against a given G-buffer"))
            samples, curves = self.time_views(m.views, lambda k, cam, lm=lm: (
                lambda: geometric_lines(m.scene, cam, size, gbuffer=refs[k].gbuffer, model=lm, kinds=("silhouette",))))
            scores = [score(curve_points(c, R), refs[k].all_pts, refs[k].sil_pts) for k, c in enumerate(curves)]
            self.add(make_row(m.name, "Srf-Node + polish, silhouettes only", f"level {L}", "ours", samples, scores,
                              SIL, image_size=R, nodes=len(lm.srfnode.P), views=len(m.views)))
            self.progress.step(f"{m.name}: Srf-Node level {L}")

    # ---- peers on a mesh
    def peer(self, name: str):
        if name not in self.peer_versions:
            from .peers import available

            ok, ver = available(name)
            self.peer_versions[name] = (ok, ver)
            if not ok:
                self.note(f"peer {name} skipped: {ver}")
        return self.peer_versions[name]

    def peers(self, m: Model, refs, meshes) -> None:
        R = self.plan.ref_size
        tol = self.plan.peer_tol
        ms = meshes[tol]
        tris = max(x.n_triangles for x in ms)
        ok, ver = self.peer("pyvista")
        if ok:
            from .peers import pyvista_frames_isolated

            S = R  # the same size and mesh as our headline frame
            samples, scores = [], []
            for k, cam in enumerate(m.views):
                try:
                    P, T, _ = self.welded(ms[k])
                    pt = pyvista_frames_isolated(P, T, [cam], (S, S),
                                                 os.path.join(self.out_dir, "pyvista"), repeats=self.plan.repeats)
                except Exception as e:  # noqa: BLE001 - an optional peer failing is a note, not a crash
                    self.note(f"pyvista failed: {type(e).__name__}: {e}")
                    break
                samples += pt.times[0]
                mask = pt.points[0].min(axis=-1) < 128  # lines over a flat white surface
                scores.append(score(mask_points(mask, R), refs[k].all_pts))
            if samples:
                self.add(make_row(m.name, "pyvista add_silhouette", f"{S}x{S}, tess {tol} px", "peer", samples,
                                  scores, "all lines (dark pixels)", image_size=S, triangles=tris,
                                  views=len(m.views), note=ver))
        self.progress.step(f"{m.name}: pyvista")
        if m.name in self.plan.blender_models:
            ok, ver = self.peer("blender")
            if ok:
                self.blender(m, refs, ms, tris, ver)
        self.progress.step(f"{m.name}: blender")

    def blender(self, m: Model, refs, ms, tris, ver) -> None:
        from .peers import blender_lines
        from gbuffer_npr.silhouettes import Curve

        R = self.plan.ref_size
        size = (R, R)
        modes = ("freestyle", "lineart") if self.plan.freestyle else ("lineart",)
        if not self.plan.freestyle and not any("Freestyle" in n for n in self.notes):
            self.note("Blender Freestyle left out of this plan (seconds a frame on llvmpipe); the full plan has it")
        # Blender gets the first view's mesh (the tessellation for that view) for all views
        try:
            res = blender_lines(*self.welded(ms[0]), m.views, size,
                                os.path.join(self.out_dir, "blender", m.name), modes, repeats=1 if
                                self.plan.name != "full" else 2)
        except Exception as e:  # noqa: BLE001
            self.note(f"blender failed on {m.name}: {type(e).__name__}: {e}")
            return
        if "freestyle" in res:
            pt = res["freestyle"]
            scores = [score(mask_points(mk, R), refs[k].all_pts) for k, mk in enumerate(pt.points) if mk is not None]
            self.add(make_row(m.name, "Blender Freestyle (Workbench)", f"{R}x{R}, tess {self.plan.peer_tol} px",
                              "peer", [t for ts in pt.times for t in ts], scores, "all lines (dark pixels)", image_size=R,
                              triangles=tris, views=len(m.views), note=ver))
        if "lineart" in res:
            pt = res["lineart"]
            scores = []
            for k, strokes in enumerate(pt.points):
                cam = m.views[k]
                curves = []
                for st in strokes:
                    xyz = np.asarray(st, float).reshape(-1, 3)
                    if len(xyz) >= 2:
                        curves.append(Curve("silhouette", 1, 1, np.zeros((len(xyz), 2)), xyz, cam.project(xyz, size),
                                            np.ones(len(xyz), bool)))
                scores.append(score(curve_points(curves, R), refs[k].all_pts))
            self.add(make_row(m.name, "Blender Line Art", f"{R}x{R}, tess {self.plan.peer_tol} px", "peer",
                              [t for ts in pt.times for t in ts], scores, "all lines (its visible strokes)", image_size=R,
                              triangles=tris, views=len(m.views), note=ver))

    def headline_frame(self, m: Model, refs) -> None:
        """Our full frame on the peers' mesh (tessellation peer_tol) at 1024 or the pyvista size."""
        from gbuffer_npr.edges import EdgeMaps

        r, ctx, R = self.renderer, self.ctx, self.plan.ref_size
        size = (R, R)
        samples, scores, tris = [], [], 0
        for k, cam in enumerate(m.views):
            r.prepare(m.scene, cam, size, tol_px=self.plan.peer_tol)
            tris = max(tris, r.entry.mesh.n_triangles)
            s, _ = measure(lambda cam=cam: (r.draw_frame(m.scene, cam, size), ctx.finish()), self.plan.repeats,
                           self.plan.budget_s / len(m.views))
            samples += s
            scores.append(score(mask_points(EdgeMaps.from_bits(r.read_edge_bits()).lines, R), refs[k].all_pts))
        self.add(make_row(m.name, "full frame (GPU)", f"{R}x{R}, tess {self.plan.peer_tol} px", "ours", samples,
                          scores, image_size=R, triangles=tris, views=len(m.views), note=HEADLINE))

    # ---- surface evaluation peers (benchmarks/bench_nurbs.py)
    def nurbs_eval(self) -> None:
        bn = _bench_nurbs()
        if bn is None:
            self.note("surface evaluation rows skipped: benchmarks/bench_nurbs.py not found")
            return
        N = bn.N
        for name, s in (("bicubic 8x8 rational", bn.bicubic_rational()), ("rational sphere", bn.sphere())):
            (u0, u1), (v0, v1) = s.domain
            us, vs = np.linspace(u0, u1, N), np.linspace(v0, v1, N)
            samples, _ = measure(lambda s=s, us=us, vs=vs: bn.ours(s, us, vs), self.plan.repeats, self.plan.budget_s)
            self.add(make_row(name, "surface eval: ours", f"{N}x{N} points + normals", "ours", samples))
            try:
                ss = bn.splipy_surface(s)
                with np.errstate(invalid="ignore", divide="ignore"):  # splipy's normal at the sphere's poles: 0/0
                    samples, _ = measure(lambda ss=ss, us=us, vs=vs: bn.run_splipy(ss, us, vs), self.plan.repeats,
                                         self.plan.budget_s)
                self.add(make_row(name, "surface eval: splipy", f"{N}x{N} points + normals", "peer", samples))
            except ImportError as e:
                self.note(f"splipy skipped: {e}; install: .venv/bin/pip install splipy")
            try:
                g = bn.geomdl_surface(s)
                m = 1024 if self.plan.name != "full" else 4096
                idx = np.linspace(0, N * N - 1, m).astype(int)
                U, V = np.meshgrid(us, vs, indexing="ij")
                params = list(zip(U.ravel()[idx].tolist(), V.ravel()[idx].tolist()))
                samples, _ = measure(lambda g=g, params=params: bn.run_geomdl(g, params), max(1, self.plan.repeats // 3),
                                     self.plan.budget_s)
                self.add(make_row(name, "surface eval: geomdl", f"{N}x{N} points + normals", "peer",
                                  [x * N * N / m for x in samples], note=f"timed on {m} points, scaled"))
            except ImportError as e:
                self.note(f"geomdl skipped: {e}; install: .venv/bin/pip install geomdl")
        self.progress.step("surface evaluation")

    def release(self) -> None:
        self.renderer.release()
        self.ctx.release()


def _mesh_silhouette_fn():
    """(build(mesh) -> state, per_view(state, camera) -> (xyz_a, xyz_b)) from
    gbuffer_npr.silhouettes.mesh (Markosian et al. 1997), or None when it is not there."""
    try:
        from gbuffer_npr.silhouettes import mesh as msil
    except ImportError:
        return None
    if not (hasattr(msil, "MeshEdges") and hasattr(msil, "mesh_silhouette_segments")):
        return None

    def per_view(state, cam):
        seg = msil.mesh_silhouette_segments(state, cam)
        return seg[:, 0], seg[:, 1]

    return msil.MeshEdges.build, per_view


def _bench_nurbs():
    import importlib.util

    path = os.path.join(HERE, "bench_nurbs.py")
    if not os.path.exists(path):
        return None
    spec = importlib.util.spec_from_file_location("bench_nurbs", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _steps(plan: Plan) -> int:
    n = 0
    for m in plan.models:
        n += (0 if m == "many-parts" else len(plan.sizes)) + len(plan.mesh_tols_for(m))
        n += len(plan.levels_for(m)) + 3
    return n + (1 if plan.nurbs_eval else 0)


def run_suite(plan: Plan, out_dir: str, progress: Progress | None = None) -> tuple[list, dict, list]:
    """Measure everything in `plan`; returns (rows, machine info, notes)."""
    from gbuffer_npr.silhouettes import LineModel

    progress = progress or Progress(_steps(plan))
    suite = Suite(plan, out_dir, progress)
    try:
        for name in ("vtk", "pyvista", "blender", "canny"):
            suite.peer(name)
        models = bench_models(plan)
        for m in models:
            if m.name == "many-parts":
                from gbuffer_npr.io import write_json
                from gbuffer_npr.loaders.scene_writer import scene_to_document

                write_json(os.path.join(out_dir, "many_parts.json"), scene_to_document(m.scene))
            t0 = time.perf_counter()
            ref_level = plan.ref_level_for(m.name)
            ref_model = LineModel.build(m.scene, ref_level)
            refs = build_reference(m, plan, suite.ctx, ref_model)
            suite.add(make_row(m.name, "reference (Srf-Node converged)", f"level {ref_level}, polish 0.001 px",
                               "ours", [time.perf_counter() - t0], image_size=plan.ref_size,
                               nodes=len(ref_model.srfnode.P), note="build + all views, not a method"))
            progress.step(f"{m.name}: reference")
            line_models = {ref_level: ref_model}
            if m.name != "many-parts":
                suite.image_methods(m, refs)
            meshes = suite.mesh_methods(m, refs)
            suite.srfnode(m, refs, line_models)
            suite.headline_frame(m, refs)
            suite.peers(m, refs, meshes)
            del meshes, refs
            suite._welded.clear()
        if plan.nurbs_eval:
            suite.nurbs_eval()
        machine = machine_info(suite.gl_info, suite.peer_versions)
        return suite.rows, machine, suite.notes
    finally:
        suite.release()
