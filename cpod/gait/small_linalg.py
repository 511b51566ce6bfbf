"""The linear algebra of the gait searches, on matrices of at most 3 x 3, in plain
floating point with a fixed order of operations.

np.linalg hands these to OpenBLAS / LAPACK, which pick their kernels per CPU
(OPENBLAS_CORETYPE): the last bits of a solve differ between machines, and a Newton
iteration or a continuation follows them into different digits of a committed
result.  Here every operation is IEEE arithmetic in the order written, so a gait
search gives the same bits on any machine.
"""

from __future__ import annotations

import cmath
import math

import numpy as np


def dot(a, b) -> float:
    """sum a_i b_i, left to right."""
    total = 0.0
    for x, y in zip(a, b, strict=True):
        total += float(x) * float(y)
    return total


def norm(a) -> float:
    """The Euclidean norm of a vector, math.hypot (correctly rounded, any order)."""
    return math.hypot(*(float(x) for x in a))


def solve(a, b) -> np.ndarray:
    """x with a x = b, a square (n <= 3): Gaussian elimination with partial pivoting.

    Raises
    ------
    np.linalg.LinAlgError
        If a pivot is 0 (a singular matrix), as np.linalg.solve.
    """
    m = [[float(v) for v in row] + [float(r)] for row, r in zip(np.asarray(a), b, strict=True)]
    n = len(m)
    for col in range(n):
        pivot = max(range(col, n), key=lambda i: abs(m[i][col]))
        if m[pivot][col] == 0.0 or not math.isfinite(m[pivot][col]):
            raise np.linalg.LinAlgError("singular matrix")
        m[col], m[pivot] = m[pivot], m[col]
        for i in range(col + 1, n):
            factor = m[i][col] / m[col][col]
            for j in range(col, n + 1):
                m[i][j] -= factor * m[col][j]
    x = [0.0] * n
    for i in reversed(range(n)):
        acc = m[i][n]
        for j in range(i + 1, n):
            acc -= m[i][j] * x[j]
        x[i] = acc / m[i][i]
    return np.array(x)


def _det(m: list[list[float]]) -> float:
    if len(m) == 1:
        return m[0][0]
    if len(m) == 2:
        return m[0][0] * m[1][1] - m[0][1] * m[1][0]
    raise ValueError("at most 2 x 2 minors")


def null_vector(a) -> np.ndarray | None:
    """The unit vector spanning the null space of an n x (n + 1) matrix of rank n
    (n <= 2): its signed maximal minors (the generalised cross product), normalised;
    None if they all vanish (rank < n)."""
    rows = [[float(v) for v in row] for row in np.asarray(a)]
    n = len(rows)
    minors = []
    for j in range(n + 1):
        sub = [[row[k] for k in range(n + 1) if k != j] for row in rows]
        minors.append((-1.0) ** j * _det(sub))
    length = norm(minors)
    if not length > 0.0 or not math.isfinite(length):
        return None
    return np.array([v / length for v in minors])


def eigenvalues(a) -> np.ndarray:
    """The eigenvalues of a 1 x 1 or 2 x 2 matrix (complex), in closed form: the
    roots of lambda^2 - tr lambda + det, the larger |lambda| first."""
    m = [[float(v) for v in row] for row in np.asarray(a)]
    if len(m) == 1:
        return np.array([complex(m[0][0])])
    half_trace = 0.5 * (m[0][0] + m[1][1])
    det = m[0][0] * m[1][1] - m[0][1] * m[1][0]
    disc = cmath.sqrt(complex(half_trace * half_trace - det))
    big = half_trace + disc if half_trace >= 0.0 else half_trace - disc
    # (the smaller root from det / big: no cancellation)
    small = det / big if big != 0.0 else half_trace - (disc if half_trace >= 0.0 else -disc)
    return np.array([complex(big), complex(small)])
