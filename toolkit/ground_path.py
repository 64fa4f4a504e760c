"""A walk bent onto another path, through the 3D+t Laplacian (after Kim et al. 2009).

The clip's *ground track* is its root's path on the ground, smoothed over a
second so that the sway of the steps is not the path (:func:`ground_track`);
its heading is the track's direction. A new path (``{"points": [[x, y,
z], ...]}`` in clip units, heights ignored, :func:`read_path`) is walked
from the clip's first frame to its last by arc length: frame ``k`` goes to
the point of the new path at the fraction of its length that frame ``k``
had walked of the old one, turned by how much the new path's heading there
differs from the old one's (:func:`path_transforms`). Carried so, rigidly
frame by frame, the poses are kept but planted feet would slide; the edit
asks only the pelvis (the hips and the upper legs, or the root and its
children) to be carried, keys the turn of every frame's differential
coordinates with it (the paper's rotation control, sec. 4.2), and holds
every stance to itself where the edit carries it (``"contacts": "carry"``):
the feet stay planted, their places move with the path, bone lengths are
exact (:func:`follow_path`).
"""
from __future__ import annotations

import numpy as np

from .errors import MotionlapError
from .inputs import path_points
from .rotations import axis_angle_to_matrix
from .skeleton import Motion, up_vector

#: The ground track is the root's path smoothed over this many seconds (Gaussian sigma).
TRACK_SMOOTHING_SECONDS = 0.5


def read_path(path) -> np.ndarray:
    """PATH.json: ``{"points": [[x, y, z], ...]}``, at least two points: (n, 3) float.

    Errors name the file and line (one line, exit 2 on the command line).
    """
    from .jsonio import read_json_document

    doc = read_json_document(path, "a PATH.json")
    where = getattr(doc, "line", None)

    def fail(msg, line=where):
        raise MotionlapError(f"PATH.json: {msg}", path, line)

    if not isinstance(doc, dict) or "points" not in doc:
        fail('expected an object with "points": [[x, y, z], ...]')
    unknown = set(doc) - {"points"}
    if unknown:
        fail(f"unknown key {sorted(unknown)[0]!r} (expected \"points\")")
    return path_points(doc["points"], fail)


def _flat(X: np.ndarray, up: np.ndarray) -> np.ndarray:
    return X - np.multiply.outer(X @ up, up)


def ground_track(root: np.ndarray, frame_time: float, up: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The root's path on the ground, smoothed, and its heading.

    Parameters
    ----------
    root : (F, 3) float
    frame_time : float
    up : (3,) float

    Returns
    -------
    track : (F, 3) float
        On the ground plane through the origin.
    heading : (F, 3) float
        Unit tangents (where the root stands still, the nearest moving frame's).
    """
    track = smoothed_track(root, frame_time, up)
    return track, _headings(track)


def smoothed_track(root: np.ndarray, frame_time: float, up: np.ndarray) -> np.ndarray:
    """The root's path on the ground, smoothed over :data:`TRACK_SMOOTHING_SECONDS` (what
    :func:`ground_track` gives, without the headings a root standing still has not):
    (F, 3) float on the ground plane through the origin."""
    return _smoothed(_flat(root, up), TRACK_SMOOTHING_SECONDS / frame_time)


def _smoothed(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing along the first axis, padded by point reflection at each end (a
    steady trend, a walk's track or a turn's angle, does not lag at its ends)."""
    from scipy.ndimage import gaussian_filter1d

    if len(x) < 2:
        return x.copy()
    pad = min(int(3 * sigma) + 1, len(x) - 1)
    padded = np.concatenate([2 * x[0] - x[pad:0:-1], x, 2 * x[-1] - x[-2:-pad - 2:-1]])
    return gaussian_filter1d(padded, sigma, axis=0, mode="nearest")[pad:pad + len(x)]


def _headings(track: np.ndarray) -> np.ndarray:
    d = np.gradient(track, axis=0) if len(track) > 1 else np.zeros_like(track)
    speed = np.linalg.norm(d, axis=1)
    # standing still, the track wanders: its heading is that of the nearest walking frame
    moving = speed > 0.1 * max(np.percentile(speed, 75) if len(speed) else 0.0, 1e-300)
    if not moving.any():
        raise MotionlapError("path: the clip's root does not travel: there is no path to bend")
    idx = np.flatnonzero(moving)
    nearest = idx[np.clip(np.searchsorted(idx, np.arange(len(d))), 0, len(idx) - 1)]
    return d[nearest] / speed[nearest][:, None]


def _signed_angles(a: np.ndarray, b: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Angles (radians) turning unit vectors a onto b about up, per row."""
    return np.arctan2(np.cross(a, b) @ up, np.sum(a * b, axis=1))


def path_transforms(motion: Motion, points: np.ndarray, up: str = "+Y"
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each frame's rigid motion about the vertical onto the new path.

    Returns
    -------
    R : (F, 3, 3) float
        Turns about the up axis.
    t : (F, 3) float
        Translations: frame ``k`` is carried by ``x -> R[k] x + t[k]``.
    target : (F, 3) float
        Where each frame's ground-track point goes (on the new path).
    """
    u = up_vector(up)
    P = motion.positions()
    track, heading = ground_track(P[:, 0], motion.frame_time, u)
    walked = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(track, axis=0), axis=1))])
    if walked[-1] <= 1e-9 * max(motion.skeleton.height(up), 1e-12):
        raise MotionlapError("path: the clip's root does not travel: there is no path to bend")
    pts = _flat(points, u)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    pts = pts[keep]
    if len(pts) < 2:
        raise MotionlapError("path: expected at least two distinct points on the ground")
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    s = walked / walked[-1] * along[-1]
    target = np.stack([np.interp(s, along, pts[:, i]) for i in range(3)], axis=1)
    new_heading = _headings(target)
    # a path that turns back within a frame has no heading the body can take
    step_turn = np.abs(_signed_angles(new_heading[:-1], new_heading[1:], u))
    if len(step_turn) and step_turn.max() > np.pi / 2:
        k = int(np.argmax(step_turn))
        raise MotionlapError(f"path: it turns back on itself between frames {k} and {k + 1} "
                             f"({np.degrees(step_turn[k]):.0f} degrees in one frame)")
    angle = _smoothed(np.unwrap(_signed_angles(heading, new_heading, u)),
                      TRACK_SMOOTHING_SECONDS / motion.frame_time)   # no snap at a corner
    R = axis_angle_to_matrix(u, np.degrees(angle))
    t = target - np.einsum("fab,fb->fa", R, track)
    return R, t, target


def pelvis_joints(skeleton) -> list[int]:
    """The joints the path carries: the hips and upper legs (and spine) of the human-bone map,
    else the root and its children."""
    from .humanoid import skeleton_map

    bones = skeleton_map(skeleton).bones
    joints = [bones[b] for b in ("hips", "leftUpperLeg", "rightUpperLeg", "spine") if b in bones]
    if len(joints) < 3:
        joints = [0] + [int(c) for c in skeleton.children(0)]
    return sorted(set(joints))


def follow_path(motion: Motion, points: np.ndarray, up: str = "+Y"):
    """The clip walked along ``points`` (see the module's text).

    Parameters
    ----------
    motion : Motion
    points : (n, 3) float
        The new path, in clip units (heights ignored).
    up : str

    Returns
    -------
    written : Motion
    report : dict
        The edit's REPORT.json.

    Examples
    --------
    >>> from motionlap.toolkit.io import load_motion
    >>> from motionlap.toolkit.paths import BUNDLED_CLIP
    >>> walk = load_motion(BUNDLED_CLIP)
    >>> root = walk.positions()[:, 0]
    >>> ahead = root[-1] - root[0]
    >>> side = np.cross([0.0, 1.0, 0.0], ahead)
    >>> bent, report = follow_path(walk, np.array([root[0], root[0] + ahead / 2 + side / 4,
    ...                                             root[0] + ahead]))
    >>> bent.num_frames == walk.num_frames and report["rde"] < 1e-4
    True
    """
    from .edits import apply_edits, parse_edits
    from .fitting import motion_from_positions
    from .report import edit_report
    from .seams import SEAM_TEMPORAL

    R, t, _ = path_transforms(motion, points, up)
    P = motion.positions()
    carried = np.einsum("fab,fjb->fja", R, P) + t[:, None]
    names = motion.skeleton.names
    joints = pelvis_joints(motion.skeleton)
    constraints = [{"joint": names[j], "frame": f, "position": carried[f, j].tolist()}
                   for f in range(motion.num_frames) for j in joints]
    spec = parse_edits({"temporal": SEAM_TEMPORAL, "contacts": "carry",
                        "constraints": constraints}, motion.skeleton, motion.num_frames)
    outcome = apply_edits(motion, spec, up=up)
    written = motion_from_positions(motion, outcome.positions, np.arange(motion.num_frames))
    return written, edit_report(motion, outcome, written, up)
