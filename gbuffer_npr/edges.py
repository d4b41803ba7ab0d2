"""Edge lines from G-buffer discontinuities (Saito & Takahashi 1990; Gooch 1998 sec. 4.1.3).

contour: depth discontinuities (and object against background), crease: normal angle above the
crease angle between neighbours with no depth jump, part: part-number change with no depth
jump.  Each discontinuity lies between two 4-neighbour pixels and is marked on one of them.

The depth test is scale-free and silent on planes at any angle: it works on w = 1/z (view depth
z) under perspective, which is an affine function of pixel position over any plane, and on w = z
under an orthographic camera.  Between neighbours p and q the jump d = w_q - w_p is compared
with the slope on each side (w_p - w_{p-1} and w_{q+1} - w_q): a discontinuity needs both
mismatches (second differences) to exceed `k` pixel sizes,

    min(|d - s_left|, |d - s_right|) > k * w / f_px       (perspective; k * ortho_height / H ortho).

That threshold is a depth step of k pixel footprints, so it does not change with the model's
scale or distance; a crease with a slope change below k is left to the crease test.

Placement: the nearer pixel of the pair (docs/contract.md, section 3):
the default, and what `edges` writes.  With ``subpixel=True`` (an extension) a silhouette of a smooth surface is placed on whichever pixel of the
pair its crossing falls in: near a silhouette g = n . v goes to 0 like the square root of the
distance to it, so g^2 is extrapolated linearly from the near pixel and its inner neighbour; when
the zero lies more than half a pixel beyond the near pixel's centre, the farther pixel is marked.
Likewise a part line or a crease (two sheets meeting with no depth jump) goes on the pixel nearer the crossing
of the two sides' extrapolated w.  Marking on the near pixel alone puts line pixels up to 1 px
off the true curve (p95 about 0.93 px on an ideal circle, 1.2-1.3 px measured); the sub-pixel
choice halves that, at the price of sometimes marking the farther (possibly background) pixel.

The GPU pass (shaders/edges.frag) evaluates the same float32 expressions per pixel; the masks
agree except where an expression lands within rounding of a threshold (see tests/test_edges.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gbuffer import GBuffer

#: default jump threshold, in pixel footprints of depth
DEPTH_JUMP_PX = 8.0

BIT_CONTOUR, BIT_CREASE, BIT_PART = 1, 2, 4


@dataclass
class EdgeMaps:
    """bool (H, W) masks, one pixel wide, before any widening; template: Curtis's ink template.

    contour, crease, part, lines (their union); template: float32 (H, W) in [0, 1].
    crossings: where each pair's line crosses between the two pixel centres (see
    `gbuffer_npr.strokes`): float32 (H, W) `t_h`, `t_v` (from the pixel toward its right
    neighbour, resp. the pixel below; NaN where the pair holds no line) and uint8 `kinds_h`,
    `kinds_v` (bits 1 contour, 2 crease, 4 part); None when not computed.
    """

    contour: np.ndarray
    crease: np.ndarray
    part: np.ndarray
    lines: np.ndarray
    template: np.ndarray
    crossings: dict | None = None

    def arrays(self) -> dict:
        """The CONTRACT arrays (contour, crease, part, lines) plus `template` and, with crossings,
        the sub-pixel line data `offset` and `direction` (H, W, 2) float32 in pixels (x right,
        y down; NaN where no line) and the crossings themselves, for `np.savez`."""
        out = {"contour": self.contour, "crease": self.crease, "part": self.part, "lines": self.lines,
               "template": self.template}
        if self.crossings is not None:
            from .strokes import offsets_directions

            out["offset"], out["direction"] = offsets_directions(self.lines, self.crossings)
            out.update(self.crossings)
        return out

    @classmethod
    def from_bits(cls, bits: np.ndarray, template: np.ndarray | None = None) -> EdgeMaps:
        contour = (bits & BIT_CONTOUR) > 0
        crease = (bits & BIT_CREASE) > 0
        part = (bits & BIT_PART) > 0
        if template is None:
            template = curtis_template(contour)
        return cls(contour, crease, part, contour | crease | part, template)

    def bits(self) -> np.ndarray:
        return (self.contour * BIT_CONTOUR | self.crease * BIT_CREASE | self.part * BIT_PART).astype(np.uint8)


def curtis_template(contour: np.ndarray, sigma_px: float | None = None) -> np.ndarray:
    """Curtis's template image: the thresholded depth-discontinuity map, blurred (the ink needed
    near each pixel).  The binary map is our scale-free `contour`; sigma defaults to H / 256.

    References
    ----------
    C. Curtis, "Loose and sketchy animation", SIGGRAPH 1998 technical sketch.
    """
    import cv2

    H = contour.shape[0]
    s = float(sigma_px if sigma_px is not None else max(1.0, H / 256))
    t = cv2.GaussianBlur(contour.astype(np.float32), (0, 0), s)
    m = float(t.max())
    return (t / m).astype(np.float32) if m > 0 else t


def _view_dirs(camera, size) -> np.ndarray:
    """Unit vectors from each pixel centre's surface point toward the eye (H, W, 3) float32."""
    W, H = size
    if camera.is_ortho:
        v = np.zeros((H, W, 3), np.float32)
        v[..., 2] = 1
        return v
    f = np.float32(camera.focal_px(H))
    x = ((np.arange(W, dtype=np.float32) + np.float32(0.5)) - np.float32(W / 2)) / f
    y = (np.float32(H / 2) - (np.arange(H, dtype=np.float32) + np.float32(0.5))) / f
    v = np.empty((H, W, 3), np.float32)
    v[..., 0] = -x[None, :]
    v[..., 1] = -y[:, None]
    v[..., 2] = 1
    v /= np.sqrt((v * v).sum(-1, keepdims=True))
    return v


def detect_edges(gb: GBuffer, *, crease_angle: float = 40.0, depth_jump_px: float = DEPTH_JUMP_PX,
                 subpixel: bool = False, pieces: tuple | None = None) -> EdgeMaps:
    """Contour, crease and part masks from a G-buffer (CPU reference, vectorised numpy).

    Parameters
    ----------
    gb : GBuffer
        The G-buffer's arrays (depth, normal, id; the camera and size they were drawn with),
        from `render_gbuffer`, `Renderer.frame` or built by hand.
    crease_angle : float, keyword-only
        Normal angle in degrees above which neighbours make a crease (default 40).
    depth_jump_px : float, keyword-only
        Second-difference threshold of the depth test, in pixel footprints (default 8).
    subpixel : bool, keyword-only
        Place smooth silhouettes on the pixel their crossing falls in (see module notes);
        False (default, the contract) marks the nearer pixel always.
    pieces : (pieces, parts), keyword-only
        The mesh's line pieces in this view (`Renderer.line_pieces`: its open boundary and smooth
        contour): contour crossings move onto them (`refine_crossings`), as the GPU's pieces pass
        does.  The masks do not change.

    Returns
    -------
    EdgeMaps
        bool (H, W) masks `contour`, `crease`, `part`, `lines`, the float32 `template`, and the
        float32 / uint8 crossing arrays in `crossings`.

    References
    ----------
    T. Saito and T. Takahashi, "Comprehensible rendering of 3-D shapes", SIGGRAPH 1990.
    A. Gooch, "Interactive non-photorealistic technical illustration", MSc thesis, 1998, sec. 4.1.3.

    Examples
    --------
    Two facing planes seen straight on, the right half nearer: one contour, on the nearer pixel.

    >>> import numpy as np
    >>> from gbuffer_npr import Camera
    >>> from gbuffer_npr.gbuffer import GBuffer
    >>> H = W = 8
    >>> depth = np.full((H, W), 9.0, np.float32)
    >>> depth[:, 4:] = 3.0
    >>> normal = np.zeros((H, W, 3), np.float32)
    >>> normal[..., 2] = 1.0
    >>> part = np.ones((H, W), np.uint32)
    >>> cam = Camera(eye=(0, 0, 10), up=(0, 1, 0), projection="orthographic", ortho_height=2.0, near=1, far=20)
    >>> gb = GBuffer(depth, normal, part, part, np.zeros((H, W, 2), np.float32), cam, (W, H))
    >>> em = detect_edges(gb, crease_angle=40.0)
    >>> np.flatnonzero(em.contour.any(axis=0)).tolist(), bool(em.crease.any() or em.part.any())
    ([4], False)
    """
    if not 0 < crease_angle < 180:
        from .errors import InputError

        raise InputError(f"crease angle must be in (0, 180) degrees, got {crease_angle!r}")
    W, H = gb.size
    cam = gb.camera
    fg = gb.id > 0
    z = np.where(fg, gb.depth, np.float32(0)).astype(np.float32)
    if cam.is_ortho:
        w = z
        thr_scale = np.float32(depth_jump_px * cam.ortho_height / H)
    else:
        with np.errstate(divide="ignore"):
            w = np.where(fg, np.float32(1) / np.where(fg, z, np.float32(1)), np.float32(0)).astype(np.float32)
        thr_scale = np.float32(depth_jump_px / cam.focal_px(H))
    n = gb.normal.astype(np.float32)
    g = np.maximum((n * _view_dirs(cam, (W, H))).sum(-1), np.float32(0)).astype(np.float32)
    g2 = g * g
    cos_c = np.float32(np.cos(np.radians(crease_angle)))
    ids = gb.id
    out = np.zeros((H, W), np.uint8)
    crossings_out = {}  # crossings (strokes): t and kinds per pair, at the pair's first pixel

    P = 2  # padding: the stencil reaches two pixels along each axis

    def pad(a, val):
        return np.pad(a, [(P, P), (P, P)] + [(0, 0)] * (a.ndim - 2), constant_values=val)

    fgp, wp, zp, g2p, idp, npd = pad(fg, False), pad(w, 0), pad(z, 0), pad(g2, 0), pad(ids, 0), pad(n, 0)
    sag = gb.sag if gb.sag is not None else np.zeros((H, W), np.float32)
    sagp = pad(np.where(fg, sag, np.float32(0)).astype(np.float32), 0)

    for axis in (1, 0):  # horizontal pairs (p, q) = ((r, c), (r, c+1)); vertical ((r, c), (r+1, c))
        def sh(a, k, axis=axis):  # a shifted so that index [r, c] holds a at pixel p + k along the axis
            if axis == 1:
                return a[P:P + H, P + k:P + k + W - 1]
            return a[P + k:P + k + H - 1, P:P + W]

        fm, f0, f1, f2 = sh(fgp, -1), sh(fgp, 0), sh(fgp, 1), sh(fgp, 2)
        wm, w0, w1, w2 = sh(wp, -1), sh(wp, 0), sh(wp, 1), sh(wp, 2)
        z0, z1 = sh(zp, 0), sh(zp, 1)
        d = w1 - w0
        eL = np.where(fm, np.abs(d - (w0 - wm)), np.abs(d))
        eR = np.where(f2, np.abs(d - (w2 - w1)), np.abs(d))
        both = f0 & f1
        thr = thr_scale if cam.is_ortho else thr_scale * np.maximum(w0, w1)
        jump = both & (np.minimum(eL, eR) > thr)
        p_near = np.where(both, z0 <= z1, f0)  # which pixel of the pair is nearer (ties: p)
        disc = jump | (f0 ^ f1)
        if subpixel:
            # g^2 at the near pixel and at its inner neighbour (away from the far pixel)
            gn = np.where(p_near, sh(g2p, 0), sh(g2p, 1))
            gi = np.where(p_near, sh(g2p, -1), sh(g2p, 2))
            fi = np.where(p_near, fm, f2)
            slope = gi - gn
            # crossing t = gn / slope pixels beyond the near centre; in the far pixel when 0.5 < t <= 1.5
            shift = disc & fi & (slope > 0) & (gn > np.float32(0.5) * slope) & (gn <= np.float32(1.5) * slope)
        else:
            shift = np.zeros_like(disc)
        # the crossing, from p toward q (shaders/edges.frag): g^2 extrapolated to its zero for a
        # contour, the two sides' w lines meeting for a crease or part line, else the midpoint
        t = np.full(d.shape, np.float32(0.5), np.float32)
        gn_ = np.where(p_near, sh(g2p, 0), sh(g2p, 1))
        gi_ = np.where(p_near, sh(g2p, -1), sh(g2p, 2))
        fi_ = np.where(p_near, fm, f2)
        slope_ = gi_ - gn_
        ok = disc & fi_ & (slope_ > 0) & (gn_ <= np.float32(1.25) * slope_)
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = np.where(ok, np.clip(gn_ / np.where(ok, slope_, np.float32(1)), np.float32(0), np.float32(1)),
                          np.float32(0.5)).astype(np.float32)
        # near a smooth silhouette the true surface lies beyond the mesh by its sagitta, along the
        # normal (in the image plane there): the line moves out by it along the pair's axis
        n_near = np.where(p_near[..., None], sh(npd, 0), sh(npd, 1))
        axis_xy = np.array([1, 0] if axis == 1 else [0, -1], np.float32)  # p -> q, view x right, y up
        out_xy = np.where(p_near[..., None], axis_xy, -axis_xy).astype(np.float32)
        along = (n_near[..., :2] * out_xy).sum(-1).astype(np.float32)
        nf = np.where(p_near, f0, f1)
        sag_near = np.where(p_near, sh(sagp, 0), sh(sagp, 1))
        moved = disc & nf & (gn_ < np.float32(0.1)) & (along > np.float32(0.05))
        with np.errstate(divide="ignore", invalid="ignore"):
            tm = np.clip(tn + sag_near * (n_near[..., :2] ** 2).sum(-1) / np.where(moved, along, np.float32(1)),
                         np.float32(0), np.float32(1)).astype(np.float32)
        tn = np.where(moved, tm, tn)
        t = np.where(disc, np.where(p_near, tn, np.float32(1) - tn), t).astype(np.float32)
        mark_p = disc & (p_near ^ shift)
        mark_q = disc & ~(p_near ^ shift)
        smooth = both & ~jump
        n0, n1 = sh(npd, 0), sh(npd, 1)
        c_pq = (n0 * n1).sum(-1)  # the normals' cosine across the pair (crease test and stroke rules)
        crease = smooth & (c_pq < cos_c)
        part = smooth & (sh(idp, 0) != sh(idp, 1))
        sp_, sq_ = w0 - wm, w2 - w1
        den = sp_ - sq_
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = ((w1 - w0 - sq_) / np.where(den != 0, den, np.float32(1))).astype(np.float32)
        okc = (smooth & fm & f2 & (np.abs(den) > np.float32(0.0025) * thr) & (xc >= 0) & (xc <= 1))
        t = np.where(okc, xc, t)
        # a depth jump between two pixels that graze one smooth surface, normals alike, with the
        # far pixel the nearer to where n . v reaches 0, is its steep curvature just inside its
        # own silhouette (shaders/edges.frag): no stroke (the mask keeps it)
        g2_near = np.where(p_near, sh(g2p, 0), sh(g2p, 1))
        g2_far = np.where(p_near, sh(g2p, 1), sh(g2p, 0))
        grazing = jump & (g2_near < np.float32(0.1)) & (g2_far < np.float32(0.9) * g2_near) & (
            (sh(npd, 0) * sh(npd, 1)).sum(-1) > np.float32(0.94))
        # a crease whose turn is spread over its neighbours on both sides (each turns the normal at
        # least half as far) is a smooth surface curving hard (shaders/edges.frag): no stroke
        c_m, c_q = (sh(npd, -1) * n0).sum(-1), (n1 * sh(npd, 2)).sum(-1)
        spread = fm & f2 & (c_pq >= np.float32(2) * c_m * c_m - np.float32(1)) & (
            c_pq >= np.float32(2) * c_q * c_q - np.float32(1))
        # a turn past 90 degrees next to a pixel seen edge-on is the two-sided normal flipping
        flipped = (np.minimum(sh(g2p, 0), sh(g2p, 1)) < np.float32(0.01)) & (c_pq < 0)
        kinds = ((disc & ~grazing) * BIT_CONTOUR | (crease & ~spread & ~flipped) * BIT_CREASE
                 | part * BIT_PART).astype(np.uint8)
        tq = (np.floor(t * np.float32(255) + np.float32(0.5)) / np.float32(255)).astype(np.float32)
        name = "h" if axis == 1 else "v"
        full_t = np.full((H, W), np.nan, np.float32)
        full_k = np.zeros((H, W), np.uint8)
        if axis == 1:
            full_t[:, :-1], full_k[:, :-1] = np.where(kinds > 0, tq, np.nan), kinds
        else:
            full_t[:-1, :], full_k[:-1, :] = np.where(kinds > 0, tq, np.nan), kinds
        crossings_out[f"t_{name}"], crossings_out[f"kinds_{name}"] = full_t, full_k
        part_p = p_near
        if subpixel:
            # two sheets meeting (a part line or a crease): extrapolate each side's w across the
            # pair; the crossing of the two lines is nearer the pixel whose mismatch |f| is smaller
            f_p = w0 - (w1 + w1 - w2)
            f_q = (w0 + w0 - wm) - w1
            cross = fm & f2 & (f_p * f_q < 0)
            part_p = np.where(cross, np.abs(f_p) <= np.abs(f_q), p_near)
        for bit, m_p, m_q in ((BIT_CONTOUR, mark_p, mark_q), (BIT_CREASE, crease & part_p, crease & ~part_p),
                              (BIT_PART, part & part_p, part & ~part_p)):
            if axis == 1:
                out[:, :-1] |= (m_p * bit).astype(np.uint8)
                out[:, 1:] |= (m_q * bit).astype(np.uint8)
            else:
                out[:-1, :] |= (m_p * bit).astype(np.uint8)
                out[1:, :] |= (m_q * bit).astype(np.uint8)
    em = EdgeMaps.from_bits(out)
    if pieces is not None:
        refine_crossings(crossings_out, gb, *pieces)
    em.crossings = crossings_out
    return em


def _row_crossings(A: np.ndarray, B: np.ndarray, axis: int):
    """Where pieces A -> B (n, 3: x, y, depth; pixel coordinates) cross the pair segments of one
    axis: for horizontal pairs (axis 1) the lines y = r + 0.5, for vertical pairs (axis 0) the
    lines x = c + 0.5.  Returns piece index, the crossing's along-coordinate and the piece
    parameter s in [0, 1]."""
    j = 1 if axis == 1 else 0  # the coordinate the pair lines fix
    lo, hi = np.minimum(A[:, j], B[:, j]), np.maximum(A[:, j], B[:, j])
    first = np.ceil(lo - 0.5).astype(np.int64)
    last = np.floor(hi - 0.5).astype(np.int64)
    n = np.maximum(last - first + 1, 0)
    seg = np.repeat(np.arange(len(A)), n)
    line = np.repeat(first, n) + (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n))
    d = B[seg, j] - A[seg, j]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(d != 0, (line + 0.5 - A[seg, j]) / d, 0.0)
    s = np.clip(s, 0.0, 1.0)
    along = A[seg, 1 - j] + s * (B[seg, 1 - j] - A[seg, 1 - j])
    return seg, line, along, s


def refine_crossings(crossings: dict, gb: GBuffer, pieces: np.ndarray, parts: np.ndarray) -> dict:
    """Contour crossings moved onto line pieces (numpy mirror of shaders/line_pieces.glsl).

    Parameters
    ----------
    crossings : dict
        `t_h`, `t_v`, `kinds_h`, `kinds_v` as `detect_edges` gives them (changed in place).
    gb : GBuffer
    pieces : (n, 2, 3) float
        Line pieces in pixel coordinates with their view depth (`Renderer.line_pieces`).
    parts : (n,) int
        Each piece's part number.

    Where a piece crosses a pair line, the pair the crossing falls in takes it when it holds a
    contour whose nearer pixel shows the piece's part at a depth within `_piece_depth_ok` of the
    piece's there; else the neighbour pair nearer the crossing (which lies within half a pixel
    beyond that pair's end: the true curve outside the mesh's chord) takes it, clamped, on the
    same terms.  Of several pieces a pair takes, the largest t stands (the GPU's atomic max: the
    result does not depend on the order pieces run in).
    """
    H, W = gb.depth.shape
    if len(pieces) == 0:
        return crossings
    A, B = pieces[:, 0].astype(np.float64), pieces[:, 1].astype(np.float64)
    z = np.where(gb.id > 0, gb.depth, np.inf).astype(np.float64)
    px_const = gb.camera.ortho_height / H if gb.camera.is_ortho else None
    f = gb.camera.focal_px(H)
    for axis, name in ((1, "h"), (0, "v")):
        seg, line, along, s = _row_crossings(A, B, axis)
        za, zb = A[seg, 2], B[seg, 2]
        zs = za + s * (zb - za) if gb.camera.is_ortho else za * zb / (zb + s * (za - zb))
        k0 = np.floor(along - 0.5).astype(np.int64)
        t0 = along - 0.5 - k0
        kinds, ts = crossings[f"kinds_{name}"], crossings[f"t_{name}"]
        placed = np.full(ts.shape, -1.0, np.float32)  # of several pieces crossing a pair, the largest t

        def take(k, t, sel):
            """Pairs (line, k) for the crossings `sel` that take t: a mask over `sel`."""
            ln, part = line[sel], parts[seg[sel]]
            r, c = (ln, k) if axis == 1 else (k, ln)
            r2, c2 = (r, c + 1) if axis == 1 else (r + 1, c)
            ok = (t >= -0.5) & (t <= 1.5) & (r >= 0) & (c >= 0) & (r2 < H) & (c2 < W)
            rc, cc, r2c, c2c = (np.clip(a, 0, m - 1) for a, m in ((r, H), (c, W), (r2, H), (c2, W)))
            ok &= (kinds[rc, cc] & 1) != 0
            zp, zq = z[rc, cc], z[r2c, c2c]
            p_near = zp <= zq
            rn, cn = np.where(p_near, rc, r2c), np.where(p_near, cc, c2c)
            ri, ci = np.where(p_near, 2 * rc - r2c, 2 * r2c - rc), np.where(p_near, 2 * cc - c2c, 2 * c2c - cc)
            inner_ok = (ri >= 0) & (ci >= 0) & (ri < H) & (ci < W)
            zi = np.where(inner_ok, z[np.clip(ri, 0, H - 1), np.clip(ci, 0, W - 1)], np.inf)
            zn, zf = np.minimum(zp, zq), np.maximum(zp, zq)
            px = np.full_like(zn, px_const) if px_const is not None else zn / f
            with np.errstate(invalid="ignore"):
                ok &= (gb.id[rn, cn] == part) & _piece_depth_ok(zs[sel], zn, zi, zf, px)
            tq = np.floor(np.clip(t[ok], 0.0, 1.0) * np.float32(255) + np.float32(0.5)) / np.float32(255)
            np.maximum.at(placed, (r[ok], c[ok]), tq.astype(np.float32))
            return ok

        every = np.arange(len(seg))
        main = take(k0, t0, every)
        rest = every[~main]
        lower = t0[rest] < 0.5  # the nearer neighbour: the one before, else the one after
        take(np.where(lower, k0[rest] - 1, k0[rest] + 1), np.where(lower, t0[rest] + 1, t0[rest] - 1), rest)
        ts[placed >= 0] = placed[placed >= 0]
    return crossings


def _piece_depth_ok(zs, zn, zi, zf, px):
    """Whether a line piece at view depth zs belongs to the nearer pixel of its pair (depth zn; zi
    its inner neighbour's, inf if background; zf the far pixel's, inf if background; px the
    pixel footprint at zn): within four times the near surface's depth step per pixel plus four
    footprints (a surface turning away at its silhouette steepens within the pixel), and nearer
    it than half-way to the far pixel."""
    step = np.where(np.isfinite(zi), np.abs(zn - zi), 0.0)
    allow = 4.0 * step + 4.0 * px
    allow = np.where(np.isfinite(zf), np.minimum(allow, 0.5 * (zf - zn)), allow)
    return np.abs(zs - zn) <= allow
