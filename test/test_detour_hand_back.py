"""The detour's hand-back: an arm a path has brought to the goal is not carried off it.

Real Pinocchio kinematics, the real planner and the real controller (the default stack's HQP);
the arm integrates the command exactly. The tracked target stands for a closed-loop DMP's
(§6.3.3: one step ahead of tool0) whose velocity state, built up while the detour carried the
arm, leads away from the goal (``hqp_controller.detour``, module docstring).
"""

from hqp_controller.controller import Controller
from hqp_controller.detour import FOLLOWING
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.targets import Target
import numpy as np

DT = 0.01
Q_START = np.array([0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0])
#: The stale target velocity, m/s: upwards, away from a goal tool0 is at.
STALE = np.array([0.0, 0.0, 0.1])


def _arrived(controller: Controller) -> tuple:
    """Plan and follow a detour round a sphere to a goal; the arm's q at its end, the goal."""
    robot, detour = controller.robot, controller.detour
    tool = robot.forward(Q_START).tool_position
    goal = robot.forward(Q_START + [0.9, 0.3, -0.4, 0.0, 0.0, 0.0]).tool_position
    obstacles = [Ellipsoid.sphere(0.5 * (tool + goal) + [0.0, 0.0, 0.05], 0.1)]
    q, t, reference = Q_START.copy(), 0.0, None
    for _ in range(3000):
        reference = detour.reference(q, tool, goal, obstacles, 'scenario/0', t, DT)
        t += DT
        if reference is not None:
            break
    assert detour.status == FOLLOWING
    for _ in range(5000):
        q = reference.q.copy()
        reference = detour.reference(q, robot.forward(q).tool_position, goal, obstacles, '',
                                     t, DT)
        t += DT
        if reference is None:
            break
    assert detour.status == '' and detour.failed == 0
    return q, goal, obstacles, t


def _track(controller: Controller, q: np.ndarray, goal: np.ndarray, obstacles: list,
           t: float, ticks: int) -> tuple:
    """Track the stale target one step ahead of tool0 for ``ticks``: tool0's (T, 3), the q."""
    tools = []
    for k in range(ticks):
        tool = controller.robot.forward(q).tool_position
        tools.append(tool)
        output = controller.step(q, Target(tool + STALE * DT, STALE), obstacles, t + k * DT,
                                 goal)
        q = q + output.command * DT
    return np.array(tools), q


def test_an_arm_a_detour_brought_to_the_goal_holds_it_against_a_target_leading_away():
    controller = Controller('table_4_4_smooth')
    q, goal, obstacles, t = _arrived(controller)
    assert np.linalg.norm(controller.robot.forward(q).tool_position - goal) < 0.01
    tools, q = _track(controller, q, goal, obstacles, t, 50)
    # Main tracked the stale target: 0.1 m/s upwards for 0.5 s carried tool0 ~5 cm off.
    assert np.max(np.linalg.norm(tools - goal, axis=1)) < 0.01
    assert np.linalg.norm(tools[-1] - goal) < 0.002
    # A new goal hands the arm back to the tracked target.
    moved = goal + [0.0, 0.05, 0.0]
    tools, _ = _track(controller, q, moved, obstacles, t + 0.5, 50)
    assert not controller.detour.arrived
    assert tools[-1][2] - tools[0][2] > 0.02
