"""The renderer: tessellation -> G-buffer -> GPU edges -> GPU composite, into an offscreen image
or any moderngl framebuffer (the preview window's screen).  It composes the passes and owns
their GPU resources; the passes do not know where the frame goes.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import moderngl
import numpy as np

from .camera import Camera
from .edges import DEPTH_JUMP_PX
from .frame import Frame
from .gbuffer import GBufferPass
from .gl import ProgramCache, set_uniforms
from .scene import Light, Scene, Style, line_widths
from .shading import SHADING_MODES, metal_axes, metal_bands, metal_white_bands

TILE = 8  # block size of the line pass: it draws only the blocks that a line touches
TILE_REACH = 3  # the line radius the edge pass lists tiles for when not told (widths up to 7 px)
PASS0 = 2  # first edge pass number (tile flags: 0 cleared, 1 written by line_tiles.frag)
EDGES_UNIT = 6  # image unit of the edge bits in the line passes (lines.frag, line_tiles.frag)
CROSS_UNITS = (6, 7)  # image units of the crossings (horizontal, vertical pairs): edges.frag, cross_list.comp, strokes_cells.comp
DIST_UNITS = (0, 1, 4)  # image units of the strokes' distance images (stroke_dist.glsl)
OUT_UNIT = 6  # image unit of the shaded image the strokes draw into (strokes.comp)
PASS_BITS = 20  # crossings keep 12 of 32 bits for t, kinds and the placed flag, the pass number the rest
#: an empty list behind an indirect dispatch (cross_list.glsl, stroke_cells.glsl): (0, 1, 1) groups, count 0
EMPTY_DISPATCH = np.array([0, 1, 1, 0], np.uint32).tobytes()
BLEND_LINES = (moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA)  # lines.frag's premultiplied output


@dataclass
class MeshEntry:
    """A tessellation made current in a Renderer, with what its passes derive from it.

    mesh: the Mesh; camera, size: the view it was tessellated for (None: any view, e.g. a
    window's world-space tolerance); axes: per-surface metal axes (`shading.metal_axes`);
    geometry: the surfaces it was made from (`scene_geometry`), what the renderer's mesh cache
    compares; tol_px: its tolerance in pixels (None for a world-space one); zrange and
    zrange_camera: the view-depth range of the mesh for that camera (the depth line weight);
    boundary: the mesh's open boundary traced on its surfaces, world pieces (n, 2, 3) and their
    part numbers (n,) (`mesh_edges.boundary_segments`), made when a pass first needs it.
    """

    mesh: object
    camera: Camera | None
    size: tuple | None
    axes: dict
    geometry: tuple = ()
    tol_px: float | None = None
    zrange: tuple = (0.0, 1.0)
    zrange_camera: Camera | None = None
    boundary: tuple | None = None

    @classmethod
    def of(cls, mesh, scene: Scene | None = None, camera: Camera | None = None, size=None,
           tol_px: float | None = None) -> "MeshEntry":
        """Wrap a Mesh (tessellated from `scene`, for `camera` and `size` when given)."""
        return cls(mesh, camera, None if size is None else tuple(size), metal_axes(mesh),
                   scene_geometry(scene) if scene is not None else (), tol_px)


def scene_geometry(scene: Scene) -> tuple:
    """What a scene's tessellation depends on: its surfaces, grouped by part (the objects
    themselves; a cache that holds them compares them with `is`, so an address reused by a new
    scene never matches an old entry)."""
    return tuple(tuple(p.surfaces) for p in scene.parts)


def _same_geometry(a: tuple, b: tuple) -> bool:
    return len(a) == len(b) and all(len(x) == len(y) and all(s is t for s, t in zip(x, y)) for x, y in zip(a, b))


@functools.lru_cache(maxsize=8)
def _bands_bytes(seed: int) -> bytes:
    return metal_bands(seed).tobytes()


def line_radius(widths: np.ndarray, style: Style) -> int:
    """Half-size of the composite's line search: the largest integer offset k with coverage,
    i.e. k < w/2 + 1/2 for the widest line w (a line's disc covers a pixel centre at distance
    d by clamp(w/2 + 1/2 - d, 0, 1)); 'depth' weights may widen lines by thin_ratio > 1."""
    w = float(widths.max())
    if style.line_weights == "depth":
        w *= max(1.0, float(style.thin_ratio))
    return max(1, int(math.ceil(0.5 * w + 0.5)) - 1)


def tile_reach(radius: int, style: Style) -> int:
    """How far from a marked pixel the line pass draws: its search radius, plus one for strokes
    (a crossing lies up to a pixel beyond the marked pixel of its pair)."""
    return int(radius) + (1 if style.subpixel_lines else 0)


class Renderer:
    """Draws scenes with one GL context: G-buffer, edges and composite passes.

    A renderer owns every GL object it creates (programs, textures, framebuffers, buffers) and
    releases them all in `release()`, which `with Renderer(ctx) as r:` calls on the way out,
    errors included.  The context stays the caller's.

    Parameters
    ----------
    ctx : moderngl.Context

    Examples
    --------
    >>> with Renderer(create_context()) as r:                          # doctest: +SKIP
    ...     f = r.frame(scene, size=(512, 512), gbuffer=True, edges=True)
    >>> f.image.shape, f.gbuffer.depth.shape, f.edges.lines.sum() > 0  # doctest: +SKIP
    ((512, 512, 3), (512, 512), True)
    """

    def __init__(self, ctx):
        self.ctx = ctx
        self.gpass = GBufferPass(ctx)
        self._programs = ProgramCache(ctx)
        self._cull_fbo = None  # no colour, the G-buffer's depth buffer: passes on the foreground only
        self._cull_key = None
        self._tile_list = None  # line_list.glsl: indirect draw command + listed tiles
        self._quads: dict = {}
        self._mesh: MeshEntry | None = None  # the mesh cache (`mesh_for`)
        self._edges_fbo = None
        self._edges_tex = None
        self._cross = None  # (horizontal, vertical) crossing images, r32ui: t8 | kinds << 8 | placed << 11 | pass << 12
        self._cross_fbos = None
        self._dist = None  # strokes: distances to the nearest line of each kind (stroke_dist.glsl), r32ui
        self._dist_fbos = None
        self._cross_list = None  # the edge pass's crossings, listed for the strokes (cross_list.glsl)
        self._cross_listed = None  # the edge pass whose crossings the list holds
        self._cell_list = None  # strokes: the dual cells that hold a segment (stroke_cells.glsl)
        self._out_fbo = None
        self._out_tex = None
        self._out_key = None
        self._out_clear_fbo = None
        self._tables = None
        self._tables_key = None
        self._tiles_tex = None
        self._tiles_fbo = None
        self._tiles_radius = -1  # the line radius the tile flags cover
        # the edge pass's number: the tile flags hold the pass that listed them and the edge bits
        # carry the pass that marked them (bits | pass << 3), so neither needs a clear per frame
        # (a clear of either costs a full-image write every frame)
        self._pass_no = PASS0
        self._box_key, self._box = None, None  # the foreground passes' scissor box, per view
        self._pieces = None  # line pieces in this view: the boundary's, then the contour's (pieces.comp)
        self._pieces_count = None  # pieces.comp's indirect dispatch and the number of pieces
        self._contour_key = None  # (pieces buffer, its mesh entry, vertex buffers, size) contours.comp last filled it for
        self._pieces_entry = None  # the mesh entry whose boundary the pieces buffer holds
        self._pieces_origin = np.zeros(3)  # the world point its positions are relative to
        self._pieces_ready = None  # (entry, camera, size, boundary pieces) the buffer holds pieces for
        self.scene: Scene | None = None
        self.entry: MeshEntry | None = None
        self.camera: Camera | None = None
        self.size = None

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    # ------------------------------------------------------------------ programs and uniforms
    def _program(self, vert: str, frag: str, defines: dict | None = None):
        """The program of these shaders and defines, compiled once per renderer."""
        return self._programs.get(vert, frag, defines)

    _set = staticmethod(set_uniforms)

    # ------------------------------------------------------------------ tessellation
    def mesh_for(self, scene: Scene, camera: Camera, size, tol_px: float = 0.5, reuse: bool = False) -> MeshEntry:
        """The tessellation of `scene` for this view.

        One mesh is kept: it is reused when it was made from the same surfaces (`scene_geometry`,
        compared by identity: a scene with other materials or style but the same surfaces shares
        it) at the same tolerance, and for the same camera and size unless `reuse=True` (a
        window re-tessellates only when asked); otherwise the scene is tessellated again (the
        tolerance is in pixels of this view).
        """
        from .tessellate import tessellate

        e = self._mesh
        size = tuple(size)
        if (e is not None and e.tol_px == float(tol_px) and _same_geometry(e.geometry, scene_geometry(scene))
                and (reuse or (e.camera == camera and e.size == size))):
            return e
        self._mesh = None  # one scene at a time: the old mesh goes before the new one is made
        mesh = tessellate(scene, camera, size, tol_px=tol_px)
        self._mesh = MeshEntry.of(mesh, scene, camera, size, float(tol_px))
        return self._mesh

    def use_mesh(self, scene: Scene, entry: MeshEntry, camera: Camera, size) -> None:
        """Make a mesh made elsewhere (a window's background tessellation) current for `scene`
        drawn with `camera` (near/far fitted) at `size`; the next passes draw it."""
        self.scene, self.entry, self.camera, self.size = scene, entry, camera, (int(size[0]), int(size[1]))

    def prepare(self, scene: Scene, camera: Camera | None, size, tol_px: float = 0.5, reuse: bool = False) -> Camera:
        """Resolve the camera (near/far fitted) and make the mesh current; returns the camera."""
        size = (int(size[0]), int(size[1]))
        cam = scene.resolved_camera(size, camera)
        self.entry = self.mesh_for(scene, cam, size, tol_px, reuse)
        self.scene, self.camera, self.size = scene, cam, size
        return cam

    # ------------------------------------------------------------------ passes
    def draw_gbuffer(self, camera: Camera | None = None, size=None, with_uv: bool | None = None,
                     pieces: bool = True) -> None:
        """The G-buffer pass; `with_uv` None: the surface and uv targets only when a part is metal
        (the only reader in a frame).  `pieces`: also find the view's line pieces, which the next
        edge pass places its contour crossings on (`_contour_pieces`; per-pixel lines read no
        crossings)."""
        cam = camera or self.camera
        size = tuple(size or self.size)
        self.camera, self.size = cam, size
        if with_uv is None:
            with_uv = (self.scene.has_metal or self.scene.has_surface_colors) if self.scene is not None else True
        if pieces:
            self._contour_pieces()
        else:
            self._pieces_ready = None
        self.gpass.draw(self.entry.mesh, cam, size, with_uv=with_uv)

    def read_gbuffer(self):
        """The whole G-buffer (CONTRACT arrays) of the last drawn view (redrawn with every target
        if the last draw left surface and uv out)."""
        if not self.gpass.with_uv:
            self.draw_gbuffer(self.gpass.camera, self.gpass.size, with_uv=True)
        return self.gpass.read()

    def _bind_gbuffer(self, prog) -> None:
        """The G-buffer targets as read-only images on the units gbuffer_fetch.glsl names (2 geom,
        3 part, 4 surface, 5 uv), and the view uniforms `prog` declares."""
        t = self.gpass.targets
        for unit, tex in ((2, t.geom), (3, t.part), (4, t.surface), (5, t.uv)):
            tex.bind_to_image(unit, read=True, write=False)
        W, H = self.size
        cam = self.camera
        self._set(prog, {"u_size": (W, H), "u_ortho": bool(cam.is_ortho), "u_focal": float(cam.focal_px(H))})

    def _quad(self, prog):
        """The attribute-less vertex array of a full-screen or tile program (kept with it: programs
        live as long as the renderer)."""
        vao = self._quads.get(prog.glo)
        if vao is None:
            vao = self._quads[prog.glo] = self.ctx.vertex_array(prog, [])
        return vao

    def _edge_program(self, subpixel: bool, tone: tuple | None, listed: bool = False):
        """edges.frag; `listed`: it also lists the crossings it stores (cross_list.glsl)."""
        defines = {"TILE": TILE, "FULLSCREEN_Z": -1.0, "SUBPIXEL": int(bool(subpixel)), "SHADE": int(tone is not None),
                   "CROSS_LIST": int(bool(listed))}
        if tone is not None:
            defines.update(zip(("HAS_METAL", "MODE", "HIGHLIGHTS", "SURF_COLOR"), (int(x) for x in tone)))
        return self._program("fullscreen.vert", "edges.frag", defines)

    def draw_edges(self, crease_angle: float = 40.0, subpixel: bool = False,
                   depth_jump_px: float = DEPTH_JUMP_PX, line_radius: int = TILE_REACH) -> None:
        """The GPU edge pass into an R8UI bit mask (1 contour, 2 crease, 4 part).

        It also lists the TILE x TILE blocks within `line_radius` (+1) pixels of a marked pixel,
        the only blocks the composite's line pass draws (line_list.glsl).
        """
        self._edge_pass(self._edge_program(subpixel, None), crease_angle, depth_jump_px, line_radius)

    def _edge_pass(self, prog, crease_angle, depth_jump_px, line_radius, fbo=None, listed: bool = False) -> None:
        """The edge pass with `prog` (`_edge_program`; `listed` as it was made with)."""
        ctx = self.ctx
        if self._edges_tex is None or self._edges_tex.size != self.size:
            for o in (self._edges_fbo, self._edges_tex):
                if o is not None:
                    o.release()
            self._edges_tex = ctx.texture(self.size, 1, dtype="u4")
            self._edges_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._edges_fbo = ctx.framebuffer(color_attachments=[self._edges_tex])
            self._edges_fbo.use()
            self._edges_fbo.clear(0.0, 0.0, 0.0, 0.0)  # integer targets: 0 only
            for o in (*(self._cross_fbos or ()), *(self._cross or ())):
                o.release()
            self._cross = tuple(ctx.texture(self.size, 1, dtype="u4") for _ in range(2))
            self._cross_fbos = tuple(ctx.framebuffer(color_attachments=[t]) for t in self._cross)
            for fb in self._cross_fbos:
                fb.use()
                fb.clear(0.0, 0.0, 0.0, 0.0)
            if self._cross_list is not None:
                self._cross_list.release()
            self._cross_list = ctx.buffer(reserve=16 + 8 * self.size[0] * self.size[1])
        self._ensure_tiles()
        self._next_pass()
        prog["u_pass"].value = self._pass_no
        self._reset_tile_list()
        self._edges_tex.bind_to_image(0, read=False, write=True)
        self._tiles_tex.bind_to_image(1, read=True, write=True)
        for unit, tex in zip(CROSS_UNITS, self._cross):
            tex.bind_to_image(unit, read=False, write=True)
        if listed:
            self._reset_cross_list()
        self._cross_listed = self._pass_no if listed else None
        self._bind_gbuffer(prog)
        W, H = self.size
        cam = self.camera
        prog["u_thr"].value = float(np.float32(depth_jump_px * cam.ortho_height / H) if cam.is_ortho
                                    else np.float32(depth_jump_px / cam.focal_px(H)))
        prog["u_cos_crease"].value = float(np.float32(np.cos(np.radians(crease_angle))))
        line_radius = max(int(line_radius), 1)
        prog["u_reach"].value = line_radius + 1
        self._foreground_pass(prog, fbo)
        ctx.memory_barrier()  # edge bits (image loads), the tile list (storage, indirect command) next
        self._tiles_radius = line_radius
        self._pieces_pass()

    def line_pieces(self, contour: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The line pieces of the current mesh in this view, as the pieces pass uses them: pieces
        (n, 2, 3) of (x, y, view depth) in pixel coordinates (row 0 at the top) and their part
        numbers (n,): the open boundary's, then (`contour`) the smooth contour's, computed here in
        numpy as shaders/contours.comp computes them on the GPU (`edges.refine_crossings` and
        `detect_edges(..., pieces=...)` take them)."""
        from .mesh_edges import contour_segments, project_segments, project_view_segments

        segs, parts = self._boundary_world()
        pieces, parts = project_segments(segs, self.camera, self.size, parts)
        if contour:
            cv, cparts = contour_segments(self.entry.mesh, self.camera)
            cp, cparts = project_view_segments(cv, self.camera, self.size, cparts)
            pieces, parts = np.concatenate([pieces, cp]), np.concatenate([parts, cparts])
        return pieces, parts

    def _boundary_world(self) -> tuple[np.ndarray, np.ndarray]:
        from .mesh_edges import boundary_segments

        e = self.entry
        if e.boundary is None:
            e.boundary = boundary_segments(e.mesh, self.scene.surfaces)
        return e.boundary

    def _contour_pieces(self) -> None:
        """The line pieces of this view (mesh_edges) for the pieces pass: the open boundary's sit
        in the pieces buffer (`_upload_boundary`), and contours.comp appends the smooth contour's,
        found on the G-buffer pass's vertex buffers, one invocation a triangle.  It needs only
        those, so it runs before the G-buffer draw: on llvmpipe a dispatch first finishes the
        drawing queued before it.  A view drawn again (the same mesh, camera and size) keeps the
        pieces its last frame found."""
        self._pieces_ready = None
        if self.entry is None or self.scene is None or self.entry.mesh.n_triangles == 0:
            return
        W, H = self.size
        cam = self.camera
        bufs = self.gpass.upload(self.entry.mesh, cam)
        nt = int(bufs.n_triangles)
        nb = self._upload_boundary(nt)
        key = (self._pieces, self._pieces_entry, bufs, self.size)
        last = self._contour_key  # the objects compared by identity (MeshEntry compares fields), the size by value
        if last is not None and all(a is b for a, b in zip(last[:3], key[:3])) and last[3] == key[3]:
            self._pieces_ready = (self.entry, cam, self.size, nb)  # this view's pieces are in the buffer
            return
        self._contour_key = None
        self._pieces_count.write(np.array([(nb + 63) // 64, 1, 1, nb], np.uint32).tobytes())
        comp = self._programs.compute("contours.comp")
        for unit, b in ((0, bufs.buffers[0]), (1, bufs.buffers[1]), (2, bufs.buffers[3]), (3, bufs.ibo),
                        (4, self._pieces), (5, self._pieces_count), (6, bufs.vertex_g)):
            b.bind_to_storage_buffer(unit)
        groups = (nt + 127) // 128  # contours.comp's local size
        gx = min(groups, 65535)
        self._set(comp, {"u_size": (W, H), "u_ortho": bool(cam.is_ortho), "u_focal": float(cam.focal_px(H)),
                         "u_n_triangles": nt, "u_row": gx * 128, "u_near": float(cam.near or 0.0),
                         "u_capacity": nb + nt})
        comp.run(gx, (groups + gx - 1) // gx)  # the edge pass's barrier orders its writes before pieces.comp
        self._pieces_ready = (self.entry, cam, self.size, nb)
        self._contour_key = key

    def _pieces_pass(self) -> None:
        """Contour crossings onto the line pieces of this view (`_contour_pieces`): pieces.comp,
        an indirect dispatch over them all, moves each contour crossing a piece crosses onto it
        (line_pieces.glsl).  Compute, not drawn quads: llvmpipe's cost per small triangle would
        be most of the pass."""
        ready = self._pieces_ready
        if ready is None or ready[0] is not self.entry or ready[1] != self.camera or ready[2] != self.size:
            return
        ctx = self.ctx
        cam = self.camera
        nb = ready[3]
        comp = self._programs.compute("pieces.comp")
        for unit, tex in zip(CROSS_UNITS, self._cross):
            tex.bind_to_image(unit, read=True, write=True)
        self._bind_gbuffer(comp)
        self._pieces.bind_to_storage_buffer(4)
        self._pieces_count.bind_to_storage_buffer(5)
        R = np.asarray(cam.rotation, np.float64)
        offset = R @ (self._pieces_origin - np.asarray(cam.eye, np.float64))
        self._set(comp, {"u_pass": self._pass_no, "u_n_world": nb, "u_near": float(cam.near or 0.0),
                         "u_rotation": tuple(R.T.astype(np.float32).ravel().tolist()),
                         "u_offset": tuple(float(x) for x in offset)})
        comp.run_indirect(self._pieces_count)
        ctx.memory_barrier()  # the crossings, before the strokes read them

    def _upload_boundary(self, nt: int) -> int:
        """The open boundary's pieces in the pieces buffer (once per mesh: world positions less the
        mesh's origin, float32, projected by pieces.comp), with room after them for `nt` contour
        pieces; returns their number."""
        ctx = self.ctx
        e = self.entry
        segs, parts = self._boundary_world()
        nb = len(segs)
        need = 32 * (nb + nt)
        fresh = self._pieces is None or self._pieces.size < need
        if fresh:
            for o in (self._pieces, self._pieces_count):
                if o is not None:
                    o.release()
            self._pieces = ctx.buffer(reserve=max(need, 4096), dynamic=True)
            self._pieces_count = ctx.buffer(reserve=16)
        if fresh or self._pieces_entry is not e:
            P = np.asarray(e.mesh.positions, np.float64)
            self._pieces_origin = 0.5 * (P.min(0) + P.max(0)) if len(P) else np.zeros(3)
            if nb:
                data = np.zeros((nb, 8), np.float32)
                data[:, 0:3], data[:, 4:7] = segs[:, 0] - self._pieces_origin, segs[:, 1] - self._pieces_origin
                data[:, 3] = parts.astype(np.uint32).view(np.float32)
                self._pieces.write(data.tobytes())
            self._pieces_entry = e
        return nb

    def _next_pass(self) -> None:
        """Number the edge pass about to run.  Tile flags and edge bits start cleared (0) and
        line_tiles.frag writes flags 0 or 1, so numbers start at PASS0 = 2; at 2^20 (the crossings
        and the strokes' distances keep 12 of 32 bits) all of them are cleared and numbering
        starts over."""
        self._pass_no += 1
        if self._pass_no >= 2**PASS_BITS:
            for f in (self._tiles_fbo, self._edges_fbo, *self._cross_fbos, *(self._dist_fbos or ())):
                f.use()
                f.clear(0.0, 0.0, 0.0, 0.0)
            self._pass_no = PASS0

    def _cull_framebuffer(self):
        """A framebuffer of the G-buffer's depth buffer alone, depth writes off."""
        z = self.gpass.targets.zbuffer
        if self._cull_key is not z:
            if self._cull_fbo is not None:
                self._cull_fbo.release()
            self._cull_fbo = self.ctx.framebuffer(depth_attachment=z)
            self._cull_fbo.depth_mask = False
            self._cull_key = z
        return self._cull_fbo

    def _foreground_pass(self, prog, fbo=None, func: str = "<") -> None:
        """A full-screen pass (FULLSCREEN_Z -1: window depth 0) depth-tested against the
        G-buffer's depth buffer: '<' runs it on the foreground only, '==' on the background."""
        ctx = self.ctx
        W, H = self.size
        fbo = fbo or self._cull_framebuffer()
        fbo.use()
        ctx.viewport = (0, 0, W, H)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = func
        if func == "<":  # the foreground lies inside the scene's screen box: no block outside it is rasterised
            ctx.scissor = self._screen_box()
        try:
            self._quad(prog).render(moderngl.TRIANGLES, vertices=3)
        finally:
            ctx.scissor = None
            ctx.depth_func = "<"
            ctx.disable(moderngl.DEPTH_TEST)

    def _screen_box(self):
        """(x, y, w, h), GL window pixels, holding every pixel the view's surfaces can cover, padded
        by the edge stencil's reach (3 px); None (the whole image) when it cannot be bounded.

        A NURBS surface (weights are positive) lies in the convex hull of its control points, and
        the projection of a convex hull in front of the eye plane is the hull of the projected
        points: their bounding box holds the mesh (its vertices are surface points).  A control
        point at or behind the eye plane gives no bound."""
        key = (id(self.scene), self.camera, self.size)
        if self._box_key == key:
            return self._box
        self._box_key, self._box = key, None
        if self.scene is None or not self.scene.surfaces:
            return None
        cam, (W, H) = self.camera, self.size
        pv = cam.to_view(self.scene.control_points())
        if not np.all(np.isfinite(pv)) or (not cam.is_ortho and not np.all(pv[:, 2] < 0.0)):
            return None
        xy = cam.project_view(pv, (W, H))  # row 0 at the top
        pad = 3
        x0 = max(int(np.floor(xy[:, 0].min())) - pad, 0)
        x1 = min(int(np.ceil(xy[:, 0].max())) + pad, W)
        y0 = max(int(np.floor(H - xy[:, 1].max())) - pad, 0)  # GL rows from the bottom
        y1 = min(int(np.ceil(H - xy[:, 1].min())) + pad, H)
        if x1 <= x0 or y1 <= y0:
            self._box = (0, 0, 0, 0)
        elif (x1 - x0) * (y1 - y0) < 0.9 * W * H:
            self._box = (x0, y0, x1 - x0, y1 - y0)
        return self._box

    def read_edge_bits(self) -> np.ndarray:
        W, H = self.size
        a = np.frombuffer(self._edges_tex.read(), dtype=np.uint32).reshape(H, W)[::-1]
        return np.where((a >> 3) == self._pass_no, a & 7, 0).astype(np.uint8)  # bits of the last pass only

    def read_crossings(self) -> dict:
        """The last edge pass's crossings in the contract's row order (row 0 at the top).

        Returns a dict of float32 (H, W) `t_h`, `t_v` (where the pair's line crosses, from the
        pixel toward its right neighbour, resp. the pixel below; NaN where the pair holds no line)
        and uint8 (H, W) `kinds_h`, `kinds_v` (bits 1 contour, 2 crease, 4 part).
        """
        W, H = self.size
        out = {}
        for name, tex in zip("hv", self._cross):
            a = np.frombuffer(tex.read(), dtype=np.uint32).reshape(H, W)[::-1]
            live = (a >> 12) == self._pass_no
            k = np.where(live, (a >> 8) & 7, 0).astype(np.uint8)
            out[f"t_{name}"] = np.where(k > 0, (a & 255).astype(np.float32) / np.float32(255), np.nan).astype(np.float32)
            out[f"kinds_{name}"] = k
        return out

    def _composite_program(self, metal: bool, mode: int, highlights: bool, surface_colors: bool = False):
        return self._program("fullscreen.vert", "composite.frag",
                             {"HAS_METAL": int(metal), "MODE": int(mode), "HIGHLIGHTS": int(highlights),
                              "SURF_COLOR": int(surface_colors), "FULLSCREEN_Z": -1.0})

    def _line_program(self, depth_weight: bool, radius: int):
        return self._program("line_tiles.vert", "lines.frag",
                             {"TILE": TILE, "DEPTH_WEIGHT": int(depth_weight), "LINE_RADIUS": int(radius)})

    def _ensure_dist(self) -> None:
        """The strokes' distance images (stroke_dist.glsl), cleared once: they carry the pass that
        wrote them."""
        if self._dist is None or self._dist[0].size != self.size:
            for o in (*(self._dist_fbos or ()), *(self._dist or ())):
                o.release()
            self._dist = tuple(self.ctx.texture(self.size, 1, dtype="u4") for _ in DIST_UNITS)
            self._dist_fbos = tuple(self.ctx.framebuffer(color_attachments=[t]) for t in self._dist)
            for fb in self._dist_fbos:
                fb.use()
                fb.clear(0.0, 0.0, 0.0, 0.0)  # integer targets: 0 only
            if self._cell_list is not None:
                self._cell_list.release()
            self._cell_list = self.ctx.buffer(reserve=16 + 16 * self.size[0] * self.size[1])

    def _reset_cross_list(self) -> None:
        """An empty crossing list (cross_list.glsl): dispatch (0, 1, 1), no entries."""
        self._cross_list.write(EMPTY_DISPATCH)
        self._cross_list.bind_to_storage_buffer(1)

    def _draw_strokes(self, style: Style, widths, white, radius: int) -> None:
        """Strokes along the crossings: strokes_cells.comp joins the crossings into segments in
        each dual cell that holds some (from the crossing list, which the edge pass makes, or
        cross_list.comp after one that did not) and lists those cells, strokes_scatter.comp
        writes their segments' distances to the pixels around them (the distance images),
        strokes.comp draws the lines from those distances over the image, on the listed tiles."""
        ctx = self.ctx
        W, H = self.size
        self._ensure_dist()
        tag = self._pass_no << 12
        for unit, tex in zip(CROSS_UNITS, self._cross):
            tex.bind_to_image(unit, read=True, write=False)
        if self._cross_listed != self._pass_no:
            self._reset_cross_list()
            comp = self._programs.compute("cross_list.comp", {"TILE": TILE})
            self._set(comp, {"u_pass": self._pass_no, "u_size": (W, H)})
            self._tile_list.bind_to_storage_buffer(0)
            comp.run_indirect(self._tile_list, offset=4)  # one work group per listed tile
            ctx.memory_barrier()
            self._cross_listed = self._pass_no
        self._cell_list.write(EMPTY_DISPATCH)
        self._tile_list.bind_to_storage_buffer(0)
        self._cross_list.bind_to_storage_buffer(1)
        self._cell_list.bind_to_storage_buffer(2)
        comp = self._programs.compute("strokes_cells.comp", {"LINE_RADIUS": int(radius)})
        self._set(comp, {"u_pass": self._pass_no, "u_size": (W, H)})
        comp.run_indirect(self._cross_list)
        ctx.memory_barrier()  # the cell list and its dispatch, before the scatter
        comp = self._programs.compute("strokes_scatter.comp", {"LINE_RADIUS": int(radius)})
        for unit, tex in zip(DIST_UNITS, self._dist):
            tex.bind_to_image(unit, read=True, write=True)
        self._set(comp, {"u_tag": tag})
        comp.run_indirect(self._cell_list)
        ctx.memory_barrier()  # the distance images' atomics, before image loads
        comp = self._programs.compute("strokes.comp", {"TILE": TILE, "LINE_RADIUS": int(radius),
                                                       "DEPTH_WEIGHT": int(style.line_weights == "depth")})
        self._bind_gbuffer(comp)
        for unit, tex in zip(DIST_UNITS, self._dist):
            tex.bind_to_image(unit, read=True, write=False)
        self._out_tex.bind_to_image(OUT_UNIT, read=True, write=True)
        self._set(comp, {"u_tag": tag, "u_kind_width": tuple(widths.tolist()),
                         "u_kind_white": tuple(white.tolist()), "u_thin": float(style.thin_ratio),
                         "u_zrange": self._zrange()})
        comp.run_indirect(self._tile_list, offset=4)
        ctx.memory_barrier()  # the image's stores, before it is read or drawn into

    def _upload_tables(self, scene: Scene, style: Style, light_view) -> None:
        """Per-part materials, per-surface metal data and per-surface colours (rgb, a = 1 where
        the surface has its own) as 1-row float textures."""
        ctx = self.ctx
        e = self.entry
        mats = np.zeros((len(scene.parts) + 1, 4), np.float32)
        for i, p in enumerate(scene.parts):
            mats[i + 1, :3] = p.material.color
            mats[i + 1, 3] = 1.0 if p.material.type == "metal" else 0.0
        metal = bool(mats[:, 3].any())
        own = scene.surface_colors()
        n_surf = len(own) - 1
        key = (id(scene), mats.tobytes(), own.tobytes())
        if not metal and self._tables is not None and self._tables_key == key:
            return  # view-independent without metal: the uploaded tables stand
        self._tables_key = key
        info = np.zeros((n_surf + 1, 4), np.float32)
        info[:, 2] = 1.0
        if metal:
            white = metal_white_bands(e.mesh, e.axes, self.camera, light_view)
            for s, (a, lo, hi) in e.axes.items():
                info[s] = (a, lo, hi, white[s] if s < len(white) else 0)
        if self._tables is not None:
            for t in self._tables:
                t.release()
        tm = ctx.texture((mats.shape[0], 1), 4, mats.tobytes(), dtype="f4")
        ts = ctx.texture((info.shape[0], 1), 4, info.tobytes(), dtype="f4")
        tc = ctx.texture((own.shape[0], 1), 4, own.tobytes(), dtype="f4")
        for t in (tm, ts, tc):
            t.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self._tables = (tm, ts, tc)

    def _tone_setup(self, style: Style, light: Light):
        """Light in view space, the material tables, and the tone program key (metal, mode,
        highlights, surface colours)."""
        scene = self.scene
        lv = np.asarray(light.view_direction(self.camera), dtype=np.float64)
        lv = lv / np.linalg.norm(lv)
        self._upload_tables(scene, style, lv)
        metal = scene.has_metal
        return lv, (bool(metal), SHADING_MODES[style.shading], bool(style.highlights), bool(scene.has_surface_colors))

    def _tone_uniforms(self, prog, style: Style, lv) -> None:
        for i, (name, tex) in enumerate((("u_materials", self._tables[0]), ("u_surfinfo", self._tables[1]),
                                         ("u_surfcolors", self._tables[2]))):
            if prog.get(name, None) is not None:
                tex.use(5 + i)
                prog[name].value = 5 + i
        self._set(prog, {"u_light": tuple(lv), "u_shininess": float(style.shininess),
                         "u_gooch": (style.gooch_b, style.gooch_y, style.gooch_alpha, style.gooch_beta)})
        if prog.get("u_bands", None) is not None:
            prog["u_bands"].write(_bands_bytes(int(style.metal_seed)))

    def _clear_output(self, bg) -> None:
        self._ensure_output()
        self._out_clear_fbo.use()
        self.ctx.viewport = (0, 0, *self.size)
        self._out_clear_fbo.clear(*(float(x) for x in bg), 1.0)

    def _finish_lines(self, style: Style, framebuffer) -> None:
        widths, white = line_widths(style, self.size[1])
        radius = line_radius(widths, style)
        if float(widths.max()) > 0.0:
            reach = tile_reach(radius, style)
            if reach > self._tiles_radius:
                self._draw_tiles(reach)
            self._draw_lines(style, widths, white, radius)
        if framebuffer is not None:
            self.ctx.copy_framebuffer(framebuffer, self._out_clear_fbo)

    def draw_composite(self, style: Style | None = None, light: Light | None = None, background=None,
                       framebuffer=None) -> None:
        """Shade and draw lines (after `draw_edges`) into this renderer's RGBA8 target, then copy
        it into `framebuffer` when one is given (a window's screen, of this size).

        Three steps, each on the pixels it needs: a clear to the background, the tone pass on the
        foreground (depth-tested against the G-buffer), and the line pass on the listed tiles
        (an indirect draw of the tiles the edge pass listed), blended over both.
        """
        scene = self.scene
        style = style or scene.style
        lv, tone = self._tone_setup(style, light or scene.light)
        self._clear_output(scene.background if background is None else background)
        prog = self._composite_program(*tone)
        self._bind_gbuffer(prog)
        self._tone_uniforms(prog, style, lv)
        self._foreground_pass(prog, self._out_fbo, "<")
        self._finish_lines(style, framebuffer)

    def draw_illustration(self, style: Style | None = None, light: Light | None = None, background=None,
                          framebuffer=None) -> None:
        """Edges, tone and lines of the drawn G-buffer: `draw_edges` + `draw_composite` with the
        edge pass shading each foreground pixel as it goes (one full-screen pass fewer: the
        G-buffer texels it fetches are the tone's), into this renderer's RGBA8 target and then
        `framebuffer` when given.  The edge bits are the same as `draw_edges`'s."""
        scene = self.scene
        style = style or scene.style
        lv, tone = self._tone_setup(style, light or scene.light)
        self._clear_output(scene.background if background is None else background)
        # the strokes draw from the listed crossings, which do not hang on the masks' sub-pixel
        # placement (the marks only list the tiles, and the strokes' reach allows a pixel)
        listed = bool(style.subpixel_lines)
        prog = self._edge_program(False, tone, listed)
        self._tone_uniforms(prog, style, lv)  # the G-buffer is bound by the edge pass
        self._edge_pass(prog, style.crease_angle, DEPTH_JUMP_PX,
                        tile_reach(line_radius(line_widths(style, self.size[1])[0], style), style), fbo=self._out_fbo,
                        listed=listed)
        self._finish_lines(style, framebuffer)

    def _ensure_output(self) -> None:
        ctx = self.ctx
        if (self._out_tex is None or self._out_tex.size != self.size
                or self._out_key is not self.gpass.targets.zbuffer):
            for o in (self._out_fbo, self._out_clear_fbo, self._out_tex):
                if o is not None:
                    o.release()
            self._out_tex = ctx.texture(self.size, 4, dtype="f1")
            # the G-buffer's depth buffer, read only: the tone pass runs on the foreground alone
            self._out_fbo = ctx.framebuffer(color_attachments=[self._out_tex],
                                            depth_attachment=self.gpass.targets.zbuffer)
            self._out_fbo.depth_mask = False
            self._out_clear_fbo = ctx.framebuffer(color_attachments=[self._out_tex])
            self._out_key = self.gpass.targets.zbuffer

    def _draw_lines(self, style: Style, widths, white, radius: int) -> None:
        ctx = self.ctx
        W, H = self.size
        if style.subpixel_lines:
            self._draw_strokes(style, widths, white, radius)
            return
        prog = self._line_program(style.line_weights == "depth", radius)
        self._bind_gbuffer(prog)
        self._edges_tex.bind_to_image(EDGES_UNIT, read=True, write=False)
        prog["u_pass"].value = self._pass_no
        self._set(prog, {"u_kind_width": tuple(widths.tolist()), "u_kind_white": tuple(white.tolist()),
                         "u_kind_reach": tuple((np.float32(0.5) * widths + np.float32(0.5)).astype(np.float32).tolist()),
                         "u_kind_fade": tuple(np.minimum(widths, np.float32(1)).astype(np.float32).tolist()),
                         "u_thin": float(style.thin_ratio), "u_zrange": self._zrange()})
        self._tile_list.bind_to_storage_buffer(0)
        self._out_clear_fbo.use()
        ctx.viewport = (0, 0, W, H)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = BLEND_LINES
        try:
            self._quad(prog).render_indirect(self._tile_list, moderngl.TRIANGLES, count=1)
        finally:
            ctx.disable(moderngl.BLEND)
            ctx.blend_func = moderngl.DEFAULT_BLENDING

    def _ensure_tiles(self) -> tuple:
        W, H = self.size
        ts = ((W + TILE - 1) // TILE, (H + TILE - 1) // TILE)
        if self._tiles_tex is None or self._tiles_tex.size != ts:
            for o in (self._tiles_fbo, self._tiles_tex, self._tile_list):
                if o is not None:
                    o.release()
            self._tiles_tex = self.ctx.texture(ts, 1, dtype="u4")
            self._tiles_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._tiles_fbo = self.ctx.framebuffer(color_attachments=[self._tiles_tex])
            self._tiles_fbo.use()
            self._tiles_fbo.clear(0.0, 0.0, 0.0, 0.0)  # once: the flags then hold pass numbers
            self._tile_list = self.ctx.buffer(reserve=16 + 4 * ts[0] * ts[1])
        return ts

    def _reset_tile_list(self) -> None:
        """An empty list: DrawArraysIndirectCommand (6 vertices, 0 instances, first 1, base
        instance 1), from its second word a DispatchIndirectCommand (0, 1, 1)."""
        self._tile_list.write(np.array([6, 0, 1, 1], np.uint32).tobytes())
        self._tile_list.bind_to_storage_buffer(0)

    def _draw_tiles(self, radius: int) -> None:
        """List the TILE x TILE blocks with an edge pixel within `radius` for the line pass, for
        lines wider than the edge pass listed tiles for."""
        ctx = self.ctx
        ts = self._ensure_tiles()
        prog = self._program("fullscreen.vert", "line_tiles.frag", {"LINE_RADIUS": radius, "TILE": TILE})
        self._reset_tile_list()
        self._edges_tex.bind_to_image(EDGES_UNIT, read=True, write=False)
        prog["u_pass"].value = self._pass_no
        prog["u_size"].value = tuple(self.size)
        self._tiles_fbo.use()
        ctx.viewport = (0, 0, ts[0], ts[1])
        ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self._quad(prog).render(moderngl.TRIANGLES, vertices=3)
        ctx.memory_barrier()
        self._tiles_radius = radius

    def _zrange(self) -> tuple:
        """View depth range of the mesh (for the depth line weight), float64 then to float."""
        e = self.entry
        if e.zrange_camera is not None and e.zrange_camera == self.camera:
            return e.zrange
        if e.mesh.n_triangles == 0:
            return (0.0, 1.0)
        z = -self.camera.to_view(e.mesh.positions)[:, 2]
        z = z[z > 0]
        e.zrange = (float(z.min()), float(z.max())) if len(z) else (0.0, 1.0)
        e.zrange_camera = self.camera
        return e.zrange

    def read_image(self) -> np.ndarray:
        """The composite as (H, W, 3) uint8, row 0 at the top."""
        W, H = self.size
        a = np.frombuffer(self._out_fbo.read(components=3, alignment=1), dtype=np.uint8).reshape(H, W, 3)
        return np.ascontiguousarray(a[::-1])

    # ------------------------------------------------------------------ whole frames
    def draw_frame(self, scene: Scene, camera: Camera | None = None, size=(1024, 1024), framebuffer=None,
                   style: Style | None = None, tol_px: float = 0.5, reuse_mesh: bool = False) -> Camera:
        """G-buffer, edges and composite of one frame into `framebuffer` (None: offscreen target).
        Returns the camera used (near/far fitted)."""
        style = style or scene.style
        cam = self.prepare(scene, camera, size, tol_px, reuse=reuse_mesh)
        self.draw_gbuffer(pieces=style.subpixel_lines)
        self.draw_illustration(style, framebuffer=framebuffer)
        return cam

    def render(self, scene: Scene, camera: Camera | None = None, size=(1024, 1024), style: Style | None = None,
               tol_px: float = 0.5) -> np.ndarray:
        """One frame offscreen, returned as (H, W, 3) uint8 with row 0 at the top."""
        self.draw_frame(scene, camera, size, None, style, tol_px)
        return self.read_image()

    def release(self) -> None:
        """Release every GL object this renderer made (its attributes, and the members of its
        dicts and tuples, that are moderngl objects) and its G-buffer pass; safe to call twice."""
        seen = set()
        for name, val in list(vars(self).items()):
            if name == "ctx":
                continue
            items = val.values() if isinstance(val, dict) else val if isinstance(val, (tuple, list)) else (val,)
            for o in items:
                if isinstance(o, _GL_TYPES) and id(o) not in seen:
                    seen.add(id(o))
                    o.release()
            if isinstance(val, dict):
                val.clear()
            elif isinstance(val, _GL_TYPES) or (isinstance(val, tuple) and any(isinstance(o, _GL_TYPES) for o in val)):
                setattr(self, name, None)
        self._programs.release()
        self.gpass.release()
        self._mesh = None
        self._pieces_entry = self._pieces_ready = self._cross_listed = self._contour_key = None
        self._tables_key = self._out_key = self._cull_key = None
        self._tiles_radius = -1

    # ------------------------------------------------------------------ frames
    def frame(self, scene: Scene, camera: Camera | None = None, size=(1024, 1024), style: Style | None = None,
              tol_px: float = 0.5, *, image: bool = True, gbuffer: bool = False, edges: bool = False,
              crease_angle: float | None = None, subpixel: bool = False, reuse_mesh: bool = False) -> Frame:
        """Draw one view and read back what is asked for, as a `Frame`.

        The camera is resolved once (near/far fitted) and the mesh made (or reused, `mesh_for`)
        once; the G-buffer is drawn once and feeds the edge pass and the composite.

        Parameters
        ----------
        scene : Scene
        camera : Camera, optional
            Defaults to the scene's camera or its three-quarter view.
        size : (W, H)
        style : Style, optional
            Defaults to the scene's.
        tol_px : float
            Tessellation error bound in pixels.
        image : bool
            Draw the illustration and read it back (`Frame.image`).
        gbuffer : bool
            Read the G-buffer back (`Frame.gbuffer`).
        edges : bool
            Run the edge pass and read its masks and crossings back (`Frame.edges`).
        crease_angle : float, optional
            Degrees, for `edges` (default the style's).
        subpixel : bool
            Sub-pixel placement of the `edges` masks (`detect_edges`).
        reuse_mesh : bool
            Keep a cached mesh of the same surfaces whatever the view.

        Returns
        -------
        Frame
        """
        from .edges import EdgeMaps

        style = style or scene.style
        cam = self.prepare(scene, camera, size, tol_px, reuse=reuse_mesh)
        self.draw_gbuffer(with_uv=True if gbuffer else None)
        gb = em = img = None
        if gbuffer:
            gb = self.gpass.read()
        if edges:
            self.draw_edges(style.crease_angle if crease_angle is None else crease_angle, subpixel=subpixel)
            em = EdgeMaps.from_bits(self.read_edge_bits())
            em.crossings = self.read_crossings()
        if image:
            self.draw_illustration(style)
            img = self.read_image()
        return Frame(scene=scene, camera=cam, size=self.size, tol_px=float(tol_px), mesh=self.entry.mesh,
                     gbuffer=gb, edges=em, image=img, style=style)


_GL_TYPES = (moderngl.Program, moderngl.Texture, moderngl.Framebuffer, moderngl.Buffer, moderngl.VertexArray,
             moderngl.Renderbuffer)


def render_image(scene: Scene, camera: Camera | None = None, size=(1024, 1024), tol_px: float = 0.5, ctx=None,
                 style: Style | None = None) -> np.ndarray:
    """Render a technical illustration offscreen.

    Parameters
    ----------
    scene : Scene
        Its light, background and (unless `style` is given) style are used.
    camera : Camera, optional
    size : (W, H)
    tol_px : float
        Tessellation error bound in pixels.
    ctx : moderngl.Context, optional
        Created (EGL) and released here when not given.
    style : Style, optional

    Returns
    -------
    ndarray (H, W, 3) uint8, row 0 at the top.

    References
    ----------
    A. Gooch, "Interactive non-photorealistic technical illustration", MSc thesis, Utah, 1998.
    """
    from .gl import create_context

    own = ctx is None
    if own:
        ctx = create_context()
    try:
        with Renderer(ctx) as r:
            return r.render(scene, camera, size, style, tol_px)
    finally:
        if own:
            ctx.release()


def edges_for_scene(scene, camera=None, size=(1024, 1024), crease_angle: float = 40.0, backend: str = "gpu",
                    tol_px: float = 0.5, ctx=None, subpixel: bool = False):
    """Edge masks of a scene: G-buffer, then the GPU pass (default) or the CPU reference.

    Parameters
    ----------
    scene : Scene
    camera : Camera, optional
    size : (W, H)
    crease_angle : float
        Degrees (default 40).
    backend : {'gpu', 'cpu'}
    tol_px : float
        Tessellation error bound in pixels.
    ctx : moderngl.Context, optional
        Created (EGL) and released here when not given.
    subpixel : bool
        Sub-pixel placement of the masks (`gbuffer_npr.edges.detect_edges`).

    Returns
    -------
    EdgeMaps
    """
    from .edges import detect_edges
    from .errors import InputError
    from .gl import create_context

    if backend not in ("gpu", "cpu"):
        raise InputError(f"edges backend must be 'gpu' or 'cpu', got {backend!r}")
    if not 0 < crease_angle < 180:
        raise InputError(f"crease angle must be in (0, 180) degrees, got {crease_angle!r}")
    size = (int(size[0]), int(size[1]))
    own = ctx is None
    if own:
        ctx = create_context()
    try:
        with Renderer(ctx) as r:
            if backend == "cpu":
                f = r.frame(scene, camera, size, tol_px=tol_px, image=False, gbuffer=True)
                return detect_edges(f.gbuffer, crease_angle=crease_angle, subpixel=subpixel)
            return r.frame(scene, camera, size, tol_px=tol_px, image=False, edges=True, crease_angle=crease_angle,
                           subpixel=subpixel).edges
    finally:
        if own:
            ctx.release()
