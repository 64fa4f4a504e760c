"""The procedural character: watertight capsules around any skeleton, accepted by TetGen."""
from __future__ import annotations

import json

import numpy as np
import pytest

from helpers import require_extra

igl = require_extra("igl", "skinning")
require_extra("manifold3d", "skinning")

from motionlap.skinning.bind import bind  # noqa: E402
from motionlap.skinning.mesh_io import check_for_tetgen, load_mesh  # noqa: E402
from motionlap.skinning.procedural import (bone_radii, character_mesh,  # noqa: E402
                                           skeleton_json_doc)
from motionlap.toolkit.bvh import read_bvh  # noqa: E402
from motionlap.toolkit.paths import DATA_DIR  # noqa: E402
from motionlap.toolkit.skeleton_json import read_skeleton_json  # noqa: E402


def _inside(V, F, points):
    return igl.fast_winding_number(V, F, np.ascontiguousarray(points, np.float64)) > 0.5


@pytest.mark.parametrize("source", ["walk", "cmu"])
def test_character_is_watertight_and_holds_the_skeleton(source, bundled_walk, cmu_clip):
    path = bundled_walk if source == "walk" else cmu_clip("cmu_02_01_walk.bvh")
    motion = read_bvh(path)
    sk = motion.skeleton
    V, F = character_mesh(sk)
    check_for_tetgen(V, F, "generated")          # closed, manifold, no self-intersection
    P = sk.rest_positions()
    t = np.linspace(0, 1, 7)[:, None, None]
    samples = (P[sk.parents[1:]][None] * (1 - t) + P[1:][None] * t).reshape(-1, 3)
    assert _inside(V, F, samples).all()
    # thicker torso than forearm
    r = bone_radii(sk)
    assert r[sk.index("Spine")] > 2 * r[sk.index("LeftForeArm")]
    # TetGen and the weights accept it, and the clip deforms it
    b = bind(V, F, sk, "biharmonic", cache_dir=False, quiet=True)
    out = b.deform(motion.positions()[:5], sk)
    assert out.shape == (5, len(V), 3) and np.isfinite(out).all()


def test_shipped_character_matches_the_bundled_clip(bundled_walk):
    obj = DATA_DIR / "walk_character.obj"
    skel = DATA_DIR / "walk_character_skeleton.json"
    # committed with the code (scripts/make_character.py makes it): missing is a broken checkout
    assert obj.is_file(), f"{obj} is missing"
    assert obj.stat().st_size < 1_000_000
    V, F = load_mesh(obj)
    check_for_tetgen(V, F, str(obj))
    sk_json, _ = read_skeleton_json(skel)
    sk_clip = read_bvh(bundled_walk).skeleton
    assert sk_json.names == sk_clip.names
    np.testing.assert_allclose(sk_json.rest_positions(), sk_clip.rest_positions(), atol=1e-5)
    assert _inside(V, F, sk_clip.rest_positions()[1:]).all()


def test_skeleton_json_round_trip(bundled_walk, tmp_path):
    sk = read_bvh(bundled_walk).skeleton
    path = tmp_path / "s.json"
    path.write_text(json.dumps(skeleton_json_doc(sk)))
    back, meta = read_skeleton_json(path)
    assert back.names == sk.names and np.array_equal(back.parents, sk.parents)
    np.testing.assert_allclose(back.rest_positions(), sk.rest_positions(), atol=1e-6)
