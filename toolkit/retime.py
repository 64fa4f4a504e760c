"""Another speed: a clip played faster or slower at the same frame rate.

At speed ``S`` output frame ``i`` shows the input at time ``s_i = i S`` (in
input frames), for the ``floor((F - 1) / S) + 1`` frames that reach into
the clip (all of it when ``(F - 1) / S`` is whole; a duration asks for the
speed that makes it so). Where ``s_i`` is a whole number the output frame
*is* that input frame; between two input
frames every joint's local rotation is slerped and the translations
interpolated linearly, so bones keep their lengths and a planted foot (the
same place in both frames) stays planted, for ``1/S`` as long.
"""
from __future__ import annotations

import numpy as np

from .errors import MotionlapError
from .inputs import MAX_CLIP_SAMPLES
from .rotations import matrix_to_quat, quat_slerp, quat_to_matrix
from .skeleton import Motion


def retime_speed(num_frames: int, frame_time: float, speed: float | None = None,
                 duration: float | None = None) -> tuple[float, int]:
    """The speed and the number of frames of a retimed clip.

    Parameters
    ----------
    num_frames : int
    frame_time : float
        Seconds per frame (kept).
    speed : float, optional
        > 0; 2 plays twice as fast (half the frames).
    duration : float, optional
        Seconds from the first frame to the last, instead of ``speed``.

    Returns
    -------
    speed : float
    frames : int
        ``floor((F - 1) / S) + 1``, at least 2.

    Examples
    --------
    >>> retime_speed(121, 1 / 120, speed=2.0), retime_speed(121, 1 / 120, speed=0.5)
    ((2.0, 61), (0.5, 241))
    >>> retime_speed(121, 1 / 120, duration=3.0)
    (0.3333333333333333, 361)
    """
    if (speed is None) == (duration is None):
        raise MotionlapError("retime: give a speed or a duration (one of them)")
    if num_frames < 2:
        raise MotionlapError(f"retime: the clip has {num_frames} frame; expected at least 2")
    if speed is None:
        if not np.isfinite(duration) or duration <= 0:
            raise MotionlapError(f"retime: duration {duration:g} s: expected a number > 0")
        speed = (num_frames - 1) / max(round(duration / frame_time), 1)
    if not np.isfinite(speed) or speed <= 0:
        raise MotionlapError(f"retime: speed {speed:g}: expected a number > 0")
    frames = (num_frames - 1) / speed + 1
    if not frames < 2 ** 40:
        raise MotionlapError(f"retime: {frames:.3g} frames asked; at most "
                             f"{MAX_CLIP_SAMPLES:,} frames x joints")
    return float(speed), max(int(np.floor(frames + 1e-9)), 2)


def retime_motion(motion: Motion, speed: float | None = None,
                  duration: float | None = None) -> Motion:
    """The clip at another speed, same frame rate (see the module's text).

    Parameters
    ----------
    motion : Motion
    speed : float, optional
        > 0 (2: twice as fast).
    duration : float, optional
        Seconds from the first frame to the last, instead of ``speed``.

    Returns
    -------
    Motion

    Examples
    --------
    >>> from motionlap.toolkit.io import load_motion
    >>> from motionlap.toolkit.paths import BUNDLED_CLIP
    >>> walk = load_motion(BUNDLED_CLIP)
    >>> slow = retime_motion(walk, speed=0.5)
    >>> slow.num_frames == 2 * (walk.num_frames - 1) + 1
    True
    >>> bool(np.array_equal(slow.positions()[::2], walk.positions()))
    True
    """
    F, J = motion.num_frames, motion.skeleton.num_joints
    speed, n = retime_speed(F, motion.frame_time, speed, duration)
    if n * J > MAX_CLIP_SAMPLES:
        raise MotionlapError(f"retime: {n:,} frames x {J} joints is over the "
                             f"{MAX_CLIP_SAMPLES:,} samples a clip may have")
    s = np.minimum(np.arange(n) * speed, F - 1)
    k = np.minimum(np.floor(s + 1e-9).astype(np.int64), F - 1)
    t = np.clip(s - k, 0.0, 1.0)
    on_frame = t < 1e-9
    k1 = np.minimum(k + 1, F - 1)
    rot = motion.rotations[k].copy()
    trans = motion.translations[k].copy()
    between = ~on_frame
    if between.any():
        q0 = matrix_to_quat(motion.rotations[k[between]])
        q1 = matrix_to_quat(motion.rotations[k1[between]])
        tb = np.broadcast_to(t[between][:, None], q0.shape[:2])
        rot[between] = quat_to_matrix(quat_slerp(q0, q1, tb))
        w = t[between][:, None, None]
        trans[between] = (1 - w) * motion.translations[k[between]] + \
            w * motion.translations[k1[between]]
    # the nearest input frame's channels: a writer keeps its Euler branch (and its exact
    # numbers on the input's own frames)
    src = None if motion.source_channels is None else \
        motion.source_channels[np.minimum(np.rint(s).astype(np.int64), F - 1)]
    return Motion(motion.skeleton, rot, trans, motion.frame_time, src)
