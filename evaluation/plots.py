"""The evaluation's figures (matplotlib, extra ``eval``, imported only to draw, Agg backend).

* :func:`plot_acceleration`: one joint's acceleration over the chunk (paper Fig. 4);
* :func:`plot_convergence`: RDE and energy per iteration (paper Fig. 5);
* :func:`plot_feet`: foot heights and ground-plane paths, contacts shaded;
* :func:`plot_sweep`: the alpha x beta heat maps (paper sec. 4.1).

Every PNG is written atomically.
"""
from __future__ import annotations

import numpy as np

from motionlap.toolkit.atomic import atomic_path
from motionlap.toolkit.contacts import contact_runs, detect_contacts, foot_joints
from motionlap.toolkit.edits import EditOutcome
from motionlap.toolkit.errors import optional_import
from motionlap.toolkit.metrics import acceleration_magnitude, pose_jumps
from motionlap.toolkit.skeleton import Motion, up_vector

from .methods import MethodRun


def _pyplot():
    matplotlib = optional_import("matplotlib", "plotting")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


STYLE = {
    "original": dict(color="black", lw=2.2, ls="-"),
    "laplacian3dt": dict(color="tab:red", lw=1.6, ls="-"),
    "laplacian3dt_no_contacts": dict(color="tab:brown", lw=1.2, ls=":"),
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
    """Acceleration magnitude of one joint over the chunk (paper Fig. 4): original and methods.

    Parameters
    ----------
    path : str
        The PNG to write.
    motion : Motion
    outcome : EditOutcome
        Ours (the chunk and the original positions).
    runs : dict method -> MethodRun
        :func:`motionlap.evaluation.methods.run_methods`.
    joint : int
    title : str
    """
    plt = _pyplot()
    a, b = outcome.chunk
    frames = np.arange(a, b + 1)
    # a jump of the pose (CMU's T-pose frame 0) is no acceleration: the frames whose second
    # difference spans one are left out, or they set the scale (145,000 against ~1,000)
    jumps = pose_jumps(outcome.original, motion.skeleton.height())
    spans_jump = np.isin(frames, np.concatenate([jumps, jumps + 1]))
    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)

    def shown(acc):
        return np.where(spans_jump, np.nan, acc)[1:-1]

    orig = acceleration_magnitude(outcome.original[a:b + 1], motion.frame_time)[:, joint]
    groups = (("laplacian3dt", "motion_warping", "per_frame_spatial"),
              ("laplacian3dt", "laplacian3dt_no_contacts", "uniform_weights", "no_rotation"))
    for ax, group in zip(axes, groups):
        ax.plot(frames[1:-1], shown(orig), label="original", **STYLE["original"])
        for name in group:
            acc = acceleration_magnitude(runs[name].positions[a:b + 1],
                                         motion.frame_time)[:, joint]
            ax.plot(frames[1:-1], shown(acc), label=name, **STYLE[name])
        ax.set_ylabel("|acceleration| (units/s²)")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("frame")
    left_out = [f"{f}->{f + 1}" for f in jumps if a <= f + 1 and f <= b]
    axes[0].set_title(f"{title}: acceleration of {motion.skeleton.names[joint]} "
                      "(cf. paper Fig. 4)"
                      + (f"; pose jump {', '.join(left_out)} left out" if left_out else ""))
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_convergence(path: str, runs: dict[str, MethodRun], title: str = "") -> None:
    """RDE and total energy per iteration (paper Fig. 5) of the iterative methods.

    Parameters
    ----------
    path : str
    runs : dict method -> MethodRun
        Those without an energy history (motion warping) are left out.
    title : str
    """
    plt = _pyplot()
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
    markers = {"laplacian3dt": "o", "laplacian3dt_no_contacts": "v", "uniform_weights": "s",
               "no_rotation": "x", "per_frame_spatial": "^"}
    for name, run in runs.items():
        if not run.energy_history:
            continue
        style = dict(STYLE[name], marker=markers.get(name, "o"),
                     ms=5 if name == "no_rotation" else 3)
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


def _foot_heights(ax, frames: np.ndarray, series: dict[str, np.ndarray], joints: np.ndarray,
                  contact: np.ndarray, up: np.ndarray, side: str, legend: bool) -> None:
    """One foot's lowest point over the chunk, the original's contact runs shaded."""
    for i, run in enumerate(contact_runs(contact)):
        ax.axvspan(frames[run[0]], frames[run[-1]], color="0.85",
                   label="contact (original)" if i == 0 else None)
    for name, pos in series.items():
        ax.plot(frames, (pos[:, joints] @ up).min(axis=1), label=name, **STYLE[name])
    ax.set_title(f"{side} foot: lowest point height")
    ax.set_xlabel("frame")
    ax.set_ylabel("height (units)")
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(fontsize=7, loc="best", framealpha=0.6)


def _foot_paths(ax, series: dict[str, np.ndarray], joints: np.ndarray, contact: np.ndarray,
                plane: list[int], side: str) -> None:
    """One foot's ground-plane path per method, contact frames dotted."""
    for name, pos in series.items():
        p = pos[:, joints].mean(axis=1)
        ax.plot(p[:, plane[0]], p[:, plane[1]], **STYLE[name], label=name)
        pc = p[contact]
        ax.plot(pc[:, plane[0]], pc[:, plane[1]], ".", ms=3, color=STYLE[name]["color"])
    ax.set_title(f"{side} foot: ground-plane path (dots: contacts; axes not to scale)")
    ax.set_xlabel("xyz"[plane[0]])
    ax.set_ylabel("xyz"[plane[1]])
    ax.grid(alpha=0.3)


def plot_feet(path: str, motion: Motion, outcome: EditOutcome, runs: dict[str, MethodRun],
              up_axis: str = "+Y", title: str = "") -> None:
    """Foot heights over the chunk and ground-plane trajectories, contacts shaded.

    One column per foot (:func:`motionlap.toolkit.contacts.foot_joints`); the contacts
    shaded are the ones the edit kept (detected on the whole original clip,
    :func:`motionlap.toolkit.contacts.detect_contacts`).

    Parameters
    ----------
    path : str
    motion : Motion
    outcome : EditOutcome
        Ours (the chunk and the original positions).
    runs : dict method -> MethodRun
    up_axis : str
    title : str
    """
    plt = _pyplot()
    sk = motion.skeleton
    a, b = outcome.chunk
    frames = np.arange(a, b + 1)
    up = up_vector(up_axis)
    plane = [i for i in range(3) if up[i] == 0]
    feet = foot_joints(sk)
    sides = list(feet)
    contacts = (outcome.contacts if outcome.contacts is not None else
                detect_contacts(outcome.original, sk, motion.frame_time, up_axis)).frames(a, b)
    fig, axes = plt.subplots(2, len(sides), figsize=(6 * len(sides), 8), squeeze=False)
    orig = outcome.original[a:b + 1]
    series = {"original": orig, **{n: r.positions[a:b + 1] for n, r in runs.items()}}
    for col, side in enumerate(sides):
        joints = feet[side]
        contact = contacts.foot(side)
        _foot_heights(axes[0, col], frames, series, joints, contact, up, side, col == 0)
        _foot_paths(axes[1, col], series, joints, contact, plane, side)
    fig.suptitle(f"{title}: feet")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_sweep(path: str, sweep: dict) -> None:
    """Heat maps of the sweep: foot skate of the unedited foot, acceleration change.

    Parameters
    ----------
    path : str
    sweep : dict
        :func:`motionlap.evaluation.paper.alpha_beta_sweep` (``alphas``, ``betas``,
        ``foot_skate``, ``acceleration_change`` as (A, B) nested lists,
        ``best``); the chosen cell is outlined in red.
    """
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
