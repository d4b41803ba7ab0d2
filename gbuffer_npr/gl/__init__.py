"""OpenGL platform layer: context creation and shader loading (the passes live elsewhere)."""
from .context import INSTALL_HINT, RawGL, create_context
from .programs import load_compute, load_program, shader_source

__all__ = ["create_context", "load_program", "load_compute", "shader_source", "RawGL", "INSTALL_HINT"]
