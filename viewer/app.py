"""The interactive editor window (Open3D GUI): pick and drag vertices of the 3D+t graph.

Left-click on a vertex (a joint at a frame: on the current skeleton, a ghost
or a trajectory) selects it; dragging it moves its target in the camera plane
and the clip re-solves while the mouse moves. The root's ground track is drawn
on the ground (dark orange) with a handle every second: dragging a handle
bends the track there, and on release the clip walks the new path
(EDITS.json ``path``, :func:`motionlap.toolkit.ground_path.follow_path`),
the constraints re-solved on it. A click elsewhere turns the
camera (Open3D's own controls: drag to orbit, wheel to zoom, right-drag to
pan). Keys:

=================  =========================================
Space              play / pause
Left / Right       previous / next frame (Shift: 10 frames)
P                  pin / unpin the selected vertex (fixed)
K                  keep the foot contacts on / off
Delete, Backspace  remove the constraint on the selected vertex
Ctrl+Z / Ctrl+Y    undo / redo
Ctrl+S             save EDITS.json and the edited BVH
G, T               ghosts, trajectories (and the ground track) on / off
M                  the mesh or character on / off (to see the joints inside it)
H                  fold the side panel away / open it (also its button in the timeline)
Ctrl+Q, Escape     quit (the session is autosaved)
=================  =========================================
"""
from __future__ import annotations

import functools
import os
import sys
import time

import numpy as np


from . import drawing
from . import scene as sc
from .render import LAYERS
from ._open3d import NativeLog, detect_renderer, import_open3d, start_window_backend

PICK_RADIUS_PX = 8
# drawn paths may leave the graph by this fraction of the body height (under a
# pixel whenever the whole body is in view)
DRAW_TOLERANCE = 1e-3
STATUS_LINES = 5    # solve (2), contacts, ground, the active set when it stopped short
#: The ground track has a handle every this many seconds of the clip (its ends included).
PATH_HANDLE_SECONDS = 1.0
#: A clip whose root travels less than this fraction of its height has no ground track drawn.
PATH_MIN_TRAVEL = 0.1
#: A dragged track is walked through a point every this many seconds (EDITS.json ``path``).
PATH_POINT_SECONDS = 0.05


def _rect(r) -> list[int]:
    """An Open3D ``gui.Rect`` as ``[x, y, width, height]``."""
    return [int(r.x), int(r.y), int(r.width), int(r.height)]


def _guarded(fn, fallback=None):
    """A GUI callback that reports an exception instead of taking the window down."""
    def call(*args):
        try:
            return fn(*args)
        except Exception:  # noqa: BLE001 - keep the user's session alive
            import traceback
            traceback.print_exc()
            return fallback
    return call


class EditorWindow:
    """One clip in one window.

    Parameters
    ----------
    session : motionlap.viewer.session.ViewerSession
    focus : (int, str), optional
        ``(frame, joint)``: open there, the camera centred on that vertex.
    ghost_every : int
        A ghost skeleton every this many frames.
    mesh : object, optional
        Something with ``deform(positions (J,3)) -> (V,3)`` and ``faces``
        (the skinning layer), drawn at the current frame.
    character : motionlap.skinning.rig_live.LiveRig, optional
        A rigged glTF character on the clip's joints, drawn textured at the
        current frame (:meth:`_draw_character`).
    show : iterable of str, optional
        The layers shown (:data:`motionlap.viewer.render.LAYERS`; default all); G, T and
        M toggle ghosts, trajectories and the mesh or character.
    camera : str, optional
        Where the camera starts (:data:`motionlap.viewer.scene.CAMERAS`; default: the
        walk's side); ``follow`` keeps the smoothed root in the middle as frames change.
    width, height : int, optional
        Window size in pixels; by default the renderer's
        (:func:`motionlap.viewer.scene.window_size`: 560x350 on a software renderer,
        1280x800 on a GPU). One side alone keeps the default's aspect.
    offer_restore : dict, optional
        An autosaved EDITS document to offer back in a dialog.
    bench : str, optional
        Write playback and drag timings (JSON) to this path, then quit.
    verbose : bool
        Let Open3D and Filament print their start-up log (hidden until the
        first tick otherwise, :class:`motionlap.viewer._open3d.NativeLog`).
    """

    def __init__(self, session, focus=None, ghost_every: int = 10, mesh=None,
                 width: int | None = None, height: int | None = None, offer_restore=None,
                 bench=None, verbose: bool = False, character=None, show=None,
                 camera: str | None = None):
        # what was asked is checked before any display or driver is looked at
        sc.check_size(*sc.window_size(False, width, height), "the window")
        sc.check_ghosts(ghost_every)
        o3d = import_open3d(window=True)
        self.backend = start_window_backend(o3d)
        self.renderer, self.software = detect_renderer(self.backend)
        self.size_asked = width is not None or height is not None
        width, height = sc.window_size(self.software, width, height)
        self.o3d = o3d
        self.gui = o3d.visualization.gui
        self.rendering = o3d.visualization.rendering
        self._init_state(session, focus, ghost_every, mesh)
        self.character = character
        # the layers shown (render's names; the toggles change three of them) and the view
        self.layers = set(show) if show is not None else set(LAYERS)
        self.show_ghosts = "ghosts" in self.layers and ghost_every > 0
        self.show_trajectories = "trajectories" in self.layers
        self.show_mesh = bool({"character", "mesh"} & self.layers)
        self.camera_kind = camera
        self._character_drawn = None   # [(name, part indices, tint)] once made
        self._character_uploads: list = []   # (time, update) alive until uploaded
        self.native_log = NativeLog(o3d, verbose)
        self.native_log.hide()   # shown again at the first tick (_on_tick)
        try:
            self._open_window(f"motionlap - {session.clip.name}", width, height)
            self._draw_first_frame(focus)
            if offer_restore is not None:
                self._offer_restore(offer_restore)
        except BaseException as e:   # what Filament printed may explain it
            self.native_log.show(replay=isinstance(e, Exception))
            raise
        if bench:
            from .window_bench import WindowBench

            self._bench = WindowBench(self, bench)

    def _init_state(self, session, focus, ghost_every, mesh):
        self.session = session
        self.mesh = mesh
        self.ghost_every = ghost_every
        self._bench = None
        self.show_ghosts = True
        self.show_trajectories = True
        self.show_mesh = True
        self.frame = int(focus[0]) if focus else int(session.frames[0])
        self.focus = focus
        self.playing = False
        self.play_clock = None
        self.dirty = 0
        self._live: dict[str, int] = {}
        self.selected: tuple[int, int] | None = None   # (frame, local vertex)
        self.drag = None
        self.panel_open = True
        self._follow = None         # --camera follow: (root track, lift, eye offset)
        self.path_drag = None       # {"handle": k, "moves": (k, 3)} while a handle is dragged
        self.ctrl = self.shift = False
        self.fps = 1.0 / session.motion.frame_time
        self.num_frames = session.motion.num_frames

    def _open_window(self, title, width, height):
        """The application and its window: the 3D scene, the panel, the timeline, the callbacks."""
        app = self.gui.Application.instance
        app.initialize()
        self.app = app
        self.window = app.create_window(title, width, height)
        w = self.window
        self.widget = self.gui.SceneWidget()
        self.widget.scene = self.rendering.Open3DScene(w.renderer)
        self.widget.scene.set_background([1.0, 1.0, 1.0, 1.0])
        self.widget.scene.show_axes(False)
        self._configure_view()
        w.add_child(self.widget)
        self._build_materials()
        self._build_panel()
        self._build_timeline()
        w.set_on_layout(self._on_layout)
        self.widget.set_on_mouse(_guarded(self._on_mouse,
                                          self.gui.Widget.EventCallbackResult.CONSUMED))
        w.set_on_key(_guarded(self._on_key, True))
        w.set_on_tick_event(_guarded(self._on_tick, False))
        w.set_on_close(self._on_close)

    def _draw_first_frame(self, focus):
        self._static_original()
        self._refresh_solution()
        self._refresh_frame()
        self._setup_camera(focus)
        if self.mesh is not None or self.character is not None:
            self._refresh_frame()   # shade the mesh from the camera just set

    def _configure_view(self):
        """Only the passes unlit drawing needs (:func:`motionlap.viewer.drawing.fast_view`)."""
        drawing.fast_view(self.widget.scene, self.rendering)

    # --------------------------------------------------------------- layout
    def _build_materials(self):
        line = functools.partial(drawing.line_material, self.rendering)
        unlit = functools.partial(drawing.unlit_material, self.rendering)
        # without antialiasing wide lines look thinner than their width: the
        # current skeletons get a pixel more than they would need otherwise
        self.mat = {"ghost": line(1.0), "traj": line(1.0), "current": line(5.0),
                    "orig_current": line(3.5), "joints": unlit(8.0), "controls": unlit(13.0),
                    "selected": unlit(18.0), "ground": line(1.0), "contacts": unlit(5.0),
                    "kept": unlit(7.0), "edges": line(2.5), "solid": unlit(1.0)}
        self.mat["mesh"] = unlit(1.0)       # coloured per vertex (headlight)

    def _build_panel(self):
        """The side panel: status, toggles and buttons first; the solver's settings fold
        away (closed in a small window, where the toggles must stay in view)."""
        gui = self.gui
        em = self.window.theme.font_size
        self.em = em
        roomy = self.window.size.height >= 700
        panel = gui.Vert(0.3 * em, gui.Margins(0.6 * em, 0.6 * em, 0.6 * em, 0.6 * em))
        self.panel = panel
        self.status = gui.Label("")
        panel.add_child(gui.Label("3D+t motion Laplacian"))
        self.renderer_label = gui.Label(sc.renderer_text(
            self.renderer, self.software, (self.window.size.width, self.window.size.height),
            self.size_asked))
        panel.add_child(self.renderer_label)
        panel.add_child(self.status)
        self._add_toggles(panel)
        self._add_buttons(panel)
        settings = gui.CollapsableVert("solver settings", 0.3 * em, gui.Margins(0.4 * em, 0, 0, 0))
        self._add_settings(settings)
        settings.set_is_open(roomy)
        panel.add_child(settings)
        panel.add_child(gui.Label("constraints"))
        self.constraint_list = gui.ListView()
        self.constraint_list.set_max_visible_items(8 if roomy else 3)
        self.constraint_list.set_on_selection_changed(self._on_list_select)
        panel.add_child(self.constraint_list)
        panel.add_child(gui.Label("click a vertex, drag it; Space play,\n"
                                  "P pin, Del remove, Ctrl+Z/Y, Ctrl+S"))
        self.window.add_child(panel)

    def _add_number(self, panel, label, path, value, integer=False, lo=0.0, hi=1e6):
        """A row of the panel: ``label`` and a field that sets the setting at ``path``."""
        gui = self.gui
        row = gui.Horiz(0.3 * self.em)
        row.add_child(gui.Label(label))
        edit = gui.NumberEdit(gui.NumberEdit.INT if integer else gui.NumberEdit.DOUBLE)
        edit.set_limits(lo, hi)
        edit.set_value(value)
        edit.set_on_value_changed(
            lambda v, p=path, i=integer: self._set_setting(p, int(v) if i else float(v)))
        row.add_child(edit)
        panel.add_child(row)
        self._setting_widgets[path] = edit

    def _add_settings(self, panel):
        """The solver's settings, as EDITS.json spells them (weights, temporal, rotation...)."""
        gui = self.gui
        s = self.session.settings
        self._setting_widgets = {}
        number = functools.partial(self._add_number, panel)
        number("laplacian w", ("weights", "laplacian"), s["weights"]["laplacian"], lo=1e-6)
        number("position w", ("weights", "position"), s["weights"]["position"], lo=1e-6)
        number("distance w", ("weights", "distance"), s["weights"]["distance"], lo=1e-6)
        number("contact w", ("weights", "contact"), s["weights"]["contact"], lo=1e-6)
        number("alpha", ("temporal", "alpha"), s["temporal"]["alpha"])
        number("beta", ("temporal", "beta"), s["temporal"]["beta"])
        number("iterations", ("iterations",), s["iterations"], integer=True, hi=1000)
        uniform = gui.Checkbox("uniform temporal weights")
        uniform.checked = bool(s["temporal"].get("uniform", False))
        uniform.set_on_checked(lambda c: self._set_setting(("temporal", "uniform"), bool(c)))
        panel.add_child(uniform)
        self._setting_widgets[("temporal", "uniform")] = uniform
        row = gui.Horiz(0.3 * self.em)
        row.add_child(gui.Label("rotation"))
        combo = gui.Combobox()
        for mode in ("none", "slerp", "fit"):
            combo.add_item(mode)
        combo.selected_text = s["rotation"]
        combo.set_on_selection_changed(lambda text, i: self._set_setting(("rotation",), text))
        row.add_child(combo)
        panel.add_child(row)
        self._setting_widgets[("rotation",)] = combo

    def _sync_settings(self):
        """The settings' fields show the session's values (after a restored document)."""
        for path, widget in self._setting_widgets.items():
            value = self.session.settings
            for k in path:
                value = value[k]
            if isinstance(widget, self.gui.Checkbox):
                widget.checked = bool(value)
            elif isinstance(widget, self.gui.Combobox):
                widget.selected_text = value
            else:
                widget.set_value(value)

    def _add_toggles(self, panel):
        boxes = []
        for text, fn, on in (("keep contacts (K)", self._set_contacts,
                              self.session.keeps_contacts),
                             ("ghosts (G)", self._toggle_ghosts, self.show_ghosts),
                             ("trajectories (T)", self._toggle_trajectories,
                              self.show_trajectories)):
            cb = self.gui.Checkbox(text)
            cb.checked = on
            cb.set_on_checked(lambda c, f=fn: f(bool(c)))
            panel.add_child(cb)
            boxes.append(cb)
        self.contacts_box, self.ghost_box, self.traj_box = boxes

    def _add_buttons(self, panel):
        """One row of buttons; two in a narrow panel (a small window's)."""
        actions = (("Pin (P)", self._pin_selected), ("Remove", self._remove_selected),
                   ("Undo", self._undo), ("Redo", self._redo), ("Save", self._save))
        rows = [actions] if self._panel_width(self.window.size.width) >= 20 * self.em \
            else [actions[:2], actions[2:]]
        for row_actions in rows:
            row = self.gui.Horiz(0.3 * self.em)
            for text, fn in row_actions:
                b = self.gui.Button(text)
                b.horizontal_padding_em = 0.3
                b.set_on_clicked(fn)
                row.add_child(b)
            panel.add_child(row)

    def _panel_width(self, width: int) -> int:
        """The panel's width in a window ``width`` pixels wide: 22 em, less in a small
        window (a software renderer's), which keeps most of its width for the scene."""
        return int(min(22 * self.em, max(15 * self.em, 0.38 * width)))

    def _build_timeline(self):
        gui = self.gui
        em = self.em
        bar = gui.Horiz(0.4 * em, gui.Margins(0.5 * em, 0.3 * em, 0.5 * em, 0.3 * em))
        self.play_button = gui.Button("Play")
        self.play_button.set_on_clicked(self._toggle_play)
        bar.add_child(self.play_button)
        for text, step in (("<", -1), (">", 1)):
            b = gui.Button(text)
            b.set_on_clicked(lambda s=step: self._step(s))
            bar.add_child(b)
        self.slider = gui.Slider(gui.Slider.INT)
        self.slider.set_limits(0, self.num_frames - 1)
        self.slider.int_value = self.frame
        self.slider.set_on_value_changed(lambda v: self._goto(int(v)))
        bar.add_child(self.slider)
        self.frame_label = gui.Label(f"frame {self.frame:5d}")
        bar.add_child(self.frame_label)
        self.panel_button = gui.Button("Panel >")
        self.panel_button.horizontal_padding_em = 0.3
        self.panel_button.set_on_clicked(self._toggle_panel)
        bar.add_child(self.panel_button)
        self.timeline = bar
        self.window.add_child(bar)

    def _on_layout(self, ctx):
        r = self.window.content_rect
        # the 3D area is the window less the panel (when it is open): its centre is where
        # --focus puts its vertex; the timeline is drawn over its bottom
        pw = self._panel_width(r.width) if self.panel_open else 0
        self.widget.frame = self.gui.Rect(r.x, r.y, r.width - pw, r.height)
        self.panel.visible = self.panel_open
        if self.panel_open:
            ph = min(self.panel.calc_preferred_size(ctx, self.gui.Widget.Constraints()).height,
                     r.height)
            self.panel.frame = self.gui.Rect(r.get_right() - pw, r.y, pw, ph)
        th = int(2.6 * self.em)
        self.timeline.frame = self.gui.Rect(r.x, r.get_bottom() - th, r.width - pw, th)

    def _toggle_panel(self):
        """Fold the side panel away (the 3D area takes the whole window) or open it (H)."""
        self.panel_open = not self.panel_open
        self.panel_button.text = "Panel >" if self.panel_open else "< Panel"
        self.window.set_needs_layout()
        self._redraw()

    # ------------------------------------------------------------- geometry
    def _lineset(self, points, lines, color):
        return drawing.line_set(self.o3d, points, lines, color)

    def _points(self, points, colors):
        return drawing.point_cloud(self.o3d, points, colors)

    @staticmethod
    def _layer(name: str) -> str | None:
        """The layer (:data:`motionlap.viewer.render.LAYERS`) a drawn geometry belongs to."""
        base = name.split("/")[0]
        if base.startswith("orig_"):
            return "original"
        return {"edit_ghosts": "ghosts", "edit_traj": "trajectories", "path": "trajectories",
                "path_handles": "trajectories", "contacts": "contacts", "kept": "contacts",
                "ground": "ground", "edit_current": "skeleton", "controls": "skeleton",
                "selected": "skeleton", "object": "objects", "mesh": "mesh",
                "character": "character"}.get(base)

    def _shown(self, name: str) -> bool:
        """Whether the layers asked for show ``name`` (the original's ghosts and paths need
        their own layer too)."""
        layer = self._layer(name)
        if layer in ("mesh", "character"):
            return self.show_mesh
        if name.startswith(("orig_ghosts", "orig_traj")):
            return "original" in self.layers and (
                self.show_ghosts if name.startswith("orig_ghosts") else self.show_trajectories)
        return layer is None or layer in self.layers

    def _put(self, name, geometry, material, visible=True):
        scene = self.widget.scene
        if scene.has_geometry(name):
            scene.remove_geometry(name)
        empty = geometry is None or (hasattr(geometry, "is_empty") and geometry.is_empty()) \
            or (hasattr(geometry, "lines") and len(geometry.lines) == 0)
        if not empty:
            scene.add_geometry(name, geometry, self.mat[material])
            scene.show_geometry(name, visible and self._shown(name))

    def _posed_skeleton(self, name, V, bones, color, bone_mat, joint_mat=None):
        """A skeleton moved by per-bone transforms (nothing is rebuilt or re-uploaded).

        Each bone is a unit segment along z and each joint a point at the origin,
        created once; a frame only sets their transforms, so playback uploads no
        vertex data. (Under software rendering the presented rate is set by
        pixels: a line set rebuilt every frame measured within noise of this.)
        """
        o3d = self.o3d
        scene = self.widget.scene
        a, b = V[bones[:, 0]], V[bones[:, 1]]
        if name not in self._live:
            seg = o3d.geometry.LineSet(o3d.utility.Vector3dVector([[0, 0, 0], [0, 0, 1.0]]),
                                       o3d.utility.Vector2iVector([[0, 1]]))
            seg.paint_uniform_color(color)
            shown = self._shown(name)
            for i in range(len(bones)):
                scene.add_geometry(f"{name}/b{i}", seg, self.mat[bone_mat])
                scene.show_geometry(f"{name}/b{i}", shown)
            if joint_mat:
                dot = self._points(np.zeros((1, 3)), color)
                for k in range(len(V)):
                    scene.add_geometry(f"{name}/j{k}", dot, self.mat[joint_mat])
                    scene.show_geometry(f"{name}/j{k}", shown)
            self._live[name] = len(bones)
        for i, M in enumerate(sc.segment_transforms(a, b)):
            scene.set_geometry_transform(f"{name}/b{i}", M)
        if joint_mat:
            M = np.eye(4)
            for k, p in enumerate(V):
                M[:3, 3] = p
                scene.set_geometry_transform(f"{name}/j{k}", M)

    def _vertices(self, positions):
        """(F, Jg, 3) graph vertices of (F, J, 3) joint positions."""
        return positions[:, self.session.editor.graph.vertex_joint]

    def _static_original(self):
        """The original motion's graph vertices and simplified paths (computed once)."""
        s = self.session
        a, b = s.frames
        self.original_vertices = self._vertices(s.positions)
        self.draw_tolerance = DRAW_TOLERANCE * s.motion.skeleton.height()
        self._original_keep = sc.simplify_paths(self.original_vertices[a:b + 1],
                                                self.draw_tolerance)
        self._edited_keep = sc.PathSimplifier(self.draw_tolerance)
        self._original_box = sc.bounding_box(self.original_vertices[a:b + 1])
        self._ground_drawn = None

    def _refresh_solution(self):
        """Geometry that depends on the solution (after every solve).

        The original ghosts and paths are drawn only where they leave the edited
        ones: elsewhere they would be hidden under them anyway, and every line
        costs a software renderer frame time.
        """
        self.edited_vertices = self._vertices(self.session.outcome.positions)
        self._draw_chunk(self.edited_vertices)
        self._draw_controls(self.edited_vertices)
        self._draw_world(self.edited_vertices)
        self._draw_path()
        self._show_status()

    def _draw_world(self, V):
        """What the edit keeps: the ground under the chunk, the contact frames on the feet's
        paths (the held ones magenta, none over a control point), the objects."""
        s, o3d = self.session, self.o3d
        out = s.outcome
        a, b = s.frames
        h = s.motion.skeleton.height()
        self._draw_ground(V[a:b + 1], out.ground, h)
        controls = np.array([V[f, v] for f, v, _ in s.control_points()]).reshape(-1, 3)
        free, kept = drawing.contact_clouds(o3d, V, out.contacts, out.planted,
                                            s.editor.graph.joint_vertex, s.frames, controls, h)
        self._put("contacts", free, "contacts", self.show_trajectories)
        self._put("kept", kept, "kept", self.show_trajectories)
        self._draw_objects(s.spec.objects, h)

    def _path_plane(self) -> float:
        """The height the ground track is drawn and dragged at: the edit's ground, else the
        clip's floor."""
        from motionlap.toolkit.contacts import floor_height

        ground = self.session.outcome.ground
        return float(ground) if ground is not None else floor_height(self.session.positions)

    def _draw_path(self, moves=None):
        """The root's ground track and its handles (``moves`` (k, 3): the handles moved by a
        drag, the track drawn bent with them)."""
        s = self.session
        track = s.ground_track()
        if sc.arc_lengths(track)[-1] < PATH_MIN_TRAVEL * s.motion.skeleton.height():
            # a clip in place has no path to bend: no track, no handles
            self.path_track, self.path_at, self.path_handles = track, None, np.zeros((0, 3))
            self._put("path", None, "edges")
            self._put("path_handles", None, "controls")
            return
        count = max(int(round((s.motion.num_frames - 1) * s.motion.frame_time
                              / PATH_HANDLE_SECONDS)) + 1, 3)
        at, handles = sc.path_handles(track, count)
        if moves is not None:
            track, handles = sc.moved_track(track, at, moves), handles + moves
        lift = (self._path_plane() + 2e-3 * s.motion.skeleton.height()) * sc.UP
        self.path_track, self.path_at, self.path_handles = track, at, handles
        n = len(track)
        lines = np.stack([np.arange(n - 1), np.arange(1, n)], axis=1)
        self._put("path", self._lineset(track + lift, lines, sc.PATH), "edges",
                  self.show_trajectories)
        self._put("path_handles", self._points(handles + lift, np.tile(sc.PATH, (count, 1))),
                  "controls", self.show_trajectories)

    def _draw_ground(self, V, ground, height: float):
        """The ground grid under the chunk's box (edited and original), drawn again only when
        the box crosses a line of the grid (a drag moves it little)."""
        lo, hi = sc.bounding_box(V)
        lo, hi = np.minimum(lo, self._original_box[0]), np.maximum(hi, self._original_box[1])
        spacing = drawing.GROUND_SPACING * height
        key = (ground, tuple(np.floor(lo / spacing)), tuple(np.ceil(hi / spacing)))
        if key == self._ground_drawn:
            return
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                            for z in (lo[2], hi[2])])
        self._put("ground", drawing.ground_set(self.o3d, corners, ground, height), "ground")
        self._ground_drawn = key

    def _draw_objects(self, objects: dict, height: float):
        """The world's objects, drawn again only when they change (a restored document)."""
        key = [o.to_json() for o in objects.values()]
        if key == getattr(self, "_objects_drawn", None):
            return
        for name in getattr(self, "_object_names", []):
            self._put(name, None, "solid")
        parts = drawing.world_objects(self.o3d, objects, height)
        for name, geometry, kind in parts:
            self._put(name, geometry, kind)
        self._objects_drawn, self._object_names = key, [n for n, _, _ in parts]

    def _draw_chunk(self, V):
        """Ghosts and paths of the original and the edited chunk."""
        s = self.session
        bones = s.editor.graph.bones
        a, b = s.frames
        V0 = self.original_vertices
        moved = np.linalg.norm(V[a:b + 1] - V0[a:b + 1], axis=2) > self.draw_tolerance
        ghosts = sc.ghost_frames(a, b, self.ghost_every)
        self._put("orig_ghosts", self._lineset(*sc.skeleton_lines(V0[ghosts], bones,
                                                                  moved[ghosts - a]),
                                               sc.ORIGINAL_GHOST), "ghost", self.show_ghosts)
        self._put("orig_traj", self._lineset(*sc.trajectory_lines(V0[a:b + 1], self._original_keep,
                                                                  moved),
                                             sc.ORIGINAL_GHOST), "traj", self.show_trajectories)
        self._put("edit_ghosts", self._lineset(*sc.skeleton_lines(V[ghosts], bones),
                                               sc.EDITED_GHOST), "ghost", self.show_ghosts)
        keep = self._edited_keep(V[a:b + 1])
        self._put("edit_traj", self._lineset(*sc.trajectory_lines(V[a:b + 1], keep), sc.TRAJECTORY),
                  "traj", self.show_trajectories)

    def _draw_controls(self, V):
        controls = self.session.control_points()
        if controls:
            pts = np.array([V[f, v] for f, v, _ in controls])
            cols = np.array([sc.MOVING if moving else sc.FIXED for _, _, moving in controls])
            self._put("controls", self._points(pts, cols), "controls")
        else:
            self._put("controls", None, "controls")

    def _show_status(self):
        """The last solve's numbers and the constraint list."""
        s = self.session
        out = s.outcome
        res = out.result
        text = (f"{out.editor.n} vertices, {res.iterations} iterations\n"
                f"RDE {res.rde_history[-1]:.2e}   solve {1e3 * s.last_solve_s:.1f} ms\n"
                + sc.kept_text(out))
        # always as many lines: the toggles below stay where they are (and where a click is)
        self.status.text = text + "\n" * max(STATUS_LINES - 1 - text.count("\n"), 0)
        self.constraint_list.set_items([self._describe(c) for c in s.constraints] or ["(none)"])

    @staticmethod
    def _describe(c):
        where = c.get("joint", "all joints") + " @ " + (
            str(c["frame"]) if "frame" in c else f"{c['frames'][0]}-{c['frames'][1]}")
        if "offset" in c:
            return where + "  offset " + " ".join(f"{x:.2f}" for x in c["offset"])
        if "position" in c:
            return where + "  position"
        if "rotate" in c:
            return where + f"  rotate {c['rotate'].get('degrees')}"
        return where + "  fixed"

    def _refresh_frame(self):
        """Geometry of the current frame (every playback step)."""
        s = self.session
        f = self.frame
        bones = s.editor.graph.bones
        V0 = self._vertices(s.positions[f:f + 1])[0]
        V = self.edited_vertices[f]
        self._posed_skeleton("orig_current", V0, bones, sc.ORIGINAL, "orig_current")
        self._posed_skeleton("edit_current", V, bones, sc.EDITED, "current", "joints")
        self._draw_selected()
        if self.mesh is not None:
            self._draw_mesh(s.outcome.positions[f])
        if self.character is not None:
            self._draw_character(s.outcome.positions[f], f)
        if self._follow is not None:
            track, lift, offset = self._follow
            center = track[f] + lift
            self.widget.look_at(center, center + offset, [0.0, 1.0, 0.0])
        self.frame_label.text = f"frame {f:5d}"
        if self.slider.int_value != f:
            self.slider.int_value = f

    def _draw_selected(self):
        """The selected vertex, a big yellow point (made once, moved by its transform)."""
        scene = self.widget.scene
        if not scene.has_geometry("selected"):
            scene.add_geometry("selected", self._points(np.zeros((1, 3)), sc.SELECTED),
                               self.mat["selected"])
        if self.selected is not None:
            sf, sv = self.selected
            M = np.eye(4)
            M[:3, 3] = self.edited_vertices[sf, sv]
            scene.set_geometry_transform("selected", M)
        scene.show_geometry("selected", self.selected is not None)

    def _draw_mesh(self, positions):
        """The character deformed to ``positions`` (J, 3), shaded from the camera."""
        o3d = self.o3d
        verts = self.mesh.deform(positions)
        m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(verts),
                                      o3d.utility.Vector3iVector(self.mesh.faces))
        m.compute_vertex_normals()
        view, _ = self.camera_matrices()
        m.vertex_colors = o3d.utility.Vector3dVector(
            sc.headlight_colors(np.asarray(m.vertex_normals), view))
        self._put("mesh", m, "mesh", self.show_mesh)

    def _draw_character(self, positions, frame):
        """The rigged character posed by ``positions`` (J, 3) of clip frame ``frame``.

        Drawn unlit like everything else (no light passes for a software
        renderer to pay), shaded from the camera in its vertex colours
        (:func:`motionlap.viewer.drawing.character_geometries`). The geometries are made
        once; a frame rewrites only their vertex positions and colours
        (``update_geometry``): a geometry added afresh would upload its
        triangles, texture coordinates and texture again every frame.
        """
        verts, normals = self.character.deform(positions, frame=frame, normals=True)
        view, _ = self.camera_matrices()
        scene = self.widget.scene
        if self._character_drawn is None:
            made = drawing.character_geometries(self.o3d, self.rendering, self.character.parts(),
                                                verts, normals, view)
            for name, geometry, material, _, _ in made:
                scene.add_geometry(name, geometry, material)
                # the vertices move past the bounds the geometry was added with (a walk)
                scene.scene.set_geometry_culling(name, False)
                scene.show_geometry(name, self.show_mesh)
            self._character_drawn = [(name, group, tint) for name, _, _, group, tint in made]
            return
        flags = self.rendering.Scene.UPDATE_POINTS_FLAG | self.rendering.Scene.UPDATE_COLORS_FLAG
        now = time.perf_counter()
        for name, update in drawing.character_updates(self.o3d, self._character_drawn, verts,
                                                      normals, view):
            scene.scene.update_geometry(name, update, flags)
            self._character_uploads.append((now, update))
        self._keep_uploads(now)

    #: how long the arrays of a vertex update are kept alive (seconds; and at least the
    #: last UPLOADS_KEPT of them), see :meth:`_keep_uploads`
    UPLOADS_SECONDS, UPLOADS_KEPT = 2.0, 16

    def _keep_uploads(self, now):
        """Let go of vertex updates old enough to be on the GPU.

        ``Scene.update_geometry`` hands Filament a pointer to the point cloud's
        own memory, without a copy, and Filament reads it when its render thread
        gets to the command, frames later: freed before that, the mesh gets
        whatever the memory holds by then (triangles shooting across the
        screen). So every update lives on here a while.
        """
        kept = self._character_uploads
        while len(kept) > self.UPLOADS_KEPT and now - kept[0][0] > self.UPLOADS_SECONDS:
            kept.pop(0)

    # --------------------------------------------------------------- camera
    def _setup_camera(self, focus):
        s = self.session
        a, b = s.frames
        chunk = self.edited_vertices[a:b + 1]
        V = chunk.reshape(-1, 3)
        lo, hi = V.min(0), V.max(0)
        height = s.motion.skeleton.height()
        body = None
        if self.character is not None:
            # the character's surface reaches past its joints (a head above the head joint)
            verts = np.concatenate(self.character.deform(s.outcome.positions[self.frame],
                                                         frame=self.frame))
            body = verts.min(0), verts.max(0)
            lo, hi = np.minimum(lo, body[0]), np.maximum(hi, body[1])
        if focus:
            center = self.edited_vertices[focus[0], s.local_vertex(focus[1])]
            dist = 3.2 * height
        elif body is not None:
            center = 0.5 * (body[0] + body[1])
            dist = 1.2 * max(np.linalg.norm(hi - lo), 1.5 * height)
        else:
            center = self.edited_vertices[self.frame].mean(0)
            dist = 1.2 * max(np.linalg.norm(hi - lo), 1.5 * height)
        # from the side of the walk, a little above
        heading, side = sc.side_view(chunk)
        if self.character is not None and np.linalg.norm(heading) < 0.5 * height:
            # a character in place: from its front, three-quarters (its texture is there)
            side, heading = self._character_view(side), np.zeros(3)
        eye = center + dist * (0.93 * side + 0.3 * sc.UP +
                               0.2 * heading / max(np.linalg.norm(heading), 1e-12))
        if self.camera_kind is not None:      # --camera: from where it says
            walk, _ = sc.side_view(chunk)
            eye = center + dist * sc.camera_direction(self.camera_kind, walk)
        if self.camera_kind == "follow":      # the root, smoothed, stays where it is now
            self._follow = (sc.follow_track(self.edited_vertices[:, 0], s.motion.frame_time),
                            center - sc.follow_track(self.edited_vertices[:, 0],
                                                     s.motion.frame_time)[self.frame],
                            eye - center)
        bbox = self.o3d.geometry.AxisAlignedBoundingBox(lo - height, hi + height)
        self.widget.setup_camera(50.0, bbox, center)
        self.widget.look_at(center, eye, [0.0, 1.0, 0.0])
        self.camera_center = center

    def _character_view(self, side):
        """A horizontal direction to look at the character from: its front turned 30 degrees
        (``side`` when it has no front: no human bones found)."""
        f = self.character.forward
        if f is None:
            return side
        f = f - (f @ sc.UP) * sc.UP
        if np.linalg.norm(f) < 1e-9:
            return side
        f = f / np.linalg.norm(f)
        d = f + 0.58 * np.cross(sc.UP, f)
        return d / np.linalg.norm(d)

    def camera_matrices(self):
        cam = self.widget.scene.camera
        return np.asarray(cam.get_view_matrix()), np.asarray(cam.get_projection_matrix())

    def view_state(self) -> dict:
        view, proj = self.camera_matrices()
        r = self.widget.frame
        return {"view_matrix": view.tolist(), "projection_matrix": proj.tolist(),
                "viewport": [r.x, r.y, r.width, r.height], "frame": self.frame,
                "camera_right": view[0, :3].tolist(), "camera_up": view[1, :3].tolist(),
                "window": [self.window.size.width, self.window.size.height],
                "renderer": self.renderer, "software_renderer": self.software,
                # where the panel's toggles are (window pixels), for scripted clicks
                "widgets": {name: _rect(box.frame) for name, box in (
                    ("keep_contacts", self.contacts_box), ("ghosts", self.ghost_box),
                    ("trajectories", self.traj_box))},
                # the 3D area (the window less the open panel) and the --focus vertex in
                # window pixels: where a scripted click lands on it
                "scene_area": [r.x, r.y, r.width, r.height], "panel_open": self.panel_open,
                "focus_pixel": None if self.focus is None else (sc.project(
                    self.edited_vertices[self.focus[0],
                                         self.session.local_vertex(self.focus[1])][None],
                    view, proj, r.width, r.height)[0][0] + [r.x, r.y]).tolist(),
                # the ground track's handles, window pixels (where a scripted drag grabs one)
                "path_handles": (sc.project(self.path_handles + self._path_plane() * sc.UP,
                                            view, proj, r.width, r.height)[0]
                                 + [r.x, r.y]).tolist()}

    # ------------------------------------------------------------- picking
    def pick_at(self, x: float, y: float):
        """(frame, local vertex) under window pixel (x, y), or None."""
        r = self.widget.frame
        view, proj = self.camera_matrices()
        s = self.session
        a, b = s.frames
        V = self.edited_vertices[a:b + 1]
        Jg = V.shape[1]
        px, z = sc.project(V.reshape(-1, 3), view, proj, r.width, r.height)
        preferred = np.zeros(len(px), bool)
        if a <= self.frame <= b:
            preferred[(self.frame - a) * Jg:(self.frame - a + 1) * Jg] = True
        i = sc.pick(px, z, (x - r.x, y - r.y), PICK_RADIUS_PX, preferred)
        if i is None:
            return None
        return a + i // Jg, i % Jg

    def path_handle_at(self, x: float, y: float, within: float = PICK_RADIUS_PX):
        """(handle index, its distance in pixels) of the ground track's handle nearest window
        pixel (x, y) within ``within`` pixels, or None (the track hidden: None)."""
        if not self.show_trajectories or len(self.path_handles) == 0:
            return None
        r = self.widget.frame
        view, proj = self.camera_matrices()
        lift = self._path_plane() * sc.UP
        px, z = sc.project(self.path_handles + lift, view, proj, r.width, r.height)
        d = np.hypot(px[:, 0] - (x - r.x), px[:, 1] - (y - r.y))
        d[~(np.isfinite(z) & (np.abs(z) <= 1))] = np.inf
        k = int(np.argmin(d))
        return (k, float(d[k])) if d[k] <= within else None

    def _grab_path(self, x, y) -> bool:
        """Start dragging the ground track's handle under (x, y) when it is nearer than any
        vertex; False if there is none."""
        handle = self.path_handle_at(x, y)
        if handle is None:
            return False
        hit = self.pick_at(x, y)
        if hit is not None:
            r = self.widget.frame
            view, proj = self.camera_matrices()
            px, _ = sc.project(self.edited_vertices[hit[0], hit[1]][None], view, proj,
                               r.width, r.height)
            if np.hypot(px[0, 0] - (x - r.x), px[0, 1] - (y - r.y)) < handle[1]:
                return False
        self.path_drag = {"handle": handle[0], "start": self.path_handles[handle[0]].copy(),
                          "moves": np.zeros_like(self.path_handles), "moved": False}
        return True

    def _drag_path_to(self, x, y):
        d = self.path_drag
        r = self.widget.frame
        view, proj = self.camera_matrices()
        hit = sc.ray_on_plane((x - r.x, y - r.y), view, proj, r.width, r.height, sc.UP,
                              self._path_plane())
        if hit is None:
            return
        move = hit - d["start"]
        d["moves"][d["handle"]] = move - (move @ sc.UP) * sc.UP     # along the ground
        d["moved"] = True
        self._draw_path(d["moves"])
        self._redraw()

    def _release_path(self):
        """Walk the clip along the dragged track (one edit; undo gives the last path back)."""
        d, self.path_drag = self.path_drag, None
        if not d["moved"]:
            return
        s = self.session
        track = sc.moved_track(s.ground_track(), self.path_at, d["moves"])
        step = max(int(round(PATH_POINT_SECONDS / s.motion.frame_time)), 1)
        keep = np.unique(np.concatenate([np.arange(0, len(track), step), [len(track) - 1]]))
        try:
            s.set_path(track[keep])
        except Exception as e:      # a path that turns back on itself: said, nothing changed
            print(f"motionlap: {e}", file=sys.stderr, flush=True)
        self._after_path()

    def _after_path(self):
        """Everything drawn from the clip under the constraints again (a new path)."""
        self._static_original()
        self._edited_keep.forget()
        self._after_edit()

    def _on_mouse(self, e):
        gui = self.gui
        T = gui.MouseEvent.Type
        if e.type == T.BUTTON_DOWN and e.is_button_down(gui.MouseButton.LEFT):
            if self._grab_path(e.x, e.y) or self._grab(e.x, e.y):
                return gui.Widget.EventCallbackResult.CONSUMED
            return gui.Widget.EventCallbackResult.IGNORED
        if self.path_drag is not None and e.type in (T.DRAG, T.BUTTON_UP):
            self._drag_path_to(e.x, e.y)
            if e.type == T.BUTTON_UP:
                self._release_path()
            return gui.Widget.EventCallbackResult.CONSUMED
        if e.type == T.DRAG and self.drag is not None:
            self._drag_to(e.x, e.y)
            return gui.Widget.EventCallbackResult.CONSUMED
        if e.type == T.BUTTON_UP and self.drag is not None:
            if self.drag["moved"]:
                self._edited_keep.forget()      # the paths drawn exactly again
                self._drag_to(e.x, e.y, commit=True)    # solved from scratch, autosaved
            self.drag = None
            return gui.Widget.EventCallbackResult.CONSUMED
        return gui.Widget.EventCallbackResult.IGNORED

    def _grab(self, x, y) -> bool:
        """Select the vertex under window pixel (x, y) and start dragging it; False if none."""
        hit = self.pick_at(x, y)
        if hit is None:
            return False
        self.selected = hit
        f, v = hit
        view, proj = self.camera_matrices()
        r = self.widget.frame
        p = self.edited_vertices[f, v]
        px, z = sc.project(p[None], view, proj, r.width, r.height)
        joint = self.session.joint_name_of_vertex(v)
        i = self.session.find(f, joint)
        c = self.session.constraints[i] if i is not None else None
        start = np.array(c["offset"]) if c is not None and "offset" in c else \
            p - self.session.editor.original[self.session.vertex_of(f, joint)]
        self.drag = {"frame": f, "vertex": v, "joint": joint, "z": float(z[0]),
                     "grab": p - sc.unproject((x - r.x, y - r.y), float(z[0]), view,
                                              proj, r.width, r.height),
                     "start_offset": start, "moved": False}
        if self.frame != f:
            self.frame = f
        self._refresh_frame()
        self._redraw()
        return True

    def _drag_to(self, x, y, commit: bool = False):
        d = self.drag
        r = self.widget.frame
        view, proj = self.camera_matrices()
        world = sc.unproject((x - r.x, y - r.y), d["z"], view, proj, r.width, r.height) + d["grab"]
        s = self.session
        original = s.editor.original[s.vertex_of(d["frame"], d["joint"])]
        if not d["moved"]:
            s.checkpoint()
            d["moved"] = True
        s.set_offset(d["frame"], d["joint"], world - original, commit=commit)
        self._refresh_solution()
        self._refresh_frame()
        self._redraw()

    # ---------------------------------------------------------- keyboard
    def _on_key(self, e):
        gui = self.gui
        K = gui.KeyName
        down = e.type == gui.KeyEvent.Type.DOWN
        if e.key in (K.LEFT_CONTROL, K.RIGHT_CONTROL):
            self.ctrl = down
            return True
        if e.key in (K.LEFT_SHIFT, K.RIGHT_SHIFT):
            self.shift = down
            return True
        if not down:
            return False
        if self.ctrl:
            action = {K.S: self._save, K.Z: self._undo, K.Y: self._redo, K.Q: self._quit}.get(e.key)
        else:
            action = {K.SPACE: self._toggle_play, K.P: self._pin_selected,
                      K.DELETE: self._remove_selected, K.BACKSPACE: self._remove_selected,
                      K.G: lambda: self._toggle_ghosts(not self.show_ghosts),
                      K.K: lambda: self._set_contacts(not self.session.keeps_contacts),
                      K.T: lambda: self._toggle_trajectories(not self.show_trajectories),
                      K.M: self._toggle_mesh, K.H: self._toggle_panel,
                      K.ESCAPE: self._quit,
                      K.LEFT: lambda: self._step(-10 if self.shift else -1),
                      K.RIGHT: lambda: self._step(10 if self.shift else 1)}.get(e.key)
        if action is None:
            return False
        action()
        return True

    # ------------------------------------------------------------ actions
    def _set_setting(self, path, value):
        self.session.set_setting(path, value)
        self._refresh_solution()
        self._refresh_frame()

    def _show(self, names, on, box):
        box.checked = on
        for name in names:
            if self.widget.scene.has_geometry(name):
                self.widget.scene.show_geometry(name, on and self._shown(name))
        self._redraw()

    def _toggle_ghosts(self, on):
        self.show_ghosts = on
        self.layers ^= {"ghosts"} if on != ("ghosts" in self.layers) else set()
        self._show(("orig_ghosts", "edit_ghosts"), on, self.ghost_box)

    def _toggle_mesh(self):
        """Hide or show the mesh (``--mesh``) or the character (``--character``): the
        skeleton, and so the joints to pick, are inside it."""
        self.show_mesh = not self.show_mesh
        names = ["mesh"] + [name for name, _, _ in self._character_drawn or []]
        for name in names:
            if self.widget.scene.has_geometry(name):
                self.widget.scene.show_geometry(name, self.show_mesh)
        self._redraw()

    def _toggle_trajectories(self, on):
        self.show_trajectories = on
        self.layers ^= {"trajectories"} if on != ("trajectories" in self.layers) else set()
        self._show(("orig_traj", "edit_traj", "contacts", "kept", "path", "path_handles"), on,
                   self.traj_box)

    def _set_contacts(self, keep):
        """Keep the foot contacts or not (EDITS.json ``contacts``) and re-solve."""
        self.session.set_contacts(keep)
        self._after_edit()

    def _selected_joint(self):
        if self.selected is None:
            return None
        f, v = self.selected
        return f, self.session.joint_name_of_vertex(v)

    def _pin_selected(self):
        sel = self._selected_joint()
        if sel:
            self.session.toggle_pin(*sel)
            self._after_edit()

    def _remove_selected(self):
        sel = self._selected_joint()
        if sel and self.session.remove(*sel):
            self._after_edit()

    def _undo(self):
        if self.session.undo():
            self._after_path()      # the path may be what changed

    def _redo(self):
        if self.session.redo():
            self._after_path()

    def _after_edit(self):
        self.contacts_box.checked = self.session.keeps_contacts   # undo may have changed it
        self._refresh_solution()
        self._refresh_frame()
        self._redraw()

    def _save(self):
        paths = self.session.save(self.view_state())
        self._after_edit()   # the saved solve, made afresh (ViewerSession.save)
        print(f"saved {paths['edits']} and {paths['bvh']}", file=sys.stderr, flush=True)

    def _quit(self):
        """Leave, the session autosaved.

        Open3D 0.20 can crash while it tears its renderer down after a window
        closes; everything is saved by now, so the process ends here instead.
        """
        self.session.autosave()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)

    def _on_close(self):
        self._quit()
        return True

    def _on_list_select(self, text, double):
        for c in self.session.constraints:
            if self._describe(c) == text and "joint" in c:
                f = c.get("frame", c.get("frames", [self.frame])[0])
                self.selected = (f, self.session.local_vertex(c["joint"]))
                self._goto(f)
                return

    def _goto(self, f):
        self.frame = int(np.clip(f, 0, self.num_frames - 1))
        self._refresh_frame()
        self._redraw()

    def _step(self, k):
        self.playing = False
        self.play_button.text = "Play"
        self._goto(self.frame + k)

    def _toggle_play(self):
        self.playing = not self.playing
        self.play_button.text = "Pause" if self.playing else "Play"
        self.play_clock = (time.perf_counter(), self.frame)

    def _on_tick(self):
        self.native_log.show()   # the start-up is over: the first frame is on screen
        if self._bench is not None:
            return self._bench.tick()
        # the renderer presents a frame or more late (swapchain of 4 images): after a
        # change keep redrawing a few ticks so the screen shows the latest geometry
        redraw = self.dirty > 0
        self.dirty = max(self.dirty - 1, 0)
        if not self.playing:
            return redraw
        t0, f0 = self.play_clock
        a, b = self.session.frames
        span = b - a + 1
        f = a + (f0 - a + int((time.perf_counter() - t0) * self.fps)) % span
        if f != self.frame:
            self.frame = f
            self._refresh_frame()
            return True
        return redraw

    def _offer_restore(self, document):
        gui = self.gui
        dlg = gui.Dialog("Restore")
        em = self.em
        box = gui.Vert(em, gui.Margins(em, em, em, em))
        box.add_child(gui.Label(f"An autosaved session of {self.session.clip.name} "
                                f"({len(document.get('constraints', []))} constraints) "
                                "is newer than the last save.\nRestore it?"))
        row = gui.Horiz(em)
        yes, no = gui.Button("Restore"), gui.Button("Discard")

        def restore():
            self.window.close_dialog()
            self.session.load_document(document)
            self._sync_settings()
            self._after_path()

        yes.set_on_clicked(restore)
        no.set_on_clicked(self.window.close_dialog)
        row.add_child(yes)
        row.add_child(no)
        box.add_child(row)
        dlg.add_child(box)
        self.window.show_dialog(dlg)

    def _redraw(self):
        self.dirty = 3
        self.window.post_redraw()

    def run(self):
        self.app.run()
