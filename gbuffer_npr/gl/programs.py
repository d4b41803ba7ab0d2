"""GLSL programs loaded by name from the `gbuffer_npr.shaders` package (the top-level shaders/
folder), with `#include "file.glsl"` and `#define`s injected after the `#version` line."""
from __future__ import annotations

import re
from importlib.resources import files

from ..errors import GLError

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.MULTILINE)


def shader_source(name: str, defines: dict | None = None, _depth: int = 0) -> str:
    """The text of shaders/<name> with includes expanded and `defines` added after #version."""
    try:
        text = files("gbuffer_npr.shaders").joinpath(name).read_text()
    except (FileNotFoundError, OSError):
        raise GLError(f"shader {name!r} is missing from gbuffer_npr.shaders (a broken install?)") from None
    if _depth > 8:
        raise GLError(f"shader {name!r}: #include nested too deeply")
    text = _INCLUDE.sub(lambda m: shader_source(m.group(1), None, _depth + 1), text)
    if defines and _depth == 0:
        lines = text.split("\n", 1)
        if not lines[0].startswith("#version"):
            raise GLError(f"shader {name!r} must start with #version")
        block = "".join(f"#define {k} {v}\n" for k, v in defines.items())
        text = lines[0] + "\n" + block + (lines[1] if len(lines) > 1 else "")
    return text


def load_program(ctx, vertex: str, fragment: str, defines: dict | None = None):
    """Compile and link shaders/<vertex> and shaders/<fragment> into a moderngl.Program.

    Raises
    ------
    GLError
        On a compile or link failure, with the driver's log.
    """
    vs = shader_source(vertex, defines)
    fs = shader_source(fragment, defines)
    try:
        return ctx.program(vertex_shader=vs, fragment_shader=fs)
    except Exception as e:
        raise GLError(f"compiling {vertex} + {fragment} failed: {' '.join(str(e).split())}") from None


def load_compute(ctx, name: str, defines: dict | None = None):
    """Compile shaders/<name> as a compute shader (GLError with the driver log on failure)."""
    try:
        return ctx.compute_shader(shader_source(name, defines))
    except Exception as e:
        raise GLError(f"compiling {name} failed: {' '.join(str(e).split())}") from None


class ProgramCache:
    """Programs compiled once per owner, keyed by shaders and defines; `release()` frees them."""

    def __init__(self, ctx):
        self.ctx = ctx
        self._programs: dict = {}

    def get(self, vertex: str, fragment: str, defines: dict | None = None):
        """The program of shaders/<vertex> + shaders/<fragment> with these defines."""
        key = (vertex, fragment, tuple(sorted((defines or {}).items())))
        prog = self._programs.get(key)
        if prog is None:
            prog = self._programs[key] = load_program(self.ctx, vertex, fragment, defines)
        return prog

    def compute(self, name: str, defines: dict | None = None):
        """The compute shader shaders/<name> with these defines."""
        key = (name, None, tuple(sorted((defines or {}).items())))
        prog = self._programs.get(key)
        if prog is None:
            prog = self._programs[key] = load_compute(self.ctx, name, defines)
        return prog

    def __len__(self) -> int:
        return len(self._programs)

    def release(self) -> None:
        for prog in self._programs.values():
            prog.release()
        self._programs = {}


def set_uniforms(prog, values: dict) -> None:
    """Set the uniforms `prog` declares among `values` (the others were compiled out)."""
    for name, val in values.items():
        u = prog.get(name, None)
        if u is not None:
            u.value = val
