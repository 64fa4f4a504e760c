"""Where two pieces of motion meet: what :mod:`~motionlap.toolkit.loop` and
:mod:`~motionlap.toolkit.stitch` share.

A seam is made seamless by one edit of the 3D+t Laplacian
(:func:`seam_edit`): the frames on each side of it are asked to be one
half-way pose (:func:`halfway_pose`: local rotations slerped half-way, so it
is bone-exact) with the clip's own steps beside it, and heavy temporal edges
(:data:`SEAM_TEMPORAL`) spread the change over the frames around, with every
stance held to itself where the edit carries it (``"contacts": "carry"``).
"""
from __future__ import annotations

import numpy as np

from .rotations import axis_angle_to_matrix, matrix_to_quat, quat_slerp, quat_to_matrix
from .skeleton import Motion

#: The temporal weights of a seam's edit (EDITS.json ``temporal``): the change spread over
#: the frames around, not bent in at the seam.
SEAM_TEMPORAL = {"alpha": 300.0, "beta": 0.0}


def yaw_fit(A: np.ndarray, B: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The turn about ``up`` and the horizontal translation best carrying points A onto B.

    Parameters
    ----------
    A, B : (n, 3) float
        Corresponding points.
    up : (3,) float
        Unit vector.

    Returns
    -------
    R : (3, 3) float
        A turn about ``up``.
    t : (3,) float
        Horizontal: ``x -> R x + t``.

    Examples
    --------
    >>> up = np.array([0.0, 1.0, 0.0])
    >>> A = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.0], [0.0, 1.0, 3.0]])
    >>> R0 = axis_angle_to_matrix(up, 30.0)
    >>> R, t = yaw_fit(A, A @ R0.T + [5.0, 0.0, 1.0], up)
    >>> bool(np.allclose(R, R0)), bool(np.allclose(t, [5.0, 0.0, 1.0]))
    (True, True)
    """
    def flat(X):
        return X - np.outer(X @ up, up)

    a, b = flat(A), flat(B)
    ca, cb = a.mean(0), b.mean(0)
    e1 = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    pa = np.stack([(a - ca) @ e1, (a - ca) @ e2], 1)
    pb = np.stack([(b - cb) @ e1, (b - cb) @ e2], 1)
    # the angle from e1 towards e2, which is a turn about up (right-handed)
    angle = np.arctan2(np.sum(pa[:, 0] * pb[:, 1] - pa[:, 1] * pb[:, 0]),
                       np.sum(pa[:, 0] * pb[:, 0] + pa[:, 1] * pb[:, 1]))
    R = axis_angle_to_matrix(up, np.degrees(angle))
    return R, cb - R @ ca


def body_frame_poses(P: np.ndarray, up: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Each frame's joints relative to its root, turned to the heading of ``reference`` (a
    root-relative pose (J, 3)): (F, J, 3)."""
    rel = P - P[:, :1]
    out = np.empty_like(rel)
    for f in range(len(P)):     # one 2-D fit per frame: cheap, and clear
        R, _ = yaw_fit(rel[f], reference, up)
        out[f] = rel[f] @ R.T
    return out


def turn_degrees(R: np.ndarray, up: np.ndarray) -> float:
    """The angle of a turn about ``up`` (counter-clockwise seen from above), degrees."""
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(np.degrees(np.arctan2(axis @ up, np.trace(R) - 1.0)))


def carried(motion: Motion, frame: int, R: np.ndarray, t: np.ndarray):
    """A frame's local rotations (J, 3, 3) and translations (J, 3), the whole body carried
    by ``x -> R x + t``."""
    rot, tr = motion.rotations[frame].copy(), motion.translations[frame].copy()
    rot[0], tr[0] = R @ rot[0], R @ tr[0] + t
    return rot, tr


def halfway_pose(X, Y) -> tuple[np.ndarray, np.ndarray]:
    """The pose half-way between two poses ``(local rotations (J, 3, 3), translations
    (J, 3))`` of one skeleton: rotations slerped, translations averaged (same tuple form)."""
    rot = quat_to_matrix(quat_slerp(matrix_to_quat(X[0]), matrix_to_quat(Y[0]), 0.5))
    return rot, 0.5 * (X[1] + Y[1])


def pose_positions(motion: Motion, pose) -> np.ndarray:
    """Joint positions (J, 3) of a pose ``(rotations, translations)`` of the clip's skeleton."""
    return Motion(motion.skeleton, pose[0][None], pose[1][None], motion.frame_time
                  ).positions()[0]


def seam_edit(motion: Motion, targets: list[tuple[int, np.ndarray]], up: str = "+Y",
              chunk: tuple[int, int] | None = None):
    """The edit that makes a seam seamless: every joint of the given frames asked to be at
    the given positions, the rest solved with the Laplacian (see the module's text).

    Parameters
    ----------
    motion : Motion
    targets : list of (frame, (J, 3) float)
    up : str
    chunk : (int, int), optional
        The frames edited (default: all); the others are kept as they are.

    Returns
    -------
    written : Motion
        Rotations fitted to the solved positions.
    report : dict
        The edit's REPORT.json.
    """
    from .edits import apply_edits, parse_edits
    from .fitting import motion_from_positions
    from .report import edit_report

    names = motion.skeleton.names
    doc = {"temporal": SEAM_TEMPORAL, "contacts": "carry",
           "constraints": [{"joint": names[j], "frame": int(f), "position": X[j].tolist()}
                           for f, X in targets for j in range(len(names))]}
    if chunk is not None:
        doc["frames"] = [int(chunk[0]), int(chunk[1])]
    spec = parse_edits(doc, motion.skeleton, motion.num_frames)
    outcome = apply_edits(motion, spec, up=up)
    a, b = spec.frames
    written = motion_from_positions(motion, outcome.positions, np.arange(a, b + 1))
    return written, edit_report(motion, outcome, written, up)
