import numpy as np
import pytest

from toolkit.bvh import read_bvh
from toolkit.contacts import detect_contacts, foot_joints, horizontal_travel
from toolkit.metrics import acceleration_change, foot_skate, pose_distortion, relative_distance_error
from toolkit.rotations import axis_angle_to_matrix


@pytest.fixture(scope="module")
def walk(cmu_clip):
    m = read_bvh(cmu_clip("cmu_02_01_walk.bvh"))
    return m, m.positions()[1:]


def test_rde_zero_on_the_clip_and_sees_a_stretched_bone(walk):
    m, P = walk
    assert relative_distance_error(P, m.skeleton) < 1e-12
    Q = P.copy()
    Q[:, m.skeleton.index("LeftHand"):] += [0.5, 0, 0]  # moves the hand and what follows
    assert relative_distance_error(Q, m.skeleton) > 1e-4


def test_pose_distortion_ignores_rigid_motion_but_not_bending(walk):
    m, P = walk
    h = m.skeleton.height()
    R = axis_angle_to_matrix([0.3, 1, 0.2], 70)
    moved = P @ R.T + [5, 1, -3]
    assert pose_distortion(P, moved, h).max() < 1e-12
    bent = P.copy()
    bent[:, m.skeleton.index("RightForeArm")] += [0, 2, 0]
    assert pose_distortion(P, bent, h).min() > 1e-3


def test_acceleration_change_zero_for_translation_only(walk):
    m, P = walk
    assert acceleration_change(P, P + [1, 2, 3], m.frame_time) < 1e-6
    wobble = P + 0.1 * np.sin(np.arange(len(P)))[:, None, None]
    assert acceleration_change(P, wobble, m.frame_time) > 1.0


def test_contacts_on_a_real_walk(walk):
    m, P = walk
    feet = foot_joints(m.skeleton)
    assert set(feet) == {"left", "right"}
    assert m.skeleton.index("LeftToeBase") in feet["left"]
    for side, joints in feet.items():
        c = detect_contacts(P, joints, m.frame_time, height=m.skeleton.height())
        # a 2.9 s walk: each foot is down a large share of the time, and not always
        assert 0.25 * len(P) < c.sum() < 0.8 * len(P), (side, c.sum())
        # during contact the foot barely slides: under 1 cm per frame in CMU units (1/0.056 m)
        travel = horizontal_travel(P, joints, c)
        assert travel / c.sum() < 0.01 / 0.056444
    sk = foot_skate(P, P, m.skeleton, m.frame_time)
    assert sk["left"]["travel_after"] == sk["left"]["travel_before"]


def test_feet_found_in_3dsmax_naming(cmu_clip):
    m = read_bvh(cmu_clip("cmu_131_01_start_walk_stop.bvh"))
    feet = foot_joints(m.skeleton)
    assert "RightAnkle" in [m.skeleton.names[j] for j in feet["right"]]
