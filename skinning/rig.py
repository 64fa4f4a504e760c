"""A rigged glTF/GLB/VRM character: its skeleton, rest pose, skins and meshes.

:func:`load_rig` reads the joints of every skin (one rig when several skins
share the joints), their node hierarchy, the rest pose, every skinned
primitive (JOINTS_n/WEIGHTS_n as u8/u16/float, renormalised) and the meshes
parented rigidly to joints. It names the human bones (:mod:`motionlap.toolkit.humanoid`:
the VRM humanoid extension first, then the naming schemes, then the structure)
and finds the body's up, facing and left from them, never from a guess.

The rest pose. glTF keeps two: the node pose (the nodes' TRS, which a file
saved in mid-animation leaves posed) and the pose the meshes were bound in
(the inverse bind matrices). A joint's bind pose relative to its parent joint,
``IBM_parent @ inverse(IBM_joint)``, does not depend on the space the mesh was
bound in (that factor cancels), so it is compared with the node pose joint by
joint: where they disagree by more than :data:`REST_ANGLE_DEGREES` or
:data:`REST_OFFSET_FRACTION` of the height, the inverse bind matrices win.

Frames: ``rest_world`` is in the scene's world frame (glTF: Y up, metres by
convention, but a file's scale nodes say otherwise and are kept).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from motionlap.toolkit.errors import MotionlapError
from motionlap.toolkit.inputs import MAX_CHILDREN, MAX_JOINTS

from .gltf_doc import GltfDocument

#: a joint whose node pose turns more than this from its bind pose (inverse bind
#: matrices) takes the bind pose as its rest (a file saved in mid-animation)
REST_ANGLE_DEGREES = 2.0
#: ... or is displaced more than this fraction of the height
REST_OFFSET_FRACTION = 2e-3
RIG_EXTENSIONS = (".glb", ".gltf", ".vrm", ".fbx")


@dataclass
class Primitive:
    """One triangle primitive of the character, in its bind space.

    Attributes
    ----------
    mesh, primitive, node : int
        Where it is in the file.
    skin : int
        Its skin, -1 for a rigid part (a mesh node below a joint, or static).
    positions : (n, 3) float
        Bind-space positions (skinned) or the node's local positions (rigid).
    triangles : (m, 3) int
    joints : (n, k) int
        Rig joint indices of the influences (skinned).
    weights : (n, k) float
        Their weights, rows summing to 1.
    uv : (n, 2) float or None
    material : int or None
    """

    mesh: int
    primitive: int
    node: int
    skin: int
    positions: np.ndarray
    triangles: np.ndarray
    joints: np.ndarray | None = None
    weights: np.ndarray | None = None
    uv: np.ndarray | None = None
    material: int | None = None


@dataclass
class Rig:
    """A rigged character read from a glTF file (see the module docstring).

    Attributes
    ----------
    doc : GltfDocument
    nodes : (J,) int
        The node of every joint, parents before children.
    names : list of str, length J
        Unique joint names (unnamed joints: ``joint<k>``; a repeated name gets
        ``#<node>``).
    parents : (J,) int
        Parent joint, -1 for the root.
    rest_world : (J, 4, 4) float
        World transforms of the joints in the rest pose.
    rest_local : (J, 4, 4) float
        Rest transform of each joint relative to its parent joint (the root:
        relative to its parent node's world transform, ``base_world``).
    base_world : (4, 4) float
        World transform of the root joint's parent node (fixed).
    rest_from : str
        ``"nodes"`` or ``"inverse bind matrices"`` (for some joints: see ``ibm_joints``).
    ibm_joints : list of str
        Joints whose rest comes from the inverse bind matrices.
    skins : list of (skin index, (k,) int rig joints, (k, 4, 4) inverse bind matrices)
    primitives : list of Primitive
    humanoid : motionlap.toolkit.humanoid.HumanoidMap
    up, forward, left : (3,) float
        The body's frame in the world frame at rest.
    pose_kind : str
        ``"T"``, ``"A"`` or ``"other"``; ``arm_angle``: degrees below horizontal.
    node_rest_world : (J, 4, 4) float
        The joints' world transforms in the node pose (what rigid parts were
        placed against).
    between : (J, 4, 4) float
        The static nodes between each joint's node and its parent joint's,
        their transforms multiplied (identity where there are none, and for the
        root): a joint node's parent's world is ``world[parent] @ between``.
    """

    doc: GltfDocument
    nodes: np.ndarray
    names: list[str]
    parents: np.ndarray
    rest_world: np.ndarray
    rest_local: np.ndarray
    base_world: np.ndarray
    rest_from: str
    ibm_joints: list[str]
    skins: list = field(default_factory=list)
    primitives: list = field(default_factory=list)
    humanoid: object = None
    up: np.ndarray | None = None
    forward: np.ndarray | None = None
    left: np.ndarray | None = None
    pose_kind: str = "other"
    arm_angle: float = float("nan")
    node_rest_world: np.ndarray | None = None
    between: np.ndarray | None = None

    @property
    def path(self) -> str:
        return self.doc.path

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def rest_positions(self) -> np.ndarray:
        """Joint positions at rest in the world frame: (J, 3) float."""
        return self.rest_world[:, :3, 3]

    def height(self) -> float:
        """Extent of the rest pose along the body's up vector."""
        h = self.rest_positions() @ self.up
        return float(h.max() - h.min())

    def world_from_local(self, local: np.ndarray) -> np.ndarray:
        """Joint world transforms from local ones: (F, J, 4, 4) -> (F, J, 4, 4)."""
        W = np.empty_like(local)
        for j, p in enumerate(self.parents):
            W[:, j] = (self.base_world if p < 0 else W[:, p]) @ local[:, j]
        return W

    def skin_matrices(self, world: np.ndarray, skin: int) -> np.ndarray:
        """Per-joint skinning matrices of one skin: world (J, 4, 4) -> (J, 4, 4).

        ``world[j] @ IBM[j]`` for the skin's joints (identity elsewhere), so a
        bind-space vertex goes to ``sum_i w_i M[joint_i] v``.
        """
        M = np.broadcast_to(np.eye(4), world.shape).copy()
        for s, joints, ibm in self.skins:
            if s == skin:
                M[joints] = world[joints] @ ibm
        return M

    def deform(self, world: np.ndarray) -> list[np.ndarray]:
        """Vertices of every primitive posed by joint world transforms (J, 4, 4).

        Returns one (n, 3) array per :attr:`primitives` entry (linear blend
        skinning with the file's weights; rigid parts follow their joint).
        """
        out = []
        cache: dict[int, np.ndarray] = {}
        for prim in self.primitives:
            if prim.skin >= 0:
                if prim.skin not in cache:
                    cache[prim.skin] = self.skin_matrices(world, prim.skin)
                M = cache[prim.skin][prim.joints]                       # (n, k, 4, 4)
                blended = np.einsum("nk,nkab->nab", prim.weights, M)
            else:
                blended = np.broadcast_to(self._rigid_matrix(prim, world), (1, 4, 4))
            v = prim.positions
            out.append(np.einsum("nab,nb->na", blended[:, :3, :3], v) + blended[:, :3, 3])
        return out

    def _rigid_matrix(self, prim: Primitive, world: np.ndarray) -> np.ndarray:
        joint = prim.joints[0, 0] if prim.joints is not None else -1
        node_world = self.doc.world_matrices()[prim.node]
        if joint < 0:
            return node_world
        # the node moves with its joint: world(t) inverse(rest world) node's rest world
        return world[joint] @ np.linalg.inv(self.node_rest_world[joint]) @ node_world


def _unique_names(doc: GltfDocument, nodes: list[int]) -> list[str]:
    names, seen = [], set()
    for k, n in enumerate(nodes):
        raw = doc.nodes[n].get("name")
        name = raw.strip() if isinstance(raw, str) and raw.strip() else f"joint{k}"
        if name in seen:
            name = f"{name}#{n}"
        seen.add(name)
        names.append(name)
    return names


def _skin_joints(doc: GltfDocument) -> tuple[list[int], list[tuple[int, list[int], np.ndarray]]]:
    skins = doc._list("skins")
    if not skins:
        raise doc.fail("has no skin: expected a rigged character (a glTF skin with joints)")
    scene = doc.scene_nodes()
    joints: list[int] = []
    per_skin = []
    for s, skin in enumerate(skins):
        js = skin.get("joints")
        if not isinstance(js, list) or not js:
            raise doc.fail(f"skins[{s}] has no joints")
        for n in js:
            if not isinstance(n, int) or not 0 <= n < len(doc.nodes):
                raise doc.fail(f"skins[{s}].joints names node {n!r}: no such node")
            if n not in scene:
                raise doc.fail(f"skin joint {doc.node_name(n)!r} (node {n}) has no parent "
                               "chain in the scene: expected every joint under the scene's "
                               "nodes")
        if "inverseBindMatrices" in skin:
            ibm = np.asarray(doc.accessor(skin["inverseBindMatrices"]), dtype=np.float64)
            if ibm.shape != (len(js), 4, 4):
                raise doc.fail(f"skins[{s}]: {len(ibm)} inverse bind matrices for "
                               f"{len(js)} joints")
            if not np.all(np.isfinite(ibm)):
                raise doc.fail(f"skins[{s}]: inverse bind matrices have non-finite numbers "
                               "(NaN or inf)")
            if np.any(np.abs(np.linalg.det(ibm[:, :3, :3])) < 1e-12):
                raise doc.fail(f"skins[{s}]: a singular inverse bind matrix")
        else:
            ibm = np.broadcast_to(np.eye(4), (len(js), 4, 4)).copy()
        per_skin.append((s, list(js), ibm))
        joints += [n for n in js if n not in joints]
    return joints, per_skin


def _connect(doc: GltfDocument, joints: list[int]) -> list[int]:
    """The joints plus the nodes that connect them into one tree (a common ancestor)."""
    js = set(joints)
    parents = np.asarray(doc.parents, dtype=np.int64)
    # every node's depth and whether a joint is above it, parents first: linear in the nodes
    # (walking each joint's chain to the root is quadratic in a long chain)
    depth = np.full(len(parents), -1, dtype=np.int64)
    for n in range(len(parents)):
        path = []
        while n >= 0 and depth[n] < 0:
            path.append(n)
            n = int(parents[n])
        d = -1 if n < 0 else int(depth[n])
        for m in reversed(path):
            d += 1
            depth[m] = d
    is_joint = np.zeros(len(parents), dtype=bool)
    is_joint[list(js)] = True
    joint_above = np.zeros(len(parents), dtype=bool)
    for n in np.argsort(depth, kind="stable"):
        p = parents[n]
        joint_above[n] = p >= 0 and (is_joint[p] or joint_above[p])

    def chain(n):
        out = [n]
        while parents[out[-1]] >= 0:
            out.append(int(parents[out[-1]]))
        return out

    roots = [n for n in joints if not joint_above[n]]
    if len(roots) > 1:
        common = set(chain(roots[0]))
        for r in roots[1:]:
            common &= set(chain(r))
        if not common:
            raise doc.fail(f"skin joint {doc.node_name(roots[1])!r} (node {roots[1]}) has no "
                           f"parent chain to {doc.node_name(roots[0])!r}: expected the joints "
                           "to form one tree")
        top = next(a for a in chain(roots[0]) if a in common)
        for r in roots:
            for a in chain(r):
                if a == top:
                    break
                js.add(a)
        js.add(top)
    # parents before children: order by depth, then file order
    return sorted(js, key=lambda n: (int(depth[n]), n))


def _kind_of(value) -> str:
    """What a JSON value is, in words (the line-tracking loader's own types named as JSON)."""
    for kind, word in ((bool, "true/false"), (dict, "an object"), (list, "a list"),
                       (str, "a string"), ((int, float), "a number")):
        if isinstance(value, kind):
            return word
    return type(value).__name__


def _vrm_field(doc: GltfDocument, value, kind: type, where: str):
    """``value`` when it is a ``kind`` (absent: an empty one), else one line naming it."""
    if value is None:
        return kind()
    if not isinstance(value, kind):
        raise doc.fail(f"{where}: expected {'a list' if kind is list else 'an object'}, found "
                       f"{_kind_of(value)}")
    return value


def _vrm_node(doc: GltfDocument, b: dict, where: str, index: dict[int, int]) -> int | None:
    node = b.get("node")
    if node is None:
        return None
    if isinstance(node, bool) or not isinstance(node, int):
        raise doc.fail(f"{where}.node: expected a node index, found {_kind_of(node)}")
    return index.get(node)


def _vrm_bones(doc: GltfDocument, index: dict[int, int]) -> dict[str, int] | None:
    ext = doc.json.get("extensions") or {}
    bones = {}
    if isinstance(ext.get("VRM"), dict):         # VRM 0.x: a list of {bone, node}
        where = "extensions.VRM.humanoid"
        humanoid = _vrm_field(doc, ext["VRM"].get("humanoid"), dict, where)
        listed = _vrm_field(doc, humanoid.get("humanBones"), list, where + ".humanBones")
        for k, b in enumerate(listed):
            b = _vrm_field(doc, b, dict, f"{where}.humanBones[{k}]")
            j = _vrm_node(doc, b, f"{where}.humanBones[{k}]", index)
            if j is not None and isinstance(b.get("bone"), str):
                bones[b["bone"]] = j
    elif isinstance(ext.get("VRMC_vrm"), dict):  # VRM 1.0: {bone: {node}}
        where = "extensions.VRMC_vrm.humanoid"
        humanoid = _vrm_field(doc, ext["VRMC_vrm"].get("humanoid"), dict, where)
        named = _vrm_field(doc, humanoid.get("humanBones"), dict, where + ".humanBones")
        for name, b in named.items():
            b = _vrm_field(doc, b, dict, f"{where}.humanBones.{name}")
            j = _vrm_node(doc, b, f"{where}.humanBones.{name}", index)
            if j is not None:
                bones[name] = j
    return bones or None


def _relative(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.linalg.solve(A, B)


def _rotation_angle(M: np.ndarray) -> float:
    """Angle (degrees) of the rotation part of a 4x4 transform (its scale removed)."""
    L = M[:3, :3] / np.linalg.norm(M[:3, :3], axis=0)
    u, _, vt = np.linalg.svd(L)
    R = u @ vt
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def _rest_pose(doc, nodes, parents, per_skin, index):
    """Rest locals and worlds: the node pose, or the bind pose where they disagree."""
    W = doc.world_matrices()
    node_world = W[nodes]
    J = len(nodes)
    flat = np.abs(np.linalg.det(node_world[:, :3, :3])) < 1e-12
    if flat.any():
        n = nodes[int(np.flatnonzero(flat)[0])]
        raise doc.fail(f"joint {doc.node_name(n)!r} (node {n}) has a singular transform (a zero "
                       "scale): expected a joint of some size at rest")
    positions = node_world[:, :3, 3]
    extent = float(np.ptp(positions, axis=0).max()) or 1.0
    base = W[doc.parents[nodes[0]]] if doc.parents[nodes[0]] >= 0 else np.eye(4)
    local = np.empty((J, 4, 4))
    local[0] = _relative(base, node_world[0])
    # the bind pose of each joint relative to its parent joint, from the first skin holding both
    bind_rel: dict[int, np.ndarray] = {}
    for _, js, ibm in per_skin:
        pos = {n: k for k, n in enumerate(js)}
        for j in range(1, J):
            p = parents[j]
            if j in bind_rel or nodes[j] not in pos or nodes[p] not in pos:
                continue
            bind_rel[j] = ibm[pos[nodes[p]]] @ np.linalg.inv(ibm[pos[nodes[j]]])
    from_ibm = []
    for j in range(1, J):
        node_rel = _relative(node_world[parents[j]], node_world[j])
        local[j] = node_rel
        b = bind_rel.get(j)
        if b is None or not np.all(np.isfinite(b)):
            continue
        moved = np.linalg.norm(b[:3, 3] - node_rel[:3, 3])
        parent_scale = np.linalg.norm(node_world[parents[j]][:3, :3], axis=0).mean()
        if (_rotation_angle(np.linalg.solve(node_rel, b)) > REST_ANGLE_DEGREES
                or moved * parent_scale > REST_OFFSET_FRACTION * extent):
            local[j] = b
            from_ibm.append(j)
    world = np.empty_like(local)
    for j in range(J):
        world[j] = (base if parents[j] < 0 else world[parents[j]]) @ local[j]
    return local, world, base, from_ibm, node_world


def _primitives(doc: GltfDocument, per_skin, index: dict[int, int], scene: set[int]
                ) -> list[Primitive]:
    out = []
    meshes = doc._list("meshes")
    for n in sorted(scene):
        node = doc.nodes[n]
        if "mesh" not in node:
            continue
        m = node["mesh"]
        if not isinstance(m, int) or not 0 <= m < len(meshes):
            raise doc.fail(f"nodes[{n}].mesh names mesh {m!r}: no such mesh")
        skin = node.get("skin", -1)
        if skin != -1 and not (isinstance(skin, int) and 0 <= skin < len(per_skin)):
            raise doc.fail(f"nodes[{n}].skin names skin {skin!r}: no such skin")
        for k, prim in enumerate(meshes[m].get("primitives") or []):
            if prim.get("mode", 4) != 4:
                continue                       # points and lines: nothing to show or skin
            where = f"meshes[{m}].primitives[{k}]"
            p = _read_primitive(doc, prim, where, skin, per_skin, index)
            p.mesh, p.primitive, p.node = m, k, n
            if skin < 0:
                j = _joint_parent(doc, n, index)
                p.joints = np.array([[j]]) if j >= 0 else None
            out.append(p)
    return out


def _read_primitive(doc, prim, where, skin, per_skin, index) -> Primitive:
    attrs = prim.get("attributes") or {}
    if "POSITION" not in attrs:
        raise doc.fail(f"{where} has no POSITION")
    draco = "KHR_draco_mesh_compression" in (prim.get("extensions") or {})
    data = doc.draco_attributes(prim, where) if draco else None

    def get(name):
        if data is not None and name in data:
            return data[name]
        return doc.accessor(attrs[name]) if name in attrs else None

    V = np.asarray(get("POSITION"), dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3 or not np.all(np.isfinite(V)):
        raise doc.fail(f"{where}: POSITION must be finite 3-vectors")
    if data is not None:
        idx = data["indices"]
    elif "indices" in prim:
        idx = doc.accessor(prim["indices"])
    else:
        idx = np.arange(len(V))
    idx = np.asarray(idx, dtype=np.int64).reshape(-1)
    if len(idx) % 3 or (len(idx) and (idx.min() < 0 or idx.max() >= len(V))):
        raise doc.fail(f"{where}: indices must be triangles of vertices below {len(V)}")
    uv = get("TEXCOORD_0")
    material = prim.get("material")
    p = Primitive(-1, -1, -1, skin, V, idx.reshape(-1, 3),
                  uv=None if uv is None else np.asarray(uv, dtype=np.float64),
                  material=material if isinstance(material, int) else None)
    if skin < 0:
        return p
    _, js, _ = per_skin[skin]
    sets = []
    for s in range(8):
        jn, wn = f"JOINTS_{s}", f"WEIGHTS_{s}"
        if jn not in attrs and (data is None or jn not in data):
            break
        J_ = np.asarray(get(jn), dtype=np.int64)
        W_ = np.asarray(get(wn), dtype=np.float64)
        if J_.shape != (len(V), 4) or W_.shape != (len(V), 4):
            raise doc.fail(f"{where}: {jn}/{wn} must be 4 values per vertex")
        sets.append((J_, W_))
    if not sets:
        raise doc.fail(f"{where} is on skin {skin} but has no JOINTS_0/WEIGHTS_0")
    joints = np.concatenate([s[0] for s in sets], axis=1)
    weights = np.concatenate([s[1] for s in sets], axis=1)
    if joints.max() >= len(js) or joints.min() < 0:
        raise doc.fail(f"{where}: JOINTS name joint {int(joints.max())} of a skin of {len(js)}")
    if not np.all(np.isfinite(weights)) or weights.min() < 0:
        raise doc.fail(f"{where}: WEIGHTS must be finite and not negative")
    total = weights.sum(axis=1, keepdims=True)
    weights = np.where(total > 0, weights / np.where(total > 0, total, 1), 0.0)
    weights[total[:, 0] <= 0, 0] = 1.0      # unweighted vertices follow their first joint
    to_rig = np.array([index[n] for n in js])
    p.joints = to_rig[joints]
    p.weights = weights
    return p


def load_rig(path: str | os.PathLike, require_legs: bool = True, humanoid: bool = True) -> Rig:
    """Read a rigged character (``.glb``, ``.gltf``, ``.vrm``).

    Parameters
    ----------
    path : str or PathLike
    require_legs : bool
        Refuse a rig whose legs (upper, lower leg and foot on both sides)
        cannot be found: a retargeting target needs them.
    humanoid : bool
        Name the human bones and find the body frame (False: the skeleton
        and meshes only, as a clip's reader needs).

    Returns
    -------
    Rig

    Raises
    ------
    MotionlapError
        One line naming what is missing or broken (no skin, a joint without a
        parent chain, non-finite matrices, an extension it cannot decode, no
        humanoid legs).
    """
    doc = GltfDocument(path)
    joints, per_skin = _skin_joints(doc)
    if len(joints) > MAX_JOINTS:
        raise doc.fail(f"{len(joints)} joints: expected at most {MAX_JOINTS}")
    nodes = _connect(doc, joints)
    index = {n: k for k, n in enumerate(nodes)}
    if len(nodes) > MAX_JOINTS:      # the limit of every skeleton (BVH, ASF, SKELETON.json)
        raise doc.fail(f"{len(nodes)} joints: expected at most {MAX_JOINTS}")
    parents = np.array([-1] + [_joint_parent(doc, n, index) for n in nodes[1:]],
                       dtype=np.int64)
    children = np.bincount(parents[parents >= 0], minlength=len(nodes))
    if children.max(initial=0) > MAX_CHILDREN:
        j = int(np.argmax(children))
        raise doc.fail(f"joint {doc.node_name(nodes[j])!r} has {int(children[j])} children: "
                       f"expected at most {MAX_CHILDREN}")
    if np.any(parents[1:] < 0):
        k = int(np.flatnonzero(parents[1:] < 0)[0]) + 1
        raise doc.fail(f"skin joint {doc.node_name(nodes[k])!r} has no parent chain to the "
                       "rig's root")
    names = _unique_names(doc, nodes)
    local, world, base, from_ibm, node_world = _rest_pose(doc, nodes, parents, per_skin,
                                                          index)
    scene = doc.scene_nodes()

    rig = Rig(doc, np.array(nodes), names, parents, world, local, base,
              "inverse bind matrices" if from_ibm else "nodes", [names[j] for j in from_ibm],
              skins=[(s, np.array([index[n] for n in js]), ibm) for s, js, ibm in per_skin])
    rig.node_rest_world = node_world
    rig.between = _static_between(doc, nodes, parents)
    rig.primitives = _primitives(doc, per_skin, index, scene)
    if not humanoid:
        return rig
    from motionlap.toolkit.humanoid import body_frame, humanoid_map, rest_pose_kind

    P = rig.rest_positions()
    rig.humanoid = humanoid_map(names, parents, positions=P, vrm_bones=_vrm_bones(doc, index))
    legs = ("leftUpperLeg", "leftLowerLeg", "leftFoot", "rightUpperLeg", "rightLowerLeg",
            "rightFoot")
    missing = [b for b in legs if b not in rig.humanoid.bones]
    if require_legs and missing:
        raise doc.fail(f"no humanoid legs: cannot find {', '.join(missing)} among the "
                       f"{len(names)} joints (give a joint map: mapping=, --map)")
    try:
        rig.up, rig.forward, rig.left = body_frame(P, rig.humanoid)
    except MotionlapError as e:
        raise doc.fail(e.message) from None
    rig.pose_kind, rig.arm_angle = rest_pose_kind(P, rig.humanoid, rig.up)
    return rig


def _static_between(doc: GltfDocument, nodes: list[int], parents: np.ndarray) -> np.ndarray:
    """(J, 4, 4): the node-pose local transforms of the nodes between each joint's node and
    its parent joint's node, multiplied (the identity for the root, whose local transform is
    relative to ``base_world``, and where the parent joint is the node's parent)."""
    out = np.broadcast_to(np.eye(4), (len(nodes), 4, 4)).copy()
    for j in range(1, len(nodes)):
        parent_node = nodes[parents[j]]
        p = int(doc.parents[nodes[j]])
        while p >= 0 and p != parent_node:
            out[j] = doc.local_matrix(p) @ out[j]
            p = int(doc.parents[p])
    return out


def _joint_parent(doc: GltfDocument, n: int, index: dict[int, int]) -> int:
    """The rig joint nearest above node ``n`` (-1: none)."""
    p = int(doc.parents[n])
    while p >= 0 and p not in index:
        p = int(doc.parents[p])
    return index.get(p, -1)
