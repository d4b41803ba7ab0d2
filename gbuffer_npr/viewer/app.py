"""The real-time preview window (`gbuffer-npr view`): turn the model and the illustration follows.

The window draws with the very passes of offscreen rendering (`gbuffer_npr.render.Renderer`:
G-buffer, GPU edges, GPU composite) into the window's framebuffer; the window itself is
`gbuffer_npr.platforms.Window`.  Per frame only the vertex positions relative to the eye are
re-uploaded (float64 on the CPU first, the renderer's precision rule).  Line widths are in pixels
of the image height, the same every frame, so lines do not breathe during a slow orbit.  Camera
motion is `gbuffer_npr.camera_motion`; beside this module: the mesh (`tessellation`), the bindings
(`input`), the geometric-lines overlay (`overlay`) and the imgui panel (`panel`).
"""
from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from ..camera import Camera
from ..camera_motion import free_camera, light_from_screen, light_in_space, pan, trackball, turntable, zoom
from ..errors import InputError
from ..scene import LINE_WIDTH_ROWS, Light, Material, Part, Scene, Style
from .input import (
    BACKGROUNDS,
    GOOCH_STEP,
    KEY_ORBIT_DEG,
    LINE_KINDS,
    LINE_WEIGHTS,
    ORBIT_DEG_PER_PX,
    SHADING_LABELS,
    SHADINGS,
    ZOOM_STEP,
    parse_keys,
)
from .overlay import LineOverlay
from .tessellation import TessellationCache

DEFAULT_VIEW_FILE = "gbuffer-npr-view.json"


@dataclass
class ViewState:
    """What the user changes: view, motion mode, light, style, overlays."""

    camera: Camera
    mode: str  # 'object' | 'viewpoint'
    light: Light
    style: Style
    shading: str  # one of SHADINGS
    background: tuple
    overlay: bool = False
    panel: bool = True
    saved_lines: tuple = LINE_KINDS



class Viewer:
    """The preview: a Window, the shared Renderer, camera control, keys, the imgui panel.

    Parameters
    ----------
    scene : Scene
        Its light, background and style are the starting state.
    camera : Camera
        The starting view (near/far are refitted every frame).
    size : (W, H)
        Window size.
    mode : {'object', 'viewpoint'}, optional
        Motion mode; default from the scene's light space ('view' -> object, 'world' -> viewpoint).
    tol_px : float
        Tessellation error bound in pixels.
    view_file : str
        Where `v` saves and `r` reloads the view and style.
    screenshot : str, optional
        Where `s` writes (else numbered files gbuffer-npr-view-NNN.png).
    vsync, visible, panel, overlay : bool
    motion_scale : int
        While the view moves, draw at 1/motion_scale of the resolution and stretch it over the
        window (1: never); a view at rest is always drawn at full resolution.
    """

    def __init__(self, scene: Scene, camera: Camera, size=(1024, 768), mode: str | None = None, tol_px: float = 0.5,
                 view_file: str = DEFAULT_VIEW_FILE, screenshot: str | None = None, vsync: bool = True,
                 visible: bool = True, panel: bool = True, overlay: bool = False, motion_scale: int = 1):
        from ..platforms import Window
        from ..render import Renderer
        from .panel import _Panel

        self.scene = scene
        self.up = tuple(scene.up)
        mode = mode or ("object" if scene.light.space == "view" else "viewpoint")
        if mode not in ("object", "viewpoint"):
            raise InputError(f"--mode must be 'object' or 'viewpoint', got {mode!r}")
        cam = free_camera(camera)
        light = light_in_space(scene.light, "view" if mode == "object" else "world", scene.resolved_camera(size, cam))
        self.state = ViewState(camera=cam, mode=mode, light=light, style=scene.style,
                               shading=scene.style.shading, background=tuple(scene.background),
                               overlay=overlay, panel=panel)
        self.home = cam
        self.view_file = view_file
        self.screenshot_path = screenshot
        self.messages: list = []  # (time, text) shown in the panel
        self.frame_ms: list = []
        self.frame_moving: list = []  # drawn at the motion resolution
        self.frame_index = 0
        self._shot_counter = 0
        self._drag = None
        self._dirty = 3
        self._draw_scene = None
        self._last_t = None
        self.motion_scale = max(1, int(motion_scale))
        self.moving = False
        self._prev_cam = None
        self._motion = None  # (texture, framebuffer) of motion frames
        self._upscale = None  # (program, vao)

        self.window = Window(size, title=f"gbuffer-npr view: {os.path.basename(scene.source) or 'teapot'}",
                             vsync=vsync, visible=visible)
        self.ctx = self.window.ctx
        try:
            self.renderer = Renderer(self.ctx)
            self.tess = TessellationCache(scene, tol_px)
            self.lines = LineOverlay(self.ctx)
            self._overlay_pool = ThreadPoolExecutor(1, "gbuffer-npr-overlay")
            self._overlay_future = None
            self._overlay_key = None  # (camera, size) of the lines in self.lines
            self._line_model = None
            self.gui = _Panel(self) if panel is not None else None
        except Exception:
            self.window.destroy()
            raise
        h = self.window.handlers
        h.key, h.mouse_press, h.mouse_release = self._on_key, self._on_press, self._on_release
        h.mouse_move, h.scroll, h.resize = self._on_move, self._on_scroll, self._on_resize
        if self.gui is not None and self.gui.renderer is not None:
            h.raw.append(self.gui.renderer)

    # ------------------------------------------------------------------ state helpers
    @property
    def size(self) -> tuple:
        return self.window.buffer_size

    def current_camera(self) -> Camera:
        """The camera of this frame, near/far fitted to the scene."""
        return self.scene.resolved_camera(self.size, self.state.camera)

    def draw_style(self) -> Style:
        st = self.state
        return replace(st.style, shading="gooch" if st.shading == "metal" else st.shading)

    def draw_scene(self) -> Scene:
        """The scene as drawn: with 'metal' shading every part gets the metal material."""
        st = self.state
        key = (st.shading == "metal", st.light, st.background)
        if self._draw_scene is None or self._draw_scene[0] != key:
            parts = self.scene.parts
            if st.shading == "metal":
                parts = [Part(p.name, p.surfaces, Material("metal", p.material.color)) for p in parts]
            sc = Scene(parts=parts, camera=None, light=st.light, background=st.background,
                       style=self.draw_style(), source=self.scene.source, up=self.scene.up)
            self._draw_scene = (key, sc)
        self._draw_scene[1].style = self.draw_style()
        return self._draw_scene[1]

    def say(self, text: str) -> None:
        self.messages = (self.messages + [(time.monotonic(), text)])[-4:]
        print(f"gbuffer-npr view: {text}", flush=True)

    def set_style(self, **kw) -> None:
        try:
            self.state.style = replace(self.state.style, **kw)
        except InputError:
            pass  # a slider pushed past a limit keeps the last valid style
        self._dirty = 3

    def set_mode(self, mode: str) -> None:
        st = self.state
        if mode == st.mode:
            return
        st.light = light_in_space(st.light, "view" if mode == "object" else "world", self.current_camera())
        st.mode = mode
        self.say(f"motion mode: {'move object (light fixed to the eye)' if mode == 'object' else 'move viewpoint (light fixed in the scene)'}")

    def set_light_view(self, d_view) -> None:
        """Point the light along the view-space direction d_view (kept in the mode's space)."""
        light = Light(direction=tuple(d_view), space="view")
        self.state.light = light_in_space(light, "view" if self.state.mode == "object" else "world",
                                          self.current_camera())
        self._dirty = 3

    def document(self) -> dict:
        """This view and style as a scene file `render` reproduces."""
        st = self.state
        sc = self.draw_scene()
        from ..loaders.scene_writer import scene_to_document

        return scene_to_document(sc, self.current_camera(), st.light, self.draw_style(), st.background)

    def save_view(self, path: str | None = None) -> str:
        from ..io import write_json

        path = path or self.view_file
        write_json(path, self.document())
        self.say(f"saved view and style to {path} (gbuffer-npr render {path} --size {self.size[0]}x{self.size[1]})")
        return path

    def load_view(self, path: str | None = None) -> None:
        """Camera, light, background and style from a scene file (the geometry stays)."""
        from ..loaders import load_scene

        path = path or self.view_file
        try:
            sc = load_scene(path)
        except (InputError, OSError) as e:
            self.say(f"could not load {path}: {' '.join(str(e).split())}")
            return
        st = self.state
        if sc.camera is not None:
            st.camera = free_camera(sc.camera)
        st.mode = "object" if sc.light.space == "view" else "viewpoint"
        st.light, st.background, st.style = sc.light, tuple(sc.background), sc.style
        st.shading = "metal" if (sc.style.shading == "gooch" and all(p.material.type == "metal" for p in sc.parts)
                                 and not all(p.material.type == "metal" for p in self.scene.parts)) else sc.style.shading
        self._dirty = 3
        self.say(f"loaded view and style from {path}")

    def screenshot(self, path: str | None = None) -> None:
        """Write the next frame (illustration and overlay, not the panel) as a PNG."""
        if path is None:
            path = self.screenshot_path
        if path is None:
            self._shot_counter += 1
            path = f"gbuffer-npr-view-{self._shot_counter:03d}.png"
        self._pending_shot = path
        self._dirty = 3

    # ------------------------------------------------------------------ input
    def _gui_wants(self, what: str) -> bool:
        return self.gui is not None and self.state.panel and self.gui.wants(what)

    def _on_key(self, name, pressed, mods, scripted: bool = False) -> None:
        self._dirty = 3
        if not pressed or (not scripted and self._gui_wants("keyboard")):
            return
        self.key(name, bool(mods.shift))

    def key(self, name: str, shift: bool = False) -> None:
        """Apply one key press (the bindings of KEYS_HELP)."""
        st = self.state
        sty = st.style
        self._dirty = 3
        sign = 1.0 if shift else -1.0
        if name in ("q", "escape"):
            self.window.close()
        elif name == "m":
            self.set_mode("viewpoint" if st.mode == "object" else "object")
        elif name == "l":
            if sty.lines:
                st.saved_lines = sty.lines
                self.set_style(lines=())
            else:
                self.set_style(lines=st.saved_lines or LINE_KINDS)
            self.say("lines " + (", ".join(st.style.lines) or "off"))
        elif name in ("1", "2", "3"):
            k = LINE_KINDS[int(name) - 1]
            lines = tuple(x for x in LINE_KINDS if (x in sty.lines) != (x == k))
            self.set_style(lines=lines)
        elif name == "w":
            self.set_style(line_weights=LINE_WEIGHTS[(LINE_WEIGHTS.index(sty.line_weights) + 1) % 3])
            self.say(f"line weights: {st.style.line_weights}")
        elif name in ("[", "]"):
            px = sty.line_width * LINE_WIDTH_ROWS + (0.5 if name == "]" else -0.5)  # the CLI's unit
            self.set_style(line_width=max(px, 0.5) / LINE_WIDTH_ROWS)
        elif name in (",", "."):
            a = sty.crease_angle + (5.0 if name == "." else -5.0)
            self.set_style(crease_angle=float(np.clip(a, 5.0, 175.0)))
        elif name == "c":
            st.shading = SHADINGS[(SHADINGS.index(st.shading) + 1) % len(SHADINGS)]
            self.say(f"shading: {SHADING_LABELS[SHADINGS.index(st.shading)]}")
        elif name == "h":
            self.set_style(highlights=not sty.highlights)
        elif name == "k":
            bg = tuple(st.background)
            i = BACKGROUNDS.index(bg) if bg in BACKGROUNDS else -1
            st.background = BACKGROUNDS[(i + 1) % len(BACKGROUNDS)]
        elif name in ("b", "y", "a", "e"):
            f = {"b": "gooch_b", "y": "gooch_y", "a": "gooch_alpha", "e": "gooch_beta"}[name]
            self.set_style(**{f: float(np.clip(getattr(sty, f) + sign * GOOCH_STEP, 0.0, 1.0))})
        elif name == "o":
            st.overlay = not st.overlay
            self._overlay_key = None
        elif name in ("left", "right"):
            self._orbit_drag((1 if name == "right" else -1) * KEY_ORBIT_DEG / ORBIT_DEG_PER_PX, 0)
        elif name in ("up", "down"):
            self._orbit_drag(0, (1 if name == "down" else -1) * KEY_ORBIT_DEG / ORBIT_DEG_PER_PX)
        elif name in ("=", "-"):
            st.camera = zoom(st.camera, ZOOM_STEP if name == "=" else 1 / ZOOM_STEP)
        elif name in ("0", "home"):
            st.camera = self.home
        elif name in ("p", "f1"):
            st.panel = not st.panel
        elif name == "s":
            self.screenshot()
        elif name == "v":
            self.save_view()
        elif name == "r":
            self.load_view()

    def _orbit_drag(self, dx_px, dy_px) -> None:
        st = self.state
        k = ORBIT_DEG_PER_PX
        if st.mode == "object":
            st.camera = trackball(st.camera, dx_px * k, dy_px * k)
        else:
            st.camera = turntable(st.camera, -dx_px * k, -dy_px * k, self.up)

    def _on_press(self, x, y, button, mods) -> None:
        self._dirty = 3
        if self._gui_wants("mouse"):
            return
        if button == 3 or (button == 1 and mods.ctrl):
            self._drag = "light"
            self._light_at(x, y)
        elif button == 2 or (button == 1 and mods.shift):
            self._drag = "pan"
        elif button == 1:
            self._drag = "orbit"

    def _on_release(self, x, y, button, mods) -> None:
        self._dirty = 3
        self._drag = None

    def _light_at(self, x, y) -> None:
        self.set_light_view(light_from_screen(x, y, self.window.size))

    def _on_move(self, x, y, dx, dy, buttons) -> None:
        self._dirty = 3
        r = self.window.pixel_ratio
        if self._drag == "orbit":
            self._orbit_drag(dx, dy)
        elif self._drag == "pan":
            self.state.camera = pan(self.state.camera, dx * r, dy * r, self.size[1])
        elif self._drag == "light":
            self._light_at(x, y)

    def _on_scroll(self, dx, dy) -> None:
        self._dirty = 3
        if not self._gui_wants("mouse") and dy:
            self.state.camera = zoom(self.state.camera, ZOOM_STEP ** float(dy))

    def _on_resize(self, w, h) -> None:
        self._dirty = 3

    # ------------------------------------------------------------------ overlay
    def _update_overlay(self, cam: Camera, size, block: bool) -> bool:
        """Start / collect the geometric lines for this view once it rests; True if new lines."""
        st = self.state
        if not st.overlay:
            if self.lines.n:
                self.lines.release_buffers()
            return False
        try:
            from ..silhouettes import LineModel, default_level, geometric_lines
        except ImportError as e:
            st.overlay = False
            self.say(f"geometric lines unavailable ({e})")
            return False
        key = (cam, tuple(size), st.style.crease_angle)
        changed = False
        f = self._overlay_future
        if f is not None and (block or f.done()):
            self._overlay_future = None
            try:
                fkey, curves = f.result()
            except Exception as e:  # noqa: BLE001 - shown in the panel, never fatal for the window
                self.say(f"geometric lines failed: {' '.join(str(e).split())}")
                fkey, curves = None, None
            if fkey == key and curves is not None:
                self.lines.set_curves(curves)
                self._overlay_key = fkey
                changed = True
        if self._overlay_key != key and self.lines.n:
            self.lines.release_buffers()  # never show an older view's lines
        resting = block or not self._drag
        if self._overlay_key != key and self._overlay_future is None and resting:
            gb = self.renderer.read_gbuffer()  # this frame's G-buffer: visibility for free
            level = default_level(self.scene, cam, size) if self._line_model is None else None

            def job(scene=self.scene, cam=cam, size=tuple(size), gb=gb, key=key):
                if self._line_model is None:  # view-independent: built once, on this worker
                    self._line_model = LineModel.build(scene, level)
                # the overlay follows the view: the G-buffer's per-point depth test, not ray casting
                return key, geometric_lines(scene, cam, size, crease_angle=key[2], gbuffer=gb,
                                            model=self._line_model, visibility="gbuffer")

            self._overlay_future = self._overlay_pool.submit(job)
            if block:
                return self._update_overlay(cam, size, block=True) or changed
        return changed

    # ------------------------------------------------------------------ frames
    def frame(self, shot: str | None = None, settle: bool = False) -> None:
        """Draw one frame into the window and show it.

        With `settle` the pending tessellation and overlay are waited for first (scripted runs
        and screenshots: the picture is that of the final state, not of a frame in between).
        """
        t0 = time.perf_counter()
        size = self.size
        if size[0] < 1 or size[1] < 1:  # minimised
            self.window.swap()
            return
        cam = self.current_camera()
        if self.tess.update(cam, size, block=settle) and self.tess.error:
            self.say(self.tess.error)
        r = self.renderer
        scene = self.draw_scene()
        style = scene.style
        screen = self.ctx.screen
        moving = (self.motion_scale > 1 and not settle and not shot and not getattr(self, "_pending_shot", None)
                  and (self._drag is not None or (self._prev_cam is not None and cam != self._prev_cam)))
        self._prev_cam = cam
        if moving:  # the same passes at 1/motion_scale of the resolution, stretched over the window
            lo = (max(1, size[0] // self.motion_scale), max(1, size[1] // self.motion_scale))
            cam_lo = self.scene.resolved_camera(lo, self.state.camera)
            r.use_mesh(scene, self.tess.entry, cam_lo, lo)
            r.draw_gbuffer(cam_lo, lo)
            r.draw_illustration(style, self.state.light, self.state.background, framebuffer=self._motion_target(lo))
            self._draw_upscaled(size)
        else:
            r.use_mesh(scene, self.tess.entry, cam, size)
            r.draw_gbuffer(cam, size)
            r.draw_illustration(style, self.state.light, self.state.background, framebuffer=screen)
        self.moving = moving
        if self.state.overlay and not moving:
            self._update_overlay(cam, size, block=settle)
            screen.use()
            self.ctx.viewport = (0, 0, *size)
            self.lines.draw(size)
        elif self.lines.n:
            self.lines.release_buffers()
        shot = shot or getattr(self, "_pending_shot", None)
        if shot:
            self._pending_shot = None
            self._write_screen(shot, size)
        if self.gui is not None:
            screen.use()
            self.ctx.viewport = (0, 0, *size)
            self.gui.draw(cam, size)
        self.window.swap()
        t1 = time.perf_counter()
        dt = (t1 - self._last_t) if self._last_t is not None else (t1 - t0)
        self._last_t = t1
        self.frame_ms = (self.frame_ms + [dt * 1e3])[-600:]
        self.frame_moving = (self.frame_moving + [bool(moving)])[-600:]
        self.frame_index += 1

    def _motion_target(self, size):
        """An RGBA8 framebuffer of the motion resolution (kept while the size stays)."""
        if self._motion is None or self._motion[0].size != tuple(size):
            self._release_motion()
            tex = self.ctx.texture(tuple(size), 4)
            tex.filter = (0x2601, 0x2601)  # GL_LINEAR: stretched over the window
            tex.repeat_x = tex.repeat_y = False
            self._motion = (tex, self.ctx.framebuffer(color_attachments=[tex]))
        return self._motion[1]

    def _draw_upscaled(self, size) -> None:
        import moderngl

        from ..gl import load_program

        if self._upscale is None:
            prog = load_program(self.ctx, "fullscreen.vert", "upscale.frag")
            self._upscale = (prog, self.ctx.vertex_array(prog, []))
        prog, vao = self._upscale
        self.ctx.screen.use()
        self.ctx.viewport = (0, 0, *size)
        self.ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)
        self._motion[0].use(0)
        prog["u_frame"].value = 0
        prog["u_size"].value = (float(size[0]), float(size[1]))
        vao.render(moderngl.TRIANGLES, vertices=3)

    def _release_motion(self) -> None:
        if self._motion is not None:
            self._motion[1].release()
            self._motion[0].release()
            self._motion = None

    def _write_screen(self, path: str, size) -> None:
        from ..io import write_png

        W, H = size
        raw = self.ctx.screen.read(viewport=(0, 0, W, H), components=3, alignment=1)
        img = np.frombuffer(raw, np.uint8).reshape(H, W, 3)[::-1]
        write_png(path, np.ascontiguousarray(img))
        self.say(f"wrote {path} ({W}x{H})")

    def settle(self) -> None:
        """Wait for background work (tessellation, overlay) so the next frame is final."""
        self.tess.update(self.current_camera(), self.size, block=True)

    def run(self, frames: int | None = None, orbit_deg: float = 0.0, keys=(), screenshot: str | None = None,
            stats: str | None = None) -> int:
        """The main loop: interactive until the window closes, or `frames` scripted frames.

        Scripted: frame i shows the start view orbited by i * `orbit_deg` about the scene's up
        axis (the eye moves; in object mode the light goes with it); `keys` act at their frames;
        the last frame waits for background work and is written to `screenshot` (a path with
        "{frame}" in it, e.g. out_{frame:03d}.png, writes every frame).  Returns 0.
        """
        from ..platforms.window import Modifiers

        by_frame: dict = {}
        for kp in keys:
            by_frame.setdefault(kp.frame, []).append(kp)
        per_frame = screenshot is not None and "{frame" in screenshot
        i = 0
        self._last_t = None
        while not self.window.should_close:
            if frames is not None and i >= frames:
                break
            idle = not (self._dirty or self.tess.pending or self._overlay_future is not None or by_frame)
            if frames is None and idle:
                self._last_t = None  # an idle pause is not a slow frame
                self.window.poll(wait_s=0.5)
                if not self._dirty:
                    continue
            else:
                self.window.poll()
            if frames is not None and orbit_deg and i > 0:
                self.state.camera = turntable(self.state.camera, orbit_deg, 0.0, self.up)
            for kp in by_frame.pop(i, ()):
                self._on_key(kp.name, True, Modifiers(shift=kp.shift), scripted=True)
            if self.window.should_close:
                break
            last = frames is not None and i == frames - 1
            shot = None
            if screenshot and per_frame:
                shot = screenshot.format(frame=i)
            elif screenshot and last:
                shot = screenshot
            self.frame(shot=shot, settle=last or per_frame)
            self._dirty = max(self._dirty - 1, 0)
            i += 1
        if stats:
            from ..io import write_json

            tri = int(self.tess.entry.mesh.n_triangles) if self.tess.entry is not None else 0
            write_json(stats, {"size": list(self.size), "frames": len(self.frame_ms), "frame_ms": self.frame_ms,
                               "moving": self.frame_moving,
                               "triangles": tri, "tessellations": self.tess.count,
                               "renderer": self.ctx.info.get("GL_RENDERER", "")})
        return 0

    def close(self) -> None:
        self.tess.close()
        self._overlay_pool.shutdown(wait=False, cancel_futures=True)
        try:
            if self.gui is not None:
                self.gui.release()
            self.lines.release()
            self._release_motion()
            if self._upscale is not None:
                self._upscale[1].release()
                self._upscale[0].release()
            self.renderer.release()
        finally:
            self.window.destroy()


def run_viewer(scene: Scene, camera: Camera, args) -> int:
    """`gbuffer-npr view`: open the preview window and run it (see KEYS_HELP for the bindings).

    Parameters
    ----------
    scene : Scene
        Light, background and style (command-line overrides applied) are the starting state.
    camera : Camera
        The starting view.
    args : argparse.Namespace
        size, tol_px, frames, orbit, screenshot, keys, mode, view_file, stats, no_panel, overlay.

    Returns
    -------
    int
        0 when the window closed or the scripted frames ran.

    Raises
    ------
    GLError
        No display or no OpenGL 4.3 window (exit 3, one line saying how to get one).
    InputError
        Bad --keys, --frames or --orbit (exit 2).
    """
    frames = getattr(args, "frames", None)
    if frames is not None and frames < 1:
        raise InputError(f"--frames must be at least 1, got {frames}")
    orbit = float(getattr(args, "orbit", 0.0) or 0.0)
    if not np.isfinite(orbit):
        raise InputError(f"--orbit must be a finite number of degrees, got {orbit}")
    if int(getattr(args, "motion_scale", 1) or 1) < 1:
        raise InputError(f"--motion-scale must be at least 1, got {args.motion_scale}")
    keys = parse_keys(getattr(args, "keys", None))
    shot = getattr(args, "screenshot", None)
    if shot and "{frame" in shot:
        try:
            shot.format(frame=0)
        except (KeyError, IndexError, ValueError):
            raise InputError(f"--screenshot: bad pattern {shot!r} (use e.g. out_{{frame:03d}}.png)") from None
    scripted = frames is not None
    viewer = Viewer(scene, camera, size=tuple(args.size), mode=getattr(args, "mode", None),
                    tol_px=float(getattr(args, "tol_px", 0.5)),
                    view_file=getattr(args, "view_file", None) or DEFAULT_VIEW_FILE, screenshot=shot,
                    vsync=not scripted and not getattr(args, "no_vsync", False),
                    panel=not getattr(args, "no_panel", False), overlay=bool(getattr(args, "overlay", False)),
                    motion_scale=int(getattr(args, "motion_scale", 1) or 1))
    try:
        return viewer.run(frames, orbit, keys, shot, getattr(args, "stats", None))
    finally:
        viewer.close()
