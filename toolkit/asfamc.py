"""CMU ASF/AMC reading: an Acclaim skeleton (``.asf``) and a motion for it (``.amc``).

The CMU database's native format. The ``.asf`` holds one subject's skeleton
(sections ``:units``, ``:root``, ``:bonedata``, ``:hierarchy``); each ``.amc``
holds one trial: a header (``:FULLY-SPECIFIED``, ``:DEGREES``...), then per
frame its number alone on a line and one line per bone with its ``dof``
values, in the ``.asf``'s ``dof`` order (the root's in its ``order``).

How the skeleton becomes a :class:`~motionlap.toolkit.skeleton.Motion`
----------------------------------------------------------------------
* **Joints are bone endpoints.** Joint 0 is ``root``. Every ASF bone gives one
  joint named after the bone (``lfemur``, ``ltibia``...) placed at the bone's
  *start* (its parent's end), and every leaf bone one End Site at its end
  (:func:`~motionlap.toolkit.skeleton.end_site_name`: ``ltoes_End``). So ``lfemur`` is
  the hip, ``ltibia`` the knee, ``ltoes_End`` the tip of the toes: the same
  places as the CMU BVH conversions' ``LeftUpLeg``, ``LeftLeg``... The rest
  offset of a joint is its parent bone's ``direction * length`` (world frame),
  zero for the root's children (bones start at the root); the root's offset
  is ``:root position`` (kept for writing; the AMC's translation replaces it).
  Joints are in depth-first order, children in ``:hierarchy`` order.
* **Channels.** The root gets :data:`~motionlap.toolkit.skeleton.ROOT_CHANNELS`, every
  other joint that is not an End Site :data:`~motionlap.toolkit.skeleton.JOINT_CHANNELS`,
  bones without ``dof`` included (at zero rotation): a local rotation ``C M
  C^-1`` is not, in general, expressible in the bone's own ``dof`` axes, and
  an edit may turn a bone the file held still.
* **Rotations** (CMU's viewer). A bone's ``axis ax ay az XYZ`` is its local
  frame ``C = Rz(az) Ry(ay) Rx(ax)``; its motion ``M`` is the dof rotations
  applied in the listed order (``dof rx ry rz``: ``M = Rz Ry Rx``); its rotation
  relative to its parent bone is ``C M C^-1``, and its end is its start plus
  the world rotation applied to ``direction * length``. That local rotation is
  the rotation of the bone's joint. The root is the same with ``C`` from
  ``:root orientation`` (in ``:root axis`` order) and ``M`` from the ``R*``
  entries of ``:root order``; its translation is the ``T*`` entries (a
  missing one is ``:root position``'s). An axis order other than ``XYZ`` is
  read the same way: value ``k`` turns about letter ``k``, applied first to
  last.
* **Units.** Lengths stay in the file's units (``:units length 0.45`` is
  ignored: CMU's files are then in the units of the CMU BVH conversions,
  x 0.056444 = metres; ``motionlap --scale`` converts). Angles are the ASF's
  ``:units angle`` (``deg`` or ``rad``) unless the AMC says ``:DEGREES`` or
  ``:RADIANS``. ``limits`` are read and ignored (as CMU's viewer, the motion
  is not clamped).
* **Frame time.** ``1 / :SAMPLES-PER-SECOND`` when the AMC has that header
  line, else 1/120 s: CMU captured every trial at 120 Hz and the format
  itself does not say.
* ``source_channels`` holds the BVH channel values of that layout (ZYX Euler
  angles, unwrapped over time), so a written BVH keeps continuous curves.

Hostile input is refused where it is read, with the file and line (limits in
:mod:`motionlap.toolkit.inputs`): regular UTF-8 files of at most ``MAX_CLIP_BYTES``,
ASCII numbers of magnitude at most ``MAX_ABS_VALUE``, at most ``MAX_JOINTS``
joints and ``MAX_CHILDREN`` children per joint, an acyclic hierarchy where
every bone hangs from ``root``, every bone with ``dof`` exactly once per
frame, consecutive frame numbers. The frame lines are split in one pass and
their numbers converted and turned into rotations vectorised over frames.
"""
from __future__ import annotations

import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import MotionlapError
from .inputs import (MAX_ABS_VALUE, MAX_AMC_LINES, MAX_CHILDREN, MAX_CLIP_BYTES,
                     MAX_CLIP_SAMPLES, MAX_FRAME_TIME, MAX_JOINTS, MIN_FRAME_TIME, decode_text,
                     read_bytes)
from .rotations import axis_rotation, matrix_to_euler
from .skeleton import JOINT_CHANNELS, ROOT_CHANNELS, Motion, Skeleton, end_site_name

#: CMU captured every trial at 120 Hz; an AMC says otherwise only with ``:SAMPLES-PER-SECOND``.
DEFAULT_FRAME_TIME = 1.0 / 120.0

# an ASCII decimal number (Python's float() would also take '1_0', '\u0663' or 'inf')
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
# a character that is neither in an ASCII decimal number nor an ASCII blank: one scan of
# the values finds it ('nan', 'inf', '1_0', other digits, other spaces)
_NOT_NUMERIC = re.compile(r"[^0-9eE+\-. \t\n\x0b\x0c]")
_NON_FINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity",
               "-infinity"}
_ASF_SECTIONS = (":version", ":name", ":units", ":documentation", ":root", ":bonedata",
                 ":hierarchy", ":skin")
_ROOT_ORDER = ("TX", "TY", "TZ", "RX", "RY", "RZ")
_DOFS = ("rx", "ry", "rz")


@dataclass
class _Bone:
    """One ``begin ... end`` block of ``:bonedata`` (angles as written, unit not applied)."""

    name: str
    line: int
    direction: np.ndarray
    length: float
    axis: np.ndarray
    axis_order: str
    dofs: tuple[str, ...] = ()


@dataclass
class AsfSkeleton:
    """An ``.asf`` as read: the bones and what turns them into a :class:`Skeleton`.

    Attributes
    ----------
    path : str
    skeleton : Skeleton
        Joints at the bone starts plus End Sites (module docstring).
    bones : list of str
        Bone names in joint order (the root excluded).
    bone_joint : dict of str to int
        Joint index of each bone (its start), ``"root"`` included.
    dofs : dict of str to tuple of str
        Each bone's ``dof`` entries (``"rx"``...), the root's ``order`` entries
        (``"TX"``... ``"RZ"``) under ``"root"``.
    frames : dict of str to (3, 3) float
        Each bone's local frame ``C`` (the root's from ``orientation``).
    degrees : bool
        The ``:units angle`` (True: ``deg``).
    root_position : (3,) float
        ``:root position``: the root's rest offset.
    """

    path: str
    skeleton: Skeleton
    bones: list[str]
    bone_joint: dict[str, int]
    dofs: dict[str, tuple[str, ...]]
    frames: dict[str, np.ndarray]
    degrees: bool
    root_position: np.ndarray = field(default_factory=lambda: np.zeros(3))


class _Lines:
    """The lines of a file with their numbers, for messages that name them."""

    def __init__(self, path: str, text: str):
        self.path = path
        self.lines = text.split("\n")
        # the last line's number, for "the file ended early" (a final newline ends a line)
        self.last = max(1, len(self.lines) - (self.lines[-1] == ""))

    def error(self, message: str, line: int) -> MotionlapError:
        return MotionlapError(message, self.path, line)

    def number(self, word: str, what: str, line: int) -> float:
        if word.lower() in _NON_FINITE:
            raise self.error(f"expected a finite number ({what}), found {word!r}", line)
        if not _NUMBER.fullmatch(word):
            raise self.error(f"expected a number ({what}), found {word!r}", line)
        value = float(word)
        if not abs(value) <= MAX_ABS_VALUE:
            raise self.error(f"expected a number of magnitude at most {MAX_ABS_VALUE:g} "
                             f"({what}), found {word!r}", line)
        return value

    def numbers(self, words: list[str], count: int, what: str, line: int) -> np.ndarray:
        if len(words) != count:
            raise self.error(f"expected {count} number{'s' * (count != 1)} after {what}, "
                             f"found {len(words)}", line)
        return np.array([self.number(w, what, line) for w in words])


def _read_text(path: str, what: str) -> str:
    """The file's text, refused unless a regular UTF-8 file; line ends made ``\\n``."""
    text = decode_text(read_bytes(path, MAX_CLIP_BYTES), path, what)
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _axis_order(word: str, lines: _Lines, line: int, what: str) -> str:
    order = word.upper()
    if len(order) != 3 or set(order) != set("XYZ"):
        raise lines.error(f"expected an axis order of X, Y and Z ({what}), found {word!r}",
                          line)
    return order


def _frame_matrix(angles: np.ndarray, order: str, degrees: bool) -> np.ndarray:
    """``C`` of an ``axis`` line: value ``k`` about ``order[k]``, applied first to last."""
    deg = angles if degrees else np.degrees(angles)
    # applied first means rightmost: XYZ gives Rz(az) @ Ry(ay) @ Rx(ax)
    C = np.eye(3)
    for a, value in zip(order, deg):
        C = axis_rotation(a, value) @ C
    return C


def _check_name(name: str, lines: _Lines, line: int) -> None:
    # the AMC tells frame numbers from bone lines by their first word; BVH output
    # splits words at braces: a name must survive both
    if (name.isdigit() or name[0] in "#:" or "{" in name or "}" in name
            or not name.isprintable()):
        raise lines.error(f"bone name {name!r}: expected a name that is not a number and has no "
                          "braces, no leading '#' or ':'", line)
    if name.lower() == "root":
        raise lines.error("a bone named 'root': expected 'root' only as the root "
                          "(in :root and :hierarchy)", line)


class _AsfParser:
    """The sections of an ``.asf``, line by line (the file is a few kB)."""

    def __init__(self, lines: _Lines):
        self.lines = lines
        self.degrees = True
        self.root_order: tuple[str, ...] | None = None
        self.root_axis = "XYZ"
        self.root_position = np.zeros(3)
        self.root_orientation = np.zeros(3)
        self.bones: list[_Bone] = []
        self.bone_index: dict[str, int] = {}
        self.hierarchy: list[tuple[str, list[str], int]] = []
        self.seen: dict[str, int] = {}
        self.section: str | None = None
        self.bone: dict | None = None      # the open ``begin ... end`` block
        self.in_limits = False             # continuation lines ``(a b)`` may follow
        self.hierarchy_state = "begin"     # 'begin', then 'lines', then 'done'

    def parse(self) -> None:
        for n, raw in enumerate(self.lines.lines, start=1):
            words = raw.split()
            if not words or words[0].startswith("#"):
                continue
            if words[0].startswith(":"):
                self.open_section(words, n)
            elif self.section == ":units":
                self.units(words, n)
            elif self.section == ":documentation":
                pass  # free text, up to the next section
            elif self.section == ":root":
                self.root(words, n)
            elif self.section == ":bonedata":
                self.bonedata(words, n)
            elif self.section == ":hierarchy":
                self.hierarchy_line(words, n)
            else:
                where = "before the first section" if self.section is None else \
                    f"after {self.section}"
                raise self.lines.error(f"expected a section keyword (one of "
                                       f"{', '.join(_ASF_SECTIONS)}), found {words[0]!r} "
                                       f"{where}", n)
        last = self.lines.last
        self.close_section(last)
        for name in (":root", ":bonedata", ":hierarchy"):
            if name not in self.seen:
                raise self.lines.error(f"missing section {name}: expected an ASF skeleton "
                                       "with :root, :bonedata and :hierarchy", last)
        if self.root_order is None:
            raise self.lines.error("the :root section has no 'order' line: expected e.g. "
                                   "'order TX TY TZ RX RY RZ'", self.seen[":root"])

    def open_section(self, words: list[str], n: int) -> None:
        key = words[0].lower()
        if key not in _ASF_SECTIONS:
            raise self.lines.error(f"unknown section {words[0]!r}: expected one of "
                                   f"{', '.join(_ASF_SECTIONS)}", n)
        if key in self.seen:
            raise self.lines.error(f"section {key} appears twice (first on line "
                                   f"{self.seen[key]}): expected it once", n)
        self.close_section(n)
        self.seen[key] = n
        # :version, :name and :skin hold their value on their own line
        self.section = None if key in (":version", ":name", ":skin") else key
        if len(words) > 1 and self.section is not None and key != ":documentation":
            raise self.lines.error(f"expected {key} alone on its line, found "
                                   f"{' '.join(words[1:])[:40]!r} after it", n)

    def close_section(self, n: int) -> None:
        if self.section == ":bonedata" and self.bone is not None:
            raise self.lines.error(f"bone block opened on line {self.bone['line']} has no "
                                   "'end': expected 'end' before the next section", n)
        if self.section == ":hierarchy" and self.hierarchy_state != "done":
            raise self.lines.error("the :hierarchy has no 'end': expected 'begin', lines "
                                   "'parent child...', then 'end'", n)

    def units(self, words: list[str], n: int) -> None:
        key = words[0].lower()
        if len(words) != 2:
            raise self.lines.error(f"expected '{key} VALUE' in :units, found {len(words) - 1} "
                                   "values", n)
        if key == "angle":
            unit = words[1].lower()
            if unit not in ("deg", "degree", "degrees", "rad", "radian", "radians"):
                raise self.lines.error(f"expected 'angle deg' or 'angle rad', found "
                                       f"{words[1]!r}", n)
            self.degrees = unit.startswith("deg")
        elif key in ("mass", "length"):
            # read for its form only: lengths stay in the file's units (module docstring)
            self.lines.number(words[1], f":units {key}", n)
        else:
            raise self.lines.error(f"unknown unit {words[0]!r}: expected 'mass', 'length' or "
                                   "'angle'", n)

    def root(self, words: list[str], n: int) -> None:
        key = words[0].lower()
        if key == "order":
            order = tuple(w.upper() for w in words[1:])
            bad = [w for w in order if w not in _ROOT_ORDER]
            if bad or len(set(order)) != len(order):
                raise self.lines.error(f"expected 'order' with each of {' '.join(_ROOT_ORDER)} "
                                       f"at most once, found {' '.join(words[1:])!r}", n)
            self.root_order = order
        elif key == "axis":
            if len(words) != 2:
                raise self.lines.error("expected 'axis' and one axis order, e.g. 'axis XYZ'",
                                       n)
            self.root_axis = _axis_order(words[1], self.lines, n, ":root axis")
        elif key == "position":
            self.root_position = self.lines.numbers(words[1:], 3, ":root position", n)
        elif key == "orientation":
            self.root_orientation = self.lines.numbers(words[1:], 3, ":root orientation", n)
        else:
            raise self.lines.error(f"unknown :root entry {words[0]!r}: expected 'order', "
                                   "'axis', 'position' or 'orientation'", n)

    def bonedata(self, words: list[str], n: int) -> None:
        key = words[0].lower()
        if self.bone is None:
            if key != "begin" or len(words) != 1:
                raise self.lines.error(f"expected 'begin' opening a bone, found "
                                       f"{' '.join(words)[:40]!r}", n)
            if len(self.bones) >= MAX_JOINTS:
                raise self.lines.error(f"more than {MAX_JOINTS} bones: expected at most "
                                       f"{MAX_JOINTS} joints", n)
            self.bone = {"line": n, "at": {}}  # "at": the line of each entry
            self.in_limits = False
            return
        bone = self.bone
        if words[0].startswith("("):
            if not self.in_limits:
                raise self.lines.error(f"expected a bone entry, found {words[0]!r} (a "
                                       "'(min max)' range belongs after 'limits')", n)
            return
        self.in_limits = False
        if key == "end":
            self.end_bone(n)
            return
        if key in bone["at"]:
            raise self.lines.error(f"'{key}' appears twice in the bone opened on line "
                                   f"{bone['line']}: expected it once", n)
        if key == "id":
            pass  # a label; bones are named
        elif key == "name":
            if len(words) != 2:
                raise self.lines.error("expected 'name' and one word", n)
            _check_name(words[1], self.lines, n)
            bone["name"] = words[1]
        elif key == "direction":
            bone["direction"] = self.lines.numbers(words[1:], 3, "direction", n)
        elif key == "length":
            length = float(self.lines.numbers(words[1:], 1, "length", n)[0])
            if length < 0:
                raise self.lines.error(f"expected a length of at least 0, found {words[1]}", n)
            bone["length"] = length
        elif key == "axis":
            if len(words) != 5:
                raise self.lines.error("expected 'axis' with three angles and an axis order, "
                                       "e.g. 'axis 0 0 20 XYZ'", n)
            bone["axis"] = self.lines.numbers(words[1:4], 3, "axis", n)
            bone["axis_order"] = _axis_order(words[4], self.lines, n, "bone axis")
        elif key == "dof":
            dofs = tuple(w.lower() for w in words[1:])
            bad = [w for w in dofs if w not in _DOFS]
            if bad:
                raise self.lines.error(f"dof {bad[0]!r} is not supported: expected rx, ry, rz "
                                       "(translating or stretching bones are not read)", n)
            if len(set(dofs)) != len(dofs):
                raise self.lines.error("a dof is listed twice: expected each of rx, ry, rz at "
                                       "most once", n)
            bone["dofs"] = dofs
        elif key == "limits":
            # ranges are not applied (module docstring): only their place is checked
            self.in_limits = True
        elif key in ("bodymass", "cofmass"):
            pass  # Acclaim's mass properties: nothing here uses them
        else:
            raise self.lines.error(f"unknown bone entry {words[0]!r}: expected one of id, name, "
                                   "direction, length, axis, dof, limits, end", n)
        bone["at"][key] = n

    def end_bone(self, n: int) -> None:
        bone = self.bone
        for key in ("name", "direction", "length", "axis"):
            if key not in bone:
                raise self.lines.error(f"the bone opened on line {bone['line']} has no "
                                       f"'{key}': expected name, direction, length and axis",
                                       n)
        name = bone["name"]
        if name in self.bone_index:
            first = self.bones[self.bone_index[name]].line
            raise self.lines.error(f"bone {name!r} is defined twice (first on line {first}): "
                                   "expected unique bone names", bone["at"]["name"])
        self.bone_index[name] = len(self.bones)
        self.bones.append(_Bone(name, bone["at"]["name"], bone["direction"], bone["length"],
                                bone["axis"], bone["axis_order"], bone.get("dofs", ())))
        self.bone = None

    def hierarchy_line(self, words: list[str], n: int) -> None:
        key = words[0].lower()
        if self.hierarchy_state == "begin":
            if key != "begin" or len(words) != 1:
                raise self.lines.error(f"expected 'begin' opening the :hierarchy, found "
                                       f"{' '.join(words)[:40]!r}", n)
            self.hierarchy_state = "lines"
        elif self.hierarchy_state == "lines":
            if key == "end" and len(words) == 1:
                self.hierarchy_state = "done"
            elif len(words) < 2:
                raise self.lines.error(f"expected 'parent child...' (or 'end'), found only "
                                       f"{words[0]!r}", n)
            else:
                self.hierarchy.append((words[0], words[1:], n))
        else:
            raise self.lines.error(f"expected a section keyword after the :hierarchy's 'end', "
                                   f"found {words[0]!r}", n)


def _tree(p: _AsfParser, lines: _Lines) -> dict[str, list[str]]:
    """Children per bone (``"root"`` included), checked: known names, one parent, no cycle."""
    children: dict[str, list[str]] = {"root": []}
    parent_of: dict[str, tuple[str, int]] = {}
    for parent, kids, n in p.hierarchy:
        if parent != "root" and parent not in p.bone_index:
            raise lines.error(f"the :hierarchy names bone {parent!r}, which :bonedata does not "
                              "define: expected 'root' or a bone name", n)
        for kid in kids:
            if kid == "root":
                raise lines.error("'root' is listed as a child: expected it only as a parent "
                                  "(a cycle through the root)", n)
            if kid not in p.bone_index:
                raise lines.error(f"the :hierarchy names bone {kid!r}, which :bonedata does "
                                  "not define: expected a bone name", n)
            if kid in parent_of:
                raise lines.error(f"bone {kid!r} has two parents ({parent_of[kid][0]!r} on line "
                                  f"{parent_of[kid][1]}, {parent!r} here): expected one", n)
            parent_of[kid] = (parent, n)
            kids_of = children.setdefault(parent, [])
            kids_of.append(kid)
            if len(kids_of) > MAX_CHILDREN:
                raise lines.error(f"{parent!r} has more than {MAX_CHILDREN} children: expected "
                                  f"at most {MAX_CHILDREN} (the editor's cost grows as their "
                                  "square)", n)
    # every bone must hang from the root: walk up from each; a walk that comes
    # back to where it passed is a cycle, one that ends elsewhere is a loose bone
    reaches_root = {"root"}
    for bone in p.bones:
        path, seen = [], set()
        name = bone.name
        while name not in reaches_root:
            if name in seen:
                loop = path[path.index(name):] + [name]
                raise lines.error(f"cycle in the :hierarchy: {' -> '.join(reversed(loop))}: "
                                  "expected a tree under 'root'", parent_of[name][1])
            if name not in parent_of:
                raise lines.error(f"bone {name!r} is not attached to 'root' in the :hierarchy "
                                  f"(its chain ends at {name!r}, which has no parent): expected "
                                  "every bone under 'root'", p.bones[p.bone_index[name]].line)
            seen.add(name)
            path.append(name)
            name = parent_of[name][0]
        reaches_root.update(path)
    return children


def read_asf(path: str | os.PathLike) -> AsfSkeleton:
    """Read an ``.asf`` skeleton.

    Parameters
    ----------
    path : str or PathLike

    Returns
    -------
    AsfSkeleton
        Its ``skeleton`` has the joints of the module docstring: the root,
        one joint per bone at the bone's start, an End Site per leaf bone.

    Raises
    ------
    MotionlapError
        Naming the file and line for anything malformed: unknown sections or
        entries, wrong value counts, non-numbers, missing sections, a
        hierarchy naming an unknown bone, two parents, a cycle.
    """
    path = os.fspath(path)
    lines = _Lines(path, _read_text(path, "an ASF skeleton file"))
    p = _AsfParser(lines)
    p.parse()
    children = _tree(p, lines)

    names, parents, offsets, channels, end = ["root"], [-1], [p.root_position], \
        [ROOT_CHANNELS], [False]
    bone_joint = {"root": 0}
    bones_in_order: list[str] = []
    # depth first with an explicit stack (any depth); a child's offset is its
    # parent bone's vector, the root's children start at the root
    stack = [(kid, "root") for kid in reversed(children["root"])]
    while stack:
        name, parent = stack.pop()
        b = p.bones[p.bone_index[name]]
        j = len(names)
        bone_joint[name] = j
        bones_in_order.append(name)
        names.append(name)
        parents.append(bone_joint[parent])
        parent_bone = p.bones[p.bone_index[parent]] if parent != "root" else None
        offsets.append(np.zeros(3) if parent_bone is None
                       else parent_bone.direction * parent_bone.length)
        channels.append(JOINT_CHANNELS)
        end.append(False)
        kids = children.get(name, [])
        if not kids:
            names.append(end_site_name(names, parents, end, j, 0))
            parents.append(j)
            offsets.append(b.direction * b.length)
            channels.append(())
            end.append(True)
        stack.extend((kid, name) for kid in reversed(kids))
    if len(names) > MAX_JOINTS:
        raise lines.error(f"{len(names)} joints (bones and End Sites): expected at most "
                          f"{MAX_JOINTS}", p.seen[":bonedata"])
    taken = {}
    for j, name in enumerate(names):
        if name in taken:
            # only an End Site name can clash (bone names are unique): 'x' and 'x_End'
            raise lines.error(f"joint name {name!r} is taken twice (a bone is named like "
                              "another's End Site): expected distinct names",
                              p.bones[p.bone_index[name]].line)
        taken[name] = j
    skeleton = Skeleton(names, np.array(parents), np.array(offsets, dtype=np.float64),
                        channels, np.array(end))
    frames = {b.name: _frame_matrix(b.axis, b.axis_order, p.degrees) for b in p.bones}
    frames["root"] = _frame_matrix(p.root_orientation, p.root_axis, p.degrees)
    dofs = {b.name: b.dofs for b in p.bones}
    dofs["root"] = p.root_order
    return AsfSkeleton(path, skeleton, bones_in_order, bone_joint, dofs, frames, p.degrees,
                       p.root_position)


def asf_for(amc_path: str | os.PathLike) -> Path:
    """The subject's skeleton beside a clip: ``.../11_01.amc`` -> ``.../11.asf``.

    The part of the stem before its last ``_`` (the whole stem when it has
    none), with ``.asf`` (or ``.ASF`` when only that exists).
    """
    amc_path = Path(amc_path)
    stem = amc_path.stem
    subject = stem.rpartition("_")[0] or stem
    guess = amc_path.with_name(subject + ".asf")
    upper = amc_path.with_name(subject + ".ASF")
    return upper if not guess.exists() and upper.exists() else guess


@dataclass
class _AmcFrames:
    """The frame lines of an ``.amc``, split but not converted.

    Attributes
    ----------
    frame_lines : list of int
        Line number of each frame's number.
    rests : list of str
        The text after the bone name on every bone line, in file order.
    line_bone : list of int
        Bone of every bone line (0: root, then the ASF's bones in joint order).
    line_number : list of int
        Line number of every bone line.
    degrees : bool or None
        ``:DEGREES`` (True) or ``:RADIANS`` (False) in the header; None: the ASF's unit.
    frame_time : float
        Seconds per frame (``:SAMPLES-PER-SECOND``, else :data:`DEFAULT_FRAME_TIME`).
    """

    frame_lines: list[int]
    rests: list[str]
    line_bone: list[int]
    line_number: list[int]
    degrees: bool | None
    frame_time: float


def _amc_header(lines: _Lines) -> tuple[int, bool | None, float]:
    """The keywords before the first frame: (index of the first frame line, degrees, frame time)."""
    degrees = None
    frame_time = DEFAULT_FRAME_TIME
    for i, raw in enumerate(lines.lines):
        n = i + 1
        words = raw.split()
        if not words or words[0].startswith("#"):
            continue
        key = words[0].upper()
        if not key.startswith(":"):
            return i, degrees, frame_time
        if key in (":DEGREES", ":RADIANS", ":FULLY-SPECIFIED"):
            if len(words) != 1:
                raise lines.error(f"expected {key} alone on its line", n)
            if key != ":FULLY-SPECIFIED":
                if degrees is not None and degrees != (key == ":DEGREES"):
                    raise lines.error(f"{key} after {':DEGREES' if degrees else ':RADIANS'}: "
                                      "expected one angle unit for the whole file", n)
                degrees = key == ":DEGREES"
        elif key == ":SAMPLES-PER-SECOND":
            rate = lines.numbers(words[1:], 1, ":SAMPLES-PER-SECOND", n)[0]
            if not (rate > 0 and MIN_FRAME_TIME <= 1.0 / rate <= MAX_FRAME_TIME):
                raise lines.error(f"expected a rate of {1 / MAX_FRAME_TIME:g} to "
                                  f"{1 / MIN_FRAME_TIME:g} samples per second, found "
                                  f"{words[1]!r}", n)
            frame_time = 1.0 / rate
        elif key in (":ASF-PATH", ":FRAME-RANGE"):
            pass  # the skeleton comes from asf= or beside the clip; every frame is read
        else:
            raise lines.error(f"unknown AMC keyword {words[0]!r}: expected :FULLY-SPECIFIED, "
                              ":DEGREES, :RADIANS or :SAMPLES-PER-SECOND", n)
    return len(lines.lines), degrees, frame_time


def _amc_frames(lines: _Lines, asf: AsfSkeleton) -> _AmcFrames:
    """Split the frames in one pass: bone and text per line; every check is done after, at once.

    The loop does the least per line (one split at the first blank, a lookup,
    three appends): the counts, the numbers and the frame structure are
    checked vectorised (:func:`_frame_table`).
    """
    first, degrees, frame_time = _amc_header(lines)
    index = {name: k for k, name in enumerate(["root"] + asf.bones)}
    body = lines.lines[first:]
    # comprehensions, not a loop with branches: this is the only work per line
    parts = [line.split(None, 1) for line in body]
    kinds = np.array([index.get(p[0], -1) if p else -2 for p in parts], dtype=np.int64)
    is_bone = kinds >= 0
    rests = [p[1] if len(p) > 1 else "" for p, k in zip(parts, is_bone.tolist()) if k]
    line_bone = kinds[is_bone].tolist()
    line_number = (np.flatnonzero(is_bone) + first + 1).tolist()
    frame_lines: list[int] = []
    frame_id = -1
    # the other lines (a frame's number, comments, mistakes): few, one by one
    for i in np.flatnonzero(kinds == -1).tolist():
        n = first + 1 + i
        head = parts[i][0]
        if head.isascii() and head.isdigit():
            if len(parts[i]) > 1 and parts[i][1].strip():
                raise lines.error(f"expected a frame number alone on its line, found "
                                  f"{parts[i][1].strip()[:40]!r} after {head}", n)
            if len(head) > 12:  # also keeps int() far from its limit on digits
                raise lines.error(f"expected a frame number of at most 12 digits, found "
                                  f"{len(head)}", n)
            number = int(head)
            if frame_lines and number != frame_id + 1:
                raise lines.error(f"expected frame {frame_id + 1} after frame {frame_id}, "
                                  f"found {number}", n)
            frame_id = number
            frame_lines.append(n)
        elif head.startswith("#"):
            continue
        elif head.startswith(":"):
            raise lines.error(f"keyword {head!r} among the frames: expected the header keywords "
                              "before the first frame", n)
        else:
            raise lines.error(f"unknown bone {head!r}: expected a bone of {asf.path} "
                              f"(root, {', '.join(asf.bones[:4])}...) or a frame number", n)
    if not frame_lines:
        raise lines.error("no frames: expected a frame number alone on a line, then a line per "
                          "bone", lines.last)
    if line_number and line_number[0] < frame_lines[0]:
        raise lines.error(f"bone line before the first frame number (line {frame_lines[0]}): "
                          "expected a frame number alone on a line first", line_number[0])
    return _AmcFrames(frame_lines, rests, line_bone, line_number, degrees, frame_time)


def _token_counts(raw: bytes, n_lines: int) -> np.ndarray:
    """Whitespace-separated words on each ``\n``-separated line of ASCII text, vectorised."""
    b = np.frombuffer(raw, dtype=np.uint8)
    if not len(b):
        return np.zeros(n_lines, dtype=np.int64)
    space = b <= 32  # the ASCII blanks (space, tab, LF, VT, FF) and controls
    starts = np.flatnonzero(~space[1:] & space[:-1]) + 1
    if not space[0]:
        starts = np.concatenate([[0], starts])
    # the line of each word: how many newlines come before it (searched, not a cumulative
    # sum over every byte: that is 8 bytes a byte of the file)
    line_of_word = np.searchsorted(np.flatnonzero(b == 10), starts)
    return np.bincount(line_of_word, minlength=n_lines)


def _frame_table(lines: _Lines, asf: AsfSkeleton, fr: _AmcFrames) -> np.ndarray:
    """The values as a (F, C) table: a column block per bone (root first), in dof order.

    Checked here, each error naming its line: the number of values on each
    bone line, each value an ASCII number of magnitude at most
    ``MAX_ABS_VALUE``, every bone with dof exactly once per frame.
    """
    bone_names = ["root"] + asf.bones
    counts = np.array([len(asf.dofs[b]) for b in bone_names], dtype=np.int64)
    lb = np.asarray(fr.line_bone, dtype=np.int64)
    numbers = np.asarray(fr.line_number, dtype=np.int64)
    expected = counts[lb]
    joined = "\n".join(fr.rests)
    bad_char = _NOT_NUMERIC.search(joined)
    if bad_char is not None:
        # Slow path, only to say where: the first word that is not an ASCII number.
        for rest, n in zip(fr.rests, numbers):
            for word in rest.split():
                lines.number(word, "a dof value", int(n))
            if _NOT_NUMERIC.search(rest):
                ch = _NOT_NUMERIC.search(rest).group()
                raise lines.error(f"unexpected character U+{ord(ch):04X} between the values: "
                                  "expected numbers separated by spaces", int(n))
    found = _token_counts(joined.encode("ascii"), len(fr.rests))
    wrong = np.flatnonzero(found != expected)
    if wrong.size:
        i = int(wrong[0])
        want, got = int(expected[i]), int(found[i])
        name = bone_names[lb[i]]
        what = "order" if lb[i] == 0 else "dof"
        spec = " ".join(asf.dofs[name]) or "none"
        raise lines.error(f"expected {want} value{'s' * (want != 1)} for {name!r} (its {what}: "
                          f"{spec}), found {got}", int(numbers[i]))
    # which frame each bone line belongs to; every bone with dof once per frame
    F, B = len(fr.frame_lines), len(bone_names)
    frame_of = np.searchsorted(np.asarray(fr.frame_lines), numbers) - 1
    cell = frame_of * B + lb
    per_cell = np.bincount(cell, minlength=F * B).reshape(F, B)
    if (per_cell > 1).any():
        order = np.argsort(cell, kind="stable")
        again = order[1:][cell[order[1:]] == cell[order[:-1]]]
        i = int(again.min())
        first = int(numbers[order[np.searchsorted(cell[order], cell[i])]])
        raise lines.error(f"bone {bone_names[lb[i]]!r} appears twice in a frame (first on line "
                          f"{first}): expected it once per frame", int(numbers[i]))
    missing = (per_cell == 0) & (counts > 0)
    if missing.any():
        f = int(np.flatnonzero(missing.any(axis=1))[0])
        names = [bone_names[k] for k in np.flatnonzero(missing[f])]
        raise lines.error(f"this frame has no line for bone{'s' * (len(names) > 1)} "
                          f"{', '.join(names[:8])}: expected one line per bone with dof in "
                          "every frame", fr.frame_lines[f])

    total = int(expected.sum())
    flat = np.zeros(0)
    if bad_char is None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                flat = np.fromstring(joined, dtype=np.float64, sep=" ")
            except ValueError:
                flat = np.zeros(0)
    line_of_value = np.repeat(numbers, expected)
    if flat.size != total:
        # Slow path: a word made of number characters that is no number ('1-2', '.')
        for rest, n in zip(fr.rests, numbers):
            for word in rest.split():
                lines.number(word, "a dof value", int(n))
        raise lines.error("could not read the values as numbers", int(numbers[0]))
    sane = np.abs(flat) <= MAX_ABS_VALUE  # False for NaN too
    if not sane.all():
        i = int(np.flatnonzero(~sane)[0])
        n = int(line_of_value[i])
        word = fr.rests[int(np.searchsorted(numbers, n))].split()[
            i - int(np.searchsorted(line_of_value, n))]
        raise lines.error(f"expected finite numbers of magnitude at most {MAX_ABS_VALUE:g}, "
                          f"found {word!r}", n)
    # scatter the values of every bone line into its frame's row, at its bone's columns
    col_start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    C = int(counts.sum())
    first_value = np.cumsum(expected) - expected
    dest = (np.repeat(frame_of * C + col_start[lb], expected)
            + np.arange(total) - np.repeat(first_value, expected))
    table = np.zeros(F * C)
    table[dest] = flat
    return table.reshape(F, C)


def _dof_rotation(axes: tuple[str, ...], degrees: np.ndarray) -> np.ndarray:
    """``M`` of (F, n) dof angles: the rotations applied in the listed order, (F, 3, 3)."""
    F = degrees.shape[0]
    M = np.broadcast_to(np.eye(3), (F, 3, 3))
    for k, a in enumerate(axes):
        # applied later means multiplied on the left: dof rx ry rz gives Rz @ Ry @ Rx
        M = axis_rotation(a[-1].upper(), degrees[:, k]) @ M
    return np.ascontiguousarray(M)


def _source_channels(sk: Skeleton, rotations: np.ndarray, translations: np.ndarray) -> np.ndarray:
    """BVH channel values (F, C) of the layout: ZYX angles unwrapped over time, root position."""
    movable = np.flatnonzero(~sk.end_site)
    angles = matrix_to_euler(rotations[:, movable], "ZYX")
    # the principal branch jumps by 360 where an angle passes +-180: unwrap over time
    # so a written curve stays continuous (the rotations are the same)
    angles = np.unwrap(angles, period=360.0, axis=0)
    parts = []
    for k, j in enumerate(movable):
        if sk.channels[j] == ROOT_CHANNELS:
            parts.append(translations[:, j])
        parts.append(angles[:, k])
    return np.concatenate(parts, axis=1) if parts else np.zeros((rotations.shape[0], 0))


def read_amc(path: str | os.PathLike, asf: str | os.PathLike | None = None) -> Motion:
    """Read a CMU ``.amc`` motion with its ``.asf`` skeleton.

    Parameters
    ----------
    path : str or PathLike
        The motion (``11_01.amc``).
    asf : str or PathLike, optional
        The skeleton. When None, the subject's file beside the clip
        (:func:`asf_for`: ``11_01.amc`` -> ``11.asf``).

    Returns
    -------
    Motion
        Joints at the bone endpoints, named after the ASF bones, local
        rotations ``C M C^-1``, lengths in the file's units, ``frame_time``
        1/120 s unless ``:SAMPLES-PER-SECOND`` says otherwise (module
        docstring); ``source_channels`` are the equivalent BVH channels.

    Raises
    ------
    MotionlapError
        Naming the file and line for anything malformed in either file
        (unknown bones, wrong value counts, non-numbers, non-finite values,
        missing sections or frames, a bad hierarchy), or naming the ``.asf``
        looked for when it is missing.
    """
    path = os.fspath(path)
    if asf is None:
        guess = asf_for(path)
        if not guess.is_file():
            raise MotionlapError(f"no skeleton file {guess} beside the clip (the subject's .asf "
                                 "is looked for there): give the .asf (asf=, --asf FILE)", path)
        asf = guess
    skel = read_asf(asf)
    text = _read_text(path, "an AMC motion file")
    # one line per bone per frame: the line count bounds the frames x joints before any split
    if text.count("\n") > min(MAX_AMC_LINES, MAX_CLIP_SAMPLES):
        raise MotionlapError(f"{text.count(chr(10)):,} lines: expected at most "
                             f"{min(MAX_AMC_LINES, MAX_CLIP_SAMPLES):,} (one per bone per "
                             "frame)", path)
    lines = _Lines(path, text)
    fr = _amc_frames(lines, skel)
    table = _frame_table(lines, skel, fr)
    F = table.shape[0]
    bone_names = ["root"] + skel.bones
    counts = np.array([len(skel.dofs[b]) for b in bone_names], dtype=np.int64)
    col_start = np.concatenate([[0], np.cumsum(counts)[:-1]])

    degrees = skel.degrees if fr.degrees is None else fr.degrees
    sk = skel.skeleton
    J = sk.num_joints
    rotations = np.zeros((F, J, 3, 3))
    rotations[:, :, [0, 1, 2], [0, 1, 2]] = 1.0
    translations = np.empty((F, J, 3))
    translations[:] = sk.offsets
    for b, name in enumerate(bone_names):
        dofs = skel.dofs[name]
        cols = col_start[b] + np.arange(len(dofs))
        if name == "root":
            # T* entries replace :root position, axis by axis
            for k, d in enumerate(dofs):
                if d.startswith("T"):
                    translations[:, 0, "XYZ".index(d[1])] = table[:, cols[k]]
            dofs_r = tuple(d for d in dofs if d.startswith("R"))
            cols = np.array([c for c, d in zip(cols, dofs) if d.startswith("R")], dtype=np.int64)
            dofs = dofs_r
        if not dofs:
            continue  # no motion: the identity, C I C^-1
        angles = table[:, cols]
        M = _dof_rotation(dofs, angles if degrees else np.degrees(angles))
        Cb = skel.frames[name]
        rotations[:, skel.bone_joint[name]] = Cb @ M @ Cb.T
    return Motion(sk, rotations, translations, fr.frame_time,
                  _source_channels(sk, rotations, translations))


def amc_companions(path: str | os.PathLike) -> list[str]:
    """The ``.asf`` an ``.amc`` is read with by default (:func:`asf_for`), when it exists: an
    input too for the output rule."""
    guess = asf_for(os.fspath(path))
    return [os.fspath(guess)] if guess.is_file() else []
