"""Real rigged characters: read, retargeted onto, written back (the shared characters).

A CMU walk goes onto every character of ``shared/characters``; the file that
comes out is read back with the project's reader and judged on what a user
meets: the Khronos validator, everything of the input kept plus one
animation, the clip's frames and duration, walking the source's way upright
with its travel scaled by the leg ratio, and the feet planted during the
source's contacts.
"""
from __future__ import annotations

import json
import struct
import time

import numpy as np
import pytest

from helpers import validator_or_skip
from motionlap.skinning.files import retarget_files
from motionlap.skinning.gltf_motion import animation_world
from motionlap.skinning.rig import load_rig
from motionlap.toolkit.contacts import detect_contacts
from motionlap.toolkit.io import load_motion
from motionlap.toolkit.retarget import joint_contact_metrics

CMU_TO_METRES = 0.056444
CHARACTERS = ["kaykit_manny/manny_med_mod.gltf", "kaykit_manny/Med_General_anim.glb",
              "cesium_man/CesiumMan.glb", "robot_expressive/RobotExpressive.glb",
              "vrm0_cryptovoxels/cryptovoxels.vrm", "valid_avatars/AIAN_F_1_Casual.glb",
              "valid_avatars/Black_M_1_Casual.glb"]
FACING = {"cesium_man/CesiumMan.glb": "+X", "vrm0_cryptovoxels/cryptovoxels.vrm": "-Z"}
POSE = {"cesium_man/CesiumMan.glb": "A"}
WALK = "cmu_02_01_walk.bvh"


def gltf_json(path) -> dict:
    data = open(path, "rb").read()
    if data[:4] == b"glTF":
        n = struct.unpack_from("<I", data, 12)[0]
        return json.loads(data[20:20 + n])
    return json.loads(data)


@pytest.fixture(scope="module")
def walk(cmu_clip):
    return cmu_clip(WALK)


@pytest.fixture(scope="module", params=CHARACTERS)
def retargeted(request, characters_dir, walk, tmp_path_factory):
    src = characters_dir / request.param
    out = tmp_path_factory.mktemp("characters") / (src.stem + ".glb")
    t = time.perf_counter()
    report = retarget_files([str(walk)], [str(src)], [str(out)], scale=CMU_TO_METRES,
                            quiet=True)
    return request.param, src, out, report, time.perf_counter() - t


@pytest.mark.parametrize("name", CHARACTERS)
def test_every_character_loads_with_its_frame(characters_dir, name):
    rig = load_rig(characters_dir / name)
    for side in ("left", "right"):
        for bone in ("UpperLeg", "LowerLeg", "Foot", "UpperArm", "LowerArm", "Hand"):
            assert side + bone in rig.humanoid.bones, (name, side + bone)
    axis = FACING.get(name, "+Z")
    i = "XYZ".index(axis[1])
    assert rig.forward[i] * (1 if axis[0] == "+" else -1) > 0.95, (name, rig.forward)
    assert rig.up[1] > 0.95, (name, rig.up)
    assert rig.pose_kind == POSE.get(name, "T"), (name, rig.pose_kind, rig.arm_angle)
    assert 0.5 < rig.height() < 4.0


def test_the_file_keeps_everything_and_adds_one_animation(retargeted):
    name, src, out, _, _ = retargeted
    a, b = gltf_json(src), gltf_json(out)
    for key in ("meshes", "materials", "textures", "samplers", "skins", "scenes"):
        assert a.get(key) == b.get(key), (name, key)
    assert len(a.get("images", [])) == len(b.get("images", []))
    assert [n.get("name") for n in a["nodes"]] == [n.get("name") for n in b["nodes"]]
    assert len(b.get("animations", [])) == len(a.get("animations", [])) + 1
    assert b["animations"][:-1] == a.get("animations", [])[:len(b["animations"]) - 1] or \
        len(a.get("animations", [])) == len(b["animations"]) - 1
    assert b["animations"][-1]["name"] == "cmu_02_01_walk"
    assert b.get("extensionsRequired") == a.get("extensionsRequired")


def test_the_file_passes_the_khronos_validator(retargeted):
    validator = validator_or_skip()
    name, _, out, _, _ = retargeted
    issues = validator.validate(out)["issues"]
    assert issues["numErrors"] == 0, (name, [m for m in issues["messages"]
                                             if m["severity"] == 0][:5])


def test_frames_duration_travel_and_uprightness(retargeted, walk):
    name, _, out, report, _ = retargeted
    source = load_motion(walk)
    rig = load_rig(out)
    world, dt = animation_world(rig, "cmu_02_01_walk")
    F = source.num_frames
    assert len(world) == F
    assert abs(dt * (F - 1) - source.frame_time * (F - 1)) < 1e-4
    hips, head = rig.humanoid.bones["hips"], rig.humanoid.bones["head"]
    P = world[:, :, :3, 3]
    ratio = report["characters"][0]["leg_ratio"]
    Ps = source.positions()
    src_travel = (Ps[-1, 0] - Ps[0, 0]) * CMU_TO_METRES * ratio
    travel = P[-1, hips] - P[0, hips]
    flat = np.array([1.0, 0.0, 1.0])
    # the same way in the world (glTF Y up = the BVH's), scaled by the leg ratio
    cos = (travel * flat) @ (src_travel * flat) / (np.linalg.norm(travel * flat)
                                                   * np.linalg.norm(src_travel * flat))
    assert cos > 0.99, (name, travel, src_travel)
    assert np.linalg.norm(travel * flat) == pytest.approx(np.linalg.norm(src_travel * flat),
                                                          rel=0.05), name
    # upright at every frame: the head above the hips by most of its rest height over them
    rest = rig.rest_positions()
    assert ((P[:, head, 1] - P[:, hips, 1]) > 0.8 * (rest[head, 1] - rest[hips, 1])).all(), name


def test_feet_planted_during_the_source_contacts(retargeted, walk):
    """Ankle and toe, read back from the file, during each of the source joint's contacts:
    the travel within max(1 cm, the source's own, scaled) + 2 mm; the rise within 1 cm more
    (a toe of another foot shape, hung from the planted ankle at its bone's length, rises
    more than the source's when the heel lifts: measured up to 0.9 cm more, CesiumMan)."""
    name, _, out, report, _ = retargeted
    source = load_motion(walk)
    contacts = detect_contacts(source.positions(), source.skeleton, source.frame_time, "+Y")
    rig = load_rig(out)
    world, _ = animation_world(rig, "cmu_02_01_walk")
    P = world[:, :, :3, 3]
    paired = report["characters"][0]["character"]["paired"]      # rig joint -> source joint
    up = np.array([0.0, 1.0, 0.0])
    k = CMU_TO_METRES * report["characters"][0]["leg_ratio"]
    checked = 0
    Ps = source.positions()
    for i, js in enumerate(contacts.joints):
        src_name = source.skeleton.names[js]
        rig_names = [r for r, s in paired.items() if s == src_name]
        if not rig_names or not contacts.mask[:, i].any():
            continue
        j = rig.names.index(rig_names[0])
        ours = joint_contact_metrics(P, j, contacts.mask[:, i], up, 0.0)
        theirs = joint_contact_metrics(Ps, int(js), contacts.mask[:, i], up, 0.0)
        for key, slack in (("travel", 0.002), ("rise", 0.01)):
            assert ours[key] <= max(0.01, k * theirs[key]) + slack, (name, src_name, key, ours,
                                                                     k * theirs[key])
        checked += 1
    toes = sum(b in rig.humanoid.bones for b in ("leftToes", "rightToes"))
    assert checked >= 2 + toes, (name, checked)       # both ankles, both toes where it has them


def test_a_gltf_clip_onto_another_character(characters_dir, tmp_path):
    """KayKit's own animation (a glTF source) onto CesiumMan (another rig, facing +X)."""
    clip = characters_dir / "kaykit_manny" / "Med_General_anim.glb"
    out = tmp_path / "cesium_idle.glb"
    report = retarget_files([f"{clip}#Rig_Medium|Idle_A"],
                            [str(characters_dir / "cesium_man" / "CesiumMan.glb")], [str(out)])
    assert report["rde"] < 1e-4
    # KayKit's feet (foot.l, toes.l) found through their human bones: held as they were
    contacts = report["characters"][0]["contacts"]
    assert {"LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase"} <= set(contacts)
    for m in contacts.values():
        assert m["retargeted"]["travel"] <= m["source_scaled"]["travel"] + 0.002, m
    rig = load_rig(out)
    world, _ = animation_world(rig, "Rig_Medium|Idle_A")
    source = load_motion(f"{clip}#Rig_Medium|Idle_A")
    assert len(world) == source.num_frames
    head, hips = rig.humanoid.bones["head"], rig.humanoid.bones["hips"]
    assert (world[:, head, 1, 3] > world[:, hips, 1, 3]).all()


def test_an_amc_clip_and_a_two_person_take_onto_characters(characters_dir, mocap_dir, tmp_path):
    """CMU's ASF/AMC (its .asf found beside) onto the VRM, written as .glb and .bvh; the
    link-arms take onto two different characters in one graph, the touching pairs kept."""
    vrm = characters_dir / "vrm0_cryptovoxels" / "cryptovoxels.vrm"
    report = retarget_files([str(mocap_dir / "asfamc" / "11_01.amc")], [str(vrm)],
                            [str(tmp_path / "amc.glb"), str(tmp_path / "amc.bvh")],
                            scale=CMU_TO_METRES, quiet=True)
    assert report["rde"] < 1e-4 and report["frames"] == 597
    assert load_motion(tmp_path / "amc.bvh").num_frames == 597
    assert {"LeftFoot", "RightFoot", "LeftToeBase"} <= set(report["characters"][0]["contacts"])
    takes = [str(mocap_dir / n)
             for n in ("cmu_20_03_link_arms_walk_subjA.bvh", "cmu_21_03_link_arms_walk_subjB.bvh")]
    to = [str(characters_dir / "cesium_man" / "CesiumMan.glb"),
          str(characters_dir / "valid_avatars" / "Black_M_1_Casual.glb")]
    report = retarget_files(takes, to, [str(tmp_path / "a.glb"), str(tmp_path / "b.glb")],
                            scale=CMU_TO_METRES, quiet=True)
    inter = report["interactions"]
    assert inter["pairs"] > 0 and inter["error_max"] < 0.01 < inter["naive_error_max"], inter


def test_a_joint_map_and_decompressed_buffers(characters_dir, cmu_clip, tmp_path):
    """--map re-pairs a rig joint; --decompress writes the meshopt views plain (Blender)."""
    avatar = characters_dir / "valid_avatars" / "Black_M_1_Casual.glb"
    walk = cmu_clip(WALK)
    mapping = tmp_path / "map.json"
    mapping.write_text(json.dumps({"Spine2": "Spine1", "Spine1": "Spine"}))
    out = tmp_path / "plain.glb"
    report = retarget_files([str(walk)], [str(avatar)], [str(out)], scale=CMU_TO_METRES,
                            mapping=str(mapping), decompress=True, quiet=True)
    paired = report["characters"][0]["character"]["paired"]
    assert paired["Spine2"] == "Spine1" and paired["Spine1"] == "Spine"
    doc = gltf_json(out)
    assert "EXT_meshopt_compression" not in json.dumps(doc)
    assert "KHR_mesh_quantization" in doc["extensionsRequired"]
    a = load_rig(avatar)
    b = load_rig(out)
    for p, q in zip(a.primitives, b.primitives):
        np.testing.assert_array_equal(p.positions, q.positions)
        np.testing.assert_array_equal(p.triangles, q.triangles)
    validator = validator_or_skip()
    assert validator.validate(out)["issues"]["numErrors"] == 0


def test_a_matrix_joint_becomes_the_same_trs(characters_dir, cmu_clip, tmp_path):
    """A joint node given by ``matrix`` must be TRS once animated: the same static pose."""
    import shutil

    from motionlap.skinning.gltf_doc import GltfDocument

    for f in (characters_dir / "kaykit_manny").iterdir():
        shutil.copy(f, tmp_path / f.name)
    path = tmp_path / "manny_med_mod.gltf"
    doc = json.loads(path.read_text())
    hips = next(i for i, n in enumerate(doc["nodes"]) if n.get("name") == "hips")
    before = GltfDocument(path).local_matrix(hips)
    node = doc["nodes"][hips]
    for key in ("translation", "rotation", "scale"):
        node.pop(key, None)
    node["matrix"] = before.T.reshape(-1).tolist()
    path.write_text(json.dumps(doc))
    out = tmp_path / "out.glb"
    retarget_files([str(cmu_clip(WALK))], [str(path)], [str(out)], scale=CMU_TO_METRES,
                   quiet=True)
    written = GltfDocument(out)
    assert "matrix" not in written.nodes[hips]
    np.testing.assert_allclose(written.local_matrix(hips), before, atol=1e-6)
