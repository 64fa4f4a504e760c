"""Motion warping (Witkin and Popovic 1995), the baseline animation packages use.

Displacement mapping with IK on layers: damped least-squares IK at the
constrained frames of an EDITS.json, the joint-angle displacements keyed
there and blended smoothly over a time window, forward kinematics back to
positions (bone lengths exact by construction); then the planted-foot IK
that packages run after a warp (:func:`plant_feet`): the feet the edit does
not move are held where they stood during their contacts, by IK on their
leg chains, eased in and out over a short blend. numpy + scipy only.

References
----------
* A. Witkin, Z. Popovic, *Motion warping*, SIGGRAPH 1995 (displacement
  curves keyed at the edited frames and blended in time).
* L. Kovar, J. Schreiner, M. Gleicher, *Footskate cleanup for motion
  capture editing*, SCA 2002 (planted feet held by IK on the legs at their
  contact frames, the adjustment blended in and out).
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from motionlap.toolkit.contacts import Contacts, detect_contacts
from motionlap.toolkit.edits import EditSpec, Rotate, chunk_layout, edge_transform
from motionlap.toolkit.keeping import runs_to_keep, stances
from motionlap.toolkit.rotations import matrix_to_rotvec, rotvec_to_matrix
from motionlap.toolkit.skeleton import Motion

from .measures import unedited_feet

#: Seconds over which the planted-foot IK eases in before and out after a contact.
PLANT_BLEND_S = 0.1


# ------------------------------------------------------------------------------ motion warping
def limb_chain(skeleton, joint: int) -> list[int]:
    """The joints whose rotations move ``joint``: its ancestors up to a branch point.

    Walks up from the parent of ``joint`` and stops after the first joint
    whose own parent has several children (the hip, the clavicle); the root
    is never part of a chain (the root moves as a separate layer).

    Parameters
    ----------
    skeleton : Skeleton
    joint : int

    Returns
    -------
    list of int
        From the parent of ``joint`` upwards.
    """
    parents = skeleton.parents
    children = skeleton.child_lists()
    chain = []
    q = parents[joint]
    while q > 0:
        chain.append(int(q))
        if len(children[parents[q]]) > 1:
            break
        q = parents[q]
    return chain


def _descendant_mask(skeleton, joints, dofs) -> np.ndarray:
    """(len(joints), len(dofs)) bool: does rotating dof move joint?"""
    parents = skeleton.parents
    out = np.zeros((len(joints), len(dofs)), dtype=bool)
    for a, j in enumerate(joints):
        anc = set()
        q = parents[j]
        while q >= 0:
            anc.add(int(q))
            q = parents[q]
        for b, d in enumerate(dofs):
            out[a, b] = d in anc
    return out


def _offset_pose(motion: Motion, base_rot: np.ndarray, base_tr: np.ndarray, dofs: list[int],
                 offsets: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward kinematics of a batch of poses with IK offsets applied.

    Parameters
    ----------
    motion : Motion
        Supplies the skeleton and the frame time.
    base_rot : (K, J, 3, 3) float
    base_tr : (K, J, 3) float
    dofs : list of int
        Q joints.
    offsets : (K, Q, 3, 3) float
        Local rotation offsets ``O_q``, right-multiplied: ``R_q O_q``.
    d : (K, 3) float
        Root translation offset.

    Returns
    -------
    G : (K, J, 3, 3) float
        Global rotations.
    P : (K, J, 3) float
        Global positions.
    """
    rot = base_rot.copy()
    rot[:, dofs] = base_rot[:, dofs] @ offsets
    tr = base_tr.copy()
    tr[:, 0] += d
    return Motion(motion.skeleton, rot, tr, motion.frame_time).global_transforms()


def _ik_jacobian(G: np.ndarray, P: np.ndarray, joints: np.ndarray, dofs: list[int],
                 moves: np.ndarray, use_root_translation: bool) -> np.ndarray:
    """Exact Jacobian of the constrained positions in the IK unknowns.

    A right-multiplied increment ``exp(w)`` of DOF joint ``q`` moves joint
    ``c`` by ``dp_c / dw_i = (G_q e_i) x (p_c - p_q)``; the root translation
    moves every joint by the identity.

    Parameters
    ----------
    G : (K, J, 3, 3) float
    P : (K, J, 3) float
    joints : (C,) int
    dofs : list of int
        Q joints.
    moves : (C, Q) bool
        :func:`_descendant_mask`.
    use_root_translation : bool

    Returns
    -------
    (K, 3 C, n) float
        ``n = 3 Q`` (+ 3 with the root translation).
    """
    K, C, Q = len(G), len(joints), len(dofs)
    n = 3 * Q + (3 if use_root_translation else 0)
    Jac = np.zeros((K, C, 3, n))
    axes = G[:, dofs]                                 # (K, Q, 3, 3): columns are axes
    lever = P[:, joints][:, :, None, :] - P[:, dofs][:, None, :, :]   # (K, C, Q, 3)
    # (G e_i) x lever for i = 0..2 -> (K, C, Q, i, 3)
    cross = np.cross(np.swapaxes(axes, 2, 3)[:, None], lever[:, :, :, None, :])
    cross = cross * moves[None, :, :, None, None]
    Jac[..., :3 * Q] = np.transpose(cross, (0, 1, 4, 2, 3)).reshape(K, C, 3, 3 * Q)
    if use_root_translation:
        Jac[..., 3 * Q:] = np.eye(3)
    return Jac.reshape(K, 3 * C, n)


def _damped_step(Jm: np.ndarray, err: np.ndarray, num_dofs: int, damping: float,
                 use_root_translation: bool) -> np.ndarray:
    """One Levenberg-damped Gauss-Newton step per frame.

    Parameters
    ----------
    Jm : (K, 3 C, n) float
        :func:`_ik_jacobian`.
    err : (K, C, 3) float
        Targets minus positions.
    num_dofs : int
        Q.
    damping : float
        In units of length for the rotations; the root translation is damped by 1.
    use_root_translation : bool

    Returns
    -------
    step : (K, n) float
        Rotation-vector increments ``(K, 3 Q)`` then the root translation's.
    """
    K, _, n = Jm.shape
    e = err.reshape(K, -1)
    lam = np.full(n, damping ** 2)
    if use_root_translation:
        lam[3 * num_dofs:] = 1.0
    A = np.einsum("kri,krj->kij", Jm, Jm) + np.diag(lam)
    return np.linalg.solve(A, np.einsum("kri,kr->ki", Jm, e)[..., None])[..., 0]


def _orientation_locks(motion: Motion, base_rot: np.ndarray, base_tr: np.ndarray,
                       G: np.ndarray, joints: np.ndarray, dofs: list[int]):
    """Local offsets that keep the constrained joints' global rotation (foot / hand IK).

    Parameters
    ----------
    motion : Motion
    base_rot : (K, J, 3, 3) float
    base_tr : (K, J, 3) float
        The pose before IK.
    G : (K, J, 3, 3) float
        Global rotations after IK.
    joints : (C,) int
    dofs : list of int

    Returns
    -------
    locks : list of int
        Constrained joints that are neither End Sites nor DOFs.
    lock_offsets : (K, len(locks), 3) float
        Their local rotation-vector offsets that undo the chain's turn.
    """
    sk = motion.skeleton
    G0 = Motion(sk, base_rot, base_tr, motion.frame_time).global_transforms()[0]
    # the root has no parent to undo a turn against (and a translation-only IK turns nothing)
    locks = [int(c) for c in joints
             if not sk.end_site[c] and int(c) not in dofs and sk.parents[c] >= 0]
    lock_offsets = np.zeros((len(base_rot), len(locks), 3))
    for i, c in enumerate(locks):
        Gp = G[:, sk.parents[c]]
        Oc = np.swapaxes(base_rot[:, c], 1, 2) @ np.swapaxes(Gp, 1, 2) @ G0[:, c]
        lock_offsets[:, i] = matrix_to_rotvec(Oc)
    return locks, lock_offsets


def solve_ik(motion: Motion, frames: np.ndarray, joints: np.ndarray, targets: np.ndarray,
             dofs: list[int], use_root_translation: bool, iterations: int = 40,
             damping: float = 0.5):
    """Damped least-squares IK, batched over frames.

    Each DOF joint ``q`` gets a local rotation offset ``O_q`` (its rotation
    becomes ``R_q O_q``); optionally the root gets a translation offset ``d``.
    Gauss-Newton with Levenberg damping (:func:`_damped_step`), exact
    Jacobian of right-multiplied rotation increments (:func:`_ik_jacobian`).

    Parameters
    ----------
    motion : Motion
        The pose to start from (after the root layer).
    frames : (K,) int
        Frames of ``motion`` to solve.
    joints : (C,) int
        Constrained joints (the same set at every frame of the batch).
    targets : (K, C, 3) float
    dofs : list of int
        Joints whose rotation may change (the union of the limb chains).
    use_root_translation : bool
    iterations : int
    damping : float
        Levenberg damping, in units of length (rotations are in radians).

    Returns
    -------
    offsets : (K, Q, 3) float
        Rotation-vector offsets of the DOF joints (local, right-multiplied).
    root_offset : (K, 3) float
    residual : (K,) float
        Largest remaining distance to a target.
    locks : list of int
        Constrained joints (not End Sites, not DOFs) whose global rotation is
        kept, as animation packages' foot/hand IK does.
    lock_offsets : (K, len(locks), 3) float
        Their local rotation-vector offsets that undo the chain's turn.
    """
    sk = motion.skeleton
    K, Q = len(frames), len(dofs)
    offsets = np.broadcast_to(np.eye(3), (K, Q, 3, 3)).copy()
    d = np.zeros((K, 3))
    base_rot = motion.rotations[frames].copy()
    base_tr = motion.translations[frames].copy()
    moves = _descendant_mask(sk, joints, dofs)          # (C, Q)
    for _ in range(iterations):
        G, P = _offset_pose(motion, base_rot, base_tr, dofs, offsets, d)
        err = targets - P[:, joints]                      # (K, C, 3)
        if np.abs(err).max() < 1e-9 * sk.height():
            break
        Jm = _ik_jacobian(G, P, joints, dofs, moves, use_root_translation)
        step = _damped_step(Jm, err, Q, damping, use_root_translation)
        offsets = offsets @ rotvec_to_matrix(step[:, :3 * Q].reshape(K, Q, 3))
        if use_root_translation:
            d = d + step[:, 3 * Q:]
    G, P = _offset_pose(motion, base_rot, base_tr, dofs, offsets, d)
    residual = np.linalg.norm(targets - P[:, joints], axis=2).max(axis=1)
    locks, lock_offsets = _orientation_locks(motion, base_rot, base_tr, G, joints, dofs)
    return matrix_to_rotvec(offsets), d, residual, locks, lock_offsets


def windowed_displacement(key_frames: np.ndarray, key_values: np.ndarray, first: int, last: int,
                          window: float) -> np.ndarray:
    """A smooth displacement curve through keys, easing to zero over ``window`` frames.

    Witkin and Popovic's displacement curve: it interpolates the keyed
    displacements and falls back to zero within ``window`` frames of the
    keys (zero keys are inserted ``window`` frames outside the keyed span
    and inside gaps longer than ``2 window``). Interpolation is monotone
    piecewise-cubic (PCHIP: C1, no overshoot) per component. Beyond the
    first/last key that cannot ease to zero inside ``[first, last]`` the
    key value is held.

    Parameters
    ----------
    key_frames : (K,) int, sorted, unique
    key_values : (K, D) float
    first, last : int
        Frame range to evaluate.
    window : float
        Frames.

    Returns
    -------
    curve : (last - first + 1, D) float
    """
    frames = list(np.asarray(key_frames, dtype=float))
    values = list(np.asarray(key_values, dtype=float))
    zero = np.zeros(np.asarray(key_values).shape[1])
    kf, kv = [], []
    if frames[0] - window >= first:
        kf.append(frames[0] - window)
        kv.append(zero)
    for i, (f, v) in enumerate(zip(frames, values)):
        kf.append(f)
        kv.append(v)
        if i + 1 < len(frames) and frames[i + 1] - f > 2 * window:
            kf += [f + window, frames[i + 1] - window]
            kv += [zero, zero]
    if frames[-1] + window <= last:
        kf.append(frames[-1] + window)
        kv.append(zero)
    t = np.arange(first, last + 1, dtype=float)
    kf = np.array(kf)
    kv = np.array(kv)
    if len(kf) == 1:
        return np.broadcast_to(kv[0], (len(t), kv.shape[1])).copy()
    curve = PchipInterpolator(kf, kv, axis=0, extrapolate=False)(np.clip(t, kf[0], kf[-1]))
    return curve


def _root_pivot(spec: EditSpec, P: np.ndarray, skeleton) -> np.ndarray:
    """Fixed pivot of the root layer: the first ``rotate`` pivot, else the chunk's mid root.

    Parameters
    ----------
    spec : EditSpec
    P : (F, J, 3) float
        Original positions.
    skeleton : Skeleton

    Returns
    -------
    (3,) float
    """
    for c in spec.constraints:
        if isinstance(c, Rotate):
            return c.pivot_point(P[c.frames[0]], skeleton)
    return P[(spec.frames[0] + spec.frames[1]) // 2, 0].copy()


def _whole_frames(spec: EditSpec) -> list[int]:
    """Sorted frames under a whole-frame constraint (``joint`` absent)."""
    return sorted({f for c in spec.constraints if c.joint is None
                   for f in range(c.frames[0], c.frames[1] + 1)})


def _root_layer(motion: Motion, spec: EditSpec, P: np.ndarray, edges, graph_frames,
                whole_frames: list[int], pads: list[int], window: float) -> Motion:
    """The root layer of :func:`motion_warping`: a blended rigid displacement of the root.

    Each whole-frame constraint keys the rigid motion it asks for
    (:func:`motionlap.toolkit.edits.edge_transform`), as ``p' = exp(r) (p - c) + c + t``
    about the fixed pivot ``c`` of :func:`_root_pivot`; an unpinned chunk
    edge keys the identity at the held neighbour (``pads``). ``r`` and ``t``
    are blended over ``graph_frames`` with :func:`windowed_displacement`;
    the frames beyond a pinned edge follow that edge rigidly.

    Parameters
    ----------
    motion : Motion
    spec : EditSpec
    P : (F, J, 3) float
        Original positions.
    edges : (edge or None, edge or None)
        From :func:`motionlap.toolkit.edits.chunk_layout`.
    graph_frames : (int, int)
        ``(g0, g1)``, from :func:`motionlap.toolkit.edits.chunk_layout`.
    whole_frames : list of int
        :func:`_whole_frames`.
    pads : list of int
        Held neighbours of unpinned edges.
    window : float
        Frames.

    Returns
    -------
    Motion
        Root rotation and translation edited (new arrays); the other joints as ``motion``.
    """
    sk = motion.skeleton
    F = motion.num_frames
    a, b = spec.frames
    g0, g1 = graph_frames
    rot = motion.rotations.copy()
    tr = motion.translations.copy()
    pivot = _root_pivot(spec, P, sk)
    root_keys, root_vals = [], []
    for f in sorted(set(whole_frames) | set(pads)):
        edge = edge_transform(spec, f, P, sk) if f in whole_frames else (np.eye(3), np.zeros(3))
        R, t = edge
        # p' = R p + t = R (p - c) + c + (t + R c - c)
        root_keys.append(f)
        root_vals.append(np.concatenate([matrix_to_rotvec(R), t + R @ pivot - pivot]))
    frames = np.arange(g0, g1 + 1)
    if root_keys:
        curve = windowed_displacement(np.array(root_keys), np.array(root_vals), g0, g1, window)
        Rd = rotvec_to_matrix(curve[:, :3])
        rot[frames, 0] = Rd @ rot[frames, 0]
        tr[frames, 0] = np.einsum("fab,fb->fa", Rd, tr[frames, 0] - pivot) + pivot + curve[:, 3:]
        for edge, rest in ((edges[0], np.arange(0, a)), (edges[1], np.arange(b + 1, F))):
            if edge is None or not len(rest):
                continue
            R, t = edge
            rot[rest, 0] = R @ rot[rest, 0]
            tr[rest, 0] = tr[rest, 0] @ R.T + t
    return Motion(sk, rot, tr, motion.frame_time, motion.source_channels)


def _ik_targets(spec: EditSpec, P: np.ndarray) -> dict[int, dict[int, np.ndarray]]:
    """Where the joint constraints want their joints: ``{frame: {joint: (3,) target}}``.

    ``fixed`` keeps the original position ``P[f, j]``, ``offset`` adds its
    vector to it, ``position`` is its vector.
    """
    per_frame: dict[int, dict[int, np.ndarray]] = {}
    for c in spec.constraints:
        if c.joint is None:
            continue
        for f in range(c.frames[0], c.frames[1] + 1):
            t = np.asarray(c.targets(P[f, c.joint][None], None)[0][0], dtype=np.float64)
            per_frame.setdefault(f, {})[c.joint] = t
    return per_frame


def _ik_keys(layered: Motion, per_frame: dict[int, dict[int, np.ndarray]],
             chains: dict[int, list[int]], all_dofs: list[int],
             reach_tolerance: float) -> dict[int, dict[int, np.ndarray]]:
    """The IK layer's keys: IK at every constrained frame, batched by constrained-joint set.

    The limb chains are solved first; frames still farther than
    ``reach_tolerance`` x height from a target are solved again with the
    root translation as a DOF.

    Parameters
    ----------
    layered : Motion
        After the root layer.
    per_frame : dict frame -> {joint: (3,) target}
        :func:`_ik_targets`.
    chains : dict joint -> list of int
        :func:`limb_chain` of every constrained joint.
    all_dofs : list of int
        The union of the chains.
    reach_tolerance : float

    Returns
    -------
    dict channel -> {frame: (3,) float}
        Channel: a joint (its local rotation-vector offset) or ``-1`` (the
        root translation offset).
    """
    height = layered.skeleton.height()
    keys: dict[int, dict[int, np.ndarray]] = {q: {} for q in all_dofs}
    keys[-1] = {}
    signatures: dict[tuple, list[int]] = {}
    for f, tg in per_frame.items():
        signatures.setdefault(tuple(sorted(tg)), []).append(f)
    for sig, fs in signatures.items():
        fs = np.array(sorted(fs))
        joints = np.array(sig)
        targets = np.array([[per_frame[f][j] for j in sig] for f in fs])
        dofs = sorted({q for j in sig for q in chains[j]})
        if dofs:
            off, d, res, locks, lock_off = solve_ik(layered, fs, joints, targets, dofs, False)
            far = res > reach_tolerance * height
        else:   # the root itself: only its translation can move it
            off, d, locks, lock_off = np.zeros((len(fs), 0, 3)), np.zeros((len(fs), 3)), [], \
                np.zeros((len(fs), 0, 3))
            far = np.ones(len(fs), dtype=bool)
        if far.any():
            off2, d2, _, _, lock2 = solve_ik(layered, fs[far], joints, targets[far], dofs, True)
            off[far], d[far], lock_off[far] = off2, d2, lock2
        for i, f in enumerate(fs):
            for k, q in enumerate(dofs):
                keys[q][int(f)] = off[i, k]
            for k, q in enumerate(locks):
                keys.setdefault(q, {})[int(f)] = lock_off[i, k]
            keys[-1][int(f)] = d[i]
    return keys


def _blend_ik_keys(layered: Motion, keys: dict[int, dict[int, np.ndarray]], graph_frames,
                   window: float) -> Motion:
    """Blend every IK channel's keys in time and apply them on top of the root layer.

    Parameters
    ----------
    layered : Motion
        After the root layer.
    keys : dict channel -> {frame: (3,) float}
        :func:`_ik_keys`, with the zero keys added.
    graph_frames : (int, int)
        ``(g0, g1)``: the frames the curves cover.
    window : float

    Returns
    -------
    Motion
    """
    g0, g1 = graph_frames
    frames = np.arange(g0, g1 + 1)
    rot, tr = layered.rotations, layered.translations
    ik_rot = rot.copy()
    ik_tr = tr.copy()
    for q, kd in keys.items():
        if not kd:
            continue
        kf = np.array(sorted(kd))
        curve = windowed_displacement(kf, np.array([kd[f] for f in kf]), g0, g1, window)
        if q < 0:
            ik_tr[frames, 0] += curve
        else:
            ik_rot[frames, q] = rot[frames, q] @ rotvec_to_matrix(curve)
    return Motion(layered.skeleton, ik_rot, ik_tr, layered.frame_time, layered.source_channels)


def _root_motion(original: Motion, layered: Motion, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """The rigid motion ``x -> R x + t`` the root layer gives the body at ``frame``."""
    R = layered.rotations[frame, 0] @ original.rotations[frame, 0].T
    return R, layered.translations[frame, 0] - R @ original.translations[frame, 0]


def plant_targets(original: Motion, layered: Motion, P: np.ndarray, contacts: Contacts,
                  sides: list[str], spec: EditSpec) -> dict[int, dict[int, np.ndarray]]:
    """Where the planted-foot IK holds the unedited feet: ``{frame: {joint: (3,) target}}``.

    Every contact run (per foot joint, :class:`motionlap.toolkit.contacts.Contacts`) of a
    foot in ``sides``, clipped to the chunk, is held at its original place
    moved by the root layer's rigid motion at the middle frame of its stance
    (the overlapping runs of one foot, :func:`motionlap.toolkit.keeping.stances`), or at
    the first frame of the stance that a whole-frame constraint pins: one
    motion per stance, so the planted joints do not slide, nor pull apart,
    even where the root layer turns the body (a turn). Frames a whole-frame
    constraint pins and frames where the user constrains that joint are left
    to the edit.

    Parameters
    ----------
    original : Motion
    layered : Motion
        After the root layer (:func:`_root_layer`); the IK layer's root
        offsets (a reach) do not carry the planted feet.
    P : (F, J, 3) float
        Original positions.
    contacts : Contacts
        Detected on the whole original clip.
    sides : list of str
        The unedited feet (``"left"``, ``"right"``).
    spec : EditSpec

    Returns
    -------
    dict frame -> {joint: (3,) float}
    """
    pinned = set(_whole_frames(spec))
    user = {(f, c.joint) for c in spec.constraints if c.joint is not None
            for f in range(c.frames[0], c.frames[1] + 1)}
    per_frame: dict[int, dict[int, np.ndarray]] = {}
    for side, first, last, members in stances(runs_to_keep(contacts, spec.frames),
                                              contacts.sides):
        if side not in sides:
            continue
        # one motion per stance: the heel's and the toe's targets stay a foot apart; a
        # stance through a pinned frame goes where that frame is put (no step at its edge)
        inside = [f for f in sorted(pinned) if first <= f <= last]
        R, t = _root_motion(original, layered, inside[0] if inside else (first + last) // 2)
        for i, s, e in members:
            j = int(contacts.joints[i])
            for f in range(s, e + 1):
                if f not in pinned and (f, j) not in user:
                    per_frame.setdefault(f, {})[j] = R @ P[f, j] + t
    return per_frame


def plant_feet(warped: Motion, targets: dict[int, dict[int, np.ndarray]], graph_frames,
               zero_frames, blend: float, reach_tolerance: float = 1e-3) -> Motion:
    """The planted-foot IK layer: the legs bent so the planted joints sit on their targets.

    IK (:func:`solve_ik`) on the leg chain of every planted joint
    (:func:`limb_chain`: ankle, toe and toe tip each bring their own chain up
    to the hip) at its contact frames, batched by which joints are planted
    together, with the root translation as a DOF only at frames the legs
    cannot reach (as footskate cleanup moves the root); ``targets`` also
    carries the user's joint targets of those frames, so a moved root keeps
    them. The offsets are keyed at the contact frames and eased to zero over
    ``blend`` frames outside them (:func:`windowed_displacement`), and zero at
    ``zero_frames`` (whole-frame constraints, held chunk neighbours).

    Parameters
    ----------
    warped : Motion
        After the root and IK layers.
    targets : dict frame -> {joint: (3,) float}
        :func:`plant_targets`.
    graph_frames : (int, int)
    zero_frames : iterable of int
    blend : float
        Frames.
    reach_tolerance : float
        As :func:`motion_warping`.

    Returns
    -------
    Motion
    """
    if not targets:
        return warped
    sk = warped.skeleton
    chains = {j: limb_chain(sk, j) for fr in targets.values() for j in fr}
    all_dofs = sorted({q for ch in chains.values() for q in ch})
    keys = _ik_keys(warped, targets, chains, all_dofs, reach_tolerance)
    for f in zero_frames:
        for q in keys:
            keys[q].setdefault(f, np.zeros(3))
    return _blend_ik_keys(warped, keys, graph_frames, blend)


def motion_warping(motion: Motion, spec: EditSpec, window: float,
                   positions: np.ndarray | None = None, reach_tolerance: float = 1e-3,
                   contacts: Contacts | None = None, plant: bool = True, up: str = "+Y"):
    """Displacement mapping (Witkin and Popovic 1995) of an EDITS.json edit.

    Three layers, as in an animation package:

    1. **root layer** (:func:`_root_layer`): each whole-frame constraint
       (``fixed``, ``rotate``, an all-joint ``offset``) keys a rigid
       displacement of the root, ``p' = exp(r) (p - c) + c + t`` about a
       fixed pivot ``c`` (:func:`_root_pivot`); ``r`` and ``t`` are blended
       in time with :func:`windowed_displacement`;
    2. **IK layer** (:func:`_ik_keys`, :func:`_blend_ik_keys`): at every
       frame with joint constraints, damped least-squares IK
       (:func:`solve_ik`) on the limb chains of the constrained joints
       (:func:`limb_chain`); the root translation is added as a DOF only at
       frames the limbs cannot reach (residual above ``reach_tolerance`` x
       height) and is the only DOF of a constraint on the root itself; the
       constrained joint itself keeps its global orientation
       (foot/hand IK: a moved foot stays flat). Each chain is keyed at the
       frames where its joint is constrained, the root translation at every
       constrained frame; the rotation-vector offsets are blended in time
       with the same window;
    3. **planted feet** (``plant``; :func:`plant_targets`, :func:`plant_feet`):
       the feet no constraint moves are held at their contacts (detected on
       the original) by IK on their legs, eased over :data:`PLANT_BLEND_S`.

    Whole-frame constraints key zero on every IK channel; unpinned chunk
    edges key zero on everything at the neighbouring frame (the chunk stays
    continuous with the untouched rest, :func:`motionlap.toolkit.edits.chunk_layout`);
    beyond a pinned edge the root layer holds its last displacement (the
    frames beyond follow the edge rigidly, as :func:`motionlap.toolkit.edits.apply_edits`
    does).

    Parameters
    ----------
    motion : Motion
    spec : EditSpec
    window : float
        Blend window in frames (the baseline's one parameter).
    positions : (F, J, 3) float, optional
        ``motion.positions()``.
    reach_tolerance : float
    contacts : Contacts, optional
        Detected on the whole original clip (default
        :func:`motionlap.toolkit.contacts.detect_contacts`); the same as ours.
    plant : bool
        Run the planted-foot layer.
    up : str
        The up axis (contact detection).

    Returns
    -------
    edited : Motion
        Rotations and root translation edited; offsets (bone lengths) untouched.
    positions : (F, J, 3) float
        Its forward kinematics.
    """
    sk = motion.skeleton
    P = motion.positions() if positions is None else positions
    a, b = spec.frames
    edges, graph_frames = chunk_layout(spec, P, sk)
    pads = [f for f in graph_frames if not a <= f <= b]
    whole_frames = _whole_frames(spec)
    layered = _root_layer(motion, spec, P, edges, graph_frames, whole_frames, pads, window)
    per_frame = _ik_targets(spec, P)
    edited = layered
    if per_frame:
        chains = {j: limb_chain(sk, j) for fr in per_frame.values() for j in fr}
        all_dofs = sorted({q for ch in chains.values() for q in ch})
        keys = _ik_keys(layered, per_frame, chains, all_dofs, reach_tolerance)
        for f in set(whole_frames) | set(pads):
            for q in keys:
                keys[q][f] = np.zeros(3)
        edited = _blend_ik_keys(layered, keys, graph_frames, window)
    if plant:
        if contacts is None:
            contacts = detect_contacts(P, sk, motion.frame_time, up)
        targets = plant_targets(motion, layered, P, contacts, unedited_feet(spec, sk), spec)
        for f, tg in targets.items():   # what the IK layer reached there stays reached
            tg.update(per_frame.get(f, {}))
        blend = max(PLANT_BLEND_S / motion.frame_time, 1.0)
        edited = plant_feet(edited, targets, graph_frames, set(whole_frames) | set(pads), blend,
                            reach_tolerance)
    return edited, edited.positions()
