"""Small fixed-size dense linear algebra for the Warp controller kernels (float32).

Warp matrices have static sizes, so the 12x12 (contact wrenches of both feet) and 6x6 (centroidal
constraint) Cholesky factorisations and solves are written out once per size. Pivots are clamped
to ``eps`` (regularisation: a singular system never gives NaN/Inf); the callers equilibrate
(unit diagonal) first, so ``eps`` is a relative floor.
"""

from __future__ import annotations

import warp as wp

vec6 = wp.types.vector(6, wp.float32)
vec12 = wp.types.vector(12, wp.float32)
mat6 = wp.types.matrix((6, 6), wp.float32)
mat12 = wp.types.matrix((12, 12), wp.float32)
mat12x6 = wp.types.matrix((12, 6), wp.float32)
mat6x12 = wp.types.matrix((6, 12), wp.float32)


@wp.func
def chol12(S: mat12, eps: float):
    """Lower Cholesky factor of a unit-diagonal SPD 12x12 matrix, pivots clamped to >= eps."""
    L = mat12()
    for j in range(12):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        djj = wp.sqrt(wp.max(d, eps))
        L[j, j] = djj
        for i in range(j + 1, 12):
            v = S[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / djj
    return L


@wp.func
def cholsolve12(L: mat12, b: vec12):
    y = vec12()
    for i in range(12):
        v = b[i]
        for k in range(i):
            v -= L[i, k] * y[k]
        y[i] = v / L[i, i]
    x = vec12()
    for ii in range(12):
        i = 11 - ii
        v = y[i]
        for k in range(i + 1, 12):
            v -= L[k, i] * x[k]
        x[i] = v / L[i, i]
    return x


@wp.func
def chol6(S: mat6, eps: float):
    L = mat6()
    for j in range(6):
        d = S[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        djj = wp.sqrt(wp.max(d, eps))
        L[j, j] = djj
        for i in range(j + 1, 6):
            v = S[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / djj
    return L


@wp.func
def cholsolve6(L: mat6, b: vec6):
    y = vec6()
    for i in range(6):
        v = b[i]
        for k in range(i):
            v -= L[i, k] * y[k]
        y[i] = v / L[i, i]
    x = vec6()
    for ii in range(6):
        i = 5 - ii
        v = y[i]
        for k in range(i + 1, 6):
            v -= L[k, i] * x[k]
        x[i] = v / L[i, i]
    return x
