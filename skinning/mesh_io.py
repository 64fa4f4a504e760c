"""Mesh input/output through trimesh, and the checks TetGen needs.

trimesh is always called with ``process=False``: merging or reordering
vertices would break the correspondence with per-vertex data (MakeHuman
weights, point caches). TetGen aborts or crashes on open, non-manifold or
self-intersecting surfaces, so :func:`check_closed_manifold` and
:func:`find_self_intersections` run before it and raise a
:class:`~motionlap.toolkit.errors.MotionlapError` that says which defect, where, and
how to repair it.
"""
from __future__ import annotations

import os

import numpy as np

from motionlap.toolkit.atomic import atomic_path
from motionlap.toolkit.errors import MotionlapError, optional_import
from motionlap.toolkit.inputs import MAX_CLIP_BYTES, check_regular_file, read_bytes

#: Largest mesh file read (bytes), as for clips.
MAX_MESH_BYTES = MAX_CLIP_BYTES

MESH_FORMATS = (".obj", ".ply", ".glb", ".gltf", ".stl", ".off")
REPAIR_HINT = ("repair it first, e.g. with pymeshfix (`pymeshfix.MeshFix(v, f).repair()`) "
               "or manifold3d (`manifold3d.Manifold(mesh).as_original()`), or use "
               "motionlap.skinning.procedural for a generated watertight body")


def _trimesh():
    return optional_import("trimesh", "mesh input/output")


def _mesh_format(path) -> tuple[str, str]:
    """``(path, extension)``, the extension one trimesh reads and writes."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in MESH_FORMATS:
        raise MotionlapError(f"unsupported mesh format {ext!r}: expected one of "
                             f"{', '.join(MESH_FORMATS)}", path)
    return path, ext


def load_mesh(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh, keeping the file's vertex order.

    Parameters
    ----------
    path : str or PathLike
        OBJ, PLY, glTF/GLB (all meshes of a scene are concatenated in node
        order), STL or OFF.

    Returns
    -------
    V : (n, 3) float64
    F : (m, 3) int64
    """
    trimesh = _trimesh()
    path, ext = _mesh_format(path)
    if not os.path.exists(path):
        raise MotionlapError("mesh file not found", path)
    check_regular_file(path, MAX_MESH_BYTES)
    if ext == ".obj":
        _check_obj_vertices(path)
    try:
        loaded = trimesh.load(path, process=False, force=None)
    except Exception as e:  # trimesh raises many types on malformed files
        raise MotionlapError(f"cannot read the mesh: {e}", path) from None
    if isinstance(loaded, trimesh.Scene):
        geoms = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)] \
            if hasattr(loaded, "dump") else list(loaded.geometry.values())
        if not geoms:
            raise MotionlapError("the file holds no triangle mesh", path)
        loaded = trimesh.util.concatenate(geoms) if len(geoms) > 1 else geoms[0]
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise MotionlapError("expected a triangle mesh with faces", path)
    V = np.asarray(loaded.vertices, dtype=np.float64)
    F = np.asarray(loaded.faces, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3:
        raise MotionlapError(f"expected vertices of 3 coordinates, found shape {V.shape}", path)
    if F.ndim != 2 or F.shape[1] != 3 or F.min() < 0 or F.max() >= len(V):
        raise MotionlapError(f"expected triangles indexing the {len(V)} vertices", path)
    if not np.all(np.isfinite(V)):
        raise MotionlapError("vertex coordinates are not all finite", path)
    return V, F


def _check_obj_vertices(path: str) -> None:
    """Every ``v`` line of an OBJ holds x y z (optionally w, or an r g b colour): else its line."""
    raw = read_bytes(path, MAX_MESH_BYTES)
    for n, line in enumerate(raw.split(b"\n"), start=1):
        if not line.startswith(b"v") or line[1:2] not in (b" ", b"\t"):
            continue
        fields = line.split()[1:]
        if len(fields) not in (3, 4, 6, 7):
            raise MotionlapError(f"expected 'v x y z' (3 coordinates), found {len(fields)} "
                                 "numbers", path, n)
        try:
            [float(f) for f in fields]
        except ValueError:
            raise MotionlapError(f"expected 'v x y z' of numbers, found "
                                 f"{line.decode('utf-8', 'replace').strip()[:60]!r}", path,
                                 n) from None


def save_mesh(path: str | os.PathLike, V: np.ndarray, F: np.ndarray) -> None:
    """Write a triangle mesh atomically (format from the suffix), vertex order kept.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    """
    trimesh = _trimesh()
    path, ext = _mesh_format(path)
    mesh = trimesh.Trimesh(np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64),
                           process=False)
    with atomic_path(path) as tmp:
        mesh.export(tmp, file_type=ext[1:])


def mesh_writer(V: np.ndarray, F: np.ndarray, fmt: str):
    """A payload for :func:`motionlap.toolkit.io.write_outputs`: writes the mesh as ``fmt``
    when called with the open binary file (so a long sequence is not held in memory at once)."""
    trimesh = _trimesh()

    def write(fh):
        mesh = trimesh.Trimesh(np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64),
                               process=False)
        data = mesh.export(file_type=fmt)
        fh.write(data.encode("utf-8") if isinstance(data, str) else data)
    return write


def _edges(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges with their use count: ((k,2) int sorted pairs, (k,) int)."""
    E = np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return np.unique(E, axis=0, return_counts=True)


def check_closed_manifold(V: np.ndarray, F: np.ndarray, path: str | None = None) -> None:
    """Raise MotionlapError unless the surface is closed, edge-manifold and consistently wound.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    path : str, optional
        The file, named in the message.
    """
    if F.ndim != 2 or F.shape[1] != 3 or F.min() < 0 or F.max() >= len(V):
        raise MotionlapError("faces must be triangles indexing the vertices", path)
    degenerate = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    if degenerate.any():
        raise MotionlapError(f"{int(degenerate.sum())} degenerate triangles (repeated vertex), "
                             f"first face {int(np.flatnonzero(degenerate)[0])}; " + REPAIR_HINT,
                             path)
    diag2 = float(np.sum(np.ptp(V, axis=0) ** 2)) or 1.0
    area2 = np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    flat = area2 <= 1e-14 * diag2
    if flat.any():
        k = int(np.flatnonzero(flat)[0])
        raise MotionlapError(f"{int(flat.sum())} zero-area triangles, first face {k} near "
                             f"{np.round(V[F[k]].mean(0), 4).tolist()} (TetGen rejects them); "
                             + REPAIR_HINT, path)
    E, counts = _edges(F)
    open_edges = E[counts == 1]
    if len(open_edges):
        where = V[open_edges[:, 0]]
        raise MotionlapError(
            f"the mesh is not closed: {len(open_edges)} boundary edges (holes), e.g. at vertex "
            f"{int(open_edges[0, 0])} ({', '.join(f'{x:.4g}' for x in where[0])}); bounding box "
            f"of the holes {np.round(where.min(0), 4).tolist()} .. "
            f"{np.round(where.max(0), 4).tolist()}; TetGen needs a watertight surface: "
            + REPAIR_HINT, path)
    nonmanifold = E[counts > 2]
    if len(nonmanifold):
        raise MotionlapError(
            f"the mesh is not manifold: {len(nonmanifold)} edges shared by more than two "
            f"triangles, e.g. vertices {nonmanifold[0].tolist()} at "
            f"{np.round(V[nonmanifold[0, 0]], 4).tolist()}; " + REPAIR_HINT, path)
    # every directed edge once: consistent winding (a flipped face repeats one)
    directed = F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, dcount = np.unique(directed, axis=0, return_counts=True)
    if np.any(dcount > 1):
        raise MotionlapError("the faces are not consistently oriented (a directed edge is used "
                             "twice); " + REPAIR_HINT, path)


def find_self_intersections(V: np.ndarray, F: np.ndarray, limit: int = 20) -> np.ndarray:
    """Pairs of non-adjacent triangles that intersect (exact up to rounding).

    Candidate pairs come from an AABB overlap test on a uniform grid; each
    candidate is tested with the Moller triangle-triangle test, vectorised.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    limit : int
        Stop after this many pairs are found (the message needs a few).

    Returns
    -------
    pairs : (k, 2) int
        Face indices, ``k <= limit``.
    """
    pairs = _candidate_pairs(V, F)
    if not len(pairs):
        return np.zeros((0, 2), np.int64)
    found = []
    for start in range(0, len(pairs), 200_000):
        chunk = pairs[start:start + 200_000]
        hit = _triangles_intersect(V[F[chunk[:, 0]]], V[F[chunk[:, 1]]])
        found.append(chunk[hit])
        if sum(len(f) for f in found) >= limit:
            break
    return np.concatenate(found)[:limit]


def _candidate_pairs(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Face pairs whose bounding boxes overlap and which share no vertex: (k,2) int."""
    T = V[F]
    lo, hi = T.min(axis=1), T.max(axis=1)
    cell = float(np.median(np.linalg.norm(hi - lo, axis=1))) * 2.0 + 1e-12
    origin = lo.min(axis=0)
    # each face is registered in every grid cell its box touches (boxes are
    # small against a cell, so that is 1 to 8 cells)
    c0 = np.floor((lo - origin) / cell).astype(np.int64)
    c1 = np.floor((hi - origin) / cell).astype(np.int64)
    dims = c1.max(axis=0) + 2
    faces, keys = [], []
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                c = c0 + np.array([dx, dy, dz])
                ok = np.all(c <= c1, axis=1)
                idx = np.flatnonzero(ok)
                faces.append(idx)
                keys.append((c[idx, 0] * dims[1] + c[idx, 1]) * dims[2] + c[idx, 2])
    faces = np.concatenate(faces)
    keys = np.concatenate(keys)
    order = np.argsort(keys, kind="stable")
    faces, keys = faces[order], keys[order]
    bounds = np.flatnonzero(np.diff(keys)) + 1
    starts = np.concatenate([[0], bounds])
    ends = np.concatenate([bounds, [len(keys)]])
    out = []
    for s, e in zip(starts[ends - starts > 1], ends[ends - starts > 1]):
        group = faces[s:e]
        i, j = np.triu_indices(len(group), 1)
        out.append(np.stack([group[i], group[j]], axis=1))
    if not out:
        return np.zeros((0, 2), np.int64)
    pairs = np.unique(np.sort(np.concatenate(out), axis=1), axis=0)
    a, b = pairs[:, 0], pairs[:, 1]
    overlap = np.all((lo[a] <= hi[b]) & (lo[b] <= hi[a]), axis=1)
    shared = (F[a][:, :, None] == F[b][:, None, :]).any(axis=(1, 2))
    return pairs[overlap & ~shared]


def _triangles_intersect(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Moller's interval test for triangle pairs.

    Parameters
    ----------
    A, B : (k, 3, 3) float
        Triangles (corners in rows).

    Returns
    -------
    (k,) bool
        True where the triangles intersect (coplanar pairs count as not
        intersecting: they only touch in degenerate cases on closed meshes).
    """
    def plane(T):
        n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
        return n, -np.einsum("ki,ki->k", n, T[:, 0])

    nB, dB = plane(B)
    sA = np.einsum("kj,kij->ki", nB, A) + dB[:, None]
    nA, dA = plane(A)
    sB = np.einsum("kj,kij->ki", nA, B) + dA[:, None]
    scale = np.maximum(np.abs(sA).max(1), np.abs(sB).max(1)) * 1e-12
    sA = np.where(np.abs(sA) <= scale[:, None], 0.0, sA)
    sB = np.where(np.abs(sB) <= scale[:, None], 0.0, sB)
    separated = (np.all(sA > 0, 1) | np.all(sA < 0, 1) | np.all(sB > 0, 1) | np.all(sB < 0, 1))
    coplanar = np.all(sA == 0, 1)
    D = np.cross(nA, nB)
    iA = _interval(A, sA, D)
    iB = _interval(B, sB, D)
    overlap = (iA[:, 0] < iB[:, 1]) & (iB[:, 0] < iA[:, 1])
    return ~separated & ~coplanar & overlap


def _interval(T: np.ndarray, s: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Interval of triangle ``T`` on the intersection line (direction ``D``).

    Parameters
    ----------
    T : (k, 3, 3) float
    s : (k, 3) float
        Signed distances of the corners to the other triangle's plane.
    D : (k, 3) float
        Direction of the planes' intersection line.

    Returns
    -------
    (k, 2) float
        [min, max] of the projections on ``D`` of the points where the
        triangle meets the other plane (edge crossings and corners on it).
    """
    p = np.einsum("kj,kij->ki", D, T)
    cand, valid = [p], [s == 0]
    for a, b in ((0, 1), (1, 2), (2, 0)):
        crosses = s[:, a] * s[:, b] < 0
        den = np.where(crosses, s[:, a] - s[:, b], 1.0)
        cand.append((p[:, a] + (p[:, b] - p[:, a]) * s[:, a] / den)[:, None])
        valid.append(crosses[:, None])
    cand = np.concatenate(cand, axis=1)
    valid = np.concatenate(valid, axis=1)
    lo = np.where(valid, cand, np.inf).min(axis=1)
    hi = np.where(valid, cand, -np.inf).max(axis=1)
    return np.stack([lo, hi], axis=1)


def check_for_tetgen(V: np.ndarray, F: np.ndarray, path: str | None = None) -> None:
    """All checks TetGen needs: closed, manifold, consistently wound, no self-intersections.

    Raises
    ------
    MotionlapError
        Naming the defect, where it is and a repair path.
    """
    check_closed_manifold(V, F, path)
    pairs = find_self_intersections(V, F)
    if len(pairs):
        c = V[F[pairs[0]]].reshape(-1, 3).mean(axis=0)
        raise MotionlapError(
            f"the mesh intersects itself: {len(pairs)}{'+' if len(pairs) >= 20 else ''} "
            f"triangle pairs, e.g. faces {pairs[0].tolist()} near "
            f"{np.round(c, 4).tolist()}; TetGen cannot mesh it: " + REPAIR_HINT, path)
