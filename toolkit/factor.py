"""Factor once, solve many times: the symmetric positive definite solvers.

The normal matrix of the editing system depends on the graph, the weights and
*which* vertices are constrained, never on where the targets are, so it is
factored once per constraint set and every drag is back-substitution. With
frame-major numbering the matrix is banded; a banded Cholesky (LAPACK
``dpbtrf``) is then the fastest choice. Graphs that are not banded (edges
between distant frames) fall back to a sparse factorization.

Adding or removing control vertices during a drag changes the matrix by a
low-rank term; :class:`LowRankUpdated` applies it with the Woodbury identity
on the cached factor instead of refactoring.
"""
from __future__ import annotations

import contextlib

import numpy as np
import scipy.linalg as sla
from scipy.linalg.lapack import dpbtrs as _dpbtrs
import scipy.sparse as sp


# A banded Cholesky costs n * bw^2 flops; on these graphs a sparse one with a
# fill-reducing order is rarely better below this half-bandwidth.
BANDED_MAX = 300

_BLAS_CONTROLLER = None


def _blas_controller():
    """A ``threadpoolctl.ThreadpoolController`` (found once: finding the libraries costs
    milliseconds, more than a small solve) or ``False``."""
    global _BLAS_CONTROLLER
    if _BLAS_CONTROLLER is None:
        try:
            from threadpoolctl import ThreadpoolController
            _BLAS_CONTROLLER = ThreadpoolController()
        except ImportError:  # optional: without it BLAS keeps its own setting
            _BLAS_CONTROLLER = False
    return _BLAS_CONTROLLER


_PINNED = 0


@contextlib.contextmanager
def single_thread_blas():
    """Pin BLAS/LAPACK to one thread (two were slower and erratic here); re-entrant."""
    global _PINNED
    controller = _blas_controller()
    if not controller or _PINNED:
        yield
        return
    _PINNED += 1
    try:
        with controller.limit(limits=1, user_api="blas"):
            yield
    finally:
        _PINNED -= 1


def bandwidth(A: sp.spmatrix) -> int:
    """Lower half-bandwidth of a sparse matrix."""
    coo = A.tocoo()
    if coo.nnz == 0:
        return 0
    return int(np.max(np.abs(coo.row - coo.col)))


def lower_band(A: sp.spmatrix) -> np.ndarray:
    """Lower band storage ``ab[i - j, j] = A[i, j]`` (LAPACK) of a sparse matrix.

    Parameters
    ----------
    A : (n, n) sparse, symmetric

    Returns
    -------
    ab : (bandwidth + 1, n) float
    """
    A = sp.csr_matrix(A)
    A.sum_duplicates()
    rows = np.repeat(np.arange(A.shape[0]), np.diff(A.indptr))
    keep = rows >= A.indices
    r, c, v = rows[keep], A.indices[keep], A.data[keep]
    bw = int(np.max(r - c)) if len(r) else 0
    ab = np.zeros((bw + 1, A.shape[0]))
    ab[r - c, c] = v
    return ab


class Factorization:
    """Interface: ``solve(B)`` for ``B`` of shape (n,) or (n, k)."""

    n: int
    kind: str

    def solve(self, B: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def nbytes(self) -> int:
        """Bytes of the stored factor (what a solve must read, twice)."""
        raise NotImplementedError


class BandedCholesky(Factorization):
    """Cholesky of a banded SPD matrix in LAPACK lower band storage.

    Parameters
    ----------
    A : (n, n) sparse, symmetric positive definite
    """

    kind = "banded-cholesky"

    def __init__(self, A: sp.spmatrix | None = None, band: np.ndarray | None = None):
        if band is None:
            band = lower_band(A)
        self.n = band.shape[1]
        self.bandwidth = band.shape[0] - 1
        self.cb = sla.cholesky_banded(band, lower=True, overwrite_ab=True, check_finite=False)

    def solve(self, B: np.ndarray) -> np.ndarray:
        # callers that solve in a loop pin BLAS once around it (single_thread_blas); LAPACK's
        # dpbtrs directly: scipy's wrapper checks cost as much as a small solve
        B = np.asarray(B, dtype=np.float64)
        X, info = _dpbtrs(self.cb, B if B.ndim == 2 else B[:, None], lower=1)
        if info != 0:  # pragma: no cover - LAPACK rejects its own factor's shape
            raise ValueError(f"dpbtrs failed (info {info})")
        return X if B.ndim == 2 else X[:, 0]

    @property
    def nbytes(self) -> int:
        return int(self.cb.nbytes)


class SparseLU(Factorization):
    """Sparse LU (SuperLU, fill-reducing column order) for non-banded graphs.

    Also the skinning layer's solver (the laplacian method's normal matrix is
    not banded in the mesh's vertex order).
    """

    kind = "sparse-lu"
    #: SuperLU's triangular solves slow down more than linearly with the number
    #: of right-hand sides (13k rows: 3 columns 7 ms, 90 columns 1.1 s,
    #: measured), so wider right-hand sides are solved this many columns at a time
    COLUMNS_PER_SOLVE = 3

    def __init__(self, A: sp.spmatrix):
        from scipy.sparse.linalg import splu

        self.n = A.shape[0]
        self.lu = splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A",
                       options={"SymmetricMode": True})

    def solve(self, B: np.ndarray) -> np.ndarray:
        B = np.asarray(B, dtype=np.float64)
        k = self.COLUMNS_PER_SOLVE
        if B.ndim == 1 or B.shape[1] <= k:
            return self.lu.solve(B)
        return np.concatenate([self.lu.solve(B[:, c:c + k]) for c in range(0, B.shape[1], k)],
                              axis=1)

    @property
    def nbytes(self) -> int:
        return int((self.lu.L.nnz + self.lu.U.nnz) * 12)


def factorize(A: sp.spmatrix, prefer: str = "auto") -> Factorization:
    """Factor an SPD matrix with the best available method.

    Parameters
    ----------
    A : (n, n) sparse, symmetric positive definite
    prefer : {"auto", "banded", "lu"}
        ``auto`` takes the banded Cholesky when the band holds the matrix
        compactly (bandwidth^2 * n small), else the sparse LU.

    Returns
    -------
    Factorization
    """
    A = sp.csr_matrix(A)
    n = A.shape[0]
    if prefer == "banded":
        return BandedCholesky(A)
    if prefer == "lu":
        return SparseLU(A)
    bw = bandwidth(A)
    if bw <= BANDED_MAX or bw * bw * n < 5e9:
        return BandedCholesky(A)
    return SparseLU(A)


class LowRankUpdated(Factorization):
    """``(A + E C E^T)^{-1}`` from a factor of ``A`` (Woodbury identity).

    ``E`` selects vertices (columns of the identity), ``C`` is diagonal: this
    is exactly what adding (``c > 0``) or removing (``c < 0``) a control
    vertex does to the normal matrix.

    Parameters
    ----------
    base : Factorization
        Factor of ``A`` (may be shared with other updated factors: it is only read).
    """

    def __init__(self, base: Factorization):
        self.base = base
        self.n = base.n
        self.kind = base.kind + "+woodbury"
        self.vertices: list[int] = []
        self.coefficients: list[float] = []
        self._Z = np.zeros((self.n, 0))  # A^{-1} E
        self._capacitance_lu = None
        self._idx = np.zeros(0, dtype=np.int64)

    @property
    def rank(self) -> int:
        return len(self.vertices)

    @property
    def nbytes(self) -> int:
        return self.base.nbytes + int(self._Z.nbytes)

    def copy(self) -> "LowRankUpdated":
        """The same factor (the base shared), to be updated on its own."""
        out = LowRankUpdated(self.base)
        out.vertices, out.coefficients = list(self.vertices), list(self.coefficients)
        out._Z, out._capacitance_lu, out._idx = self._Z, self._capacitance_lu, self._idx
        return out

    def add(self, vertex: int, coefficient: float) -> None:
        """Add ``coefficient * e_v e_v^T`` to the matrix (one base solve)."""
        self.add_many(np.array([vertex]), np.array([coefficient]))

    def add_many(self, vertices: np.ndarray, coefficients: np.ndarray) -> None:
        """Add ``sum_i c_i e_{v_i} e_{v_i}^T`` (one base solve with a column per vertex)."""
        vertices = np.asarray(vertices, dtype=np.int64).reshape(-1)
        if not len(vertices):
            return
        E = np.zeros((self.n, len(vertices)))
        E[vertices, np.arange(len(vertices))] = 1.0
        self._Z = np.concatenate([self._Z, self.base.solve(E).reshape(self.n, -1)], axis=1)
        self.vertices += [int(v) for v in vertices]
        self.coefficients += [float(c) for c in np.asarray(coefficients).reshape(-1)]
        self._idx = np.array(self.vertices, dtype=np.int64)
        cap = np.diag(1.0 / np.array(self.coefficients)) + self._Z[self._idx]
        self._capacitance_lu = sla.lu_factor(cap)

    def solve(self, B: np.ndarray) -> np.ndarray:
        return self.correct(self.base.solve(B))

    def correct(self, X: np.ndarray) -> np.ndarray:
        """The Woodbury correction of a base solution ``X = A^{-1} B``."""
        if not self.vertices:
            return X
        corr = sla.lu_solve(self._capacitance_lu, X[self._idx])
        return X - self._Z @ corr


class AxisFactors:
    """One factor per coordinate axis of ``A + diag(d_a)``, sharing what they can.

    The editing system is separable by coordinate: x, y and z see the same
    graph and differ only in which rows hold them (a height row holds the up
    axis alone). Axes with equal diagonals share one factor; a few vertices
    added to or removed from an axis are a low-rank update of its factor
    (:class:`LowRankUpdated`, the base shared), more are a refactor of that
    axis (axes with equal diagonals still share it).

    Parameters
    ----------
    make_base : callable (d (n,) float) -> Factorization
        Factors ``A + diag(d)``.
    diag : (n, 3) float
        The diagonal of each axis to start from.
    max_low_rank : int
        An axis whose factor would differ from its base in more vertices is refactored.
    """

    def __init__(self, make_base, diag: np.ndarray, max_low_rank: int = 24):
        self.make_base = make_base
        self.max_low_rank = int(max_low_rank)
        self.diag = np.array(diag, dtype=np.float64)
        self.n = self.diag.shape[0]
        self.factor_count = 0
        self.axes: list[LowRankUpdated] = [None, None, None]
        # the diagonal all axes share, factored once; an axis differing from it in a few
        # vertices (the height rows of the up axis) is a low-rank update of that factor
        common = self.diag.min(axis=1)
        extra = [np.flatnonzero(self.diag[:, a] != common) for a in range(3)]
        few = [a for a in range(3) if len(extra[a]) <= self.max_low_rank]
        if few:
            base = LowRankUpdated(self.make_base(common))
            self.factor_count += 1
            for a in few:
                self.axes[a] = base
            self.diag[:, few] = common[:, None]
            self.update(np.where(np.isin(np.arange(3), few)[None], diag, self.diag))
        rest = [a for a in range(3) if a not in few]
        if rest:
            self._refactor(rest)

    def _refactor(self, axes) -> None:
        for group in self._equal_groups(axes):
            f = LowRankUpdated(self.make_base(self.diag[:, group[0]]))
            self.factor_count += 1
            for a in group:
                self.axes[a] = f

    def _equal_groups(self, axes) -> list[list[int]]:
        groups: list[list[int]] = []
        for a in axes:
            for g in groups:
                if np.array_equal(self.diag[:, g[0]], self.diag[:, a]):
                    g.append(a)
                    break
            else:
                groups.append([a])
        return groups

    @property
    def kind(self) -> str:
        return self.axes[0].kind

    @property
    def rank(self) -> int:
        return max(f.rank for f in self.axes)

    @property
    def base(self) -> Factorization:
        return self.axes[0].base

    @property
    def nbytes(self) -> int:
        return sum(f.nbytes for f in {id(f): f for f in self.axes}.values())

    def update(self, diag: np.ndarray) -> None:
        """Take a new diagonal per axis: low-rank updates where few vertices change."""
        diag = np.asarray(diag, dtype=np.float64)
        old = self.diag
        self.diag = diag.copy()
        refactor = []
        done: dict[tuple, LowRankUpdated] = {}   # (old factor, change) -> the updated factor
        for a in range(3):
            changed = np.flatnonzero(diag[:, a] != old[:, a])
            f = self.axes[a]
            if not len(changed):
                continue
            if f.rank + len(changed) > self.max_low_rank:
                refactor.append(a)
                continue
            delta = diag[changed, a] - old[changed, a]
            key = (id(f), changed.tobytes(), delta.tobytes())
            if key not in done:
                shared = any(self.axes[b] is f for b in range(3) if b != a)
                g = f.copy() if shared else f
                g.add_many(changed, delta)
                done[key] = g
            self.axes[a] = done[key]
        if refactor:
            self._refactor(refactor)

    def solve(self, B: np.ndarray) -> np.ndarray:
        """``X`` (n, 3) with every column solved by its axis's factor (one base solve for
        the columns that share a base, then each axis's low-rank correction)."""
        bases: dict[int, list[int]] = {}
        for a, f in enumerate(self.axes):
            bases.setdefault(id(f.base), []).append(a)
        if len(bases) == 1:
            X = self.axes[0].base.solve(B)
        else:
            X = np.empty_like(B, dtype=np.float64)
            for cols in bases.values():
                X[:, cols] = self.axes[cols[0]].base.solve(np.ascontiguousarray(B[:, cols]))
        wrappers: dict[int, list[int]] = {}
        for a, f in enumerate(self.axes):
            if f.rank:
                wrappers.setdefault(id(f), []).append(a)
        for cols in wrappers.values():
            X[:, cols] = self.axes[cols[0]].correct(X[:, cols])
        return X
