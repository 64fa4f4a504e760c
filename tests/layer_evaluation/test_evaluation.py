"""Evaluation (issue 6): compare against the baselines on real CMU clips.

The edits are those of ``motionlap evaluate`` (``motionlap.evaluation.paper.EVALUATION_EDITS``),
on the clips of ../shared/mocap (never copied); ours keeps the foot contacts (the
default), and so do the baselines (tests/layer_evaluation/test_fairness.py). Bounds
used below:

* target error relative to the requested displacement: <= 1 % for our solver
  variants that control the edit's rotation, <= ``TARGET_BOUND`` (5 %) for the
  tuned per-frame baseline (its tuning rule enforces it), ~0 for motion
  warping (exact IK);
* bone lengths: motion warping edits rotations only, so every bone keeps its
  rest length to float precision.
"""
import json

import numpy as np
import pytest

from helpers import write_json
from motionlap.evaluation.baselines import apply_edits_with
from motionlap.evaluation.warping import motion_warping, windowed_displacement
from motionlap.evaluation.measures import METRICS, edit_metrics
from motionlap.evaluation.methods import BASELINES, METHODS, TARGET_BOUND
from motionlap.evaluation.paper import EVALUATION_EDITS, resolve_pivots
from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.cli import main
from motionlap.toolkit.edits import parse_edits
from motionlap.toolkit.metrics import bone_pairs
from motionlap.toolkit.solver import MotionLaplacianEditor

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def walk_compare(cmu_clip, tmp_path_factory):
    """`motionlap compare` on the walk foot-placement edit, through the CLI."""
    out = tmp_path_factory.mktemp("compare")
    edits = write_json(out / "EDITS.json", EVALUATION_EDITS["walk_foot_placement"]["edits"])
    code = main(["compare", str(cmu_clip("cmu_02_01_walk.bvh")), "--edits", str(edits),
                 "-o", str(out / "res")])
    assert code == 0
    return out / "res"


def test_compare_writes_summary_with_all_methods_and_metrics(walk_compare):
    summary = json.loads((walk_compare / "summary.json").read_text())
    assert set(summary) == set(METHODS)
    for method, row in summary.items():
        assert set(row) == set(METRICS), method
        assert all(np.isfinite(v) for v in row.values())
        assert row["time_s"] > 0


def test_compare_plots_exist_and_are_pngs(walk_compare):
    for name in ("acceleration.png", "convergence.png", "feet.png"):
        data = (walk_compare / name).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 20_000, name


def test_every_method_reaches_the_targets_within_its_bound(walk_compare):
    s = json.loads((walk_compare / "summary.json").read_text())
    assert s["motion_warping"]["target_error_relative_max"] < 1e-6
    for m in ("laplacian3dt", "laplacian3dt_no_contacts", "uniform_weights", "no_rotation"):
        assert s[m]["target_error_relative_max"] < 0.01, m
    assert s["per_frame_spatial"]["target_error_relative_max"] <= TARGET_BOUND
    # the position methods keep bone lengths to the solver tolerance
    for m in ("laplacian3dt", "laplacian3dt_no_contacts", "uniform_weights", "no_rotation",
              "per_frame_spatial"):
        assert s[m]["rde"] < 1e-4, m


def test_compare_gives_every_method_our_contacts(walk_compare):
    details = json.loads((walk_compare / "details.json").read_text())
    assert details["contact_mode"] == "keep" and details["unedited_feet"] == ["left"]
    held = {m: details["methods"][m]["contact_frames_held"] for m in METHODS}
    assert held["laplacian3dt_no_contacts"] == 0 and held["laplacian3dt"] > 100
    assert all(held[m] == held["laplacian3dt"] for m in BASELINES), held


def test_gaussian_weights_slide_the_unedited_foot_no_more_than_uniform(walk_compare):
    s = json.loads((walk_compare / "summary.json").read_text())
    details = json.loads((walk_compare / "details.json").read_text())
    # both keep the contacts: what is left is the slide between held frames (2 % allowed,
    # the tolerance of the judged property)
    assert s["laplacian3dt"]["foot_skate"] <= 1.02 * s["uniform_weights"]["foot_skate"]
    # the energy of Algorithm 1 does not increase after the first iteration (Fig. 5)
    e = details["methods"]["laplacian3dt"]["energy_history"]
    assert len(e) >= 3 and e[-1] <= e[1] * (1 + 1e-9)


def test_rotation_control_limits_the_distortion_of_a_turn(cmu_clip):
    m = read_bvh(cmu_clip("cmu_12_03_walk.bvh"))
    # the paper's claim in the paper's setting (its Gaussian temporal weights, nothing kept
    # but the bones)
    doc = {"frames": [1, 150], "temporal": {"alpha": 10.0, "beta": 5.0},
           "contacts": "off", "ground": False, "constraints": [
        {"frames": [1, 1], "fixed": True},
        {"frame": 150, "rotate": {"axis": [0, 1, 0], "degrees": 90, "pivot_at": [75, "Hips"]}}]}
    P = m.positions()
    spec = parse_edits(resolve_pivots(doc, m), m.skeleton, m.num_frames)
    runs = {}
    for rotation in ("slerp", "none"):
        s = spec.settings
        s.rotation = rotation
        out = apply_edits_with(lambda sk, p, st, d: MotionLaplacianEditor(sk, p, st, distances=d),
                               m, spec, P)
        runs[rotation] = edit_metrics(out.positions, out, m, spec)
    # the edit's targets are met either way (the session corrects targets the rows it keeps
    # pull against); without rotation control the turn is made by distorting the poses
    assert runs["slerp"]["pose_distortion"] < 0.2 * runs["none"]["pose_distortion"]
    assert runs["slerp"]["target_error_relative_max"] < 0.01


@pytest.mark.parametrize("name", ["dance_hand_reach", "leap_landing_moved"])
def test_motion_warping_keeps_bone_lengths_exactly_and_hits_targets(cmu_clip, name):
    e = EVALUATION_EDITS[name]
    m = read_bvh(cmu_clip(e["clip"]))
    spec = parse_edits(e["edits"], m.skeleton, m.num_frames)
    P = m.positions()
    edited, pos = motion_warping(m, spec, 20, P)
    pairs = bone_pairs(m.skeleton)
    d = np.linalg.norm(pos[:, pairs[:, 1]] - pos[:, pairs[:, 0]], axis=2)
    rest = m.skeleton.bone_lengths()[pairs[:, 1]]
    assert np.abs(d / rest - 1).max() < 1e-12
    for c in spec.constraints:
        if c.joint is not None and c.kind == "offset":
            f = np.arange(c.frames[0], c.frames[1] + 1)
            err = np.linalg.norm(pos[f, c.joint] - (P[f, c.joint] + c.vector), axis=1)
            assert err.max() < 1e-6 * np.linalg.norm(c.vector)
    # frames outside the chunk are untouched, the first frame is kept
    a, b = spec.frames
    assert np.array_equal(pos[:a], P[:a]) and np.abs(pos[a] - P[a]).max() < 1e-9


def test_windowed_displacement_eases_to_zero_outside_the_window():
    curve = windowed_displacement(np.array([50]), np.array([[1.0, -2.0]]), 0, 100, 10)
    assert np.allclose(curve[50], [1.0, -2.0])
    assert np.all(curve[:41] == 0) and np.all(curve[61:] == 0)
    assert np.all(np.abs(curve[:, 0]) <= 1.0)          # no overshoot (PCHIP)


def test_compare_bad_edits_is_an_error_with_the_line_and_writes_nothing(cmu_clip, tmp_path,
                                                                        capsys):
    edits = tmp_path / "bad.json"
    edits.write_text('{\n "constraints": [\n  {"joint": "NoSuchJoint", "frame": 3, '
                     '"offset": [0, 1, 0]}\n ]\n}\n')
    out = tmp_path / "res"
    assert main(["compare", str(cmu_clip("cmu_02_01_walk.bvh")), "--edits", str(edits),
                 "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{edits}:3:" in err and "NoSuchJoint" in err
    assert not out.exists()
