"""The kernels compiled ahead of time (``make setup``) are the numba ones, without numba.

Each case runs fresh interpreters; skipped where no current AOT module is built (a checkout
whose kernel sources changed since ``python -m hqp_controller.jit``).
"""

import os
import subprocess
import sys

from hqp_controller import jit
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STEPS = """
import sys
import numpy as np
from hqp_controller.controller import Controller
from hqp_controller.obstacles import Ellipsoid
from hqp_controller.targets import Target
from ur10_sim_bridge.sim import UR10Sim
controller = Controller('table_4_4_smooth')
sim = UR10Sim(q0=[0.6106, -0.1697, 1.4811, -2.0587, -1.5797, 0.0])
spheres = [Ellipsoid.sphere((0.0, 1.0, -0.1), 0.3), Ellipsoid.sphere((0.7, 0.1, 0.2), 0.15)]
sim.set_obstacles(spheres)
for tick in range(60):
    _, q, _ = sim.state()
    target = Target(np.array([0.53, 0.57 + 0.004 * tick, -0.47]), np.zeros(3))
    output = controller.step(q, target, spheres, tick * 0.01)
    sim.set_command(output.command)
    sim.step(0.01)
    print(repr(np.asarray(output.command).tolist()), repr(sim.clearance()))
print('numba imported:', 'numba' in sys.modules)
"""


def _run(aot: bool) -> list[str]:
    env = {key: value for key, value in os.environ.items() if key != jit.NO_AOT}
    if not aot:
        env[jit.NO_AOT] = '1'
    env['PYTHONPATH'] = ROOT
    done = subprocess.run([sys.executable, '-c', STEPS], cwd=ROOT, env=env, check=True,
                          capture_output=True, text=True, timeout=600)
    return done.stdout.splitlines()


@pytest.mark.skipif(not jit.aot_in_use(), reason='no AOT module built from these sources '
                    '(python -m hqp_controller.jit)')
def test_aot_kernels_give_the_numba_kernels_results_bit_for_bit() -> None:
    aot, numba = _run(True), _run(False)
    assert aot[-1] == 'numba imported: False'
    assert numba[-1] == 'numba imported: True'
    assert len(aot) == 61
    assert aot[:-1] == numba[:-1]


def test_a_changed_source_sends_every_kernel_to_numba(tmp_path: object) -> None:
    root = str(tmp_path)
    os.makedirs(os.path.join(root, 'pkg'))
    path = os.path.join(root, 'pkg', 'kernels.py')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write('x = 1\n')
    before = jit.source_digest(['pkg/kernels.py'], root)
    with open(path, 'a', encoding='utf-8') as stream:
        stream.write('y = 2\n')
    assert jit.source_digest(['pkg/kernels.py'], root) != before
