"""One ``load``/``save`` for motions, dispatching on the file extension."""
from __future__ import annotations

import os

from .errors import MotionlapError
from .skeleton import Motion

_READERS = {".bvh": "toolkit.bvh:read_bvh"}
_WRITERS = {".bvh": "toolkit.bvh:write_bvh"}


def _resolve(table: dict, path: str, what: str):
    ext = os.path.splitext(path)[1].lower()
    if ext not in table:
        raise MotionlapError(f"cannot {what} '{ext or path}' files: expected one of "
                             f"{sorted(table)}", path)
    module, name = table[ext].split(":")
    import importlib
    return getattr(importlib.import_module(module), name)


def load_motion(path: str | os.PathLike) -> Motion:
    """Read a motion file (BVH)."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise MotionlapError("no such file", path)
    return _resolve(_READERS, path, "read")(path)


def save_motion(path: str | os.PathLike, motion: Motion) -> None:
    """Write a motion file (BVH), atomically."""
    path = os.fspath(path)
    _resolve(_WRITERS, path, "write")(path, motion)
