"""Bad characters: one line naming what is missing, exit 2, nothing written.

Each case is the KayKit mannequin (``.gltf`` + ``.bin`` + PNG, copied to a
temporary folder) with one thing broken, or a small rig without legs.
"""
from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys

import numpy as np
import pytest

from helpers import require_extra

from motionlap.toolkit.paths import REPO_ROOT

MANNY = "kaykit_manny"


@pytest.fixture
def manny(characters_dir, tmp_path):
    for f in (characters_dir / MANNY).iterdir():
        shutil.copy(f, tmp_path / f.name)
    path = tmp_path / "manny_med_mod.gltf"
    return path, json.loads(path.read_text())


def _no_skin(doc, folder):
    del doc["skins"]
    for n in doc["nodes"]:
        n.pop("skin", None)


def _orphan_joint(doc, folder):
    # the left hand's node leaves the tree: a skin joint no scene reaches
    for n in doc["nodes"]:
        if 0 in n.get("children", []):
            n["children"].remove(0)


def _nan_bind_matrices(doc, folder):
    acc = doc["accessors"][doc["skins"][0]["inverseBindMatrices"]]
    view = doc["bufferViews"][acc["bufferView"]]
    binary = bytearray((folder / "manny_med_mod.bin").read_bytes())
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    binary[start:start + 4] = struct.pack("<f", float("nan"))
    (folder / "manny_med_mod.bin").write_bytes(bytes(binary))


def _unknown_required_extension(doc, folder):
    doc["extensionsUsed"] = doc["extensionsRequired"] = ["KHR_mesh_made_up"]


def _corrupt_meshopt(doc, folder):
    # a view claims meshopt compression over bytes that are not meshopt data
    view = doc["bufferViews"][doc["accessors"][0]["bufferView"]]
    doc["buffers"].append({"byteLength": view["byteLength"],
                           "extensions": {"EXT_meshopt_compression": {"fallback": True}}})
    view["extensions"] = {"EXT_meshopt_compression": {
        "buffer": 0, "byteOffset": view.get("byteOffset", 0), "byteLength": 64,
        "byteStride": 4, "count": view["byteLength"] // 4, "mode": "ATTRIBUTES"}}
    view["buffer"] = len(doc["buffers"]) - 1
    doc["extensionsUsed"] = doc["extensionsRequired"] = ["EXT_meshopt_compression"]


def _buffer_is_a_fifo(doc, folder):
    # read blocking, a FIFO would hang the command: refused as not a regular file
    (folder / "manny_med_mod.bin").unlink()
    os.mkfifo(folder / "manny_med_mod.bin")


def _undecodable_data_uri(doc, folder):
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64"   # no ',' and no data


def _bad_base64_padding(doc, folder):
    # data after the padding: a lenient decoder keeps 8 bytes and drops the rest
    doc["images"][0]["uri"] = "data:image/png;base64,iVBORw0KGgo=A"


def _joint_chain(doc, folder, k=12_000):
    # a braid of joints hanging from the head, past MAX_JOINTS (10,000) by default
    start = len(doc["nodes"])
    doc["nodes"].extend({"name": f"braid{i}", "translation": [0.0, -1e-5, -1e-5],
                         "children": [start + i + 1]} for i in range(k))
    doc["nodes"][-1].pop("children")
    head = next(i for i, n in enumerate(doc["nodes"]) if n.get("name", "").lower() == "head")
    doc["nodes"][head].setdefault("children", []).append(start)
    doc["skins"][0]["joints"].extend(range(start, start + k))
    doc["skins"][0].pop("inverseBindMatrices", None)


CASES = {
    "no skin": (_no_skin, "no skin"),
    "buffer file is a FIFO": (_buffer_is_a_fifo, "expected a regular file"),
    "data URI without data": (_undecodable_data_uri, "data URI"),
    "joint without a parent chain": (_orphan_joint, "no parent chain"),
    "NaN inverse bind matrices": (_nan_bind_matrices, "non-finite"),
    "required extension it cannot decode": (_unknown_required_extension, "KHR_mesh_made_up"),
    "undecodable meshopt data": (_corrupt_meshopt, "meshopt"),
    "12,000 joints in a chain": (_joint_chain, "expected at most 10000"),
}


def _run(*args):
    return subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=REPO_ROOT, timeout=300)


@pytest.mark.parametrize("case", list(CASES))
def test_a_broken_character_is_one_line_and_nothing_is_written(manny, cmu_clip, case):
    path, doc = manny
    require_extra("meshopt", "gltf")
    breaks, expected = CASES[case]
    breaks(doc, path.parent)
    path.write_text(json.dumps(doc))
    out = path.parent / "out.glb"
    r = _run("retarget", cmu_clip("cmu_02_01_walk.bvh"), "--to", path, "-o", out,
             "--scale", "0.056444")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and str(path) in lines[0], r.stderr
    assert not out.exists()
    r = _run("info", path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_a_texture_in_a_bad_data_uri_is_refused_where_it_is_read(manny, cmu_clip):
    # retarget writes the character's textures into its output: it reads them (info does not)
    path, doc = manny
    _bad_base64_padding(doc, path.parent)
    path.write_text(json.dumps(doc))
    out = path.parent / "out.glb"
    r = _run("retarget", cmu_clip("cmu_02_01_walk.bvh"), "--to", path, "-o", out,
             "--scale", "0.056444")
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "images[0]: undecodable data URI" in lines[0] and str(path) in lines[0]
    assert not out.exists()


def _snake_gltf(path):
    """A skinned strip of 4 joints in a row: a rig with no legs (nor arms, nor head)."""
    V = np.array([[x, y, 0] for x in (0, 1, 2, 3) for y in (0, 0.1)], dtype="<f4")
    tri = np.array([[2 * i, 2 * i + 1, 2 * i + 2] for i in range(3)], dtype="<u2").reshape(-1)
    joints = np.repeat(np.arange(4, dtype="<u1"), 2)[:, None] * np.array([[1, 0, 0, 0]],
                                                                         dtype="<u1")
    weights = np.tile(np.array([[1, 0, 0, 0]], dtype="<f4"), (8, 1))
    ibm = np.stack([np.eye(4)] * 4).astype("<f4")
    for k in range(4):
        ibm[k][3, 0] = -k            # column-major: translation in the last row here
    blobs = [V.tobytes(), tri.tobytes() + b"\0\0", joints.astype("<u1").tobytes(),
             weights.tobytes(), ibm.tobytes()]
    views, offset = [], 0
    for b in blobs:
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(b)})
        offset += len(b)
    doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0, 4]}],
           "nodes": [{"name": "a", "children": [1]},
                     {"name": "b", "translation": [1, 0, 0], "children": [2]},
                     {"name": "c", "translation": [1, 0, 0], "children": [3]},
                     {"name": "d", "translation": [1, 0, 0]},
                     {"name": "strip", "mesh": 0, "skin": 0}],
           "skins": [{"joints": [0, 1, 2, 3], "inverseBindMatrices": 4}],
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "JOINTS_0": 2,
                                                      "WEIGHTS_0": 3}, "indices": 1}]}],
           "accessors": [
               {"bufferView": 0, "componentType": 5126, "type": "VEC3", "count": 8,
                "min": V.min(0).tolist(), "max": V.max(0).tolist()},
               {"bufferView": 1, "componentType": 5123, "type": "SCALAR", "count": 9},
               {"bufferView": 2, "componentType": 5121, "type": "VEC4", "count": 8},
               {"bufferView": 3, "componentType": 5126, "type": "VEC4", "count": 8},
               {"bufferView": 4, "componentType": 5126, "type": "MAT4", "count": 4}],
           "bufferViews": views,
           "buffers": [{"byteLength": offset, "uri": "strip.bin"}]}
    (path.parent / "strip.bin").write_bytes(b"".join(blobs))
    path.write_text(json.dumps(doc))
    return path


def test_a_rig_without_legs_is_refused(tmp_path, cmu_clip):
    path = _snake_gltf(tmp_path / "strip.gltf")
    out = tmp_path / "out.glb"
    r = _run("retarget", cmu_clip("cmu_02_01_walk.bvh"), "--to", path, "-o", out,
             "--scale", "0.056444")
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line and "legs" in line and str(path) in line, line
    assert not out.exists()


# ------------------------------------------------------------ what a character brings with it
def _one_line(r, *words):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in lines[0], lines[0]


@pytest.mark.parametrize("uri", ["../secret.bin", "%2E%2E%2Fsecret.bin", "ABSOLUTE"])
def test_a_uri_outside_the_characters_folder_is_refused_unless_allowed(manny, cmu_clip, uri):
    """A buffer named by a relative, percent-encoded or absolute URI outside the character's
    folder is never read into an output; --allow-outside-files reads it."""
    path, doc = manny
    folder = path.parent / "char"
    folder.mkdir()
    outside = path.parent / "secret.bin"
    shutil.move(path.parent / "manny_med_mod.bin", outside)
    for f in path.parent.glob("*.png"):
        shutil.move(f, folder / f.name)
    doc["buffers"][0]["uri"] = str(outside) if uri == "ABSOLUTE" else uri
    inside = folder / path.name
    inside.write_text(json.dumps(doc))
    path.unlink()
    out = path.parent / "out.glb"
    clip = cmu_clip("cmu_02_01_walk.bvh")
    r = _run("retarget", clip, "--to", inside, "-o", out, "--scale", "0.056444")
    _one_line(r, "outside the character's folder", str(inside))
    assert not out.exists()
    r = _run("--allow-outside-files", "retarget", clip, "--to", inside, "-o", out,
             "--scale", "0.056444")
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > outside.stat().st_size / 2


def test_an_output_never_overwrites_what_a_character_or_clip_brings(manny, cmu_clip, tmp_path,
                                                                    mocap_dir):
    """A .gltf's texture and .bin, a CLIP.glb#NAME's file, an .amc's .asf: inputs too."""
    path, _ = manny
    texture = next(path.parent.glob("*.png"))
    before = texture.read_bytes()
    clip = cmu_clip("cmu_02_01_walk.bvh")
    r = _run("retarget", clip, "--to", path, "-o", tmp_path / "o.glb", "--scale", "0.056444",
             "--report", path.parent / "manny_med_mod.bin")
    _one_line(r, "the output is an input")
    r = _run("render", clip, "--character", path, "-o", texture)
    _one_line(r, "the output is an input")
    assert texture.read_bytes() == before
    robot = tmp_path / "robot.glb"
    shutil.copy(path.parent.parent / "RobotExpressive.glb"
                if (path.parent.parent / "RobotExpressive.glb").exists()
                else mocap_dir.parent / "characters" / "robot_expressive" / "RobotExpressive.glb",
                robot)
    r = _run("retarget", f"{robot}#Walking", "--to", path, "-o", robot)
    _one_line(r, "the output is an input")
    amc = tmp_path / "11_01.amc"
    shutil.copy(mocap_dir / "asfamc" / "11_01.amc", amc)
    shutil.copy(mocap_dir / "asfamc" / "11.asf", tmp_path / "11.asf")
    asf = (tmp_path / "11.asf").read_bytes()
    r = _run("edit", amc, "--edits", write_edits(tmp_path), "-o", tmp_path / "o.bvh",
             "--report", tmp_path / "11.asf")
    _one_line(r, "the output is an input")
    assert (tmp_path / "11.asf").read_bytes() == asf


def write_edits(folder):
    path = folder / "e.json"
    path.write_text('{"constraints": [{"frames": [0, 0], "fixed": true}]}')
    return path


def test_a_buffer_is_read_to_its_byte_length_and_a_viewless_accessor_is_bounded(manny):
    from motionlap.skinning.gltf_doc import GltfDocument

    path, doc = manny
    binary = path.parent / "manny_med_mod.bin"
    n = doc["buffers"][0]["byteLength"]
    binary.write_bytes(binary.read_bytes() + b"SECRET" * 1000)   # past byteLength: not ours
    assert len(GltfDocument(path).buffer(0)) == n
    doc["accessors"].append({"componentType": 5126, "type": "MAT4", "count": 200_000_000})
    path.write_text(json.dumps(doc))
    with pytest.raises(Exception) as e:
        GltfDocument(path).accessor(len(doc["accessors"]) - 1)
    assert "without a bufferView" in str(e.value)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_as_a_joint_map_or_a_job_file_is_refused_without_waiting(manny, cmu_clip,
                                                                        tmp_path):
    """Read like every input: a FIFO nobody writes to would hang a blocking open."""
    path, _ = manny
    fifo = tmp_path / "map.json"
    os.mkfifo(fifo)
    r = subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", "retarget",
                        str(cmu_clip("cmu_02_01_walk.bvh")), "--to", str(path), "-o",
                        str(tmp_path / "o.glb"), "--map", str(fifo), "--scale", "0.056444"],
                       capture_output=True, text=True, timeout=120)
    _one_line(r, "map.json", "regular file")
    jobs = tmp_path / "jobs.json"
    os.mkfifo(jobs)
    r = subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", "batch", str(jobs), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    _one_line(r, "jobs.json", "regular file")


def test_a_joint_map_with_a_byte_order_mark_is_read(manny, cmu_clip, tmp_path):
    path, _ = manny
    mapping = tmp_path / "map.json"
    mapping.write_bytes(b"\xef\xbb\xbf" + json.dumps({"hips": "Hips"}).encode())
    from motionlap.skinning.files import read_joint_map

    assert read_joint_map(str(mapping)) == {"hips": "Hips"}


def _add_animation(doc, keys, values, path="rotation", name="late"):
    """An animation of the first skin joint with these keys (a data URI buffer)."""
    import base64

    keys = np.asarray(keys, dtype="<f4")
    values = np.asarray(values, dtype="<f4")
    blob = keys.tobytes() + values.tobytes()
    doc["buffers"].append({"byteLength": len(blob), "uri": "data:application/octet-stream;"
                           "base64," + base64.b64encode(blob).decode()})
    b = len(doc["buffers"]) - 1
    doc["bufferViews"] += [{"buffer": b, "byteOffset": 0, "byteLength": keys.nbytes},
                           {"buffer": b, "byteOffset": keys.nbytes,
                            "byteLength": values.nbytes}]
    v = len(doc["bufferViews"])
    doc["accessors"] += [{"bufferView": v - 2, "componentType": 5126, "type": "SCALAR",
                          "count": len(keys), "min": [float(keys.min())],
                          "max": [float(keys.max())]},
                         {"bufferView": v - 1, "componentType": 5126,
                          "type": "VEC4" if path == "rotation" else "VEC3",
                          "count": len(values)}]
    a = len(doc["accessors"])
    joint = doc["skins"][0]["joints"][0]
    doc["animations"] = [{"name": name, "samplers": [{"input": a - 2, "output": a - 1}],
                          "channels": [{"sampler": 0,
                                        "target": {"node": joint, "path": path}}]}]


def test_a_glTF_animation_with_a_very_late_key_is_refused_before_it_is_sampled(manny):
    """Keys at 0 and 1e4 s, 30 frames/s elsewhere: 300,000 frames x the joints would be
    gigabytes; refused in a line (well under the test's time and memory)."""
    path, doc = manny
    _add_animation(doc, [0.0, 1 / 30, 2 / 30, 1e4], np.tile([0, 0, 0, 1], (4, 1)))
    path.write_text(json.dumps(doc))
    r = subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", "info", f"{path}#late"],
                       capture_output=True, text=True, timeout=120)
    _one_line(r, "frames x joints", str(path))


# ------------------------------------------------------------ fields of the wrong type
def _set(*path_value):
    *path, value = path_value

    def mutate(doc):
        o = doc
        for k in path[:-1]:
            o = o[k]
        o[path[-1]] = value
    return mutate


TYPED_CASES = {   # a field of the wrong type or out of range: one line naming it, exit 2
    "extensionsRequired a number": (_set("extensionsRequired", 5), "extensionsRequired"),
    "extensionsRequired nested": (_set("extensionsRequired", [["x"]]), "extensionsRequired"),
    "a view's extensions a list": (_set("bufferViews", 0, "extensions", [1]), "extensions"),
    "asset a list": (_set("asset", ["2.0"]), "asset"),
    "a scale of 1e200": (_set("nodes", 1, "scale", [1e200] * 3), "nodes[1].scale"),
    "a byte stride of 1": (_set("bufferViews", 0, "byteStride", 1), "byteStride 1"),
    "an image's view dangling": (lambda d: d["images"].__setitem__(0, {"bufferView": 999}),
                                 "images[0].bufferView"),
    "a base colour as text": (lambda d: d["materials"][0].setdefault(
        "pbrMetallicRoughness", {}).__setitem__("baseColorFactor", "red"), "baseColorFactor"),
}


@pytest.mark.parametrize("case", list(TYPED_CASES))
def test_a_field_of_the_wrong_type_is_one_line(manny, case):
    path, doc = manny
    breaks, expected = TYPED_CASES[case]
    breaks(doc)
    path.write_text(json.dumps(doc))
    _one_line(_run("info", path), expected, str(path))


def _repacked(src, folder, mutate):
    """A copy of a GLB (or VRM) with its JSON changed."""
    data = src.read_bytes()
    n = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n])
    mutate(doc)
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + data[20 + n:]
    out = folder / f"bad{src.suffix}"
    out.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
    return out


def _vrm0(mutate):
    return lambda doc: mutate(doc["extensions"]["VRM"]["humanoid"])


def _first_anim(mutate):
    return lambda doc: mutate(doc["animations"][0])


GLB_CASES = {
    "VRM humanBones a number": ("vrm0_cryptovoxels/cryptovoxels.vrm", "info",
                                _vrm0(lambda h: h.__setitem__("humanBones", 5)), "humanBones"),
    "VRM bone node a list": ("vrm0_cryptovoxels/cryptovoxels.vrm", "info",
                             _vrm0(lambda h: h["humanBones"][0].__setitem__("node", [1])),
                             "humanBones[0].node"),
    "animation target node a list": ("kaykit_manny/Med_General_anim.glb", "clip",
                                     _first_anim(lambda a: a["channels"][0]["target"]
                                                 .__setitem__("node", [1])), "target.node"),
    "sampler without input": ("kaykit_manny/Med_General_anim.glb", "clip",
                              _first_anim(lambda a: a["samplers"][0].pop("input")),
                              "missing input"),
    "unknown interpolation": ("kaykit_manny/Med_General_anim.glb", "clip",
                              _first_anim(lambda a: a["samplers"][0].__setitem__(
                                  "interpolation", "CUBIC")), "interpolation"),
}


@pytest.mark.parametrize("case", list(GLB_CASES))
def test_a_character_or_clip_field_of_the_wrong_type_is_one_line(characters_dir, tmp_path,
                                                                 case):
    rel, how, mutate, expected = GLB_CASES[case]
    bad = _repacked(characters_dir / rel, tmp_path, mutate)
    target = bad
    if how == "clip":
        data = bad.read_bytes()
        doc = json.loads(data[20:20 + struct.unpack_from("<I", data, 12)[0]])
        target = f"{bad}#{doc['animations'][0]['name']}"
    _one_line(_run("info", target), expected, str(bad))


@pytest.mark.parametrize("path_, values, expected", [
    ("rotation", np.zeros((3, 4)), "zero quaternion"),
    ("translation", np.full((3, 3), 1e30), "magnitude 1e+30"),
])
def test_glTF_keys_that_are_no_motion_are_one_line(manny, path_, values, expected):
    """All-zero rotation keys broke an SVD; translations of 1e30 gave feet at 8e31."""
    path, doc = manny
    _add_animation(doc, [0.0, 1 / 30, 2 / 30], values, path_, "bad")
    path.write_text(json.dumps(doc))
    _one_line(_run("info", f"{path}#bad"), expected, str(path))


def test_a_path_with_a_line_break_stays_one_line(tmp_path):
    clip = tmp_path / "two\nlines.bvh"
    clip.write_text("not a BVH")
    r = _run("info", clip)
    _one_line(r, "two\\nlines.bvh")
