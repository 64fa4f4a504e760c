"""Retargeting to other morphologies (paper sec. 6.2), contacts and interactions kept.

Two steps:

1. **Rotation transfer with rest-pose compensation** (the start, and the
   "naive copy" reported beside the result). For every target joint, the
   world rotation the source applies to the corresponding bones (relative to
   the source's rest pose, a T-pose for CMU) is applied to the target's rest
   bones after aligning the target's rest pose (an A-pose for MakeHuman) to
   the source's. The root path is scaled by the leg-length ratio.
2. **The 3D+t Laplacian** on the target: the differential coordinates of the
   start keep the motion's dynamics, the distance rows impose the target's
   bone lengths, and position constraints keep what matters: during the foot
   contacts detected on the source, each target foot moves as the source's
   foot did, scaled (no skating, floating or sinking); close distances the
   source had (hands together, hand on hip; between two characters: what
   touched) are kept by distance rows.

Joint names are matched through :meth:`Skeleton.index` (exact, case,
synonyms of the CMU conversions) unless a map ``{target: source}`` is given.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .bones import HANDS, TOUCHED_BODY_PARTS
from .errors import MotionlapError
from .fitting import motion_from_positions
from .contacts import (Contacts, contact_runs, detect_contacts, feet_ground, foot_joints,
                       leg_length, stances)
from .rotations import kabsch, swing_rotation
from .skeleton import Motion, Skeleton, up_vector
from .solver import MotionLaplacianEditor, SolverSettings

CLOSE_FRACTION = 0.08        # within a body: closer than this share of the height is a contact
INTERACTION_FRACTION = 0.06  # between two bodies
CONTACT_WEIGHT_FACTOR = 20.0


def joint_map(source: Skeleton, target: Skeleton, mapping: dict | None = None) -> np.ndarray:
    """Source joint of every target joint, -1 when it has none: (Jt,) int.

    Parameters
    ----------
    source, target : Skeleton
    mapping : dict target name -> source name, optional
        Overrides; other names are matched by :meth:`Skeleton.index`.
    """
    out = np.full(target.num_joints, -1, dtype=np.int64)
    mapping = mapping or {}
    for j, name in enumerate(target.names):
        src = mapping.get(name, name)
        try:
            out[j] = source.index(src)
        except KeyError:
            if name in mapping:
                raise MotionlapError(f"joint map: source joint {src!r} (for {name!r}) is not "
                                     "in the clip") from None
    if out[0] < 0:
        raise MotionlapError(f"the target root {target.names[0]!r} has no joint in the source: "
                             "give a joint map (mapping=, --map MAP.json)")
    return out


def leg_ratio(source: Skeleton, target: Skeleton, scale: float = 1.0) -> float:
    """Target leg over source leg (in target units): what the root path is scaled by."""
    return leg_length(target) / max(leg_length(source) * scale, 1e-12)


def _source_segment(kids: list[list[int]], rest: np.ndarray, a: int, b: int, tol: float):
    """A source segment (a', b') with a non-zero rest length standing for a..b.

    CMU puts LowerBack, Neck, the shoulders on their parent; an anatomical target
    does not. A zero source segment is replaced by the next one down the chain.
    """
    while np.linalg.norm(rest[b] - rest[a]) < tol:
        if not kids[b]:
            return None
        a, b = b, kids[b][0]
    return a, b


def transfer_rotations(source: Motion, target: Skeleton, jmap: np.ndarray, scale: float = 1.0,
                       up_axis: str = "+Y") -> Motion:
    """Rotation transfer with rest-pose compensation: the start on the target skeleton.

    Parameters
    ----------
    source : Motion
    target : Skeleton
        Rest pose = zero rotations (as read from SKELETON.json or a BVH).
    jmap : (Jt,) int
        :func:`joint_map`.
    scale : float
        Source units to target units (CMU units to metres: 0.056444).
    up_axis : str

    Returns
    -------
    Motion
        On ``target``, same frames and frame time; root path = source root
        path x ``scale`` x leg-length ratio.
    """
    Gs, Ps = source.global_transforms()
    F, Jt = source.num_frames, target.num_joints
    G = _world_rotations(source.skeleton, target, jmap, Gs, Ps)
    local = np.empty_like(G)
    par = target.parents
    roots = par < 0
    local[:, roots] = G[:, roots]
    nr = np.flatnonzero(~roots)
    local[:, nr] = np.swapaxes(G[:, par[nr]], 2, 3) @ G[:, nr]
    ratio = leg_ratio(source.skeleton, target, scale)
    translations = np.broadcast_to(target.offsets, (F, Jt, 3)).copy()
    up = up_vector(up_axis)
    root_src = Ps[:, jmap[0]] * scale * ratio
    # the target's hips stand as high above its own feet as the source's, scaled
    translations[:, 0] = root_src
    motion = Motion(target, local, translations, source.frame_time)
    P = motion.positions()
    floor_src = feet_ground(Ps, source.skeleton, up) * scale * ratio
    floor_t = feet_ground(P, target, up)
    translations[:, 0] += (floor_src - floor_t) * up
    return Motion(target, local, translations, source.frame_time)


def _world_rotations(source: Skeleton, target: Skeleton, jmap: np.ndarray, Gs: np.ndarray,
                     Ps: np.ndarray) -> np.ndarray:
    """World rotation of every target joint: (F, Jt, 3, 3), parents before children.

    A joint follows the source bones that stand for its own (non-zero) bones;
    with nothing to follow it keeps its rest pose relative to its parent.
    """
    rest_s = source.rest_positions()
    rest_t = target.rest_positions()
    F, Jt = len(Gs), target.num_joints
    tol_s = source.zero_tolerance()
    tol_t = target.zero_tolerance()
    kids_t = target.child_lists()
    kids_s = source.child_lists()
    G = np.empty((F, Jt, 3, 3))
    for j in range(Jt):
        p = target.parents[j]
        parent_G = G[:, p] if p >= 0 else np.broadcast_to(np.eye(3), (F, 3, 3))
        segs, tvecs = [], []
        if jmap[j] >= 0:
            for c in kids_t[j]:
                tv = rest_t[c] - rest_t[j]
                if np.linalg.norm(tv) < tol_t or jmap[c] < 0:
                    continue
                seg = _source_segment(kids_s, rest_s, jmap[j], jmap[c], tol_s)
                if seg is not None:
                    segs.append(seg)
                    tvecs.append(tv)
        if not segs:
            G[:, j] = parent_G  # nothing to follow: keep the rest pose relative to the parent
            continue
        G[:, j] = _follow_segments(source, segs, np.array(tvecs), rest_s, Gs, Ps)
    return G


def _follow_segments(source: Skeleton, segs: list, tvecs: np.ndarray, rest_s: np.ndarray,
                     Gs: np.ndarray, Ps: np.ndarray) -> np.ndarray:
    """The world rotation (F, 3, 3) that turns target rest bones ``tvecs`` as the source's
    segments ``segs`` turn."""
    a = np.array([s[0] for s in segs])
    b = np.array([s[1] for s in segs])
    svec_rest = rest_s[b] - rest_s[a]
    svec = Ps[:, b] - Ps[:, a]
    if len(segs) == 1:
        # one bone: the source's own rotation of it carries the twist
        driver = source.parents[b[0]]
        align = swing_rotation(tvecs[0], svec_rest[0])
        R = Gs[:, driver] @ align
        # the driver's rest frame is the identity for a BVH rest pose; correct any
        # remaining swing so the bone follows the source direction exactly
        now = np.einsum("fab,b->fa", R, tvecs[0])
        return swing_rotation(now, svec[:, 0]) @ R
    # the children as a configuration (centred): a hip joint below its leg roots (KayKit)
    # or above them (CMU) aligns by the spine and the left-right spread, not the offsets
    align = kabsch(tvecs, svec_rest, center=True)
    motion_rot = kabsch(np.broadcast_to(svec_rest, svec.shape), svec, center=False)
    return motion_rot @ align


@dataclass
class Character:
    """One retargeting job: a source clip onto a target skeleton."""

    source: Motion
    target: Skeleton
    scale: float = 1.0
    mapping: dict | None = None
    jmap: np.ndarray = field(init=False)
    ratio: float = field(init=False)

    def __post_init__(self):
        self.jmap = joint_map(self.source.skeleton, self.target, self.mapping)
        self.ratio = leg_ratio(self.source.skeleton, self.target, self.scale)


@dataclass
class RetargetResult:
    """What :func:`retarget` returns (one entry per character)."""

    motions: list[Motion]           # on the target skeletons, rotations fitted
    positions: list[np.ndarray]     # (F, Jt, 3) solved positions
    naive: list[Motion]             # the rotation copy (the start)
    report: dict


def _rest_heights(sk: Skeleton, joints: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Each foot joint's height above the lowest foot joint in the rest pose: (k,) float."""
    h = sk.rest_positions()[joints] @ up
    return h - h.min() if len(h) else h


def _contact_rows(ch: Character, start_P: np.ndarray, up: np.ndarray, up_axis: str):
    """Position targets for the target's foot joints during their source joint's contacts.

    Each foot joint (ankle, toe, toe tip) with a source joint is held over
    its source joint's contact runs: horizontally it moves as the source joint
    did, scaled, about its own mean place in the start over the whole stance
    (the overlapping runs of one foot, :func:`motionlap.toolkit.contacts.stances`: one
    window for the ankle and the toe of a step, so their targets keep the
    target's own foot shape); vertically it sits at its own rest height above
    the target's ground plus the source joint's rise, scaled (a toe of
    another foot shape rises no more than the source's). The places of one
    frame are then put on the target's bones (:func:`_on_the_bones`). Returns
    ``(rows, contacts)``: rows ``(frame, target joint, position)`` and the
    source's Contacts.
    """
    src = ch.source
    Ps = src.positions()
    sk_s = src.skeleton
    contacts = detect_contacts(Ps, sk_s, src.frame_time, up_axis)
    k = ch.scale * ch.ratio
    floor_s, floor_t = contacts.ground, contacts.ground * k
    feet_t = [j for f in foot_joints(ch.target).values() for j in f]
    target_of = {i: _target_of(ch, int(js)) for i, js in enumerate(contacts.joints)}
    target_of = {i: jt for i, jt in target_of.items() if jt is not None and jt in feet_t}
    rest_s = _rest_heights(sk_s, contacts.joints, up)
    rest_t = dict(zip(feet_t, _rest_heights(ch.target, np.array(feet_t, dtype=np.int64), up)))
    flat = np.eye(3) - np.outer(up, up)
    bone = np.linalg.norm(ch.target.offsets, axis=1)
    rows = []
    for side, first, last, members in stances(contacts.runs(), contacts.sides):
        frames = np.arange(first, last + 1)
        wanted: dict[int, dict[int, np.ndarray]] = {}    # frame -> target joint -> place
        for i, s, e in members:
            if i not in target_of:
                continue
            jt, js = target_of[i], contacts.joints[i]
            # the joint's own place in the target's foot, averaged over the whole stance
            offset = (start_P[frames, jt].mean(0) - k * Ps[frames, js].mean(0)) @ flat
            run = np.arange(s, e + 1)
            horiz = (k * Ps[run, js]) @ flat + offset
            height = floor_t + rest_t[jt] + (Ps[run, js] @ up - floor_s - rest_s[i]) * k
            for f, h, p in zip(run, height, horiz):
                wanted.setdefault(int(f), {})[jt] = p + h * up
        rows += _stance_rows(wanted, ch.target.parents, bone)
    return rows, contacts


def _stance_rows(wanted: dict[int, dict[int, np.ndarray]], parents: np.ndarray,
                 bone: np.ndarray) -> list:
    """Rows ``(frame, joint, place)`` of one stance, each frame's places on the bones.

    At every frame the highest planted joint of the chain (the ankle while the
    heel is down, then the toe) is the anchor and the others hang from it at
    their bone's length (:func:`_on_the_bones`). Where the target's foot is
    not the source's, scaled, a hung joint sits off its wanted place; when
    it becomes the anchor (the heel lifts) it keeps that offset, taken from
    the nearest frame where it hung, so it does not jump: a planted toe stays
    where the flat foot put it.
    """
    frames = sorted(wanted)
    hung = {f: _on_the_bones(wanted[f], parents, bone) for f in frames}
    offsets: dict[int, list] = {}          # joint -> [(frame, placed - wanted)] where it hung
    for f in frames:
        anchor = min(wanted[f])
        for j, p in hung[f].items():
            if j != anchor:
                offsets.setdefault(j, []).append((f, p - wanted[f][j]))
    rows = []
    for f in frames:
        anchor = min(wanted[f])
        shift = np.zeros(3)
        if offsets.get(anchor):
            near = min(offsets[anchor], key=lambda x: abs(x[0] - f))
            shift = near[1]
        rows += [(f, int(j), p + shift) for j, p in hung[f].items()]
    return rows


def _on_the_bones(places: dict[int, np.ndarray], parents: np.ndarray, bone: np.ndarray
                  ) -> dict[int, np.ndarray]:
    """Wanted places of the planted joints of one foot at one frame, made reachable.

    The highest planted joint of the chain (the anchor) stays where it is
    wanted; the planted joints below it are put at their bone's length from
    their parent, in the wanted direction, so no two targets ask for a bone
    of another length.
    """
    joints = sorted(places)     # parents before children
    out = {joints[0]: places[joints[0]]}
    for j in joints[1:]:
        p = parents[j]
        d = places[j] - out[p] if p in out else None
        n = 0.0 if d is None else float(np.linalg.norm(d))
        out[j] = out[p] + (bone[j] / n) * d if n > 0 else places[j]
    return out


def _close_pairs(P: np.ndarray, sk: Skeleton, threshold: float, names_a, names_b):
    """(frame, joint a, joint b, distance) where two named joints come closer than threshold."""
    out = []
    idx = lambda names: [sk.index(n) for n in names if _has(sk, n)]  # noqa: E731
    A, B = idx(names_a), idx(names_b)
    for a in A:
        for b in B:
            if a == b:
                continue
            d = np.linalg.norm(P[:, a] - P[:, b], axis=1)
            for f in np.flatnonzero(d < threshold):
                out.append((int(f), a, b, float(d[f])))
    return out


def _has(sk: Skeleton, name: str) -> bool:
    try:
        sk.index(name)
        return True
    except KeyError:
        return False


def retarget(characters: list[Character], settings: SolverSettings | None = None,
             up_axis: str = "+Y", interaction_threshold: float | None = None) -> RetargetResult:
    """Retarget one or several characters (one 3D+t graph for all of them).

    Parameters
    ----------
    characters : list of Character
        Clips of equal frame count and frame time when there are several
        (a two-person take): interaction distances between them are kept.
    settings : SolverSettings, optional
    up_axis : str
    interaction_threshold : float, optional
        Two joints of different characters closer than this in the source
        (target units) keep their distance (default 0.06 x the mean height:
        joints that touch; looser thresholds hold distances that two bodies of
        different sizes cannot all keep at once, and the bone lengths suffer).

    Returns
    -------
    RetargetResult
    """
    # the paper's Gaussian temporal weights: a retarget holds every foot joint of every
    # contact of the source, so nothing switches on and off, and its dynamics are the start's
    settings = settings or SolverSettings(iterations=200, alpha=10.0, beta=5.0)
    up = up_vector(up_axis)
    F = characters[0].source.num_frames
    for ch in characters[1:]:
        if ch.source.num_frames != F:
            raise MotionlapError("the characters' clips have different frame counts")
    naive = [transfer_rotations(ch.source, ch.target, ch.jmap, ch.scale, up_axis)
             for ch in characters]
    starts = [m.positions() for m in naive]
    prefixes = [f"{i}:" for i in range(len(characters))] if len(characters) > 1 else [""]
    sk = Skeleton.combine([ch.target for ch in characters], prefixes) if len(characters) > 1 \
        else characters[0].target
    base = np.cumsum([0] + [ch.target.num_joints for ch in characters])
    P_all = np.concatenate(starts, axis=1)
    distances = []
    rows = []
    contacts_all = []
    for i, ch in enumerate(characters):
        r, contacts = _contact_rows(ch, starts[i], up, up_axis)
        rows += [(f, base[i] + j, t) for f, j, t in r]
        contacts_all.append(contacts)
        distances += _body_distances(ch, base[i])
    interactions = []
    if len(characters) > 1:
        interactions = _all_interactions(characters, base, interaction_threshold)
        distances += [(f, a, f, b, d) for f, a, b, d in interactions]
    editor = MotionLaplacianEditor(sk, P_all, settings, distances=distances or None)
    _plant(editor, rows, base, F, settings)
    result = editor.solve()
    _check_health(result, editor)
    solved = [result.positions[:, base[i]:base[i + 1]] for i in range(len(characters))]
    motions = [motion_from_positions(naive[i], solved[i]) for i in range(len(characters))]
    report = _report(characters, editor, result, contacts_all, solved, starts, up)
    if interactions:
        report["interactions"] = interaction_report(interactions, result.positions,
                                                    P_all)
    return RetargetResult(motions, solved, naive, report)


def _body_distances(ch: Character, base: int) -> list:
    """Distance rows for the close distances within one body: hands together, hand on hip..."""
    distances = []
    Ps = ch.source.positions()
    thr = CLOSE_FRACTION * ch.source.skeleton.height()
    for f, a, b, d in _close_pairs(Ps, ch.source.skeleton, thr, HANDS,
                                   HANDS + TOUCHED_BODY_PARTS):
        ta = _target_of(ch, a)
        tb = _target_of(ch, b)
        if ta is not None and tb is not None:
            distances.append((f, base + ta, f, base + tb, d * ch.scale * ch.ratio))
    return distances


def _all_interactions(characters: list[Character], base: np.ndarray,
                      threshold: float | None) -> list:
    """:func:`_interaction_pairs` of every two characters (default threshold: 0.06 x the mean
    target height)."""
    interactions = []
    heights = np.mean([ch.target.height() for ch in characters])
    thr = threshold or INTERACTION_FRACTION * heights
    for i in range(len(characters)):
        for k in range(i + 1, len(characters)):
            interactions += _interaction_pairs(characters[i], characters[k], base[i], base[k],
                                               thr)
    return interactions


#: A retarget whose bones end this far off their lengths (mean, relative), or whose
#: positions are not finite, is an error rather than a written clip (as an edit's).
MAX_RETARGET_RDE = 1e-2


def _check_health(result, editor: MotionLaplacianEditor) -> None:
    """Refuse a solve that went wrong (a source of absurd values: translations of 1e30 gave
    an RDE of 8.8e16 and feet at 8e31, written with exit 0)."""
    rde = result.rde_history[-1] if len(result.rde_history) else 0.0
    if not np.isfinite(result.positions).all() or not rde <= MAX_RETARGET_RDE:
        raise MotionlapError(f"the retargeted bones end {rde:.3g} off their lengths (relative, "
                             f"mean): expected at most {MAX_RETARGET_RDE:g}; is the source's "
                             "motion finite and of a reasonable size?")


def _plant(editor: MotionLaplacianEditor, rows: list, base: np.ndarray, F: int,
           settings: SolverSettings) -> None:
    """Set the contact rows as the editor's constraints (none: hold the start's root paths)."""
    verts = np.array([editor.vertex(f, j) for f, j, _ in rows], dtype=np.int64)
    targets = np.array([t for _, _, t in rows]).reshape(-1, 3)
    if not len(verts):  # nothing planted: hold the start's root path
        verts = np.array([editor.vertex(f, int(root)) for root in base[:-1]
                          for f in range(F)])
        targets = editor.original[verts]
    # contacts are reachable by construction: held firmer than an edit's targets, so
    # the residual does not add a jitter to the planted feet (bones still win: dual rows)
    # the feet's rows hold the feet; they say nothing of how the whole frame turns
    editor.set_constraints(verts, targets, np.full(len(verts), CONTACT_WEIGHT_FACTOR
                                                   * settings.position_weight),
                           kabsch_keys=False)


def _report(characters: list[Character], editor: MotionLaplacianEditor, result,
            contacts_all: list, solved: list, starts: list, up: np.ndarray) -> dict:
    """The measurements of :func:`retarget`, per character (the interactions come after)."""
    source = characters[0].source
    report = {
        "frames": source.num_frames, "frame_time": source.frame_time,
        "vertices": editor.n, "iterations": result.iterations,
        "rde_history": [float(x) for x in result.rde_history], "rde": result.rde_history[-1],
        "timings": {"build_s": editor.build_s, "factor_s": editor.factor_s,
                    "solve_s": result.solve_s},
        "characters": [],
    }
    for i, ch in enumerate(characters):
        report["characters"].append({
            "target_height": ch.target.height(), "leg_ratio": ch.ratio, "scale": ch.scale,
            "unmapped_target_joints": [ch.target.names[j] for j in np.flatnonzero(ch.jmap < 0)],
            "contacts": contact_report(ch, contacts_all[i], solved[i], starts[i], up),
        })
    return report


def _target_of(ch: Character, source_joint: int):
    hits = np.flatnonzero(ch.jmap == source_joint)
    return int(hits[0]) if len(hits) else None


def _nearest_target_of(ch: Character, source_joint: int):
    """The target joint of a source joint, else of its nearest mapped ancestor (a finger
    the target does not have touches through its hand)."""
    parents = ch.source.skeleton.parents
    j = source_joint
    while j >= 0:
        t = _target_of(ch, j)
        if t is not None:
            return t
        j = int(parents[j])
    return None


def _interaction_pairs(a: Character, b: Character, base_a: int, base_b: int, threshold: float):
    """(frame, joint of a, joint of b, distance in target units) where a and b touched."""
    Pa = a.source.positions() * a.scale
    Pb = b.source.positions() * b.scale
    out = []
    hands_a = [a.source.skeleton.index(n) for n in HANDS if _has(a.source.skeleton, n)]
    hands_b = [b.source.skeleton.index(n) for n in HANDS if _has(b.source.skeleton, n)]
    for ja in hands_a:
        d = np.linalg.norm(Pb - Pa[:, ja:ja + 1], axis=2)  # (F, Jb)
        for f, jb in zip(*np.nonzero(d < threshold)):
            ta, tb = _nearest_target_of(a, ja), _nearest_target_of(b, int(jb))
            if ta is not None and tb is not None:
                out.append((int(f), base_a + ta, base_b + tb, float(d[f, jb])))
    for jb in hands_b:
        d = np.linalg.norm(Pa - Pb[:, jb:jb + 1], axis=2)
        for f, ja in zip(*np.nonzero(d < threshold)):
            ta, tb = _nearest_target_of(a, int(ja)), _nearest_target_of(b, jb)
            if ta is not None and tb is not None:
                out.append((int(f), base_a + ta, base_b + tb, float(d[f, ja])))
    # keep the closest pair per (frame, joint of a) to avoid over-constraining
    best = {}
    for f, ja, jb, d in out:
        key = (f, ja)
        if key not in best or d < best[key][3]:
            best[key] = (f, ja, jb, d)
    return sorted(best.values())


def joint_contact_metrics(P: np.ndarray, joint: int, contact: np.ndarray, up: np.ndarray,
                          floor: float) -> dict:
    """One joint over its contact frames: horizontal travel, rise within a run, height.

    ``travel``: horizontal distance between consecutive contact frames;
    ``rise``: the largest height gain within one contact run over the run's
    lowest point; ``height_mean``: mean height above ``floor``.
    """
    h = P[:, joint] @ up
    p = P[:, joint] - np.outer(h, up)
    both = contact[1:] & contact[:-1]
    travel = float(np.linalg.norm(np.diff(p, axis=0), axis=1)[both].sum())
    rise = max((float(h[r].max() - h[r].min()) for r in contact_runs(contact)), default=0.0)
    return {"travel": travel, "rise": rise,
            "height_mean": float((h[contact] - floor).mean()) if contact.any() else 0.0}


def contact_report(ch: Character, contacts: Contacts, solved: np.ndarray, naive: np.ndarray,
                   up: np.ndarray) -> dict:
    """Per target foot joint: the source joint's contact metrics (scaled), ours, the naive
    copy's, over the source joint's contact frames."""
    Ps = ch.source.positions()
    k = ch.scale * ch.ratio
    out = {}
    for i, js in enumerate(contacts.joints):
        jt = _target_of(ch, int(js))
        contact = contacts.mask[:, i]
        if jt is None or not contact.any():
            continue
        src = joint_contact_metrics(Ps, int(js), contact, up, contacts.ground)
        out[ch.target.names[jt]] = {
            "contact_frames": int(contact.sum()),
            "source_scaled": {key: v * k for key, v in src.items()},
            "retargeted": joint_contact_metrics(solved, jt, contact, up, contacts.ground * k),
            "naive": joint_contact_metrics(naive, jt, contact, up, contacts.ground * k),
        }
    return out


def interaction_report(pairs, solved: np.ndarray, naive: np.ndarray) -> dict:
    """Distances at the source's contact frames: wanted, ours, the naive copy's."""
    f = np.array([p[0] for p in pairs])
    a = np.array([p[1] for p in pairs])
    b = np.array([p[2] for p in pairs])
    want = np.array([p[3] for p in pairs])
    ours = np.linalg.norm(solved[f, a] - solved[f, b], axis=1)
    copy = np.linalg.norm(naive[f, a] - naive[f, b], axis=1)
    return {"pairs": len(pairs), "frames": int(len(np.unique(f))),
            "error_max": float(np.abs(ours - want).max()),
            "error_mean": float(np.abs(ours - want).mean()),
            "naive_error_max": float(np.abs(copy - want).max()),
            "naive_error_mean": float(np.abs(copy - want).mean())}
