"""The nouns of a scene: materials, light, style, parts, and the scene itself."""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from .camera import Camera
from .errors import InputError
from .nurbs import NurbsSurface


@dataclass(frozen=True)
class Material:
    """'matte' (Gooch tone) or 'metal' (anisotropic bands); color is k_d."""

    type: str = "matte"
    color: tuple = (0.8, 0.8, 0.8)

    def __post_init__(self):
        if self.type not in ("matte", "metal"):
            raise InputError(f"material type must be 'matte' or 'metal', got {self.type!r}")
        c = np.asarray(self.color, dtype=np.float64)
        if c.shape != (3,) or not np.all(np.isfinite(c)) or np.any(c < 0) or np.any(c > 1):
            raise InputError(f"material color must be three numbers in [0, 1], got {self.color!r}")
        object.__setattr__(self, "color", tuple(float(x) for x in c))


@dataclass(frozen=True)
class Light:
    """direction points toward the light; space 'view' (turns with the eye) or 'world'."""

    direction: tuple = (1.0, 1.0, 0.0)
    space: str = "view"

    def __post_init__(self):
        d = np.asarray(self.direction, dtype=np.float64)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
            raise InputError(f"light direction must be three finite numbers, not all 0, got {self.direction!r}")
        if self.space not in ("view", "world"):
            raise InputError(f"light space must be 'view' or 'world', got {self.space!r}")
        object.__setattr__(self, "direction", tuple(float(x) for x in d / np.linalg.norm(d)))

    def view_direction(self, camera: Camera) -> np.ndarray:
        """Unit direction toward the light in view space."""
        d = np.asarray(self.direction)
        return d if self.space == "view" else camera.dir_to_view(d)


#: rows of the image a line width in pixels refers to, on the command line (--line-width) and in
#: the window: Style.line_width (a fraction of the image height) times this
LINE_WIDTH_ROWS = 1024


@dataclass(frozen=True)
class Style:
    """How an illustration is drawn (all optional in a scene file's "style" object).

    shading: 'gooch' | 'metal-only' is per material; 'phong', 'diffuse', 'none' are baselines.
    line_weights: 'two' (heavy outer / thin interior, the default), 'one', 'depth'.
    line_width: the heavy line width as a fraction of the image height.
    crease_angle: degrees; normals further apart than this across a line make a crease (the same
    name and unit as ``--crease-angle`` and the API's ``crease_angle``).
    """

    shading: str = "gooch"
    gooch_b: float = 0.4
    gooch_y: float = 0.4
    gooch_alpha: float = 0.2
    gooch_beta: float = 0.6
    highlights: bool = True
    shininess: float = 40.0
    line_weights: str = "two"
    line_width: float = 3.0 / 1024
    thin_ratio: float = 0.5
    crease_angle: float = 40.0
    lines: tuple = ("contour", "crease", "part")
    white_interior: bool = False
    metal_seed: int = 7
    subpixel_lines: bool = True  # drawn lines: smooth silhouettes on the pixel their crossing falls in

    def __post_init__(self):
        if self.shading not in ("gooch", "phong", "diffuse", "none", "two-light"):
            raise InputError(f"style shading must be one of gooch, two-light, phong, diffuse, none; got {self.shading!r}")
        if self.line_weights not in ("one", "two", "depth"):
            raise InputError(f"style line_weights must be 'one', 'two' or 'depth', got {self.line_weights!r}")
        for name in ("gooch_b", "gooch_y", "gooch_alpha", "gooch_beta", "shininess", "line_width", "thin_ratio",
                     "crease_angle"):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not np.isfinite(val) or val < 0:
                raise InputError(f"style {name} must be a finite number >= 0, got {val!r}")
        if not 0 < self.crease_angle < 180:
            raise InputError(f"style crease_angle must be in (0, 180) degrees, got {self.crease_angle!r}")
        lines = tuple(self.lines)
        for k in lines:
            if k not in ("contour", "crease", "part"):
                raise InputError(f"style lines may hold contour, crease, part; got {k!r}")
        object.__setattr__(self, "lines", lines)

    @classmethod
    def keys(cls) -> set:
        return {f.name for f in fields(cls)}


#: other keys a scene file's or a batch manifest's "style" object accepts for Style fields, read as
#: the field (docs/contract.md section 1)
STYLE_ALIASES = {"crease_angle_deg": "crease_angle"}


def style_fields(style: dict, where: str = "style") -> dict:
    """A "style" object with every key under its Style field name (`STYLE_ALIASES`); a field
    given under two names is an InputError."""
    out = {}
    for k, v in style.items():
        name = STYLE_ALIASES.get(k, k)
        if name in out:
            both = " and ".join(repr(x) for x in style if STYLE_ALIASES.get(x, x) == name)
            raise InputError(f"{where}: {both} name the same field; give one")
        out[name] = v
    return out


def line_widths(style: Style, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Full widths in pixels of (contour, crease, part) lines and their white flags.

    Martin 1989 conventions (Gooch 1998 fig. 3.6): 'one' a single weight; 'two' heavy contour and
    part lines, creases `thin_ratio` of that; 'depth' heavy in front tapering to `thin_ratio`
    (the taper is applied per pixel).  Widths are `line_width` times the image height.
    """
    heavy = style.line_width * height
    thin = heavy * style.thin_ratio if style.line_weights == "two" else heavy
    w = np.array([heavy, thin, heavy], np.float32)
    kinds = ("contour", "crease", "part")
    w *= np.array([k in style.lines for k in kinds], np.float32)
    white = np.array([0.0, 1.0 if style.white_interior else 0.0, 0.0], np.float32)
    return w, white


@dataclass
class Part:
    name: str
    surfaces: list
    material: Material = field(default_factory=Material)


@dataclass
class Scene:
    """Parts of NURBS surfaces plus an optional camera, light, background and style."""

    parts: list
    camera: Camera | None = None
    light: Light = field(default_factory=Light)
    background: tuple = (1.0, 1.0, 1.0)
    style: Style = field(default_factory=Style)
    source: str = ""
    up: tuple = (0.0, 0.0, 1.0)
    units: str = ""  # length unit of the coordinates when the file names one ("mm" for CAD files)
    model_scale: float = 1.0  # an IGES file's model space scale (its global section), as read
    # derived on first use, never copied by dataclasses.replace (a changed scene computes its own)
    _control_points_cache: tuple | None = field(default=None, init=False, repr=False, compare=False)
    _default_camera: tuple | None = field(default=None, init=False, repr=False, compare=False)
    _surface_colors_cache: tuple | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def surfaces(self) -> list:
        """All surfaces in file order (surface numbers are index + 1)."""
        return [s for p in self.parts for s in p.surfaces]

    def part_of_surface(self) -> np.ndarray:
        """Part number (1-based) of each surface, in surface order."""
        return np.array([i + 1 for i, p in enumerate(self.parts) for _ in p.surfaces], dtype=np.uint32)

    @property
    def has_metal(self) -> bool:
        """Whether any part has the metal material (a reader of the surface and uv targets)."""
        return any(p.material.type == "metal" for p in self.parts)

    @property
    def has_surface_colors(self) -> bool:
        """Whether any surface has its own colour (`NurbsSurface.color`: the shading then reads
        the surface target)."""
        return bool(self.surface_colors()[:, 3].any())

    def surface_colors(self) -> np.ndarray:
        """(n_surfaces + 1, 4) float32, row = surface number: each surface's own colour with
        alpha 1, zeros where it has none (row 0, the background, too); cached per surface count,
        as `control_points`."""
        surfaces = self.surfaces
        cached = self._surface_colors_cache
        if cached is None or cached[0] != len(surfaces):
            table = np.zeros((len(surfaces) + 1, 4), np.float32)
            for i, s in enumerate(surfaces):  # once per scene
                if getattr(s, "color", None) is not None:
                    table[i + 1] = (*s.color, 1.0)
            cached = self._surface_colors_cache = (len(surfaces), table)
        return cached[1]

    def control_points(self) -> np.ndarray:
        """Every surface's control points, (N, 3) world, cached per surface count.  Their convex
        hull holds the whole scene (NURBS weights are positive)."""
        surfaces = self.surfaces
        cached = self._control_points_cache
        if cached is None or cached[0] != len(surfaces):
            cached = (len(surfaces), np.concatenate([s.control_points.reshape(-1, 3) for s in surfaces]))
            self._control_points_cache = cached
        return cached[1]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        los, his = zip(*(s.bounds() for s in self.surfaces))
        return np.min(los, axis=0), np.max(his, axis=0)

    def resolved_camera(self, size=(1024, 1024), camera: Camera | None = None) -> Camera:
        """The camera to use (given, the scene's, or the default three-quarter view), near/far fitted.
        A camera already fitted (near and far set) is returned as it is, so a camera resolved
        once is passed on through the pipeline at no further cost."""
        cam = camera or self.camera
        if cam is not None and cam.near is not None and cam.far is not None:
            return cam
        lo, hi = self.bounds()
        if cam is None:
            aspect = size[0] / size[1]
            cached = self._default_camera
            if cached is not None and cached[0] == (aspect, len(self.surfaces)):
                cam = cached[1]
            else:
                pts = self.control_points()
                if len(pts) > 20000:
                    pts = pts[np.linspace(0, len(pts) - 1, 20000).astype(int)]
                cam = Camera.three_quarter(lo, hi, up=self.up, aspect=aspect, points=pts)
                self._default_camera = ((aspect, len(self.surfaces)), cam)
        return cam.fitted(lo, hi)

    def with_camera(self, camera: Camera) -> "Scene":
        return replace(self, camera=camera)


def check_surface_count(scene: Scene, where: str):
    if not scene.surfaces:
        raise InputError(f"{where}: the scene has no surfaces")


__all__ = ["Material", "Light", "Style", "Part", "Scene", "NurbsSurface", "line_widths"]
