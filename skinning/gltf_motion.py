"""A glTF animation as a source clip: ``CLIP.glb#NAME`` or ``--animation NAME``.

The clip's skeleton is the file's rig (the joints of its skins; with no skin,
the nodes the animation moves and their ancestors), at its rest pose
(:mod:`motionlap.skinning.rig`), in the scene's world frame (glTF: Y up). The
animation is sampled at its own key rate (the most common key interval of
its samplers), LINEAR keys interpolated (rotations by slerp), STEP held,
CUBICSPLINE keys taken at their values (the tangents are not used); each
frame's rotations are the joints' world rotations relative to the rest pose,
so the clip is an ordinary :class:`Motion` (and can be written as BVH).
"""
from __future__ import annotations

import os

import numpy as np

from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.inputs import MAX_ABS_VALUE, MAX_SAMPLED_KEYS
from motionlap.toolkit.rotations import quat_slerp
from motionlap.toolkit.skeleton import (JOINT_CHANNELS, POSITION_CHANNELS, Motion, Skeleton,
                                        offsets_from_positions)

from .gltf_doc import GltfDocument, quat_xyzw_to_matrix

#: slowest and fastest key rates accepted (frames per second)
MIN_RATE, MAX_RATE = 1.0, 1000.0


def animation_names(doc: GltfDocument) -> list[str]:
    return [a.get("name") or f"animation{i}" for i, a in enumerate(doc._list("animations"))]


def _pick(doc: GltfDocument, animation: str | None) -> dict:
    anims = doc._list("animations")
    names = animation_names(doc)
    if not anims:
        raise doc.fail("has no animation: expected a clip (glTF animations)")
    if animation is None:
        if len(anims) == 1:
            return anims[0]
        raise doc.fail(f"has {len(anims)} animations: name one with FILE#NAME or animation="
                       f"NAME ({', '.join(names[:20])}{'...' if len(names) > 20 else ''})")
    if animation in names:
        return anims[names.index(animation)]
    raise doc.fail(f"has no animation {animation!r}: expected one of {', '.join(names[:20])}")


def _sample(doc: GltfDocument, sampler: dict, times: np.ndarray, path: str,
            where: str) -> np.ndarray:
    t = np.asarray(doc.accessor(sampler["input"]), dtype=np.float64).reshape(-1)
    v = np.asarray(doc.accessor(sampler["output"]), dtype=np.float64)
    if path == "weights":
        return None
    width = 4 if path == "rotation" else 3
    if v.size % width:
        raise doc.fail(f"{where}: {v.size} output numbers for a {path}: expected a multiple "
                       f"of {width}")
    v = v.reshape(-1, width)
    mode = sampler.get("interpolation", "LINEAR")
    if mode == "CUBICSPLINE":
        v = v[1::3]                            # in-tangent, value, out-tangent
    if len(t) == 0 or len(v) != len(t) or not np.all(np.isfinite(t)) \
            or not np.all(np.isfinite(v)) or np.any(np.diff(t) < 0):
        raise doc.fail(f"{where}: expected increasing finite key times, one value per key")
    if np.abs(v).max() > MAX_ABS_VALUE:
        raise doc.fail(f"{where}: a {path} key of magnitude {np.abs(v).max():.3g}: expected at "
                       f"most {MAX_ABS_VALUE:g}")
    if path == "rotation":
        norm = np.linalg.norm(v, axis=1)
        if norm.min() < 1e-9:
            raise doc.fail(f"{where}: rotation key {int(np.argmin(norm))} is a zero "
                           "quaternion: expected a rotation")
        v = v / norm[:, None]
    k = np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 1)
    k1 = np.minimum(k + 1, len(t) - 1)
    span = np.where(t[k1] > t[k], t[k1] - t[k], 1.0)
    a = np.clip((times - t[k]) / span, 0.0, 1.0)
    if mode == "STEP":
        a = np.zeros_like(a)
    if path == "rotation":
        return quat_slerp(v[k][:, [3, 0, 1, 2]], v[k1][:, [3, 0, 1, 2]], a)[:, [1, 2, 3, 0]]
    return v[k] + (v[k1] - v[k]) * a[:, None]


def _key_times(doc: GltfDocument, anim: dict, joints: int) -> tuple[np.ndarray, float]:
    steps, end = [], 0.0
    for s in anim.get("samplers", []):
        t = np.asarray(doc.accessor(s["input"]), dtype=np.float64).reshape(-1)
        if len(t):
            end = max(end, float(t.max()))
        if len(t) > 1:
            steps.append(np.round(np.diff(t), 6))
    if not steps:
        return np.zeros(1), 1 / 30
    d = np.concatenate(steps)
    d = d[d > 0]
    values, counts = np.unique(d, return_counts=True)
    dt = float(values[np.argmax(counts)]) if len(values) else 1 / 30
    if not 1 / MAX_RATE <= dt <= 1 / MIN_RATE:
        raise doc.fail(f"key interval {dt:g} s: expected {1 / MAX_RATE:g} to {1 / MIN_RATE:g} s")
    # checked before anything is sampled: a last key at 1e4 s asked for gigabytes
    if not np.isfinite(end) or (end / dt + 1) * max(joints, 1) > MAX_SAMPLED_KEYS:
        raise doc.fail(f"the animation lasts {end:.6g} s at {1 / dt:.4g} frames/s on {joints} "
                       f"joints: expected at most {MAX_SAMPLED_KEYS:,} frames x joints (is a "
                       "key far too late?)")
    F = int(round(end / dt)) + 1
    if F > 1:
        dt = end / (F - 1)       # the keys' own spacing, not its rounding
    return np.arange(F) * dt, dt


def read_gltf_motion(path: str | os.PathLike, animation: str | None = None) -> Motion:
    """Read one animation of a glTF/GLB/VRM file as a Motion.

    Parameters
    ----------
    path : str or PathLike
    animation : str, optional
        Its name (needed when the file has several).

    Returns
    -------
    Motion
        On the file's rig (joint names as in the file, unique), in its world
        frame and units, rest pose = the rig's rest.
    """
    from .rig import load_rig

    rig = load_rig(path, require_legs=False, humanoid=False)
    world, dt = animation_world(rig, animation)
    return _motion_from_world(rig, world, dt)


def animation_world(rig, animation: str | None = None) -> tuple[np.ndarray, float]:
    """The world transforms of a rig's joints along one of its file's animations.

    Parameters
    ----------
    rig : motionlap.skinning.rig.Rig
    animation : str, optional
        The animation's name (needed when the file has several).

    Returns
    -------
    world : (F, J, 4, 4) float
        Sampled at the animation's key rate (see the module docstring).
    frame_time : float
    """
    doc = rig.doc
    anim = _pick(doc, animation)
    times, dt = _key_times(doc, anim, rig.num_joints)
    F, J = len(times), rig.num_joints
    index = {int(n): k for k, n in enumerate(rig.nodes)}
    # joints without channels hold their node pose (which the animation was made on)
    node_local = rig.between @ np.stack([doc.local_matrix(int(n)) for n in rig.nodes])
    local = np.broadcast_to(node_local, (F, J, 4, 4)).copy()
    trs = {}
    for c, ch in enumerate(anim.get("channels", [])):
        target = ch.get("target") or {}
        node, prop = target.get("node"), target.get("path")
        where = f"animations[{doc._list('animations').index(anim)}].channels[{c}]"
        if node not in index or prop not in ("translation", "rotation", "scale"):
            continue                             # morph weights, nodes outside the rig
        try:
            sampler = anim["samplers"][ch["sampler"]]
        except (KeyError, IndexError, TypeError):
            raise doc.fail(f"{where}: names no sampler of its animation") from None
        trs.setdefault(index[node], {})[prop] = _sample(doc, sampler, times, prop, where)
    for j, props in trs.items():
        node = doc.nodes[int(rig.nodes[j])]
        base = doc.local_matrix(int(rig.nodes[j]))
        T = props.get("translation", np.broadcast_to(base[:3, 3], (F, 3)))
        if "matrix" in node:
            S0 = np.linalg.norm(base[:3, :3], axis=0)
            R0 = base[:3, :3] / S0
        else:
            S0 = np.asarray(node.get("scale", (1, 1, 1)), dtype=np.float64)
            R0 = quat_xyzw_to_matrix(np.asarray(node.get("rotation", (0, 0, 0, 1))))
        R = quat_xyzw_to_matrix(props["rotation"]) if "rotation" in props else \
            np.broadcast_to(R0, (F, 3, 3))
        S = props.get("scale", np.broadcast_to(S0, (F, 3)))
        M = np.zeros((F, 4, 4))
        M[:, :3, :3] = R * S[:, None, :]
        M[:, :3, 3] = T
        M[:, 3, 3] = 1.0
        # a joint whose parent joint is not its node parent: the static nodes between them
        local[:, j] = rig.between[j] @ M
    return rig.world_from_local(local), dt


def _motion_from_world(rig, world: np.ndarray, dt: float) -> Motion:
    """World joint transforms (F, J, 4, 4) as a Motion relative to the rig's rest."""
    def rotation(M, fallback):
        L = M[..., :3, :3]
        norms = np.linalg.norm(L, axis=-2, keepdims=True)
        # a joint scaled to nothing (a spawn animation's first key) has no rotation of
        # its own: it keeps the rest one
        flat = (norms < 1e-12).any(axis=(-2, -1))
        L = np.where(flat[..., None, None], fallback, L / np.where(norms < 1e-12, 1, norms))
        u, _, vt = np.linalg.svd(L)
        return u @ vt

    rest_R = rotation(rig.rest_world, np.eye(3))
    G = rotation(world, rest_R) @ np.swapaxes(rest_R, -1, -2)[None]
    P = world[..., :3, 3]
    rest = rig.rest_positions()
    parents = rig.parents
    offsets = offsets_from_positions(rest, parents)
    F, J = G.shape[:2]
    local = np.empty_like(G)
    local[:, 0] = G[:, 0]
    local[:, 1:] = np.swapaxes(G[:, parents[1:]], -1, -2) @ G[:, 1:]
    # a joint's offset as it is at each frame, in its parent's frame: the rest offset,
    # except for joints the animation translates (the hips under a fixed root)
    translations = np.empty((F, J, 3))
    translations[:, 0] = P[:, 0]
    translations[:, 1:] = np.einsum("fjba,fjb->fja", G[:, parents[1:]],
                                    P[:, 1:] - P[:, parents[1:]])
    moving = np.abs(translations - offsets).max(axis=0).max(axis=1) > 1e-6 * max(
        float(np.ptp(rest, axis=0).max()), 1e-12)
    moving[0] = True
    translations[:, ~moving] = offsets[~moving]
    channels = [POSITION_CHANNELS + JOINT_CHANNELS if moving[j] else JOINT_CHANNELS
                for j in range(J)]
    sk = Skeleton(list(rig.names), parents, offsets, channels, np.zeros(J, dtype=bool))
    if not np.all(np.isfinite(local)) or not np.all(np.isfinite(translations)):
        raise MotionlapError("the animation gives non-finite transforms", rig.path)
    return Motion(sk, local, translations, dt)
