"""Generate ``data/walk_character.obj`` (+ its SKELETON.json) for the bundled clip.

Run from the repository root (needs the skinning extra: manifold3d, trimesh)::

    python scripts/make_character.py [--clip data/walk.bvh] [--out data/walk_character.obj]

The body is :func:`motionlap.skinning.procedural.character_mesh` around the clip's rest
pose (CMU units, Y up); the skeleton file beside it
(``walk_character_skeleton.json``) is that rest pose, so::

    motionlap skin data/walk_character.obj --skeleton data/walk_character_skeleton.json \
        --motion data/walk.bvh -o out/walk_character.glb

works out of the box. The mesh is checked the way TetGen needs (closed,
manifold, no self-intersections) before it is written.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent

from motionlap.skinning.mesh_io import check_for_tetgen, save_mesh  # noqa: E402
from motionlap.skinning.procedural import character_mesh, skeleton_json_doc  # noqa: E402
from motionlap.toolkit.atomic import write_text_atomic  # noqa: E402
from motionlap.toolkit.bvh import read_bvh  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clip", default=str(REPO_ROOT / "data" / "walk.bvh"))
    ap.add_argument("--out", default=str(REPO_ROOT / "data" / "walk_character.obj"))
    ap.add_argument("--segments", type=int, default=24)
    args = ap.parse_args(argv)
    skeleton = read_bvh(args.clip).skeleton
    V, F = character_mesh(skeleton, segments=args.segments)
    check_for_tetgen(V, F, args.out)
    out = Path(args.out)
    save_mesh(out, V, F)
    skel_path = out.with_name(out.stem + "_skeleton.json")
    doc = skeleton_json_doc(skeleton, units="CMU units (1 unit = 0.056444 m)", up_axis="+Y")
    write_text_atomic(skel_path, json.dumps(doc, indent=1) + "\n")
    print(f"{out}: {len(V)} vertices, {len(F)} triangles, {out.stat().st_size / 1e3:.0f} kB; "
          f"{skel_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
