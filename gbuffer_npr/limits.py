"""Resource limits checked up front: refuse work that would exceed the memory budget or a
hardware limit, with the estimate in the message, instead of hanging or being killed.

The budget is the one `tessellate` uses (`memory_budget()`: env GBUFFER_NPR_MEMORY_BUDGET in
bytes, default 4 GiB).  Estimates are deliberately simple products of counts and bytes per item.
"""
from __future__ import annotations

import numbers
import os

from .errors import InputError, ResourceError

#: GPU bytes per pixel of the G-buffer pass: R32F depth 4 + RGBA32F normal 16 + R32UI part 4
#: + R32UI surface 4 + RG32F uv 8 + 32-bit float depth attachment 4.
GBUFFER_GPU_BYTES_PER_PIXEL = 40
#: host bytes per pixel after read-back: the G-buffer arrays (depth 4, normal 12 plus the RGBA
#: read of 16, id 4, surface 4, uv 8) and edge detection / compositing temporaries (~32).
HOST_BYTES_PER_PIXEL = 80
BYTES_PER_PIXEL = GBUFFER_GPU_BYTES_PER_PIXEL + HOST_BYTES_PER_PIXEL
#: bytes per control point of a refined net: homogeneous Pw (32), points (24), weights (8), and
#: the insertion temporaries (three more copies of Pw, 96).
BYTES_PER_CONTROL_POINT = 160
#: host bytes per surface of the geometric lines of one view (Srf-Node nets and crossings,
#: boundary and trim samples, the exact visibility's candidates in their bounded batches), above
#: the fixed LINES_BASE_BYTES of the libraries and one tessellation: measured peaks were 0.40 GB
#: for the 32-patch teapot, 0.51 GB for a 213-face part and 1.12 GB for a 1,017-face part.
BYTES_PER_LINE_SURFACE = 1_000_000
LINES_BASE_BYTES = 400_000_000


def memory_budget() -> int:
    """Bytes a single tessellation, refinement or image may use (env GBUFFER_NPR_MEMORY_BUDGET;
    default 4 GiB)."""
    env = os.environ.get("GBUFFER_NPR_MEMORY_BUDGET")
    if env:
        try:
            return int(float(env))
        except ValueError:
            raise ResourceError(f"GBUFFER_NPR_MEMORY_BUDGET={env!r} is not a number of bytes") from None
    return 4 * 1024**3


def _gb(n: float) -> str:
    return f"{n / 1e9:.2f} GB"


def check_image_size(size, ctx=None, max_bytes: int | None = None) -> tuple[int, int]:
    """Refuse an image size that is not a pair of positive integers, exceeds the memory budget,
    or exceeds the GL maximum texture / renderbuffer / viewport size.

    Parameters
    ----------
    size : (W, H)
        Image size in pixels.
    ctx : moderngl.Context, optional
        When given, its GL_MAX_TEXTURE_SIZE, GL_MAX_RENDERBUFFER_SIZE and GL_MAX_VIEWPORT_DIMS
        bound each side.
    max_bytes : int, optional
        Budget in bytes (default `memory_budget()`).

    Returns
    -------
    (W, H) as ints.

    Raises
    ------
    InputError
        `size` is not two positive integers.
    ResourceError
        The estimated memory (W * H * BYTES_PER_PIXEL) is above the budget, or a side is above
        the GL maximum; the message names the estimate or the limit.

    Examples
    --------
    >>> check_image_size((640, 480))
    (640, 480)
    """
    try:
        W, H = size
    except (TypeError, ValueError):
        raise InputError(f"image size must be (width, height), got {size!r}") from None
    for name, v in (("width", W), ("height", H)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 1:
            raise InputError(f"image {name} must be a positive integer, got {v!r}")
    W, H = int(W), int(H)
    if ctx is not None:
        info = ctx.info
        limits = []
        for key in ("GL_MAX_TEXTURE_SIZE", "GL_MAX_RENDERBUFFER_SIZE"):
            if info.get(key):
                limits.append((int(info[key]), int(info[key]), key))
        vp = info.get("GL_MAX_VIEWPORT_DIMS")
        if vp:
            limits.append((int(vp[0]), int(vp[1]), "GL_MAX_VIEWPORT_DIMS"))
        for mw, mh, key in limits:
            if W > mw or H > mh:
                raise ResourceError(f"image size {W}x{H} is above this OpenGL driver's {key} "
                                    f"({mw}x{mh} at most): use a smaller --size")
    budget = memory_budget() if max_bytes is None else int(max_bytes)
    need = W * H * BYTES_PER_PIXEL
    if need > budget:
        raise ResourceError(f"image size {W}x{H} would need about {_gb(need)} ({BYTES_PER_PIXEL} bytes a pixel for "
                            f"the G-buffer and edges), above the memory budget of {_gb(budget)} "
                            "(use a smaller --size or raise GBUFFER_NPR_MEMORY_BUDGET)")
    return W, H


def check_control_net(n_u: int, n_v: int, where: str = "", max_bytes: int | None = None) -> None:
    """Refuse a refined control net of n_u x n_v points above the memory budget.

    Raises
    ------
    ResourceError
        With the estimate (n_u * n_v * BYTES_PER_CONTROL_POINT bytes) in the message.
    """
    budget = memory_budget() if max_bytes is None else int(max_bytes)
    need = int(n_u) * int(n_v) * BYTES_PER_CONTROL_POINT
    if need > budget:
        prefix = f"{where}: " if where else ""
        raise ResourceError(f"{prefix}refinement to a {n_u} x {n_v} control net would need about {_gb(need)}, "
                            f"above the memory budget of {_gb(budget)} (refine less or raise "
                            "GBUFFER_NPR_MEMORY_BUDGET)")


def check_lines_memory(n_surfaces: int, where: str = "", max_bytes: int | None = None) -> None:
    """Refuse the geometric lines of a scene of `n_surfaces` surfaces whose estimated memory
    (LINES_BASE_BYTES + n_surfaces * BYTES_PER_LINE_SURFACE) is above the budget, before any work.

    Raises
    ------
    ResourceError
        With the estimate and the budget in the message.

    Examples
    --------
    >>> check_lines_memory(1017)
    >>> check_lines_memory(1017, max_bytes=10**9)
    Traceback (most recent call last):
    ...
    gbuffer_npr.errors.ResourceError: the geometric lines of 1017 surfaces would need about 1.42 GB, above the memory budget of 1.00 GB (draw fewer parts, or raise GBUFFER_NPR_MEMORY_BUDGET)
    """
    budget = memory_budget() if max_bytes is None else int(max_bytes)
    need = LINES_BASE_BYTES + int(n_surfaces) * BYTES_PER_LINE_SURFACE
    if need > budget:
        prefix = f"{where}: " if where else ""
        raise ResourceError(f"{prefix}the geometric lines of {int(n_surfaces)} surfaces would need about {_gb(need)}, "
                            f"above the memory budget of {_gb(budget)} (draw fewer parts, or raise "
                            "GBUFFER_NPR_MEMORY_BUDGET)")
