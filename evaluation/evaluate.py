"""``motionlap evaluate``: the paper's results on CMU clips, in one run.

:func:`evaluate` runs the four edits of :data:`motionlap.evaluation.paper.EVALUATION_EDITS`
through :func:`motionlap.evaluation.compare.compare` (one folder each), the held-out
edits of :data:`motionlap.evaluation.paper.HELD_OUT_EDITS` (``DIR/heldout/NAME``), the Table 1
reproduction (paper sec. 6.1), the alpha/beta sweep (paper sec. 4.1), and
writes ``DIR/table1.json``, ``DIR/alpha_beta.json``, ``DIR/alpha_beta.png``
and ``DIR/results.md`` (:mod:`motionlap.evaluation.results`).
"""
from __future__ import annotations

import os
import time
from typing import Callable

from motionlap.toolkit.atomic import write_text_atomic
from motionlap.toolkit.edits import parse_edits
from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.io import load_motion
from motionlap.toolkit.jsonio import dumps
from motionlap.toolkit.paths import shared_dir
from motionlap.toolkit.skeleton import Motion

from .compare import compare
from .methods import OURS
from .paper import (EVALUATION_EDITS, HELD_OUT_EDITS, QUICK_SWEEP_ALPHAS, QUICK_SWEEP_BETAS,
                    SWEEP_ALPHAS, SWEEP_BETAS, alpha_beta_sweep, combine_sweeps,
                    resolve_pivots, table1, without_contacts)
from .plots import plot_sweep
from .progress import progress
from .results import results_markdown


def _clip_loader(mocap: str) -> Callable[[str], Motion]:
    """``clip(name)``: the clip ``mocap/name``, read once."""
    clips: dict[str, Motion] = {}

    def clip(name: str) -> Motion:
        if name not in clips:
            clips[name] = load_motion(os.path.join(mocap, name))
        return clips[name]

    return clip


def _run_edits(clip: Callable[[str], Motion], out: str, catalogue: dict = EVALUATION_EDITS,
               folder: str = "") -> dict:
    """Every edit of ``catalogue`` through :func:`compare`, in ``out/folder/NAME``; its
    EDITS.json too. Each entry gets ``result`` and ``folder`` (relative to ``out``)."""
    edits = {}
    names = list(catalogue)
    for i, name in enumerate(names):
        e = catalogue[name]
        progress(f"[{i + 1}/{len(names)}] compare {name} on {e['clip']}")
        m = clip(e["clip"])
        doc = resolve_pivots(e["edits"], m)
        spec = parse_edits(doc, m.skeleton, m.num_frames)
        where = os.path.join(folder, name) if folder else name
        write_text_atomic(os.path.join(out, where, "EDITS.json"), dumps(doc))
        edits[name] = {**e, "folder": where,
                       "result": compare(m, spec, os.path.join(out, where), "+Y", name)}
        s = edits[name]["result"]["summary"][OURS]
        progress(f"    ours: target {s['target_error_relative_max']:.3g}, rde {s['rde']:.2g}, "
                 f"skate {s['foot_skate']:.3g}, accel {s['acceleration_change']:.3g}")
    return edits


def _run_sweeps(clip: Callable[[str], Motion], quick: bool) -> dict:
    """The alpha/beta sweep on every edit (``quick``: a smaller grid, the walk only)."""
    if quick:
        alphas, betas = QUICK_SWEEP_ALPHAS, QUICK_SWEEP_BETAS
    else:
        alphas, betas = SWEEP_ALPHAS, SWEEP_BETAS
    sweeps = {}
    sweep_edits = ["walk_foot_placement"] if quick else list(EVALUATION_EDITS)
    for name in sweep_edits:
        e = EVALUATION_EDITS[name]
        progress(f"alpha/beta sweep on {name} ({len(alphas)} x {len(betas)} runs)")
        m = clip(e["clip"])
        sweeps[name] = alpha_beta_sweep(m, resolve_pivots(e["edits"], m), alphas, betas)
    return combine_sweeps(sweeps, alphas, betas)


def evaluate(out: str, mocap: str | os.PathLike | None = None, quick: bool = False) -> str:
    """The whole evaluation: the edits, the held-out edits, Table 1, the sweep, results.md.

    Parameters
    ----------
    out : str
        Output folder (created; an existing file is an error).
    mocap : path, optional
        Folder of the CMU clips; default ``../shared/mocap``
        (:func:`motionlap.toolkit.paths.shared_dir`).
    quick : bool
        Fewer Table 1 repeats and a smaller sweep on one edit.

    Returns
    -------
    str
        The markdown written to ``out/results.md``.
    """
    t_start = time.perf_counter()
    mocap = os.path.normpath(mocap or shared_dir() / "mocap")
    if not os.path.isdir(mocap):
        raise MotionlapError("--mocap: no such folder (the CMU clips of ../shared/mocap)", mocap)
    if os.path.exists(out) and not os.path.isdir(out):
        raise MotionlapError("-o: is a file, expected a folder", out)
    clip = _clip_loader(mocap)
    edits = _run_edits(clip, out)
    for name, e in edits.items():   # the paper's sliding claim is about free feet
        m = clip(e["clip"])
        e["without_contacts"] = without_contacts(m, resolve_pivots(e["edits"], m))
    progress("held-out edits")
    held_out = _run_edits(clip, out, HELD_OUT_EDITS, "heldout")
    progress("Table 1 (254- and 115-frame chunks, plain and dual alternation)")
    table = table1(clip("cmu_02_01_walk.bvh"), repeats=2 if quick else 5)
    sweep = _run_sweeps(clip, quick)
    plot_sweep(os.path.join(out, "alpha_beta.png"), sweep)
    write_text_atomic(os.path.join(out, "table1.json"), dumps(table))
    write_text_atomic(os.path.join(out, "alpha_beta.json"), dumps(sweep))
    elapsed = time.perf_counter() - t_start
    md = results_markdown(edits, table, sweep, elapsed, quick, held_out)
    write_text_atomic(os.path.join(out, "results.md"), md)
    progress(f"done in {elapsed:.1f} s: {os.path.join(out, 'results.md')}")
    return md
