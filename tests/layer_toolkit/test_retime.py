"""``motionlap retime``: another speed at the same frame rate."""
import numpy as np
import pytest

from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.cli import main
from motionlap.toolkit.contacts import detect_contacts
from motionlap.toolkit.metrics import relative_distance_error
from motionlap.toolkit.retime import retime_motion


def extra_slide(m, out, speed):
    """The most any contact run of the input slides more in the output (its frames / speed)."""
    P, Q = m.positions(), out.positions()
    c = detect_contacts(P, m.skeleton, m.frame_time)
    worst = 0.0
    for col, s, e in c.runs():
        j = c.joints[col]
        a, b = int(np.ceil(s / speed)), int(np.floor(e / speed))
        if b > a:
            travel = [np.linalg.norm(np.diff(X[f0:f1 + 1, j][:, [0, 2]], axis=0), axis=1).sum()
                      for X, f0, f1 in ((P, s, e), (Q, a, b))]
            worst = max(worst, travel[1] - travel[0])
    return worst


@pytest.mark.parametrize("speed", [0.5, 2.0, 0.8])
def test_the_bundled_walk_retimed_keeps_its_frames_bones_and_stances(bundled_walk, speed):
    m = read_bvh(bundled_walk)
    h = m.skeleton.height()
    out = retime_motion(m, speed=speed)
    assert out.frame_time == m.frame_time
    assert out.num_frames == int(np.floor((m.num_frames - 1) / speed + 1e-9)) + 1
    P, Q = m.positions(), out.positions()
    i = np.arange(out.num_frames)
    on = np.flatnonzero(np.abs(i * speed - np.round(i * speed)) < 1e-9)
    assert len(on) >= 2
    assert np.abs(Q[on] - P[np.round(on * speed).astype(int)]).max() < 1e-9 * h
    # between input frames: rotations on the sphere, bones exact, nothing leaves the neighbours
    assert relative_distance_error(Q, m.skeleton) < 1e-9
    k = np.minimum(np.floor(i * speed).astype(int), m.num_frames - 2)
    reach = np.linalg.norm(P[k + 1] - P[k], axis=2).max(axis=1) + 1e-9 * h
    assert np.all(np.linalg.norm(Q - P[k], axis=2).max(axis=1) <= reach * 1.01)
    assert extra_slide(m, out, speed) <= 1e-3 * h


@pytest.mark.parametrize("speed", ["0.5", "2"])
def test_a_cmu_walk_retimed_on_the_command_line(cmu_clip, tmp_path, speed):
    out = tmp_path / "retimed.bvh"
    clip = cmu_clip("cmu_12_03_walk.bvh")
    assert main(["retime", str(clip), "--speed", speed, "-o", str(out), "-q"]) == 0
    m, back = read_bvh(clip), read_bvh(out)
    S = float(speed)
    assert back.num_frames == int((m.num_frames - 1) // S) + 1
    assert abs(back.frame_time - m.frame_time) < 1e-9
    i = np.arange(back.num_frames)
    on = np.flatnonzero(np.abs(i * S - np.round(i * S)) < 1e-9)
    # frames on input frames equal them (within the file's 6 decimals)
    assert np.abs(back.positions()[on] - m.positions()[np.round(on * S).astype(int)]).max() \
        < 1e-4 * m.skeleton.height()
    assert extra_slide(m, back, S) <= 0.003 * m.skeleton.height()


def test_a_duration_asks_for_its_speed(bundled_walk, tmp_path):
    m = read_bvh(bundled_walk)
    out = retime_motion(m, duration=2.0)
    assert abs((out.num_frames - 1) * out.frame_time - 2.0) <= m.frame_time / 2


@pytest.mark.parametrize("args,word", [(["--speed", "0"], "speed"), (["--speed", "-1"], "speed"),
                                       (["--speed", "1e-12"], "frames"),
                                       (["--duration", "0"], "duration"), ([], "speed")])
def test_a_bad_speed_is_one_line_and_exit_2(bundled_walk, tmp_path, capsys, args, word):
    out = tmp_path / "out.bvh"
    assert main(["retime", str(bundled_walk), "-o", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err
    assert not out.exists()
