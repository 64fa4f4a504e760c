"""A seamless cycle: frames A..B of a clip made to loop, through the 3D+t Laplacian.

Played as a loop, frame B is followed by frame A moved by the cycle's
travel ``G`` (a turn about the vertical and a translation: a walk loop walks
on). ``G`` is the rigid motion about the vertical that best carries frame A
onto the frame that followed B in the clip (:func:`seam_transform`); what
it leaves, ``D = P[B+1] - G P[A]`` per joint, is the jump at the seam. The
loop is one edit of the stretch (:func:`loop_motion`,
:func:`motionlap.toolkit.seams.seam_edit`): frame A becomes the half-way
pose between it and the frame after B (carried back by ``G``), frame B
that pose carried by ``G`` less the clip's step from B to B + 1, and the
frames beside them keep the clip's own steps, so that across the seam the
steps and their change are the clip's; the Laplacian spreads the change
over the cycle with the poses, the bone lengths and the planted feet kept.

A stretch is rarely a whole number of cycles: cut at A and B, a walk ends
in another phase of its gait than it starts (the other foot forward), and no
edit can join the two without a foot sliding. So the loop is *time-warped*
to its cycle: the frame ``B*`` near B whose next frame best matches A (the
end of the cycle that started at A, :func:`cycle_end`) is found, and frames
A..B* are played over the B - A + 1 frames asked for (slerped, like
:mod:`~motionlap.toolkit.retime`), a few percent faster or slower, before
the seam is made seamless. With ``search`` both loop points are moved
instead (within half a second) to the pair whose poses, turned to the same
heading, differ least (:func:`find_loop_points`), and nothing is retimed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import MotionlapError
from .retime import retime_motion
from .seams import (body_frame_poses, carried, halfway_pose, pose_positions, seam_edit,
                    turn_degrees, yaw_fit)
from .skeleton import Motion, up_vector

#: A loop lasts at least this long (seconds).
MIN_LOOP_SECONDS = 1.0
#: ``search`` looks this far (seconds) around each loop point.
SEARCH_SECONDS = 0.5
#: The speeds a plain loop's time warp may play its cycle at: down to half speed (one
#: stride of a walk over a two-second stretch), up to 1.3 (accelerations at most
#: 1.3^2 = 1.7 times the clip's).
WARP_SPEEDS = (0.5, 1.3)
#: A cycle's end is good when its seam costs at most this times the best one's: a whole
#: number of strides of a walk (its other ends cost 3-10 times as much).
GOOD_CYCLE = 2.0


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
    played_last : int
        The clip's last frame the cycle plays: ``last``, or with a time warp the end of the
        cycle that starts at ``first`` (:func:`cycle_end`).
    speed : float
        The time warp: frames ``first..played_last`` played over the loop's
        ``last - first + 1`` frames (1: not warped).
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
    played_last: int
    speed: float
    report: dict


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
    return yaw_fit(P[first], after_last, up)


def seam_costs(P: np.ndarray, A: np.ndarray, B_next: np.ndarray, up: np.ndarray,
               reference: np.ndarray) -> np.ndarray:
    """How badly frame ``a`` joins the frame ``b + 1`` for every candidate pair: (len(A),
    len(B_next)); their poses (root-relative, turned to one heading) and their velocities
    differ (units)."""
    pa, pb = (body_frame_poses(P[np.concatenate([X - 1, X])], up, reference)
              for X in (A, B_next))
    va, vb = pa[len(A):] - pa[:len(A)], pb[len(B_next):] - pb[:len(B_next)]
    return np.linalg.norm(pa[len(A):][:, None] - pb[len(B_next):][None], axis=3).mean(axis=2) + \
        4.0 * np.linalg.norm(va[:, None] - vb[None], axis=3).mean(axis=2)


def find_loop_points(P: np.ndarray, first: int, last: int, frame_time: float,
                     up: np.ndarray) -> tuple[int, int]:
    """Loop points within :data:`SEARCH_SECONDS` of ``first`` and ``last``: the pair whose
    poses (and their velocities) differ least between frame ``a`` and the frame after ``b``
    (:func:`seam_costs`)."""
    F = len(P)
    w = max(int(round(SEARCH_SECONDS / frame_time)), 1)
    min_len = int(np.ceil(MIN_LOOP_SECONDS / frame_time))
    A = np.arange(max(first - w, 1), min(first + w, F - 2) + 1)
    Bn = np.arange(max(last - w, 0) + 1, min(last + w, F - 2) + 1)   # the frame after b
    cost = seam_costs(P, A, Bn, up, P[first] - P[first, :1])
    cost[(Bn[None] - 1) - A[:, None] + 1 < min_len] = np.inf
    if not np.isfinite(cost).any():
        return first, last
    i, k = np.unravel_index(np.argmin(cost), cost.shape)
    return int(A[i]), int(Bn[k] - 1)


def cycle_end(P: np.ndarray, first: int, last: int, up: np.ndarray) -> int:
    """The end of the cycle that starts at ``first``, near ``last``: the frame ``b`` (``b +
    1`` in the clip; the stretch ``first..b`` played over ``first..last`` at a speed in
    :data:`WARP_SPEEDS`) whose next frame continues ``first`` well (:func:`seam_costs`:
    a local minimum within :data:`GOOD_CYCLE` of the best), of the stride played nearest
    its own speed; ``last`` itself when the clip offers no other."""
    n = last - first + 1
    lo, hi = int(np.ceil(n * WARP_SPEEDS[0])), int(np.floor(n * WARP_SPEEDS[1]))
    Bn = first + np.arange(lo, hi + 1)          # the frame after b: first + its length
    Bn = Bn[(Bn >= 1) & (Bn <= len(P) - 1)]
    if first < 1 or len(Bn) < 3:
        return last
    cost = seam_costs(P, np.array([first]), Bn, up, P[first] - P[first, :1])[0]
    # minima inside the range only: at its ends the cost may still be falling
    minima = 1 + np.flatnonzero((cost[1:-1] <= cost[:-2]) & (cost[1:-1] <= cost[2:]))
    if len(minima) == 0:
        return last
    good = minima[cost[minima] <= GOOD_CYCLE * cost[minima].min() + 1e-12]
    # the good end played nearest the clip's speed, and the best end of its stride (the
    # cost has several shallow minima about each whole number of strides)
    nearest = Bn[good[np.argmin(np.abs(np.log((Bn[good] - first) / n)))]]
    near = good[np.abs(Bn[good] - nearest) <= 0.1 * n]
    return int(Bn[near[np.argmin(cost[near])]] - 1)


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
        Move the loop points to the best match nearby (:func:`find_loop_points`) instead
        of time-warping the stretch to its cycle (:func:`cycle_end`).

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
    end = last if search else cycle_end(P, first, last, u)
    if end == last:
        return _seam_loop(motion, P, first, last, u, up)
    # frames first..end + 1 played over the loop's n frames and the one after them
    speed = (end + 1 - first) / n
    warped = retime_motion(motion.slice(first, end + 2), speed=speed)
    loop = _seam_loop(warped, warped.positions(), 0, n - 1, u, up)
    loop.first, loop.last, loop.played_last, loop.speed = first, last, end, speed
    return loop


def _seam_loop(motion: Motion, P: np.ndarray, first: int, last: int, u: np.ndarray,
               up: str) -> Loop:
    """Frames ``first..last`` of ``motion`` (positions ``P``) made seamless as they are."""
    F, n = motion.num_frames, last - first + 1
    after = P[last + 1] if last + 1 < F else 2 * P[last] - P[last - 1]
    R, t = seam_transform(P, first, after, u)
    D = after - (P[first] @ R.T + t)
    # the two frames at each end: the half-way pose of the frame after the last and the
    # first carried by the cycle, and the clip's own steps beside it, so that across the
    # seam the steps (and their change) are the clip's
    k = min(last + 1, F - 1)
    nxt = (motion.rotations[k], motion.translations[k].copy())
    if last + 1 >= F:       # the clip ends there: its last step once more
        nxt[1][0] = 2 * motion.translations[last, 0] - motion.translations[last - 1, 0]
    mid = halfway_pose(carried(motion, first, R, t), nxt)
    start = (pose_positions(motion, mid) - t) @ R
    end = start @ R.T + t - (after - P[last])
    targets = [(0, start), (1, start + P[first + 1] - P[first]),
               (n - 1, end), (n - 2, end - (P[last] - P[last - 1]))]
    written, report = seam_edit(motion.slice(first, last + 1), targets, up)
    return Loop(written, first, last, R, t, turn_degrees(R, u),
                float(np.linalg.norm(D, axis=1).max()), last, 1.0, report)
