"""One ``load``/``write`` for motions and the outputs of every command.

Readers and writers are found by file extension in :data:`READERS` and
:data:`WRITERS` (``".ext": "module:function"``, imported when used): adding a
format is one module plus one line in each table. Outputs are written as a
set (:func:`write_outputs`): each to a temporary file beside its destination,
then all renamed at the end, so a failure leaves every output as it was.
"""
from __future__ import annotations

import contextlib
import importlib
import os

import numpy as np

from .atomic import atomic_path
from .errors import MotionlapError
from .skeleton import Motion

#: extension -> "module:function(path) -> Motion"
READERS = {".bvh": "toolkit.bvh:read_bvh"}
#: extension -> "module:function(motion) -> str" (the file's text)
WRITERS = {".bvh": "toolkit.bvh:bvh_text"}


def _resolve(table: dict, path: str, what: str):
    ext = os.path.splitext(path)[1].lower()
    if ext not in table:
        raise MotionlapError(f"cannot {what} '{ext or path}' files: expected one of "
                             f"{sorted(table)}", path)
    module, name = table[ext].split(":")
    return getattr(importlib.import_module(module), name)


def load_motion(path: str | os.PathLike, scale: float = 1.0) -> Motion:
    """Read a motion file, lengths multiplied by ``scale`` (an explicit unit change).

    Parameters
    ----------
    path : str or PathLike
        A clip in a format of :data:`READERS` (BVH).
    scale : float
        Multiplies every length (CMU units to metres: 0.056444).

    Returns
    -------
    Motion
    """
    if not (np.isfinite(scale) and scale > 0):
        raise MotionlapError(f"--scale must be a positive number, got {scale}")
    path = os.fspath(path)
    if not os.path.exists(path):
        raise MotionlapError("no such file", path)
    motion = _resolve(READERS, path, "read")(path)
    return motion if scale == 1.0 else motion.scaled(scale)


def write_outputs(outputs: list[tuple[str, object]]) -> None:
    """Write several outputs atomically as a set.

    Parameters
    ----------
    outputs : list of (path, payload)
        ``str``: text (UTF-8, ``\\n`` line ends); ``bytes``: as they are;
        ``dict``: arrays saved as a compressed ``.npz``; :class:`Motion`: a
        clip in the format of the path's extension (:data:`WRITERS`).
    """
    with contextlib.ExitStack() as stack:
        for path, payload in outputs:
            if isinstance(payload, Motion):
                payload = _resolve(WRITERS, os.fspath(path), "write")(payload)
            tmp = stack.enter_context(atomic_path(path))
            if isinstance(payload, str):
                with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                    fh.write(payload)
            elif isinstance(payload, bytes):
                with open(tmp, "wb") as fh:
                    fh.write(payload)
            elif isinstance(payload, dict):
                with open(tmp, "wb") as fh:
                    np.savez_compressed(fh, **payload)
            else:
                raise TypeError(f"cannot write a {type(payload).__name__} to {path}")


def check_output_path(path: str | None, flag: str) -> None:
    """Refuse an output path whose folder is missing or that names a folder (before any work).

    Parameters
    ----------
    path : str or None
        The output file (None: not asked for).
    flag : str
        The option that gave it, for the message (``-o``, ``--report``...).
    """
    if path is None:
        return
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise MotionlapError(f"{flag}: the folder {folder} does not exist", path)
    if os.path.isdir(path):
        raise MotionlapError(f"{flag}: is a folder, expected a file name", path)
