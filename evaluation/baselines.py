"""Baselines that the 3D+t motion Laplacian is compared with (issue 6).

* :func:`motionlap.evaluation.warping.motion_warping` (its own module): displacement
  mapping (Witkin and Popovic 1995), the way animation packages edit mocap.
* :class:`PerFrameSpatialEditor`: a per-frame spatial Laplacian with a
  temporal smoothness term (the approach Le Naour et al. 2013, sec. 2,
  contrast themselves with: Ho, Komura and Tai 2010): the Laplacian of each
  frame's skeleton graph, no temporal edges, plus
  ``lambda^2 sum_k |(v_{k+1} - v_k) - (v0_{k+1} - v0_k)|^2``; rotations and
  bone lengths by the same machinery as ours (slerped ``T_k``, the
  dual-corrected alternation of Algorithm 1).
* :func:`apply_edits_with`: :func:`motionlap.toolkit.edits.apply_edits` with the
  editor class as a parameter (same chunk handling, same constraint rows,
  the same kept contacts, ground and objects).

The uniform-weight and no-rotation-control baselines are our solver with
``SolverSettings(uniform=True)`` and ``rotation="none"``.

numpy + scipy only.

References
----------
* E. S. L. Ho, T. Komura, C.-L. Tai, *Spatial relationship preserving
  character motion adaptation*, SIGGRAPH 2010 (a spatial Laplacian per frame,
  coupled across frames by a smoothness term).
* T. Le Naour, N. Courty, S. Gibet, *Spatio-temporal coupling with the 3D+t
  motion Laplacian*, CAVW 2013 (ours; sec. 2 sets it against per-frame methods).
"""
from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from motionlap.toolkit.contacts import Contacts
from motionlap.toolkit.edits import EditOutcome, EditSession, EditSpec
from motionlap.toolkit.graph import difference_operator, laplacian
from motionlap.toolkit.skeleton import Motion
from motionlap.toolkit.solver import MotionLaplacianEditor, SolverSettings


# ------------------------------------------------------------------ per-frame spatial Laplacian
class PerFrameSpatialEditor(MotionLaplacianEditor):
    """Per-frame spatial Laplacian plus temporal smoothing (Ho, Komura, Tai 2010 style).

    The least-squares system is ours (paper eq. 10) with the Laplacian of the
    3D+t graph replaced by the block-diagonal Laplacian of the per-frame
    skeleton graphs (no temporal edges, uniform weights) and with extra rows
    ``lambda (v_{i,k+1} - v_{i,k}) = lambda (v0_{i,k+1} - v0_{i,k})`` that
    keep the frame-to-frame displacement of every vertex (a smoothness term
    on the edit's displacement field). Rotation control and the bone-length
    alternation are inherited unchanged.

    Parameters
    ----------
    skeleton, positions, settings, bone_lengths, distances
        As :class:`motionlap.toolkit.solver.MotionLaplacianEditor`; ``positions`` is
        (F, J, 3).
    smoothness : float
        ``lambda``, the weight of the temporal smoothness rows.
    """

    def __init__(self, skeleton, positions, settings: SolverSettings | None = None,
                 bone_lengths=None, distances=None, smoothness: float = 1.0):
        super().__init__(skeleton, positions, settings, bone_lengths=bone_lengths,
                         distances=distances)
        t0 = time.perf_counter()
        F, Jg, n = self.num_frames, self.Jg, self.n
        self.smoothness = float(smoothness)
        spatial = (np.arange(F)[:, None, None] * Jg + self.graph.bones[None]).reshape(-1, 2)
        self.L = laplacian(spatial, np.ones(len(spatial)), n)
        self.delta = np.asarray(self.L @ self.original)
        a = np.arange((F - 1) * Jg)
        self.temporal_difference = difference_operator(np.stack([a, a + Jg], axis=1), n)
        self.temporal_target = np.asarray(self.temporal_difference @ self.original)
        s = self.settings
        stacked = sp.vstack([s.laplacian_weight * self.L, s.distance_weight * self.D,
                             self.smoothness * self.temporal_difference]).tocsr()
        self._use_normal_matrix(stacked.T @ stacked)
        self._smooth_rhs = self.smoothness ** 2 * np.asarray(
            self.temporal_difference.T @ self.temporal_target)
        self.build_s += time.perf_counter() - t0

    def _laplacian_rhs(self, T):
        rhs, Td = super()._laplacian_rhs(T)
        return rhs + self._smooth_rhs, Td

    def energy(self, V, Td, gamma, T=None) -> float:
        """Our energy (eq. 9 with the per-frame Laplacian) plus the smoothness term."""
        r = self.temporal_difference @ V - self.temporal_target
        return super().energy(V, Td, gamma, T) + self.smoothness ** 2 * float(np.sum(r * r))


def apply_edits_with(editor_factory, motion: Motion, spec: EditSpec,
                     positions: np.ndarray | None = None,
                     track_energy: bool = False, up: str = "+Y",
                     contacts: Contacts | None = None) -> EditOutcome:
    """:func:`motionlap.toolkit.edits.apply_edits` with another editor (same chunk rules,
    same rows).

    The session (:class:`motionlap.toolkit.edits.EditSession`) builds the rows that do
    not depend on the editor: the user's constraints, the held chunk
    neighbours, the kept contacts (``spec.contacts``), the ground and the
    objects; so every editor plugged in here keeps the same contacts as ours.

    Parameters
    ----------
    editor_factory : callable (skeleton, positions, settings, distances) -> editor
    motion : Motion
    spec : EditSpec
    positions : (F, J, 3) float, optional
    track_energy : bool
        Record the energy per iteration (paper Fig. 5).
    up : str
        The clip's up axis (contacts, ground).
    contacts : Contacts, optional
        Detected on the whole original clip already (pass ours: the same object
        for every method).

    Returns
    -------
    EditOutcome
    """
    return EditSession(motion, spec, positions, editor_factory, up=up,
                       contacts=contacts).solve(track_energy)
