"""A procedural character for any skeleton: tapered capsules around the bones, unioned.

Each non-degenerate bone gets a capsule (the convex hull of two spheres) whose
radius grows with the share of the skeleton hanging below the bone: the spine
carries arms and head and comes out thick, fingers thin. A joint with several
children (pelvis, chest) gets a sphere covering its fork. The union is done by
manifold3d, whose Boolean is exact-predicate robust and returns a closed
2-manifold, so TetGen accepts the result.
"""
from __future__ import annotations

import numpy as np

from motionlap.toolkit.errors import MotionlapError, optional_import
from motionlap.toolkit.skeleton import Skeleton


def _manifold3d():
    return optional_import("manifold3d", "the procedural character")


def bone_radii(skeleton: Skeleton, thickness: float = 1.0) -> np.ndarray:
    """Capsule radius at every joint: (J,) float, in the skeleton's units.

    Limbs taper with the distance from the root along the hierarchy
    (``0.075 H`` at the pelvis down to ``0.018 H`` at hands and feet, H the
    skeleton height); joints on the trunk (a subtree with three or more
    leaves: head and both arms hang from it) get at least ``0.07 H``, and a
    joint named like a head ``0.06 H``.
    """
    J = skeleton.num_joints
    P = skeleton.rest_positions()
    H = max(skeleton.height(), 1e-12)
    along = np.zeros(J)
    leaves = np.zeros(J)
    children = skeleton.child_lists()
    for j in range(1, J):
        along[j] = along[skeleton.parents[j]] + np.linalg.norm(P[j] - P[skeleton.parents[j]])
    for j in range(J - 1, -1, -1):
        if not children[j]:
            leaves[j] = 1
        if j:
            leaves[skeleton.parents[j]] += leaves[j]
    r = H * np.maximum(0.018, 0.075 - 0.11 * along / H)
    r = np.where(leaves >= 3, np.maximum(r, 0.07 * H), r)
    head = np.array(["head" in n.lower() and not skeleton.end_site[k]
                     for k, n in enumerate(skeleton.names)])
    r = np.where(head, 0.06 * H, r)
    return r * thickness


def character_mesh(skeleton: Skeleton, thickness: float = 1.0,
                   segments: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """A watertight body around ``skeleton``'s rest pose.

    Parameters
    ----------
    skeleton : Skeleton
    thickness : float
        Multiplies every radius.
    segments : int
        Circular segments of the spheres (file size grows with its square).

    Returns
    -------
    V : (n, 3) float
    F : (m, 3) int
        Closed, manifold, outward-wound, in the skeleton's units.
    """
    m3d = _manifold3d()
    P = skeleton.rest_positions()
    r = bone_radii(skeleton, thickness)
    H = skeleton.height()
    if H <= 0:
        raise MotionlapError("the skeleton has no extent: cannot build a body around it")
    parts = []
    zero_length = skeleton.zero_tolerance()
    children = skeleton.child_lists()

    def sphere(center, radius):
        return m3d.Manifold.sphere(float(radius), segments).translate(tuple(map(float, center)))

    for j in range(1, skeleton.num_joints):
        p = skeleton.parents[j]
        length = np.linalg.norm(P[j] - P[p])
        if length < zero_length:
            continue
        # a bone tapers from its parent's radius to its child's; End Sites
        # (finger and toe tips, top of the head) are rounded off a little smaller
        r0 = r[p]
        r1 = 0.8 * r[p] if skeleton.end_site[j] else min(r[j], r[p])
        parts.append(m3d.Manifold.batch_hull([sphere(P[p], r0), sphere(P[j], r1)]))
    for j in range(skeleton.num_joints):
        if len(children[j]) > 1:       # pelvis, chest, palm: round the fork
            parts.append(sphere(P[j], r[j]))
    if not parts:
        raise MotionlapError("the skeleton has no bone of non-zero length")
    body = m3d.Manifold.batch_boolean(parts, m3d.OpType.Add)
    # the union leaves slivers where capsule surfaces cross at grazing angles;
    # collapsing edges shorter than this keeps TetGen's surface recovery happy
    body = body.simplify(1e-4 * H)
    mesh = body.to_mesh()
    V = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    F = np.asarray(mesh.tri_verts, dtype=np.int64)
    if body.status() != m3d.Error.NoError or len(F) == 0:
        raise MotionlapError(f"the union of the capsules failed ({body.status()})")
    return V, F


def skeleton_json_doc(skeleton: Skeleton, units: str = "file units", up_axis: str = "+Y") -> dict:
    """The SKELETON.json document of a skeleton's rest pose (format:
    :mod:`motionlap.toolkit.skeleton_json`).

    End Sites (``<parent>_End`` joints) go to ``end_sites``; reading the
    document back with :func:`motionlap.toolkit.skeleton_json.read_skeleton_json` gives
    the same names, hierarchy and rest positions.
    """
    P = skeleton.rest_positions()
    joints, ends = [], []
    for j, name in enumerate(skeleton.names):
        p = skeleton.parents[j]
        pos = [round(float(x), 6) for x in P[j]]
        if skeleton.end_site[j]:
            ends.append({"parent": skeleton.names[p], "position": pos})
        else:
            joints.append({"name": name, "parent": None if p < 0 else skeleton.names[p],
                           "position": pos})
    return {"units": units, "up_axis": up_axis, "joints": joints, "end_sites": ends}
