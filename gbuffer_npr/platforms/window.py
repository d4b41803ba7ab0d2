"""A desktop window with an OpenGL 4.3 core context: moderngl-window's glfw backend.

Why glfw through moderngl-window: glfw is one small C library (the `glfw` wheel bundles it),
runs under a plain X server or Xvfb with no window manager, and lets the caller own the main
loop (`poll`, `swap`), which scripted runs (`view --frames N`) and tests need; moderngl-window
adds the imgui-bundle integration (`ModernglWindowRenderer`) and uniform key/mouse events.
pyglet would own the event loop and pulls in a larger toolkit for no gain here.

The window only delivers events and a `moderngl.Context` whose `screen` framebuffer is the
window; nothing in here knows about G-buffers or shading.
"""
from __future__ import annotations

import contextlib
import os
import sys
import warnings
from dataclasses import dataclass, field

from ..errors import GLError

WINDOW_HINT = ("run it on a desktop session, over `ssh -X`, or under a virtual X server: "
               "xvfb-run -a gbuffer-npr view ...")
XVFB_INSTALL = " (Debian/Ubuntu: apt-get install xvfb xauth)"


def window_hint() -> str:
    """How to get a window, saying whether xvfb-run is installed here."""
    import shutil

    return WINDOW_HINT + ("" if shutil.which("xvfb-run") else XVFB_INSTALL)
EXTRA_HINT = "pip install 'gbuffer-npr[view]' (moderngl-window==3.1.1, imgui-bundle==1.6.3, glfw)"

# glfw key codes of non-printable keys -> names (printable keys are their ASCII character)
_SPECIAL = {256: "escape", 257: "enter", 258: "tab", 259: "backspace", 261: "delete", 262: "right", 263: "left",
            264: "down", 265: "up", 266: "page_up", 267: "page_down", 268: "home", 269: "end",
            **{290 + i: f"f{i + 1}" for i in range(12)},
            320: "0", 321: "1", 322: "2", 323: "3", 324: "4", 325: "5", 326: "6", 327: "7", 328: "8", 329: "9",
            333: "-", 334: "="}
#: every key name `Window` reports (and `view --keys` accepts)
KEY_NAMES = frozenset(_SPECIAL.values()) | frozenset(chr(c) for c in range(33, 97) if not chr(c).isupper()) \
    | frozenset("abcdefghijklmnopqrstuvwxyz") | {"space"}


def key_name(code: int) -> str | None:
    """A glfw key code as a name: 'a', '1', '[', 'escape', 'f1', ... (None for unknown keys)."""
    if code == 32:
        return "space"
    if 32 < code < 97:
        return chr(code).lower()
    return _SPECIAL.get(code)


def check_display() -> None:
    """Raise GLError (one line, with how to get a window) when no display can be reached.

    On Linux/BSD a window needs an X server (DISPLAY) or a Wayland compositor (WAYLAND_DISPLAY).
    """
    if sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd")):
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise GLError(f"no display to open a window on (DISPLAY is not set); {window_hint()}")


@dataclass
class Modifiers:
    shift: bool = False
    ctrl: bool = False
    alt: bool = False


@dataclass
class Handlers:
    """Event callbacks the viewer installs (all optional)."""

    key: object = None  # key(name, pressed: bool, mods: Modifiers)
    char: object = None  # char(text)
    mouse_press: object = None  # mouse_press(x, y, button 1 left | 2 right | 3 middle, mods)
    mouse_release: object = None  # mouse_release(x, y, button, mods)
    mouse_move: object = None  # mouse_move(x, y, dx, dy, buttons: set)
    scroll: object = None  # scroll(dx, dy)
    resize: object = None  # resize(buffer_w, buffer_h)
    raw: list = field(default_factory=list)  # extra listeners of moderngl-window events (the imgui renderer)


class Window:
    """An OpenGL 4.3 core window (moderngl-window, glfw backend).

    Parameters
    ----------
    size : (W, H)
        Window size in screen coordinates.
    title : str
    vsync : bool
        Swap with the display's refresh (interactive use); False for benchmarks and scripts.
    visible : bool

    Attributes
    ----------
    ctx : moderngl.Context
        The window's context; `ctx.screen` is the window's framebuffer.

    Raises
    ------
    GLError
        No display, no glfw/moderngl-window, or no OpenGL 4.3 context: one line saying how to get one.
    """

    def __init__(self, size=(1024, 768), title: str = "gbuffer-npr", vsync: bool = True, visible: bool = True):
        check_display()
        try:
            with warnings.catch_warnings():  # moderngl-window 3.1.1 imports PyGLM the deprecated way
                warnings.simplefilter("ignore", PendingDeprecationWarning)
                import glfw
                import moderngl_window  # noqa: F401
                from moderngl_window.context.glfw.window import Window as GlfwWindow
        except ImportError as e:
            raise GLError(f"the preview window needs moderngl-window and glfw ({e}); {EXTRA_HINT}") from None
        glfw.ERROR_REPORTING = "ignore"  # failures are reported below as GLError, not as warnings
        self._glfw = glfw
        if not glfw.init():
            err = glfw.get_error()[1] or b""
            display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
            raise GLError(f"cannot open a window on display {display!r} ({err.decode(errors='replace')}); "
                          f"{window_hint()}")
        try:
            self.wnd = GlfwWindow(title=title, gl_version=(4, 3), size=tuple(int(x) for x in size), resizable=True,
                                  visible=visible, vsync=vsync, samples=0)
        except Exception as e:  # noqa: BLE001 - moderngl-window raises ValueError / plain Exception (driver text)
            err = glfw.get_error()[1] or b""
            glfw.terminate()
            msg = " ".join(f"{e} {err.decode(errors='replace')}".split())
            raise GLError(f"could not create an OpenGL 4.3 window: {msg}; a driver with OpenGL 4.3 "
                          f"(Mesa 20+: apt-get install libgl1-mesa-dri) and {window_hint()}") from None
        self.wnd.exit_key = None  # the viewer decides what Escape does
        self.wnd.fullscreen_key = None
        self.ctx = self.wnd.ctx
        self.handlers = Handlers()
        self.mods = Modifiers()
        self.buttons: set = set()
        self._last_mouse = None
        w = self.wnd
        w.key_event_func = self._on_key
        w.unicode_char_entered_func = self._on_char
        w.mouse_press_event_func = self._on_press
        w.mouse_release_event_func = self._on_release
        w.mouse_position_event_func = self._on_move
        w.mouse_drag_event_func = self._on_move
        w.mouse_scroll_event_func = self._on_scroll
        w.resize_func = self._on_resize

    # ------------------------------------------------------------------ state
    @property
    def buffer_size(self) -> tuple:
        """Framebuffer size in pixels (what the passes render at)."""
        return tuple(int(x) for x in self.wnd.buffer_size)

    @property
    def size(self) -> tuple:
        """Window size in screen coordinates (mouse positions use these)."""
        return tuple(int(x) for x in self.wnd.size)

    @property
    def pixel_ratio(self) -> float:
        return float(self.wnd.pixel_ratio)

    @property
    def should_close(self) -> bool:
        return bool(self.wnd.is_closing)

    def close(self) -> None:
        """Ask the loop to end (what the window's close button does)."""
        self.wnd.is_closing = True

    # ------------------------------------------------------------------ loop
    def poll(self, wait_s: float = 0.0) -> None:
        """Deliver pending events; with `wait_s` > 0 sleep until an event or the timeout."""
        if wait_s > 0:
            self._glfw.wait_events_timeout(wait_s)
        else:
            self._glfw.poll_events()

    def swap(self) -> None:
        """Show the frame drawn into `ctx.screen` (and deliver pending events)."""
        self.wnd.swap_buffers()

    def destroy(self) -> None:
        with contextlib.suppress(Exception):  # terminating twice or after a failed start is harmless
            self.wnd.destroy()

    # ------------------------------------------------------------------ events
    def _mods(self, m) -> Modifiers:
        self.mods = Modifiers(bool(m.shift), bool(m.ctrl), bool(m.alt))
        return self.mods

    def _raw(self, name, *a):
        for r in self.handlers.raw:
            fn = getattr(r, name, None)
            if fn is not None:
                fn(*a)

    def _on_key(self, key, action, modifiers):
        self._raw("key_event", key, action, modifiers)
        name = key_name(int(key))
        keys = self.wnd.keys
        if name is not None and action in (keys.ACTION_PRESS, keys.ACTION_RELEASE) and self.handlers.key:
            self.handlers.key(name, action == keys.ACTION_PRESS, self._mods(modifiers))
        elif name is not None and action == getattr(keys, "ACTION_REPEAT", -1) and self.handlers.key:
            self.handlers.key(name, True, self._mods(modifiers))

    def _on_char(self, ch):
        self._raw("unicode_char_entered", ch)
        if self.handlers.char:
            self.handlers.char(ch)

    def _on_press(self, x, y, button):
        self._raw("mouse_press_event", x, y, button)
        self.buttons.add(int(button))
        self._last_mouse = (x, y)
        if self.handlers.mouse_press:
            self.handlers.mouse_press(x, y, int(button), self._mods(self.wnd.modifiers))

    def _on_release(self, x, y, button):
        self._raw("mouse_release_event", x, y, button)
        self.buttons.discard(int(button))
        if self.handlers.mouse_release:
            self.handlers.mouse_release(x, y, int(button), self._mods(self.wnd.modifiers))

    def _on_move(self, x, y, dx, dy):
        self._raw("mouse_drag_event" if self.buttons else "mouse_position_event", x, y, dx, dy)
        if self.handlers.mouse_move:
            self.handlers.mouse_move(x, y, dx, dy, set(self.buttons))

    def _on_scroll(self, dx, dy):
        self._raw("mouse_scroll_event", dx, dy)
        if self.handlers.scroll:
            self.handlers.scroll(dx, dy)

    def _on_resize(self, w, h):
        self._raw("resize", w, h)
        if self.handlers.resize:
            self.handlers.resize(*self.buffer_size)
