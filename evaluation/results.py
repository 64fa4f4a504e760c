"""``DIR/results.md`` of ``motionlap evaluate``: the tables, the claims checked, plot links.

:func:`results_markdown` assembles the document from the results of
:mod:`evaluation.paper` (the edits through :func:`evaluation.compare.compare`,
Table 1, the alpha/beta sweep); :func:`claims` checks the paper's qualitative
claims against the measured numbers.
"""
from __future__ import annotations

import os

import numpy as np

from .compare import markdown_table
from .methods import METHODS, SMOOTHNESS_WEIGHTS, TARGET_BOUND, WARPING_WINDOWS
from .paper import PAPER_TABLE1


def _fmt(x: float) -> str:
    return f"{x:.3g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.2e}"


def _intro(elapsed: float, quick: bool) -> list[str]:
    """The opening: how the file was made, the metrics, the tuning rule."""
    return [
        "# motionlap evaluation", "",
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


def _edit_section(name: str, e: dict) -> list[str]:
    """One edit: what it is, the compare table, contact lift, its plots."""
    d = e["result"]["details"]
    params = {m: d["methods"][m]["parameter"] for m in METHODS}
    return [f"## {name}: {e['clip']}", "", f"{e['what']}; chunk {d['chunk']}, "
            f"{d['vertices']} graph vertices; unedited feet: {', '.join(d['unedited_feet'])} "
            f"(foot_skate of the original clip: {_fmt(d['foot_skate_original'])}).", "",
            markdown_table(e["result"]["summary"], params), "",
            "Largest height change of an unedited foot during its contacts (`contact_lift`, "
            "units; not in summary.json): " + ", ".join(
                f"{m} {_fmt(d['methods'][m]['contact_lift'])}" for m in METHODS) + ".", "",
            f"![acceleration]({name}/acceleration.png) ![convergence]({name}/convergence.png) "
            f"![feet]({name}/feet.png)", ""]


def _table1_section(table: list[dict]) -> list[str]:
    """Table 1 as measured, and the paper's numbers."""
    L = ["## Table 1 (paper sec. 6.1) on CMU chunks of cmu_02_01_walk.bvh", "",
         "| frames | chunk | alternation | vertices | build + factor (s) "
         "| update, 10 iterations (s) | RDE first solve | RDE after 10 iterations |",
         "|---|---|---|---|---|---|---|---|"]
    for r in table:
        L.append(f"| {r['frames']} | {r['chunk']} "
                 f"| {'dual (ours)' if r['dual'] else 'plain (paper)'} "
                 f"| {r['vertices']} | {r['build_s']:.4f} | {r['update_s']:.4f} "
                 f"| {_fmt(r['rde_first'])} | {_fmt(r['rde_10'])} |")
    paper = "; ".join(f"{k} frames: {v}" for k, v in PAPER_TABLE1.items())
    L += ["", f"Paper (C++, 2.7 GHz): {paper}.", ""]
    return L


def _sweep_grid(sweep: dict) -> list[str]:
    """The alpha x beta grid on walk_foot_placement and the rule's choice."""
    a, b = sweep["alphas"], sweep["betas"]
    L = ["## Temporal weights: alpha x beta on walk_foot_placement", "",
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
          "(the library default is alpha 10, beta 5).", ""]
    return L


def _sweep_per_edit(sweep: dict) -> list[str]:
    """The rule on each edit and on the sum of the edits' scores."""
    a, b = sweep["alphas"], sweep["betas"]
    L = ["The same rule on each edit, and on the sum of the four edits' scores (score 2 = as "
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
    return L


def results_markdown(edits: dict, table: list[dict], sweep: dict, elapsed: float,
                     quick: bool) -> str:
    """DIR/results.md: the tables, the claims checked with their numbers, plot links.

    Parameters
    ----------
    edits : dict name -> dict
        :data:`evaluation.paper.EVALUATION_EDITS` entries with a ``result``
        (:func:`evaluation.compare.compare`).
    table : list of dict
        :func:`evaluation.paper.table1`.
    sweep : dict
        :func:`evaluation.paper.combine_sweeps`.
    elapsed : float
        Seconds the whole evaluation took.
    quick : bool
        ``--quick`` was given.

    Returns
    -------
    str
        Markdown, ending in a newline.
    """
    L = _intro(elapsed, quick)
    for name, e in edits.items():
        L += _edit_section(name, e)
    L += _table1_section(table)
    L += _sweep_grid(sweep)
    L += _sweep_per_edit(sweep)
    L += ["## The paper's claims, checked", ""] + claims(edits, table)
    return "\n".join(L) + "\n"


def _foot_sliding_claim(s: dict) -> list[str]:
    """Sec. 4.1, Fig. 2: Gaussian weights slide the unedited foot less than uniform ones."""
    if "walk_foot_placement" not in s:
        return []
    g, u = s["walk_foot_placement"]["laplacian3dt"], s["walk_foot_placement"]["uniform_weights"]
    rel = (u["foot_skate"] - g["foot_skate"]) / max(u["foot_skate"], 1e-300)
    verdict = ("does NOT hold" if rel < 0 else "holds" if rel > 0.05
               else f"holds only marginally ({100 * rel:.1f} % less sliding)")
    rest = [f"{k}: {_fmt(v['laplacian3dt']['foot_skate'])} vs "
            f"{_fmt(v['uniform_weights']['foot_skate'])}"
            for k, v in s.items() if k != "walk_foot_placement"]
    return [f"* **Gaussian weights limit foot sliding compared with uniform weights "
            f"(sec. 4.1, Fig. 2)**: {verdict} on walk_foot_placement: the unedited left "
            f"foot slides {_fmt(g['foot_skate'])} units (Gaussian) vs "
            f"{_fmt(u['foot_skate'])} (uniform); acceleration change "
            f"{_fmt(g['acceleration_change'])} vs {_fmt(u['acceleration_change'])}.",
            "  Other edits (Gaussian vs uniform foot skate): " + "; ".join(rest) + "."]


def _rotation_claim(s: dict) -> list[str]:
    """Sec. 4.2, Fig. 3: rotation control prevents the distortion of large turns."""
    if "walk_turn_90" not in s:
        return []
    g, n = s["walk_turn_90"]["laplacian3dt"], s["walk_turn_90"]["no_rotation"]
    verdict = "holds" if g["pose_distortion"] < n["pose_distortion"] else "does NOT hold"
    return [f"* **Rotation control prevents the distortion of large turns (sec. 4.2, "
            f"Fig. 3)**: {verdict} on walk_turn_90: pose distortion "
            f"{_fmt(g['pose_distortion'])} (slerped T_k) vs {_fmt(n['pose_distortion'])} "
            f"(none), i.e. {n['pose_distortion'] / max(g['pose_distortion'], 1e-300):.1f}x; "
            f"target error {_fmt(g['target_error_relative_max'])} vs "
            f"{_fmt(n['target_error_relative_max'])}."]


def _rde_claim(edits: dict, table: list[dict]) -> list[str]:
    """Table 1, Fig. 5: the RDE goes to about 0 in a few iterations."""
    lines = []
    for k, e in edits.items():
        h = e["result"]["details"]["methods"]["laplacian3dt"]["rde_history"]
        lines.append(f"{k}: " + " -> ".join(_fmt(x) for x in h[:4])
                     + (f" ... {_fmt(h[-1])} after {len(h) - 1} iterations" if len(h) > 4
                        else ""))
    out = ["* **RDE goes to about 0 in a few iterations (Table 1, Fig. 5)**: default "
           "settings (dual alternation, stop at RDE <= 1e-5): " + "; ".join(lines) + "."]
    for r in table:
        out.append(f"  Table 1 chunk {r['frames']} frames, {'dual' if r['dual'] else 'plain'}: "
                   f"RDE {_fmt(r['rde_first'])} after the first solve, "
                   f"{_fmt(r['rde_history'][3])} after 3 iterations, {_fmt(r['rde_10'])} "
                   "after 10.")
    return out


def _losses(s: dict) -> list[str]:
    """Where a baseline within the target bound beats ours by more than 1 %."""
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
    return ["* **Where ours loses** (a baseline within the target bound does better by "
            "more than 1 %): " + ("; ".join(losses) if losses else "nowhere") + "."]


def claims(edits: dict, table: list[dict]) -> list[str]:
    """The qualitative claims of the paper, each with the measured numbers.

    Parameters
    ----------
    edits : dict name -> dict
        As :func:`results_markdown`.
    table : list of dict
        :func:`evaluation.paper.table1`.

    Returns
    -------
    list of str
        Markdown bullet lines.
    """
    s = {k: e["result"]["summary"] for k, e in edits.items()}
    return (_foot_sliding_claim(s) + _rotation_claim(s) + _rde_claim(edits, table)
            + _losses(s))
