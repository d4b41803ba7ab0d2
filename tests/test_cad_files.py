"""The public CAD files of tests/data/cad (SOURCES.md) against OpenCascade's own reading of them:
trimmed area, bounding box, and with the same camera, coverage IoU against its BRepMesh
(>= 0.97) and view depth within 0.2% of the model's size on >= 99% of the pixels both cover.
Coverage alone cannot see a missing end cap or an ignored trim (the tube's inside shows at the
same pixels); depth can.  OpenCascade meshes at 0.2 px and 0.05 rad here: at its tests' 0.5 px
and 0.2 rad some of its triangles on occ22470 stray 1 mm (three times the deflection) from the
surface its own vertices lie on.

Run as a script (`python tests/test_cad_files.py`) for the table of measurements."""
from __future__ import annotations

import math
import os
import sys
import warnings

import numpy as np
import pytest

import gbuffer_npr as npr
from gbuffer_npr.loaders import step_occ
from gbuffer_npr.tessellate import tessellate
from gbuffer_npr.trim import mesh_area

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from datapaths import CAD  # noqa: E402
from test_step import _occ, _occ_mesh  # noqa: E402

SIZE = (512, 384)


def _path(name):
    return os.path.join(CAD, name)


def _load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return npr.load_scene(path)


def _occ_shape(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return step_occ.read_shape(path)


def _occ_box(shape):
    from OCP.Bnd import Bnd_Box
    from OCP.BRepBndLib import BRepBndLib

    box = Bnd_Box()
    BRepBndLib.AddOptimal_s(shape, box, False, False)
    a, b = box.CornerMin(), box.CornerMax()
    return np.array([a.X(), a.Y(), a.Z()]), np.array([b.X(), b.Y(), b.Z()])


def measure(path, ctx, size=SIZE, occ_shape=None):
    """Our scene against OpenCascade's shape of the same file: a dict of figures."""
    from gbuffer_npr.gbuffer import render_gbuffer

    sc = _load(path)
    shape = occ_shape if occ_shape is not None else _occ_shape(path)
    m = tessellate(sc, size=size)
    area = mesh_area(m.positions, m.triangles.astype(np.int64))
    occ_area = step_occ.trimmed_area(shape)
    lo, hi = m.positions.min(0), m.positions.max(0)
    olo, ohi = _occ_box(shape)
    diag = float(np.linalg.norm(ohi - olo))
    cam = sc.resolved_camera(size)
    ours = render_gbuffer(sc, cam, size, ctx=ctx)
    occ = render_gbuffer(sc, cam, size, ctx=ctx, mesh=_occ_mesh(shape, sc, cam, size, 0.2, 0.05))
    a, b = ours.id > 0, occ.id > 0
    both = a & b
    dz = np.abs(ours.depth[both] - occ.depth[both])
    return {"file": os.path.basename(path), "size": size, "surfaces": len(sc.surfaces), "parts": len(sc.parts),
            "area": area, "occ_area": occ_area, "area_rel": area / occ_area - 1,
            "box_err": float(max(np.abs(lo - olo).max(), np.abs(hi - ohi).max())) / diag,
            "iou": float(both.sum() / max((a | b).sum(), 1)), "occ_px": int(b.sum()),
            "depth_ok": float(np.mean(dz <= 0.002 * diag)) if both.any() else 0.0}


def _check(r, area_tol=0.005, box_tol=2e-3, iou=0.97, depth=0.99):
    print(r)
    assert r["occ_px"] > 0.02 * r["size"][0] * r["size"][1]
    assert abs(r["area_rel"]) < area_tol, r
    assert r["box_err"] < box_tol, r
    assert r["iou"] >= iou, r
    assert r["depth_ok"] >= depth, r


# files OpenCascade reads correctly: everything against its reading
AGREE = [
    "occt_OCC8842_cylinder_CATIA.igs",  # 142 with model-space curves preferred, 108 planes as 144 bases
    "occt_OCC8842_cone_Ideas.igs",  # 1.0D0 in the global section, 186 B-rep, loop pcurves along the loop
    "occt_occ22470.igs",  # 186 B-rep with 18 faces, a 126 with an empty parameter range
    "occt_UKI60998.igs",  # 143 / 141 on 108 and 122, a hole listed before the outer boundary
    "occt_bug23171_tube_surf.igs",  # 144 on 140 offsets of 120 revolutions
    "occt_OCC131-1.igs",  # 112 parametric splines in the trim
    "occt_bearing.iges",  # 213 trimmed faces
    "trimesh_featuretype.STEP",  # a plane whose slot outline passes 0.03 cells from a hole
]


@pytest.mark.parametrize("name", AGREE)
def test_file_against_opencascade(name, gl_ctx):
    _occ()
    _check(measure(_path(name), gl_ctx))


# the band curls away from this view: a quarter of its pixels see it within 30 degrees of edge-on,
# where depth moves by (error across the surface) / cos(angle); 0.5 px meshes agree on 92% of the
# pixels, 0.1 px on 99.8% (both within 0.35 of their tolerance of the surface, measured)
TORUS_TOL_PX = 0.1


def test_torus_trim_across_the_seam(gl_ctx):
    """One 144 on a closed degree-12 torus (0..2pi both ways), its loop u in [-pi/2, pi/2]: the
    face is the band on both sides of the seam.  OpenCascade reads it wrong (it keeps the
    complement: 8.9e5 of the torus' 9.4e5), so the truth here is the file's own numbers: the
    band's area by Gauss quadrature of |S_u x S_v| over [0, pi/2] and [3pi/2, 2pi], and a dense
    grid mesh of the same two rectangles, neither using the trim or our tessellation."""
    from gbuffer_npr.gbuffer import render_gbuffer
    from gbuffer_npr.loaders.iges import IgesFile
    from gbuffer_npr.tessellate import Mesh

    path = _path("occt_OCC26138_Torus.igs")
    f = IgesFile(path)
    loop = np.concatenate([f.floats(f.entities[de], 12, 6).reshape(2, 3) for de in (3, 5, 7, 9)])[:, :2]
    (ua, ub), (va, vb) = (loop[:, 0].min(), loop[:, 0].max()), (loop[:, 1].min(), loop[:, 1].max())
    assert np.isclose(ua, -np.pi / 2) and np.isclose(ub, np.pi / 2)
    sc = _load(path)
    s = sc.surfaces[0]
    T = 2 * np.pi
    rects = [(0.0, ub, va, vb), (ua + T, T, va, vb)]

    def quad_area(a, b, c, d, n=96):
        x, w = np.polynomial.legendre.leggauss(n)
        us, vs = a + (x + 1) / 2 * (b - a), c + (x + 1) / 2 * (d - c)
        D = s.derivatives_grid(us, vs, 1)
        return float((np.linalg.norm(np.cross(D[1, 0], D[0, 1]), axis=-1) * np.outer(w, w)).sum()
                     * (b - a) * (d - c) / 4)
    want = sum(quad_area(*r) for r in rects)
    m = tessellate(sc, size=SIZE)
    area = mesh_area(m.positions, m.triangles.astype(np.int64))
    print(f"torus band area {area:.6g}, quadrature {want:.6g}, rel {area / want - 1:.2e}")
    assert abs(area / want - 1) < 2e-3
    # reference mesh: a 200 x 100 grid on each rectangle
    Ps, Ts, off = [], [], 0
    for a, b, c, d in rects:
        us, vs = np.linspace(a, b, 200), np.linspace(c, d, 100)
        P = s.derivatives_grid(us, vs, 0)[0, 0].reshape(-1, 3)
        idx = np.arange(P.shape[0]).reshape(len(us), len(vs))
        q = [idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]]
        Ts.append(np.concatenate([np.stack([q[0], q[1], q[2]], -1).reshape(-1, 3),
                                  np.stack([q[0], q[2], q[3]], -1).reshape(-1, 3)]) + off)
        Ps.append(P)
        off += len(P)
    P, Tr = np.concatenate(Ps), np.concatenate(Ts)
    ref = Mesh(P, np.tile([0.0, 0.0, 1.0], (len(P), 1)), np.zeros((len(P), 2)), np.ones(len(P), np.uint32),
               np.ones(len(P), np.uint32), Tr.astype(np.uint32))
    assert abs(mesh_area(P, Tr) / want - 1) < 2e-3
    lo, hi = m.positions.min(0), m.positions.max(0)
    diag = float(np.linalg.norm(P.max(0) - P.min(0)))
    assert max(np.abs(lo - P.min(0)).max(), np.abs(hi - P.max(0)).max()) < 2e-3 * diag
    cam = sc.resolved_camera(SIZE)
    ours = render_gbuffer(sc, cam, SIZE, ctx=gl_ctx, tol_px=TORUS_TOL_PX)
    theirs = render_gbuffer(sc, cam, SIZE, ctx=gl_ctx, mesh=ref)
    a, b = ours.id > 0, theirs.id > 0
    both = a & b
    iou = both.sum() / (a | b).sum()
    depth_ok = np.mean(np.abs(ours.depth[both] - theirs.depth[both]) <= 0.002 * diag)
    print(f"torus: IoU {iou:.4f}, depth within 0.2% on {depth_ok:.4f} ({b.sum()} px)")
    assert b.sum() > 0.02 * SIZE[0] * SIZE[1]
    assert iou >= 0.97 and depth_ok >= 0.99


if __name__ == "__main__":
    from gbuffer_npr.gl import create_context

    ctx = create_context()
    names = sys.argv[1:] or sorted(n for n in os.listdir(CAD) if n.lower().endswith((".igs", ".iges", ".stp", ".step")))
    for n in names:
        try:
            r = measure(_path(n), ctx)
            print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()), flush=True)
        except Exception as e:  # noqa: BLE001 - a report, not a test
            print(f"file={n} ERROR {type(e).__name__}: {e}", flush=True)


def _box_with_red_top(path):
    """A 2 x 1 x 1 box written through OpenCascade's XCAF with the solid grey and its top face red
    (a styled item of its own, as CAD systems write face colours)."""
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox
    from OCP.gp import gp_Pnt
    from OCP.Quantity import Quantity_Color, Quantity_TypeOfColor
    from OCP.STEPCAFControl import STEPCAFControl_Writer
    from OCP.STEPControl import STEPControl_StepModelType
    from OCP.TCollection import TCollection_ExtendedString
    from OCP.TDocStd import TDocStd_Document
    from OCP.TopAbs import TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS
    from OCP.XCAFApp import XCAFApp_Application
    from OCP.XCAFDoc import XCAFDoc_ColorType, XCAFDoc_DocumentTool

    srgb, surf = Quantity_TypeOfColor.Quantity_TOC_sRGB, XCAFDoc_ColorType.XCAFDoc_ColorSurf
    box = BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), 2.0, 1.0, 1.0).Shape()
    doc = TDocStd_Document(TCollection_ExtendedString("MDTV-XCAF"))
    XCAFApp_Application.GetApplication_s().InitDocument(doc)
    st, ct = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main()), XCAFDoc_DocumentTool.ColorTool_s(doc.Main())
    label = st.AddShape(box, False)
    ct.SetColor(label, Quantity_Color(0.8, 0.8, 0.8, srgb), surf)
    ex = TopExp_Explorer(box, TopAbs_FACE)
    while ex.More():
        face = TopoDS.Face(ex.Current())
        plane = BRepAdaptor_Surface(face).Plane()
        if abs(plane.Axis().Direction().Z()) > 0.9 and plane.Location().Z() > 0.5:
            ct.SetColor(st.AddSubShape(label, face), Quantity_Color(1.0, 0.0, 0.0, srgb), surf)
        ex.Next()
    w = STEPCAFControl_Writer()
    w.SetColorMode(True)
    w.Transfer(doc, STEPControl_StepModelType.STEPControl_AsIs)
    w.Write(str(path))


def test_step_face_colours_shade_their_faces(tmp_path, gl_ctx):
    """A face's own styled colour inside one solid: its surface keeps it over the part's, and the
    drawing shows it on that face alone (no shading: the colour itself)."""
    _occ()
    from dataclasses import replace

    from gbuffer_npr.render import Renderer

    path = tmp_path / "red_top.step"
    _box_with_red_top(path)
    sc = _load(str(path))
    assert len(sc.parts) == 1 and sc.parts[0].material.color == pytest.approx((0.8, 0.8, 0.8), abs=1e-6)
    own = [s.color for s in sc.surfaces]
    assert len(own) == 6 and sum(c is not None for c in own) == 1
    red = own.index(next(c for c in own if c is not None))
    assert own[red] == pytest.approx((1.0, 0.0, 0.0), abs=1e-6)
    assert sc.surfaces[red].control_points[..., 2] == pytest.approx(1.0)  # the top face
    cam = npr.Camera(eye=(4.0, -3.0, 3.0), target=(1.0, 0.5, 0.5), up=(0.0, 0.0, 1.0))
    with Renderer(gl_ctx) as r:
        img = r.render(sc, cam, (160, 160), replace(sc.style, shading="none", lines=()))
        gb = r.read_gbuffer()
    top, rest = gb.surface == red + 1, (gb.surface > 0) & (gb.surface != red + 1)
    assert top.sum() > 1000 and rest.sum() > 1000
    assert np.array_equal(np.unique(img[top].reshape(-1, 3), axis=0), [[255, 0, 0]])
    assert np.all(np.abs(img[rest].astype(int) - 204) <= 1)
    # a file without face colours draws no surface target for them
    assert not _load(_path("occt_as1-oc-214-mat.stp")).has_surface_colors


def test_step_assembly_parts_names_colours(gl_ctx):
    """as1 (CAx-IF): every solid of every instance its own part, named by its instance path, with
    the colour of its styled items (COLOUR_RGB as written: rod 1, 0.5, 0); together the same
    geometry as OpenCascade's plain reading of the file."""
    _occ()
    path = _path("occt_as1-oc-214-mat.stp")
    r = measure(path, gl_ctx)
    _check(r, area_tol=1e-3)
    sc = _load(path)
    names = [p.name for p in sc.parts]
    assert len(sc.parts) == 18 and len(set(names)) == 18
    by = {p.name: p for p in sc.parts}
    assert by["rod-assembly_1/rod_1"].material.color == pytest.approx((1.0, 0.5, 0.0), abs=1e-6)
    assert by["plate_1"].material.color == pytest.approx((0.8, 1.0, 0.0), abs=1e-6)
    assert by["l-bracket-assembly_1/nut-bolt-assembly_1/bolt_1"].material.color == pytest.approx((0, 0, 1))
    # the same nut instanced in different places: same faces, moved
    a, b = by["rod-assembly_1/nut_1"], by["rod-assembly_1/nut_2"]
    assert len(a.surfaces) == len(b.surfaces)
    assert not np.allclose(a.surfaces[0].control_points, b.surfaces[0].control_points)
    # part lines between the solids: the G-buffer tells the visible parts apart
    gb = __import__("gbuffer_npr.gbuffer", fromlist=["render_gbuffer"]).render_gbuffer(
        sc, sc.resolved_camera(SIZE), SIZE, ctx=gl_ctx)
    assert len(np.unique(gb.id[gb.id > 0])) >= 8  # 9 of the 18 show from the default view


def test_step_tessellated_faces_and_comments(tmp_path, gl_ctx):
    """AP242 TRIANGULATED_FACE only (no surfaces) with /* comments */: read, not a crash; the
    regular tetrahedron of edge 100 from its triangles: area sqrt(3) a^2, volume a^3 / (6 sqrt 2)
    from the outward (file normals) orientation, and the CLI renders it."""
    _occ()
    from gbuffer_npr.cli import main as cli_main

    path = _path("occt_tessellated_tetrahedron_ap242.step")
    sc = _load(path)
    assert len(sc.surfaces) == 4
    m = tessellate(sc, size=SIZE)
    P, T = m.positions, m.triangles.astype(np.int64)
    a = 100.0
    assert abs(mesh_area(P, T) / (math.sqrt(3) * a * a) - 1) < 1e-9
    fn = np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]])
    fn *= np.sign(np.einsum("ij,ij->i", fn, m.normals[T].mean(axis=1)))[:, None]
    vol = np.einsum("ij,ij->i", P[T].mean(axis=1), fn).sum() / 6
    assert abs(vol / (a**3 / (6 * math.sqrt(2))) - 1) < 1e-9
    # its base (z = 0) faces down, outward
    base = [s for s in sc.surfaces if np.allclose(s.control_points[..., 2], 0)]
    assert len(base) == 1 and base[0].normals(np.array([0.3]), np.array([0.3]))[0, 2] < -0.99
    assert cli_main(["render", path, "--size", "96x72", "--out", str(tmp_path / "t.png")]) == 0


BUILT = os.path.join(os.path.dirname(CAD), "cad_built")


def test_brep_analytic_surfaces_capsule(gl_ctx):
    """186 on 190 / 192 / 196 (tests/data/cad_built, from the IGES 5.3 specification): the
    closed-form area, and OpenCascade's reading of the same file."""
    _occ()
    path = os.path.join(BUILT, "brep_capsule.igs")
    r, h = 20.0, 50.0
    sc = _load(path)
    m = tessellate(sc, size=SIZE)
    area = mesh_area(m.positions, m.triangles.astype(np.int64))
    assert abs(area / (2 * math.pi * r * h + 3 * math.pi * r * r) - 1) < 2e-3
    assert np.allclose(m.positions.min(0), [-r, -r, 0], atol=1e-6) and np.allclose(m.positions.max(0), [r, r, h + r])
    # a small smooth body: its silhouette rim, seen edge-on, is 1.4% of its pixels at 512 x 384
    # (both meshes' chords there move depth by more than 0.2%), 0.7% at twice the size
    _check(measure(path, gl_ctx, size=(1024, 768)))


def test_brep_analytic_cone_frustum(gl_ctx):
    """186 on 194 (semi-angle 15 degrees) and two 190 caps: closed-form area and OpenCascade."""
    _occ()
    path = os.path.join(BUILT, "brep_frustum.igs")
    r0, h = 20.0, 30.0
    r1 = r0 + h * math.tan(math.radians(15))
    sc = _load(path)
    m = tessellate(sc, size=SIZE)
    want = math.pi * (r0 + r1) * h / math.cos(math.radians(15)) + math.pi * (r0**2 + r1**2)
    assert abs(mesh_area(m.positions, m.triangles.astype(np.int64)) / want - 1) < 2e-3
    # the view's mesh has its vertices within its tolerance of the rim circles; 1 um here
    fine = tessellate(sc, tol_world=1e-3)
    assert np.allclose(fine.positions.max(0), [r1, r1, h], atol=1e-3)
    _check(measure(path, gl_ctx, size=(1024, 768)))


def test_ellipse_trim_on_plane(gl_ctx):
    """A 144 on an unbounded 108 plane trimmed by a 104 ellipse given only in model space:
    area pi a b, and OpenCascade's reading."""
    _occ()
    path = os.path.join(BUILT, "ellipse_plate.igs")
    sc = _load(path)
    # at 1 um: the loop's chords cut off under 1e-4 of the area (the view's 0.5 px mesh: 2e-3)
    m = tessellate(sc, tol_world=1e-3)
    assert abs(mesh_area(m.positions, m.triangles.astype(np.int64)) / (math.pi * 40 * 15) - 1) < 1e-4
    assert np.allclose(m.positions.min(0), [-40, -15, 0], atol=1e-3)
    assert np.allclose(m.positions.max(0), [40, 15, 0], atol=1e-3)
    m = tessellate(sc, size=SIZE)
    assert abs(mesh_area(m.positions, m.triangles.astype(np.int64)) / (math.pi * 40 * 15) - 1) < 2e-3
    _check(measure(path, gl_ctx))


def test_loop_through_a_pole():
    """A quarter hemisphere (196 in a 186) whose loop runs up one meridian to the pole and down
    another: the projected loop runs along the collapsed edge; area pi r^2 / 2.  OpenCascade
    reads the same area (its mesh of this face is not compared: one open face)."""
    r = 25.0
    path = os.path.join(BUILT, "brep_sphere_quarter.igs")
    sc = _load(path)
    m = tessellate(sc, size=SIZE)
    assert abs(mesh_area(m.positions, m.triangles.astype(np.int64)) / (math.pi * r * r / 2) - 1) < 2e-3
    assert np.allclose(m.positions.min(0), 0, atol=1e-6) and np.allclose(m.positions.max(0), r)
    if step_occ.have_occ():
        assert abs(step_occ.trimmed_area(_occ_shape(path)) / (math.pi * r * r / 2) - 1) < 1e-6


def test_brep_torus_face_without_loops():
    """A 198 face with no loop is the whole torus (OpenCascade crashes on this file)."""
    sc = _load(os.path.join(BUILT, "brep_torus.igs"))
    m = tessellate(sc, size=SIZE)
    R, r = 30.0, 10.0
    assert abs(mesh_area(m.positions, m.triangles.astype(np.int64)) / (4 * math.pi**2 * R * r) - 1) < 3e-3
    lo, hi = m.positions.min(0), m.positions.max(0)
    assert np.allclose(lo, [80 - R - r, -R - r, 25 - r], atol=0.05 * r)
    assert np.allclose(hi, [80 + R + r, R + r, 25 + r], atol=0.05 * r)


def test_parametric_spline_surface_114(gl_ctx):
    """114 (tests/data/cad_built): the surface is the polynomial it was written from, everywhere
    (patches, their joins, the ends), and OpenCascade's reading of the file agrees."""
    _occ()
    path = os.path.join(BUILT, "spline_surface_114.igs")
    s = _load(path).surfaces[0]
    u, v = np.meshgrid(np.linspace(0, 5, 11), np.linspace(0, 4, 9), indexing="ij")
    want = np.stack([10 * u, 10 * v + u**2, 5 + u**2 * v - v**3 / 10 + u**3 * v**2 / 50], -1)
    assert np.abs(s.evaluate(u, v) - want).max() < 1e-9
    from gbuffer_npr.trim import trimmed_area

    assert abs(trimmed_area(s, 64) / step_occ.trimmed_area(_occ_shape(path)) - 1) < 1e-9  # the surfaces agree
    _check(measure(path, gl_ctx))  # the 0.5 px mesh: its chords lose 0.17% of the area


def test_seam_cut_draws_no_boundary_line():
    """The torus band is cut at the seam into two loops on one surface: where they meet (u = 0 and
    u = 2 pi, the same points) is no boundary; the drawn outline is the band's four edges."""
    from gbuffer_npr.trim import trim_boundary_curves

    sc = _load(_path("occt_OCC26138_Torus.igs"))
    s = sc.surfaces[0]
    (u0, u1), (va, vb) = s.domain[0], s.domain[1]
    va, vb = (min(lp[:, 1].min() for lp in s.trim_loops), max(lp[:, 1].max() for lp in s.trim_loops))

    def length(uv):
        P = s.evaluate(np.clip(uv[:, 0], u0, u1), np.clip(uv[:, 1], *s.domain[1]))
        return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    t = np.linspace(0, 1, 2001)
    edges = [np.stack([np.full_like(t, x), va + t * (vb - va)], -1) for x in (np.pi / 2, 3 * np.pi / 2)]
    edges += [np.stack([np.r_[t * np.pi / 2, 3 * np.pi / 2 + t * np.pi / 2], np.full(2 * len(t), y)], -1)
              for y in (va, vb)]
    want = sum(length(e[: len(e) // 2]) + length(e[len(e) // 2:]) if len(e) > len(t) else length(e) for e in edges)
    curves = trim_boundary_curves(sc)
    got = sum(length(uv) for _, uv, _ in curves)
    print(f"torus band outline {got:.5g}, want {want:.5g}")
    assert abs(got / want - 1) < 0.01
    for _, uv, _ in curves:  # nothing runs along the seam
        on_seam = (np.abs(uv[:, 0] - u0) < 1e-9) | (np.abs(uv[:, 0] - u1) < 1e-9)
        inner = on_seam & (uv[:, 1] > va + 0.01 * (vb - va)) & (uv[:, 1] < vb - 0.01 * (vb - va))
        assert not inner.any()


def _signed_volume(m):
    """Volume enclosed by the mesh by the divergence theorem: positive when every triangle's
    winding (the surface's S_u x S_v) points out of the solid."""
    P, T = m.positions, m.triangles.astype(np.int64)
    c = P.mean(0)
    a, b, d = P[T[:, 0]] - c, P[T[:, 1]] - c, P[T[:, 2]] - c
    return float(np.einsum("ij,ij->i", a, np.cross(b, d)).sum() / 6)


def _occ_volume(shape):
    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    props = GProp_GProps()
    BRepGProp.VolumeProperties_s(shape, props)
    return float(props.Mass())


@pytest.mark.parametrize("path", [os.path.join(BUILT, "brep_capsule.igs"), os.path.join(BUILT, "brep_frustum.igs"),
                                  os.path.join(BUILT, "brep_hollow_capsule.igs"),
                                  _path("occt_OCC8842_cone_Ideas.igs"), _path("occt_occ22470.igs")])
def test_brep_faces_point_out_of_the_solid(path):
    """186 solids: every face's normal out of the material (its 514 flag and its shell's), so the
    mesh's signed volume is OpenCascade's volume of the solid (within 1%: the 0.5 px chords)."""
    _occ()
    m = tessellate(_load(path), size=(1024, 768))
    ours, theirs = _signed_volume(m), _occ_volume(_occ_shape(path))
    print(f"{os.path.basename(path)}: signed volume {ours:.1f}, OpenCascade {theirs:.1f}")
    assert abs(ours / theirs - 1) < 1e-2


def test_brep_void_shell(gl_ctx):
    """A 186 with a void shell flagged reversed (tests/data/cad_built/brep_hollow_capsule.igs):
    the void's faces bound the cavity (its hemisphere above its cylinder, as its loops give it)
    with normals into it; volume and area in closed form and OpenCascade's reading."""
    _occ()
    path = os.path.join(BUILT, "brep_hollow_capsule.igs")
    R, H, r, h = 20.0, 50.0, 10.0, 20.0
    sc = _load(path)
    assert len(sc.surfaces) == 6
    m = tessellate(sc, tol_world=1e-2)  # chords within 10 um: both figures within 2e-3
    want_v = math.pi * R * R * H + 2 / 3 * math.pi * R**3 - (math.pi * r * r * h + 2 / 3 * math.pi * r**3)
    want_a = 2 * math.pi * R * H + 3 * math.pi * R * R + 2 * math.pi * r * h + 3 * math.pi * r * r
    assert abs(_signed_volume(m) / want_v - 1) < 2e-3
    assert abs(mesh_area(m.positions, m.triangles.astype(np.int64)) / want_a - 1) < 2e-3
    void_top = [s for s in sc.surfaces if 29.9 < s.bounds()[0][2] < 30.1]  # the void's hemisphere, z 30..40
    assert len(void_top) == 1 and void_top[0].bounds()[1][2] == pytest.approx(40.0, abs=0.1)
    shape = _occ_shape(path)
    assert abs(_occ_volume(shape) / want_v - 1) < 1e-6
    _check(measure(path, gl_ctx, size=(1024, 768), occ_shape=shape))


def test_offset_curve_130_trim(gl_ctx):
    """A 144 on a 108 plane bounded by a 142 whose model-space curve is a 130 offset curve
    (distance 5) of a 100 circle of radius 20 (tests/data/cad_built/offset_curve_plate.igs):
    a disc of radius 15 as OpenCascade reads it (offset along V x T); area, box and its mesh."""
    _occ()
    path = os.path.join(BUILT, "offset_curve_plate.igs")
    sc = _load(path)
    m = tessellate(sc, tol_world=1e-3)
    assert abs(mesh_area(m.positions, m.triangles.astype(np.int64)) / (math.pi * 15**2) - 1) < 1e-4
    assert np.allclose(m.positions.min(0), [-15, -15, 0], atol=1e-3)
    assert np.allclose(m.positions.max(0), [15, 15, 0], atol=1e-3)
    shape = _occ_shape(path)
    assert abs(step_occ.trimmed_area(shape) / (math.pi * 15**2) - 1) < 1e-4
    _check(measure(path, gl_ctx, occ_shape=shape))


def test_brep_plate_seam_edges(tmp_path, gl_ctx):
    """A machined plate written by OpenCascade as an IGES 186 B-rep: loops of model-space edges
    only, each hole's and boss's cylinder and fillet closed round its seam, the seam edge used
    twice.  The second use must move by a period to join the circle before it (a step of one
    period out of the domain, clipped, looked like a collapsed edge): with it unmoved the faces
    drew up to 3.7x their area.  Scored against OpenCascade's reading of the file."""
    from benchmarks.cad_plate import write_plate_brep

    from OCP.BRepGProp import BRepGProp
    from OCP.GProp import GProp_GProps

    from gbuffer_npr.trim import trimmed_area

    path = write_plate_brep(str(tmp_path), n=2)
    r = measure(path, gl_ctx)
    assert r["surfaces"] == 20
    _check(r, area_tol=0.002)
    # every face's trimmed domain (the point-in-trim test the lines and the ray caster use),
    # by quadrature, against OpenCascade's area of that face
    sc = _load(path)
    theirs = []
    for face in step_occ.faces(_occ_shape(path)):
        p = GProp_GProps()
        BRepGProp.SurfaceProperties_s(face, p)
        theirs.append(p.Mass())
    ours = np.array([trimmed_area(s, n=96) for s in sc.surfaces])
    assert len(ours) == len(theirs)
    assert np.max(np.abs(ours / np.array(theirs) - 1)) < 0.01
