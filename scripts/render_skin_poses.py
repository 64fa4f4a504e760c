"""Render the deformed MakeHuman adult at several poses, per skinning method, to PNGs.

Run from the repository root (needs the skinning extra and matplotlib)::

    python scripts/render_skin_poses.py [--meshes ../shared/meshes] [--out out/skin_poses]

For every pose of :func:`motionlap.skinning.poses.standard_poses` (60-degree elbow
bends, arms forward, legs, spine) it writes one PNG: a row per method
(artist-weight LBS reference, bbw, biharmonic, laplacian), front, side and an
elbow close-up, shaded by the distance to the reference (mm). Matplotlib
only (orthographic projection, painter's algorithm, Lambert shading), so it
runs headless anywhere.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parent.parent

from motionlap.skinning.bind import METHODS, bind  # noqa: E402
from motionlap.skinning.mesh_io import load_mesh  # noqa: E402
from motionlap.skinning.poses import (artist_lbs, load_artist_weights, posed_motion,  # noqa: E402
                                      standard_poses)
from motionlap.toolkit.skeleton_json import read_skeleton_json  # noqa: E402

VIEWS = {"front": (np.eye(3), None),
         "side": (np.array([[0, 0, -1.0], [0, 1, 0], [1, 0, 0]]).T, None)}


def draw(ax, V, F, rotation, error=None, box=None, title=""):
    """Orthographic, depth-sorted, Lambert-shaded triangles on a matplotlib axis."""
    from matplotlib.collections import PolyCollection
    X = V @ rotation          # camera looks along -Z of the rotated frame
    T = X[F]
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    facing = n[:, 2] > 0
    order = np.argsort(T[:, :, 2].mean(axis=1))
    order = order[facing[order]]
    light = np.clip(n[order] @ np.array([0.3, 0.4, 0.87]), 0.0, 1.0) * 0.75 + 0.25
    if error is None:
        colours = np.stack([light * 0.85, light * 0.72, light * 0.62], axis=1)
    else:
        import matplotlib
        e = np.clip(error[F[order]].mean(axis=1) / 0.03, 0, 1)
        colours = matplotlib.colormaps["viridis"](e)[:, :3] * light[:, None]
    ax.add_collection(PolyCollection(T[order][:, :, :2], facecolors=colours, edgecolors="none",
                                     antialiased=False))
    lo, hi = (X[:, :2].min(0), X[:, :2].max(0)) if box is None else box
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(title, fontsize=8)


def _bend_camera(P, skeleton):
    """Rotation whose third column is the left elbow's bending-plane normal: (3,3)."""
    a = P[skeleton.index("LeftForeArm")] - P[skeleton.index("LeftArm")]
    b = P[skeleton.index("LeftHand")] - P[skeleton.index("LeftForeArm")]
    z = np.cross(a, b)
    if np.linalg.norm(z) < 1e-9:
        z = np.array([1.0, 0.0, 0.0])
    z /= np.linalg.norm(z)
    if z[0] < 0:                      # look at the arm from outside (+X side)
        z = -z
    x = a / np.linalg.norm(a)
    x -= z * (x @ z)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _subfaces(F, keep):
    """Faces whose three vertices are kept, reindexed: (k, 3) int."""
    new = np.cumsum(keep) - 1
    return new[F[keep[F].all(axis=1)]]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    from motionlap.toolkit.paths import shared_dir

    ap.add_argument("--meshes", default=str(shared_dir() / "meshes"))
    ap.add_argument("--out", default=str(REPO_ROOT / "out" / "skin_poses"))
    ap.add_argument("--bind-cache", default=None)
    args = ap.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    meshes = Path(args.meshes)
    V, F = load_mesh(meshes / "mh_adult_male.obj")
    skeleton, _ = read_skeleton_json(meshes / "mh_adult_male_skeleton.json")
    W = load_artist_weights(meshes / "mh_cmu_mb_skin_weights.json", skeleton, len(V))
    bindings = {m: bind(V, F, skeleton, m, cache_dir=args.bind_cache) for m in METHODS}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    elbow = skeleton.index("LeftForeArm")
    for name, pose in standard_poses(skeleton).items():
        motion = posed_motion(skeleton, pose)
        P = motion.positions()
        ref = artist_lbs(V, W, motion)[0]
        rows = {"artist LBS (reference)": ref}
        for m, b in bindings.items():
            rows[m] = b.deform(P[0], skeleton)
        fig, axes = plt.subplots(len(rows), 3, figsize=(9, 3.2 * len(rows)), dpi=110)
        for r, (label, X) in enumerate(rows.items()):
            err = None if r == 0 else np.linalg.norm(X - ref, axis=1)
            sub = "" if err is None else \
                f" mean {err.mean() * 1000:.1f} mm, max {err.max() * 1000:.0f} mm"
            draw(axes[r, 0], X, F, VIEWS["front"][0], err, title=f"{label} front{sub}")
            draw(axes[r, 1], X, F, VIEWS["side"][0], err, title=f"{label} side")
            # the left elbow seen along the normal of its bending plane, plain
            # shading: the shape of the bend (candy-wrapper collapse, volume
            # loss) is what matters here
            cam = _bend_camera(P[0], skeleton)
            near = np.linalg.norm(X - P[0, elbow], axis=1) < 0.16
            c = (P[0, elbow] @ cam)[:2]
            draw(axes[r, 2], X[near], _subfaces(F, near), cam, None, box=(c - 0.16, c + 0.16),
                 title=f"{label} left elbow (bend plane)")
        fig.suptitle(f"pose {name}: colour = distance to the artist-weight LBS (0..3 cm)",
                     fontsize=10)
        fig.tight_layout()
        path = out / f"adult_{name}.png"
        fig.savefig(path)
        plt.close(fig)
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
