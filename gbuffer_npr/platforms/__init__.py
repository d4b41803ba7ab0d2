"""Where frames go: the window layer of the preview (`window.py`).  The offscreen platform is
`gbuffer_npr.gl.create_context` (EGL).  The passes in `gbuffer_npr.render` take a moderngl
context and a framebuffer and never know which of the two they draw into."""
from .window import KEY_NAMES, Window, check_display

__all__ = ["KEY_NAMES", "Window", "check_display"]
