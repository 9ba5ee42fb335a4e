"""Shared helpers for the public-API tests of the spline engines and local modification.

Random data are drawn from seeded generators only.  Knot intervals are drawn within a factor of about two of
each other so that the trigonometric engines stay in their well-conditioned range (math.md §1: the
normalised interval θ of eq. 6 stays near π/m).
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest

import splineopt as so

#: highest derivative order each engine keeps continuous at its knots
CONTINUITY = {"cubic": 2, "bspline": 2, "trig3": 2, "trig4": 3}


def seed_of(*parts) -> int:
    """A reproducible seed from a test's parameters (``hash`` of a str changes between runs)."""
    return zlib.crc32(repr(parts).encode())


def random_times(rng: np.random.Generator, n: int, *, t0: float | None = None, lo: float = 0.6,
                 hi: float = 1.4) -> np.ndarray:
    """n+1 strictly increasing, non-uniform knot times [s], intervals in [lo, hi]."""
    start = rng.uniform(-2.0, 2.0) if t0 is None else t0
    return start + np.concatenate([[0.0], np.cumsum(rng.uniform(lo, hi, n))])


def random_problem(rng: np.random.Generator, n: int, dof: int):
    """Times (n+1,), positions (n+1, dof) [rad], end velocities v0, vn (dof,) [rad/s]."""
    t = random_times(rng, n)
    q = rng.normal(0.0, 1.0, (n + 1, dof))
    v0 = rng.normal(0.0, 0.5, dof)
    vn = rng.normal(0.0, 0.5, dof)
    return t, q, v0, vn


def random_traj(rng: np.random.Generator, engine: str, n: int = 12, dof: int = 3):
    t, q, v0, vn = random_problem(rng, n, dof)
    return so.plan(t, q, engine=engine, v0=v0, vn=vn), q


def dense(traj, per_segment: int = 40) -> np.ndarray:
    """Sample times [s]: every knot plus ``per_segment`` interior points per interval."""
    t = traj.times
    u = np.linspace(0.0, 1.0, per_segment + 2)[1:-1]
    inner = (t[:-1, None] + np.diff(t)[:, None] * u[None, :]).ravel()
    return np.sort(np.concatenate([t, inner]))


def deriv_scale(traj, nu: int) -> float:
    """max |q^(nu)| over dense samples: the scale that relative tolerances refer to."""
    return max(float(np.abs(traj(dense(traj, 20), nu)).max()), 1e-300)


def left_limit(traj, k: int, nu: int) -> np.ndarray:
    """q^(nu)(t_k^-) from the piece on the left of knot k (k >= 1)."""
    return traj._eval_one(k - 1, float(traj.times[k]), nu)


def right_limit(traj, k: int, nu: int) -> np.ndarray:
    """q^(nu)(t_k^+) from the piece on the right of knot k (k <= n-1): the public evaluation."""
    return traj(float(traj.times[k]), nu)


def knot_jumps(traj, max_nu: int) -> np.ndarray:
    """Largest jump of q^(nu) over the interior knots, relative to deriv_scale, for nu = 0..max_nu."""
    n = traj.times.size - 1
    out = np.zeros(max_nu + 1)
    for nu in range(max_nu + 1):
        scale = deriv_scale(traj, nu)
        for k in range(1, n):
            jump = float(np.abs(left_limit(traj, k, nu) - right_limit(traj, k, nu)).max())
            out[nu] = max(out[nu], jump / scale)
    return out


def outside(times: np.ndarray, span: tuple[float, float]) -> np.ndarray:
    """The times strictly outside the closed span [ta, tb]."""
    ta, tb = span
    return times[(times < ta) | (times > tb)]


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)
