"""``motionlap loop``: frames A..B made a seamless cycle through the Laplacian."""
import numpy as np
import pytest

from helpers import run_extra_slides
from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.cli import main
from motionlap.toolkit.contacts import detect_contacts
from motionlap.toolkit.loop import loop_motion
from motionlap.toolkit.metrics import relative_distance_error
from motionlap.toolkit.rotations import axis_angle_to_matrix


def body_frame(m):
    """Joints relative to the root, turned to the root's heading (Y up): (F, J, 3)."""
    P = m.positions()
    G, _ = m.global_transforms()
    fwd = G[:, 0] @ np.array([0.0, 0.0, 1.0])
    yaw = np.degrees(np.arctan2(fwd[:, 0], fwd[:, 2]))
    R = axis_angle_to_matrix(np.array([0.0, 1.0, 0.0]), -yaw)
    return np.einsum("fab,fjb->fja", R, P - P[:, :1])


def frame_accelerations(X, cyclic):
    """Per frame, the RMS over joints of the second difference (played in a loop if cyclic)."""
    if cyclic:
        X = np.concatenate([X[-1:], X, X[:1]])
    a = np.linalg.norm(X[2:] - 2 * X[1:-1] + X[:-2], axis=2)
    return np.sqrt((a ** 2).mean(axis=1))


def seam_ratio(stretch, looped):
    """The largest frame acceleration of the loop played in a loop, over the stretch's own
    99th percentile (in the body's frame)."""
    p99 = np.percentile(frame_accelerations(body_frame(stretch), False), 99)
    return frame_accelerations(body_frame(looped), True).max() / p99


def extra_slide(stretch, looped):
    P, Q = stretch.positions(), looped.positions()
    c = detect_contacts(P, stretch.skeleton, stretch.frame_time)
    return max((after - before for *_, before, after in run_extra_slides(P, Q, c)),
               default=0.0)


def test_the_bundled_walk_loops_seamlessly_where_its_poses_meet(bundled_walk):
    m = read_bvh(bundled_walk)
    h, fps = m.skeleton.height(), round(1 / m.frame_time)
    loop = loop_motion(m, 10, 10 + 2 * fps - 1, search=True)
    stretch = m.slice(loop.first, loop.last + 1)
    assert loop.motion.num_frames == loop.last - loop.first + 1
    assert abs(loop.first - 10) <= fps // 2 and abs(loop.last - (10 + 2 * fps - 1)) <= fps // 2
    assert seam_ratio(stretch, loop.motion) <= 2.0
    assert seam_ratio(stretch, stretch) > 2.0 or loop.seam_jump < 1e-3 * h
    assert relative_distance_error(loop.motion.positions(), m.skeleton) <= 1e-4
    assert extra_slide(stretch, loop.motion) <= 0.003 * h
    # the walk walks on: a cycle travels what the root did from A to the frame after B
    P = m.positions()
    step = P[loop.last + 1, 0] - P[loop.first, 0]
    assert np.linalg.norm((loop.travel - step)[[0, 2]]) <= 0.02 * h


def test_a_cmu_walk_loop_with_search_on_the_command_line(cmu_clip, tmp_path, capsys):
    clip = cmu_clip("cmu_12_03_walk.bvh")
    out = tmp_path / "loop.bvh"
    assert main(["loop", str(clip), "--frames", "100:339", "--search", "-o", str(out)]) == 0
    said = capsys.readouterr().out
    assert "searched from 100:339" in said
    m, back = read_bvh(clip), read_bvh(out)
    first = int(said.split("frames ")[1].split(":")[0])
    stretch = m.slice(first, first + back.num_frames)
    assert seam_ratio(stretch, back) <= 2.0
    assert extra_slide(stretch, back) <= 0.006 * m.skeleton.height()


def warped_extra_slide(m, loop):
    """The largest extra slide of the clip's contact runs over the frames the loop plays,
    each run taken to the loop's frames through the time warp."""
    P, Q = m.positions()[loop.first:loop.played_last + 1], loop.motion.positions()
    c = detect_contacts(P, m.skeleton, m.frame_time)
    worst = 0.0
    for col, s, e in c.runs():
        s2, e2 = int(np.ceil(s / loop.speed)), min(int(np.floor(e / loop.speed)), len(Q) - 1)
        if e2 > s2:
            j = int(c.joints[col])
            before, after = (float(np.linalg.norm(np.diff(X[a:b + 1, j][:, [0, 2]], axis=0),
                                                  axis=1).sum())
                             for X, a, b in ((P, s, e), (Q, s2, e2)))
            worst = max(worst, after - before)
    return worst


@pytest.mark.parametrize("name,first", [("cmu_12_03_walk.bvh", 100), ("cmu_02_01_walk.bvh", 5)])
def test_a_plain_loop_is_time_warped_to_its_cycle(cmu_clip, name, first):
    # a 2-second stretch that ends in another phase of the gait than it starts: no edit
    # joins the two with the feet planted, so the stretch's cycle is played over its frames
    m = read_bvh(cmu_clip(name))
    last = first + 239
    loop = loop_motion(m, first, last)
    stretch = m.slice(first, last + 1)
    assert (loop.first, loop.last, loop.motion.num_frames) == (first, last, 240)
    assert loop.speed != 1.0 and loop.played_last != last
    assert abs(loop.speed - (loop.played_last + 1 - first) / 240) < 1e-12
    assert seam_ratio(stretch, stretch) > 10.0
    assert seam_ratio(stretch, loop.motion) <= 2.0
    assert warped_extra_slide(m, loop) <= 0.006 * m.skeleton.height()
    assert relative_distance_error(loop.motion.positions(), m.skeleton) <= 1e-4


def test_a_stretch_that_is_a_cycle_is_barely_warped(cmu_clip):
    m = read_bvh(cmu_clip("cmu_12_03_walk.bvh"))
    found = loop_motion(m, 100, 339, search=True)
    assert found.speed == 1.0
    loop = loop_motion(m, found.first, found.last)
    assert abs(loop.speed - 1.0) <= 0.03, loop.speed


def test_the_command_says_how_it_warped(cmu_clip, tmp_path, capsys):
    out = tmp_path / "loop.bvh"
    assert main(["loop", str(cmu_clip("cmu_12_03_walk.bvh")), "--frames", "100:339",
                 "-o", str(out)]) == 0
    said = capsys.readouterr().out
    assert "time-warped to their cycle: frames 100:" in said and "played at speed" in said
    assert read_bvh(out).num_frames == 240


@pytest.mark.parametrize("frames,word", [("100:150", "at least 1 s"), ("100", "FIRST:LAST"),
                                         ("300:100", "first <= last"), ("0:9999", "last <")])
def test_a_bad_loop_is_one_line_and_exit_2(bundled_walk, tmp_path, capsys, frames, word):
    out = tmp_path / "out.bvh"
    assert main(["loop", str(bundled_walk), "--frames", frames, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err
    assert not out.exists()
