"""The glTF document reader on small synthetic files: every accessor rule, every refusal."""
from __future__ import annotations

import base64
import json
import struct

import numpy as np
import pytest

from helpers import require_extra

from motionlap.skinning.gltf_doc import GltfDocument, quat_xyzw_to_matrix
from motionlap.toolkit.errors import MotionlapError


def glb(doc: dict, binary: bytes) -> bytes:
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    doc_len = 12 + 8 + len(text) + 8 + len(binary)
    return (struct.pack("<4sII", b"glTF", 2, doc_len) + struct.pack("<II", len(text), 0x4E4F534A)
            + text + struct.pack("<II", len(binary), 0x004E4942) + binary)


def write(tmp_path, doc, binary=b"", name="x.glb"):
    doc.setdefault("asset", {"version": "2.0"})
    doc.setdefault("buffers", [{"byteLength": len(binary)}])
    p = tmp_path / name
    p.write_bytes(glb(doc, binary))
    return p


def test_interleaved_normalized_and_sparse_accessors(tmp_path):
    # 3 vertices interleaved: u16 normalized VEC2 + u8 normalized VEC4 + pad -> stride 12
    rows = b""
    uv = np.array([[0, 65535], [32768, 1], [65535, 0]], dtype="<u2")
    w = np.array([[255, 0, 0, 0], [128, 127, 0, 0], [1, 2, 3, 249]], dtype="<u1")
    for i in range(3):
        rows += uv[i].tobytes() + w[i].tobytes() + b"\0\0\0\0"
    sparse_idx = np.array([2], dtype="<u1").tobytes() + b"\0\0\0"
    sparse_val = np.array([[7.0, 8.0, 9.0]], dtype="<f4").tobytes()
    binary = rows + sparse_idx + sparse_val
    doc = {
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 36, "byteStride": 12},
                        {"buffer": 0, "byteOffset": 36, "byteLength": 4},
                        {"buffer": 0, "byteOffset": 40, "byteLength": 12}],
        "accessors": [
            {"bufferView": 0, "componentType": 5123, "type": "VEC2", "count": 3,
             "normalized": True},
            {"bufferView": 0, "byteOffset": 4, "componentType": 5121, "type": "VEC4", "count": 3,
             "normalized": True},
            {"componentType": 5126, "type": "VEC3", "count": 4,
             "sparse": {"count": 1, "indices": {"bufferView": 1, "componentType": 5121},
                        "values": {"bufferView": 2}}},
        ],
    }
    d = GltfDocument(write(tmp_path, doc, binary))
    np.testing.assert_allclose(d.accessor(0), uv / 65535.0)
    np.testing.assert_allclose(d.accessor(1), w / 255.0)
    np.testing.assert_allclose(d.accessor(2), [[0, 0, 0], [0, 0, 0], [7, 8, 9], [0, 0, 0]])


def test_matrix_nodes_and_trs_compose_to_the_same_world(tmp_path):
    q = np.array([0.0, np.sin(0.4), 0.0, np.cos(0.4)])
    M = np.eye(4)
    M[:3, :3] = quat_xyzw_to_matrix(q) * 2.0
    M[:3, 3] = [1, 2, 3]
    doc = {"nodes": [{"matrix": M.T.reshape(-1).tolist(), "children": [1]},
                     {"translation": [1, 2, 3], "rotation": q.tolist(), "scale": [2, 2, 2]}],
           "scenes": [{"nodes": [0]}]}
    d = GltfDocument(write(tmp_path, doc))
    W = d.world_matrices()
    np.testing.assert_allclose(W[0], M)
    np.testing.assert_allclose(W[1], M @ M)
    assert list(d.parents) == [-1, 0]


def test_meshopt_views_decode_to_their_data(tmp_path):
    meshopt = require_extra("meshopt", "gltf")
    verts = np.random.default_rng(0).random((50, 4)).astype("<f4")   # 16-byte rows
    packed = meshopt.encode_gltf_buffer(verts, "ATTRIBUTES")
    doc = {"buffers": [{"byteLength": len(packed) + (-len(packed) % 4)},
                       {"byteLength": verts.nbytes,
                        "extensions": {"EXT_meshopt_compression": {"fallback": True}}}],
           "extensionsUsed": ["EXT_meshopt_compression"],
           "extensionsRequired": ["EXT_meshopt_compression"],
           "bufferViews": [{"buffer": 1, "byteLength": verts.nbytes, "byteStride": 16,
                            "extensions": {"EXT_meshopt_compression": {
                                "buffer": 0, "byteLength": len(packed), "byteStride": 16,
                                "count": 50, "mode": "ATTRIBUTES"}}}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "type": "VEC4", "count": 50}]}
    d = GltfDocument(write(tmp_path, doc, packed))
    np.testing.assert_array_equal(d.accessor(0), verts)


def test_external_and_data_uri_buffers(tmp_path):
    data = np.arange(6, dtype="<f4").tobytes()
    (tmp_path / "b.bin").write_bytes(data)
    doc = {"asset": {"version": "2.0"},
           "buffers": [{"uri": "b.bin", "byteLength": 24},
                       {"uri": "data:application/octet-stream;base64,"
                               + base64.b64encode(data).decode(), "byteLength": 24}],
           "bufferViews": [{"buffer": 0, "byteLength": 24}, {"buffer": 1, "byteLength": 24}],
           "accessors": [{"bufferView": k, "componentType": 5126, "type": "VEC3", "count": 2}
                         for k in (0, 1)]}
    p = tmp_path / "x.gltf"
    p.write_text(json.dumps(doc))
    d = GltfDocument(p)
    np.testing.assert_array_equal(d.accessor(0), d.accessor(1))


@pytest.mark.parametrize("doc, expected", [
    ({"extensionsRequired": ["KHR_unknown_thing"]}, "KHR_unknown_thing"),
    ({"nodes": [{"matrix": [float("nan")] * 16}]}, "non-finite"),
    ({"nodes": [{"children": [1]}, {"children": [0]}]}, "loop"),
    ({"nodes": [{"children": [5]}]}, "another node"),
    ({"bufferViews": [{"buffer": 0, "byteLength": 400}],
      "accessors": [{"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 1}]},
     "outside its buffer"),
])
def test_bad_documents_are_one_line_errors(tmp_path, doc, expected):
    with pytest.raises(MotionlapError, match=expected) as e:
        d = GltfDocument(write(tmp_path, doc, b"\0" * 16))
        d.world_matrices()
        d.accessor(0)
    assert "\n" not in e.value.format()


def test_truncated_glb(tmp_path):
    p = write(tmp_path, {})
    p.write_bytes(p.read_bytes()[:30])
    with pytest.raises(MotionlapError, match="truncated"):
        GltfDocument(p)


def test_draco_primitives_decode(tmp_path):
    """A KHR_draco_mesh_compression primitive (positions and triangles) read by the rig."""
    DracoPy = require_extra("DracoPy", "gltf")
    from motionlap.skinning.rig import load_rig

    rng = np.random.default_rng(1)
    V = rng.random((30, 3)).astype(np.float32)
    F = np.array([[i, i + 1, i + 2] for i in range(0, 27, 3)], dtype=np.uint32)
    packed = DracoPy.encode(V, F, quantization_bits=16, preserve_order=True)
    ibm = np.eye(4, dtype="<f4")[None]
    binary = packed + b"\0" * (-len(packed) % 4)
    ibm_offset = len(binary)
    binary += ibm.tobytes()
    doc = {"scenes": [{"nodes": [0, 1]}],
           "nodes": [{"name": "bone"}, {"name": "rock", "mesh": 0}],
           "skins": [{"joints": [0], "inverseBindMatrices": 1}],
           "meshes": [{"primitives": [{
               "attributes": {"POSITION": 0}, "indices": 2,
               "extensions": {"KHR_draco_mesh_compression": {"bufferView": 0,
                                                             "attributes": {"POSITION": 0}}}}]}],
           "bufferViews": [{"buffer": 0, "byteLength": len(packed)},
                           {"buffer": 0, "byteOffset": ibm_offset, "byteLength": 64}],
           "accessors": [{"componentType": 5126, "type": "VEC3", "count": 30},
                         {"bufferView": 1, "componentType": 5126, "type": "MAT4", "count": 1},
                         {"componentType": 5125, "type": "SCALAR", "count": 27}],
           "extensionsUsed": ["KHR_draco_mesh_compression"],
           "extensionsRequired": ["KHR_draco_mesh_compression"]}
    rig = load_rig(write(tmp_path, doc, binary), require_legs=False, humanoid=False)
    (prim,) = rig.primitives
    np.testing.assert_array_equal(prim.triangles, F)
    np.testing.assert_allclose(prim.positions, V, atol=1e-4)    # 16-bit quantization
