"""CMU ASF/AMC reading: the real files in ../shared against an independent reading and
against the BVH conversion of the same take, BVH output, bad input with its line, and
finding the subject's .asf beside the clip."""
from __future__ import annotations

import random
import shutil

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionlap.toolkit.asfamc import DEFAULT_FRAME_TIME, asf_for, read_amc
from motionlap.toolkit.bvh import bvh_text, read_bvh
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.skeleton import JOINT_CHANNELS, ROOT_CHANNELS

BVH_01_01 = "cmu_01_01_playground_forward_jumps_turn.bvh"


# --- an independent reading: loops, scipy, straight from the README's convention ----------

def reference_asf(path):
    """Bones (direction, length, axis, dof), the root's order and orientation, children."""
    bones, children, root = {}, {}, {}
    section, bone = None, None
    for line in open(path, encoding="utf-8").read().splitlines():
        w = line.split()
        if not w or w[0].startswith("#"):
            continue
        if w[0].startswith(":"):
            section = w[0]
            continue
        if section == ":root":
            root[w[0]] = w[1:]
        elif section == ":bonedata":
            if w[0] == "begin":
                bone = {"dof": []}
            elif w[0] == "end":
                bones[bone["name"]] = bone
            elif w[0] == "name":
                bone["name"] = w[1]
            elif w[0] == "direction":
                bone["direction"] = np.array([float(x) for x in w[1:4]])
            elif w[0] == "length":
                bone["length"] = float(w[1])
            elif w[0] == "axis":
                bone["axis"] = ([float(x) for x in w[1:4]], w[4])
            elif w[0] == "dof":
                bone["dof"] = w[1:]
        elif section == ":hierarchy" and w[0] not in ("begin", "end"):
            children[w[0]] = w[1:]
    return bones, children, root


def reference_frames(path):
    """One dict per frame: bone name -> list of float."""
    frames = []
    for line in open(path, encoding="utf-8").read().splitlines():
        w = line.split()
        if not w or w[0].startswith(("#", ":")):
            continue
        if w[0].isdigit() and len(w) == 1:
            frames.append({})
        else:
            frames[-1][w[0]] = [float(x) for x in w[1:]]
    return frames


def axis_frame(angles, order):
    # 'axis ax ay az XYZ': C = Rz(az) Ry(ay) Rx(ax), i.e. extrinsic x, then y, then z
    return Rotation.from_euler(order.lower(), angles, degrees=True)


def reference_pose(asf, frame):
    """(start, end) of every bone and the root's position, for one frame, bone by bone."""
    bones, children, root = asf
    order = root["order"]
    values = dict(zip(order, frame["root"]))
    position = np.array([values.get(t, 0.0) for t in ("TX", "TY", "TZ")])
    raxes = [d for d in order if d.startswith("R")]
    C = axis_frame([float(x) for x in root.get("orientation", ["0", "0", "0"])],
                   root.get("axis", ["XYZ"])[0])
    M = Rotation.from_euler("".join(d[1].lower() for d in raxes),
                            [values[d] for d in raxes], degrees=True)
    world = {"root": C * M * C.inv()}
    start, end = {}, {"root": position}
    todo = ["root"]
    while todo:
        parent = todo.pop()
        for b in children.get(parent, []):
            bone = bones[b]
            start[b] = end[parent]
            C = axis_frame(*bone["axis"])
            if bone["dof"]:
                M = Rotation.from_euler("".join(d[1] for d in bone["dof"]), frame[b],
                                        degrees=True)
            else:
                M = Rotation.identity()
            world[b] = world[parent] * C * M * C.inv()
            end[b] = start[b] + world[b].apply(bone["direction"] * bone["length"])
            todo.append(b)
    return position, start, end


@pytest.fixture(scope="module")
def asfamc(cmu_clip):
    """The four files of shared/mocap/asfamc."""
    return {name: cmu_clip(f"asfamc/{name}") for name in
            ("01.asf", "01_01.amc", "11.asf", "11_01.amc")}


@pytest.mark.parametrize("clip", ["01_01", "11_01"])
def test_positions_equal_an_independent_reading(asfamc, clip):
    amc = asfamc[f"{clip}.amc"]
    asf_path = asfamc[clip.split("_")[0] + ".asf"]
    m = read_amc(amc)
    sk = m.skeleton
    P = m.positions()
    asf = reference_asf(asf_path)
    frames = reference_frames(amc)
    assert m.num_frames == len(frames)
    h = sk.height()
    worst = 0.0
    for f in sorted({0, 1, 2, len(frames) // 3, len(frames) // 2, len(frames) - 1}):
        position, start, end = reference_pose(asf, frames[f])
        worst = max(worst, np.abs(P[f, 0] - position).max())
        for b in start:
            j = sk.index(b)
            worst = max(worst, np.abs(P[f, j] - start[b]).max())
            if not asf[1].get(b):  # a leaf: its End Site is the bone's end
                worst = max(worst, np.abs(P[f, sk.index(b + "_End")] - end[b]).max())
    print(f"{clip}: largest difference from the independent reading {worst:.3g} units "
          f"(height {h:.2f})")
    assert worst <= 1e-5 * h


def chain(sk, first):
    """``first`` and its single-child descendants down to the End Site."""
    out = [first]
    while True:
        kids = sk.children(out[-1])
        if len(kids) != 1:
            return out
        out.append(int(kids[0]))


def test_leg_joints_equal_the_bvh_conversion(asfamc, cmu_clip):
    """AMC frame i is BVH frame i + 1 (the conversion's T-pose first); the legs agree to
    the BVH's 4-decimal rounding (the upper body does not: the conversion changed lengths)."""
    m = read_amc(asfamc["01_01.amc"])
    b = read_bvh(cmu_clip(BVH_01_01))
    assert b.num_frames == m.num_frames + 1
    P, Q = m.positions(), b.positions()[1:]
    worst = {}
    for amc_first, bvh_first in (("lhipjoint", "LHipJoint"), ("rhipjoint", "RHipJoint")):
        amc_chain = [0] + chain(m.skeleton, m.skeleton.index(amc_first))
        bvh_chain = [0] + chain(b.skeleton, b.skeleton.index(bvh_first))
        # root/Hips, hip joint, femur/UpLeg, tibia/Leg, foot, toes, toes' End Site
        assert len(amc_chain) == len(bvh_chain) == 7
        for ja, jb in zip(amc_chain, bvh_chain):
            worst[f"{m.skeleton.names[ja]}={b.skeleton.names[jb]}"] = \
                float(np.abs(P[:, ja] - Q[:, jb]).max())
    print("largest leg differences from the BVH (units):",
          {k: f"{v:.2g}" for k, v in worst.items()})
    assert max(worst.values()) <= 2e-4


def test_layout_of_01_01(asfamc):
    m = read_amc(asfamc["01_01.amc"])
    sk = m.skeleton
    assert m.num_frames == 2751 and m.frame_time == DEFAULT_FRAME_TIME == 1 / 120
    assert sk.num_joints == 31 + 7 and sk.end_site.sum() == 7
    assert sk.names[:7] == ["root", "lhipjoint", "lfemur", "ltibia", "lfoot", "ltoes",
                            "ltoes_End"]
    assert sk.channels[0] == ROOT_CHANNELS
    assert all(ch == JOINT_CHANNELS for ch, e in zip(sk.channels[1:], sk.end_site[1:]) if not e)
    assert all(ch == () for ch, e in zip(sk.channels, sk.end_site) if e)
    # a bone without dof (the hip joints) holds still: zero rotation
    assert np.allclose(m.rotations[:, sk.index("lhipjoint")], np.eye(3))
    # the rest offsets are the parent bone's direction * length (lfemur: 0.566809 * 2.40479)
    assert sk.offsets[sk.index("lfemur")] == pytest.approx([1.363057, -1.794627, 0.839291],
                                                           abs=1e-6)
    assert 15 < sk.height() < 40  # CMU units, not metres


@pytest.mark.parametrize("clip", ["01_01.amc", "11_01.amc"])
def test_written_as_bvh_reads_back_to_the_same_positions(asfamc, clip):
    m = read_amc(asfamc[clip])
    text = bvh_text(m)
    b = read_bvh("written.bvh", text=text)
    assert b.skeleton.names == m.skeleton.names
    assert b.skeleton.channels == m.skeleton.channels
    assert b.num_frames == m.num_frames and b.frame_time == pytest.approx(m.frame_time, rel=1e-6)
    diff = np.abs(b.positions() - m.positions()).max()
    print(f"{clip}: BVH round trip {diff:.3g} units")
    assert diff <= 1e-6 * m.skeleton.height()
    # the written curves are continuous except where ZYX is near gimbal lock
    assert np.allclose(b.source_channels, m.source_channels, atol=1e-6)


def test_asf_beside_the_clip_is_found(asfamc, tmp_path):
    shutil.copy(asfamc["11_01.amc"], tmp_path / "11_01.amc")
    shutil.copy(asfamc["11.asf"], tmp_path / "11.asf")
    assert asf_for(tmp_path / "11_01.amc") == tmp_path / "11.asf"
    found = read_amc(tmp_path / "11_01.amc")
    given = read_amc(asfamc["11_01.amc"], asf=asfamc["11.asf"])
    assert np.array_equal(found.positions(), given.positions())
    # the other subject's skeleton gives other bone lengths: it is really the one read
    other = read_amc(tmp_path / "11_01.amc", asf=asfamc["01.asf"])
    assert not np.allclose(other.positions(), found.positions())
    (tmp_path / "11.asf").unlink()
    with pytest.raises(MotionlapError) as e:
        read_amc(tmp_path / "11_01.amc")
    assert str(tmp_path / "11.asf") in e.value.message and "(asf=, --asf FILE)" in e.value.message
    assert e.value.path == str(tmp_path / "11_01.amc")


# --- small generated files: the convention by hand, options, every error with its line ----

ASF = """\
# a small skeleton
:version 1.10
:name TEST
:units
  mass 1.0
  length 0.45
  angle deg
:documentation
   free text: anything goes here
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name arm
     direction 1 0 0
     length 2
     axis 0 0 90 XYZ
    dof rx
    limits (-180.0 180.0)
  end
  begin
     id 2
     name hip
     direction 0 -1 0
     length 1
     axis 0 0 0 XYZ
  end
  begin
     id 3
     name thigh
     direction 0 -1 0
     length 4
     axis 10 -20 30 XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-60.0 70.0)
  end
  begin
     id 4
     name shin
     direction 0 -1 0
     length 4
     axis 0 0 20 XYZ
    dof rx rz
    limits (-10.0 170.0)
           (-10.0 10.0)
  end
:hierarchy
  begin
    root arm hip
    hip thigh
    thigh shin
  end
"""

AMC = """\
# a small motion
:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
arm 90
thigh 0 0 0
shin 0 0
2
root 0 0 0 0 0 90
arm 0
thigh 10 20 30
shin 40 5
3
root 0.5 0 0 5 6 7
arm -30
thigh -10 0 15
shin 60 -5
"""


def write(tmp_path, asf=ASF, amc=AMC, stem="7"):
    (tmp_path / f"{stem}.asf").write_text(asf, encoding="utf-8", newline="")
    (tmp_path / f"{stem}_01.amc").write_text(amc, encoding="utf-8", newline="")
    return tmp_path / f"{stem}_01.amc"


def line_of(text, snippet, nth=1):
    """1-based line of the ``nth`` line that contains ``snippet``."""
    hits = [i + 1 for i, line in enumerate(text.split("\n")) if snippet in line]
    return hits[nth - 1]


def replace_nth(text, old, new, nth=1):
    lines = text.split("\n")
    k = [i for i, line in enumerate(lines) if old in line][nth - 1]
    lines[k] = lines[k].replace(old, new)
    return "\n".join(lines)


def test_the_convention_by_hand(tmp_path):
    """``arm`` points along +X with local frame Rz(90): its rx turns about the world's Y."""
    m = read_amc(write(tmp_path))
    sk = m.skeleton
    P = m.positions()
    arm_end = sk.index("arm_End")
    assert sk.names == ["root", "arm", "arm_End", "hip", "thigh", "shin", "shin_End"]
    # frame 1: root at (1, 2, 3); Ry(90) carries (2, 0, 0) to (0, 0, -2)
    assert P[0, 0] == pytest.approx([1, 2, 3])
    assert P[0, arm_end] - P[0, 0] == pytest.approx([0, 0, -2], abs=1e-12)
    # the legs at rest: straight down from the hip's end
    assert P[0, sk.index("shin_End")] == pytest.approx([1, 2 - 9, 3], abs=1e-12)
    # frame 2: the root's rz 90 turns the arm to +Y
    assert P[1, arm_end] == pytest.approx([0, 2, 0], abs=1e-12)
    assert m.frame_time == pytest.approx(1 / 120)


def in_radians(amc):
    """The AMC with every angle in radians (the root's last three values, all of the others)."""
    out = []
    for line in amc.split("\n"):
        w = line.split()
        if len(w) > 1 and not w[0].startswith(("#", ":")):
            keep = 4 if w[0] == "root" else 1
            w = w[:keep] + [repr(float(np.radians(float(v)))) for v in w[keep:]]
            line = "\t".join(w) if w[0] == "root" else " ".join(w)
        out.append(line)
    return "\n".join(out)


def test_radians_rate_bom_crlf_and_tabs(tmp_path):
    for sub in "abc":
        (tmp_path / sub).mkdir()
    base = read_amc(write(tmp_path / "a"))
    amc = in_radians(AMC).replace(":DEGREES", ":RADIANS\n:SAMPLES-PER-SECOND 60")
    m = read_amc(write(tmp_path / "b", amc="\ufeff" + amc.replace("\n", "\r\n")))
    assert m.frame_time == pytest.approx(1 / 60)
    assert np.abs(m.positions() - base.positions()).max() < 1e-12
    # 'angle rad' in the ASF's :units: the axes, and the AMC's values without :DEGREES
    asf = ASF.replace("angle deg", "angle rad")
    for axis in ("0 0 90", "10 -20 30", "0 0 20"):
        asf = asf.replace(f"axis {axis} XYZ", "axis " + " ".join(
            repr(float(np.radians(float(v)))) for v in axis.split()) + " XYZ")
    m = read_amc(write(tmp_path / "c", asf=asf, amc=in_radians(AMC).replace(":DEGREES\n", "")))
    assert np.abs(m.positions() - base.positions()).max() < 1e-12
    # :DEGREES in the AMC wins over the ASF's radians
    m = read_amc(write(tmp_path / "c", asf=asf, amc=AMC))
    assert np.abs(m.positions() - base.positions()).max() < 1e-12
    # both units in one file: which one the values are in cannot be told
    with pytest.raises(MotionlapError, match=":RADIANS after :DEGREES"):
        read_amc(write(tmp_path / "c", amc=AMC.replace(":DEGREES", ":DEGREES\n:RADIANS")))


def expect(tmp_path, line, words, asf=ASF, amc=AMC, which="amc"):
    path = write(tmp_path, asf, amc)
    with pytest.raises(MotionlapError) as e:
        read_amc(path)
    err = e.value
    assert err.path == str(path if which == "amc" else tmp_path / "7.asf"), err.format()
    assert err.line == line, err.format()
    for w in words:
        assert w in err.message, err.format()
    return err


AMC_ERRORS = {
    "unknown bone": (lambda t: replace_nth(t, "shin 40 5", "lfemur 40 5"), "lfemur 40 5",
                     ["unknown bone 'lfemur'"]),
    "too few values": (lambda t: replace_nth(t, "thigh 10 20 30", "thigh 10 20"), "thigh 10 20",
                       ["expected 3 values", "found 2"]),
    "too many values": (lambda t: replace_nth(t, "arm -30", "arm -30 1"), "arm -30",
                        ["expected 1 value", "found 2"]),
    "root values": (lambda t: replace_nth(t, "root 0 0 0 0 0 90", "root 0 0 0 0 90"),
                    "root 0 0 0 0 90", ["expected 6 values", "TX TY TZ RX RY RZ"]),
    "not a number": (lambda t: replace_nth(t, "shin 40 5", "shin 40 five"), "shin 40 five",
                     ["expected a number", "'five'"]),
    "two dots": (lambda t: replace_nth(t, "shin 40 5", "shin 40 5.0.1"), "shin 40 5.0.1",
                 ["expected a number", "'5.0.1'"]),
    "nan": (lambda t: replace_nth(t, "arm -30", "arm nan"), "arm nan", ["finite", "'nan'"]),
    "inf": (lambda t: replace_nth(t, "arm -30", "arm -inf"), "arm -inf", ["finite"]),
    "overflow": (lambda t: replace_nth(t, "shin 60 -5", "shin 60 1e400"), "shin 60 1e400",
                 ["finite numbers of magnitude at most", "'1e400'"]),
    "too large": (lambda t: replace_nth(t, "arm 0", "arm 2e6"), "arm 2e6", ["magnitude"]),
    "missing bone": (lambda t: t.replace("shin 40 5\n", ""), "2",
                     ["no line for bone shin"]),
    "twice in a frame": (lambda t: t.replace("arm 0\n", "arm 0\narm 1\n"), "arm 1",
                         ["'arm' appears twice"]),
    "frame skipped": (lambda t: t.replace("\n3\n", "\n4\n"), "4", ["expected frame 3"]),
    "frame number with values": (lambda t: t.replace("\n2\n", "\n2 7\n"), "2 7",
                                 ["frame number alone"]),
    "bone before frames": (lambda t: t.replace(":DEGREES\n1\n", ":DEGREES\narm 3\n1\n"),
                           "arm 3", ["before the first frame"]),
    "unknown keyword": (lambda t: t.replace(":DEGREES", ":DEGREEZ"), ":DEGREEZ",
                        ["unknown AMC keyword"]),
    "keyword among frames": (lambda t: t.replace("\n3\n", "\n:RADIANS\n3\n"), ":RADIANS",
                             ["among the frames"]),
    "bad rate": (lambda t: t.replace(":DEGREES", ":SAMPLES-PER-SECOND 0"),
                 ":SAMPLES-PER-SECOND", ["samples per second"]),
    "huge frame number": (lambda t: t.replace("\n3\n", "\n" + "9" * 5000 + "\n"), "9999",
                          ["at most 12 digits"]),
    "odd character": (lambda t: replace_nth(t, "shin 40 5", "shin 40\u00a05"), "shin 40",
                      ["U+00A0"]),
}


@pytest.mark.parametrize("case", sorted(AMC_ERRORS))
def test_amc_errors_name_their_line(tmp_path, case):
    mutate, where, words = AMC_ERRORS[case]
    amc = mutate(AMC)
    assert amc != AMC
    lines = amc.split("\n")
    line = next(i + 1 for i, text in enumerate(lines) if text == where or text.startswith(where)
                and (where != "2" or text == "2"))
    expect(tmp_path, line, words, amc=amc)


def test_empty_motion(tmp_path):
    amc = "# nothing\n:FULLY-SPECIFIED\n:DEGREES\n"
    expect(tmp_path, 3, ["no frames"], amc=amc)
    expect(tmp_path, 1, ["no frames"], amc="")


ASF_ERRORS = {
    "missing hierarchy": (lambda t: t[:t.index(":hierarchy")], None, ["missing section "
                                                                      ":hierarchy"]),
    "missing root": (lambda t: t.replace(":root\n   order TX TY TZ RX RY RZ\n   axis XYZ\n"
                                         "   position 0 0 0\n   orientation 0 0 0\n", ""),
                     None, ["missing section :root"]),
    "misspelt root": (lambda t: t.replace(":root\n", ":roots\n"), ":roots",
                      ["unknown section ':roots'"]),
    "unknown parent": (lambda t: t.replace("hip thigh", "pelvis thigh"), "pelvis thigh",
                       ["'pelvis'", "does not define"]),
    "unknown child": (lambda t: t.replace("thigh shin", "thigh shin foot"), "thigh shin foot",
                      ["'foot'"]),
    "cycle": (lambda t: t.replace("root arm hip", "root arm").replace(
        "thigh shin\n", "thigh shin\n    shin hip\n"), "shin hip",
        ["cycle", "hip -> thigh -> shin -> hip"]),
    "root as a child": (lambda t: t.replace("thigh shin", "thigh shin root"), "thigh shin root",
                        ["'root' is listed as a child"]),
    "two parents": (lambda t: t.replace("thigh shin", "thigh shin arm"), "thigh shin arm",
                    ["'arm' has two parents"]),
    "loose bone": (lambda t: t.replace("root arm hip", "root hip"), "name arm",
                   ["'arm' is not attached"]),
    "no hierarchy end": (lambda t: t.replace("    thigh shin\n  end\n", "    thigh shin\n"),
                         None, ["has no 'end'"]),
    "no bone end": (lambda t: t.replace("    limits (-10.0 170.0)\n           (-10.0 10.0)\n"
                                        "  end\n", ""), ":hierarchy",
                    ["bone block opened on line 43 has no 'end'"]),
    "length not a number": (lambda t: replace_nth(t, "length 4", "length four"),
                            "length four", ["expected a number (length)"]),
    "negative length": (lambda t: replace_nth(t, "length 4", "length -4"), "length -4",
                        ["at least 0"]),
    "short direction": (lambda t: replace_nth(t, "direction 0 -1 0", "direction 0 -1"),
                        "direction 0 -1", ["expected 3 numbers"]),
    "nan direction": (lambda t: replace_nth(t, "direction 0 -1 0", "direction 0 nan 0"),
                      "direction 0 nan 0", ["finite"]),
    "translation dof": (lambda t: t.replace("dof rx ry rz", "dof tx ry rz"), "dof tx",
                        ["'tx' is not supported"]),
    "dof twice": (lambda t: t.replace("dof rx ry rz", "dof rx rx rz"), "dof rx rx",
                  ["listed twice"]),
    "unknown section": (lambda t: t.replace(":documentation", ":notes"), ":notes",
                        ["unknown section"]),
    "no name": (lambda t: t.replace("     name hip\n", ""), ("  end", 2), ["no 'name'"]),
    "duplicate bone": (lambda t: t.replace("name shin", "name thigh"), ("name thigh", 2),
                       ["defined twice"]),
    "no order": (lambda t: t.replace("   order TX TY TZ RX RY RZ\n", ""), ":root",
                 ["no 'order'"]),
    "bad order": (lambda t: t.replace("order TX TY TZ RX RY RZ", "order TX TY TX"), "order",
                  ["at most once"]),
    "bad axis": (lambda t: t.replace("axis 0 0 20 XYZ", "axis 0 0 20 XXY"), "axis 0 0 20",
                 ["axis order"]),
    "unknown entry": (lambda t: t.replace("     id 3\n", "     colour 3\n"), "colour",
                      ["unknown bone entry 'colour'"]),
    "stray range": (lambda t: t.replace("     id 3\n", "     (1 2)\n"), "(1 2)",
                    ["belongs after 'limits'"]),
    "unknown unit": (lambda t: t.replace("mass 1.0", "time 1.0"), "time 1.0", ["unknown unit"]),
    "bad angle unit": (lambda t: t.replace("angle deg", "angle grad"), "angle grad",
                       ["'angle deg' or 'angle rad'"]),
    "numeric name": (lambda t: t.replace("name hip", "name 12").replace(
        "root arm hip", "root arm 12").replace("hip thigh", "12 thigh"), "name 12",
        ["not a number"]),
    "bone named root": (lambda t: t.replace("name hip", "name root"), "name root",
                        ["'root' only as the root"]),
    "name of an End Site": (lambda t: t.replace("name hip", "name arm_End").replace(
        "root arm hip", "root arm arm_End").replace("hip thigh", "arm_End thigh"),
        "name arm_End", ["'arm_End' is taken twice"]),
    "section twice": (lambda t: t + ":units\n", (":units", 2), ["appears twice"]),
    "text outside sections": (lambda t: "hello\n" + t, "hello", ["expected a section"]),
}


@pytest.mark.parametrize("case", sorted(ASF_ERRORS))
def test_asf_errors_name_their_line(tmp_path, case):
    mutate, where, words = ASF_ERRORS[case]
    asf = mutate(ASF)
    assert asf != ASF
    if where is None:
        line = len(asf.rstrip("\n").split("\n"))
    else:
        line = line_of(asf, *where) if isinstance(where, tuple) else line_of(asf, where)
    expect(tmp_path, line, words, asf=asf, which="asf")


def test_missing_asf_names_the_file_it_looked_for(tmp_path):
    amc = tmp_path / "86_02.amc"
    amc.write_text(AMC)
    with pytest.raises(MotionlapError) as e:
        read_amc(amc)
    assert e.value.path == str(amc) and e.value.line is None
    assert str(tmp_path / "86.asf") in e.value.message
    assert "(asf=, --asf FILE)" in e.value.message
    # given explicitly but absent: the reader says so about that file
    with pytest.raises(MotionlapError) as e:
        read_amc(amc, asf=tmp_path / "nope.asf")
    assert e.value.path == str(tmp_path / "nope.asf") and "no such file" in e.value.message


def test_subject_without_underscore_and_explicit_asf(tmp_path):
    (tmp_path / "walk.asf").write_text(ASF)
    (tmp_path / "walk.amc").write_text(AMC)
    assert asf_for(tmp_path / "walk.amc") == tmp_path / "walk.asf"
    a = read_amc(tmp_path / "walk.amc")
    b = read_amc(tmp_path / "walk.amc", asf=tmp_path / "walk.asf")
    assert np.array_equal(a.positions(), b.positions())


def test_binary_and_non_utf8_are_refused(tmp_path):
    expect(tmp_path, 5, ["binary"], amc=AMC.replace("root 1 2 3", "root\0 1 2 3"))
    path = write(tmp_path)
    path.write_bytes(AMC.encode() + b"\xff\n")
    with pytest.raises(MotionlapError, match="not UTF-8"):
        read_amc(path)


INTERESTING = ["", "0", "-1", "1e300", "1e400", "nan", "inf", "\u00b3", "9" * 40, ":", "#",
               "root", "arm", "hip", "thigh", "shin", "begin", "end", "dof", "rx", "XYZ",
               ":hierarchy", ":bonedata", "(", ")", "\t", "\n", "\ufeff", "-", ".", "1 2 3"]


def mutate(text, rng):
    words = text.split(" ")
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(words))
        op = rng.random()
        if op < 0.4:
            words[i] = rng.choice(INTERESTING)
        elif op < 0.7:
            del words[i]
        else:
            words.insert(i, rng.choice(INTERESTING))
        if len(words) < 2:
            break
    return " ".join(words)


def mutate_lines(text, rng):
    lines = text.split("\n")
    for _ in range(rng.randint(1, 3)):
        i = rng.randrange(len(lines))
        op = rng.random()
        if op < 0.25:
            del lines[i]
        elif op < 0.5:
            lines.insert(i, rng.choice(lines))
        elif op < 0.7:
            k = rng.randrange(len(lines))
            lines[i], lines[k] = lines[k], lines[i]
        elif op < 0.85:
            lines = lines[:i]     # truncated
        else:
            c = rng.randrange(len(lines[i]) + 1)
            lines[i] = lines[i][:c] + rng.choice(INTERESTING) + lines[i][c:]
        if not lines:
            break
    return "\n".join(lines)


def test_mutated_files_give_a_motion_or_one_error(tmp_path):
    """A small seeded fuzzer: no exception but MotionlapError, whatever the damage."""
    rng = random.Random(7)
    for case in range(400):
        change = mutate if case % 4 < 2 else mutate_lines
        asf, amc = (change(ASF, rng), AMC) if case % 2 else (ASF, change(AMC, rng))
        path = write(tmp_path, asf, amc)
        try:
            m = read_amc(path)
        except MotionlapError as e:
            assert e.path is not None
            continue
        assert np.isfinite(m.positions()).all()
