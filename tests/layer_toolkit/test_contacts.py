"""Foot contacts (motionlap.toolkit.contacts): which joints are feet, when they are planted, the
ground,
the runs of contact frames and how far a planted foot slides."""
import numpy as np
import pytest

from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.contacts import (contact_runs, detect_contacts, foot_joints, ground_height,
                                        joint_slides, leg_length, lowest_height)
from motionlap.toolkit.metrics import foot_skate
from motionlap.toolkit.rotations import axis_angle_to_matrix


def check_contacts_of_a_walk(m, P):
    feet = foot_joints(m.skeleton)
    assert set(feet) == {"left", "right"}
    assert m.skeleton.index("LeftToeBase") in feet["left"]
    contacts = detect_contacts(P, m.skeleton, m.frame_time)
    assert contacts.joints.tolist() == feet["left"].tolist() + feet["right"].tolist()
    slides = joint_slides(P, contacts)
    leg = leg_length(m.skeleton)
    for i, j in enumerate(contacts.joints):
        c = contacts.mask[:, i]
        # a walk: each foot joint is down a large share of the time, and not always
        assert 0.25 * len(P) < c.sum() < 0.8 * len(P), (m.skeleton.names[j], c.sum())
        # during contact a joint barely slides: under 0.2% of a leg per frame
        assert slides[i] / c.sum() < 2e-3 * leg, m.skeleton.names[j]
        # and stays low: within the height threshold of its planted height
        h = P[c, j, 1] - contacts.planted_height[i]
        assert h.max() < contacts.settings.height * leg
        # no run is shorter than the minimum duration
        assert min(len(r) for r in contact_runs(c)) * m.frame_time >= \
            contacts.settings.min_duration - 1e-9
    # the toe stays down after the ankle lifts (heel-off): more toe frames than ankle frames
    for side in ("left", "right"):
        ankle, toe = contacts.of_side(side)[:2]
        assert contacts.mask[:, toe].sum() >= contacts.mask[:, ankle].sum()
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
    c = detect_contacts(P, m.skeleton, m.frame_time).foot("left")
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
    c = detect_contacts(P, m.skeleton, m.frame_time).foot("right")
    assert detect_contacts(Q, m.skeleton, m.frame_time, "+Z").foot("right").tolist() == c.tolist()
    # with the wrong up axis nothing looks planted the same way
    assert detect_contacts(Q, m.skeleton, m.frame_time, "+Y").foot("right").tolist() != c.tolist()
    contacts = detect_contacts(P, m.skeleton, m.frame_time)
    travel = joint_slides(P, contacts).sum()
    assert travel > 0
    assert joint_slides(Q, contacts, "+Z").sum() == pytest.approx(travel, rel=1e-9)
    assert np.array_equal(joint_slides(Q, contacts, np.array([0.0, 0.0, 1.0])),
                          joint_slides(Q, contacts, "+Z"))
    # with the wrong up axis the vertical motion counts as travel
    assert joint_slides(Q, contacts, "+Y").sum() > travel
