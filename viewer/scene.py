"""What the viewer draws, as plain arrays, and the picking math (no Open3D here).

Colours follow the paper's figures: the original motion grey, the edited one
green, fixed control points blue, moving ones red; the selected vertex yellow.
What the edit keeps besides: the feet's contact frames orange on their
trajectories, those the edit holds magenta; the ground a beige grid; the
world's objects teal; the root's ground track (the path a walk is bent onto)
dark orange, with its handles.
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
MESH = np.array([0.85, 0.72, 0.62])
CONTACT = np.array([0.98, 0.55, 0.05])
KEPT = np.array([0.80, 0.05, 0.75])
GROUND = np.array([0.80, 0.72, 0.55])
#: the two tones of a solid ground's cells
GROUND_TONES = np.array([[0.93, 0.91, 0.87], [0.86, 0.84, 0.79]])
OBJECT = np.array([0.00, 0.55, 0.60])
PATH = np.array([0.95, 0.45, 0.10])
UP = np.array([0.0, 1.0, 0.0])


def skeleton_lines(positions: np.ndarray, bones: np.ndarray,
                   draw: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Line segments of skeletons at several frames.

    Parameters
    ----------
    positions : (K, Jg, 3) float
        Graph vertices of K frames.
    bones : (E, 2) int
        Bone vertex pairs within a frame.
    draw : (K, Jg) bool, optional
        Only bones with at least one end among these vertices are drawn.

    Returns
    -------
    points : (K*Jg, 3) float
    lines : (n, 2) int
    """
    K, Jg = positions.shape[:2]
    lines = (np.arange(K)[:, None, None] * Jg + bones[None]).reshape(-1, 2)
    if draw is not None:
        flat = draw.reshape(-1)
        lines = lines[flat[lines[:, 0]] | flat[lines[:, 1]]]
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


def simplify_paths(paths: np.ndarray, tolerance: float) -> np.ndarray:
    """Samples to keep so each path, drawn through them, stays within ``tolerance``.

    Dyadic simplification: sample ``i`` at stride ``s`` (``i`` an odd multiple
    of ``s``) is dropped when every original sample between ``i - s`` and
    ``i + s`` lies within ``tolerance`` of that chord and both of its
    half-stride neighbours were dropped, so the chord between consecutive kept
    samples always covers the samples it replaces. Vectorised over paths;
    O(F log F). Drawing a 1,000-frame clip's trajectories at full rate is what
    a software renderer cannot afford; smooth paths lose most of their samples.

    Parameters
    ----------
    paths : (F, P, 3) float
        P paths of F samples each (the graph vertices over the frames).
    tolerance : float
        Largest distance (world units) from a dropped sample to the drawn chord.

    Returns
    -------
    keep : (F, P) bool
        Both ends are always kept.
    """
    F = paths.shape[0]
    # float32 is plenty for a sub-pixel drawing tolerance and halves the memory traffic
    P = np.ascontiguousarray(np.swapaxes(paths, 0, 1), dtype=np.float32)   # (P, F, 3)
    dropped = np.zeros(P.shape[:2], bool)
    s = 1
    while 2 * s <= F - 1:
        mid = np.arange(s, F - s, 2 * s)              # odd multiples of s with room both sides
        window = mid[:, None] + np.arange(-s, s + 1)[None]          # (m, 2s+1)
        d = P[:, window] - P[:, window[:, :1]]        # (P, m, 2s+1, 3) from the chord start
        chord = d[:, :, -1:]
        t = np.einsum("pmwk,pmwk->pmw", d, np.broadcast_to(chord, d.shape))
        # a floor float32 has (1e-300 is 0 there: a joint at rest gave 0/0)
        t /= np.maximum(np.einsum("pmwk,pmwk->pmw", chord, chord), 1e-30)
        np.clip(t, 0.0, 1.0, out=t)
        r = d - t[..., None] * chord
        ok = np.einsum("pmwk,pmwk->pmw", r, r).max(-1) <= tolerance * tolerance
        if s > 1:
            ok &= dropped[:, mid - s // 2] & dropped[:, mid + s // 2]
        dropped[:, mid] = ok
        s *= 2
    keep = ~dropped
    keep[:, 0] = keep[:, -1] = True
    return keep.T


def bounding_box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` (3,) of points (..., 3): per coordinate (a reduction over every axis but
    the last of three is several times slower in numpy)."""
    return (np.array([points[..., k].min() for k in range(3)]),
            np.array([points[..., k].max() for k in range(3)]))


def chord_deviation(paths: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """How far each path strays from the polyline through its kept samples.

    Parameters
    ----------
    paths : (F, P, 3) float
    keep : (F, P) bool
        Both ends kept.

    Returns
    -------
    (P,) float
        The largest distance of a sample from the chord between the kept
        samples around it.
    """
    F = paths.shape[0]
    frames = np.arange(F)[:, None]
    before = np.maximum.accumulate(np.where(keep, frames, 0), axis=0)
    after = np.minimum.accumulate(np.where(keep, frames, F - 1)[::-1], axis=0)[::-1]
    cols = np.arange(paths.shape[1])[None]
    a, b = paths[before, cols], paths[after, cols]
    chord, d = b - a, paths - a
    t = np.clip(np.einsum("fpk,fpk->fp", d, chord) /
                np.maximum(np.einsum("fpk,fpk->fp", chord, chord), 1e-300), 0.0, 1.0)
    r = d - t[..., None] * chord
    return np.sqrt(np.einsum("fpk,fpk->fp", r, r).max(axis=0))


class PathSimplifier:
    """:func:`simplify_paths` of paths that change a little at a time (a drag).

    The samples kept last time are kept while every path stays within
    ``slack`` times the tolerance of the polyline through them
    (:func:`chord_deviation`, one pass over the samples); only the paths that
    stray further are simplified again. :meth:`forget` makes the next call
    exact (the end of a drag).

    Parameters
    ----------
    tolerance : float
        World units, as :func:`simplify_paths` takes it.
    slack : float
        How far past the tolerance a path may stray before it is simplified again.
    """

    def __init__(self, tolerance: float, slack: float = 3.0):
        self.tolerance = float(tolerance)
        self.slack = float(slack)
        self._keep = None

    def forget(self) -> None:
        self._keep = None

    def __call__(self, paths: np.ndarray) -> np.ndarray:
        """``keep`` (F, P) bool of ``paths`` (F, P, 3)."""
        if self._keep is None or self._keep.shape != paths.shape[:2]:
            self._keep = simplify_paths(paths, self.tolerance)
            return self._keep
        stray = np.flatnonzero(chord_deviation(paths, self._keep) > self.slack * self.tolerance)
        if len(stray):
            self._keep[:, stray] = simplify_paths(paths[:, stray], self.tolerance)
        return self._keep


def trajectory_lines(positions: np.ndarray, keep: np.ndarray | None = None,
                     draw: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The temporal edges: each vertex's path over the frames.

    Parameters
    ----------
    positions : (F, Jg, 3) float
    keep : (F, Jg) bool, optional
        Samples the drawn path goes through (:func:`simplify_paths`); all by default.
    draw : (F, Jg) bool, optional
        Only segments spanning at least one of these samples are drawn.

    Returns
    -------
    points : (F*Jg, 3) float
    lines : (n, 2) int
        Indices into ``points`` (frame-major: sample ``f`` of vertex ``v`` is ``f*Jg + v``).
    """
    F, Jg = positions.shape[:2]
    keep = np.ones((F, Jg), bool) if keep is None else keep
    v, f = np.nonzero(keep.T)                          # vertex-major, frames ascending
    same = v[:-1] == v[1:]
    start, end, vert = f[:-1][same], f[1:][same], v[:-1][same]
    if draw is not None:
        # any drawn sample within [start, end]: prefix sums along the frames
        cs = np.concatenate([np.zeros((1, Jg), int), np.cumsum(draw, axis=0)])
        hit = cs[end + 1, vert] - cs[start, vert] > 0
        start, end, vert = start[hit], end[hit], vert[hit]
    return positions.reshape(-1, 3), np.stack([start * Jg + vert, end * Jg + vert], axis=1)


def headlight_colors(normals: np.ndarray, view: np.ndarray, color: np.ndarray = MESH,
                     ambient: float = 0.3) -> np.ndarray:
    """Per-vertex colours of a surface lit from the camera (a headlight, slightly above).

    Shading in numpy and drawing unlit costs a software renderer nothing per
    pixel beyond the colour, where a lit material adds its lighting passes;
    and a light that follows the camera never leaves the visible side dark.

    Parameters
    ----------
    normals : (n, 3) float
        Unit vertex normals.
    view : (4, 4) float
        The camera's view matrix (world to camera, OpenGL conventions).
    color : (3,) float
    ambient : float
        Brightness of faces turned away from the light.

    Returns
    -------
    colors : (n, 3) float in [0, 1]
    """
    # rows of the view rotation: the camera's right, up and back axes in world space
    towards = view[2, :3] + 0.5 * view[1, :3]
    towards = towards / np.linalg.norm(towards)
    lambert = np.clip(normals @ towards, 0.0, 1.0)
    return np.clip((ambient + (1 - ambient) * lambert)[:, None] * color, 0.0, 1.0)


def side_view(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Directions to look at a chunk from: where it walks, and its side.

    Parameters
    ----------
    vertices : (F, Jg, 3) float
        The chunk's graph vertices; vertex 0 (the root) gives the heading.

    Returns
    -------
    heading : (3,) float
        The root's horizontal displacement from the first frame to the last
        (not normalised).
    side : (3,) float
        ``UP x heading``, unit; +x when the root stays in place.
    """
    heading = vertices[-1, 0] - vertices[0, 0]
    heading[1] = 0
    n = np.linalg.norm(heading)
    side = np.cross(UP, heading / n) if n > 1e-9 else np.array([1.0, 0.0, 0.0])
    return heading, side


def ground_grid(points: np.ndarray, height: float, spacing: float, margin: float = 0.0,
                up: np.ndarray = UP) -> tuple[np.ndarray, np.ndarray]:
    """A square-celled grid on the ground plane, under the points' horizontal extent.

    The grid lines lie on multiples of ``spacing`` (in the plane's own
    coordinates), so a grid made again over a slightly different extent
    keeps its lines where they were.

    Parameters
    ----------
    points : (n, 3) float
        What the grid must reach under (the chunk's vertices).
    height : float
        The ground's height along ``up``.
    spacing : float
        Cell size, > 0.
    margin : float
        How far the grid reaches beyond the points.
    up : (3,) float
        Unit up vector.

    Returns
    -------
    vertices : (m, 3) float
    lines : (k, 2) int
    """
    u, v = _plane_basis(up)
    uv = np.stack([points @ u, points @ v], axis=1)
    lo = np.floor((uv.min(0) - margin) / spacing) * spacing
    hi = np.ceil((uv.max(0) + margin) / spacing) * spacing
    n = np.round((hi - lo) / spacing).astype(int) + 1
    us, vs = lo[0] + spacing * np.arange(n[0]), lo[1] + spacing * np.arange(n[1])
    ends = [(a, lo[1], a, hi[1]) for a in us] + [(lo[0], b, hi[0], b) for b in vs]
    ends = np.array(ends, dtype=np.float64).reshape(-1, 2)          # (2k, 2) in (u, v)
    vertices = ends[:, :1] * u + ends[:, 1:] * v + height * up
    return vertices, np.arange(len(vertices)).reshape(-1, 2)


def _plane_basis(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane normal to ``up`` (x and z for +Y)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    u = helper - (helper @ up) * up
    u /= np.linalg.norm(u)
    return u, np.cross(u, up)


def planted_mask(joints: np.ndarray, planted, first: int, last: int) -> np.ndarray:
    """Which contact frames of the foot joints an edit holds.

    Parameters
    ----------
    joints : (k,) int
        The foot joints (``Contacts.joints``).
    planted : list of PlantedRun
        ``EditOutcome.planted``: each has ``joint`` and ``held`` (frames).
    first, last : int
        The frames of the mask (inclusive).

    Returns
    -------
    held : (last - first + 1, k) bool
    """
    held = np.zeros((last - first + 1, len(joints)), dtype=bool)
    column = {int(j): i for i, j in enumerate(joints)}
    for run in planted:
        frames = np.asarray(run.held, dtype=np.int64)
        frames = frames[(frames >= first) & (frames <= last)]
        if int(run.joint) in column:
            held[frames - first, column[int(run.joint)]] = True
    return held


def contact_markers(vertices: np.ndarray, mask: np.ndarray, columns: np.ndarray,
                    held: np.ndarray | None = None, controls: np.ndarray | None = None,
                    clearance: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The contact frames of the foot joints, as points on their trajectories.

    Foot joints merged into one graph vertex (zero-length bones) give one
    marker, held when any of them is. A held foot stays in one place for
    many frames, so its markers pile up on one spot: where that spot is a
    control point's (a foot the user moved), they would hide it, and are
    left out within ``clearance`` of every control point.

    Parameters
    ----------
    vertices : (K, Jg, 3) float
        Graph vertices of K frames (the chunk).
    mask : (K, k) bool
        Contact frames of each foot joint over those frames.
    columns : (k,) int
        The graph vertex (within a frame) of each foot joint.
    held : (K, k) bool, optional
        Contact frames the edit holds (:func:`planted_mask`); none by default.
    controls : (c, 3) float, optional
        Control points drawn over the paths.
    clearance : float
        No marker closer than this to a control point.

    Returns
    -------
    points : (m, 3) float
    kept : (m,) bool
        Sorted by frame then vertex.
    """
    K, Jg = vertices.shape[:2]
    held = np.zeros_like(mask) if held is None else held
    on = np.zeros((K, Jg), dtype=bool)
    kept = np.zeros((K, Jg), dtype=bool)
    for i, v in enumerate(np.asarray(columns, dtype=np.int64)):
        on[:, v] |= mask[:, i]
        kept[:, v] |= mask[:, i] & held[:, i]
    f, v = np.nonzero(on)
    points, kept = vertices[f, v], kept[f, v]
    if controls is not None and len(controls) and len(points):
        near = np.linalg.norm(points[:, None] - np.asarray(controls)[None], axis=2).min(1)
        points, kept = points[near >= clearance], kept[near >= clearance]
    return points, kept


def box_lines(low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 12 edges of an axis-aligned box: corners (8, 3), edges (12, 2)."""
    bits = (np.arange(8)[:, None] >> np.arange(3)[None]) & 1          # corner i: bit k of axis k
    corners = np.where(bits == 1, high, low).astype(np.float64)
    edges = [(i, i | (1 << k)) for i in range(8) for k in range(3) if not i & (1 << k)]
    return corners, np.array(edges, dtype=np.int64)


def sphere_lines(center: np.ndarray, radius: float, meridians: int = 6, parallels: int = 5,
                 segments: int = 32) -> tuple[np.ndarray, np.ndarray]:
    """A globe wireframe of a sphere: meridians through the poles (+Y), and parallels.

    Parameters
    ----------
    center : (3,) float
    radius : float
    meridians, parallels : int
        Great circles through the poles, evenly turned about the up axis;
        circles of constant height (the equator among them when ``parallels``
        is odd).
    segments : int
        Chords per circle.

    Returns
    -------
    points : ((meridians + parallels) * segments, 3) float
    lines : ((meridians + parallels) * segments, 2) int
        Each circle closed.
    """
    t = 2 * np.pi * np.arange(segments) / segments
    circles = []
    for phi in np.pi * np.arange(meridians) / meridians:         # a full circle per angle
        circles.append(np.stack([np.cos(t) * np.cos(phi), np.sin(t), np.cos(t) * np.sin(phi)], 1))
    for lat in np.pi * (np.arange(parallels) + 1) / (parallels + 1) - np.pi / 2:
        circles.append(np.stack([np.cos(lat) * np.cos(t), np.full(segments, np.sin(lat)),
                                 np.cos(lat) * np.sin(t)], 1))
    points = np.asarray(center, dtype=np.float64) + radius * np.concatenate(circles)
    i = np.arange(segments)
    ring = np.stack([i, (i + 1) % segments], axis=1)
    lines = np.concatenate([k * segments + ring for k in range(len(circles))])
    return points, lines


def ghost_frames(first: int, last: int, every: int) -> np.ndarray:
    """Frames that get a ghost skeleton: every ``every`` frames, both ends included (none
    when ``every`` is 0)."""
    if every <= 0:
        return np.zeros(0, dtype=np.int64)
    frames = np.arange(first, last + 1, int(every))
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


#: Sizes a window or a render may have, in pixels: below, Filament aborts (a zero
#: width); above, a software renderer would take minutes a frame and gigabytes.
MIN_SIZE, MAX_SIZE = 16, 8192


#: Window sizes: what a GPU draws fluidly, and what a software rasteriser (llvmpipe,
#: lavapipe) presents at 30 frames/s or more on two cores. Measured (frames presented,
#: counted by Mesa; the bench's 1,000-frame chunk, every ghost and path; runs where
#: other processes took under 2% of the machine): 560x350 34.6 and 36.4, 640x400
#: 28.2-33.4 (median 31.9, two of seven runs under 30), 800x500 22-25, 1280x800 12-14.
GPU_WINDOW = (1280, 800)
SOFTWARE_WINDOW = (560, 350)


def window_size(software: bool, width: int | None = None, height: int | None = None
                ) -> tuple[int, int]:
    """The window's size: the one asked for, else the renderer's default.

    A software renderer is fragment-bound (its frame time grows with the
    pixels), so it gets :data:`SOFTWARE_WINDOW`; a GPU :data:`GPU_WINDOW`. When
    only one side is given, the other keeps the default's aspect.

    Parameters
    ----------
    software : bool
        The renderer rasterises on the CPU.
    width, height : int, optional

    Returns
    -------
    (width, height) : (int, int)
    """
    w0, h0 = SOFTWARE_WINDOW if software else GPU_WINDOW
    if width is None and height is None:
        return w0, h0
    if height is None:
        return width, max(MIN_SIZE, round(width * h0 / w0))
    if width is None:
        return max(MIN_SIZE, round(height * w0 / h0)), height
    return width, height


def renderer_text(name: str | None, software: bool, size: tuple[int, int], asked: bool) -> str:
    """The panel's line about the renderer and the window size it chose.

    ``"software renderer (llvmpipe): 560x350 for >= 30 frames/s"``; with a
    size asked for on a software renderer, that size and the fluid one.
    """
    short = (name or "unknown").split(" (")[0][:40]
    w, h = size
    if not software:
        return f"renderer {short}: {w}x{h}"
    sw, sh = SOFTWARE_WINDOW
    if asked and (w, h) != (sw, sh):
        return f"software renderer ({short}): {w}x{h} as asked;\n{sw}x{sh} plays at >= 30 frames/s"
    return f"software renderer ({short}):\n{w}x{h} for >= 30 frames/s"


def kept_text(outcome) -> str:
    """The panel's lines about what an edit kept (an
    :class:`motionlap.toolkit.edits.EditOutcome`)."""
    if outcome.contact_mode != "off":
        how = "kept" if outcome.contact_mode == "keep" else "carried"
        line = f"contacts {how}: {len(outcome.planted)} runs held"
    else:
        line = "contacts off"
    line += "\n" + ("no ground" if outcome.ground is None else f"ground at {outcome.ground:.3g}")
    kept = outcome.kept
    if kept is not None and not kept.converged:
        # the alternation stopped at its most iterations: say what is left unmet, if anything
        name, worst = max(kept.worst.items(), key=lambda kv: kv[1], default=("", 0.0))
        line += f"\n{kept.iterations} iterations (max)"
        if worst > 0:
            line += f", {name} off {worst:.2g}"
    elif kept is not None:
        line += f", {kept.iterations} iterations"
    return line


def check_size(width: int, height: int, what: str = "the picture") -> None:
    """Refuse a window or picture size Filament cannot draw, before it sees it."""
    from motionlap.toolkit.errors import MotionlapError

    for name, v in (("width (--width)", width), ("height (--height)", height)):
        if isinstance(v, bool) or not isinstance(v, int) or not MIN_SIZE <= v <= MAX_SIZE:
            raise MotionlapError(f"{name}: {what} must be {MIN_SIZE} to {MAX_SIZE} pixels, "
                                 f"found {v}")


def check_ghosts(every: int) -> None:
    """A ghost skeleton every ``every`` frames: a whole number >= 0 (0: none)."""
    from motionlap.toolkit.errors import MotionlapError

    if isinstance(every, bool) or not isinstance(every, int) or every < 0:
        raise MotionlapError(f"ghosts (--ghosts): expected a whole number of frames >= 0 "
                             f"(0: none), found {every}")


def arc_lengths(points: np.ndarray) -> np.ndarray:
    """Distance walked along a polyline at each of its points: (n,) float, from 0."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def path_handles(track: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``count`` handles spread evenly by arc length along a ground track, its ends included.

    Parameters
    ----------
    track : (n, 3) float
    count : int
        At least 2.

    Returns
    -------
    at : (count,) float
        Each handle's arc length along the track.
    points : (count, 3) float
        Where they are.
    """
    s = arc_lengths(track)
    at = np.linspace(0.0, s[-1], count)
    return at, np.stack([np.interp(at, s, track[:, i]) for i in range(3)], axis=1)


def moved_track(track: np.ndarray, at: np.ndarray, moves: np.ndarray) -> np.ndarray:
    """A ground track with its handles moved: each point moved by the moves of the handles
    on either side of it, blended by arc length with a smoothstep (``3t^2 - 2t^3``: the bent
    track has no corner at a handle, and a handle drags the track to its neighbours, no
    farther).

    Parameters
    ----------
    track : (n, 3) float
    at : (k,) float
        The handles' arc lengths (increasing, :func:`path_handles`).
    moves : (k, 3) float

    Returns
    -------
    (n, 3) float
    """
    s = arc_lengths(track)
    i = np.clip(np.searchsorted(at, s, side="right") - 1, 0, len(at) - 2)
    t = np.clip((s - at[i]) / np.maximum(at[i + 1] - at[i], 1e-300), 0.0, 1.0)
    w = (t * t * (3.0 - 2.0 * t))[:, None]
    return track + (1.0 - w) * moves[i] + w * moves[i + 1]


def ray_on_plane(pixel: tuple[float, float], view: np.ndarray, projection: np.ndarray,
                 width: float, height: float, normal: np.ndarray, offset: float
                 ) -> np.ndarray | None:
    """Where the ray under ``pixel`` meets the plane ``x @ normal == offset`` (None when it
    runs along the plane or meets it behind the camera)."""
    a = unproject(pixel, -1.0, view, projection, width, height)   # the near plane
    b = unproject(pixel, 0.5, view, projection, width, height)
    d = b - a
    along = float(d @ normal)
    if abs(along) < 1e-12 * max(np.linalg.norm(d), 1e-300):
        return None
    t = (offset - a @ normal) / along
    return None if t < 0 else a + t * d


def checker_plane(points: np.ndarray, height: float, spacing: float, margin: float = 0.0,
                  up: np.ndarray = UP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A solid ground of square cells in two tones (:data:`GROUND_TONES`) under the points'
    horizontal extent, its cells those of :func:`ground_grid`.

    Returns
    -------
    V : (n, 3) float
    F : (m, 3) int
        Two triangles a cell, facing ``up``.
    C : (n, 3) float
        Vertex colours (each cell has its own four vertices: flat tones).
    """
    e1, e2 = _plane_basis(up)
    a, b = points @ e1, points @ e2
    lo = np.floor((np.array([a.min(), b.min()]) - margin) / spacing).astype(np.int64)
    hi = np.ceil((np.array([a.max(), b.max()]) + margin) / spacing).astype(np.int64)
    n = np.maximum(hi - lo, 1)
    if n[0] * n[1] > 250_000:      # a clip that travels kilometres: coarser cells
        k = int(np.ceil(np.sqrt(n[0] * n[1] / 250_000)))
        spacing, lo, n = spacing * k, lo // k, np.maximum((hi - lo) // k + 1, 1)
    i, j = np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing="ij")
    i, j = i.reshape(-1), j.reshape(-1)
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]])
    u = (lo[0] + i[:, None] + corners[None, :, 0]) * spacing
    v = (lo[1] + j[:, None] + corners[None, :, 1]) * spacing
    V = (u[..., None] * e1 + v[..., None] * e2 + height * up).reshape(-1, 3)
    base = 4 * np.arange(len(i))[:, None]
    F = np.concatenate([base + [0, 2, 1], base + [0, 3, 2]], axis=0)
    if np.cross(e1, e2) @ up > 0:           # counter-clockwise seen from above
        F = F[:, [0, 2, 1]]
    C = np.repeat(GROUND_TONES[(lo[0] + i + lo[1] + j) % 2], 4, axis=0)
    return V, F.astype(np.int32), C


#: What ``render --camera`` and ``view --camera`` offer.
CAMERAS = ("side", "front", "three-quarter", "follow", "orbit")
#: The follow camera tracks the root smoothed over this many seconds (Gaussian sigma).
FOLLOW_SMOOTHING_SECONDS = 0.5


def camera_direction(kind: str, heading: np.ndarray, turn: float = 0.0) -> np.ndarray:
    """Unit direction from what is looked at to the eye, a little above it.

    Parameters
    ----------
    kind : str
        One of :data:`CAMERAS`: ``side`` (square to the walk, its left), ``front`` (where
        it walks to), ``three-quarter`` and ``follow`` (half-way between), ``orbit``
        (the side turned by ``turn`` of a full turn about the up axis).
    heading : (3,) float
        Where the clip goes (any length; none: the side is +x).
    turn : float
        ``orbit``: the fraction of a turn (0 to 1).
    """
    h = np.asarray(heading, dtype=np.float64) - (np.asarray(heading) @ UP) * UP
    n = np.linalg.norm(h)
    forward = h / n if n > 1e-9 else np.array([0.0, 0.0, 1.0])
    side = np.cross(UP, forward)
    if kind == "side":
        d = side
    elif kind == "front":
        d = forward
    elif kind in ("three-quarter", "follow"):
        d = (forward + side) / np.sqrt(2.0)
    elif kind == "orbit":
        a = 2.0 * np.pi * turn
        d = np.cos(a) * side + np.sin(a) * forward
    else:
        raise ValueError(f"camera: expected one of {CAMERAS}, found {kind!r}")
    d = d + 0.3 * UP
    return d / np.linalg.norm(d)


def framing_distance(points: np.ndarray, fov_degrees: float, aspect: float,
                     fill: float = 0.8) -> tuple[np.ndarray, float]:
    """The centre of ``points`` (n, 3) and the distance at which their bounding sphere
    fills ``fill`` of the narrower side of a view of ``fov_degrees`` (vertical) and
    width/height ``aspect``."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-9)
    half = np.radians(fov_degrees) / 2
    narrow = min(half, np.arctan(np.tan(half) * aspect))
    return 0.5 * (lo + hi), radius / (np.sin(narrow) * fill)


def follow_track(root: np.ndarray, frame_time: float) -> np.ndarray:
    """Where the follow camera looks, frame by frame: the root smoothed over
    :data:`FOLLOW_SMOOTHING_SECONDS` (a walk's sway does not shake the picture), (F, 3)."""
    from scipy.ndimage import gaussian_filter1d

    if len(root) < 2:
        return np.array(root, dtype=np.float64)
    sigma = FOLLOW_SMOOTHING_SECONDS / frame_time
    return gaussian_filter1d(np.asarray(root, dtype=np.float64), sigma, axis=0, mode="nearest")
