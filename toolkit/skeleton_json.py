"""SKELETON.json: a rest pose without motion (DESIGN.md), as in ``../shared/meshes``.

``{"units": "meters", "up_axis": "+Y", "joints": [{"name", "parent": null | name,
"position": [x, y, z]}, ...], "end_sites": [{"parent": name, "position": [...]}]}``;
other keys are allowed and ignored. Joints come in any order that lists a
parent before its children.
"""
from __future__ import annotations

import json
import os

import numpy as np

from .errors import MotionlapError
from .skeleton import JOINT_CHANNELS, ROOT_CHANNELS, Motion, Skeleton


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
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except OSError as e:
        raise MotionlapError(f"cannot read: {e.strerror}", path) from None
    except json.JSONDecodeError as e:
        raise MotionlapError(f"invalid JSON: {e.msg}", path, e.lineno) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("joints"), list) or not doc["joints"]:
        raise MotionlapError("expected an object with a non-empty 'joints' list", path)
    names, parents, positions, channels, end = [], [], [], [], []
    index: dict[str, int] = {}

    def position(entry, where):
        p = entry.get("position") if isinstance(entry, dict) else None
        if not (isinstance(p, list) and len(p) == 3 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
                for v in p)):
            raise MotionlapError(f"{where}: expected 'position': [x, y, z] of finite numbers",
                                 path)
        return [float(v) for v in p]

    for i, j in enumerate(doc["joints"]):
        where = f"joints[{i}]"
        if not isinstance(j, dict) or not isinstance(j.get("name"), str):
            raise MotionlapError(f"{where}: expected an object with a 'name'", path)
        name, parent = j["name"], j.get("parent")
        if name in index:
            raise MotionlapError(f"{where}: joint {name!r} is listed twice", path)
        if parent is None:
            if names:
                raise MotionlapError(f"{where}: a second root {name!r} (only one is supported)",
                                     path)
            p = -1
        elif parent not in index:
            raise MotionlapError(f"{where}: parent {parent!r} of {name!r} is not listed before "
                                 "it", path)
        else:
            p = index[parent]
        index[name] = len(names)
        names.append(name)
        parents.append(p)
        positions.append(position(j, where))
        channels.append(ROOT_CHANNELS if p < 0 else JOINT_CHANNELS)
        end.append(False)
    for i, e in enumerate(doc.get("end_sites", [])):
        where = f"end_sites[{i}]"
        parent = e.get("parent") if isinstance(e, dict) else None
        if parent not in index:
            raise MotionlapError(f"{where}: unknown parent {parent!r}", path)
        base = parent + "_End"
        n = sum(1 for k, nm in enumerate(names) if end[k] and parents[k] == index[parent])
        name = base if n == 0 else f"{base}{n + 1}"
        index[name] = len(names)
        names.append(name)
        parents.append(index[parent])
        positions.append(position(e, where))
        channels.append(())
        end.append(True)
    # End Sites were appended after all joints: reorder so parents precede children
    # and each subtree stays together (depth-first, file order), like a BVH.
    children = [[] for _ in names]
    for k, p in enumerate(parents):
        if p >= 0:
            children[p].append(k)
    order, stack = [], [0]
    while stack:
        k = stack.pop()
        order.append(k)
        stack.extend(reversed(children[k]))
    new_of_old = {old: new for new, old in enumerate(order)}
    P = np.array(positions)[order]
    par = np.array([-1 if parents[k] < 0 else new_of_old[parents[k]] for k in order])
    offsets = P - np.where(par[:, None] >= 0, P[np.maximum(par, 0)], 0.0)
    offsets[0] = P[0]
    sk = Skeleton([names[k] for k in order], par, offsets, [channels[k] for k in order],
                  np.array([end[k] for k in order]))
    meta = {"units": doc.get("units", "meters"), "up_axis": doc.get("up_axis", "+Y")}
    return sk, meta


def rest_motion(skeleton: Skeleton, num_frames: int = 1, frame_time: float = 1 / 30) -> Motion:
    """A motion holding the rest pose (identity rotations, root at its offset)."""
    J = skeleton.num_joints
    rotations = np.zeros((num_frames, J, 3, 3))
    rotations[:, :, [0, 1, 2], [0, 1, 2]] = 1.0
    translations = np.broadcast_to(skeleton.offsets, (num_frames, J, 3)).copy()
    return Motion(skeleton, rotations, translations, frame_time)
