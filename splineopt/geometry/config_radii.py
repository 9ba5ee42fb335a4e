"""Configuration-dependent speed radii: lever arms of the revolute joints measured at the current placement.

The speed radii of :mod:`splineopt.geometry.radii` hold for every configuration, so on a folded arm they
are far larger than the real lever arms.  At a placement ``q`` the points of element ``e`` lie within its
bounding sphere (centre ``c_e``, radius ``rho_e``), so their distance to the axis of a revolute joint ``j``
(through ``o_j`` along the unit ``a_j``) is at most ``|(c_e - o_j) x a_j| + rho_e``.  While the joints move
at most ``s`` [rad/s] / [m/s] for ``h`` [s], that distance changes only through the joints ``k`` between
``j`` and the element (those that move the element and descend from ``j``): the joints above ``j`` move the
axis and the element rigidly together, and ``j`` itself turns the element about its own axis.  The centre
moves relative to the axis at most ``sum_k s_k h C_{k,e}`` with ``C_{k,e}`` the centre's speed radius (the
element's radius plus its sphere radius for a revolute ``k``, see :func:`.radii.moving_joints`).  So

    r_{j,e}(q, h, s) = |(c_e - o_j) x a_j| + rho_e + h sum_k s_k C_{k,e}

bounds the lever arm of joint ``j`` on element ``e`` over the whole step, and the smaller of it and the
configuration-independent radius is a sound radius for that step.  Prismatic columns are left as they are
(a slide moves every point it carries at its own speed).  Lever arms are invariant under rigid motions,
so the relative speeds of self pairs (:meth:`.self_collision.SelfPairs.speeds`) may use them too.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["ConfigRadii", "ARM_SLACK", "USE_COMPILED", "warm"]

#: use the compiled loops of :mod:`splineopt.geometry._lever_kernels` (numba) when it imports; False: the numpy
#: reference below (the tests compare the two)
USE_COMPILED = True

_kernels: Any = None


def warm() -> bool:
    """Load the compiled loops now (the first call in a process: numba's start-up and its disk cache, about
    1.5 s; the first call after an install also compiles them, about 75 s on 2 cores); later calls return at once.  The
    check and the planner call it before their clocks start, so it never counts against a time budget.
    Returns whether the compiled loops are in use."""
    return _compiled() is not None


def _compiled() -> Any:
    """The compiled kernels module, or None (numba missing, or :data:`USE_COMPILED` off)."""
    global _kernels
    if not USE_COMPILED:
        return None
    if _kernels is None:
        try:
            from .._kernel_cache import guard

            guard()
            from . import _lever_kernels as k
            from . import _query_kernels, _sample_loop, _sweep_driver

            k.warm_up()
            _sample_loop.warm_up()
            _sweep_driver.warm_up()
            _query_kernels.warm_up()
            _kernels = k
        except ImportError:  # numba is not installed: the numpy reference answers
            _kernels = False
    return _kernels or None

#: added to the squared lever arms [m^2]: bounds the rounding of their expanded form (coordinates of a few
#: metres give errors near 1e-15 m^2); it lengthens an arm by at most 1e-6 m
ARM_SLACK = 1e-12


class ConfigRadii:
    """Configuration-dependent speed radii of one :class:`~splineopt.geometry.robot.Robot`.

    Built once per robot (:meth:`of`); :meth:`radii` reads the robot's current placement.
    """

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        model = robot.model
        table = robot._joint_axis_table()
        rev = sorted((v, i, axis) for i, (v, axis, prism) in table.items() if not prism)
        self.cols = np.array([v for v, _, _ in rev], dtype=int)
        self.joint_ids = [int(i) for _, i, _ in rev]
        self.axes = np.array([axis for _, _, axis in rev], dtype=float).reshape(-1, 3)
        moved = np.asarray(robot.element_moved_by, dtype=bool)
        n_el, dof = moved.shape
        # ancestors (pinocchio joint ids, the joint itself excluded) of the joint of each velocity index
        joint_of_v = {v: i for i, (v, _, _) in table.items()}
        ancestors: dict[int, set[int]] = {}
        for v, i in joint_of_v.items():
            anc, p = set(), int(model.parents[i])
            while p > 0:
                anc.add(p)
                p = int(model.parents[p])
            ancestors[v] = anc
        # between[e, c, k]: joint k moves element e and descends from the revolute joint of column c
        between = np.zeros((n_el, len(rev), dof))
        for c, (_, i, _) in enumerate(rev):
            for k in range(dof):
                if k in joint_of_v and i in ancestors[k]:
                    between[:, c, k] = moved[:, k]
        self.between = between
        # anc_rev[c, k]: joint k is a revolute strict ancestor of the joint of column c (it turns that axis)
        revolute = {v for v, _, _ in rev}
        anc_rev = np.zeros((len(rev), dof))
        for c, (vc, _, _) in enumerate(rev):
            for k in revolute:
                if joint_of_v[k] in ancestors[vc]:
                    anc_rev[c, k] = 1.0
        self.anc_rev = anc_rev
        self.prismatic = np.array(sorted(set(range(dof)) - revolute), dtype=int)
        # C order (as the compiled loops were warmed up with: another layout would compile again)
        self.moves = np.ascontiguousarray(moved[:, self.cols]) if len(rev) else np.zeros((n_el, 0), dtype=bool)
        self.sphere_radii = np.asarray(robot.sphere_radii, dtype=float)
        self._rho_or_inf = np.where(self.moves, self.sphere_radii[:, None], np.inf)
        self._all_revolute = bool(np.array_equal(self.cols, np.arange(dof)))
        self._OA = np.zeros((2 * len(rev), 3))
        self._drift = np.zeros((n_el, len(rev)))
        self._O = np.zeros((len(rev), 3))
        self._Rot = np.zeros((len(rev), 3, 3))
        self.radius_rev = np.asarray(robot.element_radius_rev, dtype=float)

    @classmethod
    def of(cls, robot: Any) -> "ConfigRadii":
        """The (cached) instance of ``robot``."""
        got = getattr(robot, "_config_radii", None)
        if got is None or got.robot is not robot:
            got = cls(robot)
            robot._config_radii = got
        return got

    def radii(self, centres: np.ndarray, R: np.ndarray, h: float, s: np.ndarray) -> np.ndarray:
        """Speed radii (n_elements, dof) [m/rad] valid for a step of ``h`` [s] at joint speeds at most
        ``s`` (dof,) from the current placement, whose bounding-sphere centres are ``centres``
        (n_elements, 3) [m]; ``R`` (n_elements, dof) are the configuration-independent radii at the
        strokes of the step.  Elementwise at most ``R``; NaN propagates (the caller's proof then fails)."""
        if not self.joint_ids:
            return R
        self._centres = centres
        oMi = self.robot.data.oMi
        O, Rot = self._O, self._Rot
        for c, i in enumerate(self.joint_ids):
            M = oMi[i]
            O[c] = M.translation
            Rot[c] = M.rotation
        A = np.einsum("cij,cj->ci", Rot, self.axes)
        k = _compiled()
        if k is not None:
            out = np.empty_like(R)
            drift = self._drift
            k.radii_kernel(centres, O, A, R, s, float(h), self.between, self.radius_rev, self.sphere_radii, self.moves,
                           self.cols, ARM_SLACK, out, drift)
            self._last = (A, drift, h, self.anc_rev @ s, s[self.cols])
            return out
        n = O.shape[0]
        OA = self._OA
        OA[:n], OA[n:] = O, A
        G = centres @ OA.T  # (n_el, 2 n_rev): c.o and c.a
        # squared distance of each centre to each axis, |c - o|^2 - ((c - o).a)^2, expanded into products;
        # ARM_SLACK [m^2] covers the rounding of the expansion at arm's-length coordinates
        along = G[:, n:] - np.einsum("cj,cj->c", O, A)
        sq = np.einsum("ej,ej->e", centres, centres)[:, None] - 2.0 * G[:, :n] + np.einsum("cj,cj->c", O, O)
        arm = np.sqrt(np.maximum(sq - along * along, 0.0) + ARM_SLACK)
        drift = np.einsum("eck,ek->ec", self.between, (R + self.radius_rev) * s) * h
        self._last = (A, drift, h, self.anc_rev @ s, s[self.cols])
        # the sphere radius, the drift over the step, and +inf where joint c does not move the element
        arm += drift + self._rho_or_inf
        cols = self.cols
        if self._all_revolute:
            return np.minimum(R, arm)
        out = R.copy()
        out[:, cols] = np.minimum(R[:, cols], arm)
        return out

    def robot_centre(self, e: int) -> np.ndarray:
        """The centre of element ``e``'s bounding sphere given to the last :meth:`radii` call [m]."""
        return self._centres[e]

    def normal_speed(self, e: int, n: np.ndarray, R: np.ndarray, s: np.ndarray) -> float:
        """Bound [m/s] of ``|n . v|`` for every point of element ``e`` over the step of the last
        :meth:`radii` call (same placement, ``h`` and ``s``), for a fixed unit direction ``n`` (3,) [-];
        ``R`` (n_elements, dof) are the radii that call returned.

        A revolute joint ``j`` moves a point ``x`` at ``a_j x (x - o_j)``, whose component along ``n`` is
        ``(x - o_j) . (n x a_j)``: at most ``|(c - o_j) . w| + rho |w|`` with ``w = n x a_j``.  Over the step the
        axis turns at most ``Omega_j h`` (``Omega_j``: the speeds of the revolute joints above ``j``) and
        ``c - o_j`` changes at most ``h ((Omega_j + s_j) D_j + sum_k s_k C_{k,e})`` (``D_j`` its length at
        most, the sum over the joints between ``j`` and the element), so the bound grows by those terms
        (and never exceeds the lever arm ``R``).  Prismatic joints keep their radius.  The gap along a fixed
        direction between the element and an obstacle then shrinks at most at this speed plus the
        obstacle's.
        """
        if not self.joint_ids:
            return float(s @ R[e])
        A, drift, h, omega, sc = self._last
        k = _compiled()
        if k is not None:
            out = k.normal_kernel(n, self._centres[e], self._O, A, drift[e], float(h), omega, sc, R[e, self.cols],
                                  self.moves[e], float(self.sphere_radii[e]))
            if self.prismatic.size:
                out += float(s[self.prismatic] @ R[e, self.prismatic])
            return float(out)
        rel = self._centres[e] - self._O  # (n_rev, 3)
        n0, n1, n2 = float(n[0]), float(n[1]), float(n[2])
        w = A @ np.array([[0.0, n2, -n1], [-n2, 0.0, n0], [n1, -n0, 0.0]])  # rows n x a_c
        wn = np.sqrt(np.einsum("cj,cj->c", w, w))
        D = np.sqrt(np.einsum("cj,cj->c", rel, rel))
        dr = drift[e]
        lever = (np.abs(np.einsum("cj,cj->c", rel, w)) + self.sphere_radii[e] * np.minimum(1.0, wn + omega * h)
                 + h * (omega + sc) * (D + dr) + dr + h * D * omega)
        lever = np.minimum(R[e, self.cols], lever)
        out = float(sc @ np.where(self.moves[e], lever, 0.0))
        if self.prismatic.size:
            out += float(s[self.prismatic] @ R[e, self.prismatic])
        return out
