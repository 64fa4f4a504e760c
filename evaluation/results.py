"""``DIR/results.md`` of ``motionlap evaluate``: the tables, the claims checked, plot links.

:func:`results_markdown` assembles the document from the results of
:mod:`motionlap.evaluation.paper` (the edits through :func:`motionlap.evaluation.compare.compare`,
Table 1, the alpha/beta sweep); :func:`claims` checks the paper's qualitative
claims against the measured numbers.
"""
from __future__ import annotations

import os

import numpy as np

from motionlap.toolkit.solver import SolverSettings

from .compare import markdown_table
from .methods import (BASELINES, JUDGED, JUDGED_TOLERANCE, METHODS, NO_CONTACTS, OURS,
                      SMOOTHNESS_WEIGHTS, TARGET_BOUND, WARPING_WINDOWS, judged)
from .paper import PAPER_TABLE1

#: The library's own settings, named in the text.
DEFAULTS = SolverSettings()


#: The default tolerance of the bone-length iterations (an RDE), the claim's "about 0".
RDE_TOLERANCE = SolverSettings().tolerance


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
        "the joint accelerations on unconstrained vertices (units/s²); "
        "`acceleration_change_body` = the same with each edited frame's accelerations turned "
        "back by that frame's rigid alignment onto the original (a turn's own change of "
        "direction taken out; equal to the former when the edit does not turn the body); "
        "`foot_skate` = "
        "horizontal travel of the unedited feet's joints (ankle, toe, toe tip, each over its "
        "own contact frames, summed) over the contacts the edit keeps (units); "
        "`pose_distortion` = mean RMS residual after rigid alignment / height; "
        "`time_s` = wall time of one run (build + factor + solve; warping: IK + blend + FK).",
        "",
        "Contacts: ours (`laplacian3dt`) keeps the foot contacts (the default `\"contacts\": "
        "\"keep\"`, detected once per clip on the whole original, per foot joint) and the "
        "ground; `laplacian3dt_no_contacts` is ours with `\"contacts\": \"off\"`. The "
        "Laplacian baselines run through the same `EditSession` with the same detected "
        "contacts, so they hold the same contact rows; motion warping runs its planted-foot "
        "IK (the feet no constraint moves held at their contacts by IK on the legs, eased "
        "over 0.1 s) on the same contacts. `foot_skate` is read on those contacts.", "",
        f"Tuning: motion warping's window over {list(WARPING_WINDOWS)} frames and the "
        f"per-frame Laplacian's smoothness over {list(SMOOTHNESS_WEIGHTS)}: per edit, the "
        f"lowest acceleration change among values with target error <= {TARGET_BOUND}. "
        "Ours runs the EDITS.json defaults untuned.", ""]


def _edit_section(name: str, e: dict, held_out: bool = False) -> list[str]:
    """One edit: what it is, the compare table, contact lift, the judged check, its plots."""
    d = e["result"]["details"]
    params = {m: d["methods"][m]["parameter"] for m in METHODS}
    folder = e.get("folder", name)
    title = f"## {name}: {e['clip']}" + (" (held out)" if held_out else "")
    return [title, "", f"{e['what']}; chunk {d['chunk']}, "
            f"{d['vertices']} graph vertices; unedited feet: "
            f"{', '.join(d['unedited_feet']) or 'none'} "
            f"(foot_skate of the original clip: {_fmt(d['foot_skate_original'])}).", "",
            markdown_table(e["result"]["summary"], params), "",
            "Largest height change of an unedited foot during its contacts (`contact_lift`, "
            "units; not in summary.json): " + ", ".join(
                f"{m} {_fmt(d['methods'][m]['contact_lift'])}" for m in METHODS) + ".", "",
            "Contact positions of the unedited feet held ((joint, frame) pairs): " + ", ".join(
                f"{m} {d['methods'][m].get('contact_frames_held', 0)}" for m in METHODS) + ".",
            "", _judged_line(e["result"]["summary"]), "",
            f"![acceleration]({folder}/acceleration.png) "
            f"![convergence]({folder}/convergence.png) ![feet]({folder}/feet.png)", ""]


def _judged_line(summary: dict) -> str:
    """One edit's check: ours no worse than every baseline (within the tolerance)."""
    j = judged(summary)
    parts = []
    for m in JUDGED:
        r = j[m]
        lost = ", ".join(f"{b} {_fmt(v)}" for b, v in r["losses"].items())
        parts.append(f"{m} {_fmt(r['ours'])} vs best baseline {r['best']} "
                     f"{_fmt(r['baseline'])} ({r['ratio']:.2f}x): "
                     + ("ok" if r["ok"] else f"**worse** than {lost}"))
    return (f"Ours no worse than every baseline within {100 * JUDGED_TOLERANCE:g} %: "
            + "; ".join(parts) + ".")


def judged_table(edits: dict) -> list[str]:
    """The judged property over several edits: one row per edit and measure, markdown.

    Parameters
    ----------
    edits : dict name -> dict
        Entries with a ``result`` (:func:`motionlap.evaluation.compare.compare`).

    Returns
    -------
    list of str
    """
    L = ["| edit | measure | ours | best baseline | its value | ours / it | verdict |",
         "|---|---|---|---|---|---|---|"]
    for name, e in edits.items():
        for m, r in judged(e["result"]["summary"]).items():
            verdict = "ok" if r["ok"] else "worse than " + ", ".join(r["losses"])
            L.append(f"| {name} | {m} | {_fmt(r['ours'])} | {r['best']} | "
                     f"{_fmt(r['baseline'])} | {r['ratio']:.2f} | {verdict} |")
    return L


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
          f"(the library default is alpha {DEFAULTS.alpha:g}, beta {DEFAULTS.beta:g}; the "
          "paper's is alpha 10, beta 5).", ""]
    return L


def _sweep_per_edit(sweep: dict) -> list[str]:
    """The rule on each edit and on the sum of the edits' scores."""
    a, b = sweep["alphas"], sweep["betas"]
    L = ["The same rule on each edit, and on the sum of the four edits' scores (score 2 = as "
         "good as uniform weights on both measures; the paper's alpha 10, beta 5 shown for "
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


def _pct(x: float) -> str:
    """A relative target error as the README writes it: ``0``, ``0.28%``, ``3.8%``."""
    if x < 1e-6:
        return "0"
    return f"{100 * x:.2g}%"


def _method_cell(name: str, parameter: dict) -> str:
    """``motion_warping (W=20)``, ``per_frame_spatial (lambda=8)``, ``**laplacian3dt**``."""
    if name == OURS:
        return f"**{name}**"
    if "window" in parameter:
        return f"{name} (W={parameter['window']:g})"
    if "smoothness" in parameter:
        return f"{name} (lambda={parameter['smoothness']:g})"
    return name


def readme_table(edits: dict) -> list[str]:
    """The README's results table: every method on every edit, the best value in bold.

    Bold: the lowest acceleration change and foot skate of the edit among ours
    and the baselines within the target bound (ours without contacts, shown for
    what keeping contacts changes, is not bolded).

    Parameters
    ----------
    edits : dict name -> dict
        Entries with ``clip`` and a ``result`` (:func:`motionlap.evaluation.compare.compare`).

    Returns
    -------
    list of str
        Markdown lines.
    """
    L = ["| edit (clip) | method | target err | accel change | foot skate | pose distortion |",
         "|---|---|---|---|---|---|"]
    for name, e in edits.items():
        s, d = e["result"]["summary"], e["result"]["details"]["methods"]
        fair = [m for m in (OURS, *BASELINES) if s[m]["target_error_relative_max"] <= TARGET_BOUND]
        best = {k: min((s[m][k] for m in fair), default=None)
                for k in ("acceleration_change", "foot_skate")}
        clip = e["clip"].split("_")[1] + "_" + e["clip"].split("_")[2]
        for i, m in enumerate(METHODS):
            cells = [f"{name} ({clip})" if i == 0 else "", _method_cell(m, d[m]["parameter"]),
                     _pct(s[m]["target_error_relative_max"])]
            for k in ("acceleration_change", "foot_skate"):
                v = f"{s[m][k]:.3g}"
                cells.append(f"**{v}**" if m in fair and s[m][k] == best[k] else v)
            cells.append(f"{s[m]['pose_distortion']:.2g}")
            L.append("| " + " | ".join(cells) + " |")
    return L


def _judged_section(edits: dict, held_out: dict) -> list[str]:
    """The judged property on the evaluation edits and on the held-out ones."""
    L = [f"## Ours against every baseline (foot skate and acceleration change, within "
         f"{100 * JUDGED_TOLERANCE:g} %)", "",
         f"Baselines that miss a target by more than {TARGET_BOUND} are left out. "
         "The four evaluation edits:", ""] + judged_table(edits) + [""]
    if held_out:
        L += ["The held-out edits (never used to choose a setting):", ""]
        L += judged_table(held_out) + [""]
    return L


def results_markdown(edits: dict, table: list[dict], sweep: dict, elapsed: float,
                     quick: bool, held_out: dict | None = None) -> str:
    """DIR/results.md: the tables, the claims checked with their numbers, plot links.

    Parameters
    ----------
    edits : dict name -> dict
        :data:`motionlap.evaluation.paper.EVALUATION_EDITS` entries with a ``result``
        (:func:`motionlap.evaluation.compare.compare`).
    table : list of dict
        :func:`motionlap.evaluation.paper.table1`.
    sweep : dict
        :func:`motionlap.evaluation.paper.combine_sweeps`.
    elapsed : float
        Seconds the whole evaluation took.
    quick : bool
        ``--quick`` was given.
    held_out : dict name -> dict, optional
        :data:`motionlap.evaluation.paper.HELD_OUT_EDITS` entries with a ``result`` and a
        ``folder`` (their plots' folder, relative to results.md).

    Returns
    -------
    str
        Markdown, ending in a newline.
    """
    held_out = held_out or {}
    L = _intro(elapsed, quick)
    for name, e in edits.items():
        L += _edit_section(name, e)
    for name, e in held_out.items():
        L += _edit_section(name, e, held_out=True)
    L += _judged_section(edits, held_out)
    L += ["## README tables", "", "The evaluation edits:", ""] + readme_table(edits) + [""]
    if held_out:
        L += ["The held-out edits:", ""] + readme_table(held_out) + [""]
    L += _table1_section(table)
    L += _sweep_grid(sweep)
    L += _sweep_per_edit(sweep)
    L += ["## The paper's claims, checked", ""] + claims(edits, table)
    return "\n".join(L) + "\n"


def _foot_sliding_claim(edits: dict) -> list[str]:
    """Sec. 4.1, Fig. 2: Gaussian weights slide the unedited foot less than uniform ones.

    Checked twice: as the edits run now (contacts kept: both weightings hold
    the feet, what is left is the slide between held frames) and with the
    contacts off (the paper's setting: nothing holds the feet but the
    Laplacian), when :func:`motionlap.evaluation.paper.without_contacts` was run.
    """
    s = {k: e["result"]["summary"] for k, e in edits.items()}
    if "walk_foot_placement" not in s:
        return []

    def verdict(g, u):
        rel = g / max(u, 1e-300) - 1.0      # how much more the Gaussian weights slide
        said = f"(Gaussian {100 * rel:+.1f} % against uniform)"
        if abs(rel) <= JUDGED_TOLERANCE:
            return f"a tie {said}"
        return ("holds " if rel < 0 else "does NOT hold ") + said

    g, u = s["walk_foot_placement"][OURS], s["walk_foot_placement"]["uniform_weights"]
    rest = [f"{k}: {_fmt(v[OURS]['foot_skate'])} vs {_fmt(v['uniform_weights']['foot_skate'])}"
            for k, v in s.items() if k != "walk_foot_placement"]
    out = [f"* **Gaussian weights limit foot sliding compared with uniform weights "
           f"(sec. 4.1, Fig. 2)**, contacts kept, ours at its default temporal weights "
           f"(alpha {DEFAULTS.alpha:g}, beta {DEFAULTS.beta:g}) against uniform: "
           f"{verdict(g['foot_skate'], u['foot_skate'])} on walk_foot_placement: the unedited "
           f"left foot slides {_fmt(g['foot_skate'])} units (ours) vs "
           f"{_fmt(u['foot_skate'])} (uniform); acceleration change "
           f"{_fmt(g['acceleration_change'])} vs {_fmt(u['acceleration_change'])}.",
           "  Other edits (ours vs uniform foot skate): " + "; ".join(rest) + "."]
    free = {k: e["without_contacts"] for k, e in edits.items() if "without_contacts" in e}
    if free:
        pairs = "; ".join(
            f"{k}: {_fmt(v['gaussian']['foot_skate'])} vs {_fmt(v['uniform']['foot_skate'])}, "
            f"{verdict(v['gaussian']['foot_skate'], v['uniform']['foot_skate'])}; "
            f"acceleration change {_fmt(v['gaussian']['acceleration_change'])} vs "
            f"{_fmt(v['uniform']['acceleration_change'])}" for k, v in free.items())
        out.append("  Contacts off and the paper's alpha 10, beta 5 (the paper's setting), "
                   f"Gaussian vs uniform: {pairs}.")
    return out


def _rotation_claim(s: dict) -> list[str]:
    """Sec. 4.2, Fig. 3: rotation control prevents the distortion of large turns."""
    if "walk_turn_90" not in s:
        return []
    g, n = s["walk_turn_90"][OURS], s["walk_turn_90"]["no_rotation"]
    verdict = "holds" if g["pose_distortion"] < n["pose_distortion"] else "does NOT hold"
    return [f"* **Rotation control prevents the distortion of large turns (sec. 4.2, "
            f"Fig. 3)**: {verdict} on walk_turn_90: pose distortion "
            f"{_fmt(g['pose_distortion'])} (slerped T_k) vs {_fmt(n['pose_distortion'])} "
            f"(none), i.e. {n['pose_distortion'] / max(g['pose_distortion'], 1e-300):.1f}x; "
            f"target error {_fmt(g['target_error_relative_max'])} vs "
            f"{_fmt(n['target_error_relative_max'])}; acceleration change "
            f"{_fmt(g['acceleration_change'])} vs {_fmt(n['acceleration_change'])} in the "
            f"world, {_fmt(g['acceleration_change_body'])} vs "
            f"{_fmt(n['acceleration_change_body'])} in the body's frame."]


def _rde_claim(edits: dict, table: list[dict]) -> list[str]:
    """Table 1, Fig. 5: the RDE goes to about 0 in a few iterations."""
    lines = []
    for k, e in edits.items():
        h = e["result"]["details"]["methods"][OURS]["rde_history"]
        lines.append(f"{k}: " + " -> ".join(_fmt(x) for x in h[:4])
                     + (f" ... {_fmt(h[-1])} after {len(h) - 1} iterations" if len(h) > 4
                        else ""))
    finals = {k: e["result"]["details"]["methods"][OURS]["rde_history"][-1]
              for k, e in edits.items()}
    slow = [k for k, v in finals.items() if v > RDE_TOLERANCE]
    verdict = ("holds" if not slow else
               f"holds on {len(finals) - len(slow)} of {len(finals)} edits; the RDE stays above "
               f"{RDE_TOLERANCE:g} after the iterations on " + ", ".join(slow))
    out = [f"* **RDE goes to about 0 in a few iterations (Table 1, Fig. 5)**: {verdict}. "
           "Ours, contacts kept, re-solved from the start with exactly the default number of "
           "iterations (dual alternation): " + "; ".join(lines) + "."]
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
        ours = v[OURS]
        for m in ("acceleration_change", "foot_skate", "pose_distortion"):
            # better by more than 1 % (ties within float noise are not losses)
            better = [b for b in BASELINES if v[b][m] < 0.99 * ours[m] - 1e-12
                      and v[b]["target_error_relative_max"] <= TARGET_BOUND]
            if better:
                losses.append(f"{k} {m}: " + ", ".join(f"{b} {_fmt(v[b][m])}" for b in better)
                              + f" < ours {_fmt(ours[m])}")
    return ["* **Where ours loses** (a baseline within the target bound does better by "
            "more than 1 %): " + ("; ".join(losses) if losses else "nowhere") + "."]


def _contacts_claim(s: dict) -> list[str]:
    """What keeping the contacts changes: ours against ours with ``"contacts": "off"``."""
    rows = [f"{k}: foot skate {_fmt(v[NO_CONTACTS]['foot_skate'])} -> "
            f"{_fmt(v[OURS]['foot_skate'])}, acceleration change "
            f"{_fmt(v[NO_CONTACTS]['acceleration_change'])} -> "
            f"{_fmt(v[OURS]['acceleration_change'])}, target error "
            f"{_fmt(v[NO_CONTACTS]['target_error_relative_max'])} -> "
            f"{_fmt(v[OURS]['target_error_relative_max'])}"
            for k, v in s.items() if NO_CONTACTS in v]
    return ["* **Keeping the contacts** (ours with `\"contacts\": \"off\"` -> kept): "
            + "; ".join(rows) + "."]


def claims(edits: dict, table: list[dict]) -> list[str]:
    """The qualitative claims of the paper, each with the measured numbers.

    Parameters
    ----------
    edits : dict name -> dict
        As :func:`results_markdown`.
    table : list of dict
        :func:`motionlap.evaluation.paper.table1`.

    Returns
    -------
    list of str
        Markdown bullet lines.
    """
    s = {k: e["result"]["summary"] for k, e in edits.items()}
    return (_foot_sliding_claim(edits) + _rotation_claim(s) + _rde_claim(edits, table)
            + _contacts_claim(s) + _losses(s))
