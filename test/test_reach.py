"""A DMP path scaled beyond the UR10's reach is clipped to it, said, and the goal still reached.

Table 6.1's arc scaled to a reachable goal can pass 1.5 m from the shoulder (the reach is
1.34 m). Open loop, those targets were refused by the controller's input checks and the arm
stopped about 1 m short of the goal; clipped to the reach sphere, it gets there.
"""

import math
from typing import Tuple

from diagnostic_msgs.msg import DiagnosticStatus
from dmp_generator.generator import Generator, GeneratorConfig
from hqp_controller.controller import Controller
from hqp_controller.reach import check_reachable, ur10_farthest, ur10_reach
from hqp_controller.robot import UR10Model
from hqp_controller.targets import Target
from hqp_dmp.scenario import config_parameters
from hqp_dmp_ros import conversions
import numpy as np
import pytest
from ros_graph import logged_warnings, RosGraph
from ur10_sim_bridge.sim import UR10Sim

HOME = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
START = np.array([0.72, 0.85, 0.35])
GOAL = np.array([-0.56, 0.59, -0.63])
# The controller node refuses targets this far from the end-effector (max_target_offset).
MAX_TARGET_OFFSET = 0.5


def generator_config(**overrides: object) -> GeneratorConfig:
    values = {name: value for name, value in config_parameters('dmp_generator').items()
              if name not in ('rate', 'feedback_timeout', 'frame_id')}
    values.update(overrides)
    return GeneratorConfig.from_dict(values)


def test_the_reach_is_the_shoulder_sphere_input_checks_use() -> None:
    center, farthest = ur10_farthest()
    assert farthest == pytest.approx(1.343, abs=0.005)
    np.testing.assert_allclose(center, [0.0, 0.0, 0.1273], atol=1e-4)
    assert ur10_reach()[1] == pytest.approx(farthest + 0.01)
    check_reachable(center + [farthest, 0.0, 0.0], 'point')
    with pytest.raises(ValueError, match='beyond the UR10 reach'):
        check_reachable(center + [0.0, 0.0, farthest + 0.02], 'point')


def test_the_nominal_arc_leaves_the_reach_and_the_targets_do_not() -> None:
    center, radius = ur10_reach()
    generator = Generator(generator_config(closed_loop=False))
    generator.set_goal(GOAL, START)
    nominal = np.linalg.norm(generator.nominal_path().positions - center, axis=1)
    assert nominal.max() > radius + 0.1
    clip_center, clip_radius = generator.reach
    assert clip_radius == pytest.approx(ur10_farthest()[1] - 0.05)
    distances, clipped = [], []
    for k in range(1, 1500):
        position, velocity, _ = generator.step(None, 0.01 * k)
        offset = position - clip_center
        distances.append(float(np.linalg.norm(offset)))
        clipped.append(generator.clipped)
        if generator.clipped > 0.0:
            # On the sphere, the target does not move outwards.
            assert velocity @ offset <= 1e-9
    assert max(distances) <= clip_radius + 1e-9
    assert max(clipped) == pytest.approx(nominal.max() - clip_radius, abs=0.02)
    assert generator.clip_steps == sum(c > 0.0 for c in clipped) > 100
    np.testing.assert_allclose(position, GOAL, atol=5e-3)


def test_reach_clip_can_be_turned_off_and_the_margin_is_checked() -> None:
    generator = Generator(generator_config(closed_loop=False, reach_clip=False))
    assert generator.reach is None
    generator.set_goal(GOAL, START)
    far = max(np.linalg.norm(generator.step(None, 0.01 * k)[0] - ur10_reach()[0])
              for k in range(1, 1000))
    assert far > ur10_reach()[1] and generator.clipped == 0.0
    with pytest.raises(ValueError, match='reach_margin'):
        generator_config(reach_margin=-0.1)


def _open_loop_run(reach_clip: bool) -> Tuple[float, int]:
    """Run Generator (open loop) -> the controller's target checks -> Controller -> UR10Sim.

    A refused target is not used, and after 0.1 s without one the end-effector holds its
    position, as the controller node does.

    Returns:
        The final distance to the goal, m, and the number of refused targets.
    """
    robot = UR10Model()
    sim = UR10Sim(mode='kinematic', q0=robot.inverse_position(START, HOME))
    controller = Controller('table_4_4')
    generator = Generator(generator_config(closed_loop=False, reach_clip=reach_clip))
    generator.set_goal(GOAL, sim.tool0_pose()[0])
    target, target_time, hold, refused = None, -math.inf, None, 0
    for _ in range(1600):
        t, q, _ = sim.state()
        tool = sim.tool0_pose()[0]
        position, velocity, _ = generator.step(tool, t)
        try:
            check_reachable(position, 'target')
            if np.linalg.norm(position - tool) > MAX_TARGET_OFFSET:
                raise ValueError('target jump')
            target, target_time, hold = Target(position, velocity), t, None
        except ValueError:
            refused += 1
        if t - target_time > 0.1:
            hold = tool if hold is None else hold
            reference = Target(hold, np.zeros(3))
        else:
            reference = target
        output = controller.step(q, reference, [], t, goal=GOAL)
        sim.set_command(output.command)
        sim.step(0.01)
    return float(np.linalg.norm(sim.tool0_pose()[0] - GOAL)), refused


def test_unclipped_the_arm_stops_far_from_the_goal() -> None:
    error, refused = _open_loop_run(reach_clip=False)
    assert error > 0.5 and refused > 100


def test_clipped_the_goal_is_reached() -> None:
    error, refused = _open_loop_run(reach_clip=True)
    assert error < 0.01 and refused == 0


def test_the_dmp_node_warns_in_its_status_and_logs_the_clip_once() -> None:
    robot = UR10Model()
    graph = RosGraph()
    try:
        graph.sim(initial_q=robot.inverse_position(START, HOME).tolist(), lockstep=True)
        graph.controller()
        dmp = graph.dmp(closed_loop=False)
        user = graph.user(sim_time=False, name='reach_user')
        logged = logged_warnings(dmp)
        assert graph.spin_until(lambda: user.goal_pub.get_subscription_count() >= 2, 30.0)

        def send() -> bool:
            user.goal_pub.publish(conversions.array_to_point(GOAL, user.get_clock().now().to_msg(),
                                                             'base_link'))
            return dmp.generator.active

        assert graph.spin_until(send, 60.0)
        assert graph.spin_until(lambda: any(s.level == DiagnosticStatus.WARN
                                            for s in user.dmp_status), 240.0)
        warn = next(s for s in user.dmp_status if s.level == DiagnosticStatus.WARN)
        assert warn.message.startswith('target clipped to the reach')
        values = {kv.key: kv.value for kv in warn.values}
        assert float(values['clipped_m']) > 0.0
        assert graph.spin_until(lambda: user.dmp_status[-1].level == DiagnosticStatus.OK
                                and dmp.generator.clip_steps > 50, 240.0)
        assert sum('leaves the UR10 reach' in m for m in logged) == 1
        assert user.dmp_status[0].level == DiagnosticStatus.OK
    finally:
        graph.close()
