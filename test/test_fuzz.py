"""Invariants under random input, seeded: every command bounded and on time, the arm approaching.

* ``Controller.step``: 12 000 ticks of states that jump and leave the joint limits, references
  that jump, run away or vanish, and up to a dozen obstacles of any shape and speed, some
  swallowing the arm; several stacks and safe exits.
* ``Controller.step`` on 10 000 ticks of short random episodes (a state anywhere near the
  limits, moving, a random goal or target, a few obstacles): bounded, and more episodes end
  nearer their reference than not; from rest, every reachable goal of an obstacle-free scene is
  approached at speed (a controller that never moves fails both).
* The running controller node over real rclpy: 20 000 inputs of every family the
  node refuses or contains, with the good ones between them, on a /clock this test drives
  (``safety_graph.ClockDriver``). Each input is waited for until the controller has taken it,
  and each period must give exactly one command: no node death, every command finite, within
  the velocity bounds and within the acceleration bound of the one before, and every counter
  in the controller equal to the refusals of its kind that were sent.
"""

import math
import time
from typing import Any

from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.targets import Goal, Target
from hqp_dmp_ros import conversions
from hqp_dmp_ros.input_checks import MAX_MARKERS_PER_MESSAGE
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from ros_graph import Q0, RosGraph, START
from safety_graph import check_commands, ClockDriver
from visualization_msgs.msg import MarkerArray

CORE_TICKS = 12_000
EPISODE_TICKS = 10_000
DT = 0.01
NODE_INPUTS = 20_000
INPUTS_PER_TICK = 20
RADII = [0.1, 0.0, -0.1, math.nan, 0.3]  # marker radii, m: valid, zero, negative, NaN


def _random_obstacle(rng: np.random.Generator, near: np.ndarray) -> Ellipsoid:
    kind = rng.integers(4)
    center = near + rng.normal(scale=(0.05, 0.3, 1.0, 3.0)[kind], size=3)
    if rng.random() < 0.1:
        axes = np.full(3, rng.uniform(1.0, 5.0))  # swallows the whole arm
    elif rng.random() < 0.2:
        axes = rng.uniform(1e-3, 0.01, size=3)  # needle
    else:
        axes = rng.uniform(0.02, 0.4, size=3)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation *= np.sign(np.linalg.det(rotation))
    velocity = rng.normal(scale=(0.0, 0.3, 3.0)[rng.integers(3)], size=3)
    return Ellipsoid(center, axes, rotation, velocity)


def _random_reference(rng: np.random.Generator, tool: np.ndarray) -> Target | Goal | None:
    kind = rng.random()
    position = tool + rng.normal(scale=(0.01, 0.3, 2.0)[rng.integers(3)], size=3)
    if kind < 0.1:
        return None
    if kind < 0.5:
        return Goal(position)
    return Target(position, rng.normal(scale=(0.1, 1.0, 10.0)[rng.integers(3)], size=3))


def random_events(rng: np.random.Generator, robot: Any, q: np.ndarray,
                  reference: Target | Goal | None, obstacles: list[Ellipsoid], t: float,
                  dt: float) -> tuple[np.ndarray, Target | Goal | None, list[Ellipsoid], float]:
    """One tick's random events: state jumps, new references and obstacles, time jumps."""
    event = rng.random()
    if event < 0.05:
        q = q + rng.normal(scale=0.5, size=6)  # a jump in the measured state
    elif event < 0.08:
        q = rng.uniform(robot.q_min - 0.5, robot.q_max + 0.5)
    if rng.random() < 0.05:
        reference = _random_reference(rng, robot.tool_position(q))
    if rng.random() < 0.05:
        obstacles = [_random_obstacle(rng, robot.tool_position(q))
                     for _ in range(rng.integers(0, 13))]
    t += dt if rng.random() > 0.02 else rng.uniform(-1.0, 1.0)
    return q, reference, obstacles, t


def test_controller_step_invariants_over_random_inputs() -> None:
    rng = np.random.default_rng(20261212)
    configurations = [('table_4_4', 'predict'), ('table_4_4', 'zero'), ('table_4_3', 'hold'),
                      ('collision_avoidance', 'predict'), ('goal_attractor', 'zero')]
    ticks = 0
    while ticks < CORE_TICKS:
        stack, policy = configurations[rng.integers(len(configurations))]
        controller = Controller(stack, safe_exit=policy,
                                max_iterations=int(rng.choice([1, 3, 100])))
        robot, dt = controller.robot, controller.dt
        q = rng.uniform(robot.q_min * 0.5, robot.q_max * 0.5)
        controller.reset(q, rng.uniform(-robot.qd_max, robot.qd_max))
        previous = controller.previous_command
        tool = robot.tool_position(q)
        obstacles = [_random_obstacle(rng, tool) for _ in range(rng.integers(0, 13))]
        reference = _random_reference(rng, tool)
        t = 0.0
        for _ in range(400):
            q, reference, obstacles, t = random_events(rng, robot, q, reference, obstacles, t,
                                                       dt)
            output = controller.step(q, reference, obstacles, t)
            check_commands(output.command[None, :], robot.qd_max, robot.qdd_max[0] * dt,
                           previous)
            previous = output.command
            q = q + output.command * dt
            ticks += 1
    # Tick durations on such scenes are measured by bench/tick.py --load, not asserted here.
    print(f'{ticks} random ticks through Controller.step: all finite and within the bounds')


def _episode_obstacles(rng: np.random.Generator, tool: np.ndarray) -> list[Ellipsoid]:
    """Up to 3 obstacles near ``tool``: moving spheres or still rotated ellipsoids."""
    obstacles = []
    for _ in range(rng.integers(0, 4)):
        center = tool + rng.normal(scale=0.25, size=3)
        if rng.random() < 0.5:
            obstacles.append(Ellipsoid.sphere(center, rng.uniform(0.05, 0.3),
                                              velocity=rng.normal(scale=0.2, size=3)))
        else:
            rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
            obstacles.append(Ellipsoid(center, rng.uniform(0.05, 0.3, 3),
                                       rotation * np.sign(np.linalg.det(rotation))))
    return obstacles


def test_random_episodes_stay_bounded_and_mostly_approach_their_reference() -> None:
    """10^4 ticks of 50-tick episodes of random states, references, obstacles and stacks."""
    rng = np.random.default_rng(2026)
    stacks = ['table_4_4', 'table_4_3', 'collision_avoidance', 'goal_attractor']
    controllers = {(name, policy, iterations): Controller(name, safe_exit=policy,
                                                          max_iterations=iterations)
                   for name in stacks for policy in ('zero', 'predict', 'hold')
                   for iterations in (1, 100)}
    keys = list(controllers)
    ticks, episodes, nearer = 0, 0, 0
    while ticks < EPISODE_TICKS:
        controller = controllers[keys[rng.integers(len(keys))]]
        robot = controller.robot
        q = rng.uniform(robot.q_min - 0.3, robot.q_max + 0.3)
        tool = robot.tool_position(q)
        controller.reset(q, rng.uniform(-robot.qd_max, robot.qd_max))
        obstacles = _episode_obstacles(rng, tool)
        goal = tool + rng.normal(scale=0.5, size=3)
        reference = (Goal(goal) if rng.random() < 0.5
                     else Target(goal, rng.normal(scale=0.3, size=3)))
        previous = controller.previous_command
        for k in range(50):
            output = controller.step(q, reference, obstacles, k * DT)
            check_commands(output.command[None, :], robot.qd_max, robot.qdd_max * DT, previous)
            previous = output.command
            q = q + output.command * DT
            ticks += 1
        episodes += 1
        nearer += int(np.linalg.norm(robot.tool_position(q) - goal)
                      < np.linalg.norm(tool - goal))
    # Half a second from a random moving state, often outside the limits, an obstacle in the
    # way or the reference out of reach: not every episode can get nearer, but most do.
    assert nearer > episodes / 2, f'only {nearer} of {episodes} episodes ended nearer'


def test_reachable_goals_are_approached_from_rest() -> None:
    """24 obstacle-free scenes: start and goal at random configurations within half the limits.

    Every stack brings tool0 at least 0.2 m (or half the way) nearer in 2 s, each command
    within the bounds.
    """
    rng = np.random.default_rng(7)
    stacks = ['table_4_4', 'table_4_3', 'collision_avoidance', 'goal_attractor']
    controllers = {name: Controller(name) for name in stacks}
    for episode in range(24):
        controller = controllers[stacks[episode % len(stacks)]]
        robot = controller.robot
        q = rng.uniform(robot.q_min * 0.5, robot.q_max * 0.5)
        goal = robot.tool_position(rng.uniform(robot.q_min * 0.5, robot.q_max * 0.5))
        controller.reset(q, np.zeros(6))
        start = float(np.linalg.norm(robot.tool_position(q) - goal))
        previous = controller.previous_command
        for k in range(200):
            output = controller.step(q, Goal(goal), [], k * DT)
            check_commands(output.command[None, :], robot.qd_max, robot.qdd_max * DT, previous)
            previous = output.command
            q = q + output.command * DT
        remaining = float(np.linalg.norm(robot.tool_position(q) - goal))
        assert remaining <= start - min(0.2, 0.5 * start), (episode, start, remaining)


class NodeFuzzer:
    """Random inputs of every family for the running controller, and the counts they must give.

    Each family has one defect per message (or per marker), so the counter it must raise is
    known: ``expected`` counts them.
    """

    JOINT_STATE_FAMILIES = {
        'nan': 'rejected_joint_states', 'short': 'rejected_joint_states',
        'missing': 'rejected_joint_states', 'effort': 'joint_effort_mismatches',
        'beyond_limits': 'implausible_joint_positions',
        'too_fast': 'implausible_joint_velocities', 'future': 'future_joint_states',
        'backwards': 'backwards_joint_states', 'gripper': 'unknown_joint_names'}
    MARKER_DEFECTS = {
        'good': None, 'nan_scale': 'rejected_obstacles', 'zero_scale': 'rejected_obstacles',
        'cube': 'rejected_obstacles', 'action': 'rejected_obstacles',
        'frame': 'rejected_obstacles', 'huge_centre': 'implausible_obstacles',
        'huge_scale': 'implausible_obstacles'}

    def __init__(self, driver: ClockDriver, client: Any, seed: int) -> None:
        self.driver = driver
        self.client = client
        self.rng = np.random.default_rng(seed)
        self.robot = driver.controller.controller.robot
        self.expected: dict[str, int] = {}
        self.inputs = 0
        self._crowd: MarkerArray | None = None

    def _expect(self, counter: str, by: int = 1) -> None:
        self.expected[counter] = self.expected.get(counter, 0) + by

    def joint_state(self) -> None:
        d, rng = self.driver, self.rng
        family = str(rng.choice(list(self.JOINT_STATE_FAMILIES)))
        msg = d.state()
        order = rng.permutation(6)
        msg.name = [msg.name[i] for i in order]
        msg.position = [msg.position[i] for i in order]
        msg.velocity = [msg.velocity[i] for i in order]
        j = int(rng.integers(6))
        if family == 'nan':
            msg.position[j] = float(rng.choice([math.nan, math.inf, -math.inf]))
        elif family == 'short':
            msg.position = msg.position[:int(rng.integers(6))]
        elif family == 'missing':
            msg.name[j] = 'joint_x'
        elif family == 'effort':
            msg.effort = [0.0] * int(rng.choice([1, 3, 5, 7]))
        elif family == 'beyond_limits':
            msg.position[j] = float(self.robot.q_max[order[j]]
                                    + rng.choice([0.3, 1.0, 100.0, 1e300]))
        elif family == 'too_fast':
            msg.velocity[j] = float(rng.choice([-1.0, 1.0]) * rng.choice([10.0, 50.0, 1e6]))
        elif family == 'future':
            ahead = float(rng.choice([0.2, 5.0, 1e6]))
            msg.header.stamp = conversions.seconds_to_stamp(d.t + ahead)
        elif family == 'backwards':
            msg.header.stamp = conversions.seconds_to_stamp(d.t - float(rng.uniform(1e-6, 0.5)))
        else:
            msg.name.append('gripper')
            msg.position.append(0.01)
            msg.velocity.append(0.0)
        self._expect(self.JOINT_STATE_FAMILIES[family])
        d.send(d.joints, msg, 'joint_states_received')

    def _marker(self, k: int, defect: str) -> conversions.Marker:
        rng = self.rng
        center = START + rng.normal(scale=0.4, size=3)
        sphere = Ellipsoid.sphere(center, float(rng.uniform(0.02, 0.1)))
        marker = conversions.ellipsoid_to_marker(
            sphere, k, conversions.seconds_to_stamp(self.driver.t), ns='fuzz')
        if defect == 'nan_scale':
            marker.scale.y = math.nan
        elif defect == 'zero_scale':
            marker.scale.z = float(rng.choice([0.0, -0.1]))
        elif defect == 'cube':
            marker.type = conversions.Marker.CUBE
        elif defect == 'action':
            marker.action = 5
        elif defect == 'frame':
            marker.header.frame_id = 'world'
        elif defect == 'huge_centre':
            marker.pose.position.x = float(rng.choice([1e300, -1e308, 1e155, 21.0]))
        elif defect == 'huge_scale':
            marker.scale.x = float(rng.choice([1e300, 25.0]))
        return marker

    def markers(self) -> None:
        d, rng = self.driver, self.rng
        clear = conversions.Marker(action=conversions.Marker.DELETEALL)
        if rng.random() < 0.03:
            if self._crowd is None:
                far = [conversions.ellipsoid_to_marker(
                    Ellipsoid.sphere([5.0, 0.01 * k, 3.0], 0.05), k, conversions.Time(),
                    ns='crowd')
                    for k in range(MAX_MARKERS_PER_MESSAGE + 48)]
                self._crowd = MarkerArray(markers=[clear] + far)
            self._expect('oversize_marker_arrays')
            self._expect('obstacle_markers_capped',
                         len(self._crowd.markers) - MAX_MARKERS_PER_MESSAGE)
            d.send(d.markers, self._crowd, 'obstacle_messages_received')
            return
        markers = [clear]
        for k in range(int(rng.integers(1, 6))):
            defect = str(rng.choice(list(self.MARKER_DEFECTS)))
            if self.MARKER_DEFECTS[defect]:
                # Implausible ones are refusals too: counted in both, as unreachable goals are.
                self._expect('rejected_obstacles')
                if self.MARKER_DEFECTS[defect] != 'rejected_obstacles':
                    self._expect(self.MARKER_DEFECTS[defect])
            markers.append(self._marker(k, defect))
        d.send(d.markers, MarkerArray(markers=markers), 'obstacle_messages_received')

    def goal(self) -> None:
        d, rng = self.driver, self.rng
        kind = int(rng.integers(4))
        offset = rng.normal(scale=0.1, size=3)
        # Within 0.3 m of the start: always reachable, so only the defects below are refused.
        position = START + offset * min(1.0, 0.3 / float(np.linalg.norm(offset)))
        frame = 'base_link'
        if kind == 0:
            position[int(rng.integers(3))] = math.nan
            self._expect('rejected_goals')
        elif kind == 1:
            frame = 'world'
            self._expect('rejected_goals')
        elif kind == 2:
            position = np.array([3.0, 0.0, 0.5]) * rng.choice([1.0, 1e6])
            self._expect('rejected_goals')
            self._expect('unreachable_goals')
        d.send(d.goals, conversions.array_to_point(position, conversions.seconds_to_stamp(d.t),
                                                   frame),
               'goals_received')

    def target(self) -> None:
        d, rng = self.driver, self.rng
        kind = int(rng.integers(4))
        stamp = conversions.seconds_to_stamp(d.t)
        msg = conversions.target_to_msg(START, np.zeros(3), np.zeros(3), stamp)
        if kind == 0:
            msg.points[0].transforms[0].translation.y = math.inf
        elif kind == 1:
            msg.header.frame_id = 'tool0'
        elif kind == 2:
            msg.points = []
        else:
            msg.points[0].transforms[0].translation.x = 3.0
            self._expect('unreachable_targets')
        self._expect('rejected_targets')
        d.send(d.targets, msg, 'targets_received')

    def parameters(self) -> None:
        rng = self.rng
        kind = int(rng.integers(6))
        if kind < 2:
            msg = ParameterMsg(name='state_timeout')
            msg.value.type = int(rng.choice([10, 200, 255]))
            self._expect('malformed_parameter_requests')
        elif kind == 2:
            msg = Parameter(f'no_such_{rng.integers(99)}', value=1.0).to_parameter_msg()
            self._expect('unknown_parameters')
        elif kind == 3:
            msg = Parameter('use_sim_time', value=bool(rng.integers(2))).to_parameter_msg()
        elif kind == 4:
            msg = Parameter(str(rng.choice(['state_timeout', 'rate'])),
                            value=float(rng.choice([-1.0, 1e9, math.nan]))).to_parameter_msg()
        else:
            msg = Parameter('state_timeout', value=float(rng.choice([0.05, 0.06]))
                            ).to_parameter_msg()
        future = self.client.call_async(SetParameters.Request(parameters=[msg]))
        assert self.driver.graph.spin_until(future.done, 30.0), 'the parameter service died'
        (result,) = future.result().results
        assert result.successful == (kind == 5), (kind, result.reason)
        if kind < 5:
            self._expect('refused_parameters')

    def random_input(self) -> None:
        family = self.rng.choice(5, p=[0.55, 0.17, 0.12, 0.13, 0.03])
        (self.joint_state, self.markers, self.goal, self.target, self.parameters)[family]()
        self.inputs += 1


@pytest.mark.ros
def test_controller_node_invariants_over_20000_random_inputs() -> None:
    graph = RosGraph()
    try:
        controller = graph.controller(mode='attractor', state_timeout=0.05)
        driver = graph.add(ClockDriver(graph, controller, Q0))
        client = driver.create_client(SetParameters, '/controller/set_parameters')
        assert client.wait_for_service(timeout_sec=30.0)
        # The test thread only publishes and waits on the controller's counters.
        graph.spin_in_background()
        fuzzer = NodeFuzzer(driver, client, seed=20261217)
        driver.send(driver.goals, conversions.array_to_point(
            START + [-0.2, 0.2, 0.1], conversions.seconds_to_stamp(driver.t)),
                    'goals_received')
        before = controller.counters
        started = time.monotonic()
        ticks = 0
        while fuzzer.inputs < NODE_INPUTS:
            driver.send(driver.joints, driver.state(), 'joint_states_received')
            for _ in range(INPUTS_PER_TICK - 1):
                fuzzer.random_input()
            driver.cycle()
            ticks += 1
        wall = time.monotonic() - started
        robot = controller.controller.robot
        commands = np.array(driver.commands)
        check_commands(commands, robot.qd_max, robot.qdd_max[0] * driver.dt, np.zeros(6))
        counters = controller.counters
        print(f'{fuzzer.inputs} random inputs and {ticks} ticks through the controller node in '
              f'{wall:.1f} s: {len(commands)} commands, all finite and within the bounds; '
              f'refusals {fuzzer.expected}')
        assert len(commands) == ticks
        for counter in ('unsafe_outputs', 'tick_exceptions', 'callback_exceptions',
                        'watchdog_stops'):
            assert counters[counter] == 0, counter
        for counter, sent in sorted(fuzzer.expected.items()):
            assert counters[counter] - before[counter] == sent, (counter, counters[counter],
                                                                 sent)
        assert len(fuzzer.expected) == 18, sorted(fuzzer.expected)  # every family was sent
        assert np.max(np.abs(commands)) > 0.1, 'the arm never moved: a weak test'
    finally:
        graph.close()
