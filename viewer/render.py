"""Offscreen pictures of a clip and its edit (Open3D's OffscreenRenderer, no display).

The PNG is the paper's Fig. 2/3 picture: ghost skeletons of the original
motion (grey) and of the edited one (green) along the chunk, the control
points (fixed blue, moving red) and the highlighted frame drawn strong. The
MP4 plays the edited clip with the original beside it, ghosts and
trajectories fixed in the background. Both show what the edit keeps, as the
window does (:mod:`motionlap.viewer.drawing`): the ground grid, the feet's contact
frames on their trajectories (the held ones magenta) and the objects.
"""
from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field

import numpy as np

from motionlap.toolkit.atomic import atomic_path
from motionlap.toolkit.errors import MotionlapError

from . import drawing
from . import scene as sc
from ._open3d import NativeLog, import_open3d


class _Drawer:
    def __init__(self, width, height, verbose=False):
        o3d = import_open3d(window=False)
        self.o3d = o3d
        R = o3d.visualization.rendering
        with NativeLog(o3d, verbose):
            self.renderer = R.OffscreenRenderer(width, height)
        self.scene = self.renderer.scene
        self.scene.set_background([1.0, 1.0, 1.0, 1.0])
        self.scene.view.set_post_processing(False)
        line, unlit = drawing.line_material, drawing.unlit_material
        self.mats = {"ghost": line(R, 1.5), "current": line(R, 5.0), "traj": line(R, 1.0),
                     "points": unlit(R, 12.0), "joints": unlit(R, 7.0), "ground": line(R, 1.0),
                     "contacts": unlit(R, 5.0), "kept": unlit(R, 7.0), "edges": line(R, 2.5),
                     "solid": unlit(R, 1.0)}
        self._character = None    # [(name, part indices, tint)] once made
        self._updates = []        # the last vertex update, alive until it is drawn

    def _replace(self, name, geometry, mat):
        if self.scene.has_geometry(name):
            self.scene.remove_geometry(name)
        if geometry is not None:
            self.scene.add_geometry(name, geometry, self.mats[mat])

    def lines(self, name, points, lines, color, mat):
        self._replace(name, drawing.line_set(self.o3d, points, lines, color), mat)

    def points(self, name, points, colors, mat="points"):
        self._replace(name, drawing.point_cloud(self.o3d, points, colors) if len(points) else None,
                      mat)

    def world(self, solved, vertices, joint_vertex, height):
        """The ground, the contact frames (held ones highlighted) and the objects."""
        o3d, (a, b) = self.o3d, solved.chunk
        self._replace("ground", drawing.ground_set(o3d, vertices[a:b + 1].reshape(-1, 3),
                                                   solved.ground, height), "ground")
        controls = np.array([p for p, _ in solved.controls]).reshape(-1, 3)
        free, kept = drawing.contact_clouds(o3d, vertices, solved.contacts, solved.planted,
                                            joint_vertex, solved.chunk, controls, height)
        self._replace("contacts", free, "contacts")
        self._replace("kept", kept, "kept")
        for name, geometry, kind in drawing.world_objects(o3d, solved.objects, height):
            self._replace(name, geometry, kind)

    def character(self, live, positions, frame):
        """A rigged character (:class:`motionlap.skinning.rig_live.LiveRig`) posed by ``positions``
        (J, 3) of clip frame ``frame``: made once, then only its vertices rewritten (as the
        window does, :meth:`motionlap.viewer.app.EditorWindow._draw_character`)."""
        o3d = self.o3d
        R = o3d.visualization.rendering
        verts, normals = live.deform(positions, frame=frame, normals=True)
        view, _ = self.camera_matrices()
        if self._character is None:
            made = drawing.character_geometries(o3d, R, live.parts(), verts, normals, view)
            for name, geometry, material, _, _ in made:
                self.scene.add_geometry(name, geometry, material)
                self.scene.scene.set_geometry_culling(name, False)
            self._character = [(name, group, tint) for name, _, _, group, tint in made]
            return
        # Filament reads an update's arrays when it draws: they stay alive until the next one
        self._updates = drawing.character_updates(o3d, self._character, verts, normals, view)
        for name, update in self._updates:
            self.scene.scene.update_geometry(name, update, R.Scene.UPDATE_POINTS_FLAG
                                             | R.Scene.UPDATE_COLORS_FLAG)

    def camera(self, vertices, height, fov=40.0, extra=None):
        """Look at the chunk from its side, a little above (``extra``: (n, 3) points that
        must be in view too, a character's surface)."""
        points = vertices.reshape(-1, 3) if extra is None else \
            np.concatenate([vertices.reshape(-1, 3), extra])
        lo, hi = points.min(0), points.max(0)
        center = 0.5 * (lo + hi)
        _, side = sc.side_view(vertices)
        extent = max(np.linalg.norm(hi - lo), height)
        dist = 0.5 * extent / np.tan(np.radians(fov) / 2) * 0.75
        eye = center + dist * (side + np.array([0.0, 0.35, 0.0]))
        self.renderer.setup_camera(fov, center, eye, [0.0, 1.0, 0.0])

    def image(self) -> np.ndarray:
        """The picture: (height, width, 3) uint8."""
        return np.asarray(self.renderer.render_to_image())

    def depth(self) -> np.ndarray:
        """The depth buffer: (height, width) float in [0, 1] (1: nothing drawn there);
        ``2 * depth - 1`` is the NDC depth :func:`motionlap.viewer.scene.unproject` takes."""
        return np.asarray(self.renderer.render_to_depth_image())

    def camera_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """The camera's view and projection matrices (4, 4) (OpenGL conventions)."""
        cam = self.scene.camera
        return np.asarray(cam.get_view_matrix()), np.asarray(cam.get_projection_matrix())


@dataclass
class _Solved:
    """An edit solved for a picture: the clip before and after, and what the edit kept."""

    original: np.ndarray            # (F, J, 3)
    edited: np.ndarray              # (F, J, 3)
    chunk: tuple[int, int]
    controls: list                  # (position (3,), moving) per control vertex
    ground: float | None            # the ground kept (the clip's floor without an edit)
    contacts: object                # motionlap.toolkit.contacts.Contacts
    planted: list = field(default_factory=list)
    objects: dict = field(default_factory=dict)


def _solve(motion, edits) -> _Solved:
    from motionlap.toolkit.contacts import detect_contacts, floor_height
    from motionlap.toolkit.edits import apply_edits, parse_edits

    if edits is None:
        # the clip alone: its floor (an edit's default ground) and its contacts, none held
        P = motion.positions()
        return _Solved(P, P, (0, motion.num_frames - 1), [], floor_height(P),
                       detect_contacts(P, motion.skeleton, motion.frame_time))
    spec = parse_edits(edits, motion.skeleton, motion.num_frames)
    out = apply_edits(motion, spec)
    ed = out.editor
    V = out.result.vertices.reshape(-1, 3)
    req = np.linalg.norm(out.requested, axis=1) if len(out.requested) else np.zeros(0)
    controls = [(V[v], bool(r > 1e-9 * ed.height)) for v, r in zip(out.control_vertices, req)]
    return _Solved(out.original, out.positions, out.chunk, controls, out.ground, out.contacts,
                   out.planted, spec.objects)


class ChunkPicture:
    """The original and edited chunk drawn offscreen: ghosts, paths, control points and
    what the edit kept (ground, contacts, objects) fixed, the skeletons of one frame drawn
    strong (:meth:`show_frame`).

    ``solved`` holds the edit (positions, the ground, the contacts and planted
    runs, the objects); ``drawer.image()``, ``drawer.depth()`` and
    ``drawer.camera_matrices()`` give the picture, its depth and its camera,
    to find on it where a world point was drawn (:func:`motionlap.viewer.scene.project`).
    """

    def __init__(self, motion, edits, width, height, ghost_every, verbose=False,
                 character=None):
        from motionlap.toolkit.graph import skeleton_graph

        solved = _solve(motion, edits)
        self.solved = solved
        self.character = character
        g = skeleton_graph(motion.skeleton, solved.original)
        self.motion, self.chunk, self.bones = motion, solved.chunk, g.bones
        self.size = (width, height)
        self.V0, self.V1 = solved.original[:, g.vertex_joint], solved.edited[:, g.vertex_joint]
        self.drawer = _Drawer(width, height, verbose)
        self._draw_background(ghost_every, solved.controls)
        self.drawer.world(solved, self.V1, g.joint_vertex, motion.skeleton.height())

    def _draw_background(self, ghost_every, controls):
        d, (a, b), V0, V1, bones = self.drawer, self.chunk, self.V0, self.V1, self.bones
        ghosts = sc.ghost_frames(a, b, ghost_every)
        d.lines("orig_ghosts", *sc.skeleton_lines(V0[ghosts], bones), sc.ORIGINAL_GHOST, "ghost")
        d.lines("edit_ghosts", *sc.skeleton_lines(V1[ghosts], bones), sc.EDITED_GHOST, "ghost")
        d.lines("orig_traj", *sc.trajectory_lines(V0[a:b + 1]), sc.ORIGINAL_GHOST, "traj")
        d.lines("edit_traj", *sc.trajectory_lines(V1[a:b + 1]), sc.TRAJECTORY, "traj")
        if controls:
            d.points("controls", np.array([p for p, _ in controls]),
                     np.array([sc.MOVING if m else sc.FIXED for _, m in controls]))
        body = None
        if self.character is not None:   # its surface reaches past the joints (a head)
            mid = (a + b) // 2
            body = np.concatenate(self.character.deform(self.solved.edited[mid], frame=mid))
        d.camera(np.concatenate([V0[a:b + 1], V1[a:b + 1]], axis=1), self.motion.skeleton.height(),
                 extra=body)

    def show_frame(self, f):
        d, V0, V1, bones = self.drawer, self.V0, self.V1, self.bones
        d.lines("orig_current", *sc.skeleton_lines(V0[f:f + 1], bones), sc.ORIGINAL, "current")
        d.lines("edit_current", *sc.skeleton_lines(V1[f:f + 1], bones), sc.EDITED, "current")
        d.points("joints", V1[f], sc.EDITED, "joints")
        if self.character is not None:
            d.character(self.character, self.solved.edited[f], f)

    def write_png(self, output, frame=None):
        """The middle of the chunk (or ``frame``) drawn strong."""
        a, b = self.chunk
        self.show_frame((a + b) // 2 if frame is None
                        else int(np.clip(frame, 0, self.motion.num_frames - 1)))
        img = self.drawer.image()
        o3d = self.drawer.o3d
        with atomic_path(output) as tmp:
            o3d.io.write_image(tmp, o3d.geometry.Image(np.ascontiguousarray(img)))

    def write_mp4(self, output):
        """The chunk played in real time, every ``round(fps / 30)``-th frame (30 frames/s
        of a 120 Hz clip)."""
        from motionlap.toolkit.errors import optional_import

        imageio_ffmpeg = optional_import("imageio_ffmpeg", "MP4 output")
        a, b = self.chunk
        fps = 1.0 / self.motion.frame_time
        step = max(int(round(fps / 30.0)), 1)
        with atomic_path(output) as tmp:
            writer = imageio_ffmpeg.write_frames(tmp, self.size, fps=fps / step,
                                                 macro_block_size=1, quality=7)
            writer.send(None)
            try:
                frames = range(a, b + 1, step)
                for i, f in enumerate(frames):
                    self.show_frame(f)
                    writer.send(np.ascontiguousarray(self.drawer.image()))
                    if i % 20 == 0 or i == len(frames) - 1:
                        print(f"render: frame {i + 1}/{len(frames)}", file=sys.stderr, flush=True)
            finally:
                writer.close()


def render_clip(motion, edits, output: str, width: int = 1280, height: int = 720,
                ghost_every: int = 15, frame: int | None = None, verbose: bool = False,
                character=None) -> None:
    """Render a before/after PNG, or an MP4 of the edited clip, atomically.

    Parameters
    ----------
    motion : Motion
    edits : dict or None
        An EDITS.json document; without one the clip is drawn alone.
    output : str
        ``.png`` or ``.mp4``.
    width, height : int
    ghost_every : int
    frame : int, optional
        PNG: the frame drawn strong (default: the middle of the chunk).
    verbose : bool
        Let Open3D and Filament print their start-up log
        (:class:`motionlap.viewer._open3d.NativeLog`).
    character : motionlap.skinning.rig_live.LiveRig, optional
        A rigged character on the clip's joints, drawn textured at the frames shown.
    """
    sc.check_size(width, height)
    sc.check_ghosts(ghost_every)
    if frame is not None and not 0 <= frame < motion.num_frames:
        raise MotionlapError(f"frame (--frame): {frame} is out of range: the clip has frames "
                             f"0..{motion.num_frames - 1}")
    picture = ChunkPicture(motion, edits, width, height, ghost_every, verbose, character)
    if os.path.splitext(output)[1].lower() == ".png":
        picture.write_png(output, frame)
    else:
        picture.write_mp4(output)


def render_file(clip: str, output: str, edits: str | None = None, width: int = 1280,
                height: int = 720, ghosts: int = 15, frame: int | None = None,
                scale: float = 1.0, verbose: bool = False, character: str | None = None,
                **options) -> None:
    """``motionlap render`` as a function: a before/after PNG or an MP4 of a clip's edit.

    ``character``: a rigged glTF character on the clip's joints, drawn textured.
    ``options``: the clip options (``asf=``, ``animation=``:
    :data:`motionlap.toolkit.io.CLIP_OPTIONS`).
    """
    from motionlap.toolkit.edits import load_edits_document
    from motionlap.toolkit.io import check_outputs, load_motion

    check_outputs([(output, "-o")], [clip, edits, character, options.get("asf")])
    ext = os.path.splitext(output)[1].lower()
    if ext not in (".png", ".mp4"):
        raise MotionlapError("expected an output ending in .png or .mp4", output)
    motion = load_motion(clip, scale, **options)
    document = load_edits_document(edits, motion.skeleton, motion.num_frames) if edits else None
    live = live_character(character, motion) if character else None
    render_clip(motion, document, output, width=width, height=height, ghost_every=ghosts,
                frame=frame, verbose=verbose, character=live)


def live_character(path: str | os.PathLike, motion):
    """The rigged character at ``path`` on the clip's joints, its textures decoded for
    drawing (:class:`motionlap.skinning.rig_live.LiveRig`): what ``render``, ``view`` and
    :func:`motionlap.render` draw with ``character``."""
    from motionlap.skinning.rig_live import LiveRig

    from .drawing import decode_image

    return LiveRig(os.fspath(path), motion.skeleton, motion, decode=decode_image)
