"""The state of an interactive editing session, without any window.

Constraints are kept as EDITS.json entries (the format ``motionlap edit``
replays), and so is what the edit keeps besides them: the foot contacts, the
ground, the objects of the world, ``avoid`` and the distances (to joints and
to objects), and the root's ``path`` (the clip walked along it first; the
constraints are relative to that walk). Every change re-solves through one
:class:`motionlap.toolkit.edits.EditSession` that stays alive, so a drag is
back-substitution. Undo/redo keep snapshots of the constraints and of the
world keys; every committed change is autosaved.
"""
from __future__ import annotations

import copy
import json
import os
import time
from pathlib import Path

import numpy as np

from motionlap.toolkit.atomic import write_text_atomic
from motionlap.toolkit.edits import EditSession, parse_edits
from motionlap.toolkit.ground_path import follow_path, smoothed_track
from motionlap.toolkit.io import write_outputs
from motionlap.toolkit.jsonio import dumps
from motionlap.toolkit.skeleton import Motion
from motionlap.toolkit.solver import SolverSettings

# the settings a session starts with (the solver's defaults); "tolerance" only when given
#: Iterations of the alternation after the first solve while a vertex is dragged: none, one
#: solve per mouse move, which starts from where the last left off (the bones' dual, the
#: target correction, the ground's rows); the release solves fully.
PREVIEW_ITERATIONS = 0
DEFAULT_SETTINGS = {k: v for k, v in SolverSettings().edits_json().items() if k != "tolerance"}
# what an edit keeps besides its constraints, with EDITS.json's defaults (motionlap.toolkit.edits)
DEFAULT_WORLD = {"contacts": "keep", "ground": True, "objects": [], "avoid": []}


def _settings_of(doc: dict) -> dict:
    """The solver settings of a document, every key present (a partial ``weights`` or
    ``temporal`` keeps the defaults of the keys it leaves out)."""
    settings = {}
    for k, v in DEFAULT_SETTINGS.items():
        given = copy.deepcopy(doc.get(k, v))
        settings[k] = {**v, **given} if isinstance(v, dict) and isinstance(given, dict) else given
    if "tolerance" in doc:
        settings["tolerance"] = doc["tolerance"]
    return settings


def _world_of(doc: dict) -> dict:
    """``contacts``, ``ground``, ``objects`` and ``avoid`` of a document (defaults filled)."""
    return {k: copy.deepcopy(doc.get(k, v)) for k, v in DEFAULT_WORLD.items()}


def _path_of(doc: dict) -> np.ndarray | None:
    path = doc.get("path")
    return None if path is None else np.array(path["points"], dtype=np.float64)


def output_paths(clip: str | os.PathLike, out_dir: str | os.PathLike | None) -> dict[str, Path]:
    """Where a session saves: ``NAME.edits.json``, ``NAME.edited.bvh`` (and autosave)."""
    clip = Path(clip)
    out = Path(out_dir) if out_dir else clip.parent
    stem = clip.stem
    return {"edits": out / f"{stem}.edits.json", "bvh": out / f"{stem}.edited.bvh",
            "autosave": out / f"{stem}.autosave.json", "view": out / f"{stem}.view.json"}


class ViewerSession:
    """Constraints, solving, undo/redo, autosave and save for one clip.

    Parameters
    ----------
    clip : path
        The BVH being edited (names the output files).
    motion : Motion
    edits : dict, optional
        An EDITS.json document to start from (``frames`` and settings are
        taken from it too).
    frames : (int, int), optional
        The edited chunk (default: ``edits["frames"]`` or the whole clip).
    out_dir : path, optional
        Where to save (default: beside the clip).
    """

    def __init__(self, clip, motion: Motion, edits: dict | None = None,
                 frames: tuple[int, int] | None = None, out_dir=None):
        self.clip = Path(clip)
        self.clip_motion = motion       # as read; self.motion is it walked along the path
        self._own_track = None          # its root's ground track (ground_track), made once
        self.paths = output_paths(clip, out_dir)
        doc = copy.deepcopy(edits) if edits else {}
        self.path = _path_of(doc)
        self._walk()
        self.settings = _settings_of(doc)
        F = motion.num_frames
        self.frames = tuple(frames or doc.get("frames") or (0, F - 1))
        self.constraints: list[dict] = list(doc.get("constraints", []))
        # joint-joint and joint-object distances, as written ({"object": name} ends)
        self.distances: list[dict] = list(doc.get("distances", []))
        self.world = _world_of(doc)
        self.undo_stack: list[dict] = []
        self.redo_stack: list[dict] = []
        self.session: EditSession | None = None
        self.outcome = None
        self.last_solve_s = 0.0
        self.solve()

    # ----------------------------------------------------------- documents
    def document(self) -> dict:
        """The session as an EDITS.json document: everything ``motionlap edit`` replays.

        ``contacts`` and ``ground`` are always written (a saved session
        replays the same even if a default changes); ``objects``, ``avoid``
        and ``distances`` when there are any.
        """
        doc = {"frames": [int(self.frames[0]), int(self.frames[1])]}
        doc.update(copy.deepcopy(self.settings))
        doc["contacts"] = self.world["contacts"]
        doc["ground"] = copy.deepcopy(self.world["ground"])
        for key in ("objects", "avoid"):
            if self.world[key]:
                doc[key] = copy.deepcopy(self.world[key])
        doc["constraints"] = copy.deepcopy(self.constraints)
        if self.distances:
            doc["distances"] = copy.deepcopy(self.distances)
        if self.path is not None:
            doc["path"] = {"points": self.path.tolist()}
        return doc

    def load_document(self, doc: dict) -> None:
        """Take the constraints, distances, world and settings of an EDITS.json document
        (an autosave offered back) and re-solve. The chunk stays. Undo gives back the
        constraints, distances and world (settings are never undone)."""
        self.checkpoint()
        self.constraints = list(copy.deepcopy(doc.get("constraints", [])))
        self.distances = list(copy.deepcopy(doc.get("distances", [])))
        self.world = _world_of(doc)
        self.settings = _settings_of(doc)
        self._set_path(_path_of(doc))
        self.solve(fresh=True)
        self.autosave()

    @property
    def spec(self):
        """The :class:`motionlap.toolkit.edits.EditSpec` of the last solve (objects parsed, ...)."""
        return self.session.spec

    @property
    def keeps_contacts(self) -> bool:
        return self.world["contacts"] == "keep"

    def solve(self, fresh: bool = False, preview: bool = False):
        """Re-solve with the current constraints; returns the EditOutcome.

        The live :class:`~motionlap.toolkit.edits.EditSession` starts each solve where the
        last one ended (the bone-length dual, the active set, the target
        correction), which makes a drag fast, and may end a little elsewhere
        than a solve from the beginning (0.16 CMU units were seen after turning
        the contacts off and on). ``fresh`` solves from the beginning, as
        ``motionlap edit`` does: the discrete changes (undo, redo, the contacts
        toggle, a restored document, a save) do, so what they show is what the
        document replays.
        """
        t0 = time.perf_counter()
        spec = parse_edits(self.document(), self.motion.skeleton, self.motion.num_frames)
        if fresh:
            self.session = None
        if self.session is None:
            self.session = EditSession(self.motion, spec, self.positions)
        else:
            self.session.update(spec)
        # a drag's preview: a few iterations, refined by the next mouse move, solved fresh on
        # release
        self.outcome = self.session.solve(iterations=PREVIEW_ITERATIONS if preview else None)
        self.last_solve_s = time.perf_counter() - t0
        return self.outcome

    # --------------------------------------------------------- constraints
    @property
    def editor(self):
        return self.session.editor

    def vertex_of(self, frame: int, joint: str) -> int:
        """Global graph vertex of (frame, joint) in the current editor."""
        return self.editor.vertex(frame - self.session.graph_frames[0], joint)

    def local_vertex(self, joint: str) -> int:
        """The graph vertex (within a frame) of a joint, by name (merged joints share one)."""
        return int(self.editor.graph.joint_vertex[self.motion.skeleton.index(joint)])

    def joint_name_of_vertex(self, local_vertex: int) -> str:
        """The joint a graph vertex (within a frame) is saved as."""
        return self.motion.skeleton.names[int(self.editor.graph.vertex_joint[local_vertex])]

    def find(self, frame: int, joint: str) -> int | None:
        """Index of the single-frame constraint on (frame, joint), if any."""
        vertex = self.local_vertex(joint)
        for i, c in enumerate(self.constraints):
            if c.get("frame") == frame and "joint" in c and \
                    self.local_vertex(c["joint"]) == vertex and ("offset" in c or "fixed" in c
                                                                 or "position" in c):
                return i
        return None

    def _snapshot(self) -> dict:
        return copy.deepcopy({"constraints": self.constraints, "distances": self.distances,
                              "world": self.world, "path": self.path})

    def _restore(self, snapshot: dict) -> None:
        self.constraints = snapshot["constraints"]
        self.distances = snapshot["distances"]
        self.world = snapshot["world"]
        self._set_path(snapshot["path"])

    # ---------------------------------------------------------------- path
    def _walk(self) -> None:
        """The clip the constraints are relative to: as read, or walked along the path."""
        self.motion = self.clip_motion if self.path is None else \
            follow_path(self.clip_motion, self.path)[0]
        self.positions = self.motion.positions()
        self.session = None     # another clip under the constraints: a new solve

    def _set_path(self, path) -> None:
        same = (path is None and self.path is None) or (
            path is not None and self.path is not None and np.array_equal(path, self.path))
        if not same:
            self.path = None if path is None else np.array(path, dtype=np.float64)
            self._walk()

    def ground_track(self) -> np.ndarray:
        """The root's path on the ground, (n, 3) (heights 0): the clip's own ground track
        (:func:`motionlap.toolkit.ground_path.smoothed_track`, a point per frame), or the
        path it was given."""
        if self.path is not None:
            return self.path.copy()
        if self._own_track is None:     # the clip as read never changes: once a session
            self._own_track = smoothed_track(self.clip_motion.positions()[:, 0],
                                             self.clip_motion.frame_time,
                                             np.array([0.0, 1.0, 0.0]))
        return self._own_track.copy()

    def set_path(self, points) -> None:
        """Walk the clip along ``points`` ((n, 3), heights ignored; None: its own track),
        undoably, and re-solve the constraints on that walk."""
        self.checkpoint()
        try:
            self._set_path(points)
        except Exception:
            self._restore(self.undo_stack.pop())    # a path it cannot walk leaves no trace
            raise
        self.solve(fresh=True)
        self.autosave()

    def checkpoint(self) -> None:
        """Remember the constraints and the world before a change (for undo)."""
        self.undo_stack.append(self._snapshot())
        self.redo_stack.clear()

    def set_offset(self, frame: int, joint: str, offset, commit: bool = False) -> None:
        """Create or move the constraint on (frame, joint) to ``offset`` from the original."""
        i = self.find(frame, joint)
        entry = {"joint": joint, "frame": int(frame), "offset": [float(x) for x in offset]}
        if i is None:
            self.constraints.append(entry)
        else:
            self.constraints[i] = entry
        self.solve(fresh=commit, preview=not commit)
        if commit:
            self.autosave()

    def toggle_pin(self, frame: int, joint: str) -> None:
        """Pin (fixed) an unconstrained vertex; unpin a constrained one."""
        self.checkpoint()
        i = self.find(frame, joint)
        if i is None:
            self.constraints.append({"joint": joint, "frame": int(frame), "fixed": True})
        else:
            del self.constraints[i]
        self.solve()
        self.autosave()

    def remove(self, frame: int, joint: str) -> bool:
        """Remove the constraint on (frame, joint); False if there was none."""
        i = self.find(frame, joint)
        if i is None:
            return False
        self.checkpoint()
        del self.constraints[i]
        self.solve()
        self.autosave()
        return True

    def _step_history(self, source: list, target: list) -> bool:
        """Take the state from ``source``, keeping the current one on ``target``."""
        if not source:
            return False
        target.append(self._snapshot())
        self._restore(source.pop())
        self.solve(fresh=True)
        self.autosave()
        return True

    def undo(self) -> bool:
        return self._step_history(self.undo_stack, self.redo_stack)

    def redo(self) -> bool:
        return self._step_history(self.redo_stack, self.undo_stack)

    def set_contacts(self, keep: bool) -> None:
        """Keep the foot contacts (``"contacts": "keep"``) or not (``"off"``), undoably,
        and re-solve."""
        mode = "keep" if keep else "off"
        if mode == self.world["contacts"]:
            return
        self.checkpoint()
        self.world["contacts"] = mode
        self.solve(fresh=True)
        self.autosave()

    def set_setting(self, path: tuple[str, ...], value) -> None:
        """Change a setting (``("weights", "position")``, ``("rotation",)``...) and re-solve."""
        target = self.settings
        for k in path[:-1]:
            target = target[k]
        target[path[-1]] = value
        self.solve()
        self.autosave()

    def control_points(self) -> list[tuple[int, int, bool]]:
        """(frame, local vertex, moving) of every single-joint constraint."""
        out = []
        for c in self.constraints:
            if "joint" not in c:
                continue
            frames = [c["frame"]] if "frame" in c else range(c["frames"][0], c["frames"][1] + 1)
            moving = ("offset" in c and any(abs(x) > 0 for x in c["offset"])) or "position" in c
            for f in frames:
                out.append((int(f), self.local_vertex(c["joint"]), bool(moving)))
        return out

    # ---------------------------------------------------------- saving
    def autosave(self) -> None:
        """Write the session to ``NAME.autosave.json`` (every committed change)."""
        write_text_atomic(self.paths["autosave"], dumps(self.document()))

    def save(self, view: dict | None = None) -> dict[str, Path]:
        """Save EDITS.json and the edited BVH (and the camera), atomically.

        The BVH is the edit solved afresh (:meth:`solve`), as ``motionlap edit``
        solves the saved EDITS.json: after a drag the live session can end a
        little elsewhere (a quarter of a CMU unit was seen). The session goes
        on from the fresh solve, so the window shows what was saved.
        """
        from motionlap.toolkit.fitting import motion_from_positions

        self.solve(fresh=True)
        out = self.outcome
        changed = np.flatnonzero(np.any(out.positions != out.original, axis=(1, 2)))
        written = motion_from_positions(self.motion, out.positions, changed)
        files = [(os.fspath(self.paths["edits"]), dumps(self.document())),
                 (os.fspath(self.paths["bvh"]), written)]
        if view is not None:
            files.append((os.fspath(self.paths["view"]), dumps(view)))
        write_outputs(files)
        return self.paths


def autosaved_document(clip, out_dir=None) -> dict | None:
    """The autosaved session of a clip when it is newer than its last save, else None."""
    paths = output_paths(clip, out_dir)
    auto = paths["autosave"]
    if not auto.exists():
        return None
    if paths["edits"].exists() and paths["edits"].stat().st_mtime >= auto.stat().st_mtime:
        return None
    try:
        return json.loads(auto.read_text())
    except (OSError, json.JSONDecodeError):
        return None
