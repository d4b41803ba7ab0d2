"""The OpenGL platform layer: an EGL (headless) context, and the few GL 4.5 entry points
moderngl does not wrap (glClipControl, a 32-bit float depth texture), reached through ctypes.

The passes (G-buffer, edges, composite) take a `moderngl.Context` and never care whether it
is this standalone EGL context or a window's.
"""
from __future__ import annotations

import ctypes
import ctypes.util
from dataclasses import dataclass

from ..errors import GLError

INSTALL_HINT = "install Mesa's EGL and drivers (Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri)"

# GL enums (glcorearb.h)
GL_TEXTURE_2D = 0x0DE1
GL_DEPTH_COMPONENT = 0x1902
GL_FLOAT = 0x1406
GL_DEPTH_COMPONENT32F = 0x8CAC
GL_TEXTURE_DEPTH_SIZE = 0x884A
GL_TEXTURE_DEPTH_TYPE = 0x8C16
GL_LOWER_LEFT = 0x8CA1
GL_NEGATIVE_ONE_TO_ONE = 0x935E
GL_ZERO_TO_ONE = 0x935F
GL_TEXTURE_BINDING_2D = 0x8069


def create_context(backend: str = "egl", standalone: bool = True, require: int = 430):
    """Create a moderngl context: headless EGL by default (Mesa llvmpipe or a GPU driver).

    Parameters
    ----------
    backend : str
        moderngl/glcontext backend for a standalone context ('egl' by default; None lets
        glcontext choose, e.g. 'x11' with a display).
    standalone : bool
        False attaches to the context current in this thread (a window's).
    require : int
        Minimum OpenGL version (430 for the shaders used here).

    Returns
    -------
    moderngl.Context

    Raises
    ------
    GLError
        No libEGL, no driver, or a context below `require`: one line saying what failed and what
        to install.
    """
    try:
        import moderngl
    except ImportError as e:  # pragma: no cover - moderngl is a hard dependency
        raise GLError(f"moderngl is not importable ({e}); pip install moderngl") from None
    if standalone and backend == "egl" and ctypes.util.find_library("EGL") is None:
        raise GLError(f"no libEGL found: {INSTALL_HINT}")
    chatter = _StderrCapture()  # the driver's own "libEGL warning" lines go into our message
    try:
        with chatter:
            if standalone:
                kw = {"backend": backend} if backend else {}
                ctx = moderngl.create_context(standalone=True, require=require, **kw)
            else:
                ctx = moderngl.create_context(require=require)
    except Exception as e:  # moderngl raises plain Exception with a driver message
        msg = " ".join(str(e).split()) or type(e).__name__
        extra = " ".join(chatter.text.split())
        extra = f" [driver: {extra[:300]}]" if extra else ""
        raise GLError(f"could not create an OpenGL {require // 100}.{require % 100 // 10} context "
                      f"({backend or 'current'}): {msg}{extra}; {INSTALL_HINT}") from None
    return ctx


class _StderrCapture:
    """Redirect file descriptor 2 (where libEGL/Mesa print) to a temporary file for a moment."""

    def __init__(self):
        self.text = ""

    def __enter__(self):
        import os
        import sys
        import tempfile

        try:
            sys.stderr.flush()
            self._tmp = tempfile.TemporaryFile()
            self._saved = os.dup(2)
            os.dup2(self._tmp.fileno(), 2)
        except (OSError, ValueError):
            self._saved = None
        return self

    def __exit__(self, *exc):
        import os

        if self._saved is None:
            return False
        os.dup2(self._saved, 2)
        os.close(self._saved)
        self._tmp.seek(0)
        self.text = self._tmp.read().decode(errors="replace")
        self._tmp.close()
        return False


@dataclass
class RawGL:
    """GL entry points moderngl does not expose, resolved through the platform's GetProcAddress."""

    clip_control: object
    bind_texture: object
    tex_image_2d: object
    get_tex_level_parameteriv: object
    get_integerv: object

    @classmethod
    def load(cls) -> RawGL:
        get = _proc_address_getter()

        def fn(name, restype, *argtypes):
            addr = get(name.encode())
            if not addr:
                raise GLError(f"the OpenGL driver has no {name} (OpenGL 4.5 or ARB_clip_control needed); "
                              f"{INSTALL_HINT}")
            return ctypes.CFUNCTYPE(restype, *argtypes)(addr)

        u, i, p = ctypes.c_uint, ctypes.c_int, ctypes.c_void_p
        return cls(
            clip_control=fn("glClipControl", None, u, u),
            bind_texture=fn("glBindTexture", None, u, u),
            tex_image_2d=fn("glTexImage2D", None, u, i, i, i, i, i, u, u, p),
            get_tex_level_parameteriv=fn("glGetTexLevelParameteriv", None, u, i, u, ctypes.POINTER(i)),
            get_integerv=fn("glGetIntegerv", None, u, ctypes.POINTER(i)),
        )

    def reversed_z(self, on: bool) -> None:
        """glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE) for reversed-Z, or back to GL's default."""
        self.clip_control(GL_LOWER_LEFT, GL_ZERO_TO_ONE if on else GL_NEGATIVE_ONE_TO_ONE)

    def depth32f_texture(self, ctx, size):
        """A moderngl depth texture whose storage is re-specified as GL_DEPTH_COMPONENT32F.

        moderngl only makes 24-bit depth textures; 24 bits cannot keep two surfaces 1e-4 apart
        at distance 1000 apart, a 32-bit float reversed-Z buffer can (Reed 2015, "Depth
        precision visualized").  The result is checked with glGetTexLevelParameteriv.
        """
        tex = ctx.depth_texture(tuple(size))
        old = ctypes.c_int(0)
        self.get_integerv(GL_TEXTURE_BINDING_2D, ctypes.byref(old))
        self.bind_texture(GL_TEXTURE_2D, tex.glo)
        self.tex_image_2d(GL_TEXTURE_2D, 0, GL_DEPTH_COMPONENT32F, int(size[0]), int(size[1]), 0,
                          GL_DEPTH_COMPONENT, GL_FLOAT, None)
        bits, typ = ctypes.c_int(0), ctypes.c_int(0)
        self.get_tex_level_parameteriv(GL_TEXTURE_2D, 0, GL_TEXTURE_DEPTH_SIZE, ctypes.byref(bits))
        self.get_tex_level_parameteriv(GL_TEXTURE_2D, 0, GL_TEXTURE_DEPTH_TYPE, ctypes.byref(typ))
        self.bind_texture(GL_TEXTURE_2D, old.value)
        if bits.value != 32 or typ.value != GL_FLOAT:
            tex.release()
            raise GLError(f"the driver gave a {bits.value}-bit depth texture instead of 32-bit float; "
                          f"{INSTALL_HINT}")
        return tex


def _proc_address_getter():
    """eglGetProcAddress when an EGL context is current, else glXGetProcAddressARB."""
    for lib, getter, current in (("EGL", "eglGetProcAddress", "eglGetCurrentContext"),
                                 ("GL", "glXGetProcAddressARB", "glXGetCurrentContext")):
        path = ctypes.util.find_library(lib)
        if not path:
            continue
        try:
            so = ctypes.CDLL(path)
            cur = getattr(so, current)
            cur.restype = ctypes.c_void_p
            if not cur():
                continue
            g = getattr(so, getter)
        except (OSError, AttributeError):
            continue
        g.restype = ctypes.c_void_p
        g.argtypes = [ctypes.c_char_p]
        return g
    raise GLError(f"no current EGL or GLX context to load OpenGL functions from; {INSTALL_HINT}")
