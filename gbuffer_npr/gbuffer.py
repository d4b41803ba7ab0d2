"""The G-buffer (Saito & Takahashi 1990): per-pixel view depth, normal, part, surface and
surface parameters, drawn in one pass into multiple render targets.

Depth precision: a 32-bit float depth buffer with reversed-Z (glClipControl ZERO_TO_ONE, depth
1 at near, 0 at far, test GREATER) keeps a near-constant relative precision at every distance
(Reed 2015; Lapidous & Jiao 1999), so surfaces 1e-4 apart at distance 1000 with near = 0.01 do
not fight.  The depth written to the R32F target is the interpolated view depth -z, not read
back from the hardware buffer.
"""
from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from .camera import Camera
from .errors import InputError, UsageError
from .gl import ProgramCache, RawGL, set_uniforms

#: keys of the `gbuffer` command's npz (CONTRACT section 3)
CONTRACT_KEYS = ("depth", "normal", "id", "surface", "uv")


@dataclass
class GBuffer:
    """One view's G-buffer, arrays [row, col] with row 0 at the top (CONTRACT section 2).

    depth: (H, W) float32 view depth -z at the pixel centre, +inf on background;
    normal: (H, W, 3) float32 unit view-space normal turned toward the eye, 0 on background;
    id: (H, W) uint32 part number (0 background); surface: (H, W) uint32 surface number;
    uv: (H, W, 2) float32 surface parameters; camera: the camera (near/far fitted); size: (W, H);
    sag: (H, W) float32, an extension: how far in pixels the surface lies beyond the drawn
    triangle along the normal (Phong-tessellation estimate, 1/256 px steps), 0 on background;
    the edge pass moves contours out by it.
    """

    depth: np.ndarray
    normal: np.ndarray
    id: np.ndarray
    surface: np.ndarray
    uv: np.ndarray
    camera: Camera
    size: tuple
    sag: np.ndarray | None = None

    @property
    def foreground(self) -> np.ndarray:
        return self.id > 0

    def arrays(self) -> dict:
        """The CONTRACT arrays, for `np.savez`: depth, normal, id, surface, uv."""
        return {"depth": self.depth, "normal": self.normal, "id": self.id, "surface": self.surface, "uv": self.uv}


def projection_matrix(camera: Camera, size) -> np.ndarray:
    """Reversed-Z projection (4 x 4, float64) for clip depth in [0, 1]: 1 at near, 0 at far.

    x and y follow CONTRACT section 2 (f_px = (H/2) / tan(fov_y/2); orthographic H / ortho_height).
    """
    W, H = size
    n, f = float(camera.near), float(camera.far)
    P = np.zeros((4, 4))
    fx = 2.0 * camera.focal_px(H) / W
    fy = 2.0 * camera.focal_px(H) / H
    P[0, 0], P[1, 1] = fx, fy
    if camera.is_ortho:
        P[2, 2], P[2, 3], P[3, 3] = 1.0 / (f - n), f / (f - n), 1.0
    else:
        P[2, 2], P[2, 3], P[3, 2] = n / (f - n), f * n / (f - n), -1.0
    return P


#: the part target keeps the part number in 16 bits (the sagitta in the other 16)
MAX_PARTS = 0xFFFF


class GBufferTargets:
    """The render targets of one image size, packed for the full-screen passes that read them:
    RGBA32F geom (unit normal, linear view depth -z: one fetch per neighbour), R32UI part and
    surface, RG32F uv, and a 32-bit float depth attachment.

    Only `part` and the depth buffer are cleared per frame (`clear_fbo`): the other targets are
    meaningful only where part != 0 (CONTRACT: part 0 is background), and llvmpipe clears 128-bit
    formats about 40 times slower than 32-bit ones.
    """

    def __init__(self, ctx, size, raw: RawGL):
        self.size = tuple(int(x) for x in size)
        self.geom = ctx.texture(self.size, 4, dtype="f4")
        self.part = ctx.texture(self.size, 1, dtype="u4")
        self.surface = ctx.texture(self.size, 1, dtype="u4")
        self.uv = ctx.texture(self.size, 2, dtype="f4")
        for t in (self.geom, self.part, self.surface, self.uv):
            t.filter = (0x2600, 0x2600)  # GL_NEAREST: these are data, never interpolated
        self.zbuffer = raw.depth32f_texture(ctx, self.size)
        self.fbo = ctx.framebuffer(color_attachments=[self.geom, self.part, self.surface, self.uv],
                                   depth_attachment=self.zbuffer)
        self.fbo_lite = ctx.framebuffer(color_attachments=[self.geom, self.part], depth_attachment=self.zbuffer)
        self.clear_fbo = ctx.framebuffer(color_attachments=[self.part], depth_attachment=self.zbuffer)

    def release(self):
        for o in (self.clear_fbo, self.fbo, self.fbo_lite, self.geom, self.part, self.surface, self.uv, self.zbuffer):
            o.release()


class MeshBuffers:
    """A mesh's vertex arrays on the GPU for one view (positions are view-relative), with a
    vertex array per program that draws them."""

    def __init__(self, ctx, mesh, camera: Camera):
        self.ctx = ctx
        pv, nv = mesh.view_arrays(camera)
        self.n_triangles = mesh.n_triangles
        self._g_of = (pv, nv, camera.is_ortho)  # for `vertex_g`, made on first use
        self._g = None
        if len(mesh.part) and int(mesh.part.max()) > MAX_PARTS:
            from .errors import InputError

            raise InputError(f"the scene has {int(mesh.part.max())} parts; the G-buffer holds part numbers up to {MAX_PARTS}")
        self.buffers = [ctx.buffer(np.ascontiguousarray(a).tobytes()) for a in (
            pv, nv, mesh.uv.astype(np.float32), mesh.part.astype(np.uint32), mesh.surface.astype(np.uint32))]
        self.ibo = ctx.buffer(np.ascontiguousarray(mesh.triangles, dtype=np.uint32).tobytes())
        self._vaos: dict = {}

    def vao_for(self, program):
        vao = self._vaos.get(id(program))
        if vao is None:
            names = ["in_pos", "in_normal", "in_uv", "in_part", "in_surface"]
            fmts = ["3f", "3f", "2f", "1u", "1u"]
            content = [(b, f, n) for b, f, n in zip(self.buffers, fmts, names) if n in program]
            vao = self._vaos[id(program)] = self.ctx.vertex_array(program, content, index_buffer=self.ibo,
                                                                  index_element_size=4)
        return vao

    @property
    def vertex_g(self):
        """A buffer of g = n . (eye - p) per vertex (float32, from the view-space arrays; n.z in an
        orthographic view): the smooth contour's field (shaders/contours.comp)."""
        if self._g is None:
            pv, nv, ortho = self._g_of
            g = nv[:, 2] if ortho else -np.einsum("ij,ij->i", nv, pv)
            self._g = self.ctx.buffer(np.ascontiguousarray(g, dtype=np.float32).tobytes() or bytes(4))
            self._g_of = None
        return self._g

    def release(self):
        for vao in self._vaos.values():
            vao.release()
        if self._g is not None:
            self._g.release()
        self.ibo.release()
        for b in self.buffers:
            b.release()


class GBufferPass:
    """Draws a tessellated Mesh into the G-buffer targets in one draw call.

    Parameters
    ----------
    ctx : moderngl.Context
        An OpenGL 4.3+ context (EGL offscreen or a window's).
    """

    def __init__(self, ctx):
        self.ctx = ctx
        self.raw = RawGL.load()
        self._programs = ProgramCache(ctx)  # the packed-target and five-target programs
        self.with_uv = True  # whether the last draw wrote the surface and uv targets
        self.targets: GBufferTargets | None = None
        self._mesh_key = None
        self._buffers: MeshBuffers | None = None
        self.camera: Camera | None = None

    def release(self) -> None:
        """Release the programs, targets and vertex buffers (safe to call twice)."""
        for o in (self._buffers, self.targets):
            if o is not None:
                o.release()
        self._programs.release()
        self._buffers = self.targets = None
        self._mesh_key = None

    def program(self, with_uv: bool, ortho: bool):
        """The packed-target program, with or without the surface and uv targets, for one
        projection (compiled in: a choice on a uniform becomes a select, and llvmpipe computes both
        operands)."""
        return self._programs.get("gbuffer_packed.vert", "gbuffer_packed.frag",
                                  {"WITH_UV": int(bool(with_uv)), "ORTHO": int(bool(ortho))})

    def ensure_targets(self, size) -> GBufferTargets:
        size = tuple(int(x) for x in size)
        if self.targets is None or self.targets.size != size:
            if self.targets is not None:
                self.targets.release()
            self.targets = GBufferTargets(self.ctx, size, self.raw)
        return self.targets

    def upload(self, mesh, camera: Camera) -> MeshBuffers:
        """Vertex buffers of `mesh` for `camera` (re-used while mesh and camera stay; draw them with
        `vao_for(program)`)."""
        key = (id(mesh), camera)
        if self._mesh_key != key:
            if self._buffers is not None:
                self._buffers.release()
            self._buffers = MeshBuffers(self.ctx, mesh, camera)
            self._mesh_key = key
        return self._buffers

    @property
    def buffers(self) -> MeshBuffers | None:
        """The vertex buffers of the last drawn mesh and view (None before a draw)."""
        return self._buffers

    def draw(self, mesh, camera: Camera, size, framebuffer=None, with_uv: bool = True) -> None:
        """Render `mesh` seen by `camera` (near/far set) into this pass's targets, or into the given
        framebuffer (it must have the five colour attachments depth R32F, normal RGBA32F, part
        R32UI, surface R32UI, uv RG32F in this order and a depth buffer; it is cleared whole).

        `with_uv=False` leaves the surface and uv targets out (the tone and edge passes read them
        only for metal): fewer varyings and targets, the cheaper draw; `read()` needs them."""
        if camera.near is None or camera.far is None:
            raise InputError("GBufferPass.draw needs a camera with near/far (Camera.fitted)")
        ctx = self.ctx
        if framebuffer is None:
            t = self.ensure_targets(size)
            fbo, clear_fbo = (t.fbo, t.clear_fbo) if with_uv else (t.fbo_lite, t.clear_fbo)
            prog = self.program(with_uv, camera.is_ortho)
        else:
            fbo = clear_fbo = framebuffer
            prog = self._programs.get("gbuffer.vert", "gbuffer.frag")
            with_uv = True
        self.camera, self.size, self.with_uv = camera, tuple(size), bool(with_uv)
        ctx.viewport = (0, 0, int(size[0]), int(size[1]))
        clear_fbo.use()
        clear_fbo.clear(0.0, 0.0, 0.0, 0.0, depth=0.0)  # integer targets: 0 only; depth 0 = far (reversed-Z)
        fbo.use()
        if mesh.n_triangles == 0:
            return
        bufs = self.upload(mesh, camera)
        prog["u_proj"].write(projection_matrix(camera, size).T.astype(np.float32).tobytes())
        W, H = int(size[0]), int(size[1])
        set_uniforms(prog, {"u_ortho": bool(camera.is_ortho), "u_center": (0.5 * W, 0.5 * H),
                            "u_focal": float(camera.focal_px(H)), "u_inv_focal": 1.0 / float(camera.focal_px(H)),
                            "u_ortho_px": float(camera.ortho_height) / H if camera.is_ortho else 0.0,
                            "u_ortho_depth": (float(camera.far), float(camera.far) - float(camera.near))})
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)  # data targets; surfaces are double-sided
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = ">"
        self.raw.reversed_z(True)
        try:
            bufs.vao_for(prog).render(4)  # GL_TRIANGLES
        finally:
            self.raw.reversed_z(False)
            ctx.depth_func = "<"
            ctx.disable(moderngl.DEPTH_TEST)

    def read(self) -> GBuffer:
        """Read the targets back as a GBuffer (row 0 at the top, background depth +inf)."""
        t = self.targets
        if t is None or self.camera is None:
            raise UsageError("GBufferPass.read before draw")
        if not self.with_uv:
            raise UsageError("GBufferPass.read after a draw without the uv and surface targets (with_uv=False)")
        W, H = t.size

        def rd(tex, comps, dt):
            a = np.frombuffer(tex.read(), dtype=dt).reshape(H, W, comps)
            return np.ascontiguousarray(a[::-1])

        packed = rd(t.part, 1, np.uint32)[..., 0]
        part = (packed & np.uint32(0xFFFF)).astype(np.uint32)
        fg = part > 0
        sag = np.where(fg, (packed.view(np.int32) >> 16).astype(np.float32) / np.float32(256), np.float32(0))
        geom = rd(t.geom, 4, np.float32)
        depth = geom[..., 3].copy()
        depth[~fg] = np.inf
        normal = geom[..., :3].copy()
        normal[~fg] = 0.0
        uv = rd(t.uv, 2, np.float32).copy()
        uv[~fg] = 0.0
        surface = rd(t.surface, 1, np.uint32)[..., 0].copy()
        surface[~fg] = 0
        return GBuffer(depth=depth, normal=normal, id=part, surface=surface, uv=uv, camera=self.camera, size=(W, H),
                       sag=sag.astype(np.float32))


def render_gbuffer(scene, camera: Camera | None = None, size=(1024, 1024), tol_px: float = 0.5, ctx=None,
                   mesh=None) -> GBuffer:
    """Render a scene's G-buffer offscreen.

    Parameters
    ----------
    scene : Scene
    camera : Camera, optional
        Defaults to the scene's camera or its three-quarter view; near/far fitted when absent.
    size : (W, H)
    tol_px : float
        Tessellation error bound in pixels.
    ctx : moderngl.Context, optional
        Created (EGL) and released here when not given.
    mesh : Mesh, optional
        A tessellation to reuse (else `tessellate(scene, camera, size, tol_px)`).

    Returns
    -------
    GBuffer

    References
    ----------
    T. Saito and T. Takahashi, "Comprehensible rendering of 3-D shapes", SIGGRAPH 1990.

    Examples
    --------
    >>> gb = render_gbuffer(load_scene("sphere.json"), size=(256, 256))   # doctest: +SKIP
    >>> gb.depth.shape, gb.id.max()                                         # doctest: +SKIP
    ((256, 256), 1)
    """
    from .gl import create_context
    from .tessellate import tessellate

    size = (int(size[0]), int(size[1]))
    cam = scene.resolved_camera(size, camera)
    if mesh is None:
        mesh = tessellate(scene, cam, size, tol_px=tol_px)
    own = ctx is None
    if own:
        ctx = create_context()
    try:
        gp = GBufferPass(ctx)
        try:
            gp.draw(mesh, cam, size)
            return gp.read()
        finally:
            gp.release()
    finally:
        if own:
            ctx.release()

