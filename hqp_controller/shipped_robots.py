"""The robots shipped with the package: where their URDFs are and what the URDFs do not say.

``robot_description.load`` builds a ``RobotDescription`` from one of these by name
(``robot:=panda``); a robot of another URDF needs none. The URDFs come from
``example-robot-data``.

Nothing here imports rclpy or MuJoCo.
"""

from dataclasses import dataclass
import math
from typing import Dict, Optional, Tuple

from hqp_controller.capsules import LinkSegment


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
# The hull to hull margin of a UR5's or UR3's detour path, m (see SHIPPED).
_UR_SMALL_DETOUR_SELF_MARGIN = 0.013
# Franka's "ready" posture.
_PANDA_READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)
# Franka's joint acceleration limits, rad/s^2 (libfranka's ``kMaxJointAcceleration``; the
# "Robot and interface specifications" of the FCI documentation): the only shipped arm that
# publishes them. Its speed limits are the URDF's (2.175 / 2.61 rad/s, the same source).
_PANDA_QDD_MAX = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)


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
        qdd_max: (n,) the arm's published joint acceleration limits, rad/s^2, or None (a URDF
            has none: ``robot_description.DEFAULT_ACCELERATION_LIMIT`` at every joint).
        segments: capsules replacing the fitted ones, or None.
        link_segments: capsules replacing the fitted one of their frame's link (several for one
            link: ``capsules.fit_housing``'s), base to tip.
        self_contact_excluded: non-adjacent link pairs whose hulls overlap by construction.
        environment_excluded: (environment shape, capsule) pairs the link's mesh never comes
            near although its capsule would, or whose distance no joint changes:
            ``environment_avoidance`` with ``exclude: robot`` gives them no row.
        detour_self_margin: the largest hull to hull margin, m, of a detour path on this arm
            (None: the stack's ``detour`` ``self_margin``).
    """

    urdf: str
    tool_frame: str
    capsule_links: Tuple[str, ...]
    rest: Tuple[float, ...]
    initial: Tuple[float, ...]
    qd_max: Optional[Tuple[float, ...]] = None
    qdd_max: Optional[Tuple[float, ...]] = None
    segments: Optional[Tuple[LinkSegment, ...]] = None
    link_segments: Tuple[LinkSegment, ...] = ()
    self_contact_excluded: Tuple[Tuple[str, str], ...] = ()
    environment_excluded: Tuple[Tuple[str, str], ...] = ()
    detour_self_margin: Optional[float] = None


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
    # (UR5_UPPER_ARM) clear its margin at the start. The shoulder housing capsule and the
    # pedestal have no row: the capsule lies on the shoulder-lift axis and the pedestal is
    # coaxial with the pan, so no joint changes their distance (2.2 cm on the UR5, 10.1 cm on
    # the UR3, test_environment.py). The row could never bind; the detour planner's wider
    # environment margin (4 cm) would hold every UR5 posture inside it, so it planned nothing.
    # The UR5's real speed limit is 3.1416 rad/s at every joint (CB3); the URDF says 3.15 / 3.2.
    # Detours keep 1.3 cm between hulls, not the default stack's 1.5 cm: the forearm and wrist 2
    # hulls are never more than 1.55 cm apart on the UR5 (1.63 cm on the UR3, 1.99 cm on the
    # UR10), so 1.5 cm held 5 % of the postures (the UR10 60 %) and no plan was found; 1.3 cm
    # holds 54 % (the UR3 57 %). The controller keeps 1 cm.
    'ur5': Shipped('ur_description/urdf/ur5_robot.urdf', 'tool0', _UR_LINKS, _UR_REST,
                   _UR_INITIAL, qd_max=(3.1416,) * 6, link_segments=UR5_UPPER_ARM,
                   environment_excluded=(('pedestal', 'upper_arm_housing'),),
                   detour_self_margin=_UR_SMALL_DETOUR_SELF_MARGIN),
    # The UR3's shoulder mesh sits on its base's in every posture; MuJoCo filters no
    # parent-child pair whose parent is welded to the world, so the pair is named. Its URDF's
    # speed limits (2.16 / 3.15 / 3.2 rad/s) are below the real UR3's (3.1416 and, wrists,
    # 6.2832): kept, the slower ones are safe.
    'ur3': Shipped('ur_description/urdf/ur3_robot.urdf', 'tool0', _UR_LINKS, _UR_REST, _UR_INITIAL,
                   link_segments=UR3_UPPER_ARM,
                   self_contact_excluded=(('base_link', 'shoulder_link'),),
                   environment_excluded=(('pedestal', 'upper_arm_housing'),),
                   detour_self_margin=_UR_SMALL_DETOUR_SELF_MARGIN),
    # The fingers are not controlled (held closed). The hand, link 8 and the fingers are welded
    # to link 7's body, so there is no hand/link 7 pair; no pair of the Panda touches in every
    # posture or overlaps as hulls only (link 5 and link 7 at the zero pose do collide: joint
    # 6 below 0.68 rad folds the hand into link 5), so none is excluded.
    'panda': Shipped('panda_description/urdf/panda.urdf', 'panda_hand_tcp',
                     ('panda_link2', 'panda_link3', 'panda_link4', 'panda_link5', 'panda_link6',
                      'panda_link7', 'panda_hand'), _PANDA_READY, _PANDA_READY,
                     qdd_max=_PANDA_QDD_MAX),
}
