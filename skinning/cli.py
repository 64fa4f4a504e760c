"""``motionlap skin MESH --skeleton S.json --motion CLIP.bvh -o anim.glb [--cache anim.npz]``.

CLIP must be a motion on the skeleton: the same joint names (End Sites
included) and the skeleton's rest pose as its rest (as written by ``motionlap
edit``). The mesh is bound once (cached), deformed from the clip's joint
positions (the twist comes from the clip's rotations), and exported.
Every output is written atomically, all after the computation.
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np

from toolkit.bvh import read_bvh
from toolkit.errors import MotionlapError
from toolkit.skeleton import Motion, Skeleton
from toolkit.skeleton_json import read_skeleton_json


def motion_on_skeleton(motion: Motion, skeleton: Skeleton, motion_path: str,
                       skeleton_path: str) -> Motion:
    """``motion`` re-expressed with ``skeleton``'s joint order, after checking they match.

    Raises
    ------
    MotionlapError
        Names missing or extra joints, a different hierarchy, or rest
        offsets that differ from the skeleton's (a different rest pose or units).
    """
    msk = motion.skeleton
    missing = [n for n in skeleton.names if n not in msk.names]
    extra = [n for n in msk.names if n not in skeleton.names]
    if missing or extra:
        raise MotionlapError(
            f"the motion's joints do not match the skeleton {skeleton_path}: "
            + (f"missing {missing[:8]}{'...' if len(missing) > 8 else ''}; " if missing else "")
            + (f"unexpected {extra[:8]}{'...' if len(extra) > 8 else ''}; " if extra else "")
            + "expected a motion on that skeleton (same joint names, as written by "
              "`motionlap edit`)", motion_path)
    order = np.array([msk.names.index(n) for n in skeleton.names])
    for j, name in enumerate(skeleton.names):
        p = skeleton.parents[j]
        mp = msk.parents[order[j]]
        if (p < 0) != (mp < 0) or (p >= 0 and msk.names[mp] != skeleton.names[p]):
            raise MotionlapError(f"joint {name!r} has parent "
                                 f"{msk.names[mp] if mp >= 0 else None!r} in the motion but "
                                 f"{skeleton.names[p] if p >= 0 else None!r} in {skeleton_path}",
                                 motion_path)
    scale = max(skeleton.height(), 1e-12)
    diff = np.linalg.norm(msk.offsets[order][1:] - skeleton.offsets[1:], axis=1)
    if diff.max(initial=0.0) > 1e-3 * scale:
        j = int(np.argmax(diff)) + 1
        raise MotionlapError(
            f"rest offset of {skeleton.names[j]!r} is {msk.offsets[order[j]].round(5).tolist()} "
            f"in the motion but {skeleton.offsets[j].round(5).tolist()} in {skeleton_path}: "
            "expected the skeleton's rest pose and units", motion_path)
    # the skeleton's own offsets (exact rest); the clip's rotations and root path
    translations = motion.translations[:, order].copy()
    translations[:, 1:] = skeleton.offsets[1:]
    return Motion(skeleton, motion.rotations[:, order], translations, motion.frame_time)


def run_skin(args) -> int:
    """The ``skin`` subcommand (see the module docstring); returns the exit status."""
    from .bind import bind
    from .gltf import write_glb, write_point_cache, write_sequence
    from .mesh_io import load_mesh

    quiet = bool(getattr(args, "quiet", False))
    out = os.fspath(args.output)
    if not out.lower().endswith(".glb"):
        raise MotionlapError("expected a .glb output (glTF 2.0 binary)", out)
    skeleton, meta = read_skeleton_json(args.skeleton)
    V, F = load_mesh(args.mesh)
    motion = motion_on_skeleton(read_bvh(args.motion), skeleton, args.motion, args.skeleton)
    binding = bind(V, F, skeleton, args.method, cache_dir=args.bind_cache, quiet=quiet,
                   path=os.fspath(args.mesh))
    t = time.perf_counter()
    positions = motion.positions()
    vertices = binding.deform(positions, skeleton, twist_source=motion)
    if not quiet:
        print(f"motionlap skin: deformed {motion.num_frames} frames in "
              f"{time.perf_counter() - t:.2f} s", file=sys.stderr)
    write_glb(out, V, F, binding.joint_weights, motion)
    if args.cache:
        write_point_cache(args.cache, vertices, F, motion.frame_time)
    if args.sequence:
        write_sequence(args.sequence, vertices, F, args.sequence_format)
    if not quiet:
        print(f"motionlap skin: wrote {out}" + (f", {args.cache}" if args.cache else "")
              + (f", {args.sequence}/" if args.sequence else ""), file=sys.stderr)
    return 0
