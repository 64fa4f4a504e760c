"""The body's frame and rest pose: its up, forward and left directions in the positions' own
frame (:func:`body_frame`), and whether it stands in a T- or an A-pose (:func:`rest_pose_kind`).

Directions follow a right-handed frame: ``forward = left x up`` (a body standing
Y-up with its left hand at +X faces +Z).
"""
from __future__ import annotations

import numpy as np

from .bones import SIDES, HumanoidMap
from .errors import MotionlapError


#: Upper arms within this many degrees of the horizontal make a T-pose.
T_POSE_MAX_DEGREES = 15.0
#: Upper arms this many degrees below the horizontal make an A-pose.
A_POSE_DEGREES = (20.0, 60.0)


def _unit(v: np.ndarray) -> np.ndarray | None:
    n = float(np.linalg.norm(v))
    return None if n <= 1e-12 else v / n


def body_frame(positions, hmap: HumanoidMap) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The body's up, forward and left directions, in the positions' frame.

    Up runs from the middle of the feet to the head; without both, from the
    hips (else the middle of the upper legs, else of the feet) to the head
    (else the neck, upper chest, chest or spine). Left runs
    from the right limbs to the left ones (upper legs and upper arms, else
    shoulders, each pair's direction averaged), made orthogonal to up, and
    ``forward = left x up`` (right-handed: standing Y-up with the left hand at
    +X faces +Z). When left and right are unknown, forward is where the toes
    point and ``left = up x forward``. Names that put the toes behind the
    body (a mirrored rig, or left and right swapped) are an error.

    Parameters
    ----------
    positions : (J, 3) float
    hmap : HumanoidMap

    Returns
    -------
    up, forward, left : (3,) float
        Orthonormal unit vectors.

    Raises
    ------
    MotionlapError
        When the map has no head or spine above the hips, or neither sided
        limbs nor toes.
    """
    P = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    b = hmap.bones

    def mean(*bones):
        js = [b[x] for x in bones if x in b]
        return P[js].mean(axis=0) if len(js) == len(bones) else None

    # Feet to head is the standing direction; the hips sit behind or ahead of
    # it when the spine curves (VALID avatars: 7 degrees), so they come second.
    top = next((P[b[x]] for x in ("head", "neck", "upperChest", "chest", "spine") if x in b), None)
    base = next((m for m in (mean("leftFoot", "rightFoot") if "head" in b else None,
                             P[b["hips"]] if "hips" in b else None,
                             mean("leftUpperLeg", "rightUpperLeg"), mean("leftFoot", "rightFoot"))
                 if m is not None), None)
    up = None if top is None or base is None else _unit(top - base)
    if up is None:
        raise MotionlapError("body frame: cannot tell up: the map needs the hips (or the legs) "
                             "and a head, neck or spine above them "
                             f"(found: {', '.join(sorted(b)) or 'nothing'})")

    def flat(v):
        return v - (v @ up) * up

    lefts = []
    for pair in (("leftUpperLeg", "rightUpperLeg"), ("leftUpperArm", "rightUpperArm")):
        if all(x in b for x in pair):
            lefts.append(_unit(flat(P[b[pair[0]]] - P[b[pair[1]]])))
    if not any(v is not None for v in lefts) and "leftShoulder" in b and "rightShoulder" in b:
        lefts.append(_unit(flat(P[b["leftShoulder"]] - P[b["rightShoulder"]])))
    lefts = [v for v in lefts if v is not None]
    left = _unit(np.sum(lefts, axis=0)) if lefts else None

    toes = [flat(P[b[s + "Toes"]] - P[b[s + "Foot"]]) for s in SIDES
            if s + "Toes" in b and s + "Foot" in b]
    toes_fwd = _unit(np.sum(toes, axis=0)) if toes else None

    if left is not None:
        forward = _unit(np.cross(left, up))
        if toes_fwd is not None and forward @ toes_fwd < -0.5:
            raise MotionlapError(
                "body frame: the toes point backwards for these left/right names (a mirrored "
                "rig, or left and right swapped): cannot tell which way the body faces")
    elif toes_fwd is not None:
        forward = toes_fwd
    else:
        raise MotionlapError("body frame: cannot tell left from right: the map has no left/right "
                             "pair of legs, arms or shoulders and no toes")
    left = np.cross(up, forward)
    return up, forward, left


def rest_pose_kind(positions, hmap: HumanoidMap, up) -> tuple[str, float]:
    """T-pose, A-pose or other, from the upper arms' angle below the horizontal.

    Parameters
    ----------
    positions : (J, 3) float
    hmap : HumanoidMap
    up : (3,) float
        The body's up (:func:`body_frame`).

    Returns
    -------
    kind : str
        ``"T"`` within :data:`T_POSE_MAX_DEGREES` of the horizontal, ``"A"``
        within :data:`A_POSE_DEGREES` below it, ``"other"`` otherwise.
    angle : float
        Degrees below the horizontal of the shoulder->elbow direction
        (upperArm -> lowerArm joints), averaged over the sides found;
        negative when the arms point up.

    Raises
    ------
    MotionlapError
        When the map has no upper and lower arm on either side.
    """
    P = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    u = _unit(np.asarray(up, dtype=np.float64).reshape(3))
    if u is None:
        raise MotionlapError("rest pose: the up vector is zero")
    angles = []
    for side in SIDES:
        a, e = hmap.bones.get(side + "UpperArm"), hmap.bones.get(side + "LowerArm")
        if a is None or e is None:
            continue
        v = _unit(P[e] - P[a])
        if v is not None:
            angles.append(float(np.degrees(np.arcsin(np.clip(-(v @ u), -1.0, 1.0)))))
    if not angles:
        raise MotionlapError("rest pose: the map has no upper and lower arm to measure")
    angle = float(np.mean(angles))
    if abs(angle) <= T_POSE_MAX_DEGREES:
        kind = "T"
    elif A_POSE_DEGREES[0] <= angle <= A_POSE_DEGREES[1]:
        kind = "A"
    else:
        kind = "other"
    return kind, angle
