"""Regenerate the bundled model files (run ``python models/_generate.py`` from the repository root).

* ``planar4.urdf``: a planar redundant arm, 4 revolute joints about z, box links of 0.45, 0.40, 0.35 and
  0.30 m (the paper's setting of a redundant manipulator).
* ``arm7.urdf``: a 7-joint arm from the Franka Emika Panda's published kinematic parameters (the modified
  Denavit-Hartenberg table of Franka's documentation: a, d, alpha per joint, flange d = 0.107 m) and its
  published joint position and velocity limits.  Each modified-DH row becomes a URDF joint with origin
  ``xyz = (a, -d sin(alpha), d cos(alpha))``, ``rpy = (alpha, 0, 0)`` and axis z, since
  ``Rx(alpha) Tx(a) Rz(theta) Tz(d) = Rx(alpha) Tx(a) Tz(d) Rz(theta)``.  Collision geometry: one convex
  capsule-shaped STL mesh per link (``meshes/arm7_link*.stl``), sized by hand to roughly enclose the real
  links -- an approximation, not Franka's geometry.
* ``planar4.srdf``, ``arm7.srdf``: the allowed-collision lists (``<disable_collisions>``), derived by the
  rule of ``splineopt.Robot.from_urdf`` without SRDF: adjacent links (on one moving body, or on the two
  bodies one joint connects; reason "Adjacent") and pairs in collision in every one of 200 seeded random
  configurations (reason "Always"; none on either robot), plus the reviewed pairs of ``REVIEWED``: on arm7
  the next-but-one links link0/link2, link1/link3, link2/link4 and link3/link5, which the link between
  holds apart (over 3000 random configurations their distance stays within 2-55 mm and never reaches 0;
  checked, they would make every certificate crawl at the time resolution), and link5/link7, whose
  hand-sized capsules overlap near joint 6's limits where the Panda's own hulls stay apart (the Panda's SRDF
  disables the same five pairs, as "Never" and "Default").  Every other pair stays checked: arm7 then
  self-collides in about 2 % of random configurations, all folded poses of the base and the distal links.
  Also a group "arm" of every joint and a group state "home".  Regenerate them alone with
  ``python models/_generate.py --srdf``.
* ``meshes/box.stl``: a 1 m unit cube centred at the origin (12 faces).
* ``meshes/torus.obj``: a non-convex torus, major radius 0.3 m, minor radius 0.08 m, 1000 faces.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent

# Franka Panda modified DH: (a [m], d [m], alpha [rad]) per joint, and the published limits.
PANDA_DH = [
    (0.0, 0.333, 0.0),
    (0.0, 0.0, -np.pi / 2),
    (0.0, 0.316, np.pi / 2),
    (0.0825, 0.0, np.pi / 2),
    (-0.0825, 0.384, -np.pi / 2),
    (0.0, 0.0, np.pi / 2),
    (0.088, 0.0, np.pi / 2),
]
PANDA_FLANGE_D = 0.107
PANDA_Q_MIN = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
PANDA_Q_MAX = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
PANDA_DQ_MAX = [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100]

# Capsule segments (end points in the link frame [m]) and radii [m] for arm7's links 0..7.
ARM7_CAPSULES = [
    ((0.0, 0.0, 0.05), (0.0, 0.0, 0.18), 0.09),
    ((0.0, 0.0, -0.19), (0.0, 0.0, -0.03), 0.075),
    ((0.0, 0.0, -0.05), (0.0, -0.20, 0.0), 0.07),
    ((0.0, 0.0, -0.15), (0.0825, 0.0, 0.0), 0.065),
    ((0.0, 0.0, 0.0), (-0.0825, 0.10, 0.0), 0.065),
    ((0.0, 0.0, -0.26), (0.0, 0.0, -0.05), 0.06),
    ((0.0, 0.0, -0.03), (0.088, 0.0, 0.0), 0.06),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.10), 0.05),
]


def capsule_mesh(a, b, r):
    a, b = np.asarray(a, float), np.asarray(b, float)
    axis = b - a
    length = float(np.linalg.norm(axis))
    m = trimesh.creation.capsule(height=length, radius=r, count=[8, 6])
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = 0.5 * (a + b)
    m.apply_transform(T)
    return m


def planar4() -> str:
    lengths = [0.45, 0.40, 0.35, 0.30]
    lim = [(-np.pi, np.pi), (-2.6, 2.6), (-2.6, 2.6), (-2.6, 2.6)]
    vel = [2.0, 2.0, 2.5, 2.5]
    out = ['<?xml version="1.0"?>', '<robot name="planar4">', '  <link name="base"/>']
    prev, x = "base", 0.0
    for i, L in enumerate(lengths):
        out += [
            f'  <joint name="joint{i + 1}" type="revolute">',
            f'    <parent link="{prev}"/>',
            f'    <child link="link{i + 1}"/>',
            f'    <origin xyz="{x} 0 0" rpy="0 0 0"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{lim[i][0]:.6f}" upper="{lim[i][1]:.6f}" velocity="{vel[i]}" effort="10"/>',
            "  </joint>",
            f'  <link name="link{i + 1}">',
            "    <collision>",
            f'      <origin xyz="{L / 2} 0 0" rpy="0 0 0"/>',
            f'      <geometry><box size="{L} 0.06 0.06"/></geometry>',
            "    </collision>",
            "  </link>",
        ]
        prev, x = f"link{i + 1}", L
    out += [
        '  <joint name="tool_joint" type="fixed">',
        f'    <parent link="{prev}"/>',
        '    <child link="tool"/>',
        f'    <origin xyz="{lengths[-1]} 0 0" rpy="0 0 0"/>',
        "  </joint>",
        '  <link name="tool"/>',
        "</robot>",
    ]
    return "\n".join(out) + "\n"


def arm7() -> str:
    out = ['<?xml version="1.0"?>', '<robot name="arm7">']

    def link(i):
        return [
            f'  <link name="link{i}">',
            "    <collision>",
            f'      <geometry><mesh filename="meshes/arm7_link{i}.stl"/></geometry>',
            "    </collision>",
            "  </link>",
        ]

    out += link(0)
    for i, (a, d, alpha) in enumerate(PANDA_DH):
        xyz = (a, -d * np.sin(alpha), d * np.cos(alpha))
        xyz = tuple(0.0 if abs(v) < 1e-12 else v for v in xyz)
        out += [
            f'  <joint name="joint{i + 1}" type="revolute">',
            f'    <parent link="link{i}"/>',
            f'    <child link="link{i + 1}"/>',
            f'    <origin xyz="{xyz[0]:.6g} {xyz[1]:.6g} {xyz[2]:.6g}" rpy="{alpha:.17g} 0 0"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{PANDA_Q_MIN[i]}" upper="{PANDA_Q_MAX[i]}" velocity="{PANDA_DQ_MAX[i]}" '
            'effort="87"/>',
            "  </joint>",
        ]
        out += link(i + 1)
    out += [
        '  <joint name="flange_joint" type="fixed">',
        '    <parent link="link7"/>',
        '    <child link="flange"/>',
        f'    <origin xyz="0 0 {PANDA_FLANGE_D}" rpy="0 0 0"/>',
        "  </joint>",
        '  <link name="flange"/>',
        "</robot>",
    ]
    return "\n".join(out) + "\n"


HOME = {
    "planar4": [0.0, 0.0, 0.0, 0.0],
    "arm7": [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398],  # the Panda's "ready" pose [rad]
}


#: pairs disabled after review (see the module docstring): (link, link, SRDF reason)
REVIEWED = {
    "planar4": (),
    "arm7": (("link0", "link2", "Never"), ("link1", "link3", "Never"), ("link2", "link4", "Never"),
             ("link3", "link5", "Never"), ("link5", "link7", "Default")),
}


def srdf(name: str) -> str:
    """The SRDF of a bundled robot, from its URDF (see the module docstring)."""
    from splineopt.geometry.allowed_pairs import never_separating_pairs
    from splineopt.geometry.robot import Robot

    robot = Robot.from_urdf(HERE / f"{name}.urdf")
    robot.allowed_pairs = robot.adjacent_pairs
    always = never_separating_pairs(robot)
    out = ['<?xml version="1.0"?>', f'<robot name="{name}">', '  <group name="arm">']
    out += [f'    <joint name="{j}"/>' for j in robot.joint_names]
    out += ["  </group>", '  <group_state name="home" group="arm">']
    out += [f'    <joint name="{j}" value="{v}"/>' for j, v in zip(robot.joint_names, HOME[name])]
    out += ["  </group_state>"]
    for reason, pairs in (("Adjacent", robot.adjacent_pairs), ("Always", always)):
        for a, b in sorted(tuple(sorted(pr)) for pr in pairs):
            out.append(f'  <disable_collisions link1="{a}" link2="{b}" reason="{reason}"/>')
    for a, b, reason in REVIEWED[name]:
        out.append(f'  <disable_collisions link1="{a}" link2="{b}" reason="{reason}"/>')
    out.append("</robot>")
    return "\n".join(out) + "\n"


def main() -> None:
    import sys

    if "--srdf" in sys.argv[1:]:
        for name in ("planar4", "arm7"):
            (HERE / f"{name}.srdf").write_text(srdf(name))
        return
    (HERE / "planar4.urdf").write_text(planar4())
    (HERE / "arm7.urdf").write_text(arm7())
    mesh_dir = HERE / "meshes"
    mesh_dir.mkdir(exist_ok=True)
    for i, (a, b, r) in enumerate(ARM7_CAPSULES):
        capsule_mesh(a, b, r).export(mesh_dir / f"arm7_link{i}.stl")
    trimesh.creation.box([1.0, 1.0, 1.0]).export(mesh_dir / "box.stl")
    torus = trimesh.creation.torus(major_radius=0.3, minor_radius=0.08, major_sections=25, minor_sections=20)
    torus.export(mesh_dir / "torus.obj")
    for name in ("planar4", "arm7"):
        (HERE / f"{name}.srdf").write_text(srdf(name))


if __name__ == "__main__":
    main()
