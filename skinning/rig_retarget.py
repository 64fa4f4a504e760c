"""Retargeting onto a rigged glTF/VRM character, and its animation back on the rig's nodes.

The retargeting core (:mod:`motionlap.toolkit.retarget`) works on a :class:`Skeleton`
whose rest pose is its zero rotations, facing the source's way. A rig gives
one through its human bones (:mod:`motionlap.toolkit.humanoid`): the *solve skeleton*
has a joint per human bone that both the clip and the rig have, in the
human-bone hierarchy (hips, spine..., upper leg, lower leg, foot, toes; a
foot that the rig keeps as an IK node outside the leg still hangs from its
lower leg here), named as the core expects (``LeftFoot``...), at the rig's
rest positions turned by ``C``, the rotation that takes the rig's body frame
(up, facing, left) to the clip's. Toe tips and the head's end, where the rig
has them, are End Sites.

Back on the rig (:class:`RigDrive`, :func:`rig_world_transforms`): a solved joint's world
transform is the solved rotation applied to its rest transform turned by
``C``, at the solved position; every other joint moves rigidly with the
nearest solved joint above it (fingers with the hand, a spine joint the clip
lacks with the one below), the joints between the rig's root and the hips
with the hips, the root and what hangs from it alone stay at rest (turned by
``C``). :func:`motionlap.skinning.rig_write.rig_glb_bytes` writes those as the nodes'
own local transforms.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.humanoid import CORE_NAMES, body_frame, skeleton_map
from motionlap.toolkit.rotations import swing_rotation
from motionlap.toolkit.skeleton import (JOINT_CHANNELS, ROOT_CHANNELS, Motion, Skeleton,
                                        offsets_from_positions, up_vector)

from .rig import Rig

#: the human-bone hierarchy the solve skeleton follows (a missing bone: its parent's parent)
BONE_PARENTS = {
    "spine": "hips", "chest": "spine", "upperChest": "chest", "neck": "upperChest",
    "head": "neck",
    **{f"{s}{b}": p.format(s=s) for s in ("left", "right") for b, p in (
        ("Shoulder", "upperChest"), ("UpperArm", "{s}Shoulder"), ("LowerArm", "{s}UpperArm"),
        ("Hand", "{s}LowerArm"), ("UpperLeg", "hips"), ("LowerLeg", "{s}UpperLeg"),
        ("Foot", "{s}LowerLeg"), ("Toes", "{s}Foot"))},
}
# the index and thumb bases turn the hand about its forearm (and carry what hands touch)
BONE_PARENTS.update({f"{s}{f}Proximal": f"{s}Hand" for s in ("left", "right")
                     for f in ("Index", "Thumb")})
SOLVED_BONES = ("hips",) + tuple(BONE_PARENTS)
#: bones whose first child in the rig is kept as an End Site (the toe tips carry the contacts)
TIPPED_BONES = ("leftToes", "rightToes", "head")


def retarget_first(target: str) -> str:
    """What to do with a clip on another skeleton than ``target`` (the end of every such
    message: ``skin``, ``render --character``, ``view --character``)."""
    return (f"retarget it onto the {target} first (motionlap retarget CLIP --to "
            f"{target.upper().replace(' ', '_')}; motionlap.retarget in Python)")


@dataclass
class SolveSkeleton:
    """The rig's human bones as a Skeleton for the retargeting core.

    Attributes
    ----------
    skeleton : Skeleton
        Names from :data:`motionlap.toolkit.humanoid.CORE_NAMES` (End Sites ``<name>_End``).
    rig_joints : (K,) int
        The rig joint of every solve joint.
    mapping : dict
        ``{solve joint name: source joint name}`` for the core.
    pairs : list of (rig joint name, source joint name, bone)
        Every pairing made (for the report).
    turn : (3, 3) float
        ``C``: the rig's world frame to the clip's (facing and up aligned).
    """

    skeleton: Skeleton
    rig_joints: np.ndarray
    mapping: dict
    pairs: list
    turn: np.ndarray


#: a body's up within this of a world axis stands on that axis (hips-to-head leans a little)
SNAP_UP_DEGREES = 25.0


def upright_frame(up: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """Columns up, forward, left of a standing body: (3, 3) float, orthonormal.

    The body's up (hips to head) is snapped to the nearest world axis when
    within :data:`SNAP_UP_DEGREES` (a spine leans; the floor does not), the
    facing made horizontal, and left = up x forward (a body facing +Z with Y
    up has its left hand at +X).
    """
    up = np.asarray(up, dtype=np.float64)
    axis = np.zeros(3)
    i = int(np.argmax(np.abs(up)))
    axis[i] = np.sign(up[i])
    if np.degrees(np.arccos(np.clip(up @ axis / np.linalg.norm(up), -1, 1))) <= SNAP_UP_DEGREES:
        up = axis
    up = up / np.linalg.norm(up)
    f = np.asarray(forward, dtype=np.float64)
    f = f - (f @ up) * up
    if np.linalg.norm(f) < 1e-6:
        raise MotionlapError("the body's facing is along its up axis: cannot stand it up")
    f /= np.linalg.norm(f)
    return np.stack([up, f, np.cross(up, f)], axis=1)


def _user_pairs(rig: Rig, source: Skeleton, src_bones: dict, mapping: dict | None,
                bones: dict[str, int]) -> dict[str, str]:
    """``--map {rig joint: source joint}`` applied: returns overrides bone -> source name."""
    if not mapping:
        return {}
    by_source = {source.names[j]: b for b, j in src_bones.items()}
    overrides = {}
    for rig_name, src_name in mapping.items():
        if rig_name not in rig.names:
            raise MotionlapError(f"joint map: {rig_name!r} is not a joint of the character "
                                 f"(joints: {', '.join(rig.names[:12])}...)")
        try:
            src = source.names[source.index(src_name)]
        except KeyError:
            raise MotionlapError(f"joint map: source joint {src_name!r} (for {rig_name!r}) "
                                 "is not in the clip") from None
        j = rig.names.index(rig_name)
        bone = next((b for b, k in bones.items() if k == j), None) or by_source.get(src)
        if bone is None:
            raise MotionlapError(f"joint map: neither {rig_name!r} nor {src_name!r} is a human "
                                 "bone the retargeting can place")
        bones[bone] = j
        overrides[bone] = src
    return overrides


def solve_skeleton(rig: Rig, source: Skeleton, mapping: dict | None = None,
                   up_axis: str = "+Y") -> SolveSkeleton:
    """The solve skeleton of ``rig`` for clips on ``source`` (see the module docstring).

    Parameters
    ----------
    rig : Rig
    source : Skeleton
        The clip's skeleton (its rest pose gives the clip's body frame).
    mapping : dict, optional
        ``{rig joint name: source joint name}`` (``--map``), over the built-in maps.
    up_axis : str
        The clip's up axis.
    """
    src_map = skeleton_map(source)
    src_bones = dict(src_map.bones)
    bones = dict(rig.humanoid.bones)
    overrides = _user_pairs(rig, source, src_bones, mapping, bones)
    su, sf, _ = body_frame(source.rest_positions(), src_map)
    if abs(float(su @ up_vector(up_axis))) < 0.9:
        raise MotionlapError(f"the clip's body stands along {np.round(su, 2).tolist()}, not "
                             f"its up axis {up_axis}: give its up axis (up=, --up)")
    turn = upright_frame(su, sf) @ upright_frame(rig.up, rig.forward).T
    used = [b for b in SOLVED_BONES if b in bones and (b in src_bones or b in overrides)]
    if "hips" not in used:
        raise MotionlapError("cannot pair the hips of the clip and the character: give a joint "
                             "map (mapping=, --map)", rig.path)
    P = rig.rest_positions() @ turn.T
    names, parents, joints, solve_map, pairs, end = [], [], [], {}, [], []
    slot = {}
    for b in used:
        p = BONE_PARENTS.get(b)
        while p is not None and p not in slot:
            p = BONE_PARENTS.get(p)
        slot[b] = len(names)
        names.append(CORE_NAMES[b])
        parents.append(slot[p] if p is not None else -1)
        joints.append(bones[b])
        end.append(False)
        src = overrides.get(b) or source.names[src_bones[b]]
        solve_map[CORE_NAMES[b]] = src
        pairs.append((rig.names[bones[b]], src, b))
    for b in TIPPED_BONES:
        if b not in slot:
            continue
        kids = np.flatnonzero(rig.parents == bones[b])
        src_kids = [k for k in source.children(source.index(solve_map[CORE_NAMES[b]]))
                    if source.end_site[k]]
        if len(kids) and src_kids:
            names.append(CORE_NAMES[b] + "_End")
            parents.append(slot[b])
            joints.append(int(kids[0]))
            end.append(True)
            solve_map[names[-1]] = source.names[src_kids[0]]
    parents = np.array(parents)
    joints = np.array(joints)
    offsets = offsets_from_positions(P[joints], parents)
    channels = [ROOT_CHANNELS] + [() if e else JOINT_CHANNELS for e in end[1:]]
    sk = Skeleton(names, parents, offsets, channels, np.array(end))
    return SolveSkeleton(sk, joints, solve_map, pairs, turn)


def output_turn(up_axis: str) -> np.ndarray:
    """The rotation from the clip's frame to glTF's (Y up): (3, 3) float."""
    return swing_rotation(up_vector(up_axis), np.array([0.0, 1.0, 0.0]))


def leaders(rig: Rig, solved: set[int], hips: int) -> np.ndarray:
    """The solved joint every rig joint moves with (-1: none, it stays at rest)."""
    lead = np.full(rig.num_joints, -1, dtype=np.int64)
    above_hips = set()
    p = int(rig.parents[hips])
    while p > 0:                 # between the rig's root (which stays) and the hips
        above_hips.add(p)
        p = int(rig.parents[p])
    for j in range(rig.num_joints):
        if j in solved:
            lead[j] = j
        elif j in above_hips:
            lead[j] = hips
        elif rig.parents[j] >= 0:
            lead[j] = lead[rig.parents[j]]
    return lead


class RigDrive:
    """How joint rotations and positions of a clip move every joint of a rig (precomputed).

    A clip joint with a rig joint (not an End Site) sets it: rotation ``G @ C @``
    its rest rotation (``C``: ``turn``, the rig's frame to the clip's), at the
    clip joint's position; every other rig joint moves rigidly with the joint
    :func:`leaders` gives it, or stays at rest (turned by ``C``).

    Parameters
    ----------
    rig : Rig
    joints : (K,) int
        The rig joint of each clip joint, -1 for none.
    end_site : (K,) bool
        The clip's End Sites (they place nothing).
    turn : (3, 3) float
    """

    def __init__(self, rig: Rig, joints: np.ndarray, end_site: np.ndarray, turn: np.ndarray):
        A = rig.rest_world
        joints = np.asarray(joints, dtype=np.int64)
        C = np.asarray(turn, dtype=np.float64)
        self.num_joints = rig.num_joints
        self.clip_of = np.flatnonzero((joints >= 0) & ~np.asarray(end_site, dtype=bool))
        self.rig_of = joints[self.clip_of]
        self.turned_rest = C @ A[self.rig_of, :3, :3]
        solved = {int(j) for j in self.rig_of}
        lead = leaders(rig, solved, int(joints[joints >= 0][0]))
        others = np.array([j for j in range(rig.num_joints) if j not in solved],
                          dtype=np.int64)
        self.follow = others[lead[others] >= 0]
        self.follow_lead = lead[self.follow]
        # a joint moving with its leader: W = W[lead] @ inv(A[lead]) @ A[j]
        self.follow_rel = np.linalg.solve(A[self.follow_lead], A[self.follow])
        static = np.eye(4)
        static[:3, :3] = C
        self.still = others[lead[others] < 0]
        self.still_world = static @ A[self.still]

    def world(self, R: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Rig joint world transforms (..., J, 4, 4) from the clip's world rotations relative
        to rest (..., K, 3, 3) and positions (..., K, 3)."""
        lead = R.shape[:-3]
        W = np.zeros(lead + (self.num_joints, 4, 4))
        W[..., 3, 3] = 1.0
        W[..., self.rig_of, :3, :3] = R[..., self.clip_of, :, :] @ self.turned_rest
        # 3:4, not 3: one advanced index keeps the frame axes in place
        W[..., self.rig_of, :3, 3:4] = P[..., self.clip_of, :, None]
        W[..., self.follow, :, :] = W[..., self.follow_lead, :, :] @ self.follow_rel
        W[..., self.still, :, :] = self.still_world
        return W


def rig_world_transforms(rig: Rig, solve: SolveSkeleton, motion: Motion,
                         up_axis: str = "+Y") -> np.ndarray:
    """World transforms of every rig joint for a motion on the solve skeleton.

    Parameters
    ----------
    rig : Rig
    solve : SolveSkeleton
    motion : Motion
        On ``solve.skeleton`` (the retargeting's result), in the clip's frame.
    up_axis : str
        The clip's up axis (the output is glTF's Y up).

    Returns
    -------
    (F, J, 4, 4) float
        :class:`RigDrive`'s, turned from the clip's up axis to glTF's.
    """
    R, P = motion.global_transforms()
    drive = RigDrive(rig, solve.rig_joints, solve.skeleton.end_site, solve.turn)
    U = np.eye(4)
    U[:3, :3] = output_turn(up_axis)
    return U @ drive.world(R, P)


def attach_motion(rig: Rig, skeleton: Skeleton) -> SolveSkeleton:
    """How a clip already on the rig's joints drives the rig (for the viewer, a re-edit).

    The clip's joints are matched to the rig's by name (a BVH written by
    ``retarget --to CHARACTER.glb`` has them, spaces as underscores); its rest
    pose may be the rig's turned (``retarget`` faces it the source's way): the
    turn is fitted on the matched rest positions (Kabsch) and must leave them
    within 1% of the height.

    Returns
    -------
    SolveSkeleton
        ``skeleton`` itself, the rig joint of each of its joints, and the turn.

    Raises
    ------
    MotionlapError
        Fewer than 3 joints match, or the rest poses differ beyond a turn.
    """
    from motionlap.toolkit.rotations import kabsch

    lookup = {n.replace(" ", "_"): j for j, n in enumerate(rig.names)}
    lookup.update({n: j for j, n in enumerate(rig.names)})
    matched = [(k, lookup[n]) for k, n in enumerate(skeleton.names) if n in lookup]
    if len(matched) < 3:
        raise MotionlapError(f"the clip's joints are not the character's ({len(matched)} of "
                             f"{skeleton.num_joints} names match): "
                             f"{retarget_first('character')}", rig.path)
    ks, js = (np.array(x) for x in zip(*matched))
    rest_m = skeleton.rest_positions()[ks]
    rest_r = rig.rest_positions()[js]
    cm, cr = rest_m.mean(axis=0), rest_r.mean(axis=0)
    turn = kabsch(rest_r - cr, rest_m - cm, center=False)
    err = np.linalg.norm((rest_r - cr) @ turn.T - (rest_m - cm), axis=1).max()
    if err > 0.01 * max(rig.height(), 1e-12):
        raise MotionlapError(f"the clip's rest pose is not the character's (off by {err:.3g} "
                             "after the best turn): expected a clip on this character", rig.path)
    joints = np.full(skeleton.num_joints, -1, dtype=np.int64)
    joints[ks] = js
    if np.any(joints < 0):
        missing = [skeleton.names[k] for k in np.flatnonzero(joints < 0)]
        raise MotionlapError(f"the clip's joints {missing[:5]} are not in the character",
                             rig.path)
    return SolveSkeleton(skeleton, joints, {}, [], turn)
