"""A rigged glTF character for interactive use: a clip's joint positions in, vertices out.

The viewer (the layer above) shows the character of ``motionlap view CLIP
--character CHARACTER.glb`` while the clip is edited, the way
:class:`motionlap.skinning.live.LiveMesh` shows a bound OBJ: ``LiveRig(path,
clip_skeleton, motion).deform(P, frame=f)`` with ``P`` the (J, 3) joint
positions of one frame in the *clip's* joint order. The clip must be on the
character's joints (:func:`motionlap.skinning.rig_retarget.attach_motion`: a glTF
animation of that character, or a BVH written by ``motionlap retarget --to``).

From positions to the rig's joint transforms, as
:func:`motionlap.skinning.rig_retarget.rig_world_transforms` does for a whole Motion:
each clip joint's world rotation (relative to its rest) is fitted by
:func:`motionlap.toolkit.fitting.global_rotations`, the source clip's rotation at that
frame predicting it (so the twist of a limb and the joints with no bone below
them, a head or a hand, follow the clip), then turned onto the rig's rest
transform. Blend skinning uses the file's own weights (:meth:`Rig.deform`),
done for all primitives at once as one sparse product, with the normals
skinned alongside for shading.

The static part of the drawing (:meth:`LiveRig.parts`): triangles, texture
coordinates (glTF's convention, v down, ``KHR_texture_transform`` applied),
the decoded base-colour texture and factor of every primitive's material.
"""
from __future__ import annotations

import io
import os
import sys
from dataclasses import dataclass

import numpy as np

from motionlap.toolkit.errors import MissingDependency, MotionlapError, optional_import
from motionlap.toolkit.fitting import global_rotations, zero_offsets
from motionlap.toolkit.skeleton import (JOINT_CHANNELS, ROOT_CHANNELS, Motion, Skeleton,
                                        offsets_from_positions)

from .rig import Rig, load_rig
from .rig_retarget import RigDrive, SolveSkeleton, attach_motion


#: joint positions within this fraction of the clip's height of the source frame's are
#: that frame, unedited (its rotations are used as they are)
SAME_POSE = 1e-7


@dataclass
class RigPart:
    """What draws one primitive of the character, besides its vertices (made once).

    Attributes
    ----------
    primitive : int
        Index into :attr:`LiveRig.rig.primitives` (and into :meth:`LiveRig.deform`'s list).
    triangles : (m, 3) int32
    uv : (n, 2) float32 or None
        Texture coordinates as glTF has them (origin at the image's top-left,
        v down), ``KHR_texture_transform`` applied.
    image : (H, W, 3 or 4) uint8 or None
        The base-colour texture, rows from the top; None when the material
        has none or it could not be decoded.
    image_index : int or None
        The glTF image it came from (parts sharing one can share the upload).
    color : (4,) float
        ``baseColorFactor`` (linear RGBA; multiplies the texture).
    material : int or None
    """

    primitive: int
    triangles: np.ndarray
    uv: np.ndarray | None
    image: np.ndarray | None
    image_index: int | None
    color: np.ndarray
    material: int | None


def _sub_skeleton(skeleton: Skeleton, keep: np.ndarray) -> Skeleton:
    """The joints ``keep`` (sorted, the root among them) of ``skeleton``, each hung from its
    nearest kept ancestor, at the same rest positions."""
    rest = skeleton.rest_positions()
    new = {int(k): i for i, k in enumerate(keep)}
    parents = []
    for k in keep:
        p = int(skeleton.parents[k])
        while p >= 0 and p not in new:
            p = int(skeleton.parents[p])
        parents.append(new.get(p, -1))
    parents = np.array(parents, dtype=np.int64)
    offsets = offsets_from_positions(rest[keep], parents)
    end = skeleton.end_site[keep]
    channels = [ROOT_CHANNELS if p < 0 else (() if e else JOINT_CHANNELS)
                for p, e in zip(parents, end)]
    return Skeleton([skeleton.names[k] for k in keep], parents, offsets, channels, end)


def attach_clip(rig: Rig, skeleton: Skeleton) -> tuple[SolveSkeleton, np.ndarray, list[str]]:
    """How a clip on the rig's joints drives it, extra clip joints left out.

    :func:`~motionlap.skinning.rig_retarget.attach_motion` wants every joint of the clip
    in the rig; a glTF animation file may carry a few more than the character
    it animates (KayKit's ``handslot.l/r`` prop slots). Those are left out
    (they move nothing of the character) when the rest match without them.

    Returns
    -------
    solve : SolveSkeleton
    rig_joint : (J,) int
        Rig joint of every clip joint, -1 for those left out.
    ignored : list of str
        Their names.

    Raises
    ------
    MotionlapError
        The clip is not on the character's joints (attach_motion's error).
    """
    try:
        solve = attach_motion(rig, skeleton)
        return solve, np.asarray(solve.rig_joints, dtype=np.int64), []
    except MotionlapError as first:
        names = set(rig.names) | {n.replace(" ", "_") for n in rig.names}
        keep = np.array([k for k, n in enumerate(skeleton.names) if n in names], dtype=np.int64)
        if len(keep) < 3 or len(keep) == skeleton.num_joints or keep[0] != 0:
            raise first from None
        solve = attach_motion(rig, _sub_skeleton(skeleton, keep))
        rig_joint = np.full(skeleton.num_joints, -1, dtype=np.int64)
        rig_joint[keep] = solve.rig_joints
        return solve, rig_joint, [n for k, n in enumerate(skeleton.names) if rig_joint[k] < 0]


def _texture_transform(uv: np.ndarray, info: dict) -> np.ndarray:
    """``KHR_texture_transform`` of a texture reference applied to (n, 2) coordinates."""
    t = (info.get("extensions") or {}).get("KHR_texture_transform")
    if not isinstance(t, dict):
        return uv
    offset = np.asarray(t.get("offset", (0.0, 0.0)), dtype=np.float64)
    scale = np.asarray(t.get("scale", (1.0, 1.0)), dtype=np.float64)
    r = float(t.get("rotation", 0.0))
    c, s = np.cos(r), np.sin(r)
    # the extension's matrix: translation * rotation * scale, rotation counter-clockwise in uv
    M = np.array([[c, s], [-s, c]]) * scale[None, :]
    return uv @ M.T + offset


def _load(path: str) -> Rig:
    """The rig, legs or not; its up vector from the human bones when they are found."""
    try:
        return load_rig(path, require_legs=False)
    except MotionlapError:
        # no human bones to find the body's frame from: only attach_motion's tolerance
        # (a fraction of the height) needs it, and glTF is Y up
        rig = load_rig(path, require_legs=False, humanoid=False)
        rig.up = np.array([0.0, 1.0, 0.0])
        return rig


class LiveRig:
    """A rigged character driven by a clip on its joints (see the module docstring).

    Parameters
    ----------
    character_path : str or PathLike
        ``.glb``, ``.gltf`` or ``.vrm`` with a skin.
    clip_skeleton : Skeleton
        Skeleton of the positions given to :meth:`deform`: the character's
        joints (any order; joints the character lacks are left out).
    motion : Motion, optional
        The clip the positions are edited from, on ``clip_skeleton``: its
        rotations at the frame drawn predict the fitted ones (the twist, and
        the joints with no bone below them). Without it the prediction is
        the rest pose.
    decode : callable, optional
        ``decode(data: bytes, mime: str) -> (H, W, C) uint8 array or None``,
        tried for a texture Pillow cannot read (or without Pillow).
    quiet : bool
        Say nothing on stderr (a texture that cannot be decoded, clip joints
        left out).

    Attributes
    ----------
    rig : Rig
    solve : SolveSkeleton
    ignored : list of str
        Clip joints the character does not have.

    Raises
    ------
    MotionlapError
        The clip is not on the character's joints, or the file is not a rig.
    """

    def __init__(self, character_path, clip_skeleton: Skeleton, motion: Motion | None = None,
                 decode=None, quiet: bool = False):
        self.path = os.fspath(character_path)
        self.rig = _load(self.path)
        self.skeleton = clip_skeleton
        self.solve, self._rig_joint, self.ignored = attach_clip(self.rig, clip_skeleton)
        self.decode = decode
        self.quiet = quiet
        # an End Site the character lacks (a retargeted BVH's toe tip) is not worth a word
        told = [n for k, n in enumerate(clip_skeleton.names)
                if self._rig_joint[k] < 0 and not clip_skeleton.end_site[k]]
        if told and not quiet:
            print(f"motionlap: note: the character has no joints {', '.join(told[:6])}"
                  f"{'...' if len(told) > 6 else ''} of the clip: they move nothing",
                  file=sys.stderr)
        self._source = None
        if motion is not None:
            if motion.skeleton.names != clip_skeleton.names:
                raise ValueError("motion must be on clip_skeleton")
            Rg, Pg = motion.global_transforms()
            self._source = (motion.rotations, Rg, Pg)
            # a joint with position channels may move off its parent: as motion_from_positions
            self._zero = zero_offsets(clip_skeleton, motion.translations)
        else:
            self._zero = zero_offsets(clip_skeleton)
        self._rest_clip = clip_skeleton.rest_positions()
        self._height = max(clip_skeleton.height(), 1e-12)
        self._prepare_joints()
        self._prepare_skinning()
        self._parts = None

    @property
    def forward(self) -> np.ndarray | None:
        """The way the character faces at rest, in the clip's frame: (3,) float, or None
        when its human bones were not found."""
        if self.rig.forward is None:
            return None
        return np.asarray(self.solve.turn, dtype=np.float64) @ self.rig.forward

    # ------------------------------------------------------------ joints
    def _prepare_joints(self):
        """Which clip joint sets each rig joint, and how the others follow (precomputed)."""
        self._drive = RigDrive(self.rig, self._rig_joint, self.skeleton.end_site,
                               self.solve.turn)

    def rotations(self, positions: np.ndarray, frame: int | None = None) -> np.ndarray:
        """World rotations of the clip's joints (relative to rest) that carry its bones onto
        ``positions``.

        Parameters
        ----------
        positions : (J, 3) float
            One frame, the clip's joint order.
        frame : int, optional
            The frame of the source motion (given at construction) whose
            rotations predict the fit; default (or without a motion) the rest pose.

        Returns
        -------
        (J, 3, 3) float
        """
        P = np.asarray(positions, dtype=np.float64)[None]
        J = self.skeleton.num_joints
        if self._source is not None and frame is not None:
            local, Rg, Pg = self._source
            f = int(frame)
            if np.abs(P[0] - Pg[f]).max(initial=0.0) <= SAME_POSE * self._height:
                # a frame the edit leaves alone (most of them; the solver gives it back to
                # ~1e-12): the fit would return these rotations
                return Rg[f]
            return global_rotations(self.skeleton, P, local[f:f + 1], Rg[f:f + 1],
                                    Pg[f:f + 1], self._zero)[0]
        eye = np.broadcast_to(np.eye(3), (1, J, 3, 3))
        return global_rotations(self.skeleton, P, eye, eye, self._rest_clip[None], self._zero)[0]

    def world_transforms(self, positions: np.ndarray, rotations: np.ndarray | None = None,
                         frame: int | None = None) -> np.ndarray:
        """World transforms of every rig joint for one frame of the clip.

        Parameters
        ----------
        positions : (J, 3) float
            The clip's joint positions (its frame, Y up as the viewer's).
        rotations : (J, 3, 3) float, optional
            The clip's joint world rotations relative to rest
            (:meth:`Motion.global_transforms`); default :meth:`rotations`.
        frame : int, optional
            Passed to :meth:`rotations`.

        Returns
        -------
        (J_rig, 4, 4) float
            As :func:`motionlap.skinning.rig_retarget.rig_world_transforms` gives for one
            frame (a clip joint's rotation on its rest, the other joints
            carried by the nearest clip joint above them).
        """
        P = np.asarray(positions, dtype=np.float64)
        G = self.rotations(P, frame) if rotations is None else np.asarray(rotations, np.float64)
        return self._drive.world(G, P)

    # --------------------------------------------------------- skinning
    def _prepare_skinning(self):
        """One sparse matrix of every vertex's influences over (skin, joint) matrices.

        A vertex of skin ``s`` weighs the matrices ``world[j] @ IBM_s[j]`` of
        its joints; a rigid primitive one matrix of its own. Every matrix of a
        frame is stacked as a row of 12 numbers (3x4), so the blended matrix
        of every vertex is one sparse product.
        """
        from scipy.sparse import csr_matrix

        rig = self.rig
        J = rig.num_joints
        skins = sorted({p.skin for p in rig.primitives if p.skin >= 0})
        self._skin_row = {s: k * J for k, s in enumerate(skins)}
        self._ibm = np.broadcast_to(np.eye(4), (len(skins), J, 4, 4)).copy()
        for s, joints, ibm in rig.skins:
            if s in self._skin_row:
                self._ibm[skins.index(s), joints] = ibm
        rigid = [i for i, p in enumerate(rig.primitives) if p.skin < 0]
        self._rigid = rigid
        nodes = rig.doc.world_matrices() if rigid else None
        self._rigid_joint, self._rigid_right = [], []
        for i in rigid:
            prim = rig.primitives[i]
            j = int(prim.joints[0, 0]) if prim.joints is not None else -1
            # as Rig._rigid_matrix: world(t) inverse(node-pose world of the joint) node's world
            right = nodes[prim.node] if j < 0 else \
                np.linalg.solve(rig.node_rest_world[j], nodes[prim.node])
            self._rigid_joint.append(j)
            self._rigid_right.append(right)
        rows, cols, vals, starts = [], [], [], [0]
        n = 0
        for i, prim in enumerate(rig.primitives):
            count = len(prim.positions)
            if prim.skin >= 0:
                k = prim.joints.shape[1]
                rows.append(np.repeat(np.arange(n, n + count), k))
                cols.append((self._skin_row[prim.skin] + prim.joints).reshape(-1))
                vals.append(prim.weights.reshape(-1))
            else:
                rows.append(np.arange(n, n + count))
                cols.append(np.full(count, len(skins) * J + rigid.index(i)))
                vals.append(np.ones(count))
            n += count
            starts.append(n)
        width = len(skins) * J + len(rigid)
        # float32 from here on: what the screen gets, and half the memory traffic of a frame
        self._blend = csr_matrix((np.concatenate(vals).astype(np.float32) if vals else
                                  np.zeros(0, np.float32),
                                  (np.concatenate(rows) if rows else np.zeros(0, int),
                                   np.concatenate(cols) if cols else np.zeros(0, int))),
                                 shape=(n, width))
        self._starts = starts
        rest = np.concatenate([p.positions for p in rig.primitives]) if n else np.zeros((0, 3))
        # homogeneous: a blended 3x4 matrix times (x, y, z, 1) in one product
        self._rest = np.concatenate([rest, np.ones((len(rest), 1))], axis=1).astype(np.float32)
        normals = [self._normals_of(i) for i in range(len(rig.primitives))]
        self._rest_normals = (np.concatenate(normals) if n else np.zeros((0, 3))) \
            .astype(np.float32)

    def _normals_of(self, i: int) -> np.ndarray:
        """Unit normals (n, 3) of primitive ``i`` in its own space: the file's, else from
        its triangles (area-weighted)."""
        rig = self.rig
        prim = rig.primitives[i]
        gltf = rig.doc.json["meshes"][prim.mesh]["primitives"][prim.primitive]
        attrs = gltf.get("attributes") or {}
        N = None
        try:
            if "KHR_draco_mesh_compression" in (gltf.get("extensions") or {}):
                N = rig.doc.draco_attributes(gltf, f"meshes[{prim.mesh}]").get("NORMAL")
            elif "NORMAL" in attrs:
                N = rig.doc.accessor(attrs["NORMAL"])
        except MotionlapError:
            N = None      # shading only: the triangles give normals as well
        if N is not None:
            N = np.asarray(N, dtype=np.float64)
            if N.shape != prim.positions.shape or not np.all(np.isfinite(N)):
                N = None
        if N is None:
            N = vertex_normals(prim.positions, prim.triangles)
        return N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-12)

    def _blended(self, world: np.ndarray) -> np.ndarray:
        """Every vertex's blended transform for joint world transforms: (N, 3, 4) float32."""
        M = (world[None] @ self._ibm)[:, :, :3, :].reshape(-1, 12)
        if self._rigid:
            R = []
            for j, right in zip(self._rigid_joint, self._rigid_right):
                R.append(right if j < 0 else world[j] @ right)
            M = np.concatenate([M, np.stack(R)[:, :3, :].reshape(-1, 12)])
        return np.asarray(self._blend @ M.astype(np.float32)).reshape(-1, 3, 4)

    def deform_world(self, world: np.ndarray, normals: bool = False):
        """Vertices of every primitive for rig joint world transforms (J_rig, 4, 4).

        Returns
        -------
        list of (n, 3) float32
            One per primitive, as :meth:`Rig.deform` gives (to float32 precision).
        normals : list of (n, 3) float32
            Unit normals posed the same way (only with ``normals=True``).
        """
        B = self._blended(np.asarray(world, dtype=np.float64))
        V = np.einsum("nab,nb->na", B, self._rest)
        split = self._starts[1:-1]
        verts = np.split(V, split)
        if not normals:
            return verts
        # the blended linear part carries normals too (its inverse transpose would be exact
        # under non-uniform scale; rigs scale uniformly, if at all, and this is for shading)
        N = np.einsum("nab,nb->na", B[:, :, :3], self._rest_normals)
        N /= np.sqrt(np.maximum(np.einsum("na,na->n", N, N), 1e-24))[:, None]
        return verts, np.split(N, split)

    def deform(self, positions: np.ndarray, rotations: np.ndarray | None = None,
               frame: int | None = None, normals: bool = False):
        """Vertices of every primitive for one frame of the clip.

        Parameters
        ----------
        positions : (J, 3) float
            Joint positions in the clip's order.
        rotations : (J, 3, 3) float, optional
            The joints' world rotations relative to rest, if known; default fitted
            (:meth:`rotations`, predicted by the source motion's ``frame``).
        frame : int, optional
        normals : bool
            Also return the posed unit normals.

        Returns
        -------
        list of (n, 3) float32
            One per primitive of :attr:`rig` (``rig.primitives``).
        normals : list of (n, 3) float32
            With ``normals=True``.
        """
        return self.deform_world(self.world_transforms(positions, rotations, frame), normals)

    # ---------------------------------------------------------- drawing
    def parts(self) -> list[RigPart]:
        """What draws each primitive besides its vertices (decoded once, then kept)."""
        if self._parts is None:
            images: dict[int, np.ndarray | None] = {}
            self._parts = [self._part(i, images) for i in range(len(self.rig.primitives))]
        return self._parts

    def _part(self, i: int, images: dict) -> RigPart:
        prim = self.rig.primitives[i]
        doc = self.rig.doc
        materials = doc.json.get("materials") or []
        mat = materials[prim.material] if prim.material is not None and \
            0 <= prim.material < len(materials) and isinstance(materials[prim.material], dict) \
            else {}
        pbr = mat.get("pbrMetallicRoughness") or {}
        color = np.ones(4)
        factor = pbr.get("baseColorFactor")
        if isinstance(factor, list) and len(factor) == 4:
            color = np.clip(np.asarray(factor, dtype=np.float64), 0.0, 1.0)
        info = pbr.get("baseColorTexture")
        uv = image = index = None
        if isinstance(info, dict) and prim.uv is not None:
            index = self._image_index(info)
            if index is not None:
                if index not in images:
                    images[index] = self._decode_image(index, mat.get("name") or
                                                       f"materials[{prim.material}]")
                image = images[index]
            if image is not None:
                if int(info.get("texCoord", 0)) != 0:
                    self._say(f"{mat.get('name')!r} is textured through TEXCOORD_"
                              f"{info.get('texCoord')}, which is not read: TEXCOORD_0 instead")
                uv = _texture_transform(prim.uv, info).astype(np.float32)
        return RigPart(i, np.ascontiguousarray(prim.triangles, dtype=np.int32), uv, image,
                       index if image is not None else None, color, prim.material)

    def _image_index(self, info: dict) -> int | None:
        """The image a texture reference shows (``EXT_texture_webp``'s source first)."""
        textures = self.rig.doc.json.get("textures") or []
        t = info.get("index")
        if not isinstance(t, int) or not 0 <= t < len(textures):
            return None
        tex = textures[t] if isinstance(textures[t], dict) else {}
        ext = tex.get("extensions") or {}
        for name in ("EXT_texture_webp", "EXT_texture_avif", "KHR_texture_basisu"):
            if isinstance(ext.get(name), dict) and isinstance(ext[name].get("source"), int):
                return ext[name]["source"]
        source = tex.get("source")
        return source if isinstance(source, int) else None

    def _decode_image(self, i: int, material: str) -> np.ndarray | None:
        """``images[i]`` as (H, W, 3 or 4) uint8, or None (said once on stderr)."""
        try:
            data, mime = self.rig.doc.image_bytes(i)
        except MotionlapError as e:
            self._say(f"the texture of {material!r} cannot be read ({e.message}): its base "
                      "colour instead")
            return None
        try:
            Image = optional_import("PIL.Image", "decoding textures")
        except MissingDependency as e:
            Image, why = None, e.message
        if Image is not None:
            try:
                with Image.open(io.BytesIO(data)) as im:
                    im = im.convert("RGBA" if "A" in im.getbands() else "RGB")
                    return np.asarray(im, dtype=np.uint8).copy()
            except Exception as e:  # noqa: BLE001 - any decoder failure: the base colour
                why = f"Pillow cannot decode it ({type(e).__name__}: {e})"
        if self.decode is not None:
            try:
                out = self.decode(data, mime)
            except Exception:  # noqa: BLE001 - same
                out = None
            if out is not None:
                return np.asarray(out, dtype=np.uint8)
        self._say(f"the texture of {material!r} ({mime or 'unknown type'}) is not shown: {why}; "
                  "its base colour instead")
        return None

    def _say(self, message: str) -> None:
        if not self.quiet:
            print(f"motionlap: {self.path}: {message}", file=sys.stderr)


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (not normalised): (n, 3) float.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
    """
    V = np.asarray(vertices, dtype=np.float64)
    T = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    face = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    N = np.zeros_like(V)
    for c in range(3):
        for k in range(3):
            N[:, k] += np.bincount(T[:, c], weights=face[:, k], minlength=len(V))
    return N
