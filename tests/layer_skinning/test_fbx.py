"""FBX files as clips and characters: read with ufbx, handed on as glTF (skinning/fbx.py)."""
import numpy as np
import pytest

from helpers import require_extra, shared_path, validator_or_skip

require_extra("ufbx", "fbx")

import ufbx  # noqa: E402

from motionlap.skinning.fbx import (_all, _image_bytes, _matrix, _own, fbx_glb,  # noqa: E402
                                    fbx_scene)
from motionlap.skinning.gltf_doc import GltfDocument  # noqa: E402
from motionlap.skinning.rig import load_rig  # noqa: E402
from motionlap.toolkit.bvh import read_bvh  # noqa: E402
from motionlap.toolkit.cli import main  # noqa: E402
from motionlap.toolkit.io import load_motion, write_outputs  # noqa: E402

HUMANIK = "maya_character_7500_binary.fbx"
HUMANIK_ASCII = "maya_character_6100_ascii.fbx"
BARBARIAN = "blender_293_barbarian_7400_binary.fbx"


def fbx(characters_dir, name):
    return shared_path(characters_dir / "fbx" / name)


def ufbx_world_positions(path, names, frames):
    """Joint positions by ufbx's own scene evaluation (the C library's, not the glTF this
    reader makes): {frame: (J, 3)} at the take's frames."""
    scene = fbx_scene(str(path))
    stack = _all(scene.anim_stacks)[0]
    anim = _own(stack.anim)
    fps = scene.settings.frames_per_second
    out = {}
    for f in frames:
        evaluated = _own(ufbx.evaluate_scene(scene, anim, stack.time_begin + f / fps))
        world = {n.name: _matrix(n.node_to_world)[:3, 3] for n in _all(evaluated.nodes)}
        out[f] = np.array([world[name] for name in names])
    return out


@pytest.mark.parametrize("name", [HUMANIK, HUMANIK_ASCII])
def test_the_humanik_take_read_as_a_clip_and_written_as_bvh(characters_dir, tmp_path, name):
    path = fbx(characters_dir, name)
    m = load_motion(f"{path}#Take 001")
    # the take: 0.0417-5.0 s at the file's 24 frames/s; the skeleton is the 62 bones
    assert m.num_frames == 120 and abs(m.frame_time - 1 / 24) < 1e-7   # float32 key times
    assert m.skeleton.num_joints == 62 and m.skeleton.names[0] == "Character1_Hips"
    assert all(n.startswith("Character1_") and n != "Character1_Reference"
               for n in m.skeleton.names)
    out = tmp_path / "take.bvh"
    write_outputs([(out, m)])
    back = read_bvh(out)
    h = back.skeleton.height()
    assert 1.5 < h < 1.8                    # metres (the file is in centimetres), Y up
    P = back.positions()
    frames = (0, 60, 119)
    ref = ufbx_world_positions(path, back.skeleton.names, frames)
    for f in frames:
        assert np.abs(P[f] - ref[f]).max() <= 1e-4 * h
    assert P[:, :, 1].max() > 0.9 * h       # standing up: the head is high on +Y


def test_binary_and_ascii_are_the_same_clip(characters_dir):
    a = load_motion(fbx(characters_dir, HUMANIK))
    b = load_motion(fbx(characters_dir, HUMANIK_ASCII))
    assert a.skeleton.names == b.skeleton.names
    assert np.abs(a.positions() - b.positions()).max() < 1e-6


def test_info_lists_the_takes(characters_dir, capsys):
    assert main(["info", str(fbx(characters_dir, HUMANIK))]) == 0
    assert "animations: Take 001" in capsys.readouterr().out


def test_the_barbarian_skins_textures_and_control_bones(characters_dir):
    path = fbx(characters_dir, BARBARIAN)
    doc = GltfDocument(path)
    assert len(doc.json["skins"]) == 2                       # body and hair
    assert "cameras" not in doc.json and "extensions" not in doc.json
    names = [doc.node_name(i) for i in range(len(doc.nodes))]
    assert not any(n.lower().startswith(("camera", "light")) for n in names)
    # both textures embedded in the file, PNG, on the body's and the hair's materials
    images = doc.json["images"]
    assert len(images) == 2 and all(doc.image_bytes(i)[0][:4] == b"\x89PNG"
                                    for i in range(len(images)))
    textured = [m["name"] for m in doc.json["materials"]
                if "baseColorTexture" in m["pbrMetallicRoughness"]]
    assert sorted(textured) == ["body", "hair"]
    rig = load_rig(path, require_legs=False, humanoid=False)
    joints = [doc.node_name(int(n)) for n in rig.nodes]
    # the IK helper bones beside the body that no vertex follows are no joints; the two
    # that move some of the feet's vertices (47 and 50) are
    assert "bassin" in joints and "tête" in joints
    assert "jambe gauche.001" not in joints and "jambe droite.001" not in joints
    assert "pied gauche.001" in joints and "pied droit.001" in joints
    assert rig.num_joints < len(_all(fbx_scene(str(path)).bones))
    # the idle take as a clip on that skeleton
    m = load_motion(path)
    assert m.skeleton.num_joints == rig.num_joints and m.num_frames == 63


def test_retarget_a_walk_onto_an_fbx_character_and_write_glb(
        characters_dir, cmu_clip, tmp_path):
    out = tmp_path / "walk.glb"
    clip = cmu_clip("cmu_02_01_walk.bvh")
    assert main(["retarget", str(clip), "--to", str(fbx(characters_dir, HUMANIK)),
                 "--scale", "0.056444", "-o", str(out)]) == 0
    assert validator_or_skip().validate(out)["issues"]["numErrors"] == 0
    doc = GltfDocument(out)
    walk = [a for a in doc.json["animations"] if a.get("name") != "Take 001"]
    assert len(walk) == 1
    times = doc.accessor(walk[0]["samplers"][0]["input"])
    assert len(times) == read_bvh(clip).num_frames


@pytest.mark.parametrize("data,word", [(b"", "Empty file"), (b"hello", "Truncated"),
                                       (None, "truncated file")])
def test_a_bad_fbx_is_one_line_and_exit_2(characters_dir, cmu_clip, tmp_path, capsys, data,
                                          word):
    bad = tmp_path / "bad.fbx"
    whole = fbx(characters_dir, HUMANIK).read_bytes()
    bad.write_bytes(whole[:len(whole) // 2] if data is None else data)
    out = tmp_path / "o.glb"
    assert main(["retarget", str(cmu_clip("cmu_02_01_walk.bvh")), "--to", str(bad),
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.fbx" in err[0] and word in err[0], err
    assert not out.exists()


def test_the_glb_made_of_an_fbx_is_valid(characters_dir, tmp_path):
    validator = validator_or_skip()
    for name in (HUMANIK, BARBARIAN):
        out = tmp_path / (name + ".glb")
        out.write_bytes(fbx_glb(fbx(characters_dir, name)))
        issues = validator.validate(out)["issues"]
        assert issues["numErrors"] == 0, (name, issues["messages"][:5])


def test_a_texture_file_outside_the_fbx_folder_is_not_taken(tmp_path, monkeypatch):
    from types import SimpleNamespace

    from motionlap.toolkit.inputs import ALLOW_OUTSIDE_ENV

    folder, elsewhere = tmp_path / "character", tmp_path / "elsewhere"
    folder.mkdir()
    elsewhere.mkdir()
    (folder / "skin.png").write_bytes(b"\x89PNG inside")
    (elsewhere / "secret.png").write_bytes(b"\x89PNG outside")

    def texture(name):
        return SimpleNamespace(content=b"", relative_filename=name, filename=name,
                               absolute_filename="")
    monkeypatch.delenv(ALLOW_OUTSIDE_ENV, raising=False)
    assert _image_bytes(texture("skin.png"), str(folder)) == b"\x89PNG inside"
    assert _image_bytes(texture(str(elsewhere / "secret.png")), str(folder)) is None
    assert _image_bytes(texture("../elsewhere/secret.png"), str(folder)) is None
    monkeypatch.setenv(ALLOW_OUTSIDE_ENV, "1")
    assert _image_bytes(texture("../elsewhere/secret.png"), str(folder)) == b"\x89PNG outside"
