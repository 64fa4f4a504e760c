"""A glTF 2.0 document as it is on disk: the JSON, its buffers, typed accessors, node transforms.

Reads ``.gltf`` (external or ``data:`` buffers), ``.glb`` and ``.vrm`` (a GLB)
into :class:`GltfDocument`. Accessors come back as numpy arrays with the
spec's rules applied: ``byteStride``, normalized integers to floats, sparse
substitutions, accessors without a buffer view (zeros). Buffer views under
``EXT_meshopt_compression`` are decoded with meshoptimizer's decoder (the
``meshopt`` package, imported when a file needs it); ``KHR_mesh_quantization``
needs nothing more than the normalized-integer rule. Draco primitives
(``KHR_draco_mesh_compression``) are decoded by :meth:`GltfDocument.draco_attributes`
with ``DracoPy``.

Every malformed file is a :class:`motionlap.toolkit.errors.MotionlapError` naming the file
and what is wrong (the JSON pointer of the bad element), never a traceback.
Reference: the glTF 2.0 specification (Khronos), sections 3.6 (buffers,
accessors) and 3.5 (nodes, transforms).
"""
from __future__ import annotations

import base64
import json
import os
import struct
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from motionlap.toolkit.errors import MissingDependency, MotionlapError, optional_import
from motionlap.toolkit.inputs import (ALLOW_OUTSIDE_ENV, MAX_ABS_VALUE, check_regular_file,
                                      read_bytes)
from motionlap.toolkit.jsonio import load_json_with_lines
from motionlap.toolkit.rotations import quat_to_matrix

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A
CHUNK_BIN = 0x004E4942
COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
              5125: np.uint32, 5126: np.float32}
#: components per element of an accessor type
TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
#: the extensions a file may require: the geometry ones are decoded, the others (materials,
#: texture formats, lights) change nothing this reader reads and are kept as they are
DECODED_EXTENSIONS = {"EXT_meshopt_compression", "KHR_mesh_quantization",
                      "KHR_draco_mesh_compression", "KHR_materials_unlit",
                      "KHR_texture_transform", "EXT_texture_webp", "KHR_texture_basisu",
                      "KHR_materials_emissive_strength", "KHR_lights_punctual",
                      "KHR_materials_pbrSpecularGlossiness", "KHR_materials_transmission",
                      "KHR_materials_clearcoat", "KHR_materials_sheen",
                      "KHR_materials_specular", "KHR_materials_ior", "KHR_materials_volume",
                      "KHR_materials_variants", "KHR_materials_iridescence",
                      "KHR_materials_anisotropy", "KHR_materials_dispersion",
                      "EXT_mesh_gpu_instancing"}
#: readers keep only what they understand; these extensions change geometry we read
GEOMETRY_EXTENSIONS = {"EXT_meshopt_compression", "KHR_draco_mesh_compression",
                       "KHR_mesh_quantization"}
MAX_FILE_BYTES = 1 << 30
#: Nodes of one document (joints, meshes, cameras...): each is read and walked.
MAX_NODES = 100_000
#: The largest accessor without a buffer view (its elements are zeros, or sparse values on
#: zeros): a count is only a number in the JSON, and zeros for 2e8 of them are gigabytes.
MAX_VIEWLESS_ACCESSOR_BYTES = 1 << 28


#: MIME types of image files, by extension (a URI without ``mimeType``).
MIME_OF_SUFFIX = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg",
                  ".webp": "image/webp", ".ktx2": "image/ktx2"}


def _unpack_glb(data: bytes, path: str) -> tuple[dict, bytes | None]:
    if len(data) < 20:
        raise MotionlapError("truncated GLB header: expected 12 bytes + a JSON chunk", path)
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    if magic != GLB_MAGIC or version != 2:
        raise MotionlapError(f"not a glTF 2.0 binary (magic {magic!r}, version {version})", path)
    if length > len(data):
        raise MotionlapError(f"truncated GLB: header says {length} bytes, file has {len(data)}",
                             path)
    offset, doc, binary = 12, None, None
    while offset + 8 <= length:
        size, kind = struct.unpack_from("<II", data, offset)
        chunk = data[offset + 8:offset + 8 + size]
        if len(chunk) != size:
            raise MotionlapError(f"truncated GLB chunk at byte {offset}", path)
        if kind == CHUNK_JSON and doc is None:
            doc = _parse_json(chunk, path)
        elif kind == CHUNK_BIN and binary is None:
            binary = chunk
        offset += 8 + size
    if doc is None:
        raise MotionlapError("GLB without a JSON chunk", path)
    return doc, binary


def _parse_json(raw: bytes, path: str) -> dict:
    try:
        doc = load_json_with_lines(raw.decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        line = getattr(e, "lineno", None)
        raise MotionlapError(f"invalid glTF JSON: {e}", path, line) from None
    except MotionlapError as e:          # nesting too deep, a duplicate key
        raise MotionlapError(f"invalid glTF JSON: {e.message}", path, e.line) from None
    if not isinstance(doc, dict):
        raise MotionlapError("expected a glTF JSON object", path)
    _check_schema(doc, path)
    return doc


_INDEX, _COUNT, _NUMBERS, _TEXT, _LIST, _DICT = "index", "count", "numbers", "text", "list", "dict"
_TEXTS = "texts"
#: the document's own fields this reader uses, and what each must be
TOP = {"asset": _DICT, "extensions": _DICT, "extensionsUsed": _TEXTS,
       "extensionsRequired": _TEXTS, "scene": _INDEX}
#: the fields this reader uses, by top-level list, and what each must be
SCHEMA = {
    "buffers": {"byteLength": _COUNT, "uri": _TEXT, "extensions": _DICT},
    "bufferViews": {"buffer": _INDEX, "byteOffset": _COUNT, "byteLength": _COUNT,
                    "byteStride": _COUNT, "extensions": _DICT},
    "accessors": {"bufferView": _INDEX, "byteOffset": _COUNT, "componentType": _COUNT,
                  "count": _COUNT, "type": _TEXT, "sparse": _DICT},
    "nodes": {"children": _LIST, "mesh": _INDEX, "skin": _INDEX, "matrix": _NUMBERS,
              "translation": _NUMBERS, "rotation": _NUMBERS, "scale": _NUMBERS,
              "name": _TEXT, "extensions": _DICT},
    "skins": {"joints": _LIST, "inverseBindMatrices": _INDEX, "skeleton": _INDEX},
    "meshes": {"primitives": _LIST},
    "materials": {"pbrMetallicRoughness": _DICT, "extensions": _DICT},
    "textures": {"source": _INDEX, "extensions": _DICT},
    "animations": {"channels": _LIST, "samplers": _LIST, "name": _TEXT},
    "images": {"uri": _TEXT, "bufferView": _INDEX, "mimeType": _TEXT},
    "scenes": {"nodes": _LIST},
}
#: the indices that name an item of another list: it must exist (a dangling one was
#: written out as it was)
REFERENCES = {("bufferViews", "buffer"): "buffers", ("accessors", "bufferView"): "bufferViews",
              ("images", "bufferView"): "bufferViews", ("textures", "source"): "images",
              ("skins", "inverseBindMatrices"): "accessors", ("nodes", "mesh"): "meshes",
              ("nodes", "skin"): "skins"}
#: The interpolations of glTF 2.0 (another is refused, not read as LINEAR).
INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")
#: ... and inside the lists of those
INNER = {("meshes", "primitives"): {"attributes": _DICT, "indices": _INDEX, "mode": _COUNT,
                                    "material": _INDEX, "extensions": _DICT,
                                    "targets": _LIST},
         ("animations", "channels"): {"sampler": _INDEX, "target": _DICT},
         ("materials", "pbrMetallicRoughness"): {"baseColorFactor": _NUMBERS,
                                                 "baseColorTexture": _DICT},
         ("animations", "samplers"): {"input": _INDEX, "output": _INDEX,
                                      "interpolation": _TEXT}}


def _is(value, kind: str) -> bool:
    integer = isinstance(value, int) and not isinstance(value, bool)
    if kind in (_INDEX, _COUNT):
        return integer and 0 <= value < 2 ** 53
    if kind == _NUMBERS:
        # the limit of every length the tool reads (glTF is metres or centimetres: the shared
        # characters stay under 100; a scale of 1e200 broke the SVD of a decomposition)
        return isinstance(value, list) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) <= MAX_ABS_VALUE
            for v in value)
    if kind == _TEXTS:
        return isinstance(value, list) and all(isinstance(v, str) for v in value)
    return isinstance(value, {_TEXT: str, _LIST: list, _DICT: dict}[kind])


_WHAT = {_INDEX: "an index (a whole number from 0)", _COUNT: "a whole number from 0",
         _NUMBERS: f"a list of numbers, none non-finite (NaN, inf) or beyond {MAX_ABS_VALUE:g}",
         _TEXTS: "a list of strings",
         _TEXT: "a string", _LIST: "a list", _DICT: "an object"}


def _check_fields(item, fields: dict, where: str, path: str) -> None:
    if not isinstance(item, dict):
        raise MotionlapError(f"{where}: expected an object", path)
    for key, kind in fields.items():
        if key in item and not _is(item[key], kind):
            raise MotionlapError(f"{where}.{key}: expected {_WHAT[kind]}, got "
                                 f"{json.dumps(item[key])[:40]}", path, getattr(item, "line",
                                                                                None))


def _check_schema(doc: dict, path: str) -> None:
    """The types of every field the reader uses (a file's values checked once, here)."""
    _check_fields(doc, TOP, "the document", path)
    for key, fields in SCHEMA.items():
        items = doc.get(key, [])
        if not isinstance(items, list):
            raise MotionlapError(f"'{key}' must be a list", path)
        for i, item in enumerate(items):
            _check_fields(item, fields, f"{key}[{i}]", path)
            for (outer, inner), sub in INNER.items():
                if outer != key or inner not in item:
                    continue
                if isinstance(item[inner], dict):        # one object (a material's PBR block)
                    _check_fields(item[inner], sub, f"{key}[{i}].{inner}", path)
                else:
                    for k, part in enumerate(item[inner]):
                        _check_fields(part, sub, f"{key}[{i}].{inner}[{k}]", path)
    for (key, field_), target in REFERENCES.items():
        n = len(doc.get(target, []))
        for i, item in enumerate(doc.get(key, [])):
            if field_ in item and not item[field_] < n:
                raise MotionlapError(f"{key}[{i}].{field_} names {target}[{item[field_]}]: "
                                     f"expected one of the {n} {target}", path)
    for i, node in enumerate(doc.get("nodes", [])):
        for key, n in (("children", None), ("matrix", 16), ("translation", 3), ("rotation", 4),
                       ("scale", 3)):
            value = node.get(key)
            if value is None:
                continue
            if key == "children" and not all(_is(c, _INDEX) for c in value):
                raise MotionlapError(f"nodes[{i}].children: expected node indices", path)
            if n is not None and len(value) != n:
                raise MotionlapError(f"nodes[{i}].{key}: expected {n} numbers", path)
    for i, anim in enumerate(doc.get("animations", [])):
        for k, s in enumerate(anim.get("samplers", [])):
            missing = [f for f in ("input", "output") if f not in s]
            if missing:
                raise MotionlapError(f"animations[{i}].samplers[{k}]: missing "
                                     f"{' and '.join(missing)}", path, getattr(s, "line", None))
            if s.get("interpolation", "LINEAR") not in INTERPOLATIONS:
                raise MotionlapError(f"animations[{i}].samplers[{k}].interpolation: expected one "
                                     f"of {list(INTERPOLATIONS)}, found "
                                     f"{json.dumps(s['interpolation'])[:40]}", path)
        for k, ch in enumerate(anim.get("channels", [])):
            _check_fields(ch.get("target", {}), {"node": _INDEX, "path": _TEXT},
                          f"animations[{i}].channels[{k}].target", path)
    for i, skin in enumerate(doc.get("skins", [])):
        if not all(_is(j, _INDEX) for j in skin.get("joints", [])):
            raise MotionlapError(f"skins[{i}].joints: expected node indices", path)
    for i, mesh in enumerate(doc.get("meshes", [])):
        for k, prim in enumerate(mesh.get("primitives", [])):
            if not all(isinstance(a, str) and _is(v, _INDEX)
                       for a, v in prim.get("attributes", {}).items()):
                raise MotionlapError(f"meshes[{i}].primitives[{k}].attributes: expected "
                                     "accessor indices", path)


def _node_matrix(node: dict, where: str, path: str) -> np.ndarray:
    """The local 4x4 transform of a node: its ``matrix`` or T * R * S."""
    try:
        if "matrix" in node:
            M = np.asarray(node["matrix"], dtype=np.float64)
            if M.shape != (16,):
                raise ValueError("matrix needs 16 numbers")
            M = M.reshape(4, 4).T          # column-major in the file
        else:
            M = np.eye(4)
            t = np.asarray(node.get("translation", (0, 0, 0)), dtype=np.float64)
            q = np.asarray(node.get("rotation", (0, 0, 0, 1)), dtype=np.float64)
            s = np.asarray(node.get("scale", (1, 1, 1)), dtype=np.float64)
            if t.shape != (3,) or q.shape != (4,) or s.shape != (3,):
                raise ValueError("translation, rotation and scale need 3, 4 and 3 numbers")
            M[:3, :3] = quat_xyzw_to_matrix(q) * s
            M[:3, 3] = t
    except (TypeError, ValueError) as e:
        raise MotionlapError(f"{where}: {e}", path) from None
    if not np.all(np.isfinite(M)):
        raise MotionlapError(f"{where}: transform has non-finite numbers (NaN or inf)", path)
    return M


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of glTF quaternions (x, y, z, w), normalised: (..., 4) -> (..., 3, 3)."""
    q = np.asarray(q, dtype=np.float64)
    if np.any(np.linalg.norm(q, axis=-1) < 1e-12):
        raise ValueError("zero-length rotation quaternion")
    return quat_to_matrix(q[..., [3, 0, 1, 2]])       # the project's order: scalar first


class GltfDocument:
    """A glTF file: ``json`` (the document), raw buffers, decoded views and accessors.

    Parameters
    ----------
    path : str or PathLike
        ``.gltf``, ``.glb`` or ``.vrm``.

    Attributes
    ----------
    path : str
    json : dict
        The document as read (never modified by readers).
    glb_binary : bytes or None
        The GLB's BIN chunk (buffer 0 when it has no ``uri``).
    parents : (N,) int
        Parent node of every node, -1 for roots.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = os.fspath(path)
        check_regular_file(self.path)
        size = os.path.getsize(self.path)
        if size > MAX_FILE_BYTES:
            raise MotionlapError(f"{size} bytes: expected a glTF file under "
                                 f"{MAX_FILE_BYTES >> 20} MiB", self.path)
        if os.path.splitext(self.path)[1].lower() == ".fbx":
            from .fbx import fbx_glb      # an FBX character or clip, handed on as glTF

            data = fbx_glb(self.path)
        else:
            data = read_bytes(self.path, MAX_FILE_BYTES)
        if data[:4] == GLB_MAGIC:
            self.json, self.glb_binary = _unpack_glb(data, self.path)
        else:
            self.json, self.glb_binary = _parse_json(data, self.path), None
        if str(self.json.get("asset", {}).get("version", "")).split(".")[0] != "2":
            raise MotionlapError("expected a glTF 2.0 file (asset.version \"2.0\")", self.path)
        self._buffers: dict[int, bytes] = {}
        self._views: dict[int, bytes] = {}
        self.check_required_extensions()
        self.nodes = self._list("nodes")
        self.parents = self._node_parents()
        self._local = [None] * len(self.nodes)
        self._world: np.ndarray | None = None

    # ------------------------------------------------------------------ structure
    def _list(self, key: str) -> list:
        value = self.json.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise MotionlapError(f"'{key}' must be a list of objects", self.path)
        return value

    def fail(self, message: str) -> MotionlapError:
        """A :class:`MotionlapError` about this file (raise it)."""
        return MotionlapError(message, self.path)

    def check_required_extensions(self) -> None:
        """Refuse a file that requires an extension this reader cannot decode."""
        required = self.json.get("extensionsRequired", []) or []
        missing = [e for e in required if e not in DECODED_EXTENSIONS]
        if missing:
            raise self.fail(f"requires the glTF extension {missing[0]}, which motionlap cannot "
                            f"decode (it reads {', '.join(sorted(GEOMETRY_EXTENSIONS))})")

    def _node_parents(self) -> np.ndarray:
        if len(self.nodes) > MAX_NODES:
            raise self.fail(f"{len(self.nodes)} nodes: expected at most {MAX_NODES}")
        parents = np.full(len(self.nodes), -1, dtype=np.int64)
        for i, node in enumerate(self.nodes):
            if not isinstance(node, dict):
                raise self.fail(f"nodes[{i}]: expected an object, found {type(node).__name__}")
            children = node.get("children", []) or []
            if not isinstance(children, list):
                raise self.fail(f"nodes[{i}].children: expected a list of node indices")
            for c in children:
                if not isinstance(c, int) or not 0 <= c < len(self.nodes) or c == i:
                    raise self.fail(f"nodes[{i}].children names node {c!r}: expected "
                                    f"another node index below {len(self.nodes)}")
                if parents[c] >= 0:
                    raise self.fail(f"node {c} has two parents ({parents[c]} and {i}): "
                                    "expected a tree")
                parents[c] = i
        # every node has one parent at most: the ones no root reaches are on a loop (or below
        # one); one pass from the roots down, linear in the nodes
        reached = parents < 0
        frontier = np.flatnonzero(reached)
        children_of = [[] for _ in self.nodes]
        for c in np.flatnonzero(parents >= 0):
            children_of[parents[c]].append(int(c))
        while len(frontier):
            nxt = [c for j in frontier for c in children_of[j]]
            reached[nxt] = True
            frontier = nxt
        if not reached.all():
            raise self.fail(f"node {int(np.flatnonzero(~reached)[0])} is in a loop of "
                            "children: expected a tree")
        return parents

    def node_name(self, i: int) -> str:
        name = self.nodes[i].get("name")
        return name if isinstance(name, str) and name else f"node{i}"

    def local_matrix(self, i: int) -> np.ndarray:
        """Local 4x4 transform of node ``i`` (``matrix`` or TRS)."""
        if self._local[i] is None:
            self._local[i] = _node_matrix(self.nodes[i], f"nodes[{i}]", self.path)
        return self._local[i]

    def world_matrices(self) -> np.ndarray:
        """World 4x4 transforms of every node in the node pose: (N, 4, 4) float."""
        if self._world is None:
            N = len(self.nodes)
            W = np.empty((N, 4, 4))
            done = np.zeros(N, dtype=bool)
            for i in range(N):
                chain = []
                j = i
                while j >= 0 and not done[j]:
                    chain.append(j)
                    j = self.parents[j]
                for k in reversed(chain):
                    p = self.parents[k]
                    W[k] = self.local_matrix(k) if p < 0 else W[p] @ self.local_matrix(k)
                    done[k] = True
            self._world = W
        return self._world

    def scene_nodes(self) -> set[int]:
        """Every node of the default scene (all nodes' trees when there is no scene)."""
        scenes = self._list("scenes")
        if not scenes:
            roots = [i for i in range(len(self.nodes)) if self.parents[i] < 0]
        else:
            s = self.json.get("scene", 0)
            if not isinstance(s, int) or not 0 <= s < len(scenes):
                raise self.fail(f"scene {s!r} is not one of the {len(scenes)} scenes")
            roots = scenes[s].get("nodes", []) or []
        out, stack = set(), list(roots)
        while stack:
            i = stack.pop()
            if not isinstance(i, int) or not 0 <= i < len(self.nodes):
                raise self.fail(f"a scene names node {i!r}: no such node")
            out.add(i)
            stack += self.nodes[i].get("children", []) or []
        return out

    # ------------------------------------------------------------------ data
    def buffer(self, i: int) -> bytes:
        """Bytes of buffer ``i`` (the GLB chunk, a ``data:`` URI or a file beside)."""
        if i in self._buffers:
            return self._buffers[i]
        buffers = self._list("buffers")
        if not 0 <= i < len(buffers):
            raise self.fail(f"buffer {i} does not exist ({len(buffers)} buffers)")
        b = buffers[i]
        uri = b.get("uri")
        if uri is None:
            if (b.get("extensions") or {}).get("EXT_meshopt_compression", {}).get("fallback"):
                raise self.fail(f"buffers[{i}] is a meshopt fallback with no data: its views "
                                "must be decoded from their compressed source")
            if i != 0 or self.glb_binary is None:
                raise self.fail(f"buffers[{i}] has no uri and is not the GLB's binary chunk")
            data = self.glb_binary
        else:
            data, _ = self.uri_bytes(uri, f"buffers[{i}]")
        need = int(b.get("byteLength", 0))
        if len(data) < need:
            raise self.fail(f"buffers[{i}] has {len(data)} bytes where byteLength says {need}")
        if uri is not None and need:
            data = data[:need]       # a file longer than its byteLength: the rest is not ours
        self._buffers[i] = data
        return data

    def uri_bytes(self, uri, where: str) -> tuple[bytes, str]:
        """What a URI of the document holds: a ``data:`` URI decoded, or a file beside it.

        The one place a buffer's or an image's URI is read: the file goes through
        the input checks of every file (a regular file, bounded, opened without
        blocking: :func:`motionlap.toolkit.inputs.read_bytes`).

        Parameters
        ----------
        uri : str
        where : str
            The field, for messages (``"images[2]"``).

        Returns
        -------
        bytes, str
            The contents and their MIME type (from the data URI or the file's
            extension; ``""`` when unknown).
        """
        if not isinstance(uri, str):
            raise self.fail(f"{where}.uri: expected a string, found {type(uri).__name__}")
        if uri.startswith("data:"):
            head, comma, payload = uri.partition(",")
            if not comma:
                raise self.fail(f"{where}: a data URI without its ','")
            try:
                # strict: characters outside the alphabet or a wrong padding are an error,
                # not bytes skipped (whitespace, which some writers wrap with, is dropped)
                data = (base64.b64decode("".join(payload.split()), validate=True)
                        if head.endswith(";base64") else unquote(payload).encode("latin-1"))
            except (ValueError, UnicodeEncodeError):
                raise self.fail(f"{where}: undecodable data URI") from None
            return data, head[5:].split(";")[0]
        file = self.uri_file(uri, where)
        try:
            data = read_bytes(file, MAX_FILE_BYTES)
        except MotionlapError as e:
            raise self.fail(f"{where}: cannot read {uri!r} beside the file ({e.message})") \
                from None
        return data, MIME_OF_SUFFIX.get(file.suffix.lower(), "")

    def uri_file(self, uri: str, where: str) -> Path:
        """The file a (non-``data:``) URI of the document names (:func:`uri_file`)."""
        return uri_file(self.path, uri, where)

    def image_bytes(self, i: int) -> tuple[bytes, str]:
        """The encoded bytes of ``images[i]`` and its MIME type (guessed when not given)."""
        images = self._list("images")
        if not 0 <= i < len(images) or not isinstance(images[i], dict):
            raise self.fail(f"images[{i}] does not exist")
        img = images[i]
        mime = img.get("mimeType") if isinstance(img.get("mimeType"), str) else ""
        if isinstance(img.get("bufferView"), int):
            return self.view(img["bufferView"]), mime
        if img.get("uri") is None:
            raise self.fail(f"images[{i}] has neither a bufferView nor a uri")
        data, guessed = self.uri_bytes(img["uri"], f"images[{i}]")
        return data, mime or guessed

    def view(self, i: int) -> bytes:
        """Bytes of buffer view ``i``, decoded when meshopt-compressed."""
        if i in self._views:
            return self._views[i]
        views = self._list("bufferViews")
        if not 0 <= i < len(views):
            raise self.fail(f"bufferView {i} does not exist ({len(views)} views)")
        v = views[i]
        ext = (v.get("extensions") or {}).get("EXT_meshopt_compression")
        if ext is not None:
            data = self._meshopt_view(i, ext)
        else:
            buf = self.buffer(int(v.get("buffer", -1)))
            start, length = int(v.get("byteOffset", 0)), int(v.get("byteLength", -1))
            if start < 0 or length < 0 or start + length > len(buf):
                raise self.fail(f"bufferViews[{i}] ({start}+{length} bytes) lies outside its "
                                f"buffer of {len(buf)} bytes")
            data = buf[start:start + length]
        self._views[i] = data
        return data

    def _meshopt_view(self, i: int, ext: dict) -> bytes:
        try:
            meshopt = optional_import("meshopt", "EXT_meshopt_compression")
        except MissingDependency as e:
            raise self.fail(f"uses {e.message}") from None
        buf = self.buffer(int(ext.get("buffer", -1)))
        start, length = int(ext.get("byteOffset", 0)), int(ext.get("byteLength", -1))
        count, stride = int(ext.get("count", -1)), int(ext.get("byteStride", -1))
        mode, filt = ext.get("mode"), ext.get("filter", "NONE")
        if start < 0 or length < 0 or start + length > len(buf) or count < 0 or stride <= 0:
            raise self.fail(f"bufferViews[{i}].extensions.EXT_meshopt_compression is out of "
                            "range of its buffer")
        try:
            out = meshopt.decode_gltf_buffer(buf[start:start + length], count, stride, mode,
                                             filt)
        except Exception as e:   # the decoder raises its own types on corrupt data
            raise self.fail(f"bufferViews[{i}]: meshopt data do not decode ({e})") from None
        return np.ascontiguousarray(out).tobytes()

    def accessor(self, i: int) -> np.ndarray:
        """Accessor ``i`` as an array: (count,) or (count, k) (matrices (count, 4, 4)).

        Normalized integers come back as floats in [0, 1] or [-1, 1]; other
        integers keep their type; sparse values are substituted.
        """
        accessors = self._list("accessors")
        if not isinstance(i, int) or not 0 <= i < len(accessors):
            raise self.fail(f"accessor {i!r} does not exist ({len(accessors)} accessors)")
        a = accessors[i]
        where = f"accessors[{i}]"
        try:
            dtype = np.dtype(COMPONENTS[a["componentType"]]).newbyteorder("<")
            k = TYPE_SIZES[a["type"]]
            count = int(a["count"])
        except (KeyError, TypeError, ValueError):
            raise self.fail(f"{where}: expected componentType, type and count") from None
        if count < 0:
            raise self.fail(f"{where}: negative count")
        if "bufferView" in a:
            out = self._strided(a, dtype, k, count, where)
        else:
            if count * k * dtype.itemsize > MAX_VIEWLESS_ACCESSOR_BYTES:
                raise self.fail(f"{where}: {count} elements without a bufferView: expected at "
                                f"most {MAX_VIEWLESS_ACCESSOR_BYTES >> 20} MiB of them")
            out = np.zeros((count, k), dtype=dtype)
        if "sparse" in a:
            out = self._sparse(a["sparse"], out, dtype, k, where)
        if a.get("normalized"):
            if dtype.kind == "f":
                raise self.fail(f"{where}: float components cannot be normalized")
            info = np.iinfo(dtype)
            out = out.astype(np.float64) / info.max
            if info.min < 0:
                out = np.maximum(out, -1.0)
        if a["type"] == "MAT4":
            return out.reshape(count, 4, 4).transpose(0, 2, 1)   # column-major
        return out[:, 0] if k == 1 else out

    def _strided(self, a: dict, dtype, k: int, count: int, where: str) -> np.ndarray:
        view_index = a["bufferView"]
        data = self.view(view_index)
        stride = int(self._list("bufferViews")[view_index].get("byteStride", 0) or 0)
        elem = dtype.itemsize * k
        if stride and not (elem <= stride <= 252 and stride % 4 == 0):
            raise self.fail(f"bufferViews[{view_index}].byteStride {stride} for elements of "
                            f"{elem} bytes ({where}): expected a multiple of 4 from {elem} to 252")
        stride = stride or elem
        offset = int(a.get("byteOffset", 0))
        if count == 0:
            return np.zeros((0, k), dtype=dtype)
        end = offset + stride * (count - 1) + elem
        if offset < 0 or end > len(data):
            raise self.fail(f"{where}: {count} elements of {elem} bytes (stride {stride}) "
                            f"from byte {offset} overrun its view of {len(data)} bytes")
        raw = np.frombuffer(data, dtype=np.uint8, count=end - offset, offset=offset)
        if stride == elem:
            return raw.view(dtype).reshape(count, k).copy()
        rows = np.lib.stride_tricks.as_strided(raw, shape=(count, elem), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(count, k)

    def _sparse(self, sparse: dict, out: np.ndarray, dtype, k: int, where: str) -> np.ndarray:
        try:
            n, ind, val = sparse["count"], sparse["indices"], sparse["values"]
            if not _is(n, _COUNT) or not isinstance(ind, dict) or not isinstance(val, dict):
                raise TypeError("count, indices, values")
            idtype = np.dtype(COMPONENTS[ind["componentType"]]).newbyteorder("<")
            if idtype.kind != "u":     # glTF: UNSIGNED_BYTE, _SHORT or _INT indices only
                raise TypeError("indices")
            idx = np.frombuffer(self.view(ind["bufferView"]), dtype=idtype, count=n,
                                offset=int(ind.get("byteOffset", 0)))
            values = np.frombuffer(self.view(val["bufferView"]), dtype=dtype, count=n * k,
                                   offset=int(val.get("byteOffset", 0))).reshape(n, k)
        except (KeyError, TypeError, ValueError):
            raise self.fail(f"{where}.sparse: expected count, indices and values that fit "
                            "their views") from None
        if n and (idx.max() >= len(out)):
            raise self.fail(f"{where}.sparse: index {int(idx.max())} beyond count {len(out)}")
        out = out.copy()
        out[idx.astype(np.int64)] = values
        return out

    def draco_attributes(self, primitive: dict, where: str) -> dict[str, np.ndarray]:
        """Attributes and ``"indices"`` of a ``KHR_draco_mesh_compression`` primitive."""
        ext = primitive["extensions"]["KHR_draco_mesh_compression"]
        try:
            DracoPy = optional_import("DracoPy", "KHR_draco_mesh_compression")
        except MissingDependency as e:
            raise self.fail(f"{where} uses {e.message}") from None
        try:
            mesh = DracoPy.decode(self.view(ext["bufferView"]))
        except Exception as e:   # DracoPy raises its own types on corrupt data
            raise self.fail(f"{where}: Draco data do not decode ({e})") from None
        out = {"indices": np.asarray(mesh.faces, dtype=np.uint32).reshape(-1)}
        ids = ext.get("attributes", {})
        for name, uid in ids.items():
            if name == "POSITION":
                out[name] = np.asarray(mesh.points, dtype=np.float32)
            else:
                attr = mesh.get_attribute_by_unique_id(uid)
                if attr is None:
                    raise self.fail(f"{where}: Draco attribute {name} (id {uid}) is missing")
                out[name] = np.asarray(attr["data"])
        return out


def uri_file(document: str | os.PathLike, uri: str, where: str) -> Path:
    """The file a (non-``data:``) URI of ``document`` names, beside it: percent-decoded,
    symbolic links resolved, and inside the document's folder (unless
    :data:`~motionlap.toolkit.inputs.ALLOW_OUTSIDE_ENV` allows otherwise)."""
    folder = Path(document).resolve().parent
    name = unquote(uri)
    if "\0" in name:
        raise MotionlapError(f"{where}: a URI with a NUL byte", os.fspath(document))
    file = (folder / name).resolve()
    if os.environ.get(ALLOW_OUTSIDE_ENV) != "1" and not file.is_relative_to(folder):
        raise MotionlapError(f"{where}: the URI {uri[:80]!r} names a file outside the "
                             f"character's folder ({folder}): expected one beside it or below "
                             "(motionlap --allow-outside-files reads it anyway)",
                             os.fspath(document))
    return file


def _document_json(path: str) -> dict:
    """The JSON of a glTF file alone: a ``.gltf``, or a GLB's first chunk (its binary chunk,
    which may be most of the file, is not read)."""
    check_regular_file(path, MAX_FILE_BYTES)
    with open(path, "rb") as fh:        # a regular file (checked): opening it cannot block
        head = fh.read(20)
        if head[:4] != GLB_MAGIC:
            return _parse_json(head + fh.read(), path)
        size, kind = struct.unpack_from("<II", head, 12) if len(head) == 20 else (0, None)
        if kind != CHUNK_JSON:
            raise MotionlapError("GLB without a JSON chunk first", path)
        return _parse_json(fh.read(size), path)


def referenced_files(path: str | os.PathLike) -> list[str]:
    """The files a ``.gltf``/``.glb``/``.vrm`` names by URI (buffers, images), for the output
    rule: an output never overwrites them (entry point ``motionlap.companions``). Only the
    document's JSON is read.

    A file that cannot be read as glTF names none (its reader will say why).
    """
    path = os.fspath(path)
    try:
        doc = _document_json(path)
    except MotionlapError:
        return []
    out = []
    for key in ("buffers", "images"):
        for item in doc.get(key, []):   # the schema checked: lists of objects, uris strings
            uri = item.get("uri")
            if uri is not None and not uri.startswith("data:"):
                try:
                    out.append(os.fspath(uri_file(path, uri, key)))
                except MotionlapError:
                    continue     # refused when read
    return out
