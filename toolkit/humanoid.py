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

import re
from collections import Counter
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from .errors import MotionlapError

_FINGERS = ("Thumb", "Index", "Middle", "Ring", "Little")
_SEGMENTS = ("Proximal", "Intermediate", "Distal")
_SIDES = ("left", "right")
_LIMB_PARTS = ("Shoulder", "UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot", "Toes")

#: The canonical bone names: VRM 0.x humanoid bones.
HUMAN_BONES: tuple[str, ...] = (
    ("hips", "spine", "chest", "upperChest", "neck", "head", "leftEye", "rightEye", "jaw")
    + tuple(side + part for side in _SIDES for part in _LIMB_PARTS)
    + tuple(side + finger + seg for side in _SIDES for finger in _FINGERS for seg in _SEGMENTS))

#: The bones a retargeter cannot do without; when names do not give all of
#: them, the structure is asked for what is missing.
REQUIRED_BONES: tuple[str, ...] = (
    "hips", "spine", "head", "leftUpperLeg", "leftLowerLeg", "leftFoot",
    "rightUpperLeg", "rightLowerLeg", "rightFoot")


def _core_names() -> dict[str, str]:
    out = {"hips": "Hips", "spine": "Spine", "chest": "Spine1", "upperChest": "Spine2",
           "neck": "Neck", "head": "Head", "leftEye": "LeftEye", "rightEye": "RightEye",
           "jaw": "Jaw"}
    limbs = {"Shoulder": "Shoulder", "UpperArm": "Arm", "LowerArm": "ForeArm", "Hand": "Hand",
             "UpperLeg": "UpLeg", "LowerLeg": "Leg", "Foot": "Foot", "Toes": "ToeBase"}
    # CMU has one index and one thumb joint per hand; the other fingers get
    # Mixamo's names, which a CMU source does not have (they stay unpaired).
    mixamo_finger = {"Thumb": "Thumb", "Index": "Index", "Middle": "Middle", "Ring": "Ring",
                     "Little": "Pinky"}
    for side, Side in (("left", "Left"), ("right", "Right")):
        for part, cmu in limbs.items():
            out[side + part] = Side + cmu
        for finger in _FINGERS:
            for k, seg in enumerate(_SEGMENTS):
                out[side + finger + seg] = f"{Side}Hand{mixamo_finger[finger]}{k + 1}"
        out[side + "ThumbProximal"] = Side[0] + "Thumb"
    return out


#: Canonical bone -> the CMU MotionBuilder joint name the retargeting core uses.
CORE_NAMES: dict[str, str] = _core_names()

# How far apart two joints may be and still be "at one place", as a fraction
# of the rig's size: CMU's zero offsets are exact, glTF's float32 are not.
COINCIDENT_FRACTION = 1e-4
#: Upper arms within this many degrees of the horizontal make a T-pose.
T_POSE_MAX_DEGREES = 15.0
#: Upper arms this many degrees below the horizontal make an A-pose.
A_POSE_DEGREES = (20.0, 60.0)


@dataclass
class HumanoidMap:
    """Which joint is which human bone.

    Attributes
    ----------
    bones : dict str -> int
        Canonical bone (:data:`HUMAN_BONES`) -> joint index.
    how : dict str -> str
        Canonical bone -> ``"vrm"``, ``"name:<scheme>"`` or ``"structure"``.
    scheme : str
        The naming scheme recognised (``"mixamo"``, ``"cmu-motionbuilder"``...),
        ``"vrm"`` when a VRM extension gave bones, ``"structure"`` when only the
        structure did, ``""`` when nothing was found.
    warnings : list of str
        What was odd and how it was resolved (a rejected named candidate, a
        foot not below its leg, sides that could not be told).
    """

    bones: dict[str, int]
    how: dict[str, str]
    scheme: str = ""
    warnings: list[str] = field(default_factory=list)

    def joint_of(self, bone: str) -> int | None:
        """The joint index of a canonical bone, None when the skeleton has none.

        VRM 1.0 thumb names are accepted (``leftThumbMetacarpal`` is
        ``leftThumbProximal``...). An unknown bone name raises ``KeyError``
        (a typo is not a missing bone).
        """
        canonical = _canonical_bone(bone, vrm1=bone.endswith("ThumbMetacarpal"))
        if canonical is None:
            raise KeyError(f"{bone!r} is not a humanoid bone name (see HUMAN_BONES)")
        return self.bones.get(canonical)

    def require(self, bones=REQUIRED_BONES, names=None) -> None:
        """Raise :class:`MotionlapError` naming the bones of ``bones`` that are missing."""
        missing = [b for b in bones if b not in self.bones]
        if missing:
            found = ", ".join(f"{b}={_label(names, j)}" for b, j in self._ordered()) or "none"
            hint = f" ({'; '.join(self.warnings)})" if self.warnings else ""
            raise MotionlapError(
                f"humanoid map: no joint found for {', '.join(missing)} (found: {found}){hint}; "
                f"name the joints in a known scheme or give a VRM humanoid map")

    def report(self, names) -> dict:
        """The map in words, for a report or a log.

        Parameters
        ----------
        names : list of str or None, length J
            The joint names the map was made from.

        Returns
        -------
        dict
            ``{"scheme": str, "bones": {canonical: joint name}, "how": {canonical: how},
            "unmatched": [joint names not mapped], "warnings": [str]}``; unnamed
            joints are written ``#<index>``, duplicated names get ``(#<index>)``.
        """
        names = list(names)
        used = set(self.bones.values())
        counts = Counter(n for n in names if n)
        return {
            "scheme": self.scheme,
            "bones": {b: _label(names, j, counts) for b, j in self._ordered()},
            "how": {b: self.how[b] for b, _ in self._ordered()},
            "unmatched": [_label(names, j, counts) for j in range(len(names)) if j not in used],
            "warnings": list(self.warnings),
        }

    def _ordered(self):
        return [(b, self.bones[b]) for b in HUMAN_BONES if b in self.bones]


def _label(names, j: int, counts=None) -> str:
    if names is None:
        return f"#{j}"
    name = names[j]
    if not name:
        return f"#{j}"
    if (counts[name] if counts is not None else sum(1 for n in names if n == name)) > 1:
        return f"{name} (#{j})"
    return str(name)


def _canonical_bone(bone: str, vrm1: bool) -> str | None:
    """A VRM 0.x or 1.0 bone name as a :data:`HUMAN_BONES` name (None if it is not one).

    VRM 1.0 renamed the thumb: its Metacarpal, Proximal, Distal are VRM 0.x's
    Proximal, Intermediate, Distal; ``vrm1`` says which meaning "Proximal" has.
    """
    m = re.fullmatch(r"(left|right)Thumb(Metacarpal|Proximal|Intermediate|Distal)", bone)
    if m:
        seg = m.group(2)
        if seg == "Metacarpal":
            return m.group(1) + "ThumbProximal"
        if vrm1 and seg == "Proximal":
            return m.group(1) + "ThumbIntermediate"
    return bone if bone in HUMAN_BONES else None


# --------------------------------------------------------------------------- the hierarchy

class _Rig:
    """Parents as a tree: children, depths, ancestry in O(1), paths, sizes."""

    def __init__(self, parents, positions):
        parents = np.asarray(parents, dtype=np.int64).reshape(-1)
        J = parents.size
        if np.any(parents < -1) or np.any(parents >= J):
            raise MotionlapError(f"humanoid map: parents must be -1 or a joint index < {J}")
        self.J = J
        self.parents = parents
        self.children: list[list[int]] = [[] for _ in range(J)]
        for j, p in enumerate(parents):
            if p >= 0:
                self.children[p].append(j)
        # Depth-first entry/exit times: a is an ancestor of b iff b's interval
        # nests in a's. Parents need not precede children (glTF skins), so the
        # order is found here; a joint not reached from a root is in a cycle.
        self.depth = np.full(J, -1, dtype=np.int64)
        self.tin = np.zeros(J, dtype=np.int64)
        self.tout = np.zeros(J, dtype=np.int64)
        self.order: list[int] = []
        clock = 0
        for root in np.flatnonzero(parents < 0):
            stack = [(int(root), 0)]
            self.depth[root] = 0
            while stack:
                j, k = stack.pop()
                if k == 0:
                    self.tin[j] = clock
                    clock += 1
                    self.order.append(j)
                if k < len(self.children[j]):
                    stack.append((j, k + 1))
                    c = self.children[j][k]
                    self.depth[c] = self.depth[j] + 1
                    stack.append((c, 0))
                else:
                    self.tout[j] = clock
                    clock += 1
        if np.any(self.depth < 0):
            bad = int(np.flatnonzero(self.depth < 0)[0])
            raise MotionlapError(f"humanoid map: joint {bad} is in a cycle of parents")
        self.positions = None
        self.tol = 0.0
        if positions is not None:
            P = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
            if P.shape[0] != J:
                raise MotionlapError(f"humanoid map: {P.shape[0]} positions for {J} joints")
            self.positions = P
            size = float(np.max(np.ptp(P, axis=0))) if J else 0.0
            self.tol = COINCIDENT_FRACTION * max(size, 1e-12)

    def is_ancestor(self, a: int, b: int) -> bool:
        """True when ``a`` is a proper ancestor of ``b``."""
        return a != b and self.tin[a] < self.tin[b] and self.tout[b] < self.tout[a]

    def path_down(self, a: int, b: int) -> list[int]:
        """The joints strictly between ancestor ``a`` and descendant ``b``, top first."""
        out = []
        j = int(self.parents[b])
        while j >= 0 and j != a:
            out.append(j)
            j = int(self.parents[j])
        return out[::-1]

    def lca(self, joints) -> int | None:
        """The deepest common ancestor-or-self of ``joints`` (None across a forest)."""
        joints = list(joints)
        if not joints:
            return None
        j = joints[0]
        while j >= 0:
            if all(j == k or self.is_ancestor(j, k) for k in joints):
                return j
            j = int(self.parents[j])
        return None

    def coincident(self, a: int, b: int) -> bool:
        if self.positions is None:
            return False
        return float(np.linalg.norm(self.positions[a] - self.positions[b])) <= self.tol

    def dist(self, a: int, b: int) -> float:
        return float(np.linalg.norm(self.positions[a] - self.positions[b]))


# --------------------------------------------------------------------------- names

# Leading tokens that only say which rig or tool made the joint.
_NOISE = {"mixamorig", "bip", "bip01", "j", "def", "org", "mch", "cc", "base", "rig",
          "armature", "c", "adj", "jnt", "b"}

_CENTRAL = {
    "hips": r"hips?|pelvis",
    "root": r"root",
    "spine": (r"(?:spine|abdomen|abs|torso|chest|back|waist|stomach)\d*|upperchest|lowerchest"
              r"|lowerback|upperback|middleback|thorax|spine(?:lower|upper|mid|middle)\d*"
              r"|abdomen(?:lower|upper)|chest(?:lower|upper)"),
    "neck": r"neck\d*|lowerneck|upperneck|neck(?:lower|upper)\d*",
    "head": r"head",
    "jaw": r"jaw",
}
_SIDED = {
    "Eye": r"eye|eyeball|faceeye",
    "Shoulder": r"clavicle|clav|collar|collarbone|shoulder|shldr|scapula",
    "UpperArm": r"upperarm|uparm|arm|humerus|shoulder|shldr|shldrbend|armupper|bicep",
    "LowerArm": r"forearm|lowerarm|loarm|elbow|radius|ulna|forearmbend|armlower",
    "Hand": r"hand|wrist|palm\d*",
    "UpperLeg": r"upleg|upperleg|thigh|thighbend|femur|hip|leg|legupper",
    "LowerLeg": r"leg|lowerleg|loleg|knee|shin|shinbend|calf|tibia|leglower",
    "Foot": r"foot|ankle",
    "Toes": r"toes?\d*|toebase|ball",
}
_FINGER_WORDS = {"thumb": "Thumb", "index": "Index", "middle": "Middle", "mid": "Middle",
                 "ring": "Ring", "little": "Little", "pinky": "Little", "pinkie": "Little"}
_FINGER_RE = re.compile(r"(?:hand)?(thumb|index|middle|mid|ring|little|pinky|pinkie)"
                        r"(?:finger)?\d*(metacarpal)?")
# Daz numbers the fingers: finger1 is the thumb, finger5 the little finger.
_DAZ_FINGER_RE = re.compile(r"finger([1-5])\d*")
# Words a glued one-letter side may precede (ASF "lfemur", Daz "lshldr",
# 3dsMax "lhand") besides the limb words; they are not bones themselves.
_GLUED_EXTRA = re.compile(r"hipjoint|buttock|fingers|fingerbase|thumb\d*|hand\d*")


@dataclass
class _Name:
    side: str | None      # "left", "right" or None
    core: str             # the name without side, namespaces and rig prefixes, lowercase
    helper: bool          # a MakeHuman/Daz offset helper ("__Clavicle_L"): never a bone


def _tokens(name: str) -> list[str]:
    s = re.split(r"[:|]", name.strip())[-1]
    # camelCase, runs of capitals ("LThumb", "RHipJoint") and digits split words
    s = re.sub(r"([a-z])([A-Z])", r"\1 \2", s)
    s = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1 \2", s)
    s = re.sub(r"([A-Za-z])(\d)", r"\1 \2", s)
    s = re.sub(r"(\d)([A-Za-z])", r"\1 \2", s)
    return [t for t in re.split(r"[\s_.\-]+", s.lower()) if t]


def _full(pattern: str, text: str) -> bool:
    return re.fullmatch(pattern, text) is not None


def _is_sided_word(text: str) -> bool:
    return (any(_full(p, text) for p in _SIDED.values())
            or any(r.fullmatch(text) is not None
                   for r in (_FINGER_RE, _DAZ_FINGER_RE, _GLUED_EXTRA)))


def parse_name(name) -> _Name:
    """Side and core of a joint name: ``"mixamorig:LeftUpLeg"`` -> ``("left", "upleg")``.

    Separators (space, ``_``, ``.``, ``-``), camelCase and digits split the
    name into words; leading rig words (``mixamorig``, ``J Bip C``, ``Bip01``,
    ``DEF``) are dropped; ``l``/``left``/``r``/``right`` anywhere is the side,
    and so is a one-letter ``l``/``r`` glued to a limb word (``lfemur``,
    ``rShldr``: ASF and Daz) or a glued ``left``/``right`` (``leftupleg``).
    """
    if not name:
        return _Name(None, "", False)
    name = str(name)
    helper = re.split(r"[:|]", name.strip())[-1].startswith("__")
    toks = _tokens(name)
    k = 0
    while k < len(toks) - 1 and (toks[k] in _NOISE or (k > 0 and toks[k].isdigit()
                                                       and toks[k - 1] in _NOISE)):
        k += 1
    toks = toks[k:]
    sides = {("left" if t in ("l", "left") else "right") for t in toks
             if t in ("l", "left", "r", "right")}
    rest = [t for t in toks if t not in ("l", "left", "r", "right")] or toks
    side = sides.pop() if len(sides) == 1 else None
    if side is None and not sides and rest:
        first = rest[0]
        for word, s in (("left", "left"), ("right", "right")):
            if first.startswith(word) and len(first) > len(word):
                side, rest = s, [first[len(word):]] + rest[1:]
                break
        else:
            whole = "".join(rest)
            glued = first[1:] + "".join(rest[1:])
            if (first[0] in "lr" and len(first) > 1 and _is_sided_word(glued)
                    and not any(_full(p, whole) for p in _CENTRAL.values())):
                side, rest = ("left" if first[0] == "l" else "right"), [glued]
    return _Name(side, "".join(rest), helper)


def _kinds(parsed: _Name) -> set[str]:
    """The bone kinds a name can mean: {"hips"}, {"Shoulder", "UpperArm"}, {"finger:Index"}..."""
    if parsed.helper or not parsed.core:
        return set()
    core = parsed.core
    if parsed.side is None:
        return {k for k, p in _CENTRAL.items() if _full(p, core)}
    out = {k for k, p in _SIDED.items() if _full(p, core)}
    m = _FINGER_RE.fullmatch(core)
    if m and not (m.group(2) and m.group(1) != "thumb"):
        # metacarpals of the four fingers are not VRM bones; the thumb's is
        # VRM 1.0's thumbMetacarpal, VRM 0.x's thumbProximal
        out.add("finger:" + _FINGER_WORDS[m.group(1)])
    m = _DAZ_FINGER_RE.fullmatch(core)
    if m:
        out.add("finger:" + _FINGERS[int(m.group(1)) - 1])
    if core == "fingers":
        # CMU's single finger joint (LFingers / lfingers / LeftHandIndex1)
        out.add("finger:Index")
    return out


def detect_scheme(names) -> str:
    """The naming scheme of a skeleton, from signature names (``"generic"`` if none fits)."""
    raw = [str(n) for n in names if n]
    low = [n.lower() for n in raw]
    stripped = [re.split(r"[:|]", n)[-1] for n in low]
    sq = {re.sub(r"[\s_.\-]", "", n) for n in stripped}
    if any("mixamorig" in n for n in low):
        return "mixamo"
    if any(n.startswith("j_bip_") for n in stripped):
        return "vroid"
    if {"lhipjoint", "lefthip", "leftknee"} <= sq:
        return "cmu-3dsmax"
    if {"lhipjoint", "leftupleg"} <= sq:
        return "cmu-motionbuilder"
    if {"lfemur", "ltibia"} <= sq:
        return "cmu-asf"
    if "abdomen" in sq and sq & {"lshldr", "lshoulder", "lcollar", "lthigh"}:
        return "daz"
    if "pelvis" in sq and sq & {"thighl", "calfl"}:
        return "unreal"
    if {"uplegl", "lolegl"} <= sq:
        return "makehuman"
    if {"leftupleg", "leftforearm"} <= sq:
        return "mixamo"
    if {"leftknee", "leftankle"} <= sq and any(" " in n for n in stripped):
        return "vrm-spaced"
    dotted = [n for n in raw if re.search(r"\.[LlRr]$", n)]
    if dotted:
        return "kaykit" if all(n == n.lower() for n in raw) else "blender"
    return "generic"


# --------------------------------------------------------------------------- by names

_LEG_SLOTS = (("UpperLeg", True), ("LowerLeg", True), ("Foot", True), ("Toes", False))
_ARM_SLOTS = (("Shoulder", False), ("UpperArm", True), ("LowerArm", True), ("Hand", True))


def _chain(rig: _Rig, cands: list[list[int]], mandatory: list[bool], anchor, exclude):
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


def _prefer_central(rig: _Rig, joints: list[int]) -> list[int]:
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

    def __init__(self, rig: _Rig, names):
        self.rig = rig
        self.parsed = [parse_name(n) for n in names]
        self.kinds = [_kinds(p) for p in self.parsed]
        self.bones: dict[str, int] = {}
        self.structural: set[str] = set()
        self.warnings: list[str] = []
        self.names = names

    def cands(self, kind: str, side: str | None = None) -> list[int]:
        return [j for j in range(self.rig.J) if kind in self.kinds[j]
                and (side is None or self.parsed[j].side == side)]

    def label(self, j):
        return _label(self.names, j)

    def run(self) -> None:
        rig = self.rig
        legs = {side: self._leg(side) for side in _SIDES}
        for side, chain in legs.items():
            for (part, _), j in zip(_LEG_SLOTS, chain):
                if j is not None:
                    self.bones[side + part] = j
        leg_tops = [self.bones[s + "UpperLeg"] for s in _SIDES if s + "UpperLeg" in self.bones]
        in_legs = self._under(leg_tops)
        head = self._head(in_legs)
        hips = self._hips(leg_tops, head)
        if hips is not None:
            self.bones["hips"] = hips
        if head is not None and (hips is None or rig.is_ancestor(hips, head)):
            self.bones["head"] = head
        else:
            head = None
        arms = {side: self._arm(side, hips, in_legs, head) for side in _SIDES}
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
        for bone, j in zip(_spine_bones(len(spine)), _spine_pick(spine)):
            self.bones[bone] = j
        if necks:
            self.bones["neck"] = necks[0]

    def _fingers(self):
        rig = self.rig
        for side in _SIDES:
            base = self.bones.get(side + "LowerArm", self.bones.get(side + "Hand"))
            hand = self.bones.get(side + "Hand")
            if base is None:
                continue
            for finger in _FINGERS:
                cands = [j for j in self.cands("finger:" + finger, side)
                         if rig.is_ancestor(base, j)
                         and not (hand is not None and (j == hand or rig.is_ancestor(j, hand)))]
                chain = []
                for j in sorted(cands, key=lambda j: (rig.depth[j], j)):
                    if not chain or rig.is_ancestor(chain[-1], j):
                        chain.append(j)
                    if len(chain) == 3:
                        break
                for seg, j in zip(_SEGMENTS, chain):
                    self.bones[side + finger + seg] = j

    def _face(self, head):
        rig = self.rig
        if head is None:
            return
        for side in _SIDES:
            eyes = [j for j in self.cands("Eye", side) if rig.is_ancestor(head, j)]
            if eyes:
                self.bones[side + "Eye"] = min(eyes, key=lambda j: (rig.depth[j], j))
        jaws = [j for j in self.cands("jaw") if rig.is_ancestor(head, j)]
        if jaws:
            self.bones["jaw"] = min(jaws, key=lambda j: (rig.depth[j], j))


def _spine_bones(n: int) -> tuple[str, ...]:
    return ("spine", "chest", "upperChest")[:min(n, 3)]


def _spine_pick(spine: list[int]) -> list[int]:
    n = len(spine)
    if n <= 3:
        return list(spine)
    return [spine[0], spine[(n - 1) // 2], spine[-1]]


# --------------------------------------------------------------------------- by structure

_END_RE = re.compile(r".*(?:end|nub)\d*", re.IGNORECASE)


def _end_markers(rig: _Rig, names) -> np.ndarray:
    """Leaves that only mark where a bone ends (BVH End Sites ``*_End``, Mixamo ``*_end``)."""
    end = np.zeros(rig.J, dtype=bool)
    for j in reversed(rig.order):
        name = names[j] if names is not None else None
        if name and _END_RE.fullmatch(re.sub(r"[\s_.\-]", "", str(name))):
            end[j] = all(end[c] for c in rig.children[j])
    return end


def structural_bones(rig_or_parents, positions=None, names=None):
    """Bones from the hierarchy and the rest positions alone.

    The legs and the arms are the two largest pairs of sibling chains that
    mirror each other (same shape, lengths within 25%, at least 3 joints);
    the legs are the pair nearer the root of the hierarchy (every rig known
    hangs the chest below the pelvis). The hips is where the legs' and the
    arms' branches meet; the spine runs from it to the arms' branch point, the
    neck and head continue from there (the head is where that chain ends or
    forks into eyes and jaw). Along a limb, the upper and lower bone are the
    two consecutive bones that are longest and most in line (cos^2-weighted:
    a clavicle or a pelvic offset bends away from the limb), the hand or foot
    no later than where the chain fans out into fingers or toes. Left and
    right come from the facing: the toes point forward, ``left = up x
    forward`` with up from the hips to the head.

    Parameters
    ----------
    rig_or_parents : (J,) int or _Rig
    positions : (J, 3) float
        Rest positions (required unless a ``_Rig`` with positions is given).
    names : list of str or None, optional
        Only used to ignore end markers (``Head_End``).

    Returns
    -------
    bones : dict str -> int
    warnings : list of str
    """
    rig = rig_or_parents if isinstance(rig_or_parents, _Rig) else _Rig(rig_or_parents, positions)
    if rig.positions is None:
        return {}, ["no rest positions: the structure cannot be read"]
    P = rig.positions
    J = rig.J
    end = _end_markers(rig, names)
    kids = [[c for c in rig.children[j] if not end[c]] for j in range(J)]
    height = np.zeros(J, dtype=np.int64)
    size = np.zeros(J, dtype=np.int64)
    raw_size = np.zeros(J, dtype=np.int64)
    reach = np.zeros(J)
    for j in reversed(rig.order):
        raw_size[j] = 1 + sum(raw_size[c] for c in rig.children[j])
        if end[j]:
            continue
        height[j] = 1 + max((height[c] for c in kids[j]), default=0)
        size[j] = 1 + sum(size[c] for c in kids[j])
        reach[j] = max((reach[c] + rig.dist(j, c) for c in kids[j]), default=0.0)

    pairs = []
    for p in range(J):
        limbs = [c for c in kids[p] if height[c] >= 3]
        for a, b in combinations(limbs, 2):
            if (abs(height[a] - height[b]) > 1
                    or min(size[a], size[b]) < 0.6 * max(size[a], size[b])):
                continue
            ra, rb = reach[a] + rig.dist(p, a), reach[b] + rig.dist(p, b)
            if min(ra, rb) <= 0 or min(ra, rb) < 0.75 * max(ra, rb):
                continue
            pairs.append((min(ra, rb), p, a, b))

    def inside(pair, other):
        return any(pair[1] == m or rig.is_ancestor(m, pair[1]) for m in other[2:])
    top = [q for q in pairs if not any(inside(q, o) for o in pairs if o is not q)]
    top.sort(key=lambda q: (-q[0], q[1]))
    if len(top) < 2:
        return {}, ["structure: no two mirrored pairs of limb chains (legs and arms) found"]
    legs, arms = top[0], top[1]
    if (rig.depth[arms[1]], -arms[0]) < (rig.depth[legs[1]], -legs[0]):
        legs, arms = arms, legs
    hips = rig.lca([legs[1], arms[1]])
    if hips is None:
        return {}, ["structure: the legs and the arms are in different trees"]
    bones: dict[str, int] = {"hips": hips}
    chest = arms[1]
    spine = ([j for j in rig.path_down(hips, chest)] + [chest]) if chest != hips else []
    spine = [j for j in spine if not rig.coincident(j, hips)] or spine
    for bone, j in zip(_spine_bones(len(spine)), _spine_pick(spine)):
        bones[bone] = j
    rest = [c for c in kids[chest] if c not in arms[2:]]
    head = None
    if rest:
        j = max(rest, key=lambda c: (reach[c] + rig.dist(chest, c), -c))
        neck_chain = [j]
        while len(kids[j]) == 1:
            j = kids[j][0]
            neck_chain.append(j)
        head = neck_chain[-1]
        bones["head"] = head
        if len(neck_chain) >= 2:
            bones["neck"] = neck_chain[0]

    def follow(j):
        # Where a foot fans out into toes, the middle toe carries the foot's
        # direction (Daz: toe3 of five); elsewhere the longest branch goes on.
        fan = [c for c in kids[j] if raw_size[c] >= 2]
        if len(fan) >= 3:
            centre = P[fan].mean(axis=0)
            return min(fan, key=lambda c: (float(np.linalg.norm(P[c] - centre)), c))
        return max(kids[j], key=lambda c: (reach[c] + rig.dist(j, c), -c))

    def limb(root, is_leg):
        seq, j = [root], root
        while kids[j]:
            j = follow(j)
            seq.append(j)
        pts = [seq[0]]
        for j in seq[1:]:
            if not rig.coincident(j, pts[-1]):
                pts.append(j)
        fan = next((k for k, j in enumerate(pts)
                    if sum(1 for c in rig.children[j] if raw_size[c] >= 2) >= 2), len(pts) - 1)
        best, best_i = -1.0, None
        for i in range(len(pts) - 2):
            if i + 2 > fan:
                break
            v1, v2 = P[pts[i + 1]] - P[pts[i]], P[pts[i + 2]] - P[pts[i + 1]]
            n1, n2 = np.linalg.norm(v1), np.linalg.norm(v2)
            if n1 == 0 or n2 == 0:
                continue
            score = (n1 + n2) * max(float(v1 @ v2) / (n1 * n2), 0.0) ** 2
            if score > best:
                best, best_i = score, i
        if best_i is None:
            return None
        i = best_i
        if is_leg:
            return {"UpperLeg": pts[i], "LowerLeg": pts[i + 1], "Foot": pts[i + 2],
                    "Toes": pts[i + 3] if i + 3 < len(pts) else None}
        return {"Shoulder": pts[i - 1] if i >= 1 else None, "UpperArm": pts[i],
                "LowerArm": pts[i + 1], "Hand": pts[i + 2]}

    leg_chains = [limb(r, True) for r in legs[2:]]
    arm_chains = [limb(r, False) for r in arms[2:]]
    warnings = []
    if any(c is None for c in leg_chains):
        return bones, warnings + ["structure: a leg chain has fewer than 3 joints"]
    top_joint = head if head is not None else chest
    up = P[top_joint] - P[hips]
    toes = [(c["Foot"], c["Toes"]) for c in leg_chains if c["Toes"] is not None]
    fwd = np.zeros(3)
    if np.linalg.norm(up) > 0:
        up = up / np.linalg.norm(up)
        for f, t in toes:
            d = P[t] - P[f]
            fwd += d - (d @ up) * up
    if len(toes) < 2 or np.linalg.norm(fwd) <= rig.tol:
        return bones, warnings + ["structure: no toes to tell forward, so left and right are "
                                  "unknown: limbs left unmapped"]
    left = np.cross(up, fwd / np.linalg.norm(fwd))

    def assign(chains, key):
        if any(c is None for c in chains):
            warnings.append("structure: an arm chain has fewer than 3 joints")
            return
        a, b = chains
        if (P[a[key]] - P[b[key]]) @ left < 0:
            a, b = b, a
        for side, c in (("left", a), ("right", b)):
            for part, j in c.items():
                if j is not None:
                    bones[side + part] = j
    assign(leg_chains, "UpperLeg")
    assign(arm_chains, "UpperArm")
    return bones, warnings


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
    rig = _Rig(parents, positions)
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
            canonical = _canonical_bone(str(bone), vrm1)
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


# --------------------------------------------------------------------------- the body's frame

def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return None if n <= 1e-12 else v / n


def body_frame(positions, hmap: HumanoidMap) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body's up, forward and left directions, in the positions' frame.

    Up runs from the middle of the feet to the head; without both, from the
    hips (else the middle of the upper legs, else of the feet) to the head
    (else the neck, upper chest, chest or spine). Left runs
    from the right limbs to the left ones (upper legs and upper arms, else
    shoulders, each pair's direction averaged), made orthogonal to up, and
    ``forward = left x up`` (right-handed: standing Y-up with the left hand at
    +X faces +Z). When left and right are unknown, forward is where the toes
    point and ``left = up x forward``. Names that put the toes behind the
    body (a mirrored rig, or left and right swapped) are an error.

    Parameters
    ----------
    positions : (J, 3) float
    hmap : HumanoidMap

    Returns
    -------
    up, forward, left : (3,) float
        Orthonormal unit vectors.

    Raises
    ------
    MotionlapError
        When the map has no head or spine above the hips, or neither sided
        limbs nor toes.
    """
    P = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    b = hmap.bones

    def mean(*bones):
        js = [b[x] for x in bones if x in b]
        return P[js].mean(axis=0) if len(js) == len(bones) else None

    # Feet to head is the standing direction; the hips sit behind or ahead of
    # it when the spine curves (VALID avatars: 7 degrees), so they come second.
    top = next((P[b[x]] for x in ("head", "neck", "upperChest", "chest", "spine") if x in b), None)
    base = next((m for m in (mean("leftFoot", "rightFoot") if "head" in b else None,
                             P[b["hips"]] if "hips" in b else None,
                             mean("leftUpperLeg", "rightUpperLeg"), mean("leftFoot", "rightFoot"))
                 if m is not None), None)
    up = None if top is None or base is None else _unit(top - base)
    if up is None:
        raise MotionlapError("body frame: cannot tell up: the map needs the hips (or the legs) "
                             "and a head, neck or spine above them "
                             f"(found: {', '.join(sorted(b)) or 'nothing'})")

    def flat(v):
        return v - (v @ up) * up

    lefts = []
    for pair in (("leftUpperLeg", "rightUpperLeg"), ("leftUpperArm", "rightUpperArm")):
        if all(x in b for x in pair):
            lefts.append(_unit(flat(P[b[pair[0]]] - P[b[pair[1]]])))
    if not any(v is not None for v in lefts) and "leftShoulder" in b and "rightShoulder" in b:
        lefts.append(_unit(flat(P[b["leftShoulder"]] - P[b["rightShoulder"]])))
    lefts = [v for v in lefts if v is not None]
    left = _unit(np.sum(lefts, axis=0)) if lefts else None

    toes = [flat(P[b[s + "Toes"]] - P[b[s + "Foot"]]) for s in _SIDES
            if s + "Toes" in b and s + "Foot" in b]
    toes_fwd = _unit(np.sum(toes, axis=0)) if toes else None

    if left is not None:
        forward = _unit(np.cross(left, up))
        if toes_fwd is not None and forward @ toes_fwd < -0.5:
            raise MotionlapError(
                "body frame: the toes point backwards for these left/right names (a mirrored "
                "rig, or left and right swapped): cannot tell which way the body faces")
    elif toes_fwd is not None:
        forward = toes_fwd
    else:
        raise MotionlapError("body frame: cannot tell left from right: the map has no left/right "
                             "pair of legs, arms or shoulders and no toes")
    left = np.cross(up, forward)
    return up, forward, left


def rest_pose_kind(positions, hmap: HumanoidMap, up) -> tuple[str, float]:
    """T-pose, A-pose or other, from the upper arms' angle below the horizontal.

    Parameters
    ----------
    positions : (J, 3) float
    hmap : HumanoidMap
    up : (3,) float
        The body's up (:func:`body_frame`).

    Returns
    -------
    kind : str
        ``"T"`` within :data:`T_POSE_MAX_DEGREES` of the horizontal, ``"A"``
        within :data:`A_POSE_DEGREES` below it, ``"other"`` otherwise.
    angle : float
        Degrees below the horizontal of the shoulder->elbow direction
        (upperArm -> lowerArm joints), averaged over the sides found;
        negative when the arms point up.

    Raises
    ------
    MotionlapError
        When the map has no upper and lower arm on either side.
    """
    P = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    u = _unit(np.asarray(up, dtype=np.float64).reshape(3))
    if u is None:
        raise MotionlapError("rest pose: the up vector is zero")
    angles = []
    for side in _SIDES:
        a, e = hmap.bones.get(side + "UpperArm"), hmap.bones.get(side + "LowerArm")
        if a is None or e is None:
            continue
        v = _unit(P[e] - P[a])
        if v is not None:
            angles.append(float(np.degrees(np.arcsin(np.clip(-(v @ u), -1.0, 1.0)))))
    if not angles:
        raise MotionlapError("rest pose: the map has no upper and lower arm to measure")
    angle = float(np.mean(angles))
    if abs(angle) <= T_POSE_MAX_DEGREES:
        kind = "T"
    elif A_POSE_DEGREES[0] <= angle <= A_POSE_DEGREES[1]:
        kind = "A"
    else:
        kind = "other"
    return kind, angle
