"""Every command that reads a clip reads .amc (with its .asf) and glTF animations (FILE#NAME)."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys


from motionlap.toolkit.paths import REPO_ROOT


def _run(*args):
    return subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", *map(str, args)],
                          capture_output=True, text=True, cwd=REPO_ROOT, timeout=600)


def _edits(tmp_path, joint: str, frames: int):
    path = tmp_path / "edits.json"
    path.write_text(json.dumps({"frames": [0, frames - 1], "constraints": [
        {"joint": joint, "frame": frames // 2, "offset": [0, 0.5, 0]}]}))
    return path


def test_amc_in_info_edit_and_the_asf_beside(mocap_dir, tmp_path):
    for f in ("11.asf", "11_01.amc"):
        shutil.copy(mocap_dir / "asfamc" / f, tmp_path / f)
    amc = tmp_path / "11_01.amc"
    r = _run("info", amc)
    assert r.returncode == 0 and "597 frames" in r.stdout, r.stderr
    r = _run("edit", amc, "--edits", _edits(tmp_path, "rfoot", 597), "-o", tmp_path / "e.bvh",
             "-q")
    assert r.returncode == 0, r.stderr
    assert "rfoot" in (tmp_path / "e.bvh").read_text()
    (tmp_path / "11.asf").rename(tmp_path / "subject.asf")
    r = _run("info", amc)
    assert r.returncode == 2 and "--asf" in r.stderr and "11.asf" in r.stderr
    r = _run("info", amc, "--asf", tmp_path / "subject.asf")
    assert r.returncode == 0, r.stderr
    r = _run("info", mocap_dir / "cmu_02_01_walk.bvh", "--asf", tmp_path / "subject.asf")
    assert r.returncode == 2 and "does not apply" in r.stderr


def test_a_gltf_animation_is_a_clip(characters_dir, tmp_path):
    robot = characters_dir / "robot_expressive" / "RobotExpressive.glb"
    r = _run("info", robot)            # a character: described, its animations listed
    assert r.returncode == 0 and "Walking" in r.stdout and "faces +Z" in r.stdout, r.stderr
    r = _run("info", f"{robot}#Walking")
    assert r.returncode == 0 and "frames" in r.stdout and "Hips" in r.stdout, r.stderr
    r = _run("info", robot, "--animation", "Walking", "--json")
    frames = json.loads(r.stdout)["frames"]
    assert r.returncode == 0 and frames > 10
    r = _run("info", f"{robot}#NoSuchClip")
    assert r.returncode == 2 and "Walking" in r.stderr       # names the ones there are
    r = _run("edit", f"{robot}#Walking", "--edits", _edits(tmp_path, "Head", frames),
             "-o", tmp_path / "walk.bvh", "-q")
    assert r.returncode == 0, r.stderr
    r = _run("retarget", f"{robot}#Walking", "--to",
             characters_dir / "valid_avatars" / "Black_M_1_Casual.glb", "-o", tmp_path / "v.glb")
    assert r.returncode == 0, r.stderr


def test_several_animations_need_a_name(characters_dir, tmp_path):
    r = _run("info", characters_dir / "cesium_man" / "CesiumMan.glb", "--animation", "nope")
    assert r.returncode == 2 and "animation0" in r.stderr
    r = _run("edit", characters_dir / "cesium_man" / "CesiumMan.glb", "--edits",
             _edits(tmp_path, "joint0", 10), "-o", tmp_path / "never.bvh")
    assert r.returncode == 2 and "name one" in r.stderr, r.stderr
    assert not (tmp_path / "never.bvh").exists()
