"""BVH reading and writing: the CMU dialects in ../shared, and the bundled walk."""
import subprocess
import sys

import numpy as np
import pytest

from helpers import bvhio_positions
from motionlap.toolkit.bvh import bvh_text, read_bvh, write_bvh
from motionlap.toolkit.errors import MotionlapError

ALL_CLIPS = [
    "cmu_01_01_playground_forward_jumps_turn.bvh", "cmu_02_01_walk.bvh", "cmu_02_03_run_jog.bvh",
    "cmu_05_03_dance_arabesque_turn.bvh", "cmu_131_01_start_walk_stop.bvh",
    "cmu_131_03_start_hop_stop_scaled_m.bvh", "cmu_20_03_link_arms_walk_subjA.bvh",
    "cmu_49_05_run_leap.bvh", "dialects/cmu_05_01_walk_daz_friendly.bvh",
    "dialects/makehuman_walk1.bvh",
]


def check_read_write_read(path, tmp_path):
    m = read_bvh(path)
    out = tmp_path / "out.bvh"
    write_bvh(out, m)
    m2 = read_bvh(out)
    assert m2.skeleton.names == m.skeleton.names
    assert m2.skeleton.channels == m.skeleton.channels
    assert m2.num_frames == m.num_frames and m2.frame_time == pytest.approx(m.frame_time, rel=1e-6)
    h = m.skeleton.height()
    assert np.abs(m2.positions() - m.positions()).max() <= 1e-6 * h


@pytest.mark.parametrize("name", ALL_CLIPS)
def test_read_write_read_is_exact(cmu_clip, name, tmp_path):
    check_read_write_read(cmu_clip(name), tmp_path)


def test_read_write_read_is_exact_on_the_bundled_walk(bundled_walk, tmp_path):
    check_read_write_read(bundled_walk, tmp_path)
    # unchanged values are written back as they were read: the same text
    assert bvh_text(read_bvh(tmp_path / "out.bvh")) == (tmp_path / "out.bvh").read_text()


def check_cmu_layout(m, frames):
    sk = m.skeleton
    assert m.num_frames == frames and sk.num_joints == 31 + 7 and sk.num_channels() == 96
    assert sk.channels[0] == ("Xposition", "Yposition", "Zposition",
                              "Zrotation", "Yrotation", "Xrotation")
    assert sk.end_site.sum() == 7 and sk.names[sk.index("Head_End")] == "Head_End"
    assert m.frame_time == pytest.approx(1 / 120, rel=1e-3)


def test_cmu_layout(cmu_clip):
    check_cmu_layout(read_bvh(cmu_clip("cmu_02_01_walk.bvh")), 344)


def test_cmu_layout_of_the_bundled_walk(bundled_walk):
    """The generated walk is on the CMU skeleton (scripts/walkgen.py): same layout."""
    check_cmu_layout(read_bvh(bundled_walk), 360)


def test_per_joint_rotation_orders_are_kept(cmu_clip, tmp_path):
    # the DAZ dialect mixes orders: root ZYX, limbs ZXY, ...
    m = read_bvh(cmu_clip("dialects/cmu_05_01_walk_daz_friendly.bvh"))
    orders = {m.skeleton.rotation_order(j) for j in range(m.skeleton.num_joints)} - {""}
    assert len(orders) >= 2
    text = bvh_text(m)
    assert read_bvh("x.bvh", text=text).skeleton.channels == m.skeleton.channels


def test_mixed_line_ends_and_scaled_files(cmu_clip):
    a = read_bvh(cmu_clip("cmu_131_01_start_walk_stop.bvh"))
    b = read_bvh(cmu_clip("cmu_131_01_start_walk_stop_scaled_m.bvh"))
    assert a.num_frames == 994 and b.num_frames == 995
    # the scaled file is 0.056444 x the unscaled one
    assert np.abs(b.positions()[:994] - 0.056444 * a.positions()).max() < 1e-4


def test_line_ends_of_any_kind_read_the_same(bundled_walk):
    text = bundled_walk.read_text()
    m = read_bvh(bundled_walk)
    lines = text.splitlines()
    mixed = "".join(line + ("\r\n" if i % 3 == 0 else "\r" if i % 3 == 1 else "\n")
                    for i, line in enumerate(lines))
    for variant in (text.replace("\n", "\r\n"), text.replace("\n", "\r"), mixed):
        other = read_bvh("x.bvh", text=variant)
        assert other.skeleton.names == m.skeleton.names
        assert np.array_equal(other.source_channels, m.source_channels)


def check_positions_against_bvhio(path, frames):
    m = read_bvh(path)
    joints = [j for j in range(m.skeleton.num_joints) if not m.skeleton.end_site[j]]
    ref = bvhio_positions(path, [m.skeleton.names[j] for j in joints], frames)
    ours = m.positions()[frames][:, joints]
    assert np.abs(ours - ref).max() < 1e-6 * m.skeleton.height() * 10  # bvhio is float32


def test_positions_agree_with_an_independent_reader(cmu_clip):
    check_positions_against_bvhio(cmu_clip("cmu_05_03_dance_arabesque_turn.bvh"),
                                  [0, 1, 200, 338, 339, 434])


def test_positions_of_the_bundled_walk_agree_with_an_independent_reader(bundled_walk):
    check_positions_against_bvhio(bundled_walk, [0, 1, 90, 180, 359])


def _corrupt(clip, tmp_path, edit):
    lines = clip.read_text().splitlines()
    path = tmp_path / "bad.bvh"
    path.write_text("\n".join(edit(lines)) + "\n")
    return path, lines


def _motion_start(lines):
    return next(i for i, l in enumerate(lines) if l.startswith("MOTION")) + 3  # 0-based data index


@pytest.mark.parametrize("case", ["truncated", "short_line", "word", "nan", "no_motion",
                                  "bad_channel", "frames_header"])
def test_bad_input_names_file_and_line(bundled_walk, tmp_path, case):
    def edit(lines):
        s = _motion_start(lines)
        if case == "truncated":
            return lines[:s + 50] + [lines[s + 50][:20]]
        if case == "short_line":
            lines[s + 10] = " ".join(lines[s + 10].split()[:-1])
        elif case == "word":
            v = lines[s + 7].split()
            v[5] = "abc"
            lines[s + 7] = " ".join(v)
        elif case == "nan":
            v = lines[s + 9].split()
            v[3] = "nan"
            lines[s + 9] = " ".join(v)
        elif case == "no_motion":
            return lines[:s - 3]
        elif case == "bad_channel":
            i = next(i for i, l in enumerate(lines) if "CHANNELS 3" in l)
            lines[i] = lines[i].replace("Xrotation", "Wrotation")
        elif case == "frames_header":
            lines[s - 2] = "Frames: lots"
        return lines

    path, lines = _corrupt(bundled_walk, tmp_path, edit)
    s = _motion_start(lines)
    expected_line = {"truncated": s + 51, "short_line": s + 11, "word": s + 8, "nan": s + 10,
                     "frames_header": s - 1}.get(case)
    with pytest.raises(MotionlapError) as e:
        read_bvh(path)
    assert e.value.path == str(path)
    assert e.value.line is not None
    if expected_line is not None:
        assert e.value.line == expected_line, e.value.format()
    msg = e.value.format()
    assert msg.startswith(f"{path}:{e.value.line}: ") and "\n" not in msg


def test_cli_bad_file_exit_2_no_traceback(bundled_walk, tmp_path):
    path, _ = _corrupt(bundled_walk, tmp_path, lambda lines: lines[:-30])
    r = subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", "info", str(path)],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and str(path) in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_exponents_tabs_and_glued_braces(tmp_path):
    text = ("HIERARCHY\nROOT Hips{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition "
            "Zrotation Xrotation Yrotation\n\tJOINT Leg\n\t{\tOFFSET 1e0 -2.5E+00 0\n"
            "\t\tCHANNELS 3 Xrotation Yrotation Zrotation\n\t\tEnd Site\n\t\t{\n"
            "\t\t\tOFFSET 0 -1 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 8.3333e-3\n"
            "1e1\t0 0 0 0 0 90 0 0\n10 0 0 0 0 0 0 0 9.0E1\r\n")
    m = read_bvh("mem.bvh", text=text)
    P = m.positions()
    assert m.skeleton.names == ["Hips", "Leg", "Leg_End"]
    assert m.skeleton.rotation_order(1) == "XYZ"
    assert np.allclose(P[0, 1], [10 + 1, -2.5, 0])
    # frame 1: Leg turns 90 degrees about z, so its End Site points +x
    assert np.allclose(P[1, 2], [11 + 1, -2.5, 0])


def test_a_skeleton_not_in_depth_first_order_is_written_as_listed():
    """A glTF rig's joints come by depth (1, 2 under 0, then 3 under 1, 4 under 2, 5 under 3):
    the channel columns must follow the hierarchy as written, not the joint order."""
    from motionlap.toolkit.rotations import euler_to_matrix
    from motionlap.toolkit.skeleton import JOINT_CHANNELS, ROOT_CHANNELS, Motion, Skeleton

    sk = Skeleton(["root", "a", "b", "a2", "b2", "a3"], np.array([-1, 0, 0, 1, 2, 3]),
                  np.array([[0, 1, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, 1, 0],
                            [0, 0, 1]], dtype=float),
                  [ROOT_CHANNELS] + [JOINT_CHANNELS] * 5, np.zeros(6, dtype=bool))
    rng = np.random.default_rng(0)
    R = euler_to_matrix(rng.uniform(-60, 60, (5, 6, 3)), "ZYX")
    T = np.broadcast_to(sk.offsets, (5, 6, 3)).copy()
    T[:, 0] = rng.normal(size=(5, 3))
    m = Motion(sk, R, T, 1 / 30)
    back = read_bvh("x.bvh", text=bvh_text(m))
    idx = [back.skeleton.names.index(n) for n in sk.names]
    np.testing.assert_allclose(back.positions()[:, idx], m.positions(), atol=1e-5)


def test_info_notes_a_calibration_frame_and_not_a_clean_clip(cmu_clip, bundled_walk, capsys):
    """CMU's frame 0 is a T-pose half the height away from frame 1: info says so."""
    from motionlap.toolkit.cli import main

    assert main(["info", str(cmu_clip("cmu_02_01_walk.bvh"))]) == 0
    out = capsys.readouterr().out
    assert "the pose jumps from frame 0 to 1" in out and "calibration T-pose" in out
    assert main(["info", str(bundled_walk), "--json"]) == 0
    assert '"pose_jumps": []' in capsys.readouterr().out
