"""SRDF reading: allowed collision pairs, planning groups and named group states.

Only the parts of the SRDF format that :class:`splineopt.Robot` uses are read:

``<disable_collisions link1=... link2=... reason=.../>``
    link pairs excluded from self-collision checks (MoveIt's allowed-collision matrix).
``<group name=...>``
    with ``<joint name/>``, ``<link name/>`` (the joint whose child the link is), ``<chain base_link tip_link/>``
    and ``<group name/>`` (a subgroup) entries.
``<group_state name=... group=...><joint name=... value=.../></group_state>``
    named configurations; values in [rad] (revolute) or [m] (prismatic).

Everything else (end effectors, virtual joints, passive joints, sphere approximations) is ignored.
"""

from __future__ import annotations

import logging
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pinocchio as pin

from ..errors import InputError, ModelError

__all__ = ["Srdf", "read_srdf"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Srdf:
    """The content of an SRDF file that splineopt uses.

    Attributes
    ----------
    path : Path
        The file read.
    disabled : frozenset of frozenset of str
        Link pairs of ``<disable_collisions>``.
    groups : dict of str to ET.Element
        ``<group>`` elements by name (resolved on demand by :meth:`group_joints`).
    states : tuple of (str, str, dict of str to float)
        ``(name, group, {joint: value})`` of every ``<group_state>``, in file order.
    """

    path: Path
    disabled: frozenset
    groups: dict = field(default_factory=dict)
    states: tuple = ()

    def group_joints(self, name: str, model: Any) -> list[str]:
        """Names of the moving joints of group ``name`` in the pinocchio ``model`` (fixed joints dropped).

        Raises
        ------
        InputError
            ``name`` is not a group of the SRDF.
        ModelError
            The group names a joint, link or chain the model does not have, or its subgroups form a cycle.
        """
        if name not in self.groups:
            raise InputError(f"joints: no group {name!r} in the SRDF {self.path}; groups: {sorted(self.groups)}")
        out: list[str] = []
        self._collect(name, model, out, ())
        return out

    def _collect(self, name: str, model: Any, out: list[str], stack: tuple[str, ...]) -> None:
        if name in stack:
            raise ModelError(f"srdf: the groups {' -> '.join((*stack, name))} of {self.path} form a cycle")
        if name not in self.groups:
            raise ModelError(f"srdf: group {stack[-1]!r} of {self.path} names an unknown subgroup {name!r}")
        what = f"srdf: group {name!r} of {self.path}"

        def add(joint_name: str) -> None:
            if joint_name not in out:
                out.append(joint_name)

        for el in self.groups[name]:
            ref = el.get("name", "")
            if el.tag == "joint":
                if model.existJointName(ref):
                    if model.joints[model.getJointId(ref)].nv > 0:
                        add(ref)
                elif not (model.existFrame(ref, pin.FrameType.FIXED_JOINT)):
                    raise ModelError(f"{what} names a joint {ref!r} the robot does not have")
            elif el.tag == "link":
                fid = _body_frame(model, ref, what)
                f = model.frames[fid]
                prev = model.frames[int(f.parentFrame if hasattr(f, "parentFrame") else f.previousFrame)]
                if prev.type == pin.FrameType.JOINT:
                    add(prev.name)
            elif el.tag == "chain":
                base = _body_frame(model, el.get("base_link", ""), what)
                tip = _body_frame(model, el.get("tip_link", ""), what)
                stop = int(model.frames[base].parentJoint)
                chain, j = [], int(model.frames[tip].parentJoint)
                while j != stop:
                    if j == 0:
                        raise ModelError(f"{what}: chain tip {el.get('tip_link')!r} is not below its base link "
                                         f"{el.get('base_link')!r}")
                    chain.append(model.names[j])
                    j = int(model.parents[j])
                for joint_name in reversed(chain):
                    if model.joints[model.getJointId(joint_name)].nv > 0:
                        add(joint_name)
            elif el.tag == "group":
                self._collect(ref, model, out, (*stack, name))


def _body_frame(model: Any, link: str, what: str) -> int:
    if not link or not model.existFrame(link, pin.FrameType.BODY):
        raise ModelError(f"{what} names a link {link!r} the robot does not have")
    return int(model.getFrameId(link, pin.FrameType.BODY))


def read_srdf(path: str | os.PathLike, link_names: set[str] | None = None) -> Srdf:
    """Read an SRDF file.

    Parameters
    ----------
    path : path-like
        The SRDF file.
    link_names : set of str, optional
        The robot's links: ``<disable_collisions>`` entries naming another link are skipped (logged), as
        MoveIt does.

    Raises
    ------
    ModelError
        The file is missing, not well-formed XML, has no ``<robot>`` root, or an element lacks a required
        attribute or holds a non-numeric value; the message names ``srdf`` and the element.
    """
    p = Path(path)
    root = xml_root(p, "srdf", "SRDF", "robot")
    disabled = set()
    for i, el in enumerate(root.findall("disable_collisions")):
        a, b = el.get("link1"), el.get("link2")
        if not a or not b:
            raise ModelError(f"srdf: <disable_collisions> number {i} of {p} needs both link1 and link2, got "
                             f"{el.attrib}")
        if link_names is not None and not {a, b} <= link_names:
            logger.info("srdf %s: <disable_collisions> %s / %s names an unknown link; skipped", p, a, b)
            continue
        if a != b:
            disabled.add(frozenset((a, b)))
    groups: dict[str, ET.Element] = {}
    for el in root.findall("group"):
        name = el.get("name")
        if not name:
            raise ModelError(f"srdf: a <group> of {p} has no name")
        if name in groups:
            raise ModelError(f"srdf: group {name!r} is defined twice in {p}")
        for sub in el:
            if sub.tag in ("joint", "link", "group") and not sub.get("name"):
                raise ModelError(f"srdf: a <{sub.tag}> of group {name!r} in {p} has no name")
            if sub.tag == "chain" and not (sub.get("base_link") and sub.get("tip_link")):
                raise ModelError(f"srdf: a <chain> of group {name!r} in {p} needs base_link and tip_link")
        groups[name] = el
    states = []
    for el in root.findall("group_state"):
        name, group = el.get("name"), el.get("group")
        if not name or not group:
            raise ModelError(f"srdf: a <group_state> of {p} needs a name and a group, got {el.attrib}")
        values = {}
        for j in el.findall("joint"):
            jn, text = j.get("name"), j.get("value")
            if not jn or text is None:
                raise ModelError(f"srdf: group_state {name!r} of {p}: a <joint> needs a name and a value")
            try:
                nums = [float(x) for x in text.split()]
            except ValueError as exc:
                raise ModelError(f"srdf: group_state {name!r} of {p}: joint {jn!r} has a non-numeric value "
                                 f"{text!r}") from exc
            if len(nums) != 1:
                raise ModelError(f"srdf: group_state {name!r} of {p}: joint {jn!r} must have one value "
                                 f"(1-dof joints only), got {text!r}")
            values[jn] = nums[0]
        states.append((name, group, values))
    return Srdf(p, frozenset(disabled), groups, tuple(states))


def state_value(srdf: Srdf | None, joint: str) -> tuple[float, str] | None:
    """The value [rad] / [m] of ``joint`` in the group state named "default" if it has one, else in the first
    group state that has it; ``(value, state name)`` or None."""
    if srdf is None:
        return None
    ordered = [s for s in srdf.states if s[0] == "default"] + [s for s in srdf.states if s[0] != "default"]
    for name, _, values in ordered:
        if joint in values:
            return values[joint], name
    return None


def xml_root(path: Path, arg: str, kind: str, tag: str) -> ET.Element:
    """The root element of the XML file ``path``, which must be ``<tag>``; a :class:`ModelError` naming
    the argument ``arg`` and the file ``kind`` (URDF, SRDF, MJCF) otherwise."""
    if not path.is_file():
        raise ModelError(f"{arg}: {kind} file not found: {path}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"{arg}: the {kind} file {path} is not well-formed XML ({exc})") from exc
    if root.tag != tag:
        raise ModelError(f"{arg}: the {kind} file {path} has root element <{root.tag}>, expected <{tag}>")
    return root

