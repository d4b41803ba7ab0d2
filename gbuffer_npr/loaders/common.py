"""Shared loader pieces: building validated surfaces, skipping degenerate ones with a warning,
NURBS curve pieces and the polylines sampled from them (trim loops of the IGES and STEP
readers), and the memory estimate of reading a file."""
from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass

import numpy as np

from ..nurbs import NurbsSurface
from ..nurbs.basis import basis_matrix

#: relative tolerance of trim polylines (of the parameter domain's diagonal)
TRIM_TOL = 1e-4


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


#: peak memory of reading a file, in bytes per byte of the file: the native IGES reader's lines,
#: tokens and entity arrays (measured 10.6-11.7x on the public files of tests/data), OpenCascade's
#: STEP model and its transfer (18x on the 1.8 MB linkrods, more on small files whose fixed cost
#: dominates), with headroom
LOAD_BYTES_PER_FILE_BYTE = {".igs": 16, ".iges": 16, ".step": 32, ".stp": 32}


def load_estimate(path: str) -> int:
    """Bytes reading `path` is estimated to need at its peak (0 for formats not estimated)."""
    k = LOAD_BYTES_PER_FILE_BYTE.get(os.path.splitext(path)[1].lower(), 0)
    return k * os.path.getsize(path)


def check_load_budget(path: str, budget: int | None = None) -> None:
    """Refuse a file whose reading is estimated above the memory budget, before reading it
    (ResourceError: one line naming the file, the estimate and the budget)."""
    from ..errors import ResourceError
    from ..tessellate import memory_budget

    budget = memory_budget() if budget is None else budget
    need = load_estimate(path)
    if need > budget:
        raise ResourceError(f"{path}: reading it would need about {need / 1e9:.2f} GB "
                            f"({os.path.getsize(path) / 1e6:.1f} MB file), above the memory budget of "
                            f"{budget / 1e9:.2f} GB (set GBUFFER_NPR_MEMORY_BUDGET to raise it)")


@dataclass
class Piece:
    """A NURBS curve piece used over [t0, t1]; `remap` turns the IGES curve parameter into it."""

    degree: int
    knots: np.ndarray
    points: np.ndarray  # (n, 3)
    weights: np.ndarray  # (n,)
    t0: float
    t1: float
    remap: object = None  # callable(t array) -> NURBS parameter, or None for identity

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        n = self.points.shape[0]
        B = basis_matrix(self.knots, self.degree, n, np.clip(t, self.knots[self.degree], self.knots[n]))[0]
        H = B @ np.concatenate([self.points * self.weights[:, None], self.weights[:, None]], axis=1)
        return H[:, :3] / H[:, 3:]

    def derivative(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points and first derivatives (n, 3) at the NURBS parameters t (quotient rule)."""
        n = self.points.shape[0]
        B = basis_matrix(self.knots, self.degree, n, np.clip(t, self.knots[self.degree], self.knots[n]), 1)
        Pw = np.concatenate([self.points * self.weights[:, None], self.weights[:, None]], axis=1)
        H, dH = B[0] @ Pw, B[1] @ Pw
        X = H[:, :3] / H[:, 3:]
        return X, (dH[:, :3] - X * dH[:, 3:]) / H[:, 3:]

    def transformed(self, R: np.ndarray, T: np.ndarray) -> Piece:
        return Piece(self.degree, self.knots, self.points @ R.T + T, self.weights, self.t0, self.t1, self.remap)


def arc_piece(center, e1, e2, r, a0, a1) -> Piece:
    """Circle arc from angle a0 to a1 (a1 > a0) as a rational quadratic NURBS (Piegl & Tiller A7.1),
    knots in radians; `remap` takes an angle to the NURBS parameter."""
    sweep = a1 - a0
    n = max(1, int(math.ceil(sweep / (math.pi / 2) - 1e-9)))
    d = sweep / n
    w1 = math.cos(d / 2)
    ang = a0 + d * np.arange(2 * n + 1) / 2.0
    rad = np.where(np.arange(2 * n + 1) % 2 == 1, r / w1, r)
    P = center + rad[:, None] * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
    W = np.where(np.arange(2 * n + 1) % 2 == 1, w1, 1.0)
    brk = a0 + d * np.arange(n + 1)
    knots = np.r_[a0, a0, a0, np.repeat(brk[1:-1], 2), a1, a1, a1]
    tq = math.tan(d / 4)

    def remap(theta, a0=a0, d=d, n=n, tq=tq):
        theta = np.asarray(theta, dtype=np.float64)
        k = np.clip(np.floor((theta - a0) / d), 0, n - 1)
        mid = a0 + (k + 0.5) * d
        s = (np.tan((theta - mid) / 2) / tq + 1) / 2  # tan(theta/2) is linear in s for a symmetric arc
        return a0 + (k + s) * d

    return Piece(2, knots, P, W, a0, a1, remap)


def close(pts: np.ndarray) -> np.ndarray:
    """The polyline with its last point equal to its first."""
    if len(pts) and np.any(pts[0] != pts[-1]):
        pts = np.vstack([pts, pts[:1]])
    return pts


def signed_area(loop: np.ndarray) -> float:
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def orient(loop: np.ndarray, ccw: bool) -> np.ndarray:
    """The closed loop turned counter-clockwise (ccw) or clockwise."""
    return loop if (signed_area(loop) > 0) == ccw else loop[::-1].copy()


def sample_pieces(pieces: list, tol: float | None, dims=3) -> np.ndarray:
    """Points along pieces, adaptively: segments are halved until the midpoint's distance from the
    chord is below `tol` (default 1e-5 of the extent).  Degree-1 pieces give their breakpoints
    (`sample_each`, joined by `join_samples`)."""
    if tol is None:
        P = np.concatenate([p.points for p in pieces])
        tol = 1e-5 * max(float(np.max(np.ptp(P[:, :dims], axis=0))), 1e-300)
    return join_samples(sample_each(pieces, tol, dims))


def join_samples(samples: list) -> np.ndarray:
    """The points of consecutive pieces as one polyline: a piece that starts where the previous
    one ends does not repeat that point."""
    out = []
    for X in samples:
        out.append(X if not out else X[1:] if np.allclose(X[0], out[-1][-1]) else X)
    return np.concatenate(out)


def sample_each(pieces: list, tols, dims=3) -> list:
    """`sample_pieces([piece], tol, dims)` for every piece and its tolerance at once: the same
    points (adaptive halving of the segments whose midpoint is off the chord by more than the
    tolerance), with every piece's evaluations in one `CurvePack` pass per round."""
    from ..nurbs.batch import CurvePack

    if not pieces:
        return []
    tols = np.broadcast_to(np.asarray(tols, dtype=np.float64), (len(pieces),))
    pack = CurvePack([p.degree for p in pieces], [p.knots for p in pieces],
                     [np.concatenate([p.points * p.weights[:, None], p.weights[:, None]], axis=1) for p in pieces])
    # per piece: t0, its distinct knots strictly inside (t0, t1), t1 (vectorised over pieces)
    deg = np.array([p.degree for p in pieces], np.int64)
    t0 = np.array([p.t0 for p in pieces], np.float64)
    t1 = np.array([p.t1 for p in pieces], np.float64)
    K = np.concatenate([p.knots[p.degree: len(p.points) + 1] for p in pieces])
    kp = np.repeat(np.arange(len(pieces)), [len(p.points) + 1 - p.degree for p in pieces])
    inner = (K > t0[kp]) & (K < t1[kp])
    inner[1:] &= ~((K[1:] == K[:-1]) & (kp[1:] == kp[:-1]))  # repeated knots once
    K, kp = K[inner], kp[inner]
    n = len(pieces)
    val = np.concatenate([t0, K, t1])
    pid = np.concatenate([np.arange(n), kp, np.arange(n)])
    order = np.lexsort((np.concatenate([np.zeros(n), np.ones(len(K)), np.full(n, 2.0)]), pid))
    t, pid = val[order], pid[order]
    # above degree 1: every span in 2 degree equal steps
    span = np.nonzero(pid[:-1] == pid[1:])[0]
    k = np.ones(len(t), np.int64)
    k[span] = np.where(deg[pid[span]] > 1, 2 * deg[pid[span]], 1)
    rep = np.repeat(np.arange(len(t)), k)
    f = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
    nxt = np.minimum(rep + 1, len(t) - 1)
    t, pid = t[rep] + (t[nxt] - t[rep]) * f, pid[rep]
    X = pack.evaluate(pid, t)
    curved = np.array([p.degree > 1 for p in pieces])
    seg = np.nonzero((pid[:-1] == pid[1:]) & curved[pid[:-1]])[0]  # segments that may be halved
    tm = 0.5 * (t[seg] + t[seg + 1])
    Xm = pack.evaluate(pid[seg], tm)
    for _ in range(20):  # halve the segments whose midpoint is off the chord (points kept)
        err = np.linalg.norm(Xm[:, :dims] - 0.5 * (X[seg, :dims] + X[seg + 1, :dims]), axis=1)
        bad = np.nonzero(err > tols[pid[seg]])[0]
        if not len(bad):
            break
        ins = seg[bad] + 1  # the midpoints go in after their segment's start
        t = np.insert(t, ins, tm[bad])
        X = np.insert(X, ins, Xm[bad], axis=0)
        pid = np.insert(pid, ins, pid[seg[bad]])
        new = np.zeros(len(seg) + len(bad), bool)  # the two halves of every split segment are new
        pos = bad + np.arange(len(bad))
        new[pos] = True
        new[pos + 1] = True
        keep_m = np.delete(Xm, bad, axis=0)
        seg = np.nonzero((pid[:-1] == pid[1:]) & curved[pid[:-1]])[0]
        tm = 0.5 * (t[seg] + t[seg + 1])
        Xm = np.empty((len(seg), 3))
        Xm[~new] = keep_m
        Xm[new] = pack.evaluate(pid[seg[new]], tm[new])
    cut = np.flatnonzero(np.diff(pid)) + 1
    return [x[:, :dims] for x in np.split(X, cut)]
