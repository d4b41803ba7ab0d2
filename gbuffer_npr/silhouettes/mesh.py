"""Mesh silhouettes on a tessellation (Markosian et al. 1997), a baseline for Srf-Node.

A silhouette edge is an edge between a front-facing and a back-facing triangle: the signs of
(c - eye) . n_f (orthographic: d . n_f) differ, n_f the face normal from the vertex positions and
c a vertex of the face.  Markosian et al. find these in real time by randomised checks and
inter-frame coherence; here the exhaustive test is a few vectorised array operations.  Vertices
that coincide (the welded seams between surfaces) are merged first, so edges across surface
boundaries are found too.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class MeshEdges:
    """Edge-to-face adjacency of a welded triangle mesh (view-independent, build once)."""

    positions: np.ndarray  # (V, 3) welded
    triangles: np.ndarray  # (F, 3) into positions
    edges: np.ndarray  # (E, 2) vertex pairs with two faces
    faces: np.ndarray  # (E, 2) the two faces of each edge
    normals: np.ndarray | None = None  # (F, 3) face normals (b - a) x (c - a), view-independent
    corner: np.ndarray | None = None  # (F, 3) a vertex of each face
    offset: np.ndarray | None = None  # (F,) (corner - origin) . normal: (c - eye) . n = offset - (eye - origin) . n
    origin: np.ndarray | None = None  # the mesh's centre (keeps the subtraction at the model's scale)

    @classmethod
    def build(cls, mesh) -> MeshEdges:
        pos, inv = np.unique(mesh.positions, axis=0, return_inverse=True)
        tri = inv.reshape(-1)[mesh.triangles.astype(np.int64)]
        F = len(tri)
        e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
        f = np.tile(np.arange(F), 3)
        e.sort(axis=1)
        keep = e[:, 0] != e[:, 1]  # degenerate (collapsed) edges
        e, f = e[keep], f[keep]
        key = e[:, 0] * len(pos) + e[:, 1]
        order = np.argsort(key, kind="stable")
        key, e, f = key[order], e[order], f[order]
        pair = np.nonzero(key[1:] == key[:-1])[0]  # manifold edges: consecutive equal keys
        a, b, c = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
        n = np.cross(b - a, c - a)
        o = 0.5 * (pos.min(axis=0) + pos.max(axis=0)) if len(pos) else np.zeros(3)
        return cls(pos, tri, e[pair], np.stack([f[pair], f[pair + 1]], 1), n, a, np.einsum("ij,ij->i", a - o, n), o)


def mesh_silhouette_segments(me: MeshEdges, camera) -> np.ndarray:
    """World segments (M, 2, 3) of the silhouette edges for a view (Markosian et al. 1997)."""
    P = me.positions
    n = me.normals
    if n is None:  # built by hand: compute the face data once
        a, b, c = P[me.triangles[:, 0]], P[me.triangles[:, 1]], P[me.triangles[:, 2]]
        me.normals = n = np.cross(b - a, c - a)
        me.origin = 0.5 * (P.min(axis=0) + P.max(axis=0))
        me.corner, me.offset = a, np.einsum("ij,ij->i", a - me.origin, n)
    if camera.is_ortho:
        s = n @ (-camera.rotation[2])
    else:
        # (a - eye) . n = a . n - eye . n: the view only costs one matrix-vector product
        s = me.offset - n @ (np.asarray(camera.eye) - me.origin)
    front = s > 0
    sil = front[me.faces[:, 0]] != front[me.faces[:, 1]]
    return P[me.edges[sil]]
