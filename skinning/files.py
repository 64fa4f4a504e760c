"""What ``skin`` and ``retarget`` do, as functions: files in, files out (the CLI, batch
and the API call them).

Every output is checked before anything is computed and written atomically,
all after the computation (:func:`motionlap.toolkit.io.write_outputs`).
"""
from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from motionlap.toolkit.bvh import bvh_text, read_bvh
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.io import check_output_folder, check_outputs, load_motion, write_outputs
from motionlap.toolkit.jsonio import dumps
from motionlap.toolkit.skeleton import Motion, Skeleton
from motionlap.toolkit.skeleton_json import read_skeleton_json

from .rig_retarget import retarget_first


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
            + "expected a motion on that skeleton: " + retarget_first("skeleton"), motion_path)
    order = np.array([msk.names.index(n) for n in skeleton.names])
    for j, name in enumerate(skeleton.names):
        p = skeleton.parents[j]
        mp = msk.parents[order[j]]
        if (p < 0) != (mp < 0) or (p >= 0 and msk.names[mp] != skeleton.names[p]):
            raise MotionlapError(f"joint {name!r} has parent "
                                 f"{msk.names[mp] if mp >= 0 else None!r} in the motion but "
                                 f"{skeleton.names[p] if p >= 0 else None!r} in {skeleton_path}"
                                 f": {retarget_first('skeleton')}", motion_path)
    scale = max(skeleton.height(), 1e-12)
    diff = np.linalg.norm(msk.offsets[order][1:] - skeleton.offsets[1:], axis=1)
    if diff.max(initial=0.0) > 1e-3 * scale:
        j = int(np.argmax(diff)) + 1
        raise MotionlapError(
            f"rest offset of {skeleton.names[j]!r} is {msk.offsets[order[j]].round(5).tolist()} "
            f"in the motion but {skeleton.offsets[j].round(5).tolist()} in {skeleton_path}: "
            "expected the skeleton's rest pose and units: " + retarget_first("skeleton"),
            motion_path)
    # the skeleton's own offsets (exact rest); the clip's rotations and root path
    translations = motion.translations[:, order].copy()
    translations[:, 1:] = skeleton.offsets[1:]
    return Motion(skeleton, motion.rotations[:, order], translations, motion.frame_time)


def skin(mesh: str, skeleton: str, motion: str, output: str, method: str = "bbw",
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
                  method: str = "bbw", cache: str | None = None,
                  bind_cache: str | None = None, quiet: bool = False):
    """Bind and deform, write nothing: returns ``([(path, payload)], vertices, faces)``.

    The payloads (the .glb's bytes, the point cache) go to
    :func:`motionlap.toolkit.io.write_outputs` with the command's other outputs, so a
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


def load_target_skeleton(path: str) -> Skeleton:
    """A target rest pose: SKELETON.json, or a BVH's hierarchy (zero rotations)."""
    if path.lower().endswith(".json"):
        return read_skeleton_json(path)[0]
    return load_motion(path).skeleton


def read_joint_map(path: str) -> dict:
    """``--map MAP.json``: ``{"target joint": "source joint", ...}``, checked."""
    from motionlap.toolkit.jsonio import read_json_document

    mapping = read_json_document(path, "a joint map (JSON)")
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
    glb_out = [o for o in outputs if o.lower().endswith((".glb", ".fbx"))]
    other = [o for o in outputs if o not in bvh_out + glb_out]
    if other:
        raise MotionlapError("-o: expected .bvh (one per clip) or .glb or .fbx (one per "
                             "character; .glb per --mesh) files", other[0])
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
        raise MotionlapError(f"give one -o OUT.glb (or OUT.fbx) per character target "
                             f"({sum(rigs)}) and one OUT.glb per --mesh ({len(meshes)})")
    mesh_fbx = [o for o in glb_out[sum(rigs):] if o.lower().endswith(".fbx")]
    if mesh_fbx:
        raise MotionlapError("-o: a --mesh is written as .glb", mesh_fbx[0])
    if any(o.lower().endswith(".fbx") for o in glb_out):
        from .fbx_write import blender_command

        blender_command()       # FBX needs Blender: said before anything is computed
    return per_clip, glb_out[:sum(rigs)], glb_out[sum(rigs):]


def check_heights(source: Motion, scale: float, to_height: float) -> None:
    """Refuse a source whose height times ``scale`` is far from the target's (other units)."""
    if not to_height > 0:
        raise MotionlapError("the target has no height (its rest pose is flat along the "
                             "up axis): expected a standing skeleton")
    ratio = source.skeleton.height() * scale / to_height
    if not 1 / 2.5 < ratio < 2.5:
        raise MotionlapError(
            f"the source is {ratio:.3g} times the target's height at scale {scale:g}: its "
            f"units differ; expected a scale (source units to target units: scale=, --scale) "
            f"near {scale / ratio:.3g}")


@dataclass
class Retargeted:
    """One clip retargeted onto one target (what :func:`retarget_motions` gives per clip).

    Attributes
    ----------
    motion : Motion
        On the target skeleton; on a rigged character, the solved human bones
        with the character's joint names (a BVH of it).
    character : Rig or None
        The rigged character it moves, if the target was one.
    report : dict
        This clip's part of the report (contacts, the character's pairings).
    name : str, optional
        The animation's name in the character's file (default: the file's name).
    """

    motion: Motion
    character: object | None = None
    report: dict = field(default_factory=dict)
    _solve: object | None = None
    _solved_motion: Motion | None = None
    up: str = "+Y"
    name: str | None = None

    def glb_bytes(self, name: str = "motionlap", decompress: bool = False) -> bytes:
        """The character's file (GLB) with this clip as one more animation called ``name``.

        ``decompress``: write meshopt-compressed buffers decoded (for tools without
        EXT_meshopt_compression).
        """
        if self.character is None:
            raise MotionlapError("a clip retargeted onto a skeleton has no character to write "
                                 "as .glb: write it as .bvh, or skin a mesh onto it")
        from .rig_retarget import rig_world_transforms
        from .rig_write import rig_glb_bytes

        world = rig_world_transforms(self.character, self._solve, self._solved_motion, self.up)
        return rig_glb_bytes(self.character, world, self.motion.frame_time, name, decompress)


def retarget_motions(sources: list[Motion], targets: list, scale: float = 1.0,
                     mapping: dict | None = None, up: str = "+Y") -> tuple[list[Retargeted], dict]:
    """Retarget clips onto skeletons or rigged characters, contacts and interactions kept.

    All clips are one take (one 3D+t graph: two people keep their distances).

    Parameters
    ----------
    sources : list of Motion
        The clips, all with the same number of frames.
    targets : list of Skeleton or Rig
        One per clip: a skeleton (its rest pose; the clip's joints paired by
        name, or by ``mapping``) or a rigged character (:func:`motionlap.skinning.rig.load_rig`;
        its human bones found by name and structure).
    scale : float
        Source units to target units (CMU units to metres: 0.056444).
    mapping : dict, optional
        ``{target joint: source joint}``.
    up : str
        Up axis, e.g. ``"+Y"``.

    Returns
    -------
    list of Retargeted, dict
        One per clip, and the report (measures of the whole take).
    """
    if len(targets) != len(sources):
        raise MotionlapError(f"expected one target per clip: {len(sources)} clips, "
                             f"{len(targets)} targets")
    chars, solves = [], []
    for source, to in zip(sources, targets):
        _add_character(chars, solves, source, to, scale, mapping, up)
    return _retargeted(chars, solves, targets, up)


def _add_character(chars: list, solves: list, source: Motion, to, scale: float,
                   mapping: dict | None, up: str) -> None:
    """One clip and its target as a :class:`Character` of the take (and the rig's solve)."""
    from motionlap.toolkit.retarget import Character

    from .rig import Rig

    if isinstance(to, Rig):
        from .rig_retarget import solve_skeleton

        solve = solve_skeleton(to, source.skeleton, mapping, up)
        check_heights(source, scale, solve.skeleton.height(up))
        target, pairs = solve.skeleton, solve.mapping
    elif isinstance(to, Skeleton):
        check_heights(source, scale, to.height())
        solve, target, pairs = None, to, mapping
    else:
        raise MotionlapError(f"expected a Skeleton or a rigged character as the target, "
                             f"got {type(to).__name__}")
    if chars and source.num_frames != chars[0].source.num_frames:
        raise MotionlapError(f"{source.num_frames} frames where the first clip has "
                             f"{chars[0].source.num_frames}: the clips of one take must "
                             "have the same frames")
    chars.append(Character(source, target, scale, pairs))
    solves.append(solve)


def _retargeted(chars: list, solves: list, targets: list, up: str):
    from motionlap.toolkit.retarget import retarget

    result = retarget(chars, up_axis=up)
    out = []
    for i, (to, solve) in enumerate(zip(targets, solves)):
        motion, part = result.motions[i], result.report["characters"][i]
        if solve is None:
            out.append(Retargeted(motion, report=part, up=up))
            continue
        _describe_pairing(to, solve, part)
        out.append(Retargeted(_on_rig_names(motion, to, solve), to, part, solve, motion, up))
    return out, result.report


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
        ``asf=``, ``animation=`` for reading the clips (:data:`motionlap.toolkit.io.CLIP_OPTIONS`).
    """
    from motionlap.toolkit.io import split_fragment

    meshes = list(meshes or [])
    options = dict(clip_options or {})
    if len(targets) != len(clips):
        raise MotionlapError(f"give one --to per clip: {len(clips)} clips, {len(targets)} --to")
    bvh_out, rig_glbs, mesh_glbs = _retarget_outputs(
        clips, targets, outputs, meshes, report,
        list(clips) + list(targets) + meshes + [mapping, options.get("asf")])
    joint_map = read_joint_map(mapping) if mapping else None
    chars, solves, loaded = [], [], []
    for clip, to in zip(clips, targets):
        try:
            loaded.append(load_target(to))
            source = load_motion(clip, **options)
            _add_character(chars, solves, source, loaded[-1], scale, joint_map, up)
        except MotionlapError as e:
            raise _naming(e, clip, to, mapping) from None
    done, result = _retargeted(chars, solves, loaded, up)
    written = []
    glbs = iter(rig_glbs)
    for i, (clip, r) in enumerate(zip(clips, done)):
        if r.character is not None:
            path, fragment = split_fragment(clip)
            out = next(glbs)
            to_fbx = out.lower().endswith(".fbx")
            # Blender's glTF importer decodes no meshopt or Draco: geometry written plain
            payload = r.glb_bytes(fragment or Path(path).stem, decompress or to_fbx)
            if to_fbx:
                from .fbx_write import fbx_bytes

                payload = fbx_bytes(payload, 1.0 / r.motion.frame_time)
            written.append((out, payload))
        if bvh_out[i]:
            written.append((bvh_out[i], bvh_text(r.motion)))
    skeleton_targets = [(to, bvh_out[i], done[i].motion) for i, to in enumerate(targets)
                        if done[i].character is None]
    for mesh, glb, (to, bvh, motion) in zip(meshes, mesh_glbs, skeleton_targets):
        # the retargeted BVH is on the target skeleton: skin it like `motionlap skin` (the
        # clip as written, read back from its text), before anything is written
        text = bvh_text(motion)
        payloads, _, _ = skin_payloads(mesh, to, read_bvh(bvh, text=text), bvh, glb,
                                       method=method, quiet=quiet)
        written += payloads
    if report:
        written.append((report, dumps(result)))
    write_outputs(written)
    return result


def _naming(e: MotionlapError, clip: str, target: str, mapping: str | None) -> MotionlapError:
    """``e`` naming the file to fix when it names none: the map, the clip (other units, other
    frames), else the target."""
    if e.path is not None:
        return e
    if mapping and e.message.startswith("joint map"):
        return MotionlapError(e.message, mapping)
    if "units differ" in e.message or "frames where the first clip" in e.message:
        return MotionlapError(e.message, clip)
    return MotionlapError(e.message, target)


def load_target(path: str):
    """A retargeting target read from its file: a rigged character (:class:`Rig`) or a
    skeleton (:func:`load_target_skeleton`)."""
    if is_rig(path):
        from .rig import load_rig

        return load_rig(path)
    return load_target_skeleton(path)


def _describe_pairing(rig, solve, char_report: dict) -> None:
    """The character's pairings into its part of the report."""
    from .rig_info import character_summary

    char_report["character"] = character_summary(rig)
    char_report["character"]["paired"] = {r: s for r, s, _ in solve.pairs}
    # the contacts are measured on the human bones: which rig joint each one is
    char_report["character"]["contact_joints"] = {
        solve.skeleton.names[k]: rig.names[j] for k, j in enumerate(solve.rig_joints)
        if solve.skeleton.names[k] in char_report.get("contacts", {})}


def _on_rig_names(motion: Motion, rig, solve) -> Motion:
    """A motion on the solve skeleton with the rig's joint names (spaces: underscores)."""
    sk = motion.skeleton
    names = [rig.names[j].replace(" ", "_") for j in solve.rig_joints]
    seen = set()
    for k, n in enumerate(names):
        names[k] = n if n not in seen else f"{n}_{k}"
        seen.add(names[k])
    renamed = Skeleton(names, sk.parents, sk.offsets, list(sk.channels), sk.end_site)
    return Motion(renamed, motion.rotations, motion.translations, motion.frame_time)
