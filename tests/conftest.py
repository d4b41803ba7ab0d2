"""Shared fixtures: one real EGL OpenGL context for the whole test session."""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def gl_ctx():
    """One standalone EGL context (Mesa llvmpipe here) shared by every test.

    Without EGL this fails, naming what to install: a renderer's tests must not skip silently.
    """
    from gbuffer_npr.errors import GLError
    from gbuffer_npr.gl import create_context

    try:
        ctx = create_context()
    except GLError as e:
        pytest.fail(f"no usable OpenGL/EGL context ({e}); install libegl1 libgl1-mesa-dri", pytrace=False)
    yield ctx
    ctx.release()
