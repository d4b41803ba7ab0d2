"""Seams between trimmed faces: the cracks closed (`seams.close_seams`), checked on the topology
of closed solids (every edge of a closed surface belongs to two triangles) and on the image (no
background pixel shows through a solid)."""
import os

import numpy as np
import pytest

from gbuffer_npr import load_scene
from gbuffer_npr.seams import close_seams
from gbuffer_npr.tessellate import Mesh, tessellate

from datapaths import CAD, DATA

BUILT = os.path.join(os.path.dirname(CAD), "cad_built")


def open_edges(mesh) -> int:
    """Triangle edges used by one triangle only, vertices matched by exact position."""
    T = mesh.triangles.astype(np.int64)
    _, pid = np.unique(mesh.positions, axis=0, return_inverse=True)
    pid = pid.ravel()
    E = np.sort(np.concatenate([pid[T[:, [0, 1]]], pid[T[:, [1, 2]]], pid[T[:, [2, 0]]]]), axis=1)
    _, cnt = np.unique(E, axis=0, return_counts=True)
    return int((cnt == 1).sum())


def _flat_mesh(P, T, surface):
    P = np.asarray(P, float)
    n = len(P)
    N = np.tile([0.0, 0.0, 1.0], (n, 1))
    return Mesh(P, N, P[:, :2].copy(), np.ones(n, np.uint32), np.asarray(surface, np.uint32),
                np.asarray(T, np.uint32), [])


def test_t_junction_split_and_gap_snapped():
    """Two unit squares side by side, the right one's shared edge with a vertex at its middle and
    its top corner 1e-4 off the left one's: the left square's edge is split at that vertex (its
    position exactly), the corner snapped, and only the outline stays open."""
    P = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),  # left face
         (1, 0, 0), (2, 0, 0), (2, 1, 0), (1, 1 + 1e-4, 0), (1, 0.5, 0)]  # right face, a T-junction at (1, 0.5)
    T = [(0, 1, 2), (0, 2, 3), (4, 5, 8), (5, 6, 8), (6, 7, 8)]
    mesh = _flat_mesh(P, T, [1, 1, 1, 1, 2, 2, 2, 2, 2])
    assert open_edges(mesh) == 9  # the shared edge is open on both sides, the corner apart
    st = close_seams(mesh, lambda X: np.full(len(X), 0.01))
    assert st["snapped"] == 1 and st["split"] == 1
    assert open_edges(mesh) == 6  # the outline: two bottom, two top, the left and the right side
    new = np.nonzero(np.all(mesh.positions == (1, 0.5, 0), axis=1))[0]
    assert len(new) == 2 and set(mesh.surface[new]) == {1, 2}
    assert np.allclose(mesh.uv[new[mesh.surface[new] == 1]], (1, 0.5))
    # the left face still covers its square, counter-clockwise
    left = mesh.triangles[mesh.surface[mesh.triangles[:, 0]] == 1].astype(np.int64)
    a, b, c = (mesh.positions[left[:, k], :2] for k in range(3))
    area = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
    assert len(left) == 3 and np.all(area > 0) and abs(area.sum() - 1.0) < 1e-3


def test_far_vertices_are_left_alone():
    """A vertex of another face more than the tolerance from an edge splits nothing."""
    P = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0.5, -0.05, 0), (1, -1, 0), (0, -1, 0)]
    mesh = _flat_mesh(P, [(0, 1, 2), (3, 5, 4)], [1, 1, 1, 2, 2, 2])
    st = close_seams(mesh, lambda X: np.full(len(X), 0.01))
    assert st["split"] == 0 and st["snapped"] == 0 and len(mesh.positions) == 6


# closed solids (no free edge in OpenCascade's reading: ShapeAnalysis_FreeBounds finds none)
SOLIDS = [os.path.join(CAD, "occt_UKI60998.igs"), os.path.join(CAD, "occt_as1-oc-214-mat.stp"),
          os.path.join(DATA, "igesio_single_rounded_cube.igs"), os.path.join(BUILT, "brep_capsule.igs")]


@pytest.mark.parametrize("path", SOLIDS, ids=os.path.basename)
def test_closed_solids_tessellate_watertight(path):
    import warnings

    from gbuffer_npr.loaders import step_occ
    from OCP.ShapeAnalysis import ShapeAnalysis_FreeBounds

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        shape = step_occ.read_shape(path)
        scene = load_scene(path)
    fb = ShapeAnalysis_FreeBounds(shape, 1e-4 * _diag(scene), False, False)
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer

    free = TopExp_Explorer(fb.GetOpenWires(), TopAbs_EDGE).More() or TopExp_Explorer(fb.GetClosedWires(), TopAbs_EDGE).More()
    assert not free  # the oracle: a closed shell
    mesh = tessellate(scene, size=(1024, 1024))
    assert open_edges(mesh) == 0


def _diag(scene):
    lo, hi = scene.bounds()
    return float(np.linalg.norm(np.subtract(hi, lo)))


def see_through_islands(scene, gb) -> list:
    """Islands of at most 3 pixels of one surface, deeper than the ring of pixels around them by
    more than 0.2% of the model's size: a farther surface seen through a crack or pinhole."""
    import cv2

    diag = _diag(scene)
    sid = gb.surface.astype(np.int64)
    out = []
    for s in np.unique(sid[sid > 0]):
        n, lab, st, _ = cv2.connectedComponentsWithStats((sid == s).astype(np.uint8), connectivity=8)
        for i in np.nonzero(st[1:, cv2.CC_STAT_AREA] <= 3)[0] + 1:
            m = (lab == i).astype(np.uint8)
            ring = (cv2.dilate(m, np.ones((3, 3), np.uint8)) > 0) & (m == 0) & (sid > 0)
            if ring.any() and gb.depth[m > 0].min() > np.median(gb.depth[ring]) + 0.002 * diag:
                out.append((int(s), int(st[i, 1]), int(st[i, 0])))
    return out


@pytest.mark.parametrize("path", [os.path.join(DATA, "occt_linkrods.step"), os.path.join(DATA, "occt_hammer.iges")],
                         ids=os.path.basename)
def test_no_surface_shows_through_a_crack(path, gl_ctx):
    """The linkrods (STEP, 37 trimmed faces) and the hammer (IGES, 45) at 1024 x 1024: with the
    faces tessellated apart, 14 and 18 specks of a farther surface showed through the cracks
    between them; the few left (at most 3) lie on silhouettes, under the outline's ink."""
    from gbuffer_npr.gbuffer import render_gbuffer

    scene = load_scene(path)
    gb = render_gbuffer(scene, size=(1024, 1024), ctx=gl_ctx)
    assert gb.foreground.sum() > 0.05 * gb.id.size
    specks = see_through_islands(scene, gb)
    assert len(specks) <= 3, specks


def _unshared(scene) -> float:
    from gbuffer_npr.trim import classify_boundaries

    return float(np.mean(~np.concatenate([c[2] for c in classify_boundaries(scene)])))


@pytest.mark.parametrize("path", SOLIDS[:2] + [os.path.join(DATA, "occt_linkrods.step")], ids=os.path.basename)
def test_closed_solids_share_their_trim_boundaries(path):
    """Every face of a closed solid meets a neighbour along all of its trims: at most 0.5% of the
    loop samples found unshared (a boundary line drawn where the faces join).  Edges running
    from a face's seam round to it again (its full circles) once counted as two points."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scene = load_scene(path)
    assert _unshared(scene) <= 0.005


def test_plate_full_circle_edges_are_shared(tmp_path):
    """A machined plate (holes and bosses with filleted rims, written by OpenCascade): the fillets'
    trims are whole circles from u = 0 to 2 pi.  Sampled by their ends, 85% of the top face's
    loop samples were unshared; measured along the surface, under 2%."""
    from benchmarks.cad_plate import write_plate

    step = write_plate(str(tmp_path), n=2)[0]
    scene = load_scene(step)
    assert len(scene.surfaces) == 20
    assert _unshared(scene) <= 0.02
