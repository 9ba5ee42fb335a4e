"""Compiled driver (numba) of a sweep: the state machine of :meth:`splineopt.geometry.sweep.Sweep.run`, one
call for many samples (the planner's compiled queries on the same arrays are in :mod:`._query_kernels`).

A sample here is what the per-sample compiled path computes (:meth:`.compiled_sample.CompiledSample._fast_sample`):
the trajectory's reader (:func:`splineopt.splines._bound_kernels.hermite_state_kernel`) and its checks
(:func:`._lever_kernels.state_flags`), the placement (:func:`fk_kernel`, pinocchio's static-regressor layout,
compared with pinocchio when the driver is set up), the bounds of every pair (:func:`._lever_kernels.prelude_kernel`)
and the pair loop (:func:`._sample_loop.obstacle_loop_kernel` or :func:`._sample_loop.self_loop_kernel`).  The
steps are those of ``Sweep.run``: a centred sample first, its island, then the forward sample, the step
shrunk to the smallest cover and floored at ``tol`` (listing the stretch as uncovered when a clear pair is
unproved there); inside open conflicts the forward samples extend them and step by the conflict stride.  A
forward sample that opens or closes a conflict has its ends bisected here (:func:`_refine_key`: exact samples
without a step, the conflict's pairs deciding, as :meth:`.sweep.Sweep._refine` does); the closed conflicts are
recorded for the caller (``cc``).

The driver returns for what only the caller has -- a moving obstacle's pose at a sample's time
(:data:`NEED_POSE`), coal's exact distance of a pair that touches or overlaps (:data:`NEED_DEPTH`; the sample
is then redone with it given) -- and hands the sweep back to the Python loop with the state as it was before
a forward sample that opens or closes a conflict whose ends it cannot bisect itself (a bisection sample at an
obstacle pose only a pose function gives, or where a pair touches), that sample's results given
(:data:`SAMPLED`: the loop refines the conflict's ends), or before the sample it could not finish
(:data:`HANDOVER`): a reader that
cannot answer or a value that is not finite (the Python path raises its error), a step that cannot advance,
the last samples before ``max_samples``.  It never decides anything the Python loop would not: the tests
compare the two sample by sample.

Arrays are packed in two flat buffers (floats ``F`` and integers ``I``) with a layout table, so that one call
takes seventeen arguments (numba's dispatch costs about 0.06 us per argument).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..splines._bound_kernels import hermite_state_kernel
from ._gjk import WARM_LEN, gjk_warm
from ._lever_kernels import between_ranges, prelude_kernel, state_flags
from ._placement import (
    JOINT_KINDS,
    MOTION_COLUMNS,
    _centres,
    fk_kernel,
    motion_pose,
    place_declared,
    place_declared_many,
)
from ._placement import warm_up as _placement_warm_up
from ._sample_loop import loop_work_with, obstacle_loop, self_loop
from ._views import _c_view, _f1, _f2, _f3, _reshaped  # noqa: F401 (re-exported: the views of its buffers)

__all__ = ["fk_kernel", "place_kernel", "drive_kernel", "motion_pose", "place_declared", "place_declared_many",
           "FLOATS", "INTS", "SCENE_FLOATS", "SCENE_INTS", "STATE", "DONE", "HANDOVER", "NEED_POSE", "YIELD",
           "NEED_DEPTH", "SAMPLED", "N_STATE", "JOINT_KINDS", "MOTION_COLUMNS", "WARM_LEN", "warm_up"]

#: return codes of :func:`drive_kernel`: the span is covered; the Python loop goes on from the state; the
#: obstacles' poses are needed at ``st[NEED_T]``; the step budget or the record buffer is spent; pair
#: ``st[NEED_K]`` touches or overlaps at the sample at ``st[NEED_T]`` (configuration ``st[N_STATE:]``): its
#: exact distance (coal's, with its depth) is needed in ``given`` / ``given_d``
#: :data:`SAMPLED`: as :data:`HANDOVER`, with the forward sample at ``st[T]`` already taken (its results in
#: ``st[P_BEST:]`` and, per conflict key, in ``kv``)
DONE, HANDOVER, NEED_POSE, YIELD, NEED_DEPTH, SAMPLED = 0, 1, 2, 3, 4, 5

#: the float arrays of the buffer ``F`` (name, number of dimensions) and the integer arrays of ``I``, in order
#: (the robot's arrays first, the scene's last: ``SCENE_FLOATS`` and ``SCENE_INTS`` of each are the scene's)
FLOATS = (("lower", 1), ("upper", 1), ("axes", 2), ("between", 3), ("radius_rev", 2), ("rho", 1), ("anc_rev", 2),
          ("R", 2), ("sp_rsum", 1), ("local", 3), ("epts", 2), ("einfl", 1), ("place", 3), ("jaxis", 2),
          ("clocal", 2), ("C0", 2), ("rsum", 2), ("V", 1), ("ppts", 2), ("pinfl", 1), ("motion", 2))
INTS = (("jblk", 1), ("cols", 1), ("moves", 2), ("ex_a", 2), ("ex_b", 2), ("sp_a", 1), ("sp_b", 1), ("ljblk", 1),
        ("e_off", 1), ("pa", 1), ("pb", 1), ("prism", 1), ("parent", 1), ("jkind", 1), ("vidx", 1), ("cjoint", 1),
        ("p_off", 1))
SCENE_FLOATS, SCENE_INTS = 5, 1

# layout rows (compile-time constants): floats first, then integers
(_LOWER, _UPPER, _AXES, _BETWEEN, _RREV, _RHO, _ANC, _R, _SPRSUM, _LOCAL, _EPTS, _EINFL, _PLACE, _JAXIS, _CLOCAL,
 _C0, _RSUM, _V, _PPTS, _PINFL, _MOTION) = range(21)
(_JBLK, _COLS, _MOVES, _EXA, _EXB, _SPA, _SPB, _LJBLK, _EOFF, _PA, _PB, _PRISM, _PARENT, _JKIND, _VIDX, _CJOINT,
 _POFF) = range(21, 38)

#: ``st[MOVING]``: no moving obstacle, some placed by their pose functions (:data:`NEED_POSE`), or all of the
#: moving ones declared motions the driver places itself (:func:`motion_pose`)
STILL, CALLED, DECLARED = 0.0, 1.0, 2.0

#: the state vector ``st`` of :func:`drive_kernel` (float64): index of each entry
STATE = ("t", "t_prev", "guess", "isl_lo", "isl_hi", "isl_c", "has_isl", "phase", "pose_t", "min_clear", "min_time",
         "min_self", "samples", "evaluations", "queries", "a", "b", "max_samples", "m", "tol", "kind", "need_t",
         "n_rec", "n_unc", "steps_left", "moving", "second", "k_lo", "k_hi", "safety", "slack", "strided",
         "conflict_step", "need_k", "given_t", "n_given", "p_best", "p_step", "p_unproved", "p_outside",
         "p_self", "p_measured", "n_cc", "own_open", "lazy", "lazy_on")
(T, T_PREV, GUESS, ISL_LO, ISL_HI, ISL_C, HAS_ISL, PHASE, POSE_T, MIN_CLEAR, MIN_TIME, MIN_SELF, SAMPLES, EVALS,
 QUERIES, A, B, MAX_SAMPLES, M, TOL, KIND, NEED_T, N_REC, N_UNC, STEPS_LEFT, MOVING, SECOND, K_LO, K_HI, SAFETY,
 SLACK, STRIDED, CONFLICT_STEP, NEED_K, GIVEN_T, N_GIVEN, P_BEST, P_STEP, P_UNPROVED, P_OUTSIDE, P_SELF,
 P_MEASURED, N_CC, OWN_OPEN, LAZY, LAZY_ON) = range(46)
_A_AT = A  # the index of ``a``, under another name where the kernels' axes arrays are called A
#: the columns of the open conflicts ``oc`` (n_keys, 6) of :func:`drive_kernel`: open (1.0 / 0.0), smallest
#: distance, its time, depth known (1.0 / 0.0), time of the last sample inside, start time
OPEN, O_MIN, O_TMIN, O_KNOWN, O_TLAST, O_START = range(6)
#: the columns of the conflicts :func:`drive_kernel` closed, ``cc`` (n, 6): key, start, end, smallest distance,
#: its time, depth known (1.0 / 0.0)
C_KEY, C_START, C_END, C_MIN, C_TMIN, C_KNOWN = range(6)
#: ``st`` holds the state entries, then the configuration of a :data:`NEED_DEPTH` sample (dof entries)
N_STATE = len(STATE)


@njit(cache=True, inline="always")
def place_kernel(q, F, I, lay, oMi, G, centres):  # pragma: no cover
    """Place the robot of the packed arrays at ``q``: the joint placements into ``oMi`` / ``G`` (:func:`fk_kernel`)
    and the elements' bounding-sphere centres into ``centres``."""
    fk_kernel(q, _f1(I, lay, _PARENT), _f1(I, lay, _JKIND), _f1(I, lay, _VIDX), _f3(F, lay, _PLACE),
              _f2(F, lay, _JAXIS), oMi, G)
    _centres(G, _f1(I, lay, _CJOINT), _f2(F, lay, _CLOCAL), _f2(F, lay, _C0), centres)


@njit(cache=True)
def _sample(t, h, sa, sb, st, F, I, lay, times, knots, piece_c, Hp, rdr, G, oMi, centres, O, A, out, drift, omega,
            lb, L, dist, state, res, given, given_d, sc, work):  # pragma: no cover
    """One sample at ``t`` with step ``h`` and the speed bound on [sa, sb]: ``(ok, best, violated, tau, unproved,
    outside, self_best, measured, need)``; ``ok`` False where the Python path must take it (see the module
    docstring) or where pair ``need`` (>= 0) touches or overlaps and is not in ``given``.  The configuration is
    left in ``rdr[0]``.  ``work``: the pair loop's work arrays (:func:`._sample_loop.loop_work`) and the
    radii's joint ranges (:func:`._lever_kernels.between_ranges`)."""
    if hermite_state_kernel(times, knots, int(st[K_LO]), int(st[K_HI]), t, sa, sb, t - h, t + h, st[SAFETY],
                            rdr) != 1:
        return False, 0.0, False, 0.0, False, False, 0.0, 0, -1
    flags = state_flags(rdr, _f1(F, lay, _LOWER), _f1(F, lay, _UPPER))
    if flags & 3:
        return False, 0.0, False, 0.0, False, False, 0.0, 0, -1
    second = st[SECOND] != 0.0 and h > 0.0 and (flags & 4) == 0
    q = rdr[0]
    s = rdr[2]
    place_kernel(q, F, I, lay, oMi, G, centres)
    cols = _f1(I, lay, _COLS)
    moves = _f2(I, lay, _MOVES)
    rho = _f1(F, lay, _RHO)
    between = _f3(F, lay, _BETWEEN)
    V = _f1(F, lay, _V)
    total = prelude_kernel(G, _f1(I, lay, _JBLK), _f2(F, lay, _AXES), centres, piece_c, _f2(F, lay, _RSUM), V,
                           _f1(I, lay, _SPA), _f1(I, lay, _SPB), _f1(F, lay, _SPRSUM), _f2(I, lay, _EXA),
                           _f2(I, lay, _EXB), _f2(F, lay, _R), s, h, between, _f2(F, lay, _RREV), rho, moves, cols,
                           _f2(F, lay, _ANC), st[SLACK], O, A, out, drift, omega, lb, L, work[5])
    if not abs(total) < math.inf:
        return False, 0.0, False, 0.0, False, False, 0.0, 0, -1
    for i in range(cols.shape[0]):
        sc[i] = s[cols[i]]
    qd = rdr[1] if second else s
    acc = rdr[3] if second else s
    m = st[M]
    tol = st[TOL]
    if st[KIND] == 0.0:
        elems = (_f1(I, lay, _LJBLK), _f3(F, lay, _LOCAL), _f2(F, lay, _EPTS), _f1(I, lay, _EOFF), _f1(F, lay, _EINFL))
        pieces = (Hp, _f2(F, lay, _PPTS), _f1(I, lay, _POFF), _f1(F, lay, _PINFL), V)
        levers = (cols, moves, rho, _f1(I, lay, _PRISM), between)
        code = obstacle_loop(lb, L, m, h, tol, G, elems, pieces, centres, O, A, drift, omega, sc, out, levers, s,
                             (second, qd, acc), given, given_d, dist, state, res, work, st[LAZY])
    else:
        code = self_loop(lb, L, m, h, tol, G, _f1(I, lay, _LJBLK), _f3(F, lay, _LOCAL), _f2(F, lay, _EPTS),
                         _f1(I, lay, _EOFF), _f1(F, lay, _EINFL), _f1(I, lay, _PA), _f1(I, lay, _PB), given, given_d,
                         dist, state, res, work)
    if code == 3:  # a pair touches or overlaps: its depth is coal's (asked of the caller)
        return False, 0.0, False, 0.0, False, False, 0.0, 0, int(res[4])
    if code != 1:
        return False, 0.0, False, 0.0, False, False, 0.0, 0, -1
    violated = False
    for k in range(state.shape[0]):
        if state[k] >= 2:
            violated = True
            break
    best = res[0] if st[KIND] == 0.0 else math.inf
    return True, best, violated, res[1], res[2] != 0.0, (flags & 8) != 0, res[0], int(res[3]), -1


@njit(cache=True)
def _save(st, t, t_prev, guess, ilo, ihi, ic, has_isl, phase):  # pragma: no cover
    st[T] = t
    st[T_PREV] = t_prev
    st[GUESS] = guess
    st[ISL_LO] = ilo
    st[ISL_HI] = ihi
    st[ISL_C] = ic
    st[HAS_ISL] = 1.0 if has_isl else 0.0
    st[PHASE] = phase


@njit(cache=True)
def _commit(st, rec, n_rec, t, best, outside, self_best, measured):  # pragma: no cover
    """Count a finished sample: its record (t, clearance, outside the limits) and the sweep's minima."""
    rec[n_rec, 0] = t
    rec[n_rec, 1] = best
    rec[n_rec, 2] = 1.0 if outside else 0.0
    st[SAMPLES] += 1.0
    st[EVALS] += 1.0
    st[QUERIES] += measured
    if best < st[MIN_CLEAR]:
        st[MIN_CLEAR] = best
        st[MIN_TIME] = t
    if st[KIND] != 0.0 and self_best < st[MIN_SELF]:
        st[MIN_SELF] = self_best
    return n_rec + 1


@njit(cache=True)
def _forget_given(st, t, given):  # pragma: no cover
    """The depths in ``given`` belong to the sample at ``st[GIVEN_T]``: cleared before a sample at another time."""
    if st[N_GIVEN] > 0.0 and st[GIVEN_T] != t:
        for k in range(given.shape[0]):
            given[k] = 0
        st[N_GIVEN] = 0.0
        st[GIVEN_T] = math.nan


@njit(cache=True)
def _ask_depth(st, need, t, rdr):  # pragma: no cover
    """:data:`NEED_DEPTH` for pair ``need`` at the sample at ``t`` (its configuration into ``st``), else
    :data:`HANDOVER`."""
    if need < 0:
        return HANDOVER
    st[NEED_K] = need
    st[NEED_T] = t
    base = N_STATE
    for j in range(rdr.shape[1]):
        st[base + j] = rdr[0, j]
    return NEED_DEPTH


@njit(cache=True)
def _placed(st, t, declared, mot, Hp, piece_c):  # pragma: no cover
    """Whether the moving obstacles are placed at ``t`` [s] (now, if declared); else ``st[NEED_T]`` = ``t``."""
    if st[POSE_T] == t:
        return True
    if declared and place_declared(t, mot, Hp, piece_c):
        st[POSE_T] = t
        return True
    st[NEED_T] = t
    return False


@njit(cache=True)
def _key_violates(j, t, st, F, I, lay, times, knots, piece_c, Hp, rdr, G, oMi, centres, O, A, out, drift, omega, lb,
                  L, dist, state, res, given, given_d, sc, work, pkey, moving, declared,
                  mot):  # pragma: no cover
    """Whether a pair of conflict key ``j`` is below the margin at ``t`` [s] (an exact sample without a step,
    as :meth:`.sweep.Sweep._pair_violates` decides it): 1 or 0, counted as an evaluation; -1 where the Python
    loop must decide (an obstacle placed by its pose function, a pair that touches or overlaps, a
    configuration the compiled sample does not take)."""
    if moving and not _placed(st, t, declared, mot, Hp, piece_c):
        return -1
    _forget_given(st, t, given)
    st[LAZY] = math.inf if st[LAZY_ON] != 0.0 else 0.0  # no step: only the violations count
    ok, _, _, _, _, _, _, measured, _ = _sample(
        t, 0.0, t, t, st, F, I, lay, times, knots, piece_c, Hp, rdr, G, oMi, centres, O, A, out, drift, omega, lb, L,
        dist, state, res, given, given_d, sc, work)
    if not ok:
        return -1
    st[EVALS] += 1.0
    st[QUERIES] += measured
    for k in range(state.shape[0]):
        if state[k] >= 2 and pkey[k] == j:
            return 1
    return 0


@njit(cache=True)
def _refine_key(j, lo, hi, start, st, F, I, lay, times, knots, piece_c, Hp, rdr, G, oMi, centres, O, A, out, drift,
                omega, lb, L, dist, state, res, given, given_d, sc, work, pkey, moving, declared,
                mot):  # pragma: no cover
    """The margin crossing of key ``j`` in [lo, hi] bisected to ``st[TOL]`` (:meth:`.sweep.Sweep._refine`): the
    outer end (clear side), or NaN where a bisection sample must be the Python loop's."""
    while hi - lo > st[TOL]:
        mid = 0.5 * (lo + hi)
        v = _key_violates(j, mid, st, F, I, lay, times, knots, piece_c, Hp, rdr, G, oMi, centres, O, A, out, drift,
                          omega, lb, L, dist, state, res, given, given_d, sc, work, pkey, moving, declared,
                          mot)
        if v < 0:
            return math.nan
        if (v == 1) == start:
            hi = mid
        else:
            lo = mid
    return lo if start else hi


@njit(cache=True)
def drive_kernel(st, F, I, lay, times, knots, piece_c, Hp, rec, unc, pkey, oc, given, given_d,
                 kv, cc, warm):  # pragma: no cover
    """Run the sweep from the state ``st`` (see :data:`STATE`) until it is covered, handed back, needs the
    obstacles' poses or has spent ``st[STEPS_LEFT]`` samples or the record buffer ``rec`` (n, 3).  The samples
    are recorded in ``rec`` (``st[N_REC]`` rows), the uncovered stretches in ``unc`` (``st[N_UNC]`` rows).

    Inside open conflicts (``oc``, see :data:`OPEN`; ``pkey[k]``: the conflict key of pair ``k``) a forward
    sample whose violating keys are exactly the open ones extends them (smallest distance, depth, last
    time) and steps as the Python loop does (the conflict stride, ``st[STRIDED]`` after the step); a sample
    that opens or closes a conflict has the conflict's ends bisected (``st[OWN_OPEN]``; the closed ones in
    ``cc``, ``st[N_CC]`` rows, see :data:`C_KEY`), or is handed back where that takes the Python loop (or
    ``cc`` has no room).  The bisection samples count as evaluations, not against ``st[STEPS_LEFT]``.
    ``warm`` (n_pairs, :data:`WARM_LEN`): the pairs' GJK warm-start records (:func:`._gjk.gjk_warm`), kept by
    the caller over the calls of one sweep (so that its answers do not depend on where the calls break).
    Returns :data:`DONE`, :data:`HANDOVER`, :data:`NEED_POSE`, :data:`YIELD`, :data:`NEED_DEPTH` or
    :data:`SAMPLED`; ``st`` then holds the state to go on from (before the sample that was not finished)."""
    dof = knots.shape[2]
    n_el = _f2(F, lay, _R).shape[0]
    nr = _f2(F, lay, _AXES).shape[0]
    n_pairs = lay[_RSUM, 1] * lay[_RSUM, 2] + lay[_SPA, 1]
    rdr = np.empty((4, dof))
    G = np.empty((3, 4 * (lay[_PLACE, 1] - 1)))
    oMi = np.empty((lay[_PLACE, 1], 4, 4))
    centres = np.empty((n_el, 3))
    O = np.empty((nr, 3))
    A = np.empty((nr, 3))
    out = np.empty((n_el, dof))
    drift = np.empty((n_el, nr))
    omega = np.empty(nr)
    lb = np.empty(n_pairs)
    L = np.empty(n_pairs)
    dist = np.empty(n_pairs)
    state = np.empty(n_pairs, np.int64)
    res = np.zeros(5)
    sc = np.empty(_f1(I, lay, _COLS).shape[0])
    kr = between_ranges(_f3(F, lay, _BETWEEN))  # the joints the radii visit (the same values, fewer terms)
    S_, H_, fw_, order_, _ = loop_work_with(n_pairs, warm)
    work = (S_, H_, fw_, order_, warm, kr)
    # the bisection samples of conflict ends keep their own warm starts: the forward samples' records are then
    # the same whether the ends are bisected here or by the Python loop
    work_b = (S_, H_, fw_, order_, gjk_warm(n_pairs), kr)
    n_keys = oc.shape[0]
    kd = np.empty(n_keys)
    kk = np.empty(n_keys, np.bool_)
    ends = np.empty(n_keys)
    any_open = False
    for j in range(n_keys):
        if oc[j, OPEN] != 0.0:
            any_open = True
    t, t_prev, guess = st[T], st[T_PREV], st[GUESS]
    ilo, ihi, ic = st[ISL_LO], st[ISL_HI], st[ISL_C]
    has_isl = st[HAS_ISL] != 0.0
    phase = int(st[PHASE])
    b, tol, max_samples = st[B], st[TOL], st[MAX_SAMPLES]
    moving = st[MOVING] != STILL
    declared = st[MOVING] == DECLARED
    mot = _f2(F, lay, _MOTION)
    n_rec = 0
    n_unc = 0
    code = YIELD
    while True:
        _save(st, t, t_prev, guess, ilo, ihi, ic, has_isl, phase)
        if phase == 0:
            if t >= b:
                code = DONE if st[SAMPLES] > 0.0 and not any_open else HANDOVER
                break
            if st[STEPS_LEFT] <= 0.0 or n_rec + 2 > rec.shape[0]:
                code = YIELD
                break
            if st[SAMPLES] + 3.0 > max_samples:  # the Python loop takes the samples up to the cap
                code = HANDOVER
                break
            if has_isl and ilo <= t:
                t_prev = ic
                t = t if t >= ihi else ihi
                has_isl = False
                continue
            if not has_isl and not any_open:
                g = guess if guess < 0.5 * (b - t) else 0.5 * (b - t)
                if g > tol:
                    tc = t + g
                    if moving and not _placed(st, tc, declared, mot, Hp, piece_c):
                        code = NEED_POSE
                        break
                    _forget_given(st, tc, given)
                    st[LAZY] = 0.0  # its step sets the next guess: every cover counts
                    ok, best, viol, tau, _, outside, self_best, measured, need = _sample(
                        tc, g, t, t + 2.0 * g, st, F, I, lay, times, knots, piece_c, Hp, rdr, G, oMi, centres, O, A,
                        out, drift, omega, lb, L, dist, state, res, given, given_d, sc, work)
                    if not ok:
                        code = _ask_depth(st, need, tc, rdr)
                        break
                    n_rec = _commit(st, rec, n_rec, tc, best, outside, self_best, measured)
                    st[STEPS_LEFT] -= 1.0
                    if not viol and tau >= g:
                        t_prev = tc
                        t = t + 2.0 * g if t + 2.0 * g < b else b
                        guess = 1.5 * g
                        continue
                    if not viol and tau > tol:
                        ilo, ihi, ic = tc - tau, (tc + tau if tc + tau < b else b), tc
                        has_isl = True
                    guess = tau if tau > tol else tol
            phase = 1
            continue
        # the forward sample at t < b
        h = guess if guess < b - t else b - t
        cut = False  # the proposal shortened to reach the island (the Python loop's rule for the next guess)
        if has_isl:
            gap = ilo - t if ilo - t > tol else tol
            if gap < h:
                h = gap
                cut = True
        if moving and not _placed(st, t, declared, mot, Hp, piece_c):
            code = NEED_POSE
            break
        _forget_given(st, t, given)
        # a violation makes it a conflict's sample: a step below the conflict stride is raised to the stride
        st[LAZY] = st[CONFLICT_STEP] if st[LAZY_ON] != 0.0 else 0.0
        ok, best, viol, step, unproved, outside, self_best, measured, need = _sample(
            t, h, t, t + h, st, F, I, lay, times, knots, piece_c, Hp, rdr, G, oMi, centres, O, A, out, drift, omega,
            lb, L, dist, state, res, given, given_d, sc, work)
        if not ok:
            code = _ask_depth(st, need, t, rdr)
            break
        if viol or any_open:  # the violating keys must be the open ones (else a conflict opens or closes)
            for j in range(n_keys):
                kd[j] = math.inf
                kk[j] = True
            same = True
            for k in range(state.shape[0]):
                if state[k] >= 2:
                    j = pkey[k]
                    if oc[j, OPEN] == 0.0:
                        same = False
                    if dist[k] < kd[j]:
                        kd[j] = dist[k]
                    if state[k] != 2:
                        kk[j] = False
            for j in range(n_keys):
                if oc[j, OPEN] != 0.0 and not kd[j] < math.inf:
                    same = False
            if not same:  # conflicts open or close: here (their ends bisected), else in the Python loop
                for j in range(n_keys):
                    kv[j, 0] = kd[j]
                    kv[j, 1] = 1.0 if kk[j] else 0.0
                st[P_BEST] = best
                st[P_STEP] = step
                st[P_UNPROVED] = 1.0 if unproved else 0.0
                st[P_OUTSIDE] = 1.0 if outside else 0.0
                st[P_SELF] = self_best
                st[P_MEASURED] = measured
                n_cc = int(st[N_CC])
                handled = st[OWN_OPEN] != 0.0 and n_cc + n_keys <= cc.shape[0]
                if handled:
                    prev_strided = st[STRIDED] != 0.0
                    for j in range(n_keys):
                        ends[j] = math.nan
                        if kd[j] < math.inf and oc[j, OPEN] == 0.0:  # opens: its start
                            if t == st[_A_AT]:
                                ends[j] = t
                            else:
                                ends[j] = _refine_key(j, t_prev, t, True, st, F, I, lay, times, knots, piece_c, Hp,
                                                      rdr, G, oMi, centres, O, A, out, drift, omega, lb, L, dist,
                                                      state, res, given, given_d, sc, work_b, pkey, moving,
                                                      declared, mot)
                        elif not kd[j] < math.inf and oc[j, OPEN] != 0.0:  # closes: its end
                            if prev_strided:
                                ends[j] = t
                            else:
                                ends[j] = _refine_key(j, oc[j, O_TLAST], t, False, st, F, I, lay, times, knots,
                                                      piece_c, Hp, rdr, G, oMi, centres, O, A, out, drift, omega, lb,
                                                      L, dist, state, res, given, given_d, sc, work_b, pkey,
                                                      moving, declared, mot)
                        else:
                            continue
                        if ends[j] != ends[j]:
                            handled = False
                            break
                if not handled:
                    code = SAMPLED
                    break
                for j in range(n_keys):
                    if ends[j] != ends[j]:
                        continue
                    if oc[j, OPEN] != 0.0:  # the closed conflict, recorded for the Python loop
                        cc[n_cc, C_KEY] = j
                        cc[n_cc, C_START] = oc[j, O_START]
                        cc[n_cc, C_END] = ends[j]
                        cc[n_cc, C_MIN] = oc[j, O_MIN]
                        cc[n_cc, C_TMIN] = oc[j, O_TMIN]
                        cc[n_cc, C_KNOWN] = oc[j, O_KNOWN]
                        n_cc += 1
                        oc[j, OPEN] = 0.0
                    else:
                        oc[j, OPEN] = 1.0
                        oc[j, O_MIN] = kd[j]
                        oc[j, O_TMIN] = t
                        oc[j, O_KNOWN] = 1.0 if kk[j] else 0.0
                        oc[j, O_TLAST] = t
                        oc[j, O_START] = ends[j]
                st[N_CC] = n_cc
                any_open = False
                for j in range(n_keys):
                    if oc[j, OPEN] != 0.0:
                        any_open = True
        lo_unc = math.nan
        strided = any_open and step < st[CONFLICT_STEP]
        if strided:
            step = st[CONFLICT_STEP] if st[CONFLICT_STEP] < b - t else b - t
        elif step < tol:
            step = tol if tol < b - t else b - t
            if unproved:
                if n_unc >= unc.shape[0]:
                    code = HANDOVER
                    break
                lo_unc = t
        t_next = t + step if t + step < b else b
        if not t_next > t:
            code = HANDOVER
            break
        if lo_unc == lo_unc:
            unc[n_unc, 0] = t
            unc[n_unc, 1] = t + step
            n_unc += 1
        if any_open:
            for j in range(n_keys):
                if oc[j, OPEN] != 0.0:
                    oc[j, O_TLAST] = t
                    if not kk[j]:
                        oc[j, O_KNOWN] = 0.0
                    if kd[j] < oc[j, O_MIN]:
                        oc[j, O_MIN] = kd[j]
                        oc[j, O_TMIN] = t
        st[STRIDED] = 1.0 if strided else 0.0
        n_rec = _commit(st, rec, n_rec, t, best, outside, self_best, measured)
        st[STEPS_LEFT] -= 1.0
        t_prev = t
        t = t_next
        g15 = 1.5 * step
        g15 = g15 if g15 > tol else tol
        if not (cut and step >= h and guess > g15):
            guess = g15
        phase = 0
    st[N_REC] = n_rec
    st[N_UNC] = n_unc
    return code


def warm_up() -> None:
    """Compile (or load from the cache) the placements (:func:`._placement.warm_up`) and :func:`drive_kernel`
    with a sweep's argument types."""
    _placement_warm_up()
    st = np.zeros(N_STATE + 1)
    st[B] = -1.0  # t >= b at once: nothing is sampled
    lay = np.zeros((len(FLOATS) + len(INTS), 4), np.int64)
    lay[:, 1:] = 0
    lay[_PLACE, 1:] = (1, 4, 4)
    lay[_R, 1:3] = (0, 1)
    times, knots = np.zeros(2), np.zeros((2, 2, 1))
    times.flags.writeable = False  # as the trajectories hand them over
    knots.flags.writeable = False
    drive_kernel(st, np.zeros(16), np.zeros(0, np.int64), lay, times, knots, np.zeros((0, 3)), np.zeros((0, 4, 4)),
                 np.zeros((4, 3)), np.zeros((2, 2)), np.zeros(0, np.int64), np.zeros((0, 6)), np.zeros(0, np.int64),
                 np.zeros(0), np.zeros((0, 2)), np.zeros((1, 6)), np.zeros((0, WARM_LEN)))


