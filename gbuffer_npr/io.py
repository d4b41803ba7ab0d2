"""Output files, written atomically: a temporary file beside the target, then a rename.

A run that fails or is killed mid-write leaves an existing file at the target untouched.
"""
from __future__ import annotations

import io
import json
import os
import tempfile

import numpy as np

from .errors import InputError


def atomic_write_bytes(path: str, data: bytes) -> None:
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise InputError(f"{path}: the folder {d} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix="-" + os.path.basename(path), dir=d)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        # mkstemp makes 0600 files: give the output the mode an ordinary open() would (or keep the old one's)
        try:
            mode = os.stat(path).st_mode & 0o777
        except FileNotFoundError:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def encode_png(image: np.ndarray) -> bytes:
    """RGB(A) or grey uint8 image [row, col], row 0 at the top, to PNG bytes."""
    import cv2

    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise ValueError("encode_png wants uint8")
    if img.ndim == 3 and img.shape[2] == 3:
        img = img[..., ::-1]
    elif img.ndim == 3 and img.shape[2] == 4:
        img = img[..., [2, 1, 0, 3]]
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def write_png(path: str, image: np.ndarray) -> None:
    atomic_write_bytes(path, encode_png(image))


def write_npz(path: str, **arrays) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def write_json(path: str, obj) -> None:
    atomic_write_bytes(path, (json.dumps(obj, separators=(",", ":")) + "\n").encode())


def write_text(path: str, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def read_npz(path: str) -> dict:
    """Read an npz without ever unpickling anything."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
