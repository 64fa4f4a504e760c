"""Export: glTF 2.0 binary (.glb) with a skin and an animation, point caches, mesh sequences.

The .glb is written by hand (JSON chunk + BIN chunk, spec 2.0): one mesh with
POSITION, NORMAL, JOINTS_0 and WEIGHTS_0 (the 4 strongest joint weights per
vertex, renormalised), a skin over every joint of the skeleton (the rest pose
has identity global rotations, so each inverse bind matrix is a translation),
and one animation: the local rotation of every joint and the root translation
per frame (LINEAR). It plays in any glTF viewer; glTF skinning is LBS, so for
the ``biharmonic`` and ``laplacian`` methods the .glb is the LBS
approximation and the point cache holds the exact deformation.
"""
from __future__ import annotations

import json
import os
import struct

import numpy as np

from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.io import write_outputs
from motionlap.toolkit.rotations import matrix_to_quat
from motionlap.toolkit.skeleton import Motion, Skeleton

FLOAT, USHORT, UINT = 5126, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


def top4_weights(W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 4 strongest influences per vertex, renormalised.

    Parameters
    ----------
    W : (n, J) float
        Non-negative joint weights.

    Returns
    -------
    joints : (n, 4) uint16
        Joint indices per vertex, strongest first; slots without weight hold
        joint 0 (as the spec and the validator ask).
    weights : (n, 4) float32
        Rows sum to 1 (to float32 rounding).
    """
    W = np.clip(np.asarray(W, dtype=np.float64), 0.0, None)
    if W.shape[1] < 4:
        W = np.concatenate([W, np.zeros((len(W), 4 - W.shape[1]))], axis=1)
    idx = np.argsort(-W, axis=1, kind="stable")[:, :4]
    w = np.take_along_axis(W, idx, axis=1)
    total = w.sum(axis=1, keepdims=True)
    # a vertex without any weight follows the root
    w = np.where(total > 0, w / np.where(total > 0, total, 1.0), [[1.0, 0, 0, 0]])
    idx = np.where(total > 0, idx, 0)
    w = w.astype(np.float32)
    # fix the float32 rounding so each row sums to 1 within the validator's tolerance
    w[:, 0] += np.float32(1.0) - w.sum(axis=1, dtype=np.float32)
    # the spec wants unused slots as joint 0 with weight 0
    idx = np.where(w > 0, idx, 0)
    return idx.astype(np.uint16), w


def vertex_normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals: (n, 3) float."""
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    N = np.zeros_like(V)
    for k in range(3):
        np.add.at(N, F[:, k], n)
    length = np.linalg.norm(N, axis=1, keepdims=True)
    return np.where(length > 0, N / np.where(length > 0, length, 1.0), [[0.0, 1.0, 0.0]])


class _Buffer:
    """Accumulates binary views and accessors of one glTF buffer."""

    def __init__(self):
        self.chunks, self.views, self.accessors, self.offset = [], [], [], 0

    def add(self, array: np.ndarray, component: int, kind: str, target: int | None = None,
            minmax: bool = False) -> int:
        data = np.ascontiguousarray(array).tobytes()
        pad = (-self.offset) % 4
        if pad:
            self.chunks.append(b"\0" * pad)
            self.offset += pad
        view = {"buffer": 0, "byteOffset": self.offset, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.views.append(view)
        self.chunks.append(data)
        self.offset += len(data)
        count = array.shape[0]
        acc = {"bufferView": len(self.views) - 1, "componentType": component, "count": count,
               "type": kind}
        if minmax:
            flat = array.reshape(count, -1)
            acc["min"] = [float(x) for x in flat.min(axis=0)]
            acc["max"] = [float(x) for x in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def add_bytes(self, data: bytes) -> int:
        """A buffer view of raw bytes (an image), no accessor: its view index."""
        pad = (-self.offset) % 4
        if pad:
            self.chunks.append(b"\0" * pad)
            self.offset += pad
        self.views.append({"buffer": 0, "byteOffset": self.offset, "byteLength": len(data)})
        self.chunks.append(bytes(data))
        self.offset += len(data)
        return len(self.views) - 1

    def blob(self) -> bytes:
        data = b"".join(self.chunks)
        return data + b"\0" * ((-len(data)) % 4)


def glb_bytes(V: np.ndarray, F: np.ndarray, joint_weights: np.ndarray, motion: Motion,
              name: str = "character") -> bytes:
    """A skinned, animated glTF 2.0 binary.

    Parameters
    ----------
    V : (n, 3) float
        Rest vertices, bound in the skeleton's rest pose (identity global
        rotations, joints at ``motion.skeleton.rest_positions()``).
    F : (m, 3) int
    joint_weights : (n, J) float
        LBS weights per joint of ``motion.skeleton``.
    motion : Motion
        Local rotations (F, J, 3, 3) and root translations, on that skeleton.
    """
    sk = motion.skeleton
    J = sk.num_joints
    if joint_weights.shape != (len(V), J):
        raise ValueError(f"joint_weights must be ({len(V)}, {J})")
    # the order of the buffer's views: mesh, inverse bind matrices, animation
    buf = _Buffer()
    primitive = _add_primitive(buf, V, F, joint_weights)
    ibm = _add_inverse_bind_matrices(buf, sk)
    animation = _add_animation(buf, motion)
    binary = buf.blob()
    doc = {
        "asset": {"version": "2.0", "generator": "motionlap skinning"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        # node 0 is the mesh, node j + 1 joint j
        "nodes": [{"name": name, "mesh": 0, "skin": 0}] + _joint_nodes(sk),
        "meshes": [{"name": name, "primitives": [primitive]}],
        "skins": [{"joints": list(range(1, J + 1)), "inverseBindMatrices": ibm, "skeleton": 1}],
        "animations": [animation],
        "buffers": [{"byteLength": len(binary)}],
        "bufferViews": buf.views,
        "accessors": buf.accessors,
    }
    return _pack_glb(doc, binary)


def _add_primitive(buf: _Buffer, V: np.ndarray, F: np.ndarray, joint_weights: np.ndarray) -> dict:
    """The skinned triangle primitive: positions, normals, the top 4 joints and weights."""
    joints, weights = top4_weights(joint_weights)
    attributes = {
        "POSITION": buf.add(V.astype(np.float32), FLOAT, "VEC3", ARRAY_BUFFER, minmax=True),
        "NORMAL": buf.add(vertex_normals(V, F).astype(np.float32), FLOAT, "VEC3", ARRAY_BUFFER),
        "JOINTS_0": buf.add(joints, USHORT, "VEC4", ARRAY_BUFFER),
        "WEIGHTS_0": buf.add(weights, FLOAT, "VEC4", ARRAY_BUFFER),
    }
    indices = buf.add(F.astype(np.uint32).reshape(-1), UINT, "SCALAR", ELEMENT_ARRAY_BUFFER,
                      minmax=True)
    return {"attributes": attributes, "indices": indices, "mode": 4}


def _add_inverse_bind_matrices(buf: _Buffer, skeleton: Skeleton) -> int:
    """The skin's inverse bind matrices: translations by minus the rest joint positions."""
    J = skeleton.num_joints
    ibm = np.tile(np.eye(4, dtype=np.float32), (J, 1, 1))
    ibm[:, :3, 3] = -skeleton.rest_positions()
    # glTF matrices are column-major
    return buf.add(np.swapaxes(ibm, 1, 2).reshape(J, 16), FLOAT, "MAT4")


def _joint_nodes(skeleton: Skeleton) -> list[dict]:
    """One node per joint at its rest offset; children as node indices (joint + 1)."""
    children = skeleton.child_lists()
    nodes = []
    for j in range(skeleton.num_joints):
        node = {"name": skeleton.names[j], "translation": [float(x) for x in skeleton.offsets[j]]}
        if children[j]:
            node["children"] = [k + 1 for k in children[j]]
        nodes.append(node)
    return nodes


def _keyframe_quaternions(rotations: np.ndarray) -> np.ndarray:
    """Local rotations (F, J, 3, 3) as glTF quaternions (F, J, 4) xyzw float32."""
    quats = matrix_to_quat(rotations)              # (F, J, 4) scalar-first
    # keep consecutive keys in one hemisphere so LINEAR (slerp) takes the short way
    for f in range(1, len(quats)):
        flip = np.sum(quats[f] * quats[f - 1], axis=-1) < 0
        quats[f, flip] *= -1
    return quats[..., [1, 2, 3, 0]].astype(np.float32)


def _add_animation(buf: _Buffer, motion: Motion) -> dict:
    """The animation: every joint's local rotation (End Sites excepted), the root's path."""
    sk = motion.skeleton
    times = (np.arange(motion.num_frames) * float(motion.frame_time)).astype(np.float32)
    t_acc = buf.add(times, FLOAT, "SCALAR", minmax=True)
    xyzw = _keyframe_quaternions(motion.rotations)
    samplers, channels = [], []

    def animate(output: int, node: int, path: str) -> None:
        samplers.append({"input": t_acc, "output": output, "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})

    for j in range(sk.num_joints):
        if not sk.end_site[j]:
            animate(buf.add(np.ascontiguousarray(xyzw[:, j]), FLOAT, "VEC4"), j + 1, "rotation")
    animate(buf.add(motion.translations[:, 0].astype(np.float32), FLOAT, "VEC3"), 1,
            "translation")
    return {"name": "motion", "samplers": samplers, "channels": channels}


def _pack_glb(doc: dict, binary: bytes) -> bytes:
    """The GLB container: header, JSON chunk (space-padded), BIN chunk (4-byte aligned)."""
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * ((-len(text)) % 4)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return (struct.pack("<4sII", b"glTF", 2, total)
            + struct.pack("<I4s", len(text), b"JSON") + text
            + struct.pack("<I4s", len(binary), b"BIN\0") + binary)


def glb_payload(path: str | os.PathLike, V, F, joint_weights, motion: Motion) -> bytes:
    """:func:`glb_bytes` for the file ``path`` (its stem names the character)."""
    return glb_bytes(np.asarray(V, np.float64), np.asarray(F, np.int64), joint_weights, motion,
                     name=os.path.splitext(os.path.basename(os.fspath(path)))[0] or "character")


def write_glb(path: str | os.PathLike, V, F, joint_weights, motion: Motion) -> None:
    """Write :func:`glb_bytes` atomically."""
    write_outputs([(os.fspath(path), glb_payload(path, V, F, joint_weights, motion))])


def point_cache_payload(vertices: np.ndarray, F: np.ndarray, frame_time: float | None = None):
    """The point cache as a :func:`motionlap.toolkit.io.write_outputs` payload (writes an ``.npz``).

    ``vertices`` (F,V,3) float32, ``faces`` (M,3) int32, uncompressed: float32
    keeps a 13k-vertex, 1000-frame clip near 160 MB; positions round to ~1e-7
    relative, far below a millimetre on a body.
    """
    arrays = {"vertices": np.asarray(vertices, dtype=np.float32),
              "faces": np.asarray(F, dtype=np.int32)}
    if frame_time is not None:
        arrays["frame_time"] = np.float64(frame_time)

    def write(fh) -> None:
        np.savez(fh, **arrays)
    return write


def write_point_cache(path: str | os.PathLike, vertices: np.ndarray, F: np.ndarray,
                      frame_time: float | None = None) -> None:
    """Per-frame point cache (.npz), written atomically: see :func:`point_cache_payload`."""
    write_outputs([(os.fspath(path), point_cache_payload(vertices, F, frame_time))])


def sequence_payloads(folder: str | os.PathLike, vertices: np.ndarray, F: np.ndarray,
                      fmt: str = "obj") -> list[tuple[str, object]]:
    """One mesh per frame, ``frame_00000.obj`` ...: ``(path, writer)`` outputs for
    :func:`motionlap.toolkit.io.write_outputs`, so the frames land with the command's other outputs,
    all or none; each writer exports its frame when called (memory: one frame at a time)."""
    from .mesh_io import mesh_writer
    if fmt not in ("obj", "ply"):
        raise MotionlapError(f"unknown sequence format {fmt!r}: expected obj or ply")
    folder = os.fspath(folder)
    return [(os.path.join(folder, f"frame_{f:05d}.{fmt}"), mesh_writer(Vf, F, fmt))
            for f, Vf in enumerate(vertices)]
