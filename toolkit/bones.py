"""The human-bone vocabulary of the whole house: VRM's humanoid bone names, the ones a
retargeter needs, the CMU names the core uses, and the map from bones to a skeleton's joints.

:mod:`motionlap.toolkit.humanoid` finds that map for a skeleton of any naming;
every other module that needs "the left foot" or "the hands" asks here.
"""
from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field

from .errors import MotionlapError


FINGERS = ("Thumb", "Index", "Middle", "Ring", "Little")
SEGMENTS = ("Proximal", "Intermediate", "Distal")
SIDES = ("left", "right")
LIMB_PARTS = ("Shoulder", "UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot", "Toes")

#: The canonical bone names: VRM 0.x humanoid bones.
HUMAN_BONES: tuple[str, ...] = (
    ("hips", "spine", "chest", "upperChest", "neck", "head", "leftEye", "rightEye", "jaw")
    + tuple(side + part for side in SIDES for part in LIMB_PARTS)
    + tuple(side + finger + seg for side in SIDES for finger in FINGERS for seg in SEGMENTS))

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
        for finger in FINGERS:
            for k, seg in enumerate(SEGMENTS):
                out[side + finger + seg] = f"{Side}Hand{mixamo_finger[finger]}{k + 1}"
        out[side + "ThumbProximal"] = Side[0] + "Thumb"
    return out


#: Canonical bone -> the CMU MotionBuilder joint name the retargeting core uses.
CORE_NAMES: dict[str, str] = _core_names()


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
        canonical = canonical_bone(bone, vrm1=bone.endswith("ThumbMetacarpal"))
        if canonical is None:
            raise KeyError(f"{bone!r} is not a humanoid bone name (see HUMAN_BONES)")
        return self.bones.get(canonical)

    def require(self, bones=REQUIRED_BONES, names=None) -> None:
        """Raise :class:`MotionlapError` naming the bones of ``bones`` that are missing."""
        missing = [b for b in bones if b not in self.bones]
        if missing:
            found = ", ".join(f"{b}={joint_label(names, j)}" for b, j in self._ordered()) or "none"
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
            "bones": {b: joint_label(names, j, counts) for b, j in self._ordered()},
            "how": {b: self.how[b] for b, _ in self._ordered()},
            "unmatched": [joint_label(names, j, counts) for j in range(len(names))
                          if j not in used],
            "warnings": list(self.warnings),
        }

    def _ordered(self):
        return [(b, self.bones[b]) for b in HUMAN_BONES if b in self.bones]


def joint_label(names, j: int, counts=None) -> str:
    if names is None:
        return f"#{j}"
    name = names[j]
    if not name:
        return f"#{j}"
    if (counts[name] if counts is not None else sum(1 for n in names if n == name)) > 1:
        return f"{name} (#{j})"
    return str(name)


def canonical_bone(bone: str, vrm1: bool) -> str | None:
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


# ------------------------------------------------------------------ the CMU names' own tables
#: Limb names of the CMU MotionBuilder-friendly release and their 3dsMax-friendly
#: counterparts (and back). Only names that cannot mean another bone are listed:
#: "LeftShoulder" is the clavicle in one and the upper arm in the other, so it is
#: never translated.
JOINT_SYNONYMS = {
    "UpLeg": ("Hip", "Thigh"), "Leg": ("Knee", "Shin"), "Foot": ("Ankle",),
    "ToeBase": ("Toe",), "Arm": ("UpperArm",), "ForeArm": ("Elbow",), "Hand": ("Wrist",),
    "Hip": ("UpLeg",), "Knee": ("Leg",), "Ankle": ("Foot",), "Toe": ("ToeBase",),
    "Elbow": ("ForeArm",), "Wrist": ("Hand",),
}


#: The foot joints of the CMU-style namings (MotionBuilder, 3dsMax, ASF), by side: the
#: contacts find feet by these first, then through the human-bone map.
FOOT_PATTERNS = {
    "left": [r"^left_?toe_?base$", r"^left_?toe$", r"^left_?foot$", r"^left_?ankle$",
             r"^l_?toe", r"^l_?foot$", r"^l_?ankle$", r"^lfoot$", r"^ltoe"],
    "right": [r"^right_?toe_?base$", r"^right_?toe$", r"^right_?foot$", r"^right_?ankle$",
              r"^r_?toe", r"^r_?foot$", r"^r_?ankle$", r"^rfoot$", r"^rtoe"],
}
#: The joints of the retargeting core (on :data:`CORE_NAMES`) a hand may touch, and the hands.
HANDS = (CORE_NAMES["leftHand"], CORE_NAMES["rightHand"])
TOUCHED_BODY_PARTS = tuple(CORE_NAMES[b] for b in (
    "hips", "spine", "chest", "head", "leftUpperLeg", "rightUpperLeg"))
