"""FBX characters and clips, read with ufbx and handed on as glTF.

An ``.fbx`` file (binary or ASCII, FBX 6.1 to 7.7) is read by ufbx (the
``ufbx`` package, :func:`fbx_scene`) in the glTF frame: right-handed, Y up,
metres (ufbx converts the file's axes and unit scale in the geometry, the
transforms and the animation). :func:`fbx_glb` then writes it as one
self-contained glTF 2.0 binary in memory, which
:class:`~motionlap.skinning.gltf_doc.GltfDocument` reads as it reads a ``.glb``
(so a rig, a clip, ``info``, ``retarget`` and its ``-o OUT.glb`` are the glTF
code paths):

* every node (its static local transform: pre- and post-rotations, pivots
  and offsets composed by ufbx) except lights and cameras, which are left
  out with nothing under them;
* every mesh, triangulated (fans), split by material, one glTF vertex per
  distinct (position, normal, UV) corner; a skinned mesh's vertices in its
  geometry's frame, a static one's in its node's;
* every skin deformer as a glTF skin: its clusters that weigh on a vertex are
  the joints, their ``geometry_to_bone`` the inverse bind matrices, the 4
  strongest weights of a vertex kept (renormalised). Clusters that move no
  vertex, and bones that are in no cluster (IK targets, poles, roll
  controls: non-deforming control bones) are no joints, so they are not in
  the character's skeleton or its human-bone map;
* a file with bones and no skin (a clip: a HumanIK take) gets one skin of
  its bones, so its skeleton is its bones (not its meshes, lights, cameras
  or helpers);
* every take (animation stack) as a glTF animation of the same name,
  sampled at the file's frame rate from its first to its last frame (the
  nodes' local transforms evaluated by ufbx, so every curve, layer and
  pivot is in them);
* base-colour textures embedded in the file, or found at their path
  (relative to the file first, inside its folder unless
  ``--allow-outside-files``); a texture that is not there is left out.

The ``ufbx`` binding (0.0.5) returns the objects of a scene's elements
without counting the reference it keeps to them, so a second access to an
element whose first Python object was collected reads freed memory; every
element this module takes from it goes through :func:`_own`, which adds the
reference the binding forgot (the objects live as long as the process, a few
kilobytes a file).
"""
from __future__ import annotations

import ctypes
import os

import numpy as np

from motionlap.toolkit.errors import MotionlapError, optional_import
from motionlap.toolkit.inputs import ALLOW_OUTSIDE_ENV, MAX_SAMPLED_KEYS, check_regular_file

from .gltf import FLOAT, UINT, USHORT, ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, _Buffer, \
    _pack_glb, top4_weights

#: Largest FBX file read (bytes).
MAX_FBX_BYTES = 1 << 30
#: A take is sampled at the file's frame rate, or this one when the file states none.
DEFAULT_FPS = 30.0
#: ufbx element types (``ufbx.ElementType``) left out of the glTF.
_LEFT_OUT = ("LIGHT", "CAMERA", "STEREO_CAMERA", "CAMERA_SWITCHER")
_IMAGE_MIME = {b"\x89PNG": "image/png", b"\xff\xd8\xff": "image/jpeg"}

_incref = ctypes.pythonapi.Py_IncRef
_incref.argtypes = [ctypes.py_object]
_incref.restype = None


def _own(obj):
    """The reference the ufbx binding did not count (see the module's text)."""
    if obj is not None:
        _incref(obj)
    return obj


def _all(objects) -> list:
    """A ufbx list as a Python list of owned objects."""
    return [_own(o) for o in objects]


def _ufbx():
    return optional_import("ufbx", "reading FBX")


def fbx_scene(path: str):
    """The FBX file read by ufbx in the glTF frame (right-handed, Y up, metres).

    Raises
    ------
    MotionlapError
        One line naming the file: not a file, too large, or what ufbx found
        wrong (truncated, an unknown version, not FBX).
    """
    ufbx = _ufbx()
    check_regular_file(path)
    size = os.path.getsize(path)
    if size > MAX_FBX_BYTES:
        raise MotionlapError(f"{size} bytes: expected an FBX file under "
                             f"{MAX_FBX_BYTES >> 20} MiB", path)
    try:
        return _own(ufbx.load_file(
            os.fspath(path), target_axes=ufbx.axes_right_handed_y_up, target_unit_meters=1.0,
            space_conversion=ufbx.SpaceConversion.MODIFY_GEOMETRY,
            load_external_files=False, ignore_missing_external_files=True,
            generate_missing_normals=True, file_format=ufbx.FileFormat.FBX,
            no_format_from_extension=True))
    except ufbx.UfbxError as e:
        text = " ".join(str(e).split())
        if type(e).__name__ == "UnknownError":      # what ufbx says of a file cut short
            text += " (a damaged or truncated file?)"
        raise MotionlapError(f"cannot be read as FBX: {text}", path) from None


def _matrix(m) -> np.ndarray:
    """A ufbx ``Matrix`` (4 columns of 3) as a 4x4 array."""
    M = np.eye(4)
    M[:3, :] = np.array([tuple(m.c0), tuple(m.c1), tuple(m.c2), tuple(m.c3)]).T
    return M


def _trs(t) -> tuple[list, list, list]:
    """A ufbx ``Transform``: translation, rotation (x, y, z, w), scale."""
    return list(t.translation), list(t.rotation), list(t.scale)


def _kind(node) -> str:
    return _ufbx().ElementType(int(node.attrib_type)).name


class _Glb:
    """The glTF document being written, and its binary buffer."""

    def __init__(self, name: str):
        self.buf = _Buffer()
        self.doc = {"asset": {"version": "2.0", "generator": f"motionlap from {name}"},
                    "nodes": [], "meshes": [], "materials": [], "skins": [],
                    "animations": [], "images": [], "textures": [], "samplers": []}

    def accessor(self, array, component, kind, target=None, minmax=False) -> int:
        return self.buf.add(array, component, kind, target, minmax)

    def bytes(self) -> bytes:
        doc = {k: v for k, v in self.doc.items() if v != []}
        doc["accessors"], doc["bufferViews"] = self.buf.accessors, self.buf.views
        blob = self.buf.blob()
        doc["buffers"] = [{"byteLength": len(blob)}]
        return _pack_glb(doc, blob)


def fbx_glb(path: str | os.PathLike) -> bytes:
    """An FBX file as a glTF 2.0 binary (see the module's text).

    Parameters
    ----------
    path : str or PathLike

    Returns
    -------
    bytes
        A GLB: nodes, meshes, skins, animations (one per take), embedded textures.
    """
    path = os.fspath(path)
    scene = fbx_scene(path)
    out = _Glb(os.path.basename(path))
    try:
        nodes = [n for n in _all(scene.nodes) if not bool(n.is_root)]
        index = _add_nodes(out, nodes)
        materials = _add_materials(out, scene, path)
        joints_of = _add_skins(out, scene, nodes, index, path)
        _add_meshes(out, nodes, index, materials, joints_of)
        _add_animations(out, scene, nodes, index, path)
    except (ValueError, IndexError, np.linalg.LinAlgError) as e:
        # arrays of the file that do not fit together (ufbx reads what it can)
        raise MotionlapError(f"malformed FBX data: {' '.join(str(e).split())[:200]}",
                             path) from None
    return out.bytes()


def _add_nodes(out: _Glb, nodes: list) -> dict:
    """glTF nodes for the FBX nodes (lights and cameras with nothing under them left out):
    ``{element id: glTF node index}``."""
    kept: set[int] = set()
    for n in reversed(nodes):      # ufbx lists parents before children: leaves first here
        if _kind(n) not in _LEFT_OUT or any(c.element_id in kept for c in _all(n.children)):
            kept.add(n.element_id)
    order = [n for n in nodes if n.element_id in kept]
    index = {n.element_id: i for i, n in enumerate(order)}
    roots = []
    for n in order:
        t, r, s = _trs(n.local_transform)
        node = {"name": n.name or f"node{index[n.element_id]}", "translation": t,
                "rotation": r, "scale": s}
        children = [index[c.element_id] for c in _all(n.children) if c.element_id in index]
        if children:
            node["children"] = children
        parent = _own(n.parent)
        if parent is None or parent.element_id not in index:
            roots.append(index[n.element_id])
        out.doc["nodes"].append(node)
    out.doc["scenes"] = [{"nodes": roots}]
    out.doc["scene"] = 0
    return index


def _image_bytes(texture, folder: str) -> bytes | None:
    """A texture's image: embedded in the file, else the file at its path (relative to the
    FBX's folder first; inside that folder unless ``--allow-outside-files``); None when
    neither is there."""
    content = texture.content
    if content:
        return bytes(content)
    inside = os.path.realpath(folder)
    for name in (texture.relative_filename, texture.filename, texture.absolute_filename):
        if not name:
            continue
        for candidate in (os.path.join(folder, name.replace("\\", "/")), name):
            # a file outside the FBX's folder only when allowed (as a glTF's URIs)
            if os.environ.get(ALLOW_OUTSIDE_ENV) != "1" and os.path.commonpath(
                    [inside, os.path.realpath(candidate)]) != inside:
                continue
            if os.path.isfile(candidate):
                try:
                    with open(candidate, "rb") as fh:
                        return fh.read(1 << 28)
                except OSError:
                    continue
    return None


def _add_materials(out: _Glb, scene, path: str) -> dict:
    """glTF materials (base colour, its texture when there is one): ``{element id: index}``."""
    folder = os.path.dirname(os.path.abspath(path))
    images: dict[int, int | None] = {}
    index = {}
    for mat in _all(scene.materials):
        color = mat.pbr.base_color
        value = list(color.value_vec4) if color.has_value else [0.8, 0.8, 0.8, 1.0]
        factor = [float(np.clip(v, 0, 1)) for v in value]
        entry = {"name": mat.name or f"material{len(index)}",
                 "pbrMetallicRoughness": {"baseColorFactor": factor, "metallicFactor": 0.0,
                                          "roughnessFactor": 0.8}}
        texture = _own(color.texture)
        texture = texture if texture is not None else _own(mat.fbx.diffuse_color.texture)
        if texture is not None:
            if texture.element_id not in images:
                data = _image_bytes(texture, folder)
                mime = next((m for magic, m in _IMAGE_MIME.items()
                             if data is not None and data.startswith(magic)), None)
                images[texture.element_id] = None
                if mime is not None:
                    view = out.buf.add_bytes(data)
                    out.doc["images"].append({"bufferView": view, "mimeType": mime})
                    if not out.doc["samplers"]:
                        out.doc["samplers"].append({})
                    out.doc["textures"].append({"source": len(out.doc["images"]) - 1,
                                                "sampler": 0})
                    images[texture.element_id] = len(out.doc["textures"]) - 1
            if images[texture.element_id] is not None:
                entry["pbrMetallicRoughness"]["baseColorTexture"] = {
                    "index": images[texture.element_id]}
        index[mat.element_id] = len(out.doc["materials"])
        out.doc["materials"].append(entry)
    return index


def _add_skins(out: _Glb, scene, nodes: list, index: dict, path: str) -> dict:
    """glTF skins: one per skin deformer (its clusters that move a vertex), or, in a file
    with bones and no skin, one of its bones. ``{deformer element id: (skin index,
    (num_vertices, J) weights)}``."""
    skins = {}
    for deformer in _all(scene.skin_deformers):
        joints, ibms, columns = [], [], []
        for cluster in _all(deformer.clusters):
            bone = _own(cluster.bone_node)
            weights = np.array(cluster.weights, dtype=np.float64)
            if not np.any(weights > 0):
                continue        # a cluster that moves nothing: not a joint
            if bone is None or bone.element_id not in index:
                raise MotionlapError(f"skin {deformer.name!r}: cluster {cluster.name!r} weighs "
                                     "on vertices but its bone is not in the file: expected "
                                     "every skin cluster linked to a bone node", path)
            joints.append(index[bone.element_id])
            ibms.append(_matrix(cluster.geometry_to_bone))
            columns.append((np.array(cluster.vertices, dtype=np.int64), weights))
        if not joints:
            continue
        skin = len(out.doc["skins"])
        out.doc["skins"].append({
            "name": deformer.name or f"skin{skin}", "joints": joints,
            "inverseBindMatrices": out.accessor(
                np.stack(ibms).transpose(0, 2, 1).reshape(-1, 16).astype(np.float32),
                FLOAT, "MAT4")})
        skins[deformer.element_id] = (skin, columns)
    if not out.doc["skins"]:
        bones = [n for n in nodes if _kind(n) == "BONE" and n.element_id in index]
        if bones:
            ibm = np.stack([np.linalg.inv(_matrix(b.node_to_world)) for b in bones])
            out.doc["skins"].append({
                "name": "bones", "joints": [index[b.element_id] for b in bones],
                "inverseBindMatrices": out.accessor(
                    ibm.transpose(0, 2, 1).reshape(-1, 16).astype(np.float32), FLOAT, "MAT4")})
    return skins


def _triangles(faces: np.ndarray) -> np.ndarray:
    """Fan triangles of polygons ``(first index, count)``: (T, 3) corner indices."""
    first, count = faces[:, 0].astype(np.int64), faces[:, 1].astype(np.int64)
    fans = np.maximum(count - 2, 0)
    face = np.repeat(np.arange(len(faces)), fans)
    k = np.arange(fans.sum()) - np.repeat(np.cumsum(fans) - fans, fans) + 1
    base = first[face]
    return np.stack([base, base + k, base + k + 1], axis=1), face


def _attribute(attr, corners: int, width: int):
    """A ufbx vertex attribute as ``(values (n, width), indices (corners,))``, or None when
    the mesh has none (or an inconsistent one: left out)."""
    if not attr.exists:
        return None
    indices = np.array(attr.indices, dtype=np.int64).reshape(-1)
    values = np.array(attr.values, dtype=np.float64)
    if values.ndim != 2 or values.shape[1] != width:
        return None
    if len(indices) != corners or len(values) == 0 or indices.min(initial=0) < 0 or \
            indices.max(initial=0) >= len(values) or not np.all(np.isfinite(values)):
        return None
    return values, indices


def _add_meshes(out: _Glb, nodes: list, index: dict, materials: dict, skins: dict) -> None:
    """glTF meshes for the nodes that show one (see the module's text)."""
    for n in nodes:
        mesh = _own(n.mesh)
        if mesh is None or n.element_id not in index:
            continue
        faces = np.array(mesh.faces, dtype=np.int64).reshape(-1, 2)
        tris, face = _triangles(faces)
        if len(tris) == 0:
            continue
        corner_vertex = np.array(mesh.vertex_indices, dtype=np.int64)
        positions = np.array(mesh.vertices, dtype=np.float64).reshape(-1, 3)
        if len(positions) == 0 or tris.max() >= len(corner_vertex) or \
                corner_vertex.max(initial=0) >= len(positions):
            continue
        normal = _attribute(mesh.vertex_normal, len(corner_vertex), 3)
        uv = _attribute(mesh.vertex_uv, len(corner_vertex), 2)
        keys = [corner_vertex] + [a[1] for a in (normal, uv) if a is not None]
        used = np.unique(tris)
        rows = np.stack([k[used] for k in keys], axis=1)
        # one integer per (position, normal, UV) corner: a 1-D unique is ten times faster
        code = np.ravel_multi_index(rows.T, rows.max(axis=0) + 1)
        _, first, inverse = np.unique(code, return_index=True, return_inverse=True)
        unique = rows[first]
        remap = np.zeros(len(corner_vertex), dtype=np.int64)
        remap[used] = inverse.reshape(-1)
        vertex = unique[:, 0]
        deformers = _all(mesh.skin_deformers)
        skin = next((skins[d.element_id] for d in deformers if d.element_id in skins), None)
        P = positions[vertex]
        if skin is None:        # a static mesh is in its node's frame
            G = _matrix(n.geometry_to_node)
            P = P @ G[:3, :3].T + G[:3, 3]
        attributes = {"POSITION": out.accessor(P.astype(np.float32), FLOAT, "VEC3",
                                               ARRAY_BUFFER, minmax=True)}
        if normal is not None:
            N = normal[0][unique[:, 1]]
            if skin is None:
                N = N @ np.linalg.inv(G[:3, :3])
            N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-12)
            attributes["NORMAL"] = out.accessor(N.astype(np.float32), FLOAT, "VEC3",
                                                ARRAY_BUFFER)
        if uv is not None:
            T = uv[0][unique[:, -1]].copy()
            T[:, 1] = 1.0 - T[:, 1]           # glTF's V runs down the image
            attributes["TEXCOORD_0"] = out.accessor(T.astype(np.float32), FLOAT, "VEC2",
                                                    ARRAY_BUFFER)
        if skin is not None:
            W = np.zeros((len(positions), len(skin[1])))
            for j, (verts, weights) in enumerate(skin[1]):
                ok = verts < len(positions)
                W[verts[ok], j] = weights[ok]
            joints, weights = top4_weights(W[vertex])
            attributes["JOINTS_0"] = out.accessor(joints, USHORT, "VEC4", ARRAY_BUFFER)
            attributes["WEIGHTS_0"] = out.accessor(weights, FLOAT, "VEC4", ARRAY_BUFFER)
        mesh_materials = [m.element_id for m in _all(mesh.materials)]
        face_material = np.array(mesh.face_material, dtype=np.int64)
        if not mesh_materials or len(face_material) != len(faces):
            face_material = np.zeros(len(faces), dtype=np.int64)
        primitives = []
        for m in np.unique(face_material[face]):
            T3 = remap[tris[face_material[face] == m]].astype(np.uint32)
            prim = {"attributes": attributes,
                    "indices": out.accessor(T3.reshape(-1), UINT, "SCALAR",
                                            ELEMENT_ARRAY_BUFFER)}
            if 0 <= m < len(mesh_materials) and mesh_materials[m] in materials:
                prim["material"] = materials[mesh_materials[m]]
            primitives.append(prim)
        node = out.doc["nodes"][index[n.element_id]]
        node["mesh"] = len(out.doc["meshes"])
        out.doc["meshes"].append({"name": mesh.name or node["name"], "primitives": primitives})
        if skin is not None:
            node["skin"] = skin[0]


def _add_animations(out: _Glb, scene, nodes: list, index: dict, path: str) -> None:
    """One glTF animation per take, sampled at the file's frame rate (see the module's
    text): the nodes the take animates get channels; a take that animates none (a pose
    held for its length) gets the joints', so that it lasts as long."""
    ufbx = _ufbx()
    fps = float(scene.settings.frames_per_second) or DEFAULT_FPS
    kept = [n for n in nodes if n.element_id in index]
    joints = {j for skin in out.doc["skins"] for j in skin["joints"]}
    for stack in _all(scene.anim_stacks):
        anim = _own(stack.anim)
        layers = _all(stack.layers)
        animated = [n for n in kept
                    if any(len(list(layer.find_anim_props(n))) for layer in layers)]
        if not animated:
            animated = [n for n in kept if index[n.element_id] in joints]
        t0, t1 = float(stack.time_begin), float(stack.time_end)
        if not animated or not (np.isfinite(t0) and np.isfinite(t1)):
            continue
        frames = int(round(max(t1 - t0, 0.0) * fps)) + 1
        if frames * len(animated) > MAX_SAMPLED_KEYS:
            raise MotionlapError(f"take {stack.name!r} lasts {t1 - t0:.6g} s at {fps:g} "
                                 f"frames/s on {len(animated)} nodes: expected at most "
                                 f"{MAX_SAMPLED_KEYS:,} frames x nodes", path)
        times = t0 + np.arange(frames) / fps
        time_accessor = out.accessor((times - t0).astype(np.float32), FLOAT, "SCALAR",
                                     minmax=True)
        samplers, channels = [], []
        for n in animated:
            T = np.empty((frames, 3))
            R = np.empty((frames, 4))
            S = np.empty((frames, 3))
            for k, t in enumerate(times):
                tr = ufbx.evaluate_transform(anim, n, float(t))
                T[k], R[k], S[k] = tuple(tr.translation), tuple(tr.rotation), tuple(tr.scale)
            # one hemisphere from key to key: glTF slerps the shorter way between keys
            flip = np.cumprod(np.where(np.sum(R[1:] * R[:-1], axis=1) < 0, -1.0, 1.0))
            R[1:] *= flip[:, None]
            for prop, values, kind in (("translation", T, "VEC3"), ("rotation", R, "VEC4"),
                                       ("scale", S, "VEC3")):
                samplers.append({"input": time_accessor, "interpolation": "LINEAR",
                                 "output": out.accessor(values.astype(np.float32), FLOAT,
                                                        kind)})
                channels.append({"sampler": len(samplers) - 1,
                                 "target": {"node": index[n.element_id], "path": prop}})
        out.doc["animations"].append({"name": stack.name or f"take{len(out.doc['animations'])}",
                                      "samplers": samplers, "channels": channels})
