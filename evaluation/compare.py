"""``motionlap compare``: every method on one edit, the table, summary.json, details.json, plots.

:func:`compare` runs, on the same edit, the 3D+t motion Laplacian
(``laplacian3dt``, the EDITS.json settings, contacts kept by default), the same
with ``"contacts": "off"`` (``laplacian3dt_no_contacts``) and the baselines of
:mod:`motionlap.evaluation.baselines` and :mod:`motionlap.evaluation.warping` (``motion_warping``
with its planted-foot IK, ``uniform_weights``, ``no_rotation``,
``per_frame_spatial``, all on our contacts; :func:`motionlap.evaluation.methods.run_methods`),
writes ``DIR/summary.json`` (``{method: {metric: value}}``), ``DIR/details.json``
and three plots (paper Fig. 4 and 5, feet with contacts). :func:`compare_clip`
does the same from a clip file and an EDITS.json file.
"""
from __future__ import annotations

import os

from motionlap.toolkit.atomic import write_text_atomic
from motionlap.toolkit.edits import EditOutcome, EditSpec, parse_edits
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.io import load_motion
from motionlap.toolkit.jsonio import dumps
from motionlap.toolkit.skeleton import Motion

from .measures import METRICS, contact_lift, edited_joint, original_foot_skate, unedited_feet
from .methods import METHODS, TARGET_BOUND, MethodRun, run_methods
from .plots import plot_acceleration, plot_convergence, plot_feet
from .progress import progress

#: The plots of :func:`compare`: name -> file name in the output folder.
PLOTS = {"acceleration": "acceleration.png", "convergence": "convergence.png",
         "feet": "feet.png"}


def format_table(summary: dict[str, dict[str, float]], reference: float | None = None) -> str:
    """The compare table as fixed-width text.

    Parameters
    ----------
    summary : dict method -> {metric: value}
    reference : float, optional
        ``foot_skate`` of the unedited clip, printed below the table.
    """
    width = {m: max(len(m), 11) + 2 for m in METRICS}
    first = max([len("method"), *map(len, summary)]) + 2
    head = f"{'method':<{first}}" + "".join(f"{m:>{width[m]}}" for m in METRICS)
    lines = [head]
    for name, row in summary.items():
        lines.append(f"{name:<{first}}" + "".join(f"{row[m]:>{width[m]}.4g}" for m in METRICS))
    if reference is not None:
        lines.append(f"(foot_skate of the unedited clip: {reference:.6g})")
    return "\n".join(lines)


def markdown_table(summary: dict[str, dict[str, float]], params: dict | None = None) -> str:
    """The compare table in markdown.

    Parameters
    ----------
    summary : dict method -> {metric: value}
    params : dict method -> dict, optional
        Adds a ``parameter`` column (``"defaults"`` when empty).
    """
    cols = ["method", *METRICS] + (["parameter"] if params else [])
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for name, row in summary.items():
        cells = [name] + [f"{row[m]:.4g}" for m in METRICS]
        if params:
            p = params.get(name) or {}
            cells.append(", ".join(f"{k}={v}" for k, v in p.items()) or "defaults")
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def _details(motion: Motion, spec: EditSpec, ours: EditOutcome, runs: dict[str, MethodRun],
             up_axis: str) -> dict:
    """details.json: the chunk, the feet, each method's parameter, tuning and histories."""
    return {
        "chunk": list(map(int, ours.chunk)),
        "vertices": int(ours.editor.n),
        "unedited_feet": unedited_feet(spec, motion.skeleton),
        "edited_joint": motion.skeleton.names[edited_joint(spec)],
        "foot_skate_original": original_foot_skate(ours, motion, spec, up_axis),
        "target_bound": TARGET_BOUND,
        "contact_mode": ours.contact_mode,
        "methods": {name: {"parameter": runs[name].parameter, "tuning": runs[name].tuning,
                           "contact_frames_held": runs[name].held,
                           "contact_lift": contact_lift(runs[name].positions, ours, motion,
                                                        spec, up_axis),
                           "rde_history": runs[name].rde_history,
                           "energy_history": runs[name].energy_history}
                    for name in METHODS},
    }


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
    details = _details(motion, spec, ours, runs, up_axis)
    os.makedirs(out_dir, exist_ok=True)
    plot_acceleration(os.path.join(out_dir, PLOTS["acceleration"]), motion, ours, runs,
                      edited_joint(spec), title)
    plot_convergence(os.path.join(out_dir, PLOTS["convergence"]), runs, title)
    plot_feet(os.path.join(out_dir, PLOTS["feet"]), motion, ours, runs, up_axis, title)
    write_text_atomic(os.path.join(out_dir, "details.json"), dumps(details))
    write_text_atomic(os.path.join(out_dir, "summary.json"), dumps(summary))
    return {"summary": summary, "details": details, "plots": dict(PLOTS)}


def compare_clip(clip: str | os.PathLike, edits: str | os.PathLike, out_dir: str,
                 up_axis: str = "+Y", **options) -> dict:
    """:func:`compare` on a motion file and an EDITS.json file.

    Parameters
    ----------
    clip : path
        Any format :func:`motionlap.toolkit.io.load_motion` reads; its file name titles the plots.
    edits : path
        EDITS.json (errors name the file and line).
    out_dir : str
    up_axis : str
    **options
        Clip options (``asf=``, ``animation=``: :data:`motionlap.toolkit.io.CLIP_OPTIONS`).

    Returns
    -------
    dict
        As :func:`compare`.
    """
    motion = load_motion(clip, **options)
    spec = parse_edits(edits, motion.skeleton, motion.num_frames)
    progress(f"compare {clip} with {edits}")
    return compare(motion, spec, out_dir, up_axis, os.path.basename(os.fspath(clip)))
