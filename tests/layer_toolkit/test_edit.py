"""The editor's judged properties through the CLI contract: on real CMU clips (walks of both
conversions, a dance and a hop with large turns), and on the bundled walk."""
import json
import subprocess
import sys

import numpy as np
import pytest

from helpers import bvhio_positions, run_extra_slides, write_json
from motionlap.toolkit.bvh import read_bvh, write_bvh
from motionlap.toolkit.cli import main
from motionlap.toolkit.commands import edit_motion
from motionlap.toolkit.edits import apply_edits, parse_edits
from motionlap.toolkit.fitting import motion_from_positions
from motionlap.toolkit.io import load_motion
from motionlap.toolkit.rotations import axis_angle_to_matrix
from motionlap.toolkit.skeleton import Motion

WALKS = ["cmu_02_01_walk.bvh", "cmu_12_03_walk.bvh", "cmu_131_02_start_walk_stop.bvh"]


def foot_edit(F, h, frame, chunk=None, rotation="slerp"):
    a, b = chunk or (1, F - 1)
    return {"frames": [a, b], "rotation": rotation, "iterations": 10,
            "constraints": [{"frames": [a, a], "fixed": True}, {"frames": [b, b], "fixed": True},
                            {"joint": "RightFoot", "frame": frame,
                             "offset": [0.0, 0.07 * h, 0.07 * h]}]}


def check_foot_edit(path, tmp_path):
    m = read_bvh(path)
    F, h = m.num_frames, m.skeleton.height()
    frame = F // 2
    edits = write_json(tmp_path / "e.json", foot_edit(F, h, frame))
    out, rep = tmp_path / "out.bvh", tmp_path / "r.json"
    assert main([("edit"), str(path), "--edits", str(edits), "-o", str(out), "--report",
                 str(rep), "-q"]) == 0
    report = json.loads(rep.read_text())
    for key in ("frames", "joints", "vertices", "iterations", "rde_history", "rde",
                "target_error_max", "target_error_relative_max", "timings"):
        assert key in report
    assert set(report["timings"]) >= {"build_s", "factor_s", "solve_s"}
    assert report["rde"] <= 1e-4
    assert report["rde_history"][-1] == report["rde"]
    assert len(report["rde_history"]) == report["iterations"] + 1
    assert report["target_error_relative_max"] <= 0.01
    # an independent reader and its own FK on the written file
    foot = m.skeleton.index("RightFoot")  # RightAnkle in the 3dsMax-style clips
    names = [n for j, n in enumerate(m.skeleton.names) if not m.skeleton.end_site[j]]
    got = bvhio_positions(out, names, [frame])[0]
    foot_name = m.skeleton.names[foot]
    orig = m.positions()[frame]
    target = orig[foot] + [0.0, 0.07 * h, 0.07 * h]
    disp = np.linalg.norm(target - orig[foot])
    assert np.linalg.norm(got[names.index(foot_name)] - target) <= 0.01 * disp
    # bones of the written file have their rest lengths by construction: check the
    # fitted rotations put every joint where the solver did
    solved = read_bvh(out).positions()
    assert np.abs(solved[frame, foot] - got[names.index(foot_name)]).max() < 1e-4 * h


@pytest.mark.parametrize("clip", WALKS)
def test_foot_edit_keeps_bones_and_reaches_target_also_in_written_bvh(cmu_clip, tmp_path, clip):
    check_foot_edit(cmu_clip(clip), tmp_path)


def test_foot_edit_on_the_bundled_walk(bundled_walk, tmp_path):
    check_foot_edit(bundled_walk, tmp_path)


def check_offset_zero(path, tmp_path):
    m = read_bvh(path)
    F, h = m.num_frames, m.skeleton.height()
    doc = {"constraints": [{"frames": [0, 0], "fixed": True},
                           {"joint": "RightFoot", "frame": F // 2, "offset": [0, 0, 0]},
                           {"joint": "LeftHand", "frame": F // 3, "offset": [0, 0, 0]}]}
    out = tmp_path / "same.bvh"
    assert main(["edit", str(path), "--edits", str(write_json(tmp_path / "e.json", doc)),
                 "-o", str(out), "-q"]) == 0
    assert np.abs(read_bvh(out).positions() - m.positions()).max() <= 1e-6 * h


@pytest.mark.parametrize("clip", ["cmu_02_01_walk.bvh", "cmu_05_03_dance_arabesque_turn.bvh",
                                  "cmu_131_03_start_hop_stop.bvh"])
def test_offset_zero_gives_the_input_back(cmu_clip, tmp_path, clip):
    check_offset_zero(cmu_clip(clip), tmp_path)


def test_offset_zero_gives_the_bundled_walk_back(bundled_walk, tmp_path):
    check_offset_zero(bundled_walk, tmp_path)


def turn_edit(a, rotation, **keep):
    # the paper's claim in the paper's setting: its Gaussian temporal weights, nothing kept
    # but the bones (``keep`` overrides: the defaults keep contacts and the ground)
    return {"frames": [a, a + 119], "rotation": rotation, "iterations": 30,
            "temporal": {"alpha": 10.0, "beta": 5.0},
            **{"contacts": "off", "ground": False, **keep},
            "constraints": [{"frames": [a, a], "fixed": True},
                            {"frame": a + 119,
                             "rotate": {"axis": [0, 1, 0], "degrees": 90, "pivot": "Hips"}}]}


def check_turn_distortion(path, start):
    dist = {}
    for mode in ("none", "slerp", "fit"):
        report = edit_motion(load_motion(path), turn_edit(start, mode)).report
        dist[mode] = report["metrics"]["pose_distortion_mean"]
        if mode != "none":
            assert report["rde"] <= 1e-4
            assert report["target_error_relative_max"] <= 0.02
    assert dist["slerp"] * 3 <= dist["none"], dist
    assert dist["fit"] * 3 <= dist["none"], dist


@pytest.mark.parametrize("clip,start", [("cmu_02_01_walk.bvh", 100), ("cmu_12_03_walk.bvh", 200)])
def test_rotation_control_prevents_distortion_of_a_turn(cmu_clip, clip, start):
    check_turn_distortion(cmu_clip(clip), start)


def test_rotation_control_prevents_distortion_of_a_turn_of_the_bundled_walk(bundled_walk):
    check_turn_distortion(bundled_walk, 100)


@pytest.mark.parametrize("clip,start", [("cmu_02_01_walk.bvh", 100), ("cmu_12_03_walk.bvh", 200)])
def test_a_turn_with_the_defaults_keeps_every_stance_planted(cmu_clip, clip, start):
    # contacts and the ground kept (the defaults): the stances inside the turn go where it
    # carries them without sliding, and the leg turns over the planted foot
    m = load_motion(cmu_clip(clip))
    h = m.skeleton.height()
    edited = edit_motion(m, turn_edit(start, "slerp", contacts="keep", ground=True))
    P, Q = m.positions(), edited.outcome.positions
    a, b = start, start + 119
    runs = run_extra_slides(P, Q, edited.outcome.contacts, (a, b))
    for j, s, e, before, after in runs:
        assert after <= before + 0.003 * h, (m.skeleton.names[j], s, e, before, after)
    assert len(runs) >= 4
    assert edited.report["rde"] <= 1e-4
    assert edited.report["metrics"]["pose_distortion_mean"] <= 0.02


def test_turn_carries_the_rest_of_the_clip_and_keeps_it_continuous(bundled_walk):
    m = read_bvh(bundled_walk)
    spec = parse_edits(turn_edit(100, "slerp"), m.skeleton, m.num_frames)
    out = apply_edits(m, spec)
    P, P0 = out.positions, out.original
    assert np.abs(P[:100] - P0[:100]).max() == 0.0
    hips = m.skeleton.index("Hips")
    d0 = P0[240, hips] - P0[221, hips]
    d1 = P[240, hips] - P[221, hips]
    # the walk after the chunk goes on in the turned direction: 90 degrees about y
    assert np.allclose([d1[0], d1[2]], [d0[2], -d0[0]], atol=1e-6 * m.skeleton.height())
    step = np.linalg.norm(np.diff(P[95:230], axis=0), axis=2).max()
    assert step < 3 * np.linalg.norm(np.diff(P0[95:230], axis=0), axis=2).max()


def test_chunk_leaves_the_rest_untouched_and_continuous(bundled_walk):
    m = read_bvh(bundled_walk)
    h = m.skeleton.height()
    doc = {"frames": [120, 200], "constraints": [
        {"joint": "RightFoot", "frame": 160, "offset": [0, 0.1 * h, 0]}]}
    out = apply_edits(m, parse_edits(doc, m.skeleton, m.num_frames))
    P, P0 = out.positions, out.original
    assert np.array_equal(P[:120], P0[:120]) and np.array_equal(P[201:], P0[201:])
    # the frames at the seams barely move: continuity with the unedited rest
    assert np.abs(P[120] - P0[120]).max() < 0.01 * h
    assert np.abs(P[200] - P0[200]).max() < 0.01 * h
    assert np.abs(P[160] - P0[160]).max() > 0.05 * h


def test_cli_edit_writes_positions_npz(bundled_walk, tmp_path):
    path = bundled_walk
    m = read_bvh(path)
    doc = foot_edit(m.num_frames, m.skeleton.height(), 80)
    npz = tmp_path / "p.npz"
    r = subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", "edit", str(path), "--edits",
                        str(write_json(tmp_path / "e.json", doc)), "-o", str(tmp_path / "o.bvh"),
                        "--positions", str(npz)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = np.load(npz)
    assert d["positions"].shape == (m.num_frames, m.skeleton.num_joints, 3)
    assert np.array_equal(d["original"], m.positions())
    assert list(d["joint_names"]) == m.skeleton.names


def check_euler_continuity(path, tmp_path):
    """No 360-degree (or branch) flips that the source did not have."""
    m = read_bvh(path)
    F, h = m.num_frames, m.skeleton.height()
    doc = {"constraints": [{"frames": [0, 0], "fixed": True},
                           {"frames": [F - 1, F - 1], "fixed": True},
                           {"joint": "LeftHand", "frame": F // 2, "offset": [0.1 * h, 0, 0]},
                           {"joint": "RightFoot", "frame": F // 3, "offset": [0, 0.05 * h, 0]}]}
    out = tmp_path / "o.bvh"
    assert main(["edit", str(path), "--edits", str(write_json(tmp_path / "e.json", doc)),
                 "-o", str(out), "-q"]) == 0
    src = m.source_channels
    got = read_bvh(out).source_channels
    assert np.abs(got - src).max() > 1.0  # the edit did change angles
    rot_cols = [c for j, ch in enumerate(m.skeleton.channels)
                for c, name in zip(range(sum(map(len, m.skeleton.channels[:j])),
                                         sum(map(len, m.skeleton.channels[:j + 1]))), ch)
                if name.endswith("rotation")]
    jumps_src = (np.abs(np.diff(src[:, rot_cols], axis=0)) > 90).sum()
    jumps_got = (np.abs(np.diff(got[:, rot_cols], axis=0)) > 90).sum()
    assert jumps_got <= jumps_src


@pytest.mark.parametrize("clip", ["cmu_05_03_dance_arabesque_turn.bvh",
                                  "cmu_131_03_start_hop_stop.bvh"])
def test_written_euler_angles_stay_continuous(cmu_clip, tmp_path, clip):
    check_euler_continuity(cmu_clip(clip), tmp_path)


def test_written_euler_angles_stay_continuous_through_a_spin(bundled_walk, tmp_path):
    """The bundled walk turned a degree more every frame: a whole turn about the vertical,
    through the ZYX root's gimbal configuration (Y at +-90 degrees) and past +-180."""
    m = read_bvh(bundled_walk)
    R = np.stack([axis_angle_to_matrix([0, 1, 0], float(f)) for f in range(m.num_frames)])
    rotations = m.rotations.copy()
    rotations[:, 0] = R @ rotations[:, 0]
    translations = m.translations.copy()
    translations[:, 0] = np.einsum("fab,fb->fa", R, translations[:, 0])
    spin = tmp_path / "spin.bvh"
    write_bvh(spin, Motion(m.skeleton, rotations, translations, m.frame_time))
    assert np.ptp(read_bvh(spin).source_channels[:, 3]) > 300  # the root's Z angle goes round
    check_euler_continuity(spin, tmp_path)


def test_a_rig_with_many_joints_per_frame_carries_its_still_joints(cmu_clip, tmp_path):
    """164 joints (face, fingers, toes), 17 of them moving: the still ones are carried
    rigidly with their moving parent instead of solved, so the graph is small; the foot edit
    keeps the bones of every joint, carried ones included, and meets its target, also in
    the written file; a joint the edit names stays a vertex."""
    path = cmu_clip("dialects/cmu_05_01_walk_daz_friendly.bvh")
    m = read_bvh(path).slice(0, 200)
    sk, h = m.skeleton, m.skeleton.height()
    finger = sk.index("finger2-3.r_End")
    doc = {"constraints": [{"frames": [0, 0], "fixed": True},
                           {"joint": "rfoot", "frame": 100, "offset": [0, 0.05 * h, 0.05 * h]},
                           {"joint": "finger2-3.r_End", "frame": 150, "offset": [0, 0, 0]}]}
    out = apply_edits(m, parse_edits(doc, sk, m.num_frames))
    carried = out.editor.graph.carried
    assert out.editor.Jg < 64 and carried.sum() > 100 and not carried[finger]
    assert out.result.rde_history[-1] <= 1e-4 and out.kept.converged
    P, P0 = out.positions, out.original
    bone = lambda X: np.linalg.norm(X[:, 1:] - X[:, sk.parents[1:]], axis=2)  # noqa: E731
    assert np.abs(bone(P) - bone(P0)).max() <= 1e-3 * h
    # a carried joint moves rigidly with its carrier (distances to it kept)
    face = sk.index("eye.r")
    assert carried[face]
    c = int(out.editor.graph.carrier[face])
    d = lambda X: np.linalg.norm(X[:, face] - X[:, c], axis=1)  # noqa: E731
    assert np.abs(d(P) - d(P0)).max() <= 1e-6 * h
    foot = sk.index("rfoot")
    disp = np.linalg.norm([0, 0.05 * h, 0.05 * h])
    assert np.linalg.norm(P[100, foot] - P0[100, foot] - [0, 0.05 * h, 0.05 * h]) <= 0.01 * disp
    assert np.linalg.norm(P[150, finger] - P0[150, finger]) <= 0.01 * disp
    written = tmp_path / "out.bvh"
    write_bvh(written, motion_from_positions(m, P))
    W = read_bvh(written).positions()
    assert np.linalg.norm(W[100, foot] - P0[100, foot] - [0, 0.05 * h, 0.05 * h]) <= 0.01 * disp
