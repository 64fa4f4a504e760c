"""The skinning layer's commands: ``skin`` and ``retarget`` (which skins with ``--mesh``).

``motionlap skin MESH --skeleton S.json --motion CLIP.bvh -o anim.glb [--cache anim.npz]``.

CLIP must be a motion on the skeleton: the same joint names (End Sites
included) and the skeleton's rest pose as its rest (as written by ``motionlap
edit``). The mesh is bound once (cached), deformed from the clip's joint
positions (the twist comes from the clip's rotations), and exported.
Every output is written atomically, all after the computation.
"""
from __future__ import annotations

from pathlib import Path

from motionlap.toolkit.io import add_clip_options

from .bind import DEFAULT_METHOD, METHODS as SKIN_METHODS
from .files import retarget_files, skin


def run_skin(args) -> int:
    """The ``skin`` subcommand (see the module docstring); returns the exit status."""
    return skin(args.mesh, args.skeleton, args.motion, args.output, method=args.method,
                cache=args.cache, sequence=args.sequence, sequence_format=args.sequence_format,
                bind_cache=args.bind_cache, quiet=bool(getattr(args, "quiet", False)))


# ------------------------------------------------------------------ retarget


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


def cmd_retarget(args) -> int:
    from motionlap.toolkit.io import clip_options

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
    q.add_argument("--method", choices=SKIN_METHODS, default=DEFAULT_METHOD,
                   help=f"skinning of --mesh (default {DEFAULT_METHOD}: its .glb skin is exact)")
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
    q.add_argument("--method", choices=SKIN_METHODS, default=DEFAULT_METHOD,
                   help=f"skinning weights / deformation (default {DEFAULT_METHOD}: its .glb "
                        "skin is exact)")
    q.add_argument("--sequence", help="also write one mesh per frame into this folder")
    q.add_argument("--sequence-format", choices=["obj", "ply"], default="obj")
    q.add_argument("--bind-cache", help="folder for cached bindings (default ~/.cache/motionlap)")
    q.set_defaults(func=run_skin)
