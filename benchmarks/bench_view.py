#!/usr/bin/env python3
"""Frames per second of the preview window: the teapot at 1024 x 768 over a 360-degree orbit.

Two rows, measured in the same run on the same machine:
- window: `gbuffer-npr view --frames N --orbit 360/N --no-vsync --stats` under Xvfb (GLX; on a
  desktop, the real display).  A frame is the wall time from one swap to the next: events,
  camera, G-buffer, edges, composite, the imgui panel and the swap itself.  Frame 0 (shader
  compilation, the first tessellation) is left out.
- window --motion-scale 2: the same, drawing the moving view at half resolution stretched over
  the window (the final, resting frame is full resolution).
- offscreen: the same Renderer passes (draw_gbuffer + draw_illustration, as the window draws)
  through EGL into an offscreen target for the same orbit cameras and the same reused mesh,
  timed with ctx.finish() after each frame (the baseline: what the passes cost with no window).
Plus the median milliseconds of each pass offscreen run one by one (G-buffer, edges, composite:
tone + lines), which is where a frame goes.  Medians over the orbit; numpy single-threaded (OPENBLAS_NUM_THREADS=1).

usage: python benchmarks/bench_view.py [--size 1024x768] [--frames 360] [--quick] [--csv out.csv]
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
from dataclasses import replace  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def window_run(size, frames, orbit, panel=True, motion_scale=1, pixel_lines=False):
    """Per-frame milliseconds of a scripted window run (frame 0 dropped)."""
    with tempfile.TemporaryDirectory() as d:
        stats = os.path.join(d, "stats.json")
        cmd = [sys.executable, "-m", "gbuffer_npr", "view", "--size", f"{size[0]}x{size[1]}", "--frames",
               str(frames), "--orbit", str(orbit), "--no-vsync", "--stats", stats, "--motion-scale", str(motion_scale)]
        if not panel:
            cmd.append("--no-panel")
        if pixel_lines:
            cmd.append("--pixel-lines")
        if not os.environ.get("DISPLAY"):
            xvfb = shutil.which("xvfb-run")
            if xvfb is None:
                raise SystemExit("no display and no xvfb-run: apt-get install xvfb xauth")
            cmd = [xvfb, "-a", "-s", "-screen 0 1920x1200x24", *cmd]
        p = subprocess.run(cmd, check=False, capture_output=True, text=True)
        if p.returncode != 0:
            raise SystemExit(f"view failed ({p.returncode}): {p.stderr.strip()}")
        with open(stats) as f:
            s = json.load(f)
    return np.asarray(s["frame_ms"][1:]), s


def offscreen_run(size, frames, orbit, pixel_lines=False):
    """Per-frame and per-pass milliseconds of the same passes offscreen (EGL), same orbit."""
    from gbuffer_npr.gl import create_context
    from gbuffer_npr.loaders import load_default_scene
    from gbuffer_npr.render import Renderer
    from gbuffer_npr.camera_motion import free_camera, turntable
    from gbuffer_npr.viewer.tessellation import TessellationCache

    scene = load_default_scene()
    ctx = create_context()
    r = Renderer(ctx)
    cam0 = free_camera(scene.resolved_camera(size))
    tess = TessellationCache(scene)
    frame_ms, passes = [], {"gbuffer": [], "edges": [], "composite": []}
    cam = cam0
    style = replace(scene.style, subpixel_lines=not pixel_lines)
    for i in range(frames):
        if i:
            cam = turntable(cam, orbit, 0.0, scene.up)
        fitted = scene.resolved_camera(size, cam)
        tess.update(fitted, size, block=True)
        r.use_mesh(scene, tess.entry, fitted, size)
        t0 = time.perf_counter()  # the window's frame: G-buffer, then edges + tone and lines
        r.draw_gbuffer(fitted, size)
        r.draw_illustration(style)
        ctx.finish()
        t1 = time.perf_counter()
        r.draw_gbuffer(fitted, size)  # the same passes one by one, for where the time goes
        ctx.finish()
        t2 = time.perf_counter()
        r.draw_edges(style.crease_angle, subpixel=style.subpixel_lines)
        ctx.finish()
        t3 = time.perf_counter()
        r.draw_composite(style)
        ctx.finish()
        t4 = time.perf_counter()
        if i:
            frame_ms.append((t1 - t0) * 1e3)
            for k, a, b in (("gbuffer", t1, t2), ("edges", t2, t3), ("composite", t3, t4)):
                passes[k].append((b - a) * 1e3)
    info = ctx.info.get("GL_RENDERER", "")
    tri = tess.entry.mesh.n_triangles
    tess.close()
    r.release()
    ctx.release()
    return np.asarray(frame_ms), {k: float(np.median(v)) for k, v in passes.items()}, info, tri


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", default="1024x768")
    ap.add_argument("--frames", type=int, default=360, help="frames over the full orbit (default 360: 1 deg/frame)")
    ap.add_argument("--quick", action="store_true", help="36 frames (10 degrees per frame)")
    ap.add_argument("--csv", help="write the table as CSV here")
    ap.add_argument("--pixel-lines", action="store_true", help="per-pixel lines instead of the strokes (an A/B baseline)")
    a = ap.parse_args(argv)
    size = tuple(int(x) for x in a.size.lower().split("x"))
    frames = 36 if a.quick else a.frames
    orbit = 360.0 / frames
    load0 = os.getloadavg()[0]
    win, stats = window_run(size, frames + 1, orbit, pixel_lines=a.pixel_lines)
    win2, _ = window_run(size, frames + 1, orbit, motion_scale=2, pixel_lines=a.pixel_lines)
    off, passes, info, tri = offscreen_run(size, frames + 1, orbit, pixel_lines=a.pixel_lines)
    load1 = os.getloadavg()[0]
    rows = []
    base = float(np.median(off))
    for name, ms in (("window (Xvfb/GLX)", win), ("window, --motion-scale 2 (1/2 res while moving)", win2),
                     ("offscreen (EGL)", off)):
        med = float(np.median(ms))
        rows.append({"path": name, "frames": len(ms), "median_ms": med, "p90_ms": float(np.percentile(ms, 90)),
                     "fps": 1e3 / med, "vs_offscreen": med / base})
    print(f"teapot, {size[0]}x{size[1]}, {tri} triangles, {frames} frames over 360 degrees; renderer: {info}; "
          f"{stats['tessellations']} tessellation(s) in the window run; load average {load0:.1f} -> {load1:.1f} "
          f"on {os.cpu_count()} cores")
    print()
    print("| path | frames | median ms | p90 ms | fps (1/median) | x offscreen |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['path']} | {r['frames']} | {r['median_ms']:.1f} | {r['p90_ms']:.1f} | {r['fps']:.1f} | "
              f"{r['vs_offscreen']:.2f} |")
    print()
    print("| offscreen pass | median ms |")
    print("|---|---:|")
    for k, v in passes.items():
        print(f"| {k} | {v:.1f} |")
    print(f"\ntarget: >= 20 fps (window median <= 50 ms): "
          f"{'met' if rows[0]['fps'] >= 20 else 'NOT met'} ({rows[0]['fps']:.1f} fps full resolution, "
          f"{rows[1]['fps']:.1f} fps at --motion-scale 2)")
    if a.csv:
        os.makedirs(os.path.dirname(os.path.abspath(a.csv)), exist_ok=True)
        with open(a.csv, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
