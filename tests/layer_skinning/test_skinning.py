"""Skinning on the real MakeHuman bodies (../shared/meshes): accuracy, caching, export, errors.

The reference is linear blend skinning with MakeHuman's own artist weights
under the same local rotations; our methods only see the posed joint
positions. Bindings are made once per session (bbw on the 13k body takes
~15 s) in a session temporary cache folder.
"""
from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from helpers import require_extra, validator_or_skip

igl = require_extra("igl", "skinning")
require_extra("trimesh", "skinning")

from motionlap.skinning.bench import (COMBINED_SETS, artist_reference,  # noqa: E402
                                      combined_random_poses)
from motionlap.skinning.bind import (DEFAULT_PARAMS, METHODS, Binding, bind,  # noqa: E402
                                     binding_key)
from motionlap.skinning.gltf import top4_weights  # noqa: E402
from motionlap.skinning.mesh_io import load_mesh, save_mesh  # noqa: E402
from motionlap.skinning.poses import (artist_lbs, load_artist_weights, posed_motion,  # noqa: E402
                                      standard_poses)
from motionlap.toolkit.bvh import read_bvh, write_bvh  # noqa: E402
from motionlap.toolkit.cli import main as cli_main  # noqa: E402
from motionlap.toolkit.errors import MotionlapError  # noqa: E402
from motionlap.toolkit.rotations import axis_angle_to_matrix, quat_to_matrix  # noqa: E402
from motionlap.toolkit.skeleton_json import read_skeleton_json, rest_motion  # noqa: E402

ADULT = "mh_adult_male.obj"
ADULT_6K = "mh_adult_male_6k.obj"
ADULT_SKELETON = "mh_adult_male_skeleton.json"


@pytest.fixture(scope="session")
def bind_cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("bind_cache"))


@pytest.fixture(scope="session")
def adult(meshes_dir):
    V, F = load_mesh(meshes_dir / ADULT)
    skeleton, _ = read_skeleton_json(meshes_dir / ADULT_SKELETON)
    W = load_artist_weights(meshes_dir / "mh_cmu_mb_skin_weights.json", skeleton, len(V))
    return V, F, skeleton, W


@pytest.fixture(scope="session")
def bindings(adult, bind_cache):
    V, F, skeleton, _ = adult
    return {m: bind(V, F, skeleton, m, cache_dir=bind_cache, quiet=True) for m in METHODS}


@pytest.fixture(scope="session")
def adult_clip(tmp_path_factory, adult):
    """A 12-frame BVH on the adult skeleton: elbows and legs bending, root moving."""
    _, _, skeleton, _ = adult
    poses = standard_poses(skeleton)
    m = rest_motion(skeleton, 12)
    for f in range(12):
        s = np.sin(f / 11 * np.pi)
        for name, (axis, deg) in {**poses["elbows60"], **poses["legs60"]}.items():
            m.rotations[f, skeleton.index(name)] = axis_angle_to_matrix(np.asarray(axis), deg * s)
        m.translations[f, 0] = skeleton.offsets[0] + [0.0, 0.0, 0.04 * f]
    path = tmp_path_factory.mktemp("clip") / "adult_anim.bvh"
    write_bvh(path, m)
    return path


# ------------------------------------------------------------------ accuracy
@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("pose", ["elbows60", "arms_forward60", "legs60", "spine60"])
def test_pose_matches_artist_lbs(adult, bindings, method, pose):
    V, _, skeleton, W_artist = adult
    motion = posed_motion(skeleton, standard_poses(skeleton)[pose])
    reference = artist_lbs(V, W_artist, motion)[0]
    moved = np.linalg.norm(reference - V, axis=1).max()
    assert moved > 0.3, "the pose must actually move the body"
    # positions only: no twist source
    ours = bindings[method].deform(motion.positions()[0], skeleton)
    d = np.linalg.norm(ours - reference, axis=1)
    assert d.mean() <= 0.015, f"{method} {pose}: mean {d.mean() * 100:.2f} cm"


@pytest.fixture(scope="session")
def combined_poses(adult):
    """The combined random poses of ``make bench`` and their artist-LBS reference.

    Every shoulder (collarbone and upper arm), elbow, hip, knee and spine joint
    rotated at once, 60 degrees about a random axis: 20 poses, seed 0.
    """
    V, _, skeleton, W = adult
    motion = combined_random_poses(skeleton, **COMBINED_SETS["combined60"])
    return motion, artist_reference(V, W, motion)


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_combined_random_poses_match_artist_lbs(adult, bindings, combined_poses, method):
    """All the big joints at once, twist included: within 1.5 cm mean from positions alone."""
    V, _, skeleton, _ = adult
    motion, reference = combined_poses
    assert np.linalg.norm(reference - V, axis=2).mean() > 0.05, "the poses must move the body"
    P = motion.positions()
    d = np.linalg.norm(bindings[method].deform(P, skeleton) - reference, axis=2)
    assert d.mean() <= 0.015, f"{method} combined poses: mean {d.mean() * 100:.2f} cm"
    # the twist positions cannot show, from the poses' own rotations, brings every
    # method closer (biharmonic: through the frames of its off-axis handles)
    known = np.linalg.norm(bindings[method].deform(P, skeleton, twist_source=motion)
                           - reference, axis=2)
    assert known.mean() < 0.8 * d.mean()


def test_biharmonic_cache_of_the_old_layout_is_not_read(adult, bindings, tmp_path):
    """Before the off-axis handles a biharmonic binding was one (n, J) matrix."""
    V, F, skeleton, _ = adult
    b = bindings["biharmonic"]
    J = skeleton.num_joints
    old = Binding("biharmonic", b.V, b.F, b.rest_joints, b.joint_weights,
                  {"handle_matrix": b.data["handle_matrix"][:, :J]}, {})
    old.save(str(tmp_path / "old.npz"))
    with pytest.raises(ValueError, match="frame_joints"):
        Binding.load(str(tmp_path / "old.npz"))
    # and it was cached under another name: the old parameters hash differently
    assert binding_key(V, F, skeleton, "biharmonic",
                       {"tetgen_flags": "pq2YQ", "handles_per_bone": 4}) \
        != binding_key(V, F, skeleton, "biharmonic", DEFAULT_PARAMS["biharmonic"])
    # its off-axis handles follow bone rotations: the skeleton is needed
    with pytest.raises(ValueError, match="skeleton"):
        b.deform(skeleton.rest_positions())


@pytest.mark.parametrize("method", METHODS)
def test_rest_pose_reproduced(adult, bindings, method):
    V, _, skeleton, _ = adult
    out = bindings[method].deform(skeleton.rest_positions()[None], skeleton)
    assert np.abs(out[0] - V).max() <= 1e-6


def test_deform_vectorised_matches_per_frame(adult, bindings):
    """One frame alone (the viewer's path) gives what the batch gives; biharmonic's
    single frame runs in float32 (within a micrometre)."""
    V, _, skeleton, _ = adult
    poses = standard_poses(skeleton)
    P = np.concatenate([posed_motion(skeleton, poses[k]).positions() for k in poses])
    for method, b in bindings.items():
        together = b.deform(P, skeleton)
        for f in range(len(P)):
            np.testing.assert_allclose(together[f], b.deform(P[f], skeleton), rtol=0,
                                       atol=1e-6 if method == "biharmonic" else 1e-9,
                                       err_msg=method)


def _random_pose_motion(skeleton, frames=5, degrees=40.0, seed=3):
    """Random local rotations on every joint, the root moving: a motion that twists bones."""
    rng = np.random.default_rng(seed)
    m = rest_motion(skeleton, frames)
    for f in range(frames):
        for j in range(skeleton.num_joints):
            axis = rng.normal(size=3)
            m.rotations[f, j] = axis_angle_to_matrix(axis / np.linalg.norm(axis),
                                                     rng.uniform(-degrees, degrees))
        m.translations[f, 0] = skeleton.offsets[0] + rng.normal(size=3) * 0.05
    return m


def test_joint_transforms_is_the_fit_of_motion_from_positions(meshes_dir):
    """Skinning's bone transforms and the BVH writer's rotations are one fit
    (motionlap.toolkit.fitting)."""
    from motionlap.skinning.bind import joint_transforms
    from motionlap.toolkit.fitting import motion_from_positions
    skeleton, _ = read_skeleton_json(meshes_dir / ADULT_SKELETON)
    source = _random_pose_motion(skeleton)
    rest = skeleton.rest_positions()
    # the source's own positions give back its rotations (twist included) and positions
    R, T = joint_transforms(skeleton, source.positions(), source)
    Rg, Pg = source.global_transforms()
    np.testing.assert_allclose(R, Rg, atol=1e-9)
    np.testing.assert_allclose(np.einsum("fjab,jb->fja", R, rest) + T, Pg, atol=1e-12)
    # moved positions: the same global rotations as the BVH writer's fit
    P = Pg + np.random.default_rng(4).normal(size=Pg.shape) * 0.01
    R, _ = joint_transforms(skeleton, P, source)
    written = motion_from_positions(source, P)
    np.testing.assert_allclose(R, written.global_transforms()[0], atol=1e-12)
    # no twist source: the rest pose (identity rotations) is the source
    R, T = joint_transforms(skeleton, P)
    written = motion_from_positions(rest_motion(skeleton, len(P)), P)
    np.testing.assert_allclose(R, written.global_transforms()[0], atol=1e-12)
    # every bone points at its posed child
    j = skeleton.index("LeftForeArm")
    k = skeleton.child_lists()[j][0]
    bone = np.einsum("fab,b->fa", R[:, j], rest[k] - rest[j])
    posed = P[:, k] - P[:, j]
    np.testing.assert_allclose(bone / np.linalg.norm(bone, axis=1, keepdims=True),
                               posed / np.linalg.norm(posed, axis=1, keepdims=True), atol=1e-12)


def test_bbw_weights_are_a_partition_of_unity(bindings):
    W = bindings["bbw"].data["bone_weights"]
    assert W.min() >= 0
    np.testing.assert_allclose(W.sum(axis=1), 1.0, atol=1e-9)


def test_cached_rebind_is_equal(adult, bindings, bind_cache):
    """A rebind reads the cache and deforms exactly as the fresh binding (its speed: make bench)."""
    V, F, skeleton, _ = adult
    pose = posed_motion(skeleton, standard_poses(skeleton)["arms_forward60"]).positions()[0]
    for method in METHODS:
        again = bind(V, F, skeleton, method, cache_dir=bind_cache, quiet=True)
        assert again.timings["cached"] is True
        np.testing.assert_array_equal(again.joint_weights, bindings[method].joint_weights)
        np.testing.assert_allclose(again.deform(pose, skeleton),
                                   bindings[method].deform(pose, skeleton), rtol=0, atol=1e-12)
    # a different parameter is a different binding
    other = bind(V, F, skeleton, "laplacian", params={"anchor_weight": 5e3},
                 cache_dir=bind_cache, quiet=True)
    assert other.timings["cached"] is False


# -------------------------------------------------------------------- errors
def test_open_mesh_is_refused_before_tetgen(meshes_dir, tmp_path, adult_clip, bind_cache):
    V, F = load_mesh(meshes_dir / ADULT_6K)
    path = tmp_path / "open.obj"
    save_mesh(path, V, F[40:])
    skeleton, _ = read_skeleton_json(meshes_dir / ADULT_SKELETON)
    with pytest.raises(MotionlapError, match="not closed") as e:
        bind(*load_mesh(path), skeleton, "bbw", cache_dir=False, path=str(path), quiet=True)
    assert str(path) in str(e.value) and "pymeshfix" in str(e.value)
    out = tmp_path / "anim.glb"
    status = cli_main(["skin", str(path), "--skeleton", str(meshes_dir / ADULT_SKELETON),
                       "--motion", str(adult_clip), "-o", str(out), "--bind-cache", bind_cache])
    assert status == 2 and not out.exists()


def test_self_intersecting_mesh_is_refused(tmp_path, meshes_dir):
    import trimesh
    a, b = trimesh.creation.box(), trimesh.creation.box()
    b.apply_translation([0.5, 0.3, 0.2])
    path = tmp_path / "two_boxes.ply"
    save_mesh(path, np.concatenate([a.vertices, b.vertices]),
              np.concatenate([a.faces, b.faces + len(a.vertices)]))
    V, F = load_mesh(path)
    skeleton, _ = read_skeleton_json(meshes_dir / ADULT_SKELETON)
    with pytest.raises(MotionlapError, match="intersects itself"):
        bind(V, F, skeleton, "biharmonic", cache_dir=False, path=str(path), quiet=True)


def test_skeleton_outside_the_mesh_is_refused(meshes_dir, tmp_path):
    V, F = load_mesh(meshes_dir / ADULT_6K)
    skeleton, _ = read_skeleton_json(meshes_dir / ADULT_SKELETON)
    skeleton.offsets[0] += [0.0, 0.0, 0.5]          # the whole skeleton 50 cm in front
    with pytest.raises(MotionlapError, match="not inside the mesh"):
        bind(V, F, skeleton, "bbw", cache_dir=False, path="body.obj", quiet=True)


def test_wrong_joint_names_exit_2(meshes_dir, tmp_path, adult_clip, capsys):
    text = adult_clip.read_text().replace("LeftForeArm", "LeftElbowX")
    bad = tmp_path / "renamed.bvh"
    bad.write_text(text)
    out = tmp_path / "anim.glb"
    status = cli_main(["skin", str(meshes_dir / ADULT_6K), "--skeleton",
                       str(meshes_dir / ADULT_SKELETON), "--motion", str(bad), "-o", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and not out.exists()
    assert "LeftForeArm" in err and "LeftElbowX" in err and str(bad) in err


# -------------------------------------------------------------------- export
@pytest.fixture(scope="session")
def exported(meshes_dir, adult_clip, tmp_path_factory, bind_cache):
    """``motionlap skin`` on the 6k adult for every method: {method: (glb, npz, seq dir)}."""
    out = tmp_path_factory.mktemp("skin_out")
    result = {}
    for method in METHODS:
        glb, npz, seq = out / f"{method}.glb", out / f"{method}.npz", out / f"seq_{method}"
        status = cli_main(["skin", str(meshes_dir / ADULT_6K), "--skeleton",
                           str(meshes_dir / ADULT_SKELETON), "--motion", str(adult_clip),
                           "-o", str(glb), "--cache", str(npz), "--method", method,
                           "--bind-cache", bind_cache]
                          + (["--sequence", str(seq), "--sequence-format", "ply"]
                             if method == "biharmonic" else []))
        assert status == 0
        result[method] = (glb, npz, seq)
    return result


@pytest.mark.parametrize("method", METHODS)
def test_point_cache_matches_in_memory(meshes_dir, adult_clip, exported, bind_cache, method):
    V, F = load_mesh(meshes_dir / ADULT_6K)
    skeleton, _ = read_skeleton_json(meshes_dir / ADULT_SKELETON)
    from motionlap.skinning.files import motion_on_skeleton
    motion = motion_on_skeleton(read_bvh(adult_clip), skeleton, "clip", "skeleton")
    expected = bind(V, F, skeleton, method, cache_dir=bind_cache, quiet=True).deform(
        motion.positions(), skeleton, twist_source=motion)
    with np.load(exported[method][1]) as z:
        np.testing.assert_array_equal(z["faces"], F)
        assert z["vertices"].shape == (12, len(V), 3)
        np.testing.assert_allclose(z["vertices"], expected, atol=1e-6)
    assert np.abs(expected[6] - V).max() > 0.1   # the clip really deforms the body


def test_sequence_written_in_vertex_order(meshes_dir, exported):
    _, npz, seq = exported["biharmonic"]
    files = sorted(seq.glob("*.ply"))
    assert len(files) == 12
    Vs, Fs = load_mesh(files[5])
    with np.load(npz) as z:
        np.testing.assert_allclose(Vs, z["vertices"][5], atol=1e-5)
        np.testing.assert_array_equal(Fs, z["faces"])


def _read_glb(path):
    data = path.read_bytes()
    magic, version, total = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and total == len(data)
    n_json, _ = struct.unpack_from("<I4s", data, 12)
    doc = json.loads(data[20:20 + n_json])
    n_bin, kind = struct.unpack_from("<I4s", data, 20 + n_json)
    assert kind == b"BIN\0"
    return doc, data[28 + n_json:28 + n_json + n_bin]


def _accessor(doc, blob, i):
    acc = doc["accessors"][i]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc["type"]]
    a = np.frombuffer(blob, dtype, acc["count"] * width, view["byteOffset"])
    return a.reshape(acc["count"], width)


def test_glb_animation_reproduces_bbw_cache(meshes_dir, exported):
    """Play the .glb by hand (node FK + LBS with its 4 weights): it follows the bbw cache."""
    glb, npz, _ = exported["bbw"]
    doc, blob = _read_glb(glb)
    prim = doc["meshes"][0]["primitives"][0]
    V = _accessor(doc, blob, prim["attributes"]["POSITION"]).astype(np.float64)
    joints = _accessor(doc, blob, prim["attributes"]["JOINTS_0"]).astype(np.int64)
    weights = _accessor(doc, blob, prim["attributes"]["WEIGHTS_0"]).astype(np.float64)
    skin = doc["skins"][0]
    ibm = _accessor(doc, blob, skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
    nodes = doc["nodes"]
    frame = 6
    local = {i: np.eye(4) for i in range(len(nodes))}
    for i, n in enumerate(nodes):
        local[i][:3, 3] = n.get("translation", [0, 0, 0])
    anim = doc["animations"][0]
    for ch in anim["channels"]:
        out = _accessor(doc, blob, anim["samplers"][ch["sampler"]]["output"])[frame]
        node = ch["target"]["node"]
        if ch["target"]["path"] == "rotation":
            local[node][:3, :3] = quat_to_matrix(np.asarray(out, np.float64)[[3, 0, 1, 2]])
        else:
            local[node][:3, 3] = out
    world = {}

    def visit(i, parent):
        world[i] = parent @ local[i]
        for c in nodes[i].get("children", []):
            visit(c, world[i])
    visit(skin["skeleton"], np.eye(4))
    jm = np.stack([world[j] @ ibm[k] for k, j in enumerate(skin["joints"])])
    Vh = np.concatenate([V, np.ones((len(V), 1))], axis=1)
    per = np.einsum("vkab,vb->vka", jm[joints], Vh)[..., :3]
    played = np.einsum("vk,vka->va", weights, per)
    with np.load(npz) as z:
        cached = z["vertices"][frame]
    d = np.linalg.norm(played - cached, axis=1)
    assert d.mean() < 2e-3 and d.max() < 0.03      # only the top-4 truncation differs


@pytest.mark.parametrize("method", METHODS)
def test_glb_passes_khronos_validator(exported, method):
    validator = validator_or_skip()
    report = validator.validate(exported[method][0])
    issues = report["issues"]
    assert issues["numErrors"] == 0, issues["messages"][:5]
    assert issues["numWarnings"] == 0, issues["messages"][:5]
    assert report["info"]["animationCount"] == 1


def test_validator_sees_a_broken_glb(exported, tmp_path):
    """The validator run is real: a glb with a wrong accessor count is an error."""
    validator = validator_or_skip()
    doc, blob = _read_glb(exported["biharmonic"][0])
    doc["accessors"][0]["count"] += 1000
    text = json.dumps(doc).encode()
    text += b" " * ((-len(text)) % 4)
    data = (struct.pack("<4sII", b"glTF", 2, 28 + len(text) + len(blob))
            + struct.pack("<I4s", len(text), b"JSON") + text
            + struct.pack("<I4s", len(blob), b"BIN\0") + blob)
    bad = tmp_path / "bad.glb"
    bad.write_bytes(data)
    assert validator.validate(bad)["issues"]["numErrors"] > 0


def test_top4_weights_normalised():
    rng = np.random.default_rng(0)
    W = rng.random((50, 10)) ** 4
    W[3] = 0
    j, w = top4_weights(W)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-6)
    strongest = np.argsort(-W, axis=1)[:, 0]
    assert np.all(j[np.arange(50) != 3, 0] == strongest[np.arange(50) != 3])
    assert w[3, 0] == 1 and np.all(j[3] == 0)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["biharmonic", "laplacian"])
def test_child_body_matches_artist_lbs(meshes_dir, bind_cache, method):
    """The child (same connectivity, so the artist weights apply): every pose within 1.5 cm."""
    V, F = load_mesh(meshes_dir / "mh_child.obj")
    skeleton, _ = read_skeleton_json(meshes_dir / "mh_child_skeleton.json")
    W = load_artist_weights(meshes_dir / "mh_cmu_mb_skin_weights.json", skeleton, len(V))
    b = bind(V, F, skeleton, method, cache_dir=bind_cache, quiet=True)
    for name, pose in standard_poses(skeleton).items():
        motion = posed_motion(skeleton, pose)
        d = np.linalg.norm(b.deform(motion.positions()[0], skeleton)
                           - artist_lbs(V, W, motion)[0], axis=1)
        assert d.mean() <= 0.015, f"child {method} {name}: {d.mean() * 100:.2f} cm"


def test_glb_reads_back_in_vertex_order(meshes_dir, exported):
    """The exported .glb is also a mesh input: same vertices and faces, same order."""
    V, F = load_mesh(meshes_dir / ADULT_6K)
    Vg, Fg = load_mesh(exported["bbw"][0])
    np.testing.assert_allclose(Vg, V, atol=1e-6)
    np.testing.assert_array_equal(Fg, F)


def test_live_mesh_follows_clip_joint_order(meshes_dir, adult_clip, bind_cache):
    """motionlap.skinning.live.LiveMesh (used by the viewer): positions in the clip's order."""
    from motionlap.skinning.live import LiveMesh
    from motionlap.skinning.files import motion_on_skeleton
    clip = read_bvh(adult_clip)
    live = LiveMesh(meshes_dir / ADULT_6K, meshes_dir / ADULT_SKELETON, clip.skeleton,
                    cache_dir=bind_cache, quiet=True)
    skeleton, _ = read_skeleton_json(meshes_dir / ADULT_SKELETON)
    on_skeleton = motion_on_skeleton(clip, skeleton, "clip", "skeleton")
    expected = live.binding.deform(on_skeleton.positions()[6], skeleton)
    np.testing.assert_allclose(live.deform(clip.positions()[6]), expected, atol=1e-9)
    assert live.faces.shape[1] == 3
    from motionlap.toolkit.skeleton import Skeleton
    sk = clip.skeleton
    renamed = Skeleton([n.replace("LeftHand", "LeftPalm") for n in sk.names], sk.parents,
                       sk.offsets, sk.channels, sk.end_site)
    with pytest.raises(MotionlapError, match="no joints"):
        LiveMesh(meshes_dir / ADULT_6K, meshes_dir / ADULT_SKELETON, renamed,
                 cache_dir=bind_cache, quiet=True)


def test_a_new_skinning_method_is_one_registration(adult, tmp_path, monkeypatch):
    """Rigid skinning (each vertex follows its nearest bone) added from outside the module:
    bound, cached, loaded back and deformed like the built-in methods."""
    from motionlap.skinning import bind as binding
    from motionlap.skinning.bind import SkinningMethod, joint_transforms, lbs, lbs_matrix

    V, F, skeleton, _ = adult

    def bind_rigid(V, F, bones, skeleton, params, quiet, path, timings):
        rest = skeleton.rest_positions()
        nearest = np.argmin(np.linalg.norm(V[:, None] - rest[None], axis=2), axis=1)
        W = np.eye(skeleton.num_joints)[nearest]
        return W, {"lbs_matrix": lbs_matrix(V, W)}

    def deform_rigid(b, P, skeleton, twist):
        return lbs(b.data["lbs_matrix"], *joint_transforms(skeleton, P, twist))

    monkeypatch.setattr(binding, "SKINNING_METHODS", dict(binding.SKINNING_METHODS))
    binding.register_method(SkinningMethod("rigid", {}, ("lbs_matrix",), on_tets=False,
                                           bind=bind_rigid, deform=deform_rigid))
    b = bind(V, F, skeleton, "rigid", cache_dir=str(tmp_path), quiet=True)
    rest = b.deform(skeleton.rest_positions(), skeleton)
    assert np.allclose(rest, V, atol=1e-9)
    again = bind(V, F, skeleton, "rigid", cache_dir=str(tmp_path), quiet=True)
    assert again.timings["cached"] and np.array_equal(again.joint_weights, b.joint_weights)
