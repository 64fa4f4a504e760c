"""Which joint of a skeleton is which human bone: names of any scheme, or the structure.

The retargeter pairs a source clip's joints with a rigged character's joints
through one vocabulary, the VRM humanoid bone names (:data:`HUMAN_BONES`):
:func:`humanoid_map` finds, for a skeleton given as names, parents and rest
positions, the joint of every bone it can, by

1. **the VRM humanoid extension** (``vrm_bones``), which names bones
   authoritatively and wins over everything else;
2. **names** of any of the schemes people use (CMU's MotionBuilder, 3dsMax,
   Daz and ASF conversions, Mixamo, Unreal, Blender ``.L/.R``, KayKit,
   VRoid ``J_Bip_*``, MakeHuman, VRM-style spaced names "Left knee", and
   generic ``l_``/``_R``/``Left``/``Right`` forms), case-insensitively, after
   namespaces (``mixamorig:``, ``Armature|``) and rig prefixes
   (``mixamorig1_``, ``J_Bip_C_``, ``Bip01``, ``DEF-``) are dropped. Every
   named match is checked against the hierarchy: a limb is one chain (the
   lower leg below its upper leg, the foot below the lower leg, the hand below
   the lower arm, the fingers below the arm), the hips above both legs and the
   head, the spine on the way from the hips to the head. A candidate that
   breaks its chain is not used (a decoy ``Foot.L`` beside the legs loses to
   the one below ``LowerLeg.L``);
3. **structure**, when names give fewer than the hips, spine, head and both
   legs: from the parents and rest positions (unnamed rigs such as
   CesiumMan's 19 joints), see :func:`structural_bones`.

Where one name means different bones in different schemes, the chain decides:
``LeftShoulder`` is the clavicle when an ``Arm`` joint follows it
(MotionBuilder, Mixamo) and the upper arm when the next joint is an elbow
(3dsMax); ``Left leg`` is the thigh when a knee follows it (VRM-style names)
and the shin when it follows an ``UpLeg`` (Mixamo); ``Shldr`` (Daz) is the
upper arm below a ``Collar``.

Several joints often sit at one place (CMU's ``LHipJoint`` and ``LowerBack``
on the hips, ``Neck`` and the clavicles on ``Spine1``, ``LeftFingerBase`` on
``LeftHand``; the ASF's ``lowerback`` on the root). The joint chosen for a
bone is the one a retargeter copying bone directions should drive, placed
where Mixamo and VRM place it, so that every source and target agree:

* **spine** is the first spine joint *above* the hips: a spine joint sitting
  on the hips (CMU ``LowerBack``/``lowerback``) is left out, so that CMU's
  ``Spine``, 3dsMax ``Chest``, ASF ``upperback`` and Mixamo's ``Spine`` are
  the same bone (the names of :data:`CORE_NAMES`);
* **neck** is the lowest neck joint, at the base of the neck, even when it
  sits on the chest (CMU ``Neck``, 3dsMax ``lowerneck``, ASF ``lowerneck``);
  ``Neck1``/``upperneck`` stay unmapped;
* **hand** is the hand joint nearest the lower arm, the one at the wrist
  (KayKit ``wrist.l`` rather than its child ``hand.l``; 3dsMax ``LeftWrist``
  rather than ``lhand``; ASF ``lwrist`` rather than ``lhand``);
* ASF bone names stand for joints at the *start* of their bone, as the BVH
  conversions have them (``lfemur`` is the hip socket, ``lwrist`` the wrist);
* **hips** is a hips-named joint above both upper legs and the head; when the
  named one is not (RobotExpressive hangs the legs from ``Body`` and the spine
  from its sibling ``Hips``; MakeHuman hangs the spine from ``Root`` beside
  ``Hips``), a ``root``-named joint that is, else the joint where the legs and
  the spine meet: the hips must carry both, or turning the pelvis would leave
  the legs behind;
* **feet** parented beside the leg (an IK foot under the rig's root, as in
  RobotExpressive) are used when no foot lies below the lower leg and the
  named one sits where the lower leg ends (a warning says so).

Spine joints are spread over the three VRM bones by count: one is ``spine``;
two are ``spine, chest``; three ``spine, chest, upperChest``; more (UE5's
``spine_01``..``spine_05``) give the first, the middle and the last.

:func:`body_frame` gives the body's up, forward and left directions in the
positions' own frame; :func:`rest_pose_kind` tells a T-pose from an A-pose.
Directions follow a right-handed frame: ``forward = left x up`` (a body
standing Y-up with its left hand at +X faces +Z).
"""
from __future__ import annotations

import numpy as np

from .body import A_POSE_DEGREES, T_POSE_MAX_DEGREES, body_frame, rest_pose_kind
from .bone_names import detect_scheme, name_kinds, parse_name
from .bone_structure import spine_bones, spine_pick, structural_bones
from .bone_tree import COINCIDENT_FRACTION, BoneTree
from .bones import (CORE_NAMES, FINGERS, HUMAN_BONES, REQUIRED_BONES, SEGMENTS, SIDES,
                    HumanoidMap, canonical_bone, joint_label)
from .errors import MotionlapError

__all__ = ["A_POSE_DEGREES", "CORE_NAMES", "COINCIDENT_FRACTION", "HUMAN_BONES",
           "REQUIRED_BONES", "T_POSE_MAX_DEGREES", "HumanoidMap", "body_frame", "detect_scheme",
           "humanoid_map", "pair_joints", "parse_name", "rest_pose_kind", "skeleton_map",
           "structural_bones"]


# --------------------------------------------------------------------------- by names

_LEG_SLOTS = (("UpperLeg", True), ("LowerLeg", True), ("Foot", True), ("Toes", False))
_ARM_SLOTS = (("Shoulder", False), ("UpperArm", True), ("LowerArm", True), ("Hand", True))


def _chain(rig: BoneTree, cands: list[list[int]], mandatory: list[bool], anchor, exclude):
    """Best assignment of joints to the slots of one limb, each below the previous one.

    Parameters
    ----------
    cands : list of list of int
        Candidates of every slot, most preferred first.
    mandatory : list of bool
        A filled mandatory slot outweighs any number of optional ones; among
        equal counts the tightest chain wins (fewest joints skipped between
        slots), so the hand is the hand joint nearest the lower arm.
    anchor : int or None
        The first filled slot must lie below it.
    exclude : callable int -> bool
        Joints that may not be used (other limbs).

    Returns
    -------
    list of (int or None)
    """
    S = len(cands)
    memo: dict = {}

    def best(s, last):
        if s == S:
            return 0, ()
        key = (s, last)
        if key in memo:
            return memo[key]
        score, rest = best(s + 1, last)
        choice = (score, (None,) + rest)
        for c in cands[s]:
            if exclude(c):
                continue
            if last is None:
                if anchor is not None and not rig.is_ancestor(anchor, c):
                    continue
                gap = 0
            else:
                if not rig.is_ancestor(last, c):
                    continue
                gap = int(rig.depth[c] - rig.depth[last] - 1)
            sub, rest = best(s + 1, c)
            total = sub + (1000 if mandatory[s] else 100) - gap
            if total > choice[0]:
                choice = (total, (c,) + rest)
        memo[key] = choice
        return choice

    return list(best(0, None)[1])


def _prefer_central(rig: BoneTree, joints: list[int]) -> list[int]:
    """Candidates ordered so that, among siblings of one kind, the middle one comes first.

    Daz feet have five toe chains and RobotExpressive hands three palms at
    one place: the toe nearest the middle of the toes is the one whose
    direction is the foot's; equal distances keep the joint order.
    """
    if rig.positions is None:
        return sorted(joints)
    P = rig.positions

    def key(j):
        sibs = [k for k in joints if rig.parents[k] == rig.parents[j]]
        centre = P[sibs].mean(axis=0)
        return (round(float(np.linalg.norm(P[j] - centre)) / max(rig.tol, 1e-300)), j)
    return sorted(joints, key=key)


class _NameMatcher:
    """The bones names give, each checked against the hierarchy (legs, hips, head, arms...)."""

    def __init__(self, rig: BoneTree, names):
        self.rig = rig
        self.parsed = [parse_name(n) for n in names]
        self.kinds = [name_kinds(p) for p in self.parsed]
        self.bones: dict[str, int] = {}
        self.structural: set[str] = set()
        self.warnings: list[str] = []
        self.names = names

    def cands(self, kind: str, side: str | None = None) -> list[int]:
        return [j for j in range(self.rig.J) if kind in self.kinds[j]
                and (side is None or self.parsed[j].side == side)]

    def label(self, j):
        return joint_label(self.names, j)

    def run(self) -> None:
        rig = self.rig
        legs = {side: self._leg(side) for side in SIDES}
        for side, chain in legs.items():
            for (part, _), j in zip(_LEG_SLOTS, chain):
                if j is not None:
                    self.bones[side + part] = j
        leg_tops = [self.bones[s + "UpperLeg"] for s in SIDES if s + "UpperLeg" in self.bones]
        in_legs = self._under(leg_tops)
        head = self._head(in_legs)
        hips = self._hips(leg_tops, head)
        if hips is not None:
            self.bones["hips"] = hips
        if head is not None and (hips is None or rig.is_ancestor(hips, head)):
            self.bones["head"] = head
        else:
            head = None
        arms = {side: self._arm(side, hips, in_legs, head) for side in SIDES}
        for side, chain in arms.items():
            for (part, _), j in zip(_ARM_SLOTS, chain):
                if j is not None:
                    self.bones[side + part] = j
        self._spine(hips, head)
        self._fingers()
        self._face(head)

    def _under(self, tops):
        rig = self.rig
        return lambda j: any(j == t or rig.is_ancestor(t, j) for t in tops)

    def _leg(self, side):
        rig = self.rig
        cands = [_prefer_central(rig, self.cands(part, side)) for part, _ in _LEG_SLOTS]
        chain = _chain(rig, cands, [m for _, m in _LEG_SLOTS], None, lambda j: False)
        upper, lower, foot, toes = chain
        if upper is not None and lower is not None and foot is None:
            # An IK rig (RobotExpressive) parents the foot to the rig's root,
            # beside the leg: accept a named foot outside the chain when it
            # sits where the lower leg ends.
            for f in cands[2]:
                if rig.is_ancestor(f, lower) or f in (upper, lower):
                    continue
                if rig.positions is not None:
                    # beyond the knee, going on the way the thigh goes, within 2.5 thighs
                    P = rig.positions
                    thigh = rig.dist(upper, lower)
                    if not (rig.dist(lower, f) <= 2.5 * thigh and rig.dist(upper, f) > thigh
                            and (P[f] - P[lower]) @ (P[lower] - P[upper]) > 0):
                        continue
                foot = f
                self.warnings.append(
                    f"{side}Foot {self.label(f)!r} is not below {self.label(lower)!r} "
                    f"(an IK-parented foot): used because it sits where the lower leg ends")
                toes = next((t for t in cands[3] if rig.is_ancestor(f, t)), None)
                break
        if chain[0] is None and cands[0]:
            self.warnings.append(f"no {side} leg chain: {side} upper-leg names "
                                 f"{[self.label(j) for j in cands[0]]} have no knee below")
        return [upper, lower, foot, toes]

    def _head(self, in_legs):
        cands = [j for j in self.cands("head") if not in_legs(j)]
        if not cands:
            return None
        return min(cands, key=lambda j: (self.rig.depth[j], j))

    def _hips(self, leg_tops, head):
        rig = self.rig
        below = leg_tops + ([head] if head is not None else [])
        if not below:
            return None

        def valid(j):
            return all(rig.is_ancestor(j, k) for k in below)
        for kind in ("hips", "root"):
            cands = self.cands(kind)
            good = [j for j in cands if valid(j)]
            if good:
                return max(good, key=lambda j: (rig.depth[j], -j))
            for j in cands:
                if kind == "hips":
                    self.warnings.append(
                        f"hips candidate {self.label(j)!r} is not above both upper legs and "
                        f"the head: rejected")
        if len(leg_tops) == 2:
            j = rig.lca(below)
            if j is not None and j not in below:
                self.structural.add("hips")
                self.warnings.append(f"hips: {self.label(j)!r}, the joint where the legs and "
                                     f"the spine meet")
                return j
        return None

    def _arm(self, side, hips, in_legs, head):
        rig = self.rig
        cands = [_prefer_central(rig, self.cands(part, side)) for part, _ in _ARM_SLOTS]
        head_path = set()
        if hips is not None and head is not None:
            head_path = set(rig.path_down(hips, head)) | {hips, head}
        used = set(self.bones.values())
        chain = _chain(rig, cands, [m for _, m in _ARM_SLOTS], hips,
                       lambda j: in_legs(j) or j in head_path or j in used)
        return chain

    def _spine(self, hips, head):
        rig = self.rig
        if hips is None:
            return
        if head is not None:
            path = rig.path_down(hips, head)
        else:
            tops = [self.bones[b] for b in ("leftShoulder", "rightShoulder", "leftUpperArm",
                                            "rightUpperArm") if b in self.bones]
            top = rig.lca(tops) if tops else None
            if top is None or not rig.is_ancestor(hips, top):
                return
            path = rig.path_down(hips, top) + [top]
        spine = [j for j in path if "spine" in self.kinds[j]]
        necks = [j for j in path if "neck" in self.kinds[j]]
        # A spine joint on the hips is the hips' own bone in Mixamo/VRM terms
        # (CMU LowerBack): the canonical spine starts above it.
        if rig.positions is not None:
            above = [j for j in spine if not rig.coincident(j, hips)]
        else:
            above = [j for j in spine if self.parsed[j].core != "lowerback"]
        spine = above or spine
        for bone, j in zip(spine_bones(len(spine)), spine_pick(spine)):
            self.bones[bone] = j
        if necks:
            self.bones["neck"] = necks[0]

    def _fingers(self):
        rig = self.rig
        for side in SIDES:
            base = self.bones.get(side + "LowerArm", self.bones.get(side + "Hand"))
            hand = self.bones.get(side + "Hand")
            if base is None:
                continue
            for finger in FINGERS:
                cands = [j for j in self.cands("finger:" + finger, side)
                         if rig.is_ancestor(base, j)
                         and not (hand is not None and (j == hand or rig.is_ancestor(j, hand)))]
                chain = []
                for j in sorted(cands, key=lambda j: (rig.depth[j], j)):
                    if not chain or rig.is_ancestor(chain[-1], j):
                        chain.append(j)
                    if len(chain) == 3:
                        break
                for seg, j in zip(SEGMENTS, chain):
                    self.bones[side + finger + seg] = j

    def _face(self, head):
        rig = self.rig
        if head is None:
            return
        for side in SIDES:
            eyes = [j for j in self.cands("Eye", side) if rig.is_ancestor(head, j)]
            if eyes:
                self.bones[side + "Eye"] = min(eyes, key=lambda j: (rig.depth[j], j))
        jaws = [j for j in self.cands("jaw") if rig.is_ancestor(head, j)]
        if jaws:
            self.bones["jaw"] = min(jaws, key=lambda j: (rig.depth[j], j))


# --------------------------------------------------------------------------- the map


def humanoid_map(names, parents, positions=None, vrm_bones=None) -> HumanoidMap:
    """Which joint of a skeleton is which human bone.

    Parameters
    ----------
    names : list of (str or None), length J
        Joint names; unnamed joints may be None or ``""``; duplicates and
        spaces are allowed.
    parents : (J,) int
        Parent of every joint, -1 for roots (a forest is allowed, parents need
        not precede their children).
    positions : (J, 3) float, optional
        Rest positions in any units and axes: used to drop joints that sit on
        the hips from the spine, to check an off-chain foot, to break ties
        between same-named siblings, and for the structural fallback.
    vrm_bones : dict str -> int, optional
        ``{bone: joint index}`` from a VRM file's humanoid extension (VRM 0.x
        or 1.0 names); these bones win over names and structure.

    Returns
    -------
    HumanoidMap
    """
    parents = np.asarray(parents, dtype=np.int64).reshape(-1)
    names = list(names) if names is not None else [None] * parents.size
    if len(names) != parents.size:
        raise MotionlapError(f"humanoid map: {len(names)} names for {parents.size} parents")
    rig = BoneTree(parents, positions)
    scheme = detect_scheme(names)
    matcher = _NameMatcher(rig, names)
    matcher.run()
    bones = dict(matcher.bones)
    how = {b: ("structure" if b in matcher.structural else f"name:{scheme}") for b in bones}
    warnings = list(matcher.warnings)
    overall = f"{scheme}" if bones else ""

    if vrm_bones:
        vrm1 = any(str(b).endswith("ThumbMetacarpal") for b in vrm_bones)
        for bone, j in vrm_bones.items():
            canonical = canonical_bone(str(bone), vrm1)
            if canonical is None:
                warnings.append(f"VRM bone {bone!r} is not a humanoid bone: ignored")
                continue
            j = int(j)
            if not 0 <= j < rig.J:
                raise MotionlapError(f"humanoid map: VRM bone {bone!r} names joint {j}, "
                                     f"outside 0..{rig.J - 1}")
            for other in [b for b, k in bones.items() if k == j and b != canonical]:
                del bones[other]
                del how[other]
            bones[canonical] = j
            how[canonical] = "vrm"
        overall = "vrm"

    if any(b not in bones for b in REQUIRED_BONES):
        found, notes = structural_bones(rig, names=names)
        used = set(bones.values())
        added = False
        for bone, j in found.items():
            if bone not in bones and j not in used:
                bones[bone] = j
                how[bone] = "structure"
                used.add(j)
                added = True
        warnings += notes
        if added and not overall:
            overall = "structure"
    return HumanoidMap(bones=bones, how=how, scheme=overall, warnings=warnings)


def skeleton_map(skeleton, vrm_bones=None) -> HumanoidMap:
    """:func:`humanoid_map` of a :class:`motionlap.toolkit.skeleton.Skeleton` at its rest pose."""
    return humanoid_map(skeleton.names, skeleton.parents, skeleton.rest_positions(), vrm_bones)


def pair_joints(source: HumanoidMap, target: HumanoidMap) -> dict[int, int]:
    """Target joint -> source joint for every bone both maps have."""
    return {target.bones[b]: source.bones[b] for b in HUMAN_BONES
            if b in source.bones and b in target.bones}
