"""Foot contacts: which joints are feet, when they are planted, how far they slide.

One module for every command that needs contacts (edit reports, the demo,
retargeting, the evaluation): detection by height and speed thresholds
relative to the body, the ground under the feet, runs of consecutive contact
frames, and the horizontal travel of a foot over its contacts (foot skate).

An up direction is an axis name (``"+Y"``) or a unit vector.
"""
from __future__ import annotations

import re

import numpy as np

from .skeleton import Skeleton, up_vector

_FOOT_PATTERNS = {
    "left": [r"^left_?toe_?base$", r"^left_?toe$", r"^left_?foot$", r"^left_?ankle$",
             r"^l_?toe", r"^l_?foot$", r"^l_?ankle$", r"^lfoot$", r"^ltoe"],
    "right": [r"^right_?toe_?base$", r"^right_?toe$", r"^right_?foot$", r"^right_?ankle$",
              r"^r_?toe", r"^r_?foot$", r"^r_?ankle$", r"^rfoot$", r"^rtoe"],
}


def foot_joints(skeleton: Skeleton) -> dict[str, np.ndarray]:
    """The joints of each foot (ankle, toe and the toe's End Site), found by name.

    Returns
    -------
    dict side -> (k,) int
        ``{"left": [...], "right": [...]}``; a side whose names are not
        recognised is left out.
    """
    out = {}
    names = [n.lower() for n in skeleton.names]
    for side, patterns in _FOOT_PATTERNS.items():
        found = [j for j, n in enumerate(names)
                 if any(re.match(p, n) for p in patterns) and not skeleton.end_site[j]]
        ends = [j for j in range(skeleton.num_joints)
                if skeleton.end_site[j] and skeleton.parents[j] in found]
        if found:
            out[side] = np.array(sorted(found + ends), dtype=np.int64)
    return out


def _up(up: str | np.ndarray) -> np.ndarray:
    return up_vector(up) if isinstance(up, str) else np.asarray(up, dtype=np.float64)


def lowest_height(positions: np.ndarray, joints: np.ndarray, up: str | np.ndarray = "+Y"
                  ) -> np.ndarray:
    """Height of the lowest of ``joints`` along ``up`` in every frame: (F,) float."""
    return (positions[:, joints] @ _up(up)).min(axis=1)


def ground_height(positions: np.ndarray, joints: np.ndarray, up: str | np.ndarray = "+Y"
                  ) -> float:
    """The ground: the 2nd percentile over the frames of the joints' lowest point.

    Parameters
    ----------
    positions : (F, J, 3) float
        At least one frame.
    joints : (k,) int
        One foot, or both (:func:`foot_joints`).
    up : str or (3,) float
    """
    return float(np.percentile(lowest_height(positions, joints, up), 2))


def detect_contacts(positions: np.ndarray, joints: np.ndarray, frame_time: float,
                    up_axis: str = "+Y", height: float | None = None,
                    height_threshold: float = 0.06, speed_threshold: float = 0.3,
                    ground: float | None = None) -> np.ndarray:
    """Frames where a foot is planted: low and slow.

    Parameters
    ----------
    positions : (F, J, 3) float
    joints : (k,) int
        The joints of one foot; its lowest one decides.
    frame_time : float
    up_axis : str
    height : float, optional
        Skeleton height (default: the motion's extent along up, frame 0).
    height_threshold : float
        Contact when the foot is within this fraction of ``height`` of the ground.
    speed_threshold : float
        ... and moves slower than this many ``height`` per second.
    ground : float, optional
        Ground height (default: :func:`ground_height` of this foot).

    Returns
    -------
    contact : (F,) bool
    """
    up = up_vector(up_axis)
    low = lowest_height(positions, joints, up)
    if height is None:
        hp = positions[0] @ up
        height = float(hp.max() - hp.min())
    if ground is None:
        ground = ground_height(positions, joints, up) if len(low) else 0.0
    p = positions[:, joints].mean(axis=1)
    v = np.zeros(len(p))
    if len(p) > 1:
        d = np.linalg.norm(np.diff(p, axis=0), axis=1) / frame_time
        v[1:] = d
        v[0] = d[0]
        v[1:-1] = np.minimum(d[:-1], d[1:])  # a contact frame is slow on one side at least
    return (low - ground < height_threshold * height) & (v < speed_threshold * height)


def horizontal_travel(positions: np.ndarray, joints: np.ndarray, contact: np.ndarray,
                      up_axis: str | np.ndarray = "+Y") -> float:
    """Horizontal distance a foot travels between consecutive contact frames (skating).

    Parameters
    ----------
    positions : (F, J, 3) float
    joints : (k,) int
    contact : (F,) bool
    up_axis : str or (3,) float
        An axis name or the up vector.

    Returns
    -------
    float
        Sum over pairs of consecutive contact frames of the horizontal
        displacement of the foot's mean point.
    """
    up = _up(up_axis)
    p = positions[:, joints].mean(axis=1)
    p = p - np.outer(p @ up, up)
    both = contact[1:] & contact[:-1]
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    return float(step[both].sum())


def contact_runs(contact: np.ndarray) -> list[np.ndarray]:
    """Runs of consecutive contact frames.

    Parameters
    ----------
    contact : (F,) bool

    Returns
    -------
    list of (k,) int
        The frame indices of each run, in order; empty when there is no contact.

    Examples
    --------
    >>> [r.tolist() for r in contact_runs(np.array([0, 1, 1, 0, 1], bool))]
    [[1, 2], [4]]
    """
    frames = np.flatnonzero(contact)
    if not len(frames):
        return []
    return np.split(frames, np.flatnonzero(np.diff(frames) > 1) + 1)
