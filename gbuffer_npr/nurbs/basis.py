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
    return np.clip(k, degree, n_ctrl - 1)


def basis_ders(knots: np.ndarray, degree: int, span: np.ndarray, t: np.ndarray, n_ders: int) -> np.ndarray:
    """Non-zero basis functions and their derivatives (P&T A2.3 DersBasisFuns).

    Returns an array of shape (n_ders + 1, degree + 1, len(t)): entry [k, r, i] is the k-th
    derivative of N_{span-degree+r, degree} at t[i].  Derivatives above the degree are 0.
    """
    p = degree
    t = np.asarray(t, dtype=np.float64)
    n = t.shape[0]
    nd = min(n_ders, p)
    ndu = np.zeros((p + 1, p + 1, n))
    ndu[0, 0] = 1.0
    left = np.zeros((p + 1, n))
    right = np.zeros((p + 1, n))
    with np.errstate(divide="ignore", invalid="ignore"):
        for j in range(1, p + 1):
            left[j] = t - knots[span + 1 - j]
            right[j] = knots[span + j] - t
            saved = np.zeros(n)
            for r in range(j):
                ndu[j, r] = right[r + 1] + left[j - r]  # knot differences (lower triangle)
                temp = ndu[r, j - 1] / ndu[j, r]
                temp = np.where(np.isfinite(temp), temp, 0.0)
                ndu[r, j] = saved + right[r + 1] * temp
                saved = left[j - r] * temp
            ndu[j, j] = saved
        ders = np.zeros((n_ders + 1, p + 1, n))
        ders[0] = ndu[:, p]
        if nd == 0:
            return ders

        def div(a, b):
            out = a / b
            return np.where(np.isfinite(out), out, 0.0)

        for r in range(p + 1):
            a = np.zeros((2, p + 1, n))
            a[0, 0] = 1.0
            s1, s2 = 0, 1
            for k in range(1, nd + 1):
                d = np.zeros(n)
                rk, pk = r - k, p - k
                if r >= k:
                    a[s2, 0] = div(a[s1, 0], ndu[pk + 1, rk])
                    d = a[s2, 0] * ndu[rk, pk]
                j1 = 1 if rk >= -1 else -rk
                j2 = k - 1 if r - 1 <= pk else p - r
                for j in range(j1, j2 + 1):
                    a[s2, j] = div(a[s1, j] - a[s1, j - 1], ndu[pk + 1, rk + j])
                    d = d + a[s2, j] * ndu[rk + j, pk]
                if r <= pk:
                    a[s2, k] = div(-a[s1, k - 1], ndu[pk + 1, r])
                    d = d + a[s2, k] * ndu[r, pk]
                ders[k, r] = d
                s1, s2 = s2, s1
    fac = p
    for k in range(1, nd + 1):
        ders[k] *= fac
        fac *= p - k
    return ders


def basis_matrix(knots: np.ndarray, degree: int, n_ctrl: int, t: np.ndarray, n_ders: int = 0) -> np.ndarray:
    """Dense collocation matrices: shape (n_ders + 1, len(t), n_ctrl), entry [k, i, j] = N_j^(k)(t_i)."""
    t = np.asarray(t, dtype=np.float64).ravel()
    span = find_span(knots, degree, n_ctrl, t)
    d = basis_ders(knots, degree, span, t, n_ders)  # (k, r, i)
    out = np.zeros((n_ders + 1, t.shape[0], n_ctrl))
    cols = span[None, :] - degree + np.arange(degree + 1)[:, None]  # (r, i)
    rows = np.broadcast_to(np.arange(t.shape[0])[None, :], cols.shape)
    for k in range(n_ders + 1):
        out[k, rows, cols] = d[k]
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
