"""The planner's compiled queries on the sweep driver's arrays: the obstacle rows of its linearisation in one
call per witness, the self pairs its self rows must measure, and its probe of many times in one call.

The obstacle rows
(:func:`._query_kernels.link_rows_kernel`): each collision link's smallest distance to the obstacles and its
gradient in the joints, as :meth:`ProximityEngine.link_proximities` and :meth:`Robot.point_jacobian_at` give
them, on the robot / scene arrays of the sweep's compiled driver.

It applies where the driver's obstacle sweep does (every pair two convex vertex sets, a robot of one-dof
joints whose placements :func:`._placement.fk_kernel` gives); a witness where a pair touches or overlaps
(the depth is coal's) or a value is not finite is answered by the engine, as before.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import compiled_sweep
from .sweep import Sweep

__all__ = ["LinkRows", "link_rows", "probe", "self_near", "self_near_many", "near_lists", "packed", "USE_LINK_ROWS"]

#: whether the linearisation asks :class:`LinkRows` first and the planner's probe :func:`probe` (False: the
#: engine only; the tests compare them)
USE_LINK_ROWS = True


class LinkRows:
    """The compiled obstacle rows of one (robot, scene) engine (:func:`link_rows` builds it)."""

    def __init__(self, eng: Any, packed: dict[str, Any], kernel: Any) -> None:
        self.eng = eng
        self.robot = eng.robot
        self._p = packed
        self._kernel = kernel
        self._elink = np.ascontiguousarray(self.robot.element_link, dtype=np.int64)
        self._n_links = len(self.robot.collision_links)
        self._d = np.zeros(self._n_links)
        self._g = np.zeros((self._n_links, self.robot.dof))
        self._Hp = np.zeros_like(packed["Hp"])
        self._pc = np.zeros((len(self._Hp), 3))
        self._versions: Any = None  # the static obstacles' versions when their poses were put in _Hp

    def rows(self, q: np.ndarray, t: float, within: float
             ) -> tuple[list[tuple[float, np.ndarray]], list[int]] | None:
        """``([(distance [m], gradient (dof,))], links)``: the rows of every link closer than ``within`` [m]
        at (q, t), in the order of the robot's collision links, and the indices of the links (near enough)
        with a pair that touches or overlaps, whose rows the engine must give (coal's depth); None where the
        engine must answer for every link (a value not finite)."""
        eng, p = self.eng, self._p
        scene = eng.scene
        declared = compiled_sweep.declared(scene)
        if not scene.moving or declared:
            self._static_poses(t)
            if declared and not compiled_sweep._driver().place_declared(float(t), p["motion"], self._Hp, self._pc):
                return None  # a value not finite: the engine places the obstacle (and raises)
        else:
            compiled_sweep.place_pieces(eng, t, self._Hp)
            self._pc[:] = eng.piece_centre
        q = np.ascontiguousarray(q, dtype=np.float64)
        code = self._kernel(q, p["F"], p["I"], p["lay"], self._pc, self._Hp, self._elink, self._n_links,
                            float(within), self._d, self._g)
        return _answer(code, self._d.tolist(), self._g, within)

    def rows_many(self, qs: np.ndarray, ts: np.ndarray, within: float
                  ) -> list[tuple[list[tuple[float, np.ndarray]], list[int]] | None] | None:
        """:meth:`rows` at every configuration ``qs[i]`` (T, dof) and time ``ts[i]`` [s], in one compiled call
        (the same answers, one per witness); None where the pieces cannot be placed here (a declared motion
        whose pose is not finite: ask :meth:`rows` one by one)."""
        got = self.rows_arrays(qs, ts, within)
        return None if got is None else self.answers(*got, within)

    def rows_arrays(self, qs: np.ndarray, ts: np.ndarray, within: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """What :meth:`rows_many` reads, as arrays: per witness the kernel's code (0: no answer, 1: every link
        answered, 2: the links at ``-inf`` are the engine's), per witness and link the distance [m] (``inf``
        beyond reach) and its gradient in the joints (T, n_links, dof); None as for :meth:`rows_many`."""
        placed = self.placements(ts)
        if placed is None:
            return None
        HP, PC = placed
        p = self._p
        T = HP.shape[0]
        Q = np.ascontiguousarray(qs, dtype=np.float64)
        D = np.zeros((T, self._n_links))
        GR = np.zeros((T, self._n_links, self.robot.dof))
        codes = np.zeros(T, np.int64)
        _query_kernels().link_rows_many(Q, p["F"], p["I"], p["lay"], PC, HP, self._elink, self._n_links,
                                        float(within), D, GR, codes)
        return codes, D, GR

    def placements(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """The pieces' poses (T, n_pieces, 4, 4) and centres (T, n_pieces, 3) at the times ``ts`` [s], as the
        compiled rows read them; None where a declared motion's pose is not finite (ask :meth:`rows`)."""
        eng, p = self.eng, self._p
        scene = eng.scene
        ts = np.ascontiguousarray(ts, dtype=np.float64)
        T = ts.size
        n_p = self._Hp.shape[0]
        t0 = float(ts[0]) if T else 0.0
        if not scene.moving:
            Hp, pc = self._static_poses(t0)
            HP = np.empty((T, n_p, 4, 4))
            HP[:] = Hp
            PC = np.empty((T, n_p, 3))
            PC[:] = pc
        else:
            HP = np.zeros((T, n_p, 4, 4))
            PC = np.zeros((T, n_p, 3))
            if compiled_sweep.declared(scene):
                HP[:], PC[:] = self._static_poses(t0)
                if not compiled_sweep._driver().place_declared_many(ts, p["motion"], HP, PC):
                    return None
            else:
                compiled_sweep.place_at_times(eng, p, ts, HP, PC)
        return HP, PC

    def answers(self, codes: np.ndarray, D: np.ndarray, GR: np.ndarray, within: float
                ) -> list[tuple[list[tuple[float, np.ndarray]], list[int]] | None]:
        """:meth:`rows_many`'s answers from :meth:`rows_arrays`' arrays."""
        return [_answer(code, d, GR[i], within, copy=False) for i, (code, d) in enumerate(zip(codes.tolist(),
                                                                                            D.tolist()))]

    def _static_poses(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The pieces' poses and centres with the static obstacles where they are now, kept in ``_Hp`` /
        ``_pc`` and placed again (at ``t`` [s]) only when an obstacle was moved (the declared motions' rows
        are overwritten by the compiled placement)."""
        eng = self.eng
        if eng.scene.versions() != self._versions:
            compiled_sweep.place_pieces(eng, t, self._Hp)
            self._pc[:] = eng.piece_centre
            self._versions = eng.scene.versions()
        return self._Hp, self._pc


def _answer(code: int, d: list[float], g: np.ndarray, within: float, copy: bool = True
            ) -> tuple[list[tuple[float, np.ndarray]], list[int]] | None:
    """What :meth:`LinkRows.rows` returns from the kernel's code, distances ``d`` (per link) and gradients
    ``g`` (n_links, dof) of one witness (``copy``: the gradients copied out of ``g``, a kept buffer)."""
    if code == 0:
        return None
    rows = [(x, g[li].copy() if copy else g[li]) for li, x in enumerate(d) if -math.inf < x < within]
    return rows, ([li for li, x in enumerate(d) if x == -math.inf] if code == 2 else [])


_QUERY_KERNELS: Any = None  # the compiled queries' module once imported


def _query_kernels() -> Any:
    """The compiled queries (loaded with the sweep's compiled loops, whose driver arrays they read)."""
    global _QUERY_KERNELS
    if _QUERY_KERNELS is None:
        from . import _query_kernels as k

        _QUERY_KERNELS = k
    return _QUERY_KERNELS


def packed(traj: Any, robot: Any, scene: Any, eng: Any, kind: str) -> dict[str, Any] | None:
    """The compiled driver's arrays of ``eng`` for the obstacle pairs (``kind="obstacles"``) or the self pairs
    (``"self"``), kept on the engine; None where the driver does not apply to them."""
    cache = eng._sweep_arrays
    key = ("packed", kind)
    if key not in cache:
        got = None
        drv = compiled_sweep._driver()
        obstacles = kind == "obstacles"
        if drv is not None and (eng.n_pieces if obstacles else eng.self_pairs.n):
            sw = Sweep(traj, robot, scene, eng, 0.0, 1e-3, self_collision=not obstacles, obstacles=obstacles)
            if sw._loop is not None and sw._loop["kind"] == kind and not sw.slides:
                k = ("drive", kind, sw.n_obs, sw.n_self)
                arrays = sw._arrays_cache()
                if k not in arrays:
                    arrays[k] = sw._drive_arrays(drv)
                got = arrays[k]
        cache[key] = got
    return cache[key]


def link_rows(traj: Any, robot: Any, scene: Any, eng: Any) -> LinkRows | None:
    """The :class:`LinkRows` of ``eng`` (kept on it), or None where they do not apply."""
    if not (USE_LINK_ROWS and compiled_sweep.USE_DRIVER) or eng.n_pieces == 0:
        return None
    cache = eng._sweep_arrays
    got = cache.get("link_rows")
    if got is None:
        p = packed(traj, robot, scene, eng, "obstacles")
        got = cache["link_rows"] = False if p is None else LinkRows(eng, p, _query_kernels().link_rows_kernel)
    return got or None


def probe(traj: Any, robot: Any, scene: Any, eng: Any, qs: np.ndarray, ts: np.ndarray, margin: float,
          self_margin: float | None) -> np.ndarray | None:
    """Per time ``ts[i]`` [s] with configuration ``qs[i]`` (within the limits): 1 where a pair is closer than
    its margin (obstacles: ``margin`` [m]; the self pairs when ``self_margin`` [m] is not None), 0 where none
    is, -1 where the engine must measure (see :func:`._query_kernels.probe_kernel`); None where the compiled
    probe does not apply to every pair kind asked."""
    if not (USE_LINK_ROWS and compiled_sweep.USE_DRIVER):
        return None
    kinds = []
    if eng.n_pieces:
        kinds.append(("obstacles", margin))
    if self_margin is not None and eng.self_pairs.n:
        kinds.append(("self", self_margin))
    packs = [(packed(traj, robot, scene, eng, k), m) for k, m in kinds]
    if any(p is None for p, _ in packs):
        return None
    kernels = _query_kernels()
    Q = np.ascontiguousarray(qs, dtype=np.float64)
    T = Q.shape[0]
    verdict = np.zeros(T, np.int64)
    out = np.zeros(T, np.int64)
    for (p, m), (kind, _) in zip(packs, kinds):
        n_p = eng.n_pieces if kind == "obstacles" else 0
        rows = link_rows(traj, robot, scene, eng) if n_p else None
        Hp = np.zeros((T, n_p, 4, 4))
        pc = np.zeros((T, n_p, 3))
        if rows is not None and (not eng.scene.moving or compiled_sweep.declared(eng.scene)):
            # the static poses placed once per pose version, the declared motions by the compiled placement
            Hp[:], pc[:] = rows._static_poses(float(ts[0]))
            if eng.scene.moving and not compiled_sweep._driver().place_declared_many(
                    np.ascontiguousarray(ts, dtype=np.float64), p["motion"], Hp, pc):
                compiled_sweep.place_at_times(eng, p, ts, Hp, pc)  # a pose not finite: the obstacle raises
        elif n_p:
            compiled_sweep.place_at_times(eng, p, ts, Hp, pc)
        kernels.probe_kernel(Q, p["F"], p["I"], p["lay"], pc, Hp, float(m), out)
        verdict = np.where((verdict == 1) | (out == 1), 1, np.where((verdict == -1) | (out == -1), -1, 0))
    return verdict


def self_near(traj: Any, robot: Any, scene: Any, eng: Any, q: np.ndarray, within: float) -> list[int] | None:
    """The self pairs that may be closer than ``within`` [m] at configuration ``q`` (within the limits), by the
    compiled bounds and GJK (:func:`._query_kernels.self_near_kernel`): every pair left out is at least
    ``within`` apart, so :meth:`SelfPairs.near` needs to measure only these.  None where the compiled query
    does not apply or a value is not finite (measure every pair)."""
    got = self_near_many(traj, robot, scene, eng, np.asarray(q, dtype=np.float64)[None], within)
    return None if got is None else got[0]


def self_near_many(traj: Any, robot: Any, scene: Any, eng: Any, qs: np.ndarray, within: float
                   ) -> list[list[int] | None] | None:
    """:func:`self_near` at every configuration ``qs[i]`` (T, dof) in one compiled call: per configuration the
    pairs to measure, or None there (a value not finite); None where the compiled query does not apply."""
    if not (USE_LINK_ROWS and compiled_sweep.USE_DRIVER) or not eng.self_pairs.n:
        return None
    p = packed(traj, robot, scene, eng, "self")
    if p is None:
        return None
    Q = np.ascontiguousarray(qs, dtype=np.float64)
    near = np.zeros((Q.shape[0], eng.self_pairs.n), np.int64)
    counts = np.zeros(Q.shape[0], np.int64)
    _query_kernels().self_near_many(Q, p["F"], p["I"], p["lay"], float(within), near, counts)
    return near_lists(near, counts)


def near_lists(near: np.ndarray, counts: np.ndarray) -> list[list[int] | None]:
    """:func:`self_near_many`'s answer from its kernel's flags (T, n_pairs) and counts (T,)."""
    return [None if c < 0 else (row.nonzero()[0].tolist() if c else []) for c, row in zip(counts.tolist(), near)]
