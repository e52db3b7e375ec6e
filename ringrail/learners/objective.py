"""Shared pieces of the trajectory optimisers: difference operators, the banded
quadratic part of an objective, and its Cholesky preconditioner.

All trajectories here are (T, Q) arrays on a uniform grid of normalised time with step
h = 1 / (T - 1). Quadratic terms that are the same for every dimension form the banded
T x T matrix A = a I + c1 D1^T W D1 + c2 D2^T D2 (D1, D2: first and second differences,
W diagonal), so A = L L^T is factored once in O(T) (:func:`scipy.linalg.cholesky_banded`)
and reused both for the exact minimiser of the quadratic part (the optimiser's start)
and as a change of variables X = L^-T u, in which the quadratic part has identity
Hessian: L-BFGS then only has to resolve the non-quadratic terms, and the iteration
count no longer grows with T or with the smoothing weight.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_solve_banded, cholesky_banded, solve_banded

__all__ = ["diff1", "diff1_T", "diff2", "diff2_T", "BandedQuadratic"]


def diff1(X):
    """First differences, (T, Q) -> (T-1, Q)."""
    return X[1:] - X[:-1]


def diff1_T(G, T):
    """Adjoint of :func:`diff1`: (T-1, Q) -> (T, Q)."""
    out = np.zeros((T,) + G.shape[1:])
    out[1:] += G
    out[:-1] -= G
    return out


def diff2(X):
    """Second differences, (T, Q) -> (T-2, Q)."""
    return X[2:] - 2.0 * X[1:-1] + X[:-2]


def diff2_T(G, T):
    """Adjoint of :func:`diff2`: (T-2, Q) -> (T, Q)."""
    out = np.zeros((T,) + G.shape[1:])
    out[2:] += G
    out[1:-1] -= 2.0 * G
    out[:-2] += G
    return out


class BandedQuadratic:
    """A = diag(a) + c1 D1^T diag(w) D1 + c2 D2^T D2 in lower banded form, factored.

    Args:
        a: shape (T,) or scalar, >= 0.
        c1: weight of the first-difference term.
        w: shape (T-1,) weights of the first differences (or None for ones).
        c2: weight of the second-difference term.

    Raises:
        numpy.linalg.LinAlgError: A is not positive definite (e.g. every weight zero).
    """

    def __init__(self, T: int, a, c1: float = 0.0, w=None, c2: float = 0.0):
        self.T = T
        ab = np.zeros((3, T))
        ab[0] += np.broadcast_to(np.asarray(a, float), (T,))
        if T >= 2 and c1:
            w = np.ones(T - 1) if w is None else np.asarray(w, float)
            # D1^T W D1: diagonal w_{i-1} + w_i, sub-diagonal -w_i.
            ab[0, :-1] += c1 * w
            ab[0, 1:] += c1 * w
            ab[1, :-1] -= c1 * w
        if T >= 3 and c2:
            # D2^T D2 from the rows [1, -2, 1] at offsets i, i+1, i+2.
            ones = np.ones(T - 2)
            ab[0, :-2] += c2 * ones
            ab[0, 1:-1] += 4.0 * c2 * ones
            ab[0, 2:] += c2 * ones
            ab[1, :-2] += -2.0 * c2 * ones
            ab[1, 1:-1] += -2.0 * c2 * ones
            ab[2, :-2] += c2 * ones
        self.ab = ab
        self.chol = cholesky_banded(ab, lower=True)

    def matvec(self, X):
        """A @ X for X of shape (T, Q)."""
        ab = self.ab
        out = ab[0][:, None] * X
        out[1:] += ab[1, :-1, None] * X[:-1]
        out[:-1] += ab[1, :-1, None] * X[1:]
        out[2:] += ab[2, :-2, None] * X[:-2]
        out[:-2] += ab[2, :-2, None] * X[2:]
        return out

    def solve(self, B):
        """A^-1 B, B of shape (T, Q)."""
        return cho_solve_banded((self.chol, True), B)

    def to_x(self, U):
        """X = L^-T U."""
        # Upper banded form of L^T: row 2 - k holds L's k-th sub-diagonal shifted by k.
        T = self.T
        up = np.zeros_like(self.chol)
        for k in range(3):
            up[2 - k, k:] = self.chol[k, : T - k]
        return solve_banded((0, 2), up, U)

    def to_u(self, X):
        """U = L^T X."""
        L = self.chol
        out = L[0][:, None] * X
        out[:-1] += L[1, :-1, None] * X[1:]
        out[:-2] += L[2, :-2, None] * X[2:]
        return out

    def grad_to_u(self, G):
        """Gradient w.r.t. U from the gradient w.r.t. X: L^-1 G."""
        return solve_banded((2, 0), self.chol, G)
