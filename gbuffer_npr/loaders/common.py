"""Shared loader pieces: building validated surfaces, skipping degenerate ones with a warning."""
from __future__ import annotations

import warnings

import numpy as np

from ..nurbs import NurbsSurface


class DegenerateSurfaceWarning(UserWarning):
    """A surface was skipped because it has no area (all control points coincide)."""


def make_surface(p, q, ku, kv, cp, w, where) -> NurbsSurface | None:
    """A validated NurbsSurface, or None (with a warning naming it) when it is a single point."""
    s = NurbsSurface(p, q, ku, kv, cp, w, where=where)
    P = s.control_points.reshape(-1, 3)
    extent = float(np.max(np.ptp(P, axis=0)))
    scale = float(np.max(np.abs(P)))
    if extent <= 1e-14 * max(scale, 1e-300) or extent == 0.0:
        warnings.warn(f"{where}: all control points coincide; surface skipped", DegenerateSurfaceWarning, stacklevel=2)
        return None
    return s


def bezier_surface(patch: np.ndarray, where: str) -> NurbsSurface:
    """A Bezier patch (control net (m+1, n+1, 3)) as a clamped NurbsSurface on [0, 1]^2."""
    m, n = patch.shape[0] - 1, patch.shape[1] - 1
    ku = np.r_[np.zeros(m + 1), np.ones(m + 1)]
    kv = np.r_[np.zeros(n + 1), np.ones(n + 1)]
    return make_surface(m, n, ku, kv, patch, None, where)
