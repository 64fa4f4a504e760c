"""FBX out, through Blender: a character written as glTF, imported by Blender, exported as FBX.

Blender's FBX exporter is the mature way to write FBX (ufbx reads only), so
``retarget ... -o OUT.fbx`` makes the character's ``.glb`` (every take it had
and the new one, :mod:`motionlap.skinning.rig_write`) and has Blender convert
it (:func:`fbx_bytes`): glTF importer (no bone shapes), the keys snapped to
whole frames at the clip's frame rate, then the FBX exporter (binary FBX
7.4, Y up, -Z forward, no leaf bones, every action baked as a take on every
frame, without key simplification, textures embedded). Blender is found as
``$MOTIONLAP_BLENDER_PYTHON`` (a Python where ``import bpy`` works), this
Python when it has ``bpy``, or ``blender`` on the PATH
(:func:`blender_command`); without any, writing FBX is refused in one line
and everything else works.
"""
from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile

from motionlap.toolkit.errors import MotionlapError

#: A Python with Blender as a module (``pip install bpy``, Python 3.11).
BLENDER_ENV = "MOTIONLAP_BLENDER_PYTHON"
#: Longest a conversion may take (seconds).
BLENDER_SECONDS = 900

_SCRIPT = r'''
import sys
import bpy

glb, out, fps = sys.argv[-3], sys.argv[-2], float(sys.argv[-1])
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = max(round(fps), 1), max(round(fps), 1) / fps
bpy.ops.import_scene.gltf(filepath=glb, disable_bone_shape=True)


def curves(action):
    yield from getattr(action, "fcurves", ())            # Blender 4
    for layer in getattr(action, "layers", ()):          # Blender 5: layered actions
        for strip in layer.strips:
            for bag in strip.channelbags:
                yield from bag.fcurves


for action in bpy.data.actions:     # float32 key times land a hair before their frame
    for curve in curves(action):
        for key in curve.keyframe_points:
            key.co.x = round(key.co.x)
        curve.update()
bpy.ops.export_scene.fbx(
    filepath=out, use_selection=False, object_types={"ARMATURE", "MESH", "EMPTY"},
    add_leaf_bones=False, bake_anim=True, bake_anim_use_all_actions=True,
    bake_anim_use_nla_strips=False, bake_anim_force_startend_keying=True,
    bake_anim_simplify_factor=0.0, path_mode="COPY", embed_textures=True,
    axis_forward="-Z", axis_up="Y")
'''


def blender_command() -> list[str]:
    """How to run a Python script in Blender: ``[..., script]`` then ``--`` and its arguments
    (see the module's text).

    Raises
    ------
    MotionlapError
        No Blender: what to install, in one line.
    """
    python = os.environ.get(BLENDER_ENV)
    if python:
        if not (os.path.isfile(python) and os.access(python, os.X_OK)):
            raise MotionlapError(f"${BLENDER_ENV}={python}: expected a Python executable with "
                                 "Blender as a module (bpy)")
        return [python]
    if importlib.util.find_spec("bpy") is not None:
        return [sys.executable]
    blender = shutil.which("blender")
    if blender:
        return [blender, "-b", "--factory-startup", "--python-exit-code", "1", "--python"]
    raise MotionlapError("writing FBX needs Blender: pip install bpy (Python 3.11), set "
                         f"{BLENDER_ENV}=/path/to/python-with-bpy, or put blender on the PATH "
                         "(write .glb instead)")


def fbx_bytes(glb: bytes, fps: float) -> bytes:
    """A glTF binary as FBX, converted by Blender (see the module's text).

    Parameters
    ----------
    glb : bytes
    fps : float
        The frame rate of the takes (the clip's).

    Returns
    -------
    bytes
        A binary FBX.
    """
    command = blender_command()
    with tempfile.TemporaryDirectory(prefix="motionlap-fbx-") as tmp:
        src, out, script = (os.path.join(tmp, n) for n in ("in.glb", "out.fbx", "convert.py"))
        with open(src, "wb") as fh:
            fh.write(glb)
        with open(script, "w", encoding="utf-8") as fh:
            fh.write(_SCRIPT)
        try:
            done = subprocess.run([*command, script, "--", src, out, repr(float(fps))],
                                  capture_output=True, text=True, timeout=BLENDER_SECONDS)
        except (OSError, subprocess.TimeoutExpired) as e:
            raise MotionlapError(f"Blender could not convert to FBX: {e}") from None
        if done.returncode != 0 or not os.path.isfile(out):
            lines = [ln for ln in (done.stderr + done.stdout).splitlines() if ln.strip()]
            last = lines[-1].strip() if lines else f"exit status {done.returncode}"
            raise MotionlapError(f"Blender could not convert to FBX: {last[:300]}")
        with open(out, "rb") as fh:
            return fh.read()
