"""Dense solves written out as SX expressions for the generated code: LDLᵀ for ``M``, LU for the rigid rows.

Symbolic factorizations of fixed size, no pivoting: each entry one
expression, each pivot inverted once, so that the generated C is straight
arithmetic with n divisions.
"""

from __future__ import annotations

import casadi as ca


def _reciprocal(d: ca.SX) -> ca.SX:
    """``1/d`` that CasADi keeps as a factor: it rewrites ``a * (1/d)`` into ``a / d``, not ``a * (2/(2d))``.

    Doubling is exact and so is the quotient's rounding: the value is ``1/d`` to the bit.
    """
    return 2.0 / (2.0 * d)


def cholesky_solve(M: ca.SX, B: ca.SX) -> ca.SX:
    """Solve ``M X = B`` for symmetric positive definite ``M`` by ``M = L D Lᵀ`` (never ``M⁻¹`` symbolically).

    The square-root-free form with each pivot inverted once: n divisions in
    all, against the n² of a Cholesky that divides by its diagonal at every
    entry and every solve (a division costs several multiplications, and
    far more across SIMD lanes).
    """
    n = M.shape[0]
    L = [[None] * n for _ in range(n)]
    LD = [[None] * n for _ in range(n)]  # L[i][k] D[k]
    inv = [None] * n
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d = d - LD[j][k] * L[j][k]
        inv[j] = _reciprocal(d)
        for i in range(j + 1, n):
            acc = M[i, j]
            for k in range(j):
                acc = acc - LD[i][k] * L[j][k]
            LD[i][j] = acc
            L[i][j] = acc * inv[j]
    Y = ca.SX(n, B.shape[1])
    for i in range(n):
        acc = B[i, :]
        for k in range(i):
            acc = acc - L[i][k] * Y[k, :]
        Y[i, :] = acc
    X = ca.SX(n, B.shape[1])
    for i in reversed(range(n)):
        acc = Y[i, :] * inv[i]
        for k in range(i + 1, n):
            acc = acc - L[k][i] * X[k, :]
        X[i, :] = acc
    return X


def lu_solve(A: ca.SX, b: ca.SX) -> ca.SX:
    """Solve ``A x = b`` by Doolittle LU without pivoting, each pivot inverted once (see :func:`cholesky_solve`)."""
    n = A.shape[0]
    U = [[A[i, j] for j in range(n)] for i in range(n)]
    L = [[None] * n for _ in range(n)]
    inv = [None] * n
    for k in range(n):
        inv[k] = _reciprocal(U[k][k])
        for i in range(k + 1, n):
            L[i][k] = U[i][k] * inv[k]
            for j in range(k + 1, n):
                U[i][j] = U[i][j] - L[i][k] * U[k][j]
    y = [None] * n
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc = acc - L[i][k] * y[k]
        y[i] = acc
    x = [None] * n
    for i in reversed(range(n)):
        acc = y[i]
        for k in range(i + 1, n):
            acc = acc - U[i][k] * x[k]
        x[i] = acc * inv[i]
    return ca.vertcat(*x)
