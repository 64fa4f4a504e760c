"""Retargeting (motionlap.toolkit.retarget) without ../shared: the bundled walk onto other
proportions.

The thresholds are those of tests/layer_skinning/test_retarget.py (CMU clips onto the
MakeHuman skeletons, in metres), converted to CMU units: the targets here are in the
walk's units.
"""
import pytest

from helpers import check_contacts, check_retargeted, walkgen
from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.retarget import Character, retarget
from motionlap.toolkit.skeleton import Motion, Skeleton

METRE = 1 / walkgen.CMU_UNIT_METRES  # in CMU units
SLACK = 0.01 * METRE
# wide hips, long thighs, short shins, a long back, short forearms
PROPORTIONS = {"LeftUpLeg": 1.6, "RightUpLeg": 1.6, "LeftLeg": 1.35, "RightLeg": 1.35,
               "LeftFoot": 0.85, "RightFoot": 0.85, "Spine": 1.2, "LeftForeArm": 0.8,
               "RightForeArm": 0.8}


def other_body(sk: Skeleton, size: float = 1.0) -> Skeleton:
    offsets = sk.offsets.copy()
    for name, k in PROPORTIONS.items():
        offsets[sk.index(name)] *= k
    return Skeleton(list(sk.names), sk.parents, offsets * size, list(sk.channels), sk.end_site)


@pytest.fixture(scope="module")
def walk(bundled_walk):
    return read_bvh(bundled_walk)


def test_walk_onto_other_proportions_keeps_the_feet_planted(walk):
    target = other_body(walk.skeleton)
    result = retarget([Character(walk, target)])
    r = result.report
    check_retargeted(result, walk, target, 0.01 * METRE)
    c = r["characters"][0]
    assert c["unmapped_target_joints"] == [] and c["leg_ratio"] > 1.1
    check_contacts(c, SLACK)
    # the naive copy, measured the same way, is there beside it: on these legs it skates
    for m in c["contacts"].values():
        assert m["naive"]["travel"] > 2 * m["source_scaled"]["travel"], m


def test_two_bodies_hand_in_hand_keep_what_touched(walk):
    # a partner walking in step on the right: A's right hand near B's left hand
    translations = walk.translations.copy()
    translations[:, 0] -= [8.5, 0.0, 0.0]
    partner = Motion(walk.skeleton, walk.rotations, translations, walk.frame_time)
    result = retarget([Character(walk, other_body(walk.skeleton, 0.9)),
                       Character(partner, other_body(walk.skeleton, 1.1))])
    r = result.report
    assert r["rde"] <= 1e-4
    i = r["interactions"]
    assert i["pairs"] > 0
    assert i["error_max"] <= 0.02 * METRE
    assert i["naive_error_max"] > 0.05 * METRE  # the copy alone loses the contact
    for c in r["characters"]:
        check_contacts(c, SLACK)
