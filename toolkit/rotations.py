"""Rotations: Euler angles, matrices, quaternions, rotation vectors, Kabsch, swing.

Conventions (stated once for the whole package)
-----------------------------------------------
* Rotation matrices act on column vectors: ``v' = R @ v``.
* Euler angles are in **degrees** and **intrinsic**, in the order the BVH
  channels list them: channels ``Zrotation Yrotation Xrotation`` (order
  ``"ZYX"``) mean ``R = Rz(a) @ Ry(b) @ Rx(c)``.
* Quaternions are **scalar-first** ``(w, x, y, z)``, unit norm.
* Every function is vectorised over leading axes (``...``).
"""
from __future__ import annotations

import numpy as np

_AXIS = {"X": 0, "Y": 1, "Z": 2}


def axis_rotation(axis: str, degrees: np.ndarray) -> np.ndarray:
    """Rotation about one coordinate axis.

    Parameters
    ----------
    axis : {"X", "Y", "Z"}
    degrees : (...,) float

    Returns
    -------
    R : (..., 3, 3) float
    """
    t = np.radians(np.asarray(degrees, dtype=np.float64))
    c, s = np.cos(t), np.sin(t)
    R = np.zeros(t.shape + (3, 3))
    i = _AXIS[axis]
    j, k = (i + 1) % 3, (i + 2) % 3
    R[..., i, i] = 1.0
    R[..., j, j] = c
    R[..., k, k] = c
    R[..., j, k] = -s
    R[..., k, j] = s
    return R


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """Intrinsic Euler angles (degrees) to rotation matrices.

    Parameters
    ----------
    angles : (..., 3) float
        Angles in degrees, in the order of ``order``.
    order : str
        Three axis letters, e.g. ``"ZYX"`` for ``Rz @ Ry @ Rx``.

    Returns
    -------
    R : (..., 3, 3) float

    Examples
    --------
    >>> R = euler_to_matrix(np.array([90.0, 0.0, 0.0]), "ZYX")
    >>> np.round(R @ [1.0, 0.0, 0.0], 6).tolist()
    [0.0, 1.0, 0.0]
    """
    angles = np.asarray(angles, dtype=np.float64)
    R = axis_rotation(order[0], angles[..., 0])
    R = R @ axis_rotation(order[1], angles[..., 1])
    return R @ axis_rotation(order[2], angles[..., 2])


def _wrap_towards(x: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return x + 360.0 * np.round((ref - x) / 360.0)


def matrix_to_euler(R: np.ndarray, order: str, reference: np.ndarray | None = None) -> np.ndarray:
    """Rotation matrices to intrinsic Euler angles (degrees).

    Of the equivalent angle triples (the two Tait-Bryan branches, each up to
    multiples of 360 degrees) the one closest to ``reference`` is returned,
    which keeps written curves continuous and reproduces source angles past
    +-180 degrees. At gimbal lock the last angle is set to 0.

    Parameters
    ----------
    R : (..., 3, 3) float
    order : str
        Three distinct axis letters (Tait-Bryan), e.g. ``"ZYX"``.
    reference : (..., 3) float, optional
        Angles to stay close to (for example the source file's, or the
        previous frame's).

    Returns
    -------
    angles : (..., 3) float

    Examples
    --------
    >>> R = euler_to_matrix(np.array([10.0, 20.0, 30.0]), "ZYX")
    >>> np.round(matrix_to_euler(R, "ZYX"), 6).tolist()
    [10.0, 20.0, 30.0]
    """
    order = order.upper()
    if len(order) != 3 or len(set(order)) != 3 or not set(order) <= set("XYZ"):
        raise ValueError(f"only Tait-Bryan orders are supported, got {order!r}")
    i, j, k = (_AXIS[c] for c in order)
    s = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 for cyclic orders (XYZ, YZX, ZXY)
    R = np.asarray(R, dtype=np.float64)
    sin_b = np.clip(s * R[..., i, k], -1.0, 1.0)
    b = np.arcsin(sin_b)
    cos_b = np.sqrt(np.maximum(1.0 - sin_b * sin_b, 0.0))
    locked = cos_b < 1e-9
    a = np.where(locked, np.arctan2(s * R[..., k, j], R[..., j, j]),
                 np.arctan2(-s * R[..., j, k], R[..., k, k]))
    c = np.where(locked, 0.0, np.arctan2(-s * R[..., i, j], R[..., i, i]))
    base = np.degrees(np.stack([a, b, c], axis=-1))
    if reference is None:
        return base
    ref = np.broadcast_to(np.asarray(reference, dtype=np.float64), base.shape)
    alt = base + np.array([180.0, 0.0, 180.0])
    alt[..., 1] = 180.0 - base[..., 1]
    cands = np.stack([_wrap_towards(base, ref), _wrap_towards(alt, ref)])
    dist = np.abs(cands - ref).sum(axis=-1)
    pick = np.argmin(dist, axis=0)
    return np.where(pick[..., None] == 0, cands[0], cands[1])


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation matrices to unit quaternions ``(w, x, y, z)`` with ``w >= 0``.

    Shepperd's method: each matrix uses the best-conditioned of the four
    formulas.

    Parameters
    ----------
    R : (..., 3, 3) float

    Returns
    -------
    q : (..., 4) float
    """
    R = np.asarray(R, dtype=np.float64)
    m = R.reshape(-1, 3, 3)
    tr = np.trace(m, axis1=1, axis2=2)
    diag = np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]], axis=1)
    choice = np.argmax(np.concatenate([tr[:, None], diag], axis=1), axis=1)
    q = np.empty((len(m), 4))
    # w largest
    t = np.sqrt(np.maximum(1.0 + tr, 1e-300)) * 2
    qw = np.stack([0.25 * t, (m[:, 2, 1] - m[:, 1, 2]) / t, (m[:, 0, 2] - m[:, 2, 0]) / t,
                   (m[:, 1, 0] - m[:, 0, 1]) / t], axis=1)
    tx = np.sqrt(np.maximum(1.0 + m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2], 1e-300)) * 2
    qx = np.stack([(m[:, 2, 1] - m[:, 1, 2]) / tx, 0.25 * tx, (m[:, 0, 1] + m[:, 1, 0]) / tx,
                   (m[:, 0, 2] + m[:, 2, 0]) / tx], axis=1)
    ty = np.sqrt(np.maximum(1.0 - m[:, 0, 0] + m[:, 1, 1] - m[:, 2, 2], 1e-300)) * 2
    qy = np.stack([(m[:, 0, 2] - m[:, 2, 0]) / ty, (m[:, 0, 1] + m[:, 1, 0]) / ty, 0.25 * ty,
                   (m[:, 1, 2] + m[:, 2, 1]) / ty], axis=1)
    tz = np.sqrt(np.maximum(1.0 - m[:, 0, 0] - m[:, 1, 1] + m[:, 2, 2], 1e-300)) * 2
    qz = np.stack([(m[:, 1, 0] - m[:, 0, 1]) / tz, (m[:, 0, 2] + m[:, 2, 0]) / tz,
                   (m[:, 1, 2] + m[:, 2, 1]) / tz, 0.25 * tz], axis=1)
    for idx, cand in enumerate((qw, qx, qy, qz)):
        sel = choice == idx
        q[sel] = cand[sel]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return q.reshape(R.shape[:-2] + (4,))


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(w, x, y, z)`` to rotation matrices.

    Parameters
    ----------
    q : (..., 4) float

    Returns
    -------
    R : (..., 3, 3) float
    """
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quat_slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of ``(w, x, y, z)`` quaternions.

    Takes the short way round (flips ``q1`` when ``q0 . q1 < 0``).

    Parameters
    ----------
    q0, q1 : (..., 4) float
    t : (...,) float in [0, 1]

    Returns
    -------
    q : (..., 4) float
    """
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    small = sin < 1e-9
    safe = np.where(small, 1.0, sin)
    a = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    b = np.where(small, t, np.sin(t * theta) / safe)
    q = a * q0 + b * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def axis_angle_to_matrix(axis: np.ndarray, degrees: float | np.ndarray) -> np.ndarray:
    """Rotation of ``degrees`` about ``axis`` (right-hand rule).

    Parameters
    ----------
    axis : (..., 3) float, non-zero
    degrees : (...,) float

    Returns
    -------
    R : (..., 3, 3) float
    """
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = np.radians(np.asarray(degrees, dtype=np.float64)) / 2
    q = np.concatenate([np.cos(half)[..., None], np.sin(half)[..., None] * axis], axis=-1)
    return quat_to_matrix(q)


def kabsch(source: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None,
           center: bool = True) -> np.ndarray:
    """Best rotation ``R`` with ``R @ source_i ~ target_i`` (Kabsch / Wahba).

    Parameters
    ----------
    source, target : (..., n, 3) float
        Corresponding point sets.
    weights : (..., n) float, optional
    center : bool
        Subtract the (weighted) centroids first (rigid alignment); ``False``
        aligns vectors about the origin (Wahba's problem).

    Returns
    -------
    R : (..., 3, 3) float
        Proper rotations (``det = +1``). Degenerate sets (fewer than two
        independent directions) give the minimal rotation that the data
        determines, identity for empty data.
    """
    A = np.asarray(source, dtype=np.float64)
    B = np.asarray(target, dtype=np.float64)
    w = np.ones(A.shape[:-1]) if weights is None else np.asarray(weights, dtype=np.float64)
    if center:
        wsum = np.maximum(w.sum(axis=-1, keepdims=True), 1e-300)[..., None]
        A = A - (w[..., None] * A).sum(axis=-2, keepdims=True) / wsum
        B = B - (w[..., None] * B).sum(axis=-2, keepdims=True) / wsum
    H = np.einsum("...n,...ni,...nj->...ij", w, A, B)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.swapaxes(Vt, -1, -2) @ np.swapaxes(U, -1, -2)))
    d = np.where(d == 0, 1.0, d)
    D = np.zeros(H.shape)
    D[..., 0, 0] = 1.0
    D[..., 1, 1] = 1.0
    D[..., 2, 2] = d
    return np.swapaxes(Vt, -1, -2) @ D @ np.swapaxes(U, -1, -2)


def swing_rotation(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Minimal rotation carrying direction ``u`` onto direction ``v``.

    Parameters
    ----------
    u, v : (..., 3) float
        Non-zero vectors (zero vectors give the identity).

    Returns
    -------
    R : (..., 3, 3) float
        ``R @ u/|u| = v/|v|``; for opposite vectors a half-turn about an axis
        perpendicular to ``u``.
    """
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    nu = np.linalg.norm(u, axis=-1, keepdims=True)
    nv = np.linalg.norm(v, axis=-1, keepdims=True)
    degenerate = (nu[..., 0] < 1e-12) | (nv[..., 0] < 1e-12)
    a = u / np.where(nu < 1e-12, 1.0, nu)
    b = v / np.where(nv < 1e-12, 1.0, nv)
    cross = np.cross(a, b)
    dot = np.sum(a * b, axis=-1)
    # half-way quaternion: q = (1 + a.b, a x b), normalised
    q = np.concatenate([(1.0 + dot)[..., None], cross], axis=-1)
    opposite = (1.0 + dot) < 1e-10
    if np.any(opposite):
        # any axis perpendicular to a
        # 1-D helpers broadcast against a single vector as against a batch
        helper = np.where(np.abs(a[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]),
                          np.array([0.0, 1.0, 0.0]))
        perp = np.cross(a, helper)
        perp /= np.linalg.norm(perp, axis=-1, keepdims=True)
        q = np.where(opposite[..., None],
                     np.concatenate([np.zeros_like(dot)[..., None], perp], axis=-1), q)
    q = np.where(degenerate[..., None], np.array([1.0, 0.0, 0.0, 0.0]), q)
    return quat_to_matrix(q)


def rotvec_to_matrix(r: np.ndarray) -> np.ndarray:
    """Rotation vectors to rotation matrices (Rodrigues' formula).

    Parameters
    ----------
    r : (..., 3) float
        Axis times angle, in **radians**.

    Returns
    -------
    R : (..., 3, 3) float
        ``I + sin(t) K + (1 - cos(t)) K^2`` with ``t = |r|`` and ``K`` the
        cross-product matrix of ``r / t``; the identity where ``t < 1e-12``.
    """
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
    """Rotation matrices to rotation vectors, the inverse of :func:`rotvec_to_matrix`.

    Parameters
    ----------
    R : (..., 3, 3) float

    Returns
    -------
    r : (..., 3) float
        Axis times angle in radians, the angle in ``[0, pi]`` (through the
        quaternion with ``w >= 0``, :func:`matrix_to_quat`).
    """
    q = matrix_to_quat(R)
    q = np.where(q[..., :1] < 0, -q, q)
    s = np.linalg.norm(q[..., 1:], axis=-1)
    angle = 2 * np.arctan2(s, q[..., 0])
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return q[..., 1:] * scale[..., None]
