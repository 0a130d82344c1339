"""One source for each robot fact: URDF, joints, limits, tool frame, link capsules, acceleration.

A :class:`RobotDescription` is built from a URDF path or the name of a shipped robot
(``shipped_robots.SHIPPED``: UR10, the default, UR5, UR3 and the 7-joint Franka Panda, all from
``example-robot-data``). The controller's model (``hqp_controller.robot``), the MuJoCo sim
(``ur10_sim_bridge``), the nodes and the report all take it, so a fact is written once.

- Joint names, their order and their position, speed and effort limits come from the URDF: the
  revolute joints of the chain from the root to the tool frame. Any of them can be overridden.
- The link capsules (the segments of Eq. 3.12 with their girths) are fitted to the collision
  geometry (meshes and boxes) conservatively: every vertex lies inside its capsule, so the
  convex hull that MuJoCo collides lies inside it too. A link's capsule covers the geometry of
  the links fixed to it (or to it through a joint that is not controlled, e.g. the Panda's
  fingers), as the simulation welds them to it.
- A URDF has no acceleration limits: a shipped arm that publishes them has them in its spec
  (the Panda's, per joint), every other arm ``DEFAULT_ACCELERATION_LIMIT`` at every joint.

Nothing here imports rclpy or MuJoCo.
"""

from dataclasses import dataclass, replace
import functools
import os
from typing import List, Optional, Sequence, Tuple
import xml.etree.ElementTree as ElementTree

import example_robot_data
from hqp_controller.capsules import fitted_segments, LinkSegment
from hqp_controller.shipped_robots import SHIPPED, Shipped
from hqp_controller.urdf import ERD_PREFIX, erd_robots_dir, parse_joints, resolve_uri, UrdfJoint
import numpy as np

#: Joint acceleration limit, rad/s^2, of every arm that publishes none (a URDF has none);
#: MoveIt's UR configuration uses 5 rad/s^2.
DEFAULT_ACCELERATION_LIMIT = 5.0
#: The robot the nodes, scenarios and sim use unless told otherwise.
DEFAULT_ROBOT = 'ur10'


@dataclass(frozen=True)
class RobotDescription:
    """Every fact about one arm that the controller, the sim, the nodes and the report use.

    Attributes:
        name: the robot's name (``ur10``, ``panda``, or the URDF's robot name).
        urdf_path: the URDF file.
        joint_names: the controlled joints, base to tip: the order of q, commands and limits.
        tool_frame: the controlled frame (a URDF link).
        base_frame: the URDF's root link below the chain, the frame of targets and obstacles.
        q_min: (n,) lower joint position limits, rad.
        q_max: (n,) upper joint position limits, rad.
        qd_max: (n,) joint speed limits, rad/s.
        qdd_max: (n,) joint acceleration limits, rad/s^2.
        effort: (n,) joint torque limits, N m.
        segments: the link capsules, base to tip.
        rest: (n,) a posture away from limits, rad (the posture task's ``q_rest: default``).
        initial: (n,) the simulation's default start, rad.
        self_contact_excluded: non-adjacent link pairs the sim's self-contact check skips.
        environment_excluded: (environment shape, capsule) pairs without an environment row
            (``Shipped.environment_excluded``).
        detour_self_margin: the largest hull to hull margin, m, a detour path keeps on this arm
            (``hqp_controller.detour``), or None for the stack's own (``Shipped``).
    """

    name: str
    urdf_path: str
    joint_names: Tuple[str, ...]
    tool_frame: str
    base_frame: str
    q_min: Tuple[float, ...]
    q_max: Tuple[float, ...]
    qd_max: Tuple[float, ...]
    qdd_max: Tuple[float, ...]
    effort: Tuple[float, ...]
    segments: Tuple[LinkSegment, ...]
    rest: Tuple[float, ...]
    initial: Tuple[float, ...]
    self_contact_excluded: Tuple[Tuple[str, str], ...] = ()
    environment_excluded: Tuple[Tuple[str, str], ...] = ()
    detour_self_margin: Optional[float] = None

    @property
    def dof(self) -> int:
        """Number of controlled joints."""
        return len(self.joint_names)

    @property
    def acceleration_limit(self) -> float:
        """The largest joint acceleration limit, rad/s^2 (the scalar the nodes default to)."""
        return float(max(self.qdd_max))

    def urdf_text(self, resolve_packages: bool = False) -> str:
        """Return the URDF, e.g. for ``/robot_description``.

        Args:
            resolve_packages: replace ``package://`` mesh URIs by ``file://`` absolute paths,
                for viewers that do not know the package.
        """
        with open(self.urdf_path, encoding='utf-8') as stream:
            text = stream.read()
        if resolve_packages and ERD_PREFIX in text:
            text = text.replace(ERD_PREFIX, 'file://' + erd_robots_dir() + '/')
        return text

    def mesh_file(self, uri: str) -> str:
        """Resolve a URDF mesh URI (package://, file:// or relative) to a file path."""
        return resolve_uri(uri, self.urdf_path)

    def with_overrides(self, **values: object) -> 'RobotDescription':
        """Return a copy with some facts replaced (limits as n numbers or one for all).

        Raises:
            ValueError: unknown fact, or limits of the wrong length or not finite.
        """
        known = set(self.__dataclass_fields__)
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f'unknown robot description field(s) {unknown}')
        changed = dict(values)
        for key in ('q_min', 'q_max', 'qd_max', 'qdd_max', 'effort', 'rest', 'initial'):
            if changed.get(key) is not None:
                changed[key] = _vector(changed[key], self.dof, key)
            else:
                changed.pop(key, None)
        result = replace(self, **changed)
        result.validate()
        return result

    def validate(self) -> None:
        """Raise ValueError unless the limits are consistent."""
        q_min, q_max = np.array(self.q_min), np.array(self.q_max)
        if np.any(q_min >= q_max):
            raise ValueError(f'q_min must be below q_max, got {self.q_min} and {self.q_max}')
        if min(self.qd_max) <= 0.0 or min(self.qdd_max) <= 0.0:
            raise ValueError(f'{self.name}: qd_max and qdd_max must be > 0')
        for what in ('qd_max', 'qdd_max', 'effort', 'rest', 'initial'):
            if len(getattr(self, what)) != self.dof:
                raise ValueError(f'{self.name}: {what} needs {self.dof} values')
        margin = self.detour_self_margin
        if margin is not None and not (isinstance(margin, (int, float)) and 0.0 <= margin < 1.0):
            raise ValueError(f'{self.name}: detour_self_margin must be in [0, 1) m, '
                             f'got {margin!r}')


def _vector(value: object, size: int, what: str) -> Tuple[float, ...]:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape == (1,):
        array = np.full(size, array[0])
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ValueError(f'{what} must be {size} finite numbers, got {value}')
    return tuple(float(v) for v in array)


def _chain(joints: List[UrdfJoint], tool_frame: str) -> List[UrdfJoint]:
    """Return the joints from the URDF's root to ``tool_frame``, root first."""
    by_child = {joint.child: joint for joint in joints}
    chain, link = [], tool_frame
    while link in by_child:
        chain.append(by_child[link])
        link = by_child[link].parent
    return chain[::-1]


def _read_urdf(urdf_path: str, tool_frame: str) -> Tuple[str, ElementTree.Element]:
    """Return the URDF's text and root element; raise ValueError without ``tool_frame``."""
    if not os.path.isfile(urdf_path):
        raise ValueError(f'no URDF at {urdf_path!r}')
    with open(urdf_path, encoding='utf-8') as stream:
        text = stream.read()
    root = ElementTree.fromstring(text)
    if tool_frame not in {link.get('name') for link in root.findall('link')}:
        raise ValueError(f'{urdf_path}: no link {tool_frame!r} for the tool frame')
    return text, root


def _controlled_chain(text: str, urdf_path: str,
                      tool_frame: str) -> Tuple[List[UrdfJoint], List[UrdfJoint]]:
    """Return the joints from the root to ``tool_frame`` and the revolute ones among them.

    Raises:
        ValueError: a joint of the chain neither revolute nor fixed, or no revolute joint.
    """
    chain = _chain(parse_joints(text), tool_frame)
    controlled = []
    for joint in chain:
        if joint.kind == 'revolute':
            controlled.append(joint)
        elif joint.kind != 'fixed':
            raise ValueError(f'joint {joint.name}: a {joint.kind} joint on the way to '
                             f'{tool_frame} is not supported (revolute and fixed only)')
    if not controlled:
        raise ValueError(f'{urdf_path}: no revolute joint between the root and {tool_frame}')
    return chain, controlled


def from_urdf(urdf_path: str, tool_frame: str, capsule_links: Optional[Sequence[str]] = None,
              rest: Optional[Sequence[float]] = None, initial: Optional[Sequence[float]] = None,
              name: Optional[str] = None,
              segments: Optional[Sequence[LinkSegment]] = None,
              qd_max: Optional[Sequence[float]] = None,
              self_contact_excluded: Sequence[Tuple[str, str]] = (),
              qdd_max: Optional[Sequence[float]] = None) -> RobotDescription:
    """Describe the arm of a URDF: the revolute joints from its root to ``tool_frame``.

    The base frame is the parent of the first joint (after a fixed ``world`` joint, its child);
    it must coincide with the URDF's root, the frame the kinematics are computed in.

    Args:
        urdf_path: the URDF file.
        tool_frame: the controlled link.
        capsule_links: links to fit capsules to; default every link with collision geometry
            moved by the second joint or later (the first link turns in place over the base).
        rest: (n,) the posture task's rest, rad; default the middle of the joint ranges.
        initial: (n,) the simulation's start, rad; default ``rest``.
        name: the robot's name; default the URDF's.
        segments: capsules to use instead of fitted ones.
        qd_max: (n,) speed limits replacing the URDF's, rad/s.
        self_contact_excluded: link pairs the sim's self-contact check skips.
        qdd_max: (n,) joint acceleration limits, rad/s^2; default
            ``DEFAULT_ACCELERATION_LIMIT`` at every joint (a URDF has none).

    Raises:
        ValueError: no such file or frame, or a joint of the chain that is neither revolute nor
            fixed.
    """
    text, root = _read_urdf(urdf_path, tool_frame)
    chain, controlled = _controlled_chain(text, urdf_path, tool_frame)
    lower = [j.lower for j in controlled]
    upper = [j.upper for j in controlled]
    moving = [j.child for j in controlled]
    if capsule_links is None:
        with_geometry = {link.get('name') for link in root.findall('link')
                         if link.find('collision') is not None}
        capsule_links = [link for link in moving[1:] if link in with_geometry]
    if segments is None:
        segments = fitted_segments(text, urdf_path, capsule_links, moving)
    dof = len(controlled)
    middle = 0.5 * (np.array(lower) + np.array(upper))
    description = RobotDescription(
        name=name or root.get('name', 'robot'), urdf_path=urdf_path,
        joint_names=tuple(j.name for j in controlled), tool_frame=tool_frame,
        base_frame=chain[0].parent if chain[0].kind != 'fixed' else chain[0].child,
        q_min=tuple(lower), q_max=tuple(upper),
        qd_max=_vector(qd_max if qd_max is not None else [j.velocity for j in controlled], dof,
                       'qd_max'),
        qdd_max=(DEFAULT_ACCELERATION_LIMIT,) * dof if qdd_max is None else _vector(
            qdd_max, dof, 'qdd_max'),
        effort=tuple(j.effort for j in controlled), segments=tuple(segments),
        rest=_vector(middle if rest is None else rest, dof, 'rest'),
        initial=_vector(middle if initial is None and rest is None else
                        rest if initial is None else initial, dof, 'initial'),
        self_contact_excluded=tuple(tuple(pair) for pair in self_contact_excluded))
    description.validate()
    return description


def _from_spec(spec: Shipped, path: str, name: str, tool_frame: str) -> RobotDescription:
    """Describe a shipped robot: ``from_urdf`` with the spec's capsules and exclusions."""
    description = from_urdf(path, tool_frame, spec.capsule_links, spec.rest, spec.initial, name,
                            spec.segments, spec.qd_max, spec.self_contact_excluded, spec.qdd_max)
    replaced = {segment.frame for segment in spec.link_segments}
    segments = []
    for segment in description.segments:
        if segment.frame not in replaced:
            segments.append(segment)
        elif all(s.frame != segment.frame for s in segments):
            segments.extend(s for s in spec.link_segments if s.frame == segment.frame)
    return replace(description, segments=tuple(segments),
                   environment_excluded=spec.environment_excluded,
                   detour_self_margin=spec.detour_self_margin)


@functools.lru_cache(maxsize=None)
def _shipped(name: str) -> RobotDescription:
    spec = SHIPPED[name]
    path = os.path.join(example_robot_data.getModelPath(spec.urdf), spec.urdf)
    return _from_spec(spec, path, name, spec.tool_frame)


def load(robot: str = DEFAULT_ROBOT, tool_frame: Optional[str] = None,
         **overrides: object) -> RobotDescription:
    """Return the description of a shipped robot (by name) or of a URDF file (by path).

    Args:
        robot: a name of ``SHIPPED`` or a path ending in ``.urdf``.
        tool_frame: the controlled link; required for a URDF path, a shipped robot's default
            otherwise.
        **overrides: facts to replace (``q_min``, ``qd_max``, ``qdd_max``, ``rest``, ...);
            None values are ignored.

    Raises:
        ValueError: unknown name, a URDF path without ``tool_frame``, or a bad override.
    """
    if robot in SHIPPED:
        description = _shipped(robot)
        if tool_frame is not None and tool_frame != description.tool_frame:
            description = _from_spec(SHIPPED[robot], description.urdf_path, robot, tool_frame)
    elif robot.endswith('.urdf'):
        if tool_frame is None:
            raise ValueError(f'robot {robot!r}: a URDF path needs a tool_frame')
        description = from_urdf(robot, tool_frame)
    else:
        raise ValueError(f'unknown robot {robot!r}: one of {sorted(SHIPPED)} or a .urdf path')
    values = {key: value for key, value in overrides.items() if value is not None}
    return description.with_overrides(**values) if values else description
