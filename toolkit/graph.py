"""The 3D+t graph of a motion and its Laplacian (Le Naour et al. 2013, sec. 3-4.1).

Vertex ``(k, i)`` is graph joint ``i`` at frame ``k``, numbered ``k*Jg + i``
(frame-major), so every operator here is banded with half-width about ``Jg``
(``2 Jg`` for normal matrices). Joints with a zero rest offset sit on their
parent and are merged into the parent's vertex. On rigs with many joints
(:data:`CARRY_ABOVE`), the joints that never move relative to a moving joint
(face, finger and toe bones the clip leaves still) are *carried*: not
vertices, given back rigidly with that joint (:func:`carried_joints`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .errors import MotionlapError
from .inputs import MAX_CHILDREN
from .skeleton import Skeleton

#: Braces are laid only between the children of a vertex with at most this many
#: (every pair of them: k (k-1) / 2 edges). Real skeletons have at most 5 (CMU's
#: hips, chest and hands); a vertex with more (a hostile root with 3,000
#: children) gets none, so the graph stays linear in the number of joints.
MAX_BRACED_CHILDREN = 8

#: A rig with more joints than this carries its still joints instead of solving them: the
#: band of the normal matrix, its factor and every solve grow with the joints per frame
#: (164 joints: 211 vertices a frame, 17 of them moving)
CARRY_ABOVE = 64


@dataclass
class SkeletonGraph:
    """The per-frame part of the 3D+t graph (the same at every frame).

    Attributes
    ----------
    joint_vertex : (J,) int
        Graph vertex of each skeleton joint (merged joints share one).
    vertex_joint : (Jg,) int
        The skeleton joint each graph vertex stands for (the topmost of a
        merged group).
    bones : (E, 2) int
        Spatial edges ``(parent vertex, child vertex)``, End Sites included.
    bone_joint : (E,) int
        The skeleton joint at the child end of each bone.
    braces : (B, 2) int
        Pairs of sibling vertices hanging from one vertex (the pelvis and
        shoulder triangles): distance-only edges that keep multi-child
        joints rigid so that rotations can reproduce the edited positions
        (vertices with at most :data:`MAX_BRACED_CHILDREN` children).
    carrier : (J,) int, optional
        Per carried joint, the moving joint it is rigid with (-1: a vertex);
        a carried joint's ``joint_vertex`` is its carrier's.
    """

    joint_vertex: np.ndarray
    vertex_joint: np.ndarray
    bones: np.ndarray
    bone_joint: np.ndarray
    braces: np.ndarray
    carrier: np.ndarray | None = None

    @property
    def carried(self) -> np.ndarray:
        """(J,) bool: joints given back rigidly with their ``carrier`` (not vertices)."""
        n = len(self.joint_vertex)
        return np.zeros(n, dtype=bool) if self.carrier is None else self.carrier >= 0

    @property
    def num_vertices(self) -> int:
        return int(len(self.vertex_joint))


def still_joints(rotations: np.ndarray, translations: np.ndarray,
                 tolerance: float = 1e-6) -> np.ndarray:
    """Joints whose local rotation and translation never change in the clip.

    Parameters
    ----------
    rotations : (F, J, 3, 3) float
        Local rotations.
    translations : (F, J, 3) float
        Local translations (the rest offsets where a joint has no position channels).
    tolerance : float
        Largest change of a rotation's entries; translations relative to their size.

    Returns
    -------
    (J,) bool
        The root is never still (it carries the body).
    """
    still = np.abs(rotations - rotations[:1]).max(axis=(0, 2, 3)) <= tolerance
    scale = max(float(np.abs(translations).max(initial=0.0)), 1e-300)
    still &= np.abs(translations - translations[:1]).max(axis=(0, 2)) <= tolerance * scale
    still[0] = False
    return still


@dataclass(frozen=True)
class Carried:
    """Joints carried rigidly (:func:`carried_joints`).

    Attributes
    ----------
    carrier : (J,) int
        The moving joint each carried joint is rigid with; -1 for vertices.
    mover : (J,) int
        Every joint's nearest moving strict ancestor (-1 for the root): the
        vertices rigid with a carrier ``m`` are ``m`` and those with ``mover == m``.
    """

    carrier: np.ndarray
    mover: np.ndarray

    @property
    def any(self) -> bool:
        return bool((self.carrier >= 0).any())


def carried_joints(skeleton: Skeleton, still: np.ndarray, positions: np.ndarray,
                   keep=()) -> Carried:
    """Which joints an edit may carry rigidly instead of solving.

    A still joint (:func:`still_joints`) is rigid with its nearest moving
    ancestor ``m``: ``P_c = P_m + G_m c``, ``G_m`` that joint's global
    rotation. So the graph needs only the moving joints, the joints between
    them, and two still ones beside each moving joint that carries any (its
    rotation seen from three points: of its children, the farthest, and the
    one farthest from that line); the rest are given back by the rotation of their carrier's
    points (:meth:`MotionLaplacianEditor` does, with Kabsch per frame).

    Parameters
    ----------
    skeleton : Skeleton
    still : (J,) bool
    positions : (F, J, 3) float
        Only the first frame is read (where the observers sit).
    keep : iterable of int
        Joints that must stay vertices (constrained, contacts, pivots).

    Returns
    -------
    Carried
    """
    J, parents = skeleton.num_joints, skeleton.parents
    moving = ~np.asarray(still, dtype=bool)
    moving[0] = True
    mover = np.full(J, -1, dtype=np.int64)      # the nearest moving strict ancestor
    for j in range(1, J):
        p = parents[j]
        mover[j] = p if moving[p] else mover[p]
    kept = moving.copy()
    kept[np.asarray(list(keep), dtype=np.int64)] = True
    X = positions[0]
    height = max(skeleton.height(), 1e-12)
    for m in np.flatnonzero(moving):
        group = np.flatnonzero(~moving & (mover == m))
        if not len(group):
            continue
        # its own children first (deeper ones keep a chain between), if they span a plane
        children = group[parents[group] == m]
        for pool in (children, group):
            if not len(pool):
                continue
            first, second, side = _observers(X, m, pool)
            if side >= 1e-3 * height:
                break
        kept[[first, second]] = True
    for j in range(J - 1, 0, -1):              # the chain to every vertex stays
        if kept[j]:
            kept[parents[j]] = True
    carrier = np.where(kept, -1, mover)
    # a carrier needs three points that are not on one line, or its rotation is a guess
    for m in np.unique(carrier[carrier >= 0]):
        pts = X[np.concatenate([[m], np.flatnonzero(kept & (mover == m))])] - X[m]
        if len(pts) < 3 or np.linalg.svd(pts, compute_uv=False)[1] < 1e-3 * height:
            carrier[carrier == m] = -1
    return Carried(carrier, mover)


def carry_plan(motion, positions: np.ndarray, keep=(), still: np.ndarray | None = None
               ) -> Carried | None:
    """What an edit of ``motion`` carries: None on a rig of at most :data:`CARRY_ABOVE`
    joints or when nothing is still.

    Parameters
    ----------
    motion : Motion
    positions : (F, J, 3) float
        ``motion.positions()``.
    keep : iterable of int
        Joints that stay vertices (the edit's, the feet).
    still : (J,) bool, optional
        :func:`still_joints` of the motion, when already found.
    """
    if motion.skeleton.num_joints <= CARRY_ABOVE:
        return None
    if still is None:
        still = still_joints(motion.rotations, motion.translations)
    carried = carried_joints(motion.skeleton, still, positions, keep)
    return carried if carried.any else None


def _observers(X: np.ndarray, m: int, pool: np.ndarray) -> tuple[int, int, float]:
    """Of ``pool``, the joint farthest from ``m``, the one farthest from that line, and
    that distance (positions ``X`` (J, 3))."""
    off = X[pool] - X[m]
    first = int(np.argmax(np.linalg.norm(off, axis=1)))
    axis = off[first] / max(np.linalg.norm(off[first]), 1e-300)
    side = np.linalg.norm(off - (off @ axis)[:, None] * axis, axis=1)
    second = int(np.argmax(side))
    return int(pool[first]), int(pool[second]), float(side[second])


def skeleton_graph(skeleton: Skeleton, positions: np.ndarray | None = None,
                   zero_tolerance: float | None = None,
                   carried: Carried | None = None) -> SkeletonGraph:
    """Merge zero-offset joints, leave out carried joints, list bones and braces.

    Parameters
    ----------
    skeleton : Skeleton
    positions : (F, J, 3) float, optional
        The motion; braces are kept only between siblings whose distance is
        constant in it (relative spread below 1e-4).
    zero_tolerance : float, optional
        Offsets shorter than this are zero (default: :meth:`Skeleton.zero_tolerance`,
        1e-6 of the height).
    carried : Carried, optional
        :func:`carried_joints`: joints with a carrier are not vertices, and the
        vertices rigid with each carrier are braced to each other (its
        rotation is read from them).

    Returns
    -------
    SkeletonGraph
    """
    J = skeleton.num_joints
    if zero_tolerance is None:
        zero_tolerance = skeleton.zero_tolerance()
    lengths = np.linalg.norm(skeleton.offsets, axis=1)
    has_parent = skeleton.parents >= 0
    if positions is not None and len(positions):
        # joints with position channels may move away from their parent
        seg = positions - positions[:, np.maximum(skeleton.parents, 0)]
        lengths = np.linalg.norm(seg, axis=2).max(axis=0)
    carrier = None if carried is None else carried.carrier
    carried_mover = None if carried is None else carried.mover
    carried = np.zeros(J, dtype=bool) if carrier is None else carrier >= 0
    merged = has_parent & (lengths < zero_tolerance) & ~carried
    joint_vertex = np.empty(J, dtype=np.int64)
    vertex_joint = []
    for j in range(J):
        if carried[j]:
            joint_vertex[j] = joint_vertex[carrier[j]]
        elif merged[j]:
            joint_vertex[j] = joint_vertex[skeleton.parents[j]]
        else:
            joint_vertex[j] = len(vertex_joint)
            vertex_joint.append(j)
    child_joints = np.flatnonzero(~merged & has_parent & ~carried)
    bones = np.stack([joint_vertex[skeleton.parents[child_joints]],
                      joint_vertex[child_joints]], axis=1) if len(child_joints) else \
        np.zeros((0, 2), dtype=np.int64)
    braces = []
    mover = None if carrier is None else carried_mover
    bone_pairs = set(map(tuple, bones.tolist())) if carrier is not None else set()
    kids_of: dict[int, list[int]] = {}
    for parent, child in bones.tolist():  # in bone order, as the children were listed
        kids_of.setdefault(parent, []).append(child)
    for v in range(len(vertex_joint)):
        kids = kids_of.get(v, ())
        if len(kids) > MAX_CHILDREN:
            raise MotionlapError(
                f"joint {skeleton.names[vertex_joint[v]]!r} has {len(kids)} children (joints "
                f"with a zero offset merged): the 3D+t graph takes at most {MAX_CHILDREN} per "
                "joint (its cost grows as their square)")
        if len(kids) > MAX_BRACED_CHILDREN:
            continue
        for a in range(len(kids)):
            for b in range(a + 1, len(kids)):
                braces.append((kids[a], kids[b]))
    if carried.any():
        for m in np.unique(carrier[carried]):
            rigid = np.flatnonzero(~carried & (mover == m))
            vs = joint_vertex[np.concatenate([[m], rigid])]
            braces += [(int(a), int(b)) for i, a in enumerate(vs) for b in vs[i + 1:]
                       if a != b and (a, b) not in bone_pairs and (b, a) not in bone_pairs]
    braces = np.array(sorted(set(braces)), dtype=np.int64).reshape(-1, 2) if carried.any() \
        else np.array(braces, dtype=np.int64).reshape(-1, 2)
    if positions is not None and len(positions) and len(braces):
        vp = positions[:, np.array(vertex_joint)]
        d = np.linalg.norm(vp[:, braces[:, 0]] - vp[:, braces[:, 1]], axis=2)
        spread = (d.max(axis=0) - d.min(axis=0)) / np.maximum(d.mean(axis=0), 1e-300)
        braces = braces[spread < 1e-4]
    return SkeletonGraph(joint_vertex, np.array(vertex_joint, dtype=np.int64), bones,
                         child_joints, braces,
                         None if not carried.any() else np.asarray(carrier, dtype=np.int64))


def temporal_weights(vertex_positions: np.ndarray, alpha: float = 10.0, beta: float = 5.0,
                     uniform: bool = False) -> np.ndarray:
    """Weights of the temporal edges (paper sec. 4.1).

    ``w = 1 + alpha * exp(-beta * d^2 / dmax^2)``, ``d`` the length of the
    temporal edge in the original motion and ``dmax`` the largest; slow
    joints (feet in contact) get heavier edges, which limits sliding.

    Parameters
    ----------
    vertex_positions : (F, Jg, 3) float
        Original positions of the graph vertices.
    alpha, beta : float
    uniform : bool
        All weights 1 (the paper's Fig. 2 middle: smooths the motion).

    Returns
    -------
    w : (F-1, Jg) float
    """
    d = np.linalg.norm(np.diff(vertex_positions, axis=0), axis=2)
    if uniform or d.size == 0:
        return np.ones_like(d)
    dmax = d.max()
    if dmax <= 0:
        return np.full_like(d, 1.0 + alpha)
    return 1.0 + alpha * np.exp(-beta * (d / dmax) ** 2)


def edge_list(graph: SkeletonGraph, num_frames: int, temporal: np.ndarray,
              extra_edges: np.ndarray | None = None, extra_weights: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """All edges of the 3D+t graph with their weights.

    Parameters
    ----------
    graph : SkeletonGraph
    num_frames : int
    temporal : (F-1, Jg) float
        Temporal edge weights.
    extra_edges : (X, 2) int, optional
        Additional edges between global vertex indices (interaction or
        environment edges, paper 6.2).
    extra_weights : (X,) float, optional

    Returns
    -------
    edges : (M, 2) int
    weights : (M,) float
    """
    Jg = graph.num_vertices
    F = num_frames
    base = (np.arange(F) * Jg)[:, None, None]
    spatial = (base + graph.bones[None]).reshape(-1, 2)
    ws = np.ones(len(spatial))
    a = (np.arange(F - 1)[:, None] * Jg + np.arange(Jg)[None]).reshape(-1)
    temporal_edges = np.stack([a, a + Jg], axis=1)
    edges = [spatial, temporal_edges]
    weights = [ws, np.asarray(temporal, dtype=np.float64).reshape(-1)]
    if extra_edges is not None and len(extra_edges):
        edges.append(np.asarray(extra_edges, dtype=np.int64).reshape(-1, 2))
        weights.append(np.ones(len(edges[-1])) if extra_weights is None
                       else np.asarray(extra_weights, dtype=np.float64))
    return np.concatenate(edges), np.concatenate(weights)


def laplacian(edges: np.ndarray, weights: np.ndarray, n: int) -> sp.csr_matrix:
    """Weighted graph Laplacian ``L = D_w - W`` (paper eq. 1).

    Parameters
    ----------
    edges : (M, 2) int
    weights : (M,) float
    n : int
        Number of vertices.

    Returns
    -------
    L : (n, n) sparse CSR, symmetric
    """
    i, j = edges[:, 0], edges[:, 1]
    degree = np.bincount(i, weights, minlength=n) + np.bincount(j, weights, minlength=n)
    rows = np.concatenate([i, j, np.arange(n)])
    cols = np.concatenate([j, i, np.arange(n)])
    vals = np.concatenate([-weights, -weights, degree])
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


def difference_operator(pairs: np.ndarray, n: int) -> sp.csr_matrix:
    """Edge vectors: ``(D V)_e = v_b - v_a`` for each pair ``(a, b)``.

    With pairs ``(parent, child)`` the rows are the bone vectors.

    Parameters
    ----------
    pairs : (E, 2) int
    n : int

    Returns
    -------
    D : (E, n) sparse CSR
    """
    E = len(pairs)
    rows = np.repeat(np.arange(E), 2)
    cols = np.asarray(pairs, dtype=np.int64)[:, ::-1].reshape(-1)
    vals = np.tile([1.0, -1.0], E)
    return sp.csr_matrix((vals, (rows, cols)), shape=(E, n))
