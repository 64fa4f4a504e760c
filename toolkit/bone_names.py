"""Joint names read as human bones: the schemes people name joints in (CMU, Mixamo, UE,
Blender, Daz, VRoid, MakeHuman...), split into side, part and finger
(:func:`parse_name`), and which scheme a skeleton uses (:func:`detect_scheme`)."""
from __future__ import annotations

import re
from dataclasses import dataclass

from .bones import FINGERS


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


def name_kinds(parsed: _Name) -> set[str]:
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
        out.add("finger:" + FINGERS[int(m.group(1)) - 1])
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
