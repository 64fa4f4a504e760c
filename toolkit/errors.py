"""One error type for everything the user can get wrong.

The CLI catches :class:`MotionlapError`, prints ``file:line: message`` on one
line and exits with status 2; library users catch it like any exception.
"""
from __future__ import annotations

import importlib
import os


class MotionlapError(Exception):
    """Bad input: a file, the line in it (when known) and what was expected.

    Parameters
    ----------
    message : str
        What was wrong and what was expected instead.
    path : str or os.PathLike, optional
        The file that holds the problem.
    line : int, optional
        1-based line number in ``path``.
    """

    def __init__(self, message: str, path: str | os.PathLike | None = None,
                 line: int | None = None):
        self.message = message
        self.path = None if path is None else os.fspath(path)
        self.line = line
        super().__init__(self.format())

    def format(self) -> str:
        """``path:line: message`` on one line (a line break in a path or a message, which a
        file name may hold, is written as ``\\n``: one error stays one line)."""
        where = ""
        if self.path is not None:
            where = self.path + (f":{self.line}" if self.line is not None else "") + ": "
        elif self.line is not None:
            where = f"line {self.line}: "
        return _one_line(where + self.message)


def _one_line(text: str) -> str:
    return text.replace("\r", "\\r").replace("\n", "\\n")


class MissingDependency(MotionlapError):
    """An optional package (an extra) is needed for this feature."""

    def __init__(self, package: str, extra: str, feature: str):
        super().__init__(
            f"{feature} needs the Python package '{package}': "
            f"pip install 'motionlap[{extra}]'")


#: The extra that brings each optional package, by the name it is imported as.
EXTRA_OF = {"open3d": "viewer", "imageio_ffmpeg": "viewer", "PIL": "viewer",
            "igl": "skinning", "trimesh": "skinning", "manifold3d": "skinning",
            "meshopt": "gltf", "DracoPy": "gltf", "distributed": "batch", "tqdm": "batch",
            "matplotlib": "eval", "bvhio": "bench", "ufbx": "fbx"}
#: pip's name where it is not the import name.
PACKAGE_OF = {"igl": "libigl", "PIL": "pillow", "imageio_ffmpeg": "imageio-ffmpeg"}


def optional_import(module: str, feature: str):
    """Import an optional package (an extra), or say in one line what to install.

    The one way every layer imports its extras, inside the function that
    needs them, so the modules import without them.

    Parameters
    ----------
    module : str
        The import name (``"igl"``, ``"igl.copyleft.tetgen"``, ``"PIL.Image"``); its
        top-level package must be in :data:`EXTRA_OF`.
    feature : str
        What needs it, for the message (``"binding a mesh"``).

    Returns
    -------
    module

    Raises
    ------
    MissingDependency
        ``"binding a mesh needs the Python package 'libigl': pip install 'motionlap[skinning]'"``.
    """
    top = module.split(".")[0]
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingDependency(PACKAGE_OF.get(top, top), EXTRA_OF[top], feature) from None
