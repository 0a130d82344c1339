"""A controller restarted mid-motion while the driver holds its last command.

The UR forward velocity controller (and the sim bridge without ``command_timeout``) keeps the
last command of a controller that died, so the arm is still moving when the new one starts. Its
first command must continue what the arm does, within one acceleration step of the held
velocity, and every later one stay within the bounds, while it takes the arm on to the goal.
"""

import numpy as np
import pytest
from ros_graph import RosGraph, START
from safety_graph import check_commands

pytestmark = pytest.mark.ros

GOAL = START + np.array([-0.3, 0.3, 0.3])


def test_a_controller_restarted_mid_motion_continues_the_held_velocity(
        graph: RosGraph) -> None:
    sim = graph.sim(lockstep=False, publish_clock=False)
    first = graph.controller(sim_time=False, mode='attractor')
    user = graph.user(sim_time=False)
    robot = first.controller.robot
    step = robot.qdd_max[0] * first.controller.dt
    assert graph.spin_until(lambda: len(user.commands) > 10, 30.0)
    user.send_goal(GOAL)
    assert graph.spin_until(lambda: np.max(np.abs(user.commands[-1][1])) > 0.2, 30.0)
    graph.remove(first)  # joins its loop thread: nothing more is sent by it
    # Its last commands reach the sim (and this user) within the next states.
    states = len(user.joint_states)
    assert graph.spin_until(lambda: len(user.joint_states) > states + 5 and np.array_equal(
        sim.sim.command, user.commands[-1][1]), 30.0)
    sent = len(user.commands)
    held = sim.sim.command.copy()
    assert np.max(np.abs(held)) > 0.2, 'the arm must still be moving for the restart to tell'
    second = graph.controller(sim_time=False, mode='attractor')
    assert graph.spin_until(lambda: len(user.commands) > sent + 100, 60.0)
    commands = np.array([c for _, c in user.commands[sent:]])
    assert np.max(np.abs(commands[0] - held)) <= step + 1e-9, 'the restart jerked the arm'
    check_commands(commands, robot.qd_max, step, first_previous=held)
    assert second.counters['unsafe_outputs'] == 0
    assert graph.spin_until(lambda: np.linalg.norm(sim.sim.tool0_pose()[0] - GOAL) < 0.05,
                            60.0), 'the restarted controller did not go on to the goal'
