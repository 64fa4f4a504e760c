"""The comparison is fair: every method keeps the same foot contacts (issue: contacts kept).

* the Laplacian baselines go through the same ``EditSession`` with our detected
  contacts, so they hold exactly the contact rows ours holds;
* motion warping's planted-foot IK holds the unedited feet at the same places
  (with no turn: where they were), and they do not slide, also under a turn;
* keeping contacts is what stops ours from sliding the unedited foot;
* :func:`motionlap.evaluation.methods.judged` flags a loss beyond 2 % and only then.

Real clips come from ../shared through the fixtures (skipped without it).
"""
import numpy as np
import pytest

from motionlap.evaluation.baselines import PerFrameSpatialEditor, apply_edits_with
from motionlap.evaluation.measures import edit_metrics, original_foot_skate, unedited_feet
from motionlap.evaluation.methods import (BASELINES, METHODS, NO_CONTACTS, OURS, TARGET_BOUND,
                                          judged, laplacian_editor, run_methods)
from motionlap.evaluation.paper import EVALUATION_EDITS, resolve_pivots
from motionlap.evaluation.warping import motion_warping, plant_targets
from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.contacts import detect_contacts
from motionlap.toolkit.edits import apply_edits, parse_edits
from motionlap.toolkit.paths import BUNDLED_CLIP

EDITORS = {
    "laplacian3dt": ({}, laplacian_editor),
    "uniform_weights": ({"uniform": True}, laplacian_editor),
    "no_rotation": ({"rotation": "none"}, laplacian_editor),
    "per_frame_spatial": ({}, None),
}


def _per_frame(sk, p, s, d):
    return PerFrameSpatialEditor(sk, p, s, distances=d, smoothness=4.0)


def _edit(cmu_clip, name):
    """(motion, spec, positions, contacts) of an evaluation edit."""
    e = EVALUATION_EDITS[name]
    m = read_bvh(cmu_clip(e["clip"]))
    spec = parse_edits(resolve_pivots(e["edits"], m), m.skeleton, m.num_frames)
    P = m.positions()
    return m, spec, P, detect_contacts(P, m.skeleton, m.frame_time)


def _held(outcome):
    """{(joint, frame): target} of every contact position an outcome held."""
    return {(int(r.joint), int(f)): t for r in outcome.planted for f, t in zip(r.held, r.targets)}


@pytest.fixture(scope="module")
def walk(cmu_clip):
    return _edit(cmu_clip, "walk_foot_placement")


@pytest.fixture(scope="module")
def turn(cmu_clip):
    return _edit(cmu_clip, "walk_turn_90")


def test_laplacian_baselines_hold_the_same_contact_rows_as_ours(walk):
    import dataclasses

    m, spec, P, contacts = walk
    held = {}
    for name, (change, factory) in EDITORS.items():
        variant = dataclasses.replace(spec, settings=dataclasses.replace(spec.settings, **change))
        out = apply_edits_with(factory or _per_frame, m, variant, P, contacts=contacts)
        assert out.contact_mode == "keep" and out.contacts is contacts, name
        held[name] = _held(out)
    ours = held["laplacian3dt"]
    # the walk edit moves the right foot: both feet's stances are held, hundreds of positions
    assert len(ours) > 300
    assert {m.skeleton.names[j] for j, _ in ours} >= {"LeftFoot", "LeftToeBase", "RightFoot"}
    for name, h in held.items():
        assert h.keys() == ours.keys(), name
        assert all(np.array_equal(h[k], ours[k]) for k in ours), name


def test_warping_plants_the_unedited_foot_where_ours_holds_it(walk):
    m, spec, P, contacts = walk
    ours = apply_edits(m, spec, P)
    side = dict(zip(map(int, contacts.joints), contacts.sides))
    feet = unedited_feet(spec, m.skeleton)
    assert feet == ["left"]
    mine = {k: t for k, t in _held(ours).items() if side[k[0]] in feet}
    theirs = {(j, f): t for f, tg in plant_targets(m, m, P, contacts, feet, spec).items()
              for j, t in tg.items()}
    assert theirs.keys() == mine.keys() and len(mine) > 100
    assert max(np.abs(theirs[k] - mine[k]).max() for k in mine) < 1e-9
    _, pos = motion_warping(m, spec, 20, P, contacts=contacts)
    err = max(np.linalg.norm(pos[f, j] - t) for (j, f), t in theirs.items())
    assert err < 1e-6 * m.skeleton.height()


def test_warping_keeps_unedited_feet_planted_under_a_turn(turn):
    m, spec, P, contacts = turn
    ours = apply_edits(m, spec, P)
    own = original_foot_skate(ours, m, spec)
    feet = unedited_feet(spec, m.skeleton)
    assert feet == ["left", "right"]
    planted = motion_warping(m, spec, 160, P, contacts=contacts)[1]
    sliding = motion_warping(m, spec, 160, P, contacts=contacts, plant=False)[1]
    skate = {k: edit_metrics(p, ours, m, spec)["foot_skate"]
             for k, p in (("planted", planted), ("sliding", sliding))}
    # the root layer turns the body 90 degrees: without the plant layer the feet slide along
    assert skate["sliding"] > 3 * own
    # planted: no more than the capture's own slide, and the turn is still made exactly
    assert skate["planted"] <= 1.001 * own
    assert edit_metrics(planted, ours, m, spec)["target_error_relative_max"] < 1e-9


def test_warping_moves_the_root_for_a_hips_constraint_and_bends_the_legs():
    m = read_bvh(BUNDLED_CLIP)
    P = m.positions()
    a, b = 10, m.num_frames - 10
    f = (a + b) // 2
    spec = parse_edits({"frames": [a, b], "constraints": [
        {"joint": m.skeleton.names[0], "frames": [f - 3, f + 3], "offset": [0.0, -1.0, 0.0]}]},
        m.skeleton, m.num_frames)
    contacts = detect_contacts(P, m.skeleton, m.frame_time)
    _, pos = motion_warping(m, spec, 10, P, contacts=contacts)
    frames = np.arange(f - 3, f + 4)
    assert np.abs(pos[frames, 0] - P[frames, 0] - [0.0, -1.0, 0.0]).max() < 1e-6
    targets = plant_targets(m, m, P, contacts, unedited_feet(spec, m.skeleton), spec)
    lowered = [fr for fr in frames if fr in targets]
    assert lowered, "a foot is planted while the hips go down"
    for fr in lowered:
        for j, t in targets[fr].items():
            assert np.linalg.norm(pos[fr, j] - t) < 1e-4 * m.skeleton.height()


def test_keeping_contacts_stops_ours_sliding_the_unedited_foot(walk):
    import dataclasses

    m, spec, P, contacts = walk
    kept = apply_edits(m, spec, P)
    off = apply_edits(m, dataclasses.replace(spec, contacts="off"), P)
    own = original_foot_skate(kept, m, spec)
    s_kept = edit_metrics(kept.positions, kept, m, spec)["foot_skate"]
    s_off = edit_metrics(off.positions, kept, m, spec)["foot_skate"]
    assert s_off > 2 * own                 # the free Laplacian drags the left foot along
    assert s_kept < 0.5 * s_off and s_kept <= 1.05 * own


def test_run_methods_gives_every_method_the_same_contacts(cmu_clip):
    m, spec, P, _ = _edit(cmu_clip, "leap_landing_moved")
    _, runs = run_methods(m, spec, windows=(20, 40), smoothness=(4.0, 16.0))
    assert list(runs) == list(METHODS)
    held = {name: run.held for name, run in runs.items()}
    assert held[NO_CONTACTS] == 0 and held[OURS] > 0
    assert all(held[b] == held[OURS] for b in BASELINES), held


def test_judged_flags_losses_beyond_the_tolerance_only():
    def row(skate, accel, target=0.0):
        return {"foot_skate": skate, "acceleration_change": accel,
                "target_error_relative_max": target}

    summary = {OURS: row(10.0, 100.0), NO_CONTACTS: row(1.0, 1.0),
               "motion_warping": row(9.9, 150.0), "uniform_weights": row(12.0, 97.0),
               "no_rotation": row(1.0, 1.0, target=2 * TARGET_BOUND),
               "per_frame_spatial": row(11.0, 120.0)}
    j = judged(summary)
    # 1 % worse than warping on skate: within 2 %; ours without contacts is not a baseline
    assert j["foot_skate"]["ok"] and j["foot_skate"]["best"] == "motion_warping"
    # 3 % worse than uniform weights on acceleration: a loss, named
    assert not j["acceleration_change"]["ok"]
    assert j["acceleration_change"]["losses"] == {"uniform_weights": 97.0}
    # a baseline that misses its target by more than the bound is not a competitor
    assert "no_rotation" not in j["acceleration_change"]["losses"]


def test_body_acceleration_change_takes_a_rigid_turn_out_and_nothing_else():
    from motionlap.evaluation.measures import body_acceleration_change
    from motionlap.toolkit.metrics import acceleration_change
    from motionlap.toolkit.rotations import axis_angle_to_matrix

    m = read_bvh(BUNDLED_CLIP)
    P = m.positions()
    F = len(P)
    turns = np.array([axis_angle_to_matrix(np.array([0.0, 1.0, 0.0]), 90.0 * k / (F - 1))
                      for k in range(F)])
    pivot = P[F // 2, 0]
    turned = np.einsum("fab,fjb->fja", turns, P - pivot) + pivot
    world = acceleration_change(P, turned, m.frame_time)
    body = body_acceleration_change(P, turned, m.frame_time)
    # the world-frame measure reads the turn itself as a change of the dynamics
    assert body < 0.2 * world
    bumped = P.copy()
    bumped[:, 5] += np.exp(-0.5 * ((np.arange(F) - F / 2) / 8.0) ** 2)[:, None] * [0, 0.05, 0]
    world = acceleration_change(P, bumped, m.frame_time)
    assert world > 0
    assert abs(body_acceleration_change(P, bumped, m.frame_time) - world) < 0.05 * world
