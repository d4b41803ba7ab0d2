"""The JSON scene format (CONTRACT section 1), read strictly: unknown keys are an error."""
from __future__ import annotations

import json
import math

import numpy as np

from ..camera import Camera
from ..errors import InputError
from ..nurbs.surface import MAX_MAGNITUDE
from ..scene import Light, Material, Part, Scene, Style, style_fields
from .common import make_surface

TOP_KEYS = {"format", "version", "camera", "light", "background", "parts", "style"}
CAMERA_KEYS = {"projection", "eye", "target", "up", "fov_y_deg", "ortho_height", "near", "far"}
LIGHT_KEYS = {"direction", "space"}
PART_KEYS = {"name", "material", "surfaces"}
MATERIAL_KEYS = {"type", "color"}
SURFACE_KEYS = {"degree_u", "degree_v", "knots_u", "knots_v", "control_points", "weights"}


def _r(x, limit: int = 40) -> str:
    """repr of a value from the file, clipped so an error message stays one short line."""
    r = repr(x)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def _clip(msg: str, limit: int = 200) -> str:
    return msg if len(msg) <= limit else msg[: limit - 3] + "..."


def _keys(obj, allowed, where, required=()):
    if not isinstance(obj, dict):
        raise InputError(f"{where}: expected an object, got {type(obj).__name__}")
    unknown = sorted(set(obj) - allowed)
    if unknown:
        raise InputError(f"{where}: unknown key {_r(unknown[0])} (allowed: {', '.join(sorted(allowed))})")
    for k in required:
        if k not in obj:
            raise InputError(f"{where}: missing key {_r(k)}")


def _num(x, where, name):
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise InputError(f"{where}: {name} must be a number, got {type(x).__name__}")
    try:
        v = float(x)
    except OverflowError:
        raise InputError(f"{where}: {name} is too large") from None
    if not math.isfinite(v):
        raise InputError(f"{where}: {name} must be finite, got {_r(x)}")
    if abs(v) > MAX_MAGNITUDE:
        raise InputError(f"{where}: {name} = {v:.3g} is beyond the supported magnitude {MAX_MAGNITUDE:.0e}")
    return v


def _vec3(x, where, name):
    if not isinstance(x, list) or len(x) != 3:
        raise InputError(f"{where}: {name} must be a list of three numbers")
    return tuple(_num(c, where, name) for c in x)


def _numeric_array(x, where, name, ndim):
    """A nested list of plain numbers to a float64 array of the given rank, or a clear error."""
    def walk(a, depth):
        if depth == ndim:
            if isinstance(a, bool) or not isinstance(a, (int, float)):
                raise InputError(f"{where}: {name} must hold numbers, found {type(a).__name__}")
            return
        if not isinstance(a, list):
            raise InputError(f"{where}: {name} must be nested {ndim} deep (lists of numbers)")
        for b in a:
            walk(b, depth + 1)
    walk(x, 0)
    try:
        arr = np.array(x, dtype=np.float64)
    except (ValueError, OverflowError):
        raise InputError(f"{where}: {name} is ragged (rows of different lengths) or out of range") from None
    if arr.ndim != ndim:
        raise InputError(f"{where}: {name} is ragged (rows of different lengths)")
    return arr


def parse_camera(c, where) -> Camera:
    _keys(c, CAMERA_KEYS, where, required=("eye", "target"))
    kw = {"eye": _vec3(c["eye"], where, "eye"), "target": _vec3(c["target"], where, "target")}
    if "up" in c:
        kw["up"] = _vec3(c["up"], where, "up")
    proj = c.get("projection", "perspective")
    if proj not in ("perspective", "orthographic"):
        raise InputError(f"{where}: projection must be 'perspective' or 'orthographic', got {_r(proj)}")
    kw["projection"] = proj
    for k in ("fov_y_deg", "ortho_height", "near", "far"):
        if k in c and c[k] is not None:
            kw[k] = _num(c[k], where, k)
    try:
        return Camera(**kw)
    except InputError as e:
        raise InputError(f"{where}: {_clip(str(e).removeprefix('camera: '))}") from None


def parse_style(s, where) -> Style:
    s = style_fields(s, where) if isinstance(s, dict) else s
    _keys(s, Style.keys(), where)
    kw = {}
    for k, v in s.items():
        if k == "lines":
            if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
                raise InputError(f"{where}: lines must be a list of line kinds")
            kw[k] = tuple(v)
        elif k in ("shading", "line_weights"):
            if not isinstance(v, str):
                raise InputError(f"{where}: {k} must be a string")
            kw[k] = v
        elif k in ("highlights", "white_interior", "subpixel_lines"):
            if not isinstance(v, bool):
                raise InputError(f"{where}: {k} must be true or false")
            kw[k] = v
        elif k == "metal_seed":
            if isinstance(v, bool) or not isinstance(v, int):
                raise InputError(f"{where}: metal_seed must be an integer")
            kw[k] = v
        else:
            kw[k] = _num(v, where, k)
    try:
        return Style(**kw)
    except InputError as e:
        raise InputError(f"{where}: {_clip(str(e))}") from None


def parse_scene(doc, path: str = "<scene>") -> Scene:
    _keys(doc, TOP_KEYS, path, required=("parts",))
    if "format" in doc and doc["format"] != "gbuffer-npr-scene":
        raise InputError(f"{path}: format must be 'gbuffer-npr-scene', got {_r(doc['format'])}")
    if "version" in doc and (isinstance(doc["version"], bool) or doc["version"] != 1):
        raise InputError(f"{path}: version {_r(doc['version'])} is not supported (this reader knows version 1)")
    camera = parse_camera(doc["camera"], f"{path}, camera") if doc.get("camera") is not None else None
    light = Light()
    if "light" in doc:
        lw = f"{path}, light"
        _keys(doc["light"], LIGHT_KEYS, lw)
        kw = {}
        if "direction" in doc["light"]:
            kw["direction"] = _vec3(doc["light"]["direction"], lw, "direction")
        if "space" in doc["light"]:
            kw["space"] = doc["light"]["space"]
        try:
            light = Light(**kw)
        except InputError as e:
            raise InputError(f"{lw}: {_clip(str(e))}") from None
    background = (1.0, 1.0, 1.0)
    if "background" in doc:
        background = _vec3(doc["background"], path, "background")
        if any(not 0 <= c <= 1 for c in background):
            raise InputError(f"{path}: background must be three numbers in [0, 1]")
    style = parse_style(doc["style"], f"{path}, style") if "style" in doc else Style()
    parts_doc = doc["parts"]
    if not isinstance(parts_doc, list) or not parts_doc:
        raise InputError(f"{path}: parts must be a non-empty list")
    parts = []
    n_surface = 0
    for pi, pd in enumerate(parts_doc, start=1):
        pname = pd.get("name", f"part{pi}") if isinstance(pd, dict) else f"part{pi}"
        pw = f"{path}, part {pi} ({_r(pname)})" if isinstance(pname, str) else f"{path}, part {pi}"
        _keys(pd, PART_KEYS, pw, required=("surfaces",))
        if not isinstance(pname, str):
            raise InputError(f"{pw}: name must be a string")
        material = Material()
        if "material" in pd:
            mw = f"{pw}, material"
            _keys(pd["material"], MATERIAL_KEYS, mw)
            kw = {}
            if "type" in pd["material"]:
                kw["type"] = pd["material"]["type"]
            if "color" in pd["material"]:
                kw["color"] = _vec3(pd["material"]["color"], mw, "color")
            try:
                material = Material(**kw)
            except InputError as e:
                raise InputError(f"{mw}: {_clip(str(e))}") from None
        sd_list = pd["surfaces"]
        if not isinstance(sd_list, list) or not sd_list:
            raise InputError(f"{pw}: surfaces must be a non-empty list")
        surfaces = []
        for sd in sd_list:
            n_surface += 1
            sw = f"{pw}, surface {n_surface}"
            _keys(sd, SURFACE_KEYS, sw, required=("degree_u", "degree_v", "knots_u", "knots_v", "control_points"))
            for k in ("degree_u", "degree_v"):
                if isinstance(sd[k], bool) or not isinstance(sd[k], int):
                    raise InputError(f"{sw}: {k} must be an integer, got {_r(sd[k])}")
            ku = _numeric_array(sd["knots_u"], sw, "knots_u", 1)
            kv = _numeric_array(sd["knots_v"], sw, "knots_v", 1)
            cp = _numeric_array(sd["control_points"], sw, "control_points", 3)
            w = _numeric_array(sd["weights"], sw, "weights", 2) if sd.get("weights") is not None else None
            s = make_surface(sd["degree_u"], sd["degree_v"], ku, kv, cp, w, sw)
            if s is not None:
                surfaces.append(s)
        parts.append(Part(name=pname, surfaces=surfaces, material=material))
    if not any(p.surfaces for p in parts):
        raise InputError(f"{path}: no usable surface (every surface was skipped as degenerate)")
    return Scene(parts=parts, camera=camera, light=light, background=background, style=style, source=path)


def load_json(path: str) -> Scene:
    try:
        with open(path, "rb") as f:
            raw = f.read()
        doc = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not valid JSON: {e.msg} at line {e.lineno} column {e.colno}") from None
    except RecursionError:
        raise InputError(f"{path}: JSON nested too deeply") from None
    return parse_scene(doc, path)
