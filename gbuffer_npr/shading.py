"""Tone models of Gooch 1998 (ch. 4.2, 5.2) as plain numpy: the reference the composite shader
(shaders/composite.frag) is tested against, and the per-view data it needs (metal bands).

All functions take n . l (the cosine between the unit normal and the direction toward the light)
and colours k_d in [0, 1]^3, and return linear RGB.
"""
from __future__ import annotations

import numpy as np

N_BANDS = 20  # Gooch 1998 sec. 4.2.3: 20 stripes
KA = 0.1  # ambient of the diffuse and Phong baselines (figs. 4.13, 4.15)
SHADING_MODES = {"gooch": 0, "two-light": 1, "phong": 2, "diffuse": 3, "none": 4}


def gooch_colors(kd, b=0.4, y=0.4, alpha=0.2, beta=0.6):
    """k_cool = (0, 0, b) + alpha k_d and k_warm = (y, y, 0) + beta k_d (Gooch 1998 eq. 4.2)."""
    kd = np.asarray(kd, dtype=np.float64)
    k_cool = np.array([0.0, 0.0, b]) + alpha * kd
    k_warm = np.array([y, y, 0.0]) + beta * kd
    return k_cool, k_warm


def gooch_tone(ndotl, kd, b=0.4, y=0.4, alpha=0.2, beta=0.6) -> np.ndarray:
    """Gooch tone: t = (1 + l.n)/2, I = t k_warm + (1 - t) k_cool (the warm side faces the light).

    Parameters
    ----------
    ndotl : array_like
        n . l per sample, in [-1, 1].
    kd : array_like (3,) or (..., 3)
        Object colour.

    Returns
    -------
    ndarray (..., 3)

    References
    ----------
    A. Gooch, B. Gooch, P. Shirley, E. Cohen, "A non-photorealistic lighting model for automatic
    technical illustration", SIGGRAPH 1998 (the weights there, as in the thesis, are printed
    swapped; here the warm colour faces the light).
    """
    k_cool, k_warm = gooch_colors(kd, b, y, alpha, beta)
    t = (1.0 + np.asarray(ndotl, dtype=np.float64))[..., None] / 2.0
    return t * k_warm + (1.0 - t) * k_cool


def two_light_tone(ndotl, kd, b=0.4, y=0.4, alpha=0.2, beta=0.6) -> np.ndarray:
    """Gooch 1998 ch. 5.2: OpenGL fixed-function lighting with two lights l and -l of colours
    (k_warm - k_cool)/2 and (k_cool - k_warm)/2, ambient (k_cool + k_warm)/2, white object, no
    highlight.  Equal to `gooch_tone` for the diffuse term (negative light colours allowed)."""
    k_cool, k_warm = gooch_colors(kd, b, y, alpha, beta)
    x = np.asarray(ndotl, dtype=np.float64)[..., None]
    ambient = (k_cool + k_warm) / 2
    l1, l2 = (k_warm - k_cool) / 2, (k_cool - k_warm) / 2
    return ambient + l1 * np.maximum(x, 0.0) + l2 * np.maximum(-x, 0.0)


def diffuse_tone(ndotl, kd, ka=KA) -> np.ndarray:
    """Baseline: I = k_d k_a + k_d max(0, l . n) (Gooch 1998 fig. 4.13)."""
    kd = np.asarray(kd, dtype=np.float64)
    return kd * ka + kd * np.maximum(np.asarray(ndotl, dtype=np.float64), 0.0)[..., None]


def phong_specular(ndotl, ndotv, ldotv, shininess) -> np.ndarray:
    """Phong (1975) specular (r . v)^s with r = 2 (n . l) n - l, so r . v = 2 (n.l)(n.v) - l.v."""
    rv = 2.0 * np.asarray(ndotl) * np.asarray(ndotv) - np.asarray(ldotv)
    return np.where(np.asarray(ndotl) > 0, np.maximum(rv, 0.0) ** shininess, 0.0)


def metal_bands(seed: int = 7, n: int = N_BANDS) -> np.ndarray:
    """n stripe intensities, uniform random in [0, 0.5] (Gooch 1998 sec. 4.2.3), reproducible."""
    return np.random.default_rng(int(seed)).uniform(0.0, 0.5, n).astype(np.float32)


def metal_axes(mesh) -> dict:
    """Per surface (1-based number): the parametric axis (0 = u, 1 = v) of greater curvature and
    that parameter's range.  Curvature is the total turning of the normal along each grid direction
    (summed angles between consecutive normals, averaged across the other direction)."""
    out = {}
    for g in mesh.grids:
        nu, nv = len(g.us), len(g.vs)
        N = mesh.normals[g.offset:g.offset + nu * nv].reshape(nu, nv, 3)
        turn_u = np.arccos(np.clip((N[1:] * N[:-1]).sum(-1), -1, 1)).sum(0).mean() if nu > 1 else 0.0
        turn_v = np.arccos(np.clip((N[:, 1:] * N[:, :-1]).sum(-1), -1, 1)).sum(1).mean() if nv > 1 else 0.0
        axis = 0 if turn_u >= turn_v else 1
        lo, hi = (g.us[0], g.us[-1]) if axis == 0 else (g.vs[0], g.vs[-1])
        out[g.surface] = (axis, float(lo), float(hi))
    return out


def metal_white_bands(mesh, axes: dict, camera, light_view, n: int = N_BANDS) -> np.ndarray:
    """Per surface (index = surface number), the stripe closest to the light direction: the band
    whose mean normal (turned toward the eye) has the largest n . l.  Vectorised over vertices."""
    n_surf = int(mesh.surface.max()) if len(mesh.surface) else 0
    white = np.zeros(n_surf + 1, np.int32)
    if not axes:
        return white
    surf = mesh.surface.astype(np.int64)
    ax = np.zeros(n_surf + 1, np.int64)
    lo = np.zeros(n_surf + 1)
    hi = np.ones(n_surf + 1)
    for s, (a, l, h) in axes.items():
        ax[s], lo[s], hi[s] = a, l, h
    t = mesh.uv[np.arange(len(surf)), ax[surf]]
    span = np.where(hi[surf] > lo[surf], hi[surf] - lo[surf], 1.0)
    band = np.clip(((t - lo[surf]) / span * n).astype(np.int64), 0, n - 1)
    R = camera.rotation
    nv = mesh.normals @ R.T
    pv = (mesh.positions - np.asarray(camera.eye)) @ R.T
    toward = -pv if not camera.is_ortho else np.broadcast_to([0.0, 0.0, 1.0], pv.shape)
    nv = nv * np.sign((nv * toward).sum(-1) + 1e-300)[:, None]
    score = nv @ np.asarray(light_view, dtype=np.float64)
    key = surf * n + band
    tot = np.bincount(key, weights=score, minlength=(n_surf + 1) * n)
    cnt = np.bincount(key, minlength=(n_surf + 1) * n)
    mean = np.where(cnt > 0, tot / np.maximum(cnt, 1), -np.inf).reshape(n_surf + 1, n)
    white[:] = np.argmax(mean, axis=1)
    return white


def metal_intensity(t, bands, white: int) -> np.ndarray:
    """Stripe intensity at normalised parameter t in [0, 1]: linear between stripe centres
    (t_k = (k + 0.5) / n), the stripe `white` set to 1."""
    b = np.array(bands, dtype=np.float64)
    b[white] = 1.0
    n = len(b)
    x = np.clip(np.asarray(t, dtype=np.float64) * n - 0.5, 0, n - 1)
    i0 = np.floor(x).astype(int)
    i1 = np.minimum(i0 + 1, n - 1)
    f = x - i0
    return b[i0] * (1 - f) + b[i1] * f
