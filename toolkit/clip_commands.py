"""The whole-clip edits on the command line: ``mirror``, ``retime``, ``loop``, ``stitch``,
``path``.

Each reads one clip (any format :func:`motionlap.toolkit.io.load_motion`
reads), writes one (atomically, never over an input) and prints a line of
what it did.
"""
from __future__ import annotations

import numpy as np

from .io import SCALE_HELP, add_clip_options, check_outputs, clip_options, load_motion, \
    parse_frames, write_outputs
from .jsonio import dumps


def _read(args, outputs=("output",), inputs=()):
    """The clip of a command, once its outputs (``args`` attributes, by name) are checked
    against its inputs (the clip, its ``--asf``, and ``inputs``)."""
    flags = {"output": "-o", "report": "--report"}
    check_outputs([(getattr(args, a), flags[a]) for a in outputs],
                  [args.clip, getattr(args, "asf", None), *inputs])
    return load_motion(args.clip, args.scale, **clip_options(args))


def mirror_file(clip: str, output: str, up: str = "+Y", scale: float = 1.0,
                **options) -> dict:
    """``motionlap mirror`` as a function: left and right exchanged
    (:func:`motionlap.toolkit.mirror.mirror_motion`), written to ``output``; returns what
    was paired: ``{"frames", "pairs": {joint: the other side's joint}, "central": [...]}``."""
    from .mirror import mirror_motion, mirror_sides

    check_outputs([(output, "-o")], [clip, options.get("asf")])
    motion = load_motion(clip, scale, **options)
    sides = mirror_sides(motion.skeleton)
    write_outputs([(output, mirror_motion(motion, up, sides))])
    names, pairs = motion.skeleton.names, sides.pairs
    return {"frames": motion.num_frames,
            "pairs": {names[j]: names[k] for j, k in enumerate(pairs) if j < k},
            "central": [names[j] for j, k in enumerate(pairs) if j == k]}


def cmd_mirror(args) -> int:
    done = mirror_file(args.clip, args.output, args.up, args.scale, **clip_options(args))
    if not args.quiet:
        print(f"{args.output}: {done['frames']} frames mirrored, {len(done['pairs'])} joint "
              f"pairs exchanged, {len(done['central'])} central joints")
    return 0


def cmd_retime(args) -> int:
    from .retime import retime_motion, retime_speed

    motion = _read(args)
    speed, _ = retime_speed(motion.num_frames, motion.frame_time, args.speed, args.duration)
    out = retime_motion(motion, speed)
    write_outputs([(args.output, out)])
    if not args.quiet:
        print(f"{args.output}: {motion.num_frames} -> {out.num_frames} frames at "
              f"{1 / motion.frame_time:.4g} fps ({(out.num_frames - 1) * out.frame_time:.3f} s, "
              f"speed {speed:.4g})")
    return 0


def cmd_loop(args) -> int:
    from .loop import loop_motion

    motion = _read(args, ("output", "report"))
    first, last = parse_frames(args.frames, motion.num_frames)
    loop = loop_motion(motion, first, last, args.up, search=args.search)
    outputs = [(args.output, loop.motion)]
    if args.report:
        outputs.append((args.report, dumps(loop.report)))
    write_outputs(outputs)
    if not args.quiet:
        h = motion.skeleton.height(args.up)
        moved = "" if (first, last) == (loop.first, loop.last) else \
            f" (searched from {first}:{last})"
        if loop.speed != 1.0:
            moved = (f" time-warped to their cycle: frames {loop.first}:{loop.played_last} "
                     f"played at speed {loop.speed:.3f}")
        print(f"{args.output}: frames {loop.first}:{loop.last}{moved}, "
              f"{loop.motion.num_frames} frames a cycle; the seam jumped "
              f"{100 * loop.seam_jump / h:.1f}% of the height; each cycle travels "
              f"{np.linalg.norm(loop.travel):.4g} units and turns {loop.turn_degrees:.1f} degrees; "
              f"RDE {loop.report['rde']:.1e}")
    return 0


def cmd_stitch(args) -> int:
    from .stitch import DEFAULT_BLEND_SECONDS, stitch_motions

    check_outputs([(args.output, "-o"), (args.report, "--report")],
                  [*args.clips, getattr(args, "asf", None)])
    motions = [load_motion(c, args.scale, **clip_options(args)) for c in args.clips]
    blend = DEFAULT_BLEND_SECONDS if args.blend is None else args.blend
    done = stitch_motions(motions, blend, args.up, names=list(args.clips),
                          transitions=not args.keep_frames)
    outputs = [(args.output, done.motion)]
    if args.report:
        outputs.append((args.report, dumps({"seams": [
            {"frame": s.frame, "turn_degrees": s.turn_degrees, "moved": s.moved.tolist(),
             "jump": s.jump, "dropped": list(s.dropped), "edit": s.report}
            for s in done.seams]})))
    write_outputs(outputs)
    if not args.quiet:
        h = motions[0].skeleton.height(args.up)
        seams = "; ".join(f"at frame {s.frame} turned {s.turn_degrees:.1f} degrees, moved "
                          f"{np.linalg.norm(s.moved):.4g}, jump {100 * s.jump / h:.1f}% of the "
                          f"height" + (f", {s.dropped[0]} frames before and {s.dropped[1]} "
                                       f"after left out for a better transition"
                                       if any(s.dropped) else "") for s in done.seams)
        print(f"{args.output}: {done.motion.num_frames} frames from {len(motions)} clips ({seams})")
    return 0


def cmd_path(args) -> int:
    from .ground_path import follow_path, read_path

    motion = _read(args, ("output", "report"), (args.path,))
    points = read_path(args.path)
    written, report = follow_path(motion, points, args.up)
    outputs = [(args.output, written)]
    if args.report:
        outputs.append((args.report, dumps(report)))
    write_outputs(outputs)
    if not args.quiet:
        print(f"{args.output}: {written.num_frames} frames along {len(points)} path points; "
              f"RDE {report['rde']:.1e}, pose distortion "
              f"{report['metrics']['pose_distortion_mean']:.2g} of the height, "
              f"{len(report['kept']['contacts']['free_runs'])} stances carried")
    return 0


def _common(q, output_help: str) -> None:
    q.add_argument("clip")
    q.add_argument("-o", "--output", required=True, help=output_help)
    q.add_argument("--up", default="+Y", help="up axis of the clip (default +Y)")
    q.add_argument("--scale", type=float, default=1.0, help=SCALE_HELP)
    q.add_argument("-q", "--quiet", action="store_true")
    add_clip_options(q)


def register(sub) -> None:
    """Add the whole-clip edits to the root parser's subparsers."""
    q = sub.add_parser("mirror", help="exchange left and right across the body's sagittal "
                                      "plane (the other side of a clip)")
    _common(q, "mirrored clip")
    q.set_defaults(func=cmd_mirror)

    q = sub.add_parser("retime", help="play a clip faster or slower at the same frame rate")
    _common(q, "retimed clip")
    q.add_argument("--speed", type=float, help="2: twice as fast (half the frames)")
    q.add_argument("--duration", type=float,
                   help="seconds from the first frame to the last, instead of --speed")
    q.set_defaults(func=cmd_retime)

    q = sub.add_parser("loop", help="make frames A:B a seamless cycle (planted feet, exact "
                                    "bones, the root's travel kept)")
    _common(q, "the cycle (B - A + 1 frames; played in a loop, B is followed by A)")
    q.add_argument("--frames", required=True, help="the loop's first and last frame A:B")
    q.add_argument("--search", action="store_true",
                   help="move A and B (within half a second) to where the poses match best "
                        "(without it the stretch is time-warped to its cycle)")
    q.add_argument("--report", help="write the edit's REPORT.json here")
    q.set_defaults(func=cmd_loop)

    q = sub.add_parser("stitch", help="join clips: each continues the one before where it "
                                      "stands and faces, the seam solved with the Laplacian")
    q.add_argument("clips", nargs="+", metavar="CLIP", help="two clips or more, in order")
    q.add_argument("-o", "--output", required=True, help="the stitched clip")
    q.add_argument("--blend", type=float,
                   help="seconds on each side of a seam that may change (default 0.5)")
    q.add_argument("--up", default="+Y", help="up axis of the clips (default +Y)")
    q.add_argument("--scale", type=float, default=1.0, help=SCALE_HELP)
    q.add_argument("--keep-frames", action="store_true",
                   help="join where the clips end and start (by default a seam moves to the "
                        "best transition within twice --blend, frames between left out)")
    q.add_argument("--report", help="write the seams and their edits (JSON) here")
    q.add_argument("-q", "--quiet", action="store_true")
    add_clip_options(q)
    q.set_defaults(func=cmd_stitch)

    q = sub.add_parser("path", help="bend a walk onto another path on the ground (feet "
                                    "planted, facing along it)")
    _common(q, "the clip along the new path")
    q.add_argument("--path", required=True,
                   help='PATH.json: {"points": [[x, y, z], ...]} in clip units, heights '
                        "ignored, walked from the first frame to the last by arc length")
    q.add_argument("--report", help="write the edit's REPORT.json here")
    q.set_defaults(func=cmd_path)
