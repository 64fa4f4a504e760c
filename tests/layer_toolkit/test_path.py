"""``motionlap path``: a walk bent onto another path through the Laplacian."""
import json

import numpy as np
import pytest

from helpers import run_extra_slides
from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.cli import main
from motionlap.toolkit.contacts import detect_contacts
from motionlap.toolkit.ground_path import follow_path, ground_track
from motionlap.toolkit.metrics import pose_distortion, relative_distance_error

UP = np.array([0.0, 1.0, 0.0])


def arc_for(m, degrees):
    """An arc as long as the clip's ground track, leaving where it starts the way it heads,
    turning ``degrees`` to the left: (dense (5000, 3), points (200, 3))."""
    track, heading = ground_track(m.positions()[:, 0], m.frame_time, UP)
    length = np.linalg.norm(np.diff(track, axis=0), axis=1).sum()
    turn = np.radians(degrees)
    r = length / turn
    left = np.cross(UP, heading[0])

    def at(a):
        return track[0] + r * np.sin(a)[:, None] * heading[0] + \
            r * (1 - np.cos(a))[:, None] * left
    return at(np.linspace(0, turn, 5000)), at(np.linspace(0, turn, 200))


def check_bent(m, out, dense, degrees):
    h = m.skeleton.height()
    P, Q = m.positions(), out.positions()
    hips = Q[:, 0] * [1.0, 0.0, 1.0]
    gap = np.min(np.linalg.norm(hips[:, None] - dense[None], axis=2), axis=1)
    # 5 cm and 10 cm on a 1.7 m body
    assert gap.mean() <= 0.03 * h and gap.max() <= 0.06 * h, (gap.mean() / h, gap.max() / h)
    G0, _ = m.global_transforms()
    G1, _ = out.global_transforms()
    f0, f1 = (G[-1, 0] @ [0.0, 0.0, 1.0] * [1.0, 0.0, 1.0] for G in (G0, G1))
    facing = np.degrees(np.arctan2(np.cross(f0, f1) @ UP, f0 @ f1))
    assert degrees - 15 <= facing <= degrees + 15, facing
    c = detect_contacts(P, m.skeleton, m.frame_time)
    for j, s, e, before, after in run_extra_slides(P, Q, c):
        assert after <= before + 0.003 * h, (m.skeleton.names[j], s, e, before, after)
    assert pose_distortion(P, Q, h).mean() <= 0.01
    assert relative_distance_error(Q, m.skeleton) <= 1e-4


def test_the_bundled_walk_follows_an_arc(bundled_walk):
    m = read_bvh(bundled_walk)
    dense, points = arc_for(m, 60.0)
    out, report = follow_path(m, points)
    assert out.num_frames == m.num_frames
    check_bent(m, out, dense, 60.0)


def test_a_cmu_walk_follows_an_arc_on_the_command_line(cmu_clip, tmp_path):
    clip = cmu_clip("cmu_12_03_walk.bvh")
    m = read_bvh(clip)
    dense, points = arc_for(m, 60.0)
    path, out = tmp_path / "arc.json", tmp_path / "bent.bvh"
    path.write_text(json.dumps({"points": points.tolist()}))
    assert main(["path", str(clip), "--path", str(path), "-o", str(out), "-q"]) == 0
    check_bent(m, read_bvh(out), dense, 60.0)


@pytest.mark.parametrize("doc,word", [
    ({"points": [[0, 0, 0]]}, "2 to"), ({"points": [[0, 0, 0], [1, 0, "a"]]}, "numbers"),
    ({"point": []}, "points"), ([1, 2], "points"), ({"points": [[0, 0, 0], [0, 0, 1e300]]},
                                                    "finite"),
    ({"points": [[0, 0, 0], [0, 0, 40], [0, 0, 0]]}, "turns back")])
def test_a_bad_path_is_one_line_and_exit_2(bundled_walk, tmp_path, capsys, doc, word):
    path, out = tmp_path / "p.json", tmp_path / "out.bvh"
    path.write_text(json.dumps(doc))
    assert main(["path", str(bundled_walk), "--path", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err
    assert not out.exists()
