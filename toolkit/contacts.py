"""Foot contacts: which joints are feet, when they are planted, how far they slide.

One module for every command that needs contacts (edits, the viewer, the
demo, retargeting, the metrics, the evaluation): detection per foot joint by
height and speed thresholds in leg lengths, the ground under the feet and the
clip's floor, runs of consecutive contact frames and the stances they make,
and the horizontal travel of each foot joint over its contacts (foot skate).

An up direction is an axis name (``"+Y"``) or a unit vector.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .bones import FOOT_PATTERNS
from .errors import MotionlapError
from .skeleton import Skeleton, up_vector


def foot_joints(skeleton: Skeleton) -> dict[str, np.ndarray]:
    """The joints of each foot (ankle, toe and the toe's End Site), found by name.

    An ankle found without a toe takes its children named ``toe`` (one per
    toe on rigs that name them so).

    CMU's names first (:data:`motionlap.toolkit.bones.FOOT_PATTERNS`); a skeleton named otherwise
    (Mixamo, KayKit's ``foot.l``, a glTF rig...) through its human bones
    (:func:`motionlap.toolkit.humanoid.humanoid_map`: the foot, the toes, and the toes'
    End Site or leaf child).

    Returns
    -------
    dict side -> (k,) int
        ``{"left": [...], "right": [...]}``; a side whose names are not
        recognised is left out.
    """
    out = {}
    names = [n.lower() for n in skeleton.names]
    for side, patterns in FOOT_PATTERNS.items():
        found = [j for j, n in enumerate(names)
                 if any(re.match(p, n) for p in patterns) and not skeleton.end_site[j]]
        if found and not any("toe" in names[j] for j in found):
            # an ankle whose toes are named per toe (Daz's toe1-1.r ... toe5-1.r): the
            # first joint of each toe, the ball of the foot
            found += [j for j in range(skeleton.num_joints) if skeleton.parents[j] in found
                      and "toe" in names[j] and not skeleton.end_site[j]]
        ends = [j for j in range(skeleton.num_joints)
                if skeleton.end_site[j] and skeleton.parents[j] in found]
        if found:
            out[side] = np.array(sorted(found + ends), dtype=np.int64)
    return out or _human_feet(skeleton)


def _human_feet(skeleton: Skeleton) -> dict[str, np.ndarray]:
    from .humanoid import skeleton_map

    try:
        bones = skeleton_map(skeleton).bones
    except MotionlapError:
        return {}
    kids = skeleton.child_lists()
    out = {}
    for side in ("left", "right"):
        joints = [bones[b] for b in (side + "Foot", side + "Toes") if b in bones]
        if not joints:
            continue
        last = joints[-1]
        joints += [k for k in kids[last] if not kids[k]]     # the toe's tip (a leaf)
        out[side] = np.array(sorted(joints), dtype=np.int64)
    return out


def _up(up: str | np.ndarray) -> np.ndarray:
    return up_vector(up) if isinstance(up, str) else np.asarray(up, dtype=np.float64)


def leg_length(skeleton: Skeleton) -> float:
    """Thigh + shin: the two bones of non-zero length above an ankle, from the rest offsets.

    The ankle is the first joint of a foot (:func:`foot_joints`), the left
    one when both are found; a skeleton without recognised feet gets half
    its height. Contact thresholds and retargeting ratios are read in leg
    lengths, so they hold for a child and an adult, in any unit.
    """
    feet = foot_joints(skeleton)
    if not feet:
        return 0.5 * skeleton.height()
    j = int(feet.get("left", next(iter(feet.values())))[0])
    tol = skeleton.zero_tolerance()
    bones, total = 0, 0.0
    while j > 0 and bones < 2:
        n = float(np.linalg.norm(skeleton.offsets[j]))
        if n > tol:
            total += n
            bones += 1
        j = int(skeleton.parents[j])
    return total if total > 0 else 0.5 * skeleton.height()


def lowest_height(positions: np.ndarray, joints: np.ndarray, up: str | np.ndarray = "+Y"
                  ) -> np.ndarray:
    """Height of the lowest of ``joints`` along ``up`` in every frame: (F,) float."""
    return (positions[:, joints] @ _up(up)).min(axis=1)


def ground_height(positions: np.ndarray, joints: np.ndarray, up: str | np.ndarray = "+Y"
                  ) -> float:
    """The ground under the feet: the 2nd percentile over the frames of the joints' lowest point.

    Robust to a few frames of marker noise; it is where the feet stand, the
    reference of retargeting's floor. The inequality an edit keeps is
    :func:`floor_height`, which the original never goes below.

    Parameters
    ----------
    positions : (F, J, 3) float
        At least one frame.
    joints : (k,) int
        One foot, or both (:func:`foot_joints`).
    up : str or (3,) float
    """
    return float(np.percentile(lowest_height(positions, joints, up), 2))


def feet_ground(positions: np.ndarray, skeleton: Skeleton, up: str | np.ndarray = "+Y"
                ) -> float:
    """:func:`ground_height` of both feet (of every joint when no foot is recognised)."""
    feet = foot_joints(skeleton)
    joints = np.concatenate(list(feet.values())) if feet else np.arange(skeleton.num_joints)
    return ground_height(positions, joints, up)


def floor_height(positions: np.ndarray, up: str | np.ndarray = "+Y") -> float:
    """The clip's floor: the lowest height any joint reaches in any frame.

    The default ``ground`` of an edit: no joint of the edited clip goes
    below where the original went (a planted toe that dips into the floor in
    the capture is not pulled out of it, which would lift its contact).
    """
    return float((positions @ _up(up)).min(initial=np.inf)) if positions.size else 0.0


@dataclass(frozen=True)
class ContactSettings:
    """When a foot joint is planted: low, slow, long enough. Lengths are in leg lengths.

    Attributes
    ----------
    height : float
        At most this many leg lengths above the joint's planted height (its
        5th percentile of height over the clip).
    speed : float
        Moving slower than this many leg lengths per second.
    min_duration : float
        Seconds; shorter runs are dropped (at least two frames).
    """

    height: float = 0.12
    speed: float = 0.6
    min_duration: float = 0.05

    def to_json(self) -> dict:
        return {"height_legs": self.height, "speed_legs_per_s": self.speed,
                "min_duration_s": self.min_duration}


@dataclass
class Contacts:
    """The contacts of one clip, per foot joint (ankle, toe and toe tip separately).

    Attributes
    ----------
    joints : (k,) int
        The foot joints (:func:`foot_joints`), left then right.
    sides : list of str
        ``"left"`` or ``"right"`` per joint.
    mask : (F, k) bool
        Frame ``f`` of joint ``joints[i]`` is planted.
    planted_height : (k,) float
        Each joint's height when planted (the reference of the height test).
    leg : float
        Leg length (:func:`leg_length`), the unit of the thresholds.
    ground : float
        :func:`ground_height` of the feet.
    settings : ContactSettings
    """

    joints: np.ndarray
    sides: list[str]
    mask: np.ndarray
    planted_height: np.ndarray
    leg: float
    ground: float
    settings: ContactSettings

    def runs(self) -> list[tuple[int, int, int]]:
        """Every contact run: ``(column i, first frame, last frame)``, by joint then time."""
        key = self.mask.tobytes()
        cached = self.__dict__.get("_runs")
        if cached is None or cached[0] != key:    # found once per mask (edits ask often)
            out = []
            for i in range(len(self.joints)):
                out += [(i, int(r[0]), int(r[-1])) for r in contact_runs(self.mask[:, i])]
            self.__dict__["_runs"] = cached = (key, out)
        return list(cached[1])

    def of_joint(self, joint: int) -> np.ndarray:
        """(F,) bool contact frames of a skeleton joint (all False if not a foot joint)."""
        hit = np.flatnonzero(self.joints == joint)
        return self.mask[:, hit[0]] if len(hit) else np.zeros(len(self.mask), dtype=bool)

    def of_side(self, side: str) -> np.ndarray:
        """Columns of ``mask`` belonging to one foot: (m,) int."""
        return np.array([i for i, s in enumerate(self.sides) if s == side], dtype=np.int64)

    def frames(self, first: int, last: int) -> "Contacts":
        """These contacts over frames ``first..last`` (inclusive) only."""
        return Contacts(self.joints, self.sides, self.mask[first:last + 1], self.planted_height,
                        self.leg, self.ground, self.settings)

    def foot(self, side: str) -> np.ndarray:
        """(F,) bool: frames where any joint of that foot is planted."""
        cols = self.of_side(side)
        return self.mask[:, cols].any(axis=1) if len(cols) else np.zeros(len(self.mask), bool)

    def report(self, skeleton: Skeleton) -> dict:
        """How contacts were found and how many, for REPORT.json."""
        return {"settings": self.settings.to_json(), "leg_length": self.leg,
                "ground": self.ground,
                "joints": {skeleton.names[j]: {"frames": int(self.mask[:, i].sum()),
                                               "runs": len(contact_runs(self.mask[:, i]))}
                           for i, j in enumerate(self.joints)}}


def _speeds(p: np.ndarray, frame_time: float) -> np.ndarray:
    """Per frame, the slower of the speeds into and out of it: (F, k) float."""
    v = np.zeros(p.shape[:2])
    if len(p) > 1:
        d = np.linalg.norm(np.diff(p, axis=0), axis=2) / frame_time
        v[0], v[-1] = d[0], d[-1]
        v[1:-1] = np.minimum(d[:-1], d[1:])  # a contact frame is slow on one side at least
    return v


def _drop_short(mask: np.ndarray, min_frames: int) -> np.ndarray:
    out = mask.copy()
    for i in range(mask.shape[1]):
        for r in contact_runs(mask[:, i]):
            if len(r) < min_frames:
                out[r, i] = False
    return out


def detect_contacts(positions: np.ndarray, skeleton: Skeleton, frame_time: float,
                    up: str | np.ndarray = "+Y", settings: ContactSettings | None = None,
                    leg: float | None = None) -> Contacts:
    """Frames where each foot joint is planted: low, slow, for long enough.

    Parameters
    ----------
    positions : (F, J, 3) float
    skeleton : Skeleton
    frame_time : float
        Seconds.
    up : str or (3,) float
    settings : ContactSettings, optional
    leg : float, optional
        The leg length the thresholds are read in (default :func:`leg_length`).

    Returns
    -------
    Contacts
        Empty (no joints) when the skeleton has no recognised feet.

    Examples
    --------
    >>> from motionlap.toolkit.bvh import read_bvh
    >>> from motionlap.toolkit.paths import BUNDLED_CLIP
    >>> m = read_bvh(BUNDLED_CLIP)
    >>> c = detect_contacts(m.positions(), m.skeleton, m.frame_time)
    >>> [m.skeleton.names[j] for j in c.joints][:2]
    ['LeftFoot', 'LeftToeBase']
    >>> bool(0.2 < c.mask.mean() < 0.8)
    True
    """
    settings = settings or ContactSettings()
    feet = foot_joints(skeleton)
    joints = np.array([j for s in feet for j in feet[s]], dtype=np.int64)
    sides = [s for s in feet for _ in feet[s]]
    leg = leg_length(skeleton) if leg is None else float(leg)
    F = len(positions)
    if not len(joints) or F == 0:
        return Contacts(joints, sides, np.zeros((F, len(joints)), bool), np.zeros(len(joints)),
                        leg, 0.0, settings)
    u = _up(up)
    p = positions[:, joints]
    h = p @ u
    planted = np.percentile(h, 5, axis=0)
    low = h - planted < settings.height * leg
    slow = _speeds(p, frame_time) < settings.speed * leg
    min_frames = max(2, int(np.ceil(settings.min_duration / frame_time)))
    mask = _drop_short(low & slow, min_frames)
    return Contacts(joints, sides, mask, planted, leg, feet_ground(positions, skeleton, u),
                    settings)


def joint_slides(positions: np.ndarray, contacts: Contacts, up: str | np.ndarray = "+Y"
                 ) -> np.ndarray:
    """Horizontal travel of each foot joint over its own contact frames (foot skate).

    Parameters
    ----------
    positions : (F, J, 3) float
        The frames ``contacts`` was detected on (original or edited).
    contacts : Contacts
    up : str or (3,) float

    Returns
    -------
    (k,) float
        Per column of ``contacts.mask``, units.
    """
    u = _up(up)
    p = positions[:, contacts.joints]
    p = p - (p @ u)[..., None] * u
    step = np.linalg.norm(np.diff(p, axis=0), axis=2)
    both = contacts.mask[1:] & contacts.mask[:-1]
    return (step * both).sum(axis=0)


def stances(runs: list[tuple[int, int, int]], sides: list[str]) -> list[tuple[str, int, int, list]]:
    """The runs of one foot that overlap in time, merged: ``(side, first, last, runs)``.

    The ankle's and the toe's contacts of one step overlap (the toe stays
    down after the heel lifts): what moves one of them moves the stance.
    """
    out = []
    for side in dict.fromkeys(sides):
        mine = sorted((r for r in runs if sides[r[0]] == side), key=lambda r: r[1])
        for r in mine:
            if out and out[-1][0] == side and r[1] <= out[-1][2] + 1:
                s, first, last, members = out[-1]
                out[-1] = (s, first, max(last, r[2]), members + [r])
            else:
                out.append((side, r[1], r[2], [r]))
    return out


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
