"""Geometric lines on the NURBS themselves: Srf-Node silhouettes, boundaries and creases,
their visibility against a G-buffer, and JSON / SVG output (CONTRACT section 4).

    curves = geometric_lines(scene, camera, size)         # list of Curve
    lines_to_json(curves, size)                            # CONTRACT section 4
    lines_to_svg(curves, size, scene.style, hidden=True)   # vector drawing

Modules: `srfnode` (Gooch 1998 Srf-Node silhouettes), `boundaries` (unshared boundaries, creases),
`intersections` (curves where surfaces cross, on both surfaces), `visibility` (G-buffer depth test safe at silhouettes), `mesh` (Markosian et al. 1997 mesh
silhouettes, a baseline), `svg`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .boundaries import BoundaryModel, build_boundaries, build_junctions, junction_lines, sample_lines
from .intersections import intersection_curves
from .srfnode import SrfNode
from ..errors import InputError
from ..limits import check_lines_memory
from .hlr import RayCaster, exact_visibility, neighbour_pairs, silhouette_project
from .svg import lines_to_svg
from .visibility import visible_points

KINDS = ("silhouette", "boundary", "crease", "intersection")


@dataclass(frozen=True, eq=False)
class Curve:
    """One geometric line: points in order along it.

    kind: 'silhouette' | 'boundary' | 'crease' | 'intersection'; part, surface: 1-based numbers (of the first
    point: a silhouette chained across surfaces keeps every point's surface in `surfaces`);
    uv (n, 2) surface parameters; xyz (n, 3) world; px (n, 2) pixel coordinates (CONTRACT 2);
    visible (n,) bool; closed: the last point joins the first; depth (n,) view depth -z.
    An intersection curve also names the other surface it lies on (`other`, 1-based) and its
    parameters there (`uv_other` (n, 2)).  With exact visibility, `qi` (n,) int is each point's
    quantitative invisibility: the number of surface layers in front of it (0 visible, -1 off the
    image or behind the eye), and `visible` is qi == 0.
    """

    kind: str
    part: int
    surface: int
    uv: np.ndarray
    xyz: np.ndarray
    px: np.ndarray
    visible: np.ndarray
    closed: bool = False
    surfaces: np.ndarray | None = None
    depth: np.ndarray | None = None
    other: int | None = None
    uv_other: np.ndarray | None = None
    qi: np.ndarray | None = None


@dataclass
class LineModel:
    """View-independent precomputation for a scene: Srf-Node data and boundary classification.
    Build once (`LineModel.build(scene, level)`) and reuse across views."""

    srfnode: SrfNode
    boundaries: BoundaryModel
    surfaces: list
    level: object
    intersections: list | None = None  # intersection_curves(scene), computed on first use
    _junctions: list | None = None

    @classmethod
    def build(cls, scene, level=3, tile_cells: int = 4) -> LineModel:
        surfaces = scene.surfaces
        bm = build_boundaries(surfaces)
        return cls(SrfNode(surfaces, level, tile_cells), bm, list(surfaces), level)

    @property
    def junctions(self) -> list:
        """Sampled junction lines (`build_junctions`), computed on first use: only drawn for
        untrimmed scenes without the intersection kind (exact intersection curves replace them)."""
        if self._junctions is None:
            self._junctions = build_junctions(self.surfaces, self.boundaries)
        return self._junctions


def default_level(scene, camera, size, cell_px: float = 6.0, lo: int = 1, hi: int = 7) -> np.ndarray:
    """Per-surface refinement level so that a node cell spans about cell_px pixels in this view
    (each knot span is split into 2**level pieces): short enough chords that the polyline stays
    within ~0.1 px of the curve between its polished points."""
    levels = []
    for s in scene.surfaces:
        (u0, u1), (v0, v1) = s.domain
        nu = max(len(np.unique(s.knots_u[s.degree_u: s.shape[0] + 1])) - 1, 1)
        nv = max(len(np.unique(s.knots_v[s.degree_v: s.shape[1] + 1])) - 1, 1)
        t = np.linspace(0, 1, 9)
        U, V = np.meshgrid(u0 + (u1 - u0) * t, v0 + (v1 - v0) * t, indexing="ij")
        px = camera.project(s.evaluate(U, V), size)
        lu = np.nanmax(np.nansum(np.linalg.norm(np.diff(px, axis=0), axis=-1), axis=0)) / nu
        lv = np.nanmax(np.nansum(np.linalg.norm(np.diff(px, axis=1), axis=-1), axis=1)) / nv
        span_px = max(float(lu), float(lv), 1.0) if np.isfinite(lu) and np.isfinite(lv) else 64.0 * cell_px
        levels.append(int(np.clip(np.ceil(np.log2(span_px / cell_px)), lo, hi)))
    return np.array(levels, int)


def geometric_lines(scene, camera=None, size=(1024, 1024), crease_angle: float = 40.0, polish: bool = True,
                    gbuffer=None, level=None, tol_px: float = 0.1, ctx=None, model: LineModel | None = None,
                    kinds=KINDS, visibility: str = "exact", tess_px: float = 0.5, mesh=None) -> list:
    """Silhouettes (Srf-Node), boundaries, creases and intersection curves of a scene for one
    view, with visibility.

    Parameters
    ----------
    scene : Scene
    camera : Camera, optional
        Defaults to the scene's camera (or its three-quarter view), near/far fitted.
    size : (W, H)
    crease_angle : float
        Degrees: shared boundaries and C0 knot isolines are lines where the surfaces bend more.
    polish : bool
        Move silhouette crossings onto E . n = 0 on the true surface (Illinois secant).
    gbuffer : GBuffer, optional
        For visibility; rendered here (`render_gbuffer`, tessellation 0.5 px) when not given.
    level : int or array, optional
        Refinement level (2**level pieces per knot span); default from the view (~6 px cells).
    tol_px : float
        Polish tolerance in pixels.
    ctx : moderngl.Context, optional
        GL context for the G-buffer.
    model : LineModel, optional
        Precomputed view-independent data (its level wins over `level`).
    kinds : tuple of str
        Which kinds of line to compute.
    visibility : {'exact', 'gbuffer'}
        'exact': ray casting on the NURBS (`hlr`): quantitative invisibility per point, visibility
        changes located to 0.005 px; 'gbuffer': the per-point G-buffer depth test (`visibility`).
    tess_px : float
        Chordal error (pixels) of the tessellation the exact ray casting takes candidates from.
    mesh : Mesh, optional
        That tessellation, when the caller has one of this view (a `Frame`'s mesh), else made here.

    Returns
    -------
    list of Curve

    References
    ----------
    A. Gooch, "Interactive Non-Photorealistic Technical Illustration", MS thesis, Utah 1998, 4.1.
    """
    size = (int(size[0]), int(size[1]))
    check_lines_memory(len(scene.surfaces))
    cam = scene.resolved_camera(size, camera)
    if model is None:
        lv = default_level(scene, cam, size) if level is None else level
        model = LineModel.build(scene, lv)
    surfaces = scene.surfaces
    part_of = scene.part_of_surface()
    raw = []  # (kind, dict)
    trimmed = any(s.trim_loops is not None for s in surfaces)
    if "silhouette" in kinds:
        res = model.srfnode.silhouettes(cam, size, polish=polish, tol_px=tol_px)
        pls = res.polylines
        if trimmed:  # Srf-Node silhouettes only inside the trimmed domains
            pls = [p for pl in pls for p in _keep_inside_trims(surfaces, pl)]
        raw += [("silhouette", pl) for pl in pls]
    if "boundary" in kinds or "crease" in kinds:
        lines = sample_lines(surfaces, model.boundaries, cam, size, crease_angle)
        if trimmed:
            # boundaries come from the trim loops (unshared, or shared at an angle); the untrimmed
            # surfaces' edges lie outside the part.  Knot creases are kept inside the trims.
            lines = [p for ln in lines if ln["kind"] == "crease" for p in _keep_inside_trims(surfaces, ln)]
            lines += _trim_boundary_lines(scene, cam, size, crease_angle)
        elif "intersection" not in kinds:
            # junction lines approximate, as boundaries, the curves where a sunk-in boundary's
            # surface crosses another: with the intersection kind those curves come exact below
            lines += junction_lines(model.junctions, crease_angle)
        for ln in lines:
            if ln["kind"] in kinds:
                if np.ndim(ln["surface"]) == 0:
                    ln["surface"] = np.full(len(ln["xyz"]), ln["surface"], np.int64)
                raw.append((ln["kind"], ln))
    if "intersection" in kinds:
        if model.intersections is None:
            model.intersections = intersection_curves(scene)
        ins = model.intersections
        if trimmed:
            ins = [p for ln in ins for p in _keep_inside_trims(surfaces, ln)]
        for ln in ins:
            sf = np.broadcast_to(np.asarray(ln["surface"], np.int64), (len(ln["xyz"]),)).copy()
            raw.append(("intersection", dict(ln, surface=sf)))
    if not raw:
        return []
    if visibility not in ("exact", "gbuffer"):
        raise InputError(f"visibility must be 'exact' or 'gbuffer', not {visibility!r}")
    if visibility == "exact":
        return _exact_curves(scene, cam, size, model, raw, part_of, tess_px, mesh, trimmed)
    if gbuffer is None:
        from ..gbuffer import render_gbuffer

        gbuffer = render_gbuffer(scene, cam, size, tol_px=0.5, ctx=ctx)
    allxyz = np.concatenate([d["xyz"] for _, d in raw])
    vis = visible_points(allxyz, gbuffer, cam)
    px = cam.project(allxyz, size)
    depth = -cam.to_view(allxyz)[:, 2]
    curves, o = [], 0
    for kind, d in raw:
        n = len(d["xyz"])
        sl = slice(o, o + n)
        o += n
        sf = np.asarray(d["surface"], np.int64)
        curves.append(Curve(kind=kind, part=int(part_of[sf[0]]), surface=int(sf[0]) + 1, uv=d["uv"], xyz=d["xyz"],
                            px=px[sl], visible=vis[sl], closed=bool(d["closed"]), surfaces=sf + 1, depth=depth[sl],
                            other=int(d["other"]) + 1 if "other" in d else None, uv_other=d.get("uv_other")))
    return curves


def _exact_curves(scene, cam, size, model, raw, part_of, tess_px, mesh=None, trimmed=False):
    """Curves with exact visibility: silhouette points put onto E . n = 0 to rounding, every point
    cast against the surfaces, visibility changes bisected (hlr.exact_visibility)."""
    sn = model.srfnode
    sil = [d for kind, d in raw if kind == "silhouette" and len(d["xyz"])]
    if sil:  # every silhouette point at once
        uv, xyz = silhouette_project(sn, cam, np.concatenate([np.asarray(d["surface"], np.int64) for d in sil]),
                                     np.concatenate([d["uv"] for d in sil]))
        cut = np.cumsum([len(d["xyz"]) for d in sil])[:-1]
        for d, u, x in zip(sil, np.split(uv, cut), np.split(xyz, cut)):
            d["uv"], d["xyz"] = u, x
    neighbours = neighbour_pairs(model.boundaries)
    if trimmed:  # faces meeting along their trims too
        from ..trim import trim_neighbours

        neighbours += trim_neighbours(scene)
    caster = RayCaster(scene, cam, size, sn, mesh=mesh, tess_px=tess_px, neighbours=neighbours)
    curves = []
    for kind, d in exact_visibility(raw, caster):
        sf = np.asarray(d["surface"], np.int64)
        q = d["qi"]
        curves.append(Curve(kind=kind, part=int(part_of[sf[0]]), surface=int(sf[0]) + 1, uv=d["uv"], xyz=d["xyz"],
                            px=cam.project(d["xyz"], size), visible=q == 0, closed=bool(d["closed"]),
                            surfaces=sf + 1, depth=-cam.to_view(d["xyz"])[:, 2],
                            other=int(d["other"]) + 1 if "other" in d else None, uv_other=d.get("uv_other"), qi=q))
    return curves


def _keep_inside_trims(surfaces, pl):
    """Split a polyline dict (xyz, uv, surface per point or one int, closed) into its runs inside the
    trimmed domains (gbuffer_npr.trim.inside_trim); untrimmed surfaces keep everything.  An
    intersection curve (with `other`, `uv_other`) must lie inside both surfaces' trims."""
    from ..trim import inside_trim

    n = len(pl["xyz"])
    sf = np.broadcast_to(np.asarray(pl["surface"], np.int64), (n,))
    inside = np.ones(n, bool)
    for k in np.unique(sf):
        s = surfaces[int(k)]
        if s.trim_loops is None:
            continue
        m = sf == k
        inside[m] = inside_trim(s, pl["uv"][m, 0], pl["uv"][m, 1])
    if "other" in pl and surfaces[pl["other"]].trim_loops is not None:
        inside &= inside_trim(surfaces[pl["other"]], pl["uv_other"][:, 0], pl["uv_other"][:, 1])
    if inside.all():
        return [pl]
    m = np.concatenate([[False], inside, [False]]).astype(np.int8)
    starts, ends = np.nonzero(np.diff(m) == 1)[0], np.nonzero(np.diff(m) == -1)[0]
    out = []
    for a, b in zip(starts, ends):
        if b - a >= 2:
            sl = slice(a, b)
            piece = dict(pl, xyz=pl["xyz"][sl], uv=pl["uv"][sl], surface=sf[sl].copy(), closed=False)
            if "uv_other" in pl:
                piece["uv_other"] = pl["uv_other"][sl]
            out.append(piece)
    return out


def _trim_boundary_lines(scene, camera, size, crease_angle: float, seg_px: float = 1.0):
    """Boundary lines from the trim loops (gbuffer_npr.trim.trim_boundary_curves), resampled so
    points are about seg_px apart in the image; same dicts as `sample_lines`."""
    from ..trim import clamp_uv, trim_boundary_curves

    surfaces = scene.surfaces
    out = []
    for i, run, closed in trim_boundary_curves(scene, crease_angle=crease_angle):
        s = surfaces[i]
        uv = clamp_uv(s, np.asarray(run, float))
        px = camera.project(s.evaluate(uv[:, 0], uv[:, 1]), size)
        seg = np.linalg.norm(np.diff(px, axis=0), axis=1)
        seg = np.where(np.isfinite(seg), seg, 1.0)
        k = np.clip(np.ceil(seg / seg_px), 1, 4096).astype(np.int64)
        rep = np.repeat(np.arange(len(seg)), k)
        f = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
        dense = np.vstack([uv[:-1][rep] + (uv[1:][rep] - uv[:-1][rep]) * f[:, None], uv[-1:]])
        dense = clamp_uv(s, dense)
        if closed and len(dense) > 2:
            dense = dense[:-1]
        xyz = s.evaluate(dense[:, 0], dense[:, 1])
        out.append(dict(kind="boundary", surface=i, uv=dense, xyz=xyz, closed=bool(closed)))
    return out


def lines_to_json(curves, size) -> dict:
    """The CONTRACT section 4 object: {"image_size": [W, H], "curves": [...]}.

    Each curve has kind, part, surface, uv, xyz, px, visible, plus "closed" (the last point joins
    the first) and, for a silhouette chained across surfaces, "surfaces" (one number per point);
    an intersection curve adds "other_surface" (the second surface it lies on) and "other_uv";
    with exact visibility every curve adds "qi" (per point: surface layers in front, -1 unseen).
    """
    out = []
    for c in curves:
        d = {"kind": c.kind, "part": int(c.part), "surface": int(c.surface),
             "uv": np.asarray(c.uv, float).round(12).tolist(), "xyz": np.asarray(c.xyz, float).tolist(),
             "px": np.asarray(c.px, float).round(6).tolist(), "visible": [bool(x) for x in c.visible],
             "closed": bool(c.closed)}
        if c.surfaces is not None and np.any(c.surfaces != c.surface):
            d["surfaces"] = [int(x) for x in c.surfaces]
        if c.other is not None:
            d["other_surface"] = int(c.other)
            d["other_uv"] = np.asarray(c.uv_other, float).round(12).tolist()
        if c.qi is not None:
            d["qi"] = [int(x) for x in c.qi]
        out.append(d)
    return {"image_size": [int(size[0]), int(size[1])], "curves": out}


__all__ = [
    "KINDS",
    "Curve",
    "LineModel",
    "SrfNode",
    "default_level",
    "geometric_lines",
    "intersection_curves",
    "lines_to_json",
    "lines_to_svg",
    "visible_points",
]
