"""An independent oracle for the B-spline engine's tests: knot velocities straight from the control points."""

from __future__ import annotations

import numpy as np


def bspline_knot_velocities(tk: np.ndarray, d: np.ndarray) -> np.ndarray:
    """First derivative (n+1, dof) [rad/s] of the cubic B-spline at every knot from all its control points
    (the derivative part of :func:`bspline_knot_hermite`, vectorised without masks: with n >= 2 every
    denominator is a positive knot span)."""
    n = tk.shape[0] - 7
    r = np.arange(1, n + 3)
    p = 3.0 * np.diff(d, axis=0) / (tk[r + 3] - tk[r])[:, None]  # derivative control points, rows 1..n+2
    k = np.arange(n + 1)
    e, c, b = tk[k + 4], tk[k + 3], tk[k + 2]
    wl = (e - c) / (e - b)
    return wl[:, None] * p[:-1] + (1.0 - wl)[:, None] * p[1:]


def correction_lp_optimum(AK: np.ndarray, a: np.ndarray, criterion: str) -> float:
    """The optimum of the S (sum) or minmax correction LP, solved by scipy's HiGHS: minimise the sum (``"S"``)
    or the largest (otherwise) of ``|AK @ w|`` subject to ``a @ w = 1``, ``AK`` (q, p) the rows of the other
    knots, ``a`` (p,) the row of the moved knot."""
    from scipy.optimize import linprog

    p, q = a.shape[0], AK.shape[0]
    if criterion == "S":
        c = np.concatenate((np.zeros(p), np.ones(q)))
        G = np.block([[AK, -np.eye(q)], [-AK, -np.eye(q)]])
        Aeq = np.concatenate((a, np.zeros(q)))[None]
    else:
        c = np.concatenate((np.zeros(p), [1.0]))
        G = np.block([[AK, -np.ones((q, 1))], [-AK, -np.ones((q, 1))]])
        Aeq = np.concatenate((a, [0.0]))[None]
    res = linprog(c, A_ub=G, b_ub=np.zeros(2 * q), A_eq=Aeq, b_eq=[1.0], bounds=(None, None), method="highs")
    assert res.status == 0
    return float(res.fun)
