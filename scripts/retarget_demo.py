"""The retargeting demo: CMU clips onto the MakeHuman adult and child, with meshes.

    python scripts/retarget_demo.py [--shared ../shared] [--out out/retarget]

Retargets the walk cmu_02_01 onto the adult and the child, and the two-person
take 20_03/21_03 onto the child (A) and the adult (B) in one graph; writes the
BVHs, the animated .glb files (``motionlap retarget ... --mesh``), the reports,
and ``side_by_side.png``: the skinned meshes at a foot-contact frame and at an
interaction frame (Open3D offscreen).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

CMU_TO_M = "0.056444"


def render(meshes, out_png, width=1600, height=800):
    """meshes: list of (vertices (n,3), faces (m,3), colour); one offscreen picture."""
    import numpy as np

    from motionlap.viewer._open3d import import_open3d

    o3d = import_open3d()
    R = o3d.visualization.rendering
    r = R.OffscreenRenderer(width, height)
    r.scene.set_background([1, 1, 1, 1])
    # software rendering (lavapipe): shadows and post-processing cost minutes a picture
    r.scene.view.set_shadowing(False)
    r.scene.view.set_post_processing(False)
    lo = np.min([v.min(0) for v, _, _ in meshes], axis=0)
    hi = np.max([v.max(0) for v, _, _ in meshes], axis=0)
    for i, (v, f, colour) in enumerate(meshes):
        m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(f))
        m.compute_vertex_normals()
        mat = R.MaterialRecord()
        mat.shader = "defaultLit"
        mat.base_color = [*colour, 1.0]
        r.scene.add_geometry(f"m{i}", m, mat)
    floor = o3d.geometry.TriangleMesh.create_box(hi[0] - lo[0] + 2, 0.01, hi[2] - lo[2] + 2)
    floor.translate([lo[0] - 1, -0.01, lo[2] - 1])
    fm = R.MaterialRecord()
    fm.shader = "defaultLit"
    fm.base_color = [0.8, 0.8, 0.8, 1.0]
    r.scene.add_geometry("floor", floor, fm)
    r.scene.scene.set_sun_light([-0.4, -1, -0.6], [1, 1, 1], 60000)
    r.scene.scene.enable_sun_light(True)
    center = (lo + hi) / 2
    extent = np.linalg.norm(hi - lo)
    r.setup_camera(35, center, center + np.array([1.6, 0.35, 0.9]) * extent * 1.1, [0, 1, 0])
    o3d.io.write_image(str(out_png), r.render_to_image())


def main() -> int:
    p = argparse.ArgumentParser()
    from motionlap.toolkit.paths import shared_dir

    p.add_argument("--shared", default=str(shared_dir()))
    p.add_argument("--out", default=str(REPO / "out" / "retarget"))
    p.add_argument("--method", default="bbw")
    args = p.parse_args()
    shared, out = Path(args.shared), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mocap, meshes = shared / "mocap", shared / "meshes"
    from motionlap.skinning.files import retarget_files
    from motionlap.toolkit.errors import MotionlapError

    people = {"adult": "mh_adult_male", "child": "mh_child"}
    jobs = [("walk_adult", ["cmu_02_01_walk.bvh"], ["adult"]),
            ("walk_child", ["cmu_02_01_walk.bvh"], ["child"]),
            ("pair", ["cmu_20_03_link_arms_walk_subjA.bvh", "cmu_21_03_link_arms_walk_subjB.bvh"],
             ["child", "adult"])]
    for name, clips, who in jobs:
        try:
            retarget_files([str(mocap / c) for c in clips],
                           [str(meshes / f"{people[w]}_skeleton.json") for w in who],
                           [str(out / f"{name}_{i}_{w}.{ext}") for ext in ("bvh", "glb")
                            for i, w in enumerate(who)],
                           meshes=[str(meshes / f"{people[w]}.obj") for w in who],
                           method=args.method, scale=float(CMU_TO_M),
                           report=str(out / f"{name}.report.json"), quiet=True)
        except MotionlapError as e:
            print(f"retarget_demo: {e.format()}", file=sys.stderr)
            return 1
    # side by side: the two walkers at a contact frame, and the pair
    from motionlap.skinning.live import LiveMesh
    from motionlap.toolkit.bvh import read_bvh

    shown = []
    colours = {"adult": (0.85, 0.62, 0.50), "child": (0.55, 0.70, 0.90)}
    rep = json.loads((out / "pair.report.json").read_text())
    frame = 138
    for name, who, shift in (("walk", ["adult"], -1.2), ("walk", ["child"], -0.5),
                             ("pair", ["child", "adult"], 0.6)):
        for i, w in enumerate(who):
            bvh = out / (f"walk_{w}_0_{w}.bvh" if name == "walk" else f"pair_{i}_{w}.bvh")
            m = read_bvh(bvh)
            live = LiveMesh(meshes / f"{people[w]}.obj", meshes / f"{people[w]}_skeleton.json",
                            m.skeleton, method=args.method, quiet=True)
            f = min(frame, m.num_frames - 1)
            P = m.positions()[f]
            origin = P[0] * [1, 0, 1] if name == "walk" else pair_origin(out)
            v = live.deform(P) - origin + [shift, 0, 0]
            shown.append((v, live.faces, colours[w]))
    render(shown, out / "side_by_side.png")
    print(f"wrote {out}/side_by_side.png; pair interaction error max "
          f"{rep['interactions']['error_max']:.4f} m "
          f"(naive {rep['interactions']['naive_error_max']:.3f})")
    return 0


def pair_origin(out):
    from motionlap.toolkit.bvh import read_bvh
    P = read_bvh(out / "pair_0_child.bvh").positions()
    Q = read_bvh(out / "pair_1_adult.bvh").positions()
    f = min(138, len(P) - 1)
    return ((P[f, 0] + Q[f, 0]) / 2) * [1, 0, 1]


if __name__ == "__main__":
    sys.exit(main())
