"""The README's Python example runs as written (on a real clip)."""
import re

from toolkit.paths import REPO_ROOT

README = REPO_ROOT / "README.md"


def test_readme_python_example_runs(cmu_clip):
    block = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    code = block.replace('"walk.bvh"', repr(str(cmu_clip("cmu_02_01_walk.bvh"))))
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    res, edited = scope["res"], scope["edited"]
    assert res.rde_history[-1] <= 1e-4
    assert edited.num_frames == scope["m"].num_frames
