"""``motionlap view`` and ``motionlap render`` (called lazily by toolkit.cli)."""
from __future__ import annotations

import os

from toolkit.errors import MotionlapError


def parse_focus(text: str, skeleton, num_frames: int) -> tuple[int, str]:
    """``"RightFoot@120"`` -> ``(120, "RightFoot")``, checked against the clip."""
    if "@" not in text:
        raise MotionlapError(f"--focus: expected JOINT@FRAME, found {text!r}")
    joint, frame = text.rsplit("@", 1)
    try:
        f = int(frame)
    except ValueError:
        raise MotionlapError(f"--focus: expected a frame number after '@', found {frame!r}") \
            from None
    if not 0 <= f < num_frames:
        raise MotionlapError(f"--focus: frame {f} is out of range: the clip has frames "
                             f"0..{num_frames - 1}")
    try:
        j = skeleton.index(joint)
    except KeyError:
        raise MotionlapError(f"--focus: unknown joint {joint!r}") from None
    return f, skeleton.names[j]


def parse_frames(text: str | None, num_frames: int):
    if text is None:
        return None
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise MotionlapError(f"--frames: expected FIRST:LAST, found {text!r}") from None
    if not 0 <= a <= b < num_frames:
        raise MotionlapError(f"--frames: expected 0 <= first <= last < {num_frames}, "
                             f"found {a}:{b}")
    return a, b


def load_edits_document(path, skeleton, num_frames):
    """An EDITS.json as a dict, checked (errors name the line)."""
    from toolkit.edits import load_json_with_lines, parse_edits

    parse_edits(path, skeleton, num_frames)  # raises with file and line
    with open(path, encoding="utf-8") as fh:
        return load_json_with_lines(fh.read())


def _mesh_for_view(args, motion):
    if not args.mesh:
        return None
    if not args.skeleton:
        raise MotionlapError("--mesh needs --skeleton (the mesh's rest pose, SKELETON.json)")
    try:
        from skinning.live import LiveMesh
    except ImportError as e:
        raise MotionlapError(f"--mesh needs the skinning extra ({e}): "
                             "pip install 'motionlap[skinning]'") from None
    return LiveMesh(args.mesh, args.skeleton, motion.skeleton)


def run_view(args) -> int:
    from toolkit.cli import load_clip

    from .app import EditorWindow
    from .session import ViewerSession, autosaved_document

    motion = load_clip(args.clip)
    F = motion.num_frames
    focus = parse_focus(args.focus, motion.skeleton, F) if args.focus else None
    frames = parse_frames(args.frames, F)
    out_dir = args.out or os.path.dirname(os.path.abspath(args.clip))
    if args.out:
        os.makedirs(out_dir, exist_ok=True)
    edits = load_edits_document(args.edits, motion.skeleton, F) if args.edits else None
    offer = None
    auto = autosaved_document(args.clip, out_dir)
    if auto is not None and args.restore == "yes":
        edits = auto
    elif auto is not None and args.restore == "ask":
        offer = auto
    session = ViewerSession(args.clip, motion, edits, frames, out_dir)
    if focus and not session.frames[0] <= focus[0] <= session.frames[1]:
        raise MotionlapError(f"--focus: frame {focus[0]} is outside the edited frames "
                             f"{session.frames[0]}:{session.frames[1]}")
    mesh = _mesh_for_view(args, motion)
    win = EditorWindow(session, focus=focus, ghost_every=args.ghosts, mesh=mesh,
                       width=args.width, height=args.height, offer_restore=offer,
                       bench=args.bench_json)
    win.run()
    return 0


def run_render(args) -> int:
    from toolkit.cli import load_clip

    from .render import render_clip

    motion = load_clip(args.clip)
    edits = load_edits_document(args.edits, motion.skeleton, motion.num_frames) \
        if args.edits else None
    ext = os.path.splitext(args.output)[1].lower()
    if ext not in (".png", ".mp4"):
        raise MotionlapError("expected an output ending in .png or .mp4", args.output)
    render_clip(motion, edits, args.output, width=args.width, height=args.height,
                ghost_every=args.ghosts, frame=args.frame)
    print(f"wrote {args.output}")
    return 0
