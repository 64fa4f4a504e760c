"""Takes joined: each clip continues the one before it, through the 3D+t Laplacian.

Clip B is carried (turned about the vertical, moved) so that its first frame
continues the last frame of A where it stands and the way it faces
(:func:`continuation`: the rigid motion about the vertical that best carries
B's first pose onto A's last pose moved by A's last step). The seam is then
one edit of the frames within ``blend`` seconds of it
(:func:`motionlap.toolkit.seams.seam_edit`): the two frames at the seam
become the half-way pose of A's last and B's first frame, half a step
apart, the frames beside them keep each clip's own steps, and the Laplacian
spreads the change over the blend with the poses, the bone lengths and the
planted feet kept. Frames farther from the seam are A's own, or B's own
poses where B was carried.

Two takes rarely meet in step: A may end with the left foot forward where B
starts with the right, which no edit joins with the feet planted. So the
seam is first moved to the best *transition* within twice ``blend`` of each end
(:func:`transition_frames`, as motion graphs do): the last frame ``i`` of A
and the first frame ``j`` of B where B's pose best continues A's (poses
turned to one heading, and their velocities); A's frames after ``i`` and
B's before ``j`` are left out. Parts of one take that meet, and clips that
already continue each other, keep every frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import MotionlapError
from .seams import (body_frame_poses, halfway_pose, pose_positions, seam_edit, turn_degrees,
                    yaw_fit)
from .skeleton import Motion, Skeleton, up_vector

#: Seconds on each side of a seam that the stitch may change (``--blend``).
DEFAULT_BLEND_SECONDS = 0.5
#: Two skeletons are one if no rest offset differs by more than this fraction of the height.
SAME_SKELETON_FRACTION = 1e-3
#: The seam stays where the clips meet when they continue each other to within this many
#: of A's typical frame-to-frame steps (:func:`transition_frames`): parts of one take cut
#: in two cost a fraction of a step there, parts a few frames apart a step a frame.
CONTINUES_WITHIN_STEPS = 2.0


@dataclass
class Seam:
    """Where one clip was joined to the clips before it (for the report)."""

    frame: int                  # the first frame of the clip joined, in the stitched clip
    turn_degrees: float         # how far that clip was turned about the vertical
    moved: np.ndarray           # (3,) how far its first frame's root was moved
    jump: float                 # the largest joint jump at the seam before the edit (units)
    report: dict                # the seam's edit (REPORT.json)
    # frames left out for a better transition: from the end of what came before, from the
    # start of this clip (:func:`transition_frames`)
    dropped: tuple[int, int] = (0, 0)


@dataclass
class Stitched:
    """What :func:`stitch_motions` made: the clip and its seams."""

    motion: Motion
    seams: list[Seam] = field(default_factory=list)


def check_same_skeleton(a: Skeleton, b: Skeleton, names: tuple[str, str] = ("A", "B")) -> None:
    """Raise :class:`MotionlapError` unless ``a`` and ``b`` are one skeleton (joint names,
    hierarchy and rest offsets within :data:`SAME_SKELETON_FRACTION` of the height)."""
    hint = f"; retarget {names[1]} onto {names[0]}'s skeleton first (motionlap retarget)"
    if a.names != b.names or not np.array_equal(a.parents, b.parents):
        first = next((i for i, (x, y) in enumerate(zip(a.names, b.names)) if x != y),
                     min(len(a.names), len(b.names)))
        where = f"joint {first}: {a.names[first] if first < len(a.names) else '-'} vs " \
                f"{b.names[first] if first < len(b.names) else '-'}"
        raise MotionlapError(f"stitch: {names[0]} and {names[1]} have different skeletons "
                             f"({a.num_joints} and {b.num_joints} joints; {where}){hint}")
    gap = np.linalg.norm(a.offsets - b.offsets, axis=1)
    if gap.max(initial=0.0) > SAME_SKELETON_FRACTION * max(a.height(), 1e-12):
        j = int(np.argmax(gap))
        raise MotionlapError(f"stitch: {names[0]} and {names[1]} have different bone lengths "
                             f"(joint {a.names[j]} off by {gap[j]:.4g} units){hint}")


def continuation(A: np.ndarray, B: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The turn about ``up`` and translation ``x -> R x + t`` that carry clip B (positions
    (Fb, J, 3)) to continue clip A (positions (Fa, J, 3)) where it stands and faces."""
    step = A[-1] - A[-2] if len(A) > 1 else np.zeros_like(A[-1])
    return yaw_fit(B[0], A[-1] + step, up)


def transition_frames(A: np.ndarray, B: np.ndarray, window: int, up: np.ndarray
                      ) -> tuple[int, int]:
    """Where clip B best continues clip A: ``(i, j)``, A's last frame kept and B's first one.

    ``i`` lies within ``window`` frames of A's end and ``j`` of B's start (each clip keeps
    two frames or more); the cost of a pair is how far B's pose at ``j`` is from A's at
    ``i`` moved on by A's last step, and how their steps differ (joints relative to the
    root, turned to one heading; mean over joints, steps weighed 4x). The clips' own ends
    are kept when they cost at most :data:`CONTINUES_WITHIN_STEPS` of A's median step.

    Parameters
    ----------
    A, B : (Fa, J, 3), (Fb, J, 3) float
        Positions.
    window : int
    up : (3,) float

    Returns
    -------
    (int, int)
    """
    Fa, Fb = len(A), len(B)
    if Fa < 3 or Fb < 3:
        return Fa - 1, 0
    Ia = np.arange(max(Fa - 1 - window, 1), Fa)
    Jb = np.arange(0, min(window, Fb - 2) + 1)
    ref = A[-1] - A[-1, :1]
    pa = body_frame_poses(A[np.concatenate([Ia - 1, Ia])], up, ref)
    pb = body_frame_poses(B[np.concatenate([Jb, Jb + 1])], up, ref)
    va, vb = pa[len(Ia):] - pa[:len(Ia)], pb[len(Jb):] - pb[:len(Jb)]
    ahead = pa[len(Ia):] + va
    cost = np.linalg.norm(ahead[:, None] - pb[:len(Jb)][None], axis=3).mean(axis=2) + \
        4.0 * np.linalg.norm(va[:, None] - vb[None], axis=3).mean(axis=2)
    step = float(np.median(np.linalg.norm(va, axis=2).mean(axis=1)))
    k, m = np.unravel_index(np.argmin(cost), cost.shape)
    if cost[-1, 0] <= max(CONTINUES_WITHIN_STEPS * step, cost[k, m]):
        return Fa - 1, 0
    return int(Ia[k]), int(Jb[m])


def carry_motion(motion: Motion, R: np.ndarray, t: np.ndarray) -> Motion:
    """The whole clip carried by ``x -> R x + t`` (poses unchanged)."""
    rot, tr = motion.rotations.copy(), motion.translations.copy()
    rot[:, 0] = np.einsum("ab,fbc->fac", R, rot[:, 0])
    tr[:, 0] = tr[:, 0] @ R.T + t
    return Motion(motion.skeleton, rot, tr, motion.frame_time)


def stitch_motions(motions: list[Motion], blend: float = DEFAULT_BLEND_SECONDS,
                   up: str = "+Y", names: list[str] | None = None,
                   transitions: bool = True) -> Stitched:
    """Clips joined one after the other (see the module's text).

    Parameters
    ----------
    motions : list of Motion
        Two or more clips of one skeleton at one frame rate.
    blend : float
        Seconds on each side of a seam that may change (> 0).
    up : str
    names : list of str, optional
        The clips' names, for errors.
    transitions : bool
        Move each seam to the best transition within twice ``blend`` of each end
        (:func:`transition_frames`); False keeps every frame.

    Returns
    -------
    Stitched

    Examples
    --------
    >>> from motionlap.toolkit.io import load_motion
    >>> from motionlap.toolkit.paths import BUNDLED_CLIP
    >>> walk = load_motion(BUNDLED_CLIP)
    >>> both = stitch_motions([walk.slice(0, 150), walk.slice(200, 360)])
    >>> seam = both.seams[0]        # 50 frames apart: joined at a better transition
    >>> seam.frame == 150 - seam.dropped[0]
    True
    >>> both.motion.num_frames == seam.frame + 160 - seam.dropped[1]
    True
    """
    if len(motions) < 2:
        raise MotionlapError("stitch: give two clips or more")
    names = names or [f"clip {i + 1}" for i in range(len(motions))]
    if not (np.isfinite(blend) and blend > 0):
        raise MotionlapError(f"stitch: --blend {blend:g}: expected seconds > 0")
    u = up_vector(up)
    out = motions[0]
    seams = []
    for i, nxt in enumerate(motions[1:], start=1):
        check_same_skeleton(motions[0].skeleton, nxt.skeleton, (names[0], names[i]))
        if abs(nxt.frame_time - out.frame_time) > 1e-9 * out.frame_time:
            raise MotionlapError(f"stitch: {names[i]} has {1 / nxt.frame_time:.4g} frames/s and "
                                 f"{names[0]} {1 / out.frame_time:.4g}: one frame rate expected")
        if out.num_frames < 2 or nxt.num_frames < 2:
            raise MotionlapError(f"stitch: {names[i - 1] if out.num_frames < 2 else names[i]} "
                                 f"has fewer than 2 frames")
        PA = out.positions()
        w = max(int(round(blend / out.frame_time)), 2)
        dropped = (0, 0)
        if transitions:
            i, j = transition_frames(PA, nxt.positions(), 2 * w, u)
            dropped = (out.num_frames - 1 - i, j)
            out, nxt, PA = out.slice(0, i + 1), nxt.slice(j, nxt.num_frames), PA[:i + 1]
        R, t = continuation(PA, nxt.positions(), u)
        moved = carry_motion(nxt, R, t)
        PB = moved.positions()
        n = out.num_frames
        joined = Motion(out.skeleton, np.concatenate([out.rotations, moved.rotations]),
                        np.concatenate([out.translations, moved.translations]), out.frame_time)
        step_a, step_b = PA[-1] - PA[-2], PB[1] - PB[0]
        last_pose = (out.rotations[-1], out.translations[-1])
        first_pose = (moved.rotations[0], moved.translations[0])
        mid = pose_positions(joined, halfway_pose(last_pose, first_pose))
        half = 0.25 * (step_a + step_b)
        last_a, first_b = mid - half, mid + half
        # the seam's two frames half a step either side of the half-way pose, and the frames
        # beside them each clip's own step away
        targets = [(n - 2, last_a - step_a), (n - 1, last_a), (n, first_b),
                   (n + 1, first_b + step_b)]
        chunk = (max(n - w, 0), min(n + w - 1, joined.num_frames - 1))
        written, report = seam_edit(joined, targets, up, chunk)
        jump = float(np.linalg.norm(PB[0] - (PA[-1] + step_a), axis=1).max())
        seams.append(Seam(n, turn_degrees(R, u), PB[0, 0] - nxt.positions()[0, 0], jump,
                          report, dropped))
        out = written
    return Stitched(out, seams)
