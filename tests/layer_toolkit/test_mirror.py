"""``motionlap mirror``: left and right exchanged across the body's sagittal plane."""
import numpy as np
import pytest

from helpers import bone_angles, reflected_input
from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.cli import main
from motionlap.toolkit.mirror import mirror_motion, swapped_name


def test_side_names_of_the_common_schemes_swap():
    assert [swapped_name(n) for n in ("LeftUpLeg", "mixamorig:RightHand", "RHipJoint",
                                      "thigh_l", "upperarm_r", "Hand.R", "J_Bip_L_UpperLeg",
                                      "Bip01 L Thigh", "Spine", "Hips", "Root")] == \
        ["RightUpLeg", "mixamorig:LeftHand", "LHipJoint", "thigh_r", "upperarm_l", "Hand.L",
         "J_Bip_R_UpperLeg", "Bip01 R Thigh", "Spine", "Hips", "Root"]


def test_the_bundled_walk_mirrored_twice_is_itself_and_its_feet_swap(bundled_walk):
    m = read_bvh(bundled_walk)
    h = m.skeleton.height()
    once = mirror_motion(m)
    assert np.abs(mirror_motion(once).positions() - m.positions()).max() < 1e-6 * h
    Q = once.positions()
    R = reflected_input(m, Q)
    assert np.abs(Q - R).max() < 1e-6 * h
    lf = m.skeleton.index("LeftFoot")
    # the left foot now does what the right foot did, reflected (R's left foot is the input's
    # right), not what it did itself
    assert np.abs(Q[:, lf] - m.positions()[:, lf]).max() > 0.05 * h


@pytest.mark.parametrize("clip", ["cmu_02_01_walk.bvh", "cmu_05_03_dance_arabesque_turn.bvh",
                                  "cmu_131_02_start_walk_stop.bvh"])
def test_a_cmu_clip_mirrored_reflects_every_bone_and_the_hips_path(cmu_clip, clip, tmp_path):
    out = tmp_path / "mirrored.bvh"
    assert main(["mirror", str(cmu_clip(clip)), "-o", str(out), "-q"]) == 0
    m, back = read_bvh(cmu_clip(clip)), read_bvh(out)
    h = m.skeleton.height()
    Q = back.positions()
    R = reflected_input(m, Q)
    # CMU's left and right bones differ in length: directions are reflected, not positions
    assert bone_angles(Q, R, m.skeleton).mean() < 0.5
    assert np.abs(Q[:, 0] - R[:, 0]).max() < 1e-3 * h
    # the written Euler channels are continuous: no frame-to-frame jump larger than the
    # input's own (a wrapped angle or a flipped branch would jump by 180-360 degrees)
    rot_cols = [i for i, c in enumerate(channel_names(m.skeleton)) if "rotation" in c]
    jumps = [np.abs(np.diff(x.source_channels, axis=0))[:, rot_cols].max() for x in (m, back)]
    assert jumps[1] <= jumps[0] + 10.0, jumps


def channel_names(sk):
    return [c for j in range(sk.num_joints) for c in sk.channels[j]]


def test_a_skeleton_without_sides_is_one_line_and_exit_2(tmp_path, capsys):
    clip = tmp_path / "chain.bvh"
    clip.write_text("HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition "
                    "Zposition Zrotation Xrotation Yrotation\n JOINT b\n {\n  OFFSET 0 1 0\n"
                    "  CHANNELS 3 Zrotation Xrotation Yrotation\n  End Site\n  {\n   OFFSET 0 1 0"
                    "\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333\n"
                    "0 0 0 0 0 0 0 0 0\n0 0 0 0 0 0 0 0 0\n")
    out = tmp_path / "out.bvh"
    assert main(["mirror", str(clip), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "left" in err[0], err
    assert not out.exists()
