"""A machined plate of about 1,000 faces for the CAD benchmark, written by OpenCascade.

A box with n x n features on a 10 mm pitch, holes and bosses alternating (chequered), every
circular edge filleted (0.6 mm): planes, cylinders, tori and the fillets' B-spline blends.
n = 17 gives 1,017 faces, the size of the 1,000-face parts the speed target is about.  Written
as STEP (AP214) and as IGES with 144 trimmed surfaces (`write_plate`); needs the `cad` extra.

Run:  .venv/bin/python benchmarks/cad_plate.py [--n 17] [--out DIR]
"""
from __future__ import annotations

import argparse
import os


def plate_shape(n: int = 17):
    """The plate's TopoDS_Shape and its face count."""
    from OCP.BRepAdaptor import BRepAdaptor_Curve
    from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut, BRepAlgoAPI_Fuse
    from OCP.BRepFilletAPI import BRepFilletAPI_MakeFillet
    from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakeCylinder
    from OCP.collections import List_TopoDS_Shape
    from OCP.GeomAbs import GeomAbs_CurveType
    from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt
    from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS

    pitch = 10.0
    plate = BRepPrimAPI_MakeBox(gp_Pnt(0, 0, 0), (n + 1) * pitch, (n + 1) * pitch, 8.0).Shape()
    holes, bosses = List_TopoDS_Shape(), List_TopoDS_Shape()
    for i in range(n):
        for j in range(n):
            x, y = pitch * (i + 1), pitch * (j + 1)
            if (i + j) % 2 == 0:
                holes.Append(BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x, y, -1), gp_Dir(0, 0, 1)),
                                                      2.0 + 0.1 * (i % 3), 10.0).Shape())
            else:
                bosses.Append(BRepPrimAPI_MakeCylinder(gp_Ax2(gp_Pnt(x, y, 7.9), gp_Dir(0, 0, 1)), 2.5,
                                                       4.0 + 0.2 * (j % 4)).Shape())

    def boolean(op, shape, tools):
        args = List_TopoDS_Shape()
        args.Append(shape)
        op.SetArguments(args)
        op.SetTools(tools)
        op.Build()
        return op.Shape()

    shape = boolean(BRepAlgoAPI_Fuse(), boolean(BRepAlgoAPI_Cut(), plate, holes), bosses)
    fillet = BRepFilletAPI_MakeFillet(shape)
    ex = TopExp_Explorer(shape, TopAbs_EDGE)
    while ex.More():
        e = TopoDS.Edge(ex.Current())
        if BRepAdaptor_Curve(e).GetType() == GeomAbs_CurveType.GeomAbs_Circle:
            fillet.Add(0.6, e)
        ex.Next()
    fillet.Build()
    shape = fillet.Shape() if fillet.IsDone() else shape
    count, ex = 0, TopExp_Explorer(shape, TopAbs_FACE)
    while ex.More():
        count += 1
        ex.Next()
    return shape, count


def write_plate(folder: str, n: int = 17) -> list:
    """Write the plate as `plate_<faces>.step` and `plate_<faces>.igs` (144 trimmed surfaces)
    into folder; returns the two paths (reused when already there)."""
    from OCP.IGESControl import IGESControl_Writer
    from OCP.STEPControl import STEPControl_AsIs, STEPControl_Writer

    from gbuffer_npr.loaders.step_occ import _quiet

    os.makedirs(folder, exist_ok=True)
    named = [f for f in sorted(os.listdir(folder)) if f.startswith(f"plate{n}_")]
    if len(named) == 2:
        return [os.path.join(folder, f) for f in sorted(named, key=lambda f: not f.endswith(".step"))]
    _quiet()
    shape, count = plate_shape(n)
    step = os.path.join(folder, f"plate{n}_{count}.step")
    iges = os.path.join(folder, f"plate{n}_{count}.igs")
    w = STEPControl_Writer()
    w.Transfer(shape, STEPControl_AsIs)
    w.Write(step)
    iw = IGESControl_Writer("MM", 0)
    iw.AddShape(shape)
    iw.ComputeModel()
    iw.Write(iges)
    return [step, iges]


def write_plate_brep(folder: str, n: int = 17) -> str:
    """Write the plate as IGES in B-rep mode (186 manifold solid, 510 faces with 508 loops of
    model-space edges, the way I-DEAS, Inventor and Solid Edge export solids) as
    `plate<n>_brep.igs` in folder; returns its path."""
    from OCP.IGESControl import IGESControl_Writer

    from gbuffer_npr.loaders.step_occ import _quiet

    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f"plate{n}_brep.igs")
    if not os.path.exists(path):
        _quiet()
        iw = IGESControl_Writer("MM", 1)
        iw.AddShape(plate_shape(n)[0])
        iw.ComputeModel()
        iw.Write(path)
    return path


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=17, help="features per side (17: 1,017 faces)")
    ap.add_argument("--out", default=".")
    a = ap.parse_args()
    for p in write_plate(a.out, a.n):
        print(p)
