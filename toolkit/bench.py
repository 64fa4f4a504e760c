"""``motionlap bench``: the speed targets, measured side by side (JSON output).

For each graph size: build, factor, one 3-column solve, one full update
(new targets, every bone iteration until the tolerance), the naive way
(``spsolve`` from scratch at every solve of an update) with the ratio, the
physical limit of a solve (the factor's bytes read twice at the measured
memory bandwidth) with the ratio, and a drag that pins one more vertex
(Woodbury update) against a refactor; an edit with contacts and the ground
kept against the same edit without (:func:`bench_kept_edits`). BVH loading
is timed here; ``bench --peers``
(the evaluation layer) times ``bvhio`` on the same file.

The other layers add their own sections (``bench --skin``, ``bench --viewer``)
through the ``motionlap.bench`` entry-point group: each entry is a
:class:`BenchSection`, its name the flag.
"""
from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import Callable

import numpy as np

from .factor import single_thread_blas
from .paths import BUNDLED_CLIP, shared_file

BENCH_GROUP = "motionlap.bench"
#: the CMU walk the solver is timed on (the bundled walk when ../shared is absent)
BENCH_CLIP = ("mocap", "cmu_02_01_walk.bvh")
#: the 0.9 MB clip BVH loading is timed on
LONG_CLIP = ("mocap", "cmu_131_02_start_walk_stop.bvh")
#: 164 joints (face, fingers, toes; 212 with End Sites): CMU 05_01 in a Daz-friendly rig
MANY_JOINTS_CLIP = ("mocap", "dialects", "cmu_05_01_walk_daz_friendly.bvh")


@dataclass
class BenchSection:
    """A layer's part of ``motionlap bench``, registered as a ``motionlap.bench`` entry point.

    Attributes
    ----------
    key : str
        Where its results go in the bench JSON (``results[key]``).
    help : str
        Help of its flag (the entry point's name: ``--skin``, ``--viewer``).
    run : callable (quick: bool, clip: Path, log: callable) -> dict
        The measurements. A ``"targets"`` and a ``"targets_met"`` entry of the
        result are moved beside the core's (``results["targets"][key]``...).
    """

    key: str
    help: str
    run: Callable[[bool, Path, Callable[[str], None]], dict]


def bvh_load_clip(clip: Path) -> Path:
    """The file BVH loading is timed on: the long CMU clip, else the bench clip."""
    return shared_file(*LONG_CLIP) or clip


def bench_sections() -> dict[str, BenchSection]:
    """Flag name -> :class:`BenchSection` of every installed layer."""
    return {ep.name: ep.load() for ep in sorted(entry_points(group=BENCH_GROUP),
                                                key=lambda e: e.name)}


def median_time(fn, repeats: int) -> float:
    """Median wall time of ``repeats`` calls of ``fn()``, in seconds."""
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
    t = median_time(lambda: np.copyto(b, a), repeats)
    return 2 * a.nbytes / t


def _tile(positions: np.ndarray, frames: int) -> np.ndarray:
    """A long clip from a short one, played forward then backward (no jumps)."""
    reps = int(np.ceil(frames / len(positions)))
    parts = [positions if i % 2 == 0 else positions[::-1] for i in range(reps)]
    return np.concatenate(parts)[:frames]


def bench_graph(motion, vertices_target: int, repeats: int, naive: bool, log) -> dict:
    """Measure one graph size built from ``motion`` (tiled to the size)."""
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
    build_s = median_time(build, repeats)
    ed = build()
    fixed = np.concatenate([np.arange(Jg), (frames - 1) * Jg + np.arange(Jg)])
    verts = np.concatenate([fixed, [ed.vertex(frames // 2, foot)]])
    targets = ed.original[verts].copy()

    def factor():
        ed._factor = None
        ed._factored_diag = None
        ed.set_constraints(verts, targets)

    log("  factor")
    factor_s = median_time(factor, repeats)
    B = np.ascontiguousarray(ed.original)
    with single_thread_blas():
        log("  solve")
        solve_s = median_time(lambda: ed.factor.solve(B), max(repeats * 5, 5))
    log("  update")
    update_s, iters, rdes = _time_drag(ed, targets, h, max(repeats, 3))
    bandwidth = memory_bandwidth()
    factor_bytes = ed.factor.base.nbytes
    limit_s = 2 * factor_bytes / bandwidth
    naive_out = {}
    if naive:
        log("  naive spsolve update")
        naive_s = _time_naive_update(ed, B, int(np.median(iters)) + 1)
        naive_out = {"naive_update_s": naive_s, "naive_over_update": naive_s / update_s}
    hand = ed.vertex(frames // 3, sk.index("LeftHand"))
    add_vertex_update_s, low_rank = _time_add_vertex(ed, verts, targets, hand)
    return {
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


def _time_drag(ed, targets: np.ndarray, height: float, repeats: int):
    """A drag: new targets for the last control vertex each time, every bone iteration.

    Returns (median update time, iterations of each update, final RDE of each).
    """
    offsets = np.linspace(0.02, 0.1, 5) * height
    updates, iters, rdes = [], [], []
    for k in range(repeats):
        t = targets.copy()
        t[-1] += [0.0, offsets[k % len(offsets)], 0.5 * offsets[k % len(offsets)]]
        ed.set_targets(t)
        t0 = time.perf_counter()
        r = ed.solve()
        updates.append(time.perf_counter() - t0)
        iters.append(r.iterations)
        rdes.append(r.rde_history[-1])
    return statistics.median(updates), iters, rdes


def _time_naive_update(ed, B: np.ndarray, n_solves: int) -> float:
    """The naive way: assemble and ``spsolve`` from scratch at every solve of an update."""
    from scipy.sparse.linalg import spsolve

    A = ed.normal_matrix().tocsc()
    t0 = time.perf_counter()
    for _ in range(n_solves):
        spsolve(A, B)
    return time.perf_counter() - t0


def _time_add_vertex(ed, verts: np.ndarray, targets: np.ndarray, vertex: int):
    """Pin one more vertex during the drag: Woodbury on the cached factor.

    Returns (time of the update and its solve, rank of the low-rank correction).
    """
    v2 = np.concatenate([verts, [vertex]])
    t2 = np.concatenate([targets, ed.original[[vertex]]])
    ed.set_constraints(verts, targets)
    t0 = time.perf_counter()
    ed.set_constraints(v2, t2)
    ed.solve()
    return time.perf_counter() - t0, ed.factor.rank


def bench_bvh_load(path: Path, repeats: int) -> dict:
    """Median time to read a BVH file with :func:`motionlap.toolkit.bvh.read_bvh` (warm cache)."""
    from .bvh import read_bvh

    read_bvh(path)
    return {"file": path.name, "bytes": path.stat().st_size,
            "motionlap_s": median_time(lambda: read_bvh(path), repeats)}


def bench_edits_parse(motion, constraints: int = 100_000) -> dict:
    """Reading an EDITS.json of ``constraints`` single-joint offsets (file to EditSpec)."""
    import json
    import tempfile

    from .edits import parse_edits

    names = [n for n, end in zip(motion.skeleton.names, motion.skeleton.end_site) if not end]
    doc = {"constraints": [{"joint": names[i % len(names)], "frame": i % motion.num_frames,
                            "offset": [0.0, 0.01 * (i % 7), 0.0]} for i in range(constraints)]}
    with tempfile.TemporaryDirectory(prefix="motionlap-bench-") as tmp:
        path = Path(tmp) / "edits.json"
        path.write_text(json.dumps(doc, indent=1))
        seconds = median_time(lambda: parse_edits(path, motion.skeleton, motion.num_frames), 3)
        size = path.stat().st_size
    return {"constraints": constraints, "bytes": size, "parse_s": seconds}


def _edit_time(motion, doc: dict, repeats: int) -> tuple[float, dict, object]:
    """One edit the way ``motionlap edit`` runs it (:func:`motionlap.toolkit.edits.apply_edits`):
    the median of its report's ``timings.solve_s`` (the alternation, everything it keeps
    included), what it did (iterations, converged, the factorization, the whole edit), and
    the last run's EditOutcome."""
    from .edits import apply_edits, parse_edits

    spec = parse_edits(doc, motion.skeleton, motion.num_frames)
    P = motion.positions()
    runs = []
    for _ in range(max(repeats, 1)):
        t0 = time.perf_counter()
        outcome = apply_edits(motion, spec, P)
        total = time.perf_counter() - t0
        k = outcome.kept
        runs.append((k.seconds - k.factor_seconds, k.factor_seconds, total))
    solve, factor, total = (statistics.median(x) for x in zip(*runs))
    k = outcome.kept
    return solve, {"factor_s": factor, "edit_s": total, "iterations": k.iterations,
                   "converged": k.converged, "unmet": k.unmet, "active_set_updates": k.updates,
                   "rows": k.rows, "kept_runs": sum(not r.free for r in outcome.planted),
                   "free_runs": sum(r.free for r in outcome.planted),
                   "rde": float(outcome.result.rde_history[-1]),
                   "graph_joints": int(outcome.editor.Jg)}, outcome


def tile_motion(motion, frames: int):
    """A longer clip from a short one, played forward then backward (no jumps): a Motion."""
    from .skeleton import Motion

    reps = int(np.ceil(frames / motion.num_frames))

    def pick(x):
        return np.concatenate([x if i % 2 == 0 else x[::-1] for i in range(reps)])[:frames]

    return Motion(motion.skeleton, pick(motion.rotations), pick(motion.translations),
                  motion.frame_time)


def bench_default_edit(motion, frames: int, repeats: int) -> dict:
    """The speed a user gets: ``motionlap edit`` with the defaults (contacts and the ground
    kept) on ``frames`` frames of the clip, the right foot moved mid-swing, the end frames
    fixed; ``solve_s`` is the report's ``timings.solve_s``."""
    from .contacts import detect_contacts, foot_joints

    m = motion.slice(0, frames) if frames <= motion.num_frames else tile_motion(motion, frames)
    F, h = m.num_frames, m.skeleton.height()
    foot = m.skeleton.names[foot_joints(m.skeleton)["right"][0]]
    swing = np.flatnonzero(~detect_contacts(m.positions(), m.skeleton, m.frame_time)
                           .foot("right"))
    frame = int(swing[np.argmin(abs(swing - F // 2))]) if len(swing) else F // 2
    doc = {"constraints": [{"frames": [0, 0], "fixed": True},
                           {"frames": [F - 1, F - 1], "fixed": True},
                           {"joint": foot, "frame": frame,
                            "offset": [0.0, 0.05 * h, 0.09 * h]}]}
    solve, info, _ = _edit_time(m, doc, repeats)
    off, _, _ = _edit_time(m, dict(doc, contacts="off", ground=False), repeats)
    return {"frames": F, "solve_s": solve, **info, "off_solve_s": off,
            "kept_over_off": solve / off if off > 0 else None}


def bench_many_joints(motion, repeats: int, log) -> dict:
    """The default edit on a rig with many joints per frame (face, fingers, toes; the
    still ones carried, :func:`motionlap.toolkit.graph.carried_joints`): the whole clip, and a
    4,000-frame tiling of it when its band fits the memory cap
    (:data:`motionlap.toolkit.solver.BAND_BYTES_MAX`; otherwise said, not run)."""
    from .solver import BAND_BYTES_MAX

    out = {"joints": int(motion.skeleton.num_joints)}
    log(f"  the whole clip ({motion.num_frames} frames)")
    out["clip"] = bench_default_edit(motion, motion.num_frames, repeats)
    frames, Jg = 4000, out["clip"]["graph_joints"]
    band = (2 * Jg + 1) * frames * Jg * 8
    if band <= BAND_BYTES_MAX:
        log(f"  a {frames}-frame tiling")
        out["tiled"] = bench_default_edit(motion, frames, 1)
    else:
        out["tiled"] = {"frames": frames, "skipped": f"its band would take "
                        f"{band / 1e9:.1f} GB, over the {BAND_BYTES_MAX / 1e9:.1f} GB cap"}
    return out


def bench_kept_edits(motion, repeats: int) -> dict:
    """What keeping contacts, the ground and objects costs an edit, against the same user
    constraints with ``"contacts": "off"`` and ``"ground": false``.

    Three edits of the whole clip, nothing pinned by hand: the swinging right
    foot moved at mid-clip, the hips lowered by 15% of the height for a
    second (the ground's active set adds rows for the joints that would go
    below the floor), a hand held at a distance from a point and out of a
    box it passes through. Times are the report's ``timings.solve_s``.
    """
    from .contacts import detect_contacts

    F, h = motion.num_frames, motion.skeleton.height()
    swing = np.flatnonzero(~detect_contacts(motion.positions(), motion.skeleton,
                                            motion.frame_time).foot("right"))
    frame = int(swing[np.argmin(abs(swing - F // 2))]) if len(swing) else F // 2
    foot = {"constraints": [{"joint": "RightFoot", "frame": frame,
                             "offset": [0.0, 0.05 * h, 0.09 * h]}]}
    fps = max(int(round(1.0 / motion.frame_time)), 1)
    a, b = max(F // 2 - fps // 2, 0), min(F // 2 + fps // 2, F - 1)
    hips = {"constraints": [{"joint": motion.skeleton.names[0], "frames": [a, b],
                             "offset": [0.0, -0.15 * h, 0.0]}]}
    out = {"frames": F}
    P = motion.positions()
    hand = motion.skeleton.index("RightHand")
    f = F // 2
    near = P[max(f - 10, 0):f + 11, hand]
    objects = {"objects": [{"name": "cup", "point": (P[f, hand] + [0.05 * h, 0.03 * h, 0.0])
                            .tolist()},
                           {"name": "crate", "box": {"min": (near.min(0) - 0.01 * h).tolist(),
                                                     "max": (near.max(0) + 0.01 * h).tolist()}}],
               "distances": [{"a": ["RightHand", f], "b": {"object": "cup"},
                              "length": 0.02 * h}],
               "avoid": [{"object": "crate", "frames": [max(f - 10, 0), min(f + 10, F - 1)],
                          "joints": ["RightHand"], "margin": 0.0}],
               "constraints": []}
    off = {"contacts": "off", "ground": False}
    for name, doc, plain in (("foot_contacts", foot, dict(foot, **off)),
                             ("hips_ground", hips, dict(hips, **off)),
                             ("hand_objects", objects, dict(objects, **off))):
        kept_s, kept, _ = _edit_time(motion, doc, repeats)
        plain_s, _, _ = _edit_time(motion, plain, repeats)
        out[name] = {"kept_s": kept_s, "without_s": plain_s, "extra_s": kept_s - plain_s,
                     "kept_over_without": kept_s / plain_s if plain_s > 0 else None, **kept}
    return out


def run_slides(original: np.ndarray, edited: np.ndarray, contacts, frames: tuple[int, int],
               up: np.ndarray) -> np.ndarray:
    """Per contact run inside ``frames``: its horizontal travel edited minus original, (r,)."""
    a, b = frames
    out = []
    for i, s, e in contacts.runs():
        s, e = max(s, a), min(e, b)
        if e > s:
            j = contacts.joints[i]
            travel = []
            for X in (original, edited):
                p = X[s:e + 1, j]
                p = p - (p @ up)[:, None] * up
                travel.append(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
            out.append(travel[1] - travel[0])
    return np.array(out)


def bench_turn(motion, repeats: int) -> dict:
    """The paper's showcase edit with the defaults (contacts and the ground kept): a
    one-second stretch from mid-clip, its first frame fixed, its last turned 90 degrees
    about the vertical through the hips there, with each rotation control. Per mode: the
    pose distortion (mean over the stretch, relative to the height), the most a planted
    run inside it slides more than in the original (relative to the height), the RDE and
    the report's solve time."""
    from .contacts import detect_contacts
    from .metrics import pose_distortion, relative_distance_error
    from .skeleton import up_vector

    fps = max(int(round(1.0 / motion.frame_time)), 2)
    F, h = motion.num_frames, motion.skeleton.height()
    a = max(min(F // 2 - fps // 2, F - 1 - fps), 0)
    b = min(a + fps, F - 1)
    P = motion.positions()
    contacts = detect_contacts(P, motion.skeleton, motion.frame_time)
    out = {"frames": [a, b]}
    for mode in ("slerp", "fit", "none"):
        doc = {"frames": [a, b], "rotation": mode, "constraints": [
            {"frames": [a, a], "fixed": True},
            {"frame": b, "rotate": {"axis": [0, 1, 0], "degrees": 90,
                                    "pivot": P[b, 0].tolist()}}]}
        solve, info, outcome = _edit_time(motion, doc, repeats)
        Q = outcome.positions
        extra = run_slides(P, Q, contacts, (a, b), up_vector("+Y"))
        out[mode] = {"pose_distortion": float(pose_distortion(P[a:b + 1], Q[a:b + 1], h).mean()),
                     "extra_slide_max": float(extra.max(initial=0.0) / h),
                     "runs": len(extra),
                     "rde": relative_distance_error(Q[a:b + 1], motion.skeleton),
                     "solve_s": solve, "iterations": info["iterations"],
                     "converged": info["converged"]}
    return out


def bench_clip_edits(motion, frames: int = 4000) -> dict:
    """The whole-clip edits on a ``frames``-frame tiling of the clip (one run each: every one is
    one factorization and the alternation's solves): seconds, and the edit's iterations where
    it solves with the Laplacian."""
    from .ground_path import follow_path, ground_track
    from .loop import loop_motion
    from .mirror import mirror_motion
    from .retime import retime_motion
    from .skeleton import up_vector
    from .stitch import stitch_motions

    m = tile_motion(motion, frames)
    fps = max(int(round(1.0 / m.frame_time)), 1)
    out = {"frames": m.num_frames}

    def timed(name, fn):
        t0 = time.perf_counter()
        report = fn()
        out[name] = {"s": time.perf_counter() - t0}
        if isinstance(report, dict):
            out[name]["iterations"] = report["iterations"]
            out[name]["vertices"] = report["vertices"]

    timed("mirror", lambda: mirror_motion(m) and None)
    timed("retime_half_speed", lambda: retime_motion(m, speed=0.5) and None)
    timed("loop_2s", lambda: loop_motion(m, fps, 3 * fps - 1).report)
    timed("loop_2s_search", lambda: loop_motion(m, fps, 3 * fps - 1, search=True).report)
    half = m.num_frames // 2
    timed("stitch_two_halves", lambda: stitch_motions(
        [m.slice(0, half), m.slice(half, m.num_frames)]).seams[0].report)
    u = up_vector("+Y")
    track, heading = ground_track(m.positions()[:, 0], m.frame_time, u)
    left = np.cross(u, heading[0])
    a = np.linspace(0.0, np.pi / 3, 400)
    r = max(np.linalg.norm(np.diff(track, axis=0), axis=1).sum(), 1e-9) / (np.pi / 3)
    arc = track[0] + r * np.sin(a)[:, None] * heading[0] + r * (1 - np.cos(a))[:, None] * left
    timed("path_60_degree_arc", lambda: follow_path(m, arc)[1])
    return out


def run_bench(quick: bool = False, clip: str | None = None, progress: bool = True,
              sections: list[str] = ()) -> dict:
    """Run every measurement, and the named layers' sections; returns the JSON-ready dict."""
    from .bvh import read_bvh
    from .errors import MotionlapError

    def log(msg):
        if progress:
            print(f"bench: {msg}", file=sys.stderr, flush=True)

    clip = Path(clip) if clip else (shared_file(*BENCH_CLIP) or BUNDLED_CLIP)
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
    log("  the default edit path at that size (motionlap edit, contacts and the ground kept)")
    results["paper_size"]["default_edit"] = bench_default_edit(
        motion, results["paper_size"]["frames"], repeats)
    log("large (~124,000 vertices: 31 joints x 4,000 frames)")
    results["large"] = bench_graph(motion, 124_000, max(repeats // 2, 2), not quick, log)
    log("  the default edit path at that size")
    results["large"]["default_edit"] = bench_default_edit(
        motion, results["large"]["frames"], 1 if quick else 2)
    log("BVH load")
    results["bvh_load"] = bench_bvh_load(bvh_load_clip(clip), repeats)
    log("what keeping contacts and the ground costs an edit")
    results["kept_edits"] = bench_kept_edits(motion, repeats)
    many = shared_file(*MANY_JOINTS_CLIP)
    if many is not None:
        log(f"many joints per frame ({many.name})")
        results["many_joints"] = bench_many_joints(read_bvh(many), 1, log)
    log("a 90-degree turn of one second (the defaults, each rotation control)")
    results["turn"] = bench_turn(motion, repeats)
    log("the whole-clip edits (mirror, retime, loop, stitch, path) on 4,000 frames")
    results["clip_edits"] = bench_clip_edits(motion)
    log("EDITS.json of 100,000 constraints")
    results["edits_parse"] = bench_edits_parse(motion)
    results["targets"]["edits_parse_100k_s"] = 2.0
    met = {}
    for size in ("paper_size", "large"):
        r, t = results[size], results["targets"][size]
        met[size] = {k: bool(r[k] <= v) for k, v in t.items()}
        # the update target, met by the path a user runs: the default edit's solve
        met[size]["default_edit_solve_s"] = bool(r["default_edit"]["solve_s"] <= t["update_s"])
    met["edits_parse_100k_s"] = bool(results["edits_parse"]["parse_s"]
                                     <= results["targets"]["edits_parse_100k_s"])
    results["targets_met"] = met
    available = bench_sections()
    for name in sections:
        section = available[name]
        log(f"{name} ({section.help})")
        r = section.run(quick, clip, log)
        if "targets" in r and "targets_met" in r:
            results["targets"][section.key] = r.pop("targets")
            met[section.key] = r.pop("targets_met")
        results[section.key] = r
    return results
