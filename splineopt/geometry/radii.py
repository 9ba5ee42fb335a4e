"""Speed radii: configuration-independent lever arms that bound the speed of every point of a robot's
collision elements by the joint speeds (used by :func:`splineopt.check` for certification).

For every collision element ``e`` and every joint ``j`` that moves it, :attr:`Robot.element_radii` holds a
configuration-independent ``r_{j,e}`` such that every point ``p`` of the element satisfies
``|v_p| <= sum_j |qdot_j| r_{j,e}``.  For a revolute joint ``r_{j,e}`` bounds the distance from ``p`` to the
axis of joint ``j``: the distance of the next joint origin on the chain to the axis (constant, it is fixed in
the body of ``j``), plus the lengths of the further joint offsets (constant by rigidity; a prismatic joint on
the way adds its stroke ``|q|``), plus the element's largest distance from its own joint origin (triangle
inequality).  For the element's own joint the exact largest distance to the axis is used.  A prismatic joint
contributes ``r = 1`` [m/m].  The geometry is bounded through the vertices of a set that contains it
(hull vertices, or capsule / cylinder segment end points plus the radius), so the bound is sound.  The
radii are affine in the prismatic strokes (:meth:`Robot.speed_radii`); :func:`splineopt.check` evaluates
them at the strokes the trajectory can reach over each step, never at the joint limits, so a slider driven
outside its URDF range (or one without a range) keeps the certificate sound.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import pinocchio as pin

__all__ = ["joint_axis_table", "speed_radii", "radii_decomposition", "moving_joints"]


def joint_axis_table(model: Any) -> dict[int, tuple[int, np.ndarray, bool]]:
    """For every moving pinocchio joint of ``model``: (velocity index, unit axis in the joint frame, is
    prismatic)."""
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    table = {}
    for i in range(1, model.njoints):
        j = model.joints[i]
        if j.nv == 0:
            continue
        J = np.asarray(pin.getJointJacobian(model, data, i, pin.LOCAL)).reshape(6, -1)[:, j.idx_v]
        ang, lin = J[3:], J[:3]
        prism = bool(np.linalg.norm(ang) < 1e-12)
        axis = lin if prism else ang
        table[i] = (int(j.idx_v), axis / np.linalg.norm(axis), prism)
    return table


def speed_radii(model: Any, elements: Sequence[Any], dof: int, table: dict, stroke: np.ndarray) -> np.ndarray:
    """Speed radii (n_elements, dof) [m/rad] for prismatic joints within ``|q_j| <= stroke_j`` [m] (see the
    module docstring); ``stroke`` (dof,) is read for prismatic joints only."""
    R = np.zeros((len(elements), dof))
    for k, e in enumerate(elements):
        pts = e.points @ e.offset[:3, :3].T + e.offset[:3, 3]  # in the frame of joint e.joint
        i = e.joint
        if i == 0:
            continue
        if i in table:
            v, axis, prism = table[i]
            perp = pts - np.outer(pts @ axis, axis)
            R[k, v] = 1.0 if prism else float(np.linalg.norm(perp, axis=1).max()) + e.inflation
        # bound on |p - o_child| for the current child joint on the way up (o: joint origin)
        bound = float(np.linalg.norm(pts, axis=1).max()) + e.inflation
        child, i = i, int(model.parents[i])
        while i > 0:
            oc = np.asarray(model.jointPlacements[child].translation, float)
            slide = float(stroke[table[child][0]]) if child in table and table[child][2] else 0.0
            if i in table:
                v, axis, prism = table[i]
                perp = float(np.linalg.norm(oc - (oc @ axis) * axis))
                R[k, v] = 1.0 if prism else perp + slide + bound
            bound += float(np.linalg.norm(oc)) + slide
            child, i = i, int(model.parents[i])
    return R


def radii_decomposition(model: Any, elements: Sequence[Any], dof: int, table: dict,
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(R0, slide_joints, D)`` with ``R(stroke) = R0 + sum_p stroke_p D[p]`` for every stroke >= 0.

    The radii are affine in the strokes of the prismatic joints with 0/1 coefficients (a stroke is added
    once to the radius of every revolute joint above it), so the unit strokes give the decomposition.
    ``slide_joints`` (P,) are the prismatic velocity indices whose stroke enters some radius, ``D``
    (P, n_elements, dof).
    """
    zero = np.zeros(dof)
    R0 = speed_radii(model, elements, dof, table, zero)
    joints, D = [], []
    for v in sorted(v for v, _, prism in table.values() if prism):
        unit = zero.copy()
        unit[v] = 1.0
        d = speed_radii(model, elements, dof, table, unit) - R0
        if np.any(d != 0.0):
            joints.append(v)
            D.append(d)
    return R0, np.array(joints, dtype=int), np.array(D).reshape(len(joints), len(elements), dof)


def moving_joints(model: Any, elements: Sequence[Any], dof: int, table: dict, sphere_radii: np.ndarray,
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``(moved_by, radius_rev)``, both (n_elements, dof): whether joint j moves element e (an ancestor of its
    joint, or that joint), and the element's bounding-sphere radius [m] where a revolute joint moves it (else
    0).  Added to the speed radii, ``radius_rev`` bounds the speed of the sphere's centre, which lies within
    that radius of every point of the element's bounding set."""
    revolute = np.zeros(dof, dtype=bool)
    for v, _, prism in table.values():
        revolute[v] = not prism
    moved_by = np.zeros((len(elements), dof), dtype=bool)
    radius_rev = np.zeros((len(elements), dof))
    for k, e in enumerate(elements):
        i = e.joint
        while i > 0:
            if model.joints[i].nv > 0:
                v = model.joints[i].idx_v
                moved_by[k, v] = True
                if revolute[v]:
                    radius_rev[k, v] = sphere_radii[k]
            i = int(model.parents[i])
    return moved_by, radius_rev

