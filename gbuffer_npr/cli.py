"""The command line: a thin layer over the API (CONTRACT section 3).

Exit status: 0 success; 2 bad input or usage (one line on stderr); 3 no usable OpenGL.
Each command's handler is a small function `cmd_<name>(args)`; the work is in the API.
`--out` writes the format its extension names (the `*_FORMATS` tables below), else exits 2.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
import warnings

from .errors import GLError, InputError, NprError
from .limits import check_lines_memory

PROG = "gbuffer-npr"
EPILOG = "Exit status: 0 success, 2 bad input or usage, 3 no usable OpenGL (the message says what to install)."


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # usage errors: one line, exit 2
        command = self.prog[len(PROG):].strip()
        raise InputError(f"{command}: {message}" if command else message)


# a value that starts with a minus: a number, a comma list of numbers, WxH
_MINUS_VALUE = re.compile(r"-(\d|\.\d|inf|nan)", re.IGNORECASE)


def join_minus_values(argv: list) -> list:
    """`--eye -2,6,1` as `--eye=-2,6,1`.  argparse reads a token that starts with a minus as an
    option unless it is a plain negative number, so `--eye -2,6,1` would lose its value; a long
    option followed by such a token gets it joined with "=" (a flag so joined is refused by
    argparse, as the stray token would be).  Nothing after "--" is touched."""
    out = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--":
            out.extend(argv[i:])
            break
        if (a.startswith("--") and len(a) > 2 and "=" not in a and i + 1 < len(argv)
                and _MINUS_VALUE.match(argv[i + 1])):
            out.append(f"{a}={argv[i + 1]}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


# ---------------------------------------------------------------------------- value types
# argparse prefixes a type's message with "argument --NAME: "
def _size(text: str):
    try:
        w, h = text.lower().split("x")
        w, h = int(w), int(h)
    except ValueError:
        raise argparse.ArgumentTypeError(f"wants WxH (e.g. 1024x768), got {text!r}") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"width and height must be at least 1, got {text!r}")
    return (w, h)


def _floats(n: int, what: str, unit_range: bool = False):
    """A comma list of n finite floats (each in [0, 1] with `unit_range`)."""
    def parse(text: str):
        try:
            v = tuple(float(x) for x in text.split(","))
        except ValueError:
            raise argparse.ArgumentTypeError(f"wants {what}, got {text!r}") from None
        if len(v) != n:
            raise argparse.ArgumentTypeError(f"wants {n} numbers {what}, got {text!r}")
        if not all(math.isfinite(x) for x in v):
            raise argparse.ArgumentTypeError(f"wants finite numbers {what}, got {text!r}")
        if unit_range and not all(0.0 <= x <= 1.0 for x in v):
            raise argparse.ArgumentTypeError(f"wants {what} each in [0, 1], got {text!r}")
        return v

    return parse


_vec3 = _floats(3, "X,Y,Z")
_rgb = _floats(3, "R,G,B", unit_range=True)


def _number(low: float, low_open: bool, high: float | None = None, unit: str = ""):
    """A finite float in [low, high) or (low, high); the message quotes what the user typed."""
    def parse(text: str):
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"wants a number, got {text!r}") from None
        ok = math.isfinite(x) and (x > low if low_open else x >= low) and (high is None or x < high)
        if not ok:
            rng = (f"> {low:g}" if low_open else f">= {low:g}") if high is None else f"in ({low:g}, {high:g})"
            raise argparse.ArgumentTypeError(f"must be {rng}{unit}, got {text!r}")
        return x

    return parse


_positive = _number(0.0, True)
_nonnegative = _number(0.0, False)
_angle = _number(0.0, True, 180.0, " degrees")


# ---------------------------------------------------------------------------- --out formats
# extension -> what is written; the writers are in the commands below
RENDER_FORMATS = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".tif": "TIFF", ".tiff": "TIFF"}
GBUFFER_FORMATS = {".npz": "npz archive", ".tif": "multi-page TIFF", ".tiff": "multi-page TIFF"}
EDGES_FORMATS = {".npz": "npz archive", ".png": "PNG of lines", ".svg": "SVG of the chained lines"}
SILHOUETTES_FORMATS = {".json": "JSON", ".svg": "SVG"}
CHECK_FORMATS = {".json": "JSON"}


def _accepted(formats) -> str:
    return ", ".join(formats)


def _out(args, formats, default=None) -> tuple[str, str]:
    """--out (else `default`) and its extension, checked before any rendering: exit 2 for a
    folder, a missing folder, or an extension the command does not write."""
    from .io import check_target

    out = args.out or default
    if out is None:
        raise InputError(f"{args.command}: --out FILE is required ({_accepted(formats)})")
    ext = os.path.splitext(out)[1].lower()
    if os.path.isdir(out):
        example = os.path.join(out, default or f"{args.command}{next(iter(formats))}")
        raise InputError(f"{args.command}: --out {out} is a folder; give a file name (e.g. {example})")
    check_target(out)
    if ext not in formats:
        what = f"extension {ext!r}" if ext else "no extension"
        raise InputError(f"{args.command}: --out {out} has {what}; {args.command} writes {_accepted(formats)}")
    return out, ext


# ---------------------------------------------------------------------------- the parser
def _common(p: argparse.ArgumentParser, scene_optional: bool, out_help: str | None, size=(1024, 1024)):
    if scene_optional:
        p.add_argument("scene", nargs="?", help="scene file (.json, .bpt, Newell .txt, ...); default: the bundled teapot")
    else:
        p.add_argument("scene", help="scene file (.json, .bpt, Newell .txt, ...)")
    p.add_argument("--size", type=_size, default=size, help=f"image size WxH (default {size[0]}x{size[1]})")
    if out_help:
        p.add_argument("--out", metavar="FILE", help=out_help)
    p.add_argument("--eye", type=_vec3, help="camera eye X,Y,Z (replaces the scene's camera; default: the scene's "
                                             "camera, else a three-quarter view)")
    p.add_argument("--target", type=_vec3, help="camera target X,Y,Z")
    p.add_argument("--up", type=_vec3, help="camera up X,Y,Z (one parallel to the line of sight is replaced by "
                                            "+z, +y or +x, with a warning)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--fov", type=float, help="perspective: vertical field of view in degrees")
    g.add_argument("--ortho", type=float, help="orthographic: world height of the full image")
    p.add_argument("--tol-px", type=_positive, default=0.5, help="tessellation error bound in pixels (default 0.5)")
    p.add_argument("--debug", action="store_true", help="show full tracebacks and GL detail")


def _crease_option(p):
    p.add_argument("--crease-angle", type=_angle, help="crease angle in degrees (default: the scene style's, else 40)")


def _style_options(p: argparse.ArgumentParser):
    g = p.add_argument_group("style (overrides the scene file's \"style\")")
    g.add_argument("--shading", choices=["gooch", "two-light", "phong", "diffuse", "none"])
    g.add_argument("--gooch", type=_floats(4, "B,Y,ALPHA,BETA"), metavar="B,Y,ALPHA,BETA",
                   help="Gooch tone parameters (default 0.4,0.4,0.2,0.6)")
    g.add_argument("--no-highlights", action="store_true", help="no white Phong highlights")
    g.add_argument("--line-weights", choices=["one", "two", "depth"], help="line weight convention")
    g.add_argument("--line-width", type=_nonnegative,
                   help="heavy line width in pixels at 1024 rows (scales with height)")
    _crease_option(g)
    g.add_argument("--lines", help="comma list of line kinds to draw: contour,crease,part (empty: none)")
    g.add_argument("--white-interior", action="store_true", help="draw interior (crease) lines white")
    g.add_argument("--pixel-lines", action="store_true",
                   help="draw per-pixel lines (discs around the marked pixels) instead of the sub-pixel strokes")
    g.add_argument("--background", type=_rgb, help="background colour R,G,B in [0, 1]")
    g.add_argument("--light", type=_vec3, help="direction toward the light X,Y,Z")
    g.add_argument("--light-space", choices=["view", "world"], help="light fixed to the camera or the scene")
    g.add_argument("--material", choices=["matte", "metal"], help="material of every part (matte: Gooch tone; metal: bands)")
    g.add_argument("--color", type=_rgb, help="diffuse colour k_d R,G,B of every part")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog=PROG, description="NURBS models to technical illustrations.", epilog=EPILOG)
    sub = ap.add_subparsers(dest="command", parser_class=_Parser)

    p = sub.add_parser("render", help="the illustration as an image", epilog=EPILOG)
    _common(p, scene_optional=True, out_help="the illustration: .png, .jpg/.jpeg (quality 95) or .tif/.tiff "
                                             "(default render.png in the current folder)")
    _style_options(p)
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("gbuffer", help="the G-buffer arrays as .npz (or a multi-page TIFF)", epilog=EPILOG)
    _common(p, scene_optional=False,
            out_help="required: .npz (depth, normal, id, surface, uv: the contract's arrays) or .tif/.tiff (the "
                     "same arrays as one page each, in that order, named in each page's ImageDescription, "
                     "dtypes kept: float32 depth with inf on background, 3-sample float32 normal, uint32 id "
                     "and surface, 2-sample float32 uv)")
    p.set_defaults(func=cmd_gbuffer)

    p = sub.add_parser("edges", help="edge masks as .npz (or lines as .png)", epilog=EPILOG)
    _common(p, scene_optional=False, out_help="required: .npz (contour, crease, part, lines masks) or .png "
                                              "(lines, black on white)")
    _crease_option(p)
    p.add_argument("--cpu", action="store_true", help="use the CPU reference instead of the GPU pass")
    p.add_argument("--subpixel", action="store_true",
                   help="extension: put smooth silhouettes on the pixel their crossing falls in (may be the "
                        "farther pixel) instead of the nearer pixel")
    p.set_defaults(func=cmd_edges)

    p = sub.add_parser("silhouettes", help="geometric lines as .json or .svg", epilog=EPILOG)
    _common(p, scene_optional=False, out_help="required: .json (every line, section 4 of the contract) or .svg "
                                              "(the visible lines as vector paths)")
    _crease_option(p)
    p.add_argument("--hidden", action="store_true", help="SVG: draw hidden lines dashed")
    p.add_argument("--no-polish", action="store_true", help="skip Newton polishing of silhouette points")
    p.add_argument("--visibility", choices=("exact", "gbuffer"), default="exact", help="line visibility: exact (ray casting on the NURBS, quantitative invisibility, changes located to 0.005 px; the default) or gbuffer (the depth test against the G-buffer, per point: faster, pixel-accurate)")
    p.set_defaults(func=cmd_silhouettes)

    p = sub.add_parser("check", help="image edges against geometric lines", epilog=EPILOG)
    _common(p, scene_optional=False, out_help="also write the JSON report (as --json prints it) to this .json file")
    p.add_argument("--tol", type=_positive, default=1.5, help="match tolerance in pixels (default 1.5)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table (null: a "
                                                       "figure with nothing to measure)")
    _crease_option(p)
    p.add_argument("--visibility", choices=("exact", "gbuffer"), default="exact",
                   help="visibility of the geometric lines the edges are scored against: " + "line visibility: exact (ray casting on the NURBS, quantitative invisibility, changes located to 0.005 px; the default) or gbuffer (the depth test against the G-buffer, per point: faster, pixel-accurate)".split(": ", 1)[1])
    p.set_defaults(func=cmd_check)

    from .viewer import DEFAULT_VIEW_FILE, KEYS_HELP

    p = sub.add_parser("view", help="the real-time preview window", epilog=KEYS_HELP + "\n" + EPILOG,
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       description="Open a window showing the illustration live (needs a display: "
                                   "under no X server use xvfb-run -a gbuffer-npr view ...).")
    _common(p, scene_optional=True, out_help=None, size=(1024, 768))
    _style_options(p)
    g = p.add_argument_group("window")
    g.add_argument("--mode", choices=["object", "viewpoint"],
                   help="motion mode: move the object (light fixed to the eye) or the viewpoint (light fixed "
                        "in the scene); default from the light's space")
    g.add_argument("--frames", type=int, metavar="N", help="scripted run: draw N frames, then exit (0)")
    g.add_argument("--orbit", type=float, default=0.0, metavar="DEG",
                   help="scripted run: orbit the eye DEG degrees per frame about the scene's up axis")
    g.add_argument("--screenshot", metavar="PNG",
                   help="PNG written by the s key; with --frames the last frame (a {frame:03d} pattern: every frame)")
    g.add_argument("--keys", help='key presses to run: comma list of KEY or FRAME:KEY, e.g. "l,5:s,shift+b"')
    g.add_argument("--view-file", default=DEFAULT_VIEW_FILE,
                   help=f"scene file the v key saves view and style to, r reloads (default {DEFAULT_VIEW_FILE})")
    g.add_argument("--overlay", action="store_true", help="start with the geometric Srf-Node lines overlaid")
    g.add_argument("--no-panel", action="store_true", help="start with the imgui panel hidden (p shows it)")
    g.add_argument("--no-vsync", action="store_true", help="do not wait for the display's refresh")
    g.add_argument("--stats", metavar="JSON", help="write per-frame times and mesh size to this file on exit")
    g.add_argument("--motion-scale", type=int, default=1, metavar="K",
                   help="while the view moves draw at 1/K resolution (K=2 is about 3x faster on llvmpipe); "
                        "at rest always full resolution (default 1: never)")
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("bench", help="speed-against-error benchmarks", epilog=EPILOG)
    p.add_argument("--quick", action="store_true", help="a short run (under 3 minutes)")
    p.add_argument("--smoke", action="store_true", help="a tiny run that only checks the report builds (tests)")
    p.add_argument("--models", help="comma-separated subset of the plan's models (e.g. torus,teapot)")
    p.add_argument("--out", default="bench-out", help="output folder (default bench-out)")
    p.add_argument("--debug", action="store_true", help="show full tracebacks")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("batch", help="every (scene, view) job of a JSON Lines manifest", epilog=EPILOG +
                       " batch: 0 every job ok (or skipped), 1 some jobs failed (DIR/index.csv says which), "
                       "2 bad manifest or options.")
    p.add_argument("manifest", help='JSON Lines, one job a line: {"scene", "views", "style", "outputs", "size", '
                                    '"tol_px"} (README, Batch)')
    p.add_argument("--out", required=True, metavar="DIR", help="output folder: DIR/<scene stem>/<view>.<ext> "
                                                               "and DIR/index.csv")
    p.add_argument("--engine", choices=["local", "ray", "dask"], default="local",
                   help="local process pool (default), Ray or Dask distributed (pip install \"gbuffer-npr[cluster]\")")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: the CPU count); with no "
                                                             "--address also the local Ray CPUs / Dask workers")
    p.add_argument("--address", metavar="ADDR", help="cluster to join: Ray 'auto' or ray://HOST:PORT, Dask "
                                                     "tcp://HOST:PORT (default: start a local one)")
    p.add_argument("--job-timeout", type=_positive, metavar="S", help="seconds a job may take; one over it is "
                                                                       "recorded as an error")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (it shows on a terminal only)")
    p.add_argument("--debug", action="store_true", help="show full tracebacks")
    p.set_defaults(func=cmd_batch)
    return ap


# ---------------------------------------------------------------------------- shared steps
def load(args):
    """The scene named on the command line (or the bundled teapot) and the camera to use."""
    from .loaders import load_default_scene, load_scene

    scene = load_scene(args.scene) if getattr(args, "scene", None) else load_default_scene()
    cam = scene.camera
    if any(getattr(args, k, None) is not None for k in ("eye", "target", "up", "fov", "ortho")):
        from .camera import Camera

        if cam is None:
            cam = scene.resolved_camera(args.size)
        cam = cam.with_overrides(eye=args.eye, target=args.target, up=args.up, fov=args.fov, ortho=args.ortho)
        if isinstance(cam, Camera):
            scene = scene.with_camera(cam)
    return scene, scene.resolved_camera(args.size)


def style_from_args(scene, args):
    """The scene with the command-line style, light, background and material overrides applied:
    a new Scene (the given one is left as it is)."""
    from dataclasses import replace

    st = scene.style
    kw = {}
    if getattr(args, "shading", None):
        kw["shading"] = args.shading
    if getattr(args, "gooch", None):
        b, y, a, be = args.gooch
        kw.update(gooch_b=b, gooch_y=y, gooch_alpha=a, gooch_beta=be)
    if getattr(args, "no_highlights", False):
        kw["highlights"] = False
    if getattr(args, "line_weights", None):
        kw["line_weights"] = args.line_weights
    if getattr(args, "line_width", None) is not None:
        from .scene import LINE_WIDTH_ROWS

        kw["line_width"] = args.line_width / LINE_WIDTH_ROWS
    if getattr(args, "crease_angle", None) is not None:
        kw["crease_angle"] = args.crease_angle
    if getattr(args, "lines", None) is not None:
        kw["lines"] = tuple(x for x in args.lines.split(",") if x)
    if getattr(args, "white_interior", False):
        kw["white_interior"] = True
    if getattr(args, "pixel_lines", False):
        kw["subpixel_lines"] = False
    changes = {"style": replace(st, **kw)} if kw else {}
    if getattr(args, "background", None) is not None:
        changes["background"] = args.background
    if getattr(args, "light", None) is not None or getattr(args, "light_space", None):
        from .scene import Light

        changes["light"] = Light(direction=args.light or scene.light.direction,
                                 space=args.light_space or scene.light.space)
    if getattr(args, "material", None) or getattr(args, "color", None) is not None:
        from .scene import Material

        changes["parts"] = [replace(p, material=Material(type=args.material or p.material.type,
                                                         color=args.color if args.color is not None else p.material.color))
                            for p in scene.parts]
    return replace(scene, **changes) if changes else scene


def gl_context(args):
    """The OpenGL context of one command, with the image size checked against the GL maximum
    and the memory budget before any texture is made (exit 2 naming the limit)."""
    from .gl import create_context
    from .limits import check_image_size

    ctx = create_context()
    check_image_size(args.size, ctx)  # GL maximum first (names the limit), then the budget
    return ctx


def _crease_angle(args, scene) -> float:
    """--crease-angle, else the scene style's."""
    return args.crease_angle if args.crease_angle is not None else scene.style.crease_angle


# ---------------------------------------------------------------------------- commands
def cmd_render(args):
    from .io import write_image
    from .render import render_image

    scene, cam = load(args)
    scene = style_from_args(scene, args)
    out, _ = _out(args, RENDER_FORMATS, "render.png")
    img = render_image(scene, cam, args.size, tol_px=args.tol_px, ctx=gl_context(args))
    write_image(out, img)
    print(f"wrote {out} ({args.size[0]}x{args.size[1]})")


def _write_gbuffer_npz(out, gb):
    from .io import write_npz

    write_npz(out, **gb.arrays())


def _write_gbuffer_tiff(out, gb):
    from .io import write_tiff_pages

    write_tiff_pages(out, gb.arrays())


GBUFFER_WRITERS = {".npz": _write_gbuffer_npz, ".tif": _write_gbuffer_tiff, ".tiff": _write_gbuffer_tiff}


def cmd_gbuffer(args):
    from .render import Renderer

    scene, cam = load(args)
    out, ext = _out(args, GBUFFER_FORMATS)
    with Renderer(gl_context(args)) as r:
        gb = r.frame(scene, cam, args.size, tol_px=args.tol_px, image=False, gbuffer=True).gbuffer
    GBUFFER_WRITERS[ext](out, gb)
    print(f"wrote {out}")


def _write_edges_npz(out, em, scene, args):
    from .io import write_npz

    write_npz(out, **em.arrays())


def _write_edges_png(out, em, scene, args):
    import numpy as np

    from .io import write_png

    write_png(out, np.where(em.lines, 0, 255).astype(np.uint8))


# `edges --out` by extension: writer(out, edge_maps, scene, args); a format is a new entry here
# and in EDGES_FORMATS
def _write_edges_svg(out, em, scene, args):
    from .io import write_text
    from .strokes import edges_to_svg

    write_text(out, edges_to_svg(em.crossings, args.size, scene.style))


EDGES_WRITERS = {".npz": _write_edges_npz, ".png": _write_edges_png, ".svg": _write_edges_svg}


def cmd_edges(args):
    from .render import edges_for_scene

    scene, cam = load(args)
    out, ext = _out(args, EDGES_FORMATS)
    crease = _crease_angle(args, scene)
    em = edges_for_scene(scene, cam, args.size, crease_angle=crease, backend="cpu" if args.cpu else "gpu",
                         tol_px=args.tol_px, subpixel=args.subpixel, ctx=gl_context(args))
    EDGES_WRITERS[ext](out, em, scene, args)
    print(f"wrote {out}")


def cmd_silhouettes(args):
    from .io import write_json, write_text
    from .render import Renderer
    from .silhouettes import geometric_lines, lines_to_json, lines_to_svg

    scene, cam = load(args)
    check_lines_memory(len(scene.surfaces), args.scene)  # before any work on them
    out, ext = _out(args, SILHOUETTES_FORMATS)
    crease = _crease_angle(args, scene)
    with Renderer(gl_context(args)) as r:  # visibility from the G-buffer at --tol-px
        f = r.frame(scene, cam, args.size, tol_px=args.tol_px, image=False, gbuffer=True)
    curves = geometric_lines(scene, f.camera, args.size, crease_angle=crease, polish=not args.no_polish,
                             gbuffer=f.gbuffer, visibility=args.visibility, tess_px=args.tol_px, mesh=f.mesh)
    if ext == ".svg":
        write_text(out, lines_to_svg(curves, args.size, scene.style, hidden=args.hidden))
    else:
        write_json(out, lines_to_json(curves, args.size))
    print(f"wrote {out} ({len(curves)} curves)")


def cmd_check(args):
    import json

    from .compare import check, format_report
    from .io import write_json

    scene, cam = load(args)
    check_lines_memory(len(scene.surfaces), args.scene)  # before any work on them
    out = _out(args, CHECK_FORMATS)[0] if args.out else None
    crease = _crease_angle(args, scene)
    res = check(scene, cam, args.size, tol=args.tol, crease_angle=crease, tol_px=args.tol_px, ctx=gl_context(args),
                visibility=args.visibility)
    if out:
        write_json(out, res)
    print(json.dumps(res) if args.json else format_report(res))


def cmd_view(args):
    from .viewer import run_viewer

    scene, cam = load(args)
    return run_viewer(style_from_args(scene, args), cam, args)


def cmd_bench(args):
    # the harness is benchmarks/harness.py of a source checkout, beside the package folder; a
    # wheel does not carry it
    import os

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if not os.path.isfile(os.path.join(root, "benchmarks", "harness.py")):
        raise InputError("bench runs from a source checkout only (benchmarks/ is not beside this installed "
                         "package): git clone the repository, pip install -e . in it, and run gbuffer-npr bench there")
    if root not in sys.path:
        sys.path.insert(0, root)
    from benchmarks.harness import run_bench

    return run_bench(args)


def cmd_batch(args):
    from .batch import run_batch, summary

    rows, rc = run_batch(args.manifest, args.out, engine=args.engine, workers=args.workers, address=args.address,
                         job_timeout=args.job_timeout, progress=False if args.no_progress else None)
    print(summary(rows, args.out))
    return rc


# ---------------------------------------------------------------------------- entry point
def main(argv=None) -> int:
    argv = join_minus_values(list(sys.argv[1:] if argv is None else argv))
    debug = "--debug" in argv
    try:
        ap = build_parser()
        args = ap.parse_args(argv)
        if not getattr(args, "command", None):
            ap.print_help()
            return 2
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning  # restored when the block ends
            rc = args.func(args)
        return int(rc or 0)
    except SystemExit as e:  # --help
        return int(e.code or 0)
    except GLError as e:
        if debug:
            raise
        print(f"{PROG}: OpenGL: {e}", file=sys.stderr)
        return 3
    except (InputError, NprError) as e:
        if debug:
            raise
        print(f"{PROG}: {_one_line(str(e))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """A warning as one line on stderr."""
    print(f"{PROG}: warning: {_one_line(str(message))}", file=sys.stderr if file is None else file)


def _one_line(msg: str) -> str:
    return " ".join(msg.split())


if __name__ == "__main__":
    sys.exit(main())
