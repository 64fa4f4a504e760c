"""Write a rigged character back as it came, plus one animation on its own joint nodes.

Everything in the file is kept: meshes, materials, images, textures, skins,
extensions, existing animations. Buffers are merged into the GLB's binary
chunk (a ``.gltf`` with external ``.bin`` and images becomes one ``.glb``; the
bytes of every view are unchanged, meshopt-compressed ones included), and the
new animation's keyframes are appended. ``decompress=True`` writes the
meshopt views decoded (and drops ``EXT_meshopt_compression``) for tools that
cannot read it (Blender's importer).

The animation: for every joint node, the local transform at each frame,
``inverse(world of the node's parent) @ world of the joint``, as translation,
rotation and scale channels (LINEAR); a channel whose value never differs
from the node's own TRS is left out.
"""
from __future__ import annotations

import copy
import json
import struct

import numpy as np

from motionlap.toolkit.rotations import matrix_to_quat

from .gltf_doc import GltfDocument
from .rig import Rig

FLOAT = 5126
COMPONENTS_OUT = {5121: "<u1", 5123: "<u2", 5126: "<f4"}
MESHOPT = "EXT_meshopt_compression"


def _pad(data: bytes, align: int = 4, fill: bytes = b"\0") -> bytes:
    return data + fill * (-len(data) % align)


class _Binary:
    """The output's buffer 0: kept bytes first, new views appended (4-byte aligned)."""

    def __init__(self):
        self.parts: list[bytes] = []
        self.size = 0

    def add(self, data: bytes, align: int = 8) -> int:
        pad = -self.size % align
        if pad:
            self.parts.append(b"\0" * pad)
            self.size += pad
        offset = self.size
        self.parts.append(data)
        self.size += len(data)
        return offset

    def blob(self) -> bytes:
        return _pad(b"".join(self.parts))


def _is_fallback(buffer: dict) -> bool:
    return bool((buffer.get("extensions") or {}).get(MESHOPT, {}).get("fallback"))


def _merge_buffers(doc: GltfDocument, out: dict, binary: _Binary, decompress: bool) -> None:
    """All buffers with data into buffer 0; meshopt fallbacks after it (or dropped)."""
    buffers = out.get("buffers", [])
    views = out.get("bufferViews", [])
    base, new_index, kept = {}, {}, [None]
    for i, b in enumerate(buffers):
        if _is_fallback(b):
            new_index[i] = len(kept)
            kept.append(b)
        else:
            base[i] = binary.add(doc.buffer(i))
            new_index[i] = 0
    for i, v in enumerate(views):
        ext = (v.get("extensions") or {}).get(MESHOPT)
        if ext is not None and decompress:
            data = doc.view(i)
            stride = ext.get("byteStride") if ext.get("mode") == "ATTRIBUTES" else None
            views[i] = {k: val for k, val in v.items() if k != "extensions"}
            views[i].update(buffer=0, byteOffset=binary.add(data), byteLength=len(data))
            if stride and "byteStride" in v:
                views[i]["byteStride"] = v["byteStride"]
            rest = {k: val for k, val in (v.get("extensions") or {}).items() if k != MESHOPT}
            if rest:
                views[i]["extensions"] = rest
            continue
        b = v.get("buffer", 0)
        if b in base:
            v["byteOffset"] = int(v.get("byteOffset", 0)) + base[b]
        v["buffer"] = new_index[b]
        if ext is not None:
            eb = ext.get("buffer", 0)
            ext["byteOffset"] = int(ext.get("byteOffset", 0)) + base.get(eb, 0)
            ext["buffer"] = new_index[eb]
    if decompress:
        used = {v.get("buffer") for v in views}
        keep = [0] + [k for k in range(1, len(kept)) if k in used]
        remap = {k: n for n, k in enumerate(keep)}
        for v in views:
            v["buffer"] = remap[v["buffer"]]
        kept = [kept[k] for k in keep]
        for key in ("extensionsUsed", "extensionsRequired"):
            if key in out:
                out[key] = [e for e in out[key] if e != MESHOPT]
                if not out[key]:
                    del out[key]
    out["buffers"] = kept


def _embed_images(doc: GltfDocument, out: dict, binary: _Binary) -> None:
    """Images given by URI (files beside a .gltf, data URIs) become buffer views."""
    for i, image in enumerate(out.get("images", [])):
        uri = image.get("uri")
        if uri is None:
            continue
        data, guessed = doc.uri_bytes(uri, f"images[{i}]")
        given = image.get("mimeType")
        mime = given if isinstance(given, str) and given else guessed or "image/png"
        out.setdefault("bufferViews", []).append(
            {"buffer": 0, "byteOffset": binary.add(data), "byteLength": len(data)})
        del image["uri"]
        image["bufferView"] = len(out["bufferViews"]) - 1
        image["mimeType"] = mime


def _normalized(w: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """Rows of weights (n, k) scaled to sum to one exactly in ``dtype`` (float or unorm)."""
    total = w.sum(axis=1, keepdims=True)
    w = np.where(total > 0, w / np.where(total > 0, total, 1.0), w)
    if dtype.kind == "f":
        out = w.astype(dtype)
        top = np.argmax(out, axis=1)
        rows = np.arange(len(out))
        # the largest weight absorbs what rounding to float32 left over
        out[rows, top] += (1.0 - out.astype(np.float64).sum(axis=1)).astype(dtype)
        out[total[:, 0] <= 0] = 0
        return out
    scale = np.iinfo(dtype).max
    raw = w * scale
    out = np.floor(raw).astype(np.int64)
    short = np.where(total[:, 0] > 0, scale - out.sum(axis=1), 0)
    order = np.argsort(-(raw - out), axis=1)     # largest remainders get the missing units
    for r in range(w.shape[1]):
        take = short > r
        out[np.flatnonzero(take), order[take, r]] += 1
    return out.astype(dtype)


def _fix_weights(doc: GltfDocument, out: dict, binary: _Binary) -> None:
    """Weights whose rows do not sum to one (the validator's error) written renormalised.

    Several WEIGHTS_n of a primitive are normalised together; an accessor is
    rewritten once (primitives may share it) into a view of its own.
    """
    done: set[int] = set()
    for mesh in out.get("meshes", []):
        for prim in mesh.get("primitives", []):
            attrs = prim.get("attributes", {})
            names = [f"WEIGHTS_{k}" for k in range(8) if f"WEIGHTS_{k}" in attrs]
            ids = [attrs[n] for n in names]
            if not ids or any(i in done for i in ids):
                continue
            sets = [np.asarray(doc.accessor(i), dtype=np.float64) for i in ids]
            w = np.concatenate(sets, axis=1)
            if np.abs(w.sum(axis=1) - 1).max() < 1e-6 or len({len(s) for s in sets}) > 1:
                continue
            accs = out["accessors"]
            dtype = np.dtype(COMPONENTS_OUT[accs[ids[0]]["componentType"]])
            fixed = _normalized(w, dtype)
            for k, i in enumerate(ids):
                part = np.ascontiguousarray(fixed[:, 4 * k:4 * k + 4])
                out["bufferViews"].append({"buffer": 0, "byteOffset": binary.add(part.tobytes()),
                                           "byteLength": int(part.nbytes)})
                acc = accs[i]
                acc.pop("sparse", None)
                acc.update(bufferView=len(out["bufferViews"]) - 1, byteOffset=0)
                if "min" in acc or "max" in acc:
                    cast = float if dtype.kind == "f" else int
                    acc["min"] = [cast(x) for x in part.min(axis=0)]
                    acc["max"] = [cast(x) for x in part.max(axis=0)]
                done.add(i)


def _decompose(M: np.ndarray):
    """Local transforms (F, 4, 4) -> translation (F, 3), quaternion xyzw (F, 4), scale (F, 3)."""
    L = M[:, :3, :3]
    S = np.linalg.norm(L, axis=1)
    S[np.linalg.det(L) < 0, 0] *= -1          # a mirror: one negative scale
    q = matrix_to_quat(L / S[:, None, :])       # scalar first
    q = np.concatenate([q[:, 1:], q[:, :1]], axis=1)
    # one hemisphere along the clip, so LINEAR interpolation takes the short way
    flip = np.sign(np.sum(q[1:] * q[:-1], axis=1))
    flip[flip == 0] = 1
    q[1:] *= np.cumprod(flip)[:, None]
    return M[:, :3, 3], q, S


def node_locals(rig: Rig, world: np.ndarray) -> np.ndarray:
    """Local transforms of the joint nodes from their world transforms.

    Parameters
    ----------
    rig : Rig
    world : (F, J, 4, 4) float
        Joint world transforms.

    Returns
    -------
    (F, J, 4, 4) float
        ``inverse(parent node world) @ world``: a joint's node parent is its
        parent joint, a static node between them (its node-pose local
        transforms), or the root's fixed parent.
    """
    parent = np.empty_like(world)
    parent[:, 0] = rig.base_world
    parent[:, 1:] = world[:, rig.parents[1:]] @ rig.between[1:]
    return np.linalg.solve(parent, world)


def _add_accessor(out: dict, binary: _Binary, array: np.ndarray, kind: str,
                  minmax: bool = False) -> int:
    array = np.ascontiguousarray(array, dtype="<f4")
    view = {"buffer": 0, "byteOffset": binary.add(array.tobytes()),
            "byteLength": int(array.nbytes)}
    out.setdefault("bufferViews", []).append(view)
    acc = {"bufferView": len(out["bufferViews"]) - 1, "componentType": FLOAT,
           "count": int(len(array)), "type": kind}
    if minmax:
        flat = array.reshape(len(array), -1)
        acc["min"] = [float(x) for x in flat.min(axis=0)]
        acc["max"] = [float(x) for x in flat.max(axis=0)]
    out.setdefault("accessors", []).append(acc)
    return len(out["accessors"]) - 1


def _differs(values: np.ndarray, node_value, tol: float) -> bool:
    return bool(np.abs(values - np.asarray(node_value, dtype=np.float64)).max() > tol)


def _add_animation(rig: Rig, out: dict, binary: _Binary, local: np.ndarray,
                   frame_time: float, name: str) -> None:
    F = local.shape[0]
    times = _add_accessor(out, binary, np.arange(F, dtype=np.float64) * frame_time, "SCALAR",
                          minmax=True)
    samplers, channels = [], []

    def channel(node: int, path: str, values: np.ndarray, kind: str) -> None:
        samplers.append({"input": times, "output": _add_accessor(out, binary, values, kind),
                         "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})

    for j, n in enumerate(rig.nodes):
        node = rig.doc.nodes[int(n)]
        T, q, S = _decompose(local[:, j])
        node_T = node.get("translation", (0, 0, 0))
        node_S = node.get("scale", (1, 1, 1))
        if "matrix" in node:     # an animated node must use TRS: its matrix as TRS, same pose
            m = out["nodes"][int(n)]
            del m["matrix"]
            T0, q0, S0 = _decompose(rig.doc.local_matrix(int(n))[None])
            m["translation"] = [float(x) for x in T0[0]]
            m["rotation"] = [float(x) for x in q0[0]]
            m["scale"] = [float(x) for x in S0[0]]
            node_T, node_S = T0[0], S0[0]
        channel(int(n), "rotation", q, "VEC4")
        # translations are in the parent's units (a 0.01 scale node: centimetres)
        if j == 0 or _differs(T, node_T, 1e-6 * (np.abs(T).max() + 1e-12)):
            channel(int(n), "translation", T, "VEC3")
        if _differs(S, node_S, 1e-6):
            channel(int(n), "scale", S, "VEC3")
    animations = out.setdefault("animations", [])
    taken = {a.get("name") for a in animations}
    final, k = name, 2
    while final in taken:
        final, k = f"{name} ({k})", k + 1
    animations.append({"name": final, "samplers": samplers, "channels": channels})


def rig_glb_bytes(rig: Rig, world: np.ndarray, frame_time: float, name: str,
                  decompress: bool = False) -> bytes:
    """The character's file as a GLB with one animation more.

    Parameters
    ----------
    rig : Rig
    world : (F, J, 4, 4) float
        World transforms of the rig's joints per frame.
    frame_time : float
        Seconds per frame.
    name : str
        The animation's name (made unique among the file's animations).
    decompress : bool
        Write meshopt-compressed views decoded.

    Returns
    -------
    bytes
    """
    doc = rig.doc
    out = copy.deepcopy(doc.json)
    binary = _Binary()
    _merge_buffers(doc, out, binary, decompress)
    _embed_images(doc, out, binary)
    _fix_weights(doc, out, binary)
    _add_animation(rig, out, binary, node_locals(rig, world), frame_time, name)
    blob = binary.blob()
    out["buffers"][0] = {"byteLength": len(blob)}
    gen = out.setdefault("asset", {"version": "2.0"})
    gen["generator"] = (gen.get("generator", "") + " + motionlap").lstrip(" +")
    text = _pad(json.dumps(out, separators=(",", ":")).encode("utf-8"), fill=b" ")
    total = 12 + 8 + len(text) + 8 + len(blob)
    return (struct.pack("<4sII", b"glTF", 2, total)
            + struct.pack("<II", len(text), 0x4E4F534A) + text
            + struct.pack("<II", len(blob), 0x004E4942) + blob)
