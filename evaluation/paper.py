"""The paper's experiments on CMU clips: the four edits, Table 1, the alpha/beta sweep.

* :data:`EVALUATION_EDITS`: the edits ``motionlap evaluate`` runs through
  :func:`motionlap.evaluation.compare.compare`; :data:`HELD_OUT_EDITS`: more edits on
  other clips, never used to choose a setting;
* :func:`table1`: the paper's Table 1 (sec. 6.1) on CMU chunks;
* :func:`without_contacts`: Gaussian against uniform weights with the
  contacts off (the paper's sliding claim);
* :func:`alpha_beta_sweep` and :func:`combine_sweeps`: the temporal weights
  ``1 + alpha exp(-beta d^2 / dmax^2)`` (sec. 4.1) over a grid, per edit and
  summed over the edits.
"""
from __future__ import annotations

import dataclasses
import json

import numpy as np

from motionlap.toolkit.contacts import detect_contacts
from motionlap.toolkit.edits import parse_edits
from motionlap.toolkit.skeleton import Motion

from .baselines import apply_edits_with
from .measures import edit_metrics
from .methods import TARGET_BOUND, laplacian_editor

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

#: Edits that no setting was chosen on (``motionlap evaluate`` runs them after the four above):
#: other clips, one joint moved, nothing pinned by hand (the chunk edges are held neighbours).
HELD_OUT_EDITS = {
    "jog_swing_foot_raised": {
        "clip": "cmu_02_03_run_jog.bvh",
        "what": "the right foot 3 units higher at mid-swing (frame 71 of the swing 38-104)",
        "edits": {"frames": [1, 173], "constraints": [
            {"joint": "RightFoot", "frame": 71, "offset": [0.0, 3.0, 0.0]}]},
    },
    "walk_hand_lifted": {
        "clip": "cmu_20_03_link_arms_walk_subjA.bvh",
        "what": "the left hand 5 units higher at frame 160",
        "edits": {"frames": [1, 274], "constraints": [
            {"joint": "LeftHand", "frame": 160, "offset": [0.0, 5.0, 0.0]}]},
    },
    "walk_swing_foot_out": {
        "clip": "cmu_21_03_link_arms_walk_subjB.bvh",
        "what": "the right foot 2.5 units outward and 1 up at mid-swing (frame 155 of the swing "
                "125-188)",
        "edits": {"frames": [1, 274], "constraints": [
            {"joint": "RightFoot", "frame": 155, "offset": [2.5, 1.0, 0.0]}]},
    },
    "walk_hips_lowered": {
        "clip": "cmu_131_02_start_walk_stop.bvh",
        "what": "the hips 2 units lower over frames 450-550 (3dsMax-friendly names, no T-pose)",
        "edits": {"frames": [300, 700], "constraints": [
            {"joint": "Hips", "frames": [450, 550], "offset": [0.0, -2.0, 0.0]}]},
    },
    "dance_hips_lowered": {
        "clip": "cmu_05_03_dance_arabesque_turn.bvh",
        "what": "the hips 1.5 units lower over frames 160-190 (on the right leg alone)",
        "edits": {"frames": [100, 250], "constraints": [
            {"joint": "Hips", "frames": [160, 190], "offset": [0.0, -1.5, 0.0]}]},
    },
    "leap_hand_raised": {
        "clip": "cmu_49_05_run_leap.bvh",
        "what": "the right hand 4 units higher at frame 80, in the air",
        "edits": {"frames": [1, 164], "constraints": [
            {"joint": "RightHand", "frame": 80, "offset": [0.0, 4.0, 0.0]}]},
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

#: The alpha x beta grid of ``motionlap evaluate`` (beta 0: constant weights 1 + alpha) ...
SWEEP_ALPHAS = (0.0, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)
SWEEP_BETAS = (0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
#: ... and of ``motionlap evaluate --quick`` (on walk_foot_placement only).
QUICK_SWEEP_ALPHAS = (0.0, 10.0, 100.0)
QUICK_SWEEP_BETAS = (1.0, 5.0, 20.0)


def resolve_pivots(doc: dict, motion: Motion) -> dict:
    """A copy of an edit document with ``"pivot_at": [frame, joint]`` replaced by the point.

    Parameters
    ----------
    doc : dict
        An EDITS.json document; ``rotate`` constraints may name their pivot
        as ``"pivot_at": [frame, joint]``.
    motion : Motion

    Returns
    -------
    dict
        A deep copy with ``"pivot": [x, y, z]`` (the joint's position at that
        frame, rounded to 4 decimals) in place of each ``pivot_at``.
    """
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

    Parameters
    ----------
    motion : Motion
        The walk (cmu_02_01_walk.bvh).
    repeats : int

    Returns
    -------
    list of dict
        One row per chunk and alternation: ``frames``, ``chunk``, ``dual``,
        ``graph_frames``, ``vertices``, ``build_s``, ``update_s``,
        ``rde_first``, ``rde_10``, ``rde_history`` (11 values).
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
                outcome = apply_edits_with(laplacian_editor, motion, spec, P)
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

    Parameters
    ----------
    motion : Motion
    doc : dict
        The edit (pivots resolved, :func:`resolve_pivots`).
    alphas, betas : sequence of float
        A and B values; an ``alpha`` of 0 is the uniform reference.
    up_axis : str

    Returns
    -------
    dict
        ``alphas``, ``betas``; ``foot_skate``, ``acceleration_change``,
        ``target_error_relative_max`` and ``score`` as (A, B) nested lists
        (score ``inf`` beyond the target bound); ``best`` (``alpha``,
        ``beta``); ``uniform`` (the reference skate and acceleration).
    """
    P = motion.positions()
    spec0 = parse_edits(doc, motion.skeleton, motion.num_frames)
    contacts = detect_contacts(P, motion.skeleton, motion.frame_time, up_axis)  # once
    skate = np.zeros((len(alphas), len(betas)))
    accel = np.zeros_like(skate)
    target = np.zeros_like(skate)
    for i, al in enumerate(alphas):
        for j, be in enumerate(betas):
            spec = dataclasses.replace(spec0, settings=dataclasses.replace(
                spec0.settings, alpha=float(al), beta=float(be)))
            out = apply_edits_with(laplacian_editor, motion, spec, P, up=up_axis,
                                   contacts=contacts)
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


#: The paper's Gaussian temporal weights (sec. 4.1); the library's defaults differ (README).
PAPER_TEMPORAL = {"alpha": 10.0, "beta": 5.0}


def without_contacts(motion: Motion, doc: dict, up_axis: str = "+Y") -> dict:
    """Gaussian against uniform temporal weights with ``"contacts": "off"`` (the paper's setting).

    The paper's sliding claim (sec. 4.1) is about the Laplacian alone, with no
    rows holding the feet; with contacts kept both weightings hold them.

    Parameters
    ----------
    motion : Motion
    doc : dict
        The edit (pivots resolved).
    up_axis : str

    Returns
    -------
    dict
        ``gaussian`` and ``uniform``: :func:`motionlap.evaluation.measures.edit_metrics`
        of each, read against the Gaussian run.
    """
    P = motion.positions()
    spec = parse_edits({**doc, "contacts": "off", "temporal": dict(PAPER_TEMPORAL)},
                       motion.skeleton, motion.num_frames)
    contacts = detect_contacts(P, motion.skeleton, motion.frame_time, up_axis)
    ref = apply_edits_with(laplacian_editor, motion, spec, P, up=up_axis, contacts=contacts)
    uniform = dataclasses.replace(spec, settings=dataclasses.replace(spec.settings, uniform=True))
    out = apply_edits_with(laplacian_editor, motion, uniform, P, up=up_axis, contacts=contacts)
    # measured on the contacts of the clip (ours without contacts carries them, unused)
    return {"gaussian": edit_metrics(ref.positions, ref, motion, spec, up_axis),
            "uniform": edit_metrics(out.positions, ref, motion, spec, up_axis)}


def combine_sweeps(sweeps: dict[str, dict], alphas, betas,
                   main: str = "walk_foot_placement") -> dict:
    """The sweep of ``main`` plus the rule applied to each edit and to their summed scores.

    Parameters
    ----------
    sweeps : dict edit name -> dict
        :func:`alpha_beta_sweep` per edit, all on the same grid.
    alphas, betas : sequence of float
        That grid.
    main : str
        The edit whose sweep is shown (results.md, alpha_beta.png).

    Returns
    -------
    dict
        ``sweeps[main]`` with ``per_edit_best`` (edit -> best), ``all_edits_best``
        (the minimum of the summed (A, B) scores), ``all_edits_score`` and
        ``per_edit`` (edit -> its skate, acceleration, target error and score).
    """
    sweep = dict(sweeps[main])
    total = sum(np.array(sw["score"]) for sw in sweeps.values())
    bi, bj = np.unravel_index(np.argmin(total), total.shape)
    sweep["per_edit_best"] = {k: sw["best"] for k, sw in sweeps.items()}
    sweep["all_edits_best"] = {"alpha": float(alphas[bi]), "beta": float(betas[bj])}
    sweep["all_edits_score"] = total.tolist()
    keys = ("foot_skate", "acceleration_change", "target_error_relative_max", "score")
    sweep["per_edit"] = {k: {key: sw[key] for key in keys} for k, sw in sweeps.items()}
    return sweep
