"""Test poses and the artist-weight reference for the MakeHuman bodies.

A pose is a set of local rotations (degrees about an axis given in the rest
frame: the rest pose has identity rotations) on named joints. The reference
deformation is linear blend skinning with MakeHuman's own artist weights
(``mh_cmu_mb_skin_weights.json``: ``weights[joint] = [[vertex, w], ...]``),
where the weights of joint j follow j's global transform.
"""
from __future__ import annotations

import json
import os

import numpy as np

from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.rotations import axis_angle_to_matrix
from motionlap.toolkit.skeleton import Motion, Skeleton
from motionlap.toolkit.skeleton_json import rest_motion

FORWARD = np.array([0.0, 0.0, 1.0])   # MakeHuman bodies face +Z


def flexion_axis(skeleton: Skeleton, joint: str, towards=FORWARD) -> np.ndarray:
    """Axis turning the bone that starts at ``joint`` towards ``towards``: (3,) float."""
    P = skeleton.rest_positions()
    j = skeleton.index(joint)
    kids = skeleton.children(j)
    d = P[kids].mean(axis=0) - P[j]
    n = np.cross(d, towards)
    return n / np.linalg.norm(n)


def posed_motion(skeleton: Skeleton, pose: dict[str, tuple]) -> Motion:
    """One-frame motion with local rotations ``{joint: (axis (3,), degrees)}``."""
    m = rest_motion(skeleton, 1)
    for name, (axis, deg) in pose.items():
        m.rotations[0, skeleton.index(name)] = axis_angle_to_matrix(np.asarray(axis, float), deg)
    return m


def standard_poses(skeleton: Skeleton) -> dict[str, dict]:
    """Named poses with +-60 degree rotations on shoulders, elbows, hips, knees and spine."""
    def ax(joint, towards=FORWARD):
        return flexion_axis(skeleton, joint, towards)

    up = np.array([0.0, 1.0, 0.0])
    back = -FORWARD
    return {
        "elbows60": {"LeftForeArm": (ax("LeftForeArm"), 60),
                     "RightForeArm": (ax("RightForeArm"), 60)},
        "arms_forward60": {"LeftArm": (ax("LeftArm"), 60), "RightArm": (ax("RightArm"), -60),
                           "LeftForeArm": (ax("LeftForeArm"), 60),
                           "RightForeArm": (ax("RightForeArm"), -60)},
        "legs60": {"LeftUpLeg": (ax("LeftUpLeg"), 60), "LeftLeg": (ax("LeftLeg", back), 60),
                   "RightUpLeg": (ax("RightUpLeg"), -60), "RightLeg": (ax("RightLeg", back), -60)},
        "spine60": {"Spine": ([1.0, 0.0, 0.0], 60), "LeftArm": (ax("LeftArm", up), 60),
                    "RightArm": (ax("RightArm", up), 60)},
    }


def load_artist_weights(path: str | os.PathLike, skeleton: Skeleton, n_vertices: int) -> np.ndarray:
    """MakeHuman artist weights as an (n, J) array in skeleton joint order."""
    with open(path, encoding="utf-8") as fh:
        doc = json.load(fh)
    weights = doc.get("weights", doc)
    W = np.zeros((n_vertices, skeleton.num_joints))
    for name, entries in weights.items():
        try:
            j = skeleton.index(name)
        except KeyError:
            raise MotionlapError(f"weights name unknown joint {name!r}", path) from None
        e = np.asarray(entries, dtype=np.float64).reshape(-1, 2)
        W[e[:, 0].astype(np.int64), j] += e[:, 1]
    W /= np.maximum(W.sum(axis=1, keepdims=True), 1e-12)
    return W


def artist_lbs(V: np.ndarray, W: np.ndarray, motion: Motion) -> np.ndarray:
    """LBS of rest vertices ``V`` (n,3) with joint weights ``W`` (n,J): (F,n,3)."""
    R, P = motion.global_transforms()
    rest = motion.skeleton.rest_positions()
    T = P - np.einsum("fjab,jb->fja", R, rest)
    per_joint = np.einsum("fjab,vb->fjva", R, V) + T[:, :, None, :]
    return np.einsum("vj,fjva->fva", W, per_joint)
