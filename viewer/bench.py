"""``motionlap bench --viewer``: the real viewer window, its presented frame rate and drag time.

Registered as the ``viewer`` section of ``motionlap bench`` (entry-point group
``motionlap.bench``).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from toolkit.bench import LONG_CLIP, BenchSection
from toolkit.paths import shared_file

from .xdisplay import free_display, wait_for_display

TARGETS = {"present_fps": 30.0, "drag_step_ms": 50.0}

VIEWER_RUNS = (  # name, frames of the chunk, window size
    ("playback_1000_frames", "0:999", (1280, 800)),
    ("playback_1000_frames_640x400", "0:999", (640, 400)),
    ("drag_10000_vertices", "0:356", (1280, 800)),
)


def run_viewer_bench(clip: Path, log, runs: int = 3) -> dict:
    """Presented frame rate and drag-step time of the real viewer window.

    Runs ``motionlap view --bench-json`` (a 1,000-frame chunk with ghosts and
    trajectories for playback, at the default window size and a small one; a
    ~10,000-vertex chunk for the drag), on the current display or on a private
    Xvfb when there is none. Frames on screen are counted by Mesa
    (``GALLIUM_HUD`` for OpenGL, the ``VK_LAYER_MESA_overlay`` layer for
    Vulkan): a tick that asks for a redraw is not a presented frame.
    """
    env = dict(os.environ)
    xvfb = None
    if not env.get("DISPLAY"):
        if shutil.which("Xvfb") is None:
            return {"skipped": "no display and no Xvfb (apt-get install xvfb)"}
        n = free_display()
        xvfb = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1280x800x24", "-nolisten",
                                 "tcp"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait_for_display(n)
        env["DISPLAY"] = f":{n}"
    results = {}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for name, frames, (width, height) in VIEWER_RUNS:
                done = []
                for k in range(runs):
                    log(f"  viewer: {name} (run {k + 1}/{runs})")
                    out = Path(tmp) / f"{name}{k}.json"
                    counts = Path(tmp) / f"{name}{k}"
                    counts.mkdir()
                    run_env = dict(env, GALLIUM_HUD="fps", GALLIUM_HUD_PERIOD="0.5",
                                   GALLIUM_HUD_VISIBLE="false",
                                   GALLIUM_HUD_DUMP_DIR=os.fspath(counts),
                                   VK_INSTANCE_LAYERS="VK_LAYER_MESA_overlay",
                                   VK_LAYER_MESA_OVERLAY_CONFIG="no_display,fps,"
                                   "fps_sampling_period=500,output_file="
                                   + os.fspath(counts / "overlay.csv"))
                    r = subprocess.run([sys.executable, "-m", "toolkit.cli", "view",
                                        os.fspath(clip), "--frames", frames, "--restore", "no",
                                        "--width", str(width), "--height", str(height),
                                        "--out", tmp, "--bench-json", os.fspath(out)],
                                       env=run_env, capture_output=True, text=True, timeout=600)
                    if r.returncode != 0 or not out.exists():
                        done.append({"error": (r.stderr or r.stdout).strip().splitlines()[-1:]})
                        continue
                    done.append(json.loads(out.read_text()))
                ok = [x for x in done if "error" not in x]
                results[name] = {"runs": done}
                if ok:
                    for key in ("present_fps", "present_fps_min", "tick_fps",
                                "drag_step_ms_median", "drag_step_ms_max"):
                        values = [x[key] for x in ok if x.get(key) is not None]
                        results[name][key] = float(np.median(values)) if values else None
                    for key in ("vertices", "window", "backend"):
                        results[name][key] = ok[0][key]
    finally:
        if xvfb is not None:
            xvfb.terminate()
            xvfb.wait(timeout=10)
    return results


def bench_viewer(quick: bool, clip: Path, log) -> dict:
    """The viewer section: on the long CMU clip when ../shared has it, else on ``clip``."""
    results = run_viewer_bench(shared_file(*LONG_CLIP) or clip, log)
    play = results.get("playback_1000_frames", {})
    small = results.get("playback_1000_frames_640x400", {})
    drag = results.get("drag_10000_vertices", {})
    results["targets"] = dict(TARGETS)
    results["targets_met"] = {
        "present_fps": bool((play.get("present_fps") or 0) >= TARGETS["present_fps"]),
        "present_fps_640x400": bool((small.get("present_fps") or 0) >= TARGETS["present_fps"]),
        "drag_step_ms": bool((drag.get("drag_step_ms_median") or 1e9) <= TARGETS["drag_step_ms"])}
    return results


SECTION = BenchSection("viewer", "also time the viewer window (playback, drag; uses Xvfb if "
                       "no display)", bench_viewer)
