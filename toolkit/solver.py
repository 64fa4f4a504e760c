"""The 3D+t motion Laplacian editor (Le Naour, Courty, Gibet, CAVW 2013).

Least squares of the stacked system (paper eq. 10)::

    [ w_l L ]        [ w_l T delta ]
    [ w_u U ]  V  =  [ w_u u       ]
    [ w_d D ]        [ w_d Gamma   ]

``L`` the Laplacian of the 3D+t graph, ``delta = L V0`` the differential
coordinates of the original motion, ``T`` one rotation per frame (sec. 4.2),
``U`` selects the control vertices, ``D`` takes bone vectors and ``Gamma``
holds them rescaled to their rest lengths (sec. 5).

The normal matrix ``A = w_l^2 L'L + w_u^2 U'U + w_d^2 D'D`` does not depend
on the targets, so it is factored once per constraint set; moving targets is
back-substitution only. The alternation of Algorithm 1 (solve, rescale the
bone vectors, solve again with the same factor) is run with a dual
correction by default (scaled ADMM on the constraint ``D V = Gamma``): the
accumulated residual is fed back into ``Gamma``, so the bone lengths become
exact at convergence instead of settling at a ``w_l^2 / w_d^2``-sized
compromise. ``dual=False`` gives the paper's plain alternation.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .errors import MotionlapError
from .factor import (BANDED_MAX, AxisFactors, BandedCholesky, Factorization, bandwidth, factorize,
                     lower_band, single_thread_blas)
from .graph import difference_operator, edge_list, laplacian, skeleton_graph, temporal_weights
from .rotations import kabsch, matrix_to_quat, quat_slerp, quat_to_matrix
from .skeleton import Skeleton

ROTATION_MODES = ("none", "slerp", "fit")
#: The band of a graph whose edges join frames at most one apart: its normal matrix reaches
#: two frames (and a joint's neighbours in the next), under this many frames' vertices
FRAME_BAND_REACH = 3
#: The largest band laid out for a wide graph (two copies live while factoring)
BAND_BYTES_MAX = 1.5e9
#: A solution farther than this many times the size of the problem (height, span of the
#: motion, largest displacement asked for) from the original is diverged: an error.
DIVERGENCE_FACTOR = 1e6


@dataclass
class SolverSettings:
    """Weights and options of the editor (EDITS.json ``weights``, ``temporal``...).

    Attributes
    ----------
    laplacian_weight, position_weight, distance_weight : float
        ``w_l, w_u, w_d`` of the stacked system (the paper insists on
        ``w_d > w_u``: bone lengths win over unreachable targets).
    contact_weight : float
        The weight of the rows that keep foot contacts, the ground and
        objects (:mod:`motionlap.toolkit.keeping`): more ``U`` rows, firmer than a
        target so a planted foot does not creep.
    alpha, beta : float
        Gaussian temporal weights ``1 + alpha exp(-beta d^2/dmax^2)``.
    uniform : bool
        Uniform temporal weights instead (paper Fig. 2, middle).
    rotation : {"none", "slerp", "fit"}
        Rotation control of the differential coordinates (sec. 4.2).
    iterations : int
        Maximum number of bone-length iterations after the first solve.
    tolerance : float
        Stop once the RDE is below this.
    dual : bool
        Dual-corrected alternation (exact lengths at convergence); ``False``
        is the paper's plain alternation.
    """

    laplacian_weight: float = 1.0
    position_weight: float = 10.0
    distance_weight: float = 200.0
    contact_weight: float = 1000.0
    alpha: float = 10.0
    beta: float = 5.0
    uniform: bool = False
    rotation: str = "slerp"
    iterations: int = 30
    tolerance: float = 1e-5
    dual: bool = True

    def __post_init__(self):
        if self.rotation not in ROTATION_MODES:
            raise ValueError(f"rotation must be one of {ROTATION_MODES}, got {self.rotation!r}")

    def edits_json(self) -> dict:
        """These settings as the keys of an EDITS.json (``weights``, ``temporal``, ...).

        The one spelling of the settings in documents: EDITS.json, the
        viewer's saved sessions and REPORT.json's ``settings`` use it.
        """
        return {"weights": {"laplacian": self.laplacian_weight, "position": self.position_weight,
                            "distance": self.distance_weight, "contact": self.contact_weight},
                "temporal": {"alpha": self.alpha, "beta": self.beta, "uniform": self.uniform},
                "rotation": self.rotation, "iterations": self.iterations,
                "tolerance": self.tolerance}


@dataclass
class SolveResult:
    """What one update returns.

    Attributes
    ----------
    positions : (F, J, 3) float
        All skeleton joints (merged joints given back on their parent).
    vertices : (F, Jg, 3) float
        Graph vertices.
    rde_history : list of float
        RDE after the first solve, then after every iteration.
    energy_history : list of float
        Total energy ``E`` (paper eq. 9) after each solve (when tracked).
    rotations : (F, 3, 3) float
        The per-frame rotations ``T_k`` used last.
    solve_s : float
        Wall time of the update, all iterations included.
    """

    positions: np.ndarray
    vertices: np.ndarray
    rde_history: list[float]
    energy_history: list[float]
    rotations: np.ndarray
    solve_s: float
    iterations: int = 0


@dataclass
class SolveState:
    """An update in progress (:meth:`MotionLaplacianEditor.begin`): the rotations, the
    bone vectors and their dual, the last solution."""

    T: np.ndarray                   # (F, 3, 3) rotations T_k
    Td: np.ndarray                  # (n, 3) T delta
    rhs_l: np.ndarray               # (n, 3) the Laplacian's and the links' right-hand side
    gamma: np.ndarray               # (R, 3) bone vectors at their lengths
    dual: np.ndarray                # (R, 3) scaled dual of D V = gamma
    keys_version: int
    t0: float
    track_energy: bool = False
    V: np.ndarray | None = None     # (n, 3) the last solution
    X: np.ndarray | None = None     # (R, 3) its bone vectors
    s: np.ndarray | None = None     # (R, 3) its bone vectors plus the dual: what is projected next
    worst: float = 0.0              # its largest relative bone length error
    rde: list = field(default_factory=list)
    energy: list = field(default_factory=list)
    iterations: int = 0


class AndersonMixing:
    """Anderson acceleration of a fixed-point iteration ``x <- G(x)`` (type II).

    The next iterate combines the last few ``G`` values with the weights
    that make the combined residual ``G(x) - x`` least. Local-global
    solvers like the bone-length alternation converge linearly and slowly;
    Anderson mixing is the standard remedy (Walker and Ni 2011; Peng et al.,
    *Anderson acceleration for geometry optimization and physics
    simulation*, SIGGRAPH 2018; Zhang et al., *Accelerating ADMM for
    efficient simulation and optimization*, SIGGRAPH Asia 2019). Guarded: a
    residual that grows past four times the best seen restarts the history.

    Parameters
    ----------
    depth : int
        How many past iterates are combined.
    """

    def __init__(self, depth: int = 5):
        self.depth = int(depth)
        self.reset()

    def reset(self) -> None:
        """Forget the history (the system changed)."""
        self.x: np.ndarray | None = None    # for a caller: the iterate the next step starts from
        self._dG = self._dF = None          # (depth, N) rings of differences
        self._gram = np.zeros((self.depth, self.depth))
        self._count = 0                     # differences stored
        self._g = self._f = None
        self._best = np.inf

    def step(self, x: np.ndarray, g: np.ndarray) -> np.ndarray:
        """The next iterate from ``x`` and ``g = G(x)`` (flat float arrays)."""
        f = g - x
        size = float(f @ f)
        if size > 4.0 * self._best:       # going astray: forget, take the plain step
            self.reset()
        self._best = min(self._best, size)
        if self._f is not None:
            if self._dF is None:
                self._dF = np.empty((self.depth, len(f)))
                self._dG = np.empty((self.depth, len(f)))
            slot = self._count % self.depth
            self._dF[slot] = f - self._f
            self._dG[slot] = g - self._g
            self._count += 1
            # the Gram matrix of the differences, one new row and column per step
            k = min(self._count, self.depth)
            row = self._dF[:k] @ self._dF[slot]
            self._gram[slot, :k] = row
            self._gram[:k, slot] = row
        self._g, self._f = g, f
        k = min(self._count, self.depth)
        if not k:
            return g
        M = self._gram[:k, :k].copy()
        M.flat[::k + 1] += 1e-10 * max(float(np.trace(M)), 1e-300)
        try:
            w = np.linalg.solve(M, self._dF[:k] @ f)
        except np.linalg.LinAlgError:
            self.reset()
            return g
        return g - w @ self._dG[:k]


def _project_lengths(x: np.ndarray, lengths: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """The closest vectors of the given lengths; collapsed ones keep ``fallback``'s direction."""
    norm = np.sqrt(np.einsum("ij,ij->i", x, x))
    ok = norm > 1e-12 * lengths
    if ok.all():
        return x * (lengths / norm)[:, None]
    out = x * (lengths / np.where(ok, norm, 1.0))[:, None]
    fb = fallback[~ok]
    fn = np.linalg.norm(fb, axis=1)
    out[~ok] = fb * (lengths[~ok] / np.where(fn > 0, fn, 1.0))[:, None]
    return out


def slerp_rotations(num_frames: int, keys: dict[int, np.ndarray]) -> np.ndarray:
    """Per-frame rotations slerped between keyed frames, held at the ends.

    Parameters
    ----------
    num_frames : int
    keys : dict frame -> (3, 3) rotation

    Returns
    -------
    T : (F, 3, 3) float
    """
    T = np.broadcast_to(np.eye(3), (num_frames, 3, 3)).copy()
    if not keys:
        return T
    frames = np.array(sorted(keys))
    quats = matrix_to_quat(np.stack([keys[k] for k in frames]))
    # keep consecutive keys on the same hemisphere (shortest arcs)
    for i in range(1, len(quats)):
        if np.dot(quats[i - 1], quats[i]) < 0:
            quats[i] = -quats[i]
    k = np.arange(num_frames)
    hi = np.clip(np.searchsorted(frames, k, side="right"), 1, len(frames) - 1) \
        if len(frames) > 1 else np.zeros(num_frames, dtype=int)
    if len(frames) == 1:
        return np.broadcast_to(keys[int(frames[0])], (num_frames, 3, 3)).copy()
    lo = hi - 1
    span = frames[hi] - frames[lo]
    t = np.clip((k - frames[lo]) / np.where(span > 0, span, 1), 0.0, 1.0)
    return quat_to_matrix(quat_slerp(quats[lo], quats[hi], t))


def _checked_positions(positions, skeleton: Skeleton) -> np.ndarray:
    """``positions`` as float64 (F, J, 3), finite, or ValueError."""
    positions = np.asarray(positions, dtype=np.float64)
    if positions.ndim != 3 or positions.shape[1:] != (skeleton.num_joints, 3):
        raise ValueError(f"positions must be (F, {skeleton.num_joints}, 3), "
                         f"got {positions.shape}")
    if not np.isfinite(positions).all():
        raise ValueError("positions contain NaN or infinity")
    return positions


class MotionLaplacianEditor:
    """An editing session on one clip (or chunk): build once, update many times.

    Parameters
    ----------
    skeleton : Skeleton
    positions : (F, J, 3) float
        Original joint positions (file units), End Sites included.
    settings : SolverSettings, optional
    bone_lengths : (E,) float, optional
        Target length of each bone of the graph (``graph.bones`` order);
        default: the lengths in the original motion (retargeting passes the
        new character's).
    distances : list of (int, int | str, int, int | str, float), optional
        Extra distance constraints ``(frame a, joint a, frame b, joint b,
        length)``, frames counted in ``positions``.
    extra_edges : (X, 2) int, optional
        Extra Laplacian edges between global vertices (interactions, 6.2).
    carried : Carried, optional
        Joints given back rigidly with a moving joint instead of solved
        (:func:`motionlap.toolkit.graph.carried_joints`).

    Examples
    --------
    >>> from motionlap.toolkit.bvh import read_bvh
    >>> from motionlap.toolkit.paths import BUNDLED_CLIP
    >>> m = read_bvh(BUNDLED_CLIP).slice(0, 60)
    >>> ed = MotionLaplacianEditor(m.skeleton, m.positions())
    >>> verts = [ed.vertex(0, "Hips"), ed.vertex(59, "Hips"), ed.vertex(30, "RightFoot")]
    >>> ed.set_constraints(verts, ed.original[verts] + [[0, 0, 0], [0, 0, 0], [0, 2.0, 0]])
    >>> res = ed.solve()
    >>> bool(res.rde_history[-1] < 1e-4)
    True
    """

    def __init__(self, skeleton: Skeleton, positions: np.ndarray,
                 settings: SolverSettings | None = None, bone_lengths: np.ndarray | None = None,
                 distances: list[tuple[int, int, float]] | None = None,
                 extra_edges: np.ndarray | None = None, carried=None):
        t0 = time.perf_counter()
        self.settings = settings or SolverSettings()
        positions = _checked_positions(positions, skeleton)
        self.skeleton = skeleton
        self.graph = skeleton_graph(skeleton, positions, carried=carried)
        self.num_frames = positions.shape[0]
        self.Jg = self.graph.num_vertices
        self.n = self.num_frames * self.Jg
        V0 = positions[:, self.graph.vertex_joint]
        self.original = V0.reshape(self.n, 3)
        self._carry = self._carried_layout(positions, carried)
        self.height = max(skeleton.height(), 1e-12)
        self._build_laplacian(V0, extra_edges)
        self._build_distance_rows(bone_lengths, distances)
        self._build_normal_matrix()
        self.build_s = time.perf_counter() - t0
        self.factor_s = 0.0
        # constraint state
        self.control_vertices = np.zeros(0, dtype=np.int64)
        self.control_weights = np.zeros((0, 3))
        self.control_targets = np.zeros((0, 3))
        self.key_rotations: dict[int, np.ndarray] = {}
        self._kabsch_keys = True
        self._keys_version = 0
        self._links_version = 0
        self._rhs_cache = None
        self._w2 = np.zeros((0, 3))
        self._Ut = sp.csr_matrix((self.n, 0))
        self._Ut_vertices = np.zeros(0, dtype=np.int64)
        self.max_low_rank = 24
        # links: rows holding the difference of two vertices (set_links)
        self.link_pairs = np.zeros((0, 2), dtype=np.int64)
        self.link_vectors = np.zeros((0, 3))
        self.link_weights = np.zeros(0)
        self.link_frames = np.zeros(0, dtype=np.int64)
        self._Ct = None
        self._factor: AxisFactors | None = None
        self._factored_diag: np.ndarray | None = None
        self._regularized = np.zeros(3, dtype=bool)
        self._motion_scale: float | None = None
        self._gamma: np.ndarray | None = None     # the last solve's bone vectors and dual
        self._dual: np.ndarray | None = None
        self.last: SolveResult | None = None

    # ------------------------------------------------------------------ build
    def _build_laplacian(self, V0: np.ndarray, extra_edges: np.ndarray | None) -> None:
        """The Laplacian of the 3D+t graph (paper eq. 2, sec. 4.1 weights) and ``delta = L V0``."""
        s = self.settings
        self.temporal = temporal_weights(V0, s.alpha, s.beta, s.uniform)
        edges, weights = edge_list(self.graph, self.num_frames, self.temporal, extra_edges)
        self.L = laplacian(edges, weights, self.n)
        self.delta = np.asarray(self.L @ self.original)

    def _build_distance_rows(self, bone_lengths: np.ndarray | None, distances) -> None:
        """Rows of ``D`` (paper eq. 8): per frame the bones then the braces, user distances last.

        Sets ``pairs`` (R, 2), ``lengths`` (R,), ``orig_vectors`` (R, 3),
        ``frame_of_row`` (R,) (the frame whose ``T_k`` turns the row's
        original vector) and ``is_bone_row`` (R,) (the rows the RDE is taken over).
        """
        g, F, Jg = self.graph, self.num_frames, self.Jg
        structural = np.concatenate([g.bones, g.braces])
        per_frame = len(structural)
        pairs = (np.arange(F)[:, None, None] * Jg + structural[None]).reshape(-1, 2)
        orig_vec = self.original[pairs[:, 1]] - self.original[pairs[:, 0]]
        lengths = np.linalg.norm(orig_vec, axis=1)
        E = len(g.bones)
        if bone_lengths is not None:
            bone_lengths = np.asarray(bone_lengths, dtype=np.float64)
            if bone_lengths.shape != (E,):
                raise ValueError(f"bone_lengths must have shape ({E},)")
            lengths.reshape(F, per_frame)[:, :E] = bone_lengths
        else:
            # constant per bone: the mean over frames absorbs float noise of the source
            lengths.reshape(F, per_frame)[:, :E] = lengths.reshape(F, per_frame)[:, :E].mean(0)
        self.frame_of_row = np.repeat(np.arange(F), per_frame)
        self.is_bone_row = np.tile(np.arange(per_frame) < E, F)
        if distances:
            dpairs = np.array([(self.vertex(fa, ja), self.vertex(fb, jb))
                               for fa, ja, fb, jb, _ in distances], dtype=np.int64)
            dlen = np.array([float(d[-1]) for d in distances])
            if dpairs.min() < 0 or dpairs.max() >= self.n:
                raise ValueError("distance constraint frame out of range")
            pairs = np.concatenate([pairs, dpairs])
            ov = self.original[dpairs[:, 1]] - self.original[dpairs[:, 0]]
            orig_vec = np.concatenate([orig_vec, ov])
            lengths = np.concatenate([lengths, dlen])
            # a user distance belongs to the frame of its first vertex for T_k
            self.frame_of_row = np.concatenate([self.frame_of_row, dpairs[:, 0] // Jg])
            self.is_bone_row = np.concatenate([self.is_bone_row, np.zeros(len(dpairs), bool)])
        self.pairs = pairs
        self.lengths = np.maximum(lengths, 0.0)
        self.orig_vectors = orig_vec
        self.D = difference_operator(pairs, self.n)

    def _build_normal_matrix(self) -> None:
        """``A0 = w_l^2 L'L + w_d^2 D'D``: the normal matrix without the position rows."""
        wl, wd = self.settings.laplacian_weight, self.settings.distance_weight
        # one product of the stacked operator
        stacked = sp.vstack([wl * self.L, wd * self.D]).tocsr()
        self._use_normal_matrix(stacked.T @ stacked)
        self._Dt = self.D.T.tocsr()
        n_bones = max(int(self.is_bone_row.sum()), 1)
        self._bone_mean = self.is_bone_row / n_bones
        self._safe_lengths = np.where(self.lengths > 0, self.lengths, 1.0)

    def _use_normal_matrix(self, A0: sp.spmatrix) -> None:
        """Take ``A0`` (the normal matrix without position rows and links) and its band.

        The band is laid out here, with the graph, so that a factorization
        (every change of the constraint set) only copies it.
        """
        self._A0 = sp.csr_matrix(A0)
        # frame-major numbering makes the graph banded, its band growing with the joints per
        # frame (the Laplacian's square reaches two frames away); a sparse LU fills that band
        # in anyway, slower (a 164-joint rig: minutes and GBs against seconds), so the band is
        # taken whenever the graph's own frames make it. Edges between distant frames do not.
        bw = bandwidth(self._A0)
        self._banded = bw <= BANDED_MAX or (bw <= FRAME_BAND_REACH * self.Jg and
                                            (bw + 1) * self.n * 8 <= BAND_BYTES_MAX)
        self._band0 = np.asfortranarray(lower_band(self._A0)) if self._banded else None

    def _carried_layout(self, positions: np.ndarray, carried) -> list:
        """Per carrier: (its vertex, the vertices rigid with it, its carried joints, their
        offsets from it (F, c, 3) in the original)."""
        if carried is None or not carried.any:
            return []
        g, out = self.graph, []
        for m in np.unique(carried.carrier[carried.carrier >= 0]):
            joints = np.flatnonzero(carried.carrier == m)
            rigid = [j for j in g.vertex_joint if carried.mover[j] == m]
            cluster = g.joint_vertex[np.array([m] + rigid, dtype=np.int64)]
            out.append((int(g.joint_vertex[m]), cluster, joints,
                        positions[:, joints] - positions[:, m:m + 1]))
        return out

    def carried_positions(self, V: np.ndarray) -> np.ndarray:
        """Every joint's position from the vertices ``V`` (F, Jg, 3): (F, J, 3), the carried
        joints turned with their carrier's points (Kabsch per frame)."""
        out = V[:, self.graph.joint_vertex]
        V0 = self.original.reshape(self.num_frames, self.Jg, 3)
        for vertex, cluster, joints, offsets in self._carry:
            R = kabsch(V0[:, cluster], V[:, cluster])
            out[:, joints] = V[:, vertex, None] + np.einsum("fab,fjb->fja", R, offsets)
        return out

    # ------------------------------------------------------------------ lookup
    def vertex(self, frame: int, joint: str | int) -> int:
        """Global graph vertex of a joint (name or index) at a frame."""
        j = self.skeleton.index(joint) if isinstance(joint, str) else int(joint)
        return int(frame) * self.Jg + int(self.graph.joint_vertex[j])

    # ------------------------------------------------------------- constraints
    def _diag_of(self, vertices: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """The normal matrix's diagonal from position rows, per axis: (n, 3)."""
        diag = np.zeros((self.n, 3))
        np.add.at(diag, vertices, weights ** 2)
        return diag

    def set_constraints(self, vertices, targets, weights=None,
                        key_rotations: dict[int, np.ndarray] | None = None,
                        max_low_rank: int = 24, kabsch_keys: bool = True) -> None:
        """Choose the control vertices and their targets.

        Refactors only when the set of (vertex, weight) changes; a few added
        or removed vertices are applied as a Woodbury update of the cached
        factor (a drag session that pins one more vertex costs one solve).

        Parameters
        ----------
        vertices : (m,) int
            Global graph vertices (a vertex may appear twice: its targets
            are then averaged by weight).
        targets : (m, 3) float
        weights : (m,) or (m, 3) float, optional
            Per-constraint weight (default ``position_weight``); (m, 3) weighs
            each axis on its own, 0 leaving that axis free (a height row holds
            the up axis alone).
        key_rotations : dict frame -> (3, 3), optional
            Rotations ``T_k`` at keyed frames for the ``slerp`` mode.
        max_low_rank : int
            Refactor once more than this many vertices differ from the factor.
        kabsch_keys : bool
            Also key the frames holding three or more control vertices by their
            Kabsch rotation (:meth:`kabsch_keys`); False when ``key_rotations``
            already says every key (rows that hold things in place key nothing).
        """
        vertices = np.asarray(vertices, dtype=np.int64).reshape(-1)
        targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
        if weights is None:
            weights = np.full(len(vertices), self.settings.position_weight)
        weights = np.asarray(weights, dtype=np.float64)
        weights = np.repeat(weights.reshape(-1, 1), 3, axis=1) if weights.ndim == 1 \
            else weights.reshape(-1, 3)
        if not (len(vertices) == len(targets) == len(weights)):
            raise ValueError("vertices, targets and weights must have the same length")
        if len(vertices) and (vertices.min() < 0 or vertices.max() >= self.n):
            raise ValueError("control vertex out of range")
        if not np.isfinite(targets).all():
            raise ValueError("targets contain NaN or infinity")
        self.control_vertices, self.control_targets, self.control_weights = \
            vertices, targets, weights
        self._w2 = weights ** 2
        if len(vertices) != self._Ut.shape[1] or not np.array_equal(vertices, self._Ut_vertices):
            self._Ut = sp.csr_matrix((np.ones(len(vertices)),
                                      (vertices, np.arange(len(vertices)))),
                                     shape=(self.n, len(vertices)))
            self._Ut_vertices = vertices
        self.key_rotations = dict(key_rotations or {})
        self._kabsch_keys = kabsch_keys
        self._keys_version += 1
        self.max_low_rank = max_low_rank
        diag = self._diag_of(vertices, weights)
        if self._factor is not None and self._factored_diag is not None:
            if np.array_equal(diag, self._factored_diag):
                return
            # a few rows more or fewer: low-rank updates (an axis nothing pinned is refactored)
            if not (self._regularized & np.any(diag > 0, axis=0)).any():
                t0 = time.perf_counter()
                self._factor.max_low_rank = max_low_rank
                with single_thread_blas():
                    self._factor.update(np.where(self._regularized[None], self._factor.diag,
                                                 diag))
                self._factored_diag = diag
                self.factor_s = time.perf_counter() - t0
                return
        self._refactor(diag)

    def set_links(self, pairs, vectors, weights, frames) -> None:
        """Rows that hold the difference of two vertices: ``w (v_b - v_a) = w T_k c``.

        A planted foot held to its own run (its successive positions as they
        were, turned with its frame) wherever the edit carries the run: these
        rows join the factored matrix (they touch neighbouring frames, inside
        the band), so keeping them costs no extra solve.

        Parameters
        ----------
        pairs : (p, 2) int
            Graph vertices ``(a, b)``.
        vectors : (p, 3) float
            ``c``: the difference asked for before rotation control.
        weights : (p,) float
        frames : (p,) int
            The frame whose ``T_k`` turns each ``c`` (``rotation="none"``: none).
        """
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        vectors = np.asarray(vectors, dtype=np.float64).reshape(-1, 3)
        weights = np.asarray(weights, dtype=np.float64).reshape(-1)
        frames = np.asarray(frames, dtype=np.int64).reshape(-1)
        if not (len(pairs) == len(vectors) == len(weights) == len(frames)):
            raise ValueError("pairs, vectors, weights and frames must have the same length")
        if len(pairs) and (pairs.min() < 0 or pairs.max() >= self.n):
            raise ValueError("link vertex out of range")
        same = len(pairs) == len(self.link_pairs) and np.array_equal(pairs, self.link_pairs) \
            and np.array_equal(weights, self.link_weights)
        if not (same and np.array_equal(vectors, self.link_vectors)
                and np.array_equal(frames, self.link_frames)):
            self._links_version += 1
        self.link_pairs, self.link_vectors = pairs, vectors
        self.link_weights, self.link_frames = weights, frames
        self._Ct = difference_operator(pairs, self.n).T.tocsr() if len(pairs) else None
        if not same:
            self._factor = None
            self._factored_diag = None

    def _band_with_links(self) -> np.ndarray | None:
        """A fresh copy of the band of ``A0 + C' W^2 C`` (None when it is not banded), in
        LAPACK's column-major layout: the factorization overwrites it, so the graph's band
        is never copied more than once (a many-joint band is hundreds of MB)."""
        if not self._banded:
            return None
        band = self._band0.copy(order="F")
        if len(self.link_pairs):
            a, b = self.link_pairs.min(1), self.link_pairs.max(1)
            w2 = self.link_weights ** 2
            if int((b - a).max()) >= band.shape[0]:
                raise ValueError("links must join vertices within the band")
            np.add.at(band[0], a, w2)
            np.add.at(band[0], b, w2)
            np.add.at(band, (b - a, a), -w2)
        return band

    def _make_base(self, diag: np.ndarray) -> Factorization:
        """A factor of ``A0 + C' W^2 C + diag(d)`` for one axis."""
        band = self._band_with_links()
        if band is not None:
            band[0] += diag
            return BandedCholesky(band=band)
        A = self._A0 + sp.diags(diag)
        if len(self.link_pairs):
            C = self._Ct.T
            A = A + C.T @ sp.diags(self.link_weights ** 2) @ C
        return factorize(A)

    def _refactor(self, diag: np.ndarray) -> None:
        t0 = time.perf_counter()
        # an axis nothing pins: a faint pull to the original fixes its translation
        self._regularized = ~np.any(diag > 0, axis=0)
        factored = diag.copy()
        factored[:, self._regularized] = 1e-6 * self.settings.position_weight ** 2
        with single_thread_blas():
            self._factor = AxisFactors(self._make_base, factored, self.max_low_rank)
        self._factored_diag = diag
        self.factor_s = time.perf_counter() - t0

    def normal_matrix(self, axis: int = 0) -> sp.csr_matrix:
        """``w_l^2 L'L + w_d^2 D'D + C'W^2C + U'W^2U`` of the current constraints, for one
        axis: (n, n) sparse."""
        A = self._A0 + sp.diags(self._diag_of(self.control_vertices,
                                              self.control_weights)[:, axis])
        if len(self.link_pairs):
            C = self._Ct.T
            A = A + C.T @ sp.diags(self.link_weights ** 2) @ C
        return sp.csr_matrix(A)

    def set_targets(self, targets: np.ndarray) -> None:
        """Move the targets of the current control vertices (no refactor)."""
        targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
        if targets.shape != self.control_targets.shape:
            raise ValueError("set_targets keeps the constraint set: same number of targets")
        self.control_targets = targets
        if self._kabsch_keys:
            self._keys_version += 1

    @property
    def factor(self) -> AxisFactors:
        """The factor of the current constraint set (made on first use)."""
        if self._factor is None:
            self._refactor(self._diag_of(self.control_vertices, self.control_weights))
        return self._factor

    # ------------------------------------------------------------------ solve
    def kabsch_keys(self, vertices: np.ndarray, targets: np.ndarray, weights: np.ndarray,
                    skip=()) -> dict[int, np.ndarray]:
        """Per frame holding at least three non-collinear of ``vertices``, the rotation
        (Kabsch) carrying them onto their targets: frame -> (3, 3).

        A single moved foot says nothing about a rotation of the whole skeleton,
        so frames with fewer or collinear vertices get none; ``skip``: frames left out.
        """
        keys: dict[int, np.ndarray] = {}
        weights = np.asarray(weights, dtype=np.float64)
        if weights.ndim == 2:      # rows that hold every axis alike: a row of one axis keys nothing
            whole = (weights == weights[:, :1]).all(axis=1) & (weights[:, 0] > 0)
            vertices, targets, weights = vertices[whole], targets[whole], weights[whole, 0]
        if not len(vertices):
            return keys
        frames = vertices // self.Jg
        order = np.argsort(frames, kind="stable")
        uniq, start, count = np.unique(frames[order], return_index=True, return_counts=True)
        for k, s, c in zip(uniq, start, count):
            if c < 3 or int(k) in skip:
                continue
            sel = order[s:s + c]
            src = self.original[vertices[sel]]
            sv = np.linalg.svd(src - src.mean(0), compute_uv=False)
            if sv[1] < 1e-3 * self.height:
                continue
            keys[int(k)] = kabsch(src, targets[sel], weights[sel])
        return keys

    def keyed_rotations(self) -> dict[int, np.ndarray]:
        """Rotations at keyed frames: explicit ones, and (unless the constraints were set
        with ``kabsch_keys=False``) :meth:`kabsch_keys` of the other frames' controls."""
        keys = dict(self.key_rotations)
        if self._kabsch_keys:
            keys.update(self.kabsch_keys(self.control_vertices, self.control_targets,
                                         self.control_weights, skip=keys))
        return keys

    def _frame_rotations_fit(self, V: np.ndarray) -> np.ndarray:
        F, Jg = self.num_frames, self.Jg
        return kabsch(self.original.reshape(F, Jg, 3), V.reshape(F, Jg, 3))

    def _laplacian_rhs(self, T: np.ndarray) -> np.ndarray:
        """The right-hand side of the rows that do not move with the targets: the
        Laplacian's ``w_l^2 L' T delta`` and the links' ``C' W^2 T c``; and ``T delta``."""
        F, Jg = self.num_frames, self.Jg
        Td = np.einsum("fab,fjb->fja", T, self.delta.reshape(F, Jg, 3)).reshape(self.n, 3)
        wl = self.settings.laplacian_weight
        rhs = (wl * wl) * np.asarray(self.L.T @ Td)
        if len(self.link_pairs):
            rhs += self._Ct @ (self.link_weights[:, None] ** 2 * self._link_targets(T))
        return rhs, Td

    def _link_targets(self, T: np.ndarray) -> np.ndarray:
        """(p, 3) the differences the links ask for, turned by their frames' ``T_k``."""
        return np.einsum("pab,pb->pa", T[self.link_frames], self.link_vectors)

    def _targets_rhs(self) -> np.ndarray:
        """``U' W^2 u``: the position rows' part of the right-hand side, (n, 3)."""
        rhs = np.asarray(self._Ut @ (self._w2 * self.control_targets)) if \
            len(self.control_vertices) else np.zeros((self.n, 3))
        if self._regularized.any():
            rhs[:, self._regularized] += 1e-6 * self.settings.position_weight ** 2 \
                * self.original[:, self._regularized]
        return rhs

    def energy(self, V: np.ndarray, Td: np.ndarray, gamma: np.ndarray,
               T: np.ndarray | None = None) -> float:
        """Total energy ``w_l^2 E_l + w_u^2 E_p + w_d^2 E_d`` (paper eq. 9), links included."""
        s = self.settings
        el = np.sum((self.L @ V - Td) ** 2)
        ep = float(np.sum(self._w2 * (V[self.control_vertices] - self.control_targets) ** 2))
        ed = np.sum((self.D @ V - gamma) ** 2)
        if len(self.link_pairs) and T is not None:
            r = self._Ct.T @ V - self._link_targets(T)
            ep += float(np.sum(self.link_weights[:, None] ** 2 * r * r))
        return float(s.laplacian_weight ** 2 * el + ep + s.distance_weight ** 2 * ed)

    def solve(self, iterations: int | None = None, track_energy: bool = False,
              warm_start: bool = False, tolerance: float | None = None) -> SolveResult:
        """One update: first solve, then bone-length iterations until converged.

        Parameters
        ----------
        iterations : int, optional
            Maximum bone-length iterations (default: the settings').
        track_energy : bool
            Also record the total energy after each solve (costs ~25%).
        warm_start : bool
            Start the dual correction from where the last solve left it
            (a drag re-solving a nearly equal system converges in a few
            iterations instead of starting over).
        tolerance : float, optional
            Stop below this RDE (default: the settings'; 0 runs every iteration).

        Returns
        -------
        SolveResult
        """
        s = self.settings
        iterations = s.iterations if iterations is None else int(iterations)
        tolerance = s.tolerance if tolerance is None else tolerance
        with single_thread_blas():
            state = self.begin(warm_start, track_energy)
            while state.iterations < iterations and state.rde[-1] > tolerance:
                self.advance(state)
            return self.finish(state)

    def begin(self, warm_start: bool = False, track_energy: bool = False) -> "SolveState":
        """The first solve of an update (Algorithm 1, line 1): the returned state is
        advanced by :meth:`advance` and closed by :meth:`finish`.

        Between steps a caller may move the targets (:meth:`set_targets`) or
        change the rows (:meth:`set_constraints`, a low-rank update): the next
        step solves with them, so an active set or a target correction runs
        inside the one alternation instead of around it.
        """
        factor = self.factor
        t0 = time.perf_counter()
        T, rhs_l, Td = self._rotations_and_rhs()
        gamma = np.einsum("rab,rb->ra", T[self.frame_of_row], self.orig_vectors)
        gamma = _project_lengths(gamma, self.lengths, self.orig_vectors)
        state = SolveState(T, Td, rhs_l, gamma, np.zeros_like(gamma), self._keys_version, t0,
                           track_energy)
        if warm_start and self._gamma is not None and self.settings.dual:
            state.gamma, state.dual = self._gamma.copy(), self._dual.copy()
        self._solve_into(state, factor, state.gamma - state.dual)
        state.s = state.X + state.dual
        return state

    def advance(self, state: "SolveState") -> None:
        """One bone-length iteration (Algorithm 1, lines 4-5) with the dual correction.

        In the form a caller may accelerate: the state's ``s`` (the bone
        vectors plus their scaled dual) is projected onto the bone lengths
        (``gamma``), the dual is what the projection removed, the system is
        solved for ``2 gamma - s`` and the next ``s`` is the new bone vectors
        plus that dual (Douglas-Rachford splitting, the same iterates as
        scaled ADMM on ``D V = gamma``).
        """
        if self.settings.rotation == "fit":
            state.T = self._frame_rotations_fit(state.V)
            state.rhs_l, state.Td = self._laplacian_rhs(state.T)
        elif state.keys_version != self._keys_version:
            state.T, state.rhs_l, state.Td = self._rotations_and_rhs()
            state.keys_version = self._keys_version
        if self.settings.dual:
            state.gamma = _project_lengths(state.s, self.lengths, state.gamma)
            state.dual = state.s - state.gamma
        else:   # the paper's plain alternation
            state.gamma = _project_lengths(state.X, self.lengths, state.gamma)
        self._solve_into(state, self.factor, state.gamma - state.dual)
        state.s = state.X + state.dual
        state.iterations += 1

    def _solve_into(self, state: "SolveState", factor: AxisFactors, bones: np.ndarray) -> None:
        wd2 = self.settings.distance_weight ** 2
        state.V = factor.solve(state.rhs_l + self._targets_rhs() + wd2 * (self._Dt @ bones))
        state.X = self.D @ state.V
        rel = self._relative_errors(state.X)
        state.rde.append(float(self._bone_mean @ rel))
        state.worst = float(rel[self.is_bone_row].max(initial=0.0))
        if state.track_energy:
            state.energy.append(self.energy(state.V, state.Td,
                                            _project_lengths(state.X, self.lengths, state.gamma),
                                            state.T))

    def finish(self, state: "SolveState") -> SolveResult:
        """Check the solution's health, keep the dual for a warm start: the SolveResult."""
        elapsed = time.perf_counter() - state.t0
        self._check_health(state.V)
        if self.settings.dual:   # where the next warm start begins: this solution's projection
            self._gamma = _project_lengths(state.s, self.lengths, state.gamma)
            self._dual = state.s - self._gamma
        else:
            self._gamma, self._dual = state.gamma, state.dual
        verts = state.V.reshape(self.num_frames, self.Jg, 3)
        result = SolveResult(self.carried_positions(verts), verts, state.rde, state.energy,
                             state.T, elapsed, state.iterations)
        self.last = result
        return result

    def _rotations_and_rhs(self):
        """``T_k``, the right-hand side that does not move with the targets, and ``T delta``;
        kept while the keys and the links stay the same (a drag moves only targets)."""
        keys = self.keyed_rotations() if self.settings.rotation != "none" else {}
        frames = sorted(keys)
        signature = (self.settings.rotation, self.settings.laplacian_weight, tuple(frames),
                     self._links_version,
                     np.stack([keys[k] for k in frames]).tobytes() if frames else b"")
        cached = self._rhs_cache
        if cached is not None and cached[0] == signature:
            return cached[1]
        T = np.broadcast_to(np.eye(3), (self.num_frames, 3, 3)).copy() if not keys \
            else slerp_rotations(self.num_frames, keys)
        rhs_l, Td = self._laplacian_rhs(T)
        self._rhs_cache = (signature, (T, rhs_l, Td))
        return T, rhs_l, Td

    def _rotations(self) -> np.ndarray:
        """``T_k`` of every frame from the keys (identity without rotation control)."""
        if self.settings.rotation == "none":
            return np.broadcast_to(np.eye(3), (self.num_frames, 3, 3)).copy()
        return slerp_rotations(self.num_frames, self.keyed_rotations())

    def _check_health(self, V: np.ndarray) -> None:
        """Refuse a solution that is not finite or that diverged (numerical health check).

        Diverged: a vertex moved more than :data:`DIVERGENCE_FACTOR` times the
        scale of the problem (the body's height, the span of the motion, the
        largest displacement asked for) from where it was.
        """
        # one pass over V: a NaN or an infinity makes the largest move non-finite
        moved = float(np.abs(V - self.original).max(initial=0.0))
        if not np.isfinite(moved):
            raise MotionlapError(
                "the solver's solution is not finite (NaN or infinity): the weights, targets or "
                "clip make the system overflow or singular; expected moderate weights and targets")
        if self._motion_scale is None:   # the body and the span of the motion: fixed per graph
            self._motion_scale = max(self.height,
                                     float(np.ptp(self.original, axis=0).max(initial=0.0)))
        scale = self._motion_scale
        if len(self.control_vertices):
            asked = np.abs(self.control_targets - self.original[self.control_vertices])
            scale = max(scale, float(asked.max(initial=0.0)))
        if moved > DIVERGENCE_FACTOR * max(scale, 1e-12):
            raise MotionlapError(
                f"the solver diverged: a joint moved {moved:.3g} units, over "
                f"{DIVERGENCE_FACTOR:g} x the size of the problem ({scale:.3g}); expected "
                "moderate weights and targets")

    def worst_length_error(self, vertices: np.ndarray, bone_vectors: np.ndarray | None = None
                           ) -> float:
        """The largest relative length error of a bone in ``vertices`` (n, 3): the RDE's max.

        ``bone_vectors``: ``D @ vertices``, when already at hand.
        """
        X = self.D @ vertices if bone_vectors is None else bone_vectors
        norm = np.sqrt(np.einsum("ij,ij->i", X, X))
        rel = np.abs(norm / self._safe_lengths - 1.0)
        return float(rel[self.is_bone_row].max(initial=0.0))

    def _relative_errors(self, X: np.ndarray) -> np.ndarray:
        """``| |x_r| / l_r - 1 |`` of every row's vector X (R, 3)."""
        norm = np.sqrt(np.einsum("ij,ij->i", X, X))
        return np.abs(norm / self._safe_lengths - 1.0)

    def _rde(self, X: np.ndarray) -> float:
        return float(self._bone_mean @ self._relative_errors(X))
