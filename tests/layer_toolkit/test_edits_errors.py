"""Bad EDITS.json and bad clips: one line naming the place, exit 2, no output touched.

On the bundled walk: what is checked here is the reading, not the clip.
"""
import json
import subprocess
import sys

import numpy as np
import pytest

from motionlap.toolkit.bvh import read_bvh

GOOD = {"frames": [1, 100], "constraints": [
    {"frames": [1, 1], "fixed": True},
    {"joint": "RightFoot", "frame": 50, "offset": [0, 2, 0]}]}


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", *map(str, args)],
                          capture_output=True, text=True)


CASES = {
    # name: (text of EDITS.json, expected line, words that must be in the message)
    "unknown_joint": ('{\n "constraints": [\n  {"joint": "RightFot", "frame": 5,\n'
                      '   "offset": [0, 1, 0]}\n ]\n}\n', 3,
                      ["unknown joint 'RightFot': did you mean 'RightFoot'"]),
    "frame_out_of_range": ('{"constraints": [\n {"joint": "RightFoot",\n "frame": 100000, '
                           '"offset": [0, 1, 0]}]}', 2, ["100000", "out of range"]),
    "unknown_key": ('{\n"constraints": [],\n"weigths": {}\n}', 1, ["weigths", "unknown key"]),
    "unknown_constraint_key": ('{"constraints": [\n\n {"joint": "RightFoot", "frame": 3, '
                               '"ofset": [0, 1, 0]}]}', 3, ["ofset"]),
    "bad_number": ('{"constraints": [{"joint": "RightFoot", "frame": 3,\n'
                   ' "offset": [0, "up", 0]}]}', 1, ["number", '"up"']),
    "nan": ('{"constraints": [{"joint": "RightFoot", "frame": 3, "offset": [0, NaN, 0]}]}', 1,
            ["finite"]),
    "invalid_json": ('{"constraints": [\n {"joint": "RightFoot",,\n]}', 2, ["invalid JSON"]),
    "bad_rotation": ('{"rotation": "spin", "constraints": []}', 1, ["spin", "slerp"]),
    "constraint_outside_chunk": ('{"frames": [10, 20],\n "constraints": [\n'
                                 '  {"joint": "Hips", "frame": 30, "fixed": true}]}', 3,
                                 ["outside the edited chunk"]),
    "two_kinds": ('{"constraints": [{"joint": "Hips", "frame": 3, "fixed": true, '
                  '"offset": [0,0,0]}]}', 1, ["exactly one of"]),
    "missing_constraints": ('{"frames": [0, 10]}', 1, ["constraints"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_edits_one_line_exit_2_and_nothing_written(bundled_walk, tmp_path, case):
    text, line, words = CASES[case]
    edits = tmp_path / "EDITS.json"
    edits.write_text(text)
    out, rep = tmp_path / "out.bvh", tmp_path / "report.json"
    rep.write_text("previous report")  # must survive a failed run untouched
    r = run_cli("edit", bundled_walk, "--edits", edits, "-o", out,
                "--report", rep)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1
    assert f"{edits}:{line}:" in lines[0], lines[0]
    for w in words:
        assert w in lines[0], lines[0]
    assert not out.exists()
    assert rep.read_text() == "previous report"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp files left


def test_bad_clip_does_not_overwrite_previous_output(bundled_walk, tmp_path):
    lines = bundled_walk.read_text().splitlines()
    bad = tmp_path / "bad.bvh"
    bad.write_text("\n".join(lines[:-10]))  # Frames: says more than there are
    edits = tmp_path / "e.json"
    edits.write_text(json.dumps(GOOD))
    out = tmp_path / "out.bvh"
    out.write_text("keep me")
    r = run_cli("edit", bad, "--edits", edits, "-o", out)
    assert r.returncode == 2 and "truncated" in r.stderr and f"{bad}:" in r.stderr
    assert out.read_text() == "keep me"


def test_missing_output_folder_is_an_error(bundled_walk, tmp_path):
    edits = tmp_path / "e.json"
    edits.write_text(json.dumps(GOOD))
    r = run_cli("edit", bundled_walk, "--edits", edits,
                "-o", tmp_path / "nope" / "out.bvh")
    assert r.returncode == 2 and "does not exist" in r.stderr


def test_good_edits_roundtrip_through_to_json(bundled_walk):
    from motionlap.toolkit.edits import parse_edits

    m = read_bvh(bundled_walk)
    doc = {"frames": [1, 150], "weights": {"position": 5.0}, "temporal": {"alpha": 4, "beta": 2},
           "rotation": "fit", "iterations": 7, "constraints": [
               {"joint": "RightFoot", "frame": 120, "offset": [0.0, 2.5, 2.5]},
               {"joint": "RightFoot", "frame": 140, "position": [1.0, 0.3, 20.0]},
               {"joint": "LeftFoot", "frames": [100, 140], "fixed": True},
               {"frames": [1, 1], "fixed": True},
               {"frame": 150, "rotate": {"axis": [0, 1, 0], "degrees": 90, "pivot": "Hips"}}],
           "distances": [{"a": ["LeftHand", 50], "b": ["RightHand", 50], "length": 3.0},
                         {"a": {"object": "cup"}, "b": ["RightHand", 60], "length": 0.5},
                         {"a": ["LeftHand", 70], "b": {"object": "crate"}}],
           "contacts": "off", "ground": {"height": -0.25},
           "objects": [{"name": "cup", "point": [1, 2, 3]},
                       {"name": "crate", "box": {"min": [0, 0, 0], "max": [1, 2, 3]}},
                       {"name": "ball", "sphere": {"center": [0, 1, 0], "radius": 0.5}}],
           "avoid": [{"object": "crate", "frames": [100, 140], "joints": ["RightHand"],
                      "margin": 0.25}, {"object": "ball"}]}
    spec = parse_edits(doc, m.skeleton, m.num_frames)
    again = parse_edits(spec.to_json(m.skeleton), m.skeleton, m.num_frames)
    assert again.to_json(m.skeleton) == spec.to_json(m.skeleton)
    written = spec.to_json(m.skeleton)
    assert written["contacts"] == "off" and written["ground"] == {"height": -0.25}
    assert [o["name"] for o in written["objects"]] == ["cup", "crate", "ball"]
    assert written["avoid"][1] == {"object": "ball", "frames": [1, 150], "margin": 0.0}
    assert {"a": {"object": "cup"}, "b": ["RightHand", 60], "length": 0.5} in written["distances"]
    assert len(spec.object_distances) == 2 and len(spec.distances) == 1
    # the defaults, written out: contacts kept, the clip's floor
    plain = parse_edits({"constraints": []}, m.skeleton, m.num_frames).to_json(m.skeleton)
    assert plain["contacts"] == "keep" and plain["ground"] is True
    assert spec.settings.position_weight == 5.0 and spec.settings.distance_weight == 200.0
    assert spec.settings.rotation == "fit" and len(spec.constraints) == 5


SECTION_CASES = {
    # name: (text of EDITS.json, expected line, words that must be in the message)
    "weight": ('{"constraints": [],\n "weights": {"position": -1}}', 2,
               ["weights.position", "positive"]),
    "uniform": ('{"constraints": [],\n "temporal": {\n  "uniform": 1}}', 2,
                ["temporal.uniform", "true or false"]),
    "iterations": ('{"iterations": 2.5,\n "constraints": []}', 1, ["iterations", "2.5"]),
    "tolerance": ('{"constraints": [], "tolerance": -1}', 1, ["tolerance", ">= 0"]),
    "rotate_with_joint": ('{"constraints": [\n {"frame": 3, "joint": "Hips",\n'
                          '  "rotate": {"degrees": 4}}]}', 2, ["constraints[0]", "remove 'joint'"]),
    "zero_axis": ('{"constraints": [\n {"frame": 3,\n  "rotate": {"axis": [0, 0, 0], '
                  '"degrees": 4}}]}', 3, ["constraints[0].rotate.axis", "non-zero"]),
    "no_degrees": ('{"constraints": [{"frame": 3, "fixed": true}, {"frame": 4,\n'
                   '  "rotate": {"axis": [0, 1, 0]}}]}',
                   2, ["constraints[1].rotate", "'degrees'"]),
    "pivot": ('{"constraints": [\n {"frame": 3, "rotate":\n  {"degrees": 4, "pivot": "Hup"}}]}',
              3, ["rotate.pivot", "'Hup'"]),
    "fixed_false": ('{"constraints": [\n {"frame": 3, "fixed": false}]}', 2,
                    ["constraints[0].fixed", "expected true"]),
    "distance_outside": ('{"frames": [5, 9], "constraints": [],\n "distances": [\n'
                         '  {"a": ["Hips", 6],\n   "b": ["Head", 1]}]}', 3,
                         ["distances[0].b", "outside the edited chunk"]),
    "distance_end": ('{"constraints": [], "distances": [\n {"a": ["Hips", 6]}]}', 2,
                     ["distances[0]", "missing key 'b'"]),
    "distance_joint": ('{"constraints": [], "distances": [{"a": ["Hips", 6],\n'
                       ' "b": ["Hed", 1]}]}', 1, ["distances[0].b", "unknown joint 'Hed'"]),
    "distances": ('{"constraints": [],\n "distances": 4}', 1, ["distances", "a list"]),
    # the world: objects, distances to them, avoid, the ground and contacts
    "unknown_object": ('{"constraints": [], "objects": [{"name": "cup", "point": [0, 1, 0]}],\n'
                       ' "distances": [\n  {"a": ["RightHand", 5], "b": {"object": "mug"}}]}', 3,
                       ["distances[0].b.object", "unknown object", "mug", "cup"]),
    "empty_box": ('{"constraints": [], "objects": [\n {"name": "crate",\n  "box": {"min": '
                  '[0, 0, 0], "max": [1, 0, 1]}}]}', 3, ["objects[0].box", "empty or inverted"]),
    "inverted_box": ('{"constraints": [], "objects": [\n {"name": "crate", "box": {"min": '
                     '[0, 2, 0],\n "max": [1, 1, 1]}}]}', 2, ["objects[0].box", "min < max"]),
    "negative_radius": ('{"constraints": [], "objects": [\n {"name": "ball", "sphere":\n'
                        '  {"center": [0, 1, 0], "radius": -0.5}}]}', 3,
                        ["objects[0].sphere.radius", ">= 0"]),
    "nan_point": ('{"constraints": [], "objects": [\n {"name": "cup", "point": [0, NaN, 0]}]}',
                  2, ["objects[0].point", "finite"]),
    "object_twice": ('{"constraints": [], "objects": [{"name": "cup", "point": [0, 1, 0]},\n'
                     ' {"name": "cup", "point": [0, 2, 0]}]}', 2, ["objects[1].name", "twice"]),
    "object_kind": ('{"constraints": [], "objects": [\n {"name": "cup"}]}', 2,
                    ["objects[0]", "exactly one of"]),
    "two_object_ends": ('{"constraints": [], "objects": [{"name": "cup", "point": [0, 1, 0]}],\n'
                        ' "distances": [{"a": {"object": "cup"},\n  "b": {"object": "cup"}}]}',
                        2, ["distances[0]", "both ends"]),
    "avoid_unknown": ('{"constraints": [],\n "avoid": [{"object": "crate"}]}', 2,
                      ["avoid[0].object", "unknown object", "none are defined"]),
    "avoid_margin": ('{"constraints": [], "objects": [{"name": "b", "sphere": {"center": [0, 1, 0],'
                     ' "radius": 1}}],\n "avoid": [{"object": "b",\n "margin": -1}]}', 2,
                     ["avoid[0].margin", ">= 0"]),
    "avoid_joint": ('{"constraints": [], "objects": [{"name": "b", "point": [0, 1, 0]}],\n'
                    ' "avoid": [{"object": "b", "joints": ["RightHnd"]}]}', 2,
                    ["avoid[0].joints", "RightHnd"]),
    "ground": ('{"constraints": [],\n "ground": {"heigth": 0}}', 2, ["ground", "heigth"]),
    "ground_nan": ('{"constraints": [],\n "ground": {"height": NaN}}', 2,
                   ["ground.height", "finite"]),
    "contacts": ('{"constraints": [],\n "contacts": "hold"}', 1, ["contacts", "keep", "hold"]),
}


@pytest.mark.parametrize("case", sorted(SECTION_CASES))
def test_every_section_names_its_line(bundled_walk, tmp_path, case):
    from motionlap.toolkit.edits import parse_edits
    from motionlap.toolkit.errors import MotionlapError

    text, line, words = SECTION_CASES[case]
    m = read_bvh(bundled_walk)
    edits = tmp_path / "EDITS.json"
    edits.write_text(text)
    with pytest.raises(MotionlapError) as e:
        parse_edits(edits, m.skeleton, m.num_frames)
    message = e.value.format()
    assert message.startswith(f"{edits}:{line}: "), message
    for w in words:
        assert w in message, message


def test_a_new_constraint_kind_is_one_class_and_one_registration(bundled_walk, monkeypatch):
    """``"raise": h``: the joint lifted by h along +Y, added from outside the module; the
    reader accepts its key, the edit meets it, the document writes it back."""
    from dataclasses import dataclass
    from typing import ClassVar

    import motionlap.toolkit.edits as edits
    from motionlap.toolkit.edits import Offset, apply_edits, parse_edits

    monkeypatch.setattr(edits, "CONSTRAINT_KINDS", dict(edits.CONSTRAINT_KINDS))

    @edits.constraint_kind
    @dataclass
    class Raise(Offset):
        kind: ClassVar[str] = "raise"

        def read(self, r, where, c):
            self.vector = np.array([0.0, r.number(c, where + ".raise", c["raise"]), 0.0])

        def value_json(self):
            return float(self.vector[1])

    m = read_bvh(bundled_walk)
    doc = {"constraints": [{"frames": [0, 0], "fixed": True},
                           {"joint": "LeftHand", "frame": 40, "raise": 2.0}]}
    spec = parse_edits(doc, m.skeleton, m.num_frames)
    assert isinstance(spec.constraints[1], Raise)
    assert spec.to_json(m.skeleton)["constraints"][1]["raise"] == 2.0
    out = apply_edits(m, spec)
    j = m.skeleton.index("LeftHand")
    moved = out.positions[40, j] - out.original[40, j]
    assert np.allclose(moved, [0, 2.0, 0], atol=0.02 * 2.0)
