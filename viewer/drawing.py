"""Open3D objects for the arrays of :mod:`viewer.scene`: line sets, point clouds, materials.

One spelling for the window (:mod:`viewer.app`) and the offscreen renderer
(:mod:`viewer.render`). ``o3d`` is the module :func:`viewer._open3d.import_open3d`
returned: Open3D is imported only when something is drawn.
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
    """What draws one object of the world (:mod:`toolkit.environment`).

    A point is a small solid sphere of ``marker_radius``; a box its 12 edges;
    a sphere a globe wireframe (see-through: the body it keeps away stays
    visible inside). No translucent faces: Filament's transparent unlit
    material crashes the offscreen renderer on lavapipe (Open3D 0.20).

    Returns
    -------
    list of (suffix, geometry, kind)
        ``kind`` is ``"edges"`` (a LineSet) or ``"solid"`` (a TriangleMesh).
    """
    from toolkit.environment import Box, Point, Sphere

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
    contacts : toolkit.contacts.Contacts or None
    planted : list of PlantedRun
        The runs the edit holds (``EditOutcome.planted``): drawn :data:`~viewer.scene.KEPT`.
    joint_vertex : (J,) int
        Graph vertex of each joint.
    chunk : (int, int)
    controls : (c, 3) float, optional
        The control points: no marker within :data:`CONTROL_CLEARANCE` body heights
        hides them (:func:`viewer.scene.contact_markers`).
    body_height : float

    Returns
    -------
    (PointCloud or None, PointCloud or None)
        The contact frames not held (:data:`~viewer.scene.CONTACT`), the held ones.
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
