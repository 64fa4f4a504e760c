"""The viewer layer's commands: ``view``, ``render`` and ``demo``.

``demo`` lives here because it uses every layer: it edits the bundled walk
(toolkit), skins its character (skinning) and renders it (viewer). Open3D is
imported only when a window or a render is made, so ``demo`` and the help run
without it.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from motionlap.toolkit.commands import edit_motion
from motionlap.toolkit.io import SCALE_HELP, parse_frames
from motionlap.toolkit.contacts import detect_contacts
from motionlap.toolkit.edits import load_edits_document
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.io import (add_clip_options, check_output_folder, check_outputs,
                                  clip_options, load_motion, write_outputs)
from motionlap.toolkit.jsonio import dumps
from motionlap.toolkit.paths import BUNDLED_CLIP, DATA_DIR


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
        raise MotionlapError(f"--focus: {skeleton.unknown_joint(joint)}") from None
    return f, skeleton.names[j]


def parse_size(text: str | None, width: int | None, height: int | None):
    """``--size WxH`` or ``--width``/``--height``: ``(width, height)``, None where not given
    (the window then takes its renderer's default, :func:`motionlap.viewer.scene.window_size`)."""
    if text is None:
        return width, height
    if width is not None or height is not None:
        raise MotionlapError("--size: give either --size or --width/--height, not both")
    parts = text.lower().split("x")
    try:
        w, h = (int(x) for x in parts)
    except ValueError:
        raise MotionlapError(f"--size: expected WIDTHxHEIGHT (640x400), found {text!r}") \
            from None
    return w, h


def _mesh_for_view(args, motion):
    if not args.mesh:
        return None
    if not args.skeleton:
        raise MotionlapError("--mesh needs --skeleton (the mesh's rest pose, SKELETON.json)")
    try:
        from motionlap.skinning.live import LiveMesh
    except ImportError as e:
        raise MotionlapError(f"--mesh needs the skinning extra ({e}): "
                             "pip install 'motionlap[skinning]'") from None
    return LiveMesh(args.mesh, args.skeleton, motion.skeleton)


def _character_for_view(args, motion):
    """``--character``: the rigged glTF character the clip moves (:class:`LiveRig`), or None."""
    if not args.character:
        return None
    from .render import live_character

    return live_character(args.character, motion)


def check_view_outputs(clip: str, edits: str | None, out: str | None) -> None:
    """The output rule for ``view``: ``--out`` a folder (made when missing) and the session's
    files in it (:func:`motionlap.viewer.session.output_paths`) neither the clip nor ``--edits``.

    ``--edits NAME.edits.json`` is the session's own save, reopened to go on
    editing: saving (Ctrl+S) writes it again, as asked.
    """
    from .session import output_paths

    check_output_folder(out, "--out", [clip, edits], names=[])
    folder = out or os.path.dirname(os.path.abspath(clip))
    if not os.path.isdir(folder):  # made on start: nothing in it to overwrite
        return
    if out is None and not os.access(folder, os.W_OK | os.X_OK):
        return  # beside a read-only clip: it can be viewed; saving says why it cannot
    paths = {k: os.fspath(p) for k, p in output_paths(clip, out).items()}
    flags = {"edits": "save", "bvh": "save", "autosave": "autosave", "view": "view state"}
    check_outputs([(p, flags[k]) for k, p in paths.items()], [clip])
    check_outputs([(p, flags[k]) for k, p in paths.items() if k != "edits"], [edits])


def run_view(args) -> int:
    check_view_outputs(args.clip, args.edits, args.out)
    width, height = parse_size(args.size, args.width, args.height)
    from .app import EditorWindow
    from .session import ViewerSession, autosaved_document

    motion = load_motion(args.clip, args.scale, **clip_options(args))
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
    character = _character_for_view(args, motion)   # a clip not on it fails before the solve
    session = ViewerSession(args.clip, motion, edits, frames, out_dir)
    if focus and not session.frames[0] <= focus[0] <= session.frames[1]:
        raise MotionlapError(f"--focus: frame {focus[0]} is outside the edited frames "
                             f"{session.frames[0]}:{session.frames[1]}")
    mesh = _mesh_for_view(args, motion)
    from .render import check_camera, parse_show

    show = None if args.show is None else parse_show(args.show, True)
    if args.camera is not None:
        check_camera(args.camera)
    win = EditorWindow(session, focus=focus, ghost_every=args.ghosts, mesh=mesh,
                       width=width, height=height, offer_restore=offer,
                       bench=args.bench_json, verbose=args.verbose, character=character,
                       show=show, camera=args.camera)
    win.run()
    return 0


def run_render(args) -> int:
    from .render import render_file

    render_file(args.clip, args.output, args.edits, args.width, args.height, args.ghosts,
                args.frame, args.scale, args.verbose, args.character, args.show, args.camera,
                args.compare, **clip_options(args))
    print(f"wrote {args.output}")
    return 0


# ---------------------------------------------------------------------- demo
def demo_edits(motion) -> dict:
    """The demo's edit: lift the swinging right foot near mid-clip by 10% of the height.

    The first and last frames are fixed; the contacts are kept (the
    default), so the planted left foot stays where it was and the leg lifts
    higher instead of the whole body rising.
    """
    F = motion.num_frames
    sk = motion.skeleton
    h = sk.height()
    mid = F // 2
    contacts = detect_contacts(motion.positions(), sk, motion.frame_time)
    if {"left", "right"} <= set(contacts.sides):
        single = np.flatnonzero(contacts.foot("left") & ~contacts.foot("right"))
        if len(single):  # mid-swing of the right foot, the left one planted
            mid = int(single[np.argmin(abs(single - F // 2))])
    return {"frames": [0, F - 1], "rotation": "slerp", "iterations": 20,
            "constraints": [{"frames": [0, 0], "fixed": True},
                            {"frames": [F - 1, F - 1], "fixed": True},
                            {"joint": "RightFoot", "frame": mid, "offset": [0.0, 0.1 * h, 0.0]}]}


def _demo_extras(clip: str, out: Path, stem: str, edits: dict, bvh_path: Path,
                 verbose: bool = False) -> list[str]:
    """With the upper layers' extras installed: the skinned character (.glb) and a render."""
    from motionlap.toolkit.errors import MissingDependency

    made = []
    character = DATA_DIR / f"{stem}_character.obj"
    skeleton = DATA_DIR / f"{stem}_character_skeleton.json"
    if character.exists() and skeleton.exists():
        from motionlap.skinning.files import skin

        glb = out / f"{stem}.edited.glb"
        try:
            skin(os.fspath(character), os.fspath(skeleton), os.fspath(bvh_path), os.fspath(glb),
                 method="bbw", quiet=True)
            made.append(os.fspath(glb))
        except MissingDependency as e:
            print(f"  (no .glb: {e.format()})")
    from .render import render_clip

    png = out / f"{stem}.edited.png"
    try:
        render_clip(load_motion(clip), edits, os.fspath(png), verbose=verbose)
        made.append(os.fspath(png))
    except MotionlapError as e:  # no Open3D or no Vulkan driver: the rest of the demo stands
        print(f"  (no render: {e.format()})")
    return made


def cmd_demo(args) -> int:
    clip = args.clip or os.fspath(BUNDLED_CLIP)
    if not os.path.exists(clip):
        raise MotionlapError("the bundled clip is missing: run `python scripts/make_walk.py`",
                             clip)
    stem = Path(clip).stem
    check_output_folder(args.out, "--out", [clip], names=[
        f"{stem}.{kind}" for kind in ("edits.json", "edited.bvh", "report.json", "edited.glb",
                                      "edited.png")])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    motion = load_motion(clip)
    edits = demo_edits(motion)
    done = edit_motion(motion, edits, name=os.fspath(clip))
    written, report = done.motion, done.report
    write_outputs([
        (os.fspath(out / f"{stem}.edits.json"), dumps(edits)),
        (os.fspath(out / f"{stem}.edited.bvh"), written),
        (os.fspath(out / f"{stem}.report.json"), dumps(report)),
    ])
    lift = edits["constraints"][-1]
    print(f"demo: {clip} -> {out}/{stem}.edited.bvh")
    print(f"  right foot at frame {lift['frame']} lifted by {lift['offset'][1]:.3g} (10% of the "
          f"height); first and last frames fixed, contacts kept")
    print(f"  RDE {report['rde']:.2e} after {report['iterations']} iterations "
          f"(history {', '.join(f'{x:.1e}' for x in report['rde_history'][:5])}...)")
    print(f"  target error {100 * report['target_error_relative_max']:.3f}% of the displacement"
          f" (solver), {100 * report['bvh']['target_error_relative_max']:.3f}% (written BVH)")
    t = report["timings"]
    print(f"  {report['vertices']} vertices: build {1e3 * t['build_s']:.1f} ms, "
          f"factor {1e3 * t['factor_s']:.1f} ms, update {1e3 * t['solve_s']:.1f} ms")
    active = report["kept"].get("active_set", {})
    contacts = report["kept"]["contacts"]
    if not active.get("converged", True):
        print(f"  NOT DONE: the edit stopped after {active['iterations']} iterations with "
              f"{', '.join(active['unmet'])} unmet")
    else:
        print(f"  kept: {contacts['kept_runs']} contact runs held (drift at most "
              f"{contacts['drift_max']:.2g}), {len(contacts['free_runs'])} carried by the edit; "
              f"everything met in {active.get('iterations', report['iterations'])} iterations")
    print(f"  replay: motionlap edit {clip} --edits {out}/{stem}.edits.json -o edited.bvh "
          f"--report report.json")
    for path in _demo_extras(clip, out, stem, edits, out / f"{stem}.edited.bvh",
                             verbose=args.verbose):
        print(f"  wrote {path}")
    return 0


# ------------------------------------------------------------------ parser
def register(sub) -> None:
    """Add ``view``, ``render`` and ``demo`` to the root parser (``motionlap.commands``)."""
    _add_view(sub)
    _add_render(sub)
    _add_demo(sub)


def _add_view(sub) -> None:
    q = sub.add_parser("view", help="the interactive editor: pick and drag vertices of the "
                                    "3D+t graph (Open3D window)")
    q.add_argument("clip")
    q.add_argument("--edits", help="start from this EDITS.json")
    q.add_argument("--frames", help="edited chunk FIRST:LAST (default: --edits' or the clip)")
    q.add_argument("--focus", help="JOINT@FRAME: open there, camera centred on that vertex")
    q.add_argument("--out", help="save folder (default: beside the clip)")
    shown = q.add_mutually_exclusive_group()
    shown.add_argument("--mesh", help="a character mesh to deform with the edit (skinning extra)")
    shown.add_argument("--character", help="a rigged glTF/GLB/VRM character to show textured, "
                                           "moved by the edit: the clip must be on its joints "
                                           "(its own animation, or `motionlap retarget --to`)")
    q.add_argument("--skeleton", help="SKELETON.json of --mesh")
    q.add_argument("--restore", choices=["ask", "yes", "no"], default="ask",
                   help="an autosaved session newer than the last save: ask, restore, ignore")
    q.add_argument("--ghosts", type=int, default=10,
                   help="a ghost skeleton every N frames (0: none)")
    q.add_argument("--show", help="the layers shown at first, comma separated (render's: "
                                  "character, mesh, skeleton, original, trajectories, ghosts, "
                                  "ground, contacts, objects; default all)")
    q.add_argument("--camera", help="where the camera starts: side, front, three-quarter, "
                                    "follow (keeps the root in view as frames change), orbit")
    q.add_argument("--size", help="window size WIDTHxHEIGHT (default: 560x350 on a software "
                                  "renderer, where it plays at 30+ frames/s; 1280x800 on a GPU)")
    q.add_argument("--width", type=int, help="window width in pixels (the height follows at "
                                             "16:10 unless given)")
    q.add_argument("--height", type=int, help="window height in pixels")
    q.add_argument("--scale", type=float, default=1.0, help=SCALE_HELP)
    q.add_argument("--verbose", action="store_true", help="show Open3D's and Filament's log")
    q.add_argument("--bench-json", help=argparse.SUPPRESS)
    add_clip_options(q)
    q.set_defaults(func=run_view)


def _add_render(sub) -> None:
    from .render import LAYERS
    from .scene import CAMERAS

    q = sub.add_parser("render", help="offscreen pictures and videos: a PNG, an MP4 or GIF, "
                                      "or a folder of PNGs")
    q.add_argument("clip")
    q.add_argument("--edits", help="EDITS.json to apply (else the clip alone)")
    q.add_argument("-o", "--output", required=True,
                   help="OUT.png, OUT.mp4, OUT.gif, or FRAMES/ (a PNG a frame)")
    q.add_argument("--frame", type=int, help="PNG: the highlighted frame (default: mid-chunk)")
    q.add_argument("--ghosts", type=int, default=15,
                   help="a ghost skeleton every N frames (0: none)")
    q.add_argument("--character", help="a rigged glTF/GLB/VRM/FBX character on the clip's "
                                       "joints, drawn textured at the frames shown")
    q.add_argument("--show", help=f"the layers, comma separated: {', '.join(LAYERS)} "
                                  "(default: character,ground with --character, else all "
                                  "but the character)")
    q.add_argument("--camera", help=f"{', '.join(CAMERAS)} (default: side; with --character "
                                    "follow for a video, three-quarter for a PNG)")
    q.add_argument("--compare", action="store_true",
                   help="the original on the left half, the edit (or the character) right")
    q.add_argument("--width", type=int, default=1280)
    q.add_argument("--height", type=int, default=720)
    q.add_argument("--scale", type=float, default=1.0, help=SCALE_HELP)
    q.add_argument("--verbose", action="store_true", help="show Open3D's and Filament's log")
    add_clip_options(q)
    q.set_defaults(func=run_render)


def _add_demo(sub) -> None:
    q = sub.add_parser("demo", help="edit the bundled clip, write results under out/")
    q.add_argument("--clip", help="another clip instead of the bundled walk")
    q.add_argument("--out", default="out", help="output folder (default out/)")
    q.add_argument("--verbose", action="store_true", help="show Open3D's and Filament's log")
    q.set_defaults(func=cmd_demo)
