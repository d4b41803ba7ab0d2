"""The window's imgui panel: frame time, motion mode, line, shading and file controls.

Drawn with imgui-bundle 1.6.3 through moderngl-window 3.1.1's integration (the `view` extra);
its controls change the same `ViewState` as the keys, through the same `Viewer` methods where the
keys use one.
"""
from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from ..camera import Camera
from ..errors import GLError
from ..scene import LINE_WIDTH_ROWS
from .input import LINE_KINDS, LINE_WEIGHTS, SHADING_LABELS, SHADINGS

if TYPE_CHECKING:
    from .app import Viewer


class _Panel:
    """The imgui panel (imgui-bundle 1.6.3 through moderngl-window 3.1.1's integration)."""

    def __init__(self, viewer: Viewer):
        self.v = viewer
        self.renderer = None
        try:
            from imgui_bundle import imgui
            from moderngl_window.integrations.imgui_bundle import ModernglWindowRenderer
        except ImportError as e:
            raise GLError(f"the panel needs imgui-bundle==1.6.3 ({e}); pip install 'gbuffer-npr[view]'") from None
        self.imgui = imgui
        self.ctx = imgui.create_context()
        imgui.get_io().set_ini_filename("")  # no imgui.ini dropped in the working folder
        self.renderer = ModernglWindowRenderer(viewer.window.wnd)
        self._t = time.perf_counter()

    def wants(self, what: str) -> bool:
        io = self.imgui.get_io()
        return bool(io.want_capture_mouse if what == "mouse" else io.want_capture_keyboard)

    def draw(self, cam: Camera, size) -> None:
        imgui, v, st = self.imgui, self.v, self.v.state
        io = imgui.get_io()
        now = time.perf_counter()
        io.delta_time = max(now - self._t, 1e-4)
        self._t = now
        io.display_size = v.window.size
        imgui.new_frame()
        ms = float(np.median(v.frame_ms[-30:])) if v.frame_ms else 0.0
        mesh = v.tess.entry.mesh if v.tess.entry is not None else None
        imgui.set_next_window_pos((8, 8))
        imgui.set_next_window_bg_alpha(0.6)
        flags = (imgui.WindowFlags_.no_decoration | imgui.WindowFlags_.always_auto_resize
                 | imgui.WindowFlags_.no_inputs | imgui.WindowFlags_.no_focus_on_appearing)
        imgui.begin("##frametime", None, flags)
        imgui.text(f"{ms:5.1f} ms/frame ({1e3 / ms if ms else 0:4.0f} fps)  {size[0]}x{size[1]}  "
                   f"{mesh.n_triangles if mesh is not None else 0} triangles"
                   + (f"  (moving: 1/{v.motion_scale} resolution)" if v.moving else "")
                   + ("  (tessellating...)" if v.tess.pending else ""))
        imgui.text("move object (light fixed to the eye)" if st.mode == "object"
                   else "move viewpoint (light fixed in the scene)")
        imgui.end()
        if st.panel:
            self._panel(cam, size)
        imgui.render()
        self.renderer.render(imgui.get_draw_data())

    def _panel(self, cam, size) -> None:
        imgui, v, st = self.imgui, self.v, self.v.state
        sty = st.style
        imgui.set_next_window_pos((size[0] / v.window.pixel_ratio - 300, 8), imgui.Cond_.first_use_ever)
        imgui.set_next_window_size((292, 0), imgui.Cond_.first_use_ever)
        imgui.begin("gbuffer-npr (p: hide)")
        imgui.separator_text("motion")
        if imgui.radio_button("move object", st.mode == "object"):
            v.set_mode("object")
        imgui.same_line()
        if imgui.radio_button("move viewpoint", st.mode == "viewpoint"):
            v.set_mode("viewpoint")
        imgui.text("light: middle or ctrl+left drag")
        imgui.separator_text("lines")
        for k in LINE_KINDS:
            ch, on = imgui.checkbox(k, k in sty.lines)
            if ch:
                v.set_style(lines=tuple(x for x in LINE_KINDS if (x in sty.lines or x == k) and (x != k or on)))
            imgui.same_line()
        imgui.new_line()
        ch, i = imgui.combo("weights", LINE_WEIGHTS.index(sty.line_weights), list(LINE_WEIGHTS))
        if ch:
            v.set_style(line_weights=LINE_WEIGHTS[i])
        ch, w = imgui.slider_float("width px@1024", float(sty.line_width * LINE_WIDTH_ROWS), 0.5, 8.0, "%.1f")
        if ch:
            v.set_style(line_width=w / LINE_WIDTH_ROWS)
        ch, a = imgui.slider_float("crease angle deg", float(sty.crease_angle), 5.0, 175.0, "%.0f")
        if ch:
            v.set_style(crease_angle=a)
        ch, wi = imgui.checkbox("white interior lines", sty.white_interior)
        if ch:
            v.set_style(white_interior=wi)
        imgui.separator_text("shading")
        ch, i = imgui.combo("style", SHADINGS.index(st.shading), list(SHADING_LABELS))
        if ch:
            st.shading = SHADINGS[i]
        ch, hl = imgui.checkbox("highlights", sty.highlights)
        if ch:
            v.set_style(highlights=hl)
        for label, f in (("b (blue)", "gooch_b"), ("y (yellow)", "gooch_y"), ("alpha", "gooch_alpha"),
                         ("beta", "gooch_beta")):
            ch, x = imgui.slider_float(label, float(getattr(sty, f)), 0.0, 1.0, "%.2f")
            if ch:
                v.set_style(**{f: x})
        ch, bg = imgui.color_edit3("background", list(st.background))
        if ch:
            st.background = tuple(float(np.clip(c, 0, 1)) for c in bg)
        imgui.separator_text("check")
        ch, ov = imgui.checkbox("Srf-Node lines (red sil., green bound., blue crease)", st.overlay)
        if ch:
            st.overlay = ov
        imgui.separator_text("files")
        if imgui.button("screenshot (s)"):
            v.screenshot()
        imgui.same_line()
        if imgui.button("save view (v)"):
            v.save_view()
        imgui.same_line()
        if imgui.button("load (r)"):
            v.load_view()
        now = time.monotonic()
        for t, msg in v.messages:
            if now - t < 8:
                imgui.text_wrapped(msg)
        imgui.end()

    def release(self) -> None:
        if self.renderer is not None:
            self.renderer.shutdown()
        self.imgui.destroy_context(self.ctx)
