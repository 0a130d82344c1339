"""Bad input never reaches the arm (issue 9): each kind is refused or contained, and counted.

The lockstep tests compare two runs of the same real graph (sim bridge, controller, a user):
in the clean run every bad message is replaced by a duplicate of the good one before it, so both
runs carry the same traffic and differ only in content. Refusing the bad messages must leave the
command sequence bit for bit unchanged, and their counters in /hqp/status must count each one.
"""

import math
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.reach import check_reachable, ur10_reach
from hqp_controller.targets import Target
from hqp_dmp_ros import conversions
from hqp_dmp_ros.controller_node import COMMAND_TOPIC
from hqp_dmp_ros.input_checks import JOINT_STATE_RATE_LIMIT, MAX_MARKERS_PER_MESSAGE
from hqp_dmp_ros.params import override_list
from hqp_dmp_ros.qos import GOAL_QOS
from hqp_dmp_ros.sim_bridge_node import SimBridgeNode
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_graph import Q0, RosGraph, START
from rosgraph_msgs.msg import Clock as ClockMsg
from safety_graph import check_commands
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from ur10_sim_bridge.sim import UR10Sim
from visualization_msgs.msg import MarkerArray

pytestmark = pytest.mark.ros

GOAL = START + np.array([-0.2, 0.2, 0.1])
FAR = np.array([3.0, 0.0, 0.5])  # 3 m from the shoulder: beyond any configuration
# The relay publishes /clock after each state, so the controller ticks on the relayed one.
TARGET_SPEED = np.array([-0.05, 0.1, 0.05])  # m/s, the good target's line from START
CROWD = 100  # the relay's period when 5000 far-away markers come in one message
# No lockstep kick: a state published again would shift the relay's schedule of bad inputs.
SIM = {'initial_q': Q0, 'mode': 'kinematic', 'lockstep': True, 'publish_clock': False,
       'lockstep_kick': 60.0}


def _bad_joint_states(good: JointState, k: int) -> list[tuple[str, JointState]]:
    """Return malformed copies of ``good`` whose q would move the arm if accepted, by counter."""
    q = [p + 0.5 for p in good.position]

    def copy(**fields: Any) -> JointState:
        msg = JointState(header=good.header, name=list(good.name), position=list(q),
                         velocity=list(good.velocity))
        for key, value in fields.items():
            setattr(msg, key, value)
        return msg

    kinds = [
        ('rejected_joint_states', copy(position=[math.nan] + q[1:])),
        ('rejected_joint_states', copy(velocity=[math.inf] + list(good.velocity[1:]))),
        ('rejected_joint_states', copy(position=q[:-1])),
        ('rejected_joint_states', copy(velocity=list(good.velocity[:3]))),
        ('rejected_joint_states', copy(name=list(good.name[:5]), position=q[:5],
                                       velocity=list(good.velocity[:5]))),
        ('rejected_joint_states', copy(name=[good.name[0]] + list(good.name[:-1]))),
        ('rejected_joint_states', copy(name=[f'joint_{i}' for i in range(len(good.name))])),
    ]
    stamp = conversions.stamp_to_seconds(good.header.stamp)
    if stamp > 0.02:
        back = copy()
        # Before the state of the previous period, the last one accepted.
        back.header = conversions.Header(stamp=conversions.seconds_to_stamp(stamp - 0.015),
                                         frame_id=good.header.frame_id)
        kinds.append(('backwards_joint_states', back))
    return [kinds[k % len(kinds)]]


def _bad_goals(stamp: Any) -> list[tuple[str, conversions.PointStamped]]:
    def goal(position: Any, frame_id: str = 'base_link') -> conversions.PointStamped:
        return conversions.array_to_point(np.asarray(position, dtype=float), stamp, frame_id)

    return [('rejected_goals', goal([math.nan, 0.5, 0.2])),
            ('rejected_goals', goal([0.5, math.inf, 0.2])),
            ('unreachable_goals', goal(FAR)),
            ('rejected_goals', goal(GOAL + 0.3, frame_id='world'))]


def _bad_markers(stamp: Any) -> list[conversions.Marker]:
    markers = []
    for k, (scale, position) in enumerate((((0.0, 0.2, 0.2), START), ((0.2, -0.1, 0.2), START),
                                           ((math.nan, 0.2, 0.2), START),
                                           ((0.2, 0.2, 0.2), (math.nan, 0.0, 0.0)))):
        marker = conversions.ellipsoid_to_marker(Ellipsoid.sphere(START, 0.1), 100 + k, stamp,
                                                 ns='bad')
        marker.scale.x, marker.scale.y, marker.scale.z = scale
        marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = position
        markers.append(marker)
    cube = conversions.ellipsoid_to_marker(Ellipsoid.sphere(START, 0.1), 110, stamp, ns='bad')
    cube.type = conversions.Marker.CUBE
    arrow = conversions.ellipsoid_to_marker(Ellipsoid.sphere(START, 0.1), 111, stamp, ns='bad')
    arrow.action = 7
    world = conversions.ellipsoid_to_marker(Ellipsoid.sphere(START, 0.1), 112, stamp, ns='bad',
                                            frame_id='world')
    return markers + [cube, arrow, world]


def _far_markers(stamp: Any, count: int) -> MarkerArray:
    rng = np.random.default_rng(3)
    centers = rng.uniform(-1.0, 1.0, size=(count, 3))
    centers = 8.0 * centers / np.linalg.norm(centers, axis=1, keepdims=True)
    return MarkerArray(markers=[
        conversions.ellipsoid_to_marker(Ellipsoid.sphere(c, 0.05), k, stamp, ns='crowd')
        for k, c in enumerate(centers)])


class Relay:
    """Stands where the UR driver is: relays the sim's states, shuffled, with a gripper joint.

    Every other period the state is replaced by a bad one (clean run: by the previous state
    again), so that a bad state accepted by mistake is the one the controller ticks on; goals
    and markers follow the relayed state. Then /clock makes the controller tick.
    """

    def __init__(self, graph: RosGraph, bad: bool, targets: bool = False) -> None:
        self.node = graph.add(Node('relay', context=graph.context))
        self.bad = bad
        self.targets = targets
        self.sent: dict[str, int] = {}
        self.k = 0
        self._previous: JointState | None = None
        # Built before the run: building it takes long enough for the sim's lockstep kick.
        self._crowd = _far_markers(conversions.Time(), 5000)
        self._rng = np.random.default_rng(11)
        node = self.node
        self._joints = node.create_publisher(JointState, '/joint_states', 100)
        self._clock = node.create_publisher(ClockMsg, '/clock', 10)
        self._goals = node.create_publisher(conversions.PointStamped, '/goal', GOAL_QOS)
        self._markers = node.create_publisher(MarkerArray, '/obstacles', 10)
        self._targets = node.create_publisher(conversions.MultiDOFJointTrajectory, '/dmp/target',
                                              100)
        node.create_subscription(JointState, '/sim/raw_joint_states', self._on_joints, 10)

    def _count(self, counter: str) -> None:
        self.sent[counter] = self.sent.get(counter, 0) + 1

    def _on_joints(self, msg: JointState) -> None:
        order = self._rng.permutation(len(msg.name))
        good = JointState(header=msg.header, name=[msg.name[i] for i in order] + ['gripper'],
                          position=[msg.position[i] for i in order] + [0.01],
                          velocity=[msg.velocity[i] for i in order] + [0.0])
        stamp = msg.header.stamp
        t = conversions.stamp_to_seconds(stamp)
        # From 0.1 s on the controller has ticked ten times: it is matched and counting.
        counting = t >= 0.1
        if self.targets:
            self._send_target(t, stamp, counting)
            self._joints.publish(good)
        elif counting and self.k % 2 == 1:
            for counter, bad in _bad_joint_states(good, self.k // 2):
                self._joints.publish(bad if self.bad else self._previous)
                self._count(counter if self.bad else 'unknown_joint_names')
        else:
            self._joints.publish(good)
            self._previous = good
            if counting:
                self._count('unknown_joint_names')
        if not self.targets and self.k == 5:
            # From here, not from the test: then it reaches the same tick in every run.
            self._goals.publish(conversions.array_to_point(GOAL, stamp))
        # The clean run sends nothing instead: even the same goal again is a new goal.
        if counting and self.k % 10 == 3 and self.bad:
            # One at a time: /goal keeps the last one only (it is the current goal).
            counter, bad = _bad_goals(stamp)[(self.k // 10) % 4]
            self._goals.publish(bad)
            self._count(counter)
        if counting and self.k % 25 == 7 and self.bad:
            markers = _bad_markers(stamp)
            self._markers.publish(MarkerArray(markers=markers))
            # After the crowd filled the tracker they are dropped by the cap, one problem each.
            crowded = self.k > CROWD
            self._count('capped_messages' if crowded else 'bad_messages')
            key = 'capped_markers' if crowded else 'bad_markers'
            self.sent[key] = self.sent.get(key, 0) + len(markers)
        if self.k == CROWD:
            self._markers.publish(self._crowd)
        self.k += 1
        # DDS delivers each topic on its own: only once every input of this period is in the
        # readers' queues may the clock make the controller tick, or runs would race.
        for publisher in (self._joints, self._goals, self._markers):
            assert publisher.wait_for_all_acked(Duration(seconds=5.0))
        self._clock.publish(ClockMsg(clock=stamp))

    def _send_target(self, t: float, stamp: Any, counting: bool) -> None:
        # For the next period, so it is in long before the clock of that period (a round trip
        # through controller and sim later); the controller tracks the latest target.
        position = START + TARGET_SPEED * (t + 0.01)
        if not (counting and self.k % 2 == 1):
            self._targets.publish(
                conversions.target_to_msg(position, TARGET_SPEED, np.zeros(3), stamp))
            return
        if not self.bad:
            return  # the previous target is still fresh (target_timeout 0.1 s)
        counter, position, velocity, frame_id = _bad_targets(position)[(self.k // 2) % 6]
        msg = conversions.target_to_msg(np.zeros(3), np.zeros(3), np.zeros(3), stamp, frame_id)
        if position is None:
            msg.points = []
        else:
            t3 = msg.points[0].transforms[0].translation
            t3.x, t3.y, t3.z = (float(v) for v in position)
            v3 = msg.points[0].velocities[0].linear
            v3.x, v3.y, v3.z = (float(v) for v in velocity)
        self._targets.publish(msg)
        self._count(counter)


def _bad_targets(position: np.ndarray) -> list[tuple[str, Any, Any, str]]:
    """Return (counter, position, velocity, frame) of bad targets near ``position``."""
    still = np.zeros(3)
    return [('rejected_targets', position + [math.nan, 0.0, 0.0], still, 'base_link'),
            ('rejected_targets', position, [0.0, math.inf, 0.0], 'base_link'),
            ('rejected_targets', position, still, 'tool0'),
            ('rejected_targets', None, None, 'base_link'),
            ('unreachable_targets', FAR, still, 'base_link'),
            ('far_targets', position + [-0.6, 0.0, 0.5], still, 'base_link')]


def _relayed_run(bad: bool, targets: bool = False) -> dict[str, Any]:
    graph = RosGraph()
    try:
        remap = ['--ros-args', '-r', '/joint_states:=/sim/raw_joint_states']
        sim = graph.add(SimBridgeNode(context=graph.context, cli_args=remap,
                                      parameter_overrides=override_list(SIM)))
        relay = Relay(graph, bad, targets)
        controller = graph.controller(mode='tracking' if targets else 'attractor')
        user = graph.user()
        assert graph.spin_until(lambda: sim.sim_time >= 0.05, 30.0), 'lockstep did not start'
        assert graph.spin_until(lambda: sim.sim_time >= 1.5, 90.0)
        return {'commands': [c for _, c in user.commands], 'counters': controller.counters,
                'sent': dict(relay.sent), 'values': user.values(), 'controller': controller,
                'tool': sim.sim.tool0_pose()[0]}
    finally:
        graph.close()


def test_bad_joint_states_goals_and_markers_are_refused_and_change_nothing() -> None:
    clean, dirty = _relayed_run(False), _relayed_run(True)
    n = min(len(clean['commands']), len(dirty['commands']))
    assert n >= 140, n
    a, b = np.array(clean['commands'][:n]), np.array(dirty['commands'][:n])
    assert np.max(np.abs(a)) > 0.05, 'nothing moved: identical zeros would prove nothing'
    np.testing.assert_array_equal(b, a)
    controller = dirty['controller'].controller
    check_commands(b, controller.robot.qd_max, controller.robot.qdd_max[0] * controller.dt)
    sent, counters = dirty['sent'], dirty['counters']
    for counter in ('rejected_joint_states', 'backwards_joint_states', 'unreachable_goals'):
        assert sent[counter] > 3, counter
        assert counters[counter] == sent[counter], (counter, counters[counter], sent[counter])
    # Every relayed state carries the gripper; the first 0.1 s of them were not counted as sent.
    assert sent['unknown_joint_names'] <= counters['unknown_joint_names'] <= (
        sent['unknown_joint_names'] + 10)
    assert counters['rejected_goals'] == sent['rejected_goals'] + sent['unreachable_goals']
    # One problem per bad marker, one per later message cut by the full tracker; the crowd is
    # cut to its first markers before it is even deserialised.
    assert sent['bad_markers'] >= 21 and sent['capped_markers'] >= 7
    assert counters['rejected_obstacles'] == sent['bad_markers'] + sent['capped_messages']
    assert counters['oversize_marker_arrays'] == 1
    assert counters['obstacle_markers_capped'] == (5000 - MAX_MARKERS_PER_MESSAGE
                                                   + sent['capped_markers'])
    assert clean['counters']['rejected_obstacles'] == 0
    assert clean['counters']['oversize_marker_arrays'] == 1
    # The far crowd is held (up to the cap) but the controller is given the nearest only.
    assert counters['obstacles_not_controlled'] > 0
    for counter in ('rejected_joint_states', 'backwards_joint_states', 'rejected_goals'):
        assert clean['counters'][counter] == 0, counter
    # The counters are in /hqp/status too.
    assert int(dirty['values']['backwards_joint_states']) > 0
    assert int(dirty['values']['obstacle_markers_capped']) == counters['obstacle_markers_capped']


def test_bad_targets_are_refused_and_change_nothing() -> None:
    clean, dirty = _relayed_run(False, targets=True), _relayed_run(True, targets=True)
    n = min(len(clean['commands']), len(dirty['commands']))
    assert n >= 140, n
    a, b = np.array(clean['commands'][:n]), np.array(dirty['commands'][:n])
    assert np.max(np.abs(a)) > 0.05, 'nothing moved: identical zeros would prove nothing'
    np.testing.assert_array_equal(b, a)
    sent, counters = dirty['sent'], dirty['counters']
    for counter in ('unreachable_targets', 'far_targets'):
        assert sent[counter] > 3 and counters[counter] == sent[counter], counter
    assert counters['rejected_targets'] == sum(sent.get(k, 0) for k in (
        'rejected_targets', 'unreachable_targets', 'far_targets'))
    assert clean['counters']['rejected_targets'] == 0
    # The good targets were tracked: tool0 followed the line.
    assert np.linalg.norm(dirty['tool'] - (START + TARGET_SPEED * 1.5)) < 0.02


def test_a_far_goal_jump_is_counted_and_followed_within_the_bounds(graph: RosGraph) -> None:
    sim = graph.sim(lockstep=True)
    controller = graph.controller(mode='attractor')
    user = graph.user()
    assert graph.spin_until(lambda: sim.sim_time >= 0.05, 30.0), 'lockstep did not start'
    user.send_goal(GOAL)
    assert graph.spin_until(lambda: sim.sim_time >= 1.0, 60.0)
    jumped = START + np.array([-0.5, -0.3, 0.4])
    assert np.linalg.norm(jumped - GOAL) > 0.5
    away = np.linalg.norm(sim.sim.tool0_pose()[0] - jumped)
    user.send_goal(jumped)
    assert graph.spin_until(lambda: sim.sim_time >= 4.0, 90.0)
    assert controller.counters['goal_jumps'] == 1
    assert controller.counters['rejected_goals'] == 0
    robot = controller.controller.robot
    check_commands(np.array([c for _, c in user.commands]), robot.qd_max,
                   robot.qdd_max[0] * controller.controller.dt)
    assert np.linalg.norm(sim.sim.tool0_pose()[0] - jumped) < 0.1 * away


def test_joint_state_bursts_are_counted_and_commands_stay_bounded(graph: RosGraph) -> None:
    # Rates and latencies under bursts are measured by bench/stall.py; here only what must hold
    # whatever the load: bursts are seen (on the sender's sequence numbers and timestamps),
    # the states never used are counted, none is refused, and every command is bounded.
    controller = graph.controller(sim_time=False, mode='attractor')
    user = graph.user(sim_time=False)
    names = list(controller.controller.robot.joint_names)
    published = [0]

    def burst(count: int) -> None:
        for _ in range(count):
            user.joint_pub.publish(conversions.arrays_to_joint_state(names, np.array(Q0),
                                                                     np.zeros(6),
                                                                     user.stamp()))
            published[0] += 1

    def fed(done: Any) -> Any:
        def check() -> bool:
            burst(1)
            return done()
        return check

    assert graph.spin_until(fed(lambda: len(user.commands) > 5), 30.0)
    user.send_goal(GOAL)
    assert graph.spin_until(fed(lambda: max(np.max(np.abs(c)) for _, c in user.commands)
                                > 0.05), 30.0)

    def bursts_seen() -> bool:
        burst(1000)
        return controller.counters['joint_state_bursts'] >= 1

    assert graph.spin_until(bursts_seen, 60.0), 'no burst counted'
    # Nearly every state but one per tick was superseded by a newer one, none refused.
    assert graph.spin_until(fed(lambda: controller.counters['superseded_joint_states']
                                >= 0.7 * published[0]), 30.0)
    assert controller.counters['rejected_joint_states'] == 0
    robot = controller.controller.robot
    check_commands(np.array([c for _, c in user.commands]), robot.qd_max,
                   robot.qdd_max[0] * controller.controller.dt)
    assert JOINT_STATE_RATE_LIMIT < 1000.0


@pytest.mark.parametrize('part', ['tool', 'forearm'])
def test_robot_started_inside_an_obstacle_moves_out_without_freezing(part: str) -> None:
    controller = Controller('table_4_4')
    robot = controller.robot
    q = np.array(Q0)
    kinematics = robot.forward(q)
    center = (kinematics.tool_position if part == 'tool'
              else (kinematics.segment_starts[1] + kinematics.segment_ends[1]) / 2.0)
    sphere = Ellipsoid.sphere(center, 0.12)
    sim = UR10Sim(mode='kinematic', q0=q)
    sim.set_obstacles([sphere])
    assert sim.clearance() < 0.0 and sim.contacts() > 0
    hold = Target(kinematics.tool_position, np.zeros(3))
    commands, clearance = [], []
    for k in range(300):
        output = controller.step(q, hold, [sphere], k * controller.dt)
        commands.append(output.command)
        sim.set_command(output.command)
        sim.step(controller.dt)
        q = sim.state()[1]
        clearance.append(sim.clearance())
    check_commands(np.array(commands), robot.qd_max, robot.qdd_max[0] * controller.dt,
                   np.zeros(6))
    out = int(np.argmax(np.array(clearance) > 0.0))
    assert clearance[out] > 0.0 and out < 50, f'still inside after {out} ticks'
    assert min(clearance[out:]) > 0.0, 'went back in'
    assert np.max(np.abs(commands[0])) > 0.0, 'froze inside the obstacle'


def test_robot_inside_an_obstacle_on_the_graph_moves_out(graph: RosGraph) -> None:
    sim = graph.sim(lockstep=True)
    controller = graph.controller(mode='tracking')
    user = graph.user()
    user.obstacle_pub.publish(MarkerArray(markers=[conversions.ellipsoid_to_marker(
        Ellipsoid.sphere(START, 0.12), 0, user.stamp(), ns='inside')]))
    assert graph.spin_until(lambda: sim.sim.obstacles() and controller.obstacles_held == 1, 20.0)
    assert sim.sim.contacts() > 0
    assert graph.spin_until(lambda: sim.sim_time >= 2.0, 60.0)
    clearance = np.array(user.clearance)
    assert clearance.min() < 0.0, 'the arm was never inside'
    assert clearance[-100:].min() > 0.0 and user.contacts[-1] == 0
    robot = controller.controller.robot
    check_commands(np.array([c for _, c in user.commands]), robot.qd_max,
                   robot.qdd_max[0] * controller.controller.dt)


def test_run_time_parameters_out_of_range_or_of_the_wrong_type_are_refused_and_counted(
        graph: RosGraph) -> None:
    controller = graph.controller(sim_time=False)
    user = graph.user(sim_time=False)
    bad = [('state_timeout', -1.0), ('state_timeout', 'soon'), ('state_timeout', math.nan),
           ('state_timeout', 5), ('target_timeout', 1e6), ('mode', 'teleport'),
           ('max_target_offset', 0.0), ('rate', 50.0), ('stack', 'table_4_3'),
           ('status_rate', -1.0)]
    before = {name: controller.get_parameter(name).value for name, _ in bad}
    for name, value in bad:
        (result,) = controller.set_parameters([Parameter(name, value=value)])
        assert not result.successful, (name, value)
    # Through the parameter service, as `ros2 param set` would.
    client = user.create_client(SetParameters, '/controller/set_parameters')
    assert client.wait_for_service(timeout_sec=30.0)
    request = SetParameters.Request(parameters=[
        Parameter('kappa', value=0.5).to_parameter_msg(),
        Parameter('state_timeout', value=-0.5).to_parameter_msg(),
        Parameter('velocity_scale', value=True).to_parameter_msg()])
    future = client.call_async(request)
    assert graph.spin_until(future.done, 30.0)
    assert not any(r.successful for r in future.result().results)
    refused = len(bad) + 3
    for name, value in before.items():
        assert controller.get_parameter(name).value == value, name
    assert controller.counters['refused_parameters'] == refused
    (result,) = controller.set_parameters([Parameter('state_timeout', value=0.2)])
    assert result.successful and controller.get_parameter('state_timeout').value == 0.2
    assert controller.counters['refused_parameters'] == refused
    assert graph.spin_until(lambda: user.count('refused_parameters') == refused, 30.0)


def test_a_second_publisher_on_the_command_topic_is_detected_and_reported(
        graph: RosGraph) -> None:
    controller = graph.controller(sim_time=False, mode='attractor')
    user = graph.user(sim_time=False)
    names = list(controller.controller.robot.joint_names)
    user.create_timer(0.008, lambda: user.joint_pub.publish(conversions.arrays_to_joint_state(
        names, np.array(Q0), np.zeros(6), user.stamp())))
    # On wall time a stall of this shared machine can trip the state watchdog (also ERROR, and
    # its message comes first) for a few ticks: every status is waited for, not sampled.
    assert graph.spin_until(lambda: len(user.commands) > 150 and user.status
                            and user.status[-1].level == DiagnosticStatus.OK, 20.0)
    assert user.count('other_command_publishers') == 0
    rogue = graph.add(Node('second_controller', context=graph.context))
    rogue.create_publisher(Float64MultiArray, COMMAND_TOPIC, 10)
    assert graph.spin_until(lambda: user.count('other_command_publishers') == 1
                            and user.status[-1].level == DiagnosticStatus.ERROR
                            and COMMAND_TOPIC in user.status[-1].message, 30.0)
    assert controller.counters['other_publisher_detections'] == 1
    graph.remove(rogue)
    assert graph.spin_until(lambda: user.count('other_command_publishers') == 0
                            and user.status[-1].level == DiagnosticStatus.OK, 30.0)
    assert controller.counters['other_publisher_detections'] == 1


def test_reach_bounds_every_configuration() -> None:
    center, radius = ur10_reach()
    controller = Controller('table_4_4')
    rng = np.random.default_rng(5)
    robot = controller.robot
    distances = [np.linalg.norm(robot.tool_position(q) - center)
                 for q in rng.uniform(robot.q_min, robot.q_max, size=(2000, 6))]
    assert max(distances) < radius < max(distances) + 0.1
    check_reachable(center + [radius - 0.01, 0.0, 0.0], 'point')
    with pytest.raises(ValueError, match='beyond the UR10 reach'):
        check_reachable(center + [0.0, radius + 0.01, 0.0], 'point')


def test_a_flood_of_bad_input_logs_a_few_lines_per_kind_and_hides_no_kind(
        graph: RosGraph, capfd: Any) -> None:
    controller = graph.controller(sim_time=False, mode='attractor')
    user = graph.user(sim_time=False)
    names = list(controller.controller.robot.joint_names)
    assert graph.spin_until(lambda: user.joint_pub.get_subscription_count() > 1
                            and user.goal_pub.get_subscription_count() > 0, 30.0)
    capfd.readouterr()
    started = time.monotonic()
    for k in range(600):
        bad = conversions.arrays_to_joint_state(names, np.array(Q0), np.zeros(6), user.stamp())
        bad.position[k % 6] = math.nan
        user.joint_pub.publish(bad)
        if k % 100 == 50:
            # /goal keeps the last one: each is waited for before the next (the flood goes on).
            goals = controller.counters['unreachable_goals']
            user.send_goal(FAR)
            assert graph.spin_until(
                lambda: controller.counters['unreachable_goals'] > goals, 30.0)
        graph.executor.spin_once(timeout_sec=0.0)
    # On wall time the loop takes the newest state before each tick (hqp_dmp_ros.joint_state_gate
    # ``TakenByTheLoop``): the flood is judged one taken state a tick, the rest superseded.
    assert graph.spin_until(lambda: controller.counters['rejected_joint_states'] >= 1, 30.0)
    seconds = time.monotonic() - started
    lines = capfd.readouterr().err.splitlines()
    state_lines = [line for line in lines if 'rejected joint state' in line]
    goal_lines = [line for line in lines if 'rejected goal' in line]
    assert 1 <= len(state_lines) <= math.ceil(seconds) + 1, (len(state_lines), seconds)
    assert goal_lines, 'the joint-state flood hid the rejected goals'
    assert 'beyond the UR10 reach' in goal_lines[0]
    assert len(goal_lines) <= math.ceil(seconds) + 1


def test_the_dmp_node_refuses_an_unreachable_goal(graph: RosGraph) -> None:
    from hqp_dmp_ros.dmp_node import DmpNode
    from hqp_dmp.scenario import config_parameters
    params = config_parameters('dmp_generator')
    params.update({'demo': 'minimum_jerk', 'demo_duration': 1.0, 'tau': 1.0})
    dmp = graph.add(DmpNode(context=graph.context, parameter_overrides=override_list(params)))
    user = graph.user(sim_time=False)
    feedback = user.create_publisher(conversions.PoseStamped, '/hqp/end_effector', 10)
    targets: list[np.ndarray] = []
    user.create_subscription(conversions.MultiDOFJointTrajectory, '/dmp/target',
                             lambda m: targets.append(conversions.msg_to_target(m)[0]), 100)
    assert graph.spin_until(lambda: user.goal_pub.get_subscription_count() > 0
                            and feedback.get_subscription_count() > 0, 30.0)
    user.send_goal(FAR)

    def refused() -> bool:
        feedback.publish(conversions.arrays_to_pose(START, None, user.stamp()))
        return dmp.rejected['goals'] == 1
    assert graph.spin_until(refused, 30.0), 'the unreachable goal was not refused'
    for _ in range(20):
        feedback.publish(conversions.arrays_to_pose(START, None, user.stamp()))
        graph.spin_until(lambda: False, 0.02)
    assert dmp.rejected['goals'] == 1 and not targets, 'planned towards an unreachable goal'
    user.send_goal(GOAL)
    assert graph.spin_until(lambda: len(targets) > 5, 30.0)
    assert dmp.rejected['goals'] == 1
