"""SKELETON.json: a rest pose without motion (as in ``../shared/meshes``).

``{"units": "meters", "up_axis": "+Y", "joints": [{"name", "parent": null | name,
"position": [x, y, z]}, ...], "end_sites": [{"parent": name, "position": [...]}]}``;
other keys are allowed and ignored. Joints come in any order that lists a
parent before its children. Positions are at most
:data:`~motionlap.toolkit.inputs.MAX_ABS_VALUE` in magnitude, at most
:data:`~motionlap.toolkit.inputs.MAX_JOINTS` joints, and the rest pose must have a
height along ``up_axis`` (a retarget scales by it).
"""
from __future__ import annotations

import json
import os

import numpy as np

from .errors import MotionlapError
from .inputs import MAX_ABS_VALUE, MAX_JOINTS, MAX_JSON_BYTES, read_text
from .jsonio import load_json_with_lines
from .skeleton import (JOINT_CHANNELS, ROOT_CHANNELS, UP_AXES, Motion, Skeleton,
                       end_site_name, offsets_from_positions)


def read_skeleton_json(path: str | os.PathLike) -> tuple[Skeleton, dict]:
    """Read a SKELETON.json.

    Returns
    -------
    skeleton : Skeleton
        Offsets from the rest positions (zero rotations = this rest pose),
        BVH-style channels (root: 6, ZYX; others: ZYX), End Sites as
        ``<parent>_End`` joints.
    meta : dict
        ``units`` and ``up_axis`` (defaults ``"meters"``, ``"+Y"``).
    """
    path = os.fspath(path)
    text = read_text(path, MAX_JSON_BYTES, "a SKELETON.json document")
    try:
        doc = load_json_with_lines(text)
    except json.JSONDecodeError as e:
        raise MotionlapError(f"invalid JSON: {e.msg}", path, e.lineno) from None
    except MotionlapError as e:
        raise MotionlapError(e.message, path, e.line) from None
    line = getattr(doc, "line", None)
    if not isinstance(doc, dict) or not isinstance(doc.get("joints"), list) or not doc["joints"]:
        raise MotionlapError("expected an object with a non-empty 'joints' list", path, line)
    end_sites = doc.get("end_sites", [])
    if not isinstance(end_sites, list):
        raise MotionlapError("'end_sites': expected a list", path, line)
    if len(doc["joints"]) + len(end_sites) > MAX_JOINTS:
        raise MotionlapError(f"more than {MAX_JOINTS} joints and End Sites: expected at most "
                             f"{MAX_JOINTS}", path, line)
    meta = {"units": doc.get("units", "meters"), "up_axis": doc.get("up_axis", "+Y")}
    if not isinstance(meta["units"], str):
        raise MotionlapError(f"'units': expected a string, found {meta['units']!r}", path, line)
    if meta["up_axis"] not in UP_AXES:
        raise MotionlapError(f"'up_axis': expected one of {sorted(UP_AXES)}, found "
                             f"{str(meta['up_axis'])[:40]!r}", path, line)
    table = _JointTable(path)
    table.read_joints(doc["joints"], line)
    table.read_end_sites(end_sites, line)
    # End Sites were appended after all joints: reorder so parents precede children
    # and each subtree stays together (depth-first, file order), like a BVH.
    sk = _depth_first(table.skeleton())
    if not sk.height(meta["up_axis"]) > 0:
        raise MotionlapError(f"the rest pose has no height along {meta['up_axis']} (every joint "
                             "at the same height): expected a standing skeleton", path, line)
    return sk, meta


class _JointTable:
    """The joints of a SKELETON.json in file order, End Sites appended, as they are read."""

    def __init__(self, path: str):
        self.path = path
        self.names, self.parents, self.positions, self.channels, self.end = [], [], [], [], []
        self.index: dict[str, int] = {}
        self.n_ends: dict[int, int] = {}

    def add(self, name: str, parent: int, position: list[float], is_end: bool) -> None:
        self.index[name] = len(self.names)
        self.names.append(name)
        self.parents.append(parent)
        self.positions.append(position)
        self.channels.append(() if is_end else ROOT_CHANNELS if parent < 0 else JOINT_CHANNELS)
        self.end.append(is_end)

    def position(self, entry, where: str) -> list[float]:
        p = entry.get("position") if isinstance(entry, dict) else None
        if not (isinstance(p, list) and len(p) == 3 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool)
                and abs(v) <= MAX_ABS_VALUE for v in p)):
            raise MotionlapError(f"{where}: expected 'position': [x, y, z] of finite numbers "
                                 f"of magnitude at most {MAX_ABS_VALUE:g}", self.path,
                                 getattr(entry, "line", None))
        return [float(v) for v in p]

    def read_joints(self, joints: list, within: int | None = None) -> None:
        path = self.path
        for i, j in enumerate(joints):
            where = f"joints[{i}]"
            line = getattr(j, "line", within)
            if not isinstance(j, dict) or not isinstance(j.get("name"), str):
                raise MotionlapError(f"{where}: expected an object with a 'name' (a string)",
                                     path, line)
            name, parent = j["name"], j.get("parent")
            if name in self.index:
                raise MotionlapError(f"{where}: joint {name[:60]!r} is listed twice", path, line)
            if parent is None:
                if self.names:
                    raise MotionlapError(
                        f"{where}: a second root {name[:60]!r} (only one is supported)", path,
                        line)
                p = -1
            elif not isinstance(parent, str):
                raise MotionlapError(f"{where}: 'parent': expected a joint name or null, found "
                                     f"{json.dumps(parent)[:40]}", path, line)
            elif parent not in self.index:
                raise MotionlapError(f"{where}: parent {parent[:60]!r} of {name[:60]!r} is not "
                                     "listed before it", path, line)
            else:
                p = self.index[parent]
            self.add(name, p, self.position(j, where), False)

    def read_end_sites(self, end_sites: list, within: int | None = None) -> None:
        for i, e in enumerate(end_sites):
            where = f"end_sites[{i}]"
            parent = e.get("parent") if isinstance(e, dict) else None
            if not isinstance(parent, str) or parent not in self.index:
                raise MotionlapError(f"{where}: unknown parent {repr(parent)[:60]}: "
                                     "expected the name of a joint", self.path,
                                     getattr(e, "line", within))
            p = self.index[parent]
            k = self.n_ends.get(p, 0)
            self.n_ends[p] = k + 1
            name = end_site_name(self.names, self.parents, self.end, p, k)
            self.add(name, p, self.position(e, where), True)

    def skeleton(self) -> Skeleton:
        """In file order, offsets from the rest positions."""
        P = np.array(self.positions)
        par = np.array(self.parents)
        return Skeleton(self.names, par, offsets_from_positions(P, par), self.channels,
                        np.array(self.end))


def _depth_first(sk: Skeleton) -> Skeleton:
    """The same skeleton, joints in depth-first order (children in their order)."""
    children = sk.child_lists()
    order, stack = [], [0]
    while stack:
        k = stack.pop()
        order.append(k)
        stack.extend(reversed(children[k]))
    new_of_old = {old: new for new, old in enumerate(order)}
    par = np.array([-1 if sk.parents[k] < 0 else new_of_old[sk.parents[k]] for k in order])
    return Skeleton([sk.names[k] for k in order], par, sk.offsets[order],
                    [sk.channels[k] for k in order], sk.end_site[order])


def rest_motion(skeleton: Skeleton, num_frames: int = 1, frame_time: float = 1 / 30) -> Motion:
    """A motion holding the rest pose (identity rotations, root at its offset)."""
    J = skeleton.num_joints
    rotations = np.zeros((num_frames, J, 3, 3))
    rotations[:, :, [0, 1, 2], [0, 1, 2]] = 1.0
    translations = np.broadcast_to(skeleton.offsets, (num_frames, J, 3)).copy()
    return Motion(skeleton, rotations, translations, frame_time)
