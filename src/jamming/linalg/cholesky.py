"""Multifrontal sparse Cholesky K = L L^T over a nested-dissection tree, with LAPACK fronts.

Each node t of the tree (``jamming.linalg.ordering``) owns a contiguous range of pivots
in the dissection order. Its frontal matrix couples those pivots with the later ones they
reach after elimination (the node's *update set*: the rows of K below the pivots, and the
update sets of its children). A front is three dense Fortran blocks (pivots x pivots,
update x pivots, update x update); the children's update matrices are added in, and then
LAPACK ``dpotrf`` / BLAS ``dtrsm`` / ``dsyrk`` (lower triangles only) give the node's
columns of L and the update matrix passed to the parent. All the floating-point work is
BLAS-3, which is what SuperLU's column kernels lack: on the d = 5 contact networks the
fill is 30 % of a dense triangle, so the factor runs at dense-LAPACK speed.

A front whose pivot block is not positive definite raises :class:`NotPositiveDefinite`
with the global pivot, the caller's evidence of a singular (floppy) K.

With ``indefinite=True`` the same tree gives a block L D L^T of a symmetric matrix that
need not be positive (the Newton matrix of a packing that is a saddle): each pivot
block A is factored by LAPACK ``dsytrf`` (Bunch-Kaufman, pivoting inside the block
only), the update is C - B A^-1 B^T, and ``negative`` counts the negative eigenvalues
of the matrix (Sylvester: the inertia of K is the sum of those of the pivot blocks,
each read off its 1 x 1 and 2 x 2 blocks of D). A singular pivot block raises
:class:`SingularPivotBlock`. Pivoting stays inside a front (no delayed pivots), as
stable as the diagonal pivoting of SuperLU's symmetric mode that it replaces, or more.

This module must not know about contacts or R: it factors a symmetric matrix.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp
from scipy.linalg.blas import dsyrk, dtrsm
from scipy.linalg.lapack import dpotrf, dsytrf, dsytrs


class NotPositiveDefinite(ArithmeticError):
    """dpotrf met a non-positive pivot: the matrix is singular or indefinite."""

    def __init__(self, pivot: int):
        super().__init__(f"matrix is not positive definite (pivot {pivot} of the dissection order)")
        self.pivot = pivot


class SingularPivotBlock(RuntimeError):
    """dsytrf met an exactly singular pivot block (indefinite mode)."""

    def __init__(self, pivot: int):
        super().__init__(f"matrix is singular (pivot {pivot} of the dissection order)")
        self.pivot = pivot


def negative_eigenvalues(ldu: np.ndarray, ipiv: np.ndarray) -> int:
    """Negative eigenvalues of a matrix from its ``dsytrf`` (lower) factor: those of D,
    whose 1 x 1 blocks have ipiv > 0 and 2 x 2 blocks two equal negative ipiv."""
    count, k, n = 0, 0, ipiv.size
    while k < n:
        if ipiv[k] > 0 or k + 1 == n:
            count += ldu[k, k] < 0
            k += 1
        else:
            a, b, c = ldu[k, k], ldu[k + 1, k], ldu[k + 1, k + 1]
            det = a * c - b * b
            count += 1 if det < 0 else (2 if a + c < 0 else 0)
            k += 2
    return int(count)


def _structure(Kp: sp.csc_matrix, start: np.ndarray, parent: np.ndarray) -> list[np.ndarray]:
    """Update set of every node (sorted global indices beyond its pivots)."""
    n_nodes = parent.size
    children: list[list[int]] = [[] for _ in range(n_nodes)]
    for t, p in enumerate(parent):
        if p >= 0:
            children[p].append(t)
    update: list[np.ndarray] = []
    for t in range(n_nodes):
        s, e = start[t], start[t + 1]
        rows = Kp.indices[Kp.indptr[s] : Kp.indptr[e]]
        parts = [rows[rows >= e]] + [u[u >= e] for u in (update[c] for c in children[t])]
        update.append(np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int64))
    return update


@numba.njit(cache=True)
def extend_add_kernel(block, ld_block, rows, cols, C, ld_C, row0, col0, lower):
    """block[rows[i], cols[j]] += C[row0 + i, col0 + j] (both column-major, flat with
    leading dimensions); with ``lower`` only for i >= j."""
    for j in range(cols.size):
        base = cols[j] * ld_block
        source = (col0 + j) * ld_C + row0
        for i in range(j if lower else 0, rows.size):
            block[base + rows[i]] += C[source + i]


def extend_add(block, rows, cols, C, row0, col0, lower):
    """Scatter-add a child's update matrix C (from row0, col0 on) into a front block.

    ``block[rows[i], cols[j]] += C[row0 + i, col0 + j]``, lower triangle only with ``lower``.
    Both are Fortran arrays; flat views give the Numba kernel one signature (numpy's
    ``np.ix_`` gather-add took 60 % of the factor time at d = 5, N = 4096).
    """
    extend_add_kernel(
        block.ravel(order="F"),
        block.shape[0],
        np.ascontiguousarray(rows, dtype=np.int64),
        np.ascontiguousarray(cols, dtype=np.int64),
        C.ravel(order="F"),
        C.shape[0],
        int(row0),
        int(col0),
        bool(lower),
    )


class MultifrontalCholesky:
    """L L^T of a symmetric positive definite sparse matrix, in the order of ``perm``
    (with ``indefinite``: L D L^T of a symmetric matrix, and ``negative``, the number
    of its negative eigenvalues; 0 for a Cholesky).

    ``perm`` lists the rows of ``K`` in elimination order; ``start`` and ``parent`` give the
    tree on that order (node t owns positions start[t]:start[t+1]; parent[t] > t or -1).
    ``solve(B)`` solves K X = B for a vector or an (n, m) block.
    """

    def __init__(self, K, perm, start, parent, indefinite: bool = False):
        K = sp.csc_matrix(K, dtype=np.float64)
        n = K.shape[0]
        self.n = n
        self.perm = np.asarray(perm, dtype=np.int64)
        self.start = np.asarray(start, dtype=np.int64)
        self.parent = np.asarray(parent, dtype=np.int64)
        if self.perm.size != n or self.start[-1] != n:
            raise ValueError(f"perm and start must cover all {n} rows of K")
        nodes = np.arange(self.parent.size)
        if np.any((self.parent >= 0) & (self.parent <= nodes)):
            raise ValueError("parent must be -1 or a later node (children before parents)")
        Kp = K[self.perm][:, self.perm].tocsc()
        Kp.sort_indices()
        self.update = _structure(Kp, self.start, self.parent)
        self.nnz = 0
        self.flops = 0.0
        self.indefinite = bool(indefinite)
        self.negative = 0
        self._pivot_blocks: list = []
        self._below_blocks: list[np.ndarray] = []
        self._factor(Kp)

    def _factor(self, Kp):
        pending: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        children: list[list[int]] = [[] for _ in range(self.parent.size)]
        for t, p in enumerate(self.parent):
            if p >= 0:
                children[p].append(t)
        for t in range(self.parent.size):
            s, e = int(self.start[t]), int(self.start[t + 1])
            U = self.update[t]
            p, u = e - s, U.size
            FPP = np.zeros((p, p), order="F")
            FUP = np.zeros((u, p), order="F")
            FUU = np.zeros((u, u), order="F")
            lo, hi = Kp.indptr[s], Kp.indptr[e]
            rows = Kp.indices[lo:hi]
            cols = np.repeat(np.arange(p), np.diff(Kp.indptr[s : e + 1]))
            vals = Kp.data[lo:hi]
            inside = (rows >= s) & (rows < e)
            FPP[rows[inside] - s, cols[inside]] = vals[inside]
            below = rows >= e
            FUP[np.searchsorted(U, rows[below]), cols[below]] = vals[below]
            for c in children[t]:
                Uc, C = pending.pop(c)
                k = int(np.searchsorted(Uc, e))  # the first k of Uc are pivots of t
                if k and Uc[0] < s:
                    raise ValueError(
                        f"node {c} reaches row {Uc[0]} before the pivots of its parent {t}"
                        " (not a valid assembly tree)"
                    )
                piv, upd = Uc[:k] - s, np.searchsorted(U, Uc[k:])
                if k:
                    extend_add(FPP, piv, piv, C, 0, 0, True)
                    extend_add(FUP, upd, piv, C, k, 0, False)
                if Uc.size > k:
                    extend_add(FUU, upd, upd, C, k, k, True)
                del C
            L, info = FPP, 0
            if p:
                L, info = dpotrf(FPP, lower=1, clean=0, overwrite_a=not self.indefinite)
                if info != 0 and not self.indefinite:
                    raise NotPositiveDefinite(s + info - 1 if info > 0 else s)
            if info != 0:  # an indefinite pivot block: L D L^T (most blocks are positive)
                L, FUU = self._pivot_ldl(FPP, FUP, FUU, s)
            elif u and p:
                FUP = dtrsm(1.0, L, FUP, side=1, lower=1, trans_a=1, overwrite_b=1)
                FUU = dsyrk(-1.0, FUP, beta=1.0, c=FUU, trans=0, lower=1, overwrite_c=1)
            if self.parent[t] >= 0:
                # Every child leaves an update for its parent, even an empty one: a node
                # without pivots (the pinned particle 0 alone in a leaf) or not coupled to
                # anything later (a part that does not touch its separator) still appears
                # in its parent's child list.
                pending[t] = (U, FUU)
            self._pivot_blocks.append(L)
            self._below_blocks.append(FUP)
            self.nnz += p * (p + 1) // 2 + u * p
            self.flops += p**3 / 3.0 + u * p**2 + u**2 * p

    def _pivot_ldl(self, FPP, FUP, FUU, s):
        """Indefinite mode: A = FPP by dsytrf, FUU - B A^-1 B^T (B = FUP kept as is)."""
        if FPP.shape[0] == 0:
            return (FPP, np.zeros(0, np.int32)), FUU
        ldu, ipiv, info = dsytrf(FPP, lower=1, overwrite_a=1)
        if info > 0:
            raise SingularPivotBlock(s + info - 1)
        self.negative += negative_eigenvalues(ldu, ipiv)
        if FUP.shape[0]:
            W, _ = dsytrs(ldu, ipiv, FUP.T, lower=1)  # A^-1 B^T, p x u
            FUU -= FUP @ W
        return (ldu, ipiv), FUU

    def _pivot_solve(self, t: int, X: np.ndarray) -> np.ndarray:
        ldu, ipiv = self._pivot_blocks[t]
        return dsytrs(ldu, ipiv, X, lower=1)[0]

    def _is_ldl(self, t: int) -> bool:
        return isinstance(self._pivot_blocks[t], tuple)

    def solve(self, B: np.ndarray) -> np.ndarray:
        """X with K X = B (B of shape (n,) or (n, m))."""
        B = np.asarray(B, dtype=np.float64)
        vector = B.ndim == 1
        X = np.array(B.reshape(self.n, -1)[self.perm], order="C")
        # A Cholesky node stores L and B L^-T, an L D L^T node (indefinite mode) its
        # factor and B itself. Forward: y_t = L^-1 b_t, b_U -= (B L^-T) y_t, or
        # z_t = A^-1 b_t, b_U -= B z_t; backward: x_t = L^-T (y_t - (B L^-T)^T x_U), or
        # x_t = z_t - A^-1 B^T x_U.
        for t in range(self.parent.size):
            s, e = self.start[t], self.start[t + 1]
            if e == s:
                continue
            if self._is_ldl(t):
                X[s:e] = self._pivot_solve(t, X[s:e])
            else:
                X[s:e] = dtrsm(1.0, self._pivot_blocks[t], X[s:e], lower=1)
            if self.update[t].size:
                X[self.update[t]] -= self._below_blocks[t] @ X[s:e]
        for t in range(self.parent.size - 1, -1, -1):
            s, e = self.start[t], self.start[t + 1]
            if e == s:
                continue
            has_update = self.update[t].size > 0
            if self._is_ldl(t):
                if has_update:
                    BX = self._below_blocks[t].T @ X[self.update[t]]
                    X[s:e] -= self._pivot_solve(t, BX)
                continue
            Z = X[s:e]
            if has_update:
                Z = Z - self._below_blocks[t].T @ X[self.update[t]]
            X[s:e] = dtrsm(1.0, self._pivot_blocks[t], Z, lower=1, trans_a=1)
        out = np.empty_like(X)
        out[self.perm] = X
        return out.ravel() if vector else out
