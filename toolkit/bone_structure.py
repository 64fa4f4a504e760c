"""Human bones from the structure alone: the parents and rest positions of a rig whose
names say nothing (CesiumMan's 19 joints), see :func:`structural_bones`."""
from __future__ import annotations

import re
from itertools import combinations

import numpy as np

from .bone_tree import BoneTree


_END_RE = re.compile(r".*(?:end|nub)\d*", re.IGNORECASE)


def _end_markers(rig: BoneTree, names) -> np.ndarray:
    """Leaves that only mark where a bone ends (BVH End Sites ``*_End``, Mixamo ``*_end``)."""
    end = np.zeros(rig.J, dtype=bool)
    for j in reversed(rig.order):
        name = names[j] if names is not None else None
        if name and _END_RE.fullmatch(re.sub(r"[\s_.\-]", "", str(name))):
            end[j] = all(end[c] for c in rig.children[j])
    return end


def structural_bones(rig_or_parents, positions=None, names=None):
    """Bones from the hierarchy and the rest positions alone.

    The legs and the arms are the two largest pairs of sibling chains that
    mirror each other (same shape, lengths within 25%, at least 3 joints);
    the legs are the pair nearer the root of the hierarchy (every rig known
    hangs the chest below the pelvis). The hips is where the legs' and the
    arms' branches meet; the spine runs from it to the arms' branch point, the
    neck and head continue from there (the head is where that chain ends or
    forks into eyes and jaw). Along a limb, the upper and lower bone are the
    two consecutive bones that are longest and most in line (cos^2-weighted:
    a clavicle or a pelvic offset bends away from the limb), the hand or foot
    no later than where the chain fans out into fingers or toes. Left and
    right come from the facing: the toes point forward, ``left = up x
    forward`` with up from the hips to the head.

    Parameters
    ----------
    rig_or_parents : (J,) int or BoneTree
    positions : (J, 3) float
        Rest positions (required unless a ``BoneTree`` with positions is given).
    names : list of str or None, optional
        Only used to ignore end markers (``Head_End``).

    Returns
    -------
    bones : dict str -> int
    warnings : list of str
    """
    rig = rig_or_parents if isinstance(rig_or_parents, BoneTree) else \
        BoneTree(rig_or_parents, positions)
    if rig.positions is None:
        return {}, ["no rest positions: the structure cannot be read"]
    P = rig.positions
    J = rig.J
    end = _end_markers(rig, names)
    kids = [[c for c in rig.children[j] if not end[c]] for j in range(J)]
    height = np.zeros(J, dtype=np.int64)
    size = np.zeros(J, dtype=np.int64)
    raw_size = np.zeros(J, dtype=np.int64)
    reach = np.zeros(J)
    for j in reversed(rig.order):
        raw_size[j] = 1 + sum(raw_size[c] for c in rig.children[j])
        if end[j]:
            continue
        height[j] = 1 + max((height[c] for c in kids[j]), default=0)
        size[j] = 1 + sum(size[c] for c in kids[j])
        reach[j] = max((reach[c] + rig.dist(j, c) for c in kids[j]), default=0.0)

    pairs = []
    for p in range(J):
        limbs = [c for c in kids[p] if height[c] >= 3]
        for a, b in combinations(limbs, 2):
            if (abs(height[a] - height[b]) > 1
                    or min(size[a], size[b]) < 0.6 * max(size[a], size[b])):
                continue
            ra, rb = reach[a] + rig.dist(p, a), reach[b] + rig.dist(p, b)
            if min(ra, rb) <= 0 or min(ra, rb) < 0.75 * max(ra, rb):
                continue
            pairs.append((min(ra, rb), p, a, b))

    def inside(pair, other):
        return any(pair[1] == m or rig.is_ancestor(m, pair[1]) for m in other[2:])
    top = [q for q in pairs if not any(inside(q, o) for o in pairs if o is not q)]
    top.sort(key=lambda q: (-q[0], q[1]))
    if len(top) < 2:
        return {}, ["structure: no two mirrored pairs of limb chains (legs and arms) found"]
    legs, arms = top[0], top[1]
    if (rig.depth[arms[1]], -arms[0]) < (rig.depth[legs[1]], -legs[0]):
        legs, arms = arms, legs
    hips = rig.lca([legs[1], arms[1]])
    if hips is None:
        return {}, ["structure: the legs and the arms are in different trees"]
    bones: dict[str, int] = {"hips": hips}
    chest = arms[1]
    spine = ([j for j in rig.path_down(hips, chest)] + [chest]) if chest != hips else []
    spine = [j for j in spine if not rig.coincident(j, hips)] or spine
    for bone, j in zip(spine_bones(len(spine)), spine_pick(spine)):
        bones[bone] = j
    rest = [c for c in kids[chest] if c not in arms[2:]]
    head = None
    if rest:
        j = max(rest, key=lambda c: (reach[c] + rig.dist(chest, c), -c))
        neck_chain = [j]
        while len(kids[j]) == 1:
            j = kids[j][0]
            neck_chain.append(j)
        head = neck_chain[-1]
        bones["head"] = head
        if len(neck_chain) >= 2:
            bones["neck"] = neck_chain[0]

    def follow(j):
        # Where a foot fans out into toes, the middle toe carries the foot's
        # direction (Daz: toe3 of five); elsewhere the longest branch goes on.
        fan = [c for c in kids[j] if raw_size[c] >= 2]
        if len(fan) >= 3:
            centre = P[fan].mean(axis=0)
            return min(fan, key=lambda c: (float(np.linalg.norm(P[c] - centre)), c))
        return max(kids[j], key=lambda c: (reach[c] + rig.dist(j, c), -c))

    def limb(root, is_leg):
        seq, j = [root], root
        while kids[j]:
            j = follow(j)
            seq.append(j)
        pts = [seq[0]]
        for j in seq[1:]:
            if not rig.coincident(j, pts[-1]):
                pts.append(j)
        fan = next((k for k, j in enumerate(pts)
                    if sum(1 for c in rig.children[j] if raw_size[c] >= 2) >= 2), len(pts) - 1)
        best, best_i = -1.0, None
        for i in range(len(pts) - 2):
            if i + 2 > fan:
                break
            v1, v2 = P[pts[i + 1]] - P[pts[i]], P[pts[i + 2]] - P[pts[i + 1]]
            n1, n2 = np.linalg.norm(v1), np.linalg.norm(v2)
            if n1 == 0 or n2 == 0:
                continue
            score = (n1 + n2) * max(float(v1 @ v2) / (n1 * n2), 0.0) ** 2
            if score > best:
                best, best_i = score, i
        if best_i is None:
            return None
        i = best_i
        if is_leg:
            return {"UpperLeg": pts[i], "LowerLeg": pts[i + 1], "Foot": pts[i + 2],
                    "Toes": pts[i + 3] if i + 3 < len(pts) else None}
        return {"Shoulder": pts[i - 1] if i >= 1 else None, "UpperArm": pts[i],
                "LowerArm": pts[i + 1], "Hand": pts[i + 2]}

    leg_chains = [limb(r, True) for r in legs[2:]]
    arm_chains = [limb(r, False) for r in arms[2:]]
    warnings = []
    if any(c is None for c in leg_chains):
        return bones, warnings + ["structure: a leg chain has fewer than 3 joints"]
    top_joint = head if head is not None else chest
    up = P[top_joint] - P[hips]
    toes = [(c["Foot"], c["Toes"]) for c in leg_chains if c["Toes"] is not None]
    fwd = np.zeros(3)
    if np.linalg.norm(up) > 0:
        up = up / np.linalg.norm(up)
        for f, t in toes:
            d = P[t] - P[f]
            fwd += d - (d @ up) * up
    if len(toes) < 2 or np.linalg.norm(fwd) <= rig.tol:
        return bones, warnings + ["structure: no toes to tell forward, so left and right are "
                                  "unknown: limbs left unmapped"]
    left = np.cross(up, fwd / np.linalg.norm(fwd))

    def assign(chains, key):
        if any(c is None for c in chains):
            warnings.append("structure: an arm chain has fewer than 3 joints")
            return
        a, b = chains
        if (P[a[key]] - P[b[key]]) @ left < 0:
            a, b = b, a
        for side, c in (("left", a), ("right", b)):
            for part, j in c.items():
                if j is not None:
                    bones[side + part] = j
    assign(leg_chains, "UpperLeg")
    assign(arm_chains, "UpperArm")
    return bones, warnings


def spine_bones(n: int) -> tuple[str, ...]:
    return ("spine", "chest", "upperChest")[:min(n, 3)]


def spine_pick(spine: list[int]) -> list[int]:
    n = len(spine)
    if n <= 3:
        return list(spine)
    return [spine[0], spine[(n - 1) // 2], spine[-1]]
