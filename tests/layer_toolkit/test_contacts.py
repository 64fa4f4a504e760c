"""Foot contacts (toolkit.contacts): which joints are feet, when they are planted, the ground,
the runs of contact frames and how far a planted foot slides."""
import numpy as np
import pytest

from toolkit.bvh import read_bvh
from toolkit.contacts import (contact_runs, detect_contacts, foot_joints, ground_height,
                              horizontal_travel, lowest_height)
from toolkit.metrics import foot_skate
from toolkit.rotations import axis_angle_to_matrix


def check_contacts_of_a_walk(m, P):
    feet = foot_joints(m.skeleton)
    assert set(feet) == {"left", "right"}
    assert m.skeleton.index("LeftToeBase") in feet["left"]
    for side, joints in feet.items():
        c = detect_contacts(P, joints, m.frame_time, height=m.skeleton.height())
        # a 3 s walk: each foot is down a large share of the time, and not always
        assert 0.25 * len(P) < c.sum() < 0.8 * len(P), (side, c.sum())
        # during contact the foot barely slides: under 1 cm per frame in CMU units (1/0.056 m)
        travel = horizontal_travel(P, joints, c)
        assert travel / c.sum() < 0.01 / 0.056444
    sk = foot_skate(P, P, m.skeleton, m.frame_time)
    assert sk["left"]["travel_after"] == sk["left"]["travel_before"]


def test_contacts_on_a_real_walk(cmu_clip):
    m = read_bvh(cmu_clip("cmu_02_01_walk.bvh"))
    check_contacts_of_a_walk(m, m.positions()[1:])  # frame 0 is CMU's T-pose


def test_contacts_on_the_bundled_walk(bundled_walk):
    m = read_bvh(bundled_walk)
    check_contacts_of_a_walk(m, m.positions())


def test_feet_found_in_3dsmax_naming(cmu_clip):
    m = read_bvh(cmu_clip("cmu_131_01_start_walk_stop.bvh"))
    feet = foot_joints(m.skeleton)
    assert "RightAnkle" in [m.skeleton.names[j] for j in feet["right"]]


@pytest.mark.parametrize("contact,runs", [
    ([], []),
    ([0, 0, 0], []),
    ([1, 1, 1], [[0, 1, 2]]),
    ([0, 1, 1, 0, 1], [[1, 2], [4]]),
    ([1, 0, 0, 1, 1, 0, 1, 1, 1], [[0], [3, 4], [6, 7, 8]]),
])
def test_contact_runs(contact, runs):
    got = contact_runs(np.array(contact, dtype=bool))
    assert [r.tolist() for r in got] == runs
    assert all(r.dtype.kind == "i" for r in got)


def test_contact_runs_of_a_detected_walk(bundled_walk):
    m = read_bvh(bundled_walk)
    P = m.positions()
    c = detect_contacts(P, foot_joints(m.skeleton)["left"], m.frame_time,
                        height=m.skeleton.height())
    runs = contact_runs(c)
    # the runs are the contact frames, in order, each consecutive, split at the gaps
    assert np.array_equal(np.concatenate(runs), np.flatnonzero(c))
    assert all(np.all(np.diff(r) == 1) for r in runs)
    assert all(b[0] - a[-1] > 1 for a, b in zip(runs, runs[1:]))
    # one stance per gait cycle: 3 s at one cycle per second
    assert 3 <= len(runs) <= 4


def test_ground_and_travel_along_any_up_axis(bundled_walk):
    m = read_bvh(bundled_walk)
    P = m.positions()
    feet = foot_joints(m.skeleton)
    both = np.concatenate(list(feet.values()))
    low = lowest_height(P, both)
    assert np.array_equal(low, P[:, both, 1].min(axis=1))
    ground = ground_height(P, both)
    assert ground == np.percentile(low, 2)
    # the toe joints of a flat foot of the generated walk are on the floor y = 0
    # (scripts/walkgen.py: procedural_walk)
    assert abs(ground) < 1e-3
    # the same clip turned so that +Z is up: the same ground and the same travel,
    # whether the up axis is named or given as a vector
    R = axis_angle_to_matrix([1, 0, 0], 90)  # y -> z
    Q = P @ R.T
    assert ground_height(Q, both, "+Z") == pytest.approx(ground, abs=1e-9)
    assert ground_height(Q, both, np.array([0.0, 0.0, 1.0])) == ground_height(Q, both, "+Z")
    c = detect_contacts(P, feet["right"], m.frame_time, height=m.skeleton.height())
    assert detect_contacts(Q, feet["right"], m.frame_time, "+Z",
                           height=m.skeleton.height()).tolist() == c.tolist()
    travel = horizontal_travel(P, feet["right"], c)
    assert travel > 0
    assert horizontal_travel(Q, feet["right"], c, "+Z") == pytest.approx(travel, rel=1e-9)
    assert horizontal_travel(Q, feet["right"], c, np.array([0.0, 0.0, 1.0])) == \
        horizontal_travel(Q, feet["right"], c, "+Z")
    # with the wrong up axis the vertical motion counts as travel
    assert horizontal_travel(Q, feet["right"], c, "+Y") > travel
