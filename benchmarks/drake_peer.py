"""Drake's ``KinematicTrajectoryOptimization`` as a peer of ``benchmarks/avoid_suite.py`` (the ``[drake]`` extra).

Per scene (:func:`solve`):

* **model** -- a ``MultibodyPlant`` + ``SceneGraph`` with the robot parsed from its bundled URDF (the arm's STL
  link meshes are written once as OBJ next to a copy of the URDF: Drake's parser reads OBJ, and a mesh in the
  proximity role is its convex hull, as splineopt's ``collision="convex"`` links are), the base link welded to
  the world, and the scene's obstacle (sphere or box).  A static obstacle is a geometry of the world body at its
  pose.  A moving one (constant velocity) rides on three prismatic joints (x, y, z) of its own, so its position
  is three more generalised coordinates; their B-spline control points are fixed to the Greville-abscissa
  values of ``c(t) = centre + v (t - t_hit)``, which a cubic B-spline reproduces exactly, so the distance
  constraint at a sample time sees the obstacle where it is at that time.  The robot's own link pairs are
  filtered out of Drake's queries (the constraint is the obstacle clearance only; the certificate below still
  checks the self pairs, at splineopt's self margin 0).
* **program** -- ``KinematicTrajectoryOptimization`` on the trajectory's own B-spline (order 4, the knot vector
  of splineopt's bspline engine, which Drake normalises to [0, 1]), duration fixed to the trajectory's;
  control points whose support starts before ``t_now`` and the last two (end position and velocity) fixed at
  their values (the same free set as the casadi peer), the others bounded by the joint limits (widened to
  their original values where those lie outside, as there); cost ``||d - d0||^2`` over the free control
  points; ``MinimumDistanceLowerBoundConstraint(plant, bound, ...)`` at ``SAMPLES`` times evenly spaced on
  [t_now, t_n]; the original trajectory as the initial guess.
* **solve** -- ``Solve`` with SNOPT when this build of pydrake has it (else IPOPT), at most
  ``SNOPT_OPTIONS["Major iterations limit"]`` major iterations.  The SNOPT of the pip wheels (7.4) has no time
  limit, so :func:`solve_capped` runs each scene in a solver process forked once and kept (warm) across
  scenes, and kills it when no answer came within the per-scene cap ``TIME_CAP`` (plus ``CAP_GRACE`` for the
  model and the program): a killed scene is a failure whose solve took at least the cap; the next scene gets
  a new solver process, warmed up first on the last scene that answered.  Where a process cannot fork
  (Windows, a daemonic Dask worker) the solve runs in this process and the cap is only applied to the
  measured time.

:func:`solve` returns the control points of the arm's joints (the fixed ones exactly the original's) and the
wall times of the three steps; the suite wraps them as a scipy B-spline and certifies it with
:func:`splineopt.check` on [t_now, t_n].
"""

from __future__ import annotations

import math
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

try:  # the [drake] extra
    import pydrake
    from pydrake.geometry import Box, CollisionFilterDeclaration, GeometrySet, Sphere
    from pydrake.math import BsplineBasis, RigidTransform, RotationMatrix
    from pydrake.multibody import plant as multibody_plant  # a module: its functions pickle by reference
    from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import CoulombFriction
    from pydrake.multibody.tree import PrismaticJoint, SpatialInertia
    from pydrake.planning import KinematicTrajectoryOptimization
    from pydrake.solvers import IpoptSolver, SnoptSolver, SolverOptions
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.trajectories import BsplineTrajectory
except ImportError:  # the suite prints a note and skips this peer
    pydrake = None

#: minimum-distance constraints at this many sample times on [t_now, t_n]
SAMPLES = 100
#: pairs closer than bound + this [m] enter the constraint's smoothed penalty (pydrake's default is 0.01)
INFLUENCE_OFFSET = 0.05
#: per-scene cap [s] on the solve (:func:`solve_capped`; IPOPT's max_wall_time as well)
TIME_CAP = 10.0
#: the child process of :func:`solve_capped` is killed this long [s] after the cap (fork, model, program)
CAP_GRACE = 2.0
SNOPT_OPTIONS = {"Major iterations limit": 500}


def available() -> bool:
    return pydrake is not None


def version() -> str | None:
    """The installed drake distribution's version (None without pydrake)."""
    if pydrake is None:
        return None
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as dist_version

    try:
        return dist_version("drake")
    except PackageNotFoundError:  # pydrake from a source build
        return "unknown"


def solver_name() -> str:
    """``"SNOPT"`` when this pydrake build has it enabled, else ``"IPOPT"``."""
    s = SnoptSolver()
    return "SNOPT" if s.available() and s.enabled() else "IPOPT"


# ------------------------------------------------------------------------------------------------------------
# the robot as Drake reads it
# ------------------------------------------------------------------------------------------------------------
_URDFS: dict[str, Path] = {}
_TMP: list[tempfile.TemporaryDirectory] = []


def drake_urdf(urdf: Path) -> Path:
    """A copy of ``urdf`` whose STL collision meshes are OBJ files (absolute paths), written once per file."""
    key = str(Path(urdf).resolve())
    if key in _URDFS:
        return _URDFS[key]
    if key in {str(p) for p in _URDFS.values()}:  # already a converted copy
        return Path(key)
    import trimesh

    tree = ET.parse(urdf)
    if not _TMP:
        _TMP.append(tempfile.TemporaryDirectory(prefix="drake_peer_"))
    # a fresh folder per conversion: a forked solver process may convert a file this process converted too
    out = Path(tempfile.mkdtemp(prefix=f"{Path(urdf).stem}_", dir=_TMP[0].name))
    for mesh in tree.iter("mesh"):
        src = (Path(urdf).parent / mesh.get("filename")).resolve()
        if src.suffix.lower() == ".stl":
            dst = out / (src.stem + ".obj")
            trimesh.load(src, force="mesh").export(dst)
            mesh.set("filename", str(dst))
        else:
            mesh.set("filename", str(src))
    path = out / Path(urdf).name
    tree.write(path)
    _URDFS[key] = path
    return path


def root_link(urdf: Path) -> str:
    """The URDF's link that is no joint's child (welded to the world)."""
    tree = ET.parse(urdf)
    children = {j.find("child").get("link") for j in tree.iter("joint")}
    roots = [link.get("name") for link in tree.getroot().findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise ValueError(f"{urdf}: {len(roots)} root links")
    return roots[0]


class Model:
    """Plant, scene graph and diagram of one robot and one obstacle (see the module docstring)."""

    def __init__(self, urdf: Path, joint_names: list[str], obstacle: dict[str, Any]) -> None:
        builder = DiagramBuilder()
        plant, sg = multibody_plant.AddMultibodyPlantSceneGraph(builder, 0.0)
        robot = Parser(plant).AddModels(str(drake_urdf(urdf)))[0]
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(root_link(urdf), robot))
        shape = Sphere(obstacle["size"][0]) if obstacle["shape"] == "sphere" else Box(*obstacle["size"])
        R = RotationMatrix(np.asarray(obstacle["rotation"], float))
        friction = CoulombFriction(0.5, 0.5)
        self.moving = obstacle["motion"] == "moving"
        if self.moving:
            inst = plant.AddModelInstance("obstacle")
            inertia = SpatialInertia.SolidSphereWithMass(1.0, 0.1)
            parent = plant.world_body()
            self.obstacle_joints = []
            for axis, name in zip(np.eye(3), "xyz"):
                body = plant.AddRigidBody(f"obstacle_{name}", inst, inertia)
                self.obstacle_joints.append(plant.AddJoint(PrismaticJoint(
                    f"obstacle_{name}", parent.body_frame(), body.body_frame(), axis,
                    -math.inf, math.inf)))
                parent = body
            plant.RegisterCollisionGeometry(parent, RigidTransform(R, np.zeros(3)), shape, "obstacle", friction)
        else:
            plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(R, np.asarray(obstacle["centre"])),
                                            shape, "obstacle", friction)
        robot_geoms = GeometrySet()
        for b in plant.GetBodyIndices(robot):
            robot_geoms.Add(plant.GetCollisionGeometriesForBody(plant.get_body(b)))
        plant.Finalize()
        sg.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(robot_geoms))
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant = plant
        self.plant_context = plant.GetMyContextFromRoot(self.context)
        self.nq = plant.num_positions()
        self.arm_rows = np.array([plant.GetJointByName(n, robot).position_start() for n in joint_names])
        self.obstacle_rows = (np.array([j.position_start() for j in self.obstacle_joints]) if self.moving
                              else np.zeros(0, int))

    def set_q(self, q_arm: np.ndarray, obstacle_position: np.ndarray | None = None) -> None:
        q = np.zeros(self.nq)
        q[self.arm_rows] = q_arm
        if obstacle_position is not None:
            q[self.obstacle_rows] = obstacle_position
        self.plant.SetPositions(self.plant_context, q)

    def clearance(self, q_arm: np.ndarray, obstacle_position: np.ndarray | None = None,
                  max_distance: float = 10.0) -> float:
        """Drake's smallest signed distance robot-obstacle at q (for the cross-check against splineopt)."""
        self.set_q(q_arm, obstacle_position)
        qo = self.plant.get_geometry_query_input_port().Eval(self.plant_context)
        pairs = qo.ComputeSignedDistancePairwiseClosestPoints(max_distance)
        return min((p.distance for p in pairs), default=math.inf)


def greville(knots: np.ndarray, order: int = 4) -> np.ndarray:
    """The Greville abscissae: a B-spline with control points f(g_i) reproduces every linear f."""
    n = knots.size - order
    return np.array([knots[i + 1: i + order].mean() for i in range(n)])


# ------------------------------------------------------------------------------------------------------------
# one scene
# ------------------------------------------------------------------------------------------------------------
def solve(*, urdf: Path, joint_names: list[str], lower: np.ndarray, upper: np.ndarray, knots: np.ndarray,
          control_points: np.ndarray, t_now: float, obstacle: dict[str, Any], bound: float,
          samples: int = SAMPLES, time_cap: float = TIME_CAP) -> dict[str, Any]:
    """One ``KinematicTrajectoryOptimization`` (see the module docstring).

    ``knots`` (nc + 4,) and ``control_points`` (nc, dof) are the trajectory's cubic B-spline (scipy's
    convention, the same as splineopt's bspline engine); ``obstacle`` holds the scene's ``shape``, ``size``,
    ``rotation``, ``centre`` (at ``t_hit``), ``velocity``, ``t_hit`` and ``motion``; ``bound`` [m] is the
    constraint's lower bound on the signed distance.  Returns the solved control points (nc, dof) of the
    arm (fixed ones exactly the input's), the wall times ``model_s`` (plant + scene graph), ``program_s``
    (the mathematical program with its constraints) and ``solve_s`` (``Solve``), the solver, its status and
    iterations."""
    knots = np.asarray(knots, float)
    d0 = np.asarray(control_points, float)
    nc, dof = d0.shape
    t0, tn = float(knots[0]), float(knots[-1])
    T = tn - t0
    t = time.perf_counter()
    model = Model(urdf, joint_names, obstacle)
    model_s = time.perf_counter() - t

    t = time.perf_counter()
    P0 = np.zeros((model.nq, nc))
    P0[model.arm_rows] = d0.T
    if model.moving:
        g = greville(knots)
        c0, v = np.asarray(obstacle["centre"], float), np.asarray(obstacle["velocity"], float)
        P0[model.obstacle_rows] = (c0[:, None] + v[:, None] * (g[None, :] - float(obstacle["t_hit"])))
    basis = BsplineBasis(4, list(knots))
    guess = BsplineTrajectory(basis, [P0[:, i: i + 1] for i in range(nc)])
    kto = KinematicTrajectoryOptimization(guess)
    prog = kto.get_mutable_prog()
    kto.AddDurationConstraint(T, T)
    prog.SetInitialGuess(kto.duration(), T)
    cp = kto.control_points()  # (nq, nc) decision variables
    free = knots[:nc] >= t_now  # support [t_r, t_{r+4}] starts at or after t_now
    free[-2:] = False  # end position and velocity
    arm = model.arm_rows
    for i in range(nc):
        if free[i]:
            lo = np.minimum(lower, d0[i])
            hi = np.maximum(upper, d0[i])
            prog.AddBoundingBoxConstraint(lo, hi, cp[arm, i])
            prog.AddQuadraticErrorCost(np.eye(dof), d0[i], cp[arm, i])
        else:
            prog.AddBoundingBoxConstraint(d0[i], d0[i], cp[arm, i])
        if model.moving:
            prog.AddBoundingBoxConstraint(P0[model.obstacle_rows, i], P0[model.obstacle_rows, i],
                                          cp[model.obstacle_rows, i])
    md = MinimumDistanceLowerBoundConstraint(plant=model.plant, bound=bound, plant_context=model.plant_context,
                                             influence_distance_offset=INFLUENCE_OFFSET)
    s_grid = (np.linspace(t_now, tn, samples) - t0) / T
    for s in s_grid:
        kto.AddPathPositionConstraint(md, float(min(max(s, 0.0), 1.0)))
    name = solver_name()
    options = SolverOptions()
    if name == "SNOPT":
        solver = SnoptSolver()
        for k, val in SNOPT_OPTIONS.items():
            options.SetOption(solver.solver_id(), k, val)
    else:
        solver = IpoptSolver()
        options.SetOption(solver.solver_id(), "max_wall_time", float(time_cap))
        options.SetOption(solver.solver_id(), "print_level", 0)
    program_s = time.perf_counter() - t

    c = time.process_time()
    t = time.perf_counter()
    result = solver.Solve(prog, prog.GetInitialGuess(prog.decision_variables()), options)
    solve_s = time.perf_counter() - t
    solve_cpu_s = time.process_time() - c
    P = np.asarray(result.GetSolution(cp), float)
    d = P[arm].T.copy()
    fixed_drift = float(np.abs(d[~free] - d0[~free]).max()) if (~free).any() else 0.0
    d[~free] = d0[~free]  # fixed by equal bounds; SNOPT keeps them within its tolerance
    details = result.get_solver_details()
    info = getattr(details, "info", None)
    return {"control_points": d, "model_s": model_s, "program_s": program_s, "solve_s": solve_s,
            "solve_cpu_s": solve_cpu_s,
            "solver": name, "solver_success": bool(result.is_success()),
            "solution_result": str(result.get_solution_result()).split(".")[-1],
            "solver_info": None if info is None else int(info), "fixed_drift": fixed_drift,
            "finite": bool(np.all(np.isfinite(d))), "variables": int(free.sum()) * dof,
            "constraints": int(samples), "time_capped": solve_s > time_cap}


class _Local:
    """State of this process that must not travel (pickled by value to a Dask worker it arrives empty): the
    solver process of :func:`solve_capped` (process, connection), forked on first use and after a kill, and
    the last job that answered in time (a new solver process solves it first, untimed, to be as warm as the
    old one)."""

    def __init__(self) -> None:
        self.worker: list[Any] = []
        self.last_ok: list[dict[str, Any]] = []

    def __reduce__(self) -> tuple:
        return (_Local, ())


_LOCAL = _Local()


def _serve(conn: Any) -> None:
    """The solver process: :func:`solve` on every job received, until the pipe closes."""
    while True:
        try:
            kwargs = conn.recv()
        except (EOFError, OSError):
            return
        try:
            conn.send(("ok", solve(**kwargs)))
        except Exception as exc:  # noqa: BLE001  (reported to the parent, which records the failure)
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


def _worker() -> tuple[Any, Any]:
    import multiprocessing as mp

    if _LOCAL.worker and _LOCAL.worker[0].is_alive():
        return _LOCAL.worker[0], _LOCAL.worker[1]
    _LOCAL.worker.clear()
    ctx = mp.get_context("fork")
    mine, theirs = ctx.Pipe()
    proc = ctx.Process(target=_serve, args=(theirs,), daemon=True, name="drake_peer")
    proc.start()
    theirs.close()
    _LOCAL.worker.extend([proc, mine])
    if _LOCAL.last_ok:  # warm the new process up on a job that answered in time before
        mine.send(_LOCAL.last_ok[0])
        if mine.poll(2 * TIME_CAP):
            mine.recv()
    return proc, mine


def _kill_worker() -> None:
    if _LOCAL.worker:
        proc, conn = _LOCAL.worker
        if proc.is_alive():
            proc.kill()
        proc.join()
        conn.close()
        _LOCAL.worker.clear()


def solve_capped(**kwargs: Any) -> dict[str, Any]:
    """:func:`solve` in a solver process forked once (kept warm across scenes), killed when it has not answered
    ``time_cap + CAP_GRACE`` s after the job was sent (see the module docstring); then
    ``{"killed": True, "solve_s": time_cap, "time_capped": True, ...}``.  Raises RuntimeError with the
    message when :func:`solve` raised there."""
    import multiprocessing as mp

    cap = float(kwargs.get("time_cap", TIME_CAP))
    drake_urdf(kwargs["urdf"])  # the OBJ copy is written here (a solver process forked later inherits it)
    if "fork" not in mp.get_all_start_methods() or mp.current_process().daemon:
        return {**solve(**kwargs), "isolated": False, "killed": False}
    proc, conn = _worker()
    conn.send(kwargs)
    try:
        msg = conn.recv() if conn.poll(cap + CAP_GRACE) else None
    except EOFError:  # the process died without an answer
        msg = ("error", f"the solver process exited with code {proc.exitcode}")
    if msg is None or msg[0] == "error":
        _kill_worker()
    if msg is None:
        return {"control_points": None, "solve_s": cap, "solve_cpu_s": math.nan, "model_s": math.nan,
                "program_s": math.nan, "solver": solver_name(), "solver_success": False,
                "solution_result": "killed at the cap", "solver_info": None, "fixed_drift": math.nan,
                "finite": False, "variables": None, "constraints": int(kwargs.get("samples", SAMPLES)),
                "time_capped": True, "isolated": True, "killed": True}
    if msg[0] == "error":
        raise RuntimeError(msg[1])
    if not msg[1]["time_capped"]:
        _LOCAL.last_ok[:] = [kwargs]
    return {**msg[1], "isolated": True, "killed": False}
