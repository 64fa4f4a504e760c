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
import scipy.sparse as sp


# A banded Cholesky costs n * bw^2 flops; on these graphs a sparse one with a
# fill-reducing order is rarely better below this half-bandwidth.
BANDED_MAX = 300

_THREADPOOL_LIMITS = None


def _threadpool_limits():
    """``threadpoolctl.threadpool_limits`` or ``False`` (looked up once)."""
    global _THREADPOOL_LIMITS
    if _THREADPOOL_LIMITS is None:
        try:
            from threadpoolctl import threadpool_limits
            _THREADPOOL_LIMITS = threadpool_limits
        except ImportError:  # optional: without it BLAS keeps its own setting
            _THREADPOOL_LIMITS = False
    return _THREADPOOL_LIMITS


@contextlib.contextmanager
def single_thread_blas():
    """Pin BLAS/LAPACK to one thread (two were slower and erratic here)."""
    limits = _threadpool_limits()
    if not limits:
        yield
        return
    with limits(limits=1, user_api="blas"):
        yield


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
    coo = sp.coo_matrix(A)
    coo.sum_duplicates()
    keep = coo.row >= coo.col
    r, c, v = coo.row[keep], coo.col[keep], coo.data[keep]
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
        # callers that solve in a loop pin BLAS once around it (single_thread_blas)
        return sla.cho_solve_banded((self.cb, True), B, overwrite_b=False, check_finite=False)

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
        Factor of ``A``.
    """

    def __init__(self, base: Factorization):
        self.base = base
        self.n = base.n
        self.kind = base.kind + "+woodbury"
        self.vertices: list[int] = []
        self.coefficients: list[float] = []
        self._Z = np.zeros((self.n, 0))  # A^{-1} E
        self._capacitance_lu = None

    @property
    def rank(self) -> int:
        return len(self.vertices)

    @property
    def nbytes(self) -> int:
        return self.base.nbytes + int(self._Z.nbytes)

    def add(self, vertex: int, coefficient: float) -> None:
        """Add ``coefficient * e_v e_v^T`` to the matrix (one base solve)."""
        e = np.zeros(self.n)
        e[vertex] = 1.0
        z = self.base.solve(e)
        self._Z = np.column_stack([self._Z, z])
        self.vertices.append(int(vertex))
        self.coefficients.append(float(coefficient))
        idx = np.array(self.vertices)
        cap = np.diag(1.0 / np.array(self.coefficients)) + self._Z[idx]
        self._capacitance_lu = sla.lu_factor(cap)

    def solve(self, B: np.ndarray) -> np.ndarray:
        X = self.base.solve(B)
        if not self.vertices:
            return X
        idx = np.array(self.vertices)
        corr = sla.lu_solve(self._capacitance_lu, X[idx])
        return X - self._Z @ corr
