"""Hostile input: one line `motionlap: FILE:LINE: ...`, exit 2, no traceback, no output written.

One regression test per class the hostile-input campaign found (BVH
reader, non-regular files, EDITS.json, SKELETON.json, JSON out and the
solver's health, cost without bound), plus the valid variants that must be
accepted (tabs and extra spaces in the header, a BOM, CRLF).
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from helpers import require_extra

from motionlap.toolkit.bvh import read_bvh
from motionlap.toolkit.cli import main
from motionlap.toolkit.edits import parse_edits
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.graph import MAX_BRACED_CHILDREN, skeleton_graph
from motionlap.toolkit.inputs import MAX_CHILDREN
from motionlap.toolkit.jsonio import dumps, load_json_with_lines
from motionlap.toolkit.skeleton_json import read_skeleton_json
from motionlap.toolkit.solver import MotionLaplacianEditor

ROOT_CH = "CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation"
JOINT_CH = "CHANNELS 3 Zrotation Yrotation Xrotation"


def chain_bvh(n_joints=3, frames=4, frame_time="0.033333", offset="0 1 0", root_ch=ROOT_CH,
              joint_ch=JOINT_CH, header=None):
    """A chain J0 -> J1 ... with an End Site, ``frames`` frames of zeros."""
    text = f"HIERARCHY\nROOT J0\n{{\n OFFSET 0 0 0\n {root_ch}\n"
    for i in range(1, n_joints):
        text += f"JOINT J{i}\n{{\n OFFSET {offset}\n {joint_ch}\n"
    text += "End Site\n{\n OFFSET 0 1 0\n}\n" + "}\n" * n_joints
    C = 6 + 3 * (n_joints - 1)
    text += header or f"MOTION\nFrames: {frames}\nFrame Time: {frame_time}\n"
    rows = [" ".join(["0"] * 3 + [str(0.1 * f)] * (C - 3)) for f in range(frames)]
    return text + "".join(r + "\n" for r in rows)


def write(tmp_path, name, content):
    p = tmp_path / name
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content, encoding="utf-8", newline="")
    return p


def refused(capsys, argv, name, line=None, words=()):
    """``main(argv)`` exits 2 with one line naming ``name`` (and ``line``); returns it."""
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    msg = lines[0]
    assert msg.startswith("motionlap: "), msg
    assert os.path.basename(str(name)) in msg, msg
    if line is not None:
        assert f"{os.path.basename(str(name))}:{line}:" in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


def refused_in_time(argv, name, words=(), timeout=120):
    """``motionlap argv`` in a subprocess exits 2 with one line naming ``name``.

    ``timeout`` only catches a hang or a blow-up to minutes (the process is
    killed and the test fails); it is not a speed claim: ``make bench`` times.
    """
    r = subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", *map(str, argv)],
                       capture_output=True, text=True, timeout=timeout)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith("motionlap: ") and os.path.basename(str(name)) in lines[0]
    for w in words:
        assert w in lines[0], lines[0]


def edit_argv(clip, edits, out):
    return ["edit", str(clip), "--edits", str(edits), "-o", str(out)]


@pytest.fixture
def small_edits(tmp_path):
    return write(tmp_path, "edits.json",
                 '{"constraints": [{"joint": "J1", "frame": 1, "offset": [0, 0.2, 0]}]}')


# ---------------------------------------------------------------- 1. the BVH reader

@pytest.mark.parametrize("case", ["superscript_count", "repeated_channel", "huge_offset",
                                  "huge_value", "huge_frame_time", "tiny_frame_time",
                                  "latin1", "binary", "too_many_children"])
def test_bvh_hostile_values_are_refused_with_their_line(tmp_path, capsys, case):
    good = chain_bvh()
    lines = good.split("\n")
    if case == "superscript_count":
        text, line = good.replace(JOINT_CH, "CHANNELS \u00b3 Zrotation Yrotation Xrotation", 1), 9
    elif case == "repeated_channel":
        text, line = good.replace(JOINT_CH, "CHANNELS 3 Xrotation Xrotation Xrotation", 1), 9
    elif case == "huge_offset":
        text, line = good.replace("OFFSET 0 1 0", "OFFSET 0 1e200 0", 1), 8
    elif case == "huge_value":
        motion_at = lines.index("MOTION")
        lines[motion_at + 4] = lines[motion_at + 4].replace("0.1", "1e300", 1)
        text, line = "\n".join(lines), motion_at + 5
    elif case == "huge_frame_time":
        text = chain_bvh(frame_time="1e300")
        line = text.split("\n").index("Frame Time: 1e300") + 1
    elif case == "tiny_frame_time":
        text = chain_bvh(frame_time="1e-320")
        line = text.split("\n").index("Frame Time: 1e-320") + 1
    elif case == "latin1":
        text, line = good.replace("J1", "H\u00fcfte").encode("latin-1"), 6
    elif case == "binary":
        text, line = b"HIERARCHY\nROOT \x00\x01\x02\xff\n", 2
    else:
        text = "HIERARCHY\nROOT R\n{\n OFFSET 0 0 0\n " + ROOT_CH + "\n"
        for i in range(MAX_CHILDREN + 1):
            text += f"JOINT K{i}\n{{\n OFFSET 1 1 {i}\n {JOINT_CH}\n}}\n"
        line = 6 + 5 * MAX_CHILDREN
        text += "}\nMOTION\nFrames: 0\nFrame Time: 0.1\n"
    clip = write(tmp_path, "bad.bvh", text)
    refused(capsys, ["info", clip], clip, line)
    out = tmp_path / "out.bvh"
    refused(capsys, edit_argv(clip, write(tmp_path, "e.json", '{"constraints": []}'), out),
            clip, line)
    assert not out.exists()


def test_bvh_zero_frames_reads_but_an_edit_is_a_clear_error(tmp_path, capsys, small_edits):
    clip = write(tmp_path, "zero.bvh", chain_bvh(frames=0))
    assert main(["info", str(clip)]) == 0
    capsys.readouterr()
    out = tmp_path / "out.bvh"
    refused(capsys, edit_argv(clip, small_edits, out), "edits.json", words=["no frames"])
    assert not out.exists()


def test_bvh_deep_hierarchy_reads_edits_and_writes(tmp_path, capsys):
    """990 joints in one chain: no RecursionError anywhere (read, graph, solve, fit, write)."""
    clip = write(tmp_path, "deep.bvh", chain_bvh(n_joints=990, frames=3))
    m = read_bvh(clip)
    assert m.skeleton.num_joints == 991
    assert m.skeleton.height() > 0
    edits = write(tmp_path, "e.json",
                  '{"constraints": [{"joint": "J500", "frame": 1, "offset": [0.5, 0, 0]}]}')
    out = tmp_path / "out.bvh"
    assert main(edit_argv(clip, edits, out)) == 0, capsys.readouterr().err
    assert read_bvh(out).skeleton.num_joints == 991


def test_bvh_more_joints_than_the_limit_is_refused(tmp_path, capsys, monkeypatch):
    import motionlap.toolkit.bvh
    monkeypatch.setattr(motionlap.toolkit.bvh, "MAX_JOINTS", 50)
    clip = write(tmp_path, "long.bvh", chain_bvh(n_joints=60, frames=1))
    refused(capsys, ["info", clip], clip, words=["more than 50 joints"])


@pytest.mark.parametrize("variant", ["tab", "spaces", "bom", "crlf", "bom_crlf"])
def test_bvh_valid_variants_are_accepted(tmp_path, capsys, variant):
    text = chain_bvh()
    if variant == "tab":
        text = text.replace("Frame Time:", "Frame\tTime:").replace("Frames:", "Frames:\t")
    elif variant == "spaces":
        text = text.replace("Frame Time:", "Frame   Time :").replace("Frames:", "Frames :")
    if "crlf" in variant:
        text = text.replace("\n", "\r\n")
    raw = text.encode("utf-8")
    if "bom" in variant:
        raw = b"\xef\xbb\xbf" + raw
    clip = write(tmp_path, "ok.bvh", raw)
    assert main(["info", str(clip)]) == 0, capsys.readouterr().err
    m = read_bvh(clip)
    assert m.num_frames == 4 and m.frame_time == pytest.approx(0.033333)
    assert m.skeleton.names[0] == "J0"


# ---------------------------------------------------------------- 2. regular files only

@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_refused_without_waiting(tmp_path, capsys, bundled_walk, small_edits):
    fifo = tmp_path / "clip.bvh"
    os.mkfifo(fifo)     # opened blocking, nobody writing: the command would wait forever
    refused_in_time(["info", fifo], fifo, words=["FIFO", "regular file"])
    efifo = tmp_path / "fifo_edits.json"
    os.mkfifo(efifo)
    refused_in_time(edit_argv(bundled_walk, efifo, tmp_path / "o.bvh"), efifo,
                    words=["regular file"])


def test_a_device_or_folder_is_refused(tmp_path, capsys, bundled_walk):
    if os.path.exists("/dev/zero"):
        refused(capsys, ["info", "/dev/zero"], "/dev/zero", words=["device"])
        refused(capsys, edit_argv(bundled_walk, "/dev/zero", tmp_path / "o.bvh"), "/dev/zero",
                words=["device"])
    folder = tmp_path / "dir.bvh"
    folder.mkdir()
    refused(capsys, ["info", folder], folder, words=["folder"])


def test_a_file_beyond_the_size_limit_is_refused(tmp_path, capsys, monkeypatch):
    import motionlap.toolkit.bvh
    import motionlap.toolkit.inputs
    clip = write(tmp_path, "big.bvh", chain_bvh(frames=200))
    monkeypatch.setattr(motionlap.toolkit.inputs.check_regular_file, "__defaults__", (1000,))
    refused(capsys, ["info", clip], clip, words=["at most 1000"])
    monkeypatch.setattr(motionlap.toolkit.bvh, "MAX_CLIP_BYTES", 1000)
    with pytest.raises(MotionlapError, match="at most 1000"):
        read_bvh(clip)


# ---------------------------------------------------------------- 3. EDITS.json

@pytest.mark.parametrize("case", ["long_int", "int400", "deep", "weight", "alpha", "beta", "offset",
                                  "non_object", "position", "degrees", "length"])
def test_edits_hostile_numbers_and_shapes_name_their_line(tmp_path, capsys, bundled_walk, case):
    c0 = '{"joint": "RightFoot", "frame": 3, "offset": [0, 1, 0]}'
    docs = {
        "long_int": ('{\n"constraints": [\n{"joint": "RightFoot", "frame": ' + "9" * 5000
                     + ', "fixed": true}]}', 3),
        "deep": ('{"constraints": [],\n"x": ' + "[" * 100000 + "]" * 100000 + "}", 2),
        "weight": ('{"constraints": [\n{"joint": "RightFoot", "frame": 3, "offset": [0, 1, 0],'
                   ' "weight": 1e160}]}', 2),
        "int400": ('{"constraints": [],\n"temporal": {"alpha": 1' + "0" * 400 + '}}', 2),
        "alpha": ('{\n"temporal": {"alpha": 1e308},\n"constraints": []}', 2),
        "beta": ('{\n"temporal": {\n"beta": 1e4},\n"constraints": []}', 2),
        "offset": ('{"constraints": [\n\n{"joint": "RightFoot", "frame": 3, "offset": '
                   '[0, 1e200, 0]}]}', 3),
        "position": ('{"constraints": [\n{"joint": "RightFoot", "frame": 3, "position": '
                     '[0, 1, 1' + "0" * 400 + ']}]}', 2),
        "degrees": ('{"constraints": [\n{"frame": 3, "rotate": {"degrees": 1e300}}]}', 2),
        "length": ('{"constraints": [],\n"distances": [\n{"a": ["LeftHand", 3], '
                   '"b": ["RightHand", 3], "length": 1e9}]}', 3),
        "non_object": ('{\n"constraints": [' + c0 + ', 5]}', 1),
    }
    text, line = docs[case]
    edits = write(tmp_path, "edits.json", text)
    out = tmp_path / "out.bvh"
    refused(capsys, edit_argv(bundled_walk, edits, out), edits, line)
    assert not out.exists()


def test_edits_latin1_and_bom(tmp_path, capsys, bundled_walk):
    good = '{"constraints": [{"joint": "RightFoot", "frame": 3, "offset": [0, 1, 0]}]}'
    bom = write(tmp_path, "bom.json", b"\xef\xbb\xbf" + good.encode())
    m = read_bvh(bundled_walk)
    assert len(parse_edits(bom, m.skeleton, m.num_frames).constraints) == 1
    bad = write(tmp_path, "latin.json", '{"constraints": [],\n"x\u00e9": 1}'.encode("latin-1"))
    refused(capsys, edit_argv(bundled_walk, bad, tmp_path / "o.bvh"), bad, 2, ["UTF-8"])


def test_edits_lines_are_found_in_linear_time(bundled_walk, tmp_path):
    """300,000 constraints: every line right, and a bad last one named by its line, in one
    command (the line search was quadratic: 118 s at 100,000, some 18 minutes here)."""
    m = read_bvh(bundled_walk)
    n = 300_000
    text = '{"constraints": [\n' + ",\n".join(
        f'{{"joint": "RightFoot", "frame": {i % 300}, "offset": [0, 0.001, 0]}}'
        for i in range(n)) + "\n]}\n"
    doc = load_json_with_lines(text)
    assert [c.line for c in doc["constraints"][:3]] == [2, 3, 4]
    assert doc["constraints"][-1].line == n + 1
    spec = parse_edits(doc, m.skeleton, m.num_frames)
    assert len(spec.constraints) == n
    bad = write(tmp_path, "bad.json", text.replace('"frame": 299, "offset": [0, 0.001, 0]}\n]',
                                                   '"frame": 99999, "offset": [0, 0.001, 0]}\n]'))
    refused_in_time(edit_argv(bundled_walk, bad, tmp_path / "o.bvh"), f"bad.json:{n + 1}:",
                    words=["99999"])


def test_json_lines_with_strings_holding_brackets_and_escapes():
    text = '{"a": [1, {"b": "x\\\\\\"}{["}],\n"c": {\n"d": "{[\\\\"}, "e": [{}, {"f": 1}]}'
    doc = load_json_with_lines(text)
    assert doc.line == 1 and doc["a"][1].line == 1 and doc["c"].line == 2
    assert doc["a"][1]["b"] == 'x\\"}{['
    assert [o.line for o in doc["e"]] == [3, 3]
    with pytest.raises(MotionlapError, match="duplicate key"):
        load_json_with_lines('{"a": 1,\n"b": {"c": 1, "c": 2}}')


# ---------------------------------------------------------------- 4. SKELETON.json

def spine_line(text):
    """The line where the object of joint Spine starts in ``json.dumps(doc, indent=1)``."""
    lines = text.split("\n")
    return next(i for i, t in enumerate(lines) if '"name": "Spine"' in t)  # 1-based: the "{"


def skeleton_doc(**change):
    doc = {"units": "meters", "up_axis": "+Y", "joints": [
        {"name": "Hips", "parent": None, "position": [0, 1, 0]},
        {"name": "Spine", "parent": "Hips", "position": [0, 1.5, 0]}],
        "end_sites": [{"parent": "Spine", "position": [0, 1.8, 0]}]}
    doc.update(change)
    return doc


@pytest.mark.parametrize("case", ["list_parent", "latin1", "flat", "huge"])
def test_skeleton_json_hostile(tmp_path, capsys, bundled_walk, case):
    if case == "list_parent":
        doc = skeleton_doc()
        doc["joints"][1]["parent"] = ["Hips"]
        text = json.dumps(doc, indent=1)
        line = spine_line(text)
    elif case == "latin1":
        text, line = json.dumps(skeleton_doc(), indent=1).replace(
            '"meters"', '"m\u00e8tres"').encode("latin-1"), 2
    elif case == "flat":
        doc = skeleton_doc(joints=[{"name": "Hips", "parent": None, "position": [0, 1, 0]},
                                   {"name": "Spine", "parent": "Hips", "position": [1, 1, 0]}],
                           end_sites=[])
        text, line = json.dumps(doc, indent=1), 1
    else:
        doc = skeleton_doc()
        doc["joints"][1]["position"] = [0, 1e300, 0]
        text = json.dumps(doc, indent=1)
        line = spine_line(text)
    target = write(tmp_path, "target.json", text)
    with pytest.raises(MotionlapError) as e:
        read_skeleton_json(target)
    assert e.value.path == str(target) and e.value.line == line
    out = tmp_path / "out.bvh"
    refused(capsys, ["retarget", bundled_walk, "--to", target, "-o", out], target, line)
    assert not out.exists()


# ---------------------------------------------------------------- 5. JSON out, solver health

def test_dumps_never_writes_nan_or_infinity():
    text = dumps({"a": float("nan"), "b": [np.float64("inf"), 1.5], "c": np.array([1.0, -np.inf])})
    assert json.loads(text) == {"a": None, "b": [None, 1.5], "c": [1.0, None]}
    assert "NaN" not in text and "Infinity" not in text


def test_root_only_clip_report_is_strict_json(tmp_path, capsys):
    text = ("HIERARCHY\nROOT R\n{\n OFFSET 0 0 0\n " + ROOT_CH + "\n}\nMOTION\nFrames: 3\n"
            "Frame Time: 0.1\n0 0 0 0 0 0\n1 0 0 0 0 0\n2 0 0 0 0 0\n")
    clip = write(tmp_path, "root.bvh", text)
    assert main(["info", str(clip), "--json"]) == 0
    out = capsys.readouterr().out
    json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in info --json"))
    edits = write(tmp_path, "e.json",
                  '{"constraints": [{"joint": "R", "frame": 1, "offset": [0, 0.5, 0]}]}')
    report = tmp_path / "r.json"
    code = main(edit_argv(clip, edits, tmp_path / "o.bvh") + ["--report", str(report)])
    capsys.readouterr()
    if code == 0:
        json.loads(report.read_text(), parse_constant=lambda c: pytest.fail(f"{c} in report"))


def test_solver_refuses_a_non_finite_or_diverged_solution(bundled_walk):
    m = read_bvh(bundled_walk).slice(0, 20)
    ed = MotionLaplacianEditor(m.skeleton, m.positions())
    v = [ed.vertex(0, "Hips"), ed.vertex(10, "RightFoot")]
    ed.set_constraints(v, ed.original[v])
    ed.solve()
    ed.factor.solve = lambda rhs: np.full_like(rhs, np.nan)
    with pytest.raises(MotionlapError, match="not finite"):
        ed.solve()
    ed.factor.solve = lambda rhs: np.full_like(rhs, 1e12)
    with pytest.raises(MotionlapError, match="diverged"):
        ed.solve()


# ---------------------------------------------------------------- 6. cost without bound

def test_braces_are_capped_and_wide_joints_refused(tmp_path, capsys, bundled_walk):
    m = read_bvh(bundled_walk)
    g = skeleton_graph(m.skeleton, m.positions())
    assert len(g.braces) > 0  # the real skeleton keeps its pelvis and shoulder braces
    k = MAX_BRACED_CHILDREN + 4
    text = "HIERARCHY\nROOT R\n{\n OFFSET 0 0 0\n " + ROOT_CH + "\n"
    for i in range(k):
        text += f"JOINT K{i}\n{{\n OFFSET {i % 3 - 1} 1 {i}\n {JOINT_CH}\n}}\n"
    text += "}\nMOTION\nFrames: 2\nFrame Time: 0.1\n" + (" ".join(["0"] * (6 + 3 * k)) + "\n") * 2
    clip = write(tmp_path, "wide.bvh", text)
    wide = read_bvh(clip)
    assert len(skeleton_graph(wide.skeleton, wide.positions()).braces) == 0
    edits = write(tmp_path, "e.json",
                  '{"constraints": [{"joint": "K3", "frame": 1, "offset": [0, 0.2, 0]}]}')
    assert main(edit_argv(clip, edits, tmp_path / "o.bvh")) == 0, capsys.readouterr().err
    text = "HIERARCHY\nROOT R\n{\n OFFSET 0 0 0\n " + ROOT_CH + "\n"
    for i in range(3000):
        text += f"JOINT K{i}\n{{\n OFFSET 1 1 {i}\n {JOINT_CH}\n}}\n"
    clip = write(tmp_path, "wider.bvh", text + "}\nMOTION\nFrames: 0\nFrame Time: 0.1\n")
    refused_in_time(["info", clip], clip, words=[f"more than {MAX_CHILDREN} children"])


# ---------------------------------------------------------------- meshes

def test_obj_vertex_with_two_numbers(tmp_path):
    require_extra("trimesh", "skinning")
    from motionlap.skinning.mesh_io import load_mesh
    obj = write(tmp_path, "m.obj", "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(MotionlapError) as e:
        load_mesh(obj)
    assert e.value.line == 2 and "3 coordinates" in e.value.message


@pytest.mark.parametrize("scale, message", [
    ("1e300", "scale must be a number from 1e-06 to 1e+06"),
    ("1e5", "scale 100000 makes lengths of"),
    ("-1", "scale must be a number from"),
])
def test_scale_out_of_range_is_refused(bundled_walk, capsys, scale, message):
    assert main(["info", str(bundled_walk), "--scale", scale]) == 2
    err = capsys.readouterr().err
    assert err.startswith("motionlap: ") and message in err and err.count("\n") == 1


def test_root_only_pose_distortion_is_finite():
    from motionlap.toolkit.metrics import pose_distortion

    P = np.zeros((3, 1, 3))
    assert np.array_equal(pose_distortion(P, P + 1.0, 0.0), np.zeros(3))


def test_a_flat_bvh_target_is_refused(tmp_path, capsys, bundled_walk):
    end_up, end_flat = "End Site\n{\n OFFSET 0 1 0", "End Site\n{\n OFFSET 1 0 0"
    text = chain_bvh(3, offset="1 0 0").replace(end_up, end_flat)
    flat = write(tmp_path, "flat.bvh", text)                           # no height along +Y
    assert main(["retarget", str(bundled_walk), "--to", str(flat),
                 "-o", str(tmp_path / "o.bvh")]) == 2
    err = capsys.readouterr().err
    assert "flat.bvh: the target has no height" in err and err.count("\n") == 1
    assert not (tmp_path / "o.bvh").exists()


def test_repeated_whole_clip_pins_cost_what_one_does(bundled_walk, tmp_path, capsys):
    """2,000 whole-clip `fixed` constraints took 68 s and 3.1 GB: repeats merge (weights in
    quadrature), and more rows than the limit allows is refused with the file."""
    from motionlap.toolkit.edits import MAX_ROWS_PER_VERTEX

    F = read_bvh(bundled_walk).num_frames
    same = write(tmp_path, "same.json", json.dumps(
        {"constraints": [{"frames": [0, F - 1], "fixed": True}] * 2000}))
    assert main(edit_argv(bundled_walk, same, tmp_path / "o.bvh")) == 0   # its cost: bench
    assert read_bvh(tmp_path / "o.bvh").num_frames == F
    many = write(tmp_path, "many.json", json.dumps(
        {"constraints": [{"frames": [i, F - 1], "fixed": True}
                         for i in range(MAX_ROWS_PER_VERTEX + 4)]}))
    capsys.readouterr()
    assert main(edit_argv(bundled_walk, many, tmp_path / "o2.bvh")) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"motionlap: {many}: constraints: they ask for") and \
        err.count("\n") == 1
    assert not (tmp_path / "o2.bvh").exists()


def test_retarget_and_skin_blame_the_right_file(tmp_path, capsys, bundled_walk):
    """An unknown joint in --map names the map; clips of different lengths name the odd one;
    a zero-frame motion for `skin` names the motion (each was a message without a file or
    a traceback)."""
    from motionlap.toolkit.paths import DATA_DIR

    skeleton = DATA_DIR / "walk_character_skeleton.json"
    bad_map = write(tmp_path, "map.json", '{"Hips": "Nope"}')
    assert main(["retarget", str(bundled_walk), "--to", str(skeleton), "--map", str(bad_map),
                 "-o", str(tmp_path / "o.bvh")]) == 2
    assert capsys.readouterr().err.startswith(f"motionlap: {bad_map}: joint map:")
    text = bundled_walk.read_text()
    head, motion = text[:text.index("MOTION")], text[text.index("MOTION"):].split("\n")
    short = write(tmp_path, "short.bvh", head + "\n".join(
        ["MOTION", "Frames: 4", motion[2]] + motion[3:7]) + "\n")
    assert main(["retarget", str(bundled_walk), str(short), "--to", str(skeleton),
                 "--to", str(skeleton), "-o", str(tmp_path / "a.bvh"),
                 "-o", str(tmp_path / "b.bvh")]) == 2
    assert capsys.readouterr().err.startswith(f"motionlap: {short}: 4 frames where")
    require_extra("igl", "skinning")
    zero = write(tmp_path, "zero.bvh",
                 text[:text.index("MOTION")] + "MOTION\nFrames: 0\nFrame Time: 0.008333\n")
    assert main(["skin", str(DATA_DIR / "walk_character.obj"), "--skeleton", str(skeleton),
                 "--motion", str(zero), "-o", str(tmp_path / "z.glb")]) == 2
    assert capsys.readouterr().err.startswith(f"motionlap: {zero}: the motion has no frames")
    assert not list(tmp_path.glob("*.glb")) and not list(tmp_path.glob("[ab].bvh"))


def test_a_clip_of_too_many_frames_is_refused_before_its_frames_are_read(bundled_walk,
                                                                         tmp_path, capsys):
    """A BVH header (or an AMC's line count) promising more frames x joints than
    MAX_CLIP_SAMPLES is one line, before a frame is parsed (a 100 MB AMC peaked at 5 GB)."""
    import re

    from motionlap.toolkit.inputs import MAX_CLIP_SAMPLES

    text = re.sub(r"Frames:\s*\d+", f"Frames: {MAX_CLIP_SAMPLES}", bundled_walk.read_text())
    clip = write(tmp_path, "long.bvh", text)
    refused(capsys, ["info", clip], clip, words=["frames x joints"])


def test_an_amc_of_too_many_lines_is_refused_before_a_line_is_split(mocap_dir, tmp_path,
                                                                    capsys):
    """Each AMC line is read into strings to be checked (0.7 kB a line at the peak): past
    MAX_AMC_LINES it is one line, counted first (a 100 MB AMC peaked at 3 GB)."""
    from motionlap.toolkit.inputs import MAX_AMC_LINES

    write(tmp_path, "01.asf", (mocap_dir / "asfamc" / "01.asf").read_text())
    clip = write(tmp_path, "01_99.amc", ":FULLY-SPECIFIED\n:DEGREES\n" + "1\n" * MAX_AMC_LINES)
    refused(capsys, ["info", clip], clip, words=["lines", f"{MAX_AMC_LINES:,}"])
