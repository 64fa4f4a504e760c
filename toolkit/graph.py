"""The 3D+t graph of a motion and its Laplacian (Le Naour et al. 2013, sec. 3-4.1).

Vertex ``(k, i)`` is graph joint ``i`` at frame ``k``, numbered ``k*Jg + i``
(frame-major), so every operator here is banded with half-width about ``Jg``
(``2 Jg`` for normal matrices). Joints with a zero rest offset sit on their
parent and are merged into the parent's vertex.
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
    """

    joint_vertex: np.ndarray
    vertex_joint: np.ndarray
    bones: np.ndarray
    bone_joint: np.ndarray
    braces: np.ndarray

    @property
    def num_vertices(self) -> int:
        return int(len(self.vertex_joint))


def skeleton_graph(skeleton: Skeleton, positions: np.ndarray | None = None,
                   zero_tolerance: float | None = None) -> SkeletonGraph:
    """Merge zero-offset joints and list bones and braces.

    Parameters
    ----------
    skeleton : Skeleton
    positions : (F, J, 3) float, optional
        The motion; braces are kept only between siblings whose distance is
        constant in it (relative spread below 1e-4).
    zero_tolerance : float, optional
        Offsets shorter than this are zero (default: :meth:`Skeleton.zero_tolerance`,
        1e-6 of the height).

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
    merged = has_parent & (lengths < zero_tolerance)
    joint_vertex = np.empty(J, dtype=np.int64)
    vertex_joint = []
    for j in range(J):
        if merged[j]:
            joint_vertex[j] = joint_vertex[skeleton.parents[j]]
        else:
            joint_vertex[j] = len(vertex_joint)
            vertex_joint.append(j)
    child_joints = np.flatnonzero(~merged & has_parent)
    bones = np.stack([joint_vertex[skeleton.parents[child_joints]],
                      joint_vertex[child_joints]], axis=1) if len(child_joints) else \
        np.zeros((0, 2), dtype=np.int64)
    braces = []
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
    braces = np.array(braces, dtype=np.int64).reshape(-1, 2)
    if positions is not None and len(positions) and len(braces):
        vp = positions[:, np.array(vertex_joint)]
        d = np.linalg.norm(vp[:, braces[:, 0]] - vp[:, braces[:, 1]], axis=2)
        spread = (d.max(axis=0) - d.min(axis=0)) / np.maximum(d.mean(axis=0), 1e-300)
        braces = braces[spread < 1e-4]
    return SkeletonGraph(joint_vertex, np.array(vertex_joint, dtype=np.int64), bones,
                         child_joints, braces)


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
