"""Starting points for the two leg-angle root solves, tabulated once at import.

Each stance right-hand side solves eq. (1) (rolling) or the toe-stance chord equation
(toe) by safeguarded Newton.  Started from a cubic Hermite interpolant of the inverse
function, one Newton step lands at machine precision, which makes the stance
dynamics several times cheaper than from a crude guess.  The tables are built here
with plain numpy (bisection, then exact derivatives), so importing compiles nothing;
the compiled solver captures them as constants.  A guess only has to be close: the
solver's bracket and convergence test decide the result.
"""

from __future__ import annotations

import numpy as np

N_NODES = 1025
# rolling: w = q / (1 + q), q = D / y; beyond W_MAX (q > 49, phi < -2.6) no table
W_MAX = 0.98
# toe: a = rho_c / l0; beyond A_MIN..A_MAX no table
A_MIN = 0.02
A_MAX = 0.95


def _angle_minus_sine(w: np.ndarray) -> np.ndarray:
    small = np.abs(w) < 0.5
    w2 = w * w
    series = w * w2 / 6.0 * (1 - w2 / 20 * (1 - w2 / 42 * (1 - w2 / 72 * (1 - w2 / 110))))
    return np.where(small, series, w - np.sin(w))


def _bisect(residual, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Root of an increasing residual on [lo, hi] (elementwise), to the last bit."""
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        positive = residual(mid) > 0
        hi = np.where(positive, mid, hi)
        lo = np.where(positive, lo, mid)
    return 0.5 * (lo + hi)


def _rolling_table() -> tuple[np.ndarray, np.ndarray]:
    w = np.linspace(0.0, W_MAX, N_NODES)
    q = w / (1.0 - w)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = _bisect(
            lambda x: _angle_minus_sine(2 * x) / (2 * np.sin(x) ** 2) - q,
            np.full_like(w, 1e-300),
            np.full_like(w, np.pi - 1e-12),
        )
        ratio_slope = 2.0 - _angle_minus_sine(2 * u) * np.cos(u) / np.sin(u) ** 3
        du_dw = (1.0 / ratio_slope) / (1.0 - w) ** 2
    u[0] = 0.0
    du_dw[0] = 1.5  # u ~ 3q/2 for small q
    return u, du_dw


def _toe_table() -> tuple[np.ndarray, np.ndarray]:
    a = np.linspace(A_MIN, A_MAX, N_NODES)
    s = _bisect(lambda x: a * x - np.sin(x), np.full_like(a, 1e-3), np.full_like(a, np.pi))
    ds_da = s * s / (s * np.cos(s) - np.sin(s))
    return s, ds_da


ROLLING_U, ROLLING_DU = _rolling_table()
TOE_S, TOE_DS = _toe_table()
