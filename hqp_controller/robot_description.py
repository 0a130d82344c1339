"""One source for each robot fact: URDF, joints, limits, tool frame, link capsules, acceleration.

A :class:`RobotDescription` is built from a URDF path or the name of a shipped robot
(``SHIPPED``: UR10, the default, UR5, UR3 and the 7-joint Franka Panda, all from
``example-robot-data``). The controller's model (``hqp_controller.robot``), the MuJoCo sim
(``ur10_sim_bridge``), the nodes and the report all take it, so a fact is written once.

- Joint names, their order and their position, speed and effort limits come from the URDF: the
  revolute joints of the chain from the root to the tool frame. Any of them can be overridden.
- The link capsules (the segments of Eq. 3.12 with their girths) are fitted to the collision
  geometry (meshes and boxes) conservatively: every vertex lies inside its capsule, so the
  convex hull that MuJoCo collides lies inside it too. A link's capsule covers the geometry of
  the links fixed to it (or to it through a joint that is not controlled, e.g. the Panda's
  fingers), as the simulation welds them to it.
- No arm publishes acceleration limits: ``DEFAULT_ACCELERATION_LIMIT`` is the one default.

Nothing here imports rclpy or MuJoCo.
"""

from dataclasses import dataclass, replace
import functools
import math
import os
from typing import Dict, List, Optional, Sequence, Tuple
import xml.etree.ElementTree as ElementTree

import example_robot_data
from hqp_controller.capsules import fitted_segments, LinkSegment
from hqp_controller.urdf import ERD_PREFIX, erd_robots_dir, parse_joints, resolve_uri, UrdfJoint
import numpy as np

#: Joint acceleration limit, rad/s^2, of every arm unless overridden: no arm here publishes
#: one; MoveIt's UR configuration uses 5 rad/s^2.
DEFAULT_ACCELERATION_LIMIT = 5.0
#: The robot the nodes, scenarios and sim use unless told otherwise.
DEFAULT_ROBOT = 'ur10'


# The UR10's capsules, fitted by hand before the automatic fit existed and kept so that the
# UR10's runs stay as they were; test_robot_description.py checks that they bound every vertex of
# their meshes, as the fitted ones do. The segments join the joint origins (shoulder, elbow, wrist
# 1-3, tool0) except for the upper arm: its tube runs 5 cm off the line shoulder-elbow, and the
# joint-origin segment would need a 0.19 m girth, so its segment follows the tube axis instead
# (0.113 m). The elbow housing belongs to the forearm mesh.
UR10_SEGMENTS = (
    LinkSegment('upper_arm', 'upper_arm_link', (0.0, -0.05, -0.02), (0.0, -0.05, 0.58), 0.113),
    LinkSegment('forearm', 'forearm_link', (0.0, 0.0, 0.0), (0.0, 0.0, 0.5723), 0.089),
    LinkSegment('wrist_1', 'wrist_1_link', (0.0, 0.0, 0.0), (0.0, 0.1149, 0.0), 0.077),
    LinkSegment('wrist_2', 'wrist_2_link', (0.0, 0.0, 0.0), (0.0, 0.0, 0.1157), 0.077),
    LinkSegment('wrist_3', 'wrist_3_link', (0.0, 0.0, 0.0), (0.0, 0.0922, 0.0), 0.047),
)

# The UR5's and UR3's upper arms, fitted by ``capsules.fit_housing`` (test_robot_description.py
# fits them again and checks these): a capsule on the shoulder-lift axis around the shoulder
# housing, one on the elbow axis around the elbow housing and one around the tube between them.
# One capsule around the whole link (0.085 m girth on the UR5, 0.083 m on the UR3) covers the
# housings' corners and reaches 2.5 cm further round the shoulder axis than the housing itself,
# into the pedestal's margin in every posture; the housing capsule lies on the axis, so its
# clearance from the pedestal (coaxial with the shoulder pan) never changes: 2.2 mm beyond its
# margin on the UR5, 8.1 cm on the UR3. Fitting takes seconds, so the result is written here.
UR5_UPPER_ARM = (
    LinkSegment('upper_arm_housing', 'upper_arm_link', (0.0, -0.0288, 0.0), (0.0, 0.0318, 0.0),
                0.071),
    LinkSegment('upper_arm_housing_2', 'upper_arm_link', (0.0, -0.0476, 0.425),
                (0.0, 0.039, 0.425), 0.066),
    LinkSegment('upper_arm', 'upper_arm_link', (-0.0024, 0.0007, 0.4065),
                (0.0013, -0.0005, 0.0373), 0.061),
)
UR3_UPPER_ARM = (
    LinkSegment('upper_arm_housing', 'upper_arm_link', (0.0, -0.0441, 0.0), (0.0, 0.0404, 0.0),
                0.051),
    LinkSegment('upper_arm_housing_2', 'upper_arm_link', (0.0, -0.0382, 0.24365),
                (0.0, 0.0369, 0.24365), 0.041),
    LinkSegment('upper_arm', 'upper_arm_link', (-0.0001, -0.0002, 0.0191),
                (0.0003, 0.0004, 0.2078), 0.046),
)

_UR_LINKS = ('upper_arm_link', 'forearm_link', 'wrist_1_link', 'wrist_2_link', 'wrist_3_link')
# The URs' posture-task rest (elbow straight, wrist up) and their start, elbow bent over the
# table: the postures the UR10's stacks and scenarios were tuned with.
_UR_REST = (0.0, -1.5708, 0.0, -1.5708, 0.0, 0.0)
_UR_INITIAL = (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0)
# Franka's "ready" posture.
_PANDA_READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)


@dataclass(frozen=True)
class Shipped:
    """A robot shipped with the package: where its URDF is and what the URDF does not say.

    Attributes:
        urdf: path below example-robot-data's ``robots/``.
        tool_frame: the controlled frame.
        capsule_links: links that get a capsule, base to tip.
        rest: (n,) a posture away from limits, rad (the posture task's ``q_rest: default``).
        initial: (n,) where the simulation starts by default, rad.
        qd_max: (n,) speed limits replacing the URDF's, rad/s, or None.
        segments: capsules replacing the fitted ones, or None.
        link_segments: capsules replacing the fitted one of their frame's link (several for one
            link: ``capsules.fit_housing``'s), base to tip.
        self_contact_excluded: non-adjacent link pairs whose hulls overlap by construction.
        environment_excluded: (environment shape, capsule) pairs the link's mesh never comes
            near although its capsule would: ``environment_avoidance`` with ``exclude: robot``
            gives them no row.
    """

    urdf: str
    tool_frame: str
    capsule_links: Tuple[str, ...]
    rest: Tuple[float, ...]
    initial: Tuple[float, ...]
    qd_max: Optional[Tuple[float, ...]] = None
    segments: Optional[Tuple[LinkSegment, ...]] = None
    link_segments: Tuple[LinkSegment, ...] = ()
    self_contact_excluded: Tuple[Tuple[str, str], ...] = ()
    environment_excluded: Tuple[Tuple[str, str], ...] = ()


#: The robots selectable by name (``robot:=panda``).
SHIPPED: Dict[str, Shipped] = {
    # The real UR10 CB3's joint speed limits (ur_description), rad/s: shoulders 2.094, elbow and
    # wrists 3.1416; example-robot-data's URDF says 2.16 / 3.15 / 3.2, faster than the arm.
    # Excluded pairs (test_self_contact_pairs.py checks the rule on the triangle meshes): a pair
    # whose meshes touch in every posture (they meet at a joint), or whose convex hulls overlap
    # while the meshes never collide. The UR10's upper arm hull covers its shoulder housing,
    # which turns right above the base: the hulls overlap (by up to 7 mm) in 14 % of random
    # postures, the meshes in none.
    'ur10': Shipped('ur_description/urdf/ur10_robot.urdf', 'tool0', _UR_LINKS, _UR_REST,
                    _UR_INITIAL,
                    qd_max=(2.094, 2.094, 3.1416, 3.1416, 3.1416, 3.1416),
                    segments=UR10_SEGMENTS,
                    self_contact_excluded=(('base_link', 'upper_arm_link'),),
                    # Its upper arm turns in a plane 0.17 m off the pedestal axis and its mesh
                    # never comes within 8 mm of the pedestal, but its capsule (0.113 m girth,
                    # for the shoulder housing) would.
                    environment_excluded=(('pedestal', 'upper_arm'),)),
    # The UR5's and UR3's upper arms, pointing down (shoulder lift > 0.5 rad), do reach their
    # bases' meshes beside the pedestal: that pair is checked and kept apart. Their meshes also
    # reach the pedestal (shoulder lift 1.3-1.9 rad), and their upper arms' three capsules
    # (UR5_UPPER_ARM) clear its margin at the start, so every pair has its row.
    'ur5': Shipped('ur_description/urdf/ur5_robot.urdf', 'tool0', _UR_LINKS, _UR_REST,
                   _UR_INITIAL, link_segments=UR5_UPPER_ARM),
    # The UR3's shoulder mesh sits on its base's in every posture; MuJoCo filters no
    # parent-child pair whose parent is welded to the world, so the pair is named.
    'ur3': Shipped('ur_description/urdf/ur3_robot.urdf', 'tool0', _UR_LINKS, _UR_REST, _UR_INITIAL,
                   link_segments=UR3_UPPER_ARM,
                   self_contact_excluded=(('base_link', 'shoulder_link'),)),
    # The fingers are not controlled (held closed). The hand, link 8 and the fingers are welded
    # to link 7's body, so there is no hand/link 7 pair; no pair of the Panda touches in every
    # posture or overlaps as hulls only (link 5 and link 7 at the zero pose do collide: joint
    # 6 below 0.68 rad folds the hand into link 5), so none is excluded.
    'panda': Shipped('panda_description/urdf/panda.urdf', 'panda_hand_tcp',
                     ('panda_link2', 'panda_link3', 'panda_link4', 'panda_link5', 'panda_link6',
                      'panda_link7', 'panda_hand'), _PANDA_READY, _PANDA_READY),
}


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
              self_contact_excluded: Sequence[Tuple[str, str]] = ()) -> RobotDescription:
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
        qdd_max=(DEFAULT_ACCELERATION_LIMIT,) * dof,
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
                            spec.segments, spec.qd_max, spec.self_contact_excluded)
    replaced = {segment.frame for segment in spec.link_segments}
    segments = []
    for segment in description.segments:
        if segment.frame not in replaced:
            segments.append(segment)
        elif all(s.frame != segment.frame for s in segments):
            segments.extend(s for s in spec.link_segments if s.frame == segment.frame)
    return replace(description, segments=tuple(segments),
                   environment_excluded=spec.environment_excluded)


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
