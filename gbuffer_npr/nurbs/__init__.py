"""NURBS geometry core."""
from .basis import basis_ders, basis_matrix, find_span, greville
from .surface import NurbsCurve, NurbsSurface

__all__ = ["NurbsSurface", "NurbsCurve", "basis_ders", "basis_matrix", "find_span", "greville"]
