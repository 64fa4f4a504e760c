"""The data model's hierarchy helpers, and SKELETON.json (the bundled character's)."""
import json

import numpy as np
import pytest

from helpers import walkgen, write_json
from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.skeleton import ZERO_OFFSET_FRACTION, Skeleton, end_site_name
from motionlap.toolkit.skeleton_json import read_skeleton_json


def tree(parents, offsets=None):
    """A skeleton of the given parents, unit offsets along +Y unless given."""
    J = len(parents)
    offsets = np.tile([0.0, 1.0, 0.0], (J, 1)) if offsets is None else offsets
    return Skeleton([f"j{j}" for j in range(J)], np.array(parents), offsets,
                    [()] * J, np.zeros(J, bool))


def test_child_lists_and_depths_of_a_tree():
    #      0
    #    / | \
    #   1  4  6
    #  / \  \
    # 2   3  5
    sk = tree([-1, 0, 1, 1, 0, 4, 0])
    assert sk.child_lists() == [[1, 4, 6], [2, 3], [], [], [5], [], []]
    assert sk.depths().tolist() == [0, 1, 2, 2, 1, 2, 1]
    for j in range(sk.num_joints):
        assert sk.child_lists()[j] == sk.children(j).tolist()


def test_child_lists_and_depths_of_a_forest():
    sk = Skeleton.combine([tree([-1, 0, 1]), tree([-1, 0, 0])], ["a:", "b:"])
    assert sk.roots.tolist() == [0, 3]
    assert sk.child_lists() == [[1], [2], [], [4, 5], [], []]
    assert sk.depths().tolist() == [0, 1, 2, 0, 1, 1]


def test_child_lists_and_depths_of_the_cmu_skeleton():
    sk = walkgen.cmu_like_skeleton()
    kids = sk.child_lists()
    assert sorted(j for k in kids for j in k) == list(range(1, sk.num_joints))
    assert all(sk.parents[c] == j for j, k in enumerate(kids) for c in k)
    hips = [sk.names[c] for c in kids[sk.index("Hips")]]
    assert hips == ["LHipJoint", "RHipJoint", "LowerBack"]
    depth = sk.depths()
    assert depth[sk.index("Hips")] == 0 and depth[sk.index("LHipJoint")] == 1
    assert depth[sk.index("LeftToeBase_End")] == 6  # LHipJoint, UpLeg, Leg, Foot, ToeBase, End
    assert all(depth[j] == depth[sk.parents[j]] + 1 for j in range(1, sk.num_joints))


def test_zero_tolerance_is_a_fraction_of_the_height():
    sk = walkgen.cmu_like_skeleton()
    assert sk.zero_tolerance() == ZERO_OFFSET_FRACTION * sk.height()
    assert sk.zero_tolerance() == pytest.approx(1e-6 * sk.height())
    # along another axis, the height (and the tolerance) is that axis' extent
    assert sk.zero_tolerance("+X") == ZERO_OFFSET_FRACTION * sk.height("+X")
    assert sk.zero_tolerance("+X") != sk.zero_tolerance()
    # it scales with the skeleton (units do not matter)
    big = tree([-1, 0, 1], np.array([[0, 0, 0], [0, 2.0, 0], [0, 3.0, 0]]))
    assert big.zero_tolerance() == pytest.approx(5e-6)
    # a flat skeleton still has a positive tolerance
    flat = tree([-1, 0], np.array([[0, 0, 0], [1.0, 0, 0]]))
    assert flat.height() == 0 and 0 < flat.zero_tolerance() < 1e-12


def test_end_site_names_count_the_parents_end_sites():
    names, parents, end = ["Hips", "Leg"], [-1, 0], [False, False]
    for expected in ("Leg_End", "Leg_End2", "Leg_End3"):
        name = end_site_name(names, parents, end, 1)
        assert name == expected
        names.append(name)
        parents.append(1)
        end.append(True)
    # another joint's End Sites do not count, nor do the joint's other children
    names.append("Foot")
    parents.append(1)
    end.append(False)
    assert end_site_name(names, parents, end, 0) == "Hips_End"
    assert end_site_name(names, parents, end, 1) == "Leg_End4"


def test_the_bundled_characters_skeleton_json_is_the_walks_skeleton(bundled_walk):
    path = bundled_walk.parent / "walk_character_skeleton.json"
    sk, meta = read_skeleton_json(path)
    walk = read_bvh(bundled_walk).skeleton
    # End Sites (listed apart in the file) come back depth-first under their parents
    assert sk.names == walk.names
    assert sk.parents.tolist() == walk.parents.tolist()
    assert sk.channels == walk.channels
    assert sk.end_site.tolist() == walk.end_site.tolist()
    assert np.abs(sk.offsets - walk.offsets).max() < 1e-12
    assert meta == {"units": json.loads(path.read_text())["units"], "up_axis": "+Y"}


def test_skeleton_json_end_sites_are_reordered_and_named(tmp_path):
    doc = {"joints": [{"name": "Hips", "parent": None, "position": [0, 10, 0]},
                      {"name": "A", "parent": "Hips", "position": [1, 8, 0]},
                      {"name": "B", "parent": "Hips", "position": [-1, 8, 0]},
                      {"name": "C", "parent": "A", "position": [1, 5, 0]}],
           "end_sites": [{"parent": "C", "position": [1, 4, 0]},
                         {"parent": "B", "position": [-1, 7, 0]},
                         {"parent": "C", "position": [2, 5, 0]}]}
    sk, meta = read_skeleton_json(write_json(tmp_path / "s.json", doc))
    assert sk.names == ["Hips", "A", "C", "C_End", "C_End2", "B", "B_End"]
    assert sk.parents.tolist() == [-1, 0, 1, 2, 2, 0, 5]
    assert sk.end_site.tolist() == [False, False, False, True, True, False, True]
    assert sk.channels[0] == ("Xposition", "Yposition", "Zposition",
                              "Zrotation", "Yrotation", "Xrotation")
    assert sk.channels[1] == ("Zrotation", "Yrotation", "Xrotation") and sk.channels[3] == ()
    assert np.allclose(sk.rest_positions(), [[0, 10, 0], [1, 8, 0], [1, 5, 0], [1, 4, 0],
                                             [2, 5, 0], [-1, 8, 0], [-1, 7, 0]])
    assert meta == {"units": "meters", "up_axis": "+Y"}


@pytest.mark.parametrize("doc,words", [
    ({"joints": []}, "non-empty 'joints'"),
    ({"joints": [{"parent": None, "position": [0, 0, 0]}]}, "joints[0]: expected an object"),
    ({"joints": [{"name": "H", "parent": None, "position": [0, 0, 0]},
                 {"name": "H", "parent": "H", "position": [0, 1, 0]}]}, "joints[1]: joint 'H' is"),
    ({"joints": [{"name": "H", "parent": None, "position": [0, 0, 0]},
                 {"name": "G", "parent": None, "position": [0, 1, 0]}]}, "a second root 'G'"),
    ({"joints": [{"name": "H", "parent": None, "position": [0, 0, 0]},
                 {"name": "A", "parent": "B", "position": [0, 1, 0]}]}, "parent 'B' of 'A'"),
    ({"joints": [{"name": "H", "parent": None, "position": [0, True, 0]}]},
     "joints[0]: expected 'position'"),
    ({"joints": [{"name": "H", "parent": None, "position": [0, 0, 0]}],
      "end_sites": [{"parent": "X", "position": [0, 0, 0]}]}, "end_sites[0]: unknown parent 'X'"),
    ({"joints": [{"name": "H", "parent": None, "position": [0, 0, 0]}],
      "end_sites": [{"parent": "H", "position": [0, 0]}]}, "end_sites[0]: expected 'position'"),
])
def test_skeleton_json_errors_name_the_entry(tmp_path, doc, words):
    path = write_json(tmp_path / "s.json", doc)
    with pytest.raises(MotionlapError) as e:
        read_skeleton_json(path)
    assert e.value.path == str(path) and words in e.value.message, e.value.format()
