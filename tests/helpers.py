"""Small helpers shared by the tests (no data: data comes from conftest fixtures)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def bvhio_positions(path: Path, names: list[str], frames) -> np.ndarray:
    """World positions (len(frames), len(names), 3) from ``bvhio``, an independent BVH reader."""
    import bvhio

    root = bvhio.readAsHierarchy(str(path))
    by_name = {j.Name: j for j, _, _ in root.layout()}
    out = []
    for f in frames:
        root.loadPose(int(f))
        out.append([list(by_name[n].PositionWorld) for n in names])
    return np.array(out, dtype=np.float64)


def write_json(path: Path, doc) -> Path:
    path.write_text(json.dumps(doc, indent=1))
    return path
