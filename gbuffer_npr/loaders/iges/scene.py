"""IGES files into a Scene: faces (144/142, 143/141, the 510 faces of 186 B-reps with their
508 loops) trimmed on their surfaces, one part per colour (`load_iges`)."""
from __future__ import annotations

import warnings
from collections import Counter
from dataclasses import dataclass

import numpy as np

from ...errors import InputError
from ...nurbs import NurbsSurface
from ...scene import Material, Part, Scene
from ...trim import closed_directions_many
from ..common import close, orient, sample_pieces, signed_area
from .lexer import ANALYTIC, CURVES, DEFAULT_COLOR, Entity, HANDLED, IgesFile, IgesWarning, MODEL_SPACE_TRIMS, STD_COLORS, SURFACES, Unbuildable, _unhandled_words
from .entities import Builder

def _color(f: IgesFile, e: Entity):
    if e.color < 0:
        c = f.entities.get(-e.color)
        if c is None or c.type != 314:
            f.fail(f"colour pointer {e.color} is not a 314 colour definition (wrong pointer)", e, e.line)
        f.need(c, 3, "colour definition")
        rgb = np.clip(f.floats(c, 0, 3) / 100.0, 0, 1)
        return tuple(float(x) for x in rgb)
    return STD_COLORS.get(e.color, DEFAULT_COLOR)


@dataclass
class Seg:
    """One piece of a boundary loop: curve pieces in parameter space ('uv', the IGES surface's
    parameters) or model space ('xyz', projected onto the surface), traversed reversed or not."""

    pieces: list
    space: str
    reverse: bool = False
    entity: Entity | None = None


def _nesting_orient(loops: list) -> list:
    """Loops ordered and turned by nesting: outermost first, counter-clockwise; a loop inside an
    odd number of others is a hole (clockwise).  The even-odd domain does not depend on it.
    The parity of the number of loops around each loop's probe point (its first segment's
    midpoint) is one even-odd pass over all the other loops' edges (`trim._even_odd_faces`)."""
    from ...trim import _even_odd_faces

    loops = sorted(loops, key=lambda lp: -abs(signed_area(lp)))
    if len(loops) < 2:
        return [orient(lp, ccw=True) for lp in loops]
    probes = np.array([0.5 * (lp[0] + lp[1]) if len(lp) > 1 else lp[0] for lp in loops])
    closed = [close(lp) for lp in loops]
    e0 = np.concatenate([lp[:-1] for lp in closed])
    e1 = np.concatenate([lp[1:] for lp in closed])
    el = np.repeat(np.arange(len(loops)), [len(lp) - 1 for lp in closed])
    y = np.concatenate([e0[:, 1], probes[:, 1]])
    span = float(y.max() - y.min())
    bands = 64.0 / span if span > 0 else 1.0
    odd = _even_odd_faces(probes, np.zeros(len(loops), np.int64), e0, e1, np.zeros(len(e0), np.int64), bands,
                          skip=(np.arange(len(loops)), el))
    return [orient(lp, ccw=not o) for lp, o in zip(loops, odd.tolist())]


def load_iges(path: str) -> Scene:
    """Load an IGES file into a Scene (one part per colour; trimmed surfaces carry `trim_loops`).

    Faces come from 144 trimmed surfaces (142 boundaries), 143 bounded surfaces (141
    boundaries), the 510 faces of 186 manifold solid B-reps (508 loops of 504 edges), and
    surfaces no such entity uses.  A boundary curve given only in model space (or preferred
    there) is projected onto its surface; loops crossing the seam of a closed surface are cut
    at it.  A face whose entities cannot be built is skipped with one warning naming each.

    Parameters
    ----------
    path : str
        An ASCII IGES file (.igs / .iges).

    Returns
    -------
    Scene
        Surfaces in millimetres, each with attribute `trim_loops` (list of closed (n, 2) uv
        polylines, outer counter-clockwise, holes clockwise) or None.

    Raises
    ------
    InputError
        Naming the file, the entity (DE number and type) and the line of any structural problem
        (sections, pointers, parameter counts).
    """
    f = IgesFile(path)
    b = Builder(f)
    ents = f.entities
    used_surf, used_curve = set(), set()
    faces = []  # (entities for colour, surface)
    failed = []  # "what: why" per face not built

    jobs = []  # the faces' arguments to `build`, collected first so their curves are sampled at once

    def build(owner: Entity, se: Entity, loops_segs, colour_chain, default_outer=False, sense=None, outward=None):
        used_surf.add(se.de)
        jobs.append((owner, se, loops_segs, colour_chain, default_outer, sense, outward))

    def build_face(built, owner: Entity, se: Entity, loops_segs, colour_chain, default_outer=False, sense=None,
                   outward=None, proj=None):
        """One face: surface entity se (`Builder.surface` gave `built`, or the exception it
        raised) trimmed by loops (lists of Seg); None loops: untrimmed.  sense: whether the
        face's normal agrees with the surface's within its shell (B-rep faces: its loops run
        counter-clockwise about that normal), else None; outward: whether the surface's normal
        points out of the solid (the shell's own flag applied too)."""
        try:
            if isinstance(built, Exception):
                raise built
            s = _trimmed_face(b, se, built, loops_segs, default_outer, sense, proj)
            if outward is not None and bool(outward) == (se.type in ANALYTIC):
                s = _reversed(s)  # S_u x S_v becomes the face's outward normal
        except Unbuildable as err:
            failed.append(f"{owner.type} DE {owner.de} ({err})" if owner is not se else str(err))
            return
        except InputError:  # structural: the whole file is refused
            raise
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as err:  # degenerate numbers in one face
            failed.append(f"{owner.type} DE {owner.de} (surface {se.type} DE {se.de}: {type(err).__name__}: {err})")
            return
        faces.append(([owner] + colour_chain + [se], s))

    for e in ents.values():
        if e.type == 144:
            f.need(e, 4, "trimmed surface")
            pts, n1, n2, pto = f.ints(e, 0, 4)
            if n2 < 0:
                f.fail(f"trimmed surface with {n2} inner boundaries", e, f._line(e, 2))
            f.need(e, 4 + n2, f"trimmed surface ({n2} inner boundaries)")
            se = f.get(pts, e, 0)
            bptrs = ([pto] if n1 != 0 else []) + f.ints(e, 4, n2)
            loops = []
            try:
                for k, ptr in enumerate(bptrs):
                    c = f.get(ptr, e, 3 if (k == 0 and n1 != 0) else 4 + k - (1 if n1 != 0 else 0))
                    if c.type != 142:
                        f.fail(f"boundary DE {c.de} is type {c.type}, not a curve on a parametric surface (142)", e,
                               f._line(e, 3))
                    used_curve.add(c.de)
                    loops.append([_seg_142(b, c, se)])
            except Unbuildable as err:
                used_surf.add(se.de)
                failed.append(f"144 DE {e.de} ({err})")
                continue
            build(e, se, loops, [], default_outer=(n1 == 0))
        elif e.type == 143:
            f.need(e, 3, "bounded surface")
            typ, sptr, n = f.ints(e, 0, 3)
            f.need(e, 3 + max(n, 0), f"bounded surface ({n} boundaries)")
            se = f.get(sptr, e, 1)
            loops = []
            try:
                for k in range(n):
                    c = f.get(e.params[3 + k], e, 3 + k)
                    if c.type != 141:
                        f.fail(f"boundary DE {c.de} is type {c.type}, not a boundary entity (141)", e, f._line(e, 3))
                    loops.append(_segs_141(b, c, se))
            except Unbuildable as err:
                used_surf.add(se.de)
                failed.append(f"143 DE {e.de} ({err})")
                continue
            build(e, se, loops or None, [])
        elif e.type == 186:
            for face_e, se, loops, chain, (sense, shell_agrees) in _brep_faces(b, e, failed, used_surf):
                build(face_e, se, loops, chain, sense=sense, outward=sense == shell_agrees)
    # independent surfaces not referenced by a face
    for e in ents.values():
        if e.type in SURFACES + (140,) and e.de not in used_surf and not _is_dependent(e):
            if e.type == 108:
                try:
                    if b.surface(e)[2] is None:
                        b.skipped["108 unbounded plane"] += 1
                        continue
                except Unbuildable as err:
                    failed.append(str(err))
                    continue
            build(e, e, None, [])
    _presample(b, jobs)
    built = []
    for job in jobs:
        try:
            built.append(b.surface(job[1]))
        except (Unbuildable, InputError, ArithmeticError, ValueError, np.linalg.LinAlgError) as err:
            built.append(err)  # raised again in its face's turn
    closed_directions_many([x[0] for x in built if isinstance(x, tuple) and isinstance(x[0], NurbsSurface)])
    proj = _preproject(b, jobs, built)
    for bt, job in zip(built, jobs):
        build_face(bt, *job, proj=proj)
    # unhandled entities, once
    counts = Counter()
    for e in ents.values():
        if e.type not in HANDLED:
            counts[_unhandled_words(e.type, e.form)] += 1
        elif e.type in CURVES and not _is_dependent(e):
            counts[f"{e.type} (independent curve, not drawn)"] += 1
    counts.update(b.skipped)
    if counts:
        listing = ", ".join(f"{k} x{v}" for k, v in sorted(counts.items()))
        warnings.warn(f"{path}: entities not drawn: {listing}", IgesWarning, stacklevel=2)
    if failed:
        more = f"; and {len(failed) - 10} more" if len(failed) > 10 else ""
        warnings.warn(f"{path}: {len(failed)} face{'s' if len(failed) != 1 else ''} not built: "
                      + "; ".join(failed[:10]) + more, IgesWarning, stacklevel=2)
    if not faces:
        raise InputError(f"{path}: no surfaces (entities 128, 144, 143, 186, 108, 114, 120, 122, 140) to draw"
                         + (f"; {failed[0]}" if failed else ""))
    parts, index = [], {}
    for chain, s in faces:
        owner = chain[0]
        col = DEFAULT_COLOR
        for c in chain:
            if c.color:
                col = _color(f, c)
                break
        if col not in index:
            index[col] = len(parts)
            parts.append(Part(name=f"colour {len(parts) + 1}", surfaces=[], material=Material(color=col)))
        k = len(parts[index[col]].surfaces) + 1
        s.where = f"{path}, part {index[col] + 1}, surface {k} ({owner.name()})"
        parts[index[col]].surfaces.append(s)
    scene = Scene(parts=parts, source=path)
    scene.units = "mm"
    scene.model_scale = f.model_scale
    return scene


def _reversed(s: NurbsSurface) -> NurbsSurface:
    """The same trimmed surface with u and v swapped: its normal S_u x S_v turned over."""
    r = NurbsSurface(s.degree_v, s.degree_u, s.knots_v, s.knots_u, s.control_points.transpose(1, 0, 2),
                     s.weights.T if s.weights is not None else None, where=s.where)
    loops = s.trim_loops
    r.trim_loops = _nesting_orient([lp[:, ::-1].copy() for lp in loops]) if loops else None
    return r


def _seg_142(b: Builder, c: Entity, se: Entity) -> Seg:
    """The curve of a 142: its parameter-space curve B, unless it is missing or the model-space
    curve C is preferred (PREF 2); then C, to be projected onto the surface."""
    f = b.f
    f.need(c, 5, "curve on a parametric surface")
    crtn, sptr, bptr, cptr, pref = f.ints(c, 0, 5)
    use_c = cptr != 0 and (bptr == 0 or pref == 2 or se.type in MODEL_SPACE_TRIMS)
    if use_c:
        ce = f.get(cptr, c, 3)
        return Seg(b.curve(ce), "xyz", False, ce)
    if bptr == 0:
        raise Unbuildable(c, "curve on a surface with neither a parameter-space nor a model-space curve")
    be = f.get(bptr, c, 2)
    return Seg(b.curve(be), "uv", False, be)


def _segs_141(b: Builder, c: Entity, se: Entity) -> list:
    """The curves of a 141 boundary, each with its sense; parameter-space curves where given and
    not less preferred (PREF 2), else the model-space curve."""
    f = b.f
    f.need(c, 4, "boundary")
    typ, pref, sptr, n = f.ints(c, 0, 4)
    segs, k = [], 4
    for _ in range(max(n, 0)):
        f.need(c, k + 3, f"boundary ({n} curves)")
        crv, sense, nk = f.ints(c, k, 3)
        f.need(c, k + 3 + nk, f"boundary ({n} curves)")
        pcs = f.ints(c, k + 3, nk)
        rev = sense == 2
        if typ == 1 and nk > 0 and pref != 2 and se.type not in MODEL_SPACE_TRIMS and all(pcs):
            pieces = []
            for j, pc in enumerate(pcs):
                pieces += b.curve(f.get(pc, c, k + 3 + j))
            segs.append(Seg(pieces, "uv", rev, c))
        else:
            ce = f.get(crv, c, k)
            segs.append(Seg(b.curve(ce), "xyz", rev, ce))
        k += 3 + nk
    return segs


def _brep_faces(b: Builder, e186: Entity, failed: list, used_surf: set):
    """(510 face, surface entity, loops of Seg, colour chain) of a 186 manifold solid B-rep:
    its outer shell and void shells (514), their faces (510) and loops (508) of edges (504,
    model-space curves, with parameter-space curves where the loop gives them)."""
    f = b.f
    f.need(e186, 3, "manifold solid B-rep object")
    shell, sof, nvoid = f.ints(e186, 0, 3)
    f.need(e186, 3 + 2 * max(nvoid, 0), "manifold solid B-rep object")
    shells = [f.get(shell, e186, 0)] + [f.get(e186.params[3 + 2 * k], e186, 3 + 2 * k) for k in range(nvoid)]
    # a shell's orientation flag: 1 its faces' normals (each with its own flag) point out of the
    # solid as given, 0 turned over (a void shell written as a solid of its own); the faces'
    # regions stay as their loops give them
    flags = [sof == 1] + [f.ints(e186, 4 + 2 * k, 1)[0] == 1 for k in range(nvoid)]
    for sh, shell_agrees in zip(shells, flags):
        if sh.type != 514:
            f.fail(f"shell pointer DE {sh.de} is type {sh.type}, not a shell (514)", e186, e186.line)
        f.need(sh, 1, "shell")
        (nf,) = f.ints(sh, 0, 1)
        f.need(sh, 1 + 2 * max(nf, 0), f"shell ({nf} faces)")
        for k in range(nf):
            fe = f.get(sh.params[1 + 2 * k], sh, 1 + 2 * k)
            if fe.type != 510:
                f.fail(f"face pointer DE {fe.de} is type {fe.type}, not a face (510)", sh, f._line(sh, 1 + 2 * k))
            f.need(fe, 3, "face")
            sptr, nl, outer = f.ints(fe, 0, 3)
            f.need(fe, 3 + max(nl, 0), f"face ({nl} loops)")
            se = f.get(sptr, fe, 0)
            loops = []
            try:
                for j in range(nl):
                    le = f.get(fe.params[3 + j], fe, 3 + j)
                    if le.type != 508:
                        f.fail(f"loop pointer DE {le.de} is type {le.type}, not a loop (508)", fe, f._line(fe, 3 + j))
                    segs = _segs_508(b, le, se)
                    if segs:
                        loops.append(segs)
            except Unbuildable as err:
                used_surf.add(se.de)
                failed.append(f"510 DE {fe.de} ({err})")
                continue
            yield fe, se, (loops or None), [sh, e186], (f.ints(sh, 2 + 2 * k, 1)[0] == 1, shell_agrees)


def _segs_508(b: Builder, le: Entity, se: Entity) -> list:
    f = b.f
    f.need(le, 1, "loop")
    (n,) = f.ints(le, 0, 1)
    segs, k = [], 1
    for _ in range(max(n, 0)):
        f.need(le, k + 5, f"loop ({n} edges)")
        typ = f.ints(le, k, 1)[0]
        lst = f.get(le.params[k + 1], le, k + 1)
        ndx, of, nk = f.ints(le, k + 2, 3)
        f.need(le, k + 5 + 2 * nk, f"loop ({n} edges)")
        pcs = [f.ints(le, k + 5 + 2 * j + 1, 1)[0] for j in range(nk)]
        k0, k = k, k + 5 + 2 * nk
        if typ == 1:  # a vertex: no curve
            continue
        if lst.type != 504:
            f.fail(f"edge list pointer DE {lst.de} is type {lst.type}, not an edge list (504)", le, f._line(le, k0 + 1))
        f.need(lst, 1, "edge list")
        (ne,) = f.ints(lst, 0, 1)
        if not 1 <= ndx <= ne:
            f.fail(f"edge index {ndx} outside the edge list DE {lst.de} (1..{ne})", le, f._line(le, k0 + 2))
        f.need(lst, 1 + 5 * ne, f"edge list ({ne} edges)")
        rev = of == 0
        if pcs and all(pcs) and se.type not in MODEL_SPACE_TRIMS:
            pieces = []
            for j, pc in enumerate(pcs):
                pieces += b.curve(f.get(pc, le, k0 + 5 + 2 * j + 1))
            segs.append(Seg(pieces, "uv", rev, le))
        else:
            ce = f.get(lst.params[1 + 5 * (ndx - 1)], lst, 1 + 5 * (ndx - 1))
            segs.append(Seg(b.curve(ce), "xyz", rev, ce))
    return segs


def _trimmed_face(b: Builder, se: Entity, built, loops_segs, default_outer: bool, sense=None,
                  proj=None) -> NurbsSurface:
    """The NurbsSurface of se with trim loops from the segments (see load_iges); proj: the
    model-space segments' projections onto the surface (`_preproject`), where made already."""
    from ...trim import clamp_uv, fit_loops_to_domain, segment

    if built[0] == "analytic":
        pts = [b.sample(sg.pieces, None) * b.mm for segs in (loops_segs or []) for sg in segs
               if sg.space == "xyz"]
        built = b.analytic(se, np.concatenate(pts) if pts else None)
    if built[0] == "plane":
        _, frame, bound = built
        if loops_segs is None:
            if bound is None:
                raise Unbuildable(se, "unbounded plane with no boundary")
            loops = [bound]
        else:
            loops = [_loop_points(b, segs, None, None, frame) for segs in loops_segs]
        loops = [lp for lp in loops if len(lp) >= 4]
        if not loops:
            raise Unbuildable(se, "plane whose boundary has no extent")
        where = f"{b.f.path}, {se.name()}"
        try:
            s = frame.patch(loops, where)
        except InputError as err:
            raise Unbuildable(se, str(err)) from None
        s.trim_loops = _nesting_orient(loops)
        return s
    s, uvmap, rect = built
    (u0, u1), (v0, v1) = s.domain
    if loops_segs is None:
        s.trim_loops = [rect] if rect is not None else None
        return s
    loops = []
    if default_outer:
        loops.append(rect if rect is not None else np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1], [u0, v0]]))
    xyz = [sg for segs in loops_segs for sg in segs if sg.space == "xyz"]
    if proj is None or any(id(sg) not in proj for sg in xyz):
        proj = _projected(b, s, xyz)
    for segs in loops_segs:
        lp = _loop_points(b, segs, s, uvmap, None, proj)
        if len(lp) >= 4:
            loops.append(lp)
    # a B-rep loop runs counter-clockwise about its face's normal, so the face lies to its left in
    # (u, v) when that normal is S_u x S_v: the IGES surface's own for 128, the opposite of it for
    # the 192-198 revolutions built here (u along the generatrix, v around the axis)
    left = None if sense is None else bool(sense) != (se.type in ANALYTIC)
    loops = fit_loops_to_domain(s, loops, left)
    if not loops:
        raise Unbuildable(se, "trim loops with no area inside the surface's domain")
    loops = [clamp_uv(s, lp) for lp in loops]
    s.trim_loops = _nesting_orient(loops)
    P = np.concatenate(loops)
    return segment(s, (P[:, 0].min(), P[:, 0].max(), P[:, 1].min(), P[:, 1].max()))


FLOOR_TOL = 1e-6  # model-space boundary curves sampled to at least this of their extent (`_presample`)
PROJECT_TOL = 1e-5  # model-space boundary samples thinned to this (of the boundaries' extent) before projection


def _preproject(b: Builder, jobs: list, built: list) -> dict:
    """Every face's model-space boundary segments projected onto its surface in one call
    (`trim.project_points_many`, each point stopping once converged), each segment first thinned
    to PROJECT_TOL of the extent of all of them; the analytic surfaces sized to their boundaries
    first (their entries in `built` replaced; a failure stored there, raised again in its face's
    turn).  Returns id(segment) -> (uv, distances)."""
    from ...trim import project_points_many

    surfs, segs = [], []
    for k, (bt, job) in enumerate(zip(built, jobs)):
        if isinstance(bt, Exception) or job[2] is None:
            continue
        se = job[1]
        xyz = [sg for sgs in job[2] for sg in sgs if sg.space == "xyz"]
        if bt[0] == "analytic":
            try:
                pts = [b.sample(sg.pieces, None) * b.mm for sg in xyz]
                bt = built[k] = b.analytic(se, np.concatenate(pts) if pts else None)
            except (Unbuildable, InputError, ArithmeticError, ValueError, np.linalg.LinAlgError) as err:
                built[k] = err
                continue
        if bt[0] == "plane" or not xyz:
            continue
        surfs.append(bt[0])
        segs.append(xyz)
    if not segs:
        return {}
    from ...trim import simplify_loops

    flat = [sg for xyz in segs for sg in xyz]
    X = [b.sample(sg.pieces, None) * b.mm for sg in flat]
    # each segment thinned to PROJECT_TOL of the model's size (the samples are to 1e-5 of the
    # piece's own extent: a small circle's hundreds of points), then projected
    Xa = np.concatenate(X)
    tol = PROJECT_TOL * max(float(np.max(np.ptp(Xa, axis=0))), 1e-300)
    lid = np.repeat(np.arange(len(X)), [len(x) for x in X])
    keep = simplify_loops(lid, Xa, np.full(len(Xa), tol), Xa, max_len=np.inf, min_points=1)
    X = np.split(Xa[keep], np.flatnonzero(np.diff(lid[keep])) + 1)
    owner = np.repeat(np.arange(len(segs)), [len(xyz) for xyz in segs])  # each segment's face
    sid = np.repeat(owner, [len(x) for x in X])
    uv, dist = project_points_many(surfs, sid, np.concatenate(X), per_point=True)
    cut = np.cumsum([len(x) for x in X])[:-1]
    return {id(sg): r for sg, r in zip(flat, zip(np.split(uv, cut), np.split(dist, cut)))}


def _projected(b: Builder, s, segs: list) -> dict:
    """The model-space segments of a face projected onto its surface s in one call
    (`trim.project_points`, each segment a group of its own): id(segment) -> (uv, distances)."""
    from ...trim import project_points

    if not segs:
        return {}
    X = [b.sample(sg.pieces, None) * b.mm for sg in segs]
    uv, dist = project_points(s, np.concatenate(X), groups=np.repeat(np.arange(len(X)), [len(x) for x in X]))
    cut = np.cumsum([len(x) for x in X])[:-1]
    return {id(sg): r for sg, r in zip(segs, zip(np.split(uv, cut), np.split(dist, cut)))}


def _loop_points(b: Builder, segs: list, s, uvmap, frame, proj=None) -> np.ndarray:
    """Closed uv polyline of a loop's segments, in the NURBS surface's parameters; model-space
    segments projected onto s (or taken from `proj`, `_projected`'s results)."""

    chunks = []
    for seg in segs:
        if seg.space == "uv":
            tol = _uv_tol(seg)
            parts = []
            for piece in seg.pieces:  # each piece by itself: a composite may jump by a period
                uv = b.sample([piece], tol, dims=2)
                if uvmap is not None:
                    u, v = uvmap(uv[:, 0], uv[:, 1])
                    uv = np.stack([u, v], -1)
                if parts and s is not None:
                    from ...trim import shift_to_join

                    uv = shift_to_join(s, parts[-1][-1], uv)
                parts.append(uv)
            uv = np.concatenate(parts)
        else:
            if frame is not None:
                uv = frame.uv(b.sample(seg.pieces, None) * b.mm)
            else:
                uv, dist = (proj or _projected(b, s, [seg]))[id(seg)]
                lo, hi = s.bounds()
                size = float(np.linalg.norm(hi - lo))
                if dist.max() > 1e-2 * size:
                    raise Unbuildable(seg.entity, f"model-space curve lies up to {dist.max():.4g} mm from its "
                                                  f"surface (size {size:.4g} mm)")
        if seg.reverse:
            uv = uv[::-1]
        chunks.append((uv, seg.space))
    if not chunks:
        return np.zeros((0, 2))
    out = _chain(chunks)
    if s is not None:  # across the seams of closed directions: each piece joins the previous one
        from ...trim import join_poles, shift_to_join, unwrap

        for k, (c, space) in enumerate(chunks):
            c = unwrap(s, join_poles(s, out[k])) if space == "xyz" else out[k]
            out[k] = shift_to_join(s, out[k - 1][-1], c) if k else c
    return close(np.concatenate(out))


def _uv_tol(seg: Seg) -> float:
    """A parameter-space segment's sampling tolerance: 1e-5 of its pieces' extent."""
    return 1e-5 * max(float(np.max(np.ptp(np.concatenate([p.points for p in seg.pieces])[:, :2], axis=0))), 1e-300)


def _presample(b: Builder, jobs: list) -> None:
    """Every face's boundary pieces sampled in one pass (`Builder.presample`): parameter-space
    pieces one by one to their segment's tolerance, model-space segments as wholes."""
    req = []
    for job in jobs:
        for segs in job[2] or []:
            for sg in segs:
                if sg.space == "uv":
                    req += [([p], _uv_tol(sg), 2) for p in sg.pieces]
                else:
                    req.append((sg.pieces, None, 3))
    # model-space curves to 1e-6 of all of them together at least: a small circle of a large part
    # needs no more points than the part's size asks for (its samples are projected one by one)
    xyz = [p.points[:, :3] for pieces, _, d in req if d == 3 for p in pieces]
    if xyz:
        P = np.concatenate(xyz)
        b.floor3 = FLOOR_TOL * float(np.max(np.ptp(P, axis=0)))
    b.presample(req)


def _chain(chunks: list) -> list:
    """Parameter-space pieces of a loop turned so that each starts where the previous ends.
    Writers differ on whether a loop's parameter-space curves follow the loop or their edge's
    model-space curve (I-DEAS: the loop); the nearer joint decides.  Projected pieces keep the
    direction the loop gives them."""
    out = [c for c, _ in chunks]
    if len(out) < 2:
        return out
    for k, (c, space) in enumerate(chunks):
        if space != "uv":
            continue
        prev = out[k - 1]
        nxt = out[(k + 1) % len(out)]
        keep = (np.linalg.norm(c[0] - prev[-1]) + np.linalg.norm(c[-1] - nxt[0]) if k else
                min(np.linalg.norm(c[-1] - nxt[0]), np.linalg.norm(c[-1] - nxt[-1])))
        flip = (np.linalg.norm(c[-1] - prev[-1]) + np.linalg.norm(c[0] - nxt[0]) if k else
                min(np.linalg.norm(c[0] - nxt[0]), np.linalg.norm(c[0] - nxt[-1])))
        if flip < keep:
            out[k] = c[::-1]
    return out


def _is_dependent(e: Entity) -> bool:
    """Directory status 'subordinate entity switch' (columns 67-68): 01/03 physically dependent."""
    sub = e.status[2:4] if len(e.status) >= 4 else "00"
    return sub.strip() in ("01", "03")


__all__ = ["IgesFile", "IgesWarning", "load_iges", "orient", "sample_pieces", "signed_area"]
