"""The README's Python examples run as written (on a real clip and a real character)."""
import json
import re

import numpy as np

from motionlap.toolkit.paths import REPO_ROOT

README = REPO_ROOT / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def test_the_api_examples_run(cmu_clip, characters_dir, tmp_path, monkeypatch):
    """The five-line edit and the retarget onto a character, in the README's order."""
    clip = cmu_clip("cmu_02_01_walk.bvh")
    (tmp_path / "lift.edits.json").write_text(json.dumps({"constraints": [
        {"frames": [1, 1], "fixed": True}, {"frames": [343, 343], "fixed": True},
        {"joint": "RightFoot", "frame": 150, "offset": [0, 2.0, 0]}]}))
    manny = characters_dir / "kaykit_manny" / "manny_med_mod.gltf"
    monkeypatch.chdir(tmp_path)
    edit, retarget = python_blocks()[:2]
    scope: dict = {}
    exec(compile(edit.replace('"walk.bvh"', repr(str(clip))), "README.md", "exec"), scope)
    import motionlap

    assert scope["edited"].report["target_error_relative_max"] < 0.01
    assert motionlap.load("lifted.bvh").num_frames == scope["walk"].num_frames
    exec(compile(retarget.replace('"manny.glb"', repr(str(manny))), "README.md", "exec"), scope)
    back = motionlap.load("manny_walks.bvh")
    assert back.num_frames == scope["walk"].num_frames
    assert (tmp_path / "manny_walks.glb").stat().st_size > 1000


def test_the_solver_example_runs(cmu_clip):
    block = next(b for b in python_blocks() if "MotionLaplacianEditor" in b)
    code = block.replace('"walk.bvh"', repr(str(cmu_clip("cmu_02_01_walk.bvh"))))
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    res, edited = scope["res"], scope["edited"]
    assert res.rde_history[-1] <= 1e-4
    assert edited.num_frames == scope["m"].num_frames
    assert np.isfinite(res.positions).all()
