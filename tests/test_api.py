"""The public API (``import motionlap``): one name installed, scripts of a few lines, examples
that run, a reference that builds."""
from __future__ import annotations

import doctest
import importlib
import os
import shutil
import subprocess
import sys
import zipfile

import numpy as np
import pytest

import motionlap
from motionlap.toolkit.paths import BUNDLED_CLIP, REPO_ROOT
from helpers import bvhio_positions
from test_architecture import LAYERS, module_name

PUBLIC = ("load", "save", "edit", "contacts", "load_character", "retarget", "skin", "render")


def modules_with_examples():
    files = [p for layer in LAYERS for p in sorted((REPO_ROOT / layer).rglob("*.py"))
             if ">>>" in p.read_text(encoding="utf-8")]
    return [module_name(p) for p in files]


@pytest.mark.parametrize("name", modules_with_examples())
def test_the_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0, result


def test_the_api_examples_are_found():
    assert "motionlap" in modules_with_examples()
    assert "motionlap.toolkit.solver" in modules_with_examples()


@pytest.mark.parametrize("name", PUBLIC)
def test_every_public_function_says_what_it_takes_and_gives(name):
    doc = getattr(motionlap, name).__doc__
    assert doc and "Parameters\n    ----------" in doc, name
    assert name in motionlap.__all__


def test_importing_motionlap_loads_the_core_only():
    code = ("import sys, motionlap; heavy = [m for m in ('open3d', 'igl', 'trimesh', "
            "'distributed', 'matplotlib') if m in sys.modules]; print(heavy)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]", r.stdout


SCRIPT = """
import sys
import numpy as np
import motionlap

walk = motionlap.load(sys.argv[1])
last, h = walk.num_frames - 1, walk.skeleton.height()
edited = motionlap.edit(walk, {"frames": [1, last], "constraints": [
    {"frames": [1, 1], "fixed": True}, {"frames": [last, last], "fixed": True},
    {"joint": "LeftHand", "frame": 50, "offset": [0, 0.1 * h, 0]}]})
motionlap.save(edited, "edited.bvh")
motionlap.save(edited, "report.json")
np.save("target.npy", walk.positions()[50, walk.skeleton.names.index("LeftHand")] + [0, 0.1 * h, 0])
"""


def test_a_script_outside_the_checkout_edits_and_saves(tmp_path, cmu_clip):
    """load / edit / save from another folder, a `toolkit.py` of the user's beside it, on a
    real clip: the written clip, read by an independent reader (bvhio), meets the target
    and keeps its bone lengths."""
    clip = cmu_clip("cmu_12_03_walk.bvh")
    (tmp_path / "toolkit.py").write_text("raise SystemExit('the user\\'s own toolkit.py')\n")
    (tmp_path / "script.py").write_text(SCRIPT)
    r = subprocess.run([sys.executable, "script.py", str(clip)], cwd=tmp_path,
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": ""})
    assert r.returncode == 0, r.stderr
    source = motionlap.load(clip)
    sk = source.skeleton
    names = [n for j, n in enumerate(sk.names) if not sk.end_site[j]]
    frames = [1, 50, 120]
    P = bvhio_positions(tmp_path / "edited.bvh", names, frames)
    P0 = bvhio_positions(clip, names, frames)
    target = np.load(tmp_path / "target.npy")
    h = sk.height()
    assert np.linalg.norm(P[1, names.index("LeftHand")] - target) < 0.01 * 0.1 * h
    index = {n: k for k, n in enumerate(names)}
    pairs = [(index[n], index[sk.names[sk.parents[j]]]) for j, n in enumerate(sk.names)
             if n in index and sk.parents[j] >= 0]
    a, b = np.array(pairs).T
    bones = np.linalg.norm(P[:, a] - P[:, b], axis=2)
    bones0 = np.linalg.norm(P0[:, a] - P0[:, b], axis=2)
    assert np.abs(bones - bones0).max() < 1e-4 * h
    assert (tmp_path / "report.json").read_text().lstrip().startswith("{")


def test_errors_name_the_argument_not_a_flag(tmp_path):
    with pytest.raises(motionlap.MotionlapError) as e:
        motionlap.load(BUNDLED_CLIP, scale=float("inf"))
    assert "scale must be" in e.value.message and "--" not in e.value.message
    with pytest.raises(motionlap.MotionlapError) as e:
        motionlap.load(BUNDLED_CLIP, asf="x.asf")
    assert e.value.message.startswith("asf does not apply")
    walk = motionlap.load(BUNDLED_CLIP)
    with pytest.raises(motionlap.MotionlapError) as e:   # the scale it suggests is the right one
        motionlap.retarget(walk, walk.skeleton, scale=10.0)
    assert "at scale 10:" in e.value.message and e.value.message.endswith("near 1")
    with pytest.raises(motionlap.MotionlapError) as e:
        motionlap.save(object(), tmp_path / "x.bvh")
    assert "cannot save a object" in e.value.message
    assert not (tmp_path / "x.bvh").exists()


def test_retarget_onto_a_skeleton_and_save_as_bvh(tmp_path):
    walk = motionlap.load(BUNDLED_CLIP)
    sk = walk.skeleton
    longer = motionlap.Skeleton(sk.names, sk.parents, sk.offsets * np.where(
        np.arange(sk.num_joints)[:, None] > 0, 1.2, 1.0), list(sk.channels), sk.end_site)
    r = motionlap.retarget(walk, longer)
    assert r.character is None and r.motion.num_frames == walk.num_frames
    P = r.motion.positions()
    bones = np.linalg.norm(P[:, 1:] - P[:, sk.parents[1:]], axis=2)
    assert np.allclose(bones, np.linalg.norm(longer.offsets[1:], axis=1)[None], atol=1e-6)
    motionlap.save(r, tmp_path / "longer.bvh")
    assert motionlap.load(tmp_path / "longer.bvh").skeleton.names == sk.names
    with pytest.raises(motionlap.MotionlapError, match="no character to write as .glb"):
        motionlap.save(r, tmp_path / "longer.glb")


def test_retarget_onto_a_rigged_character_adds_one_animation(characters_dir, cmu_clip, tmp_path):
    from motionlap.skinning.gltf_doc import GltfDocument

    path = characters_dir / "kaykit_manny" / "manny_med_mod.gltf"
    walk = motionlap.load(cmu_clip("cmu_02_01_walk.bvh"))
    character = motionlap.load_character(path)
    r = motionlap.retarget(walk, character, scale=0.056444)
    motionlap.save(r, tmp_path / "manny.glb")
    before = len(GltfDocument(path).json.get("animations", []))
    doc = GltfDocument(tmp_path / "manny.glb")
    assert len(doc.json["animations"]) == before + 1
    times = doc.json["animations"][-1]["samplers"][0]["input"]
    assert doc.json["accessors"][times]["count"] == walk.num_frames
    with pytest.raises(motionlap.MotionlapError, match="output is an input"):
        motionlap.save(r, path)


def test_contacts_are_per_foot_joint_and_frame():
    walk = motionlap.load(BUNDLED_CLIP)
    found = motionlap.contacts(walk)
    assert found and all(v.shape == (walk.num_frames,) and v.dtype == bool
                         for v in found.values())
    assert any(v.any() for v in found.values()) and not all(v.all() for v in found.values())


def test_a_wheel_installs_motionlap_and_nothing_else(tmp_path):
    # built from a copy: an in-tree build leaves build/ behind in the checkout
    src = tmp_path / "src"
    shutil.copytree(REPO_ROOT, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "out", "build", "*.egg-info", "__pycache__", "tests", "docs"))
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                        "--no-build-isolation", "-w", str(tmp_path), str(src)],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = tmp_path.glob("motionlap-*.whl")
    tops = {n.split("/")[0] for n in zipfile.ZipFile(wheel).namelist()}
    assert tops == {"motionlap", wheel.name.split("-py")[0] + ".dist-info"}, tops
    names = zipfile.ZipFile(wheel).namelist()
    assert "motionlap/toolkit/solver.py" in names and "motionlap/__init__.py" in names


@pytest.mark.slow
def test_the_reference_builds_without_warnings(tmp_path):
    """``make docs`` (sphinx and numpydoc are in the [test] extra: a missing one fails here)."""
    r = subprocess.run([sys.executable, "-m", "sphinx", "-E", "-q", "-W", "--keep-going",
                        "-b", "html", "-d", str(tmp_path / "doctrees"),
                        str(REPO_ROOT / "docs" / "api"), str(tmp_path / "html")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "motionlap.retarget" in (tmp_path / "html" / "index.html").read_text()


@pytest.mark.parametrize("layer", [name for name in LAYERS if name != "motionlap"])
def test_the_reference_lists_every_module_of_a_layer(layer):
    listed = (REPO_ROOT / "docs" / "api" / f"{layer}.rst").read_text().split()
    modules = {p.stem for p in (REPO_ROOT / layer).glob("*.py") if not p.stem.startswith("_")}
    assert modules <= set(listed), sorted(modules - set(listed))
