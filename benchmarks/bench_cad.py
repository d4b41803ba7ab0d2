"""CAD import benchmark: import, trimmed tessellation, first G-buffer frame and geometric lines
for each file.

Run:  OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_cad.py [--repeats 5] [--size 1024x768]
      [--files a.igs b.step ...]

      [--no-lines] [--no-frame] [--plate N]

Files: the models of tests/data/models and the public CAD files of tests/data/cad (SOURCES.md
there), the IGES ones through the native reader; with --plate N, also the machined plate of
benchmarks/cad_plate.py (N = 17: 1,017 faces) as STEP, IGES (144 trimmed surfaces) and IGES
B-rep (186), written by OpenCascade into a
temporary folder.  Prints one table (medians of the repeats,
seconds).  Baselines in the same run: the untrimmed tessellation of the same surfaces (the
trim's cost as a ratio), and OpenCascade's reader and BRepMesh (BRepMesh_IncrementalMesh alone,
at 0.5 px at the part's centre and 0.2 rad, its triangle count beside ours) on the same file
when the `cad` extra is installed.  "vs OCC" is the median over interleaved repeats of
(our load + first tessellation of the loaded scene) / (OpenCascade's read + BRepMesh of the
read shape), each repeat timing both back to back.
"""
from __future__ import annotations

import argparse
import os
import statistics
import time
import warnings

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

TESTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data")
DATA = os.path.join(TESTS, "models")
CAD = os.path.join(TESTS, "cad")
FILES = [os.path.join(DATA, n) for n in ("igesio_single_rounded_cube.igs", "occt_hammer.iges", "occt_linkrods.step")]
FILES += [os.path.join(CAD, n) for n in (
    "occt_OCC8842_cylinder_CATIA.igs", "occt_OCC8842_cone_Ideas.igs", "occt_occ22470.igs", "occt_UKI60998.igs",
    "occt_bug23171_tube_surf.igs", "occt_OCC131-1.igs", "occt_OCC26138_Torus.igs", "occt_bearing.iges",
    "occt_as1-oc-214-mat.stp", "trimesh_featuretype.STEP", "occt_tessellated_tetrahedron_ap242.step")]


def _median(fn, repeats):
    out, ts = None, []
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def _occ_pair(path, defl):
    """OpenCascade's read and BRepMesh times of one file (a fresh shape) and its mesh's triangles."""
    from OCP.BRepMesh import BRepMesh_IncrementalMesh

    from gbuffer_npr.loaders import step_occ

    t = time.perf_counter()
    shape = step_occ.read_shape(path)
    t_read = time.perf_counter() - t
    t = time.perf_counter()
    BRepMesh_IncrementalMesh(shape, defl, False, 0.2, True)
    t_mesh = time.perf_counter() - t
    return t_read, t_mesh, shape


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--size", default="1024x768")
    ap.add_argument("--files", nargs="*", default=FILES)
    ap.add_argument("--no-lines", action="store_true", help="skip the geometric lines")
    ap.add_argument("--no-frame", action="store_true", help="skip the first G-buffer frame")
    ap.add_argument("--plate", type=int, default=0, metavar="N",
                    help="also the n x n feature plate of cad_plate.py (17: 1,017 faces; needs the cad extra)")
    a = ap.parse_args(argv)
    if a.plate:
        import sys
        import tempfile

        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from cad_plate import write_plate, write_plate_brep

        folder = os.path.join(tempfile.gettempdir(), "gbuffer_npr_cad_plate")
        a.files = list(a.files) + write_plate(folder, a.plate) + [write_plate_brep(folder, a.plate)]
    W, H = (int(x) for x in a.size.lower().split("x"))
    size = (W, H)
    warnings.simplefilter("ignore")
    import gbuffer_npr as npr
    from gbuffer_npr.loaders import step_occ
    from gbuffer_npr.tessellate import tessellate

    ctx = None
    if not a.no_frame:
        from gbuffer_npr.gl import create_context

        ctx = create_context()
    occ = step_occ.have_occ()
    nan = float("nan")
    rows = []
    for path in a.files:
        name = os.path.basename(path)
        if not os.path.exists(path):
            print(f"{name}: not found, skipped")
            continue
        sc = npr.load_scene(path)  # warm: imports, first-use caches of the libraries
        cam = sc.resolved_camera(size)
        lo, hi = sc.bounds()
        defl = 0.5 * cam.pixel_size_at(max(cam.near, 1e-9 + float(np.linalg.norm(cam.to_view((lo + hi) / 2)))), H)
        tessellated_only = name.endswith("_ap242.step")  # OpenCascade's mesher has nothing to mesh there
        peer = occ and not tessellated_only
        if peer:
            _occ_pair(path, defl)
        t_imp, t_first, t_or, t_om, ratios = [], [], [], [], []
        for _ in range(a.repeats):  # interleaved: ours, then OpenCascade's, back to back
            t = time.perf_counter()
            sc = npr.load_scene(path)
            t1 = time.perf_counter()
            mesh = tessellate(sc, cam, size)
            t2 = time.perf_counter()
            t_imp.append(t1 - t)
            t_first.append(t2 - t1)
            if peer:
                r, m_, shape = _occ_pair(path, defl)
                t_or.append(r)
                t_om.append(m_)
                ratios.append((t2 - t) / (r + m_))
        med = statistics.median
        t_tess, mesh = _median(lambda: tessellate(sc, cam, size), a.repeats)
        saved = [s.trim_loops for s in sc.surfaces]
        for s in sc.surfaces:
            s.trim_loops = None
        t_untrim, _ = _median(lambda: tessellate(sc, cam, size), a.repeats)
        for s, lp in zip(sc.surfaces, saved):
            s.trim_loops = lp
        t_frame = t_lines = nan
        if ctx is not None:
            from gbuffer_npr.gbuffer import render_gbuffer

            t_frame, _ = _median(lambda: render_gbuffer(sc, cam, size, ctx=ctx, mesh=mesh), a.repeats)
        if not a.no_lines:
            from gbuffer_npr.silhouettes import geometric_lines

            t_lines, _ = _median(lambda: geometric_lines(sc, cam, size), max(1, min(a.repeats, 3)))
        n_occ = len(step_occ.occ_triangulation(shape, defl)[1]) if peer else 0
        rows.append((name, len(sc.surfaces), mesh.n_triangles, n_occ, med(t_imp), med(t_first), t_tess, t_untrim,
                     t_frame, t_lines, med(t_or) if peer else nan, med(t_om) if peer else nan,
                     med(ratios) if peer else nan))
    if ctx is not None:
        ctx.release()
    print(f"CAD import benchmark, {W}x{H}, median of {a.repeats}, OPENBLAS_NUM_THREADS="
          f"{os.environ['OPENBLAS_NUM_THREADS']}, seconds")
    hdr = ("file", "surfaces", "triangles", "OCC tris", "import", "first tess", "tessellate", "untrimmed",
           "trim cost", "first frame", "geom. lines", "OCC read", "OCC BRepMesh", "vs OCC")
    widths = (24, 8, 9, 9, 9, 10, 10, 9, 9, 11, 11, 9, 12, 7)
    print(" | ".join(f"{h:>{w}}" for h, w in zip(hdr, widths)))
    for r in rows:
        name, ns, nt, no, ti, tf1, tt, tu, tf, tl, tor, tom, ratio = r
        print(" | ".join([f"{name[:24]:>24}", f"{ns:>8d}", f"{nt:>9d}", f"{no:>9d}", f"{ti:9.3f}", f"{tf1:10.3f}",
                          f"{tt:10.3f}", f"{tu:9.3f}", f"{tt / tu:8.2f}x", f"{tf:11.3f}", f"{tl:11.3f}",
                          f"{tor:9.3f}", f"{tom:12.3f}", f"{ratio:6.2f}x"]))


if __name__ == "__main__":
    main()
