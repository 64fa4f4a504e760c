"""The other side: a clip with left and right exchanged across the body's sagittal plane.

Which joint is the other side's (:func:`mirror_pairs`) comes from the
human-bone map (:func:`motionlap.toolkit.humanoid.skeleton_map`: Mixamo, CMU,
Unreal, Blender and the other schemes it reads), then from the names
(``Left``/``Right``, ``L``/``R`` prefixes, ``_l``/``.R`` suffixes), then from
the structure (a child of a paired joint pairs with the child of its pair
whose rest bone is the reflection of its own).

The clip is mirrored on its rotations (:func:`mirror_motion`): with ``M``
the reflection across the plane through the root's first position, normal
to the body's left at the first frame, each joint's global rotation is
``G'_j = M G_p M_r C_j`` where ``p`` is its pair, ``M_r`` the reflection
across the rest pose's sagittal plane and ``C_j`` the constant rotation
that carries ``j``'s rest bones onto the reflections of ``p``'s (identity
on a symmetric skeleton). Every bone of the result points along the
reflection of its pair's, so positions are an exact reflection wherever
left and right bones have the same lengths, twist included; no positions
are fitted.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from .errors import MotionlapError
from .rotations import kabsch
from .skeleton import Motion, Skeleton, up_vector

#: A side word of a joint name.
_SIDE_WORD = re.compile(r"(?i)left|right")
#: ``L``/``R`` as a whole token: a prefix before a capital, ``_``, ``.`` or ``-``; a suffix
#: after ``_``, ``.``, ``-``, ``:`` or a space; or between separators.
_SIDE_TOKEN = re.compile(r"(?:^|(?<=[_.:\- |]))([LlRr])(?=$|[A-Z_.\- ])")


def swapped_name(name: str) -> str:
    """The name of the joint on the other side (the same name for a central one).

    Examples
    --------
    >>> [swapped_name(n) for n in ("LeftUpLeg", "RHipJoint", "thigh_l", "Hand.R", "Spine")]
    ['RightUpLeg', 'LHipJoint', 'thigh_r', 'Hand.L', 'Spine']
    """
    m = _SIDE_WORD.search(name)
    if m:
        word = m.group(0)
        other = "right" if word.lower() == "left" else "left"
        other = other.upper() if word.isupper() else \
            other.capitalize() if word[0].isupper() else other
        return name[:m.start()] + other + name[m.end():]
    swap = {"L": "R", "R": "L", "l": "r", "r": "l"}
    return _SIDE_TOKEN.sub(lambda m: swap[m.group(1)], name)


def _rest_left(skeleton: Skeleton) -> tuple[np.ndarray, object]:
    """The body's left at the rest pose (unit (3,)) and the skeleton's humanoid map."""
    from .body import body_frame
    from .humanoid import skeleton_map

    hmap = skeleton_map(skeleton)
    try:
        _, _, left = body_frame(skeleton.rest_positions(), hmap)
    except MotionlapError as e:
        raise MotionlapError(f"cannot tell the body's left from its right to mirror it ({e})")
    return left, hmap


def reflection(normal: np.ndarray) -> np.ndarray:
    """(3, 3) float: the reflection across the plane through the origin normal to ``normal``."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    return np.eye(3) - 2.0 * np.outer(n, n)


@dataclass
class Sides:
    """A skeleton's two sides (:func:`mirror_sides`).

    Attributes
    ----------
    pairs : (J,) int
        Each joint's counterpart (itself for a central joint).
    rest_reflection : (3, 3) float
        The reflection across the rest pose's sagittal plane.
    hmap : HumanoidMap
        The skeleton's human-bone map.
    """

    pairs: np.ndarray
    rest_reflection: np.ndarray
    hmap: object


def mirror_pairs(skeleton: Skeleton) -> np.ndarray:
    """Each joint's counterpart on the other side (itself for a central joint).

    Parameters
    ----------
    skeleton : Skeleton

    Returns
    -------
    pairs : (J,) int
        An involution (``pairs[pairs] == arange(J)``) that keeps the hierarchy
        (``pairs[parents[j]] == parents[pairs[j]]``).

    Raises
    ------
    MotionlapError
        When the sides cannot be told, or the pairs found do not mirror the hierarchy.
    """
    return mirror_sides(skeleton).pairs


def mirror_sides(skeleton: Skeleton) -> Sides:
    """The pairs of :func:`mirror_pairs` with what found them (the rest pose's reflection,
    the human-bone map), so that a mirror computes them once."""
    J = skeleton.num_joints
    parents = skeleton.parents
    left, hmap = _rest_left(skeleton)
    Mr = reflection(left)
    pairs = np.full(J, -1, dtype=np.int64)

    def join(a: int, b: int) -> None:
        if pairs[a] < 0 and pairs[b] < 0 and parents[a] >= 0 and parents[b] >= 0 or a == b:
            pairs[a], pairs[b] = b, a

    for bone, j in hmap.bones.items():
        if bone.startswith("left"):
            k = hmap.bones.get("right" + bone[4:])
            if k is not None and k != j:
                join(j, k)
    for j, name in enumerate(skeleton.names):
        if pairs[j] < 0:
            other = swapped_name(name)
            k = skeleton._index.get(other) if other != name else None
            if k is not None and pairs[k] < 0:
                join(j, k)
    # a joint's place in the structure: where its subtree hangs from its parent (a joint on
    # its parent, CMU's LHipJoint in an ASF, is told by the bones below it)
    rest = skeleton.rest_positions()
    members = np.eye(J, dtype=bool)
    for j in np.argsort(-skeleton.depths(), kind="stable"):
        if parents[j] >= 0:
            members[parents[j]] |= members[j]
    offsets = np.array([rest[members[j]].mean(axis=0) - rest[max(parents[j], 0)]
                        for j in range(J)])
    for j in np.argsort(skeleton.depths(), kind="stable"):
        if pairs[j] >= 0:
            continue
        p = parents[j]
        if p < 0:
            pairs[j] = j
            continue
        q = pairs[p] if pairs[p] >= 0 else p
        cands = [c for c in skeleton.children(q) if pairs[c] < 0 and c != j]
        size = max(np.linalg.norm(offsets[j]), 1e-9)
        best, gap = None, np.inf
        for c in cands:
            d = np.linalg.norm(offsets[c] - Mr @ offsets[j]) / size
            if d < gap:
                best, gap = c, d
        # under a central joint, a sided child pairs with its reflection and a central one
        # (its own reflection) with itself; under a sided one, every child has a counterpart
        mirrored_self = np.linalg.norm(offsets[j] - Mr @ offsets[j]) / size
        if best is not None and (q != p or (gap < 0.25 and gap < mirrored_self)):
            pairs[j], pairs[best] = best, j
        else:
            pairs[j] = j
    bad = [skeleton.names[j] for j in range(J)
           if pairs[pairs[j]] != j or (parents[j] >= 0) != (parents[pairs[j]] >= 0)
           or (parents[j] >= 0 and pairs[parents[j]] != parents[pairs[j]])]
    if bad:
        raise MotionlapError(f"cannot mirror: the left and right sides do not match at "
                             f"{', '.join(bad[:5])}{' ...' if len(bad) > 5 else ''} (each "
                             f"side's joints must hang from the other side's counterparts)")
    return Sides(pairs, Mr, hmap)


def mirror_motion(motion: Motion, up: str = "+Y", sides: Sides | None = None) -> Motion:
    """Left and right exchanged across the body's sagittal plane (see the module's text).

    Parameters
    ----------
    motion : Motion
    up : str
        The clip's up axis (the plane is vertical).
    sides : Sides, optional
        :func:`mirror_sides` of the clip's skeleton, when the caller has them.

    Returns
    -------
    Motion
        The same skeleton; the root's path reflected across the vertical plane
        through its first position, normal to the body's left at the first frame.

    Examples
    --------
    >>> from motionlap.toolkit.io import load_motion
    >>> from motionlap.toolkit.paths import BUNDLED_CLIP
    >>> m = load_motion(BUNDLED_CLIP)
    >>> back = mirror_motion(mirror_motion(m))
    >>> bool(np.abs(back.positions() - m.positions()).max() < 1e-6 * m.skeleton.height())
    True
    """
    from .body import body_frame

    sk = motion.skeleton
    sides = mirror_sides(sk) if sides is None else sides
    pairs, Mr, hmap = sides.pairs, sides.rest_reflection, sides.hmap
    P = motion.positions()
    u = up_vector(up)
    _, _, left = body_frame(P[0], hmap)
    n = left - (left @ u) * u
    if np.linalg.norm(n) < 1e-9:
        raise MotionlapError("cannot mirror: the body lies on its side at the first frame")
    M = reflection(n)
    # C_j: j's rest bones onto the reflections of its pair's
    children = sk.child_lists()
    C = np.broadcast_to(np.eye(3), (sk.num_joints, 3, 3)).copy()
    tol = sk.zero_tolerance(up)
    for j in range(sk.num_joints):
        kids = [c for c in children[j] if np.linalg.norm(sk.offsets[c]) > tol]
        if kids:
            src = sk.offsets[kids]
            dst = sk.offsets[pairs[kids]] @ Mr.T
            C[j] = kabsch(src, dst, center=False)
    G, _ = motion.global_transforms()
    Gm = M @ G[:, pairs] @ (Mr @ C)             # G'_j = M G_p M_r C_j
    local = Gm.copy()
    has_parent = sk.parents >= 0
    par = sk.parents[has_parent]
    local[:, has_parent] = np.einsum("fjba,fjbc->fjac", Gm[:, par], Gm[:, has_parent])
    # translations: the root's reflected through its first place; other moving joints' (position
    # channels) as the reflection of their pair's, in the corrected parent frame
    T = np.broadcast_to(sk.offsets, motion.translations.shape).copy()
    c0 = P[0, 0]
    for j in range(sk.num_joints):
        if sk.parents[j] < 0:
            T[:, j] = (motion.translations[:, pairs[j]] - c0) @ M.T + c0
        elif sk.has_position_channels(j):
            T[:, j] = motion.translations[:, pairs[j]] @ (C[sk.parents[j]].T @ Mr).T
    return Motion(sk, local, T, motion.frame_time)
