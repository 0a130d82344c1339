"""Controller.step reproduces commands recorded before its hot paths were restructured.

The recording (``test/data/controller_outputs.npz``) holds, per scene, the joint positions fed
to the controller and the commands it returned; the controller is stepped open loop on the same
positions, so a difference cannot grow through the closed loop. Regenerate only for an intended
behaviour change: ``.venv/bin/python test/test_controller_recorded.py``.
"""

import os
import sys
from typing import Dict, Tuple

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

from hqp_controller.controller import Controller  # noqa: E402
from hqp_controller.obstacles import Ellipsoid  # noqa: E402
from hqp_controller.targets import Target  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

RECORDING = os.path.join(ROOT, 'test', 'data', 'controller_outputs.npz')
START = np.array([0.8, -0.3, 0.3])
SEED = np.array([0.0, -1.2, 1.5, -1.87, -1.57, 0.0])
TICKS = 400
#: Per scene: the stack preset and the obstacles (the second scene's sphere moves).
SCENES = ('table_4_4', 'table_4_4_smooth')


def _target(t: float) -> Target:
    """Return a target sweeping y in [-0.3, 0.5] m through the obstacles (8 s period)."""
    phase = 2.0 * np.pi * t / 8.0
    position = START + np.array([0.0, 0.4 * (1.0 - np.cos(phase)), 0.0])
    velocity = np.array([0.0, 0.4 * np.sin(phase) * 2.0 * np.pi / 8.0, 0.0])
    return Target(position, velocity)


def _obstacles(scene: str, t: float) -> list:
    spheres = [Ellipsoid.sphere((0.9, 0.1, 0.2), 0.15, name='outer'),
               Ellipsoid.sphere((0.7, 0.1, 0.2), 0.15, name='inner')]
    if scene == 'table_4_4_smooth':
        spheres.append(Ellipsoid.sphere((0.6, 0.3 * np.sin(t), 0.5), 0.1, name='moving',
                                        velocity=(0.0, 0.3 * np.cos(t), 0.0)))
    return spheres


def record(scene: str) -> Tuple[np.ndarray, np.ndarray]:
    """Run ``scene`` closed loop: (TICKS, 6) joint positions fed, rad, and commands, rad/s."""
    controller = Controller(scene)
    q = controller.robot.inverse_position(START, SEED)
    positions, commands = [], []
    for k in range(TICKS):
        t = k * controller.dt
        output = controller.step(q, _target(t), _obstacles(scene, t), t)
        positions.append(q)
        commands.append(output.command)
        q = q + output.command * controller.dt
    return np.array(positions), np.array(commands)


def _recorded() -> Dict[str, np.ndarray]:
    with np.load(RECORDING) as data:
        return {key: data[key] for key in data.files}


@pytest.mark.parametrize('scene', SCENES)
def test_commands_match_the_recording(scene: str) -> None:
    recorded = _recorded()
    positions, commands = recorded[f'{scene}_q'], recorded[f'{scene}_command']
    controller = Controller(scene)
    moved = 0
    for k, q in enumerate(positions):
        t = k * controller.dt
        output = controller.step(q, _target(t), _obstacles(scene, t), t)
        np.testing.assert_allclose(output.command, commands[k], rtol=0.0, atol=1e-12,
                                   err_msg=f'{scene} tick {k}')
        moved += bool(np.any(output.command != 0.0))
    # The recording exercises the stack: the arm moves on most ticks.
    assert moved > TICKS // 2


if __name__ == '__main__':
    arrays = {}
    for name in SCENES:
        arrays[f'{name}_q'], arrays[f'{name}_command'] = record(name)
    np.savez_compressed(RECORDING, **arrays)
    print(f'wrote {RECORDING}')
