"""Polynomial evaluation helpers and the patch pieces that replace single segments.

The base pieces of a trajectory are cubic Hermite knot data (:mod:`.algebraic`) for the cubic and B-spline
engines and trigonometric segments (:mod:`.trig`) for the trig engines.
Patches replace segments of a cubic trajectory:

* :class:`PolyPatch` — a polynomial in local time ``u = t - t_k`` with ascending coefficients ``c_0 .. c_p``
  (the quintic patch of paper 3.1), and
* :class:`TrigPatch` — a trigonometric piece of order m on normalised time ``s = c (t - (t_k + t_{k+1}) / 2)``
  with the time scale ``c`` [rad/s] of eq. 6 (the combined patch of paper 3.2), coefficients in the
  kernel's basis.

The helpers are vectorised over pieces and points; the patches also have an unchecked scalar path.
"""

from __future__ import annotations

import math

import numpy as np

from . import trig as _trig
from .trig_bounds import interval_bound

#: falling factorials p! / (p - nu)! for p = 0..5, nu = 0..5 (zero where p < nu)
_FALL = np.array(
    [[math.perm(p, nu) if p >= nu else 0 for p in range(6)] for nu in range(6)], dtype=float
)
#: grid points per interval of the polynomial bound beyond quadratic derivatives
_IGRID = 5
#: relative inflation of the bounds for their own rounding (a few ulp; 1e-12 is generous)
_BOUND_SAFETY = 1e-12
_EPS = float(np.finfo(float).eps)


def poly_eval(coef: np.ndarray, u: np.ndarray, nu: int) -> np.ndarray:
    """Evaluate polynomial pieces.

    Parameters
    ----------
    coef : ndarray, shape (K, p+1, dof)
        Ascending coefficients of each point's piece.
    u : ndarray, shape (K,)
        Local time of each point [s].
    nu : int
        Derivative order, 0..3.
    """
    deg = coef.shape[1] - 1
    # the weights of the coefficients, w[:, p] = p! / (p - nu)! u^(p - nu), then one batched contraction
    w = np.zeros((u.shape[0], deg + 1))
    x = np.ones_like(u)
    for p in range(nu, deg + 1):
        w[:, p] = _FALL[nu, p] * x
        if p < deg:
            x = x * u
    return np.einsum("kp,kpd->kd", w, coef)


def poly_eval_one(coef: np.ndarray, u: float, nu: int) -> np.ndarray:
    """Evaluate one polynomial piece ``coef`` (p+1, dof) at local time ``u`` [s]."""
    deg = coef.shape[0] - 1
    w = [0.0] * (deg + 1)
    x = 1.0
    for p in range(nu, deg + 1):
        w[p] = _FALL[nu, p] * x
        x *= u
    return np.dot(w, coef)


def _coefficient_sum_bound(coef: np.ndarray, umax: np.ndarray, nu: int) -> np.ndarray:
    """Σ_p p!/(p-ν)! |c_p| umax^(p-ν), a bound of |y^(nu)| on |u| <= umax (K, 1), shape (K, dof)."""
    deg = coef.shape[1] - 1
    out = np.zeros((coef.shape[0], coef.shape[2]))
    x = np.ones_like(umax)
    for p in range(nu, deg + 1):
        out += _FALL[nu, p] * np.abs(coef[:, p, :]) * x
        x = x * umax
    return out


def poly_abs_bound(coef: np.ndarray, ua: np.ndarray, ub: np.ndarray, nu: int) -> np.ndarray:
    """Guaranteed upper bounds of |y^(nu)| on [ua, ub] for polynomial pieces.

    Where the ν-th derivative is at most quadratic the bound is its exact maximum (ends and vertex).
    Otherwise: the largest |y^(ν)| on a grid of ``_IGRID`` points (spacing δ) plus ``M δ²/8``, M the exact
    maximum of |y^(ν+2)| (quadratic or lower for the quintic patches); linear interpolation between grid
    points is off by at most ``M δ²/8``.  Inflated by a relative 1e-12 and ``16·eps`` times the sum of the
    absolute terms for rounding.

    Parameters
    ----------
    coef : ndarray, shape (K, p+1, dof)
    ua, ub : ndarray, shape (K,)
        Local interval of each piece [s], ``ua <= ub``.
    nu : int
        Derivative order, 0..3.
    """
    deg = coef.shape[1] - 1
    umax = np.maximum(np.abs(ua), np.abs(ub))[:, None]
    if deg - nu <= 2:
        # the nu-th derivative is at most quadratic: its extremes lie at the ends or at the vertex
        vals = [np.abs(poly_eval(coef, ua, nu)), np.abs(poly_eval(coef, ub, nu))]
        if deg - nu == 2:
            a = _FALL[nu, nu + 2] * coef[:, nu + 2, :]
            b = _FALL[nu, nu + 1] * coef[:, nu + 1, :]
            nz = a != 0
            uv = np.where(nz, -b / (2.0 * np.where(nz, a, 1.0)), ua[:, None])  # no division by zero
            uv = np.clip(uv, ua[:, None], ub[:, None])
            c0 = _FALL[nu, nu] * coef[:, nu, :]
            vals.append(np.abs(c0 + b * uv + a * uv * uv))
        top = np.max(vals, axis=0)
    else:
        K = coef.shape[0]
        width = ub - ua
        x = ua[:, None] + width[:, None] * np.linspace(0.0, 1.0, _IGRID)
        x[:, -1] = ub
        pts = np.repeat(coef, _IGRID, axis=0)
        vals = np.abs(poly_eval(pts, x.reshape(-1), nu)).reshape(K, _IGRID, -1).max(axis=1)
        delta = width / (_IGRID - 1)
        top = vals + poly_abs_bound(coef, ua, ub, nu + 2) * (0.125 * delta * delta)[:, None]
    return top * (1.0 + _BOUND_SAFETY) + (16 * _EPS) * _coefficient_sum_bound(coef, umax, nu)


class PolyPatch:
    """A polynomial piece replacing one segment (the quintic patch of paper 3.1); immutable by convention
    (its array is read-only)."""

    __slots__ = ("coef",)

    def __init__(self, coef: np.ndarray) -> None:
        self.coef = coef  # (p+1, dof), ascending, local time u = t - t_left [s]

    def eval(self, t_left: float, t_mid: float, t: np.ndarray, nu: int) -> np.ndarray:
        k = t.shape[0]
        return poly_eval(np.broadcast_to(self.coef, (k,) + self.coef.shape), t - t_left, nu)

    def eval_one(self, t_left: float, t_mid: float, t: float, nu: int) -> np.ndarray:
        return poly_eval_one(self.coef, t - t_left, nu)

    def bound(self, t_left: float, t_mid: float, ta: float, tb: float, nu: int) -> np.ndarray:
        """Guaranteed bound of |q^(nu)| on [ta, tb] (within the piece), shape (dof,)."""
        return poly_abs_bound(self.coef[None], np.array([ta - t_left]), np.array([tb - t_left]), nu)[0]


class TrigPatch:
    """A trigonometric piece of order m replacing one segment (the combined patch of paper 3.2); immutable by
    convention (its array is read-only)."""

    __slots__ = ("m", "scale", "coef")

    def __init__(self, m: int, scale: float, coef: np.ndarray) -> None:
        self.m = m
        self.scale = scale  # c [rad/s]
        self.coef = coef  # (2m, dof), the kernel's basis (splineopt.splines.trig)

    def eval(self, t_left: float, t_mid: float, t: np.ndarray, nu: int) -> np.ndarray:
        k = t.shape[0]
        s = self.scale * (t - t_mid)
        return _trig.evaluate(self.m, np.broadcast_to(self.coef, (k,) + self.coef.shape), s, nu) * (
            self.scale**nu
        )

    def eval_one(self, t_left: float, t_mid: float, t: float, nu: int) -> np.ndarray:
        return _trig.evaluate_one(self.m, self.coef, self.scale * (t - t_mid), nu) * (self.scale**nu)

    def bound(self, t_left: float, t_mid: float, ta: float, tb: float, nu: int) -> np.ndarray:
        """Guaranteed bound of |q^(nu)| on [ta, tb] (within the piece), shape (dof,)."""
        c = self.scale
        out = interval_bound(self.m, self.coef[None], np.array([c * (ta - t_mid)]),
                                   np.array([c * (tb - t_mid)]), nu)[0]
        return out * (c**nu) * (1.0 + _BOUND_SAFETY)
