"""Visibility of geometric line points against a G-buffer (a depth test made safe at silhouettes).

A point p (view depth z_p, pixel (c, r)) is tested against the surface the G-buffer sees at the
centre of the pixel that contains it: the seen point X_q (reconstructed from the stored linear
depth and the pixel's ray) and its normal n_q.  p is visible when

* the pixel is background, or sees something at or behind p (depth_q >= z_p - k delta), or
* p lies on the tangent plane of the seen surface: |n_q . (p - X_q)| <= k delta,

where delta is the size of a pixel at depth z_p (so the test is scale-free) and k = 1.5 + the
G-buffer's tessellation tolerance in pixels.  The second clause is what makes the test work at
the silhouette itself, where the surface is tangent to the eye ray: a pixel centre within
0.71 px of a rim point sees the same surface at a depth that differs from z_p by ~sqrt(2 rho
delta) (far more than any depth tolerance), but its tangent plane passes within ~0.71 delta of p,
whatever the curvature radius rho.  Using only the containing pixel keeps the ends of occluded
runs within half a pixel of the occluder's contour.  Points outside the image or behind the eye
are not seen (False).
"""
from __future__ import annotations

import numpy as np


def visible_points(xyz: np.ndarray, gbuffer, camera=None, tess_tol_px: float = 0.5, k: float | None = None) -> np.ndarray:
    """Per-point visibility of world points against a G-buffer.

    Parameters
    ----------
    xyz : (n, 3) float64 world points
    gbuffer : GBuffer
        depth (H, W) view depth -z at pixel centres (+inf background), normal (H, W, 3) view space.
    camera : Camera, optional
        Defaults to the G-buffer's camera.
    tess_tol_px : float
        Tessellation tolerance the G-buffer was rendered with (pixels).
    k : float, optional
        Tolerance in pixel sizes (default 1.5 + tess_tol_px).

    Returns
    -------
    (n,) bool
    """
    cam = camera or gbuffer.camera
    W, H = gbuffer.size
    kk = 1.5 + tess_tol_px if k is None else k
    xyz = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
    pv = cam.to_view(xyz)
    zp = -pv[:, 2]
    pix = cam.project_view(pv, (W, H))
    with np.errstate(invalid="ignore"):
        c = np.floor(pix[:, 0])
        r = np.floor(pix[:, 1])
        inside = (zp > 0) & (c >= 0) & (c < W) & (r >= 0) & (r < H) & np.isfinite(c) & np.isfinite(r)
    out = np.zeros(len(xyz), bool)
    if not np.any(inside):
        return out
    ci, ri = c[inside].astype(np.int64), r[inside].astype(np.int64)
    dq = gbuffer.depth[ri, ci].astype(np.float64)
    nq = gbuffer.normal[ri, ci].astype(np.float64)
    z = zp[inside]
    delta = cam.pixel_size_at(z, H)
    bg = ~np.isfinite(dq)
    # the point seen at the pixel centre, in view space
    f = cam.focal_px(H)
    xc, yc = (ci + 0.5 - W / 2) / f, (H / 2 - (ri + 0.5)) / f
    dqf = np.where(bg, 0.0, dq)
    if cam.is_ortho:
        Xq = np.stack([xc, yc, -dqf], -1)
    else:
        Xq = np.stack([xc * dqf, yc * dqf, -dqf], -1)
    plane = np.abs(np.einsum("ij,ij->i", nq, pv[inside] - Xq))
    vis = bg | (dq >= z - kk * delta) | (plane <= kk * delta)
    out[inside] = vis
    return out
