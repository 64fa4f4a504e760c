"""``motionlap bench --viewer`` inside the window: what the viewer measures of itself.

The bench starts ``motionlap view --bench-json OUT`` (:mod:`motionlap.viewer.bench`);
the window then hands its timer ticks to a :class:`WindowBench`, which warms up,
plays the chunk for :data:`BENCH_PLAY_SECONDS` counting the frames Mesa presents
(:func:`presented_rows`), drags the right foot for :data:`BENCH_DRAG_STEPS` steps with
the contacts kept and as many without, writes the numbers and closes the window.
"""
from __future__ import annotations

import os
import re
import time

import numpy as np

from motionlap.toolkit.atomic import write_text_atomic
from motionlap.toolkit.contacts import foot_joints
from motionlap.toolkit.jsonio import dumps

BENCH_WARMUP_SECONDS = 1.5
BENCH_PLAY_SECONDS = 10.0
BENCH_DRAG_STEPS = 30


def presented_rows() -> list[float] | None:
    """Frames per second Mesa has reported so far, one value per sampling period.

    The viewer cannot see when the renderer presents a frame (a tick that asks
    for a redraw is not a frame on screen: a busy software renderer drops
    most of them). Mesa counts presents when asked: ``GALLIUM_HUD=fps`` with
    ``GALLIUM_HUD_DUMP_DIR`` (OpenGL), or the ``VK_LAYER_MESA_overlay`` layer
    with an ``output_file`` (Vulkan). Both write a row per period as it ends.
    None when neither is set up, [] before the first row.
    """
    candidates = []   # (path, column of the frames per second)
    if os.environ.get("GALLIUM_HUD_DUMP_DIR"):
        candidates.append((os.path.join(os.environ["GALLIUM_HUD_DUMP_DIR"], "fps"), 0))
    overlay = re.search(r"output_file=([^,]+)", os.environ.get("VK_LAYER_MESA_OVERLAY_CONFIG", ""))
    if overlay and "VK_LAYER_MESA_overlay" in os.environ.get("VK_INSTANCE_LAYERS", ""):
        candidates.append((overlay.group(1), 2))
    if not candidates:
        return None
    # only the backend in use writes its file
    path, column = next(((p, c) for p, c in candidates if os.path.exists(p)), candidates[0])
    rows = []
    try:
        with open(path) as fh:
            for line in fh:
                try:
                    rows.append(float(line.split(",")[column]))
                except (ValueError, IndexError):   # the header
                    pass
    except OSError:
        return []
    return rows


class WindowBench:
    """The bench's phases over an :class:`~motionlap.viewer.app.EditorWindow`, one per tick.

    Parameters
    ----------
    window : EditorWindow
    path : str
        The JSON file the numbers go to (written atomically, then the window closes).
    """

    def __init__(self, window, path: str):
        self.window = window
        self.path = path
        self.state = {"phase": "warmup", "t0": time.perf_counter(), "n": 0}

    def tick(self) -> bool:
        """Warm up, play for BENCH_PLAY_SECONDS (one clip frame per tick), then drag."""
        st = self.state
        phase = {"warmup": self._warmup, "play": self._play,
                 "drag": self._drag}.get(st["phase"])
        if phase is None:
            return False
        phase(st, time.perf_counter())
        return True

    def _warmup(self, st, now):
        if now - st["t0"] > BENCH_WARMUP_SECONDS:
            st.update(phase="play", t0=now, n=0, stamps=[now], rows=presented_rows())

    def _play(self, st, now):
        """One clip frame per tick; after BENCH_PLAY_SECONDS, the rates and on to the drag."""
        a, b = self.window.session.frames
        self.window.frame = a + (self.window.frame - a + 1) % (b - a + 1)
        self.window._refresh_frame()
        st["n"] += 1
        st["stamps"].append(time.perf_counter())
        if now - st["t0"] >= BENCH_PLAY_SECONDS:
            st["result"] = self._playback(st, now)
            st.update(phase="drag", drag={})

    def _playback(self, st, now) -> dict:
        gaps = np.diff(st["stamps"])
        rows = presented_rows()
        # the first period after the start straddles the warm-up
        played = rows[len(st["rows"] or []) + 1:] if rows is not None else []
        return {"tick_fps": st["n"] / (now - st["t0"]),
                "tick_ms_median": float(1e3 * np.median(gaps)),
                "present_fps": float(np.mean(played)) if len(played) else None,
                "present_fps_min": float(np.min(played)) if len(played) else None,
                "present_periods": len(played),
                "backend": self.window.backend}

    def _drag(self, st, now):
        """Move the right foot mid-chunk a little further each tick, BENCH_DRAG_STEPS steps
        with the contacts kept, then as many with them off; then write."""
        s = self.window.session
        sk = s.motion.skeleton
        if not st["drag"]:
            s.set_contacts(True)
            st["drag"] = {"keep": [], "off": []}
            st["joint"] = sk.names[foot_joints(sk).get("right", [sk.num_joints - 1])[0]]
        mode = "keep" if len(st["drag"]["keep"]) < BENCH_DRAG_STEPS else "off"
        if mode == "off" and s.keeps_contacts:
            s.set_contacts(False)
        steps = st["drag"][mode]
        f = (s.frames[0] + s.frames[1]) // 2
        joint = st["joint"]
        h = sk.height()
        n = len(steps)
        t = time.perf_counter()
        s.set_offset(f, joint, [0.0, 0.002 * h * n, 0.001 * h * n])
        self.window._refresh_solution()
        self.window._refresh_frame()
        out = s.outcome
        steps.append((1e3 * (time.perf_counter() - t), 1e3 * s.last_solve_s,
                      out.kept.iterations if out.kept is not None else 0, len(out.planted)))
        if mode == "off" and len(steps) >= BENCH_DRAG_STEPS:
            self._write(st)

    @staticmethod
    def _drag_numbers(steps, suffix="") -> dict:
        """Medians of one drag (its first step, a refactor after a new constraint, left out)."""
        x = np.array(steps[1:], dtype=float)
        return {f"drag_step_ms_median{suffix}": float(np.median(x[:, 0])),
                f"drag_step_ms_max{suffix}": float(np.max(x[:, 0])),
                f"drag_solve_ms_median{suffix}": float(np.median(x[:, 1])),
                f"drag_iterations_median{suffix}": float(np.median(x[:, 2])),
                f"drag_planted_runs{suffix}": int(np.median(x[:, 3]))}

    def _write(self, st):
        w = self.window
        s = w.session
        width, height = w.window.size.width, w.window.size.height
        result = dict(st["result"], **self._drag_numbers(st["drag"]["keep"]),
                      **self._drag_numbers(st["drag"]["off"], "_contacts_off"), **{
                          "vertices": s.editor.n, "frames": s.frames[1] - s.frames[0] + 1,
                          "joints": s.motion.skeleton.num_joints,
                          "ghost_every": w.ghost_every, "window": [width, height],
                          "renderer": w.renderer, "software_renderer": w.software})
        write_text_atomic(self.path, dumps(result))
        self.window._quit()
