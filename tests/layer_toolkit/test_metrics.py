"""The edit metrics (motionlap.toolkit.metrics) on the bundled walk: what they see, what they
ignore."""
import numpy as np
import pytest

from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.metrics import (acceleration_change, bone_pairs, foot_skate, pose_distortion,
                                       relative_distance_error)
from motionlap.toolkit.rotations import axis_angle_to_matrix


@pytest.fixture(scope="module")
def walk(bundled_walk):
    m = read_bvh(bundled_walk)
    return m, m.positions()


def test_rde_zero_on_the_clip_and_sees_a_stretched_bone(walk):
    m, P = walk
    assert relative_distance_error(P, m.skeleton) < 1e-12
    Q = P.copy()
    Q[:, m.skeleton.index("LeftHand"):] += [0.5, 0, 0]  # moves the hand and what follows
    assert relative_distance_error(Q, m.skeleton) > 1e-4


def test_bone_pairs_leave_out_the_zero_offsets(walk):
    m, _ = walk
    sk = m.skeleton
    pairs = bone_pairs(sk)
    assert np.array_equal(pairs[:, 0], sk.parents[pairs[:, 1]])
    zero = {sk.names[j] for j in range(1, sk.num_joints) if j not in pairs[:, 1]}
    assert zero == {"LHipJoint", "RHipJoint", "LowerBack", "Neck", "LeftShoulder",
                    "RightShoulder", "LeftFingerBase", "RightFingerBase", "LThumb", "RThumb"}
    # an explicit tolerance above a bone's length drops that bone too
    shin = np.linalg.norm(sk.offsets[sk.index("LeftFoot")])
    assert len(bone_pairs(sk, zero_tolerance=shin * 1.01)) < len(pairs)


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


def test_foot_skate_before_and_after(walk):
    m, P = walk
    same = foot_skate(P, P, m.skeleton, m.frame_time)
    assert set(same) == {"left", "right"}
    for side in same.values():
        assert side["contact_frames"] > 0 and side["travel_after"] == side["travel_before"]
    # dragging the whole clip sideways 0.05 more every frame makes every planted foot slide:
    # at least 0.05 per pair of consecutive contact frames, less what it slid before
    # (a 3 s walk at one cycle per second: at most 4 contact runs per foot)
    step = 0.05
    drift = P + np.arange(len(P))[:, None, None] * np.array([step, 0.0, 0.0])
    moved = foot_skate(P, drift, m.skeleton, m.frame_time)
    for r in moved.values():
        pairs = r["contact_frames"] - 4
        assert r["travel_after"] >= step * pairs - r["travel_before"], r
        assert r["travel_after"] > 3 * r["travel_before"], r
