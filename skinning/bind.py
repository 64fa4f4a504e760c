"""Bind a closed mesh to a skeleton rest pose and deform it from joint positions.

Three methods, all driven by (F, J, 3) joint positions (the solver's output):

``bbw``
    Bounded biharmonic weights (Jacobson et al. 2011, "Bounded biharmonic
    weights for real-time deformation") on a tet mesh conforming to the bones,
    used for linear blend skinning. Bone rotations come from positions
    (:func:`joint_transforms`, on :func:`motionlap.toolkit.fitting.global_rotations`:
    swing onto the new bone direction, twist carried from a source motion
    when one is given).
``biharmonic``
    Biharmonic coordinates (Wang et al. 2015, "Linear subspace design for
    real-time shape deformation"): ``V' = W C'`` with point handles at the
    joints, along every bone (they follow the joint positions linearly) and
    off each bone's axis (they follow the bone's frame: the rotations
    :func:`joint_transforms` fits to the positions, twist from the twist
    source when there is one).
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

from motionlap.toolkit.errors import MotionlapError, optional_import
from motionlap.toolkit.factor import SparseLU, single_thread_blas
from motionlap.toolkit.fitting import global_rotations, zero_offsets
from motionlap.toolkit.paths import cache_dir as motionlap_cache_dir
from motionlap.toolkit.skeleton import Motion, Skeleton

CACHE_VERSION = 3


@dataclass(frozen=True)
class SkinningMethod:
    """One way to bind a mesh and deform it: a new method is one of these, registered.

    Attributes
    ----------
    name : str
        As ``--method`` takes it.
    params : dict
        Default parameters. They are part of the cache key (:func:`binding_key`):
        the biharmonic off-axis handles came with three new ones, so biharmonic
        bindings cached before them have another key.
    data_keys : tuple of str
        The arrays a binding holds (``Binding.data``); a cache file without
        them is of an older layout and is rebuilt, not misread.
    on_tets : bool
        Bound on a tetrahedral mesh of the inside (TetGen), else on the surface.
    bind : callable
        ``(V, F, bones, skeleton, params, quiet, path, timings) -> (joint_weights, data)``.
    deform : callable
        ``(binding, positions (F, J, 3), skeleton, twist_source) -> (F, n, 3)``.
    """

    name: str
    params: dict
    data_keys: tuple
    on_tets: bool
    bind: object
    deform: object


#: The registered methods by name (:func:`register_method`).
SKINNING_METHODS: dict[str, SkinningMethod] = {}


def register_method(method: SkinningMethod) -> SkinningMethod:
    """Add a skinning method (``bind(..., method=name)``, ``--method name``)."""
    SKINNING_METHODS[method.name] = method
    return method


def _igl():
    return optional_import("igl", "binding a mesh")


def _tetgen():
    return optional_import("igl.copyleft.tetgen", "tet meshing (igl.copyleft.tetgen)")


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
        Method-specific arrays (``handle_matrix`` and ``frame_joints`` for
        biharmonic; anchors, bone of vertex, Laplacian for laplacian).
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
    _handle_matrix32: np.ndarray | None = field(default=None, repr=False)

    # ------------------------------------------------------------ deformation
    def deform(self, positions: np.ndarray, skeleton: Skeleton | None = None,
               twist_source: Motion | None = None) -> np.ndarray:
        """Deformed vertices from joint positions.

        Parameters
        ----------
        positions : (F, J, 3) or (J, 3) float
            Global joint positions (End Sites included), skeleton order.
        skeleton : Skeleton
            Needed for the bone rotations from positions (every method but a
            ``biharmonic`` binding made with ``off_axis_rings=0``).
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
        out = SKINNING_METHODS[self.method].deform(self, P, skeleton, twist_source)
        return out[0] if single else out

    def _biharmonic(self, P: np.ndarray, skeleton: Skeleton | None,
                    twist_source: Motion | None) -> np.ndarray:
        """``V' = W C'`` folded onto the joints: (F, J, 3) positions -> (F, n, 3).

        ``handle_matrix`` (n, J + 3 k) acts on the joint positions stacked
        over the rotation columns of the k ``frame_joints``: an off-axis
        handle at ``R_j o + P_j`` splits into its joint's position (first J
        columns) and ``R_j o``, whose weighted rest offsets are the columns
        ``J + 3 i + b`` (``frame_joints[i] = j``, rest axis b), so that
        ``X[J + 3 i + b, a] = R_j[a, b]``.
        """
        M, fj = self.data["handle_matrix"], self.data["frame_joints"]
        X = P
        if len(fj):
            if skeleton is None:
                raise ValueError("method 'biharmonic' needs the skeleton (off-axis handles "
                                 "follow the bone rotations)")
            R, _ = joint_transforms(skeleton, P, twist_source)
            X = np.concatenate([P, np.swapaxes(R[:, fj], 2, 3).reshape(len(P), -1, 3)],
                               axis=1)
        if len(P) == 1:
            # one frame (the viewer's drag): a float32 copy of the dense (n, J + 3k)
            # matrix read once, on one BLAS thread: 1 ms where the threaded float64
            # product took 8-24 ms on two busy cores (positions to 1e-7 relative)
            if self._handle_matrix32 is None:
                self._handle_matrix32 = np.ascontiguousarray(M, dtype=np.float32)
            with single_thread_blas():
                out = self._handle_matrix32 @ X[0].astype(np.float32)
            return out.astype(np.float64)[None]
        # many frames: one GEMM (n, J + 3k) @ (J + 3k, 3F)
        out = M @ np.moveaxis(X, 0, 1).reshape(X.shape[1], -1)
        return np.moveaxis(out.reshape(len(M), len(P), 3), 1, 0)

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
        from motionlap.toolkit.atomic import atomic_path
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
        """Read a binding written by :meth:`save`.

        Raises
        ------
        ValueError
            The file is of another cache version or lacks its method's
            arrays (:data:`DATA_KEYS`): an older layout, to be rebuilt.
        """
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
            known = SKINNING_METHODS.get(meta["method"])
            missing = [k for k in (known.data_keys if known else ()) if k not in data]
            if missing:
                raise ValueError(f"cached {meta['method']} binding without {missing}")
            b = cls(meta["method"], z["V"], z["F"], z["rest_joints"], z["joint_weights"], data,
                    dict(meta["timings"]))
        return b


def joint_transforms(skeleton: Skeleton, positions: np.ndarray,
                     twist_source: Motion | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Rigid transform of every joint from rest to posed, from positions.

    The rotations of :func:`motionlap.toolkit.fitting.global_rotations` (the fit of
    :func:`motionlap.toolkit.fitting.motion_from_positions`: predict from the parent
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


#: Points per ray where :func:`_off_axis_handles` looks for the first one
#: nearer to another bone: 3 mm steps on a 20 cm ray, so a handle (70 % of
#: the way out) moves by at most 2 mm; 200 steps give the same errors within
#: the tet mesh's noise (0.02 cm) and take 0.6 s longer.
_REACH_SAMPLES = 64


def _off_axis_handles(V: np.ndarray, F: np.ndarray, bones: Bones, rings: int, count: int,
                      depth: float) -> tuple[np.ndarray, np.ndarray]:
    """Point handles off every bone's axis, in rings around it.

    Handles on a bone's line cannot fix the rotation of the flesh about that
    line; ``count`` handles spread evenly around it (4: two perpendicular
    pairs) can. The ``rings`` rings are evenly spaced along the bone (3: at
    1/4, 1/2 and 3/4). Each handle goes out from the bone ``depth`` of the
    way to where its ray leaves the bone's own flesh: the surface, or the
    first point nearer to another bone than to its own, whichever comes
    first. The second limit lets the handles of the spine reach across the
    belly (it follows the spine) but keeps the pelvis's handles out of the
    thighs. Mean error on the bench's combined random poses
    (``skinning/bench.py``, MakeHuman adult): no off-axis handles 2.83 cm;
    one ring of 2 handles 2.12 cm, of 4 handles 1.36 cm; three rings of 4
    1.35 cm, but 2.20 cm (80 cm at worst) out to the surface alone and
    1.52 cm out to the surface but at most twice the depth of the bone.
    Three rings instead of one hold the flesh near the joints: the 60-degree
    leg bend goes from 1.6 to 1.0 mm mean error, the arms forward from 1.4
    to 1.1 mm.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
        The closed surface.
    bones : Bones
    rings : int
        Rings per bone (0: no off-axis handles).
    count : int
        Handles per ring.
    depth : float
        Fraction of the way out, in (0, 1).

    Returns
    -------
    points : (H, 3) float
        Rest positions, inside the surface.
    joint : (H,) int
        The joint whose global transform moves each handle (its bone's joint).
    """
    igl = _igl()
    if rings <= 0 or count <= 0 or not len(bones.edges):
        return np.zeros((0, 3)), np.zeros(0, np.int64)
    A, B = bones.points[bones.edges[:, 0]], bones.points[bones.edges[:, 1]]
    axis = (B - A) / np.linalg.norm(B - A, axis=1, keepdims=True)
    # a perpendicular frame (u, v) per bone, from the world axis least aligned
    # with the bone (any frame works: the handles only need to surround the axis)
    u = np.cross(axis, np.eye(3)[np.argmin(np.abs(axis), axis=1)])
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axis, u)
    angle = 2 * np.pi * np.arange(count) / count
    ring = np.cos(angle)[None, :, None] * u[:, None, :] \
        + np.sin(angle)[None, :, None] * v[:, None, :]                       # (B, count, 3)
    t = np.arange(1, rings + 1) / (rings + 1)
    # handle order: bone, ring, direction
    dirs = np.repeat(ring[:, None], rings, axis=1).reshape(-1, 3)            # (H, 3)
    bone = np.repeat(np.arange(len(bones.edges)), rings * count)
    origin = (A[:, None] + t[None, :, None] * (B - A)[:, None])               # (B, rings, 3)
    origin = np.repeat(origin, count, axis=1).reshape(-1, 3)
    # first surface hit of every ray at once (AABB tree: 0.05 s for 420 rays,
    # against 0.6 s for one igl.ray_mesh_intersect call per ray)
    tree = igl.AABB()
    tree.init(V, F)
    hit, reach, _ = tree.intersect_ray_first(V, F, origin, dirs)
    reach = np.where(hit >= 0, reach, 0.0)
    # along each ray, the first sample nearer to another bone than to its own
    s = reach[:, None] * (np.arange(1, _REACH_SAMPLES + 1) / _REACH_SAMPLES)[None]   # (H, S)
    Q = origin[:, None, :] + s[..., None] * dirs[:, None, :]
    dist, _ = _segment_distance(Q.reshape(-1, 3), A, B)
    dist = dist.reshape(len(dirs), _REACH_SAMPLES, -1)
    own = np.take_along_axis(dist, bone[:, None, None], axis=2)[..., 0]
    dist[np.arange(len(dirs)), :, bone] = np.inf
    crossed = own > dist.min(axis=2)
    first = np.argmax(crossed, axis=1)
    reach = np.where(crossed.any(axis=1), s[np.arange(len(dirs)), first], reach)
    offset = depth * reach
    points = origin + offset[:, None] * dirs
    # a handle within a millimetre-scale of its bone adds nothing but slivers to
    # the tet mesh (toe and finger tips); one outside the surface (from a bone
    # point that is not inside) would not be a tet vertex at all
    keep = offset > 1e-3 * np.linalg.norm(np.ptp(V, axis=0))
    keep &= igl.fast_winding_number(V, F, np.ascontiguousarray(points)) > 0.5
    return points[keep], bones.joint[bone][keep]


def _bind_biharmonic(V, F, bones, skeleton, params, quiet, path, timings):
    igl = _igl()
    J = skeleton.num_joints
    t = time.perf_counter()
    along, S = _handle_samples(bones, int(params["handles_per_bone"]))
    off, off_joint = _off_axis_handles(V, F, bones, int(params["off_axis_rings"]),
                                       int(params["off_axis_per_ring"]),
                                       float(params["off_axis_depth"]))
    handles = np.concatenate([along, off])
    timings["handles_s"] = time.perf_counter() - t
    t = time.perf_counter()
    TV, TT = _tet_mesh(V, F, handles, np.arange(len(handles)), np.zeros((0, 2), np.int64), 0,
                       params["tetgen_flags"], path)
    timings["tetgen_s"] = time.perf_counter() - t
    from scipy.spatial import cKDTree
    dist, idx = cKDTree(TV).query(handles)
    if dist.max() > 1e-9 * np.ptp(V):
        raise MotionlapError("TetGen did not keep the skeleton handles as vertices; is the "
                             "skeleton inside the mesh?", path)
    # The handles along the bones are point handles. The off-axis handles of one
    # joint all move by its rigid transform x -> R_j x + T_j, so they form one
    # region handle (Wang et al. 2015; libigl's S lists of 4 or more vertices):
    # the same constraint as point handles at those places, in 4 weight columns
    # instead of one per handle (300 columns instead of 593 on the adult, the
    # weights in 1.5 s instead of 4.1 s, the same deformation to 2e-13 m). A
    # region needs 4 points; a joint with fewer keeps point handles.
    frame_joints = np.unique(off_joint)
    groups = [np.flatnonzero(off_joint == j) for j in frame_joints]
    selection = [[int(i)] for i in idx[:len(along)]]
    for g in groups:
        members = [int(i) for i in idx[len(along) + g]]
        selection.extend([members] if len(g) >= 4 else [[i] for i in members])
    _progress(f"tet mesh {len(TV)} vertices, {len(TT)} tets ({timings['tetgen_s']:.1f} s); "
              f"biharmonic coordinates for {len(along)} point handles and {len(off)} off the "
              f"bones' axes ({len(selection)} handles)...", quiet)
    t = time.perf_counter()
    W = igl.biharmonic_coordinates(TV, TT, selection, 2)[:len(V)]
    timings["weights_s"] = time.perf_counter() - t
    # V' = W C'. The handles along the bones are C' = S K', K' the distinct
    # points of the posed joints; an off-axis handle h of joint j (rest
    # position r_j) is at R_j (h - r_j) + P_j. Fold both into one matrix on the
    # joint positions stacked over the rotation columns (Binding._biharmonic),
    # so a frame is one product however many handles there are.
    K = len(bones.points)
    pick = np.zeros((K, J))
    first = {}
    for j, k in enumerate(bones.point_of_joint):
        first.setdefault(int(k), j)
    pick[list(first.keys()), list(first.values())] = 1.0
    on_position = W[:, :len(along)] @ S @ pick
    rest = skeleton.rest_positions()
    on_rotation = np.zeros((len(V), 3 * len(frame_joints)))
    # glTF skin: each handle's weight (a region's: its translation column),
    # clamped, summed onto the joint moving it; a joint point's handle moves
    # with the bones that start there, attribute it to the joint itself
    skin = [W[:, :len(along)]]
    owner = [[int(np.flatnonzero(bones.point_of_joint == k)[0]) for k in range(K)],
             np.repeat(bones.joint, int(params["handles_per_bone"]))]
    col = len(along)
    for i, (j, g) in enumerate(zip(frame_joints, groups)):
        if len(g) >= 4:
            # region columns: the images of the rest axes x, y, z and of the
            # origin under the affine map; with T_j = P_j - R_j r_j that is
            # sum_b (w_b - w_1 r_j[b]) R_j[:, b] + w_1 P_j
            Wr = W[:, col:col + 4]
            col += 4
            on_position[:, j] += Wr[:, 3]
            on_rotation[:, 3 * i:3 * i + 3] = Wr[:, :3] - Wr[:, 3:4] * rest[j]
            skin.append(Wr[:, 3:4])
            owner.append([j])
        else:
            Wp = W[:, col:col + len(g)]
            col += len(g)
            on_position[:, j] += Wp.sum(axis=1)
            on_rotation[:, 3 * i:3 * i + 3] = Wp @ (off[g] - rest[j])
            skin.append(Wp)
            owner.append(np.full(len(g), j))
    handle_matrix = np.concatenate([on_position, on_rotation], axis=1)
    jw = _per_joint(np.clip(np.concatenate(skin, axis=1), 0, None),
                    np.concatenate(owner).astype(np.int64), J)
    jw /= np.maximum(jw.sum(axis=1, keepdims=True), 1e-12)
    return jw, {"handle_matrix": handle_matrix, "frame_joints": frame_joints.astype(np.int64)}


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


def bind(V: np.ndarray, F: np.ndarray, skeleton: Skeleton, method: str = "bbw",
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
        Folder of cached bindings (default :func:`motionlap.toolkit.paths.cache_dir`,
        ``~/.cache/motionlap``); ``False`` disables the cache.
    quiet : bool
        No progress on stderr.
    path : str, optional
        The mesh file (named in errors).

    Returns
    -------
    Binding
    """
    if method not in SKINNING_METHODS:
        raise MotionlapError(f"unknown skinning method {method!r}: expected one of "
                             f"{tuple(SKINNING_METHODS)}")
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int64)
    p = dict(SKINNING_METHODS[method].params)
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
    kind = SKINNING_METHODS[method]
    if kind.on_tets:
        check_for_tetgen(V, F, path)
    else:
        from .mesh_io import check_closed_manifold
        check_closed_manifold(V, F, path)
    timings["check_s"] = time.perf_counter() - t0
    bones = skeleton_bones(skeleton)
    _check_skeleton_inside(V, F, bones, path)
    _progress(f"binding {len(V)} vertices to {len(bones.edges)} bones ({method})...", quiet)
    jw, data = kind.bind(V, F, bones, skeleton, params, quiet, path, timings)
    timings["total_s"] = time.perf_counter() - t0
    timings["cached"] = False
    _progress(f"bound in {timings['total_s']:.1f} s", quiet)
    return Binding(method, V, F, skeleton.rest_positions(), jw, data, timings)


# ------------------------------------------------------------------ the methods
def _transforms(skeleton: Skeleton | None, P: np.ndarray, twist_source, method: str):
    if skeleton is None:
        raise ValueError(f"method {method!r} needs the skeleton")
    return joint_transforms(skeleton, P, twist_source)


register_method(SkinningMethod(
    "bbw", {"tetgen_flags": "pq2YQ", "samples_per_bone": 10, "max_iter": 3},
    ("lbs_matrix", "bone_weights"), on_tets=True,
    bind=lambda V, F, bones, skeleton, *rest: _bind_bbw(V, F, bones, skeleton.num_joints,
                                                        *rest),
    deform=lambda b, P, skeleton, twist: lbs(b.data["lbs_matrix"],
                                             *_transforms(skeleton, P, twist, "bbw"))))
register_method(SkinningMethod(
    "biharmonic", {"tetgen_flags": "pq2YQ", "handles_per_bone": 4, "off_axis_rings": 3,
                   "off_axis_per_ring": 4, "off_axis_depth": 0.7},
    ("handle_matrix", "frame_joints"), on_tets=True, bind=_bind_biharmonic,
    deform=lambda b, P, skeleton, twist: b._biharmonic(P, skeleton, twist)))
register_method(SkinningMethod(
    "laplacian", {"anchor_weight": 1.0e4, "joint_falloff": 1.0},
    ("laplacian", "normal_matrix", "detail", "anchor_weights", "vertex_joint"), on_tets=False,
    bind=_bind_laplacian,
    deform=lambda b, P, skeleton, twist: b._laplacian(*_transforms(skeleton, P, twist,
                                                                   "laplacian"))))

#: The method every command and function uses unless told otherwise (``skin``, ``retarget
#: --mesh``, ``view --mesh``, batch, the API): closest to an artist's weights, the fastest
#: frame, and the ``.glb``'s skin reproduces it exactly (see the README's table).
DEFAULT_METHOD = "bbw"
#: The method names, and each one's defaults and arrays (views of :data:`SKINNING_METHODS`).
METHODS = tuple(SKINNING_METHODS)
DEFAULT_PARAMS = {name: m.params for name, m in SKINNING_METHODS.items()}
DATA_KEYS = {name: m.data_keys for name, m in SKINNING_METHODS.items()}
