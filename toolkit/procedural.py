"""A procedural walk on a CMU-like skeleton: the project's own default clip.

:func:`cmu_like_skeleton` builds the 31-joint hierarchy of the CMU
"MotionBuilder-friendly" BVH conversion (same names, tree and channels as
``cmu_02_01_walk.bvh``, End Sites as ``<parent>_End`` joints) with offsets of
its own in CMU units (1 unit = 0.056444 m), Y up, facing +Z, left = +X.

:func:`procedural_walk` animates it: joint angles follow gait-cycle curves
shaped like normal human gait (hip, knee, ankle and toe flexion, hip
ab/adduction and rotation, pelvis list, rotation and tilt, counter-swinging
arms, spine twist), and the root is then placed by ground contact, not by
decree: at every frame the root height puts the lowest point of either foot
on the floor (``y = 0``), and the root's horizontal motion is integrated so
that the foot points touching the floor do not slide. Walking speed, pelvis
sway and bob are therefore consequences of the leg motion; the hip flexion
range is calibrated so that the walk reaches the requested speed.

:func:`foot_skate` measures how much feet slide near the floor, for this clip
or any other.

Conventions are those of :mod:`toolkit.rotations`: column vectors, intrinsic
Euler angles in degrees in channel order.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .rotations import axis_rotation, euler_to_matrix
from .skeleton import Motion, Skeleton, up_vector

CMU_UNIT_METRES = 0.056444
"""Length of one CMU unit in metres (1/0.45 inch)."""

DEFAULT_WALK_SPEED = 1.2 / CMU_UNIT_METRES
"""Default walking speed in CMU units per second (1.2 m/s, about 21.3 units/s)."""

DEFAULT_CYCLE_DURATION = 1.0
"""Seconds per gait cycle (two steps) at :data:`DEFAULT_WALK_SPEED`."""

ROOT_CHANNELS = ("Xposition", "Yposition", "Zposition", "Zrotation", "Yrotation", "Xrotation")
JOINT_CHANNELS = ("Zrotation", "Yrotation", "Xrotation")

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

SOLE_BELOW_ANKLE = 1.25
"""Height of the ankle joint (``LeftFoot``) above the sole, in CMU units."""

HEEL_IN_FOOT_FRAME = np.array([0.0, -SOLE_BELOW_ANKLE, -0.85])
"""The back of the heel in the foot joint's frame: (3,) float, CMU units."""


def cmu_like_skeleton() -> Skeleton:
    """The CMU MotionBuilder-friendly hierarchy with this project's own offsets.

    31 joints plus 7 End Sites (``<parent>_End``), named and ordered like
    ``cmu_02_01_walk.bvh`` as :func:`toolkit.bvh.read_bvh` reads it. ``Hips``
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
# Gait curves: (phase, degrees) knots over one cycle of the LEFT leg, phase 0
# = left heel strike, about 0.6 = left toe off. The right leg runs half a
# cycle later. Shapes follow normal adult gait (thigh angle against the
# vertical, knee flexion, ankle dorsiflexion).

HIP_FLEXION_KNOTS = ((0.00, 21.0), (0.10, 19.0), (0.30, 3.0), (0.50, -12.0), (0.58, -9.0),
                     (0.68, 4.0), (0.80, 20.0), (0.88, 23.5), (0.95, 22.0))
"""Thigh flexion (forward) relative to the pelvis over the left gait cycle."""
HIP_FLEXION_CENTRE = 5.0
"""The hip flexion angle the range is scaled about when calibrating speed."""

KNEE_FLEXION_KNOTS = ((0.00, 3.0), (0.13, 16.0), (0.25, 12.0), (0.42, 5.0), (0.50, 9.0),
                      (0.60, 36.0), (0.72, 62.0), (0.82, 44.0), (0.92, 12.0), (0.97, 3.5))
"""Knee flexion over the left gait cycle."""

ANKLE_DORSIFLEXION_KNOTS = ((0.00, 0.0), (0.07, -5.0), (0.20, 3.0), (0.45, 10.0), (0.54, 3.0),
                            (0.62, -15.0), (0.72, -7.0), (0.82, 1.0), (0.92, 1.5))
"""Ankle dorsiflexion (toes up) over the left gait cycle."""

TOE_BEND_WINDOW_KNOTS = ((0.00, 0.0), (0.25, 0.0), (0.35, 1.0), (0.64, 1.0), (0.74, 0.0))
"""Where the toes stay flat on the floor while the heel rises (0..1 weight)."""
TOE_BEND_LIMIT = 40.0
"""Largest toe dorsiflexion in degrees."""


def _periodic_curve(phase: np.ndarray, knots) -> np.ndarray:
    """Periodic C1 cubic (Hermite, Catmull-Rom tangents) through ``knots``.

    Parameters
    ----------
    phase : (...,) float
        Gait phase, any real number (period 1).
    knots : sequence of (phase, value) pairs
        Phases increasing within ``[0, 1)``.

    Returns
    -------
    values : (...,) float
    """
    t = np.array([k[0] for k in knots], dtype=np.float64)
    v = np.array([k[1] for k in knots], dtype=np.float64)
    n = len(t)
    t_ext = np.concatenate([t[-2:] - 1.0, t, t[:2] + 1.0])
    v_ext = np.concatenate([v[-2:], v, v[:2]])
    tangent = (v_ext[2:] - v_ext[:-2]) / (t_ext[2:] - t_ext[:-2])  # at t_ext[1:-1]
    t_mid, v_mid = t_ext[1:-1], v_ext[1:-1]  # knots from t[-1]-1 to t[0]+1
    p = np.mod(np.asarray(phase, dtype=np.float64), 1.0)
    seg = np.clip(np.searchsorted(t_mid, p, side="right") - 1, 0, n)
    t0, t1 = t_mid[seg], t_mid[seg + 1]
    h = t1 - t0
    s = (p - t0) / h
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * v_mid[seg] + (s3 - 2 * s2 + s) * h * tangent[seg]
            + (-2 * s3 + 3 * s2) * v_mid[seg + 1] + (s3 - s2) * h * tangent[seg + 1])


@dataclass(frozen=True)
class WalkStyle:
    """Parameters of the walk besides speed (angles in degrees, lengths in CMU units).

    Attributes
    ----------
    hip_flexion_scale : float
        Range of the hip flexion curve about :data:`HIP_FLEXION_CENTRE`
        (set by the speed calibration).
    knee_flexion_scale : float
        Scale of the knee flexion curve.
    pelvis_rotation : float
        Amplitude of the pelvis turning about the vertical (the swing-side hip
        goes forward).
    pelvis_list : float
        Amplitude of the pelvis dropping on the swing side.
    pelvis_tilt : float
        Amplitude of the forward/backward pelvis tilt (twice per cycle).
    pelvis_sway : float
        Intended lateral shift of the pelvis over the stance foot; the leg
        ab/adduction angles are set from it.
    foot_half_width : float
        Distance of each foot's track from the line of progression.
    toe_out : float
        Outward turn of each foot.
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

    hip_flexion_scale: float = 1.0
    knee_flexion_scale: float = 1.0
    pelvis_rotation: float = 4.0
    pelvis_list: float = 4.0
    pelvis_tilt: float = 1.0
    pelvis_sway: float = 0.6
    foot_half_width: float = 0.9
    toe_out: float = 6.0
    trunk_lean: float = 3.0
    thorax_counter_rotation: float = 0.7
    arm_swing: float = 15.0
    arm_swing_centre: float = 0.0
    arm_lowering: float = 80.0
    elbow_flexion: float = 22.0
    elbow_swing: float = 8.0
    phase_offset: float = 0.0


def _random_style(style: WalkStyle, rng: np.random.Generator) -> WalkStyle:
    """``style`` with every parameter varied a little (an individual walker)."""
    def scaled(x: float, spread: float) -> float:
        return float(x * rng.uniform(1.0 - spread, 1.0 + spread))
    return replace(
        style,
        knee_flexion_scale=scaled(style.knee_flexion_scale, 0.08),
        pelvis_rotation=scaled(style.pelvis_rotation, 0.25),
        pelvis_list=scaled(style.pelvis_list, 0.25),
        pelvis_tilt=scaled(style.pelvis_tilt, 0.3),
        pelvis_sway=scaled(style.pelvis_sway, 0.25),
        foot_half_width=scaled(style.foot_half_width, 0.25),
        toe_out=float(style.toe_out + rng.uniform(-3.0, 3.0)),
        trunk_lean=float(style.trunk_lean + rng.uniform(-2.0, 2.0)),
        thorax_counter_rotation=scaled(style.thorax_counter_rotation, 0.25),
        arm_swing=scaled(style.arm_swing, 0.25),
        arm_swing_centre=float(style.arm_swing_centre + rng.uniform(-4.0, 4.0)),
        arm_lowering=float(style.arm_lowering + rng.uniform(-4.0, 3.0)),
        elbow_flexion=scaled(style.elbow_flexion, 0.3),
        elbow_swing=scaled(style.elbow_swing, 0.3),
        phase_offset=float(rng.uniform(0.0, 1.0)),
    )


def _zyx(z: np.ndarray, y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Rotation matrices (F, 3, 3) from ZYX channel angles, each (F,) degrees."""
    return euler_to_matrix(np.stack(np.broadcast_arrays(z, y, x), axis=-1), "ZYX")


def _local_rotations(skeleton: Skeleton, phase: np.ndarray, style: WalkStyle) -> np.ndarray:
    """Local joint rotations of the walk at the given gait phases.

    Parameters
    ----------
    skeleton : Skeleton
        From :func:`cmu_like_skeleton` (joints are found by name).
    phase : (F,) float
        Gait phase of the left leg per frame (period 1, 0 = left heel strike).
    style : WalkStyle

    Returns
    -------
    rotations : (F, J, 3, 3) float
        Identity for joints the walk does not move.
    """
    F, J = len(phase), skeleton.num_joints
    rotations = np.zeros((F, J, 3, 3))
    rotations[:, :, [0, 1, 2], [0, 1, 2]] = 1.0
    at = skeleton.index
    two_pi = 2.0 * np.pi

    # Pelvis: rotation (left hip forward at left heel strike), list (the
    # swing side drops), tilt (twice per cycle).
    pelvis_yaw = -style.pelvis_rotation * np.cos(two_pi * phase)
    pelvis_roll = style.pelvis_list * np.sin(two_pi * (phase + 0.03))
    pelvis_pitch = style.pelvis_tilt * np.cos(2.0 * two_pi * (phase - 0.1))
    rotations[:, 0] = _zyx(pelvis_roll, pelvis_yaw, pelvis_pitch)
    # Lateral shift of the pelvis centre towards the stance foot (+X = left).
    pelvis_shift = style.pelvis_sway * np.sin(two_pi * (phase - 0.05))

    thigh_length = skeleton.offsets[at("LeftLeg"), 1] * -1.0
    shank_length = skeleton.offsets[at("LeftFoot"), 1] * -1.0
    for side, sign, leg_phase in (("Left", 1.0, phase), ("Right", -1.0, phase + 0.5)):
        hip = HIP_FLEXION_CENTRE + style.hip_flexion_scale * (
            _periodic_curve(leg_phase, HIP_FLEXION_KNOTS) - HIP_FLEXION_CENTRE)
        knee = style.knee_flexion_scale * _periodic_curve(leg_phase, KNEE_FLEXION_KNOTS)
        ankle = _periodic_curve(leg_phase, ANKLE_DORSIFLEXION_KNOTS)
        # Foot pitch against the floor (toe down > 0); the toes stay flat
        # on the floor while the heel rises, up to TOE_BEND_LIMIT.
        foot_pitch = pelvis_pitch - hip + knee - ankle
        toe = np.clip(foot_pitch, 0.0, TOE_BEND_LIMIT) * np.clip(
            _periodic_curve(leg_phase, TOE_BEND_WINDOW_KNOTS), 0.0, 1.0)
        # Ab/adduction: tilt the leg so the foot stays on its track,
        # foot_half_width from the midline, while the pelvis sways.
        hip_x = pelvis_shift + sign * abs(skeleton.offsets[at(f"{side}UpLeg"), 0])
        lateral = (sign * style.foot_half_width - hip_x) / (thigh_length + shank_length)
        leg_tilt = np.degrees(np.arcsin(np.clip(lateral, -0.5, 0.5)))
        # Hip rotation cancels the pelvis rotation so the foot keeps its heading.
        hip_turn = sign * style.toe_out - pelvis_yaw
        rotations[:, at(f"{side}UpLeg")] = _zyx(leg_tilt - pelvis_roll, hip_turn, -hip)
        rotations[:, at(f"{side}Leg")] = axis_rotation("X", knee)
        rotations[:, at(f"{side}Foot")] = axis_rotation("X", -ankle)
        rotations[:, at(f"{side}ToeBase")] = axis_rotation("X", -toe)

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
                                     -0.5 * style.trunk_lean)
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
    return rotations


def _foot_points(skeleton: Skeleton, R: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Points of both feet that can touch the floor: heel, toe base, toe tip.

    Parameters
    ----------
    skeleton : Skeleton
    R : (F, J, 3, 3) float
        Global joint rotations.
    P : (F, J, 3) float
        Global joint positions.

    Returns
    -------
    points : (F, 6, 3) float
        Left heel, left toe base, left toe tip, then the same on the right.
    """
    at = skeleton.index
    points = []
    for side in ("Left", "Right"):
        foot = at(f"{side}Foot")
        points.append(P[:, foot] + R[:, foot] @ HEEL_IN_FOOT_FRAME)
        points.append(P[:, at(f"{side}ToeBase")])
        points.append(P[:, at(f"{side}ToeBase_End")])
    return np.stack(points, axis=1)


CONTACT_SOFTNESS = 0.05
"""Height (CMU units) over which a foot point hands over floor contact to a lower one."""


def _root_from_ground_contact(skeleton: Skeleton, rotations: np.ndarray,
                              floor_height: float = 0.0) -> np.ndarray:
    """Root positions that keep the feet on the floor without sliding.

    The root height puts the lowest foot point on the floor. The horizontal
    root displacement from frame to frame is minus the displacement (relative
    to the root) of the foot points weighted by how close each is to the
    floor, so the point carrying the weight stays put.

    Parameters
    ----------
    skeleton : Skeleton
    rotations : (F, J, 3, 3) float
        Local joint rotations.
    floor_height : float

    Returns
    -------
    root : (F, 3) float
        Root position per frame, starting at ``x = z = 0``.
    """
    F = rotations.shape[0]
    translations = np.broadcast_to(skeleton.offsets, (F,) + skeleton.offsets.shape).copy()
    translations[:, 0] = 0.0
    R, P = Motion(skeleton, rotations, translations, 1.0).global_transforms()
    points = _foot_points(skeleton, R, P)  # relative to the root
    height = points[..., 1]
    lowest = height.min(axis=1)
    weight = np.exp(-(height - lowest[:, None]) / CONTACT_SOFTNESS)
    weight /= weight.sum(axis=1, keepdims=True)
    root = np.zeros((F, 3))
    root[:, 1] = floor_height - lowest
    if F > 1:
        step_weight = 0.5 * (weight[1:] + weight[:-1])
        point_step = points[1:] - points[:-1]
        root_step = -np.einsum("fp,fpc->fc", step_weight, point_step[..., [0, 2]])
        root[1:, [0, 2]] = np.cumsum(root_step, axis=0)
    return root


def _calibrate_hip_range(skeleton: Skeleton, style: WalkStyle, stride_length: float,
                         samples: int = 120, iterations: int = 4) -> WalkStyle:
    """``style`` with the hip flexion range that gives ``stride_length`` per cycle."""
    phase = np.arange(samples + 1) / samples
    for _ in range(iterations):
        root = _root_from_ground_contact(skeleton, _local_rotations(skeleton, phase, style))
        achieved = root[-1, 2] - root[0, 2]
        if achieved <= 1e-6:
            break
        scale = float(np.clip(style.hip_flexion_scale * stride_length / achieved, 0.3, 2.0))
        style = replace(style, hip_flexion_scale=scale)
    return style


def procedural_walk(num_frames: int = 360, frame_time: float = 1.0 / 120.0,
                    speed: float = DEFAULT_WALK_SPEED, seed: int | None = None, *,
                    cycle_duration: float | None = None,
                    style: WalkStyle | None = None) -> Motion:
    """A straight walk along +Z on :func:`cmu_like_skeleton`, feet on the floor.

    The joint angles follow gait-cycle curves (hip, knee, ankle and toe
    flexion, hip ab/adduction and rotation, pelvis rotation, list and tilt,
    spine counter-rotation, arm swing against the legs). The root is placed
    by ground contact: its height puts the lowest foot point (heel, toe base
    or toe tip) on the floor ``y = 0``, and its horizontal motion is
    integrated from the foot on the floor so that it does not slide; bob and
    sway follow from the legs. The hip flexion range is calibrated so the
    average speed is ``speed``. Frame 0 is a left heel strike (unless
    ``seed`` picks another phase); with the defaults the clip is exactly
    three gait cycles (six steps).

    Parameters
    ----------
    num_frames : int
        Number of frames F (at least 1).
    frame_time : float
        Seconds per frame.
    speed : float
        Average walking speed in CMU units per second (default 1.2 m/s, about
        21.3 units/s; believable from about 0.6 to 1.8 m/s).
    seed : int, optional
        Without it the walk is always the same. With it, the walker's style
        (arm swing, pelvis motion, step width, toe out, lean...) and the
        starting phase vary a little, reproducibly.
    cycle_duration : float, optional
        Seconds per gait cycle (two steps). Default: 1 s at 1.2 m/s, shorter
        for faster walks (``1 s * sqrt(1.2 m/s / speed)``).
    style : WalkStyle, optional
        Style parameters (defaults: :class:`WalkStyle`); ``hip_flexion_scale``
        is recalibrated for the speed.

    Returns
    -------
    Motion
        ``rotations`` (F, 38, 3, 3) local per joint, ``translations``
        (F, 38, 3) the skeleton offsets except row 0 (the root position),
        ``source_channels`` None. Y up, CMU units.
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
    style = _calibrate_hip_range(skeleton, style, speed * cycle_duration)

    phase = style.phase_offset + np.arange(num_frames) * frame_time / cycle_duration
    rotations = _local_rotations(skeleton, phase, style)
    root = _root_from_ground_contact(skeleton, rotations)
    root[:, 0] -= root[:, 0].mean()
    translations = np.broadcast_to(skeleton.offsets, (num_frames,) + skeleton.offsets.shape).copy()
    translations[:, 0] = root
    return Motion(skeleton, rotations, translations, float(frame_time), None)


DEFAULT_FEET = {
    "left": ("LeftFoot", "LeftToeBase", "LeftToeBase_End"),
    "right": ("RightFoot", "RightToeBase", "RightToeBase_End"),
}
"""Joints of each foot of the CMU skeletons, for :func:`foot_skate`."""


def foot_skate(motion: Motion, feet: dict[str, tuple[str, ...]] | None = None,
               contact_height: float = 1.0, floor_height: float = 0.0,
               up_axis: str = "+Y") -> dict[str, float]:
    """Mean horizontal speed of each foot's lowest point while near the floor.

    At each frame the lowest joint of the foot is taken; when its height
    above ``floor_height`` is below ``contact_height``, its horizontal
    displacement to the next frame counts (the same joint at both frames, so
    a change of lowest joint is not a jump).

    Parameters
    ----------
    motion : Motion
    feet : dict of str to tuple of str, optional
        Joint names per foot (default :data:`DEFAULT_FEET`).
    contact_height : float
        Height above the floor (motion units) under which a foot is in contact.
    floor_height : float
    up_axis : str
        ``"+Y"``, ``"+Z"``...

    Returns
    -------
    dict of str to float
        Per foot, mean horizontal speed in motion units per second over the
        contact frames (``nan`` when the foot is never in contact).
    """
    feet = DEFAULT_FEET if feet is None else feet
    up = up_vector(up_axis)
    P = motion.positions()
    result = {}
    for foot, names in feet.items():
        joints = [motion.skeleton.index(n) for n in names]
        points = P[:, joints]  # (F, K, 3)
        height = points @ up - floor_height  # (F, K)
        lowest = np.argmin(height, axis=1)
        frames = np.arange(motion.num_frames - 1)
        start = points[frames, lowest[:-1]]
        end = points[frames + 1, lowest[:-1]]
        step = end - start
        step -= np.outer(step @ up, up)
        speed = np.linalg.norm(step, axis=1) / motion.frame_time
        contact = height[frames, lowest[:-1]] < contact_height
        result[foot] = float(speed[contact].mean()) if contact.any() else float("nan")
    return result
