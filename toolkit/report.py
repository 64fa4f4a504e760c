"""REPORT.json: what an edit did, measured (the fields: README, "REPORT.json")."""
from __future__ import annotations

import numpy as np

from .edits import EditOutcome
from .metrics import acceleration_change, foot_skate, pose_distortion, relative_distance_error
from .skeleton import Motion, up_vector


def target_errors(vertices: np.ndarray, outcome: EditOutcome) -> tuple[float, float]:
    """Largest distance to a target, and largest relative to the requested displacement.

    Parameters
    ----------
    vertices : (n, 3) float
        Graph vertices of the solved (or re-read) chunk.
    outcome : EditOutcome

    Returns
    -------
    (target_error_max, target_error_relative_max); the relative error is over
    constraints that ask for a displacement (fixed ones have none), 0 if none do.
    """
    if not len(outcome.control_vertices):
        return 0.0, 0.0
    err = np.linalg.norm(vertices[outcome.control_vertices] - outcome.targets, axis=1)
    req = np.linalg.norm(outcome.requested, axis=1)
    moving = req > 1e-9 * outcome.editor.height
    rel = float((err[moving] / req[moving]).max()) if moving.any() else 0.0
    return float(err.max()), rel


def free_vertex_mask(outcome: EditOutcome, num_joints: int) -> np.ndarray:
    """Joints of the edited chunk that no user constraint holds: (chunk frames, J) bool.

    Joints merged into one graph vertex are constrained together. The
    dynamics measure (``acceleration_change``) is taken over these.
    """
    ed = outcome.editor
    a, b = outcome.chunk
    g0 = outcome.graph_frames[0]
    free = np.ones((b - a + 1, num_joints), dtype=bool)
    ctrl = outcome.control_vertices
    if len(ctrl):
        frames = ctrl // ed.Jg + g0 - a
        verts = ctrl % ed.Jg
        ok = (frames >= 0) & (frames < len(free))
        hit = np.zeros((b - a + 1, ed.Jg), dtype=bool)
        hit[frames[ok], verts[ok]] = True
        free &= ~hit[:, ed.graph.joint_vertex]
    return free


def chunk_vertices(positions: np.ndarray, outcome: EditOutcome) -> np.ndarray:
    """Graph vertices (n, 3) of the graph frames of ``positions`` (F, J, 3)."""
    g0, g1 = outcome.graph_frames
    ed = outcome.editor
    return positions[g0:g1 + 1][:, ed.graph.vertex_joint].reshape(-1, 3)


def _travel(X: np.ndarray) -> float:
    """Length of the path through the points X (k, 3)."""
    return float(np.linalg.norm(np.diff(X, axis=0), axis=1).sum())


def kept_report(outcome: EditOutcome, written: np.ndarray, skeleton, up_axis: str) -> dict:
    """What the edit kept (contacts, ground, objects), measured on the written clip.

    ``contacts.drift_max``: the farthest a kept contact frame of the written
    clip is from where it was held (its original place, moved with the body
    or by the user); ``ground.below_max``: the deepest a joint of the written
    chunk goes below the ground.
    """
    a, b = outcome.chunk
    out: dict = {"contacts": {"mode": outcome.contact_mode}}
    if outcome.contacts is not None:
        out["contacts"].update(outcome.contacts.report(skeleton))
    drift, slide, lift = 0.0, 0.0, 0.0
    runs, free = [], []
    up = up_vector(up_axis)
    flat = np.eye(3) - np.outer(up, up)
    for run in outcome.planted:
        entry = {"joint": skeleton.names[run.joint], "frames": list(run.frames),
                 "moved": [float(x) for x in run.displacement]}
        if run.free:
            # held to itself: how much more it slides, and how far its height changes
            new, old = written[run.held, run.joint], outcome.original[run.held, run.joint]
            slide = max(slide, _travel(new @ flat) - _travel(old @ flat))
            lift = max(lift, float(np.abs((new - run.targets) @ up).max()))
            free.append(entry)
            continue
        gap = np.linalg.norm(written[run.held, run.joint] - run.targets, axis=1)
        drift = max(drift, float(gap.max()))
        runs.append(entry)
    out["contacts"]["kept_runs"] = len(runs)
    out["contacts"]["moved_runs"] = [r for r in runs if any(r["moved"])]
    out["contacts"]["drift_max"] = drift
    out["contacts"]["free_runs"] = free
    out["contacts"]["free_slide_max"] = slide
    out["contacts"]["free_height_change_max"] = lift
    kept = outcome.kept
    if kept is not None:
        out["active_set"] = {"iterations": kept.iterations, "updates": kept.updates,
                             "converged": kept.converged, "unmet": kept.unmet,
                             "rows": kept.rows, "worst": kept.worst}
    if outcome.ground is not None:
        below = outcome.ground - written[a:b + 1] @ up
        out["ground"] = {"height": float(outcome.ground),
                         "below_max": float(np.maximum(below, 0.0).max(initial=0.0))}
    else:
        out["ground"] = None
    return out


def edit_report(motion: Motion, outcome: EditOutcome, written: Motion,
                up_axis: str = "+Y") -> dict:
    """The REPORT.json dictionary.

    Parameters
    ----------
    motion : Motion
        The input clip.
    outcome : EditOutcome
    written : Motion
        The motion as it will be written (rotations fitted to the positions);
        its forward kinematics is measured too (``bvh`` block).
    up_axis : str
    """
    ed, res = outcome.editor, outcome.result
    a, b = outcome.chunk
    verts = res.vertices.reshape(-1, 3)
    err_max, err_rel = target_errors(verts, outcome)
    written_pos = written.positions()
    w_err_max, w_err_rel = target_errors(chunk_vertices(written_pos, outcome), outcome)
    sk = motion.skeleton
    height = sk.height(up_axis)
    free = free_vertex_mask(outcome, sk.num_joints)
    orig_chunk = outcome.original[a:b + 1]
    new_chunk = outcome.positions[a:b + 1]
    distortion = pose_distortion(orig_chunk, new_chunk, height)
    s = ed.settings
    return {
        "frames": int(b - a + 1),
        "chunk": [int(a), int(b)],
        "joints": int(sk.num_joints),
        "graph_joints": int(ed.Jg),
        "vertices": int(ed.n),
        "constraints": int(len(outcome.control_vertices)),
        "iterations": int(res.iterations),
        "rde_history": [float(x) for x in res.rde_history],
        "rde": float(res.rde_history[-1]),
        "target_error_max": err_max,
        "target_error_relative_max": err_rel,
        # factor: the factorization of the constraint set and the low-rank updates the active
        # set made; solve: the alternation itself (every iteration, all it keeps included)
        "timings": {"build_s": ed.build_s,
                    "factor_s": outcome.kept.factor_seconds if outcome.kept else ed.factor_s,
                    "solve_s": outcome.kept.seconds - outcome.kept.factor_seconds
                    if outcome.kept else res.solve_s},
        "factorization": ed.factor.kind,
        "settings": {**s.edits_json(), "dual": s.dual},
        "kept": kept_report(outcome, written_pos, sk, up_axis),
        "bvh": {
            "rde": relative_distance_error(written_pos[a:b + 1], sk),
            "target_error_max": w_err_max,
            "target_error_relative_max": w_err_rel,
            "max_deviation_from_solver": float(np.abs(written_pos - outcome.positions).max()),
        },
        "metrics": {
            "height": height,
            "acceleration_change": acceleration_change(orig_chunk, new_chunk, motion.frame_time,
                                                       free),
            "foot_skate": foot_skate(orig_chunk, new_chunk, sk, motion.frame_time, up_axis,
                                     None if outcome.contacts is None
                                     else outcome.contacts.frames(a, b)),
            "pose_distortion_mean": float(distortion.mean()),
            "pose_distortion_max": float(distortion.max()),
        },
    }
