"""STEP (and IGES, as a second reader) through OpenCascade's Python bindings (the `cad` extra).

``pip install "gbuffer-npr[cad]"`` installs `cadquery-ocp-novtk` (OCP, Apache-2.0 bindings to
OpenCascade, LGPL-2.1 with exception).  Every face of the B-rep is converted to its B-spline
form: B-spline, Bezier and plane faces by GeomConvert on their own parameters, the others
(analytic and swept surfaces, whose B-splines are parametrised otherwise) through
BRepBuilderAPI_NurbsConvert, which recomputes their pcurves; its parameter-space trimming
loops are the pcurves of its wires (BRep_Tool.CurveOnSurface, edges in wire order with their
orientation), sampled adaptively (GCPnts_QuasiUniformDeflection) to uv polylines.  A face
whose orientation is REVERSED gets its u and v swapped, so that S_u x S_v is the face's outward
normal as in the file.  Coordinates are in millimetres (OpenCascade's default unit).

Without the extra, `load_step` raises InputError with the install line.
"""
from __future__ import annotations

import math
import re
import warnings

import numpy as np

from ..errors import InputError
from ..nurbs import NurbsSurface
from ..scene import Material, Part, Scene
from .common import TRIM_TOL, Piece, arc_piece, close, orient, sample_each

INSTALL = 'pip install "gbuffer-npr[cad]"   (or: pip install cadquery-ocp-novtk)'


class OccWarning(UserWarning):
    """A face OpenCascade could not convert (named in the message)."""


def have_occ() -> bool:
    """Whether OpenCascade's bindings (OCP) can be imported."""
    try:
        import OCP.STEPControl  # noqa: F401
    except ImportError:
        return False
    return True


def _need_occ(path: str):
    if not have_occ():
        raise InputError(f"{path}: reading STEP needs OpenCascade, the optional 'cad' extra: {INSTALL}")


def read_shape(path: str):
    """The OpenCascade TopoDS_Shape of a STEP or IGES file (InputError when it cannot be read)."""
    _need_occ(path)
    import os

    from OCP.IFSelect import IFSelect_RetDone
    from OCP.IGESControl import IGESControl_Reader
    from OCP.STEPControl import STEPControl_Reader

    if not os.path.exists(path):
        raise InputError(f"{path}: no such file")
    ext = os.path.splitext(path)[1].lower()
    _quiet()
    reader = IGESControl_Reader() if ext in (".igs", ".iges") else STEPControl_Reader()
    status = reader.ReadFile(path)
    if status != IFSelect_RetDone:
        raise InputError(f"{path}: OpenCascade could not read the file ({_status_name(status)}): "
                         f"{_first_fail_message(reader) or 'syntax error or truncated file'}")
    n = reader.TransferRoots()
    shape = reader.OneShape()
    if n == 0 or shape is None or shape.IsNull():
        raise InputError(f"{path}: OpenCascade found no shape to transfer (no faces, or broken references): "
                         f"{_first_fail_message(reader) or 'empty model'}")
    return shape


def _quiet():
    """OpenCascade's default messenger prints progress on stdout: keep only failures."""
    from OCP.Message import Message, Message_Gravity

    printers = Message.DefaultMessenger_s().Printers()
    for k in range(1, printers.Size() + 1):
        printers.Value(k).SetTraceLevel(Message_Gravity.Message_Fail)


def _status_name(status) -> str:
    return str(status).split(".")[-1]


def _first_fail_message(reader) -> str:
    """The first check message of the model (names the entity and the problem), if any."""
    try:
        model = reader.WS().Model()
        checks = model.GlobalCheck()
        if checks.HasFailed() or checks.HasWarnings():
            msgs = []
            for i in range(1, checks.NbFails() + 1):
                msgs.append(checks.CFail(i).ToCString())
            for i in range(1, min(checks.NbWarnings(), 3) + 1):
                msgs.append(checks.CWarning(i).ToCString())
            return "; ".join(msgs[:3])
    except Exception:  # noqa: BLE001 - diagnostics only
        return ""
    return ""


def faces(shape):
    """The faces of a shape, in exploration order."""
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    out = []
    ex = TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        out.append(TopoDS.Face(ex.Current()))
        ex.Next()
    return out


def _bspline(face):
    """The face's surface as a Geom_BSplineSurface (a plane: the bilinear patch over the face's
    uv box, its parameters those of the plane)."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepTools import BRepTools
    from OCP.Geom import Geom_Plane, Geom_RectangularTrimmedSurface
    from OCP.GeomConvert import GeomConvert

    surf = BRep_Tool.Surface_s(face)
    if isinstance(surf, Geom_Plane):
        u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
        pad = 1e-9 * max(u1 - u0, v1 - v0, 1e-300) if not (u1 > u0 and v1 > v0) else 0.0
        surf = Geom_RectangularTrimmedSurface(surf, u0 - pad, u1 + pad, v0 - pad, v1 + pad)
    return GeomConvert.SurfaceToBSplineSurface_s(surf)


def _keeps_parameters(face) -> bool:
    """Whether the face's surface converts to a B-spline with its own parameters (B-spline,
    Bezier and plane faces), so that its pcurves apply as they are and BRepBuilderAPI_NurbsConvert
    (which recomputes every edge) is not needed."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_SurfaceType as T

    return BRepAdaptor_Surface(face, False).GetType() in (T.GeomAbs_BSplineSurface, T.GeomAbs_BezierSurface,
                                                          T.GeomAbs_Plane)


def segment_to_face(bs, face):
    """The B-spline cut to the face's uv box (Geom_BSplineSurface.Segment: the same surface on a
    sub-domain, with a control net that hugs the face, so scene bounds frame the part)."""
    from OCP.BRepTools import BRepTools

    bs = _as_bs(bs.Copy())
    if bs.IsUPeriodic():
        bs.SetUNotPeriodic()
    if bs.IsVPeriodic():
        bs.SetVNotPeriodic()
    u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
    a0, a1, b0, b1 = bs.Bounds()
    pu, pv = 1e-3 * (a1 - a0), 1e-3 * (b1 - b0)
    u0, u1 = max(a0, u0 - pu), min(a1, u1 + pu)
    v0, v1 = max(b0, v0 - pv), min(b1, v1 + pv)
    if u1 > u0 and v1 > v0 and (u1 - u0 < 0.98 * (a1 - a0) or v1 - v0 < 0.98 * (b1 - b0)):
        bs.Segment(u0, u1, v0, v1)
    return bs


def analytic_arrays(face):
    """A cylinder, cone, sphere or torus face as an exact rational NURBS surface on its uv box:
    (degree_u, degree_v, knots_u, knots_v, poles (nu, nv, 3), weights (nu, nv), uvmap), or None
    for other surfaces.  OpenCascade's u is the angle about the axis: rational quadratic arcs
    of at most a quarter turn, their knots in radians (Piegl & Tiller A7.1); v runs along the
    generatrix, a line (cylinder, cone) or an arc in radians (sphere, torus), swept about the
    axis (P&T A8.1).  uvmap takes OpenCascade's (u, v) to these parameters (within an arc,
    tan(theta / 2) is linear in its parameter), so the face's own pcurves bound it and no edge
    is recomputed."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepTools import BRepTools
    from OCP.GeomAbs import GeomAbs_SurfaceType as T

    ad = BRepAdaptor_Surface(face, False)
    typ = ad.GetType()
    if typ not in (T.GeomAbs_Cylinder, T.GeomAbs_Cone, T.GeomAbs_Sphere, T.GeomAbs_Torus):
        return None
    u0, u1, v0, v1 = BRepTools.UVBounds_s(face)
    if not (u1 > u0 and v1 > v0):
        return None
    ex, ez = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    if typ in (T.GeomAbs_Cylinder, T.GeomAbs_Cone):
        g = ad.Cylinder() if typ == T.GeomAbs_Cylinder else ad.Cone()
        r, sa = (g.Radius(), 0.0) if typ == T.GeomAbs_Cylinder else (g.RefRadius(), g.SemiAngle())
        ends = np.array([(r + v * math.sin(sa)) * ex + v * math.cos(sa) * ez for v in (v0, v1)])
        gen = Piece(1, np.array([v0, v0, v1, v1]), ends, np.ones(2), v0, v1)
    elif typ == T.GeomAbs_Sphere:
        g = ad.Sphere()
        gen = arc_piece(np.zeros(3), ex, ez, g.Radius(), v0, v1)
    else:
        g = ad.Torus()
        gen = arc_piece(g.MajorRadius() * ex, ex, ez, g.MinorRadius(), v0, v1)
    ax = g.Position()
    O, X, Y, Z = (np.array(a.Coord()) for a in (ax.Location(), ax.XDirection(), ax.YDirection(), ax.Direction()))
    arc = arc_piece(np.zeros(3), ex, np.array([0.0, 1.0, 0.0]), 1.0, u0, u1)
    c, s = arc.points[:, 0], arc.points[:, 1]  # the unit arc's poles (1 / w radii at the odd ones)
    x, z = gen.points[:, 0], gen.points[:, 2]
    P = O + (c[:, None, None] * X + s[:, None, None] * Y) * x[None, :, None] + z[None, :, None] * Z
    W = arc.weights[:, None] * gen.weights[None, :]
    gmap = gen.remap

    def uvmap(u, v):
        return arc.remap(u), (gmap(v) if gmap else np.asarray(v, dtype=np.float64))
    return 2, gen.degree, arc.knots, gen.knots, P, W, uvmap


def _mapped(pts: np.ndarray, uvmap, step: float = math.pi / 32) -> np.ndarray:
    """A pcurve's uv polyline taken through an analytic face's `uvmap`; its segments that move in
    both parameters split first into steps of at most `step` (radians), so the polyline follows
    the curve through the map (a helix's straight pcurve is no straight line in the arcs'
    parameters)."""
    d = np.abs(np.diff(pts, axis=0))
    k = np.where((d[:, 0] > 1e-12) & (d[:, 1] > 1e-12), np.ceil(d.max(axis=1) / step), 1).astype(np.int64)
    k = np.maximum(k, 1)
    rep = np.repeat(np.arange(len(k)), k)
    f = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
    pts = np.vstack([pts[:-1][rep] + (pts[1:][rep] - pts[:-1][rep]) * f[:, None], pts[-1:]])
    u, v = uvmap(pts[:, 0], pts[:, 1])
    return np.stack([u, v], -1)


def bspline_arrays(bs):
    """(degree_u, degree_v, knots_u, knots_v, poles (nu, nv, 3), weights (nu, nv)) of a
    Geom_BSplineSurface, made non-periodic (a periodic B-spline is the same surface with its
    knots unwrapped)."""
    if bs.IsUPeriodic():
        bs = bs.Copy()
        bs = _as_bs(bs)
        bs.SetUNotPeriodic()
    if bs.IsVPeriodic():
        bs = _as_bs(bs.Copy())
        bs.SetVNotPeriodic()
    nu, nv = bs.NbUPoles(), bs.NbVPoles()
    P = np.empty((nu, nv, 3))
    W = np.ones((nu, nv))
    rational = bs.IsURational() or bs.IsVRational()
    for i in range(nu):  # OCP exposes poles one at a time; this is the loader boundary
        for j in range(nv):
            p = bs.Pole(i + 1, j + 1)
            P[i, j] = (p.X(), p.Y(), p.Z())
            if rational:
                W[i, j] = bs.Weight(i + 1, j + 1)
    ku = np.array([bs.UKnot(k) for k in range(1, bs.NbUKnots() + 1) for _ in range(bs.UMultiplicity(k))])
    kv = np.array([bs.VKnot(k) for k in range(1, bs.NbVKnots() + 1) for _ in range(bs.VMultiplicity(k))])
    return bs.UDegree(), bs.VDegree(), ku, kv, P, W


def _as_bs(geom):
    from OCP.Geom import Geom_BSplineSurface

    return geom if isinstance(geom, Geom_BSplineSurface) else Geom_BSplineSurface.DownCast(geom)


def _pcurve(edge, face, tol):
    """An edge's pcurve on the face, to be sampled: (NURBS Piece, None, reversed) or, where
    OpenCascade cannot convert it, (None, uv points from its own sampler, reversed); None when
    the edge has none on this face.  reversed: the edge runs against its pcurve in the wire."""
    from OCP.BRep import BRep_Tool
    from OCP.GCPnts import GCPnts_QuasiUniformDeflection
    from OCP.Geom2dAdaptor import Geom2dAdaptor_Curve
    from OCP.TopAbs import TopAbs_REVERSED

    c2d = BRep_Tool.CurveOnSurface_s(edge, face, 0.0, 0.0)
    if c2d is None:
        return None
    t0, t1 = BRep_Tool.Range_s(edge, face)
    if not t1 > t0:
        return None
    rev = edge.Orientation() == TopAbs_REVERSED
    piece = _bspline_piece_2d(c2d, t0, t1)
    if piece is not None:  # sampled in numpy (`sample_each`), to the same deflection
        return piece, None, rev
    ad = Geom2dAdaptor_Curve(c2d, t0, t1)
    sampler = GCPnts_QuasiUniformDeflection(ad, tol, t0, t1)
    if sampler.IsDone() and sampler.NbPoints() >= 2:
        ts = [sampler.Parameter(k) for k in range(1, sampler.NbPoints() + 1)]
    else:
        ts = list(np.linspace(t0, t1, 65))
    return None, np.array([(q.X(), q.Y()) for q in (c2d.Value(t) for t in ts)]), rev


def _bspline_piece_2d(c2d, t0, t1):
    """The pcurve over [t0, t1] as a NURBS Piece (z = 0), or None when OpenCascade cannot convert it."""
    from OCP.Geom2d import Geom2d_BSplineCurve, Geom2d_TrimmedCurve
    from OCP.Geom2dConvert import Geom2dConvert

    try:
        bs = Geom2dConvert.CurveToBSplineCurve_s(Geom2d_TrimmedCurve(c2d, t0, t1))
        bs = bs if isinstance(bs, Geom2d_BSplineCurve) else Geom2d_BSplineCurve.DownCast(bs)
        if bs is None:
            return None
        if bs.IsPeriodic():
            bs = Geom2d_BSplineCurve.DownCast(bs.Copy())
            bs.SetNotPeriodic()
        n = bs.NbPoles()
        P = np.zeros((n, 3))
        W = np.ones(n)
        for i in range(n):  # OCP gives poles one at a time (the loader boundary)
            q = bs.Pole(i + 1)
            P[i, 0], P[i, 1] = q.X(), q.Y()
            W[i] = bs.Weight(i + 1)
        knots = np.array([bs.Knot(k) for k in range(1, bs.NbKnots() + 1) for _ in range(bs.Multiplicity(k))])
        return Piece(bs.Degree(), knots, P, W, bs.FirstParameter(), bs.LastParameter())
    except Exception:  # noqa: BLE001 - OCC raises its own Standard_Failure types
        return None


def faces_loops(items: list) -> list:
    """Closed uv polylines of the wires of many faces, items (face, domain, uvmap): per face its
    loops, outer first (counter-clockwise), holes clockwise, in the parameters `uvmap` gives
    (an analytic face's, `analytic_arrays`) when given; None for a face with no loop; the
    exception itself for a face OpenCascade failed on.  The pcurves (edges in wire order, with
    their orientation) of all faces are sampled in one `sample_each` pass, each to 1/4 of
    TRIM_TOL of its face's domain diagonal."""
    from OCP.BRepTools import BRepTools, BRepTools_WireExplorer
    from OCP.TopAbs import TopAbs_WIRE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    recs, pieces, tols = [], [], []
    for face, ((u0, u1), (v0, v1)), uvmap in items:
        tol = TRIM_TOL * math.hypot(u1 - u0, v1 - v0) * 0.25
        n0 = len(pieces)
        try:
            outer = BRepTools.OuterWire_s(face)
            wires = []
            ex = TopExp_Explorer(face, TopAbs_WIRE)
            while ex.More():
                w = TopoDS.Wire(ex.Current())
                edges = []
                we = BRepTools_WireExplorer(w, face)
                while we.More():
                    r = _pcurve(we.Current(), face, tol)
                    if r is not None:
                        piece, pts, rev = r
                        if piece is not None:
                            edges.append((len(pieces), rev))
                            pieces.append(piece)
                            tols.append(tol)
                        else:
                            edges.append((pts, rev))
                    we.Next()
                wires.append((w.IsSame(outer), edges))
                ex.Next()
        except Exception as e:  # noqa: BLE001 - OCC raises its own Standard_Failure types
            del pieces[n0:], tols[n0:]
            recs.append(e)
            continue
        recs.append((tol, uvmap, wires))
    samples = sample_each(pieces, tols, dims=2)
    out = []
    for rec in recs:
        if isinstance(rec, Exception):
            out.append(rec)
            continue
        tol, uvmap, wires = rec
        loops = []
        for is_outer, edges in wires:
            chunks = []
            for e, rev in edges:
                pts = samples[e] if isinstance(e, int) else e
                pts = pts[::-1] if rev else pts
                if len(pts) and uvmap is not None:
                    pts = _mapped(pts, uvmap)
                if len(pts):
                    if chunks and np.allclose(chunks[-1][-1], pts[0], atol=tol):
                        pts = pts[1:]
                    chunks.append(pts)
            lp = close(np.concatenate(chunks)) if chunks else None
            if lp is not None and len(lp) >= 4:
                if is_outer:
                    loops.insert(0, lp)
                else:
                    loops.append(lp)
        out.append([orient(lp, ccw=(k == 0)) for k, lp in enumerate(loops)] if loops else None)
    return out


def face_loops(face, domain, uvmap=None):
    """Closed uv polylines of one face's wires (`faces_loops`); None when it has none."""
    res = faces_loops([(face, domain, uvmap)])[0]
    if isinstance(res, Exception):
        raise res
    return res


def shape_to_scene(shape, path: str, convert: bool = True) -> Scene:
    """Every face as a trimmed NurbsSurface in one part (faces that carry only triangles as
    triangle surfaces, see `triangle_surfaces`).

    Parameters
    ----------
    shape : TopoDS_Shape
    path : str
        For messages and `Scene.source`.
    convert : bool
        Run BRepBuilderAPI_NurbsConvert over the faces first (pcurves follow).
    """
    bad, notes = [], []
    surfaces = shape_surfaces(shape, path, convert, bad, notes, 0)
    _warn(path, bad, notes)
    if not surfaces:
        raise InputError(f"{path}: no faces could be converted to B-spline surfaces")
    scene = Scene(parts=[Part(name="part 1", surfaces=surfaces, material=Material())], source=path)
    scene.units = "mm"
    return scene


def _warn(path, bad, notes):
    if bad:
        warnings.warn(f"{path}: {len(bad)} faces not converted: " + " | ".join(bad[:5]), OccWarning, stacklevel=3)
    for n in notes:
        warnings.warn(f"{path}: {n}", OccWarning, stacklevel=3)


#: most triangles of tessellated faces drawn (each is one surface of the scene)
MAX_TESSELLATED_TRIANGLES = 20000


def shape_surfaces(shape, path: str, convert: bool, bad: list, notes: list, first: int,
                   colours: list | None = None) -> list:
    """The faces of a shape as NurbsSurfaces (see shape_to_scene); problems appended to `bad`
    (one per face, naming it) and `notes`; `first` numbers the faces in messages; `colours`, in
    `faces(shape)` order, become the surfaces' own colours (`NurbsSurface.color`)."""
    from OCP.BRep import BRep_Builder, BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert
    from OCP.TopAbs import TopAbs_REVERSED
    from OCP.TopoDS import TopoDS_Compound

    all_faces = faces(shape)
    geometric = [f for f in all_faces if BRep_Tool.Surface_s(f) is not None]
    # each geometric face's own colour, in the order converted below
    own = [c for f, c in zip(all_faces, colours) if BRep_Tool.Surface_s(f) is not None] if colours else None
    tessellated = [(k, f) for k, f in enumerate(all_faces) if BRep_Tool.Surface_s(f) is None]
    surfaces = []
    if tessellated:
        surfaces += triangle_surfaces(tessellated, path, bad, notes, first)
        if geometric:  # convert the faces with a surface only (NurbsConvert needs one on every face)
            comp = TopoDS_Compound()
            builder = BRep_Builder()
            builder.MakeCompound(comp)
            for f in geometric:
                builder.Add(comp, f)
            shape = comp
    if not geometric:
        return surfaces
    todo = faces(shape)
    built = [None] * len(todo)  # analytic faces' NURBS arrays and uv maps
    if convert:  # the faces whose surfaces change parameters as B-splines, with their pcurves
        from OCP.TopAbs import TopAbs
        from OCP.TopoDS import TopoDS

        need = []
        for k, f in enumerate(todo):
            if not _keeps_parameters(f):
                try:
                    built[k] = analytic_arrays(f)
                except Exception:  # noqa: BLE001 - OCC's Standard_Failure: NurbsConvert will try
                    built[k] = None
                if built[k] is None:
                    need.append(k)
        if need:
            comp = TopoDS_Compound()
            builder = BRep_Builder()
            builder.MakeCompound(comp)
            for k in need:
                builder.Add(comp, todo[k])
            conv = BRepBuilderAPI_NurbsConvert(comp, True)
            for k in need:  # the modified face comes FORWARD: the original's orientation composed on it
                m = TopoDS.Face(conv.ModifiedShape(todo[k]))
                todo[k] = TopoDS.Face(m.Oriented(TopAbs.Compose_s(todo[k].Orientation(), m.Orientation())))
    pending = []  # (where, face, surface, its arrays, uvmap)
    for k, face in enumerate(todo):
        where = f"{path}, face {first + k + 1}"
        if BRep_Tool.Surface_s(face) is None:
            bad.append(f"{where}: no surface")
            continue
        try:
            if built[k] is not None:
                p, q, ku, kv, P, W, uvmap = built[k]
            else:
                (p, q, ku, kv, P, W), uvmap = bspline_arrays(segment_to_face(_bspline(face), face)), None
            s = NurbsSurface(p, q, ku, kv, P, W, where=where)
        except InputError as e:
            bad.append(str(e))
            continue
        except Exception as e:  # noqa: BLE001 - OCC raises its own Standard_Failure types
            bad.append(f"{where}: {type(e).__name__} {e}")
            continue
        pending.append((where, face, s, (p, q, ku, kv, P, W), uvmap, own[k] if own else None))
    for (where, face, s, (p, q, ku, kv, P, W), _, colour), res in zip(
            pending, faces_loops([(face, s.domain, uvmap) for _, face, s, _, uvmap, _ in pending])):
        if isinstance(res, Exception):
            bad.append(f"{where}: {type(res).__name__} {res}")
            continue
        loops = _into_domain(res, s) if res else None
        if face.Orientation() == TopAbs_REVERSED:  # swap u and v: S_u x S_v becomes the face normal
            s = NurbsSurface(q, p, kv, ku, P.transpose(1, 0, 2), W.T, where=where)
            if loops:
                loops = [orient(lp[:, ::-1].copy(), ccw=(i == 0)) for i, lp in enumerate(loops)]
        s.trim_loops = loops
        s.color = colour
        surfaces.append(s)
    return surfaces


def triangle_surfaces(tessellated, path: str, bad: list, notes: list, first: int) -> list:
    """Faces that carry only triangles (AP242 TRIANGULATED_FACE, COMPLEX_TRIANGULATED_FACE...):
    each triangle (a, b, c) the flat parallelogram patch a + u (b - a) + v (c - a) (bilinear
    with no twist, so the tessellator needs no more than its corners) trimmed to u + v <= 1:
    the triangle itself, S_u x S_v along (b - a) x (c - a).  More than
    MAX_TESSELLATED_TRIANGLES in all: those faces are skipped with a warning naming them."""
    from OCP.BRep import BRep_Tool
    from OCP.TopAbs import TopAbs_REVERSED
    from OCP.TopLoc import TopLoc_Location

    meshes, total = [], 0
    for k, face in tessellated:
        loc = TopLoc_Location()
        tri = BRep_Tool.Triangulation_s(face, loc)
        if tri is None or tri.NbTriangles() == 0:
            bad.append(f"{path}, face {first + k + 1}: neither a surface nor triangles")
            continue
        trsf = loc.Transformation()
        n = tri.NbNodes()
        P = np.empty((n, 3))
        for i in range(n):  # OCP gives nodes one at a time (the loader boundary)
            q = tri.Node(i + 1).Transformed(trsf)
            P[i] = (q.X(), q.Y(), q.Z())
        T = np.array([tri.Triangle(i + 1).Get() for i in range(tri.NbTriangles())], np.int64) - 1
        if T.min() < 0 or T.max() >= n:
            # some writers index the model's whole coordinate list instead of the face's points
            # (which OpenCascade keeps): read the indices by rank, orient by the stored normals
            used, T = np.unique(T, return_inverse=True)
            T = T.reshape(-1, 3)
            if len(used) != n:
                bad.append(f"{path}, face {first + k + 1} (tessellated): triangle indices do not match its {n} points")
                continue
            notes.append(f"face {first + k + 1} (tessellated): triangle indices beyond its {n} points, read by rank")
        if tri.HasNormals():  # the file's normals say which side faces out
            N = np.array([tri.Normal(i + 1).Coord() for i in range(n)])
            fn = np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]])
            flip = np.einsum("ij,ij->i", fn, N[T].sum(axis=1)) < 0
            T[flip] = T[flip][:, [0, 2, 1]]
        elif face.Orientation() == TopAbs_REVERSED:
            T = T[:, [0, 2, 1]]
        meshes.append((k, P, T))
        total += len(T)
    if total > MAX_TESSELLATED_TRIANGLES:
        names = ", ".join(str(first + k + 1) for k, _, _ in meshes[:10])
        notes.append(f"{len(meshes)} tessellated faces ({total} triangles, more than "
                     f"{MAX_TESSELLATED_TRIANGLES}) not drawn: faces {names}")
        return []
    out = []
    for k, P, T in meshes:
        a, b, c = P[T[:, 0]], P[T[:, 1]], P[T[:, 2]]
        area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
        keep = area2 > 1e-12 * max(float(np.ptp(P, axis=0).max()) ** 2, 1e-300)
        tri_loop = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
        for j in np.nonzero(keep)[0]:
            net = np.array([[a[j], c[j]], [b[j], b[j] + c[j] - a[j]]])
            s = NurbsSurface(1, 1, [0, 0, 1, 1], [0, 0, 1, 1], net,
                             where=f"{path}, face {first + k + 1} (tessellated), triangle {j + 1}")
            s.trim_loops = [tri_loop.copy()]
            out.append(s)
    return out


def _into_domain(loops, s):
    """Shift loops of a periodic surface by whole periods so they fall in the knot domain."""
    (u0, u1), (v0, v1) = s.domain
    out = []
    for lp in loops:
        c = lp.mean(0)
        du = u1 - u0
        dv = v1 - v0
        su = -math.floor((c[0] - u0) / du) * du if not (u0 - 1e-9 * du <= c[0] <= u1 + 1e-9 * du) else 0.0
        sv = -math.floor((c[1] - v0) / dv) * dv if not (v0 - 1e-9 * dv <= c[1] <= v1 + 1e-9 * dv) else 0.0
        out.append(lp + np.array([su, sv]))
    return out


#: a Part 21 comment (/* ... */, possibly over lines) or a string (where /* is text)
_COMMENT_OR_STRING = re.compile(r"/\*.*?\*/|'(?:[^']|'')*'", re.S)


def _blank_comment(m) -> str:
    """A comment turned into blanks (its newlines kept, so line numbers stay); strings as they are."""
    t = m.group(0)
    return t if t.startswith("'") else re.sub(r"[^\n]", " ", t)


_INSTANCE = re.compile(r"^\s*#(\d+)\s*=\s*(\(?\s*[A-Za-z_0-9]*)")
_STRING = re.compile(r"'(?:[^']|'')*'")


def check_step_text(path: str) -> None:
    """Lexical checks of a STEP Part 21 file before OpenCascade sees it, so bad input names the
    instance and the line: truncation, references to undefined instances (wrong pointers), and
    B-spline knot multiplicities that do not match the pole count (bad counts)."""
    try:
        with open(path, "rb") as fh:
            text = fh.read().decode("latin-1")
    except OSError as e:
        raise InputError(f"{path}: cannot read ({e.strerror})") from None
    text = _COMMENT_OR_STRING.sub(_blank_comment, text)
    lines = text.splitlines()
    if not lines or not lines[0].strip().upper().startswith("ISO-10303-21"):
        raise InputError(f"{path}, line 1: not a STEP file (no ISO-10303-21 header)")
    records, cur = [], None  # (id, type, first line, text)
    in_data = False
    for n, ln in enumerate(lines, 1):
        st = ln.strip()
        if not in_data:
            in_data = st.upper() == "DATA;"
            continue
        if cur is None:
            if st.upper() == "ENDSEC;":
                in_data = False
                continue
            m = _INSTANCE.match(ln)
            if not m:
                if st:
                    raise InputError(f"{path}, line {n}: expected an instance '#n = ...;', got {st[:40]!r}")
                continue
            cur = [int(m.group(1)), m.group(2).strip("( ") or "(complex)", n, ln]
        else:
            cur[3] += ln
        if _STRING.sub("", cur[3]).rstrip().endswith(";"):
            records.append(tuple(cur))
            cur = None
    if cur is not None:
        raise InputError(f"{path}, #{cur[0]} ({cur[1]}), line {cur[2]}: record not terminated by ';' "
                         "(the file is truncated)")
    if not any(ln.strip().upper().startswith("END-ISO-10303-21") for ln in lines[-3:]):
        last = records[-1] if records else (0, "none", len(lines), "")
        raise InputError(f"{path}, #{last[0]} ({last[1]}), line {last[2]}: no END-ISO-10303-21 after it "
                         "(the file is truncated)")
    ids = {r[0] for r in records}
    for rid, typ, n, body in records:
        b = _STRING.sub("''", body.split("=", 1)[1])
        for ref in re.findall(r"#(\d+)", b):
            if int(ref) not in ids:
                raise InputError(f"{path}, #{rid} ({typ}), line {n}: refers to #{ref}, which is not defined "
                                 "(wrong pointer)")
        if "B_SPLINE_SURFACE_WITH_KNOTS" in b or "B_SPLINE_CURVE_WITH_KNOTS" in b:
            _check_bspline_counts(path, rid, typ, n, b)


def _check_bspline_counts(path, rid, typ, n, body):
    """sum(multiplicities) == poles + degree + 1 in each direction."""
    def lists(s):  # top-level (...) groups of a parameter string, as raw strings
        out, depth, start = [], 0, None
        for i, c in enumerate(s):
            if c == "(":
                depth += 1
                if depth == 1:
                    start = i
            elif c == ")":
                depth -= 1
                if depth == 0:
                    out.append(s[start + 1: i])
        return out

    def args(name):
        k = body.find(name + "(")
        if k < 0:
            return None
        return lists(body[k + len(name):])[0]

    where = f"{path}, #{rid} ({typ}), line {n}"
    surf = "B_SPLINE_SURFACE" in body
    base = args("B_SPLINE_SURFACE" if surf else "B_SPLINE_CURVE")
    knots = args("B_SPLINE_SURFACE_WITH_KNOTS" if surf else "B_SPLINE_CURVE_WITH_KNOTS")
    if knots is None:
        return
    k0 = 0  # index of the first multiplicity list among knots' groups
    if base is None:  # simple form: one record holds degree, poles and knots
        base, k0 = knots, 1
    try:
        head = [t.strip() for t in base.split(",")]
        if surf:
            if head[0].startswith("'"):
                head = head[1:]
            p, q = int(head[0]), int(head[1])
            rows = lists(lists(base)[0]) if lists(base) else []
            nu, nv = len(rows), len(rows[0].split(",")) if rows else 0
            groups = lists(knots)
            mu = [int(x) for x in groups[k0].split(",")]
            mv = [int(x) for x in groups[k0 + 1].split(",")]
            for d, deg, npole, mult in (("u", p, nu, mu), ("v", q, nv, mv)):
                if sum(mult) != npole + deg + 1:
                    raise InputError(f"{where}: {d} knot multiplicities sum to {sum(mult)}, want poles {npole} + "
                                     f"degree {deg} + 1 = {npole + deg + 1} (bad count)")
        else:
            if head[0].startswith("'"):
                head = head[1:]
            p = int(head[0])
            npole = len(lists(base)[0].split(","))
            mult = [int(x) for x in lists(knots)[k0].split(",")]
            if sum(mult) != npole + p + 1:
                raise InputError(f"{where}: knot multiplicities sum to {sum(mult)}, want poles {npole} + degree {p} "
                                 f"+ 1 = {npole + p + 1} (bad count)")
    except InputError:
        raise
    except (ValueError, IndexError):
        raise InputError(f"{where}: malformed B-spline parameters") from None


def load_step(path: str) -> Scene:
    """Load a STEP (.step/.stp) or IGES file through OpenCascade (the `cad` extra).

    Parameters
    ----------
    path : str

    Returns
    -------
    Scene
        STEP: one part per solid of every assembly instance (`read_parts`), with its name and
        colour; IGES (and STEP without an assembly structure): one part.  Every face a
        NurbsSurface with `trim_loops` from its pcurves, in millimetres.

    Raises
    ------
    InputError
        Without the extra (naming the pip install line), or when OpenCascade cannot read the file.
    """
    _need_occ(path)
    import os

    if not os.path.exists(path):
        raise InputError(f"{path}: no such file")
    if os.path.splitext(path)[1].lower() in (".step", ".stp"):
        check_step_text(path)
        parts = read_parts(path)
        if parts:
            return parts_to_scene(parts, path)
    shape = read_shape(path)
    return shape_to_scene(shape, path)


def read_parts(path: str) -> list:
    """The parts of a STEP file through OpenCascade's XCAF document (STEPCAFControl_Reader):
    [(name, located shape, colour (r, g, b) or None, face colours or None)], one per solid of
    every instance in the assembly tree (locations composed from the root down), named by the
    instance path.  A colour is the first found of the instance's, its product's, or the one most
    of its faces' styled items give (the part's material); the face colours are each face's own
    (`_face_colours`), which its surface keeps over the part's.  Empty when the file has no assembly structure to read
    (the caller falls back to `read_shape`)."""
    from OCP.IFSelect import IFSelect_RetDone
    from OCP.STEPCAFControl import STEPCAFControl_Reader
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopLoc import TopLoc_Location
    from OCP.XCAFApp import XCAFApp_Application
    from OCP.XCAFDoc import XCAFDoc_DocumentTool

    _quiet()
    try:
        doc = TDocStd_Document(TCollection_ExtendedString("MDTV-XCAF"))
        XCAFApp_Application.GetApplication_s().InitDocument(doc)
        reader = STEPCAFControl_Reader()
        reader.SetColorMode(True)
        reader.SetNameMode(True)
        if reader.ReadFile(path) != IFSelect_RetDone or not reader.Transfer(doc):
            return []
        st = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
        ct = XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
    except Exception:  # noqa: BLE001 - no XCAF: the plain reader reports what is wrong
        return []
    from OCP.collections import Sequence_TDF_Label

    free = Sequence_TDF_Label()
    st.GetFreeShapes(free)
    out = []
    for i in range(1, free.Length() + 1):
        _walk(st, ct, free.Value(i), TopLoc_Location(), [], None, out, 0)
    return out


def _label_name(label) -> str | None:
    from OCP.TDataStd import TDataStd_Name

    a = TDataStd_Name()
    if label.FindAttribute(TDataStd_Name.GetID_s(), a):
        name = a.Get().ToExtString().strip()
        return name or None
    return None


def _label_colour(ct, label) -> tuple | None:
    from OCP.Quantity import Quantity_Color, Quantity_TypeOfColor
    from OCP.XCAFDoc import XCAFDoc_ColorType

    c = Quantity_Color()
    for kind in (XCAFDoc_ColorType.XCAFDoc_ColorSurf, XCAFDoc_ColorType.XCAFDoc_ColorGen):
        if ct.GetColor_s(label, kind, c):
            return _srgb(c, Quantity_TypeOfColor)
    return None


def _srgb(c, toc) -> tuple:
    """The colour as the file wrote it (OpenCascade keeps linear RGB; files hold sRGB values)."""
    return tuple(float(np.clip(round(x, 6), 0, 1)) for x in c.Values(toc.Quantity_TOC_sRGB))


def _faces_colour(ct, shape) -> tuple | None:
    """The colour most of a shape's faces carry through styled items (by face count), if any."""
    from collections import Counter

    from OCP.Quantity import Quantity_Color, Quantity_TypeOfColor
    from OCP.XCAFDoc import XCAFDoc_ColorType

    seen = Counter()
    c = Quantity_Color()
    for f in faces(shape):
        if ct.GetColor(f, XCAFDoc_ColorType.XCAFDoc_ColorSurf, c) or ct.GetColor(f, XCAFDoc_ColorType.XCAFDoc_ColorGen, c):
            seen[_srgb(c, Quantity_TypeOfColor)] += 1
    return seen.most_common(1)[0][0] if seen else None


def _face_colours(ct, shape) -> list | None:
    """Each face's own colour through styled items, in `faces(shape)` order (None for a face with
    none); None when no face has one."""
    from OCP.Quantity import Quantity_Color, Quantity_TypeOfColor
    from OCP.XCAFDoc import XCAFDoc_ColorType

    out, c = [], Quantity_Color()
    for f in faces(shape):
        got = ct.GetColor(f, XCAFDoc_ColorType.XCAFDoc_ColorSurf, c) or ct.GetColor(f, XCAFDoc_ColorType.XCAFDoc_ColorGen, c)
        out.append(_srgb(c, Quantity_TypeOfColor) if got else None)
    return out if any(x is not None for x in out) else None


def _walk(st, ct, label, loc, names, colour, out, depth):
    from OCP.TDF import TDF_Label
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer

    if depth > 64:
        return
    colour = colour or _label_colour(ct, label)
    if st.IsAssembly_s(label):
        from OCP.collections import Sequence_TDF_Label

        comps = Sequence_TDF_Label()
        st.GetComponents_s(label, comps)
        for i in range(1, comps.Length() + 1):
            c = comps.Value(i)
            ref = TDF_Label()
            if not st.GetReferredShape_s(c, ref):
                continue
            name = _label_name(c) or _label_name(ref) or f"instance {i}"
            _walk(st, ct, ref, loc.Multiplied(st.GetLocation_s(c)), names + [name], colour or _label_colour(ct, c),
                  out, depth + 1)
        return
    shape = st.GetShape_s(label)
    if shape.IsNull():
        return
    name = "/".join(names) if names else (_label_name(label) or f"part {len(out) + 1}")
    shape = shape.Moved(loc)
    solids = []
    ex = TopExp_Explorer(shape, TopAbs_SOLID)
    while ex.More():
        solids.append(ex.Current())
        ex.Next()
    if len(solids) <= 1:
        plain = st.GetShape_s(label)
        out.append((name, shape, colour or _faces_colour(ct, plain), _face_colours(ct, plain)))
        return
    for k, sol in enumerate(solids):
        out.append((f"{name} solid {k + 1}", sol, colour or _faces_colour(ct, sol), _face_colours(ct, sol)))


def _moved(surfaces: list, trsf) -> list:
    """Copies of surfaces moved by a rigid OpenCascade transformation (their trims unchanged)."""
    R = np.array([[trsf.Value(i, j) for j in (1, 2, 3)] for i in (1, 2, 3)])
    t = np.array([trsf.Value(i, 4) for i in (1, 2, 3)])
    out = []
    for s in surfaces:
        m = NurbsSurface(s.degree_u, s.degree_v, s.knots_u, s.knots_v, s.control_points @ R.T + t, s.weights,
                         where=s.where)
        m.trim_loops = list(s.trim_loops) if s.trim_loops else s.trim_loops
        m.color = s.color
        out.append(m)
    return out


def parts_to_scene(parts: list, path: str) -> Scene:
    """A Scene with one part per (name, shape, colour) of `read_parts`.  Instances of one solid
    (the same shape at other locations) are converted once and their surfaces moved."""
    from OCP.TopLoc import TopLoc_Location

    bad, notes, out, n = [], [], [], 0
    converted = []  # (unlocated shape, its surfaces)
    for name, shape, colour, face_colours in parts:
        if face_colours is not None:  # a face of its part's colour needs none of its own
            face_colours = [None if c == colour else c for c in face_colours]
            face_colours = face_colours if any(c is not None for c in face_colours) else None
        trsf = shape.Location().Transformation()
        base = shape.Located(TopLoc_Location())
        mirror = trsf.IsNegative()
        hit = None if mirror else next((sf for b_, sf in converted if b_.IsEqual(base)), None)
        if hit is not None:
            surfaces = _moved(hit, trsf)
        elif not mirror:
            hit = shape_surfaces(base, path, True, bad, notes, n, colours=face_colours)
            converted.append((base, hit))
            surfaces = _moved(hit, trsf)
        else:  # a mirroring location turns the faces over: convert the located shape itself
            surfaces = shape_surfaces(shape, path, True, bad, notes, n, colours=face_colours)
        n += len(faces(shape))
        if surfaces:
            for s in surfaces:
                s.where = f"{s.where} ({name})"
            out.append(Part(name=name, surfaces=surfaces, material=Material(color=colour or (0.8, 0.8, 0.8))))
    _warn(path, bad, notes)
    if not out:
        raise InputError(f"{path}: no faces could be converted to B-spline surfaces")
    scene = Scene(parts=out, source=path)
    scene.units = "mm"
    return scene


def trimmed_area(shape) -> float:
    """Area of the trimmed faces (BRepGProp.SurfaceProperties), in the shape's units squared."""
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.SurfaceProperties_s(shape, props)
    return float(props.Mass())


def occ_triangulation(shape, linear_deflection: float, angular_deflection: float = 0.2):
    """OpenCascade's own mesh (BRepMesh_IncrementalMesh) of every face: (points (N, 3), triangles (M, 3),
    face index (N,)), world coordinates, the locations applied."""
    from OCP.BRep import BRep_Tool
    from OCP.BRepMesh import BRepMesh_IncrementalMesh
    from OCP.TopLoc import TopLoc_Location

    BRepMesh_IncrementalMesh(shape, linear_deflection, False, angular_deflection, True)
    pts, tris, fid = [], [], []
    off = 0
    for k, face in enumerate(faces(shape)):
        loc = TopLoc_Location()
        tri = BRep_Tool.Triangulation_s(face, loc)
        if tri is None:
            continue
        trsf = loc.Transformation()
        n = tri.NbNodes()
        P = np.empty((n, 3))
        for i in range(n):  # OCP gives nodes one at a time (oracle code, not a hot path)
            p = tri.Node(i + 1).Transformed(trsf)
            P[i] = (p.X(), p.Y(), p.Z())
        T = np.empty((tri.NbTriangles(), 3), np.int64)
        for i in range(tri.NbTriangles()):
            T[i] = tri.Triangle(i + 1).Get()
        pts.append(P)
        tris.append(T - 1 + off)
        fid.append(np.full(n, k, np.int64))
        off += n
    return np.concatenate(pts), np.concatenate(tris), np.concatenate(fid)


__all__ = ["INSTALL", "have_occ", "load_step", "occ_triangulation", "read_shape", "shape_to_scene", "trimmed_area"]
