"""Baselines that the 3D+t motion Laplacian is compared with (issue 6).

* :func:`motion_warping`: displacement mapping (Witkin and Popovic 1995), the
  way animation packages edit mocap with IK on layers: damped least-squares
  IK at the constrained frames, the joint-angle displacements keyed there and
  blended smoothly over a time window, forward kinematics to positions (bone
  lengths exact by construction).
* :class:`PerFrameSpatialEditor`: a per-frame spatial Laplacian with a
  temporal smoothness term (the approach Le Naour et al. 2013, sec. 2,
  contrast themselves with: Ho, Komura and Tai 2010): the Laplacian of each
  frame's skeleton graph, no temporal edges, plus
  ``lambda^2 sum_k |(v_{k+1} - v_k) - (v0_{k+1} - v0_k)|^2``; rotations and
  bone lengths by the same machinery as ours (slerped ``T_k``, the
  dual-corrected alternation of Algorithm 1).
* :func:`apply_edits_with`: :func:`toolkit.edits.apply_edits` with the
  editor class as a parameter (same chunk handling, same constraint rows).

The uniform-weight and no-rotation-control baselines are our solver with
``SolverSettings(uniform=True)`` and ``rotation="none"``.

numpy + scipy only.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.interpolate import PchipInterpolator

from toolkit.edits import EditOutcome, EditSession, EditSpec, edge_transform
from toolkit.graph import difference_operator, laplacian
from toolkit.rotations import matrix_to_quat
from toolkit.skeleton import Motion
from toolkit.solver import MotionLaplacianEditor, SolverSettings


# ------------------------------------------------------------------ per-frame spatial Laplacian
class PerFrameSpatialEditor(MotionLaplacianEditor):
    """Per-frame spatial Laplacian plus temporal smoothing (Ho et al. 2010 style).

    The least-squares system is ours (paper eq. 10) with the Laplacian of the
    3D+t graph replaced by the block-diagonal Laplacian of the per-frame
    skeleton graphs (no temporal edges, uniform weights) and with extra rows
    ``lambda (v_{i,k+1} - v_{i,k}) = lambda (v0_{i,k+1} - v0_{i,k})`` that
    keep the frame-to-frame displacement of every vertex (a smoothness term
    on the edit's displacement field). Rotation control and the bone-length
    alternation are inherited unchanged.

    Parameters
    ----------
    skeleton, positions, settings, bone_lengths, distances
        As :class:`toolkit.solver.MotionLaplacianEditor`; ``positions`` is
        (F, J, 3).
    smoothness : float
        ``lambda``, the weight of the temporal smoothness rows.
    """

    def __init__(self, skeleton, positions, settings: SolverSettings | None = None,
                 bone_lengths=None, distances=None, smoothness: float = 1.0):
        super().__init__(skeleton, positions, settings, bone_lengths=bone_lengths,
                         distances=distances)
        import time

        t0 = time.perf_counter()
        F, Jg, n = self.num_frames, self.Jg, self.n
        self.smoothness = float(smoothness)
        spatial = (np.arange(F)[:, None, None] * Jg + self.graph.bones[None]).reshape(-1, 2)
        self.L = laplacian(spatial, np.ones(len(spatial)), n)
        self.delta = np.asarray(self.L @ self.original)
        a = np.arange((F - 1) * Jg)
        self.temporal_difference = difference_operator(np.stack([a, a + Jg], axis=1), n)
        self.temporal_target = np.asarray(self.temporal_difference @ self.original)
        s = self.settings
        stacked = sp.vstack([s.laplacian_weight * self.L, s.distance_weight * self.D,
                             self.smoothness * self.temporal_difference]).tocsr()
        self._A0 = sp.csr_matrix(stacked.T @ stacked)
        self._band0 = None
        self._smooth_rhs = self.smoothness ** 2 * np.asarray(
            self.temporal_difference.T @ self.temporal_target)
        self.build_s += time.perf_counter() - t0

    def _laplacian_rhs(self, T):
        rhs, Td = super()._laplacian_rhs(T)
        return rhs + self._smooth_rhs, Td

    def energy(self, V, Td, gamma) -> float:
        """Our energy (eq. 9 with the per-frame Laplacian) plus the smoothness term."""
        r = self.temporal_difference @ V - self.temporal_target
        return super().energy(V, Td, gamma) + self.smoothness ** 2 * float(np.sum(r * r))


def apply_edits_with(editor_factory, motion: Motion, spec: EditSpec,
                     positions: np.ndarray | None = None,
                     track_energy: bool = False) -> EditOutcome:
    """:func:`toolkit.edits.apply_edits` with another editor (same chunk rules).

    Parameters
    ----------
    editor_factory : callable (skeleton, positions, settings, distances) -> editor
    motion : Motion
    spec : EditSpec
    positions : (F, J, 3) float, optional
    track_energy : bool
        Record the energy per iteration (paper Fig. 5).

    Returns
    -------
    EditOutcome
    """
    return EditSession(motion, spec, positions, editor_factory).solve(track_energy)


def rotvec_to_matrix(r: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation vectors (..., 3) (radians) to matrices (..., 3, 3)."""
    r = np.asarray(r, dtype=np.float64)
    theta = np.linalg.norm(r, axis=-1)[..., None, None]
    small = theta < 1e-12
    k = r / np.where(small[..., 0], 1.0, theta[..., 0])
    K = np.zeros(r.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = k[..., 2], -k[..., 1], k[..., 0]
    R = np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * (K @ K)
    return np.where(small, np.eye(3), R)


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) to rotation vectors (..., 3), angle in [0, pi]."""
    q = matrix_to_quat(R)
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2 * np.arctan2(s, q[..., 0])
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return q[..., 1:] * scale[..., None]


def limb_chain(skeleton, joint: int) -> list[int]:
    """The joints whose rotations move ``joint``: its ancestors up to a branch point.

    Walks up from the parent of ``joint`` and stops after the first joint
    whose own parent has several children (the hip, the clavicle); the root
    is never part of a chain (the root moves as a separate layer).
    """
    parents = skeleton.parents
    n_children = np.bincount(parents[1:], minlength=skeleton.num_joints)
    chain = []
    q = parents[joint]
    while q > 0:
        chain.append(int(q))
        if n_children[parents[q]] > 1:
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


def solve_ik(motion: Motion, frames: np.ndarray, joints: np.ndarray, targets: np.ndarray,
             dofs: list[int], use_root_translation: bool, iterations: int = 40,
             damping: float = 0.5):
    """Damped least-squares IK, batched over frames.

    Each DOF joint ``q`` gets a local rotation offset ``O_q`` (its rotation
    becomes ``R_q O_q``); optionally the root gets a translation offset ``d``.
    Gauss-Newton with Levenberg damping, exact Jacobian of right-multiplied
    rotation increments: ``dp_c / dw = (G_q e_i) x (p_c - p_q)``.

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
    K, C, Q = len(frames), len(joints), len(dofs)
    O = np.broadcast_to(np.eye(3), (K, Q, 3, 3)).copy()
    d = np.zeros((K, 3))
    base_rot = motion.rotations[frames].copy()
    base_tr = motion.translations[frames].copy()
    moves = _descendant_mask(sk, joints, dofs)          # (C, Q)
    n = 3 * Q + (3 if use_root_translation else 0)
    for _ in range(iterations):
        rot = base_rot.copy()
        rot[:, dofs] = base_rot[:, dofs] @ O
        tr = base_tr.copy()
        tr[:, 0] += d
        G, P = Motion(sk, rot, tr, motion.frame_time).global_transforms()
        err = targets - P[:, joints]                      # (K, C, 3)
        if np.abs(err).max() < 1e-9 * sk.height():
            break
        Jac = np.zeros((K, C, 3, n))
        axes = G[:, dofs]                                 # (K, Q, 3, 3): columns are axes
        lever = P[:, joints][:, :, None, :] - P[:, dofs][:, None, :, :]   # (K, C, Q, 3)
        # (G e_i) x lever for i = 0..2 -> (K, C, Q, i, 3)
        cross = np.cross(np.swapaxes(axes, 2, 3)[:, None], lever[:, :, :, None, :])
        cross = cross * moves[None, :, :, None, None]
        Jac[..., :3 * Q] = np.transpose(cross, (0, 1, 4, 2, 3)).reshape(K, C, 3, 3 * Q)
        if use_root_translation:
            Jac[..., 3 * Q:] = np.eye(3)
        Jm = Jac.reshape(K, 3 * C, n)
        e = err.reshape(K, 3 * C)
        lam = np.full(n, damping ** 2)
        if use_root_translation:
            lam[3 * Q:] = 1.0
        A = np.einsum("kri,krj->kij", Jm, Jm) + np.diag(lam)
        step = np.linalg.solve(A, np.einsum("kri,kr->ki", Jm, e)[..., None])[..., 0]
        O = O @ rotvec_to_matrix(step[:, :3 * Q].reshape(K, Q, 3))
        if use_root_translation:
            d = d + step[:, 3 * Q:]
    rot = base_rot.copy()
    rot[:, dofs] = base_rot[:, dofs] @ O
    tr = base_tr.copy()
    tr[:, 0] += d
    G, P = Motion(sk, rot, tr, motion.frame_time).global_transforms()
    residual = np.linalg.norm(targets - P[:, joints], axis=2).max(axis=1)
    # orientation lock (foot / hand IK): the constrained joints keep their global rotation
    G0 = Motion(sk, base_rot, base_tr, motion.frame_time).global_transforms()[0]
    locks = [int(c) for c in joints if not sk.end_site[c] and int(c) not in dofs]
    lock_offsets = np.zeros((K, len(locks), 3))
    for i, c in enumerate(locks):
        Gp = G[:, sk.parents[c]]
        Oc = np.swapaxes(base_rot[:, c], 1, 2) @ np.swapaxes(Gp, 1, 2) @ G0[:, c]
        lock_offsets[:, i] = matrix_to_rotvec(Oc)
    return matrix_to_rotvec(O), d, residual, locks, lock_offsets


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
    """Fixed pivot of the root layer: the first ``rotate`` pivot, else the chunk's mid root."""
    for c in spec.constraints:
        if c.kind == "rotate":
            f = c.frames[0]
            return P[f, skeleton.index(c.pivot)] if isinstance(c.pivot, str) else \
                np.asarray(c.pivot, dtype=np.float64)
    return P[(spec.frames[0] + spec.frames[1]) // 2, 0].copy()


def motion_warping(motion: Motion, spec: EditSpec, window: float,
                   positions: np.ndarray | None = None, reach_tolerance: float = 1e-3):
    """Displacement mapping (Witkin and Popovic 1995) of an EDITS.json edit.

    Two layers, as in an animation package:

    1. **root layer**: each whole-frame constraint (``fixed``, ``rotate``,
       an all-joint ``offset``) keys a rigid displacement of the root,
       ``p' = exp(r) (p - c) + c + t`` about a fixed pivot ``c``
       (:func:`_root_pivot`); ``r`` and ``t`` are blended in time with
       :func:`windowed_displacement`;
    2. **IK layer**: at every frame with joint constraints, damped
       least-squares IK (:func:`solve_ik`) on the limb chains of the
       constrained joints (:func:`limb_chain`); the root translation is added
       as a DOF only at frames the limbs cannot reach (residual above
       ``reach_tolerance`` x height); the constrained joint itself keeps its
       global orientation (foot/hand IK: a moved foot stays flat). Each chain is keyed at the frames where
       its joint is constrained, the root translation at every constrained
       frame; the rotation-vector offsets are blended in time with the same
       window.

    Whole-frame constraints key zero on every IK channel; unpinned chunk
    edges key zero on everything at the neighbouring frame (the chunk stays
    continuous with the untouched rest); beyond a pinned edge the root layer
    holds its last displacement (the frames beyond follow the edge rigidly,
    as :func:`toolkit.edits.apply_edits` does).

    Parameters
    ----------
    motion : Motion
    spec : EditSpec
    window : float
        Blend window in frames (the baseline's one parameter).
    positions : (F, J, 3) float, optional
        ``motion.positions()``.
    reach_tolerance : float

    Returns
    -------
    edited : Motion
        Rotations and root translation edited; offsets (bone lengths) untouched.
    positions : (F, J, 3) float
        Its forward kinematics.
    """
    sk = motion.skeleton
    P = motion.positions() if positions is None else positions
    F = motion.num_frames
    a, b = spec.frames
    edge_a, edge_b = edge_transform(spec, a, P, sk), edge_transform(spec, b, P, sk)
    g0 = a if edge_a is not None else max(a - 1, 0)
    g1 = b if edge_b is not None else min(b + 1, F - 1)
    pads = [f for f in (g0, g1) if not a <= f <= b]
    rot = motion.rotations.copy()
    tr = motion.translations.copy()
    # ---- root layer
    pivot = _root_pivot(spec, P, sk)
    whole_frames = sorted({f for c in spec.constraints if c.joint is None
                           for f in range(c.frames[0], c.frames[1] + 1)})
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
        for edge, rest in ((edge_a, np.arange(0, a)), (edge_b, np.arange(b + 1, F))):
            if edge is None or not len(rest):
                continue
            R, t = edge
            rot[rest, 0] = R @ rot[rest, 0]
            tr[rest, 0] = tr[rest, 0] @ R.T + t
    layered = Motion(sk, rot, tr, motion.frame_time, motion.source_channels)
    # ---- IK layer: targets per frame, from the original motion
    per_frame: dict[int, dict[int, np.ndarray]] = {}
    for c in spec.constraints:
        if c.joint is None:
            continue
        for f in range(c.frames[0], c.frames[1] + 1):
            if c.kind == "fixed":
                t = P[f, c.joint]
            elif c.kind == "offset":
                t = P[f, c.joint] + c.vector
            else:
                t = np.asarray(c.vector, dtype=np.float64)
            per_frame.setdefault(f, {})[c.joint] = t
    chains = {j: limb_chain(sk, j) for fr in per_frame.values() for j in fr}
    all_dofs = sorted({q for ch in chains.values() for q in ch})
    if not all_dofs:
        return layered, layered.positions()
    # keys: channel (dof joint, or -1 = root translation) -> {frame: value}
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
        off, d, res, locks, lock_off = solve_ik(layered, fs, joints, targets, dofs, False)
        far = res > reach_tolerance * sk.height()
        if far.any():
            off2, d2, _, _, lock2 = solve_ik(layered, fs[far], joints, targets[far], dofs, True)
            off[far], d[far], lock_off[far] = off2, d2, lock2
        for i, f in enumerate(fs):
            for k, q in enumerate(dofs):
                keys[q][int(f)] = off[i, k]
            for k, q in enumerate(locks):
                keys.setdefault(q, {})[int(f)] = lock_off[i, k]
            keys[-1][int(f)] = d[i]
    for f in set(whole_frames) | set(pads):
        for q in keys:
            keys[q][f] = np.zeros(3)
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
    edited = Motion(sk, ik_rot, ik_tr, motion.frame_time, motion.source_channels)
    return edited, edited.positions()
