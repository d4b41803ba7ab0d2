#!/usr/bin/env python3
"""Milliseconds per stage of one frame: tessellation, G-buffer, edges (GPU and CPU reference),
composite and readback, for Newell's teapot, teacup and teaspoon at 512, 1024 and 2048 square.

GPU stages are timed with ctx.finish() after the draw, so the GPU's work is counted, not only
the command submission.  The stage columns time the passes one by one (draw_gbuffer,
draw_edges, draw_composite: tone pass + line pass), interleaved with the CPU reference;
`frame` times whole frames as the renderer and the window draw them (Renderer.draw_frame: the
G-buffer, then the edge pass shading as it goes and the line pass; no readback), with the mesh on
the GPU, 3 x --repeat frames back to back as in a render loop (not after the CPU reference's
200 ms of numpy).  Medians.  numpy runs single-threaded (OPENBLAS_NUM_THREADS=1).

`--strokes-ab N`: instead, the teapot's 1024 x 1024 frame drawn with strokes (the default) and with
per-pixel lines (`--pixel-lines`), N interleaved pairs (each side 3 frames back to back, then
ctx.finish; the order alternates), one renderer each: the median ratio and its interquartile range.

usage: python benchmarks/bench_frame.py [--repeat 5] [--sizes 512,1024,2048] [--csv bench-out/frame.csv]
       python benchmarks/bench_frame.py --strokes-ab 40 [--models teapot] [--sizes 1024]
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import csv
import statistics
import time

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "gbuffer_npr", "data")
SHARED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data", "models")
MODELS = ("teapot", "teacup", "teaspoon")
STAGES = ("tessellation", "gbuffer", "edges_gpu", "edges_cpu", "composite", "readback", "frame")


def model_path(name):
    for d in (DATA, SHARED):
        p = os.path.join(d, f"newell_{name}_schneider1990.txt")
        if os.path.exists(p):
            return p
    raise SystemExit(f"newell_{name}_schneider1990.txt not found in {DATA} or {SHARED}")


def timed(fn, finish=None):
    t = time.perf_counter()
    out = fn()
    if finish is not None:
        finish()
    return (time.perf_counter() - t) * 1e3, out


def bench(ctx, scene, size, repeat):
    from gbuffer_npr.edges import detect_edges
    from gbuffer_npr.render import Renderer
    from gbuffer_npr.tessellate import tessellate

    r = Renderer(ctx)
    cam = scene.resolved_camera(size)
    rows = {k: [] for k in STAGES}
    for _ in range(repeat):
        rows["tessellation"].append(timed(lambda: tessellate(scene, cam, size))[0])
    r.prepare(scene, cam, size)
    r.draw_gbuffer()  # warm-up: upload, shader compile, target allocation
    r.draw_edges(scene.style.crease_angle)
    r.draw_composite()
    r.read_image()
    ctx.finish()
    for _ in range(repeat):
        g = timed(r.draw_gbuffer, ctx.finish)[0]
        e = timed(lambda: r.draw_edges(scene.style.crease_angle), ctx.finish)[0]
        c = timed(r.draw_composite, ctx.finish)[0]
        rows["gbuffer"].append(g)
        rows["edges_gpu"].append(e)
        rows["composite"].append(c)
        r.draw_frame(scene, cam, size)
        rows["readback"].append(timed(r.read_image)[0])
        gb = r.read_gbuffer()
        rows["edges_cpu"].append(timed(lambda gb=gb: detect_edges(gb, crease_angle=scene.style.crease_angle))[0])
    for _ in range(3 * repeat):
        rows["frame"].append(timed(lambda: r.draw_frame(scene, cam, size), ctx.finish)[0])
    n_tri = r.entry.mesh.n_triangles
    r.release()
    return {k: statistics.median(v) for k, v in rows.items()}, n_tri


def strokes_ab(ctx, scene, size, pairs):
    """Per-pair time ratios of the frame with strokes to the frame with per-pixel lines."""
    from dataclasses import replace

    import numpy as np

    from gbuffer_npr.render import Renderer

    cam = scene.resolved_camera(size)
    sides = {}
    for name, sub in (("strokes", True), ("pixel lines", False)):
        r = Renderer(ctx)
        st = replace(scene.style, subpixel_lines=sub)
        for _ in range(3):  # warm-up: tessellation, upload, compiles
            r.draw_frame(scene, cam, size, style=st)
        ctx.finish()
        sides[name] = (r, st)

    def run(name):
        r, st = sides[name]
        t = time.perf_counter()
        for _ in range(3):
            r.draw_frame(scene, cam, size, style=st)
        ctx.finish()
        return (time.perf_counter() - t) / 3 * 1e3

    ratios, ms = [], {"strokes": [], "pixel lines": []}
    for i in range(pairs):
        order = ("strokes", "pixel lines") if i % 2 == 0 else ("pixel lines", "strokes")
        got = {name: run(name) for name in order}
        for name in got:
            ms[name].append(got[name])
        ratios.append(got["strokes"] / got["pixel lines"])
    for r, _ in sides.values():
        r.release()
    q1, q3 = np.percentile(ratios, [25, 75])
    return statistics.median(ratios), q1, q3, {k: statistics.median(v) for k, v in ms.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--sizes", default="512,1024,2048")
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--csv", default="bench-out/frame.csv")
    ap.add_argument("--strokes-ab", type=int, default=0, metavar="PAIRS",
                    help="strokes against per-pixel lines, PAIRS interleaved pairs (first model and size)")
    args = ap.parse_args(argv)

    from gbuffer_npr import load_scene
    from gbuffer_npr.gl import create_context

    ctx = create_context()
    renderer = ctx.info.get("GL_RENDERER", "?")
    if args.strokes_ab:
        name, n = args.models.split(",")[0], int(args.sizes.split(",")[0])
        med, q1, q3, ms = strokes_ab(ctx, load_scene(model_path(name)), (n, n), args.strokes_ab)
        print(f"{name} {n}x{n}: strokes / per-pixel lines, median of {args.strokes_ab} interleaved pairs "
              f"{med:.3f} (IQR {q1:.3f}-{q3:.3f}); median ms: strokes {ms['strokes']:.1f}, "
              f"per-pixel lines {ms['pixel lines']:.1f}; GL_RENDERER = {renderer}")
        ctx.release()
        return
    results = []
    for name in args.models.split(","):
        scene = load_scene(model_path(name))
        for s in (int(x) for x in args.sizes.split(",")):
            med, n_tri = bench(ctx, scene, (s, s), args.repeat)
            results.append({"model": name, "size": f"{s}x{s}", "triangles": n_tri, **{k: round(v, 2) for k, v in med.items()}})
            print(f"  {name} {s}: frame {med['frame']:.1f} ms", flush=True)
    head = ["model", "size", "triangles", *STAGES]
    print(f"\nms per stage, median of {args.repeat}; GL_RENDERER = {renderer}; OPENBLAS_NUM_THREADS=1; "
          "frame = Renderer.draw_frame (G-buffer, edges + tone, lines; no readback)\n")
    from tabulate import tabulate

    print(tabulate([[row[k] for k in head] for row in results], headers=head, tablefmt="pipe"))
    if args.csv:
        os.makedirs(os.path.dirname(os.path.abspath(args.csv)), exist_ok=True)
        with open(args.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=head + ["gl_renderer"])
            w.writeheader()
            for row in results:
                w.writerow({**row, "gl_renderer": renderer})
        print(f"\nwrote {args.csv}")
    ctx.release()


if __name__ == "__main__":
    main()
