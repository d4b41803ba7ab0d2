"""OpenGL platform layer: context creation and shader loading (the passes live elsewhere)."""
from .context import INSTALL_HINT, RawGL, create_context
from .programs import load_compute, load_program, shader_source

__all__ = ["INSTALL_HINT", "RawGL", "create_context", "load_compute", "load_program", "shader_source"]
