"""The ``motionlap`` command line: the one composition root of the package.

Errors in the user's input print one line, ``motionlap: FILE:LINE: what was
expected``, and exit with status 2; no output file is created or changed.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from .errors import MotionlapError

REPO_ROOT = Path(__file__).resolve().parent.parent
BUNDLED_CLIP = REPO_ROOT / "data" / "walk.bvh"


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def dumps(obj) -> str:
    return json.dumps(obj, indent=2, default=_json_default) + "\n"


def _check_output(path: str | None, flag: str) -> None:
    if path is None:
        return
    d = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(d):
        raise MotionlapError(f"{flag}: the folder {d} does not exist", path)
    if os.path.isdir(path):
        raise MotionlapError(f"{flag}: is a folder, expected a file name", path)


# ---------------------------------------------------------------------- info
def cmd_info(args) -> int:
    from .metrics import foot_joints

    m = load_clip(args.clip, args.scale)
    sk = m.skeleton
    orders = sorted({sk.rotation_order(j) for j in range(sk.num_joints) if sk.rotation_order(j)})
    from .graph import skeleton_graph
    g = skeleton_graph(sk, m.positions())
    merged = [sk.names[j] for j in range(1, sk.num_joints) if g.joint_vertex[j] ==
              g.joint_vertex[sk.parents[j]]]
    info = {
        "file": os.fspath(args.clip),
        "frames": m.num_frames,
        "frame_time": m.frame_time,
        "fps": 1.0 / m.frame_time,
        "duration_s": m.num_frames * m.frame_time,
        "joints": sk.num_joints,
        "end_sites": int(sk.end_site.sum()),
        "channels": sk.num_channels(),
        "rotation_orders": orders,
        "height": sk.height(args.up),
        "up_axis": args.up,
        "graph_joints": g.num_vertices,
        "graph_vertices": g.num_vertices * m.num_frames,
        "merged_zero_offset_joints": merged,
        "feet": {k: [sk.names[j] for j in v] for k, v in foot_joints(sk).items()},
        "joint_names": sk.names,
    }
    if args.json:
        sys.stdout.write(dumps(info))
        return 0
    print(f"{info['file']}: {m.num_frames} frames at {info['fps']:.4g} fps "
          f"({info['duration_s']:.2f} s), {sk.num_joints} joints "
          f"({info['end_sites']} End Sites), {info['channels']} channels")
    print(f"  rotation orders: {', '.join(orders)}; height {info['height']:.4g} "
          f"(file units, up {args.up})")
    print(f"  3D+t graph: {g.num_vertices} vertices per frame, "
          f"{info['graph_vertices']} in all; merged (zero offset): {', '.join(merged) or '-'}")
    for j in range(sk.num_joints):
        depth, p = 0, sk.parents[j]
        while p >= 0:
            depth, p = depth + 1, sk.parents[p]
        ch = " ".join(c[:4] for c in sk.channels[j])
        print(f"  {'  ' * depth}{sk.names[j]}  [{ch}]" if ch else f"  {'  ' * depth}{sk.names[j]}")
    return 0


# ---------------------------------------------------------------------- edit
def load_clip(clip: str, scale: float = 1.0):
    """Read a clip, lengths multiplied by ``scale`` (explicit unit change)."""
    from .io import load_motion

    if not (np.isfinite(scale) and scale > 0):
        raise MotionlapError(f"--scale must be a positive number, got {scale}")
    motion = load_motion(clip)
    return motion if scale == 1.0 else motion.scaled(scale)


def run_edit(clip: str, edits: str | dict, up: str = "+Y", scale: float = 1.0):
    """Load, edit, fit rotations: returns (motion, spec, outcome, written, report)."""
    from .edits import apply_edits, parse_edits
    from .fitting import motion_from_positions
    from .report import edit_report

    motion = load_clip(clip, scale)
    spec = parse_edits(edits, motion.skeleton, motion.num_frames)
    outcome = apply_edits(motion, spec)
    changed = np.flatnonzero(np.any(outcome.positions != outcome.original, axis=(1, 2)))
    written = motion_from_positions(motion, outcome.positions, changed)
    report = edit_report(motion, outcome, written, up)
    report["clip"] = os.fspath(clip)
    return motion, spec, outcome, written, report


def write_outputs(outputs: list[tuple[str, object]]) -> None:
    """Write every output to a temporary file, then rename them all (atomic as a set)."""
    from .atomic import atomic_path
    from .bvh import bvh_text

    import contextlib
    with contextlib.ExitStack() as stack:
        for path, payload in outputs:
            tmp = stack.enter_context(atomic_path(path))
            if isinstance(payload, str):
                with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                    fh.write(payload)
            elif isinstance(payload, dict):
                with open(tmp, "wb") as fh:
                    np.savez_compressed(fh, **payload)
            else:
                with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                    fh.write(bvh_text(payload))


def cmd_edit(args) -> int:
    for path, flag in ((args.output, "-o"), (args.report, "--report"),
                       (args.positions, "--positions")):
        _check_output(path, flag)
    if not os.path.exists(args.edits):
        raise MotionlapError("no such file", args.edits)
    motion, spec, outcome, written, report = run_edit(args.clip, args.edits, args.up,
                                                      args.scale)
    outputs = [(args.output, written)]
    if args.report:
        outputs.append((args.report, dumps(report)))
    if args.positions:
        outputs.append((args.positions, {
            "positions": outcome.positions, "original": outcome.original,
            "joint_names": np.array(motion.skeleton.names), "frame_time": motion.frame_time,
            "chunk": np.array(outcome.chunk)}))
    write_outputs(outputs)
    if not args.quiet:
        t = report["timings"]
        print(f"{args.output}: frames {report['chunk'][0]}..{report['chunk'][1]}, "
              f"{report['vertices']} vertices, {report['iterations']} iterations, "
              f"RDE {report['rde']:.2e}, target error {report['target_error_max']:.3g} "
              f"({100 * report['target_error_relative_max']:.2f}% of the displacement); "
              f"build {1e3 * t['build_s']:.1f} ms, factor {1e3 * t['factor_s']:.1f} ms, "
              f"solve {1e3 * t['solve_s']:.1f} ms")
    return 0


# ---------------------------------------------------------------------- demo
def demo_edits(motion) -> dict:
    """The demo's edit: lift the swinging right foot near mid-clip by 10% of the height.

    The first and last frames are fixed, and so is the left foot over its
    ground contact around that frame (found on the clip), so the leg lifts
    higher instead of the whole body rising.
    """
    from .metrics import detect_contacts, foot_joints

    F = motion.num_frames
    sk = motion.skeleton
    h = sk.height()
    mid = F // 2
    constraints = [{"frames": [0, 0], "fixed": True}, {"frames": [F - 1, F - 1], "fixed": True}]
    feet = foot_joints(sk)
    if {"left", "right"} <= set(feet):
        P = motion.positions()
        contact = detect_contacts(P, feet["left"], motion.frame_time, height=h)
        swing = ~detect_contacts(P, feet["right"], motion.frame_time, height=h)
        single = np.flatnonzero(contact & swing)
        if len(single):  # mid-swing of the right foot, the left one planted
            mid = int(single[np.argmin(abs(single - F // 2))])
        frames = np.flatnonzero(contact)
        if len(frames):
            runs = np.split(frames, np.flatnonzero(np.diff(frames) > 1) + 1)
            run = min(runs, key=lambda r: min(abs(r - mid)))
            for j in feet["left"]:
                if not sk.end_site[j]:
                    constraints.append({"joint": sk.names[j],
                                        "frames": [int(run[0]), int(run[-1])], "fixed": True})
    # held firmer than the pins: the lift bends the leg against the stance side
    constraints.append({"joint": "RightFoot", "frame": mid, "offset": [0.0, 0.1 * h, 0.0],
                        "weight": 100.0})
    return {"frames": [0, F - 1], "rotation": "slerp", "iterations": 20,
            "constraints": constraints}


def _demo_extras(clip: str, out: Path, stem: str, edits_path: Path, bvh_path: Path) -> list[str]:
    """With the upper layers installed: the skinned character (.glb) and a render."""
    made = []
    character = REPO_ROOT / "data" / f"{stem}_character.obj"
    skeleton = REPO_ROOT / "data" / f"{stem}_character_skeleton.json"
    if character.exists() and skeleton.exists():
        try:
            import skinning.cli as _skin_layer  # the extra may be absent
            del _skin_layer
        except ImportError:
            print("  (skinning extra not installed: no .glb)")
        else:
            glb = out / f"{stem}.edited.glb"
            cmd_skin(argparse.Namespace(mesh=os.fspath(character), skeleton=os.fspath(skeleton),
                                        motion=os.fspath(bvh_path), output=os.fspath(glb),
                                        cache=None, method="bbw", sequence=None,
                                        sequence_format="obj", bind_cache=None, quiet=True))
            made.append(os.fspath(glb))
    try:
        import viewer.render as vr
    except ImportError:
        print("  (viewer extra not installed: no render)")
        return made
    from .edits import load_json_with_lines
    png = out / f"{stem}.edited.png"
    try:
        vr.render_clip(load_clip(clip), load_json_with_lines(edits_path.read_text()),
                       os.fspath(png))
        made.append(os.fspath(png))
    except MotionlapError as e:  # no Vulkan driver: the rest of the demo still stands
        print(f"  (no render: {e.format()})")
    return made


def cmd_demo(args) -> int:
    clip = args.clip or os.fspath(BUNDLED_CLIP)
    if not os.path.exists(clip):
        raise MotionlapError("the bundled clip is missing: run `python scripts/make_walk.py`",
                             clip)
    from .io import load_motion
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    motion = load_motion(clip)
    edits = demo_edits(motion)
    stem = Path(clip).stem
    _, _, outcome, written, report = run_edit(clip, edits)
    write_outputs([
        (os.fspath(out / f"{stem}.edits.json"), dumps(edits)),
        (os.fspath(out / f"{stem}.edited.bvh"), written),
        (os.fspath(out / f"{stem}.report.json"), dumps(report)),
    ])
    lift = edits["constraints"][-1]
    print(f"demo: {clip} -> {out}/{stem}.edited.bvh")
    print(f"  right foot at frame {lift['frame']} lifted by {lift['offset'][1]:.3g} (10% of the "
          f"height); first and last frames and the left foot's contact fixed")
    print(f"  RDE {report['rde']:.2e} after {report['iterations']} iterations "
          f"(history {', '.join(f'{x:.1e}' for x in report['rde_history'][:5])}...)")
    print(f"  target error {100 * report['target_error_relative_max']:.3f}% of the displacement"
          f" (solver), {100 * report['bvh']['target_error_relative_max']:.3f}% (written BVH)")
    t = report["timings"]
    print(f"  {report['vertices']} vertices: build {1e3 * t['build_s']:.1f} ms, "
          f"factor {1e3 * t['factor_s']:.1f} ms, update {1e3 * t['solve_s']:.1f} ms")
    print(f"  replay: motionlap edit {clip} --edits {out}/{stem}.edits.json -o edited.bvh "
          f"--report report.json")
    for path in _demo_extras(clip, out, stem, out / f"{stem}.edits.json",
                             out / f"{stem}.edited.bvh"):
        print(f"  wrote {path}")
    return 0


# --------------------------------------------------------------------- bench
def cmd_bench(args) -> int:
    from .bench import run_bench

    _check_output(args.json, "--json")
    results = run_bench(quick=args.quick, clip=args.clip, progress=not args.quiet,
                        viewer=args.viewer)
    if args.skin:
        try:
            from skinning.bench import run_skin_bench
        except ImportError as e:
            raise MotionlapError(f"--skin needs the skinning extra ({e})") from None
        results["skinning"] = run_skin_bench(args.quick)
    if args.json:
        write_outputs([(args.json, dumps(results))])
    else:
        sys.stdout.write(dumps(results))
    return 0


# ------------------------------------------------------------------ retarget
def load_target_skeleton(path: str):
    """A target rest pose: SKELETON.json, or a BVH's hierarchy (zero rotations)."""
    from .skeleton_json import read_skeleton_json

    if path.lower().endswith(".json"):
        return read_skeleton_json(path)[0]
    from .io import load_motion
    return load_motion(path).skeleton


def cmd_retarget(args) -> int:
    from .retarget import Character, retarget

    clips = args.clips
    if len(args.to) != len(clips):
        raise MotionlapError(f"give one --to per clip: {len(clips)} clips, {len(args.to)} --to")
    bvh_out = [o for o in args.output if o.lower().endswith(".bvh")]
    glb_out = [o for o in args.output if o.lower().endswith(".glb")]
    other = [o for o in args.output if o not in bvh_out + glb_out]
    if other:
        raise MotionlapError("-o: expected .bvh (one per clip) or .glb (one per --mesh) files",
                             other[0])
    if len(bvh_out) != len(clips):
        raise MotionlapError(f"give one -o OUT.bvh per clip ({len(clips)})")
    if len(glb_out) != len(args.mesh or []):
        raise MotionlapError("give one -o OUT.glb per --mesh")
    for o in args.output + ([args.report] if args.report else []):
        _check_output(o, "-o")
    mapping = None
    if args.map:
        try:
            mapping = json.loads(Path(args.map).read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise MotionlapError(f"cannot read the joint map: {e}", args.map) from None
        if not isinstance(mapping, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                                    for k, v in mapping.items()):
            raise MotionlapError('expected {"target joint": "source joint", ...}', args.map)
    chars = []
    for clip, to in zip(clips, args.to):
        source = load_clip(clip)
        target = load_target_skeleton(to)
        ratio = source.skeleton.height() * args.scale / target.height()
        if not 1 / 2.5 < ratio < 2.5:
            raise MotionlapError(
                f"the source is {ratio:.3g} times the target's height after --scale "
                f"{args.scale:g}: its units differ; pass --scale (CMU units to metres: 0.056444)",
                clip)
        chars.append(Character(source, target, args.scale, mapping))
    result = retarget(chars, up_axis=args.up)
    outputs = [(o, m) for o, m in zip(bvh_out, result.motions)]
    if args.report:
        outputs.append((args.report, dumps(result.report)))
    write_outputs(outputs)
    for mesh, glb, to, bvh in zip(args.mesh or [], glb_out, args.to, bvh_out):
        # the retargeted BVH is on the target skeleton: skin it like `motionlap skin`
        cmd_skin(argparse.Namespace(mesh=mesh, skeleton=to, motion=bvh, output=glb, cache=None,
                                    method=args.method, sequence=None, sequence_format="obj",
                                    bind_cache=None, quiet=False))
    r = result.report
    print(f"retargeted {len(clips)} clip(s): {r['frames']} frames, {r['vertices']} vertices, "
          f"RDE {r['rde']:.2e} after {r['iterations']} iterations, "
          f"solve {1e3 * r['timings']['solve_s']:.0f} ms")
    for clip, c in zip(clips, r["characters"]):
        for side, m in c["contacts"].items():
            print(f"  {Path(clip).name} {side} foot ({m['contact_frames']} contact frames): "
                  f"travel {m['retargeted']['travel']:.3f} (source scaled "
                  f"{m['source_scaled']['travel']:.3f}, naive copy {m['naive']['travel']:.3f}); "
                  f"height {m['retargeted']['height_mean']:.3f} (source "
                  f"{m['source_scaled']['height_mean']:.3f}, naive {m['naive']['height_mean']:.3f})")
    if "interactions" in r:
        i = r["interactions"]
        print(f"  interactions: {i['pairs']} close pairs in {i['frames']} frames, distance error "
              f"max {i['error_max']:.3f} (naive copy {i['naive_error_max']:.3f})")
    return 0


# ---------------------------------------------------------------- evaluation
def cmd_compare(args) -> int:
    from .evaluation import cli_compare

    return int(cli_compare(args) or 0)


def cmd_evaluate(args) -> int:
    from .evaluation import cli_evaluate

    return int(cli_evaluate(args) or 0)


# ------------------------------------------------------------- view, render
def _viewer(name):
    try:
        import viewer.cli as vcli
    except ImportError as e:
        raise MotionlapError(f"`motionlap {name}` needs the viewer extra ({e}): "
                             "pip install 'motionlap[viewer]'") from None
    return vcli


def cmd_view(args) -> int:
    return int(_viewer("view").run_view(args) or 0)


def cmd_render(args) -> int:
    return int(_viewer("render").run_render(args) or 0)


# ---------------------------------------------------------------------- skin
def cmd_skin(args) -> int:
    try:
        from skinning.cli import run_skin
    except ImportError as e:  # the layer or its extras are missing
        raise MotionlapError(f"`motionlap skin` needs the skinning extra ({e}): "
                             "pip install 'motionlap[skinning]'") from None
    return int(run_skin(args) or 0)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="motionlap",
        description="Edit motion-capture clips with the 3D+t motion Laplacian "
                    "(Le Naour, Courty, Gibet 2013).")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    q = sub.add_parser("info", help="describe a clip: frames, joints, channels, graph size")
    q.add_argument("clip")
    q.add_argument("--up", default="+Y", help="up axis of the clip (default +Y)")
    q.add_argument("--scale", type=float, default=1.0,
                   help="multiply lengths by this (CMU units to metres: 0.056444)")
    q.add_argument("--json", action="store_true", help="print JSON")
    q.set_defaults(func=cmd_info)

    q = sub.add_parser("edit", help="apply an EDITS.json to a clip and write the edited BVH")
    q.add_argument("clip")
    q.add_argument("--edits", required=True, help="EDITS.json (see DESIGN.md)")
    q.add_argument("-o", "--output", required=True, help="edited BVH")
    q.add_argument("--report", help="write REPORT.json here")
    q.add_argument("--positions", help="write the edited joint positions (.npz) here")
    q.add_argument("--up", default="+Y", help="up axis, for the foot metrics (default +Y)")
    q.add_argument("--scale", type=float, default=1.0,
                   help="multiply lengths by this on reading; EDITS offsets and the output "
                        "are then in the new units (CMU units to metres: 0.056444)")
    q.add_argument("-q", "--quiet", action="store_true")
    q.set_defaults(func=cmd_edit)

    q = sub.add_parser("bench", help="time build, factor, solve and update; JSON output")
    q.add_argument("--json", help="write the results here (default: print)")
    q.add_argument("--clip", help="BVH clip to benchmark on (default: a CMU walk when "
                                  "../shared is present, else the bundled walk)")
    q.add_argument("--quick", action="store_true", help="fewer repetitions")
    q.add_argument("--skin", action="store_true",
                   help="also time binding and deformation on the MakeHuman adult (skinning extra)")
    q.add_argument("--viewer", action="store_true",
                   help="also time the viewer window (playback, drag; uses Xvfb if no display)")
    q.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    q.set_defaults(func=cmd_bench)

    q = sub.add_parser("view", help="the interactive editor: pick and drag vertices of the "
                                    "3D+t graph (Open3D window)")
    q.add_argument("clip")
    q.add_argument("--edits", help="start from this EDITS.json")
    q.add_argument("--frames", help="edited chunk FIRST:LAST (default: --edits' or the clip)")
    q.add_argument("--focus", help="JOINT@FRAME: open there, camera centred on that vertex")
    q.add_argument("--out", help="save folder (default: beside the clip)")
    q.add_argument("--mesh", help="a character mesh to deform with the edit (skinning extra)")
    q.add_argument("--skeleton", help="SKELETON.json of --mesh")
    q.add_argument("--restore", choices=["ask", "yes", "no"], default="ask",
                   help="an autosaved session newer than the last save: ask, restore, ignore")
    q.add_argument("--ghosts", type=int, default=10, help="a ghost skeleton every N frames")
    q.add_argument("--width", type=int, default=1280,
                   help="window width in pixels (software rendering: 640x400 plays at 30+ "
                        "frames/s, 1280x800 at about 15)")
    q.add_argument("--height", type=int, default=800, help="window height in pixels")
    q.add_argument("--bench-json", help=argparse.SUPPRESS)
    q.set_defaults(func=cmd_view)

    q = sub.add_parser("render", help="offscreen pictures: before/after PNG or an MP4")
    q.add_argument("clip")
    q.add_argument("--edits", help="EDITS.json to apply (else the clip alone)")
    q.add_argument("-o", "--output", required=True, help="OUT.png or OUT.mp4")
    q.add_argument("--frame", type=int, help="PNG: the highlighted frame (default: mid-chunk)")
    q.add_argument("--ghosts", type=int, default=15, help="a ghost skeleton every N frames")
    q.add_argument("--width", type=int, default=1280)
    q.add_argument("--height", type=int, default=720)
    q.set_defaults(func=cmd_render)

    q = sub.add_parser("retarget", help="retarget clips to other skeletons, contacts and "
                                        "interactions kept (one 3D+t graph for all)")
    q.add_argument("clips", nargs="+", help="BVH clip(s): two for a two-person take")
    q.add_argument("--to", action="append", required=True,
                   help="target SKELETON.json or BVH, one per clip")
    q.add_argument("-o", "--output", action="append", required=True,
                   help="OUT.bvh per clip, and OUT.glb per --mesh")
    q.add_argument("--mesh", action="append", help="target mesh (with -o OUT.glb)")
    q.add_argument("--method", choices=["bbw", "biharmonic", "laplacian"], default="bbw",
                   help="skinning of --mesh (default bbw: its .glb skin is exact)")
    q.add_argument("--map", help="joint map JSON {target: source} (default: CMU names)")
    q.add_argument("--scale", type=float, default=1.0,
                   help="source units to target units (CMU units to metres: 0.056444)")
    q.add_argument("--up", default="+Y")
    q.add_argument("--report", help="write the measurements (JSON) here")
    q.set_defaults(func=cmd_retarget)

    q = sub.add_parser("compare", help="our method against the baselines on one edit: "
                                       "table, summary.json, plots")
    q.add_argument("clip")
    q.add_argument("--edits", required=True, help="EDITS.json")
    q.add_argument("-o", "--out", default="out/compare", help="output folder")
    q.add_argument("--up", default="+Y")
    q.set_defaults(func=cmd_compare)

    q = sub.add_parser("evaluate", help="the paper's results on CMU clips: the edits, Table 1, "
                                        "the alpha/beta sweep (one command)")
    q.add_argument("-o", "--out", default="out/evaluation", help="output folder")
    q.add_argument("--mocap", help="folder of the CMU clips (default ../shared/mocap)")
    q.add_argument("--quick", action="store_true", help="smaller sweep")
    q.set_defaults(func=cmd_evaluate)

    q = sub.add_parser("skin", help="bind a mesh to a skeleton and export it animated (.glb)")
    q.add_argument("mesh", help="closed triangle mesh (OBJ, PLY, glTF/GLB)")
    q.add_argument("--skeleton", required=True, help="SKELETON.json of the mesh's rest pose")
    q.add_argument("--motion", required=True,
                   help="BVH on that skeleton (same joint names; rest pose = the skeleton's)")
    q.add_argument("-o", "--output", required=True, help="animated glTF binary (.glb)")
    q.add_argument("--cache", help="per-frame point cache (.npz: vertices (F,V,3), faces)")
    q.add_argument("--method", choices=["bbw", "biharmonic", "laplacian"], default="biharmonic",
                   help="skinning weights / deformation (default biharmonic)")
    q.add_argument("--sequence", help="also write one mesh per frame into this folder")
    q.add_argument("--sequence-format", choices=["obj", "ply"], default="obj")
    q.add_argument("--bind-cache", help="folder for cached bindings (default ~/.cache/motionlap)")
    q.set_defaults(func=cmd_skin)

    q = sub.add_parser("demo", help="edit the bundled clip, write results under out/")
    q.add_argument("--clip", help="another clip instead of the bundled walk")
    q.add_argument("--out", default="out", help="output folder (default out/)")
    q.set_defaults(func=cmd_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except MotionlapError as e:
        print(f"motionlap: {e.format()}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `motionlap info clip | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("motionlap: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
