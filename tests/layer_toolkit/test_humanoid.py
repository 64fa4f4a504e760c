"""Which joint is which human bone (motionlap.toolkit.humanoid): every naming scheme on a synthetic
body, chain validation, the VRM map's precedence, the structural fallback on unnamed rigs in
any orientation, the body's frame and T/A rest poses; then every shared CMU clip, the CMU ASF
skeletons and every shared rigged character."""
from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from helpers import shared_path

from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.humanoid import (CORE_NAMES, HUMAN_BONES, REQUIRED_BONES, HumanoidMap,
                                        body_frame, detect_scheme, humanoid_map, pair_joints,
                                        parse_name, rest_pose_kind, skeleton_map, structural_bones)
from motionlap.toolkit.skeleton import Skeleton

# --------------------------------------------------------------------------- a synthetic body

# role: (parents to try in order, position of the left one; the right one mirrors x).
# Y up, facing +Z, left hand at +X, T-pose, about 1.8 units tall.
CENTRAL = [
    ("root", [], (0.0, 0.0, 0.0)),
    ("hips", ["root"], (0.0, 1.0, 0.0)),
    ("spine0", ["hips"], (0.0, 1.0, 0.0)),          # CMU LowerBack: on the hips
    ("spine1", ["spine0", "hips"], (0.0, 1.1, 0.0)),
    ("spine2", ["spine1"], (0.0, 1.25, 0.0)),
    ("spine3", ["spine2"], (0.0, 1.36, 0.0)),
    ("neck0", ["spine3", "spine2", "spine1"], (0.0, 1.45, 0.0)),
    ("neck1", ["neck0"], (0.0, 1.52, 0.0)),
    ("head", ["neck1", "neck0", "spine3", "spine2", "spine1"], (0.0, 1.6, 0.02)),
    ("head_end", ["head"], (0.0, 1.8, 0.02)),
]
SIDED = [
    ("clav", ["spine3", "spine2", "spine1"], (0.03, 1.42, 0.0)),
    ("uarm", ["clav", "spine3", "spine2", "spine1"], (0.17, 1.42, 0.0)),
    ("larm", ["uarm"], (0.45, 1.42, -0.01)),
    ("hand", ["larm"], (0.70, 1.42, 0.0)),
    ("hand2", ["hand"], (0.76, 1.42, 0.0)),
    ("index1", ["hand2", "hand"], (0.80, 1.42, 0.02)),
    ("index2", ["index1"], (0.83, 1.42, 0.02)),
    ("index3", ["index2"], (0.86, 1.42, 0.02)),
    ("thumb1", ["hand"], (0.72, 1.41, 0.04)),
    ("thumb2", ["thumb1"], (0.74, 1.40, 0.06)),
    ("thumb3", ["thumb2"], (0.76, 1.39, 0.08)),
    ("hipj", ["hips"], (0.0, 1.0, 0.0)),             # CMU LHipJoint: on the hips
    ("uleg", ["hipj", "hips"], (0.10, 0.95, 0.0)),
    ("lleg", ["uleg"], (0.10, 0.52, 0.01)),
    ("foot", ["lleg"], (0.10, 0.08, 0.0)),
    ("toes", ["foot"], (0.10, 0.02, 0.12)),
    ("toes_end", ["toes"], (0.10, 0.02, 0.18)),
]
ARM_ROLES = {"larm", "hand", "hand2", "index1", "index2", "index3", "thumb1", "thumb2", "thumb3"}
SIDE_WORDS = {"left": {"Side": "Left", "side": "left", "S": "L", "s": "l"},
              "right": {"Side": "Right", "side": "right", "S": "R", "s": "r"}}
LIMB_BONES = {"clav": "Shoulder", "uarm": "UpperArm", "larm": "LowerArm", "hand": "Hand",
              "uleg": "UpperLeg", "lleg": "LowerLeg", "foot": "Foot", "toes": "Toes",
              "thumb1": "ThumbProximal", "thumb2": "ThumbIntermediate", "thumb3": "ThumbDistal",
              "index1": "IndexProximal", "index2": "IndexIntermediate", "index3": "IndexDistal"}


def rot_z(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])


def rot_y(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1.0, 0], [-np.sin(a), 0, np.cos(a)]])


def rot_x(deg):
    a = np.radians(deg)
    return np.array([[1.0, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def build(scheme: dict, arm_down: float = 0.0, parent_override=None, extras=()):
    """A body named by ``scheme`` (role -> name pattern; roles absent are left out).

    Returns names, parents, positions (J, 3) and the role key of every joint
    (``"hips"``, ``"left.uarm"``...). Sided patterns use {Side} {side} {S} {s};
    a pattern None leaves the joint unnamed.
    ``extras``: (key, name pattern, parent key, left position) joints added
    after the body (a pattern with a side placeholder makes one per side).
    """
    parent_override = parent_override or {}
    keys, names, parent_keys, pos = [], [], [], []
    for role, parents, p in CENTRAL:
        if role in scheme:
            par = parent_override.get(role, next((q for q in parents if q in scheme), None))
            keys.append(role)
            names.append(scheme[role])
            parent_keys.append(par)
            pos.append(np.array(p))
    for side, words in SIDE_WORDS.items():
        s = 1.0 if side == "left" else -1.0
        shoulder = np.array([0.17 * s, 1.42, 0.0])
        for role, parents, p in SIDED:
            if role not in scheme:
                continue
            par = parent_override.get(role, next((q for q in parents if q in scheme), None))
            if par is not None and any(par == r for r, _, _ in SIDED):
                par = f"{side}.{par}"
            q = np.array([p[0] * s, p[1], p[2]])
            if role in ARM_ROLES and arm_down:
                q = shoulder + rot_z(-s * arm_down) @ (q - shoulder)
            keys.append(f"{side}.{role}")
            names.append(None if scheme[role] is None else scheme[role].format(**words))
            parent_keys.append(par)
            pos.append(q)
    for key, pattern, parent, p in extras:
        for side in (("left", "right") if "{" in pattern else (None,)):
            s = -1.0 if side == "right" else 1.0
            keys.append(f"{side}.{key}" if side else key)
            names.append(pattern.format(**SIDE_WORDS[side]) if side else pattern)
            parent_keys.append(parent.format(side=side) if parent else None)
            pos.append(np.array([p[0] * s, p[1], p[2]]))
    index = {k: i for i, k in enumerate(keys)}
    parents = np.array([index[k] if k is not None else -1 for k in parent_keys])
    return names, parents, np.array(pos), keys


def expected(keys, names, central=None):
    """canonical bone -> joint name for a body: the limbs by role, the centre as given."""
    out = {}
    by_key = dict(zip(keys, names))
    if central is None:
        central = {"hips": "hips", "neck": "neck0", "head": "head"}
        spine = [r for r in ("spine1", "spine2", "spine3") if r in by_key]
        central.update(zip(("spine", "chest", "upperChest"), spine))
    for bone, role in central.items():
        if role in by_key:
            out[bone] = by_key[role]
    for key, name in by_key.items():
        if "." in key:
            side, role = key.split(".")
            if role in LIMB_BONES:
                out[side + LIMB_BONES[role]] = name
    return out


def permuted(names, parents, positions, seed=3):
    """The same skeleton with its joints in a random order (children before parents).

    Returns the permuted names, parents, positions and ``perm``: new joint k is old ``perm[k]``.
    """
    perm = np.random.default_rng(seed).permutation(len(names))
    inv = np.argsort(perm)
    new_parents = np.array([inv[parents[j]] if parents[j] >= 0 else -1 for j in perm])
    return [names[j] for j in perm], new_parents, positions[perm], perm


FINGERS3 = {"thumb1": "{Side}HandThumb1", "thumb2": "{Side}HandThumb2",
            "thumb3": "{Side}HandThumb3", "index1": "{Side}HandIndex1",
            "index2": "{Side}HandIndex2", "index3": "{Side}HandIndex3"}

SCHEMES = {
    "cmu-motionbuilder": {
        "hips": "Hips", "hipj": "{S}HipJoint", "uleg": "{Side}UpLeg", "lleg": "{Side}Leg",
        "foot": "{Side}Foot", "toes": "{Side}ToeBase", "toes_end": "{Side}ToeBase_End",
        "spine0": "LowerBack", "spine1": "Spine", "spine2": "Spine1", "neck0": "Neck",
        "neck1": "Neck1", "head": "Head", "head_end": "Head_End", "clav": "{Side}Shoulder",
        "uarm": "{Side}Arm", "larm": "{Side}ForeArm", "hand": "{Side}Hand",
        "hand2": "{Side}FingerBase", "index1": "{Side}HandIndex1", "thumb1": "{S}Thumb"},
    "cmu-3dsmax": {
        "hips": "Hips", "hipj": "{S}HipJoint", "uleg": "{Side}Hip", "lleg": "{Side}Knee",
        "foot": "{Side}Ankle", "toes": "{Side}Toe", "toes_end": "{Side}Toe_End",
        "spine0": "lowerback", "spine1": "Chest", "spine2": "Chest2", "neck0": "lowerneck",
        "neck1": "Neck", "head": "Head", "clav": "{Side}Collar", "uarm": "{Side}Shoulder",
        "larm": "{Side}Elbow", "hand": "{Side}Wrist", "hand2": "{s}hand", "index1": "{S}Fingers",
        "thumb1": "{S}Thumb"},
    "daz": {
        "hips": "hip", "spine1": "abdomen", "spine2": "chest", "neck0": "neck", "head": "head",
        "clav": "{s}Collar", "uarm": "{s}Shldr", "larm": "{s}ForeArm", "hand": "{s}Hand",
        "uleg": "{s}Thigh", "lleg": "{s}Shin", "foot": "{s}Foot", "toes": "{s}Toe",
        "thumb1": "{s}Thumb1", "thumb2": "{s}Thumb2", "thumb3": "{s}Thumb3",
        "index1": "{s}Index1", "index2": "{s}Index2", "index3": "{s}Index3"},
    "cmu-asf": {
        "hips": "root", "hipj": "{s}hipjoint", "uleg": "{s}femur", "lleg": "{s}tibia",
        "foot": "{s}foot", "toes": "{s}toes", "spine0": "lowerback", "spine1": "upperback",
        "spine2": "thorax", "neck0": "lowerneck", "neck1": "upperneck", "head": "head",
        "clav": "{s}clavicle", "uarm": "{s}humerus", "larm": "{s}radius", "hand": "{s}wrist",
        "hand2": "{s}hand", "index1": "{s}fingers", "thumb1": "{s}thumb"},
    "mixamo": {
        "hips": "mixamorig:Hips", "spine1": "mixamorig:Spine", "spine2": "mixamorig:Spine1",
        "spine3": "mixamorig:Spine2", "neck0": "mixamorig:Neck", "head": "mixamorig:Head",
        "head_end": "mixamorig:HeadTop_End", "clav": "mixamorig:{Side}Shoulder",
        "uarm": "mixamorig:{Side}Arm", "larm": "mixamorig:{Side}ForeArm",
        "hand": "mixamorig:{Side}Hand", "uleg": "mixamorig:{Side}UpLeg",
        "lleg": "mixamorig:{Side}Leg", "foot": "mixamorig:{Side}Foot",
        "toes": "mixamorig:{Side}ToeBase", "toes_end": "mixamorig:{Side}Toe_End",
        **{k: "mixamorig:" + v for k, v in FINGERS3.items()}},
    "unreal": {
        "root": "root", "hips": "pelvis", "spine1": "spine_01", "spine2": "spine_02",
        "spine3": "spine_03", "neck0": "neck_01", "head": "head", "clav": "clavicle_{s}",
        "uarm": "upperarm_{s}", "larm": "lowerarm_{s}", "hand": "hand_{s}",
        "thumb1": "thumb_01_{s}", "thumb2": "thumb_02_{s}", "thumb3": "thumb_03_{s}",
        "index1": "index_01_{s}", "index2": "index_02_{s}", "index3": "index_03_{s}",
        "uleg": "thigh_{s}", "lleg": "calf_{s}", "foot": "foot_{s}", "toes": "ball_{s}"},
    "blender": {
        "root": "Bone", "hips": "Hips", "spine1": "Abdomen", "spine2": "Torso", "neck0": "Neck",
        "head": "Head", "clav": "Shoulder.{S}", "uarm": "UpperArm.{S}", "larm": "LowerArm.{S}",
        "hand": "Palm1.{S}", "uleg": "UpperLeg.{S}", "lleg": "LowerLeg.{S}",
        "foot": "Foot.{S}"},
    "kaykit": {
        "root": "root", "hips": "hips", "spine1": "spine", "spine2": "chest", "head": "head",
        "uarm": "upperarm.{s}", "larm": "lowerarm.{s}", "hand": "wrist.{s}",
        "hand2": "hand.{s}", "uleg": "upperleg.{s}", "lleg": "lowerleg.{s}",
        "foot": "foot.{s}", "toes": "toes.{s}"},
    "vrm-spaced": {
        "hips": "Hips", "spine1": "Spine", "spine2": "Chest", "neck0": "Neck", "head": "Head",
        "head_end": "Head_End", "clav": "{Side} shoulder", "uarm": "{Side} arm",
        "larm": "{Side} elbow", "hand": "{Side} wrist", "thumb1": "Thumb0_{S}",
        "thumb2": "Thumb1_{S}", "thumb3": "Thumb2_{S}", "index1": "IndexFinger1_{S}",
        "index2": "IndexFinger2_{S}", "index3": "IndexFinger3_{S}", "uleg": "{Side} leg",
        "lleg": "{Side} knee", "foot": "{Side} ankle", "toes": "{Side} toe"},
    "vroid": {
        "hips": "J_Bip_C_Hips", "spine1": "J_Bip_C_Spine", "spine2": "J_Bip_C_Chest",
        "spine3": "J_Bip_C_UpperChest", "neck0": "J_Bip_C_Neck", "head": "J_Bip_C_Head",
        "clav": "J_Bip_{S}_Shoulder", "uarm": "J_Bip_{S}_UpperArm",
        "larm": "J_Bip_{S}_LowerArm", "hand": "J_Bip_{S}_Hand", "thumb1": "J_Bip_{S}_Thumb1",
        "thumb2": "J_Bip_{S}_Thumb2", "thumb3": "J_Bip_{S}_Thumb3",
        "index1": "J_Bip_{S}_Index1", "index2": "J_Bip_{S}_Index2",
        "index3": "J_Bip_{S}_Index3", "uleg": "J_Bip_{S}_UpperLeg",
        "lleg": "J_Bip_{S}_LowerLeg", "foot": "J_Bip_{S}_Foot", "toes": "J_Bip_{S}_ToeBase"},
    "generic": {
        "hips": "Bip01 Pelvis", "spine1": "Bip01 Spine", "spine2": "Bip01 Spine1",
        "neck0": "Bip01 Neck", "head": "Bip01 Head", "clav": "Bip01 {S} Clavicle",
        "uarm": "Bip01 {S} UpperArm", "larm": "Bip01 {S} Forearm", "hand": "Bip01 {S} Hand",
        "uleg": "Bip01 {S} Thigh", "lleg": "Bip01 {S} Calf", "foot": "Bip01 {S} Foot",
        "toes": "Bip01 {S} Toe0"},
}
#: More generic spellings: prefixes and suffixes of the side, with _ - . and space.
GENERIC_MIX = {
    "hips": "pelvis", "spine1": "spine", "spine2": "chest", "neck0": "neck", "head": "head",
    "clav": "{s}_collar", "uarm": "{S}_upperarm", "larm": "elbow-{s}", "hand": "wrist.{S}",
    "uleg": "{side}Thigh", "lleg": "shin_{S}", "foot": "{Side} Ankle", "toes": "toe_{s}"}


@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_every_scheme_gives_the_full_map(scheme):
    names, parents, P, keys = build(SCHEMES[scheme])
    h = humanoid_map(names, parents, P)
    rep = h.report(names)
    assert rep["bones"] == expected(keys, names)
    assert rep["scheme"] == scheme
    assert set(h.how.values()) == {f"name:{scheme}"}
    # parents after children (glTF skins): the same map
    n2, p2, P2, perm = permuted(names, parents, P)
    h2 = humanoid_map(n2, p2, P2)
    assert {b: int(perm[j]) for b, j in h2.bones.items()} == {b: j for b, j in h.bones.items()}


def test_generic_spellings_of_sides_and_separators():
    names, parents, P, keys = build(GENERIC_MIX)
    h = humanoid_map(names, parents, P)
    assert h.report(names)["bones"] == expected(keys, names)


def test_cmu_motionbuilder_map_uses_the_core_names():
    names, parents, P, _ = build(SCHEMES["cmu-motionbuilder"])
    h = humanoid_map(names, parents, P)
    bones = h.report(names)["bones"]
    assert bones == {b: CORE_NAMES[b] for b in bones}
    # the zero-offset joints are not bones: LowerBack sits on the hips, LHipJoint too
    assert {"LowerBack", "LHipJoint", "RHipJoint", "Neck1", "LeftFingerBase"} <= \
        set(h.report(names)["unmatched"])


def test_constants():
    assert len(HUMAN_BONES) == len(set(HUMAN_BONES)) == 55
    assert set(CORE_NAMES) == set(HUMAN_BONES)
    assert CORE_NAMES["chest"] == "Spine1" and CORE_NAMES["leftUpperArm"] == "LeftArm"
    assert CORE_NAMES["leftThumbProximal"] == "LThumb"
    assert CORE_NAMES["rightIndexProximal"] == "RightHandIndex1"
    assert set(REQUIRED_BONES) <= set(HUMAN_BONES)


@pytest.mark.parametrize("prefix", ["mixamorig:", "mixamorig1_", "mixamorig_", "mixamorig1:",
                                    "Armature|mixamorig:", "Armature|", ""])
def test_mixamo_prefixes(prefix):
    plain = {k: v.replace("mixamorig:", "") for k, v in SCHEMES["mixamo"].items()}
    names, parents, P, keys = build({k: prefix + v for k, v in plain.items()})
    h = humanoid_map(names, parents, P)
    assert h.report(names)["bones"] == expected(keys, names)
    assert h.scheme == "mixamo"


@pytest.mark.parametrize("name, side, core", [
    ("mixamorig:LeftUpLeg", "left", "upleg"), ("mixamorig1_RightHandThumb1", "right",
                                               "handthumb1"),
    ("Armature|Hips", None, "hips"), ("J_Bip_L_UpperArm", "left", "upperarm"),
    ("J_Bip_C_Chest", None, "chest"), ("upperarm.l", "left", "upperarm"),
    ("UpperArm.L", "left", "upperarm"), ("thigh_L", "left", "thigh"), ("calf.r", "right", "calf"),
    ("Left knee", "left", "knee"), ("LThumb", "left", "thumb"), ("RHipJoint", "right", "hipjoint"),
    ("lfemur", "left", "femur"), ("rclavicle", "right", "clavicle"), ("lShldr", "left", "shldr"),
    ("lowerback", None, "lowerback"), ("lowerneck", None, "lowerneck"), ("root", None, "root"),
    ("leftupleg", "left", "upleg"), ("Bip01 L Thigh", "left", "thigh"),
    ("spine_01", None, "spine01"), ("IndexFinger1_R", "right", "indexfinger1"),
    ("finger2-1.l", "left", "finger21"), ("ring1", None, "ring1"), ("LEFT-FOOT", "left", "foot"),
    ("l_toe", "left", "toe"), ("DEF-upper_arm.R", "right", "upperarm"),
])
def test_parse_name(name, side, core):
    p = parse_name(name)
    assert (p.side, p.core) == (side, core)


def test_helpers_and_end_markers_are_never_bones():
    assert parse_name("__Clavicle_L").helper
    names, parents, P, keys = build(SCHEMES["mixamo"])
    h = humanoid_map(names, parents, P)
    unmatched = h.report(names)["unmatched"]
    assert "mixamorig:HeadTop_End" in unmatched and "mixamorig:LeftToe_End" in unmatched


def test_shoulder_is_the_clavicle_or_the_upper_arm_by_what_follows():
    mb = humanoid_map(*build(SCHEMES["cmu-motionbuilder"])[:3])
    mx = humanoid_map(*build(SCHEMES["cmu-3dsmax"])[:3])
    names_mb = build(SCHEMES["cmu-motionbuilder"])[0]
    names_mx = build(SCHEMES["cmu-3dsmax"])[0]
    assert names_mb[mb.bones["leftShoulder"]] == "LeftShoulder"
    assert names_mx[mx.bones["leftUpperArm"]] == "LeftShoulder"
    # without a collar, a 3dsMax "LeftShoulder" is still the upper arm (an elbow follows)
    scheme = {k: v for k, v in SCHEMES["cmu-3dsmax"].items() if k != "clav"}
    names, parents, P, _ = build(scheme)
    h = humanoid_map(names, parents, P)
    assert names[h.bones["leftUpperArm"]] == "LeftShoulder" and "leftShoulder" not in h.bones


def test_leg_is_the_thigh_or_the_shin_by_what_follows():
    for scheme, bone in (("vrm-spaced", "leftUpperLeg"), ("mixamo", "leftLowerLeg")):
        names, parents, P, _ = build(SCHEMES[scheme])
        h = humanoid_map(names, parents, P)
        assert names[h.bones[bone]].replace("mixamorig:", "") in ("Left leg", "LeftLeg")


def test_the_hand_is_the_wrist_joint():
    names, parents, P, _ = build(SCHEMES["kaykit"])
    h = humanoid_map(names, parents, P)
    assert names[h.bones["leftHand"]] == "wrist.l"
    assert "hand.l" in h.report(names)["unmatched"]


DECOYS = [("ikroot", "IK_root", "root", (0.0, 0.0, 0.0)),
          ("decoy", "Foot.{S}", "root", (0.10, 0.08, -0.05)),
          ("pole", "PoleTarget.{S}", "root", (0.12, 0.5, 0.6))]


def test_chain_validation_rejects_a_decoy_foot():
    names, parents, P, keys = build(SCHEMES["blender"], extras=DECOYS)
    assert names.count("Foot.L") == 2
    h = humanoid_map(names, parents, P)
    assert keys[h.bones["leftFoot"]] == "left.foot"
    assert keys[h.bones["rightFoot"]] == "right.foot"
    rep = h.report(names)
    assert rep["bones"]["leftFoot"] == f"Foot.L (#{keys.index('left.foot')})"
    assert f"Foot.L (#{keys.index('left.decoy')})" in rep["unmatched"]
    assert not h.warnings


def test_an_ik_parented_foot_beside_the_leg_is_accepted():
    # RobotExpressive: the only Foot.L is parented to the rig's root, where the shin ends
    scheme = {k: v for k, v in SCHEMES["blender"].items() if k != "foot"}
    names, parents, P, keys = build(scheme, extras=DECOYS[1:])
    h = humanoid_map(names, parents, P)
    assert keys[h.bones["leftFoot"]] == "left.decoy"
    assert any("IK-parented" in w for w in h.warnings)
    # far from the end of the shin, it is not a foot
    far = [(k, n, p, (x, y + 1.5, z)) for k, n, p, (x, y, z) in DECOYS[1:]]
    names, parents, P, keys = build(scheme, extras=far)
    assert "leftFoot" not in humanoid_map(names, parents, P).bones


def test_named_hips_off_the_legs_path_is_rejected():
    # MakeHuman: the legs hang from Hips, the spine from Root, Hips and Spine1 are siblings
    scheme = {"root": "Root", "hips": "Hips", "spine1": "Spine1", "spine2": "Spine2",
              "spine3": "Spine3", "neck0": "Neck", "head": "Head", "clav": "Clavicle_{S}",
              "uarm": "UpArm_{S}", "larm": "LoArm_{S}", "hand": "Hand_{S}", "uleg": "UpLeg_{S}",
              "lleg": "LoLeg_{S}", "foot": "Foot_{S}", "toes": "Toe_{S}"}
    names, parents, P, keys = build(scheme, parent_override={"spine1": "root"})
    h = humanoid_map(names, parents, P)
    assert h.scheme == "makehuman"
    assert h.report(names)["bones"] == expected(keys, names, central={
        "hips": "root", "spine": "spine1", "chest": "spine2", "upperChest": "spine3",
        "neck": "neck0", "head": "head"})
    assert any("'Hips'" in w for w in h.warnings)
    # no name for the meeting point at all (RobotExpressive's "Body"): the common ancestor
    names = ["Body" if n == "Root" else n for n in names]
    h = humanoid_map(names, parents, P)
    assert names[h.bones["hips"]] == "Body" and h.how["hips"] == "structure"


def test_a_decoy_named_foot_on_the_spine_is_not_a_foot():
    names, parents, P, keys = build(SCHEMES["mixamo"], extras=[
        ("decoy", "mixamorig:{Side}Foot", "spine2", (0.05, 1.3, 0.1))])
    h = humanoid_map(names, parents, P)
    assert keys[h.bones["leftFoot"]] == "left.foot"


def test_duplicate_and_unnamed_joints_in_the_report():
    names, parents, P, keys = build(SCHEMES["kaykit"])
    names = list(names)
    names[keys.index("root")] = None
    names[keys.index("left.hand2")] = ""
    rep = humanoid_map(names, parents, P).report(names)
    assert f"#{keys.index('root')}" in rep["unmatched"]
    assert f"#{keys.index('left.hand2')}" in rep["unmatched"]


def test_vrm_map_wins_over_names():
    names, parents, P, keys = build(SCHEMES["kaykit"])
    hand2 = keys.index("left.hand2")
    h = humanoid_map(names, parents, P, vrm_bones={"leftHand": hand2, "hips": keys.index("hips")})
    assert h.bones["leftHand"] == hand2 and h.how["leftHand"] == "vrm"
    assert h.how["hips"] == "vrm" and h.how["spine"] == "name:kaykit"
    assert h.scheme == "vrm"
    # a joint the VRM map gives to one bone is no other bone's
    wrist = keys.index("left.hand")             # "wrist.l"
    h = humanoid_map(names, parents, P, vrm_bones={"leftLowerArm": wrist})
    assert h.bones["leftLowerArm"] == wrist and "leftHand" not in h.bones
    with pytest.raises(MotionlapError, match="outside"):
        humanoid_map(names, parents, P, vrm_bones={"hips": len(names)})
    h = humanoid_map(names, parents, P, vrm_bones={"tail": 0})
    assert any("tail" in w for w in h.warnings)


def test_vrm_1_thumb_names():
    names, parents, P, keys = build(SCHEMES["mixamo"])
    t1, t2, t3 = (keys.index(f"left.thumb{k}") for k in (1, 2, 3))
    h = humanoid_map([None] * len(names), parents, P, vrm_bones={
        "leftThumbMetacarpal": t1, "leftThumbProximal": t2, "leftThumbDistal": t3})
    assert (h.bones["leftThumbProximal"], h.bones["leftThumbIntermediate"],
            h.bones["leftThumbDistal"]) == (t1, t2, t3)
    assert h.joint_of("leftThumbMetacarpal") == t1
    assert h.joint_of("leftThumbProximal") == t1
    with pytest.raises(KeyError):
        h.joint_of("leftTail")


# --------------------------------------------------------------------------- structure

UNNAMED = {k: None for k in ("hips", "spine1", "spine2", "spine3", "neck0", "head", "clav",
                             "uarm", "larm", "hand", "hand2", "index1", "index2", "index3",
                             "thumb1", "thumb2", "thumb3", "uleg", "lleg", "foot", "toes",
                             "toes_end")}


def roles_of(h, keys):
    return {b: keys[j] for b, j in h.bones.items()}


def expected_roles(keys):
    names = list(keys)
    return expected(keys, names)


# rotations that make the body face +Z, -Z, +X, and stand Z-up facing -Y (Blender)
FACINGS = {"+Z": np.eye(3), "-Z": rot_y(180), "+X": rot_y(90), "Z-up": rot_x(90)}


@pytest.mark.parametrize("facing", sorted(FACINGS))
def test_structure_of_an_unnamed_rig_in_any_orientation(facing):
    _, parents, P, keys = build(UNNAMED)
    R = FACINGS[facing]
    P = P @ R.T * 37.0 + np.array([5.0, -2.0, 1.0])
    h = humanoid_map([None] * len(keys), parents, P)
    assert h.scheme == "structure"
    want = {b: r for b, r in expected_roles(keys).items()
            if not any(f in b for f in ("Thumb", "Index"))}
    assert roles_of(h, keys) == want
    assert set(h.how.values()) == {"structure"}
    up, fwd, left = body_frame(P, h)
    np.testing.assert_allclose(up, R @ [0, 1, 0], atol=0.03)
    np.testing.assert_allclose(fwd, R @ [0, 0, 1], atol=0.03)
    np.testing.assert_allclose(left, R @ [1, 0, 0], atol=0.03)
    # shuffled joint order: the same bones
    n2, p2, P2, perm = permuted([None] * len(keys), parents, P, seed=11)
    h2 = humanoid_map(n2, p2, P2)
    assert {b: int(perm[j]) for b, j in h2.bones.items()} == h.bones


def test_structure_of_a_cesium_like_rig_and_of_cmu_zero_offsets():
    # no clavicles, no fingers (CesiumMan), arms 30 degrees down
    scheme = {k: None for k in ("hips", "spine1", "spine2", "neck0", "head", "uarm", "larm",
                                "hand", "uleg", "lleg", "foot", "toes")}
    _, parents, P, keys = build(scheme, arm_down=30)
    h = humanoid_map([None] * len(keys), parents, P)
    assert roles_of(h, keys) == expected_roles(keys)
    assert rest_pose_kind(P, h, body_frame(P, h)[0])[0] == "A"
    # CMU-like: a hip joint and a lower back on the hips are not bones
    scheme = dict(UNNAMED, hipj=None, spine0=None)
    _, parents, P, keys = build(scheme)
    h = humanoid_map([None] * len(keys), parents, P)
    assert keys[h.bones["spine"]] == "spine1"
    assert keys[h.bones["leftUpperLeg"]] == "left.uleg"


def test_structure_fills_what_names_miss():
    # only the arms are named: the legs and the spine come from the structure
    scheme = dict(UNNAMED, uarm="{Side}Arm", larm="{Side}ForeArm", hand="{Side}Hand")
    names, parents, P, keys = build(scheme)
    h = humanoid_map(names, parents, P)
    assert h.how["leftUpperArm"].startswith("name:")
    assert h.how["leftUpperLeg"] == "structure" and h.how["hips"] == "structure"
    assert keys[h.bones["rightFoot"]] == "right.foot"


def test_structure_without_toes_or_positions():
    scheme = {k: v for k, v in UNNAMED.items() if k not in ("toes", "toes_end")}
    _, parents, P, keys = build(scheme)
    h = humanoid_map([None] * len(keys), parents, P)
    assert "leftUpperLeg" not in h.bones and "hips" in h.bones
    assert any("left and right" in w for w in h.warnings)
    with pytest.raises(MotionlapError, match="leftUpperLeg"):
        h.require()
    h = humanoid_map([None] * len(keys), parents)
    assert not h.bones and any("positions" in w for w in h.warnings)
    assert structural_bones(parents)[0] == {}


def test_bad_hierarchies():
    with pytest.raises(MotionlapError, match="cycle"):
        humanoid_map(["a", "b", "c"], [-1, 2, 1])
    with pytest.raises(MotionlapError, match="names"):
        humanoid_map(["a", "b"], [-1, 0, 1])
    with pytest.raises(MotionlapError, match="parents"):
        humanoid_map(["a", "b"], [-1, 5])
    with pytest.raises(MotionlapError, match="positions"):
        humanoid_map(["a", "b"], [-1, 0], np.zeros((3, 3)))


# --------------------------------------------------------------------------- frame and pose

@pytest.mark.parametrize("facing", sorted(FACINGS))
def test_body_frame_handedness(facing):
    R = FACINGS[facing]
    names, parents, P, keys = build(SCHEMES["mixamo"])
    P = P @ R.T
    h = humanoid_map(names, parents, P)
    up, fwd, left = body_frame(P, h)
    np.testing.assert_allclose(up, R @ [0, 1, 0], atol=0.03)
    np.testing.assert_allclose(fwd, R @ [0, 0, 1], atol=0.03)
    np.testing.assert_allclose(left, R @ [1, 0, 0], atol=0.03)
    # right-handed and orthonormal: forward = left x up, left = up x forward
    np.testing.assert_allclose(np.cross(left, up), fwd, atol=1e-12)
    assert np.linalg.det(np.stack([left, up, fwd])) == pytest.approx(1.0)


def test_body_frame_from_toes_alone_and_its_errors():
    names, parents, P, keys = build(SCHEMES["mixamo"])
    k = keys.index
    toes_only = HumanoidMap(bones={"hips": k("hips"), "head": k("head"),
                                   "leftFoot": k("left.foot"), "leftToes": k("left.toes")},
                            how={})
    up, fwd, left = body_frame(P, toes_only)
    np.testing.assert_allclose([up, fwd, left], np.eye(3)[[1, 2, 0]], atol=0.05)
    with pytest.raises(MotionlapError, match="up"):
        body_frame(P, HumanoidMap(bones={"leftFoot": k("left.foot")}, how={}))
    with pytest.raises(MotionlapError, match="left from right"):
        body_frame(P, HumanoidMap(bones={"hips": k("hips"), "head": k("head")}, how={}))
    # a mirror image keeps the names but puts the toes behind: refused
    mirrored = P * [-1, 1, 1]
    with pytest.raises(MotionlapError, match="toes"):
        body_frame(mirrored, humanoid_map(names, parents, mirrored))


@pytest.mark.parametrize("down, kind", [(0, "T"), (-10, "T"), (12, "T"), (30, "A"), (45, "A"),
                                        (58, "A"), (80, "other"), (-40, "other")])
def test_rest_pose_kind(down, kind):
    names, parents, P, keys = build(SCHEMES["unreal"], arm_down=down)
    R = rot_y(90) @ rot_x(90)
    P = P @ R.T
    h = humanoid_map(names, parents, P)
    got, angle = rest_pose_kind(P, h, body_frame(P, h)[0])
    assert got == kind and angle == pytest.approx(down, abs=0.5)
    with pytest.raises(MotionlapError):
        rest_pose_kind(P, HumanoidMap(bones={}, how={}), [0, 1, 0])


def test_skeleton_map_and_pairing():
    names, parents, P, keys = build(SCHEMES["cmu-motionbuilder"])
    offsets = np.array([P[j] - (P[p] if p >= 0 else 0) for j, p in enumerate(parents)])
    sk = Skeleton(names, parents, offsets, [()] * len(names), np.zeros(len(names), bool))
    source = skeleton_map(sk)
    tn, tp, tP, tkeys = build(SCHEMES["vroid"])
    target = humanoid_map(tn, tp, tP)
    pairs = pair_joints(source, target)
    assert names[pairs[tn.index("J_Bip_L_UpperArm")]] == "LeftArm"
    assert names[pairs[tn.index("J_Bip_C_Chest")]] == "Spine1"
    assert tn.index("J_Bip_C_UpperChest") not in pairs      # CMU has no Spine2


def test_detect_scheme():
    assert detect_scheme(["Hips", "LeftUpLeg", "LeftForeArm"]) == "mixamo"
    assert detect_scheme([None, ""]) == "generic"


# --------------------------------------------------------------------------- shared clips

def clip_paths(mocap_dir: Path) -> list[Path]:
    return sorted(mocap_dir.glob("*.bvh")) + sorted((mocap_dir / "dialects").glob("*.bvh"))


SIDES_NEEDED = ("UpperLeg", "LowerLeg", "Foot", "Toes", "UpperArm", "LowerArm", "Hand")


def check_body(h, names):
    h.require(names=names)
    for side in ("left", "right"):
        for part in SIDES_NEEDED:
            assert side + part in h.bones, (side + part, h.report(names))


def test_every_shared_bvh_clip(mocap_dir):
    paths = clip_paths(mocap_dir)
    assert len(paths) >= 15
    seen = set()
    for path in paths:
        sk = read_bvh(path).skeleton
        P = sk.rest_positions()
        h = skeleton_map(sk)
        check_body(h, sk.names)
        rep = h.report(sk.names)
        up, fwd, left = body_frame(P, h)
        kind, angle = rest_pose_kind(P, h, up)
        seen.add(rep["scheme"])
        if rep["scheme"] == "makehuman":                  # Z up, facing -Y
            assert up @ [0, 0, 1] > 0.99 and fwd @ [0, -1, 0] > 0.99, path.name
        else:                                             # CMU: Y up, facing +Z
            assert up @ [0, 1, 0] > 0.99 and fwd @ [0, 0, 1] > 0.99, path.name
        assert left @ np.cross(up, fwd) > 0.999
        if rep["scheme"] == "cmu-motionbuilder":
            assert (kind, round(angle)) == ("T", 0), path.name
            assert {b: n for b, n in rep["bones"].items() if CORE_NAMES[b] != n} in (
                {}, {"leftIndexProximal": "LFingers", "rightIndexProximal": "RFingers"})
            assert rep["bones"]["spine"] == "Spine" and rep["bones"]["neck"] == "Neck"
        elif rep["scheme"] == "cmu-3dsmax":
            # the 3dsMax conversion rests with the arms hanging down
            assert kind == "other" and angle > 80, path.name
            assert rep["bones"]["leftShoulder"] == "LeftCollar"
            assert rep["bones"]["leftUpperArm"] == "LeftShoulder"
            assert rep["bones"]["spine"] == "Chest" and rep["bones"]["neck"] == "lowerneck"
        else:
            assert kind == "T", path.name
    assert {"cmu-motionbuilder", "cmu-3dsmax", "daz", "makehuman"} <= seen


def asf_skeleton(path: Path):
    """Names, parents and rest positions of an ASF skeleton, a joint at the start of each bone."""
    bones, hierarchy, section, cur = {}, [], None, None
    for raw in path.read_text().splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith(":"):
            section = line.split()[0]
            continue
        words = line.split()
        if section == ":bonedata":
            if words[0] == "begin":
                cur = {}
            elif words[0] == "end":
                bones[cur["name"]] = cur
            elif words[0] == "name":
                cur["name"] = words[1]
            elif words[0] == "direction":
                cur["direction"] = np.array(words[1:4], dtype=float)
            elif words[0] == "length":
                cur["length"] = float(words[1])
        elif section == ":hierarchy" and words[0] not in ("begin", "end"):
            hierarchy.append(words)
    names, parents, starts, ends = ["root"], [-1], [np.zeros(3)], [np.zeros(3)]
    for parent, *kids in hierarchy:
        for kid in kids:
            p = names.index(parent)
            names.append(kid)
            parents.append(p)
            starts.append(ends[p])
            ends.append(ends[p] + bones[kid]["direction"] * bones[kid]["length"])
    return names, np.array(parents), np.array(starts)


@pytest.mark.parametrize("subject", ["01", "11"])
def test_cmu_asf_skeletons(mocap_dir, subject):
    path = shared_path(mocap_dir / "asfamc" / f"{subject}.asf")
    names, parents, P = asf_skeleton(path)
    h = humanoid_map(names, parents, P)
    check_body(h, names)
    rep = h.report(names)
    assert rep["scheme"] == "cmu-asf"
    want = {"hips": "root", "spine": "upperback", "chest": "thorax", "neck": "lowerneck",
            "head": "head"}
    for side, s in (("left", "l"), ("right", "r")):
        want.update({side + "Shoulder": s + "clavicle", side + "UpperArm": s + "humerus",
                     side + "LowerArm": s + "radius", side + "Hand": s + "wrist",
                     side + "UpperLeg": s + "femur", side + "LowerLeg": s + "tibia",
                     side + "Foot": s + "foot", side + "Toes": s + "toes",
                     side + "IndexProximal": s + "fingers", side + "ThumbProximal": s + "thumb"})
    assert rep["bones"] == want
    up, fwd, _ = body_frame(P, h)
    assert up @ [0, 1, 0] > 0.99 and fwd @ [0, 0, 1] > 0.99
    assert rest_pose_kind(P, h, up)[0] == "T"


# --------------------------------------------------------------------------- shared characters

def gltf_document(path: Path):
    """The JSON of a .gltf/.glb/.vrm and its buffers (bytes, None when not readable)."""
    data = path.read_bytes()
    chunk = None
    if data[:4] == b"glTF":
        doc, off = None, 12
        while off < len(data):
            length, kind = struct.unpack_from("<II", data, off)
            body = data[off + 8: off + 8 + length]
            off += 8 + length
            if kind == 0x4E4F534A:
                doc = json.loads(body)
            elif kind == 0x004E4942:
                chunk = body
    else:
        doc = json.loads(data)
    buffers = []
    for b in doc.get("buffers", []):
        uri = b.get("uri")
        if uri is None:
            buffers.append(chunk)
        elif uri.startswith("data:"):
            buffers.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            buffers.append((path.parent / uri).read_bytes())
    return doc, buffers


def node_matrix(node) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], dtype=float).reshape(4, 4).T
    x, y, z, w = node.get("rotation", [0, 0, 0, 1])
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    M = np.eye(4)
    M[:3, :3] = R * np.array(node.get("scale", [1, 1, 1]))
    M[:3, 3] = node.get("translation", [0, 0, 0])
    return M


def skins(path: Path):
    """Per skin: joint names, parents among the joints, node (world) and bind-pose positions.

    Bind positions are the translations of the inverted inverse bind matrices
    (in the bind space, whatever its axes); None when the matrices are
    compressed (EXT_meshopt_compression) and cannot be read here. Also the VRM
    0.x humanoid map as {bone: joint index}.
    """
    doc, buffers = gltf_document(path)
    nodes = doc["nodes"]
    parent = [-1] * len(nodes)
    for i, n in enumerate(nodes):
        for c in n.get("children", []):
            parent[c] = i
    world: list = [None] * len(nodes)

    def world_of(i):
        if world[i] is None:
            local = node_matrix(nodes[i])
            world[i] = local if parent[i] < 0 else world_of(parent[i]) @ local
        return world[i]
    out = []
    for skin in doc["skins"]:
        joints = skin["joints"]
        at = {n: k for k, n in enumerate(joints)}
        parents = []
        for n in joints:
            p = parent[n]
            while p >= 0 and p not in at:
                p = parent[p]
            parents.append(at.get(p, -1))
        pos = np.array([world_of(n)[:3, 3] for n in joints])
        bind = None
        acc = doc["accessors"][skin["inverseBindMatrices"]]
        view = doc["bufferViews"][acc["bufferView"]]
        if "extensions" not in view and buffers[view["buffer"]] is not None:
            start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
            m = np.frombuffer(buffers[view["buffer"]], "<f4", 16 * acc["count"], start)
            bind = np.linalg.inv(m.reshape(-1, 4, 4).transpose(0, 2, 1).astype(float))[:, :3, 3]
        vrm = None
        human = doc.get("extensions", {}).get("VRM", {}).get("humanoid")
        if human:
            vrm = {b["bone"]: at[b["node"]] for b in human["humanBones"] if b["node"] in at}
        out.append(([nodes[n].get("name") for n in joints], np.array(parents), pos, bind, vrm))
    return out


#: file -> (scheme, facing in the scene's world frame, node-pose kind, bind-pose kind, toes)
CHARACTERS = {
    "cesium_man/CesiumMan.glb": ("structure", [1, 0, 0], "A", "A", True),
    "kaykit_manny/manny_med_mod.gltf": ("kaykit", [0, 0, 1], "T", "T", True),
    "kaykit_manny/Med_General_anim.glb": ("kaykit", [0, 0, 1], "T", "T", True),
    "robot_expressive/RobotExpressive.glb": ("blender", [0, 0, 1], "other", "T", False),
    "vrm0_cryptovoxels/cryptovoxels.vrm": ("vrm", [0, 0, -1], "T", "T", True),
    "valid_avatars/AIAN_F_1_Casual.glb": ("mixamo", [0, 0, 1], "T", None, True),
    "valid_avatars/Black_M_1_Casual.glb": ("mixamo", [0, 0, 1], "T", None, True),
}


def test_every_shared_character_is_listed(shared_dir):
    folder = shared_path(shared_dir / "characters")
    found = {str(p.relative_to(folder)) for ext in ("*.glb", "*.gltf", "*.vrm")
             for p in folder.glob(f"*/{ext}")}
    assert found <= set(CHARACTERS), found - set(CHARACTERS)


@pytest.mark.parametrize("rel", sorted(CHARACTERS))
def test_shared_character(shared_dir, rel):
    path = shared_path(shared_dir / "characters" / rel)
    scheme, facing, kind, bind_kind, has_toes = CHARACTERS[rel]
    for names, parents, P, bind, vrm in skins(path):
        h = humanoid_map(names, parents, P, vrm)
        needed = SIDES_NEEDED if has_toes else tuple(p for p in SIDES_NEEDED if p != "Toes")
        h.require(list(REQUIRED_BONES) + [s + p for s in ("left", "right") for p in needed],
                  names)
        assert h.scheme == scheme
        up, fwd, left = body_frame(P, h)
        assert up @ [0, 1, 0] > 0.99 and fwd @ facing > 0.99, (rel, up, fwd)
        got, angle = rest_pose_kind(P, h, up)
        assert got == kind, (rel, angle)
        if bind is not None and bind_kind is not None:
            hb = humanoid_map(names, parents, bind, vrm)
            assert hb.bones == h.bones
            assert rest_pose_kind(bind, hb, body_frame(bind, hb)[0])[0] == bind_kind


def test_shared_character_details(shared_dir):
    folder = shared_dir / "characters"
    robot = folder / "robot_expressive" / "RobotExpressive.glb"
    if robot.is_file():
        names, parents, P, bind, _ = skins(robot)[0]
        h = humanoid_map(names, parents, P)
        rep = h.report(names)
        # the legs hang from "Body", the spine from "Hips": the hips is where they meet
        assert rep["bones"]["hips"] == "Body" and rep["bones"]["spine"] == "Abdomen"
        # the IK-parented feet (children of the root "Bone") are the feet
        assert rep["bones"]["leftFoot"] == "Foot.L" and parents[names.index("Foot.L")] == 0
        assert 55 < rest_pose_kind(P, h, body_frame(P, h)[0])[1] < 70
    cesium = folder / "cesium_man" / "CesiumMan.glb"
    if cesium.is_file():
        names, parents, P, bind, _ = skins(cesium)[0]
        h = humanoid_map(names, parents, P)
        assert set(h.bones.values()) == set(range(19))      # every joint is a bone
        # the bind space is Z-up: the same body, standing on Z, still facing +X
        up, fwd, _ = body_frame(bind, h)
        assert up @ [0, 0, 1] > 0.99 and fwd @ [1, 0, 0] > 0.99
        assert 20 < rest_pose_kind(P, h, body_frame(P, h)[0])[1] < 35
    vrm = folder / "vrm0_cryptovoxels" / "cryptovoxels.vrm"
    if vrm.is_file():
        names, parents, P, bind, bones = skins(vrm)[0]
        h = humanoid_map(names, parents, P, bones)
        # the VRM map gives 43 bones; the names add the thumbs and two index tips
        assert {b for b, how in h.how.items() if how == "vrm"} == set(bones)
        assert h.report(names)["bones"]["leftThumbProximal"] == "Thumb0_L"
        assert h.how["leftIndexDistal"] == "name:vrm-spaced"
