"""Offscreen pictures of a clip and its edit (Open3D's OffscreenRenderer, no display).

Without a character the picture is the paper's Fig. 2/3: ghost skeletons of
the original motion (grey) and of the edited one (green) along the chunk,
the trajectories, the control points (fixed blue, moving red), the frame
drawn strong, and what the edit keeps as the window shows it
(:mod:`motionlap.viewer.drawing`): the ground grid, the feet's contact frames
(the held ones magenta), the objects. With a character it is the character on
a shaded ground, framed and followed. ``show`` picks the layers
(:data:`LAYERS`), ``camera`` the view (:data:`motionlap.viewer.scene.CAMERAS`),
``compare`` puts the original (or the clip's skeleton beside its character)
left of the edit. A picture is a PNG, a video an MP4 or a GIF (the chunk in
real time), or a folder of PNGs (a frame each).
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

#: The layers a picture can show (``--show``).
LAYERS = ("character", "mesh", "skeleton", "original", "trajectories", "ghosts", "ground",
          "contacts", "objects")
#: What is shown unless ``show`` says: the character on its ground, or the 3D+t graph.
DEFAULT_SHOW = {True: ("character", "ground"),
                False: ("skeleton", "original", "trajectories", "ghosts", "ground",
                        "contacts", "objects")}
#: The camera's vertical field of view (degrees).
FOV = 40.0
#: The follow camera keeps the body's largest extent this fraction of the picture's height.
FOLLOW_FILL = 0.7
#: Video outputs, and a folder of PNGs (``-o FRAMES/``).
VIDEO_EXTENSIONS = (".mp4", ".gif")


class _Drawer:
    def __init__(self, width, height, verbose=False):
        o3d = import_open3d(window=False)
        self.o3d = o3d
        R = o3d.visualization.rendering
        with NativeLog(o3d, verbose):
            self.renderer = R.OffscreenRenderer(width, height)
        self.scene = self.renderer.scene
        self.scene.set_background([1.0, 1.0, 1.0, 1.0])
        drawing.fast_view(self.scene, R)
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

    def world(self, solved, vertices, joint_vertex, height, solid_ground=False):
        """The ground (a grid; ``solid_ground``: on checkered cells), the contact frames
        (held ones highlighted) and the objects."""
        o3d, (a, b) = self.o3d, solved.chunk
        chunk = vertices[a:b + 1].reshape(-1, 3)
        self._replace("ground", drawing.ground_set(o3d, chunk, solved.ground, height), "ground")
        if solid_ground:
            self._replace("ground_plane", drawing.ground_plane(o3d, chunk, solved.ground,
                                                               height), "solid")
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

    def look(self, center, eye, fov=FOV):
        self.renderer.setup_camera(fov, np.asarray(center, float), np.asarray(eye, float),
                                   [0.0, 1.0, 0.0])

    def show(self, names, on: bool):
        for name in names:
            if self.scene.has_geometry(name):
                self.scene.show_geometry(name, on)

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


def parse_show(text: str | None, character: bool) -> tuple[str, ...]:
    """``--show a,b,...`` checked against :data:`LAYERS` (None: :data:`DEFAULT_SHOW`)."""
    if text is None:
        return DEFAULT_SHOW[character]
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    bad = [n for n in names if n not in LAYERS]
    if bad or not names:
        raise MotionlapError(f"--show: expected layers from {', '.join(LAYERS)} (comma "
                             f"separated), found {bad[0] if bad else repr(text)}")
    if not character and {"character", "mesh"} & set(names):
        raise MotionlapError("--show character needs --character CHARACTER.glb")
    return names


def check_camera(camera: str) -> None:
    if camera not in sc.CAMERAS:
        raise MotionlapError(f"--camera: expected one of {', '.join(sc.CAMERAS)}, "
                             f"found {camera!r}")


class ChunkPicture:
    """The original and edited chunk drawn offscreen: the layers asked for (:data:`LAYERS`),
    the skeletons and the character of one frame drawn strong (:meth:`show_frame`).

    ``solved`` holds the edit (positions, the ground, the contacts and planted
    runs, the objects); ``drawer.image()``, ``drawer.depth()`` and
    ``drawer.camera_matrices()`` give the picture, its depth and its camera,
    to find on it where a world point was drawn (:func:`motionlap.viewer.scene.project`).
    :meth:`image` is the frame's whole picture (both halves with ``compare``).
    """

    def __init__(self, motion, edits, width, height, ghost_every, verbose=False,
                 character=None, show=None, camera=None, compare=False, video=False):
        from motionlap.toolkit.graph import skeleton_graph

        solved = _solve(motion, edits)
        self.solved = solved
        self.character = character
        self.show_layers = set(show or DEFAULT_SHOW[character is not None])
        if character is None:
            self.show_layers -= {"character", "mesh"}
        self.camera_kind = camera or ("side" if character is None else
                                      "follow" if video else "three-quarter")
        check_camera(self.camera_kind)
        self.compare, self.video = bool(compare), bool(video)
        g = skeleton_graph(motion.skeleton, solved.original)
        self.motion, self.chunk, self.bones = motion, solved.chunk, g.bones
        self.size = (width, height)
        self.V0, self.V1 = solved.original[:, g.vertex_joint], solved.edited[:, g.vertex_joint]
        self.height = motion.skeleton.height()
        half = (max(width // 2, sc.MIN_SIZE), height) if self.compare else (width, height)
        self.drawer = _Drawer(*half, verbose)
        self._draw_background(ghost_every, solved.controls)
        self.drawer.world(solved, self.V1, g.joint_vertex, self.height,
                          solid_ground=character is not None)
        self._object_names = [n for n, _, _ in drawing.world_objects(
            self.drawer.o3d, solved.objects, self.height)]
        self._frame_camera()

    # ---------------------------------------------------------------- layers
    def _names(self, side: str) -> dict[str, bool]:
        """Every drawn geometry's name and whether it shows on ``side``: "edited" (the
        picture, or a comparison's right half) or "original" (its left half: the
        original's skeleton, ghosts and trajectories, no character)."""
        shown = self.show_layers
        world = {"ground": "ground" in shown, "ground_plane": "ground" in shown,
                 "contacts": "contacts" in shown, "kept": "contacts" in shown,
                 **{name: "objects" in shown for name in self._object_names}}
        if side == "original":
            names = {"orig_ghosts": "ghosts" in shown, "orig_traj": "trajectories" in shown,
                     "orig_current": True}
            names.update(dict.fromkeys(("edit_ghosts", "edit_traj", "edit_current", "joints",
                                        "controls"), False))
            body = False
        else:
            beside = "original" in shown and not self.compare
            skeleton = "skeleton" in shown
            names = {"orig_ghosts": beside and "ghosts" in shown,
                     "orig_traj": beside and "trajectories" in shown, "orig_current": beside,
                     "edit_ghosts": "ghosts" in shown, "edit_traj": "trajectories" in shown,
                     "edit_current": skeleton, "joints": skeleton, "controls": skeleton}
            body = bool({"character", "mesh"} & shown)
        names.update({name: body for name, _, _ in self.drawer._character or []})
        names.update(world)
        return names

    def _apply(self, side: str) -> None:
        for name, on in self._names(side).items():
            self.drawer.show([name], on)

    def _draw_background(self, ghost_every, controls):
        d, (a, b), V0, V1, bones = self.drawer, self.chunk, self.V0, self.V1, self.bones
        if ghost_every > 0:
            ghosts = sc.ghost_frames(a, b, ghost_every)
            d.lines("orig_ghosts", *sc.skeleton_lines(V0[ghosts], bones), sc.ORIGINAL_GHOST,
                    "ghost")
            d.lines("edit_ghosts", *sc.skeleton_lines(V1[ghosts], bones), sc.EDITED_GHOST,
                    "ghost")
        d.lines("orig_traj", *sc.trajectory_lines(V0[a:b + 1]), sc.ORIGINAL_GHOST, "traj")
        d.lines("edit_traj", *sc.trajectory_lines(V1[a:b + 1]), sc.TRAJECTORY, "traj")
        if controls:
            d.points("controls", np.array([p for p, _ in controls]),
                     np.array([sc.MOVING if m else sc.FIXED for _, m in controls]))

    # ---------------------------------------------------------------- camera
    def _body(self, f) -> np.ndarray:
        """What must be in view at frame ``f``: the character's surface, else the joints."""
        if self.character is not None and {"character", "mesh"} & self.show_layers:
            return np.concatenate(self.character.deform(self.solved.edited[f], frame=f))
        return np.concatenate([self.V1[f], self.V0[f]])

    def _frame_camera(self):
        """The camera's framing: what it looks at and from how far (fixed for the still
        cameras, a smoothed track of the root for ``follow``)."""
        (a, b), kind = self.chunk, self.camera_kind
        aspect = self._aspect()
        heading, _ = sc.side_view(self.V1[a:b + 1])
        self.heading = heading
        if kind == "follow":
            # the largest the body gets over the chunk sets the distance (the character
            # keeps its size), a few sampled frames
            frames = np.unique(np.linspace(a, b, min(b - a + 1, 9)).astype(int))
            bodies = [self._body(f) for f in frames]
            self.distance = self._body_distance(max(np.ptp(x, axis=0).max() for x in bodies))
            mid = np.array([0.5 * (x.min(axis=0) + x.max(axis=0)) for x in bodies])
            self.lift = float(np.median(mid[:, 1] - self.V1[frames, 0, 1]))
            self.track = sc.follow_track(self.V1[:, 0], self.motion.frame_time)
            return
        points = np.concatenate([self.V0[a:b + 1].reshape(-1, 3), self.V1[a:b + 1].reshape(-1, 3)])
        if self.character is not None and {"character", "mesh"} & self.show_layers:
            mid = (a + b) // 2
            points = np.concatenate([points, self._body(mid)])
        self.center, self.distance = sc.framing_distance(points, FOV, aspect, fill=0.9)

    def _aspect(self) -> float:
        """Width over height of what one render draws (half the picture with ``compare``)."""
        return self.size[0] / (2 if self.compare else 1) / self.size[1]

    def _body_distance(self, extent: float) -> float:
        """How far the camera stands for a body ``extent`` across to fill
        :data:`FOLLOW_FILL` of the picture's narrower side."""
        half = np.tan(np.radians(FOV) / 2)
        return extent / (2 * min(half, half * self._aspect()) * FOLLOW_FILL)

    def _place_camera(self, f):
        a, b = self.chunk
        if self.camera_kind == "follow":
            center = self.track[f].copy()
            center[1] += self.lift
            direction = sc.camera_direction("follow", self.heading)
        elif not self.video and self.character is not None and \
                {"character", "mesh"} & self.show_layers:
            # a picture of a character: the character, framed, from where the camera says
            body = self._body(f)
            center = 0.5 * (body.min(axis=0) + body.max(axis=0))
            distance = self._body_distance(np.ptp(body, axis=0).max())
            self.drawer.look(center, center + distance * sc.camera_direction(
                self.camera_kind, self.heading))
            return
        else:
            center = self.center
            turn = (f - a) / max(b - a + 1, 1)
            direction = sc.camera_direction(self.camera_kind, self.heading, turn)
        self.drawer.look(center, center + self.distance * direction)

    # ---------------------------------------------------------------- frames
    def show_frame(self, f):
        d, V0, V1, bones = self.drawer, self.V0, self.V1, self.bones
        d.lines("orig_current", *sc.skeleton_lines(V0[f:f + 1], bones), sc.ORIGINAL, "current")
        d.lines("edit_current", *sc.skeleton_lines(V1[f:f + 1], bones), sc.EDITED, "current")
        d.points("joints", V1[f], sc.EDITED, "joints")
        self._place_camera(f)
        if self.character is not None and {"character", "mesh"} & self.show_layers:
            d.character(self.character, self.solved.edited[f], f)
        self._apply("edited")

    def image(self, f) -> np.ndarray:
        """Frame ``f`` drawn: (height, width, 3) uint8 (``compare``: the original left)."""
        self.show_frame(f)
        right = self.drawer.image()
        if not self.compare:
            return right
        self._apply("original")
        left = self.drawer.image()
        self._apply("edited")
        picture = np.full((self.size[1], self.size[0], 3), 255, np.uint8)
        w = left.shape[1]
        picture[:, :w] = left
        picture[:, w:w + right.shape[1]] = right[:, :self.size[0] - w]
        return picture

    def video_frames(self):
        """The chunk's frames a video plays: every ``round(fps / 30)``-th (30 frames/s of a
        120 Hz clip), and the video's frame rate."""
        a, b = self.chunk
        fps = 1.0 / self.motion.frame_time
        step = max(int(round(fps / 30.0)), 1)
        return list(range(a, b + 1, step)), fps / step

    def write_png(self, output, frame=None):
        """The middle of the chunk (or ``frame``) drawn strong."""
        a, b = self.chunk
        f = (a + b) // 2 if frame is None else int(np.clip(frame, 0, self.motion.num_frames - 1))
        with atomic_path(output) as tmp:
            _write_png(self.drawer.o3d, tmp, self.image(f))

    def write_video(self, output):
        """The chunk in real time: an MP4 (imageio-ffmpeg), a GIF (Pillow), or a folder of
        PNGs (``frame_00000.png``...), written whole or not at all."""
        from motionlap.toolkit.errors import optional_import

        frames, rate = self.video_frames()
        ext = os.path.splitext(output)[1].lower()
        with _progress(len(frames), output) as bar:
            def pictures():
                for f in frames:
                    yield self.image(f)
                    bar.update(1)
            if ext == ".mp4":
                imageio_ffmpeg = optional_import("imageio_ffmpeg", "MP4 output")
                with atomic_path(output) as tmp:
                    writer = imageio_ffmpeg.write_frames(tmp, self.size, fps=rate,
                                                         macro_block_size=1, quality=7)
                    writer.send(None)
                    try:
                        for img in pictures():
                            writer.send(np.ascontiguousarray(img))
                    finally:
                        writer.close()
            elif ext == ".gif":
                Image = optional_import("PIL.Image", "GIF output")
                images = [Image.fromarray(img).quantize(colors=255) for img in pictures()]
                with atomic_path(output) as tmp:
                    images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                                   duration=int(round(1000.0 / rate)), loop=0)
            else:
                _write_sequence(self.drawer.o3d, output, pictures())


def _write_png(o3d, path, img) -> None:
    o3d.io.write_image(path, o3d.geometry.Image(np.ascontiguousarray(img)))


def _write_sequence(o3d, folder: str, pictures) -> None:
    """PNGs ``frame_00000.png``... into ``folder``: made beside it and renamed there once
    every frame is written (a folder already there is refused before any work)."""
    import shutil
    import tempfile

    parent = os.path.dirname(os.path.abspath(folder)) or "."
    tmp = tempfile.mkdtemp(prefix=".frames-", dir=parent)
    try:
        for i, img in enumerate(pictures):
            _write_png(o3d, os.path.join(tmp, f"frame_{i:05d}.png"), img)
        os.replace(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


class _progress:
    """A progress bar on stderr (tqdm when it is installed, else a line every 20 frames)."""

    def __init__(self, total: int, output: str):
        self.total, self.output, self.done, self.bar = total, output, 0, None

    def __enter__(self):
        try:
            from tqdm import tqdm
        except ImportError:
            return self
        self.bar = tqdm(total=self.total, unit="frame", desc="render", file=sys.stderr)
        return self

    def update(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        elif self.done % 20 == 0 or self.done == self.total:
            print(f"render: frame {self.done}/{self.total}", file=sys.stderr, flush=True)

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.close()
        return False


def render_clip(motion, edits, output: str, width: int = 1280, height: int = 720,
                ghost_every: int = 15, frame: int | None = None, verbose: bool = False,
                character=None, show=None, camera: str | None = None,
                compare: bool = False) -> None:
    """Render a picture (PNG) or a video (MP4, GIF, a folder of PNGs) of a clip's edit,
    atomically.

    Parameters
    ----------
    motion : Motion
    edits : dict or None
        An EDITS.json document; without one the clip is drawn alone.
    output : str
        ``.png``, ``.mp4``, ``.gif``, or a folder (``FRAMES/``: a PNG a frame).
    width, height : int
    ghost_every : int
        A ghost skeleton every this many frames (0: none).
    frame : int, optional
        PNG: the frame drawn strong (default: the middle of the chunk).
    verbose : bool
        Let Open3D and Filament print their start-up log
        (:class:`motionlap.viewer._open3d.NativeLog`).
    character : motionlap.skinning.rig_live.LiveRig, optional
        A rigged character on the clip's joints, drawn textured at the frames shown.
    show : iterable of str, optional
        The layers (:data:`LAYERS`; default :data:`DEFAULT_SHOW`).
    camera : str, optional
        :data:`motionlap.viewer.scene.CAMERAS` (default: ``side``; with a character,
        ``follow`` for a video and ``three-quarter`` for a picture).
    compare : bool
        The original (or the clip's skeleton beside its character) on the left half.
    """
    sc.check_size(width, height)
    sc.check_ghosts(ghost_every)
    if camera is not None:
        check_camera(camera)
    if frame is not None and not 0 <= frame < motion.num_frames:
        raise MotionlapError(f"frame (--frame): {frame} is out of range: the clip has frames "
                             f"0..{motion.num_frames - 1}")
    kind = output_kind(output)
    picture = ChunkPicture(motion, edits, width, height, ghost_every, verbose, character,
                           show, camera, compare, video=kind != ".png")
    if kind == ".png":
        picture.write_png(output, frame)
    else:
        picture.write_video(output)


def output_kind(output: str) -> str:
    """``.png``, ``.mp4``, ``.gif``, or ``"frames"`` (a folder: ends with a slash or has no
    extension, and is not there yet)."""
    ext = os.path.splitext(output.rstrip("/" + os.sep))[1].lower()
    if output.endswith(("/", os.sep)) or not ext:
        if os.path.exists(output):
            raise MotionlapError("a folder of frames must not be there yet (remove it or "
                                 "name another)", output)
        return "frames"
    if ext not in (".png", *VIDEO_EXTENSIONS):
        raise MotionlapError("expected an output ending in .png, .mp4 or .gif, or a folder "
                             "FRAMES/ (a PNG a frame)", output)
    return ext


def render_file(clip: str, output: str, edits: str | None = None, width: int = 1280,
                height: int = 720, ghosts: int = 15, frame: int | None = None,
                scale: float = 1.0, verbose: bool = False, character: str | None = None,
                show: str | None = None, camera: str | None = None, compare: bool = False,
                **options) -> None:
    """``motionlap render`` as a function: a picture or a video of a clip's edit.

    ``character``: a rigged glTF or FBX character on the clip's joints, drawn textured;
    ``show``: ``"character,ground"``...; ``camera``, ``compare``: as :func:`render_clip`.
    ``options``: the clip options (``asf=``, ``animation=``:
    :data:`motionlap.toolkit.io.CLIP_OPTIONS`).
    """
    from motionlap.toolkit.edits import load_edits_document
    from motionlap.toolkit.io import check_outputs, load_motion

    output_kind(output)
    layers = parse_show(show, character is not None)
    if camera is not None:
        check_camera(camera)
    check_outputs([(output.rstrip("/" + os.sep), "-o")],
                  [clip, edits, character, options.get("asf")])
    motion = load_motion(clip, scale, **options)
    document = load_edits_document(edits, motion.skeleton, motion.num_frames) if edits else None
    live = live_character(character, motion) if character else None
    render_clip(motion, document, output, width=width, height=height, ghost_every=ghosts,
                frame=frame, verbose=verbose, character=live, show=layers, camera=camera,
                compare=compare)


def live_character(path: str | os.PathLike, motion):
    """The rigged character at ``path`` on the clip's joints, its textures decoded for
    drawing (:class:`motionlap.skinning.rig_live.LiveRig`): what ``render``, ``view`` and
    :func:`motionlap.render` draw with ``character``."""
    from motionlap.skinning.rig_live import LiveRig

    from .drawing import decode_image

    return LiveRig(os.fspath(path), motion.skeleton, motion, decode=decode_image)
