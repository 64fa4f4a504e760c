"""The skinning layer's commands: ``skin`` and ``retarget`` (which skins with ``--mesh``).

``motionlap skin MESH --skeleton S.json --motion CLIP.bvh -o anim.glb [--cache anim.npz]``.

CLIP must be a motion on the skeleton: the same joint names (End Sites
included) and the skeleton's rest pose as its rest (as written by ``motionlap
edit``). The mesh is bound once (cached), deformed from the clip's joint
positions (the twist comes from the clip's rotations), and exported.
Every output is written atomically, all after the computation.
"""
from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from toolkit.bvh import bvh_text, read_bvh
from toolkit.errors import MotionlapError
from toolkit.io import (add_clip_options, check_output_folder, check_outputs, load_motion,
                        write_outputs)
from toolkit.jsonio import dumps
from toolkit.skeleton import Motion, Skeleton
from toolkit.skeleton_json import read_skeleton_json

from .bind import METHODS as SKIN_METHODS


def motion_on_skeleton(motion: Motion, skeleton: Skeleton, motion_path: str,
                       skeleton_path: str) -> Motion:
    """``motion`` re-expressed with ``skeleton``'s joint order, after checking they match.

    Raises
    ------
    MotionlapError
        Names missing or extra joints, a different hierarchy, or rest
        offsets that differ from the skeleton's (a different rest pose or units).
    """
    if motion.num_frames == 0:
        raise MotionlapError("the motion has no frames: expected at least one to skin",
                             motion_path)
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


def skin(mesh: str, skeleton: str, motion: str, output: str, method: str = "biharmonic",
         cache: str | None = None, sequence: str | None = None, sequence_format: str = "obj",
         bind_cache: str | None = None, quiet: bool = False) -> int:
    """``motionlap skin`` as a function (``retarget --mesh`` and the demo call it).

    Parameters
    ----------
    mesh, skeleton, motion : str or PathLike
        The closed mesh, its SKELETON.json, and a BVH on that skeleton.
    output : str or PathLike
        The animated ``.glb``.
    method : {"bbw", "biharmonic", "laplacian"}
    cache : str, optional
        Also write the per-frame point cache (.npz) here.
    sequence : str, optional
        Also write one mesh per frame into this folder, as ``sequence_format``.
    bind_cache : str, optional
        Folder of cached bindings (default ``~/.cache/motionlap``).
    quiet : bool
        No progress on stderr.

    Returns
    -------
    int
        The exit status (0).
    """
    from .gltf import sequence_payloads

    out = os.fspath(output)
    inputs = [mesh, skeleton, motion]
    check_outputs([(out, "-o"), (cache, "--cache")], inputs)
    _check_glb(out)
    source = read_bvh(motion)
    if sequence:
        frames = [f"frame_{f:05d}.{sequence_format}" for f in range(source.num_frames)]
        check_output_folder(sequence, "--sequence", inputs + [out, cache], names=frames)
    outputs, vertices, F = skin_payloads(mesh, skeleton, source, motion, out, method,
                                         cache=cache, bind_cache=bind_cache, quiet=quiet)
    if sequence:   # every frame with the .glb and the cache: all of them or none
        outputs += sequence_payloads(sequence, vertices, F, sequence_format)
    write_outputs(outputs)
    if not quiet:
        print(f"motionlap skin: wrote {out}" + (f", {cache}" if cache else "")
              + (f", {sequence}/" if sequence else ""), file=sys.stderr)
    return 0


def _check_glb(out: str) -> None:
    if not out.lower().endswith(".glb"):
        raise MotionlapError("expected a .glb output (glTF 2.0 binary)", out)


def skin_payloads(mesh: str, skeleton: str, source: Motion, motion_path: str, output: str,
                  method: str = "biharmonic", cache: str | None = None,
                  bind_cache: str | None = None, quiet: bool = False):
    """Bind and deform, write nothing: returns ``([(path, payload)], vertices, faces)``.

    The payloads (the .glb's bytes, the point cache) go to
    :func:`toolkit.io.write_outputs` with the command's other outputs, so a
    bad mesh or skeleton leaves every output as it was.
    """
    from .bind import bind
    from .gltf import glb_payload, point_cache_payload
    from .mesh_io import load_mesh

    sk, _ = read_skeleton_json(skeleton)
    V, F = load_mesh(mesh)
    clip = motion_on_skeleton(source, sk, motion_path, skeleton)
    binding = bind(V, F, sk, method, cache_dir=bind_cache, quiet=quiet, path=os.fspath(mesh))
    t = time.perf_counter()
    vertices = binding.deform(clip.positions(), sk, twist_source=clip)
    if not quiet:
        print(f"motionlap skin: deformed {clip.num_frames} frames in "
              f"{time.perf_counter() - t:.2f} s", file=sys.stderr)
    outputs = [(output, glb_payload(output, V, F, binding.joint_weights, clip))]
    if cache:
        outputs.append((cache, point_cache_payload(vertices, F, clip.frame_time)))
    return outputs, vertices, F


def run_skin(args) -> int:
    """The ``skin`` subcommand (see the module docstring); returns the exit status."""
    return skin(args.mesh, args.skeleton, args.motion, args.output, method=args.method,
                cache=args.cache, sequence=args.sequence, sequence_format=args.sequence_format,
                bind_cache=args.bind_cache, quiet=bool(getattr(args, "quiet", False)))


# ------------------------------------------------------------------ retarget
def load_target_skeleton(path: str) -> Skeleton:
    """A target rest pose: SKELETON.json, or a BVH's hierarchy (zero rotations)."""
    if path.lower().endswith(".json"):
        return read_skeleton_json(path)[0]
    return load_motion(path).skeleton


def read_joint_map(path: str) -> dict:
    """``--map MAP.json``: ``{"target joint": "source joint", ...}``, checked."""
    try:
        mapping = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise MotionlapError(f"cannot read the joint map: {e}", path) from None
    if not isinstance(mapping, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                                for k, v in mapping.items()):
        raise MotionlapError('expected {"target joint": "source joint", ...}', path)
    return mapping


def is_rig(path: str) -> bool:
    """A rigged character file (glTF/GLB/VRM) rather than a skeleton (JSON, BVH)."""
    from .rig import RIG_EXTENSIONS

    return os.path.splitext(path)[1].lower() in RIG_EXTENSIONS


def _retarget_outputs(clips: list[str], targets: list[str], outputs: list[str],
                      meshes: list[str], report: str | None, inputs: list[str]):
    """The ``-o`` files: BVHs (one per clip, or one per skeleton target) and GLBs, checked.

    Returns ``(bvh per clip or None, glb per rig target, glb per --mesh)``.
    """
    check_outputs([(o, "-o") for o in outputs] + [(report, "--report")], inputs)
    bvh_out = [o for o in outputs if o.lower().endswith(".bvh")]
    glb_out = [o for o in outputs if o.lower().endswith(".glb")]
    other = [o for o in outputs if o not in bvh_out + glb_out]
    if other:
        raise MotionlapError("-o: expected .bvh (one per clip) or .glb (one per character "
                             "or --mesh) files", other[0])
    rigs = [is_rig(t) for t in targets]
    skeleton_clips = [i for i, r in enumerate(rigs) if not r]
    if len(bvh_out) == len(clips):
        per_clip = list(bvh_out)
    elif len(bvh_out) == len(skeleton_clips):
        per_clip = [None] * len(clips)
        for i, o in zip(skeleton_clips, bvh_out):
            per_clip[i] = o
    else:
        raise MotionlapError(f"give one -o OUT.bvh per clip ({len(clips)})"
                             + (f" or per skeleton target ({len(skeleton_clips)})"
                                if any(rigs) else ""))
    if len(glb_out) != sum(rigs) + len(meshes):
        raise MotionlapError(f"give one -o OUT.glb per character target ({sum(rigs)}) and per "
                             f"--mesh ({len(meshes)})")
    return per_clip, glb_out[:sum(rigs)], glb_out[sum(rigs):]


def _print_retarget_summary(clips: list[str], r: dict) -> None:
    print(f"retargeted {len(clips)} clip(s): {r['frames']} frames, {r['vertices']} vertices, "
          f"RDE {r['rde']:.2e} after {r['iterations']} iterations, "
          f"solve {1e3 * r['timings']['solve_s']:.0f} ms")
    for clip, c in zip(clips, r["characters"]):
        if "character" in c:      # every pairing made, and what follows its parent
            ch = c["character"]
            pairs = ", ".join(f"{rig} <- {src}" for rig, src in ch["paired"].items())
            print(f"  {Path(ch['file']).name} (faces {ch['facing_axis']}, {ch['rest_pose']}-pose):"
                  f" {len(ch['paired'])} joints paired: {pairs}; the other "
                  f"{ch['joints'] - len(ch['paired'])} follow their parent")
        for joint, m in c["contacts"].items():
            print(f"  {Path(clip).name} {joint} ({m['contact_frames']} contact frames): "
                  f"travel {m['retargeted']['travel']:.3f} (source scaled "
                  f"{m['source_scaled']['travel']:.3f}, naive copy {m['naive']['travel']:.3f}); "
                  f"rise {m['retargeted']['rise']:.3f} (source scaled "
                  f"{m['source_scaled']['rise']:.3f}, naive {m['naive']['rise']:.3f})")
    if "interactions" in r:
        i = r["interactions"]
        print(f"  interactions: {i['pairs']} close pairs in {i['frames']} frames, distance error "
              f"max {i['error_max']:.3f} (naive copy {i['naive_error_max']:.3f})")


def _check_heights(source: Motion, clip: str, scale: float, to_height: float, to: str) -> Motion:
    """The clip, after checking that its height (x ``scale``) is the target's, roughly."""
    if not to_height > 0:
        raise MotionlapError("the target has no height (its rest pose is flat along the "
                             "up axis): expected a standing skeleton", to)
    ratio = source.skeleton.height() * scale / to_height
    if not 1 / 2.5 < ratio < 2.5:
        raise MotionlapError(
            f"the source is {ratio:.3g} times the target's height after --scale "
            f"{scale:g}: its units differ; pass --scale (CMU units to metres: 0.056444)",
            clip)
    return source


def retarget_files(clips: list[str], targets: list[str], outputs: list[str],
                   meshes: list[str] = (), method: str = "bbw", mapping: str | None = None,
                   scale: float = 1.0, up: str = "+Y", report: str | None = None,
                   quiet: bool = False, decompress: bool = False,
                   clip_options: dict | None = None) -> dict:
    """``motionlap retarget`` as a function: read, retarget, write, skin; returns the report.

    Parameters
    ----------
    clips, targets : list of str
        One target per clip (SKELETON.json, a BVH, or a rigged glTF/GLB/VRM
        character); several clips are one take.
    outputs : list of str
        ``.bvh`` files (one per clip, or one per skeleton target) and ``.glb``
        files: one per character target (its file with the new animation), then
        one per mesh.
    meshes : list of str
        Meshes of the first skeleton targets, skinned with ``method`` (paired in order).
    mapping : str, optional
        A joint map JSON ``{target: source}``.
    scale : float
        Source units to target units.
    up : str
    report : str, optional
        Also write the measurements (JSON) here.
    quiet : bool
        No skinning progress on stderr.
    decompress : bool
        Write a character's meshopt-compressed buffers decoded.
    clip_options : dict, optional
        ``asf=``, ``animation=`` for reading the clips (:data:`toolkit.io.CLIP_OPTIONS`).
    """
    from toolkit.retarget import Character, retarget

    meshes = list(meshes or [])
    options = dict(clip_options or {})
    if len(targets) != len(clips):
        raise MotionlapError(f"give one --to per clip: {len(clips)} clips, {len(targets)} --to")
    bvh_out, rig_glbs, mesh_glbs = _retarget_outputs(
        clips, targets, outputs, meshes, report,
        list(clips) + list(targets) + meshes + [mapping])
    joint_map = read_joint_map(mapping) if mapping else None
    chars, rigs = [], []
    for clip, to in zip(clips, targets):
        try:
            if is_rig(to):
                from .rig import load_rig
                from .rig_retarget import solve_skeleton

                rig = load_rig(to)
                source = load_motion(clip, **options)
                solve = solve_skeleton(rig, source.skeleton, joint_map, up)
                _check_heights(source, clip, scale, solve.skeleton.height(up), to)
                target, pairs = solve.skeleton, solve.mapping
                rigs.append((rig, solve))
            else:
                target = load_target_skeleton(to)
                source = _check_heights(load_motion(clip, **options), clip, scale,
                                        target.height(), to)
                pairs = joint_map
                rigs.append(None)
            if chars and source.num_frames != chars[0].source.num_frames:
                raise MotionlapError(f"{source.num_frames} frames where {clips[0]} has "
                                     f"{chars[0].source.num_frames}: the clips of one take must "
                                     "have the same frames", clip)
            chars.append(Character(source, target, scale, pairs))
        except MotionlapError as e:   # name the file to fix: the map, else the target
            if e.path is not None:
                raise
            culprit = mapping if mapping and e.message.startswith("joint map") else to
            raise MotionlapError(e.message, culprit) from None
    result = retarget(chars, up_axis=up)
    written = []
    glbs = iter(rig_glbs)
    for i, (clip, rigged) in enumerate(zip(clips, rigs)):
        motion = result.motions[i]
        if rigged is not None:
            written += _rig_outputs(clip, rigged, motion, next(glbs), up, decompress,
                                    result.report["characters"][i])
            motion = _on_rig_names(motion, rigged)
        if bvh_out[i]:
            written.append((bvh_out[i], bvh_text(motion)))
    skeleton_targets = [(to, bvh_out[i], result.motions[i]) for i, to in enumerate(targets)
                        if rigs[i] is None]
    for mesh, glb, (to, bvh, motion) in zip(meshes, mesh_glbs, skeleton_targets):
        # the retargeted BVH is on the target skeleton: skin it like `motionlap skin` (the
        # clip as written, read back from its text), before anything is written
        text = bvh_text(motion)
        payloads, _, _ = skin_payloads(mesh, to, read_bvh(bvh, text=text), bvh, glb,
                                       method=method, quiet=quiet)
        written += payloads
    if report:
        written.append((report, dumps(result.report)))
    write_outputs(written)
    return result.report


def _rig_outputs(clip: str, rigged, motion: Motion, glb: str, up: str, decompress: bool,
                 char_report: dict) -> list:
    """The character's .glb with the clip's animation; its pairings into the report."""
    from toolkit.io import split_fragment

    from .rig_retarget import rig_world_transforms
    from .rig_write import rig_glb_bytes

    from .rig_info import character_summary

    rig, solve = rigged
    world = rig_world_transforms(rig, solve, motion, up)
    path, fragment = split_fragment(clip)
    name = fragment or Path(path).stem
    char_report["character"] = character_summary(rig)
    char_report["character"]["paired"] = {r: s for r, s, _ in solve.pairs}
    # the contacts are measured on the human bones: which rig joint each one is
    char_report["character"]["contact_joints"] = {
        solve.skeleton.names[k]: rig.names[j] for k, j in enumerate(solve.rig_joints)
        if solve.skeleton.names[k] in char_report.get("contacts", {})}
    return [(glb, rig_glb_bytes(rig, world, motion.frame_time, name, decompress))]


def _on_rig_names(motion: Motion, rigged) -> Motion:
    """A motion on the solve skeleton with the rig's joint names (spaces: underscores)."""
    rig, solve = rigged
    sk = motion.skeleton
    names = [rig.names[j].replace(" ", "_") for j in solve.rig_joints]
    seen = set()
    for k, n in enumerate(names):
        names[k] = n if n not in seen else f"{n}_{k}"
        seen.add(names[k])
    renamed = Skeleton(names, sk.parents, sk.offsets, list(sk.channels), sk.end_site)
    return Motion(renamed, motion.rotations, motion.translations, motion.frame_time)


def cmd_retarget(args) -> int:
    from toolkit.io import clip_options

    report = retarget_files(args.clips, args.to, args.output, args.mesh or [], args.method,
                            args.map, args.scale, args.up, args.report,
                            decompress=args.decompress, clip_options=clip_options(args))
    _print_retarget_summary(args.clips, report)
    return 0


# ------------------------------------------------------------------ parser
def register(sub) -> None:
    """Add ``skin`` and ``retarget`` to the root parser (entry point ``motionlap.commands``)."""
    q = sub.add_parser("retarget", help="retarget clips to other skeletons, contacts and "
                                        "interactions kept (one 3D+t graph for all)")
    q.add_argument("clips", nargs="+",
                   help="clip(s) (BVH, AMC, CLIP.glb#NAME): two for a two-person take")
    q.add_argument("--to", action="append", required=True,
                   help="target SKELETON.json, BVH or rigged character (.glb/.gltf/.vrm), "
                        "one per clip")
    q.add_argument("-o", "--output", action="append", required=True,
                   help="OUT.glb per character target and per --mesh; OUT.bvh per clip "
                        "(optional for character targets)")
    q.add_argument("--decompress", action="store_true",
                   help="write a character's meshopt-compressed buffers decoded (for tools "
                        "without EXT_meshopt_compression, e.g. Blender)")
    q.add_argument("--mesh", action="append", help="target mesh (with -o OUT.glb)")
    q.add_argument("--method", choices=SKIN_METHODS, default="bbw",
                   help="skinning of --mesh (default bbw: its .glb skin is exact)")
    q.add_argument("--map", help="joint map JSON {target: source} (default: CMU names)")
    q.add_argument("--scale", type=float, default=1.0,
                   help="source units to target units (CMU units to metres: 0.056444)")
    q.add_argument("--up", default="+Y")
    q.add_argument("--report", help="write the measurements (JSON) here")
    add_clip_options(q)
    q.set_defaults(func=cmd_retarget)

    q = sub.add_parser("skin", help="bind a mesh to a skeleton and export it animated (.glb)")
    q.add_argument("mesh", help="closed triangle mesh (OBJ, PLY, glTF/GLB)")
    q.add_argument("--skeleton", required=True, help="SKELETON.json of the mesh's rest pose")
    q.add_argument("--motion", required=True,
                   help="BVH on that skeleton (same joint names; rest pose = the skeleton's)")
    q.add_argument("-o", "--output", required=True, help="animated glTF binary (.glb)")
    q.add_argument("--cache", help="per-frame point cache (.npz: vertices (F,V,3), faces)")
    q.add_argument("--method", choices=SKIN_METHODS, default="biharmonic",
                   help="skinning weights / deformation (default biharmonic)")
    q.add_argument("--sequence", help="also write one mesh per frame into this folder")
    q.add_argument("--sequence-format", choices=["obj", "ply"], default="obj")
    q.add_argument("--bind-cache", help="folder for cached bindings (default ~/.cache/motionlap)")
    q.set_defaults(func=run_skin)
