"""Quality measures of an edit (REPORT.json ``metrics``); tests and benchmarks use them.

All functions take global joint positions ``(F, J, 3)`` in file units.
"""
from __future__ import annotations

import numpy as np

from .contacts import Contacts, detect_contacts, joint_slides
from .rotations import kabsch
from .skeleton import Skeleton


def bone_pairs(skeleton: Skeleton, zero_tolerance: float | None = None) -> np.ndarray:
    """``(parent, child)`` joint pairs of the bones with a non-zero rest length: (E, 2) int."""
    if zero_tolerance is None:
        zero_tolerance = skeleton.zero_tolerance()
    child = np.flatnonzero((skeleton.bone_lengths() > zero_tolerance) & (skeleton.parents >= 0))
    return np.stack([skeleton.parents[child], child], axis=1)


def relative_distance_error(positions: np.ndarray, skeleton: Skeleton,
                            lengths: np.ndarray | None = None) -> float:
    """RDE: mean over bones and frames of ``| |v_a - v_b| / d_ab - 1 |`` (paper eq. 11).

    Parameters
    ----------
    positions : (F, J, 3) float
    skeleton : Skeleton
    lengths : (E,) float, optional
        Target bone lengths in :func:`bone_pairs` order (default: the rest offsets).
    """
    pairs = bone_pairs(skeleton)
    if lengths is None:
        lengths = skeleton.bone_lengths()[pairs[:, 1]]
    d = np.linalg.norm(positions[:, pairs[:, 1]] - positions[:, pairs[:, 0]], axis=2)
    return float(np.mean(np.abs(d / lengths - 1.0))) if d.size else 0.0


def acceleration_change(original: np.ndarray, edited: np.ndarray, frame_time: float,
                        mask: np.ndarray | None = None) -> float:
    """RMS change of joint accelerations (second differences), units/s^2 (paper Fig. 4).

    Parameters
    ----------
    original, edited : (F, J, 3) float
    frame_time : float
    mask : (F, J) bool, optional
        Vertices to measure (the unconstrained ones); default all.
    """
    if original.shape[0] < 3:
        return 0.0
    a0 = np.diff(original, 2, axis=0)
    a1 = np.diff(edited, 2, axis=0)
    diff = np.linalg.norm(a1 - a0, axis=2) / frame_time ** 2
    if mask is not None:
        m = np.asarray(mask)[1:-1]
        diff = diff[m]
    return float(np.sqrt(np.mean(diff ** 2))) if diff.size else 0.0


def acceleration_magnitude(positions: np.ndarray, frame_time: float) -> np.ndarray:
    """The second difference's norm / dt^2 per frame and joint: (F, J) float (zero at the ends)."""
    out = np.zeros(positions.shape[:2])
    if positions.shape[0] >= 3:
        out[1:-1] = np.linalg.norm(np.diff(positions, 2, axis=0), axis=2) / frame_time ** 2
    return out


def foot_skate(original: np.ndarray, edited: np.ndarray, skeleton: Skeleton, frame_time: float,
               up_axis: str = "+Y", contacts: Contacts | None = None
               ) -> dict[str, dict[str, float]]:
    """Foot skating before vs. after, on contacts detected on the original.

    A foot's skate is the sum over its joints (ankle, toe, toe tip) of each
    joint's horizontal travel over its own contact frames
    (:func:`motionlap.toolkit.contacts.joint_slides`).

    Parameters
    ----------
    original, edited : (F, J, 3) float
    skeleton : Skeleton
    frame_time : float
    up_axis : str
    contacts : Contacts, optional
        Detected on ``original`` (default: :func:`motionlap.toolkit.contacts.detect_contacts`).

    Returns
    -------
    dict side -> {"contact_frames", "travel_before", "travel_after"}
    """
    if contacts is None:
        contacts = detect_contacts(original, skeleton, frame_time, up_axis)
    before = joint_slides(original, contacts, up_axis)
    after = joint_slides(edited, contacts, up_axis)
    out = {}
    for side in dict.fromkeys(contacts.sides):
        cols = contacts.of_side(side)
        out[side] = {"contact_frames": int(contacts.mask[:, cols].any(axis=1).sum()),
                     "travel_before": float(before[cols].sum()),
                     "travel_after": float(after[cols].sum())}
    return out


def pose_distortion(original: np.ndarray, edited: np.ndarray, height: float) -> np.ndarray:
    """Per frame, RMS residual after rigid alignment of the edited pose to the original.

    Parameters
    ----------
    original, edited : (F, J, 3) float
    height : float
        Skeleton height: the result is relative to it.

    Returns
    -------
    distortion : (F,) float
    """
    R = kabsch(edited, original)
    e = edited - edited.mean(axis=1, keepdims=True)
    o = original - original.mean(axis=1, keepdims=True)
    aligned = np.einsum("fab,fjb->fja", R, e)
    # a root-only skeleton has no height: its one joint cannot be distorted
    return np.sqrt(np.mean(np.sum((aligned - o) ** 2, axis=2), axis=1)) / max(height, 1e-12)


#: A step between two frames is a jump when a joint moves this much of the height...
JUMP_HEIGHT_FRACTION = 0.2
#: ... and this many times the clip's median step.
JUMP_MEDIAN_FACTOR = 10.0


def pose_jumps(positions: np.ndarray, height: float) -> np.ndarray:
    """Frames after which the pose jumps: not motion, a cut (CMU's T-pose frame 0).

    Parameters
    ----------
    positions : (F, J, 3) float
    height : float
        The skeleton's height, the unit of :data:`JUMP_HEIGHT_FRACTION`.

    Returns
    -------
    (k,) int
        Each ``f`` where some joint moves from frame ``f`` to ``f + 1`` more
        than :data:`JUMP_HEIGHT_FRACTION` of the height and more than
        :data:`JUMP_MEDIAN_FACTOR` times the median step over the clip.

    Examples
    --------
    >>> P = np.zeros((5, 2, 3)); P[:, :, 0] = np.arange(5)[:, None] * 0.01
    >>> P[0] += 0.5
    >>> pose_jumps(P, 1.0).tolist()
    [0]
    """
    P = np.asarray(positions, dtype=np.float64)
    if len(P) < 2:
        return np.zeros(0, dtype=np.int64)
    step = np.sqrt((np.diff(P, axis=0) ** 2).sum(axis=2)).max(axis=1)
    return np.flatnonzero((step > JUMP_HEIGHT_FRACTION * height)
                          & (step > JUMP_MEDIAN_FACTOR * np.median(step)))
