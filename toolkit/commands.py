"""The core's commands: ``info``, ``edit`` and ``bench`` (numpy + scipy only).

Each command is a plain function of the parsed arguments (``cmd_*``) over a
library call that other layers and batch jobs can use directly
(:func:`clip_info`, :func:`edit_motion`, :func:`edit_files`). :func:`register` adds them to the
root parser (:mod:`motionlap.toolkit.cli`).
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass

import numpy as np

from .errors import MotionlapError
from .io import SCALE_HELP, add_clip_options, check_outputs, clip_options, load_motion, \
    split_fragment, write_outputs
from .jsonio import dumps


# ---------------------------------------------------------------------- info
def clip_info(motion, path: str, up: str = "+Y") -> dict:
    """What ``motionlap info`` prints: frames, joints, channels, graph size, feet."""
    from .contacts import foot_joints
    from .graph import carry_plan, skeleton_graph
    from .metrics import pose_jumps

    sk = motion.skeleton
    orders = sorted({sk.rotation_order(j) for j in range(sk.num_joints) if sk.rotation_order(j)})
    P = motion.positions()
    feet = foot_joints(sk)
    kept = [int(j) for js in feet.values() for j in js]
    g = skeleton_graph(sk, P, carried=carry_plan(motion, P, kept))
    carried = g.carried
    merged = [sk.names[j] for j in range(1, sk.num_joints) if not carried[j] and
              g.joint_vertex[j] == g.joint_vertex[sk.parents[j]]]
    height = sk.height(up)
    return {
        "file": os.fspath(path),
        "frames": motion.num_frames,
        "frame_time": motion.frame_time,
        "fps": 1.0 / motion.frame_time,
        "duration_s": motion.num_frames * motion.frame_time,
        "joints": sk.num_joints,
        "end_sites": int(sk.end_site.sum()),
        "channels": sk.num_channels(),
        "rotation_orders": orders,
        "height": height,
        "up_axis": up,
        "graph_joints": g.num_vertices,
        "carried_joints": int(carried.sum()),
        "graph_vertices": g.num_vertices * motion.num_frames,
        "merged_zero_offset_joints": merged,
        "feet": {k: [sk.names[j] for j in v] for k, v in feet.items()},
        "pose_jumps": pose_jumps(P, height).tolist(),
        "joint_names": sk.names,
    }


DESCRIBER_GROUP = "motionlap.describers"


def describer(path: str):
    """The layer function that describes a non-clip file (a rigged character), or None.

    Found by extension in the ``motionlap.describers`` entry points; a
    ``FILE#NAME`` or ``--animation`` reads the file as a clip instead.
    """
    from importlib.metadata import entry_points

    ext = os.path.splitext(path)[1].lower().lstrip(".")
    for ep in entry_points(group=DESCRIBER_GROUP):
        if ep.name.lower() == ext:
            return ep.load()
    return None


def cmd_info(args) -> int:
    options = clip_options(args)
    path, fragment = split_fragment(args.clip)
    describe = None if fragment or options.get("animation") else describer(path)
    if describe is not None:
        text = describe(path, as_json=args.json)
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
        return 0
    m = load_motion(args.clip, args.scale, **options)
    info = clip_info(m, args.clip, args.up)
    if args.json:
        sys.stdout.write(dumps(info))
        return 0
    sk = m.skeleton
    print(f"{info['file']}: {m.num_frames} frames at {info['fps']:.4g} fps "
          f"({info['duration_s']:.2f} s), {sk.num_joints} joints "
          f"({info['end_sites']} End Sites), {info['channels']} channels")
    print(f"  rotation orders: {', '.join(info['rotation_orders'])}; height "
          f"{info['height']:.4g} (file units, up {args.up})")
    print(f"  3D+t graph: {info['graph_joints']} vertices per frame, "
          f"{info['graph_vertices']} in all; merged (zero offset): "
          f"{', '.join(info['merged_zero_offset_joints']) or '-'}"
          + (f"; {info['carried_joints']} still joints carried with their moving parent"
             if info["carried_joints"] else ""))
    for f in info["pose_jumps"]:
        why = ("frame 0 is another pose, a calibration T-pose?; edit and compare from frame 1"
               if f == 0 else "a cut between takes?")
        print(f"  note: the pose jumps from frame {f} to {f + 1} ({why})")
    depth = sk.depths()
    for j in range(sk.num_joints):
        ch = " ".join(c[:4] for c in sk.channels[j])
        indent = "  " * int(depth[j])
        print(f"  {indent}{sk.names[j]}  [{ch}]" if ch else f"  {indent}{sk.names[j]}")
    return 0


# ---------------------------------------------------------------------- edit
@dataclass
class Edited:
    """A clip after an edit (what :func:`edit_motion` returns).

    Attributes
    ----------
    motion : Motion
        The edited clip: the source's skeleton, rotations fitted to the
        edited positions (the frames the edit did not change are the
        source's own).
    report : dict
        What ``motionlap edit --report`` writes: targets met, RDE, what was
        kept (contacts, ground, objects), timings.
    outcome : EditOutcome
        The solve itself: ``positions`` and ``original`` (F, J, 3) float, the chunk,
        the contacts held.
    source : Motion
        The clip the constraints are relative to: the clip as read, or walked along the
        document's ``path`` first.
    """

    motion: object
    report: dict
    outcome: object
    source: object


def edit_motion(motion, edits: str | os.PathLike | dict, up: str = "+Y",
                name: str | None = None) -> Edited:
    """Edit a clip with an EDITS.json document: solve, then fit rotations.

    Parameters
    ----------
    motion : Motion
    edits : str, PathLike or dict
        An EDITS.json file or the document itself (``{"constraints": [...],
        ...}``); errors name the file and line, or the document's key.
    up : str
        Up axis of the clip: contacts, the ground, the foot metrics of the report.
    name : str, optional
        The clip's name in the report (``"clip"``).

    Returns
    -------
    Edited
    """
    from .edits import apply_edits, parse_edits
    from .fitting import motion_from_positions
    from .report import edit_report

    spec = parse_edits(edits, motion.skeleton, motion.num_frames)
    walked = None
    if spec.path is not None:
        motion, walked = follow_spec_path(motion, spec, up)
    outcome = apply_edits(motion, spec, up=up)
    changed = np.flatnonzero(np.any(outcome.positions != outcome.original, axis=(1, 2)))
    written = motion_from_positions(motion, outcome.positions, changed)
    report = edit_report(motion, outcome, written, up)
    if walked is not None:
        report["path"] = walked
    if name is not None:
        report["clip"] = name
    return Edited(written, report, outcome, motion)


def follow_spec_path(motion, spec, up: str = "+Y"):
    """The clip walked along an EDITS.json's ``path`` (what its constraints are relative
    to), and what that edit did: ``(Motion, {"points", "iterations", "rde"})``."""
    from .ground_path import follow_path

    walked, report = follow_path(motion, spec.path, up)
    return walked, {"points": len(spec.path), "iterations": report["iterations"],
                    "rde": report["rde"]}


def edit_files(clip: str, edits: str, output: str, report: str | None = None,
               positions: str | None = None, up: str = "+Y", scale: float = 1.0,
               **options) -> dict:
    """``motionlap edit`` as a function: read, edit, write every output; returns the report.

    Parameters
    ----------
    clip, edits : str
        The clip and its EDITS.json.
    output : str
        The edited clip (a format of :data:`motionlap.toolkit.io.WRITERS`).
    report, positions : str, optional
        Also write REPORT.json, and the edited positions (.npz), here.
    up : str
        As :func:`edit_motion`.
    scale : float
        Lengths multiplied on reading (EDITS offsets are then in the new units).
    **options
        Clip options (``asf=``, ``animation=``: :data:`motionlap.toolkit.io.CLIP_OPTIONS`).
    """
    check_outputs([(output, "-o"), (report, "--report"), (positions, "--positions")],
                  [clip, edits, options.get("asf")])
    if not os.path.exists(edits):
        raise MotionlapError("no such file", edits)
    done = edit_motion(load_motion(clip, scale, **options), edits, up, os.fspath(clip))
    outputs = [(output, done.motion)]
    if report:
        outputs.append((report, dumps(done.report)))
    if positions:
        outputs.append((positions, positions_payload(done)))
    write_outputs(outputs)
    return done.report


def positions_payload(done: Edited) -> dict:
    """``--positions``: the edited and original positions (.npz arrays)."""
    out = done.outcome
    return {"positions": out.positions, "original": out.original,
            "joint_names": np.array(done.source.skeleton.names),
            "frame_time": done.source.frame_time, "chunk": np.array(out.chunk)}


def cmd_edit(args) -> int:
    report = edit_files(args.clip, args.edits, args.output, args.report, args.positions,
                        args.up, args.scale, **clip_options(args))
    if not args.quiet:
        t = report["timings"]
        print(f"{args.output}: frames {report['chunk'][0]}..{report['chunk'][1]}, "
              f"{report['vertices']} vertices, {report['iterations']} iterations, "
              f"RDE {report['rde']:.2e}, target error {report['target_error_max']:.3g} "
              f"({100 * report['target_error_relative_max']:.2f}% of the displacement); "
              f"build {1e3 * t['build_s']:.1f} ms, factor {1e3 * t['factor_s']:.1f} ms, "
              f"solve {1e3 * t['solve_s']:.1f} ms")
        kept = report["kept"]
        ground = kept["ground"]
        contacts = kept["contacts"]
        print(f"  contacts {contacts['mode']}: {contacts['kept_runs']} runs held in place, "
              f"{len(contacts['moved_runs'])} moved with the edit, {len(contacts['free_runs'])} "
              f"carried by it; ground "
              + ("off" if ground is None else f"{ground['height']:.4g}"))
    active = report["kept"].get("active_set", {})
    if not active.get("converged", True):
        print(f"motionlap: warning: the edit stopped after {active['iterations']} iterations "
              f"with {', '.join(active['unmet'])} not met", file=sys.stderr)
    left = {k: v for k, v in report["kept"].get("active_set", {}).get("worst", {}).items()
            if v > 1e-3 * report["metrics"]["height"]}
    if left:
        print("motionlap: warning: the edit could not keep everything it was asked to (most "
              "left, in units: " + ", ".join(f"{k} {v:.3g}" for k, v in left.items()) + ")",
              file=sys.stderr)
    return 0


# --------------------------------------------------------------------- bench
def cmd_bench(args) -> int:
    from .bench import run_bench

    check_outputs([(args.json, "--json")], [args.clip])
    sections = [name for name in args.bench_sections if getattr(args, name)]
    results = run_bench(quick=args.quick, clip=args.clip, progress=not args.quiet,
                        sections=sections)
    if args.json:
        write_outputs([(args.json, dumps(results))])
    else:
        sys.stdout.write(dumps(results))
    return 0


# ------------------------------------------------------------------ parser
def register(sub) -> None:
    """Add ``info``, ``edit``, the whole-clip edits (:mod:`motionlap.toolkit.clip_commands`)
    and ``bench`` to the root parser's subparsers."""
    from .bench import bench_sections
    from .clip_commands import register as register_clip_commands

    q = sub.add_parser("info", help="describe a clip: frames, joints, channels, graph size")
    q.add_argument("clip")
    q.add_argument("--up", default="+Y", help="up axis of the clip (default +Y)")
    q.add_argument("--scale", type=float, default=1.0, help=SCALE_HELP)
    q.add_argument("--json", action="store_true", help="print JSON")
    add_clip_options(q)
    q.set_defaults(func=cmd_info)

    q = sub.add_parser("edit", help="apply an EDITS.json to a clip and write the edited BVH")
    q.add_argument("clip")
    q.add_argument("--edits", required=True,
                   help="EDITS.json (the format: README, section EDITS.json)")
    q.add_argument("-o", "--output", required=True, help="edited BVH")
    q.add_argument("--report", help="write REPORT.json here")
    q.add_argument("--positions", help="write the edited joint positions (.npz) here")
    q.add_argument("--up", default="+Y", help="up axis, for the foot metrics (default +Y)")
    q.add_argument("--scale", type=float, default=1.0,
                   help=SCALE_HELP + "; EDITS offsets and the output are then in the new units")
    q.add_argument("-q", "--quiet", action="store_true")
    add_clip_options(q)
    q.set_defaults(func=cmd_edit)

    register_clip_commands(sub)

    q = sub.add_parser("bench", help="time build, factor, solve and update; JSON output")
    q.add_argument("--json", help="write the results here (default: print)")
    q.add_argument("--clip", help="BVH clip to benchmark on (default: a CMU walk when "
                                  "../shared is present, else the bundled walk)")
    q.add_argument("--quick", action="store_true", help="fewer repetitions")
    sections = bench_sections()
    for name, section in sections.items():  # the layers' benchmarks (entry points)
        q.add_argument(f"--{name}", action="store_true", help=section.help)
    q.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    q.set_defaults(func=cmd_bench, bench_sections=list(sections))
