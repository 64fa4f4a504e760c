"""What an edit keeps (motionlap.toolkit.keeping, motionlap.toolkit.environment): planted feet, the
ground, objects.

The judged properties of the contacts issue, on real CMU clips through the command line and
read back from the written BVH by an independent reader (bvhio): single-joint edits with nothing
pinned by hand keep every contact away from the edit, lowering the hips keeps every joint above
the floor, a hand holds its distance to a point and stays out of a box it passed through.
"""
import json

import numpy as np
import pytest

from helpers import bvhio_positions, write_json
from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.cli import main
from motionlap.toolkit.contacts import ContactSettings, contact_runs, detect_contacts, floor_height
from motionlap.toolkit.edits import apply_edits, parse_edits
from motionlap.toolkit.environment import Box, Ground, Point, Sphere, outside_targets

CM = 0.01 / 0.056444     # CMU units
MM = 0.1 * CM


def edit_through_the_cli(path, doc, tmp_path):
    """Edit with ``motionlap edit``; the written clip's positions by bvhio, and the report."""
    out, rep = tmp_path / "out.bvh", tmp_path / "r.json"
    assert main(["edit", str(path), "--edits", str(write_json(tmp_path / "e.json", doc)),
                 "-o", str(out), "--report", str(rep), "-q"]) == 0
    m = read_bvh(path)
    names = [n for j, n in enumerate(m.skeleton.names) if not m.skeleton.end_site[j]]
    got = bvhio_positions(out, names, list(range(m.num_frames)))
    return m, names, got, json.loads(rep.read_text())


def contacts_away_from(m, side, frame, margin):
    """Contact runs (joint, frames) of the original, found with stricter thresholds than the
    editor's, leaving out the edited foot's own stances around the edit: the ones within
    ``margin`` frames of it and, for a foot edited in its swing, the two the swing joins
    (they land where the edit carries them)."""
    P = m.positions()
    c = detect_contacts(P, m.skeleton, m.frame_time,
                        settings=ContactSettings(height=0.06, speed=0.4, min_duration=0.05))
    lo, hi = frame - margin, frame + margin
    if side:
        down = np.flatnonzero(detect_contacts(P, m.skeleton, m.frame_time).foot(side))
        before, after = down[down < frame], down[down > frame]
        if len(before):     # the stance before the swing, from its first frame
            gaps = np.flatnonzero(np.diff(before) > 1)
            lo = min(lo, before[gaps[-1] + 1] if len(gaps) else before[0])
        if len(after):      # the stance after it, to its last frame
            gaps = np.flatnonzero(np.diff(after) > 1)
            hi = max(hi, after[gaps[0]] if len(gaps) else after[-1])
    out = []
    for i, s, e in c.runs():
        if c.sides[i] == side and s <= hi and e >= lo:
            continue
        out.append((int(c.joints[i]), np.arange(s, e + 1)))
    return out


def worst_contact_change(m, names, got, runs):
    """Largest (slide, height change, drift) of the written clip over the runs, in units."""
    P0 = m.positions()
    worst = np.zeros(3)
    for j, fr in runs:
        name = m.skeleton.names[j]
        if name not in names:
            continue
        new, old = got[fr][:, names.index(name)], P0[fr, j]
        d = new - old
        step_new = np.linalg.norm(np.diff(new[:, [0, 2]], axis=0), axis=1).sum()
        step_old = np.linalg.norm(np.diff(old[:, [0, 2]], axis=0), axis=1).sum()
        worst = np.maximum(worst, [abs(step_new - step_old), np.abs(d[:, 1]).max(),
                                   np.linalg.norm(d, axis=1).max()])
    return worst


SINGLE_JOINT_EDITS = [
    # clip, joint, frame, offset (CMU units): the issue's own edit first
    ("cmu_12_03_walk.bvh", "RightFoot", 283, [0.0, 1.24, 2.21]),
    ("cmu_02_01_walk.bvh", "LeftHand", 200, [0.0, 2.0, 1.0]),
    ("cmu_02_03_run_jog.bvh", "LeftFoot", 90, [0.0, 1.0, 1.0]),
    ("cmu_05_03_dance_arabesque_turn.bvh", "LeftHand", 217, [2.5, 0.0, 0.0]),
    ("cmu_131_02_start_walk_stop.bvh", "RightAnkle", 600, [0.0, 1.2, 1.2]),
]


@pytest.mark.parametrize("clip,joint,frame,offset", SINGLE_JOINT_EDITS)
def test_single_joint_edit_keeps_every_contact_away_from_it(cmu_clip, tmp_path, clip, joint,
                                                            frame, offset):
    m = read_bvh(cmu_clip(clip))
    side = "right" if joint.startswith("Right") else "left" if joint.startswith("Left") else ""
    side = side if joint.endswith(("Foot", "Ankle")) else ""
    if side:   # a foot is edited mid-swing (inside a contact it takes the stance along)
        swings = contact_runs(~detect_contacts(m.positions(), m.skeleton,
                                               m.frame_time).foot(side))
        frame = min((int(np.median(r)) for r in swings), key=lambda f: abs(f - frame))
    doc = {"constraints": [{"joint": joint, "frame": frame, "offset": offset}]}
    m, names, got, report = edit_through_the_cli(cmu_clip(clip), doc, tmp_path)
    runs = contacts_away_from(m, side, frame, 40)
    assert len(runs) >= 4
    slide, height, drift = worst_contact_change(m, names, got, runs)
    assert slide <= 0.5 * CM and height <= 0.5 * CM and drift <= 0.5 * CM, (slide, height, drift)
    # the target, on the written file, and the bones
    target = m.positions()[frame, m.skeleton.index(joint)] + offset
    assert np.linalg.norm(got[frame, names.index(joint)] - target) <= 0.01 * np.linalg.norm(offset)
    assert report["rde"] <= 1e-4 and report["bvh"]["rde"] <= 1e-4
    assert report["kept"]["contacts"]["mode"] == "keep"
    assert report["kept"]["contacts"]["kept_runs"] >= len(runs) // 2


def test_without_contacts_the_planted_foot_slides(cmu_clip, tmp_path):
    """The issue's symptom, still there with "contacts": "off" (the test above can fail)."""
    clip, joint, frame, offset = SINGLE_JOINT_EDITS[0]
    doc = {"contacts": "off", "frames": [0, 565],
           "constraints": [{"frames": [0, 0], "fixed": True}, {"frames": [565, 565], "fixed": True},
                           {"joint": joint, "frame": frame, "offset": offset}]}
    m, names, got, report = edit_through_the_cli(cmu_clip(clip), doc, tmp_path)
    slide, height, drift = worst_contact_change(m, names, got, contacts_away_from(m, "right",
                                                                                  frame, 40))
    assert drift > 2 * CM
    assert report["kept"]["contacts"]["kept_runs"] == 0


def test_a_foot_moved_inside_its_contact_takes_the_stance_with_it(cmu_clip):
    m = read_bvh(cmu_clip("cmu_05_03_dance_arabesque_turn.bvh"))
    lift = [0.0, 1.25, 0.0]
    spec = parse_edits({"constraints": [{"joint": "RightFoot", "frame": 145, "offset": lift}]},
                       m.skeleton, m.num_frames)
    out = apply_edits(m, spec)
    moved = [r for r in out.planted if np.any(r.displacement)]
    assert moved and all(np.allclose(r.displacement, lift) for r in moved)
    assert any(r.frames[0] <= 145 <= r.frames[1] for r in moved)
    for r in moved:   # the whole run is planted at the new place, not a spike at one frame
        d = out.positions[r.held, r.joint] - out.original[r.held, r.joint]
        assert np.abs(d - lift).max() < 0.5 * CM, m.skeleton.names[r.joint]


@pytest.mark.parametrize("clip", ["cmu_02_01_walk.bvh", "cmu_05_03_dance_arabesque_turn.bvh"])
def test_lowering_the_hips_keeps_every_joint_above_the_floor(cmu_clip, tmp_path, clip):
    m = read_bvh(cmu_clip(clip))
    h, fps = m.skeleton.height(), round(1 / m.frame_time)
    a = m.num_frames // 2 - fps // 2
    doc = {"constraints": [{"joint": "Hips", "frames": [a, a + fps],
                            "offset": [0.0, -0.15 * h, 0.0]}]}
    m, names, got, report = edit_through_the_cli(cmu_clip(clip), doc, tmp_path)
    floor = floor_height(m.positions())
    assert report["kept"]["ground"]["height"] == pytest.approx(floor)
    assert (floor - got[..., 1]).max() <= MM
    slide, height, drift = worst_contact_change(m, names, got, contacts_away_from(m, "", 0, 0))
    assert drift <= 0.5 * CM, drift
    hips = names.index("Hips")
    assert got[a + fps // 2, hips, 1] < m.positions()[a + fps // 2, 0, 1] - 0.14 * h
    # without the ground, the same edit puts a foot through the floor
    spec = parse_edits(dict(doc, ground=False), m.skeleton, m.num_frames)
    assert (floor - apply_edits(m, spec).positions[..., 1]).max() > 3 * MM


def test_a_hand_holds_its_distance_to_a_point(cmu_clip):
    m = read_bvh(cmu_clip("cmu_02_01_walk.bvh"))
    P, hand = m.positions(), m.skeleton.index("RightHand")
    cup = (P[150, hand] + [1.0, 0.5, 0.5]).tolist()
    length = 5 * CM
    spec = parse_edits({"objects": [{"name": "cup", "point": cup}], "constraints": [],
                        "distances": [{"a": ["RightHand", 150], "b": {"object": "cup"},
                                       "length": length}]}, m.skeleton, m.num_frames)
    out = apply_edits(m, spec)
    assert abs(np.linalg.norm(out.positions[150, hand] - cup) - length) <= MM
    assert out.result.rde_history[-1] <= 1e-4


def test_a_hand_stays_out_of_a_box_it_passed_through(cmu_clip, tmp_path):
    m = read_bvh(cmu_clip("cmu_02_01_walk.bvh"))
    path = m.positions()[100:161, m.skeleton.index("RightHand")]
    low, high = path.min(0) - 0.3, path.max(0) + 0.3
    low[2], high[2] = path[:, 2].mean() - 1.0, path[:, 2].mean() + 1.0   # a slab across the path
    box = Box("crate", low, high)
    assert box.depth(path).max() > 1 * CM        # the original goes through it
    doc = {"objects": [{"name": "crate", "box": {"min": low.tolist(), "max": high.tolist()}}],
           "avoid": [{"object": "crate", "frames": [100, 160], "joints": ["RightHand"]}],
           "constraints": []}
    m, names, got, report = edit_through_the_cli(cmu_clip("cmu_02_01_walk.bvh"), doc, tmp_path)
    assert box.depth(got[100:161, names.index("RightHand")]).max() <= MM
    assert report["kept"]["active_set"]["rows"]["crate"] > 0
    assert report["bvh"]["rde"] <= 1e-4


def test_contacts_are_kept_on_the_bundled_walk(bundled_walk):
    m = read_bvh(bundled_walk)
    h = m.skeleton.height()
    edit = {"constraints": [{"joint": "LeftHand", "frame": 150, "offset": [0.0, 0.1 * h, 0.0]},
                            {"joint": "RightFoot", "frame": 100, "offset": [0.0, 0.05 * h, 0.0]}]}
    kept = apply_edits(m, parse_edits(edit, m.skeleton, m.num_frames))
    off = apply_edits(m, parse_edits(dict(edit, contacts="off"), m.skeleton, m.num_frames))
    left = kept.contacts.of_side("left")
    held = [r for r in kept.planted if not r.free and r.joint in kept.contacts.joints[left]]
    assert held
    drift = max(np.abs(kept.positions[r.held, r.joint] - r.targets).max() for r in held)
    drift_off = max(np.abs(off.positions[r.held, r.joint] - r.targets).max() for r in held)
    assert drift < 0.002 * h < drift_off
    assert kept.kept.converged and kept.ground == floor_height(m.positions())


# ---------------------------------------------------------------- shapes
SHAPES = [Point("p", np.array([0.0, 1.0, 0.0])),
          Sphere("s", np.array([0.0, 1.0, 0.0]), 0.5),
          Box("b", np.array([-1.0, 0.0, -0.5]), np.array([1.0, 2.0, 0.5])),
          Ground(0.25, np.array([0.0, 1.0, 0.0]))]


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: type(s).__name__)
def test_shapes_nearest_surface_and_depth_agree(shape):
    rng = np.random.default_rng(3)
    X = rng.uniform(-2, 3, size=(500, 3))
    q, n = shape.nearest_surface(X)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    depth = shape.depth(X)
    # the nearest surface point is on the surface: depth 0 there
    assert np.abs(shape.depth(q)).max() < 1e-9
    # and as far from X as the depth says (for a point: its distance, negated)
    assert np.allclose(np.linalg.norm(X - q, axis=1), np.abs(depth), atol=1e-9)
    # pushed out by a margin, every point is that margin outside
    out = outside_targets(shape, X, 0.1)
    assert np.allclose(shape.depth(out), -0.1, atol=1e-9)


@pytest.mark.parametrize("world", [
    {"ground": {"height": 1e5}},
    {"objects": [{"name": "p", "point": [1e5, 0, 0]}],
     "distances": [{"a": ["Head", 10], "b": {"object": "p"}, "length": 0}]},
])
def test_what_the_skeleton_cannot_do_is_refused_not_stretched(bundled_walk, tmp_path, world,
                                                              capsys):
    """A ground above the whole body or a distance no pose reaches: one line, exit 2, the
    output left as it was (not a clip whose bones stretched to reach)."""
    out = tmp_path / "out.bvh"
    out.write_text("previous")
    edits = write_json(tmp_path / "e.json", {"constraints": [], **world})
    assert main(["edit", str(bundled_walk), "--edits", str(edits), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot do" in err[0] and str(edits) in err[0]
    assert out.read_text() == "previous"


def test_a_drag_ends_where_a_fresh_solve_of_the_saved_edit_does(bundled_walk):
    """A session warm-starts each solve from the last (the viewer's drag); solved ``fresh``
    it gives exactly what ``motionlap edit`` gives the same EDITS.json."""
    m = read_bvh(bundled_walk)
    h = m.skeleton.height()

    def lift(k):
        return parse_edits({"constraints": [{"joint": "RightFoot", "frame": 100,
                                             "offset": [0.0, 0.02 * h, 0.01 * h * k]}]},
                           m.skeleton, m.num_frames)

    from motionlap.toolkit.edits import EditSession
    session = EditSession(m, lift(0))
    session.solve()
    for k in range(1, 8):
        session.update(lift(k))
        dragged = session.solve()
    fresh = apply_edits(m, lift(7))
    assert np.abs(dragged.positions - fresh.positions).max() < 0.05 * h   # close while dragging
    assert np.abs(session.solve(fresh=True).positions - fresh.positions).max() < 1e-6 * h


def test_a_drag_reuses_the_contact_rows_and_gets_the_rows_a_fresh_edit_gets(bundled_walk):
    """The rows of a session that moved a foot (inside its stance, then in its swing) equal
    the rows a new session builds for the same document: the cached shape carried by the new
    displacement is no other edit."""
    from motionlap.toolkit.edits import EditSession

    m = read_bvh(bundled_walk)
    c = detect_contacts(m.positions(), m.skeleton, m.frame_time)
    stance = int(np.flatnonzero(c.foot("right"))[40])
    swing = int(np.flatnonzero(~c.foot("right"))[40])
    for frame in (stance, swing):
        doc = lambda dy: {"constraints": [  # noqa: E731
            {"frames": [0, 0], "fixed": True},
            {"joint": "RightFoot", "frame": frame, "offset": [0.0, dy, 0.3 * dy]}]}
        live = EditSession(m, parse_edits(doc(0.5), m.skeleton, m.num_frames))
        live.solve()
        for dy in (0.8, 1.1):
            live.update(parse_edits(doc(dy), m.skeleton, m.num_frames))
            fresh = EditSession(m, parse_edits(doc(dy), m.skeleton, m.num_frames))
            for a, b in zip(live.rows, fresh.rows):     # to rounding: moved, not rebuilt
                assert a.shape == b.shape and np.allclose(a, b, rtol=0, atol=1e-9)
            assert np.array_equal(live.editor.link_pairs, fresh.editor.link_pairs)
            assert np.array_equal(live.editor.link_vectors, fresh.editor.link_vectors)


def test_the_stances_around_an_edited_swing_are_held_to_themselves(cmu_clip):
    """Moving a swinging foot carries its two stances (links and a height row, no round of
    solves): they land where the edit puts them, without sliding or lifting during the run."""
    m = read_bvh(cmu_clip("cmu_02_01_walk.bvh"))
    m = m.slice(1, m.num_frames)
    c = detect_contacts(m.positions(), m.skeleton, m.frame_time)
    swing = contact_runs(~c.foot("right"))
    frame = int(np.median(swing[len(swing) // 2]))
    h = m.skeleton.height()
    spec = parse_edits({"constraints": [{"joint": "RightFoot", "frame": frame,
                                         "offset": [0.0, 0.05 * h, 0.09 * h]}]},
                       m.skeleton, m.num_frames)
    out = apply_edits(m, spec)
    free = [r for r in out.planted if r.free]
    assert free and out.kept.converged
    for r in free:
        new, old = out.positions[r.held, r.joint], out.original[r.held, r.joint]
        travel = lambda X: np.linalg.norm(np.diff(X[:, [0, 2]], axis=0), axis=1).sum()  # noqa
        assert travel(new) <= travel(old) + 0.5 * CM
        assert np.abs((new - old)[:, 1] - (new - old)[0, 1]).max() <= 0.5 * CM
