"""One safe default stack (issue 13, item 4), and the default graph's scene of the issue.

The controller node, ``config/controller.yaml``, ``make run``'s scenario and the launch file share
``table_4_4_smooth``: tool0 and link avoidance with the braking bound, the stream, tracking, and
a posture level against joint wind-up. Every other preset says what it leaves unprotected.
"""

import math
import os
import re

from closed_loop import dmp, run_loop
from dmp_generator.generator import Generator, GeneratorConfig
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.stack_presets import load_stack, presets
from hqp_controller.tasks.posture import PostureTask
from hqp_dmp.scenario import config_parameters, resolve, Scenario
from hqp_dmp_ros.controller_node import PARAMETERS
import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT = 'table_4_4_smooth'
HOME = [0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0]


def _text(*parts: str) -> str:
    with open(os.path.join(ROOT, *parts), encoding='utf-8') as stream:
        return stream.read()


def test_nodes_config_make_run_and_launch_share_one_default_stack() -> None:
    (node_default,) = [p.default for p in PARAMETERS if p.name == 'stack']
    assert node_default == DEFAULT
    assert config_parameters('controller')['stack'] == DEFAULT
    scenario = re.search(r'^SCENARIO \?= (\S+)$', _text('Makefile'), re.MULTILINE).group(1)
    assert Scenario.load(resolve(os.path.join(ROOT, scenario))).parameters['controller'][
        'stack'] == DEFAULT
    assert f"DeclareLaunchArgument('stack', default_value='{DEFAULT}'" in _text(
        'launch', 'sim.launch.py')


def test_default_stack_protects_tool_and_links_and_keeps_a_posture() -> None:
    stack = load_stack(DEFAULT)
    avoidance = [task for level in stack.levels for task in level.tasks
                 if task.type_name == 'collision_avoidance']
    assert avoidance and all(t.params['tool'] and t.params['segments'] and t.params['braking']
                             for t in avoidance)
    assert stack.levels[-1].tasks[0].type_name == 'posture'


def test_every_other_preset_says_what_it_leaves_unprotected() -> None:
    readme = _text('README.md')
    for name in presets():
        header = _text('config', 'stacks', f'{name}.yaml').split('\nname:')[0]
        assert re.search(r'(?i)unprotected|protected:', header), name
        if name != DEFAULT:
            assert f'`{name}`' in readme, f'README does not list {name}'


def test_posture_leaves_mid_range_joints_alone_and_pulls_back_wound_up_ones() -> None:
    task = PostureTask(gain=1.0, q_rest=[0.0, -1.5708, 0.0, -1.5708, 0.0, 0.0],
                       tolerance=math.pi)
    controller = Controller(DEFAULT)

    def target(q: list[float]) -> np.ndarray:
        state = type('State', (), {'kinematics': controller.robot.forward(np.array(q))})
        return task.rows(state).lower

    np.testing.assert_array_equal(target(HOME), np.zeros(6))
    wound = [0.0, -1.5708, 0.0, -1.5708, -5.5, 4.0]
    np.testing.assert_allclose(target(wound), [0, 0, 0, 0, 5.5 - math.pi, math.pi - 4.0],
                               atol=1e-12)


def test_default_graph_scene_of_the_issue_starts_in_contact_then_stays_clear() -> None:
    # Goal (-0.5, 0.5, 0.5), an r = 0.12 sphere halfway along the straight path (10 cm lower):
    # the "-2.8 cm" of the issue. That sphere overlaps the upper arm at the default start
    # before anything moves (a scene no controller can avoid); the arm is pushed out at the
    # acceleration bound and then keeps its distance all the way to the goal.
    parameters = config_parameters('dmp_generator')
    generator = Generator(GeneratorConfig.from_dict(
        {k: v for k, v in parameters.items() if k not in ('rate', 'feedback_timeout',
                                                          'frame_id')}))
    controller = Controller(config_parameters('controller')['stack'])
    goal = np.array([-0.5, 0.5, 0.5])
    start = controller.robot.tool_position(np.array(HOME))
    sphere = Ellipsoid.sphere(start + 0.5 * (goal - start) + [0.0, 0.0, -0.1], 0.12)
    result = run_loop(controller, HOME, dmp(generator, goal), lambda t: [sphere], 12.0,
                      goal=goal)
    assert result.clearance[0] < -0.02
    assert result.last_contact < 0.3
    assert np.min(result.clearance[50:]) > 0.01
    assert np.linalg.norm(result.tool[-1] - goal) < 0.01
