"""Rotations from positions: turn edited joint positions back into rotations.

The solver edits positions only (the paper's stated limitation, sec. 7).
To write BVH, and to skin a mesh from positions, every joint gets the
rotation that carries its rest bone(s) onto the posed bone direction(s):

* the rotation is first *predicted* from the new parent rotation and the
  source's local rotation (so twist is carried over from the source);
* one child bone: the minimal swing from the predicted to the edited
  direction;
* several child bones (pelvis, chest, hand): Kabsch/Wahba on all of them;
* a joint whose children all have zero offsets (CMU's Hips above LHipJoint,
  RHipJoint, LowerBack) follows the bones hanging below those children.

:func:`global_rotations` is that fit, done level by level of the hierarchy
so that all joints of one depth are fitted in one vectorised call (a single
frame costs ~10 numpy calls per level instead of ~10 per joint: this is the
per-frame cost of skinning from positions). Its two callers differ only in
what they take as the source and how they decide which offsets are zero:

* :func:`motion_from_positions` (edit, retarget, the viewer's save) fits
  against a source Motion and decides zero offsets from the source's local
  translations, largest over the frames (a BVH joint with position channels
  may move off its parent);
* the skinning layer (bone transforms for blend skinning) fits against a
  twist source or the SKELETON.json rest pose (identity rotations) and
  decides zero offsets from the skeleton's rest offsets (the default of :func:`global_rotations`).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .rotations import kabsch, swing_rotation
from .skeleton import Motion, Skeleton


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


def zero_offsets(skeleton: Skeleton, translations: np.ndarray | None = None) -> np.ndarray:
    """Joints that sit on their parent: (J,) bool, roots never.

    Parameters
    ----------
    skeleton : Skeleton
    translations : (F, J, 3) float, optional
        Local translations of a motion: a joint is zero when its longest one
        over the frames is; default the skeleton's rest offsets.
    """
    if translations is None:
        lengths = np.linalg.norm(skeleton.offsets, axis=1)
    else:
        lengths = np.linalg.norm(translations, axis=2).max(axis=0)
    zero = lengths < skeleton.zero_tolerance()
    zero[skeleton.parents < 0] = False
    return zero


class FitLevel(NamedTuple):
    """The joints of one depth of the hierarchy, grouped by how they are fitted."""

    #: every joint of this depth
    joints: np.ndarray
    #: their parents (None at depth 0: the roots)
    parents: np.ndarray | None
    #: joints driving one bone (minimal swing) and the joint at that bone's end
    single: np.ndarray
    single_child: np.ndarray
    #: joints driving several bones (Kabsch): (joint, driven joints)
    multi: list[tuple[int, np.ndarray]]


_PLANS: dict = {}


def fitting_plan(skeleton: Skeleton, zero: np.ndarray | None = None) -> list[FitLevel]:
    """The levels of :func:`global_rotations` for a skeleton (cached per skeleton).

    Parameters
    ----------
    skeleton : Skeleton
    zero : (J,) bool, optional
        Zero-offset joints (:func:`zero_offsets`); default from the rest offsets.
    """
    if zero is None:
        key = (tuple(skeleton.names), skeleton.parents.tobytes(), skeleton.end_site.tobytes(),
               "offsets", skeleton.offsets.tobytes())
    else:
        zero = np.asarray(zero, dtype=bool)
        key = (tuple(skeleton.names), skeleton.parents.tobytes(), skeleton.end_site.tobytes(),
               "zero", zero.tobytes())
    plan = _PLANS.get(key)
    if plan is None:
        plan = _PLANS[key] = _build_plan(skeleton, zero_offsets(skeleton) if zero is None
                                         else zero)
    return plan


def _build_plan(skeleton: Skeleton, zero: np.ndarray) -> list[FitLevel]:
    drivers = driving_descendants(skeleton, zero)
    depth = skeleton.depths()
    plan = []
    for d in range(int(depth.max(initial=0)) + 1):
        js = np.flatnonzero(depth == d)
        par = None if d == 0 else skeleton.parents[js]
        fit = [j for j in js if not skeleton.end_site[j] and len(drivers[j])]
        single = [j for j in fit if len(drivers[j]) == 1]
        multi = [(int(j), drivers[j]) for j in fit if len(drivers[j]) > 1]
        plan.append(FitLevel(js, par, np.array(single, np.int64),
                             np.array([drivers[j][0] for j in single], np.int64), multi))
    return plan


def global_rotations(skeleton: Skeleton, positions: np.ndarray, source_local: np.ndarray,
                     source_global: np.ndarray, source_positions: np.ndarray,
                     zero: np.ndarray | None = None) -> np.ndarray:
    """Global rotation of every joint that carries the source's bones onto ``positions``.

    Parameters
    ----------
    skeleton : Skeleton
    positions : (F, J, 3) float
        Target global joint positions (End Sites included).
    source_local : (F, J, 3, 3) float
        The source's local rotations (the prediction, hence the twist).
    source_global : (F, J, 3, 3) float
    source_positions : (F, J, 3) float
        The source's global rotations and joint positions (its bones).
    zero : (J,) bool, optional
        Zero-offset joints (see :func:`fitting_plan`); default from the rest offsets.

    Returns
    -------
    G : (F, J, 3, 3) float
        End Sites and joints that drive no bone keep the predicted rotation.
    """
    P, R0l, R0g, P0 = positions, source_local, source_global, source_positions
    G = np.empty(R0l.shape)
    for js, par, single_j, single_k, multi in fitting_plan(skeleton, zero):
        G[:, js] = R0l[:, js] if par is None else G[:, par] @ R0l[:, js]
        if len(single_j):
            pred = G[:, single_j]
            # the source bone in the joint's source frame, mapped by the prediction
            # (a matmul then a sum: the same float operations as the Kabsch joints')
            to_pred = pred @ np.swapaxes(R0g[:, single_j], 2, 3)
            a = np.einsum("fjab,fjb->fja", to_pred, P0[:, single_k] - P0[:, single_j])
            Q = swing_rotation(a, P[:, single_k] - P[:, single_j])
            G[:, single_j] = Q @ pred
        for j, kids in multi:
            to_pred = G[:, j] @ np.swapaxes(R0g[:, j], 1, 2)
            a = np.einsum("fab,fkb->fka", to_pred, P0[:, kids] - P0[:, j:j + 1])
            Q = kabsch(a, P[:, kids] - P[:, j:j + 1], center=False)
            G[:, j] = Q @ G[:, j]
    return G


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
    P = positions[sel]
    zero = zero_offsets(sk, original.translations[sel])
    G = global_rotations(sk, P, original.rotations[sel], R0g[sel], P0[sel], zero)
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
