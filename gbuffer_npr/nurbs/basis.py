"""B-spline basis functions, vectorised over arrays of parameters.

Piegl & Tiller, *The NURBS Book* (2nd ed., 1997): A2.1 FindSpan, A2.2 BasisFuns,
A2.3 DersBasisFuns.  Loops run over the degree and the derivative order only, never over
parameters or control points.
"""
from __future__ import annotations

import numpy as np


def find_span(knots: np.ndarray, degree: int, n_ctrl: int, t: np.ndarray) -> np.ndarray:
    """Knot span index k with knots[k] <= t < knots[k+1] (P&T A2.1), vectorised.

    Parameters at (or beyond) the end of the domain fall in the last non-empty span, those
    before its start in the first.
    """
    k = np.searchsorted(knots, t, side="right") - 1
    return np.minimum(np.maximum(k, degree), n_ctrl - 1)  # np.clip, without its Python overhead


def basis_ders(knots: np.ndarray, degree: int, span: np.ndarray, t: np.ndarray, n_ders: int) -> np.ndarray:
    """Non-zero basis functions and their derivatives (P&T A2.2 BasisFuns, A2.3 DersBasisFuns).

    Returns an array of shape (n_ders + 1, degree + 1, len(t)): entry [k, r, i] is the k-th
    derivative of N_{span-degree+r, degree} at t[i].  Derivatives above the degree are 0.

    Each level of the triangular scheme is one set of array operations over all functions of
    that degree (loops run over the degree only).  Derivatives: the k-th derivative of a degree-p
    function is a combination of the degree p - k ones kept from the scheme, its coefficients
    differenced k times (P&T sec. 2.3: N'_{i,d} = d N_{i,d-1} / (u_{i+d} - u_i)
    - d N_{i+1,d-1} / (u_{i+d+1} - u_{i+1})); 0 / 0 is 0 as in A2.3.
    """
    p = degree
    t = np.asarray(t, dtype=np.float64)
    span = np.asarray(span)
    n = t.shape[0]
    nd = min(n_ders, p)
    ders = np.zeros((n_ders + 1, p + 1, n))
    j = np.arange(1, p + 1)[:, None]
    left = t - knots[span + 1 - j]  # left[j - 1] = t - u_{span+1-j}
    right = knots[span + j] - t  # right[j - 1] = u_{span+j} - t
    N = np.ones((1, n))
    levels = [N]  # levels[d]: the d + 1 non-zero functions of degree d
    with np.errstate(divide="ignore", invalid="ignore"):
        for d in range(1, p + 1):
            R, L = right[:d], left[d - 1 :: -1]  # right[r + 1], left[d - r] for r = 0 .. d - 1
            temp = N / (R + L)
            temp[~np.isfinite(temp)] = 0.0
            N = np.empty((d + 1, n))
            np.multiply(R, temp, out=N[:d])
            N[d] = 0.0
            N[1:] += L * temp
            levels.append(N)
        ders[0] = N
        C = np.eye(p + 1)[:, :, None]  # C[r, m]: derivative k of function r in degree p - k functions m
        for k in range(1, nd + 1):
            d = p - k + 1
            s = np.arange(1, d + 1)[:, None]
            den = knots[span + s] - knots[span - d + s]  # u_{i+d} - u_i of the degree-d functions 1 .. d
            inv = np.where(den > 0, 1.0 / den, 0.0)
            C = d * (C[:, 1:] - C[:, :-1]) * inv
            ders[k] = np.einsum("rmi,mi->ri", C, levels[p - k])
    return ders


def basis_matrix(knots: np.ndarray, degree: int, n_ctrl: int, t: np.ndarray, n_ders: int = 0) -> np.ndarray:
    """Dense collocation matrices: shape (n_ders + 1, len(t), n_ctrl), entry [k, i, j] = N_j^(k)(t_i)."""
    t = np.asarray(t, dtype=np.float64).ravel()
    span = find_span(knots, degree, n_ctrl, t)
    d = basis_ders(knots, degree, span, t, n_ders)  # (k, r, i)
    out = np.zeros((n_ders + 1, t.shape[0], n_ctrl))
    cols = span[None, :] - degree + np.arange(degree + 1)[:, None]  # (r, i)
    out[:, np.arange(t.shape[0])[None, :], cols] = d  # rows broadcast against cols (r, i)
    return out


def greville(knots: np.ndarray, degree: int, n_ctrl: int) -> np.ndarray:
    """Greville abscissae t*_i = (t_{i+1} + ... + t_{i+p}) / p, one per control point."""
    if degree == 0:
        return 0.5 * (knots[:n_ctrl] + knots[1 : n_ctrl + 1])
    c = np.concatenate([[0.0], np.cumsum(knots)])
    i = np.arange(n_ctrl)
    return (c[i + degree + 1] - c[i + 1]) / degree


def multiplicities(knots: np.ndarray, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Distinct interior knots strictly inside (lo, hi) and their multiplicities."""
    inner = knots[(knots > lo) & (knots < hi)]
    if inner.size == 0:
        return np.zeros(0), np.zeros(0, dtype=int)
    vals, counts = np.unique(inner, return_counts=True)
    return vals, counts
