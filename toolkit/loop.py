"""A seamless cycle: frames A..B of a clip made to loop, through the 3D+t Laplacian.

Played as a loop, frame B is followed by frame A moved by the cycle's
travel ``G`` (a turn about the vertical and a translation: a walk loop walks
on). ``G`` is the rigid motion about the vertical that best carries frame A
onto the frame that followed B in the clip (:func:`seam_transform`); what
it leaves, ``D = P[B+1] - G P[A]`` per joint, is the jump at the seam. The
loop is one edit of the stretch (:func:`loop_motion`): frame A's joints are
asked to be at ``P[A] + G^-1 D / 2``, frame B's at ``P[B] - D / 2``, so that
``G`` of the new first frame follows the new last frame as ``P[B+1]``
followed ``P[B]``; the Laplacian spreads the two half-corrections over the
cycle with the poses, the bone lengths and the planted feet kept (heavy
temporal edges, alpha 300 and beta 0: the correction is spread, not bent
in at the ends).

With ``search``, the loop points are moved (within half a second) to the
pair whose poses, turned to the same heading, differ least
(:func:`find_loop_points`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import MotionlapError
from .rotations import axis_angle_to_matrix, matrix_to_quat, quat_slerp, quat_to_matrix
from .skeleton import Motion, up_vector

#: The temporal weights of a loop's edit (EDITS.json ``temporal``): spread, not bent.
LOOP_TEMPORAL = {"alpha": 300.0, "beta": 0.0}
#: A loop lasts at least this long (seconds).
MIN_LOOP_SECONDS = 1.0
#: ``search`` looks this far (seconds) around each loop point.
SEARCH_SECONDS = 0.5


@dataclass
class Loop:
    """A loop made by :func:`loop_motion`.

    Attributes
    ----------
    motion : Motion
        Frames ``first..last`` made seamless (``last - first + 1`` frames).
    first, last : int
        The loop points used (the clip's frames).
    rotation : (3, 3) float
        The cycle's turn about the vertical.
    travel : (3,) float
        The cycle's translation (the root's travel over one cycle).
    turn_degrees : float
        The cycle's turn about the up axis (counter-clockwise seen from above).
    seam_jump : float
        The largest joint jump at the seam before (units).
    report : dict
        The edit's report (REPORT.json): targets, RDE, contacts kept.
    """

    motion: Motion
    first: int
    last: int
    rotation: np.ndarray
    travel: np.ndarray
    turn_degrees: float
    seam_jump: float
    report: dict


def _yaw_fit(A: np.ndarray, B: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The turn about ``up`` and the horizontal translation best carrying points A onto B."""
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


def seam_transform(P: np.ndarray, first: int, after_last: np.ndarray,
                   up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cycle's rigid motion about the vertical: frame ``first`` onto ``after_last``.

    Parameters
    ----------
    P : (F, J, 3) float
    first : int
    after_last : (J, 3) float
        The frame that follows the loop's last one in the clip.
    up : (3,) float

    Returns
    -------
    R : (3, 3) float
        A turn about ``up``.
    t : (3,) float
        A horizontal translation: ``x -> R x + t``.
    """
    return _yaw_fit(P[first], after_last, up)


def body_frame_poses(P: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Each frame's joints relative to its root, turned to one heading: (F, J, 3)."""
    rel = P - P[:, :1]
    out = np.empty_like(rel)
    ref = rel[0]
    for f in range(len(P)):     # one 2-D fit per frame: cheap, and clear
        R, _ = _yaw_fit(rel[f], ref, up)
        out[f] = rel[f] @ R.T
    return out


def find_loop_points(P: np.ndarray, first: int, last: int, frame_time: float,
                     up: np.ndarray) -> tuple[int, int]:
    """Loop points within :data:`SEARCH_SECONDS` of ``first`` and ``last``: the pair whose
    poses (root-relative, turned to one heading; and their velocities) differ least between
    frame ``a`` and the frame after ``b``."""
    F = len(P)
    w = max(int(round(SEARCH_SECONDS / frame_time)), 1)
    min_len = int(np.ceil(MIN_LOOP_SECONDS / frame_time))
    A = np.arange(max(first - w, 1), min(first + w, F - 2) + 1)
    Bn = np.arange(max(last - w, 0) + 1, min(last + w, F - 2) + 1)   # the frame after b
    poses = body_frame_poses(P, up)
    vel = poses[1:] - poses[:-1]
    cost = np.linalg.norm(poses[A][:, None] - poses[Bn][None], axis=3).mean(axis=2) + \
        4.0 * np.linalg.norm(vel[A - 1][:, None] - vel[Bn - 1][None], axis=3).mean(axis=2)
    cost[(Bn[None] - 1) - A[:, None] + 1 < min_len] = np.inf
    if not np.isfinite(cost).any():
        return first, last
    i, k = np.unravel_index(np.argmin(cost), cost.shape)
    return int(A[i]), int(Bn[k] - 1)


def seam_pose(motion: Motion, first: int, last: int, R: np.ndarray, t: np.ndarray
              ) -> np.ndarray:
    """The loop's new first frame, bone-exact: joint positions (J, 3).

    The frame that followed ``last``, and frame ``first`` carried by the cycle ``x -> R x +
    t``, should be one pose: their half-way pose (local rotations slerped half-way,
    translations averaged), carried back."""
    F = motion.num_frames
    rot, tr = motion.rotations, motion.translations
    Y_rot, Y_tr = rot[min(last + 1, F - 1)].copy(), tr[min(last + 1, F - 1)].copy()
    if last + 1 >= F:       # the clip ends there: its last step once more
        Y_tr[0] = tr[last, 0] + (tr[last, 0] - tr[last - 1, 0])
    X_rot, X_tr = rot[first].copy(), tr[first].copy()
    X_rot[0], X_tr[0] = R @ X_rot[0], R @ X_tr[0] + t
    mid_rot = quat_to_matrix(quat_slerp(matrix_to_quat(X_rot), matrix_to_quat(Y_rot), 0.5))
    mid_tr = 0.5 * (X_tr + Y_tr)
    mid_rot[0], mid_tr[0] = R.T @ mid_rot[0], R.T @ (mid_tr[0] - t)
    return Motion(motion.skeleton, mid_rot[None], mid_tr[None], motion.frame_time
                  ).positions()[0]


def loop_motion(motion: Motion, first: int, last: int, up: str = "+Y",
                search: bool = False) -> Loop:
    """Frames ``first..last`` made into a seamless cycle (see the module's text).

    Parameters
    ----------
    motion : Motion
    first, last : int
        The loop's first and last frames (inclusive, 0-based).
    up : str
        The clip's up axis.
    search : bool
        Move the loop points to the best match nearby (:func:`find_loop_points`).

    Returns
    -------
    Loop

    Examples
    --------
    >>> from motionlap.toolkit.io import load_motion
    >>> from motionlap.toolkit.paths import BUNDLED_CLIP
    >>> walk = load_motion(BUNDLED_CLIP)
    >>> loop = loop_motion(walk, 10, 10 + int(1.5 / walk.frame_time))
    >>> loop.motion.num_frames == loop.last - loop.first + 1
    True
    """
    from .edits import apply_edits, parse_edits
    from .fitting import motion_from_positions
    from .report import edit_report

    F, dt = motion.num_frames, motion.frame_time
    if not (0 <= first < last < F):
        raise MotionlapError(f"loop: frames {first}:{last}: expected 0 <= A < B <= {F - 1}")
    u = up_vector(up)
    P = motion.positions()
    if search:
        first, last = find_loop_points(P, first, last, dt, u)
    n = last - first + 1
    if (n - 1) * dt < MIN_LOOP_SECONDS - 1e-9:
        raise MotionlapError(f"loop: frames {first}:{last} last for {(n - 1) * dt:.3f} s; a loop "
                             f"lasts at least {MIN_LOOP_SECONDS:g} s")
    after = P[last + 1] if last + 1 < F else 2 * P[last] - P[last - 1]
    R, t = seam_transform(P, first, after, u)
    D = after - (P[first] @ R.T + t)
    # the two frames at each end: the half-way pose and the clip's own steps beside it, so
    # that across the seam the steps (and their change) are the clip's
    start = seam_pose(motion, first, last, R, t)
    end = start @ R.T + t - (after - P[last])
    stretch = motion.slice(first, last + 1)
    names = motion.skeleton.names
    ends = ((0, start), (1, start + P[first + 1] - P[first]),
            (n - 1, end), (n - 2, end - (P[last] - P[last - 1])))
    constraints = [{"joint": names[j], "frame": f, "position": X[j].tolist()}
                   for f, X in ends for j in range(len(names))]
    spec = parse_edits({"temporal": LOOP_TEMPORAL, "contacts": "carry",
                        "constraints": constraints}, motion.skeleton, n)
    outcome = apply_edits(stretch, spec, up=up)
    written = motion_from_positions(stretch, outcome.positions, np.arange(n))
    report = edit_report(stretch, outcome, written, up)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    turn = float(np.degrees(np.arctan2(axis @ u, np.trace(R) - 1.0)))
    return Loop(written, first, last, R, t, turn, float(np.linalg.norm(D, axis=1).max()),
                report)
