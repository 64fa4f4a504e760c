"""A bound mesh for interactive use: joint positions of a clip in, vertices out.

The viewer (the layer above) shows the skinned character while the clip is
edited: ``LiveMesh(mesh_path, skeleton_path, clip_skeleton).deform(P)`` with
``P`` the (J, 3) joint positions in the *clip's* joint order. Binding uses
biharmonic coordinates by default (handles along and around the bones, moved
by the rotations fitted to the positions) and the on-disk bind cache, so
reopening a mesh is immediate.
"""
from __future__ import annotations

import os

import numpy as np

from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.skeleton import Skeleton
from motionlap.toolkit.skeleton_json import read_skeleton_json


class LiveMesh:
    """A mesh bound to its SKELETON.json, driven by another skeleton's joint positions.

    Parameters
    ----------
    mesh_path : str or PathLike
        Closed triangle mesh (OBJ, PLY, GLB).
    skeleton_path : str or PathLike
        SKELETON.json of the mesh's rest pose.
    clip_skeleton : Skeleton
        Skeleton of the positions given to :meth:`deform`; it must have the
        same joint names (any order).
    method : {"bbw", "biharmonic", "laplacian"}
    cache_dir : str, optional
        Bind cache folder (default ``~/.cache/motionlap``).
    quiet : bool

    Attributes
    ----------
    faces : (m, 3) int
    rest_vertices : (n, 3) float
    """

    def __init__(self, mesh_path, skeleton_path, clip_skeleton: Skeleton,
                 method: str = "bbw", cache_dir: str | None = None, quiet: bool = False):
        from .bind import bind
        from .mesh_io import load_mesh
        self.skeleton, _ = read_skeleton_json(skeleton_path)
        names = self.skeleton.names
        missing = [n for n in names if n not in clip_skeleton.names]
        if missing:
            raise MotionlapError(
                f"the clip has no joints {missing[:8]}{'...' if len(missing) > 8 else ''} of the "
                "mesh's skeleton: expected a clip on that skeleton (same joint names)",
                os.fspath(skeleton_path))
        # clip joint index of every mesh-skeleton joint
        self._order = np.array([clip_skeleton.names.index(n) for n in names])
        self.rest_vertices, self.faces = load_mesh(mesh_path)
        self.binding = bind(self.rest_vertices, self.faces, self.skeleton, method,
                            cache_dir=cache_dir, quiet=quiet, path=os.fspath(mesh_path))

    def deform(self, positions: np.ndarray) -> np.ndarray:
        """Vertices for joint positions in the clip's order.

        Parameters
        ----------
        positions : (J, 3) or (F, J, 3) float

        Returns
        -------
        (n, 3) or (F, n, 3) float
        """
        P = np.asarray(positions, dtype=np.float64)
        return self.binding.deform(P[..., self._order, :], self.skeleton)
