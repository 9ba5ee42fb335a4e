"""Tests of the real-robot loaders: SRDF, planned / locked joints, package:// through the ROS environment,
MJCF, pinocchio models handed over, and the allowed-collision lists of the bundled robots."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from test_robot import ERD, RNG_SEED, _check_radii, needs_erd, random_q

import splineopt.models as models
from splineopt.errors import DomainError, InputError, ModelError
from splineopt.geometry.allowed_pairs import NEVER_SEPARATE_SAMPLES, never_separating_pairs
from splineopt.geometry.queries import self_clearance
from splineopt.geometry.robot import Robot

PANDA_ARM = tuple(f"panda_joint{i}" for i in range(1, 8))
#: The Panda SRDF's group state "default" (arm joints) [rad].
PANDA_DEFAULT = np.array([0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398])


def _panda_paths() -> tuple[Path, Path]:
    d = ERD / "example-robot-data" / "robots" / "panda_description"
    return d / "urdf" / "panda.urdf", d / "srdf" / "panda.srdf"


def _panda_arm(**kwargs) -> Robot:
    urdf, srdf = _panda_paths()
    return Robot.from_urdf(urdf, package_dirs=[ERD], srdf=srdf, joints="arm", **kwargs)


def _element_poses(robot: Robot, q: np.ndarray) -> dict[str, list[np.ndarray]]:
    """World poses (4, 4) of every collision element, by link, at q."""
    out: dict[str, list[np.ndarray]] = {}
    for link, objs in robot.collision_objects(q).items():
        for o in objs:
            H = np.eye(4)
            H[:3, :3], H[:3, 3] = o.getRotation(), o.getTranslation()
            out.setdefault(link, []).append(H)
    return out


def _assert_same_element_poses(a: dict, b: dict, atol: float = 1e-12) -> None:
    assert set(a) == set(b)
    for link in a:
        assert len(a[link]) == len(b[link]), link
        # the same poses, in any order within a link
        for H in a[link]:
            assert min(np.abs(H - G).max() for G in b[link]) <= atol, link


# ------------------------------------------------------------------------------------------- Panda + SRDF


@needs_erd
def test_panda_arm_group_has_seven_joints_and_keeps_the_hand():
    r = _panda_arm()
    assert r.dof == 7 and r.joint_names == PANDA_ARM
    assert r.lower.shape == r.upper.shape == r.velocity_limit.shape == (7,)
    np.testing.assert_allclose(r.upper[6], 2.8973)
    np.testing.assert_allclose(r.velocity_limit, [2.175] * 4 + [2.61] * 3)
    # the fingers are locked at the SRDF default state (finger 2 mimics finger 1)
    assert r.locked == {"panda_finger_joint1": 0.001, "panda_finger_joint2": 0.001}
    for link in ("panda_hand", "panda_leftfinger", "panda_rightfinger"):
        assert link in r.collision_links
    assert sum(e.link == "panda_leftfinger" for e in r.elements) == 4
    # SRDF pairs are excluded, and so are links rigidly attached to one body
    assert frozenset(("panda_link5", "panda_link7")) in r.allowed_pairs
    assert frozenset(("panda_leftfinger", "panda_rightfinger")) in r.allowed_pairs
    assert frozenset(("panda_link0", "panda_link5")) not in r.allowed_pairs
    d, la, lb = self_clearance(r, PANDA_DEFAULT)
    assert d > 0.05, (d, la, lb)


@needs_erd
def test_panda_reduced_model_places_every_element_like_the_full_model():
    """Oracle: the 9-joint Panda with the fingers at the locked values."""
    arm = _panda_arm(locked={"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.02})
    urdf, _ = _panda_paths()
    full = Robot.from_urdf(urdf, package_dirs=[ERD])
    assert full.dof == 9
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(5):
        q = random_q(arm, rng)
        qf = np.r_[q, 0.03, 0.02]
        _assert_same_element_poses(_element_poses(arm, q), _element_poses(full, qf))
        fa, ff = arm.fk(q), full.fk(qf)
        for link in fa:
            np.testing.assert_allclose(fa[link], ff[link], atol=1e-12)
    # the reduced elements hang on joint 7 (the hand's body), and their speed radii are sound
    assert {e.joint for e in arm.elements if "finger" in e.link} == {7}
    _check_radii(arm, n_q=5)


@needs_erd
def test_panda_joint_names_and_locked_values_by_hand():
    urdf, _ = _panda_paths()
    r = Robot.from_urdf(urdf, package_dirs=[ERD], joints=list(reversed(PANDA_ARM)))
    assert r.joint_names == PANDA_ARM  # the model's order, whatever the order asked
    assert r.locked == {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}  # neutral, no SRDF
    # locking arm joints instead: plan the fingers only
    r2 = Robot.from_urdf(urdf, package_dirs=[ERD], locked=dict(zip(PANDA_ARM, PANDA_DEFAULT)))
    assert r2.joint_names == ("panda_finger_joint1", "panda_finger_joint2") and r2.dof == 2
    np.testing.assert_allclose(r2.upper, [0.04, 0.04])


@needs_erd
def test_panda_without_srdf_excludes_links_rigid_to_one_body():
    urdf, _ = _panda_paths()
    r = Robot.from_urdf(urdf, package_dirs=[ERD])
    # link7, link8 and the hand are one body: excluded across the fixed joints; link6 is adjacent to it
    for a, b in [("panda_hand", "panda_link7"), ("panda_link8", "panda_link7"), ("panda_hand", "panda_link6"),
                 ("panda_hand", "panda_leftfinger")]:
        assert frozenset((a, b)) in r.adjacent_pairs and frozenset((a, b)) in r.allowed_pairs
    names = {frozenset((r.elements[a].link, r.elements[b].link)) for a, b in r.self_pairs()}
    assert frozenset(("panda_hand", "panda_link7")) not in names
    assert frozenset(("panda_leftfinger", "panda_rightfinger")) in names  # they move relative to each other
    assert self_clearance(r, np.r_[PANDA_DEFAULT, 0.02, 0.02])[0] > 0


@needs_erd
@pytest.mark.parametrize("srdf", [None, "ur5.srdf"])
def test_ur5_loads(srdf):
    d = ERD / "example-robot-data" / "robots" / "ur_description"
    r = Robot.from_urdf(d / "urdf" / "ur5_robot.urdf", package_dirs=[ERD],
                        srdf=None if srdf is None else d / "srdf" / srdf)
    assert r.dof == 6 and len(r.collision_links) == 8 and r.locked == {}
    assert frozenset(("forearm_link", "wrist_3_link")) in r.allowed_pairs or srdf is None
    q = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    assert self_clearance(r, q)[0] > 0


# ---------------------------------------------------------------------------------------- package:// paths


def _copy_panda(tmp_path: Path) -> tuple[Path, Path]:
    """The Panda description under ``PREFIX/share/example-robot-data/...``, its URDF copied elsewhere (so that
    the URDF's own folders do not hold the package)."""
    prefix = tmp_path / "prefix"
    src = ERD / "example-robot-data" / "robots" / "panda_description"
    dst = prefix / "share" / "example-robot-data" / "robots" / "panda_description"
    shutil.copytree(src / "meshes" / "collision", dst / "meshes" / "collision")
    (tmp_path / "elsewhere").mkdir()
    urdf = tmp_path / "elsewhere" / "panda.urdf"
    shutil.copy(src / "urdf" / "panda.urdf", urdf)
    return prefix, urdf


@needs_erd
def test_package_uris_resolve_through_ament_prefix_path(tmp_path, monkeypatch):
    prefix, urdf = _copy_panda(tmp_path)
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    with pytest.raises(ModelError, match=r"mesh file not found.*package://example-robot-data"):
        Robot.from_urdf(urdf)
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path / 'nothing'}:{prefix}")
    r = Robot.from_urdf(urdf)
    assert r.dof == 9 and len(r.collision_links) == 11
    ref = Robot.from_urdf(_panda_paths()[0], package_dirs=[ERD])
    q = random_q(r, np.random.default_rng(RNG_SEED))
    _assert_same_element_poses(_element_poses(r, q), _element_poses(ref, q))


@needs_erd
@pytest.mark.parametrize("entry", ["share", "package root"])
def test_package_uris_resolve_through_ros_package_path(tmp_path, monkeypatch, entry):
    prefix, urdf = _copy_panda(tmp_path)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    root = prefix / "share" if entry == "share" else prefix / "share" / "example-robot-data"
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(root))
    assert Robot.from_urdf(urdf).dof == 9


@needs_erd
def test_package_dirs_come_before_the_environment(tmp_path, monkeypatch):
    prefix, urdf = _copy_panda(tmp_path)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "nothing"))
    assert Robot.from_urdf(urdf, package_dirs=[prefix / "share"]).dof == 9


# -------------------------------------------------------------------------------------------------- bad input


@needs_erd
def test_bad_joints_locked_and_srdf(tmp_path):
    urdf, srdf = _panda_paths()
    kw = {"package_dirs": [ERD]}
    with pytest.raises(InputError, match=r"joints: 'panda_joint9' is an unknown joint"):
        Robot.from_urdf(urdf, joints=["panda_joint1", "panda_joint9"], **kw)
    with pytest.raises(InputError, match=r"joints: 'panda_joint8' is a fixed joint"):
        Robot.from_urdf(urdf, joints=["panda_joint1", "panda_joint8"], **kw)
    with pytest.raises(InputError, match=r"joints: duplicate joint names \['panda_joint1'\]"):
        Robot.from_urdf(urdf, joints=["panda_joint1", "panda_joint1"], **kw)
    with pytest.raises(InputError, match=r"joints: no group 'legs'"):
        Robot.from_urdf(urdf, srdf=srdf, joints="legs", **kw)
    with pytest.raises(InputError, match=r"joints: 'arm' is read as an SRDF group name, which needs srdf"):
        Robot.from_urdf(urdf, joints="arm", **kw)
    with pytest.raises(DomainError, match=r"locked\['panda_finger_joint1'\] = 0.5 is outside the limits \[0, 0.04\]"):
        Robot.from_urdf(urdf, joints=PANDA_ARM, locked={"panda_finger_joint1": 0.5}, **kw)
    with pytest.raises(InputError, match=r"locked: unknown joint 'gripper'"):
        Robot.from_urdf(urdf, joints=PANDA_ARM, locked={"gripper": 0.0}, **kw)
    with pytest.raises(InputError, match=r"locked: joints \['panda_joint1'\] are planned"):
        Robot.from_urdf(urdf, joints=PANDA_ARM, locked={"panda_joint1": 0.0}, **kw)
    with pytest.raises(InputError, match=r"locked\['panda_finger_joint1'\] must be finite"):
        Robot.from_urdf(urdf, joints=PANDA_ARM, locked={"panda_finger_joint1": np.nan}, **kw)
    with pytest.raises(InputError, match="joints: no joint is left to plan"):
        Robot.from_urdf(urdf, joints=[], **kw)
    with pytest.raises(ModelError, match="srdf: SRDF file not found"):
        Robot.from_urdf(urdf, srdf=tmp_path / "nope.srdf", **kw)
    bad = tmp_path / "bad.srdf"
    bad.write_text('<robot name="panda"><group name="arm"></robot>')
    with pytest.raises(ModelError, match="srdf: the SRDF file .* is not well-formed XML"):
        Robot.from_urdf(urdf, srdf=bad, **kw)
    bad.write_text('<robot name="panda"><disable_collisions link1="panda_hand"/></robot>')
    with pytest.raises(ModelError, match="srdf: <disable_collisions> number 0 .* needs both link1 and link2"):
        Robot.from_urdf(urdf, srdf=bad, **kw)
    bad.write_text('<robot name="panda"><group_state name="s" group="arm"><joint name="panda_finger_joint1" '
                   'value="open"/></group_state></robot>')
    with pytest.raises(ModelError, match="srdf: group_state 's' .* non-numeric value 'open'"):
        Robot.from_urdf(urdf, srdf=bad, **kw)
    bad.write_text('<robot name="panda"><group name="g"><joint name="panda_joint1"/><joint name="nope"/></group>'
                   '<group_state name="default" group="g"><joint name="panda_finger_joint1" value="0.2"/>'
                   '</group_state></robot>')
    with pytest.raises(ModelError, match="srdf: group 'g' .* names a joint 'nope'"):
        Robot.from_urdf(urdf, srdf=bad, joints="g", **kw)
    with pytest.raises(ModelError, match=r"srdf: group_state 'default', joint 'panda_finger_joint1', = 0.2 is outside"):
        Robot.from_urdf(urdf, srdf=bad, joints=PANDA_ARM, **kw)
    bad.write_text("<robots/>")
    with pytest.raises(ModelError, match="expected <robot>"):
        Robot.from_urdf(urdf, srdf=bad, **kw)


@needs_erd
def test_srdf_groups_of_chains_links_and_subgroups(tmp_path):
    urdf, _ = _panda_paths()
    s = tmp_path / "g.srdf"
    s.write_text('<robot name="panda"><group name="lower"><chain base_link="panda_link0" tip_link="panda_link3"/>'
                 '</group><group name="upper"><link name="panda_link4"/><joint name="panda_joint5"/>'
                 '<joint name="panda_joint6"/><joint name="panda_joint8"/><joint name="panda_joint7"/></group>'
                 '<group name="both"><group name="lower"/><group name="upper"/></group>'
                 '<group name="loop"><group name="loop"/></group></robot>')
    assert Robot.from_urdf(urdf, package_dirs=[ERD], srdf=s, joints="lower").joint_names == PANDA_ARM[:3]
    assert Robot.from_urdf(urdf, package_dirs=[ERD], srdf=s, joints="both").joint_names == PANDA_ARM
    with pytest.raises(ModelError, match="form a cycle"):
        Robot.from_urdf(urdf, package_dirs=[ERD], srdf=s, joints="loop")


# -------------------------------------------------------------------------------------------- from_pinocchio


@needs_erd
def test_from_pinocchio_matches_from_urdf_and_leaves_the_callers_models_alone():
    urdf, srdf = _panda_paths()
    model = pin.buildModelFromUrdf(str(urdf))
    geom = pin.buildGeomFromUrdf(model, str(urdf), pin.COLLISION, package_dirs=[str(ERD)])
    before = (model.njoints, model.nframes, model.nq, [f.name for f in model.frames], geom.ngeoms,
              [(g.name, g.parentJoint, g.parentFrame, g.placement.homogeneous.copy()) for g in geom.geometryObjects])
    r = Robot.from_pinocchio(model, geom, srdf=srdf, joints="arm")
    after = (model.njoints, model.nframes, model.nq, [f.name for f in model.frames], geom.ngeoms,
             [(g.name, g.parentJoint, g.parentFrame, g.placement.homogeneous.copy()) for g in geom.geometryObjects])
    assert before[:5] == after[:5]
    for (n0, j0, f0, H0), (n1, j1, f1, H1) in zip(before[5], after[5]):
        assert (n0, j0, f0) == (n1, j1, f1) and np.array_equal(H0, H1)
    assert r.model is not model
    ref = _panda_arm()
    assert r.dof == 7 and r.joint_names == PANDA_ARM and r.locked == {"panda_finger_joint1": 0.001,
                                                                        "panda_finger_joint2": 0.0}
    # finger 2 has no mimic information in a pinocchio model: it is at its neutral value
    ref0 = _panda_arm(locked={"panda_finger_joint2": 0.0})
    assert set(r.collision_links) == set(ref.collision_links)
    assert r.allowed_pairs == ref.allowed_pairs
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(5):
        q = random_q(r, rng)
        _assert_same_element_poses(_element_poses(r, q), _element_poses(ref0, q))
    np.testing.assert_allclose(self_clearance(r, PANDA_DEFAULT)[0], self_clearance(ref0, PANDA_DEFAULT)[0],
                               atol=1e-9)


def test_from_pinocchio_rejects_other_objects():
    with pytest.raises(InputError, match="model must be a pinocchio.Model"):
        Robot.from_pinocchio("panda.urdf", pin.GeometryModel())
    with pytest.raises(InputError, match="collision_model must be a pinocchio.GeometryModel"):
        Robot.from_pinocchio(pin.Model(), None)


# ------------------------------------------------------------------------------------------------------ MJCF

_MJCF = """<mujoco model="two">
  <compiler angle="radian"/>
  <asset><mesh name="cube" file="cube.stl" scale="1 2 1"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <geom name="base" type="box" size="0.1 0.1 0.05" pos="0 0 0.05"/>
    <body name="upper" pos="0 0 0.2">
      <joint name="shoulder" type="hinge" axis="0 0 1" range="-2 2"/>
      <geom name="upper_geom" type="capsule" fromto="0 0 0 0.4 0 0" size="0.03"/>
      <geom name="look" type="sphere" size="0.05" contype="0" conaffinity="0"/>
      <body name="fore" pos="0.4 0 0" euler="0.3 0 0">
        <joint name="elbow" type="hinge" axis="0 1 0" range="-1.5 1.5"/>
        <geom name="fore_box" type="box" size="0.15 0.02 0.02" pos="0.15 0 0"/>
        <geom name="tip" type="sphere" size="0.03" pos="0.3 0 0"/>
        <geom name="cyl" type="cylinder" size="0.02 0.05" pos="0 0 0.1"/>
        <geom name="m" type="mesh" mesh="cube" pos="0.2 0 0.05"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    H = np.eye(4)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    H[i, i], H[i, j], H[j, i], H[j, j] = c, -s, s, c
    return H


def _tr(x: float, y: float, z: float) -> np.ndarray:
    H = np.eye(4)
    H[:3, 3] = x, y, z
    return H


@pytest.mark.parametrize("mode", ["convex", "capsule"])
def test_mjcf_two_hinges_against_hand_computed_kinematics(tmp_path, mode):
    import trimesh

    trimesh.creation.box([0.1, 0.1, 0.1]).export(tmp_path / "cube.stl")
    (tmp_path / "two.xml").write_text(_MJCF)
    with pytest.warns(UserWarning, match="'floor': an unbounded Halfspace"):
        r = Robot.from_mjcf(tmp_path / "two.xml", collision=mode)
    assert r.name == "two" and r.dof == 2 and r.joint_names == ("shoulder", "elbow")
    np.testing.assert_allclose(r.lower, [-2.0, -1.5])
    np.testing.assert_allclose(r.upper, [2.0, 1.5])
    assert np.all(np.isnan(r.velocity_limit))
    assert [e.link for e in r.elements] == ["base", "upper", "fore", "fore", "fore", "fore"]
    kinds = [type(e.geometry).__name__ for e in r.elements]
    if mode == "convex":
        assert kinds == ["Box", "Capsule", "Box", "Sphere", "Cylinder", "Convex"]
        np.testing.assert_allclose(r.elements[5].points.max(axis=0), [0.05, 0.1, 0.05])  # the mesh scale
    assert frozenset(("base", "upper")) in r.allowed_pairs and frozenset(("base", "fore")) not in r.allowed_pairs
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(10):
        q = random_q(r, rng)
        upper = _tr(0, 0, 0.2) @ _rot("z", q[0])
        fore = upper @ _tr(0.4, 0, 0) @ _rot("x", 0.3) @ _rot("y", q[1])
        poses = r.fk(q)
        np.testing.assert_allclose(poses["upper"], upper, atol=1e-12)
        np.testing.assert_allclose(poses["fore"], fore, atol=1e-12)
        el = _element_poses(r, q)
        np.testing.assert_allclose(el["base"][0][:3, 3], [0, 0, 0.05], atol=1e-12)
        centres = sorted(H[:3, 3].round(9).tolist() for H in el["fore"])
        want = sorted((fore @ np.r_[p, 1.0])[:3].round(9).tolist()
                      for p in ([0.15, 0, 0], [0.3, 0, 0], [0, 0, 0.1], [0.2, 0, 0.05]))
        if mode == "convex":
            np.testing.assert_allclose(centres, want, atol=1e-8)
        # the capsule from 0 to 0.4 along x of "upper"
        H = el["upper"][0]
        np.testing.assert_allclose(H[:3, 3], (upper @ np.r_[0.2, 0, 0, 1.0])[:3], atol=1e-12)
        np.testing.assert_allclose(abs(H[:3, 2] @ upper[:3, 0]), 1.0, atol=1e-9)


def test_mjcf_bad_input(tmp_path):
    with pytest.raises(ModelError, match="path: MJCF file not found"):
        Robot.from_mjcf(tmp_path / "nope.xml")
    p = tmp_path / "bad.xml"
    p.write_text("<mujoco><worldbody>")
    with pytest.raises(ModelError, match="not well-formed XML"):
        Robot.from_mjcf(p)
    p.write_text("<robot/>")
    with pytest.raises(ModelError, match="expected <mujoco>"):
        Robot.from_mjcf(p)


def test_mjcf_locked_joint(tmp_path):
    import trimesh

    trimesh.creation.box([0.1, 0.1, 0.1]).export(tmp_path / "cube.stl")
    (tmp_path / "two.xml").write_text(_MJCF)
    with pytest.warns(UserWarning):
        r = Robot.from_mjcf(tmp_path / "two.xml", joints=["shoulder"], locked={"elbow": 0.5})
    assert r.dof == 1 and r.locked == {"elbow": 0.5}
    fore = _tr(0, 0, 0.2) @ _rot("z", 0.7) @ _tr(0.4, 0, 0) @ _rot("x", 0.3) @ _rot("y", 0.5)
    np.testing.assert_allclose(r.fk([0.7])["fore"], fore, atol=1e-12)
    with pytest.raises(DomainError, match=r"locked\['elbow'\] = 2 is outside"):
        Robot.from_mjcf(tmp_path / "two.xml", locked={"elbow": 2.0})


# -------------------------------------------------------------------------------------- allowed-pair rules

_NEVER_URDF = """<robot name="n"><link name="base"><collision><geometry><sphere radius="0.1"/></geometry>
</collision></link>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
<limit lower="-3" upper="3" velocity="1" effort="1"/></joint><link name="l1"/>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
<link name="l2"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
<joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
<limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
<link name="l3"><collision><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></collision>
</link></robot>"""


def test_pairs_that_never_separate_are_allowed_and_the_others_checked(tmp_path):
    """base / l2 overlap at every configuration (both spheres sit on the joint axes' common point); l3 hits the
    base only when folded back, so it stays checked."""
    p = tmp_path / "n.urdf"
    p.write_text(_NEVER_URDF)
    r = Robot.from_urdf(p)
    assert frozenset(("base", "l2")) in r.allowed_pairs and frozenset(("base", "l2")) not in r.adjacent_pairs
    assert frozenset(("base", "l3")) not in r.allowed_pairs
    assert [(r.elements[a].link, r.elements[b].link) for a, b in r.self_pairs()] == [("base", "l3")]
    assert self_clearance(r, [0.0, 0.0, 0.0])[0] > 0
    assert self_clearance(r, [0.0, 0.0, 2.9])[0] < 0  # folded back onto the base
    # the rule is deterministic (seeded) and checks the given number of samples
    assert Robot.from_urdf(p).allowed_pairs == r.allowed_pairs
    r.allowed_pairs = r.adjacent_pairs
    assert never_separating_pairs(r) == {frozenset(("base", "l2"))}
    assert never_separating_pairs(r, samples=1) == {frozenset(("base", "l2"))}
    assert NEVER_SEPARATE_SAMPLES == 200
    with pytest.raises(InputError, match="samples must be a positive int"):
        never_separating_pairs(r, samples=0)


# ----------------------------------------------------------------------------------------- bundled robots


def _generate_module():
    import importlib.util

    path = Path(__file__).resolve().parent.parent / "models" / "_generate.py"
    spec = importlib.util.spec_from_file_location("_generate", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_bundled_robots_ship_their_srdf():
    for name in ("arm7", "planar4"):
        assert models.path(f"{name}.srdf").is_file()
        r = models.robot(name)
        ref = Robot.from_urdf(models.path(f"{name}.urdf"))
        # the shipped list is the rule's answer (adjacency; no pair never separates) plus the reviewed pairs
        assert ref.allowed_pairs == ref.adjacent_pairs
        reviewed = {frozenset((a, b)) for a, b, _ in _generate_module().REVIEWED[name]}
        assert r.allowed_pairs == ref.adjacent_pairs | reviewed
    pyproject = Path(__file__).resolve().parent.parent / "pyproject.toml"
    if pyproject.is_file():
        assert '"*.srdf"' in pyproject.read_text()


def test_bundled_robots_self_collide_when_folded_not_at_home():
    arm = models.robot("arm7")
    home = np.array([0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398])
    assert self_clearance(arm, home)[0] > 0
    # shoulder forward, elbow folded: the hand (link7) comes down into the base (link0)
    folded = np.array([0.0, 1.0, 0.0, -2.9, 0.0, 1.5, 0.0])
    d, la, lb = self_clearance(arm, folded)
    assert d < -0.05 and "link0" in (la, lb)
    link_of = [e.link for e in arm.elements]
    assert (link_of.index("link0"), link_of.index("link7")) in arm.self_pairs()
    planar = models.robot("planar4")
    assert self_clearance(planar, np.zeros(4))[0] > 0.3
    d, la, lb = self_clearance(planar, [0.0, 2.6, 2.6, 0.0])
    assert d < 0 and {la, lb} == {"link1", "link3"}
