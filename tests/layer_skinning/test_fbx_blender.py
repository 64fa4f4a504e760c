"""FBX written through Blender and read back by Blender: the held-out character flow
(retarget a walk onto a rigged FBX, write .glb and .fbx). Runs where Blender is, as
``$MOTIONLAP_BLENDER_PYTHON`` (a Python with ``bpy``); skipped, with the reason, elsewhere."""
import json
import os
import subprocess

import numpy as np
import pytest

from helpers import check_contacts, require_extra, shared_path, validator_or_skip

require_extra("ufbx", "fbx")

from motionlap.skinning.fbx_write import BLENDER_ENV  # noqa: E402
from motionlap.skinning.gltf_doc import GltfDocument  # noqa: E402
from motionlap.skinning.rig import load_rig  # noqa: E402
from motionlap.toolkit.bvh import read_bvh  # noqa: E402
from motionlap.toolkit.cli import main  # noqa: E402

AVATAR = ("valid_avatars", "Black_M_1_Casual.glb")
CMU_TO_M = "0.056444"

#: bone heads (world, Blender's frame) of an armature's action at given times, as JSON
HEADS = r'''
import sys, json, bpy
path, name, fps, frames = sys.argv[-4], sys.argv[-3], float(sys.argv[-2]), json.loads(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = round(fps), round(fps) / fps
if path.endswith(".fbx"):
    bpy.ops.import_scene.fbx(filepath=path, anim_offset=0.0)
else:
    bpy.ops.import_scene.gltf(filepath=path, disable_bone_shape=True)
arm = [o for o in bpy.data.objects if o.type == "ARMATURE"][0]
meshes = [o for o in bpy.data.objects if o.type == "MESH"]
skinned = [o.name for o in meshes if any(m.type == "ARMATURE" for m in o.modifiers)]
action = [a for a in bpy.data.actions if name in a.name][0]
arm.animation_data.action = action
heads = {}
for f in frames:
    scene.frame_set(f)
    heads[f] = {b.name: list(arm.matrix_world @ b.head) for b in arm.pose.bones}
print("RESULT" + json.dumps({"bones": [b.name for b in arm.data.bones], "skinned": skinned,
                             "range": list(action.frame_range), "heads": heads}))
'''


def blender_python():
    path = os.environ.get(BLENDER_ENV, "").strip()
    if not (path and os.path.isfile(path)):
        pytest.skip(f"no Python with Blender as a module: set {BLENDER_ENV}=/path/to/python "
                    "(one where `import bpy` works) to write and check FBX")
    return path


def blender_heads(python, tmp_path, path, name, fps, frames) -> dict:
    script = tmp_path / "heads.py"
    script.write_text(HEADS)
    done = subprocess.run([python, str(script), "--", str(path), name, str(fps),
                           json.dumps(list(frames))], capture_output=True, text=True,
                          timeout=600)
    line = [ln for ln in done.stdout.splitlines() if ln.startswith("RESULT")]
    assert line, done.stderr[-2000:]
    return json.loads(line[0][len("RESULT"):])


def test_a_walk_onto_a_rigged_fbx_character_as_glb_and_fbx(
        characters_dir, cmu_clip, tmp_path):
    python = blender_python()
    # the character: a rigged glTF avatar exported as FBX by Blender (not kept)
    character = tmp_path / "avatar.fbx"
    assert main(["retarget", str(cmu_clip("cmu_02_01_walk.bvh")), "--to",
                 str(shared_path(characters_dir.joinpath(*AVATAR))), "--scale", CMU_TO_M,
                 "-o", str(character)]) == 0
    clip = cmu_clip("cmu_12_03_walk.bvh")
    source = read_bvh(clip)
    glb, fbx, report = tmp_path / "walk.glb", tmp_path / "walk.fbx", tmp_path / "r.json"
    assert main(["retarget", str(clip), "--to", str(character), "--scale", CMU_TO_M,
                 "-o", str(glb), "--report", str(report)]) == 0
    assert validator_or_skip().validate(glb)["issues"]["numErrors"] == 0
    rep = json.loads(report.read_text())
    check_contacts(rep["characters"][0], 0.01)
    doc = GltfDocument(glb)
    (walk,) = [a for a in doc.json["animations"] if a["name"] == "cmu_12_03_walk"]
    assert len(doc.accessor(walk["samplers"][0]["input"])) == source.num_frames
    # the same retarget written as FBX: Blender reads the character's bones, its skinned
    # mesh and the walk, whose bone heads are the .glb's joints
    assert main(["retarget", str(clip), "--to", str(character), "--scale", CMU_TO_M,
                 "-o", str(fbx)]) == 0
    fps = 1.0 / source.frame_time
    frames = (0, source.num_frames // 2, source.num_frames - 1)
    ours = blender_heads(python, tmp_path, fbx, "cmu_12_03_walk", fps, frames)
    theirs = blender_heads(python, tmp_path, glb, "cmu_12_03_walk", fps, frames)
    rig_joints = {GltfDocument(character).node_name(int(n)) for n in load_rig(character).nodes}
    assert rig_joints <= set(ours["bones"]), rig_joints - set(ours["bones"])
    assert ours["skinned"], "no skinned mesh"
    assert round(ours["range"][1] - ours["range"][0]) + 1 == source.num_frames, ours["range"]
    for f in map(str, frames):
        common = set(ours["heads"][f]) & set(theirs["heads"][f])
        assert len(common) >= len(rig_joints)
        gap = max(np.linalg.norm(np.subtract(ours["heads"][f][b], theirs["heads"][f][b]))
                  for b in common)
        assert gap <= 1e-3, (f, gap)


def test_writing_fbx_without_blender_is_one_line(characters_dir, cmu_clip, tmp_path,
                                                 monkeypatch, capsys):
    monkeypatch.delenv(BLENDER_ENV, raising=False)
    monkeypatch.setenv("PATH", "/nonexistent")
    import importlib.util

    if importlib.util.find_spec("bpy") is not None:
        pytest.skip("this Python has bpy: Blender is always found")
    out = tmp_path / "o.fbx"
    assert main(["retarget", str(cmu_clip("cmu_02_01_walk.bvh")), "--to",
                 str(shared_path(characters_dir / "fbx" / "maya_character_7500_binary.fbx")),
                 "--scale", CMU_TO_M, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "writing FBX needs Blender" in err[0], err
    assert not out.exists()


CUBE = r'''
import sys, bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.mesh.primitive_cube_add()
bpy.ops.export_scene.fbx(filepath=sys.argv[-1])
'''


def test_an_fbx_without_a_skeleton_is_one_line(cmu_clip, tmp_path, capsys):
    python = blender_python()
    script, cube = tmp_path / "cube.py", tmp_path / "cube.fbx"
    script.write_text(CUBE)
    subprocess.run([python, str(script), "--", str(cube)], check=True, capture_output=True,
                   timeout=600)
    out = tmp_path / "o.glb"
    for args in (["retarget", str(cmu_clip("cmu_02_01_walk.bvh")), "--to", str(cube),
                  "-o", str(out)], ["retime", str(cube), "--speed", "2", "-o",
                                    str(tmp_path / "o.bvh")]):
        assert main(args) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "cube.fbx" in err[0] and "skin" in err[0], err
    assert not out.exists() and not (tmp_path / "o.bvh").exists()
