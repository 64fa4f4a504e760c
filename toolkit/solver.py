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
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .errors import MotionlapError
from .factor import (BANDED_MAX, BandedCholesky, Factorization, LowRankUpdated, bandwidth,
                     factorize, lower_band, single_thread_blas)
from .graph import difference_operator, edge_list, laplacian, skeleton_graph, temporal_weights
from .rotations import kabsch, matrix_to_quat, quat_slerp, quat_to_matrix
from .skeleton import Skeleton

ROTATION_MODES = ("none", "slerp", "fit")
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
        objects (:mod:`toolkit.keeping`): more ``U`` rows, firmer than a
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
    distance_weight: float = 20.0
    contact_weight: float = 50.0
    # heavy uniform temporal edges, measured with contacts kept (README, "Results"): with
    # the paper's alpha 10, beta 5 a held foot's displacement switches on and off within a
    # few frames (8x the acceleration change of the best baseline on a walk edit)
    alpha: float = 100.0
    beta: float = 0.0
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

    Examples
    --------
    >>> from toolkit.bvh import read_bvh
    >>> from toolkit.paths import BUNDLED_CLIP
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
                 extra_edges: np.ndarray | None = None):
        t0 = time.perf_counter()
        self.settings = settings or SolverSettings()
        positions = _checked_positions(positions, skeleton)
        self.skeleton = skeleton
        self.graph = skeleton_graph(skeleton, positions)
        self.num_frames = positions.shape[0]
        self.Jg = self.graph.num_vertices
        self.n = self.num_frames * self.Jg
        V0 = positions[:, self.graph.vertex_joint]
        self.original = V0.reshape(self.n, 3)
        self.height = max(skeleton.height(), 1e-12)
        self._build_laplacian(V0, extra_edges)
        self._build_distance_rows(bone_lengths, distances)
        self._build_normal_matrix()
        self.build_s = time.perf_counter() - t0
        self.factor_s = 0.0
        # constraint state
        self.control_vertices = np.zeros(0, dtype=np.int64)
        self.control_weights = np.zeros(0)
        self.control_targets = np.zeros((0, 3))
        self.key_rotations: dict[int, np.ndarray] = {}
        self._kabsch_keys = True
        self._factor: Factorization | None = None
        self._factored_diag: np.ndarray | None = None
        self._regularized = False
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
        self._A0 = sp.csr_matrix(stacked.T @ stacked)
        self._band0: np.ndarray | None = None
        self._Dt = self.D.T.tocsr()
        n_bones = max(int(self.is_bone_row.sum()), 1)
        self._bone_mean = self.is_bone_row / n_bones
        self._safe_lengths = np.where(self.lengths > 0, self.lengths, 1.0)

    # ------------------------------------------------------------------ lookup
    def vertex(self, frame: int, joint: str | int) -> int:
        """Global graph vertex of a joint (name or index) at a frame."""
        j = self.skeleton.index(joint) if isinstance(joint, str) else int(joint)
        return int(frame) * self.Jg + int(self.graph.joint_vertex[j])

    # ------------------------------------------------------------- constraints
    def _diag_of(self, vertices: np.ndarray, weights: np.ndarray) -> np.ndarray:
        diag = np.zeros(self.n)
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
        weights : (m,) float, optional
            Per-constraint weight (default ``position_weight``).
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
        weights = np.asarray(weights, dtype=np.float64).reshape(-1)
        if not (len(vertices) == len(targets) == len(weights)):
            raise ValueError("vertices, targets and weights must have the same length")
        if len(vertices) and (vertices.min() < 0 or vertices.max() >= self.n):
            raise ValueError("control vertex out of range")
        if not np.isfinite(targets).all():
            raise ValueError("targets contain NaN or infinity")
        self.control_vertices, self.control_targets, self.control_weights = \
            vertices, targets, weights
        self.key_rotations = dict(key_rotations or {})
        self._kabsch_keys = kabsch_keys
        diag = self._diag_of(vertices, weights)
        if self._factor is not None and self._factored_diag is not None:
            changed = np.flatnonzero(diag != self._factored_diag)
            if not changed.size:
                return
            low_rank = self._factor if isinstance(self._factor, LowRankUpdated) else None
            if len(vertices) and low_rank is not None and \
                    low_rank.rank + changed.size <= max_low_rank:
                for v in changed:
                    low_rank.add(int(v), float(diag[v] - self._factored_diag[v]))
                self._factored_diag = diag
                return
        self._refactor(diag)

    def _refactor(self, diag: np.ndarray) -> None:
        t0 = time.perf_counter()
        self._regularized = not np.any(diag > 0)
        if self._regularized:
            # nothing pins the graph: a faint pull to the original fixes the translation
            diag = np.full(self.n, 1e-6 * self.settings.position_weight ** 2)
        with single_thread_blas():
            if self._band0 is None and bandwidth(self._A0) <= BANDED_MAX:
                self._band0 = lower_band(self._A0)
            if self._band0 is not None:
                band = self._band0.copy()
                band[0] += diag
                base = BandedCholesky(band=band)
            else:
                base = factorize(self._A0 + sp.diags(diag))
            self._factor = LowRankUpdated(base)
        self._factored_diag = diag if not self._regularized else np.zeros(self.n)
        self.factor_s = time.perf_counter() - t0

    def normal_matrix(self) -> sp.csr_matrix:
        """``w_l^2 L'L + w_d^2 D'D + w_u^2 U'U`` of the current constraints: (n, n) sparse."""
        return sp.csr_matrix(self._A0 + sp.diags(self._diag_of(self.control_vertices,
                                                               self.control_weights)))

    def set_targets(self, targets: np.ndarray) -> None:
        """Move the targets of the current control vertices (no refactor)."""
        targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
        if targets.shape != self.control_targets.shape:
            raise ValueError("set_targets keeps the constraint set: same number of targets")
        self.control_targets = targets

    @property
    def factor(self) -> Factorization:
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
        F, Jg = self.num_frames, self.Jg
        Td = np.einsum("fab,fjb->fja", T, self.delta.reshape(F, Jg, 3)).reshape(self.n, 3)
        wl = self.settings.laplacian_weight
        return (wl * wl) * np.asarray(self.L.T @ Td), Td

    def energy(self, V: np.ndarray, Td: np.ndarray, gamma: np.ndarray) -> float:
        """Total energy ``w_l^2 E_l + w_u^2 E_p + w_d^2 E_d`` (paper eq. 9)."""
        s = self.settings
        el = np.sum((self.L @ V - Td) ** 2)
        ep = np.sum(self.control_weights[:, None] ** 2 / s.position_weight ** 2
                    * (V[self.control_vertices] - self.control_targets) ** 2) \
            if len(self.control_vertices) else 0.0
        ed = np.sum((self.D @ V - gamma) ** 2)
        return float(s.laplacian_weight ** 2 * el + s.position_weight ** 2 * ep
                     + s.distance_weight ** 2 * ed)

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
            (an active set re-solving a nearly equal system converges in a
            few iterations instead of starting over).
        tolerance : float, optional
            Stop below this RDE (default: the settings'; 0 runs every iteration).

        Returns
        -------
        SolveResult
        """
        with single_thread_blas():
            return self._solve(iterations, track_energy, warm_start, tolerance)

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

    def worst_length_error(self, vertices: np.ndarray) -> float:
        """The largest relative length error of a bone in ``vertices`` (n, 3): the RDE's max."""
        X = self.D @ vertices
        norm = np.sqrt(np.einsum("ij,ij->i", X, X))
        rel = np.abs(norm / self._safe_lengths - 1.0)
        return float(rel[self.is_bone_row].max(initial=0.0))

    def _rde(self, X: np.ndarray) -> float:
        norm = np.sqrt(np.einsum("ij,ij->i", X, X))
        return float(self._bone_mean @ np.abs(norm / self._safe_lengths - 1.0))

    def _solve(self, iterations: int | None, track_energy: bool,
               warm_start: bool = False, tolerance: float | None = None) -> SolveResult:
        s = self.settings
        iterations = s.iterations if iterations is None else int(iterations)
        tolerance = s.tolerance if tolerance is None else tolerance
        factor = self.factor
        t0 = time.perf_counter()
        F, Jg = self.num_frames, self.Jg
        wd2 = s.distance_weight ** 2
        if s.rotation == "none":
            T = np.broadcast_to(np.eye(3), (F, 3, 3)).copy()
        else:
            T = slerp_rotations(F, self.keyed_rotations())
        rhs_l, Td = self._laplacian_rhs(T)
        rhs_u = np.zeros((self.n, 3))
        if len(self.control_vertices):
            np.add.at(rhs_u, self.control_vertices,
                      self.control_weights[:, None] ** 2 * self.control_targets)
        if self._regularized:
            rhs_u = rhs_u + 1e-6 * s.position_weight ** 2 * self.original
        gamma = np.einsum("rab,rb->ra", T[self.frame_of_row], self.orig_vectors)
        gamma = _project_lengths(gamma, self.lengths, self.orig_vectors)
        dual = np.zeros_like(gamma)
        if warm_start and self._dual is not None and self.settings.dual:
            gamma, dual = self._gamma.copy(), self._dual.copy()
        Dt = self._Dt
        V = factor.solve(rhs_l + rhs_u + wd2 * (Dt @ (gamma - dual)))
        X = self.D @ V
        rde = [self._rde(X)]
        energy = [self.energy(V, Td, gamma)] if track_energy else []
        done = 0
        for _ in range(iterations):
            if rde[-1] <= tolerance:
                break
            if s.rotation == "fit":
                T = self._frame_rotations_fit(V)
                rhs_l, Td = self._laplacian_rhs(T)
            gamma = _project_lengths(X + dual, self.lengths, gamma)
            if s.dual:
                dual = dual + X - gamma
            V = factor.solve(rhs_l + rhs_u + wd2 * (Dt @ (gamma - dual)))
            X = self.D @ V
            rde.append(self._rde(X))
            if track_energy:
                energy.append(self.energy(V, Td, _project_lengths(X, self.lengths, gamma)))
            done += 1
        elapsed = time.perf_counter() - t0
        self._check_health(V)
        self._gamma, self._dual = gamma, dual
        verts = V.reshape(F, Jg, 3)
        result = SolveResult(verts[:, self.graph.joint_vertex], verts, rde, energy, T, elapsed,
                             done)
        self.last = result
        return result
