"""EDITS.json: what to change in a clip, parsed strictly, and applied.

The format (README, "EDITS.json"; the viewer saves the same, so a session replays in
batch)::

    {
      "frames": [0, 253],                   # edited chunk, inclusive (default: all)
      "weights": {"laplacian": 1.0, "position": 10.0, "distance": 20.0},
      "temporal": {"alpha": 100.0, "beta": 0.0, "uniform": false},
      "rotation": "slerp",                  # none | slerp | fit
      "iterations": 30,                     # max bone-length iterations
      "tolerance": 1e-5,                    # stop when the RDE is below
      "constraints": [
        {"joint": "RightFoot", "frame": 120, "offset": [0.0, 2.5, 2.5]},
        {"joint": "RightFoot", "frame": 140, "position": [1.0, 0.3, 20.0]},
        {"joint": "LeftFoot", "frames": [100, 140], "fixed": true},
        {"frames": [0, 0], "fixed": true},
        {"frame": 200, "rotate": {"axis": [0, 1, 0], "degrees": 90, "pivot": "Hips"}}
      ],
      "distances": [{"a": ["LeftHand", 50], "b": ["RightHand", 50], "length": 3.0}]
    }

A constraint without ``joint`` applies to every joint of its frames; each
may carry a ``weight`` (default: ``weights.position``). Frames are 0-based
clip indices. Unknown keys, joints, frames out of range and bad numbers are
errors naming the file and line.

Every number has a stated range (:data:`LIMITS`; lengths, positions and
degrees: magnitude at most :data:`~motionlap.toolkit.inputs.MAX_ABS_VALUE`), so no
setting can overflow the solver.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from .contacts import Contacts, detect_contacts, floor_height
from .graph import CARRY_ABOVE, Carried, carry_plan, still_joints
from .environment import Box, Ground, Point, Sphere, distance_to
from .errors import MotionlapError
from .inputs import MAX_ABS_VALUE
from .jsonio import read_json_document
from .keeping import (CORRECTION_CAP, Anchor, DistanceRows, KeptSolve, OutsideRows, PlantedRun,
                      TargetCorrection, WorldRows, contact_rows, move_runs, solve_kept)
from .rotations import axis_angle_to_matrix
from .skeleton import Motion, Skeleton, up_vector
from .solver import ROTATION_MODES, MotionLaplacianEditor, SolverSettings

# the defaults of every setting are SolverSettings' own
_DEFAULTS = SolverSettings().edits_json()
DEFAULT_WEIGHTS = _DEFAULTS["weights"]
DEFAULT_TEMPORAL = _DEFAULTS["temporal"]
TOP_KEYS = {"frames", "weights", "temporal", "rotation", "iterations", "tolerance",
            "constraints", "distances", "contacts", "ground", "objects", "avoid", "path"}
#: ``keep``: planted runs held where they were unless the edit moves them; ``carry``: every
#: run held to itself, where the edit carries it (a loop, a stitch, a new path); ``off``.
CONTACT_MODES = ("keep", "carry", "off")
#: The keys of a constraint beside its kind's (:data:`CONSTRAINT_KINDS`).
CONSTRAINT_COMMON_KEYS = {"joint", "frame", "frames", "weight"}
BOUNDARY_WEIGHT_FACTOR = 10.0
#: The user's moving targets (offset, position, rotate) are held this much firmer than
#: their weight asks.
MOVING_TARGET_FACTOR = 30.0
#: The links that hold a free stance to itself are this much firmer than a held contact:
#: nothing corrects them, and under a turn the leg pulls the foot round (at the contact
#: weight a stance slid 0.6 cm more than the original over a 90-degree turn; at twice it,
#: at most 0.15 cm).
LINK_WEIGHT_FACTOR = 2.0
#: An edit whose bones end this far off their lengths (mean, relative) could not keep what
#: it was asked to keep: an error rather than a stretched skeleton.
MAX_KEPT_RDE = 1e-2
#: The range of every number of EDITS.json: (low, high, low included). Weights are
#: relative (the solver squares them: 1e6 squared is far from overflowing), the
#: temporal alpha multiplies and beta sits in an exponent; a tolerance is an RDE.
LIMITS = {
    "weight": (0.0, 1e6, False),
    "alpha": (0.0, 1e6, True),
    "beta": (0.0, 1e3, True),
    "tolerance": (0.0, 1.0, True),
    "length": (0.0, MAX_ABS_VALUE, True),
    "coordinate": (-MAX_ABS_VALUE, MAX_ABS_VALUE, True),
    "degrees": (-MAX_ABS_VALUE, MAX_ABS_VALUE, True),
    "radius": (0.0, MAX_ABS_VALUE, True),
}


@dataclass
class Constraint:
    """One parsed constraint (clip frame indices, joint indices or None for all).

    A kind of constraint is a subclass (:class:`Fixed`, :class:`Offset`,
    :class:`Position`, :class:`Rotate`) registered in :data:`CONSTRAINT_KINDS`
    under the EDITS.json key that names it: what it reads, writes, asks of
    each vertex and of a whole frame lives in that one class.
    """

    frames: tuple[int, int]
    joint: int | None = None
    vector: np.ndarray | None = None          # offset or position
    rotation: np.ndarray | None = None        # (3, 3) for rotate
    pivot: str | list | None = None
    weight: float | None = None
    line: int | None = None

    #: The EDITS.json key of the kind (``"offset"``...).
    kind: ClassVar[str] = ""
    #: Whether it asks a joint to move (the measures' "moved joints").
    moves: ClassVar[bool] = False

    def read(self, r: "_Reader", where: str, c: dict) -> None:
        """Read the kind's own value, ``c[self.kind]``, into this constraint."""
        raise NotImplementedError

    def value_json(self):
        """The kind's own value as EDITS.json writes it."""
        raise NotImplementedError

    def targets(self, original: np.ndarray, pivot) -> tuple[np.ndarray, np.ndarray | None]:
        """``(targets (n, 3), key rotation (3, 3) or None)`` of vertices at ``original``
        (n, 3) in one frame; ``pivot()`` gives the frame's pivot point when asked."""
        raise NotImplementedError

    def edge(self, P: np.ndarray, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
        """``(R, t)``: the rigid motion asked of a whole frame at positions ``P`` (J, 3)."""
        raise NotImplementedError

    def displacement(self, P: np.ndarray) -> np.ndarray:
        """(3,) float asked of the joint at its first frame (``P`` (F, J, 3): the clip)."""
        raise NotImplementedError

    def to_json(self, skeleton: Skeleton) -> dict:
        d: dict = {}
        if self.joint is not None:
            d["joint"] = skeleton.names[self.joint]
        if self.frames[0] == self.frames[1] and self.kind != "fixed":
            d["frame"] = int(self.frames[0])
        else:
            d["frames"] = [int(self.frames[0]), int(self.frames[1])]
        d[self.kind] = self.value_json()
        if self.weight is not None:
            d["weight"] = float(self.weight)
        return d


#: Constraint kinds by their EDITS.json key: a new kind is one subclass, registered here.
CONSTRAINT_KINDS: dict[str, type[Constraint]] = {}


def constraint_kind(cls: type[Constraint]) -> type[Constraint]:
    """Register a :class:`Constraint` subclass under its ``kind`` (a class decorator)."""
    CONSTRAINT_KINDS[cls.kind] = cls
    return cls


@constraint_kind
@dataclass
class Fixed(Constraint):
    """``"fixed": true``: the joint (or the whole frame) stays where it was."""

    kind: ClassVar[str] = "fixed"

    def read(self, r, where, c):
        if c["fixed"] is not True:
            r.fail(c, where + ".fixed", f"expected true, found {_show(c['fixed'])}")

    def value_json(self):
        return True

    def targets(self, original, pivot):
        return original, None

    def edge(self, P, skeleton):
        return np.eye(3), np.zeros(3)

    def displacement(self, P):
        return np.zeros(3)


@constraint_kind
@dataclass
class Offset(Constraint):
    """``"offset": [dx, dy, dz]``: moved by this much from where it was."""

    kind: ClassVar[str] = "offset"
    moves: ClassVar[bool] = True

    def read(self, r, where, c):
        self.vector = r.vec3(c, f"{where}.offset", c["offset"])

    def value_json(self):
        return [float(x) for x in self.vector]

    def targets(self, original, pivot):
        return original + self.vector, None

    def edge(self, P, skeleton):
        return np.eye(3), np.asarray(self.vector, dtype=np.float64)

    def displacement(self, P):
        return np.asarray(self.vector, dtype=np.float64)


@constraint_kind
@dataclass
class Position(Offset):
    """``"position": [x, y, z]``: moved there (a whole frame: the rigid motion that best
    carries it there)."""

    kind: ClassVar[str] = "position"

    def read(self, r, where, c):
        self.vector = r.vec3(c, f"{where}.position", c["position"])

    def targets(self, original, pivot):
        return np.broadcast_to(self.vector, original.shape), None

    def edge(self, P, skeleton):
        from .rotations import kabsch

        target = np.broadcast_to(self.vector, P.shape)
        R = kabsch(P, target)
        return R, target.mean(0) - R @ P.mean(0)

    def displacement(self, P):
        return self.vector - P[self.frames[0], self.joint]


@constraint_kind
@dataclass
class Rotate(Constraint):
    """``"rotate": {"axis", "degrees", "pivot"}``: the whole skeleton turned about a pivot
    (a joint's name or a point); its rotation is a key of the rotation control."""

    kind: ClassVar[str] = "rotate"
    moves: ClassVar[bool] = False
    _rotate_json: dict = field(default_factory=dict, repr=False)

    def read(self, r, where, c):
        _read_rotate(r, where, c, self)

    def value_json(self):
        return dict(self._rotate_json)

    def targets(self, original, pivot):
        p = pivot()
        return (original - p) @ self.rotation.T + p, self.rotation

    def pivot_point(self, P: np.ndarray, skeleton: Skeleton) -> np.ndarray:
        """(3,) float: the pivot in a frame at positions ``P`` (J, 3)."""
        if isinstance(self.pivot, str):
            return P[skeleton.index(self.pivot)]
        return np.asarray(self.pivot, dtype=np.float64)

    def edge(self, P, skeleton):
        pivot = self.pivot_point(P, skeleton)
        return self.rotation, pivot - self.rotation @ pivot

    def displacement(self, P):
        raise ValueError("a rotation turns the whole skeleton: it has no joint")


@dataclass
class Avoid:
    """Keep joints of some frames outside an object (EDITS.json ``avoid``)."""

    object: str
    frames: tuple[int, int]
    joints: list[int] | None = None     # None: every joint
    margin: float = 0.0

    def to_json(self, skeleton: Skeleton) -> dict:
        d = {"object": self.object, "frames": [int(self.frames[0]), int(self.frames[1])],
             "margin": self.margin}
        if self.joints is not None:
            d["joints"] = [skeleton.names[j] for j in self.joints]
        return d


@dataclass
class EditSpec:
    """A parsed EDITS.json."""

    frames: tuple[int, int]
    settings: SolverSettings
    constraints: list[Constraint]
    # (joint a, frame a, joint b, frame b, length or None)
    distances: list[tuple[int, int, int, int, float | None]]
    source: str | None = None       # the file it was read from, for errors found later
    contacts: str = "keep"          # "keep" | "off"
    # "auto" (the clip's floor), a height, or None (no ground)
    ground: float | str | None = "auto"
    objects: dict[str, Point | Box | Sphere] = field(default_factory=dict)
    # (joint, frame, object name, length or None, end "a" or "b" the joint was written at)
    object_distances: list[tuple[int, int, str, float | None, str]] = field(default_factory=list)
    avoid: list[Avoid] = field(default_factory=list)
    # the root's new ground track, (n, 3) clip units (``"path": {"points": ...}``): the clip
    # is walked along it (:func:`motionlap.toolkit.ground_path.follow_path`) before the rest
    path: np.ndarray | None = None

    def to_json(self, skeleton: Skeleton) -> dict:
        distances = [{"a": [skeleton.names[ja], fa], "b": [skeleton.names[jb], fb],
                      **({} if L is None else {"length": L})}
                     for ja, fa, jb, fb, L in self.distances]
        for j, f, name, L, end in self.object_distances:
            ends = {"a": [skeleton.names[j], f], "b": {"object": name}}
            if end == "b":
                ends = {"a": {"object": name}, "b": [skeleton.names[j], f]}
            distances.append({**ends, **({} if L is None else {"length": L})})
        return {
            "frames": [int(self.frames[0]), int(self.frames[1])],
            **self.settings.edits_json(),
            "contacts": self.contacts,
            "ground": True if self.ground == "auto" else
            False if self.ground is None else {"height": float(self.ground)},
            "objects": [o.to_json() for o in self.objects.values()],
            "constraints": [c.to_json(skeleton) for c in self.constraints],
            "distances": distances,
            "avoid": [a.to_json(skeleton) for a in self.avoid],
            **({} if self.path is None else {"path": {"points": self.path.tolist()}}),
        }


_NUMBER_TYPES = (int, float)  # exactly (bool is not a number here)


def _show(value) -> str:
    """A value for a message: JSON, at most 60 characters."""
    if isinstance(value, float) and not math.isfinite(value):
        return "a number beyond 1e308" if value == value else "NaN"
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


class _Reader:
    def __init__(self, path: str, skeleton: Skeleton, num_frames: int):
        self.path, self.skeleton, self.F = path, skeleton, num_frames

    def fail(self, obj, where: str, message: str, within=None):
        """Raise for ``obj`` (its line; ``within``'s, the enclosing object, for a non-object)."""
        line = getattr(obj, "line", None)
        if line is None:
            line = getattr(within, "line", None)
        raise MotionlapError(f"{where}: {message}", self.path, line)

    def number(self, obj, where, value, kind="coordinate"):
        """A number in the range :data:`LIMITS` states for ``kind``."""
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 1e300:
            value = float("inf")  # an integer of hundreds of digits: beyond every range
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            self.fail(obj, where, f"expected a finite number, found {_show(value)}")
        lo, hi, lo_included = LIMITS[kind]
        if not ((lo <= value if lo_included else lo < value) and value <= hi):
            low = f"a number >= {lo:g}" if lo_included else \
                "a positive number" if lo == 0 else f"a number > {lo:g}"
            self.fail(obj, where, f"expected {low} and <= {hi:g}, found {_show(value)}")
        return float(value)

    def vec3(self, obj, where, value):
        if isinstance(value, list) and len(value) == 3:  # the common case, checked at once
            x, y, z = value
            m = MAX_ABS_VALUE
            if type(x) in _NUMBER_TYPES and type(y) in _NUMBER_TYPES \
                    and type(z) in _NUMBER_TYPES and -m <= x <= m and -m <= y <= m and -m <= z <= m:
                return np.array(value, dtype=np.float64)
        if not isinstance(value, list) or len(value) != 3:
            self.fail(obj, where, f"expected [x, y, z], found {_show(value)}")
        return np.array([self.number(obj, where, v) for v in value])

    def frame(self, obj, where, value):
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(obj, where, f"expected a frame index (integer), found {_show(value)}")
        if not 0 <= value < self.F:
            self.fail(obj, where,
                      f"frame {_show(value)} is out of range: the clip has frames "
                      f"0..{self.F - 1}")
        return int(value)

    def frame_range(self, obj, where, value):
        if not isinstance(value, list) or len(value) != 2:
            self.fail(obj, where, f"expected [first, last], found {_show(value)}")
        a, b = self.frame(obj, where, value[0]), self.frame(obj, where, value[1])
        if b < a:
            self.fail(obj, where, f"expected first <= last, found [{a}, {b}]")
        return a, b

    def joint(self, obj, where, value):
        if not isinstance(value, str):
            self.fail(obj, where, f"expected a joint name, found {_show(value)}")
        try:
            return self.skeleton.index(value)
        except KeyError:
            self.fail(obj, where, self.skeleton.unknown_joint(value))

    def object_name(self, obj, where, value, objects: dict, within=None) -> str:
        """The name of one of ``objects`` (EDITS.json ``objects``)."""
        if not isinstance(value, str) or value not in objects:
            known = ", ".join(sorted(objects)) or "none are defined"
            self.fail(obj, where, f"unknown object {_show(value)} (the objects: {known})",
                      within)
        return value

    def keys(self, obj, where, allowed, within=None):
        if not isinstance(obj, dict):
            self.fail(obj, where, f"expected an object, found {_show(obj)[:40]}", within)
        unknown = sorted(set(obj) - set(allowed))
        if unknown:
            self.fail(obj, where,
                      f"unknown key {unknown[0][:60]!r}: expected one of {sorted(allowed)}")


def read_edits_document(source: str | os.PathLike | dict) -> tuple[str, dict]:
    """The path (for errors) and the JSON document of an EDITS.json file, not yet checked.

    Objects in the document remember their line
    (:func:`motionlap.toolkit.jsonio.load_json_with_lines`);
    a dict is returned as it is, named ``<edits>``. :func:`parse_edits` checks it.
    """
    if isinstance(source, dict):
        return "<edits>", source
    path = os.fspath(source)
    return path, read_json_document(path)


def _read_settings(r: _Reader, doc: dict) -> SolverSettings:
    """``weights``, ``temporal``, ``rotation``, ``iterations`` and ``tolerance``."""
    weights = dict(DEFAULT_WEIGHTS)
    if "weights" in doc:
        w = doc["weights"]
        r.keys(w, "weights", DEFAULT_WEIGHTS, doc)
        for k, v in w.items():
            weights[k] = r.number(w, f"weights.{k}", v, "weight")
    temporal = dict(DEFAULT_TEMPORAL)
    if "temporal" in doc:
        t = doc["temporal"]
        r.keys(t, "temporal", DEFAULT_TEMPORAL, doc)
        for k, v in t.items():
            if k == "uniform":
                if not isinstance(v, bool):
                    r.fail(t, "temporal.uniform", f"expected true or false, found {json.dumps(v)}")
                temporal[k] = v
            else:
                temporal[k] = r.number(t, f"temporal.{k}", v, k)
    rotation = doc.get("rotation", _DEFAULTS["rotation"])
    if rotation not in ROTATION_MODES:
        r.fail(doc, "rotation",
               f"expected one of {list(ROTATION_MODES)}, found {_show(rotation)}")
    iterations = doc.get("iterations", _DEFAULTS["iterations"])
    if isinstance(iterations, bool) or not isinstance(iterations, int) \
            or not 0 <= iterations <= 10000:
        r.fail(doc, "iterations",
               f"expected an integer in 0..10000, found {_show(iterations)}")
    tolerance = r.number(doc, "tolerance", doc.get("tolerance", _DEFAULTS["tolerance"]),
                         "tolerance")
    return SolverSettings(laplacian_weight=weights["laplacian"],
                          position_weight=weights["position"],
                          distance_weight=weights["distance"],
                          contact_weight=weights["contact"], alpha=temporal["alpha"],
                          beta=temporal["beta"], uniform=temporal["uniform"],
                          rotation=rotation, iterations=iterations, tolerance=tolerance)


def _read_constraint(r: _Reader, i: int, c: dict, frames: tuple[int, int],
                     within=None) -> Constraint:
    """``constraints[i]``: its frames inside the edited chunk, exactly one kind.

    ``within``: the enclosing object, whose line names a constraint that is not an object.
    """
    where = f"constraints[{i}]"
    r.keys(c, where, CONSTRAINT_COMMON_KEYS | set(CONSTRAINT_KINDS), within)
    line = getattr(c, "line", None)
    if ("frame" in c) == ("frames" in c):
        r.fail(c, where, "expected exactly one of 'frame' or 'frames'")
    fr = (r.frame(c, where + ".frame", c["frame"]),) * 2 if "frame" in c else \
        r.frame_range(c, where + ".frames", c["frames"])
    if fr[0] < frames[0] or fr[1] > frames[1]:
        r.fail(c, where, f"frames {list(fr)} lie outside the edited chunk {list(frames)}")
    kinds = [k for k in CONSTRAINT_KINDS if k in c]
    if len(kinds) != 1:
        r.fail(c, where, "expected exactly one of "
               + ", ".join(f"'{k}'" for k in CONSTRAINT_KINDS))
    joint = r.joint(c, where + ".joint", c["joint"]) if "joint" in c else None
    weight = r.number(c, where + ".weight", c["weight"], "weight") if "weight" in c else None
    con = CONSTRAINT_KINDS[kinds[0]](fr, joint, weight=weight, line=line)
    con.read(r, where, c)
    return con


def _read_rotate(r: _Reader, where: str, c: dict, con: Constraint) -> None:
    """The ``rotate`` of ``constraints[i]`` (``where``) into ``con``: axis, degrees, pivot."""
    rot = c["rotate"]
    r.keys(rot, where + ".rotate", {"axis", "degrees", "pivot"}, c)
    if con.joint is not None:
        r.fail(c, where, "'rotate' turns the whole skeleton: remove 'joint'")
    axis = r.vec3(rot, where + ".rotate.axis", rot.get("axis", [0, 1, 0]))
    if not np.linalg.norm(axis) >= 1e-9:
        r.fail(rot, where + ".rotate.axis", "expected a non-zero axis (length >= 1e-9)")
    if "degrees" not in rot:
        r.fail(rot, where + ".rotate", "missing key 'degrees'")
    degrees = r.number(rot, where + ".rotate.degrees", rot["degrees"], "degrees")
    pivot = rot.get("pivot", r.skeleton.names[0])
    if isinstance(pivot, str):
        r.joint(rot, where + ".rotate.pivot", pivot)
    else:
        pivot = list(r.vec3(rot, where + ".rotate.pivot", pivot))
    con.rotation = axis_angle_to_matrix(axis, degrees)
    con.pivot = pivot
    con._rotate_json = {"axis": [float(a) for a in axis], "degrees": degrees, "pivot": pivot}


def _read_end(r: _Reader, d: dict, where: str, v, frames: tuple[int, int], objects: dict):
    """One end of a distance: ``(joint, frame)`` or ``("object", name)``."""
    if isinstance(v, dict):
        r.keys(v, where, {"object"}, d)
        return "object", r.object_name(v, where + ".object", v.get("object"), objects, d)
    if not isinstance(v, list) or len(v) != 2:
        r.fail(d, where, f"expected [joint, frame] or {{\"object\": name}}, found {_show(v)}")
    j = r.joint(d, where, v[0])
    f = r.frame(d, where, v[1])
    if not frames[0] <= f <= frames[1]:
        r.fail(d, where, f"frame {f} lies outside the edited chunk {list(frames)}")
    return j, f


def _read_distance(r: _Reader, i: int, d: dict, frames: tuple[int, int], objects: dict,
                   within=None):
    """``distances[i]``: ``(joint a, frame a, joint b, frame b, length or None)``, or, when
    one end names an object, ``(joint, frame, object, length or None, end of the joint)``."""
    where = f"distances[{i}]"
    r.keys(d, where, {"a", "b", "length"}, within)
    ends = []
    for key in ("a", "b"):
        if key not in d:
            r.fail(d, where, f"missing key {key!r}: expected [joint, frame] or "
                   "{\"object\": name}")
        ends.append(_read_end(r, d, f"{where}.{key}", d[key], frames, objects))
    length = r.number(d, where + ".length", d["length"], "length") if "length" in d else None
    (ja, fa), (jb, fb) = ends
    if ja == "object" and jb == "object":
        r.fail(d, where, "both ends name an object: expected a joint at one end at least")
    if ja == "object":
        return jb, fb, fa, length, "b"
    if jb == "object":
        return ja, fa, fb, length, "a"
    return ja, fa, jb, fb, length


def _read_object(r: _Reader, i: int, o: dict, names: set, within=None):
    """``objects[i]``: a Point, Box or Sphere with a unique name."""
    where = f"objects[{i}]"
    r.keys(o, where, {"name", "point", "box", "sphere"}, within)
    name = o.get("name")
    if not isinstance(name, str) or not name:
        r.fail(o, where + ".name", f"expected a non-empty name, found {_show(name)}")
    if name in names:
        r.fail(o, where + ".name", f"object {name[:60]!r} is defined twice")
    kinds = [k for k in ("point", "box", "sphere") if k in o]
    if len(kinds) != 1:
        r.fail(o, where, "expected exactly one of 'point', 'box', 'sphere'")
    kind = kinds[0]
    if kind == "point":
        return Point(name, r.vec3(o, where + ".point", o["point"]))
    body = o[kind]
    if kind == "box":
        r.keys(body, where + ".box", {"min", "max"}, o)
        for k in ("min", "max"):
            if k not in body:
                r.fail(body, where + ".box", f"missing key {k!r}: expected [x, y, z]", o)
        lo = r.vec3(body, where + ".box.min", body["min"])
        hi = r.vec3(body, where + ".box.max", body["max"])
        if not np.all(lo < hi):
            r.fail(body, where + ".box", f"the box is empty or inverted: expected min < max on "
                   f"every axis, found min {lo.tolist()} and max {hi.tolist()}", o)
        return Box(name, lo, hi)
    r.keys(body, where + ".sphere", {"center", "radius"}, o)
    for k in ("center", "radius"):
        if k not in body:
            r.fail(body, where + ".sphere", f"missing key {k!r}", o)
    return Sphere(name, r.vec3(body, where + ".sphere.center", body["center"]),
                  r.number(body, where + ".sphere.radius", body["radius"], "radius"))


def _read_ground(r: _Reader, doc: dict):
    """``ground``: true (the clip's floor, the default), false, or {"height": H}."""
    g = doc.get("ground", True)
    if g is True:
        return "auto"
    if g is False:
        return None
    r.keys(g, "ground", {"height"}, doc)
    if "height" not in g:
        r.fail(g, "ground", "missing key 'height' (or write true for the clip's floor, false "
               "for none)")
    return r.number(g, "ground.height", g["height"])


def _read_avoid(r: _Reader, i: int, a: dict, frames: tuple[int, int], objects: dict,
                within=None) -> Avoid:
    """``avoid[i]``: an object, frames (default the chunk), joints (default all), a margin."""
    where = f"avoid[{i}]"
    r.keys(a, where, {"object", "frames", "joints", "margin"}, within)
    name = r.object_name(a, where + ".object", a.get("object"), objects)
    fr = r.frame_range(a, where + ".frames", a["frames"]) if "frames" in a else frames
    if fr[0] < frames[0] or fr[1] > frames[1]:
        r.fail(a, where, f"frames {list(fr)} lie outside the edited chunk {list(frames)}")
    joints = None
    if "joints" in a:
        if not isinstance(a["joints"], list) or not a["joints"]:
            r.fail(a, where + ".joints", f"expected a list of joint names, found "
                   f"{_show(a['joints'])}")
        joints = sorted({r.joint(a, where + ".joints", n) for n in a["joints"]})
    margin = r.number(a, where + ".margin", a["margin"], "length") if "margin" in a else 0.0
    return Avoid(name, fr, joints, margin)


def _read_list(r: _Reader, doc: dict, key: str) -> list:
    value = doc.get(key, [])
    if not isinstance(value, list):
        r.fail(doc, key, "expected a list")
    return value


def parse_edits(source: str | os.PathLike | dict, skeleton: Skeleton, num_frames: int,
                path: str | None = None) -> EditSpec:
    """Read and check an EDITS.json against a clip.

    Parameters
    ----------
    source : path or dict
        A file, or an already parsed document (:func:`read_edits_document`).
    skeleton : Skeleton
    num_frames : int
        Frames of the clip (constraint frames must lie in the edited chunk).
    path : str, optional
        The file a parsed ``source`` came from, for the messages.

    Returns
    -------
    EditSpec

    Raises
    ------
    MotionlapError
        With the file and line of the offending entry.
    """
    name, doc = read_edits_document(source)
    r = _Reader(path or name, skeleton, num_frames)
    r.keys(doc, "EDITS", TOP_KEYS)
    if num_frames < 1:
        r.fail(doc, "EDITS", "the clip has no frames (Frames: 0): expected a clip with at "
               "least one frame to edit")
    if "constraints" not in doc:
        r.fail(doc, "EDITS", "missing key 'constraints' (a list, possibly empty)")
    frames = r.frame_range(doc, "frames", doc["frames"]) if "frames" in doc else (0, num_frames - 1)
    settings = _read_settings(r, doc)
    cons_doc = doc["constraints"]
    if not isinstance(cons_doc, list):
        r.fail(doc, "constraints", "expected a list of constraints")
    constraints = [_read_constraint(r, i, c, frames, doc) for i, c in enumerate(cons_doc)]
    objects: dict = {}
    for i, o in enumerate(_read_list(r, doc, "objects")):
        obj = _read_object(r, i, o, set(objects), doc)
        objects[obj.name] = obj
    pairs, to_objects = [], []
    for i, d in enumerate(_read_list(r, doc, "distances")):
        entry = _read_distance(r, i, d, frames, objects, doc)
        (to_objects if len(entry) == 5 and isinstance(entry[2], str) else pairs).append(entry)
    avoid = [_read_avoid(r, i, a, frames, objects, doc)
             for i, a in enumerate(_read_list(r, doc, "avoid"))]
    contacts = doc.get("contacts", "keep")
    if contacts not in CONTACT_MODES:
        r.fail(doc, "contacts", f"expected one of {list(CONTACT_MODES)}, found {_show(contacts)}")
    return EditSpec(frames, settings, constraints, pairs, r.path, contacts, _read_ground(r, doc),
                    objects, to_objects, avoid, _read_path(r, doc))


def _read_path(r: _Reader, doc: dict) -> np.ndarray | None:
    """``"path": {"points": [[x, y, z], ...]}`` (as a PATH.json), or None."""
    from .inputs import path_points

    if "path" not in doc:
        return None
    value = doc["path"]
    if not isinstance(value, dict) or set(value) != {"points"}:
        r.fail(value, "path", 'expected {"points": [[x, y, z], ...]}', doc)
    return path_points(value["points"], lambda message: r.fail(value, "path", message, doc))


def load_edits_document(path, skeleton, num_frames):
    """An EDITS.json as a dict, checked against the clip (errors name the file and line)."""
    name, doc = read_edits_document(path)
    parse_edits(doc, skeleton, num_frames, path=name)
    return doc


@dataclass
class EditOutcome:
    """Result of applying an EditSpec to a Motion."""

    positions: np.ndarray           # (F, J, 3) whole clip, edited
    original: np.ndarray            # (F, J, 3) whole clip, input
    editor: MotionLaplacianEditor
    chunk: tuple[int, int]          # edited frames, inclusive
    graph_frames: tuple[int, int]   # frames in the graph (chunk plus fixed neighbours)
    control_vertices: np.ndarray    # (m,) graph vertices of the user's constraints
    targets: np.ndarray             # (m, 3)
    requested: np.ndarray           # (m, 3) requested displacement from the original
    result: object                  # SolveResult
    contacts: Contacts | None = None        # detected on the whole original clip
    planted: list[PlantedRun] = field(default_factory=list)   # the contact runs kept
    kept: KeptSolve | None = None           # the alternation's iterations and what is left
    ground: float | None = None             # the ground height kept (None: no ground)
    contact_mode: str = "keep"              # the spec's "contacts"


#: Constraint rows an edit may make per graph vertex (after repeats are merged): past
#: it the edit is refused instead of building gigabytes of rows.
MAX_ROWS_PER_VERTEX = 16


def spec_joints(spec: EditSpec, skeleton: Skeleton) -> set[int]:
    """Every joint an edit names: constrained, pivots, distances, object distances, avoid."""
    out = {c.joint for c in spec.constraints if c.joint is not None}
    out.update(skeleton.index(c.pivot) for c in spec.constraints if isinstance(c.pivot, str))
    for ja, _, jb, _, _ in spec.distances:
        out.update((ja, jb))
    out.update(j for j, *_ in spec.object_distances)
    for x in spec.avoid:
        out.update(x.joints or ())
    return {int(j) for j in out}


def merged_constraints(spec: EditSpec) -> list[tuple[Constraint, float]]:
    """The constraints with their weights, a repeated one (same kind, frames, joint and
    values) once with the weights combined as the normal equations combine them,
    ``w = sqrt(w1^2 + w2^2 + ...)``; first occurrences keep their order."""
    merged: dict[tuple, list] = {}
    for c in spec.constraints:
        w = spec.settings.position_weight if c.weight is None else c.weight
        key = (c.kind, c.frames, c.joint,
               None if c.vector is None else np.asarray(c.vector, dtype=np.float64).tobytes(),
               None if c.rotation is None else c.rotation.tobytes(), repr(c.pivot))
        if key in merged:
            merged[key][1] = float(np.hypot(merged[key][1], w))
        else:
            merged[key] = [c, w]
    return [(c, w) for c, w in merged.values()]


def constraint_rows(spec: EditSpec, editor: MotionLaplacianEditor, skeleton: Skeleton,
                    graph_start: int):
    """Control vertices, targets, weights and key rotations of a spec on an editor."""
    verts, targets, weights = [], [], []
    keys: dict[int, np.ndarray] = {}
    V0 = editor.original
    constraints = merged_constraints(spec)
    rows = sum((c.frames[1] - c.frames[0] + 1) * (editor.Jg if c.joint is None else 1)
               for c, _ in constraints)
    if rows > MAX_ROWS_PER_VERTEX * editor.n:
        raise MotionlapError(f"constraints: they ask for {rows:,} position rows on a graph "
                             f"of {editor.n:,} vertices: expected at most "
                             f"{MAX_ROWS_PER_VERTEX} per vertex (pin each frame once)",
                             spec.source)
    for c, w in constraints:
        for f in range(c.frames[0], c.frames[1] + 1):
            k = f - graph_start
            if c.joint is None:
                vs = k * editor.Jg + np.arange(editor.Jg)
            else:
                vs = np.array([k * editor.Jg + editor.graph.joint_vertex[c.joint]])
            t, key = c.targets(V0[vs], lambda: _pivot_vertex(c, V0, k, editor, skeleton))
            if key is not None:
                keys[k] = key
            verts.append(vs)
            targets.append(np.asarray(t))
            weights.append(np.full(len(vs), w))
    if verts:
        return (np.concatenate(verts), np.concatenate(targets), np.concatenate(weights), keys)
    return np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0), keys


def _pivot_vertex(c: Constraint, V0: np.ndarray, k: int, editor, skeleton: Skeleton):
    """A rotation's pivot in graph frame ``k``: its joint's vertex there, or its point."""
    if isinstance(c.pivot, str):
        return V0[k * editor.Jg + editor.graph.joint_vertex[skeleton.index(c.pivot)]]
    return np.asarray(c.pivot, dtype=np.float64)


def edge_transform(spec: EditSpec, frame: int, positions: np.ndarray, skeleton: Skeleton):
    """The rigid motion ``(R, t)`` a whole-frame constraint asks of ``frame``, or None.

    ``fixed`` asks for none (identity), ``rotate`` for its rotation about its
    pivot, an all-joint ``offset`` for a translation; an all-joint ``position``
    for whatever rigid motion best carries the frame there.
    """
    found = None
    for c in spec.constraints:
        if c.joint is None and c.frames[0] <= frame <= c.frames[1]:
            found = c.edge(positions[frame], skeleton)
    return found


def chunk_layout(spec: EditSpec, positions: np.ndarray, skeleton: Skeleton):
    """How an edited chunk joins the rest of the clip.

    Parameters
    ----------
    spec : EditSpec
    positions : (F, J, 3) float
        The clip's original positions.
    skeleton : Skeleton

    Returns
    -------
    edges : (edge or None, edge or None)
        :func:`edge_transform` of the chunk's first and last frames: the
        rigid motion the frames beyond follow, or None when that edge is
        not pinned as a whole.
    graph_frames : (int, int)
        Frames in the graph: the chunk, plus the unedited neighbour beyond
        an edge that is not pinned (held in place so the chunk stays
        continuous with the rest).
    """
    F = len(positions)
    a, b = spec.frames
    edges = (edge_transform(spec, a, positions, skeleton),
             edge_transform(spec, b, positions, skeleton))
    g0 = a if edges[0] is not None else max(a - 1, 0)
    g1 = b if edges[1] is not None else min(b + 1, F - 1)
    return edges, (g0, g1)


class EditSession:
    """An edit that stays alive: change the constraints, solve again, fast.

    The graph (chunk plus held neighbours) and the factor are kept while
    the chunk, the settings, the distances and which edges are pinned stay
    the same; new targets are back-substitution, a few added or removed
    control vertices a low-rank update (see :class:`MotionLaplacianEditor`).
    :func:`apply_edits` is one session solved once. The viewer keeps one
    across drags.

    Chunk edges:

    * if the edge frame is pinned as a whole (``fixed``, ``rotate``, or a
      constraint without ``joint``), the frames beyond it follow the rigid
      motion asked of that frame (a turn at the end of a chunk turns the
      rest of the walk; a fixed edge leaves it exactly as it was);
    * otherwise the neighbouring unedited frame joins the graph, held with
      a weight ``10 x position``, so the chunk stays continuous with the
      unedited rest.

    What the edit keeps (:mod:`motionlap.toolkit.keeping`): with ``"contacts":
    "keep"`` every contact run of a foot joint in the chunk (detected once on
    the whole clip) is held; the ground and ``avoid`` are inequalities and
    object ``distances`` equalities, solved by an active set that is kept
    from one solve to the next (a drag starts from the last active rows).

    Parameters
    ----------
    motion : Motion
    spec : EditSpec
    positions : (F, J, 3) float, optional
        ``motion.positions()``, when already computed.
    editor_factory : callable, optional
        ``(skeleton, positions, settings, distances) -> editor`` with the
        :class:`MotionLaplacianEditor` interface (the evaluation's baselines
        plug in here); default :class:`MotionLaplacianEditor`.
    up : str
        The up axis of the clip (contacts, ground).
    contacts : Contacts, optional
        Detected on ``positions`` already (default: :func:`detect_contacts`).
    """

    def __init__(self, motion: Motion, spec: EditSpec, positions: np.ndarray | None = None,
                 editor_factory=None, up: str = "+Y", contacts: Contacts | None = None):
        self.motion = motion
        self.positions = motion.positions() if positions is None else positions
        self.up = up
        self.contacts = contacts if contacts is not None else detect_contacts(
            self.positions, motion.skeleton, motion.frame_time, up)
        # a rig with many joints: the ones the clip leaves still are carried, not solved
        self._still = still_joints(motion.rotations, motion.translations) \
            if editor_factory is None and motion.skeleton.num_joints > CARRY_ABOVE else None
        self.carried: Carried | None = None
        self.editor_factory = editor_factory or (
            lambda sk, P, settings, distances: MotionLaplacianEditor(
                sk, P, settings, distances=distances, carried=self.carried))
        self.floor = floor_height(self.positions, up)
        self.editor: MotionLaplacianEditor | None = None
        self._layout = None
        self._world: list[WorldRows] = []
        self._world_key = None
        self._contacts_key = None
        self._solved = False
        self.correction: TargetCorrection | None = None
        self.update(spec)

    def update(self, spec: EditSpec) -> None:
        """Take a new spec; rebuilds the graph only when it must."""
        edges, (g0, g1) = chunk_layout(spec, self.positions, self.motion.skeleton)
        P, sk = self.positions, self.motion.skeleton
        distances = [(fa - g0, ja, fb - g0, jb,
                      float(np.linalg.norm(P[fa, ja] - P[fb, jb])) if L is None else L)
                     for ja, fa, jb, fb, L in spec.distances]
        if self._still is not None:
            self.carried = carry_plan(self.motion, P, spec_joints(spec, sk) |
                                      set(self.contacts.joints.tolist()), self._still)
        layout = (spec.frames, (g0, g1), spec.settings, distances,
                  None if self.carried is None else self.carried.carrier.tobytes())
        if self.editor is None or layout != self._layout:
            self.editor = self.editor_factory(sk, P[g0:g1 + 1], spec.settings,
                                              distances or None)
            self._layout = layout
            self._world_key = self._contacts_key = None
            self._solved = False
        self.spec, self.edges, self.graph_frames = spec, edges, (g0, g1)
        editor = self.editor
        verts, targets, weights, keys = constraint_rows(spec, editor, sk, g0)
        self.user_vertices, self.user_targets = verts, targets
        weights3 = np.repeat(weights[:, None], 3, axis=1)
        self.requested = targets - editor.original[verts] if len(verts) else np.zeros((0, 3))
        a, b = spec.frames
        Jg = editor.Jg
        boundary_w = BOUNDARY_WEIGHT_FACTOR * spec.settings.position_weight
        parts = [(verts, targets, weights3)]
        for f in [f for f in (g0, g1) if not a <= f <= b]:
            vs = (f - g0) * Jg + np.arange(Jg)
            parts.append((vs, editor.original[vs], np.full((Jg, 3), boundary_w)))
            keys.setdefault(f - g0, np.eye(3))
        self.planted = []
        n_held = 0
        if spec.contacts != "off":
            held, links = self._contact_rows(spec, g0)
            parts.append(held)
            n_held = len(held[0])
        else:
            links = (np.zeros((0, 2), dtype=np.int64), np.zeros((0, 3)), np.zeros(0),
                     np.zeros(0, dtype=np.int64))
        editor.set_links(*links)
        self.rows = tuple(np.concatenate([p[i] for p in parts]) for i in range(3))
        # the user's constraints key the frame rotations T_k, and so do the held contacts: a
        # planted foot turned with the body (a rotate) turns its frames' coordinates with it
        keys.update(editor.kabsch_keys(verts, targets, weights, skip=keys))
        for run in self.planted:
            if not run.free:
                for f in run.held:
                    keys.setdefault(int(f) - g0, run.rotation)
        self.keys = keys
        single = np.concatenate([np.full((c.frames[1] - c.frames[0] + 1) *
                                         (1 if c.joint is not None else editor.Jg),
                                         c.joint is not None)
                                 for c, _ in merged_constraints(spec)] or [np.zeros(0, bool)])
        moving = np.flatnonzero(single | (np.linalg.norm(self.requested, axis=1)
                                          > 1e-9 * editor.height))
        # a firmer target wins more of its pull against what the edit keeps, so the
        # correction converges in a few iterations: a moving one, and a joint held by hand
        # (a fingertip held still on a rigid hand moves a whole arm)
        self.rows[2][moving] *= MOVING_TARGET_FACTOR
        # corrected, each to what it asks for: the user's rows (a fixed one to where it was)
        # and the held contacts (the last rows)
        user = np.arange(len(verts))
        held_rows = np.arange(len(self.rows[0]) - n_held, len(self.rows[0]))
        rows = np.concatenate([user, held_rows])
        requested = np.concatenate([self.requested, np.zeros((len(held_rows), 3))])
        limit = np.concatenate([np.maximum(3.0 * np.linalg.norm(self.requested, axis=1),
                                           CORRECTION_CAP * editor.height),
                                np.full(len(held_rows), CORRECTION_CAP * editor.height)])
        previous = self.correction
        self.correction = TargetCorrection(rows, self.rows[0][rows], self.rows[1][rows],
                                           requested, limit, self.rows[2][rows]) \
            if len(rows) else None
        if previous is not None and self.correction is not None:
            self.correction.warm_from(previous)     # a drag: start where it was
        world_key = (spec.frames, spec.ground,
                     json.dumps([o.to_json() for o in spec.objects.values()]),
                     tuple(spec.object_distances), tuple((x.object, x.frames, tuple(x.joints or ()),
                                                          x.margin) for x in spec.avoid))
        if world_key != self._world_key:
            self._world = self._world_rows(spec, g0)
            self._world_key = world_key

    def _contact_rows(self, spec: EditSpec, g0: int):
        """The rows keeping the contacts of the chunk: position rows ``(vertices, targets,
        weights (m, 3))`` (held runs, and the height rows of free runs: the up axis alone) and
        the links of the free runs ``(pairs, vectors, weights, frames)``."""
        P, sk = self.positions, self.motion.skeleton
        whole = np.zeros(len(P), dtype=bool)
        anchors: dict[int, Anchor] = {}
        joint_constraints = []
        for c in spec.constraints:
            if c.joint is None:
                whole[c.frames[0]:c.frames[1] + 1] = True
                for f in dict.fromkeys(c.frames):
                    R, t = edge_transform(spec, f, P, sk)
                    anchors[f] = Anchor(f, R, t)
            else:
                disp = c.displacement(P)
                joint_constraints.append((c.joint, c.frames[0], c.frames[1], disp))
        g1 = self.graph_frames[1]
        for f in (g0, g1):
            if not spec.frames[0] <= f <= spec.frames[1]:
                anchors[f] = Anchor(f, np.eye(3), np.zeros(3))
        # only the constraints on foot joints shape the contact rows: a drag of a hand, or a
        # solve again with the same feet, reuses them
        side = dict(zip(map(int, self.contacts.joints), self.contacts.sides))
        joint_constraints = [c for c in joint_constraints if c[0] in side]

        def shape_of(j, c0, c1, d):
            # only whether a foot moves shapes the rows (a drag of it reuses them: a stance it
            # moves is carried to the new displacement by move_runs)
            return (j, c0, c1, bool(np.any(d)))

        key = (spec.frames, spec.contacts, g0, g1, whole.tobytes(),
               tuple((f, a.R.tobytes(), a.t.tobytes()) for f, a in sorted(anchors.items())),
               tuple(shape_of(*c) for c in joint_constraints))
        if self._contacts_key != key:
            self._contacts_key = key
            kept = contact_rows(self.contacts, P, spec.frames,
                                [anchors[f] for f in sorted(anchors)], joint_constraints, whole,
                                carry=spec.contacts == "carry")
            self._contacts_built = self._contact_arrays(kept, g0, P)
            self._contacts_kept = kept
        else:
            kept = self._contacts_kept
            move_runs(kept, joint_constraints)
            self._contacts_built = self._contact_arrays(kept, g0, P)
        self.planted = kept.runs
        return self._contacts_built

    def _contact_arrays(self, kept, g0: int, P: np.ndarray):
        """The rows of :func:`motionlap.toolkit.keeping.contact_rows` on this editor's vertices."""
        editor = self.editor
        vj, Jg = editor.graph.joint_vertex, editor.Jg
        w = editor.settings.contact_weight
        up_axes = np.abs(up_vector(self.up))
        verts = [(fr - g0) * Jg + vj[j] for fr, j, _ in kept.held]
        targets = [t for _, _, t in kept.held]
        weights = [np.full((len(fr), 3), w) for fr, _, _ in kept.held]
        pairs, vectors, frames = [], [], []
        for j, fr, hf, target in kept.free:
            verts.append(np.array([(hf - g0) * Jg + vj[j]]))
            targets.append(target[None])
            weights.append((w * up_axes)[None])
            step = np.flatnonzero(np.diff(fr) == 1)     # successive frames of the run
            first = (fr[step] - g0) * Jg + vj[j]
            pairs.append(np.stack([first, first + Jg], axis=1))
            vectors.append(P[fr[step] + 1, j] - P[fr[step], j])
            frames.append(fr[step] - g0)
        cat = lambda xs, shape, dtype=float: np.concatenate(xs) if xs else \
            np.zeros(shape, dtype=dtype)  # noqa: E731
        held = (cat(verts, 0, np.int64), cat(targets, (0, 3)), cat(weights, (0, 3)))
        pairs = cat(pairs, (0, 2), np.int64)
        links = (pairs, cat(vectors, (0, 3)), np.full(len(pairs), LINK_WEIGHT_FACTOR * w),
                 cat(frames, 0, np.int64))
        return held, links

    def ground_height(self, spec: EditSpec) -> float | None:
        """The ground the spec keeps: its height, the clip's floor for "auto", or None."""
        return self.floor if spec.ground == "auto" else spec.ground

    def _world_rows(self, spec: EditSpec, g0: int) -> list[WorldRows]:
        """The ground, ``avoid`` and object ``distances`` of a spec, as active-set rows."""
        editor, Jg = self.editor, self.editor.Jg
        a, b = spec.frames
        cap = CORRECTION_CAP * editor.height
        world = []
        H = self.ground_height(spec)
        if H is not None:
            up = up_vector(self.up)
            verts = np.arange((a - g0) * Jg, (b - g0 + 1) * Jg)
            world.append(OutsideRows(Ground(H, up), verts, np.zeros(len(verts)), "ground",
                                     axes=np.abs(up), cap=cap))
        for x in spec.avoid:
            cols = np.arange(Jg) if x.joints is None else \
                np.unique(editor.graph.joint_vertex[x.joints])
            frames = np.arange(x.frames[0], x.frames[1] + 1) - g0
            verts = (frames[:, None] * Jg + cols[None]).ravel()
            world.append(OutsideRows(spec.objects[x.object], verts,
                                     np.full(len(verts), x.margin), x.object, cap=cap))
        for j, f, name, L, _ in spec.object_distances:
            shape = spec.objects[name]
            v = (f - g0) * Jg + editor.graph.joint_vertex[j]
            if L is None:
                L = float(distance_to(shape, self.positions[f, j][None])[0])
            world.append(DistanceRows(shape, np.array([v]), np.array([L]), name, cap=cap))
        return world

    def solve(self, track_energy: bool = False, fresh: bool = False,
              iterations: int | None = None) -> EditOutcome:
        """Solve with the current constraints; the whole clip comes back.

        A session solved before starts from its last solve (a drag moves the
        targets a little): the bone alternation, the corrections, the active
        rows of the ground and the objects. ``fresh`` forgets them, so the
        result is the one ``motionlap edit`` gives the saved EDITS.json (to
        rounding: the cached factor may carry low-rank updates); the viewer
        solves fresh when a drag ends. ``iterations`` caps the alternation (a
        drag's preview: each mouse move refines where the last left off).
        """
        if fresh:
            self._solved = False
            self._world = self._world_rows(self.spec, self.graph_frames[0])
            if self.correction is not None:
                self.correction.correction[:] = 0.0
        P, F = self.positions, self.motion.num_frames
        a, b = self.spec.frames
        g0, g1 = self.graph_frames
        verts, targets, weights = self.rows
        # a session solved before starts from its last solve (a drag moves targets a little)
        kept = solve_kept(self.editor, verts, targets, weights, self.keys, self._world,
                          self.spec.settings.contact_weight, self.correction, track_energy,
                          warm=self._solved, iterations=iterations)
        self._solved = True
        result = kept.result
        if result.rde_history[-1] > MAX_KEPT_RDE:
            left = ", ".join(f"{k} {v:.3g}" for k, v in kept.worst.items() if v > 0) or "-"
            raise MotionlapError(
                f"the edit asks for what the skeleton cannot do: after {kept.iterations} "
                f"iterations its bones are {100 * result.rde_history[-1]:.3g}% off their lengths "
                f"(left undone, in units: {left}); expected a ground below the body, objects it "
                "can stay out of and distances it can reach", self.spec.source)
        out = P.copy()
        out[a:b + 1] = result.positions[a - g0:b - g0 + 1]
        # frames beyond a pinned edge move rigidly as that edge was asked to
        for edge, rest in ((self.edges[0], slice(0, a)), (self.edges[1], slice(b + 1, F))):
            if edge is None or rest.start == rest.stop:
                continue
            R, t = edge
            if np.abs(R - np.eye(3)).max() > 0 or np.abs(t).max() > 0:
                out[rest] = P[rest] @ R.T + t
        return EditOutcome(out, P, self.editor, (a, b), (g0, g1), self.user_vertices,
                           self.user_targets, self.requested, result, self.contacts,
                           self.planted, kept, self.ground_height(self.spec), self.spec.contacts)


def apply_edits(motion: Motion, spec: EditSpec, positions: np.ndarray | None = None,
                up: str = "+Y") -> EditOutcome:
    """Edit a clip once: see :class:`EditSession` for how chunks are handled.

    Parameters
    ----------
    motion : Motion
    spec : EditSpec
    positions : (F, J, 3) float, optional
        ``motion.positions()``, when already computed.
    up : str
        The clip's up axis.

    Returns
    -------
    EditOutcome
    """
    return EditSession(motion, spec, positions, up=up).solve()
