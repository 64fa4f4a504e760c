"""Bind a closed mesh to a skeleton rest pose and deform it from joint positions.

Three methods, all driven by (F, J, 3) joint positions (the solver's output):

``bbw``
    Bounded biharmonic weights (Jacobson et al. 2011, "Bounded biharmonic
    weights for real-time deformation") on a tet mesh conforming to the bones,
    used for linear blend skinning. Bone rotations come from positions
    (:func:`joint_transforms`, on :func:`toolkit.fitting.global_rotations`:
    swing onto the new bone direction, twist carried from a source motion
    when one is given).
``biharmonic``
    Biharmonic coordinates (Wang et al. 2015, "Linear subspace design for
    real-time shape deformation") with the joints and samples along every
    bone as point handles: ``V' = W C'``, positions alone, no rotations.
``laplacian``
    Skeleton-driven Laplacian deformation (after Belyaev, Yoshizawa, Seidel
    2006, "Skeleton-driven Laplacian mesh deformations"): every vertex is a
    soft anchor moving rigidly with its bone segment (weaker near joints),
    while the cotangent Laplacian keeps the surface detail, rotated per bone.
    The normal matrix is factored once; a frame is one solve.

The bone transform of the segment parent->child is the parent joint's global
transform (the rest pose has identity rotations: SKELETON.json offsets).
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from toolkit.errors import MissingDependency, MotionlapError
from toolkit.factor import SparseLU
from toolkit.fitting import global_rotations, zero_offsets
from toolkit.paths import cache_dir as motionlap_cache_dir
from toolkit.skeleton import Motion, Skeleton

METHODS = ("bbw", "biharmonic", "laplacian")
CACHE_VERSION = 3
DEFAULT_PARAMS = {
    "bbw": {"tetgen_flags": "pq2YQ", "samples_per_bone": 10, "max_iter": 3},
    "biharmonic": {"tetgen_flags": "pq2YQ", "handles_per_bone": 4},
    "laplacian": {"anchor_weight": 1.0e4, "joint_falloff": 1.0},
}


def _igl():
    try:
        import igl
    except ImportError:
        raise MissingDependency("libigl", "skinning", "binding a mesh") from None
    return igl


def _tetgen():
    try:
        import igl.copyleft.tetgen as tetgen
    except ImportError:
        raise MissingDependency("libigl", "skinning", "tet meshing (igl.copyleft.tetgen)") \
            from None
    return tetgen


# ---------------------------------------------------------------- skeleton graph
@dataclass
class Bones:
    """The skeleton as handles: distinct joint points and non-degenerate bones.

    Attributes
    ----------
    points : (K, 3) float
        Distinct rest joint positions (zero-offset joints such as CMU's
        LHipJoint share their parent's point).
    point_of_joint : (J,) int
        Index into ``points`` of every joint.
    edges : (B, 2) int
        Bones as pairs of ``points`` indices (parent end, child end).
    joint : (B,) int
        The joint whose global transform moves each bone (the parent joint).
    """

    points: np.ndarray
    point_of_joint: np.ndarray
    edges: np.ndarray
    joint: np.ndarray


def skeleton_bones(skeleton: Skeleton) -> Bones:
    """Handles of a skeleton (see :class:`Bones`)."""
    P = skeleton.rest_positions()
    zero = zero_offsets(skeleton)
    points, point_of_joint = [], np.empty(skeleton.num_joints, np.int64)
    for j, p in enumerate(P):
        if zero[j]:
            point_of_joint[j] = point_of_joint[skeleton.parents[j]]
        else:
            point_of_joint[j] = len(points)
            points.append(p)
    edges, joint = [], []
    for j in range(1, skeleton.num_joints):
        a, b = point_of_joint[skeleton.parents[j]], point_of_joint[j]
        if a != b:
            edges.append((a, b))
            # a bone hanging from a zero-offset joint moves with that joint
            joint.append(skeleton.parents[j])
    return Bones(np.array(points), point_of_joint, np.array(edges, np.int64).reshape(-1, 2),
                 np.array(joint, np.int64))


# ---------------------------------------------------------------------- binding
@dataclass
class Binding:
    """A mesh bound to a skeleton; ``deform`` turns joint positions into vertices.

    Attributes
    ----------
    method : str
    V : (n, 3) float
        Rest vertices (the mesh's order).
    F : (m, 3) int
    rest_joints : (J, 3) float
        Rest joint positions (End Sites included).
    joint_weights : (n, J) float
        Non-negative, rows summing to 1: LBS weights per joint (exact for
        ``bbw``; the glTF skin's approximation for the other methods).
    data : dict of str -> ndarray
        Method-specific arrays (``handle_matrix`` for biharmonic; anchors,
        bone of vertex, Laplacian for laplacian).
    timings : dict
        Seconds of each binding stage; ``cached`` True when loaded.
    """

    method: str
    V: np.ndarray
    F: np.ndarray
    rest_joints: np.ndarray
    joint_weights: np.ndarray
    data: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    _solver: SparseLU | None = field(default=None, repr=False)

    # ------------------------------------------------------------ deformation
    def deform(self, positions: np.ndarray, skeleton: Skeleton | None = None,
               twist_source: Motion | None = None) -> np.ndarray:
        """Deformed vertices from joint positions.

        Parameters
        ----------
        positions : (F, J, 3) or (J, 3) float
            Global joint positions (End Sites included), skeleton order.
        skeleton : Skeleton
            Needed by ``bbw`` and ``laplacian`` (bone rotations from positions).
        twist_source : Motion, optional
            A motion on that skeleton with ``F`` frames whose local rotations
            give the twist positions cannot tell; default the rest pose.

        Returns
        -------
        (F, n, 3) or (n, 3) float
        """
        P = np.asarray(positions, dtype=np.float64)
        single = P.ndim == 2
        if single:
            P = P[None]
        if P.shape[1:] != self.rest_joints.shape:
            raise MotionlapError(f"expected joint positions (F, {len(self.rest_joints)}, 3), "
                                 f"got {P.shape}")
        if self.method == "biharmonic":
            out = np.einsum("vj,fjc->fvc", self.data["handle_matrix"], P, optimize=True)
        else:
            if skeleton is None:
                raise ValueError(f"method {self.method!r} needs the skeleton")
            R, T = joint_transforms(skeleton, P, twist_source)
            out = lbs(self.data["lbs_matrix"], R, T) if self.method == "bbw" \
                else self._laplacian(R, T)
        return out[0] if single else out

    def _laplacian(self, R: np.ndarray, T: np.ndarray) -> np.ndarray:
        """One sparse solve per frame (all frames in one multi-column solve)."""
        d = self.data
        if self._solver is None:
            self._solver = SparseLU(d["normal_matrix"])
        bone = d["vertex_joint"]
        Rv = R[:, bone]                                       # (F, n, 3, 3)
        anchors = np.einsum("fvab,vb->fva", Rv, self.V) + T[:, bone]
        detail = np.einsum("fvab,vb->fva", Rv, d["detail"])
        rhs = d["laplacian"] @ np.moveaxis(detail, 0, 1).reshape(len(self.V), -1) \
            + d["anchor_weights"][:, None] * np.moveaxis(anchors, 0, 1).reshape(len(self.V), -1)
        X = self._solver.solve(rhs)
        return np.moveaxis(X.reshape(len(self.V), -1, 3), 1, 0)

    # ------------------------------------------------------------------ disk
    def save(self, path: str) -> None:
        """Write the binding (npz) atomically."""
        from toolkit.atomic import atomic_path
        arrays = {"V": self.V, "F": self.F, "rest_joints": self.rest_joints,
                  "joint_weights": self.joint_weights}
        for k, v in self.data.items():
            if sp.issparse(v):
                v = v.tocsr()
                arrays[f"sp_{k}_data"], arrays[f"sp_{k}_indices"] = v.data, v.indices
                arrays[f"sp_{k}_indptr"] = v.indptr
                arrays[f"sp_{k}_shape"] = np.array(v.shape)
            else:
                arrays[f"d_{k}"] = v
        meta = json.dumps({"method": self.method, "timings": self.timings,
                           "version": CACHE_VERSION})
        with atomic_path(path, suffix=".npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, meta=np.array(meta), **arrays)

    @classmethod
    def load(cls, path: str) -> "Binding":
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta.get("version") != CACHE_VERSION:
                raise ValueError("stale cache version")
            data = {}
            for k in z.files:
                if k.startswith("d_"):
                    data[k[2:]] = z[k]
                elif k.startswith("sp_") and k.endswith("_data"):
                    name = k[3:-5]
                    data[name] = sp.csr_matrix(
                        (z[k], z[f"sp_{name}_indices"], z[f"sp_{name}_indptr"]),
                        shape=tuple(z[f"sp_{name}_shape"]))
            b = cls(meta["method"], z["V"], z["F"], z["rest_joints"], z["joint_weights"], data,
                    dict(meta["timings"]))
        return b


def joint_transforms(skeleton: Skeleton, positions: np.ndarray,
                     twist_source: Motion | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Rigid transform of every joint from rest to posed, from positions.

    The rotations of :func:`toolkit.fitting.global_rotations` (the fit of
    :func:`toolkit.fitting.motion_from_positions`: predict from the parent
    and the source's local rotation, which carries the twist; swing onto the
    new bone direction, Kabsch where a joint drives several bones), with two
    choices of the skinning's own: without a twist source the source is the
    rest pose itself (identity rotations, as SKELETON.json defines it), and
    zero offsets are decided on the skeleton's rest offsets.

    Parameters
    ----------
    skeleton : Skeleton
        Rest pose with identity global rotations (as read from SKELETON.json).
    positions : (F, J, 3) float
    twist_source : Motion, optional
        Local rotations carried over for the twist (default: rest).

    Returns
    -------
    R : (F, J, 3, 3) float
    T : (F, J, 3) float
        ``x' = R x + T`` maps a rest point moving with joint j.
    """
    P = np.asarray(positions, dtype=np.float64)
    F, J = P.shape[:2]
    rest = skeleton.rest_positions()
    if twist_source is None:
        R0l = R0g = np.broadcast_to(np.eye(3), (F, J, 3, 3))
        P0 = np.broadcast_to(rest, (F, J, 3))
    else:
        R0l = twist_source.rotations
        R0g, P0 = twist_source.global_transforms()
    G = global_rotations(skeleton, P, R0l, R0g, P0)
    T = P - np.einsum("fjab,jb->fja", G, rest)
    return G, T


def lbs_matrix(V: np.ndarray, W: np.ndarray) -> np.ndarray:
    """The linear blend skinning matrix (as ``igl.lbs_matrix``, layout fixed here).

    Parameters
    ----------
    V : (n, 3) float
    W : (n, J) float

    Returns
    -------
    M : (n, 4J) scipy.sparse.csr_matrix
        Columns ``c*J + j``: ``W[:, j] * V[:, c]`` for c < 3, ``W[:, j]`` for c = 3,
        so that ``V' = M @ A`` with ``A[c*J + j] = [R_j | T_j][:, c]``.
    """
    Vh = np.concatenate([V, np.ones((len(V), 1))], axis=1)
    return sp.csr_matrix((Vh[:, :, None] * W[:, None, :]).reshape(len(V), -1))


def lbs(M: np.ndarray, R: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Linear blend skinning with a precomputed ``igl.lbs_matrix`` layout.

    Parameters
    ----------
    M : (n, 4J) sparse
        :func:`lbs_matrix` (columns: x, y, z, 1 blocks of J).
    R : (F, J, 3, 3) float
    T : (F, J, 3) float

    Returns
    -------
    (F, n, 3) float
    """
    F, J = T.shape[:2]
    # transposed affine stack (4J, 3) per frame, in lbs_matrix's column order
    A = np.concatenate([np.swapaxes(R, 2, 3), T[:, :, None, :]], axis=2)   # (F, J, 4, 3)
    A = np.swapaxes(A, 1, 2).reshape(F, 4 * J, 3)
    # one sparse product for all frames: (n, 4J) @ (4J, 3F); a few joints
    # weigh on each vertex, so this is ~0.3 ms a frame against 1-8 ms dense
    out = M @ np.moveaxis(A, 0, 1).reshape(4 * J, 3 * F)
    return np.moveaxis(np.asarray(out).reshape(-1, F, 3), 1, 0)


# ------------------------------------------------------------------ bind steps
def _progress(msg: str, quiet: bool) -> None:
    if not quiet:
        print(f"motionlap skin: {msg}", file=sys.stderr, flush=True)


def _tet_mesh(V, F, points, point_handles, edges, samples, flags, path):
    """TetGen interior conforming to the skeleton; surface vertices stay first."""
    tetgen = _tetgen()
    try:
        TV, TT, _ = tetgen.mesh_with_skeleton(
            V, F, points, np.asarray(point_handles, np.int64), edges,
            np.zeros((0, 2), np.int64), int(samples), flags)
    except RuntimeError as e:
        raise MotionlapError(f"TetGen could not mesh the interior ({e}); check that the "
                             "skeleton lies inside the surface and the mesh is clean", path) \
            from None
    if len(TV) < len(V) or np.abs(TV[:len(V)] - V).max() > 1e-9 * np.ptp(V):
        raise MotionlapError("TetGen changed the surface vertices (expected the 'Y' flag to "
                             "keep them)", path)
    return TV, TT


def _bind_bbw(V, F, bones, J, params, quiet, path, timings):
    igl = _igl()
    t = time.perf_counter()
    TV, TT = _tet_mesh(V, F, bones.points, [], bones.edges, params["samples_per_bone"],
                       params["tetgen_flags"], path)
    timings["tetgen_s"] = time.perf_counter() - t
    _progress(f"tet mesh {len(TV)} vertices, {len(TT)} tets ({timings['tetgen_s']:.1f} s); "
              f"bounded biharmonic weights for {len(bones.edges)} bones...", quiet)
    t = time.perf_counter()
    b, bc = igl.boundary_conditions(TV, TT, bones.points, np.zeros(0, np.int64), bones.edges,
                                    np.zeros((0, 2), np.int64), np.zeros((0, 3), np.int64))
    # Each active-set iteration solves one QP per bone (~2 s for 35 bones on
    # the 13k body). The weights hardly change after the first few: against
    # the artist-weight LBS the mean error is 0.178 / 0.162 / 0.151 cm (spine
    # pose) after 2 / 4 / 6 iterations, so stop at 3 and clamp the remaining
    # small bound violations, then renormalise (partition of unity).
    W = igl.bbw(TV, TT, b, bc, partition_unity=True, max_iter=int(params["max_iter"]))
    W = np.clip(W[:len(V)], 0.0, 1.0)
    # the unconverged tail leaves weights of 1e-6..1e-4 on far bones (15
    # non-zeros per vertex on average, 3 above 1e-4); dropping them moves
    # no vertex by more than 0.04 mm and makes the skinning matrix sparse
    W[W < 1e-4] = 0.0
    W /= np.maximum(W.sum(axis=1, keepdims=True), 1e-12)
    timings["weights_s"] = time.perf_counter() - t
    joint_weights = _per_joint(W, bones.joint, J)
    return joint_weights, {"lbs_matrix": lbs_matrix(V, joint_weights), "bone_weights": W}


def _per_joint(W: np.ndarray, owner: np.ndarray, J: int) -> np.ndarray:
    """Sum bone columns (n, B) into joint columns (n, J) by their moving joint."""
    out = np.zeros((len(W), J))
    np.add.at(out.T, owner, W.T)
    return out


def _handle_samples(bones: Bones, per_bone: int) -> tuple[np.ndarray, np.ndarray]:
    """Point handles: joints plus samples inside every bone.

    Returns
    -------
    handles : (H, 3) float
    S : (H, K) float
        Each handle as a fixed combination of the distinct joint points
        (a handle along a bone follows it linearly).
    """
    K = len(bones.points)
    S = [np.eye(K)]
    ts = np.arange(1, per_bone + 1) / (per_bone + 1)
    for a, b in bones.edges:
        rows = np.zeros((len(ts), K))
        rows[:, a] = 1 - ts
        rows[:, b] = ts
        S.append(rows)
    S = np.concatenate(S)
    return S @ bones.points, S


def _bind_biharmonic(V, F, bones, skeleton, params, quiet, path, timings):
    igl = _igl()
    handles, S = _handle_samples(bones, int(params["handles_per_bone"]))
    t = time.perf_counter()
    TV, TT = _tet_mesh(V, F, handles, np.arange(len(handles)), np.zeros((0, 2), np.int64), 0,
                       params["tetgen_flags"], path)
    timings["tetgen_s"] = time.perf_counter() - t
    _progress(f"tet mesh {len(TV)} vertices, {len(TT)} tets ({timings['tetgen_s']:.1f} s); "
              f"biharmonic coordinates for {len(handles)} point handles...", quiet)
    from scipy.spatial import cKDTree
    dist, idx = cKDTree(TV).query(handles)
    if dist.max() > 1e-9 * np.ptp(V):
        raise MotionlapError("TetGen did not keep the skeleton handles as vertices; is the "
                             "skeleton inside the mesh?", path)
    t = time.perf_counter()
    W = igl.biharmonic_coordinates(TV, TT, [[int(i)] for i in idx], 2)[:len(V)]
    timings["weights_s"] = time.perf_counter() - t
    # V' = W C' with C' = S K' and K' the distinct points of the posed joints:
    # fold everything into one (n, J) matrix acting on the joint positions
    K = len(bones.points)
    pick = np.zeros((K, skeleton.num_joints))
    first = {}
    for j, k in enumerate(bones.point_of_joint):
        first.setdefault(int(k), j)
    pick[list(first.keys()), list(first.values())] = 1.0
    handle_matrix = W @ S @ pick
    # glTF skin: handle weights, clamped, summed onto the joints moving each bone
    Wh = np.clip(W, 0, None)
    owner = np.concatenate([[int(np.flatnonzero(bones.point_of_joint == k)[0])
                             for k in range(K)],
                            np.repeat(bones.joint, int(params["handles_per_bone"]))])
    # a joint point's handle moves with the bones that start there; attribute it
    # to the joint itself
    jw = _per_joint(Wh, owner, skeleton.num_joints)
    jw /= np.maximum(jw.sum(axis=1, keepdims=True), 1e-12)
    return jw, {"handle_matrix": handle_matrix}


def _segment_distance(V, A, B):
    """Distance of points to segments and the parameter: ((n,B), (n,B))."""
    d = B - A
    L2 = np.maximum(np.einsum("bi,bi->b", d, d), 1e-300)
    t = np.clip(((V[:, None, :] - A[None]) * d[None]).sum(-1) / L2, 0.0, 1.0)
    closest = A[None] + t[..., None] * d[None]
    return np.linalg.norm(V[:, None, :] - closest, axis=-1), t


def _visible_nearest_bone(V, F, A, B, dist, tpar, candidates: int = 4,
                          samples: int = 4) -> np.ndarray:
    """Per vertex the nearest bone seen from inside the body: (n,) int.

    The plainly nearest segment is wrong where limbs come close to the body
    (the side of the chest is nearer to the upper arm than to the spine); a
    bone counts only if the straight line from the vertex to its closest point
    stays inside the surface (winding number > 0.5 at a few samples), as in
    the visibility test of Baran and Popovic's heat weights.
    """
    igl = _igl()
    n = len(V)
    order = np.argsort(dist, axis=1)[:, :candidates]                  # (n, c)
    r = np.arange(n)[:, None]
    t = tpar[r, order]
    closest = A[order] + t[..., None] * (B[order] - A[order])         # (n, c, 3)
    s = (np.arange(1, samples + 1) / (samples + 1))[None, None, :, None]
    Q = V[:, None, None, :] + s * (closest[:, :, None, :] - V[:, None, None, :])
    w = igl.fast_winding_number(V, F, Q.reshape(-1, 3)).reshape(n, order.shape[1], samples)
    visible = np.all(w > 0.5, axis=2)
    first = np.argmax(visible, axis=1)
    # no visible bone (rare: a vertex in a fold): keep the nearest one
    first = np.where(visible.any(axis=1), first, 0)
    return order[np.arange(n), first]


def _bind_laplacian(V, F, bones, skeleton, params, quiet, path, timings):
    igl = _igl()
    t = time.perf_counter()
    A, B = bones.points[bones.edges[:, 0]], bones.points[bones.edges[:, 1]]
    dist, tpar = _segment_distance(V, A, B)
    nearest = _visible_nearest_bone(V, F, A, B, dist, tpar)
    r = np.arange(len(V))
    # anchors fade out near joints shared by two bones so the Laplacian, not
    # the rigid segments, shapes the skin there (Belyaev 2006: soft anchors)
    degree = np.bincount(bones.edges.ravel(), minlength=len(bones.points))
    seg_len = np.linalg.norm(B - A, axis=1)
    t_v = tpar[r, nearest]
    end_dist = np.full(len(V), np.inf)
    inner = degree[bones.edges[nearest, 0]] > 1
    outer = degree[bones.edges[nearest, 1]] > 1
    end_dist = np.where(inner, np.minimum(end_dist, t_v * seg_len[nearest]), end_dist)
    end_dist = np.where(outer, np.minimum(end_dist, (1 - t_v) * seg_len[nearest]), end_dist)
    radius = np.maximum(dist[r, nearest], 1e-6) * float(params["joint_falloff"])
    s = np.clip(end_dist / radius, 0.0, 1.0) ** 2
    anchor_w = float(params["anchor_weight"]) * np.maximum(s, 1e-3)
    L = igl.cotmatrix(V, F)
    Mass = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_VORONOI)
    Minv = sp.diags(1.0 / Mass.diagonal())
    detail = Minv @ (L @ V)
    normal = (L @ Minv @ L + sp.diags(anchor_w)).tocsc()
    timings["matrices_s"] = time.perf_counter() - t
    t = time.perf_counter()
    SparseLU(normal)
    timings["factor_s"] = time.perf_counter() - t
    vertex_joint = bones.joint[nearest]
    jw = _smoothed_assignment(F, vertex_joint, skeleton.num_joints)
    return jw, {"laplacian": L.tocsr(), "normal_matrix": normal.tocsr(), "detail": detail,
                "anchor_weights": anchor_w, "vertex_joint": vertex_joint}


def _smoothed_assignment(F: np.ndarray, owner: np.ndarray, J: int,
                         iterations: int = 10) -> np.ndarray:
    """Hard vertex->joint labels diffused over the mesh graph: (n, J) LBS weights.

    Used only for the glTF skin of the laplacian method (its own deformation
    does not use weights): a few Jacobi steps of the uniform Laplacian blur
    the seams between bones so the exported LBS bends smoothly.
    """
    n = len(owner)
    E = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    A = sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n)).tocsr()
    A = ((A + A.T) > 0).astype(np.float64) + sp.eye(n)
    step = sp.diags(1.0 / np.asarray(A.sum(axis=1)).ravel()) @ A
    W = np.zeros((n, J))
    W[np.arange(n), owner] = 1.0
    for _ in range(iterations):
        W = step @ W
    return W / W.sum(axis=1, keepdims=True)


def _check_skeleton_inside(V, F, bones: Bones, path, samples: int = 5) -> None:
    """Raise MotionlapError unless every joint and bone sample lies inside the surface.

    TetGen's conforming mesh and the boundary conditions need the handles
    inside the domain; a skeleton in other units or another pose fails here
    with a message instead of deep inside TetGen.
    """
    igl = _igl()
    t = (np.arange(samples + 1) / samples)[:, None, None]
    A, B = bones.points[bones.edges[:, 0]], bones.points[bones.edges[:, 1]]
    Q = np.concatenate([bones.points, (A[None] * (1 - t) + B[None] * t).reshape(-1, 3)])
    w = igl.fast_winding_number(V, F, np.ascontiguousarray(Q))
    outside = np.flatnonzero(w < 0.5)
    if len(outside):
        q = Q[outside[0]]
        raise MotionlapError(
            f"the skeleton is not inside the mesh: {len(outside)} of {len(Q)} joint/bone samples "
            f"lie outside, e.g. at {np.round(q, 4).tolist()} (mesh bounding box "
            f"{np.round(V.min(0), 3).tolist()} .. {np.round(V.max(0), 3).tolist()}); expected "
            "the skeleton's rest pose in the mesh's pose and units", path)


# ------------------------------------------------------------------- front door
def binding_key(V: np.ndarray, F: np.ndarray, skeleton: Skeleton, method: str,
                params: dict) -> str:
    """Hash of everything the binding depends on (mesh, rest pose, method, parameters)."""
    h = hashlib.sha256()
    for a in (np.ascontiguousarray(V, np.float64), np.ascontiguousarray(F, np.int64),
              np.ascontiguousarray(skeleton.rest_positions(), np.float64),
              np.ascontiguousarray(skeleton.parents, np.int64)):
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    h.update("\0".join(skeleton.names).encode())
    h.update(json.dumps({"method": method, "params": params, "v": CACHE_VERSION},
                        sort_keys=True).encode())
    return h.hexdigest()[:32]


def bind(V: np.ndarray, F: np.ndarray, skeleton: Skeleton, method: str = "biharmonic",
         params: dict | None = None, cache_dir: str | None | bool = None,
         quiet: bool = False, path: str | None = None) -> Binding:
    """Bind a closed mesh to a skeleton rest pose (cached on disk).

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
        Closed, manifold, not self-intersecting (checked before TetGen).
    skeleton : Skeleton
        Rest pose matching the mesh, same units.
    method : {"bbw", "biharmonic", "laplacian"}
    params : dict, optional
        Overrides of :data:`DEFAULT_PARAMS` for the method.
    cache_dir : str, optional
        Folder of cached bindings (default :func:`toolkit.paths.cache_dir`,
        ``~/.cache/motionlap``); ``False`` disables the cache.
    quiet : bool
        No progress on stderr.
    path : str, optional
        The mesh file (named in errors).

    Returns
    -------
    Binding
    """
    if method not in METHODS:
        raise MotionlapError(f"unknown skinning method {method!r}: expected one of {METHODS}")
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    p = dict(DEFAULT_PARAMS[method])
    p.update(params or {})
    key = binding_key(V, F, skeleton, method, p)
    cache_file = None
    if cache_dir is not False:
        cache_file = os.path.join(cache_dir or motionlap_cache_dir(), f"bind-{method}-{key}.npz")
        b = _load_cached(cache_file, quiet)
        if b is not None:
            return b
    b = _bind_fresh(V, F, skeleton, method, p, quiet, path)
    if cache_file is not None:
        try:
            b.save(cache_file)
        except OSError as e:  # an unwritable cache slows the next run, nothing more
            _progress(f"could not write the binding cache {cache_file}: {e}", quiet)
    return b


def _load_cached(cache_file: str, quiet: bool) -> Binding | None:
    """The binding cached in ``cache_file``, or None (missing, corrupt or stale)."""
    if not os.path.isfile(cache_file):
        return None
    t = time.perf_counter()
    try:
        b = Binding.load(cache_file)
    except Exception:  # a corrupt or stale cache is rebuilt, not fatal
        return None
    b.timings = dict(b.timings, cached=True, load_s=time.perf_counter() - t)
    _progress(f"binding loaded from cache {cache_file}", quiet)
    return b


def _bind_fresh(V, F, skeleton: Skeleton, method: str, params: dict, quiet: bool,
                path: str | None) -> Binding:
    """Check the mesh and the skeleton, then bind with ``method`` (timings per stage)."""
    from .mesh_io import check_for_tetgen
    t0 = time.perf_counter()
    timings = {}
    if method != "laplacian":
        check_for_tetgen(V, F, path)
    else:
        from .mesh_io import check_closed_manifold
        check_closed_manifold(V, F, path)
    timings["check_s"] = time.perf_counter() - t0
    bones = skeleton_bones(skeleton)
    _check_skeleton_inside(V, F, bones, path)
    _progress(f"binding {len(V)} vertices to {len(bones.edges)} bones ({method})...", quiet)
    if method == "bbw":
        jw, data = _bind_bbw(V, F, bones, skeleton.num_joints, params, quiet, path, timings)
    elif method == "biharmonic":
        jw, data = _bind_biharmonic(V, F, bones, skeleton, params, quiet, path, timings)
    else:
        jw, data = _bind_laplacian(V, F, bones, skeleton, params, quiet, path, timings)
    timings["total_s"] = time.perf_counter() - t0
    timings["cached"] = False
    _progress(f"bound in {timings['total_s']:.1f} s", quiet)
    return Binding(method, V, F, skeleton.rest_positions(), jw, data, timings)
