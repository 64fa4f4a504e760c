"""``motionlap bench --characters``: reading rigged characters and retargeting onto them.

Targets (issue: real characters): loading a 2 MB avatar (the VALID
``AIAN_F_1_Casual.glb``: 99 joints, 8 skins, meshopt-compressed) in at most
0.3 s; retargeting a 344-frame CMU walk onto it in at most 3 s, reading and
writing included (``retarget_files``, the command's function); loading the
largest shared FBX character (the 585 KB barbarian: two skins, 40 props, two
textures; read by ufbx and made glTF) in at most 0.3 s. Medians of repeated
runs; every shared character's load time is reported beside.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

from motionlap.toolkit.bench import BenchSection, median_time
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.paths import SHARED_ENV, shared_dir, shared_file

AVATAR = ("characters", "valid_avatars", "AIAN_F_1_Casual.glb")
WALK = ("mocap", "cmu_02_01_walk.bvh")
TARGETS = {"load_avatar_s": 0.3, "retarget_walk_s": 3.0, "load_largest_fbx_s": 0.3}


def run_characters_bench(quick: bool = False, log=print) -> dict:
    """Load and retarget times (seconds) on the shared characters."""
    from .files import retarget_files
    from .rig import load_rig

    avatar, walk = shared_file(*AVATAR), shared_file(*WALK)
    if avatar is None or walk is None:
        raise MotionlapError(f"the characters bench needs {'/'.join(AVATAR)} and "
                             f"{'/'.join(WALK)} in ../shared (or {SHARED_ENV})")
    repeats = 3 if quick else 7
    out = {"avatar": str(avatar), "clip": str(walk), "repeats": repeats, "load_s": {}}
    fbx = []
    for path in sorted((shared_dir() / "characters").glob("*/*")):
        if path.suffix.lower() in (".glb", ".gltf", ".vrm", ".fbx"):
            # an FBX may have no human legs (the barbarian's have no knees): its skeleton
            # and meshes, read as a character is
            legs = path.suffix.lower() != ".fbx"
            out["load_s"][path.name] = median_time(
                lambda p=path, legs=legs: load_rig(p, require_legs=legs, humanoid=legs),
                repeats)
            log(f"characters: load {path.name} {out['load_s'][path.name] * 1e3:.0f} ms")
            if not legs:
                fbx.append(path)
    rig = load_rig(avatar)
    out["avatar_joints"] = rig.num_joints
    out["avatar_bytes"] = avatar.stat().st_size
    with tempfile.TemporaryDirectory() as tmp:
        glb = str(Path(tmp) / "walk.glb")

        def retarget():
            retarget_files([str(walk)], [str(avatar)], [glb], scale=0.056444, quiet=True)
        out["retarget_walk_s"] = median_time(retarget, max(1, repeats // 2))
    log(f"characters: retarget the walk onto {avatar.name} {out['retarget_walk_s']:.2f} s")
    values = {"load_avatar_s": out["load_s"][avatar.name],
              "retarget_walk_s": out["retarget_walk_s"]}
    if fbx:
        largest = max(fbx, key=lambda p: p.stat().st_size)
        out["largest_fbx"] = {"file": largest.name, "bytes": largest.stat().st_size}
        values["load_largest_fbx_s"] = out["load_s"][largest.name]
    out["targets"] = {k: {"value": v, "target": TARGETS[k], "met": bool(v <= TARGETS[k])}
                      for k, v in values.items()}
    return out


SECTION = BenchSection("characters", "also time loading rigged characters and retargeting "
                       "a walk onto the 99-joint avatar (shared characters)",
                       lambda quick, clip, log: run_characters_bench(quick, log))
