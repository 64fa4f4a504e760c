"""``motionlap info CHARACTER.glb``: what the reader found in a rigged character."""
from __future__ import annotations

import numpy as np

from motionlap.toolkit.jsonio import dumps


def describe(path: str, as_json: bool = False) -> str:
    """The character's joints, height, facing, rest pose and bone mapping, as text or JSON.

    Parameters
    ----------
    path : str
        A ``.glb``, ``.gltf`` or ``.vrm`` with a skin.
    as_json : bool
        JSON (the same fields as the retarget report's ``character``) instead of text.
    """
    from .gltf_motion import animation_names
    from .rig import load_rig

    rig = load_rig(path)
    info = character_summary(rig)
    info["animations"] = animation_names(rig.doc)
    info["extensions_required"] = list(rig.doc.json.get("extensionsRequired", []) or [])
    if as_json:
        return dumps(info)
    lines = [
        f"{path}: rigged character, {info['joints']} joints, {info['skins']} skin(s), "
        f"{info['primitives']} primitives ({info['vertices']} vertices)",
        f"  height {info['height']:.4g} (file units), up {info['up_axis']}, faces "
        f"{info['facing_axis']} {info['facing']}",
        f"  rest pose {info['rest_pose']}-pose (upper arms {info['arm_angle_deg']:.0f} degrees "
        f"below horizontal), from the {info['rest_from']}"
        + (f" ({len(info['rest_from_bind_matrices'])} joints)"
           if info["rest_from_bind_matrices"] else ""),
        f"  animations: {', '.join(info['animations']) or '-'}",
        f"  required extensions: {', '.join(info['extensions_required']) or '-'}",
        "  human bones:",
    ]
    for bone, joint in info["bones"].items():
        lines.append(f"    {bone:<20} {joint!r}  ({info['found_by'].get(bone, '')})")
    lines.append("  joints:")
    bone_of = {j: b for b, j in info["bones"].items()}
    kids = [[] for _ in range(rig.num_joints)]
    for j, p in enumerate(rig.parents):
        if p >= 0:
            kids[p].append(j)
    stack = [(0, 0)]
    while stack:                      # depth first: the tree as it is nested
        j, depth = stack.pop()
        name = rig.names[j]
        lines.append(f"    {'  ' * depth}{name}"
                     + (f"  = {bone_of[name]}" if name in bone_of else ""))
        stack += [(k, depth + 1) for k in reversed(kids[j])]
    if info["unmatched"]:
        shown = ", ".join(info["unmatched"][:30])
        more = len(info["unmatched"]) - 30
        lines.append(f"  unmatched (follow their parent): {shown}"
                     + (f" and {more} more" if more > 0 else ""))
    return "\n".join(lines) + "\n"


def character_summary(rig) -> dict:
    """What ``info`` and the retarget report say about a character."""
    h = rig.humanoid
    return {
        "file": rig.path,
        "joints": rig.num_joints,
        "skins": len(rig.skins),
        "primitives": len(rig.primitives),
        "vertices": int(sum(len(p.positions) for p in rig.primitives)),
        "height": rig.height(),
        "up": [round(float(x), 4) for x in rig.up],
        "facing": [round(float(x), 4) for x in rig.forward],
        "facing_axis": nearest_axis(rig.forward),
        "up_axis": nearest_axis(rig.up),
        "rest_pose": rig.pose_kind,
        "arm_angle_deg": round(float(rig.arm_angle), 1),
        "rest_from": rig.rest_from,
        "rest_from_bind_matrices": rig.ibm_joints,
        "bones": {b: rig.names[j] for b, j in h.bones.items()},
        "found_by": dict(h.how),
        "unmatched": [n for j, n in enumerate(rig.names) if j not in set(h.bones.values())],
    }


def nearest_axis(v) -> str:
    """The axis name (``+X``...) nearest a direction."""
    i = int(np.argmax(np.abs(v)))
    return ("+" if v[i] > 0 else "-") + "XYZ"[i]
