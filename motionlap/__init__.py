"""motionlap: edit and retarget motion-capture clips with the 3D+t motion Laplacian.

The method is Le Naour, Courty and Gibet, "Spatiotemporal coupling with the
3D+t motion Laplacian", Computer Animation and Virtual Worlds 24 (2013): a
clip's joints over its frames are one graph, edited in one linear solve that
keeps bone lengths exactly, the poses, and what the user asks to keep (planted
feet, the ground, objects).

The functions here are the whole library in a few calls; the layers under
``motionlap`` (:mod:`motionlap.toolkit`, the core, numpy and scipy only;
:mod:`motionlap.skinning`; :mod:`motionlap.viewer`; :mod:`motionlap.evaluation`;
:mod:`motionlap.batch`) hold the rest. Importing ``motionlap`` loads the core
only: Open3D and libigl are imported by the functions that need them.

Conventions (stated once, :mod:`motionlap.toolkit.skeleton`): positions are
(F, J, 3) arrays in the clip's units (CMU: inches / 0.45; metres after a scale of
0.056444), +Y up unless ``up`` says otherwise, frames counted from 0.

Examples
--------
Lift the right foot of the bundled walk by 5% of its height at frame 60, the
first and last frames held, and write the edited clip:

>>> import tempfile, pathlib
>>> import motionlap
>>> from motionlap.toolkit.paths import BUNDLED_CLIP
>>> walk = motionlap.load(BUNDLED_CLIP)
>>> last = walk.num_frames - 1
>>> lift = 0.05 * walk.skeleton.height()
>>> edited = motionlap.edit(walk, {"constraints": [
...     {"frames": [0, 0], "fixed": True}, {"frames": [last, last], "fixed": True},
...     {"joint": "RightFoot", "frame": 60, "offset": [0, lift, 0]}]})
>>> edited.report["target_error_relative_max"] < 0.01
True
>>> out = pathlib.Path(tempfile.mkdtemp()) / "lifted.bvh"
>>> motionlap.save(edited, out)
>>> motionlap.load(out).num_frames == walk.num_frames
True
"""
from __future__ import annotations

import os

from motionlap.toolkit.commands import Edited
from motionlap.toolkit.edits import EditSession
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.skeleton import Motion, Skeleton
from motionlap.skinning.files import Retargeted

__all__ = ["load", "save", "edit", "mirror", "retime", "loop", "stitch", "follow_path",
           "contacts",
           "load_character", "retarget", "skin", "render",
           "Motion", "Skeleton", "Edited", "Retargeted", "EditSession", "MotionlapError"]
__version__ = "0.1.0"


def load(path: str | os.PathLike, scale: float = 1.0, **options) -> Motion:
    """Read a clip: BVH, ASF/AMC, or a glTF/GLB/VRM animation.

    Parameters
    ----------
    path : str or PathLike
        The clip. ``CHARACTER.glb#NAME`` names one animation of a glTF file.
    scale : float
        Multiplies every length on reading (CMU units to metres: 0.056444).
    **options
        ``asf=`` the skeleton of an ``.amc`` (default: the subject's ``.asf``
        beside it); ``animation=`` the glTF animation to read.

    Returns
    -------
    Motion
        ``.skeleton`` (joint names, parents, rest offsets), ``.rotations``
        (F, J, 3, 3) float, ``.translations`` (F, J, 3) float, ``.frame_time``
        in seconds; ``.positions()`` gives (F, J, 3) float world positions.

    Raises
    ------
    MotionlapError
        One line naming the file (and line) and what was expected.
    """
    from motionlap.toolkit.io import load_motion

    return load_motion(path, scale, **options)


def save(obj, path: str | os.PathLike) -> None:
    """Write a clip, an edit, a retargeted character or a report, atomically.

    The file is complete or untouched: it is written beside its final name
    and renamed (an interrupted save leaves the old file as it was).

    Parameters
    ----------
    obj : Motion, Edited, Retargeted or dict
        A :class:`Motion` is written in the format of the extension (``.bvh``).
        An :class:`Edited` writes its motion, or its report for ``.json``.
        A :class:`Retargeted` writes the character with the clip as one more
        animation for ``.glb`` (a rigged-character target), else its motion.
        A dict is written as JSON.
    path : str or PathLike

    Raises
    ------
    MotionlapError
        The path cannot take the file (a folder, a missing or read-only
        folder, a character's own file), or the object has no such format.
    """
    from motionlap.toolkit.io import check_outputs, write_outputs
    from motionlap.toolkit.jsonio import dumps

    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    inputs = []
    if isinstance(obj, Edited):
        obj = obj.report if ext == ".json" else obj.motion
    elif isinstance(obj, Retargeted):
        if obj.character is not None:
            inputs.append(obj.character.doc.path)
        if ext == ".glb":
            name = obj.name or os.path.splitext(os.path.basename(path))[0]
            obj = obj.glb_bytes(name)
        else:
            obj = obj.motion
    if isinstance(obj, dict):
        obj = dumps(obj)
    elif not isinstance(obj, (Motion, bytes)):
        raise MotionlapError(f"cannot save a {type(obj).__name__}: expected a Motion, an "
                             "Edited, a Retargeted or a dict", path)
    check_outputs([(path, "path")], inputs)
    write_outputs([(path, obj)])


def edit(motion: Motion, edits: str | os.PathLike | dict, up: str = "+Y") -> Edited:
    """Edit a clip with the 3D+t Laplacian, as ``motionlap edit`` does.

    Parameters
    ----------
    motion : Motion
    edits : str, PathLike or dict
        An EDITS.json file, or its document: ``{"frames": [a, b], "constraints":
        [{"joint": NAME, "frame": f, "offset": [dx, dy, dz]} | {"frames": [a, b],
        "fixed": true} | ...], "contacts": "keep", "ground": true, ...}``
        (the README's EDITS.json section lists every key). Offsets and positions are in the
        clip's units.
    up : str
        The clip's up axis (``"+Y"``, ``"+Z"``...): contacts and the ground.

    Returns
    -------
    Edited
        ``.motion`` the edited clip, ``.report`` the REPORT.json content
        (``target_error_relative_max``, ``rde``, ``kept``, ``timings``...),
        ``.outcome.positions`` (F, J, 3) float the solved positions.

    Raises
    ------
    MotionlapError
        A document that does not fit the clip: names the key (and the file's line).
    """
    from motionlap.toolkit.commands import edit_motion

    return edit_motion(motion, edits, up)


def mirror(motion: Motion, up: str = "+Y") -> Motion:
    """The other side of a clip: left and right exchanged across the body's sagittal plane,
    as ``motionlap mirror`` does (:func:`motionlap.toolkit.mirror.mirror_motion`).

    Parameters
    ----------
    motion : Motion
    up : str
        The clip's up axis.

    Returns
    -------
    Motion
        The same skeleton; every bone along the reflection of its counterpart's (positions
        reflected exactly where left and right bones have the same lengths).

    Raises
    ------
    MotionlapError
        When the body's left cannot be told from its right.
    """
    from motionlap.toolkit.mirror import mirror_motion

    return mirror_motion(motion, up)


def retime(motion: Motion, speed: float | None = None, duration: float | None = None) -> Motion:
    """The clip at another speed and the same frame rate, as ``motionlap retime`` does
    (:func:`motionlap.toolkit.retime.retime_motion`): ``speed`` 2 is twice as fast, or
    ``duration`` the seconds from its first frame to its last. Frames that fall on input
    frames are those frames; between them rotations are slerped."""
    from motionlap.toolkit.retime import retime_motion

    return retime_motion(motion, speed, duration)


def loop(motion: Motion, first: int, last: int, up: str = "+Y", search: bool = False):
    """Frames ``first..last`` made a seamless cycle, as ``motionlap loop`` does
    (:func:`motionlap.toolkit.loop.loop_motion`).

    Returns
    -------
    Loop
        ``.motion`` the cycle (``last - first + 1`` frames), ``.first``/``.last`` the loop
        points used (``search`` moves them to where the poses meet), ``.travel`` and
        ``.turn_degrees`` what one cycle moves the root, ``.report`` the edit's report.
    """
    from motionlap.toolkit.loop import loop_motion

    return loop_motion(motion, first, last, up, search)


def stitch(motions: list[Motion], blend: float = 0.5, up: str = "+Y",
           transitions: bool = True):
    """Clips of one skeleton joined, each continuing the one before it where it stands and
    faces, the seams solved with the Laplacian, as ``motionlap stitch`` does
    (:func:`motionlap.toolkit.stitch.stitch_motions`); ``transitions=False`` joins them
    where they end and start (``--keep-frames``).

    Returns
    -------
    Stitched
        ``.motion`` the joined clip, ``.seams`` where each clip was joined, how far it
        was turned and moved, and the frames left out for a better transition.
    """
    from motionlap.toolkit.stitch import stitch_motions

    return stitch_motions(motions, blend, up, transitions=transitions)


def follow_path(motion: Motion, points, up: str = "+Y") -> Motion:
    """The clip walked along another path on the ground, as ``motionlap path`` does
    (:func:`motionlap.toolkit.ground_path.follow_path`).

    Parameters
    ----------
    motion : Motion
    points : (n, 3) float
        The path in clip units (heights ignored), walked from the first frame to the last
        by arc length.
    up : str

    Returns
    -------
    Motion
        Facing along the new path, feet planted (their places moved with it), bones exact.
    """
    import numpy as np

    from motionlap.toolkit.ground_path import follow_path as follow

    return follow(motion, np.asarray(points, dtype=np.float64), up)[0]


def contacts(motion: Motion, up: str = "+Y") -> dict:
    """When each foot joint is planted: low, slow, for long enough.

    Parameters
    ----------
    motion : Motion
    up : str

    Returns
    -------
    dict of str to (F,) bool
        Per foot joint (found by name: CMU, Mixamo, UE, Blender, VRM namings),
        whether it is planted at each frame; empty without recognised feet.
    """
    from motionlap.toolkit.contacts import detect_contacts

    found = detect_contacts(motion.positions(), motion.skeleton, motion.frame_time, up)
    return {motion.skeleton.names[j]: found.mask[:, k].copy()
            for k, j in enumerate(found.joints)}


def load_character(path: str | os.PathLike):
    """Read a rigged character: glTF 2.0 (``.gltf``, ``.glb``) or VRM 0.x/1.0.

    Parameters
    ----------
    path : str or PathLike

    Returns
    -------
    motionlap.skinning.rig.Rig
        Its joints (``.names``, ``.parents``), skins and meshes, rest pose, and
        the human bones found by name and structure (``.humanoid``).

    Raises
    ------
    MotionlapError
        No skin, no humanoid legs, a broken or hostile file: one line.
    """
    from motionlap.skinning.rig import load_rig

    return load_rig(os.fspath(path))


def retarget(motion: Motion | list, target, scale: float = 1.0, mapping: dict | None = None,
             up: str = "+Y"):
    """Retarget a clip onto another skeleton or a rigged character, contacts kept.

    The clip's joint positions, scaled, are the targets of one 3D+t solve on
    the new skeleton: its bones keep their own lengths, planted feet stay
    planted, a hand that touched something still does.

    Parameters
    ----------
    motion : Motion or list of Motion
        A clip; a list is one take of several people (their interactions kept),
        with one target each.
    target : str, PathLike, Skeleton, Motion or Rig (or a list of them)
        A rigged character (a path to ``.glb``/``.gltf``/``.vrm``, or
        :func:`load_character`'s result), a skeleton (a SKELETON.json or BVH
        path, a :class:`Skeleton`, or a :class:`Motion`'s skeleton).
    scale : float
        Source units to target units (CMU units to metres: 0.056444).
    mapping : dict, optional
        ``{target joint: source joint}``; default: joints paired by name
        (skeletons) or by the human-bone map (characters).
    up : str

    Returns
    -------
    Retargeted or list of Retargeted
        ``.motion`` on the target (a BVH of it), ``.report`` the measures,
        ``.character`` the rig; :func:`save` writes it as ``.bvh``, or as the
        character's ``.glb`` with one more animation.
    """
    from motionlap.skinning.files import retarget_motions

    many = isinstance(motion, (list, tuple))
    motions = list(motion) if many else [motion]
    targets = list(target) if isinstance(target, (list, tuple)) else [target]
    done, _ = retarget_motions(motions, [_target(t) for t in targets], scale, mapping, up)
    return done if many else done[0]


def _target(target):
    from motionlap.skinning.files import load_target

    if isinstance(target, (str, os.PathLike)):
        return load_target(os.fspath(target))
    if isinstance(target, Motion):
        return target.skeleton
    return target


def skin(mesh: str | os.PathLike, skeleton: str | os.PathLike, motion: str | os.PathLike,
         output: str | os.PathLike, method: str = "bbw") -> None:
    """Bind a mesh to a skeleton and write it animated by a clip (``.glb``).

    Parameters
    ----------
    mesh : str or PathLike
        A closed triangle mesh (OBJ, PLY, glTF/GLB) in its rest pose.
    skeleton : str or PathLike
        Its SKELETON.json (the joints' rest positions).
    motion : str or PathLike
        A BVH on that skeleton (same joint names, its rest pose).
    output : str or PathLike
        The animated glTF binary.
    method : {"bbw", "biharmonic", "laplacian"}
        Skinning weights and deformation (libigl): bounded biharmonic weights
        (the default, as everywhere: its ``.glb`` skin is exact), biharmonic
        coordinates, or a Laplacian deformation.
    """
    from motionlap.skinning.files import skin as skin_files

    skin_files(os.fspath(mesh), os.fspath(skeleton), os.fspath(motion), os.fspath(output),
               method=method, quiet=True)


def render(motion: Motion, output: str | os.PathLike, edits: str | os.PathLike | dict | None = None,
           character: str | os.PathLike | None = None, width: int = 1280, height: int = 720,
           ghosts: int = 15, frame: int | None = None, show: str | None = None,
           camera: str | None = None, compare: bool = False) -> None:
    """Draw a clip, or its edit beside the original, offscreen (Open3D), as ``motionlap
    render`` does: a PNG, an MP4 or GIF, or a folder of PNGs.

    Parameters
    ----------
    motion : Motion
    output : str or PathLike
        ``.png`` (one picture), ``.mp4`` or ``.gif`` (the edited frames in real time), or a
        folder ``FRAMES/`` (a PNG a frame).
    edits : str, PathLike or dict, optional
        An EDITS.json file or document: the edit is solved and drawn over the original.
    character : str or PathLike, optional
        A rigged glTF or FBX character on the clip's joints, drawn textured.
    width, height : int
        Pixels.
    ghosts : int
        A ghost skeleton every this many frames (0: none).
    frame : int, optional
        PNG: the frame drawn strong (default: the middle of the edited frames).
    show : str, optional
        The layers, ``"character,ground"`` (:data:`motionlap.viewer.render.LAYERS`).
    camera : str, optional
        ``side``, ``front``, ``three-quarter``, ``follow`` or ``orbit``.
    compare : bool
        The original on the left half (beside a character: the clip's skeleton).
    """
    from motionlap.toolkit.edits import load_edits_document
    from motionlap.viewer.render import live_character, parse_show, render_clip

    document = None if edits is None else \
        load_edits_document(edits, motion.skeleton, motion.num_frames)
    live = None if character is None else live_character(character, motion)
    render_clip(motion, document, os.fspath(output), width=width, height=height,
                ghost_every=ghosts, frame=frame, character=live,
                show=parse_show(show, character is not None), camera=camera, compare=compare)
