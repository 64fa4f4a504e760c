"""A procedural walk on a CMU-like skeleton: the generator of ``data/walk.bvh``.

Not part of the library: ``scripts/make_walk.py`` runs it to make the bundled
clip, and the tests import it to make walks of any length.

:func:`cmu_like_skeleton` builds the 31-joint hierarchy of the CMU
"MotionBuilder-friendly" BVH conversion (same names, tree and channels as
``cmu_02_01_walk.bvh``, End Sites as ``<parent>_End`` joints) with offsets of
its own in CMU units (1 unit = 0.056444 m), Y up, facing +Z, left = +X.

:func:`procedural_walk` animates it, feet first. The pelvis moves forward
at the requested speed with sway, turn, list and tilt. Each foot rolls
heel - flat - ball on footprints one stride apart (gait events at fixed
fractions of the cycle, as in normal adult gait) and swings between them;
hips, knees and ankles come from two-bone inverse kinematics, so a stance
foot does not slide at all. The pelvis height is the smooth curve (a few
harmonics per cycle) that lets each stance knee bend at least as much as a
normal stance knee-flexion curve: the bob follows from the legs. The spine
turns against the pelvis and the arms swing against the legs.

:func:`motionlap.toolkit.metrics.foot_skate` measures how much feet slide near the floor, for this
clip
or any other.

Conventions are those of :mod:`motionlap.toolkit.rotations`: column vectors, intrinsic
Euler angles in degrees in channel order.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from motionlap.toolkit.rotations import axis_rotation, euler_to_matrix
from motionlap.toolkit.skeleton import JOINT_CHANNELS, ROOT_CHANNELS, Motion, Skeleton

CMU_UNIT_METRES = 0.056444
"""Length of one CMU unit in metres (1/0.45 inch)."""

DEFAULT_WALK_SPEED = 1.2 / CMU_UNIT_METRES
"""Default walking speed in CMU units per second (1.2 m/s, about 21.3 units/s)."""

DEFAULT_CYCLE_DURATION = 1.0
"""Seconds per gait cycle (two steps) at :data:`DEFAULT_WALK_SPEED`."""


# (name, parent, rest offset in CMU units) in BVH file order. End Sites are
# the joints named "<parent>_End". Legs hang straight down, arms are in a
# T-pose along +-X, the sole is 1.25 units below the ankle joint and the toe
# joints lie on it, so in the rest pose the toes touch a floor at
# y = -17.7 (the hips are 17.7 units = 1.0 m above it).
_LEFT_LEG = (
    ("LHipJoint", "Hips", (0.0, 0.0, 0.0)),
    ("LeftUpLeg", "LHipJoint", (1.65, -1.75, 0.55)),
    ("LeftLeg", "LeftUpLeg", (0.0, -7.45, 0.0)),
    ("LeftFoot", "LeftLeg", (0.0, -7.25, 0.0)),
    ("LeftToeBase", "LeftFoot", (0.0, -1.25, 2.45)),
    ("LeftToeBase_End", "LeftToeBase", (0.0, 0.0, 1.1)),
)
_SPINE_AND_HEAD = (
    ("LowerBack", "Hips", (0.0, 0.0, 0.0)),
    ("Spine", "LowerBack", (0.0, 2.1, -0.15)),
    ("Spine1", "Spine", (0.0, 2.1, -0.05)),
    ("Neck", "Spine1", (0.0, 0.0, 0.0)),
    ("Neck1", "Neck", (0.0, 1.6, 0.15)),
    ("Head", "Neck1", (0.0, 1.55, -0.1)),
    ("Head_End", "Head", (0.0, 1.65, -0.05)),
)
_LEFT_ARM = (
    ("LeftShoulder", "Spine1", (0.0, 0.0, 0.0)),
    ("LeftArm", "LeftShoulder", (3.45, 0.85, -0.25)),
    ("LeftForeArm", "LeftArm", (4.9, 0.0, 0.0)),
    ("LeftHand", "LeftForeArm", (3.4, 0.0, 0.0)),
    ("LeftFingerBase", "LeftHand", (0.0, 0.0, 0.0)),
    ("LeftHandIndex1", "LeftFingerBase", (0.7, 0.0, 0.0)),
    ("LeftHandIndex1_End", "LeftHandIndex1", (0.55, 0.0, 0.0)),
    ("LThumb", "LeftHand", (0.0, 0.0, 0.0)),
    ("LThumb_End", "LThumb", (0.55, 0.0, 0.55)),
)


def _mirrored(joints):
    """The right-side copy of left-side ``(name, parent, offset)`` rows."""
    def right(name: str) -> str:
        if name.startswith("Left"):
            return "Right" + name[4:]
        if name.startswith("L") and name[1:2].isupper():
            return "R" + name[1:]
        return name
    return tuple((right(n), right(p), (-o[0], o[1], o[2])) for n, p, o in joints)


_CMU_LIKE_JOINTS = (
    (("Hips", None, (0.0, 0.0, 0.0)),)
    + _LEFT_LEG + _mirrored(_LEFT_LEG) + _SPINE_AND_HEAD + _LEFT_ARM + _mirrored(_LEFT_ARM)
)


def cmu_like_skeleton() -> Skeleton:
    """The CMU MotionBuilder-friendly hierarchy with this project's own offsets.

    31 joints plus 7 End Sites (``<parent>_End``), named and ordered like
    ``cmu_02_01_walk.bvh`` as :func:`motionlap.toolkit.bvh.read_bvh` reads it. ``Hips``
    has the channels ``Xposition Yposition Zposition Zrotation Yrotation
    Xrotation``, every other joint ``Zrotation Yrotation Xrotation``. Offsets
    are in CMU units; the rest pose stands upright facing +Z (Y up, left
    = +X) with straight legs and arms out in a T-pose. Joints with a zero
    offset are the same as in CMU (``LHipJoint``, ``RHipJoint``,
    ``LowerBack``, ``Neck``, ``LeftShoulder``, ``RightShoulder``,
    ``LeftFingerBase``, ``RightFingerBase``, ``LThumb``, ``RThumb``).

    Returns
    -------
    Skeleton
        38 joints: ``offsets`` (38, 3) float, ``parents`` (38,) int,
        ``end_site`` (38,) bool.
    """
    names = [n for n, _, _ in _CMU_LIKE_JOINTS]
    index = {n: i for i, n in enumerate(names)}
    parents = np.array([-1 if p is None else index[p] for _, p, _ in _CMU_LIKE_JOINTS])
    offsets = np.array([o for _, _, o in _CMU_LIKE_JOINTS], dtype=np.float64)
    end_site = np.array([n.endswith("_End") for n in names])
    channels = [() if end else (ROOT_CHANNELS if p < 0 else JOINT_CHANNELS)
                for p, end in zip(parents, end_site)]
    return Skeleton(names, parents, offsets, channels, end_site)


# ---------------------------------------------------------------------------
# The gait cycle of one leg, as a fraction of the cycle (0 = its heel strike).
# The right leg runs half a cycle after the left one; the walk's phase is the
# left leg's.

FOOT_FLAT_PHASE = 0.10
"""End of the heel rocker: the sole is flat on the floor."""
MIDSTANCE_PHASE = 0.28
"""The hip joint passes over the ankle of the stance foot."""
HEEL_RISE_PHASE = 0.42
"""The heel leaves the floor; the foot rolls over the ball (toe base)."""
TOE_OFF_PHASE = 0.62
"""The toes leave the floor: swing until the next heel strike."""
HEEL_RISE_KNOTS = ((0.0, 0.0), (0.5, 0.2), (1.0, 1.0))
"""Heel rise: (fraction of heel rise to toe off, foot pitch / toe-off pitch)."""
HEEL_RISE_END_SLOPE = 1.5
SWING_FOOT_PITCH_KNOTS = ((0.0, 1.0), (0.08, 1.1), (0.21, 0.88), (0.34, 0.64), (0.47, 0.37),
                          (0.6, 0.03), (0.74, -0.85), (0.87, -1.1), (1.0, -1.0))
"""Swing: (fraction of the swing, foot pitch / toe-off pitch if > 0, else / heel-strike pitch)."""
SWING_PROGRESS_KNOTS = ((0.0, 0.0), (0.26, 0.30), (0.5, 0.61), (0.8, 0.92), (1.0, 1.0))
"""Swing: (fraction of the swing, fraction of the way from lift-off to landing)."""
SWING_PROGRESS_END_SLOPE = 0.1
SWING_RISE_KNOTS = ((0.0, 0.0), (0.25, 1.0), (0.55, 0.5), (0.8, 0.5), (1.0, 0.0))
"""Swing: (fraction of the swing, ankle height above the lift-off-to-landing line)."""
SWING_RISE_END_SLOPE = -2.5
SWING_LANDING_SPEED = 0.5
"""Forward speed of the foot at heel strike, as a fraction of the walking speed."""
TOE_BEND_LIMIT = 60.0
"""Largest toe dorsiflexion in degrees."""
STANCE_KNEE_KNOTS = ((0.0, 4.0), (0.15, 17.0), (0.42, 5.0), (0.62, 8.0), (1.0, 4.0))
"""Least knee flexion (degrees) over the stance, which sets the pelvis height."""
KNEE_FLEXION_LIMIT = 2.0
"""Least knee flexion of any leg, in degrees (targets further away fall short)."""
PELVIS_HEIGHT_HARMONICS = 6
"""Harmonics per gait cycle in the pelvis height curve."""

SOLE_BELOW_ANKLE = 1.25
"""Height of the ankle joint (``LeftFoot``) above the sole, in CMU units."""
HEEL_IN_FOOT_FRAME = np.array([0.0, -SOLE_BELOW_ANKLE, -0.85])
"""The back of the heel in the foot joint's frame: (3,) float, CMU units."""


@dataclass(frozen=True)
class WalkStyle:
    """How the walker moves, besides speed (angles in degrees, lengths in CMU units).

    Attributes
    ----------
    pelvis_sway : float
        Lateral shift of the pelvis towards the stance foot.
    pelvis_rotation : float
        Amplitude of the pelvis turning about the vertical (the swing-side hip
        goes forward).
    pelvis_list : float
        Amplitude of the pelvis dropping on the swing side.
    pelvis_tilt : float
        Amplitude of the forward/backward pelvis tilt (twice per cycle).
    foot_half_width : float
        Distance of each foot's track from the line of progression.
    toe_out : float
        Outward turn of each foot.
    heel_strike_pitch : float
        How far the toes point up at heel strike.
    toe_off_pitch : float
        How far the toes point down at toe off (the heel up).
    swing_lift : float
        Scale of the ankle's rise above the lift-off-to-landing line in the swing.
    stance_knee_scale : float
        Scale of the stance knee flexion curve :data:`STANCE_KNEE_KNOTS`
        (which sets the pelvis height).
    trunk_lean : float
        Forward lean of the spine.
    thorax_counter_rotation : float
        Thorax rotation against the pelvis, as a fraction of the pelvis rotation.
    arm_swing : float
        Amplitude of the shoulder flexion/extension.
    arm_swing_centre : float
        Mean shoulder flexion.
    arm_lowering : float
        How far the arms come down from the T-pose.
    elbow_flexion : float
        Mean elbow flexion.
    elbow_swing : float
        Amplitude of the elbow flexion (most flexed with the arm forward).
    phase_offset : float
        Gait phase of the first frame (0 = left heel strike).
    """

    pelvis_sway: float = 0.6
    pelvis_rotation: float = 4.0
    pelvis_list: float = 4.0
    pelvis_tilt: float = 1.0
    foot_half_width: float = 0.9
    toe_out: float = 6.0
    heel_strike_pitch: float = 20.0
    toe_off_pitch: float = 50.0
    swing_lift: float = 1.0
    stance_knee_scale: float = 1.0
    trunk_lean: float = 3.0
    thorax_counter_rotation: float = 0.7
    arm_swing: float = 15.0
    arm_swing_centre: float = 0.0
    arm_lowering: float = 88.0
    elbow_flexion: float = 22.0
    elbow_swing: float = 8.0
    phase_offset: float = 0.0


def _random_style(style: WalkStyle, rng: np.random.Generator) -> WalkStyle:
    """``style`` with its parameters varied a little (another walker)."""
    def scaled(x: float, spread: float) -> float:
        return float(x * rng.uniform(1.0 - spread, 1.0 + spread))
    return replace(
        style,
        pelvis_sway=scaled(style.pelvis_sway, 0.25),
        pelvis_rotation=scaled(style.pelvis_rotation, 0.25),
        pelvis_list=scaled(style.pelvis_list, 0.25),
        pelvis_tilt=scaled(style.pelvis_tilt, 0.3),
        foot_half_width=scaled(style.foot_half_width, 0.25),
        toe_out=float(style.toe_out + rng.uniform(-3.0, 3.0)),
        heel_strike_pitch=scaled(style.heel_strike_pitch, 0.15),
        toe_off_pitch=scaled(style.toe_off_pitch, 0.15),
        swing_lift=scaled(style.swing_lift, 0.3),
        stance_knee_scale=scaled(style.stance_knee_scale, 0.15),
        trunk_lean=float(style.trunk_lean + rng.uniform(-2.0, 2.0)),
        thorax_counter_rotation=scaled(style.thorax_counter_rotation, 0.25),
        arm_swing=scaled(style.arm_swing, 0.25),
        arm_swing_centre=float(style.arm_swing_centre + rng.uniform(-4.0, 4.0)),
        arm_lowering=float(style.arm_lowering + rng.uniform(-4.0, 3.0)),
        elbow_flexion=scaled(style.elbow_flexion, 0.3),
        elbow_swing=scaled(style.elbow_swing, 0.3),
        phase_offset=float(rng.uniform(0.0, 1.0)),
    )


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """``3x^2 - 2x^3`` on ``x`` clipped to [0, 1] (zero slope at both ends)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _hermite_curve(x: np.ndarray, knots, start_slope: float, end_slope: float) -> np.ndarray:
    """C1 cubic through ``knots`` (Catmull-Rom tangents inside, given ones at the ends).

    Parameters
    ----------
    x : (...,) float
        Clipped to the knots' range.
    knots : sequence of (x, value) pairs, x increasing
    start_slope, end_slope : float

    Returns
    -------
    values : (...,) float
    """
    kx = np.array([k[0] for k in knots], dtype=np.float64)
    ky = np.array([k[1] for k in knots], dtype=np.float64)
    slope = np.empty_like(ky)
    slope[0], slope[-1] = start_slope, end_slope
    slope[1:-1] = (ky[2:] - ky[:-2]) / (kx[2:] - kx[:-2])
    x = np.clip(np.asarray(x, dtype=np.float64), kx[0], kx[-1])
    i = np.clip(np.searchsorted(kx, x, side="right") - 1, 0, len(kx) - 2)
    h = kx[i + 1] - kx[i]
    s = (x - kx[i]) / h
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * ky[i] + (s3 - 2 * s2 + s) * h * slope[i]
            + (-2 * s3 + 3 * s2) * ky[i + 1] + (s3 - s2) * h * slope[i + 1])


def _zyx(z: np.ndarray, y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Rotation matrices (F, 3, 3) from ZYX channel angles, each (F,) degrees."""
    return euler_to_matrix(np.stack(np.broadcast_arrays(z, y, x), axis=-1), "ZYX")


def _unit(v: np.ndarray) -> np.ndarray:
    """``v`` (..., 3) divided by its length."""
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _swing_pitch_start_slope() -> float:
    """Foot pitch rate at toe off, in toe-off pitches per unit of swing."""
    return HEEL_RISE_END_SLOPE * (1.0 - TOE_OFF_PHASE) / (TOE_OFF_PHASE - HEEL_RISE_PHASE)


def _foot_pitch(cycle: np.ndarray, style: WalkStyle) -> tuple[np.ndarray, np.ndarray]:
    """Foot pitch against the floor and toe bend over one leg's gait cycle.

    Parameters
    ----------
    cycle : (F,) float in [0, 1)
        The leg's gait phase (0 = its heel strike).
    style : WalkStyle

    Returns
    -------
    pitch : (F,) float
        Degrees, toes down > 0: toes up at heel strike, flat, heel rising to
        toe off, back through flat in the swing.
    toe_bend : (F,) float
        Toe dorsiflexion in degrees (keeps the toes flat while the heel rises).
    """
    hs, to = style.heel_strike_pitch, style.toe_off_pitch
    rocker = -hs * (1.0 - np.clip(cycle / FOOT_FLAT_PHASE, 0.0, 1.0)) ** 2
    rise = to * _hermite_curve((cycle - HEEL_RISE_PHASE) / (TOE_OFF_PHASE - HEEL_RISE_PHASE),
                               HEEL_RISE_KNOTS, 0.0, HEEL_RISE_END_SLOPE)
    swing_part = (cycle - TOE_OFF_PHASE) / (1.0 - TOE_OFF_PHASE)
    swing = _hermite_curve(swing_part, SWING_FOOT_PITCH_KNOTS, _swing_pitch_start_slope(), 0.0)
    swing = np.where(swing > 0, swing * to, swing * hs)
    in_swing = cycle >= TOE_OFF_PHASE
    pitch = np.where(cycle < FOOT_FLAT_PHASE, rocker, np.where(in_swing, swing, rise))
    # The toes stay flat on the floor through the heel rise, and level for a
    # moment after toe off, then straighten.
    toe_bend = np.clip(pitch, 0.0, TOE_BEND_LIMIT) * np.where(
        in_swing, 1.0 - _smoothstep(swing_part / 0.45), cycle >= HEEL_RISE_PHASE)
    return pitch, toe_bend


def _ankle_on_footprint(flat_ankle: np.ndarray, heading: np.ndarray, pitch: np.ndarray,
                        ball: np.ndarray) -> np.ndarray:
    """Ankle position of a foot rolling on its footprint.

    Parameters
    ----------
    flat_ankle : (F, 3) float
        Where the ankle is when the foot is flat on this footprint.
    heading : (F, 3, 3) float
        The foot's turn about the vertical.
    pitch : (F,) float
        Degrees, toes down > 0: < 0 rolls on the heel, > 0 on the ball.
    ball : (3,) float
        The toe base in the foot's frame.

    Returns
    -------
    ankle : (F, 3) float
    """
    pivot = np.where((pitch < 0)[:, None], HEEL_IN_FOOT_FRAME, ball)  # (F, 3)
    foot = heading @ axis_rotation("X", pitch)
    return (flat_ankle + np.einsum("fab,fb->fa", heading, pivot)
            - np.einsum("fab,fb->fa", foot, pivot))


def _foot_targets(phase: np.ndarray, leg_lag: float, side_sign: float, stride: float,
                  style: WalkStyle, ball: np.ndarray, hip_forward: float):
    """Where one foot is: planted on footprints in stance, swinging between them.

    Parameters
    ----------
    phase : (F,) float
        The walk's (left leg's) gait phase, unwrapped; the pelvis is at
        ``z = stride * phase``.
    leg_lag : float
        This leg's phase lag (0 left, 0.5 right).
    side_sign : float
        +1 for the left foot (+X), -1 for the right.
    stride : float
        Distance covered per gait cycle.
    style : WalkStyle
    ball : (3,) float
        The toe base in the foot's frame.
    hip_forward : float
        How far the hip joint is ahead of the root.

    Returns
    -------
    ankle : (F, 3) float
        Target ankle (``<side>Foot``) positions.
    foot : (F, 3, 3) float
        Global foot rotations.
    toe_bend : (F,) float
        Toe dorsiflexion in degrees.
    """
    F = len(phase)
    leg_phase = phase + leg_lag
    step = np.floor(leg_phase)
    cycle = leg_phase - step
    heading = axis_rotation("Y", np.full(F, side_sign * style.toe_out))
    pitch, toe_bend = _foot_pitch(cycle, style)

    def flat_ankle(cycle_index: np.ndarray) -> np.ndarray:
        z = stride * (cycle_index + MIDSTANCE_PHASE - leg_lag) + hip_forward
        return np.stack([np.full(F, side_sign * style.foot_half_width),
                         np.full(F, SOLE_BELOW_ANKLE), z], axis=-1)

    ankle = _ankle_on_footprint(flat_ankle(step), heading, pitch, ball)
    lift_off = _ankle_on_footprint(flat_ankle(step), heading, np.full(F, style.toe_off_pitch), ball)
    landing = _ankle_on_footprint(flat_ankle(step + 1), heading,
                                  np.full(F, -style.heel_strike_pitch), ball)
    swing_part = np.clip((cycle - TOE_OFF_PHASE) / (1.0 - TOE_OFF_PHASE), 0.0, 1.0)
    # The swing starts with the ankle velocity of the roll over the ball at
    # toe off (per unit of swing), so the toes leave the floor smoothly.
    roll_rate = np.radians(style.toe_off_pitch * _swing_pitch_start_slope())
    roll = np.radians(style.toe_off_pitch)
    rise_rate = (ball[1] * np.sin(roll) + ball[2] * np.cos(roll)) * roll_rate
    forward_rate = (ball[2] * np.sin(roll) - ball[1] * np.cos(roll)) * roll_rate
    distance = float(landing[0, 2] - lift_off[0, 2])
    progress = _hermite_curve(swing_part, SWING_PROGRESS_KNOTS, forward_rate / distance,
                              SWING_PROGRESS_END_SLOPE)
    swing_ankle = lift_off + progress[:, None] * (landing - lift_off)
    # Late in the swing the foot follows the hip towards its landing spot,
    # arriving with SWING_LANDING_SPEED of the walking speed.
    follow_hip = _smoothstep((swing_part - 0.45) / 0.55)
    behind_landing = stride * (1.0 - cycle) * (1.0 - SWING_LANDING_SPEED)
    swing_ankle[:, 2] -= follow_hip * (swing_ankle[:, 2] - landing[:, 2] + behind_landing)
    lowering = _smoothstep(swing_part)
    swing_ankle[:, 1] = ((1.0 - lowering) * lift_off[:, 1] + lowering * landing[:, 1]
                         + rise_rate * swing_part * (1.0 - swing_part) ** 2
                         + style.swing_lift * _hermite_curve(swing_part, SWING_RISE_KNOTS, 0.0,
                                                             SWING_RISE_END_SLOPE))
    ankle = np.where((cycle >= TOE_OFF_PHASE)[:, None], swing_ankle, ankle)
    return ankle, heading @ axis_rotation("X", pitch), toe_bend


def _two_bone_ik(hip: np.ndarray, ankle: np.ndarray, knee_forward: np.ndarray,
                 thigh_length: float, shank_length: float, max_reach: float):
    """Thigh and shank rotations that put the ankle on target.

    The rest leg hangs along -Y and its knee bends about +X; the knee points
    towards ``knee_forward``. Targets beyond ``max_reach`` are fallen short of.

    Parameters
    ----------
    hip, ankle : (F, 3) float
        Hip joint position, target ankle position.
    knee_forward : (F, 3) float
        Direction the knee points to.
    thigh_length, shank_length, max_reach : float

    Returns
    -------
    thigh, shank : (F, 3, 3) float
        Global rotations of the thigh (``<side>UpLeg``) and shank (``<side>Leg``).
    """
    to_ankle = ankle - hip
    reach = np.linalg.norm(to_ankle, axis=-1)
    along = to_ankle / reach[:, None]
    reach = np.clip(reach, abs(thigh_length - shank_length) + 1e-6, max_reach)
    knee_along = (thigh_length ** 2 - shank_length ** 2 + reach ** 2) / (2.0 * reach)
    knee_out = np.sqrt(np.maximum(thigh_length ** 2 - knee_along ** 2, 0.0))
    forward = _unit(knee_forward - np.sum(knee_forward * along, axis=-1, keepdims=True) * along)
    knee = hip + knee_along[:, None] * along + knee_out[:, None] * forward
    thigh_dir = (knee - hip) / thigh_length
    shank_dir = (hip + reach[:, None] * along - knee) / shank_length
    hinge = _unit(np.cross(forward, along))

    def frame(bone_dir: np.ndarray) -> np.ndarray:
        up = -bone_dir
        return np.stack([hinge, up, np.cross(hinge, up)], axis=-1)

    return frame(thigh_dir), frame(shank_dir)


def _pelvis(phase: np.ndarray, stride: float, style: WalkStyle):
    """Pelvis motion over the walk's phase, but for its height.

    Parameters
    ----------
    phase : (F,) float
        The walk's gait phase, unwrapped (0 = left heel strike).
    stride : float
        Distance covered per gait cycle.
    style : WalkStyle

    Returns
    -------
    position : (F, 3) float
        Root position: sway in x, 0 in y (the legs set the height),
        ``stride * phase`` in z.
    rotation : (F, 3, 3) float
        Root rotation (list, rotation, tilt).
    yaw, roll, pitch : (F,) float
        The pelvis turn, list and tilt in degrees (ZYX channel values).
    """
    two_pi = 2.0 * np.pi
    yaw = -style.pelvis_rotation * np.cos(two_pi * phase)
    roll = style.pelvis_list * np.sin(two_pi * (phase + 0.03))
    pitch = style.pelvis_tilt * np.cos(2.0 * two_pi * (phase - 0.1))
    position = np.stack([style.pelvis_sway * np.sin(two_pi * (phase - 0.05)),
                         np.zeros_like(phase),
                         stride * phase], axis=-1)
    return position, _zyx(roll, yaw, pitch), yaw, roll, pitch


def _knee_reach(thigh_length: float, shank_length: float, knee_flexion: np.ndarray) -> np.ndarray:
    """Hip-to-ankle distance of a leg with the knee bent ``knee_flexion`` degrees."""
    bend = np.radians(knee_flexion)
    return np.sqrt(thigh_length ** 2 + shank_length ** 2
                   + 2.0 * thigh_length * shank_length * np.cos(bend))


class _Legs:
    """Leg geometry of a skeleton from :func:`cmu_like_skeleton`."""

    def __init__(self, skeleton: Skeleton):
        at = skeleton.index
        # LHipJoint / RHipJoint do not rotate: the hip joint hangs off the root.
        self.hip_offset = {side: skeleton.offsets[at(f"{side[0]}HipJoint")]
                           + skeleton.offsets[at(f"{side}UpLeg")] for side in ("Left", "Right")}
        self.thigh = float(np.linalg.norm(skeleton.offsets[at("LeftLeg")]))
        self.shank = float(np.linalg.norm(skeleton.offsets[at("LeftFoot")]))
        self.ball = {side: skeleton.offsets[at(f"{side}ToeBase")] for side in ("Left", "Right")}
        self.max_reach = float(_knee_reach(self.thigh, self.shank, KNEE_FLEXION_LIMIT))

    def targets(self, phase: np.ndarray, stride: float, style: WalkStyle):
        """Per side: (ankle (F, 3), foot rotation (F, 3, 3), toe bend (F,))."""
        return {side: _foot_targets(phase, lag, sign, stride, style, self.ball[side],
                                    float(self.hip_offset[side][2]))
                for side, sign, lag in (("Left", 1.0, 0.0), ("Right", -1.0, 0.5))}

    def stance_pelvis_height(self, phase: np.ndarray, position: np.ndarray,
                             rotation: np.ndarray, targets, style: WalkStyle) -> np.ndarray:
        """Highest root height keeping every stance knee bent as its curve says.

        Per stance leg, the root height at which it reaches its ankle target
        with the knee bent as :data:`STANCE_KNEE_KNOTS` says; the lowest of
        them (swing legs do not count).

        Parameters
        ----------
        phase : (F,) float
        position : (F, 3) float
            Root positions (x and z used).
        rotation : (F, 3, 3) float
            Root rotations.
        targets : dict
            From :meth:`targets`.
        style : WalkStyle

        Returns
        -------
        height : (F,) float
        """
        height = np.full(len(phase), np.inf)
        for (side, (ankle, _, _)), lag in zip(targets.items(), (0.0, 0.5)):
            cycle = np.mod(phase + lag, 1.0)
            knee = np.maximum(style.stance_knee_scale * _hermite_curve(
                cycle, STANCE_KNEE_KNOTS, 0.0, 0.0), KNEE_FLEXION_LIMIT)
            reach = _knee_reach(self.thigh, self.shank, knee)
            hip_offset = rotation @ self.hip_offset[side]
            horizontal = np.hypot(*(ankle - position - hip_offset)[:, [0, 2]].T)
            if np.any(horizontal[cycle <= TOE_OFF_PHASE] >= reach[cycle <= TOE_OFF_PHASE]):
                raise ValueError("the stride is too long for the legs: walk slower")
            need = ankle[:, 1] - hip_offset[:, 1] + np.sqrt(np.maximum(reach ** 2 - horizontal ** 2,
                                                                       0.0))
            height = np.where(cycle <= TOE_OFF_PHASE, np.minimum(height, need), height)
        return height

    def pelvis_height_series(self, stride: float, style: WalkStyle, samples: int = 240,
                             harmonics: int = PELVIS_HEIGHT_HARMONICS) -> np.ndarray:
        """Smooth periodic root height under :meth:`stance_pelvis_height`.

        A lower envelope of the stance limit over one gait cycle with no
        more than ``harmonics`` harmonics, as Fourier coefficients for
        :func:`_fourier_series`.

        Returns
        -------
        coefficients : (harmonics + 1,) complex
        """
        phase = np.arange(samples) / samples
        position, rotation = _pelvis(phase, stride, style)[:2]
        limit = self.stance_pelvis_height(phase, position, rotation,
                                          self.targets(phase, stride, style), style)
        height = limit.copy()
        for _ in range(30):
            spectrum = np.fft.rfft(np.minimum(height, limit))
            spectrum[harmonics + 1:] = 0.0
            height = np.fft.irfft(spectrum, samples)
        spectrum = np.fft.rfft(height)[:harmonics + 1] / samples
        spectrum[0] -= max(0.0, float(np.max(height - limit)))
        return spectrum


def _fourier_series(coefficients: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Periodic function (period 1) from ``rfft / n`` coefficients (K,), at phases (F,)."""
    k = np.arange(1, len(coefficients))
    waves = np.exp(2j * np.pi * np.outer(phase, k))
    return coefficients[0].real + 2.0 * (waves @ coefficients[1:]).real


def _walk_rotations(skeleton: Skeleton, phase: np.ndarray, stride: float,
                    style: WalkStyle) -> tuple[np.ndarray, np.ndarray]:
    """Local joint rotations and root positions of the walk.

    Parameters
    ----------
    skeleton : Skeleton
        From :func:`cmu_like_skeleton` (joints are found by name).
    phase : (F,) float
        The walk's gait phase per frame, unwrapped (0 = left heel strike).
    stride : float
        Distance covered per gait cycle.
    style : WalkStyle

    Returns
    -------
    rotations : (F, J, 3, 3) float
        Identity for joints the walk does not move.
    root : (F, 3) float
        Root positions (``z = stride * phase``).
    """
    F, J = len(phase), skeleton.num_joints
    rotations = np.zeros((F, J, 3, 3))
    rotations[:, :, [0, 1, 2], [0, 1, 2]] = 1.0
    at = skeleton.index
    two_pi = 2.0 * np.pi

    legs = _Legs(skeleton)
    root, pelvis, pelvis_yaw, pelvis_roll, pelvis_pitch = _pelvis(phase, stride, style)
    targets = legs.targets(phase, stride, style)
    root[:, 1] = _fourier_series(legs.pelvis_height_series(stride, style), phase)
    rotations[:, 0] = pelvis
    for side, (ankle, foot, toe_bend) in targets.items():
        hip = root + pelvis @ legs.hip_offset[side]
        knee_forward = foot[:, :, 2] * np.array([1.0, 0.0, 1.0])  # where the foot heads
        thigh, shank = _two_bone_ik(hip, ankle, knee_forward, legs.thigh, legs.shank,
                                    legs.max_reach)
        rotations[:, at(f"{side}UpLeg")] = np.swapaxes(pelvis, -1, -2) @ thigh
        rotations[:, at(f"{side}Leg")] = np.swapaxes(thigh, -1, -2) @ shank
        rotations[:, at(f"{side}Foot")] = np.swapaxes(shank, -1, -2) @ foot
        rotations[:, at(f"{side}ToeBase")] = axis_rotation("X", -toe_bend)

    # Spine: lean forward, keep the thorax upright against the pelvis list and
    # tilt, and turn it against the pelvis; the head looks straight ahead.
    thorax_yaw = -style.thorax_counter_rotation * pelvis_yaw
    spine_yaw = thorax_yaw - pelvis_yaw
    spine_roll = -0.8 * pelvis_roll
    spine_pitch = style.trunk_lean - pelvis_pitch
    for name, share in (("LowerBack", 0.4), ("Spine", 0.3), ("Spine1", 0.3)):
        rotations[:, at(name)] = _zyx(share * spine_roll, share * spine_yaw, share * spine_pitch)
    head_roll = -0.2 * pelvis_roll
    rotations[:, at("Neck1")] = _zyx(0.5 * head_roll, -0.6 * thorax_yaw,
                                     np.full(F, -0.5 * style.trunk_lean))
    rotations[:, at("Head")] = _zyx(0.5 * head_roll, -0.4 * thorax_yaw,
                                    -0.5 * style.trunk_lean + 0.5 * pelvis_pitch)

    # Arms: down from the T-pose, swinging against the leg of the same side
    # (the left arm is furthest back at left heel strike), elbows bending
    # forward more as the arm swings forward.
    for side, sign, arm_phase in (("Left", 1.0, phase), ("Right", -1.0, phase + 0.5)):
        swing = style.arm_swing_centre - style.arm_swing * np.cos(two_pi * (arm_phase - 0.04))
        elbow = style.elbow_flexion - style.elbow_swing * np.cos(two_pi * (arm_phase - 0.08))
        lowered = axis_rotation("Z", np.full(F, -sign * style.arm_lowering))
        rotations[:, at(f"{side}Arm")] = axis_rotation("X", -swing) @ lowered
        rotations[:, at(f"{side}ForeArm")] = axis_rotation("Y", -sign * elbow)
        rotations[:, at(f"{side}Hand")] = axis_rotation("Z", np.full(F, -sign * 8.0))
    return rotations, root


def procedural_walk(num_frames: int = 360, frame_time: float = 1.0 / 120.0,
                    speed: float = DEFAULT_WALK_SPEED, seed: int | None = None, *,
                    cycle_duration: float | None = None,
                    style: WalkStyle | None = None) -> Motion:
    """A straight walk along +Z on :func:`cmu_like_skeleton`, feet planted.

    The pelvis moves forward at ``speed`` with sway, turn, list and tilt;
    each foot rolls heel-flat-ball on footprints one stride apart and swings
    between them; hips, knees and ankles come from two-bone inverse
    kinematics, so stance feet do not slide. The pelvis height is a smooth
    periodic curve under the height at which each stance knee bends as
    :data:`STANCE_KNEE_KNOTS` says, so the bob follows from the legs; the
    toe joints of a flat foot are on the floor ``y = 0``. The
    spine turns against the pelvis, the arms swing against the legs. Frame 0
    is a left heel strike (unless ``seed`` picks another phase); with the
    defaults the clip is exactly three gait cycles (six steps) and loops.

    Parameters
    ----------
    num_frames : int
        Number of frames F (at least 1).
    frame_time : float
        Seconds per frame.
    speed : float
        Walking speed in CMU units per second (default 1.2 m/s, about
        21.3 units/s; believable from about 0.6 to 1.8 m/s).
    seed : int, optional
        Without it the walk is always the same. With it, the walker's style
        (arm swing, pelvis motion, step width, toe out, lean...) and the
        starting phase vary a little, reproducibly.
    cycle_duration : float, optional
        Seconds per gait cycle (two steps). Default: 1 s at 1.2 m/s, shorter
        for faster walks (``1 s * sqrt(1.2 m/s / speed)``).
    style : WalkStyle, optional
        Style parameters (defaults: :class:`WalkStyle`).

    Returns
    -------
    Motion
        ``rotations`` (F, 38, 3, 3) local per joint, ``translations``
        (F, 38, 3) the skeleton offsets except row 0 (the root position:
        ``z`` starts at 0, ``x`` sways about 0), ``source_channels`` None. Y up,
        CMU units.

    Raises
    ------
    ValueError
        For a non-positive frame count, frame time, speed or cycle duration,
        or a stride the legs cannot reach.
    """
    if int(num_frames) != num_frames or num_frames < 1:
        raise ValueError(f"num_frames must be a positive whole number, got {num_frames!r}")
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise ValueError(f"frame_time must be positive, got {frame_time!r}")
    if not (np.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be positive (CMU units per second), got {speed!r}")
    if cycle_duration is None:
        cycle_duration = DEFAULT_CYCLE_DURATION * np.sqrt(DEFAULT_WALK_SPEED / speed)
    if not (np.isfinite(cycle_duration) and cycle_duration > 0):
        raise ValueError(f"cycle_duration must be positive, got {cycle_duration!r}")
    num_frames = int(num_frames)
    skeleton = cmu_like_skeleton()
    style = WalkStyle() if style is None else style
    # Faster walks swing the arms and turn the pelvis more.
    vigour = float(np.clip(speed / DEFAULT_WALK_SPEED, 0.5, 1.6))
    style = replace(style, arm_swing=style.arm_swing * vigour,
                    pelvis_rotation=style.pelvis_rotation * vigour)
    if seed is not None:
        style = _random_style(style, np.random.default_rng(seed))

    phase = style.phase_offset + np.arange(num_frames) * frame_time / cycle_duration
    rotations, root = _walk_rotations(skeleton, phase, speed * cycle_duration, style)
    root[:, 2] -= root[0, 2]
    translations = np.broadcast_to(skeleton.offsets, (num_frames,) + skeleton.offsets.shape).copy()
    translations[:, 0] = root
    return Motion(skeleton, rotations, translations, float(frame_time), None)
