"""The viewer's session without a window: what it saves replays the same edit, and the
keep-contacts toggle drives the solve."""
import json

import numpy as np
import pytest

from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.cli import main
from motionlap.toolkit.edits import apply_edits, parse_edits
from motionlap.viewer.session import ViewerSession

CLIP = "cmu_02_01_walk.bvh"
CHUNK = (60, 180)
LIFT_FRAME = 120            # the right foot is planted here (its contact runs 72-139)


def world_document() -> dict:
    """A document using every key the viewer must carry (none at its default)."""
    return {
        "frames": list(CHUNK),
        "weights": {"position": 12.0, "contact": 40.0},          # partial: the rest default
        "temporal": {"alpha": 8.0},
        "tolerance": 1e-4,
        "contacts": "off",
        "ground": {"height": -0.9},
        "objects": [{"name": "cup", "point": [14.0, 14.0, -5.0]},
                    {"name": "crate", "box": {"min": [2.0, 9.0, -16.0], "max": [5.5, 14.0, -11.0]}},
                    {"name": "ball", "sphere": {"center": [16.0, 3.0, 0.0], "radius": 2.0}}],
        "avoid": [{"object": "crate", "frames": [90, 110], "joints": ["RightHand"],
                   "margin": 0.2}],
        "constraints": [{"frames": [60, 60], "fixed": True},
                        {"joint": "RightFoot", "frame": LIFT_FRAME, "offset": [0.0, 2.0, 0.0]}],
        "distances": [{"a": ["LeftHand", 150], "b": {"object": "cup"}, "length": 3.0},
                      {"a": {"object": "ball"}, "b": ["RightHand", 170]},
                      {"a": ["LeftHand", 100], "b": ["RightHand", 100]}],
    }


def spec_json(doc, motion):
    return parse_edits(doc, motion.skeleton, motion.num_frames).to_json(motion.skeleton)


@pytest.fixture(scope="module")
def walk(cmu_clip):
    return cmu_clip(CLIP), read_bvh(cmu_clip(CLIP))


def test_saved_and_autosaved_documents_carry_the_world(walk, tmp_path):
    clip, motion = walk
    doc = world_document()
    s = ViewerSession(clip, motion, doc, out_dir=tmp_path)
    expected = spec_json(doc, motion)
    assert expected["contacts"] == "off" and len(expected["objects"]) == 3   # parsed as written
    assert spec_json(s.document(), motion) == expected
    assert s.outcome.contact_mode == "off" and s.outcome.ground == pytest.approx(-0.9)
    assert set(s.outcome.kept.rows) == {"ground", "crate", "cup", "ball"}
    # a drag committed: the autosave carries the world with the new constraint
    s.checkpoint()
    s.set_offset(LIFT_FRAME, "RightFoot", [0.0, 3.0, 1.0], commit=True)
    auto = json.loads(s.paths["autosave"].read_text())
    moved = dict(expected, constraints=expected["constraints"][:1] + [
        {"joint": "RightFoot", "frame": LIFT_FRAME, "offset": [0.0, 3.0, 1.0]}])
    assert spec_json(auto, motion) == moved
    # Ctrl+S: the saved EDITS.json replays the session's own solution, in batch too
    paths = s.save()
    saved = json.loads(paths["edits"].read_text())
    assert spec_json(saved, motion) == moved
    # exactly: the save solves afresh, as the batch does (a live session starts each solve
    # where the last one ended, and may end a little elsewhere)
    replay = apply_edits(motion, parse_edits(saved, motion.skeleton, motion.num_frames))
    assert np.abs(replay.positions - s.outcome.positions).max() < 1e-9
    assert main(["edit", str(clip), "--edits", str(paths["edits"]), "-o",
                 str(tmp_path / "replay.bvh"), "-q"]) == 0
    assert np.abs(read_bvh(tmp_path / "replay.bvh").positions()
                  - read_bvh(paths["bvh"]).positions()).max() < 1e-6


def test_partial_settings_keep_their_defaults_and_defaults_are_written(walk, tmp_path):
    clip, motion = walk
    s = ViewerSession(clip, motion, {"weights": {"position": 5.0}, "constraints": []},
                      frames=CHUNK, out_dir=tmp_path)
    w = s.settings["weights"]
    assert w["position"] == 5.0 and {"laplacian", "distance", "contact"} <= set(w)
    doc = s.document()
    # what an edit keeps by default is written out, so a save replays the same later
    assert doc["contacts"] == "keep" and doc["ground"] is True
    assert "objects" not in doc and "avoid" not in doc
    assert s.outcome.contact_mode == "keep" and s.outcome.ground is not None


def off_target(outcome, run) -> float:
    """How far the edited joint of a planted run is from where the run holds it."""
    P = outcome.positions[np.asarray(run.held), run.joint]
    return float(np.linalg.norm(P - run.targets, axis=1).max())


def test_keep_contacts_toggle_drives_the_solve(walk, tmp_path):
    clip, motion = walk
    doc = {"frames": list(CHUNK), "constraints": [
        {"frames": [60, 60], "fixed": True}, {"frames": [180, 180], "fixed": True},
        {"joint": "LeftFoot", "frame": LIFT_FRAME, "offset": [0.0, 2.5, 1.5]}]}
    s = ViewerSession(clip, motion, doc, out_dir=tmp_path)
    kept = s.outcome
    assert s.keeps_contacts and kept.contact_mode == "keep" and kept.planted
    right = motion.skeleton.index("RightFoot")
    runs = [r for r in kept.planted
            if r.joint == right and r.frames[0] <= LIFT_FRAME <= r.frames[1]]
    assert runs, "the right foot's stance is held while the left one swings"
    assert off_target(kept, runs[0]) < 2e-3 * motion.skeleton.height()
    s.set_contacts(False)
    off = s.outcome
    assert off.contact_mode == "off" and off.planted == []
    assert json.loads(s.paths["autosave"].read_text())["contacts"] == "off"
    # without its rows the planted foot follows the Laplacian's smooth deformation
    assert off_target(off, runs[0]) > 20 * off_target(kept, runs[0])
    assert np.abs(off.positions - kept.positions).max() > 0.05
    # undoable, back to the same solve: both solve the document from the beginning
    assert s.undo() and s.keeps_contacts
    assert np.abs(s.outcome.positions - kept.positions).max() < 1e-9
    assert s.redo() and not s.keeps_contacts


def test_loading_a_document_takes_its_world_undoably(walk, tmp_path):
    clip, motion = walk
    s = ViewerSession(clip, motion, {"constraints": []}, frames=CHUNK, out_dir=tmp_path)
    doc = world_document()
    s.load_document(doc)
    assert spec_json(s.document(), motion) == spec_json(doc, motion)
    assert set(s.spec.objects) == {"cup", "crate", "ball"}
    assert s.undo()
    assert s.spec.objects == {} and s.keeps_contacts and s.constraints == []


def test_save_after_a_drag_writes_what_the_batch_replays(walk, tmp_path):
    """A drag is many warm-started solves; the saved BVH is the saved document's own."""
    clip, motion = walk
    s = ViewerSession(clip, motion, None, frames=CHUNK, out_dir=tmp_path)
    s.checkpoint()
    target = np.array([0.05, -0.3, -4.0])              # a planted foot dragged along the walk
    for i in range(1, 7):
        s.set_offset(LIFT_FRAME, "RightFoot", target * i / 6)
    paths = s.save()
    assert main(["edit", str(clip), "--edits", str(paths["edits"]), "-o",
                 str(tmp_path / "replay.bvh"), "-q"]) == 0
    written = read_bvh(paths["bvh"]).positions()
    assert np.abs(read_bvh(tmp_path / "replay.bvh").positions() - written).max() < 1e-6
    # and the window goes on showing what was saved
    foot = motion.skeleton.index("RightFoot")
    assert np.abs(s.outcome.positions - written).max() < 1e-3 * motion.skeleton.height()
    assert np.linalg.norm(written[LIFT_FRAME, foot] - s.positions[LIFT_FRAME, foot]) > 2.0
