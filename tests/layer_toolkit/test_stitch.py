"""``motionlap stitch``: each clip continues the one before it through the Laplacian."""
import numpy as np
import pytest

from motionlap.toolkit.bvh import read_bvh, write_bvh
from motionlap.toolkit.cli import main
from motionlap.toolkit.metrics import pose_distortion, relative_distance_error
from motionlap.toolkit.rotations import axis_angle_to_matrix
from motionlap.toolkit.stitch import carry_motion, stitch_motions


def frame_accelerations(P):
    a = np.linalg.norm(P[2:] - 2 * P[1:-1] + P[:-2], axis=2)
    return np.sqrt((a ** 2).mean(axis=1))


def two_parts(m, split, turn=30.0, move=(0.0, 0.0, 0.0)):
    """A take cut in two at ``split``, its second part turned about the vertical and moved."""
    R = axis_angle_to_matrix(np.array([0.0, 1.0, 0.0]), turn)
    return m.slice(0, split), carry_motion(m.slice(split, m.num_frames), R, np.array(move))


def check_stitch(a, b, stitched, blend_frames):
    h = a.skeleton.height()
    p99 = np.percentile(np.concatenate([frame_accelerations(x.positions()) for x in (a, b)]), 99)
    Q = stitched.positions()
    n = a.num_frames
    plain = np.concatenate([a.positions(), b.positions()])
    assert frame_accelerations(plain).max() > 20 * p99         # the cut is a jump
    assert frame_accelerations(Q).max() <= 2.0 * p99
    assert np.abs(Q[:n - blend_frames] - a.positions()[:n - blend_frames]).max() <= 1e-6 * h
    assert pose_distortion(b.positions()[blend_frames:], Q[n + blend_frames:], h).max() <= 0.002
    assert relative_distance_error(Q, a.skeleton) <= 1e-4


def test_two_parts_of_the_bundled_walk_join_where_the_first_ends(bundled_walk):
    m = read_bvh(bundled_walk)
    a, b = two_parts(m, 170, 30.0, (20.0, 0.0, -5.0))
    done = stitch_motions([a, b], blend=0.5)
    assert done.motion.num_frames == m.num_frames and done.seams[0].frame == 170
    assert abs(done.seams[0].turn_degrees + 30.0) < 1.0
    check_stitch(a, b, done.motion, int(round(0.5 / m.frame_time)))


def test_a_cmu_take_cut_turned_and_moved_is_stitched_back(cmu_clip, tmp_path):
    m = read_bvh(cmu_clip("cmu_12_03_walk.bvh")).slice(1, 566)
    a, b = two_parts(m, 250, 30.0, (26.6, 0.0, 0.0))    # 1.5 m in CMU units
    pa, pb, out = tmp_path / "a.bvh", tmp_path / "b.bvh", tmp_path / "ab.bvh"
    write_bvh(pa, a)
    write_bvh(pb, b)
    assert main(["stitch", str(pa), str(pb), "-o", str(out), "-q"]) == 0
    check_stitch(read_bvh(pa), read_bvh(pb), read_bvh(out), int(round(0.5 / m.frame_time)))


@pytest.mark.parametrize("name", ["cmu_02_01_walk.bvh", "cmu_12_03_walk.bvh"])
def test_parts_out_of_step_meet_at_a_better_transition(cmu_clip, name):
    # 30 frames (a quarter of a second) left out between the parts: A ends with the feet
    # in another phase than B starts, which the seam alone does not join (7-24x)
    m = read_bvh(cmu_clip(name))
    m = m.slice(1, m.num_frames)      # frame 0: a calibration pose
    h, F, split, gap = m.skeleton.height(), m.num_frames, m.num_frames // 2, 30
    R = axis_angle_to_matrix(np.array([0.0, 1.0, 0.0]), 30.0)
    a = m.slice(0, split)
    b = carry_motion(m.slice(split + gap, F), R, np.array([26.6, 0.0, 0.0]))
    p99 = np.percentile(np.concatenate([frame_accelerations(x.positions()) for x in (a, b)]), 99)
    w = int(round(0.5 / m.frame_time))
    kept = stitch_motions([a, b], transitions=False).motion.positions()
    assert frame_accelerations(kept).max() > 5 * p99
    done = stitch_motions([a, b])
    drop_a, drop_b = done.seams[0].dropped
    assert 0 < drop_a + drop_b and drop_a <= 2 * w and drop_b <= 2 * w
    n = split - drop_a
    assert done.seams[0].frame == n and done.motion.num_frames == n + b.num_frames - drop_b
    Q = done.motion.positions()
    assert frame_accelerations(Q).max() <= 2.0 * p99
    assert np.abs(Q[:n - w] - a.positions()[:n - w]).max() <= 1e-6 * h
    assert pose_distortion(b.positions()[drop_b + w:], Q[n + w:], h).max() <= 0.002
    assert relative_distance_error(Q, m.skeleton) <= 1e-4


def test_clips_of_two_skeletons_are_refused_pointing_at_retarget(
        bundled_walk, cmu_clip, tmp_path, capsys):
    out = tmp_path / "out.bvh"
    clip = cmu_clip("cmu_131_02_start_walk_stop.bvh")
    assert main(["stitch", str(bundled_walk), str(clip), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "retarget" in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("args,word", [(["--blend", "0"], "blend"), (["--blend", "nan"], "blend")])
def test_a_bad_blend_is_one_line_and_exit_2(bundled_walk, tmp_path, capsys, args, word):
    out = tmp_path / "out.bvh"
    assert main(["stitch", str(bundled_walk), str(bundled_walk), "-o", str(out), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err
    assert not out.exists()
