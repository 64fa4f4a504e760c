"""The data model: :class:`Skeleton` (a hierarchy at rest) and :class:`Motion`.

Conventions: see :mod:`motionlap.toolkit.rotations` (column vectors, intrinsic Euler
angles in degrees in channel order, scalar-first quaternions). Lengths are in
the file's units; the up axis is explicit (``up_axis``), never guessed.
End Sites are joints of their own (no channels), named ``<parent>_End``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .bones import JOINT_SYNONYMS
from .errors import MotionlapError

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
#: The channel layout given to skeletons that come without one (SKELETON.json,
#: generated clips): the root translates and turns, every other joint turns, ZYX.
ROOT_CHANNELS = POSITION_CHANNELS + ("Zrotation", "Yrotation", "Xrotation")
JOINT_CHANNELS = ("Zrotation", "Yrotation", "Xrotation")
#: A rest offset shorter than this fraction of the skeleton's height is zero
#: (the joint sits on its parent: CMU's LHipJoint, LowerBack, Neck...).
ZERO_OFFSET_FRACTION = 1e-6
UP_AXES = {"+X": (0, 1.0), "-X": (0, -1.0), "+Y": (1, 1.0), "-Y": (1, -1.0),
           "+Z": (2, 1.0), "-Z": (2, -1.0)}


def up_vector(up_axis: str) -> np.ndarray:
    """Unit vector of an up axis name (``"+Y"``, ``"-Z"``...)."""
    if up_axis not in UP_AXES:
        raise MotionlapError(f"unknown up axis {up_axis!r}: expected one of {sorted(UP_AXES)}")
    i, s = UP_AXES[up_axis]
    v = np.zeros(3)
    v[i] = s
    return v


def offsets_from_positions(positions: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Rest offsets from rest positions: (J, 3) float.

    Each joint's position less its parent's; a root's offset is its position.
    ``positions`` (J, 3) float, ``parents`` (J,) int (-1 for roots).
    """
    P = np.asarray(positions, dtype=np.float64)
    par = np.asarray(parents, dtype=np.int64)
    return P - np.where(par[:, None] >= 0, P[np.maximum(par, 0)], 0.0)


def end_site_name(names: list[str], parents, end_site, parent: int,
                  n_ends: int | None = None) -> str:
    """The name of a new End Site of joint ``parent``: ``<parent>_End``, ``<parent>_End2``...

    ``names``, ``parents`` and ``end_site`` are the joints listed so far (the
    readers build them joint by joint); the number counts the End Sites
    ``parent`` already has (``n_ends``, when the reader counts them: then the
    lists are not scanned, so a reader stays linear in the number of joints).
    """
    base = names[parent] + "_End"
    if n_ends is None:
        n_ends = sum(1 for i, p in enumerate(parents) if p == parent and end_site[i])
    return base if n_ends == 0 else f"{base}{n_ends + 1}"


@dataclass
class Skeleton:
    """A joint hierarchy at rest.

    Attributes
    ----------
    names : list of str, length J
    parents : (J,) int
        Parent index, ``-1`` for the root; parents come before children.
    offsets : (J, 3) float
        Rest offset of each joint from its parent (the root's from the origin).
    channels : list of tuple of str, length J
        BVH channel names per joint, in file order (empty for End Sites).
    end_site : (J,) bool
        True for End Sites (leaves without channels).
    """

    names: list[str]
    parents: np.ndarray
    offsets: np.ndarray
    channels: list[tuple[str, ...]]
    end_site: np.ndarray
    _index: dict[str, int] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        self.parents = np.asarray(self.parents, dtype=np.int64)
        self.offsets = np.asarray(self.offsets, dtype=np.float64).reshape(-1, 3)
        self.end_site = np.asarray(self.end_site, dtype=bool)
        J = len(self.names)
        if not (self.parents.shape == (J,) and self.offsets.shape == (J, 3)
                and len(self.channels) == J and self.end_site.shape == (J,)):
            raise ValueError("Skeleton arrays disagree on the number of joints")
        if J and (self.parents[0] != -1 or np.any(self.parents >= np.arange(J))
                  or np.any(self.parents < -1)):
            raise ValueError("parents must be in topological order, a root at 0")
        self._index = {n: i for i, n in enumerate(self.names)}

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of a joint by name.

        Exact first, then case-insensitive, then through the unambiguous
        synonyms of the two CMU conversions (:data:`motionlap.toolkit.bones.JOINT_SYNONYMS`:
        MotionBuilder ``RightFoot`` is 3dsMax ``RightAnkle``...), used only
        when the name itself is absent.
        """
        if name in self._index:
            return self._index[name]
        lowered = {n.lower(): i for n, i in self._index.items()}
        if name.lower() in lowered:
            return lowered[name.lower()]
        for side in ("Left", "Right"):
            if name.startswith(side) and name[len(side):] in JOINT_SYNONYMS:
                for alt in JOINT_SYNONYMS[name[len(side):]]:
                    if (side + alt).lower() in lowered:
                        return lowered[(side + alt).lower()]
        raise KeyError(name)

    def unknown_joint(self, name: str) -> str:
        """What to say of a joint name the skeleton lacks: the closest names, or some of its own.

        >>> from motionlap.toolkit.bvh import read_bvh
        >>> from motionlap.toolkit.paths import BUNDLED_CLIP
        >>> read_bvh(BUNDLED_CLIP).skeleton.unknown_joint("RightFot")
        "unknown joint 'RightFot': did you mean 'RightFoot'?"
        """
        import difflib

        lowered = {n.lower(): n for n in self.names}
        score = {n: difflib.SequenceMatcher(None, name.lower(), n).ratio() for n in lowered}
        best = max(score.values(), default=0.0)
        # the names as close as the closest (a typo has one answer, a side two)
        close = [lowered[n] for n in sorted(score, key=score.get, reverse=True)[:3]
                 if score[n] >= max(0.6, best - 0.02)]
        if close:
            return (f"unknown joint {name[:60]!r}: did you mean "
                    f"{' or '.join(repr(c) for c in close)}?")
        return (f"unknown joint {name[:60]!r} (the skeleton has "
                f"{', '.join(self.names[:8])}{', ...' if self.num_joints > 8 else ''}; "
                "`motionlap info` lists them)")

    def children(self, j: int) -> np.ndarray:
        """Indices of the direct children of joint ``j``."""
        return np.flatnonzero(self.parents == j)

    def child_lists(self) -> list[list[int]]:
        """The direct children of every joint, in joint order: J lists of int."""
        kids: list[list[int]] = [[] for _ in range(self.num_joints)]
        for j, p in enumerate(self.parents):
            if p >= 0:
                kids[p].append(j)
        return kids

    def depths(self) -> np.ndarray:
        """Number of ancestors of every joint: (J,) int (roots: 0)."""
        depth = np.zeros(self.num_joints, dtype=np.int64)
        for j, p in enumerate(self.parents):
            if p >= 0:
                depth[j] = depth[p] + 1
        return depth

    def zero_tolerance(self, up_axis: str = "+Y") -> float:
        """Offsets shorter than this are zero: :data:`ZERO_OFFSET_FRACTION` of the height."""
        return ZERO_OFFSET_FRACTION * max(self.height(up_axis), 1e-12)

    def rotation_order(self, j: int) -> str:
        """Euler order of joint ``j`` from its channels, e.g. ``"ZYX"`` ('' if none)."""
        return "".join(c[0].upper() for c in self.channels[j] if c in ROTATION_CHANNELS)

    def has_position_channels(self, j: int) -> bool:
        return any(c in POSITION_CHANNELS for c in self.channels[j])

    def rest_positions(self) -> np.ndarray:
        """Global joint positions with every rotation at zero: (J, 3) float."""
        P = np.zeros((self.num_joints, 3))
        for j in range(self.num_joints):
            P[j] = self.offsets[j] + (P[self.parents[j]] if self.parents[j] >= 0 else 0.0)
        return P

    def bone_lengths(self) -> np.ndarray:
        """Length of the offset of each joint from its parent: (J,) float (root: 0)."""
        L = np.linalg.norm(self.offsets, axis=1)
        L[self.parents < 0] = 0.0
        return L

    @property
    def roots(self) -> np.ndarray:
        """Joints without a parent: the root, and one per extra character when combined."""
        return np.flatnonzero(self.parents < 0)

    @staticmethod
    def combine(skeletons: list["Skeleton"], prefixes: list[str]) -> "Skeleton":
        """Several characters as one forest (for one 3D+t graph with all of them).

        Joint ``n`` of character ``i`` is named ``prefixes[i] + n``.
        """
        names, parents, offsets, channels, end = [], [], [], [], []
        for sk, prefix in zip(skeletons, prefixes):
            base = len(names)
            names += [prefix + n for n in sk.names]
            parents += [-1 if p < 0 else p + base for p in sk.parents]
            offsets.append(sk.offsets)
            channels += list(sk.channels)
            end += list(sk.end_site)
        return Skeleton(names, np.array(parents), np.concatenate(offsets), channels,
                        np.array(end))

    def height(self, up_axis: str = "+Y") -> float:
        """Extent of the rest pose along the up axis (the skeleton's height)."""
        h = self.rest_positions() @ up_vector(up_axis)
        return float(h.max() - h.min())

    def num_channels(self) -> int:
        return sum(len(c) for c in self.channels)


@dataclass
class Motion:
    """A skeleton animated over frames.

    Attributes
    ----------
    skeleton : Skeleton
    rotations : (F, J, 3, 3) float
        Local rotation of each joint relative to its parent.
    translations : (F, J, 3) float
        Local translation of each joint: the skeleton offset, except for
        joints with position channels (the root), where it is the channel
        value.
    frame_time : float
        Seconds per frame.
    source_channels : (F, C) float, optional
        The channel values as read from a file; writers use them to pick,
        among equivalent Euler triples, the one the source used.
    """

    skeleton: Skeleton
    rotations: np.ndarray
    translations: np.ndarray
    frame_time: float
    source_channels: np.ndarray | None = None

    @property
    def num_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def root_positions(self) -> np.ndarray:
        """(F, 3) float: the root's translation per frame."""
        return self.translations[:, 0]

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics, vectorised over frames.

        Returns
        -------
        R : (F, J, 3, 3) float
            Global rotation of every joint.
        P : (F, J, 3) float
            Global position of every joint.
        """
        parents = self.skeleton.parents
        F, J = self.rotations.shape[:2]
        R = np.empty((F, J, 3, 3))
        P = np.empty((F, J, 3))
        for j in range(J):
            p = parents[j]
            if p < 0:
                R[:, j] = self.rotations[:, j]
                P[:, j] = self.translations[:, j]
                continue
            R[:, j] = R[:, p] @ self.rotations[:, j]
            P[:, j] = P[:, p] + np.einsum("fab,fb->fa", R[:, p], self.translations[:, j])
        return R, P

    def positions(self) -> np.ndarray:
        """Global joint positions (F, J, 3) float (End Sites included)."""
        return self.global_transforms()[1]

    def scaled(self, factor: float) -> "Motion":
        """The same motion with every length multiplied by ``factor`` (unit change)."""
        sk = self.skeleton
        skeleton = Skeleton(list(sk.names), sk.parents.copy(), sk.offsets * factor,
                            list(sk.channels), sk.end_site.copy())
        sc = None
        if self.source_channels is not None:
            sc = self.source_channels.copy()
            c = 0
            for ch in sk.channels:
                for name in ch:
                    if name in POSITION_CHANNELS:
                        sc[:, c] *= factor
                    c += 1
        return Motion(skeleton, self.rotations.copy(), self.translations * factor,
                      self.frame_time, sc)

    def slice(self, start: int, stop: int) -> "Motion":
        """Frames ``start:stop`` as a new Motion."""
        sc = None if self.source_channels is None else self.source_channels[start:stop]
        return Motion(self.skeleton, self.rotations[start:stop], self.translations[start:stop],
                      self.frame_time, sc)
