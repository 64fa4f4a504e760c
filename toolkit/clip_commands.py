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


def _read(clip: str, outputs, inputs=(), scale: float = 1.0, **options):
    """A command's clip, once its outputs ((path or None, flag) pairs) are checked against
    its inputs (the clip, its ``asf``, and ``inputs``)."""
    check_outputs(list(outputs), [clip, options.get("asf"), *inputs])
    return load_motion(clip, scale, **options)


def mirror_file(clip: str, output: str, up: str = "+Y", scale: float = 1.0,
                **options) -> dict:
    """``motionlap mirror`` as a function: left and right exchanged
    (:func:`motionlap.toolkit.mirror.mirror_motion`), written to ``output``; returns what
    was paired: ``{"frames", "pairs": {joint: the other side's joint}, "central": [...]}``."""
    from .mirror import mirror_motion, mirror_sides

    motion = _read(clip, [(output, "-o")], scale=scale, **options)
    sides = mirror_sides(motion.skeleton)
    write_outputs([(output, mirror_motion(motion, up, sides))])
    names, pairs = motion.skeleton.names, sides.pairs
    return {"frames": motion.num_frames,
            "pairs": {names[j]: names[k] for j, k in enumerate(pairs) if j < k},
            "central": [names[j] for j, k in enumerate(pairs) if j == k]}


def retime_file(clip: str, output: str, speed: float | None = None,
                duration: float | None = None, scale: float = 1.0, **options) -> dict:
    """``motionlap retime`` as a function (:func:`motionlap.toolkit.retime.retime_motion`):
    ``{"frames", "frames_out", "speed", "seconds"}``."""
    from .retime import retime_motion, retime_speed

    motion = _read(clip, [(output, "-o")], scale=scale, **options)
    speed, _ = retime_speed(motion.num_frames, motion.frame_time, speed, duration)
    out = retime_motion(motion, speed)
    write_outputs([(output, out)])
    return {"frames": motion.num_frames, "frames_out": out.num_frames, "speed": speed,
            "seconds": (out.num_frames - 1) * out.frame_time, "fps": 1 / motion.frame_time}


def loop_file(clip: str, output: str, frames: str, search: bool = False, up: str = "+Y",
              report: str | None = None, scale: float = 1.0, **options) -> dict:
    """``motionlap loop`` as a function (:func:`motionlap.toolkit.loop.loop_motion`):
    ``{"asked", "first", "last", "played_last", "speed", "frames_out", "seam_jump",
    "travel", "turn_degrees", "rde", "height"}``."""
    from .loop import loop_motion

    motion = _read(clip, [(output, "-o"), (report, "--report")], scale=scale, **options)
    first, last = parse_frames(frames, motion.num_frames)
    loop = loop_motion(motion, first, last, up, search=search)
    outputs = [(output, loop.motion)]
    if report:
        outputs.append((report, dumps(loop.report)))
    write_outputs(outputs)
    return {"asked": [first, last], "first": loop.first, "last": loop.last,
            "played_last": loop.played_last, "speed": loop.speed,
            "frames_out": loop.motion.num_frames, "seam_jump": loop.seam_jump,
            "travel": float(np.linalg.norm(loop.travel)), "turn_degrees": loop.turn_degrees,
            "rde": loop.report["rde"], "height": motion.skeleton.height(up)}


def stitch_files(clips: list[str], output: str, blend: float | None = None,
                 keep_frames: bool = False, up: str = "+Y", report: str | None = None,
                 scale: float = 1.0, **options) -> dict:
    """``motionlap stitch`` as a function (:func:`motionlap.toolkit.stitch.stitch_motions`):
    ``{"frames_out", "clips", "height", "seams": [{"frame", "turn_degrees", "moved",
    "jump", "dropped", "rde"}, ...]}``."""
    from .stitch import DEFAULT_BLEND_SECONDS, stitch_motions

    check_outputs([(output, "-o"), (report, "--report")], [*clips, options.get("asf")])
    motions = [load_motion(c, scale, **options) for c in clips]
    done = stitch_motions(motions, DEFAULT_BLEND_SECONDS if blend is None else blend, up,
                          names=list(clips), transitions=not keep_frames)
    seams = [{"frame": s.frame, "turn_degrees": s.turn_degrees, "moved": s.moved.tolist(),
              "jump": s.jump, "dropped": list(s.dropped), "rde": s.report["rde"]}
             for s in done.seams]
    outputs = [(output, done.motion)]
    if report:
        outputs.append((report, dumps({"seams": [{**d, "edit": s.report}
                                                 for d, s in zip(seams, done.seams)]})))
    write_outputs(outputs)
    return {"frames_out": done.motion.num_frames, "clips": len(motions), "seams": seams,
            "height": motions[0].skeleton.height(up)}


def path_file(clip: str, output: str, path: str, up: str = "+Y", report: str | None = None,
              scale: float = 1.0, **options) -> dict:
    """``motionlap path`` as a function (:func:`motionlap.toolkit.ground_path.follow_path`):
    ``{"frames", "points", "rde", "pose_distortion_mean", "stances"}``."""
    from .ground_path import follow_path, read_path

    motion = _read(clip, [(output, "-o"), (report, "--report")], (path,), scale, **options)
    points = read_path(path)
    written, edit = follow_path(motion, points, up)
    outputs = [(output, written)]
    if report:
        outputs.append((report, dumps(edit)))
    write_outputs(outputs)
    return {"frames": written.num_frames, "points": len(points), "rde": edit["rde"],
            "pose_distortion_mean": edit["metrics"]["pose_distortion_mean"],
            "stances": len(edit["kept"]["contacts"]["free_runs"])}


def cmd_mirror(args) -> int:
    done = mirror_file(args.clip, args.output, args.up, args.scale, **clip_options(args))
    if not args.quiet:
        print(f"{args.output}: {done['frames']} frames mirrored, {len(done['pairs'])} joint "
              f"pairs exchanged, {len(done['central'])} central joints")
    return 0


def cmd_retime(args) -> int:
    done = retime_file(args.clip, args.output, args.speed, args.duration, args.scale,
                       **clip_options(args))
    if not args.quiet:
        print(f"{args.output}: {done['frames']} -> {done['frames_out']} frames at "
              f"{done['fps']:.4g} fps ({done['seconds']:.3f} s, speed {done['speed']:.4g})")
    return 0


def cmd_loop(args) -> int:
    done = loop_file(args.clip, args.output, args.frames, args.search, args.up, args.report,
                     args.scale, **clip_options(args))
    if not args.quiet:
        (first, last), h = done["asked"], done["height"]
        moved = "" if [first, last] == [done["first"], done["last"]] else \
            f" (searched from {first}:{last})"
        if done["speed"] != 1.0:
            moved = (f" time-warped to their cycle: frames {done['first']}:"
                     f"{done['played_last']} played at speed {done['speed']:.3f}")
        print(f"{args.output}: frames {done['first']}:{done['last']}{moved}, "
              f"{done['frames_out']} frames a cycle; the seam jumped "
              f"{100 * done['seam_jump'] / h:.1f}% of the height; each cycle travels "
              f"{done['travel']:.4g} units and turns {done['turn_degrees']:.1f} degrees; "
              f"RDE {done['rde']:.1e}")
    return 0


def cmd_stitch(args) -> int:
    done = stitch_files(args.clips, args.output, args.blend, args.keep_frames, args.up,
                        args.report, args.scale, **clip_options(args))
    if not args.quiet:
        h = done["height"]
        seams = "; ".join(
            f"at frame {s['frame']} turned {s['turn_degrees']:.1f} degrees, moved "
            f"{np.linalg.norm(s['moved']):.4g}, jump {100 * s['jump'] / h:.1f}% of the height"
            + (f", {s['dropped'][0]} frames before and {s['dropped'][1]} after left out for a "
               f"better transition" if any(s["dropped"]) else "") for s in done["seams"])
        print(f"{args.output}: {done['frames_out']} frames from {done['clips']} clips ({seams})")
    return 0


def cmd_path(args) -> int:
    done = path_file(args.clip, args.output, args.path, args.up, args.report, args.scale,
                     **clip_options(args))
    if not args.quiet:
        print(f"{args.output}: {done['frames']} frames along {done['points']} path points; "
              f"RDE {done['rde']:.1e}, pose distortion {done['pose_distortion_mean']:.2g} of "
              f"the height, {done['stances']} stances carried")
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
