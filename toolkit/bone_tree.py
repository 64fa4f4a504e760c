"""A skeleton's parents as a tree for the bone finders: children, depths, ancestry in O(1),
paths between joints, sizes (:mod:`motionlap.toolkit.humanoid`)."""
from __future__ import annotations

import numpy as np

from .errors import MotionlapError


# How far apart two joints may be and still be "at one place", as a fraction
# of the rig's size: CMU's zero offsets are exact, glTF's float32 are not.
COINCIDENT_FRACTION = 1e-4


class BoneTree:
    """Parents as a tree: children, depths, ancestry in O(1), paths, sizes."""

    def __init__(self, parents, positions):
        parents = np.asarray(parents, dtype=np.int64).reshape(-1)
        J = parents.size
        if np.any(parents < -1) or np.any(parents >= J):
            raise MotionlapError(f"humanoid map: parents must be -1 or a joint index < {J}")
        self.J = J
        self.parents = parents
        self.children: list[list[int]] = [[] for _ in range(J)]
        for j, p in enumerate(parents):
            if p >= 0:
                self.children[p].append(j)
        # Depth-first entry/exit times: a is an ancestor of b iff b's interval
        # nests in a's. Parents need not precede children (glTF skins), so the
        # order is found here; a joint not reached from a root is in a cycle.
        self.depth = np.full(J, -1, dtype=np.int64)
        self.tin = np.zeros(J, dtype=np.int64)
        self.tout = np.zeros(J, dtype=np.int64)
        self.order: list[int] = []
        clock = 0
        for root in np.flatnonzero(parents < 0):
            stack = [(int(root), 0)]
            self.depth[root] = 0
            while stack:
                j, k = stack.pop()
                if k == 0:
                    self.tin[j] = clock
                    clock += 1
                    self.order.append(j)
                if k < len(self.children[j]):
                    stack.append((j, k + 1))
                    c = self.children[j][k]
                    self.depth[c] = self.depth[j] + 1
                    stack.append((c, 0))
                else:
                    self.tout[j] = clock
                    clock += 1
        if np.any(self.depth < 0):
            bad = int(np.flatnonzero(self.depth < 0)[0])
            raise MotionlapError(f"humanoid map: joint {bad} is in a cycle of parents")
        self.positions = None
        self.tol = 0.0
        if positions is not None:
            P = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
            if P.shape[0] != J:
                raise MotionlapError(f"humanoid map: {P.shape[0]} positions for {J} joints")
            self.positions = P
            size = float(np.max(np.ptp(P, axis=0))) if J else 0.0
            self.tol = COINCIDENT_FRACTION * max(size, 1e-12)

    def is_ancestor(self, a: int, b: int) -> bool:
        """True when ``a`` is a proper ancestor of ``b``."""
        return a != b and self.tin[a] < self.tin[b] and self.tout[b] < self.tout[a]

    def path_down(self, a: int, b: int) -> list[int]:
        """The joints strictly between ancestor ``a`` and descendant ``b``, top first."""
        out = []
        j = int(self.parents[b])
        while j >= 0 and j != a:
            out.append(j)
            j = int(self.parents[j])
        return out[::-1]

    def lca(self, joints) -> int | None:
        """The deepest common ancestor-or-self of ``joints`` (None across a forest)."""
        joints = list(joints)
        if not joints:
            return None
        j = joints[0]
        while j >= 0:
            if all(j == k or self.is_ancestor(j, k) for k in joints):
                return j
            j = int(self.parents[j])
        return None

    def coincident(self, a: int, b: int) -> bool:
        if self.positions is None:
            return False
        return float(np.linalg.norm(self.positions[a] - self.positions[b])) <= self.tol

    def dist(self, a: int, b: int) -> float:
        return float(np.linalg.norm(self.positions[a] - self.positions[b]))
