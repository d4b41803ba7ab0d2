"""The project's own exceptions: one for bad input, one for OpenGL trouble."""
from __future__ import annotations


class NprError(Exception):
    """Base class of every error gbuffer_npr raises on purpose."""


class InputError(NprError, ValueError):
    """Bad input: a scene file, a surface definition or an option.

    The message names where (file, part, surface) and what is wrong; the CLI prints it on
    one line and exits with status 2.
    """


class GLError(NprError, RuntimeError):
    """No usable OpenGL: the message says what failed and what to install (exit 3)."""


class ResourceError(InputError):
    """A request that would exceed a memory budget or a hardware limit (exit 2)."""


def where(file: str | None = None, part: str | int | None = None, surface: int | None = None) -> str:
    """Build the 'file, part, surface' prefix of an error message."""
    bits = []
    if file:
        bits.append(str(file))
    if part is not None:
        bits.append(f"part {part}")
    if surface is not None:
        bits.append(f"surface {surface}")
    return ", ".join(bits)
