"""``motionlap bench --viewer``: the real viewer window, its presented frame rate and drag time.

Registered as the ``viewer`` section of ``motionlap bench`` (entry-point group
``motionlap.bench``).
"""
from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from motionlap.toolkit.bench import LONG_CLIP, MANY_JOINTS_CLIP, BenchSection
from motionlap.toolkit.paths import shared_file

from .xdisplay import virtual_display

TARGETS = {"present_fps": 30.0, "drag_step_ms": 16.0}

VIEWER_RUNS = (  # name, frames of the chunk, window size (None: the renderer's default),
    # the clip (None: the bench's; else a shared file, the run left out without it)
    ("playback_1000_frames", "0:999", None, None),
    ("playback_1000_frames_1280x800", "0:999", (1280, 800), None),
    ("drag_10000_vertices", "0:356", None, None),
    ("drag_many_joints_10000_vertices", "0:199", None, MANY_JOINTS_CLIP),
)
#: What each run reports, summarised over the runs by their median.
NUMBERS = ("present_fps", "present_fps_min", "tick_fps",
           "drag_step_ms_median", "drag_step_ms_max", "drag_solve_ms_median",
           "drag_iterations_median", "drag_step_ms_median_contacts_off",
           "drag_step_ms_max_contacts_off", "drag_solve_ms_median_contacts_off")


def _mesa_counters(env: dict, counts: Path) -> dict:
    """``env`` with Mesa counting presented frames into ``counts`` (OpenGL and Vulkan)."""
    return dict(env, GALLIUM_HUD="fps", GALLIUM_HUD_PERIOD="0.5", GALLIUM_HUD_VISIBLE="false",
                GALLIUM_HUD_DUMP_DIR=os.fspath(counts),
                VK_INSTANCE_LAYERS="VK_LAYER_MESA_overlay",
                VK_LAYER_MESA_OVERLAY_CONFIG="no_display,fps,fps_sampling_period=500,output_file="
                + os.fspath(counts / "overlay.csv"))


def _bench_once(clip: Path, frames: str, size, env: dict, tmp: str, name: str) -> dict:
    """One ``motionlap view --bench-json`` run: its JSON, or ``{"error": [last line]}``."""
    out = Path(tmp) / f"{name}.json"
    counts = Path(tmp) / name
    counts.mkdir()
    flags = [] if size is None else ["--size", f"{size[0]}x{size[1]}"]
    r = subprocess.run([sys.executable, "-m", "motionlap.toolkit.cli", "view", os.fspath(clip),
                        "--frames", frames, "--restore", "no", *flags, "--out", tmp,
                        "--bench-json", os.fspath(out)],
                       env=_mesa_counters(env, counts), capture_output=True, text=True,
                       timeout=600)
    if r.returncode != 0 or not out.exists():
        return {"error": (r.stderr or r.stdout).strip().splitlines()[-1:]}
    return json.loads(out.read_text())


def _medians(done: list[dict]) -> dict:
    """The runs, and the median of each number over the runs that worked."""
    ok = [x for x in done if "error" not in x]
    summary = {"runs": done}
    if ok:
        for key in NUMBERS:
            values = [x[key] for x in ok if x.get(key) is not None]
            summary[key] = float(np.median(values)) if values else None
        for key in ("vertices", "window", "backend", "renderer", "software_renderer"):
            summary[key] = ok[0].get(key)
    return summary


@contextlib.contextmanager
def _some_display(env: dict):
    """Yield ``env`` with a display: the current one, else a private Xvfb for the block.

    Yields None when there is neither a display nor Xvfb.
    """
    if env.get("DISPLAY"):
        yield env
        return
    if shutil.which("Xvfb") is None:
        yield None
        return
    with virtual_display() as display:
        yield dict(env, DISPLAY=display)


def run_viewer_bench(clip: Path, log, runs: int = 3) -> dict:
    """Presented frame rate and drag-step time of the real viewer window.

    Runs ``motionlap view --bench-json`` (a 1,000-frame chunk with ghosts and
    trajectories for playback, at the size the window picks for its renderer
    and at 1280x800; a ~10,000-vertex chunk for the drag, the contacts kept
    and then off), on the current display or on a private Xvfb when there is
    none; and a drag on a 164-joint rig (its still joints carried) when
    ../shared has it. Frames on screen are counted by Mesa (``GALLIUM_HUD`` for OpenGL,
    the ``VK_LAYER_MESA_overlay`` layer for Vulkan): a tick that asks for a
    redraw is not a presented frame.
    """
    results = {}
    with _some_display(dict(os.environ)) as env:
        if env is None:
            return {"skipped": "no display and no Xvfb (apt-get install xvfb)"}
        with tempfile.TemporaryDirectory() as tmp:
            for name, frames, size, parts in VIEWER_RUNS:
                path = clip if parts is None else shared_file(*parts)
                if path is None:
                    continue
                done = []
                for k in range(runs):
                    log(f"  viewer: {name} (run {k + 1}/{runs})")
                    done.append(_bench_once(path, frames, size, env, tmp, f"{name}{k}"))
                results[name] = _medians(done)
    return results


def bench_viewer(quick: bool, clip: Path, log) -> dict:
    """The viewer section: on the long CMU clip when ../shared has it, else on ``clip``."""
    # quick: one run of each instead of the median of three
    results = run_viewer_bench(shared_file(*LONG_CLIP) or clip, log, runs=1 if quick else 3)
    play = results.get("playback_1000_frames", {})
    drag = results.get("drag_10000_vertices", {})
    kept, off = drag.get("drag_step_ms_median"), drag.get("drag_step_ms_median_contacts_off")
    # the cost of keeping the contacts, where a drag spends it
    results["drag_contacts"] = {
        "kept_ms_median": kept, "off_ms_median": off,
        "extra_ms": None if kept is None or off is None else kept - off,
        "solve_kept_ms_median": drag.get("drag_solve_ms_median"),
        "solve_off_ms_median": drag.get("drag_solve_ms_median_contacts_off")}
    results["targets"] = dict(TARGETS)
    results["targets_met"] = {
        "present_fps": bool((play.get("present_fps") or 0) >= TARGETS["present_fps"]),
        "drag_step_ms": bool((kept or 1e9) <= TARGETS["drag_step_ms"])}
    return results


SECTION = BenchSection("viewer", "also time the viewer window (playback, drag; uses Xvfb if "
                       "no display)", bench_viewer)
