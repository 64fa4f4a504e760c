"""The measures of one edited clip that the evaluation compares (:mod:`motionlap.toolkit.metrics`).

Every method's result is read against *our* outcome on the same edit: it
supplies the chunk, the control vertices and the requested displacements,
so all methods are measured on the same frames and joints. Contacts are
detected on the original clip (:mod:`motionlap.toolkit.contacts`); the feet that the
edit does not move are the ones whose sliding counts.
"""
from __future__ import annotations

import numpy as np

from motionlap.toolkit.contacts import Contacts, detect_contacts, foot_joints
from motionlap.toolkit.edits import EditOutcome, EditSpec
from motionlap.toolkit.metrics import (acceleration_change, foot_skate, pose_distortion,
                                       relative_distance_error)
from motionlap.toolkit.report import chunk_vertices, free_vertex_mask, target_errors
from motionlap.toolkit.rotations import kabsch
from motionlap.toolkit.skeleton import Motion, up_vector

#: The measures of :func:`edit_metrics`, plus the run's wall time.
METRICS = ("target_error_relative_max", "rde", "acceleration_change",
           "acceleration_change_body", "foot_skate", "pose_distortion", "time_s")


def moving_joints(spec: EditSpec) -> set[int]:
    """Joints that a constraint asks to move (``offset`` / ``position`` with a joint)."""
    return {c.joint for c in spec.constraints
            if c.joint is not None and c.moves}


def unedited_feet(spec: EditSpec, skeleton) -> list[str]:
    """Feet (``"left"``, ``"right"``) none of whose joints is moved by the edit."""
    moved = moving_joints(spec)
    return [side for side, joints in foot_joints(skeleton).items()
            if not moved.intersection(int(j) for j in joints)]


def edited_joint(spec: EditSpec) -> int:
    """The joint shown in the acceleration plot: the first moved joint, else the root."""
    for c in spec.constraints:
        if c.joint is not None and c.moves:
            return int(c.joint)
    return 0


def unedited_foot_skate(original: np.ndarray, edited: np.ndarray, motion: Motion,
                        spec: EditSpec, up_axis: str = "+Y",
                        contacts: Contacts | None = None) -> float:
    """Horizontal travel of the unedited feet over the original's contacts, summed.

    Parameters
    ----------
    original, edited : (F, J, 3) float
        The same frames of the original and of the edited clip.
    motion : Motion
        Supplies the skeleton and the frame time.
    spec : EditSpec
        Decides which feet are unedited (:func:`unedited_feet`).
    up_axis : str
    contacts : Contacts, optional
        Of these frames: the ones the edit keeps (detected on the whole clip,
        :meth:`motionlap.toolkit.contacts.Contacts.frames`); default: detected on
        ``original`` alone.

    Returns
    -------
    float
        Units: the sum over the unedited feet's joints of each joint's travel
        over its own contact frames (:func:`motionlap.toolkit.metrics.foot_skate`).
    """
    sides = foot_skate(original, edited, motion.skeleton, motion.frame_time, up_axis, contacts)
    return float(sum(sides[s]["travel_after"] for s in unedited_feet(spec, motion.skeleton)))


def body_acceleration_change(original: np.ndarray, edited: np.ndarray, frame_time: float,
                             mask: np.ndarray | None = None) -> float:
    """RMS change of joint accelerations seen from the body: each frame's turn taken out.

    :func:`motionlap.toolkit.metrics.acceleration_change` compares acceleration vectors
    in the world, so an edit that turns the body (a 90-degree turn) changes
    every acceleration's direction and scores as a large change even when it
    turns the motion rigidly. Here the edited frame's accelerations are first
    turned back by that frame's rigid alignment onto the original (Kabsch, as
    :func:`motionlap.toolkit.metrics.pose_distortion`); what is left is the change of the
    dynamics in the body's own frame (plus the turn's own Coriolis and
    centripetal terms). For an edit that does not turn the body the two agree.

    Parameters
    ----------
    original, edited : (F, J, 3) float
    frame_time : float
    mask : (F, J) bool, optional
        Vertices to measure; default all.

    Returns
    -------
    float
        Units/s^2.
    """
    if original.shape[0] < 3:
        return 0.0
    R = kabsch(edited, original)[1:-1]
    a0 = np.diff(original, 2, axis=0)
    a1 = np.einsum("fab,fjb->fja", R, np.diff(edited, 2, axis=0))
    diff = np.linalg.norm(a1 - a0, axis=2) / frame_time ** 2
    if mask is not None:
        diff = diff[np.asarray(mask)[1:-1]]
    return float(np.sqrt(np.mean(diff ** 2))) if diff.size else 0.0


def chunk_contacts(outcome: EditOutcome, motion: Motion, up_axis: str = "+Y") -> Contacts:
    """The contacts of the chunk: the ones our edit kept (detected on the whole original).

    Every method is measured on these, so a foot counts as planted on the
    same frames for all of them, and on the frames the edit held.
    """
    a, b = outcome.chunk
    contacts = outcome.contacts
    if contacts is None:
        contacts = detect_contacts(outcome.original, motion.skeleton, motion.frame_time, up_axis)
    return contacts.frames(a, b)


def edit_metrics(positions: np.ndarray, outcome: EditOutcome, motion: Motion, spec: EditSpec,
                 up_axis: str = "+Y") -> dict[str, float]:
    """The compared metrics of one edited clip (:mod:`motionlap.toolkit.metrics`).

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
        vertices of the chunk), ``acceleration_change_body`` (the same, each
        frame's turn taken out: :func:`body_acceleration_change`),
        ``foot_skate`` (horizontal travel of the unedited feet over the
        contacts the edit keeps, :func:`chunk_contacts`, units),
        ``pose_distortion`` (mean over the chunk, relative to the height).
    """
    sk = motion.skeleton
    a, b = outcome.chunk
    _, rel = target_errors(chunk_vertices(positions, outcome), outcome)
    orig = outcome.original[a:b + 1]
    new = positions[a:b + 1]
    free = free_vertex_mask(outcome, sk.num_joints)
    return {
        "target_error_relative_max": float(rel),
        "rde": relative_distance_error(new, sk),
        "acceleration_change": acceleration_change(orig, new, motion.frame_time, free),
        "acceleration_change_body": body_acceleration_change(orig, new, motion.frame_time,
                                                             free),
        "foot_skate": unedited_foot_skate(orig, new, motion, spec, up_axis,
                                          chunk_contacts(outcome, motion, up_axis)),
        "pose_distortion": float(pose_distortion(orig, new, sk.height(up_axis)).mean()),
    }


def contact_lift(positions: np.ndarray, outcome: EditOutcome, motion: Motion, spec: EditSpec,
                 up_axis: str = "+Y") -> float:
    """Largest height change of an unedited foot joint over its contact frames (units).

    ``foot_skate`` is horizontal only; this catches a planted foot that the
    edit lifts off (or pushes into) the ground. Contacts are detected on the
    original, per foot joint (:func:`motionlap.toolkit.contacts.detect_contacts`).

    Parameters
    ----------
    positions : (F, J, 3) float
        The edited clip.
    outcome : EditOutcome
        Ours on the same edit (the chunk and the original).
    motion : Motion
    spec : EditSpec
    up_axis : str

    Returns
    -------
    float
    """
    sk = motion.skeleton
    a, b = outcome.chunk
    orig, new = outcome.original[a:b + 1], positions[a:b + 1]
    up = up_vector(up_axis)
    contacts = chunk_contacts(outcome, motion, up_axis)
    worst = 0.0
    feet = unedited_feet(spec, sk)
    for i, j in enumerate(contacts.joints):
        contact = contacts.mask[:, i]
        if contacts.sides[i] in feet and contact.any():
            dh = (new[contact, j] - orig[contact, j]) @ up
            worst = max(worst, float(np.abs(dh).max()))
    return worst


def original_foot_skate(outcome: EditOutcome, motion: Motion, spec: EditSpec,
                        up_axis: str = "+Y") -> float:
    """``foot_skate`` of the unedited clip itself (the floor the methods are read against)."""
    a, b = outcome.chunk
    orig = outcome.original[a:b + 1]
    return unedited_foot_skate(orig, orig, motion, spec, up_axis,
                               chunk_contacts(outcome, motion, up_axis))
