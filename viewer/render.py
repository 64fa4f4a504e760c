"""Offscreen pictures of a clip and its edit (Open3D's OffscreenRenderer, no display).

The PNG is the paper's Fig. 2/3 picture: ghost skeletons of the original
motion (grey) and of the edited one (green) along the chunk, the control
points (fixed blue, moving red) and the highlighted frame drawn strong. The
MP4 plays the edited clip with the original beside it, ghosts and
trajectories fixed in the background.
"""
from __future__ import annotations

import os
import sys

import numpy as np

from toolkit.atomic import atomic_path

from . import scene as sc
from ._open3d import import_open3d


class _Drawer:
    def __init__(self, width, height):
        o3d = import_open3d(window=False)
        self.o3d = o3d
        R = o3d.visualization.rendering
        self.renderer = R.OffscreenRenderer(width, height)
        self.scene = self.renderer.scene
        self.scene.set_background([1.0, 1.0, 1.0, 1.0])
        self.scene.view.set_post_processing(False)
        self.mats = {}
        for name, shader, size in (("ghost", "unlitLine", 1.5), ("current", "unlitLine", 5.0),
                                   ("traj", "unlitLine", 1.0), ("points", "defaultUnlit", 12.0),
                                   ("joints", "defaultUnlit", 7.0)):
            m = R.MaterialRecord()
            m.shader = shader
            if shader == "unlitLine":
                m.line_width = size
            else:
                m.point_size = size
            self.mats[name] = m

    def lines(self, name, points, lines, color, mat):
        o3d = self.o3d
        if self.scene.has_geometry(name):
            self.scene.remove_geometry(name)
        ls = o3d.geometry.LineSet(o3d.utility.Vector3dVector(points),
                                  o3d.utility.Vector2iVector(np.asarray(lines, dtype=np.int32)))
        ls.paint_uniform_color(color)
        self.scene.add_geometry(name, ls, self.mats[mat])

    def points(self, name, points, colors, mat="points"):
        o3d = self.o3d
        if self.scene.has_geometry(name):
            self.scene.remove_geometry(name)
        if not len(points):
            return
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, float)))
        pc.colors = o3d.utility.Vector3dVector(np.array(np.broadcast_to(colors, (len(points), 3))))
        self.scene.add_geometry(name, pc, self.mats[mat])

    def camera(self, vertices, height, fov=40.0):
        """Look at the chunk from its side, a little above."""
        lo, hi = vertices.reshape(-1, 3).min(0), vertices.reshape(-1, 3).max(0)
        center = 0.5 * (lo + hi)
        heading = vertices[-1, 0] - vertices[0, 0]
        heading[1] = 0
        n = np.linalg.norm(heading)
        side = np.cross([0.0, 1.0, 0.0], heading / n) if n > 1e-9 else np.array([1.0, 0, 0])
        extent = max(np.linalg.norm(hi - lo), height)
        dist = 0.5 * extent / np.tan(np.radians(fov) / 2) * 0.75
        eye = center + dist * (side + np.array([0.0, 0.35, 0.0]))
        self.renderer.setup_camera(fov, center, eye, [0.0, 1.0, 0.0])

    def image(self) -> np.ndarray:
        return np.asarray(self.renderer.render_to_image())


def _solve(motion, edits):
    from toolkit.edits import apply_edits, parse_edits

    if edits is None:
        P = motion.positions()
        return P, P, (0, motion.num_frames - 1), [], None
    spec = parse_edits(edits, motion.skeleton, motion.num_frames)
    out = apply_edits(motion, spec)
    ed = out.editor
    V = out.result.vertices.reshape(-1, 3)
    req = np.linalg.norm(out.requested, axis=1) if len(out.requested) else np.zeros(0)
    controls = [(V[v], bool(r > 1e-9 * ed.height)) for v, r in zip(out.control_vertices, req)]
    return out.original, out.positions, out.chunk, controls, ed


def render_clip(motion, edits, output: str, width: int = 1280, height: int = 720,
                ghost_every: int = 15, frame: int | None = None) -> None:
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
    """
    from toolkit.graph import skeleton_graph

    original, edited, (a, b), controls, _ = _solve(motion, edits)
    g = skeleton_graph(motion.skeleton, original)
    V0, V1 = original[:, g.vertex_joint], edited[:, g.vertex_joint]
    d = _Drawer(width, height)
    ghosts = sc.ghost_frames(a, b, ghost_every)
    d.lines("orig_ghosts", *sc.skeleton_lines(V0[ghosts], g.bones), sc.ORIGINAL_GHOST, "ghost")
    d.lines("edit_ghosts", *sc.skeleton_lines(V1[ghosts], g.bones), sc.EDITED_GHOST, "ghost")
    d.lines("orig_traj", *sc.trajectory_lines(V0[a:b + 1]), sc.ORIGINAL_GHOST, "traj")
    d.lines("edit_traj", *sc.trajectory_lines(V1[a:b + 1]), sc.TRAJECTORY, "traj")
    if controls:
        d.points("controls", np.array([p for p, _ in controls]),
                 np.array([sc.MOVING if m else sc.FIXED for _, m in controls]))
    d.camera(np.concatenate([V0[a:b + 1], V1[a:b + 1]], axis=1), motion.skeleton.height())

    def current(f):
        d.lines("orig_current", *sc.skeleton_lines(V0[f:f + 1], g.bones), sc.ORIGINAL, "current")
        d.lines("edit_current", *sc.skeleton_lines(V1[f:f + 1], g.bones), sc.EDITED, "current")
        d.points("joints", V1[f], sc.EDITED, "joints")

    ext = os.path.splitext(output)[1].lower()
    if ext == ".png":
        current((a + b) // 2 if frame is None else int(np.clip(frame, 0, motion.num_frames - 1)))
        img = d.image()
        with atomic_path(output) as tmp:
            d.o3d.io.write_image(tmp, d.o3d.geometry.Image(np.ascontiguousarray(img)))
        return
    try:
        import imageio_ffmpeg
    except ImportError:
        from toolkit.errors import MissingDependency
        raise MissingDependency("imageio-ffmpeg", "viewer", "MP4 output") from None
    fps = 1.0 / motion.frame_time
    step = max(int(round(fps / 30.0)), 1)  # 30 frames/s video of a 120 Hz clip
    with atomic_path(output) as tmp:
        writer = imageio_ffmpeg.write_frames(tmp, (width, height), fps=fps / step,
                                             macro_block_size=1, quality=7)
        writer.send(None)
        try:
            frames = range(a, b + 1, step)
            for i, f in enumerate(frames):
                current(f)
                writer.send(np.ascontiguousarray(d.image()))
                if i % 20 == 0 or i == len(frames) - 1:
                    print(f"render: frame {i + 1}/{len(frames)}", file=sys.stderr, flush=True)
        finally:
            writer.close()
