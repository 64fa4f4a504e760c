"""Our method and the four baselines on one edit, each measured by
:mod:`motionlap.evaluation.measures`.

Ours (``laplacian3dt``) keeps the foot contacts (the EDITS.json default,
``"contacts": "keep"``); ``laplacian3dt_no_contacts`` is ours with
``"contacts": "off"``, shown so that what keeping contacts changes can be
read off. The baselines keep the same contacts: the Laplacian ones run
through :class:`motionlap.toolkit.edits.EditSession` with our contact detection
(:func:`motionlap.evaluation.baselines.apply_edits_with`), so they get the same contact
rows; motion warping runs its planted-foot IK on the same contacts
(:func:`motionlap.evaluation.warping.motion_warping`).

Tuning of the baselines (the same rule for both tunable ones): each is run
on a small grid of its one parameter (motion warping: the blend window;
per-frame Laplacian: the smoothness weight) and the value with the lowest
``acceleration_change`` among those whose ``target_error_relative_max`` is at
most :data:`TARGET_BOUND` is kept (the lowest target error if none is). Ours
is *not* tuned per edit: it runs the EDITS.json settings (the defaults of
:class:`motionlap.toolkit.solver.SolverSettings` unless the file sets them).

:func:`judged` checks the property the issue judges: ours no worse than every
baseline, within :data:`JUDGED_TOLERANCE`, on :data:`JUDGED`.
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from motionlap.toolkit.contacts import detect_contacts
from motionlap.toolkit.edits import EditOutcome, EditSpec
from motionlap.toolkit.skeleton import Motion
from motionlap.toolkit.solver import MotionLaplacianEditor

from .baselines import PerFrameSpatialEditor, apply_edits_with
from .measures import METRICS, edit_metrics, unedited_feet
from .warping import motion_warping, plant_targets

OURS = "laplacian3dt"
NO_CONTACTS = "laplacian3dt_no_contacts"
METHODS = (OURS, NO_CONTACTS, "motion_warping", "uniform_weights", "no_rotation",
           "per_frame_spatial")
#: The methods ours is judged against (ours without contacts is ours, shown for reference).
BASELINES = METHODS[2:]
#: The judged measures, and how much worse than a baseline ours may be on each (relative).
JUDGED = ("foot_skate", "acceleration_change")
JUDGED_TOLERANCE = 0.02
TARGET_BOUND = 0.05
WARPING_WINDOWS = (5, 10, 20, 40, 80, 160)
SMOOTHNESS_WEIGHTS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)
#: The solver variants that are baselines: our solver with one setting changed.
SOLVER_VARIANTS = (("uniform_weights", {"uniform": True}), ("no_rotation", {"rotation": "none"}))


def laplacian_editor(skeleton, positions, settings, distances) -> MotionLaplacianEditor:
    """The editor factory of our method, for
    :func:`motionlap.evaluation.baselines.apply_edits_with`."""
    return MotionLaplacianEditor(skeleton, positions, settings, distances=distances)


@dataclass
class MethodRun:
    """One method on one edit.

    Attributes
    ----------
    positions : (F, J, 3) float
        The edited clip.
    metrics : dict
        :func:`motionlap.evaluation.measures.edit_metrics` plus ``time_s``.
    rde_history, energy_history : list of float
        Per iteration (the iterative methods; empty or one value otherwise).
    parameter : dict
        The chosen parameter (tuned baselines) or the changed setting (variants).
    tuning : list of dict
        Every value tried, with its metrics (tuned baselines).
    held : int
        (joint, frame) contact positions of the unedited feet the method held:
        the contact rows of a Laplacian editor, the planted-foot IK targets of
        motion warping.
    """

    positions: np.ndarray
    metrics: dict[str, float]
    rde_history: list[float] = field(default_factory=list)
    energy_history: list[float] = field(default_factory=list)
    parameter: dict = field(default_factory=dict)
    tuning: list[dict] = field(default_factory=list)
    held: int = 0


def _laplacian_run(motion, spec, P, factory, up_axis, reference=None, contacts=None):
    """One Laplacian-type editor on the edit: timed, measured, and re-solved for Fig. 5.

    ``contacts``: ours (detected once on the whole clip), so every editor
    holds the same contact runs; ``reference``: our outcome, which the
    measures are read against (default: this run's own).
    """
    t0 = time.perf_counter()
    outcome = apply_edits_with(factory, motion, spec, P, up=up_axis, contacts=contacts)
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
                              list(tracked.energy_history),
                              held=held_contact_frames(outcome, spec, motion.skeleton))


def held_contact_frames(outcome: EditOutcome, spec: EditSpec, skeleton) -> int:
    """How many (joint, frame) contact positions of the unedited feet the edit held."""
    if outcome.contacts is None:
        return 0
    side = dict(zip(map(int, outcome.contacts.joints), outcome.contacts.sides))
    feet = unedited_feet(spec, skeleton)
    return int(sum(len(p.held) for p in outcome.planted if side.get(int(p.joint)) in feet))


def judged(summary: dict[str, dict[str, float]], tolerance: float = JUDGED_TOLERANCE) -> dict:
    """Is ours no worse than every baseline, within ``tolerance``, on each judged measure?

    Baselines whose ``target_error_relative_max`` exceeds :data:`TARGET_BOUND`
    are left out (they did not make the edit); the others are compared one by one.

    Parameters
    ----------
    summary : dict method -> {metric: value}
        One edit (:func:`motionlap.evaluation.compare.compare`'s ``summary``).
    tolerance : float
        Ours passes a measure when ``ours <= (1 + tolerance) * baseline`` for every baseline.

    Returns
    -------
    dict measure -> dict
        ``ours``, ``best`` (the baseline lowest on that measure), ``baseline`` (its
        value), ``ratio`` (ours / it), ``losses`` (baselines ours is worse than beyond
        the tolerance, with their values) and ``ok``.
    """
    ours = summary[OURS]
    fair = [b for b in BASELINES if b in summary
            and summary[b]["target_error_relative_max"] <= TARGET_BOUND]
    out = {}
    for m in JUDGED:
        best = min(fair, key=lambda b: summary[b][m])
        losses = {b: summary[b][m] for b in fair if ours[m] > (1 + tolerance) * summary[b][m]}
        out[m] = {"ours": ours[m], "best": best, "baseline": summary[best][m],
                  "ratio": ours[m] / max(summary[best][m], 1e-300), "losses": losses,
                  "ok": not losses}
    return out


def _pick(candidates: list[dict]) -> dict:
    """The tuning rule: lowest acceleration change within the target bound."""
    ok = [c for c in candidates if c["target_error_relative_max"] <= TARGET_BOUND]
    if ok:
        return min(ok, key=lambda c: c["acceleration_change"])
    return min(candidates, key=lambda c: c["target_error_relative_max"])


def _tuned_motion_warping(motion: Motion, spec: EditSpec, P: np.ndarray, ours: EditOutcome,
                          up_axis: str, windows) -> MethodRun:
    """Motion warping with its planted-foot IK on our contacts, the window by the tuning rule."""
    tuning, best = [], None
    sides = unedited_feet(spec, motion.skeleton)
    for w in windows:
        t0 = time.perf_counter()
        _, pos = motion_warping(motion, spec, w, P, contacts=ours.contacts, up=up_axis)
        elapsed = time.perf_counter() - t0
        m = edit_metrics(pos, ours, motion, spec, up_axis)
        m["time_s"] = elapsed
        tuning.append({"window": w, **m})
        if best is None or _pick([best[0], tuning[-1]]) is tuning[-1]:
            best = (tuning[-1], pos)
    chosen, pos = best
    held = sum(len(fr) for fr in plant_targets(motion, motion, P, ours.contacts, sides,
                                               spec).values())
    return MethodRun(pos, {k: chosen[k] for k in METRICS}, [chosen["rde"]], [],
                     {"window": chosen["window"]}, tuning, held)


def _solver_variant(motion: Motion, spec: EditSpec, P: np.ndarray, ours: EditOutcome,
                    up_axis: str, change: dict) -> MethodRun:
    """Our solver with ``change`` applied to the edit's settings (a baseline), our contacts."""
    variant = dataclasses.replace(spec, settings=dataclasses.replace(spec.settings, **change))
    _, run = _laplacian_run(motion, variant, P, laplacian_editor, up_axis, ours, ours.contacts)
    run.parameter = change
    return run


def _no_contacts(motion: Motion, spec: EditSpec, P: np.ndarray, ours: EditOutcome,
                 up_axis: str) -> MethodRun:
    """Ours with ``"contacts": "off"`` (the ground and the rest of the spec as they are)."""
    variant = dataclasses.replace(spec, contacts="off")
    _, run = _laplacian_run(motion, variant, P, laplacian_editor, up_axis, ours, ours.contacts)
    run.parameter = {"contacts": "off"}
    return run


def _tuned_per_frame_spatial(motion: Motion, spec: EditSpec, P: np.ndarray, ours: EditOutcome,
                             up_axis: str, smoothness) -> MethodRun:
    """The per-frame spatial Laplacian (our contacts) with the smoothness by the tuning rule."""
    tuning, best = [], None
    for lam in smoothness:
        _, run = _laplacian_run(
            motion, spec, P,
            lambda sk, p, s, d, lam=lam: PerFrameSpatialEditor(sk, p, s, distances=d,
                                                               smoothness=lam),
            up_axis, ours, ours.contacts)
        tuning.append({"smoothness": lam, **run.metrics})
        if best is None or _pick([best[0], tuning[-1]]) is tuning[-1]:
            best = (tuning[-1], run)
    run = best[1]
    run.parameter = {"smoothness": best[0]["smoothness"]}
    run.tuning = tuning
    return run


def run_methods(motion: Motion, spec: EditSpec, up_axis: str = "+Y",
                windows=WARPING_WINDOWS, smoothness=SMOOTHNESS_WEIGHTS
                ) -> tuple[EditOutcome, dict[str, MethodRun]]:
    """Our method, ours without contacts and the four baselines on one edit.

    Parameters
    ----------
    motion : Motion
    spec : EditSpec
        Ours runs it as it is (contacts kept unless it says ``"off"``).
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
        In the order of :data:`METHODS`.
    """
    P = motion.positions()
    contacts = detect_contacts(P, motion.skeleton, motion.frame_time, up_axis)
    runs: dict[str, MethodRun] = {}
    ours, runs[OURS] = _laplacian_run(motion, spec, P, laplacian_editor, up_axis,
                                      contacts=contacts)
    runs[NO_CONTACTS] = _no_contacts(motion, spec, P, ours, up_axis)
    runs["motion_warping"] = _tuned_motion_warping(motion, spec, P, ours, up_axis, windows)
    for name, change in SOLVER_VARIANTS:
        runs[name] = _solver_variant(motion, spec, P, ours, up_axis, change)
    runs["per_frame_spatial"] = _tuned_per_frame_spatial(motion, spec, P, ours, up_axis,
                                                         smoothness)
    return ours, runs
