"""Retargeting CMU clips onto the MakeHuman adult and child (issue 5's properties)."""
import json

import pytest

from helpers import check_contacts, check_retargeted
from motionlap.toolkit.bvh import read_bvh
from motionlap.skinning.files import load_target_skeleton
from motionlap.toolkit.cli import main
from motionlap.toolkit.retarget import Character, joint_map, retarget

CMU_TO_M = 0.056444
SLACK = 0.01  # metres


@pytest.fixture(scope="module")
def targets(meshes_dir):
    return {n: load_target_skeleton(str(meshes_dir / f"mh_{n}_skeleton.json"))
            for n in ("adult_male", "child")}


@pytest.mark.parametrize("clip", ["cmu_02_01_walk.bvh", "cmu_12_03_walk.bvh"])
@pytest.mark.parametrize("who", ["adult_male", "child"])
def test_walk_onto_makehuman(cmu_clip, targets, clip, who, tmp_path):
    src = read_bvh(cmu_clip(clip))
    tgt = targets[who]
    result = retarget([Character(src, tgt, CMU_TO_M)])
    r = result.report
    check_retargeted(result, src, tgt, 0.01)
    check_contacts(r["characters"][0], SLACK)
    # the naive copy, measured the same way, is there beside it
    assert all("naive" in m for m in r["characters"][0]["contacts"].values())


def test_names_differ_between_conversions(cmu_clip, targets):
    src = read_bvh(cmu_clip("cmu_131_01_start_walk_stop.bvh"))  # 3dsMax naming
    jmap = joint_map(src.skeleton, targets["adult_male"])
    names = {t: src.skeleton.names[s] for t, s in zip(targets["adult_male"].names, jmap) if s >= 0}
    assert names["RightFoot"] == "RightAnkle" and names["LeftForeArm"] == "LeftElbow"


def test_two_person_take_keeps_what_touched(cmu_clip, targets):
    a = read_bvh(cmu_clip("cmu_20_03_link_arms_walk_subjA.bvh"))
    b = read_bvh(cmu_clip("cmu_21_03_link_arms_walk_subjB.bvh"))
    result = retarget([Character(a, targets["child"], CMU_TO_M),
                       Character(b, targets["adult_male"], CMU_TO_M)])
    r = result.report
    assert r["rde"] <= 1e-4
    i = r["interactions"]
    assert i["pairs"] > 0
    assert i["error_max"] <= 0.02
    assert i["naive_error_max"] > 0.05  # the copy alone loses the contact
    for c in r["characters"]:
        check_contacts(c, SLACK)


def test_cli_writes_bvh_report_and_rejects_unit_mismatch(cmu_clip, meshes_dir, tmp_path, capsys):
    clip = cmu_clip("cmu_02_03_run_jog.bvh")
    to = meshes_dir / "mh_child_skeleton.json"
    out, rep = tmp_path / "o.bvh", tmp_path / "r.json"
    assert main(["retarget", str(clip), "--to", str(to), "-o", str(out)]) == 2
    assert "--scale" in capsys.readouterr().err and not out.exists()
    assert main(["retarget", str(clip), "--to", str(to), "-o", str(out), "--scale",
                 str(CMU_TO_M), "--report", str(rep)]) == 0
    m = read_bvh(out)
    assert m.skeleton.names == load_target_skeleton(str(to)).names
    assert json.loads(rep.read_text())["rde"] <= 1e-4


def test_a_clip_on_another_rig_is_told_to_retarget_first(cmu_clip, characters_dir, tmp_path,
                                                         capsys):
    """skin, render/view --character: one message, saying what to do."""
    from motionlap.skinning.rig import load_rig
    from motionlap.skinning.rig_retarget import attach_motion
    from motionlap.toolkit.cli import main as cli
    from motionlap.toolkit.errors import MotionlapError
    from motionlap.toolkit.io import load_motion
    from motionlap.toolkit.paths import DATA_DIR

    clip = cmu_clip("cmu_02_01_walk.bvh")
    out = tmp_path / "x.glb"
    assert cli(["skin", str(DATA_DIR / "walk_character.obj"), "--skeleton",
                str(DATA_DIR / "walk_character_skeleton.json"), "--motion", str(clip),
                "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "retarget it onto the skeleton first (motionlap retarget CLIP --to SKELETON" in err
    assert not out.exists()
    rig = load_rig(characters_dir / "kaykit_manny" / "manny_med_mod.gltf")
    with pytest.raises(MotionlapError) as e:
        attach_motion(rig, load_motion(clip).skeleton)
    assert "retarget it onto the character first (motionlap retarget CLIP --to CHARACTER" \
        in e.value.message


def test_every_way_to_skin_has_the_one_default_method():
    """skin, retarget --mesh, view --mesh, batch and the API: bind.DEFAULT_METHOD."""
    import inspect

    import motionlap
    from motionlap.batch.jobs import skin_job
    from motionlap.skinning import files, live
    from motionlap.skinning.bind import DEFAULT_METHOD, bind
    from motionlap.toolkit.cli import build_parser

    def default(f):
        return inspect.signature(f).parameters["method"].default

    for f in (bind, files.skin, files.skin_payloads, files.retarget_files, live.LiveMesh,
              skin_job, motionlap.skin):
        assert default(f) == DEFAULT_METHOD, f
    parser = build_parser()
    for argv in (["skin", "m.obj", "--skeleton", "s.json", "--motion", "c.bvh", "-o", "o.glb"],
                 ["retarget", "c.bvh", "--to", "s.json", "-o", "o.bvh"]):
        assert parser.parse_args(argv).method == DEFAULT_METHOD
