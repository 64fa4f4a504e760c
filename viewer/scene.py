"""What the viewer draws, as plain arrays, and the picking math (no Open3D here).

Colours follow the paper's figures: the original motion grey, the edited one
green, fixed control points blue, moving ones red; the selected vertex yellow.
"""
from __future__ import annotations

import numpy as np

ORIGINAL = np.array([0.55, 0.55, 0.55])
ORIGINAL_GHOST = np.array([0.78, 0.78, 0.78])
EDITED = np.array([0.10, 0.62, 0.25])
EDITED_GHOST = np.array([0.55, 0.82, 0.60])
TRAJECTORY = np.array([0.45, 0.70, 0.95])
FIXED = np.array([0.10, 0.25, 0.95])
MOVING = np.array([0.92, 0.10, 0.10])
SELECTED = np.array([1.00, 0.80, 0.00])


def skeleton_lines(positions: np.ndarray, bones: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Line segments of skeletons at several frames.

    Parameters
    ----------
    positions : (K, Jg, 3) float
        Graph vertices of K frames.
    bones : (E, 2) int
        Bone vertex pairs within a frame.

    Returns
    -------
    points : (K*Jg, 3) float
    lines : (K*E, 2) int
    """
    K, Jg = positions.shape[:2]
    lines = (np.arange(K)[:, None, None] * Jg + bones[None]).reshape(-1, 2)
    return positions.reshape(-1, 3), lines


def segment_transforms(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Transforms carrying the unit segment (0,0,0)-(0,0,1) onto segments a-b.

    Parameters
    ----------
    a, b : (E, 3) float

    Returns
    -------
    M : (E, 4, 4) float
        Column 2 is ``b - a`` (length included), columns 0, 1 a unit basis
        perpendicular to it, column 3 the translation ``a``.
    """
    d = b - a
    n = np.linalg.norm(d, axis=1, keepdims=True)
    z = d / np.where(n > 0, n, 1.0)
    helper = np.where(np.abs(z[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    x = np.cross(helper, z)
    x /= np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)
    y = np.cross(z, x)
    M = np.zeros((len(a), 4, 4))
    M[:, :3, 0], M[:, :3, 1], M[:, :3, 2], M[:, :3, 3] = x, y, d, a
    M[:, 3, 3] = 1.0
    return M


def trajectory_lines(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The temporal edges: each vertex's path over the frames.

    Parameters
    ----------
    positions : (F, Jg, 3) float

    Returns
    -------
    points : (F*Jg, 3) float
    lines : ((F-1)*Jg, 2) int
    """
    F, Jg = positions.shape[:2]
    a = (np.arange(F - 1)[:, None] * Jg + np.arange(Jg)[None]).reshape(-1)
    return positions.reshape(-1, 3), np.stack([a, a + Jg], axis=1)


def ghost_frames(first: int, last: int, every: int) -> np.ndarray:
    """Frames that get a ghost skeleton: every ``every`` frames, both ends included."""
    frames = np.arange(first, last + 1, max(int(every), 1))
    if frames[-1] != last:
        frames = np.append(frames, last)
    return frames


def project(points: np.ndarray, view: np.ndarray, projection: np.ndarray, width: float,
            height: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (origin top-left) and NDC depth of world points.

    Parameters
    ----------
    points : (n, 3) float
    view, projection : (4, 4) float
        Camera matrices (OpenGL conventions, column vectors).
    width, height : float
        Viewport size in pixels.

    Returns
    -------
    pixels : (n, 2) float
    ndc_z : (n,) float
        In [-1, 1] inside the view volume; points behind the camera get +inf.
    """
    h = np.concatenate([points, np.ones((len(points), 1))], axis=1) @ (projection @ view).T
    w = h[:, 3]
    ok = w > 1e-12
    ndc = h[:, :3] / np.where(ok, w, 1.0)[:, None]
    px = np.stack([(ndc[:, 0] + 1) * 0.5 * width, (1 - ndc[:, 1]) * 0.5 * height], axis=1)
    z = np.where(ok, ndc[:, 2], np.inf)
    return px, z


def unproject(pixel: tuple[float, float], ndc_z: float, view: np.ndarray, projection: np.ndarray,
              width: float, height: float) -> np.ndarray:
    """World point under ``pixel`` at NDC depth ``ndc_z`` (the inverse of :func:`project`)."""
    x = 2 * pixel[0] / width - 1
    y = 1 - 2 * pixel[1] / height
    h = np.linalg.inv(projection @ view) @ np.array([x, y, ndc_z, 1.0])
    return h[:3] / h[3]


def pick(pixels: np.ndarray, ndc_z: np.ndarray, click: tuple[float, float], radius: float,
         preferred: np.ndarray | None = None) -> int | None:
    """The point under a click: nearest on screen within ``radius`` pixels.

    Among points within the radius, ``preferred`` ones (the current frame's
    skeleton) win, then the nearest on screen, then the nearest in depth, so a
    click picks the drawn skeleton even through hundreds of ghost vertices.

    Parameters
    ----------
    pixels : (n, 2) float
    ndc_z : (n,) float
    click : (x, y)
    radius : float
    preferred : (n,) bool, optional

    Returns
    -------
    index or None
    """
    d = np.hypot(pixels[:, 0] - click[0], pixels[:, 1] - click[1])
    inside = np.flatnonzero((d <= radius) & np.isfinite(ndc_z) & (np.abs(ndc_z) <= 1))
    if not inside.size:
        return None
    pref = np.zeros(len(pixels), bool) if preferred is None else preferred
    # lexicographic: preferred first, then screen distance (1/4 pixel bins), then depth
    order = np.lexsort((ndc_z[inside], np.round(d[inside] * 4), ~pref[inside]))
    return int(inside[order[0]])
