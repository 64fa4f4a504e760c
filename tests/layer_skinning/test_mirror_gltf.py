"""``mirror`` on a glTF clip (the skinning layer reads it)."""

from helpers import bone_angles, reflected_input, shared_path
from motionlap.toolkit.io import load_motion
from motionlap.toolkit.mirror import mirror_motion, mirror_pairs


def test_a_gltf_clip_with_its_own_joint_frames_mirrors(characters_dir):
    # glTF joints carry their own rest frames: the mirror must not assume BVH's world-aligned ones
    path = shared_path(characters_dir / "robot_expressive" / "RobotExpressive.glb")
    m = load_motion(f"{path}#Walking")
    sk = m.skeleton
    pairs = mirror_pairs(sk)
    assert pairs[sk.index("UpperLeg.L")] == sk.index("UpperLeg.R")
    Q = mirror_motion(m).positions()
    R = reflected_input(m, Q)
    # its central joints are not all on one plane: bone directions are what is reflected
    assert bone_angles(Q, R, sk).mean() < 0.5
