"""Blender's glTF importer sees the joints where our reader says they are.

``scripts/blender_joints.py`` runs under a Python that has Blender as a module
(``bpy``, 370 MB: not a project dependency): it imports a .glb with Blender's
glTF importer (default options), plays one of its animations and writes every
pose bone's world position at some frames, in glTF axes. These tests compare
that with :func:`motionlap.skinning.gltf_motion.read_gltf_motion` at the same frames
(frame ``k`` at ``k * frame_time`` seconds): every joint Blender and the file
both have within 1 mm (0.001 in the scene's world units, metres by glTF's
convention, with the file's scale nodes applied on both sides).

Blender is found through ``MOTIONLAP_BLENDER_PYTHON`` only; without it these
tests skip::

    MOTIONLAP_BLENDER_PYTHON=/path/to/python-with-bpy make test PYTEST_ARGS=-k blender

Joints are matched through their glTF nodes: Blender names a bone after its
node (``Node_<index>`` for an unnamed one, names cut to 63 bytes; a name
repeated in the rig is ambiguous and left unmatched). :func:`blender_joint_errors`
measures one file and animation, for reuse on retargeted outputs.
"""
from __future__ import annotations

import json
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from helpers import shared_path

from motionlap.skinning.gltf_doc import GltfDocument
from motionlap.skinning.gltf_motion import animation_names, read_gltf_motion
from motionlap.skinning.rig import load_rig
from motionlap.toolkit.paths import REPO_ROOT

BLENDER_ENV = "MOTIONLAP_BLENDER_PYTHON"
SCRIPT = REPO_ROOT / "scripts" / "blender_joints.py"
#: the largest distance allowed between Blender's joint and ours (world units: metres)
TOLERANCE = 1e-3
#: Blender's importer has no decoder for these
UNREADABLE_EXTENSIONS = {"EXT_meshopt_compression"}
#: the shared characters that have animations, relative to ``characters_dir``
ANIMATED = ["cesium_man/CesiumMan.glb", "robot_expressive/RobotExpressive.glb",
            "kaykit_manny/Med_General_anim.glb",
            "valid_avatars/AIAN_F_1_Casual.glb", "valid_avatars/Black_M_1_Casual.glb"]


class BlenderCannotRead(RuntimeError):
    """The file needs an extension Blender's glTF importer does not have."""


def blender_python() -> str | None:
    """The Python with ``bpy`` named by $MOTIONLAP_BLENDER_PYTHON, or None."""
    path = os.environ.get(BLENDER_ENV, "").strip()
    return path if path and os.path.isfile(path) and os.access(path, os.X_OK) else None


def unreadable_by_blender(path: str | os.PathLike) -> list[str]:
    """The required extensions of the file that Blender's importer cannot decode."""
    required = GltfDocument(path).json.get("extensionsRequired", []) or []
    return [e for e in required if e in UNREADABLE_EXTENSIONS]


def blender_bone_names(path: str | os.PathLike) -> dict[str, str]:
    """Our reader's joint name -> the name Blender's importer gives its bone.

    The node's name (``Node_<index>`` when it has none), cut to 63 UTF-8
    bytes; a name that two joints would share is left out (Blender makes
    it ``.001`` in an order we do not reproduce).
    """
    rig = load_rig(path, require_legs=False, humanoid=False)
    wanted = {}
    for name, n in zip(rig.names, rig.nodes):
        raw = rig.doc.nodes[int(n)].get("name")
        bone = raw if isinstance(raw, str) and raw else f"Node_{int(n)}"
        wanted[name] = bone.encode("utf-8")[:63].decode("utf-8", "ignore")
    counts: dict[str, int] = {}
    for bone in wanted.values():
        counts[bone] = counts.get(bone, 0) + 1
    return {name: bone for name, bone in wanted.items() if counts[bone] == 1}


def run_blender_joints(glb_path, animation: str, frames, frame_time: float | None = None,
                       python: str | None = None, timeout: float = 600) -> dict:
    """Run ``scripts/blender_joints.py`` under the bpy Python: its JSON output."""
    python = python or blender_python()
    if python is None:
        raise RuntimeError(f"no Python with bpy: set {BLENDER_ENV}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "joints.json"
        cmd = [python, str(SCRIPT), str(Path(glb_path).resolve()), animation, str(out),
               "--frames", *[str(int(k)) for k in frames]]
        if frame_time:
            cmd += ["--frame-time", repr(float(frame_time))]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              cwd=tmp)
        if proc.returncode != 0 or not out.is_file():
            tail = (proc.stderr or proc.stdout)[-2000:]
            raise RuntimeError(f"blender_joints.py failed ({proc.returncode}) on {glb_path} "
                               f"{animation!r}:\n{tail}")
        return json.loads(out.read_text(encoding="utf-8"))


def default_frames(num_frames: int) -> list[int]:
    """Frames 0, 10, 20, or for a shorter animation its first, middle and last."""
    if num_frames > 20:
        return [0, 10, 20]
    return sorted({0, (num_frames - 1) // 2, num_frames - 1})


def blender_joint_errors(glb_path, animation: str, frames=None, python: str | None = None
                         ) -> dict:
    """How far Blender's joints are from our reader's, for one file and animation.

    Parameters
    ----------
    glb_path : path of a .glb/.gltf Blender can import
    animation : its name (as :func:`read_gltf_motion` takes it)
    frames : frame indices of the animation (default: :func:`default_frames`)
    python : the Python with bpy (default: $MOTIONLAP_BLENDER_PYTHON)

    Returns
    -------
    dict
        ``max_error`` (world units), ``worst`` (joint, frame, error),
        ``errors`` {joint: largest error over the frames}, ``per_frame``
        {joint: [error per frame]}, ``matched`` (count), ``unmatched``
        (our joints Blender has no bone for), ``blender_only`` (bones that
        are not joints of ours), ``frames``, ``frame_time``, ``num_frames``,
        ``blender`` (the script's output less the joints).
    """
    missing = unreadable_by_blender(glb_path)
    if missing:
        raise BlenderCannotRead(f"{glb_path} requires {', '.join(missing)}, which Blender's "
                                "glTF importer cannot read")
    motion = read_gltf_motion(glb_path, animation=animation)
    frames = default_frames(motion.num_frames) if frames is None else [int(k) for k in frames]
    if not frames or min(frames) < 0 or max(frames) >= motion.num_frames:
        raise ValueError(f"frames {frames}: {glb_path} {animation!r} has frames 0 to "
                         f"{motion.num_frames - 1}")
    out = run_blender_joints(glb_path, animation, frames, motion.frame_time, python)
    ours = motion.positions()[frames]                                    # (n, J, 3)
    theirs = out.pop("joints")
    to_bone = blender_bone_names(glb_path)
    errors, per_frame, unmatched, used = {}, {}, [], set()
    for j, name in enumerate(motion.skeleton.names):
        bone = name if name in theirs else to_bone.get(name)
        if bone not in theirs:
            unmatched.append(name)
            continue
        used.add(bone)
        d = np.linalg.norm(np.asarray(theirs[bone], dtype=np.float64) - ours[:, j], axis=1)
        per_frame[name] = [float(x) for x in d]
        errors[name] = float(d.max())
    worst = (None, None, 0.0)
    for name, d in per_frame.items():
        k = int(np.argmax(d))
        if d[k] > worst[2]:
            worst = (name, frames[k], d[k])
    return {"max_error": worst[2], "worst": worst, "errors": errors, "per_frame": per_frame,
            "matched": len(errors), "unmatched": unmatched,
            "blender_only": sorted(set(theirs) - used), "frames": frames,
            "frame_time": motion.frame_time, "num_frames": motion.num_frames,
            "blender": out}


def describe(name: str, result: dict) -> str:
    bad = {j: e for j, e in result["errors"].items() if e > TOLERANCE}
    top = sorted(bad.items(), key=lambda kv: -kv[1])[:6]
    kept = "" if result["blender"].get("node_pose_kept") else \
        " (Blender kept the first animation's pose on the joints this one does not move)"
    return (f"{name}: max {result['max_error']:.3g} at {result['worst'][0]!r} frame "
            f"{result['worst'][1]}; {len(bad)}/{result['matched']} joints over {TOLERANCE}: "
            + ", ".join(f"{j} {e:.3g}" for j, e in top) + kept)


@pytest.fixture(scope="session")
def bpy_python() -> str:
    python = blender_python()
    if python is None:
        given = os.environ.get(BLENDER_ENV, "").strip()
        why = f"{BLENDER_ENV}={given!r} is not an executable file" if given else \
            f"no Python with Blender as a module: set {BLENDER_ENV}=/path/to/python"
        pytest.skip(f"{why} (one where `import bpy` works) to run the Blender comparison")
    return python


@pytest.mark.slow
@pytest.mark.parametrize("rel", ANIMATED)
def test_blender_sees_our_joints(bpy_python, characters_dir, rel):
    path = shared_path(characters_dir / rel)
    missing = unreadable_by_blender(path)
    if missing:
        pytest.skip(f"{rel} requires {', '.join(missing)}, which Blender's glTF importer "
                    "cannot read")
    names = animation_names(GltfDocument(path))
    assert names, f"{rel} has no animation"
    failures, unmatched = [], {}
    for name in names:        # every animation, so one run reports them all
        try:
            result = blender_joint_errors(path, name, python=bpy_python)
        except Exception as e:          # our reader or Blender failing on one animation
            failures.append(f"{rel} {name!r}: {type(e).__name__}: {e}")
            continue
        if not result["matched"]:
            failures.append(f"{rel} {name!r}: no joint matched Blender's bones "
                            f"({len(result['blender_only'])} bones)")
        if result["unmatched"]:
            unmatched[name] = result["unmatched"]
        if result["max_error"] > TOLERANCE:
            failures.append(describe(f"{rel} {name!r}", result))
    assert not failures, f"{len(failures)} of {len(names)} animations:\n" + "\n".join(failures)
    assert not unmatched, f"{rel}: joints Blender has no bone for: {unmatched}"


RETARGETED = ["kaykit_manny/manny_med_mod.gltf", "cesium_man/CesiumMan.glb",
              "robot_expressive/RobotExpressive.glb", "vrm0_cryptovoxels/cryptovoxels.vrm",
              "valid_avatars/AIAN_F_1_Casual.glb", "valid_avatars/Black_M_1_Casual.glb"]


@pytest.mark.slow
@pytest.mark.parametrize("rel", RETARGETED)
def test_blender_plays_our_retargeted_walk(bpy_python, characters_dir, cmu_clip, tmp_path, rel):
    """A CMU walk retargeted onto the character: Blender's armature joints at three frames
    within 1 mm of the file's (the VALID avatars written with --decompress, which Blender
    needs: it has no EXT_meshopt_compression)."""
    from motionlap.skinning.files import retarget_files

    path = characters_dir / rel
    out = tmp_path / "walk.glb"
    retarget_files([str(cmu_clip("cmu_02_01_walk.bvh"))], [str(path)], [str(out)],
                   scale=0.056444, quiet=True, decompress=bool(unreadable_by_blender(path)))
    result = blender_joint_errors(out, "cmu_02_01_walk", frames=[0, 150, 300],
                                  python=bpy_python)
    assert result["matched"] and not result["unmatched"], result["unmatched"]
    assert result["max_error"] <= TOLERANCE, describe(rel, result)
