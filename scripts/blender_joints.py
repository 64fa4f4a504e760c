"""Joint positions of a glTF animation as Blender's glTF importer sees them.

Run by a Python that has Blender as a module (``bpy``), not by the project's::

    PYTHON_WITH_BPY scripts/blender_joints.py IN.glb ANIMATION OUT.json --frames 0 10 20

It resets Blender to an empty factory scene, imports ``IN.glb`` with the
importer's default options, makes every imported object play ``ANIMATION``
and writes, for each requested frame, the world-space head of every pose bone
of every armature, in glTF axes::

    {"frames": [0, 10, 20], "times": [...], "joints": {"Hips": [[x, y, z], ...]}, ...}

Frames are the animation's own: frame ``k`` is at time ``k * frame_time``
(``--frame-time`` seconds; default: the most common key interval of the
animation's keys).

How Blender 5.0 plays one animation of a glTF file. The importer makes one
action per glTF animation, named after it (an unnamed one: ``Anim_<index>``),
with one slot per animated object (``OB<object>`` for an armature's bones and
for objects, ``KE<object>`` for shape keys). It stashes each action on every
object it animates as a muted NLA track named after the animation (the name
made unique and cut to 63 bytes as the importer does), and makes the file's
first animation the active action. To play another one, do what the
importer's own animation switcher does: for every object (and its shape keys),
take the NLA track of that name, set ``animation_data.action`` to its strip's
action and ``animation_data.action_slot`` to the strip's slot; clear the action
of the objects the animation does not move. The tracks stay muted, so only the
active action is evaluated.

Joints the animation does not move. The importer applies the file's first
animation during the import (it is evaluated at frame 1 and written into the
pose), and Blender never resets a channel an action does not key: played
afterwards, another animation would leave the joints it does not move where
the first one put them, not at their node pose as glTF says. So the import
runs with an import user extension (the importer's documented hook
``gather_import_animations``) that turns off ``restore_first_anim``: no
animation is applied during the import and every pose bone keeps its node's
TRS. ``--keep-first-animation`` imports without it (Blender's plain
behaviour, to see the difference).

Times to frames. The importer converts key times to frames with the scene's
frame rate at import (``render.fps * render.fps_base``); when the frame time is
given and is the period of a whole number of frames per second, that rate is
set before the import so the keys land on whole frames. The frame of time
``t`` is ``t * fps``, set with ``scene.frame_set(frame, subframe=fraction)``.

Axes. The importer turns glTF's Y-up frame into Blender's Z-up one: glTF
``(x, y, z)`` is Blender ``(x, -z, y)``; the output undoes it (Blender
``(X, Y, Z)`` is glTF ``(X, Z, -Y)``). Units are the file's (scale nodes kept).

Names. Bones are named by the importer after their glTF nodes (an unnamed
node: ``Node_<index>``; names cut to 63 bytes; a name already taken in the
armature gets ``.001``). Bones of several armatures that share a name are
written as ``ARMATURE/BONE``.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter

import bpy  # only under a Python with Blender as a module


def unused_name(taken: set, desired: str) -> str:
    """The importer's unique name: <= 63 UTF-8 bytes, ``.001``... when taken."""
    stem, suffix, counter = desired[:63], "", 1
    while True:
        name = stem + suffix
        if len(name.encode("utf-8")) > 63:
            stem = stem[:-1]
            continue
        if name not in taken:
            return name
        suffix = ".%03d" % counter
        counter += 1


def read_gltf_json(path: str) -> dict:
    """The JSON part of a .glb or .gltf file."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:4] == b"glTF":
        length = int.from_bytes(data[12:16], "little")
        return json.loads(data[20:20 + length].decode("utf-8"))
    return json.loads(data.decode("utf-8"))


class _NoFirstAnimation:
    """Import user extension: the importer does not apply its first animation."""

    called = False

    def gather_import_animations(self, animations, options, gltf):
        options.restore_first_anim = False
        _NoFirstAnimation.called = True


def import_gltf(path: str, keep_first_animation: bool) -> bool:
    """Import with the default options; True when the node pose was kept (see above)."""
    import io_scene_gltf2    # the importer add-on: it takes user extensions from add-ons

    hooked = not keep_first_animation and not hasattr(io_scene_gltf2,
                                                      "glTF2ImportUserExtension")
    if hooked:
        io_scene_gltf2.glTF2ImportUserExtension = _NoFirstAnimation
    try:
        result = bpy.ops.import_scene.gltf(filepath=path)
    finally:
        if hooked:
            del io_scene_gltf2.glTF2ImportUserExtension
    if "FINISHED" not in result:
        raise SystemExit(f"blender_joints: the import failed: {result}")
    return hooked and _NoFirstAnimation.called


def track_name(gltf: dict, animation: str) -> tuple[int, str]:
    """(index, importer's NLA track name) of the animation called ``animation``.

    Accepts the file's name, or for an unnamed animation ``Anim_<i>`` (the
    importer's name) or ``animation<i>`` (the project's).
    """
    anims = gltf.get("animations") or []
    if not anims:
        raise SystemExit("blender_joints: the file has no animation")
    taken, tracks = set(), []
    for i, a in enumerate(anims):
        name = unused_name(taken, a.get("name") or "Anim_%d" % i)
        taken.add(name)
        tracks.append(name)
    for i, a in enumerate(anims):
        if a.get("name") == animation:
            return i, tracks[i]
    for i, a in enumerate(anims):
        if not a.get("name") and animation in ("Anim_%d" % i, "animation%d" % i):
            return i, tracks[i]
    for i, name in enumerate(tracks):
        if name == animation:
            return i, name
    names = [a.get("name") or "Anim_%d" % i for i, a in enumerate(anims)]
    raise SystemExit(f"blender_joints: no animation {animation!r}: the file has "
                     f"{', '.join(names[:30])}")


def play(track: str) -> list[tuple[str, str, str]]:
    """Make every object (and its shape keys) play the NLA track ``track``.

    Returns (owner, action, slot) for each owner that got an action.
    """
    owners = list(bpy.data.objects)
    owners += [o.data.shape_keys for o in bpy.data.objects
               if getattr(o.data, "shape_keys", None) is not None]
    playing = []
    for owner in owners:
        ad = owner.animation_data
        if ad is None:
            continue
        strips = [t.strips[0] for t in ad.nla_tracks if t.name == track and t.strips]
        if strips:
            ad.action = strips[0].action
            ad.action_slot = strips[0].action_slot
            playing.append((owner.name, ad.action.name, ad.action_slot.identifier))
        else:
            if ad.action is not None:
                ad.action_slot = None
            ad.action = None
    return playing


def key_interval(playing, fps: float) -> float:
    """The most common interval between keys of the playing actions, in seconds."""
    steps = Counter()
    for name in {action for _, action, _ in playing}:
        action = bpy.data.actions[name]
        for layer in action.layers:
            for strip in layer.strips:
                for bag in strip.channelbags:
                    for fc in bag.fcurves:
                        x = [k.co[0] for k in fc.keyframe_points]
                        steps.update(round(b - a, 3) for a, b in zip(x, x[1:]) if b > a)
    if not steps:
        return 1 / 30
    return steps.most_common(1)[0][0] / fps


def to_gltf(v) -> list[float]:
    """Blender (X, Y, Z) -> glTF (X, Z, -Y): undoes the importer's Y-up to Z-up turn."""
    return [float(v[0]), float(v[2]), -float(v[1])]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--" in argv:                    # blender -b --python script -- ARGS
        argv = argv[argv.index("--") + 1:]
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("glb")
    ap.add_argument("animation")
    ap.add_argument("out")
    ap.add_argument("--frames", type=int, nargs="+", default=[0])
    ap.add_argument("--frame-time", type=float, default=None,
                    help="seconds per frame (default: the animation's key interval)")
    ap.add_argument("--keep-first-animation", action="store_true",
                    help="let the importer apply the first animation (Blender's plain "
                         "behaviour: joints the animation does not move keep its pose)")
    args = ap.parse_args(argv)

    gltf = read_gltf_json(args.glb)
    index, track = track_name(gltf, args.animation)

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps_base = 1.0
    if args.frame_time:
        rate = 1.0 / args.frame_time
        if abs(rate - round(rate)) < 1e-6 * rate and 1 <= round(rate) <= 1000:
            scene.render.fps = int(round(rate))
    node_pose = import_gltf(args.glb, args.keep_first_animation)
    if not node_pose and not args.keep_first_animation:
        print("blender_joints: warning: the importer did not call gather_import_animations: "
              "joints the animation does not move may hold the first animation's pose",
              file=sys.stderr)
    scene = bpy.context.scene
    fps = scene.render.fps * scene.render.fps_base   # what the importer used
    armatures = [o for o in scene.objects if o.type == "ARMATURE"]
    if not armatures:
        raise SystemExit("blender_joints: the import made no armature")
    playing = play(track)
    if not any(name in {a.name for a in armatures} for name, _, _ in playing):
        print(f"blender_joints: warning: animation {args.animation!r} moves no armature",
              file=sys.stderr)
    dt = args.frame_time or key_interval(playing, fps)

    counts = Counter(b.name for a in armatures for b in a.pose.bones)
    joints: dict[str, list] = {}
    bone_armature: dict[str, str] = {}
    blender_frames = []
    for k in args.frames:
        frame = k * dt * fps
        whole = math.floor(frame + 1e-9)
        scene.frame_set(whole, subframe=max(0.0, frame - whole))
        blender_frames.append(frame)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        for arm in armatures:
            ev = arm.evaluated_get(depsgraph)
            world = ev.matrix_world
            for pb in ev.pose.bones:
                key = pb.name if counts[pb.name] == 1 else f"{arm.name}/{pb.name}"
                bone_armature[key] = arm.name
                joints.setdefault(key, []).append(to_gltf(world @ pb.head))

    out = {"frames": list(args.frames), "times": [k * dt for k in args.frames],
           "frame_time": dt, "fps": fps, "blender_frames": blender_frames,
           "animation": args.animation, "animation_index": index, "track": track,
           "playing": [list(p) for p in playing], "node_pose_kept": node_pose,
           "armatures": [a.name for a in armatures],
           "bone_armature": bone_armature, "blender_version": bpy.app.version_string,
           "joints": joints}
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
