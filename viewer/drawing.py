"""Open3D objects for the arrays of :mod:`motionlap.viewer.scene`: line sets, point clouds,
materials.

One spelling for the window (:mod:`motionlap.viewer.app`) and the offscreen renderer
(:mod:`motionlap.viewer.render`). ``o3d`` is the module
:func:`motionlap.viewer._open3d.import_open3d` returned: Open3D is imported only when
something is drawn.
"""
from __future__ import annotations

import numpy as np


def line_set(o3d, points, lines, color):
    """A LineSet of ``points`` (n, 3) joined by ``lines`` (m, 2), one colour."""
    ls = o3d.geometry.LineSet(o3d.utility.Vector3dVector(points),
                              o3d.utility.Vector2iVector(np.asarray(lines, dtype=np.int32)))
    ls.paint_uniform_color(color)
    return ls


def point_cloud(o3d, points, colors):
    """A PointCloud of ``points`` (n, 3), coloured by ``colors`` ((3,) or (n, 3))."""
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, float)))
    pc.colors = o3d.utility.Vector3dVector(np.array(np.broadcast_to(colors, (len(points), 3))))
    return pc


def line_material(rendering, width: float):
    """Unlit lines ``width`` pixels wide."""
    m = rendering.MaterialRecord()
    m.shader = "unlitLine"
    m.line_width = width
    return m


def unlit_material(rendering, point_size: float):
    """Unlit points (and surfaces) in their vertex colours, points ``point_size`` pixels."""
    m = rendering.MaterialRecord()
    m.shader = "defaultUnlit"
    m.point_size = point_size
    return m


def fast_view(scene, rendering) -> None:
    """Only the passes unlit lines, points and vertex colours need, on an ``Open3DScene``.

    A software rasteriser pays per pixel for every pass: with Filament's
    defaults (MSAA, FXAA, SSAO, shadow maps, post-processing, the sun and the
    indirect light) a 640x360 frame of a character took 1.0 s through
    llvmpipe, without them 0.06 s; the window presented under 1 frame/s at
    1280x800, without them about 8 (Vulkan) and 13 (OpenGL), counted by Mesa
    (``motionlap bench --viewer``). Everything is drawn unlit (meshes are
    shaded per vertex, :func:`motionlap.viewer.scene.headlight_colors`), so
    no lights.
    """
    view = scene.view
    view.set_post_processing(False)
    view.set_antialiasing(False)
    view.set_ambient_occlusion(False)
    view.set_shadowing(False, rendering.View.ShadowType.PCF)
    scene.scene.enable_sun_light(False)
    scene.scene.enable_indirect_light(False)


def ground_plane(o3d, vertices, ground: float | None, body_height: float):
    """A solid checkered ground (two tones of the grid's cells, a TriangleMesh) under a chunk's
    vertices (n, 3) at height ``ground``; None without one. It shades the ground a
    character stands on (and casts nothing: the picture stays unlit)."""
    from . import scene as sc

    if ground is None or not len(vertices):
        return None
    V, F, C = sc.checker_plane(vertices, float(ground), GROUND_SPACING * body_height,
                               GROUND_MARGIN * body_height)
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(V), o3d.utility.Vector3iVector(F))
    m.vertex_colors = o3d.utility.Vector3dVector(C)
    return m


def sphere_mesh(o3d, center, radius: float, color, resolution: int = 12):
    """A solid sphere (TriangleMesh) in ``color``, shaded per vertex by a light from above.

    Drawn unlit (no light passes for a software renderer to pay), the
    shading baked into the vertex colours keeps it reading as a ball.
    """
    from .scene import UP

    m = o3d.geometry.TriangleMesh.create_sphere(radius=float(radius), resolution=resolution)
    m.compute_vertex_normals()
    n = np.asarray(m.vertex_normals)
    light = 0.55 + 0.45 * np.clip(n @ UP, 0.0, 1.0)
    m.vertex_colors = o3d.utility.Vector3dVector(np.clip(light[:, None] * color, 0.0, 1.0))
    m.translate(np.asarray(center, dtype=np.float64))
    return m


def object_geometries(o3d, shape, marker_radius: float) -> list[tuple[str, object, str]]:
    """What draws one object of the world (:mod:`motionlap.toolkit.environment`).

    A point is a small solid sphere of ``marker_radius``; a box its 12 edges;
    a sphere a globe wireframe (see-through: the body it keeps away stays
    visible inside). No translucent faces: Filament's transparent unlit
    material crashes the offscreen renderer on lavapipe (Open3D 0.20).

    Returns
    -------
    list of (suffix, geometry, kind)
        ``kind`` is ``"edges"`` (a LineSet) or ``"solid"`` (a TriangleMesh).
    """
    from motionlap.toolkit.environment import Box, Point, Sphere

    from . import scene as sc

    if isinstance(shape, Point):
        return [("point", sphere_mesh(o3d, shape.point, marker_radius, sc.OBJECT), "solid")]
    if isinstance(shape, Box):
        return [("edges", line_set(o3d, *sc.box_lines(shape.low, shape.high), sc.OBJECT),
                 "edges")]
    if isinstance(shape, Sphere):
        return [("edges", line_set(o3d, *sc.sphere_lines(shape.center, shape.radius), sc.OBJECT),
                 "edges")]
    raise TypeError(f"not an object of the world: {shape!r}")


#: Ground cells and how far the grid reaches past the chunk, in body heights.
GROUND_SPACING, GROUND_MARGIN = 0.25, 0.5
#: The radius of a point object's sphere, in body heights.
POINT_RADIUS = 0.015


def ground_set(o3d, vertices, ground: float | None, body_height: float):
    """The ground grid under a chunk's vertices (n, 3) at height ``ground``; None without one."""
    from . import scene as sc

    if ground is None or not len(vertices):
        return None
    points, lines = sc.ground_grid(vertices, float(ground), GROUND_SPACING * body_height,
                                   GROUND_MARGIN * body_height)
    return line_set(o3d, points, lines, sc.GROUND)


#: Contact markers keep this far from a control point (body heights), so it stays in view.
CONTROL_CLEARANCE = 0.02


def contact_clouds(o3d, vertices, contacts, planted, joint_vertex, chunk, controls=None,
                   body_height: float = 0.0):
    """The chunk's contact frames on the foot trajectories: (contacts, kept) point clouds.

    Parameters
    ----------
    vertices : (F, Jg, 3) float
        The whole clip's (edited) graph vertices.
    contacts : motionlap.toolkit.contacts.Contacts or None
    planted : list of PlantedRun
        The runs the edit holds (``EditOutcome.planted``): drawn
        :data:`~motionlap.viewer.scene.KEPT`.
    joint_vertex : (J,) int
        Graph vertex of each joint.
    chunk : (int, int)
    controls : (c, 3) float, optional
        The control points: no marker within :data:`CONTROL_CLEARANCE` body heights
        hides them (:func:`motionlap.viewer.scene.contact_markers`).
    body_height : float

    Returns
    -------
    (PointCloud or None, PointCloud or None)
        The contact frames not held (:data:`~motionlap.viewer.scene.CONTACT`), the held ones.
    """
    from . import scene as sc

    if contacts is None or not len(contacts.joints):
        return None, None
    a, b = chunk
    held = sc.planted_mask(contacts.joints, planted, a, b)
    points, kept = sc.contact_markers(vertices[a:b + 1], contacts.mask[a:b + 1],
                                      np.asarray(joint_vertex)[contacts.joints], held, controls,
                                      CONTROL_CLEARANCE * body_height)
    return (point_cloud(o3d, points[~kept], sc.CONTACT) if (~kept).any() else None,
            point_cloud(o3d, points[kept], sc.KEPT) if kept.any() else None)


def world_objects(o3d, objects: dict, body_height: float) -> list[tuple[str, object, str]]:
    """Every object of an edit (``EditSpec.objects``): ``(name, geometry, kind)``
    (:func:`object_geometries`), names ``object/NAME/PART``."""
    out = []
    for name, shape in objects.items():
        for part, geometry, kind in object_geometries(o3d, shape, POINT_RADIUS * body_height):
            out.append((f"object/{name}/{part}", geometry, kind))
    return out


# ------------------------------------------------------------- a rigged character
def character_groups(parts) -> list[list[int]]:
    """Parts of a character (:class:`motionlap.skinning.rig_live.RigPart`) drawn as one
    geometry each group: those of one material (the same texture and colour).

    Fewer geometries are fewer uploads a frame (a VALID avatar's 8 primitives
    have 2 materials).

    Returns
    -------
    list of list of int
        Indices into ``parts``, groups in the order of their first part.
    """
    groups: dict = {}
    for k, p in enumerate(parts):
        # a part whose texture could not be shown is drawn apart, in its colour only
        key = ("material", p.material, p.image_index) if p.material is not None \
            else ("none", k)
        groups.setdefault(key, []).append(k)
    return list(groups.values())


def open3d_uv(uv: np.ndarray) -> np.ndarray:
    """glTF texture coordinates (origin at the image's top-left, v down) as Open3D samples
    them (v up from the image's bottom row): (n, 2) float32."""
    out = np.array(uv, dtype=np.float32)
    out[:, 1] = 1.0 - out[:, 1]
    return out


def srgb(linear: np.ndarray) -> np.ndarray:
    """Linear colour values (glTF's ``baseColorFactor``) to sRGB ones (vertex colours)."""
    c = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def textured_mesh(o3d, vertices, triangles, colors, uv=None):
    """A tensor TriangleMesh (float32) whose vertex buffers :meth:`update_vertices` rewrites.

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (m, 3) int
    colors : (n, 3) float
        Multiply the texture (shading, :func:`motionlap.viewer.scene.headlight_colors`).
    uv : (n, 2) float, optional
        Open3D's convention (:func:`open3d_uv`).
    """
    core = o3d.core
    m = o3d.t.geometry.TriangleMesh()
    m.vertex.positions = core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32))
    m.vertex.colors = core.Tensor(np.ascontiguousarray(colors, dtype=np.float32))
    if uv is not None:
        m.vertex.texture_uvs = core.Tensor(np.ascontiguousarray(uv, dtype=np.float32))
    m.triangle.indices = core.Tensor(np.ascontiguousarray(triangles, dtype=np.int32))
    return m


def vertex_update(o3d, vertices, colors):
    """What :meth:`rendering.Scene.update_geometry` takes to move a mesh's vertices and
    recolour them (its vertex count unchanged): a tensor PointCloud, float32."""
    core = o3d.core
    pc = o3d.t.geometry.PointCloud(core.Tensor(np.ascontiguousarray(vertices, dtype=np.float32)))
    pc.point.colors = core.Tensor(np.ascontiguousarray(colors, dtype=np.float32))
    return pc


def texture_material(o3d, rendering, image=None):
    """Unlit, in the vertex colours times the texture ``image`` ((H, W, 3 or 4) uint8, rows
    from the top; its alpha is not used: Filament's transparent materials crash the offscreen
    renderer on lavapipe)."""
    m = rendering.MaterialRecord()
    m.shader = "defaultUnlit"
    if image is not None:
        m.albedo_img = o3d.geometry.Image(np.ascontiguousarray(image[..., :3], dtype=np.uint8))
    return m


def decode_image(data: bytes, mime: str):
    """PNG or JPEG bytes as (H, W, C) uint8 through Open3D's own readers, or None.

    The texture decoder of last resort (:class:`motionlap.skinning.rig_live.LiveRig` tries
    Pillow first): Open3D reads images from files only, so through a temporary one.
    """
    import os
    import tempfile

    suffix = {"image/png": ".png", "image/jpeg": ".jpg"}.get(mime)
    if suffix is None:
        return None
    try:
        import open3d as o3d
    except ImportError:
        return None
    fd, path = tempfile.mkstemp(suffix=suffix)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        img = np.asarray(o3d.io.read_image(path))
    finally:
        os.unlink(path)
    return img if img.ndim == 3 and img.size else None


#: how dark a character's sides turned from the headlight get (its texture's colours stay
#: readable there; a bare mesh's default, 0.3, is for one flat colour)
CHARACTER_AMBIENT = 0.45


def character_geometries(o3d, rendering, parts, verts, normals, view,
                         ambient: float = CHARACTER_AMBIENT):
    """The geometries of a rigged character posed by ``verts``, one per material.

    Unlit (no light passes for a software renderer to pay): the shading from
    the camera (:func:`motionlap.viewer.scene.headlight_colors`) is in the vertex
    colours, which the unlit material multiplies with the texture.

    Parameters
    ----------
    parts : list of motionlap.skinning.rig_live.RigPart
    verts, normals : list of (n, 3) float
        Per part (:meth:`motionlap.skinning.rig_live.LiveRig.deform` with ``normals=True``).
    view : (4, 4) float
        The camera's view matrix.

    Returns
    -------
    list of (name, TriangleMesh, MaterialRecord, group, tint)
        ``group`` (part indices) and ``tint`` ((3,) float) are what
        :func:`character_updates` needs to move them.
    """
    from . import scene as sc

    made = []
    for g, group in enumerate(character_groups(parts)):
        first = parts[group[0]]
        starts = np.cumsum([0] + [len(verts[k]) for k in group])
        T = np.concatenate([parts[k].triangles + starts[i] for i, k in enumerate(group)])
        V = np.concatenate([verts[k] for k in group])
        N = np.concatenate([normals[k] for k in group])
        textured = first.image is not None
        # the texture's colours times the base colour factor; without one, the factor
        tint = srgb(first.color[:3])
        uv = open3d_uv(np.concatenate([parts[k].uv for k in group])) if textured else None
        colors = sc.headlight_colors(N, view, tint, ambient)
        made.append((f"character/{g}", textured_mesh(o3d, V, T, colors, uv),
                     texture_material(o3d, rendering, first.image if textured else None),
                     group, tint))
    return made


def character_updates(o3d, drawn, verts, normals, view, ambient: float = CHARACTER_AMBIENT):
    """``[(name, PointCloud)]`` for ``Scene.update_geometry``: the geometries of
    :func:`character_geometries` (``drawn``: their ``(name, group, tint)``) moved to
    ``verts`` and shaded again."""
    from . import scene as sc

    out = []
    for name, group, tint in drawn:
        V = np.concatenate([verts[k] for k in group])
        N = np.concatenate([normals[k] for k in group])
        out.append((name, vertex_update(o3d, V, sc.headlight_colors(N, view, tint, ambient))))
    return out
