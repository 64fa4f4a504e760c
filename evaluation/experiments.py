"""Evaluation (issue 6): our method against the baselines, the paper's Table 1, alpha/beta.

``motionlap compare CLIP --edits EDITS.json [-o DIR]`` runs, on the same
edit, the 3D+t motion Laplacian (``laplacian3dt``, the EDITS.json settings)
and the baselines of :mod:`evaluation.baselines` (``motion_warping``,
``uniform_weights``, ``no_rotation``, ``per_frame_spatial``), prints a table,
writes ``DIR/summary.json`` (``{method: {metric: value}}``), ``DIR/details.json``
and three plots (paper Fig. 4 and 5, feet with contacts).

``motionlap evaluate [-o DIR]`` runs four CMU edits through compare, the
Table 1 reproduction (paper sec. 6.1), the alpha/beta sweep (paper sec. 4.1)
and writes ``DIR/results.md``.

Tuning of the baselines (the same rule for both tunable ones): each is run
on a small grid of its one parameter (motion warping: the blend window;
per-frame Laplacian: the smoothness weight) and the value with the lowest
``acceleration_change`` among those whose ``target_error_relative_max`` is at
most :data:`TARGET_BOUND` is kept (the lowest target error if none is). Ours
is *not* tuned per edit: it runs the EDITS.json settings (defaults
alpha 10, beta 5).

The core stays numpy + scipy; matplotlib (extra ``eval``) is imported only
to draw, with the Agg backend.
"""
from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from toolkit.atomic import atomic_path, write_text_atomic
from toolkit.contacts import detect_contacts, foot_joints, horizontal_travel
from toolkit.edits import EditOutcome, EditSpec, parse_edits
from toolkit.errors import MissingDependency, MotionlapError
from toolkit.metrics import (acceleration_change, acceleration_magnitude, pose_distortion,
                             relative_distance_error)
from toolkit.paths import shared_dir
from toolkit.report import chunk_vertices, target_errors
from toolkit.skeleton import Motion, up_vector
from toolkit.solver import MotionLaplacianEditor

from .baselines import PerFrameSpatialEditor, apply_edits_with, motion_warping

METHODS = ("laplacian3dt", "motion_warping", "uniform_weights", "no_rotation",
           "per_frame_spatial")
METRICS = ("target_error_relative_max", "rde", "acceleration_change", "foot_skate",
           "pose_distortion", "time_s")
TARGET_BOUND = 0.05
WARPING_WINDOWS = (5, 10, 20, 40, 80, 160)
SMOOTHNESS_WEIGHTS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)


def progress(message: str) -> None:
    """One progress line on stderr."""
    print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------------------------- metrics
def moving_joints(spec: EditSpec) -> set[int]:
    """Joints that a constraint asks to move (``offset`` / ``position`` with a joint)."""
    return {c.joint for c in spec.constraints
            if c.joint is not None and c.kind in ("offset", "position")}


def unedited_feet(spec: EditSpec, skeleton) -> list[str]:
    """Feet (``"left"``, ``"right"``) none of whose joints is moved by the edit."""
    moved = moving_joints(spec)
    return [side for side, joints in foot_joints(skeleton).items()
            if not moved.intersection(int(j) for j in joints)]


def edited_joint(spec: EditSpec) -> int:
    """The joint shown in the acceleration plot: the first moved joint, else the root."""
    for c in spec.constraints:
        if c.joint is not None and c.kind in ("offset", "position"):
            return int(c.joint)
    return 0


def free_mask(outcome: EditOutcome, num_joints: int) -> np.ndarray:
    """(chunk frames, J) bool: vertices not under a user constraint (as REPORT.json)."""
    ed = outcome.editor
    a, b = outcome.chunk
    g0 = outcome.graph_frames[0]
    free = np.ones((b - a + 1, num_joints), dtype=bool)
    ctrl = outcome.control_vertices
    if len(ctrl):
        frames = ctrl // ed.Jg + g0 - a
        verts = ctrl % ed.Jg
        ok = (frames >= 0) & (frames < len(free))
        # joints sharing a merged vertex are constrained together
        hit = np.zeros((b - a + 1, ed.Jg), dtype=bool)
        hit[frames[ok], verts[ok]] = True
        free &= ~hit[:, ed.graph.joint_vertex]
    return free


def edit_metrics(positions: np.ndarray, outcome: EditOutcome, motion: Motion, spec: EditSpec,
                 up_axis: str = "+Y") -> dict[str, float]:
    """The compared metrics of one edited clip (DESIGN.md "Metrics").

    Parameters
    ----------
    positions : (F, J, 3) float
        The edited clip (any method).
    outcome : EditOutcome
        Our method's outcome on the same edit: it supplies the control
        vertices, targets and requested displacements.
    motion : Motion
    spec : EditSpec
    up_axis : str

    Returns
    -------
    dict
        ``target_error_relative_max`` (largest target miss over requested
        displacement), ``rde`` (eq. 11 over the chunk, from the skeleton's
        rest lengths), ``acceleration_change`` (RMS, units/s^2, unconstrained
        vertices of the chunk), ``foot_skate`` (horizontal travel of the
        unedited feet over contacts detected on the original, units),
        ``pose_distortion`` (mean over the chunk, relative to the height).
    """
    sk = motion.skeleton
    a, b = outcome.chunk
    _, rel = target_errors(chunk_vertices(positions, outcome), outcome)
    orig = outcome.original[a:b + 1]
    new = positions[a:b + 1]
    height = sk.height(up_axis)
    feet = foot_joints(sk)
    skate = 0.0
    for side in unedited_feet(spec, sk):
        contact = detect_contacts(orig, feet[side], motion.frame_time, up_axis, height)
        skate += horizontal_travel(new, feet[side], contact, up_axis)
    return {
        "target_error_relative_max": float(rel),
        "rde": relative_distance_error(new, sk),
        "acceleration_change": acceleration_change(orig, new, motion.frame_time,
                                                   free_mask(outcome, sk.num_joints)),
        "foot_skate": float(skate),
        "pose_distortion": float(pose_distortion(orig, new, height).mean()),
    }


def contact_lift(positions: np.ndarray, outcome: EditOutcome, motion: Motion, spec: EditSpec,
                 up_axis: str = "+Y") -> float:
    """Largest height change of an unedited foot over its contact frames (units).

    ``foot_skate`` is horizontal only; this catches a planted foot that the
    edit lifts off (or pushes into) the ground. Contacts are detected on the
    original; the foot's lowest point is compared.
    """
    sk = motion.skeleton
    a, b = outcome.chunk
    orig, new = outcome.original[a:b + 1], positions[a:b + 1]
    up = up_vector(up_axis)
    feet = foot_joints(sk)
    worst = 0.0
    for side in unedited_feet(spec, sk):
        j = feet[side]
        contact = detect_contacts(orig, j, motion.frame_time, up_axis, sk.height(up_axis))
        if contact.any():
            dh = (new[:, j] @ up).min(axis=1) - (orig[:, j] @ up).min(axis=1)
            worst = max(worst, float(np.abs(dh[contact]).max()))
    return worst


def original_foot_skate(outcome: EditOutcome, motion: Motion, spec: EditSpec,
                        up_axis: str = "+Y") -> float:
    """``foot_skate`` of the unedited clip itself (the floor the methods are read against)."""
    sk = motion.skeleton
    a, b = outcome.chunk
    orig = outcome.original[a:b + 1]
    feet = foot_joints(sk)
    return float(sum(horizontal_travel(orig, feet[s], detect_contacts(
        orig, feet[s], motion.frame_time, up_axis, sk.height(up_axis)), up_axis)
        for s in unedited_feet(spec, sk)))


# ------------------------------------------------------------------------------------- running
@dataclass
class MethodRun:
    """One method on one edit."""

    positions: np.ndarray                       # (F, J, 3)
    metrics: dict[str, float]
    rde_history: list[float] = field(default_factory=list)
    energy_history: list[float] = field(default_factory=list)
    parameter: dict = field(default_factory=dict)
    tuning: list[dict] = field(default_factory=list)


def _laplacian_run(motion, spec, P, factory, up_axis, reference=None):
    t0 = time.perf_counter()
    outcome = apply_edits_with(factory, motion, spec, P)
    elapsed = time.perf_counter() - t0
    # for Fig. 5: the same solve with exactly `iterations` iterations (no early stop), energies
    # recorded; the measured result above stops at the tolerance as a user's run does
    ed = outcome.editor
    settings = ed.settings
    ed.settings = dataclasses.replace(settings, tolerance=0.0)
    tracked = ed.solve(track_energy=True)
    ed.settings = settings
    ref = outcome if reference is None else reference
    metrics = edit_metrics(outcome.positions, ref, motion, spec, up_axis)
    metrics["time_s"] = elapsed
    return outcome, MethodRun(outcome.positions, metrics, list(tracked.rde_history),
                              list(tracked.energy_history))


def _pick(candidates: list[dict]) -> dict:
    """The tuning rule: lowest acceleration change within the target bound."""
    ok = [c for c in candidates if c["target_error_relative_max"] <= TARGET_BOUND]
    if ok:
        return min(ok, key=lambda c: c["acceleration_change"])
    return min(candidates, key=lambda c: c["target_error_relative_max"])


def run_methods(motion: Motion, spec: EditSpec, up_axis: str = "+Y",
                windows=WARPING_WINDOWS, smoothness=SMOOTHNESS_WEIGHTS
                ) -> tuple[EditOutcome, dict[str, MethodRun]]:
    """Our method and the four baselines on one edit.

    Parameters
    ----------
    motion : Motion
    spec : EditSpec
    up_axis : str
    windows : sequence of float
        Blend windows (frames) searched for motion warping.
    smoothness : sequence of float
        Smoothness weights searched for the per-frame spatial Laplacian.

    Returns
    -------
    outcome : EditOutcome
        Ours.
    runs : dict method -> MethodRun
    """
    P = motion.positions()
    runs: dict[str, MethodRun] = {}
    ours, runs["laplacian3dt"] = _laplacian_run(
        motion, spec, P, lambda sk, p, s, d: MotionLaplacianEditor(sk, p, s, distances=d),
        up_axis)
    # motion warping: the window by the tuning rule
    tuning, best = [], None
    for w in windows:
        t0 = time.perf_counter()
        _, pos = motion_warping(motion, spec, w, P)
        elapsed = time.perf_counter() - t0
        m = edit_metrics(pos, ours, motion, spec, up_axis)
        m["time_s"] = elapsed
        tuning.append({"window": w, **m})
        if best is None or _pick([best[0], tuning[-1]]) is tuning[-1]:
            best = (tuning[-1], pos)
    chosen, pos = best
    runs["motion_warping"] = MethodRun(pos, {k: chosen[k] for k in METRICS},
                                       [chosen["rde"]], [], {"window": chosen["window"]}, tuning)
    for name, change in (("uniform_weights", {"uniform": True}), ("no_rotation", {"rotation": "none"})):
        variant = dataclasses.replace(spec, settings=dataclasses.replace(spec.settings, **change))
        _, runs[name] = _laplacian_run(
            motion, variant, P,
            lambda sk, p, s, d: MotionLaplacianEditor(sk, p, s, distances=d), up_axis, ours)
        runs[name].parameter = change
    tuning, best = [], None
    for lam in smoothness:
        _, run = _laplacian_run(
            motion, spec, P,
            lambda sk, p, s, d, lam=lam: PerFrameSpatialEditor(sk, p, s, distances=d,
                                                               smoothness=lam),
            up_axis, ours)
        tuning.append({"smoothness": lam, **run.metrics})
        if best is None or _pick([best[0], tuning[-1]]) is tuning[-1]:
            best = (tuning[-1], run)
    runs["per_frame_spatial"] = best[1]
    runs["per_frame_spatial"].parameter = {"smoothness": best[0]["smoothness"]}
    runs["per_frame_spatial"].tuning = tuning
    return ours, runs


# --------------------------------------------------------------------------------------- plots
def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise MissingDependency("matplotlib", "eval", "plotting") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


STYLE = {
    "original": dict(color="black", lw=2.2, ls="-"),
    "laplacian3dt": dict(color="tab:red", lw=1.6, ls="-"),
    "motion_warping": dict(color="tab:blue", lw=1.2, ls="--"),
    "uniform_weights": dict(color="tab:green", lw=1.2, ls="-."),
    "no_rotation": dict(color="tab:purple", lw=1.2, ls=":"),
    "per_frame_spatial": dict(color="tab:orange", lw=1.2, ls="--"),
}


def _save(fig, path: str) -> None:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    fig.clf()


def plot_acceleration(path: str, motion: Motion, outcome: EditOutcome,
                      runs: dict[str, MethodRun], joint: int, title: str = "") -> None:
    """Acceleration magnitude of one joint over the chunk (paper Fig. 4): original and methods."""
    plt = _pyplot()
    a, b = outcome.chunk
    frames = np.arange(a, b + 1)
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    orig = acceleration_magnitude(outcome.original[a:b + 1], motion.frame_time)[:, joint]
    groups = (("laplacian3dt", "motion_warping", "per_frame_spatial"),
              ("laplacian3dt", "uniform_weights", "no_rotation"))
    for ax, group in zip(axes, groups):
        ax.plot(frames[1:-1], orig[1:-1], label="original", **STYLE["original"])
        for name in group:
            acc = acceleration_magnitude(runs[name].positions[a:b + 1], motion.frame_time)[:, joint]
            ax.plot(frames[1:-1], acc[1:-1], label=name, **STYLE[name])
        ax.set_ylabel("|acceleration| (units/s²)")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("frame")
    axes[0].set_title(f"{title}: acceleration of {motion.skeleton.names[joint]} (cf. paper Fig. 4)")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_convergence(path: str, runs: dict[str, MethodRun], title: str = "") -> None:
    """RDE and total energy per iteration (paper Fig. 5) of the iterative methods."""
    plt = _pyplot()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
    markers = {"laplacian3dt": "o", "uniform_weights": "s", "no_rotation": "x",
               "per_frame_spatial": "^"}
    for name, run in runs.items():
        if not run.energy_history:
            continue
        style = dict(STYLE[name], marker=markers.get(name, "o"), ms=5 if name == "no_rotation" else 3)
        it = np.arange(len(run.rde_history))
        ax0.semilogy(it, np.maximum(run.rde_history, 1e-16), label=name, **style)
        ax1.semilogy(np.arange(len(run.energy_history)), run.energy_history, label=name, **style)
    ax0.set_title("RDE (eq. 11) per iteration")
    ax1.set_title("total energy E (eq. 9) per iteration (each method's own E)")
    for ax in (ax0, ax1):
        ax.set_xlabel("iteration (0 = first solve)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle(f"{title}: convergence (cf. paper Fig. 5)")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def _intervals(mask: np.ndarray) -> list[tuple[int, int]]:
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return list(zip(edges[::2], edges[1::2] - 1))


def plot_feet(path: str, motion: Motion, outcome: EditOutcome, runs: dict[str, MethodRun],
              up_axis: str = "+Y", title: str = "") -> None:
    """Foot heights over the chunk and ground-plane trajectories, contacts shaded."""
    plt = _pyplot()
    sk = motion.skeleton
    a, b = outcome.chunk
    frames = np.arange(a, b + 1)
    up = up_vector(up_axis)
    plane = [i for i in range(3) if up[i] == 0]
    feet = foot_joints(sk)
    sides = list(feet)
    fig, axes = plt.subplots(2, len(sides), figsize=(6 * len(sides), 8), squeeze=False)
    orig = outcome.original[a:b + 1]
    series = {"original": orig, **{n: r.positions[a:b + 1] for n, r in runs.items()}}
    for col, side in enumerate(sides):
        joints = feet[side]
        contact = detect_contacts(orig, joints, motion.frame_time, up_axis, sk.height(up_axis))
        ax = axes[0, col]
        for i, (s, e) in enumerate(_intervals(contact)):
            ax.axvspan(frames[s], frames[e], color="0.85", label="contact (original)" if i == 0 else None)
        for name, pos in series.items():
            ax.plot(frames, (pos[:, joints] @ up).min(axis=1), label=name, **STYLE[name])
        ax.set_title(f"{side} foot: lowest point height")
        ax.set_xlabel("frame")
        ax.set_ylabel("height (units)")
        ax.grid(alpha=0.3)
        if col == 0:
            ax.legend(fontsize=7, loc="best", framealpha=0.6)
        ax = axes[1, col]
        for name, pos in series.items():
            p = pos[:, joints].mean(axis=1)
            ax.plot(p[:, plane[0]], p[:, plane[1]], **STYLE[name], label=name)
            pc = p[contact]
            ax.plot(pc[:, plane[0]], pc[:, plane[1]], ".", ms=3, color=STYLE[name]["color"])
        ax.set_title(f"{side} foot: ground-plane path (dots: contacts; axes not to scale)")
        ax.set_xlabel("xyz"[plane[0]])
        ax.set_ylabel("xyz"[plane[1]])
        ax.grid(alpha=0.3)
    fig.suptitle(f"{title}: feet")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


# ------------------------------------------------------------------------------------- compare
def format_table(summary: dict[str, dict[str, float]], reference: float | None = None) -> str:
    """The compare table as fixed-width text."""
    width = {m: max(len(m), 11) + 2 for m in METRICS}
    head = f"{'method':<19}" + "".join(f"{m:>{width[m]}}" for m in METRICS)
    lines = [head]
    for name, row in summary.items():
        lines.append(f"{name:<19}" + "".join(f"{row[m]:>{width[m]}.4g}" for m in METRICS))
    if reference is not None:
        lines.append(f"(foot_skate of the unedited clip: {reference:.6g})")
    return "\n".join(lines)


def markdown_table(summary: dict[str, dict[str, float]], params: dict | None = None) -> str:
    """The compare table in markdown."""
    cols = ["method", *METRICS] + (["parameter"] if params else [])
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for name, row in summary.items():
        cells = [name] + [f"{row[m]:.4g}" for m in METRICS]
        if params:
            p = params.get(name) or {}
            cells.append(", ".join(f"{k}={v}" for k, v in p.items()) or "defaults")
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def compare(motion: Motion, spec: EditSpec, out_dir: str, up_axis: str = "+Y",
            title: str = "edit") -> dict:
    """Run all methods on one edit and write summary.json, details.json and the plots.

    Parameters
    ----------
    motion : Motion
    spec : EditSpec
    out_dir : str
    up_axis : str
    title : str
        Used in plot titles.

    Returns
    -------
    dict
        ``summary``, ``details`` and ``plots`` (file names in ``out_dir``).
    """
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise MotionlapError("-o: is a file, expected a folder", out_dir)
    ours, runs = run_methods(motion, spec, up_axis)
    summary = {name: {m: float(runs[name].metrics[m]) for m in METRICS} for name in METHODS}
    reference = original_foot_skate(ours, motion, spec, up_axis)
    details = {
        "chunk": list(map(int, ours.chunk)),
        "vertices": int(ours.editor.n),
        "unedited_feet": unedited_feet(spec, motion.skeleton),
        "edited_joint": motion.skeleton.names[edited_joint(spec)],
        "foot_skate_original": reference,
        "target_bound": TARGET_BOUND,
        "methods": {name: {"parameter": runs[name].parameter, "tuning": runs[name].tuning,
                           "contact_lift": contact_lift(runs[name].positions, ours, motion,
                                                        spec, up_axis),
                           "rde_history": runs[name].rde_history,
                           "energy_history": runs[name].energy_history}
                    for name in METHODS},
    }
    os.makedirs(out_dir, exist_ok=True)
    plots = {"acceleration": "acceleration.png", "convergence": "convergence.png",
             "feet": "feet.png"}
    plot_acceleration(os.path.join(out_dir, plots["acceleration"]), motion, ours, runs,
                      edited_joint(spec), title)
    plot_convergence(os.path.join(out_dir, plots["convergence"]), runs, title)
    plot_feet(os.path.join(out_dir, plots["feet"]), motion, ours, runs, up_axis, title)
    write_text_atomic(os.path.join(out_dir, "details.json"), json.dumps(details, indent=1) + "\n")
    write_text_atomic(os.path.join(out_dir, "summary.json"), json.dumps(summary, indent=1) + "\n")
    return {"summary": summary, "details": details, "plots": plots}


def cli_compare(args) -> int:
    """``motionlap compare CLIP --edits EDITS.json [-o DIR] [--up AXIS]``."""
    from toolkit.io import load_motion

    motion = load_motion(args.clip)
    spec = parse_edits(args.edits, motion.skeleton, motion.num_frames)
    progress(f"compare {args.clip} with {args.edits}")
    res = compare(motion, spec, args.out, args.up, os.path.basename(os.fspath(args.clip)))
    print(format_table(res["summary"], res["details"]["foot_skate_original"]))
    print(f"wrote {os.path.join(args.out, 'summary.json')} and "
          + ", ".join(res["plots"].values()))
    return 0


# ------------------------------------------------------------------------------------ evaluate
#: The CMU edits of ``motionlap evaluate``. Frame 0 of these MotionBuilder-friendly
#: files is the converter's T-pose: every chunk starts at frame 1.
EVALUATION_EDITS = {
    "walk_foot_placement": {
        "clip": "cmu_02_01_walk.bvh",
        "what": "the right foot's plant (frames 79-146) moved 2.5 units outward and 2.5 forward",
        "edits": {"frames": [1, 254], "constraints": [
            {"joint": "RightFoot", "frames": [79, 146], "offset": [2.5, 0.0, 2.5]},
            {"frames": [1, 1], "fixed": True}, {"frames": [254, 254], "fixed": True}]},
    },
    "dance_hand_reach": {
        "clip": "cmu_05_03_dance_arabesque_turn.bvh",
        "what": "the right hand at frame 100 reaches 4 units higher and 4 further in x",
        "edits": {"frames": [1, 200], "constraints": [
            {"joint": "RightHand", "frame": 100, "offset": [4.0, 4.0, 0.0]},
            {"frames": [1, 1], "fixed": True}, {"frames": [200, 200], "fixed": True}]},
    },
    "leap_landing_moved": {
        "clip": "cmu_49_05_run_leap.bvh",
        "what": "the landing of the leap (left foot, frames 115-126) 6 units further forward, "
                "take-off (right foot, 25-45) kept",
        "edits": {"frames": [1, 164], "constraints": [
            {"joint": "LeftFoot", "frames": [115, 126], "offset": [0.0, 0.0, 6.0]},
            {"joint": "RightFoot", "frames": [25, 45], "fixed": True},
            {"frames": [1, 1], "fixed": True}]},
    },
    "walk_turn_90": {
        "clip": "cmu_12_03_walk.bvh",
        "what": "a 90-degree left turn: frame 254 (and the rest of the walk) rotated by 90 "
                "degrees about the hips' position at frame 127, frame 1 kept",
        # "pivot_at": [frame, joint] is resolved to that point before parsing
        "edits": {"frames": [1, 254], "constraints": [
            {"frames": [1, 1], "fixed": True},
            {"frame": 254, "rotate": {"axis": [0, 1, 0], "degrees": 90,
                                      "pivot_at": [127, "Hips"]}}]},
    },
}

#: Table 1 chunks (paper: 254 and 115 frames): a right-foot edit on the walk.
TABLE1_CHUNKS = {
    254: {"frames": [1, 254], "constraints": [
        {"joint": "RightFoot", "frames": [79, 146], "offset": [2.5, 0.0, 2.5]},
        {"frames": [1, 1], "fixed": True}, {"frames": [254, 254], "fixed": True}]},
    115: {"frames": [60, 174], "constraints": [
        {"joint": "RightFoot", "frames": [100, 130], "offset": [0.0, 2.5, 2.5]},
        {"frames": [60, 60], "fixed": True}, {"frames": [174, 174], "fixed": True}]},
}
PAPER_TABLE1 = {254: "2910 vertices, 12.48 s build, 0.15 s update, RDE 0.031 -> 0",
                115: "1323 vertices, 3.2 s build, 0.064 s update, RDE 0.031 -> 0"}


def resolve_pivots(doc: dict, motion: Motion) -> dict:
    """A copy of an edit document with ``"pivot_at": [frame, joint]`` replaced by the point."""
    doc = json.loads(json.dumps(doc))
    P = None
    for c in doc.get("constraints", []):
        rot = c.get("rotate")
        if isinstance(rot, dict) and "pivot_at" in rot:
            if P is None:
                P = motion.positions()
            f, joint = rot.pop("pivot_at")
            rot["pivot"] = [round(float(x), 4) for x in P[f, motion.skeleton.index(joint)]]
    return doc


def table1(motion: Motion, repeats: int = 5) -> list[dict]:
    """The paper's Table 1 on CMU chunks: sizes, build/update times, RDE after 1 and 10 solves.

    For each chunk, with ``dual=False`` (the paper's plain alternation) and
    ``dual=True`` (ours): ``build_s`` = graph + operators + factorization
    (best of ``repeats``), ``update_s`` = one update with exactly 10
    bone-length iterations (tolerance 0; median of ``repeats``).
    """
    rows = []
    P = motion.positions()
    for frames, doc in TABLE1_CHUNKS.items():
        spec0 = parse_edits(doc, motion.skeleton, motion.num_frames)
        for dual in (False, True):
            spec = dataclasses.replace(spec0, settings=dataclasses.replace(
                spec0.settings, dual=dual, tolerance=0.0, iterations=10))
            builds, updates, outcome = [], [], None
            for _ in range(repeats):
                outcome = apply_edits_with(
                    lambda sk, p, s, d: MotionLaplacianEditor(sk, p, s, distances=d),
                    motion, spec, P)
                builds.append(outcome.editor.build_s + outcome.editor.factor_s)
            for _ in range(repeats):
                updates.append(outcome.editor.solve().solve_s)
            res = outcome.result
            rows.append({"frames": frames, "chunk": list(spec.frames), "dual": dual,
                         "graph_frames": outcome.editor.num_frames,
                         "vertices": int(outcome.editor.n), "build_s": float(min(builds)),
                         "update_s": float(np.median(updates)),
                         "rde_first": float(res.rde_history[0]),
                         "rde_10": float(res.rde_history[10]),
                         "rde_history": [float(x) for x in res.rde_history]})
    return rows


def alpha_beta_sweep(motion: Motion, doc: dict, alphas, betas, up_axis: str = "+Y") -> dict:
    """Foot skate of the unedited foot and acceleration change over an alpha x beta grid.

    ``alpha = 0`` is the uniform weighting (weight 1); ``beta = 0`` gives
    constant temporal weights ``1 + alpha`` (heavier but not Gaussian: the
    control that separates the Gaussian shape from the overall time/space
    ratio). The default is chosen by the rule: minimise
    ``skate / skate(alpha=0) + accel / accel(alpha=0)`` (both relative to
    uniform weights, equally weighted) among settings whose
    ``target_error_relative_max`` is at most :data:`TARGET_BOUND`.
    """
    P = motion.positions()
    spec0 = parse_edits(doc, motion.skeleton, motion.num_frames)
    skate = np.zeros((len(alphas), len(betas)))
    accel = np.zeros_like(skate)
    target = np.zeros_like(skate)
    for i, al in enumerate(alphas):
        for j, be in enumerate(betas):
            spec = dataclasses.replace(spec0, settings=dataclasses.replace(
                spec0.settings, alpha=float(al), beta=float(be)))
            out = apply_edits_with(
                lambda sk, p, s, d: MotionLaplacianEditor(sk, p, s, distances=d), motion, spec, P)
            m = edit_metrics(out.positions, out, motion, spec, up_axis)
            skate[i, j], accel[i, j] = m["foot_skate"], m["acceleration_change"]
            target[i, j] = m["target_error_relative_max"]
    i0 = list(alphas).index(0) if 0 in alphas else None
    ref_s = skate[i0].mean() if i0 is not None else skate.max()
    ref_a = accel[i0].mean() if i0 is not None else accel.max()
    score = skate / max(ref_s, 1e-300) + accel / max(ref_a, 1e-300)
    score = np.where(target <= TARGET_BOUND, score, np.inf)   # must still reach the targets
    bi, bj = np.unravel_index(np.argmin(score), score.shape)
    return {"alphas": list(map(float, alphas)), "betas": list(map(float, betas)),
            "foot_skate": skate.tolist(), "acceleration_change": accel.tolist(),
            "target_error_relative_max": target.tolist(), "score": score.tolist(),
            "best": {"alpha": float(alphas[bi]), "beta": float(betas[bj])},
            "uniform": {"foot_skate": float(ref_s), "acceleration_change": float(ref_a)}}


def plot_sweep(path: str, sweep: dict) -> None:
    """Heat maps of the sweep: foot skate of the unedited foot, acceleration change."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    for ax, key, label in ((axes[0], "foot_skate", "foot skate of the unedited foot (units)"),
                           (axes[1], "acceleration_change", "acceleration change (units/s²)")):
        data = np.array(sweep[key])
        im = ax.imshow(data, origin="lower", cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(sweep["betas"])), [f"{b:g}" for b in sweep["betas"]])
        ax.set_yticks(range(len(sweep["alphas"])), [f"{a:g}" for a in sweep["alphas"]])
        ax.set_xlabel("beta")
        ax.set_ylabel("alpha (0 = uniform weights)")
        ax.set_title(label)
        for (i, j), v in np.ndenumerate(data):
            ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7,
                    color="white" if v < data.min() + 0.5 * (data.max() - data.min()) else "black")
        bi = sweep["alphas"].index(sweep["best"]["alpha"])
        bj = sweep["betas"].index(sweep["best"]["beta"])
        ax.add_patch(plt.Rectangle((bj - 0.5, bi - 0.5), 1, 1, fill=False, ec="red", lw=2))
        fig.colorbar(im, ax=ax)
    fig.suptitle("Gaussian temporal weights 1 + alpha exp(-beta d²/dmax²) on the walk edit "
                 "(red: chosen)")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def _fmt(x: float) -> str:
    return f"{x:.3g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.2e}"


def results_markdown(edits: dict, table: list[dict], sweep: dict, elapsed: float,
                     quick: bool) -> str:
    """DIR/results.md: the tables, the claims checked with their numbers, plot links."""
    L = ["# motionlap evaluation", "",
         f"Produced by `motionlap evaluate{' --quick' if quick else ''}` in {elapsed:.0f} s "
         f"on this machine ({os.cpu_count()} cores, no GPU). Clips: CMU (mocap.cs.cmu.edu), "
         "frame 0 (the converter's T-pose) skipped. Units: CMU units (x 0.056444 = m), "
         "120 fps.", "",
         "Metrics: `target_error_relative_max` = largest target miss / requested "
         "displacement; `rde` = eq. 11 as a deviation; `acceleration_change` = RMS change of "
         "the joint accelerations on unconstrained vertices (units/s²); `foot_skate` = "
         "horizontal travel of the unedited feet over contacts detected on the original "
         "(units); `pose_distortion` = mean RMS residual after rigid alignment / height; "
         "`time_s` = wall time of one run (build + factor + solve; warping: IK + blend + FK).",
         "",
         f"Tuning: motion warping's window over {list(WARPING_WINDOWS)} frames and the "
         f"per-frame Laplacian's smoothness over {list(SMOOTHNESS_WEIGHTS)}: per edit, the "
         f"lowest acceleration change among values with target error <= {TARGET_BOUND}. "
         "Ours runs the defaults (alpha 10, beta 5, w = 1/10/20, slerp) untuned.", ""]
    for name, e in edits.items():
        d = e["result"]["details"]
        params = {m: d["methods"][m]["parameter"] for m in METHODS}
        L += [f"## {name}: {e['clip']}", "", f"{e['what']}; chunk {d['chunk']}, "
              f"{d['vertices']} graph vertices; unedited feet: {', '.join(d['unedited_feet'])} "
              f"(foot_skate of the original clip: {_fmt(d['foot_skate_original'])}).", "",
              markdown_table(e["result"]["summary"], params), "",
              "Largest height change of an unedited foot during its contacts (`contact_lift`, "
              "units; not in summary.json): " + ", ".join(
                  f"{m} {_fmt(d['methods'][m]['contact_lift'])}" for m in METHODS) + ".", "",
              f"![acceleration]({name}/acceleration.png) ![convergence]({name}/convergence.png) "
              f"![feet]({name}/feet.png)", ""]
    L += ["## Table 1 (paper sec. 6.1) on CMU chunks of cmu_02_01_walk.bvh", "",
          "| frames | chunk | alternation | vertices | build + factor (s) | update, 10 iterations (s) "
          "| RDE first solve | RDE after 10 iterations |", "|---|---|---|---|---|---|---|---|"]
    for r in table:
        L.append(f"| {r['frames']} | {r['chunk']} | {'dual (ours)' if r['dual'] else 'plain (paper)'} "
                 f"| {r['vertices']} | {r['build_s']:.4f} | {r['update_s']:.4f} "
                 f"| {_fmt(r['rde_first'])} | {_fmt(r['rde_10'])} |")
    L += ["", "Paper (C++, 2.7 GHz): " + "; ".join(f"{k} frames: {v}" for k, v in
                                                  PAPER_TABLE1.items()) + ".", ""]
    a, b = sweep["alphas"], sweep["betas"]
    L += ["## Temporal weights: alpha x beta on walk_foot_placement", "",
          "foot_skate of the unedited (left) foot / acceleration_change:", "",
          "| alpha \\ beta | " + " | ".join(f"{x:g}" for x in b) + " |",
          "|---|" + "---|" * len(b)]
    for i, al in enumerate(a):
        L.append(f"| {al:g} | " + " | ".join(
            f"{sweep['foot_skate'][i][j]:.3g} / {sweep['acceleration_change'][i][j]:.4g}"
            for j in range(len(b))) + " |")
    L += ["", "beta = 0: constant temporal weight 1 + alpha (not Gaussian).", "",
          f"Chosen by the rule (min skate/skate_uniform + accel/accel_uniform, target error "
          f"<= {TARGET_BOUND}): "
          f"alpha {sweep['best']['alpha']:g}, beta {sweep['best']['beta']:g} "
          "(the library default is alpha 10, beta 5).", "",
          "The same rule on each edit, and on the sum of the four edits' scores (score 2 = as "
          "good as uniform weights on both measures; defaults alpha 10, beta 5 shown for "
          "reference):", "",
          "| edit | best alpha, beta | its score | score at alpha 10, beta 5 | score at uniform |",
          "|---|---|---|---|---|"]
    i10 = a.index(10.0) if 10.0 in a else None
    j5 = b.index(5.0) if 5.0 in b else None
    for k, best in sweep.get("per_edit_best", {}).items():
        sc = np.array(sweep["per_edit"][k]["score"])
        bi, bj = a.index(best["alpha"]), b.index(best["beta"])
        default = f"{sc[i10, j5]:.3f}" if i10 is not None and j5 is not None else "-"
        L.append(f"| {k} | {best['alpha']:g}, {best['beta']:g} | {sc[bi, bj]:.3f} | {default} "
                 f"| {sc[a.index(0.0)].mean():.3f} |" if 0.0 in a else "")
    if "all_edits_best" in sweep:
        tot = np.array(sweep["all_edits_score"])
        ab = sweep["all_edits_best"]
        default = f"{tot[i10, j5]:.3f}" if i10 is not None and j5 is not None else "-"
        L.append(f"| **all four (sum)** | {ab['alpha']:g}, {ab['beta']:g} "
                 f"| {tot[a.index(ab['alpha']), b.index(ab['beta'])]:.3f} | {default} "
                 f"| {tot[a.index(0.0)].mean():.3f} |" if 0.0 in a else "")
    L += ["", "![sweep](alpha_beta.png)", ""]
    L += ["## The paper's claims, checked", ""] + claims(edits, table)
    return "\n".join(L) + "\n"


def claims(edits: dict, table: list[dict]) -> list[str]:
    """The qualitative claims of the paper, each with the measured numbers."""
    out = []
    s = {k: e["result"]["summary"] for k, e in edits.items()}
    if "walk_foot_placement" in s:
        g, u = s["walk_foot_placement"]["laplacian3dt"], s["walk_foot_placement"]["uniform_weights"]
        rel = (u["foot_skate"] - g["foot_skate"]) / max(u["foot_skate"], 1e-300)
        verdict = ("does NOT hold" if rel < 0 else "holds" if rel > 0.05
                   else f"holds only marginally ({100 * rel:.1f} % less sliding)")
        out.append(f"* **Gaussian weights limit foot sliding compared with uniform weights "
                   f"(sec. 4.1, Fig. 2)**: {verdict} on walk_foot_placement: the unedited left "
                   f"foot slides {_fmt(g['foot_skate'])} units (Gaussian) vs "
                   f"{_fmt(u['foot_skate'])} (uniform); acceleration change "
                   f"{_fmt(g['acceleration_change'])} vs {_fmt(u['acceleration_change'])}.")
        rest = [f"{k}: {_fmt(v['laplacian3dt']['foot_skate'])} vs {_fmt(v['uniform_weights']['foot_skate'])}"
                for k, v in s.items() if k != "walk_foot_placement"]
        out.append("  Other edits (Gaussian vs uniform foot skate): " + "; ".join(rest) + ".")
    if "walk_turn_90" in s:
        g, n = s["walk_turn_90"]["laplacian3dt"], s["walk_turn_90"]["no_rotation"]
        verdict = "holds" if g["pose_distortion"] < n["pose_distortion"] else "does NOT hold"
        out.append(f"* **Rotation control prevents the distortion of large turns (sec. 4.2, "
                   f"Fig. 3)**: {verdict} on walk_turn_90: pose distortion "
                   f"{_fmt(g['pose_distortion'])} (slerped T_k) vs {_fmt(n['pose_distortion'])} "
                   f"(none), i.e. {n['pose_distortion'] / max(g['pose_distortion'], 1e-300):.1f}x; "
                   f"target error {_fmt(g['target_error_relative_max'])} vs "
                   f"{_fmt(n['target_error_relative_max'])}.")
    lines = []
    for k, e in edits.items():
        h = e["result"]["details"]["methods"]["laplacian3dt"]["rde_history"]
        lines.append(f"{k}: " + " -> ".join(_fmt(x) for x in h[:4])
                     + (f" ... {_fmt(h[-1])} after {len(h) - 1} iterations" if len(h) > 4 else ""))
    out.append("* **RDE goes to about 0 in a few iterations (Table 1, Fig. 5)**: default "
               "settings (dual alternation, stop at RDE <= 1e-5): " + "; ".join(lines) + ".")
    for r in table:
        out.append(f"  Table 1 chunk {r['frames']} frames, {'dual' if r['dual'] else 'plain'}: "
                   f"RDE {_fmt(r['rde_first'])} after the first solve, {_fmt(r['rde_history'][3])} "
                   f"after 3 iterations, {_fmt(r['rde_10'])} after 10.")
    # where ours loses
    losses = []
    for k, v in s.items():
        ours = v["laplacian3dt"]
        for m in ("acceleration_change", "foot_skate", "pose_distortion"):
            # better by more than 1 % (ties within float noise are not losses)
            better = [b for b in METHODS[1:] if v[b][m] < 0.99 * ours[m] - 1e-12
                      and v[b]["target_error_relative_max"] <= TARGET_BOUND]
            if better:
                losses.append(f"{k} {m}: " + ", ".join(f"{b} {_fmt(v[b][m])}" for b in better)
                              + f" < ours {_fmt(ours[m])}")
    out.append("* **Where ours loses** (a baseline within the target bound does better by "
               "more than 1 %): "
               + ("; ".join(losses) if losses else "nowhere") + ".")
    return out


def cli_evaluate(args) -> int:
    """``motionlap evaluate [-o DIR] [--mocap DIR] [--quick]``."""
    from toolkit.io import load_motion

    t_start = time.perf_counter()
    mocap = os.path.normpath(args.mocap or shared_dir() / "mocap")
    if not os.path.isdir(mocap):
        raise MotionlapError("--mocap: no such folder (the CMU clips of ../shared/mocap)", mocap)
    out = args.out
    if os.path.exists(out) and not os.path.isdir(out):
        raise MotionlapError("-o: is a file, expected a folder", out)
    quick = bool(getattr(args, "quick", False))
    clips: dict[str, Motion] = {}

    def clip(name):
        if name not in clips:
            clips[name] = load_motion(os.path.join(mocap, name))
        return clips[name]

    edits = {}
    names = list(EVALUATION_EDITS)
    for i, name in enumerate(names):
        e = EVALUATION_EDITS[name]
        progress(f"[{i + 1}/{len(names)}] compare {name} on {e['clip']}")
        m = clip(e["clip"])
        doc = resolve_pivots(e["edits"], m)
        spec = parse_edits(doc, m.skeleton, m.num_frames)
        write_text_atomic(os.path.join(out, name, "EDITS.json"), json.dumps(doc, indent=1) + "\n")
        edits[name] = {**e, "result": compare(m, spec, os.path.join(out, name), "+Y", name)}
        s = edits[name]["result"]["summary"]["laplacian3dt"]
        progress(f"    ours: target {s['target_error_relative_max']:.3g}, rde {s['rde']:.2g}, "
                 f"skate {s['foot_skate']:.3g}")
    walk = clip("cmu_02_01_walk.bvh")
    progress("Table 1 (254- and 115-frame chunks, plain and dual alternation)")
    table = table1(walk, repeats=2 if quick else 5)
    if quick:
        alphas, betas = (0.0, 10.0, 100.0), (1.0, 5.0, 20.0)
    else:
        alphas = (0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)
        betas = (0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
    sweeps = {}
    sweep_edits = ["walk_foot_placement"] if quick else list(EVALUATION_EDITS)
    for name in sweep_edits:
        e = EVALUATION_EDITS[name]
        progress(f"alpha/beta sweep on {name} ({len(alphas)} x {len(betas)} runs)")
        m = clip(e["clip"])
        sweeps[name] = alpha_beta_sweep(m, resolve_pivots(e["edits"], m), alphas, betas)
    sweep = dict(sweeps["walk_foot_placement"])
    total = sum(np.array(sw["score"]) for sw in sweeps.values())
    bi, bj = np.unravel_index(np.argmin(total), total.shape)
    sweep["per_edit_best"] = {k: sw["best"] for k, sw in sweeps.items()}
    sweep["all_edits_best"] = {"alpha": float(alphas[bi]), "beta": float(betas[bj])}
    sweep["all_edits_score"] = total.tolist()
    sweep["per_edit"] = {k: {key: sw[key] for key in ("foot_skate", "acceleration_change",
                                                         "target_error_relative_max", "score")}
                         for k, sw in sweeps.items()}
    plot_sweep(os.path.join(out, "alpha_beta.png"), sweep)
    write_text_atomic(os.path.join(out, "table1.json"), json.dumps(table, indent=1) + "\n")
    write_text_atomic(os.path.join(out, "alpha_beta.json"), json.dumps(sweep, indent=1) + "\n")
    elapsed = time.perf_counter() - t_start
    md = results_markdown(edits, table, sweep, elapsed, quick)
    write_text_atomic(os.path.join(out, "results.md"), md)
    progress(f"done in {elapsed:.1f} s: {os.path.join(out, 'results.md')}")
    print(md)
    return 0
