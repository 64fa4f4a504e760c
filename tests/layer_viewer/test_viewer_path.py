"""The root's ground track in the viewer's session: a path given, undone, saved and replayed
(the window's drag of a handle is tested in ``test_viewer.py``)."""
import json

import numpy as np
import pytest

from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.cli import main
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.ground_path import ground_track
from motionlap.viewer import scene as sc
from motionlap.viewer.session import ViewerSession

UP = np.array([0.0, 1.0, 0.0])


def bent_track(m):
    """The clip's own ground track with its middle pushed sideways by a fifth of the height."""
    track, heading = ground_track(m.positions()[:, 0], m.frame_time, UP)
    at, handles = sc.path_handles(track, 5)
    moves = np.zeros_like(handles)
    moves[2] = 0.2 * m.skeleton.height() * np.cross(UP, heading[len(track) // 2])
    return track, sc.moved_track(track, at, moves), moves[2]


def test_handles_drag_the_track_to_their_neighbours_only():
    track = np.stack([np.linspace(0, 10, 101), np.zeros(101), np.zeros(101)], axis=1)
    at, handles = sc.path_handles(track, 5)
    assert np.allclose(handles[:, 0], [0, 2.5, 5, 7.5, 10]) and np.allclose(at, handles[:, 0])
    moves = np.zeros((5, 3))
    moves[2] = [0.0, 0.0, 1.0]
    bent = sc.moved_track(track, at, moves)
    assert np.allclose(bent[50], [5, 0, 1])                       # the handle itself
    assert np.allclose(bent[:26], track[:26]) and np.allclose(bent[75:], track[75:])
    assert np.isclose(bent[40, 2], 3 * 0.6 ** 2 - 2 * 0.6 ** 3)   # smoothstep in between
    assert np.allclose(bent[49:52, 2], 1.0, atol=6e-3)            # no corner at the handle


def test_a_ray_meets_the_ground_under_the_pixel():
    view = np.eye(4)
    view[2, 3] = -10.0              # the camera at z = 10, looking down -z
    f = 1 / np.tan(np.radians(25))
    proj = np.array([[f, 0, 0, 0], [0, f, 0, 0], [0, 0, -1.002, -0.2002], [0, 0, -1, 0]])
    hit = sc.ray_on_plane((50.0, 50.0), view, proj, 100, 100, np.array([0.0, 0, 1]), 2.0)
    assert np.allclose(hit, [0, 0, 2], atol=1e-9)
    px, _ = sc.project(np.array([[1.0, -1.0, 2.0]]), view, proj, 100, 100)
    assert np.allclose(sc.ray_on_plane(tuple(px[0]), view, proj, 100, 100,
                                       np.array([0.0, 0, 1]), 2.0), [1, -1, 2])


def test_a_path_walks_the_clip_and_the_constraints_ride_on_it(cmu_clip, tmp_path):
    clip = cmu_clip("cmu_02_01_walk.bvh")
    m = read_bvh(clip)
    s = ViewerSession(clip, m, out_dir=tmp_path)
    track, bent, push = bent_track(m)
    assert np.allclose(s.ground_track(), track)
    s.set_offset(200, "RightHand", [0.0, 2.0, 0.0], commit=True)
    s.set_path(bent[::6])
    P0, P = m.positions(), s.outcome.positions
    mid = m.num_frames // 2
    moved = (P[mid, 0] - P0[mid, 0]) @ push / np.linalg.norm(push)
    assert moved > 0.6 * np.linalg.norm(push), moved      # the hips went where the track went
    hand = m.skeleton.index("RightHand")
    # the hand's offset is from the walked clip, not from the clip as read
    assert np.allclose(P[200, hand] - s.positions[200, hand], [0, 2, 0], atol=0.05)
    paths = s.save()
    doc = json.loads(paths["edits"].read_text())
    assert len(doc["path"]["points"]) == len(bent[::6])
    # motionlap edit replays the saved session: the path, then the constraints
    assert main(["edit", str(clip), "--edits", str(paths["edits"]), "-o",
                 str(tmp_path / "replay.bvh"), "-q"]) == 0
    replay = read_bvh(tmp_path / "replay.bvh").positions()
    assert np.abs(replay - read_bvh(paths["bvh"]).positions()).max() < 1e-4 * m.skeleton.height()
    # undo gives the clip its own track back; redo the path again
    assert s.undo() and s.path is None and np.allclose(s.positions, P0)
    assert s.redo() and s.path is not None
    assert np.abs(s.outcome.positions - P).max() < 1e-6 * m.skeleton.height()


def test_a_path_that_cannot_be_walked_changes_nothing(cmu_clip, tmp_path):
    clip = cmu_clip("cmu_02_01_walk.bvh")
    m = read_bvh(clip)
    s = ViewerSession(clip, m, out_dir=tmp_path)
    track = s.ground_track()
    back = np.concatenate([track[:100], track[99::-1]])       # turns back on itself at once
    with pytest.raises(MotionlapError, match="turns back"):
        s.set_path(back)
    assert s.path is None and not s.undo_stack and np.allclose(s.positions, m.positions())


@pytest.mark.parametrize("value,word", [([[0, 0, 0], [1, 0, 0]], 'expected {"points"'),
                                        ({"points": [[0, 0, 0]]}, "list of 2 to"),
                                        ({"points": [[0, 0], [1, 0]]}, "points[0]")])
def test_a_bad_path_in_edits_json_is_one_line(bundled_walk, tmp_path, capsys, value, word):
    edits = tmp_path / "e.json"
    edits.write_text(json.dumps({"constraints": [], "path": value}))
    out = tmp_path / "o.bvh"
    assert main(["edit", str(bundled_walk), "--edits", str(edits), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0] and "path" in err[0], err
    assert not out.exists()


def test_a_clip_in_place_has_a_track_that_goes_nowhere(bundled_walk, tmp_path):
    from motionlap.toolkit.skeleton import Motion

    m = read_bvh(bundled_walk)
    trans = m.translations.copy()
    trans[:, 0] = trans[0, 0]               # the root stays where it starts
    still = Motion(m.skeleton, m.rotations, trans, m.frame_time)
    s = ViewerSession(bundled_walk, still, out_dir=tmp_path)
    track = s.ground_track()
    assert track.shape == (m.num_frames, 3) and sc.arc_lengths(track)[-1] < 1e-9
