"""Rotations from positions: turn edited joint positions back into a Motion.

The solver edits positions only (the paper's stated limitation, sec. 7).
To write BVH, every joint gets the local rotation that carries its rest
bone(s) onto the edited bone direction(s):

* the rotation is first *predicted* from the new parent rotation and the
  original local rotation (so twist is carried over from the source);
* one child bone: the minimal swing from the predicted to the edited
  direction;
* several child bones (pelvis, chest, hand): Kabsch/Wahba on all of them;
* a joint whose children all have zero offsets (CMU's Hips above LHipJoint,
  RHipJoint, LowerBack) follows the bones hanging below those children.
"""
from __future__ import annotations

import numpy as np

from .rotations import kabsch, swing_rotation
from .skeleton import Motion


def driving_descendants(skeleton, zero: np.ndarray) -> list[np.ndarray]:
    """Per joint: the non-zero-offset joints whose positions its rotation decides.

    Direct children with a non-zero offset when there are any; otherwise
    the first non-zero-offset joints below its zero-offset children.
    """
    J = skeleton.num_joints
    children = skeleton.child_lists()
    out = []
    for j in range(J):
        direct = [c for c in children[j] if not zero[c]]
        if direct:
            out.append(np.array(direct, dtype=np.int64))
            continue
        found, stack = [], [c for c in children[j] if zero[c]]
        while stack:
            c = stack.pop()
            for g in children[c]:
                (stack if zero[g] else found).append(g)
        out.append(np.array(sorted(found), dtype=np.int64))
    return out


def motion_from_positions(original: Motion, positions: np.ndarray,
                          frames: np.ndarray | slice | None = None) -> Motion:
    """A Motion on ``original``'s skeleton whose FK follows ``positions``.

    Parameters
    ----------
    original : Motion
        The source motion: its local rotations give the twist and the
        configuration of joints that positions do not determine.
    positions : (F, J, 3) float
        Edited global positions of every joint (End Sites included), same
        frame count as ``original``.
    frames : slice or (k,) int, optional
        Only these frames are refitted; the others keep the original
        rotations exactly (default: all).

    Returns
    -------
    Motion
        Same skeleton, channel layout and frame time; ``source_channels``
        carried over so writers keep the source's Euler branches.
    """
    sk = original.skeleton
    positions = np.asarray(positions, dtype=np.float64)
    F, J = original.num_frames, sk.num_joints
    if positions.shape != (F, J, 3):
        raise ValueError(f"positions must be ({F}, {J}, 3), got {positions.shape}")
    sel = np.arange(F) if frames is None else np.arange(F)[frames]
    R0g, P0 = original.global_transforms()
    R0g, P0 = R0g[sel], P0[sel]
    R0l = original.rotations[sel]
    T0 = original.translations[sel]
    P = positions[sel]
    lengths = np.linalg.norm(T0, axis=2).max(axis=0)
    zero = lengths < sk.zero_tolerance()
    zero[sk.parents < 0] = False
    drivers = driving_descendants(sk, zero)
    G = np.empty_like(R0g)
    for j in range(J):
        p = sk.parents[j]
        predicted = R0l[:, j] if p < 0 else G[:, p] @ R0l[:, j]
        kids = drivers[j]
        if sk.end_site[j] or not len(kids):
            G[:, j] = predicted
            continue
        # original child vectors in j's original frame, mapped by the prediction
        to_pred = predicted @ np.swapaxes(R0g[:, j], 1, 2)
        a = np.einsum("fab,fkb->fka", to_pred, P0[:, kids] - P0[:, j:j + 1])
        b = P[:, kids] - P[:, j:j + 1]
        if len(kids) == 1:
            Q = swing_rotation(a[:, 0], b[:, 0])
        else:
            Q = kabsch(a, b, center=False)
        G[:, j] = Q @ predicted
    local = np.empty_like(G)
    local[:, 0] = G[:, 0]
    par = sk.parents[1:]
    local[:, 1:] = np.swapaxes(G[:, par], 2, 3) @ G[:, 1:]
    rotations = original.rotations.copy()
    rotations[sel] = local
    translations = original.translations.copy()
    # the root's translation is where the solver put it (a root without
    # position channels cannot move: its channels cannot say so)
    if sk.has_position_channels(0):
        translations[sel, 0] = P[:, 0]
    return Motion(sk, rotations, translations, original.frame_time, original.source_channels)
