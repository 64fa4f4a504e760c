"""``motionlap bench``: the speed targets, measured side by side (JSON output).

For each graph size: build, factor, one 3-column solve, one full update
(new targets, every bone iteration until the tolerance), the naive way
(``spsolve`` from scratch at every solve of an update) with the ratio, the
physical limit of a solve (the factor's bytes read twice at the measured
memory bandwidth) with the ratio, and a drag that pins one more vertex
(Woodbury update) against a refactor. BVH loading is timed against
``bvhio`` on the same file when it is installed.
"""
from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from .factor import single_thread_blas

REPO_ROOT = Path(__file__).resolve().parent.parent
SHARED_MOCAP = REPO_ROOT.parent / "shared" / "mocap"


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def memory_bandwidth(nbytes: int = 256 * 2 ** 20, repeats: int = 5) -> float:
    """Sustained copy bandwidth in bytes/s (read + write counted)."""
    a = np.ones(nbytes // 8)
    b = np.empty_like(a)
    t = _median_time(lambda: np.copyto(b, a), repeats)
    return 2 * a.nbytes / t


def _tile(positions: np.ndarray, frames: int) -> np.ndarray:
    """A long clip from a short one, played forward then backward (no jumps)."""
    reps = int(np.ceil(frames / len(positions)))
    parts = [positions if i % 2 == 0 else positions[::-1] for i in range(reps)]
    return np.concatenate(parts)[:frames]


def bench_graph(motion, vertices_target: int, repeats: int, naive: bool, log) -> dict:
    """Measure one graph size built from ``motion`` (tiled to the size)."""
    from scipy.sparse.linalg import spsolve

    from .graph import skeleton_graph
    from .solver import MotionLaplacianEditor, SolverSettings

    sk = motion.skeleton
    P0 = motion.positions()
    Jg = skeleton_graph(sk, P0).num_vertices
    frames = max(int(round(vertices_target / Jg)), 3)
    P = _tile(P0, frames)
    h = sk.height()
    settings = SolverSettings(iterations=50)  # default tolerance: RDE <= 1e-5
    foot = sk.index("RightFoot")

    def build():
        return MotionLaplacianEditor(sk, P, settings)

    log(f"  {frames} frames x {Jg} graph joints: build")
    build_s = _median_time(build, repeats)
    ed = build()
    fixed = np.concatenate([np.arange(Jg), (frames - 1) * Jg + np.arange(Jg)])
    verts = np.concatenate([fixed, [ed.vertex(frames // 2, foot)]])
    targets = ed.original[verts].copy()

    def factor():
        ed._factor = None
        ed._factored_diag = None
        ed.set_constraints(verts, targets)

    log("  factor")
    factor_s = _median_time(factor, repeats)
    B = np.ascontiguousarray(ed.original)
    with single_thread_blas():
        log("  solve")
        solve_s = _median_time(lambda: ed.factor.solve(B), max(repeats * 5, 5))
    # a drag: new targets each time, all iterations
    offsets = np.linspace(0.02, 0.1, 5) * h
    updates, iters, rdes = [], [], []
    log("  update")
    for k in range(max(repeats, 3)):
        t = targets.copy()
        t[-1] += [0.0, offsets[k % len(offsets)], 0.5 * offsets[k % len(offsets)]]
        ed.set_targets(t)
        t0 = time.perf_counter()
        r = ed.solve()
        updates.append(time.perf_counter() - t0)
        iters.append(r.iterations)
        rdes.append(r.rde_history[-1])
    update_s = statistics.median(updates)
    bandwidth = memory_bandwidth()
    factor_bytes = ed.factor.base.nbytes
    limit_s = 2 * factor_bytes / bandwidth
    naive_out = {}
    if naive:
        # the naive way: assemble and spsolve from scratch at every solve of the update
        log("  naive spsolve update")
        n_solves = int(np.median(iters)) + 1
        A = ed.normal_matrix().tocsc()
        t0 = time.perf_counter()
        for _ in range(n_solves):
            spsolve(A, B)
        naive_s = time.perf_counter() - t0
        naive_out["naive_update_s"] = naive_s
        naive_out["naive_over_update"] = naive_s / update_s
    # pin one more vertex during the drag: Woodbury on the cached factor
    hand = ed.vertex(frames // 3, sk.index("LeftHand"))
    v2 = np.concatenate([verts, [hand]])
    t2 = np.concatenate([targets, ed.original[[hand]]])
    ed.set_constraints(verts, targets)
    t0 = time.perf_counter()
    ed.set_constraints(v2, t2)
    ed.solve()
    add_vertex_update_s = time.perf_counter() - t0
    low_rank = ed.factor.rank
    out = {
        "frames": frames, "graph_joints": Jg, "vertices": ed.n,
        "factorization": ed.factor.base.kind,
        "bandwidth": int(getattr(ed.factor.base, "bandwidth", -1)),
        "build_s": build_s, "factor_s": factor_s, "build_factor_s": build_s + factor_s,
        "solve_s": solve_s, "update_s": update_s, "update_iterations": int(np.median(iters)),
        "update_rde": float(max(rdes)),
        "factor_bytes": int(factor_bytes), "memory_bandwidth_GBps": bandwidth / 1e9,
        "solve_physical_limit_s": limit_s, "solve_over_limit": solve_s / limit_s,
        "add_vertex_update_s": add_vertex_update_s, "add_vertex_low_rank": int(low_rank),
        "add_vertex_refactor_s": factor_s,
        **naive_out,
    }
    return out


def bench_bvh_load(path: Path, repeats: int) -> dict:
    from .bvh import read_bvh

    read_bvh(path)
    out = {"file": path.name, "bytes": path.stat().st_size,
           "motionlap_s": _median_time(lambda: read_bvh(path), repeats)}
    try:
        import bvhio
    except ImportError:
        out["bvhio_s"] = None
        out["bvhio_note"] = "bvhio not installed (pip install 'motionlap[bench]')"
        return out
    out["bvhio_s"] = _median_time(lambda: bvhio.readAsBvh(str(path)), max(repeats // 2, 1))
    out["bvhio_over_motionlap"] = out["bvhio_s"] / out["motionlap_s"]
    return out


# X servers put their sockets and lock files here (fixed by X11, not configurable)
X11_SOCKETS = Path("/tmp") / ".X11-unix"
X11_LOCKS = Path("/tmp")


def free_display(first: int = 150) -> int:
    """A display number no X server uses (no socket, no lock file)."""
    for n in range(first, first + 100):
        if not (X11_SOCKETS / f"X{n}").exists() and not (X11_LOCKS / f".X{n}-lock").exists():
            return n
    raise RuntimeError("no free X display number")


def wait_for_display(n: int, timeout: float = 5.0) -> None:
    """Until the X server of display ``n`` has made its socket."""
    end = time.time() + timeout
    while not (X11_SOCKETS / f"X{n}").exists() and time.time() < end:
        time.sleep(0.05)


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
    import json
    import shutil
    import subprocess
    import tempfile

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


def run_bench(quick: bool = False, clip: str | None = None, progress: bool = True,
              viewer: bool = False) -> dict:
    """Run every measurement; returns the JSON-ready dictionary."""
    from .bvh import read_bvh
    from .errors import MotionlapError

    def log(msg):
        if progress:
            print(f"bench: {msg}", file=sys.stderr, flush=True)

    if clip is None:
        walk = SHARED_MOCAP / "cmu_02_01_walk.bvh"
        clip = walk if walk.exists() else REPO_ROOT / "data" / "walk.bvh"
    clip = Path(clip)
    if not clip.exists():
        raise MotionlapError("no clip to benchmark on: pass --clip", clip)
    motion = read_bvh(clip)
    # the CMU files start with a T-pose reference frame: bench the motion
    if motion.num_frames > 2:
        motion = motion.slice(1, motion.num_frames)
    repeats = 3 if quick else 7
    results = {
        "machine": {"cpu_count": os.cpu_count(), "python": platform.python_version(),
                    "numpy": np.__version__, "platform": platform.platform()},
        "clip": os.fspath(clip),
        "targets": {"paper_size": {"build_factor_s": 0.030, "solve_s": 0.002, "update_s": 0.015},
                    "large": {"build_factor_s": 1.0, "solve_s": 0.100, "update_s": 1.0},
                    "bvh_load_1MB_s": 0.1},
    }
    log("paper size (~2,900 vertices, the paper's Table 1)")
    results["paper_size"] = bench_graph(motion, 2910, repeats * 3, True, log)
    log("large (~124,000 vertices: 31 joints x 4,000 frames)")
    results["large"] = bench_graph(motion, 124_000, max(repeats // 2, 2), not quick, log)
    big = SHARED_MOCAP / "cmu_131_02_start_walk_stop.bvh"
    log("BVH load")
    results["bvh_load"] = bench_bvh_load(big if big.exists() else clip, repeats)
    if viewer:
        long_clip = SHARED_MOCAP / "cmu_131_02_start_walk_stop.bvh"
        log("viewer (Open3D window)")
        results["viewer"] = run_viewer_bench(long_clip if long_clip.exists() else clip, log)
        results["targets"]["viewer"] = {"present_fps": 30.0, "drag_step_ms": 50.0}
    met = {}
    for size in ("paper_size", "large"):
        r, t = results[size], results["targets"][size]
        met[size] = {k: bool(r[k] <= v) for k, v in t.items()}
    if viewer:
        v, t = results["viewer"], results["targets"]["viewer"]
        play, drag = v.get("playback_1000_frames", {}), v.get("drag_10000_vertices", {})
        met["viewer"] = {
            "present_fps": bool((play.get("present_fps") or 0) >= t["present_fps"]),
            "present_fps_640x400": bool((v.get("playback_1000_frames_640x400", {})
                                         .get("present_fps") or 0) >= t["present_fps"]),
            "drag_step_ms": bool((drag.get("drag_step_ms_median") or 1e9) <= t["drag_step_ms"])}
    results["targets_met"] = met
    return results
