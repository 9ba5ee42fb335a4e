"""The compiled driver of a sweep (:class:`CompiledSweep`, a mix-in of :class:`.sweep.Sweep`):
:func:`._sweep_driver.drive_kernel` runs many samples of :meth:`Sweep.run` in one call -- clear stretches, the
inside of open conflicts, and the conflicts that open or close (their ends bisected there; this module makes
the :class:`Conflict` records of the closed ones) -- and hands the sweep back to the Python loop wherever that
loop has more to do than step: a conflict end a bisection sample of the kernel cannot decide, a value is not
finite, the sample cap is near (see the kernel's module docstring).  The kernel returns to this module for
what only Python has:
a moving obstacle's pose at a sample's time (asked of the obstacle, as on every path) and coal's exact
distance of a pair that touches or overlaps.

It applies where the per-sample compiled path does (:meth:`.compiled_sample.CompiledSample._loop_setup`), the
trajectory's compiled reader covers the span (:meth:`splineopt.Trajectory.sampler`), the robot has no
prismatic joint and :func:`._placement.fk_kernel` gives pinocchio's joint and element placements for it
(checked once per robot at two configurations each, to 1e-12); it then takes a sweep's first sample too.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import pinocchio as pin

from . import config_radii

__all__ = ["CompiledSweep", "USE_DRIVER", "KERNEL_OPENS", "LAZY_CONFLICT_SAMPLES", "place_pieces"]

#: whether sweeps run in the compiled driver where it applies (False: sample by sample in :meth:`Sweep.run`;
#: the tests compare the two)
USE_DRIVER = True

#: whether the driver opens and closes conflicts itself (their ends bisected by exact samples of the conflict's
#: pairs, as :meth:`.sweep.Sweep._refine` does) instead of handing such a sample back to the Python loop
#: (False: the Python loop does; the tests compare the two)
KERNEL_OPENS = True

#: whether the driver measures the pairs of a sample below the margin for their distance only where their
#: covers cannot change what the sweep does: after a violation in a sample whose step the conflict stride
#: replaces, and in the bisection samples of conflict ends (:func:`._sample_loop.obstacle_loop`'s
#: ``lazy_below``; False: every pair certified as on the Python path; the tests compare the two)
LAZY_CONFLICT_SAMPLES = True

#: samples per driver call when the check has a time budget (the clock is read between calls): at least
#: BUDGET_STEPS, and as many as BUDGET_SHARE of the budget left buys at the largest time per evaluation
#: measured on the engine -- before a call has measured one, at PRIOR_COST [s] (about a hundred times what an
#: evaluation takes on the bundled arms) -- at most RECORD_ROWS
BUDGET_STEPS = 16
BUDGET_SHARE = 0.25
PRIOR_COST = 1e-3
#: rows of the sample record of one call
RECORD_ROWS = 256


_DRIVER: Any = None  # the driver module once imported


def _driver() -> Any:
    """The driver module, or None (numba missing, compiled loops off)."""
    global _DRIVER
    if config_radii._compiled() is None:
        return None
    if _DRIVER is None:
        try:
            from . import _sweep_driver
        except ImportError:  # pragma: no cover - numba missing (the compiled loops above would be off too)
            return None
        _DRIVER = _sweep_driver
    return _DRIVER


def _fk_tables(robot: Any, drv: Any) -> dict[str, np.ndarray] | None:
    """The joint tables of :func:`._placement.fk_kernel` for ``robot``, or None where a joint is not one
    of its kinds or its placements differ from pinocchio's (at the neutral and one generic configuration)."""
    got = getattr(robot, "_fk_tables", None)
    if got is not None:
        return got or None
    model = robot.model
    nj = model.njoints
    parent = np.zeros(nj, np.int64)
    kind = np.zeros(nj, np.int64)
    vidx = np.zeros(nj, np.int64)
    place = np.zeros((nj, 4, 4))
    place[0] = np.eye(4)
    axis = np.zeros((nj, 3))
    tables: dict[str, np.ndarray] | bool = False
    ok = robot._centre_map is not None and nj >= 2
    local_axes = None
    for j in range(1, nj if ok else 1):
        jm = model.joints[j]
        k = drv.JOINT_KINDS.get(jm.shortname())
        if k is None or jm.nv != 1:
            ok = False
            break
        parent[j], kind[j], vidx[j] = int(model.parents[j]), k, int(jm.idx_v)
        place[j] = model.jointPlacements[j].homogeneous
        if k in (3, 7):  # the joint's own motion subspace [v; w] in its frame: the axis of a slide / a turn
            if local_axes is None:
                data = model.createData()
                pin.computeJointJacobians(model, data, pin.neutral(model))
                local_axes = data
            S = pin.getJointJacobian(model, local_axes, j, pin.ReferenceFrame.LOCAL)[:, jm.idx_v]
            axis[j] = S[:3] if k == 7 else S[3:]
    if ok:
        oMi, G = np.zeros((nj, 4, 4)), np.zeros((3, 4 * (nj - 1)))
        for q in (np.zeros(robot.dof), np.linspace(0.3, 1.1, robot.dof)):
            q = np.clip(q, robot.lower, robot.upper)
            drv.fk_kernel(q, parent, kind, vidx, place, axis, oMi, G)
            robot.place(q)
            if not np.all(np.abs(G - robot._regressor) <= 1e-12):
                ok = False
                break
    if ok:
        tables = dict(parent=parent, jkind=kind, vidx=vidx, place=place, jaxis=axis)
    robot._fk_tables = tables
    return tables or None


def motion_row(row: np.ndarray, motion: Any) -> None:
    """Fill the first columns of a row of the driver's ``motion`` array (see :data:`._placement.MOTION_COLUMNS`)
    with a declared motion: its flag and parameters (the piece's local centre, columns 21-23, is the caller's)."""
    row[0] = 1.0
    row[1:21] = motion.params


def _declared_motions(eng: Any, drv: Any) -> np.ndarray:
    """The driver's ``motion`` array of ``eng``'s pieces (see :data:`._placement.MOTION_COLUMNS`): a row
    per piece, zero for pieces of static obstacles and of pose functions."""
    mot = np.zeros((eng.n_pieces, drv.MOTION_COLUMNS))
    k = 0
    for o in eng.scene.obstacles:
        for _ in o.pieces:
            if o.motion is not None:
                motion_row(mot[k], o.motion)
                mot[k, 21:24] = eng._piece_local[k]
            k += 1
    return mot


def centre_tables(robot: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The tables of :func:`._placement._centres` from ``robot``'s sphere-centre map (not None): per element the
    joint its centre rides on (-1: fixed) and the centre in that joint's frame, and the fixed offsets ``C0``
    (n_elements, 3), zeros where the map has none."""
    W, C0 = robot._centre_map
    n_el = W.shape[0]
    cjoint = np.full(n_el, -1, np.int64)
    clocal = np.zeros((n_el, 3))
    for e in range(n_el):
        hits = np.flatnonzero(W[e, 0::4] == 1.0)
        if hits.size:
            cjoint[e] = int(hits[0])
            clocal[e] = W[e, 4 * hits[0] + 1:4 * hits[0] + 4]
    return cjoint, clocal, np.zeros((n_el, 3)) if C0 is None else np.ascontiguousarray(C0, dtype=float)


def declared(scene: Any) -> bool:
    """Whether ``scene`` moves and each of its moving obstacles is a declared motion (the compiled code
    places them: :func:`._placement.place_declared`)."""
    return bool(scene.moving) and all(o.motion is not None for o in scene.obstacles if o.moving)


def place_at_times(eng: Any, packed: dict[str, Any], ts: np.ndarray, Hp: np.ndarray, pc: np.ndarray) -> None:
    """Every piece of ``eng``'s scene at each time ``ts[i]`` [s]: its pose in ``Hp[i]`` (T, n_pieces, 4, 4)
    and bounding-sphere centre in ``pc[i]`` (T, n_pieces, 3); declared motions in one compiled call
    (``packed``: the driver's arrays), pose functions one time after the other."""
    scene = eng.scene
    if not scene.moving or declared(scene):
        place_pieces(eng, float(ts[0]), Hp[0])
        pc[0] = eng.piece_centre
        Hp[1:], pc[1:] = Hp[0], pc[0]
        if not scene.moving or _driver().place_declared_many(np.asarray(ts, dtype=np.float64), packed["motion"],
                                                             Hp, pc):
            return
    for i, t in enumerate(np.asarray(ts, dtype=float).tolist()):
        place_pieces(eng, t, Hp[i])  # a pose function (or a value not finite: the obstacle raises)
        pc[i] = eng.piece_centre


def place_pieces(eng: Any, t: float, Hp: np.ndarray) -> None:
    """Place ``eng``'s scene at ``t`` [s] (moving obstacles; static ones wherever they are now) and copy every
    piece's pose into ``Hp`` (n_pieces, 4, 4)."""
    eng._update_pieces(t)
    for p, pose in enumerate(eng._piece_pose):
        Hp[p] = pose()


def _element_poses_match(robot: Any, drv: Any, fk: dict[str, np.ndarray], lp: dict[str, Any]) -> bool:
    """Whether the element poses the kernels form from :func:`._placement.fk_kernel` and the elements'
    fixed placements in their joints (``lp``: the loop arrays) equal pinocchio's frame placements, to 1e-12,
    at two configurations (so that the driver may take a sweep's first sample too)."""
    from ._sample_loop import element_poses_kernel

    nj = robot.model.njoints
    oMi, G = np.zeros((nj, 4, 4)), np.zeros((3, 4 * (nj - 1)))
    frames = robot.element_frames
    got = np.zeros((len(frames), 4, 4))
    for q in (np.zeros(robot.dof), np.linspace(-0.7, 0.9, robot.dof)):
        q = np.clip(q, robot.lower, robot.upper)
        drv.fk_kernel(q, fk["parent"], fk["jkind"], fk["vidx"], fk["place"], fk["jaxis"], oMi, G)
        element_poses_kernel(G, lp["jblk"], lp["local"], got)
        robot.place(q)
        ref = np.stack([robot.data.oMf[int(fr)].homogeneous for fr in frames])
        if not np.all(np.abs(got - ref) <= 1e-12):
            return False
    return True


def _frozen(x: np.ndarray) -> np.ndarray:
    """A read-only view of ``x`` (the driver is compiled once, for the trajectories' read-only arrays)."""
    if not x.flags.writeable:
        return x
    v = x.view()
    v.flags.writeable = False
    return v


def _pack(arrays: dict[str, np.ndarray], spec: tuple, dtype: Any, lay: list) -> np.ndarray | None:
    """One flat buffer of ``arrays`` in the order of ``spec`` (name, ndim); appends their layout rows (None
    where an array has another number of dimensions)."""
    parts, off = [], 0
    for name, ndim in spec:
        x = np.ascontiguousarray(arrays[name], dtype=dtype)
        if x.ndim != ndim:
            return None
        dims = list(x.shape) + [1] * (3 - x.ndim)
        lay.append([off] + dims)
        parts.append(x.ravel())
        off += x.size
    return np.concatenate(parts) if parts else np.zeros(0, dtype)


class _Open:
    """A conflict the sweep is inside: start, last sample inside, smallest distance and its time, depth known."""

    __slots__ = ("t_start", "t_last", "min_d", "t_min", "known")

    def __init__(self, t_start: float, t: float, d: float, known: bool) -> None:
        self.t_start, self.t_last, self.min_d, self.t_min, self.known = t_start, t, d, t, known


class CompiledSweep:
    """The compiled driver of a :class:`.sweep.Sweep` (which supplies ``_fast``, ``_loop``, ``_reader``, ``robot``,
    ``eng``, ``sp``, ``slides``, ``R``, ``m``, ``self_m``, ``tol``, ``deadline`` and the sweep's records)."""

    #: whether the driver's GJK warm-start records (kept with its arrays on the engine) are this sweep's:
    #: emptied at its first run, so that a sweep's answers never depend on the sweeps before it
    _warm_own = False

    def driven(self, a: float, b: float) -> bool:
        """Whether the compiled driver takes this sweep's run over [a, b] [s] (the trajectory's compiled reader
        of it taken, as the run takes it)."""
        self._read(a, b)
        return self._drive_setup() is not None

    def _drive_setup(self) -> dict[str, Any] | None:
        """The driver's arrays for this sweep (robot and scene arrays kept on the engine), or None where it
        does not apply (see the module docstring)."""
        reader, lp, f = self._reader, self._loop, self._fast
        if not USE_DRIVER or reader is None or lp is None or f is None or self.slides:
            return None
        drv = _driver()
        if drv is None or getattr(reader, "_kernel", None) is not drv.hermite_state_kernel:
            return None
        key = ("drive", lp["kind"], self.n_obs, self.n_self)
        cache = self._arrays_cache()
        if key not in cache:
            cache[key] = self._drive_arrays(drv)
        packed = cache[key]
        if packed is None:
            return None
        if "pkey" not in packed:  # the conflict key of every pair (the pair numbering is the engine's)
            keys = [self._key(k) for k in range(self.n_obs + self.n_self)]
            index = {kk: j for j, kk in enumerate(dict.fromkeys(keys))}
            packed["keys"] = list(index)
            packed["key_index"] = index
            packed["pkey"] = np.array([index[kk] for kk in keys], dtype=np.int64)
            packed["oc"] = np.zeros((len(index), 6))
            packed["cc"] = np.zeros((max(64, 2 * len(index)), 6))
            packed["kv"] = np.zeros((len(index), 2))
            packed["hp_at"] = [None]  # the obstacles' versions whose static poses ``Hp`` holds (all sweeps')
        return dict(packed, drv=drv, times=_frozen(reader.times), knots=_frozen(reader.knots), k_lo=reader.k_lo,
                    k_hi=reader.k_hi, safety=float(reader.safety))

    def _drive_arrays(self, drv: Any) -> dict[str, Any] | None:
        """What :meth:`_drive_setup` keeps on the engine: the robot's packed arrays (kept on the robot, per
        sweep kind) followed by the scene's."""
        robot, eng, f, lp = self.robot, self.eng, self._fast, self._loop
        obstacles = lp["kind"] == "obstacles"
        parts = getattr(robot, "_drive_parts", None)
        if parts is None:
            parts = robot._drive_parts = {}
        rkey = (lp["kind"], self.n_self)
        if rkey not in parts:
            parts[rkey] = self._robot_parts(drv)
        rp = parts[rkey]
        if rp is None:
            return None
        n_el = rp["n_el"]
        scene_f = dict(rsum=eng.radius_sum if obstacles else f["rsum"], V=eng.piece_speed if obstacles else f["V"],
                       ppts=lp.get("ppts", np.zeros((0, 3))), pinfl=lp.get("pinfl", np.zeros(0)),
                       motion=_declared_motions(eng, drv) if obstacles else np.zeros((0, drv.MOTION_COLUMNS)))
        if scene_f["rsum"].shape != (n_el, eng.n_pieces if obstacles else 0):
            return None
        lay_f: list[list[int]] = []
        lay_i: list[list[int]] = []
        Fs = _pack(scene_f, drv.FLOATS[-drv.SCENE_FLOATS:], np.float64, lay_f)
        Is = _pack(dict(p_off=lp.get("p_off", np.zeros(1, np.int64))), drv.INTS[-drv.SCENE_INTS:], np.int64, lay_i)
        if Fs is None or Is is None:
            return None
        lay = np.array(rp["lay_f"] + lay_f + rp["lay_i"] + lay_i, dtype=np.int64)
        n_pairs = self.n_obs + self.n_self
        n_rf, n_ri = len(rp["lay_f"]), len(rp["lay_i"])
        lay[n_rf:n_rf + len(lay_f), 0] += rp["F"].size
        lay[n_rf + len(lay_f) + n_ri:, 0] += rp["I"].size
        return dict(F=np.concatenate([rp["F"], Fs]), I=np.concatenate([rp["I"], Is]), lay=lay, motion=scene_f["motion"],
                    Hp=np.zeros((eng.n_pieces if obstacles else 0, 4, 4)),
                    piece_c=eng.piece_centre if obstacles else np.zeros((0, 3)),
                    rec=np.zeros((RECORD_ROWS, 3)), unc=np.zeros((64, 2)), kv=None,
                    st=np.zeros(drv.N_STATE + self.robot.dof), given=np.zeros(n_pairs, np.int64),
                    given_d=np.zeros(n_pairs), cost=[0.0], warm=np.zeros((n_pairs, drv.WARM_LEN)))

    def _robot_parts(self, drv: Any) -> dict[str, Any] | None:
        """The robot's part of :meth:`_drive_arrays` (packed buffers and their layout rows), or None."""
        robot, f, lp = self.robot, self._fast, self._loop
        fk = _fk_tables(robot, drv)
        if fk is None or not _element_poses_match(robot, drv, fk, lp):
            return None
        cjoint, clocal, C0 = centre_tables(robot)
        n_el = cjoint.shape[0]
        floats = dict(
            lower=robot.lower, upper=robot.upper, axes=f["axes"], between=f["between"], radius_rev=f["radius_rev"],
            rho=f["rho"], anc_rev=f["anc_rev"], R=self.R, sp_rsum=f["sp_rsum"], local=lp["local"], epts=lp["epts"],
            einfl=lp["einfl"], place=fk["place"], jaxis=fk["jaxis"], clocal=clocal,
            C0=C0)
        ints = dict(
            jblk=f["jblk"], cols=f["cols"], moves=f["moves"], ex_a=f["ex_a"], ex_b=f["ex_b"], sp_a=f["sp_a"],
            sp_b=f["sp_b"], ljblk=lp["jblk"], e_off=lp["e_off"], pa=lp.get("pa", np.zeros(0, np.int64)),
            pb=lp.get("pb", np.zeros(0, np.int64)), prism=f["prism"], parent=fk["parent"], jkind=fk["jkind"],
            vidx=fk["vidx"], cjoint=cjoint)
        lay_f: list[list[int]] = []
        lay_i: list[list[int]] = []
        F = _pack(floats, drv.FLOATS[:-drv.SCENE_FLOATS], np.float64, lay_f)
        I_ = _pack(ints, drv.INTS[:-drv.SCENE_INTS], np.int64, lay_i)
        if F is None or I_ is None:
            return None
        return dict(F=F, I=I_, lay_f=lay_f, lay_i=lay_i, n_el=n_el)

    def _drive(self, d: dict[str, Any], t: float, t_prev: float, guess: float, island: Any, a: float, b: float,
               max_samples: int, open_: dict, strided: bool) -> tuple[int, float, float, float, Any, bool, bool]:
        """Run the driver from the loop's state (``open_``: its open conflicts, extended in place; ``strided``:
        whether its last step was the conflict stride); returns ``(code, t, t_prev, guess, island, forward,
        strided)`` with ``forward`` True where the loop goes on with the forward sample at ``t`` (its centred
        sample done)."""
        drv, st, eng = d["drv"], d["st"], self.eng
        oc, index = d["oc"], d["key_index"]
        if open_ or d.get("oc_dirty", True):
            oc[:] = 0.0
            for key, c in open_.items():
                oc[index[key]] = (1.0, c.min_d, c.t_min, 1.0 if c.known else 0.0, c.t_last, c.t_start)
        obstacles = self.n_obs > 0
        st0 = d.get("st0")
        if st0 is None:  # what stays the same over the sweep's run
            moving = obstacles and bool(self.scene.moving)
            declared_ = d["declared"] = obstacles and declared(self.scene)
            st0 = d["st0"] = np.zeros(drv.N_STATE + self.robot.dof)
            st0[drv.A], st0[drv.B], st0[drv.MAX_SAMPLES] = a, b, max_samples
            st0[drv.M] = self.m if obstacles else self.self_m
            st0[drv.TOL] = self.tol
            st0[drv.KIND] = 0.0 if obstacles else 1.0
            st0[drv.STEPS_LEFT] = BUDGET_STEPS if self.deadline < math.inf else RECORD_ROWS
            st0[drv.MOVING] = drv.DECLARED if declared_ else drv.CALLED if moving else drv.STILL
            st0[drv.SECOND] = 1.0 if self._fast["second"] else 0.0
            st0[drv.K_LO], st0[drv.K_HI] = d["k_lo"], d["k_hi"]
            st0[drv.SAFETY] = d["safety"]
            st0[drv.SLACK] = config_radii.ARM_SLACK
            st0[drv.CONFLICT_STEP] = self.conflict_step
            st0[drv.OWN_OPEN] = 1.0 if KERNEL_OPENS else 0.0
            st0[drv.LAZY_ON] = 1.0 if LAZY_CONFLICT_SAMPLES else 0.0
        st[:] = st0
        timed = self.deadline < math.inf
        cost = d["cost"]  # the largest time per evaluation [s] measured on this engine's driver (0: none yet)
        if timed:  # as many samples as a share of the budget left buys at that cost (or the prior one)
            left = (self.deadline - time.perf_counter()) * BUDGET_SHARE / (cost[0] if cost[0] > 0.0 else PRIOR_COST)
            st[drv.STEPS_LEFT] = float(min(max(int(left), BUDGET_STEPS), RECORD_ROWS))
        isl = island if island is not None else (0.0, 0.0, 0.0)
        st[drv.T:drv.SAMPLES + 1] = (t, t_prev, guess, isl[0], isl[1], isl[2], 0.0 if island is None else 1.0,
                                     0.0, math.nan, self.min_clear, self.min_time, self.min_self, self.samples)
        st[drv.STRIDED] = 1.0 if strided else 0.0
        Hp = d["Hp"]
        self._place_static(d, t)
        F, I_, lay, times, knots, pc, rec, unc, pkey, kv = d["F"], d["I"], d["lay"], d["times"], d["knots"], \
            d["piece_c"], d["rec"], d["unc"], d["pkey"], d["kv"]
        kernel = drv.drive_kernel
        samples0 = self.samples
        given, given_d = d["given"], d["given_d"]
        given[:] = 0  # nothing measured for the driver yet
        warm = d["warm"]
        if not self._warm_own:  # the GJK warm starts of this sweep's pairs begin empty (then carry over its runs)
            warm[:, 0] = 0.0
            self._warm_own = True
        dof = self.robot.dof
        cc, keys = d["cc"], d["keys"]
        t_call = time.perf_counter() if timed else 0.0
        while True:
            code = kernel(st, F, I_, lay, times, knots, pc, Hp, rec, unc, pkey, oc, given, given_d, kv, cc, warm)
            self._take_records(rec, int(st[drv.N_REC]), unc, int(st[drv.N_UNC]))
            n_cc = int(st[drv.N_CC])
            if n_cc:  # the conflicts the driver closed, in order
                for j, t0, t1, dmin, tmin, known in cc[:n_cc].tolist():
                    c = _Open(t0, t1, dmin, known != 0.0)
                    c.t_min = tmin
                    self._close(keys[int(j)], c, t1)
                st[drv.N_CC] = 0.0
            if code == drv.NEED_POSE:
                tn = float(st[drv.NEED_T])
                place_pieces(eng, tn, Hp)
                st[drv.POSE_T] = tn
            elif code == drv.NEED_DEPTH:
                # a pair touches or overlaps: coal measures it (with its depth) at the sample's placement
                k = int(st[drv.NEED_K])
                if d["declared"]:  # the driver placed the declared motions, not the engine's fcl objects
                    eng._update_pieces(float(st[drv.NEED_T]))
                self.robot.place(st[drv.N_STATE:drv.N_STATE + dof].copy())
                self.robot.sphere_centres(eng.element_centre)
                dk, known, _ = self._exact(k)
                given[k] = 1 if known else 2
                given_d[k] = dk
                st[drv.GIVEN_T] = st[drv.NEED_T]
                st[drv.N_GIVEN] += 1.0
            else:
                break
        v = st.tolist()
        if timed and v[drv.EVALS] >= 4.0:
            cost[0] = max(cost[0], (time.perf_counter() - t_call) / v[drv.EVALS])
        n = int(v[drv.SAMPLES]) - samples0
        self.samples += n
        self.evaluations += int(v[drv.EVALS])  # its samples and the bisection samples of conflict ends
        if obstacles:
            eng.queries += int(v[drv.QUERIES])
        else:
            self.sp.queries += int(v[drv.QUERIES])
        self.min_clear, self.min_time, self.min_self = v[drv.MIN_CLEAR], v[drv.MIN_TIME], v[drv.MIN_SELF]
        if open_ or KERNEL_OPENS:  # the samples inside them; the conflicts the driver opened or closed
            for key in [key for key in open_ if oc[index[key], 0] == 0.0]:  # closed
                del open_[key]
            keys_of = d["keys"]
            for j in oc[:, 0].nonzero()[0].tolist():  # open: opened or extended
                _, min_d, t_min, known, t_last, t_start = oc[j].tolist()
                key = keys_of[j]
                c = open_.get(key)
                if c is None:
                    c = open_[key] = _Open(t_start, t_last, min_d, known != 0.0)
                c.min_d, c.t_min, c.known, c.t_last, c.t_start = min_d, t_min, known != 0.0, t_last, t_start
        d["oc_dirty"] = bool(open_)
        isl = (v[drv.ISL_LO], v[drv.ISL_HI], v[drv.ISL_C]) if v[drv.HAS_ISL] else None
        self._pending = None
        if code == drv.SAMPLED:  # the forward sample at t, taken: what Sweep._sample would have returned
            self.evaluations += 1
            if v[drv.P_OUTSIDE] and len(self.outside) < 100:
                self.outside.append(v[drv.T])
            if obstacles:
                eng.queries += int(v[drv.P_MEASURED])
            else:
                self.sp.queries += int(v[drv.P_MEASURED])
                if v[drv.P_SELF] < self.min_self:
                    self.min_self = v[drv.P_SELF]
            viol = {key: (d_, kn != 0.0) for key, (d_, kn) in zip(d["keys"], kv.tolist()) if d_ < math.inf}
            self._pending = (v[drv.P_BEST], viol, v[drv.P_STEP], v[drv.P_UNPROVED] != 0.0)
            code = drv.HANDOVER
        return int(code), v[drv.T], v[drv.T_PREV], v[drv.GUESS], isl, v[drv.PHASE] == 1.0, bool(v[drv.STRIDED])

    def _place_static(self, d: dict[str, Any], t: float) -> None:
        """Put the static pieces' poses into the driver's ``Hp`` (of :meth:`_drive_setup`), placed once per pose
        version for every sweep of the engine: in a scene without moving obstacles, or one whose moving
        obstacles are all declared motions (the driver places those itself; any ``t`` [s] serves)."""
        if not self.n_obs:
            return
        eng, Hp, hp_at = self.eng, d["Hp"], d["hp_at"]
        if not self.scene.moving:
            eng._update_pieces(t)  # static poses: whoever moved an obstacle since, its pose now
            if hp_at[0] != eng._versions:
                place_pieces(eng, t, Hp)
                hp_at[0] = eng._versions
        elif declared(self.scene) and hp_at[0] != self.scene.versions():
            place_pieces(eng, t, Hp)  # the static pieces' poses; the driver places the declared motions
            hp_at[0] = self.scene.versions()

    def _take_records(self, rec: np.ndarray, n_rec: int, unc: np.ndarray, n_unc: int) -> None:
        """Append one driver call's samples (time, clearance, outside the limits) and uncovered stretches."""
        if n_rec:
            ts, ds, outside = rec[:n_rec].T.tolist()
            self.sample_t.extend(ts)
            self.sample_d.extend(ds)
            if any(outside):
                for t, o in zip(ts, outside):
                    if o and len(self.outside) < 100:
                        self.outside.append(t)
        for lo, hi in unc[:n_unc].tolist():
            self._add_uncovered(lo, hi)

