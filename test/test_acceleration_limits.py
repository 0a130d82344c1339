"""Per-joint acceleration bounds (Eq. 3.7) from the robot description to the controller core.

The controller node once gave every joint one bound, ``acceleration_limit``; the Panda's joints
have their own (Franka's 15 / 7.5 / 10 / 12.5 / 15 / 20 / 20 rad/s^2). Now
``acceleration_limits`` (per joint, default the description's) is what the core bounds each
joint's change of command with, each capped at ``acceleration_limit`` (default the largest, so no
cap; a scenario that sets it, as ``config/scenarios/safety_bounds.yaml`` does, lowers them all).
The UR arms keep 5 rad/s^2 at every joint, as before.
"""

from hqp_controller.robot_description import load
from hqp_controller.targets import Goal
from hqp_dmp_ros.controller_params import make_controller, parameters
import numpy as np
import pytest

FRANKA = (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0)


def _controller(robot: str, **overrides):
    description = load(robot)
    params = {p.name: p.default for p in parameters(description)}
    params.update(overrides)
    return make_controller(params, description)


@pytest.mark.parametrize('robot, expected', [('ur10', (5.0,) * 6), ('ur5', (5.0,) * 6),
                                             ('panda', FRANKA)])
def test_core_bounds_are_the_descriptions_per_joint(robot, expected):
    assert tuple(_controller(robot).robot.qdd_max) == expected


def test_acceleration_limit_caps_every_joint():
    controller = _controller('panda', acceleration_limit=10.0)
    assert tuple(controller.robot.qdd_max) == (10.0, 7.5, 10.0, 10.0, 10.0, 10.0, 10.0)


def test_each_joint_speeds_up_within_its_own_bound():
    """From rest towards a far goal: joint 2 (7.5 rad/s^2) never changes faster, others do."""
    controller = _controller('panda')
    description = controller.robot.description
    q = np.array(description.initial, dtype=float)
    controller.reset(q)
    goal = Goal(np.array([0.3, -0.4, 0.5]))
    dt = 0.01
    previous = np.zeros(description.dof)
    steps = []
    for tick in range(60):
        command = controller.step(q, goal, (), tick * dt).command
        steps.append(np.abs(command - previous) / dt)
        previous = command
        q = q + command * dt
    fastest = np.max(steps, axis=0)
    assert np.all(fastest <= np.array(FRANKA) * (1.0 + 1e-9))
    # The bound that binds is each joint's own: some joint changes faster than the least one.
    assert np.max(fastest) > 7.5 * (1.0 + 1e-6)
