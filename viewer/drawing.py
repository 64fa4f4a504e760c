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
