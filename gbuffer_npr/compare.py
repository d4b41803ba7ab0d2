"""`check`: image-space edges against the geometric lines of the same view.

Precision: the fraction of edge-pixel centres (c + 0.5, r + 0.5) within `tol` pixels of a visible
geometric line.  Recall: the fraction of points sampled densely (<= 0.25 px apart) along the
visible geometric lines that have an edge-pixel centre within `tol`.  F1 = 2PR / (P + R).
Distances (mean, p95, max) are from each edge-pixel centre to the nearest visible line point
(the precision side: how far the image edges sit from the geometry).

Per kind (`by_kind`, keyed by geometric line kind), edge pixels are assigned by their EdgeMaps
mask and matched against the geometric kinds that produce them:

=============  ====================  ==========================================
by_kind key    edge pixels (mask)    matched against lines of kind
=============  ====================  ==========================================
silhouette     contour               silhouette + boundary
crease         crease                crease + boundary + intersection
boundary       part                  boundary + intersection
intersection   (none: recall only)   intersection
=============  ====================  ==========================================

(a boundary can show as a depth jump, a normal jump or a change of part, hence its place in every
row; an intersection curve shows as a normal jump, or as a change of part between two parts, so
no mask's pixels belong to it alone: its row has recall, the other figures are None).  Recall per kind: samples along visible lines of that kind with any edge pixel within tol.
A figure with nothing to measure is None (JSON null): precision and distances of a row with no
edge pixels, distances with no lines, recall with no lines of the row's kind, F1 of either.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

SAMPLE_GAP_PX = 0.25
PRECISION_KINDS = {"silhouette": ("contour", ("silhouette", "boundary")),
                   "crease": ("crease", ("crease", "boundary", "intersection")),
                   "boundary": ("part", ("boundary", "intersection"))}
RECALL_KINDS = ("intersection",)  # rows with recall only


def sample_visible(curves, size, gap: float = SAMPLE_GAP_PX, kinds=None) -> np.ndarray:
    """Points <= gap px apart along the visible runs of the curves (inside the image), (n, 2)."""
    W, H = size
    out = []
    for c in curves:
        if kinds is not None and c.kind not in kinds:
            continue
        px, vis = np.asarray(c.px, float), np.asarray(c.visible, bool)
        if c.closed and len(px) > 2:
            px, vis = np.vstack([px, px[:1]]), np.append(vis, vis[0])
        if len(px) < 2:
            continue
        seg = vis[:-1] & vis[1:]
        a, b = px[:-1][seg], px[1:][seg]
        if len(a) == 0:
            continue
        L = np.linalg.norm(b - a, axis=1)
        n = np.maximum(np.ceil(L / gap).astype(np.int64), 1)
        n = np.where(np.isfinite(L), n, 1)
        idx = np.repeat(np.arange(len(a)), n)
        t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
        pts = a[idx] + t[:, None] * (b - a)[idx]
        out.append(np.vstack([pts, b[-1:]]))
    if not out:
        return np.zeros((0, 2))
    P = np.vstack(out)
    keep = np.all(np.isfinite(P), 1) & (P[:, 0] >= 0) & (P[:, 0] <= W) & (P[:, 1] >= 0) & (P[:, 1] <= H)
    return P[keep]


def _centres(mask) -> np.ndarray:
    r, c = np.nonzero(mask)
    return np.stack([c + 0.5, r + 0.5], -1).astype(float)


def _score(edge_px: np.ndarray, line_px: np.ndarray, recall_px: np.ndarray, tol: float) -> dict:
    """Precision of edge_px against line_px, recall of recall_px against edge_px, distances."""
    res = {"tol_px": float(tol)}
    if len(edge_px) and len(line_px):
        d_e, _ = cKDTree(line_px).query(edge_px)
        res["precision"] = float(np.mean(d_e <= tol))
        res["mean_px"] = float(d_e.mean())
        res["p95_px"] = float(np.percentile(d_e, 95))
        res["max_px"] = float(d_e.max())
    else:
        res["precision"] = 1.0 if len(edge_px) == 0 else 0.0
        res["mean_px"] = res["p95_px"] = res["max_px"] = 0.0 if len(edge_px) == 0 else float("inf")
    if len(recall_px):
        if len(edge_px):
            d_t, _ = cKDTree(edge_px).query(recall_px)
            res["recall"] = float(np.mean(d_t <= tol))
        else:
            res["recall"] = 0.0
    else:
        res["recall"] = 1.0
    p, r = res["precision"], res["recall"]
    res["f1"] = 2 * p * r / (p + r) if p + r > 0 else 0.0
    res["n_edge"] = len(edge_px)
    res["n_line"] = len(recall_px)
    return res


def score_lines(edges, curves, size, *, tol: float = 1.5) -> dict:
    """Precision / recall / F1 of image edges against geometric lines (see the module docstring).

    Parameters
    ----------
    edges : EdgeMaps
        The image's bool (H, W) masks (`contour`, `crease`, `part`, `lines`).
    curves : list of Curve
        The geometric lines of the same view, with `px` pixel coordinates and `visible` flags.
    size : (W, H)
    tol : float, keyword-only
        Match tolerance in pixels (default 1.5).

    Returns
    -------
    dict
        precision, recall, f1, mean_px, p95_px, max_px, n_edge, n_line, and `by_kind`: the same
        per line kind; None where a figure has nothing to measure.

    References
    ----------
    D. Martin, C. Fowlkes and J. Malik, "Learning to detect natural image boundaries using local
    brightness, color, and texture cues", IEEE TPAMI 26(5), 2004 (precision and recall of
    boundary pixels matched within a distance tolerance).

    Examples
    --------
    A straight silhouette at x = 10.3 against the image column that marks it:

    >>> import numpy as np
    >>> from gbuffer_npr.edges import EdgeMaps
    >>> from gbuffer_npr.silhouettes import Curve
    >>> z = np.zeros((32, 32), bool)
    >>> col = z.copy()
    >>> col[:, 10] = True
    >>> px = np.array([[10.3, 0.0], [10.3, 32.0]])
    >>> line = Curve("silhouette", 1, 1, np.zeros((2, 2)), np.zeros((2, 3)), px, np.ones(2, bool))
    >>> edges = EdgeMaps(contour=col, crease=z, part=z, lines=col, template=np.zeros((32, 32), np.float32))
    >>> res = score_lines(edges, [line], (32, 32), tol=1.5)
    >>> round(res["precision"], 3), round(res["recall"], 3), round(res["max_px"], 2)
    (1.0, 1.0, 0.2)
    """
    allpts = sample_visible(curves, size)
    res = _score(_centres(edges.lines), allpts, allpts, tol)
    by = {}
    for kind, (mask_name, line_kinds) in PRECISION_KINDS.items():
        line_pts = sample_visible(curves, size, kinds=line_kinds)
        own_pts = sample_visible(curves, size, kinds=(kind,))
        by[kind] = _score(_centres(getattr(edges, mask_name)), line_pts, own_pts, tol)
        # recall of a kind: against every edge pixel (a line may show in any mask)
        if len(own_pts):
            e = _centres(edges.lines)
            by[kind]["recall"] = float(np.mean(cKDTree(e).query(own_pts)[0] <= tol)) if len(e) else 0.0
        p, r = by[kind]["precision"], by[kind]["recall"]
        by[kind]["f1"] = 2 * p * r / (p + r) if p + r > 0 else 0.0
        _undefined_to_none(by[kind], len(line_pts))
    for kind in RECALL_KINDS:
        own_pts = sample_visible(curves, size, kinds=(kind,))
        e = _centres(edges.lines)
        row = _score(np.zeros((0, 2)), own_pts, own_pts, tol)
        if len(own_pts):
            row["recall"] = float(np.mean(cKDTree(e).query(own_pts)[0] <= tol)) if len(e) else 0.0
        _undefined_to_none(row, len(own_pts))
        by[kind] = row
    _undefined_to_none(res, len(allpts))
    res["by_kind"] = by
    return res


def _undefined_to_none(row: dict, n_precision_lines: int) -> None:
    """Figures with nothing to measure become None (JSON null): precision and the distances
    without edge pixels, the distances without lines to measure them to (precision is then 0:
    no edge pixel is near a line), recall without line samples, F1 when either is None."""
    if row["n_edge"] == 0:
        row["precision"] = None
    if row["n_edge"] == 0 or n_precision_lines == 0:
        row["mean_px"] = row["p95_px"] = row["max_px"] = None
    if row["n_line"] == 0:
        row["recall"] = None
    if row["precision"] is None or row["recall"] is None:
        row["f1"] = None


def check(scene, camera=None, size=(1024, 1024), tol: float = 1.5, crease_angle: float = 40.0, tol_px: float = 0.5,
          edges=None, curves=None, ctx=None, level=None, strokes: bool = True, visibility: str = "exact") -> dict:
    """Image edges against geometric lines for one view.

    Parameters
    ----------
    scene : Scene
    camera : Camera, optional
    size : (W, H)
    tol : float
        Match tolerance in pixels (default 1.5).
    crease_angle : float
        Degrees, for both the image creases and the geometric lines.
    tol_px : float
        Tessellation tolerance of the G-buffer (pixels).
    edges : EdgeMaps, optional
        Image edges (default `edges_for_scene` on the GPU).
    curves : list of Curve, optional
        Geometric lines (default `geometric_lines` with visibility from the same view's G-buffer).
    ctx : moderngl.Context, optional
    strokes : bool
        Also score the drawn lines (`stroke`): the scene drawn with no shading on white, in one
        line weight, scored by `gbuffer_npr.strokes.stroke_figures` against the visible lines.
    visibility : {'exact', 'gbuffer'}
        How the geometric lines' visibility is found (`geometric_lines`): ray casting on the
        NURBS (default) or the depth test against this view's G-buffer.

    Returns
    -------
    dict
        {"tol_px", "precision", "recall", "f1", "mean_px", "p95_px", "max_px",
        "by_kind": {kind: the same keys}} (plus n_edge, n_line counts); None where a figure has
        nothing to measure.

    Examples
    --------
    >>> res = check(load_default_scene(), size=(512, 512))   # doctest: +SKIP
    >>> round(res["f1"], 2)                                   # doctest: +SKIP
    0.98
    """
    from .gl import create_context
    from .render import Renderer

    size = (int(size[0]), int(size[1]))
    if edges is not None and curves is not None and not strokes:
        return score_lines(edges, curves, size, tol=tol)
    own = ctx is None
    if own:
        ctx = create_context()
    try:
        with Renderer(ctx) as r:
            # one tessellation and one G-buffer: the edge masks, the visibility of the geometric
            # lines and (same surfaces, so the same mesh) the stroke drawing all read them
            frame = r.frame(scene, camera, size, tol_px=tol_px, image=False, gbuffer=curves is None,
                            edges=edges is None, crease_angle=crease_angle)
            cam = frame.camera
            if edges is None:
                edges = frame.edges
            if curves is None:
                from .silhouettes import geometric_lines

                curves = geometric_lines(scene, cam, size, crease_angle=crease_angle, gbuffer=frame.gbuffer, level=level,
                                         visibility=visibility, tess_px=tol_px, mesh=frame.mesh)
            res = score_lines(edges, curves, size, tol=tol)
            if strokes:
                res["stroke"] = score_strokes(scene, cam, size, curves, crease_angle, tol_px, renderer=r)
    finally:
        if own:
            ctx.release()
    return res


def visible_runs(curves, kinds=None) -> list:
    """The visible runs of the curves as pixel polylines (a closed curve's run may wrap)."""
    from .silhouettes.svg import _runs

    out = []
    for c in curves:
        if kinds is not None and c.kind not in kinds:
            continue
        px = np.asarray(c.px, float)
        for a, b, cl in _runs(np.asarray(c.visible, bool), c.closed):
            idx = np.arange(a, b + (1 if cl else 0)) % len(px)
            if len(idx) >= 2:
                out.append(px[idx])
    return out


def score_strokes(scene, camera, size, curves, crease_angle: float = 40.0, tol_px: float = 0.5, ctx=None,
                  renderer=None) -> dict:
    """The drawn lines scored against the visible geometric lines: the scene drawn with no
    shading on white in one line weight (the scene's style otherwise), then
    `strokes.stroke_figures` overall and per geometric kind.  `renderer` (a Renderer) draws it
    with the mesh it holds for the same surfaces; else one is made on `ctx`."""
    from dataclasses import replace

    from .render import Renderer
    from .strokes import stroke_figures

    st = replace(scene.style, shading="none", line_weights="one", highlights=False, crease_angle=crease_angle)
    parts = [replace(p, material=replace(p.material, type="matte", color=(1.0, 1.0, 1.0))) for p in scene.parts]
    drawing = replace(scene, parts=parts, background=(1.0, 1.0, 1.0), style=st)
    if renderer is not None:
        img = renderer.frame(drawing, camera, size, st, tol_px).image
    else:
        with Renderer(ctx) as r:
            img = r.frame(drawing, camera, size, st, tol_px).image
    dark = 1.0 - img.astype(np.float64).mean(-1) / 255.0
    width = float(st.line_width) * size[1]
    res = stroke_figures(dark, visible_runs(curves), width)
    res["width_px"] = width
    kinds = sorted({c.kind for c in curves})
    res["by_kind"] = {k: stroke_figures(dark, visible_runs(curves, (k,)), width,
                                        others=visible_runs(curves, tuple(o for o in kinds if o != k)))
                      for k in kinds}
    for row in res["by_kind"].values():
        row["stray_share"] = None  # ink away from one kind's lines may belong to another's
    return res


def format_report(result: dict) -> str:
    """A short human-readable table of a `check` result."""
    rows = [("all", result)] + list(result.get("by_kind", {}).items())
    lines = [f"check at {result['tol_px']:g} px",
             f"{'kind':<12} {'precision':>9} {'recall':>7} {'F1':>6} {'mean px':>8} {'p95 px':>7} {'max px':>7}"]
    def f(x, width, digits):  # None (nothing to measure) as "-"
        return f"{'-':>{width}}" if x is None else f"{x:{width}.{digits}f}"

    for name, r in rows:
        lines.append(f"{name:<12} {f(r['precision'], 9, 3)} {f(r['recall'], 7, 3)} {f(r['f1'], 6, 3)} "
                     f"{f(r['mean_px'], 8, 2)} {f(r['p95_px'], 7, 2)} {f(r['max_px'], 7, 2)}")
    return "\n".join(lines)
